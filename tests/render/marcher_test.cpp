// Unit tests of the ray marcher and the image loop (render/src/marcher.cpp) against
// analytic truth. Grids are built here in memory; tolerances are explicit.
#include "cloudbake/render/camera.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/ocean.h"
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
    const double kappa = 1.0;
    Marcher m(g, kappa, 1.0);  // τ = 64: opaque after a few voxels
    const double c = 31.5;
    const RayResult r = m.march(Ray{{-20.0, c, c}, {1, 0, 0}});
    // The analytic opacity 1 − exp(−κρd) (eq. 3.17), missed by less than the stated bound:
    // the march stops once T < kMinTransmittance, and what lies behind changes o by < T.
    const double expected = 1.0 - std::exp(-kappa * 1.0 * n);
    EXPECT_NEAR(r.opacity, expected, kMinTransmittance);
    EXPECT_LT(r.samples, 40u) << "the march should stop soon after entering";
    // Without termination the ray would sample the whole 64-voxel depth.
    EXPECT_GT(r.samples, 0u);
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
    CameraSpec spec = RenderScene().camera;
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
    // That the pixels around the cloud see nothing: PixelsOutsideTheProjectedBoxAreExactlyTheBackground.
}

// Every pixel whose ray cannot reach the density sees exactly the background: RGBA 0 with
// --transparent (premultiplied), else the sky's radiance for that pixel's ray and alpha 1.
// "Cannot reach": the pixel centre lies outside the projection of the active index box
// grown by one voxel (trilinear density is 0 beyond that), a rectangle that contains the
// projection of the box, itself convex.
TEST(Render, PixelsOutsideTheProjectedBoxAreExactlyTheBackground)
{
    const FogGrid g = makeFogGrid(makeBlobs());
    const BBox3 ib = g.indexBBox();
    CameraSpec spec = RenderScene().camera;
    spec.width = 64;
    spec.height = 48;
    const Camera cam = frameCamera(spec, g.worldBBox());
    const double tanHalf = std::tan(cam.fovDeg() * M_PI / 360.0), aspect = double(cam.width()) / cam.height();
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (int corner = 0; corner < 8; ++corner) {
        const Vec3 idx{corner & 1 ? ib.max.x + 1 : ib.min.x - 1, corner & 2 ? ib.max.y + 1 : ib.min.y - 1,
                       corner & 4 ? ib.max.z + 1 : ib.min.z - 1};
        const Vec3 d = g.indexToWorld(idx) - cam.position();
        const double z = dot(d, cam.forward());
        ASSERT_GT(z, 0.0) << "the grid's box reaches behind the camera";
        // Inverse of Camera::ray: pixel coordinates of the point's direction.
        const double px = (dot(d, cam.right()) / (z * tanHalf * aspect) + 1.0) * cam.width() / 2.0;
        const double py = (1.0 - dot(d, cam.up()) / (z * tanHalf)) * cam.height() / 2.0;
        x0 = std::min(x0, px), x1 = std::max(x1, px), y0 = std::min(y0, py), y1 = std::max(y1, py);
    }
    const RenderScene scene = [] {
        RenderScene s;
        s.shading.kappa = 0.1;
        return s;
    }();
    for (bool transparent : {false, true}) {
        const Image img = renderBlobs(g, 2, transparent);
        ASSERT_EQ(img.width, cam.width());
        ASSERT_EQ(img.height, cam.height());
        int outside = 0, wrong = 0;
        bool borderOutside[4] = {true, true, true, true};  // top row, bottom row, left column, right column
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x) {
                const double cx = x + 0.5, cy = y + 0.5;
                const bool out = cx < x0 || cx > x1 || cy < y0 || cy > y1;
                if (y == 0) borderOutside[0] &= out;
                if (y == img.height - 1) borderOutside[1] &= out;
                if (x == 0) borderOutside[2] &= out;
                if (x == img.width - 1) borderOutside[3] &= out;
                if (!out) continue;
                ++outside;
                const Vec3 bg = transparent ? Vec3{0, 0, 0} : skyRadiance(scene.background, cam.ray(cx, cy).dir);
                const float want[4] = {float(bg.x), float(bg.y), float(bg.z), transparent ? 0.f : 1.f};
                const float* px = &img.rgba[(size_t(y) * img.width + x) * 4];
                for (int i = 0; i < 4; ++i)
                    if (px[i] != want[i] && ++wrong <= 5)
                        ADD_FAILURE() << (transparent ? "transparent" : "sky") << ": pixel (" << x << ", " << y << ") channel " << i
                                      << " is " << px[i] << ", background " << want[i];
            }
        EXPECT_EQ(wrong, 0) << outside << " pixels outside the box's projection [" << x0 << ", " << x1 << "] x [" << y0 << ", "
                            << y1 << "]";
        // The framing's 10% margin leaves at least two opposite borders clear of the box.
        EXPECT_TRUE((borderOutside[0] && borderOutside[1]) || (borderOutside[2] && borderOutside[3]))
            << "box projection [" << x0 << ", " << x1 << "] x [" << y0 << ", " << y1 << "]";
        EXPECT_GT(outside, img.width * 2) << "too few pixels outside the box to prove anything";
    }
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
    CameraSpec spec = RenderScene().camera;
    spec.width = 8;
    spec.height = 6;
    const Camera cam = frameCamera(spec, g.worldBBox());
    RenderScene scene;
    RenderOptions o;
    o.quiet = true;
    const Image img = renderImage(g, cam, scene, o);
    ASSERT_EQ(img.rgba.size(), size_t(8 * 6 * 4));
    // Every pixel is exactly the sky's radiance along its own ray (a gradient by elevation),
    // alpha 1, and no density was sampled.
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            const Vec3 bg = skyRadiance(scene.background, cam.ray(x + 0.5, y + 0.5).dir);
            const float* px = &img.rgba[(size_t(y) * img.width + x) * 4];
            EXPECT_EQ(px[0], float(bg.x)) << x << "," << y;
            EXPECT_EQ(px[1], float(bg.y)) << x << "," << y;
            EXPECT_EQ(px[2], float(bg.z)) << x << "," << y;
            EXPECT_EQ(px[3], 1.f) << x << "," << y;
        }
    EXPECT_EQ(img.samples, 0u);
    // The sky is a gradient: the top row is nearer the zenith colour than the bottom row.
    EXPECT_NE(img.rgba[2], img.rgba[(size_t(img.height - 1) * img.width) * 4 + 2]);
}

