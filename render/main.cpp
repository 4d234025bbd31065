// cloudrender — ray-march a fog-volume VDB with Taxén's ontogenetic shading (SPEC §7),
// or export it to POV-Ray (SPEC §8). This file only parses flags into Options, checks
// them, and calls cloudbake::render.
#include "cloudbake/render/camera.h"
#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/image_io.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/pov_export.h"
#include "cloudbake/render/scene.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/cli.h"
#include "cloudbake/error.h"
#include "cloudbake/progress.h"
#include "cloudbake/signals.h"

#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>

namespace {

using namespace cloudbake;
using namespace cloudbake::render;

struct Options {
    std::string input, output, exportPov, scenePath, gridName;
    std::string res, camera, lookAt, up;
    std::optional<double> fov, kappa;
    double step = 1.0;
    int threads = 0;
    bool transparent = false, quiet = false;
};

double parseNumber(const std::string& flag, const std::string& text, const std::string& whole)
{
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v))
        throwUsage(flag + " " + whole + ": found '" + text + "', expected a finite number");
    return v;
}

Vec3 parseVec3(const std::string& flag, const std::string& text)
{
    std::vector<std::string> parts;
    size_t start = 0;
    for (size_t i = 0; i <= text.size(); ++i)
        if (i == text.size() || text[i] == ',') {
            parts.push_back(text.substr(start, i - start));
            start = i + 1;
        }
    if (parts.size() != 3) throwUsage(flag + " " + text + ": expected three numbers X,Y,Z");
    return {parseNumber(flag, parts[0], text), parseNumber(flag, parts[1], text), parseNumber(flag, parts[2], text)};
}

void parseRes(const std::string& text, int& w, int& h)
{
    const auto x = text.find_first_of("xX");
    if (x == std::string::npos) throwUsage("--res " + text + ": expected WIDTHxHEIGHT, e.g. 540x360");
    const double wd = parseNumber("--res", text.substr(0, x), text), hd = parseNumber("--res", text.substr(x + 1), text);
    if (wd != std::floor(wd) || hd != std::floor(hd)) throwUsage("--res " + text + ": expected whole pixel counts");
    // Refuse before any allocation (SPEC §9), with the size in the message.
    if (wd > 4e9 || hd > 4e9) throwLimit("--res " + text + ": an image side may be at most 65536 pixels");
    w = int(wd);
    h = int(hd);
    checkImageSize(w, h);
}

