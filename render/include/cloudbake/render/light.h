// cloudbake/render/light.h — the light pass (the sun's deep shadow map) and the clouds of a grid.
//
// Light pass: a deep shadow map (Lokovic & Veach 2000) of the whole grid along one
// direction (the sun's; the physical model also makes one straight up for the sky).
//  - In index space (the grid's affine transform maps parallel world rays to parallel index
//    rays), an orthonormal frame (u, v, s) with s = M⁻¹·sunDir normalized. The node box
//    (widened by 2 voxels) is projected on the (u, v) plane and covered with texels of side
//    h = --shadow-step voxels (default 2; larger only if the map would exceed kMaxLightTexels
//    texels or about kMaxLightSamples samples).
//  - From each texel centre, on a plane beyond the box on the sun's side, a ray is marched
//    away from the sun with the eye rays' hierarchical DDA (traversal.h): samples on the
//    fixed lattice t_k = (k + ½)·h, only inside the spans of leaves and active tiles, so the
//    cost is the number of samples in occupied leaves — close to linear in active voxels,
//    and empty space costs one DDA step per empty node.
//  - The texel stores its optical depth τ(t) = κ Σ_{j<k} ρ_j·Δs (Δs = h in world units along
//    the sun ray), piecewise linear between lattice boundaries t = k·h, as runs ("segments")
//    of consecutive samples; between runs τ is constant. Rows of texels are built in
//    parallel (TBB), each row into its own arrays, so the bytes do not depend on threads.
//  - Lookup τ(p) at an index point p: bilinear over the four texels around p's projection,
//    each texel's τ at p's depth (binary search over its runs). The sun transmittance is
//    T_sun(p) = exp(−τ(p)). Points outside the map see τ = 0.
// Bias: the density at p itself is integrated (τ includes the sample's own half step,
// i.e. light reaching p, not light leaving it) — a slab of depth L above p gives exactly
// κρL once the probe lies below the slab and its trilinear ramp.
//
// Clouds (for eq. 3.20's alt, 0 at the bottom of each cloud and 1 at its top): per baked
// instance when the grid has cloudbake's `cloudbake_instance_boxes` metadata (a leaf goes
// to the instance whose world box holds the centre of its active voxels, the nearest box
// centre when several do); otherwise, and for leaves in no box, the leaves holding active
// voxels grouped by 26-connectivity of leaves (two leaves that touch, even at a corner, are
// one cloud). Each cloud's box is the box of its active voxels, widened
// by one voxel and transformed corner by corner as FogGrid::worldBBox, whatever else the
// grid holds (a cloud's look does not depend on the other clouds of the file). A leaf with
// no active voxel goes to the cloud of an active leaf it touches; only samples in active
// tiles, or in leaves touching no cloud, use the grid's box.
#pragma once

#include "cloudbake/render/grid_io.h"
#include "cloudbake/vecmath.h"

#include <cstdint>
#include <memory>
#include <vector>

namespace cloudbake::render {

// Bounds of one light pass: texels, and samples (4 bytes each). Beyond them the texel side
// and step grow (the summary line reports the texel side used).
constexpr double kMaxLightTexels = 64.0 * 1024 * 1024;
constexpr double kMaxLightSamples = 4e7;

class LightPass {
public:
    struct Stats {
        double seconds = 0;
        uint64_t bytes = 0;
        uint64_t samples = 0;
        int width = 0, height = 0;  // texels
        double texel = 0;           // texel side, voxels
    };

    // Build the map along `towardsLight` (world, towards the light; not zero) with extinction
    // κ per world unit. Throws Error(Usage) for a zero or non-finite direction.
    LightPass(const FogGrid& grid, const Vec3& towardsLight, double kappa, double stepVoxels, int threads);
    ~LightPass();
    LightPass(const LightPass&) = delete;
    LightPass& operator=(const LightPass&) = delete;

    // Optical depth towards the light from an index-space point (κ included); ≥ 0, finite.
    double opticalDepth(const Vec3& indexPos) const;
    double transmittance(const Vec3& indexPos) const;
    // The bilinear mean of the four texels' transmittances e^{−τ}, not e^{−(bilinear τ)}: the
    // mean of the light over the texel's footprint. Where a cloud's edge passes between the
    // texels (a silver lining's rim: one texel's sun ray through the cloud, its neighbour's
    // past it) e^{−mean τ} is far below the mean light (Jensen's inequality). The physical
    // model's single scattering looks its sun up so.
    double meanTransmittance(const Vec3& indexPos) const;
    // Take lookups in `lookups`' index space from now on (the pass was built on `built`, a
    // coarser level of detail of the same grid: marcher.h, LevelsOfDetail).
    void lookUpFrom(const FogGrid& built, const FogGrid& lookups);
    const Stats& stats() const { return mStats; }

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
    Stats mStats;
};

// The clouds of a grid (see above): per leaf of the tree its cloud, per cloud its world y range.
struct CloudBoxes {
    std::vector<int32_t> leafCloud;  // per leaf index of the FogTree: cloud id, −1 when it holds no active voxel
    std::vector<double> yMin, yInv;  // per cloud: alt = (y − yMin)·yInv
    double gridYMin = 0, gridYInv = 0;  // the grid's box (active tiles, samples outside clouds)
    size_t count() const { return yMin.size(); }
};
CloudBoxes findClouds(const FogGrid& grid);

} // namespace cloudbake::render
