// format.h — the byte counts of the OpenVDB file format (versions 222–225) the reader
// relies on, named after OpenVDB's io code (io/Archive.cc, io/Compression.h,
// io/GridDescriptor.cc, math/Maps.h); the codes are cloudbake/vdb/codes.h's.
// Private to vdb/src: the public API is cloudbake/vdb/reader.h.
#pragma once

#include "cloudbake/vdb/codes.h"

#include <cstddef>
#include <cstdint>

namespace cloudbake::vdb {

// --- Archive header (Archive::readHeader) ----------------------------------------------
constexpr uint32_t kMinFileVersion = kFileVersionNodeMaskCompression;
constexpr uint32_t kMaxFileVersion = kFileVersionHalfGrid;
constexpr char kNanoVdbMagic[] = "NanoVDB";  // what a NanoVDB file starts with (recognized to say so)
constexpr size_t kNanoVdbMagicBytes = sizeof(kNanoVdbMagic) - 1;
constexpr size_t kNanoVdbMinBytes = 4;     // shortest file compared against kNanoVdbMagic
constexpr size_t kUuidBytes = 36;          // "xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx" in ASCII
constexpr size_t kUuidDashes[] = {8, 13, 18, 23};

// --- Strings, metadata, grid descriptors ------------------------------------------------
constexpr size_t kStringLengthBytes = 4;  // a string is a uint32 length, then its bytes
// MetaMap record: name, type name, uint32 value size, then the value.
constexpr size_t kMinMetadataRecordBytes = 2 * kStringLengthBytes + 4;
// GridDescriptor: unique name, type name, instance-parent name, then three int64 offsets
// (grid, blocks, end).
constexpr size_t kMinDescriptorBytes = 3 * kStringLengthBytes + 3 * 8;
constexpr char kUniqueNameSeparator = '\x1e';  // GridDescriptor::addSuffix (ASCII RS)
constexpr char kHalfFloatTypeSuffix[] = "_HalfFloat";  // GridDescriptor's half-float type suffix
constexpr char kFloatTreeType[] = "Tree_float_5_4_3";
constexpr char kHalfTreeType[] = "Tree_half_5_4_3";  // OpenVDB 13 (file version 225): math::half values
constexpr size_t kBboxMetadataBytes = 3 * 4;  // file_bbox_min / file_bbox_max: vec3i

// --- Grid compression flags (io/Compression.h) ------------------------------------------
constexpr uint32_t kKnownCompressionFlags = kCompressZip | kCompressActiveMask | kCompressBlosc;

// --- Transforms (math/Maps.h read()) ----------------------------------------------------
constexpr size_t kVec3dBytes = 3 * 8;
constexpr int kAffineMatrixDim = 4;  // AffineMap, UnitaryMap: a 4×4 double matrix
// Scale maps store, after the scale: voxel size, inverse scale, 1/s², 1/(2s).
constexpr size_t kScaleMapDerivedBytes = 4 * kVec3dBytes;
// NonlinearFrustumMap: box min/max (two vec3d), taper, depth, then its linear map.
constexpr size_t kFrustumFieldsBytes = 8 * 8;

// --- Tree topology (RootNode / InternalNode::readTopology) ------------------------------
constexpr size_t kCoordBytes = 3 * 4;  // Coord: three int32
// A root tile: origin, float value, bool active.
constexpr size_t kRootTileBytes = kCoordBytes + 4 + 1;
constexpr size_t kMaskWordBytes = 8;  // masks are stored as 64-bit words (possibly unaligned)

// --- Compressed values (io::readCompressedValues, bloscFromStream) ----------------------
constexpr size_t kFloatBytes = 4, kHalfBytes = 2;
constexpr uint32_t kValuesPerMaskWord = 64;
constexpr size_t kBloscHeaderBytes = 16;  // c-blosc 1.x: version, versionlz, flags, typesize, nbytes, blocksize, cbytes
constexpr size_t kBloscNbytesOffset = 4, kBloscCbytesOffset = 12;  // uint32 fields of that header
constexpr size_t kBloscPadBytes = 128;  // OpenVDB pads blosc inputs shorter than this

} // namespace cloudbake::vdb
