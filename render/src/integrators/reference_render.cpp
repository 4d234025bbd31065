#include "integrators/reference_render.h"

#include "volume/majorant_grid.h"
#include "integrators/path_rng.h"
#include "integrators/volume_path.h"

#include "cloudbake/error.h"
#include "cloudbake/render/light.h"
#include "cloudbake/progress.h"
#include "cloudbake/vdb/page_buffer.h"
#include "cloudbake/strings.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <chrono>
#include <memory>
#include <vector>

namespace cloudbake::render::reference {

namespace {

constexpr int kFilterTable = 4096;
// Low-discrepancy pairs of draws per path (path_rng.h's ldPrefix): the first, the camera ray's
// first depths, gave 2.1x the efficiency on the thin column at kappa 0.01, 1.07x on the cube of
// optical depth 2 and 1.03x on congestus kappa 0.05 (interior walks); a second pair (the draws
// after it mean different things on different paths) gained nothing more.
constexpr int kLdPairs = 1;

// The inverse CDF of the Blackman–Harris window over [−w/2, w/2] (w = kPixelFilterWidth),
// tabulated at kFilterTable + 1 points by the trapezoid rule on a fine grid.
struct FilterTable {
    double x[kFilterTable + 1];
    FilterTable()
    {
        constexpr int n = 1 << 16;
        constexpr double kTwoPi = 6.283185307179586;
        std::vector<double> cdf(n + 1, 0.0);
        auto w = [](double t) {  // t ∈ [0, 1] across the window
            const double a = kTwoPi * t;
            return std::max(0.0, 0.35875 - 0.48829 * std::cos(a) + 0.14128 * std::cos(2 * a) - 0.01168 * std::cos(3 * a));
        };
        for (int i = 0; i < n; ++i) cdf[i + 1] = cdf[i] + 0.5 * (w(double(i) / n) + w(double(i + 1) / n));
        int j = 0;
        for (int k = 0; k <= kFilterTable; ++k) {
            const double target = cdf[n] * double(k) / kFilterTable;
            while (j < n - 1 && cdf[j + 1] < target) ++j;
            const double span = cdf[j + 1] - cdf[j];
            const double f = span > 0 ? std::min(1.0, std::max(0.0, (target - cdf[j]) / span)) : 0.0;
            x[k] = ((double(j) + f) / n - 0.5) * kPixelFilterWidth;
        }
    }
};

} // namespace

double pixelFilterOffset(double u)
{
    static const FilterTable table;
    const double f = std::min(1.0, std::max(0.0, u)) * kFilterTable;
    const int i = std::min(kFilterTable - 1, int(f));
    return table.x[i] + (f - i) * (table.x[i + 1] - table.x[i]);
}

void checkSpp(long long spp)
{
    if (spp < 1 || spp > kMaxSpp)
        throwUsage("--spp " + std::to_string(spp) + ": expected samples per pixel from 1 to " + std::to_string(kMaxSpp));
}

Image renderReference(const FogGrid& grid, const Camera& camera, const RenderScene& scene, const ReferenceOptions& opt,
                      ReferenceStats* stats)
{
    checkImageSize(camera.width(), camera.height());
    checkSpp(opt.spp);
    const double paths = double(camera.width()) * double(camera.height()) * double(opt.spp);
    if (paths > kMaxReferencePaths)
        throwLimit("--spp " + std::to_string(opt.spp) + " at " + std::to_string(camera.width()) + "x" + std::to_string(camera.height()) +
                   " is " + formatCount(paths) + " paths (limit " + formatCount(kMaxReferencePaths) + "); use fewer samples or a smaller --res");
    const auto tm0 = std::chrono::steady_clock::now();
    static const FogGridData kNoData;
    const MajorantGrid majorants(grid.empty() ? kNoData : grid.data());
    if (!majorants.finite()) {
        // Free flights against an infinite majorant step by zero and never end: refused
        // (NaN and negative values are no density, as everywhere in cloudrender).
        const int64_t* v = majorants.nonFiniteVoxel();
        throwInput(grid.path() + ": grid '" + grid.name() + "' holds +inf (or a density within 1e-5 of the float range) near index voxel (" +
                   std::to_string(v[0]) + ", " + std::to_string(v[1]) + ", " + std::to_string(v[2]) +
                   "): --lighting reference needs finite densities to bound its free flights");
    }
    const auto tm1 = std::chrono::steady_clock::now();
    TracerSettings settings = tracerSettings(scene, opt.ocean, opt.transparent);
    const auto tm2 = std::chrono::steady_clock::now();
    std::unique_ptr<LightPass> sunMap;
    const Vec3& E = settings.sunIrradiance;
    if (!grid.empty() && !majorants.empty() && settings.kappa > 0 && (E.x > 0 || E.y > 0 || E.z > 0) && opt.sunMapStep > 0) {
        sunMap = std::make_unique<LightPass>(grid, settings.sunDir, settings.kappa, opt.sunMapStep, opt.threads);
        settings.sunMap = sunMap.get();
    }
    const auto tm3 = std::chrono::steady_clock::now();

    Image img;
    img.width = camera.width();
    img.height = camera.height();
    const size_t nPixels = size_t(img.width) * size_t(img.height);
    img.rgba.assign(nPixels * 4, 0.f);
    // Per pixel: Σ r, g, b, alpha, opacity.
    std::vector<double, vdb::PageAllocator<double>> sum(nPixels * 5, 0.0);

    constexpr int kTile = 16;
    const int tilesX = (img.width + kTile - 1) / kTile, tilesY = (img.height + kTile - 1) / kTile;
    const int tiles = tilesX * tilesY;
    Progress progress("cloudrender", uint64_t(tiles) * uint64_t(opt.spp), opt.quiet);
    std::atomic<uint64_t> lookups{0}, bounces{0};
    tbb::task_arena arena(opt.threads > 0 ? opt.threads : tbb::task_arena::automatic);
    int passes = 0;
    for (int s0 = 0; s0 < opt.spp;) {
        const int n = std::min(opt.spp - s0, std::min(kMaxPassSamples, std::max(1, s0)));
        const int s1 = s0 + n;
        arena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<int>(0, tiles, 1), [&](const tbb::blocked_range<int>& r) {
                for (int tile = r.begin(); tile < r.end(); ++tile) {
                    VolumePathTracer tracer(grid, majorants, settings);
                    uint64_t tileBounces = 0;
                    const int x0 = (tile % tilesX) * kTile, y0 = (tile / tilesX) * kTile;
                    const int x1 = std::min(img.width, x0 + kTile), y1 = std::min(img.height, y0 + kTile);
                    for (int y = y0; y < y1; ++y)
                        for (int x = x0; x < x1; ++x) {
                            const size_t p = size_t(y) * size_t(img.width) + size_t(x);
                            double* acc = &sum[p * 5];
                            for (int s = s0; s < s1; ++s) {
                                SampleRng rng(opt.seed, p, uint64_t(s));
                                rng.setLowDiscrepancy(opt.seed, p, uint32_t(s), uint32_t(opt.spp), kLdPairs);
                                double ux, uy;
                                pixelSample(opt.seed, p, uint32_t(s), ux, uy);
                                const double jx = 0.5 + pixelFilterOffset(ux), jy = 0.5 + pixelFilterOffset(uy);
                                const PathSample ps = tracer.trace(camera.ray(x + jx, y + jy), rng);
                                const double v[5] = {ps.L.x, ps.L.y, ps.L.z, ps.alpha, ps.opacity};
                                // Not clamped: with the sun map's control variate a sample may be
                                // below 0, and only the mean is (the image is clamped at the end).
                                for (int c = 0; c < 5; ++c) acc[c] += std::isfinite(v[c]) ? v[c] : 0.0;
                                tileBounces += ps.bounces;
                            }
                        }
                    lookups += tracer.lookups();
                    bounces += tileBounces;
                    progress.advance(uint64_t(n));
                }
            }, tbb::simple_partitioner());
        });
        s0 = s1;
        ++passes;
    }
    progress.finish();
    const double inv = 1.0 / double(opt.spp);
    for (size_t p = 0; p < nPixels; ++p) {
        for (int c = 0; c < 4; ++c) img.rgba[p * 4 + size_t(c)] = float(std::max(0.0, sum[p * 5 + size_t(c)] * inv));
        const double o = sum[p * 5 + 4] * inv;
        if (o >= 1.0 / 255.0) ++img.visiblePixels;
        if (o >= 0.99) ++img.opaquePixels;
        img.maxOpacity = std::max(img.maxOpacity, o);
    }
    img.samples = lookups.load();
    img.pixelSamples = opt.spp;
    if (stats) {
        stats->passes = passes;
        stats->paths = uint64_t(paths);
        stats->bounces = bounces.load();
        stats->lookups = lookups.load();
        stats->majorantSeconds = std::chrono::duration<double>(tm1 - tm0).count();
        stats->majorantCells = majorants.cellCount();
        stats->majorantCellVoxels = majorants.cellSize();
        stats->sunMapSeconds = std::chrono::duration<double>(tm3 - tm2).count();
    }
    return img;
}

} // namespace cloudbake::render::reference
