// cloudbake/render/vdb_grid.h — the OpenVDB side of FogGrid, for the few translation
// units that need OpenVDB (grid_io, marcher, pov_export, tests that build grids).
#pragma once

#include "cloudbake/render/grid_io.h"

#include <openvdb/openvdb.h>

namespace cloudbake::render {

struct FogGridData {
    std::string path;
    std::string name;
    std::vector<GridInfo> fileGrids;
    openvdb::FloatGrid::ConstPtr grid;
    // Topology of the active voxels dilated by one voxel (face neighbours), so the
    // hierarchical DDA also visits the half-voxel ramp that trilinear interpolation
    // puts around every active voxel. Shared read-only by all render threads.
    openvdb::BoolTree::ConstPtr dilatedTopology;
    openvdb::CoordBBox indexBBox;  // active voxels, inclusive
    uint64_t activeVoxels = 0;
    float maxValue = 0.f;
    openvdb::Mat4d indexToWorld;  // affine: world = index * M (OpenVDB row-vector convention)
    openvdb::Mat4d worldToIndex;
};

// Wrap an in-memory grid (tests, the fuzzer): validates the transform (affine, invertible,
// finite) and the active box limits like loadFogGrid does. Throws Error(Input).
FogGrid makeFogGrid(openvdb::FloatGrid::ConstPtr grid, const std::string& path = "<memory>",
                    std::vector<GridInfo> fileGrids = {});

} // namespace cloudbake::render
