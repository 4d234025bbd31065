// grid_io.cpp — open a VDB, choose the fog grid, decode it into a FogTree (see grid_io.h).
//
// cloudrender reads VDB files itself instead of linking libopenvdb: loading that library
// costs ~60 ms of dynamic linking per process, as much as a whole 540×360 render. The
// reader follows OpenVDB 10's io code (Archive, GridDescriptor, MetaMap, Transform/Maps,
// RootNode/InternalNode/LeafNode read{Topology,Buffers}, io::readCompressedValues) for
// file format versions 222–224 (OpenVDB 3 and later), and bounds every length, count and
// offset by the bytes that are really in the file before it trusts it:
//  1. walkFile(): header, file metadata, every grid descriptor and every grid's metadata
//     (class, half-float flag, bounding-box claims);
//  2. walkFloatTree(): for the chosen float grid, its transform, then its topology once to
//     count nodes (the memory check comes before any allocation), then again to decode the
//     internal nodes' tiles, then the leaf buffers: a sequential pass finds where each
//     leaf's chunk lies, and the chunks are decompressed in parallel (TBB), each into its
//     own leaf, so the result does not depend on the thread count.
#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/fog_tree.h"

#include "cloudbake/error.h"
#include "cloudbake/system.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <blosc.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <map>
#include <memory>
#include <sys/stat.h>
#include <unistd.h>

