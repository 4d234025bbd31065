// cloudbake/bake/scene.h — scenes (several placed templates, fields of clouds) and the
// input of a bake (a template or a scene), format version 1 (docs/CONVENTIONS.md).
//
// Scene keys:
//   cloudbake   integer, required, 1
//   name        string (default: the file's stem)
//   voxel_size  number > 0, optional (default: the smallest template voxel size)
//   clouds      array of { template: path (relative to the scene file), translate: [x,y,z] (0),
//               scale: > 0 (1, uniform, about the template's origin), rotate_y: degrees (0,
//               right-handed about +y), seed: integer (optional; eq. 2.50–2.55 variation) }
//   fields      array of { template, count: 1..1000, area: { min: [x,z], max: [x,z] },
//               altitude: y offset (0), min_spacing: ≥ 0 (0, centre to centre in x/z),
//               scale: [lo, hi] (1, 1), seed: integer (0) }
//   camera, sun, background, shading   read by cloudrender and the Blender add-on; ignored here
// A scene needs at least one cloud (clouds and fields together).
//
// Instances: each placed cloud is varied by its seed (the template's variation factors, or
// the thesis's 0.5 / 0.1), then scaled, rotated about +y and translated:
//   world = translate + R_y(rotate_y) · (scale · local).
// The instance seed is also mixed into the noise seed, so two instances never share
// microstructure.
#pragma once

#include "cloudbake/bake/template.h"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cloudbake::bake {

struct CloudPlacement {
    size_t templateIndex = 0;  // into Scene::templates
    Vec3 translate{};
    double scale = 1.0;
    double rotate_y = 0.0;  // degrees
    std::optional<int64_t> seed;
};

struct FieldSpec {
    size_t templateIndex = 0;
    int64_t count = 1;
    double areaMin[2] = {0, 0};  // x, z
    double areaMax[2] = {0, 0};
    double altitude = 0.0;
    double min_spacing = 0.0;
    double scaleLo = 1.0, scaleHi = 1.0;
    int64_t seed = 0;
    SourceRef countRef;  // for "could not place" errors
};

// Largest field count: dart throwing is O(count²).
constexpr int64_t kMaxFieldCount = 1000;

struct Scene {
    std::string name;
    std::optional<double> voxel_size;
    SourceRef voxelSizeRef;
    std::vector<Template> templates;  // loaded once per distinct path
    std::vector<CloudPlacement> clouds;
    std::vector<FieldSpec> fields;
};

enum class InputKind { Template, Scene };

struct BakeInput {
    InputKind kind = InputKind::Template;
    std::string path;  // the template or scene file
    std::string text;  // its full text (stored in the grid's metadata)
    Template tmpl;     // when kind == Template
    Scene scene;       // when kind == Scene
    std::vector<std::string> files;  // every file read (the input, and a scene's templates)

    const std::string& name() const { return kind == InputKind::Template ? tmpl.name : scene.name; }
    const char* kindName() const { return kind == InputKind::Template ? "template" : "scene"; }
};

// Parse a template or a scene from its text. A scene's templates are read from disk,
// relative to the folder of `filename`. Errors: Error(Usage) with file:line:col, the JSON
// pointer, what was found and what was expected; a scene's missing template: Error(Input).
// Never crashes on any bytes.
BakeInput parseInput(const std::string& text, const std::string& filename);

// Read `path` (missing or unreadable: Error(Input)) and parseInput() it.
BakeInput loadInput(const std::string& path);

// One placed, varied cloud, ready for the density field.
struct Instance {
    const Template* tmpl = nullptr;
    std::vector<Ellipsoid> ellipsoids;  // varied (eq. 2.50–2.55), still in template space
    Vec3 translate{};
    double scale = 1.0;
    double rotate_y = 0.0;  // degrees
    uint64_t noiseSeed = 0;
};

struct InstanceOptions {
    // Template: the variation seed (overrides variation.seed; enables the thesis's
    // variation when the template has none). Scene: added to every instance and field seed.
    std::optional<int64_t> seed;
};

// The seed the template's variation uses, or -1 when it is not varied.
int64_t variationSeedOf(const BakeInput& in, const InstanceOptions& opt);

// Expand the input into placed instances (field generation included). Deterministic.
std::vector<Instance> instantiate(const BakeInput& in, const InstanceOptions& opt);

// The voxel size a bake uses: the flag, else the scene's, else the template's (the
// smallest one of a scene's templates). `ref` tells where it came from, for errors.
double resolveVoxelSize(const BakeInput& in, std::optional<double> flag, SourceRef* ref);

} // namespace cloudbake::bake
