// vdb/values.h — a node's stored values (io::readCompressedValues for float grids):
// uncompressed, zip or blosc chunks, float or half-float storage, with or without
// active-mask compression (inactive values restored as OpenVDB restores them).
#pragma once

#include "byte_cursor.h"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace cloudbake::render::vdb {

// How a grid's values are stored: its compression flags (kCompress*), half floats or
// not, and the background (mask compression restores inactive values from it).
struct ValueCodec {
    uint32_t compression = 0;
    bool half = false;
    float background = 0.f;
};

uint32_t popcount(const uint64_t* mask, size_t words);

// IEEE 754 binary16 → binary32 (Imath's half), denormals, infinities and NaN included.
float halfToFloat(uint16_t h);

// The values of a node of `count` values (a multiple of 64) whose value mask is
// `valueMask`, decoded into dest[0 .. count). `scratch` holds decompressed bytes.
void readCompressedValues(ByteCursor& c, float* dest, uint32_t count, const uint64_t* valueMask, const ValueCodec& codec,
                          std::vector<uint8_t>& scratch);

// The same chunk only checked (flags, sizes, blosc header) and skipped: its compressed
// bytes are not decompressed.
void skipCompressedValues(ByteCursor& c, uint32_t count, const uint64_t* valueMask, const ValueCodec& codec);

} // namespace cloudbake::render::vdb