namespace cloudbake::render {

// ---------------------------------------------------------------- FogGrid accessors

const std::string& FogGrid::name() const { return mData->name; }
const std::string& FogGrid::path() const { return mData->path; }
bool FogGrid::empty() const { return mData->activeVoxels == 0; }
uint64_t FogGrid::activeVoxelCount() const { return mData->activeVoxels; }
float FogGrid::maxValue() const { return mData->maxValue; }

BBox3 FogGrid::indexBBox() const
{
    BBox3 b;
    if (empty()) return b;
    b.min = {double(mData->indexMin[0]), double(mData->indexMin[1]), double(mData->indexMin[2])};
    b.max = {double(mData->indexMax[0]), double(mData->indexMax[1]), double(mData->indexMax[2])};
    return b;
}

Vec3 FogGrid::indexToWorld(const Vec3& p) const { return mData->indexToWorld.apply(p); }
Vec3 FogGrid::worldToIndex(const Vec3& p) const { return mData->worldToIndex.apply(p); }
BBox3 FogGrid::worldBBox() const { return mData->worldBBox; }

Vec3 FogGrid::voxelSize() const
{
    const Affine& m = mData->indexToWorld;
    return {length(m.row(0)), length(m.row(1)), length(m.row(2))};
}

std::string describeGrids(const std::vector<GridInfo>& grids)
{
    if (grids.empty()) return "no grids";
    std::string s;
    for (const auto& g : grids) {
        if (!s.empty()) s += ", ";
        s += "'" + g.name + "' (" + g.type + (g.half ? " stored as half" : "") + ", " + g.gridClass + ")";
    }
    return s;
}

namespace {

// OpenVDB 10's constants (openvdb/version.h, openvdb/io/Compression.h).
constexpr int64_t kVdbMagic = 0x56444220;
constexpr uint32_t kMinFileVersion = 222;  // OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION
constexpr uint32_t kMaxFileVersion = 224;  // OPENVDB_FILE_VERSION_MULTIPASS_IO
constexpr uint32_t kCompressZip = 0x1, kCompressActiveMask = 0x2, kCompressBlosc = 0x4;
enum : int8_t {
    NO_MASK_OR_INACTIVE_VALS = 0,
    NO_MASK_AND_MINUS_BG = 1,
    NO_MASK_AND_ONE_INACTIVE_VAL = 2,
    MASK_AND_NO_INACTIVE_VALS = 3,
    MASK_AND_ONE_INACTIVE_VAL = 4,
    MASK_AND_TWO_INACTIVE_VALS = 5,
    NO_MASK_AND_ALL_VALS = 6,
};
constexpr const char* kFloatTreeType = "Tree_float_5_4_3";
constexpr size_t kBloscPadBytes = 128;  // OpenVDB pads blosc inputs shorter than this

std::string baseName(const std::string& uniqueName)
{
    // GridDescriptor::addSuffix separates a uniquifying suffix with ASCII RS (0x1e).
    const auto sep = uniqueName.find('\x1e');
    return sep == std::string::npos ? uniqueName : uniqueName.substr(0, sep);
}

struct WalkError {
    std::string message;
};

// One grid as the descriptors and its metadata describe it.
struct WalkedGrid {
    GridInfo info;
    std::string uniqueName;
    std::string instanceParent;
    int64_t gridPos = 0, blockPos = 0, endPos = 0;
    // What OpenVDB's tree reader uses: Archive::readGrid replaces the grid's metadata with
    // the file's, and GridBase::saveFloatAsHalf() is the "is_saved_as_half_float" entry
    // (false when absent), whatever the descriptor's "_HalfFloat" suffix says.
    bool readAsHalf = false;
    bool hasClaimedBBox = false;
    int32_t claimedMin[3] = {0, 0, 0}, claimedMax[3] = {0, 0, 0};
};

// Bounded cursor over the file bytes. Every read checks the remaining length first.
class Cursor {
public:
    Cursor(const uint8_t* data, size_t size) : mData(data), mEnd(size) {}
    size_t pos() const { return mPos; }
    size_t end() const { return mEnd; }
    size_t remaining() const { return mEnd - mPos; }
    void seek(size_t p, const char* what)
    {
        if (p > mEnd) fail(std::string(what) + " points to byte " + std::to_string(p) + ", past the end (" + std::to_string(mEnd) + ")");
        mPos = p;
    }
    [[noreturn]] void fail(const std::string& what) const
    {
        throw WalkError{what + " (at byte offset " + std::to_string(mPos) + ")"};
    }
    void need(uint64_t n, const char* what) const
    {
        if (n > remaining())
            fail(std::string("truncated: ") + what + " needs " + std::to_string(n) + " bytes, only " +
                 std::to_string(remaining()) + " remain");
    }
    template <typename T>
    T read(const char* what)
    {
        need(sizeof(T), what);
        T v;
        std::memcpy(&v, mData + mPos, sizeof(T));
        mPos += sizeof(T);
        return v;
    }
    void skip(uint64_t n, const char* what)
    {
        need(n, what);
        mPos += size_t(n);
    }
    const uint8_t* here() const { return mData + mPos; }
    std::string readString(const char* what)
    {
        const uint32_t len = read<uint32_t>(what);
        need(len, what);
        std::string s(reinterpret_cast<const char*>(mData + mPos), len);
        mPos += len;
        return s;
    }
    bool readBool(const char* what)
    {
        const uint8_t b = read<uint8_t>(what);
        if (b > 1) fail(std::string(what) + " is " + std::to_string(b) + ", expected a bool (0 or 1)");
        return b == 1;
    }
    // `words` 64-bit mask words (possibly unaligned in the file).
    void readMask(uint64_t* dest, size_t words, const char* what)
    {
        need(words * 8, what);
        std::memcpy(dest, mData + mPos, words * 8);
        mPos += words * 8;
    }

private:
    const uint8_t* mData;
    size_t mEnd;
    size_t mPos = 0;
};

// Byte sizes of OpenVDB's fixed-size metadata types: TypedMetadata<T>::readValue reads
// sizeof(T) whatever the stored size says, so a mismatch marks a corrupt file.
const std::map<std::string, uint32_t>& fixedMetadataSizes()
{
    static const std::map<std::string, uint32_t> sizes = {
        {"bool", 1},   {"float", 4},  {"double", 8}, {"int32", 4},  {"int64", 8},
        {"vec2i", 8},  {"vec2s", 8},  {"vec2d", 16}, {"vec3i", 12}, {"vec3s", 12},
        {"vec3d", 24}, {"vec4i", 16}, {"vec4s", 16}, {"vec4d", 32}, {"mat4s", 64},
        {"mat4d", 128},
    };
    return sizes;
}

uint32_t popcount64(uint64_t x)
{
    x = x - ((x >> 1) & 0x5555555555555555ull);
    x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
    x = (x + (x >> 4)) & 0x0f0f0f0f0f0f0f0full;
    return uint32_t((x * 0x0101010101010101ull) >> 56);
}

uint32_t popcount(const uint64_t* mask, size_t words)
{
    uint32_t n = 0;
    for (size_t i = 0; i < words; ++i) n += popcount64(mask[i]);
    return n;
}

// IEEE 754 binary16 → binary32 (Imath's half), denormals, infinities and NaN included.
float halfToFloat(uint16_t h)
{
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
    std::memcpy(&f, &bits, 4);
    return f;
}

// io::readCompressedValues for float values (4 bytes each, or 2 when stored as half), for
// a node of `destCount` values whose value mask is `valueMask`. With `dest` null the
// chunk is only checked and skipped (its compressed bytes are not touched).
void readCompressedValues(Cursor& c, float* dest, uint32_t destCount, const uint64_t* valueMask, bool half, float background,
                          uint32_t compression, std::vector<uint8_t>& scratch)
{
    const bool maskCompressed = compression & kCompressActiveMask;
    const int8_t meta = c.read<int8_t>("value compression flag");
    if (meta < NO_MASK_OR_INACTIVE_VALS || meta > NO_MASK_AND_ALL_VALS)
        c.fail("unknown value compression flag " + std::to_string(int(meta)));
    float inactive1 = background;
    float inactive0 = meta == NO_MASK_OR_INACTIVE_VALS ? background : -background;
    if (meta == NO_MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_TWO_INACTIVE_VALS)
        inactive0 = c.read<float>("inactive value");
    if (meta == MASK_AND_TWO_INACTIVE_VALS) inactive1 = c.read<float>("second inactive value");
    uint64_t selection[512];
    const size_t maskWords = destCount / 64;
    const bool hasSelection = meta == MASK_AND_NO_INACTIVE_VALS || meta == MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_TWO_INACTIVE_VALS;
    if (hasSelection) {
        if (dest) c.readMask(selection, maskWords, "selection mask");
        else c.skip(maskWords * 8, "selection mask");
    }
    uint32_t count = destCount;
    if (maskCompressed && meta != NO_MASK_AND_ALL_VALS) count = popcount(valueMask, maskWords);
    // HalfReader reads nothing for an empty array (the inactive values are still restored).
    const bool nothingStored = half && count < 1;
    const size_t valueBytes = half ? 2 : 4;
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
                // c-blosc 1.x header: version, versionlz, flags, typesize, nbytes, blocksize,
                // cbytes. blosc trusts cbytes as the source length.
                if (n < 16) c.fail("blosc chunk of " + std::to_string(n) + " bytes is shorter than its 16-byte header");
                uint32_t nbytes, cbytes;
                std::memcpy(&nbytes, chunk + 4, 4);
                std::memcpy(&cbytes, chunk + 12, 4);
                if (cbytes > uint64_t(n) || cbytes < 16)
                    c.fail("blosc header claims " + std::to_string(cbytes) + " compressed bytes in a " + std::to_string(n) + "-byte chunk");
                if (nbytes < numBytes || nbytes > std::max<uint64_t>(numBytes, kBloscPadBytes))
                    c.fail("blosc header claims " + std::to_string(nbytes) + " bytes, expected " + std::to_string(numBytes));
                if (dest) {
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
                scratch.resize(std::max<size_t>(size_t(numBytes), 1));
                uLongf outLen = uLongf(numBytes);
                const int zr = ::uncompress(reinterpret_cast<Bytef*>(scratch.data()), &outLen, chunk, uLong(n));
                if (zr != Z_OK || uint64_t(outLen) != numBytes)
                    c.fail("zip chunk does not decompress to " + std::to_string(numBytes) + " bytes");
            }
            src = scratch.data();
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
            std::memcpy(&h, src + size_t(i) * 2, 2);
            return halfToFloat(h);
        }
        float f;
        std::memcpy(&f, src + size_t(i) * 4, 4);
        return f;
    };
    if (maskCompressed && count != destCount) {
        // 64 values per mask word: whole active words are copied, the rest bit by bit.
        uint32_t t = 0;
        for (uint32_t w = 0; w < destCount / 64; ++w) {
            const uint64_t bits = valueMask[w];
            float* d = dest + size_t(w) * 64;
            if (bits == ~uint64_t(0) && !half) {
                std::memcpy(d, src + size_t(t) * 4, 64 * 4);
                t += 64;
                continue;
            }
            const uint64_t sel = hasSelection ? selection[w] : 0;
            for (uint32_t b = 0; b < 64; ++b) {
                if ((bits >> b) & 1u) d[b] = value(t++);
                else d[b] = ((sel >> b) & 1u) ? inactive1 : inactive0;
            }
        }
    } else if (!half) {
        std::memcpy(dest, src, size_t(destCount) * 4);
    } else {
        for (uint32_t i = 0; i < destCount; ++i) dest[i] = value(i);
    }
}

