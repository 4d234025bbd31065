// volume/velocity_field.h (private to render/src) — the `velocity` grid of a file as three
// float grids (x, y, z in world units per second) on the density's own tree, for motion blur
// (cloudrender --shutter, integrators/motion.h). Each component is a FogGrid with the
// density's nodes, leaves and transform and the velocity's values in the leaves, so that the
// marcher's trilinear sampler (traversal.h) samples it unchanged. Outside the density's leaves
// (tiles, empty space) the velocity is 0: cloudbake writes it active exactly where the density
// is, and there is no density to carry elsewhere.
#pragma once

#include "cloudbake/render/grid_io.h"

#include <string>

namespace cloudbake::render {

// The velocity grid's name cloudbake writes (and Blender's Volume looks for by default).
inline const char* const kVelocityGrid = "velocity";

struct VelocityField {
    FogGrid component[3];  // world x, y, z velocity, m/s
};

// The `velocity` grid of `density`'s file, read through the OpenVDB module at every voxel of
// the density's leaves. Error(Input) naming the file when it has no vec3s grid `velocity` (a
// still bake, --no-velocity), when it is a NanoVDB file, or when the module cannot read it;
// Error(Usage) for the tiles of a bake given as several files.
VelocityField loadVelocityField(const FogGrid& density);

// The frame rate the velocity's seconds are counted in: the density's cloudbake_fps metadata
// (cloudbake writes it on every animated frame), or 0 when the grid has none.
double gridFramesPerSecond(const FogGrid& density);

} // namespace cloudbake::render
