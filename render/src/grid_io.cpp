// grid_io.cpp — open a VDB, choose the fog grid, validate (see grid_io.h).
//
// Two passes over the file's bytes:
//  1. A bounded structural walk (VdbWalker) that mirrors what OpenVDB 10's reader does
//     for file format versions 222–224: header, file metadata, every grid descriptor, every
//     grid's metadata, and for the chosen float grid its transform, topology and all leaf
//     buffers. Every length, count, offset and compressed-chunk header is checked against
//     the bytes that are really there before OpenVDB would trust it. OpenVDB's reader
//     allocates from lengths it reads (strings, metadata, blosc/zip chunk sizes, the
//     delayed-load table, node counts) and copies "uncompressed" chunks of a length it
//     reads into fixed buffers; each such field is checked here.
//  2. OpenVDB's own reader (io::File, delayed loading off) on the same file, inside a
//     catch-all that re-reports with the path and the file's grids.
#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/vdb_grid.h"

#include "cloudbake/error.h"
#include "cloudbake/system.h"

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/io/Compression.h>

#include <blosc.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <streambuf>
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
    const auto& ib = mData->indexBBox;
    b.min = {double(ib.min().x()), double(ib.min().y()), double(ib.min().z())};
    b.max = {double(ib.max().x()), double(ib.max().y()), double(ib.max().z())};
    return b;
}

Vec3 FogGrid::indexToWorld(const Vec3& p) const
{
    const openvdb::Vec3d w = mData->indexToWorld.transform(openvdb::Vec3d(p.x, p.y, p.z));
    return {w.x(), w.y(), w.z()};
}

Vec3 FogGrid::worldToIndex(const Vec3& p) const
{
    const openvdb::Vec3d i = mData->worldToIndex.transform(openvdb::Vec3d(p.x, p.y, p.z));
    return {i.x(), i.y(), i.z()};
}

BBox3 FogGrid::worldBBox() const { return mData->worldBBox; }

Vec3 FogGrid::voxelSize() const
{
    const auto& m = mData->indexToWorld;
    auto axisLen = [&](int r) { return openvdb::Vec3d(m(r, 0), m(r, 1), m(r, 2)).length(); };
    return {axisLen(0), axisLen(1), axisLen(2)};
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

constexpr uint32_t kMinFileVersion = openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION;  // 222
constexpr uint32_t kMaxFileVersion = openvdb::OPENVDB_FILE_VERSION;                        // 224
constexpr const char* kFloatTreeType = "Tree_float_5_4_3";
constexpr uint32_t kLog2Root = 12, kLog2Upper = 5, kLog2Lower = 4, kLog2Leaf = 3;  // 5_4_3 tree

void ensureInitialized()
{
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

std::string baseName(const std::string& uniqueName)
{
    // GridDescriptor::addSuffix separates a uniquifying suffix with ASCII RS (0x1e).
    const auto sep = uniqueName.find('\x1e');
    return sep == std::string::npos ? uniqueName : uniqueName.substr(0, sep);
}

// A read-only streambuf over memory, so OpenVDB can parse a transform in place.
class MemoryBuf : public std::streambuf {
public:
    MemoryBuf(const char* begin, size_t size)
    {
        char* b = const_cast<char*>(begin);
        setg(b, b, b + size);
    }

protected:
    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode) override
    {
        char* target = dir == std::ios_base::beg ? eback() + off : dir == std::ios_base::cur ? gptr() + off : egptr() + off;
        if (target < eback() || target > egptr()) return pos_type(off_type(-1));
        setg(eback(), target, egptr());
        return pos_type(target - eback());
    }
    pos_type seekpos(pos_type pos, std::ios_base::openmode mode) override
    {
        return seekoff(off_type(pos), std::ios_base::beg, mode);
    }
};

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
    openvdb::Vec3i claimedMin{0, 0, 0}, claimedMax{0, 0, 0};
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
    void limit(size_t end) { mEnd = end; }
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

private:
    const uint8_t* mData;
    size_t mEnd;
    size_t mPos = 0;
};

