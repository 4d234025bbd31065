// The reference path tracer's multiple scattering against exact results for a plane-parallel
// slab lit by the sun, and its refusal of densities it cannot bound.
//
// A plane-parallel medium of constant albedo and phase function depends on the vertical
// optical depth only (the radiative transfer equation in τ(y) is the same for any profile),
// so the box's trilinear ramps at its faces change nothing: the slab of H voxels has
// τ = κ·H exactly. It is 512 voxels wide (active tiles), tens of mean free paths either side
// of the centre, where the light is measured: the flux leaving a face, π × the mean radiance
// of camera rays drawn cosine-weighted over that face's hemisphere.
//  - Albedo 1: nothing is absorbed, so reflected + diffusely transmitted flux is the flux the
//    slab intercepts, E·μ0·(1 − e^(−τ/μ0)), for any phase function.
//  - Albedo ϖ = 0.5 and 0.8, isotropic, τ = 12 (a half-space for light that comes back): the
//    plane albedo is 1 − H(μ0)·√(1 − ϖ), H Chandrasekhar's function (Radiative Transfer, 1950).
#include "integrators/reference_render.h"
#include "integrators/volume_path.h"
#include "volume/majorant_grid.h"

#include "render_test_util.h"

#include "cloudbake/error.h"
#include "cloudbake/render/job.h"
#include "cloudbake/render/light.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>
#include <unistd.h>

namespace cloudbake::render::reference {
namespace {

using testing::makeFogGrid;

constexpr int kW = 512, kH = 16;  // index (= world) voxels [0, kW−1] × [0, kH−1] × [0, kW−1]
constexpr double kPi = 3.14159265358979323846;

FogGrid slab()
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(1.0));
    grid->sparseFill(openvdb::CoordBBox(openvdb::Coord(0, 0, 0), openvdb::Coord(kW - 1, kH - 1, kW - 1)), 1.f, true);
    return makeFogGrid(grid);
}

struct Flux {
    double mean = 0, sd = 0;  // π × mean radiance, and its standard error
};

// The flux leaving the slab's top (up = true) or bottom face at its centre, from n camera rays.
Flux faceFlux(VolumePathTracer& tr, bool up, int n, uint64_t seed)
{
    double sum = 0, sum2 = 0;
    for (int i = 0; i < n; ++i) {
        SampleRng rng(seed, up ? 1 : 2, uint64_t(i));
        // A cosine-weighted direction of the face's outer hemisphere, reversed into the slab.
        const double u1 = rng.uniform(), u2 = rng.uniform();
        const double r = std::sqrt(u1), phi = 2 * kPi * u2, cy = std::sqrt(std::max(0.0, 1 - u1));
        const Vec3 out{r * std::cos(phi), up ? cy : -cy, r * std::sin(phi)};
        const Vec3 origin{0.5 * kW, up ? double(kH) : -1.0, 0.5 * kW};  // where the density's ramps end
        const double L = kPi * tr.trace(Ray{origin, out * -1.0}, rng).L.x;
        sum += L;
        sum2 += L * L;
    }
    Flux f;
    f.mean = sum / n;
    f.sd = std::sqrt(std::max(0.0, sum2 / n - f.mean * f.mean) / n);
    return f;
}

TracerSettings sunlit(double kappa, double albedo, const Vec3& sunDir)
{
    TracerSettings s;
    s.kappa = kappa;
    s.albedo = albedo;
    s.background.gradient = false;
    s.background.color = Vec3{0, 0, 0};
    s.sunDir = sunDir;
    s.sunIrradiance = Vec3{1, 1, 1};
    return s;
}

TEST(ReferenceSlab, AlbedoOneConservesTheInterceptedFlux)
{
    const FogGrid g = slab();
    const MajorantGrid maj(g.data());
    const double tau = 2.0, mu0 = 0.8;
    const Vec3 sun{0.6, mu0, 0.0};
    const double expected = mu0 * (1.0 - std::exp(-tau / mu0));
    const LightPass map(g, sun, tau / kH, 1.0, 1);
    for (const format::PhaseFunction f : {format::PhaseFunction::HenyeyGreenstein, format::PhaseFunction::CornetteShanks}) {
        for (const LightPass* m : {static_cast<const LightPass*>(nullptr), &map}) {
            TracerSettings s = sunlit(tau / kH, 1.0, sun);
            s.g = 0.6;
            s.phase = f;
            s.sunMap = m;
            VolumePathTracer tr(g, maj, s);
            const Flux R = faceFlux(tr, true, 30000, 5), T = faceFlux(tr, false, 30000, 6);
            const double sd = std::hypot(R.sd, T.sd);
            const std::string what = std::string(f == format::PhaseFunction::HenyeyGreenstein ? "HG" : "CS") +
                                     (m ? ", sun map" : ", no sun map");
            EXPECT_NEAR(R.mean + T.mean, expected, 4 * sd) << what << ": R " << R.mean << " T " << T.mean << " sd " << sd;
            EXPECT_LT(sd, 0.01 * expected) << what;
            // Both faces carry a good part of it (forward scattering: most goes through).
            EXPECT_GT(R.mean, 0.05 * expected) << what;
            EXPECT_GT(T.mean, 0.3 * expected) << what;
        }
    }
}

