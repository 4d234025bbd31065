// Unit tests of the light: the light pass (render/src/light.cpp), cast
// shadows and the physical model (render/src/marcher.cpp, shading.cpp), against analytic truth.
#include "cloudbake/render/camera.h"
#include "cloudbake/render/light.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/scene.h"
#include "cloudbake/render/shading.h"

#include "render_test_util.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <cmath>
#include <cstring>

using namespace cloudbake;
using namespace cloudbake::render;
using cloudbake::render::testing::makeFogGrid;

namespace {

// A fog grid (voxel 1 m) with homogeneous boxes of index voxels [lo, hi] (inclusive).
struct BoxSpec {
    openvdb::Coord lo, hi;
    float rho;
};
FogGrid makeBoxes(const std::vector<BoxSpec>& boxes, const std::string& instanceBoxes = "")
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(1.0));
    for (const BoxSpec& b : boxes) grid->denseFill(openvdb::CoordBBox(b.lo, b.hi), b.rho, true);
    if (!instanceBoxes.empty()) grid->insertMeta("cloudbake_instance_boxes", openvdb::StringMetadata(instanceBoxes));
    return makeFogGrid(grid);
}

const BoxSpec kProbe{{28, 8, 28}, {35, 15, 35}, 0.5f};
// 10 voxels deep (trilinear support integrates to exactly 10 voxels of ρ), 60 m above the probe.
const BoxSpec kSlab{{0, 70, 0}, {63, 79, 63}, 0.8f};

// The physical model without a multiple-scattering field, no sky: radiance is sun light × transmittance only.
Lighting sunOnly(const LightPass& sun, const Vec3& sunDir)
{
    Lighting l;
    l.physical = true;
    l.sun = &sun;
    l.sunDir = normalize(sunDir);
    l.sunIrradiance = Vec3{1, 1, 1};
    l.albedo = 1.0;
    l.g = anisotropyFromU(0.75);
    return l;
}

// A horizontal eye ray through the probe's middle, along +x (it does not cross the slab).
Ray probeRay() { return Ray{Vec3{-40.0, 11.7, 31.6}, Vec3{1, 0, 0}}; }

} // namespace

TEST(LightPass, AnisotropyFromThesisU)
{
    EXPECT_NEAR(anisotropyFromU(0.0), 0.0, 1e-12);
    EXPECT_NEAR(anisotropyFromU(0.75), 0.69, 0.01);  // Taxén eq. 3.14-3.15: u = 0.75 → g ≈ 0.69
    EXPECT_GT(anisotropyFromU(0.85), anisotropyFromU(0.7));
}

TEST(LightPass, PhaseFunctionsAreNormalized)
{
    for (auto f : {format::PhaseFunction::HenyeyGreenstein, format::PhaseFunction::CornetteShanks})
        for (double g : {0.0, 0.5, 0.69}) {
            double sum = 0;
            const int n = 200000;
            for (int i = 0; i < n; ++i) sum += phase(f, g, -1.0 + 2.0 * (i + 0.5) / n) * 2.0 / n;
            EXPECT_NEAR(sum * 2 * 3.14159265358979323846, 1.0, 1e-4) << "g " << g;
        }
}

// A slab of constant density between the sun and a probe: the sun light the probe
// receives (single scattering) is exp(−κρL) of the unshadowed value, to 1e-3.
TEST(LightPass, SlabBetweenSunAndProbeAttenuatesByBeerLambert)
{
    const double kappa = 0.1;
    const FogGrid probe = makeBoxes({kProbe});
    const FogGrid both = makeBoxes({kProbe, kSlab});
    struct Case {
        Vec3 sun;
        double step;
    };
    for (const Case& c : {Case{{0, 1, 0}, 1.0}, Case{{0.3, 1.0, 0.2}, 0.25}, Case{{-0.2, 1.0, 0.1}, 0.5}}) {
        const Vec3 s = normalize(c.sun);
        const double L = 10.0 / s.y;  // path through the slab
        const double expected = std::exp(-kappa * kSlab.rho * L);
        const LightPass lp0(probe, c.sun, kappa, c.step, 1), lp1(both, c.sun, kappa, c.step, 1);
        // The light pass itself, at a point inside the probe.
        const Vec3 p{31.4, 12.2, 31.7};
        EXPECT_NEAR(lp1.transmittance(p) / lp0.transmittance(p), expected, 1e-3 * expected) << "sun " << c.sun.x;
        // What the eye sees in single scattering.
        Marcher m0(probe, kappa, 1.0, sunOnly(lp0, c.sun)), m1(both, kappa, 1.0, sunOnly(lp1, c.sun));
        const RayResult r0 = m0.march(probeRay()), r1 = m1.march(probeRay());
        ASSERT_GT(r0.radiance.x, 0.0);
        EXPECT_NEAR(r1.radiance.x / r0.radiance.x, expected, 1e-3 * expected) << "sun " << c.sun.x;
        EXPECT_EQ(r0.opacity, r1.opacity);
    }
}

