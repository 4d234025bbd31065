// Properties of ρ(p), Taxén (1999) eq. 2.47–2.49, with explicit tolerances.
#include "cloudbake/bake/density.h"
#include "model/variation.h"
#include "test_helpers.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace cloudbake;
using namespace cloudbake::bake;
using cloudbake::bake::testing::makeField;
using cloudbake::bake::testing::makeTemplate;

namespace {

const std::vector<Ellipsoid> kTwo = {{{0, 1200, 0}, {700, 350, 500}}, {{350, 1400, 100}, {400, 300, 350}}};

bool insideAny(const DensityField& f, const Vec3& p)
{
    for (const auto& e : f.ellipsoids()) {
        const Vec3 P = e.normalized(p);
        if (P[0] * P[0] + P[1] * P[1] + P[2] * P[2] < 1.0) return true;
    }
    return false;
}

Vec3 randomIn(Rng& rng, const Vec3& lo, const Vec3& hi)
{
    return {rng.uniform(lo[0], hi[0]), rng.uniform(lo[1], hi[1]), rng.uniform(lo[2], hi[2])};
}

} // namespace

TEST(Density, ZeroOutsideEveryEllipsoid)
{
    const Template t = makeTemplate(kTwo);
    const DensityField f = makeField(t, 10.0);
    Rng rng(1);
    int outside = 0;
    for (int i = 0; i < 100000; ++i) {
        Vec3 lo = f.boxMin(), hi = f.boxMax();
        for (int k = 0; k < 3; ++k) lo[size_t(k)] -= 200, hi[size_t(k)] += 200;
        const Vec3 p = randomIn(rng, lo, hi);
        if (insideAny(f, p)) continue;
        ++outside;
        ASSERT_EQ(f.density(p), 0.0f);
    }
    EXPECT_GT(outside, 10000);
}

TEST(Density, ZeroWhereTurbulenceIsUnderThresholdElseTurbulence)
{
    Template t = makeTemplate({{{0, 1200, 0}, {700, 350, 500}}});
    t.density_scale = 1.0;
    const DensityField f = makeField(t, 10.0);
    const FieldEllipsoid& e = f.ellipsoids()[0];
    Rng rng(2);
    int zero = 0, dense = 0;
    for (int i = 0; i < 50000; ++i) {
        const Vec3 p = randomIn(rng, e.boxMin, e.boxMax);
        const Vec3 P = e.normalized(p);
        const double r2 = P[0] * P[0] + P[1] * P[1] + P[2] * P[2];
        if (r2 >= 1.0) continue;
        const Vec3 q = {P[0] + e.center[0], P[1] + e.center[1], P[2] + e.center[2]};  // eq. 2.47, scale 1
        const float T = turbulence(f.noises()[0], q, e.octaves);
        const float th = float(0.6 * r2);  // eq. 2.48 with t_B = 0.6, n = 2
        if (T <= th) {
            ++zero;
            ASSERT_EQ(f.density(p), 0.0f);
        } else {
            ++dense;
            ASSERT_NEAR(f.density(p), T, 1e-6);
        }
    }
    EXPECT_GT(zero, 1000);
    EXPECT_GT(dense, 1000);
}

TEST(Density, ThresholdEqualsTBOnTheBoundary)
{
    for (const double n : {0.0, 0.5, 1.0, 2.0, 3.7}) {
        Template t = makeTemplate({{{0, 0, 0}, {100, 50, 80}}});
        t.threshold = {0.45, n};
        const DensityField f = makeField(t, 5.0);
        const FieldEllipsoid& e = f.ellipsoids()[0];
        EXPECT_EQ(e.thresholdAt(1.0), 0.45f) << "n = " << n;  // eq. 2.48 at ‖P‖ = 1
        if (n > 0) {
            EXPECT_EQ(e.thresholdAt(0.0), 0.0f);
            EXPECT_NEAR(e.thresholdAt(0.25), 0.45 * std::pow(0.5, n), 1e-6);
        }
    }
    // Just inside the boundary ρ is non-zero only where Turbulence exceeds ≈ t_B.
    Template t = makeTemplate({{{0, 0, 0}, {100, 50, 80}}});
    const DensityField f = makeField(t, 5.0);
    Rng rng(3);
    for (int i = 0; i < 20000; ++i) {
        Vec3 d = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
        const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        if (len < 1e-3) continue;
        const double r = 0.99999 / len;
        const Vec3 p = {d[0] * r * 100, d[1] * r * 50, d[2] * r * 80};
        const float rho = f.density(p);
        if (rho > 0) {
            ASSERT_GT(rho, 0.6f * 0.99998f - 1e-6f);
        }
    }
}

