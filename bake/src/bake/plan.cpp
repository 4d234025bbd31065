// The bake's plan, without OpenVDB (see baker.h): the candidate leaves and the ellipsoids
// that may touch each, the estimates and the limits checked before anything is allocated,
// and the evaluation of one leaf (baker.cpp fills the OpenVDB tree with it).
#include "cloudbake/bake/baker.h"
#include "bake/plan.h"

#include "cloudbake/error.h"
#include "cloudbake/strings.h"
#include "cloudbake/progress.h"


#include "cloudbake/system.h"

#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>

namespace cloudbake::bake {
namespace {

constexpr int kLeafDim = 8;  // OpenVDB's LeafNode<float, 3>

// OpenVDB indexes with int32; keep every index (plus a leaf of margin) well inside.
constexpr double kMaxIndex = double(1 << 30);

// OpenVDB's linear transform refuses scales whose cube is within ~1e-15 of zero
// ("Non-zero scale values required" below 1e-5); stay a decade above.
constexpr double kMinVoxelSize = 1e-4;

// Memory the bake may plan for: physical memory, or the address-space limit when lower.
double memoryBudgetBytes()
{
    double bytes = double(physicalMemoryBytes());
    struct rlimit rl;
    if (::getrlimit(RLIMIT_AS, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY)
        bytes = bytes > 0 ? std::min(bytes, double(rl.rlim_cur)) : double(rl.rlim_cur);
    return bytes > 0 ? bytes : 16e9;
}

std::string fmt(double v)
{
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
}

int64_t floorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

struct IndexBox {
    int64_t lo[3], hi[3];
};

// Index box of ellipsoid i: voxels whose positions (index·voxelSize) may lie inside.
IndexBox indexBoxOf(const FieldEllipsoid& e, double voxelSize)
{
    IndexBox b;
    for (int k = 0; k < 3; ++k) {
        b.lo[k] = int64_t(std::floor(e.boxMin[size_t(k)] / voxelSize));
        b.hi[k] = int64_t(std::ceil(e.boxMax[size_t(k)] / voxelSize));
    }
    return b;
}

// The leaf indices (origin / 8) of a tile box's side, inclusive; open sides reach far past
// any index OpenVDB can hold.
int64_t firstLeafIn(int64_t lo) { return lo == -kUnbounded ? INT64_MIN / 16 : floorDiv(lo + kLeafDim - 1, kLeafDim); }
int64_t lastLeafIn(int64_t hi) { return hi == kUnbounded ? INT64_MAX / 16 : floorDiv(hi, kLeafDim) - 1; }

// Clip the leaf ranges lo/hi (x, y, z; inclusive) to a tile box (x, z).
void clipLeafRange(int64_t lo[3], int64_t hi[3], const TileBox* tile)
{
    if (!tile) return;
    for (int a = 0; a < 2; ++a) {
        const int k = a == 0 ? 0 : 2;
        lo[k] = std::max(lo[k], firstLeafIn(tile->lo[a]));
        hi[k] = std::min(hi[k], lastLeafIn(tile->hi[a]));
    }
}

} // namespace

std::vector<LeafTask> listLeaves(const DensityField& field, double voxelSize, const TileBox* tile)
{
    std::vector<std::pair<std::array<int32_t, 3>, uint32_t>> pairs;
    // A leaf's voxel positions lie within 3.5·√3 voxels of its centre.
    const double leafRadius = 0.5 * (kLeafDim - 1) * std::sqrt(3.0) * voxelSize * 1.0001;
    const auto& es = field.ellipsoids();
    for (size_t i = 0; i < es.size(); ++i) {
        const IndexBox b = indexBoxOf(es[i], voxelSize);
        int64_t lo[3], hi[3];
        for (int k = 0; k < 3; ++k) {
            lo[k] = floorDiv(b.lo[k], kLeafDim);
            hi[k] = floorDiv(b.hi[k], kLeafDim);
        }
        clipLeafRange(lo, hi, tile);
        for (int64_t x = lo[0]; x <= hi[0]; ++x)
            for (int64_t y = lo[1]; y <= hi[1]; ++y)
                for (int64_t z = lo[2]; z <= hi[2]; ++z) {
                    const Vec3 centre = {(double(x * kLeafDim) + 0.5 * (kLeafDim - 1)) * voxelSize,
                                         (double(y * kLeafDim) + 0.5 * (kLeafDim - 1)) * voxelSize,
                                         (double(z * kLeafDim) + 0.5 * (kLeafDim - 1)) * voxelSize};
                    if (!field.mayTouchBall(i, centre, leafRadius)) continue;
                    pairs.push_back({{int32_t(x * kLeafDim), int32_t(y * kLeafDim), int32_t(z * kLeafDim)}, uint32_t(i)});
                }
    }
    std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) {
        return a.first < b.first || (a.first == b.first && a.second < b.second);
    });
    std::vector<LeafTask> tasks;
    for (const auto& p : pairs) {
        if (tasks.empty() || tasks.back().origin != p.first) tasks.push_back({p.first, {}});
        tasks.back().ellipsoids.push_back(p.second);
    }
    return tasks;
}


