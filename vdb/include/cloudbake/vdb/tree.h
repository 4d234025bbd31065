// cloudbake/vdb/tree.h — a decoded float grid in memory: OpenVDB's 5-4-3 tree layout
// (root → 4096³ upper nodes → 128³ lower nodes → 8³ leaves), as cloudbake's own reader
// (reader.h) builds it from a .vdb or .nvdb file, without linking libopenvdb.
//
// Why not OpenVDB's tree: loading libopenvdb.so alone (61k symbol relocations) takes about
// as long as a whole 540×360 render, and its reader copies every leaf through iostreams.
// This layout keeps exactly what the renderer needs: every stored value (active or not,
// as OpenVDB's getValue() returns them), tile values and tile activity at each level, and
// leaf value masks (for the active count and bounding box). Lookups are cached
// (FogAccessor, one per task or thread) like OpenVDB's ValueAccessor.
//
// Index conventions are OpenVDB's: voxel (i,j,k) sits at index position (i,j,k); within a
// node, the child/value offset is (x·D + y)·D + z of the local coordinates (x slowest;
// NodeLevel below converts both ways), and a mask bit n sits in 64-bit word n>>6 at bit n&63.
#pragma once

#include "cloudbake/vdb/grid_info.h"
#include "cloudbake/vdb/page_buffer.h"
#include "cloudbake/vecmath.h"

#include <algorithm>
#include <climits>
#include <cstdint>
#include <memory>
#include <utility>
#include <string>
#include <vector>

namespace cloudbake::vdb {

// One level of the 5-4-3 tree: a node of 2^kLog2Dim children per axis, each child
// 2^kChildLog2 voxels wide. Paired functions convert between an index coordinate and the
// child/value offset (x·D + y)·D + z within the node holding it, and back.
template <int Log2Dim, int ChildLog2>
struct NodeLevel {
    static constexpr int kLog2Dim = Log2Dim;               // children per axis, log2
    static constexpr int kChildLog2 = ChildLog2;           // a child's width in voxels, log2
    static constexpr int kLog2 = Log2Dim + ChildLog2;      // the node's width in voxels, log2
    static constexpr int32_t kDim = int32_t(1) << Log2Dim;  // children per axis
    static constexpr int32_t kWidth = int32_t(1) << kLog2;  // voxels per axis
    static constexpr int32_t kChildWidth = int32_t(1) << ChildLog2;  // voxels per axis of a child
    static constexpr uint32_t kCount = 1u << (3 * Log2Dim); // children (values) per node
    static constexpr uint32_t kMaskWords = kCount / 64;     // 64-bit words of a mask over them
    // Offset steps of one child along z, y and x.
    static constexpr uint32_t kStrideZ = 1, kStrideY = uint32_t(kDim), kStrideX = uint32_t(kDim) * uint32_t(kDim);

