// Animation (bake/animation.h, density.h's FrameTime, noise.h's flow noise): properties
// against their definitions.
#include "model/animation.h"
#include "cloudbake/bake/density.h"
#include "cloudbake/bake/noise.h"
#include "cloudbake/error.h"
#include "test_helpers.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

using namespace cloudbake;
using namespace cloudbake::bake;
using cloudbake::bake::testing::makeTemplate;

TEST(FlowNoise, ZeroAngleIsTheImprovedNoise)
{
    const Noise noise(3);
    for (int i = 0; i < 2000; ++i) {
        const float x = 0.173f * float(i), y = 255.9f - 0.11f * float(i), z = 0.5f + 0.07f * float(i);
        EXPECT_EQ(std::fabs(noise.flow(x, y, z, 1.0f, 0.0f)), std::fabs(noise(x, y, z))) << i;
    }
}

TEST(FlowNoise, TurningChangesTheNoiseSmoothlyAndKeepsItsSpread)
{
    // The mean |Δn| grows linearly with a small angle, and the spread of n (its RMS) stays
    // that of the still noise at every angle (|g(θ)| = |g|).
    const Noise noise(8);
    auto rms = [&](float c, float s) {
        double sum = 0;
        int n = 0;
        for (int i = 0; i < 40; ++i)
            for (int j = 0; j < 40; ++j) {
                const float v = noise.flow(0.37f * float(i) + 0.1f, 0.29f * float(j) + 0.2f, 0.41f * float(i + j) + 0.3f, c, s);
                sum += double(v) * v, ++n;
            }
        return std::sqrt(sum / n);
    };
    const double still = rms(1, 0);
    for (double theta : {0.5, 1.0, 2.0, 3.0})
        EXPECT_NEAR(rms(float(std::cos(theta)), float(std::sin(theta))), still, 0.12 * still) << theta;
    auto meanDelta = [&](double theta) {
        double sum = 0;
        for (int i = 0; i < 1600; ++i) {
            const float x = 0.37f * float(i % 40) + 0.1f, y = 0.29f * float(i / 40) + 0.2f, z = 0.13f * float(i) + 0.3f;
            sum += std::fabs(noise.flow(x, y, z, float(std::cos(theta)), float(std::sin(theta))) - noise(x, y, z));
        }
        return sum / 1600;
    };
    const double d1 = meanDelta(0.02), d2 = meanDelta(0.04);
    EXPECT_GT(d1, 0.0);
    EXPECT_NEAR(d2 / d1, 2.0, 0.1);
}

TEST(FlowAngles, OctavesTurnFasterByTwoToTheTwoThirds)
{
    const FlowAngles a(0.2, 3.0);
    ASSERT_TRUE(a.active);
    for (int k = 0; k < 6; ++k) {
        const double theta = 0.2 * 3.0 * std::exp2(2.0 * k / 3.0);
        EXPECT_EQ(a.cs[size_t(2 * k)], float(std::cos(theta)));
        EXPECT_EQ(a.cs[size_t(2 * k + 1)], float(std::sin(theta)));
    }
    EXPECT_FALSE(FlowAngles(0.0, 3.0).active);
    EXPECT_FALSE(FlowAngles(0.5, 0.0).active);
    EXPECT_EQ(FlowAngles(0.5, 0.0).data(), nullptr);
}

