// cloudbake/bake/in_memory.h — a bake that returns its grids instead of writing them (the
// Python module's `cloudbake.bake()`).
//
// The same steps as runBakeJob() (job.h) for one still grid or one sequence, without the
// output files: instances, field, limits, bake, metadata. writeGrid() (vdb_io.h) of a
// returned frame writes the bytes the CLI writes for the same input and options. A
// sequence's frames are baked one after another (each bake is itself parallel); the CLI
// overlaps a few, which changes no byte.
#pragma once

#include "cloudbake/bake/instance.h"
#include "cloudbake/bake/vdb_io.h"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cloudbake { struct ProgressSink; }

namespace cloudbake::bake {

struct MemoryBakeOptions {
    std::optional<int64_t> seed;       // as --seed (0 ≤ seed ≤ 2^53, else Error(Usage))
    std::optional<double> voxelSize;   // as --voxel-size
    std::string frames;                // as --frames A-B ("": animation.frames, or one still grid)
    int threads = 0;                   // as --threads (0: all cores)
    bool noVelocity = false;           // as --no-velocity
    uint64_t maxVoxels = 0;            // as --max-voxels (0: cloudbake::defaultMaxVoxels())
    int lod = 1;                       // as --lod N: the levels of detail writeGrid() writes beside each grid
};

struct BakedFrame {
    BakedGrid grid;
    GridMetadata meta;
    int64_t frame = -1;                // the frame number, -1 for a still grid
    std::vector<std::string> inputs;   // the files the input was read from (writeGrid refuses them)
};

// Bake `input` (loaded by format::loadInput or parseInput). One frame for a still grid, the
// sequence's frames otherwise (`sequence` says which). With `sink`, its total is set to the
// candidate leaves of every frame before the first is baked, each baked leaf advances it,
// and its stop flag interrupts the bake (Error(Interrupted)). Errors as runBakeJob's.
std::vector<BakedFrame> bakeInMemory(const BakeInput& input, const MemoryBakeOptions& options, ProgressSink* sink,
                                     bool* sequence = nullptr);

} // namespace cloudbake::bake
