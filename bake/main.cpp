// cloudbake — bake a cloud template or scene into a sparse OpenVDB density grid.
// This file only parses flags into a BakeJob; everything else is cloudbake::bake (bake/job.h).
#include "cloudbake/bake/job.h"
#include "cloudbake/cli.h"
#include "cloudbake/error.h"
#include "cloudbake/signals.h"
#include "cloudbake/system.h"

#include <CLI/CLI.hpp>


int main(int argc, char** argv)
{
    cloudbake::installSignalHandlers();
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
        app.add_option("--max-voxels", job.maxVoxels, "refuse bakes estimated past this many active voxels (default: from memory)")
            ->default_val(cloudbake::defaultMaxVoxels())
            ->check(CLI::Range(uint64_t(1), uint64_t(1) << 50));
        app.add_flag("--print-input", job.printInput,
                     "print the template or scene as read, every default filled in, as JSON (bakes nothing without -o)");
        app.add_flag("--print-instances", job.printInstances,
                     "print the clouds the bake places (fields expanded, variations applied: each one's ellipsoids, "
                     "translate, scale, rotation and seeds) as JSON; bakes nothing without -o");
        app.add_flag("-q,--quiet", job.quiet, "no progress bar and no summary line");

        if (const auto status = cloudbake::parseCommandLine(app, argc, argv, "cloudbake")) return *status;

        if (*seedOpt) job.seed = seed;
        return cloudbake::bake::runBakeJob(job);
    });
}
