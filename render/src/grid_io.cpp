// grid_io.cpp — open a VDB, choose the fog grid, decode it into a FogTree (see grid_io.h).
//
// cloudrender reads VDB files itself instead of linking libopenvdb: loading that library
// costs ~60 ms of dynamic linking per process, as much as a whole 540×360 render. The
// reader follows OpenVDB 10's io code (Archive, GridDescriptor, MetaMap, Transform/Maps,
// RootNode/InternalNode/LeafNode read{Topology,Buffers}, io::readCompressedValues) for
// file format versions 222–224 (OpenVDB 3 and later), and bounds every length, count and
// offset by the bytes that are really in the file before it trusts it. Its layers, by
// concern, live in vdb/ beside this file:
//  - byte_cursor: bounds-checked reading; format: the format's byte counts and codes;
//  - archive: header, grid descriptors, metadata (class, half-float flag, box claims);
//  - transform: a grid's maps as an affine index → world map;
//  - topology: the chosen grid's tree, counted (the memory check comes before any
//    allocation), then planned (internal nodes decoded, leaf chunks located), then its
//    leaves decoded in parallel;
//  - values: leaf and internal-node value decompression.
// This file holds the public API: reading the file, choosing the grid, the checks on the
// decoded grid and the errors that name the file.
#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/fog_tree.h"

#include "vdb/archive.h"
#include "vdb/nanovdb.h"
#include "vdb/topology.h"

#include "cloudbake/error.h"
#include "cloudbake/strings.h"
#include "cloudbake/system.h"

#include <array>
#include <cerrno>
#include <map>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <memory>
#include <sys/stat.h>
#include <unistd.h>