// Byte sizes of OpenVDB's registered fixed-size metadata types: TypedMetadata<T>::readValue
// reads sizeof(T) whatever the stored size says, so a mismatch would desynchronize it.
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

// A blosc chunk header (c-blosc 1.x: version, versionlz, flags, typesize, nbytes,
// blocksize, cbytes). blosc trusts cbytes as the source length, so it must lie inside
// the bytes OpenVDB actually holds, and nbytes must be what the caller expects.
void checkBloscHeader(const Cursor& c, const uint8_t* chunk, uint64_t chunkBytes, uint64_t expectedBytes, const char* what)
{
    if (chunkBytes < 16) c.fail(std::string(what) + ": blosc chunk of " + std::to_string(chunkBytes) + " bytes is shorter than its 16-byte header");
    uint32_t nbytes, cbytes;
    std::memcpy(&nbytes, chunk + 4, 4);
    std::memcpy(&cbytes, chunk + 12, 4);
    if (cbytes > chunkBytes || cbytes < 16)
        c.fail(std::string(what) + ": blosc header claims " + std::to_string(cbytes) + " compressed bytes in a " + std::to_string(chunkBytes) + "-byte chunk");
    // OpenVDB's bloscCompress pads inputs shorter than 128 bytes (BLOSC_PAD_BYTES) to 128.
    if (nbytes < expectedBytes || nbytes > std::max<uint64_t>(expectedBytes, 128))
        c.fail(std::string(what) + ": blosc header claims " + std::to_string(nbytes) + " bytes, expected " + std::to_string(expectedBytes));
}

class VdbWalker {
public:
    VdbWalker(const uint8_t* data, size_t size) : mData(data), mSize(size), mCur(data, size) {}

    uint32_t fileVersion = 0, libMajor = 0, libMinor = 0;
    bool hasOffsets = true;
    std::vector<WalkedGrid> grids;
    // Filled by walkFloatTree():
    uint64_t upperNodes = 0, lowerNodes = 0, leafNodes = 0, rootTiles = 0;
    bool haveNodeBox = false;
    openvdb::Coord nodeMin, nodeMax;  // union of all node/tile boxes (a superset of the active box)

