// output/vdb_writer.h — cloudbake's own .vdb writer: OpenVDB 10's bytes, each leaf
// compressed once and in parallel.
//
// OpenVDB 10's io::Archive::writeGrid compresses every leaf twice: once (in parallel) to fill
// the "file_delayed_load" metadata with each leaf's compressed size, which precedes the
// buffers in the file, and once more (on one thread) when it writes the buffers; nothing
// turns either off. writeVdbArchive writes the same file, byte for byte, as
// io::Stream(os).write(grids, fileMeta) (seekable = false) or io::File::write (seekable =
// true, with grid offsets), except the header's UUID, which is the caller's: every leaf's
// buffer is serialised ONCE by OpenVDB's own LeafNode::writeBuffers, in parallel chunks
// (TBB), into memory; the delayed-load metadata is computed from those bytes as OpenVDB
// computes it; then the header, file metadata, grid descriptor, grid metadata, transform and
// topology (OpenVDB's own functions) and the buffers are written in file order.
//
// Memory: the compressed chunks are packed into one anonymous arena (transparent huge pages
// where the kernel gives them on madvise: on this project's VMs a 4 KiB page fault costs more
// than compressing the page's leaves again), capped at keepBytes; the chunks past the cap are
// only measured, and compressed again (in parallel, pipelined with the writing) when their
// turn to be written comes, so a big grid costs at most keepBytes beyond the grid. The bytes
// are the same whatever is kept and whatever the thread count.
//
// Scope: FloatGrid and Vec3SGrid (what cloudbake writes: density, velocity); grids sharing a tree (OpenVDB writes them as
// instances) are refused (std::invalid_argument). The output stream must be at its start
// (grid offsets are counted from the first byte written).
// Checked against OpenVDB: tests/bake/vdb_writer_test.cpp (bytes equal to io::Stream's and
// io::File's, UUID aside, for empty grids, tiles, one and many leaves, several grids, file
// metadata, half floats, other compressions).
#pragma once

#include "cloudbake/bake/vdb_io.h"

#include <openvdb/openvdb.h>

#include <cstddef>
#include <cstdint>
#include <ostream>
#include <string>

namespace cloudbake::bake {

struct VdbArchiveOptions {
    // openvdb::io::COMPRESS_* flags, as io::Archive::setCompression.
    uint32_t compression = openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK;
    // false: io::Stream's layout (no grid offsets); true: io::File's (offsets filled in).
    bool seekable = false;
    // io::Archive::setGridStatsMetadataEnabled (on by default in OpenVDB).
    bool gridStats = true;
    // The header's UUID: 36 characters (OpenVDB writes a random one).
    std::string uuid = "00000000-0000-0000-0000-000000000000";
    // Cap on the compressed leaf bytes held at once (0: 32 MiB or an eighth of the grid's leaf
    // buffers, whichever is larger).
    size_t keepBytes = 0;
    // Leaves per parallel task (any value gives the same bytes).
    size_t leavesPerChunk = 32;
};

// Write `grids` (each a FloatGrid or Vec3SGrid; null entries skipped, as OpenVDB does) and the file-level
// metadata. Throws openvdb::Exception from OpenVDB's serialisation, std::invalid_argument for
// grids out of scope, std::ios_base::failure if `os` has exceptions on.
void writeVdbArchive(std::ostream& os, const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& fileMeta,
                     const VdbArchiveOptions& options = {});

// The same .vdb bytes as serializeGrid (vdb_io.h), written by OpenVDB's own io::Stream
// instead of writeVdbArchive: the reference the writer is tested against.
std::string serializeGridWithOpenVdb(const BakedGrid& g, const GridMetadata& meta, bool half);

} // namespace cloudbake::bake