namespace cloudbake::render {

// ---------------------------------------------------------------- FogGrid accessors

const std::string& FogGrid::name() const { return mData->name; }
const std::string& FogGrid::path() const { return mData->path; }
const GridInfo& FogGrid::info() const { return mData->info; }
const std::vector<GridInfo>& FogGrid::fileGrids() const { return mData->fileGrids; }
bool FogGrid::empty() const { return mData->activeVoxels == 0; }
uint64_t FogGrid::activeVoxelCount() const { return mData->activeVoxels; }
float FogGrid::maxValue() const { return mData->maxValue; }

BBox3 FogGrid::indexBBox() const
{
    BBox3 b;
    if (empty()) return b;
    b.min = {double(mData->indexMin[0]), double(mData->indexMin[1]), double(mData->indexMin[2])};
    b.max = {double(mData->indexMax[0]), double(mData->indexMax[1]), double(mData->indexMax[2])};
    return b;
}

Vec3 FogGrid::indexToWorld(const Vec3& p) const { return mData->indexToWorld.apply(p); }
Vec3 FogGrid::worldToIndex(const Vec3& p) const { return mData->worldToIndex.apply(p); }
BBox3 FogGrid::worldBBox() const { return mData->worldBBox; }

Vec3 FogGrid::voxelSize() const
{
    const Affine& m = mData->indexToWorld;
    return {length(m.row(0)), length(m.row(1)), length(m.row(2))};
}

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

using vdb::GridRecord;

struct Bytes {
    PageBuffer buf;
    size_t n = 0;
    const uint8_t* data() const { return static_cast<const uint8_t*>(buf.data()); }
    size_t size() const { return n; }
};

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

bool isFloatGrid(const GridInfo& g) { return g.floatValues; }
bool isLevelSet(const GridInfo& g) { return g.gridClass == "level set"; }

// The index of the grid to render among `infos` (uniqueNames: the VDB descriptors' unique
// names, which --grid also matches; empty for NanoVDB).
size_t chooseGrid(const std::string& path, const std::vector<GridInfo>& infos, const std::vector<std::string>& uniqueNames,
                  const std::string& gridName)
{
    const std::string list = "; the file has " + describeGrids(infos);
    auto usable = [](const GridInfo& g) { return isFloatGrid(g) && !isLevelSet(g); };
    auto refuseKind = [&](const GridInfo& g) {
        if (!isFloatGrid(g)) throwInput(path + ": grid '" + g.name + "' is a " + g.type + " grid, not a float fog volume" + list);
        throwInput(path + ": grid '" + g.name + "' is a level set, not a fog volume (convert it with vdb_tool -ls2fog)" + list);
    };
    if (!gridName.empty()) {
        for (size_t i = 0; i < uniqueNames.size(); ++i)
            if (uniqueNames[i] == gridName) return usable(infos[i]) ? i : (refuseKind(infos[i]), i);
        for (size_t i = 0; i < infos.size(); ++i)
            if (infos[i].name == gridName) return usable(infos[i]) ? i : (refuseKind(infos[i]), i);
        throwInput(path + ": no grid named '" + gridName + "' (--grid)" + list);
    }
    for (size_t i = 0; i < infos.size(); ++i)
        if (infos[i].name == "density" && usable(infos[i])) return i;
    for (size_t i = 0; i < infos.size(); ++i)
        if (usable(infos[i])) return i;
    if (infos.size() == 1) refuseKind(infos[0]);
    throwInput(path + ": no float fog-volume grid to render" + list);
}

std::string coordText(const int32_t c[3])
{
    return "[" + std::to_string(c[0]) + ", " + std::to_string(c[1]) + ", " + std::to_string(c[2]) + "]";
}

// The transform and box checks of a decoded grid, and its world box.
void finishGrid(FogGridData& d)
{
    const std::string& path = d.path;
    const Affine& m = d.indexToWorld;
    for (int r = 0; r < 4; ++r)
        for (int col = 0; col < 3; ++col)
            if (!std::isfinite(m.m[r][col])) throwInput(path + ": grid '" + d.name + "' has a non-finite transform");
    if (m.m[0][3] != 0 || m.m[1][3] != 0 || m.m[2][3] != 0 || m.m[3][3] != 1)
        throwInput(path + ": grid '" + d.name + "' has a projective transform; only affine transforms are supported");
    // Keep index <-> world well conditioned: voxel sizes in [1e-9, 1e9] world units, no
    // near-degenerate shear, translation within 1e12 (beyond, double precision cannot place
    // a voxel; real grids are nowhere near these bounds).
    double axisProduct = 1.0;
    for (int r = 0; r < 3; ++r) {
        const double len = length(m.row(r));
        if (!(len >= 1e-9 && len <= 1e9))
            throwInput(path + ": grid '" + d.name + "' has a voxel size of " + std::to_string(len) + " along index axis " +
                       std::to_string(r) + ", expected 1e-9 to 1e9 world units");
        axisProduct *= len;
        if (!(std::abs(m.m[3][r]) <= 1e12)) throwInput(path + ": grid '" + d.name + "' has a translation beyond 1e12 world units");
    }
    if (!(std::abs(m.det3()) > 1e-6 * axisProduct))
        throwInput(path + ": grid '" + d.name + "' has a singular or nearly singular transform (index axes almost parallel)");
    d.worldToIndex = m.inverse();
    markZeroStencils(d.tree);
    if (d.activeVoxels == 0) return;
    for (int i = 0; i < 3; ++i) {
        const int64_t lo = d.indexMin[i], hi = d.indexMax[i];
        if (hi - lo + 1 > kMaxIndexExtent || std::abs(lo) > kMaxIndexCoord || std::abs(hi) > kMaxIndexCoord)
            throwInput(path + ": grid '" + d.name + "' has an active bounding box of " + std::to_string(int64_t(d.indexMax[0]) - d.indexMin[0] + 1) +
                       "x" + std::to_string(int64_t(d.indexMax[1]) - d.indexMin[1] + 1) + "x" +
                       std::to_string(int64_t(d.indexMax[2]) - d.indexMin[2] + 1) + " voxels from " + coordText(d.indexMin) + " to " +
                       coordText(d.indexMax) + ", more than " + std::to_string(kMaxIndexExtent) + " voxels per side");
    }
    for (int c = 0; c < 8; ++c) {
        const Vec3 corner((c & 1) ? d.indexMax[0] + 1.0 : d.indexMin[0] - 1.0, (c & 2) ? d.indexMax[1] + 1.0 : d.indexMin[1] - 1.0,
                          (c & 4) ? d.indexMax[2] + 1.0 : d.indexMin[2] - 1.0);
        d.worldBBox.expand(m.apply(corner));
    }
}

vdb::Archive readArchive(const std::string& path, const uint8_t* data, size_t size)
{
    try {
        return vdb::readArchive(data, size);
    } catch (const vdb::FormatError& e) {
        throwInput(path + ": not a valid VDB file: " + e.message);
    }
}

vdb::NanoArchive readNanoArchive(const std::string& path, const uint8_t* data, size_t size)
{
    try {
        return vdb::readNanoArchive(data, size);
    } catch (const vdb::FormatError& e) {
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

// Decode the chosen grid into `data` with `decode`, then check it: corrupt bytes are
// Error(Input) naming the grid (and listing the file's grids), memory Error(Limit).
template <typename Decode>
FogGrid decodeChosen(const std::string& path, const std::string& gridName, const std::string& list,
                     std::shared_ptr<FogGridData> data, Decode&& decode)
{
    try {
        decode(*data);
    } catch (const vdb::FormatError& e) {
        throwInput(path + ": grid '" + gridName + "' is corrupt: " + e.message + list);
    } catch (const std::bad_alloc&) {
        throwLimit(path + ": out of memory while reading grid '" + gridName + "'");
    }
    finishGrid(*data);
    return FogGrid(std::move(data));
}

FogGrid loadNanoGrid(const std::string& path, const Bytes& bytes, const std::string& gridName)
{
    const vdb::NanoArchive archive = readNanoArchive(path, bytes.data(), bytes.size());
    const std::vector<GridInfo> infos = infosOf(archive);
    const std::string list = "; the file has " + describeGrids(infos);
    const vdb::NanoGridRecord& chosen = archive.grids[chooseGrid(path, infos, {}, gridName)];
    const uint64_t mem = physicalMemoryBytes();
    const double need = vdb::nanoGridBytes(chosen);
    if (mem && need > double(mem) / 2)
        throwLimit(path + ": grid '" + chosen.info.name + "' needs about " + formatBytes(need) + " in memory, more than half of this machine's " +
                   formatBytes(double(mem)));
    auto data = std::make_shared<FogGridData>();
    data->path = path;
    data->name = chosen.info.name;
    data->info = chosen.info;
    data->fileGrids = infos;
    return decodeChosen(path, chosen.info.name, list, std::move(data),
                        [&](FogGridData& d) { vdb::decodeNanoGrid(bytes.data(), chosen, d); });
}

std::string coordTriple(const int32_t c[3])
{
    return "(" + std::to_string(c[0]) + "," + std::to_string(c[1]) + "," + std::to_string(c[2]) + ")";
}

} // namespace

FileInfo fileInfo(const std::string& path)
{
    const Bytes bytes = readAllBytes(path);
    FileInfo fi;
    fi.path = path;
    if (vdb::isNanoVdb(bytes.data(), bytes.size())) {
        const vdb::NanoArchive a = readNanoArchive(path, bytes.data(), bytes.size());
        fi.format = "NanoVDB " + a.version;
        fi.grids = infosOf(a);
    } else {
        const vdb::Archive a = readArchive(path, bytes.data(), bytes.size());
        fi.format = "OpenVDB file format " + std::to_string(a.fileVersion) + ", written by OpenVDB " + std::to_string(a.libraryMajor) +
                    "." + std::to_string(a.libraryMinor);
        fi.grids = infosOf(a);
    }
    return fi;
}

std::vector<GridInfo> listGrids(const std::string& path) { return fileInfo(path).grids; }

std::string formatFileInfo(const FileInfo& fi)
{
    std::string out = fi.path + ": " + fi.format + ", " + std::to_string(fi.grids.size()) + (fi.grids.size() == 1 ? " grid" : " grids") + "\n";
    for (const GridInfo& g : fi.grids) {
        std::string line = "  " + g.name + "  " + g.type + (g.half ? (g.nanovdb ? "" : " (stored as half)") : "") + "  " + g.gridClass;
        if (g.hasVoxelSize) {
            const Vec3& v = g.voxelSize;
            auto num = [](double x) {
                char buf[32];
                std::snprintf(buf, sizeof buf, "%.6g", x);
                return std::string(buf);
            };
            line += (v.x == v.y && v.y == v.z) ? "  voxel " + num(v.x) : "  voxel " + num(v.x) + "x" + num(v.y) + "x" + num(v.z);
        }
        if (g.hasBox) {
            line += "  " + coordTriple(g.boxMin) + "->" + coordTriple(g.boxMax) + "  " + std::to_string(int64_t(g.boxMax[0]) - g.boxMin[0] + 1) + "x" +
                    std::to_string(int64_t(g.boxMax[1]) - g.boxMin[1] + 1) + "x" + std::to_string(int64_t(g.boxMax[2]) - g.boxMin[2] + 1);
        } else {
            line += "  <empty or no box>";
        }
        if (g.hasVoxelCount) line += "  " + formatCount(double(g.voxelCount)) + " active voxels";
        if (!g.cloudbakeVersion.empty()) line += "  (cloudbake " + g.cloudbakeVersion + ")";
        out += line + "\n";
    }
    return out;
}

FogGrid loadFogGrid(const std::string& path, const std::string& gridName)
{
    const Bytes bytes = readAllBytes(path);
    if (vdb::isNanoVdb(bytes.data(), bytes.size())) return loadNanoGrid(path, bytes, gridName);
    const vdb::Archive archive = readArchive(path, bytes.data(), bytes.size());
    const std::vector<GridInfo> infos = infosOf(archive);
    const std::string list = "; the file has " + describeGrids(infos);
    std::vector<std::string> uniqueNames;
    for (const auto& g : archive.grids) uniqueNames.push_back(g.uniqueName);
    const GridRecord& chosen = archive.grids[chooseGrid(path, infos, uniqueNames, gridName)];
    if (!chosen.instanceParent.empty())
        throwInput(path + ": grid '" + chosen.info.name + "' is an instance of '" + vdb::baseName(chosen.instanceParent) +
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
    auto data = std::make_shared<FogGridData>();
    data->path = path;
    data->name = chosen.info.name;
    data->info = chosen.info;
    data->fileGrids = infos;
    return decodeChosen(path, chosen.info.name, list, std::move(data), [&](FogGridData& d) {
        GridRecord g = chosen;
        const vdb::TreeCounts counts = vdb::countTree(bytes.data(), bytes.size(), g, /*stream=*/false);  // checks every chunk
        const uint64_t mem = physicalMemoryBytes();
        const double need = vdb::treeBytes(counts);
        if (mem && need > double(mem) / 2)
            throwLimit(path + ": grid '" + chosen.info.name + "' needs about " + formatBytes(need) + " in memory (" +
                       formatCount(double(counts.leafNodes)) + " leaves), more than half of this machine's " + formatBytes(double(mem)));
        g = chosen;
        const vdb::TreePlan plan = vdb::planTree(bytes.data(), g, counts, d);
        vdb::decodeLeaves(bytes.data(), plan, d);
    });
}

} // namespace cloudbake::render

namespace cloudbake::render {
namespace {

// Joins decoded trees whose leaves are disjoint (the tiles of one bake) into one tree, in the
// reader's order: root entries by origin, then children by offset (tree order).
class TreeJoiner {
public:
    TreeJoiner(const std::vector<FogGrid>& grids, FogTree& out) : mTree(out), mGrids(grids) {}

    void join(FogGridData& out)
    {
        // Root entries of every grid, by origin.
        std::map<std::array<int32_t, 3>, std::vector<std::pair<size_t, const FogTree::RootEntry*>>> roots;
        for (size_t g = 0; g < mGrids.size(); ++g)
            for (const FogTree::RootEntry& e : tree(g).root) roots[{e.x, e.y, e.z}].push_back({g, &e});
        // Count, allocate, fill.
        size_t nUpper = 0, nLower = 0, nLeaf = 0;
        for (const auto& [key, entries] : roots) {
            std::vector<std::pair<size_t, const FogTree::Upper*>> ups;
            for (const auto& [g, e] : entries)
                if (e->upper >= 0) ups.push_back({g, &tree(g).uppers[size_t(e->upper)]});
            if (ups.empty()) continue;
            ++nUpper;
            for (uint32_t bit = 0; bit < UpperLevel::kCount; ++bit) {
                bool any = false;
                for (const auto& [g, up] : ups)
                    if (up->child[bit] >= 0) {
                        any = true;
                        const FogTree::Lower& low = tree(g).lowers[size_t(up->child[bit])];
                        for (uint32_t lb = 0; lb < LowerLevel::kCount; ++lb) nLeaf += low.child[lb] >= 0;
                    }
                nLower += any;
            }
        }
        FogTree& t = out.tree;
        t.background = tree(0).background;
        t.allocate(nUpper, nLower, nLeaf);
        std::vector<vdb::LeafChunk> chunks;
        chunks.reserve(nLeaf);
        for (const auto& [key, entries] : roots) {
            FogTree::RootEntry root;
            root.x = key[0], root.y = key[1], root.z = key[2];
            std::vector<std::pair<size_t, const FogTree::Upper*>> ups;
            const FogTree::RootEntry* tileEntry = nullptr;
            for (const auto& [g, e] : entries) {
                if (e->upper >= 0) ups.push_back({g, &tree(g).uppers[size_t(e->upper)]});
                else if (e->active || e->value != t.background) tileEntry = claim(tileEntry, e, g, key.data());
            }
            if (ups.empty()) {
                const FogTree::RootEntry& e = tileEntry ? *tileEntry : *entries.front().second;
                root.value = e.value, root.active = e.active;
                t.root.push_back(root);
                continue;
            }
            if (tileEntry) overlap(key.data(), "an active root tile and a node");
            root.upper = int32_t(t.upperCount);
            FogTree::Upper& up = t.uppers[t.upperCount++];
            const int32_t origin[3] = {key[0], key[1], key[2]};
            for (uint32_t bit = 0; bit < UpperLevel::kCount; ++bit) joinUpperSlot(up, bit, ups, origin, chunks);
            t.root.push_back(root);
        }
        t.leafCount = chunks.size();
        vdb::summarizeTree(chunks, out);
    }

private:
    const FogTree& tree(size_t g) const { return mGrids[g].data().tree; }

    [[noreturn]] void overlap(const int32_t at[3], const std::string& what, size_t a = 0, size_t b = 1) const
    {
        throwInput(mGrids[a].path() + " and " + mGrids[b].path() + " overlap at index [" + std::to_string(at[0]) + ", " +
                   std::to_string(at[1]) + ", " + std::to_string(at[2]) + "] (" + what +
                   "): only grids with disjoint leaves, such as the tiles of one bake, can be rendered together");
    }

    template <typename T>
    const T* claim(const T* held, const T* e, size_t g, const int32_t at[3])
    {
        if (held) overlap(at, "two active tiles", mHeldGrid, g);
        mHeldGrid = g;
        return e;
    }

    void joinUpperSlot(FogTree::Upper& up, uint32_t bit, const std::vector<std::pair<size_t, const FogTree::Upper*>>& ups,
                       const int32_t origin[3], std::vector<vdb::LeafChunk>& chunks)
    {
        FogTree& t = mOut();
        int32_t lo[3];
        UpperLevel::coordOf(origin, bit, lo);
        std::vector<std::pair<size_t, const FogTree::Lower*>> lows;
        float tile = t.background;
        bool active = false, haveTile = false;
        for (const auto& [g, u] : ups) {
            if (u->child[bit] >= 0) lows.push_back({g, &tree(g).lowers[size_t(u->child[bit])]});
            else if (FogTree::bit(u->tileActive, bit) || u->tile[bit] != t.background) {
                if (haveTile) overlap(lo, "two tiles", mHeldGrid, g);
                haveTile = true, mHeldGrid = g;
                tile = u->tile[bit], active = FogTree::bit(u->tileActive, bit);
            }
        }
        up.tile[bit] = tile;
        if (lows.empty()) {
            up.child[bit] = -1;
            if (active) up.tileActive[bit >> 6] |= uint64_t(1) << (bit & 63);
            return;
        }
        if (haveTile) overlap(lo, "a tile and a node", mHeldGrid, lows.front().first);
        up.tile[bit] = 0.f;  // a child's slot (as the reader leaves it)
        up.child[bit] = int32_t(t.lowerCount);
        FogTree::Lower& low = t.lowers[t.lowerCount++];
        uint64_t childMask[LowerLevel::kMaskWords] = {}, valueMask[LowerLevel::kMaskWords] = {};
        for (uint32_t lb = 0; lb < LowerLevel::kCount; ++lb) {
            int32_t l[3];
            LowerLevel::coordOf(lo, lb, l);
            const FogTree::Leaf* leaf = nullptr;
            size_t leafGrid = 0;
            float v = t.background;
            bool on = false, held = false;
            for (const auto& [g, src] : lows) {
                if (src->child[lb] >= 0) {
                    if (leaf) overlap(l, "two leaves", leafGrid, g);
                    leaf = &tree(g).leaves[size_t(src->child[lb])], leafGrid = g;
                } else if (FogTree::bit(src->tileActive, lb) || src->tile[lb] != t.background) {
                    if (held) overlap(l, "two tiles", mHeldGrid, g);
                    held = true, mHeldGrid = g;
                    v = src->tile[lb], on = FogTree::bit(src->tileActive, lb);
                }
            }
            if (leaf && held) overlap(l, "a tile and a leaf", mHeldGrid, leafGrid);
            if (leaf) {
                low.child[lb] = int32_t(chunks.size());
                low.tile[lb] = 0.f;
                t.leaves[chunks.size()] = *leaf;
                vdb::LeafChunk c;
                c.origin[0] = l[0], c.origin[1] = l[1], c.origin[2] = l[2];
                chunks.push_back(c);
                childMask[lb >> 6] |= uint64_t(1) << (lb & 63);
                valueMask[lb >> 6] |= uint64_t(1) << (lb & 63);
            } else {
                low.child[lb] = -1;
                low.tile[lb] = v;
                if (on) valueMask[lb >> 6] |= uint64_t(1) << (lb & 63);
            }
        }
        vdb::setLowerMasks(low, childMask, valueMask);
    }

    FogTree& mOut() { return mTree; }

    FogTree& mTree;
    const std::vector<FogGrid>& mGrids;
    size_t mHeldGrid = 0;
};

} // namespace

FogGrid loadFogGrids(const std::vector<std::string>& paths, const std::string& gridName)
{
    if (paths.size() == 1) return loadFogGrid(paths[0], gridName);
    std::vector<FogGrid> grids;
    for (const std::string& p : paths) grids.push_back(loadFogGrid(p, gridName));
    const FogGridData& first = grids.front().data();
    for (const FogGrid& g : grids) {
        const Affine &a = g.data().indexToWorld, &b = first.indexToWorld;
        bool same = true;
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) same = same && a.m[r][c] == b.m[r][c];
        if (!same)
            throwInput(g.path() + ": its grid's transform differs from " + grids.front().path() +
                       "'s; grids rendered together (the tiles of one bake) share one transform");
        if (g.data().tree.background != first.tree.background)
            throwInput(g.path() + ": its background differs from " + grids.front().path() + "'s");
    }
    auto data = std::make_shared<FogGridData>();
    data->path = first.path + " (and " + std::to_string(paths.size() - 1) + " more)";
    data->name = first.name;
    data->info = first.info;
    data->fileGrids = first.fileGrids;
    data->indexToWorld = first.indexToWorld;
    try {
        TreeJoiner(grids, data->tree).join(*data);
    } catch (const std::bad_alloc&) {
        throwLimit("out of memory joining " + std::to_string(paths.size()) + " grids");
    }
    grids.clear();
    finishGrid(*data);
    return FogGrid(std::move(data));
}

} // namespace cloudbake::render
