#include "cloudbake/render/marcher.h"
#include "cloudbake/render/fog_tree.h"
#include "cloudbake/render/light.h"
#include "cloudbake/render/ocean.h"
#include "multiscatter/scatter_field.h"
#include "traversal.h"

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

namespace {

// The sample lattice both models march (marcher.h): t_k = (k + ½)·step inside the widened span
// [ta − kSpanPadding, tb + kSpanPadding), a lattice index never sampled twice where widened
// spans overlap (kNext: the first index not yet sampled), empty, negative and NaN samples
// skipped. visit(k, t, p, rho) takes each sample with rho > 0 and returns false to stop the
// ray (then so does the walker).
template <typename Visit>
inline bool walkLattice(GridSampler& g, const double o[3], const double dir[3], double step, double ta, double tb, double& kNext,
                        uint64_t& samples, Visit&& visit)
{
    const double s0 = std::max(0.0, ta - kSpanPadding), s1 = tb + kSpanPadding;
    double k = std::max(kNext, std::ceil(s0 / step - 0.5));
    for (double t = (k + 0.5) * step; t < s1; k += 1.0, t = (k + 0.5) * step) {
        ++samples;
        const double p[3] = {o[0] + t * dir[0], o[1] + t * dir[1], o[2] + t * dir[2]};
        const float rho = g.sample(p);
        if (!(rho > 0.f)) continue;  // empty, negative or NaN
        if (!visit(k, t, p, rho)) return false;
    }
    kNext = k;
    return true;
}

} // namespace

struct Marcher::Impl {
    GridSampler g;
    const FogGridData& d;
    double kappa, step;
    double yMin = 0, yInv = 0;
    bool empty;
    Lighting light;

    // The physical model's octaves (marcher.h): a^i, c^i/Σc^j, c^i, g·b^i.
    int nOct = 1;
    double octExt[kMaxLightOctaves], octSky[kMaxLightOctaves], octC[kMaxLightOctaves], octG[kMaxLightOctaves];

    Impl(const FogGrid& grid, double kappa_, double step_, const Lighting& light_)
        : g(grid), d(grid.data()), kappa(kappa_), step(step_), empty(grid.empty()), light(light_)
    {
        nOct = std::max(1, std::min(light.octaves, kMaxLightOctaves));
        double cSum = 0.0;
        for (int i = 0; i < nOct; ++i) {
            octExt[i] = std::pow(light.a, i);
            octC[i] = std::pow(light.c, i);
            octG[i] = light.g * std::pow(light.b, i);
            cSum += octC[i];
        }
        // Sky light is diffuse already: its octaves only spread it deeper (weights c^i/Σc^j),
        // so thin cloud in-scatters exactly the sky's mean radiance, not Σc^i times it.
        for (int i = 0; i < nOct; ++i) octSky[i] = octC[i] / cSum;
        if (!empty) {
            const BBox3 wb = d.worldBBox;
            yMin = wb.min.y;
            yInv = wb.max.y > wb.min.y ? 1.0 / (wb.max.y - wb.min.y) : 0.0;
        }
    }

    RayResult march(const Ray& wr, double tMaxWorld)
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
        double t0, t1;
        if (!g.clip(o, dir, t0, t1)) return res;
        t1 = std::min(t1, tMaxWorld * len);  // index length = world length · |M⁻¹d|
        if (!(t0 < t1)) return res;
        if (light.physical && light.field) return marchMultiscatter(wr, o, dir, t0, t1, worldPerIndex);  // multiscatter/
        if (light.physical) return marchPhysical(wr, o, dir, t0, t1, worldPerIndex);

