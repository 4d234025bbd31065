// Random template variations, Taxén (1999) eq. 2.50–2.55.
#include "cloudbake/bake/variation.h"

namespace cloudbake::bake {

std::vector<Ellipsoid> varyEllipsoids(const std::vector<Ellipsoid>& in, const VariationFactors& f, uint64_t seed)
{
    Rng rng(mixSeeds(seed, 0x76617279ULL /* "vary" */));
    std::vector<Ellipsoid> out = in;
    for (Ellipsoid& e : out) {
        // eq. 2.50–2.52: x' = x + a·0.5·random(-1, 1), likewise y with b and z with c.
        for (int k = 0; k < 3; ++k) e.center[size_t(k)] += e.radii[size_t(k)] * f.position * rng.uniform(-1.0, 1.0);
        // eq. 2.53–2.55: a' = a + a·0.1·random(-1, 1).
        for (int k = 0; k < 3; ++k) e.radii[size_t(k)] += e.radii[size_t(k)] * f.radius * rng.uniform(-1.0, 1.0);
    }
    return out;
}

} // namespace cloudbake::bake
