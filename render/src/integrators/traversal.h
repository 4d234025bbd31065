// traversal.h (private to render/src) — what every ray through a FogTree uses: the
// hierarchical DDA over the 5-4-3 tree (one traversal over levels) and trilinear sampling.
// The eye rays (marcher.cpp) and the light pass's sun rays (light.cpp) share it.
#pragma once

#include "volume/fog_tree.h"
#include "cloudbake/render/grid_io.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace cloudbake::render {

// Trilinear interpolation reaches one voxel past the outermost active voxels, which may lie
// in a leaf that does not exist; every span the DDA returns is widened by this much (index
// units, > √3) so those ramps are sampled too. Samples stay on the fixed lattice and are
// never taken twice where widened spans overlap.
constexpr double kSpanPadding = 1.75;

// floor() for |x| < 2^62 without a libm call (the x86-64 baseline has no roundsd); the
// result equals std::floor's exactly.
inline int64_t floorToInt(double x)
{
    const int64_t i = int64_t(x);
    return i - int64_t(double(i) > x);
}

// The index-space ray the DDAs step along: origin, unit direction, 1/direction (±inf on
// an axis the ray does not move along).
struct IndexRay {
    double o[3], d[3], inv[3];
};

// A 3D DDA (Amanatides & Woo) over a lattice of cells, between ray parameters t0 and t1,
// starting in the cell that holds the ray's point at tLocate (clamped into the lattice when
// it is bounded). Calls cell(c, ta, tb) for each cell the ray crosses, in order, until it
// returns false (then returns false). The lattice (`Cells`) gives origin(a), size(),
// invSize() (exactly 1 / size: sizes are powers of two), dim(a) and kBounded (false: no
// bounds, the root level). The tree's levels below and the path tracer's majorant grid
// (volume/majorant_grid.h) step through theirs with it.
template <typename Cells, typename F>
bool ddaWalk(const IndexRay& r, const Cells& g, double tLocate, double t0, double t1, F&& cell)
{
    int64_t c[3];
    double tNext[3], tDelta[3];
    int step[3];
    for (int a = 0; a < 3; ++a) {
        int64_t ci = floorToInt((r.o[a] + r.d[a] * tLocate - g.origin(a)) * g.invSize());
        if constexpr (Cells::kBounded) ci = std::min<int64_t>(std::max<int64_t>(ci, 0), g.dim(a) - 1);
        c[a] = ci;
        if (r.d[a] > 0) {
            step[a] = 1;
            tNext[a] = (g.origin(a) + double(ci + 1) * g.size() - r.o[a]) * r.inv[a];
            tDelta[a] = g.size() * r.inv[a];
        } else if (r.d[a] < 0) {
            step[a] = -1;
            tNext[a] = (g.origin(a) + double(ci) * g.size() - r.o[a]) * r.inv[a];
            tDelta[a] = -g.size() * r.inv[a];
        } else {
            step[a] = 0;
            tNext[a] = tDelta[a] = std::numeric_limits<double>::infinity();
        }
    }
    double t = t0;
    while (t < t1) {
        const int a = tNext[0] < tNext[1] ? (tNext[0] < tNext[2] ? 0 : 2) : (tNext[1] < tNext[2] ? 1 : 2);
        const double te = std::min(tNext[a], t1);
        if (te > t && !cell(c, t, te)) return false;
        if (!(tNext[a] < t1)) break;
        t = std::max(t, tNext[a]);
        c[a] += step[a];
        tNext[a] += tDelta[a];
        if constexpr (Cells::kBounded) {
            if (c[a] < 0 || c[a] >= g.dim(a)) break;
        }
    }
    return true;
}

// The cells of side 2^CellLog2 of a node whose first cell starts at `base`, 2^DimLog2 cells
// per axis (DimLog2 < 0: unbounded, the root level).
template <int CellLog2, int DimLog2>
struct NodeCells {
    static constexpr bool kBounded = DimLog2 >= 0;
    const int64_t* base;
    double origin(int a) const { return double(base[a]); }
    static constexpr double size() { return double(int64_t(1) << CellLog2); }
    static constexpr double invSize() { return 1.0 / double(int64_t(1) << CellLog2); }
    static constexpr int64_t dim(int) { return DimLog2 < 0 ? 0 : int64_t(1) << DimLog2; }
};

// ddaWalk over a node's cells from the ray's point at t0.
template <int CellLog2, int DimLog2, typename F>
bool ddaCells(const IndexRay& r, const int64_t base[3], double t0, double t1, F&& cell)
{
    return ddaWalk(r, NodeCells<CellLog2, DimLog2>{base}, t0, t0, t1, cell);
}

