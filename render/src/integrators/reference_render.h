// integrators/reference_render.h (private to render/src) — the progressive driver of
// `cloudrender --lighting reference --spp N` (volume_path.h).
//
// The image is rendered in passes of samples per pixel (1, 2, 4, … then kMaxPassSamples each,
// until N), each pass over 16×16 tiles in parallel (TBB). Sample s of pixel p uses its own
// random stream SampleRng(seed, p, s) and a position drawn from the pixel filter: Cycles'
// default, Blackman–Harris 1.5 px wide, separable, by filter importance sampling (the weight
// is 1: the window is positive), at the point s of a 2D Owen-scrambled Sobol sequence
// scrambled per pixel (stratified over a pixel's samples, each sample uniform on its own:
// path_rng.h's pixelSample), its first two draws another such pair, shuffled over the pixel's
// --spp samples (ldPrefix: where the camera ray first scatters); each pixel's sums are added in sample order by the one task that owns its tile in
// that pass, so the image is the same bytes for any --threads. The progress bar counts
// samples (so its time estimate holds across passes).
// Output as the other modes: linear RGBA, premultiplied; alpha = the mean of the camera
// ray's collision indicator (1 − mean transmittance along the eye ray) with --transparent,
// else 1.
#pragma once

#include "cloudbake/render/camera.h"
#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/image.h"
#include "cloudbake/render/scene.h"

#include <cstdint>

namespace cloudbake::render {
struct OceanView;
}

namespace cloudbake::render::reference {

constexpr int kMaxSpp = 1 << 20;
constexpr double kPixelFilterWidth = 1.5;  // pixels, as Cycles' film filter_width
constexpr int kMaxPassSamples = 16;
// Work estimate refused before rendering (paths): about a day on two cores.
constexpr double kMaxReferencePaths = 2e11;

struct ReferenceOptions {
    int spp = 64;
    int threads = 0;
    bool transparent = false;
    bool quiet = false;
    uint64_t seed = 0;
    const OceanView* ocean = nullptr;
    // The sun map's texel side and step in voxels (volume_path.h's control variate; 0: none).
    double sunMapStep = 1.0;
};

struct ReferenceStats {
    int passes = 0;
    uint64_t paths = 0, bounces = 0, lookups = 0;
    double majorantSeconds = 0;
    int64_t majorantCells = 0;
    double majorantCellVoxels = 0;
    double sunMapSeconds = 0;
};

// The pixel filter's importance sampling along one axis: u ∈ [0, 1] to an offset in pixels from
// the pixel's centre, in [−kPixelFilterWidth/2, kPixelFilterWidth/2], distributed as the
// Blackman–Harris window.
double pixelFilterOffset(double u);

// Error(Usage) unless 1 ≤ spp ≤ kMaxSpp.
void checkSpp(long long spp);

Image renderReference(const FogGrid& grid, const Camera& camera, const RenderScene& scene, const ReferenceOptions& opt,
                      ReferenceStats* stats = nullptr);

} // namespace cloudbake::render::reference