// Where one leaf's buffer lies in the file: its value mask, then its compressed values.
struct LeafChunk {
    size_t begin = 0, end = 0;
    int32_t origin[3] = {0, 0, 0};
};

class VdbWalker {
public:
    VdbWalker(const uint8_t* data, size_t size) : mData(data), mSize(size) {}

    uint32_t fileVersion = 0;
    bool hasOffsets = true;
    std::vector<WalkedGrid> grids;
    // Counted by walkFloatTree():
    uint64_t upperNodes = 0, lowerNodes = 0, leafNodes = 0, rootTiles = 0;

    void walkFile()
    {
        Cursor c(mData, mSize);
        // Archive::readHeader
        const int64_t magic = c.read<int64_t>("magic number");
        if (magic != kVdbMagic) {
            if (mSize >= 4 && std::memcmp(mData, "NanoVDB", std::min<size_t>(mSize, 7)) == 0)
                c.fail("this is a NanoVDB file; cloudrender reads OpenVDB (.vdb) files (convert it with nanovdb_convert)");
            c.fail("not a VDB file (no OpenVDB magic number)");
        }
        fileVersion = c.read<uint32_t>("file version");
        if (fileVersion < kMinFileVersion || fileVersion > kMaxFileVersion)
            c.fail("VDB file format version " + std::to_string(fileVersion) + " is not supported (expected " +
                   std::to_string(kMinFileVersion) + " to " + std::to_string(kMaxFileVersion) + ")");
        c.read<uint32_t>("library major version");
        c.read<uint32_t>("library minor version");
        // Without grid offsets (written to a stream) grids follow each other: each must be
        // walked whole to find the next one.
        hasOffsets = c.readBool("grid-offsets flag");
        c.need(36, "UUID");
        for (int i = 0; i < 36; ++i) {
            const char ch = char(c.here()[i]);
            const bool dash = (i == 8 || i == 13 || i == 18 || i == 23);
            if (dash ? ch != '-' : !std::isxdigit(static_cast<unsigned char>(ch))) c.fail("malformed file UUID");
        }
        c.skip(36, "UUID");
        walkMetaMap(c, nullptr);
        // Archive: grid count, then descriptors, each followed by its grid's data.
        const int32_t count = c.read<int32_t>("grid count");
        if (count < 0) c.fail("negative grid count " + std::to_string(count));
        // A descriptor takes at least 3 strings + 3 offsets = 36 bytes.
        if (uint64_t(count) * 36 > c.remaining()) c.fail("grid count " + std::to_string(count) + " does not fit in the file");
        for (int32_t i = 0; i < count; ++i) {
            WalkedGrid g;
            g.uniqueName = c.readString("grid name");
            g.info.name = baseName(g.uniqueName);
            std::string type = c.readString("grid type");
            static const std::string kHalf = "_HalfFloat";
            if (type.size() > kHalf.size() && type.compare(type.size() - kHalf.size(), kHalf.size(), kHalf) == 0) {
                g.info.half = true;
                type.resize(type.size() - kHalf.size());
            }
            if (type.empty()) c.fail("grid '" + g.info.name + "' has an empty type name");
            g.info.type = type;
            g.instanceParent = c.readString("instance parent name");
            g.gridPos = c.read<int64_t>("grid position");
            g.blockPos = c.read<int64_t>("block position");
            g.endPos = c.read<int64_t>("end position");
            if (hasOffsets) {
                if (g.gridPos != int64_t(c.pos()) || g.endPos < g.gridPos || g.endPos > int64_t(mSize) ||
                    (g.instanceParent.empty() && (g.blockPos < g.gridPos || g.blockPos > g.endPos)))
                    c.fail("grid '" + g.info.name + "' has inconsistent offsets (grid " + std::to_string(g.gridPos) + ", blocks " +
                           std::to_string(g.blockPos) + ", end " + std::to_string(g.endPos) + ", file size " + std::to_string(mSize) + ")");
            } else {
                g.gridPos = int64_t(c.pos());
                g.endPos = int64_t(mSize);
                if (!g.instanceParent.empty()) {
                    Cursor ic(mData, mSize);
                    ic.seek(c.pos(), "grid position");
                    ic.read<uint32_t>("grid compression flags");
                    walkMetaMap(ic, nullptr);
                    readTransform(ic);
                    g.endPos = int64_t(ic.pos());
                } else if (type != kFloatTreeType) {
                    c.fail("grid '" + g.info.name + "' is a " + type + " grid in a file without grid offsets; only float grids can be read from such files");
                } else {
                    walkFloatTree(g, /*stream=*/true, nullptr);
                }
            }
            // The grid's compression flags and metadata (for its class), bounded by its end.
            Cursor gc(mData, size_t(g.endPos));
            gc.seek(size_t(g.gridPos), "grid position");
            const uint32_t compression = gc.read<uint32_t>("grid compression flags");
            if (compression & ~(kCompressZip | kCompressActiveMask | kCompressBlosc))
                gc.fail("grid '" + g.info.name + "' has unknown compression flags " + std::to_string(compression));
            walkMetaMap(gc, &g);
            if (g.info.gridClass.empty()) g.info.gridClass = "unknown";
            grids.push_back(g);
            c.seek(size_t(g.endPos), "next grid descriptor");
        }
    }

