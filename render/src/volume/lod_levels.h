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

// "levels 0-3" (or "level 2") of the bits of Image::levelsUsed; "" when none.
std::string levelsText(uint32_t used);

} // namespace cloudbake::render
