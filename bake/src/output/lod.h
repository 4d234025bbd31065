// output/lod.h — levels of detail: coarser copies of a baked grid, written beside it
// (cloudbake --lod N).
//
// Level l (1 ≤ l < N) is named as OpenVDB's tools::MultiResGrid names its levels
// (`density_level_1`, … and `velocity_level_1`, …) and has 2^l times the voxel size. A
// level-l voxel is the box of its 2×2×2 level-(l−1) children: its density is their mean,
// inactive children counting as 0, so the mean density over any box of whole level voxels
// (the optical depth through the cloud) is the same at every level. Its transform puts the
// voxel at the centre of that box (half a child voxel from MultiResGrid's, whose restriction
// is a 3×3×3 full-weighting stencil centred on the even child, a tent that blurs across two
// children on each side and whose active region grows by a voxel per level). A level voxel is
// active where any child is. The velocity of a level voxel is the density-weighted mean of
// its children's (the velocity of the box's mass, as the bake defines a voxel's velocity)
// where the level's density is, and beyond it, on the shell the bake writes past the density,
// the mean of its active children's; active where any child's velocity is.
//
// Every level depends only on level 0's voxels (summed in a fixed order), so a level is
// the same for any thread count, and the merged tiles' levels are the single bake's.
#pragma once

#include "cloudbake/bake/vdb_io.h"  // kMaxLodLevels

#include <openvdb/openvdb.h>

#include <string>
#include <vector>

namespace cloudbake::bake {

// "density" → "density_level_3" (level 0: the name itself).
std::string lodGridName(const std::string& base, int level);

// Levels 1 … levels−1 of `density` (level 0), each restricted from the one before.
std::vector<openvdb::FloatGrid::Ptr> densityLevels(const openvdb::FloatGrid& density, int levels);

// Levels 1 … levels−1 of `velocity`, weighted by `density` and its levels (densityLevels()).
std::vector<openvdb::Vec3SGrid::Ptr> velocityLevels(const openvdb::Vec3SGrid& velocity, const openvdb::FloatGrid& density,
                                                     const std::vector<openvdb::FloatGrid::Ptr>& densityLevels);

} // namespace cloudbake::bake
