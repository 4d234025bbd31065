#include "volume/majorant_grid.h"

#include <algorithm>

namespace cloudbake::render::reference {

namespace {

float positive(float v) { return v > 0.f ? v : 0.f; }  // NaN → 0

int64_t floorDivBy(int64_t v, int64_t B) { return v >= 0 ? v / B : -((-v + B - 1) / B); }

} // namespace

MajorantGrid::MajorantGrid(const FogGridData& d)
{
    if (d.activeVoxels == 0 && d.tree.leafCount == 0) return;
    int64_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
        lo[a] = int64_t(d.nodeMin[a]) - 2;
        hi[a] = int64_t(d.nodeMax[a]) + 2;
    }
    // The finest cells within the budget: tight bounds mean few null collisions, and the DDA
    // step per cell costs far less than a density lookup.
    int log2 = 1;
    for (; log2 < 30; ++log2) {
        const int64_t B = int64_t(1) << log2;
        double n = 1;
        for (int a = 0; a < 3; ++a) n *= double(floorDivBy(hi[a], B) - floorDivBy(lo[a], B) + 2);
        if (n <= kMaxMajorantCells) break;
    }
    const int64_t B = int64_t(1) << log2;
    int64_t c0[3];
    for (int a = 0; a < 3; ++a) {
        c0[a] = floorDivBy(lo[a], B);
        // One more cell on the far side: the +1 neighbour every cell reads exists.
        mDim[a] = floorDivBy(hi[a], B) - c0[a] + 2;
        mOrigin[a] = double(c0[a] * B);
    }
    mCell = double(B);
    mInvCell = 1.0 / mCell;  // exact: B is a power of two
    const size_t n = size_t(mDim[0] * mDim[1] * mDim[2]);
    std::vector<float> rawMax(n, 0.f), rawMin(n, std::numeric_limits<float>::infinity());
    std::vector<double> covered(n, 0.0);  // voxels of the cell painted (regions are disjoint)
    // Paint the index box [org, org + w)³ holding values in [vmin, vmax] into the cells it overlaps.
    auto paint = [&](int64_t x0, int64_t y0, int64_t z0, int64_t w, float vmin, float vmax) {
        vmin = positive(vmin);
        vmax = positive(vmax);
        const int64_t org[3] = {x0, y0, z0};
        int64_t a0[3], a1[3];
        for (int a = 0; a < 3; ++a) {
            a0[a] = std::max<int64_t>(floorDivBy(org[a], B) - c0[a], 0);
            a1[a] = std::min<int64_t>(floorDivBy(org[a] + w - 1, B) - c0[a], mDim[a] - 1);
            if (a0[a] > a1[a]) return;
        }
        auto overlap = [&](int a, int64_t c) {
            const int64_t s = (c + c0[a]) * B;
            return double(std::min(s + B, org[a] + w) - std::max(s, org[a]));
        };
        for (int64_t x = a0[0]; x <= a1[0]; ++x)
            for (int64_t y = a0[1]; y <= a1[1]; ++y)
                for (int64_t z = a0[2]; z <= a1[2]; ++z) {
                    const size_t i = index(x, y, z);
                    rawMax[i] = std::max(rawMax[i], vmax);
                    rawMin[i] = std::min(rawMin[i], vmin);
                    covered[i] += overlap(0, x) * overlap(1, y) * overlap(2, z);
                }
    };
    const FogTree& t = d.tree;
    const int64_t sub = std::min<int64_t>(B, LeafLevel::kWidth);  // the blocks a leaf is painted in
    for (const FogTree::RootEntry& e : t.root) {
        if (e.upper < 0) {
            paint(e.x, e.y, e.z, UpperLevel::kWidth, e.value, e.value);
            continue;
        }
        const FogTree::Upper& up = t.uppers[size_t(e.upper)];
        const int32_t uo[3] = {e.x, e.y, e.z};
        for (uint32_t i = 0; i < UpperLevel::kCount; ++i) {
            int32_t lc[3];
            UpperLevel::coordOf(uo, i, lc);
            if (up.child[i] < 0) {
                paint(lc[0], lc[1], lc[2], UpperLevel::kChildWidth, up.tile[i], up.tile[i]);
                continue;
            }
            const FogTree::Lower& low = t.lowers[size_t(up.child[i])];
            for (uint32_t j = 0; j < LowerLevel::kCount; ++j) {
                int32_t fc[3];
                LowerLevel::coordOf(lc, j, fc);
                if (low.child[j] < 0) {
                    paint(fc[0], fc[1], fc[2], LowerLevel::kChildWidth, low.tile[j], low.tile[j]);
                    continue;
                }
                const FogTree::Leaf& leaf = t.leaves[size_t(low.child[j])];
                for (int64_t bx = 0; bx < LeafLevel::kWidth; bx += sub)
                    for (int64_t by = 0; by < LeafLevel::kWidth; by += sub)
                        for (int64_t bz = 0; bz < LeafLevel::kWidth; bz += sub) {
                            float mx = 0.f, mn = std::numeric_limits<float>::infinity();
                            for (int64_t x = bx; x < bx + sub; ++x)
                                for (int64_t y = by; y < by + sub; ++y)
                                    for (int64_t z = bz; z < bz + sub; ++z) {
                                        const float v = positive(leaf.values[LeafLevel::offsetOfLocal(uint32_t(x), uint32_t(y), uint32_t(z))]);
                                        mx = std::max(mx, v);
                                        mn = std::min(mn, v);
                                    }
                            paint(fc[0] + bx, fc[1] + by, fc[2] + bz, sub, mn, mx);
                        }
            }
        }
    }
    const double full = double(B) * double(B) * double(B);
    const float bg = positive(t.background);
    for (size_t i = 0; i < n; ++i)
        if (covered[i] < full) {
            rawMax[i] = std::max(rawMax[i], bg);
            rawMin[i] = std::min(rawMin[i], bg);
        }
    // A cell's bounds: itself and its seven neighbours on the + sides (the trilinear stencil).
    mMaj.assign(n, 0.f);
    mMin.assign(n, 0.f);
    constexpr float kUp = 1.0f + 1e-5f, kDown = 1.0f - 1e-5f;
    for (int64_t x = 0; x < mDim[0]; ++x)
        for (int64_t y = 0; y < mDim[1]; ++y)
            for (int64_t z = 0; z < mDim[2]; ++z) {
                float mx = 0.f, mn = std::numeric_limits<float>::infinity();
                for (int dx = 0; dx < 2; ++dx)
                    for (int dy = 0; dy < 2; ++dy)
                        for (int dz = 0; dz < 2; ++dz) {
                            const int64_t X = x + dx, Y = y + dy, Z = z + dz;
                            if (X >= mDim[0] || Y >= mDim[1] || Z >= mDim[2]) {
                                mn = std::min(mn, bg);
                                continue;
                            }
                            mx = std::max(mx, rawMax[index(X, Y, Z)]);
                            mn = std::min(mn, rawMin[index(X, Y, Z)]);
                        }
                const size_t i = index(x, y, z);
                mMaj[i] = mx * kUp;
                mMin[i] = std::isfinite(mn) ? std::min(mn * kDown, mMaj[i]) : 0.f;
                mMax = std::max(mMax, mMaj[i]);
            }
}

} // namespace cloudbake::render::reference
