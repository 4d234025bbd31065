// cloudbake — bake a cloud template or scene into a sparse OpenVDB density grid.
// This file only parses flags into a BakeJob; everything else is cloudbake::bake (bake/job.h).
#include "cloudbake/bake/job.h"
#include "cloudbake/cli.h"
#include "cloudbake/error.h"
#include "cloudbake/signals.h"
#include "cloudbake/system.h"

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdlib>
#include <string>


namespace {

// A size with an optional binary suffix: 512M, 64G, 1.5T (bytes without one).
double parseSize(const std::string& text, const std::string& flag)
{
    char* end = nullptr;
    double v = std::strtod(text.c_str(), &end);
    const std::string unit = end ? std::string(end) : "";
    if (end == text.c_str() || !(v > 0) || !std::isfinite(v)) cloudbake::throwUsage(flag + " " + text + ": expected a size such as 64G or 512M");
    if (unit == "K" || unit == "KiB") v *= 1024.0;
    else if (unit == "M" || unit == "MiB") v *= 1048576.0;
    else if (unit == "G" || unit == "GiB") v *= 1073741824.0;
    else if (unit == "T" || unit == "TiB") v *= 1099511627776.0;
    else if (!unit.empty()) cloudbake::throwUsage(flag + " " + text + ": unknown unit \"" + unit + "\", expected K, M, G or T");
    return v;
}

// cloudbake plan SCENE --tiles N [--sbatch FILE ...]
int plan(int argc, char** argv)
{
    cloudbake::bake::PlanJob job;
    int64_t seed = -1;
    std::string nodeMemory;
    CLI::App app{"cloudbake plan: cut a bake into N tiles (--tiles N, or --tile-size METRES) and print each tile's estimated active voxels, memory and time "
                 "(and the whole bake's); optionally write a Slurm array script that bakes them"};
    app.add_option("input", job.input, "template or scene file (.json)")->required();
    int tiles = 0;
    auto* tilesOpt = app.add_option("--tiles", tiles, "number of tiles N (each baked by cloudbake INPUT --tile I/N)");
    app.add_option("--tile-size", job.tileSize, "instead of --tiles: as many tiles as make them about this many metres across");
    app.add_option("-o,--output", job.output, "the merged grid OUT.vdb; tile I is OUT_tile_000I.vdb (needed with --sbatch)");
    app.add_option("--sbatch", job.sbatch, "write a Slurm array job script: one task per tile, memory and time from the estimates");
    app.add_option("--throttle", job.throttle, "at most K tasks of the array at once (sbatch --array=...%K)")->check(CLI::Range(1, 1000000));
    app.add_option("--cpus-per-task", job.cpusPerTask, "threads of each tile task (default 2)");
    app.add_flag("--missing", job.missing, "the script's array holds only the tiles whose file does not exist yet");
    app.add_option("--node-cpus", job.nodeCpus, "cores of a cluster node, for tasks per node (default: this machine's)")
        ->check(CLI::Range(1, 1000000));
    app.add_option("--node-memory", nodeMemory, "memory of a cluster node, e.g. 256G (default: this machine's)");
    auto* seedOpt = app.add_option("--seed", seed, "as for the bake")->check(CLI::Range(int64_t(0), int64_t(1) << 53));
    app.add_option("--voxel-size", job.voxelSize, "as for the bake");
    app.add_flag("--half", job.half, "as for the bake");
    app.add_option("--lod", job.lod, "as for the bake: the script's tasks bake N levels of detail");
    app.add_option("--cloudbake", job.cloudbakePath, "the cloudbake the script runs (default: this one)");
    if (const auto status = cloudbake::parseCommandLine(app, argc, argv, "cloudbake plan")) return *status;
    if (*seedOpt) job.seed = seed;
    if (*tilesOpt) job.tiles = tiles;
    if (!nodeMemory.empty()) job.nodeMemory = parseSize(nodeMemory, "--node-memory");
    return cloudbake::bake::runPlanJob(job);
}

// cloudbake merge TILE... -o OUT.vdb
int merge(int argc, char** argv)
{
    cloudbake::bake::MergeJob job;
    CLI::App app{"cloudbake merge: merge the tiles of one bake (cloudbake INPUT --tile I/N) into one grid, byte for byte "
                 "the grid the whole bake writes"};
    app.add_option("tiles", job.tiles, "every tile file of the bake (e.g. out/sky_tile_*.vdb)")->required();
    app.add_option("-o,--output", job.output, "the merged grid (.vdb)")->required();
    app.add_flag("-q,--quiet", job.quiet, "no summary line");
    if (const auto status = cloudbake::parseCommandLine(app, argc, argv, "cloudbake merge")) return *status;
    return cloudbake::bake::runMergeJob(job);
}

} // namespace

