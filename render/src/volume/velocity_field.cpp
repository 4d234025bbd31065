// velocity_field.cpp — the velocity as three float grids on the density's tree
// (velocity_field.h), filled by the OpenVDB module (velocity_plugin.h).
#include "volume/velocity_field.h"

#include "cloudbake/error.h"
#include "image/modules.h"
#include "volume/fog_tree.h"
#include "volume/velocity_plugin.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

namespace cloudbake::render {
namespace {

// The OpenVDB module (image/modules.h): the velocity reader lives beside the light writer.
CloudbakeReadVelocityFn loadVelocityReader()
{
    static const CloudbakeReadVelocityFn fn = [] {
        return reinterpret_cast<CloudbakeReadVelocityFn>(findModuleSymbol(vdbModulePaths(), "cloudbake_read_velocity"));
    }();
    return fn;
}

// A grid with `src`'s nodes, transform and boxes, every tile and background 0 and the leaves'
// values to be filled (their zero stencils cleared: a velocity's zeros say nothing).
std::shared_ptr<FogGridData> sameTree(const FogGridData& src, const char* name)
{
    auto d = std::make_shared<FogGridData>();
    d->path = src.path;
    d->name = name;
    d->info = src.info;
    d->fileGrids = src.fileGrids;
    d->indexToWorld = src.indexToWorld;
    d->worldToIndex = src.worldToIndex;
    std::memcpy(d->indexMin, src.indexMin, sizeof d->indexMin);
    std::memcpy(d->indexMax, src.indexMax, sizeof d->indexMax);
    std::memcpy(d->nodeMin, src.nodeMin, sizeof d->nodeMin);
    std::memcpy(d->nodeMax, src.nodeMax, sizeof d->nodeMax);
    d->worldBBox = src.worldBBox;
    d->activeVoxels = src.activeVoxels;
    const FogTree& s = src.tree;
    FogTree& t = d->tree;
    t.allocate(s.upperCount, s.lowerCount, s.leafCount);
    t.upperCount = s.upperCount, t.lowerCount = s.lowerCount, t.leafCount = s.leafCount;
    std::memcpy(t.uppers, s.uppers, s.upperCount * sizeof(FogTree::Upper));
    std::memcpy(t.lowers, s.lowers, s.lowerCount * sizeof(FogTree::Lower));
    std::memcpy(t.leaves, s.leaves, s.leafCount * sizeof(FogTree::Leaf));
    t.background = 0.f;
    t.root = s.root;
    for (FogTree::RootEntry& e : t.root) e.value = 0.f;
    for (size_t i = 0; i < t.upperCount; ++i) std::fill(std::begin(t.uppers[i].tile), std::end(t.uppers[i].tile), 0.f);
    for (size_t i = 0; i < t.lowerCount; ++i) std::fill(std::begin(t.lowers[i].tile), std::end(t.lowers[i].tile), 0.f);
    for (size_t i = 0; i < t.leafCount; ++i) std::memset(t.leaves[i].zeroStencil, 0, sizeof t.leaves[i].zeroStencil);
    return d;
}

// The origin of every leaf of the tree, in leaf order (the index into FogTree::leaves).
std::vector<int32_t> leafOrigins(const FogTree& tree)
{
    std::vector<int32_t> o(tree.leafCount * 3, 0);
    for (const FogTree::RootEntry& e : tree.root) {
        if (e.upper < 0) continue;
        const FogTree::Upper& up = tree.uppers[size_t(e.upper)];
        const int32_t uo[3] = {e.x, e.y, e.z};
        for (uint32_t a = 0; a < UpperLevel::kCount; ++a) {
            if (up.child[a] < 0) continue;
            int32_t lo[3];
            UpperLevel::coordOf(uo, a, lo);
            const FogTree::Lower& low = tree.lowers[size_t(up.child[a])];
            for (uint32_t b = 0; b < LowerLevel::kCount; ++b) {
                if (low.child[b] < 0) continue;
                int32_t c[3];
                LowerLevel::coordOf(lo, b, c);
                std::memcpy(&o[size_t(low.child[b]) * 3], c, sizeof c);
            }
        }
    }
    return o;
}

} // namespace

VelocityField loadVelocityField(const FogGrid& density)
{
    const std::string& path = density.path();
    const GridInfo* vel = nullptr;
    for (const GridInfo& g : density.fileGrids())
        if (g.name == kVelocityGrid) vel = &g;
    if (!vel)
        throwInput(path + ": --shutter needs a vec3s grid '" + kVelocityGrid + "' (m/s) beside the density, and the file has " +
                   describeGrids(density.fileGrids()) + " (bake the animation without --no-velocity)");
    if (density.info().nanovdb)
        throwInput(path + ": --shutter reads the velocity of .vdb files only; render the frame's .vdb (cloudbake -o X.vdb)");
    const CloudbakeReadVelocityFn read = loadVelocityReader();
    if (!read) throwInput(path + ": --shutter needs the OpenVDB module libcloudbake_render_vdbout.so, which did not load");
    const FogGridData& d = density.data();
    const std::vector<int32_t> origins = leafOrigins(d.tree);
    std::vector<float> values(d.tree.leafCount * LeafLevel::kCount * 3);
    double m[16];
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) m[4 * r + c] = d.indexToWorld.m[r][c];
    char error[512] = {0};
    if (read(path.c_str(), kVelocityGrid, m, d.tree.leafCount, origins.data(), values.data(), error, sizeof error) != 0)
        throwInput(path + ": cannot read the velocity grid '" + kVelocityGrid + "': " + error);
    static const char* const names[3] = {"velocity.x", "velocity.y", "velocity.z"};
    VelocityField f;
    for (int a = 0; a < 3; ++a) {
        std::shared_ptr<FogGridData> c = sameTree(d, names[a]);
        float maxSpeed = 0.f;
        for (size_t l = 0; l < c->tree.leafCount; ++l)
            for (uint32_t n = 0; n < LeafLevel::kCount; ++n) {
                const float v = values[(l * LeafLevel::kCount + n) * 3 + size_t(a)];
                c->tree.leaves[l].values[n] = v;
                maxSpeed = std::max(maxSpeed, std::abs(v));
            }
        c->maxValue = maxSpeed;
        f.component[a] = FogGrid(std::move(c));
    }
    return f;
}

double gridFramesPerSecond(const FogGrid& density)
{
    for (const auto& [key, text] : density.info().metadata)
        if (key == "cloudbake_fps") {
            char* end = nullptr;
            const double fps = std::strtod(text.c_str(), &end);
            if (end != text.c_str() && fps > 0 && std::isfinite(fps)) return fps;
        }
    return 0.0;
}

} // namespace cloudbake::render
