// Writing baked grids: .vdb with deterministic bytes, .nvdb through NanoVDB (see vdb_io.h).
#include "cloudbake/bake/vdb_io.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"

#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>

#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include <cstdio>
#include <sstream>

namespace cloudbake::bake {
namespace {

bool endsWith(const std::string& s, const std::string& suffix)
{
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// FNV-1a, 64 bit, from a chosen basis (two bases give 128 bits for the UUID).
uint64_t fnv1a(const std::string& bytes, uint64_t basis)
{
    uint64_t h = basis;
    for (unsigned char c : bytes) {
        h ^= c;
        h *= 0x100000001b3ULL;
    }
    return h;
}

// OpenVDB's header (io/Archive.cc writeHeader): int64 magic, uint32 file version, uint32 major,
// uint32 minor, char hasGridOffsets, then the UUID as 36 ASCII characters.
constexpr size_t kUuidOffset = 8 + 4 + 4 + 4 + 1;
constexpr size_t kUuidLength = 36;

// Replace the random UUID with one hashed from the file's bytes (with the UUID blanked), so
// the same grid and options give the same file. Version-4 and variant bits are kept valid.
void makeUuidDeterministic(std::string& bytes)
{
    if (bytes.size() < kUuidOffset + kUuidLength) throw std::runtime_error("OpenVDB wrote a truncated header");
    std::string uuid = bytes.substr(kUuidOffset, kUuidLength);
    if (uuid[8] != '-' || uuid[13] != '-' || uuid[18] != '-' || uuid[23] != '-')
        throw std::runtime_error("unexpected OpenVDB header layout (no UUID at byte 21)");
    std::fill(bytes.begin() + long(kUuidOffset), bytes.begin() + long(kUuidOffset + kUuidLength), '0');
    const uint64_t h1 = fnv1a(bytes, 0xcbf29ce484222325ULL);
    const uint64_t h2 = fnv1a(bytes, 0x84222325cbf29ce4ULL);
    unsigned char b[16];
    for (int i = 0; i < 8; ++i) {
        b[i] = uint8_t(h1 >> (8 * i));
        b[8 + i] = uint8_t(h2 >> (8 * i));
    }
    b[6] = uint8_t((b[6] & 0x0f) | 0x40);  // version 4 layout (the value is a hash, not random)
    b[8] = uint8_t((b[8] & 0x3f) | 0x80);  // RFC 4122 variant
    char out[37];
    std::snprintf(out, sizeof out, "%02x%02x%02x%02x-%02x%02x-%02x%02x-%02x%02x-%02x%02x%02x%02x%02x%02x", b[0], b[1],
                  b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], b[10], b[11], b[12], b[13], b[14], b[15]);
    bytes.replace(kUuidOffset, kUuidLength, out, kUuidLength);
}

openvdb::FloatGrid::Ptr gridOf(const BakedGrid& g)
{
    return std::static_pointer_cast<openvdb::FloatGrid>(g.grid);
}

std::string serializeVdb(const BakedGrid& g, const GridMetadata& meta, bool half)
{
    // A shallow copy shares the tree; metadata and the half flag go on the copy only.
    openvdb::FloatGrid::Ptr grid = gridOf(g)->copy();
    grid->insertMeta("cloudbake_version", openvdb::StringMetadata(CLOUDBAKE_VERSION));
    grid->insertMeta("cloudbake_name", openvdb::StringMetadata(meta.name));
    grid->insertMeta("cloudbake_source", openvdb::StringMetadata(meta.source));
    grid->insertMeta("cloudbake_source_kind", openvdb::StringMetadata(meta.sourceKind));
    grid->insertMeta("cloudbake_seed", openvdb::Int64Metadata(meta.seed));
    grid->insertMeta("cloudbake_noise_seed", openvdb::Int64Metadata(meta.noiseSeed));
    grid->insertMeta("cloudbake_voxel_size", openvdb::DoubleMetadata(meta.voxelSize));
    grid->insertMeta("cloudbake_up_axis", openvdb::StringMetadata("y"));
    if (!meta.instanceBoxes.empty()) {
        std::string boxes;
        char buf[64];
        for (const auto& b : meta.instanceBoxes) {
            for (size_t k = 0; k < 6; ++k) {
                std::snprintf(buf, sizeof buf, "%.17g", b[k]);
                boxes += (k ? " " : boxes.empty() ? "" : ";") + std::string(buf);
            }
        }
        grid->insertMeta("cloudbake_instance_boxes", openvdb::StringMetadata(boxes));
    }
    grid->setSaveFloatAsHalf(half);

    std::ostringstream os(std::ios_base::binary);
    openvdb::io::Stream stream(os);
    uint32_t compression = openvdb::io::COMPRESS_ACTIVE_MASK;
    if (openvdb::io::Archive::hasBloscCompression()) compression |= openvdb::io::COMPRESS_BLOSC;
    else compression |= openvdb::io::COMPRESS_ZIP;
    stream.setCompression(compression);
    openvdb::GridPtrVec grids{grid};
    stream.write(grids);
    std::string bytes = os.str();
    makeUuidDeterministic(bytes);
    return bytes;
}

template <typename HandleT>
std::string nanoBytes(const HandleT& handle)
{
    // nanovdb::io::writeGrid seeks past its header before writing it; a string stream cannot
    // seek past its end, so reserve the header's bytes first and start at 0.
    nanovdb::io::Segment segment(nanovdb::io::Codec::NONE);
    segment.add(handle);
    std::stringstream os(std::ios_base::in | std::ios_base::out | std::ios_base::binary);
    os << std::string(size_t(segment.memUsage()), '\0');
    os.seekp(0);
    nanovdb::io::writeGrid(os, handle, nanovdb::io::Codec::NONE);
    if (!os) throw std::runtime_error("nanovdb: failed to serialize the grid");
    return os.str();
}

std::string serializeNanoVdb(const BakedGrid& g, bool half)
{
    const openvdb::FloatGrid& grid = *gridOf(g);
    if (half) return nanoBytes(nanovdb::openToNanoVDB<nanovdb::HostBuffer, openvdb::FloatTree, nanovdb::Fp16>(grid));
    return nanoBytes(nanovdb::openToNanoVDB<nanovdb::HostBuffer, openvdb::FloatTree, float>(grid));
}

} // namespace

OutputFormat outputFormatFor(const std::string& path)
{
    if (endsWith(path, ".vdb")) return OutputFormat::Vdb;
    if (endsWith(path, ".nvdb")) return OutputFormat::NanoVdb;
    throwUsage("-o " + path + ": unknown output format, expected a file name ending in .vdb or .nvdb");
}

std::string serializeGrid(const BakedGrid& g, const GridMetadata& meta, OutputFormat format, bool half)
{
    openvdb::initialize();
    try {
        return format == OutputFormat::Vdb ? serializeVdb(g, meta, half) : serializeNanoVdb(g, half);
    } catch (const openvdb::Exception& e) {
        throw std::runtime_error(std::string("openvdb: ") + e.what());
    }
}

size_t writeGrid(const BakedGrid& g, const GridMetadata& meta, const std::string& path, bool half,
                 const std::vector<std::string>& inputs)
{
    const std::string bytes = serializeGrid(g, meta, outputFormatFor(path), half);
    writeFileAtomic(path, bytes, inputs);
    return bytes.size();
}

} // namespace cloudbake::bake
