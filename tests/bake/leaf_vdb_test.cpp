// The OpenVDB-free .vdb writer of a LeafGrid (leaf_vdb.h) against today's .vdb path: for
// LeafGrids of many shapes (empty, single voxels, all active, random origins across root
// nodes and negative coordinates, leaves sharing internal nodes, incompressible values,
// empty masks, every mask-compression code, ~2000 leaves, half floats, every metadata option,
// memory caps and chunk sizes), serializeLeafGrid's bytes equal serializeGrid's for the
// FloatGrid holding the same leaves; leafGridStats equals OpenVDB's statistics;
// writeLeafGrid writes the same bytes and fails as writeGrid does.
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/leaf_grid.h"
#include "cloudbake/bake/leaf_vdb.h"
#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/error.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <random>
#include <set>
#include <tuple>

using namespace cloudbake;
using namespace cloudbake::bake;

namespace {

using openvdb::Coord;
using openvdb::FloatGrid;
using LeafT = openvdb::FloatTree::LeafNodeType;

// A leaf as the test describes it (before it goes into a LeafGrid).
struct TestLeaf {
    std::array<int32_t, 3> origin{};
    uint64_t mask[8] = {};
    float values[512] = {};
};

std::unique_ptr<LeafGrid> makeLeafGrid(const std::vector<TestLeaf>& leaves, double voxelSize)
{
    auto g = std::make_unique<LeafGrid>(leaves.size(), voxelSize);
    for (const TestLeaf& t : leaves) {
        LeafData& d = g->add();
        std::memcpy(d.mask, t.mask, sizeof d.mask);
        std::memcpy(d.values, t.values, sizeof d.values);
        for (int k = 0; k < 3; ++k) d.origin[k] = t.origin[k];
    }
    g->sortTreeOrder();
    return g;
}

// The FloatGrid of the same leaves, as bakeGrid makes it.
BakedGrid makeBakedGrid(const std::vector<TestLeaf>& leaves, double voxelSize)
{
    openvdb::initialize();
    auto grid = FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(voxelSize));
    for (const TestLeaf& t : leaves) {
        auto* leaf = new LeafT(Coord(t.origin[0], t.origin[1], t.origin[2]), 0.0f);
        for (openvdb::Index n = 0; n < LeafT::SIZE; ++n) {
            leaf->setValueOnly(n, t.values[n]);  // then the state (setActiveState keeps the value)
            if ((t.mask[n / 64] >> (n % 64)) & 1) leaf->setActiveState(n, true);
        }
        grid->tree().addLeaf(leaf);
    }
    BakedGrid out;
    const auto& tree = grid->constTree();
    out.activeVoxels = tree.activeVoxelCount();
    const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
    if (out.activeVoxels > 0)
        for (int k = 0; k < 3; ++k) {
            out.activeMin[size_t(k)] = box.min()[k];
            out.activeMax[size_t(k)] = box.max()[k];
        }
    out.voxelSize = voxelSize;
    out.leafCount = tree.leafCount();
    out.inCoreBytes = tree.memUsage();
    out.grid = grid;
    return out;
}

GridMetadata baseMeta(double voxelSize)
{
    GridMetadata m;
    m.name = "leafy";
    m.source = "{\"name\": \"leafy\", \"voxel_size\": 2.5}";
    m.sourceKind = "template";
    m.seed = 7;
    m.noiseSeed = 42;
    m.voxelSize = voxelSize;
    return m;
}

void expectSameBytes(const std::string& expected, const std::string& actual, const std::string& what)
{
    if (expected == actual) return;
    // The first difference outside the header's UUID (hashed from all the bytes, so it
    // differs whenever anything does), else the UUID's.
    constexpr size_t kUuidAt = 21, kUuidLength = 36;
    size_t i = 0;
    while (i < expected.size() && i < actual.size() && (expected[i] == actual[i] || (i >= kUuidAt && i < kUuidAt + kUuidLength)))
        ++i;
    if (i == expected.size() && i == actual.size()) i = kUuidAt;
    ADD_FAILURE() << what << ": the bytes differ at offset " << i << " (expected " << expected.size()
                  << " bytes, got " << actual.size() << ")";
}