    // MetaMap::readMeta: count, then (name, type, size, value) records. Values are opaque
    // bytes of the stored size except the few the renderer uses.
    void walkMetaMap(Cursor& c, WalkedGrid* grid)
    {
        const uint32_t count = c.read<uint32_t>("metadata count");
        if (uint64_t(count) * 12 > c.remaining()) c.fail("metadata count " + std::to_string(count) + " does not fit in the file");
        for (uint32_t i = 0; i < count; ++i) {
            const std::string name = c.readString("metadata name");
            const std::string type = c.readString("metadata type");
            const uint32_t size = c.read<uint32_t>("metadata size");
            c.need(size, "metadata value");
            const uint8_t* value = c.here();
            const auto& fixed = fixedMetadataSizes();
            const auto it = fixed.find(type);
            if (it != fixed.end()) {
                if (size != it->second)
                    c.fail("metadata '" + name + "' of type " + type + " has " + std::to_string(size) + " bytes, expected " + std::to_string(it->second));
                if (type == "bool" && value[0] > 1) c.fail("metadata '" + name + "' is not a valid bool");
            }
            if (grid) {
                if (name == "class" && type == "string") grid->info.gridClass = std::string(reinterpret_cast<const char*>(value), size);
                if (name == "is_saved_as_half_float") {
                    if (type != "bool") c.fail("metadata 'is_saved_as_half_float' has type '" + type + "', expected bool");
                    grid->readAsHalf = value[0] == 1;
                }
                if ((name == "file_bbox_min" || name == "file_bbox_max") && type == "vec3i") {
                    std::memcpy(name == "file_bbox_min" ? grid->claimedMin : grid->claimedMax, value, 12);
                    grid->hasClaimedBBox = true;
                }
            }
            c.skip(size, "metadata value");
        }
    }

    // Transform::read (file version >= 219): a map type name, then the map's fields
    // (openvdb/math/Maps.h read()). `linear` is false for a frustum map.
    Affine readTransform(Cursor& c, bool* linear = nullptr)
    {
        const std::string type = c.readString("transform type");
        auto vec3 = [&](const char* what) {
            const double x = c.read<double>(what), y = c.read<double>(what), z = c.read<double>(what);
            return Vec3{x, y, z};
        };
        Affine a;
        if (linear) *linear = true;
        if (type == "AffineMap" || type == "UnitaryMap") {
            for (int r = 0; r < 4; ++r)
                for (int col = 0; col < 4; ++col) a.m[r][col] = c.read<double>("transform matrix");
        } else if (type == "ScaleMap" || type == "UniformScaleMap" || type == "ScaleTranslateMap" || type == "UniformScaleTranslateMap") {
            const bool translate = type.find("Translate") != std::string::npos;
            const Vec3 t = translate ? vec3("transform translation") : Vec3{0, 0, 0};
            const Vec3 s = vec3("transform scale");
            c.skip(4 * 24, "transform scale data");  // voxel size, inverse scale, 1/s², 1/(2s)
            a.m[0][0] = s.x;
            a.m[1][1] = s.y;
            a.m[2][2] = s.z;
            a.m[3][0] = t.x;
            a.m[3][1] = t.y;
            a.m[3][2] = t.z;
        } else if (type == "TranslationMap") {
            const Vec3 t = vec3("transform translation");
            a.m[3][0] = t.x;
            a.m[3][1] = t.y;
            a.m[3][2] = t.z;
        } else if (type == "NonlinearFrustumMap") {
            c.skip(8 * 8, "frustum box, taper and depth");
            readTransform(c);  // its second, linear map
            if (linear) *linear = false;
        } else {
            c.fail("unknown transform type '" + type + "'");
        }
        return a;
    }

