// The sparse bake against a dense evaluation, grid conventions, determinism, file output.
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/vdb_io.h"
#include "test_helpers.h"

#include <gtest/gtest.h>
#include <nanovdb/util/IO.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <cstdio>
#include <fstream>
#include <sstream>

using namespace cloudbake;
using namespace cloudbake::bake;
using cloudbake::bake::testing::makeField;
using cloudbake::bake::testing::makeTemplate;

namespace {

const std::vector<Ellipsoid> kCloud = {{{0, 1200, 0}, {300, 150, 200}}, {{150, 1300, 50}, {180, 130, 150}}};

openvdb::FloatGrid::Ptr gridOf(const BakedGrid& g) { return std::static_pointer_cast<openvdb::FloatGrid>(g.grid); }

GridMetadata metaFor(double vs)
{
    GridMetadata m;
    m.name = "test";
    m.source = "{}";
    m.sourceKind = "template";
    m.voxelSize = vs;
    return m;
}

} // namespace

TEST(Baker, SparseBakeEqualsDenseEvaluationEverywhere)
{
    const Template t = makeTemplate(kCloud);
    const double vs = 10.0;
    const DensityField f = makeField(t, vs);
    const BakedGrid g = bakeGrid(f, vs, nullptr, SourceRef{});
    auto grid = gridOf(g);
    auto acc = grid->getConstAccessor();
    // Every voxel of the union's index box (padded by 2): active iff ρ > 0, value = ρ exactly.
    const BakeEstimate e = estimateBake(f, vs);
    uint64_t positive = 0;
    for (int64_t i = e.indexMin[0] - 2; i <= e.indexMax[0] + 2; ++i)
        for (int64_t j = e.indexMin[1] - 2; j <= e.indexMax[1] + 2; ++j)
            for (int64_t k = e.indexMin[2] - 2; k <= e.indexMax[2] + 2; ++k) {
                const float rho = f.density({double(i) * vs, double(j) * vs, double(k) * vs});
                const openvdb::Coord c{int(i), int(j), int(k)};
                ASSERT_EQ(acc.isValueOn(c), rho > 0.0f) << c;
                ASSERT_EQ(acc.getValue(c), rho) << c;
                positive += rho > 0.0f;
            }
    EXPECT_EQ(positive, grid->activeVoxelCount());
    EXPECT_EQ(g.activeVoxels, positive);
    EXPECT_GT(positive, 10000u);
}

TEST(Baker, GridFollowsFogVolumeConventions)
{
    const Template t = makeTemplate(kCloud);
    const BakedGrid g = bakeGrid(makeField(t, 8.0), 8.0, nullptr, SourceRef{});
    auto grid = gridOf(g);
    EXPECT_EQ(grid->getName(), "density");
    EXPECT_EQ(grid->getGridClass(), openvdb::GRID_FOG_VOLUME);
    EXPECT_EQ(grid->background(), 0.0f);
    EXPECT_TRUE(grid->transform().isLinear());
    EXPECT_EQ(grid->voxelSize(), openvdb::Vec3d(8.0));
    EXPECT_EQ(grid->transform().indexToWorld(openvdb::Coord(1, 2, 3)), openvdb::Vec3d(8, 16, 24));
    for (auto it = grid->cbeginValueOn(); it; ++it) {
        ASSERT_TRUE(std::isfinite(*it));
        ASSERT_GT(*it, 0.0f);
    }
    // Active box inside the union of the ellipsoids' boxes (in index space).
    const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
    const DensityField f = makeField(t, 8.0);
    for (int k = 0; k < 3; ++k) {
        EXPECT_GE(box.min()[k] * 8.0, f.boxMin()[size_t(k)]);
        EXPECT_LE(box.max()[k] * 8.0, f.boxMax()[size_t(k)]);
    }
}

TEST(Baker, BytesAreIndependentOfThreadCount)
{
    const Template t = makeTemplate(kCloud);
    std::string first;
    for (int threads : {1, 2, 8}) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
        const BakedGrid g = bakeGrid(makeField(t, 6.0), 6.0, nullptr, SourceRef{});
        const std::string bytes = serializeGrid(g, metaFor(6.0), OutputFormat::Vdb, false);
        if (first.empty()) first = bytes;
        EXPECT_EQ(bytes, first) << threads << " threads";
    }
}

