// Tiles back into one grid with OpenVDB's tools/Merge.h (see merge.h).
#include "tiles/merge.h"

#include "cloudbake/error.h"
#include "cloudbake/strings.h"
#include "cloudbake/system.h"

#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>
#include <openvdb/tools/Merge.h>
#include <openvdb/tree/NodeManager.h>

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <map>

namespace cloudbake::bake {
namespace {

// One tile file's metadata: what the checks compare, and the whole bake's metadata.
struct TileFile {
    std::string path;
    int64_t index = 0, count = 0;
    std::string hash, version, layout;
    GridMetadata meta;
    dev_t dev = 0;
    ino_t ino = 0;
    double memBytes = 0;  // the tree in memory, as the writer recorded it (file_mem_bytes)
};

template <typename MetaT, typename T>
bool getMeta(const openvdb::GridBase& g, const char* key, T& out)
{
    const auto m = g.getMetadata<MetaT>(key);
    if (!m) return false;
    out = m->value();
    return true;
}

std::vector<std::array<double, 6>> parseBoxes(const std::string& text)
{
    std::vector<std::array<double, 6>> boxes;
    const char* p = text.c_str();
    while (*p) {
        std::array<double, 6> b{};
        for (size_t k = 0; k < 6; ++k) {
            char* end = nullptr;
            b[k] = std::strtod(p, &end);
            if (end == p) return boxes;
            p = end;
            while (*p == ' ') ++p;
        }
        boxes.push_back(b);
        if (*p == ';') ++p;
    }
    return boxes;
}

TileFile readTileMetadata(const std::string& path)
{
    TileFile t;
    t.path = path;
    struct stat st;
    if (::stat(path.c_str(), &st) != 0) throwInput(path + ": cannot open: " + std::strerror(errno));
    if (!S_ISREG(st.st_mode)) throwInput(path + ": is not a regular file, expected a tile (.vdb) written by cloudbake --tile");
    t.dev = st.st_dev, t.ino = st.st_ino;
    openvdb::GridBase::Ptr g;
    try {
        openvdb::io::File file(path);
        file.open(/*delayLoad=*/false);
        if (!file.hasGrid("density")) throwInput(path + ": has no grid named 'density'; expected a tile written by cloudbake --tile");
        g = file.readGridMetadata("density");
        file.close();
    } catch (const openvdb::Exception& e) {
        throwInput(path + ": not a readable VDB file: " + e.what());
    }
    const std::string notTile = path + ": not a tile of a cloudbake bake (no %s metadata); expected files written by cloudbake SCENE --tile I/N";
    auto need = [&](bool ok, const char* key) {
        if (!ok) {
            std::string m = notTile;
            m.replace(m.find("%s"), 2, key);
            throwInput(m);
        }
    };
    need(getMeta<openvdb::StringMetadata>(*g, "cloudbake_version", t.version), "cloudbake_version");
    need(getMeta<openvdb::Int64Metadata>(*g, "cloudbake_tile_index", t.index), "cloudbake_tile_index");
    need(getMeta<openvdb::Int64Metadata>(*g, "cloudbake_tile_count", t.count), "cloudbake_tile_count");
    need(getMeta<openvdb::StringMetadata>(*g, "cloudbake_scene_hash", t.hash), "cloudbake_scene_hash");
    need(getMeta<openvdb::StringMetadata>(*g, "cloudbake_tile_layout", t.layout), "cloudbake_tile_layout");
    GridMetadata& m = t.meta;
    need(getMeta<openvdb::StringMetadata>(*g, "cloudbake_name", m.name), "cloudbake_name");
    need(getMeta<openvdb::StringMetadata>(*g, "cloudbake_source", m.source), "cloudbake_source");
    need(getMeta<openvdb::StringMetadata>(*g, "cloudbake_source_kind", m.sourceKind), "cloudbake_source_kind");
    need(getMeta<openvdb::Int64Metadata>(*g, "cloudbake_seed", m.seed), "cloudbake_seed");
    need(getMeta<openvdb::Int64Metadata>(*g, "cloudbake_noise_seed", m.noiseSeed), "cloudbake_noise_seed");
    need(getMeta<openvdb::DoubleMetadata>(*g, "cloudbake_voxel_size", m.voxelSize), "cloudbake_voxel_size");
    std::string boxes;
    if (getMeta<openvdb::StringMetadata>(*g, "cloudbake_instance_boxes", boxes)) m.instanceBoxes = parseBoxes(boxes);
    int64_t lod = 1;
    if (getMeta<openvdb::Int64Metadata>(*g, "cloudbake_lod_levels", lod)) m.lodLevels = int(lod);
    int64_t mem = 0;
    if (getMeta<openvdb::Int64Metadata>(*g, "file_mem_bytes", mem)) t.memBytes = double(mem);
    if (t.count < 1 || t.index < 1 || t.index > t.count)
        throwInput(path + ": claims to be tile " + std::to_string(t.index) + " of " + std::to_string(t.count) +
                   ", expected 1 <= index <= count");
    return t;
}

std::string tileName(const TileFile& t) { return t.path + " (tile " + std::to_string(t.index) + "/" + std::to_string(t.count) + ")"; }

// Why two tiles' hashes differ, in the user's words.
std::string differenceOf(const TileFile& a, const TileFile& b)
{
    if (a.meta.source != b.meta.source) return "another scene (the scene text differs)";
    if (a.meta.seed != b.meta.seed) return "another seed (" + std::to_string(b.meta.seed) + ", not " + std::to_string(a.meta.seed) + ")";
    if (a.meta.voxelSize != b.meta.voxelSize) return "another voxel size";
    return "the same scene with other templates, or --half";
}

// Check the set: one bake, one count, each index once, none missing.
void checkSet(const std::vector<TileFile>& tiles)
{
    const TileFile& first = tiles.front();
    for (const TileFile& t : tiles) {
        if (t.version != CLOUDBAKE_VERSION)
            throwUsage(t.path + ": a tile baked by cloudbake " + t.version + "; this is cloudbake " + CLOUDBAKE_VERSION +
                       ", whose merge would not give the bytes that version bakes; merge with the cloudbake that baked the tiles");
        if (t.hash != first.hash)
            throwUsage("refusing to merge tiles of different bakes: " + tileName(t) + " is not of the bake of " + tileName(first) +
                       ": " + differenceOf(first, t) + " (cloudbake_scene_hash " + t.hash + ", not " + first.hash + ")");
        if (t.count != first.count || t.layout != first.layout)
            throwUsage("refusing to merge tiles of different layouts: " + tileName(t) + " and " + tileName(first));
        // The merge makes the levels again from the merged grid (a level voxel may span two
        // tiles), so every tile must have been baked with the same --lod.
        if (t.meta.lodLevels != first.meta.lodLevels)
            throwUsage("refusing to merge tiles baked with different --lod: " + tileName(t) + " has " +
                       std::to_string(t.meta.lodLevels) + " levels, " + tileName(first) + " " + std::to_string(first.meta.lodLevels));
    }
    std::map<int64_t, const TileFile*> byIndex;
    for (const TileFile& t : tiles) {
        auto [it, fresh] = byIndex.emplace(t.index, &t);
        if (!fresh) {
            if (it->second->dev == t.dev && it->second->ino == t.ino)
                throwUsage(t.path + ": given twice (as " + it->second->path + " too)");
            throwUsage("refusing to merge: " + it->second->path + " and " + t.path + " are both tile " + std::to_string(t.index) +
                       "/" + std::to_string(t.count));
        }
    }
    std::vector<int64_t> missing;
    for (int64_t i = 1; i <= first.count; ++i)
        if (!byIndex.count(i)) missing.push_back(i);
    if (!missing.empty()) {
        std::string list, ids;
        for (size_t k = 0; k < missing.size(); ++k) {
            if (k < 20) list += (k ? ", " : "") + std::to_string(missing[k]) + "/" + std::to_string(first.count);
            ids += (k ? "," : "") + std::to_string(missing[k]);
        }
        if (missing.size() > 20) list += ", ... (" + std::to_string(missing.size()) + " in all)";
        throwUsage("refusing to merge an incomplete set: " + std::to_string(tiles.size()) + " of " + std::to_string(first.count) +
                   " tiles given, missing tile" + (missing.size() == 1 ? " " : "s ") + list +
                   "; bake them (cloudbake SCENE --tile I/" + std::to_string(first.count) +
                   " -o FILE, or sbatch --array=" + ids + " with the script cloudbake plan wrote) and merge again");
    }
}

} // namespace

MergedTiles mergeTiles(const std::vector<std::string>& paths)
{
    if (paths.empty()) throwUsage("merge: no tiles given; expected the tile files of one bake (cloudbake merge TILE... -o OUT.vdb)");
    openvdb::initialize();
    // The whole set is checked before any tree is read.
    std::vector<TileFile> tiles;
    for (const std::string& p : paths) tiles.push_back(readTileMetadata(p));
    checkSet(tiles);
    // The merged tree is the tiles' trees together: refuse before reading one that cannot fit.
    double memBytes = 0;
    for (const TileFile& t : tiles) memBytes += t.memBytes;
    const double budget = double(physicalMemoryBytes());
    if (budget > 0 && memBytes > 0.5 * budget)
        throwLimit("refusing to merge: the " + std::to_string(tiles.size()) + " tiles hold " + formatBytes(memBytes) +
                   " in memory, more than half of this machine's " + formatBytes(budget) +
                   "; merge on a larger machine, or render the tiles without merging them (cloudrender TILE... -o OUT.png)");
    std::sort(tiles.begin(), tiles.end(), [](const TileFile& a, const TileFile& b) { return a.index < b.index; });

    MergedTiles out;
    out.meta = tiles.front().meta;
    out.tileCount = int(tiles.size());
    std::vector<openvdb::FloatGrid::Ptr> grids;
    try {
        for (const TileFile& t : tiles) {
            openvdb::io::File file(t.path);
            file.open(false);
            auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("density"));
            file.close();
            if (!g) throwInput(t.path + ": grid 'density' is not a float grid");
            if (&t == &tiles.front()) out.half = g->saveFloatAsHalf();
            grids.push_back(g);
        }
        // The grid the single bake builds (baker.cpp), its tree the tiles' trees merged.
        auto grid = openvdb::FloatGrid::create(0.0f);
        grid->setName("density");
        grid->setGridClass(openvdb::GRID_FOG_VOLUME);
        grid->setTransform(openvdb::math::Transform::createLinearTransform(out.meta.voxelSize));
        std::vector<openvdb::FloatTree*> trees;
        for (auto& g : grids) trees.push_back(&g->tree());
        openvdb::tools::SumMergeOp<openvdb::FloatTree> op(trees, openvdb::Steal());
        openvdb::tree::DynamicNodeManager<openvdb::FloatTree> manager(grid->tree());
        manager.foreachTopDown(op);
        grids.clear();

        openvdb::FloatTree& tree = grid->tree();
        out.grid.activeVoxels = tree.activeVoxelCount();
        out.grid.leafCount = tree.leafCount();
        openvdb::CoordBBox box;
        if (tree.evalActiveVoxelBoundingBox(box))
            for (int k = 0; k < 3; ++k) {
                out.grid.activeMin[size_t(k)] = box.min()[k];
                out.grid.activeMax[size_t(k)] = box.max()[k];
            }
        out.grid.voxelSize = out.meta.voxelSize;
        out.grid.inCoreBytes = uint64_t(tree.memUsage());
        out.grid.grid = grid;
    } catch (const openvdb::Exception& e) {
        throwInput(std::string("merge: cannot read the tiles: ") + e.what());
    }
    return out;
}

} // namespace cloudbake::bake
