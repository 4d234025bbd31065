// cloudbake/render/grid_io.h — open a VDB file, choose the fog-volume grid, decode it.
//
// cloudrender reads VDB files with its own reader (grid_io.cpp and its layers under
// render/src/vdb/) into a FogTree
// (fog_tree.h), without libopenvdb. Every failure is reported as Error(ExitCode::Input)
// (exit 3) naming the path and, where the file could be read that far, its grids and
// their types. Every length, count and offset the file holds is checked against the
// bytes that are really there before it is used, so no input makes the reader allocate
// without bound, overrun a buffer or loop.
//
// Supported: OpenVDB file format versions 222–224 (OpenVDB 3.0 and later; what Blender,
// Houdini, vdb_tool, pyopenvdb and cloudbake write), with or without grid offsets
// (files and streams), uncompressed, zip or blosc, with or without active-mask
// compression, float or half-float storage, and linear transforms (scale, translation,
// affine, unitary). Frustum transforms and instanced grids are refused.
//
// Grid choice (cloudrender --grid): `gridName` if given, else `density`, else the first float grid
// of class fog volume (or of unknown class: many tools leave the class unset), never a
// level set or a non-float grid.
#pragma once

#include "cloudbake/vecmath.h"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace cloudbake::render {

struct GridInfo {
    std::string name;
    std::string type;       // OpenVDB type name, e.g. "Tree_float_5_4_3", "Tree_vec3s_5_4_3"
    std::string gridClass;  // "fog volume", "level set", "unknown", ...
    bool half = false;      // stored as half floats
    std::string instanceBoxes;  // cloudbake_instance_boxes metadata ("" when absent): light.h
};

struct FogGridData;  // the decoded tree, transform and derived data (fog_tree.h)

// A validated float fog volume, ready to render. Cheap to copy (shared, immutable).
class FogGrid {
public:
    FogGrid() = default;
    explicit FogGrid(std::shared_ptr<const FogGridData> data) : mData(std::move(data)) {}

    const FogGridData& data() const { return *mData; }
    bool valid() const { return bool(mData); }

    const std::string& name() const;
    const std::string& path() const;
    bool empty() const;                 // no active voxels: renders as background
    uint64_t activeVoxelCount() const;
    // World-space box of the density's support: trilinear interpolation is non-zero up to
    // one voxel past the outermost active voxels, so index min−1 .. max+1, transformed
    // corner by corner (covers rotated grids). Empty for an empty grid.
    BBox3 worldBBox() const;
    BBox3 indexBBox() const;            // active voxels, inclusive, in index space
    Vec3 voxelSize() const;             // world length of one index step along each index axis
    float maxValue() const;             // largest finite active value (0 for an empty grid)
    Vec3 indexToWorld(const Vec3& indexPos) const;
    Vec3 worldToIndex(const Vec3& worldPos) const;

private:
    std::shared_ptr<const FogGridData> mData;
};

// Open `path` and return the chosen grid. Throws Error(Input) on every malformed,
// unsupported or unrenderable input; Error(Limit) when the grid would not fit in memory.
FogGrid loadFogGrid(const std::string& path, const std::string& gridName /* "" = default choice */);

// The grids a file holds (also validated structurally); throws Error(Input).
std::vector<GridInfo> listGrids(const std::string& path);

// "density (Tree_float_5_4_3, fog volume), velocity (Tree_vec3s_5_4_3, unknown)"
std::string describeGrids(const std::vector<GridInfo>& grids);

// Limits that keep every later step bounded (exit 3 when exceeded).
constexpr int64_t kMaxIndexExtent = int64_t(1) << 20;  // voxels per axis of the active box
constexpr int64_t kMaxIndexCoord = int64_t(1) << 30;   // |index coordinate| of any node

} // namespace cloudbake::render
