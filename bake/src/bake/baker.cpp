// Sparse bake of a DensityField into an OpenVDB FloatGrid (see baker.h); the leaves and their
// values come from plan.cpp (plan.h).
#include "cloudbake/bake/baker.h"
#include "bake/leaf_arena.h"
#include "bake/plan.h"
#include "bake/velocity_shell.h"

#include "cloudbake/error.h"
#include "cloudbake/progress.h"

#include <openvdb/openvdb.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <memory>

namespace cloudbake::bake {
namespace {

using LeafT = openvdb::FloatTree::LeafNodeType;
using VelLeafT = openvdb::Vec3STree::LeafNodeType;
static_assert(sizeof(openvdb::Vec3s) == 3 * sizeof(float), "Vec3s is three packed floats");
static_assert(LeafT::SIZE == 512 && sizeof(LeafT::NodeMaskType) == 64 && sizeof(LeafT) == kLeafNodeBytes,
              "the leaf layout and size of plan.h");

BakedGrid bakeGridImpl(const DensityField& field, double voxelSize, Progress* progress, const SourceRef& densityRef,
                       const TileBox* tile, bool withVelocity, double fps, bool arenaBuffers)
{
    openvdb::initialize();
    // The velocity's shell reaches `shell` voxels past the density; a tile's shell also comes
    // from the density of its neighbours' leaves within that reach, so a tile with velocity
    // evaluates them too (the halo) and keeps only its own leaves (velocity_shell.h).
    const int shell = withVelocity ? velocityShellVoxels(field, voxelSize, fps) : 0;
    const TileBox halo = tile && withVelocity ? haloBox(*tile, shell) : TileBox{};
    const std::vector<LeafTask> tasks = listLeaves(field, voxelSize, tile && withVelocity ? &halo : tile);
    const auto inTile = [&](const LeafTask& task) {
        return !tile || (tile->holds(0, task.origin[0]) && tile->holds(1, task.origin[2]));
    };
    field.prepareMeshes();  // the meshes' SDFs, once, before the parallel fill reads them

    // Fill every candidate leaf in parallel; each task owns its leaf (no shared accessor).
    std::vector<std::unique_ptr<LeafT>> leaves(tasks.size());
    std::vector<std::unique_ptr<VelLeafT>> velLeaves(withVelocity ? tasks.size() : 0);
    std::atomic<bool> nonFinite{false};
    std::atomic<uint64_t> noisePoints{0};
    // Room for every candidate leaf (address space: only the filled leaves' blocks are
    // touched). The density only: the velocity's tree is grown afterwards (its shell), and
    // only an animated frame has one.
    std::shared_ptr<LeafArena> arena;
    if (arenaBuffers) arena = std::make_shared<LeafArena>(sizeof(float) * LeafT::SIZE, tasks.size());
    const ArenaLeavesGuard<LeafT> leavesGuard{leaves, arena.get()};
    tbb::parallel_for(tbb::blocked_range<size_t>(0, tasks.size(), 1), [&](const tbb::blocked_range<size_t>& range) {
        uint64_t evaluated = 0;
        for (size_t t = range.begin(); t != range.end(); ++t) {
            const LeafTask& task = tasks[t];
            float values[LeafT::SIZE];
            float vel[3 * LeafT::SIZE];
            uint64_t mask[8];
            const LeafValues r = evaluateLeaf(field, task, voxelSize, values, mask, withVelocity ? vel : nullptr);
            evaluated += r.evaluated;
            if (r.nonFinite) nonFinite = true;
            if (r.active > 0 && inTile(task)) {
                const openvdb::Coord origin(task.origin[0], task.origin[1], task.origin[2]);
                std::unique_ptr<LeafT> leaf = arena ? makeArenaLeaf<LeafT>(*arena, origin) : nullptr;
                if (!leaf) leaf = std::make_unique<LeafT>(origin, 0.0f, false);
                std::memcpy(leaf->buffer().data(), values, sizeof values);
                for (openvdb::Index w = 0; w < 8; ++w) leaf->getValueMask().template getWord<uint64_t>(w) = mask[w];
                leaves[t] = std::move(leaf);
            }
            if (r.active > 0 && withVelocity) {
                // The same origin and mask: the density's topology, which dilateVelocity() grows.
                auto v = std::make_unique<VelLeafT>(openvdb::Coord(task.origin[0], task.origin[1], task.origin[2]),
                                                    openvdb::Vec3s(0.0f), false);
                std::memcpy(static_cast<void*>(v->buffer().data()), vel, sizeof vel);
                for (openvdb::Index w = 0; w < 8; ++w) v->getValueMask().template getWord<uint64_t>(w) = mask[w];
                velLeaves[t] = std::move(v);
            }
            if (progress && inTile(task)) progress->advance();
        }
        noisePoints += evaluated;
    });
    if (nonFinite)
        densityRef.fail("the density is not finite somewhere in the cloud (NaN or Inf); expected a smaller density_scale");

    // Insert the non-empty leaves serially, in the fixed (sorted) order.
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(voxelSize));
    // Owned with the arena before the first leaf goes in: from here the owner frees them.
    BakedGrid out;
    out.grid = arena ? ownWithArena<openvdb::FloatGrid>(grid, arena) : grid;
    openvdb::FloatTree& tree = grid->tree();
    for (auto& leaf : leaves)
        if (leaf) {
            // Released only once the tree holds it: addLeaf can throw bad_alloc while it
            // allocates the internal nodes above the leaf, and the leaf must not leak then.
            tree.addLeaf(leaf.get());
            leaf.release();
            ++out.leafCount;
        }
    out.activeVoxels = tree.activeVoxelCount();
    openvdb::CoordBBox box;
    if (tree.evalActiveVoxelBoundingBox(box))
        for (int k = 0; k < 3; ++k) {
            out.activeMin[size_t(k)] = box.min()[k];
            out.activeMax[size_t(k)] = box.max()[k];
        }
    out.voxelSize = voxelSize;
    out.noisePoints = noisePoints;
    out.inCoreBytes = uint64_t(tree.memUsage());
    out.candidateLeaves = size_t(std::count_if(tasks.begin(), tasks.end(), inTile));
    if (withVelocity) {
        auto vgrid = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
        vgrid->setName("velocity");
        vgrid->setGridClass(openvdb::GRID_UNKNOWN);
        vgrid->setVectorType(openvdb::VEC_CONTRAVARIANT_RELATIVE);
        vgrid->setTransform(grid->transform().copy());
        for (auto& leaf : velLeaves)
            if (leaf) {
                vgrid->tree().addLeaf(leaf.get());
                leaf.release();
            }
        dilateVelocity(*vgrid, *grid, field, voxelSize, shell, tile);
        out.velocity = vgrid;
    }
    return out;
}

} // namespace

BakedGrid bakeGrid(const DensityField& field, double voxelSize, Progress* progress, const SourceRef& densityRef,
                   const TileBox* tile, bool velocity, double fps, bool arenaBuffers)
{
    try {
        return bakeGridImpl(field, voxelSize, progress, densityRef, tile, velocity, fps, arenaBuffers);
    } catch (const openvdb::Exception& e) {
        // Third-party failures are re-reported at the boundary (exit 1: not a user error).
        throw std::runtime_error(std::string("openvdb: ") + e.what());
    }
}

} // namespace cloudbake::bake
