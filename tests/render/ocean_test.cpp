// The sea (render/src/ocean.cpp) against the Pierson–Moskowitz spectrum it is synthesized from,
// and the shading geometry against the mirror law and Schlick.
#include "cloudbake/render/camera.h"
#include "cloudbake/render/ocean.h"
#include "cloudbake/error.h"

#include <gtest/gtest.h>
#include <kiss_fftnd.h>

#include <cmath>
#include <vector>

using namespace cloudbake;
using namespace cloudbake::render;

namespace {

format::Ocean sea(double U, int64_t seed, int resolution = 512, double patch = 0)
{
    format::Ocean o = format::defaultOcean();
    o.wind_speed = U;
    o.seed = seed;
    o.resolution = resolution;
    o.patch_size = patch;
    return o;
}

double significantHeight(const std::vector<float>& h)
{
    double s = 0, s2 = 0;
    for (float v : h) s += v, s2 += double(v) * v;
    const double mean = s / double(h.size());
    return 4.0 * std::sqrt(s2 / double(h.size()) - mean * mean);
}

} // namespace

TEST(OceanSpectrum, ClosedFormsOfThePiersonMoskowitzSpectrum)
{
    // H_s = 2√(α/β)·U²/g ≈ 0.21·U²/g; the peak (4β/5)^¼·g/U ≈ 0.877·g/U is where dS/dω = 0.
    EXPECT_NEAR(significantWaveHeight(10.0) / (100.0 / kGravity), 0.21, 0.002);
    EXPECT_NEAR(piersonMoskowitzPeak(10.0) / (kGravity / 10.0), 0.877, 0.001);
    const double wp = piersonMoskowitzPeak(10.0);
    EXPECT_GT(piersonMoskowitz(wp, 10.0), piersonMoskowitz(wp * 1.02, 10.0));
    EXPECT_GT(piersonMoskowitz(wp, 10.0), piersonMoskowitz(wp * 0.98, 10.0));
    // ∫S dω = m₀ = (H_s/4)² (midpoint rule over a wide range).
    double m0 = 0;
    const double dw = 1e-4;
    for (double w = dw / 2; w < 20.0; w += dw) m0 += piersonMoskowitz(w, 10.0) * dw;
    EXPECT_NEAR(4.0 * std::sqrt(m0), significantWaveHeight(10.0), 1e-3 * significantWaveHeight(10.0));
}

TEST(OceanSurface, SignificantWaveHeightFollowsTheSpectrumWithinTenPercent)
{
    // A fully developed sea: H_s ≈ 0.21·U²/g for every wind speed, each seed within 10 %.
    for (double U : {4.0, 7.0, 12.0})
        for (int64_t seed : {0, 1, 2}) {
            const OceanSurface s(sea(U, seed), true);
            const double hs = significantHeight(s.heights()), expected = 0.21 * U * U / kGravity;
            EXPECT_NEAR(hs / expected, 1.0, 0.10) << "U " << U << " m/s, seed " << seed << ": H_s " << hs << " m";
        }
}

TEST(OceanSurface, SpectrumPeaksAtThePredictedFrequency)
{
    // The heights' periodogram, binned by ω = √(g|k|) (deep water) in 4 % bins and summed over
    // four seeds, peaks within 10 % of ω_p = 0.877·g/U. A wide tile (120·U²/g) puts the peak at
    // about 15 lattice steps from k = 0.
    const double U = 8.0;
    const int N = 512;
    const double L = 120.0 * U * U / kGravity, dk = 2.0 * M_PI / L;
    const double wp = piersonMoskowitzPeak(U);
    const double w0 = 0.3 * wp, binWidth = 0.04;  // log-spaced bins from 0.3·ω_p
    std::vector<double> bins(80, 0.0);
    const int dims[2] = {N, N};
    kiss_fftnd_cfg cfg = kiss_fftnd_alloc(dims, 2, 0, nullptr, nullptr);
    std::vector<kiss_fft_cpx> in(size_t(N) * N), out(size_t(N) * N);
    for (int64_t seed = 0; seed < 4; ++seed) {
        const OceanSurface s(sea(U, seed, N, L), true);
        for (size_t n = 0; n < in.size(); ++n) in[n] = kiss_fft_cpx{s.heights()[n], 0.f};
        kiss_fftnd(cfg, in.data(), out.data());
        for (int j = 0; j < N; ++j)
            for (int i = 0; i < N; ++i) {
                const double kx = dk * (i < N / 2 ? i : i - N), kz = dk * (j < N / 2 ? j : j - N);
                const double w = std::sqrt(kGravity * std::hypot(kx, kz));
                if (!(w > w0)) continue;
                const int b = int(std::log(w / w0) / binWidth);
                if (b < 0 || b >= int(bins.size())) continue;
                const kiss_fft_cpx c = out[size_t(j) * N + i];
                bins[size_t(b)] += (double(c.r) * c.r + double(c.i) * c.i) / (w * binWidth);  // per unit ω
            }
    }
    kiss_fft_free(cfg);
    size_t best = 0;
    for (size_t b = 0; b < bins.size(); ++b)
        if (bins[b] > bins[best]) best = b;
    const double peak = w0 * std::exp((double(best) + 0.5) * binWidth);
    EXPECT_NEAR(peak / wp, 1.0, 0.10) << "periodogram peak at " << peak << " rad/s, predicted " << wp;
}

