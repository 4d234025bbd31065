// vdb/values.h — a node's stored values (io::readCompressedValues for float grids):
// uncompressed, zip or blosc chunks, float or half-float storage, with or without
// active-mask compression (inactive values restored as OpenVDB restores them).
#pragma once

#include "byte_cursor.h"

#include "cloudbake/vdb/half.h"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace cloudbake::vdb {

// How a grid's values are stored: its compression flags (kCompress*), the value type
// (float, or OpenVDB 13's math::half), float values saved as half floats or not, and the
// background (mask compression restores inactive values from it).
struct ValueCodec {
    uint32_t compression = 0;
    // A float grid saved as half floats (is_saved_as_half_float): only the value arrays are
    // 16-bit, through io::HalfReader, which reads nothing for an empty array.
    bool half = false;
    // A half grid (Tree_half_5_4_3): every value is stored as its 2 bytes (background, tiles,
    // inactive values, arrays), through io::readData, which reads an empty array's chunk
    // header too. is_saved_as_half_float changes nothing for it.
    bool halfTree = false;
    float background = 0.f;
};

// One value of the grid's type: a float, or a half (halfTree) widened to float.
inline float readValue(ByteCursor& c, bool halfTree, const char* what)
{
    return halfTree ? halfToFloat(c.read<uint16_t>(what)) : c.read<float>(what);
}

uint32_t popcount(const uint64_t* mask, size_t words);

// The values of a node of `count` values (a multiple of 64) whose value mask is
// `valueMask`, decoded into dest[0 .. count). `scratch` holds decompressed bytes.
void readCompressedValues(ByteCursor& c, float* dest, uint32_t count, const uint64_t* valueMask, const ValueCodec& codec,
                          std::vector<uint8_t>& scratch);

// The same chunk only checked (flags, sizes, blosc header) and skipped: its compressed
// bytes are not decompressed.
void skipCompressedValues(ByteCursor& c, uint32_t count, const uint64_t* valueMask, const ValueCodec& codec);

} // namespace cloudbake::vdb
