// cloudrender — ray-march a fog-volume VDB with Taxén's ontogenetic shading, or export it to
// POV-Ray. This file only parses flags into a RenderJob; everything else is cloudbake::render
// (render/job.h).
#include "cloudbake/render/job.h"

#include "cloudbake/cli.h"
#include "cloudbake/error.h"
#include "cloudbake/signals.h"

#include <CLI/CLI.hpp>

#include <optional>
#include <vector>

namespace {

using namespace cloudbake;

// An X,Y,Z option: CLI11 splits it at the commas and checks there are three numbers.
CLI::Option* addVec3(CLI::App& app, const char* name, std::vector<double>& v, const char* help)
{
    return app.add_option(name, v, help)->delimiter(',')->expected(3)->type_name("X,Y,Z")->allow_extra_args(false);
}

std::optional<Vec3> vec3Of(const std::vector<double>& v)
{
    if (v.empty()) return std::nullopt;
    return Vec3{v[0], v[1], v[2]};
}

int run(int argc, char** argv)
{
    render::RenderJob job;
    std::vector<double> camera, lookAt, up, sun;
    CLI::App app{"cloudrender: ray-march a fog-volume VDB with Taxén's ontogenetic shading, or export it to POV-Ray"};
    app.add_option("input", job.inputs,
                   "input VDB (.vdb) or NanoVDB (.nvdb) file, or a sequence: cloud_####.vdb (# the frame number); several "
                   "files (the tiles of one bake, cloudbake --tile) are rendered as one grid")
        ->required();
    app.add_option("-o,--output", job.output,
                   "output image: .png (8-bit sRGB) or .exr (linear half RGBA); for a sequence a pattern, frame_####.png");
    app.add_option("--frames", job.frames, "the frames A-B of a sequence input (default: every frame whose file exists)");
    app.add_option("--export-pov", job.exportPov, "write OUT.pov and OUT.df3 for POV-Ray (same camera, sun, background, kappa)");
    app.add_option("--export-light", job.exportLight,
                   "--lighting physical: write OUT.vdb, the density and the light it computed (sun_transmittance, "
                   "multiple_scattering) for other renderers' emission (docs/FORMATS.md \"Light grids\")")
        ->type_name("OUT.vdb");
    app.add_option("--res", job.resolution, "image size WxH (default 540x360, or the scene's camera resolution)")
        ->delimiter('x')
        ->expected(2)
        ->type_name("WxH");
    addVec3(app, "--camera", camera, "camera position in the VDB's world (default: frame the grid from +z)");
    addVec3(app, "--look-at", lookAt, "point the camera looks at (default: the grid's centre)");
    addVec3(app, "--up", up, "camera up vector (default 0,1,0)");
    app.add_option("--fov", job.fov, "vertical field of view in degrees (default 30)");
    app.add_option("--shutter", job.shutter,
                   "motion blur from the file's velocity grid: the shutter's length in frames, centred on the frame "
                   "(default: the scene's camera.shutter, 0 = none)")
        ->type_name("FRAMES");
    app.add_option("--fps", job.fps,
                   "with --shutter: frames per second, the shutter's frames in seconds (default: the grid's cloudbake_fps "
                   "metadata, else the scene's animation.fps, 24)");
    app.add_flag("--transparent", job.transparent, "no background: alpha is the cloud's opacity");
    app.add_option("--kappa", job.kappa,
                   "extinction per world unit per unit density, eq. 3.17 (default: 0.01 for cloudbake's grids, else chosen "
                   "from the grid so its densest line of sight reaches optical depth 4)");
    app.add_option("--threads", job.threads, "worker threads (default: all cores)");
    app.add_option("--scene", job.scenePath, "scene file with camera, sun, background and shading");
    app.add_option("--grid", job.gridName, "grid to render (default: density, else the first float fog volume)");
    app.add_option("--step", job.step, "ray-march step in voxels (default 1)");
    app.add_option("--samples", job.samples,
                   "anti-aliasing: the most rays a pixel gets where neighbouring pixels differ, at edges (default 4; 1 = one "
                   "ray through each pixel's centre)");
    addVec3(app, "--sun", sun, "direction towards the sun, y-up world (default: the scene's sun.direction)");
    app.add_option("--shadows", job.shadows, "ontogenetic cast shadows: on or off (default: the scene's shading.cast_shadows, on)")
        ->type_name("on|off");
    app.add_option("--lighting", job.lighting,
                   "ontogenetic (Taxén eq. 3.16-3.20, default), physical (single scattering of the sun + a multiple-scattering light field) or reference "
                   "(unbiased volumetric path tracing, --spp)")
        ->type_name("ontogenetic|physical|reference");
    app.add_option("--spp", job.spp, "--lighting reference: samples per pixel (default: the scene's shading.spp, 64)");
    app.add_option("--seed", job.seed, "--lighting reference: seed of the random streams (default 0)");
    app.add_flag("--ocean", job.ocean,
                 "a spectral-synthesis sea under the clouds (altitude 0, wind 7 m/s) when the scene has no `ocean` section");
    app.add_option("--lod-bias", job.lodBias,
                   "levels of detail (cloudbake --lod): levels added to each sample's footprint level (default 0; negative: finer)")
        ->check(CLI::Range(-16.0, 16.0));
    app.add_flag("--no-lod", job.noLod, "render level 0 only, ignoring the file's levels of detail (NAME_level_1 ...)");
    app.add_option("--shadow-step", job.shadowStep, "light pass texel side and step along the sun, in voxels (default 2)");
    app.add_flag("--print-scene", job.printScene,
                 "print the camera, sun, background and shading the render would use (scene file and flags resolved) as JSON");
    app.add_flag("--list", job.list, "print the file's grids: type, class, voxel size, active box, voxel count");
    app.add_flag("--info", job.info,
                 "print the file's grids as JSON (name, type, class, voxel size, transform, active voxel count, index and "
                 "world boxes, metadata) and exit");
    app.add_flag("-q,--quiet", job.quiet, "no progress bar or summary line");
    app.set_version_flag("--version", std::string("cloudrender ") + CLOUDBAKE_VERSION);
    if (const auto status = parseCommandLine(app, argc, argv, "cloudrender")) return *status;
    job.input = job.inputs.front();
    job.camera = vec3Of(camera);
    job.lookAt = vec3Of(lookAt);
    job.up = vec3Of(up);
    job.sun = vec3Of(sun);
    return render::runRenderJob(job);
}

} // namespace

int main(int argc, char** argv)
{
    cloudbake::installSignalHandlers();
    return cloudbake::runMain("cloudrender", [&] { return run(argc, argv); });
}
