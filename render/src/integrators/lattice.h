// lattice.h — the sample lattice both lighting models march along a ray (marcher.h): the
// walk over the DDA's spans that takes each sample once (integrators/marcher.cpp).
#pragma once

#include "integrators/traversal.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace cloudbake::render {

// The sample lattice both models march (marcher.h): t_k = (k + ½)·step inside the widened span
// [ta − kSpanPadding, tb + kSpanPadding), a lattice index never sampled twice where widened
// spans overlap (kNext: the first index not yet sampled), empty, negative and NaN samples
// skipped. visit(k, t, p, rho) takes each sample with rho > 0 and returns false to stop the
// ray (then so does the walker). `g` is what looks the density up: a GridSampler, or a
// DensityLookup (motion.h) that moves the lookup back along the velocity.
template <typename Sampler, typename Visit>
inline bool walkLattice(Sampler& g, const double o[3], const double dir[3], double step, double ta, double tb, double& kNext,
                        uint64_t& samples, Visit&& visit)
{
    const double s0 = std::max(0.0, ta - kSpanPadding), s1 = tb + kSpanPadding;
    double k = std::max(kNext, std::ceil(s0 / step - 0.5));
    for (double t = (k + 0.5) * step; t < s1; k += 1.0, t = (k + 0.5) * step) {
        ++samples;
        const double p[3] = {o[0] + t * dir[0], o[1] + t * dir[1], o[2] + t * dir[2]};
        const float rho = g.sample(p);
        if (!(rho > 0.f)) continue;  // empty, negative or NaN
        if (!visit(k, t, p, rho)) return false;
    }
    kNext = k;
    return true;
}

} // namespace cloudbake::render