int main(int argc, char** argv)
{
    cloudbake::installSignalHandlers();
    // Two other forms: `cloudbake plan ...` and `cloudbake merge ...` (a file named plan or
    // merge is ./plan).
    if (argc > 1 && std::string(argv[1]) == "plan")
        return cloudbake::runMain("cloudbake", [&] { return plan(argc - 1, argv + 1); });
    if (argc > 1 && std::string(argv[1]) == "merge")
        return cloudbake::runMain("cloudbake", [&] { return merge(argc - 1, argv + 1); });
    return cloudbake::runMain("cloudbake", [&]() -> int {
        cloudbake::bake::BakeJob job;
        int64_t seed = -1;

        CLI::App app{"cloudbake: bake a cloud template or scene (JSON) into a sparse OpenVDB fog volume"};
        app.set_version_flag("--version", std::string("cloudbake ") + CLOUDBAKE_VERSION);
        app.add_option("input", job.input, "template or scene file (.json)")->required();
        app.add_option("-o,--output", job.output, "output grid: OUT.vdb (OpenVDB) or OUT.nvdb (NanoVDB)");
        app.add_option("--threads", job.threads, "worker threads (0: all cores)")->check(CLI::Range(0, 1024));
        auto* seedOpt = app.add_option("--seed", seed, "variation seed (eq. 2.50-2.55); for a scene, added to every instance seed")
                            ->check(CLI::Range(int64_t(0), int64_t(1) << 53));
        app.add_option("--voxel-size", job.voxelSize, "voxel size in world units (overrides the file)");
        app.add_option("--variations", job.variations,
                       "write K variations OUT_0001.vdb ... OUT_000K.vdb (variation i uses seed base+i-1)")
            ->check(CLI::Range(1, 9999));
        app.add_option("--frames", job.frames,
                       "bake frames A-B (or A) of the animation as OUT_0001.vdb ... named by frame number (overrides animation.frames)");
        app.add_flag("--half", job.half, "store values as 16-bit half floats");
        app.add_option("--lod", job.lod,
                       "write N levels of detail: density, density_level_1 ... at 2x, 4x ... the voxel size (1-16; default 1: none)");
        app.add_flag("--no-velocity", job.noVelocity,
                     "animated bakes: leave out the velocity grid (m/s, for motion blur) written beside density");
        app.add_option("--max-voxels", job.maxVoxels, "refuse bakes estimated past this many active voxels (default: from memory)")
            ->default_val(cloudbake::defaultMaxVoxels())
            ->check(CLI::Range(uint64_t(1), uint64_t(1) << 50));
        app.add_flag("--print-input", job.printInput,
                     "print the template or scene as read, every default filled in, as JSON (bakes nothing without -o)");
        app.add_flag("--print-instances", job.printInstances,
                     "print the clouds the bake places (fields expanded, variations applied: each one's ellipsoids, "
                     "translate, scale, rotation and seeds) as JSON; bakes nothing without -o");
        app.add_flag("-q,--quiet", job.quiet, "no progress bar and no summary line");
        std::string tile;
        auto* tileOpt = app.add_option("--tile", tile, "bake only tile I of N (into its own file; cloudbake merge joins them; see cloudbake plan --help)")
            ->type_name("I/N");
        app.footer("Other forms:\n  cloudbake plan INPUT --tiles N [-o OUT.vdb --sbatch FILE]   cut a bake into tiles, print their costs, write a Slurm script\n"
                   "  cloudbake merge TILE... -o OUT.vdb                           merge one bake's tiles into the grid the whole bake writes");

        if (const auto status = cloudbake::parseCommandLine(app, argc, argv, "cloudbake")) return *status;

        if (*seedOpt) job.seed = seed;
        if (*tileOpt) job.tile = tile;
        return cloudbake::bake::runBakeJob(job);
    });
}
