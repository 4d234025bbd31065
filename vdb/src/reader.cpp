// reader.cpp — open a VDB or NanoVDB file, describe its grids, decode one (see reader.h).
//
// The reader follows OpenVDB's io code (Archive, GridDescriptor, MetaMap, Transform/Maps,
// RootNode/InternalNode/LeafNode read{Topology,Buffers}, io::readCompressedValues) for
// file format versions 222–225, and bounds every length, count and offset by the bytes
// that are really in the file before it trusts it. Its layers, by concern, beside this file
// (as OpenVDB's io/ is laid out):
//  - format.h and cloudbake/vdb/codes.h: the format's byte counts and codes;
//  - byte_cursor: bounds-checked reading;
//  - archive: header, grid descriptors, metadata (class, half-float flag, box claims);
//  - transform: a grid's maps as an affine index → world map;
//  - topology: the chosen grid's tree, counted (the memory check comes before any
//    allocation), then planned (internal nodes decoded, leaf chunks located), then its
//    leaves decoded in parallel;
//  - values: leaf and internal-node value decompression (cloudbake/vdb/half.h decodes
//    16-bit values);
//  - nanovdb: NanoVDB files into the same tree.
// This file holds the public API: reading the file, the errors that name it, and the
// checks before a grid is decoded.
#include "cloudbake/vdb/reader.h"

#include "archive.h"
#include "nanovdb.h"
#include "topology.h"

#include "cloudbake/error.h"
#include "cloudbake/strings.h"
#include "cloudbake/system.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace cloudbake::vdb {

std::string describeGrids(const std::vector<GridInfo>& grids)
{
    if (grids.empty()) return "no grids";
    std::string s;
    for (const auto& g : grids) {
        if (!s.empty()) s += ", ";
        s += "'" + g.name + "' (" + g.type + (g.half ? " stored as half" : "") + ", " + g.gridClass + ")";
    }
    return s;
}

namespace {

// A file's bytes: read into memory, or (large files) mapped read-only.
struct Unmap {
    size_t n;
    void operator()(void* p) const { ::munmap(p, n); }
};

struct Bytes {
    PageBuffer buf;
    std::unique_ptr<void, Unmap> mapped{nullptr, Unmap{0}};
    size_t n = 0;
    const uint8_t* data() const { return static_cast<const uint8_t*>(mapped ? mapped.get() : buf.data()); }
    size_t size() const { return n; }
};

// From this size up a file is mapped, not read: reading it copies every byte into fresh
// memory that the kernel first zeroes (a quarter of a 1 GiB tile's render went to zeroing
// pages), while a mapping shares the page cache's pages, and a chunk the reader skips by its
// byte count is never copied. The price: a file truncated by another process while it is
// being read ends the process (SIGBUS) instead of giving an error, as any reader that maps
// files (OpenVDB's delayed loading) has it. Small files are read.
constexpr uint64_t kMapFrom = uint64_t(64) << 20;

Bytes readAllBytes(const std::string& path)
{
    struct stat st;
    if (::stat(path.c_str(), &st) != 0) throwInput(path + ": cannot open: " + std::strerror(errno));
    if (S_ISDIR(st.st_mode)) throwInput(path + ": is a folder, expected a VDB or NanoVDB file");
    if (!S_ISREG(st.st_mode)) throwInput(path + ": is not a regular file, expected a VDB or NanoVDB file");
    if (st.st_size == 0) throwInput(path + ": is empty (0 bytes), expected a VDB or NanoVDB file");
    const uint64_t mem = physicalMemoryBytes();
    if (mem && uint64_t(st.st_size) > mem / 2)
        throwLimit(path + ": the file has " + formatBytes(double(st.st_size)) + ", more than half of this machine's memory (" +
                   formatBytes(double(mem)) + ")");
    Bytes bytes;
    bytes.n = size_t(st.st_size);
    if (uint64_t(st.st_size) >= kMapFrom) {
        const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd < 0) throwInput(path + ": cannot open: " + std::strerror(errno));
        // The size of the file opened, not of the path's file a moment ago (a tile replaced by
        // an atomic rename in between): a mapping past the end would end in SIGBUS.
        struct stat opened;
        if (::fstat(fd, &opened) != 0 || !S_ISREG(opened.st_mode) || opened.st_size == 0) {
            const int err = errno;
            ::close(fd);
            throwInput(path + ": changed while it was opened: " + std::strerror(err));
        }
        bytes.n = size_t(opened.st_size);
        void* p = ::mmap(nullptr, bytes.n, PROT_READ, MAP_PRIVATE, fd, 0);
        const int err = errno;
        ::close(fd);
        if (p == MAP_FAILED) throwInput(path + ": cannot read: " + std::strerror(err));
        // Read ahead grid by grid (decode), not the whole file: a view may skip most of it.
        bytes.mapped = std::unique_ptr<void, Unmap>(p, Unmap{bytes.n});
        return bytes;
    }
    try {
        bytes.buf = PageBuffer(bytes.n);
    } catch (const std::bad_alloc&) {
        throwLimit(path + ": out of memory reading " + formatBytes(double(st.st_size)));
    }
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throwInput(path + ": cannot open: " + std::strerror(errno));
    size_t got = 0;
    while (got < bytes.size()) {
        const ssize_t n = ::read(fd, static_cast<uint8_t*>(bytes.buf.data()) + got, bytes.size() - got);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            const int err = errno;
            ::close(fd);
            throwInput(path + ": cannot read: " + (n < 0 ? std::strerror(err) : "the file shrank while being read"));
        }
        got += size_t(n);
    }
    ::close(fd);
    return bytes;
}