// Both writers on the same leaves, half on and off; and the statistics.
void checkLeaves(const std::vector<TestLeaf>& leaves, const std::string& what, double voxelSize = 2.5,
                 const GridMetadata* meta = nullptr)
{
    const auto lg = makeLeafGrid(leaves, voxelSize);
    const BakedGrid bg = makeBakedGrid(leaves, voxelSize);
    const GridMetadata m = meta ? *meta : baseMeta(voxelSize);
    for (bool half : {false, true}) {
        const std::string expected = serializeGrid(bg, m, OutputFormat::Vdb, half);
        const std::string actual = serializeLeafGrid(*lg, m, half);
        expectSameBytes(expected, actual, what + (half ? " (half)" : ""));
    }
    const auto grid = std::static_pointer_cast<FloatGrid>(bg.grid);
    const LeafGridStats st = leafGridStats(*lg);
    EXPECT_EQ(st.activeVoxels, grid->tree().activeVoxelCount()) << what;
    EXPECT_EQ(st.memUsage, grid->tree().memUsage()) << what;
    const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
    for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(st.bboxMin[k], box.min()[k]) << what << " axis " << k;
        EXPECT_EQ(st.bboxMax[k], box.max()[k]) << what << " axis " << k;
    }
}

TestLeaf leafAt(int32_t x, int32_t y, int32_t z)
{
    TestLeaf t;
    t.origin = {x, y, z};
    return t;
}

void setActive(TestLeaf& t, int n, float v)
{
    t.mask[n / 64] |= uint64_t(1) << (n % 64);
    t.values[n] = v;
}

// Random leaves: origins drawn from a few clusters (so leaves share 16³ and 32³ nodes) and
// anywhere in ±range (other root nodes, negative coordinates), each with a random fill.
std::vector<TestLeaf> randomLeaves(size_t count, uint32_t seed, int32_t range = 20000)
{
    std::mt19937 rng(seed);
    std::set<std::tuple<int32_t, int32_t, int32_t>> used;
    std::vector<TestLeaf> out;
    std::uniform_int_distribution<int32_t> far(-range / 8, range / 8), near(-12, 12), pick(0, 9);
    std::uniform_real_distribution<float> value(0.0f, 3.0f);
    const std::array<std::array<int32_t, 3>, 3> clusters{{{0, 0, 0}, {-4096, 128, 4088}, {8192, -8200, -16}}};
    while (out.size() < count) {
        std::array<int32_t, 3> o;
        if (pick(rng) < 7) {
            const auto& c = clusters[size_t(pick(rng)) % 3];
            for (int k = 0; k < 3; ++k) o[size_t(k)] = c[size_t(k)] + 8 * near(rng);
        } else {
            for (int k = 0; k < 3; ++k) o[size_t(k)] = 8 * far(rng);
        }
        if (!used.insert({o[0], o[1], o[2]}).second) continue;
        TestLeaf t = leafAt(o[0], o[1], o[2]);
        const int kind = pick(rng);
        for (int n = 0; n < 512; ++n) {
            const bool on = kind < 3 ? true : kind < 6 ? (rng() % 4 != 0) : kind < 9 ? (rng() % 16 == 0) : false;
            if (on) setActive(t, n, kind == 1 ? 1.0f : value(rng));
        }
        if (kind == 9) setActive(t, int(rng() % 512), value(rng));
        out.push_back(t);
    }
    return out;
}

TEST(LeafVdb, EmptyGrid)
{
    checkLeaves({}, "no leaves");
}

TEST(LeafVdb, SingleVoxelLeaves)
{
    std::vector<TestLeaf> leaves;
    for (int n : {0, 1, 7, 8, 63, 64, 200, 511}) {
        TestLeaf t = leafAt(8 * n, -8 * n, 16);
        setActive(t, n, 0.5f + float(n));
        leaves.push_back(t);
        checkLeaves({t}, "one voxel at offset " + std::to_string(n));
    }
    checkLeaves(leaves, "single-voxel leaves");
}

TEST(LeafVdb, AllActiveLeaves)
{
    std::vector<TestLeaf> leaves;
    std::mt19937 rng(3);
    for (int i = 0; i < 5; ++i) {
        TestLeaf t = leafAt(8 * i, 0, -8 * i);
        for (int n = 0; n < 512; ++n) setActive(t, n, i == 0 ? 1.0f : float(rng() % 1000) / 7.0f);
        leaves.push_back(t);
    }
    checkLeaves(leaves, "all-active leaves");
}

TEST(LeafVdb, IncompressibleValues)
{
    // Random bits (finite): Blosc cannot compress them.
    std::mt19937 rng(11);
    std::vector<TestLeaf> leaves;
    for (int i = 0; i < 3; ++i) {
        TestLeaf t = leafAt(0, 8 * i, 0);
        for (int n = 0; n < 512; ++n) {
            if (i == 2 && n % 3 == 0) continue;
            uint32_t bits;
            float f;
            do {
                bits = uint32_t(rng());
                std::memcpy(&f, &bits, 4);
            } while (!std::isfinite(f));
            setActive(t, n, f);
        }
        leaves.push_back(t);
    }
    checkLeaves(leaves, "incompressible leaves");
}

