// cloudbake/render/shading.h — Taxén (1999) §3.2.2, the ontogenetic shading model.
//
// Parameters (scene file `shading` object; CLI --kappa overrides kappa):
//   kappa   κ of eq. 3.17, extinction per world unit of length per unit of density
//           [1/m for metre grids]. Default 0.01: our baked clouds have densities of about
//           0.5–1.5 inside and are hundreds of metres deep, so the optical depth through
//           a cloud's core is several (opaque) and its wispy edges stay translucent.
//   k_bg, k_c, k_s   weighting functions of opacity o (eq. 3.16), each a cubic Hermite
//           spline (eq. 3.18) given as {p0, p1, r0, r1}: values at o = 0 and o = 1 and
//           slopes there. Defaults: background fades out linearly (1,0,-1,-1); the sunlit
//           colour rises quickly and dominates thick cloud (0,0.8,2.0,0); the shadow colour
//           fills in the thickest parts (0,0.2,0,0.6).
//   I_c     sunlit cloud colour, linear RGB (default 1, 1, 1: white).
//   I_s     shadowed cloud colour (default 0.55, 0.60, 0.70: blue-grey).
//   I_l     base-shadow colour of eq. 3.19 (default 0.42, 0.45, 0.52).
//   a_k     base-shadow strength of eq. 3.19 (default 0.8).
//   a_e     base-shadow exponent of eq. 3.20 (default 3: only the lowest part darkens).
//
// Base shadow (eq. 3.19–3.20). As printed, a = alt^a_e with alt = 0 at the bottom would
// darken the top; the text says the lower parts are in shadow, so this implements the
// intent: a = (1 − alt)^a_e, where alt ∈ [0, 1] is the ray's mean altitude (see marcher.h)
// normalized over the grid's world-space active box in y. Eq. 3.19 is applied to the
// cloud's own light, with I_l weighted by the opacity o:
//     I = k_bg(o)·I_bg + (1 − a)·(k_c(o)·I_c + k_s(o)·I_s) + a_k·a·o·I_l
// so the background seen through thin cloud is not darkened, the result at o = 1 is
// exactly eq. 3.19 applied to eq. 3.16 (k_bg(1) = 0), and with I_bg = 0 the colour is
// premultiplied by the opacity (what --transparent writes).
#pragma once

#include "cloudbake/render/vec3.h"

namespace cloudbake::render {

// Eq. 3.18: k(t) = (2t³ − 3t² + 1)p0 + (−2t³ + 3t²)p1 + (t³ − 2t² + t)r0 + (t³ − t²)r1
struct Hermite {
    double p0 = 0, p1 = 0, r0 = 0, r1 = 0;
    double operator()(double t) const
    {
        const double t2 = t * t, t3 = t2 * t;
        return (2 * t3 - 3 * t2 + 1) * p0 + (-2 * t3 + 3 * t2) * p1 + (t3 - 2 * t2 + t) * r0 + (t3 - t2) * r1;
    }
    double derivative(double t) const
    {
        const double t2 = t * t;
        return (6 * t2 - 6 * t) * p0 + (-6 * t2 + 6 * t) * p1 + (3 * t2 - 4 * t + 1) * r0 + (3 * t2 - 2 * t) * r1;
    }
};

constexpr double kDefaultKappa = 0.01;  // 1/m per unit density (CONVENTIONS.md)

struct ShadingParams {
    double kappa = kDefaultKappa;
    Hermite k_bg{1.0, 0.0, -1.0, -1.0};
    Hermite k_c{0.0, 0.8, 2.0, 0.0};
    Hermite k_s{0.0, 0.2, 0.0, 0.6};
    Vec3 I_c{1.0, 1.0, 1.0};
    Vec3 I_s{0.55, 0.60, 0.70};
    Vec3 I_l{0.42, 0.45, 0.52};
    double a_k = 0.8;
    double a_e = 3.0;
};

// The background: a sky gradient by the ray's elevation (horizon colour at and below the
// horizon, zenith colour straight up, blended by sqrt(sin elevation)) or a constant colour.
struct Background {
    bool gradient = true;
    Vec3 zenith{0.16, 0.34, 0.72};
    Vec3 horizon{0.58, 0.70, 0.88};
    Vec3 color{0.4, 0.55, 0.8};  // when !gradient
    Vec3 radiance(const Vec3& rayDir) const;
};

// The colour of one eye ray (eq. 3.16, 3.19, 3.20) from its opacity o ∈ [0, 1] and its
// normalized mean altitude alt ∈ [0, 1]. Clamps its inputs; never returns NaN.
Vec3 shade(const ShadingParams& p, double o, double alt, const Vec3& I_bg);

// a of eq. 3.20 as implemented (intent: darker bases): (1 − alt)^a_e.
double baseShadowWeight(const ShadingParams& p, double alt);

} // namespace cloudbake::render
