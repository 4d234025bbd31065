// The reference path tracer (render/src/integrators/volume_path, reference_render; volume/majorant_grid): majorants bound the trilinear density
// and are tight to its support,
// ratio and delta tracking against the analytic transmittance of a homogeneous box, single
// scattering of the sun against quadrature, the white furnace, thread-independent bytes and
// --spp validation, shading.model "reference" in a scene.
#include "volume/majorant_grid.h"
#include "integrators/reference_render.h"
#include "integrators/volume_path.h"

#include "render_test_util.h"

#include "cloudbake/error.h"
#include "cloudbake/render/job.h"
#include "cloudbake/render/light.h"
#include "cloudbake/render/marcher.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <optional>
#include <string>
#include <tuple>
#include <vector>
#include <random>
#include <unistd.h>

namespace cloudbake::render::reference {
namespace {

using testing::makeBox;
using testing::makeFogGrid;

constexpr int kN = 32;  // box voxels [0, 31]³, index = world (voxel size 1)

FogGrid unitBox(float rho) { return makeFogGrid(makeBox(kN, rho, openvdb::math::Transform::createLinearTransform(1.0))); }

TracerSettings blackSky(double kappa)
{
    TracerSettings s;
    s.kappa = kappa;
    s.background.gradient = false;
    s.background.color = Vec3{0, 0, 0};
    s.sunIrradiance = Vec3{0, 0, 0};
    return s;
}

// The box's trilinear profile along one axis: 1 inside [0, 31], linear ramps over one voxel.
double ramp(double x) { return std::max(0.0, std::min(1.0, std::min(x + 1.0, double(kN) - x))); }

TEST(ReferenceMajorants, BoundTheTrilinearDensity)
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    std::mt19937 gen(7);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    auto acc = grid->getAccessor();
    // Sparse blobs of random density with a few leaves alone, and one active tile.
    for (int i = 0; i < 4000; ++i) {
        const openvdb::Coord c(int(u(gen) * 60) - 20, int(u(gen) * 40), int(u(gen) * 50) - 30);
        acc.setValue(c, u(gen) * (c.x() > 10 ? 3.f : 1.f));
    }
    grid->fill(openvdb::CoordBBox(openvdb::Coord(64, 0, 0), openvdb::Coord(64 + 127, 127, 127)), 0.7f, true);
    const FogGrid g = makeFogGrid(grid);
    const MajorantGrid maj(g.data());
    ASSERT_FALSE(maj.empty());
    EXPECT_EQ(maj.cellSize(), 2.0);  // small enough for the finest cells
    GridSampler s(g);
    for (int i = 0; i < 200000; ++i) {
        const double p[3] = {-24.0 + 220.0 * u(gen), -4.0 + 136.0 * u(gen), -34.0 + 166.0 * u(gen)};
        const float rho = s.sample(p);
        if (rho > 0.f) {
            ASSERT_LE(rho, maj.majorantAt(p)) << p[0] << " " << p[1] << " " << p[2];
        }
        ASSERT_GE(std::max(0.f, rho), maj.minorantAt(p)) << p[0] << " " << p[1] << " " << p[2];
        ASSERT_LE(maj.minorantAt(p), maj.majorantAt(p));
    }
}

// A cell's bounds are the extremes of exactly the voxels its points read: one voxel of
// density 1 at (1, 1, 1) reaches only the cells whose support [c·B, c·B + B]³ holds it, and
// the minorant of a box's interior cells is the box's density (not its zero surroundings).
TEST(ReferenceMajorants, TightToTheTrilinearSupport)
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->getAccessor().setValue(openvdb::Coord(1, 1, 1), 1.f);
    grid->fill(openvdb::CoordBBox(openvdb::Coord(40, 0, 0), openvdb::Coord(55, 15, 15)), 0.5f, true);
    const FogGrid g = makeFogGrid(grid);
    const MajorantGrid maj(g.data());
    ASSERT_FALSE(maj.empty());
    const double B = maj.cellSize();
    ASSERT_EQ(B, 2.0);
    GridSampler s(g);
    for (double x = -5.5; x < 6; x += 0.25)
        for (double y = -5.5; y < 6; y += 0.25)
            for (double z = -5.5; z < 6; z += 0.25) {
                const double p[3] = {x, y, z};
                // The cell of p holds the voxel in its support iff c·B ≤ 1 ≤ c·B + B on each axis
                // (one cell per axis: a bound over the cell and its + neighbours reaches two).
                bool reaches = true;
                for (int a = 0; a < 3; ++a) {
                    const double c = std::floor(p[a] / B);
                    reaches = reaches && c * B <= 1 && 1 <= c * B + B;
                }
                EXPECT_EQ(maj.majorantAt(p) > 0.f, reaches) << x << " " << y << " " << z;
                EXPECT_LE(std::max(0.f, s.sample(p)), maj.majorantAt(p));
            }
    // Inside the box (its support away from the faces) the bounds are its density.
    const double in[3] = {48.5, 7.5, 7.5};
    EXPECT_NEAR(maj.minorantAt(in), 0.5f, 1e-5);
    EXPECT_NEAR(maj.majorantAt(in), 0.5f, 1e-5);
}

