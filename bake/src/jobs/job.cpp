// One `cloudbake` run (see job.h): parse → instances → field → limits → bake → write.
#include "cloudbake/bake/job.h"

#include "cloudbake/atomic_output.h"
#include "model/animation.h"
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/instance.h"
#include "tiles/tiles.h"
#include "jobs/metadata.h"
#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/error.h"
#include "cloudbake/format/dump.h"
#include "cloudbake/strings.h"
#include "cloudbake/progress.h"
#include "cloudbake/system.h"

#include <tbb/global_control.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <atomic>
#include <exception>
#include <mutex>

#include <unistd.h>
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

// CLOUDBAKE_PROFILE=1: one stderr line per phase of the run, with wall and process-CPU seconds
// since the previous mark (the first mark measures from process start: dynamic linking, static
// initialisers). For finding where the time of a run goes (README, "Benchmarks"); not part of the CLI's contract.
class PhaseClock {
public:
    PhaseClock() : mOn(std::getenv("CLOUDBAKE_PROFILE") != nullptr) { mLastCpu = 0; mLast = processStart(); }
    void mark(const char* phase)
    {
        if (!mOn) return;
        const double now = wall(), cpu = cpuNow();
        std::fprintf(stderr, "profile: %-22s %8.1f ms wall %8.1f ms cpu\n", phase, 1e3 * (now - mLast), 1e3 * (cpu - mLastCpu));
        mLast = now, mLastCpu = cpu;
    }

private:
    static double wall()
    {
        timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
    }
    static double cpuNow()
    {
        timespec ts;
        clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
        return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
    }
    // Process start from /proc/self/stat (field 22, clock ticks since boot) and the boot time.
    static double processStart()
    {
        double start = wall();
        if (FILE* f = std::fopen("/proc/self/stat", "r")) {
            char buf[1024];
            const size_t n = std::fread(buf, 1, sizeof buf - 1, f);
            std::fclose(f);
            buf[n] = 0;
            const char* p = std::strrchr(buf, ')');
            unsigned long long ticks = 0;
            for (int field = 2; p && *p && field < 22; ++p)
                if (*p == ' ') ++field;
            if (p && std::sscanf(p, "%llu", &ticks) == 1) {
                timespec up, rt;
                clock_gettime(CLOCK_BOOTTIME, &up);
                clock_gettime(CLOCK_REALTIME, &rt);
                const double boot = double(rt.tv_sec) + 1e-9 * double(rt.tv_nsec) - (double(up.tv_sec) + 1e-9 * double(up.tv_nsec));
                start = boot + double(ticks) / double(sysconf(_SC_CLK_TCK));
            }
        }
        return start;
    }
    bool mOn;
    double mLast, mLastCpu;
};

std::string voxelText(double v)
{
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

} // namespace

