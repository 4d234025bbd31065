// velocity_plugin.cpp — the velocity reader of `cloudrender --shutter`, in the OpenVDB module
// (velocity_plugin.h): cloudrender's own reader decodes float grids only, and a vector grid is
// read by OpenVDB itself so that every encoding OpenVDB writes is understood. Only a render
// with motion blur loads the module and pays libopenvdb's start-up.
#include "volume/velocity_plugin.h"

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstdio>
#include <string>

extern "C" __attribute__((visibility("default"))) int cloudbake_read_velocity(const char* path, const char* gridName,
                                                                             const double* indexToWorld, size_t leafCount,
                                                                             const int32_t* origins, float* values, char* error,
                                                                             size_t errorSize)
{
    auto fail = [&](const std::string& m) {
        std::snprintf(error, errorSize, "%s", m.c_str());
        return 1;
    };
    try {
        openvdb::initialize();
        openvdb::io::File file(path);
        file.open(false);  // no delayed loading: the grid is read once, whole
        if (!file.hasGrid(gridName)) return fail(std::string("no grid named '") + gridName + "'");
        const openvdb::GridBase::Ptr base = file.readGrid(gridName);
        file.close();
        const openvdb::Vec3SGrid::Ptr grid = openvdb::gridPtrCast<openvdb::Vec3SGrid>(base);
        if (!grid) return fail(std::string("grid '") + gridName + "' is " + base->valueType() + ", expected vec3s");
        openvdb::math::Mat4d m;
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) m(r, c) = indexToWorld[4 * r + c];
        const openvdb::math::Transform& vt = grid->transform();
        // The same lattice (cloudbake writes velocity on the density's voxels): the stored
        // values themselves, no interpolation.
        const bool sameLattice = vt.baseMap()->isLinear() && vt.baseMap()->getAffineMap()->getMat4().eq(m, 1e-9);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, leafCount, 16), [&](const tbb::blocked_range<size_t>& range) {
            openvdb::Vec3SGrid::ConstAccessor acc = grid->getConstAccessor();
            openvdb::tools::GridSampler<openvdb::Vec3SGrid::ConstAccessor, openvdb::tools::BoxSampler> sampler(acc, vt);
            for (size_t l = range.begin(); l < range.end(); ++l) {
                const openvdb::Coord o(origins[3 * l], origins[3 * l + 1], origins[3 * l + 2]);
                float* out = values + l * 512 * 3;
                for (int n = 0; n < 512; ++n) {
                    const openvdb::Coord ijk = o + openvdb::Coord(n >> 6, (n >> 3) & 7, n & 7);
                    openvdb::Vec3f v;
                    if (sameLattice) {
                        v = acc.getValue(ijk);
                    } else {
                        const openvdb::Vec3d w = m.transform(openvdb::Vec3d(ijk.x(), ijk.y(), ijk.z()));
                        v = sampler.wsSample(w);
                    }
                    for (int a = 0; a < 3; ++a) out[3 * n + a] = std::isfinite(v[a]) ? v[a] : 0.f;
                }
            }
        });
        return 0;
    } catch (const std::exception& e) {
        return fail(e.what());
    }
}
