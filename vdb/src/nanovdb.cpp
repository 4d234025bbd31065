// vdb/nanovdb.cpp — NanoVDB files into a FogTree (see nanovdb.h).
#include "nanovdb.h"

#include "topology.h"
#include "values.h"

#include "cloudbake/vdb/page_buffer.h"

// Only the data layout is used: IO.h's readers (and its zlib/blosc calls, enabled by
// NANOVDB_USE_ZIP / NANOVDB_USE_BLOSC, left undefined here) are not.
#include <nanovdb/NanoVDB.h>
#include <nanovdb/util/IO.h>

#include <blosc.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

namespace cloudbake::vdb {

namespace {

static_assert(sizeof(nanovdb::io::Header) == 16 && sizeof(nanovdb::io::MetaData) == 176, "NanoVDB file layout");
static_assert(NANOVDB_MAJOR_VERSION_NUMBER == 32, "this reader follows the NanoVDB 32.x ABI (Debian's libnanovdb-dev 10.0)");

constexpr uint64_t kMaxBloscChunk = nanovdb::io::Internal::MAX_SIZE;  // IO.h's blosc chunk: 1 GiB
// zlib's deflate cannot shrink data more than about 1032:1; blosc (lz4) about 255:1.
constexpr uint64_t kMaxCompressionRatio = 1100;

std::string versionText(const nanovdb::Version& v)
{
    return std::to_string(v.getMajor()) + "." + std::to_string(v.getMinor()) + "." + std::to_string(v.getPatch());
}

std::string gridTypeName(uint32_t t)
{
    if (t >= uint32_t(nanovdb::GridType::End)) return "unknown type " + std::to_string(t);
    return nanovdb::toStr(nanovdb::GridType(t));
}

// Named as OpenVDB names them (GridBase::gridClassToString), so both formats read alike.
std::string gridClassName(uint32_t c)
{
    switch (nanovdb::GridClass(c)) {
    case nanovdb::GridClass::Unknown: return "unknown";
    case nanovdb::GridClass::LevelSet: return "level set";
    case nanovdb::GridClass::FogVolume: return "fog volume";
    case nanovdb::GridClass::Staggered: return "staggered";
    case nanovdb::GridClass::PointIndex: return "point index";
    case nanovdb::GridClass::PointData: return "point data";
    case nanovdb::GridClass::Topology: return "topology";
    case nanovdb::GridClass::VoxelVolume: return "voxel volume";
    case nanovdb::GridClass::IndexGrid: return "index grid";
    default: return "unknown class " + std::to_string(c);
    }
}

bool renderableType(uint32_t t) { return t == uint32_t(nanovdb::GridType::Float) || t == uint32_t(nanovdb::GridType::Fp16); }

// One grid's data after its segment's metadata: walk the codec's framing.
void skipGridData(ByteCursor& c, uint16_t codec, uint64_t gridSize, const std::string& name)
{
    switch (nanovdb::io::Codec(codec)) {
    case nanovdb::io::Codec::NONE: c.skip(gridSize, "grid buffer"); return;
    case nanovdb::io::Codec::ZIP: {
        const uint64_t n = c.read<uint64_t>("zip chunk size");
        c.need(n, "zip chunk");
        if (gridSize / kMaxCompressionRatio > n)
            c.fail("grid '" + name + "' claims " + std::to_string(gridSize) + " bytes from a " + std::to_string(n) + "-byte zip chunk");
        c.skip(n, "zip chunk");
        return;
    }
    case nanovdb::io::Codec::BLOSC: {
        uint64_t residual = gridSize;
        do {
            const uint64_t n = c.read<uint64_t>("blosc chunk size");
            c.need(n, "blosc chunk");
            const uint64_t chunk = std::min(residual, kMaxBloscChunk);
            if (chunk / kMaxCompressionRatio > n || n < kBloscHeaderBytes)
                c.fail("grid '" + name + "' has a " + std::to_string(n) + "-byte blosc chunk for " + std::to_string(chunk) + " bytes");
            c.skip(n, "blosc chunk");
            residual -= chunk;
        } while (residual > 0);
        return;
    }
    default: c.fail("unknown NanoVDB codec " + std::to_string(codec));
    }
}

// The grid's buffer, decompressed into page-aligned memory (NanoVDB needs 32-byte alignment).
PageBuffer gridBuffer(const uint8_t* data, const NanoGridRecord& g)
{
    ByteCursor c(data, g.dataEnd);
    c.seek(g.dataBegin, "grid data");
    PageBuffer buf(size_t(std::max<uint64_t>(g.gridSize, 64)));
    uint8_t* out = static_cast<uint8_t*>(buf.data());
    switch (nanovdb::io::Codec(g.codec)) {
    case nanovdb::io::Codec::NONE:
        c.need(g.gridSize, "grid buffer");
        std::memcpy(out, c.here(), size_t(g.gridSize));
        break;
    case nanovdb::io::Codec::ZIP: {
        const uint64_t n = c.read<uint64_t>("zip chunk size");
        c.need(n, "zip chunk");
        uLongf outLen = uLongf(g.gridSize);
        const int zr = ::uncompress(reinterpret_cast<Bytef*>(out), &outLen, c.here(), uLong(n));
        if (zr != Z_OK || uint64_t(outLen) != g.gridSize)
            c.fail("zip chunk does not decompress to the grid's " + std::to_string(g.gridSize) + " bytes");
        break;
    }
    case nanovdb::io::Codec::BLOSC: {
        uint64_t residual = g.gridSize;
        do {
            const uint64_t n = c.read<uint64_t>("blosc chunk size");
            c.need(n, "blosc chunk");
            const uint64_t chunk = std::min(residual, kMaxBloscChunk);
            // blosc trusts its header's sizes: check them against the chunk first.
            if (n < kBloscHeaderBytes) c.fail("blosc chunk shorter than its header");
            uint32_t nbytes, cbytes;
            std::memcpy(&nbytes, c.here() + kBloscNbytesOffset, sizeof nbytes);
            std::memcpy(&cbytes, c.here() + kBloscCbytesOffset, sizeof cbytes);
            if (cbytes > n || cbytes < kBloscHeaderBytes || nbytes != chunk)
                c.fail("blosc header claims " + std::to_string(nbytes) + " bytes from " + std::to_string(cbytes) + " in a " +
                       std::to_string(n) + "-byte chunk, expected " + std::to_string(chunk));
            const int got = blosc_decompress_ctx(c.here(), out, size_t(chunk), 1);
            if (got < 0 || uint64_t(got) != chunk) c.fail("blosc chunk does not decompress to " + std::to_string(chunk) + " bytes");
            c.skip(n, "blosc chunk");
            out += chunk;
            residual -= chunk;
        } while (residual > 0);
        break;
    }
    default: c.fail("unknown NanoVDB codec " + std::to_string(g.codec));
    }
    return buf;
}

// A NanoVDB mask as 64-bit words, bit n in word n >> 6 (OpenVDB's layout, and the FogTree's).
template <uint32_t Log2Dim>
void maskWords(const nanovdb::Mask<Log2Dim>& mask, uint64_t* out)
{
    static_assert(sizeof(mask) == ((1u << (3 * Log2Dim)) / 64) * 8, "a mask is its words");
    std::memcpy(out, &mask, sizeof(mask));
}

// A node array of one level (TreeData::mNodeOffset/mNodeCount), in the buffer [0, size).
struct NodeArray {
    uint64_t begin = 0, count = 0, stride = 0;
    std::vector<uint8_t> seen;
    // The index of the node at byte `pos`, which must start a node of this array that no
    // other parent referenced.
    uint32_t indexOf(ByteCursor& c, int64_t pos, const char* what)
    {
        if (pos < int64_t(begin) || uint64_t(pos) >= begin + count * stride || (uint64_t(pos) - begin) % stride != 0)
            c.fail(std::string(what) + " points to byte " + std::to_string(pos) + ", not to a node of its level");
        const uint64_t i = (uint64_t(pos) - begin) / stride;
        if (seen[i]) c.fail(std::string(what) + " is referenced twice");
        seen[i] = 1;
        return uint32_t(i);
    }
};

template <class BuildT>
void buildTree(const uint8_t* buf, uint64_t size, FogGridData& out)
{
    using TreeT = nanovdb::NanoTree<BuildT>;
    using RootT = nanovdb::NanoRoot<BuildT>;
    using UpperT = nanovdb::NanoUpper<BuildT>;
    using LowerT = nanovdb::NanoLower<BuildT>;
    using LeafT = nanovdb::NanoLeaf<BuildT>;
    using RootData = typename RootT::DataType;
    using Tile = typename RootData::Tile;
    static_assert(UpperT::LOG2DIM == UpperLevel::kLog2Dim && LowerT::LOG2DIM == LowerLevel::kLog2Dim &&
                      LeafT::LOG2DIM == LeafLevel::kLog2Dim,
                  "NanoVDB's 5-4-3 tree is the FogTree's");
    ByteCursor c(buf, size_t(size));
    const uint64_t treePos = sizeof(nanovdb::GridData);
    c.need(treePos + sizeof(nanovdb::TreeData<3>), "grid and tree header");
    const auto* tree = reinterpret_cast<const nanovdb::TreeData<3>*>(buf + treePos);
    static_assert(sizeof(typename TreeT::DataType) == sizeof(nanovdb::TreeData<3>), "tree layout");
    // The three node arrays.
    NodeArray arrays[3];
    const uint64_t strides[3] = {sizeof(LeafT), sizeof(LowerT), sizeof(UpperT)};
    for (int level = 0; level < 3; ++level) {
        NodeArray& a = arrays[level];
        a.count = tree->mNodeCount[level];
        a.stride = strides[level];
        a.begin = treePos + tree->mNodeOffset[level];
        if (a.count && (tree->mNodeOffset[level] > size || a.begin > size || a.count > (size - a.begin) / a.stride))
            c.fail("node array of level " + std::to_string(level) + " (" + std::to_string(a.count) + " nodes at byte " +
                   std::to_string(a.begin) + ") does not fit in the " + std::to_string(size) + "-byte grid");
        if (a.begin % NANOVDB_DATA_ALIGNMENT) c.fail("node array of level " + std::to_string(level) + " is misaligned");
        a.seen.assign(size_t(a.count), 0);
    }
    // The root and its tiles.
    if (tree->mNodeOffset[3] > size) c.fail("root node lies past the grid's end");
    const uint64_t rootPos = treePos + tree->mNodeOffset[3];
    if (rootPos % NANOVDB_DATA_ALIGNMENT) c.fail("root node is misaligned");
    c.seek(size_t(std::min<uint64_t>(rootPos, size)), "root node");
    c.need(sizeof(RootData), "root node");
    const auto* root = reinterpret_cast<const RootData*>(buf + rootPos);
    if (uint64_t(root->mTableSize) * sizeof(Tile) > size - rootPos - sizeof(RootData))
        c.fail("root tile count " + std::to_string(root->mTableSize) + " does not fit in the grid");

    FogTree& t = out.tree;
    t.allocate(size_t(arrays[2].count), size_t(arrays[1].count), size_t(arrays[0].count));
    t.upperCount = size_t(arrays[2].count);
    t.lowerCount = size_t(arrays[1].count);
    t.leafCount = size_t(arrays[0].count);
    t.background = float(root->mBackground);

    std::vector<LeafChunk> origins(size_t(arrays[0].count));  // each leaf's origin, for summarizeTree
    std::vector<FogTree::RootEntry> entries;
    entries.reserve(root->mTableSize);
    for (uint32_t n = 0; n < root->mTableSize; ++n) {
        const Tile* tile = root->tile(n);
        const nanovdb::Coord o = tile->origin();
        FogTree::RootEntry e;
        e.x = o[0];
        e.y = o[1];
        e.z = o[2];
        for (int i = 0; i < 3; ++i) {
            if (UpperLevel::originOf(o[i]) != o[i]) c.fail("root tile origin is not aligned to a root tile");
            if (std::abs(int64_t(o[i])) > kMaxIndexCoord)
                c.fail("root tile lies at index " + std::to_string(o[i]) + ", beyond ±" + std::to_string(kMaxIndexCoord));
        }
        if (!tile->isChild()) {
            e.value = float(tile->value);
            e.active = tile->state != 0;
            entries.push_back(e);
            continue;
        }
        const int64_t off = tile->child;
        if (off < 0 || uint64_t(off) > size) c.fail("root child offset out of the grid");
        e.upper = int32_t(arrays[2].indexOf(c, int64_t(rootPos) + off, "a root child"));
        entries.push_back(e);
        const auto* up = reinterpret_cast<const typename UpperT::DataType*>(buf + arrays[2].begin + uint64_t(e.upper) * arrays[2].stride);
        FogTree::Upper& fu = t.uppers[size_t(e.upper)];
        const uint64_t upPos = arrays[2].begin + uint64_t(e.upper) * arrays[2].stride;
        uint64_t upChild[UpperLevel::kMaskWords], upValue[UpperLevel::kMaskWords];
        maskWords(up->mChildMask, upChild);
        maskWords(up->mValueMask, upValue);
        for (uint32_t w = 0; w < UpperLevel::kMaskWords; ++w) fu.tileActive[w] = upValue[w] & ~upChild[w];
        const int32_t upOrigin[3] = {e.x, e.y, e.z};
        for (uint32_t b = 0; b < UpperLevel::kCount; ++b) {
            fu.child[b] = -1;
            if (!FogTree::bit(upChild, b)) {
                fu.tile[b] = float(up->mTable[b].value);
                continue;
            }
            fu.tile[b] = 0.f;
            const int64_t lowOff = up->mTable[b].child;
            if (lowOff < -int64_t(size) || lowOff > int64_t(size)) c.fail("upper node child offset out of the grid");
            const uint32_t li = arrays[1].indexOf(c, int64_t(upPos) + lowOff, "an upper node's child");
            fu.child[b] = int32_t(li);
            const uint64_t lowPos = arrays[1].begin + uint64_t(li) * arrays[1].stride;
            const auto* low = reinterpret_cast<const typename LowerT::DataType*>(buf + lowPos);
            FogTree::Lower& fl = t.lowers[li];
            uint64_t lowChild[LowerLevel::kMaskWords], lowValue[LowerLevel::kMaskWords];
            maskWords(low->mChildMask, lowChild);
            maskWords(low->mValueMask, lowValue);
            int32_t lowOrigin[3];
            UpperLevel::coordOf(upOrigin, b, lowOrigin);
            for (uint32_t lb = 0; lb < LowerLevel::kCount; ++lb) {
                fl.child[lb] = -1;
                if (!FogTree::bit(lowChild, lb)) {
                    fl.tile[lb] = float(low->mTable[lb].value);
                    continue;
                }
                fl.tile[lb] = 0.f;
                const int64_t leafOff = low->mTable[lb].child;
                if (leafOff < -int64_t(size) || leafOff > int64_t(size)) c.fail("lower node child offset out of the grid");
                const uint32_t fi = arrays[0].indexOf(c, int64_t(lowPos) + leafOff, "a lower node's child");
                fl.child[lb] = int32_t(fi);
                LowerLevel::coordOf(lowOrigin, lb, origins[fi].origin);
            }
            setLowerMasks(fl, lowChild, lowValue);
        }
    }
    for (size_t i = 0; i < arrays[0].seen.size(); ++i)
        if (!arrays[0].seen[i]) c.fail("leaf " + std::to_string(i) + " is not in the tree");
    for (size_t i = 0; i < arrays[1].seen.size(); ++i)
        if (!arrays[1].seen[i]) c.fail("lower node " + std::to_string(i) + " is not in the tree");
    for (size_t i = 0; i < arrays[2].seen.size(); ++i)
        if (!arrays[2].seen[i]) c.fail("upper node " + std::to_string(i) + " is not in the tree");
    // Root entries in (x, y, z) order, unique.
    std::sort(entries.begin(), entries.end(), [](const FogTree::RootEntry& p, const FogTree::RootEntry& q) {
        return p.x != q.x ? p.x < q.x : p.y != q.y ? p.y < q.y : p.z < q.z;
    });
    for (size_t i = 1; i < entries.size(); ++i)
        if (entries[i].x == entries[i - 1].x && entries[i].y == entries[i - 1].y && entries[i].z == entries[i - 1].z)
            c.fail("duplicate root tile origin");
    t.root = std::move(entries);
    // Leaves: every stored value (active or not, as getValue() returns them) and the mask.
    for (size_t i = 0; i < t.leafCount; ++i) {
        const auto* leaf = reinterpret_cast<const LeafT*>(buf + arrays[0].begin + i * arrays[0].stride);
        FogTree::Leaf& fl = t.leaves[i];
        maskWords(leaf->valueMask(), fl.valueMask);
        for (uint32_t v = 0; v < LeafLevel::kCount; ++v) fl.values[v] = float(leaf->getValue(v));
    }
    out.leavesDecoded = origins.size();
    summarizeTree(origins, out);
}

} // namespace

bool isNanoVdb(const uint8_t* data, size_t size)
{
    uint64_t magic = 0;
    if (size < sizeof magic) return false;
    std::memcpy(&magic, data, sizeof magic);
    return magic == NANOVDB_MAGIC_NUMBER;
}

NanoArchive readNanoArchive(const uint8_t* data, size_t size)
{
    NanoArchive a;
    ByteCursor c(data, size);
    while (c.remaining() > 0) {
        nanovdb::io::Header h;
        c.need(sizeof h, "NanoVDB segment header");
        std::memcpy(&h, c.here(), sizeof h);
        c.skip(sizeof h, "NanoVDB segment header");
        if (h.magic != NANOVDB_MAGIC_NUMBER) c.fail("no NanoVDB magic number at the start of a segment");
        if (a.version.empty()) a.version = versionText(h.version);
        if (h.version.getMajor() != NANOVDB_MAJOR_VERSION_NUMBER)
            c.fail("NanoVDB version " + versionText(h.version) + " is not supported (this reader decodes " +
                   std::to_string(NANOVDB_MAJOR_VERSION_NUMBER) + ".x, NanoVDB of OpenVDB 9 and 10)");
        if (uint16_t(h.codec) >= uint16_t(nanovdb::io::Codec::END)) c.fail("unknown NanoVDB codec " + std::to_string(uint16_t(h.codec)));
        if (h.gridCount == 0) c.fail("a NanoVDB segment without grids");
        const size_t first = a.grids.size();
        for (uint16_t i = 0; i < h.gridCount; ++i) {
            nanovdb::io::MetaData m;
            c.need(sizeof m, "NanoVDB grid metadata");
            std::memcpy(&m, c.here(), sizeof m);
            c.skip(sizeof m, "NanoVDB grid metadata");
            if (m.nameSize == 0) c.fail("grid name of 0 bytes (NanoVDB counts its terminating NUL)");
            c.need(m.nameSize, "grid name");
            const char* name = reinterpret_cast<const char*>(c.here());
            NanoGridRecord g;
            g.info.name.assign(name, strnlen(name, m.nameSize));
            c.skip(m.nameSize, "grid name");
            g.info.nanovdb = true;
            g.gridType = uint32_t(m.gridType);
            g.info.type = gridTypeName(g.gridType);
            g.info.gridClass = gridClassName(uint32_t(m.gridClass));
            g.info.floatValues = renderableType(g.gridType);
            g.info.half = g.gridType == uint32_t(nanovdb::GridType::Fp16);
            g.info.voxelSize = {m.voxelSize[0], m.voxelSize[1], m.voxelSize[2]};
            g.info.hasVoxelSize = isFinite(g.info.voxelSize);
            g.info.hasBox = m.indexBBox[0][0] <= m.indexBBox[1][0] && m.indexBBox[0][1] <= m.indexBBox[1][1] &&
                            m.indexBBox[0][2] <= m.indexBBox[1][2];
            for (int k = 0; k < 3; ++k) {
                g.info.boxMin[k] = m.indexBBox[0][k];
                g.info.boxMax[k] = m.indexBBox[1][k];
            }
            g.info.hasVoxelCount = true;
            g.info.voxelCount = m.voxelCount;
            g.codec = uint16_t(h.codec);
            g.gridSize = m.gridSize;
            if (g.gridSize < sizeof(nanovdb::GridData) + sizeof(nanovdb::TreeData<3>))
                c.fail("grid '" + g.info.name + "' claims a buffer of " + std::to_string(g.gridSize) + " bytes, less than its header");
            if (g.codec == uint16_t(nanovdb::io::Codec::NONE) && m.fileSize != m.gridSize)
                c.fail("grid '" + g.info.name + "' has " + std::to_string(m.fileSize) + " bytes on disk for a " +
                       std::to_string(m.gridSize) + "-byte uncompressed buffer");
            g.dataEnd = size_t(m.fileSize);  // a size until the data is walked below
            a.grids.push_back(g);
        }
        for (size_t i = first; i < a.grids.size(); ++i) {
            NanoGridRecord& g = a.grids[i];
            const uint64_t fileSize = g.dataEnd;
            g.dataBegin = c.pos();
            skipGridData(c, g.codec, g.gridSize, g.info.name);
            g.dataEnd = c.pos();
            if (g.dataEnd - g.dataBegin != fileSize)
                c.fail("grid '" + g.info.name + "' takes " + std::to_string(g.dataEnd - g.dataBegin) + " bytes, its metadata says " +
                       std::to_string(fileSize));
        }
    }
    if (a.grids.empty()) c.fail("no NanoVDB segment");
    return a;
}

double nanoGridBytes(const NanoGridRecord& g)
{
    // The buffer, plus a FogTree at most ~2.1x the smallest node sizes (an Fp16 leaf).
    return double(g.gridSize) * 3.2;
}

void decodeNanoGrid(const uint8_t* data, const NanoGridRecord& g, FogGridData& out)
{
    const PageBuffer buffer = gridBuffer(data, g);
    const uint8_t* buf = static_cast<const uint8_t*>(buffer.data());
    const uint64_t size = g.gridSize;
    ByteCursor c(buf, size_t(size));
    const auto* grid = reinterpret_cast<const nanovdb::GridData*>(buf);
    if (grid->mMagic != NANOVDB_MAGIC_NUMBER) c.fail("grid '" + g.info.name + "' has no NanoVDB magic number in its buffer");
    if (grid->mVersion.getMajor() != NANOVDB_MAJOR_VERSION_NUMBER)
        c.fail("grid '" + g.info.name + "' is NanoVDB " + versionText(grid->mVersion) + ", this reader decodes " +
               std::to_string(NANOVDB_MAJOR_VERSION_NUMBER) + ".x");
    if (uint32_t(grid->mGridType) != g.gridType)
        c.fail("grid '" + g.info.name + "' is " + gridTypeName(uint32_t(grid->mGridType)) + " in its buffer but " +
               gridTypeName(g.gridType) + " in the file's metadata");
    if (grid->mGridSize != size || grid->mGridCount == 0 || grid->mGridIndex >= grid->mGridCount)
        c.fail("grid '" + g.info.name + "' has an inconsistent buffer header (size " + std::to_string(grid->mGridSize) + " of " +
               std::to_string(size) + ")");
    // NanoVDB's map, world_i = Σ_j mMatD[3i + j]·index_j + mVecD[i], as the renderer's
    // row-vector Affine (the transpose OpenVDB's Mat4 has; Map::set transposes it back).
    Affine m;
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) m.m[j][i] = grid->mMap.mMatD[3 * i + j];
        m.m[3][i] = grid->mMap.mVecD[i];
    }
    out.indexToWorld = m;
    if (grid->mMap.mTaperD != 1.0 && grid->mMap.mTaperD != 0.0)
        c.fail("grid '" + g.info.name + "' has a tapered (frustum) map; only affine transforms are supported");
    // Blind data named cloudbake_version: a grid cloudbake wrote (bake/src/vdb_io.cpp).
    if (grid->mBlindMetadataCount > 0) {
        const int64_t off = grid->mBlindMetadataOffset;
        const uint64_t count = grid->mBlindMetadataCount;
        if (off < 0 || uint64_t(off) > size || off % 8 || count > (size - uint64_t(off)) / sizeof(nanovdb::GridBlindMetaData))
            c.fail("grid '" + g.info.name + "' has blind metadata out of its buffer");
        for (uint64_t i = 0; i < count; ++i) {
            const uint64_t pos = uint64_t(off) + i * sizeof(nanovdb::GridBlindMetaData);
            nanovdb::GridBlindMetaData bm;
            std::memcpy(&bm, buf + pos, sizeof bm);
            if (strnlen(bm.mName, sizeof bm.mName) == sizeof bm.mName || std::strcmp(bm.mName, "cloudbake_version") != 0) continue;
            const int64_t at = int64_t(pos) + bm.mByteOffset;
            if (bm.mByteOffset < 0 || at < 0 || uint64_t(at) > size || bm.mElementCount > size - uint64_t(at))
                c.fail("grid '" + g.info.name + "' has blind data out of its buffer");
            const char* s = reinterpret_cast<const char*>(buf + at);
            out.info.cloudbakeVersion.assign(s, strnlen(s, size_t(bm.mElementCount)));
        }
    }
    if (g.gridType == uint32_t(nanovdb::GridType::Float))
        buildTree<float>(buf, size, out);
    else if (g.gridType == uint32_t(nanovdb::GridType::Fp16))
        buildTree<nanovdb::Fp16>(buf, size, out);
    else
        c.fail("grid '" + g.info.name + "' is a " + gridTypeName(g.gridType) + " grid, not float or Fp16");
}

} // namespace cloudbake::vdb
