// bench_noise — the floor: Turbulence per sample on one core, scalar and each SIMD target
// (Google Benchmark; not run by ctest). tests/bench/bake compares the bake's cost per
// evaluated voxel against the best of these.
//
//   Turbulence/<path>/<octaves>   every octave at every point (no early exit): the floor
//   Thresholded/<path>/8          eq. 2.47 with thresholds drawn as in a cloud (t_B·r², r² uniform
//                                 in [0, 1)), so the early exit decides most points in 1–3 octaves
// Points are uniform in [0, 256)³ (world coordinates / feature size, reduced as in the bake),
// 4096 per iteration. Counters: ns per sample (ns_per_sample) and per octave evaluated.
//
// usage: bench_noise [--benchmark_filter=...] [--benchmark_min_time=...] (Google Benchmark flags)
#include "cloudbake/bake/noise.h"
#include "cloudbake/rng.h"

#include <benchmark/benchmark.h>

#include <vector>

using namespace cloudbake;
using namespace cloudbake::bake;

namespace {

constexpr size_t kPoints = 4096;

struct Input {
    std::vector<double> x, y, z;
    std::vector<float> tNone, tCloud;
    Input()
    {
        Rng rng(42);
        for (size_t i = 0; i < kPoints; ++i) {
            x.push_back(rng.uniform(0, 256)), y.push_back(rng.uniform(0, 256)), z.push_back(rng.uniform(0, 256));
            tNone.push_back(-1.0f);
            tCloud.push_back(float(0.6 * rng.uniform(0, 1)));  // t_B = 0.6, n = 2, r² uniform
        }
    }
};

const Input& input()
{
    static const Input in;
    return in;
}

const Noise& noise()
{
    static const Noise n(2);
    return n;
}

void run(benchmark::State& state, int64_t target, bool thresholded)
{
    const Input& in = input();
    const int octaves = int(state.range(0));
    const std::vector<float>& t = thresholded ? in.tCloud : in.tNone;
    std::vector<float> out(kPoints);
    setSimdTarget(target);
    state.SetLabel(activeSimdTarget());
    for (auto _ : state) {
        if (target == kScalarPath && !thresholded) {
            // The scalar Turbulence loop itself (what the dense peer calls per voxel).
            for (size_t i = 0; i < kPoints; ++i) out[i] = turbulence(noise(), {in.x[i], in.y[i], in.z[i]}, octaves);
        } else {
            thresholdedTurbulenceBatch(noise(), in.x.data(), in.y.data(), in.z.data(), t.data(), octaves, kPoints,
                                       out.data());
        }
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
    }
    setSimdTarget(0);
    const double samples = double(state.iterations()) * double(kPoints);
    state.SetItemsProcessed(int64_t(samples));
    state.counters["ns_per_sample"] = benchmark::Counter(samples * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
    if (!thresholded)
        state.counters["ns_per_octave"] =
            benchmark::Counter(samples * octaves * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void registerAll()
{
    std::vector<SimdTarget> paths = {{kScalarPath, "scalar"}};
    for (const SimdTarget& t : availableSimdTargets()) paths.push_back(t);
    for (const SimdTarget& p : paths) {
        const int64_t bits = p.bits;
        benchmark::RegisterBenchmark(("Turbulence/" + p.name).c_str(),
                                     [bits](benchmark::State& s) { run(s, bits, false); })
            ->Arg(1)
            ->Arg(8);
        benchmark::RegisterBenchmark(("Thresholded/" + p.name).c_str(),
                                     [bits](benchmark::State& s) { run(s, bits, true); })
            ->Arg(8);
    }
}

} // namespace

int main(int argc, char** argv)
{
    registerAll();
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
