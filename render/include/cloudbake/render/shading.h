// cloudbake/render/shading.h — Taxén (1999) §3.2.2, the ontogenetic shading model.
//
// Parameters (scene file `shading` object, read by cloudbake::format with the defaults of its
// key table, format/keys.h; CLI --kappa overrides kappa):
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
// normalized over the world box in y of each sample's cloud (light.h: 26-connected active
// leaves; a grid of one cloud uses the grid's active box, as before the light). Eq. 3.19 is applied to the
// cloud's own light, with I_l weighted by the opacity o:
//     I = k_bg(o)·I_bg + (1 − a)·(k_c(o)·I_c + k_s(o)·I_s) + a_k·a·o·I_l
// so the background seen through thin cloud is not darkened, the result at o = 1 is
// exactly eq. 3.19 applied to eq. 3.16 (k_bg(1) = 0), and with I_bg = 0 the colour is
// premultiplied by the opacity (what --transparent writes).
//
// Cast shadows (shading keys cast_shadows, cast_shadow_color, cast_shadow_strength,
// cast_shadow_mode — the mean along the ray, or the thesis's boundary point; flag
// --shadows on|off): shadeShadowed() below, with T̄ from the light pass (light.h, marcher.h).
//
// The physical model (shading.model "physical", --lighting physical; keys albedo,
// anisotropy_u, phase, exposure): the sun's single scattering through its light pass with
// the true phase function (g from eq. 3.14-3.15), everything else — the sun's higher orders
// and all sky light — from a photon-traced multiple-scattering field (light/scatter_field.h),
// integrated with Hillaire's (2015) energy-conserving step; the equations are at Lighting in
// marcher.h. PNG output goes through toneMap() below; EXR stays linear radiance.
#pragma once

#include "cloudbake/format/scene.h"
#include "cloudbake/render/image.h"
#include "cloudbake/vecmath.h"

namespace cloudbake::render {

// Eq. 3.18, the weighting splines (format/scene.h holds the evaluation with the numbers).
using format::Hermite;
using ShadingParams = format::Shading;
using format::Background;

// The shading parameters with every default of the format (the scene file's "shading": {}).
ShadingParams defaultShading();

// The background's radiance along a ray: the constant colour, or the sky gradient
// mix(horizon, zenith, t(s)) by s = sin(elevation) of the ray, with
//     t(s) = (√m(s) − √m(−1)) / (√m(1) − √m(−1)),   m(s) = (s + √(s² + w²)) / 2,
// w = kSkyHorizonWidth. m is a smooth max(s, 0), so t follows √(sin elevation) above the
// horizon (the sky whitens towards it) and fades to the horizon colour within a few
// degrees below it, with no kink at the horizon (√ alone has an infinite slope there,
// which drew a line behind every cloud). t(−1) = 0, t(1) = 1; t(0) ≈ 0.11.
// The add-on's world (python/cloudbake_blender/scene_setup.py) and the POV-Ray export's
// sky_sphere evaluate the same t.
constexpr double kSkyHorizonWidth = 0.03;  // in sin(elevation): about 1.7 degrees
double skyBlend(double sinElevation);
Vec3 skyRadiance(const Background& bg, const Vec3& rayDir);

// The colour of one eye ray (eq. 3.16, 3.19, 3.20) from its opacity o ∈ [0, 1] and its
// normalized mean altitude alt ∈ [0, 1]. Clamps its inputs; never returns NaN.
Vec3 shade(const ShadingParams& p, double o, double alt, const Vec3& I_bg);

// The same with cast shadows (chapter 5's extension, made per ray): T̄ ∈ [0, 1] is the
// opacity-weighted mean sun transmittance along the eye ray (marcher.h), s = strength·(1 − T̄),
//     I = k_bg(o)·I_bg + (1 − s)·[(1 − a)·(k_c(o)·I_c + k_s(o)·I_s) + a_k·a·o·I_l] + s·o·I_shadow
// (I_shadow = cast_shadow_color). T̄ = 1 gives shade() exactly.
Vec3 shadeShadowed(const ShadingParams& p, double o, double alt, double sunT, const Vec3& I_bg);

// The physical model's PNG tone curve on linear radiance x (colour channels; alpha kept):
// v = 2^exposure · x; v' = v up to the knee 0.8, above it 0.8 + 0.2·(1 − exp(−(v − 0.8)/0.2))
// (a soft shoulder, C¹ at the knee, never reaching 1), then the PNG writer's sRGB encoding.
// The sky keeps its colours; only highlights (silver linings) are compressed. EXR stays linear.
void toneMap(Image& img, double exposureStops);

// a of eq. 3.20 as implemented (intent: darker bases): (1 − alt)^a_e.
double baseShadowWeight(const ShadingParams& p, double alt);

} // namespace cloudbake::render