        const double ds = step * worldPerIndex;  // world length per sample
        const double dyPerT = wr.dir.y * worldPerIndex;
        const CloudBoxes* clouds = light.clouds;
        const LightPass* sun = light.sun;
        double T = 1.0, altSum = 0.0, sunSum = 0.0, sunEntry = -1.0, sunT = 1.0, depthSum = 0.0;
        double kSun = -std::numeric_limits<double>::infinity();   // lattice index of the last sun lookup
        double kNext = -std::numeric_limits<double>::infinity();  // first lattice index not yet sampled
        g.traverse(o, dir, t0, t1, [&](double ta, double tb, int32_t leaf) {
            // The span's cloud: alt of eq. 3.20 runs over its box (light.h).
            double y0 = yMin, yI = yInv;
            if (clouds) {
                const int32_t c = leaf >= 0 ? clouds->leafCloud[size_t(leaf)] : -1;
                y0 = c >= 0 ? clouds->yMin[size_t(c)] : clouds->gridYMin;
                yI = c >= 0 ? clouds->yInv[size_t(c)] : clouds->gridYInv;
            }
            return walkLattice(g, o, dir, step, ta, tb, kNext, res.samples, [&](double k, double t, const double p[3], float rho) {
                const double dTau = kappa * double(rho) * ds;
                const double Tnext = T * std::exp(-dTau);
                const double alt = std::min(1.0, std::max(0.0, (wr.origin.y + t * dyPerT - y0) * yI));
                altSum += (T - Tnext) * alt;
                depthSum += (T - Tnext) * t * worldPerIndex;
                if (sun) {
                    if (!light.sunAtBoundary) {
                        // Looked up at a lattice sample, kept for the next sunEvery − 1 (marcher.h).
                        if (k >= kSun + double(light.sunEvery)) {
                            kSun = k;
                            sunT = sun->transmittance(Vec3{p[0], p[1], p[2]});
                        }
                        sunSum += (T - Tnext) * sunT;
                    } else if (sunEntry < 0) {
                        sunEntry = sun->transmittance(Vec3{p[0], p[1], p[2]});
                    }
                }
                T = Tnext;
                return !(T < kMinTransmittance);  // the rest changes o by < T (marcher.h)
            });
        });
        res.opacity = 1.0 - T;
        res.altitude = res.opacity > 0 ? std::min(1.0, std::max(0.0, altSum / res.opacity)) : 0.0;
        res.depth = res.opacity > 0 ? depthSum / res.opacity : 0.0;
        res.sunTransmittance = !(res.opacity > 0)      ? 1.0
                               : light.sunAtBoundary ? std::min(1.0, std::max(0.0, sunEntry))
                                                     : std::min(1.0, std::max(0.0, sunSum / res.opacity));
        res.transmittance = T;
        return res;
    }

    // --- physical model, multiple scattering (multiscatter/scatter_field.h) ---
    // The sun's exact single scattering (sun pass, true phase function) plus the field's
    // in-scattering of everything else, each kept for its lookup interval (sunEvery,
    // skyEvery lattice steps); Hillaire's step integration as marchPhysical.
    RayResult marchMultiscatter(const Ray& wr, const double o[3], const double dir[3], double t0, double t1, double worldPerIndex)
    {
        RayResult res;
        const double ds = step * worldPerIndex;
        const double sunPhase = phase(light.phase, light.g, dot(wr.dir, light.sunDir));
        const ScatterField::Direction towardsEye = light.field->direction(wr.dir * -1.0);
        double T = 1.0, depthSum = 0.0, sunIn = 0.0;
        Vec3 L{0, 0, 0}, msIn{0, 0, 0};
        double kMs = -std::numeric_limits<double>::infinity(), kSun = kMs, kNext = kMs;
        g.traverse(o, dir, t0, t1, [&](double ta, double tb, int32_t) {
            return walkLattice(g, o, dir, step, ta, tb, kNext, res.samples, [&](double k, double t, const double p[3], float rho) {
                const double dTau = kappa * double(rho) * ds;
                const double e = std::exp(-dTau);
                const Vec3 ip{p[0], p[1], p[2]};
                if (k >= kSun + double(light.sunEvery)) {
                    kSun = k;
                    sunIn = light.sun ? sunPhase * std::exp(-light.sun->opticalDepth(ip)) : 0.0;
                }
                if (k >= kMs + double(light.skyEvery)) {
                    kMs = k;
                    msIn = light.field->inscatter(ip, towardsEye);
                }
                const Vec3 Lin = light.sunIrradiance * sunIn + msIn;
                L = L + Lin * (T * light.albedo * (1.0 - e));
                depthSum += T * (1.0 - e) * t * worldPerIndex;
                T *= e;
                return !(T < kMinTransmittance);
            });
        });
        res.opacity = 1.0 - T;
        res.transmittance = T;
        res.radiance = L;
        res.depth = res.opacity > 0 ? depthSum / res.opacity : 0.0;
        return res;
    }
    // --- end multiple scattering ---

    // The physical model (marcher.h): single scattering of the sun and the sky with the light
    // passes' transmittance, octaves for multiple scattering, Hillaire's step integration.
    RayResult marchPhysical(const Ray& wr, const double o[3], const double dir[3], double t0, double t1, double worldPerIndex)
    {
        RayResult res;
        const double ds = step * worldPerIndex;
        const int n = nOct;
        // Per octave i: extinction scale a^i (ext), the sky's weight c^i/Σc^j (skyW), both
        // fixed per image; the sun's phase weight c^i·p(cos θ; g·b^i) depends on the ray.
        const double* ext = octExt;
        const double* skyW = octSky;
        double sunW[kMaxLightOctaves];
        const double mu = dot(wr.dir, light.sunDir);  // cos θ between the light's travel and the eye's view
        for (int i = 0; i < n; ++i) sunW[i] = octC[i] * phase(light.phase, octG[i], mu);
        double T = 1.0, depthSum = 0.0;
        Vec3 L{0, 0, 0}, skyIn{0, 0, 0};
        double kSky = -std::numeric_limits<double>::infinity();
        double kSun = -std::numeric_limits<double>::infinity(), sunIn = 0.0;
        double kNext = -std::numeric_limits<double>::infinity();
        g.traverse(o, dir, t0, t1, [&](double ta, double tb, int32_t) {
            return walkLattice(g, o, dir, step, ta, tb, kNext, res.samples, [&](double k, double t, const double p[3], float rho) {
                const double dTau = kappa * double(rho) * ds;
                const double e = std::exp(-dTau);
                const Vec3 ip{p[0], p[1], p[2]};
                // The sun's optical depth (and its octave sum) at a lattice sample, kept for
                // the next sunEvery − 1 lattice steps, as the sky term below (marcher.h).
                if (k >= kSun + double(light.sunEvery)) {
                    kSun = k;
                    const double tauSun = light.sun ? light.sun->opticalDepth(ip) : 0.0;
                    sunIn = 0.0;
                    for (int i = 0; i < n; ++i) sunIn += sunW[i] * double(std::exp(float(-ext[i] * tauSun)));
                }
                // The sky term varies over the sky passes' texels, not per sample: evaluated at
                // a lattice sample, then kept for the next skyEvery − 1 lattice steps.
                if (k >= kSky + double(light.skyEvery)) {
                    kSky = k;
                    skyIn = Vec3{0, 0, 0};
                    for (int dd = 0; dd < kSkyDirections; ++dd) {
                        if (!light.sky[dd] || (light.skyRadiance[dd].x == 0 && light.skyRadiance[dd].y == 0 && light.skyRadiance[dd].z == 0))
                            continue;
                        const double tau = light.sky[dd]->opticalDepth(ip);
                        double in = 0.0;
                        for (int i = 0; i < n; ++i) in += skyW[i] * double(std::exp(float(-ext[i] * tau)));
                        skyIn = skyIn + light.skyRadiance[dd] * in;
                    }
                }
                const Vec3 Lin = light.sunIrradiance * sunIn + skyIn;
                // In-scattered radiance; its integral over the step with σ_s/σ_t = albedo is
                // L_in·albedo·(1 − e^{−Δτ}) (Hillaire 2015), exact for constant σ_t and L_in.
                L = L + Lin * (T * light.albedo * (1.0 - e));
                depthSum += T * (1.0 - e) * t * worldPerIndex;
                T *= e;
                return !(T < kMinTransmittance);
            });
        });
        res.opacity = 1.0 - T;
        res.transmittance = T;
        res.radiance = L;
        res.sunTransmittance = 1.0;
        res.depth = res.opacity > 0 ? depthSum / res.opacity : 0.0;
        return res;
    }
};