// The hierarchical DDA's levels, coarsest first (OpenVDB's VolumeHDDA has one DDA per
// tree level; here a lower node is crossed in two steps, its 32³ blocks then their
// leaves, so that empty blocks cost one step). Each level names the cells its DDA steps
// through (2^kCellLog2 voxels wide, 2^kDimLog2 per axis of its node) and says what a
// cell holds: nothing, a span to sample (a leaf or an active tile), or a node to descend
// into (the next level's Node, whose first cell starts at childBase).
enum class Cell { Empty, Span, Descend };

template <int Level>
struct HddaLevel;

// The root: cells are upper nodes or root tiles, unbounded.
template <>
struct HddaLevel<0> {
    static constexpr int kCellLog2 = UpperLevel::kLog2, kDimLog2 = -1;
    struct Node {};
    using Child = const FogTree::Upper*;
    static Cell cell(const FogTree& tree, Node, const int64_t[3], const int64_t c[3], Child& child, int64_t childBase[3], int32_t&)
    {
        const FogTree::RootEntry* e = tree.findRoot(int32_t(c[0] * UpperLevel::kWidth), int32_t(c[1] * UpperLevel::kWidth),
                                                    int32_t(c[2] * UpperLevel::kWidth));
        if (!e) return Cell::Empty;
        if (e->upper < 0) return e->active ? Cell::Span : Cell::Empty;
        child = &tree.uppers[size_t(e->upper)];
        childBase[0] = e->x;
        childBase[1] = e->y;
        childBase[2] = e->z;
        return Cell::Descend;
    }
};

// An upper node: cells are lower nodes or tiles, 32 per axis.
template <>
struct HddaLevel<1> {
    static constexpr int kCellLog2 = UpperLevel::kChildLog2, kDimLog2 = UpperLevel::kLog2Dim;
    using Node = const FogTree::Upper*;
    using Child = const FogTree::Lower*;
    static Cell cell(const FogTree& tree, Node up, const int64_t base[3], const int64_t c[3], Child& child, int64_t childBase[3], int32_t&)
    {
        const uint32_t offset = UpperLevel::offsetOfLocal(uint32_t(c[0]), uint32_t(c[1]), uint32_t(c[2]));
        const int32_t lowerIndex = up->child[offset];
        if (lowerIndex < 0) return FogTree::bit(up->tileActive, offset) ? Cell::Span : Cell::Empty;
        child = &tree.lowers[size_t(lowerIndex)];
        for (int a = 0; a < 3; ++a) childBase[a] = base[a] + c[a] * UpperLevel::kChildWidth;
        return Cell::Descend;
    }
};

// A lower node: cells are its 4³ blocks of 4³ leaves; an empty block (occupied32) is skipped.
template <>
struct HddaLevel<2> {
    static constexpr int kCellLog2 = BlockLevel::kChildLog2, kDimLog2 = BlockLevel::kLog2Dim;
    using Node = const FogTree::Lower*;
    struct Child {
        const FogTree::Lower* low;
        int64_t block[3];  // the block's local coordinates in `low`
    };
    static Cell cell(const FogTree&, Node low, const int64_t base[3], const int64_t c[3], Child& child, int64_t childBase[3], int32_t&)
    {
        if (!((low->occupied32 >> BlockLevel::offsetOfLocal(uint32_t(c[0]), uint32_t(c[1]), uint32_t(c[2]))) & 1u)) return Cell::Empty;
        child.low = low;
        for (int a = 0; a < 3; ++a) {
            child.block[a] = c[a];
            childBase[a] = base[a] + c[a] * BlockLevel::kChildWidth;
        }
        return Cell::Descend;
    }
};

// A block: cells are leaves or tiles of the lower node, 4 per axis.
template <>
struct HddaLevel<3> {
    static constexpr int kCellLog2 = LeafInBlockLevel::kChildLog2, kDimLog2 = LeafInBlockLevel::kLog2Dim;
    using Node = HddaLevel<2>::Child;
    struct Child {};
    static Cell cell(const FogTree&, const Node& n, const int64_t[3], const int64_t c[3], Child&, int64_t[3], int32_t& leaf)
    {
        auto local = [&](int a) { return uint32_t((n.block[a] << kLeavesPerBlockLog2) + c[a]); };
        const uint32_t offset = LowerLevel::offsetOfLocal(local(0), local(1), local(2));
        leaf = n.low->child[offset];
        return (leaf >= 0 || FogTree::bit(n.low->tileActive, offset)) ? Cell::Span : Cell::Empty;
    }
};

