// lod_levels.h — the levels of detail of the rendered grid that a view needs (cloudbake
// --lod N writes NAME, NAME_level_1, … at 2×, 4× … the voxel size; marcher.h).
#pragma once

#include "cloudbake/render/camera.h"
#include "cloudbake/render/grid_io.h"

#include <string>
#include <vector>

namespace cloudbake::render {

// How many levels `grid`'s file holds: 1 + the run of NAME_level_1, NAME_level_2, … present.
int levelsInFile(const FogGrid& grid);

// A pixel's angle in radians: the vertical field of view over the image's height.
double pixelAngle(const Camera& camera);

// The coarsest level the view asks for: the footprint at the farthest corner of the grid's
// box, log2(distance·pixelAngle / voxel) + bias, rounded up (the blend reads the level
// above), within 0 … levelsInFile − 1.
int coarsestLevelNeeded(const FogGrid& grid, const Camera& camera, double bias);

// `grid` and its levels 1 … last decoded from `file` (the file `grid` came from): [0] is
// `grid`. A level that is not a float grid on `grid`'s axes is Error(Input).
std::vector<FogGrid> loadLevels(const vdb::GridFile& file, const FogGrid& grid, int last);

// The grid and its levels as a view reads them (cloudrender with levels, one file or the
// tiles of one bake): every leaf of level l is decoded only where the view samples level l —
// where the footprint level L (level_sampler.h) at the leaf, widened by two of its voxels,
// lies in (l − 1, l + 1) (level 0: L < 1; the last level: L > l − 1) — the others keep their
// masks (the cloud boxes and the empty-space skipping need those alone). `fullLevel`: a level
// decoded everywhere (the sun pass's, −1: none), at most the file's last; it is `light`. The camera must not depend on the grid's box
// (the scene gives its position and look-at). `levels` holds [0] = grid … up to the coarsest
// level the view asks for (coarsestLevelNeeded), as loadLevels; a tile's level leaves are
// merged with the other tiles' (a coarse voxel that straddles a cut is active in both tiles,
// each holding its own children's share of the mean: the two are summed).
//
// `dropFiner` (nothing marches level 0 alone: no sea's reflections): the levels finer than
// the one decoded everywhere (`light`, when it is level 1 or coarser) keep only the leaves
// the view samples, the others left out of the tree, a tile's grid whole when its box lies
// where the view does not sample that level (none of its bytes read). The light's level then
// gives the cloud boxes and the empty-space skipping (`skip`, level_sampler.h), and level 0's
// box and active count are the whole grid's.
struct ViewGrids {
    FogGrid grid;
    std::vector<FogGrid> levels;
    uint64_t leaves = 0, leavesDecoded = 0, bytesDecoded = 0;  // over every level read (in the files)
    uint64_t level0Leaves = 0, level0Decoded = 0;               // of level 0 alone
    uint64_t level0Kept = 0;   // level 0's leaves in the tree (decoded or their masks)
    size_t level0Read = 0, sources = 0;  // files whose level 0 was walked, of all
    FogGrid light;       // the level decoded everywhere (fullLevel), when one is
    int lightLevel = -1;
    FogGrid skip;        // the level of the cloud boxes and the empty-space skipping, when not 0
    int skipLevel = 0;
};
ViewGrids loadForView(const vdb::GridFile* file, const std::vector<std::string>& paths, const std::string& gridName, const Camera& camera,
                      double bias, int fullLevel, bool dropFiner = false);

// How many levels of detail a file holds for the grid to render (as levelsInFile).
int levelsInFile(const std::vector<GridInfo>& grids, const std::string& name);

// "levels 0-3" (or "level 2") of the bits of Image::levelsUsed; "" when none.
std::string levelsText(uint32_t used);

} // namespace cloudbake::render
