// vdb/archive.h — the archive level of a VDB file (Archive::readHeader, the grid
// descriptors, MetaMap::readMeta): which grids a file holds, where each lies, and the
// metadata the renderer uses (class, half-float flag, bounding-box claims).
#pragma once

#include "byte_cursor.h"

#include "cloudbake/vdb/grid_info.h"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cloudbake::vdb {

// A float tree's node counts (topology.h's first step).
struct TreeCounts {
    uint64_t upperNodes = 0, lowerNodes = 0, leafNodes = 0, rootTiles = 0;
};

// One grid as its descriptor and its metadata describe it.
struct GridRecord {
    GridInfo info;
    std::string uniqueName;
    std::string instanceParent;
    int64_t gridPos = 0, blockPos = 0, endPos = 0;
    // What OpenVDB's tree reader uses: Archive::readGrid replaces the grid's metadata with
    // the file's, and GridBase::saveFloatAsHalf() is the "is_saved_as_half_float" entry
    // (false when absent), whatever the descriptor's "_HalfFloat" suffix says.
    bool readAsHalf = false;
    bool halfTree = false;  // a half grid (Tree_half_5_4_3, file version 225): 2-byte values throughout
    bool hasClaimedBBox = false;
    int32_t claimedMin[3] = {0, 0, 0}, claimedMax[3] = {0, 0, 0};
    // In a file without grid offsets: the counts of the walk that found endPos (the same
    // walk, over the same bytes, as countTree() bounded by endPos would repeat).
    std::optional<TreeCounts> streamCounts;
};

struct Archive {
    uint32_t fileVersion = 0;
    uint32_t libraryMajor = 0, libraryMinor = 0;  // the OpenVDB that wrote the file
    bool hasOffsets = true;  // false: written to a stream, grids follow each other
    std::vector<GridRecord> grids;
};

// The header, the file metadata, every grid descriptor and every grid's metadata of the
// file bytes [0, size). In a file without grid offsets each grid is walked whole
// (topology.h) to find where the next one starts. Throws FormatError.
Archive readArchive(const uint8_t* data, size_t size);

// MetaMap::readMeta: a count, then (name, type, size, value) records. With `grid` set,
// the entries the renderer uses are stored in it.
void readMetadata(ByteCursor& c, GridRecord* grid);

// A grid's unique name without the suffix GridDescriptor::addSuffix adds.
std::string baseName(const std::string& uniqueName);

} // namespace cloudbake::vdb