TEST(ReferenceTracking, HomogeneousBoxTransmittance)
{
    const FogGrid g = unitBox(1.f);
    const MajorantGrid maj(g.data());
    const double kappa = 0.05;
    VolumePathTracer tr(g, maj, blackSky(kappa));
    // Along x through the interior: τ = κ·(31 + 2·½) (the trilinear ramps at both faces).
    const double expected = std::exp(-kappa * kN);
    const Ray r{Vec3{-10, 15.5, 12.25}, Vec3{1, 0, 0}};
    const int n = 20000;
    double sumT = 0, sumT2 = 0, hits = 0;
    for (int i = 0; i < n; ++i) {
        SampleRng rng(1, 0, uint64_t(i));
        const double T = tr.transmittance(r, 1e30, rng);
        sumT += T;
        sumT2 += T * T;
        double t;
        if (tr.sampleCollision(r, 1e30, rng, t)) ++hits;
    }
    const double mean = sumT / n, sd = std::sqrt(std::max(1e-12, sumT2 / n - mean * mean) / n);
    EXPECT_NEAR(mean, expected, 4 * sd + 1e-4) << "ratio tracking";
    const double p = 1 - expected, sdHit = std::sqrt(p * (1 - p) / n);
    EXPECT_NEAR(hits / n, p, 4 * sdHit) << "delta tracking's collision probability";
    // A ray that stops halfway (the sea, or a tMax): half the optical depth.
    double half = 0;
    for (int i = 0; i < n; ++i) {
        SampleRng rng(2, 0, uint64_t(i));
        half += tr.transmittance(r, 10.0 + 15.5, rng);
    }
    EXPECT_NEAR(half / n, std::exp(-kappa * 16.0), 0.01);
}

// Two boxes far apart, the air between them many empty blocks of the majorant lattice (which
// the DDA jumps over): the transmittance and the collision probability along axis-aligned and
// oblique rays through both are those of the two optical depths together.
TEST(ReferenceTracking, TwoBoxesAcrossEmptyBlocks)
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->fill(openvdb::CoordBBox(openvdb::Coord(0, 0, 0), openvdb::Coord(15, 15, 15)), 1.f, true);
    // The second box starts one voxel into a block of the lattice (cells of 2 from -2, blocks of 16).
    grid->fill(openvdb::CoordBBox(openvdb::Coord(95, 0, 0), openvdb::Coord(110, 15, 15)), 0.5f, true);
    const FogGrid g = makeFogGrid(grid);
    const MajorantGrid maj(g.data());
    const double kappa = 0.05;
    VolumePathTracer tr(g, maj, blackSky(kappa));
    // Through both interiors: τ = κ·16·(1 + 0.5) along x (the ramps add half a voxel at each face);
    // the oblique ray crosses each box's x extent over the same length / cos.
    const Vec3 dirs[2] = {Vec3{1, 0, 0}, Vec3{1, 0.06, -0.06} * (1.0 / std::sqrt(1.0072))};
    for (const Vec3& d : dirs) {
        // Through (50, 7.5, 7.25), the middle of the gap: at most 4 voxels off the boxes' axis.
        const Vec3 start = Vec3{50, 7.5, 7.25} - d * 80.0;
        const double expected = std::exp(-kappa * 16.0 * 1.5 / d.x);
        const int n = 20000;
        double sumT = 0, sumT2 = 0, hits = 0;
        for (int i = 0; i < n; ++i) {
            SampleRng rng(3, 0, uint64_t(i));
            const double T = tr.transmittance(Ray{start, d}, 1e30, rng);
            sumT += T;
            sumT2 += T * T;
            double t;
            if (tr.sampleCollision(Ray{start, d}, 1e30, rng, t)) ++hits;
        }
        const double mean = sumT / n, sd = std::sqrt(std::max(1e-12, sumT2 / n - mean * mean) / n);
        EXPECT_NEAR(mean, expected, 4 * sd + 1e-4) << "ratio tracking, direction " << d.x << " " << d.y;
        const double p = 1 - expected, sdHit = std::sqrt(p * (1 - p) / n);
        EXPECT_NEAR(hits / n, p, 4 * sdHit) << "delta tracking, direction " << d.x << " " << d.y;
    }
}

