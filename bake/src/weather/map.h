// weather/map.h (private to bake/src) — the coverage and cloud-type map of a scene's
// `weather` section: an image read through OpenImageIO (the module map_plugin.cpp, loaded
// on demand), or a procedural fBm pattern of a given mean coverage.
//
// Orientation: the map is seen from above with +x to the right and −z at the top. Pixel
// column i (0 at the left) covers x ∈ area.min.x + [i, i+1)·W/width and row j (0 at the top)
// covers z ∈ area.min.z + [j, j+1)·D/height; each pixel is one constant value (no filtering),
// so a pixel that is 0 stays cloudless to its edge.
#pragma once

#include "cloudbake/format/scene.h"

#include <vector>

namespace cloudbake::bake {

struct WeatherMap {
    int width = 0, height = 0;   // pixels
    std::vector<float> coverage; // red, [0, 1], row-major from the top (−z) row
    std::vector<float> type;     // green, [0, 1] (0: the first template, 1: the last)
    double x0 = 0, z0 = 0, x1 = 0, z1 = 0;  // the area

    int columnOf(double x) const;  // clamped to the map
    int rowOf(double z) const;
    float coverageAt(double x, double z) const { return coverage[size_t(rowOf(z)) * size_t(width) + size_t(columnOf(x))]; }
    float typeAt(double x, double z) const { return type[size_t(rowOf(z)) * size_t(width) + size_t(columnOf(x))]; }
    double mean() const;  // the mean coverage over the area
};

// The map of `w`: its image (Error(Input) when missing or unreadable; Error(Usage) at
// /weather/map when it is not an image, has no pixels, or a coverage or type sample that is
// NaN or outside [0, 1], naming the pixel), or the fBm pattern whose mean is `coverage`.
// Deterministic for the seed (`seedOffset` is --seed).
WeatherMap loadWeatherMap(const format::WeatherSpec& w, uint64_t seedOffset);

// The procedural pattern alone: `cells`² samples of fBm value noise with features of
// `featureSize` metres over the area, shifted and clamped to [0, 1] so that its mean is `mean`
// (within 1e-4), type 0 everywhere.
WeatherMap fbmCoverage(const format::WeatherSpec& w, double mean, uint64_t seed, int cells);

} // namespace cloudbake::bake