    void walkFile()
    {
        Cursor& c = mCur;
        // Archive::readHeader
        const int64_t magic = c.read<int64_t>("magic number");
        if (magic != int64_t(openvdb::OPENVDB_MAGIC)) c.fail("not a VDB file (no OpenVDB magic number)");
        fileVersion = c.read<uint32_t>("file version");
        if (fileVersion < kMinFileVersion || fileVersion > kMaxFileVersion)
            c.fail("VDB file format version " + std::to_string(fileVersion) + " is not supported (expected " +
                   std::to_string(kMinFileVersion) + " to " + std::to_string(kMaxFileVersion) + ")");
        libMajor = c.read<uint32_t>("library major version");
        libMinor = c.read<uint32_t>("library minor version");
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
            g.info.type = type;
            g.instanceParent = c.readString("instance parent name");
            g.gridPos = c.read<int64_t>("grid position");
            g.blockPos = c.read<int64_t>("block position");
            g.endPos = c.read<int64_t>("end position");
            ensureInitialized();
            if (!openvdb::GridBase::isRegistered(type)) c.fail("grid '" + g.info.name + "' has unknown type '" + type + "'");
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
                    walkTransform(ic);
                    g.endPos = int64_t(ic.pos());
                } else if (type != kFloatTreeType) {
                    c.fail("grid '" + g.info.name + "' is a " + type + " grid in a file without grid offsets; only float grids can be read from such files");
                } else {
                    walkFloatTree(g, /*stream=*/true);
                }
            }
            // The grid's compression flags and metadata (for its class), bounded by its end.
            Cursor gc(mData, size_t(g.endPos));
            gc.seek(size_t(g.gridPos), "grid position");
            const uint32_t compression = gc.read<uint32_t>("grid compression flags");
            if (compression & ~uint32_t(openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK | openvdb::io::COMPRESS_BLOSC))
                gc.fail("grid '" + g.info.name + "' has unknown compression flags " + std::to_string(compression));
            walkMetaMap(gc, &g);
            if (g.info.gridClass.empty()) g.info.gridClass = "unknown";
            grids.push_back(g);
            c.seek(size_t(g.endPos), "next grid descriptor");
        }
    }

    // MetaMap::readMeta: count, then (name, type, size, value) records.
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
            } else if (type == "__delayedload") {
                walkDelayedLoad(c, value, size);
            } else if (type != "string") {
                ensureInitialized();
                if (openvdb::Metadata::isRegisteredType(type))
                    c.fail("metadata '" + name + "' has type '" + type + "', which this reader cannot check");
                // Unregistered types are read by OpenVDB as opaque bytes of the stored size.
            }
            if (grid) {
                if (name == "class" && type == "string") grid->info.gridClass = std::string(reinterpret_cast<const char*>(value), size);
                if (name == "is_saved_as_half_float") {
                    if (type != "bool") c.fail("metadata 'is_saved_as_half_float' has type '" + type + "', expected bool");
                    grid->readAsHalf = value[0] == 1;
                }
                if ((name == "file_bbox_min" || name == "file_bbox_max") && type == "vec3i") {
                    openvdb::Vec3i v;
                    std::memcpy(v.asPointer(), value, 12);
                    (name == "file_bbox_min" ? grid->claimedMin : grid->claimedMax) = v;
                    grid->hasClaimedBBox = true;
                }
            }
            c.skip(size, "metadata value");
        }
    }

    // DelayedLoadMetadata::readValue: count, mask chunk, compressed-size chunk. OpenVDB sizes
    // its vectors from `count` and from the blosc headers, so both are checked.
    void walkDelayedLoad(const Cursor& outer, const uint8_t* value, uint32_t size)
    {
        if (size == 0) return;
        Cursor c(value, size);
        try {
            const uint32_t count = c.read<uint32_t>("delayed-load count");
            // One mask byte and one 8-byte size per leaf; a file cannot hold more leaves than
            // it has 64-byte leaf masks.
            if (uint64_t(count) * 64 > mSize) c.fail("delayed-load table claims " + std::to_string(count) + " leaves");
            uint32_t bytes = c.read<uint32_t>("delayed-load mask size");
            if (bytes > 0) {
                c.need(bytes, "delayed-load mask");
                checkBloscHeader(c, c.here(), bytes, uint64_t(count) * 1, "delayed-load mask");
                c.skip(bytes, "delayed-load mask");
            } else {
                c.skip(uint64_t(count), "delayed-load mask");
            }
            // OpenVDB always reads this third field (0xffffffff: no sizes stored).
            bytes = c.read<uint32_t>("delayed-load sizes size");
            if (bytes != 0xffffffffu) {
                if (bytes > 0) {
                    c.need(bytes, "delayed-load sizes");
                    checkBloscHeader(c, c.here(), bytes, uint64_t(count) * 8, "delayed-load sizes");
                    c.skip(bytes, "delayed-load sizes");
                } else {
                    c.skip(uint64_t(count) * 8, "delayed-load sizes");
                }
            }
        } catch (const WalkError& e) {
            outer.fail("metadata 'file_delayed_load': " + e.message);
        }
    }

    // Transform::read: a map type name, then the map's fixed-size fields. Once the name's
    // length is known to fit, OpenVDB's own parser (no allocation) reads it in place.
    void walkTransform(Cursor& c)
    {
        const size_t start = c.pos();
        Cursor probe = c;
        const std::string mapType = probe.readString("transform type");
        ensureInitialized();
        if (!openvdb::math::MapRegistry::isRegistered(mapType)) c.fail("unknown transform type '" + mapType + "'");
        MemoryBuf buf(reinterpret_cast<const char*>(mData) + start, c.end() - start);
        std::istream is(&buf);
        openvdb::io::setVersion(is, openvdb::VersionId(libMajor, libMinor), fileVersion);
        openvdb::math::Transform xform;
        try {
            xform.read(is);
        } catch (const std::exception& e) {
            c.fail(std::string("unreadable transform: ") + e.what());
        }
        if (!is.good()) c.fail("truncated transform");
        c.skip(uint64_t(is.tellg()), "transform");
    }

    // Validate a float grid's transform, topology and buffers. In a stream (no offsets) the
    // walk also finds where the grid's buffers start and where it ends.
    void walkFloatTree(WalkedGrid& g, bool stream)
    {
        Cursor c(mData, stream ? mSize : size_t(g.endPos));
        c.seek(size_t(g.gridPos), "grid position");
        mCompression = c.read<uint32_t>("grid compression flags");
        walkMetaMap(c, &g);
        const bool half = g.readAsHalf;
        walkTransform(c);
        // Tree::readTopology: buffer count, then RootNode::readTopology.
        c.read<int32_t>("tree buffer count");
        c.read<float>("background value");
        const uint32_t numTiles = c.read<uint32_t>("root tile count");
        const uint32_t numChildren = c.read<uint32_t>("root child count");
        if (uint64_t(numTiles) * 17 > c.remaining()) c.fail("root tile count " + std::to_string(numTiles) + " does not fit in the file");
        if (uint64_t(numChildren) * (12 + 8192) > c.remaining())
            c.fail("root child count " + std::to_string(numChildren) + " does not fit in the file");
        rootTiles = numTiles;
        std::set<openvdb::Coord> keys;
        auto rootKey = [&](const char* what) {
            int32_t v[3];
            for (int i = 0; i < 3; ++i) v[i] = c.read<int32_t>(what);
            const openvdb::Coord key(v[0], v[1], v[2]);
            for (int i = 0; i < 3; ++i) {
                if ((v[i] & ((1 << kLog2Root) - 1)) != 0) c.fail(std::string(what) + " is not aligned to a root tile");
                if (std::abs(int64_t(v[i])) > kMaxIndexCoord)
                    c.fail(std::string(what) + " lies at index " + std::to_string(v[i]) + ", beyond ±" + std::to_string(kMaxIndexCoord));
            }
            // RootNode keeps one entry per key; a duplicate would leak the first child.
            if (!keys.insert(key).second) c.fail(std::string("duplicate ") + what);
            growNodeBox(key, (1 << kLog2Root) - 1);
            return key;
        };
        for (uint32_t i = 0; i < numTiles; ++i) {
            rootKey("root tile origin");
            c.read<float>("root tile value");
            c.readBool("root tile active flag");
        }
        std::vector<openvdb::Coord> children;
        children.reserve(numChildren);
        // Per upper node, the number of leaves of each lower child, in mask order.
        std::vector<std::vector<uint32_t>> leavesPerLower(numChildren);
        for (uint32_t i = 0; i < numChildren; ++i) {
            children.push_back(rootKey("root child origin"));
            ++upperNodes;
            // InternalNode<…,5>::readTopology
            const uint8_t* childMask = c.here();
            c.skip(4096, "upper node child mask");
            const uint8_t* valueMask = c.here();
            c.skip(4096, "upper node value mask");
            walkCompressed(c, 1u << (3 * kLog2Upper), popcount(valueMask, 4096), 4096, half, /*verify=*/true);
            for (uint32_t bit = 0; bit < (1u << (3 * kLog2Upper)); ++bit) {
                if (!(childMask[bit >> 3] & (1u << (bit & 7)))) continue;
                ++lowerNodes;
                const uint8_t* lChildMask = c.here();
                c.skip(512, "lower node child mask");
                const uint8_t* lValueMask = c.here();
                c.skip(512, "lower node value mask");
                walkCompressed(c, 1u << (3 * kLog2Lower), popcount(lValueMask, 512), 512, half, /*verify=*/true);
                const uint32_t leaves = popcount(lChildMask, 512);
                c.skip(uint64_t(leaves) * 64, "leaf value masks");
                leafNodes += leaves;
                leavesPerLower[i].push_back(leaves);
            }
        }
        if (stream) g.blockPos = int64_t(c.pos());
        if (int64_t(c.pos()) != g.blockPos)
            c.fail("topology of grid '" + g.info.name + "' ends at byte " + std::to_string(c.pos()) + ", but its buffers start at " +
                   std::to_string(g.blockPos));
        // RootNode::readBuffers visits children in std::map<Coord> order.
        std::vector<size_t> order(children.size());
        for (size_t i = 0; i < order.size(); ++i) order[i] = i;
        std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return children[a] < children[b]; });
        for (size_t idx : order) {
            for (uint32_t leaves : leavesPerLower[idx]) {
                for (uint32_t l = 0; l < leaves; ++l) {
                    // LeafNode::readBuffers: value mask again, then the values.
                    const uint8_t* mask = c.here();
                    c.skip(64, "leaf value mask");
                    walkCompressed(c, 1u << (3 * kLog2Leaf), popcount(mask, 64), 64, half);
                }
            }
        }
        if (stream) g.endPos = int64_t(c.pos());
    }

    // Approximate bytes OpenVDB will allocate for the tree just walked.
    double treeBytes() const
    {
        const double upper = (1u << 15) * 8.0 + 2 * 4096.0 + 64, lower = (1u << 12) * 8.0 + 2 * 512.0 + 64,
                     leaf = 512 * 4.0 + 64 + 48;
        return upperNodes * upper + lowerNodes * lower + leafNodes * leaf + rootTiles * 64.0;
    }

