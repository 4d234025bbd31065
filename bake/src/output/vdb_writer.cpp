// cloudbake's .vdb writer: OpenVDB 10's file layout with each leaf compressed once, in
// parallel (see vdb_writer.h). The layout follows OpenVDB 10.0.1's io/Archive.cc:
// Archive::write (header, file metadata, grid count, unique names), Archive::writeGrid
// (descriptor, stream positions, per-grid compression, metadata with "file_delayed_load" and
// the statistics, transform, topology, buffers) and PopulateDelayedLoadMetadataOp (each
// leaf's mask-compression code and compressed size); every piece of the grid itself is
// serialised by OpenVDB's own functions (GridDescriptor, MetaMap::writeMeta, writeTransform,
// writeTopology, LeafNode::writeBuffers).
#include "output/vdb_writer.h"
#include "output/vdb_file.h"

#include <openvdb/io/Compression.h>
#include <openvdb/io/DelayedLoadMetadata.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/io/io.h>
#include <openvdb/tree/LeafManager.h>

#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <new>
#include <memory>
#include <set>
#include <stdexcept>
#include <streambuf>
#include <type_traits>
#include <vector>

namespace cloudbake::bake {
namespace {

using openvdb::FloatGrid;
using openvdb::FloatTree;
using LeafT = FloatTree::LeafNodeType;
using MaskT = LeafT::NodeMaskType;  // the same NodeMask<3> for every value type
namespace io = openvdb::io;

// Output stream buffers into memory, with what was written readable (no put area: OpenVDB
// writes in pieces of a few bytes to a few KiB).
class ByteSink : public std::streambuf {
public:
    virtual const char* bytes() const = 0;
    virtual size_t size() const = 0;

protected:
    int_type overflow(int_type c) override
    {
        if (!traits_type::eq_int_type(c, traits_type::eof())) {
            const char ch = traits_type::to_char_type(c);
            xsputn(&ch, 1);
        }
        return traits_type::not_eof(c);
    }
    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override
    {
        if (off != 0 || dir != std::ios_base::cur || !(which & std::ios_base::out)) return pos_type(off_type(-1));
        return pos_type(off_type(size()));
    }
};

// Appending to a string.
class StringSink : public ByteSink {
public:
    explicit StringSink(std::string& s) : mS(s) {}
    const char* bytes() const override { return mS.data(); }
    size_t size() const override { return mS.size(); }

protected:
    std::streamsize xsputn(const char* p, std::streamsize n) override
    {
        mS.append(p, size_t(n));
        return n;
    }

private:
    std::string& mS;
};

using vdbfile::Arena;

constexpr uint32_t kDataCompression = io::COMPRESS_BLOSC | io::COMPRESS_ZIP;

// At most what LeafNode<float>::writeBuffers writes: value mask, code, two inactive values,
// selection mask, int64 size, the values (Blosc adds at most 16 bytes, zip less or raw). The
// chunk buffers reserve it (untouched capacity costs no memory) and never grow.
template <typename ValueT>
constexpr size_t kLeafBytesBound = 64 + 1 + 2 * sizeof(ValueT) + 64 + 8 + 512 * sizeof(ValueT) + 16;

// What PopulateDelayedLoadMetadataOp stores per leaf.
struct LeafRecord {
    int8_t mask = 0;
    int64_t compressedSize = 0;
};

// The bytes io::writeCompressedValues puts before the compressed values (the data chunk:
// int64 size, then the Blosc or zip bytes), for the mask-compression code it wrote.
// (Inactive values are written as whole ValueT, half floats or not: io::writeCompressedValues.)
template <typename ValueT>
size_t valuesHeaderBytes(int8_t written)
{
    size_t n = 1;  // the code itself
    if (written == io::NO_MASK_AND_ONE_INACTIVE_VAL || written == io::MASK_AND_ONE_INACTIVE_VAL ||
        written == io::MASK_AND_TWO_INACTIVE_VALS)
        n += sizeof(ValueT);
    if (written == io::MASK_AND_TWO_INACTIVE_VALS) n += sizeof(ValueT);
    if (written == io::MASK_AND_NO_INACTIVE_VALS || written == io::MASK_AND_ONE_INACTIVE_VAL ||
        written == io::MASK_AND_TWO_INACTIVE_VALS)
        n += MaskT::memUsage();
    return n;
}

// One grid's leaf buffers, as Tree::writeBuffers writes them (LeafManager's order is the
// tree's depth-first order, the order of RootNode/InternalNode::writeBuffers). GridT: FloatGrid
// or Vec3SGrid (the density and the velocity).
template <typename GridT>
class LeafBuffers {
public:
    using TreeT = typename GridT::TreeType;
    using ValueT = typename GridT::ValueType;
    using GridLeafT = typename TreeT::LeafNodeType;
    static_assert(std::is_same_v<typename GridLeafT::NodeMaskType, MaskT>, "8³ leaves");

