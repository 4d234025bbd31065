// level_sampler.h — density along a ray from a grid's levels of detail (cloudbake --lod N:
// NAME, NAME_level_1, … at 2×, 4× … the voxel size), each sample from the level whose voxel
// matches the pixel's footprint there (marcher.h, "Levels of detail").
//
// The footprint of a pixel at world distance t is its cone's width t·θ (θ: the pixel's
// angle); the level for it is L(t) = log2(t·θ / v₀) + bias (v₀: level 0's voxel along the
// ray), clamped to the levels loaded. A sample at L between levels l and l+1 is the mix
// (1−f)·ρ_l + f·ρ_{l+1}, f = L − l (trilinear in space, linear in level: no seam where
// the level changes). The ray is cut into bands of constant l, [B_l, B_{l+1}) with
// B_l = v₀·2^(l−bias)/θ; band l samples at the fixed world lattice t_k = (k + ½)·step·v_l
// (v_l: level l's voxel along the ray), so the work falls with the distance, and skips empty
// space by the DDA over level 0's tree (the tightest: a coarse level's leaves hold the gaps
// between clouds), its spans widened by the ramps of the coarsest level read. Before B_0
// (L < 0) level 0 alone, on its own lattice. When the finer levels hold only the leaves the
// view samples (lod_levels.h), the DDA runs over the first level that holds them all (the
// skip level): its leaves cover the finer ones', so the samples with a density are the same.
// Deterministic: every position depends on the ray only.
#pragma once

#include "integrators/traversal.h"
#include "cloudbake/render/camera.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace cloudbake::render {

class LevelSampler {
public:
    // `levels[0]` is the grid rendered, `levels[l]` its level l (consecutive, at least two).
    // `skip`: the level whose DDA skips the empty space (0: level 0's).
    LevelSampler(const std::vector<FogGrid>& levels, double pixelAngle, double bias, int skip = 0)
        : mTheta(pixelAngle), mBias(bias), mSkip(std::max(0, std::min(skip, int(levels.size()) - 1)))
    {
        // walk() keeps each level's ray on the stack and blends a level with the next.
        if (levels.size() < 2 || levels.size() > size_t(kMaxLevels))
            throw std::logic_error("LevelSampler: expected 2 to " + std::to_string(kMaxLevels) + " levels, got " + std::to_string(levels.size()));
        for (const FogGrid& g : levels) mSamplers.push_back(std::make_unique<GridSampler>(g));
    }

    int levelCount() const { return int(mSamplers.size()); }
    const FogGridData& data(int level) const { return mSamplers[size_t(level)]->d; }
    GridSampler& sampler(int level) { return *mSamplers[size_t(level)]; }