    // The origin of the node holding index coordinate v (one axis).
    static constexpr int32_t originOf(int32_t v) { return v & ~(kWidth - 1); }
    // Local child coordinates (0 .. kDim−1 each) ↔ offset.
    static constexpr uint32_t offsetOfLocal(uint32_t lx, uint32_t ly, uint32_t lz)
    {
        return (lx << (2 * Log2Dim)) | (ly << Log2Dim) | lz;
    }
    static constexpr uint32_t localX(uint32_t offset) { return offset >> (2 * Log2Dim); }
    static constexpr uint32_t localY(uint32_t offset) { return (offset >> Log2Dim) & uint32_t(kDim - 1); }
    static constexpr uint32_t localZ(uint32_t offset) { return offset & uint32_t(kDim - 1); }
    // Index coordinate (x, y, z) → offset of the child (value) that holds it.
    static constexpr uint32_t offsetOf(int32_t x, int32_t y, int32_t z)
    {
        return offsetOfLocal(uint32_t(x & (kWidth - 1)) >> ChildLog2, uint32_t(y & (kWidth - 1)) >> ChildLog2,
                             uint32_t(z & (kWidth - 1)) >> ChildLog2);
    }
    // Offset → the index coordinate of that child's origin, in the node at `origin`.
    static void coordOf(const int32_t origin[3], uint32_t offset, int32_t out[3])
    {
        out[0] = origin[0] + int32_t(localX(offset) << ChildLog2);
        out[1] = origin[1] + int32_t(localY(offset) << ChildLog2);
        out[2] = origin[2] + int32_t(localZ(offset) << ChildLog2);
    }
};

using LeafLevel = NodeLevel<3, 0>;                                   // leaf: 8³ voxels
using LowerLevel = NodeLevel<4, LeafLevel::kLog2>;                   // lower node: 16³ leaves = 128³ voxels
using UpperLevel = NodeLevel<5, LowerLevel::kLog2>;                  // upper node: 32³ lower nodes = 4096³ voxels
// The DDA's step between a lower node and its leaves: a lower node seen as 4³ blocks of
// 4³ leaves (32³ voxels each), so that empty blocks are crossed in one step.
constexpr int kLeavesPerBlockLog2 = 2;
using LeafInBlockLevel = NodeLevel<kLeavesPerBlockLog2, LeafLevel::kLog2>;                 // a block: 4³ leaves
using BlockLevel = NodeLevel<LowerLevel::kLog2Dim - kLeavesPerBlockLog2, LeafInBlockLevel::kLog2>;  // a lower node: 4³ blocks
static_assert(BlockLevel::kLog2 == LowerLevel::kLog2, "blocks tile a lower node");
static_assert(BlockLevel::kCount == 64, "occupied32 is one 64-bit word");

struct FogTree {
    struct Leaf {
        float values[LeafLevel::kCount];
        uint64_t valueMask[LeafLevel::kMaskWords];
        // Bit n (as valueMask's: n = x·64 + y·8 + z) set: the trilinear stencil based at voxel n,
        // the 2×2×2 voxels n + {0, 1}³ (across the leaf's far faces: the neighbouring leaves',
        // tiles' or background values), holds no value > 0, so that a sample there is not > 0
        // either. Set by the renderer after reading (render's markZeroStencils); all clear
        // means unknown.
        uint64_t zeroStencil[LeafLevel::kMaskWords];
    };
    struct Lower {
        int32_t child[LowerLevel::kCount];  // index into leaves, or -1 for a tile
        float tile[LowerLevel::kCount];
        uint64_t tileActive[LowerLevel::kMaskWords];
        // Bit BlockLevel::offsetOfLocal(x, y, z) of the 4³ blocks of 32³ voxels: set when the
        // block holds a leaf or an active tile (the DDA crosses empty blocks in one step).
        uint64_t occupied32;
    };
    struct Upper {
        int32_t child[UpperLevel::kCount];  // index into lowers, or -1 for a tile
        float tile[UpperLevel::kCount];
        uint64_t tileActive[UpperLevel::kMaskWords];
    };
    struct RootEntry {
        int32_t x, y, z;     // origin, a multiple of UpperLevel::kWidth
        int32_t upper = -1;  // index into uppers, or -1 for a tile
        float value = 0.f;   // tile value
        bool active = false; // tile activity
    };

    float background = 0.f;
    std::vector<RootEntry> root;  // sorted by (x, y, z), unique
    // All nodes in one kernel-zeroed arena (page_buffer.h), sized by the reader's count pass.
    PageBuffer storage;
    Upper* uppers = nullptr;
    Lower* lowers = nullptr;
    Leaf* leaves = nullptr;
    size_t upperCount = 0, lowerCount = 0, leafCount = 0;
    // Leaves read in part (reader.h's LeafSelect): a leaf whose values were not decoded has
    // an index into stubMasks (its value mask, kMaskWords words; its Leaf slot is left as the
    // kernel zeroed it, never touched, so that it takes no memory), a decoded one −1. Empty:
    // every leaf decoded.
    std::vector<int32_t> stubOf;
    std::vector<uint64_t> stubMasks;

