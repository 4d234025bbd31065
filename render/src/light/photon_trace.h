// light/photon_trace.h (private to render/src) — the multiple-scattering field's solve: every
// photon of a PhotonBudget random-walked through the grid (light/scatter_field.h), its
// deposits summed per occupied lattice cell.
//
// A photon walks the lattice cell by cell (a DDA; empty bricks and super-bricks in one jump)
// and inside an occupied cell by delta tracking (Woodcock) through the full-resolution
// trilinear density against the cell's majorant. A real collision scatters with the phase
// function and weights the photon by the albedo; the walk ends when it leaves the lattice or
// after kMaxScatterings scatterings. Every tentative collision deposits w·ρ(x)/ρ_maj times the
// SH basis of the photon's direction of travel (sun photons only once they have scattered).
#pragma once

#include "light/photon_sources.h"
#include "light/scatter_field.h"
#include "light/scatter_lattice.h"
#include "cloudbake/render/grid_io.h"

#include <cstdint>
#include <vector>

namespace cloudbake::render::scatter {

struct PhotonDeposits {
    // Per slot kAcc sums in fixed point (scatter_math.h): the sun's SH, the sky's SH, the
    // sky's RGB band 0.
    std::vector<int64_t> acc;
    uint64_t photons = 0, collisions = 0;
};

// The same sums for any thread count: a photon's random numbers come from its index, and
// integer addition is associative.
PhotonDeposits tracePhotons(const FogGrid& grid, const ScatterFieldParams& params, const ScatterLattice& lattice,
                            const PhotonSources& sources, const PhotonBudget& budget, const Shadows& sunShadows);

} // namespace cloudbake::render::scatter
