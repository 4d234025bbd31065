// The SIMD Turbulence (noise_simd.cpp) against the scalar path, bit for bit, on every Highway
// target this CPU supports (each forced in turn), for random points, whole leaves and whole
// .vdb files.
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/noise.h"
#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/rng.h"
#include "test_helpers.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace cloudbake;
using namespace cloudbake::bake;
using cloudbake::bake::testing::makeField;
using cloudbake::bake::testing::makeTemplate;

namespace {

uint32_t bitsOf(float f)
{
    uint32_t u;
    std::memcpy(&u, &f, 4);
    return u;
}

// Restores the default (best target) after each test, whatever it forced.
struct SimdTest : ::testing::Test {
    void TearDown() override { setSimdTarget(0); }
};

// Every target to try: the scalar path and each compiled target the CPU has.
std::vector<SimdTarget> allPaths()
{
    std::vector<SimdTarget> out = availableSimdTargets();
    out.push_back({kScalarPath, "scalar"});
    return out;
}

struct Points {
    std::vector<double> x, y, z;
    std::vector<float> t;
};

// Points that stress the reduction and the lattice: uniform in [0, 256), far from the origin,
// negative, near multiples of 256 (r ≥ 256 after rounding), on lattice points and half-integers.
Points randomPoints(size_t n, uint64_t seed)
{
    Rng rng(seed);
    Points p;
    for (size_t i = 0; i < n; ++i) {
        double c[3];
        for (double& v : c) {
            switch (rng.next() % 6) {
            case 0: v = rng.uniform(0, 256); break;
            case 1: v = rng.uniform(-1e6, 1e6); break;
            case 2: v = rng.uniform(-300, 0); break;
            case 3: v = 256.0 * double(int64_t(rng.next() % 2001) - 1000) - std::ldexp(1.0, -int(rng.next() % 50)); break;
            case 4: v = double(int64_t(rng.next() % 512)); break;
            default: v = double(int64_t(rng.next() % 1024)) * 0.5 + rng.uniform(-1e-7, 1e-7); break;
            }
        }
        p.x.push_back(c[0]), p.y.push_back(c[1]), p.z.push_back(c[2]);
        // Thresholds: no exit (negative), typical, and above every bound (all lanes exit at once).
        const uint64_t kind = rng.next() % 4;
        p.t.push_back(kind == 0 ? -1.0f : kind == 3 ? 2.5f : float(rng.uniform(0, 1.6)));
    }
    return p;
}

} // namespace

TEST_F(SimdTest, EveryTargetIsForcedAndReportsItself)
{
    const auto targets = availableSimdTargets();
    ASSERT_FALSE(targets.empty());
    for (const SimdTarget& target : targets) {
        setSimdTarget(target.bits);
        EXPECT_EQ(activeSimdTarget().substr(0, target.name.size() + 1), target.name + " ") << target.name;
    }
    setSimdTarget(kScalarPath);
    EXPECT_EQ(activeSimdTarget(), "scalar");
    setSimdTarget(0);
    EXPECT_EQ(activeSimdTarget().substr(0, targets[0].name.size()), targets[0].name);  // the best again
    EXPECT_TRUE(setSimdTargetByName("scalar"));
    EXPECT_FALSE(setSimdTargetByName("no-such-target"));
    for (const SimdTarget& target : targets) std::printf("[ target ] %s\n", target.name.c_str());
}

TEST_F(SimdTest, BatchEqualsScalarBitForBitOnEveryTarget)
{
    const Noise noise(1234);
    const size_t n = 20011;  // not a multiple of any lane count: the tail is tested too
    const Points p = randomPoints(n, 77);
    for (int octaves : {1, 2, 3, 5, 8, 13, kMaxOctaves}) {
        std::vector<float> want(n);
        for (size_t i = 0; i < n; ++i) want[i] = thresholdedTurbulence(noise, {p.x[i], p.y[i], p.z[i]}, octaves, p.t[i]);
        size_t nonzero = 0;
        for (float v : want) nonzero += v > 0.0f;
        EXPECT_GT(nonzero, n / 5);
        for (const SimdTarget& target : allPaths()) {
            setSimdTarget(target.bits);
            std::vector<float> got(n, -7.0f);
            thresholdedTurbulenceBatch(noise, p.x.data(), p.y.data(), p.z.data(), p.t.data(), octaves, n, got.data());
            size_t bad = 0;
            for (size_t i = 0; i < n; ++i)
                if (bitsOf(got[i]) != bitsOf(want[i]) && bad++ < 3)
                    ADD_FAILURE() << target.name << " octaves " << octaves << " point " << i << " (" << p.x[i] << ", "
                                  << p.y[i] << ", " << p.z[i] << ") t " << p.t[i] << ": " << got[i] << " != " << want[i];
            EXPECT_EQ(bad, 0u) << target.name << " octaves " << octaves;
        }
    }
}

