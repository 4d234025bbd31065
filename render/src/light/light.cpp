// The light pass (a deep shadow map along the sun) and the clouds of a grid: light.h.
#include "cloudbake/render/light.h"

#include "cloudbake/error.h"
#include "volume/fog_tree.h"
#include "integrators/traversal.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdlib>
#include <cmath>
#include <numeric>
#include <unordered_map>

namespace cloudbake::render {

namespace {

// A run of consecutive lattice samples k0 .. k0+n−1 of one texel's ray: tau[off + j] is the
// optical depth at the boundary (k0 + j + 1)·h, `before` the one at k0·h.
struct Segment {
    int32_t k0;
    uint32_t n;
    uint32_t off;
    float before;
};

// What a lookup needs of a texel (16 bytes, the four of a lookup in two cache lines): the
// lattice positions of its first sample and past its last, its optical depth after the last,
// and where its optical depths are. A texel without samples has kBegin = kEnd = INT32_MAX
// and tauEnd = 0.
//  - Dense (ref ≥ 0, nearly every texel): P = tau + ref holds τ at every boundary from
//    kBegin·h to kEnd·h, P[k − kBegin] at k·h (the gaps between runs, where τ is constant,
//    filled with that constant), so that the lookup reads two values, no search.
//  - Sparse (ref < 0: runs far apart, whose gaps would cost more than twice the samples):
//    the runs, segs[~ref] a header whose n counts the runs that follow it.
struct Texel {
    int32_t kBegin;
    int32_t kEnd;
    float tauEnd;
    int32_t ref;
};
constexpr Texel kNoTexel{INT32_MAX, INT32_MAX, 0.f, 0};

// One row of texels as its task builds it; then copied into the pass's arrays.
struct Row {
    std::vector<Segment> segs;  // the runs of the row's sparse texels, each set after its header
    std::vector<float> tau;     // the dense texels' values and the sparse texels' runs
    uint64_t samples = 0;
};

double dot3(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

} // namespace

struct LightPass::Impl {
    bool empty = true;
    // lookUpFrom(): lookups come in another grid's index space, mapped to this pass's.
    bool mapped = false;
    Affine fromIndex, toIndex;  // the other grid's index → world, world → this grid's index
    Vec3 s, u, v;        // index-space frame, s towards the light (unit)
    double h = 1;        // texel side and lattice step, index units
    double u0 = 0, v0 = 0, sFar = 0;
    int nu = 0, nv = 0;
    // The texels with a border of empty ones (one before, two after, in u and in v), so that
    // a lookup's four never need a bounds check: texel (i, j) is tex[(j + 1)·stride + i + 1],
    // i = −1 … nu + 1, j = −1 … nv + 1.
    std::unique_ptr<Texel[]> tex;
    size_t stride = 0;
    std::vector<float> tau;
    std::vector<Segment> segs;

    // The optical depth of texel t at lattice position m = t/h, kf = floor(m) (computed once
    // per lookup: the four texels share them).
    double texelTau(const Texel* t, double m, double kf) const
    {
        // Past the texel's last sample (a point below or behind its clouds: the common case of a
        // sun lookup deep in a cloud and of the sea): its whole optical depth. An empty texel
        // answers 0 here or below.
        if (kf >= double(t->kEnd)) return double(t->tauEnd);
        if (kf < double(t->kBegin)) return 0.0;  // before its first sample
        if (t->ref >= 0) {
            // In a gap both values are the gap's constant c, and c + (m − kf)·0 = c.
            const float* P = tau.data() + size_t(t->ref) + size_t(kf - double(t->kBegin));
            const double c0 = double(P[0]), c1 = double(P[1]);
            return c0 + (m - kf) * (c1 - c0);
        }
        const Segment* hdr = segs.data() + size_t(~t->ref);
        const Segment* b = hdr + 1;
        const Segment* e = b + hdr->n;
        // b->k0 <= kf: the run holding kf, or the last one before it (τ constant in between).
        const Segment* it = std::upper_bound(b + 1, e, kf, [](double k, const Segment& sg) { return k < double(sg.k0); }) - 1;
        const double rel = kf - double(it->k0);
        if (rel >= double(it->n)) return double(tau[it->off + it->n - 1]);
        const size_t ri = size_t(rel);
        const double c0 = ri == 0 ? double(it->before) : double(tau[it->off + ri - 1]);
        const double c1 = double(tau[it->off + ri]);
        return c0 + (m - kf) * (c1 - c0);
    }

