// cloudbake/bake/leaf_vdb.h — write a LeafGrid (leaf_grid.h) as .vdb without OpenVDB.
//
// The bytes are those serializeGrid / writeGrid (vdb_io.h) write for a BakedGrid whose
// openvdb::FloatGrid holds exactly the grid's leaves (name "density", GRID_FOG_VOLUME,
// background 0, linear transform of the voxel size), with the same metadata and half flag:
// OpenVDB 10.0.1's io::Stream layout (no grid offsets), Blosc + active-mask compression
// (what vdbCompression() picks, Debian's OpenVDB having Blosc), the UUID hashed from the
// bytes. The topology (root table, 32³ and 16³ internal nodes) follows from the leaves'
// origins; each leaf is compressed once, in parallel (TBB), as vdb_writer.h does.
// This header and its implementation include no OpenVDB header and call no OpenVDB code:
// they link with libblosc, TBB and cloudbake's common library only.
// Checked against serializeGrid: tests/bake/leaf_vdb_test.cpp.
#pragma once

#include "cloudbake/bake/leaf_grid.h"
#include "cloudbake/bake/vdb_io.h"

#include <cstdint>
#include <string>
#include <vector>

namespace cloudbake::bake {

// The leaves must be in tree order (g.sortTreeOrder() called); their origins multiples of 8
// and distinct; inactive values may be anything finite (the baker's are 0).
// Bytes equal to serializeGrid(g', meta, OutputFormat::Vdb, half) for the equivalent BakedGrid g'.
std::string serializeLeafGrid(const LeafGrid& g, const GridMetadata& meta, bool half);

// As writeGrid for .vdb: streamed into an AtomicOutput (temporary file + rename; refuses to
// overwrite any of `inputs`), the UUID written in place after the last byte, fsync, rename.
// Returns the bytes written. Failures are Error(ExitCode::Output) and leave no file.
size_t writeLeafGrid(const LeafGrid& g, const GridMetadata& meta, const std::string& path, bool half,
                     const std::vector<std::string>& inputs);

// What OpenVDB reports of the FloatGrid holding exactly these leaves: its active voxel count,
// its active index bounding box (evalActiveVoxelBoundingBox; inclusive; with no active voxel,
// OpenVDB's empty box: min INT32_MAX, max INT32_MIN) and Tree::memUsage() (written as the
// file_voxel_count, file_bbox_min/max and file_mem_bytes metadata).
struct LeafGridStats {
    uint64_t activeVoxels = 0;
    int32_t bboxMin[3], bboxMax[3];
    uint64_t memUsage = 0;
};
LeafGridStats leafGridStats(const LeafGrid& g);

namespace detail {
// serializeLeafGrid with the writer's knobs (for tests; any values give the same bytes): at
// most `keepBytes` of compressed leaves kept between compressing and writing (0: the default,
// 32 MiB or an eighth of the leaves' values, whichever is larger; the rest compressed again
// while writing), `leavesPerChunk` leaves per parallel task (default 32).
std::string serializeLeafGridWith(const LeafGrid& g, const GridMetadata& meta, bool half, size_t keepBytes,
                                  size_t leavesPerChunk);
} // namespace detail

} // namespace cloudbake::bake
