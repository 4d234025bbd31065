// cloudbake/bake/baker.h — sample a DensityField into a sparse OpenVDB FloatGrid.
//
// The bake never evaluates noise outside the ellipsoids' bounds (the thesis's point against
// Ebert's method): it lists the 8³ leaves whose voxels may lie inside some ellipsoid
// (a conservative ball test per leaf and ellipsoid), sorts them by origin, fills each leaf
// in parallel with TBB (each task owns its leaf, so no accessor is shared), then inserts the
// non-empty leaves into the tree serially in that fixed order. Values are computed per voxel
// independently, so the grid is identical for any thread count.
//
// Grid conventions: FloatGrid "density", GRID_FOG_VOLUME, background 0, linear transform with
// uniform voxel size and no offset (voxel (i,j,k) sits at world (i,j,k)·voxel_size, vertex-
// centred), only voxels with density > 0 active, every value finite (checked).
//
// This header does not include OpenVDB: the grid is held behind an opaque pointer so that
// only baker.cpp and vdb_io.cpp compile OpenVDB's headers.
#pragma once

#include "cloudbake/bake/density.h"

#include <array>
#include <cstdint>
#include <memory>

namespace cloudbake { class Progress; }

namespace cloudbake::bake {

// What a bake will cost, computed from the ellipsoids alone, before anything is allocated.
struct BakeEstimate {
    double activeVoxels = 0;     // Σ (4/3)π·a·b·c / voxel³ (upper bound; overlaps counted twice)
    double bboxVoxels = 0;       // voxels in the union's index bounding box
    double candidateVoxels = 0;  // Σ voxels of the leaf boxes around each ellipsoid (work bound)
    std::array<int64_t, 3> indexMin{}, indexMax{};  // index bounding box (inclusive; clamped to ±2^62)
};

BakeEstimate estimateBake(const DensityField& field, double voxelSize);

// Refuse a bake before allocation: coordinates beyond OpenVDB's 32-bit index space
// (Error(Usage) via `voxelRef`: the voxel size is tiny relative to the cloud), or an estimate
// past `maxVoxels` (Error(Limit), the estimate in the message).
void checkBakeLimits(const BakeEstimate& e, double voxelSize, uint64_t maxVoxels, const SourceRef& voxelRef);

struct BakedGrid {
    std::shared_ptr<void> grid;  // openvdb::FloatGrid (opaque here)
    uint64_t activeVoxels = 0;
    std::array<int64_t, 3> activeMin{}, activeMax{};  // active index bbox (inclusive), 0 when empty
    double voxelSize = 0;
    size_t leafCount = 0;
    uint64_t noisePoints = 0;      // Turbulence evaluations (voxels inside an ellipsoid or world run)
    size_t candidateLeaves = 0;    // leaves visited
    uint64_t inCoreBytes = 0;      // the tree's memUsage() (leaves, nodes, masks)
};

// Bake the field at `voxelSize`. `progress` (optional) advances once per candidate leaf.
// Throws Error(Usage) when a density is not finite (names `densityRef`).
BakedGrid bakeGrid(const DensityField& field, double voxelSize, Progress* progress, const SourceRef& densityRef);

// Candidate leaves the bake will visit (for the progress bar's total).
size_t countCandidateLeaves(const DensityField& field, double voxelSize);

} // namespace cloudbake::bake