    // The optical depths of the four texels around p's projection at p's depth, and p's
    // bilinear weights between them; false where p sees none (τ = 0).
    bool corners(const Vec3& p, double c[4], double& wu, double& wv) const
    {
        if (empty) return false;
        const double fu = (dot3(p, u) - u0) / h - 0.5, fv = (dot3(p, v) - v0) / h - 0.5;
        const double t = sFar - dot3(p, s);
        if (!std::isfinite(fu) || !std::isfinite(fv) || !std::isfinite(t)) return false;
        if (fu < -1 || fv < -1 || fu > nu || fv > nv || !(t > 0)) return false;
        const double iu = double(floorToInt(fu)), iv = double(floorToInt(fv));
        wu = fu - iu, wv = fv - iv;
        const double m = t / h, kf = double(floorToInt(m));
        const Texel* t0 = &tex[size_t(int(iv) + 1) * stride + size_t(int(iu) + 1)];
        const Texel* t1 = t0 + stride;
        c[0] = texelTau(t0, m, kf), c[1] = texelTau(t0 + 1, m, kf), c[2] = texelTau(t1, m, kf), c[3] = texelTau(t1 + 1, m, kf);
        return true;
    }
    static double bilinear(const double c[4], double wu, double wv)
    {
        return (1 - wv) * ((1 - wu) * c[0] + wu * c[1]) + wv * ((1 - wu) * c[2] + wu * c[3]);
    }

    double tauAt(const Vec3& p) const
    {
        double c[4], wu = 0, wv = 0;
        if (!corners(p, c, wu, wv)) return 0.0;
        return std::max(0.0, bilinear(c, wu, wv));  // 0 for NaN too
    }

