// integrators/path_rng.h (private to render/src) — the path tracer's random numbers: a counter-based
// stream per (seed, pixel, sample), so that an image depends on neither the thread count nor
// the order in which tiles are rendered (no RNG state is shared between samples).
#pragma once

#include <cstdint>

namespace cloudbake::render::reference {

// SplitMix64's finalizer: a bijective 64-bit mix (Steele et al. 2014).
inline uint64_t mix64(uint64_t z)
{
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

// PCG32 (O'Neill 2014, XSH-RR) started from a hash of the sample's coordinates: the state and
// the stream (increment) both come from the hash, so distinct samples get distinct sequences.
class SampleRng {
public:
    SampleRng(uint64_t seed, uint64_t pixel, uint64_t sample)
    {
        const uint64_t h = mix64(mix64(seed * 0x9e3779b97f4a7c15ULL + pixel) ^ (sample * 0xd1b54a32d192ed03ULL + 0x632be59bd9b4e019ULL));
        mInc = (mix64(h ^ 0xda942042e4dd58b5ULL) << 1) | 1u;
        mState = 0;
        next();
        mState += h;
        next();
    }
    uint32_t next()
    {
        const uint64_t old = mState;
        mState = old * 6364136223846793005ULL + mInc;
        const uint32_t xorshifted = uint32_t(((old >> 18) ^ old) >> 27);
        const uint32_t rot = uint32_t(old >> 59);
        return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
    }
    // Uniform in [0, 1): 53 bits from two draws.
    double uniform()
    {
        const uint64_t a = next(), b = next();
        return double(((a << 32) | b) >> 11) * (1.0 / 9007199254740992.0);
    }

private:
    uint64_t mState = 0, mInc = 1;
};

} // namespace cloudbake::render::reference