TEST(ReferenceTracking, SingleScatteringOfTheSun)
{
    // One bounce, black sky: L = ∫ σ(x)·T_eye(x)·p(μ = 0)·E·T_sun(x) dx along +x through
    // y = z = 15.5, the sun straight up (+y); ρ(x, y, z) = ramp(x)·ramp(y)·ramp(z) there.
    // At μ = 0 and g = 0.5 the shadow ray is traced with probability 0.3·4π·p(0) ≈ 0.16: the
    // NEE roulette (neeScale) is in the estimate.
    const FogGrid g = unitBox(1.f);
    const MajorantGrid maj(g.data());
    const double kappa = 0.04, albedo = 0.8, gg = 0.5;
    TracerSettings s = blackSky(kappa);
    s.albedo = albedo;
    s.g = gg;
    s.sunDir = Vec3{0, 1, 0};
    s.sunIrradiance = Vec3{2.0, 2.0, 2.0};
    s.maxBounces = 1;
    // Also with the sun map as the control variate, coarse (4-voxel texels: far from T, so
    // that the shadow rays' correction carries weight) and fine.
    const LightPass coarse(g, s.sunDir, kappa, 4.0, 1), fine(g, s.sunDir, kappa, 1.0, 1);
    double expected = 0, tauEye = 0;
    const double dx = 1e-3;
    const double tauSunUnit = kappa * (31.0 - 15.5 + 0.5);  // ∫ ramp(y) dy from 15.5 up
    for (double x = -1.0 + 0.5 * dx; x < kN; x += dx) {
        const double sigma = kappa * ramp(x);
        expected += sigma * albedo * std::exp(-tauEye - 0.5 * sigma * dx) * phase(format::PhaseFunction::HenyeyGreenstein, gg, 0.0) *
                    2.0 * std::exp(-tauSunUnit * ramp(x)) * dx;
        tauEye += sigma * dx;
    }
    const Ray r{Vec3{-10, 15.5, 15.5}, Vec3{1, 0, 0}};
    const int n = 100000;
    for (const LightPass* map : {static_cast<const LightPass*>(nullptr), &coarse, &fine}) {
        s.sunMap = map;
        VolumePathTracer tr(g, maj, s);
        double sum = 0, sum2 = 0;
        for (int i = 0; i < n; ++i) {
            SampleRng rng(3, 0, uint64_t(i));
            const double L = tr.trace(r, rng).L.x;
            sum += L;
            sum2 += L * L;
        }
        const double mean = sum / n, sd = std::sqrt((sum2 / n - mean * mean) / n);
        const char* what = map == &coarse ? "coarse sun map" : map ? "fine sun map" : "no sun map";
        EXPECT_NEAR(mean, expected, 4 * sd) << what << ", sd " << sd;
        EXPECT_LT(sd / expected, 0.02) << what;
    }
}

RenderScene furnaceScene(const Vec3& sky)
{
    RenderScene sc;
    sc.background.gradient = false;
    sc.background.color = sky;
    sc.sun.strength = 0;
    sc.shading.albedo = 1.0;
    sc.shading.anisotropy_u = 0.75;
    sc.shading.phase = format::PhaseFunction::HenyeyGreenstein;
    sc.shading.kappa = 0.2;  // optical depth 6 across the box: many bounces
    return sc;
}

