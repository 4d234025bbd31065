// cloudbake/vdb/reader.h — open a VDB or NanoVDB file, describe its grids, decode one.
//
// cloudbake's own reader, without libopenvdb (loading that library costs ~60 ms of dynamic
// linking per process, as much as a whole 540×360 render). Every failure is reported as
// Error(ExitCode::Input) (exit 3) naming the path and, where the file could be read that
// far, its grids and their types; a grid that would not fit in memory as Error(Limit)
// (exit 4). Every length, count and offset the file holds is checked against the bytes
// that are really there before it is used, so no input makes the reader allocate without
// bound, overrun a buffer or loop (tests/fuzz/fuzz_vdb.cpp).
//
// OpenVDB: file format versions 222–225 (OpenVDB 3.0 to 13; 225 is 224 plus the half
// grid type), with or without grid offsets (files and streams), uncompressed, zip or
// blosc, with or without active-mask compression; float grids (Tree_float_5_4_3) stored
// as floats or as half floats, and OpenVDB 13's half grids (Tree_half_5_4_3); linear
// transforms (scale, translation, affine, unitary). Frustum transforms and instanced
// grids are described but not decoded; so are grids of other types (vec3s, ...), in a file
// without grid offsets only as its last grid (cloudbake's velocity after its density).
//
// NanoVDB: NanoVDB 32.x (the ABI of Debian's libnanovdb-dev 10.0); float and Fp16 grids,
// uncompressed, zip or blosc, as cloudbake -o X.nvdb and nanovdb_convert write them.
#pragma once

#include "cloudbake/vdb/grid_info.h"
#include "cloudbake/vdb/tree.h"

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace cloudbake::vdb {

// Which leaves of a grid to decode, by their origin (index space): a leaf it refuses keeps
// its place in the tree and its value mask, but its values are not decompressed (their
// chunk is skipped by its byte count, after the same structural checks) and take no memory
// (FogTree::stubOf). For the levels of detail, where a view samples only some of a level.
using LeafSelect = std::function<bool(const int32_t origin[3])>;

// What a partial read does with the leaves its LeafSelect refuses: keep their masks in the
// tree (Stub: the cloud boxes and the empty-space skipping can use them), or leave them out
// of it (Drop: their slots background tiles, a lower node left without a child a tile too),
// where a coarser level gives those.
enum class Refused { Stub, Drop };

// One file, read whole into memory and its grids described (told apart by the magic
// number, whatever the name). Movable, not copyable.
class GridFile {
public:
    explicit GridFile(const std::string& path);  // throws Error(Input), Error(Limit)
    // The same from bytes in memory (copied); `name` stands for the path in messages.
    GridFile(const std::string& name, const void* data, size_t size);
    ~GridFile();
    GridFile(GridFile&&) noexcept;
    GridFile& operator=(GridFile&&) noexcept;

    const FileInfo& info() const;
    const std::vector<GridInfo>& grids() const { return info().grids; }
    // The grids' unique names as their VDB descriptors hold them (several grids may share a
    // name); empty for NanoVDB.
    const std::vector<std::string>& uniqueNames() const;

    // Decode grid `index` into `out`: path, name, info, fileGrids, the tree, indexToWorld,
    // the index and node boxes, the active count and the maximum value (not worldToIndex
    // or worldBBox, which the caller derives once it accepts the transform). Throws
    // Error(Input) for an instanced grid, a claimed box beyond the limits or corrupt
    // bytes, Error(Limit) when the tree would take more than half the memory.
    // With `select`, only the leaves it accepts are decoded (the memory check counts those).
    void decode(size_t index, FogGridData& out, const LeafSelect* select = nullptr, Refused refused = Refused::Stub) const;

private:
    void describe(const std::string& path);  // the archive of the bytes read
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

// GridFile(path).info(): the grids a file holds (also validated structurally).
FileInfo fileInfo(const std::string& path);
std::vector<GridInfo> listGrids(const std::string& path);

// `cloudrender --info`: the file as one JSON object (schema in docs/FORMATS.md).
std::string fileInfoJson(const FileInfo& info);

} // namespace cloudbake::vdb
