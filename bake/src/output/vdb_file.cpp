// The OpenVDB-free parts of writing a .vdb file (see vdb_file.h), and vdb_io.h's
// format-independent helpers (instanceBoxesText, outputFormatFor).
#include "output/vdb_file.h"

#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/error.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <stdexcept>

#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

#include <fcntl.h>
#include <unistd.h>

namespace cloudbake::bake {
namespace vdbfile {

void UuidHash::add(const unsigned char* p, size_t n)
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

void checkUuidLayout(const char* header, size_t size)
{
    if (size < kUuidOffset + kUuidLength) throw std::runtime_error("OpenVDB wrote a truncated header");
    const char* uuid = header + kUuidOffset;
    if (uuid[8] != '-' || uuid[13] != '-' || uuid[18] != '-' || uuid[23] != '-')
        throw std::runtime_error("unexpected OpenVDB header layout (no UUID at byte 21)");
}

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

void makeUuidDeterministic(std::string& bytes)
{
    checkUuidLayout(bytes.data(), bytes.size());
    std::fill(bytes.begin() + long(kUuidOffset), bytes.begin() + long(kUuidOffset + kUuidLength), '0');
    UuidHash h;
    h.add(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size());
    bytes.replace(kUuidOffset, kUuidLength, uuidOf(h));
}

HashingFileBuf::HashingFileBuf(AtomicOutput& out) : mOut(out), mBuf(size_t(1) << 20)
{
    setp(mBuf.data(), mBuf.data() + mBuf.size());
}

uint64_t HashingFileBuf::finish()
{
    flushBuffer();
    return mWritten;
}

HashingFileBuf::int_type HashingFileBuf::overflow(int_type c)
{
    flushBuffer();  // a full buffer: a multiple of 8 bytes, as the hash needs
    if (!traits_type::eq_int_type(c, traits_type::eof())) {
        *pptr() = traits_type::to_char_type(c);
        pbump(1);
    }
    return traits_type::not_eof(c);
}

std::streamsize HashingFileBuf::xsputn(const char* s, std::streamsize n)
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

// tellp() only (the writer writes sequentially).
HashingFileBuf::pos_type HashingFileBuf::seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which)
{
    if (off != 0 || dir != std::ios_base::cur || !(which & std::ios_base::out)) return pos_type(off_type(-1));
    return pos_type(off_type(mWritten + uint64_t(pptr() - pbase())));
}

void HashingFileBuf::flushBuffer()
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

void commitHashed(AtomicOutput& out, const HashingFileBuf& buf, uint64_t size, const std::string& path)
{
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
}

std::vector<CloudbakeMetadata> cloudbakeMetadata(const GridMetadata& meta)
{
    std::vector<CloudbakeMetadata> m = {
        {"cloudbake_version", std::string(CLOUDBAKE_VERSION)},
        {"cloudbake_name", meta.name},
        {"cloudbake_source", meta.source},
        {"cloudbake_source_kind", meta.sourceKind},
        {"cloudbake_seed", meta.seed},
        {"cloudbake_noise_seed", meta.noiseSeed},
        {"cloudbake_voxel_size", meta.voxelSize},
        {"cloudbake_up_axis", std::string("y")},
    };
    if (meta.frame >= 0) {
        m.push_back({"cloudbake_frame", meta.frame});
        m.push_back({"cloudbake_time", meta.time});
        m.push_back({"cloudbake_fps", meta.fps});
    }
    if (!meta.instanceBoxes.empty()) m.push_back({"cloudbake_instance_boxes", instanceBoxesText(meta.instanceBoxes)});
    if (meta.lodLevels > 1) m.push_back({"cloudbake_lod_levels", int64_t(meta.lodLevels)});
    if (meta.tileIndex > 0) {
        m.push_back({"cloudbake_tile_index", int64_t(meta.tileIndex)});
        m.push_back({"cloudbake_tile_count", int64_t(meta.tileCount)});
        m.push_back({"cloudbake_scene_hash", meta.sceneHash});
        m.push_back({"cloudbake_tile_layout", meta.tileLayout});
        m.push_back({"cloudbake_tile_box", meta.tileBox});
    }
    return m;
}

void writeChunksInOrder(const char* writer, const Arena& arena, const std::vector<uint64_t>& at,
                        const std::vector<uint64_t>& bytes, const std::function<void(size_t, std::string&)>& recompress,
                        const std::function<void(const char*, size_t)>& write)
{
    const size_t count = at.size();
    std::vector<std::string> again(count);
    size_t next = 0;
    const size_t tokens = size_t(std::max(2, 2 * tbb::this_task_arena::max_concurrency()));
    tbb::parallel_pipeline(
        tokens,
        tbb::make_filter<void, size_t>(tbb::filter_mode::serial_in_order,
                                       [&](tbb::flow_control& fc) -> size_t {
                                           if (next == count) fc.stop();
                                           return next++;
                                       }) &
            tbb::make_filter<size_t, size_t>(tbb::filter_mode::parallel,
                                             [&](size_t k) {
                                                 if (k < count && at[k] == kNotKept) recompress(k, again[k]);
                                                 return k;
                                             }) &
            tbb::make_filter<size_t, void>(tbb::filter_mode::serial_in_order, [&](size_t k) {
                if (k >= count) return;
                const bool kept = at[k] != kNotKept;
                const char* p = kept ? arena.at(size_t(at[k])) : again[k].data();
                const size_t n = kept ? size_t(bytes[k]) : again[k].size();
                if (n != bytes[k]) throw std::logic_error(std::string(writer) + ": a leaf chunk compressed to other bytes");
                write(p, n);
                if (!kept) std::string().swap(again[k]);
            }));
}

StepClock::StepClock(const char* writer)
    : mWriter(writer), mOn(std::getenv("CLOUDBAKE_PROFILE") != nullptr), mLast(std::chrono::steady_clock::now())
{
}

void StepClock::mark(const char* step)
{
    if (!mOn) return;
    const auto now = std::chrono::steady_clock::now();
    const std::string label = std::string(mWriter) + ": " + step;
    std::fprintf(stderr, "profile:   %-40s %6.1f ms\n", label.c_str(), 1e3 * std::chrono::duration<double>(now - mLast).count());
    mLast = now;
}

} // namespace vdbfile

namespace {

bool endsWith(const std::string& s, const std::string& suffix)
{
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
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

} // namespace cloudbake::bake
