// bench_bake_dense — the dense peers of the sparse bake (tests/bench/bake).
//
// Both fill a dense float array over the field's whole index bounding box, in parallel with
// TBB over z-slabs, with exactly the values the sparse bake stores:
//  - "volume cube" (dense_s): what Blender's Volume Cube node or Ebert's method does — the noise
//    field is evaluated at every voxel of the box (Turbulence with all its octaves, no early
//    exit; the same SIMD batch as the bake, one x row per call), then the ellipsoid masks and
//    thresholds of eq. 2.47–2.49 are applied. Needs a world-space template (one noise field
//    for the whole box, as a Volume Cube has).
//  - "per-voxel cull" (cull_s): DensityField::density() at every voxel, i.e. the thesis's
//    containment test and early-exit Turbulence per voxel, without the leaf structure.
// Also times the sparse bake in-process (bakeGrid alone, no file), with the best SIMD target
// (sparse_s) and with the scalar path (sparse_scalar_s), and counts its Turbulence evaluations
// (noise_points) for the cost per evaluated voxel.
//
// usage: bench_bake_dense IN.json [--voxel-size S] [--threads N] [--repeat R]
// prints: key=value lines (bbox, voxels, dense_s, sparse_s: medians of R runs)
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/instance.h"
#include "cloudbake/error.h"

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <vector>

using namespace cloudbake;
using namespace cloudbake::bake;

namespace {

double seconds(std::chrono::steady_clock::time_point t0)
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// CPU seconds of the whole process (all threads): on a shared machine the cost per voxel is
// CPU time, as Google Benchmark reports it, not wall time times threads.
double cpuSeconds()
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

        // The Volume Cube peer needs one noise field: world space, one permutation, one octave count.
        const auto& es = field.ellipsoids();
        bool oneField = true;
        for (const auto& el : es)
            oneField = oneField && el.space == NoiseSpace::World && el.noiseIndex == es[0].noiseIndex &&
                       el.octaves == es[0].octaves && el.invFeature == es[0].invFeature;
        // Turbulence of one x row at every voxel (t = -1: no early exit), SIMD as in the bake.
        auto volumeCubeRow = [&](int64_t y, int64_t z, float* T) {
            const FieldEllipsoid& e0 = es[0];
            const size_t row = size_t(nx);
            std::vector<double> qx(row), qy(row), qz(row);
            std::vector<float> t(row, -1.0f);
            for (int64_t x = 0; x < nx; ++x) {
                qx[size_t(x)] = double(x + e.indexMin[0]) * vs * e0.invFeature;
                qy[size_t(x)] = double(y + e.indexMin[1]) * vs * e0.invFeature;
                qz[size_t(x)] = double(z + e.indexMin[2]) * vs * e0.invFeature;
            }
            thresholdedTurbulenceBatch(field.noises()[e0.noiseIndex], qx.data(), qy.data(), qz.data(), t.data(),
                                       e0.octaves, size_t(nx), T);
        };
        auto volumeCube = [&](const Vec3& p, float T) {
            float rho = 0.0f;
            for (const FieldEllipsoid& e : es) {  // eq. 2.47-2.49 masks, in ellipsoid order
                const Vec3 P = e.normalized(p);
                const double r2 = P[0] * P[0] + P[1] * P[1] + P[2] * P[2];
                if (r2 < 1.0) rho += (T > e.thresholdAt(r2) ? T : 0.0f) * e.densityScale;
            }
            return rho;
        };
        auto fillCube = [&] {
            const auto t0 = std::chrono::steady_clock::now();
            tbb::parallel_for(tbb::blocked_range<int64_t>(0, nz), [&](const tbb::blocked_range<int64_t>& zs) {
                std::vector<float> T{std::vector<float>(size_t(nx))};
                for (int64_t z = zs.begin(); z != zs.end(); ++z)
                    for (int64_t y = 0; y < ny; ++y) {
                        volumeCubeRow(y, z, T.data());
                        for (int64_t x = 0; x < nx; ++x) {
                            const Vec3 p = {double(x + e.indexMin[0]) * vs, double(y + e.indexMin[1]) * vs,
                                            double(z + e.indexMin[2]) * vs};
                            dense[size_t((z * ny + y) * nx + x)] = volumeCube(p, T[size_t(x)]);
                        }
                    }
            });
            return seconds(t0);
        };
        auto fillDense = [&](auto&& eval) {
            const auto t0 = std::chrono::steady_clock::now();
            tbb::parallel_for(tbb::blocked_range<int64_t>(0, nz), [&](const tbb::blocked_range<int64_t>& zs) {
                for (int64_t z = zs.begin(); z != zs.end(); ++z)
                    for (int64_t y = 0; y < ny; ++y)
                        for (int64_t x = 0; x < nx; ++x) {
                            const Vec3 p = {double(x + e.indexMin[0]) * vs, double(y + e.indexMin[1]) * vs,
                                            double(z + e.indexMin[2]) * vs};
                            dense[size_t((z * ny + y) * nx + x)] = eval(p);
                        }
            });
            return seconds(t0);
        };
        auto countPositive = [&] {
            uint64_t n = 0;
            for (float v : dense) n += v > 0.0f;
            return n;
        };

