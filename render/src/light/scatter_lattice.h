// light/scatter_lattice.h (private to render/src) — the coarse lattice the multiple-scattering
// field (light/scatter_field.h) is solved on: its cells over the grid's node box, each
// occupied cell's σ_t majorant and density mass, and the bricks of 4³ and super-bricks of 16³
// cells that tell a photon where it may jump across empty air.
#pragma once

#include "cloudbake/render/grid_io.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace cloudbake::render::scatter {

struct ScatterLattice {
    double origin[3] = {0, 0, 0};  // index position of the lattice's corner
    double cell = 1, invCell = 1;  // cell side in voxels, and its inverse
    int n[3] = {0, 0, 0};          // cells per axis
    int nb[3] = {0, 0, 0};         // bricks of 4³ cells per axis
    int ns[3] = {0, 0, 0};         // super-bricks of 16³ cells per axis
    // Per cell, in brick order (slotIndex): its slot in slotMaj/slotMass, or −1 (no density
    // near it). By bricks of 4³ cells: a photon's or an eye ray's next cell is mostly in the
    // same brick, where a row-major layout would miss the cache at nearly every step.
    std::vector<int32_t> slot;
    std::vector<uint8_t> brickFull, superFull;  // which (super-)bricks hold an occupied cell
    // Per brick: the cell box (x0, y0, z0, x1, y1, z1) of its occupied cells; x1 < 0 if none.
    std::vector<std::array<int, 6>> brickBox;
    std::vector<float> slotMaj;   // per slot: the largest density within a voxel of the cell
    std::vector<float> slotMass;  // per slot: Σ ρ of the voxels' trilinear tents in the cell

    size_t slots() const { return slotMaj.size(); }
    int cellOf(double p, int a) const { return std::min(n[a] - 1, std::max(0, int(std::floor((p - origin[a]) * invCell)))); }
    size_t slotIndex(int x, int y, int z) const
    {
        const size_t brick = (size_t(x >> 2) * size_t(nb[1]) + size_t(y >> 2)) * size_t(nb[2]) + size_t(z >> 2);
        return brick * 64 + size_t(((x & 3) << 4) | ((y & 3) << 2) | (z & 3));
    }
    size_t brickIndex(int x, int y, int z) const { return (size_t(x >> 2) * size_t(nb[1]) + size_t(y >> 2)) * size_t(nb[2]) + size_t(z >> 2); }
    size_t superIndex(int x, int y, int z) const { return (size_t(x >> 4) * size_t(ns[1]) + size_t(y >> 4)) * size_t(ns[2]) + size_t(z >> 4); }
};

// The lattice over the grid's node box widened by 2 voxels (what the eye rays sample), its
// cells' majorants and masses summed over the leaves on `threads` threads (0: all), the
// same for any thread count. No slots when the grid holds no density.
ScatterLattice buildScatterLattice(const FogGridData& grid, int threads);

} // namespace cloudbake::render::scatter
