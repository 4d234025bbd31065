// vdb/nanovdb.h — NanoVDB (.nvdb) files into the renderer's FogTree.
//
// The file level follows <nanovdb/util/IO.h> (Header, MetaData, the NONE / ZIP / BLOSC
// codecs) and the grid buffer <nanovdb/NanoVDB.h> (GridData, TreeData, RootData and its
// tiles, InternalData, LeafData<float> and LeafData<Fp16>): the structs and their sizes are
// NanoVDB's own, but nothing of a grid buffer is dereferenced before its offset and extent
// have been checked against the buffer. IO.h's own readers trust every size they read
// (new char[size] from the file), so they are not used. Each node must be referenced
// exactly once, from a parent at the level above, and lie inside its level's node array
// (TreeData::mNodeOffset/mNodeCount), so the result is a tree whatever the bytes say.
// Private to render/src: the public API is cloudbake/render/grid_io.h.
#pragma once

#include "byte_cursor.h"

#include "cloudbake/vdb/tree.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace cloudbake::vdb {

// The file starts with NanoVDB's magic number ("NanoVDB0", little-endian uint64).
bool isNanoVdb(const uint8_t* data, size_t size);

struct NanoGridRecord {
    GridInfo info;
    uint32_t gridType = 0;    // nanovdb::GridType
    uint16_t codec = 0;       // nanovdb::io::Codec of its segment
    uint64_t gridSize = 0;    // bytes of the grid buffer, decompressed
    size_t dataBegin = 0, dataEnd = 0;  // its bytes in the file (after the metadata)
};

struct NanoArchive {
    std::string version;  // of the first segment, "32.4.2"
    std::vector<NanoGridRecord> grids;
};

// Every segment's header and grid metadata, and where each grid's data lies (the codec's
// chunk sizes checked, nothing decompressed). Throws FormatError.
NanoArchive readNanoArchive(const uint8_t* data, size_t size);

// Decompress grid `g` of the file bytes `data` and build out.tree, out.indexToWorld and the
// active count, boxes and maximum (as decodeLeaves does for a VDB), and set
// out.info.cloudbakeVersion from the grid's blind data. Throws FormatError.
void decodeNanoGrid(const uint8_t* data, const NanoGridRecord& g, FogGridData& out);

// Bytes decodeNanoGrid needs at most for grid `g` (its buffer and the tree built from it).
double nanoGridBytes(const NanoGridRecord& g);

} // namespace cloudbake::vdb