    bool decoded(size_t leaf) const { return stubOf.empty() || stubOf[leaf] < 0; }
    // A leaf's value mask, decoded or not.
    const uint64_t* valueMask(size_t leaf) const
    {
        return decoded(leaf) ? leaves[leaf].valueMask : &stubMasks[size_t(stubOf[leaf]) * LeafLevel::kMaskWords];
    }

    // Lay out room for the given node counts in `storage` (counts stay 0 until filled).
    // `noReserve`: address space only for leaves that may never be touched (a partial read).
    void allocate(size_t nUpper, size_t nLower, size_t nLeaf, bool noReserve = false)
    {
        const size_t bytes = nUpper * sizeof(Upper) + nLower * sizeof(Lower) + nLeaf * sizeof(Leaf);
        storage = PageBuffer(std::max<size_t>(bytes, 64), noReserve);
        char* p = static_cast<char*>(storage.data());
        uppers = reinterpret_cast<Upper*>(p);
        lowers = reinterpret_cast<Lower*>(p + nUpper * sizeof(Upper));
        leaves = reinterpret_cast<Leaf*>(p + nUpper * sizeof(Upper) + nLower * sizeof(Lower));
    }

    static bool bit(const uint64_t* mask, uint32_t n) { return (mask[n >> 6] >> (n & 63)) & 1u; }
    const RootEntry* findRoot(int32_t x, int32_t y, int32_t z) const
    {
        const int32_t kx = UpperLevel::originOf(x), ky = UpperLevel::originOf(y), kz = UpperLevel::originOf(z);
        auto it = std::lower_bound(root.begin(), root.end(), 0, [&](const RootEntry& e, int) {
            return e.x != kx ? e.x < kx : e.y != ky ? e.y < ky : e.z < kz;
        });
        return (it != root.end() && it->x == kx && it->y == ky && it->z == kz) ? &*it : nullptr;
    }
};

// A decoded grid: what the reader fills (reader.h), and the world-space map and box the
// consumer derives once it has checked the transform (worldToIndex, worldBBox).
struct FogGridData {
    std::string path;
    std::string name;
    GridInfo info;                    // the chosen grid as the file describes it
    std::vector<GridInfo> fileGrids;
    FogTree tree;
    Affine indexToWorld, worldToIndex;
    int32_t indexMin[3] = {0, 0, 0}, indexMax[3] = {-1, -1, -1};  // active voxels, inclusive
    // Boxes of the leaves that hold an active voxel and of the active tiles (max exclusive):
    // outside it, nothing is sampled.
    int32_t nodeMin[3] = {0, 0, 0}, nodeMax[3] = {0, 0, 0};
    BBox3 worldBBox;  // the density's world support (render's FogGrid::worldBBox())
    uint64_t activeVoxels = 0;
    float maxValue = 0.f;  // of the decoded voxels
    // What the read decoded: leaves whose values were decompressed, and their chunks' bytes
    // in the file (all of them without a LeafSelect).
    uint64_t leavesDecoded = 0, bytesDecoded = 0;
    // Leaves the file holds for the grid (those a partial read dropped, reader.h's Refused,
    // included); tree.leafCount is those kept.
    uint64_t leavesInFile = 0;
};

// Decoded trees whose leaves are disjoint (the tiles of one bake) joined into out.tree, in
// the reader's order (root entries by origin, children by offset): the same tree, node for
// node, as reading the merged file gives. Sets out's active count, boxes and maximum. Two
// grids holding the same leaf or tile are Error(Input) naming both paths; with `mergeLeaves`
// leaves at the same origin are merged (a coarse level of detail's leaf spanning two tiles;
// a voxel active in both holds each tile's share of the box mean, and they are summed). `consume`: the grids are dropped afterwards and
// nothing else reads them: the memory of their leaves is given back as they are copied
// (each grid's leaves are copied in their own order), their values then read as zero.
void joinTrees(const std::vector<const FogGridData*>& grids, FogGridData& out, bool mergeLeaves = false, bool consume = false);

// Cached lookups into one FogTree (not thread-safe: one per thread or per task; the tree
// must outlive it).
class FogAccessor {
public:
    explicit FogAccessor(const FogTree& t) : mTree(t) {}