    // A float grid's transform, topology and buffers. Counts only (out null: nothing is
    // allocated), or decodes into `out`. In a stream (no offsets) the walk also finds
    // where the grid's buffers start and where it ends.
    void walkFloatTree(WalkedGrid& g, bool stream, FogGridData* out)
    {
        Cursor c(mData, stream ? mSize : size_t(g.endPos));
        c.seek(size_t(g.gridPos), "grid position");
        mCompression = c.read<uint32_t>("grid compression flags");
        walkMetaMap(c, &g);
        const bool half = g.readAsHalf;
        bool linear = true;
        const Affine xform = readTransform(c, &linear);
        if (out) {
            if (!linear) c.fail("the grid has a non-linear (frustum) transform; only affine transforms are supported");
            out->indexToWorld = xform;
        }
        FogTree* tree = out ? &out->tree : nullptr;
        // Decoding follows a counting walk over the same bytes: its counts size the arena.
        const uint64_t maxUpper = upperNodes, maxLower = lowerNodes, maxLeaf = leafNodes;
        if (tree) tree->allocate(size_t(maxUpper), size_t(maxLower), size_t(maxLeaf));
        upperNodes = lowerNodes = leafNodes = rootTiles = 0;
        // Tree::readTopology: buffer count, then RootNode::readTopology.
        c.read<int32_t>("tree buffer count");
        const float background = c.read<float>("background value");
        const uint32_t numTiles = c.read<uint32_t>("root tile count");
        const uint32_t numChildren = c.read<uint32_t>("root child count");
        if (uint64_t(numTiles) * 17 > c.remaining()) c.fail("root tile count " + std::to_string(numTiles) + " does not fit in the file");
        if (uint64_t(numChildren) * (12 + 8192) > c.remaining())
            c.fail("root child count " + std::to_string(numChildren) + " does not fit in the file");
        rootTiles = numTiles;
        std::vector<FogTree::RootEntry> root;
        root.reserve(size_t(numTiles) + numChildren);
        auto rootKey = [&](const char* what) {
            FogTree::RootEntry e;
            int32_t v[3];
            for (int i = 0; i < 3; ++i) v[i] = c.read<int32_t>(what);
            for (int i = 0; i < 3; ++i) {
                if ((v[i] & 4095) != 0) c.fail(std::string(what) + " is not aligned to a root tile");
                if (std::abs(int64_t(v[i])) > kMaxIndexCoord)
                    c.fail(std::string(what) + " lies at index " + std::to_string(v[i]) + ", beyond ±" + std::to_string(kMaxIndexCoord));
            }
            e.x = v[0];
            e.y = v[1];
            e.z = v[2];
            return e;
        };
        for (uint32_t i = 0; i < numTiles; ++i) {
            FogTree::RootEntry e = rootKey("root tile origin");
            e.value = c.read<float>("root tile value");
            e.active = c.readBool("root tile active flag");
            root.push_back(e);
        }
        if (tree) {
            tree->background = background;
            if (numChildren != maxUpper) c.fail("the tree changed between two reads");
            tree->upperCount = numChildren;
        }
        // Per upper node (file order): its lower nodes' leaf slots, in mask order.
        struct LowerRec {
            int32_t lower;      // index into tree->lowers (decoding only)
            int32_t origin[3];
            uint64_t childMask[64];
        };
        std::vector<std::vector<LowerRec>> lowersOf(numChildren);
        std::vector<uint64_t> childMask(512), valueMask(512);
        for (uint32_t i = 0; i < numChildren; ++i) {
            FogTree::RootEntry e = rootKey("root child origin");
            e.upper = int32_t(i);
            root.push_back(e);
            ++upperNodes;
            // InternalNode<…,5>::readTopology: child mask, value mask, all 32768 values.
            c.readMask(childMask.data(), 512, "upper node child mask");
            c.readMask(valueMask.data(), 512, "upper node value mask");
            FogTree::Upper* up = tree ? &tree->uppers[i] : nullptr;
            // Internal-node chunks are always decompressed: a corrupt one must fail here.
            readCompressedValues(c, up ? up->tile : mTileScratch(32768), 32768, valueMask.data(), half, background, mCompression, mScratch);
            if (up) {
                for (uint32_t w = 0; w < 512; ++w) up->tileActive[w] = valueMask[w] & ~childMask[w];
                std::fill(std::begin(up->child), std::end(up->child), -1);
            }
            for (uint32_t bit = 0; bit < 32768; ++bit) {
                if (!FogTree::bit(childMask.data(), bit)) continue;
                ++lowerNodes;
                LowerRec rec;
                rec.lower = -1;
                rec.origin[0] = e.x + int32_t((bit >> 10) << 7);
                rec.origin[1] = e.y + int32_t(((bit >> 5) & 31) << 7);
                rec.origin[2] = e.z + int32_t((bit & 31) << 7);
                uint64_t lValueMask[64];
                c.readMask(rec.childMask, 64, "lower node child mask");
                c.readMask(lValueMask, 64, "lower node value mask");
                FogTree::Lower* low = nullptr;
                if (tree) {
                    if (tree->lowerCount >= maxLower) c.fail("the tree changed between two reads");
                    rec.lower = int32_t(tree->lowerCount++);
                    up->child[bit] = rec.lower;
                    low = &tree->lowers[size_t(rec.lower)];
                }
                readCompressedValues(c, low ? low->tile : mTileScratch(4096), 4096, lValueMask, half, background, mCompression, mScratch);
                if (low) {
                    for (uint32_t w = 0; w < 64; ++w) low->tileActive[w] = lValueMask[w] & ~rec.childMask[w];
                    std::fill(std::begin(low->child), std::end(low->child), -1);
                    low->occupied32 = 0;
                    for (uint32_t lb = 0; lb < 4096; ++lb)
                        if (FogTree::bit(rec.childMask, lb) || FogTree::bit(low->tileActive, lb))
                            low->occupied32 |= uint64_t(1) << ((((lb >> 10) & 3) << 4) | (((lb >> 6) & 3) << 2) | ((lb >> 2) & 3));
                }
                const uint32_t leaves = popcount(rec.childMask, 64);
                c.skip(uint64_t(leaves) * 64, "leaf value masks");  // LeafNode::readTopology (read again with the buffers)
                leafNodes += leaves;
                lowersOf[i].push_back(rec);
            }
        }
        // Unique root keys: RootNode keeps one entry per key (a duplicate would leak a child).
        std::vector<size_t> order(root.size());
        for (size_t i = 0; i < order.size(); ++i) order[i] = i;
        auto keyLess = [&](size_t a, size_t b) {
            const auto &p = root[a], &q = root[b];
            return p.x != q.x ? p.x < q.x : p.y != q.y ? p.y < q.y : p.z < q.z;
        };
        std::sort(order.begin(), order.end(), keyLess);
        for (size_t i = 1; i < order.size(); ++i)
            if (!keyLess(order[i - 1], order[i])) c.fail("duplicate root node origin");

        if (stream) g.blockPos = int64_t(c.pos());
        if (int64_t(c.pos()) != g.blockPos)
            c.fail("topology of grid '" + g.info.name + "' ends at byte " + std::to_string(c.pos()) + ", but its buffers start at " +
                   std::to_string(g.blockPos));
        // RootNode::readBuffers visits children in std::map<Coord> (x, y, z) order; each
        // internal node visits its children in mask order.
        std::vector<LeafChunk> chunks;
        if (tree) chunks.reserve(size_t(leafNodes));
        uint64_t leafMask[8];
        for (size_t idx : order) {
            if (root[idx].upper < 0) continue;
            for (const LowerRec& rec : lowersOf[size_t(root[idx].upper)]) {
                for (uint32_t bit = 0; bit < 4096; ++bit) {
                    if (!FogTree::bit(rec.childMask, bit)) continue;
                    // LeafNode::readBuffers: value mask again, then the values.
                    LeafChunk chunk;
                    chunk.begin = c.pos();
                    c.readMask(leafMask, 8, "leaf value mask");
                    readCompressedValues(c, nullptr, 512, leafMask, half, background, mCompression, mScratch);
                    chunk.end = c.pos();
                    if (tree) {
                        chunk.origin[0] = rec.origin[0] + int32_t((bit >> 8) << 3);
                        chunk.origin[1] = rec.origin[1] + int32_t(((bit >> 4) & 15) << 3);
                        chunk.origin[2] = rec.origin[2] + int32_t((bit & 15) << 3);
                        if (chunks.size() >= maxLeaf) c.fail("the tree changed between two reads");
                        tree->lowers[size_t(rec.lower)].child[bit] = int32_t(chunks.size());
                        chunks.push_back(chunk);
                    }
                }
            }
        }
        if (stream) g.endPos = int64_t(c.pos());
        if (!tree) return;

        tree->root.reserve(root.size());
        for (size_t idx : order) tree->root.push_back(root[idx]);
        tree->leafCount = chunks.size();
        decodeLeaves(chunks, half, background, *out);
    }

