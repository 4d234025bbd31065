// The velocity grid's shell (velocity_shell.cpp): the bake's velocity made active beyond the
// density, so that a renderer that advects each density lookup by the velocity at the lookup
// point (a semi-Lagrangian step, as Cycles does) finds the motion outside the cloud too and
// can carry the density there. Inside the density the velocity is the bake's (density.h);
// the shell's voxels carry the motion model's velocity at their own position.
// Internal to cloudbake::bake.
#pragma once

#include "cloudbake/bake/baker.h"

#include <openvdb/openvdb.h>

namespace cloudbake::bake {

// The widest shell, in voxels: beyond it a fast motion is still blurred by Cycles, but only
// as far as 16 voxels out of the density (two leaves of halo per tile side, a bounded file).
constexpr int kMaxVelocityShellVoxels = 16;

// The shell's width in voxels: one frame's largest displacement, ceil(vmax / fps / voxelSize),
// at least 1 and at most kMaxVelocityShellVoxels. vmax bounds |velocityAt()| over every
// ellipsoid: |velocity| + its largest growth rate (a point inside moves by at most ġ·‖P‖).
// A pure function of the field, so every tile of a bake computes the same width.
int velocityShellVoxels(const DensityField& field, double voxelSize, double fps);

// The tile box grown by `voxels` (rounded up to whole leaves) on each bounded side: the
// leaves whose density can reach the tile's shell.
TileBox haloBox(const TileBox& tile, int voxels);

// Dilate `velocity` (the density's topology, or more) by `width` voxels in the 26-neighbour
// sense (a cube of side 2·width + 1 about each active density voxel, OpenVDB's
// dilateActiveValues), then give every voxel active in the velocity but not in `density` the
// velocity of the ellipsoid that owns it: of the ellipsoids whose box, widened by the shell,
// holds the voxel, the one of smallest ‖P_i‖ (the lowest index on a tie), its velocityAt()
// there (wind, instance and ellipsoid velocity, growth extrapolated beyond the surface).
// With `keep`, the velocity's leaves whose origin lies outside that box are dropped after
// the dilation (a tile's halo). Values depend on the voxel only: the same for any thread count.
void dilateVelocity(openvdb::Vec3SGrid& velocity, const openvdb::FloatGrid& density, const DensityField& field,
                    double voxelSize, int width, const TileBox* keep);

} // namespace cloudbake::bake