private:
    static uint32_t popcount(const uint8_t* mask, size_t bytes)
    {
        uint32_t n = 0;
        for (size_t i = 0; i < bytes; ++i) n += uint32_t(__builtin_popcount(mask[i]));
        return n;
    }

    void growNodeBox(const openvdb::Coord& origin, int span)
    {
        const openvdb::Coord hi = origin.offsetBy(span);
        if (!haveNodeBox) {
            nodeMin = origin;
            nodeMax = hi;
            haveNodeBox = true;
        } else {
            nodeMin.minComponent(origin);
            nodeMax.maxComponent(hi);
        }
    }

    // io::readCompressedValues for float values (4 bytes, or 2 when stored as half).
    // `verify`: also decompress the chunk. Internal nodes are read during the topology pass,
    // where OpenVDB leaks the node being read if decompression throws (RootNode and
    // InternalNode::readTopology allocate the child before reading it), so their chunks are
    // decompressed here first; leaf buffers are read into nodes the tree already owns.
    void walkCompressed(Cursor& c, uint32_t destCount, uint32_t activeCount, size_t maskBytes, bool half, bool verify = false)
    {
        using namespace openvdb::io;
        const bool maskCompressed = mCompression & COMPRESS_ACTIVE_MASK;
        const int8_t meta = c.read<int8_t>("value compression flag");
        if (meta == NO_MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_TWO_INACTIVE_VALS)
            c.skip(4, "inactive value");
        if (meta == MASK_AND_TWO_INACTIVE_VALS) c.skip(4, "second inactive value");
        if (meta == MASK_AND_NO_INACTIVE_VALS || meta == MASK_AND_ONE_INACTIVE_VAL || meta == MASK_AND_TWO_INACTIVE_VALS)
            c.skip(maskBytes, "selection mask");
        uint32_t count = destCount;
        if (maskCompressed && meta != NO_MASK_AND_ALL_VALS) count = activeCount;
        if (half && count < 1) return;  // HalfReader reads nothing for an empty array
        const uint64_t numBytes = uint64_t(count) * (half ? 2 : 4);
        if (mCompression & (COMPRESS_BLOSC | COMPRESS_ZIP)) {
            // bloscFromStream / unzipFromStream: a signed 64-bit size; <= 0 means -size raw
            // bytes copied straight into a numBytes buffer, so it must be exactly numBytes.
            const int64_t n = c.read<int64_t>("compressed chunk size");
            if (n <= 0) {
                if (uint64_t(-(n + 1)) + 1 != numBytes && !(n == 0 && numBytes == 0))
                    c.fail("uncompressed chunk of " + std::to_string(uint64_t(-(n + 1)) + 1) + " bytes where " + std::to_string(numBytes) + " are expected");
                c.skip(numBytes, "uncompressed chunk");
            } else {
                c.need(uint64_t(n), "compressed chunk");
                if (mCompression & COMPRESS_BLOSC) checkBloscHeader(c, c.here(), uint64_t(n), numBytes, "value chunk");
                if (verify) {
                    mScratch.resize(size_t(numBytes) + 1);
                    if (mCompression & COMPRESS_BLOSC) {
                        const int got = blosc_decompress_ctx(c.here(), mScratch.data(), size_t(numBytes), 1);
                        if (got < 0 || uint64_t(got) != numBytes)
                            c.fail("blosc chunk does not decompress to " + std::to_string(numBytes) + " bytes (" + std::to_string(got) + ")");
                    } else {
                        uLongf outLen = uLongf(numBytes);
                        const int zr = ::uncompress(reinterpret_cast<Bytef*>(mScratch.data()), &outLen, c.here(), uLong(n));
                        if (zr != Z_OK || uint64_t(outLen) != numBytes)
                            c.fail("zip chunk does not decompress to " + std::to_string(numBytes) + " bytes");
                    }
                }
                c.skip(uint64_t(n), "compressed chunk");
            }
        } else {
            c.skip(numBytes, "values");
        }
    }

    const uint8_t* mData;
    size_t mSize;
    Cursor mCur;
    uint32_t mCompression = 0;
    std::vector<char> mScratch;
};

