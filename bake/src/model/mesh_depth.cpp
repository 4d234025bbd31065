// A mesh's signed distance field and normalized depth (see mesh_depth.h).
#include "cloudbake/bake/mesh_depth.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/MeshToVolume.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <stdexcept>

namespace cloudbake::bake {

struct MeshDepth::Impl {
    std::vector<Vec3> world;
    std::shared_ptr<const format::MeshGeometry> geometry;
    double voxelSize = 1.0;
    mutable std::mutex mutex;
    mutable std::atomic<bool> built{false};
    mutable openvdb::FloatGrid::Ptr sdf;
    mutable double maxDepth = 0.0, invMaxDepth = 0.0;
    mutable uint64_t interior = 0;
};

MeshDepth::MeshDepth(std::vector<Vec3> world, std::shared_ptr<const format::MeshGeometry> geometry, double voxelSize,
                     std::string file)
    : mImpl(std::make_unique<Impl>()), mFile(std::move(file))
{
    mImpl->world = std::move(world);
    mImpl->geometry = std::move(geometry);
    mImpl->voxelSize = voxelSize;
}

MeshDepth::~MeshDepth() = default;

void MeshDepth::build() const
{
    Impl& m = *mImpl;
    if (m.built.load(std::memory_order_acquire)) return;
    std::lock_guard<std::mutex> lock(m.mutex);
    if (m.built.load(std::memory_order_relaxed)) return;
    openvdb::initialize();
    // Index-space points in double (the bake's lattice: index = world / voxel size), so a cloud
    // far from the origin keeps its sub-voxel detail.
    std::vector<openvdb::Vec3d> points(m.world.size());
    for (size_t i = 0; i < points.size(); ++i)
        points[i] = openvdb::Vec3d(m.world[i][0] / m.voxelSize, m.world[i][1] / m.voxelSize, m.world[i][2] / m.voxelSize);
    std::vector<openvdb::Vec3I> triangles(m.geometry->triangles.size());
    for (size_t i = 0; i < triangles.size(); ++i) {
        const auto& t = m.geometry->triangles[i];
        triangles[i] = openvdb::Vec3I(t[0], t[1], t[2]);
    }
    const auto xform = openvdb::math::Transform::createLinearTransform(m.voxelSize);
    openvdb::tools::QuadAndTriangleDataAdapter<openvdb::Vec3d, openvdb::Vec3I> adapter(points, triangles);
    // Exterior: the narrow band's minimum (only the sign matters there); interior: filled
    // completely, so every inside voxel has its distance to the surface.
    m.sdf = openvdb::tools::meshToVolume<openvdb::FloatGrid>(adapter, *xform, 2.0f, std::numeric_limits<float>::max());
    // D_max: the deepest interior distance. Interior tiles (none in practice: the interior
    // band is unbounded) would hold −interior width, which is not a distance: leaves only.
    float deepest = 0.0f;
    uint64_t inside = 0;
    for (auto leaf = m.sdf->tree().cbeginLeaf(); leaf; ++leaf)
        for (auto v = leaf->cbeginValueOn(); v; ++v)
            if (*v < 0.0f) {
                deepest = std::max(deepest, -*v);
                ++inside;
            }
    m.maxDepth = double(deepest);
    m.invMaxDepth = deepest > 0.0f ? 1.0 / double(deepest) : 0.0;
    m.interior = inside;
    m.built.store(true, std::memory_order_release);
}

namespace {
// ‖P‖² from a signed distance: (1 − d)², d = −sdf / D_max clamped to [0, 1]; 1 outside.
inline double r2Of(float sdf, double invMaxDepth)
{
    if (!(sdf < 0.0f)) return 1.0;
    const double d = std::min(1.0, -double(sdf) * invMaxDepth);
    const double s = 1.0 - d;
    return s * s;
}
} // namespace

void MeshDepth::leafR2(const int32_t origin[3], double* r2) const
{
    build();
    const Impl& m = *mImpl;
    const auto& tree = m.sdf->tree();
    const openvdb::Coord o(origin[0], origin[1], origin[2]);
    if (const auto* leaf = tree.probeConstLeaf(o)) {
        const float* values = leaf->buffer().data();
        for (size_t v = 0; v < 512; ++v) r2[v] = r2Of(values[v], m.invMaxDepth);
        return;
    }
    // A tile (or the background): one value for the whole leaf.
    const double r = r2Of(tree.getValue(o), m.invMaxDepth);
    for (size_t v = 0; v < 512; ++v) r2[v] = r;
}

double MeshDepth::r2At(const Vec3& world) const
{
    build();
    const Impl& m = *mImpl;
    const openvdb::Vec3d ijk(world[0] / m.voxelSize, world[1] / m.voxelSize, world[2] / m.voxelSize);
    const float sdf = openvdb::tools::BoxSampler::sample(m.sdf->tree(), ijk);
    return r2Of(sdf, m.invMaxDepth);
}

float MeshDepth::distanceAt(int32_t i, int32_t j, int32_t k) const
{
    build();
    return mImpl->sdf->tree().getValue(openvdb::Coord(i, j, k));
}

double MeshDepth::maxDepth() const
{
    build();
    return mImpl->maxDepth;
}

uint64_t MeshDepth::interiorVoxels() const
{
    build();
    return mImpl->interior;
}

} // namespace cloudbake::bake
