// cloudbake/vdb_format.h — codes of the OpenVDB file format that cloudbake's own reader
// (cloudrender, render/src/vdb/) and its own writer (cloudbake, bake/src/leaf_vdb.cpp) share,
// named after OpenVDB 10's io code (openvdb/version.h, io/Archive.cc, io/Compression.h).
// Neither links OpenVDB; tests check both against it.
#pragma once

#include <cstdint>

namespace cloudbake::vdbformat {

// Archive header: what every file starts with (Archive::writeHeader).
constexpr int64_t kMagic = 0x56444220;  // OPENVDB_MAGIC: " BDV" as a little-endian int64
constexpr uint32_t kFileVersion = 224;  // OPENVDB_FILE_VERSION (OPENVDB_FILE_VERSION_MULTIPASS_IO), OpenVDB 10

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

} // namespace cloudbake::vdbformat