TEST(Density, SumsOverlappingEllipsoidsEq249)
{
  for (const NoiseSpace space : {NoiseSpace::Ellipsoid, NoiseSpace::World}) {
    Template t = makeTemplate(kTwo);
    t.noise.space = space;  // world space shares one Turbulence per voxel: still exactly Σ ρ_i
    t.density_scale = 2.5;
    const DensityField f = makeField(t, 10.0);
    Rng rng(4);
    int both = 0;
    for (int i = 0; i < 20000; ++i) {
        const Vec3 p = randomIn(rng, f.boxMin(), f.boxMax());
        const float c0 = f.contribution(0, p), c1 = f.contribution(1, p);
        ASSERT_EQ(f.density(p), c0 + c1);
        both += c0 > 0 && c1 > 0;
    }
    EXPECT_GT(both, 100);
  }
}

TEST(Density, OctavesComeFromVoxelSizeInNoiseDomain)
{
    Template t = makeTemplate({{{0, 0, 0}, {700, 350, 500}}});
    EXPECT_EQ(makeField(t, 10.0).ellipsoids()[0].octaves, octavesForPixelSize(10.0 / 350.0));
    EXPECT_EQ(makeField(t, 10.0).ellipsoids()[0].octaves, 6);
    EXPECT_EQ(makeField(t, 40.0).ellipsoids()[0].octaves, 4);
    t.noise.space = NoiseSpace::World;
    t.noise.feature_size = 320.0;
    EXPECT_EQ(makeField(t, 10.0).ellipsoids()[0].octaves, octavesForPixelSize(10.0 / 320.0));
    t.noise.octaves = 8;  // fixed by the template
    EXPECT_EQ(makeField(t, 10.0).ellipsoids()[0].octaves, 8);
}

// "The same" far from the origin: translate the template by T, a multiple of the voxel size
// (so voxels land on the same relative positions) and of the noise period in noise units
// (256 in ellipsoid space, where the offset c_i moves by T; 256·feature_size in world space).
// Then ρ(p + T) for the translated cloud must equal ρ(p) for the original, up to 1e-5.
class FarFromOrigin : public ::testing::TestWithParam<NoiseSpace> {};

TEST_P(FarFromOrigin, DensityEqualsDensityAtOrigin)
{
    Template t = makeTemplate(kTwo);
    t.noise.space = GetParam();
    t.noise.feature_size = 100.0;  // 102400 / 100 = 1024 = 4 · 256
    const double vs = 10.0;
    const Vec3 T = {102400.0, 0.0, -102400.0};
    const DensityField near = makeField(t, vs), far = makeField(t, vs, T);
    Rng rng(5);
    int dense = 0;
    double maxDiff = 0;
    for (int i = 0; i < 40000; ++i) {
        // Voxel positions index · voxel_size, as the baker evaluates them.
        const Vec3 idx = {std::floor(rng.uniform(-80, 80)), std::floor(rng.uniform(80, 180)), std::floor(rng.uniform(-60, 60))};
        const Vec3 p = {idx[0] * vs, idx[1] * vs, idx[2] * vs};
        const Vec3 pf = {(idx[0] + 10240) * vs, idx[1] * vs, (idx[2] - 10240) * vs};
        const float a = near.density(p), b = far.density(pf);
        maxDiff = std::max(maxDiff, double(std::fabs(a - b)));
        dense += a > 0;
    }
    EXPECT_LE(maxDiff, 1e-5);
    EXPECT_GT(dense, 5000);
}

INSTANTIATE_TEST_SUITE_P(Spaces, FarFromOrigin, ::testing::Values(NoiseSpace::Ellipsoid, NoiseSpace::World));

TEST(Density, RotationAboutYSwapsHorizontalExtents)
{
    Template t = makeTemplate({{{0, 0, 0}, {300, 100, 50}}});
    Instance inst;
    inst.tmpl = &t;
    inst.ellipsoids = t.ellipsoids;
    inst.rotate_y = 90.0;
    const DensityField f = buildDensityField({inst}, 10.0);
    EXPECT_NEAR(f.boxMax()[0], 50.0, 1e-9);
    EXPECT_NEAR(f.boxMax()[2], 300.0, 1e-9);
    // +x of the template maps to −z (right-handed rotation about +y by 90°).
    const Vec3 P = f.ellipsoids()[0].normalized({0, 0, -150});
    EXPECT_NEAR(P[0], 0.5, 1e-12);
    EXPECT_NEAR(P[2], 0.0, 1e-12);
}