std::vector<std::array<double, 3>> footprintSamples(const FieldEllipsoid& e, double voxelSize)
{
    constexpr int K = kFootprintSamples;
    std::vector<std::array<double, 3>> out;
    out.reserve(size_t(K) * K);
    const double x0 = e.boxMin[0], x1 = e.boxMax[0], z0 = e.boxMin[2], z1 = e.boxMax[2];
    double sum = 0;
    for (int i = 0; i < K; ++i)
        for (int j = 0; j < K; ++j) {
            const double x = x0 + (i + 0.5) / K * (x1 - x0), z = z0 + (j + 0.5) / K * (z1 - z0);
            // The local x/z of the point (R_yᵀ, as FieldEllipsoid::normalized), then the chord's
            // half length over b: sqrt(1 − (lx/a)² − (lz/c)²).
            const double dx = x - e.center[0], dz = z - e.center[2];
            const double lx = (e.cosY * dx - e.sinY * dz) / e.radii[0], lz = (e.sinY * dx + e.cosY * dz) / e.radii[2];
            const double u = lx * lx + lz * lz;
            if (!(u < 1.0)) continue;
            const double w = std::sqrt(1.0 - u);
            out.push_back({x, z, w});
            sum += w;
        }
    const double volume = e.mesh ? e.meshVolume / (voxelSize * voxelSize * voxelSize)
                                 : 4.18879020478639098 * (e.radii[0] / voxelSize) * (e.radii[1] / voxelSize) * (e.radii[2] / voxelSize);
    if (sum > 0)
        for (auto& s : out) s[2] *= volume / sum;
    return out;
}