    // Approximate bytes the decoded tree takes (counts from the last walkFloatTree()).
    double treeBytes() const
    {
        return double(upperNodes) * sizeof(FogTree::Upper) + double(lowerNodes) * sizeof(FogTree::Lower) +
               double(leafNodes) * (sizeof(FogTree::Leaf) + sizeof(LeafChunk)) + double(rootTiles + upperNodes) * sizeof(FogTree::RootEntry);
    }

private:
    // Decompress every leaf chunk in parallel into its own leaf, then reduce the active
    // voxel count, boxes and maximum in leaf order (the same result for any thread count).
    void decodeLeaves(const std::vector<LeafChunk>& chunks, bool half, float background, FogGridData& out)
    {
        FogTree& tree = out.tree;
        const size_t n = chunks.size();
        struct LeafStats {
            uint32_t active = 0;
            int32_t lo[3], hi[3];
            float maxValue = 0.f;
            bool failed = false;
            std::string error;
        };
        std::vector<LeafStats> stats(n);
        const uint32_t compression = mCompression;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
            std::vector<uint8_t> scratch;
            scratch.reserve(2048 + kBloscPadBytes);
            for (size_t i = r.begin(); i < r.end(); ++i) {
                FogTree::Leaf& leaf = tree.leaves[i];
                LeafStats& s = stats[i];
                try {
                    Cursor c(mData, chunks[i].end);
                    c.seek(chunks[i].begin, "leaf buffer");
                    c.readMask(leaf.valueMask, 8, "leaf value mask");
                    readCompressedValues(c, leaf.values, 512, leaf.valueMask, half, background, compression, scratch);
                } catch (const WalkError& e) {
                    s.failed = true;
                    s.error = e.message;
                    continue;
                }
                s.active = popcount(leaf.valueMask, 8);
                if (!s.active) continue;
                // Word x holds the y·8+z bits of slice x.
                uint64_t any = 0;
                int xlo = 8, xhi = -1;
                float maxV = 0.f;
                for (int x = 0; x < 8; ++x) {
                    const uint64_t w = leaf.valueMask[x];
                    if (!w) continue;
                    any |= w;
                    xlo = std::min(xlo, x);
                    xhi = x;
                    for (uint64_t bits = w; bits; bits &= bits - 1) {
                        const float v = leaf.values[x * 64 + __builtin_ctzll(bits)];
                        if (std::isfinite(v) && v > maxV) maxV = v;
                    }
                }
                uint8_t ys = 0, zs = 0;
                for (int y = 0; y < 8; ++y) {
                    const uint8_t row = uint8_t(any >> (8 * y));
                    if (row) ys |= uint8_t(1u << y);
                    zs |= row;
                }
                const int32_t* o = chunks[i].origin;
                s.lo[0] = o[0] + xlo;
                s.hi[0] = o[0] + xhi;
                s.lo[1] = o[1] + __builtin_ctz(ys);
                s.hi[1] = o[1] + 31 - __builtin_clz(uint32_t(ys));
                s.lo[2] = o[2] + __builtin_ctz(zs);
                s.hi[2] = o[2] + 31 - __builtin_clz(uint32_t(zs));
                s.maxValue = maxV;
            }
        });
        bool haveIndex = false, haveNode = false;
        auto growIndex = [&](const int32_t lo[3], const int32_t hi[3]) {
            for (int a = 0; a < 3; ++a) {
                out.indexMin[a] = haveIndex ? std::min(out.indexMin[a], lo[a]) : lo[a];
                out.indexMax[a] = haveIndex ? std::max(out.indexMax[a], hi[a]) : hi[a];
            }
            haveIndex = true;
        };
        auto growNode = [&](const int32_t lo[3], int32_t size) {
            for (int a = 0; a < 3; ++a) {
                out.nodeMin[a] = haveNode ? std::min(out.nodeMin[a], lo[a]) : lo[a];
                out.nodeMax[a] = haveNode ? std::max(out.nodeMax[a], lo[a] + size) : lo[a] + size;
            }
            haveNode = true;
        };
        for (size_t i = 0; i < n; ++i) {
            const LeafStats& s = stats[i];
            if (s.failed) throw WalkError{"leaf at [" + std::to_string(chunks[i].origin[0]) + ", " + std::to_string(chunks[i].origin[1]) +
                                          ", " + std::to_string(chunks[i].origin[2]) + "]: " + s.error};
            if (!s.active) continue;
            out.activeVoxels += s.active;
            out.maxValue = std::max(out.maxValue, s.maxValue);
            growIndex(s.lo, s.hi);
            growNode(chunks[i].origin, 8);
        }
        // Active tiles at every level count as their whole extent.
        auto tile = [&](const int32_t o[3], int log2, float v) {
            const int32_t size = int32_t(1) << log2;
            const int32_t hi[3] = {o[0] + size - 1, o[1] + size - 1, o[2] + size - 1};
            out.activeVoxels += uint64_t(1) << (3 * log2);
            if (std::isfinite(v) && v > out.maxValue) out.maxValue = v;
            growIndex(o, hi);
            growNode(o, size);
        };
        for (const FogTree::RootEntry& e : tree.root) {
            const int32_t o[3] = {e.x, e.y, e.z};
            if (e.upper < 0) {
                if (e.active) tile(o, FogTree::kUpperLog2, e.value);
                continue;
            }
            const FogTree::Upper& up = tree.uppers[size_t(e.upper)];
            for (uint32_t bit = 0; bit < 32768; ++bit) {
                const int32_t lo[3] = {e.x + int32_t((bit >> 10) << 7), e.y + int32_t(((bit >> 5) & 31) << 7), e.z + int32_t((bit & 31) << 7)};
                if (up.child[bit] < 0) {
                    if (FogTree::bit(up.tileActive, bit)) tile(lo, FogTree::kLowerLog2, up.tile[bit]);
                    continue;
                }
                const FogTree::Lower& low = tree.lowers[size_t(up.child[bit])];
                for (uint32_t w = 0; w < 64; ++w) {
                    for (uint64_t bits = low.tileActive[w]; bits; bits &= bits - 1) {
                        const uint32_t lb = w * 64 + uint32_t(__builtin_ctzll(bits));
                        const int32_t l[3] = {lo[0] + int32_t((lb >> 8) << 3), lo[1] + int32_t(((lb >> 4) & 15) << 3), lo[2] + int32_t((lb & 15) << 3)};
                        tile(l, FogTree::kLeafLog2, low.tile[lb]);
                    }
                }
            }
        }
    }

    float* mTileScratch(size_t n)
    {
        mTiles.resize(n);
        return mTiles.data();
    }

    const uint8_t* mData;
    size_t mSize;
    uint32_t mCompression = 0;
    std::vector<uint8_t> mScratch;
    std::vector<float> mTiles;
};

