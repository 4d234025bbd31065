// cloudbake/render/fog_tree.h — the renderer's in-memory form of a float grid: OpenVDB's
// 5-4-3 tree layout (root → 4096³ upper nodes → 128³ lower nodes → 8³ leaves), decoded
// from the file by grid_io.cpp's own reader, without linking libopenvdb.
//
// Why not OpenVDB's tree: loading libopenvdb.so alone (61k symbol relocations) takes about
// as long as a whole 540×360 render, and its reader copies every leaf through iostreams.
// This layout keeps exactly what the renderer needs: every stored value (active or not,
// as OpenVDB's getValue() returns them), tile values and tile activity at each level, and
// leaf value masks (for the active count and bounding box). Lookups are cached per thread
// (FogAccessor) like OpenVDB's ValueAccessor.
//
// Index conventions are OpenVDB's: voxel (i,j,k) sits at index position (i,j,k); within a
// node, the child/value offset is (x·D + y)·D + z of the local coordinates (x slowest),
// and a mask bit n sits in 64-bit word n>>6 at bit n&63.
#pragma once

#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/page_buffer.h"

#include <algorithm>
#include <climits>
#include <cstdint>
#include <memory>
#include <utility>
#include <string>
#include <vector>

namespace cloudbake::render {

struct FogTree {
    static constexpr int kLeafLog2 = 3;    // leaf: 8³ voxels
    static constexpr int kLowerLog2 = 7;   // lower internal node: 16³ leaves = 128³ voxels
    static constexpr int kUpperLog2 = 12;  // upper internal node: 32³ lower nodes = 4096³ voxels

    struct Leaf {
        float values[512];
        uint64_t valueMask[8];
    };
    struct Lower {
        int32_t child[4096];  // index into leaves, or -1 for a tile
        float tile[4096];
        uint64_t tileActive[64];
        // Bit ((x·4 + y)·4 + z) of the 4³ blocks of 32³ voxels: set when the block holds a
        // leaf or an active tile (the DDA crosses empty blocks in one step).
        uint64_t occupied32;
    };
    struct Upper {
        int32_t child[32768];  // index into lowers, or -1 for a tile
        float tile[32768];
        uint64_t tileActive[512];
    };
    struct RootEntry {
        int32_t x, y, z;     // origin, a multiple of 4096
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

    // Lay out room for the given node counts in `storage` (counts stay 0 until filled).
    void allocate(size_t nUpper, size_t nLower, size_t nLeaf)
    {
        const size_t bytes = nUpper * sizeof(Upper) + nLower * sizeof(Lower) + nLeaf * sizeof(Leaf);
        storage = PageBuffer(std::max<size_t>(bytes, 64));
        char* p = static_cast<char*>(storage.data());
        uppers = reinterpret_cast<Upper*>(p);
        lowers = reinterpret_cast<Lower*>(p + nUpper * sizeof(Upper));
        leaves = reinterpret_cast<Leaf*>(p + nUpper * sizeof(Upper) + nLower * sizeof(Lower));
    }

