// The OpenVDB-free .vdb writer of a LeafGrid (see leaf_vdb.h). It writes what today's .vdb
// path writes (vdb_io.cpp gridWithMetadata -> writeVdbStream -> vdb_writer.cpp
// writeVdbArchive, itself byte-equal to OpenVDB 10.0.1's io::Stream) for a FloatGrid of the
// same leaves, following OpenVDB 10.0.1's sources piece by piece:
//   io/Archive.cc        writeHeader, write (file MetaMap, grid count), writeGrid (descriptor,
//                        stream positions, setGridCompression, metadata, transform, topology,
//                        buffers), PopulateDelayedLoadMetadataOp
//   io/GridDescriptor.cc writeHeader ("Tree_float_5_4_3" [+ "_HalfFloat"], no instance parent)
//   MetaMap.cc, Metadata.h  count, then name, type name, uint32 size, value; std::map order
//   io/DelayedLoadMetadata.cc  count, Blosc-compressed (points/StreamCompression.cc) mask
//                        codes and compressed sizes
//   Grid.cc              addStatsMetadata (file_bbox_min/max, file_mem_bytes, file_voxel_count)
//   math/Maps.h, Transform.cc  "UniformScaleMap": scale, voxel size, inverse, inverse², inverse/2
//   tree/Tree.h, RootNode.h, InternalNode.h, LeafNode.h  topology and buffers
//   io/Compression.h/.cc  MaskCompress, writeCompressedValues, bloscToStream, HalfWriter
// Compression: COMPRESS_BLOSC | COMPRESS_ACTIVE_MASK, vdbCompression()'s choice with Debian's
// OpenVDB (built with Blosc); zip would be dropped for a fog volume anyway.
#include "cloudbake/bake/leaf_vdb.h"
#include "src/vdb_file.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"
#include "cloudbake/vdb/codes.h"

#include <blosc.h>
#ifdef __SSE2__
#include <emmintrin.h>
#endif
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <utility>

