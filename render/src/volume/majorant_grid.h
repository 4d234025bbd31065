// volume/majorant_grid.h (private to render/src) — bounds on the density for the path
// tracer's delta and ratio tracking, taken from the FogTree's nodes (as pbrt-v4's MajorantGrid,
// but aligned to the tree's leaves instead of a fixed 16³ lattice over the bounds).
//
// A dense lattice of cells of side B = 2^k voxels (k ≥ kMinMajorantCellLog2, the smallest with
// at most kMaxMajorantCells cells) covering the grid's node box widened by 2 voxels, aligned to
// the tree's leaves. The density at an index point p is the trilinear mix of the voxels
// floor(p) + {0,1}³, so over a cell c it reads exactly the voxels of its support
// [c·B, c·B + B]³; a cell's majorant (minorant) is the largest (smallest) value there: leaves
// voxel by voxel, tiles of any level by their value, and the background where the cells the
// support reaches are not all covered. Negative and NaN values count as 0 (the samplers treat
// them as no density); +inf cannot be bounded (nor a value within the margin of the float
// range), and finite() tells the renderer to refuse such a grid. A small relative margin
// covers float rounding in the trilinear lerps.
// The minorant is the control density of decomposition tracking (Kutz et al. 2017) and of
// residual ratio tracking (Novák et al. 2014): inside a cloud most collisions need no lookup.
#pragma once

#include "integrators/traversal.h"
#include "volume/fog_tree.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace cloudbake::render::reference {

constexpr double kMaxMajorantCells = 4.0 * 1024 * 1024;
// The finest cells: 2 voxels (with exact supports, 1-voxel cells halved the density lookups
// on congestus but cost as much in cell steps).
constexpr int kMinMajorantCellLog2 = 1;

class MajorantGrid {
public:
    explicit MajorantGrid(const FogGridData& d);

    bool empty() const { return mBounds.empty(); }
    double cellSize() const { return mCell; }
    int64_t cellCount() const { return int64_t(mBounds.size()); }
    float maxValue() const { return mMax; }
    // False when some cell's majorant is +inf (a voxel or tile of +inf, or a value whose
    // margin overflows a float): delta tracking would step by zero forever there.
    // nonFiniteVoxel() is the first such cell's lowest index voxel (in x, then y, then z order).
    bool finite() const { return !mNonFinite; }
    const int64_t* nonFiniteVoxel() const { return mNonFiniteVoxel; }
    // The majorant and minorant of cell (cx, cy, cz) (0 ≤ c < dims).
    size_t index(int64_t cx, int64_t cy, int64_t cz) const { return size_t((cx * mDim[1] + cy) * mDim[2] + cz); }
    float at(int64_t cx, int64_t cy, int64_t cz) const { return mBounds[index(cx, cy, cz)].maj; }
    float minAt(int64_t cx, int64_t cy, int64_t cz) const { return mBounds[index(cx, cy, cz)].min; }

    // The majorant at an index point (0 outside the lattice).
    float majorantAt(const double p[3]) const
    {
        int64_t c[3];
        return cellOf(p, c) ? at(c[0], c[1], c[2]) : 0.f;
    }
    float minorantAt(const double p[3]) const
    {
        int64_t c[3];
        return cellOf(p, c) ? minAt(c[0], c[1], c[2]) : 0.f;
    }

