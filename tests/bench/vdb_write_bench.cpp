// bench_vdb_write — the .vdb write of a baked grid, cloudbake's writer (output/vdb_writer.h:
// each leaf compressed once, in parallel) against OpenVDB's io::Stream, in one process on one
// grid: the measurement that picks the writer.
//
// usage: bench_vdb_write IN.json [--threads N] [--repeat R] [--dir D]
// Bakes IN.json once, then alternates the two writers R times: into memory (serializeGrid
// against serializeGridWithOpenVdb) and to D/bench.vdb (temporary file, fsync, rename: writeGrid
// against io::Stream's bytes written by writeFileAtomic). Prints key=value medians (wall and
// process CPU milliseconds, minor page faults). Not run by ctest.
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/instance.h"
#include "cloudbake/bake/vdb_io.h"
#include "output/vdb_writer.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"

#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <sys/resource.h>
#include <functional>
#include <memory>
#include <string>
#include <vector>

using namespace cloudbake;
using namespace cloudbake::bake;

namespace {

double cpuNow()
{
    timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

double median(std::vector<double> v)
{
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

long minorFaults()
{
    rusage u;
    getrusage(RUSAGE_SELF, &u);
    return u.ru_minflt;
}

struct Times {
    std::vector<double> wall, cpu, faults;
    void run(const std::function<void()>& f)
    {
        const auto t0 = std::chrono::steady_clock::now();
        const double c0 = cpuNow();
        const long f0 = minorFaults();
        f();
        wall.push_back(1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        cpu.push_back(1e3 * (cpuNow() - c0));
        faults.push_back(double(minorFaults() - f0));
    }
    void print(const char* name) const
    {
        std::printf("%s_ms=%.2f %s_cpu_ms=%.2f %s_minor_faults=%.0f\n", name, median(wall), name, median(cpu), name, median(faults));
    }
};

} // namespace

int main(int argc, char** argv)
{
    return cloudbake::runMain("bench_vdb_write", [&]() -> int {
        if (argc < 2) cloudbake::throwUsage("usage: bench_vdb_write IN.json [--threads N] [--repeat R] [--dir D]");
        int threads = 0, repeat = 7;
        std::string dir = "/tmp";
        for (int i = 2; i + 1 < argc; i += 2) {
            if (!std::strcmp(argv[i], "--threads")) threads = std::atoi(argv[i + 1]);
            else if (!std::strcmp(argv[i], "--repeat")) repeat = std::max(1, std::atoi(argv[i + 1]));
            else if (!std::strcmp(argv[i], "--dir")) dir = argv[i + 1];
            else cloudbake::throwUsage(std::string("unknown flag ") + argv[i]);
        }
        std::unique_ptr<tbb::global_control> limit;
        if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(threads));
        const BakeInput in = loadInput(argv[1]);
        SourceRef ref;
        const double vs = resolveVoxelSize(in, std::nullopt, &ref);
        InstanceOptions opt;
        const int64_t seed = variationSeedOf(in, opt);
        if (seed >= 0) opt.seed = seed;
        const BakedGrid g = bakeGrid(buildDensityField(instantiate(in, opt), vs), vs, nullptr, ref);
        GridMetadata meta;
        meta.name = "bench";
        meta.source = "{}";
        meta.sourceKind = "template";
        meta.voxelSize = vs;

        const std::string path = dir + "/bench.vdb";
        Times openvdbMem, oursMem, openvdbFile, oursFile;
        size_t bytes = 0;
        for (int r = 0; r < repeat; ++r) {
            std::string a, b;
            openvdbMem.run([&] { a = serializeGridWithOpenVdb(g, meta, false); });
            oursMem.run([&] { b = serializeGrid(g, meta, OutputFormat::Vdb, false); });
            if (a != b) {
                std::fprintf(stderr, "bench_vdb_write: the writers disagree\n");
                return 1;
            }
            bytes = a.size();
            openvdbFile.run([&] { writeFileAtomic(path, serializeGridWithOpenVdb(g, meta, false), {}); });
            oursFile.run([&] { writeGrid(g, meta, path, false, {}); });
        }
        std::remove(path.c_str());
        std::printf("leaves=%zu active_voxels=%llu bytes=%zu\n", size_t(g.leafCount), (unsigned long long)g.activeVoxels, bytes);
        openvdbMem.print("openvdb_memory");
        oursMem.print("ours_memory");
        openvdbFile.print("openvdb_file");
        oursFile.print("ours_file");
        return 0;
    });
}