std::string coordText(const int32_t c[3])
{
    return "[" + std::to_string(c[0]) + ", " + std::to_string(c[1]) + ", " + std::to_string(c[2]) + "]";
}

Archive readVdbArchive(const std::string& path, const uint8_t* data, size_t size)
{
    try {
        return readArchive(data, size);
    } catch (const FormatError& e) {
        throwInput(path + ": not a valid VDB file: " + e.message);
    }
}

NanoArchive readNanoArchive(const std::string& path, const uint8_t* data, size_t size)
{
    try {
        return vdb::readNanoArchive(data, size);
    } catch (const FormatError& e) {
        throwInput(path + ": not a valid NanoVDB file: " + e.message);
    }
}

template <class ArchiveT>
std::vector<GridInfo> infosOf(const ArchiveT& archive)
{
    std::vector<GridInfo> infos;
    for (const auto& g : archive.grids) infos.push_back(g.info);
    return infos;
}

// Decode into `data` with `decode`: corrupt bytes are Error(Input) naming the grid (and
// listing the file's grids), memory Error(Limit).
template <typename Decode>
void decodeGuarded(const std::string& path, const std::string& gridName, const std::string& list, FogGridData& data, Decode&& decode)
{
    try {
        decode(data);
    } catch (const FormatError& e) {
        throwInput(path + ": grid '" + gridName + "' is corrupt: " + e.message + list);
    } catch (const std::bad_alloc&) {
        throwLimit(path + ": out of memory while reading grid '" + gridName + "'");
    }
}

} // namespace

struct GridFile::Impl {
    Bytes bytes;
    FileInfo info;
    std::vector<std::string> uniqueNames;
    bool nano = false;
    Archive archive;
    NanoArchive nanoArchive;
};

GridFile::GridFile(const std::string& path) : mImpl(std::make_unique<Impl>())
{
    mImpl->bytes = readAllBytes(path);
    describe(path);
}

GridFile::GridFile(const std::string& name, const void* data, size_t size) : mImpl(std::make_unique<Impl>())
{
    if (size == 0) throwInput(name + ": is empty (0 bytes), expected a VDB or NanoVDB file");
    Bytes& b = mImpl->bytes;
    b.n = size;
    try {
        b.buf = PageBuffer(size);
    } catch (const std::bad_alloc&) {
        throwLimit(name + ": out of memory reading " + formatBytes(double(size)));
    }
    std::memcpy(b.buf.data(), data, size);
    describe(name);
}

void GridFile::describe(const std::string& path)
{
    Impl& m = *mImpl;
    m.info.path = path;
    m.nano = isNanoVdb(m.bytes.data(), m.bytes.size());
    if (m.nano) {
        m.nanoArchive = readNanoArchive(path, m.bytes.data(), m.bytes.size());
        m.info.format = "NanoVDB " + m.nanoArchive.version;
        m.info.grids = infosOf(m.nanoArchive);
    } else {
        m.archive = readVdbArchive(path, m.bytes.data(), m.bytes.size());
        const Archive& a = m.archive;
        m.info.format = "OpenVDB file format " + std::to_string(a.fileVersion) + ", written by OpenVDB " + std::to_string(a.libraryMajor) +
                        "." + std::to_string(a.libraryMinor);
        m.info.fileVersion = a.fileVersion;
        m.info.grids = infosOf(a);
        for (const auto& g : a.grids) m.uniqueNames.push_back(g.uniqueName);
    }
}

GridFile::~GridFile() = default;
GridFile::GridFile(GridFile&&) noexcept = default;
GridFile& GridFile::operator=(GridFile&&) noexcept = default;

const FileInfo& GridFile::info() const { return mImpl->info; }
const std::vector<std::string>& GridFile::uniqueNames() const { return mImpl->uniqueNames; }