// Energy-conserving step integration: a homogeneous probe lit with τ_sun = 0 everywhere
// (no light pass) gives L = albedo·E·p(μ)·(1 − T) exactly, for any step.
// Under the edge of a dense block lit from straight above, swept across the edge: the mean of
// the texels' transmittances follows the light of each point's own sun ray (a pass 8 times
// finer), where e^{−(mean τ)} of the same texels darkens the texel the edge passes through.
TEST(LightPass, MeanTransmittanceFollowsTheLightAcrossAnEdge)
{
    const double kappa = 1.0;  // optical depth 10 through the block
    const FogGrid g = makeBoxes({{{0, 40, 0}, {31, 49, 15}, 1.0f}, {{0, 0, 0}, {63, 3, 15}, 0.01f}});
    const Vec3 sun{0, 1, 0};
    const LightPass coarse(g, sun, kappa, 2.0, 1), fine(g, sun, kappa, 0.25, 1);
    double sumFine = 0, sumMean = 0, sumPlain = 0;
    int n = 0;
    for (double x = 20.05; x < 44.0; x += 0.1, ++n) {
        const Vec3 p{x, 20.0, 7.6};
        sumFine += fine.transmittance(p);
        sumMean += coarse.meanTransmittance(p);
        sumPlain += coarse.transmittance(p);
        EXPECT_GE(coarse.meanTransmittance(p), coarse.transmittance(p) - 1e-12) << "x " << x;
    }
    ASSERT_GT(sumFine / n, 0.4);
    const double errMean = std::fabs(sumMean / sumFine - 1.0), errPlain = std::fabs(sumPlain / sumFine - 1.0);
    EXPECT_LT(errMean, 0.02) << "plain " << errPlain;
    EXPECT_GT(errPlain, 2.0 * errMean);
    // Away from the edge both lookups are the same light.
    EXPECT_NEAR(coarse.meanTransmittance(Vec3{10, 20, 7.6}), coarse.transmittance(Vec3{10, 20, 7.6}), 1e-9);
    EXPECT_NEAR(coarse.meanTransmittance(Vec3{50, 20, 7.6}), coarse.transmittance(Vec3{50, 20, 7.6}), 1e-9);
}

TEST(LightPass, StepIntegrationConservesEnergy)
{
    const FogGrid probe = makeBoxes({kProbe});
    for (double step : {0.5, 1.0, 3.0}) {
        Lighting l;
        l.physical = true;
        l.sunDir = Vec3{0, 1, 0};
        l.sunIrradiance = Vec3{2, 2, 2};
        l.albedo = 0.9;
        l.g = 0.5;
        Marcher m(probe, 0.2, step, l);
        const RayResult r = m.march(probeRay());
        const double p = phase(l.phase, l.g, 0.0);
        EXPECT_NEAR(r.radiance.x, 0.9 * 2 * p * r.opacity, 1e-12) << "step " << step;
    }
}

namespace {

// The probe alone and the probe under the slab, lit from straight above, with their light
// passes and cloud boxes: the set-up of the cast-shadow tests.
struct ProbeUnderSlab {
    static constexpr double kappa = 0.1;
    const Vec3 sun{0, 1, 0};
    const FogGrid probe = makeBoxes({kProbe});
    const FogGrid both = makeBoxes({kProbe, kSlab});
    const CloudBoxes c0 = findClouds(probe), c1 = findClouds(both);
    const LightPass lp0{probe, sun, kappa, 1.0, 1}, lp1{both, sun, kappa, 1.0, 1};
    const double slabT = std::exp(-kappa * kSlab.rho * 10.0);

