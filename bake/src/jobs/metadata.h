// jobs/metadata.h — the metadata of one baked grid, shared by the CLI's run (job.cpp) and the
// in-memory bake (in_memory.cpp), so a grid baked either way writes the same bytes.
#pragma once

#include "cloudbake/bake/density.h"
#include "cloudbake/bake/instance.h"
#include "cloudbake/bake/vdb_io.h"

#include <cstdint>

namespace cloudbake::bake {

// Everything but a tile's keys: name, source text and kind, seeds, voxel size, the instance
// boxes at this frame, and the frame, time and fps of an animated grid (`frame` < 0: still).
GridMetadata gridMetadata(const BakeInput& input, const InstanceOptions& opt, const DensityField& field,
                          size_t instanceCount, double voxelSize, int64_t frame, const FrameTime& time, double fps);

} // namespace cloudbake::bake
