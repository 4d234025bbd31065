// light/scatter_math.h (private to render/src) — the numbers of the multiple-scattering
// field's photons (light/scatter_field.h): their random streams, the spherical harmonics they
// deposit, phase sampling and moments, and the fixed point their deposits are summed in.
#pragma once

#include "light/scatter_field.h"
#include "cloudbake/format/scene.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/shading.h"
#include "cloudbake/vecmath.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace cloudbake::render::scatter {

constexpr double kPi = 3.14159265358979323846;
// Fixed point of the deposits: a photon's relative weight (≤ 1) times ρ/ρ_maj (≤ 1) in
// units of 2^-32; a cell can take 2^31 full deposits before its sum could overflow.
constexpr double kFixed = 4294967296.0;
// Per cell: the sun's and the sky's (mean channel) SH coefficients, the sky's RGB band 0.
constexpr int kAcc = 2 * kShCoeffs + 3;

// splitmix64 as a stream: one per photon, seeded by its index, so that no photon's numbers
// depend on which thread traces it or in what order.
struct Rng {
    uint64_t s;
    explicit Rng(uint64_t seed) : s(seed * 0xD1342543DE82EF95ULL + 0x2545F4914F6CDD1DULL) {}
    double next()
    {
        s += 0x9E3779B97F4A7C15ULL;
        uint64_t z = s;
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
        z ^= z >> 31;
        return double(z >> 11) * (1.0 / 9007199254740992.0);
    }
};

inline double frac(double x) { return x - std::floor(x); }

// The real spherical harmonics of bands 0 .. 3 at a unit direction (Sloan 2008's constants).
inline void shBasis(const Vec3& d, double y[kShCoeffs])
{
    static_assert(kShCoeffs == 16, "bands 0 to 3");
    const double x = d.x, yy = d.y, z = d.z;
    const double x2 = x * x, y2 = yy * yy, z2 = z * z;
    y[0] = 0.28209479177387814;
    y[1] = -0.48860251190291992 * yy;
    y[2] = 0.48860251190291992 * z;
    y[3] = -0.48860251190291992 * x;
    y[4] = 1.0925484305920792 * x * yy;
    y[5] = -1.0925484305920792 * yy * z;
    y[6] = 0.31539156525252005 * (3.0 * z2 - 1.0);
    y[7] = -1.0925484305920792 * x * z;
    y[8] = 0.54627421529603959 * (x2 - y2);
    y[9] = -0.59004358992664352 * yy * (3.0 * x2 - y2);
    y[10] = 2.8906114426405538 * x * yy * z;
    y[11] = -0.45704579946446572 * yy * (5.0 * z2 - 1.0);
    y[12] = 0.3731763325901154 * z * (5.0 * z2 - 3.0);
    y[13] = -0.45704579946446572 * x * (5.0 * z2 - 1.0);
    y[14] = 1.4453057213202769 * z * (x2 - y2);
    y[15] = -0.59004358992664352 * x * (x2 - 3.0 * y2);
}

// Two unit vectors orthogonal to n and to each other (Duff et al. 2017).
inline void basis(const Vec3& n, Vec3& a, Vec3& b)
{
    const double sign = std::copysign(1.0, n.z);
    const double p = -1.0 / (sign + n.z), q = n.x * n.y * p;
    a = Vec3{1.0 + sign * n.x * n.x * p, sign * q, -sign * n.x};
    b = Vec3{q, sign + n.y * n.y * p, -n.y};
}

// A new direction of travel after scattering from `in` with the phase function.
inline Vec3 samplePhase(format::PhaseFunction f, double g, const Vec3& in, Rng& rng)
{
    double mu;
    for (;;) {
        const double xi = rng.next();
        if (std::fabs(g) < 1e-4) {
            mu = 1.0 - 2.0 * xi;
        } else {
            const double s = (1.0 - g * g) / (1.0 - g + 2.0 * g * xi);
            mu = (1.0 + g * g - s * s) / (2.0 * g);
        }
        mu = std::min(1.0, std::max(-1.0, mu));
        // Cornette-Shanks is Henyey-Greenstein times (1 + μ²) up to a constant: accept with
        // probability (1 + μ²)/2.
        if (f != format::PhaseFunction::CornetteShanks || 2.0 * rng.next() < 1.0 + mu * mu) break;
    }
    const double phi = 2.0 * kPi * rng.next();
    const double st = std::sqrt(std::max(0.0, 1.0 - mu * mu));
    Vec3 a, b;
    basis(in, a, b);
    return normalize(a * (st * std::cos(phi)) + b * (st * std::sin(phi)) + in * mu);
}

// The phase function's Legendre moments a_l = 2π ∫ p(μ) P_l(μ) dμ (a_0 = 1): in-scattering
// multiplies a radiance field's band l by a_l (Funk-Hecke). Henyey-Greenstein's are g^l;
// the others by quadrature (midpoint, 4096 steps: smooth integrands).
inline void phaseMoments(format::PhaseFunction f, double g, double a[kShBands])
{
    constexpr int kSteps = 4096;
    double sum[kShBands] = {};
    for (int i = 0; i < kSteps; ++i) {
        const double mu = -1.0 + (i + 0.5) * (2.0 / kSteps);
        const double p = phase(f, g, mu) * 2.0 * kPi * (2.0 / kSteps);
        double Pl[kShBands + 1];
        Pl[0] = 1.0;
        Pl[1] = mu;
        for (int l = 1; l < kShBands; ++l) Pl[l + 1] = ((2 * l + 1) * mu * Pl[l] - l * Pl[l - 1]) / (l + 1);
        for (int l = 0; l < kShBands; ++l) sum[l] += p * Pl[l];
    }
    for (int l = 0; l < kShBands; ++l) a[l] = sum[l] / sum[0];
}

// Deposits go to the tracing thread's own integer sums, added up at the end: integer
// addition is associative, so the totals do not depend on which thread traced what.
inline void add(int64_t* acc, double v)
{
    const double x = v * kFixed;
    *acc += int64_t(x + (x >= 0 ? 0.5 : -0.5));
}

} // namespace cloudbake::render::scatter
