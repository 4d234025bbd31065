// cloudbake/vdb/half.h — the project's one 16-bit float codec: IEEE 754 binary16 →
// binary32, as Imath's half converts it (denormals, infinities, NaN payloads and the sign
// of zero included; tests/vdb checks all 65,536 codes against Imath). OpenVDB stores half
// grids and float grids saved as half in these 16 bits; so does NanoVDB's Fp16 header.
#pragma once

#include <cstdint>
#include <cstring>

namespace cloudbake::vdb {

inline float halfToFloat(uint16_t h)
{
    // binary16: 1 sign, 5 exponent (bias 15), 10 mantissa bits; binary32: 1, 8 (bias 127), 23.
    const uint32_t sign = uint32_t(h & 0x8000u) << 16;
    uint32_t exp = (h >> 10) & 0x1fu, mant = h & 0x3ffu, bits;
    if (exp == 0) {
        if (mant == 0) {
            bits = sign;
        } else {  // denormal: normalize
            exp = 127 - 15 + 1;
            while (!(mant & 0x400u)) {
                mant <<= 1;
                --exp;
            }
            bits = sign | (exp << 23) | ((mant & 0x3ffu) << 13);
        }
    } else if (exp == 31) {
        bits = sign | 0x7f800000u | (mant << 13);
    } else {
        bits = sign | ((exp + 127 - 15) << 23) | (mant << 13);
    }
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
}

} // namespace cloudbake::vdb
