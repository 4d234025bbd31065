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
// The first draws may come from a prefix instead (the low-discrepancy dimensions below).
class SampleRng {
public:
    SampleRng(uint64_t seed, uint64_t pixel, uint64_t sample)
    {
        const uint64_t h = mix64(mix64(seed * 0x9e3779b97f4a7c15ULL + pixel) ^ (sample * 0xd1b54a32d192ed03ULL + 0x632be59bd9b4e019ULL));
        mInc = (mix64(h ^ 0xda942042e4dd58b5ULL) << 1) | 1u;
        mState = 0;
        step();
        mState += h;
        step();
    }
    static constexpr int kMaxPrefixPairs = 2;
    // The first 2·pairs draws from ldPrefix(seed, pixel, sample, spp) (below), computed at the
    // first draw: a camera ray that misses the cloud costs nothing for them.
    void setLowDiscrepancy(uint64_t seed, uint64_t pixel, uint32_t sample, uint32_t spp, int pairs)
    {
        mLd = {seed, pixel, sample, spp, pairs < kMaxPrefixPairs ? pairs : kMaxPrefixPairs};
        mPrefixCount = -1;
    }
    uint32_t next()
    {
        if (mPrefixPos < mPrefixCount) return mPrefix[mPrefixPos++];
        if (mPrefixCount < 0) {
            fillPrefix();
            if (mPrefixCount > 0) return mPrefix[mPrefixPos++];
        }
        return step();
    }
    // Uniform in [0, 1) from one draw (32 bits: every use is a coin, an angle or a depth).
    double uniform() { return double(next()) * (1.0 / 4294967296.0); }

private:
    uint32_t step()
    {
        const uint64_t old = mState;
        mState = old * 6364136223846793005ULL + mInc;
        const uint32_t xorshifted = uint32_t(((old >> 18) ^ old) >> 27);
        const uint32_t rot = uint32_t(old >> 59);
        return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
    }
    inline void fillPrefix();
    uint64_t mState = 0, mInc = 1;
    struct {
        uint64_t seed, pixel;
        uint32_t sample, spp;
        int pairs;
    } mLd{0, 0, 0, 1, 0};
    uint32_t mPrefix[2 * kMaxPrefixPairs] = {0, 0, 0, 0};
    int mPrefixCount = 0, mPrefixPos = 0;
};

inline uint32_t reverseBits32(uint32_t v)
{
    v = ((v >> 1) & 0x55555555u) | ((v & 0x55555555u) << 1);
    v = ((v >> 2) & 0x33333333u) | ((v & 0x33333333u) << 2);
    v = ((v >> 4) & 0x0f0f0f0fu) | ((v & 0x0f0f0f0fu) << 4);
    v = ((v >> 8) & 0x00ff00ffu) | ((v & 0x00ff00ffu) << 8);
    return (v >> 16) | (v << 16);
}

// The first two dimensions of the Sobol sequence, point i (32-bit fixed point): the van der
// Corput radical inverse, and the second dimension's generator (v_k = v_{k−1} ^ v_{k−1} >> 1).
inline uint32_t sobol32(uint32_t i, int dim)
{
    if (dim == 0) return reverseBits32(i);
    uint32_t r = 0, v = 1u << 31;
    for (; i; i >>= 1, v ^= v >> 1)
        if (i & 1u) r ^= v;
    return r;
}

// Owen scrambling by the Laine–Karras hash (as pbrt-v4's FastOwenScrambler): each bit is
// flipped by a hash of the bits above it, so every scrambled point is uniform on [0, 1) on its
// own (the estimator stays unbiased) while a pixel's first 2^k points keep their stratification.
inline uint32_t owenScramble(uint32_t v, uint32_t seed)
{
    v = reverseBits32(v);
    v ^= v * 0x3d20adeau;
    v += seed;
    v *= (seed >> 16) | 1u;
    v ^= v * 0x05526c56u;
    v ^= v * 0x53a22864u;
    return reverseBits32(v);
}

// The pixel position of sample s of pixel p: a 2D Owen-scrambled Sobol point, one scramble
// per (seed, pixel, dimension), in [0, 1)². Deterministic per pixel × sample, independent of
// the order of samples or threads.
inline void pixelSample(uint64_t seed, uint64_t pixel, uint32_t s, double& u0, double& u1)
{
    const uint64_t h = mix64(mix64(seed ^ 0x5851f42d4c957f2dULL) + pixel);
    const uint32_t a = owenScramble(sobol32(s, 0), uint32_t(h)), b = owenScramble(sobol32(s, 1), uint32_t(h >> 32));
    u0 = double(a) * (1.0 / 4294967296.0);
    u1 = double(b) * (1.0 / 4294967296.0);
}

// Kensler's hashed permutation of [0, n) (Correlated Multi-Jittered Sampling, 2013, as
// pbrt-v4's PermutationElement): element i of the permutation chosen by p.
inline uint32_t permutationElement(uint32_t i, uint32_t n, uint32_t p)
{
    uint32_t w = n - 1;
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    do {
        i ^= p;
        i *= 0xe170893du;
        i ^= p >> 16;
        i ^= (i & w) >> 4;
        i ^= p >> 8;
        i *= 0x0929eb3fu;
        i ^= p >> 23;
        i ^= (i & w) >> 1;
        i *= 1u | p >> 27;
        i *= 0x6935fa69u;
        i ^= (i & w) >> 11;
        i *= 0x74dcb303u;
        i ^= (i & w) >> 2;
        i *= 0x9e501cc3u;
        i ^= (i & w) >> 2;
        i *= 0xc860a3dfu;
        i &= w;
        i ^= i >> 5;
    } while (i >= n);
    return (i + p) % n;
}

// The path's first draws as low-discrepancy dimensions (as pbrt-v4's padded Sobol sampler):
// pair k (draws 2k, 2k + 1) is the 2D Owen-scrambled Sobol point of sample s's index under a
// permutation of the pixel's spp samples, both scrambled and permuted per (seed, pixel, k), so
// pairs are not correlated with each other or with the pixel position. Each draw is uniform on
// its own (the estimate stays unbiased); the pixel's samples together are stratified in each
// pair. Draws 0 and 1 are the camera ray's first exponential depths (the decomposition's
// control and residual: where it first scatters, or whether it passes).
inline void ldPrefix(uint64_t seed, uint64_t pixel, uint32_t s, uint32_t spp, int pairs, uint32_t* out)
{
    for (int k = 0; k < pairs; ++k) {
        const uint64_t h = mix64(mix64(seed ^ (0x2545f4914f6cdd1dULL * uint64_t(k + 1))) + pixel);
        const uint32_t i = permutationElement(s, spp, uint32_t(h >> 32));
        out[2 * k] = owenScramble(sobol32(i, 0), uint32_t(h));
        out[2 * k + 1] = owenScramble(sobol32(i, 1), uint32_t(h >> 16) ^ uint32_t(h >> 40));
    }
}

void SampleRng::fillPrefix()
{
    ldPrefix(mLd.seed, mLd.pixel, mLd.sample, mLd.spp, mLd.pairs, mPrefix);
    mPrefixCount = 2 * mLd.pairs;
    mPrefixPos = 0;
}

} // namespace cloudbake::render::reference
