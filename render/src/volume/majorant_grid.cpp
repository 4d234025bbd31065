#include "volume/majorant_grid.h"

#include <algorithm>

namespace cloudbake::render::reference {

namespace {

float positive(float v) { return v > 0.f ? v : 0.f; }  // NaN → 0

} // namespace

MajorantGrid::MajorantGrid(const FogGridData& d)
{
    if (d.activeVoxels == 0 && d.tree.leafCount == 0) return;
    int64_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
        lo[a] = int64_t(d.nodeMin[a]) - 2;
        hi[a] = int64_t(d.nodeMax[a]) + 2;
    }
    auto floorDivBy = [](int64_t v, int64_t B) { return v >= 0 ? v / B : -((-v + B - 1) / B); };
    int log2 = LeafLevel::kLog2;
    for (; log2 < 30; ++log2) {
        const int64_t B = int64_t(1) << log2;
        double n = 1;
        for (int a = 0; a < 3; ++a) n *= double(floorDivBy(hi[a], B) - floorDivBy(lo[a], B) + 2);
        if (n <= kMaxMajorantCells) break;
    }
    const int64_t B = int64_t(1) << log2;
    auto floorDiv = [&](int64_t v) { return v >= 0 ? v / B : -((-v + B - 1) / B); };
    int64_t c0[3];
    for (int a = 0; a < 3; ++a) {
        c0[a] = floorDiv(lo[a]);
        // One more cell on the far side: the +1 neighbour every cell reads exists.
        mDim[a] = floorDiv(hi[a]) - c0[a] + 2;
        mOrigin[a] = double(c0[a] * B);
    }
    mCell = double(B);
    const size_t n = size_t(mDim[0] * mDim[1] * mDim[2]);
    std::vector<float> raw(n, positive(d.tree.background));
    // Paint the index box [x0, x0 + w)³ with v (max) into the cells it overlaps.
    auto paint = [&](int64_t x0, int64_t y0, int64_t z0, int64_t w, float v) {
        v = positive(v);
        if (!(v > 0.f)) return;
        const int64_t org[3] = {x0, y0, z0};
        int64_t a0[3], a1[3];
        for (int a = 0; a < 3; ++a) {
            a0[a] = std::max<int64_t>(floorDiv(org[a]) - c0[a], 0);
            a1[a] = std::min<int64_t>(floorDiv(org[a] + w - 1) - c0[a], mDim[a] - 1);
            if (a0[a] > a1[a]) return;
        }
        for (int64_t x = a0[0]; x <= a1[0]; ++x)
            for (int64_t y = a0[1]; y <= a1[1]; ++y)
                for (int64_t z = a0[2]; z <= a1[2]; ++z) {
                    float& r = raw[size_t((x * mDim[1] + y) * mDim[2] + z)];
                    r = std::max(r, v);
                }
    };
    const FogTree& t = d.tree;
    for (const FogTree::RootEntry& e : t.root) {
        if (e.upper < 0) {
            paint(e.x, e.y, e.z, UpperLevel::kWidth, e.value);
            continue;
        }
        const FogTree::Upper& up = t.uppers[size_t(e.upper)];
        const int32_t uo[3] = {e.x, e.y, e.z};
        for (uint32_t i = 0; i < UpperLevel::kCount; ++i) {
            int32_t lc[3];
            UpperLevel::coordOf(uo, i, lc);
            if (up.child[i] < 0) {
                paint(lc[0], lc[1], lc[2], UpperLevel::kChildWidth, up.tile[i]);
                continue;
            }
            const FogTree::Lower& low = t.lowers[size_t(up.child[i])];
            for (uint32_t j = 0; j < LowerLevel::kCount; ++j) {
                int32_t fc[3];
                LowerLevel::coordOf(lc, j, fc);
                if (low.child[j] < 0) {
                    paint(fc[0], fc[1], fc[2], LowerLevel::kChildWidth, low.tile[j]);
                    continue;
                }
                const FogTree::Leaf& leaf = t.leaves[size_t(low.child[j])];
                float m = 0.f;
                for (uint32_t k = 0; k < LeafLevel::kCount; ++k) m = std::max(m, positive(leaf.values[k]));
                paint(fc[0], fc[1], fc[2], LeafLevel::kWidth, m);
            }
        }
    }
    // A cell's majorant: itself and its seven neighbours on the + sides (the trilinear stencil).
    mMaj.assign(n, 0.f);
    constexpr float kMargin = 1.0f + 1e-5f;
    for (int64_t x = 0; x < mDim[0]; ++x)
        for (int64_t y = 0; y < mDim[1]; ++y)
            for (int64_t z = 0; z < mDim[2]; ++z) {
                float m = 0.f;
                for (int dx = 0; dx < 2; ++dx)
                    for (int dy = 0; dy < 2; ++dy)
                        for (int dz = 0; dz < 2; ++dz) {
                            const int64_t X = std::min(x + dx, mDim[0] - 1), Y = std::min(y + dy, mDim[1] - 1),
                                          Z = std::min(z + dz, mDim[2] - 1);
                            m = std::max(m, raw[size_t((X * mDim[1] + Y) * mDim[2] + Z)]);
                        }
                mMaj[size_t((x * mDim[1] + y) * mDim[2] + z)] = m * kMargin;
                mMax = std::max(mMax, m * kMargin);
            }
}

} // namespace cloudbake::render::reference
