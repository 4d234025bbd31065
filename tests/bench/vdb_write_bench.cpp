// bench_vdb_write — the .vdb write of a baked grid, cloudbake's writer (vdb_writer.h) against
// OpenVDB's io::Stream (CLOUDBAKE_VDB_WRITER=openvdb) and the lean writer of the same leaves
// as a LeafGrid (leaf_vdb.h, no OpenVDB), in one process on one grid.
//
// usage: bench_vdb_write IN.json [--threads N] [--repeat R] [--dir D]
// Bakes IN.json once, then alternates the three writers R times: serializeGrid (serializeLeafGrid)
// into memory and writeGrid (writeLeafGrid) to D/bench.vdb (temporary file, fsync, rename). Prints key=value medians (wall and
// process CPU milliseconds). Not run by ctest.
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/instance.h"
#include "cloudbake/bake/leaf_grid.h"
#include "cloudbake/bake/leaf_vdb.h"
#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/error.h"

#include <openvdb/openvdb.h>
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

// The baked grid's leaves as a LeafGrid (sorted into tree order).
std::unique_ptr<LeafGrid> leafGridOf(const BakedGrid& g)
{
    const auto grid = std::static_pointer_cast<openvdb::FloatGrid>(g.grid);
    auto out = std::make_unique<LeafGrid>(grid->tree().leafCount(), g.voxelSize);
    for (auto it = grid->tree().cbeginLeaf(); it; ++it) {
        LeafData& d = out->add();
        for (int w = 0; w < 8; ++w) d.mask[w] = it->getValueMask().template getWord<uint64_t>(openvdb::Index(w));
        std::memcpy(d.values, it->buffer().data(), sizeof d.values);
        for (int k = 0; k < 3; ++k) d.origin[k] = it->origin()[k];
    }
    out->sortTreeOrder();
    return out;
}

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
        const std::unique_ptr<LeafGrid> leaves = leafGridOf(g);
        Times openvdbMem, oursMem, openvdbFile, oursFile, leanMem, leanFile;
        size_t bytes = 0;
        for (int r = 0; r < repeat; ++r) {
            std::string a, b, c;
            openvdbMem.run([&] { a = serializeGridWithOpenVdb(g, meta, false); });
            oursMem.run([&] { b = serializeGrid(g, meta, OutputFormat::Vdb, false); });
            leanMem.run([&] { c = serializeLeafGrid(*leaves, meta, false); });
            if (a != b || b != c) {
                std::fprintf(stderr, "bench_vdb_write: the writers disagree\n");
                return 1;
            }
            bytes = a.size();
            setenv("CLOUDBAKE_VDB_WRITER", "openvdb", 1);
            openvdbFile.run([&] { writeGrid(g, meta, path, false, {}); });
            unsetenv("CLOUDBAKE_VDB_WRITER");
            oursFile.run([&] { writeGrid(g, meta, path, false, {}); });
            leanFile.run([&] { writeLeafGrid(*leaves, meta, path, false, {}); });
        }
        std::remove(path.c_str());
        std::printf("leaves=%zu active_voxels=%llu bytes=%zu\n", size_t(g.leafCount), (unsigned long long)g.activeVoxels, bytes);
        openvdbMem.print("openvdb_memory");
        oursMem.print("ours_memory");
        openvdbFile.print("openvdb_file");
        oursFile.print("ours_file");
        leanMem.print("lean_memory");
        leanFile.print("lean_file");
        return 0;
    });
}
