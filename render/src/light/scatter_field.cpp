// The physical model's multiply scattered light field: light/scatter_field.h.
#include "light/scatter_field.h"

#include "integrators/traversal.h"
#include "volume/fog_tree.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/shading.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <climits>
#include <cstring>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>

namespace cloudbake::render {

namespace {

constexpr double kPi = 3.14159265358979323846;
// Cycles' volume bounce limit of the references: a photon scatters at most this often
// (the eye sample's in-scattering is one more bounce).
constexpr int kMaxScatterings = 511;
// The lattice: cells of at least kMinCell voxels, about kTargetCells of them holding
// density (the photon budget is spread over those), at most kMaxLatticeCells in the box.
constexpr double kMinCell = 2.0;
constexpr double kTargetCells = 24576.0;
constexpr double kMaxLatticeCells = double(1 << 24);
constexpr double kMinTentative = 2.0;
constexpr double kMinPhotons = 32768.0, kMaxPhotons = 524288.0;
// Fixed point of the deposits: a photon's relative weight (≤ 1) times ρ/ρ_maj (≤ 1) in
// units of 2^-32; a cell can take 2^31 full deposits before its sum could overflow.
constexpr double kFixed = 4294967296.0;
// Fixed point of the cells' density mass (a cell of 6³ voxels of density 100 is far within).
constexpr double kMassFixed = 268435456.0;
// The photon sources: at most this many boxes of connected occupied bricks (more: the
// boxes of connected super-bricks, then one box).
constexpr int kMaxSourceBoxes = 256;
// Per cell: the sun's and the sky's (mean channel) SH coefficients, the sky's RGB band 0.
constexpr int kAcc = 2 * kShCoeffs + 3;

// splitmix64 as a stream: one per photon, seeded by its index, so that no photon's numbers
// depend on which thread traces it or in what order.
struct Rng {
    uint64_t s;
    explicit Rng(uint64_t seed) : s(seed * 0xD1342543DE82EF95ULL + 0x2545F4914F6CDD1DULL) {}
    double next()
    {
        s += 0x9E3779B97F4A7C15ULL;
        uint64_t z = s;
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
        z ^= z >> 31;
        return double(z >> 11) * (1.0 / 9007199254740992.0);
    }
};

double frac(double x) { return x - std::floor(x); }

// The real spherical harmonics of bands 0 .. 3 at a unit direction (Sloan 2008's constants).
void shBasis(const Vec3& d, double y[kShCoeffs])
{
    static_assert(kShCoeffs == 16, "bands 0 to 3");
    const double x = d.x, yy = d.y, z = d.z;
    const double x2 = x * x, y2 = yy * yy, z2 = z * z;
    y[0] = 0.28209479177387814;
    y[1] = -0.48860251190291992 * yy;
    y[2] = 0.48860251190291992 * z;
    y[3] = -0.48860251190291992 * x;
    y[4] = 1.0925484305920792 * x * yy;
    y[5] = -1.0925484305920792 * yy * z;
    y[6] = 0.31539156525252005 * (3.0 * z2 - 1.0);
    y[7] = -1.0925484305920792 * x * z;
    y[8] = 0.54627421529603959 * (x2 - y2);
    y[9] = -0.59004358992664352 * yy * (3.0 * x2 - y2);
    y[10] = 2.8906114426405538 * x * yy * z;
    y[11] = -0.45704579946446572 * yy * (5.0 * z2 - 1.0);
    y[12] = 0.3731763325901154 * z * (5.0 * z2 - 3.0);
    y[13] = -0.45704579946446572 * x * (5.0 * z2 - 1.0);
    y[14] = 1.4453057213202769 * z * (x2 - y2);
    y[15] = -0.59004358992664352 * x * (x2 - 3.0 * y2);
}

// Two unit vectors orthogonal to n and to each other (Duff et al. 2017).
void basis(const Vec3& n, Vec3& a, Vec3& b)
{
    const double sign = std::copysign(1.0, n.z);
    const double p = -1.0 / (sign + n.z), q = n.x * n.y * p;
    a = Vec3{1.0 + sign * n.x * n.x * p, sign * q, -sign * n.x};
    b = Vec3{q, sign + n.y * n.y * p, -n.y};
}

// A new direction of travel after scattering from `in` with the phase function.
Vec3 samplePhase(format::PhaseFunction f, double g, const Vec3& in, Rng& rng)
{
    double mu;
    for (;;) {
        const double xi = rng.next();
        if (std::fabs(g) < 1e-4) {
            mu = 1.0 - 2.0 * xi;
        } else {
            const double s = (1.0 - g * g) / (1.0 - g + 2.0 * g * xi);
            mu = (1.0 + g * g - s * s) / (2.0 * g);
        }
        mu = std::min(1.0, std::max(-1.0, mu));
        // Cornette-Shanks is Henyey-Greenstein times (1 + μ²) up to a constant: accept with
        // probability (1 + μ²)/2.
        if (f != format::PhaseFunction::CornetteShanks || 2.0 * rng.next() < 1.0 + mu * mu) break;
    }
    const double phi = 2.0 * kPi * rng.next();
    const double st = std::sqrt(std::max(0.0, 1.0 - mu * mu));
    Vec3 a, b;
    basis(in, a, b);
    return normalize(a * (st * std::cos(phi)) + b * (st * std::sin(phi)) + in * mu);
}

// The phase function's Legendre moments a_l = 2π ∫ p(μ) P_l(μ) dμ (a_0 = 1): in-scattering
// multiplies a radiance field's band l by a_l (Funk-Hecke). Henyey-Greenstein's are g^l;
// the others by quadrature (midpoint, 4096 steps: smooth integrands).
void phaseMoments(format::PhaseFunction f, double g, double a[kShBands])
{
    constexpr int kSteps = 4096;
    double sum[kShBands] = {};
    for (int i = 0; i < kSteps; ++i) {
        const double mu = -1.0 + (i + 0.5) * (2.0 / kSteps);
        const double p = phase(f, g, mu) * 2.0 * kPi * (2.0 / kSteps);
        double Pl[kShBands + 1];
        Pl[0] = 1.0;
        Pl[1] = mu;
        for (int l = 1; l < kShBands; ++l) Pl[l + 1] = ((2 * l + 1) * mu * Pl[l] - l * Pl[l - 1]) / (l + 1);
        for (int l = 0; l < kShBands; ++l) sum[l] += p * Pl[l];
    }
    for (int l = 0; l < kShBands; ++l) a[l] = sum[l] / sum[0];
}

// Deposits go to the tracing thread's own integer sums, added up at the end: integer
// addition is associative, so the totals do not depend on which thread traced what.
inline void add(int64_t* acc, double v)
{
    const double x = v * kFixed;
    *acc += int64_t(x + (x >= 0 ? 0.5 : -0.5));
}

} // namespace

ScatterField::ScatterField(const FogGrid& grid, const ScatterFieldParams& P)
{
    const auto t0 = std::chrono::steady_clock::now();
    mSunColor = P.sunIrradiance;
    {
        double a[kShBands];
        phaseMoments(P.phase, P.g, a);
        for (int l = 0; l < kShBands; ++l) mMoment[l] = a[l];
    }
    if (grid.empty() || !(P.kappa > 0)) return;
    const FogGridData& d = grid.data();
    const FogTree& tree = d.tree;

    // The lattice over the node box widened by 2 voxels (what the eye rays sample).
    double ext[3];
    for (int a = 0; a < 3; ++a) {
        mOrigin[a] = double(d.nodeMin[a]) - 2.0;
        ext[a] = double(d.nodeMax[a] - d.nodeMin[a]) + 4.0;
    }
    const double leafVoxels = double(std::max<size_t>(1, tree.leafCount)) * double(LeafLevel::kCount);
    double cell = std::max(kMinCell, std::cbrt(leafVoxels / kTargetCells));
    cell = std::max(cell, std::cbrt(ext[0] * ext[1] * ext[2] / kMaxLatticeCells));
    mInvCell = 1.0 / cell;
    for (int a = 0; a < 3; ++a) mN[a] = std::max(1, int(std::ceil(ext[a] * mInvCell)));
    for (int a = 0; a < 3; ++a) mNb[a] = (mN[a] + 3) / 4;
    const size_t nCells = size_t(mNb[0]) * size_t(mNb[1]) * size_t(mNb[2]) * 64;
    auto cellIndex = [&](int x, int y, int z) { return slotIndex(x, y, z); };
    auto cellOf = [&](double p, int a) { return std::min(mN[a] - 1, std::max(0, int(std::floor((p - mOrigin[a]) * mInvCell)))); };

    // Per lattice cell: the density mass (Σ ρ over its voxels) and the majorant (the largest
    // value within a voxel of it: a trilinear sample there mixes only those). The leaves are
    // spread over the threads; the mass is summed in fixed point (kMassFixed) and the
    // majorant by an atomic maximum, both independent of the order the leaves come in.
    std::vector<int64_t> massFx(nCells, 0);
    std::vector<float> maj(nCells, 0.f);
    auto raiseMaj = [&](size_t c, float v) {
        // Positive floats order like their bit patterns.
        uint32_t bits;
        std::memcpy(&bits, &v, 4);
        uint32_t* m = reinterpret_cast<uint32_t*>(&maj[c]);
        uint32_t cur = __atomic_load_n(m, __ATOMIC_RELAXED);
        while (cur < bits && !__atomic_compare_exchange_n(m, &cur, bits, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {}
    };
    auto addMassFx = [&](size_t c, double v) {
        if (v == 0.0) return;
        __atomic_fetch_add(&massFx[c], int64_t(std::llround(v * kMassFixed)), __ATOMIC_RELAXED);
    };
    auto addBox = [&](const int64_t lo[3], const int64_t hi[3], float v, bool addMass) {
        // Voxels lo..hi−1 of value v: the majorant over the positions (lo − 1, hi).
        int c0[3], c1[3];
        for (int a = 0; a < 3; ++a) {
            c0[a] = cellOf(double(lo[a] - 1), a);
            c1[a] = cellOf(double(hi[a]), a);
        }
        for (int x = c0[0]; x <= c1[0]; ++x)
            for (int y = c0[1]; y <= c1[1]; ++y)
                for (int z = c0[2]; z <= c1[2]; ++z) raiseMaj(cellIndex(x, y, z), v);
        if (!addMass) return;
        // A tile's mass: v times its voxels in each cell.
        for (int x = c0[0]; x <= c1[0]; ++x)
            for (int y = c0[1]; y <= c1[1]; ++y)
                for (int z = c0[2]; z <= c1[2]; ++z) {
                    const int c[3] = {x, y, z};
                    double n = 1.0;
                    for (int a = 0; a < 3; ++a) {
                        const double cl = mOrigin[a] + c[a] * cell, ch = cl + cell;
                        // voxels i with i in [lo, hi) and cell of i = c: i in [ceil(cl), ceil(ch))
                        const double i0 = std::max(double(lo[a]), std::ceil(cl)), i1 = std::min(double(hi[a]), std::ceil(ch));
                        n *= std::max(0.0, i1 - i0);
                    }
                    addMassFx(cellIndex(x, y, z), double(v) * n);
                }
    };
    // A voxel's mass goes where its trilinear support is: the tent function over
    // (i − 1, i + 1) per axis, integrated over each cell it overlaps (cell side ≥ 2: at most
    // two per axis). Counting it whole in the cell of its centre would misplace half a voxel
    // of mass at every face of a cloud and bias the fluence there by up to half a voxel / cell.
    auto tentCdf = [](double x) {
        if (x <= -1.0) return 0.0;
        if (x <= 0.0) return 0.5 * (x + 1.0) * (x + 1.0);
        if (x <= 1.0) return 1.0 - 0.5 * (1.0 - x) * (1.0 - x);
        return 1.0;
    };
    // A leaf's voxels reach the cells from cellOf(o − 1) on, at most kLeafCells per axis
    // (cell side ≥ 2: 10 positions span ≤ 6 cells): summed in a local box first, then added.
    constexpr int kDim = int(LeafLevel::kDim), kLeafCells = 6;
    auto addLeafMass = [&](const int32_t o[3], const FogTree::Leaf& leaf) {
        int base[3], nLoc[3], off[3][kDim], nc[3][kDim];
        double wgt[3][kDim][3];
        for (int a = 0; a < 3; ++a) {
            base[a] = cellOf(double(o[a]) - 1.0, a);
            nLoc[a] = cellOf(double(o[a] + kDim), a) - base[a] + 1;
            for (int i = 0; i < kDim; ++i) {
                const double vx = double(o[a] + i);
                const int c0 = cellOf(vx - 1.0, a), c1 = cellOf(vx + 1.0, a);
                off[a][i] = c0 - base[a];
                nc[a][i] = std::min(3, c1 - c0 + 1);
                for (int k = 0; k < nc[a][i]; ++k) {
                    const int c = c0 + k;
                    // The lattice's first and last cells take what lies beyond them (none does:
                    // the lattice has two voxels of margin).
                    const double lo = c == 0 ? -1e300 : mOrigin[a] + c * cell, hi = c == mN[a] - 1 ? 1e300 : mOrigin[a] + (c + 1) * cell;
                    wgt[a][i][k] = tentCdf(hi - vx) - tentCdf(lo - vx);
                }
            }
        }
        double local[kLeafCells][kLeafCells][kLeafCells] = {};
        float vmax = 0.f;
        for (uint32_t n = 0; n < LeafLevel::kCount; ++n) {
            const float v = leaf.values[n];
            if (!(v > 0.f)) continue;
            vmax = std::max(vmax, v);
            const int lx = int(LeafLevel::localX(n)), ly = int(LeafLevel::localY(n)), lz = int(LeafLevel::localZ(n));
            for (int i = 0; i < nc[0][lx]; ++i) {
                const double wx = double(v) * wgt[0][lx][i];
                for (int j = 0; j < nc[1][ly]; ++j) {
                    const double wxy = wx * wgt[1][ly][j];
                    for (int k = 0; k < nc[2][lz]; ++k) local[off[0][lx] + i][off[1][ly] + j][off[2][lz] + k] += wxy * wgt[2][lz][k];
                }
            }
        }
        if (!(vmax > 0.f)) return;
        for (int i = 0; i < nLoc[0]; ++i)
            for (int j = 0; j < nLoc[1]; ++j)
                for (int k = 0; k < nLoc[2]; ++k) addMassFx(cellIndex(base[0] + i, base[1] + j, base[2] + k), local[i][j][k]);
        const int64_t lo[3] = {o[0], o[1], o[2]};
        const int64_t hi[3] = {lo[0] + kDim, lo[1] + kDim, lo[2] + kDim};
        addBox(lo, hi, vmax, false);
    };
    // The tiles here (few), the leaves listed for the threads.
    struct LeafRef {
        int32_t o[3];
        int32_t leaf;
    };
    std::vector<LeafRef> leafRefs;
    leafRefs.reserve(tree.leafCount);
    for (const FogTree::RootEntry& e : tree.root) {
        if (e.upper < 0) {
            if (e.value > 0.f) {
                const int64_t lo[3] = {e.x, e.y, e.z}, hi[3] = {e.x + UpperLevel::kWidth, e.y + UpperLevel::kWidth, e.z + UpperLevel::kWidth};
                addBox(lo, hi, e.value, true);
            }
            continue;
        }
        const FogTree::Upper& up = tree.uppers[size_t(e.upper)];
        const int32_t uo[3] = {e.x, e.y, e.z};
        for (uint32_t a = 0; a < UpperLevel::kCount; ++a) {
            int32_t lo3[3];
            UpperLevel::coordOf(uo, a, lo3);
            if (up.child[a] < 0) {
                if (up.tile[a] > 0.f) {
                    const int64_t lo[3] = {lo3[0], lo3[1], lo3[2]};
                    const int64_t hi[3] = {lo[0] + UpperLevel::kChildWidth, lo[1] + UpperLevel::kChildWidth, lo[2] + UpperLevel::kChildWidth};
                    addBox(lo, hi, up.tile[a], true);
                }
                continue;
            }
            const FogTree::Lower& low = tree.lowers[size_t(up.child[a])];
            for (uint32_t b = 0; b < LowerLevel::kCount; ++b) {
                int32_t o[3];
                LowerLevel::coordOf(lo3, b, o);
                const int32_t li = low.child[b];
                if (li < 0) {
                    if (low.tile[b] > 0.f) {
                        const int64_t lo[3] = {o[0], o[1], o[2]};
                        const int64_t hi[3] = {lo[0] + LeafLevel::kDim, lo[1] + LeafLevel::kDim, lo[2] + LeafLevel::kDim};
                        addBox(lo, hi, low.tile[b], true);
                    }
                    continue;
                }
                leafRefs.push_back(LeafRef{{o[0], o[1], o[2]}, li});
            }
        }
    }
    tbb::task_arena massArena(P.threads > 0 ? P.threads : tbb::task_arena::automatic);
    massArena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, leafRefs.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t k = r.begin(); k < r.end(); ++k) addLeafMass(leafRefs[k].o, tree.leaves[size_t(leafRefs[k].leaf)]);
        });
    });
    std::vector<LeafRef>().swap(leafRefs);
    // The slots, in the lattice's storage order (bricks of 4³ cells), and which bricks and
    // super-bricks of 16³ cells hold any: a photon crosses an empty one in a single jump (the
    // sky's photons cross a field's box mostly through empty air), and most of a field's air
    // in jumps of 16 cells, not 4. Each brick keeps the cell box of its occupied cells (the
    // photon sources below).
    mSlot.assign(nCells, -1);
    std::vector<float> slotMaj;
    std::vector<float> slotMass;
    const int nb[3] = {(mN[0] + 3) / 4, (mN[1] + 3) / 4, (mN[2] + 3) / 4};
    const size_t nBricks = size_t(nb[0]) * size_t(nb[1]) * size_t(nb[2]);
    std::vector<uint8_t> brickFull(nBricks, 0);
    auto brickIndex = [&](int x, int y, int z) { return (size_t(x >> 2) * size_t(nb[1]) + size_t(y >> 2)) * size_t(nb[2]) + size_t(z >> 2); };
    const int ns[3] = {(mN[0] + 15) / 16, (mN[1] + 15) / 16, (mN[2] + 15) / 16};
    std::vector<uint8_t> superFull(size_t(ns[0]) * size_t(ns[1]) * size_t(ns[2]), 0);
    auto superIndex = [&](int x, int y, int z) { return (size_t(x >> 4) * size_t(ns[1]) + size_t(y >> 4)) * size_t(ns[2]) + size_t(z >> 4); };
    std::vector<std::array<int, 6>> brickBox(nBricks, std::array<int, 6>{INT32_MAX, INT32_MAX, INT32_MAX, -1, -1, -1});
    for (size_t bi = 0; bi < nBricks; ++bi) {
        const int bx = int(bi / (size_t(nb[1]) * size_t(nb[2]))), by = int(bi / size_t(nb[2]) % size_t(nb[1])), bz = int(bi % size_t(nb[2]));
        for (int l = 0; l < 64; ++l) {
            const size_t c = bi * 64 + size_t(l);
            if (!(maj[c] > 0.f)) continue;
            const int x = bx * 4 + (l >> 4), y = by * 4 + ((l >> 2) & 3), z = bz * 4 + (l & 3);
            mSlot[c] = int32_t(slotMaj.size());
            slotMaj.push_back(maj[c]);
            slotMass.push_back(float(double(massFx[c]) * (1.0 / kMassFixed)));
            brickFull[bi] = 1;
            superFull[superIndex(x, y, z)] = 1;
            std::array<int, 6>& bb = brickBox[bi];
            bb[0] = std::min(bb[0], x), bb[1] = std::min(bb[1], y), bb[2] = std::min(bb[2], z);
            bb[3] = std::max(bb[3], x), bb[4] = std::max(bb[4], y), bb[5] = std::max(bb[5], z);
        }
    }
    std::vector<float>().swap(maj);
    std::vector<int64_t>().swap(massFx);
    const size_t nSlots = slotMaj.size();
    if (nSlots == 0) return;
    mEmpty = false;
    tbb::enumerable_thread_specific<std::vector<int64_t>> threadAcc([&] { return std::vector<int64_t>(nSlots * kAcc, 0); });

    // Sources. World box of the grid: photons start on a plane beyond it.
    const BBox3 wb = d.worldBBox;
    const Vec3 centre = wb.center();
    const double radius = 0.5 * length(wb.extent()) + 1e-9;
    auto projectedRect = [&](const Vec3& dir, Vec3& U, Vec3& V, double r[4]) {
        basis(dir, U, V);
        r[0] = r[2] = std::numeric_limits<double>::infinity();
        r[1] = r[3] = -std::numeric_limits<double>::infinity();
        for (int k = 0; k < 8; ++k) {
            const Vec3 c{(k & 1) ? wb.max.x : wb.min.x, (k & 2) ? wb.max.y : wb.min.y, (k & 4) ? wb.max.z : wb.min.z};
            const double u = dot(c - centre, U), v = dot(c - centre, V);
            r[0] = std::min(r[0], u), r[1] = std::max(r[1], u);
            r[2] = std::min(r[2], v), r[3] = std::max(r[3], v);
        }
    };
    // The photons start only over the shadows of the occupied regions: world boxes around the
    // groups of connected occupied bricks. A photon whose line misses them all crosses no
    // occupied cell and deposits nothing, so dropping those changes no expectation (a grid of
    // small clouds far apart launched nearly all its photons past them). A source point is
    // drawn from the boxes' projected rectangles in proportion to their areas; where those
    // overlap the point could come from each of them, so its photon's power is divided by
    // how many hold it (the sampling density is that count over the rectangles' total area).
    struct SourceBox {
        Vec3 c, h;  // world centre and half extents
    };
    std::vector<SourceBox> sources;
    {
        auto group = [&](const int m[3], const std::vector<std::array<int, 6>>& ub, std::vector<std::array<int, 6>>& out) {
            std::vector<int32_t> parent(ub.size(), -1);
            for (size_t i = 0; i < ub.size(); ++i)
                if (ub[i][3] >= 0) parent[i] = int32_t(i);
            auto find = [&](int32_t a) {
                while (parent[size_t(a)] != a) a = parent[size_t(a)] = parent[size_t(parent[size_t(a)])];
                return a;
            };
            auto idx = [&](int x, int y, int z) { return (size_t(x) * size_t(m[1]) + size_t(y)) * size_t(m[2]) + size_t(z); };
            for (int x = 0; x < m[0]; ++x)
                for (int y = 0; y < m[1]; ++y)
                    for (int z = 0; z < m[2]; ++z) {
                        const size_t i = idx(x, y, z);
                        if (parent[i] < 0) continue;
                        for (int dx = 0; dx <= 1; ++dx)
                            for (int dy = -1; dy <= 1; ++dy)
                                for (int dz = -1; dz <= 1; ++dz) {
                                    if (dx == 0 && (dy < 0 || (dy == 0 && dz <= 0))) continue;
                                    const int X = x + dx, Y = y + dy, Z = z + dz;
                                    if (X >= m[0] || Y < 0 || Y >= m[1] || Z < 0 || Z >= m[2]) continue;
                                    const size_t j = idx(X, Y, Z);
                                    if (parent[j] < 0) continue;
                                    const int32_t a = find(int32_t(i)), b = find(int32_t(j));
                                    if (a != b) parent[size_t(std::max(a, b))] = std::min(a, b);
                                }
                    }
            std::vector<int32_t> slotOf(ub.size(), -1);
            out.clear();
            for (size_t i = 0; i < ub.size(); ++i) {
                if (parent[i] < 0) continue;
                const int32_t r = find(int32_t(i));
                if (slotOf[size_t(r)] < 0) {
                    slotOf[size_t(r)] = int32_t(out.size());
                    out.push_back(ub[i]);
                    continue;
                }
                std::array<int, 6>& b = out[size_t(slotOf[size_t(r)])];
                for (int a = 0; a < 3; ++a) b[a] = std::min(b[a], ub[i][a]), b[a + 3] = std::max(b[a + 3], ub[i][a + 3]);
            }
            return out.size() <= size_t(kMaxSourceBoxes);
        };
        std::vector<std::array<int, 6>> cellBoxes;
        if (!group(nb, brickBox, cellBoxes)) {
            std::vector<std::array<int, 6>> superBox(superFull.size(), std::array<int, 6>{INT32_MAX, INT32_MAX, INT32_MAX, -1, -1, -1});
            for (int x = 0; x < nb[0]; ++x)
                for (int y = 0; y < nb[1]; ++y)
                    for (int z = 0; z < nb[2]; ++z) {
                        const std::array<int, 6>& b = brickBox[brickIndex(x * 4, y * 4, z * 4)];
                        if (b[3] < 0) continue;
                        std::array<int, 6>& s = superBox[superIndex(x * 4, y * 4, z * 4)];
                        for (int a = 0; a < 3; ++a) s[a] = std::min(s[a], b[a]), s[a + 3] = std::max(s[a + 3], b[a + 3]);
                    }
            if (!group(ns, superBox, cellBoxes)) {
                std::array<int, 6> all{INT32_MAX, INT32_MAX, INT32_MAX, -1, -1, -1};
                for (const std::array<int, 6>& b : cellBoxes)
                    for (int a = 0; a < 3; ++a) all[a] = std::min(all[a], b[a]), all[a + 3] = std::max(all[a + 3], b[a + 3]);
                cellBoxes.assign(1, all);
            }
        }
        for (const std::array<int, 6>& b : cellBoxes) {
            BBox3 w;
            for (int k = 0; k < 8; ++k) {
                const Vec3 corner{mOrigin[0] + double((k & 1) ? b[3] + 1 : b[0]) * cell, mOrigin[1] + double((k & 2) ? b[4] + 1 : b[1]) * cell,
                                  mOrigin[2] + double((k & 4) ? b[5] + 1 : b[2]) * cell};
                w.expand(d.indexToWorld.apply(corner));
            }
            sources.push_back(SourceBox{w.center(), w.extent() * 0.5});
        }
    }
    // The start plane lies beyond every source box.
    double reach = radius;
    for (const SourceBox& b : sources) reach = std::max(reach, length(b.c - centre) + length(b.h));
    reach += 1.0;
    const size_t nSources = sources.size();
    // The sources' rectangles on the plane (U, V) normal to a direction, their areas'
    // running sums (cdf[k + 1]), and of a point there: which box it comes from, how many hold it.
    struct Shadows {
        double rect[kMaxSourceBoxes][4];
        double cdf[kMaxSourceBoxes + 1];
    };
    auto shadows = [&](const Vec3& U, const Vec3& V, Shadows& s) {
        s.cdf[0] = 0.0;
        for (size_t k = 0; k < nSources; ++k) {
            const Vec3& c = sources[k].c;
            const Vec3& h = sources[k].h;
            const double cu = dot(c - centre, U), cv = dot(c - centre, V);
            const double hu = std::fabs(U.x) * h.x + std::fabs(U.y) * h.y + std::fabs(U.z) * h.z;
            const double hv = std::fabs(V.x) * h.x + std::fabs(V.y) * h.y + std::fabs(V.z) * h.z;
            s.rect[k][0] = cu - hu, s.rect[k][1] = cu + hu, s.rect[k][2] = cv - hv, s.rect[k][3] = cv + hv;
            s.cdf[k + 1] = s.cdf[k] + 4.0 * hu * hv;
        }
    };
    // A point of the rectangles from two numbers in [0, 1): (u, v) and the count holding it.
    auto pickShadow = [&](const Shadows& s, double a, double b, double& u, double& v) {
        const double total = s.cdf[nSources];
        const double at = a * total;
        size_t k = size_t(std::upper_bound(s.cdf + 1, s.cdf + nSources + 1, at) - (s.cdf + 1));
        k = std::min(k, nSources - 1);
        const double area = s.cdf[k + 1] - s.cdf[k];
        const double f = area > 0 ? std::min(1.0, std::max(0.0, (at - s.cdf[k]) / area)) : 0.5;
        u = s.rect[k][0] + f * (s.rect[k][1] - s.rect[k][0]);
        v = s.rect[k][2] + b * (s.rect[k][3] - s.rect[k][2]);
        int count = 0;
        for (size_t j = 0; j < nSources; ++j)
            count += u >= s.rect[j][0] && u <= s.rect[j][1] && v >= s.rect[j][2] && v <= s.rect[j][3];
        return std::max(1, count);
    };
    const format::Background& bg = P.background;
    double skyMax = 0.0;
    for (const Vec3& c : {bg.color, bg.zenith, bg.horizon}) skyMax = std::max({skyMax, c.x, c.y, c.z});
    const bool sunOn = std::max({P.sunIrradiance.x, P.sunIrradiance.y, P.sunIrradiance.z}) > 0.0 && length(P.sunDir) > 0;
    const bool skyOn = skyMax > 0.0;
    if (!sunOn && !skyOn) return;
    Vec3 sunU, sunV;
    double sunRect[4] = {0, 0, 0, 0};
    const Vec3 sunTravel = sunOn ? normalize(P.sunDir) * -1.0 : Vec3{0, -1, 0};
    projectedRect(sunTravel, sunU, sunV, sunRect);
    const double sunArea = (sunRect[1] - sunRect[0]) * (sunRect[3] - sunRect[2]);
    auto sunShadows = std::make_unique<Shadows>();
    shadows(sunU, sunV, *sunShadows);
    const double sunShadowArea = sunShadows->cdf[nSources];
    // The photon budget, split by the two sources' power (at least a quarter each).
    double perCell = P.photonsPerCell;
    const double photons = std::min(kMaxPhotons, std::max(kMinPhotons, perCell * double(nSlots)));
    const double sunPower = sunOn ? (P.sunIrradiance.x + P.sunIrradiance.y + P.sunIrradiance.z) / 3.0 * sunArea : 0.0;
    const double skyPower = skyOn ? skyMax * 4.0 * kPi * radius * radius : 0.0;
    double sunShare = sunPower / (sunPower + skyPower);
    if (sunOn && skyOn) sunShare = std::min(0.75, std::max(0.25, sunShare));
    // The budget was the grid's box's; of it, the sources' shadows take about their share of
    // its area (the sky's averaged over directions): as many photons reach the clouds as a
    // launch over the whole box would bring there, at a fraction of the cost.
    double skyFraction = 0.0;
    {
        auto s = std::make_unique<Shadows>();
        constexpr int kDirs = 256;
        for (int j = 0; j < kDirs; ++j) {
            const double z = 1.0 - 2.0 * frac(0.5 + j * 0.8566748838545029), phi = 2.0 * kPi * frac(0.5 + j * 0.7338918566271260);
            const double rz = std::sqrt(std::max(0.0, 1.0 - z * z));
            Vec3 U, V;
            double rect[4];
            projectedRect(Vec3{rz * std::cos(phi), rz * std::sin(phi), z}, U, V, rect);
            shadows(U, V, *s);
            skyFraction += std::min(1.0, s->cdf[nSources] / std::max(1e-300, (rect[1] - rect[0]) * (rect[3] - rect[2])));
        }
        skyFraction /= kDirs;
    }
    const double sunFraction = std::min(1.0, sunShadowArea / std::max(1e-300, sunArea));
    constexpr double kMinSourcePhotons = 8192.0;
    auto budget = [&](double n, double fraction) { return uint64_t(std::llround(std::min(n, std::max(kMinSourcePhotons, n * fraction)))); };
    const uint64_t nSun = sunOn && sunShadowArea > 0 ? budget(photons * sunShare, sunFraction) : 0;
    const uint64_t nSky = skyOn ? budget(photons * (1.0 - sunShare), skyFraction) : 0;
    // A photon's deposits are relative to its source's unit power: the sun's per unit
    // irradiance (its colour is applied at lookup), the sky's per skyMax·(2r)²·4π/N.
    const double sunUnit = nSun ? sunShadowArea / double(nSun) : 0.0;
    const double skyArea = 4.0 * radius * radius;
    const double skyUnit = nSky ? skyMax * skyArea * 4.0 * kPi / double(nSky) : 0.0;

    const Affine& w2i = d.worldToIndex;
    const double kappa = P.kappa;
    // One photon's walk from world point `start` along world direction `dir`.
    auto trace = [&](GridSampler& g, int64_t* acc, Rng& rng, Vec3 pos, Vec3 dir, const double w0[3], bool sky, uint64_t& collisions) {
        Vec3 pw = w2i.apply(pos);
        double p[3] = {pw.x, pw.y, pw.z};
        double di[3], s = 1.0;
        auto setDir = [&](const Vec3& dw) {
            const Vec3 v = w2i.applyLinear(dw);
            s = length(v);
            di[0] = v.x / s, di[1] = v.y / s, di[2] = v.z / s;
        };
        setDir(dir);
        // Enter the lattice box.
        double tIn = 0.0, tOut = std::numeric_limits<double>::infinity();
        for (int a = 0; a < 3; ++a) {
            const double lo = mOrigin[a], hi = mOrigin[a] + mN[a] * cell;
            if (di[a] == 0.0) {
                if (p[a] < lo || p[a] > hi) return;
                continue;
            }
            double ta = (lo - p[a]) / di[a], tb = (hi - p[a]) / di[a];
            if (ta > tb) std::swap(ta, tb);
            tIn = std::max(tIn, ta), tOut = std::min(tOut, tb);
        }
        if (!(tIn < tOut)) return;
        for (int a = 0; a < 3; ++a) p[a] += di[a] * tIn;
        int c[3];
        for (int a = 0; a < 3; ++a) c[a] = cellOf(p[a], a);
        double w[3] = {w0[0], w0[1], w0[2]};
        bool deposit = sky;  // sun photons deposit only once they have scattered
        // The photon's weight (the mean channel) times the SH basis at its direction of travel.
        double wy[kShCoeffs];
        auto setWy = [&](const Vec3& dw) {
            shBasis(dw, wy);
            const double wm = (w[0] + w[1] + w[2]) / 3.0;
            for (double& v : wy) v *= wm;
        };
        int scatterings = 0;
        // The DDA from p in direction di within cell c: distance to the next face per axis.
        double tNext[3], tDelta[3];
        int step[3];
        double t = 0.0;
        auto initDda = [&] {
            t = 0.0;
            for (int a = 0; a < 3; ++a) {
                if (di[a] > 0) {
                    step[a] = 1;
                    tNext[a] = std::max(0.0, (mOrigin[a] + (c[a] + 1) * cell - p[a]) / di[a]);
                    tDelta[a] = cell / di[a];
                } else if (di[a] < 0) {
                    step[a] = -1;
                    tNext[a] = std::max(0.0, (mOrigin[a] + c[a] * cell - p[a]) / di[a]);
                    tDelta[a] = -cell / di[a];
                } else {
                    step[a] = 0;
                    tNext[a] = tDelta[a] = std::numeric_limits<double>::infinity();
                }
            }
        };
        initDda();
        Vec3 dw = dir;
        setWy(dw);
        for (;;) {
            const int a = tNext[0] < tNext[1] ? (tNext[0] < tNext[2] ? 0 : 2) : (tNext[1] < tNext[2] ? 1 : 2);
            const double tExit = tNext[a];
            const int32_t slot = brickFull[brickIndex(c[0], c[1], c[2])] ? mSlot[cellIndex(c[0], c[1], c[2])] : -1;
            bool scattered = false;
            if (slot >= 0) {
                // The majorant per index length, at least kMinTentative per cell side: in thin
                // cloud the extra null collisions are extra deposits (each of weight σ/σ_maj),
                // which brings the collision estimator's noise down towards a track length's.
                const double sigma = std::max(kappa * double(slotMaj[size_t(slot)]) / s, kMinTentative / cell);
                const double rhoToRatio = kappa / (s * sigma);
                for (;;) {
                    const double dt = -std::log(1.0 - rng.next()) / sigma;
                    if (t + dt >= tExit) break;
                    t += dt;
                    const double x[3] = {p[0] + di[0] * t, p[1] + di[1] * t, p[2] + di[2] * t};
                    const float rho = g.sample(x);
                    if (!(rho > 0.f)) continue;
                    const double r = std::min(1.0, double(rho) * rhoToRatio);
                    ++collisions;
                    if (deposit) {
                        int64_t* A = acc + size_t(slot) * kAcc;
                        if (!sky) {
                            for (int k = 0; k < kShCoeffs; ++k) add(A + k, wy[k] * r);
                        } else {
                            for (int k = 0; k < kShCoeffs; ++k) add(A + kShCoeffs + k, wy[k] * r);
                            for (int k = 0; k < 3; ++k) add(A + 2 * kShCoeffs + k, w[k] * r);
                        }
                    }
                    if (rng.next() < r) {
                        // A real collision: scatter.
                        if (++scatterings > kMaxScatterings) return;
                        deposit = true;
                        for (double& v : w) v *= P.albedo;
                        const double wmax = std::max({w[0], w[1], w[2]});
                        if (wmax < 0.05) {  // Russian roulette
                            if (rng.next() < 0.5) return;
                            for (double& v : w) v *= 2.0;
                        }
                        for (int k = 0; k < 3; ++k) p[k] = x[k];
                        dw = samplePhase(P.phase, P.g, dw, rng);
                        setDir(dw);
                        setWy(dw);
                        initDda();
                        scattered = true;
                        break;
                    }
                }
            }
            if (scattered) continue;
            const int shift = slot >= 0 ? 0 : !superFull[superIndex(c[0], c[1], c[2])] ? 4 : !brickFull[brickIndex(c[0], c[1], c[2])] ? 2 : 0;
            if (shift) {
                // Across the empty (super-)brick: to its far face along the ray, then on from the cell there.
                double tb = std::numeric_limits<double>::infinity();
                for (int k = 0; k < 3; ++k) {
                    if (di[k] == 0.0) continue;
                    const int b0 = (c[k] >> shift) << shift;
                    const double face = mOrigin[k] + double(di[k] > 0 ? b0 + (1 << shift) : b0) * cell;
                    tb = std::min(tb, (face - p[k]) / di[k]);
                }
                const double tNew = tb + 1e-7 * cell;
                if (tNew > tExit) {
                    for (int k = 0; k < 3; ++k) {
                        const double x = p[k] + di[k] * tNew;
                        const int ck = int(std::floor((x - mOrigin[k]) * mInvCell));
                        if (ck < 0 || ck >= mN[k]) return;
                        c[k] = ck;
                        if (di[k] != 0.0) tNext[k] = (mOrigin[k] + double(di[k] > 0 ? ck + 1 : ck) * cell - p[k]) / di[k];
                    }
                    t = tNew;
                    continue;
                }
            }
            // To the next cell.
            t = tExit;
            c[a] += step[a];
            if (c[a] < 0 || c[a] >= mN[a]) return;
            tNext[a] += tDelta[a];
        }
    };
    const uint64_t total = nSun + nSky;
    tbb::enumerable_thread_specific<Shadows> threadShadows;
    std::vector<uint64_t> blockCollisions((total + 255) / 256, 0);
    tbb::task_arena arena(P.threads > 0 ? P.threads : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<uint64_t>(0, blockCollisions.size(), 1), [&](const tbb::blocked_range<uint64_t>& br) {
            GridSampler g(grid);
            int64_t* acc = threadAcc.local().data();
            Shadows& sh = threadShadows.local();
            for (uint64_t blk = br.begin(); blk < br.end(); ++blk) {
                uint64_t coll = 0;
                for (uint64_t i = blk * 256; i < std::min(total, blk * 256 + 256); ++i) {
                    Rng rng(i);
                    if (i < nSun) {
                        // R2 (Roberts 2018) over the sun's rectangle.
                        const double a = frac(0.5 + double(i) * 0.7548776662466927), b = frac(0.5 + double(i) * 0.5698402909980532);
                        double u, v;
                        const double inv = 1.0 / double(pickShadow(*sunShadows, a, b, u, v));
                        const Vec3 start = centre + sunU * u + sunV * v - sunTravel * reach;
                        const double w0[3] = {inv, inv, inv};
                        trace(g, acc, rng, start, sunTravel, w0, false, coll);
                    } else {
                        // A 4D Kronecker sequence: direction uniform on the sphere, then a point of
                        // the box's rectangle seen from it.
                        const double j = double(i - nSun);
                        const double q1 = 0.8566748838545029, q2 = 0.7338918566271260, q3 = 0.6287067210378087, q4 = 0.5385972572236101;
                        const double z = 1.0 - 2.0 * frac(0.5 + j * q1), phi = 2.0 * kPi * frac(0.5 + j * q2);
                        const double rz = std::sqrt(std::max(0.0, 1.0 - z * z));
                        const Vec3 travel{rz * std::cos(phi), rz * std::sin(phi), z};
                        Vec3 U, V;
                        basis(travel, U, V);
                        shadows(U, V, sh);
                        double u, v;
                        const int count = pickShadow(sh, frac(0.5 + j * q3), frac(0.5 + j * q4), u, v);
                        const Vec3 L = skyRadiance(bg, travel * -1.0);
                        const double scale = sh.cdf[nSources] / (double(count) * skyArea * skyMax);
                        const double w0[3] = {L.x * scale, L.y * scale, L.z * scale};
                        if (!(w0[0] > 0 || w0[1] > 0 || w0[2] > 0)) continue;
                        const Vec3 start = centre + U * u + V * v - travel * reach;
                        trace(g, acc, rng, start, travel, w0, true, coll);
                    }
                }
                blockCollisions[blk] = coll;
            }
        }, tbb::simple_partitioner());
    });
    // The cells: mass Σρ and the deposits over κ·V_voxel, so that deposits / mass is the
    // density-weighted fluence (scatter_field.h).
    std::vector<int64_t> acc(nSlots * kAcc, 0);
    for (const std::vector<int64_t>& t : threadAcc)
        for (size_t k = 0; k < acc.size(); ++k) acc[k] += t[k];
    const double voxelVolume = std::fabs(d.indexToWorld.det3());
    const double norm = 1.0 / (kFixed * kappa * voxelVolume);
    mCells.resize(nSlots);
    for (size_t k = 0; k < nSlots; ++k) {
        const int64_t* A = &acc[k * kAcc];
        Cell& cl = mCells[k];
        cl.mass = slotMass[k];
        const double su = sunUnit * norm, sk = skyUnit * norm;
        for (int c = 0; c < kShCoeffs; ++c) {
            cl.sun[c] = float(double(A[c]) * su);
            cl.sky[c] = float(double(A[kShCoeffs + c]) * sk);
        }
        for (int c = 0; c < 3; ++c) cl.skyRgb[c] = float(double(A[2 * kShCoeffs + c]) * sk);
    }
    // A [1 2 1]/4 filter per axis over the cells' sums (mass and deposits alike, so that a
    // cell's fluence becomes the mass-weighted mean of its neighbourhood's): the photon noise
    // drops about fivefold in variance, and the field is smooth on the scale of a cell but
    // where the light enters, which the sun's exact single scattering carries.
    {
        std::vector<Cell> out(nSlots);
        constexpr int kFloats = int(sizeof(Cell) / sizeof(float));
        static_assert(sizeof(Cell) == kFloats * sizeof(float), "a cell is floats");
        const double cellVoxels = cell * cell * cell, cellWorld = cell * std::cbrt(voxelVolume);
        tbb::task_arena smoothArena(P.threads > 0 ? P.threads : tbb::task_arena::automatic);
        smoothArena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<int>(0, mN[0]), [&](const tbb::blocked_range<int>& r) {
                for (int x = r.begin(); x < r.end(); ++x)
                    for (int y = 0; y < mN[1]; ++y)
                        for (int z = 0; z < mN[2]; ++z) {
                            const int32_t self = mSlot[cellIndex(x, y, z)];
                            if (self < 0) continue;
                            double sum[kFloats] = {};
                            for (int dx = -1; dx <= 1; ++dx)
                                for (int dy = -1; dy <= 1; ++dy)
                                    for (int dz = -1; dz <= 1; ++dz) {
                                        const int X = x + dx, Y = y + dy, Z = z + dz;
                                        if (X < 0 || Y < 0 || Z < 0 || X >= mN[0] || Y >= mN[1] || Z >= mN[2]) continue;
                                        const int32_t n = mSlot[cellIndex(X, Y, Z)];
                                        if (n < 0) continue;
                                        const double wgt = double((2 - std::abs(dx)) * (2 - std::abs(dy)) * (2 - std::abs(dz))) / 64.0;
                                        const float* v = reinterpret_cast<const float*>(&mCells[size_t(n)]);
                                        for (int k = 0; k < kFloats; ++k) sum[k] += wgt * double(v[k]);
                                    }
                            // Optically thick cells hold many collisions (little noise) and
                            // steep light gradients (the lit face of a dense cloud): they keep
                            // their own values, blended out over optical thickness 2 to 6.
                            const Cell& own = mCells[size_t(self)];
                            const double tauCell = kappa * double(own.mass) / cellVoxels * cellWorld;
                            const double keep = std::min(1.0, std::max(0.0, (tauCell - 2.0) / 4.0));
                            const float* v = reinterpret_cast<const float*>(&own);
                            float* o = reinterpret_cast<float*>(&out[size_t(self)]);
                            for (int k = 0; k < kFloats; ++k) o[k] = float(keep * double(v[k]) + (1.0 - keep) * sum[k]);
                        }
            });
        });
        mCells.swap(out);
    }
    mStats.photons = total;
    for (uint64_t c : blockCollisions) mStats.collisions += c;
    mStats.nx = mN[0], mStats.ny = mN[1], mStats.nz = mN[2];
    mStats.cells = nSlots;
    mStats.cell = cell;
    mStats.bytes = mSlot.capacity() * sizeof(int32_t) + mCells.capacity() * sizeof(Cell);
    mStats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

