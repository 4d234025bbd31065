// Unit tests of the ontogenetic shading model (render/src/shading.cpp): Taxén (1999)
// eq. 3.16, 3.18–3.20 against analytic truth.
#include "cloudbake/render/shading.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

using namespace cloudbake;
using namespace cloudbake::render;

namespace {
double luminance(const Vec3& c) { return 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z; }
} // namespace

// Eq. 3.18: the spline's ends are p0 and p1, its end slopes r0 and r1.
TEST(Hermite, HitsEndValuesAndSlopes)
{
    for (const Hermite h : {Hermite{0.2, 0.9, -1.5, 3.0}, Hermite{1, 0, -1, -1}, defaultShading().k_c, defaultShading().k_s}) {
        EXPECT_NEAR(h(0.0), h.p0, 1e-12);
        EXPECT_NEAR(h(1.0), h.p1, 1e-12);
        EXPECT_NEAR(h.derivative(0.0), h.r0, 1e-12);
        EXPECT_NEAR(h.derivative(1.0), h.r1, 1e-12);
        // The derivative is the spline's: check it by central differences mid-way.
        const double eps = 1e-6;
        EXPECT_NEAR(h.derivative(0.37), (h(0.37 + eps) - h(0.37 - eps)) / (2 * eps), 1e-6);
    }
}

// Eq. 3.19–3.20 as intended: the base (alt = 0) darkens, the top (alt = 1) is untouched.
TEST(BaseShadow, DarkensBasesNotTops)
{
    const ShadingParams p = defaultShading();
    ShadingParams off = p;
    off.a_k = 0.0;
    const Vec3 sky{0.3, 0.5, 0.8};
    for (double o : {0.3, 0.7, 1.0}) {
        const Vec3 top = shade(p, o, 1.0, sky), base = shade(p, o, 0.0, sky), mid = shade(p, o, 0.5, sky);
        const Vec3 none = shade(off, o, 1.0, sky);
        EXPECT_NEAR(luminance(top), luminance(none), 1e-12) << "o " << o;
        EXPECT_LT(luminance(base), luminance(top) - 0.02) << "o " << o;
        EXPECT_LE(luminance(base), luminance(mid));
        EXPECT_LE(luminance(mid), luminance(top));
    }
    EXPECT_DOUBLE_EQ(baseShadowWeight(p, 1.0), 0.0);
    EXPECT_DOUBLE_EQ(baseShadowWeight(p, 0.0), 1.0);
    // Transparent air is not darkened: o = 0 shows the background whatever the altitude.
    EXPECT_NEAR(luminance(shade(p, 0.0, 0.0, sky)), luminance(sky), 1e-12);
}

TEST(Shading, NeverNaN)
{
    const ShadingParams p = defaultShading();
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    for (double o : {nan, inf, -inf, -1.0, 2.0})
        for (double alt : {nan, inf, -inf, 0.5}) EXPECT_TRUE(isFinite(shade(p, o, alt, {0.2, 0.3, 0.4})));
}
