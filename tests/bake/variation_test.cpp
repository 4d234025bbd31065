// Variations of a template, Taxén (1999) eq. 2.50–2.55.
#include "model/variation.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace cloudbake;
using namespace cloudbake::bake;

namespace {
const std::vector<Ellipsoid> kCloud = {{{0, 1200, 0}, {700, 350, 500}},
                                       {{350, 1400, 100}, {400, 300, 350}},
                                       {{-300, 1100, -80}, {250, 200, 260}}};
}

TEST(Variation, StaysWithinHalfRadiusAndTenthRadius)
{
    // |x' − x| ≤ 0.5·a (eq. 2.50–2.52) and |a' − a| ≤ 0.1·a (eq. 2.53–2.55), for many seeds.
    double maxPos = 0, maxRad = 0;
    for (uint64_t seed = 0; seed < 2000; ++seed) {
        const auto v = varyEllipsoids(kCloud, VariationFactors{}, seed);
        ASSERT_EQ(v.size(), kCloud.size());
        for (size_t i = 0; i < v.size(); ++i)
            for (size_t k = 0; k < 3; ++k) {
                const double a = kCloud[i].radii[k];
                const double dp = std::fabs(v[i].center[k] - kCloud[i].center[k]) / a;
                const double dr = std::fabs(v[i].radii[k] - a) / a;
                ASSERT_LE(dp, 0.5 + 1e-12);
                ASSERT_LE(dr, 0.1 + 1e-12);
                maxPos = std::max(maxPos, dp);
                maxRad = std::max(maxRad, dr);
            }
    }
    // The bounds are reached, not just respected: the draws span random(-1, 1).
    EXPECT_GT(maxPos, 0.49);
    EXPECT_GT(maxRad, 0.099);
}

TEST(Variation, CustomFactorsScaleTheBounds)
{
    const VariationFactors f{0.2, 0.05};
    for (uint64_t seed = 0; seed < 500; ++seed) {
        const auto v = varyEllipsoids(kCloud, f, seed);
        for (size_t i = 0; i < v.size(); ++i)
            for (size_t k = 0; k < 3; ++k) {
                const double a = kCloud[i].radii[k];
                ASSERT_LE(std::fabs(v[i].center[k] - kCloud[i].center[k]), 0.2 * a * (1 + 1e-12));
                ASSERT_LE(std::fabs(v[i].radii[k] - a), 0.05 * a * (1 + 1e-12));
            }
    }
}

TEST(Variation, SameSeedRepeatsOtherSeedDiffers)
{
    const auto a = varyEllipsoids(kCloud, VariationFactors{}, 42);
    const auto b = varyEllipsoids(kCloud, VariationFactors{}, 42);
    const auto c = varyEllipsoids(kCloud, VariationFactors{}, 43);
    int differ = 0;
    for (size_t i = 0; i < a.size(); ++i)
        for (size_t k = 0; k < 3; ++k) {
            EXPECT_EQ(a[i].center[k], b[i].center[k]);
            EXPECT_EQ(a[i].radii[k], b[i].radii[k]);
            differ += a[i].center[k] != c[i].center[k];
            differ += a[i].radii[k] != c[i].radii[k];
        }
    EXPECT_EQ(differ, 18);
}

TEST(Variation, RngIsUniformInRange)
{
    Rng rng(7);
    double sum = 0;
    for (int i = 0; i < 100000; ++i) {
        const double u = rng.uniform(-1, 1);
        ASSERT_GE(u, -1.0);
        ASSERT_LT(u, 1.0);
        sum += u;
    }
    EXPECT_NEAR(sum / 100000, 0.0, 0.01);  // mean of U(-1, 1) is 0; 0.01 ≈ 5.5 standard errors
}
