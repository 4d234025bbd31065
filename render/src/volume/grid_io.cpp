// grid_io.cpp — the fog volume to render: choose the grid of a file (cloudbake::vdb reads
// it), check its transform and box, join the tiles of one bake (see grid_io.h).
#include "cloudbake/render/grid_io.h"

#include "volume/fog_tree.h"

#include "cloudbake/error.h"
#include "cloudbake/strings.h"
#include "cloudbake/vdb/reader.h"

#include <cmath>
#include <cstdio>
#include <memory>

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

namespace {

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

std::string coordTriple(const int32_t c[3])
{
    return "(" + std::to_string(c[0]) + "," + std::to_string(c[1]) + "," + std::to_string(c[2]) + ")";
}

} // namespace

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

FogGrid loadFogGrid(const std::string& path, const std::string& gridName) { return loadFogGrid(vdb::GridFile(path), gridName); }

FogGrid loadFogGrid(const vdb::GridFile& file, const std::string& gridName) { return loadFogGrid(file, gridName, nullptr); }

FogGrid loadFogGrid(const vdb::GridFile& file, const std::string& gridName, const std::function<vdb::LeafSelect(const GridInfo&)>& selectFor)
{
    return loadFogGrid(file, gridName, selectFor, nullptr);
}

FogGrid loadFogGrid(const vdb::GridFile& file, const std::string& gridName, const std::function<vdb::LeafSelect(const GridInfo&)>& selectFor,
                    const std::function<bool(const GridInfo&, vdb::Refused&)>& skip)
{
    vdb::Refused refused = vdb::Refused::Stub;
    const size_t chosen = chooseGrid(file.info().path, file.grids(), file.uniqueNames(), gridName);
    auto data = std::make_shared<FogGridData>();
    const GridInfo& info = file.grids()[chosen];
    if (skip && skip(info, refused) && info.hasTransform) {
        // Nothing of it is needed: its description gives the transform, the tree stays empty.
        data->path = file.info().path;
        data->name = info.name;
        data->info = info;
        data->fileGrids = file.grids();
        data->indexToWorld = info.indexToWorld;
        data->tree.allocate(0, 0, 0);
    } else if (selectFor) {
        const vdb::LeafSelect select = selectFor(info);
        file.decode(chosen, *data, select ? &select : nullptr, refused);
    } else {
        file.decode(chosen, *data);
    }
    finishGrid(*data);
    return FogGrid(std::move(data));
}

} // namespace cloudbake::render

namespace cloudbake::render {

FogGrid loadFogGrids(const std::vector<std::string>& paths, const std::string& gridName)
{
    if (paths.size() == 1) return loadFogGrid(paths[0], gridName);
    std::vector<FogGrid> grids;
    for (const std::string& p : paths) grids.push_back(loadFogGrid(p, gridName));
    return joinFogGrids(std::move(grids), false);
}

FogGrid joinFogGrids(std::vector<FogGrid> grids, bool mergeLeaves)
{
    if (grids.size() == 1) return grids.front();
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
    data->path = first.path + " (and " + std::to_string(grids.size() - 1) + " more)";
    data->name = first.name;
    data->info = first.info;
    data->fileGrids = first.fileGrids;
    data->indexToWorld = first.indexToWorld;
    try {
        std::vector<const FogGridData*> parts;
        bool sole = true;
        for (const FogGrid& g : grids) parts.push_back(&g.data()), sole = sole && g.sole();
        // Grids held here alone give their leaves' memory back as they are copied, so that
        // joining tiles does not need the tiles' leaves twice.
        vdb::joinTrees(parts, *data, mergeLeaves, /*consume=*/sole);
    } catch (const std::bad_alloc&) {
        throwLimit("out of memory joining " + std::to_string(grids.size()) + " grids");
    }
    grids.clear();
    finishGrid(*data);
    return FogGrid(std::move(data));
}

} // namespace cloudbake::render