// File bytes without zero-filling them first (the read overwrites every byte).
struct Bytes {
    std::unique_ptr<uint8_t[]> buf;
    size_t n = 0;
    const uint8_t* data() const { return buf.get(); }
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
    bytes.buf.reset(new uint8_t[bytes.n]);
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throwInput(path + ": cannot open: " + std::strerror(errno));
    size_t got = 0;
    while (got < bytes.size()) {
        const ssize_t n = ::read(fd, bytes.buf.get() + got, bytes.size() - got);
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
        if (usable(g) && g.info.gridClass != "level set") return g;
    if (grids.size() == 1) refuseKind(grids[0]);
    throwInput(path + ": no float fog-volume grid to render" + list);
}

std::string coordText(const openvdb::Coord& c)
{
    return "[" + std::to_string(c.x()) + ", " + std::to_string(c.y()) + ", " + std::to_string(c.z()) + "]";
}

} // namespace

FogGrid makeFogGrid(openvdb::FloatGrid::ConstPtr grid, const std::string& path, std::vector<GridInfo> fileGrids)
{
    ensureInitialized();
    auto data = std::make_shared<FogGridData>();
    data->path = path;
    data->name = grid->getName();
    data->fileGrids = std::move(fileGrids);
    const openvdb::math::Transform& xform = grid->constTransform();
    if (!xform.isLinear())
        throwInput(path + ": grid '" + data->name + "' has a non-linear (" + xform.mapType() + ") transform; only affine transforms are supported");
    // The affine matrix from the map's action on the origin and the unit vectors (linear
    // maps only): MapBase::getAffineMap() throws from a constructor for singular scales.
    const openvdb::Vec3d o = xform.indexToWorld(openvdb::Vec3d(0, 0, 0));
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    for (int r = 0; r < 3; ++r) {
        openvdb::Vec3d e(0, 0, 0);
        e[r] = 1.0;
        const openvdb::Vec3d row = xform.indexToWorld(e) - o;
        for (int col = 0; col < 3; ++col) m(r, col) = row[col];
        m(3, r) = o[r];
    }
    for (int r = 0; r < 4; ++r)
        for (int col = 0; col < 4; ++col)
            if (!std::isfinite(m(r, col))) throwInput(path + ": grid '" + data->name + "' has a non-finite transform");
    // Keep index <-> world well conditioned: voxel sizes in [1e-9, 1e9] world units, no
    // near-degenerate shear, translation within 1e12 (beyond, double precision cannot place
    // a voxel; real grids are nowhere near these bounds).
    double axisProduct = 1.0;
    for (int r = 0; r < 3; ++r) {
        const double len = openvdb::Vec3d(m(r, 0), m(r, 1), m(r, 2)).length();
        if (!(len >= 1e-9 && len <= 1e9))
            throwInput(path + ": grid '" + data->name + "' has a voxel size of " + std::to_string(len) + " along index axis " +
                       std::to_string(r) + ", expected 1e-9 to 1e9 world units");
        axisProduct *= len;
        if (!(std::abs(m(3, r)) <= 1e12)) throwInput(path + ": grid '" + data->name + "' has a translation beyond 1e12 world units");
    }
    const double det = m.getMat3().det();
    if (!(std::abs(det) > 1e-6 * axisProduct))
        throwInput(path + ": grid '" + data->name + "' has a singular or nearly singular transform (index axes almost parallel)");
    data->indexToWorld = m;
    data->worldToIndex = m.inverse();
    data->activeVoxels = grid->activeVoxelCount();
    if (data->activeVoxels > 0) {
        data->indexBBox = grid->evalActiveVoxelBoundingBox();
        const openvdb::Coord dim = data->indexBBox.dim();
        for (int i = 0; i < 3; ++i) {
            const auto lo = int64_t(data->indexBBox.min()[i]), hi = int64_t(data->indexBBox.max()[i]);
            if (hi - lo + 1 > kMaxIndexExtent || std::abs(lo) > kMaxIndexCoord || std::abs(hi) > kMaxIndexCoord)
                throwInput(path + ": grid '" + data->name + "' has an active bounding box of " + std::to_string(dim.x()) + "x" +
                           std::to_string(dim.y()) + "x" + std::to_string(dim.z()) + " voxels from " + coordText(data->indexBBox.min()) +
                           " to " + coordText(data->indexBBox.max()) + ", more than " + std::to_string(kMaxIndexExtent) + " voxels per side");
        }
        float maxV = 0.f;
        for (auto it = grid->cbeginValueOn(); it; ++it) {
            const float v = *it;
            if (std::isfinite(v) && v > maxV) maxV = v;
        }
        data->maxValue = maxV;
        grid->tree().root().evalActiveBoundingBox(data->nodeBox, /*visitVoxels=*/false);
        data->nodeBox.max().offset(1);
        const openvdb::CoordBBox& ib = data->indexBBox;
        for (int c = 0; c < 8; ++c) {
            const openvdb::Vec3d corner((c & 1) ? ib.max().x() + 1.0 : ib.min().x() - 1.0, (c & 2) ? ib.max().y() + 1.0 : ib.min().y() - 1.0,
                                        (c & 4) ? ib.max().z() + 1.0 : ib.min().z() - 1.0);
            const openvdb::Vec3d w = m.transform(corner);
            data->worldBBox.expand(Vec3{w.x(), w.y(), w.z()});
        }
    }
    data->grid = grid;
    return FogGrid(std::move(data));
}