    // The leaf holding voxel (x, y, z), or null.
    const FogTree::Leaf* probeLeaf(int32_t x, int32_t y, int32_t z)
    {
        const int32_t kx = LeafLevel::originOf(x), ky = LeafLevel::originOf(y), kz = LeafLevel::originOf(z);
        if (kx == mLeafKey[0] && ky == mLeafKey[1] && kz == mLeafKey[2]) return mLeaf;
        resolve(x, y, z);
        return mLeaf;
    }

    // The stored value at voxel (x, y, z), as OpenVDB's getValue() returns it.
    float getValue(int32_t x, int32_t y, int32_t z)
    {
        if (const FogTree::Leaf* leaf = probeLeaf(x, y, z)) return leaf->values[LeafLevel::offsetOf(x, y, z)];
        return mTileValue;  // set by resolve() for the cached leaf-sized block
    }

private:
    void resolve(int32_t x, int32_t y, int32_t z)
    {
        mLeafKey[0] = LeafLevel::originOf(x);
        mLeafKey[1] = LeafLevel::originOf(y);
        mLeafKey[2] = LeafLevel::originOf(z);
        mLeaf = nullptr;
        if (LowerLevel::originOf(x) == mLowerKey[0] && LowerLevel::originOf(y) == mLowerKey[1] && LowerLevel::originOf(z) == mLowerKey[2]) {
            resolveInLower(x, y, z);
            return;
        }
        mLower = nullptr;
        mLowerKey[0] = mLowerKey[1] = mLowerKey[2] = INT32_MAX;
        const int32_t ux = UpperLevel::originOf(x), uy = UpperLevel::originOf(y), uz = UpperLevel::originOf(z);
        if (ux != mUpperKey[0] || uy != mUpperKey[1] || uz != mUpperKey[2]) {
            mUpperKey[0] = ux;
            mUpperKey[1] = uy;
            mUpperKey[2] = uz;
            mRoot = mTree.findRoot(x, y, z);
            mUpper = (mRoot && mRoot->upper >= 0) ? &mTree.uppers[size_t(mRoot->upper)] : nullptr;
        }
        if (!mUpper) {
            mTileValue = mRoot ? mRoot->value : mTree.background;
            return;
        }
        const uint32_t uo = UpperLevel::offsetOf(x, y, z);
        const int32_t lowerIndex = mUpper->child[uo];
        if (lowerIndex < 0) {
            mTileValue = mUpper->tile[uo];
            return;
        }
        mLower = &mTree.lowers[size_t(lowerIndex)];
        mLowerKey[0] = LowerLevel::originOf(x);
        mLowerKey[1] = LowerLevel::originOf(y);
        mLowerKey[2] = LowerLevel::originOf(z);
        resolveInLower(x, y, z);
    }

    void resolveInLower(int32_t x, int32_t y, int32_t z)
    {
        const uint32_t lo = LowerLevel::offsetOf(x, y, z);
        const int32_t leafIndex = mLower->child[lo];
        if (leafIndex < 0) {
            mTileValue = mLower->tile[lo];
            return;
        }
        mLeaf = &mTree.leaves[size_t(leafIndex)];
    }

    const FogTree& mTree;
    int32_t mLeafKey[3] = {INT32_MAX, INT32_MAX, INT32_MAX};  // never a leaf origin
    int32_t mUpperKey[3] = {INT32_MAX, INT32_MAX, INT32_MAX};
    int32_t mLowerKey[3] = {INT32_MAX, INT32_MAX, INT32_MAX};  // mLower's origin, when set
    const FogTree::Leaf* mLeaf = nullptr;
    const FogTree::Lower* mLower = nullptr;
    const FogTree::RootEntry* mRoot = nullptr;
    const FogTree::Upper* mUpper = nullptr;
    float mTileValue = 0.f;
};

} // namespace cloudbake::vdb
