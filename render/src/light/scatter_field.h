// light/scatter_field.h (private to render/src) — the physical model's multiply
// scattered light: everything but the sun's single scattering, solved once per render.
//
// What the eye rays of --lighting physical in-scatter at a sample x towards the eye (ω_o,
// the direction light travels to reach the eye):
//     L_in(x, ω_o) = E_sun·p(ω_sun·ω_o)·e^{−τ_sun(x)}   (exact single scattering: the sun pass)
//                  + L_ms(x, ω_o)                         (this field)
// L_ms is the light that has scattered at least once before (the sun's orders ≥ 2 as the eye
// sees them) plus all the sky's light, direct or scattered. It is estimated by a forward
// Monte Carlo photon trace (Jensen & Christensen 1998, volumetric photon maps) on a coarse
// lattice over the grid:
//  - Photons leave the sun (a parallel beam, power E_sun·A/N each, start points on a 2D
//    Kronecker sequence) and the sky (a direction uniform on the sphere, a parallel beam seen
//    from it, power L_sky·A·4π/N). A beam covers only the shadows of the occupied regions (the
//    world boxes of connected occupied bricks of the lattice, A the sum of their projected
//    rectangles; a point where k of them overlap carries 1/k of the power): a photon that misses
//    them all could deposit nothing. The budget is the one a beam over the whole grid's box
//    would get, times the shadows' share of that box's (so as many reach the clouds). They
//    random-walk through
//    the full-resolution trilinear density by delta tracking (Woodcock) with a majorant per
//    lattice cell (the largest value of the leaves within a voxel of it). A real collision
//    scatters with the true phase function (Henyey-Greenstein, or Cornette-Shanks by
//    rejection from it) and weights the photon by the albedo; a walk ends when the photon
//    leaves the lattice or after kMaxScatterings scatterings (Cycles' volume bounce limit).
//  - Every tentative collision deposits the expected collision weight w·ρ(x)/ρ_maj into the
//    cell's radiance field as real spherical harmonics of bands 0 to 3 of the photon's travel
//    direction (a collision estimator of σ_t·L; sun photons only after their first real
//    scattering: the unscattered beam is the sun pass's). Band 1 alone (the P1 flux term)
//    was 31 % too bright on a cube of optical depth 2: the low orders behind a forward-peaked
//    phase function need the higher bands. Each voxel's σ_t mass is spread over the cells its
//    trilinear tent reaches, and the field is divided by it: the density-weighted mean
//    radiance that in-scattering at a cell's density sees. A mass-weighted 1-2-1 filter
//    smooths the photon noise of optically thin cells (thick ones keep their own values).
//  - Lookup: trilinear over the eight cells around x, each weighted also by its density
//    mass (cells outside the cloud drop out, so the cloud's edge does not average in the
//    light of the empty air beside it), then in-scattering towards ω_o by Funk–Hecke: band l
//    times the phase function's Legendre moment a_l (g^l for Henyey–Greenstein), evaluated
//    at ω_o, clamped at 0.
// The code: the lattice in light/scatter_lattice.h, the photon sources and budget in
// light/photon_sources.h, the walks in light/photon_trace.h, their numbers in
// light/scatter_math.h; the cells and the lookup here.
// Deterministic for any thread count: every photon's random numbers come from its index,
// and deposits, like the cells' density mass (summed over the leaves in parallel), are
// summed in 64-bit fixed point (integer addition is associative).
#pragma once

#include "cloudbake/format/scene.h"
#include "cloudbake/render/grid_io.h"
#include "cloudbake/vecmath.h"

#include <cstdint>
#include <vector>

namespace cloudbake::render {

// The field's angular resolution: real spherical harmonics of bands 0 .. kShBands − 1.
constexpr int kShBands = 4;
constexpr int kShCoeffs = kShBands * kShBands;

struct ScatterFieldParams {
    Vec3 sunDir;         // unit, towards the sun (world)
    Vec3 sunIrradiance;  // sun colour × strength; zero: no sun photons
    format::Background background;
    double kappa = 0.01, albedo = 1.0, g = 0.0;
    format::PhaseFunction phase = format::PhaseFunction::HenyeyGreenstein;
    int threads = 0;
    // Photons per occupied lattice cell (their total is then clamped, ScatterField::Stats).
    double photonsPerCell = 16.0;
};

class ScatterField {
public:
    struct Stats {
        double seconds = 0;
        uint64_t bytes = 0;
        uint64_t photons = 0, collisions = 0;
        int nx = 0, ny = 0, nz = 0;
        size_t cells = 0;  // occupied
        double cell = 0;   // cell side, voxels
    };
    ScatterField(const FogGrid& grid, const ScatterFieldParams& params);

    // What a lookup needs of ω_o (world, unit: the direction the light travels to the eye,
    // minus the eye ray's direction): the SH basis there times the phase's moments. Once per ray.
    struct Direction {
        double y[kShCoeffs];
    };
    Direction direction(const Vec3& towardsEye) const;
    // L_ms (above) at an index-space point towards the Direction's ω_o. RGB radiance, ≥ 0.
    Vec3 inscatter(const Vec3& indexPos, const Direction& towardsEye) const;
    const Stats& stats() const { return mStats; }

private:
    // One occupied cell: its σ_t mass and the density-weighted sums (already normalized:
    // mass × fluence), sun (times the sun's colour at lookup) and sky (RGB).
    struct Cell {
        float mass;
        float sun[kShCoeffs];  // ∫ L(ω) Y_lm(ω) dω per unit sun irradiance
        float sky[kShCoeffs];  // the same of the sky's mean channel
        float skyRgb[3];       // the sky's band 0 per channel (its colour)
    };
    double mOrigin[3] = {0, 0, 0};  // index position of the lattice's corner
    double mInvCell = 1;
    int mN[3] = {0, 0, 0};
    // Per lattice cell: its Cell, or −1 (no density near it). Stored by bricks of 4³ cells
    // (256 bytes, four cache lines): a photon's or an eye ray's next cell is mostly in the
    // same brick, where a row-major layout would miss the cache at nearly every step.
    std::vector<int32_t> mSlot;
    int mNb[3] = {0, 0, 0};  // bricks per axis
    size_t slotIndex(int x, int y, int z) const
    {
        const size_t brick = (size_t(x >> 2) * size_t(mNb[1]) + size_t(y >> 2)) * size_t(mNb[2]) + size_t(z >> 2);
        return brick * 64 + size_t(((x & 3) << 4) | ((y & 3) << 2) | (z & 3));
    }
    std::vector<Cell> mCells;
    Vec3 mSunColor;
    double mMoment[kShBands] = {1, 0, 0, 0};  // the phase function's Legendre moments
    bool mEmpty = true;
    Stats mStats;
    // The deposits of the photon trace (light/photon_trace.h) as the cells' radiance sums.
    void setCells(const std::vector<int64_t>& acc, const std::vector<float>& slotMass, double sunUnit, double skyUnit, double kappa,
                  double voxelVolume);
    // The mass-weighted 1-2-1 filter over the cells (optically thick ones keep their own).
    void smooth(double cell, double kappa, double voxelVolume, int threads);
};

} // namespace cloudbake::render
