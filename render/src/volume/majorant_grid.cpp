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
    int log2 = kMinMajorantCellLog2;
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
        // One more cell on the far side: the support of the last cells lies in the lattice.
        mDim[a] = floorDivBy(hi[a], B) - c0[a] + 2;
        mOrigin[a] = double(c0[a] * B);
    }
    mCell = double(B);
    mInvCell = 1.0 / mCell;  // exact: B is a power of two
    const size_t n = size_t(mDim[0] * mDim[1] * mDim[2]);
    // Per cell: the largest and smallest value of the voxels of its trilinear support
    // [c·B, c·B + B]³ (B + 1 voxels per axis: a point of the cell reads floor(p) + {0, 1}).
    std::vector<float> hiV(n, 0.f), loV(n, std::numeric_limits<float>::infinity());
    std::vector<double> covered(n, 0.0);  // voxels of the cell itself painted (regions are disjoint)
    // The cells whose support meets voxels [v0, v1] along an axis: c·B ≤ v1 and c·B + B ≥ v0.
    auto cellRange = [&](int a, int64_t v0, int64_t v1, int64_t& lo, int64_t& hi) {
        lo = std::max<int64_t>(floorDivBy(v0 - 1, B) - c0[a], 0);
        hi = std::min<int64_t>(floorDivBy(v1, B) - c0[a], mDim[a] - 1);
        return lo <= hi;
    };
    // A constant region: the index box [org, org + w)³ holding v.
    auto paintTile = [&](int64_t x0, int64_t y0, int64_t z0, int64_t w, float v) {
        v = positive(v);
        const int64_t org[3] = {x0, y0, z0};
        int64_t a0[3], a1[3];
        for (int a = 0; a < 3; ++a)
            if (!cellRange(a, org[a], org[a] + w - 1, a0[a], a1[a])) return;
        auto overlap = [&](int a, int64_t c) {
            const int64_t s = (c + c0[a]) * B;
            return double(std::max<int64_t>(0, std::min(s + B, org[a] + w) - std::max(s, org[a])));
        };
        for (int64_t x = a0[0]; x <= a1[0]; ++x)
            for (int64_t y = a0[1]; y <= a1[1]; ++y)
                for (int64_t z = a0[2]; z <= a1[2]; ++z) {
                    const size_t i = index(x, y, z);
                    hiV[i] = std::max(hiV[i], v);
                    loV[i] = std::min(loV[i], v);
                    covered[i] += overlap(0, x) * overlap(1, y) * overlap(2, z);
                }
    };
    // A leaf, voxel by voxel: each cell its voxels' supports reach gets the exact extremes of
    // the leaf's voxels in its support.
    auto paintLeaf = [&](const int32_t o[3], const FogTree::Leaf& leaf) {
        constexpr int64_t W = LeafLevel::kWidth;
        int64_t a0[3], a1[3];
        for (int a = 0; a < 3; ++a) cellRange(a, o[a], o[a] + W - 1, a0[a], a1[a]);
        for (int64_t x = a0[0]; x <= a1[0]; ++x) {
            const int64_t sx = (x + c0[0]) * B - o[0], ex0 = std::max<int64_t>(sx, 0), ex1 = std::min<int64_t>(sx + B, W - 1);
            for (int64_t y = a0[1]; y <= a1[1]; ++y) {
                const int64_t sy = (y + c0[1]) * B - o[1], ey0 = std::max<int64_t>(sy, 0), ey1 = std::min<int64_t>(sy + B, W - 1);
                for (int64_t z = a0[2]; z <= a1[2]; ++z) {
                    const int64_t sz = (z + c0[2]) * B - o[2], ez0 = std::max<int64_t>(sz, 0), ez1 = std::min<int64_t>(sz + B, W - 1);
                    float mx = 0.f, mn = std::numeric_limits<float>::infinity();
                    for (int64_t i = ex0; i <= ex1; ++i)
                        for (int64_t j = ey0; j <= ey1; ++j)
                            for (int64_t k = ez0; k <= ez1; ++k) {
                                const float v = positive(leaf.values[LeafLevel::offsetOfLocal(uint32_t(i), uint32_t(j), uint32_t(k))]);
                                mx = std::max(mx, v);
                                mn = std::min(mn, v);
                            }
                    const size_t c = index(x, y, z);
                    hiV[c] = std::max(hiV[c], mx);
                    loV[c] = std::min(loV[c], mn);
                    const int64_t ox = std::min<int64_t>(sx + B, W) - std::max<int64_t>(sx, 0),
                                  oy = std::min<int64_t>(sy + B, W) - std::max<int64_t>(sy, 0),
                                  oz = std::min<int64_t>(sz + B, W) - std::max<int64_t>(sz, 0);
                    if (ox > 0 && oy > 0 && oz > 0) covered[c] += double(ox) * double(oy) * double(oz);
                }
            }
        }
    };
    const FogTree& t = d.tree;
    for (const FogTree::RootEntry& e : t.root) {
        if (e.upper < 0) {
            paintTile(e.x, e.y, e.z, UpperLevel::kWidth, e.value);
            continue;
        }
        const FogTree::Upper& up = t.uppers[size_t(e.upper)];
        const int32_t uo[3] = {e.x, e.y, e.z};
        for (uint32_t i = 0; i < UpperLevel::kCount; ++i) {
            int32_t lc[3];
            UpperLevel::coordOf(uo, i, lc);
            if (up.child[i] < 0) {
                paintTile(lc[0], lc[1], lc[2], UpperLevel::kChildWidth, up.tile[i]);
                continue;
            }
            const FogTree::Lower& low = t.lowers[size_t(up.child[i])];
            for (uint32_t j = 0; j < LowerLevel::kCount; ++j) {
                int32_t fc[3];
                LowerLevel::coordOf(lc, j, fc);
                if (low.child[j] < 0)
                    paintTile(fc[0], fc[1], fc[2], LowerLevel::kChildWidth, low.tile[j]);
                else
                    paintLeaf(fc, t.leaves[size_t(low.child[j])]);
            }
        }
    }
    // The part of a support nothing covers holds the background: a support is covered when
    // the cell and its seven neighbours on the + sides are (conservative: the neighbours'
    // far voxels are not in the support).
    const double full = double(B) * double(B) * double(B);
    const float bg = positive(t.background);
    constexpr float kUp = 1.0f + 1e-5f, kDown = 1.0f - 1e-5f;
    mBounds.assign(n, Bounds{});
    for (int a = 0; a < 3; ++a) mBlockDim[a] = (mDim[a] + kBlockCells - 1) >> kBlockLog2;
    mBlockOccupied.assign(size_t(mBlockDim[0] * mBlockDim[1] * mBlockDim[2]), 0);
    for (int64_t x = 0; x < mDim[0]; ++x)
        for (int64_t y = 0; y < mDim[1]; ++y)
            for (int64_t z = 0; z < mDim[2]; ++z) {
                bool all = true;
                for (int m = 0; m < 8 && all; ++m) {
                    const int64_t X = x + (m >> 2), Y = y + ((m >> 1) & 1), Z = z + (m & 1);
                    all = X < mDim[0] && Y < mDim[1] && Z < mDim[2] && covered[index(X, Y, Z)] >= full;
                }
                const size_t i = index(x, y, z);
                float mx = hiV[i], mn = loV[i];
                if (!all) {
                    mx = std::max(mx, bg);
                    mn = std::min(mn, bg);
                }
                Bounds& b = mBounds[i];
                b.maj = mx * kUp;
                if (!std::isfinite(b.maj) && !mNonFinite) {
                    mNonFinite = true;
                    const int64_t cc[3] = {x, y, z};
                    for (int a = 0; a < 3; ++a) mNonFiniteVoxel[a] = (cc[a] + c0[a]) * B;
                }
                b.min = std::isfinite(mn) ? std::min(mn * kDown, b.maj) : 0.f;
                mMax = std::max(mMax, b.maj);
                if (b.maj > 0.f) mBlockOccupied[blockIndex(x >> kBlockLog2, y >> kBlockLog2, z >> kBlockLog2)] = 1;
            }
}

} // namespace cloudbake::render::reference
