// Properties of Noise() and Turbulence (Taxén 1999 §2.2.3; bake/noise.h).
#include "cloudbake/bake/noise.h"
#include "model/variation.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace cloudbake;
using namespace cloudbake::bake;

TEST(Noise, ValuesStayInMinusOneToOne)
{
    const Noise n(7);
    Rng rng(1);
    float lo = 0, hi = 0;
    for (int i = 0; i < 200000; ++i) {
        const float v = n(float(rng.uniform(0, 256)), float(rng.uniform(0, 256)), float(rng.uniform(0, 256)));
        ASSERT_GE(v, -1.0f);
        ASSERT_LE(v, 1.0f);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    // Gradient noise actually spans most of the range (not a constant).
    EXPECT_LT(lo, -0.5f);
    EXPECT_GT(hi, 0.5f);
}

TEST(Noise, IsZeroAtLatticePointsAndPeriodic256)
{
    const Noise n(3);
    EXPECT_EQ(n(5.0f, 17.0f, 200.0f), 0.0f);  // gradient noise vanishes on the integer lattice
    Rng rng(2);
    for (int i = 0; i < 1000; ++i) {
        // Quarter-integers are exact in float, so x and x + 256 hit the same fractions.
        const float x = float(std::floor(rng.uniform(0, 1024)) / 4), y = float(std::floor(rng.uniform(0, 1024)) / 4),
                    z = float(std::floor(rng.uniform(0, 1024)) / 4);
        EXPECT_EQ(n(x, y, z), n(x + 256.0f, y, z - 256.0f));
    }
}

TEST(Noise, SameSeedRepeatsOtherSeedDiffers)
{
    const Noise a(11), b(11), c(12);
    Rng rng(3);
    int differ = 0;
    for (int i = 0; i < 1000; ++i) {
        const float x = float(rng.uniform(0, 256)), y = float(rng.uniform(0, 256)), z = float(rng.uniform(0, 256));
        EXPECT_EQ(a(x, y, z), b(x, y, z));
        differ += std::fabs(a(x, y, z) - c(x, y, z)) > 1e-3f;
    }
    EXPECT_GT(differ, 900);
}

TEST(Turbulence, BoundedBySumOfAmplitudes)
{
    const Noise n(0);
    Rng rng(4);
    for (int octaves = 1; octaves <= kMaxOctaves; ++octaves) {
        const double bound = turbulenceBound(octaves);
        EXPECT_NEAR(bound, 2.0 - std::ldexp(1.0, 1 - octaves), 1e-12);
        for (int i = 0; i < 2000; ++i) {
            const Vec3 q = {rng.uniform(-1e6, 1e6), rng.uniform(-300, 300), rng.uniform(0, 1)};
            const float t = turbulence(n, q, octaves);
            ASSERT_GE(t, 0.0f);
            ASSERT_LE(t, bound * (1 + 1e-6)) << "octaves " << octaves;
        }
    }
}

TEST(Turbulence, ThresholdedEqualsDefinitionOfEq247)
{
    const Noise n(9);
    Rng rng(5);
    int above = 0;
    for (int i = 0; i < 50000; ++i) {
        const Vec3 q = {rng.uniform(0, 256), rng.uniform(0, 256), rng.uniform(0, 256)};
        const int octaves = 1 + int(rng.next() % 8);
        const float t = float(rng.uniform(0, 1.5));
        const float full = turbulence(n, q, octaves);
        const float expected = full > t ? full : 0.0f;
        ASSERT_EQ(thresholdedTurbulence(n, q, octaves, t), expected);
        above += full > t;
    }
    EXPECT_GT(above, 1000);  // both branches exercised
    EXPECT_LT(above, 49000);
}

TEST(Turbulence, OctaveCountFollowsThesisLoop)
{
    // s = 1, 1/2, ... while s > pixelsize.
    EXPECT_EQ(octavesForPixelSize(2.0), 1);  // never fewer than one octave
    EXPECT_EQ(octavesForPixelSize(1.0), 1);
    EXPECT_EQ(octavesForPixelSize(0.3), 2);   // 1, 0.5
    EXPECT_EQ(octavesForPixelSize(0.25), 2);  // 0.25 is not > 0.25
    EXPECT_EQ(octavesForPixelSize(10.0 / 350.0), 6);
    EXPECT_EQ(octavesForPixelSize(1e-300), kMaxOctaves);
    EXPECT_EQ(octavesForPixelSize(0.0), kMaxOctaves);
}

TEST(Turbulence, FarFromOriginEqualsOrigin)
{
    // 100 km out, shifted by a multiple of the period (102400 = 400 · 256): the double-reduced
    // coordinates are the same, so Turbulence agrees to float precision with all 12 octaves.
    const Noise n(1);
    Rng rng(6);
    const double shift = 102400.0;
    for (int i = 0; i < 5000; ++i) {
        const Vec3 q = {rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3)};
        const Vec3 far = {q[0] + shift, q[1] - shift, q[2] + 4 * shift};
        EXPECT_NEAR(turbulence(n, q, 12), turbulence(n, far, 12), 1e-5);
    }
}

TEST(Turbulence, NaiveFloatWouldLosePrecisionFarOut)
{
    // The reason for the reduction: float spacing at 102400 is 1/128, coarser than octave 8's
    // features. A point 1e-3 away must still change the noise at the finest octave.
    const Noise n(1);
    const Vec3 a = {102400.3, 5.2, 7.7}, b = {102400.3 + 1e-3, 5.2, 7.7};
    EXPECT_NE(turbulence(n, a, 12), turbulence(n, b, 12));
}