namespace {

struct Walked {
    std::vector<WalkedGrid> grids;
    std::vector<GridInfo> infos;
};

Walked walkFile(const std::string& path, const Bytes& bytes, VdbWalker& walker)
{
    try {
        walker.walkFile();
    } catch (const WalkError& e) {
        throwInput(path + ": not a valid VDB file: " + e.message);
    }
    Walked w;
    w.grids = walker.grids;
    for (const auto& g : w.grids) w.infos.push_back(g.info);
    (void)bytes;
    return w;
}

} // namespace

std::vector<GridInfo> listGrids(const std::string& path)
{
    const Bytes bytes = readAllBytes(path);
    VdbWalker walker(bytes.data(), bytes.size());
    return walkFile(path, bytes, walker).infos;
}

FogGrid loadFogGrid(const std::string& path, const std::string& gridName)
{
    ensureInitialized();
    const Bytes bytes = readAllBytes(path);
    VdbWalker walker(bytes.data(), bytes.size());
    const Walked w = walkFile(path, bytes, walker);
    const std::string list = "; the file has " + describeGrids(w.infos);
    const WalkedGrid& chosen = chooseGrid(path, w.grids, w.infos, gridName);
    if (!chosen.instanceParent.empty())
        throwInput(path + ": grid '" + chosen.info.name + "' is an instance of '" + baseName(chosen.instanceParent) +
                   "'; instanced grids are not supported" + list);
    if (chosen.hasClaimedBBox) {
        for (int i = 0; i < 3; ++i) {
            const int64_t lo = chosen.claimedMin[i], hi = chosen.claimedMax[i];
            if (std::abs(lo) > kMaxIndexCoord || std::abs(hi) > kMaxIndexCoord || hi - lo + 1 > kMaxIndexExtent)
                throwInput(path + ": grid '" + chosen.info.name + "' claims a bounding box from [" + std::to_string(chosen.claimedMin[0]) + ", " +
                           std::to_string(chosen.claimedMin[1]) + ", " + std::to_string(chosen.claimedMin[2]) + "] to [" +
                           std::to_string(chosen.claimedMax[0]) + ", " + std::to_string(chosen.claimedMax[1]) + ", " +
                           std::to_string(chosen.claimedMax[2]) + "], more than " + std::to_string(kMaxIndexExtent) + " voxels per side");
        }
    }
    try {
        // In a stream every grid was walked whole already.
        if (walker.hasOffsets) {
            WalkedGrid g = chosen;
            walker.walkFloatTree(g, /*stream=*/false);
        }
    } catch (const WalkError& e) {
        throwInput(path + ": grid '" + chosen.info.name + "' is corrupt: " + e.message + list);
    }
    const uint64_t mem = physicalMemoryBytes();
    const double need = walker.treeBytes();
    if (mem && need > double(mem) / 2)
        throwLimit(path + ": grid '" + chosen.info.name + "' needs about " + formatBytes(need) + " in memory (" +
                   formatCount(double(walker.leafNodes)) + " leaves), more than half of this machine's " + formatBytes(double(mem)));

    openvdb::FloatGrid::Ptr grid;
    try {
        openvdb::GridBase::Ptr base;
        if (walker.hasOffsets) {
            openvdb::io::File file(path);
            file.open(/*delayLoad=*/false);
            base = file.readGrid(chosen.uniqueName);
            file.close();
        } else {
            // Read the validated bytes in place: io::Stream reads every grid in order.
            MemoryBuf buf(reinterpret_cast<const char*>(bytes.data()), bytes.size());
            std::istream is(&buf);
            openvdb::io::Stream stream(is, /*delayLoad=*/false);
            const openvdb::GridPtrVecPtr all = stream.getGrids();
            const size_t index = size_t(&chosen - w.grids.data());
            if (all && index < all->size()) base = (*all)[index];
        }
        grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
    } catch (const std::bad_alloc&) {
        throwLimit(path + ": out of memory while reading grid '" + chosen.info.name + "'");
    } catch (const std::exception& e) {
        throwInput(path + ": cannot read grid '" + chosen.info.name + "': " + e.what() + list);
    }
    if (!grid) throwInput(path + ": grid '" + chosen.info.name + "' is not a float grid" + list);
    return makeFogGrid(grid, path, w.infos);
}

} // namespace cloudbake::render
