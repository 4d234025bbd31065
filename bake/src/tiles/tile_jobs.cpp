// `cloudbake plan` and `cloudbake merge` (see job.h): a bake cut into tiles for a cluster.
#include "cloudbake/bake/job.h"

#include "cloudbake/atomic_output.h"
#include "model/animation.h"
#include "cloudbake/bake/instance.h"
#include "tiles/merge.h"
#include "tiles/tiles.h"
#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/error.h"
#include "cloudbake/progress.h"
#include "cloudbake/strings.h"
#include "cloudbake/system.h"

#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdlib>
#include <cmath>
#include <cstdio>
#include <string>

#include <sys/stat.h>
#include <unistd.h>

namespace cloudbake::bake {
namespace {

// Start-up and file handling of one task beyond its CPU time (process start, parse, rename).
constexpr double kTaskOverheadSeconds = 0.1;

std::string fixed(double v, int digits)
{
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", digits, v);
    return buf;
}

std::string pad(std::string s, size_t width, bool right = true)
{
    if (s.size() >= width) return s;
    return right ? std::string(width - s.size(), ' ') + s : s + std::string(width - s.size(), ' ');
}

// Single-quoted for the shell.
std::string shellQuote(const std::string& s)
{
    std::string out = "'";
    for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return out + "'";
}

std::string absolutePath(const std::string& path)
{
    if (!path.empty() && path[0] == '/') return path;
    char buf[PATH_MAX];
    if (!::getcwd(buf, sizeof buf)) throwOutput("cannot resolve " + path + ": the working directory is unreadable");
    return std::string(buf) + "/" + path;
}

// The cloudbake a Slurm script runs by default: this one.
std::string selfExecutable()
{
    const std::string self = executablePath();
    return self.empty() ? "cloudbake" : self;
}

bool fileExists(const std::string& path)
{
    struct stat st;
    return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

// Slurm's --time: D-HH:MM:SS.
std::string slurmTime(double seconds)
{
    const long long s = (long long)std::ceil(seconds);
    char buf[48];
    std::snprintf(buf, sizeof buf, "%lld-%02lld:%02lld:%02lld", s / 86400, s / 3600 % 24, s / 60 % 60, s % 60);
    return buf;
}

// "1-8", "3,5,7" (compressed runs: "1-3,7").
std::string arraySpec(const std::vector<int>& ids)
{
    std::string s;
    for (size_t i = 0; i < ids.size();) {
        size_t j = i;
        while (j + 1 < ids.size() && ids[j + 1] == ids[j] + 1) ++j;
        s += (s.empty() ? "" : ",") + std::to_string(ids[i]) + (j > i ? "-" + std::to_string(ids[j]) : "");
        i = j + 1;
    }
    return s;
}

} // namespace

std::string tilePath(const std::string& output, int index, int count)
{
    const int digits = std::max(4, int(std::to_string(count).size()));
    char num[32];
    std::snprintf(num, sizeof num, "_tile_%0*d", digits, index);
    const auto slash = output.find_last_of('/');
    const auto dot = output.find_last_of('.');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return output + num;
    return output.substr(0, dot) + num + output.substr(dot);
}

int runPlanJob(const PlanJob& job)
{
    if (job.tileSize < 0 || !std::isfinite(job.tileSize))
        throwUsage("--tile-size " + formatNumber(job.tileSize) + ": expected a tile width in metres > 0");
    if (job.tileSize > 0 && job.tiles) throwUsage("--tiles and --tile-size: give one of them");
    if (!(job.tileSize > 0) && !job.tiles) throwUsage("plan: give --tiles N or --tile-size METRES");
    int count = job.tiles.value_or(1);  // with --tile-size: set once the scene is read
    if (count < 1 || count > kMaxTiles)
        throwUsage("--tiles " + std::to_string(count) + ": expected 1 to " + std::to_string(kMaxTiles) + " tiles");
    if (job.lod < 1 || job.lod > kMaxLodLevels)
        throwUsage("--lod " + std::to_string(job.lod) + ": expected 1 to " + std::to_string(kMaxLodLevels) + " levels");
    if (job.throttle < 0) throwUsage("--throttle " + std::to_string(job.throttle) + ": expected at least 1 task at once");
    if (job.cpusPerTask < 1 || job.cpusPerTask > 1024)
        throwUsage("--cpus-per-task " + std::to_string(job.cpusPerTask) + ": expected 1 to 1024");
    if (!job.sbatch.empty() && job.output.empty())
        throwUsage("--sbatch " + job.sbatch + ": give -o OUT.vdb too (the merged grid; tile I is written as OUT_tile_000I.vdb)");
    if (job.missing && job.sbatch.empty()) throwUsage("--missing: only with --sbatch FILE (the script's array holds the missing tiles)");
    if (!job.output.empty() && outputFormatFor(job.output) != OutputFormat::Vdb)
        throwUsage("-o " + job.output + ": tiles and the merged grid are .vdb files");

    const BakeInput input = loadInput(job.input);
    if (framesToBake(input, ""))
        throwUsage("plan: " + input.path + " is animated (animation.frames); tiles are parts of one still grid");
    if (!job.output.empty()) checkOutputPath(tilePath(job.output, 1, count), input.files);
    if (!job.sbatch.empty()) checkOutputPath(job.sbatch, input.files);
    SourceRef voxelRef;
    const double voxelSize = resolveVoxelSize(input, job.voxelSize, &voxelRef);
    InstanceOptions opt;
    if (job.seed) opt.seed = *job.seed;
    else if (input.kind == InputKind::Template && input.tmpl.variation.present) opt.seed = input.tmpl.variation.seed;
    opt.voxelSize = voxelSize;
    const std::vector<Instance> instances = instantiate(input, opt);
    const DensityField field = buildDensityField(instances, voxelSize);
    const TileCost whole = estimateTileCost(field, voxelSize, nullptr, job.half);
    checkBakeIndexRange(whole.estimate, voxelSize, voxelRef);
    // --tile-size: as many tiles as make them about that wide in x and z (the layout then
    // balances them, so the tiles' own widths vary about it).
    std::string sizeNote;
    if (job.tileSize > 0) {
        const double spanX = double(whole.estimate.indexMax[0] - whole.estimate.indexMin[0] + 1) * voxelSize;
        const double spanZ = double(whole.estimate.indexMax[2] - whole.estimate.indexMin[2] + 1) * voxelSize;
        const double nx = std::max(1.0, std::ceil(spanX / job.tileSize)), nz = std::max(1.0, std::ceil(spanZ / job.tileSize));
        if (nx * nz > kMaxTiles)
            throwUsage("--tile-size " + formatNumber(job.tileSize) + ": the scene is " + formatNumber(spanX) + " x " + formatNumber(spanZ) +
                       " m across, which makes " + formatNumber(nx * nz) + " tiles, more than " + std::to_string(kMaxTiles));
        count = int(nx * nz);
        sizeNote = "--tile-size " + formatNumber(job.tileSize) + " m over " + formatNumber(spanX) + " x " + formatNumber(spanZ) +
                   " m: " + std::to_string(count) + " tiles (bake them with --tile I/" + std::to_string(count) + ")\n";
    }
    const TileLayout layout = layoutTiles(field, voxelSize, count, "--tiles");

    // The table: one row per tile, then the totals and the single bake.
    const int C = job.cpusPerTask;
    std::vector<TileCost> costs;
    double sumVoxels = 0, sumCpu = 0, sumWall = 0, sumFile = 0, maxMem = 0, maxWall = 0;
    for (int i = 1; i <= count; ++i) {
        const TileBox box = layout.box(i);
        costs.push_back(estimateTileCost(field, voxelSize, &box, job.half));
        const TileCost& c = costs.back();
        const double wall = c.cpuSeconds / C + kTaskOverheadSeconds;
        sumVoxels += c.estimate.activeVoxels, sumCpu += c.cpuSeconds, sumWall += wall, sumFile += c.fileBytes;
        maxMem = std::max(maxMem, c.memoryBytes), maxWall = std::max(maxWall, wall);
    }
    std::string out;
    const double blockMetres = double(layout.block) * voxelSize;
    out += "cloudbake plan: " + job.input + " (" + input.kindName() + " '" + input.name() + "'), " +
           std::to_string(instances.size()) + " cloud" + (instances.size() == 1 ? "" : "s") + ", " +
           std::to_string(field.ellipsoids().size()) + " ellipsoids, voxel " + formatNumber(voxelSize) + " m" +
           (job.half ? ", half" : "") + "\n";
    out += sizeNote;
    out += std::to_string(count) + " tile" + (count == 1 ? "" : "s") + ": " + std::to_string(layout.nx) + " x " +
           std::to_string(layout.nz) + " in x and z, cut at blocks of " + std::to_string(layout.block) + " voxels (" +
           formatNumber(blockMetres) + " m), every y; times at --cpus-per-task " + std::to_string(C) + "\n\n";
    const size_t W = 36;
    out += pad("tile", 6) + "  " + pad("x/z range (m)", W, false) + pad("est. voxels", 12) + pad("leaves", 10) +
           pad("memory", 11) + pad("CPU", 10) + pad("wall", 10) + pad("file", 11) + "\n";
    for (int i = 1; i <= count; ++i) {
        const TileCost& c = costs[size_t(i - 1)];
        out += pad(std::to_string(i), 6) + "  " + pad(layout.describe(i, voxelSize), W, false) +
               pad(formatCount(c.estimate.activeVoxels), 12) + pad(formatCount(c.estimate.candidateVoxels / 512.0), 10) +
               pad(formatBytes(c.memoryBytes), 11) + pad(formatSeconds(c.cpuSeconds), 10) +
               pad(formatSeconds(c.cpuSeconds / C + kTaskOverheadSeconds), 10) + pad(formatBytes(c.fileBytes), 11) + "\n";
    }
    out += pad("all", 6) + "  " + pad("", W, false) + pad(formatCount(sumVoxels), 12) + pad("", 10) +
           pad("max " + formatBytes(maxMem), 11) + pad(formatSeconds(sumCpu), 10) + pad(formatSeconds(sumWall), 10) +
           pad(formatBytes(sumFile), 11) + "\n";
    out += pad("whole", 6) + "  " + pad("one machine, no tiles", W, false) + pad(formatCount(whole.estimate.activeVoxels), 12) +
           pad(formatCount(whole.estimate.candidateVoxels / 512.0), 10) + pad(formatBytes(whole.memoryBytes), 11) +
           pad(formatSeconds(whole.cpuSeconds), 10) + pad(formatSeconds(whole.cpuSeconds / C + kTaskOverheadSeconds), 10) +
           pad(formatBytes(whole.fileBytes), 11) + "\n\n";

    // The cluster: tasks per node by cores and memory, node-hours, I/O.
    const double nodeMem = job.nodeMemory > 0 ? job.nodeMemory : double(physicalMemoryBytes());
    const int nodeCpus = job.nodeCpus > 0 ? job.nodeCpus : int(std::max(1L, ::sysconf(_SC_NPROCESSORS_ONLN)));
    const int byCpu = std::max(1, nodeCpus / C);
    const int byMem = int(std::max(0.0, std::floor(nodeMem / std::max(maxMem, 1.0))));
    const int perNode = std::max(0, std::min(byCpu, byMem));
    out += "per task: at most " + formatBytes(maxMem) + " and " + formatSeconds(maxWall) + " on " + std::to_string(C) + (C == 1 ? " core\n" : " cores\n");
    out += "node (" + std::to_string(nodeCpus) + " cores, " + formatBytes(nodeMem) + "): " +
           (perNode ? std::to_string(perNode) + " tasks at once (" + (byCpu <= byMem ? "by cores" : "by memory") + ")"
                    : std::string("NO task fits (the largest tile needs more memory than a node has: use more tiles)")) + "\n";
    if (perNode) {
        const double nodeHours = sumWall / perNode / 3600.0;
        out += "node-hours: " + fixed(nodeHours, nodeHours < 10 ? 3 : 1) + " (the tiles' wall times over " +
               std::to_string(perNode) + " tasks per node); core-hours: " + fixed(sumCpu / 3600.0, sumCpu < 36000 ? 3 : 1) + "\n";
    }
    out += "I/O: the tasks write " + formatBytes(sumFile) + "; a merge reads them and writes about " + formatBytes(whole.fileBytes) +
           ", holding the whole grid in memory (about " + formatBytes(whole.memoryBytes) + ")\n";

    // The Slurm array script.
    if (!job.sbatch.empty()) {
        std::vector<int> ids;
        for (int i = 1; i <= count; ++i)
            if (!job.missing || !fileExists(tilePath(job.output, i, count))) ids.push_back(i);
        const std::string exe = job.cloudbakePath.empty() ? selfExecutable() : job.cloudbakePath;
        const std::string outAbs = absolutePath(job.output);
        const std::string pattern = tilePath(outAbs, 0, count);  // the index's digits are replaced below
        const int digits = std::max(4, int(std::to_string(count).size()));
        const auto at = pattern.rfind("_tile_") + 6;
        std::string printfPattern;  // for printf: % doubled, then the index
        for (char c : pattern.substr(0, at)) printfPattern += c == '%' ? std::string("%%") : std::string(1, c);
        printfPattern += "%0" + std::to_string(digits) + "d";
        for (char c : pattern.substr(at + size_t(digits))) printfPattern += c == '%' ? std::string("%%") : std::string(1, c);
        std::string logPattern = outAbs.substr(0, outAbs.find_last_of('.')) + "_tile_%" + std::to_string(digits) + "a.log";
        std::string flags;
        if (job.seed) flags += " --seed " + std::to_string(*job.seed);
        if (job.voxelSize) flags += " --voxel-size " + formatNumber(*job.voxelSize);
        if (job.half) flags += " --half";
        if (job.lod > 1) flags += " --lod " + std::to_string(job.lod);
        std::string stem = input.name();
        for (char& c : stem)
            if (!std::isalnum((unsigned char)c) && c != '-' && c != '_') c = '_';
        const double memRequest = std::max(256.0, std::ceil(maxMem * 1.25 / 1048576.0));
        const double timeRequest = maxWall * 3.0 + 300.0;
        std::string s;
        s += "#!/bin/bash\n";
        s += "# The " + std::to_string(count) + " tiles of " + input.kindName() + " '" + input.name() + "' (" + job.input +
             ") as a Slurm array job, one task per tile.\n";
        s += "# Written by: cloudbake plan " + job.input + " --tiles " + std::to_string(count) + " -o " + job.output +
             " --sbatch " + job.sbatch + flags + (job.missing ? " --missing" : "") + "\n";
        s += "# Memory and time: the largest tile's estimate (" + formatBytes(maxMem) + ", " + formatSeconds(maxWall) +
             ") with margins (x1.25; x3 + 5 min).\n";
        s += "# Submit: sbatch --wait " + job.sbatch + "\n";
        std::string tileGlob = tilePath(job.output, 0, count);
        tileGlob.replace(tileGlob.rfind("_tile_") + 6, size_t(digits), "*");
        s += "# Then:   cloudbake merge " + tileGlob + " -o " + job.output + "\n";
        s += "# A failed or cancelled task leaves no tile file; rerun only those: sbatch --array=I,J,... " + job.sbatch +
             " (cloudbake merge names them), or cloudbake plan ... --missing.\n";
        s += "#SBATCH --job-name=cloudbake-" + stem + "\n";
        s += "#SBATCH --array=" + (ids.empty() ? std::string("0") : arraySpec(ids)) + (job.throttle > 0 ? "%" + std::to_string(job.throttle) : "") + "\n";
        s += "#SBATCH --ntasks=1\n";
        s += "#SBATCH --cpus-per-task=" + std::to_string(C) + "\n";
        s += "#SBATCH --mem=" + fixed(memRequest, 0) + "M\n";
        s += "#SBATCH --time=" + slurmTime(timeRequest) + "\n";
        s += "#SBATCH --output=" + logPattern + "\n";
        s += "set -euo pipefail\n";
        s += "i=${SLURM_ARRAY_TASK_ID:?run this script with sbatch: it is an array job}\n";
        s += "exec " + shellQuote(exe) + " " + shellQuote(absolutePath(job.input)) + " --tile \"$i/" + std::to_string(count) +
             "\" -o \"$(printf " + shellQuote(printfPattern) + " \"$i\")\" --threads \"${SLURM_CPUS_PER_TASK:-" +
             std::to_string(C) + "}\"" + flags + "\n";
        if (ids.empty()) out += "every tile file exists: nothing for the script to bake (it was not written)\n";
        else {
            writeFileAtomic(job.sbatch, s, input.files);
            ::chmod(job.sbatch.c_str(), 0755);
            out += "wrote " + job.sbatch + ": array " + arraySpec(ids) + (job.throttle > 0 ? "%" + std::to_string(job.throttle) : "") +
                   ", --mem " + fixed(memRequest, 0) + "M, --time " + slurmTime(timeRequest) + "; submit with sbatch " + job.sbatch + "\n";
        }
    }
    std::fputs(out.c_str(), stdout);
    return 0;
}

int runMergeJob(const MergeJob& job)
{
    const auto t0 = std::chrono::steady_clock::now();
    if (job.output.empty()) throwUsage("merge: give -o OUT.vdb (the merged grid)");
    if (outputFormatFor(job.output) != OutputFormat::Vdb) throwUsage("-o " + job.output + ": the merged grid is a .vdb file");
    checkOutputPath(job.output, job.tiles);
    const MergedTiles merged = mergeTiles(job.tiles);
    const size_t bytes = writeGrid(merged.grid, merged.meta, job.output, merged.half, job.tiles);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    summary("cloudbake", job.quiet,
            "merged " + std::to_string(merged.tileCount) + " tiles into " + job.output + ": " +
                formatCount(double(merged.grid.activeVoxels)) + " active voxels, " + formatBytes(double(bytes)) + ", " +
                formatSeconds(seconds));
    return 0;
}

} // namespace cloudbake::bake