TEST_F(SimdTest, UnthresholdedBatchEqualsTurbulence)
{
    // t < 0 never exits: the batch is then the plain Turbulence sum.
    const Noise noise(5);
    const Points p = randomPoints(4099, 3);
    const std::vector<float> t(p.x.size(), -1.0f);
    std::vector<float> got(p.x.size());
    for (const SimdTarget& target : allPaths()) {
        setSimdTarget(target.bits);
        thresholdedTurbulenceBatch(noise, p.x.data(), p.y.data(), p.z.data(), t.data(), 8, p.x.size(), got.data());
        for (size_t i = 0; i < p.x.size(); ++i)
            ASSERT_EQ(bitsOf(got[i]), bitsOf(turbulence(noise, {p.x[i], p.y[i], p.z[i]}, 8))) << target.name << " " << i;
    }
}

namespace {

// Ellipsoid-space and world-space clouds (the world one has a run of several ellipsoids,
// one rotated instance; both are far from the origin on one axis).
Template ellipsoidCloud()
{
    Template t = makeTemplate({{{0, 1200, 0}, {300, 150, 200}}, {{150, 1300, 50}, {180, 130, 150}}});
    t.noise.seed = 17;
    return t;
}

Template worldCloud()
{
    Template t = makeTemplate({{{0, 1200, 0}, {300, 150, 200}},
                               {{150, 1300, 50}, {180, 130, 150}},
                               {{-120, 1250, -40}, {160, 120, 170}}});
    t.noise.space = NoiseSpace::World;
    t.noise.feature_size = 170.0;
    t.threshold.falloff = 1.5;  // the pow() branch of eq. 2.48
    t.noise.seed = 4;
    return t;
}

} // namespace

TEST_F(SimdTest, LeavesEqualPerVoxelDensityOnEveryTarget)
{
    for (const Template& t : {ellipsoidCloud(), worldCloud()}) {
        const double vs = 7.0;
        const DensityField f = makeField(t, vs, {3.0e5, 0, -17.0});
        std::vector<uint32_t> all(f.ellipsoids().size());
        for (size_t i = 0; i < all.size(); ++i) all[i] = uint32_t(i);
        const BakeEstimate e = estimateBake(f, vs);
        // Leaves on a coarse lattice across the cloud's box (boundary, inside and outside).
        std::vector<std::array<int32_t, 3>> origins;
        for (int64_t i = e.indexMin[0] & ~7; i <= e.indexMax[0]; i += 24)
            for (int64_t j = e.indexMin[1] & ~7; j <= e.indexMax[1]; j += 16)
                for (int64_t k = e.indexMin[2] & ~7; k <= e.indexMax[2]; k += 24)
                    origins.push_back({int32_t(i), int32_t(j), int32_t(k)});
        ASSERT_GT(origins.size(), 50u);
        size_t positive = 0;
        for (const SimdTarget& target : allPaths()) {
            setSimdTarget(target.bits);
            for (const auto& o : origins) {
                float rho[512];
                f.densityLeaf(all.data(), all.size(), o.data(), vs, rho);
                for (int v = 0; v < 512; ++v) {
                    const Vec3 p = {double(o[0] + (v >> 6)) * vs, double(o[1] + ((v >> 3) & 7)) * vs, double(o[2] + (v & 7)) * vs};
                    const float want = f.densityOver(all.data(), all.size(), p);
                    ASSERT_EQ(bitsOf(rho[v]), bitsOf(want)) << target.name << " leaf " << o[0] << "," << o[1] << ","
                                                          << o[2] << " voxel " << v;
                    positive += want > 0.0f;
                }
            }
        }
        EXPECT_GT(positive, 1000u);
    }
}

TEST_F(SimdTest, VdbBytesAreTheSameOnEveryTarget)
{
    GridMetadata m;
    m.name = "simd";
    m.source = "{}";
    m.sourceKind = "template";
    for (const Template& t : {ellipsoidCloud(), worldCloud()}) {
        const double vs = 5.0;
        m.voxelSize = vs;
        const DensityField f = makeField(t, vs);
        setSimdTarget(kScalarPath);
        const BakedGrid g0 = bakeGrid(f, vs, nullptr, SourceRef{});
        const std::string want = serializeGrid(g0, m, OutputFormat::Vdb, false);
        EXPECT_GT(g0.activeVoxels, 100000u);
        for (const SimdTarget& target : availableSimdTargets()) {
            setSimdTarget(target.bits);
            const BakedGrid g = bakeGrid(f, vs, nullptr, SourceRef{});
            EXPECT_EQ(g.activeVoxels, g0.activeVoxels) << target.name;
            EXPECT_TRUE(serializeGrid(g, m, OutputFormat::Vdb, false) == want) << target.name << ": other bytes";
        }
    }
}

