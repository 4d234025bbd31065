// cloudbake/vdb/grid_info.h — what a VDB or NanoVDB file says about its grids, without
// decoding them: the descriptors and metadata that `cloudrender --list` and `--info` print
// and that choosing a grid looks at.
#pragma once

#include "cloudbake/vecmath.h"

#include <cstdint>
#include <string>
#include <vector>

namespace cloudbake::vdb {

struct GridInfo {
    std::string name;
    std::string type;       // OpenVDB type name ("Tree_float_5_4_3", "Tree_half_5_4_3", "Tree_vec3s_5_4_3"), or NanoVDB's ("float", "Float16", "Vec3f")
    std::string gridClass;  // "fog volume", "level set", "unknown", ...
    // Stored in 16 bits: a float grid saved as half floats, an OpenVDB 13 half grid
    // (Tree_half_5_4_3), or NanoVDB's 16-bit quantized Fp16.
    bool half = false;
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
    // The grid's index → world map, when it is linear (OpenVDB: every map but a frustum;
    // NanoVDB: the grid's affine map).
    bool hasTransform = false;
    Affine indexToWorld;
    // Every metadata entry of a string, bool, number or vector type, as (name, JSON text),
    // in file order (`cloudrender --info`).
    std::vector<std::pair<std::string, std::string>> metadata;
};

// What a file holds, for cloudrender --list and --info.
struct FileInfo {
    std::string path;
    std::string format;  // "OpenVDB file format 224, written by OpenVDB 10.0" / "NanoVDB 32.4.2"
    uint32_t fileVersion = 0;  // OpenVDB's file format version (0 for NanoVDB)
    std::vector<GridInfo> grids;
};

// "'density' (Tree_float_5_4_3, fog volume), 'velocity' (Tree_vec3s_5_4_3, unknown)"
std::string describeGrids(const std::vector<GridInfo>& grids);

// Limits that keep every later step bounded (exit 3 when exceeded).
constexpr int64_t kMaxIndexExtent = int64_t(1) << 20;  // voxels per axis of the active box
constexpr int64_t kMaxIndexCoord = int64_t(1) << 30;   // |index coordinate| of any node

} // namespace cloudbake::vdb