TEST(LeafVdb, EmptyMaskLeaf)
{
    TestLeaf empty = leafAt(-8, -8, -8);
    TestLeaf one = leafAt(0, 0, 0);
    setActive(one, 5, 2.0f);
    checkLeaves({empty}, "a leaf with no active voxel");
    checkLeaves({empty, one}, "an empty leaf beside a full one");
}

TEST(LeafVdb, InactiveValuesOfEveryMaskCode)
{
    // Inactive values other than 0 (the baker writes none): each of MaskCompress's codes.
    std::vector<std::vector<float>> patterns = {
        {-0.0f},             // -background: still "the background"
        {3.0f},              // one non-background value
        {3.0f, 0.0f},        // a value and the background
        {0.0f, 3.0f},        // the background first
        {3.0f, 4.0f},        // two non-background values
        {3.0f, 4.0f, 5.0f},  // more: all values written
        {1e-6f, 70000.0f},   // rounding to half, overflow to infinity
    };
    std::vector<TestLeaf> all;
    int i = 0;
    for (const auto& p : patterns) {
        TestLeaf t = leafAt(8 * i, 8 * i, 8 * i);
        for (int n = 0; n < 512; ++n) {
            if (n % 5 == 0) setActive(t, n, 1.5f + float(n));
            else t.values[n] = p[size_t(n) % p.size()];
        }
        checkLeaves({t}, "inactive pattern " + std::to_string(i));
        all.push_back(t);
        ++i;
    }
    checkLeaves(all, "every inactive pattern");
}

TEST(LeafVdb, HalfRounding)
{
    // Values across the float range and at half's rounding and range boundaries.
    std::vector<float> special = {0.0f, -0.0f, 1.0f, -1.0f, 65504.0f, 65519.99f, 65520.0f, 1e10f, -1e30f,
                                  std::numeric_limits<float>::max(), std::numeric_limits<float>::min(),
                                  std::numeric_limits<float>::denorm_min(), 5.96e-8f, 2.98e-8f, 2.9802326e-8f,
                                  2.9802328e-8f, 6.1035156e-5f, 6.1e-5f, 1.0009765625f, 1.00048828125f,
                                  1.00146484375f, 2049.0f, 2051.0f, 3.0e-6f, -7.5e-7f};
    std::mt19937 rng(5);
    std::vector<TestLeaf> leaves;
    for (int l = 0; l < 64; ++l) {
        TestLeaf t = leafAt(8 * l, 0, 0);
        for (int n = 0; n < 512; ++n) {
            float f;
            if (l == 0 && size_t(n) < special.size()) f = special[size_t(n)];
            else {
                do {
                    const uint32_t bits = uint32_t(rng());
                    std::memcpy(&f, &bits, 4);
                } while (!std::isfinite(f));
                if (l % 2) f = std::ldexp(std::fabs(std::fmod(f, 1.0f)) + 0.5f, int(rng() % 60) - 30);
            }
            if (l % 3 == 2 && n % 2) t.values[n] = 0.0f;
            else setActive(t, n, f);
        }
        leaves.push_back(t);
    }
    checkLeaves(leaves, "half rounding");
}

TEST(LeafVdb, RandomLeavesAcrossRootNodes)
{
    checkLeaves(randomLeaves(300, 1), "300 random leaves");
    checkLeaves(randomLeaves(2000, 2), "2000 random leaves", 0.125);
}

TEST(LeafVdb, DenseBlockFillsInternalNodes)
{
    // Every leaf of one 128³ node (4096 children: no tile slot left) and a neighbour.
    std::vector<TestLeaf> leaves;
    for (int x = 0; x < 16; ++x)
        for (int y = 0; y < 16; ++y)
            for (int z = 0; z < 16; ++z) {
                TestLeaf t = leafAt(8 * x - 128, 8 * y, 8 * z);
                setActive(t, (x + y + z) % 512, 1.0f);
                leaves.push_back(t);
            }
    leaves.push_back(leafAt(0, 0, 0));
    setActive(leaves.back(), 0, 2.0f);
    checkLeaves(leaves, "a full 16³ node");
}