Vec3 skyDirection(int d)
{
    static const Vec3 dirs[kSkyDirections] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    return dirs[d];
}

double anisotropyFromU(double u)
{
    // Taxén eq. 3.14-3.15 (the Cornette-Shanks relation between g and the asymmetry u).
    const double x = 5.0 / 9.0 * u + 125.0 / 729.0 * u * u * u +
                     std::sqrt(64.0 / 27.0 - 325.0 / 243.0 * u * u + 1250.0 / 2187.0 * u * u * u * u);
    return 5.0 / 9.0 * u - (4.0 / 3.0 - 25.0 / 81.0 * u * u) * std::cbrt(1.0 / x) + std::cbrt(x);
}

double phase(format::PhaseFunction f, double g, double mu)
{
    constexpr double kPi = 3.14159265358979323846;
    mu = std::min(1.0, std::max(-1.0, mu));
    const double x = std::max(1e-12, 1.0 + g * g - 2.0 * g * mu);
    const double denom = x * std::sqrt(x);
    if (f == format::PhaseFunction::CornetteShanks)
        return 3.0 * (1.0 - g * g) / (8.0 * kPi * (2.0 + g * g)) * (1.0 + mu * mu) / denom;
    return (1.0 - g * g) / (4.0 * kPi * denom);
}