TEST(FrameTimeField, MovesGrowsAndKeepsTheOctaves)
{
    Template t = makeTemplate({{{0, 1000, 0}, {200, 100, 150}, {1, 2, 3}, {4, -5, 6}}, {{0, 1000, 0}, {50, 50, 50}, {}, {0, -10, 0}}});
    Instance inst;
    inst.tmpl = &t;
    inst.ellipsoids = t.ellipsoids;
    inst.translate = {10, 0, 0};
    inst.scale = 2.0;
    inst.velocity = {0, 0, 7};
    FrameTime ft;
    ft.t = 2.0;
    ft.wind = {5, 0, 0};
    const DensityField still = buildDensityField({inst}, 10.0);
    const DensityField moved = buildDensityField({inst}, 10.0, ft);
    // The second ellipsoid's y radius reaches 50 - 10·2 = 30 > 0: both are there; at t = 6 it is gone.
    ASSERT_EQ(moved.ellipsoids().size(), 2u);
    const FieldEllipsoid& e = moved.ellipsoids()[0];
    // centre: translate + (velocity + wind)·t + scale·(centre + ellipsoid velocity·t)
    EXPECT_DOUBLE_EQ(e.center[0], 10 + 5 * 2 + 2 * (0 + 1 * 2));
    EXPECT_DOUBLE_EQ(e.center[1], 2 * (1000 + 2 * 2));
    EXPECT_DOUBLE_EQ(e.center[2], 7 * 2 + 2 * (0 + 3 * 2));
    EXPECT_DOUBLE_EQ(e.radii[0], 2 * (200 + 4 * 2));
    EXPECT_DOUBLE_EQ(e.radii[1], 2 * (100 - 5 * 2));
    EXPECT_DOUBLE_EQ(e.radii[2], 2 * (150 + 6 * 2));
    // The noise stays with the ellipsoid at rest (ellipsoid space) and the octaves with t = 0.
    EXPECT_EQ(e.noiseOrigin, still.ellipsoids()[0].center);
    EXPECT_EQ(e.octaves, still.ellipsoids()[0].octaves);
    ft.t = 6.0;
    EXPECT_EQ(buildDensityField({inst}, 10.0, ft).ellipsoids().size(), 1u);
}

TEST(FrameTimeField, VelocityOfEveryPointAndOverlapsWeighedByDensity)
{
    // Turned 90° about +y, scaled 2, moving, in a wind; the first ellipsoid moves and grows.
    Template t = makeTemplate({{{0, 1000, 0}, {200, 100, 150}, {1, 2, 3}, {4, -5, 6}}, {{50, 1000, 0}, {80, 80, 80}}});
    Instance inst;
    inst.tmpl = &t;
    inst.ellipsoids = t.ellipsoids;
    inst.scale = 2.0;
    inst.rotate_y = 90.0;
    inst.velocity = {0, 0, 7};
    FrameTime ft;
    ft.t = 1.0;
    ft.wind = {5, 0, 0};
    // At t = 0 too (a sequence's first frame): the rates do not depend on t.
    for (double time : {0.0, 1.0}) {
        ft.t = time;
        const DensityField f = buildDensityField({inst}, 10.0, ft);
        const FieldEllipsoid& e = f.ellipsoids()[0];
        // Centre: wind + instance + R_y(90°)·(2·(1, 2, 3)); R_y(90°) maps local x to world −z, z to x.
        EXPECT_NEAR(e.velocity[0], 5 + 2 * 3, 1e-12);
        EXPECT_NEAR(e.velocity[1], 2 * 2, 1e-12);
        EXPECT_NEAR(e.velocity[2], 7 - 2 * 1, 1e-12);
        // On the surface along local +x (world −z): + growth·scale along world −z.
        const Vec3 surface = {e.center[0], e.center[1], e.center[2] - e.radii[0]};
        const Vec3 v = e.velocityAt(surface);
        EXPECT_NEAR(v[2], e.velocity[2] - 2 * 4, 1e-9);
        EXPECT_NEAR(v[0], e.velocity[0], 1e-9);
        // Top (local +y): −5·2 along +y.
        EXPECT_NEAR(e.velocityAt({e.center[0], e.center[1] + e.radii[1], e.center[2]})[1], e.velocity[1] - 10, 1e-9);
        EXPECT_EQ(f.ellipsoids()[1].growthRate, (Vec3{0, 0, 0}));
    }
    // densityLeaf's velocity: Σρ_i·v_i / Σρ_i over the contributing ellipsoids, 0 where ρ = 0;
    // the density the same with or without it.
    ft.t = 0.5;
    const DensityField f = buildDensityField({inst}, 10.0, ft);
    const uint32_t both[2] = {0, 1};
    int overlap = 0;
    for (int32_t x = -16; x < 16; x += 8)
        for (int32_t y = 192; y < 216; y += 8)
            for (int32_t z = -48; z < 48; z += 8) {
                const int32_t origin[3] = {x, y, z};
                float rho[512], rho2[512], vel[3 * 512];
                f.densityLeaf(both, 2, origin, 10.0, rho);
                f.densityLeaf(both, 2, origin, 10.0, rho2, vel);
                for (int i = 0; i < 512; ++i) {
                    ASSERT_EQ(rho[i], rho2[i]);
                    const Vec3 p = {double(x + (i >> 6)) * 10.0, double(y + ((i >> 3) & 7)) * 10.0, double(z + (i & 7)) * 10.0};
                    const float c0 = f.contribution(0, p), c1 = f.contribution(1, p);
                    if (!(rho[i] > 0)) {
                        EXPECT_EQ(vel[3 * i], 0.0f);
                        continue;
                    }
                    overlap += c0 > 0 && c1 > 0;
                    const Vec3 v0 = f.ellipsoids()[0].velocityAt(p), v1 = f.ellipsoids()[1].velocityAt(p);
                    for (int k = 0; k < 3; ++k)
                        EXPECT_NEAR(vel[3 * i + k], (c0 * v0[k] + c1 * v1[k]) / (double(c0) + c1), 1e-4);
                }
            }
    EXPECT_GT(overlap, 100);
}

