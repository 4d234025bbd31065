#include "cloudbake/strings.h"

#include <cstdio>
#include <cstdlib>

namespace cloudbake {

std::string formatNumber(double v)
{
    char buf[64];
    for (int digits = 15; digits <= 17; ++digits) {
        std::snprintf(buf, sizeof buf, "%.*g", digits, v);
        if (std::strtod(buf, nullptr) == v) break;
    }
    return buf;
}

std::string formatBytes(double bytes)
{
    const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
    int u = 0;
    while (bytes >= 1024.0 && u < 6) {
        bytes /= 1024.0;
        ++u;
    }
    char buf[64];
    std::snprintf(buf, sizeof buf, u == 0 ? "%.0f %s" : "%.1f %s", bytes, units[u]);
    return buf;
}

std::string formatCount(double count)
{
    char buf[64];
    if (count >= 1e12) std::snprintf(buf, sizeof buf, "%.3g T", count / 1e12);
    else if (count >= 1e9) std::snprintf(buf, sizeof buf, "%.3g G", count / 1e9);
    else if (count >= 1e6) std::snprintf(buf, sizeof buf, "%.3g M", count / 1e6);
    else if (count >= 1e4) std::snprintf(buf, sizeof buf, "%.3g k", count / 1e3);
    else std::snprintf(buf, sizeof buf, "%.0f", count);
    return buf;
}

std::string formatSeconds(double s)
{
    char buf[64];
    if (s < 1.0) std::snprintf(buf, sizeof buf, "%.0f ms", s * 1e3);
    else if (s < 120.0) std::snprintf(buf, sizeof buf, "%.2f s", s);
    else std::snprintf(buf, sizeof buf, "%dm%02ds", int(s) / 60, int(s) % 60);
    return buf;
}

} // namespace cloudbake
