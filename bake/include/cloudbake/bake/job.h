// cloudbake/bake/job.h — one `cloudbake` run: input → instances → field → grid(s) → files.
//
// The CLI fills BakeJob from flags and calls runBakeJob(); everything it does is here, so
// other programs (tests, benchmarks) run the same path.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cloudbake::bake {

struct BakeJob {
    std::string input;                 // template or scene file
    std::string output;                // .vdb or .nvdb
    int threads = 0;                   // 0: all cores
    std::optional<int64_t> seed;       // --seed
    std::optional<double> voxelSize;   // --voxel-size
    int variations = 0;                // --variations K (0: one file, no numbering)
    std::string frames;                // --frames A-B ("": animation.frames, or one still grid)
    bool half = false;                 // --half
    bool quiet = false;                // --quiet
    bool printInput = false;           // --print-input: the input as read, as JSON
    bool printInstances = false;       // --print-instances: the placed, varied clouds, as JSON
    uint64_t maxVoxels = 0;            // --max-voxels (0: cloudbake::defaultMaxVoxels())
};

// OUT.vdb → OUT_0001.vdb for variation i (1-based): Blender's sequence naming.
std::string variationPath(const std::string& output, int i);

// Run the job (its checks included: a voxel size must be finite and > 0, an output is
// needed unless the input is only printed); throws cloudbake::Error with the right exit code. Returns 0.
int runBakeJob(const BakeJob& job);

} // namespace cloudbake::bake
