// cloudbake/vdb/codes.h — the codes of the OpenVDB file format: what a reader and a writer
// of the format share (cloudbake's reader, vdb/src/, uses them), named after OpenVDB's io
// code (openvdb/version.h, io/Archive.cc, io/Compression.h). Tests check them against the
// files OpenVDB writes.
#pragma once

#include <cstdint>

namespace cloudbake::vdb {

// Archive header: what every file starts with (Archive::writeHeader).
constexpr int64_t kMagic = 0x56444220;  // OPENVDB_MAGIC: " BDV" as a little-endian int64
// File format versions (OPENVDB_FILE_VERSION_*): 222, node-mask compression (OpenVDB 3.0),
// is the oldest this reader decodes; 224, multi-pass I/O, is what OpenVDB 10 to 12 write
// (kFileVersion); 225 adds the half grid type (Tree_half_5_4_3) and is what OpenVDB 13
// writes: a float grid's bytes are 224's.
constexpr uint32_t kFileVersionNodeMaskCompression = 222;
constexpr uint32_t kFileVersion = 224;  // OPENVDB_FILE_VERSION_MULTIPASS_IO
constexpr uint32_t kFileVersionHalfGrid = 225;

// Grid compression flags (io::COMPRESS_*).
constexpr uint32_t kCompressZip = 0x1, kCompressActiveMask = 0x2, kCompressBlosc = 0x4;

// io::writeCompressedValues' per-node code: which inactive values the writer dropped, and
// whether a selection mask picks between two of them.
enum : int8_t {
    NO_MASK_OR_INACTIVE_VALS = 0,
    NO_MASK_AND_MINUS_BG = 1,
    NO_MASK_AND_ONE_INACTIVE_VAL = 2,
    MASK_AND_NO_INACTIVE_VALS = 3,
    MASK_AND_ONE_INACTIVE_VAL = 4,
    MASK_AND_TWO_INACTIVE_VALS = 5,
    NO_MASK_AND_ALL_VALS = 6,
};

} // namespace cloudbake::vdb