// The sample budget with levels of detail: a far view counts its bands at their coarser
// lattices (far fewer than level 0's diagonal at level 0's), a view from inside the box at
// most level 0's, and one level alone as before.
TEST(Budget, LevelsCountEachBandAtItsLattice)
{
    const FogGrid g = makeFogGrid(makeBox(64, 1.f, openvdb::math::Transform::createLinearTransform(10.0)));
    const std::vector<FogGrid> levels(6, g);  // the budget reads their count only
    const Vec3 centre = g.worldBBox().center();
    const Camera far(centre + Vec3(0, 0, 60000.0), centre, Vec3(0, 1, 0), 5.0, 320, 200);
    const Camera inside(centre, centre + Vec3(0, 0, -1), Vec3(0, 1, 0), 60.0, 320, 200);
    LevelsOfDetail lod;
    lod.levels = &levels;
    lod.pixelAngle = 5.0 * M_PI / 180.0 / 200.0;
    const double plainFar = estimateSamples(g, far, 0.5), plainInside = estimateSamples(g, inside, 0.5);
    EXPECT_DOUBLE_EQ(plainFar, plainInside);  // level 0 alone: the diagonal, wherever the camera
    // 60 km away at 0.44 mrad a pixel: level log2(60000 * 4.4e-4 / 10) = 1.4, band 1's lattice.
    const double far1 = estimateSamples(g, far, 0.5, lod);
    EXPECT_LT(far1, plainFar / 1.9);
    EXPECT_GT(far1, plainFar / 8.0);
    lod.pixelAngle = 60.0 * M_PI / 180.0 / 200.0;
    EXPECT_LE(estimateSamples(g, inside, 0.5, lod), plainInside);
    EXPECT_GT(estimateSamples(g, inside, 0.5, lod), plainInside / 8.0);
    const std::vector<FogGrid> one(1, g);
    lod.levels = &one;
    EXPECT_DOUBLE_EQ(estimateSamples(g, far, 0.5, lod), plainFar);
}

TEST(Budget, ASeaAddsItsReflectedRaysToTheLevelsBands)
{
    const FogGrid g = makeFogGrid(makeBox(64, 1.f, openvdb::math::Transform::createLinearTransform(10.0)));
    const std::vector<FogGrid> levels(6, g);
    const Vec3 centre = g.worldBBox().center();
    const Camera far(centre + Vec3(0, 0, 60000.0), centre, Vec3(0, 1, 0), 5.0, 320, 200);
    RenderOptions opt;
    opt.stepVoxels = 0.5;
    opt.lod.levels = &levels;
    opt.lod.pixelAngle = 5.0 * M_PI / 180.0 / 200.0;
    const double bands = estimateRenderSamples(g, far, opt);
    EXPECT_DOUBLE_EQ(bands, estimateSamples(g, far, 0.5, opt.lod));
    // The reflected rays march level 0 alone at kReflectedStepFactor times the step.
    const OceanView sea;
    opt.ocean = &sea;
    EXPECT_DOUBLE_EQ(estimateRenderSamples(g, far, opt), bands + estimateSamples(g, far, kReflectedStepFactor * 0.5));
    // Without levels the plain diagonal holds both, as before.
    opt.lod = LevelsOfDetail{};
    EXPECT_DOUBLE_EQ(estimateRenderSamples(g, far, opt), estimateSamples(g, far, 0.5));
}
