// tiles/tiles.h — a bake cut into N tiles, for clusters (`cloudbake SCENE --tile I/N`,
// `cloudbake plan`, `cloudbake merge`).
//
// The layout: the field's index box, seen from above (x/z; a tile holds every y), is cut
// into nx × nz tiles (nx·nz = N, the pair that makes the tiles closest to square) along
// block boundaries: blocks of 128³ voxels, the span of OpenVDB's lower internal node, so
// that no internal node below the root's children is split between two tiles (a smaller
// power of two, down to the 8³ leaf, when the scene is too narrow for N tiles of 128, or
// when 128-voxel cuts leave a tile more than 25 % above an even share).
// The cuts balance the estimated active voxels: x first into nx slabs, then each slab along
// z. The outer tiles reach to infinity, so every voxel lies in exactly one tile. The layout
// is a pure function of the field, the voxel size and N: every task of an array job
// computes the same one.
//
// A tile bakes exactly the leaves of the whole bake whose origin lies in its box, with the
// same values (a voxel's density depends only on its position and the instances, and each
// instance keeps its own seed), so the tiles' union is the whole grid, leaf for leaf.
#pragma once

#include "cloudbake/bake/baker.h"

#include <cstdint>
#include <string>
#include <vector>

namespace cloudbake::bake {

// --tile I/N: tile I (1-based) of N.
struct TileSpec {
    int index = 0, count = 0;
};

// Parse "I/N" (1 ≤ I ≤ N ≤ kMaxTiles); anything else is Error(Usage) naming `flag`.
TileSpec parseTileSpec(const std::string& text, const std::string& flag = "--tile");

constexpr int kMaxTiles = 100000;

// The largest and smallest block a layout cuts at, in voxels per side.
constexpr int64_t kTileBlockMax = 128;  // OpenVDB's lower internal node (16 leaves)
constexpr int64_t kTileBlockMin = 8;    // one leaf

struct TileLayout {
    int count = 1, nx = 1, nz = 1;
    int64_t block = kTileBlockMax;           // voxels per block side
    std::vector<int64_t> xCuts;              // nx − 1 inner cuts, voxel index (multiples of block)
    std::vector<std::vector<int64_t>> zCuts; // per x slab, nz − 1 inner cuts

    // Tile `index` (1-based; x slab major, then z): its x/z index box [lo, hi); the outer
    // sides are unbounded (kUnbounded).
    TileBox box(int index) const;
    // "x [-inf, 256) z [128, +inf)" in voxels, and the same in world units.
    std::string describe(int index, double voxelSize) const;
    // The cuts as text, for the metadata ("8 2x4 block 128 x 256 z 0,128|...").
    std::string text() const;
};

// The layout of `count` tiles over the field. Error(Usage) naming `flag` when the scene is
// too small for that many (it says how many fit).
TileLayout layoutTiles(const DensityField& field, double voxelSize, int count, const std::string& flag = "--tile");

// What one tile (or, with no box, the whole bake) will cost: estimateBake's numbers clipped
// to the box, and the memory, CPU time and file size they imply.
struct TileCost {
    BakeEstimate estimate;
    double memoryBytes = 0;   // peak resident memory of the task (the process, the leaves)
    double cpuSeconds = 0;    // CPU time of the bake and the write
    double fileBytes = 0;     // the .vdb
};
TileCost estimateTileCost(const DensityField& field, double voxelSize, const TileBox* box, bool half);

// The identity of a bake, for refusing tiles of different bakes in one set: a hash of the
// cloudbake version, the input with every template as resolved (format::toJson), the seed
// option, the voxel size and the half flag. 16 hex digits.
std::string bakeIdentity(const BakeInput& input, std::optional<int64_t> seed, double voxelSize, bool half);

} // namespace cloudbake::bake
