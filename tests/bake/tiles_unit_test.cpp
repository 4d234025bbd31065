// Properties of the tile layout (tiles.h): the tiles partition the plane along block
// boundaries, their estimates add up to the whole bake's, and their leaves are the whole
// bake's leaves, value for value. The CLI (plan, --tile, merge, Slurm) is tiles_test.py.
#include "tiles/tiles.h"

#include "cloudbake/error.h"
#include "test_helpers.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <map>
#include <random>

namespace cloudbake::bake {
namespace {

using testing::makeField;
using testing::makeTemplate;

// Eleven ellipsoids spread over 4 km, some rotated by nothing, of different sizes.
Template spreadTemplate()
{
    std::vector<Ellipsoid> es;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> pos(-2000, 2000), rad(150, 500);
    for (int i = 0; i < 11; ++i) {
        Ellipsoid e;
        e.center = {pos(rng), 1200 + 0.1 * pos(rng), pos(rng)};
        e.radii = {rad(rng), 0.5 * rad(rng), rad(rng)};
        es.push_back(e);
    }
    return makeTemplate(es, 10.0);
}

TEST(Tiles, SpecParsesIOfNAndRefusesTheRest)
{
    const TileSpec t = parseTileSpec("3/8");
    EXPECT_EQ(t.index, 3);
    EXPECT_EQ(t.count, 8);
    for (const char* bad : {"0/8", "9/8", "1/0", "", "/", "3", "a/b", "1/2/3", "-1/2", "1.0/2", "1/100001", "+1/2"}) {
        try {
            parseTileSpec(bad);
            ADD_FAILURE() << bad << " was accepted";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Usage) << bad;
            EXPECT_NE(std::string(e.what()).find("expected I/N"), std::string::npos) << e.what();
        }
    }
}

TEST(Tiles, LayoutPartitionsThePlaneAtBlockBoundaries)
{
    const Template t = spreadTemplate();
    const double voxel = 10.0;
    const DensityField field = makeField(t, voxel);
    std::mt19937 rng(3);
    std::uniform_int_distribution<int64_t> coord(-600, 600);
    for (int n : {1, 2, 3, 4, 5, 6, 7, 8, 12, 16}) {
        const TileLayout L = layoutTiles(field, voxel, n);
        ASSERT_EQ(L.nx * L.nz, n);
        for (int64_t c : L.xCuts) EXPECT_EQ(c % L.block, 0);
        for (const auto& zc : L.zCuts)
            for (int64_t c : zc) EXPECT_EQ(c % L.block, 0);
        // Every voxel column lies in exactly one tile.
        for (int k = 0; k < 2000; ++k) {
            const int64_t x = coord(rng), z = coord(rng);
            int holders = 0;
            for (int i = 1; i <= n; ++i) holders += L.box(i).holds(0, x) && L.box(i).holds(1, z);
            EXPECT_EQ(holders, 1) << "N=" << n << " column " << x << "," << z;
        }
    }
}

TEST(Tiles, EstimatesOfTheTilesAddUpToTheWholeBake)
{
    const Template t = spreadTemplate();
    const DensityField field = makeField(t, 10.0);
    const BakeEstimate whole = estimateBake(field, 10.0);
    for (int n : {2, 4, 6, 9}) {
        const TileLayout L = layoutTiles(field, 10.0, n);
        double active = 0, candidates = 0, largest = 0;
        for (int i = 1; i <= n; ++i) {
            const TileBox box = L.box(i);
            const BakeEstimate e = estimateBake(field, 10.0, &box);
            active += e.activeVoxels, candidates += e.candidateVoxels;
            largest = std::max(largest, e.activeVoxels);
        }
        EXPECT_NEAR(active / whole.activeVoxels, 1.0, 1e-9) << n;
        EXPECT_DOUBLE_EQ(candidates, whole.candidateVoxels) << n;
        // Balanced where the blocks allow (this field is 3 to 4 blocks of 128 voxels across):
        // with 2 and 4 tiles no tile holds twice its share.
        if (n <= 4) {
            EXPECT_LT(largest, 2.0 * whole.activeVoxels / n) << n;
        }
    }
}

TEST(Tiles, TilesHoldTheWholeBakesLeavesValueForValue)
{
    openvdb::initialize();
    const Template t = spreadTemplate();
    const double voxel = 20.0;
    const DensityField field = makeField(t, voxel);
    const BakedGrid whole = bakeGrid(field, voxel, nullptr, {});
    const auto& wholeTree = std::static_pointer_cast<openvdb::FloatGrid>(whole.grid)->tree();
    for (int n : {3, 8}) {
        const TileLayout L = layoutTiles(field, voxel, n);
        std::map<openvdb::Coord, int> owner;
        uint64_t active = 0;
        for (int i = 1; i <= n; ++i) {
            const TileBox box = L.box(i);
            const BakedGrid g = bakeGrid(field, voxel, nullptr, {}, &box);
            active += g.activeVoxels;
            const auto& tree = std::static_pointer_cast<openvdb::FloatGrid>(g.grid)->tree();
            for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
                const openvdb::Coord o = leaf->origin();
                EXPECT_TRUE(box.holds(0, o.x()) && box.holds(1, o.z()));
                EXPECT_TRUE(owner.emplace(o, i).second) << "leaf " << o << " in two tiles";
                const auto* w = wholeTree.probeConstLeaf(o);
                ASSERT_NE(w, nullptr) << "leaf " << o << " not in the whole bake";
                for (openvdb::Index k = 0; k < leaf->SIZE; ++k) {
                    EXPECT_EQ(leaf->isValueOn(k), w->isValueOn(k));
                    EXPECT_EQ(leaf->getValue(k), w->getValue(k));
                }
            }
        }
        EXPECT_EQ(owner.size(), wholeTree.leafCount()) << n;
        EXPECT_EQ(active, whole.activeVoxels) << n;
    }
}

