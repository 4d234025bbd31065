// File format version 225 (OpenVDB 13) and its half grids (Tree_half_5_4_3), which Debian's
// OpenVDB 10 cannot write as such. The files are built honestly from what OpenVDB writes:
//  - 225 changed no byte of a float grid (OpenVDB 13's readers and writers branch on no
//    version above 222), so OpenVDB 10's file with its version field set to 225 (and its
//    library version to 13.0) is what OpenVDB 13 writes;
//  - a half grid is Grid<Tree4<math::half, 5, 4, 3>>: the tree templates and
//    io::writeCompressedValues are the same code in OpenVDB 10 and 13 (values, inactive
//    values, background and tiles stored as 2-byte halves, no half conversion), so OpenVDB
//    10 instantiated on math::half writes OpenVDB 13's bytes, then the version is set.
// Each is decoded by cloudbake::vdb and compared value for value with OpenVDB's own grid.
#include "cloudbake/error.h"
#include "cloudbake/vdb/reader.h"

#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>

#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

using namespace cloudbake;

namespace {

using HalfTree = openvdb::tree::Tree4<openvdb::math::half, 5, 4, 3>::Type;
using HalfGrid = openvdb::Grid<HalfTree>;

std::string tempPath(const std::string& name)
{
    return ::testing::TempDir() + "cloudbake_vdb_versions_" + std::to_string(::getpid()) + "_" + name;
}

std::string readBytes(const std::string& path)
{
    std::ifstream f(path, std::ios::binary);
    std::ostringstream s;
    s << f.rdbuf();
    return s.str();
}

void writeBytes(const std::string& path, const std::string& bytes)
{
    std::ofstream f(path, std::ios::binary);
    f.write(bytes.data(), std::streamsize(bytes.size()));
}

// The archive header: int64 magic, uint32 file version, uint32 library major and minor.
void setVersion(std::string& bytes, uint32_t fileVersion, uint32_t major, uint32_t minor)
{
    std::memcpy(&bytes[8], &fileVersion, 4);
    std::memcpy(&bytes[12], &major, 4);
    std::memcpy(&bytes[16], &minor, 4);
}

template <class GridT>
void fill(GridT& grid, typename GridT::ValueType (*value)(float))
{
    grid.setName("density");
    grid.setGridClass(openvdb::GRID_FOG_VOLUME);
    grid.setTransform(openvdb::math::Transform::createLinearTransform(0.5));
    auto acc = grid.getAccessor();
    std::mt19937 rng(11);
    std::uniform_int_distribution<int> coord(-200, 200);
    std::uniform_real_distribution<float> v(0.f, 2.f);
    for (int i = 0; i < 2000; ++i) {
        const openvdb::Coord ijk(coord(rng), coord(rng) / 4, coord(rng));
        if (i % 4 == 0) acc.setValueOff(ijk, value(i % 2 ? 0.25f : -0.5f));  // inactive values ≠ background
        else acc.setValue(ijk, value(v(rng)));
    }
    for (int x = 20; x < 52; ++x)
        for (int y = -8; y < 8; ++y)
            for (int z = 0; z < 24; ++z) acc.setValue(openvdb::Coord(x, y, z), value(0.01f * float(x + 2 * y + 3 * z)));
    grid.tree().addTile(1, openvdb::Coord(-512, 0, 512), value(0.7f), true);
    grid.tree().addTile(2, openvdb::Coord(4096, 0, 0), value(0.3f), true);
}

// Every value cloudbake::vdb decoded equals OpenVDB's (as float), at every active voxel,
// every stored inactive leaf value and a lattice of points through the tiles.
template <class GridT>
void expectSameValues(const GridT& grid, const vdb::FogGridData& d, const std::string& what)
{
    vdb::FogAccessor acc(d.tree);
    auto same = [&](const openvdb::Coord& c, float ref) {
        const float got = acc.getValue(c.x(), c.y(), c.z());
        ASSERT_EQ(std::memcmp(&got, &ref, 4), 0) << what << " at " << c << ": " << got << " vs " << ref;
    };
    size_t n = 0;
    for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf)
        for (auto it = leaf->cbeginValueAll(); it; ++it, ++n) same(it.getCoord(), float(*it));
    for (int x = -600; x < 4400; x += 97)
        for (int z = -300; z < 700; z += 89) same(openvdb::Coord(x, 3, z), float(grid.tree().getValue(openvdb::Coord(x, 3, z))));
    EXPECT_GT(n, 10000u);
    EXPECT_EQ(d.activeVoxels, grid.activeVoxelCount()) << what;
}

template <class GridT>
void writeFile(typename GridT::Ptr grid, const std::string& path, uint32_t compression)
{
    openvdb::io::File f(path);
    f.setCompression(compression);
    f.write(openvdb::GridCPtrVec{grid});
    f.close();
}

vdb::FogGridData decodeOnly(const std::string& path)
{
    vdb::GridFile file(path);
    EXPECT_EQ(file.grids().size(), 1u);
    vdb::FogGridData d;
    file.decode(0, d);
    return d;
}

} // namespace