constexpr int kHddaLevels = 4;
static_assert(HddaLevel<kHddaLevels - 1>::kCellLog2 == LeafLevel::kLog2, "the finest level's cells are leaves");
static_assert(HddaLevel<1>::kCellLog2 + HddaLevel<1>::kDimLog2 == HddaLevel<0>::kCellLog2 &&
                  HddaLevel<2>::kCellLog2 + HddaLevel<2>::kDimLog2 == HddaLevel<1>::kCellLog2 &&
                  HddaLevel<3>::kCellLog2 + HddaLevel<3>::kDimLog2 == HddaLevel<2>::kCellLog2,
              "each level's node is one cell of the level above");

// One level of the traversal: its DDA over `node` between t0 and t1, descending into the
// next level for every cell that holds a node, visit(ta, tb) for every span.
template <int Level, typename F>
bool marchLevel(const FogTree& tree, const IndexRay& r, const typename HddaLevel<Level>::Node& node, const int64_t base[3],
                double t0, double t1, F& visit)
{
    using L = HddaLevel<Level>;
    return ddaCells<L::kCellLog2, L::kDimLog2>(r, base, t0, t1, [&](const int64_t c[3], double ta, double tb) {
        typename L::Child child{};
        int64_t childBase[3];
        int32_t leaf = -1;
        switch (L::cell(tree, node, base, c, child, childBase, leaf)) {
        case Cell::Empty:
            return true;
        case Cell::Span:
            return bool(visit(ta, tb, leaf));
        case Cell::Descend:
            if constexpr (Level + 1 < kHddaLevels) return marchLevel<Level + 1>(tree, r, child, childBase, ta, tb, visit);
            break;
        }
        return true;
    });
}

// Sampling and traversal of one grid: cheap to make, one per task (it holds an accessor).
struct GridSampler {
    const FogGridData& d;
    const FogTree& tree;
    FogAccessor acc;
    // The neighbouring leaves a stencil across a leaf border reads: a second cache, so that
    // the ray's own leaf stays cached in `acc` (one cache thrashed between the two, a third
    // of the samples, those within a voxel of a leaf's far faces, resolved both every time).
    FogAccessor accNext;
    double boxMin[3] = {0, 0, 0}, boxMax[3] = {0, 0, 0};  // node box, widened by 2 voxels
    bool empty;

    explicit GridSampler(const FogGrid& g) : d(g.data()), tree(d.tree), acc(d.tree), accNext(d.tree), empty(g.empty())
    {
        if (!empty)
            for (int a = 0; a < 3; ++a) {
                boxMin[a] = double(d.nodeMin[a]) - 2.0;
                boxMax[a] = double(d.nodeMax[a]) + 2.0;
            }
    }

    // Clip the index ray o + t·dir, t ≥ 0, to the widened node box (slabs); false if it misses.
    bool clip(const double o[3], const double dir[3], double& t0, double& t1) const
    {
        t0 = 0.0;
        t1 = std::numeric_limits<double>::infinity();
        for (int a = 0; a < 3; ++a) {
            if (dir[a] == 0.0) {
                if (o[a] < boxMin[a] || o[a] > boxMax[a]) return false;
                continue;
            }
            double ta = (boxMin[a] - o[a]) / dir[a], tb = (boxMax[a] - o[a]) / dir[a];
            if (ta > tb) std::swap(ta, tb);
            t0 = std::max(t0, ta);
            t1 = std::min(t1, tb);
        }
        return t0 < t1;
    }

    // Trilinear density at an index position (vertex-centred). Reads the 2×2×2 stencil
    // straight from the leaf when it lies inside one (7/8 of the time per axis). A stencil
    // that holds no value > 0 (the leaf's zeroStencil, fog_tree.h: about half the samples of
    // a cloud field, at its edges) returns 0 without reading it: whatever it would give is
    // not > 0 either, and every caller treats a sample that is not > 0 (0, negative or NaN)
    // as no density.
    float sample(const double p[3])
    {
        const int32_t ix = int32_t(floorToInt(p[0])), iy = int32_t(floorToInt(p[1])), iz = int32_t(floorToInt(p[2]));
        const FogTree::Leaf* leaf = acc.probeLeaf(ix, iy, iz);
        if (leaf) {
            const uint32_t n = LeafLevel::offsetOf(ix, iy, iz);
            if ((leaf->zeroStencil[n >> 6] >> (n & 63)) & 1u) return 0.f;
        }
        const double fx = double(ix), fy = double(iy), fz = double(iz);
        const float wx = float(p[0] - fx), wy = float(p[1] - fy), wz = float(p[2] - fz);
        float v[8];
        constexpr int32_t kLast = LeafLevel::kDim - 1;  // local coordinate of a leaf's last voxel
        if (leaf && (ix & kLast) != kLast && (iy & kLast) != kLast && (iz & kLast) != kLast) {
            constexpr uint32_t sx = LeafLevel::kStrideX, sy = LeafLevel::kStrideY, sz = LeafLevel::kStrideZ;
            const float* b = leaf->values;
            const uint32_t off = LeafLevel::offsetOf(ix, iy, iz);
            v[0] = b[off];           v[1] = b[off + sz];
            v[2] = b[off + sy];      v[3] = b[off + sy + sz];
            v[4] = b[off + sx];      v[5] = b[off + sx + sz];
            v[6] = b[off + sx + sy]; v[7] = b[off + sx + sy + sz];
            return trilinear(v, wx, wy, wz);
        }
        return sampleAcross(ix, iy, iz, leaf, wx, wy, wz);
    }

