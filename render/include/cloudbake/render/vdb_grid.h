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
    // Node-level box of the tree (leaf and tile boxes, max + 1), where rays are clipped
    // before the hierarchical DDA.
    openvdb::CoordBBox nodeBox;
    openvdb::CoordBBox indexBBox;  // active voxels, inclusive
    BBox3 worldBBox;               // see FogGrid::worldBBox()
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
