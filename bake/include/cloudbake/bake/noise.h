// cloudbake/bake/noise.h — improved Perlin noise and the thesis's Turbulence loop.
//
// Noise() is Perlin's improved gradient noise (Perlin 2002, "Improving Noise") with a
// permutation shuffled from a seed, so `noise.seed` selects the microstructure. It is
// periodic with period kPeriod = 256 in every coordinate (the permutation has 256
// entries). Values are clamped to [-1, 1] (the raw function peaks slightly above 1),
// which makes Turbulence provably bounded by the sum of its amplitudes.
//
// Precision far from the origin (a cloud 100 km away bakes as well as one at the origin): turbulence() takes its point in double and
// reduces every octave's coordinate q·2^k modulo 256 in double before the float
// evaluation. The reduction is exact (a multiplication by a power of two and fmod are
// exact in binary floating point), so a cloud 100 km from the origin sees the same noise
// as one at the origin, with float precision relative to the period, not to 100 km.
//
// Thread-safety: a Noise is immutable after construction; share it freely.
#pragma once

#include "cloudbake/format/keys.h"
#include "cloudbake/vecmath.h"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace cloudbake::bake {


class Noise {
public:
    static constexpr int kPeriod = 256;

    explicit Noise(uint64_t seed);

    // Gradient noise in [-1, 1]; coordinates should be in [0, 256) for best precision
    // (any float works, the function is periodic).
    float operator()(float x, float y, float z) const;
    // Flow noise: the same lattice with every gradient turned by θ in its own plane
    // (Perlin & Neyret 2001), c = cos θ, s = sin θ; flow(x, y, z, 1, 0) equals operator().
    float flow(float x, float y, float z, float c, float s) const;

    uint64_t seed() const { return mSeed; }
    const uint8_t* perm() const { return mPerm.data(); }
    // pairs()[i] = p[i] | p[i + 1] << 16: one 32-bit gather fetches both (the SIMD path).
    const int32_t* pairs() const { return mPairs.data(); }

private:
    uint64_t mSeed;
    std::array<uint8_t, 512> mPerm;  // the permutation twice, so p[X + 1] never wraps
    std::array<int32_t, 512> mPairs;
};

// The largest octave count accepted from templates and derived from voxel sizes.
using format::kMaxOctaves;

// Evolution (animation): the angle every octave's gradients are turned by at time t, for
// `evolution` in rad/s — octave k by θ_k = evolution·t·2^(2k/3). cs = {cos θ_0, sin θ_0,
// cos θ_1, …} in float, computed once per frame, so every voxel and every SIMD target uses
// the same numbers. `active` is false when nothing turns (evolution 0 or t = 0): then the
// noise is exactly the still improved noise, and callers pass no angles (nullptr).
struct FlowAngles {
    FlowAngles() = default;
    FlowAngles(double evolution, double t);
    bool active = false;
    std::array<float, 2 * kMaxOctaves> cs{};
    const float* data() const { return active ? cs.data() : nullptr; }
};

// Taxén (1999) §2.2.3, the Turbulence loop:
//   s = 1; while (s > pixelsize) { t += |Noise(q / s)| · s; s /= 2; }
// Returns the number of iterations for a pixel size measured in the noise domain
// (at least 1, at most kMaxOctaves).
int octavesForPixelSize(double pixelSize);

// Σ_{k<octaves} 2^-k: the bound on Turbulence (|Noise| ≤ 1).
double turbulenceBound(int octaves);

// Turbulence(q) = Σ_{k<octaves} |Noise(q · 2^k)| · 2^-k, q in double (see the header note).
// `flow` (FlowAngles::data(), may be nullptr): octave k is flow noise turned by θ_k.
float turbulence(const Noise& noise, const Vec3& q, int octaves, const float* flow = nullptr);

// Taxén (1999) eq. 2.47 for one ellipsoid: Turbulence(q) when it exceeds t, else 0.
// Stops early once the octaves still to come cannot lift the sum above t, so cells far
// under the threshold cost one or two octaves. Returns exactly turbulence() when > t.
float thresholdedTurbulence(const Noise& noise, const Vec3& q, int octaves, float t, const float* flow = nullptr);

// SIMD (noise_simd.cpp, Google Highway): out[i] = thresholdedTurbulence(noise, q_i, octaves, t[i])
// for i < count, bit for bit, several points per instruction (one point per float lane) on
// the best target the CPU supports. Every target, and the scalar path, gives the same bits.
void thresholdedTurbulenceBatch(const Noise& noise, const double* qx, const double* qy, const double* qz, const float* t,
                                int octaves, size_t count, float* out, const float* flow = nullptr);

// Which code the batch uses: for tests (each target forced in turn), benchmarks and the
// CLOUDBAKE_SIMD environment variable of `cloudbake` (a target name or "scalar").
struct SimdTarget {
    int64_t bits;      // Highway's HWY_* bit
    std::string name;  // "AVX2", "AVX3", ... (Highway's names)
};
constexpr int64_t kScalarPath = -1;
std::vector<SimdTarget> availableSimdTargets();  // compiled in and supported by this CPU, best first
void setSimdTarget(int64_t bits);                // a target's bits, kScalarPath, or 0 (the best; default)
bool setSimdTargetByName(const std::string& name);  // "scalar", "best"/"" or a target's name; false if unknown
std::string activeSimdTarget();                  // e.g. "AVX3 x16" (name and float lanes) or "scalar"

} // namespace cloudbake::bake
