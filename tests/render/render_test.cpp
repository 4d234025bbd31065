// Unit tests of cloudbake::render against analytic truth (issue 3 item 7). Grids are built
// here in memory; tolerances are explicit.
#include "cloudbake/render/camera.h"
#include "cloudbake/render/image_io.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/scene.h"
#include "cloudbake/render/shading.h"
#include "cloudbake/render/vdb_grid.h"

#include "cloudbake/error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

using namespace cloudbake;
using namespace cloudbake::render;

namespace {

// A homogeneous box of density rho on index voxels [0, n-1]^3 (denseFill: leaves;
// sparse: active tiles where whole 8^3 blocks are covered).
openvdb::FloatGrid::Ptr makeBox(int n, float rho, const openvdb::math::Transform::Ptr& xform, bool sparse = false)
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->setTransform(xform);
    const openvdb::CoordBBox box(openvdb::Coord(0), openvdb::Coord(n - 1));
    if (sparse) grid->sparseFill(box, rho, true);
    else grid->denseFill(box, rho, true);
    return grid;
}

Vec3 toVec(const openvdb::Vec3d& v) { return {v.x(), v.y(), v.z()}; }

// Opacity of a ray along index axis x through the middle of the box, in world space.
double boxOpacity(const FogGrid& g, int n, double kappa, double step)
{
    const auto& xf = g.data().grid->constTransform();
    const double c = 0.5 * (n - 1) + 0.13;  // off-centre: interior trilinear value is rho anyway
    const Vec3 origin = toVec(xf.indexToWorld(openvdb::Vec3d(-20.0, c, c)));
    const Vec3 ahead = toVec(xf.indexToWorld(openvdb::Vec3d(-19.0, c, c)));
    Marcher m(g, kappa, step);
    return m.march(Ray{origin, normalize(ahead - origin)}).opacity;
}

// World length of n voxels along index x: the box's depth d in eq. 3.17's integral.
double depthX(const FogGrid& g, int n) { return n * g.voxelSize().x; }

openvdb::math::Transform::Ptr oddTransform()
{
    // Non-uniform scale, then a rotation about a tilted axis, then a translation.
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    m.preScale(openvdb::Vec3d(2.0, 0.5, 1.25));
    m.postRotate(openvdb::math::Z_AXIS, 0.6);
    m.postRotate(openvdb::math::X_AXIS, -0.4);
    m.postTranslate(openvdb::Vec3d(1000.0, -250.0, 40.0));
    return openvdb::math::Transform::createLinearTransform(m);
}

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

// Eq. 3.18: the spline's ends are p0 and p1, its end slopes r0 and r1.
TEST(Hermite, HitsEndValuesAndSlopes)
{
    for (const Hermite h : {Hermite{0.2, 0.9, -1.5, 3.0}, Hermite{1, 0, -1, -1}, ShadingParams{}.k_c, ShadingParams{}.k_s}) {
        EXPECT_NEAR(h(0.0), h.p0, 1e-12);
        EXPECT_NEAR(h(1.0), h.p1, 1e-12);
        EXPECT_NEAR(h.derivative(0.0), h.r0, 1e-12);
        EXPECT_NEAR(h.derivative(1.0), h.r1, 1e-12);
        // The derivative is the spline's: check it by central differences mid-way.
        const double eps = 1e-6;
        EXPECT_NEAR(h.derivative(0.37), (h(0.37 + eps) - h(0.37 - eps)) / (2 * eps), 1e-6);
    }
}

double luminance(const Vec3& c) { return 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z; }

// Eq. 3.19–3.20 as intended: the base (alt = 0) darkens, the top (alt = 1) is untouched.
TEST(BaseShadow, DarkensBasesNotTops)
{
    const ShadingParams p;
    ShadingParams off = p;
    off.a_k = 0.0;
    const Vec3 sky{0.3, 0.5, 0.8};
    for (double o : {0.3, 0.7, 1.0}) {
        const Vec3 top = shade(p, o, 1.0, sky), base = shade(p, o, 0.0, sky), mid = shade(p, o, 0.5, sky);
        const Vec3 none = shade(off, o, 1.0, sky);
        EXPECT_NEAR(luminance(top), luminance(none), 1e-12) << "o " << o;
        EXPECT_LT(luminance(base), luminance(top) - 0.02) << "o " << o;
        EXPECT_LE(luminance(base), luminance(mid));
        EXPECT_LE(luminance(mid), luminance(top));
    }
    EXPECT_DOUBLE_EQ(baseShadowWeight(p, 1.0), 0.0);
    EXPECT_DOUBLE_EQ(baseShadowWeight(p, 0.0), 1.0);
    // Transparent air is not darkened: o = 0 shows the background whatever the altitude.
    EXPECT_NEAR(luminance(shade(p, 0.0, 0.0, sky)), luminance(sky), 1e-12);
}