    static bool bit(const uint64_t* mask, uint32_t n) { return (mask[n >> 6] >> (n & 63)) & 1u; }
    static uint32_t leafOffset(int32_t x, int32_t y, int32_t z) { return uint32_t(((x & 7) << 6) | ((y & 7) << 3) | (z & 7)); }
    static uint32_t lowerOffset(int32_t x, int32_t y, int32_t z)
    {
        return uint32_t((((x & 127) >> 3) << 8) | (((y & 127) >> 3) << 4) | ((z & 127) >> 3));
    }
    static uint32_t upperOffset(int32_t x, int32_t y, int32_t z)
    {
        return uint32_t((((x & 4095) >> 7) << 10) | (((y & 4095) >> 7) << 5) | ((z & 4095) >> 7));
    }
    const RootEntry* findRoot(int32_t x, int32_t y, int32_t z) const
    {
        const int32_t kx = x & ~4095, ky = y & ~4095, kz = z & ~4095;
        auto it = std::lower_bound(root.begin(), root.end(), 0, [&](const RootEntry& e, int) {
            return e.x != kx ? e.x < kx : e.y != ky ? e.y < ky : e.z < kz;
        });
        return (it != root.end() && it->x == kx && it->y == ky && it->z == kz) ? &*it : nullptr;
    }
};

// A row-vector affine map (OpenVDB's convention): world = [i j k 1] · M.
struct Affine {
    double m[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
    Vec3 apply(const Vec3& p) const
    {
        return {p.x * m[0][0] + p.y * m[1][0] + p.z * m[2][0] + m[3][0], p.x * m[0][1] + p.y * m[1][1] + p.z * m[2][1] + m[3][1],
                p.x * m[0][2] + p.y * m[1][2] + p.z * m[2][2] + m[3][2]};
    }
    Vec3 applyLinear(const Vec3& d) const
    {
        return {d.x * m[0][0] + d.y * m[1][0] + d.z * m[2][0], d.x * m[0][1] + d.y * m[1][1] + d.z * m[2][1],
                d.x * m[0][2] + d.y * m[1][2] + d.z * m[2][2]};
    }
    Vec3 row(int r) const { return {m[r][0], m[r][1], m[r][2]}; }
    double det3() const
    {
        return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
               m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    }
    // Inverse of an invertible affine map (the caller checks det3()).
    Affine inverse() const
    {
        Affine r;
        const double id = 1.0 / det3();
        r.m[0][0] = (m[1][1] * m[2][2] - m[1][2] * m[2][1]) * id;
        r.m[0][1] = (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * id;
        r.m[0][2] = (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * id;
        r.m[1][0] = (m[1][2] * m[2][0] - m[1][0] * m[2][2]) * id;
        r.m[1][1] = (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * id;
        r.m[1][2] = (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * id;
        r.m[2][0] = (m[1][0] * m[2][1] - m[1][1] * m[2][0]) * id;
        r.m[2][1] = (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * id;
        r.m[2][2] = (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * id;
        const Vec3 t = r.applyLinear(Vec3{m[3][0], m[3][1], m[3][2]});
        r.m[3][0] = -t.x;
        r.m[3][1] = -t.y;
        r.m[3][2] = -t.z;
        return r;
    }
};

struct FogGridData {
    std::string path;
    std::string name;
    std::vector<GridInfo> fileGrids;
    FogTree tree;
    Affine indexToWorld, worldToIndex;
    int32_t indexMin[3] = {0, 0, 0}, indexMax[3] = {-1, -1, -1};  // active voxels, inclusive
    // Boxes of the leaves that hold an active voxel and of the active tiles (max exclusive):
    // outside it, nothing is sampled.
    int32_t nodeMin[3] = {0, 0, 0}, nodeMax[3] = {0, 0, 0};
    BBox3 worldBBox;  // see FogGrid::worldBBox()
    uint64_t activeVoxels = 0;
    float maxValue = 0.f;
};

// Cached lookups into one FogTree (one per thread; the tree must outlive it).
class FogAccessor {
public:
    explicit FogAccessor(const FogTree& t) : mTree(t) {}

    // The leaf holding voxel (x, y, z), or null.
    const FogTree::Leaf* probeLeaf(int32_t x, int32_t y, int32_t z)
    {
        const int32_t kx = x & ~7, ky = y & ~7, kz = z & ~7;
        if (kx == mLeafKey[0] && ky == mLeafKey[1] && kz == mLeafKey[2]) return mLeaf;
        resolve(x, y, z);
        return mLeaf;
    }

    // The stored value at voxel (x, y, z), as OpenVDB's getValue() returns it.
    float getValue(int32_t x, int32_t y, int32_t z)
    {
        if (const FogTree::Leaf* leaf = probeLeaf(x, y, z)) return leaf->values[FogTree::leafOffset(x, y, z)];
        return mTileValue;  // set by resolve() for the cached leaf-sized block
    }

private:
    void resolve(int32_t x, int32_t y, int32_t z)
    {
        mLeafKey[0] = x & ~7;
        mLeafKey[1] = y & ~7;
        mLeafKey[2] = z & ~7;
        mLeaf = nullptr;
        if ((x & ~127) == mLowerKey[0] && (y & ~127) == mLowerKey[1] && (z & ~127) == mLowerKey[2]) {
            resolveInLower(x, y, z);
            return;
        }
        mLower = nullptr;
        mLowerKey[0] = mLowerKey[1] = mLowerKey[2] = INT32_MAX;
        const int32_t ux = x & ~4095, uy = y & ~4095, uz = z & ~4095;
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
        const uint32_t uo = FogTree::upperOffset(x, y, z);
        const int32_t lowerIndex = mUpper->child[uo];
        if (lowerIndex < 0) {
            mTileValue = mUpper->tile[uo];
            return;
        }
        mLower = &mTree.lowers[size_t(lowerIndex)];
        mLowerKey[0] = x & ~127;
        mLowerKey[1] = y & ~127;
        mLowerKey[2] = z & ~127;
        resolveInLower(x, y, z);
    }

    void resolveInLower(int32_t x, int32_t y, int32_t z)
    {
        const uint32_t lo = FogTree::lowerOffset(x, y, z);
        const int32_t leafIndex = mLower->child[lo];
        if (leafIndex < 0) {
            mTileValue = mLower->tile[lo];
            return;
        }
        mLeaf = &mTree.leaves[size_t(leafIndex)];
    }

    const FogTree& mTree;
    int32_t mLeafKey[3] = {INT32_MAX, INT32_MAX, INT32_MAX};  // never a multiple of 8
    int32_t mUpperKey[3] = {INT32_MAX, INT32_MAX, INT32_MAX};
    int32_t mLowerKey[3] = {INT32_MAX, INT32_MAX, INT32_MAX};  // mLower's origin, when set
    const FogTree::Leaf* mLeaf = nullptr;
    const FogTree::Lower* mLower = nullptr;
    const FogTree::RootEntry* mRoot = nullptr;
    const FogTree::Upper* mUpper = nullptr;
    float mTileValue = 0.f;
};

} // namespace cloudbake::render
