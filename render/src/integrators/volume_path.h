// integrators/volume_path.h (private to render/src) — `--lighting reference`: an unbiased
// volumetric path tracer of the scene cloudrender renders (pbrt-v4's VolPathIntegrator
// restricted to what the scene holds: one fog grid, a sun, the sky, the sea).
//
// Per path (world space; the tracking in the grid's index space, as the marcher):
//  - Free flight by delta tracking (Woodcock; Novák et al. 2014) against the majorants of
//    majorant_grid.h, σ_t(p) = κ·ρ(p) with ρ the trilinear density (GridSampler::sample, as the
//    marcher samples it). A tentative collision at ρ is real with probability ρ/ρ̄.
//  - At a real collision: next-event estimation to the sun, a delta light of irradiance
//    E = sun.color × sun.strength from sun.direction: albedo·p(μ)·E·T_sun, T_sun by ratio
//    tracking (with Russian roulette once it is small, as pbrt-v4), the shadow ray itself
//    traced with a probability that follows the phase value (TracerSettings::neeScale), or,
//    with the renderer's sun map, T_sun's deterministic approximation from the light pass as
//    a control variate and a shadow ray for the difference (TracerSettings::sunMap); then the throughput is
//    multiplied by the albedo (scattering is never "absorbed" by a coin: the weight carries
//    it) and a new direction is drawn from the phase function: Henyey–Greenstein exactly, and
//    Cornette–Shanks by drawing Henyey–Greenstein with the same g and weighting by
//    p_CS/p_HG = 3(1 + μ²)/(2(2 + g²)) ≤ 1.5 (bounded, so no fireflies).
//  - The sky (the scene's background: a constant or the gradient of shading.h's skyRadiance)
//    is reached by phase sampling only: a path that leaves the grid adds β·L_sky(direction).
//    Unbiased (the sky is an emitter at infinity every continued path can reach), and it
//    converges well: L_sky is bounded and smooth over the sphere, so the estimator's variance
//    comes from the transmittance, which NEE to the sky would have to ratio-track anyway at
//    one extra ray per vertex; phase sampling gets it from the continued path for free.
//  - The sea (ocean.h), when the scene has one: a path that reaches the plane before a
//    collision adds the water's own light β·(1 − F)·color·(1 − s·(1 − T_sun)) (the marcher's
//    seaRadiance, T_sun ratio-tracked, s = cast_shadow_strength) and continues along the
//    reflected direction with β·F (Fresnel after Schlick): F·L_reflected in expectation.
//    The camera ray's first event at distance d is blended into the haze by f = exp(−σd)
//    as the marcher blends the sea and the clouds' own light (aerial perspective).
//  - Russian roulette on the throughput after 3 bounces when β < 1 (survival max(β, 0.05));
//    the bounce cap kMaxReferenceBounces is a guard against a non-terminating path, far
//    above anything a cloud with albedo < 1 reaches (with albedo 1 and HG the throughput
//    stays 1 and a path ends when it leaves the cloud).
//  - Alpha: the camera ray's collision indicator (its mean is 1 − T along the eye ray), or 1
//    where the ray reaches the sea; with --transparent the sky behind the camera ray is not
//    added (the sky still lights the cloud).
#pragma once

#include "cloudbake/render/camera.h"
#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/scene.h"

#include "integrators/traversal.h"
#include "volume/majorant_grid.h"
#include "integrators/path_rng.h"

#include <cstdint>
#include <limits>

namespace cloudbake::render {
struct OceanView;
class LightPass;
}

