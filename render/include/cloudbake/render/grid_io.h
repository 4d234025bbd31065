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
// NanoVDB files (NanoVDB 32.x, the ABI of Debian's libnanovdb-dev 10.0; float and Fp16
// grids, uncompressed, zip or blosc, as cloudbake -o X.nvdb and nanovdb_convert write
// them) are read through the NanoVDB headers' data layout (render/src/vdb/nanovdb.cpp)
// into the same FogTree, every node offset checked against the grid's buffer first.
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
    std::string type;       // OpenVDB type name ("Tree_float_5_4_3", "Tree_vec3s_5_4_3"), or NanoVDB's ("float", "Float16", "Vec3f")
    std::string gridClass;  // "fog volume", "level set", "unknown", ...
    bool half = false;      // stored as half floats (OpenVDB) or 16-bit quantized (NanoVDB Fp16)
    bool floatValues = false;  // a scalar float grid (float, half or Fp16 storage): one cloudrender can render
    bool nanovdb = false;   // from a NanoVDB (.nvdb) file
    std::string instanceBoxes;  // cloudbake_instance_boxes metadata ("" when absent): light.h
    // Written by cloudbake: its `cloudbake_version` metadata (VDB) or blind data (NanoVDB),
    // empty for other writers. Such grids keep the physical κ of the scene format.
    std::string cloudbakeVersion;
    // What --list shows, where the file says it (OpenVDB: the transform and the
    // file_bbox_min/max and file_voxel_count metadata; NanoVDB: the grid's file metadata).
    bool hasVoxelSize = false;
    Vec3 voxelSize;
    bool hasBox = false;    // active voxels, inclusive, index space
    int32_t boxMin[3] = {0, 0, 0}, boxMax[3] = {-1, -1, -1};
    bool hasVoxelCount = false;
    uint64_t voxelCount = 0;
};

// What a file holds, for cloudrender --list.
struct FileInfo {
    std::string path;
    std::string format;  // "OpenVDB file format 224, library 10.0" / "NanoVDB 32.4.2"
    std::vector<GridInfo> grids;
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
    const GridInfo& info() const;       // the chosen grid as the file describes it
    const std::vector<GridInfo>& fileGrids() const;  // every grid of the file, the chosen one included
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

// Open `path` (an OpenVDB .vdb or a NanoVDB .nvdb file, told apart by their magic
// numbers, whatever the name) and return the chosen grid. Throws Error(Input) on every malformed,
// unsupported or unrenderable input; Error(Limit) when the grid would not fit in memory.
FogGrid loadFogGrid(const std::string& path, const std::string& gridName /* "" = default choice */);

// Several files as one grid: the tiles of one bake (cloudbake --tile I/N), rendered without
// merging them into one file first. Each file's grid is chosen and decoded as loadFogGrid()
// does, then the trees are joined into one: the same tree, node for node and in the same
// order, as reading the merged file gives, so the image is the same. They must share one
// transform and background, and hold disjoint leaves (Error(Input) naming the two files
// otherwise). One path is loadFogGrid().
FogGrid loadFogGrids(const std::vector<std::string>& paths, const std::string& gridName);

// The grids a file holds (also validated structurally); throws Error(Input).
std::vector<GridInfo> listGrids(const std::string& path);
FileInfo fileInfo(const std::string& path);

// The table cloudrender --list prints: one line per grid, as vdb_print -l does (name,
// type, class, voxel size, active box and its size, active voxel count).
std::string formatFileInfo(const FileInfo& info);

// "density (Tree_float_5_4_3, fog volume), velocity (Tree_vec3s_5_4_3, unknown)"
std::string describeGrids(const std::vector<GridInfo>& grids);

// Limits that keep every later step bounded (exit 3 when exceeded).
constexpr int64_t kMaxIndexExtent = int64_t(1) << 20;  // voxels per axis of the active box
constexpr int64_t kMaxIndexCoord = int64_t(1) << 30;   // |index coordinate| of any node

} // namespace cloudbake::render