namespace {

std::string number(double v)
{
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}

std::string vec(const Vec3& v) { return "[" + number(v.x) + ", " + number(v.y) + ", " + number(v.z) + "]"; }

std::string quoted(const std::string& s)
{
    std::string out = "\"";
    for (const char c : s) {
        if (c == '"' || c == '\\') out += '\\', out += c;
        else if (static_cast<unsigned char>(c) < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            out += buf;
        } else out += c;
    }
    return out + "\"";
}

// --print-instances: the placed, varied clouds (instance.h) for the Blender editor's variation
// previews and fields; numbers with 17 significant digits (they read back exactly).
std::string instancesJson(const BakeInput& input, const std::vector<Instance>& instances, int64_t templateSeed)
{
    std::string out = "{\n  \"instances\": [";
    for (size_t i = 0; i < instances.size(); ++i) {
        const Instance& in = instances[i];
        out += i ? ",\n" : "\n";
        out += "    {\"template\": " + quoted(in.tmpl->path) + ", \"name\": " + quoted(in.tmpl->name) +
               ", \"translate\": " + vec(in.translate) + ", \"scale\": " + number(in.scale) + ", \"rotate_y\": " +
               number(in.rotate_y) + ", \"noise_seed\": " + std::to_string(in.noiseSeed) + ",\n     \"ellipsoids\": [";
        for (size_t e = 0; e < in.ellipsoids.size(); ++e)
            out += std::string(e ? ", " : "") + "{\"center\": " + vec(in.ellipsoids[e].center) + ", \"radii\": " +
                   vec(in.ellipsoids[e].radii) + "}";
        out += "]";
        // Meshes are not varied: the template's, in template space (the instance places them).
        if (!in.tmpl->meshes.empty()) {
            out += ",\n     \"meshes\": [";
            for (size_t m = 0; m < in.tmpl->meshes.size(); ++m) {
                const format::MeshShape& ms = in.tmpl->meshes[m];
                out += std::string(m ? ", " : "") + "{\"file\": " + quoted(ms.file) + ", \"path\": " + quoted(ms.path) +
                       ", \"translate\": " + vec(ms.translate) + ", \"scale\": " + number(ms.scale) + "}";
            }
            out += "]";
        }
        out += "}";
    }
    out += "\n  ]";
    if (input.kind == InputKind::Template) out += ",\n  \"variation_seed\": " + std::to_string(templateSeed);
    return out + "\n}\n";
}

// What every grid of a run shares (the input, the voxel size, the options).
struct RunContext {
    const BakeJob& job;
    const BakeInput& input;
    PhaseClock& clock;
    double voxelSize;
    SourceRef voxelRef, densityRef;
    uint64_t maxVoxels;
    OutputFormat format;
    std::optional<TileSpec> tile = std::nullopt;  // --tile I/N: bake only that tile (tiles.h)
};

// One grid: field → limits → bake → write. Returns the summary line. `frame` < 0: a still grid.
std::string bakeAndWrite(const RunContext& rc, const std::vector<Instance>& instances, const InstanceOptions& opt,
                         const FrameTime& time, int64_t frame, double fps, const std::string& output, bool drawProgress)
{
    const auto t0 = std::chrono::steady_clock::now();
    const DensityField field = buildDensityField(instances, rc.voxelSize, time);
    rc.clock.mark("instances, field");

    // A tile: its box in the layout every tile of the bake computes alike (tiles.h).
    TileLayout layout;
    TileBox box;
    if (rc.tile) {
        layout = layoutTiles(field, rc.voxelSize, rc.tile->count);
        box = layout.box(rc.tile->index);
    }
    const TileBox* clip = rc.tile ? &box : nullptr;

    // Refuse before allocating anything grid-sized (--max-voxels; docs/FORMATS.md, "Command-line conventions");
    // a tile is checked on its own share.
    const BakeEstimate est = estimateBake(field, rc.voxelSize, clip);
    checkBakeLimits(est, rc.voxelSize, rc.maxVoxels, rc.voxelRef);
    rc.clock.mark("estimate, limits");

    std::unique_ptr<Progress> progress;
    if (drawProgress && !rc.job.quiet && progressShown())
        progress = std::make_unique<Progress>("baking " + output, countCandidateLeaves(field, rc.voxelSize, clip), rc.job.quiet);
    // An animated frame carries its velocity (motion blur) unless --no-velocity; a still grid none.
    const bool velocity = frame >= 0 && !rc.job.noVelocity;
    const BakedGrid grid = bakeGrid(field, rc.voxelSize, progress.get(), rc.densityRef, clip, velocity, fps);
    if (progress) progress->finish();
    rc.clock.mark("bake");
    if (std::getenv("CLOUDBAKE_PROFILE"))
        std::fprintf(stderr, "profile: grid in core %.1f MiB, %zu leaves, %.2f M Turbulence evaluations (%s)\n",
                     double(grid.inCoreBytes) / 1048576.0, grid.leafCount, double(grid.noisePoints) / 1e6,
                     activeSimdTarget().c_str());

    const BakeInput& input = rc.input;
    GridMetadata meta = gridMetadata(input, opt, field, instances.size(), rc.voxelSize, frame, time, fps);
    meta.lodLevels = rc.job.lod;
    if (rc.tile) {
        meta.tileIndex = rc.tile->index;
        meta.tileCount = rc.tile->count;
        meta.sceneHash = bakeIdentity(input, rc.job.seed, rc.voxelSize, rc.job.half);
        meta.tileLayout = layout.text();
        const auto side = [](int64_t v) { return v == -kUnbounded ? std::string("-inf") : v == kUnbounded ? std::string("+inf") : std::to_string(v); };
        meta.tileBox = side(box.lo[0]) + " " + side(box.hi[0]) + " " + side(box.lo[1]) + " " + side(box.hi[1]);
    }
    const size_t bytes = writeGrid(grid, meta, output, rc.job.half, input.files);
    rc.clock.mark("Blosc .vdb write, rename");

    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::string bbox = "empty";
    if (grid.activeVoxels > 0)
        bbox = std::to_string(grid.activeMax[0] - grid.activeMin[0] + 1) + "x" +
               std::to_string(grid.activeMax[1] - grid.activeMin[1] + 1) + "x" +
               std::to_string(grid.activeMax[2] - grid.activeMin[2] + 1);
    const std::string tileText = rc.tile ? " (tile " + std::to_string(rc.tile->index) + "/" + std::to_string(rc.tile->count) +
                                               ", " + layout.describe(rc.tile->index, rc.voxelSize) + " m)"
                                         : "";
    return "wrote " + output + tileText + ": " + formatCount(double(grid.activeVoxels)) + " active voxels, " +
           formatBytes(double(bytes)) + ", " + formatSeconds(seconds) + " (index bbox " + bbox + ", voxel " +
           voxelText(rc.voxelSize) + " m" + (rc.format == OutputFormat::NanoVdb ? ", NanoVDB" : "") +
           (rc.job.half ? ", half" : "") + (frame >= 0 ? ", t " + voxelText(time.t) + " s" : "") + ")";
}

// A sequence: every frame's limits first (nothing is written when one is refused), then the
// frames baked a few at a time (each bake is itself parallel) and written as each finishes,
// summaries in frame order. Memory: the frames in flight, not the sequence.
void bakeSequence(const RunContext& rc, const FrameRange& range)
{
    const format::Animation& anim = animationOf(rc.input);
    const InstanceOptions opt = [&] {
        InstanceOptions o;
        if (rc.job.seed) o.seed = *rc.job.seed;
        o.voxelSize = rc.voxelSize;
        return o;
    }();
    const std::vector<Instance> instances = instantiate(rc.input, opt);
    for (int64_t f = range.first; f <= range.last; ++f) {
        const DensityField field = buildDensityField(instances, rc.voxelSize, frameTime(anim, f));
        checkBakeLimits(estimateBake(field, rc.voxelSize), rc.voxelSize, rc.maxVoxels, rc.voxelRef);
    }

    FrameLedger ledger(range, rc.job.output);
    std::unique_ptr<Progress> progress;
    if (!rc.job.quiet && progressShown())
        progress = std::make_unique<Progress>("baking frames " + std::to_string(range.first) + "-" + std::to_string(range.last),
                                              uint64_t(range.count()), rc.job.quiet);
    const auto t0 = std::chrono::steady_clock::now();
    // Frames in flight: enough to keep every core busy between one frame's parallel bake and
    // its serial write, few enough that memory stays a few grids.
    const size_t inFlight = size_t(std::clamp(tbb::this_task_arena::max_concurrency(), 2, 4));
    int64_t next = range.first;
    // A frame that fails stops the input (no new frames start) and is kept; the frames in
    // flight finish on their own and the pipeline ends normally, so nothing is cancelled
    // half-way; then the first failure is reported with the ledger.
    std::mutex failureMutex;
    std::exception_ptr failure;
    std::atomic<bool> failed{false};
    tbb::parallel_pipeline(
        inFlight,
        tbb::make_filter<void, int64_t>(tbb::filter_mode::serial_in_order,
                                        [&](tbb::flow_control& fc) -> int64_t {
                                            if (failed.load() || next > range.last) {
                                                fc.stop();
                                                return 0;
                                            }
                                            return next++;
                                        }) &
            tbb::make_filter<int64_t, std::pair<int64_t, std::string>>(
                tbb::filter_mode::parallel,
                [&](int64_t f) -> std::pair<int64_t, std::string> {
                    try {
                        ledger.markStarted(f);
                        std::string line = bakeAndWrite(rc, instances, opt, frameTime(anim, f), f, anim.fps,
                                                        variationPath(rc.job.output, int(f)), false);
                        ledger.markWritten(f);
                        return std::make_pair(f, std::move(line));
                    } catch (...) {
                        std::lock_guard<std::mutex> lock(failureMutex);
                        if (!failure) failure = std::current_exception();
                        failed = true;
                        return std::make_pair(int64_t(-1), std::string());
                    }
                }) &
            tbb::make_filter<std::pair<int64_t, std::string>, void>(
                tbb::filter_mode::serial_in_order, [&](const std::pair<int64_t, std::string>& done) {
                    if (done.first < 0) return;
                    if (progress) progress->advance();
                    else summary("cloudbake", rc.job.quiet, done.second);
                }));
    if (failure) {
        try {
            std::rethrow_exception(failure);
        } catch (const Error& e) {
            throw Error(e.code(), std::string(e.what()) + " (" + ledger.status() + ")");
        }
    }
    if (progress) progress->finish();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (progress)
        summary("cloudbake", rc.job.quiet,
                "wrote frames " + std::to_string(range.first) + "-" + std::to_string(range.last) + " (" +
                    variationPath(rc.job.output, int(range.first)) + " ...): " + std::to_string(range.count()) +
                    " frames, " + formatSeconds(seconds));
}

} // namespace

