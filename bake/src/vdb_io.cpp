// Writing baked grids: .vdb with deterministic bytes (cloudbake's writer, vdb_writer.h), .nvdb
// through NanoVDB (see vdb_io.h).
#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/bake/vdb_writer.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"

#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>

#include <nanovdb/util/GridChecksum.h>
#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <streambuf>

#include <fcntl.h>
#include <unistd.h>

namespace cloudbake::bake {
namespace {

bool endsWith(const std::string& s, const std::string& suffix)
{
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// FNV-1a, 64 bit, from two bases (128 bits for the UUID), over 8-byte little-endian words and
// then the tail bytes: a byte-wise FNV is one dependent multiply per byte (~4 cycles/byte, it
// was the largest part of serialising a big grid); per word it is 8x fewer. Incremental: feed
// chunks whose sizes are multiples of 8, then a last chunk of any size.
struct UuidHash {
    uint64_t h1 = 0xcbf29ce484222325ULL, h2 = 0x84222325cbf29ce4ULL;
    void add(const unsigned char* p, size_t n)
    {
        const size_t words = n / 8;
        for (size_t i = 0; i < words; ++i, p += 8) {
            uint64_t w = 0;
            for (int b = 0; b < 8; ++b) w |= uint64_t(p[b]) << (8 * b);  // one load on little-endian
            h1 = (h1 ^ w) * 0x100000001b3ULL;
            h2 = (h2 ^ w) * 0x100000001b3ULL;
        }
        for (size_t i = 0; i < n % 8; ++i) {
            h1 = (h1 ^ p[i]) * 0x100000001b3ULL;
            h2 = (h2 ^ p[i]) * 0x100000001b3ULL;
        }
    }
};

// OpenVDB's header (io/Archive.cc writeHeader): int64 magic, uint32 file version, uint32 major,
// uint32 minor, char hasGridOffsets, then the UUID as 36 ASCII characters.
constexpr size_t kUuidOffset = 8 + 4 + 4 + 4 + 1;
constexpr size_t kUuidLength = 36;

void checkUuidLayout(const char* header, size_t size)
{
    if (size < kUuidOffset + kUuidLength) throw std::runtime_error("OpenVDB wrote a truncated header");
    const char* uuid = header + kUuidOffset;
    if (uuid[8] != '-' || uuid[13] != '-' || uuid[18] != '-' || uuid[23] != '-')
        throw std::runtime_error("unexpected OpenVDB header layout (no UUID at byte 21)");
}

// The UUID of a file whose hash (UUID blanked to '0') is `h`. Version-4 and variant bits are
// kept valid.
std::string uuidOf(const UuidHash& h)
{
    unsigned char b[16];
    for (int i = 0; i < 8; ++i) {
        b[i] = uint8_t(h.h1 >> (8 * i));
        b[8 + i] = uint8_t(h.h2 >> (8 * i));
    }
    b[6] = uint8_t((b[6] & 0x0f) | 0x40);  // version 4 layout (the value is a hash, not random)
    b[8] = uint8_t((b[8] & 0x3f) | 0x80);  // RFC 4122 variant
    char out[37];
    std::snprintf(out, sizeof out, "%02x%02x%02x%02x-%02x%02x-%02x%02x-%02x%02x-%02x%02x%02x%02x%02x%02x", b[0], b[1],
                  b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], b[10], b[11], b[12], b[13], b[14], b[15]);
    return std::string(out, kUuidLength);
}

// Replace the random UUID with one hashed from the file's bytes (with the UUID blanked), so
// the same grid and options give the same file.
void makeUuidDeterministic(std::string& bytes)
{
    checkUuidLayout(bytes.data(), bytes.size());
    std::fill(bytes.begin() + long(kUuidOffset), bytes.begin() + long(kUuidOffset + kUuidLength), '0');
    UuidHash h;
    h.add(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size());
    bytes.replace(kUuidOffset, kUuidLength, uuidOf(h));
}

// An output stream buffer straight into an AtomicOutput, hashing as it goes (the UUID bytes
// hashed as '0'), so a big grid's file never sits in memory: 1 MiB at a time.
class HashingFileBuf : public std::streambuf {
public:
    explicit HashingFileBuf(AtomicOutput& out) : mOut(out), mBuf(size_t(1) << 20) { setp(mBuf.data(), mBuf.data() + mBuf.size()); }
    // Flush the rest; returns the file's size.
    uint64_t finish()
    {
        flushBuffer();
        return mWritten;
    }
    const UuidHash& hash() const { return mHash; }

protected:
    int_type overflow(int_type c) override
    {
        flushBuffer();  // a full buffer: a multiple of 8 bytes, as the hash needs
        if (!traits_type::eq_int_type(c, traits_type::eof())) {
            *pptr() = traits_type::to_char_type(c);
            pbump(1);
        }
        return traits_type::not_eof(c);
    }
    std::streamsize xsputn(const char* s, std::streamsize n) override
    {
        std::streamsize done = 0;
        while (done < n) {
            if (pptr() == epptr()) flushBuffer();
            const std::streamsize room = std::min<std::streamsize>(epptr() - pptr(), n - done);
            std::memcpy(pptr(), s + done, size_t(room));
            pbump(int(room));
            done += room;
        }
        return n;
    }
    // tellp() only (OpenVDB's Stream writes sequentially).
    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override
    {
        if (off != 0 || dir != std::ios_base::cur || !(which & std::ios_base::out)) return pos_type(off_type(-1));
        return pos_type(off_type(mWritten + uint64_t(pptr() - pbase())));
    }

private:
    void flushBuffer()
    {
        const size_t n = size_t(pptr() - pbase());
        if (n == 0) return;
        unsigned char* p = reinterpret_cast<unsigned char*>(pbase());
        if (mWritten == 0) {
            checkUuidLayout(pbase(), n);
            std::memcpy(mUuid, p + kUuidOffset, kUuidLength);
            std::memset(p + kUuidOffset, '0', kUuidLength);
        }
        mHash.add(p, n);
        if (mWritten == 0) std::memcpy(p + kUuidOffset, mUuid, kUuidLength);  // replaced after the last byte
        mOut.write(pbase(), n);
        mWritten += n;
        setp(mBuf.data(), mBuf.data() + mBuf.size());
    }
    AtomicOutput& mOut;
    std::vector<char> mBuf;
    UuidHash mHash;
    uint64_t mWritten = 0;
    char mUuid[kUuidLength];
};

openvdb::FloatGrid::Ptr gridOf(const BakedGrid& g)
{
    return std::static_pointer_cast<openvdb::FloatGrid>(g.grid);
}

// The grid with cloudbake's metadata and the half flag: a shallow copy shares the tree.
openvdb::FloatGrid::Ptr gridWithMetadata(const BakedGrid& g, const GridMetadata& meta, bool half)
{
    openvdb::FloatGrid::Ptr grid = gridOf(g)->copy();
    grid->insertMeta("cloudbake_version", openvdb::StringMetadata(CLOUDBAKE_VERSION));
    grid->insertMeta("cloudbake_name", openvdb::StringMetadata(meta.name));
    grid->insertMeta("cloudbake_source", openvdb::StringMetadata(meta.source));
    grid->insertMeta("cloudbake_source_kind", openvdb::StringMetadata(meta.sourceKind));
    grid->insertMeta("cloudbake_seed", openvdb::Int64Metadata(meta.seed));
    grid->insertMeta("cloudbake_noise_seed", openvdb::Int64Metadata(meta.noiseSeed));
    grid->insertMeta("cloudbake_voxel_size", openvdb::DoubleMetadata(meta.voxelSize));
    grid->insertMeta("cloudbake_up_axis", openvdb::StringMetadata("y"));
    if (meta.frame >= 0) {
        grid->insertMeta("cloudbake_frame", openvdb::Int64Metadata(meta.frame));
        grid->insertMeta("cloudbake_time", openvdb::DoubleMetadata(meta.time));
        grid->insertMeta("cloudbake_fps", openvdb::DoubleMetadata(meta.fps));
    }
    if (!meta.instanceBoxes.empty())
        grid->insertMeta("cloudbake_instance_boxes", openvdb::StringMetadata(instanceBoxesText(meta.instanceBoxes)));
    if (meta.tileIndex > 0) {
        grid->insertMeta("cloudbake_tile_index", openvdb::Int64Metadata(meta.tileIndex));
        grid->insertMeta("cloudbake_tile_count", openvdb::Int64Metadata(meta.tileCount));
        grid->insertMeta("cloudbake_scene_hash", openvdb::StringMetadata(meta.sceneHash));
        grid->insertMeta("cloudbake_tile_layout", openvdb::StringMetadata(meta.tileLayout));
        grid->insertMeta("cloudbake_tile_box", openvdb::StringMetadata(meta.tileBox));
    }
    grid->setSaveFloatAsHalf(half);
    return grid;
}

uint32_t vdbCompression()
{
    uint32_t compression = openvdb::io::COMPRESS_ACTIVE_MASK;
    if (openvdb::io::Archive::hasBloscCompression()) compression |= openvdb::io::COMPRESS_BLOSC;
    else compression |= openvdb::io::COMPRESS_ZIP;
    return compression;
}

// CLOUDBAKE_VDB_WRITER=openvdb: OpenVDB's own io::Stream writer (the same bytes, slower: it
// compresses every leaf twice, once on one thread); for benchmarks and bisecting.
bool useOpenVdbWriter()
{
    const char* w = std::getenv("CLOUDBAKE_VDB_WRITER");
    return w && std::strcmp(w, "openvdb") == 0;
}

// The .vdb stream of the grid with cloudbake's metadata, Blosc (else zip) compressed, in
// io::Stream's layout (no grid offsets) with the UUID left to the caller: cloudbake's writer
// (vdb_writer.h), or OpenVDB's io::Stream.
void writeVdbStream(const BakedGrid& g, const GridMetadata& meta, bool half, std::ostream& os, bool openvdbWriter)
{
    const openvdb::FloatGrid::Ptr grid = gridWithMetadata(g, meta, half);
    if (openvdbWriter) {
        openvdb::io::Stream stream(os);
        stream.setCompression(vdbCompression());
        openvdb::GridPtrVec grids{grid};
        stream.write(grids);
    } else {
        VdbArchiveOptions options;
        options.compression = vdbCompression();
        writeVdbArchive(os, openvdb::GridCPtrVec{grid}, openvdb::MetaMap(), options);
    }
    os.flush();
    if (!os) throw std::runtime_error("failed to write the .vdb stream");
}

std::string serializeVdb(const BakedGrid& g, const GridMetadata& meta, bool half, bool openvdbWriter)
{
    std::ostringstream os(std::ios_base::binary);
    writeVdbStream(g, meta, half, os, openvdbWriter);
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

// NanoVDB grids have no string metadata: cloudbake marks its own with one blind-data
// entry named "cloudbake_version" holding the version (a NUL-terminated string), appended
// after the grid's nodes, as NanoVDB's builders place blind data. cloudrender reads it to
// keep the physical κ for cloudbake's grids (render/src/vdb/nanovdb.cpp), as it reads the
// .vdb's cloudbake_version metadata.
template <typename BuildT>
nanovdb::GridHandle<nanovdb::HostBuffer> withCloudbakeMarker(const nanovdb::GridHandle<nanovdb::HostBuffer>& handle)
{
    const std::string version = CLOUDBAKE_VERSION;
    const uint64_t oldSize = handle.size();
    const uint64_t dataBytes = (version.size() + 1 + NANOVDB_DATA_ALIGNMENT - 1) / NANOVDB_DATA_ALIGNMENT * NANOVDB_DATA_ALIGNMENT;
    const uint64_t newSize = oldSize + sizeof(nanovdb::GridBlindMetaData) + dataBytes;
    nanovdb::HostBuffer buffer = nanovdb::HostBuffer::create(newSize);
    std::memset(buffer.data(), 0, newSize);
    std::memcpy(buffer.data(), handle.data(), oldSize);
    auto* data = reinterpret_cast<nanovdb::GridData*>(buffer.data());
    if (data->mBlindMetadataCount != 0) throw std::runtime_error("nanovdb: the converted grid already has blind data");
    data->mBlindMetadataOffset = int64_t(oldSize);
    data->mBlindMetadataCount = 1;
    data->mGridSize = newSize;
    auto* meta = reinterpret_cast<nanovdb::GridBlindMetaData*>(buffer.data() + oldSize);
    meta->mByteOffset = int64_t(sizeof(nanovdb::GridBlindMetaData));  // relative to the entry
    meta->mElementCount = version.size() + 1;
    meta->mFlags = 0;
    meta->mSemantic = nanovdb::GridBlindDataSemantic::Unknown;
    meta->mDataClass = nanovdb::GridBlindDataClass::Unknown;
    meta->mDataType = nanovdb::GridType::Unknown;
    std::strncpy(meta->mName, "cloudbake_version", sizeof meta->mName - 1);
    std::memcpy(buffer.data() + oldSize + sizeof(nanovdb::GridBlindMetaData), version.c_str(), version.size() + 1);
    nanovdb::GridHandle<nanovdb::HostBuffer> out(std::move(buffer));
    nanovdb::updateChecksum(*out.template grid<BuildT>(), nanovdb::ChecksumMode::Default);
    return out;
}

std::string serializeNanoVdb(const BakedGrid& g, bool half)
{
    const openvdb::FloatGrid& grid = *gridOf(g);
    if (half)
        return nanoBytes(withCloudbakeMarker<nanovdb::Fp16>(nanovdb::openToNanoVDB<nanovdb::HostBuffer, openvdb::FloatTree, nanovdb::Fp16>(grid)));
    return nanoBytes(withCloudbakeMarker<float>(nanovdb::openToNanoVDB<nanovdb::HostBuffer, openvdb::FloatTree, float>(grid)));
}

} // namespace

std::string instanceBoxesText(const std::vector<std::array<double, 6>>& boxes)
{
    std::string text;
    char buf[64];
    for (const auto& b : boxes) {
        for (size_t k = 0; k < 6; ++k) {
            std::snprintf(buf, sizeof buf, "%.17g", b[k]);
            text += (k ? " " : text.empty() ? "" : ";") + std::string(buf);
        }
    }
    return text;
}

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
        return format == OutputFormat::Vdb ? serializeVdb(g, meta, half, useOpenVdbWriter()) : serializeNanoVdb(g, half);
    } catch (const openvdb::Exception& e) {
        throw std::runtime_error(std::string("openvdb: ") + e.what());
    }
}