TEST(ReferenceImage, WhiteFurnace)
{
    // Albedo 1 under a uniform sky and no sun: every path leaves with its throughput 1, so
    // the cloud vanishes: every pixel is the sky's radiance exactly, whatever the samples.
    const FogGrid g = unitBox(1.f);
    const Vec3 sky{0.3, 0.5, 0.9};
    const RenderScene sc = furnaceScene(sky);
    const Camera cam(Vec3{15.5, 15.5, 90}, Vec3{15.5, 15.5, 15.5}, Vec3{0, 1, 0}, 30, 24, 16);
    ReferenceOptions o;
    o.spp = 4;
    o.quiet = true;
    const Image img = renderReference(g, cam, sc, o);
    for (size_t p = 0; p < size_t(img.width * img.height); ++p) {
        ASSERT_NEAR(img.rgba[p * 4 + 0], sky.x, 1e-5);
        ASSERT_NEAR(img.rgba[p * 4 + 1], sky.y, 1e-5);
        ASSERT_NEAR(img.rgba[p * 4 + 2], sky.z, 1e-5);
        ASSERT_EQ(img.rgba[p * 4 + 3], 1.f);
    }
    EXPECT_GT(img.opaquePixels, 0u);  // the cloud is there (and opaque at its centre)
}

TEST(ReferenceImage, SameBytesForAnyThreads)
{
    const FogGrid g = unitBox(1.f);
    RenderScene sc = furnaceScene(Vec3{0.4, 0.5, 0.8});
    sc.sun.strength = 3.0;
    sc.sun.direction = Vec3{0.3, 1.0, 0.5};
    sc.sun.color = Vec3{1, 1, 1};
    sc.shading.albedo = 0.9;
    sc.shading.phase = format::PhaseFunction::CornetteShanks;
    const Camera cam(Vec3{15.5, 25, 90}, Vec3{15.5, 15.5, 15.5}, Vec3{0, 1, 0}, 30, 40, 27);
    ReferenceOptions o;
    o.spp = 5;  // passes of 1, 1, 2, 1
    o.quiet = true;
    o.transparent = true;
    o.threads = 1;
    const Image a = renderReference(g, cam, sc, o);
    o.threads = 2;
    const Image b = renderReference(g, cam, sc, o);
    ASSERT_EQ(a.rgba.size(), b.rgba.size());
    EXPECT_EQ(0, std::memcmp(a.rgba.data(), b.rgba.data(), a.rgba.size() * sizeof(float)));
    o.seed = 1;
    const Image c = renderReference(g, cam, sc, o);
    EXPECT_NE(0, std::memcmp(a.rgba.data(), c.rgba.data(), a.rgba.size() * sizeof(float))) << "--seed changes the streams";
}

TEST(ReferencePixelSampler, BlackmanHarrisFilter)
{
    // The offsets span [−0.75, 0.75] px, symmetric, with the window's variance: the integral
    // of x²·w(x) over that of w(x), by quadrature.
    EXPECT_NEAR(pixelFilterOffset(0.0), -0.5 * kPixelFilterWidth, 1e-9);
    EXPECT_NEAR(pixelFilterOffset(1.0), 0.5 * kPixelFilterWidth, 1e-9);
    EXPECT_NEAR(pixelFilterOffset(0.5), 0.0, 1e-6);
    double num = 0, den = 0, mean = 0, var = 0;
    constexpr int n = 20000;
    for (int i = 0; i < n; ++i) {
        const double t = (i + 0.5) / n, x = (t - 0.5) * kPixelFilterWidth, a = 2 * 3.141592653589793 * t;
        const double w = 0.35875 - 0.48829 * std::cos(a) + 0.14128 * std::cos(2 * a) - 0.01168 * std::cos(3 * a);
        num += x * x * w, den += w;
        const double o = pixelFilterOffset((i + 0.5) / n);
        mean += o, var += o * o;
    }
    EXPECT_NEAR(mean / n, 0.0, 1e-6);
    EXPECT_NEAR(var / n, num / den, 2e-3 * num / den);  // the tails, where the inverse CDF is steep, are linearly interpolated
}

