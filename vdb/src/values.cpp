// values.cpp — leaf and internal-node value decompression (see values.h).
#include "values.h"

#include "cloudbake/vdb/half.h"

#include "cloudbake/vdb/tree.h"

#include <blosc.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <string>

namespace cloudbake::vdb {

namespace {

// The largest node the selection mask is read for: an upper node.
constexpr uint32_t kMaxSelectionWords = UpperLevel::kMaskWords;

uint32_t popcount64(uint64_t x)
{
    x = x - ((x >> 1) & 0x5555555555555555ull);
    x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
    x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0full;
    return uint32_t((x * 0x0101010101010101ull) >> 56);
}

// Both readCompressedValues (dest set) and skipCompressedValues (dest null): one walk
// over the chunk, so that checking and decoding accept exactly the same bytes.
void readOrSkip(ByteCursor& c, float* dest, uint32_t destCount, const uint64_t* valueMask, const ValueCodec& codec,
                std::vector<uint8_t>* scratchPtr)
{
    // 16-bit value arrays: a half grid, or a float grid saved as half floats.
    const bool half = codec.half || codec.halfTree;
    const float background = codec.background;
    const uint32_t compression = codec.compression;
    const bool maskCompressed = compression & kCompressActiveMask;
    const int8_t meta = c.read<int8_t>("value compression flag");
    if (meta < NO_MASK_OR_INACTIVE_VALS || meta > NO_MASK_AND_ALL_VALS)
        c.fail("unknown value compression flag " + std::to_string(int(meta)));
    float inactive1 = background;
    float inactive0 = meta == NO_MASK_OR_INACTIVE_VALS ? background : -background;
    if (meta == NO_MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_TWO_INACTIVE_VALS)
        inactive0 = readValue(c, codec.halfTree, "inactive value");
    if (meta == MASK_AND_TWO_INACTIVE_VALS) inactive1 = readValue(c, codec.halfTree, "second inactive value");
    uint64_t selection[kMaxSelectionWords];
    const size_t maskWords = destCount / kValuesPerMaskWord;
    const bool hasSelection = meta == MASK_AND_NO_INACTIVE_VALS || meta == MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_TWO_INACTIVE_VALS;
    if (hasSelection) {
        if (dest) c.readMask(selection, maskWords, "selection mask");
        else c.skip(maskWords * kMaskWordBytes, "selection mask");
    }
    uint32_t count = destCount;
    if (maskCompressed && meta != NO_MASK_AND_ALL_VALS) count = popcount(valueMask, maskWords);
    // HalfReader reads nothing for an empty array (the inactive values are still restored);
    // a half grid's readData reads its chunk as for any count.
    const bool nothingStored = codec.half && !codec.halfTree && count < 1;
    const size_t valueBytes = half ? kHalfBytes : kFloatBytes;
    const uint64_t numBytes = uint64_t(count) * valueBytes;

    // Where the `count` stored values are: in the file, or decompressed into scratch.
    const uint8_t* src = nullptr;
    if (nothingStored) {
        // no bytes
    } else if (compression & (kCompressBlosc | kCompressZip)) {
        // bloscFromStream / unzipFromStream: a signed 64-bit size; <= 0 means -size raw
        // bytes, which must be exactly numBytes.
        const int64_t n = c.read<int64_t>("compressed chunk size");
        if (n <= 0) {
            if (uint64_t(-(n + 1)) + 1 != numBytes && !(n == 0 && numBytes == 0))
                c.fail("uncompressed chunk of " + std::to_string(uint64_t(-(n + 1)) + 1) + " bytes where " + std::to_string(numBytes) +
                       " are expected");
            src = c.here();
            c.skip(numBytes, "uncompressed chunk");
        } else {
            c.need(uint64_t(n), "compressed chunk");
            const uint8_t* chunk = c.here();
            if (compression & kCompressBlosc) {
                // blosc trusts the header's cbytes as the source length.
                if (uint64_t(n) < kBloscHeaderBytes)
                    c.fail("blosc chunk of " + std::to_string(n) + " bytes is shorter than its " + std::to_string(kBloscHeaderBytes) +
                           "-byte header");
                uint32_t nbytes, cbytes;
                std::memcpy(&nbytes, chunk + kBloscNbytesOffset, sizeof nbytes);
                std::memcpy(&cbytes, chunk + kBloscCbytesOffset, sizeof cbytes);
                if (cbytes > uint64_t(n) || cbytes < kBloscHeaderBytes)
                    c.fail("blosc header claims " + std::to_string(cbytes) + " compressed bytes in a " + std::to_string(n) + "-byte chunk");
                if (nbytes < numBytes || nbytes > std::max<uint64_t>(numBytes, kBloscPadBytes))
                    c.fail("blosc header claims " + std::to_string(nbytes) + " bytes, expected " + std::to_string(numBytes));
                if (dest) {
                    std::vector<uint8_t>& scratch = *scratchPtr;
                    // Straight into dest when the chunk is the whole array of floats.
                    const bool direct = !half && count == destCount && nbytes == numBytes;
                    uint8_t* out = direct ? reinterpret_cast<uint8_t*>(dest) : nullptr;
                    if (!direct) {
                        scratch.resize(std::max<size_t>(nbytes, 1));
                        out = scratch.data();
                    }
                    const int got = blosc_decompress_ctx(chunk, out, direct ? size_t(numBytes) : scratch.size(), 1);
                    if (got < 0 || uint32_t(got) != nbytes)
                        c.fail("blosc chunk does not decompress to " + std::to_string(nbytes) + " bytes (" + std::to_string(got) + ")");
                    if (direct) {
                        c.skip(uint64_t(n), "compressed chunk");
                        return;
                    }
                }
            } else if (dest) {
                std::vector<uint8_t>& scratch = *scratchPtr;
                scratch.resize(std::max<size_t>(size_t(numBytes), 1));
                uLongf outLen = uLongf(numBytes);
                const int zr = ::uncompress(reinterpret_cast<Bytef*>(scratch.data()), &outLen, chunk, uLong(n));
                if (zr != Z_OK || uint64_t(outLen) != numBytes)
                    c.fail("zip chunk does not decompress to " + std::to_string(numBytes) + " bytes");
            }
            if (dest) src = scratchPtr->data();
            c.skip(uint64_t(n), "compressed chunk");
        }
    } else {
        src = c.here();
        c.skip(numBytes, "values");
    }
    if (!dest) return;

    // Stored values → dest; inactive ones restored as OpenVDB does (mask compression).
    auto value = [&](uint32_t i) {
        if (half) {
            uint16_t h;
            std::memcpy(&h, src + size_t(i) * kHalfBytes, kHalfBytes);
            return halfToFloat(h);
        }
        float f;
        std::memcpy(&f, src + size_t(i) * kFloatBytes, kFloatBytes);
        return f;
    };
    if (maskCompressed && count != destCount) {
        // kValuesPerMaskWord values per mask word: whole active words are copied, the rest
        // bit by bit.
        uint32_t t = 0;
        for (uint32_t w = 0; w < destCount / kValuesPerMaskWord; ++w) {
            const uint64_t bits = valueMask[w];
            float* d = dest + size_t(w) * kValuesPerMaskWord;
            if (bits == ~uint64_t(0) && !half) {
                std::memcpy(d, src + size_t(t) * kFloatBytes, kValuesPerMaskWord * kFloatBytes);
                t += kValuesPerMaskWord;
                continue;
            }
            const uint64_t sel = hasSelection ? selection[w] : 0;
            for (uint32_t b = 0; b < kValuesPerMaskWord; ++b) {
                if ((bits >> b) & 1u) d[b] = value(t++);
                else d[b] = ((sel >> b) & 1u) ? inactive1 : inactive0;
            }
        }
    } else if (!half) {
        std::memcpy(dest, src, size_t(destCount) * kFloatBytes);
    } else {
        for (uint32_t i = 0; i < destCount; ++i) dest[i] = value(i);
    }
}

} // namespace

uint32_t popcount(const uint64_t* mask, size_t words)
{
    uint32_t n = 0;
    for (size_t i = 0; i < words; ++i) n += popcount64(mask[i]);
    return n;
}

void readCompressedValues(ByteCursor& c, float* dest, uint32_t count, const uint64_t* valueMask, const ValueCodec& codec,
                          std::vector<uint8_t>& scratch)
{
    readOrSkip(c, dest, count, valueMask, codec, &scratch);
}

void skipCompressedValues(ByteCursor& c, uint32_t count, const uint64_t* valueMask, const ValueCodec& codec)
{
    readOrSkip(c, nullptr, count, valueMask, codec, nullptr);
}

} // namespace cloudbake::vdb
