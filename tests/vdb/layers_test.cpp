// The reader's layers on their own: tree.h's coordinate <-> offset functions at every
// tree level (and the DDA's block levels), and the bounds-checked byte cursor of vdb/src/
// (a private header, included from the source tree).
#include "cloudbake/vdb/tree.h"

#include "byte_cursor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

using namespace cloudbake;
using namespace cloudbake::vdb;

namespace {

// Every offset of a node maps to a child origin inside the node, and back, for nodes at
// positive and negative origins; every coordinate maps to the child that holds it.
template <class Level>
void checkRoundTrips()
{
    const int32_t w = Level::kWidth;
    const int32_t origins[][3] = {{0, 0, 0}, {w, -w, 3 * w}, {-5 * w, 7 * w, -w}};
    for (const auto& origin : origins) {
        for (uint32_t off = 0; off < Level::kCount; ++off) {
            int32_t c[3];
            Level::coordOf(origin, off, c);
            for (int a = 0; a < 3; ++a) {
                ASSERT_EQ(Level::originOf(c[a]), origin[a]) << "offset " << off;
                ASSERT_EQ(c[a] & (Level::kChildWidth - 1), 0) << "offset " << off;
            }
            ASSERT_EQ(Level::offsetOf(c[0], c[1], c[2]), off);
            // Every voxel of that child has the same offset.
            ASSERT_EQ(Level::offsetOf(c[0] + Level::kChildWidth - 1, c[1], c[2] + Level::kChildWidth - 1), off);
            ASSERT_EQ(Level::offsetOfLocal(Level::localX(off), Level::localY(off), Level::localZ(off)), off);
        }
    }
    std::mt19937 rng(12345);
    std::uniform_int_distribution<int32_t> coord(-(1 << 28), 1 << 28);
    for (int i = 0; i < 20000; ++i) {
        const int32_t p[3] = {coord(rng), coord(rng), coord(rng)};
        const int32_t origin[3] = {Level::originOf(p[0]), Level::originOf(p[1]), Level::originOf(p[2])};
        int32_t c[3];
        Level::coordOf(origin, Level::offsetOf(p[0], p[1], p[2]), c);
        for (int a = 0; a < 3; ++a) ASSERT_EQ(c[a], p[a] & ~(Level::kChildWidth - 1)) << p[0] << "," << p[1] << "," << p[2];
    }
}

} // namespace

TEST(ReaderLevels, CoordinateOffsetRoundTripsAtEveryLevel)
{
    checkRoundTrips<LeafLevel>();
    checkRoundTrips<LowerLevel>();
    checkRoundTrips<UpperLevel>();
    checkRoundTrips<BlockLevel>();
    checkRoundTrips<LeafInBlockLevel>();
}

TEST(ReaderBytes, CursorRefusesEveryReadPastTheEnd)
{
    const uint8_t bytes[] = {1, 0, 0, 0, 2, 5, 0, 0, 0, 'a', 'b'};
    vdb::ByteCursor c(bytes, sizeof bytes);
    EXPECT_EQ(c.read<uint32_t>("u32"), 1u);
    EXPECT_THROW(c.readBool("flag"), vdb::FormatError);  // 2 is not a bool
    vdb::ByteCursor s(bytes, sizeof bytes);
    s.seek(5, "string");
    try {
        s.readString("name");  // claims 5 bytes, 2 remain
        FAIL() << "no error";
    } catch (const vdb::FormatError& e) {
        EXPECT_NE(e.message.find("truncated: name needs 5 bytes, only 2 remain"), std::string::npos) << e.message;
    }
    EXPECT_THROW(s.seek(sizeof bytes + 1, "x"), vdb::FormatError);
    vdb::ByteCursor m(bytes, sizeof bytes);
    uint64_t mask[2];
    EXPECT_THROW(m.readMask(mask, 2, "mask"), vdb::FormatError);
    EXPECT_EQ(m.pos(), 0u);
}