// A tile's velocity is the whole bake's over the tile's leaves, its shell too: the shell of a
// density voxel near a tile border reaches into the next tile, which bakes it from its halo.
TEST(Tiles, TilesHoldTheWholeBakesVelocityShellAcrossBorders)
{
    openvdb::initialize();
    Template t = spreadTemplate();
    for (size_t i = 0; i < t.ellipsoids.size(); ++i) t.ellipsoids[i].growth = {double(i), 2.0, 5.0 - double(i)};
    const double voxel = 25.0;
    Instance inst;
    inst.tmpl = &t;
    inst.ellipsoids = t.ellipsoids;
    inst.noiseSeed = uint64_t(t.noise.seed);
    // 260 m/s at 1 fps and growth up to 10 m/s: a shell of 11 voxels, wider than a leaf.
    const DensityField field = buildDensityField({inst}, voxel, FrameTime{0.5, {240.0, 0.0, -100.0}, 0.0});
    const double fps = 1.0;
    const BakedGrid whole = bakeGrid(field, voxel, nullptr, {}, nullptr, true, fps);
    const auto& wholeTree = std::static_pointer_cast<openvdb::Vec3SGrid>(whole.velocity)->tree();
    const auto& wholeDensity = std::static_pointer_cast<openvdb::FloatGrid>(whole.grid)->tree();
    EXPECT_GT(wholeTree.activeVoxelCount(), 2 * wholeDensity.activeVoxelCount());
    for (int n : {3, 8}) {
        const TileLayout L = layoutTiles(field, voxel, n);
        std::map<openvdb::Coord, int> owner;
        uint64_t active = 0, densityActive = 0;
        for (int i = 1; i <= n; ++i) {
            const TileBox box = L.box(i);
            const BakedGrid g = bakeGrid(field, voxel, nullptr, {}, &box, true, fps);
            densityActive += g.activeVoxels;
            const auto& tree = std::static_pointer_cast<openvdb::Vec3SGrid>(g.velocity)->tree();
            active += tree.activeVoxelCount();
            for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
                const openvdb::Coord o = leaf->origin();
                EXPECT_TRUE(box.holds(0, o.x()) && box.holds(1, o.z())) << "leaf " << o << " outside tile " << i;
                EXPECT_TRUE(owner.emplace(o, i).second) << "leaf " << o << " in two tiles";
                const auto* w = wholeTree.probeConstLeaf(o);
                ASSERT_NE(w, nullptr) << "leaf " << o << " not in the whole bake";
                for (openvdb::Index k = 0; k < leaf->SIZE; ++k) {
                    ASSERT_EQ(leaf->isValueOn(k), w->isValueOn(k)) << "tile " << i << " leaf " << o << " voxel " << k;
                    ASSERT_EQ(leaf->getValue(k), w->getValue(k)) << "tile " << i << " leaf " << o << " voxel " << k;
                }
            }
        }
        EXPECT_EQ(owner.size(), wholeTree.leafCount()) << n;
        EXPECT_EQ(active, wholeTree.activeVoxelCount()) << n;
        EXPECT_EQ(densityActive, whole.activeVoxels) << n;  // the halo's density is not kept
    }
}

} // namespace
} // namespace cloudbake::bake
