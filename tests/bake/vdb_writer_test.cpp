// cloudbake's .vdb writer (vdb_writer.h) against OpenVDB's: the same bytes as io::Stream and
// io::File write (the header's random UUID aside: ours is given, so the test copies
// OpenVDB's into ours), for empty grids, tiles, one leaf, every mask-compression case,
// many leaves, several grids and file metadata, half floats, other compressions, any thread
// count and memory cap; and cloudbake's serializeGrid equal to OpenVDB's io::Stream.
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/vdb_io.h"
#include "output/vdb_writer.h"
#include "test_helpers.h"

#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include <unistd.h>

using namespace cloudbake;
using namespace cloudbake::bake;
using cloudbake::bake::testing::makeField;
using cloudbake::bake::testing::makeTemplate;

namespace {

namespace io = openvdb::io;
using openvdb::Coord;
using openvdb::FloatGrid;

constexpr size_t kUuidAt = 21, kUuidLength = 36;

struct Case {
    uint32_t compression = io::COMPRESS_BLOSC | io::COMPRESS_ACTIVE_MASK;
    bool stats = true;
    bool seekable = false;
};

std::string readFile(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// OpenVDB's own bytes: io::Stream (no offsets) or io::File (seekable, offsets).
std::string openvdbBytes(const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta, const Case& c)
{
    if (!c.seekable) {
        std::ostringstream os(std::ios_base::binary);
        io::Stream stream(os);
        stream.setCompression(c.compression);
        stream.setGridStatsMetadataEnabled(c.stats);
        stream.write(grids, meta);
        return os.str();
    }
    const std::string path = ::testing::TempDir() + "vdb_writer_reference." + std::to_string(::getpid()) + ".vdb";
    io::File file(path);
    file.setCompression(c.compression);
    file.setGridStatsMetadataEnabled(c.stats);
    file.write(grids, meta);
    std::string bytes = readFile(path);
    std::remove(path.c_str());
    return bytes;
}

std::string ourBytes(const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta, const Case& c, const std::string& uuid,
                     size_t keepBytes = 0, size_t perChunk = 32)
{
    VdbArchiveOptions o;
    o.compression = c.compression;
    o.gridStats = c.stats;
    o.seekable = c.seekable;
    o.uuid = uuid;
    o.keepBytes = keepBytes;
    o.leavesPerChunk = perChunk;
    std::ostringstream os(std::ios_base::binary);
    writeVdbArchive(os, grids, meta, o);
    return os.str();
}

// The first differing byte, for a readable failure.
std::string firstDifference(const std::string& a, const std::string& b)
{
    const size_t n = std::min(a.size(), b.size());
    for (size_t i = 0; i < n; ++i)
        if (a[i] != b[i]) return "first difference at byte " + std::to_string(i) + " of " + std::to_string(a.size()) + "/" + std::to_string(b.size());
    return a.size() == b.size() ? "equal" : "sizes " + std::to_string(a.size()) + " and " + std::to_string(b.size());
}

// Our bytes equal OpenVDB's for every case, thread count, memory cap and chunk size.
void expectSameBytes(const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta = openvdb::MetaMap())
{
    std::vector<Case> cases;
    for (uint32_t compression :
         {uint32_t(io::COMPRESS_BLOSC | io::COMPRESS_ACTIVE_MASK), uint32_t(io::COMPRESS_ZIP | io::COMPRESS_ACTIVE_MASK),
          uint32_t(io::COMPRESS_BLOSC), uint32_t(io::COMPRESS_ACTIVE_MASK), uint32_t(io::COMPRESS_NONE)})
        for (bool seekable : {false, true}) cases.push_back({compression, true, seekable});
    cases.push_back({io::COMPRESS_BLOSC | io::COMPRESS_ACTIVE_MASK, false, false});
    for (const Case& c : cases) {
        const std::string want = openvdbBytes(grids, meta, c);
        ASSERT_GE(want.size(), kUuidAt + kUuidLength);
        const std::string uuid = want.substr(kUuidAt, kUuidLength);
        const std::string label = "compression " + io::compressionToString(c.compression) + (c.seekable ? ", io::File" : ", io::Stream") +
                                  (c.stats ? "" : ", no stats");
        for (int threads : {1, 2}) {
            tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
            const std::string got = ourBytes(grids, meta, c, uuid);
            EXPECT_TRUE(got == want) << label << ", " << threads << " threads: " << firstDifference(got, want);
            // Nothing kept between the passes (every chunk serialised again), odd chunk sizes.
            for (size_t perChunk : {size_t(1), size_t(7)}) {
                const std::string again = ourBytes(grids, meta, c, uuid, /*keepBytes=*/1, perChunk);
                EXPECT_TRUE(again == want) << label << ", " << threads << " threads, nothing kept, " << perChunk
                                           << " leaves per chunk: " << firstDifference(again, want);
            }
        }
    }
}

FloatGrid::Ptr fog(const std::string& name = "density", float background = 0.0f)
{
    FloatGrid::Ptr g = FloatGrid::create(background);
    g->setName(name);
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    g->setTransform(openvdb::math::Transform::createLinearTransform(10.0));
    return g;
}

openvdb::GridCPtrVec one(const openvdb::GridBase::ConstPtr& g) { return openvdb::GridCPtrVec{g}; }

// Leaves with random values, some voxels active, over a few internal nodes.
FloatGrid::Ptr randomGrid(size_t leaves, unsigned seed)
{
    FloatGrid::Ptr g = fog();
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> pos(-300, 300), voxel(0, 7);
    std::uniform_real_distribution<float> value(0.0f, 1.0f);
    auto acc = g->getAccessor();
    while (g->tree().leafCount() < leaves) {
        const Coord origin(pos(rng) & ~7, pos(rng) & ~7, pos(rng) & ~7);
        const int filled = std::uniform_int_distribution<int>(1, 512)(rng);
        for (int n = 0; n < filled; ++n) acc.setValueOn(origin.offsetBy(voxel(rng), voxel(rng), voxel(rng)), value(rng));
    }
    return g;
}

} // namespace

TEST(VdbWriter, EmptyGridsAndNoGrids)
{
    openvdb::initialize();
    expectSameBytes(one(fog()));
    expectSameBytes(openvdb::GridCPtrVec{});
    expectSameBytes(openvdb::GridCPtrVec{nullptr, fog("a"), nullptr});  // null entries skipped
}

TEST(VdbWriter, OneLeaf)
{
    openvdb::initialize();
    FloatGrid::Ptr g = fog();
    g->tree().setValueOn(Coord(1, 2, 3), 0.5f);
    expectSameBytes(one(g));
    g->setSaveFloatAsHalf(true);
    expectSameBytes(one(g));
}

TEST(VdbWriter, TilesAndLeaves)
{
    openvdb::initialize();
    FloatGrid::Ptr g = fog();
    g->tree().addTile(/*level=*/2, Coord(4096, 0, 0), 0.25f, true);  // an upper-node tile in the root
    g->tree().addTile(/*level=*/1, Coord(0, 0, 0), 0.75f, true);     // a lower-node tile
    g->tree().addTile(/*level=*/1, Coord(128, 0, 0), 0.5f, false);   // inactive, not the background
    g->sparseFill(openvdb::CoordBBox(Coord(-200, -8, -8), Coord(-1, 7, 7)), 0.125f, true);
    for (int i = 0; i < 40; ++i) g->tree().setValueOn(Coord(300 + 8 * i, 5, -9), 0.01f * float(i));
    g->tree().root().addTile(Coord(-9000, 0, 0), 2.0f, true);         // a root tile
    expectSameBytes(one(g));
    g->setSaveFloatAsHalf(true);
    expectSameBytes(one(g));
}

TEST(VdbWriter, EveryMaskCompressionCase)
{
    // io::writeCompressedValues' codes for the inactive values of a leaf: background only,
    // -background, one other value, background and one other, two others, more than two; and
    // leaves with no active voxel (with half floats OpenVDB then writes no values chunk at all).
    openvdb::initialize();
    FloatGrid::Ptr g = fog("density", 2.0f);
    auto acc = g->getAccessor();
    int n = 0;
    // A leaf whose inactive voxels take the values `inactive` in turn, with or without a few
    // active voxels.
    auto leaf = [&](std::vector<float> inactive, bool active) {
        const Coord o(8 * n++, 0, 0);
        acc.touchLeaf(o);
        for (int i = 0; i < 512; ++i) {
            const Coord c = o.offsetBy(i >> 6, (i >> 3) & 7, i & 7);
            if (active && i % 37 == 0) acc.setValueOn(c, 0.5f + float(i));
            else if (!inactive.empty()) acc.setValueOff(c, inactive[size_t(i) % inactive.size()]);
        }
    };
    for (bool active : {true, false}) {
        leaf({}, active);               // background only
        leaf({-2.0f}, active);          // -background
        leaf({7.0f}, active);           // one other value
        leaf({2.0f, 7.0f}, active);     // background and one other
        leaf({2.0f, -2.0f}, active);    // background and -background
        leaf({7.0f, 9.0f}, active);     // two others
        leaf({7.0f, 9.0f, 2.0f}, active);  // more than two
    }
    ASSERT_EQ(g->tree().leafCount(), 14u);
    for (auto c : {openvdb::GRID_FOG_VOLUME, openvdb::GRID_UNKNOWN}) {  // zip on fog volumes: dropped
        g->setGridClass(c);
        for (bool half : {false, true}) {
            g->setSaveFloatAsHalf(half);
            expectSameBytes(one(g));
        }
    }
}

TEST(VdbWriter, ManyLeaves)
{
    openvdb::initialize();
    FloatGrid::Ptr g = randomGrid(1500, 1);
    expectSameBytes(one(g));
}

TEST(VdbWriter, SeveralGridsAndFileMetadata)
{
    // Names as Archive::write makes them unique (the same name twice, no name), grid classes
    // and metadata of several types, file-level metadata.
    openvdb::initialize();
    FloatGrid::Ptr a = randomGrid(50, 2), b = randomGrid(20, 3), c = fog(""), d = randomGrid(5, 4);
    b->setGridClass(openvdb::GRID_UNKNOWN);
    b->setSaveFloatAsHalf(true);
    c->tree().setValueOn(Coord(-5, 6, -7), 3.0f);
    d->setName("other");
    d->setGridClass(openvdb::GRID_LEVEL_SET);
    a->insertMeta("cloudbake_version", openvdb::StringMetadata("1.2.3"));
    a->insertMeta("cloudbake_seed", openvdb::Int64Metadata(-1));
    a->insertMeta("cloudbake_voxel_size", openvdb::DoubleMetadata(10.0));
    a->insertMeta("a_vec", openvdb::Vec3IMetadata(openvdb::Vec3i(1, 2, 3)));
    a->insertMeta("a_bool", openvdb::BoolMetadata(true));
    a->insertMeta("a_float", openvdb::FloatMetadata(0.5f));
    openvdb::MetaMap file;
    file.insertMeta("creator", openvdb::StringMetadata("cloudbake"));
    file.insertMeta("count", openvdb::Int32Metadata(4));
    file.insertMeta("scale", openvdb::Vec3DMetadata(openvdb::Vec3d(1, 2, 3)));
    expectSameBytes(openvdb::GridCPtrVec{a, b, c, d}, file);
}

TEST(VdbWriter, VelocityBesideDensity)
{
    // A Vec3SGrid (the velocity of animated bakes) with the density's topology, after it;
    // floats and half floats, inactive values of the background and not.
    openvdb::initialize();
    FloatGrid::Ptr d = randomGrid(300, 5);
    auto v = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
    v->setName("velocity");
    v->setVectorType(openvdb::VEC_CONTRAVARIANT_RELATIVE);
    v->setTransform(d->transform().copy());
    v->tree().topologyUnion(d->tree());
    std::mt19937 rng(9);
    std::uniform_real_distribution<float> value(-20.0f, 20.0f);
    for (auto it = v->tree().beginValueOn(); it; ++it) it.setValue(openvdb::Vec3s(value(rng), value(rng), value(rng)));
    expectSameBytes(openvdb::GridCPtrVec{d, v});
    auto h = v->deepCopy();
    h->setSaveFloatAsHalf(true);
    h->tree().setValueOff(openvdb::Coord(d->tree().cbeginLeaf()->origin()), openvdb::Vec3s(1.0f, 2.0f, 3.0f));
    expectSameBytes(openvdb::GridCPtrVec{d, h});
}

TEST(VdbWriter, RefusesWhatItDoesNotWrite)
{
    openvdb::initialize();
    std::ostringstream os;
    EXPECT_THROW(writeVdbArchive(os, one(openvdb::Vec3DGrid::create()), openvdb::MetaMap()), std::invalid_argument);
    FloatGrid::Ptr g = fog();
    FloatGrid::Ptr shared = FloatGrid::create(g->treePtr());
    EXPECT_THROW(writeVdbArchive(os, openvdb::GridCPtrVec{g, shared}, openvdb::MetaMap()), std::invalid_argument);
    VdbArchiveOptions bad;
    bad.uuid = "short";
    EXPECT_THROW(writeVdbArchive(os, one(g), openvdb::MetaMap(), bad), std::invalid_argument);
}

TEST(VdbWriter, FileReadsBackWithDelayedLoadingAndClipping)
{
    // io::File reads our seekable file by its offsets, delay-loading the leaves (the
    // "file_delayed_load" sizes skip the buffers of clipped leaves).
    openvdb::initialize();
    FloatGrid::Ptr g = randomGrid(800, 5);
    VdbArchiveOptions o;
    o.seekable = true;
    const std::string path = ::testing::TempDir() + "vdb_writer_ours." + std::to_string(::getpid()) + ".vdb";
    {
        std::ofstream out(path, std::ios::binary);
        writeVdbArchive(out, one(g), openvdb::MetaMap(), o);
    }
    io::File file(path);
    file.open(/*delayLoad=*/true);
    auto back = openvdb::gridPtrCast<FloatGrid>(file.readGrid("density"));
    ASSERT_TRUE(back);
    EXPECT_EQ(back->activeVoxelCount(), g->activeVoxelCount());
    auto acc = g->getConstAccessor();
    for (auto it = back->cbeginValueAll(); it; ++it) {
        ASSERT_EQ(acc.getValue(it.getCoord()), *it);
        ASSERT_EQ(acc.isValueOn(it.getCoord()), it.isValueOn());
    }
    const openvdb::BBoxd clip(openvdb::Vec3d(0, 0, 0), openvdb::Vec3d(1500, 1500, 1500));
    auto part = openvdb::gridPtrCast<FloatGrid>(file.readGrid("density", clip));
    ASSERT_TRUE(part);
    EXPECT_GT(part->activeVoxelCount(), 0u);
    EXPECT_LT(part->activeVoxelCount(), g->activeVoxelCount());
    for (auto it = part->cbeginValueOn(); it; ++it) ASSERT_EQ(acc.getValue(it.getCoord()), *it);
    file.close();
    std::remove(path.c_str());
}

TEST(VdbWriter, CloudbakeBytesEqualOpenVdbStream)
{
    // serializeGrid (cloudbake's writer, hashed UUID) against the same through OpenVDB's
    // io::Stream: every byte, with all of cloudbake's metadata, for 1 and 2 threads, half too.
    const std::vector<Ellipsoid> cloud = {{{0, 1200, 0}, {300, 150, 200}}, {{150, 1300, 50}, {180, 130, 150}}};
    const Template t = makeTemplate(cloud);
    GridMetadata m;
    m.name = "test";
    m.source = "{\"cloudbake\": 1}";
    m.sourceKind = "template";
    m.seed = 3;
    m.noiseSeed = 7;
    m.voxelSize = 4.0;
    m.instanceBoxes = {{-300, 1050, -200, 330, 1430, 200}};
    m.frame = 12;
    m.time = 0.5;
    m.fps = 24;
    m.tileIndex = 2;
    m.tileCount = 4;
    m.sceneHash = "abc";
    m.tileLayout = "2x2";
    m.tileBox = "0 10 -inf +inf";
    for (bool velocity : {false, true}) {
    const BakedGrid g = bakeGrid(makeField(t, 4.0), 4.0, nullptr, SourceRef{}, nullptr, velocity);
    for (bool half : {false, true}) {
        const std::string want = serializeGridWithOpenVdb(g, m, half);
        for (int threads : {1, 2}) {
            tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
            const std::string got = serializeGrid(g, m, OutputFormat::Vdb, half);
            EXPECT_TRUE(got == want) << threads << " threads, half " << half << ", velocity " << velocity << ": "
                                     << firstDifference(got, want);
        }
    }
    }
}
