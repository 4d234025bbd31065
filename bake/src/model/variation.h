// model/variation.h — random variations of a template, Taxén (1999) eq. 2.50–2.55,
// redrawn until the varied ellipsoids still form one body.
//
// Each ellipsoid's centre moves by up to ±position·radius along each axis and each radius
// changes by up to ±radius·radius_i, with random(-1, 1) drawn from the project's seeded
// generator (cloudbake/rng.h), the same on every platform.
//
// Eq. 2.50–2.55 move every ellipsoid on its own, so a tower can float off its base. With
// `connected` (the template key variation.connected, default true) a draw whose overlap
// graph (below) falls apart where the template's holds together is drawn again from the
// same seed; `connected: false` gives the thesis's plain first draw.
//
// Overlap (conservative: it never calls two disjoint ellipsoids overlapping): ellipsoids
// A and B with centres c_A, c_B and radii r_A, r_B overlap when the segment between their
// centres has a point inside both at normalized radius ≤ kOverlapDepth of each:
//   n_A = ‖(c_B − c_A) / r_A‖, n_B = ‖(c_B − c_A) / r_B‖ (component-wise division),
//   r*  = n_A·n_B / (n_A + n_B)  (the normalized radius where the two are equal),
//   overlap ⇔ r* ≤ kOverlapDepth.
// For spheres r* ≤ 1 is exact intersection; 0.8 asks for a neck where eq. 2.48's threshold
// is at most 0.8ⁿ of its boundary value (0.64 t_B for n = 2), thick enough to survive the
// threshold in the baked grid (tests/bake/connected_test.cpp bakes it to check).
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
    bool connected = true;  // redraw a variation that tears the cloud apart
};

// The largest normalized radius of the shared point on the centre line (see above).
constexpr double kOverlapDepth = 0.8;
// Draws tried before giving up on a connected variation: the first half with the full
// factors, the second half with factors shrinking linearly towards 0; after the last the
// template's own ellipsoids are used (trivially as connected as the template).
constexpr int kMaxVariationAttempts = 64;

// r* of the two ellipsoids (0 when the centres coincide): they overlap when r* ≤ kOverlapDepth.
double overlapRadius(const Ellipsoid& a, const Ellipsoid& b);
inline bool ellipsoidsOverlap(const Ellipsoid& a, const Ellipsoid& b) { return overlapRadius(a, b) <= kOverlapDepth; }

// The connected groups of the overlap graph: one group index per ellipsoid, numbered
// 0, 1, ... in order of first appearance.
std::vector<size_t> overlapGroups(const std::vector<Ellipsoid>& ellipsoids);

// True when every group of `reference`'s overlap graph stays within one group of
// `varied`'s (same ellipsoids, in order): the variation tears nothing apart.
bool keepsGroupsTogether(const std::vector<Ellipsoid>& reference, const std::vector<Ellipsoid>& varied);

// One plain draw of eq. 2.50–2.55 (attempt 0 is the thesis's variation of `seed`; attempt
// k > 0 draws from a seed mixed with k), with both factors multiplied by `factorScale`.
std::vector<Ellipsoid> drawVariation(const std::vector<Ellipsoid>& in, const VariationFactors& f, uint64_t seed,
                                     int attempt, double factorScale = 1.0);

struct Variation {
    std::vector<Ellipsoid> ellipsoids;
    int attempt = 0;  // which draw was kept; kMaxVariationAttempts: none, the template itself
};

// eq. 2.50–2.55 applied to every ellipsoid, in order, from `seed`; with f.connected the
// first draw that keeps the template's groups together (see above). Deterministic.
Variation vary(const std::vector<Ellipsoid>& in, const VariationFactors& f, uint64_t seed);
inline std::vector<Ellipsoid> varyEllipsoids(const std::vector<Ellipsoid>& in, const VariationFactors& f, uint64_t seed)
{
    return vary(in, f, seed).ellipsoids;
}

} // namespace cloudbake::bake
