// Improved Perlin noise (Perlin 2002) with a seeded permutation, and Turbulence (Taxén 1999 §2.2.3).
#include "cloudbake/bake/noise.h"

#include "cloudbake/rng.h"

#include <algorithm>
#include <cmath>

namespace cloudbake::bake {
namespace {

// floor() without a libm call (x86-64's baseline SSE2 has no rounding instruction).
inline int fastFloor(float x)
{
    const int i = int(x);
    return i - (x < float(i));
}

inline float fade(float t) { return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f); }
inline float lerp(float t, float a, float b) { return a + t * (b - a); }

// Perlin 2002: the 12 cube-edge gradients (4 repeated), selected by the low 4 bits of the
// hash. As a table, grad = g·(x, y, z) with components in {-1, 0, 1}: the products are exact,
// so this equals the reference's branchy u ± v bit for bit, with fewer instructions.
struct Gradient {
    float x, y, z;
};
constexpr Gradient kGrad[16] = {{1, 1, 0},  {-1, 1, 0},  {1, -1, 0}, {-1, -1, 0}, {1, 0, 1},  {-1, 0, 1},
                                {1, 0, -1}, {-1, 0, -1}, {0, 1, 1},  {0, -1, 1},  {0, 1, -1}, {0, -1, -1},
                                {1, 1, 0},  {0, -1, 1},  {-1, 1, 0}, {0, -1, -1}};

inline float grad(int hash, float x, float y, float z)
{
    const Gradient& g = kGrad[hash & 15];
    return g.x * x + g.y * y + g.z * z;
}

// Flow noise (Perlin & Neyret 2001, rotating gradients): each corner's gradient g turns in
// the plane of g and its partner g⊥, the cube edge of the same plane perpendicular to it
// (Perlin's select form g·d = s_u·u + s_v·v gives g⊥·d = s_u·u − s_v·v), by an angle θ
// common to the octave: g(θ) = cos θ·g + sin θ·σ·g⊥, with the sense σ = ±1 from bit 4 of
// the hash. |g(θ)| = |g| = √2 for every θ, so the noise keeps its statistics while it
// changes; θ = 0 is exactly the improved noise above.
constexpr Gradient kGradPerp[16] = {{1, -1, 0}, {-1, -1, 0}, {1, 1, 0},  {-1, 1, 0},  {1, 0, -1}, {-1, 0, -1},
                                    {1, 0, 1},  {-1, 0, 1},  {0, 1, -1}, {0, -1, -1}, {0, 1, 1},  {0, -1, 1},
                                    {-1, 1, 0}, {0, -1, -1}, {1, 1, 0},  {0, -1, 1}};

inline float flowGrad(int hash, float x, float y, float z, float c, float s)
{
    const Gradient& g = kGradPerp[hash & 15];
    float perp = g.x * x + g.y * y + g.z * z;
    if (hash & 16) perp = -perp;
    return c * grad(hash, x, y, z) + s * perp;
}

// Reduce x modulo the noise period in double. Exact: x/256 and 256·floor(x/256) are exact
// (powers of two), and the difference is a multiple of ulp(x) smaller than 256.
inline double reducePeriod(double x)
{
    constexpr double P = Noise::kPeriod;
    double r = x - P * std::floor(x * (1.0 / P));
    if (r >= P) r -= P;  // guards x slightly below a multiple of 256 after rounding
    if (r < 0.0) r = 0.0;
    return r;
}

} // namespace

Noise::Noise(uint64_t seed) : mSeed(seed)
{
    // Fisher–Yates shuffle of 0..255 with a portable generator (std::shuffle is not portable).
    std::array<uint8_t, 256> p{};
    for (int i = 0; i < 256; ++i) p[size_t(i)] = uint8_t(i);
    Rng rng(mixSeeds(seed, 0x6e6f697365ULL /* "noise" */));
    for (int i = 255; i > 0; --i) {
        const int j = int(rng.next() % uint64_t(i + 1));
        std::swap(p[size_t(i)], p[size_t(j)]);
    }
    for (int i = 0; i < 512; ++i) mPerm[size_t(i)] = p[size_t(i & 255)];
    for (int i = 0; i < 512; ++i) mPairs[size_t(i)] = int32_t(p[size_t(i & 255)]) | int32_t(p[size_t((i + 1) & 255)]) << 16;
}

namespace {
// The noise itself, inlined into the Turbulence loops (a call per octave costs ~10%): the
// lattice and its interpolation, with the corner gradients from `gradient(hash, x, y, z)`.
template <typename Gradient>
__attribute__((always_inline)) inline float latticeNoise(const uint8_t* p, float x, float y, float z, Gradient gradient)
{
    // Callers pass coordinates reduced to [0, 256); far larger ones would overflow int.
    const int ix = fastFloor(x), iy = fastFloor(y), iz = fastFloor(z);
    const int X = ix & 255, Y = iy & 255, Z = iz & 255;
    x -= float(ix);
    y -= float(iy);
    z -= float(iz);
    const float u = fade(x), v = fade(y), w = fade(z);
    const int A = p[X] + Y, AA = p[A] + Z, AB = p[A + 1] + Z;
    const int B = p[X + 1] + Y, BA = p[B] + Z, BB = p[B + 1] + Z;
    const float n = lerp(w,
                         lerp(v, lerp(u, gradient(p[AA], x, y, z), gradient(p[BA], x - 1, y, z)),
                              lerp(u, gradient(p[AB], x, y - 1, z), gradient(p[BB], x - 1, y - 1, z))),
                         lerp(v, lerp(u, gradient(p[AA + 1], x, y, z - 1), gradient(p[BA + 1], x - 1, y, z - 1)),
                              lerp(u, gradient(p[AB + 1], x, y - 1, z - 1), gradient(p[BB + 1], x - 1, y - 1, z - 1))));
    // The raw function peaks slightly above 1 (≈1.04); clamp so |Noise| ≤ 1 holds exactly.
    return std::clamp(n, -1.0f, 1.0f);
}

__attribute__((always_inline)) inline float improvedNoise(const uint8_t* p, float x, float y, float z)
{
    return latticeNoise(p, x, y, z, [](int h, float gx, float gy, float gz) { return grad(h, gx, gy, gz); });
}

// improvedNoise() with flowGrad(): the gradients turned by θ (c = cos θ, s = sin θ).
__attribute__((always_inline)) inline float flowNoise(const uint8_t* p, float x, float y, float z, float c, float s)
{
    return latticeNoise(p, x, y, z, [c, s](int h, float gx, float gy, float gz) { return flowGrad(h, gx, gy, gz, c, s); });
}

} // namespace

