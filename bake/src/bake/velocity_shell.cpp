// The velocity grid's shell beyond the density (see velocity_shell.h).
#include "bake/velocity_shell.h"

#include <openvdb/tools/Morphology.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <vector>

namespace cloudbake::bake {
namespace {

using VecLeaf = openvdb::Vec3STree::LeafNodeType;
using FloatLeaf = openvdb::FloatTree::LeafNodeType;
constexpr int64_t kLeafDim = 8;
// Ellipsoids are bucketed by blocks of this many voxels (a multiple of the leaf: a leaf lies in one).
constexpr int64_t kBlock = 128;

int64_t floorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

using BlockKey = std::array<int64_t, 3>;

// For each block that holds a leaf of `leaves`, the ellipsoids (ascending) whose box widened
// by `margin` meets it (only those blocks: a sky's ellipsoids span far more).
template <class LeafT>
std::map<BlockKey, std::vector<uint32_t>> bucketEllipsoids(const DensityField& field, double voxelSize, double margin,
                                                           const std::vector<LeafT*>& leaves)
{
    std::map<BlockKey, std::vector<uint32_t>> blocks;
    for (const LeafT* leaf : leaves) {
        const openvdb::Coord o = leaf->origin();
        blocks[{floorDiv(o.x(), kBlock), floorDiv(o.y(), kBlock), floorDiv(o.z(), kBlock)}];
    }
    const auto& es = field.ellipsoids();
    for (size_t i = 0; i < es.size(); ++i) {
        int64_t lo[3], hi[3];
        for (int k = 0; k < 3; ++k) {
            lo[k] = floorDiv(int64_t(std::floor((es[i].boxMin[size_t(k)] - margin) / voxelSize)), kBlock);
            hi[k] = floorDiv(int64_t(std::ceil((es[i].boxMax[size_t(k)] + margin) / voxelSize)), kBlock);
        }
        for (int64_t x = lo[0]; x <= hi[0]; ++x)
            for (int64_t y = lo[1]; y <= hi[1]; ++y)
                for (int64_t z = lo[2]; z <= hi[2]; ++z) {
                    const auto b = blocks.find({x, y, z});
                    if (b != blocks.end()) b->second.push_back(uint32_t(i));
                }
    }
    return blocks;
}

// The owning ellipsoid's velocity at p (velocity_shell.h); (0, 0, 0) if none is near, which a
// voxel of the shell never is (it lies within the shell of some density voxel's ellipsoid box).
openvdb::Vec3s shellVelocity(const DensityField& field, const std::vector<uint32_t>& candidates, const Vec3& p,
                             double margin)
{
    const auto& es = field.ellipsoids();
    double best = 0.0;
    const FieldEllipsoid* owner = nullptr;
    for (const uint32_t i : candidates) {
        const FieldEllipsoid& e = es[i];
        bool near = true;
        for (size_t k = 0; k < 3; ++k) near = near && p[k] >= e.boxMin[k] - margin && p[k] <= e.boxMax[k] + margin;
        if (!near) continue;
        const Vec3 P = e.normalized(p);
        const double r2 = P[0] * P[0] + P[1] * P[1] + P[2] * P[2];
        if (!owner || r2 < best) {
            owner = &e;
            best = r2;
        }
    }
    if (!owner) return openvdb::Vec3s(0.0f);
    const Vec3 v = owner->velocityAt(p);
    return openvdb::Vec3s(float(v[0]), float(v[1]), float(v[2]));
}

bool inBox(const TileBox& box, const openvdb::Coord& origin)
{
    return box.holds(0, origin.x()) && box.holds(1, origin.z());
}

} // namespace

int velocityShellVoxels(const DensityField& field, double voxelSize, double fps)
{
    double vmax = 0.0;
    for (const FieldEllipsoid& e : field.ellipsoids()) {
        const double speed = std::sqrt(e.velocity[0] * e.velocity[0] + e.velocity[1] * e.velocity[1] + e.velocity[2] * e.velocity[2]);
        const double growth = std::max({std::fabs(e.growthRate[0]), std::fabs(e.growthRate[1]), std::fabs(e.growthRate[2])});
        vmax = std::max(vmax, speed + growth);
    }
    if (!(fps > 0.0) || !(voxelSize > 0.0)) return 1;
    const double voxels = std::ceil(vmax / fps / voxelSize);
    if (!(voxels < double(kMaxVelocityShellVoxels))) return kMaxVelocityShellVoxels;  // NaN too
    return std::max(1, int(voxels));
}

TileBox haloBox(const TileBox& tile, int voxels)
{
    const int64_t h = floorDiv(int64_t(voxels) + kLeafDim - 1, kLeafDim) * kLeafDim;
    TileBox out = tile;
    for (int a = 0; a < 2; ++a) {
        if (out.lo[a] != -kUnbounded) out.lo[a] -= h;
        if (out.hi[a] != kUnbounded) out.hi[a] += h;
    }
    return out;
}

void dilateVelocity(openvdb::Vec3SGrid& velocity, const openvdb::FloatGrid& density, const DensityField& field,
                    double voxelSize, int width, const TileBox* keep)
{
    // Topology only: the 26-neighbour pattern grows a cube, which holds the Euclidean ball a
    // shutter's smear reaches. IGNORE_TILES: the bake writes leaves only, and keeps them leaves.
    openvdb::tools::dilateActiveValues(velocity.tree(), width, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                       openvdb::tools::IGNORE_TILES);
    if (keep) {
        auto kept = std::make_shared<openvdb::Vec3STree>(velocity.background());
        for (auto it = velocity.tree().cbeginLeaf(); it; ++it)
            if (inBox(*keep, it->origin())) {
                auto leaf = std::make_unique<VecLeaf>(*it);
                kept->addLeaf(leaf.get());
                leaf.release();
            }
        velocity.setTree(kept);
    }

    const double margin = (double(width) + 1.0) * voxelSize;
    std::vector<VecLeaf*> leaves;
    for (auto it = velocity.tree().beginLeaf(); it; ++it) leaves.push_back(it.getLeaf());
    const auto blocks = bucketEllipsoids(field, voxelSize, margin, leaves);
    const std::vector<uint32_t> none;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), 8), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t n = r.begin(); n != r.end(); ++n) {
            VecLeaf& leaf = *leaves[n];
            const openvdb::Coord o = leaf.origin();
            const FloatLeaf* rho = density.tree().probeConstLeaf(o);
            const auto found = blocks.find({floorDiv(o.x(), kBlock), floorDiv(o.y(), kBlock), floorDiv(o.z(), kBlock)});
            const std::vector<uint32_t>& candidates = found == blocks.end() ? none : found->second;
            for (auto v = leaf.beginValueOn(); v; ++v) {
                if (rho && rho->isValueOn(v.pos())) continue;  // the density's own velocity
                const openvdb::Coord c = v.getCoord();
                // The baker's world position: index times the voxel size, in double.
                const Vec3 p = {double(c.x()) * voxelSize, double(c.y()) * voxelSize, double(c.z()) * voxelSize};
                v.setValue(shellVelocity(field, candidates, p, margin));
            }
        }
    });
}

} // namespace cloudbake::bake
