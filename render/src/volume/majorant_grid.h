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
// them as no density). A small relative margin covers float rounding in the trilinear lerps.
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

    bool empty() const { return mMaj.empty(); }
    double cellSize() const { return mCell; }
    int64_t cellCount() const { return int64_t(mMaj.size()); }
    float maxValue() const { return mMax; }
    // The majorant and minorant of cell (cx, cy, cz) (0 ≤ c < dims).
    size_t index(int64_t cx, int64_t cy, int64_t cz) const { return size_t((cx * mDim[1] + cy) * mDim[2] + cz); }
    float at(int64_t cx, int64_t cy, int64_t cz) const { return mMaj[index(cx, cy, cz)]; }
    float minAt(int64_t cx, int64_t cy, int64_t cz) const { return mMin[index(cx, cy, cz)]; }

    // The majorant at an index point (0 outside the lattice).
    float majorantAt(const double p[3]) const
    {
        int64_t c[3];
        for (int a = 0; a < 3; ++a) {
            c[a] = int64_t(std::floor((p[a] - mOrigin[a]) / mCell));
            if (c[a] < 0 || c[a] >= mDim[a]) return 0.f;
        }
        return at(c[0], c[1], c[2]);
    }
    float minorantAt(const double p[3]) const
    {
        int64_t c[3];
        for (int a = 0; a < 3; ++a) {
            c[a] = int64_t(std::floor((p[a] - mOrigin[a]) / mCell));
            if (c[a] < 0 || c[a] >= mDim[a]) return 0.f;
        }
        return minAt(c[0], c[1], c[2]);
    }

    // Calls seg(ta, tb, majorant, minorant) for each cell the index ray o + t·d crosses between t0 and t1,
    // in order, until seg returns false. Outside the lattice nothing is called (density 0).
    template <typename F>
    void forEachSegment(const double o[3], const double d[3], double t0, double t1, F&& seg) const
    {
        if (mMaj.empty() || !(t0 < t1)) return;
        // Clip to the lattice.
        // One division per axis (the reciprocal direction), and a floor without libm's call:
        // this runs once per free flight and shadow ray, tens of times per path in a cloud.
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
        const double tm = 0.5 * (t0 + std::min(t1, t0 + 1e-3 * mCell));  // a point just inside
        IndexRay r;
        for (int k = 0; k < 3; ++k) r.o[k] = o[k], r.d[k] = d[k], r.inv[k] = inv[k];
        ddaWalk(r, Cells{*this}, tm, t0, t1, [&](const int64_t c[3], double ta, double tb) {
            const size_t i = index(c[0], c[1], c[2]);
            return bool(seg(ta, tb, mMaj[i], mMin[i]));
        });
    }

private:
    // The lattice as the DDA (integrators/traversal.h) sees it.
    struct Cells {
        static constexpr bool kBounded = true;
        const MajorantGrid& g;
        double origin(int a) const { return g.mOrigin[a]; }
        double size() const { return g.mCell; }
        double invSize() const { return g.mInvCell; }
        int64_t dim(int a) const { return g.mDim[a]; }
    };
    double mCell = 8, mInvCell = 1.0 / 8;
    double mOrigin[3] = {0, 0, 0};
    int64_t mDim[3] = {0, 0, 0};
    std::vector<float> mMaj, mMin;
    float mMax = 0.f;
};

} // namespace cloudbake::render::reference
