// bench_bake_dense — the dense peer of the sparse bake (tests/bench/bake).
//
// Evaluates the same density ρ(p) (eq. 2.47–2.49, the same DensityField the baker uses) at
// every voxel of the field's index bounding box into a dense float array, in parallel with
// TBB over z-slabs: what Blender's Volume Cube node or Ebert's method does. Also times the
// sparse bake in-process (bakeGrid alone, no file), so the script can separate the process.
//
// usage: bench_bake_dense IN.json [--voxel-size S] [--threads N] [--repeat R]
// prints: key=value lines (bbox, voxels, dense_s, sparse_s: medians of R runs)
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/scene.h"
#include "cloudbake/error.h"

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

using namespace cloudbake::bake;

namespace {

double seconds(std::chrono::steady_clock::time_point t0)
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double median(std::vector<double> v)
{
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

} // namespace

int main(int argc, char** argv)
{
    return cloudbake::runMain("bench_bake_dense", [&]() -> int {
        if (argc < 2) cloudbake::throwUsage("usage: bench_bake_dense IN.json [--voxel-size S] [--threads N] [--repeat R]");
        std::optional<double> voxelFlag;
        int threads = 0, repeat = 5;
        for (int i = 2; i + 1 < argc; i += 2) {
            if (!std::strcmp(argv[i], "--voxel-size")) voxelFlag = std::atof(argv[i + 1]);
            else if (!std::strcmp(argv[i], "--threads")) threads = std::atoi(argv[i + 1]);
            else if (!std::strcmp(argv[i], "--repeat")) repeat = std::max(1, std::atoi(argv[i + 1]));
            else cloudbake::throwUsage(std::string("unknown flag ") + argv[i]);
        }
        std::unique_ptr<tbb::global_control> limit;
        if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, size_t(threads));

        const BakeInput in = loadInput(argv[1]);
        SourceRef ref;
        const double vs = resolveVoxelSize(in, voxelFlag, &ref);
        InstanceOptions opt;
        const int64_t seed = variationSeedOf(in, opt);
        if (seed >= 0) opt.seed = seed;
        const DensityField field = buildDensityField(instantiate(in, opt), vs);
        const BakeEstimate e = estimateBake(field, vs);
        checkBakeLimits(e, vs, uint64_t(1) << 31, ref);
        const int64_t nx = e.indexMax[0] - e.indexMin[0] + 1, ny = e.indexMax[1] - e.indexMin[1] + 1,
                      nz = e.indexMax[2] - e.indexMin[2] + 1;
        std::vector<float> dense(size_t(nx * ny * nz));

        std::vector<double> denseTimes, sparseTimes;
        uint64_t positive = 0, active = 0;
        for (int r = 0; r < repeat; ++r) {
            // Dense: every voxel of the bounding box, x fastest.
            auto t0 = std::chrono::steady_clock::now();
            tbb::parallel_for(tbb::blocked_range<int64_t>(0, nz), [&](const tbb::blocked_range<int64_t>& zs) {
                for (int64_t z = zs.begin(); z != zs.end(); ++z)
                    for (int64_t y = 0; y < ny; ++y)
                        for (int64_t x = 0; x < nx; ++x) {
                            const Vec3 p = {double(x + e.indexMin[0]) * vs, double(y + e.indexMin[1]) * vs,
                                            double(z + e.indexMin[2]) * vs};
                            dense[size_t((z * ny + y) * nx + x)] = field.density(p);
                        }
            });
            denseTimes.push_back(seconds(t0));

            t0 = std::chrono::steady_clock::now();
            const BakedGrid g = bakeGrid(field, vs, nullptr, ref);
            sparseTimes.push_back(seconds(t0));
            active = g.activeVoxels;
        }
        for (float v : dense) positive += v > 0.0f;
        // Same density, same voxels: the dense array's positive count is the grid's active count.
        std::printf("bbox=%lldx%lldx%lld\nbbox_voxels=%lld\nactive_voxels=%llu\ndense_positive=%llu\n", (long long)nx,
                    (long long)ny, (long long)nz, (long long)(nx * ny * nz), (unsigned long long)active,
                    (unsigned long long)positive);
        std::printf("voxel_size=%g\ndense_s=%.4f\nsparse_s=%.4f\n", vs, median(denseTimes), median(sparseTimes));
        return positive == active ? 0 : 1;
    });
}
