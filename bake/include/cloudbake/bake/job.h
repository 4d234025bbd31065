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
    int lod = 1;                       // --lod N: levels of detail written (1: level 0 only; bake/src/output/lod.h)
    bool noVelocity = false;           // --no-velocity: an animated bake's frames without the velocity grid
    bool quiet = false;                // --quiet
    bool printInput = false;           // --print-input: the input as read, as JSON
    bool printInstances = false;       // --print-instances: the placed, varied clouds, as JSON
    uint64_t maxVoxels = 0;            // --max-voxels (0: cloudbake::defaultMaxVoxels())
    std::optional<std::string> tile;   // --tile I/N (absent: the whole bake); tiles.h
};

// `cloudbake plan SCENE --tiles N`: the layout and each tile's estimated cost, printed before
// anything is baked; with --sbatch, a Slurm array script that bakes the tiles.
struct PlanJob {
    std::string input;
    std::optional<int> tiles;          // --tiles N (absent: from --tile-size)
    double tileSize = 0;               // --tile-size METRES: N such that tiles are about that wide
    std::optional<int64_t> seed;       // --seed, --voxel-size, --half: as the bake will get them
    std::optional<double> voxelSize;
    bool half = false;
    int lod = 1;                       // --lod N: the tasks bake N levels of detail (the merge makes them again)
    std::string output;                // -o OUT.vdb: the merged grid; tile I is OUT_tile_000I.vdb
    std::string sbatch;                // --sbatch FILE: write the array job script
    int throttle = 0;                  // --throttle K: at most K tasks at once (%K; 0: no limit)
    int cpusPerTask = 2;               // --cpus-per-task C: threads per tile task
    bool missing = false;              // --missing: the script's array holds only tiles whose file is absent
    int nodeCpus = 0;                  // --node-cpus: a node's cores, for tasks per node (0: this machine's)
    double nodeMemory = 0;             // --node-memory: a node's memory in bytes (0: this machine's)
    std::string cloudbakePath;         // the executable the script runs (default: this one)
};

// `cloudbake merge TILE... -o OUT.vdb`: one complete set of tiles → the single bake's bytes.
struct MergeJob {
    std::vector<std::string> tiles;
    std::string output;
    bool quiet = false;
};

// The file of tile I of N for the merged output `output`: OUT.vdb → OUT_tile_000I.vdb (at
// least 4 digits, more when N needs them).
std::string tilePath(const std::string& output, int index, int count);

// OUT.vdb → OUT_0001.vdb for variation i (1-based): Blender's sequence naming.
std::string variationPath(const std::string& output, int i);

// Run the job (its checks included: a voxel size must be finite and > 0, an output is
// needed unless the input is only printed); throws cloudbake::Error with the right exit code. Returns 0.
int runBakeJob(const BakeJob& job);
int runPlanJob(const PlanJob& job);
int runMergeJob(const MergeJob& job);

} // namespace cloudbake::bake
