// The grid's default κ and the image's κ diagnosis (see exposure.h).
#include "cloudbake/render/exposure.h"

#include "volume/fog_tree.h"
#include "cloudbake/strings.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <utility>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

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
    struct LowerRef {
        int32_t index;
        int32_t origin[3];
    };
    struct LowerTile {
        size_t lower;
        int32_t origin[3];
        float value;
    };
    std::vector<LowerRef> lowers;
    std::vector<LowerTile> lowerTiles;
    std::mutex tileMutex;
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
            lowers.push_back({up.child[ub], {lo[0], lo[1], lo[2]}});
        }
    }
    // The lower nodes' leaves in parallel: each lower node's column sums (its leaves' 8×8
    // columns along axis a, in walk order) as (bin, value) pairs, added below in the walk's
    // order, so the sums do not depend on the threads.
    std::vector<std::vector<std::pair<uint32_t, double>>> parts(lowers.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, lowers.size(), 1), [&](const tbb::blocked_range<size_t>& range) {
        for (size_t li = range.begin(); li < range.end(); ++li) {
            const FogTree::Lower& low = t.lowers[size_t(lowers[li].index)];
            std::vector<std::pair<uint32_t, double>>& out = parts[li];
            for (uint32_t lb = 0; lb < LowerLevel::kCount; ++lb) {
                int32_t lf[3];
                LowerLevel::coordOf(lowers[li].origin, lb, lf);
                if (low.child[lb] < 0) {
                    if (FogTree::bit(low.tileActive, lb)) {
                        std::lock_guard<std::mutex> lock(tileMutex);
                        lowerTiles.push_back({li, {lf[0], lf[1], lf[2]}, low.tile[lb]});
                    }
                    continue;
                }
                const FogTree::Leaf& leaf = t.leaves[size_t(low.child[lb])];
                double col[LeafLevel::kDim][LeafLevel::kDim] = {};
                bool any = false;
                for (uint32_t w = 0; w < LeafLevel::kMaskWords; ++w)
                    for (uint64_t bits = leaf.valueMask[w]; bits; bits &= bits - 1) {
                        const uint32_t n = w * 64 + uint32_t(__builtin_ctzll(bits));
                        const float v = leaf.values[n];
                        if (!good(v)) continue;
                        const uint32_t l[3] = {LeafLevel::localX(n), LeafLevel::localY(n), LeafLevel::localZ(n)};
                        col[l[b]][l[c]] += double(v);
                        any = true;
                    }
                if (!any) continue;
                for (int i = 0; i < LeafLevel::kDim; ++i)
                    for (int j = 0; j < LeafLevel::kDim; ++j)
                        if (col[i][j] != 0.0)
                            out.emplace_back(uint32_t(((lf[b] + i - loB) / s) * nc + (lf[c] + j - loC) / s), col[i][j]);
            }
        }
    });
    for (const auto& part : parts)
        for (const auto& [bin, v] : part) sum[bin] += v;
    // Active tiles of lower nodes (rare in fog grids), in walk order.
    std::sort(lowerTiles.begin(), lowerTiles.end(), [](const LowerTile& x, const LowerTile& y) {
        return x.lower != y.lower ? x.lower < y.lower : std::lexicographical_compare(x.origin, x.origin + 3, y.origin, y.origin + 3);
    });
    for (const LowerTile& lt : lowerTiles) tile(lt.origin, LeafLevel::kWidth, lt.value);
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