struct Bytes {
    PageBuffer buf;
    size_t n = 0;
    const uint8_t* data() const { return static_cast<const uint8_t*>(buf.data()); }
    size_t size() const { return n; }
};

Bytes readAllBytes(const std::string& path)
{
    struct stat st;
    if (::stat(path.c_str(), &st) != 0) throwInput(path + ": cannot open: " + std::strerror(errno));
    if (S_ISDIR(st.st_mode)) throwInput(path + ": is a folder, expected a VDB file");
    if (!S_ISREG(st.st_mode)) throwInput(path + ": is not a regular file, expected a VDB file");
    if (st.st_size == 0) throwInput(path + ": is empty (0 bytes), expected a VDB file");
    const uint64_t mem = physicalMemoryBytes();
    if (mem && uint64_t(st.st_size) > mem / 2)
        throwLimit(path + ": the file has " + formatBytes(double(st.st_size)) + ", more than half of this machine's memory (" +
                   formatBytes(double(mem)) + ")");
    Bytes bytes;
    bytes.n = size_t(st.st_size);
    try {
        bytes.buf = PageBuffer(bytes.n);
    } catch (const std::bad_alloc&) {
        throwLimit(path + ": out of memory reading " + formatBytes(double(st.st_size)));
    }
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throwInput(path + ": cannot open: " + std::strerror(errno));
    size_t got = 0;
    while (got < bytes.size()) {
        const ssize_t n = ::read(fd, static_cast<uint8_t*>(bytes.buf.data()) + got, bytes.size() - got);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            const int err = errno;
            ::close(fd);
            throwInput(path + ": cannot read: " + (n < 0 ? std::strerror(err) : "the file shrank while being read"));
        }
        got += size_t(n);
    }
    ::close(fd);
    return bytes;
}

bool isFloatGrid(const GridInfo& g) { return g.type == kFloatTreeType; }
bool isLevelSet(const GridInfo& g) { return g.gridClass == "level set"; }

const WalkedGrid& chooseGrid(const std::string& path, const std::vector<WalkedGrid>& grids, const std::vector<GridInfo>& infos,
                             const std::string& gridName)
{
    const std::string list = "; the file has " + describeGrids(infos);
    auto usable = [](const WalkedGrid& g) { return isFloatGrid(g.info) && !isLevelSet(g.info); };
    auto refuseKind = [&](const WalkedGrid& g) {
        if (!isFloatGrid(g.info))
            throwInput(path + ": grid '" + g.info.name + "' is a " + g.info.type + " grid, not a float fog volume" + list);
        throwInput(path + ": grid '" + g.info.name + "' is a level set, not a fog volume (convert it with vdb_tool -ls2fog)" + list);
    };
    if (!gridName.empty()) {
        for (const auto& g : grids)
            if (g.uniqueName == gridName) return usable(g) ? g : (refuseKind(g), g);
        for (const auto& g : grids)
            if (g.info.name == gridName) return usable(g) ? g : (refuseKind(g), g);
        throwInput(path + ": no grid named '" + gridName + "' (--grid)" + list);
    }
    for (const auto& g : grids)
        if (g.info.name == "density" && usable(g)) return g;
    for (const auto& g : grids)
        if (usable(g)) return g;
    if (grids.size() == 1) refuseKind(grids[0]);
    throwInput(path + ": no float fog-volume grid to render" + list);
}

std::string coordText(const int32_t c[3])
{
    return "[" + std::to_string(c[0]) + ", " + std::to_string(c[1]) + ", " + std::to_string(c[2]) + "]";
}

