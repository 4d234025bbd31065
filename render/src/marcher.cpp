#include "cloudbake/render/marcher.h"
#include "cloudbake/render/fog_tree.h"

#include "cloudbake/error.h"
#include "cloudbake/progress.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <cmath>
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

// A 3D DDA (Amanatides & Woo) over the cells of side `size` of a node whose first cell
// starts at `base` (dim cells per axis; 0: unbounded, the root level), between ray
// parameters t0 and t1. Calls cell(c, ta, tb) for each cell the ray crosses, in order,
// until it returns false (then returns false).
template <typename F>
bool ddaCells(const double o[3], const double d[3], const double inv[3], const int64_t base[3], double size, int dim, double t0,
              double t1, F&& cell)
{
    int64_t c[3];
    double tNext[3], tDelta[3];
    int step[3];
    for (int a = 0; a < 3; ++a) {
        int64_t ci = floorToInt((o[a] + d[a] * t0 - double(base[a])) / size);
        if (dim) ci = std::min<int64_t>(std::max<int64_t>(ci, 0), dim - 1);
        c[a] = ci;
        if (d[a] > 0) {
            step[a] = 1;
            tNext[a] = (double(base[a]) + double(ci + 1) * size - o[a]) * inv[a];
            tDelta[a] = size * inv[a];
        } else if (d[a] < 0) {
            step[a] = -1;
            tNext[a] = (double(base[a]) + double(ci) * size - o[a]) * inv[a];
            tDelta[a] = -size * inv[a];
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
        if (dim && (c[a] < 0 || c[a] >= dim)) break;
    }
    return true;
}

struct Marcher::Impl {
    const FogGridData& d;
    const FogTree& tree;
    FogAccessor acc;
    double boxMin[3] = {0, 0, 0}, boxMax[3] = {0, 0, 0};  // node box, widened by 2 voxels
    double kappa, step;
    double yMin = 0, yInv = 0;
    bool empty;

    Impl(const FogGrid& g, double kappa_, double step_)
        : d(g.data()), tree(d.tree), acc(d.tree), kappa(kappa_), step(step_), empty(g.empty())
    {
        if (!empty) {
            for (int a = 0; a < 3; ++a) {
                boxMin[a] = double(d.nodeMin[a]) - 2.0;
                boxMax[a] = double(d.nodeMax[a]) + 2.0;
            }
            const BBox3 wb = d.worldBBox;
            yMin = wb.min.y;
            yInv = wb.max.y > wb.min.y ? 1.0 / (wb.max.y - wb.min.y) : 0.0;
        }
    }

    // Trilinear density at an index position (vertex-centred). Reads the 2×2×2 stencil
    // straight from the leaf when it lies inside one (7/8 of the time per axis).
    float sample(const double p[3])
    {
        const int32_t ix = int32_t(floorToInt(p[0])), iy = int32_t(floorToInt(p[1])), iz = int32_t(floorToInt(p[2]));
        const double fx = double(ix), fy = double(iy), fz = double(iz);
        const float wx = float(p[0] - fx), wy = float(p[1] - fy), wz = float(p[2] - fz);
        float v[8];
        const FogTree::Leaf* leaf = acc.probeLeaf(ix, iy, iz);
        if (leaf && (ix & 7) != 7 && (iy & 7) != 7 && (iz & 7) != 7) {
            const float* b = leaf->values;
            const uint32_t off = LeafLevel::offsetOf(ix, iy, iz);
            v[0] = b[off];      v[1] = b[off + 1];
            v[2] = b[off + 8];  v[3] = b[off + 9];
            v[4] = b[off + 64]; v[5] = b[off + 65];
            v[6] = b[off + 72]; v[7] = b[off + 73];
        } else {
            // The stencil crosses leaf borders (or lies outside leaves): look each 8³ block
            // it touches up once, 1 to 8 of them.
            const int cx = (ix & 7) == 7, cy = (iy & 7) == 7, cz = (iz & 7) == 7;
            const FogTree::Leaf* blockLeaf[8];
            float blockTile[8];
            for (int b = 0; b < 8; ++b) {
                const int bx = (b >> 2) & 1, by = (b >> 1) & 1, bz = b & 1;
                if ((bx && !cx) || (by && !cy) || (bz && !cz)) continue;
                const int32_t x = ix + bx, y = iy + by, z = iz + bz;
                blockLeaf[b] = acc.probeLeaf(x, y, z);
                blockTile[b] = blockLeaf[b] ? 0.f : acc.getValue(x, y, z);
            }
            for (int c = 0; c < 8; ++c) {
                const int dx = (c >> 2) & 1, dy = (c >> 1) & 1, dz = c & 1;
                const int b = ((dx & cx) << 2) | ((dy & cy) << 1) | (dz & cz);
                const FogTree::Leaf* l = blockLeaf[b];
                v[c] = l ? l->values[LeafLevel::offsetOf(ix + dx, iy + dy, iz + dz)] : blockTile[b];
            }
        }
        // v[(x<<2)|(y<<1)|z]
        const float c00 = v[0] + (v[1] - v[0]) * wz, c01 = v[2] + (v[3] - v[2]) * wz;
        const float c10 = v[4] + (v[5] - v[4]) * wz, c11 = v[6] + (v[7] - v[6]) * wz;
        const float c0 = c00 + (c01 - c00) * wy, c1 = c10 + (c11 - c10) * wy;
        return c0 + (c1 - c0) * wx;
    }

    // The hierarchical DDA: visit(ta, tb) for every leaf and every active tile the ray
    // crosses between t0 and t1, in ray order, until visit returns false. Empty space
    // costs one DDA step per empty node at the coarsest level that is empty.
    template <typename F>
    void traverse(const double o[3], const double dir[3], double t0, double t1, F&& visit)
    {
        double inv[3];
        for (int a = 0; a < 3; ++a) inv[a] = dir[a] != 0 ? 1.0 / dir[a] : std::numeric_limits<double>::infinity();
        const int64_t zero[3] = {0, 0, 0};
        ddaCells(o, dir, inv, zero, 4096.0, 0, t0, t1, [&](const int64_t rc[3], double ra, double rb) {
            const FogTree::RootEntry* e = tree.findRoot(int32_t(rc[0] * 4096), int32_t(rc[1] * 4096), int32_t(rc[2] * 4096));
            if (!e) return true;
            if (e->upper < 0) return e->active ? visit(ra, rb) : true;
            const FogTree::Upper& up = tree.uppers[size_t(e->upper)];
            const int64_t ub[3] = {e->x, e->y, e->z};
            return ddaCells(o, dir, inv, ub, 128.0, 32, ra, rb, [&](const int64_t uc[3], double ua, double ubt) {
                const uint32_t uo = uint32_t((uc[0] << 10) | (uc[1] << 5) | uc[2]);
                const int32_t li = up.child[uo];
                if (li < 0) return FogTree::bit(up.tileActive, uo) ? visit(ua, ubt) : true;
                const FogTree::Lower& low = tree.lowers[size_t(li)];
                const int64_t lb[3] = {ub[0] + uc[0] * 128, ub[1] + uc[1] * 128, ub[2] + uc[2] * 128};
                // Blocks of 32³ first (occupied32), then the 8³ cells of occupied ones.
                return ddaCells(o, dir, inv, lb, 32.0, 4, ua, ubt, [&](const int64_t bc[3], double ba, double bb) {
                    if (!((low.occupied32 >> ((bc[0] << 4) | (bc[1] << 2) | bc[2])) & 1u)) return true;
                    const int64_t bbase[3] = {lb[0] + bc[0] * 32, lb[1] + bc[1] * 32, lb[2] + bc[2] * 32};
                    return ddaCells(o, dir, inv, bbase, 8.0, 4, ba, bb, [&](const int64_t lc[3], double la, double lbt) {
                        const uint32_t lo = uint32_t(((bc[0] * 4 + lc[0]) << 8) | ((bc[1] * 4 + lc[1]) << 4) | (bc[2] * 4 + lc[2]));
                        if (low.child[lo] >= 0 || FogTree::bit(low.tileActive, lo)) return visit(la, lbt);
                        return true;
                    });
                });
            });
        });
    }

    RayResult march(const Ray& wr)
    {
        RayResult res;
        if (empty) return res;
        // The world ray in index space (full affine transform).
        const Vec3 oI = d.worldToIndex.apply(wr.origin);
        Vec3 dI = d.worldToIndex.applyLinear(wr.dir);
        const double len = length(dI);
        if (!(len > 0) || !std::isfinite(len)) return res;
        dI = dI * (1.0 / len);
        const double worldPerIndex = 1.0 / len;
        const double o[3] = {oI.x, oI.y, oI.z}, dir[3] = {dI.x, dI.y, dI.z};
        // Clip to the widened node box (slabs).
        double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
        for (int a = 0; a < 3; ++a) {
            if (dir[a] == 0.0) {
                if (o[a] < boxMin[a] || o[a] > boxMax[a]) return res;
                continue;
            }
            double ta = (boxMin[a] - o[a]) / dir[a], tb = (boxMax[a] - o[a]) / dir[a];
            if (ta > tb) std::swap(ta, tb);
            t0 = std::max(t0, ta);
            t1 = std::min(t1, tb);
        }
        if (!(t0 < t1)) return res;

        const double ds = step * worldPerIndex;  // world length per sample
        const double dyPerT = wr.dir.y * worldPerIndex;
        double T = 1.0, altSum = 0.0;
        double kNext = -std::numeric_limits<double>::infinity();  // first lattice index not yet sampled
        traverse(o, dir, t0, t1, [&](double ta, double tb) {
            // Samples t_k = (k + ½)·step inside the widened span [ta − pad, tb + pad).
            const double s0 = std::max(0.0, ta - kSpanPadding), s1 = tb + kSpanPadding;
            double k = std::max(kNext, std::ceil(s0 / step - 0.5));
            for (double t = (k + 0.5) * step; t < s1; k += 1.0, t = (k + 0.5) * step) {
                ++res.samples;
                const double p[3] = {o[0] + t * dir[0], o[1] + t * dir[1], o[2] + t * dir[2]};
                const float rho = sample(p);
                if (!(rho > 0.f)) continue;  // empty, negative or NaN
                const double dTau = kappa * double(rho) * ds;
                const double Tnext = T * std::exp(-dTau);
                const double alt = std::min(1.0, std::max(0.0, (wr.origin.y + t * dyPerT - yMin) * yInv));
                altSum += (T - Tnext) * alt;
                T = Tnext;
                if (T < kMinTransmittance) return false;  // the rest changes o by < T (marcher.h)
            }
            kNext = k;
            return true;
        });
        res.opacity = 1.0 - T;
        res.altitude = res.opacity > 0 ? std::min(1.0, std::max(0.0, altSum / res.opacity)) : 0.0;
        return res;
    }
};

Marcher::Marcher(const FogGrid& grid, double kappa, double stepVoxels) : mImpl(new Impl(grid, kappa, stepVoxels)) {}
Marcher::~Marcher() = default;
RayResult Marcher::march(const Ray& r) { return mImpl->march(r); }

double estimateSamples(const FogGrid& grid, const Camera& camera, double stepVoxels)
{
    if (grid.empty()) return 0.0;
    const BBox3 ib = grid.indexBBox();
    const Vec3 e = ib.extent();
    const double diag = std::sqrt((e.x + 3) * (e.x + 3) + (e.y + 3) * (e.y + 3) + (e.z + 3) * (e.z + 3));
    return double(camera.width()) * double(camera.height()) * (diag / stepVoxels + 2.0);
}

Image renderImage(const FogGrid& grid, const Camera& camera, const RenderScene& scene, const RenderOptions& opt)
{
    checkImageSize(camera.width(), camera.height());
    if (!(opt.stepVoxels > 0) || !std::isfinite(opt.stepVoxels)) throwUsage("--step must be a positive number of voxels");
    const double work = estimateSamples(grid, camera, opt.stepVoxels);
    if (work > kMaxSamples)
        throwLimit("rendering " + std::to_string(camera.width()) + "x" + std::to_string(camera.height()) + " of grid '" + grid.name() +
                   "' could take up to " + formatCount(work) + " samples (limit " + formatCount(kMaxSamples) +
                   "); use a larger --step or a smaller --res");

    Image img;
    img.width = camera.width();
    img.height = camera.height();
    img.rgba.assign(size_t(img.width) * size_t(img.height) * 4, 0.f);

    constexpr int kTile = 16;
    const int tilesX = (img.width + kTile - 1) / kTile, tilesY = (img.height + kTile - 1) / kTile;
    const int tiles = tilesX * tilesY;
    Progress progress("cloudrender", uint64_t(tiles), opt.quiet);
    const ShadingParams& sp = scene.shading;

    std::atomic<uint64_t> samples{0};
    auto renderTile = [&](int tile) {
        uint64_t tileSamples = 0;
        Marcher marcher(grid, sp.kappa, opt.stepVoxels);
        const int x0 = (tile % tilesX) * kTile, y0 = (tile / tilesX) * kTile;
        const int x1 = std::min(img.width, x0 + kTile), y1 = std::min(img.height, y0 + kTile);
        for (int y = y0; y < y1; ++y) {
            for (int x = x0; x < x1; ++x) {
                const Ray r = camera.ray(x + 0.5, y + 0.5);
                const RayResult rr = marcher.march(r);
                tileSamples += rr.samples;
                const Vec3 bg = opt.transparent ? Vec3{0, 0, 0} : scene.background.radiance(r.dir);
                const Vec3 c = shade(sp, rr.opacity, rr.altitude, bg);
                float* px = &img.rgba[(size_t(y) * img.width + x) * 4];
                const double alpha = opt.transparent ? rr.opacity : 1.0;
                const double vals[4] = {c.x, c.y, c.z, alpha};
                for (int i = 0; i < 4; ++i) px[i] = std::isfinite(vals[i]) ? float(std::max(0.0, vals[i])) : 0.f;  // never NaN
            }
        }
        samples += tileSamples;
        progress.advance();
    };

    tbb::task_arena arena(opt.threads > 0 ? opt.threads : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, tiles, 1), [&](const tbb::blocked_range<int>& r) {
            for (int t = r.begin(); t < r.end(); ++t) renderTile(t);
        }, tbb::simple_partitioner());
    });
    progress.finish();
    img.samples = samples.load();
    return img;
}

} // namespace cloudbake::render
