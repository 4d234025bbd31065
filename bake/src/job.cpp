// One `cloudbake` run (see job.h): parse → instances → field → limits → bake → write.
#include "cloudbake/bake/job.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/instance.h"
#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/error.h"
#include "cloudbake/format/dump.h"
#include "cloudbake/strings.h"
#include "cloudbake/progress.h"
#include "cloudbake/system.h"

#include <tbb/global_control.h>

#include <chrono>
#include <cstdio>
#include <memory>

namespace cloudbake::bake {

std::string variationPath(const std::string& output, int i)
{
    const auto slash = output.find_last_of('/');
    const auto dot = output.find_last_of('.');
    char num[16];
    std::snprintf(num, sizeof num, "_%04d", i);
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return output + num;
    return output.substr(0, dot) + num + output.substr(dot);
}

namespace {

std::string voxelText(double v)
{
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

} // namespace

int runBakeJob(const BakeJob& job)
{
    // Threads: --threads N caps TBB's pool for the whole run (0 keeps TBB's default).
    std::unique_ptr<tbb::global_control> threads;
    if (job.threads > 0)
        threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(job.threads));

    const BakeInput input = loadInput(job.input);
    if (job.printInput) {
        std::fputs((input.kind == InputKind::Template ? format::toJson(input.tmpl) : format::toJson(input.scene)).c_str(), stdout);
        if (job.output.empty()) return 0;
    }

    // Output paths: check every one before the bake starts (missing folder, output = input:
    // exit 5), then the format (exit 2).
    std::vector<std::string> outputs;
    if (job.variations > 0)
        for (int i = 1; i <= job.variations; ++i) outputs.push_back(variationPath(job.output, i));
    else
        outputs.push_back(job.output);
    for (const auto& o : outputs) checkOutputPath(o, input.files);
    const OutputFormat format = outputFormatFor(job.output);

    SourceRef voxelRef;
    const double voxelSize = resolveVoxelSize(input, job.voxelSize, &voxelRef);
    const uint64_t maxVoxels = job.maxVoxels ? job.maxVoxels : defaultMaxVoxels();

    // A template's variation i uses seed base + i − 1 (base: --seed, variation.seed, else 1).
    int64_t base = -1;
    if (job.seed) base = *job.seed;
    else if (input.kind == InputKind::Template && input.tmpl.variation.present) base = input.tmpl.variation.seed;
    else if (job.variations > 0) base = input.kind == InputKind::Template ? 1 : 0;

    SourceRef densityRef;
    if (input.kind == InputKind::Template) densityRef = input.tmpl.voxelSizeRef, densityRef.pointer = "/density_scale";
    else densityRef.file = input.path, densityRef.pointer = "/clouds";

    for (size_t v = 0; v < outputs.size(); ++v) {
        const auto t0 = std::chrono::steady_clock::now();
        InstanceOptions opt;
        if (base >= 0) opt.seed = base + int64_t(v);
        const std::vector<Instance> instances = instantiate(input, opt);
        const DensityField field = buildDensityField(instances, voxelSize);

        // Refuse before allocating anything grid-sized (SPEC §9).
        const BakeEstimate est = estimateBake(field, voxelSize);
        checkBakeLimits(est, voxelSize, maxVoxels, voxelRef);

        std::unique_ptr<Progress> progress;
        if (!job.quiet && stderrIsTerminal())
            progress = std::make_unique<Progress>("baking " + outputs[v], countCandidateLeaves(field, voxelSize), job.quiet);
        const BakedGrid grid = bakeGrid(field, voxelSize, progress.get(), densityRef);
        if (progress) progress->finish();

        GridMetadata meta;
        meta.name = input.name();
        meta.source = input.text;
        meta.sourceKind = input.kindName();
        meta.seed = variationSeedOf(input, opt);
        meta.noiseSeed = input.kind == InputKind::Template ? input.tmpl.noise.seed : -1;
        meta.voxelSize = voxelSize;
        for (size_t i = 0, e = 0; i < instances.size(); ++i) {
            std::array<double, 6> b{1e300, 1e300, 1e300, -1e300, -1e300, -1e300};
            for (size_t k = 0; k < instances[i].ellipsoids.size() && e < field.ellipsoids().size(); ++k, ++e) {
                const auto& fe = field.ellipsoids()[e];
                const double lo[3] = {fe.boxMin.x, fe.boxMin.y, fe.boxMin.z}, hi[3] = {fe.boxMax.x, fe.boxMax.y, fe.boxMax.z};
                for (int a = 0; a < 3; ++a) {
                    b[size_t(a)] = std::min(b[size_t(a)], lo[a]);
                    b[size_t(a) + 3] = std::max(b[size_t(a) + 3], hi[a]);
                }
            }
            if (b[0] <= b[3]) meta.instanceBoxes.push_back(b);
        }
        const size_t bytes = writeGrid(grid, meta, outputs[v], job.half, input.files);

        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::string bbox = "empty";
        if (grid.activeVoxels > 0)
            bbox = std::to_string(grid.activeMax[0] - grid.activeMin[0] + 1) + "x" +
                   std::to_string(grid.activeMax[1] - grid.activeMin[1] + 1) + "x" +
                   std::to_string(grid.activeMax[2] - grid.activeMin[2] + 1);
        summary("cloudbake", job.quiet,
                "wrote " + outputs[v] + ": " + formatCount(double(grid.activeVoxels)) + " active voxels, " +
                    formatBytes(double(bytes)) + ", " + formatSeconds(seconds) + " (index bbox " + bbox + ", voxel " +
                    voxelText(voxelSize) + " m" + (format == OutputFormat::NanoVdb ? ", NanoVDB" : "") +
                    (job.half ? ", half" : "") + ")");
    }
    return 0;
}

} // namespace cloudbake::bake
