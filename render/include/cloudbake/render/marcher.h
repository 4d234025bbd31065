// cloudbake/render/marcher.h — integrate eye rays through a fog grid, and render images.
//
// The march (per ray):
//  - The world ray is transformed into index space with the grid's full affine transform
//    (rotation, non-uniform scale, translation); the index direction is normalized and
//    `worldPerIndex` = 1/|M⁻¹·d| converts index lengths back to world lengths along it.
//  - A hierarchical DDA over the tree (marcher.cpp: one 3D DDA per level, as OpenVDB's
//    VolumeHDDA, over the root's 4096³ cells, an upper node's 128³ cells, a lower node's
//    32³ blocks and an occupied block's 8³ leaves)
//    yields the spans through leaves and active tiles, each widened by 1.75 voxels for
//    the trilinear ramps; empty space costs one DDA step per empty node.
//  - Samples sit at fixed positions t_k = (k + ½)·step along the index ray (step in voxels,
//    --step, default 1), whatever the spans, so the work per pixel does not depend on the
//    thread count or tile order: output is identical for any --threads.
//  - Density is trilinear (vertex-centred voxels); negative and NaN samples count as 0.
//  - Optical depth τ = κ Σ ρ_k·Δs with Δs = step·worldPerIndex in world units, so the
//    opacity o = 1 − exp(−τ) is eq. 3.17 and does not depend on the voxel size.
//  - The ray's altitude is the mean of the samples' normalized world altitude weighted by
//    each sample's contribution to the opacity, T_k·(1 − exp(−Δτ_k)) (for a ray through
//    a homogeneous column this is the density-weighted mean of the visible part). Those
//    weights sum to o, and what lies behind the point where transmittance T falls under
//    kMinTransmittance can change o by less than T: the march stops there (early ray
//    termination). Bound: |Δo| < 2⁻¹¹ ≈ 4.9e-4, under half an 8-bit step (1/510) and
//    under a half float's resolution near 1.
#pragma once

#include "cloudbake/render/camera.h"
#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/image.h"
#include "cloudbake/vdb/page_buffer.h"
#include "cloudbake/render/scene.h"

#include <limits>
#include <memory>
#include <vector>

namespace cloudbake { struct ProgressSink; }

