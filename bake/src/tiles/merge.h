// tiles/merge.h — tiles of one bake (`cloudbake SCENE --tile I/N`) back into one grid.
//
// The files are checked as one complete set before any tree is read: every file a tile
// written by this cloudbake, all of the same bake (cloudbake_scene_hash: the same scene and
// templates, seed, voxel size and half flag), all of the same count N, each index once, and
// none missing (the missing ones are named). Then the trees are read and merged by OpenVDB's
// tools/Merge.h (SumMergeOp over DynamicNodeManager::foreachTopDown, stealing the tiles'
// nodes; the tiles hold disjoint leaves, so the sum is a union), into a grid with the whole
// bake's name, class and transform, and the whole bake's metadata without the tile keys:
// written through writeGrid(), it is byte for byte the file the single bake writes.
#pragma once

#include "cloudbake/bake/vdb_io.h"

#include <string>
#include <vector>

namespace cloudbake::bake {

struct MergedTiles {
    BakedGrid grid;
    GridMetadata meta;   // the whole bake's (no tile keys)
    bool half = false;
    int tileCount = 0;
};

// Error(Usage) for a set that is not one complete bake (names the files and missing tiles),
// Error(Input) for unreadable files or files that are not tiles.
MergedTiles mergeTiles(const std::vector<std::string>& paths);

} // namespace cloudbake::bake
