// Unit tests of the ray marcher and the image loop (render/src/marcher.cpp) against
// analytic truth (issue 3 item 7). Grids are built here in memory; tolerances are explicit.
#include "cloudbake/render/camera.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/scene.h"
#include "cloudbake/render/shading.h"

#include "render_test_util.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <cmath>
#include <cstring>
#include <limits>

using namespace cloudbake;
using namespace cloudbake::render;
using cloudbake::render::testing::makeBox;
using cloudbake::render::testing::makeFogGrid;
using cloudbake::render::testing::oddTransform;

namespace {

// Opacity of a ray along index axis x through the middle of the box, in world space.
double boxOpacity(const FogGrid& g, int n, double kappa, double step)
{
    const double c = 0.5 * (n - 1) + 0.13;  // off-centre: interior trilinear value is rho anyway
    const Vec3 origin = g.indexToWorld(Vec3(-20.0, c, c));
    const Vec3 ahead = g.indexToWorld(Vec3(-19.0, c, c));
    Marcher m(g, kappa, step);
    return m.march(Ray{origin, normalize(ahead - origin)}).opacity;
}

// World length of n voxels along index x: the box's depth d in eq. 3.17's integral.
double depthX(const FogGrid& g, int n) { return n * g.voxelSize().x; }

} // namespace

// Taxén eq. 3.17: a homogeneous box of density ρ and depth d has opacity 1 − exp(−κρd).
TEST(Opacity, HomogeneousBoxMatchesBeerLambert)
{
    const int n = 32;
    for (double voxel : {0.5, 10.0}) {
        for (float rho : {0.25f, 1.0f}) {
            const FogGrid g = makeFogGrid(makeBox(n, rho, openvdb::math::Transform::createLinearTransform(voxel)));
            const double kappa = 1.5 / (n * voxel);  // optical depths 0.375 and 1.5
            const double expected = 1.0 - std::exp(-kappa * rho * depthX(g, n));
            EXPECT_NEAR(boxOpacity(g, n, kappa, 1.0), expected, 1e-3) << "voxel " << voxel << " rho " << rho;
        }
    }
}

TEST(Opacity, HomogeneousBoxWithRotatedNonUniformTransform)
{
    const int n = 32;
    const FogGrid g = makeFogGrid(makeBox(n, 0.8f, oddTransform()));
    const double kappa = 0.05;
    const double expected = 1.0 - std::exp(-kappa * 0.8 * depthX(g, n));
    ASSERT_NEAR(g.voxelSize().x, 2.0, 1e-12);
    EXPECT_NEAR(boxOpacity(g, n, kappa, 1.0), expected, 1e-3);
}

TEST(Opacity, ActiveTilesAreIntegratedLikeVoxels)
{
    const int n = 64;  // whole 8^3 blocks: sparseFill makes active tiles, not leaves
    const auto grid = makeBox(n, 0.5f, openvdb::math::Transform::createLinearTransform(1.0), /*sparse=*/true);
    ASSERT_EQ(grid->tree().leafCount(), 0u);
    const FogGrid g = makeFogGrid(grid);
    const double kappa = 0.02;
    EXPECT_NEAR(boxOpacity(g, n, kappa, 1.0), 1.0 - std::exp(-kappa * 0.5 * n), 1e-3);
}

TEST(Opacity, FinerStepConverges)
{
    const int n = 32;
    const FogGrid g = makeFogGrid(makeBox(n, 1.0f, openvdb::math::Transform::createLinearTransform(1.0)));
    const double kappa = 0.03, expected = 1.0 - std::exp(-kappa * n);
    // Half-voxel steps sample the boundary ramps off-centre: error within κρ·(voxel/8) per ramp.
    EXPECT_NEAR(boxOpacity(g, n, kappa, 0.5), expected, 2 * kappa / 8);
    EXPECT_NEAR(boxOpacity(g, n, kappa, 0.25), expected, 2 * kappa / 16);
}

// Early termination (marcher.h): an opaque box stops the ray, but within the stated bound.
TEST(Opacity, EarlyTerminationWithinBound)
{
    const int n = 64;
    const FogGrid g = makeFogGrid(makeBox(n, 1.0f, openvdb::math::Transform::createLinearTransform(1.0)));
    Marcher m(g, 1.0, 1.0);  // τ = 64: opaque after a few voxels
    const double c = 31.5;
    const RayResult r = m.march(Ray{{-20.0, c, c}, {1, 0, 0}});
    EXPECT_GE(r.opacity, 1.0 - kMinTransmittance);
    EXPECT_LE(r.opacity, 1.0);
    EXPECT_LT(r.samples, 40u) << "the march should stop soon after entering";
}

