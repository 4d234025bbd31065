// marcher.cpp — one eye ray through the grid: optical depth, the ontogenetic and the
// physical model's radiance, depth and mean altitude (marcher.h).
#include "cloudbake/render/marcher.h"
#include "volume/fog_tree.h"
#include "cloudbake/render/light.h"
#include "cloudbake/render/ocean.h"
#include "integrators/lattice.h"
#include "integrators/level_sampler.h"
#include "integrators/motion.h"
#include "integrators/traversal.h"
#include "light/scatter_field.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace cloudbake::render {

struct Marcher::Impl {
    GridSampler g;
    DensityLookup density;  // g at the point advected back (motion.h), for rays with a time
    bool moving = false;    // this ray samples `density`, not g itself (kept as before for a still frame)
    const FogGridData& d;
    double kappa, step;
    double yMin = 0, yInv = 0;
    bool empty;
    Lighting light;
    std::unique_ptr<LevelSampler> levels;  // levels of detail (marcher.h), or none
    uint32_t levelsUsed = 0;

    Impl(const FogGrid& grid, double kappa_, double step_, const Lighting& light_, const MotionBlur& motion,
         const LevelsOfDetail* lod = nullptr)
        : g(grid), density(g, motion), d(grid.data()), kappa(kappa_), step(step_), empty(grid.empty()), light(light_)
    {
        if (lod && lod->levels && lod->levels->size() > 1)
            levels = std::make_unique<LevelSampler>(*lod->levels, lod->pixelAngle, lod->bias, lod->skipLevel);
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
        density.setTime(wr.time);
        moving = density.moving();
        // A ray with a time (motion blur) marches level 0 alone: the levels carry no shutter.
        if (levels && !moving) return marchLevels(wr, tMaxWorld);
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
            // The frame's own density, or (motion blur) the density moved back along the velocity.
            auto visit = [&](double k, double t, const double p[3], float rho) {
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
            };
            return moving ? walkLattice(density, o, dir, step, ta, tb, kNext, res.samples, visit)
                          : walkLattice(g, o, dir, step, ta, tb, kNext, res.samples, visit);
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

    // Both models' march over the levels of detail (level_sampler.h): the same sums as
    // march() and marchPhysical(), each sample from the level its footprint asks for, its
    // world length ds; the light looked up at level 0's index position, every sunEvery
    // (skyEvery) of level 0's steps at most.
    RayResult marchLevels(const Ray& wr, double tMaxWorld)
    {
        RayResult res;
        const Vec3 o0 = d.worldToIndex.apply(wr.origin), d0 = d.worldToIndex.applyLinear(wr.dir);
        const double h0 = step / length(d0);
        const CloudBoxes* clouds = light.clouds;
        const LightPass* sun = light.sun;
        const double sunPhase = light.physical ? phase(light.phase, light.g, dot(wr.dir, light.sunDir)) : 0.0;
        const ScatterField::Direction towardsEye =
            light.physical && light.field ? light.field->direction(wr.dir * -1.0) : ScatterField::Direction{};
        double T = 1.0, altSum = 0.0, sunSum = 0.0, sunEntry = -1.0, sunT = 1.0, depthSum = 0.0, sunIn = 0.0;
        Vec3 L{0, 0, 0}, msIn{0, 0, 0};
        double tSun = -std::numeric_limits<double>::infinity(), tMs = tSun;
        uint32_t used = 0;
        levels->walk(wr, tMaxWorld, step, res.samples, used, [&](double t, float rho, double ds, int32_t leaf) {
            const Vec3 p{o0.x + t * d0.x, o0.y + t * d0.y, o0.z + t * d0.z};
            const double dTau = kappa * double(rho) * ds;
            const double e = std::exp(-dTau), Tnext = T * e;
            if (light.physical) {
                if (t >= tSun + double(light.sunEvery) * h0) {
                    tSun = t;
                    sunIn = sunPhase * (sun ? sun->meanTransmittance(p) : 1.0);
                }
                if (light.field && t >= tMs + double(light.skyEvery) * h0) {
                    tMs = t;
                    msIn = light.field->inscatter(p, towardsEye);
                }
                L = L + (light.sunIrradiance * sunIn + msIn) * (T * light.albedo * (1.0 - e));
            } else {
                double y0 = yMin, yI = yInv;
                if (clouds) {
                    // The cloud of the span (level 0's, or the skipping level's), as march() takes it.
                    const int32_t c = leaf >= 0 ? clouds->leafCloud[size_t(leaf)] : -1;
                    y0 = c >= 0 ? clouds->yMin[size_t(c)] : clouds->gridYMin;
                    yI = c >= 0 ? clouds->yInv[size_t(c)] : clouds->gridYInv;
                }
                altSum += (T - Tnext) * std::min(1.0, std::max(0.0, (wr.origin.y + t * wr.dir.y - y0) * yI));
                if (sun) {
                    if (!light.sunAtBoundary) {
                        if (t >= tSun + double(light.sunEvery) * h0) {
                            tSun = t;
                            sunT = sun->transmittance(p);
                        }
                        sunSum += (T - Tnext) * sunT;
                    } else if (sunEntry < 0) {
                        sunEntry = sun->transmittance(p);
                    }
                }
            }
            depthSum += (T - Tnext) * t;
            T = Tnext;
            return !(T < kMinTransmittance);
        });
        levelsUsed |= used;
        res.opacity = 1.0 - T;
        res.transmittance = T;
        res.radiance = L;
        res.depth = res.opacity > 0 ? depthSum / res.opacity : 0.0;
        if (!light.physical) {
            res.altitude = res.opacity > 0 ? std::min(1.0, std::max(0.0, altSum / res.opacity)) : 0.0;
            res.sunTransmittance = !(res.opacity > 0)      ? 1.0
                                   : light.sunAtBoundary ? std::min(1.0, std::max(0.0, sunEntry))
                                                         : std::min(1.0, std::max(0.0, sunSum / res.opacity));
        }
        return res;
    }

    // The physical model (marcher.h): the sun's exact single scattering (sun pass, true phase
    // function) plus the multiple-scattering field's in-scattering of everything else
    // (light/scatter_field.h), each kept for its lookup interval (sunEvery, skyEvery lattice
    // steps). The in-scattered radiance's integral over a step with σ_s/σ_t = albedo is
    // L_in·albedo·(1 − e^{−Δτ}) (Hillaire 2015), exact for constant σ_t and L_in.
    RayResult marchPhysical(const Ray& wr, const double o[3], const double dir[3], double t0, double t1, double worldPerIndex)
    {
        RayResult res;
        const double ds = step * worldPerIndex;
        const double sunPhase = phase(light.phase, light.g, dot(wr.dir, light.sunDir));
        const ScatterField::Direction towardsEye = light.field ? light.field->direction(wr.dir * -1.0) : ScatterField::Direction{};
        double T = 1.0, depthSum = 0.0, sunIn = 0.0;
        Vec3 L{0, 0, 0}, msIn{0, 0, 0};
        double kMs = -std::numeric_limits<double>::infinity(), kSun = kMs, kNext = kMs;
        g.traverse(o, dir, t0, t1, [&](double ta, double tb, int32_t) {
            // The frame's own density, or (motion blur) the density moved back along the velocity.
            auto visit = [&](double k, double t, const double p[3], float rho) {
                const double dTau = kappa * double(rho) * ds;
                const double e = std::exp(-dTau);
                const Vec3 ip{p[0], p[1], p[2]};
                if (k >= kSun + double(light.sunEvery)) {
                    kSun = k;
                    sunIn = sunPhase * (light.sun ? light.sun->meanTransmittance(ip) : 1.0);  // no pass: unshadowed
                }
                if (light.field && k >= kMs + double(light.skyEvery)) {
                    kMs = k;
                    msIn = light.field->inscatter(ip, towardsEye);
                }
                const Vec3 Lin = light.sunIrradiance * sunIn + msIn;
                L = L + Lin * (T * light.albedo * (1.0 - e));
                depthSum += T * (1.0 - e) * t * worldPerIndex;
                T *= e;
                return !(T < kMinTransmittance);
            };
            return moving ? walkLattice(density, o, dir, step, ta, tb, kNext, res.samples, visit)
                          : walkLattice(g, o, dir, step, ta, tb, kNext, res.samples, visit);
        });
        res.opacity = 1.0 - T;
        res.transmittance = T;
        res.radiance = L;
        res.depth = res.opacity > 0 ? depthSum / res.opacity : 0.0;
        return res;
    }
};

Marcher::Marcher(const FogGrid& grid, double kappa, double stepVoxels) : mImpl(new Impl(grid, kappa, stepVoxels, Lighting{}, MotionBlur{})) {}
Marcher::Marcher(const FogGrid& grid, double kappa, double stepVoxels, const Lighting& light)
    : mImpl(new Impl(grid, kappa, stepVoxels, light, MotionBlur{}))
{
}
Marcher::Marcher(const FogGrid& grid, double kappa, double stepVoxels, const Lighting& light, const MotionBlur& motion)
    : mImpl(new Impl(grid, kappa, stepVoxels, light, motion))
{
}
Marcher::Marcher(const FogGrid& grid, double kappa, double stepVoxels, const Lighting& light, const MotionBlur& motion,
                 const LevelsOfDetail& lod)
    : mImpl(new Impl(grid, kappa, stepVoxels, light, motion, &lod))
{
}
Marcher::~Marcher() = default;
uint32_t Marcher::levelsUsed() const { return mImpl->levelsUsed; }
RayResult Marcher::march(const Ray& r, double tMax) { return mImpl->march(r, tMax); }

} // namespace cloudbake::render