// The transform and box checks of a decoded grid, and its world box.
void finishGrid(FogGridData& d)
{
    const std::string& path = d.path;
    const Affine& m = d.indexToWorld;
    for (int r = 0; r < 4; ++r)
        for (int col = 0; col < 3; ++col)
            if (!std::isfinite(m.m[r][col])) throwInput(path + ": grid '" + d.name + "' has a non-finite transform");
    if (m.m[0][3] != 0 || m.m[1][3] != 0 || m.m[2][3] != 0 || m.m[3][3] != 1)
        throwInput(path + ": grid '" + d.name + "' has a projective transform; only affine transforms are supported");
    // Keep index <-> world well conditioned: voxel sizes in [1e-9, 1e9] world units, no
    // near-degenerate shear, translation within 1e12 (beyond, double precision cannot place
    // a voxel; real grids are nowhere near these bounds).
    double axisProduct = 1.0;
    for (int r = 0; r < 3; ++r) {
        const double len = length(m.row(r));
        if (!(len >= 1e-9 && len <= 1e9))
            throwInput(path + ": grid '" + d.name + "' has a voxel size of " + std::to_string(len) + " along index axis " +
                       std::to_string(r) + ", expected 1e-9 to 1e9 world units");
        axisProduct *= len;
        if (!(std::abs(m.m[3][r]) <= 1e12)) throwInput(path + ": grid '" + d.name + "' has a translation beyond 1e12 world units");
    }
    if (!(std::abs(m.det3()) > 1e-6 * axisProduct))
        throwInput(path + ": grid '" + d.name + "' has a singular or nearly singular transform (index axes almost parallel)");
    d.worldToIndex = m.inverse();
    if (d.activeVoxels == 0) return;
    for (int i = 0; i < 3; ++i) {
        const int64_t lo = d.indexMin[i], hi = d.indexMax[i];
        if (hi - lo + 1 > kMaxIndexExtent || std::abs(lo) > kMaxIndexCoord || std::abs(hi) > kMaxIndexCoord)
            throwInput(path + ": grid '" + d.name + "' has an active bounding box of " + std::to_string(int64_t(d.indexMax[0]) - d.indexMin[0] + 1) +
                       "x" + std::to_string(int64_t(d.indexMax[1]) - d.indexMin[1] + 1) + "x" +
                       std::to_string(int64_t(d.indexMax[2]) - d.indexMin[2] + 1) + " voxels from " + coordText(d.indexMin) + " to " +
                       coordText(d.indexMax) + ", more than " + std::to_string(kMaxIndexExtent) + " voxels per side");
    }
    for (int c = 0; c < 8; ++c) {
        const Vec3 corner((c & 1) ? d.indexMax[0] + 1.0 : d.indexMin[0] - 1.0, (c & 2) ? d.indexMax[1] + 1.0 : d.indexMin[1] - 1.0,
                          (c & 4) ? d.indexMax[2] + 1.0 : d.indexMin[2] - 1.0);
        d.worldBBox.expand(m.apply(corner));
    }
}

struct Walked {
    std::vector<WalkedGrid> grids;
    std::vector<GridInfo> infos;
};

Walked walkFile(const std::string& path, VdbWalker& walker)
{
    try {
        walker.walkFile();
    } catch (const WalkError& e) {
        throwInput(path + ": not a valid VDB file: " + e.message);
    }
    Walked w;
    w.grids = walker.grids;
    for (const auto& g : w.grids) w.infos.push_back(g.info);
    return w;
}

} // namespace

std::vector<GridInfo> listGrids(const std::string& path)
{
    const Bytes bytes = readAllBytes(path);
    VdbWalker walker(bytes.data(), bytes.size());
    return walkFile(path, walker).infos;
}

FogGrid loadFogGrid(const std::string& path, const std::string& gridName)
{
    const Bytes bytes = readAllBytes(path);
    VdbWalker walker(bytes.data(), bytes.size());
    const Walked w = walkFile(path, walker);
    const std::string list = "; the file has " + describeGrids(w.infos);
    const WalkedGrid& chosen = chooseGrid(path, w.grids, w.infos, gridName);
    if (!chosen.instanceParent.empty())
        throwInput(path + ": grid '" + chosen.info.name + "' is an instance of '" + baseName(chosen.instanceParent) +
                   "'; instanced grids are not supported" + list);
    // OpenVDB writes an empty grid's box as [INT_MAX…] to [INT_MIN…]: nothing claimed.
    const bool claimsBox = chosen.hasClaimedBBox && chosen.claimedMin[0] <= chosen.claimedMax[0] &&
                           chosen.claimedMin[1] <= chosen.claimedMax[1] && chosen.claimedMin[2] <= chosen.claimedMax[2];
    if (claimsBox) {
        for (int i = 0; i < 3; ++i) {
            const int64_t lo = chosen.claimedMin[i], hi = chosen.claimedMax[i];
            if (std::abs(lo) > kMaxIndexCoord || std::abs(hi) > kMaxIndexCoord || hi - lo + 1 > kMaxIndexExtent)
                throwInput(path + ": grid '" + chosen.info.name + "' claims a bounding box from " + coordText(chosen.claimedMin) + " to " +
                           coordText(chosen.claimedMax) + ", more than " + std::to_string(kMaxIndexExtent) + " voxels per side");
        }
    }
    auto data = std::make_shared<FogGridData>();
    data->path = path;
    data->name = chosen.info.name;
    data->fileGrids = w.infos;
    try {
        WalkedGrid g = chosen;
        walker.walkFloatTree(g, /*stream=*/false, nullptr);  // count nodes, check every chunk
        const uint64_t mem = physicalMemoryBytes();
        const double need = walker.treeBytes();
        if (mem && need > double(mem) / 2)
            throwLimit(path + ": grid '" + chosen.info.name + "' needs about " + formatBytes(need) + " in memory (" +
                       formatCount(double(walker.leafNodes)) + " leaves), more than half of this machine's " + formatBytes(double(mem)));
        g = chosen;
        walker.walkFloatTree(g, /*stream=*/false, data.get());
    } catch (const WalkError& e) {
        throwInput(path + ": grid '" + chosen.info.name + "' is corrupt: " + e.message + list);
    } catch (const std::bad_alloc&) {
        throwLimit(path + ": out of memory while reading grid '" + chosen.info.name + "'");
    }
    finishGrid(*data);
    return FogGrid(std::move(data));
}

} // namespace cloudbake::render
