// Random template variations, Taxén (1999) eq. 2.50–2.55.
#include "cloudbake/bake/variation.h"

namespace cloudbake::bake {

uint64_t Rng::next()
{
    uint64_t z = (mState += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

double Rng::uniform(double lo, double hi)
{
    // 53 random bits → [0, 1).
    const double u = double(next() >> 11) * (1.0 / 9007199254740992.0);
    return lo + (hi - lo) * u;
}

uint64_t mixSeeds(uint64_t a, uint64_t b)
{
    Rng r(a * 0x9e3779b97f4a7c15ULL ^ (b + 0x632be59bd9b4e019ULL + (a << 6) + (a >> 2)));
    r.next();
    return r.next();
}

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
