// Levels of detail by 2×2×2 box restriction (see lod.h).
#include "output/lod.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <memory>

namespace cloudbake::bake {
namespace {

using openvdb::Coord;
using FloatLeaf = openvdb::FloatTree::LeafNodeType;
using VecLeaf = openvdb::Vec3STree::LeafNodeType;

// The level-l index → world map: voxel I of the coarse level is the box of children
// 2I … 2I+1 of the fine one, centred at fine index 2I + ½.
openvdb::math::Transform::Ptr coarserTransform(const openvdb::math::Transform& fine)
{
    openvdb::math::Transform::Ptr t = fine.copy();
    t->preTranslate(openvdb::Vec3d(0.5));
    t->preScale(2.0);
    return t;
}

// The origins of the coarse leaves that hold a child of a fine leaf, sorted (a fixed order).
template <class TreeT>
std::vector<Coord> coarseLeafOrigins(const TreeT& fine)
{
    std::vector<Coord> origins;
    origins.reserve(fine.leafCount() / 4 + 1);
    for (auto it = fine.cbeginLeaf(); it; ++it) {
        const Coord o = it->origin();
        // Floor division by 2 (arithmetic shift), then the coarse leaf that holds it.
        origins.push_back(Coord(o.x() >> 1, o.y() >> 1, o.z() >> 1) & ~(FloatLeaf::DIM - 1));
    }
    std::sort(origins.begin(), origins.end());
    origins.erase(std::unique(origins.begin(), origins.end()), origins.end());
    return origins;
}

// The 8 fine leaves under the coarse leaf at `origin` (null where there is none), in a fixed order.
template <class LeafT, class TreeT>
std::array<const LeafT*, 8> childLeaves(const TreeT& fine, const Coord& origin)
{
    std::array<const LeafT*, 8> out{};
    const int d = int(LeafT::DIM);
    for (int n = 0; n < 8; ++n)
        out[size_t(n)] = fine.probeConstLeaf(Coord(2 * origin.x() + ((n >> 2) & 1) * d, 2 * origin.y() + ((n >> 1) & 1) * d,
                                                   2 * origin.z() + (n & 1) * d));
    return out;
}

// The coarse voxel (offset in a leaf at `origin`) that the fine voxel `ijk` falls in.
inline openvdb::Index coarseOffset(const Coord& ijk, const Coord& origin)
{
    return FloatLeaf::coordToOffset(Coord(ijk.x() >> 1, ijk.y() >> 1, ijk.z() >> 1) - origin);
}

openvdb::FloatGrid::Ptr restrictDensity(const openvdb::FloatGrid& fine)
{
    const std::vector<Coord> origins = coarseLeafOrigins(fine.tree());
    std::vector<std::unique_ptr<FloatLeaf>> leaves(origins.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, origins.size(), 16), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) {
            const Coord& origin = origins[i];
            std::array<float, FloatLeaf::SIZE> sum{};
            auto leaf = std::make_unique<FloatLeaf>(origin, 0.0f, false);
            // Children in a fixed order (leaf by leaf, voxel by voxel): the same float sums
            // whatever the threads.
            for (const FloatLeaf* child : childLeaves<FloatLeaf>(fine.tree(), origin)) {
                if (!child) continue;
                for (auto v = child->cbeginValueOn(); v; ++v) {
                    const openvdb::Index o = coarseOffset(v.getCoord(), origin);
                    sum[o] += *v;
                    leaf->setValueOn(o);
                }
            }
            if (leaf->isEmpty()) continue;
            for (auto v = leaf->beginValueOn(); v; ++v) v.setValue(sum[v.pos()] * 0.125f);
            leaves[i] = std::move(leaf);
        }
    });
    openvdb::FloatGrid::Ptr coarse = openvdb::FloatGrid::create(fine.background());
    for (auto& leaf : leaves)
        if (leaf) {
            // Released once the tree holds it, so a bad_alloc in addLeaf does not leak it.
            coarse->tree().addLeaf(leaf.get());
            leaf.release();
        }
    coarse->setTransform(coarserTransform(fine.transform()));
    coarse->setGridClass(fine.getGridClass());
    return coarse;
}

