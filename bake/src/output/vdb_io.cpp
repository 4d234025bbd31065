// Writing baked grids: .vdb with deterministic bytes (cloudbake's writer, vdb_writer.h), .nvdb
// through NanoVDB (see vdb_io.h).
#include "cloudbake/bake/vdb_io.h"
#include "output/vdb_writer.h"
#include "output/vdb_file.h"
#include "output/lod.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"

#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>

#include <nanovdb/util/GridChecksum.h>
#include <nanovdb/util/IO.h>
#include <nanovdb/util/OpenToNanoVDB.h>

#include <cstdio>
#include <cstring>
#include <sstream>
#include <streambuf>

namespace cloudbake::bake {
namespace {

using vdbfile::HashingFileBuf;
using vdbfile::makeUuidDeterministic;

openvdb::FloatGrid::Ptr gridOf(const BakedGrid& g)
{
    return std::static_pointer_cast<openvdb::FloatGrid>(g.grid);
}

// The grid with cloudbake's metadata and the half flag: a shallow copy shares the tree.
openvdb::FloatGrid::Ptr gridWithMetadata(const BakedGrid& g, const GridMetadata& meta, bool half)
{
    openvdb::FloatGrid::Ptr grid = gridOf(g)->copy();
    for (const vdbfile::CloudbakeMetadata& e : vdbfile::cloudbakeMetadata(meta)) {
        if (const auto* v = std::get_if<std::string>(&e.value)) grid->insertMeta(e.name, openvdb::StringMetadata(*v));
        else if (const auto* i = std::get_if<int64_t>(&e.value)) grid->insertMeta(e.name, openvdb::Int64Metadata(*i));
        else grid->insertMeta(e.name, openvdb::DoubleMetadata(std::get<double>(e.value)));
    }
    grid->setSaveFloatAsHalf(half);
    return grid;
}

// The grids of one file in order: density, its levels, velocity, its levels (vdb_io.h).
// `density` is the density grid with its metadata; the levels carry cloudbake_lod_level.
openvdb::GridPtrVec gridsToWrite(const BakedGrid& g, const GridMetadata& meta, const openvdb::FloatGrid::Ptr& density)
{
    openvdb::GridPtrVec grids{density};
    const std::vector<openvdb::FloatGrid::Ptr> levels = densityLevels(*gridOf(g), meta.lodLevels);
    for (size_t l = 0; l < levels.size(); ++l) {
        levels[l]->insertMeta("cloudbake_lod_level", openvdb::Int64Metadata(int64_t(l) + 1));
        grids.push_back(levels[l]);
    }
    if (g.velocity) {
        const auto& velocity = std::static_pointer_cast<openvdb::Vec3SGrid>(g.velocity);
        grids.push_back(velocity->copy());
        for (const auto& v : velocityLevels(*velocity, *gridOf(g), levels)) {
            v->insertMeta("cloudbake_lod_level", openvdb::Int64Metadata(int64_t(grids.size() - 1 - levels.size())));
            grids.push_back(v);
        }
    }
    return grids;
}

uint32_t vdbCompression()
{
    uint32_t compression = openvdb::io::COMPRESS_ACTIVE_MASK;
    if (openvdb::io::Archive::hasBloscCompression()) compression |= openvdb::io::COMPRESS_BLOSC;
    else compression |= openvdb::io::COMPRESS_ZIP;
    return compression;
}

// The .vdb stream of the grid with cloudbake's metadata, Blosc (else zip) compressed, in
// io::Stream's layout (no grid offsets) with the UUID left to the caller: cloudbake's writer
// (vdb_writer.h), or, as the reference the writer is tested against, OpenVDB's io::Stream.
void writeVdbStream(const BakedGrid& g, const GridMetadata& meta, bool half, std::ostream& os, bool openvdbWriter)
{
    const openvdb::FloatGrid::Ptr grid = gridWithMetadata(g, meta, half);
    // The velocity (animated bakes) after the density, stored as the density is (half or not).
    openvdb::GridPtrVec grids = gridsToWrite(g, meta, grid);
    for (auto& level : grids) level->setSaveFloatAsHalf(half);
    if (openvdbWriter) {
        openvdb::io::Stream stream(os);
        stream.setCompression(vdbCompression());
        stream.write(grids);
    } else {
        VdbArchiveOptions options;
        options.compression = vdbCompression();
        // Levels: io::File's layout (grid offsets), so a reader can skip to one level.
        options.seekable = meta.lodLevels > 1;
        writeVdbArchive(os, openvdb::GridCPtrVec(grids.begin(), grids.end()), openvdb::MetaMap(), options);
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

// The grids as one NanoVDB segment (density first).
std::string nanoBytes(const std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>>& handles)
{
    // nanovdb::io::writeGrids seeks past its header before writing it; a string stream cannot
    // seek past its end, so reserve the header's bytes first and start at 0.
    nanovdb::io::Segment segment(nanovdb::io::Codec::NONE);
    for (const auto& h : handles) segment.add(h);
    std::stringstream os(std::ios_base::in | std::ios_base::out | std::ios_base::binary);
    os << std::string(size_t(segment.memUsage()), '\0');
    os.seekp(0);
    nanovdb::io::writeGrids(os, handles, nanovdb::io::Codec::NONE);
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

std::string serializeNanoVdb(const BakedGrid& g, const GridMetadata& meta, bool half)
{
    std::vector<nanovdb::GridHandle<nanovdb::HostBuffer>> handles;
    // The grids in the .vdb's order; each float grid (density and its levels) marked as cloudbake's.
    for (const openvdb::GridBase::Ptr& base : gridsToWrite(g, meta, gridOf(g))) {
        if (const auto grid = openvdb::GridBase::grid<openvdb::FloatGrid>(base)) {
            if (half)
                handles.push_back(withCloudbakeMarker<nanovdb::Fp16>(nanovdb::openToNanoVDB<nanovdb::HostBuffer, openvdb::FloatTree, nanovdb::Fp16>(*grid)));
            else
                handles.push_back(withCloudbakeMarker<float>(nanovdb::openToNanoVDB<nanovdb::HostBuffer, openvdb::FloatTree, float>(*grid)));
        } else {
            // The velocity: a Vec3f grid (NanoVDB has no half vectors), its name and class carried over.
            handles.push_back(nanovdb::openToNanoVDB<nanovdb::HostBuffer, openvdb::Vec3STree, nanovdb::Vec3f>(
                *openvdb::GridBase::grid<openvdb::Vec3SGrid>(base)));
        }
    }
    return nanoBytes(handles);
}

} // namespace

std::string serializeGrid(const BakedGrid& g, const GridMetadata& meta, OutputFormat format, bool half)
{
    openvdb::initialize();
    try {
        return format == OutputFormat::Vdb ? serializeVdb(g, meta, half, false) : serializeNanoVdb(g, meta, half);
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
        writeVdbStream(g, meta, half, os, false);
        size = buf.finish();
    } catch (const openvdb::Exception& e) {
        throw std::runtime_error(std::string("openvdb: ") + e.what());
    }
    vdbfile::commitHashed(out, buf, size, path);
    return size_t(size);
}

} // namespace cloudbake::bake
