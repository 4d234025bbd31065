// `cloudrender --export-light` (light_export.h): the light sampled at every active voxel of
// the density, handed to the OpenVDB module as plain arrays.
#include "light/light_export.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"
#include "cloudbake/render/light.h"
#include "cloudbake/strings.h"
#include "cloudbake/system.h"
#include "image/modules.h"
#include "light/scatter_field.h"
#include "light/vdbout_plugin.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cstring>
#include <dlfcn.h>

namespace cloudbake::render {
namespace {

using vdb::FogTree;
using vdb::LeafLevel;
using vdb::LowerLevel;
using vdb::UpperLevel;

// The OpenVDB writer module (image/modules.h).
CloudbakeWriteVdbFn loadVdbWriter()
{
    static const CloudbakeWriteVdbFn fn = [] {
        return reinterpret_cast<CloudbakeWriteVdbFn>(findModuleSymbol(vdbModulePaths(), "cloudbake_write_vdb"));
    }();
    return fn;
}

// A leaf of the output: a stored leaf of the density, or a leaf-sized block of an active
// tile (written as a leaf, all active, so that the light grids' active set is the density's
// voxel for voxel even where the density is a tile).
struct OutLeaf {
    int32_t origin[3];
    const FogTree::Leaf* leaf;  // null: a tile block of value `tile`
    float tile;
};

// Active tiles wider than this many voxels are refused: written voxel by voxel they would
// not fit (a root tile is 4096³).
constexpr uint64_t kMaxTileVoxels = uint64_t(1) << 30;

std::vector<OutLeaf> collectLeaves(const FogGrid& grid)
{
    const FogTree& t = grid.data().tree;
    std::vector<OutLeaf> out;
    out.reserve(t.leafCount);
    uint64_t tileVoxels = 0;
    auto tileBlocks = [&](const int32_t o[3], int32_t width, float value) {
        tileVoxels += uint64_t(width) * uint64_t(width) * uint64_t(width);
        if (tileVoxels > kMaxTileVoxels)
            throwLimit("--export-light: the grid's active tiles cover more than " + formatCount(double(kMaxTileVoxels)) +
                       " voxels, too many to write voxel by voxel");
        for (int32_t x = 0; x < width; x += LeafLevel::kWidth)
            for (int32_t y = 0; y < width; y += LeafLevel::kWidth)
                for (int32_t z = 0; z < width; z += LeafLevel::kWidth) out.push_back({{o[0] + x, o[1] + y, o[2] + z}, nullptr, value});
    };
    for (const FogTree::RootEntry& r : t.root) {
        const int32_t ro[3] = {r.x, r.y, r.z};
        if (r.upper < 0) {
            if (r.active) tileBlocks(ro, UpperLevel::kWidth, r.value);
            continue;
        }
        const FogTree::Upper& u = t.uppers[r.upper];
        for (uint32_t i = 0; i < UpperLevel::kCount; ++i) {
            int32_t uo[3];
            UpperLevel::coordOf(ro, i, uo);
            if (u.child[i] < 0) {
                if (FogTree::bit(u.tileActive, i)) tileBlocks(uo, UpperLevel::kChildWidth, u.tile[i]);
                continue;
            }
            const FogTree::Lower& lo = t.lowers[u.child[i]];
            for (uint32_t j = 0; j < LowerLevel::kCount; ++j) {
                int32_t lo3[3];
                LowerLevel::coordOf(uo, j, lo3);
                if (lo.child[j] >= 0)
                    out.push_back({{lo3[0], lo3[1], lo3[2]}, &t.leaves[lo.child[j]], 0.f});
                else if (FogTree::bit(lo.tileActive, j))
                    tileBlocks(lo3, LowerLevel::kChildWidth, lo.tile[j]);
            }
        }
    }
    return out;
}

std::string vec3Text(const Vec3& v) { return formatNumber(v.x) + "," + formatNumber(v.y) + "," + formatNumber(v.z); }

} // namespace

void checkLightExportPath(const std::string& path, const std::vector<std::string>& inputs)
{
    if (path.size() < 5 || path.compare(path.size() - 4, 4, ".vdb") != 0)
        throwUsage("--export-light " + path + ": expected an OpenVDB file name ending in .vdb");
    try {
        checkOutputPath(path, inputs);
    } catch (const Error& e) {
        throw Error(e.code(), std::string("--export-light: ") + e.what());
    }
}

void checkNoLightGrids(const FogGrid& grid)
{
    for (const GridInfo& g : grid.fileGrids())
        if (g.name == kSunTransmittanceGrid || g.name == kMultipleScatteringGrid)
            throwUsage("--export-light: " + grid.path() + " already holds a grid named '" + g.name +
                       "' (a file written by --export-light?); export from the cloud without light grids");
}

LightExportResult exportLight(const FogGrid& grid, const LightPass& sun, const ScatterField* field,
                              const LightExportParams& P, const std::string& path, const std::vector<std::string>& inputs)
{
    const std::vector<OutLeaf> leaves = collectLeaves(grid);
    constexpr size_t kN = LeafLevel::kCount;
    const size_t n = leaves.size();
    std::vector<int32_t> origins(3 * n);
    std::vector<uint64_t> masks(8 * n);
    std::vector<float> density(kN * n), sunT(kN * n, 0.f), ms(3 * kN * n, 0.f);
    // Band 0 of the field: its lookup with the SH basis of band 0 alone (Y_00, times the phase
    // function's zeroth moment, 1) is the radiance averaged over all directions, what
    // isotropic in-scattering sees.
    ScatterField::Direction iso{};
    iso.y[0] = 0.28209479177387814;
    // Each voxel's values depend on it alone: the same file for any thread count.
    tbb::task_arena arena(P.threads > 0 ? P.threads : tbb::task_arena::automatic);
    arena.execute([&] { tbb::parallel_for(tbb::blocked_range<size_t>(0, n), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t l = r.begin(); l < r.end(); ++l) {
            const OutLeaf& o = leaves[l];
            for (int a = 0; a < 3; ++a) origins[3 * l + a] = o.origin[a];
            for (int w = 0; w < 8; ++w) masks[8 * l + w] = o.leaf ? o.leaf->valueMask[w] : ~uint64_t(0);
            for (uint32_t v = 0; v < kN; ++v) {
                density[l * kN + v] = o.leaf ? o.leaf->values[v] : o.tile;
                if (!FogTree::bit(&masks[8 * l], v)) continue;
                const Vec3 p{double(o.origin[0] + int32_t(LeafLevel::localX(v))), double(o.origin[1] + int32_t(LeafLevel::localY(v))),
                             double(o.origin[2] + int32_t(LeafLevel::localZ(v)))};
                sunT[l * kN + v] = float(sun.transmittance(p));
                if (field) {
                    const Vec3 L = field->inscatter(p, iso);
                    ms[3 * (l * kN + v)] = float(L.x), ms[3 * (l * kN + v) + 1] = float(L.y), ms[3 * (l * kN + v) + 2] = float(L.z);
                }
            }
        }
    }); });

    const std::string sunDir = vec3Text(P.sunDir), sunE = vec3Text(P.sunIrradiance), kappa = formatNumber(P.kappa),
                      albedo = formatNumber(P.albedo);
    const char* tKeys[] = {"cloudbake_light", "sun_direction", "sun_irradiance", "kappa", "albedo", "density_grid"};
    const std::string tDesc = "sun transmittance exp(-tau_sun) towards the sun at each voxel (cloudrender --lighting physical)";
    const std::string mDesc = "multiply scattered in-scattered radiance, RGB, averaged over directions (band 0 of cloudrender's field; "
                              "everything but the sun's single scattering)";
    const char* tVals[] = {tDesc.c_str(), sunDir.c_str(), sunE.c_str(), kappa.c_str(), albedo.c_str(), grid.name().c_str()};
    const char* mVals[] = {mDesc.c_str(), sunDir.c_str(), sunE.c_str(), kappa.c_str(), albedo.c_str(), grid.name().c_str()};
    const CloudbakeVdbOutGrid grids[3] = {
        {grid.name().c_str(), 1, grid.data().tree.background, n, origins.data(), masks.data(), density.data(), 0, nullptr, nullptr},
        {kSunTransmittanceGrid, 1, 0.f, n, origins.data(), masks.data(), sunT.data(), 6, tKeys, tVals},
        {kMultipleScatteringGrid, 3, 0.f, n, origins.data(), masks.data(), ms.data(), 6, tKeys, mVals},
    };
    double m[16];
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) m[4 * r + c] = grid.data().indexToWorld.m[r][c];

    const CloudbakeWriteVdbFn write = loadVdbWriter();
    if (!write) throwOutput("--export-light " + path + ": cannot load the VDB writer module libcloudbake_render_vdbout.so (OpenVDB): " + ::dlerror());
    AtomicOutput out(path, inputs);
    char err[1024] = {0};
    if (write(out.tempPath().c_str(), m, grids, 3, err, sizeof err) != 0)
        throwOutput("--export-light " + path + ": cannot write the grids: " + (err[0] ? err : "unknown OpenVDB error"));
    out.commit(/*minSize=*/64);
    LightExportResult res;
    res.leaves = n;
    res.voxels = grid.activeVoxelCount();
    return res;
}

} // namespace cloudbake::render
