#include "cloudbake/render/shading.h"

#include <algorithm>
#include <cmath>

namespace cloudbake::render {

namespace {
double clamp01(double v) { return std::isfinite(v) ? std::min(1.0, std::max(0.0, v)) : 0.0; }
} // namespace

ShadingParams defaultShading() { return format::defaultScene().shading; }

double skyBlend(double s)
{
    // t(s) = (√m(s) − √m(−1)) / (√m(1) − √m(−1)), m(s) = (s + √(s² + w²)) / 2 (shading.h).
    const auto root = [](double x) { return std::sqrt(0.5 * (x + std::sqrt(x * x + kSkyHorizonWidth * kSkyHorizonWidth))); };
    static const double lo = root(-1.0), hi = root(1.0);
    if (!std::isfinite(s)) return 0.0;
    s = std::min(1.0, std::max(-1.0, s));
    return (root(s) - lo) / (hi - lo);
}

Vec3 skyRadiance(const Background& bg, const Vec3& d)
{
    if (!bg.gradient) return bg.color;
    return lerp(bg.horizon, bg.zenith, skyBlend(d.y));  // d.y: sin(elevation) of a unit direction
}

double baseShadowWeight(const ShadingParams& p, double alt)
{
    // Taxén eq. 3.20 with alt flipped: the text's intent is that the base (alt = 0) is shadowed.
    return std::pow(1.0 - clamp01(alt), std::max(0.0, p.a_e));
}

Vec3 shade(const ShadingParams& p, double o, double alt, const Vec3& I_bg)
{
    o = clamp01(o);
    // A ray that met no cloud: alt is 0, so a = 1 and the cloud terms below vanish exactly.
    if (o == 0.0 && alt == 0.0 && isFinite(p.I_c * p.k_c(0.0) + p.I_s * p.k_s(0.0)) && isFinite(p.I_l * p.a_k)) {
        const Vec3 I = I_bg * p.k_bg(0.0);
        return isFinite(I) ? I : Vec3{0, 0, 0};
    }
    // Eq. 3.16: weights of background, sunlit and shadowed colour by opacity (eq. 3.18 splines).
    const Vec3 cloud = p.I_c * p.k_c(o) + p.I_s * p.k_s(o);
    const double a = baseShadowWeight(p, alt);
    // Eq. 3.19 on the cloud's own light, I_l weighted by opacity (see shading.h).
    Vec3 I = I_bg * p.k_bg(o) + cloud * (1.0 - a) + p.I_l * (p.a_k * a * o);
    if (!isFinite(I)) I = Vec3{0, 0, 0};
    return I;
}

void toneMap(Image& img, double exposureStops)
{
    const double scale = std::exp2(exposureStops);
    for (size_t i = 0; i < img.rgba.size(); i += 4)
        for (size_t c = 0; c < 3; ++c) {
            const double x = double(img.rgba[i + c]);
            const double v = std::isfinite(x) && x > 0 ? scale * x : 0.0;
            // Linear up to the knee, then a soft shoulder to 1 (C¹ at the knee).
            constexpr double kKnee = 0.8, kRoom = 1.0 - kKnee;
            img.rgba[i + c] = float(v <= kKnee ? v : kKnee + kRoom * (1.0 - std::exp(-(v - kKnee) / kRoom)));
        }
}

Vec3 shadeShadowed(const ShadingParams& p, double o, double alt, double sunT, const Vec3& I_bg)
{
    o = clamp01(o);
    const Vec3 bgPart = I_bg * p.k_bg(o);
    const Vec3 cloudPart = shade(p, o, alt, Vec3{0, 0, 0});
    const double s = clamp01(p.cast_shadow_strength) * (1.0 - clamp01(sunT));
    Vec3 I = bgPart + cloudPart * (1.0 - s) + p.cast_shadow_color * (s * o);
    if (!isFinite(I)) I = Vec3{0, 0, 0};
    return I;
}

} // namespace cloudbake::render
