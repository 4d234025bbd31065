#include "cloudbake/error.h"

#include <cstdio>

namespace cloudbake {

int reportError(const char* program, const Error& e)
{
    std::fprintf(stderr, "%s: %s\n", program, e.what());
    return static_cast<int>(e.code());
}

} // namespace cloudbake
