// cloudbake/bake/variation.h — random variations of a template, Taxén (1999) eq. 2.50–2.55.
//
// Each ellipsoid's centre moves by up to ±position·radius along each axis and each radius
// changes by up to ±radius·radius_i, with random(-1, 1) drawn from a seeded generator that
// is the same on every platform (SplitMix64, not std::uniform_real_distribution, whose
// output is implementation-defined).
#pragma once

#include "cloudbake/bake/template.h"

#include <cstdint>
#include <vector>

namespace cloudbake::bake {

// SplitMix64 (Steele, Lea, Flood 2014): tiny, fast, identical everywhere.
class Rng {
public:
    explicit Rng(uint64_t seed) : mState(seed) {}
    uint64_t next();
    // Uniform in [lo, hi).
    double uniform(double lo, double hi);

private:
    uint64_t mState;
};

// Mix two 64-bit values into one well-distributed seed (order matters).
uint64_t mixSeeds(uint64_t a, uint64_t b);

struct VariationFactors {
    double position = 0.5;  // thesis value
    double radius = 0.1;    // thesis value
};

// eq. 2.50–2.55 applied to every ellipsoid, in order, from `seed`.
std::vector<Ellipsoid> varyEllipsoids(const std::vector<Ellipsoid>& in, const VariationFactors& f, uint64_t seed);

} // namespace cloudbake::bake
