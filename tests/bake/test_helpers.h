// Small builders shared by the bake unit tests: templates and fields made in code.
#pragma once

#include "cloudbake/bake/density.h"
#include "cloudbake/bake/instance.h"

#include <memory>

namespace cloudbake::bake::testing {

inline Template makeTemplate(std::vector<Ellipsoid> ellipsoids, double voxelSize = 10.0)
{
    Template t;
    t.name = "test";
    t.voxel_size = voxelSize;
    t.ellipsoids = std::move(ellipsoids);
    return t;
}

// A field for one template placed as it is (no variation); the template must outlive it.
inline DensityField makeField(const Template& t, double voxelSize, Vec3 translate = {0, 0, 0})
{
    Instance inst;
    inst.tmpl = &t;
    inst.ellipsoids = t.ellipsoids;
    inst.translate = translate;
    inst.noiseSeed = uint64_t(t.noise.seed);
    return buildDensityField({inst}, voxelSize);
}

} // namespace cloudbake::bake::testing