    // One ray: visit(tw, rho, ds, leaf) for every sample with rho > 0 at world distance tw <
    // tMax (ds: its world length; leaf: the skip level's leaf whose widened span holds it, −1
    // for a tile), in ray order, until visit returns false. `used` gets the bit
    // of every level a sample read.
    template <typename Visit>
    void walk(const Ray& wr, double tMax, double step, uint64_t& samples, uint32_t& used, Visit&& visit)
    {
        const int n = levelCount();
        if (n < 2 || n > kMaxLevels) return;  // the constructor refuses these
        Level lv[kMaxLevels];
        for (int l = 0; l < n; ++l) {
            const FogGridData& d = data(l);
            const Vec3 o = d.worldToIndex.apply(wr.origin), di = d.worldToIndex.applyLinear(wr.dir);
            lv[l] = {{o.x, o.y, o.z}, {di.x, di.y, di.z}, length(di)};
            if (!(lv[l].len > 0) || !std::isfinite(lv[l].len)) return;
        }
        const double v0 = 1.0 / lv[0].len;
        // Segments: level 0 alone up to B_0 (L < 0), then each band l blending l and l+1, the
        // last level alone; a segment that reads one level needs only that level's ramps.
        for (int seg = -1; seg < n; ++seg) {
            const int l = std::max(seg, 0);
            const bool blend = seg >= 0 && l + 1 < n;
            const double lo = seg < 0 ? 0.0 : bandStart(l, v0), hi = std::min(l + 1 < n && seg >= 0 ? bandStart(l + 1, v0) : seg < 0 ? bandStart(0, v0) : kInf, tMax);
            if (!(lo < hi)) continue;
            // Empty space is skipped by level 0's DDA, whatever the level sampled: its leaves
            // are the tightest (a coarse level's leaves, 2^l times as wide, hold the gaps
            // between clouds). Its spans are widened by the ramps of the coarsest level read:
            // level l's trilinear support reaches 1.5 of its voxels, 1.5·2^l of level 0's,
            // past level 0's active voxels.
            // With a skip level S (finer levels partial), band l < S runs over level l's DDA:
            // level l holds every leaf where the band samples it (and its leaves hold level 0's:
            // a coarse voxel is active where one of its children is); the bands from S on over
            // S's. The same world padding is 2^-c as many of level c's voxels.
            const int c = mSkip > 0 ? std::min(l, mSkip) : 0;
            const double pad = kSpanPadding * std::exp2(double(blend ? l + 1 : l) - double(c));
            GridSampler& gc = sampler(c);
            if (gc.empty) continue;
            const Level& rc = lv[c];
            const double inv = 1.0 / rc.len;
            const double o[3] = {rc.o[0], rc.o[1], rc.o[2]}, dn[3] = {rc.d[0] * inv, rc.d[1] * inv, rc.d[2] * inv};
            // Clipped to the coarser level's box, which holds both levels' ramps (in world
            // units, then level 0's index units).
            // (With a skip level, the first level whose box is whole.)
            const int cb = std::max(std::min(l + 1, n - 1), mSkip);
            const Level& rb = lv[cb];
            const double invb = 1.0 / rb.len;
            const double ob[3] = {rb.o[0], rb.o[1], rb.o[2]}, db[3] = {rb.d[0] * invb, rb.d[1] * invb, rb.d[2] * invb};
            double t0, t1;
            if (!sampler(cb).clip(ob, db, t0, t1)) continue;
            const double w0 = std::max(lo, t0 * invb), w1 = std::min(hi, t1 * invb);
            if (!(w0 < w1)) continue;
            t0 = w0 * rc.len, t1 = w1 * rc.len;
            const double h = step / lv[l].len;  // world length per sample of band l (level l's --step)
            double kNext = -kInf;  // within a segment; segments do not overlap
            bool go = true;
            gc.traverse(o, dn, t0, t1, [&](double ta, double tb, int32_t leafC) {
                // The leaf given on is the skip level's, which the cloud boxes index.
                const int32_t leaf = c == mSkip || leafC < 0 ? leafC : skipLeaf(lv[mSkip], 0.5 * (ta + tb) * inv);
                // The span in world units, widened for the trilinear ramps, within the band.
                const double s0 = std::max(lo, (ta - pad) * inv), s1 = std::min(hi, (tb + pad) * inv);
                double k = std::max(kNext, std::ceil(s0 / h - 0.5));
                for (double t = (k + 0.5) * h; t < s1; k += 1.0, t = (k + 0.5) * h) {
                    ++samples;
                    // The blend weight (only where two levels are read: else 0).
                    const double f =
                        blend ? std::min(1.0, std::max(0.0, (std::log2(t * mTheta / v0) + mBias - double(l) - (1.0 - kBlendBand)) / kBlendBand)) : 0.0;
                    float rho = f < 1.0 ? sampleAt(l, lv[l], t) : 0.f;
                    used |= f < 1.0 ? 1u << l : 0u;
                    if (f > 0.0) {
                        const float coarse = sampleAt(l + 1, lv[l + 1], t);
                        rho = float((1.0 - f) * double(rho > 0.f ? rho : 0.f) + f * double(coarse > 0.f ? coarse : 0.f));
                        used |= 1u << (l + 1);
                    }
                    if (!(rho > 0.f)) continue;  // empty, negative or NaN
                    if (!visit(t, rho, h, leaf)) {
                        go = false;
                        return false;
                    }
                }
                kNext = k;
                return true;
            });
            if (!go) return;
        }
    }

    static constexpr int kMaxLevels = 16;
    // The share of a level's band, before the next level's, where the two are blended.
    static constexpr double kBlendBand = 0.5;

private:
    static constexpr double kInf = std::numeric_limits<double>::infinity();
    struct Level {
        double o[3], d[3];  // index position at world distance t: o + t·d
        double len;         // |d|: index units per world unit along the ray
    };
    double bandStart(int l, double v0) const { return v0 * std::exp2(double(l) - mBias) / mTheta; }
    // The skip level's leaf that holds the ray's point at world distance tw, found in the skip
    // level's own index space (a coarse voxel's centre is not at its children's scaled
    // index: coarserTransform shifts it by half a fine voxel), or −1.
    int32_t skipLeaf(const Level& skip, double tw)
    {
        int32_t p[3];
        for (int a = 0; a < 3; ++a) p[a] = int32_t(std::floor(skip.o[a] + tw * skip.d[a]));
        GridSampler& s = sampler(mSkip);
        const FogTree::Leaf* leaf = s.acc.probeLeaf(p[0], p[1], p[2]);
        return leaf ? int32_t(leaf - s.tree.leaves) : -1;
    }
    float sampleAt(int l, const Level& r, double t)
    {
        const double p[3] = {r.o[0] + t * r.d[0], r.o[1] + t * r.d[1], r.o[2] + t * r.d[2]};
        return sampler(l).sample(p);
    }

    double mTheta, mBias;
    int mSkip = 0;
    std::vector<std::unique_ptr<GridSampler>> mSamplers;
};

} // namespace cloudbake::render
