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

#include <algorithm>
#include <array>
#include <cstring>
#include <dlfcn.h>
#include <map>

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

// The light grids' leaves: the density's active voxels dilated by one voxel in every
// direction (the 3x3x3 box). A renderer samples the grids trilinearly, as the density: a
// lookup where the density is not zero reads the eight voxels around it, which lie within
// one voxel of an active density voxel. Were the light 0 there (the background), the lit
// skin of a thick cloud, where the density ends within a voxel and all the light is, would
// be dimmed by the light falling to 0 across that voxel while cloudrender's sun pass
// stays lit: measured, EEVEE 1.46x darker than cloudrender on the congestus at kappa 0.05.
struct LightLeaf {
    std::array<int32_t, 3> origin;
    uint64_t mask[LeafLevel::kMaskWords];
};

std::vector<LightLeaf> dilatedLeaves(const std::vector<OutLeaf>& leaves)
{
    constexpr int W = int(LeafLevel::kWidth), B = W + 2;  // a leaf and a voxel around it
    std::map<std::array<int32_t, 3>, LightLeaf> out;      // ordered: the same file for any input order
    std::vector<uint8_t> buf(size_t(B) * B * B), tmp(buf.size());
    auto at = [](int x, int y, int z) { return (size_t(x) * B + size_t(y)) * B + size_t(z); };
    for (const OutLeaf& o : leaves) {
        std::fill(buf.begin(), buf.end(), uint8_t(0));
        for (uint32_t v = 0; v < LeafLevel::kCount; ++v)
            if (!o.leaf || FogTree::bit(o.leaf->valueMask, v))
                buf[at(int(LeafLevel::localX(v)) + 1, int(LeafLevel::localY(v)) + 1, int(LeafLevel::localZ(v)) + 1)] = 1;
        // The 3x3x3 box is separable: dilate along x, then y, then z.
        for (int axis = 0; axis < 3; ++axis) {
            tmp = buf;
            for (int x = 0; x < B; ++x)
                for (int y = 0; y < B; ++y)
                    for (int z = 0; z < B; ++z) {
                        int c[3] = {x, y, z};
                        uint8_t m = tmp[at(x, y, z)];
                        for (int d = -1; d <= 1; d += 2) {
                            c[axis] = (axis == 0 ? x : axis == 1 ? y : z) + d;
                            if (c[axis] >= 0 && c[axis] < B) m |= tmp[at(c[0], c[1], c[2])];
                        }
                        buf[at(x, y, z)] = m;
                    }
        }
        // The buffer's voxels by the leaf they fall in: this one, or one of its 26 neighbours
        // (the buffer's outer layer). One map lookup per leaf touched.
        for (int nx = -1; nx <= 1; ++nx)
            for (int ny = -1; ny <= 1; ++ny)
                for (int nz = -1; nz <= 1; ++nz) {
                    const int n3[3] = {nx, ny, nz};
                    int lo[3], hi[3];
                    for (int a = 0; a < 3; ++a) {
                        lo[a] = n3[a] < 0 ? 0 : n3[a] == 0 ? 1 : B - 1;
                        hi[a] = n3[a] < 0 ? 1 : n3[a] == 0 ? B - 1 : B;
                    }
                    LightLeaf* dst = nullptr;
                    for (int x = lo[0]; x < hi[0]; ++x)
                        for (int y = lo[1]; y < hi[1]; ++y)
                            for (int z = lo[2]; z < hi[2]; ++z) {
                                if (!buf[at(x, y, z)]) continue;
                                if (!dst) {
                                    const std::array<int32_t, 3> key{o.origin[0] + nx * W, o.origin[1] + ny * W, o.origin[2] + nz * W};
                                    auto it = out.find(key);
                                    if (it == out.end()) it = out.emplace(key, LightLeaf{key, {}}).first;
                                    dst = &it->second;
                                }
                                // The voxel's offset in its leaf: the buffer's coordinate less one, modulo W.
                                const uint32_t lx = uint32_t((x - 1 + W) % W), ly = uint32_t((y - 1 + W) % W),
                                               lz = uint32_t((z - 1 + W) % W);
                                const uint32_t v = (lx * W + ly) * W + lz;
                                dst->mask[v >> 6] |= uint64_t(1) << (v & 63);
                            }
                }
    }
    std::vector<LightLeaf> res;
    res.reserve(out.size());
    for (auto& kv : out) res.push_back(kv.second);
    return res;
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
    const std::vector<LightLeaf> lightLeaves = dilatedLeaves(leaves);
    constexpr size_t kN = LeafLevel::kCount;
    const size_t n = leaves.size(), nl = lightLeaves.size();
    std::vector<int32_t> origins(3 * n), lightOrigins(3 * nl);
    std::vector<uint64_t> masks(8 * n), lightMasks(8 * nl);
    std::vector<float> density(kN * n), sunT(kN * nl, 0.f), ms(3 * kN * nl, 0.f);
    for (size_t l = 0; l < n; ++l) {
        const OutLeaf& o = leaves[l];
        for (int a = 0; a < 3; ++a) origins[3 * l + a] = o.origin[a];
        for (int w = 0; w < 8; ++w) masks[8 * l + w] = o.leaf ? o.leaf->valueMask[w] : ~uint64_t(0);
        for (uint32_t v = 0; v < kN; ++v) density[l * kN + v] = o.leaf ? o.leaf->values[v] : o.tile;
    }
    // Band 0 of the field: its lookup with the SH basis of band 0 alone (Y_00, times the phase
    // function's zeroth moment, 1) is the radiance averaged over all directions, what
    // isotropic in-scattering sees.
    ScatterField::Direction iso{};
    iso.y[0] = 0.28209479177387814;
    // Each voxel's values depend on it alone: the same file for any thread count.
    tbb::task_arena arena(P.threads > 0 ? P.threads : tbb::task_arena::automatic);
    arena.execute([&] { tbb::parallel_for(tbb::blocked_range<size_t>(0, nl), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t l = r.begin(); l < r.end(); ++l) {
            const LightLeaf& o = lightLeaves[l];
            for (int a = 0; a < 3; ++a) lightOrigins[3 * l + a] = o.origin[a];
            for (int w = 0; w < 8; ++w) lightMasks[8 * l + w] = o.mask[w];
            for (uint32_t v = 0; v < kN; ++v) {
                if (!FogTree::bit(o.mask, v)) continue;
                const Vec3 p{double(o.origin[0] + int32_t(LeafLevel::localX(v))), double(o.origin[1] + int32_t(LeafLevel::localY(v))),
                             double(o.origin[2] + int32_t(LeafLevel::localZ(v)))};
                sunT[l * kN + v] = float(sun.meanTransmittance(p));  // the physical eye rays' lookup
                if (field) {
                    const Vec3 L = field->inscatter(p, iso);
                    ms[3 * (l * kN + v)] = float(L.x), ms[3 * (l * kN + v) + 1] = float(L.y), ms[3 * (l * kN + v) + 2] = float(L.z);
                }
            }
        }
    }); });

    const std::string sunDir = vec3Text(P.sunDir), sunE = vec3Text(P.sunIrradiance), kappa = formatNumber(P.kappa),
                      albedo = formatNumber(P.albedo), g = formatNumber(P.g);
    const char* tKeys[] = {"cloudbake_light", "sun_direction", "sun_irradiance", "kappa", "albedo", "density_grid", "phase", "anisotropy"};
    const std::string tDesc = "sun transmittance exp(-tau_sun) towards the sun at each voxel (cloudrender --lighting physical)";
    const std::string mDesc = "multiply scattered in-scattered radiance, RGB, averaged over directions (band 0 of cloudrender's field; "
                              "everything but the sun's single scattering)";
    const char* tVals[] = {tDesc.c_str(), sunDir.c_str(), sunE.c_str(), kappa.c_str(), albedo.c_str(), grid.name().c_str(),
                           P.phase.c_str(), g.c_str()};
    const char* mVals[] = {mDesc.c_str(), sunDir.c_str(), sunE.c_str(), kappa.c_str(), albedo.c_str(), grid.name().c_str(),
                           P.phase.c_str(), g.c_str()};
    const CloudbakeVdbOutGrid grids[3] = {
        {grid.name().c_str(), 1, grid.data().tree.background, n, origins.data(), masks.data(), density.data(), 0, nullptr, nullptr},
        {kSunTransmittanceGrid, 1, 0.f, nl, lightOrigins.data(), lightMasks.data(), sunT.data(), 8, tKeys, tVals},
        {kMultipleScatteringGrid, 3, 0.f, nl, lightOrigins.data(), lightMasks.data(), ms.data(), 8, tKeys, mVals},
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
