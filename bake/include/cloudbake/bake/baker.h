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
#include <vector>

namespace cloudbake { class Progress; }

namespace cloudbake::bake {

// An x/z box of voxel indices, [lo, hi) along x (0) and z (1), every y: the part of the
// grid one tile bakes (tiles.h). A side at ±kUnbounded is open.
constexpr int64_t kUnbounded = INT64_MAX;
struct TileBox {
    int64_t lo[2] = {-kUnbounded, -kUnbounded}, hi[2] = {kUnbounded, kUnbounded};
    // Whether a voxel index along axis a (0: x, 1: z) lies inside.
    bool holds(int a, int64_t v) const { return v >= lo[a] && v < hi[a]; }
};

// What a bake will cost, computed from the ellipsoids alone, before anything is allocated.
struct BakeEstimate {
    double activeVoxels = 0;     // Σ (4/3)π·a·b·c / voxel³ and each mesh's volume / voxel³ (upper bound; overlaps counted twice)
    double bboxVoxels = 0;       // voxels in the union's index bounding box
    double candidateVoxels = 0;  // Σ voxels of the leaf boxes around each ellipsoid (work bound)
    double meshVoxels = 0;       // Σ voxels of the meshes' SDFs (their boxes and a leaf around)
    std::array<int64_t, 3> indexMin{}, indexMax{};  // index bounding box (inclusive; clamped to ±2^62)
};

// With `clip`, only the part in that box: each ellipsoid's volume is cut by integrating its
// chord along y over a grid of points of its x/z footprint, and the leaf boxes are clipped.
BakeEstimate estimateBake(const DensityField& field, double voxelSize, const TileBox* clip = nullptr);

// Ellipsoid e's footprint seen from above: kFootprintSamples² points (world x, world z, w) on a
// grid over its x/z box, each weighted by its chord along y, the weights scaled to sum to its
// volume in voxels, (4/3)π·a·b·c / voxel³. The estimates of a tile and the tile layout
// integrate it.
constexpr int kFootprintSamples = 32;
std::vector<std::array<double, 3>> footprintSamples(const FieldEllipsoid& e, double voxelSize);

// The memory a bake of that estimate may allocate (every candidate leaf and its task entry,
// the meshes' SDFs):
// what the limit check refuses past half of the machine's memory.
double bakeMemoryBytes(const BakeEstimate& e);

// Refuse a bake before allocation: coordinates beyond OpenVDB's 32-bit index space
// (Error(Usage) via `voxelRef`: the voxel size is tiny relative to the cloud), or an estimate
// past `maxVoxels` (Error(Limit), the estimate in the message).
void checkBakeLimits(const BakeEstimate& e, double voxelSize, uint64_t maxVoxels, const SourceRef& voxelRef);

// Only the first part of checkBakeLimits: indices within OpenVDB's range, a usable voxel size
// (Error(Usage) via `voxelRef`). For a plan, which bakes nothing.
void checkBakeIndexRange(const BakeEstimate& e, double voxelSize, const SourceRef& voxelRef);

struct BakedGrid {
    std::shared_ptr<void> grid;  // openvdb::FloatGrid (opaque here)
    // openvdb::Vec3SGrid "velocity" (m/s, world), the density's topology and a shell beyond; null unless asked for.
    std::shared_ptr<void> velocity;
    uint64_t activeVoxels = 0;
    std::array<int64_t, 3> activeMin{}, activeMax{};  // active index bbox (inclusive), 0 when empty
    double voxelSize = 0;
    size_t leafCount = 0;
    uint64_t noisePoints = 0;      // Turbulence evaluations (voxels inside an ellipsoid or world run)
    size_t candidateLeaves = 0;    // leaves visited
    uint64_t inCoreBytes = 0;      // the tree's memUsage() (leaves, nodes, masks)
};

// Bake the field at `voxelSize`. `progress` (optional) advances once per candidate leaf.
// Throws Error(Usage) when a density is not finite (names `densityRef`). With `tile`, only
// the leaves whose origin lies in that box (a tile's boundaries are multiples of 8, so a
// leaf is wholly in one tile): the same leaves, with the same values, as the whole bake has there.
// With `velocity`, also the velocity grid: Vec3SGrid "velocity", class unknown, vector type
// VEC_CONTRAVARIANT_RELATIVE (OpenVDB's tools' convention for velocity), not staggered; at each
// active density voxel the density-weighted mean of the contributing ellipsoids' velocities
// (density.h, FieldEllipsoid::velocityAt), and active beyond the density too: on a shell of
// one frame's largest displacement at `fps` (1 to 16 voxels), where each voxel carries the
// velocity of the ellipsoid that owns it (bake/src/bake/velocity_shell.h). A tile evaluates
// the density of the leaves within that reach of its box as well, so its shell is the whole
// bake's there.
// With `arenaBuffers`, the density leaves' value arrays come from a huge-page arena that the
// returned grid owns (bake/src/bake/leaf_arena.h): for a process whose operator new[] is not
// the cloudbake executable's (the executable serves them from huge pages itself); the grid
// must then be destroyed only through BakedGrid's pointer.
BakedGrid bakeGrid(const DensityField& field, double voxelSize, Progress* progress, const SourceRef& densityRef,
                   const TileBox* tile = nullptr, bool velocity = false, double fps = 24.0, bool arenaBuffers = false);

// Candidate leaves the bake will visit (for the progress bar's total).
size_t countCandidateLeaves(const DensityField& field, double voxelSize, const TileBox* tile = nullptr);

} // namespace cloudbake::bake
