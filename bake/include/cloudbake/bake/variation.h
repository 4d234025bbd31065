// cloudbake/bake/variation.h — random variations of a template, Taxén (1999) eq. 2.50–2.55.
//
// Each ellipsoid's centre moves by up to ±position·radius along each axis and each radius
// changes by up to ±radius·radius_i, with random(-1, 1) drawn from the project's seeded
// generator (cloudbake/rng.h), the same on every platform.
#pragma once

#include "cloudbake/format/template.h"
#include "cloudbake/rng.h"

#include <cstdint>
#include <vector>

namespace cloudbake::bake {

using format::Ellipsoid;

struct VariationFactors {
    double position = 0.5;  // thesis value
    double radius = 0.1;    // thesis value
};

// eq. 2.50–2.55 applied to every ellipsoid, in order, from `seed`.
std::vector<Ellipsoid> varyEllipsoids(const std::vector<Ellipsoid>& in, const VariationFactors& f, uint64_t seed);

} // namespace cloudbake::bake