TEST(Baker, FileReadsBackWithMetadataAndADeterministicUuid)
{
    const Template t = makeTemplate(kCloud);
    const BakedGrid g = bakeGrid(makeField(t, 10.0), 10.0, nullptr, SourceRef{});
    GridMetadata m = metaFor(10.0);
    m.seed = 4;
    m.noiseSeed = 9;
    const std::string bytes = serializeGrid(g, m, OutputFormat::Vdb, false);
    const std::string uuid = bytes.substr(21, 36);
    EXPECT_EQ(uuid[14], '4');
    EXPECT_EQ(uuid, serializeGrid(g, m, OutputFormat::Vdb, false).substr(21, 36));
    m.seed = 5;
    EXPECT_NE(uuid, serializeGrid(g, m, OutputFormat::Vdb, false).substr(21, 36));  // the hash sees the content
    m.seed = 4;

    std::istringstream is(bytes);
    openvdb::io::Stream stream(is);
    auto grids = stream.getGrids();
    ASSERT_EQ(grids->size(), 1u);
    auto back = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[0]);
    ASSERT_TRUE(back);
    EXPECT_EQ(back->metaValue<std::string>("cloudbake_up_axis"), "y");
    EXPECT_EQ(back->metaValue<int64_t>("cloudbake_seed"), 4);
    EXPECT_EQ(back->metaValue<int64_t>("cloudbake_noise_seed"), 9);
    EXPECT_EQ(back->metaValue<double>("cloudbake_voxel_size"), 10.0);
    EXPECT_EQ(back->metaValue<std::string>("cloudbake_source"), "{}");
    EXPECT_EQ(back->activeVoxelCount(), g.activeVoxels);
    // Half floats: values within half precision (relative 2^-11).
    const std::string halfBytes = serializeGrid(g, m, OutputFormat::Vdb, true);
    EXPECT_LT(halfBytes.size(), bytes.size());
    std::istringstream his(halfBytes);
    openvdb::io::Stream hstream(his);
    auto hgrid = openvdb::gridPtrCast<openvdb::FloatGrid>((*hstream.getGrids())[0]);
    auto acc = hgrid->getConstAccessor();
    for (auto it = back->cbeginValueOn(); it; ++it) ASSERT_NEAR(acc.getValue(it.getCoord()), *it, *it * 1e-3 + 1e-7);
}

TEST(Baker, NanoVdbMatchesTheOpenVdbGrid)
{
    const Template t = makeTemplate(kCloud);
    const BakedGrid g = bakeGrid(makeField(t, 10.0), 10.0, nullptr, SourceRef{});
    const std::string bytes = serializeGrid(g, metaFor(10.0), OutputFormat::NanoVdb, false);
    std::istringstream is(bytes);
    auto handle = nanovdb::io::readGrid(is);
    const nanovdb::NanoGrid<float>* nano = handle.grid<float>();
    ASSERT_NE(nano, nullptr);
    EXPECT_STREQ(nano->gridName(), "density");
    EXPECT_EQ(nano->gridClass(), nanovdb::GridClass::FogVolume);
    EXPECT_EQ(nano->activeVoxelCount(), g.activeVoxels);
    EXPECT_DOUBLE_EQ(nano->voxelSize()[0], 10.0);
    auto nacc = nano->getAccessor();
    auto grid = gridOf(g);
    for (auto it = grid->cbeginValueOn(); it; ++it) {
        const openvdb::Coord c = it.getCoord();
        ASSERT_EQ(nacc.getValue(nanovdb::Coord(c.x(), c.y(), c.z())), *it);
    }
}

TEST(Baker, FarFromOriginGridEqualsOriginGrid)
{
    // Translation by 102400 m = 10240 voxels = 400 noise periods (see density_test).
    const Template t = makeTemplate(kCloud);
    const double vs = 10.0;
    const BakedGrid a = bakeGrid(makeField(t, vs), vs, nullptr, SourceRef{});
    const BakedGrid b = bakeGrid(makeField(t, vs, {102400.0, 0.0, 102400.0}), vs, nullptr, SourceRef{});
    EXPECT_EQ(a.activeVoxels, b.activeVoxels);
    auto ga = gridOf(a), gb = gridOf(b);
    auto acc = gb->getConstAccessor();
    double maxDiff = 0;
    for (auto it = ga->cbeginValueOn(); it; ++it) {
        const openvdb::Coord c = it.getCoord() + openvdb::Coord(10240, 0, 10240);
        maxDiff = std::max(maxDiff, double(std::fabs(acc.getValue(c) - *it)));
    }
    EXPECT_LE(maxDiff, 1e-5);
}

TEST(Baker, StreamedFileEqualsSerializedBytes)
{
    // writeGrid streams a .vdb through a 1 MiB buffer, hashing as it goes, and writes the UUID
    // in place at the end: the file must be serializeGrid's bytes exactly (several buffers here).
    const Template t = makeTemplate(kCloud);
    const double vs = 2.0;
    const BakedGrid g = bakeGrid(makeField(t, vs), vs, nullptr, SourceRef{});
    const std::string want = serializeGrid(g, metaFor(vs), OutputFormat::Vdb, false);
    ASSERT_GT(want.size(), size_t(3) << 20);
    const std::string path = ::testing::TempDir() + "streamed.vdb";
    EXPECT_EQ(writeGrid(g, metaFor(vs), path, false, {}), want.size());
    std::ifstream in(path, std::ios::binary);
    const std::string got((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(got.size(), want.size());
    EXPECT_TRUE(got == want);
    std::remove(path.c_str());
}