    LeafBuffers(const GridT& grid, uint32_t gridCompression, uint32_t archiveCompression)
        : mLeaves(grid.constTree()), mBackground(grid.constTree().background()), mHalf(grid.saveFloatAsHalf()),
          mCompression(gridCompression), mArchiveCompression(archiveCompression)
    {
    }

    size_t leafCount() const { return mLeaves.leafCount(); }

    // Serialise leaves [begin, end) into `out` (appended), as LeafNode::writeBuffers does on
    // the file's stream; with `records`, fill in their delayed-load entries.
    void serialize(size_t begin, size_t end, ByteSink& out, LeafRecord* records) const
    {
        std::ostream os(&out);
        // What the file's stream carries when Tree::writeBuffers runs (Archive::writeGrid,
        // RootNode::writeTopology): the grid's compression and the background.
        io::setDataCompression(os, mCompression);
        io::setGridBackgroundValuePtr(os, &mBackground);
        const bool sizes = (mArchiveCompression & kDataCompression) != 0;
        // The delayed-load sizes are those of the archive's compression, the data that of the
        // grid's (Archive::setGridCompression drops zip for fog volumes and level sets):
        // when they differ, the sizes are computed apart, as OpenVDB does.
        const bool sizesFromBytes = ((mArchiveCompression ^ mCompression) & kDataCompression) == 0;
        for (size_t i = begin; i < end; ++i) {
            const GridLeafT& leaf = mLeaves.leaf(i);
            const size_t start = out.size();
            leaf.writeBuffers(os, mHalf);
            if (!records) continue;
            LeafRecord& r = records[i];
            const size_t maskBytes = MaskT::memUsage();
            if (out.size() < start + maskBytes + 1) throw std::logic_error("vdb writer: short leaf buffer");
            const int8_t written = int8_t(out.bytes()[start + maskBytes]);
            // The delayed-load mask code is io::MaskCompress's, which writeCompressedValues
            // wrote with mask compression on; without it, it wrote "all values" and OpenVDB
            // still records MaskCompress's code.
            if (mCompression & io::COMPRESS_ACTIVE_MASK) r.mask = written;
            else r.mask = io::MaskCompress<ValueT, MaskT>(leaf.valueMask(), MaskT(), leaf.buffer().data(), mBackground).metadata;
            if (!sizes) continue;
            if (sizesFromBytes) {
                const size_t prefix = maskBytes + valuesHeaderBytes<ValueT>(written);
                if (out.size() < start + prefix) throw std::logic_error("vdb writer: short leaf buffer");
                const size_t chunk = out.size() - start - prefix;
                // No values at all (half floats, no active voxel): OpenVDB writes no chunk but
                // counts 0 + the 8-byte size.
                r.compressedSize = int64_t(chunk == 0 ? 8 : chunk);
            } else {
                r.compressedSize = int64_t(io::writeCompressedValuesSize(leaf.buffer().data(), GridLeafT::SIZE, leaf.valueMask(),
                                                                         uint8_t(r.mask), mHalf, mArchiveCompression) +
                                           8);
            }
        }
    }

private:
    openvdb::tree::LeafManager<const TreeT> mLeaves;
    const ValueT mBackground;
    const bool mHalf;
    const uint32_t mCompression, mArchiveCompression;
};

void writeInt64At(std::string& s, size_t at, int64_t v) { std::memcpy(&s[at], &v, sizeof v); }


} // namespace

void writeVdbArchive(std::ostream& os, const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& fileMeta,
                     const VdbArchiveOptions& options)
{
    if (options.uuid.size() != 36) throw std::invalid_argument("vdb writer: the UUID must have 36 characters");
    const uint32_t compression = options.compression;
    vdbfile::StepClock clock("vdb writer");
    const size_t perChunk = std::max<size_t>(1, options.leavesPerChunk);

    std::vector<openvdb::GridBase::ConstPtr> floatGrids;  // float or Vec3s grids
    std::set<const openvdb::TreeBase*> trees;
    for (const auto& g : grids) {
        if (!g) continue;
        if (!g->isType<FloatGrid>() && !g->isType<openvdb::Vec3SGrid>())
            throw std::invalid_argument("vdb writer: " + g->getName() + " is a " + g->type() +
                                        ", only float and vec3s grids are written");
        if (!trees.insert(&g->baseTree()).second)
            throw std::invalid_argument("vdb writer: grids sharing a tree (OpenVDB's instances) are not written");
        floatGrids.push_back(g);
    }

    // The file-level stream state of Archive::write, on a stream into memory; the header,
    // metadata, descriptors and topology are small and go through it, then to `os`.
    std::string text;
    StringSink sink(text);
    std::ostream ts(&sink);
    io::StreamMetadata::Ptr fileState(new io::StreamMetadata);
    io::setStreamMetadataPtr(ts, fileState, /*transfer=*/false);
    io::setDataCompression(ts, compression);
    io::setWriteGridStatsMetadata(ts, options.gridStats);
    uint64_t written = 0;  // bytes already in `os`

    // Archive::writeHeader.
    {
        const int64_t magic = openvdb::OPENVDB_MAGIC;
        ts.write(reinterpret_cast<const char*>(&magic), sizeof magic);
        uint32_t version = openvdb::OPENVDB_FILE_VERSION;
        ts.write(reinterpret_cast<const char*>(&version), sizeof version);
        version = openvdb::OPENVDB_LIBRARY_MAJOR_VERSION;
        ts.write(reinterpret_cast<const char*>(&version), sizeof version);
        version = openvdb::OPENVDB_LIBRARY_MINOR_VERSION;
        ts.write(reinterpret_cast<const char*>(&version), sizeof version);
        const char hasGridOffsets = options.seekable;
        ts.write(&hasGridOffsets, 1);
        ts.write(options.uuid.data(), 36);
    }
    fileMeta.writeMeta(ts);
    const int32_t gridCount = int32_t(floatGrids.size());
    ts.write(reinterpret_cast<const char*>(&gridCount), sizeof gridCount);

    // Unique names, as Archive::write.
    std::map<std::string, int> nameCount;
    for (const auto& g : floatGrids) ++nameCount[g->getName()];  // (the grids' own names)
    std::set<std::string> uniqueNames;

    // One grid, as Archive::writeGrid; GridT is the grid's concrete type.
    const auto writeOne = [&](const auto& grid) {
        using GridT = typename std::decay_t<decltype(grid)>::element_type;
        std::string name = grid->getName();
        if (name.empty() || nameCount[name] > 1) name = io::GridDescriptor::addSuffix(name, 0);
        for (int n = 1; uniqueNames.count(name); ++n) name = io::GridDescriptor::addSuffix(grid->getName(), n);
        uniqueNames.insert(name);
        io::GridDescriptor gd(name, grid->type(), grid->saveFloatAsHalf());

        // Archive::writeGrid: per-grid stream metadata.
        io::StreamMetadata::Ptr gridState(new io::StreamMetadata(*fileState));
        gridState->setHalfFloat(grid->saveFloatAsHalf());
        gridState->gridMetadata() = static_cast<const openvdb::MetaMap&>(*grid);
        io::setStreamMetadataPtr(ts, gridState, /*transfer=*/false);

        gd.writeHeader(ts);
        const size_t offsetPos = text.size();
        gd.writeStreamPos(ts);  // zeros; filled in below when seekable
        const uint64_t gridPos = written + text.size();

        // Archive::setGridCompression.
        uint32_t c = compression;
        if (grid->getGridClass() == openvdb::GRID_LEVEL_SET || grid->getGridClass() == openvdb::GRID_FOG_VOLUME)
            c &= ~uint32_t(io::COMPRESS_ZIP);
        io::setDataCompression(ts, c);
        ts.write(reinterpret_cast<const char*>(&c), sizeof c);

        // Every leaf serialised once, in parallel chunks, each into its thread's scratch
        // buffer, then packed into the arena (in whatever order the chunks finish; each
        // chunk's place is recorded). The chunks that no longer fit under the memory cap are
        // only measured, and serialised again when their turn to be written comes.
        const LeafBuffers<GridT> leaves(*grid, c, compression);
        const size_t leafCount = leaves.leafCount();
        const size_t chunkCount = (leafCount + perChunk - 1) / perChunk;
        const size_t chunkBound = perChunk * kLeafBytesBound<typename GridT::ValueType>;
        const size_t keep = std::min(leafCount * kLeafBytesBound<typename GridT::ValueType>,
                                     options.keepBytes ? options.keepBytes
                                                       : std::max<size_t>(size_t(32) << 20, leafCount * LeafT::SIZE * sizeof(typename GridT::ValueType) / 8));
        const Arena arena(keep);
        using vdbfile::kNotKept;
        std::atomic<uint64_t> packed{0};
        auto chunkLeaves = [&](size_t k) { return std::make_pair(k * perChunk, std::min(leafCount, (k + 1) * perChunk)); };
        std::vector<LeafRecord> records(leafCount);
        std::vector<uint64_t> chunkBytes(chunkCount, 0), chunkAt(chunkCount, kNotKept);
        tbb::enumerable_thread_specific<std::string> scratch;
        // The topology (masks, tiles, node values) does not depend on the leaf buffers: it is
        // serialised meanwhile, on its own stream with the grid's state (compression c).
        std::string topology;
        tbb::task_group topologyTask;
        topologyTask.run([&] {
            StringSink sink(topology);
            std::ostream tos(&sink);
            io::StreamMetadata::Ptr state(new io::StreamMetadata(*gridState));
            io::setStreamMetadataPtr(tos, state, /*transfer=*/false);
            io::setDataCompression(tos, c);
            grid->writeTopology(tos);
            if (!tos) throw std::runtime_error("vdb writer: the topology could not be serialised");
        });
        try {
            tbb::parallel_for(tbb::blocked_range<size_t>(0, chunkCount, 1), [&](const tbb::blocked_range<size_t>& r) {
                std::string& bytes = scratch.local();
                for (size_t k = r.begin(); k < r.end(); ++k) {
                    const auto [begin, end] = chunkLeaves(k);
                    bytes.clear();
                    bytes.reserve(chunkBound);
                    StringSink sink(bytes);
                    leaves.serialize(begin, end, sink, records.data());
                    chunkBytes[k] = bytes.size();
                    const uint64_t at = packed.fetch_add(bytes.size());
                    if (at + bytes.size() <= keep) {
                        std::memcpy(arena.at(size_t(at)), bytes.data(), bytes.size());
                        chunkAt[k] = at;
                    }
                }
            });
        } catch (...) {
            try {
                topologyTask.wait();  // it reads the grid and writes `topology`: done before unwinding
            } catch (...) {
            }
            throw;
        }
        topologyTask.wait();
        scratch.clear();
        uint64_t bufferBytes = 0;
        for (uint64_t b : chunkBytes) bufferBytes += b;
        clock.mark("leaves serialised");

        // The metadata: the grid's, the delayed-load entries, the statistics.
        const openvdb::GridBase::Ptr copy = openvdb::ConstPtrCast<openvdb::GridBase>(grid->copyGrid());
        {
            io::DelayedLoadMetadata dl;
            if (leafCount > 0) {
                dl.resizeMask(leafCount);
                if (compression & kDataCompression) dl.resizeCompressedSize(leafCount);
                for (size_t i = 0; i < leafCount; ++i) {
                    dl.setMask(i, records[i].mask);
                    if (compression & kDataCompression) dl.setCompressedSize(i, records[i].compressedSize);
                }
            }
            copy->insertMeta(openvdb::GridBase::META_FILE_DELAYED_LOAD, dl);
        }
        std::vector<LeafRecord>().swap(records);
        if (io::getWriteGridStatsMetadata(ts)) {
            copy->addStatsMetadata();
            copy->insertMeta(openvdb::GridBase::META_FILE_COMPRESSION,
                             openvdb::StringMetadata(io::compressionToString(io::getDataCompression(ts))));
        }
        clock.mark("delayed-load, stats");
        copy->writeMeta(ts);
        grid->writeTransform(ts);
        const uint64_t blockPos = written + text.size() + topology.size();
        if (options.seekable) {
            writeInt64At(text, offsetPos, int64_t(gridPos));
            writeInt64At(text, offsetPos + 8, int64_t(blockPos));
            writeInt64At(text, offsetPos + 16, int64_t(blockPos + bufferBytes));
        }
        io::setStreamMetadataPtr(ts, fileState, /*transfer=*/false);
        io::setDataCompression(ts, compression);

        clock.mark("metadata");
        os.write(text.data(), std::streamsize(text.size()));
        written += text.size();
        text.clear();
        // The topology from its own string, not appended to `text`: a big grid's is tens of
        // MiB, and a copy of it would sit beside the arena at the writer's peak of memory.
        os.write(topology.data(), std::streamsize(topology.size()));
        written += topology.size();
        std::string().swap(topology);

        // The buffers in file order; the chunks not kept serialised again on the way.
        vdbfile::writeChunksInOrder(
            "vdb writer", arena, chunkAt, chunkBytes,
            [&](size_t k, std::string& bytes) {
                const auto [begin, end] = chunkLeaves(k);
                bytes.reserve(chunkBound);
                StringSink sink(bytes);
                leaves.serialize(begin, end, sink, nullptr);
            },
            [&](const char* p, size_t n) { os.write(p, std::streamsize(n)); });
        written += bufferBytes;
        clock.mark("buffers written");
    };
    for (const auto& grid : floatGrids) {
        if (auto f = openvdb::GridBase::constGrid<FloatGrid>(grid)) writeOne(f);
        else writeOne(openvdb::GridBase::constGrid<openvdb::Vec3SGrid>(grid));
    }
    if (!text.empty()) os.write(text.data(), std::streamsize(text.size()));  // no grids: the header only
}

} // namespace cloudbake::bake
