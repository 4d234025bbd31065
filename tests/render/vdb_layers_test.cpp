// The reader's layers on their own: fog_tree.h's coordinate <-> offset functions at every
// tree level (and the DDA's block levels), and the bounds-checked byte cursor and half
// floats of render/src/vdb/ (private headers, included from the source tree).
#include "cloudbake/render/fog_tree.h"

#include "vdb/byte_cursor.h"
#include "vdb/values.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

using namespace cloudbake;
using namespace cloudbake::render;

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

TEST(ReaderLevels, LayoutIsOpenVdbs543)
{
    static_assert(LeafLevel::kCount == 512 && LeafLevel::kMaskWords == 8 && LeafLevel::kWidth == 8);
    static_assert(LowerLevel::kCount == 4096 && LowerLevel::kMaskWords == 64 && LowerLevel::kWidth == 128);
    static_assert(UpperLevel::kCount == 32768 && UpperLevel::kMaskWords == 512 && UpperLevel::kWidth == 4096);
    static_assert(LowerLevel::kChildLog2 == LeafLevel::kLog2 && UpperLevel::kChildLog2 == LowerLevel::kLog2);
    static_assert(BlockLevel::kDim == 4 && LeafInBlockLevel::kDim == 4 && BlockLevel::kWidth == LowerLevel::kWidth);
    // Offsets are (x·D + y)·D + z of the local coordinates, x slowest (OpenVDB's layout).
    EXPECT_EQ(LeafLevel::offsetOf(1, 2, 3), (1u * 8 + 2) * 8 + 3);
    EXPECT_EQ(LeafLevel::offsetOf(-1, -8, 9), (7u * 8 + 0) * 8 + 1);
    EXPECT_EQ(LowerLevel::offsetOf(8, 16, 127), (1u * 16 + 2) * 16 + 15);
    EXPECT_EQ(LowerLevel::offsetOf(-1, 0, 0), 15u * 256);
    EXPECT_EQ(UpperLevel::offsetOf(128, 4095, -128), (1u * 32 + 31) * 32 + 31);
    EXPECT_EQ(UpperLevel::originOf(-1), -4096);
    EXPECT_EQ(LowerLevel::originOf(129), 128);
    // A block's leaf (bx·4 + lx, …) is the lower node's leaf offset the DDA visits.
    const uint32_t block = BlockLevel::offsetOf(40, 70, 100);  // block (1, 2, 3)
    EXPECT_EQ(block, (1u * 4 + 2) * 4 + 3);
    EXPECT_EQ(LeafInBlockLevel::offsetOf(40, 70, 100), (1u * 4 + 0) * 4 + 0);
    EXPECT_EQ(LowerLevel::offsetOf(40, 70, 100), (5u * 16 + 8) * 16 + 12);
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

TEST(ReaderBytes, HalfFloatsDecodeLikeImath)
{
    EXPECT_EQ(vdb::halfToFloat(0x3c00), 1.0f);
    EXPECT_EQ(vdb::halfToFloat(0xc000), -2.0f);
    EXPECT_EQ(vdb::halfToFloat(0x7bff), 65504.0f);
    EXPECT_EQ(vdb::halfToFloat(0x0001), std::ldexp(1.0f, -24));  // smallest denormal
    EXPECT_EQ(vdb::halfToFloat(0x03ff), std::ldexp(1023.0f, -24));
    EXPECT_EQ(vdb::halfToFloat(0x7c00), std::numeric_limits<float>::infinity());
    EXPECT_TRUE(std::isnan(vdb::halfToFloat(0x7e00)));
    EXPECT_TRUE(std::signbit(vdb::halfToFloat(0x8000)));
}
