// A bake that returns its grids (in_memory.h): runBakeJob()'s steps without the files.
#include "cloudbake/bake/in_memory.h"

#include "cloudbake/bake/baker.h"
#include "cloudbake/error.h"
#include "cloudbake/progress.h"
#include "cloudbake/strings.h"
#include "cloudbake/system.h"
#include "jobs/metadata.h"
#include "model/animation.h"

#include <tbb/global_control.h>

#include <memory>

namespace cloudbake::bake {

std::vector<BakedFrame> bakeInMemory(const BakeInput& input, const MemoryBakeOptions& options, ProgressSink* sink,
                                     bool* sequence)
{
    if (options.threads < 0 || options.threads > 1024)
        throwUsage("threads " + std::to_string(options.threads) + ": expected 0 (all cores) to 1024");
    if (options.seed && (*options.seed < 0 || *options.seed > (int64_t(1) << 53)))
        throwUsage("seed " + std::to_string(*options.seed) + ": expected 0 to 2^53");
    if (options.lod < 1 || options.lod > kMaxLodLevels)
        throwUsage("lod " + std::to_string(options.lod) + ": expected 1 to " + std::to_string(kMaxLodLevels) +
                   " levels (1: the grid alone; level " + std::to_string(kMaxLodLevels - 1) + " already has " +
                   std::to_string(1 << (kMaxLodLevels - 1)) + " times the voxel size)");
    if (!options.frames.empty()) parseFrameRange(options.frames, "frames");
    std::unique_ptr<tbb::global_control> threads;
    if (options.threads > 0)
        threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(options.threads));

    const std::optional<FrameRange> range = framesToBake(input, options.frames);

    SourceRef voxelRef, densityRef;
    const double voxelSize = resolveVoxelSize(input, options.voxelSize, &voxelRef);
    if (input.kind == InputKind::Template) densityRef = input.tmpl.voxelSizeRef, densityRef.pointer = "/density_scale";
    else densityRef.file = input.path, densityRef.pointer = "/clouds";
    const uint64_t maxVoxels = options.maxVoxels ? options.maxVoxels : defaultMaxVoxels();

    InstanceOptions opt;
    opt.seed = options.seed;
    opt.voxelSize = voxelSize;  // weather placement measures footprints at the bake's voxel size
    const std::vector<Instance> instances = instantiate(input, opt);

    // The frames: a sequence's (each at its time), or one still grid (frame -1, time 0).
    struct Planned {
        int64_t frame;
        FrameTime time;
        DensityField field;
        uint64_t leaves = 0;  // candidate leaves, counted only for a sink (it walks the leaf list)
    };
    std::vector<Planned> planned;
    double fps = 0.0;
    if (range) {
        const format::Animation& anim = animationOf(input);
        fps = anim.fps;
        for (int64_t f = range->first; f <= range->last; ++f)
            planned.push_back({f, frameTime(anim, f), buildDensityField(instances, voxelSize, frameTime(anim, f)), 0});
    } else {
        planned.push_back({-1, FrameTime{}, buildDensityField(instances, voxelSize, FrameTime{}), 0});
    }
    if (sequence) *sequence = bool(range);

    // Every frame's limits before any is baked, as the CLI checks them.
    uint64_t total = 0;
    for (Planned& p : planned) {
        checkBakeLimits(estimateBake(p.field, voxelSize), voxelSize, maxVoxels, voxelRef);
        if (sink) total += p.leaves = countCandidateLeaves(p.field, voxelSize);
    }
    if (sink) sink->total = total;

    std::vector<BakedFrame> out;
    for (const Planned& p : planned) {
        std::unique_ptr<Progress> progress;
        if (sink) progress = std::make_unique<Progress>("baking", p.leaves, true, sink);
        if (sink && sink->stop) throw Error(ExitCode::Interrupted, "interrupted");
        BakedFrame bf;
        bf.frame = p.frame;
        // The density's leaves from an arena the grid owns: this process's operator new[] is
        // not the executable's huge-page one (leaf_arena.h).
        bf.grid = bakeGrid(p.field, voxelSize, progress.get(), densityRef, nullptr, p.frame >= 0 && !options.noVelocity, fps,
                           /*arenaBuffers=*/true);
        bf.meta = gridMetadata(input, opt, p.field, instances.size(), voxelSize, p.frame, p.time, fps);
        bf.meta.lodLevels = options.lod;  // the levels are made when the grid is written, as the CLI's are
        bf.inputs = input.files;
        out.push_back(std::move(bf));
    }
    return out;
}

} // namespace cloudbake::bake
