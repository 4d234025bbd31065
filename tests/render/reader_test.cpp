// The VDB reader (cloudbake::vdb, through render/src/volume/grid_io.cpp).
//
// cloudrender decodes VDB files itself (grid_io.cpp). Every storage variant OpenVDB
// writes must decode to exactly OpenVDB's values: compression none / zip / blosc, with
// and without active-mask compression (inactive values restored from one or two
// distinct values, or ±background), half floats, streams without grid offsets, tiles at
// every level, negative coordinates, several root entries.
#include "cloudbake/vdb/tree.h"
#include "cloudbake/render/grid_io.h"

#include "cloudbake/error.h"

#include "render_test_util.h"

#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>

#include <cstring>
#include <fstream>
#include <random>
#include <unistd.h>

using namespace cloudbake;
using namespace cloudbake::render;

namespace {

openvdb::FloatGrid::Ptr makeReaderGrid(float background)
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(background);
    grid->setName("density");
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    m.preScale(openvdb::Vec3d(0.5, 0.75, 1.5));
    m.postRotate(openvdb::math::Y_AXIS, 0.3);
    m.postTranslate(openvdb::Vec3d(-3.0, 7.0, 11.0));
    grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
    auto acc = grid->getAccessor();
    std::mt19937 rng(7);
    std::uniform_int_distribution<int> coord(-300, 300);
    std::uniform_real_distribution<float> value(0.f, 2.f);
    for (int i = 0; i < 3000; ++i) {
        const openvdb::Coord ijk(coord(rng), coord(rng) / 4, coord(rng));
        if (i % 3 == 0) acc.setValueOff(ijk, i % 2 ? -background : 0.25f);  // inactive values ≠ background
        else acc.setValue(ijk, value(rng));
    }
    // A dense block of leaves with some inactive voxels (mask-compressed, selection masks).
    for (int x = 40; x < 72; ++x)
        for (int y = -8; y < 8; ++y)
            for (int z = 0; z < 24; ++z) {
                if ((x + y + z) % 5 == 0) acc.setValueOff(openvdb::Coord(x, y, z), ((x + z) % 2) ? background : 0.5f);
                else acc.setValue(openvdb::Coord(x, y, z), 0.01f * float(x + 2 * y + 3 * z));
            }
    // Active tiles: a lower-node tile (8³), an upper-node tile (128³), a root tile (4096³).
    grid->tree().addTile(1, openvdb::Coord(-512, 0, 512), 0.7f, true);
    grid->tree().addTile(2, openvdb::Coord(4096, 0, 0), 0.3f, true);
    grid->tree().addTile(3, openvdb::Coord(-8192, -4096, 0), 0.2f, true);
    grid->tree().addTile(1, openvdb::Coord(-1024, 0, 512), 0.9f, false);  // an inactive tile
    return grid;
}

std::string tempVdb(const std::string& tag) { return cloudbake::render::testing::tempVdbPath("reader_" + tag); }

// Compare the decoded tree with what OpenVDB reads from the same file, at every voxel of
// every leaf, around the dense block and at tile corners (bit for bit).
void expectSameGrid(const openvdb::FloatGrid& ref, const FogGrid& g, const std::string& what)
{
    ASSERT_FALSE(g.empty()) << what;
    EXPECT_EQ(g.activeVoxelCount(), ref.activeVoxelCount()) << what;
    const openvdb::CoordBBox rb = ref.evalActiveVoxelBoundingBox();
    const BBox3 ib = g.indexBBox();
    EXPECT_EQ(ib.min.x, rb.min().x()) << what;
    EXPECT_EQ(ib.min.y, rb.min().y()) << what;
    EXPECT_EQ(ib.min.z, rb.min().z()) << what;
    EXPECT_EQ(ib.max.x, rb.max().x()) << what;
    EXPECT_EQ(ib.max.y, rb.max().y()) << what;
    EXPECT_EQ(ib.max.z, rb.max().z()) << what;
    vdb::FogAccessor acc(g.data().tree);
    auto racc = ref.getConstAccessor();
    size_t checked = 0, mismatches = 0;
    auto check = [&](const openvdb::Coord& c) {
        const float want = racc.getValue(c);
        const float got = acc.getValue(c.x(), c.y(), c.z());
        ++checked;
        if (std::memcmp(&want, &got, 4) != 0 && ++mismatches <= 5)
            ADD_FAILURE() << what << ": value at " << c << " is " << got << ", OpenVDB says " << want;
    };
    for (auto leaf = ref.tree().cbeginLeaf(); leaf; ++leaf)
        for (auto it = leaf->beginValueAll(); it; ++it) check(it.getCoord());
    for (int x = 30; x < 80; ++x)
        for (int y = -12; y < 12; ++y)
            for (int z = -4; z < 30; ++z) check(openvdb::Coord(x, y, z));
    for (const openvdb::Coord& c : {openvdb::Coord(-512, 0, 512), openvdb::Coord(-505, 7, 519), openvdb::Coord(4096, 0, 0),
                                    openvdb::Coord(4223, 127, 127), openvdb::Coord(-8192, -4096, 0), openvdb::Coord(-4097, -1, 4095),
                                    openvdb::Coord(-1024, 0, 512), openvdb::Coord(100000, 5, 5), openvdb::Coord(-3, -3, -3)})
        check(c);
    EXPECT_EQ(mismatches, 0u) << what << " (" << checked << " voxels checked)";
    // Transform: index → world as OpenVDB maps it.
    const openvdb::Vec3d w = ref.transform().indexToWorld(openvdb::Vec3d(3.25, -7.5, 11.0));
    const Vec3 ours = g.indexToWorld(Vec3(3.25, -7.5, 11.0));
    EXPECT_NEAR(ours.x, w.x(), 1e-9) << what;
    EXPECT_NEAR(ours.y, w.y(), 1e-9) << what;
    EXPECT_NEAR(ours.z, w.z(), 1e-9) << what;
}

} // namespace