    // Calls seg(ta, tb, majorant, minorant) for each cell of majorant > 0 the index ray o + t·d
    // crosses between t0 and t1, in order, until seg returns false. Outside the lattice and in
    // cells of majorant 0 nothing is called (density 0).
    template <typename F>
    void forEachSegment(const double o[3], const double d[3], double t0, double t1, F&& seg) const
    {
        if (mBounds.empty() || !(t0 < t1)) return;
        // Clip to the lattice. One division per axis (the reciprocal direction), and a floor
        // without libm's call: this runs once per free flight and shadow ray.
        double inv[3];
        for (int a = 0; a < 3; ++a) {
            const double lo = mOrigin[a], hi = mOrigin[a] + double(mDim[a]) * mCell;
            if (d[a] == 0.0) {
                if (o[a] < lo || o[a] >= hi) return;
                inv[a] = 0.0;
                continue;
            }
            inv[a] = 1.0 / d[a];
            double ta = (lo - o[a]) * inv[a], tb = (hi - o[a]) * inv[a];
            if (ta > tb) std::swap(ta, tb);
            t0 = std::max(t0, ta);
            t1 = std::min(t1, tb);
        }
        if (!(t0 < t1)) return;
        // A 3D DDA (Amanatides & Woo) over the cells, which jumps over a block of empty cells
        // in one step: the air around and inside a cloud is about half the cells a ray crosses.
        const double tm = 0.5 * (t0 + std::min(t1, t0 + 1e-3 * mCell));  // a point just inside
        int64_t c[3], step[3];
        double tNext[3], tDelta[3];
        for (int a = 0; a < 3; ++a) {
            c[a] = std::min<int64_t>(std::max<int64_t>(floorToInt((o[a] + d[a] * tm - mOrigin[a]) * mInvCell), 0), mDim[a] - 1);
            step[a] = d[a] > 0 ? 1 : (d[a] < 0 ? -1 : 0);
            setAxis(o, d, inv, a, c[a], step[a], tNext[a], tDelta[a]);
        }
        double t = t0;
        for (;;) {
            if (!mBlockOccupied[blockIndex(c[0] >> kBlockLog2, c[1] >> kBlockLog2, c[2] >> kBlockLog2)]) {
                // Leave the block: the first axis to cross its far side, the others located there.
                double tExit = std::numeric_limits<double>::infinity();
                int ax = -1;
                for (int a = 0; a < 3; ++a) {
                    if (step[a] == 0) continue;
                    const int64_t b0 = (c[a] >> kBlockLog2) << kBlockLog2;
                    const int64_t crossings = step[a] > 0 ? b0 + kBlockCells - c[a] : c[a] - b0 + 1;
                    const double te = tNext[a] + double(crossings - 1) * tDelta[a];
                    if (te < tExit) tExit = te, ax = a;
                }
                if (ax < 0 || !(tExit < t1)) return;
                t = std::max(t, tExit);
                for (int a = 0; a < 3; ++a) {
                    const int64_t b0 = (c[a] >> kBlockLog2) << kBlockLog2;
                    if (a == ax) {
                        c[a] = step[a] > 0 ? b0 + kBlockCells : b0 - 1;
                        if (c[a] < 0 || c[a] >= mDim[a]) return;
                    } else if (step[a] != 0) {
                        const int64_t ci = floorToInt((o[a] + d[a] * t - mOrigin[a]) * mInvCell);
                        c[a] = std::min<int64_t>(std::max<int64_t>(ci, b0), std::min<int64_t>(b0 + kBlockCells, mDim[a]) - 1);
                    }
                    setAxis(o, d, inv, a, c[a], step[a], tNext[a], tDelta[a]);
                }
                continue;
            }
            const int a = tNext[0] < tNext[1] ? (tNext[0] < tNext[2] ? 0 : 2) : (tNext[1] < tNext[2] ? 1 : 2);
            const double te = std::min(tNext[a], t1);
            if (te > t) {
                const Bounds& b = mBounds[index(c[0], c[1], c[2])];
                if (b.maj > 0.f && !seg(t, te, b.maj, b.min)) return;
            }
            if (!(tNext[a] < t1)) return;
            t = std::max(t, tNext[a]);
            c[a] += step[a];
            tNext[a] += tDelta[a];
            if (c[a] < 0 || c[a] >= mDim[a]) return;
        }
    }

private:
    struct Bounds {
        float maj = 0.f, min = 0.f;
    };
    // Blocks of 2^kBlockLog2 cells per axis, flagged when a cell holds a majorant > 0.
    static constexpr int kBlockLog2 = 3;
    static constexpr int64_t kBlockCells = int64_t(1) << kBlockLog2;
    size_t blockIndex(int64_t bx, int64_t by, int64_t bz) const { return size_t((bx * mBlockDim[1] + by) * mBlockDim[2] + bz); }
    bool cellOf(const double p[3], int64_t c[3]) const
    {
        for (int a = 0; a < 3; ++a) {
            c[a] = int64_t(std::floor((p[a] - mOrigin[a]) / mCell));
            if (c[a] < 0 || c[a] >= mDim[a]) return false;
        }
        return true;
    }
    // The DDA's state along axis a in cell ci: the parameter of the next crossing and between crossings.
    void setAxis(const double o[3], const double d[3], const double inv[3], int a, int64_t ci, int64_t step, double& tNext,
                 double& tDelta) const
    {
        if (step > 0) {
            tNext = (mOrigin[a] + double(ci + 1) * mCell - o[a]) * inv[a];
            tDelta = mCell * inv[a];
        } else if (step < 0) {
            tNext = (mOrigin[a] + double(ci) * mCell - o[a]) * inv[a];
            tDelta = -mCell * inv[a];
        } else {
            tNext = tDelta = std::numeric_limits<double>::infinity();
        }
        (void)d;
    }
    double mCell = 8, mInvCell = 1.0 / 8;
    double mOrigin[3] = {0, 0, 0};
    int64_t mDim[3] = {0, 0, 0}, mBlockDim[3] = {0, 0, 0};
    std::vector<Bounds> mBounds;
    std::vector<uint8_t> mBlockOccupied;
    float mMax = 0.f;
    bool mNonFinite = false;
    int64_t mNonFiniteVoxel[3] = {0, 0, 0};
};

} // namespace cloudbake::render::reference