ScatterField::Direction ScatterField::direction(const Vec3& wo) const
{
    Direction d;
    shBasis(wo, d.y);
    for (int l = 0, k = 0; l < kShBands; ++l)
        for (int m = -l; m <= l; ++m, ++k) d.y[k] *= mMoment[l];
    return d;
}

Vec3 ScatterField::inscatter(const Vec3& p, const Direction& dir) const
{
    if (mEmpty) return Vec3{0, 0, 0};
    const double q[3] = {(p.x - mOrigin[0]) * mInvCell - 0.5, (p.y - mOrigin[1]) * mInvCell - 0.5, (p.z - mOrigin[2]) * mInvCell - 0.5};
    int i0[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
        if (!std::isfinite(q[a])) return Vec3{0, 0, 0};
        const double fl = std::floor(q[a]);
        i0[a] = int(std::max(-2.0, std::min(double(mN[a]) + 1.0, fl)));
        f[a] = q[a] - fl;
    }
    double den = 0.0, sun = 0.0, sky = 0.0, rgb[3] = {0, 0, 0};
    for (int k = 0; k < 8; ++k) {
        const int x = i0[0] + ((k >> 2) & 1), y = i0[1] + ((k >> 1) & 1), z = i0[2] + (k & 1);
        if (x < 0 || y < 0 || z < 0 || x >= mN[0] || y >= mN[1] || z >= mN[2]) continue;
        const int32_t s = mSlot[slotIndex(x, y, z)];
        if (s < 0) continue;
        const Cell& c = mCells[size_t(s)];
        const double w = ((k >> 2) & 1 ? f[0] : 1.0 - f[0]) * ((k >> 1) & 1 ? f[1] : 1.0 - f[1]) * (k & 1 ? f[2] : 1.0 - f[2]);
        double su = 0.0, sk = 0.0;
        for (int j = 0; j < kShCoeffs; ++j) {
            su += double(c.sun[j]) * dir.y[j];
            sk += double(c.sky[j]) * dir.y[j];
        }
        den += w * double(c.mass);
        sun += w * su;
        sky += w * sk;
        for (int a = 0; a < 3; ++a) rgb[a] += w * double(c.skyRgb[a]);
    }
    if (!(den > 0)) return Vec3{0, 0, 0};
    // Band 0 of the sky's mean channel is the mean of its RGB band 0 (times Y_00·2√π = 1 per
    // unit): the colour of the sky light scales the mean channel's angular shape.
    const double skyMean = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
    const double inv = 1.0 / den;
    const double sunL = std::max(0.0, sun * inv);
    const double skyL = skyMean > 0 ? std::max(0.0, sky * inv) / skyMean : 0.0;
    return Vec3{mSunColor.x * sunL + rgb[0] * skyL, mSunColor.y * sunL + rgb[1] * skyL, mSunColor.z * sunL + rgb[2] * skyL};
}

} // namespace cloudbake::render
