// The levels of detail a view needs, decoded beside the grid (see lod_levels.h).
#include "volume/lod_levels.h"

#include "cloudbake/error.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <stdexcept>

namespace cloudbake::render {
namespace {

// At most as many as cloudbake writes (--lod 16) and LevelSampler holds.
constexpr int kMaxLevels = 16;
constexpr double kHuge = 1e300;

std::string levelName(const FogGrid& grid, int level) { return grid.name() + "_level_" + std::to_string(level); }

// The index-space boxes of a level (transform `indexToWorld`) that a view from `eye`
// samples: L(t) = log2(t·θ / v₀) + bias within (lo, hi) somewhere on the box. v₀: level 0's
// voxel, its smallest and largest axes bounding L from both sides.
using BoxSelect = std::function<bool(const double lo[3], const double hi[3])>;
BoxSelect viewBox(const Vec3& eye, double theta, double bias, double v0Min, double v0Max, const Affine& indexToWorld, double lo, double hi)
{
    return [=](const double a[3], const double b[3]) {
        BBox3 box;
        for (int c = 0; c < 8; ++c) box.expand(indexToWorld.apply(Vec3((c & 1) ? b[0] : a[0], (c & 2) ? b[1] : a[1], (c & 4) ? b[2] : a[2])));
        double tNear = 0.0, tFar = 0.0;
        box.distancesFrom(eye, tNear, tFar);
        const double lNear = tNear > 0 ? std::log2(tNear * theta / v0Max) + bias : -kHuge;
        const double lFar = tFar > 0 ? std::log2(tFar * theta / v0Min) + bias : -kHuge;
        return lNear < hi && lFar > lo;
    };
}

// A leaf at origin o: its box widened by two voxels (a trilinear sample reads one voxel
// beyond its cell; the other for rounding).
vdb::LeafSelect leafSelect(BoxSelect box)
{
    return [box = std::move(box)](const int32_t o[3]) {
        const double a[3] = {o[0] - 2.0, o[1] - 2.0, o[2] - 2.0}, b[3] = {o[0] + 10.0, o[1] + 10.0, o[2] + 10.0};
        return box(a, b);
    };
}

// A grid none of whose leaves the box select accepts: its claimed box of active voxels,
// out to its leaves' bounds and widened as a leaf's.
bool noLeafSelected(const BoxSelect& box, const GridInfo& g)
{
    if (!g.hasBox || g.boxMin[0] > g.boxMax[0] || g.boxMin[1] > g.boxMax[1] || g.boxMin[2] > g.boxMax[2]) return false;
    double a[3], b[3];
    for (int k = 0; k < 3; ++k) a[k] = double(vdb::LeafLevel::originOf(g.boxMin[k])) - 2.0, b[k] = double(vdb::LeafLevel::originOf(g.boxMax[k])) + 10.0;
    return !box(a, b);
}

// The grid of a joined level, held here alone, to amend.
FogGridData& held(FogGrid& g)
{
    if (!g.sole()) throw std::logic_error("lod_levels: a level shared before it is complete");
    return const_cast<FogGridData&>(g.data());
}

} // namespace

int levelsInFile(const FogGrid& grid) { return levelsInFile(grid.fileGrids(), grid.name()); }

int levelsInFile(const std::vector<GridInfo>& grids, const std::string& name)
{
    auto has = [&](int l) {
        for (const GridInfo& g : grids)
            if (g.name == name + "_level_" + std::to_string(l) && g.floatValues) return true;
        return false;
    };
    int n = 1;
    while (n < kMaxLevels && has(n)) ++n;
    return n;
}

double pixelAngle(const Camera& camera) { return camera.fovDeg() * M_PI / 180.0 / double(camera.height()); }

int coarsestLevelNeeded(const FogGrid& grid, const Camera& camera, double bias)
{
    const int inFile = levelsInFile(grid);
    if (inFile < 2 || grid.empty()) return 0;
    const BBox3 b = grid.worldBBox();
    double far = 0.0;
    for (int c = 0; c < 8; ++c) {
        const Vec3 corner((c & 1) ? b.max.x : b.min.x, (c & 2) ? b.max.y : b.min.y, (c & 4) ? b.max.z : b.min.z);
        far = std::max(far, length(corner - camera.position()));
    }
    const Vec3 vs = grid.voxelSize();
    const double voxel = std::min(vs.x, std::min(vs.y, vs.z));
    const double level = std::log2(far * pixelAngle(camera) / voxel) + bias;
    if (!(level > 0.0)) return 0;
    return int(std::min(double(inFile - 1), std::ceil(level)));
}

std::vector<FogGrid> loadLevels(const vdb::GridFile& file, const FogGrid& grid, int last)
{
    std::vector<FogGrid> levels{grid};
    for (int l = 1; l <= last; ++l) {
        FogGrid g = loadFogGrid(file, levelName(grid, l));
        // A level is the grid's voxels 2^l times as large on the same axes: its index axes
        // parallel to the grid's, so a world ray is straight in both.
        const Vec3 a = grid.voxelSize(), c = g.voxelSize();
        const double ratio = std::exp2(double(l));
        if (!(std::abs(c.x / a.x - ratio) < 1e-6 * ratio && std::abs(c.y / a.y - ratio) < 1e-6 * ratio &&
              std::abs(c.z / a.z - ratio) < 1e-6 * ratio))
            throwInput(file.info().path + ": grid '" + g.name() + "' has voxels of " + std::to_string(c.x) + ", expected " +
                       std::to_string(ratio) + " times '" + grid.name() + "''s " + std::to_string(a.x) +
                       " (a level of detail; render '" + grid.name() + "' alone with --no-lod)");
        levels.push_back(std::move(g));
    }
    return levels;
}

ViewGrids loadForView(const vdb::GridFile* file, const std::vector<std::string>& paths, const std::string& gridName, const Camera& camera,
                      double bias, int fullLevel, bool dropFiner)
{
    const double theta = pixelAngle(camera);
    const size_t sources = file ? 1 : paths.size();
    std::vector<std::vector<FogGrid>> perLevel;  // [level][source]
    int count = 0, skip = 0;
    uint64_t claimed = 0;  // level 0's active voxels as the files give them
    bool allClaimed = true;
    for (size_t s = 0; s < sources; ++s) {
        // One tile's file at a time: its bytes go once its grids are decoded.
        std::unique_ptr<vdb::GridFile> opened;
        if (!file) opened = std::make_unique<vdb::GridFile>(paths[s]);
        const vdb::GridFile& f = file ? *file : *opened;
        double v0Min = 0, v0Max = 0;
        int n = 0, full = -1, coarse = 0;
        // A grid is skipped whole by its claimed box only in cloudbake's own files, whose box
        // is the bake's: a foreign file's may be stale, and a skipped grid is not checked.
        bool ownBoxes = false;
        // Level 0's voxel, the file's level count, the level decoded everywhere and the one
        // that gives the cloud boxes and the empty-space skipping, from the chosen grid's
        // description.
        auto learn = [&](const GridInfo& g) {
            n = levelsInFile(f.grids(), g.name);
            if (g.hasTransform) {
                const Affine& m = g.indexToWorld;
                const double x = length(m.row(0)), y = length(m.row(1)), z = length(m.row(2));
                v0Min = std::min(x, std::min(y, z)), v0Max = std::max(x, std::max(y, z));
            }
            full = fullLevel < 0 ? -1 : std::min(fullLevel, n - 1);
            // The skip level's leaves give the cloud boxes (light.h), which only the
            // instances' boxes of cloudbake's .vdb files keep apart: a coarse level's blobs
            // join neighbouring clouds. A file without them (foreign, or NanoVDB, whose
            // levels are read whole) keeps its finer levels whole and its boxes from level 0.
            coarse = dropFiner && n > 1 && v0Min > 0 && !g.instanceBoxes.empty() ? std::max(full, 0) : 0;
            if (g.hasVoxelCount) claimed += g.voxelCount;
            else allClaimed = false;
        };
        auto boxFor = [&](int level, const GridInfo& g) -> BoxSelect {
            if (level == full || !g.hasTransform || !(v0Min > 0) || n < 2) return nullptr;
            const double lo = level == 0 ? -kHuge : double(level) - 1.0, hi = level == n - 1 ? kHuge : double(level) + 1.0;
            return viewBox(camera.position(), theta, bias, v0Min, v0Max, g.indexToWorld, lo, hi);
        };
        auto selectFor = [&](int level) {
            return [&, level](const GridInfo& g) -> vdb::LeafSelect {
                BoxSelect box = boxFor(level, g);
                return box ? leafSelect(std::move(box)) : nullptr;
            };
        };
        // Levels finer than `coarse` are left out where the view does not sample them, a
        // tile's grid whole when its box lies there (none of its bytes read).
        auto skipFor = [&](int level) {
            return [&, level](const GridInfo& g, vdb::Refused& refused) {
                if (level == 0) learn(g), ownBoxes = !g.cloudbakeVersion.empty();
                if (level >= coarse) return false;
                refused = vdb::Refused::Drop;
                const BoxSelect box = boxFor(level, g);
                return ownBoxes && box && noLeafSelected(box, g);
            };
        };
        auto load = [&](int level, const std::string& name) {
            return loadFogGrid(f, name, selectFor(level), skipFor(level));
        };
        FogGrid g0 = load(0, gridName);
        if (s == 0) count = n, skip = coarse;
        else if (n != count)
            throwInput(f.info().path + ": holds " + std::to_string(n) + " levels of detail, " + paths[0] + " " + std::to_string(count) +
                       "; the tiles of one bake share their --lod");
        perLevel.resize(size_t(count));
        for (int l = 1; l < count; ++l) {
            FogGrid g = load(l, levelName(g0, l));
            const Vec3 a = g0.voxelSize(), c = g.voxelSize();
            const double ratio = std::exp2(double(l));
            if (!(std::abs(c.x / a.x - ratio) < 1e-6 * ratio && std::abs(c.y / a.y - ratio) < 1e-6 * ratio &&
                  std::abs(c.z / a.z - ratio) < 1e-6 * ratio))
                throwInput(f.info().path + ": grid '" + g.name() + "' has voxels of " + std::to_string(c.x) + ", expected " +
                           std::to_string(ratio) + " times '" + g0.name() + "''s " + std::to_string(a.x) +
                           " (a level of detail; render '" + g0.name() + "' alone with --no-lod)");
            perLevel[size_t(l)].push_back(std::move(g));
        }
        perLevel[0].push_back(std::move(g0));
    }
    ViewGrids out;
    for (int l = 0; l < count; ++l) {
        for (const FogGrid& g : perLevel[size_t(l)]) {
            out.leaves += g.data().leavesInFile;
            out.leavesDecoded += g.data().leavesDecoded;
            out.bytesDecoded += g.data().bytesDecoded;
            if (l == 0) out.level0Leaves += g.data().leavesInFile, out.level0Decoded += g.data().leavesDecoded;
            if (l == 0) out.level0Kept += g.data().tree.leafCount, out.level0Read += g.data().leavesInFile > 0 || g.data().tree.leafCount > 0;
        }
        out.levels.push_back(joinFogGrids(std::move(perLevel[size_t(l)]), /*mergeLeaves=*/l > 0));
    }
    out.sources = sources;
    if (skip > 0) {
        // Level 0 holds only what the view samples of it: its support and count are the
        // whole grid's, from the level that holds it all, and that level's cloud boxes are
        // the grid's instances (light.h).
        FogGridData& d0 = held(out.levels[0]);
        const FogGridData& ds = out.levels[size_t(skip)].data();
        d0.worldBBox = ds.worldBBox;
        d0.activeVoxels = allClaimed ? claimed : std::max(d0.activeVoxels, ds.activeVoxels);
        const int32_t k = int32_t(1) << skip;
        for (int a = 0; a < 3; ++a) d0.indexMin[a] = ds.indexMin[a] * k, d0.indexMax[a] = ds.indexMax[a] * k + k - 1;
        std::string boxes;
        for (const GridInfo& g : d0.fileGrids)
            if (g.name == d0.name) boxes = g.instanceBoxes;
        FogGridData& dsm = held(out.levels[size_t(skip)]);
        for (GridInfo& g : dsm.fileGrids)
            if (g.name == dsm.name && g.instanceBoxes.empty()) g.instanceBoxes = boxes;
    }
    out.grid = out.levels.front();
    out.lightLevel = fullLevel < 0 ? -1 : std::min(fullLevel, count - 1);
    if (out.lightLevel >= 0) out.light = out.levels[size_t(out.lightLevel)];
    // As loadLevels: up to the coarsest level the view asks for (the same sampler, bands and
    // boxes as a full read); none when it asks for level 0 alone (then level 0 is whole: its
    // footprint level below 1 everywhere). At least up to the level whose leaves skip the
    // empty space for the finer ones.
    const int last = coarsestLevelNeeded(out.grid, camera, bias);
    out.skipLevel = last > 0 ? skip : 0;
    if (out.skipLevel > 0) out.skip = out.levels[size_t(skip)];
    out.levels.resize(last > 0 ? size_t(std::max(last, skip)) + 1 : 0);
    return out;
}

std::string levelsText(uint32_t used)
{
    if (!used) return "";
    int lo = 0, hi = 31;
    while (!((used >> lo) & 1u)) ++lo;
    while (!((used >> hi) & 1u)) --hi;
    return lo == hi ? "level " + std::to_string(lo) : "levels " + std::to_string(lo) + "-" + std::to_string(hi);
}

} // namespace cloudbake::render