    // tauAt's lookup with the four texels' transmittances averaged instead (meanTransmittance).
    double meanTransmittanceAt(const Vec3& p) const
    {
        double c[4], wu = 0, wv = 0;
        if (!corners(p, c, wu, wv)) return 1.0;
        for (double& x : c) x = std::max(0.0, x);
        // Where the four differ by less than kSpread the two means differ by less than
        // spread²/8 of the light (0.03 %): one exponential instead of four.
        constexpr double kSpread = 0.05;
        if (std::max({c[0], c[1], c[2], c[3]}) - std::min({c[0], c[1], c[2], c[3]}) < kSpread) return std::exp(-bilinear(c, wu, wv));
        const double T[4] = {std::exp(-c[0]), std::exp(-c[1]), std::exp(-c[2]), std::exp(-c[3])};
        return std::min(1.0, bilinear(T, wu, wv));
    }
};

LightPass::LightPass(const FogGrid& grid, const Vec3& towardsLight, double kappa, double stepVoxels, int threads)
    : mImpl(new Impl)
{
    const auto t0 = std::chrono::steady_clock::now();
    if (!isFinite(towardsLight) || !(length(towardsLight) > 0))
        throwUsage("light direction: expected three finite numbers, not all zero");
    if (!(stepVoxels > 0) || !std::isfinite(stepVoxels)) throwUsage("--shadow-step: expected a positive number of voxels");
    Impl& m = *mImpl;
    if (grid.empty()) return;
    const FogGridData& d = grid.data();
    Vec3 sI = d.worldToIndex.applyLinear(towardsLight * (1.0 / length(towardsLight)));
    const double len = length(sI);
    if (!(len > 0) || !std::isfinite(len)) return;
    m.s = sI * (1.0 / len);
    const double worldPerIndex = 1.0 / len;
    // A frame around s: u from the index axis least aligned with s.
    const double ax = std::abs(m.s.x), ay = std::abs(m.s.y), az = std::abs(m.s.z);
    const Vec3 a = ax <= ay && ax <= az ? Vec3{1, 0, 0} : ay <= az ? Vec3{0, 1, 0} : Vec3{0, 0, 1};
    m.u = cross(m.s, a);
    m.u = m.u * (1.0 / length(m.u));
    m.v = cross(m.s, m.u);
    GridSampler probe(grid);
    double uMin = 1e300, uMax = -1e300, vMin = 1e300, vMax = -1e300, sMax = -1e300;
    for (int c = 0; c < 8; ++c) {
        const Vec3 p((c & 1) ? probe.boxMax[0] : probe.boxMin[0], (c & 2) ? probe.boxMax[1] : probe.boxMin[1],
                     (c & 4) ? probe.boxMax[2] : probe.boxMin[2]);
        uMin = std::min(uMin, dot3(p, m.u));
        uMax = std::max(uMax, dot3(p, m.u));
        vMin = std::min(vMin, dot3(p, m.v));
        vMax = std::max(vMax, dot3(p, m.v));
        sMax = std::max(sMax, dot3(p, m.s));
    }
    double h = stepVoxels;
    const double area = (uMax - uMin + 2 * h) * (vMax - vMin + 2 * h);
    if (area / (h * h) > kMaxLightTexels) h = std::sqrt(area / kMaxLightTexels);
    // The work and memory: about one sample per h³ of the occupied leaves and active tiles
    // (×1.5 for the trilinear padding of each span); coarser when that exceeds the budget.
    const double occupied = 1.5 * std::max(double(d.activeVoxels), double(d.tree.leafCount) * LeafLevel::kCount);
    if (occupied / (h * h * h) > kMaxLightSamples) h = std::cbrt(occupied / kMaxLightSamples);
    m.h = h;
    m.u0 = uMin - h;
    m.v0 = vMin - h;
    m.sFar = sMax + 1.0;
    m.nu = int(std::ceil((uMax + h - m.u0) / h)) + 1;
    m.nv = int(std::ceil((vMax + h - m.v0) / h)) + 1;
    std::vector<Row> rows(size_t(m.nv));
    m.stride = size_t(m.nu) + 3;
    m.tex.reset(new Texel[m.stride * (size_t(m.nv) + 3)]);  // each row's texels are written by its task
    for (size_t j : {size_t(0), size_t(m.nv) + 1, size_t(m.nv) + 2})
        std::fill(&m.tex[j * m.stride], &m.tex[j * m.stride] + m.stride, kNoTexel);
    m.empty = false;
    const double dsWorld = h * worldPerIndex;

    auto buildRow = [&](int j) {
        GridSampler g(grid);
        Row& row = rows[size_t(j)];
        Texel* tx = &m.tex[size_t(j + 1) * m.stride];
        const Vec3 mS = m.s * -1.0;
        const double dir[3] = {mS.x, mS.y, mS.z};
        std::vector<Segment> runs;  // one texel's runs, off into vals
        std::vector<float> vals;
        // One texel's ray from o through [ta, tb): its runs.
        auto traceTexel = [&](const double o[3], double ta, double tb) {
            double C = 0.0;
            double kNext = -std::numeric_limits<double>::infinity();
            double kLast = -2;  // the last stored sample's k
            g.traverse(o, dir, ta, tb, [&](double sa, double sb, int32_t) {
                const double s0 = std::max(0.0, sa - kSpanPadding), s1 = sb + kSpanPadding;
                double k = std::max(kNext, std::ceil(s0 / h - 0.5));
                for (double t = (k + 0.5) * h; t < s1; k += 1.0, t = (k + 0.5) * h) {
                    const double p[3] = {o[0] + t * dir[0], o[1] + t * dir[1], o[2] + t * dir[2]};
                    const float rho = g.sample(p);
                    const double dTau = rho > 0.f ? kappa * double(rho) * dsWorld : 0.0;
                    if (C == 0.0 && dTau == 0.0) continue;  // nothing yet: τ stays 0
                    ++row.samples;
                    if (k != kLast + 1) runs.push_back(Segment{int32_t(k), 0, uint32_t(vals.size()), float(C)});
                    C += dTau;
                    vals.push_back(float(C));
                    ++runs.back().n;
                    kLast = k;
                }
                kNext = k;
                return true;
            });
        };
        for (int i = -1; i < m.nu + 2; ++i) {
            Texel& texel = tx[i + 1];
            texel = kNoTexel;
            if (i < 0 || i >= m.nu) continue;  // the border
            const Vec3 O = m.u * (m.u0 + (i + 0.5) * h) + m.v * (m.v0 + (j + 0.5) * h) + m.s * m.sFar;
            const double o[3] = {O.x, O.y, O.z};
            double ta, tb;
            runs.clear();
            vals.clear();
            if (g.clip(o, dir, ta, tb)) traceTexel(o, ta, tb);
            if (runs.empty()) continue;
            const Segment& last = runs.back();
            texel.kBegin = runs.front().k0;
            texel.kEnd = last.k0 + int32_t(last.n);
            texel.tauEnd = vals[last.off + last.n - 1];
            if (size_t(texel.kEnd - texel.kBegin) + 1 <= 2 * vals.size() + 1) {
                // Dense: τ at kBegin·h (the first run's `before`, 0), then at each boundary up
                // to kEnd·h. A run's `before` is the τ after the run before it (τ grows only
                // at stored samples), so a gap holds that value.
                texel.ref = int32_t(row.tau.size());
                row.tau.push_back(runs.front().before);
                int32_t k = texel.kBegin;
                for (const Segment& r : runs) {
                    const float gap = row.tau.back();
                    row.tau.insert(row.tau.end(), size_t(r.k0 - k), gap);
                    row.tau.insert(row.tau.end(), vals.begin() + r.off, vals.begin() + r.off + r.n);
                    k = r.k0 + int32_t(r.n);
                }
            } else {
                texel.ref = ~int32_t(row.segs.size());
                row.segs.push_back(Segment{0, uint32_t(runs.size()), 0, 0.f});  // the header
                for (Segment r : runs) {
                    r.off += uint32_t(row.tau.size());
                    row.segs.push_back(r);
                }
                row.tau.insert(row.tau.end(), vals.begin(), vals.end());
            }
        }
    };
    tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, m.nv, 1), [&](const tbb::blocked_range<int>& r) {
            for (int j = r.begin(); j < r.end(); ++j) buildRow(j);
        }, tbb::simple_partitioner());
    });
    // The rows' values and runs into one array each, in row order (the texels' references
    // from their row's start to the arrays').
    std::vector<size_t> tauBase(rows.size() + 1, 0), segBase(rows.size() + 1, 0);
    for (size_t j = 0; j < rows.size(); ++j) {
        tauBase[j + 1] = tauBase[j] + rows[j].tau.size();
        segBase[j + 1] = segBase[j] + rows[j].segs.size();
        mStats.samples += rows[j].samples;
    }
    if (tauBase.back() > size_t(INT32_MAX) || segBase.back() > size_t(INT32_MAX))
        throwLimit("the light pass would hold more than 2^31 values; use a larger --shadow-step");
    m.tau.resize(tauBase.back());
    m.segs.resize(segBase.back());
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, m.nv, 16), [&](const tbb::blocked_range<int>& r) {
            for (int j = r.begin(); j < r.end(); ++j) {
                Row& row = rows[size_t(j)];
                std::copy(row.tau.begin(), row.tau.end(), m.tau.begin() + std::ptrdiff_t(tauBase[size_t(j)]));
                Segment* sg = m.segs.data() + segBase[size_t(j)];
                for (size_t q = 0; q < row.segs.size();) {  // a header, then its runs
                    const uint32_t n = row.segs[q].n;
                    *sg++ = row.segs[q++];
                    for (uint32_t r = 0; r < n; ++r, ++q) {
                        *sg = row.segs[q];
                        sg++->off += uint32_t(tauBase[size_t(j)]);
                    }
                }
                Texel* tx = &m.tex[size_t(j + 1) * m.stride];
                for (int i = 0; i < m.nu; ++i) {
                    Texel& t = tx[i + 1];
                    if (t.kBegin == INT32_MAX) continue;
                    t.ref = t.ref >= 0 ? t.ref + int32_t(tauBase[size_t(j)]) : ~(~t.ref + int32_t(segBase[size_t(j)]));
                }
                row = Row{};
            }
        });
    });
    mStats.width = m.nu;
    mStats.height = m.nv;
    mStats.texel = h;
    mStats.bytes = m.tau.capacity() * sizeof(float) + m.segs.capacity() * sizeof(Segment) + m.stride * (size_t(m.nv) + 3) * sizeof(Texel);
    mStats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