TEST(ReaderVersions, FloatGridAt225ReadsAsAt224)
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.f);
    fill<openvdb::FloatGrid>(*grid, [](float x) { return x; });
    const std::string p224 = tempPath("float224.vdb"), p225 = tempPath("float225.vdb");
    writeFile<openvdb::FloatGrid>(grid, p224, openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
    std::string bytes = readBytes(p224);
    setVersion(bytes, 225, 13, 0);
    writeBytes(p225, bytes);
    const vdb::FileInfo info = vdb::fileInfo(p225);
    EXPECT_EQ(info.fileVersion, 225u);
    EXPECT_NE(info.format.find("OpenVDB file format 225, written by OpenVDB 13.0"), std::string::npos) << info.format;
    const vdb::FogGridData a = decodeOnly(p224), b = decodeOnly(p225);
    expectSameValues(*grid, a, "224");
    expectSameValues(*grid, b, "225");
    // 226 does not exist yet: refused, saying which versions are read.
    setVersion(bytes, 226, 14, 0);
    writeBytes(p225, bytes);
    try {
        vdb::fileInfo(p225);
        FAIL() << "226 accepted";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Input);
        EXPECT_NE(std::string(e.what()).find("newer than this reader decodes (222 to 225"), std::string::npos) << e.what();
    }
    std::remove(p224.c_str());
    std::remove(p225.c_str());
}

TEST(ReaderVersions, HalfGridsOfOpenVdb13)
{
    openvdb::initialize();
    const uint32_t none = openvdb::io::COMPRESS_NONE, zip = openvdb::io::COMPRESS_ZIP, blosc = openvdb::io::COMPRESS_BLOSC,
                   mask = openvdb::io::COMPRESS_ACTIVE_MASK;
    for (float background : {0.f, 0.125f}) {
        for (uint32_t compression : {none, zip, blosc, none | mask, zip | mask, blosc | mask}) {
            auto grid = HalfGrid::create(openvdb::math::half(background));
            fill<HalfGrid>(*grid, [](float x) { return openvdb::math::half(x); });
            const std::string what = "half grid, compression " + std::to_string(compression) + ", background " + std::to_string(background);
            const std::string path = tempPath("half.vdb");
            writeFile<HalfGrid>(grid, path, compression);
            std::string bytes = readBytes(path);
            ASSERT_NE(bytes.find("Tree_half_5_4_3"), std::string::npos);
            setVersion(bytes, 225, 13, 0);
            writeBytes(path, bytes);
            const vdb::FileInfo info = vdb::fileInfo(path);
            ASSERT_EQ(info.grids.size(), 1u);
            EXPECT_EQ(info.grids[0].type, "Tree_half_5_4_3");
            EXPECT_TRUE(info.grids[0].half);
            EXPECT_TRUE(info.grids[0].floatValues);
            const vdb::FogGridData d = decodeOnly(path);
            EXPECT_EQ(d.tree.background, background) << what;
            expectSameValues(*grid, d, what);
            std::remove(path.c_str());
        }
    }
}

TEST(ReaderVersions, HalfGridInAStream)
{
    // Without grid offsets (io::Stream) the reader walks the half tree to find its end.
    openvdb::initialize();
    auto grid = HalfGrid::create(openvdb::math::half(0.f));
    fill<HalfGrid>(*grid, [](float x) { return openvdb::math::half(x); });
    std::ostringstream os(std::ios::binary);
    openvdb::io::Stream(os).write(openvdb::GridCPtrVec{grid});
    std::string bytes = os.str();
    setVersion(bytes, 225, 13, 0);
    const std::string path = tempPath("half_stream.vdb");
    writeBytes(path, bytes);
    expectSameValues(*grid, decodeOnly(path), "half grid in a stream");
    std::remove(path.c_str());
}

TEST(ReaderVersions, BytesInMemoryReadAsTheFile)
{
    // GridFile(name, data, size), the fuzz target's entry: the same grids and values as the
    // file, for a file with grid offsets and a stream (whose walk at open also counts the
    // tree, which decoding then reuses); messages carry the name.
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.f);
    fill<openvdb::FloatGrid>(*grid, [](float x) { return x; });
    const std::string path = tempPath("memory.vdb");
    writeFile<openvdb::FloatGrid>(grid, path, openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK);
    std::ostringstream os(std::ios::binary);
    openvdb::io::Stream(os).write(openvdb::GridCPtrVec{grid});
    for (const auto& [what, bytes] : {std::make_pair(std::string("file"), readBytes(path)), std::make_pair(std::string("stream"), os.str())}) {
        SCOPED_TRACE(what);
        const vdb::GridFile file("in-memory " + what, bytes.data(), bytes.size());
        ASSERT_EQ(file.grids().size(), 1u);
        EXPECT_EQ(file.info().path, "in-memory " + what);
        vdb::FogGridData d;
        file.decode(0, d);
        expectSameValues(*grid, d, what + " from memory");
        EXPECT_EQ(d.path, "in-memory " + what);
        // Cut short: refused as the file would be, naming the input.
        try {
            const vdb::GridFile cut("cut " + what, bytes.data(), bytes.size() / 2);
            vdb::FogGridData c;
            cut.decode(0, c);
            ADD_FAILURE() << "half the bytes were accepted";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Input);
            EXPECT_NE(std::string(e.what()).find("cut " + what), std::string::npos) << e.what();
        }
    }
    try {
        const vdb::GridFile empty("nothing", nullptr, 0);
        ADD_FAILURE() << "0 bytes were accepted";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Input);
        EXPECT_NE(std::string(e.what()).find("nothing: is empty"), std::string::npos) << e.what();
    }
    std::remove(path.c_str());
}