BakeEstimate estimateBake(const DensityField& field, double voxelSize, const TileBox* clip)
{
    BakeEstimate e;
    const auto& es = field.ellipsoids();
    const double leaf = double(kLeafDim) * voxelSize;
    for (const FieldEllipsoid& el : es) {
        // The leaf box around the ellipsoid (clipped to the tile): the work bound.
        int64_t lo[3], hi[3];
        for (int k = 0; k < 3; ++k) {
            lo[k] = int64_t(std::clamp(std::floor(el.boxMin[size_t(k)] / leaf), -4e18, 4e18));
            hi[k] = int64_t(std::clamp(std::floor(el.boxMax[size_t(k)] / leaf), -4e18, 4e18));
        }
        clipLeafRange(lo, hi, clip);
        if (lo[0] > hi[0] || lo[2] > hi[2]) continue;
        double leaves = 1.0;
        for (int k = 0; k < 3; ++k) leaves *= double(hi[k] - lo[k]) + 1.0;
        e.candidateVoxels += leaves * double(kLeafDim * kLeafDim * kLeafDim);
        // A mesh's SDF covers its box and a leaf around it (mesh_depth.h), clipped or not.
        if (el.mesh) {
            double sdfLeaves = 1.0;
            for (int k = 0; k < 3; ++k)
                sdfLeaves *= std::floor(el.boxMax[size_t(k)] / leaf) - std::floor(el.boxMin[size_t(k)] / leaf) + 3.0;
            e.meshVoxels += sdfLeaves * double(kLeafDim * kLeafDim * kLeafDim);
        }
        // Volume of the ellipsoid in voxels: (4/3)π·a·b·c / voxel³ (divided first: no overflow);
        // in a tile, the share of its footprint's chords that falls inside.
        const double volume = el.mesh ? el.meshVolume / voxelSize / voxelSize / voxelSize
                                      : 4.18879020478639098 * (el.radii[0] / voxelSize) * (el.radii[1] / voxelSize) *
                                            (el.radii[2] / voxelSize);
        bool inside = !clip;
        if (clip) {
            inside = true;
            for (int a = 0; a < 2; ++a) {
                const int k = a == 0 ? 0 : 2;
                const double vlo = std::floor(el.boxMin[size_t(k)] / voxelSize), vhi = std::ceil(el.boxMax[size_t(k)] / voxelSize);
                inside = inside && double(clip->lo[a]) <= vlo && vhi < double(clip->hi[a]);
            }
        }
        if (inside || !std::isfinite(volume)) {
            e.activeVoxels += volume;
        } else {
            for (const auto& s : footprintSamples(el, voxelSize))
                if (clip->holds(0, int64_t(std::llround(s[0] / voxelSize))) && clip->holds(1, int64_t(std::llround(s[1] / voxelSize))))
                    e.activeVoxels += s[2];
        }
    }
    if (es.empty()) return e;
    double bbox = 1.0;
    for (int k = 0; k < 3; ++k) {
        double lo = std::floor(field.boxMin()[size_t(k)] / voxelSize);
        double hi = std::ceil(field.boxMax()[size_t(k)] / voxelSize);
        if (clip && k != 1) {
            const int a = k == 0 ? 0 : 1;
            if (clip->lo[a] != -kUnbounded) lo = std::max(lo, double(clip->lo[a]));
            if (clip->hi[a] != kUnbounded) hi = std::min(hi, double(clip->hi[a]) - 1.0);
        }
        e.indexMin[size_t(k)] = int64_t(std::clamp(lo, -4e18, 4e18));
        e.indexMax[size_t(k)] = int64_t(std::clamp(hi, -4e18, 4e18));
        bbox *= std::max(0.0, hi - lo + 1.0);
    }
    e.bboxVoxels = bbox;
    return e;
}

double bakeMemoryBytes(const BakeEstimate& e)
{
    // Every candidate leaf may be allocated: the node (masks, origin, buffer header), its
    // 2 KiB of values on the heap (sizeof does not count them), and its task entry.
    const double leafBytes = double(kLeafNodeBytes) + 512.0 * sizeof(float) + 48.0;
    // A mesh's SDF: a leaf per SDF leaf, and meshToVolume's own working trees (about as much again).
    return (e.candidateVoxels + 2.0 * e.meshVoxels) / 512.0 * leafBytes;
}

void checkBakeIndexRange(const BakeEstimate& e, double voxelSize, const SourceRef& voxelRef)
{
    // Index range first: a voxel size tiny relative to the cloud is a template error, not a limit.
    for (int k = 0; k < 3; ++k) {
        const double lo = double(e.indexMin[size_t(k)]), hi = double(e.indexMax[size_t(k)]);
        if (std::fabs(lo) >= kMaxIndex || std::fabs(hi) >= kMaxIndex)
            voxelRef.fail("found voxel size " + fmt(voxelSize) +
                          ", too small for the cloud: its voxel indices pass ±2^30 (OpenVDB's 32-bit index range); "
                          "expected a voxel size of at least " +
                          fmt(voxelSize * std::max(std::fabs(lo), std::fabs(hi)) / (kMaxIndex / 2)));
    }
    if (!std::isfinite(e.activeVoxels) || !std::isfinite(e.bboxVoxels))
        voxelRef.fail("found voxel size " + fmt(voxelSize) + ", too small for the cloud (the voxel count overflows)");
    if (voxelSize < kMinVoxelSize)
        voxelRef.fail("found voxel size " + fmt(voxelSize) + ", expected at least 1e-4 world units (OpenVDB's "
                      "linear transform needs a larger scale); scale the template up instead");
}

