// vdb/topology.cpp — count, plan and decode a float grid's tree (see topology.h).
#include "topology.h"

#include "transform.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>

namespace cloudbake::vdb {

namespace {

// Bytes a root child takes at least: its origin, then the upper node's child and value masks.
constexpr size_t kMinRootChildBytes = kCoordBytes + 2 * UpperLevel::kMaskWords * kMaskWordBytes;
constexpr size_t kLeafMaskBytes = LeafLevel::kMaskWords * kMaskWordBytes;
constexpr size_t kLeavesPerTask = 64;  // grain of the parallel leaf decoding

// f(bit) for every set bit of the `words`-word mask, in ascending order: word by word, so
// that a node's sparse child mask (32,768 bits for an upper node) is not tested bit by bit
// (that loop was most of the reader's time on small files, e.g. every fuzzing input).
template <typename F>
inline void forEachSetBit(const uint64_t* mask, uint32_t words, F&& f)
{
    for (uint32_t w = 0; w < words; ++w)
        for (uint64_t bits = mask[w]; bits; bits &= bits - 1) f(w * 64 + uint32_t(__builtin_ctzll(bits)));
}

// What precedes a grid's tree: compression flags, metadata (again, for the half-float
// flag) and transform.
struct GridHeader {
    ValueCodec codec;  // background: read with the tree
    Affine indexToWorld;
    bool linear = true;
};

GridHeader readGridHeader(ByteCursor& c, GridRecord& g)
{
    GridHeader h;
    h.codec.compression = c.read<uint32_t>("grid compression flags");
    readMetadata(c, &g);
    h.codec.halfTree = g.halfTree;
    h.codec.half = g.readAsHalf && !g.halfTree;
    h.indexToWorld = readTransform(c, &h.linear);
    return h;
}

// One lower node as the topology walk saw it: where its leaves go.
struct LowerRecord {
    int32_t lower;  // index into the tree's lowers (planning), or -1 (counting)
    int32_t origin[3];
    uint64_t childMask[LowerLevel::kMaskWords];
};

// The walk over a float grid's topology (Tree::readTopology: buffer count, then
// RootNode::readTopology) and its leaf buffers' extents, in file order. The visitor
// says where internal-node values go and records what it keeps:
//   rootRead(c, numChildren)           after the root's tiles
//   float* upperTiles(i)               destination of upper node i's values
//   upperRead(i, childMask, valueMask)
//   int32_t beginLower(c, i, bit)      a lower node (child `bit` of upper i): its index
//   float* lowerTiles(lower)
//   lowerRead(lower, childMask, valueMask)
//   leafChunk(c, record, bit, chunk)   leaf `bit` of a lower node, in buffer order
//   finish(root, order)                root entries, and their (x, y, z) order
// Returns the nodes it met; reads the tree's background into codec.background. In a
// stream the walk also finds g.blockPos and g.endPos.
template <class Visitor>
TreeCounts walkTree(ByteCursor& c, GridRecord& g, bool stream, ValueCodec& codec, Visitor& v)
{
    TreeCounts n;
    std::vector<uint8_t> scratch;
    c.read<int32_t>("tree buffer count");
    codec.background = readValue(c, codec.halfTree, "background value");
    const uint32_t numTiles = c.read<uint32_t>("root tile count");
    const uint32_t numChildren = c.read<uint32_t>("root child count");
    if (uint64_t(numTiles) * kRootTileBytes > c.remaining()) c.fail("root tile count " + std::to_string(numTiles) + " does not fit in the file");
    if (uint64_t(numChildren) * kMinRootChildBytes > c.remaining())
        c.fail("root child count " + std::to_string(numChildren) + " does not fit in the file");
    n.rootTiles = numTiles;
    std::vector<FogTree::RootEntry> root;
    root.reserve(size_t(numTiles) + numChildren);
    auto rootKey = [&](const char* what) {
        FogTree::RootEntry e;
        int32_t v[3];
        for (int i = 0; i < 3; ++i) v[i] = c.read<int32_t>(what);
        for (int i = 0; i < 3; ++i) {
            if (UpperLevel::originOf(v[i]) != v[i]) c.fail(std::string(what) + " is not aligned to a root tile");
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
        e.value = readValue(c, codec.halfTree, "root tile value");
        e.active = c.readBool("root tile active flag");
        root.push_back(e);
    }
    v.rootRead(c, numChildren);
    // Per upper node (file order): its lower nodes, in mask order.
    std::vector<std::vector<LowerRecord>> lowersOf(numChildren);
    std::vector<uint64_t> childMask(UpperLevel::kMaskWords), valueMask(UpperLevel::kMaskWords);
    for (uint32_t i = 0; i < numChildren; ++i) {
        FogTree::RootEntry e = rootKey("root child origin");
        e.upper = int32_t(i);
        root.push_back(e);
        ++n.upperNodes;
        // InternalNode<…,5>::readTopology: child mask, value mask, all the node's values.
        c.readMask(childMask.data(), UpperLevel::kMaskWords, "upper node child mask");
        c.readMask(valueMask.data(), UpperLevel::kMaskWords, "upper node value mask");
        // Internal-node chunks are always decompressed: a corrupt one must fail here.
        readCompressedValues(c, v.upperTiles(i), UpperLevel::kCount, valueMask.data(), codec, scratch);
        v.upperRead(i, childMask.data(), valueMask.data());
        const int32_t upperOrigin[3] = {e.x, e.y, e.z};
        forEachSetBit(childMask.data(), UpperLevel::kMaskWords, [&](uint32_t bit) {
            ++n.lowerNodes;
            LowerRecord rec;
            UpperLevel::coordOf(upperOrigin, bit, rec.origin);
            uint64_t lowerValueMask[LowerLevel::kMaskWords];
            c.readMask(rec.childMask, LowerLevel::kMaskWords, "lower node child mask");
            c.readMask(lowerValueMask, LowerLevel::kMaskWords, "lower node value mask");
            rec.lower = v.beginLower(c, i, bit);
            readCompressedValues(c, v.lowerTiles(rec.lower), LowerLevel::kCount, lowerValueMask, codec, scratch);
            v.lowerRead(rec.lower, rec.childMask, lowerValueMask);
            const uint32_t leaves = popcount(rec.childMask, LowerLevel::kMaskWords);
            // LeafNode::readTopology: the value masks (read again with the buffers).
            c.skip(uint64_t(leaves) * kLeafMaskBytes, "leaf value masks");
            n.leafNodes += leaves;
            lowersOf[i].push_back(rec);
        });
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
    uint64_t leafMask[LeafLevel::kMaskWords];
    for (size_t idx : order) {
        if (root[idx].upper < 0) continue;
        for (const LowerRecord& rec : lowersOf[size_t(root[idx].upper)]) {
            forEachSetBit(rec.childMask, LowerLevel::kMaskWords, [&](uint32_t bit) {
                // LeafNode::readBuffers: value mask again, then the values.
                LeafChunk chunk;
                chunk.begin = c.pos();
                c.readMask(leafMask, LeafLevel::kMaskWords, "leaf value mask");
                skipCompressedValues(c, LeafLevel::kCount, leafMask, codec);
                chunk.end = c.pos();
                v.leafChunk(c, rec, bit, chunk);
            });
        }
    }
    if (stream) g.endPos = int64_t(c.pos());
    v.finish(root, order);
    return n;
}

// Step 1's visitor: internal-node values into scratch (sized once for an upper node, every
// value of it overwritten by each read), nothing kept.
struct Counter {
    // Internal-node values are decompressed here to be checked, then dropped: one upper
    // node's worth per thread, kept between walks (a fresh zeroed 128 KiB per walk was most
    // of the cost of walking a small file).
    static float* scratch()
    {
        static thread_local std::vector<float> tiles(UpperLevel::kCount);
        return tiles.data();
    }
    void rootRead(ByteCursor&, uint32_t) {}
    float* upperTiles(uint32_t) { return scratch(); }
    void upperRead(uint32_t, const uint64_t*, const uint64_t*) {}
    int32_t beginLower(ByteCursor&, uint32_t, uint32_t) { return -1; }
    float* lowerTiles(int32_t) { return scratch(); }
    void lowerRead(int32_t, const uint64_t*, const uint64_t*) {}
    void leafChunk(ByteCursor&, const LowerRecord&, uint32_t, const LeafChunk&) {}
    void finish(const std::vector<FogTree::RootEntry>&, const std::vector<size_t>&) {}
};

// Step 2's visitor: the nodes into the tree (allocated for `counts`), the leaf chunks
// into `chunks`. The counting walk read the same bytes, so a mismatch is a changed file.
struct Planner {
    FogTree& tree;
    const TreeCounts& counts;
    std::vector<LeafChunk>& chunks;

    void rootRead(ByteCursor& c, uint32_t numChildren)
    {
        if (numChildren != counts.upperNodes) c.fail("the tree changed between two reads");
        tree.upperCount = numChildren;
    }
    float* upperTiles(uint32_t i) { return tree.uppers[i].tile; }
    void upperRead(uint32_t i, const uint64_t* childMask, const uint64_t* valueMask)
    {
        FogTree::Upper& up = tree.uppers[i];
        for (uint32_t w = 0; w < UpperLevel::kMaskWords; ++w) up.tileActive[w] = valueMask[w] & ~childMask[w];
        std::fill(std::begin(up.child), std::end(up.child), -1);
    }
    int32_t beginLower(ByteCursor& c, uint32_t i, uint32_t bit)
    {
        if (tree.lowerCount >= counts.lowerNodes) c.fail("the tree changed between two reads");
        const int32_t lower = int32_t(tree.lowerCount++);
        tree.uppers[i].child[bit] = lower;
        return lower;
    }
    float* lowerTiles(int32_t lower) { return tree.lowers[size_t(lower)].tile; }
    void lowerRead(int32_t lower, const uint64_t* childMask, const uint64_t* valueMask)
    {
        FogTree::Lower& low = tree.lowers[size_t(lower)];
        std::fill(std::begin(low.child), std::end(low.child), -1);
        setLowerMasks(low, childMask, valueMask);
    }
    void leafChunk(ByteCursor& c, const LowerRecord& rec, uint32_t bit, LeafChunk chunk)
    {
        LowerLevel::coordOf(rec.origin, bit, chunk.origin);
        if (chunks.size() >= counts.leafNodes) c.fail("the tree changed between two reads");
        tree.lowers[size_t(rec.lower)].child[bit] = int32_t(chunks.size());
        chunks.push_back(chunk);
    }
    void finish(const std::vector<FogTree::RootEntry>& root, const std::vector<size_t>& order)
    {
        tree.root.reserve(root.size());
        for (size_t idx : order) tree.root.push_back(root[idx]);
        tree.leafCount = chunks.size();
    }
};

} // namespace

void setLowerMasks(FogTree::Lower& low, const uint64_t* childMask, const uint64_t* valueMask)
{
    for (uint32_t w = 0; w < LowerLevel::kMaskWords; ++w) low.tileActive[w] = valueMask[w] & ~childMask[w];
    low.occupied32 = 0;
    uint64_t occupied[LowerLevel::kMaskWords];
    for (uint32_t w = 0; w < LowerLevel::kMaskWords; ++w) occupied[w] = childMask[w] | low.tileActive[w];
    forEachSetBit(occupied, LowerLevel::kMaskWords, [&](uint32_t lb) {
        low.occupied32 |= uint64_t(1) << BlockLevel::offsetOfLocal(LowerLevel::localX(lb) >> kLeavesPerBlockLog2,
                                                                   LowerLevel::localY(lb) >> kLeavesPerBlockLog2,
                                                                   LowerLevel::localZ(lb) >> kLeavesPerBlockLog2);
    });
}

TreeCounts countTree(const uint8_t* data, size_t size, GridRecord& g, bool stream)
{
    ByteCursor c(data, stream ? size : size_t(g.endPos));
    c.seek(size_t(g.gridPos), "grid position");
    GridHeader h = readGridHeader(c, g);
    Counter counter;
    return walkTree(c, g, stream, h.codec, counter);
}

double treeBytes(const TreeCounts& n)
{
    return double(n.upperNodes) * sizeof(FogTree::Upper) + double(n.lowerNodes) * sizeof(FogTree::Lower) +
           double(n.leafNodes) * (sizeof(FogTree::Leaf) + sizeof(LeafChunk)) +
           double(n.rootTiles + n.upperNodes) * sizeof(FogTree::RootEntry);
}

double treeBytes(const TreeCounts& n, uint64_t decoded)
{
    const uint64_t stubs = n.leafNodes > decoded ? n.leafNodes - decoded : 0;
    return treeBytes(n) - double(stubs) * (sizeof(FogTree::Leaf) - kLeafMaskBytes - sizeof(int32_t));
}

TreePlan planTree(const uint8_t* data, GridRecord& g, const TreeCounts& counts, FogGridData& out, bool noReserve)
{
    ByteCursor c(data, size_t(g.endPos));
    c.seek(size_t(g.gridPos), "grid position");
    GridHeader h = readGridHeader(c, g);
    if (!h.linear) c.fail("the grid has a non-linear (frustum) transform; only affine transforms are supported");
    out.indexToWorld = h.indexToWorld;
    FogTree& tree = out.tree;
    tree.allocate(size_t(counts.upperNodes), size_t(counts.lowerNodes), size_t(counts.leafNodes), noReserve);
    TreePlan plan;
    plan.chunks.reserve(size_t(counts.leafNodes));
    Planner planner{tree, counts, plan.chunks};
    walkTree(c, g, /*stream=*/false, h.codec, planner);
    tree.background = h.codec.background;
    plan.codec = h.codec;
    return plan;
}

void decodeLeaves(const uint8_t* data, const TreePlan& plan, FogGridData& out, const std::vector<uint8_t>* keep)
{
    FogTree& tree = out.tree;
    const std::vector<LeafChunk>& chunks = plan.chunks;
    const size_t n = chunks.size();
    std::vector<std::string> errors(n);
    const ValueCodec codec = plan.codec;
    // A partial read: the leaves not kept get their value mask (the chunk's first bytes,
    // uncompressed) beside the tree, in leaf order.
    size_t stubs = 0;
    if (keep) {
        tree.stubOf.assign(n, -1);
        for (size_t i = 0; i < n; ++i)
            if (!(*keep)[i]) tree.stubOf[i] = int32_t(stubs++);
        tree.stubMasks.assign(stubs * LeafLevel::kMaskWords, 0);
        if (!stubs) tree.stubOf.clear();
    }
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, kLeavesPerTask), [&](const tbb::blocked_range<size_t>& r) {
        std::vector<uint8_t> scratch;
        scratch.reserve(LeafLevel::kCount * kFloatBytes + kBloscPadBytes);
        for (size_t i = r.begin(); i < r.end(); ++i) {
            FogTree::Leaf& leaf = tree.leaves[i];
            try {
                ByteCursor c(data, chunks[i].end);
                c.seek(chunks[i].begin, "leaf buffer");
                if (!tree.decoded(i)) {
                    c.readMask(&tree.stubMasks[size_t(tree.stubOf[i]) * LeafLevel::kMaskWords], LeafLevel::kMaskWords, "leaf value mask");
                    continue;
                }
                c.readMask(leaf.valueMask, LeafLevel::kMaskWords, "leaf value mask");
                readCompressedValues(c, leaf.values, LeafLevel::kCount, leaf.valueMask, codec, scratch);
            } catch (const FormatError& e) {
                errors[i] = e.message.empty() ? "corrupt" : e.message;
            }
        }
    });
    for (size_t i = 0; i < n; ++i)
        if (!errors[i].empty())
            throw FormatError{"leaf at [" + std::to_string(chunks[i].origin[0]) + ", " + std::to_string(chunks[i].origin[1]) + ", " +
                              std::to_string(chunks[i].origin[2]) + "]: " + errors[i]};
    out.leavesDecoded = n - stubs;
    out.bytesDecoded = 0;
    for (size_t i = 0; i < n; ++i)
        if (tree.decoded(i)) out.bytesDecoded += chunks[i].end - chunks[i].begin;
    summarizeTree(chunks, out);
}

void dropLeaves(TreePlan& plan, FogTree& tree, const std::vector<uint8_t>& keep)
{
    std::vector<int32_t> to(keep.size(), -1);
    size_t n = 0;
    for (size_t i = 0; i < keep.size(); ++i)
        if (keep[i]) to[i] = int32_t(n), plan.chunks[n++] = plan.chunks[i];
    plan.chunks.resize(n);
    plan.chunks.shrink_to_fit();
    for (const FogTree::RootEntry& e : tree.root) {
        if (e.upper < 0) continue;
        FogTree::Upper& up = tree.uppers[size_t(e.upper)];
        for (uint32_t a = 0; a < UpperLevel::kCount; ++a) {
            if (up.child[a] < 0) continue;
            FogTree::Lower& low = tree.lowers[size_t(up.child[a])];
            uint64_t childMask[LowerLevel::kMaskWords] = {}, valueMask[LowerLevel::kMaskWords] = {};
            bool any = false;
            for (uint32_t b = 0; b < LowerLevel::kCount; ++b) {
                const uint64_t bitb = uint64_t(1) << (b & 63);
                if (low.child[b] >= 0) {
                    low.child[b] = to[size_t(low.child[b])];
                    if (low.child[b] < 0) {
                        low.tile[b] = tree.background;
                        continue;
                    }
                    childMask[b >> 6] |= bitb, valueMask[b >> 6] |= bitb;
                    any = true;
                } else if (FogTree::bit(low.tileActive, b)) {
                    valueMask[b >> 6] |= bitb;
                    any = true;
                } else {
                    any = any || low.tile[b] != tree.background;
                }
            }
            setLowerMasks(low, childMask, valueMask);
            // Unlinked, it is not met again (a join copies only linked nodes).
            if (!any) up.child[a] = -1, up.tile[a] = tree.background;
        }
    }
    tree.leafCount = n;
}

void summarizeTree(const std::vector<LeafChunk>& chunks, FogGridData& out)
{
    FogTree& tree = out.tree;
    const size_t n = chunks.size();
    struct LeafStats {
        uint32_t active = 0;
        int32_t lo[3], hi[3];
        float maxValue = 0.f;
    };
    std::vector<LeafStats> stats(n);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, kLeavesPerTask), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) {
            const uint64_t* mask = tree.valueMask(i);
            const bool decoded = tree.decoded(i);
            LeafStats& s = stats[i];
            s.active = popcount(mask, LeafLevel::kMaskWords);
            if (!s.active) continue;
            // Mask word x holds the bits y·8 + z of slice x.
            static_assert(LeafLevel::kStrideX == kValuesPerMaskWord, "one mask word per x slice");
            uint64_t any = 0;
            int xlo = LeafLevel::kDim, xhi = -1;
            float maxV = 0.f;
            for (int x = 0; x < LeafLevel::kDim; ++x) {
                const uint64_t w = mask[x];
                if (!w) continue;
                any |= w;
                xlo = std::min(xlo, x);
                xhi = x;
                if (!decoded) continue;
                for (uint64_t bits = w; bits; bits &= bits - 1) {
                    const float v = tree.leaves[i].values[uint32_t(x) * LeafLevel::kStrideX + uint32_t(__builtin_ctzll(bits))];
                    if (std::isfinite(v) && v > maxV) maxV = v;
                }
            }
            uint8_t ys = 0, zs = 0;
            for (int y = 0; y < LeafLevel::kDim; ++y) {
                const uint8_t row = uint8_t(any >> (LeafLevel::kStrideY * uint32_t(y)));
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
        if (!s.active) continue;
        out.activeVoxels += s.active;
        out.maxValue = std::max(out.maxValue, s.maxValue);
        growIndex(s.lo, s.hi);
        growNode(chunks[i].origin, LeafLevel::kWidth);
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
            if (e.active) tile(o, UpperLevel::kLog2, e.value);
            continue;
        }
        const FogTree::Upper& up = tree.uppers[size_t(e.upper)];
        for (uint32_t bit = 0; bit < UpperLevel::kCount; ++bit) {
            int32_t lo[3];
            UpperLevel::coordOf(o, bit, lo);
            if (up.child[bit] < 0) {
                if (FogTree::bit(up.tileActive, bit)) tile(lo, LowerLevel::kLog2, up.tile[bit]);
                continue;
            }
            const FogTree::Lower& low = tree.lowers[size_t(up.child[bit])];
            for (uint32_t w = 0; w < LowerLevel::kMaskWords; ++w) {
                for (uint64_t bits = low.tileActive[w]; bits; bits &= bits - 1) {
                    const uint32_t lb = w * kValuesPerMaskWord + uint32_t(__builtin_ctzll(bits));
                    int32_t l[3];
                    LowerLevel::coordOf(lo, lb, l);
                    tile(l, LeafLevel::kLog2, low.tile[lb]);
                }
            }
        }
    }
}

} // namespace cloudbake::vdb