namespace cloudbake::bake {
namespace {

// OpenVDB 10.0.1 (version.h): the header's numbers; the compression flags and the per-node
// mask codes (io/Compression.h) are cloudbake/vdb/codes.h's, shared with the reader (vdb/).
using namespace vdb;
constexpr uint32_t kLibraryMajor = 10, kLibraryMinor = 0;
constexpr uint32_t kCompression = kCompressBlosc | kCompressActiveMask;
// points/StreamCompression.h.
constexpr size_t kBloscMinimumBytes = 48, kBloscPadBytes = 128;

// Tree::memUsage() of a FloatTree (tools::memUsage, OpenVDB 10 on x86-64): sizeof(Tree) +
// sizeof(RootNode), per internal node NUM_VALUES * sizeof(NodeUnion) + both masks + the
// origin, per leaf LeafNode::memUsage(). Checked against OpenVDB by leaf_vdb_test.
constexpr uint64_t kTreeAndRootBytes = 1232 + 72;
constexpr uint64_t kNode5Bytes = 32768 * 8 + 2 * 4096 + 12, kNode4Bytes = 4096 * 8 + 2 * 512 + 12;
constexpr uint64_t kLeafMemBytes = 2144;

constexpr float kBackground = 0.0f;

// Imath 3.1's imath_float_to_half (half(float), what OpenVDB's RealToHalf uses): round to
// nearest even, too large to infinity, tiny to signed zero (the F16C instruction, used when
// compiled with it, rounds the same way).
uint16_t floatToHalf(float f)
{
    uint32_t i;
    std::memcpy(&i, &f, 4);
    uint32_t ui = i & ~0x80000000u;
    uint16_t ret = uint16_t((i >> 16) & 0x8000u);
    if (ui >= 0x38800000u) {
        if (ui >= 0x7f800000u) {  // inf or nan
            ret = uint16_t(ret | 0x7c00u);
            if (ui == 0x7f800000u) return ret;
            const uint32_t m = (ui & 0x7fffffu) >> 13;
            return uint16_t(ret | uint16_t(m) | uint16_t(m == 0));
        }
        if (ui > 0x477fefffu) return uint16_t(ret | 0x7c00u);
        ui -= 0x38000000u;
        ui = (ui + 0x00000fffu + ((ui >> 13) & 1u)) >> 13;
        return uint16_t(ret | uint16_t(ui));
    }
    if (ui < 0x33000001u) return ret;
    const uint32_t e = ui >> 23;
    const uint32_t shift = 0x7eu - e;
    const uint32_t m = 0x800000u | (ui & 0x7fffffu);
    const uint32_t r = m << (32 - shift);
    ret = uint16_t(ret | (m >> shift));
    if (r > 0x80000000u || (r == 0x80000000u && (ret & 1u) != 0)) ++ret;
    return ret;
}

// Imath 3.1's imath_half_to_float (exact).
float halfToFloat(uint16_t h)
{
    const uint32_t hexpmant = (uint32_t(h) << 17) >> 4;
    uint32_t v = uint32_t(h >> 15) << 31;
    if (hexpmant >= 0x00800000u) {
        v |= hexpmant;
        if (hexpmant < 0x0f800000u) v += 0x38000000u;
        else v |= 0x7f800000u;
    } else if (hexpmant != 0) {
        const uint32_t lc = uint32_t(__builtin_clz(hexpmant));
        v |= 0x38800000u;
        v |= (hexpmant << (lc - 8)) & 0x007fffffu;
        v -= (lc - 8) << 23;
    }
    float f;
    std::memcpy(&f, &v, 4);
    return f;
}

// io::truncateRealToHalf.
float truncateToHalf(float f) { return halfToFloat(floatToHalf(f)); }

// io::bloscToStream into `out` (room for 8 + inBytes + BLOSC_MAX_OVERHEAD): the int64 size and
// the Blosc bytes, or minus the size and the raw bytes when Blosc fails. Returns the bytes.
size_t bloscToBytes(const void* data, size_t inBytes, char* out)
{
    const int outBytes = int(inBytes) + BLOSC_MAX_OVERHEAD;
    const int n = blosc_compress_ctx(/*clevel=*/9, /*doshuffle=*/1, /*typesize=*/sizeof(float), inBytes, data, out + 8,
                                     size_t(outBytes), BLOSC_LZ4_COMPNAME, /*blocksize=*/inBytes, /*numthreads=*/1);
    if (n <= 0) {
        const int64_t negBytes = -int64_t(inBytes);
        std::memcpy(out, &negBytes, 8);
        std::memcpy(out + 8, data, inBytes);
        return 8 + inBytes;
    }
    const int64_t bytes = n;
    std::memcpy(out, &bytes, 8);
    return 8 + size_t(n);
}

// compression::bloscCompress(buffer, bytes, compressedBytes, resize=false) of
// points/StreamCompression.cc: the Blosc bytes, or empty when it does not compress (too small,
// too big, or not smaller).
std::string bloscCompressArray(const char* data, size_t bytes)
{
    size_t tempBytes = bytes;
    if (tempBytes >= kBloscMinimumBytes && tempBytes < kBloscPadBytes) tempBytes += kBloscPadBytes;
    tempBytes += BLOSC_MAX_OVERHEAD;
    if (tempBytes > size_t(BLOSC_MAX_BUFFERSIZE)) return {};
    if (bytes <= kBloscMinimumBytes) return {};
    std::string padded;
    const char* in = data;
    size_t inBytes = bytes;
    if (bytes < kBloscPadBytes) {
        padded.assign(kBloscPadBytes, '\0');
        std::memcpy(&padded[0], data, bytes);
        in = padded.data();
        inBytes = kBloscPadBytes;
    }
    std::string out(tempBytes, '\0');
    const int n = blosc_compress_ctx(9, 1, sizeof(float), inBytes, in, &out[0], tempBytes, BLOSC_LZ4_COMPNAME, inBytes, 1);
    if (n <= 0 || size_t(n) >= bytes) return {};
    out.resize(size_t(n));
    return out;
}

// Little-endian bytes (x86-64, as OpenVDB writes them: raw memory).
struct Bytes {
    std::string s;
    void raw(const void* p, size_t n) { s.append(static_cast<const char*>(p), n); }
    template <typename T>
    void pod(const T& v)
    {
        raw(&v, sizeof v);
    }
    void str(const std::string& v)  // writeString
    {
        pod(uint32_t(v.size()));
        raw(v.data(), v.size());
    }
};

// What PopulateDelayedLoadMetadataOp stores per leaf.
struct LeafRecord {
    int8_t mask = 0;
    int64_t compressedSize = 0;
};

// At most what one leaf's buffer takes: value mask, code, two inactive values, selection mask,
// int64 size, the values (Blosc adds at most BLOSC_MAX_OVERHEAD; raw is no more).
constexpr size_t kLeafBytesBound = 64 + 1 + 2 * sizeof(float) + 64 + 8 + 512 * sizeof(float) + BLOSC_MAX_OVERHEAD;

// LeafNode<float, 3>::writeBuffers with the grid's compression (Blosc, active mask) and
// background 0 into `out` (room for kLeafBytesBound); returns the bytes and fills `rec`.
size_t serializeLeaf(const LeafData& leaf, bool half, char* out, LeafRecord& rec)
{
    char* p = out;
    std::memcpy(p, leaf.mask, 64);
    p += 64;

    // MaskCompress: the distinct inactive values (at most three looked for), in voxel order.
    // Fast path: every inactive value ±0 (the baker's leaves) is "all inactive values are
    // the background" (isExactlyEqual(-0, 0)), whatever the number of inactive voxels.
    bool allActive = true;
    for (int w = 0; w < 8; ++w) allActive = allActive && leaf.mask[w] == ~uint64_t(0);
    uint64_t nonZeroInactive = 0;
    if (!allActive)
        for (int w = 0; w < 8; ++w) {
            const float* v = leaf.values + 64 * w;
            uint64_t nonZero = 0;  // bit b: voxel 64 w + b is neither +0 nor -0
#ifdef __SSE2__
            const __m128 abs = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
            for (int b = 0; b < 64; b += 4) {
                const __m128 zero = _mm_cmpeq_ps(_mm_and_ps(_mm_loadu_ps(v + b), abs), _mm_setzero_ps());
                nonZero |= uint64_t(unsigned(~_mm_movemask_ps(zero)) & 0xfu) << b;
            }
#else
            for (int b = 0; b < 64; ++b) nonZero |= uint64_t(v[b] != 0.0f) << b;
#endif
            nonZeroInactive |= nonZero & ~leaf.mask[w];
        }
    float inactive[2] = {kBackground, kBackground};
    int8_t code = NO_MASK_OR_INACTIVE_VALS;
    if (nonZeroInactive) {
        int unique = 0;
        for (int w = 0; w < 8 && unique < 3; ++w) {
            for (uint64_t off = ~leaf.mask[w]; off && unique < 3; off &= off - 1) {
                const float v = leaf.values[w * 64 + __builtin_ctzll(off)];
                const bool isUnique = !((unique > 0 && v == inactive[0]) || (unique > 1 && v == inactive[1]));
                if (isUnique) {
                    if (unique < 2) inactive[unique] = v;
                    ++unique;
                }
            }
        }
        const float bg = kBackground, minusBg = -kBackground;
        if (unique == 1) {
            if (!(inactive[0] == bg)) code = inactive[0] == minusBg ? NO_MASK_AND_MINUS_BG : NO_MASK_AND_ONE_INACTIVE_VAL;
        } else if (unique == 2) {
            if (!(inactive[0] == bg) && !(inactive[1] == bg)) {
                code = MASK_AND_TWO_INACTIVE_VALS;
            } else if (inactive[1] == bg) {
                code = inactive[0] == minusBg ? MASK_AND_NO_INACTIVE_VALS : MASK_AND_ONE_INACTIVE_VAL;
            } else if (inactive[0] == bg) {
                std::swap(inactive[0], inactive[1]);
                code = inactive[0] == minusBg ? MASK_AND_NO_INACTIVE_VALS : MASK_AND_ONE_INACTIVE_VAL;
                // (OpenVDB: MASK_AND_NO_INACTIVE_VALS when the second is -background, then the swap;
                // the same values either way.)
            }
        } else if (unique > 2) {
            code = NO_MASK_AND_ALL_VALS;
        }
    }
    *p++ = char(code);
    if (code == NO_MASK_AND_ONE_INACTIVE_VAL || code == MASK_AND_ONE_INACTIVE_VAL || code == MASK_AND_TWO_INACTIVE_VALS) {
        const float v0 = half ? truncateToHalf(inactive[0]) : inactive[0];
        std::memcpy(p, &v0, 4);
        p += 4;
        if (code == MASK_AND_TWO_INACTIVE_VALS) {
            const float v1 = half ? truncateToHalf(inactive[1]) : inactive[1];
            std::memcpy(p, &v1, 4);
            p += 4;
        }
    }

    // The values written: all of them (NO_MASK_AND_ALL_VALS), else the active ones in order
    // (with the selection mask between the two inactive values for the MASK_* codes).
    const float* values = leaf.values;
    size_t count = 512;
    float active[512];
    if (code != NO_MASK_AND_ALL_VALS) {
        if (!allActive) {
            count = 0;
            for (int w = 0; w < 8; ++w)
                for (uint64_t on = leaf.mask[w]; on; on &= on - 1) active[count++] = leaf.values[w * 64 + __builtin_ctzll(on)];
            values = active;
        }
        if (code == MASK_AND_NO_INACTIVE_VALS || code == MASK_AND_ONE_INACTIVE_VAL || code == MASK_AND_TWO_INACTIVE_VALS) {
            uint64_t selection[8] = {};
            for (int w = 0; w < 8; ++w)
                for (uint64_t off = ~leaf.mask[w]; off; off &= off - 1) {
                    const int b = __builtin_ctzll(off);
                    if (leaf.values[w * 64 + b] == inactive[1]) selection[w] |= uint64_t(1) << b;
                }
            std::memcpy(p, selection, sizeof selection);
            p += sizeof selection;
        }
    }
    const size_t prefix = size_t(p - out);
    if (half) {
        if (count > 0) {  // HalfWriter writes nothing at all for no values
            uint16_t h[512];
            for (size_t i = 0; i < count; ++i) h[i] = floatToHalf(values[i]);
            p += bloscToBytes(h, count * sizeof(uint16_t), p);
        }
    } else {
        p += bloscToBytes(values, count * sizeof(float), p);
    }
    const size_t total = size_t(p - out);
    rec.mask = code;
    // writeCompressedValuesSize + 8: the data chunk's bytes (8 for none at all).
    rec.compressedSize = int64_t(total == prefix ? 8 : total - prefix);
    return total;
}

// The three levels above the leaves, from the sorted leaves: the tree's node counts, the
// statistics, and (with `topology`) Tree::writeTopology's bytes.
struct TreeScan {
    LeafGridStats stats;
    uint64_t node5 = 0, node4 = 0;
};

uint32_t node5Offset(const int32_t o[3])
{
    return ((uint32_t(o[0]) & 4095u) >> 7) << 10 | ((uint32_t(o[1]) & 4095u) >> 7) << 5 | (uint32_t(o[2]) & 4095u) >> 7;
}
uint32_t node4Offset(const int32_t o[3])
{
    return ((uint32_t(o[0]) & 127u) >> 3) << 8 | ((uint32_t(o[1]) & 127u) >> 3) << 4 | (uint32_t(o[2]) & 127u) >> 3;
}
bool sameRoot(const int32_t a[3], const int32_t b[3])
{
    constexpr int32_t k = ~int32_t(4095);
    return (a[0] & k) == (b[0] & k) && (a[1] & k) == (b[1] & k) && (a[2] & k) == (b[2] & k);
}

TreeScan scanTree(const LeafGrid& g, bool half, std::string* topology)
{
    TreeScan scan;
    LeafGridStats& st = scan.stats;
    for (int k = 0; k < 3; ++k) {
        st.bboxMin[k] = INT32_MAX;
        st.bboxMax[k] = INT32_MIN;
    }
    const size_t n = g.size();
    for (size_t i = 0; i < n; ++i) {
        const LeafData& leaf = g[i];
        uint64_t any = 0;
        int xMin = 8, xMax = -1;
        for (int x = 0; x < 8; ++x) {
            if (!leaf.mask[x]) continue;
            st.activeVoxels += uint64_t(__builtin_popcountll(leaf.mask[x]));
            any |= leaf.mask[x];
            xMin = std::min(xMin, x);
            xMax = x;
        }
        if (!any) continue;
        unsigned yBits = 0, zBits = 0;
        for (int y = 0; y < 8; ++y) {
            const unsigned row = unsigned(any >> (8 * y)) & 0xffu;
            if (row) yBits |= 1u << y;
            zBits |= row;
        }
        const int lo[3] = {xMin, __builtin_ctz(yBits), __builtin_ctz(zBits)};
        const int hi[3] = {xMax, 31 - __builtin_clz(yBits), 31 - __builtin_clz(zBits)};
        for (int k = 0; k < 3; ++k) {
            st.bboxMin[k] = std::min(st.bboxMin[k], leaf.origin[k] + lo[k]);
            st.bboxMax[k] = std::max(st.bboxMax[k], leaf.origin[k] + hi[k]);
        }
    }

    // The internal nodes' values: all zero, none active (the code, then no values:
    // writeData of nothing, i.e. Blosc of 0 bytes; with half floats nothing at all).
    const char nothing[8] = {};
    char empty[8 + BLOSC_MAX_OVERHEAD + 8];
    const size_t emptyBytes = half ? 0 : bloscToBytes(nothing, 0, empty);
    Bytes body;
    uint32_t rootChildren = 0;
    std::vector<uint64_t> mask5(512), mask4(64);
    const std::vector<uint64_t> zeros5(512, 0), zeros4(64, 0);
    if (topology) body.s.reserve(n * 64 + 16 * 1024);
    for (size_t i = 0; i < n;) {
        size_t j = i + 1;
        while (j < n && sameRoot(g[i].origin, g[j].origin)) ++j;
        ++rootChildren;
        // Root children: key (origin & ~4095), then the 4096³ node's topology.
        std::fill(mask5.begin(), mask5.end(), 0);
        for (size_t l = i; l < j; ++l) {
            const uint32_t o = node5Offset(g[l].origin);
            mask5[o >> 6] |= uint64_t(1) << (o & 63);
        }
        scan.node5 += 1;
        if (topology) {
            constexpr int32_t k = ~int32_t(4095);
            const int32_t key[3] = {g[i].origin[0] & k, g[i].origin[1] & k, g[i].origin[2] & k};
            body.raw(key, sizeof key);
            body.raw(mask5.data(), 4096);   // child mask
            body.raw(zeros5.data(), 4096);  // value mask
            body.pod(int8_t(NO_MASK_OR_INACTIVE_VALS));
            body.raw(empty, emptyBytes);
        }
        for (size_t a = i; a < j;) {
            const uint32_t o5 = node5Offset(g[a].origin);
            size_t b = a + 1;
            while (b < j && node5Offset(g[b].origin) == o5) ++b;
            scan.node4 += 1;
            if (topology) {
                std::fill(mask4.begin(), mask4.end(), 0);
                for (size_t l = a; l < b; ++l) {
                    const uint32_t o = node4Offset(g[l].origin);
                    mask4[o >> 6] |= uint64_t(1) << (o & 63);
                }
                body.raw(mask4.data(), 512);
                body.raw(zeros4.data(), 512);
                body.pod(int8_t(NO_MASK_OR_INACTIVE_VALS));
                body.raw(empty, emptyBytes);
                for (size_t l = a; l < b; ++l) body.raw(g[l].mask, 64);  // LeafNode::writeTopology
            }
            a = b;
        }
        i = j;
    }
    st.memUsage = kTreeAndRootBytes + scan.node5 * kNode5Bytes + scan.node4 * kNode4Bytes + uint64_t(n) * kLeafMemBytes;
    if (topology) {
        Bytes t;
        t.pod(int32_t(1));  // TreeBase::writeTopology: buffer count
        const float bg = half ? truncateToHalf(kBackground) : kBackground;
        t.pod(bg);
        t.pod(uint32_t(0));  // tiles
        t.pod(uint32_t(rootChildren));
        t.s += body.s;
        *topology = std::move(t.s);
    }
    return scan;
}

// Metadata entries, written in name order (MetaMap is a std::map).
struct MetaEntry {
    std::string name, type, value;
};

void addString(std::vector<MetaEntry>& m, const std::string& name, const std::string& v) { m.push_back({name, "string", v}); }
void addInt64(std::vector<MetaEntry>& m, const std::string& name, int64_t v)
{
    m.push_back({name, "int64", std::string(reinterpret_cast<const char*>(&v), sizeof v)});
}
void addDouble(std::vector<MetaEntry>& m, const std::string& name, double v)
{
    m.push_back({name, "double", std::string(reinterpret_cast<const char*>(&v), sizeof v)});
}
void addVec3i(std::vector<MetaEntry>& m, const std::string& name, const int32_t v[3])
{
    m.push_back({name, "vec3i", std::string(reinterpret_cast<const char*>(v), 3 * sizeof(int32_t))});
}

// DelayedLoadMetadata::writeValue (nothing for no leaves).
std::string delayedLoadValue(const std::vector<LeafRecord>& records)
{
    if (records.empty()) return {};
    Bytes b;
    const uint32_t count = uint32_t(records.size());
    b.pod(count);
    std::vector<int8_t> masks(records.size());
    std::vector<int64_t> sizes(records.size());
    for (size_t i = 0; i < records.size(); ++i) {
        masks[i] = records[i].mask;
        sizes[i] = records[i].compressedSize;
    }
    const auto block = [&](const char* data, size_t bytes) {
        const std::string c = bloscCompressArray(data, bytes);
        if (!c.empty()) {
            b.pod(uint32_t(c.size()));
            b.s += c;
        } else {
            b.pod(uint32_t(0));
            b.raw(data, bytes);
        }
    };
    block(reinterpret_cast<const char*>(masks.data()), masks.size());
    block(reinterpret_cast<const char*>(sizes.data()), sizes.size() * sizeof(int64_t));
    return b.s;
}

// Where the bytes go: a string or the hashing file buffer.
class Sink {
public:
    virtual ~Sink() = default;
    virtual void reserve(size_t) {}
    virtual void write(const char* p, size_t n) = 0;
};

class StringSink : public Sink {
public:
    explicit StringSink(std::string& s) : mS(s) {}
    void reserve(size_t n) override { mS.reserve(n); }
    void write(const char* p, size_t n) override { mS.append(p, n); }

private:
    std::string& mS;
};

class BufSink : public Sink {
public:
    explicit BufSink(std::streambuf& b) : mB(b) {}
    void write(const char* p, size_t n) override
    {
        if (mB.sputn(p, std::streamsize(n)) != std::streamsize(n)) throw std::runtime_error("failed to write the .vdb stream");
    }

private:
    std::streambuf& mB;
};


void writeLeafVdb(const LeafGrid& g, const GridMetadata& meta, bool half, Sink& sink, size_t keepBytes = 0,
                  size_t perChunk = 32)
{
    vdbfile::StepClock clock("leaf vdb writer");
    const size_t leafCount = g.size();
    const size_t chunkCount = (leafCount + perChunk - 1) / perChunk;
    const size_t chunkBound = perChunk * kLeafBytesBound;
    const size_t keep = std::min(leafCount * kLeafBytesBound,
                                 keepBytes ? keepBytes : std::max<size_t>(size_t(32) << 20, leafCount * 512 * sizeof(float) / 8));
    const vdbfile::Arena arena(keep);
    using vdbfile::kNotKept;
    std::atomic<uint64_t> packed{0};
    const auto chunkLeaves = [&](size_t k) { return std::make_pair(k * perChunk, std::min(leafCount, (k + 1) * perChunk)); };
    std::vector<LeafRecord> records(leafCount);
    std::vector<uint64_t> chunkBytes(chunkCount, 0), chunkAt(chunkCount, kNotKept);
    const auto serializeChunk = [&](size_t k, char* out, bool record) {
        const auto [begin, end] = chunkLeaves(k);
        size_t n = 0;
        LeafRecord scratch;
        for (size_t i = begin; i < end; ++i) n += serializeLeaf(g[i], half, out + n, record ? records[i] : scratch);
        return n;
    };

    // The topology and statistics (serial, cheap) meanwhile.
    std::string topology;
    TreeScan scan;
    tbb::task_group topologyTask;
    topologyTask.run([&] { scan = scanTree(g, half, &topology); });
    {
        tbb::enumerable_thread_specific<std::vector<char>> scratch([&] { return std::vector<char>(chunkBound); });
        try {
            tbb::parallel_for(tbb::blocked_range<size_t>(0, chunkCount, 1), [&](const tbb::blocked_range<size_t>& r) {
                std::vector<char>& bytes = scratch.local();
                for (size_t k = r.begin(); k < r.end(); ++k) {
                    const size_t n = serializeChunk(k, bytes.data(), true);
                    chunkBytes[k] = n;
                    const uint64_t at = packed.fetch_add(n);
                    if (at + n <= keep) {
                        std::memcpy(arena.at(size_t(at)), bytes.data(), n);
                        chunkAt[k] = at;
                    }
                }
            });
        } catch (...) {
            try {
                topologyTask.wait();
            } catch (...) {
            }
            throw;
        }
        topologyTask.wait();
    }
    uint64_t bufferBytes = 0;
    for (uint64_t b : chunkBytes) bufferBytes += b;
    clock.mark("leaves compressed");

    Bytes h;
    // Archive::writeHeader (the UUID is the caller's: hashed from the bytes).
    h.pod(kMagic);
    h.pod(kFileVersion);
    h.pod(kLibraryMajor);
    h.pod(kLibraryMinor);
    h.pod(char(0));  // no grid offsets (io::Stream)
    h.raw("00000000-0000-0000-0000-000000000000", vdbfile::kUuidLength);
    h.pod(uint32_t(0));  // file metadata: none
    h.pod(int32_t(1));   // one grid
    // GridDescriptor::writeHeader, writeStreamPos (zeros: not seekable).
    h.str("density");
    h.str(half ? "Tree_float_5_4_3_HalfFloat" : "Tree_float_5_4_3");
    h.str("");
    for (int i = 0; i < 3; ++i) h.pod(int64_t(0));
    h.pod(kCompression);  // Archive::setGridCompression: zip dropped for a fog volume; none here

    // The grid's metadata: GridBase's, cloudbake's (vdb_io.cpp gridWithMetadata), the
    // delayed-load entries and the statistics (Archive::writeGrid).
    std::vector<MetaEntry> m;
    addString(m, "class", "fog volume");
    addString(m, "name", "density");
    m.push_back({"is_saved_as_half_float", "bool", std::string(1, half ? '\1' : '\0')});
    for (const vdbfile::CloudbakeMetadata& e : vdbfile::cloudbakeMetadata(meta)) {
        if (const auto* v = std::get_if<std::string>(&e.value)) addString(m, e.name, *v);
        else if (const auto* i = std::get_if<int64_t>(&e.value)) addInt64(m, e.name, *i);
        else addDouble(m, e.name, std::get<double>(e.value));
    }
    m.push_back({"file_delayed_load", "__delayedload", delayedLoadValue(records)});
    std::vector<LeafRecord>().swap(records);
    addVec3i(m, "file_bbox_min", scan.stats.bboxMin);
    addVec3i(m, "file_bbox_max", scan.stats.bboxMax);
    addInt64(m, "file_mem_bytes", int64_t(scan.stats.memUsage));
    addInt64(m, "file_voxel_count", int64_t(scan.stats.activeVoxels));
    addString(m, "file_compression", "blosc + active values");  // io::compressionToString
    std::sort(m.begin(), m.end(), [](const MetaEntry& a, const MetaEntry& b) { return a.name < b.name; });
    h.pod(uint32_t(m.size()));
    for (const MetaEntry& e : m) {
        h.str(e.name);
        h.str(e.type);
        h.pod(uint32_t(e.value.size()));
        h.raw(e.value.data(), e.value.size());
    }

    // Transform::write of createLinearTransform(voxelSize): a UniformScaleMap.
    h.str("UniformScaleMap");
    {
        const double s = g.voxelSize();
        const double inv = 1.0 / s;
        const double v[5] = {s, std::abs(s), inv, inv * inv, inv / 2};
        for (double x : v)
            for (int k = 0; k < 3; ++k) h.pod(x);
    }
    h.s += topology;
    std::string().swap(topology);
    clock.mark("metadata, topology");

    sink.reserve(h.s.size() + size_t(bufferBytes));
    sink.write(h.s.data(), h.s.size());

    // The buffers in tree order; the chunks not kept compressed again on the way.
    vdbfile::writeChunksInOrder(
        "leaf vdb writer", arena, chunkAt, chunkBytes,
        [&](size_t k, std::string& buf) {
            buf.resize(chunkBound);
            buf.resize(serializeChunk(k, buf.data(), false));
        },
        [&](const char* p, size_t n) { sink.write(p, n); });
    clock.mark("buffers written");
}

} // namespace

LeafGridStats leafGridStats(const LeafGrid& g) { return scanTree(g, false, nullptr).stats; }

std::string detail::serializeLeafGridWith(const LeafGrid& g, const GridMetadata& meta, bool half, size_t keepBytes,
                                          size_t leavesPerChunk)
{
    std::string bytes;
    StringSink sink(bytes);
    writeLeafVdb(g, meta, half, sink, keepBytes, std::max<size_t>(1, leavesPerChunk));
    vdbfile::makeUuidDeterministic(bytes);
    return bytes;
}

std::string serializeLeafGrid(const LeafGrid& g, const GridMetadata& meta, bool half)
{
    return detail::serializeLeafGridWith(g, meta, half, 0, 32);
}

size_t writeLeafGrid(const LeafGrid& g, const GridMetadata& meta, const std::string& path, bool half,
                     const std::vector<std::string>& inputs)
{
    if (outputFormatFor(path) != OutputFormat::Vdb) throwUsage("-o " + path + ": the lean writer writes .vdb only");
    AtomicOutput out(path, inputs);
    vdbfile::HashingFileBuf buf(out);
    BufSink sink(buf);
    writeLeafVdb(g, meta, half, sink);
    const uint64_t size = buf.finish();
    vdbfile::commitHashed(out, buf, size, path);
    return size_t(size);
}

} // namespace cloudbake::bake