Marcher::Marcher(const FogGrid& grid, double kappa, double stepVoxels) : mImpl(new Impl(grid, kappa, stepVoxels, Lighting{})) {}
Marcher::Marcher(const FogGrid& grid, double kappa, double stepVoxels, const Lighting& light)
    : mImpl(new Impl(grid, kappa, stepVoxels, light))
{
}
Marcher::~Marcher() = default;
RayResult Marcher::march(const Ray& r, double tMax) { return mImpl->march(r, tMax); }

double estimateSamples(const FogGrid& grid, const Camera& camera, double stepVoxels)
{
    if (grid.empty()) return 0.0;
    const BBox3 ib = grid.indexBBox();
    const Vec3 e = ib.extent();
    const double diag = std::sqrt((e.x + 3) * (e.x + 3) + (e.y + 3) * (e.y + 3) + (e.z + 3) * (e.z + 3));
    return double(camera.width()) * double(camera.height()) * (diag / stepVoxels + 2.0);
}

namespace {

// A pixel needs more rays when its centre value differs from a neighbour's (8-connected) by
// more than kPixelContrast in a colour channel (clamped to [0, 1]: the displayed range) or
// in opacity; after its first kFirstPixelSamples rays, it gets the rest only if those
// still differ by as much (marcher.h).
constexpr double kPixelContrast = 0.1;
constexpr int kFirstPixelSamples = 4;

// Which pixels of one tile pass 2 refines (marcher.h): not those whose 3×3 neighbourhood
// (clamped to the image) saw only a rippled sea (renderImage), and of the others those whose
// centre value differs from a neighbour's (8-connected) by more than kPixelContrast in a
// colour channel (clamped to [0, 1]: the displayed range) or in opacity. Exactly the test
// pixel by pixel, made with 3×3 minima and maxima (separable): |n − c| > δ for some
// neighbour n ⟺ max n − c > δ or c − min n > δ, since rounded subtraction is monotone in
// each operand and c − c = 0 (the centre's own value in the window changes nothing).
// needs[(y − y0)·kTile + (x − x0)].
template <int kTile>
void refineMask(const Image& img, const float* opacity, const uint8_t* seaMask, int x0, int y0, int x1, int y1, uint8_t* needs)
{
    constexpr int kCh = 5;          // r, g, b, a clamped to 1; opacity as it is
    constexpr int kW = kTile + 2;   // the tile and its one-pixel border
    const int w = img.width, h = img.height;
    // The window's values, the border clamped to the image (a repeated pixel changes no
    // minimum or maximum: it is in the window already); also past x1, y1 (not read back).
    float g[kCh][kW][kW];
    uint8_t sea[kW][kW];
    for (int r = 0; r < kW; ++r) {
        const size_t row = size_t(std::min(h - 1, std::max(0, y0 - 1 + r))) * size_t(w);
        for (int q = 0; q < kW; ++q) {
            const size_t p = row + size_t(std::min(w - 1, std::max(0, x0 - 1 + q)));
            for (int c = 0; c < 4; ++c) g[c][r][q] = std::min(1.f, img.rgba[p * 4 + size_t(c)]);
            g[4][r][q] = opacity[p];
            sea[r][q] = seaMask[p];
        }
    }
    // Horizontal 3-minima and maxima, and whether all three saw a rippled sea.
    float lo[kCh][kW][kTile], hi[kCh][kW][kTile];
    uint8_t hs[kW][kTile];
    for (int c = 0; c < kCh; ++c)
        for (int r = 0; r < kW; ++r)
            for (int q = 0; q < kTile; ++q) {
                lo[c][r][q] = std::min(std::min(g[c][r][q], g[c][r][q + 1]), g[c][r][q + 2]);
                hi[c][r][q] = std::max(std::max(g[c][r][q], g[c][r][q + 1]), g[c][r][q + 2]);
            }
    for (int r = 0; r < kW; ++r)
        for (int q = 0; q < kTile; ++q) hs[r][q] = sea[r][q] & sea[r][q + 1] & sea[r][q + 2];
    for (int r = 0; r < y1 - y0; ++r) {
        uint8_t refine[kTile] = {};
        for (int c = 0; c < kCh; ++c)
            for (int q = 0; q < kTile; ++q) {
                const float vlo = std::min(std::min(lo[c][r][q], lo[c][r + 1][q]), lo[c][r + 2][q]);
                const float vhi = std::max(std::max(hi[c][r][q], hi[c][r + 1][q]), hi[c][r + 2][q]);
                const double v = double(g[c][r + 1][q + 1]);
                refine[q] |= uint8_t((double(vhi) - v > kPixelContrast) | (v - double(vlo) > kPixelContrast));
            }
        for (int q = 0; q < x1 - x0; ++q)
            needs[size_t(r) * kTile + size_t(q)] = refine[q] & uint8_t(!(hs[r][q] & hs[r + 1][q] & hs[r + 2][q]));
    }
}

} // namespace

