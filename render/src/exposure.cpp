// The grid's default κ and the image's κ diagnosis (see exposure.h).
#include "cloudbake/render/exposure.h"

#include "cloudbake/render/fog_tree.h"
#include "cloudbake/strings.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

namespace cloudbake::render {

double densestColumn(const FogGrid& grid, const Vec3& viewDir)
{
    if (!grid.valid() || grid.empty()) return 0.0;
    const FogGridData& d = grid.data();
    const double len = length(viewDir);
    if (!(len > 0)) return 0.0;
    // Index displacement per world unit along the view: the column axis is its largest.
    const Vec3 e = d.worldToIndex.applyLinear(viewDir * (1.0 / len));
    int a = 0;
    for (int i = 1; i < 3; ++i)
        if (std::abs(e[i]) > std::abs(e[a])) a = i;
    if (!(std::abs(e[a]) > 0)) return 0.0;
    const double worldPerVoxel = 1.0 / std::abs(e[a]);
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    const int64_t loB = d.indexMin[b], loC = d.indexMin[c];
    const int64_t extB = int64_t(d.indexMax[b]) - loB + 1, extC = int64_t(d.indexMax[c]) - loC + 1;
    const int64_t s = std::max<int64_t>(1, (std::max(extB, extC) + kColumnBins - 1) / kColumnBins);
    const int64_t nb = (extB + s - 1) / s, nc = (extC + s - 1) / s;
    std::vector<double> sum(size_t(nb * nc), 0.0);
    auto good = [](float v) { return std::isfinite(v) && v > 0.f; };
    // A tile of width w at origin o with value v: v·w on each of its columns in the box.
    auto tile = [&](const int32_t o[3], int64_t w, float v) {
        if (!good(v)) return;
        const int64_t b0 = std::max<int64_t>(o[b], loB), b1 = std::min<int64_t>(int64_t(o[b]) + w, loB + extB);
        const int64_t c0 = std::max<int64_t>(o[c], loC), c1 = std::min<int64_t>(int64_t(o[c]) + w, loC + extC);
        for (int64_t bb = (b0 - loB) / s; bb * s + loB < b1; ++bb)
            for (int64_t cc = (c0 - loC) / s; cc * s + loC < c1; ++cc) {
                const int64_t ob = std::min(b1, loB + (bb + 1) * s) - std::max(b0, loB + bb * s);
                const int64_t oc = std::min(c1, loC + (cc + 1) * s) - std::max(c0, loC + cc * s);
                if (ob > 0 && oc > 0) sum[size_t(bb * nc + cc)] += double(v) * double(w) * double(ob * oc);
            }
    };
    const FogTree& t = d.tree;
    for (const FogTree::RootEntry& r : t.root) {
        const int32_t ro[3] = {r.x, r.y, r.z};
        if (r.upper < 0) {
            if (r.active) tile(ro, UpperLevel::kWidth, r.value);
            continue;
        }
        const FogTree::Upper& up = t.uppers[size_t(r.upper)];
        for (uint32_t ub = 0; ub < UpperLevel::kCount; ++ub) {
            int32_t lo[3];
            UpperLevel::coordOf(ro, ub, lo);
            if (up.child[ub] < 0) {
                if (FogTree::bit(up.tileActive, ub)) tile(lo, LowerLevel::kWidth, up.tile[ub]);
                continue;
            }
            const FogTree::Lower& low = t.lowers[size_t(up.child[ub])];
            for (uint32_t lb = 0; lb < LowerLevel::kCount; ++lb) {
                int32_t lf[3];
                LowerLevel::coordOf(lo, lb, lf);
                if (low.child[lb] < 0) {
                    if (FogTree::bit(low.tileActive, lb)) tile(lf, LeafLevel::kWidth, low.tile[lb]);
                    continue;
                }
                const FogTree::Leaf& leaf = t.leaves[size_t(low.child[lb])];
                for (uint32_t w = 0; w < LeafLevel::kMaskWords; ++w)
                    for (uint64_t bits = leaf.valueMask[w]; bits; bits &= bits - 1) {
                        const uint32_t n = w * 64 + uint32_t(__builtin_ctzll(bits));
                        const float v = leaf.values[n];
                        if (!good(v)) continue;
                        const int64_t p[3] = {lf[0] + int64_t(LeafLevel::localX(n)), lf[1] + int64_t(LeafLevel::localY(n)),
                                              lf[2] + int64_t(LeafLevel::localZ(n))};
                        sum[size_t(((p[b] - loB) / s) * nc + (p[c] - loC) / s)] += double(v);
                    }
            }
        }
    }
    const double best = sum.empty() ? 0.0 : *std::max_element(sum.begin(), sum.end());
    return best / double(s * s) * worldPerVoxel;
}

std::string formatKappa(double kappa)
{
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", kappa);
    return buf;
}

double gridKappa(const FogGrid& grid, const Vec3& viewDir)
{
    const double c = densestColumn(grid, viewDir);
    return c > 0 && std::isfinite(c) ? kGridOpticalDepth / c : 0.0;
}

std::string kappaAdvice(const Image& img, double kappa, const std::function<double()>& densest)
{
    const bool empty = img.maxOpacity < 0.05;
    const bool opaque = img.visiblePixels > 0 && double(img.opaquePixels) >= 0.9 * double(img.visiblePixels);
    if (!empty && !opaque) return "";
    const double column = densest();
    if (!(column > 0)) return "";
    const double tau = kappa * column;
    const std::string suggest = "; try --kappa " + formatKappa(kGridOpticalDepth / column) + " (optical depth " +
                                formatNumber(kGridOpticalDepth) + " through the densest line of sight)";
    if (empty && tau < 0.1)
        return "the image is nearly empty: kappa " + formatKappa(kappa) + " gives the densest line of sight through the grid an optical depth of only " +
               formatKappa(tau) + suggest;
    if (opaque && tau > 20)
        return "the grid renders fully opaque: kappa " + formatKappa(kappa) + " gives its densest line of sight an optical depth of " +
               formatKappa(tau) + suggest;
    return "";
}

} // namespace cloudbake::render
