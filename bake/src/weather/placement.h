// weather/placement.h (private to bake/src) — clouds placed from a weather map so that the
// coverage a baked grid shows from above follows the map.
//
// Coverage of a grid seen from above: the fraction of its voxel columns (x, z) that hold any
// density > 0. Each template's footprint is the union of its (varied, scaled, turned)
// ellipsoids projected on x/z, a mesh's box taken as the ellipse around it; the fraction of
// the footprint's columns the thresholded turbulence leaves with density (its fill factor) is
// measured once per template on the density field itself, at the bake's voxel size.
//
// The method: candidates are thrown as darts with a density proportional to the map's
// coverage (rejection: a dart at coverage c is kept with probability c); the template is
// chosen by the type channel (type·(K−1) between templates i and i+1 picks i+1 with the
// fraction's probability). A candidate is refused when its footprint touches a pixel of
// coverage 0 (its centre is in the area, its edge may reach past it), when it is nearer than min_spacing to a cloud placed
// before, and unless it brings the coverage expected over a window around it (its footprint
// grown by its radius) nearer to the map's mean there: expected coverage per raster cell is
// 1 − Π(1 − fill) over the footprints covering it. Placement stops after a run of refusals.
#pragma once

#include "cloudbake/format/input.h"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace cloudbake::bake {

struct WeatherCloud {
    size_t templateIndex = 0;  // into Input::templates
    Vec3 translate;
    double scale = 1.0;
    double rotate_y = 0.0;  // degrees
    uint64_t seed = 0;      // the instance's variation seed
};

struct WeatherPlacement {
    std::vector<WeatherCloud> clouds;
    int64_t asked = 0;         // clouds the map's coverage asks for without overlaps
    double mapMean = 0;        // the map's mean coverage over the area
    double expected = 0;       // the expected coverage of the placed clouds over the area
    std::string summary() const;
};

// Place the weather section's clouds at `voxelSize` (the bake's; it sets the fill factors),
// keeping min_spacing from `placed` (fields' clouds; appended to). `seedOffset` is --seed.
// Deterministic. Fails at /weather/min_spacing when the spacing cannot hold the coverage
// (the expected coverage more than 0.1 below the map's).
WeatherPlacement placeWeather(const format::Input& in, double voxelSize, uint64_t seedOffset,
                              std::vector<std::array<double, 2>>& placed);

} // namespace cloudbake::bake