TEST(Opacity, MissAndEmptyGridAreTransparent)
{
    const FogGrid g = makeFogGrid(makeBox(8, 1.0f, openvdb::math::Transform::createLinearTransform(1.0)));
    Marcher m(g, 1.0, 1.0);
    EXPECT_EQ(m.march(Ray{{-20, 100, 100}, {1, 0, 0}}).opacity, 0.0);
    auto empty = openvdb::FloatGrid::create(0.f);
    const FogGrid e = makeFogGrid(empty);
    EXPECT_TRUE(e.empty());
    Marcher me(e, 1.0, 1.0);
    EXPECT_EQ(me.march(Ray{{0, 0, 10}, {0, 0, -1}}).opacity, 0.0);
}

namespace {

openvdb::FloatGrid::Ptr makeBlobs()
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.f);
    grid->setName("density");
    grid->setTransform(openvdb::math::Transform::createLinearTransform(2.0));
    auto acc = grid->getAccessor();
    for (int i = -20; i <= 20; ++i)
        for (int j = -12; j <= 12; ++j)
            for (int k = -12; k <= 12; ++k) {
                const double r2 = (i * i) / 400.0 + (j * j) / 144.0 + (k * k) / 144.0;
                if (r2 < 1.0) acc.setValue(openvdb::Coord(i, j, k), float(1.2 * (1.0 - r2)));
            }
    return grid;
}

Image renderBlobs(const FogGrid& g, int threads, bool transparent)
{
    CameraSpec spec;
    spec.width = 64;
    spec.height = 48;
    const Camera cam = frameCamera(spec, g.worldBBox());
    RenderOptions o;
    o.threads = threads;
    o.transparent = transparent;
    o.quiet = true;
    RenderScene scene;
    scene.shading.kappa = 0.1;
    return renderImage(g, cam, scene, o);
}

} // namespace

TEST(Render, IdenticalForAnyThreadCount)
{
    const FogGrid g = makeFogGrid(makeBlobs());
    for (bool transparent : {false, true}) {
        const Image a = renderBlobs(g, 1, transparent), b = renderBlobs(g, 2, transparent), c = renderBlobs(g, 8, transparent);
        ASSERT_EQ(a.rgba.size(), b.rgba.size());
        EXPECT_EQ(0, std::memcmp(a.rgba.data(), b.rgba.data(), a.rgba.size() * sizeof(float)));
        EXPECT_EQ(0, std::memcmp(a.rgba.data(), c.rgba.data(), a.rgba.size() * sizeof(float)));
    }
}

TEST(Render, FramingCentresTheCloudAndTransparentAlphaIsOpacity)
{
    const FogGrid g = makeFogGrid(makeBlobs());
    const Image img = renderBlobs(g, 2, true);
    // Alpha centroid at the image centre (the default camera frames the box from +z).
    double sw = 0, sx = 0, sy = 0, maxA = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            const double a = img.rgba[(size_t(y) * img.width + x) * 4 + 3];
            sw += a, sx += a * (x + 0.5), sy += a * (y + 0.5), maxA = std::max(maxA, a);
        }
    ASSERT_GT(sw, 0.0);
    EXPECT_NEAR(sx / sw, img.width / 2.0, 1.0);
    EXPECT_NEAR(sy / sw, img.height / 2.0, 1.0);
    EXPECT_GT(maxA, 0.9);
    // Corners see no cloud: alpha 0, colour 0 (premultiplied).
    for (int i = 0; i < 4; ++i) EXPECT_EQ(img.rgba[i], 0.f);
}

TEST(Render, NaNInfAndNegativeDensitiesNeverReachThePixels)
{
    auto grid = makeBlobs();
    auto acc = grid->getAccessor();
    acc.setValue(openvdb::Coord(0, 0, 0), std::numeric_limits<float>::quiet_NaN());
    acc.setValue(openvdb::Coord(3, 1, 0), std::numeric_limits<float>::infinity());
    acc.setValue(openvdb::Coord(-3, 1, 2), -std::numeric_limits<float>::infinity());
    acc.setValue(openvdb::Coord(5, -2, 1), -5.0f);
    const FogGrid g = makeFogGrid(grid);
    EXPECT_TRUE(std::isfinite(g.maxValue()));
    for (bool transparent : {false, true}) {
        const Image img = renderBlobs(g, 2, transparent);
        for (float v : img.rgba) ASSERT_TRUE(std::isfinite(v) && v >= 0.f);
    }
}

TEST(Render, EmptyGridRendersBackground)
{
    const FogGrid g = makeFogGrid(openvdb::FloatGrid::create(0.f));
    CameraSpec spec;
    spec.width = 8;
    spec.height = 6;
    const Camera cam = frameCamera(spec, g.worldBBox());
    RenderScene scene;
    RenderOptions o;
    o.quiet = true;
    const Image img = renderImage(g, cam, scene, o);
    const Vec3 bg = scene.background.radiance(cam.ray(0.5, 0.5).dir);
    EXPECT_NEAR(img.rgba[0], bg.x, 1e-6);
    EXPECT_NEAR(img.rgba[3], 1.0, 0.0);
}