LightPass::~LightPass() = default;

double LightPass::opticalDepth(const Vec3& p) const
{
    return mImpl->tauAt(mImpl->mapped ? mImpl->toIndex.apply(mImpl->fromIndex.apply(p)) : p);
}
double LightPass::transmittance(const Vec3& p) const { return std::exp(-opticalDepth(p)); }
double LightPass::meanTransmittance(const Vec3& p) const
{
    return mImpl->meanTransmittanceAt(mImpl->mapped ? mImpl->toIndex.apply(mImpl->fromIndex.apply(p)) : p);
}

void LightPass::lookUpFrom(const FogGrid& built, const FogGrid& lookups)
{
    mImpl->mapped = true;
    mImpl->fromIndex = lookups.data().indexToWorld;
    mImpl->toIndex = built.data().worldToIndex;
}

namespace {

// cloudbake_instance_boxes of the grid: "xmin ymin zmin xmax ymax zmax;..." (world).
// Anything malformed: no boxes (the connected blobs then make the clouds).
std::vector<std::array<double, 6>> parseInstanceBoxes(const FogGrid& grid)
{
    std::vector<std::array<double, 6>> out;
    const FogGridData& d = grid.data();
    for (const GridInfo& g : d.fileGrids) {
        if (g.name != d.name || g.instanceBoxes.empty()) continue;
        const char* p = g.instanceBoxes.c_str();
        while (*p) {
            std::array<double, 6> b{};
            for (size_t k = 0; k < 6; ++k) {
                char* end = nullptr;
                b[k] = std::strtod(p, &end);
                if (end == p || !std::isfinite(b[k])) return {};
                p = end;
            }
            if (!(b[0] <= b[3] && b[1] <= b[4] && b[2] <= b[5])) return {};
            out.push_back(b);
            while (*p == ' ') ++p;
            if (*p == ';') ++p;
            else if (*p) return {};
            if (out.size() > 100000) return {};
        }
        break;
    }
    return out;
}

} // namespace

