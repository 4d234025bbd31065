// The bake's plan (plan.cpp): its candidate leaves in a fixed order and the evaluation of one
// leaf, which the bake into an OpenVDB tree (baker.cpp) runs in parallel; the values of a leaf
// depend on nothing but the leaf, so the grid is the same for any thread count.
// Internal to cloudbake::bake; no OpenVDB.
#pragma once

#include "cloudbake/bake/baker.h"

#include <array>
#include <cstdint>
#include <vector>

namespace cloudbake::bake {

// sizeof(openvdb::FloatTree::LeafNodeType) in OpenVDB 10 (its values are on the heap besides):
// what a leaf costs in the memory estimate (checked in baker.cpp).
constexpr size_t kLeafNodeBytes = 96;

// An 8³ leaf the bake evaluates: its first voxel and the ellipsoids that may touch it.
struct LeafTask {
    std::array<int32_t, 3> origin;
    std::vector<uint32_t> ellipsoids;  // ascending
};

// Candidate leaves with the ellipsoids that may touch them, sorted by origin (x, then y, then
// z: a fixed order); with `tile`, only the leaves whose origin lies in it.
std::vector<LeafTask> listLeaves(const DensityField& field, double voxelSize, const TileBox* tile);

struct LeafValues {
    uint64_t evaluated = 0;  // Turbulence evaluations
    uint32_t active = 0;     // voxels with density > 0
    bool nonFinite = false;  // some density was NaN or Inf (left inactive, 0)
};

// The leaf's 512 densities in OpenVDB's leaf order (offset 64·x + 8·y + z) into `values`, and
// its active mask (density > 0; NodeMask<3>'s words) into `mask`; inactive voxels get 0, the
// background.
// With `velocity` (3·512 floats), the velocity grid's values too (DensityField::densityLeaf),
// (0, 0, 0) wherever the density is inactive.
LeafValues evaluateLeaf(const DensityField& field, const LeafTask& task, double voxelSize, float* values, uint64_t* mask,
                        float* velocity = nullptr);

} // namespace cloudbake::bake