std::string serializeGridWithOpenVdb(const BakedGrid& g, const GridMetadata& meta, bool half)
{
    openvdb::initialize();
    try {
        return serializeVdb(g, meta, half, true);
    } catch (const openvdb::Exception& e) {
        throw std::runtime_error(std::string("openvdb: ") + e.what());
    }
}

size_t writeGrid(const BakedGrid& g, const GridMetadata& meta, const std::string& path, bool half,
                 const std::vector<std::string>& inputs)
{
    const OutputFormat format = outputFormatFor(path);
    if (format != OutputFormat::Vdb) {
        const std::string bytes = serializeGrid(g, meta, format, half);
        writeFileAtomic(path, bytes, inputs);
        return bytes.size();
    }
    // .vdb: streamed to the temporary file (the same bytes as serializeGrid), then the UUID,
    // known only after the last byte, written in place, fsync, rename.
    openvdb::initialize();
    AtomicOutput out(path, inputs);
    HashingFileBuf buf(out);
    uint64_t size = 0;
    try {
        std::ostream os(&buf);
        os.exceptions(std::ios_base::badbit);
        writeVdbStream(g, meta, half, os, useOpenVdbWriter());
        size = buf.finish();
    } catch (const openvdb::Exception& e) {
        throw std::runtime_error(std::string("openvdb: ") + e.what());
    }
    const std::string uuid = uuidOf(buf.hash());
    const int fd = ::open(out.tempPath().c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0 || ::pwrite(fd, uuid.data(), uuid.size(), off_t(kUuidOffset)) != ssize_t(uuid.size())) {
        const int err = errno;
        if (fd >= 0) ::close(fd);
        throw Error(ExitCode::Output, path + ": cannot write the header: " + std::strerror(err));
    }
    ::close(fd);
    const auto t0 = std::chrono::steady_clock::now();
    out.commit(size_t(size));
    if (std::getenv("CLOUDBAKE_PROFILE"))
        std::fprintf(stderr, "profile:   fsync, rename %6.1f ms\n", 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    return size_t(size);
}

} // namespace cloudbake::bake