void pixelSampleOffset(int x, int y, int k, double& ox, double& oy)
{
    // The R2 sequence (Roberts 2018: additive recurrence on the plastic number) from the
    // centre, k·(α₁, α₂) mod 1, shifted per pixel by a hash of (x, y) (Cranley-Patterson
    // rotation) so that neighbouring pixels do not share one pattern.
    constexpr double a1 = 0.7548776662466927, a2 = 0.5698402909980532;
    uint64_t h = uint64_t(uint32_t(x)) * 0x9e3779b97f4a7c15ULL ^ (uint64_t(uint32_t(y)) + 0x632be59bd9b4e019ULL) * 0xbf58476d1ce4e5b9ULL;
    h ^= h >> 31;
    h *= 0x94d049bb133111ebULL;
    h ^= h >> 29;
    const double r1 = double(h >> 40) * (1.0 / 16777216.0), r2 = double((h >> 16) & 0xffffff) * (1.0 / 16777216.0);
    ox = 0.5 + k * a1 + r1;
    oy = 0.5 + k * a2 + r2;
    ox -= std::floor(ox);
    oy -= std::floor(oy);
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
    const size_t nPixels = size_t(img.width) * size_t(img.height);
    img.rgba.assign(nPixels * 4, 0.f);
    std::vector<float, PageAllocator<float>> opacity(nPixels, 0.f);
    // Pixels whose ray reached a rippled sea with no cloud before it: the ocean filters its
    // ripples by the pixel's footprint already (ocean.h), so among such pixels anti-aliasing
    // adds no rays (the horizon, cloud edges and a mirror-flat sea still get them).
    std::vector<uint8_t> rippledSea(nPixels, 0);

    constexpr int kTile = 16;
    const int tilesX = (img.width + kTile - 1) / kTile, tilesY = (img.height + kTile - 1) / kTile;
    const int tiles = tilesX * tilesY;
    const int spp = std::max(1, std::min(opt.samples, kMaxPixelSamples));
    Progress progress("cloudrender", uint64_t(spp > 1 ? 2 * tiles : tiles), opt.quiet);
    const ShadingParams& sp = scene.shading;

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
    auto seaColour = [&](Marcher& marcher, const SeaHit& hit, uint64_t& tileSamples) {
        const Ray refl{hit.point, hit.reflected};
        const RayResult rf = marcher.march(refl);
        tileSamples += rf.samples;
        const Vec3 reflected = shadeRay(rf, skyRadiance(scene.background, hit.reflected));
        const double sunT = opt.light.sun && gridData ? opt.light.sun->transmittance(gridData->worldToIndex.apply(hit.point)) : 1.0;
        const Vec3 L = seaRadiance(*ocean, hit, reflected, sunT, sp.cast_shadow_strength);
        const double f = hazeTransmittance(*ocean, hit.distance);
        return L * f + ocean->hazeColor * (1.0 - f);
    };

    auto reflectedMarcher = [&] {
        return ocean ? std::make_unique<Marcher>(grid, sp.kappa, kReflectedStepFactor * opt.stepVoxels, opt.light)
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
    auto shoot = [&](Marcher& marcher, Marcher* refl, double px, double py) {
        const Ray r = camera.ray(px, py);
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
            const Vec3 bg = sea ? seaColour(*refl, hit, reflSamples)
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
    auto tileBounds = [&](int tile, int& x0, int& y0, int& x1, int& y1) {
        x0 = (tile % tilesX) * kTile, y0 = (tile / tilesX) * kTile;
        x1 = std::min(img.width, x0 + kTile), y1 = std::min(img.height, y0 + kTile);
    };
    // Pass 1: one ray through each pixel's centre.
    auto centreTile = [&](int tile) {
        uint64_t tileSamples = 0;
        Marcher marcher(grid, sp.kappa, opt.stepVoxels, opt.light);
        const std::unique_ptr<Marcher> refl = reflectedMarcher();
        int x0, y0, x1, y1;
        tileBounds(tile, x0, y0, x1, y1);
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) {
                const Shot s = shoot(marcher, refl.get(), x + 0.5, y + 0.5);
                tileSamples += s.samples;
                const size_t p = size_t(y) * img.width + x;
                for (int i = 0; i < 4; ++i) img.rgba[p * 4 + i] = float(s.c[i]);
                opacity[p] = float(s.opacity);
                rippledSea[p] = s.rippledSea;
            }
        samples += tileSamples;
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
                if (!needs[size_t(y - y0) * kTile + size_t(x - x0)]) continue;
                ++tileRefined;
                if (!marcher) {
                    marcher = std::make_unique<Marcher>(grid, sp.kappa, opt.stepVoxels, opt.light);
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
                    if (k == kFirstPixelSamples) {
                        double spread = 0.0;
                        for (int i = 0; i < 5; ++i) spread = std::max(spread, hi[i] - lo[i]);
                        if (spread <= kPixelContrast) break;
                    }
                    double ox, oy;
                    pixelSampleOffset(x, y, k, ox, oy);
                    const Shot s = shoot(*marcher, refl.get(), x + ox, y + oy);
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
