// cloudbake/bake/vdb_io.h — write a baked grid as .vdb (OpenVDB) or .nvdb (NanoVDB).
//
// .vdb: Blosc compression with the active mask (io::COMPRESS_BLOSC | COMPRESS_ACTIVE_MASK),
// the grid metadata of docs/FORMATS.md ("The baked grid"), optional half-float storage.
// The bytes are OpenVDB's io::Stream's, written by cloudbake's own writer (bake/src/output/
// vdb_writer.h: each leaf compressed once, in parallel, by OpenVDB's own node serialisers). OpenVDB writes a random UUID into every file header;
// ours is hashed from the file's bytes, so the same grid gives the same file, for any thread
// count.
// .nvdb: NanoVDB float grid (Fp16 with half), uncompressed; NanoVDB has no string metadata,
// so only the grid name "density" and class fog volume survive.
// An animated frame's velocity (BakedGrid::velocity) follows the density in the same file:
// a Vec3SGrid in the .vdb (half floats with half), a Vec3f grid in the .nvdb.
// With GridMetadata::lodLevels N > 1, levels 1 … N−1 follow each grid (density_level_1 …
// after density, velocity_level_1 … after velocity; bake/src/output/lod.h), and the .vdb
// is written in io::File's layout, with grid offsets, so a reader can go straight to the
// level it wants; the .nvdb holds the same grids in the same order.
// Every write goes through AtomicOutput: a temporary file in the target's folder, renamed
// when complete; failures are Error(Output) and leave no partial file.
#pragma once

#include "cloudbake/bake/baker.h"

#include <cstdint>
#include <array>
#include <string>
#include <vector>

namespace cloudbake::bake {

// The most levels --lod takes: level 15 has 32768 times the voxel size; a cloud of a few
// kilometres is one voxel long well before that.
constexpr int kMaxLodLevels = 16;

struct GridMetadata {
    std::string name;
    std::string source;      // full text of the template or scene
    std::string sourceKind;  // "template" or "scene"
    int64_t seed = -1;       // variation seed, -1 when none
    int64_t noiseSeed = 0;
    double voxelSize = 0;
    // World boxes of the baked instances (union of each instance's ellipsoid boxes), in
    // instance order: cloudrender's per-cloud alt (eq. 3.20). Written as
    // cloudbake_instance_boxes "xmin ymin zmin xmax ymax zmax;..." (empty: not written).
    std::vector<std::array<double, 6>> instanceBoxes;
    // Animation: the frame this grid is (cloudbake_frame, cloudbake_time in seconds after the
    // first frame, cloudbake_fps); not written for a still grid (frame < 0).
    int64_t frame = -1;
    double time = 0.0;
    double fps = 0.0;
    // A tile of a bake cut into tiles (tiles.h; index 0: the whole bake, no tile metadata):
    // cloudbake_tile_index, cloudbake_tile_count (int64), cloudbake_scene_hash (the bake's
    // identity, bakeIdentity()), cloudbake_tile_layout (TileLayout::text()) and
    // cloudbake_tile_box ("xlo xhi zlo zhi", voxel indices, "-inf"/"+inf" at open sides).
    int tileIndex = 0, tileCount = 0;
    std::string sceneHash, tileLayout, tileBox;
    // --lod N: the levels of detail written beside each grid (1: none), as
    // cloudbake_lod_levels on the density when > 1 (bake/src/output/lod.h).
    int lodLevels = 1;
};

// The metadata text of instance boxes, and back (%.17g: the doubles round-trip exactly).
std::string instanceBoxesText(const std::vector<std::array<double, 6>>& boxes);

enum class OutputFormat { Vdb, NanoVdb };

// From the extension: ".vdb" or ".nvdb"; anything else is Error(Usage).
OutputFormat outputFormatFor(const std::string& path);

// Serialize to bytes (deterministic).
std::string serializeGrid(const BakedGrid& g, const GridMetadata& meta, OutputFormat format, bool half);

// Serialize and write atomically; refuses to overwrite any of `inputs`. Returns bytes written.
size_t writeGrid(const BakedGrid& g, const GridMetadata& meta, const std::string& path, bool half,
                 const std::vector<std::string>& inputs);

} // namespace cloudbake::bake