int run(int argc, char** argv)
{
    Options o;
    CLI::App app{"cloudrender: ray-march a fog-volume VDB with Taxén's ontogenetic shading, or export it to POV-Ray"};
    app.add_option("input", o.input, "input VDB file")->required();
    app.add_option("-o,--output", o.output, "output image: .png (8-bit sRGB) or .exr (linear half RGBA)");
    app.add_option("--export-pov", o.exportPov, "write OUT.pov and OUT.df3 for POV-Ray (same camera, sun, background, kappa)");
    app.add_option("--res", o.res, "image size WxH (default 540x360, or the scene's camera resolution)");
    app.add_option("--camera", o.camera, "camera position X,Y,Z in the VDB's world (default: frame the grid from +z)");
    app.add_option("--look-at", o.lookAt, "point the camera looks at X,Y,Z (default: the grid's centre)");
    app.add_option("--up", o.up, "camera up vector X,Y,Z (default 0,1,0)");
    app.add_option("--fov", o.fov, "vertical field of view in degrees (default 30)");
    app.add_flag("--transparent", o.transparent, "no background: alpha is the cloud's opacity");
    app.add_option("--kappa", o.kappa, "extinction per world unit per unit density, eq. 3.17 (default 0.01)");
    app.add_option("--threads", o.threads, "worker threads (default: all cores)");
    app.add_option("--scene", o.scenePath, "scene file with camera, sun, background and shading");
    app.add_option("--grid", o.gridName, "grid to render (default: density, else the first float fog volume)");
    app.add_option("--step", o.step, "ray-march step in voxels (default 1)");
    app.add_flag("--quiet", o.quiet, "no progress bar or summary line");
    app.set_version_flag("--version", std::string("cloudrender ") + CLOUDBAKE_VERSION);
    if (const auto status = parseCommandLine(app, argc, argv, "cloudrender")) return *status;

    // Check flags before reading anything.
    if (o.output.empty() && o.exportPov.empty()) throwUsage("nothing to do: give -o OUT.png|OUT.exr and/or --export-pov OUT.pov");
    if (!o.output.empty()) {
        imageFormatFor(o.output);
        checkOutputPath(o.output, {o.input});
    }
    if (!o.exportPov.empty()) {
        checkOutputPath(o.exportPov, {o.input});
        checkOutputPath(df3PathFor(o.exportPov), {o.input});
    }
    if (o.threads < 0) throwUsage("--threads " + std::to_string(o.threads) + ": expected 0 (all cores) or more");
    if (!(o.step > 0) || !std::isfinite(o.step) || o.step > 1e6) throwUsage("--step " + std::to_string(o.step) + ": expected a positive number of voxels");
    if (o.kappa && !(*o.kappa >= 0 && std::isfinite(*o.kappa))) throwUsage("--kappa: expected a finite number >= 0");
    if (o.fov && !(*o.fov > 0 && *o.fov < 180)) throwUsage("--fov " + std::to_string(*o.fov) + ": expected degrees in (0, 180)");

    RenderScene scene = o.scenePath.empty() ? RenderScene{} : readScene(o.scenePath);
    // Flags override the scene file.
    if (!o.res.empty()) parseRes(o.res, scene.camera.width, scene.camera.height);
    checkImageSize(scene.camera.width, scene.camera.height);
    if (!o.camera.empty()) scene.camera.position = parseVec3("--camera", o.camera);
    if (!o.lookAt.empty()) scene.camera.lookAt = parseVec3("--look-at", o.lookAt);
    if (!o.up.empty()) scene.camera.up = parseVec3("--up", o.up);
    if (o.fov) scene.camera.fovDeg = *o.fov;
    if (o.kappa) scene.shading.kappa = *o.kappa;

    using Clock = std::chrono::steady_clock;
    auto seconds = [](Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
    const auto t0 = Clock::now();
    const FogGrid grid = loadFogGrid(o.input, o.gridName);
    const auto tLoaded = Clock::now();
    const Camera camera = frameCamera(scene.camera, grid.worldBBox());
    const std::string what = "grid '" + grid.name() + "' (" + formatCount(double(grid.activeVoxelCount())) + " voxels)";

    if (!o.output.empty()) {
        RenderOptions ro;
        ro.stepVoxels = o.step;
        ro.threads = o.threads;
        ro.transparent = o.transparent;
        ro.quiet = o.quiet;
        const Image img = renderImage(grid, camera, scene, ro);
        const auto tRendered = Clock::now();
        writeImage(img, o.output, o.transparent, {o.input});
        const auto tWritten = Clock::now();
        summary("cloudrender", o.quiet,
                "wrote " + o.output + ": " + std::to_string(img.width) + "x" + std::to_string(img.height) + " of " + what + ", " +
                    formatCount(double(img.samples)) + " samples, in " + formatSeconds(seconds(t0, tWritten)) + " (read " +
                    formatSeconds(seconds(t0, tLoaded)) + ", render " + formatSeconds(seconds(tLoaded, tRendered)) + ", write " +
                    formatSeconds(seconds(tRendered, tWritten)) + ")");
    }
    if (!o.exportPov.empty()) {
        const PovExportResult r = exportPov(grid, camera, scene, o.transparent, o.exportPov, {o.input});
        summary("cloudrender", o.quiet,
                "wrote " + r.povPath + " and " + r.df3Path + " (" + std::to_string(r.nx) + "x" + std::to_string(r.ny) + "x" +
                    std::to_string(r.nz) + " voxels); render with: povray +I" + r.povPath + " +W" + std::to_string(camera.width()) +
                    " +H" + std::to_string(camera.height()) + (o.transparent ? " +UA" : ""));
    }
    return 0;
}

} // namespace

int main(int argc, char** argv)
{
    cloudbake::installSignalHandlers();
    return cloudbake::runMain("cloudrender", [&] { return run(argc, argv); });
}
