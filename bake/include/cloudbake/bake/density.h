// cloudbake/bake/density.h — the density field ρ(p), Taxén (1999) eq. 2.47–2.49.
//
// For ellipsoid i with centre c_i, radii (a_i, b_i, c_i) and rotation R_i about +y,
//   P_i = diag(1/a_i, 1/b_i, 1/c_i) · R_iᵀ · (p − c_i)       (‖P_i‖ = 1 on the boundary)
//   q_i = scale · P_i + c_i   ("space": "ellipsoid", the thesis's form)
//   q   = p / feature_size    ("space": "world")
//   t   = t_B · ‖P_i‖^n                                       eq. 2.48
//   ρ_i = Turbulence(q_i) if Turbulence(q_i) > t, else 0      eq. 2.47
//   ρ(p) = Σ density_scale_i · ρ_i over the ellipsoids containing p (‖P_i‖ < 1)   eq. 2.49
// A mesh of the template (format/mesh.h) is one more entry of the same list: its ‖P_i‖ is
// 1 − its normalized depth (bake/mesh_depth.h), its P_i for the noise the position in the
// frame of its box (centre and half sizes in place of c_i and the radii), and the rest is the
// ellipsoid's code path, eq. 2.47–2.49 unchanged.
// All positions are world positions in double; ellipsoid contributions are summed in float
// in ellipsoid order, the same order everywhere (so the sparse bake and a dense evaluation
// give identical values). In world space the ellipsoids of one instance share q, so one
// Turbulence evaluation serves all of them (exactly; see densityOver()).
//
// Octave count (`noise.octaves` = 0; the thesis's `while (s > pixelsize)`): pixelsize is one voxel
// measured in the noise domain. In ellipsoid space q changes by scale/radius per world
// unit along an axis, so a voxel spans voxel_size·scale/r; we use the smallest radius r of
// that ellipsoid (the axis where the noise is most compressed, so no axis is under-resolved).
// In world space a voxel spans voxel_size/feature_size. `noise.octaves` > 0 fixes the count.
//
// Thread-safety: a DensityField is immutable; evaluate it from any number of threads.
#pragma once

#include "cloudbake/bake/instance.h"
#include "cloudbake/bake/mesh_depth.h"
#include "cloudbake/bake/noise.h"

#include <cstdint>
#include <memory>
#include <vector>

namespace cloudbake::bake {

struct FieldEllipsoid {
    Vec3 center{};  // world
    Vec3 radii{};   // world
    double cosY = 1.0, sinY = 0.0;  // rotation about +y
    NoiseSpace space = NoiseSpace::Ellipsoid;
    double scale = 1.0;          // ellipsoid space
    double invFeature = 1.0;     // world space: 1 / feature_size
    int octaves = 1;
    float t_B = 0.6f;
    double n = 2.0;
    float densityScale = 1.0f;
    uint32_t noiseIndex = 0;     // into DensityField::noises()
    uint32_t instanceIndex = 0;  // the instance it belongs to
    Vec3 boxMin{}, boxMax{};     // world-space bounding box
    // Animation: the noise domain. Ellipsoid space: q = scale·P_i + noiseOrigin, the centre at
    // t = 0 (the noise moves and stretches with the ellipsoid). World space:
    // q = (p − noiseShift) / feature_size with noiseShift = wind·t (the air carries it).
    Vec3 noiseOrigin{};
    Vec3 noiseShift{};
    // A mesh (null: an ellipsoid). center/radii/cosY/sinY are then its box's frame (the noise's
    // P_i); inside and ‖P_i‖ come from the mesh's depth; boxMin/boxMax bound its vertices.
    std::shared_ptr<const MeshDepth> mesh;
    double meshVolume = 0.0;  // world units³, the estimate's active volume
    // Motion (the velocity grid, velocityAt()): the world velocity of the centre (wind +
    // instance velocity + the ellipsoid's own, turned and scaled with its instance), and the
    // growth of the world radii per local axis (scale·growth; 0 for a mesh). Set at every
    // time, t = 0 included; the density never reads them.
    Vec3 velocity{};
    Vec3 growthRate{};

