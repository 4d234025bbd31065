#include "cloudbake/render/marcher.h"
#include "cloudbake/render/vdb_grid.h"

#include "cloudbake/error.h"
#include "cloudbake/progress.h"

#include <openvdb/math/DDA.h>
#include <openvdb/math/Ray.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <cmath>

namespace cloudbake::render {

using RayD = openvdb::math::Ray<double>;
using DensityAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, /*IsSafe=*/false>;
using Hdda = openvdb::math::VolumeHDDA<openvdb::FloatTree, RayD, openvdb::FloatTree::RootNodeType::ChildNodeType::LEVEL>;

// Trilinear interpolation reaches one voxel past the outermost active voxels, which may lie
// in a leaf that does not exist; every span the DDA returns is widened by this much (index
// units, > √3) so those ramps are sampled too. Samples stay on the fixed lattice and are
// never taken twice where widened spans overlap.
constexpr double kSpanPadding = 1.75;

struct Marcher::Impl {
    const FogGridData& d;
    DensityAccessor density;
    DensityAccessor topo;  // a second accessor for the DDA, so sampling keeps its own cache
    Hdda hdda;
    openvdb::CoordBBox nodeBox;  // widened by kSpanPadding voxels
    double kappa, step;
    double yMin = 0, yInv = 0;
    bool empty;

    Impl(const FogGrid& g, double kappa_, double step_)
        : d(g.data()), density(d.grid->tree()), topo(d.grid->tree()), kappa(kappa_), step(step_), empty(g.empty())
    {
        if (!empty) {
            nodeBox = d.nodeBox;
            nodeBox.expand(2);
            const BBox3 wb = d.worldBBox;
            yMin = wb.min.y;
            yInv = wb.max.y > wb.min.y ? 1.0 / (wb.max.y - wb.min.y) : 0.0;
        }
    }

    // Trilinear density at an index position (vertex-centred). Reads the 2×2×2 stencil
    // straight from the leaf when it lies inside one (7/8 of the time per axis).
    float sample(const openvdb::Vec3d& p)
    {
        const double fx = std::floor(p.x()), fy = std::floor(p.y()), fz = std::floor(p.z());
        const openvdb::Coord ijk{int(fx), int(fy), int(fz)};
        const float wx = float(p.x() - fx), wy = float(p.y() - fy), wz = float(p.z() - fz);
        float v[8];
        const auto* leaf = density.probeConstLeaf(ijk);
        if (leaf && (ijk.x() & 7) != 7 && (ijk.y() & 7) != 7 && (ijk.z() & 7) != 7) {
            const float* b = leaf->buffer().data();
            const openvdb::Index o = openvdb::FloatTree::LeafNodeType::coordToOffset(ijk);
            v[0] = b[o];      v[1] = b[o + 1];
            v[2] = b[o + 8];  v[3] = b[o + 9];
            v[4] = b[o + 64]; v[5] = b[o + 65];
            v[6] = b[o + 72]; v[7] = b[o + 73];
        } else {
            for (int c = 0; c < 8; ++c)
                v[c] = density.getValue(ijk.offsetBy((c >> 2) & 1, (c >> 1) & 1, c & 1));
        }
        // v[(x<<2)|(y<<1)|z]
        const float c00 = v[0] + (v[1] - v[0]) * wz, c01 = v[2] + (v[3] - v[2]) * wz;
        const float c10 = v[4] + (v[5] - v[4]) * wz, c11 = v[6] + (v[7] - v[6]) * wz;
        const float c0 = c00 + (c01 - c00) * wy, c1 = c10 + (c11 - c10) * wy;
        return c0 + (c1 - c0) * wx;
    }

    RayResult march(const Ray& wr)
    {
        RayResult res;
        if (empty) return res;
        // Transform the world ray into index space (OpenVDB's row-vector convention).
        const openvdb::Vec3d oW(wr.origin.x, wr.origin.y, wr.origin.z), dW(wr.dir.x, wr.dir.y, wr.dir.z);
        const openvdb::Vec3d oI = d.worldToIndex.transform(oW);
        openvdb::Vec3d dI = d.worldToIndex.transform3x3(dW);
        const double len = dI.length();
        if (!(len > 0) || !std::isfinite(len)) return res;
        dI /= len;
        const double worldPerIndex = 1.0 / len;
        RayD ray(oI, dI, 0.0, std::numeric_limits<double>::max());
        if (!ray.clip(nodeBox)) return res;
        const double tMax = ray.t1();

        const double ds = step * worldPerIndex;  // world length per sample
        const double dyPerT = dW.y() * worldPerIndex;
        double T = 1.0, altSum = 0.0;
        double kNext = -std::numeric_limits<double>::infinity();  // first lattice index not yet sampled
        while (true) {
            const RayD::TimeSpan span = hdda.march(ray, topo);
            if (!span.valid()) break;
            // Samples t_k = (k + ½)·step inside the widened span [t0 − pad, t1 + pad).
            const double t0 = std::max(0.0, span.t0 - kSpanPadding), t1 = span.t1 + kSpanPadding;
            double k = std::max(kNext, std::ceil(t0 / step - 0.5));
            for (double t = (k + 0.5) * step; t < t1; k += 1.0, t = (k + 0.5) * step) {
                ++res.samples;
                const float rho = sample(ray(t));
                if (!(rho > 0.f)) continue;  // empty, negative or NaN
                const double dTau = kappa * double(rho) * ds;
                const double Tnext = T * std::exp(-dTau);
                const double alt = std::min(1.0, std::max(0.0, (oW.y() + t * dyPerT - yMin) * yInv));
                altSum += (T - Tnext) * alt;
                T = Tnext;
                if (T < kMinTransmittance) goto done;  // the rest changes o by < T (marcher.h)
            }
            kNext = k;
            if (span.t1 >= tMax) break;
            ray.setTimes(span.t1 + openvdb::math::Delta<double>::value(), tMax);
        }
    done:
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