    // v[(x<<2)|(y<<1)|z] mixed by the weights along x, y, z.
    static float trilinear(const float v[8], float wx, float wy, float wz)
    {
        const float c00 = v[0] + (v[1] - v[0]) * wz, c01 = v[2] + (v[3] - v[2]) * wz;
        const float c10 = v[4] + (v[5] - v[4]) * wz, c11 = v[6] + (v[7] - v[6]) * wz;
        const float c0 = c00 + (c01 - c00) * wy, c1 = c10 + (c11 - c10) * wy;
        return c0 + (c1 - c0) * wx;
    }

    // sample() of a stencil that crosses leaf borders or lies outside leaves (out of line: the
    // in-leaf case above stays small).
    __attribute__((noinline)) float sampleAcross(int32_t ix, int32_t iy, int32_t iz, const FogTree::Leaf* leaf, float wx, float wy, float wz)
    {
        constexpr int32_t kLast = LeafLevel::kDim - 1;
        float v[8];
        // The stencil crosses leaf borders (or lies outside leaves): look each leaf-sized
        // block it touches up once, 1 to 8 of them.
        const int cx = (ix & kLast) == kLast, cy = (iy & kLast) == kLast, cz = (iz & kLast) == kLast;
        const int cross = (cx << 2) | (cy << 1) | cz;
        const FogTree::Leaf* blockLeaf[8];
        float blockTile[8];
        blockLeaf[0] = leaf;
        blockTile[0] = leaf ? 0.f : acc.getValue(ix, iy, iz);
        // Inside one tile or empty block: the constant itself (what the trilinear mix of
        // eight equal values gives, exactly).
        if (cross == 0 && std::isfinite(blockTile[0])) return blockTile[0];
        for (int b = cross; b > 0; b = (b - 1) & cross) {  // the blocks across the borders
            const int32_t x = ix + ((b >> 2) & 1), y = iy + ((b >> 1) & 1), z = iz + (b & 1);
            blockLeaf[b] = accNext.probeLeaf(x, y, z);
            blockTile[b] = blockLeaf[b] ? 0.f : accNext.getValue(x, y, z);
        }
        // Per axis, the in-leaf offset of the stencil's near and far voxel (the far one is
        // the next leaf's first when the axis crosses) and which block holds the far one.
        constexpr uint32_t sx = LeafLevel::kStrideX, sy = LeafLevel::kStrideY, sz = LeafLevel::kStrideZ;
        const uint32_t lx = uint32_t(ix & kLast), ly = uint32_t(iy & kLast), lz = uint32_t(iz & kLast);
        const uint32_t ox[2] = {lx * sx, cx ? 0u : (lx + 1) * sx}, oy[2] = {ly * sy, cy ? 0u : (ly + 1) * sy},
                       oz[2] = {lz * sz, cz ? 0u : (lz + 1) * sz};
        for (int c = 0; c < 8; ++c) {
            const int dx = (c >> 2) & 1, dy = (c >> 1) & 1, dz = c & 1;
            const int b = c & cross;
            const FogTree::Leaf* l = blockLeaf[b];
            v[c] = l ? l->values[ox[dx] + oy[dy] + oz[dz]] : blockTile[b];
        }
        return trilinear(v, wx, wy, wz);
    }

    // The hierarchical DDA: visit(ta, tb, leaf) for every leaf (leaf: its index in the tree, −1 for a tile) and every active tile the ray
    // crosses between t0 and t1, in ray order, until visit returns false. Empty space
    // costs one DDA step per empty node at the coarsest level that is empty.
    template <typename F>
    void traverse(const double o[3], const double dir[3], double t0, double t1, F&& visit)
    {
        IndexRay r;
        for (int a = 0; a < 3; ++a) {
            r.o[a] = o[a];
            r.d[a] = dir[a];
            r.inv[a] = dir[a] != 0 ? 1.0 / dir[a] : std::numeric_limits<double>::infinity();
        }
        const int64_t origin[3] = {0, 0, 0};
        marchLevel<0>(tree, r, HddaLevel<0>::Node{}, origin, t0, t1, visit);
    }

};

} // namespace cloudbake::render