    Lighting lighting(bool withSlab, bool atBoundary = false) const
    {
        Lighting l;
        l.clouds = withSlab ? &c1 : &c0;
        l.sun = withSlab ? &lp1 : &lp0;
        l.sunAtBoundary = atBoundary;
        return l;
    }
    RayResult march(bool withSlab, bool atBoundary = false) const
    {
        return Marcher(withSlab ? both : probe, kappa, 1.0, lighting(withSlab, atBoundary)).march(probeRay());
    }
};

} // namespace

// The cloud in the sun's shadow is darker by what the transmittance predicts.
TEST(CastShadows, ShadowedCloudDarkerByTheTransmittance)
{
    const ProbeUnderSlab s;
    ASSERT_EQ(s.c0.count(), 1u);
    ASSERT_EQ(s.c1.count(), 2u);
    const RayResult r0 = s.march(false), r1 = s.march(true);
    const double slabT = s.slabT;
    EXPECT_NEAR(r1.sunTransmittance / r0.sunTransmittance, slabT, 1e-3 * slabT);
    // Per-cloud alt: the slab 60 m above does not change the probe's altitude (it did when
    // alt was normalized over the grid's box).
    EXPECT_EQ(r0.altitude, r1.altitude);
    // With a black shadow colour at full strength, the cloud's light scales by T̄ exactly.
    ShadingParams sp = defaultShading();
    sp.cast_shadow_color = Vec3{0, 0, 0};
    sp.cast_shadow_strength = 1.0;
    const Vec3 noBg{0, 0, 0};
    const Vec3 lit = shade(sp, r1.opacity, r1.altitude, noBg);
    const Vec3 dark = shadeShadowed(sp, r1.opacity, r1.altitude, r1.sunTransmittance, noBg);
    EXPECT_NEAR(dark.x / lit.x, r1.sunTransmittance, 1e-12);
    const Vec3 dark0 = shadeShadowed(sp, r0.opacity, r0.altitude, r0.sunTransmittance, noBg);
    EXPECT_NEAR(dark.x / dark0.x, slabT, 1e-3 * slabT);
    // T̄ = 1 is shade() exactly.
    const Vec3 bg{0.3, 0.4, 0.5};
    const Vec3 a = shadeShadowed(sp, 0.6, 0.3, 1.0, bg), b = shade(sp, 0.6, 0.3, bg);
    EXPECT_EQ(a.x, b.x);
    EXPECT_EQ(a.z, b.z);
}

// The thesis's chapter-5 variant (cast_shadow_mode "boundary"): the sun transmittance where
// the ray enters the cloud. A slab above the probe dims every point of the probe alike, so
// the boundary value drops by the slab's transmittance too. The entry point sits in the
// probe's trilinear edge ramp, where the sun crosses less of the probe than further in, so
// it sees more sun than the opacity-weighted mean.
TEST(CastShadows, BoundaryModeTakesTheEntryPointsTransmittance)
{
    const ProbeUnderSlab s;
    const RayResult m0 = s.march(false), b0 = s.march(false, true), b1 = s.march(true, true);
    const double slabT = s.slabT;
    ASSERT_GT(b0.opacity, 0.2);
    EXPECT_NEAR(b1.sunTransmittance / b0.sunTransmittance, slabT, 1e-3 * slabT);
    EXPECT_GT(b0.sunTransmittance, m0.sunTransmittance + 0.01);
    EXPECT_EQ(b0.opacity, m0.opacity);  // only the shading input changes
    EXPECT_LT(b0.sunTransmittance, 1.0);  // the probe's own upper part shadows its sides
}