// Animation (evolution): flow noise, every octave's gradients turned by its own angle, on
// every target against the scalar path — for random points, whole leaves of a moving,
// growing, evolving cloud, and whole .vdb files.
TEST_F(SimdTest, FlowNoiseBatchEqualsScalarBitForBitOnEveryTarget)
{
    const Noise noise(99);
    const size_t n = 9973;
    const Points p = randomPoints(n, 5);
    for (double t : {0.37, 11.0, 1234.5}) {
        const FlowAngles flow(0.8, t);
        ASSERT_TRUE(flow.active);
        for (int octaves : {1, 4, 9, kMaxOctaves}) {
            std::vector<float> want(n);
            for (size_t i = 0; i < n; ++i)
                want[i] = thresholdedTurbulence(noise, {p.x[i], p.y[i], p.z[i]}, octaves, p.t[i], flow.data());
            size_t nonzero = 0, changed = 0;
            for (size_t i = 0; i < n; ++i) {
                nonzero += want[i] > 0.0f;
                changed += want[i] != thresholdedTurbulence(noise, {p.x[i], p.y[i], p.z[i]}, octaves, p.t[i]);
            }
            EXPECT_GT(nonzero, n / 5);
            EXPECT_GT(changed, n / 5) << "the turned gradients must change the noise";
            for (const SimdTarget& target : allPaths()) {
                setSimdTarget(target.bits);
                std::vector<float> got(n, -7.0f);
                thresholdedTurbulenceBatch(noise, p.x.data(), p.y.data(), p.z.data(), p.t.data(), octaves, n, got.data(),
                                           flow.data());
                size_t bad = 0;
                for (size_t i = 0; i < n; ++i)
                    if (bitsOf(got[i]) != bitsOf(want[i]) && bad++ < 3)
                        ADD_FAILURE() << target.name << " t " << t << " octaves " << octaves << " point " << i << ": "
                                      << got[i] << " != " << want[i];
                EXPECT_EQ(bad, 0u) << target.name << " t " << t << " octaves " << octaves;
            }
        }
    }
}

TEST_F(SimdTest, AnimatedLeavesAndVdbBytesAreTheSameOnEveryTarget)
{
    GridMetadata m;
    m.name = "simd";
    m.source = "{}";
    m.sourceKind = "template";
    for (Template t : {ellipsoidCloud(), worldCloud()}) {
        t.ellipsoids[0].velocity = {3, 8, -2};
        t.ellipsoids[0].growth = {5, 9, 4};
        Instance inst;
        inst.tmpl = &t;
        inst.ellipsoids = t.ellipsoids;
        inst.noiseSeed = uint64_t(t.noise.seed);
        FrameTime time;
        time.t = 2.5;
        time.wind = {12, 0, -7};
        time.evolution = 0.4;
        const double vs = 5.0;
        m.voxelSize = vs;
        const DensityField f = buildDensityField({inst}, vs, time);
        ASSERT_TRUE(f.flow().active);
        std::vector<uint32_t> all(f.ellipsoids().size());
        for (size_t i = 0; i < all.size(); ++i) all[i] = uint32_t(i);
        setSimdTarget(kScalarPath);
        const BakedGrid g0 = bakeGrid(f, vs, nullptr, SourceRef{});
        const std::string want = serializeGrid(g0, m, OutputFormat::Vdb, false);
        EXPECT_GT(g0.activeVoxels, 100000u);
        for (const SimdTarget& target : availableSimdTargets()) {
            setSimdTarget(target.bits);
            // A leaf through the middle of the cloud against the per-voxel evaluation.
            const int32_t o[3] = {int32_t(std::floor(f.ellipsoids()[0].center[0] / vs)) & ~7,
                                  int32_t(std::floor(f.ellipsoids()[0].center[1] / vs)) & ~7,
                                  int32_t(std::floor(f.ellipsoids()[0].center[2] / vs)) & ~7};
            float rho[512];
            f.densityLeaf(all.data(), all.size(), o, vs, rho);
            for (int v = 0; v < 512; ++v) {
                const Vec3 p = {double(o[0] + (v >> 6)) * vs, double(o[1] + ((v >> 3) & 7)) * vs, double(o[2] + (v & 7)) * vs};
                ASSERT_EQ(bitsOf(rho[v]), bitsOf(f.densityOver(all.data(), all.size(), p))) << target.name << " voxel " << v;
            }
            const BakedGrid g = bakeGrid(f, vs, nullptr, SourceRef{});
            EXPECT_TRUE(serializeGrid(g, m, OutputFormat::Vdb, false) == want) << target.name << ": other bytes";
        }
    }
}