// Chandrasekhar's H(μ) for isotropic scattering of albedo w, by iterating
// 1/H(μ) = 1 − (w/2)·μ·∫₀¹ H(μ')/(μ + μ') dμ' on a midpoint rule.
double chandrasekharH(double w, double mu, double* h0)
{
    constexpr int n = 1000;
    std::vector<double> x(n), H(n, 1.0);
    for (int i = 0; i < n; ++i) x[i] = (i + 0.5) / n;
    auto integral = [&](double m) {
        double s = 0;
        for (int j = 0; j < n; ++j) s += H[size_t(j)] / (m + x[size_t(j)]);
        return s / n;
    };
    for (int it = 0; it < 60; ++it) {
        std::vector<double> next(n);
        for (int i = 0; i < n; ++i) next[size_t(i)] = 1.0 / (1.0 - 0.5 * w * x[size_t(i)] * integral(x[size_t(i)]));
        H.swap(next);
    }
    double s = 0;
    for (double v : H) s += v;
    *h0 = s / n;
    return 1.0 / (1.0 - 0.5 * w * mu * integral(mu));
}

TEST(ReferenceSlab, AlbedoHalfReflectsChandrasekharsPlaneAlbedo)
{
    const double mu0 = 0.8, tau = 12.0;
    const FogGrid g = slab();
    const MajorantGrid maj(g.data());
    const Vec3 sun{0.6, mu0, 0.0};
    const LightPass map(g, sun, tau / kH, 1.0, 1);
    // 0.5 as asked of an absorbing cloud, and 0.8, where the orders past the fourth (those
    // the Russian roulette thins) carry more of the light.
    for (const double w : {0.5, 0.8}) {
        double h0 = 0;
        const double H = chandrasekharH(w, mu0, &h0);
        // The quadrature against H's zeroth moment, known in closed form.
        ASSERT_NEAR(h0, 2.0 / w * (1.0 - std::sqrt(1.0 - w)), 1e-3);
        const double planeAlbedo = 1.0 - H * std::sqrt(1.0 - w);
        ASSERT_GT(planeAlbedo, 0.05);
        ASSERT_LT(planeAlbedo, w);
        for (const LightPass* m : {static_cast<const LightPass*>(nullptr), &map}) {
            TracerSettings s = sunlit(tau / kH, w, sun);
            s.g = 0.0;
            s.sunMap = m;
            VolumePathTracer tr(g, maj, s);
            const Flux R = faceFlux(tr, true, 40000, 7);
            const double expected = mu0 * planeAlbedo;
            EXPECT_NEAR(R.mean, expected, 4 * R.sd) << "albedo " << w << (m ? ", sun map" : ", no sun map") << ", sd " << R.sd;
            EXPECT_LT(R.sd, 0.01 * expected);
            // The single-scattering part alone is well below: the test sees the higher orders.
            s.maxBounces = 1;
            VolumePathTracer single(g, maj, s);
            EXPECT_LT(faceFlux(single, true, 20000, 8).mean, 0.8 * expected) << "albedo " << w;
        }
    }
}

// A +inf voxel has no majorant: refused with the file, grid and voxel named (exit code 3),
// not tracked forever. NaN (and negative) voxels are no density, as for every lighting model.
TEST(ReferenceSlab, NonFiniteVoxels)
{
    const Camera cam(Vec3{8, 8, 60}, Vec3{8, 8, 8}, Vec3{0, 1, 0}, 30, 16, 12);
    RenderScene sc;
    sc.shading.kappa = 0.2;
    sc.sun.strength = 2.0;
    ReferenceOptions o;
    o.spp = 2;
    o.quiet = true;
    for (const float bad : {std::numeric_limits<float>::infinity(), std::numeric_limits<float>::max()}) {
        auto grid = testing::makeBox(16, 1.f, openvdb::math::Transform::createLinearTransform(1.0));
        grid->tree().setValue(openvdb::Coord(5, 6, 7), bad);
        const FogGrid g = makeFogGrid(grid);
        const MajorantGrid maj(g.data());
        EXPECT_FALSE(maj.finite());
        try {
            renderReference(g, cam, sc, o);
            ADD_FAILURE() << bad << " rendered";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Input) << e.what();
            const std::string m = e.what();
            EXPECT_NE(m.find("+inf"), std::string::npos) << m;
            EXPECT_NE(m.find("'density'"), std::string::npos) << m;
            EXPECT_NE(m.find("(4, 4, 6)"), std::string::npos) << m;  // the first 2-voxel cell whose support holds it
        }
        // Through cloudrender's job: exit code 3, the file named, no image written.
        const std::string dir = ::testing::TempDir() + "reference_inf_" + std::to_string(::getpid()) + "_";
        const std::string vdb = dir + "inf.vdb", out = dir + "out.png";
        openvdb::io::File(vdb).write({grid});
        RenderJob job;
        job.input = vdb;
        job.inputs = {vdb};
        job.output = out;
        job.lighting = "reference";
        job.spp = 2;
        job.quiet = true;
        try {
            runRenderJob(job);
            ADD_FAILURE() << bad << " rendered through the job";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Input) << e.what();
            EXPECT_NE(std::string(e.what()).find(vdb), std::string::npos) << e.what();
        }
        EXPECT_NE(0, ::access(out.c_str(), F_OK));
        ::unlink(vdb.c_str());
    }
    auto grid = testing::makeBox(16, 1.f, openvdb::math::Transform::createLinearTransform(1.0));
    grid->tree().setValue(openvdb::Coord(5, 6, 7), std::numeric_limits<float>::quiet_NaN());
    grid->tree().setValue(openvdb::Coord(8, 8, 8), -std::numeric_limits<float>::infinity());
    const FogGrid g = makeFogGrid(grid);
    EXPECT_TRUE(MajorantGrid(g.data()).finite());
    const Image img = renderReference(g, cam, sc, o);
    for (float v : img.rgba) ASSERT_TRUE(std::isfinite(v));
    EXPECT_GT(img.visiblePixels, 0u);
}

} // namespace
} // namespace cloudbake::render::reference
