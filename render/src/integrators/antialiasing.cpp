// antialiasing.cpp — where a pixel's k-th anti-aliasing ray goes (marcher.h).
#include "cloudbake/render/marcher.h"

#include <cmath>
#include <cstdint>

namespace cloudbake::render {

void pixelSampleOffset(int x, int y, int k, double& ox, double& oy)
{
    // The R2 sequence (Roberts 2018: additive recurrence on the plastic number) from the
    // centre, k·(α₁, α₂) mod 1, shifted per pixel by a hash of (x, y) (Cranley-Patterson
    // rotation) so that neighbouring pixels do not share one pattern.
    constexpr double a1 = 0.7548776662466927, a2 = 0.5698402909980532;
    uint64_t h = uint64_t(uint32_t(x)) * 0x9e3779b97f4a7c15ULL ^ (uint64_t(uint32_t(y)) + 0x632be59bd9b4e019ULL) * 0xbf58476d1ce4e5b9ULL;
    h ^= h >> 31;
    h *= 0x94d049bb133111ebULL;
    h ^= h >> 29;
    const double r1 = double(h >> 40) * (1.0 / 16777216.0), r2 = double((h >> 16) & 0xffffff) * (1.0 / 16777216.0);
    ox = 0.5 + k * a1 + r1;
    oy = 0.5 + k * a2 + r2;
    ox -= std::floor(ox);
    oy -= std::floor(oy);
}

} // namespace cloudbake::render
