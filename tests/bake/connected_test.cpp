// Connected variations (bake/variation.h): the overlap test against geometry, and every
// example template varied over many seeds stays one body — in the overlap graph and in the
// baked grid (OpenVDB's segmentActiveVoxels).
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/instance.h"
#include "model/variation.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetUtil.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

using namespace cloudbake;
using namespace cloudbake::bake;

namespace {

std::string example(const std::string& name) { return std::string(CLOUDBAKE_EXAMPLES_DIR) + "/" + name; }

// Every example file of one kind (templates or scenes), by name: a new example is covered too.
std::vector<std::string> examples(InputKind kind)
{
    std::vector<std::string> out;
    for (const auto& entry : std::filesystem::directory_iterator(CLOUDBAKE_EXAMPLES_DIR))
        if (entry.path().extension() == ".json" && loadInput(entry.path().string()).kind == kind)
            out.push_back(entry.path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
}

double normRadius(const Ellipsoid& e, const Vec3& p)
{
    double r2 = 0;
    for (size_t k = 0; k < 3; ++k) r2 += ((p[k] - e.center[k]) / e.radii[k]) * ((p[k] - e.center[k]) / e.radii[k]);
    return std::sqrt(r2);
}

size_t groupCount(const std::vector<Ellipsoid>& e)
{
    const auto g = overlapGroups(e);
    return g.empty() ? 0 : *std::max_element(g.begin(), g.end()) + 1;
}

// The bodies of a baked grid (segmentActiveVoxels: its connected groups of active voxels)
// and the share of the active voxels in the largest.
struct Topology {
    size_t segments = 0;
    double largestFraction = 0;
};

Topology bakedTopology(const std::vector<Instance>& instances, double voxelSize)
{
    const BakedGrid g = bakeGrid(buildDensityField(instances, voxelSize), voxelSize, nullptr, SourceRef{});
    auto grid = std::static_pointer_cast<openvdb::FloatGrid>(g.grid);
    std::vector<openvdb::FloatGrid::Ptr> segments;
    openvdb::tools::segmentActiveVoxels(*grid, segments);
    Topology t;
    t.segments = segments.size();
    openvdb::Index64 largest = 0;
    for (const auto& s : segments) largest = std::max(largest, s->activeVoxelCount());
    t.largestFraction = g.activeVoxels ? double(largest) / double(g.activeVoxels) : 0.0;
    return t;
}

class ConnectedVariation : public ::testing::Test {
protected:
    static void SetUpTestSuite() { openvdb::initialize(); }
};

} // namespace

TEST_F(ConnectedVariation, OverlapIsExactIntersectionForSpheres)
{
    // Spheres of radii a and b, d apart: n_A = d/a, n_B = d/b, r* = d/(a + b), so r* ≤ 1 ⇔ d ≤ a + b.
    for (double d : {0.0, 100.0, 499.0, 500.0, 501.0, 900.0}) {
        const Ellipsoid a{{0, 0, 0}, {200, 200, 200}}, b{{d, 0, 0}, {300, 300, 300}};
        EXPECT_NEAR(overlapRadius(a, b), d / 500.0, 1e-12) << d;
        EXPECT_EQ(ellipsoidsOverlap(a, b), d <= 0.8 * 500.0) << d;
    }
}

TEST_F(ConnectedVariation, OverlapIsConservativeForEllipsoids)
{
    // Whenever r* ≤ 1, the point of the centre line at parameter n_B/(n_A + n_B) lies inside both,
    // at normalized radius r* of each: the test never calls disjoint ellipsoids overlapping.
    Rng rng(11);
    int overlapping = 0;
    for (int i = 0; i < 20000; ++i) {
        Ellipsoid a, b;
        for (size_t k = 0; k < 3; ++k) {
            a.center[k] = rng.uniform(-500, 500);
            b.center[k] = rng.uniform(-500, 500);
            a.radii[k] = rng.uniform(20, 600);
            b.radii[k] = rng.uniform(20, 600);
        }
        const double r = overlapRadius(a, b);
        if (r > 1.0) continue;
        ++overlapping;
        const double na = normRadius(a, b.center), nb = normRadius(b, a.center);
        const double t = nb / (na + nb);
        Vec3 p;
        for (size_t k = 0; k < 3; ++k) p[k] = a.center[k] + t * (b.center[k] - a.center[k]);
        ASSERT_NEAR(normRadius(a, p), r, 1e-9);
        ASSERT_NEAR(normRadius(b, p), r, 1e-9);
    }
    EXPECT_GT(overlapping, 1000);  // the property was exercised
}

TEST_F(ConnectedVariation, GroupsAreThoseOfAllPairs)
{
    // The sweep over boxes finds exactly the groups that testing every pair finds.
    Rng rng(5);
    for (int trial = 0; trial < 200; ++trial) {
        std::vector<Ellipsoid> e(size_t(2 + trial % 40));
        for (Ellipsoid& el : e)
            for (size_t k = 0; k < 3; ++k) {
                el.center[k] = rng.uniform(-3000, 3000);
                el.radii[k] = rng.uniform(50, 900);
            }
        std::vector<size_t> brute(e.size());
        for (size_t i = 0; i < e.size(); ++i) brute[i] = i;
        for (bool changed = true; changed;) {  // label propagation to the smallest index
            changed = false;
            for (size_t i = 0; i < e.size(); ++i)
                for (size_t j = 0; j < e.size(); ++j)
                    if (ellipsoidsOverlap(e[i], e[j]) && brute[j] < brute[i]) brute[i] = brute[j], changed = true;
        }
        const std::vector<size_t> g = overlapGroups(e);
        for (size_t i = 0; i < e.size(); ++i)
            for (size_t j = 0; j < e.size(); ++j) ASSERT_EQ(g[i] == g[j], brute[i] == brute[j]) << trial;
    }
}

TEST_F(ConnectedVariation, LargeTemplatesAreGrouped)
{
    // A chain of 50000 spheres, each overlapping the next, and the same chain broken once.
    std::vector<Ellipsoid> chain;
    for (int i = 0; i < 50000; ++i) chain.push_back({{i * 100.0, 0, 0}, {100, 100, 100}});
    EXPECT_EQ(groupCount(chain), 1u);
    for (size_t i = 25000; i < chain.size(); ++i) chain[i].center[0] += 1000;
    EXPECT_EQ(groupCount(chain), 2u);
}

TEST_F(ConnectedVariation, ExampleTemplatesAreOneBody)
{
    const std::vector<std::string> templates = examples(InputKind::Template);
    ASSERT_GE(templates.size(), 3u);
    for (const std::string& name : templates) {
        const BakeInput in = loadInput(example(name));
        // The overlap graph is the ellipsoids' alone: a template with meshes (whose ellipsoids
        // may each touch only the mesh) is checked in the baked grid below.
        if (!in.tmpl.meshes.empty()) continue;
        EXPECT_EQ(groupCount(in.tmpl.ellipsoids), 1u) << name << ": the template itself falls apart";
    }
}

TEST_F(ConnectedVariation, EveryExampleStaysOneBodyOverManySeeds)
{
    const std::vector<std::string> templates = examples(InputKind::Template);
    // 2000 seeds of each example: with connected (the default) one group every time; plain
    // eq. 2.50–2.55 (connected: false) tears some, so the property is not trivially true.
    for (const std::string& name : templates) {
        const BakeInput in = loadInput(example(name));
        if (!in.tmpl.meshes.empty()) continue;  // the graph sees ellipsoids only (above)
        const auto& e = in.tmpl.ellipsoids;
        VariationFactors f{in.tmpl.variation.position, in.tmpl.variation.radius, true};
        VariationFactors plain = f;
        plain.connected = false;
        int torn = 0, redrawn = 0, worstAttempt = 0;
        for (uint64_t seed = 0; seed < 2000; ++seed) {
            const Variation v = vary(e, f, seed);
            ASSERT_EQ(groupCount(v.ellipsoids), 1u) << name << " seed " << seed;
            ASSERT_LT(v.attempt, kMaxVariationAttempts) << name << " seed " << seed << ": fell back to the template";
            const auto p = vary(e, plain, seed).ellipsoids;
            torn += groupCount(p) > 1;
            redrawn += v.attempt > 0;
            worstAttempt = std::max(worstAttempt, v.attempt);
            if (v.attempt == 0) {  // a first draw that holds is kept: the thesis's variation
                for (size_t i = 0; i < e.size(); ++i)
                    for (size_t k = 0; k < 3; ++k) ASSERT_EQ(v.ellipsoids[i].center[k], p[i].center[k]);
            }
        }
        EXPECT_EQ(torn, redrawn) << name;
        std::printf("%s: plain eq. 2.50-2.55 tears %d of 2000 seeds; connected redraws them (worst: draw %d)\n", name.c_str(),
                    torn, worstAttempt);
    }
}

TEST_F(ConnectedVariation, SameSeedSameVariation)
{
    const BakeInput in = loadInput(example("cumulus_congestus.json"));
    for (uint64_t seed = 0; seed < 200; ++seed) {
        const Variation a = vary(in.tmpl.ellipsoids, VariationFactors{}, seed);
        const Variation b = vary(in.tmpl.ellipsoids, VariationFactors{}, seed);
        ASSERT_EQ(a.attempt, b.attempt);
        for (size_t i = 0; i < a.ellipsoids.size(); ++i)
            for (size_t k = 0; k < 3; ++k) {
                ASSERT_EQ(a.ellipsoids[i].center[k], b.ellipsoids[i].center[k]);
                ASSERT_EQ(a.ellipsoids[i].radii[k], b.ellipsoids[i].radii[k]);
            }
    }
}

TEST_F(ConnectedVariation, TemplateOfTwoBodiesMayStayTwo)
{
    // Groups are kept, not merged: a template that is two clouds by design is accepted as two.
    const std::vector<Ellipsoid> two = {{{0, 0, 0}, {100, 100, 100}}, {{5000, 0, 0}, {100, 100, 100}}};
    const Variation v = vary(two, VariationFactors{}, 3);
    EXPECT_EQ(v.attempt, 0);
    EXPECT_EQ(groupCount(v.ellipsoids), 2u);
}

TEST_F(ConnectedVariation, BakedVariationsAreOneBody)
{
    const std::vector<std::string> templates = examples(InputKind::Template);
    // The baked grid of each variation: one body holds at least 99 % of the active voxels
    // (thresholded noise leaves a few specks at the edges). Coarse voxels keep it quick.
    for (const std::string& name : templates) {
        const BakeInput in = loadInput(example(name));
        const double vs = 2.0 * in.tmpl.voxel_size;
        double worst = 1.0;
        for (int64_t seed = 1; seed <= 24; ++seed) {
            InstanceOptions opt;
            opt.seed = seed;
            const Topology t = bakedTopology(instantiate(in, opt), vs);
            EXPECT_GE(t.largestFraction, 0.99) << name << " seed " << seed << ": " << t.segments << " bodies";
            worst = std::min(worst, t.largestFraction);
        }
        std::printf("%s at %g m, seeds 1-24: the largest body holds >= %.4f of the active voxels\n", name.c_str(), vs, worst);
    }
}

TEST_F(ConnectedVariation, TheReadmeStripsAreOneBodyAtFullResolution)
{
    const std::vector<std::string> templates = examples(InputKind::Template);
    // The six variations of each example in the README (--variations 6: seeds 1-6), baked at
    // the template's own voxel size, as the strips show them.
    for (const std::string& name : templates) {
        const BakeInput in = loadInput(example(name));
        for (int64_t seed = 1; seed <= 6; ++seed) {
            InstanceOptions opt;
            opt.seed = seed;
            const Topology t = bakedTopology(instantiate(in, opt), in.tmpl.voxel_size);
            EXPECT_GE(t.largestFraction, 0.99) << name << " seed " << seed << ": " << t.segments << " bodies";
        }
    }
}

TEST_F(ConnectedVariation, BakedSceneCloudsAreOneBody)
{
    // The clouds of every example scene, each baked on its own (fields vary their clouds by seed too).
    const std::vector<std::string> scenes = examples(InputKind::Scene);
    ASSERT_GE(scenes.size(), 3u);
    for (const std::string& name : scenes) {
        const BakeInput in = loadInput(example(name));
        const std::vector<Instance> all = instantiate(in, InstanceOptions{});
        // The first 24 clouds of each scene (the 100 km sky has thousands, all drawn alike).
        for (size_t i = 0; i < std::min<size_t>(all.size(), 24); ++i) {
            const Topology t = bakedTopology({all[i]}, 2.0 * all[i].tmpl->voxel_size);
            EXPECT_GE(t.largestFraction, 0.99) << name << " cloud " << i << ": " << t.segments << " bodies";
        }
    }
}

TEST_F(ConnectedVariation, PlainVariationsCanTearTheBakedCloud)
{
    // The baked check can fail: among plain (connected: false) variations whose overlap graph
    // is torn, some bake into clouds whose largest body holds less than 99 % of the voxels.
    const BakeInput in = loadInput(example("cumulus_congestus.json"));
    Template plain = in.tmpl;
    plain.variation.connected = false;
    int tornGraphs = 0, tornBakes = 0;
    for (uint64_t seed = 0; seed < 1000 && tornGraphs < 40; ++seed) {
        Instance inst;
        inst.tmpl = &plain;
        inst.ellipsoids = vary(plain.ellipsoids, VariationFactors{0.5, 0.1, false}, seed).ellipsoids;
        inst.noiseSeed = uint64_t(plain.noise.seed);
        if (groupCount(inst.ellipsoids) == 1) continue;
        ++tornGraphs;
        tornBakes += bakedTopology({inst}, 2.0 * plain.voxel_size).largestFraction < 0.99;
    }
    EXPECT_GT(tornGraphs, 0);
    EXPECT_GT(tornBakes, 0);
    std::printf("plain congestus variations: %d torn overlap graphs, %d of them torn when baked\n", tornGraphs, tornBakes);
}