namespace {

// The index box of a leaf's active voxels from its mask alone (false: none). Voxel n of an
// 8³ leaf is bit n = x·64 + y·8 + z, so mask word w holds the x = w slice: x spans the
// non-zero words, y the non-zero bytes of their OR, z the set bits of those bytes' OR.
bool leafActiveBox(const uint64_t* valueMask, const int32_t o[3], int32_t lo[3], int32_t hi[3])
{
    static_assert(LeafLevel::kMaskWords == 8 && LeafLevel::kDim == 8, "the mask layout of an 8^3 leaf");
    int xLo = -1, xHi = -1;
    uint64_t any = 0;
    for (uint32_t w = 0; w < LeafLevel::kMaskWords; ++w) {
        const uint64_t m = valueMask[w];
        if (!m) continue;
        if (xLo < 0) xLo = int(w);
        xHi = int(w);
        any |= m;
    }
    if (!any) return false;
    uint64_t bytes = any | (any >> 32);
    bytes |= bytes >> 16;
    bytes |= bytes >> 8;
    const uint32_t zBits = uint32_t(bytes & 0xff);
    lo[0] = o[0] + xLo;
    hi[0] = o[0] + xHi;
    lo[1] = o[1] + (__builtin_ctzll(any) >> 3);
    hi[1] = o[1] + ((63 - __builtin_clzll(any)) >> 3);
    lo[2] = o[2] + __builtin_ctz(zBits);
    hi[2] = o[2] + (31 - __builtin_clz(zBits));
    return true;
}

// The instance boxes binned on a grid over x and z (a field's clouds lie side by side): a
// point tests only the boxes of its cell, in ascending order, so the nearest box centre it
// finds is the one a scan of every box finds (a scan of 3000 boxes per leaf was most of the
// light's time on a sky of millions of leaves).
struct InstanceBins {
    double x0 = 0, z0 = 0, inv = 0;
    int nx = 0, nz = 0;
    std::vector<std::vector<int32_t>> bins;
    std::vector<int32_t> all;