namespace {

Image renderWith(const FogGrid& g, int threads, const Lighting& light, bool transparent = false)
{
    CameraSpec spec;
    spec.up = Vec3{0, 1, 0};
    spec.fovDeg = 40;
    spec.width = 37;
    spec.height = 23;
    const Camera cam = frameCamera(spec, g.worldBBox());
    RenderOptions o;
    o.threads = threads;
    o.quiet = true;
    o.transparent = transparent;
    o.light = light;
    RenderScene scene;
    scene.shading.kappa = 0.1;
    return renderImage(g, cam, scene, o);
}

bool sameBytes(const Image& a, const Image& b)
{
    return a.rgba.size() == b.rgba.size() && std::memcmp(a.rgba.data(), b.rgba.data(), a.rgba.size() * sizeof(float)) == 0;
}

// The physical model without its field (whose thread-count determinism the physical CLI
// tests check): the sun's single scattering through the sun pass.
Lighting physicalLighting(const LightPass& sun, const LightPass&, const LightPass&, const Vec3& sunDir) { return sunOnly(sun, sunDir); }

} // namespace

// --shadows off with per-cloud alt renders a single cloud exactly as before.
TEST(CastShadows, OffWithOneCloudIsTodaysImageExactly)
{
    const FogGrid g = makeBoxes({kProbe, {{30, 14, 30}, {40, 20, 33}, 0.9f}});
    const CloudBoxes clouds = findClouds(g);
    ASSERT_EQ(clouds.count(), 1u);
    Lighting l;
    l.clouds = &clouds;
    EXPECT_TRUE(sameBytes(renderWith(g, 1, Lighting{}), renderWith(g, 1, l)));
}

// The same bytes for any thread count, light pass included.
TEST(LightPass, IdenticalForAnyThreadCount)
{
    const FogGrid g = makeBoxes({kProbe, kSlab, {{40, 30, 5}, {60, 45, 20}, 1.1f}});
    const Vec3 sunDir{0.4, 1.0, -0.3};
    const CloudBoxes clouds = findClouds(g);
    std::vector<Image> onto, phys;
    for (int threads : {1, 2, 8}) {
        const LightPass sun(g, sunDir, 0.1, 1.0, threads), up(g, {0, 1, 0}, 0.1, 1.0, threads), down(g, {0, -1, 0}, 0.1, 1.0, threads);
        Lighting l;
        l.clouds = &clouds;
        l.sun = &sun;
        onto.push_back(renderWith(g, threads, l));
        phys.push_back(renderWith(g, threads, physicalLighting(sun, up, down, sunDir), true));
    }
    EXPECT_TRUE(sameBytes(onto[0], onto[1]));
    EXPECT_TRUE(sameBytes(onto[0], onto[2]));
    EXPECT_TRUE(sameBytes(phys[0], phys[1]));
    EXPECT_TRUE(sameBytes(phys[0], phys[2]));
}

// No NaN at grazing sun angles, along an axis, or with the sun below the horizon.
TEST(LightPass, NoNaNAtGrazingOrBelowHorizonSun)
{
    const FogGrid g = makeBoxes({kProbe, kSlab});
    const CloudBoxes clouds = findClouds(g);
    for (const Vec3& sunDir : {Vec3{1, 1e-9, 0}, Vec3{1, 0, 0}, Vec3{0, 0, -1}, Vec3{0.3, -1, 0.2}, Vec3{0, -1, 0},
                               Vec3{1e-300, 1, 0}, Vec3{0.7, 1e-12, 0.7}}) {
        const LightPass sun(g, sunDir, 0.1, 1.0, 2), up(g, {0, 1, 0}, 0.1, 1.0, 2), down(g, {0, -1, 0}, 0.1, 1.0, 2);
        Lighting l;
        l.clouds = &clouds;
        l.sun = &sun;
        for (const Image& img : {renderWith(g, 2, l), renderWith(g, 2, physicalLighting(sun, up, down, sunDir))}) {
            bool finite = true, lit = false;
            for (float v : img.rgba) {
                finite = finite && std::isfinite(v);
                lit = lit || v > 0;
            }
            EXPECT_TRUE(finite) << "sun " << sunDir.x << "," << sunDir.y << "," << sunDir.z;
            EXPECT_TRUE(lit);
        }
    }
}

TEST(LightPass, ZeroOrNonFiniteDirectionIsAnError)
{
    const FogGrid g = makeBoxes({kProbe});
    EXPECT_ANY_THROW(LightPass(g, Vec3{0, 0, 0}, 0.1, 1.0, 1));
    EXPECT_ANY_THROW(LightPass(g, Vec3{std::nan(""), 1, 0}, 0.1, 1.0, 1));
}