TEST(Reader, DecodesEveryStorageVariantLikeOpenVdb)
{
    for (float background : {0.f, 0.125f}) {
        const auto grid = makeReaderGrid(background);
        for (uint32_t compression : std::initializer_list<uint32_t>{openvdb::io::COMPRESS_NONE, openvdb::io::COMPRESS_ZIP, openvdb::io::COMPRESS_BLOSC,
                                     openvdb::io::COMPRESS_ACTIVE_MASK, openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK,
                                     openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK}) {
            for (bool half : {false, true}) {
                const std::string what = "background " + std::to_string(background) + ", compression " + std::to_string(compression) +
                                         (half ? ", half" : "");
                grid->setSaveFloatAsHalf(half);
                const std::string path = tempVdb("file");
                openvdb::io::File file(path);
                file.setCompression(compression);
                file.write({grid});
                file.close();
                openvdb::FloatGrid::Ptr back;
                {
                    openvdb::io::File in(path);
                    in.open(/*delayLoad=*/false);
                    back = openvdb::gridPtrCast<openvdb::FloatGrid>(in.readGrid("density"));
                }
                ASSERT_TRUE(back);
                expectSameGrid(*back, loadFogGrid(path, ""), what);
                // A stream: no grid offsets, grids one after another.
                {
                    std::ofstream os(path, std::ios::binary | std::ios::trunc);
                    openvdb::io::Stream stream(os);
                    stream.setCompression(compression);
                    auto other = openvdb::FloatGrid::create(1.f);  // a grid before the chosen one
                    other->setName("other");
                    other->tree().setValue(openvdb::Coord(1, 2, 3), 4.f);
                    stream.write({other, grid});
                }
                expectSameGrid(*back, loadFogGrid(path, "density"), what + ", stream");
                ::unlink(path.c_str());
            }
        }
    }
}

TEST(Reader, AStreamsLastVectorGridIsListedNotWalked)
{
    // cloudbake's animated frames: density, then velocity, in a stream (no grid offsets).
    openvdb::initialize();
    auto d = openvdb::FloatGrid::create(0.f);
    d->setName("density");
    d->setGridClass(openvdb::GRID_FOG_VOLUME);
    d->tree().setValueOn(openvdb::Coord(1, 2, 3), 0.5f);
    auto vel = openvdb::Vec3SGrid::create();
    vel->setName("velocity");
    vel->tree().setValueOn(openvdb::Coord(1, 2, 3), openvdb::Vec3s(1, 2, 3));
    const std::string path = tempVdb("stream_vectors");
    {
        std::ofstream os(path, std::ios::binary | std::ios::trunc);
        openvdb::io::Stream(os).write({d, vel});
    }
    const std::vector<GridInfo> grids = listGrids(path);
    ASSERT_EQ(grids.size(), 2u);
    EXPECT_EQ(grids[1].type, "Tree_vec3s_5_4_3");
    const FogGrid g = loadFogGrid(path, "");
    EXPECT_EQ(g.name(), "density");
    EXPECT_EQ(g.activeVoxelCount(), 1u);
    // A vector grid before another one cannot be walked past: refused, saying so.
    {
        std::ofstream os(path, std::ios::binary | std::ios::trunc);
        openvdb::io::Stream(os).write({vel, d});
    }
    try {
        listGrids(path);
        ADD_FAILURE() << "a vector grid before the density was walked";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Input);
        EXPECT_NE(std::string(e.what()).find("without grid offsets"), std::string::npos) << e.what();
    }
    ::unlink(path.c_str());
}

TEST(Reader, ListsGridsAndRefusesLevelSetsAndVectors)
{
    openvdb::initialize();
    auto ls = openvdb::FloatGrid::create(3.f);
    ls->setName("surface");
    ls->setGridClass(openvdb::GRID_LEVEL_SET);
    auto vel = openvdb::Vec3SGrid::create();
    vel->setName("velocity");
    const std::string path = tempVdb("kinds");
    openvdb::io::File(path).write({ls, vel});
    const std::vector<GridInfo> grids = listGrids(path);
    ASSERT_EQ(grids.size(), 2u);
    EXPECT_EQ(grids[0].name, "surface");
    EXPECT_EQ(grids[0].gridClass, "level set");
    EXPECT_EQ(grids[1].type, "Tree_vec3s_5_4_3");
    for (const char* name : {"", "surface", "velocity"}) {
        try {
            loadFogGrid(path, name);
            ADD_FAILURE() << "grid '" << name << "' accepted";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Input);
            EXPECT_NE(std::string(e.what()).find("'velocity' (Tree_vec3s_5_4_3"), std::string::npos) << e.what();
        }
    }
    ::unlink(path.c_str());
}