namespace cloudbake::render {

constexpr double kMinTransmittance = 1.0 / 2048.0;
// Rays reflected by the sea (ocean.h) march at this many times the eye rays' --step.
constexpr double kReflectedStepFactor = 2.0;

struct RayResult {
    double opacity = 0.0;   // eq. 3.17
    double altitude = 0.0;  // normalized mean altitude in [0, 1] (meaningful when opacity > 0)
    uint64_t samples = 0;
    double transmittance = 1.0;     // 1 − opacity, as marched (before the subtraction)
    double sunTransmittance = 1.0;  // ontogenetic with a sun pass: T̄_sun (shading.h); else 1
    Vec3 radiance;                  // physical: the cloud's in-scattered radiance (without the background)
    double depth = 0.0;             // opacity-weighted mean world distance from the ray's origin (aerial perspective)
};

class LightPass;
struct VelocityField;  // render/src/volume/velocity_field.h
class ScatterField;  // the physical model's multiple scattering (render/src/light/scatter_field.h)
struct OceanView;
struct CloudBoxes;

// What the eye rays use of the light (all optional; the default is today's ontogenetic march).
//  - clouds: eq. 3.20's alt over each cloud's box (light.h) instead of the grid's.
//  - sun: ontogenetic: T̄_sun, the opacity-weighted mean of the sun transmittance along the
//    ray, for the cast shadows of shading.h. Physical: the sun's optical depth per sample.
//  - physical (shading.h "The physical model"): per sample, μ = cos θ = dot(ray, sunDir),
//    τ_sun from the sun's light pass and L_ms from the multiple-scattering field:
//        L_in = E_sun·p(μ)·e^{−τ_sun} + L_ms(x, −ray)
//        L += T·albedo·(1 − e^{−Δτ})·L_in,   T *= e^{−Δτ}     (Hillaire 2015)
//    and the pixel is L + T·L_bg. L_ms (light/scatter_field.h) is everything but the sun's
//    single scattering: the sun's orders ≥ 2 and all the sky's light, from a photon trace
//    solved once per render. Without a field, the sun's single scattering alone.
struct Lighting {
    const CloudBoxes* clouds = nullptr;
    const LightPass* sun = nullptr;
    // Ontogenetic: the ray's sun transmittance where it enters the cloud (its first sample
    // with density; the thesis's chapter-5 shadow ray from the macrostructure boundary)
    // instead of the opacity-weighted mean along it.
    bool sunAtBoundary = false;
    bool physical = false;
    // The physical model's multiply scattered light (nullptr: single scattering only).
    const ScatterField* field = nullptr;
    Vec3 sunDir;         // unit, towards the sun (world)
    Vec3 sunIrradiance;  // sun.color × sun.strength
    double albedo = 1.0, g = 0.0;
    format::PhaseFunction phase = format::PhaseFunction::HenyeyGreenstein;
    // The field is looked up at a sample and kept for the next skyEvery − 1 lattice steps
    // (cloudrender: 2·--shadow-step / --step, at least 1: the field is smooth over its cells,
    // several voxels wide).
    int skyEvery = 1;
    // The sun pass is looked up at a lattice sample with density and kept for the next
    // sunEvery − 1 lattice steps (cloudrender: --shadow-step / --step, at least 1: about one
    // lookup per texel of the sun pass, whose values are bilinear in between): T_sun of the
    // ontogenetic cast shadows, τ_sun in the physical model.
    int sunEvery = 1;
};

// Levels of detail (cloudbake --lod N: a grid NAME with NAME_level_1, … at 2×, 4× … its
// voxel size, each voxel the mean of its 2×2×2 children): each sample reads the level whose
// voxel matches the pixel's footprint at its distance, L = log2(t·pixelAngle / voxel) + bias,
// blending the two levels around L, and the samples of level l are 2^l times as far apart
// (render/src/integrators/level_sampler.h). The sun pass may march level 1 (job.cpp); the
// lookups stay in level 0's index space (LightPass::lookUpFrom).
struct LevelsOfDetail {
    const std::vector<FogGrid>* levels = nullptr;  // [0]: the grid rendered, [l]: its level l; none or one: no levels
    double pixelAngle = 0.0;                       // a pixel's angle, radians (camera fov / height)
    double bias = 0.0;                             // --lod-bias: levels added to L (negative: finer)
    // The level whose leaves skip the empty space and index the cloud boxes (Lighting's
    // clouds are then that level's): 0, or a coarser one where the finer levels hold only
    // what the view samples of them (lod_levels.h).
    int skipLevel = 0;
};

// Motion blur (cloudrender --shutter; render/src/integrators/motion.h): each eye ray's density
// is looked up at p − v(p)·t for the ray's Ray::time t; the light stays at the frame's instant.
struct MotionBlur {
    const VelocityField* velocity = nullptr;  // null: no motion blur
    double shutterSeconds = 0.0;              // the shutter's length; rays draw t in [−½, ½)·this
};

// g from the thesis's u (eq. 3.14-3.15): anisotropyFromU(0.75) ≈ 0.69.
double anisotropyFromU(double u);
// The phase function (normalized over the sphere, 1/sr) at μ = cos θ: Henyey-Greenstein,
// or Cornette-Shanks (Taxén eq. 3.13 with its constant made a normalization).
double phase(format::PhaseFunction f, double g, double mu);

// Cheap to make: renderImage makes one per image tile. It holds a cached tree accessor, so it
// is not thread-safe (one thread at a time). The FogGrid must outlive it.
class Marcher {
public:
    Marcher(const FogGrid& grid, double kappa, double stepVoxels);
    Marcher(const FogGrid& grid, double kappa, double stepVoxels, const Lighting& light);
    Marcher(const FogGrid& grid, double kappa, double stepVoxels, const Lighting& light, const MotionBlur& motion);
    Marcher(const FogGrid& grid, double kappa, double stepVoxels, const Lighting& light, const MotionBlur& motion,
            const LevelsOfDetail& lod);
    ~Marcher();
    Marcher(const Marcher&) = delete;
    Marcher& operator=(const Marcher&) = delete;
    // Only the part of the ray nearer than tMax (world distance; the sea plane) is marched.
    RayResult march(const Ray& worldRay, double tMax = std::numeric_limits<double>::infinity());
    // The levels of detail the rays so far read, one bit per level (0 without levels).
    uint32_t levelsUsed() const;

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

// Anti-aliasing (--samples N, the most rays a pixel gets): a first pass traces one ray
// through each pixel's centre; a pixel whose value differs from one of its eight
// neighbours' by more than 0.1 (a colour channel in the displayed range [0, 1], or the
// opacity) then gets up to 3 more rays at fixed low-discrepancy offsets (the R2 sequence,
// rotated per pixel by a hash of its position), and if those 4 still differ by more than
// 0.1, the rest up to N; its value is the box-filtered mean of its rays. Silhouettes and
// the sun's rim get them, smooth sky and cloud interiors keep one ray. Which pixels are
// refined depends on the pixel's own rays and the first pass only, every offset on the
// pixel only, so the image is the same for any --threads. N = 1 is one ray per pixel.
// Over a rippled sea (ocean.h), whose ripples are filtered by the pixel's footprint
// already, pixels that see only the sea get no more rays.
// The default, 4, costs about 1.5 times the samples of one ray per pixel on the examples
// (the silhouette pixels are cloud pixels, the expensive ones) and 1.1-1.3 times the time.
constexpr int kMaxPixelSamples = 256;
constexpr int kDefaultPixelSamples = 4;
// Offset (in [0, 1)²) of a pixel's k-th ray (k ≥ 1; ray 0 is the centre).
void pixelSampleOffset(int x, int y, int k, double& ox, double& oy);

struct RenderOptions {
    int samples = kDefaultPixelSamples;  // --samples: rays per pixel where the image needs them
    double stepVoxels = 1.0;  // --step
    int threads = 0;          // 0 = all cores
    bool transparent = false; // --transparent: no background, alpha = opacity
    bool quiet = false;
    // A program's watcher (the Python module): its total set to the image's tile passes, each
    // finished tile advances it, its stop flag ends the render at the next tile (Error(Interrupted)).
    ProgressSink* progress = nullptr;
    Lighting light;           // the light passes and the model (default: ontogenetic, no shadows)
    const OceanView* ocean = nullptr;  // the sea under the clouds (ocean.h), or none
    // Motion blur (none by default). With a velocity and a shutter > 0 every ray gets a time
    // from its pixel's own sequence, and every pixel whose first ray reached the grid's
    // leaves gets all `samples` rays (anti-aliasing and the shutter are sampled together).
    MotionBlur motion;
    LevelsOfDetail lod;                // the eye rays' levels of detail (none: level 0 only)
};

// Work estimate (samples) for the budget check: pixels × the longest possible ray (with
// levels of detail: its bands at their own levels' lattices).
double estimateSamples(const FogGrid& grid, const Camera& camera, double stepVoxels, const LevelsOfDetail& lod = {});
// renderImage's budget: the eye rays' estimate (level 0 alone with motion blur) and, with
// levels of detail and a sea, the reflected rays', which march level 0 alone.
double estimateRenderSamples(const FogGrid& grid, const Camera& camera, const RenderOptions& opt);
constexpr double kMaxSamples = 4e10;  // about ten minutes on two cores

// Render the image (eq. 3.16–3.20 per pixel). Throws Error(Limit) before allocating when
// the image or the estimated work is too large.
Image renderImage(const FogGrid& grid, const Camera& camera, const RenderScene& scene, const RenderOptions& options);

} // namespace cloudbake::render
