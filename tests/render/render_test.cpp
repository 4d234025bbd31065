// Unit tests of cloudbake::render against analytic truth (issue 3 item 7). Grids are built
// here in memory; tolerances are explicit.
#include "cloudbake/render/camera.h"
#include "cloudbake/render/image_io.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/scene.h"
#include "cloudbake/render/shading.h"
#include "cloudbake/render/grid_io.h"

#include "cloudbake/error.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>

#include <cmath>
#include <limits>
#include <unistd.h>

using namespace cloudbake;
using namespace cloudbake::render;

namespace {

// The renderer reads files only (its own VDB reader): write the OpenVDB grid the test
// built to a temporary .vdb, as any tool would, and load it.
FogGrid makeFogGrid(const openvdb::FloatGrid::Ptr& grid, bool half = false)
{
    static int serial = 0;
    const std::string path = ::testing::TempDir() + "render_test_" + std::to_string(::getpid()) + "_" + std::to_string(serial++) + ".vdb";
    grid->setSaveFloatAsHalf(half);
    openvdb::io::File(path).write({grid});
    FogGrid g = loadFogGrid(path, "");
    ::unlink(path.c_str());
    return g;
}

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
    for (const Hermite h : {Hermite{0.2, 0.9, -1.5, 3.0}, Hermite{1, 0, -1, -1}, defaultShading().k_c, defaultShading().k_s}) {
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
    const ShadingParams p = defaultShading();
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
    const ShadingParams p = defaultShading();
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
    CameraSpec spec = RenderScene().camera;
    spec.width = 8;
    spec.height = 6;
    const Camera cam = frameCamera(spec, g.worldBBox());
    RenderScene scene;
    RenderOptions o;
    o.quiet = true;
    const Image img = renderImage(g, cam, scene, o);
    const Vec3 bg = skyRadiance(scene.background, cam.ray(0.5, 0.5).dir);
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
    EXPECT_NEAR(s.shading.k_c.r0, defaultShading().k_c.r0, 0);  // unset fields keep defaults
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

// ---------------------------------------------------------------- the VDB reader
//
// cloudrender decodes VDB files itself (grid_io.cpp). Every storage variant OpenVDB
// writes must decode to exactly OpenVDB's values: compression none / zip / blosc, with
// and without active-mask compression (inactive values restored from one or two
// distinct values, or ±background), half floats, streams without grid offsets, tiles at
// every level, negative coordinates, several root entries.

#include "cloudbake/render/fog_tree.h"

#include <openvdb/io/Stream.h>

#include <fstream>
#include <random>

namespace {

openvdb::FloatGrid::Ptr makeReaderGrid(float background)
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(background);
    grid->setName("density");
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    m.preScale(openvdb::Vec3d(0.5, 0.75, 1.5));
    m.postRotate(openvdb::math::Y_AXIS, 0.3);
    m.postTranslate(openvdb::Vec3d(-3.0, 7.0, 11.0));
    grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
    auto acc = grid->getAccessor();
    std::mt19937 rng(7);
    std::uniform_int_distribution<int> coord(-300, 300);
    std::uniform_real_distribution<float> value(0.f, 2.f);
    for (int i = 0; i < 3000; ++i) {
        const openvdb::Coord ijk(coord(rng), coord(rng) / 4, coord(rng));
        if (i % 3 == 0) acc.setValueOff(ijk, i % 2 ? -background : 0.25f);  // inactive values ≠ background
        else acc.setValue(ijk, value(rng));
    }
    // A dense block of leaves with some inactive voxels (mask-compressed, selection masks).
    for (int x = 40; x < 72; ++x)
        for (int y = -8; y < 8; ++y)
            for (int z = 0; z < 24; ++z) {
                if ((x + y + z) % 5 == 0) acc.setValueOff(openvdb::Coord(x, y, z), ((x + z) % 2) ? background : 0.5f);
                else acc.setValue(openvdb::Coord(x, y, z), 0.01f * float(x + 2 * y + 3 * z));
            }
    // Active tiles: a lower-node tile (8³), an upper-node tile (128³), a root tile (4096³).
    grid->tree().addTile(1, openvdb::Coord(-512, 0, 512), 0.7f, true);
    grid->tree().addTile(2, openvdb::Coord(4096, 0, 0), 0.3f, true);
    grid->tree().addTile(3, openvdb::Coord(-8192, -4096, 0), 0.2f, true);
    grid->tree().addTile(1, openvdb::Coord(-1024, 0, 512), 0.9f, false);  // an inactive tile
    return grid;
}

std::string tempVdb(const std::string& tag)
{
    return ::testing::TempDir() + "reader_" + tag + "_" + std::to_string(::getpid()) + ".vdb";
}

// Compare the decoded tree with what OpenVDB reads from the same file, at every voxel of
// every leaf, around the dense block and at tile corners (bit for bit).
void expectSameGrid(const openvdb::FloatGrid& ref, const FogGrid& g, const std::string& what)
{
    ASSERT_FALSE(g.empty()) << what;
    EXPECT_EQ(g.activeVoxelCount(), ref.activeVoxelCount()) << what;
    const openvdb::CoordBBox rb = ref.evalActiveVoxelBoundingBox();
    const BBox3 ib = g.indexBBox();
    EXPECT_EQ(ib.min.x, rb.min().x()) << what;
    EXPECT_EQ(ib.min.y, rb.min().y()) << what;
    EXPECT_EQ(ib.min.z, rb.min().z()) << what;
    EXPECT_EQ(ib.max.x, rb.max().x()) << what;
    EXPECT_EQ(ib.max.y, rb.max().y()) << what;
    EXPECT_EQ(ib.max.z, rb.max().z()) << what;
    FogAccessor acc(g.data().tree);
    auto racc = ref.getConstAccessor();
    size_t checked = 0, mismatches = 0;
    auto check = [&](const openvdb::Coord& c) {
        const float want = racc.getValue(c);
        const float got = acc.getValue(c.x(), c.y(), c.z());
        ++checked;
        if (std::memcmp(&want, &got, 4) != 0 && ++mismatches <= 5)
            ADD_FAILURE() << what << ": value at " << c << " is " << got << ", OpenVDB says " << want;
    };
    for (auto leaf = ref.tree().cbeginLeaf(); leaf; ++leaf)
        for (auto it = leaf->beginValueAll(); it; ++it) check(it.getCoord());
    for (int x = 30; x < 80; ++x)
        for (int y = -12; y < 12; ++y)
            for (int z = -4; z < 30; ++z) check(openvdb::Coord(x, y, z));
    for (const openvdb::Coord& c : {openvdb::Coord(-512, 0, 512), openvdb::Coord(-505, 7, 519), openvdb::Coord(4096, 0, 0),
                                    openvdb::Coord(4223, 127, 127), openvdb::Coord(-8192, -4096, 0), openvdb::Coord(-4097, -1, 4095),
                                    openvdb::Coord(-1024, 0, 512), openvdb::Coord(100000, 5, 5), openvdb::Coord(-3, -3, -3)})
        check(c);
    EXPECT_EQ(mismatches, 0u) << what << " (" << checked << " voxels checked)";
    // Transform: index → world as OpenVDB maps it.
    const openvdb::Vec3d w = ref.transform().indexToWorld(openvdb::Vec3d(3.25, -7.5, 11.0));
    const Vec3 ours = g.indexToWorld(Vec3(3.25, -7.5, 11.0));
    EXPECT_NEAR(ours.x, w.x(), 1e-9) << what;
    EXPECT_NEAR(ours.y, w.y(), 1e-9) << what;
    EXPECT_NEAR(ours.z, w.z(), 1e-9) << what;
}

} // namespace

TEST(Reader, DecodesEveryStorageVariantLikeOpenVdb)
{
    for (float background : {0.f, 0.125f}) {
        const auto grid = makeReaderGrid(background);
        for (uint32_t compression : std::initializer_list<uint32_t>{openvdb::io::COMPRESS_NONE, openvdb::io::COMPRESS_ZIP, openvdb::io::COMPRESS_BLOSC,
                                     openvdb::io::COMPRESS_ACTIVE_MASK, openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK,
                                     openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK}) {
            for (bool half : {false, true}) {
                const std::string what = "background " + std::to_string(background) + ", compression " + std::to_string(compression) +
                                         (half ? ", half" : "");
                grid->setSaveFloatAsHalf(half);
                const std::string path = tempVdb("file");
                openvdb::io::File file(path);
                file.setCompression(compression);
                file.write({grid});
                file.close();
                openvdb::FloatGrid::Ptr back;
                {
                    openvdb::io::File in(path);
                    in.open(/*delayLoad=*/false);
                    back = openvdb::gridPtrCast<openvdb::FloatGrid>(in.readGrid("density"));
                }
                ASSERT_TRUE(back);
                expectSameGrid(*back, loadFogGrid(path, ""), what);
                // A stream: no grid offsets, grids one after another.
                {
                    std::ofstream os(path, std::ios::binary | std::ios::trunc);
                    openvdb::io::Stream stream(os);
                    stream.setCompression(compression);
                    auto other = openvdb::FloatGrid::create(1.f);  // a grid before the chosen one
                    other->setName("other");
                    other->tree().setValue(openvdb::Coord(1, 2, 3), 4.f);
                    stream.write({other, grid});
                }
                expectSameGrid(*back, loadFogGrid(path, "density"), what + ", stream");
                ::unlink(path.c_str());
            }
        }
    }
}

TEST(Reader, ListsGridsAndRefusesLevelSetsAndVectors)
{
    openvdb::initialize();
    auto ls = openvdb::FloatGrid::create(3.f);
    ls->setName("surface");
    ls->setGridClass(openvdb::GRID_LEVEL_SET);
    auto vel = openvdb::Vec3SGrid::create();
    vel->setName("velocity");
    const std::string path = tempVdb("kinds");
    openvdb::io::File(path).write({ls, vel});
    const std::vector<GridInfo> grids = listGrids(path);
    ASSERT_EQ(grids.size(), 2u);
    EXPECT_EQ(grids[0].name, "surface");
    EXPECT_EQ(grids[0].gridClass, "level set");
    EXPECT_EQ(grids[1].type, "Tree_vec3s_5_4_3");
    for (const char* name : {"", "surface", "velocity"}) {
        try {
            loadFogGrid(path, name);
            ADD_FAILURE() << "grid '" << name << "' accepted";
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Input);
            EXPECT_NE(std::string(e.what()).find("'velocity' (Tree_vec3s_5_4_3"), std::string::npos) << e.what();
        }
    }
    ::unlink(path.c_str());
}