TEST(Clouds, SeparateBlobsAreSeparateClouds)
{
    const FogGrid g = makeBoxes({kProbe, kSlab, {{100, 0, 100}, {107, 30, 107}, 1.0f}});
    const CloudBoxes c = findClouds(g);
    ASSERT_EQ(c.count(), 3u);
    // The tall blob's box runs from y = −1 to 31 (one voxel of trilinear support each side).
    bool found = false;
    for (size_t i = 0; i < c.count(); ++i)
        if (std::abs(c.yMin[i] + 1.0) < 1e-9 && std::abs(1.0 / c.yInv[i] - 32.0) < 1e-9) found = true;
    EXPECT_TRUE(found);
}

// Per baked instance: two touching boxes are one blob, but cloudbake's instance boxes make
// them two clouds, each with its own altitude range; malformed metadata falls back to blobs.
TEST(Clouds, InstanceBoxesSplitTouchingClouds)
{
    const std::vector<BoxSpec> two{{{0, 0, 0}, {15, 15, 15}, 1.0f}, {{16, 8, 0}, {31, 39, 15}, 1.0f}};
    EXPECT_EQ(findClouds(makeBoxes(two)).count(), 1u);
    const CloudBoxes c = findClouds(makeBoxes(two, "-0.5 -0.5 -0.5 15.5 15.5 15.5;15.5 7.5 -0.5 31.5 39.5 15.5"));
    ASSERT_EQ(c.count(), 2u);
    EXPECT_NEAR(c.yMin[0], -1.0, 1e-9);
    EXPECT_NEAR(1.0 / c.yInv[0], 17.0, 1e-9);
    EXPECT_NEAR(c.yMin[1], 7.0, 1e-9);
    EXPECT_NEAR(1.0 / c.yInv[1], 33.0, 1e-9);
    EXPECT_EQ(findClouds(makeBoxes(two, "1 2 3;nonsense")).count(), 1u);
}

namespace {

// The probe alone, or with a second cloud beside it, higher (its own leaves, not touching).
FogGrid probeAndCloud(bool second)
{
    std::vector<BoxSpec> boxes{kProbe};
    if (second) boxes.push_back({{50, 20, 28}, {57, 31, 35}, 0.7f});
    return makeBoxes(boxes);
}

} // namespace

// eq. 3.20's alt per cloud always: a second cloud elsewhere in the grid does not change the
// first cloud's ontogenetic shading (--shadows off): the first cloud's pixels are the same.
TEST(CastShadows, SecondCloudDoesNotChangeTheFirst)
{
    const FogGrid one = probeAndCloud(false), two = probeAndCloud(true);
    const CloudBoxes c1 = findClouds(one), c2 = findClouds(two);
    ASSERT_EQ(c1.count(), 1u);
    ASSERT_EQ(c2.count(), 2u);
    // One camera for both, framed on both clouds; the two clouds' pixels apart.
    CameraSpec spec;
    spec.up = Vec3{0, 1, 0};
    spec.fovDeg = 40;
    spec.width = 61;
    spec.height = 31;
    const Camera cam = frameCamera(spec, two.worldBBox());
    RenderScene scene;
    scene.shading.kappa = 0.1;
    RenderOptions o;
    o.quiet = true;
    o.threads = 1;
    o.transparent = true;
    o.light.clouds = &c1;
    const Image a = renderImage(one, cam, scene, o);
    o.light.clouds = &c2;
    const Image b = renderImage(two, cam, scene, o);
    ASSERT_EQ(a.rgba.size(), b.rgba.size());
    size_t firstCloud = 0, secondCloud = 0;
    for (size_t p = 0; p < a.rgba.size() / 4; ++p) {
        if (a.rgba[p * 4 + 3] > 0) {
            ++firstCloud;
            for (int c = 0; c < 4; ++c) EXPECT_EQ(a.rgba[p * 4 + c], b.rgba[p * 4 + c]) << "pixel " << p % 61 << "," << p / 61;
        } else if (b.rgba[p * 4 + 3] > 0) {
            ++secondCloud;
        }
    }
    EXPECT_GT(firstCloud, 30u);
    EXPECT_GT(secondCloud, 30u);
}
