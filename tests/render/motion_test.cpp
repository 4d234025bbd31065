// Motion blur's units (private headers of render/src): the velocity grid read onto the
// density's tree (volume/velocity_field), on the same lattice and resampled from another, and
// the advected density lookup (integrators/motion.h) against a density ramp, whose value at
// p − v·t is known exactly.
#include "integrators/motion.h"
#include "volume/velocity_field.h"

#include "render_test_util.h"

#include "cloudbake/error.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>

#include <cmath>

namespace cloudbake::render {
namespace {

using testing::tempVdbPath;

// A file the test wrote, removed when the test is done (the velocity is read from the file
// itself, after the density).
struct TempFile {
    std::string path;
    ~TempFile() { ::unlink(path.c_str()); }
};

// density ρ = i (the x index, 1..40) on [0, 40]³ voxels of 2 m, and a constant velocity v on a
// lattice of `velVoxel` m (the density's own when equal), written to one file.
FogGrid rampWithVelocity(TempFile& file, const openvdb::Vec3f& v, double velVoxel, const std::string& tag, bool withVelocity = true)
{
    openvdb::initialize();
    auto density = openvdb::FloatGrid::create(0.f);
    density->setName("density");
    density->setGridClass(openvdb::GRID_FOG_VOLUME);
    density->setTransform(openvdb::math::Transform::createLinearTransform(2.0));
    auto acc = density->getAccessor();
    for (int i = 0; i <= 40; ++i)
        for (int j = 0; j <= 40; ++j)
            for (int k = 0; k <= 40; ++k) acc.setValue(openvdb::Coord(i, j, k), float(std::max(i, 1)));
    openvdb::GridPtrVec grids{density};
    if (withVelocity) {
        auto vel = openvdb::Vec3SGrid::create(openvdb::Vec3f(0.f));
        vel->setName("velocity");
        vel->setTransform(openvdb::math::Transform::createLinearTransform(velVoxel));
        const int n = int(std::ceil(96.0 / velVoxel)) + 2;  // past the density leaves' far faces (48 voxels)
        vel->denseFill(openvdb::CoordBBox(openvdb::Coord(-2), openvdb::Coord(n)), v, true);
        grids.push_back(vel);
    }
    file.path = tempVdbPath(tag);
    openvdb::io::File(file.path).write(grids);
    return loadFogGrid(file.path, "");
}

TEST(Motion, VelocityOnTheSameLatticeIsTheStoredValue)
{
    TempFile file;
    const FogGrid g = rampWithVelocity(file, openvdb::Vec3f(3.f, -2.f, 0.5f), 2.0, "vel_same");
    const VelocityField f = loadVelocityField(g);
    for (int a = 0; a < 3; ++a) {
        const FogTree& t = f.component[a].data().tree;
        ASSERT_EQ(t.leafCount, g.data().tree.leafCount);
        const float want = a == 0 ? 3.f : a == 1 ? -2.f : 0.5f;
        for (size_t l = 0; l < t.leafCount; ++l)
            for (float value : t.leaves[l].values) ASSERT_EQ(value, want);
    }
}

TEST(Motion, VelocityOnAnotherLatticeIsResampled)
{
    // 5 m voxels against the density's 2 m: trilinear inside the velocity's filled box.
    TempFile file;
    const FogGrid g = rampWithVelocity(file, openvdb::Vec3f(7.f, 0.f, -1.f), 5.0, "vel_other");
    const VelocityField f = loadVelocityField(g);
    const FogTree& t = f.component[0].data().tree;
    ASSERT_GT(t.leafCount, 0u);
    for (size_t l = 0; l < t.leafCount; ++l)
        for (float value : t.leaves[l].values) ASSERT_NEAR(value, 7.f, 1e-5f);
}

TEST(Motion, NoVelocityGridIsAnInputError)
{
    TempFile file;
    const FogGrid g = rampWithVelocity(file, openvdb::Vec3f(0.f), 2.0, "vel_none", false);
    try {
        loadVelocityField(g);
        FAIL() << "no velocity grid accepted";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Input);
        EXPECT_NE(std::string(e.what()).find("velocity"), std::string::npos);
    }
}

TEST(Motion, LookupMovesBackAlongTheVelocity)
{
    // v = 4 m/s along +x, 2 m voxels, t = 1.5 s: the point came from 6 m = 3 voxels upstream,
    // where the ramp is 3 lower; at t = 0 the lookup is the density's own.
    TempFile file;
    const FogGrid g = rampWithVelocity(file, openvdb::Vec3f(4.f, 0.f, 0.f), 2.0, "vel_ramp");
    const VelocityField f = loadVelocityField(g);
    GridSampler density(g);
    MotionBlur motion;
    motion.velocity = &f;
    motion.shutterSeconds = 3.0;
    DensityLookup lookup(density, motion);
    const double p[3] = {20.25, 17.5, 12.0};
    lookup.setTime(0.0);
    EXPECT_FALSE(lookup.moving());
    EXPECT_NEAR(lookup.sample(p), 20.25, 1e-4);
    lookup.setTime(1.5);
    EXPECT_TRUE(lookup.moving());
    EXPECT_NEAR(lookup.sample(p), 17.25, 1e-4);
    lookup.setTime(-1.5);
    EXPECT_NEAR(lookup.sample(p), 23.25, 1e-4);
    // Without a velocity the time is ignored.
    DensityLookup still(density, MotionBlur{});
    still.setTime(1.5);
    EXPECT_FALSE(still.moving());
    EXPECT_NEAR(still.sample(p), 20.25, 1e-4);
}

} // namespace
} // namespace cloudbake::render
