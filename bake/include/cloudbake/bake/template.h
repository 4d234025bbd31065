// cloudbake/bake/template.h — the cloud template, format version 1 (SPEC §4).
//
// A template is a union of ellipsoids (the cloud's macrostructure, Taxén 1999 §2.2.3)
// plus the parameters of the density model. parseTemplate() turns a located JSON value
// into this plain struct once; the density code never sees JSON.
//
// Keys (lengths in world units, metres by default; the world is y-up):
//   cloudbake      integer, required, must be 1 (format version)
//   name           string, default: the file's stem
//   voxel_size     number > 0, required (world units per voxel)
//   density_scale  number > 0, default 1 (multiplies ρ, eq. 2.49)
//   noise          { seed: integer (0), space: "ellipsoid" | "world" ("ellipsoid"),
//                    scale: number > 0 (1; ellipsoid space: q = scale·P_i + c_i),
//                    feature_size: number > 0 (200 m; world space: q = p / feature_size),
//                    octaves: integer 0..30 (0 = derived from the voxel size) }
//   threshold      { boundary: t_B ≥ 0 (0.6), falloff: n ≥ 0 (2) }  (eq. 2.48)
//   ellipsoids     non-empty array of { center: [x,y,z], radii: [a,b,c] > 0 }
//   variation      optional { seed: integer (1), position: ≥ 0 (0.5), radius: 0..0.9 (0.1) }
//                  (eq. 2.50–2.55)
//   $schema        optional string (for editors), ignored
#pragma once

#include "cloudbake/bake/noise.h"
#include "cloudbake/json.h"

#include <cstdint>
#include <string>
#include <vector>

namespace cloudbake::bake {

// Where a value came from, for errors raised after parsing (voxel size too small, ...).
struct SourceRef {
    std::string file;
    json::Location loc;
    std::string pointer;  // JSON pointer; empty when the value came from a flag
    std::string flag;     // e.g. "--voxel-size" when it came from the command line

    // "file:line:col: /pointer: message" or "--flag: message"; thrown as Error(Usage).
    [[noreturn]] void fail(const std::string& message) const;
};

// Where member `key` of `r` stands (the object itself when the key is absent).
SourceRef sourceRefOf(const json::ObjectReader& r, const std::string& key);

struct Ellipsoid {
    Vec3 center{};  // world units
    Vec3 radii{};   // world units, > 0
};

enum class NoiseSpace { Ellipsoid, World };

struct NoiseParams {
    int64_t seed = 0;
    NoiseSpace space = NoiseSpace::Ellipsoid;
    double scale = 1.0;           // ellipsoid space
    double feature_size = 200.0;  // world space, world units
    int octaves = 0;              // 0: derived from the voxel size
};

struct ThresholdParams {
    double boundary = 0.6;  // t_B
    double falloff = 2.0;   // n
};

struct VariationParams {
    bool present = false;
    int64_t seed = 1;
    double position = 0.5;  // eq. 2.50–2.52 factor
    double radius = 0.1;    // eq. 2.53–2.55 factor
};

// Largest accepted |coordinate| and radius (world units): keeps every later product finite.
constexpr double kMaxCoordinate = 1e12;

struct Template {
    std::string name;
    std::string path;  // file it came from (messages only)
    double voxel_size = 0.0;
    SourceRef voxelSizeRef;
    double density_scale = 1.0;
    NoiseParams noise;
    ThresholdParams threshold;
    std::vector<Ellipsoid> ellipsoids;
    VariationParams variation;
};

// Parse a template document (already parsed JSON). Errors: Error(Usage) with location.
Template parseTemplate(const json::Value& root, const std::string& file);

// True when the document looks like a template (has "ellipsoids").
bool isTemplateDocument(const json::Value& root);

// The file name without folder and extension ("examples/a.json" → "a").
std::string fileStem(const std::string& path);

} // namespace cloudbake::bake