        std::vector<double> denseTimes, cullTimes, sparseTimes, scalarTimes, sparseCpu, scalarCpu;
        uint64_t noisePoints = 0;
        size_t candidateLeaves = 0;
        uint64_t positive = 0, cullPositive = 0, active = 0;
        double checksum[2] = {0, 0};
        for (int r = 0; r < repeat; ++r) {
            if (oneField) {
                denseTimes.push_back(fillCube());
                positive = countPositive();
                checksum[0] = 0;
                for (float v : dense) checksum[0] += v;
            }
            cullTimes.push_back(fillDense([&](const Vec3& p) { return field.density(p); }));
            cullPositive = countPositive();
            checksum[1] = 0;
            for (float v : dense) checksum[1] += v;

            // Sparse, best target and scalar path alternately (same load for both).
            for (int scalar = 0; scalar < 2; ++scalar) {
                setSimdTarget(scalar ? kScalarPath : 0);
                const auto t0 = std::chrono::steady_clock::now();
                const double c0 = cpuSeconds();
                const BakedGrid g = bakeGrid(field, vs, nullptr, ref);
                (scalar ? scalarTimes : sparseTimes).push_back(seconds(t0));
                (scalar ? scalarCpu : sparseCpu).push_back(cpuSeconds() - c0);
                if (scalar && g.activeVoxels != active) {
                    std::fprintf(stderr, "bench_bake_dense: scalar and SIMD bakes disagree\n");
                    return 1;
                }
                active = g.activeVoxels;
                noisePoints = g.noisePoints;
                candidateLeaves = g.candidateLeaves;
            }
            setSimdTarget(0);
        }
        // Same density, same voxels: each dense array's positive count is the grid's active count.
        std::printf("bbox=%lldx%lldx%lld\nbbox_voxels=%lld\nactive_voxels=%llu\ncull_positive=%llu\n", (long long)nx,
                    (long long)ny, (long long)nz, (long long)(nx * ny * nz), (unsigned long long)active,
                    (unsigned long long)cullPositive);
        std::printf("voxel_size=%g\noctaves=%d\n", vs, es.empty() ? 0 : es[0].octaves);
        if (oneField)
            std::printf("dense_positive=%llu\ndense_s=%.4f\n", (unsigned long long)positive, median(denseTimes));
        else
            std::printf("dense_s=n/a (the Volume Cube peer needs a world-space template)\n");
        std::printf("cull_s=%.4f\nsparse_s=%.4f\nsparse_scalar_s=%.4f\n", median(cullTimes), median(sparseTimes),
                    median(scalarTimes));
        std::printf("sparse_cpu_s=%.4f\nsparse_scalar_cpu_s=%.4f\n", median(sparseCpu), median(scalarCpu));
        std::printf("noise_points=%llu\ncandidate_leaves=%zu\nsimd=%s\n", (unsigned long long)noisePoints,
                    candidateLeaves, activeSimdTarget().c_str());
        std::printf("world_min=%g,%g,%g\nworld_max=%g,%g,%g\n", double(e.indexMin[0]) * vs, double(e.indexMin[1]) * vs,
                    double(e.indexMin[2]) * vs, double(e.indexMax[0]) * vs, double(e.indexMax[1]) * vs,
                    double(e.indexMax[2]) * vs);
        if (!es.empty()) std::printf("feature_size=%.17g\n", 1.0 / es[0].invFeature);
        const bool same = cullPositive == active && (!oneField || (positive == active && checksum[0] == checksum[1]));
        if (!same) std::fprintf(stderr, "bench_bake_dense: dense and sparse disagree\n");
        return same ? 0 : 1;
    });
}
