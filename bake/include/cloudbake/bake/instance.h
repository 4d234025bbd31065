// cloudbake/bake/instance.h — the input of a bake (a template, or a scene and its templates,
// read by cloudbake::format) expanded into placed, varied cloud instances.
//
// Each placed cloud is varied by its seed (eq. 2.50–2.55, with the template's variation
// factors or the thesis's 0.5 / 0.1), then scaled, rotated about +y and translated:
//   world = translate + R_y(rotate_y) · (scale · local).
// The instance seed is also mixed into the noise seed, so two instances never share
// microstructure. Fields are placed by bake/field.h.
#pragma once

#include "cloudbake/format/input.h"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cloudbake::bake {

// The format's types, under the names the baker uses.
using BakeInput = format::Input;
using format::Ellipsoid;
using format::InputKind;
using format::loadInput;
using format::NoiseSpace;
using format::parseInput;
using format::Template;
using json::SourceRef;

// One placed, varied cloud, ready for the density field.
struct Instance {
    const Template* tmpl = nullptr;
    std::vector<Ellipsoid> ellipsoids;  // varied (eq. 2.50–2.55), still in template space
    Vec3 translate;
    double scale = 1.0;
    double rotate_y = 0.0;  // degrees
    uint64_t noiseSeed = 0;
    Vec3 velocity;          // m/s, world (a scene's /clouds/*/velocity; animation)
};

struct InstanceOptions {
    // Template: the variation seed (overrides variation.seed; enables the thesis's
    // variation when the template has none). Scene: added to every instance and field seed.
    std::optional<int64_t> seed;
    // A scene's weather map: the bake's voxel size (the clouds' fill factors are measured at
    // it; without it, the scene's own voxel size), and where to
    // put the placement's summary line (how many clouds fitted, of how many asked).
    std::optional<double> voxelSize;
    std::string* weatherSummary = nullptr;
};

// The seed the template's variation uses, or -1 when it is not varied.
int64_t variationSeedOf(const BakeInput& in, const InstanceOptions& opt);

// Expand the input into placed instances (fields included). Deterministic.
std::vector<Instance> instantiate(const BakeInput& in, const InstanceOptions& opt);

// The voxel size a bake uses: the flag, else the scene's, else the template's (the
// smallest one of a scene's templates). `ref` tells where it came from, for errors.
double resolveVoxelSize(const BakeInput& in, std::optional<double> flag, SourceRef* ref);

} // namespace cloudbake::bake
