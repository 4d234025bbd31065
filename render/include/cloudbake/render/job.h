// cloudbake/render/job.h — one `cloudrender` run: grid (+ scene) → image and/or POV-Ray export.
//
// The CLI fills RenderJob from flags and calls runRenderJob(); every check and every step is
// here (mirroring cloudbake's BakeJob), so tests, benchmarks and other programs run the same
// path. Flags override the scene file, which overrides the format's defaults.
#pragma once

#include "cloudbake/vecmath.h"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cloudbake { struct ProgressSink; }
namespace cloudbake::vdb { class GridFile; }

namespace cloudbake::render {

struct Image;

struct RenderJob {
    std::string input;       // the VDB file, or a sequence pattern (cloud_####.vdb: # the frame number); the first of `inputs`
    std::vector<std::string> inputs;  // every file given: several are rendered as one grid (the tiles of one bake)
    std::string frames;      // --frames A-B of a sequence (empty: every frame whose file exists)
    std::string output;      // .png or .exr (empty: no image)
    std::string exportPov;   // OUT.pov (+ OUT.df3) (empty: no export)
    std::string exportLight; // --export-light OUT.vdb: density + the physical model's light grids (empty: none)
    std::string scenePath;   // --scene
    std::string gridName;    // --grid (empty: density, else the first float fog volume)
    std::vector<double> resolution;  // --res W,H (empty: the scene's)
    std::optional<Vec3> camera, lookAt, up;
    std::optional<double> fov, kappa;
    // --shutter S: motion blur over S frames centred on the frame, from the file's velocity grid
    // (overrides camera.shutter); --fps F: the frames per second the shutter's frames are
    // counted in (default: the grid's cloudbake_fps, else the scene's animation.fps, 24).
    std::optional<double> shutter, fps;
    double step = 1.0;        // --step, voxels
    int samples = 4;          // --samples: rays per pixel where the image needs them (marcher.h)
    std::optional<Vec3> sun;  // --sun X,Y,Z: towards the sun (overrides sun.direction)
    std::string shadows;      // --shadows on|off (empty: the scene's shading.cast_shadows)
    std::string lighting;     // --lighting ontogenetic|physical|reference (empty: the scene's shading.model)
    std::optional<long long> spp;  // --spp: samples per pixel of --lighting reference (unset: the scene's shading.spp)
    uint64_t seed = 0;        // --seed: the reference tracer's random streams
    bool ocean = false;       // --ocean: a sea with every default when the scene has none
    double shadowStep = 2.0;  // --shadow-step, voxels: the light pass's texel side and step
    double lodBias = 0.0;     // --lod-bias: levels added to the footprint's level (marcher.h, LevelsOfDetail)
    bool noLod = false;       // --no-lod: level 0 only, whatever levels of detail the file holds
    int threads = 0;          // 0: all cores
    bool transparent = false;
    bool quiet = false;
    bool printScene = false;  // print the resolved camera, sun, background and shading; render nothing
    bool info = false;        // --info: the file's grids as JSON (cloudbake::vdb::fileInfoJson), nothing rendered
    bool list = false;        // --list: print the file's grids (vdb_print -l style); render only with -o
    // For programs that link the library (the Python module). `image`: the rendered image is
    // moved here, the pixels an .exr would get (linear, no tone mapping), instead of being
    // written (`output` may be empty). `file`: a VDB already in memory, rendered instead of
    // reading `input` (which then only names it in messages).
    Image* image = nullptr;
    const vdb::GridFile* file = nullptr;
    // `progress`: the image's tiles counted into it, its stop flag ends the render at the
    // next tile with Error(Interrupted) (the ontogenetic and physical models; the reference
    // tracer reports nothing).
    ProgressSink* progress = nullptr;
};

// Run the job; throws cloudbake::Error with the right exit code. Returns 0.
int runRenderJob(const RenderJob& job);

} // namespace cloudbake::render