TEST(FrameTimeField, WorldNoiseDriftsWithTheWind)
{
    // Only wind: ρ(p, t) = ρ(p − wind·t, 0) for world-space noise, exactly up to rounding of q.
    Template t = makeTemplate({{{0, 500, 0}, {120, 80, 100}}});
    t.noise.space = NoiseSpace::World;
    t.noise.feature_size = 60;
    Instance inst;
    inst.tmpl = &t;
    inst.ellipsoids = t.ellipsoids;
    FrameTime ft;
    ft.t = 1.5;
    ft.wind = {16, 0, 0};
    const DensityField still = buildDensityField({inst}, 5.0);
    const DensityField moved = buildDensityField({inst}, 5.0, ft);
    int compared = 0, equal = 0;
    for (int i = -100; i <= 100; i += 3)
        for (int j = 430; j <= 570; j += 7) {
            const Vec3 p{double(i), double(j), 13.0};
            const float a = still.density(p), b = moved.density({p[0] + 24.0, p[1], p[2]});
            compared += a > 0 || b > 0;
            equal += std::fabs(a - b) <= 1e-5f * (1 + a);
        }
    EXPECT_GT(compared, 200);
    EXPECT_GE(equal, compared) << "the moved field is the still one shifted by wind·t";
}

TEST(Frames, ParseTheFlagAndRefuseBadOnes)
{
    EXPECT_EQ(parseFrameRange("1-48").first, 1);
    EXPECT_EQ(parseFrameRange("1-48").last, 48);
    EXPECT_EQ(parseFrameRange("7").count(), 1);
    for (const char* bad : {"", "-", "5-3", "a-b", "1-", "-4", "1-2-3", "1.5-3", "0-10000001", " 1-2"}) {
        try {
            parseFrameRange(bad);
            ADD_FAILURE() << "accepted " << bad;
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Usage) << bad;
            EXPECT_NE(std::string(e.what()).find("--frames"), std::string::npos) << e.what();
        }
    }
}

TEST(Frames, TimeCountsFromTheFilesFirstFrame)
{
    format::Animation a;
    a.first = 10;
    a.fps = 25;
    EXPECT_EQ(frameTime(a, 10).t, 0.0);
    EXPECT_DOUBLE_EQ(frameTime(a, 35).t, 1.0);
    EXPECT_DOUBLE_EQ(frameTime(a, 5).t, -0.2);
}

TEST(Frames, LedgerSaysWhichAreMissing)
{
    // A frame in flight counts as written when its file exists (here: frame 9's).
    const std::string folder = ::testing::TempDir();
    const std::string out = folder + "/ledger.vdb";
    std::remove((folder + "/ledger_0008.vdb").c_str());
    std::fclose(std::fopen((folder + "/ledger_0009.vdb").c_str(), "w"));
    FrameLedger l({1, 10}, out);
    for (int64_t f : {1, 2, 3, 7}) l.markWritten(f);
    l.markStarted(8);
    l.markStarted(9);
    EXPECT_EQ(l.status(), "frames written: 1-3, 7, 9; missing: 4-6, 8, 10");
    std::remove((folder + "/ledger_0009.vdb").c_str());
}
