#include "cloudbake/system.h"

#include <climits>

#include <unistd.h>

namespace cloudbake {

uint64_t physicalMemoryBytes()
{
    const long pages = ::sysconf(_SC_PHYS_PAGES);
    const long size = ::sysconf(_SC_PAGE_SIZE);
    if (pages <= 0 || size <= 0) return 0;
    return uint64_t(pages) * uint64_t(size);
}

std::string executablePath()
{
    char buf[PATH_MAX];
    const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
    return n > 0 ? std::string(buf, size_t(n)) : std::string();
}

uint64_t defaultMaxVoxels()
{
    const uint64_t mem = physicalMemoryBytes();
    if (mem == 0) return uint64_t(1) << 30;
    return mem / 2 / 16;
}

} // namespace cloudbake