openvdb::Vec3SGrid::Ptr restrictVelocity(const openvdb::Vec3SGrid& fine, const openvdb::FloatGrid& fineDensity,
                                         const openvdb::FloatGrid& coarseDensity)
{
    using openvdb::Vec3s;
    // Every coarse leaf over a fine velocity leaf: the velocity's shell beyond the density
    // (bake/src/bake/velocity_shell.h) goes on at each level, half as many voxels wide.
    const std::vector<Coord> origins = coarseLeafOrigins(fine.tree());
    std::vector<std::unique_ptr<VecLeaf>> leaves(origins.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, origins.size(), 16), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) {
            const Coord& origin = origins[i];
            std::array<Vec3s, VecLeaf::SIZE> moment, sum;
            moment.fill(Vec3s(0.0f));
            sum.fill(Vec3s(0.0f));
            std::array<float, VecLeaf::SIZE> mass{};
            std::array<uint8_t, VecLeaf::SIZE> count{};
            const auto density = childLeaves<FloatLeaf>(fineDensity.tree(), origin);
            const auto velocity = childLeaves<VecLeaf>(fine.tree(), origin);
            for (size_t n = 0; n < 8; ++n) {
                if (!velocity[n]) continue;
                for (auto v = velocity[n]->cbeginValueOn(); v; ++v) {
                    const openvdb::Index o = coarseOffset(v.getCoord(), origin);
                    sum[o] += *v;
                    ++count[o];
                    if (!density[n]) continue;
                    const float rho = density[n]->getValue(v.pos());
                    moment[o] += *v * rho;
                    mass[o] += rho;
                }
            }
            // Where the coarse density is (mass > 0: its children's density is > 0) the velocity
            // of the box's mass, as before; beyond it the plain mean of the shell's children.
            const FloatLeaf* coarse = coarseDensity.tree().probeConstLeaf(origin);
            auto leaf = std::make_unique<VecLeaf>(origin, Vec3s(0.0f), false);
            for (openvdb::Index o = 0; o < VecLeaf::SIZE; ++o) {
                if (coarse && coarse->isValueOn(o)) leaf->setValueOn(o, mass[o] > 0.0f ? moment[o] / mass[o] : Vec3s(0.0f));
                else if (count[o] > 0) leaf->setValueOn(o, sum[o] / float(count[o]));
            }
            leaves[i] = std::move(leaf);
        }
    });
    openvdb::Vec3SGrid::Ptr out = openvdb::Vec3SGrid::create(fine.background());
    for (auto& leaf : leaves) {
        out->tree().addLeaf(leaf.get());
        leaf.release();
    }
    out->setTransform(coarseDensity.transform().copy());
    out->setGridClass(fine.getGridClass());
    out->setVectorType(fine.getVectorType());
    return out;
}

} // namespace

std::string lodGridName(const std::string& base, int level)
{
    return level == 0 ? base : base + "_level_" + std::to_string(level);
}

std::vector<openvdb::FloatGrid::Ptr> densityLevels(const openvdb::FloatGrid& density, int levels)
{
    std::vector<openvdb::FloatGrid::Ptr> out;
    const openvdb::FloatGrid* fine = &density;
    for (int l = 1; l < levels; ++l) {
        out.push_back(restrictDensity(*fine));
        out.back()->setName(lodGridName(density.getName(), l));
        fine = out.back().get();
    }
    return out;
}

std::vector<openvdb::Vec3SGrid::Ptr> velocityLevels(const openvdb::Vec3SGrid& velocity, const openvdb::FloatGrid& density,
                                                     const std::vector<openvdb::FloatGrid::Ptr>& densityLevels)
{
    std::vector<openvdb::Vec3SGrid::Ptr> out;
    const openvdb::Vec3SGrid* fine = &velocity;
    const openvdb::FloatGrid* fineDensity = &density;
    for (size_t l = 0; l < densityLevels.size(); ++l) {
        out.push_back(restrictVelocity(*fine, *fineDensity, *densityLevels[l]));
        out.back()->setName(lodGridName(velocity.getName(), int(l) + 1));
        fine = out.back().get();
        fineDensity = densityLevels[l].get();
    }
    return out;
}

} // namespace cloudbake::bake