TEST(ReferencePixelSampler, ScrambledSobolIsUniformAndStratified)
{
    // Each scrambled point is uniform on its own (the estimator keeps its mean): over many
    // pixels the mean and second moments of every sample index are those of U[0, 1)²; and a
    // pixel's first 4 points fall one in each quadrant (a (0, 2, 2)-net), its first 16 one in
    // each 4 × 4 cell.
    constexpr int kPixels = 20000;
    for (uint32_t s : {0u, 1u, 5u, 100u}) {
        double m0 = 0, m1 = 0, q0 = 0, q01 = 0;
        for (int p = 0; p < kPixels; ++p) {
            double u, v;
            pixelSample(7, uint64_t(p), s, u, v);
            ASSERT_GE(u, 0.0);
            ASSERT_LT(u, 1.0);
            m0 += u, m1 += v, q0 += u * u, q01 += u * v;
        }
        const double sd = 1.0 / std::sqrt(12.0 * kPixels);
        EXPECT_NEAR(m0 / kPixels, 0.5, 5 * sd) << s;
        EXPECT_NEAR(m1 / kPixels, 0.5, 5 * sd) << s;
        EXPECT_NEAR(q0 / kPixels, 1.0 / 3.0, 0.01) << s;
        EXPECT_NEAR(q01 / kPixels, 0.25, 0.01) << s;
    }
    for (uint64_t p = 0; p < 50; ++p) {
        int quad[4] = {0, 0, 0, 0}, cell[16] = {};
        for (uint32_t s = 0; s < 16; ++s) {
            double u, v;
            pixelSample(3, p, s, u, v);
            if (s < 4) ++quad[int(u * 2) * 2 + int(v * 2)];
            ++cell[int(u * 4) * 4 + int(v * 4)];
        }
        for (int c : quad) EXPECT_EQ(c, 1) << p;
        for (int c : cell) EXPECT_EQ(c, 1) << p;
    }
}

TEST(ReferencePixelSampler, LowDiscrepancyPrefix)
{
    // permutationElement permutes [0, n) for any n (powers of two or not).
    for (uint32_t n : {1u, 7u, 64u, 100u})
        for (uint32_t seed : {0u, 12345u}) {
            std::vector<int> seen(n, 0);
            for (uint32_t i = 0; i < n; ++i) ++seen[permutationElement(i, n, seed)];
            for (uint32_t k = 0; k < n; ++k) EXPECT_EQ(seen[k], 1) << n << " " << seed;
        }
    // Each draw uniform on its own over pixels, the two draws uncorrelated with each other and
    // with the pixel position (which shares the sample index).
    constexpr int kPixels = 20000;
    double m0 = 0, m1 = 0, c01 = 0, cpx = 0;
    for (int p = 0; p < kPixels; ++p) {
        uint32_t v[2];
        ldPrefix(7, uint64_t(p), 3, 16, 1, v);
        double ux, uy;
        pixelSample(7, uint64_t(p), 3, ux, uy);
        const double a = v[0] * 0x1p-32, b = v[1] * 0x1p-32;
        m0 += a, m1 += b, c01 += (a - 0.5) * (b - 0.5), cpx += (a - 0.5) * (ux - 0.5);
    }
    const double sd = 1.0 / std::sqrt(12.0 * kPixels);
    EXPECT_NEAR(m0 / kPixels, 0.5, 5 * sd);
    EXPECT_NEAR(m1 / kPixels, 0.5, 5 * sd);
    EXPECT_NEAR(c01 / kPixels, 0.0, 5.0 / (12.0 * std::sqrt(double(kPixels))));
    EXPECT_NEAR(cpx / kPixels, 0.0, 5.0 / (12.0 * std::sqrt(double(kPixels))));
    // A pixel's 16 samples: one in each 4 × 4 cell of the pair; SampleRng returns them first.
    for (uint64_t p = 0; p < 50; ++p) {
        int cell[16] = {};
        for (uint32_t s = 0; s < 16; ++s) {
            SampleRng rng(3, p, s);
            rng.setLowDiscrepancy(3, p, s, 16, 1);
            const double a = rng.uniform(), b = rng.uniform();
            ++cell[int(a * 4) * 4 + int(b * 4)];
        }
        for (int c : cell) EXPECT_EQ(c, 1) << p;
    }
}

