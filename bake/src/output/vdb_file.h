// The parts of writing a .vdb file that need no OpenVDB type (vdb_io.cpp, vdb_writer.cpp):
// the deterministic UUID (hashed from the file's bytes), the hashing stream buffer into an
// AtomicOutput, the final UUID write + fsync + rename, the arena of compressed leaves and
// cloudbake's grid metadata. Internal to cloudbake::bake; includes no OpenVDB header.
#pragma once

#include "cloudbake/atomic_output.h"
#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/vdb/page_buffer.h"

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <streambuf>
#include <string>
#include <variant>
#include <vector>

namespace cloudbake::bake::vdbfile {

// FNV-1a, 64 bit, from two bases (128 bits for the UUID), over 8-byte little-endian words and
// then the tail bytes: a byte-wise FNV is one dependent multiply per byte (~4 cycles/byte, it
// was the largest part of serialising a big grid); per word it is 8x fewer. Incremental: feed
// chunks whose sizes are multiples of 8, then a last chunk of any size.
struct UuidHash {
    uint64_t h1 = 0xcbf29ce484222325ULL, h2 = 0x84222325cbf29ce4ULL;
    void add(const unsigned char* p, size_t n);
};

// OpenVDB's header (io/Archive.cc writeHeader): int64 magic, uint32 file version, uint32 major,
// uint32 minor, char hasGridOffsets, then the UUID as 36 ASCII characters.
constexpr size_t kUuidOffset = 8 + 4 + 4 + 4 + 1;
constexpr size_t kUuidLength = 36;

// Throws std::runtime_error unless `header` has a UUID's dashes at kUuidOffset.
void checkUuidLayout(const char* header, size_t size);

// The UUID of a file whose hash (UUID blanked to '0') is `h`. Version-4 and variant bits are
// kept valid.
std::string uuidOf(const UuidHash& h);

// Replace the UUID in `bytes` with one hashed from the file's bytes (with the UUID blanked),
// so the same grid and options give the same file.
void makeUuidDeterministic(std::string& bytes);

// An output stream buffer straight into an AtomicOutput, hashing as it goes (the UUID bytes
// hashed as '0'), so a big grid's file never sits in memory: 1 MiB at a time. tellp() works
// (seekoff(0, cur)); nothing else seeks.
class HashingFileBuf : public std::streambuf {
public:
    explicit HashingFileBuf(AtomicOutput& out);
    // Flush the rest; returns the file's size.
    uint64_t finish();
    const UuidHash& hash() const { return mHash; }

protected:
    int_type overflow(int_type c) override;
    std::streamsize xsputn(const char* s, std::streamsize n) override;
    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override;

private:
    void flushBuffer();
    AtomicOutput& mOut;
    std::vector<char> mBuf;
    UuidHash mHash;
    uint64_t mWritten = 0;
    char mUuid[kUuidLength];
};

// After `buf.finish()` returned `size`: the UUID (known only after the last byte) written in
// place into the temporary file, then fsync and rename (AtomicOutput::commit). Failures are
// Error(ExitCode::Output) naming `path`.
void commitHashed(AtomicOutput& out, const HashingFileBuf& buf, uint64_t size, const std::string& path);

// Anonymous memory for the compressed leaves the writer keeps: the project's page-mapped
// arena (cloudbake/vdb/page_buffer.h), in transparent huge pages where the kernel has them
// (madvise mode): writing a few MiB into fresh 4 KiB pages is one page fault per page, which
// costs more than compressing them again on a virtual machine with slow faults; a 2 MiB page
// is one fault. Untouched parts cost nothing. std::bad_alloc on failure.
class Arena {
public:
    explicit Arena(size_t bytes) : mBuf(bytes) {}
    char* at(size_t offset) const { return static_cast<char*>(mBuf.data()) + offset; }

private:
    cloudbake::vdb::PageBuffer mBuf;
};

// cloudbake's own metadata of a baked grid (docs/FORMATS.md, "The baked grid"): each
// cloudbake_* entry with its string, int64 or double value, the optional ones (frame, instance
// boxes, tile) only when present: what the writer writes.
struct CloudbakeMetadata {
    std::string name;
    std::variant<std::string, int64_t, double> value;
};
std::vector<CloudbakeMetadata> cloudbakeMetadata(const GridMetadata& meta);

// A chunk of compressed leaves that the arena did not keep (its place in `at` below).
constexpr uint64_t kNotKept = ~uint64_t(0);

// The leaf buffers of a grid in file order, chunk by chunk, through `write(p, n)`: chunk k is
// `bytes[k]` long and sits in `arena` at `at[k]`, or (kNotKept) is compressed again by
// `recompress(k, buffer)`, in parallel, a few chunks ahead of the writing, each into a buffer
// owned here (an exception leaks nothing). A chunk that comes out another length is a
// std::logic_error naming `writer`.
void writeChunksInOrder(const char* writer, const Arena& arena, const std::vector<uint64_t>& at,
                        const std::vector<uint64_t>& bytes, const std::function<void(size_t, std::string&)>& recompress,
                        const std::function<void(const char*, size_t)>& write);

// CLOUDBAKE_PROFILE=1: a writer's steps on stderr, each with the wall milliseconds since the
// previous one ("profile:   WRITER: STEP  N ms", after job.cpp's phases).
class StepClock {
public:
    explicit StepClock(const char* writer);
    void mark(const char* step);

private:
    const char* mWriter;
    bool mOn;
    std::chrono::steady_clock::time_point mLast;
};

} // namespace cloudbake::bake::vdbfile
