// One `cloudrender` run (see job.h): check → scene → read → frame → render/export → write.
#include "cloudbake/render/job.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"
#include "cloudbake/format/dump.h"
#include "cloudbake/format/keys.h"
#include "cloudbake/frames.h"
#include "cloudbake/progress.h"
#include "cloudbake/render/camera.h"
#include "cloudbake/render/exposure.h"
#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/image_io.h"
#include "cloudbake/render/light.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/ocean.h"
#include "cloudbake/render/pov_export.h"
#include "cloudbake/render/scene.h"
#include "cloudbake/strings.h"
#include "light/light_export.h"
#include "volume/lod_levels.h"
#include "light/scatter_field.h"
#include "integrators/reference_render.h"
#include "volume/velocity_field.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <memory>
#include <thread>

namespace cloudbake::render {
namespace {

using Clock = std::chrono::steady_clock;
double seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// The files the job reads: `inputs`, or the one `input`.
std::vector<std::string> inputsOf(const RenderJob& job) { return job.inputs.empty() ? std::vector<std::string>{job.input} : job.inputs; }

// Everything about the flags that can be checked before a file is read.
void checkJob(const RenderJob& job)
{
    if (job.output.empty() && !job.image && job.exportPov.empty() && job.exportLight.empty() && !job.printScene && !job.list && !job.info)
        throwUsage("nothing to do: give -o OUT.png|OUT.exr, --export-pov OUT.pov and/or --export-light OUT.vdb (or --list)");
    if (!job.output.empty()) {
        imageFormatFor(job.output);
        checkOutputPath(job.output, inputsOf(job));
    }
    if (!job.exportPov.empty()) {
        checkOutputPath(job.exportPov, inputsOf(job));
        checkOutputPath(df3PathFor(job.exportPov), inputsOf(job));
    }
    if (!job.exportLight.empty()) {
        // The light grids are the physical model's; reference renders compute no light grids
        // and the ontogenetic model has none to export.
        if (job.lighting != "physical")
            throwUsage("--export-light " + job.exportLight + ": only with --lighting physical (the light it exports is the physical model's)");
        checkLightExportPath(job.exportLight, inputsOf(job));
    }
    if (job.threads < 0) throwUsage("--threads " + std::to_string(job.threads) + ": expected 0 (all cores) or more");
    if (!(job.step > 0) || !std::isfinite(job.step) || job.step > 1e6)
        throwUsage("--step " + formatNumber(job.step) + ": expected a positive number of voxels");
    if (job.samples < 1 || job.samples > kMaxPixelSamples)
        throwUsage("--samples " + std::to_string(job.samples) + ": expected rays per pixel from 1 to " + std::to_string(kMaxPixelSamples));
    if (job.kappa && !(*job.kappa >= 0 && std::isfinite(*job.kappa))) throwUsage("--kappa: expected a finite number >= 0");
    if (job.fov && !(*job.fov > 0 && *job.fov < 180))
        throwUsage("--fov " + formatNumber(*job.fov) + ": expected degrees in (0, 180)");
    if (job.shutter && !(*job.shutter >= 0 && *job.shutter <= format::kMaxShutterFrames))
        throwUsage("--shutter " + formatNumber(*job.shutter) + ": expected the shutter's length in frames, 0 to " +
                   formatNumber(format::kMaxShutterFrames));
    if (job.fps && !(*job.fps > 0 && *job.fps <= 1000))
        throwUsage("--fps " + formatNumber(*job.fps) + ": expected frames per second in (0, 1000]");
    for (const auto& [flag, v] : {std::pair{"--camera", job.camera}, {"--look-at", job.lookAt}, {"--up", job.up}})
        if (v && !isFinite(*v)) throwUsage(std::string(flag) + ": expected three finite numbers X,Y,Z");
    if (job.sun && (!isFinite(*job.sun) || !(length(*job.sun) > 0)))
        throwUsage("--sun: expected a direction towards the sun, three finite numbers X,Y,Z not all zero");
    if (!job.shadows.empty() && job.shadows != "on" && job.shadows != "off")
        throwUsage("--shadows " + job.shadows + ": expected on or off");
    if (!job.lighting.empty() && job.lighting != "ontogenetic" && job.lighting != "physical" && job.lighting != "reference")
        throwUsage("--lighting " + job.lighting + ": expected ontogenetic, physical or reference");
    // Without --lighting the scene's shading.model decides (sceneOf checks it then).
    if ((job.spp || job.seed != 0) && !job.lighting.empty() && job.lighting != "reference")
        throwUsage(std::string(job.spp ? "--spp" : "--seed") + ": only with --lighting reference");
    if (job.spp) reference::checkSpp(*job.spp);
    if (!(job.shadowStep > 0) || !std::isfinite(job.shadowStep) || job.shadowStep > 1e6)
        throwUsage("--shadow-step " + formatNumber(job.shadowStep) + ": expected a positive number of voxels");
}

// The scene the job renders: the format's defaults, the scene file, then the flags.
format::Scene sceneOf(const RenderJob& job)
{
    format::Scene s = job.scenePath.empty() ? format::defaultScene() : format::readScene(job.scenePath);
    if (!job.resolution.empty()) {
        const ImageSize size = checkImageSize(job.resolution.at(0), job.resolution.at(1));
        s.camera.width = size.width;
        s.camera.height = size.height;
    }
    if (job.camera) s.camera.position = job.camera;
    if (job.lookAt) s.camera.lookAt = job.lookAt;
    if (job.up) s.camera.up = *job.up;
    if (job.fov) s.camera.fovDeg = *job.fov;
    if (job.shutter) s.camera.shutter = *job.shutter;
    if (job.kappa) s.shading.kappa = *job.kappa;
    if (job.sun) s.sun.direction = *job.sun;
    if (!job.shadows.empty()) s.shading.cast_shadows = job.shadows == "on";
    if (job.ocean && !s.ocean) s.ocean = format::defaultOcean();
    if (!job.lighting.empty())
        s.shading.model = job.lighting == "physical"    ? format::ShadingModel::Physical
                          : job.lighting == "reference" ? format::ShadingModel::Reference
                                                        : format::ShadingModel::Ontogenetic;
    if ((job.spp || job.seed != 0) && s.shading.model != format::ShadingModel::Reference)
        throwUsage(std::string(job.spp ? "--spp" : "--seed") + ": only with --lighting reference (or a scene whose shading.model is reference)");
    static_assert(reference::kMaxSpp == format::kMaxReferenceSpp, "the format's spp range is the path tracer's");
    if (job.spp) s.shading.spp = int(*job.spp);
    return s;
}

// The other grids of the file, for the summary: "; the file also holds 'flame' (float),
// 'velocity' (vec3s, not renderable): pick one with --grid".
std::string otherGrids(const FogGrid& grid)
{
    std::string s;
    bool renderable = false;
    for (const GridInfo& g : grid.fileGrids()) {
        if (g.name == grid.name() && g.type == grid.info().type) continue;
        if (g.name.rfind(grid.name() + "_level_", 0) == 0) continue;  // its levels of detail (the summary counts them)
        const bool usable = g.floatValues && g.gridClass != "level set";
        renderable = renderable || usable;
        s += std::string(s.empty() ? "" : ", ") + "'" + g.name + "' (" + g.type + (usable ? "" : ", not renderable") + ")";
    }
    if (s.empty()) return "";
    return "; the file also holds " + s + (renderable ? " (pick one with --grid; --list shows them all)" : "");
}

// " (+12.3 k anti-aliasing rays at 3.8% of the pixels)" (marcher.h), or nothing with --samples 1.
std::string antialiasing(const Image& img)
{
    if (img.pixelSamples <= 1) return "";
    const double share = double(img.refinedPixels) / std::max(1.0, double(img.width) * img.height);
    return " (+" + formatCount(double(img.refinedRays - img.refinedPixels)) + " anti-aliasing rays at " +
           formatNumber(std::round(share * 1000.0) / 10.0) + "% of the pixels)";
}

// A sequence (the input a pattern with ####): every frame with one camera and one κ, so the
// frames do not jump or flicker. Unset camera position or look-at: framed on the union of the
// frames' active boxes. κ chosen from a grid (one cloudbake did not write, without --kappa or
// the scene's): the first frame's. Then each frame is an ordinary run with those fixed.
int runSequence(const RenderJob& job)
{
    if (job.output.empty() || !isFramePattern(job.output))
        throwUsage("-o " + (job.output.empty() ? std::string("(none)") : job.output) + ": the input " + job.input +
                   " is a sequence, expected an output pattern with # for the frame number too (e.g. -o frame_####.png)");
    if (!job.exportPov.empty()) throwUsage("--export-pov with a sequence input: export one frame (name its file)");
    if (!job.exportLight.empty()) throwUsage("--export-light with a sequence input: export one frame (name its file)");
    if (job.list) throwUsage("--list with a sequence input: list one frame (name its file)");
    std::vector<int64_t> frames;
    if (!job.frames.empty()) {
        const FrameRange r = parseFrameRange(job.frames);
        for (int64_t f = r.first; f <= r.last; ++f) frames.push_back(f);
    } else {
        frames = findFrames(job.input);
        if (frames.empty()) throwInput(job.input + ": no file matches this sequence pattern (# stands for a frame number's digits)");
    }
    for (int64_t f : frames) checkOutputPath(framePath(job.output, f), {framePath(job.input, f)});
    const format::Scene resolved = sceneOf(job);
    if (job.printScene) std::fputs(format::toJson(resolved, format::SceneParts::Render).c_str(), stdout);

    RenderJob frameJob = job;
    frameJob.inputs.clear();  // each frame's one file is frameJob.input
    frameJob.printScene = false;
    frameJob.frames.clear();
    if (!resolved.camera.position || !resolved.camera.lookAt || (!job.kappa && !resolved.shading.kappaGiven)) {
        // Pass 1: the union of the frames' world boxes (one grid in memory at a time).
        BBox3 all;
        bool foreignFirst = false;
        double firstColumn = 0;
        std::unique_ptr<FogGrid> first;
        for (size_t i = 0; i < frames.size(); ++i) {
            FogGrid g = loadFogGrid(framePath(job.input, frames[i]), job.gridName);
            const BBox3 b = g.worldBBox();
            if (!b.empty()) all.expand(b.min), all.expand(b.max);
            if (i == 0) first = std::make_unique<FogGrid>(std::move(g));
        }
        const Camera camera = frameCamera(resolved.camera, all);
        frameJob.camera = camera.position();
        frameJob.lookAt = camera.lookAt();
        foreignFirst = first->info().cloudbakeVersion.empty();
        if (!job.kappa && !resolved.shading.kappaGiven && foreignFirst) {
            firstColumn = densestColumn(*first, camera.forward());
            if (firstColumn > 0) frameJob.kappa = kGridOpticalDepth / firstColumn;
        }
    }
    const auto t0 = Clock::now();
    for (int64_t f : frames) {
        frameJob.input = framePath(job.input, f);
        frameJob.output = framePath(job.output, f);
        runRenderJob(frameJob);
    }
    summary("cloudrender", job.quiet,
            "rendered " + std::to_string(frames.size()) + " frames " + framePath(job.output, frames.front()) + " ... " +
                framePath(job.output, frames.back()) + " in " + formatSeconds(seconds(t0, Clock::now())) +
                " (one camera" + (frameJob.kappa && !job.kappa ? ", kappa " + formatKappa(*frameJob.kappa) + " from the first frame" : "") + ")");
    return 0;
}

} // namespace

int runRenderJob(const RenderJob& job)
{
    if (job.inputs.size() > 1)
        for (const std::string& in : job.inputs)
            if (isFramePattern(in))
                throwUsage(in + ": a sequence pattern (#) among several inputs; render a sequence alone, or several files (the tiles of one bake) without #");
    if (job.info && isFramePattern(job.input)) throwUsage("--info with a sequence input: describe one frame (name its file)");
    if (isFramePattern(job.input)) return runSequence(job);
    if (!job.frames.empty()) throwUsage("--frames " + job.frames + ": the input " + job.input + " is one file, expected a sequence pattern with # (e.g. cloud_####.vdb)");
    checkJob(job);
    if (job.info) {
        // Machine-readable, for programs (the Blender add-on): JSON only on stdout, so it
        // does not combine with rendering. Several inputs: an array, in their order.
        if (!job.output.empty() || !job.exportPov.empty() || !job.exportLight.empty() || job.printScene || job.list)
            throwUsage("--info prints JSON only; run it without -o, --export-pov, --export-light, --print-scene and --list");
        const std::vector<std::string> ins = inputsOf(job);
        std::string out = ins.size() > 1 ? "[\n" : "";
        for (size_t i = 0; i < ins.size(); ++i) out += (i ? ",\n" : "") + vdb::fileInfoJson(fileInfo(ins[i]));
        if (ins.size() > 1) out += "]\n";
        std::fputs(out.c_str(), stdout);
        return 0;
    }
    if (job.list) {
        for (const std::string& in : inputsOf(job)) std::fputs(formatFileInfo(fileInfo(in)).c_str(), stdout);
        if (job.output.empty() && job.exportPov.empty() && job.exportLight.empty() && !job.printScene) return 0;
    }
    const format::Scene resolved = sceneOf(job);
    if (job.printScene) {
        std::fputs(format::toJson(resolved, format::SceneParts::Render).c_str(), stdout);
        if (job.output.empty() && job.exportPov.empty() && job.exportLight.empty()) return 0;
    }
    checkImageSize(resolved.camera.width, resolved.camera.height);
    const bool wantImage = !job.output.empty() || job.image;
    if (resolved.ocean && wantImage) checkOceanMemory(*resolved.ocean);  // before anything is allocated

    const auto t0 = Clock::now();
    // One file (or one in memory): kept open until its levels of detail are chosen by the
    // camera (lod_levels.h).
    std::unique_ptr<vdb::GridFile> opened;
    // Levels of detail read for the view (lod_levels.h: each level decoded only where the
    // view samples it, one file or the tiles of a bake): with a camera the grid's box does not
    // place, and light that needs level 0 nowhere else (not the physical model's field, motion
    // blur or an export). Else everything as before.
    const bool blurWanted = resolved.camera.shutter > 0 && wantImage;
    bool viewRead = !job.noLod && wantImage && resolved.shading.model == format::ShadingModel::Ontogenetic && !blurWanted &&
                          job.exportLight.empty() && job.exportPov.empty() && resolved.camera.position && resolved.camera.lookAt;
    ViewGrids view;
    if (viewRead) {
        if (!job.file && inputsOf(job).size() == 1) opened = std::make_unique<vdb::GridFile>(inputsOf(job)[0]);
        const vdb::GridFile* one = job.file ? job.file : opened.get();
        // The sun pass marches the level whose voxel matches its lattice (below): level k for a
        // --shadow-step of 2^k voxels or more.
        const int fullLevel =
            !resolved.shading.cast_shadows ? -1 : std::max(0, int(std::floor(std::log2(std::min(job.shadowStep, 65536.0)) + 1e-9)));
        // Nothing marches level 0 alone but a sea's reflections: without a sea the finer levels
        // keep only what the view samples of them.
        view = loadForView(one, inputsOf(job), job.gridName, frameCamera(resolved.camera, BBox3()), job.lodBias, fullLevel,
                           /*dropFiner=*/!resolved.ocean);
        opened.reset();
    }
    // κ from the grid's densest line of sight (below) needs every leaf of level 0: a foreign
    // grid without a κ given is read whole, or its exposure would depend on the camera.
    if (viewRead && !job.kappa && !resolved.shading.kappaGiven && view.grid.info().cloudbakeVersion.empty()) {
        viewRead = false;
        view = ViewGrids();
    }
    if (!viewRead && !job.file && inputsOf(job).size() == 1) opened = std::make_unique<vdb::GridFile>(inputsOf(job)[0]);
    const vdb::GridFile* file = viewRead ? nullptr : job.file ? job.file : opened.get();
    const FogGrid grid = viewRead ? view.grid : file ? loadFogGrid(*file, job.gridName) : loadFogGrids(inputsOf(job), job.gridName);
    if (!job.exportLight.empty()) checkNoLightGrids(grid);
    // Motion blur (marcher.h): the velocity grid of the same file, its seconds at the bake's rate.
    const bool blur = resolved.camera.shutter > 0 && wantImage;
    if (blur && resolved.shading.model == format::ShadingModel::Reference)
        throwUsage("--shutter with the reference path tracer: it has no motion blur; use ontogenetic or physical lighting");
    if (blur && inputsOf(job).size() > 1)
        throwUsage("--shutter with " + std::to_string(inputsOf(job).size()) + " files: motion blur reads one file's velocity; merge the tiles first (cloudbake merge)");
    VelocityField velocity;
    double fps = 0.0;
    std::string fpsFrom;
    if (blur) {
        velocity = loadVelocityField(grid);
        if (job.fps) fps = *job.fps, fpsFrom = "--fps";
        else if ((fps = gridFramesPerSecond(grid)) > 0) fpsFrom = "the bake's";
        else fps = resolved.animation.fps, fpsFrom = resolved.animation.present ? "the scene's animation.fps" : "the default";
    }
    const Camera camera = frameCamera(resolved.camera, grid.worldBBox());
    // The eye rays' levels of detail: the ones the farthest footprint asks for (none with
    // --no-lod, or for the tiles of a bake, or an export).
    std::vector<FogGrid> levels = std::move(view.levels);
    if (file && !viewRead && !job.noLod && wantImage && job.lighting != "reference")
        levels = loadLevels(*file, grid, coarsestLevelNeeded(grid, camera, job.lodBias));
    opened.reset();
    const auto tLoaded = Clock::now();
    // κ (exposure.h): --kappa, else the scene file's, else cloudbake's physical default for
    // its own grids, else the grid's own.
    format::Scene shaded = resolved;
    // The densest line of sight (exposure.h) walks the grid: only when κ comes from it, or
    // for the note after an empty or opaque image.
    std::optional<double> columnCache;
    auto column = [&] {
        if (!columnCache) columnCache = densestColumn(grid, camera.forward());
        return *columnCache;
    };
    std::string kappaFrom;
    if (job.kappa) {
        kappaFrom = "--kappa";
    } else if (resolved.shading.kappaGiven) {
        kappaFrom = "the scene's shading.kappa";
    } else if (!grid.info().cloudbakeVersion.empty()) {
        kappaFrom = "cloudbake's physical default";
    } else if (column() > 0) {
        shaded.shading.kappa = kGridOpticalDepth / column();
        kappaFrom = "from the grid: optical depth " + formatNumber(kGridOpticalDepth) + " through its densest line of sight";
    } else {
        kappaFrom = "the default; the grid has no positive density";
    }
    const RenderScene scene(shaded);
    const std::string kappaText = "kappa " + formatKappa(scene.shading.kappa) + " (" + kappaFrom + ")";
    const std::string what = (inputsOf(job).size() > 1 ? std::to_string(inputsOf(job).size()) + " files' " : std::string()) + "grid '" + grid.name() + "' (" + formatCount(double(grid.activeVoxelCount())) + " voxels" +
                             (grid.info().nanovdb ? ", NanoVDB " + grid.info().type : "") + ")";

    // The reference path tracer needs no light passes: it has its own driver.
    if (wantImage && resolved.shading.model == format::ShadingModel::Reference) {
        std::unique_ptr<OceanSurface> surface;
        if (resolved.ocean && resolved.ocean->wind_speed > 0) surface = std::make_unique<OceanSurface>(*resolved.ocean);
        OceanView oceanView;
        if (resolved.ocean) oceanView = makeOceanView(*resolved.ocean, surface.get(), camera, scene.background);
        reference::ReferenceOptions ro;
        ro.spp = resolved.shading.spp;
        ro.threads = job.threads;
        ro.transparent = job.transparent;
        ro.quiet = job.quiet;
        ro.seed = job.seed;
        if (resolved.ocean) ro.ocean = &oceanView;
        reference::ReferenceStats st;
        const auto tR0 = Clock::now();
        Image img = reference::renderReference(grid, camera, scene, ro, &st);
        const auto tR1 = Clock::now();
        if (!job.image && imageFormatFor(job.output) == ImageFormat::Png) toneMap(img, scene.shading.exposure);
        if (!job.image) writeImage(img, job.output, job.transparent, inputsOf(job));
        const auto tW = Clock::now();
        summary("cloudrender", job.quiet,
                "wrote " + job.output + ": " + std::to_string(img.width) + "x" + std::to_string(img.height) + " of " + what +
                    ", reference path tracing " + std::to_string(ro.spp) + " spp in " + std::to_string(st.passes) + " passes (" +
                    formatCount(double(st.paths)) + " paths, " + formatNumber(std::round(double(st.bounces) / std::max(1.0, double(st.paths)) * 100) / 100) +
                    " bounces per path, " + formatCount(double(st.lookups)) + " density lookups; majorants " + formatCount(double(st.majorantCells)) +
                    " cells of " + formatNumber(st.majorantCellVoxels) + " voxels), in " + formatSeconds(seconds(t0, tW)) + " (read " +
                    formatSeconds(seconds(t0, tLoaded)) + ", render " + formatSeconds(seconds(tR0, tR1)) + ", write " +
                    formatSeconds(seconds(tR1, tW)) + "), " + kappaText + otherGrids(grid));
        const std::string advice = kappaAdvice(img, scene.shading.kappa, column);
        if (!advice.empty()) summary("cloudrender", job.quiet, "note: " + advice);
        if (job.image) *job.image = std::move(img);
    } else if (wantImage || !job.exportLight.empty()) {
        // The light: clouds for eq. 3.20's alt, the light passes the model needs (light.h).
        const ShadingParams& sp = scene.shading;
        const bool physical = sp.model == format::ShadingModel::Physical;
        const auto tLight0 = Clock::now();
        // The sea (ocean.h): the tile is synthesized once per image, on its own thread while
        // the light pass runs (its FFT is serial; the tile depends on the ocean keys only).
        std::unique_ptr<OceanSurface> surface;
        std::exception_ptr oceanError;
        std::thread oceanThread;
        if (resolved.ocean && resolved.ocean->wind_speed > 0)
            oceanThread = std::thread([&] {
                try {
                    surface = std::make_unique<OceanSurface>(*resolved.ocean);
                } catch (...) {
                    oceanError = std::current_exception();
                }
            });
        struct Joiner {
            std::thread& t;
            ~Joiner()
            {
                if (t.joinable()) t.join();
            }
        } joiner{oceanThread};
        // The skip level's leaves index the cloud boxes where the finer levels hold only what
        // the view samples (lod_levels.h).
        const bool skipping = viewRead && view.skipLevel > 0 && levels.size() > size_t(view.skipLevel);
        const CloudBoxes clouds = findClouds(skipping ? view.skip : grid);
        std::unique_ptr<LightPass> sunPass;
        // With levels of detail and texels of 2 voxels or more, the sun pass marches level 1
        // at half the step: the same texels and lattice, a quarter of the leaves (its
        // voxels are the means of level 0's, so the optical depths agree). Not for an
        // export, whose light grids are level 0's.
        // Read for the view, the pass marches level k (its voxel 2^k, k = log2 of --shadow-step,
        // at most the file's last) at 2^-k of the step: the same texels and lattice again.
        const int lightLevel = viewRead && levels.size() > 1 && view.lightLevel > 0 ? view.lightLevel : 1;
        const FogGrid& lightGrid = viewRead && levels.size() > 1 && view.lightLevel > 0 ? view.light : levels.size() > 1 ? levels[1] : grid;
        // The physical model's single scattering is exact but for the pass's texels. Where one
        // texel's side holds an optical depth above kThickTexel at the grid's densest voxel,
        // the pass is built at half the side: there a cloud's rim in front of the sun goes from
        // its shadow to the open sun within one texel (the silver lining's rims were 25 % too
        // dark at 2 voxels). Thinner texels' mean transmittance (LightPass::meanTransmittance)
        // is right to second order in their spread; their lookups stay every --shadow-step.
        constexpr double kThickTexel = 4.0;
        const Vec3 vs = grid.voxelSize();
        const double texelTau = sp.kappa * double(grid.maxValue()) * job.shadowStep * (vs.x + vs.y + vs.z) / 3.0;
        const double passStep = physical && texelTau > kThickTexel ? 0.5 * job.shadowStep : job.shadowStep;
        const bool coarseLight = levels.size() > 1 && passStep >= 2.0 && job.exportLight.empty();
        if (physical || sp.cast_shadows) {
            const double scale = std::exp2(double(lightLevel));
            sunPass = std::make_unique<LightPass>(coarseLight ? lightGrid : grid, scene.sun.direction, sp.kappa,
                                                  coarseLight ? passStep / scale : passStep, job.threads);
            if (coarseLight) sunPass->lookUpFrom(lightGrid, grid);
        }
        // The physical model: the sun single-scattered through the sun pass, everything
        // else from the multiple-scattering field (light/scatter_field.h).
        std::unique_ptr<ScatterField> field;
        if (physical) {
            ScatterFieldParams fp;
            fp.sunDir = scene.sun.direction * (1.0 / length(scene.sun.direction));
            fp.sunIrradiance = scene.sun.color * scene.sun.strength;
            fp.background = scene.background;
            fp.kappa = sp.kappa;
            fp.albedo = sp.albedo;
            fp.g = anisotropyFromU(sp.anisotropy_u);
            fp.phase = sp.phase;
            fp.threads = job.threads;
            field = std::make_unique<ScatterField>(grid, fp);
        }
        Lighting light;
        light.clouds = &clouds;
        light.sun = sunPass.get();
        light.sunAtBoundary = sp.cast_shadow_at_boundary;
        light.sunEvery = int(std::max(1.0, std::min(64.0, std::floor(job.shadowStep / job.step))));
        if (physical) {
            light.physical = true;
            light.field = field.get();
            light.sunDir = scene.sun.direction * (1.0 / length(scene.sun.direction));
            light.sunIrradiance = scene.sun.color * scene.sun.strength;
            light.albedo = sp.albedo;
            light.g = anisotropyFromU(sp.anisotropy_u);
            light.phase = sp.phase;
            light.skyEvery = int(std::max(1.0, std::min(64.0, std::floor(2.0 * job.shadowStep / job.step))));
        }
        if (oceanThread.joinable()) oceanThread.join();
        if (oceanError) std::rethrow_exception(oceanError);
        OceanView oceanView;
        if (resolved.ocean) {
            oceanView = makeOceanView(*resolved.ocean, surface.get(), camera, scene.background);
        }
        const auto tLight1 = Clock::now();
        uint64_t lightBytes = clouds.leafCloud.capacity() * sizeof(int32_t);
        int passes = 0;
        if (sunPass) lightBytes += sunPass->stats().bytes, ++passes;
        if (field) lightBytes += field->stats().bytes;
        if (!job.exportLight.empty()) {
            LightExportParams ep;
            ep.sunDir = light.sunDir;
            ep.sunIrradiance = light.sunIrradiance;
            ep.kappa = sp.kappa;
            ep.albedo = sp.albedo;
            ep.phase = sp.phase == format::PhaseFunction::CornetteShanks ? "cornette_shanks" : "henyey_greenstein";
            ep.g = light.g;
            ep.threads = job.threads;
            const auto tE0 = Clock::now();
            const LightExportResult r = exportLight(grid, *sunPass, field.get(), ep, job.exportLight, inputsOf(job));
            summary("cloudrender", job.quiet,
                    "wrote " + job.exportLight + ": '" + grid.name() + "', '" + kSunTransmittanceGrid + "' (float) and '" +
                        kMultipleScatteringGrid + "' (vec3s) over " + formatCount(double(r.voxels)) + " voxels in " +
                        formatSeconds(seconds(tE0, Clock::now())) + " (light " + formatSeconds(seconds(tLight0, tLight1)) + "), " + kappaText);
        }
        if (wantImage) {
            RenderOptions ro;
            ro.light = light;
            ro.stepVoxels = job.step;
            ro.samples = job.samples;
            ro.threads = job.threads;
            ro.transparent = job.transparent;
            ro.quiet = job.quiet;
            ro.progress = job.progress;
            if (resolved.ocean) ro.ocean = &oceanView;
            ro.lod.levels = &levels;
            ro.lod.pixelAngle = pixelAngle(camera);
            ro.lod.bias = job.lodBias;
            ro.lod.skipLevel = skipping ? view.skipLevel : 0;
            if (blur) {
                ro.motion.velocity = &velocity;
                ro.motion.shutterSeconds = resolved.camera.shutter / fps;
            }
            Image img = renderImage(grid, camera, scene, ro);
            const auto tRendered = Clock::now();
            if (!job.image && physical && imageFormatFor(job.output) == ImageFormat::Png) toneMap(img, sp.exposure);
            if (!job.image) writeImage(img, job.output, job.transparent, inputsOf(job));
            const auto tWritten = Clock::now();
            summary("cloudrender", job.quiet,
                    "wrote " + job.output + ": " + std::to_string(img.width) + "x" + std::to_string(img.height) + " of " + what +
 (img.levelsUsed ? ", " + levelsText(img.levelsUsed) + " of " + std::to_string(levelsInFile(grid)) : std::string()) +
                        (viewRead && view.leaves > view.leavesDecoded
                             ? " (decoded " + formatCount(double(view.leavesDecoded)) + " of " + formatCount(double(view.leaves)) + " leaves, " +
                                   formatCount(double(view.level0Decoded)) + " of level 0's " + formatCount(double(view.level0Leaves)) + "; " +
                                   (skipping ? "level 0 kept " + formatCount(double(view.level0Kept)) + ", walked in " +
                                                   std::to_string(view.level0Read) + " of " + std::to_string(view.sources) + " files; "
                                             : std::string()) +
                                   formatBytes(double(view.bytesDecoded)) + ")"
                             : std::string()) +
                        ", " + formatCount(double(img.samples)) + " samples" + antialiasing(img) + ", in " + formatSeconds(seconds(t0, tWritten)) +
                        " (read " + formatSeconds(seconds(t0, tLoaded)) + ", light " + formatSeconds(seconds(tLight0, tLight1)) + " and " +
                        formatBytes(double(lightBytes)) + " for " + std::to_string(clouds.count()) + " cloud" +
                        (clouds.count() == 1 ? "" : "s") + (passes ? " and " + std::to_string(passes) + " light pass" + (passes == 1 ? "" : "es") : "") +
                        (surface ? " and the ocean's " + std::to_string(surface->resolution()) + "² tile of " + formatNumber(std::round(surface->patchSize() * 10) / 10) + " m (" +
                                       formatBytes(double(surface->bytes())) + ")"
                                 : resolved.ocean ? " and a mirror-flat sea" : "") +
                        (field ? " and a light field of " + formatCount(double(field->stats().photons)) + " photons (" +
                                     formatCount(double(field->stats().collisions)) + " collisions, " + formatCount(double(field->stats().cells)) +
                                     " cells of " + formatNumber(std::round(field->stats().cell * 10) / 10) + " voxels, " +
                                     formatSeconds(field->stats().seconds) + ")"
                               : "") +
                        (blur ? ", motion blur over a shutter of " + formatNumber(resolved.camera.shutter) +
                                    (resolved.camera.shutter == 1 ? " frame (" : " frames (") +
                                    formatNumber(resolved.camera.shutter / fps) + " s at " + formatNumber(fps) + " fps, " + fpsFrom + ")"
                              : "") +
                        ", render " + formatSeconds(seconds(tLight1, tRendered)) +
                        ", write " + formatSeconds(seconds(tRendered, tWritten)) + "), " + kappaText + otherGrids(grid));
            if (resolved.ocean && oceanView.cameraUnderwater)
                summary("cloudrender", job.quiet,
                        "note: the camera (y " + formatNumber(camera.position().y) + ") is not above the ocean's surface (altitude " +
                            formatNumber(resolved.ocean->altitude) +
                            "): every ray is under water and the picture is the water's colour; raise the camera or lower ocean.altitude");
            const std::string advice = kappaAdvice(img, scene.shading.kappa, column);
            if (!advice.empty()) summary("cloudrender", job.quiet, "note: " + advice);
            if (job.image) *job.image = std::move(img);
        }
    }
    if (!job.exportPov.empty()) {
        const PovExportResult r = exportPov(grid, camera, scene, job.transparent, job.exportPov, inputsOf(job));
        summary("cloudrender", job.quiet,
                "wrote " + r.povPath + " and " + r.df3Path + " (" + std::to_string(r.nx) + "x" + std::to_string(r.ny) + "x" +
                    std::to_string(r.nz) + " voxels); render with: povray -D +I" + r.povPath + " +W" +
                    std::to_string(camera.width()) + " +H" + std::to_string(camera.height()) + (job.transparent ? " +UA" : ""));
        if (!r.oceanPath.empty()) summary("cloudrender", job.quiet, "wrote " + r.oceanPath + " (the sea's heights, for the POV-Ray normal)");
    }
    return 0;
}

} // namespace cloudbake::render
