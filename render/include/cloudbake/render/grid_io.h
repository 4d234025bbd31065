// cloudbake/render/grid_io.h — the fog-volume grid cloudrender renders: chosen from a VDB
// or NanoVDB file, decoded by cloudbake's own reader (cloudbake/vdb/reader.h, which lists
// the versions and encodings it reads) into a FogTree, its transform and box checked.
// Every failure is reported as Error(ExitCode::Input) (exit 3) naming the path and, where
// the file could be read that far, its grids and their types.
//
// Grid choice (cloudrender --grid): `gridName` if given, else `density`, else the first float grid
// of class fog volume (or of unknown class: many tools leave the class unset), never a
// level set or a non-float grid.
#pragma once

#include "cloudbake/vdb/grid_info.h"
#include "cloudbake/vdb/reader.h"
#include "cloudbake/vecmath.h"

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace cloudbake::render {

using vdb::FileInfo;
using vdb::GridInfo;
using vdb::describeGrids;
using vdb::fileInfo;
using vdb::kMaxIndexCoord;
using vdb::kMaxIndexExtent;
using vdb::listGrids;

using vdb::FogGridData;  // the decoded tree, transform and derived data (cloudbake/vdb/tree.h)

// A validated float fog volume, ready to render. Cheap to copy (shared, immutable).
class FogGrid {
public:
    FogGrid() = default;
    explicit FogGrid(std::shared_ptr<const FogGridData> data) : mData(std::move(data)) {}

    const FogGridData& data() const { return *mData; }
    bool valid() const { return bool(mData); }
    bool sole() const { return mData.use_count() == 1; }  // no other FogGrid shares the data

    const std::string& name() const;
    const std::string& path() const;
    const GridInfo& info() const;       // the chosen grid as the file describes it
    const std::vector<GridInfo>& fileGrids() const;  // every grid of the file, the chosen one included
    bool empty() const;                 // no active voxels: renders as background
    uint64_t activeVoxelCount() const;
    // World-space box of the density's support: trilinear interpolation is non-zero up to
    // one voxel past the outermost active voxels, so index min−1 .. max+1, transformed
    // corner by corner (covers rotated grids). Empty for an empty grid.
    BBox3 worldBBox() const;
    BBox3 indexBBox() const;            // active voxels, inclusive, in index space
    Vec3 voxelSize() const;             // world length of one index step along each index axis
    float maxValue() const;             // largest finite active value (0 for an empty grid)
    Vec3 indexToWorld(const Vec3& indexPos) const;
    Vec3 worldToIndex(const Vec3& worldPos) const;

private:
    std::shared_ptr<const FogGridData> mData;
};

// Open `path` (an OpenVDB .vdb or a NanoVDB .nvdb file, told apart by their magic
// numbers, whatever the name) and return the chosen grid. Throws Error(Input) on every malformed,
// unsupported or unrenderable input; Error(Limit) when the grid would not fit in memory.
FogGrid loadFogGrid(const std::string& path, const std::string& gridName /* "" = default choice */);
// The same from a file already open (its path in messages is the one it was opened with).
FogGrid loadFogGrid(const vdb::GridFile& file, const std::string& gridName);
// The same, decoding only the leaves that selectFor(the chosen grid's description) accepts
// (vdb::LeafSelect; the others keep their masks, not their values).
FogGrid loadFogGrid(const vdb::GridFile& file, const std::string& gridName,
                    const std::function<vdb::LeafSelect(const GridInfo&)>& selectFor);
// The same, first asking skip(the chosen grid's description, refused): true, none of its
// bytes are read (an empty grid on its transform); else `refused` says what becomes of the
// leaves selectFor refuses (vdb::Refused, Stub unless skip sets it).
FogGrid loadFogGrid(const vdb::GridFile& file, const std::string& gridName,
                    const std::function<vdb::LeafSelect(const GridInfo&)>& selectFor,
                    const std::function<bool(const GridInfo&, vdb::Refused& refused)>& skip);

// Several files as one grid: the tiles of one bake (cloudbake --tile I/N), rendered without
// merging them into one file first. Each file's grid is chosen and decoded as loadFogGrid()
// does, then the trees are joined into one: the same tree, node for node and in the same
// order, as reading the merged file gives, so the image is the same. They must share one
// transform and background, and hold disjoint leaves (Error(Input) naming the two files
// otherwise). One path is loadFogGrid().
FogGrid loadFogGrids(const std::vector<std::string>& paths, const std::string& gridName);
// Decoded grids of several files (the same grid of each tile) joined as loadFogGrids joins
// them; `mergeLeaves`: leaves at one origin merged (a level of detail whose leaves span
// two tiles; their voxels must be disjoint).
FogGrid joinFogGrids(std::vector<FogGrid> grids, bool mergeLeaves);

// The table cloudrender --list prints: one line per grid, as vdb_print -l does (name,
// type, class, voxel size, active box and its size, active voxel count).
std::string formatFileInfo(const FileInfo& info);

} // namespace cloudbake::render
