#include "cloudbake/render/marcher.h"
#include "cloudbake/render/fog_tree.h"

#include "cloudbake/error.h"
#include "cloudbake/strings.h"
#include "cloudbake/progress.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <cmath>
#include <cstring>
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

// A 3D DDA (Amanatides & Woo) over the cells of side 2^CellLog2 of a node whose first
// cell starts at `base`, 2^DimLog2 cells per axis (DimLog2 < 0: unbounded, the root
// level), between ray parameters t0 and t1. Calls cell(c, ta, tb) for each cell the ray
// crosses, in order, until it returns false (then returns false).
template <int CellLog2, int DimLog2, typename F>
bool ddaCells(const IndexRay& r, const int64_t base[3], double t0, double t1, F&& cell)
{
    constexpr double size = double(int64_t(1) << CellLog2);
    constexpr int64_t dim = DimLog2 < 0 ? 0 : int64_t(1) << DimLog2;
    int64_t c[3];
    double tNext[3], tDelta[3];
    int step[3];
    for (int a = 0; a < 3; ++a) {
        int64_t ci = floorToInt((r.o[a] + r.d[a] * t0 - double(base[a])) / size);
        if constexpr (dim != 0) ci = std::min<int64_t>(std::max<int64_t>(ci, 0), dim - 1);
        c[a] = ci;
        if (r.d[a] > 0) {
            step[a] = 1;
            tNext[a] = (double(base[a]) + double(ci + 1) * size - r.o[a]) * r.inv[a];
            tDelta[a] = size * r.inv[a];
        } else if (r.d[a] < 0) {
            step[a] = -1;
            tNext[a] = (double(base[a]) + double(ci) * size - r.o[a]) * r.inv[a];
            tDelta[a] = -size * r.inv[a];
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
        if constexpr (dim != 0) {
            if (c[a] < 0 || c[a] >= dim) break;
        }
    }
    return true;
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
    static Cell cell(const FogTree& tree, Node, const int64_t[3], const int64_t c[3], Child& child, int64_t childBase[3])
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
    static Cell cell(const FogTree& tree, Node up, const int64_t base[3], const int64_t c[3], Child& child, int64_t childBase[3])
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
    static Cell cell(const FogTree&, Node low, const int64_t base[3], const int64_t c[3], Child& child, int64_t childBase[3])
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
    static Cell cell(const FogTree&, const Node& n, const int64_t[3], const int64_t c[3], Child&, int64_t[3])
    {
        auto local = [&](int a) { return uint32_t((n.block[a] << kLeavesPerBlockLog2) + c[a]); };
        const uint32_t offset = LowerLevel::offsetOfLocal(local(0), local(1), local(2));
        return (n.low->child[offset] >= 0 || FogTree::bit(n.low->tileActive, offset)) ? Cell::Span : Cell::Empty;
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
        switch (L::cell(tree, node, base, c, child, childBase)) {
        case Cell::Empty:
            return true;
        case Cell::Span:
            return bool(visit(ta, tb));
        case Cell::Descend:
            if constexpr (Level + 1 < kHddaLevels) return marchLevel<Level + 1>(tree, r, child, childBase, ta, tb, visit);
            break;
        }
        return true;
    });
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
        constexpr int32_t kLast = LeafLevel::kDim - 1;  // local coordinate of a leaf's last voxel
        if (leaf && (ix & kLast) != kLast && (iy & kLast) != kLast && (iz & kLast) != kLast) {
            constexpr uint32_t sx = LeafLevel::kStrideX, sy = LeafLevel::kStrideY, sz = LeafLevel::kStrideZ;
            const float* b = leaf->values;
            const uint32_t off = LeafLevel::offsetOf(ix, iy, iz);
            v[0] = b[off];           v[1] = b[off + sz];
            v[2] = b[off + sy];      v[3] = b[off + sy + sz];
            v[4] = b[off + sx];      v[5] = b[off + sx + sz];
            v[6] = b[off + sx + sy]; v[7] = b[off + sx + sy + sz];
        } else {
            // The stencil crosses leaf borders (or lies outside leaves): look each leaf-sized
            // block it touches up once, 1 to 8 of them.
            const int cx = (ix & kLast) == kLast, cy = (iy & kLast) == kLast, cz = (iz & kLast) == kLast;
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
        IndexRay r;
        for (int a = 0; a < 3; ++a) {
            r.o[a] = o[a];
            r.d[a] = dir[a];
            r.inv[a] = dir[a] != 0 ? 1.0 / dir[a] : std::numeric_limits<double>::infinity();
        }
        const int64_t origin[3] = {0, 0, 0};
        marchLevel<0>(tree, r, HddaLevel<0>::Node{}, origin, t0, t1, visit);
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

    std::atomic<uint64_t> samples{0}, visible{0}, opaque{0};
    std::atomic<uint64_t> maxOpacityBits{0};  // a non-negative double's bits order like the double
    auto renderTile = [&](int tile) {
        uint64_t tileSamples = 0, tileVisible = 0, tileOpaque = 0;
        double tileMax = 0.0;
        Marcher marcher(grid, sp.kappa, opt.stepVoxels);
        const int x0 = (tile % tilesX) * kTile, y0 = (tile / tilesX) * kTile;
        const int x1 = std::min(img.width, x0 + kTile), y1 = std::min(img.height, y0 + kTile);
        for (int y = y0; y < y1; ++y) {
            for (int x = x0; x < x1; ++x) {
                const Ray r = camera.ray(x + 0.5, y + 0.5);
                const RayResult rr = marcher.march(r);
                tileSamples += rr.samples;
                if (rr.opacity >= 1.0 / 255.0) ++tileVisible;
                if (rr.opacity >= 0.99) ++tileOpaque;
                if (rr.opacity > tileMax) tileMax = rr.opacity;
                const Vec3 bg = opt.transparent ? Vec3{0, 0, 0} : skyRadiance(scene.background, r.dir);
                const Vec3 c = shade(sp, rr.opacity, rr.altitude, bg);
                float* px = &img.rgba[(size_t(y) * img.width + x) * 4];
                const double alpha = opt.transparent ? rr.opacity : 1.0;
                const double vals[4] = {c.x, c.y, c.z, alpha};
                for (int i = 0; i < 4; ++i) px[i] = std::isfinite(vals[i]) ? float(std::max(0.0, vals[i])) : 0.f;  // never NaN
            }
        }
        samples += tileSamples;
        visible += tileVisible;
        opaque += tileOpaque;
        uint64_t bits;
        std::memcpy(&bits, &tileMax, sizeof bits);
        for (uint64_t cur = maxOpacityBits.load(); bits > cur && !maxOpacityBits.compare_exchange_weak(cur, bits);) {
        }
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
    img.visiblePixels = visible.load();
    img.opaquePixels = opaque.load();
    const uint64_t maxBits = maxOpacityBits.load();
    std::memcpy(&img.maxOpacity, &maxBits, sizeof maxBits);
    return img;
}

} // namespace cloudbake::render