int runBakeJob(const BakeJob& job)
{
    PhaseClock clock;
    clock.mark("start-up (to main)");
    // Threads: --threads N caps TBB's pool for the whole run (0 keeps TBB's default).
    std::unique_ptr<tbb::global_control> threads;
    if (job.threads > 0)
        threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(job.threads));

    // CLOUDBAKE_SIMD=scalar|best|<Highway target name> picks the noise code (the bytes are the
    // same for every choice; for benchmarks and bisecting).
    if (const char* simd = std::getenv("CLOUDBAKE_SIMD")) {
        if (!setSimdTargetByName(simd)) {
            std::string names = "scalar, best";
            for (const SimdTarget& t : availableSimdTargets()) names += ", " + t.name;
            throwUsage(std::string("CLOUDBAKE_SIMD=") + simd + ": unknown noise target, expected one of " + names);
        }
    }
    // The flag's own form first (exit 2), before the input is read.
    if (job.lod < 1 || job.lod > kMaxLodLevels)
        throwUsage("--lod " + std::to_string(job.lod) + ": expected 1 to " + std::to_string(kMaxLodLevels) +
                   " levels (1: the grid alone; level " + std::to_string(kMaxLodLevels - 1) + " already has " +
                   std::to_string(1 << (kMaxLodLevels - 1)) + " times the voxel size)");
    if (!job.frames.empty()) {
        parseFrameRange(job.frames);
        if (job.variations > 0)
            throwUsage("--frames with --variations: both number the output files (OUT_0001.vdb ...); bake the frames of "
                       "each variation in its own run with --seed N --frames A-B and its own -o");
    }

    // --tile I/N: checked before anything is read (exit 2).
    std::optional<TileSpec> tile;
    if (job.tile) {
        tile = parseTileSpec(*job.tile);
        if (job.variations > 0)
            throwUsage("--tile " + *job.tile + " with --variations: a tile is one part of one bake; bake the tiles of each seed separately (--seed N)");
        if (!job.frames.empty())
            throwUsage("--tile " + *job.tile + " with --frames: tiles are parts of one still grid; a sequence's frames are already baked one by one");
        if (!job.output.empty() && outputFormatFor(job.output) != OutputFormat::Vdb)
            throwUsage("--tile " + *job.tile + " -o " + job.output + ": tiles are written as .vdb (cloudbake merge reads them)");
    }

    const BakeInput input = loadInput(job.input);
    clock.mark("parse");
    if (job.printInput) {
        std::fputs((input.kind == InputKind::Template ? format::toJson(input.tmpl) : format::toJson(input.scene)).c_str(), stdout);
        if (job.output.empty() && !job.printInstances) return 0;
    }
    if (job.printInstances) {
        InstanceOptions io;
        io.seed = job.seed;
        io.voxelSize = resolveVoxelSize(input, job.voxelSize, nullptr);
        std::fputs(instancesJson(input, instantiate(input, io), variationSeedOf(input, io)).c_str(), stdout);
        if (job.output.empty()) return 0;
    }
    const std::optional<FrameRange> frames = framesToBake(input, job.frames);
    if (frames && tile)
        throwUsage("--tile " + *job.tile + ": " + input.path + " is animated (animation.frames); tiles are parts of one still grid");
    if (frames && job.variations > 0)
        throwUsage("--variations with an animated " + std::string(input.kindName()) +
                   ": both number the output files (OUT_0001.vdb ...); bake each variation's frames in its own run "
                   "with --seed N and its own -o");

    // Output paths: check every one before the bake starts (missing folder, output = input:
    // exit 5), then the format (exit 2).
    std::vector<std::string> outputs;
    if (frames) {
        for (int64_t f = frames->first; f <= frames->last; ++f) checkOutputPath(variationPath(job.output, int(f)), input.files);
    } else if (job.variations > 0)
        for (int i = 1; i <= job.variations; ++i) outputs.push_back(variationPath(job.output, i));
    else
        outputs.push_back(job.output);
    for (const auto& o : outputs) checkOutputPath(o, input.files);
    const OutputFormat format = outputFormatFor(job.output);

    RunContext rc{job, input, clock, 0.0, {}, {}, 0, format};
    rc.tile = tile;
    rc.voxelSize = resolveVoxelSize(input, job.voxelSize, &rc.voxelRef);
    rc.maxVoxels = job.maxVoxels ? job.maxVoxels : defaultMaxVoxels();
    if (input.kind == InputKind::Template) rc.densityRef = input.tmpl.voxelSizeRef, rc.densityRef.pointer = "/density_scale";
    else rc.densityRef.file = input.path, rc.densityRef.pointer = "/clouds";

    if (frames) {
        bakeSequence(rc, *frames);
        clock.mark("free grid, summary");
        return 0;
    }

    // A template's variation i uses seed base + i − 1 (base: --seed, variation.seed, else 1).
    int64_t base = -1;
    if (job.seed) base = *job.seed;
    else if (input.kind == InputKind::Template && input.tmpl.variation.present) base = input.tmpl.variation.seed;
    else if (job.variations > 0) base = input.kind == InputKind::Template ? 1 : 0;

    for (size_t v = 0; v < outputs.size(); ++v) {
        InstanceOptions opt;
        if (base >= 0) opt.seed = base + int64_t(v);
        opt.voxelSize = rc.voxelSize;
        std::string weather;
        opt.weatherSummary = &weather;
        const std::vector<Instance> instances = instantiate(input, opt);
        if (!weather.empty()) summary("cloudbake", job.quiet, weather);
        summary("cloudbake", job.quiet, bakeAndWrite(rc, instances, opt, FrameTime{}, -1, 0.0, outputs[v], true));
    }
    clock.mark("free grid, summary");
    return 0;
}

} // namespace cloudbake::bake
