// model/field.h — fields of clouds: `count` clouds placed by seeded dart throwing
// (rejection below `min_spacing`, centre to centre in x/z) in the field's x/z rectangle, each
// with a uniform scale from [lo, hi], a random rotation about +y and its own seed.
#pragma once

#include "cloudbake/format/scene.h"

#include <cstdint>
#include <vector>

namespace cloudbake::bake {

struct FieldCloud {
    Vec3 translate;
    double scale = 1.0;
    double rotate_y = 0.0;  // degrees
    uint64_t seed = 0;      // the instance's variation seed
};

// Place one field's clouds, keeping `min_spacing` also from the clouds in `placed` (earlier
// fields' x/z positions; the new ones are appended). `seedOffset` is the --seed offset.
// Deterministic. Fails (Error(Usage) at the field's count) when the area cannot hold them.
std::vector<FieldCloud> placeField(const format::FieldSpec& f, uint64_t seedOffset,
                                   std::vector<std::array<double, 2>>& placed);

} // namespace cloudbake::bake