    explicit InstanceBins(const std::vector<std::array<double, 6>>& boxes)
    {
        double x1 = -1e300, z1 = -1e300;
        x0 = z0 = 1e300;
        bool finite = true;
        for (const auto& b : boxes) {
            for (double v : b) finite = finite && std::isfinite(v);
            x0 = std::min(x0, b[0]), z0 = std::min(z0, b[2]), x1 = std::max(x1, b[3]), z1 = std::max(z1, b[5]);
        }
        for (size_t k = 0; k < boxes.size(); ++k) all.push_back(int32_t(k));
        if (!finite || boxes.size() < 64 || !(x1 > x0) || !(z1 > z0)) return;  // few or odd boxes: scan them all
        const double cell = std::sqrt((x1 - x0) * (z1 - z0) / double(boxes.size()));
        nx = int(std::min(1024.0, std::floor((x1 - x0) / cell) + 1)), nz = int(std::min(1024.0, std::floor((z1 - z0) / cell) + 1));
        inv = std::min(double(nx) / (x1 - x0), double(nz) / (z1 - z0));
        bins.resize(size_t(nx) * size_t(nz));
        for (size_t k = 0; k < boxes.size(); ++k) {
            const auto& b = boxes[k];
            for (int i = cellOf(b[0], x0, nx); i <= cellOf(b[3], x0, nx); ++i)
                for (int j = cellOf(b[2], z0, nz); j <= cellOf(b[5], z0, nz); ++j) bins[size_t(i) * size_t(nz) + size_t(j)].push_back(int32_t(k));
        }
    }
    int cellOf(double v, double o, int n) const { return int(std::max(0.0, std::min(double(n - 1), std::floor((v - o) * inv)))); }
    // The boxes that may hold a point at (x, z), ascending.
    const std::vector<int32_t>& at(double x, double z) const
    {
        if (bins.empty()) return all;
        return bins[size_t(cellOf(x, x0, nx)) * size_t(nz) + size_t(cellOf(z, z0, nz))];
    }
};

} // namespace