TEST(Shading, NeverNaN)
{
    const ShadingParams p;
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    for (double o : {nan, inf, -inf, -1.0, 2.0})
        for (double alt : {nan, inf, -inf, 0.5}) EXPECT_TRUE(isFinite(shade(p, o, alt, {0.2, 0.3, 0.4})));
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

TEST(Camera, VerticalFovAndHandedness)
{
    const Camera cam({0, 0, 10}, {0, 0, 0}, {0, 1, 0}, 60.0, 200, 100);
    // The top edge's centre ray makes half the vertical fov with the view axis.
    const Ray top = cam.ray(100, 0);
    EXPECT_NEAR(std::acos(dot(top.dir, cam.forward())) * 180 / M_PI, 30.0, 1e-9);
    // Right-handed: looking down -z with y up, image right is +x.
    EXPECT_GT(cam.ray(199.5, 50).dir.x, 0.0);
    EXPECT_NEAR(cam.horizontalFovDeg(), 2 * std::atan(std::tan(M_PI / 6) * 2.0) * 180 / M_PI, 1e-9);
    EXPECT_THROW(Camera({0, 0, 0}, {0, 0, 0}, {0, 1, 0}, 30, 10, 10), Error);
    EXPECT_THROW(Camera({0, 0, 10}, {0, 0, 0}, {0, 0, 1}, 30, 10, 10), Error);
}

TEST(Camera, ImageSizeLimitsBeforeAllocation)
{
    auto code = [](int w, int h) {
        try {
            checkImageSize(w, h);
            return 0;
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find(std::to_string(w) + "x" + std::to_string(h)), std::string::npos) << e.what();
            return int(e.code());
        }
    };
    EXPECT_EQ(code(65537, 10), 4);
    EXPECT_EQ(code(65536, 65536), 4);  // 2^32 pixels overflow 32 bits
    EXPECT_EQ(code(0, 10), 2);
    EXPECT_EQ(code(540, 360), 0);
}

TEST(Scene, ReadsRenderKeysAndIgnoresTheBakers)
{
    const RenderScene s = parseScene(R"({"cloudbake": 1, "name": "x", "voxel_size": 10, "clouds": [], "fields": [],
        "camera": {"position": [0, 800, 9000], "look_at": [0, 1200, 0], "fov": 40, "resolution": [320, 200]},
        "background": {"color": [0.1, 0.2, 0.3]},
        "shading": {"kappa": 0.02, "k_c": {"p1": 0.7}, "a_e": 2}})", "s.json");
    EXPECT_EQ(s.camera.width, 320);
    EXPECT_NEAR(s.camera.fovDeg, 40, 0);
    EXPECT_FALSE(s.background.gradient);
    EXPECT_NEAR(s.shading.kappa, 0.02, 0);
    EXPECT_NEAR(s.shading.k_c.p1, 0.7, 0);
    EXPECT_NEAR(s.shading.k_c.r0, ShadingParams{}.k_c.r0, 0);  // unset fields keep defaults
    EXPECT_NEAR(s.shading.a_e, 2, 0);
}

TEST(Scene, UnknownKeysAndBadValuesAreUsageErrors)
{
    auto message = [](const std::string& text) {
        try {
            parseScene(text, "s.json");
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Usage);
            return std::string(e.what());
        }
        return std::string("no error");
    };
    EXPECT_NE(message(R"({"cloudbake": 1, "shading": {"kapa": 0.1}})").find("kappa"), std::string::npos);
    EXPECT_NE(message(R"({"cloudbake": 1, "shading": {"kappa": -1}})").find("/shading/kappa"), std::string::npos);
    EXPECT_NE(message(R"({"cloudbake": 2})").find("version"), std::string::npos);
    EXPECT_NE(message(R"({"cloudbake": 1, "camera": {"resolution": [0, 10]}})").find("/camera/resolution"), std::string::npos);
}

TEST(ImageIo, SrgbAndStraightAlpha)
{
    EXPECT_NEAR(linearToSrgb(0.0), 0.0, 0);
    EXPECT_NEAR(linearToSrgb(1.0), 1.0, 0);
    EXPECT_NEAR(linearToSrgb(0.214041), 0.5, 1e-4);
    Image img;
    img.width = 1;
    img.height = 1;
    img.rgba = {0.25f, 0.25f, 0.25f, 0.5f};  // premultiplied 0.5 grey at half opacity
    const auto px = toPng8(img, true);
    EXPECT_EQ(px[3], 128);
    EXPECT_EQ(px[0], (unsigned char)std::lround(linearToSrgb(0.5) * 255));
}
