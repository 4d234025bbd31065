// cloudbake/bake/mesh_depth.h — a template's closed mesh as macrostructure: its signed
// distance field at the bake's voxel size, and the normalized depth that plays eq. 2.48's
// ‖P_i‖ (docs/FORMATS.md, "Meshes").
//
// The mesh is placed in the world (its template's translate/scale, the instance's scale,
// rotation about +y and translation), converted with OpenVDB's tools::meshToVolume into a
// signed distance field on the bake's own lattice (voxel (i, j, k) at world (i, j, k)·voxel
// size, the interior filled completely), so each bake leaf reads the SDF leaf at the same
// origin. With sdf(p) < 0 inside and D_max = the deepest interior distance (the largest
// −sdf of the mesh),
//   d(p)     = −sdf(p) / D_max            the normalized depth: 0 on the surface, 1 deepest
//   ‖P_i‖    = 1 − d(p)                    1 on the surface, 0 at the deepest point
// so the threshold t = t_B·‖P_i‖ⁿ of eq. 2.48 is t_B at the surface and 0 deepest inside, as
// for an ellipsoid (for a sphere it is exactly the ellipsoid's ‖P_i‖ = |p − c|/r).
//
// The SDF is built once per bake (build(), called by bakeGrid before its parallel fill; the
// point queries build it on first use). This header does not include OpenVDB.
#pragma once

#include "cloudbake/format/mesh.h"
#include "cloudbake/vecmath.h"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace cloudbake::bake {

class MeshDepth {
public:
    // `world`: the mesh's vertices placed in the world; the triangles are the geometry's.
    MeshDepth(std::vector<Vec3> world, std::shared_ptr<const format::MeshGeometry> geometry, double voxelSize,
              std::string file);
    ~MeshDepth();
    MeshDepth(const MeshDepth&) = delete;
    MeshDepth& operator=(const MeshDepth&) = delete;

    // Build the SDF (once; later calls return at once). Not to be called concurrently with
    // itself; every query below is thread-safe after it.
    void build() const;

    // ‖P_i‖² = (1 − d)² at the 512 voxels of the 8³ leaf whose first voxel has index
    // `origin`, in OpenVDB's leaf order, into r2[]; 1.0 (outside, as an ellipsoid's r² ≥ 1)
    // where the voxel is not inside the mesh.
    void leafR2(const int32_t origin[3], double* r2) const;

    // ‖P_i‖² at a world position (the SDF trilinearly interpolated; exact at voxel positions);
    // ≥ 1 outside.
    double r2At(const Vec3& world) const;

    // The signed distance at a voxel index (world units; > 0 outside), for tests.
    float distanceAt(int32_t i, int32_t j, int32_t k) const;
    double maxDepth() const;            // D_max, world units (0: no voxel inside)
    uint64_t interiorVoxels() const;    // voxels with sdf < 0
    const std::string& file() const { return mFile; }

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
    std::string mFile;
};

} // namespace cloudbake::bake