CloudBoxes findClouds(const FogGrid& grid)
{
    CloudBoxes out;
    const FogGridData& d = grid.data();
    const FogTree& tree = d.tree;
    const BBox3 wb = d.worldBBox;
    out.gridYMin = wb.min.y;
    out.gridYInv = wb.max.y > wb.min.y ? 1.0 / (wb.max.y - wb.min.y) : 0.0;
    out.leafCloud.assign(tree.leafCount, -1);
    if (grid.empty()) return out;
    // Leaf origins and active boxes, by a walk over the tree.
    struct LeafInfo {
        int32_t o[3];
        int32_t lo[3], hi[3];
    };
    std::vector<LeafInfo> info(tree.leafCount);
    std::vector<char> active(tree.leafCount, 0);
    bool tiles = false;
    for (const FogTree::RootEntry& e : tree.root) {
        if (e.upper < 0) {
            tiles = tiles || e.active;
            continue;
        }
        const FogTree::Upper& up = tree.uppers[size_t(e.upper)];
        const int32_t uo[3] = {e.x, e.y, e.z};
        for (uint32_t a = 0; a < UpperLevel::kCount; ++a) {
            if (up.child[a] < 0) {
                tiles = tiles || FogTree::bit(up.tileActive, a);
                continue;
            }
            const FogTree::Lower& low = tree.lowers[size_t(up.child[a])];
            int32_t lo3[3];
            UpperLevel::coordOf(uo, a, lo3);
            for (uint32_t b = 0; b < LowerLevel::kCount; ++b) {
                const int32_t li = low.child[b];
                if (li < 0) {
                    tiles = tiles || FogTree::bit(low.tileActive, b);
                    continue;
                }
                LeafInfo& L = info[size_t(li)];
                LowerLevel::coordOf(lo3, b, L.o);
                // The mask, also of a leaf whose values a partial read left undecoded.
                active[size_t(li)] = leafActiveBox(tree.valueMask(size_t(li)), L.o, L.lo, L.hi);
            }
        }
    }
    // Union-find over 26-connected active leaves.
    std::vector<int32_t> parent(tree.leafCount);
    std::iota(parent.begin(), parent.end(), 0);
    auto find = [&](int32_t x) {
        while (parent[size_t(x)] != x) {
            parent[size_t(x)] = parent[size_t(parent[size_t(x)])];
            x = parent[size_t(x)];
        }
        return x;
    };
    auto key = [](int32_t x, int32_t y, int32_t z) {
        return (uint64_t(uint32_t(x >> 3) & 0x1FFFFF) << 42) | (uint64_t(uint32_t(y >> 3) & 0x1FFFFF) << 21) |
               uint64_t(uint32_t(z >> 3) & 0x1FFFFF);
    };
    std::unordered_map<uint64_t, int32_t> byOrigin;
    byOrigin.reserve(tree.leafCount * 2);
    for (size_t i = 0; i < tree.leafCount; ++i)
        if (active[i]) byOrigin.emplace(key(info[i].o[0], info[i].o[1], info[i].o[2]), int32_t(i));
    for (size_t i = 0; i < tree.leafCount; ++i) {
        if (!active[i]) continue;
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dz = -1; dz <= 1; ++dz) {
                    if (!dx && !dy && !dz) continue;
                    const auto it = byOrigin.find(key(info[i].o[0] + 8 * dx, info[i].o[1] + 8 * dy, info[i].o[2] + 8 * dz));
                    if (it == byOrigin.end()) continue;
                    const int32_t ra = find(int32_t(i)), rb = find(it->second);
                    if (ra != rb) parent[size_t(std::max(ra, rb))] = std::min(ra, rb);
                }
    }
    // A grid baked by cloudbake knows its instances' world boxes: a leaf belongs to the
    // instance whose box holds the centre of its active voxels (the nearest box centre
    // when several do); a leaf in none keeps its connected blob.
    const std::vector<std::array<double, 6>> instances = parseInstanceBoxes(grid);
    std::vector<int32_t> group(tree.leafCount, -1);
    const int32_t blobBase = int32_t(instances.size());
    for (size_t i = 0; i < tree.leafCount; ++i)
        if (active[i]) group[i] = blobBase + find(int32_t(i));
    const InstanceBins bins(instances);
    // Each leaf on its own (the result does not depend on the threads).
    tbb::parallel_for(tbb::blocked_range<size_t>(0, instances.empty() ? 0 : tree.leafCount, 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) {
            if (!active[i]) continue;
            const Vec3 c = d.indexToWorld.apply(Vec3{0.5 * (info[i].lo[0] + info[i].hi[0]), 0.5 * (info[i].lo[1] + info[i].hi[1]),
                                                     0.5 * (info[i].lo[2] + info[i].hi[2])});
            // Else (a coarse level's leaf, centre in no box) the nearest box within its half diagonal.
            const double reach = 0.5 * length(d.indexToWorld.applyLinear(Vec3{double(info[i].hi[0] - info[i].lo[0] + 1),
                                                                               double(info[i].hi[1] - info[i].lo[1] + 1),
                                                                               double(info[i].hi[2] - info[i].lo[2] + 1)}));
            double bestOut = reach, best = 1e300;
            for (const int32_t k : bins.at(c.x, c.z)) {
                const auto& b = instances[size_t(k)];
                const Vec3 e{std::max({b[0] - c.x, 0.0, c.x - b[3]}), std::max({b[1] - c.y, 0.0, c.y - b[4]}), std::max({b[2] - c.z, 0.0, c.z - b[5]})};
                const double out = length(e), dist = length(c - Vec3{0.5 * (b[0] + b[3]), 0.5 * (b[1] + b[4]), 0.5 * (b[2] + b[5])});
                if (out < bestOut || (out == bestOut && out <= reach && dist < best)) bestOut = out, best = dist, group[i] = k;
            }
        }
    });
    // Clouds numbered by their smallest leaf index (deterministic); boxes of active voxels.
    std::vector<int32_t> cloudOfRoot(size_t(blobBase) + tree.leafCount, -1);
    std::vector<std::array<int32_t, 6>> boxes;
    for (size_t i = 0; i < tree.leafCount; ++i) {
        if (!active[i]) continue;
        const int32_t r = group[i];
        if (cloudOfRoot[size_t(r)] < 0) {
            cloudOfRoot[size_t(r)] = int32_t(boxes.size());
            boxes.push_back({INT32_MAX, INT32_MAX, INT32_MAX, INT32_MIN, INT32_MIN, INT32_MIN});
        }
        const int32_t c = cloudOfRoot[size_t(r)];
        out.leafCloud[i] = c;
        auto& b = boxes[size_t(c)];
        for (int k = 0; k < 3; ++k) {
            b[size_t(k)] = std::min(b[size_t(k)], info[i].lo[k]);
            b[size_t(k) + 3] = std::max(b[size_t(k) + 3], info[i].hi[k]);
        }
    }
    // A leaf that holds values but no active voxel (a trilinear ramp, values left inactive)
    // belongs to the cloud of an active leaf it touches (the smallest id, deterministic):
    // its samples then take that cloud's box, not the grid's, which would change with
    // whatever else the grid holds. Every grid, one cloud or many, is shaded per cloud.
    (void)tiles;
    for (size_t i = 0; i < tree.leafCount; ++i) {
        if (active[i]) continue;
        int32_t best = -1;
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dz = -1; dz <= 1; ++dz) {
                    const auto it = byOrigin.find(key(info[i].o[0] + 8 * dx, info[i].o[1] + 8 * dy, info[i].o[2] + 8 * dz));
                    if (it == byOrigin.end()) continue;
                    const int32_t c = out.leafCloud[size_t(it->second)];
                    if (c >= 0 && (best < 0 || c < best)) best = c;
                }
        out.leafCloud[i] = best;
    }
    for (const auto& b : boxes) {
        BBox3 w;
        for (int c = 0; c < 8; ++c) {
            const Vec3 corner((c & 1) ? b[3] + 1.0 : b[0] - 1.0, (c & 2) ? b[4] + 1.0 : b[1] - 1.0, (c & 4) ? b[5] + 1.0 : b[2] - 1.0);
            w.expand(d.indexToWorld.apply(corner));
        }
        out.yMin.push_back(w.min.y);
        out.yInv.push_back(w.max.y > w.min.y ? 1.0 / (w.max.y - w.min.y) : 0.0);
    }
    return out;
}

} // namespace cloudbake::render