    // P_i for a world position.
    Vec3 normalized(const Vec3& worldPos) const;
    // eq. 2.48: t = t_B · ‖P_i‖^n, from r² = ‖P_i‖².
    float thresholdAt(double r2) const;
    double minRadius() const;
    // The world velocity (m/s) of the point at worldPos: velocity + the expansion about the
    // centre, R_y · (growthRate_i · P_i) (a point at offset d_i along local axis i of radius r_i
    // growing at ġ_i moves at ġ_i·d_i/r_i = ġ_i·P_i).
    Vec3 velocityAt(const Vec3& worldPos) const;
};

class DensityField {
public:
    DensityField(std::vector<FieldEllipsoid> ellipsoids, std::vector<Noise> noises, FlowAngles flow = {});

    // The evolution's per-octave angles (inactive for a still cloud).
    const FlowAngles& flow() const { return mFlow; }

    const std::vector<FieldEllipsoid>& ellipsoids() const { return mEllipsoids; }
    const std::vector<Noise>& noises() const { return mNoises; }

    // density_scale_i · ρ_i(p) (eq. 2.47–2.48); 0 outside the ellipsoid.
    float contribution(size_t i, const Vec3& worldPos) const;
    // ρ(p), eq. 2.49, over every ellipsoid.
    float density(const Vec3& worldPos) const;
    // ρ(p) over a subset (ascending indices), as the baker evaluates one leaf.
    float densityOver(const uint32_t* indices, size_t count, const Vec3& worldPos) const;

    // densityOver() at the 512 voxels of the 8³ leaf whose first voxel has index `origin`
    // (voxel index·voxelSize in world), into out[] in OpenVDB's leaf order (x·64 + y·8 + z).
    // Bit for bit the same values: the same arithmetic per voxel and ellipsoid, in the same
    // order, with the Turbulence of the voxels inside each ellipsoid (or world-space run)
    // evaluated together by thresholdedTurbulenceBatch. Returns the noise points evaluated.
    // With `velocity` (3·512 floats, x y z per voxel), also the density-weighted mean of the
    // contributing ellipsoids' velocityAt() at each voxel (0 where the density is 0): each
    // contribution c_i to the density adds c_i·v_i, summed in double in the same order.
    size_t densityLeaf(const uint32_t* indices, size_t count, const int32_t origin[3], double voxelSize,
                       float* out, float* velocity = nullptr) const;

    // Conservative: false only when ellipsoid i is zero on the whole world-space ball.
    bool mayTouchBall(size_t i, const Vec3& centre, double radius) const;

    // Build every mesh's SDF (mesh_depth.h); bakeGrid calls it before its parallel fill.
    void prepareMeshes() const;
    bool hasMeshes() const { return mHasMeshes; }

    // Union of the ellipsoids' world boxes.
    Vec3 boxMin() const { return mBoxMin; }
    Vec3 boxMax() const { return mBoxMax; }

private:
    std::vector<FieldEllipsoid> mEllipsoids;
    std::vector<Noise> mNoises;
    FlowAngles mFlow;
    std::vector<uint32_t> mAll;  // 0 .. N-1
    Vec3 mBoxMin{}, mBoxMax{};
    bool mHasMeshes = false;
};

// Time in an animation: t seconds after the file's first frame.
struct FrameTime {
    double t = 0.0;          // seconds
    Vec3 wind;               // m/s, world
    double evolution = 0.0;  // rad/s (noise.h, FlowAngles)
};

// Build the field for placed instances at a voxel size (which sets the octave counts), at
// time `time`: each instance moves by (velocity + wind)·t, each ellipsoid by its own
// velocity·t (in template space, so scaled and turned with its instance) and its radii
// change by growth·t; an ellipsoid with a radius ≤ 0 at t is left out. The octave counts
// are those of t = 0, so they never change over a sequence. t = 0 is the still bake exactly.
// Meshes move with their instance only (no velocity, growth or variation of their own); their
// SDFs are built later, by prepareMeshes().
DensityField buildDensityField(const std::vector<Instance>& instances, double voxelSize, const FrameTime& time = {});

} // namespace cloudbake::bake
