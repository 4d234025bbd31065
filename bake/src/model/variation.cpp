// Random template variations, Taxén (1999) eq. 2.50–2.55, kept in one piece (variation.h).
#include "model/variation.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>

namespace cloudbake::bake {
namespace {

constexpr uint64_t kVarySalt = 0x76617279ULL;  // "vary"

// Union-find over ellipsoid indices, with path halving.
size_t root(std::vector<size_t>& parent, size_t i)
{
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
}

bool boxesMeet(const Ellipsoid& a, const Ellipsoid& b)
{
    for (size_t k = 0; k < 3; ++k)
        if (std::fabs(a.center[k] - b.center[k]) > a.radii[k] + b.radii[k]) return false;
    return true;
}

// The root of each ellipsoid's group in the overlap graph. Overlapping ellipsoids share a
// point, so their boxes meet: a sweep along x over the boxes finds the candidate pairs
// (templates may hold 100000 ellipsoids; all pairs would be 5·10⁹ tests).
std::vector<size_t> overlapRoots(const std::vector<Ellipsoid>& e)
{
    std::vector<size_t> parent(e.size()), order(e.size());
    std::iota(parent.begin(), parent.end(), size_t(0));
    std::iota(order.begin(), order.end(), size_t(0));
    auto lo = [&](size_t i) { return e[i].center[0] - e[i].radii[0]; };
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return lo(a) < lo(b) || (lo(a) == lo(b) && a < b); });
    std::vector<size_t> active;  // boxes whose x-interval may still meet the next one's
    for (size_t i : order) {
        const double x = lo(i);
        active.erase(std::remove_if(active.begin(), active.end(),
                                    [&](size_t j) { return e[j].center[0] + e[j].radii[0] < x; }),
                     active.end());
        for (size_t j : active)
            if (root(parent, i) != root(parent, j) && boxesMeet(e[i], e[j]) && ellipsoidsOverlap(e[i], e[j]))
                parent[root(parent, i)] = root(parent, j);
        active.push_back(i);
    }
    for (size_t i = 0; i < e.size(); ++i) parent[i] = root(parent, i);
    return parent;
}

// Every group of `want` (overlapGroups of the template) within one group of `varied`.
bool keepsGroups(const std::vector<size_t>& want, const std::vector<Ellipsoid>& varied)
{
    const std::vector<size_t> got = overlapRoots(varied);
    std::vector<size_t> first(want.size(), SIZE_MAX);  // per template group: a varied root
    for (size_t i = 0; i < want.size(); ++i) {
        size_t& r = first[want[i]];
        if (r == SIZE_MAX) r = got[i];
        else if (r != got[i]) return false;
    }
    return true;
}

} // namespace

double overlapRadius(const Ellipsoid& a, const Ellipsoid& b)
{
    double na2 = 0, nb2 = 0;
    for (size_t k = 0; k < 3; ++k) {
        const double d = b.center[k] - a.center[k];
        na2 += (d / a.radii[k]) * (d / a.radii[k]);
        nb2 += (d / b.radii[k]) * (d / b.radii[k]);
    }
    const double na = std::sqrt(na2), nb = std::sqrt(nb2);
    // On the centre line p(t) = c_A + t·d, ‖P_A‖ = t·n_A and ‖P_B‖ = (1 − t)·n_B: equal at
    // t = n_B / (n_A + n_B), where both are n_A·n_B / (n_A + n_B).
    return na + nb > 0 ? na * nb / (na + nb) : 0.0;
}

std::vector<size_t> overlapGroups(const std::vector<Ellipsoid>& ellipsoids)
{
    const std::vector<size_t> roots = overlapRoots(ellipsoids);
    std::vector<size_t> group(ellipsoids.size()), number(ellipsoids.size(), SIZE_MAX);
    size_t next = 0;
    for (size_t i = 0; i < ellipsoids.size(); ++i) {
        if (number[roots[i]] == SIZE_MAX) number[roots[i]] = next++;
        group[i] = number[roots[i]];
    }
    return group;
}

bool keepsGroupsTogether(const std::vector<Ellipsoid>& reference, const std::vector<Ellipsoid>& varied)
{
    return keepsGroups(overlapGroups(reference), varied);
}

std::vector<Ellipsoid> drawVariation(const std::vector<Ellipsoid>& in, const VariationFactors& f, uint64_t seed,
                                     int attempt, double factorScale)
{
    // Attempt 0 is the thesis's variation of the seed, as cloudbake has always drawn it.
    const uint64_t base = mixSeeds(seed, kVarySalt);
    Rng rng(attempt == 0 ? base : mixSeeds(base, uint64_t(attempt)));
    const double position = f.position * factorScale, radius = f.radius * factorScale;
    std::vector<Ellipsoid> out = in;
    for (Ellipsoid& e : out) {
        // eq. 2.50–2.52: x' = x + a·0.5·random(-1, 1), likewise y with b and z with c.
        for (size_t k = 0; k < 3; ++k) e.center[k] += e.radii[k] * position * rng.uniform(-1.0, 1.0);
        // eq. 2.53–2.55: a' = a + a·0.1·random(-1, 1).
        for (size_t k = 0; k < 3; ++k) e.radii[k] += e.radii[k] * radius * rng.uniform(-1.0, 1.0);
    }
    return out;
}

Variation vary(const std::vector<Ellipsoid>& in, const VariationFactors& f, uint64_t seed)
{
    if (!f.connected) return {drawVariation(in, f, seed, 0), 0};
    const std::vector<size_t> want = overlapGroups(in);
    constexpr int kFull = kMaxVariationAttempts / 2;
    for (int k = 0; k < kMaxVariationAttempts; ++k) {
        // Past the first half, smaller and smaller moves: the search always ends near the template.
        const double scale = k < kFull ? 1.0 : double(kMaxVariationAttempts - k) / double(kFull);
        std::vector<Ellipsoid> v = drawVariation(in, f, seed, k, scale);
        if (keepsGroups(want, v)) return {std::move(v), k};
    }
    return {in, kMaxVariationAttempts};
}

} // namespace cloudbake::bake