float Noise::operator()(float x, float y, float z) const { return improvedNoise(mPerm.data(), x, y, z); }

float Noise::flow(float x, float y, float z, float c, float s) const { return flowNoise(mPerm.data(), x, y, z, c, s); }

FlowAngles::FlowAngles(double evolution, double t)
{
    // Octave k turns 2^(2k/3) times as fast as octave 0: Kolmogorov's eddies of size ℓ turn
    // over in a time ∝ ℓ^(2/3), so fine detail boils faster than the big lumps.
    active = evolution > 0.0 && t != 0.0;
    for (int k = 0; k < kMaxOctaves; ++k) {
        const double theta = active ? evolution * t * std::exp2(2.0 * k / 3.0) : 0.0;
        cs[size_t(2 * k)] = float(std::cos(theta));
        cs[size_t(2 * k + 1)] = float(std::sin(theta));
    }
}

int octavesForPixelSize(double pixelSize)
{
    // Taxén (1999) §2.2.3: s = 1, 1/2, 1/4, ... while s > pixelsize.
    if (!(pixelSize > 0.0)) return kMaxOctaves;  // NaN or 0: the finest we allow
    int octaves = 0;
    double s = 1.0;
    while (s > pixelSize && octaves < kMaxOctaves) {
        ++octaves;
        s *= 0.5;
    }
    return std::max(octaves, 1);  // a voxel larger than the noise's feature still gets one octave
}

double turbulenceBound(int octaves)
{
    // Σ_{k<K} 2^-k = 2 − 2^(1−K), from a table (no libm call in the inner loop).
    static const auto table = [] {
        std::array<double, kMaxOctaves + 1> t{};
        double sum = 0.0, s = 1.0;
        for (int k = 0; k <= kMaxOctaves; ++k) {
            t[size_t(k)] = sum;
            sum += s;
            s *= 0.5;
        }
        return t;
    }();
    return table[size_t(std::clamp(octaves, 0, kMaxOctaves))];
}

namespace {

// Octave k's coordinates: (q · 2^k) mod 256, from q already reduced mod 256. Exact in double.
struct OctaveCoords {
    double r[3];
    explicit OctaveCoords(const Vec3& q) : r{reducePeriod(q[0]), reducePeriod(q[1]), reducePeriod(q[2])} {}
    // From octave k to k + 1: double (exact) and subtract the period once (exact, 2r < 512).
    void next()
    {
        for (double& c : r) {
            c *= 2.0;
            c -= c >= double(Noise::kPeriod) ? double(Noise::kPeriod) : 0.0;
        }
    }
    float noise(const uint8_t* perm) const { return improvedNoise(perm, float(r[0]), float(r[1]), float(r[2])); }
    // Octave k of an evolving field: flow noise with octave k's angle (flow = FlowAngles::cs).
    float noise(const uint8_t* perm, const float* flow, int k) const
    {
        if (!flow) return noise(perm);
        return flowNoise(perm, float(r[0]), float(r[1]), float(r[2]), flow[2 * k], flow[2 * k + 1]);
    }
};

} // namespace

float turbulence(const Noise& noise, const Vec3& q, int octaves, const float* flow)
{
    // t += |Noise(q / s)| · s with s = 2^-k: q / s = q · 2^k.
    OctaveCoords c(q);
    float t = 0.0f, s = 1.0f;
    for (int k = 0; k < octaves; ++k) {
        if (k > 0) c.next();
        t += std::fabs(c.noise(noise.perm(), flow, k)) * s;
        s *= 0.5f;
    }
    return t;
}

float thresholdedTurbulence(const Noise& noise, const Vec3& q, int octaves, float t, const float* flow)
{
    OctaveCoords c(q);
    const uint8_t* perm = noise.perm();
    float sum = 0.0f, s = 1.0f;
    // Amplitude still to come, this octave included: Σ_{j=k}^{K-1} 2^-j (exact for K ≤ 24,
    // and enlarged by 1e-4 below so rounding never drops a value above t).
    float remaining = float(turbulenceBound(octaves));
    for (int k = 0; k < octaves; ++k) {
        if (k > 0) c.next();
        if (sum + remaining * 1.0001f <= t) return 0.0f;  // cannot exceed t any more
        sum += std::fabs(c.noise(perm, flow, k)) * s;
        remaining -= s;
        s *= 0.5f;
    }
    return sum > t ? sum : 0.0f;
}

} // namespace cloudbake::bake
