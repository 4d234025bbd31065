// cloudbake_format_table template|scene — print a format's key table as JSON.
#include "cloudbake/format/keys.h"

#include <cstdio>
#include <cstring>

int main(int argc, char** argv)
{
    if (argc != 2 || (std::strcmp(argv[1], "template") != 0 && std::strcmp(argv[1], "scene") != 0)) {
        std::fprintf(stderr, "usage: cloudbake_format_table template|scene\n");
        return 2;
    }
    const auto& table = std::strcmp(argv[1], "template") == 0 ? cloudbake::format::templateTable()
                                                              : cloudbake::format::sceneTable();
    std::fputs(cloudbake::format::tableJson(table).c_str(), stdout);
    return 0;
}
