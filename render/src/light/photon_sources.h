// light/photon_sources.h (private to render/src) — where the multiple-scattering field's
// photons (light/scatter_field.h) start, and how many of them.
//
// The photons start only over the shadows of the occupied regions: world boxes around the
// groups of connected occupied bricks of the lattice. A photon whose line misses them all
// crosses no occupied cell and deposits nothing, so dropping those changes no expectation (a
// grid of small clouds far apart launched nearly all its photons past them). A source point
// is drawn from the boxes' projected rectangles in proportion to their areas; where those
// overlap the point could come from each of them, so its photon's power is divided by how
// many hold it (the sampling density is that count over the rectangles' total area).
#pragma once

#include "light/scatter_lattice.h"
#include "light/scatter_field.h"
#include "cloudbake/vecmath.h"

#include <cstdint>
#include <vector>

namespace cloudbake::render::scatter {

// At most this many source boxes of connected occupied bricks (more: the boxes of
// connected super-bricks, then one box).
constexpr int kMaxSourceBoxes = 256;

// The sources' rectangles on the plane (U, V) normal to a direction and their areas' running
// sums (cdf[k + 1]).
struct Shadows {
    double rect[kMaxSourceBoxes][4];
    double cdf[kMaxSourceBoxes + 1];
};

class PhotonSources {
public:
    PhotonSources(const ScatterLattice& lattice, const FogGridData& grid);

    Vec3 centre;        // of the grid's world box
    double radius = 0;  // half its diagonal
    double reach = 0;   // the start plane's distance from the centre: beyond every source box
    size_t count() const { return mBoxes.size(); }

    // Two unit vectors U, V orthogonal to dir and the grid's world box projected on them
    // (u0, u1, v0, v1 about the centre).
    void projectedRect(const Vec3& dir, Vec3& U, Vec3& V, double r[4]) const;
    void shadows(const Vec3& U, const Vec3& V, Shadows& s) const;
    // A point (u, v) of the rectangles from two numbers in [0, 1); returns how many hold it.
    int pickShadow(const Shadows& s, double a, double b, double& u, double& v) const;
    // The shadows' share of the grid box's projected area, averaged over directions.
    double skyFraction() const;

private:
    struct Box {
        Vec3 c, h;  // world centre and half extents
    };
    BBox3 mWorld;
    std::vector<Box> mBoxes;
};

// The photon budget of one field: how many leave the sun and the sky, and the power of each.
struct PhotonBudget {
    bool sunOn = false, skyOn = false;
    Vec3 sunTravel, sunU, sunV;  // the sun's beam and its plane
    double skyMax = 0;           // the sky's brightest channel
    double skyArea = 0;          // the sky beam's reference area, (2r)²
    uint64_t nSun = 0, nSky = 0;
    // A photon's deposits are relative to its source's unit power: the sun's per unit
    // irradiance (its colour is applied at lookup), the sky's per skyMax·(2r)²·4π/N.
    double sunUnit = 0, skyUnit = 0;
};
// nSlots occupied cells at params.photonsPerCell photons each, clamped, split by the two
// sources' power (at least a quarter each), cut to what reaches the shadows. `sunShadows`
// receives the sun's rectangles.
PhotonBudget planPhotons(const ScatterFieldParams& params, const PhotonSources& sources, size_t nSlots, Shadows& sunShadows);

} // namespace cloudbake::render::scatter
