// The levels of detail a view needs, decoded beside the grid (see lod_levels.h).
#include "volume/lod_levels.h"

#include "cloudbake/error.h"

#include <algorithm>
#include <cmath>

namespace cloudbake::render {
namespace {

// At most as many as cloudbake writes (--lod 16) and LevelSampler holds.
constexpr int kMaxLevels = 16;

std::string levelName(const FogGrid& grid, int level) { return grid.name() + "_level_" + std::to_string(level); }

bool hasGrid(const FogGrid& grid, const std::string& name)
{
    for (const GridInfo& g : grid.fileGrids())
        if (g.name == name && g.floatValues) return true;
    return false;
}

} // namespace

int levelsInFile(const FogGrid& grid)
{
    int n = 1;
    while (n < kMaxLevels && hasGrid(grid, levelName(grid, n))) ++n;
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

std::string levelsText(uint32_t used)
{
    if (!used) return "";
    int lo = 0, hi = 31;
    while (!((used >> lo) & 1u)) ++lo;
    while (!((used >> hi) & 1u)) --hi;
    return lo == hi ? "level " + std::to_string(lo) : "levels " + std::to_string(lo) + "-" + std::to_string(hi);
}

} // namespace cloudbake::render