void GridFile::decode(size_t index, FogGridData& out, const LeafSelect* select, Refused refused) const
{
    const Impl& m = *mImpl;
    const std::string& path = m.info.path;
    const std::vector<GridInfo>& infos = m.info.grids;
    const std::string list = "; the file has " + describeGrids(infos);
    const uint64_t mem = physicalMemoryBytes();
    out.path = path;
    out.name = infos.at(index).name;
    out.info = infos[index];
    out.fileGrids = infos;
    if (m.nano) {
        const NanoGridRecord& chosen = m.nanoArchive.grids[index];
        const double need = nanoGridBytes(chosen);
        if (mem && need > double(mem) / 2)
            throwLimit(path + ": grid '" + chosen.info.name + "' needs about " + formatBytes(need) + " in memory, more than half of this machine's " +
                       formatBytes(double(mem)));
        decodeGuarded(path, chosen.info.name, list, out, [&](FogGridData& d) { decodeNanoGrid(m.bytes.data(), chosen, d); });
        out.leavesInFile = out.tree.leafCount;
        return;
    }
    const GridRecord& chosen = m.archive.grids[index];
    if (!chosen.instanceParent.empty())
        throwInput(path + ": grid '" + chosen.info.name + "' is an instance of '" + baseName(chosen.instanceParent) +
                   "'; instanced grids are not supported" + list);
    // OpenVDB writes an empty grid's box as [INT_MAX…] to [INT_MIN…]: nothing claimed.
    const bool claimsBox = chosen.hasClaimedBBox && chosen.claimedMin[0] <= chosen.claimedMax[0] &&
                           chosen.claimedMin[1] <= chosen.claimedMax[1] && chosen.claimedMin[2] <= chosen.claimedMax[2];
    if (claimsBox) {
        for (int i = 0; i < 3; ++i) {
            const int64_t lo = chosen.claimedMin[i], hi = chosen.claimedMax[i];
            if (std::abs(lo) > kMaxIndexCoord || std::abs(hi) > kMaxIndexCoord || hi - lo + 1 > kMaxIndexExtent)
                throwInput(path + ": grid '" + chosen.info.name + "' claims a bounding box from " + coordText(chosen.claimedMin) + " to " +
                           coordText(chosen.claimedMax) + ", more than " + std::to_string(kMaxIndexExtent) + " voxels per side");
        }
    }
    const uint8_t* data = m.bytes.data();
    const size_t size = m.bytes.size();
    if (m.bytes.mapped && chosen.endPos > chosen.gridPos && uint64_t(chosen.endPos) <= size) {
        // The walks go through the grid's bytes in order: read them ahead.
        const uintptr_t page = uintptr_t(::sysconf(_SC_PAGESIZE));
        const uintptr_t from = (reinterpret_cast<uintptr_t>(data) + uintptr_t(chosen.gridPos)) / page * page;
        ::madvise(reinterpret_cast<void*>(from), reinterpret_cast<uintptr_t>(data) + uintptr_t(chosen.endPos) - from, MADV_WILLNEED);
    }
    decodeGuarded(path, chosen.info.name, list, out, [&](FogGridData& d) {
        GridRecord g = chosen;
        // A stream's grids were walked (and counted) when the archive was read.
        const TreeCounts counts = chosen.streamCounts ? *chosen.streamCounts : countTree(data, size, g, /*stream=*/false);  // checks every chunk
        auto check = [&](double need, uint64_t leaves) {
            if (mem && need > double(mem) / 2)
                throwLimit(path + ": grid '" + chosen.info.name + "' needs about " + formatBytes(need) + " in memory (" +
                           formatCount(double(leaves)) + " leaves), more than half of this machine's " + formatBytes(double(mem)));
        };
        // A partial read is checked once the leaves it keeps are known (after planning,
        // whose leaf room is address space only).
        if (!select) check(treeBytes(counts), counts.leafNodes);
        g = chosen;
        TreePlan plan = planTree(data, g, counts, d, /*noReserve=*/select != nullptr);
        d.leavesInFile = plan.chunks.size();
        std::vector<uint8_t> keep;
        if (select) {
            keep.resize(plan.chunks.size());
            uint64_t kept = 0;
            for (size_t i = 0; i < keep.size(); ++i) {
                keep[i] = (*select)(plan.chunks[i].origin) ? 1 : 0;
                kept += keep[i];
            }
            check(treeBytes(counts, kept), kept);
        }
        if (select && refused == Refused::Drop) {
            dropLeaves(plan, d.tree, keep);
            decodeLeaves(data, plan, d);
        } else {
            decodeLeaves(data, plan, d, select ? &keep : nullptr);
        }
    });
}

FileInfo fileInfo(const std::string& path) { return GridFile(path).info(); }

std::vector<GridInfo> listGrids(const std::string& path) { return fileInfo(path).grids; }

} // namespace cloudbake::vdb