TEST(ReferenceCli, SppValidation)
{
    for (long long bad : {0LL, -1LL, -1000LL, (1LL << 20) + 1, 1LL << 40}) {
        try {
            checkSpp(bad);
            FAIL() << bad;
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Usage);
            EXPECT_NE(std::string(e.what()).find("--spp"), std::string::npos);
        }
    }
    EXPECT_NO_THROW(checkSpp(1));
    EXPECT_NO_THROW(checkSpp(1 << 20));
    // Through the job: refused before anything is read or written.
    const std::string out = ::testing::TempDir() + "reference_spp_" + std::to_string(::getpid()) + ".png";
    RenderJob job;
    job.input = "/nonexistent.vdb";
    job.inputs = {job.input};
    job.output = out;
    job.lighting = "reference";
    for (long long bad : {0LL, -5LL, 1LL << 33}) {
        job.spp = bad;
        try {
            runRenderJob(job);
            FAIL() << bad;
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Usage) << e.what();
        }
        EXPECT_NE(0, ::access(out.c_str(), F_OK));
    }
    job.lighting = "physical";
    job.spp = 16;
    EXPECT_THROW(runRenderJob(job), Error) << "--spp without --lighting reference";
}

// shading.model "reference" and shading.spp in a scene file: the same image as
// --lighting reference --spp N, --spp over the scene's; bad values exit 2, nothing written.
TEST(ReferenceCli, SceneModel)
{
    const std::string dir = ::testing::TempDir() + "reference_scene_" + std::to_string(::getpid()) + "_";
    const std::string vdb = dir + "box.vdb";
    openvdb::io::File(vdb).write({makeBox(16, 1.f, openvdb::math::Transform::createLinearTransform(1.0))});
    auto scene = [&](const std::string& name, const std::string& shading) {
        const std::string path = dir + name;
        FILE* f = std::fopen(path.c_str(), "w");
        std::fprintf(f, "{\"cloudbake\": 1, \"camera\": {\"position\": [8, 8, 60], \"look_at\": [8, 8, 8], \"fov\": 30, "
                        "\"resolution\": [24, 16]}, \"shading\": {\"kappa\": 0.2%s}}",
                     shading.c_str());
        std::fclose(f);
        return path;
    };
    const std::string ref2 = scene("ref2.json", ", \"model\": \"reference\", \"spp\": 2");
    const std::string onto = scene("onto.json", "");
    auto render = [&](const std::string& scenePath, const std::string& lighting, std::optional<long long> spp, const std::string& out) {
        RenderJob job;
        job.input = vdb;
        job.inputs = {vdb};
        job.scenePath = scenePath;
        job.lighting = lighting;
        job.spp = spp;
        job.output = out;
        job.quiet = true;
        job.threads = 2;
        runRenderJob(job);
        std::ifstream in(out, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), {});
    };
    const std::string fromScene = render(ref2, "", std::nullopt, dir + "a.exr");
    EXPECT_EQ(fromScene, render(onto, "reference", 2, dir + "b.exr")) << "the scene's model and spp as the flags";
    const std::string flagWins = render(ref2, "", 3, dir + "c.exr");
    EXPECT_EQ(flagWins, render(onto, "reference", 3, dir + "d.exr")) << "--spp over shading.spp";
    EXPECT_NE(fromScene, flagWins);
    EXPECT_NE(fromScene, render(onto, "", std::nullopt, dir + "e.exr")) << "the ontogenetic model's image";
    const std::string bad = dir + "bad.exr";
    const std::vector<std::tuple<std::string, std::string, std::optional<long long>, std::string>> cases = {
        {scene("spp0.json", ", \"model\": \"reference\", \"spp\": 0"), "", std::nullopt, "/shading/spp"},
        {scene("spp_big.json", ", \"model\": \"reference\", \"spp\": 2097152"), "", std::nullopt, "/shading/spp"},
        {ref2, "", 0, "--spp"},
        {ref2, "", 1LL << 21, "--spp"},
        {onto, "", 4, "--spp"},
        {ref2, "physical", 4, "--spp"},
    };
    for (const auto& [scenePath, lighting, spp, words] : cases) {
        try {
            render(scenePath, lighting, spp, bad);
            ADD_FAILURE() << scenePath << " " << lighting << " rendered";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Usage) << e.what();
            EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
        }
        EXPECT_NE(0, ::access(bad.c_str(), F_OK)) << scenePath;
    }
    for (const char* name : {"box.vdb", "ref2.json", "onto.json", "spp0.json", "spp_big.json", "a.exr", "b.exr", "c.exr", "d.exr", "e.exr"})
        ::unlink((dir + name).c_str());
}

} // namespace
} // namespace cloudbake::render::reference