void checkBakeLimits(const BakeEstimate& e, double voxelSize, uint64_t maxVoxels, const SourceRef& voxelRef)
{
    checkBakeIndexRange(e, voxelSize, voxelRef);
    const auto span = [&](int k) { return std::to_string(e.indexMax[size_t(k)] - e.indexMin[size_t(k)] + 1); };
    if (e.activeVoxels > double(maxVoxels)) {
        throwLimit("refusing to bake: an estimated " + fmt(e.activeVoxels) +
                   " active voxels (the shapes' volume at voxel size " + fmt(voxelSize) + "; index bbox " + span(0) +
                   "x" + span(1) + "x" + span(2) + " = " + fmt(e.bboxVoxels) + " voxels) exceeds --max-voxels " +
                   std::to_string(maxVoxels) + "; use a larger --voxel-size or raise --max-voxels, or bake it in tiles "
                   "(cloudbake plan INPUT --tiles N)");
    }
    // Memory: every candidate leaf may be allocated.
    const double needBytes = bakeMemoryBytes(e);
    const double budget = memoryBudgetBytes();
    if (needBytes > 0.5 * budget)
        throwLimit("refusing to bake: an estimated " + fmt(e.activeVoxels) + " active voxels in " +
                   fmt(e.candidateVoxels / 512.0) + " candidate leaves need about " +
                   formatBytes(needBytes) + ", more than half of the memory available (" + formatBytes(budget) +
                   "); use a larger --voxel-size, or bake it in tiles (cloudbake plan INPUT --tiles N)");
    // Thin shapes have little volume but many leaves to visit: bound the work too.
    if (e.candidateVoxels > 8.0 * double(maxVoxels))
        throwLimit("refusing to bake: the shapes' leaf boxes hold " + fmt(e.candidateVoxels) +
                   " voxels to evaluate (estimated active voxels " + fmt(e.activeVoxels) + ", voxel size " +
                   fmt(voxelSize) + "), more than 8 x --max-voxels " + std::to_string(maxVoxels) +
                   "; use a larger --voxel-size or raise --max-voxels");
}

size_t countCandidateLeaves(const DensityField& field, double voxelSize, const TileBox* tile)
{
    return listLeaves(field, voxelSize, tile).size();
}

LeafValues evaluateLeaf(const DensityField& field, const LeafTask& task, double voxelSize, float* values, uint64_t* mask,
                        float* velocity)
{
    float rho[512];
    LeafValues out;
    out.evaluated = field.densityLeaf(task.ellipsoids.data(), task.ellipsoids.size(), task.origin.data(), voxelSize, rho, velocity);
    for (int w = 0; w < 8; ++w) {
        uint64_t bits = 0;
        for (int b = 0; b < 64; ++b) {
            const int i = 64 * w + b;
            float v = rho[i];
            if (!std::isfinite(v)) {
                out.nonFinite = true;
                v = 0.0f;
            }
            // Only voxels with density > 0 are active (docs/FORMATS.md, "The baked grid").
            if (v > 0.0f) bits |= uint64_t(1) << b;
            else {
                v = 0.0f;
                if (velocity) velocity[3 * i] = velocity[3 * i + 1] = velocity[3 * i + 2] = 0.0f;  // the background
            }
            values[i] = v;
        }
        mask[w] = bits;
        out.active += uint32_t(__builtin_popcountll(bits));
    }
    return out;
}

} // namespace cloudbake::bake
