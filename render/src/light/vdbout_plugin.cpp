// vdbout_plugin.cpp — the OpenVDB writer of `cloudrender --export-light`, built as a module
// that light_export.cpp loads with dlopen() only when light grids are exported. cloudrender
// reads VDBs with its own reader (vdb/) so that it does not pay libopenvdb's start-up on every
// render (tree.h); writing goes through OpenVDB's io::File so the files are what every other
// tool reads, and only an export pays for the library.
//
// The interface is plain C arrays (vdbout_plugin.h): per grid, its leaves as origins, value
// masks and 512 values each, all grids sharing one transform (a 4×4 index-to-world matrix,
// row-vector convention as OpenVDB's Mat4d).
#include "light/vdbout_plugin.h"

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Prune.h>

#include <cstdio>
#include <cstring>
#include <string>

namespace {

template <typename GridT, typename ValueT>
typename GridT::Ptr buildGrid(const CloudbakeVdbOutGrid& g, const openvdb::math::Transform::Ptr& xform,
                              ValueT background, ValueT (*value)(const CloudbakeVdbOutGrid&, size_t))
{
    using LeafT = typename GridT::TreeType::LeafNodeType;
    typename GridT::Ptr grid = GridT::create(background);
    grid->setTransform(xform);
    grid->setName(g.name);
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    auto& tree = grid->tree();
    for (size_t l = 0; l < g.leafCount; ++l) {
        const openvdb::Coord origin(g.origins[3 * l], g.origins[3 * l + 1], g.origins[3 * l + 2]);
        LeafT* leaf = tree.touchLeaf(origin);
        for (openvdb::Index n = 0; n < LeafT::SIZE; ++n) {
            const bool on = (g.masks[l * 8 + (n >> 6)] >> (n & 63)) & 1u;
            leaf->setValueOnly(n, value(g, l * LeafT::SIZE + n));
            if (on) leaf->setValueOn(n); else leaf->setValueOff(n);
        }
    }
    for (size_t k = 0; k < g.metaCount; ++k) grid->insertMeta(g.metaKeys[k], openvdb::StringMetadata(g.metaValues[k]));
    return grid;
}

float floatAt(const CloudbakeVdbOutGrid& g, size_t i) { return g.values[i]; }
openvdb::Vec3f vecAt(const CloudbakeVdbOutGrid& g, size_t i)
{
    return openvdb::Vec3f(g.values[3 * i], g.values[3 * i + 1], g.values[3 * i + 2]);
}

} // namespace

extern "C" __attribute__((visibility("default"))) int cloudbake_write_vdb(const char* path, const double* indexToWorld,
                                                                         const CloudbakeVdbOutGrid* grids, size_t gridCount,
                                                                         char* error, size_t errorSize)
{
    auto fail = [&](const std::string& m) {
        std::snprintf(error, errorSize, "%s", m.c_str());
        return 1;
    };
    try {
        openvdb::initialize();
        openvdb::math::Mat4d m;
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) m(r, c) = indexToWorld[4 * r + c];
        // createLinearTransform simplifies the affine map (a uniform scale and translation
        // comes back as such), so readers that expect the usual maps get them.
        const openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(m);
        openvdb::GridPtrVec out;
        for (size_t i = 0; i < gridCount; ++i) {
            const CloudbakeVdbOutGrid& g = grids[i];
            if (g.channels == 1)
                out.push_back(buildGrid<openvdb::FloatGrid, float>(g, xform, g.background, floatAt));
            else if (g.channels == 3)
                out.push_back(buildGrid<openvdb::Vec3SGrid, openvdb::Vec3f>(g, xform, openvdb::Vec3f(g.background), vecAt));
            else
                return fail(std::string("grid ") + g.name + ": " + std::to_string(g.channels) + " channels (1 or 3)");
        }
        openvdb::io::File file(path);
        file.setCompression((openvdb::io::Archive::hasBloscCompression() ? openvdb::io::COMPRESS_BLOSC : openvdb::io::COMPRESS_ZIP) |
                           openvdb::io::COMPRESS_ACTIVE_MASK);
        openvdb::MetaMap meta;
        meta.insertMeta("creator", openvdb::StringMetadata("cloudrender --export-light"));
        file.write(out, meta);
        file.close();
        return 0;
    } catch (const std::exception& e) {
        return fail(e.what());
    }
}
