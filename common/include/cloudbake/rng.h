// cloudbake/rng.h — the project's one random-number generator and seed mixer.
//
// SplitMix64 (Steele, Lea, Flood 2014): tiny, fast, and the same on every platform, unlike
// std::uniform_real_distribution, whose output is implementation-defined. Noise permutations,
// template variations and field placement all draw from it, so a seed means the same cloud
// everywhere.
#pragma once

#include <cstdint>

namespace cloudbake {

class Rng {
public:
    explicit Rng(uint64_t seed) : mState(seed) {}
    uint64_t next()
    {
        uint64_t z = (mState += 0x9e3779b97f4a7c15ULL);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        return z ^ (z >> 31);
    }
    // Uniform in [lo, hi), from 53 random bits.
    double uniform(double lo, double hi)
    {
        const double u = double(next() >> 11) * (1.0 / 9007199254740992.0);
        return lo + (hi - lo) * u;
    }

private:
    uint64_t mState;
};

// Mix two 64-bit values into one well-distributed seed (order matters).
inline uint64_t mixSeeds(uint64_t a, uint64_t b)
{
    Rng r(a * 0x9e3779b97f4a7c15ULL ^ (b + 0x632be59bd9b4e019ULL + (a << 6) + (a >> 2)));
    r.next();
    return r.next();
}

} // namespace cloudbake