namespace cloudbake::render::reference {

constexpr int kMaxReferenceBounces = 1 << 20;

// What the tracer takes from the scene (the physical model's keys: albedo, anisotropy_u, phase).
struct TracerSettings {
    double kappa = 0.01;
    double albedo = 1.0;
    double g = 0.0;
    format::PhaseFunction phase = format::PhaseFunction::HenyeyGreenstein;
    Vec3 sunDir{0, 1, 0};    // unit, towards the sun
    Vec3 sunIrradiance;      // sun.color × sun.strength
    Background background;
    const OceanView* ocean = nullptr;
    double shadowStrength = 1.0;  // cast_shadow_strength, for the sea's shadow term
    bool transparent = false;
    // Sun NEE by Russian roulette on the phase value: a shadow ray with probability
    // min(1, neeScale·4π·p(μ)). 0.3 (always traced above 3.3× isotropic) was the best time ×
    // variance on congestus κ 0.05 at g 0.69 among 0.03 … 1 (1.6× the efficiency of always).
    double neeScale = 0.3;
    // With a sun map (a deterministic approximation T̃ of the sun's transmittance: the light
    // pass, light.h): every real collision adds the sun's term with T̃, and a shadow ray traced
    // with probability q = min(1, 4π·p(μ)·(cvScale·T̃ + cvFloor)) adds (T − T̃)/q, T ratio-tracked:
    // T̃ is a control variate, the estimate stays unbiased (q > 0 wherever p(μ) > 0) and
    // most shadow rays are saved where T̃ is near T. On congestus κ 0.05 (light pass of
    // 1-voxel texels) 1 and 0.01 gave 1.12× the efficiency of the phase roulette alone
    // (0.3 and 0.02: 1.02×, 0.1 and 0.01: 0.8×, 3 and 0.05: 1.12×): the variance left is the
    // random walk's, not the shadow rays'.
    const LightPass* sunMap = nullptr;
    double cvScale = 1.0, cvFloor = 0.01;
    int maxBounces = kMaxReferenceBounces;
};
TracerSettings tracerSettings(const RenderScene& scene, const OceanView* ocean, bool transparent);

struct PathSample {
    Vec3 L;               // radiance (premultiplied: without the sky behind the camera ray when transparent)
    double alpha = 0;     // 1 where the camera ray collided or met the sea (transparent), else 1
    double opacity = 0;   // the camera ray's collision indicator (for the summary's κ diagnosis)
    uint32_t bounces = 0;
};

// Holds a GridSampler (a cached accessor): one per thread or task. The grid and the majorant
// grid must outlive it.
class VolumePathTracer {
public:
    VolumePathTracer(const FogGrid& grid, const MajorantGrid& majorants, const TracerSettings& s);

    PathSample trace(const Ray& eye, SampleRng& rng);
    // The grid's transmittance along a world ray up to world distance tMax (ratio tracking).
    double transmittance(const Ray& r, double tMax, SampleRng& rng);
    // Delta tracking: true and the world distance of the first real collision before tMax.
    bool sampleCollision(const Ray& r, double tMax, SampleRng& rng, double& tHit);
    uint64_t lookups() const { return mLookups; }

private:
    // A ray in the grid's index space: origin, unit direction, index length per world length
    // along it, and the parameter range [t0, t1) (index units) to track.
    struct IndexSegment {
        double o[3], d[3];
        double len = 1;
        double t0 = 0, t1 = 0;
    };
    bool toIndex(const Ray& r, double tMax, IndexSegment& s);
    // A world direction's index direction and length factor (false if the map degenerates).
    bool indexDirection(const Vec3& world, double d[3], double& len) const;
    bool collide(const IndexSegment& s, SampleRng& rng, double& tI);
    double transmittanceIndex(const IndexSegment& s, SampleRng& rng);

    struct CachedDirection {
        Vec3 world{std::numeric_limits<double>::quiet_NaN(), 0, 0};  // NaN: matches no ray
        double d[3] = {0, 0, 0};
        double len = 1;
    } mSunDirIndex;
    // The world-to-index map's linear part, and its scale when it is a similarity (a scale
    // times a rotation, as every voxel-size transform): then an index direction needs no
    // square root, only this factor.
    double mLinear[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    double mScale = 0;  // 0: not a similarity
    GridSampler mSampler;
    const FogGridData* mData;
    const MajorantGrid& mMaj;
    TracerSettings mS;
    bool mEmpty;
    uint64_t mLookups = 0;
};

// Phase sampling around the path's direction d (unit): the new direction and the weight
// p/pdf (1 for Henyey–Greenstein).
Vec3 samplePhase(format::PhaseFunction f, double g, const Vec3& d, double u1, double u2, double& weight);

} // namespace cloudbake::render::reference
