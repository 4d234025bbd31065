// marcher.cpp — one eye ray through the grid: optical depth, the ontogenetic and the
// physical model's radiance, depth and mean altitude (marcher.h).
#include "cloudbake/render/marcher.h"
#include "volume/fog_tree.h"
#include "cloudbake/render/light.h"
#include "cloudbake/render/ocean.h"
#include "integrators/lattice.h"
#include "integrators/traversal.h"
#include "light/scatter_field.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace cloudbake::render {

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
        if (light.physical && light.field) return marchMultiscatter(wr, o, dir, t0, t1, worldPerIndex);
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

    // The physical model with its multiple-scattering field (light/scatter_field.h):
    // the sun's exact single scattering (sun pass, true phase function) plus the field's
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

Marcher::Marcher(const FogGrid& grid, double kappa, double stepVoxels) : mImpl(new Impl(grid, kappa, stepVoxels, Lighting{})) {}
Marcher::Marcher(const FogGrid& grid, double kappa, double stepVoxels, const Lighting& light)
    : mImpl(new Impl(grid, kappa, stepVoxels, light))
{
}
Marcher::~Marcher() = default;
RayResult Marcher::march(const Ray& r, double tMax) { return mImpl->march(r, tMax); }

} // namespace cloudbake::render