TEST(LeafVdb, EveryMetadataOption)
{
    const auto leaves = randomLeaves(50, 9);
    GridMetadata m = baseMeta(0.75);
    m.seed = -1;
    checkLeaves(leaves, "seed -1", 0.75, &m);
    m.frame = 12;
    m.time = 0.5;
    m.fps = 24;
    checkLeaves(leaves, "frame", 0.75, &m);
    m.instanceBoxes = {{-1.5, 0, 2, 3, 4.25, 5}, {0.1, 0.2, 0.3, 1e9, 2, 3}};
    checkLeaves(leaves, "instance boxes", 0.75, &m);
    m.tileIndex = 2;
    m.tileCount = 4;
    m.sceneHash = "abc123";
    m.tileLayout = "2x2 x 0 8 z 0 8";
    m.tileBox = "-inf 8 0 +inf";
    checkLeaves(leaves, "tile", 0.75, &m);
    m.source = "";
    m.name = "";
    checkLeaves(leaves, "empty strings", 0.75, &m);
}

TEST(LeafVdb, SameBytesForAnyCapChunkAndThreads)
{
    const auto leaves = randomLeaves(700, 4);
    const auto lg = makeLeafGrid(leaves, 1.0);
    const GridMetadata m = baseMeta(1.0);
    for (bool half : {false, true}) {
        const std::string ref = serializeLeafGrid(*lg, m, half);
        for (size_t keep : {size_t(1), size_t(5000), size_t(200000)})
            for (size_t chunk : {size_t(1), size_t(7), size_t(32), size_t(1000)})
                expectSameBytes(ref, detail::serializeLeafGridWith(*lg, m, half, keep, chunk),
                                "keep " + std::to_string(keep) + " chunk " + std::to_string(chunk));
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        expectSameBytes(ref, serializeLeafGrid(*lg, m, half), "one thread");
    }
}

std::string readFile(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST(LeafVdb, WriteLeafGridWritesTheSameBytes)
{
    const auto leaves = randomLeaves(400, 6);
    const auto lg = makeLeafGrid(leaves, 2.0);
    const BakedGrid bg = makeBakedGrid(leaves, 2.0);
    const GridMetadata m = baseMeta(2.0);
    const std::string dir = ::testing::TempDir() + std::to_string(::getpid()) + "_";
    for (bool half : {false, true}) {
        const std::string path = dir + "leaf_vdb_write.vdb", ref = dir + "leaf_vdb_ref.vdb";
        const size_t n = writeLeafGrid(*lg, m, path, half, {});
        const std::string bytes = readFile(path);
        EXPECT_EQ(n, bytes.size());
        expectSameBytes(serializeLeafGrid(*lg, m, half), bytes, "writeLeafGrid");
        writeGrid(bg, m, ref, half, {});
        expectSameBytes(readFile(ref), bytes, "writeGrid's file");
        std::remove(path.c_str());
        std::remove(ref.c_str());
    }
    // No leaves: the header, metadata and an empty tree.
    const auto none = makeLeafGrid({}, 2.0);
    const std::string path = dir + "leaf_vdb_empty.vdb";
    writeLeafGrid(*none, m, path, false, {});
    expectSameBytes(serializeLeafGrid(*none, m, false), readFile(path), "writeLeafGrid, no leaves");
    std::remove(path.c_str());
}

TEST(LeafVdb, WriteLeafGridRefusesInputsAndLeavesNoFileOnError)
{
    const auto lg = makeLeafGrid(randomLeaves(20, 8), 1.0);
    const GridMetadata m = baseMeta(1.0);
    const std::string dir = ::testing::TempDir() + std::to_string(::getpid()) + "_";
    const std::string input = dir + "leaf_vdb_input.vdb";
    {
        std::ofstream(input) << "the template";
    }
    try {
        writeLeafGrid(*lg, m, input, false, {input});
        ADD_FAILURE() << "overwrote an input";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Output) << e.what();
    }
    EXPECT_EQ(readFile(input), "the template");
    std::remove(input.c_str());

    const std::string missing = dir + "leaf_vdb_no_such_folder/out.vdb";
    try {
        writeLeafGrid(*lg, m, missing, false, {});
        ADD_FAILURE() << "wrote into a missing folder";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Output) << e.what();
    }
    struct stat st;
    EXPECT_NE(::stat(missing.c_str(), &st), 0);

    if (::geteuid() != 0) {  // root writes anywhere
        const std::string locked = dir + "leaf_vdb_locked";
        ::mkdir(locked.c_str(), 0755);
        ::chmod(locked.c_str(), 0555);
        try {
            writeLeafGrid(*lg, m, locked + "/out.vdb", false, {});
            ADD_FAILURE() << "wrote into an unwritable folder";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Output) << e.what();
        }
        EXPECT_NE(::stat((locked + "/out.vdb").c_str(), &st), 0);
        ::chmod(locked.c_str(), 0755);
        ::rmdir(locked.c_str());  // fails (test fails below) if a temporary file was left
        EXPECT_NE(::stat(locked.c_str(), &st), 0) << "something was left in " << locked;
    }
}

} // namespace