TEST(OceanSurface, SameSeedSameSeaOtherSeedOtherSea)
{
    const OceanSurface a(sea(7, 3, 64), true), b(sea(7, 3, 64), true), c(sea(7, 4, 64), true);
    EXPECT_EQ(a.heights(), b.heights());
    EXPECT_NE(a.heights(), c.heights());
}

TEST(OceanSurface, FilteredSlopesTendToTheMeanSlopeWithDistance)
{
    // The mip pyramid: the top level is the tile's mean slope (0, a periodic field has no
    // trend), and filtering over more of the tile never increases the slopes' spread.
    const OceanSurface s(sea(9, 0, 256), false);
    double sx, sz;
    s.slopesAtLevel(s.levels() - 1, 12.3, -4.5, sx, sz);
    EXPECT_NEAR(sx, 0.0, 1e-5);
    EXPECT_NEAR(sz, 0.0, 1e-5);
    double prev = 1e300;
    for (int l = 0; l < s.levels(); ++l) {
        double v = 0;
        for (int k = 0; k < 400; ++k) {
            s.slopesAtLevel(l, 0.37 * k * s.patchSize() / 400.0, 0.61 * k * s.patchSize() / 400.0 + 3.0, sx, sz);
            v += sx * sx + sz * sz;
        }
        EXPECT_LE(v, prev * 1.05) << "level " << l;
        prev = v;
    }
    EXPECT_GT(s.levels(), 8);
}

TEST(OceanSurface, TooLargeAResolutionIsRefusedBeforeAllocating)
{
    format::Ocean o = sea(7, 0, 65536);  // 65536² samples: ~160 GiB
    try {
        const OceanSurface s(o);
        FAIL() << "not refused";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Limit);
        EXPECT_NE(std::string(e.what()).find("/ocean/resolution"), std::string::npos) << e.what();
    }
    o.wind_speed = 0;  // a flat sea allocates nothing, at any resolution
    EXPECT_NO_THROW(checkOceanMemory(o));
}

TEST(OceanShading, FlatSeaIsAMirrorWithSchlickFresnel)
{
    const Camera cam(Vec3{0, 10, 0}, Vec3{0, 0, -100}, Vec3{0, 1, 0}, 30, 64, 64);
    format::Ocean o = sea(0, 0);
    const OceanView v = makeOceanView(o, nullptr, cam, format::defaultScene().background);
    const Ray r{Vec3{0, 10, 0}, Vec3{0, -0.6, -0.8}};
    SeaHit hit;
    ASSERT_TRUE(hitSea(v, r, hit));
    EXPECT_NEAR(hit.distance, 10.0 / 0.6, 1e-9);
    EXPECT_NEAR(hit.reflected.y, 0.6, 1e-12);
    EXPECT_NEAR(hit.reflected.z, -0.8, 1e-12);
    EXPECT_NEAR(hit.fresnel, kWaterF0 + (1 - kWaterF0) * std::pow(1 - 0.6, 5), 1e-12);
    // Looking up or level: no sea; a camera under the surface is flagged.
    EXPECT_FALSE(hitSea(v, Ray{Vec3{0, 10, 0}, Vec3{0, 0, -1}}, hit));
    const Camera under(Vec3{0, -1, 0}, Vec3{0, 0, -100}, Vec3{0, 1, 0}, 30, 64, 64);
    EXPECT_TRUE(makeOceanView(o, nullptr, under, format::defaultScene().background).cameraUnderwater);
    EXPECT_FALSE(v.cameraUnderwater);
}

TEST(OceanShading, RoughSeaNeverReflectsDownwardsNorGivesNaN)
{
    const OceanSurface s(sea(15, 0, 128), false);
    const Camera cam(Vec3{0, 1, 0}, Vec3{0, 1, -1000}, Vec3{0, 1, 0}, 20, 200, 100);
    const OceanView v = makeOceanView(sea(15, 0, 128), &s, cam, format::defaultScene().background);
    int hits = 0;
    for (int y = 0; y < 100; ++y)
        for (int x = 0; x < 200; ++x) {
            SeaHit hit;
            if (!hitSea(v, cam.ray(x + 0.5, y + 0.5), hit)) continue;
            ++hits;
            ASSERT_GT(hit.reflected.y, 0.0);
            ASSERT_TRUE(std::isfinite(hit.fresnel) && hit.fresnel >= kWaterF0 - 1e-12 && hit.fresnel <= 1.0);
            const Vec3 L = seaRadiance(v, hit, Vec3{0.5, 0.6, 0.7}, 0.3, 0.75);
            ASSERT_TRUE(isFinite(L) && L.x > 0 && L.y > 0 && L.z > 0);
        }
    EXPECT_GT(hits, 5000);
}
