// Helpers shared by the renderer's unit tests: grids built with OpenVDB in memory and
// loaded through the renderer's own file reader, as cloudrender loads any tool's file.
#pragma once

#include "cloudbake/render/grid_io.h"

#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <string>
#include <unistd.h>

namespace cloudbake::render::testing {

// A per-process temporary .vdb path under gtest's temp dir; `tag` keeps files apart.
inline std::string tempVdbPath(const std::string& tag)
{
    return ::testing::TempDir() + "render_test_" + tag + "_" + std::to_string(::getpid()) + ".vdb";
}

// The renderer reads files only (its own VDB reader): write the OpenVDB grid the test
// built to a temporary .vdb, as any tool would, and load it.
inline FogGrid makeFogGrid(const openvdb::FloatGrid::Ptr& grid, bool half = false)
{
    static int serial = 0;
    const std::string path = tempVdbPath("grid" + std::to_string(serial++));
    grid->setSaveFloatAsHalf(half);
    openvdb::io::File(path).write({grid});
    FogGrid g = loadFogGrid(path, "");
    ::unlink(path.c_str());
    return g;
}

// A homogeneous box of density rho on index voxels [0, n-1]^3 (denseFill: leaves;
// sparse: active tiles where whole 8^3 blocks are covered).
inline openvdb::FloatGrid::Ptr makeBox(int n, float rho, const openvdb::math::Transform::Ptr& xform, bool sparse = false)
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

// Non-uniform scale, then a rotation about a tilted axis, then a translation.
inline openvdb::math::Transform::Ptr oddTransform()
{
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    m.preScale(openvdb::Vec3d(2.0, 0.5, 1.25));
    m.postRotate(openvdb::math::Z_AXIS, 0.6);
    m.postRotate(openvdb::math::X_AXIS, -0.4);
    m.postTranslate(openvdb::Vec3d(1000.0, -250.0, 40.0));
    return openvdb::math::Transform::createLinearTransform(m);
}

} // namespace cloudbake::render::testing
