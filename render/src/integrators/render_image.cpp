// render_image.cpp — the image loop (marcher.h): tiles over TBB, a first ray per pixel, the
// anti-aliasing pass, the sea, the progress bar.
#include "cloudbake/render/marcher.h"
#include "volume/fog_tree.h"
#include "cloudbake/render/light.h"
#include "cloudbake/render/ocean.h"
#include "integrators/antialiasing.h"
#include "integrators/path_rng.h"
#include "integrators/traversal.h"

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

Image renderImage(const FogGrid& grid, const Camera& camera, const RenderScene& scene, const RenderOptions& opt)
{
    checkImageSize(camera.width(), camera.height());
    if (!(opt.stepVoxels > 0) || !std::isfinite(opt.stepVoxels)) throwUsage("--step must be a positive number of voxels");
    const double work = estimateRenderSamples(grid, camera, opt);
    if (work > kMaxSamples)
        throwLimit("rendering " + std::to_string(camera.width()) + "x" + std::to_string(camera.height()) + " of grid '" + grid.name() +
                   "' could take up to " + formatCount(work) + " samples (limit " + formatCount(kMaxSamples) +
                   "); use a larger --step or a smaller --res");

    Image img;
    img.width = camera.width();
    img.height = camera.height();
    const size_t nPixels = size_t(img.width) * size_t(img.height);
    img.rgba.assign(nPixels * 4, 0.f);
    std::vector<float, vdb::PageAllocator<float>> opacity(nPixels, 0.f);
    // Pixels whose ray reached a rippled sea with no cloud before it: the ocean filters its
    // ripples by the pixel's footprint already (ocean.h), so among such pixels anti-aliasing
    // adds no rays (the horizon, cloud edges and a mirror-flat sea still get them).
    std::vector<uint8_t> rippledSea(nPixels, 0);

    constexpr int kTile = 16;
    const int tilesX = (img.width + kTile - 1) / kTile, tilesY = (img.height + kTile - 1) / kTile;
    const int tiles = tilesX * tilesY;
    const int spp = std::max(1, std::min(opt.samples, kMaxPixelSamples));
    const uint64_t tilePasses = uint64_t(spp > 1 ? 2 * tiles : tiles);
    if (opt.progress) opt.progress->total = tilePasses;
    Progress progress("cloudrender", tilePasses, opt.quiet, opt.progress);
    const ShadingParams& sp = scene.shading;
    // Motion blur (marcher.h): ray k of pixel (x, y) is at time (frac(φ(k) + u) − ½)·shutter,
    // φ the van der Corput sequence (any first 2^m rays stratify the shutter) rotated by u, a
    // hash of the pixel; pixel and ray alone decide it, whatever the thread count.
    const bool blur = opt.motion.velocity && opt.motion.shutterSeconds > 0;
    auto rayTime = [&](int x, int y, int k) {
        if (!blur) return 0.0;
        const uint64_t h = reference::mix64((uint64_t(uint32_t(y)) << 32 | uint32_t(x)) ^ 0x7f4a7c159e3779b9ULL);
        const double u = double(h >> 11) * (1.0 / 9007199254740992.0);
        double s = double(reference::reverseBits32(uint32_t(k))) * (1.0 / 4294967296.0) + u;
        s -= std::floor(s);
        return (s - 0.5) * opt.motion.shutterSeconds;
    };
    // With motion blur, the pixels whose first ray reached the grid's leaves (its samples > 0):
    // those get every ray (pass 2), for the shutter as much as for anti-aliasing.
    std::vector<uint8_t> touched(blur ? nPixels : 0, 0);

    // One ray's colour over its background bg (eq. 3.16–3.20, cast shadows, or the physical
    // model), with the clouds' own light blended into the haze by their mean distance (ocean.h).
    const OceanView* ocean = opt.ocean;
    auto shadeRay = [&](const RayResult& rr, const Vec3& bg) {
        const Vec3 c = opt.light.physical ? rr.radiance + bg * rr.transmittance
                       : opt.light.sun ? shadeShadowed(sp, rr.opacity, rr.altitude, rr.sunTransmittance, bg)
                                       : shade(sp, rr.opacity, rr.altitude, bg);
        if (!ocean || !(ocean->sigma > 0) || !(rr.opacity > 0)) return c;
        // The background's share of the pixel stays; the cloud's share goes into the haze.
        const double bgWeight = opt.light.physical ? rr.transmittance : sp.k_bg(std::min(1.0, std::max(0.0, rr.opacity)));
        const Vec3 bgPart = bg * bgWeight;
        const double f = hazeTransmittance(*ocean, rr.depth);
        return bgPart + (c - bgPart) * f + ocean->hazeColor * ((1.0 - bgWeight) * (1.0 - f));
    };
    // The sea where an eye ray reaches it: the reflected ray marches the clouds like an eye ray.
    const FogGridData* gridData = grid.empty() ? nullptr : &grid.data();
    // Reflected rays march at twice the eye rays' step: what they gather is seen through
    // Fresnel's F (< 1) and the waves, and they are a third of the image's rays.
    auto seaColour = [&](Marcher& marcher, const SeaHit& hit, double time, uint64_t& tileSamples) {
        const Ray refl{hit.point, hit.reflected, time};
        const RayResult rf = marcher.march(refl);
        tileSamples += rf.samples;
        const Vec3 reflected = shadeRay(rf, skyRadiance(scene.background, hit.reflected));
        const double sunT = opt.light.sun && gridData ? opt.light.sun->transmittance(gridData->worldToIndex.apply(hit.point)) : 1.0;
        const Vec3 L = seaRadiance(*ocean, hit, reflected, sunT, sp.cast_shadow_strength);
        const double f = hazeTransmittance(*ocean, hit.distance);
        return L * f + ocean->hazeColor * (1.0 - f);
    };

    auto reflectedMarcher = [&] {
        return ocean ? std::make_unique<Marcher>(grid, sp.kappa, kReflectedStepFactor * opt.stepVoxels, opt.light, opt.motion)
                     : std::unique_ptr<Marcher>();
    };

    // One ray through image point (px, py): its colour (alpha-premultiplied when
    // transparent), its opacity and its samples.
    struct Shot {
        double c[4];
        double opacity;
        uint64_t samples;
        bool rippledSea = false;  // the ray reached a rippled sea with no cloud before it
    };
    // refl: the marcher of the rays the sea reflects (with an ocean; else unused).
    auto shoot = [&](Marcher& marcher, Marcher* refl, double px, double py, double time) {
        Ray r = camera.ray(px, py);
        r.time = time;
        Vec3 c;
        RayResult rr;
        double alpha = 1.0;
        uint64_t reflSamples = 0;
        bool rippled = false;
        if (ocean && ocean->cameraUnderwater) {
            // Under the surface the water is all a ray sees (ocean.h; job.cpp says so).
            c = ocean->params.color;
        } else {
            SeaHit hit;
            const bool sea = ocean && hitSea(*ocean, r, hit);
            rr = marcher.march(r, sea ? hit.distance : std::numeric_limits<double>::infinity());
            const Vec3 bg = sea ? seaColour(*refl, hit, time, reflSamples)
                                : opt.transparent ? Vec3{0, 0, 0} : skyRadiance(scene.background, r.dir);
            c = shadeRay(rr, bg);
            alpha = opt.transparent && !sea ? rr.opacity : 1.0;
            rippled = sea && ocean->surface != nullptr && !(rr.opacity > 0);
        }
        Shot s{{c.x, c.y, c.z, alpha}, rr.opacity, rr.samples + reflSamples, rippled};
        for (double& v : s.c) v = std::isfinite(v) ? std::max(0.0, v) : 0.0;  // never NaN
        if (!std::isfinite(s.opacity)) s.opacity = 0.0;
        return s;
    };

    std::atomic<uint64_t> samples{0};
    std::atomic<uint32_t> levelsUsed{0};
    auto tileBounds = [&](int tile, int& x0, int& y0, int& x1, int& y1) {
        x0 = (tile % tilesX) * kTile, y0 = (tile / tilesX) * kTile;
        x1 = std::min(img.width, x0 + kTile), y1 = std::min(img.height, y0 + kTile);
    };
    // Pass 1: one ray through each pixel's centre.
    auto centreTile = [&](int tile) {
        uint64_t tileSamples = 0;
        Marcher marcher(grid, sp.kappa, opt.stepVoxels, opt.light, opt.motion, opt.lod);
        const std::unique_ptr<Marcher> refl = reflectedMarcher();
        int x0, y0, x1, y1;
        tileBounds(tile, x0, y0, x1, y1);
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) {
                const Shot s = shoot(marcher, refl.get(), x + 0.5, y + 0.5, rayTime(x, y, 0));
                tileSamples += s.samples;
                const size_t p = size_t(y) * img.width + x;
                if (blur) touched[p] = s.samples > 0;
                for (int i = 0; i < 4; ++i) img.rgba[p * 4 + i] = float(s.c[i]);
                opacity[p] = float(s.opacity);
                rippledSea[p] = s.rippledSea;
            }
        samples += tileSamples;
        levelsUsed |= marcher.levelsUsed();
        progress.advance();
    };
    // Pass 2 (anti-aliasing, marcher.h): a pixel whose centre value differs from one of its
    // eight neighbours' by more than kPixelContrast gets more rays at its own rotation of
    // the fixed low-discrepancy pattern, and the mean of all it got. It reads pass 1 only
    // and writes its own buffer: no pixel depends on the order of the tiles.
    // Refined pixels go to their tile's list (pixel, colour, opacity), applied after the pass:
    // a few percent of the pixels, not a copy of the whole image (a serial 41 MB at 1080p).
    struct Refined {
        size_t pixel;
        float c[4];
        float opacity;
    };
    std::vector<std::vector<Refined>> refinedByTile(spp > 1 ? size_t(tiles) : 0);
    std::atomic<uint64_t> refinedPixels{0}, refinedRays{0};
    auto edgeTile = [&](int tile) {
        uint64_t tileSamples = 0, tileRefined = 0, tileRays = 0;
        std::unique_ptr<Marcher> marcher, refl;  // made for the first pixel refined
        int x0, y0, x1, y1;
        tileBounds(tile, x0, y0, x1, y1);
        uint8_t needs[kTile * kTile];
        refineMask<kTile>(img, opacity.data(), rippledSea.data(), x0, y0, x1, y1, needs);
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) {
                const size_t p = size_t(y) * img.width + x;
                if (!needs[size_t(y - y0) * kTile + size_t(x - x0)] && !(blur && touched[p])) continue;
                ++tileRefined;
                if (!marcher) {
                    marcher = std::make_unique<Marcher>(grid, sp.kappa, opt.stepVoxels, opt.light, opt.motion, opt.lod);
                    refl = reflectedMarcher();
                }
                double sum[4] = {img.rgba[p * 4], img.rgba[p * 4 + 1], img.rgba[p * 4 + 2], img.rgba[p * 4 + 3]};
                double sumO = opacity[p];
                // Spread of the rays so far (opacity and displayed colour): the first
                // kFirstPixelSamples rays decide whether the pixel needs the rest.
                double lo[5], hi[5];
                for (int i = 0; i < 4; ++i) lo[i] = hi[i] = std::min(1.0, sum[i]);
                lo[4] = hi[4] = sumO;
                int n = 1;
                for (int k = 1; k < spp; ++k) {
                    if (k == kFirstPixelSamples && !blur) {
                        double spread = 0.0;
                        for (int i = 0; i < 5; ++i) spread = std::max(spread, hi[i] - lo[i]);
                        if (spread <= kPixelContrast) break;
                    }
                    double ox, oy;
                    pixelSampleOffset(x, y, k, ox, oy);
                    const Shot s = shoot(*marcher, refl.get(), x + ox, y + oy, rayTime(x, y, k));
                    tileSamples += s.samples;
                    for (int i = 0; i < 4; ++i) {
                        sum[i] += s.c[i];
                        lo[i] = std::min(lo[i], std::min(1.0, s.c[i]));
                        hi[i] = std::max(hi[i], std::min(1.0, s.c[i]));
                    }
                    sumO += s.opacity;
                    lo[4] = std::min(lo[4], s.opacity);
                    hi[4] = std::max(hi[4], s.opacity);
                    ++n;
                }
                tileRays += uint64_t(n);
                Refined r{p, {}, float(sumO / n)};
                for (int i = 0; i < 4; ++i) r.c[i] = float(sum[i] / n);
                refinedByTile[size_t(tile)].push_back(r);
            }
        samples += tileSamples;
        if (marcher) levelsUsed |= marcher->levelsUsed();
        refinedPixels += tileRefined;
        refinedRays += tileRays;
        progress.advance();
    };

    tbb::task_arena arena(opt.threads > 0 ? opt.threads : tbb::task_arena::automatic);
    auto runTiles = [&](const auto& body) {
        arena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<int>(0, tiles, 1), [&](const tbb::blocked_range<int>& r) {
                for (int t = r.begin(); t < r.end(); ++t) body(t);
            }, tbb::simple_partitioner());
        });
    };
    runTiles(centreTile);
    if (spp > 1) {
        runTiles(edgeTile);
        for (const std::vector<Refined>& list : refinedByTile)
            for (const Refined& r : list) {
                for (int i = 0; i < 4; ++i) img.rgba[r.pixel * 4 + i] = r.c[i];
                opacity[r.pixel] = r.opacity;
            }
    }
    progress.finish();
    img.samples = samples.load();
    img.levelsUsed = levelsUsed.load();
    img.pixelSamples = spp;
    img.refinedPixels = refinedPixels.load();
    img.refinedRays = refinedRays.load();
    for (size_t p = 0; p < nPixels; ++p) {
        const double o = opacity[p];
        if (o >= 1.0 / 255.0) ++img.visiblePixels;
        if (o >= 0.99) ++img.opaquePixels;
        img.maxOpacity = std::max(img.maxOpacity, o);
    }
    return img;
}

} // namespace cloudbake::render
