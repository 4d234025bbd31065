// cloudbake/format/template.h — the cloud template, format version 1 (docs/FORMATS.md).
//
// A template is a union of ellipsoids (the cloud's macrostructure, Taxén 1999 §2.2.3) and
// closed meshes (an extension: the normalized depth inside the mesh plays ‖P_i‖) plus
// the parameters of the density model. parseTemplate() turns a located JSON document into
// this plain struct once, with the keys, ranges and defaults of format/keys.h; the density
// code never sees JSON.
#pragma once

#include "cloudbake/json.h"
#include "cloudbake/vecmath.h"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace cloudbake::format {

struct Ellipsoid {
    Ellipsoid() = default;
    Ellipsoid(const Vec3& c, const Vec3& r, const Vec3& v = {}, const Vec3& g = {}) : center(c), radii(r), velocity(v), growth(g) {}
    Vec3 center;  // world units
    Vec3 radii;   // world units, > 0
    Vec3 velocity;  // m/s: the centre at time t is center + velocity·t (animation)
    Vec3 growth;    // m/s: the radii at time t are radii + growth·t (animation)
};

struct MeshGeometry;  // format/mesh.h

// A closed mesh of the macrostructure (`meshes`, docs/FORMATS.md "Meshes"): the file's
// vertices v placed in template space at translate + scale·v.
struct MeshShape {
    std::string file;       // as written in the template
    std::string path;       // resolved: relative to the template file's folder
    Vec3 translate;         // world units (template space)
    double scale = 1.0;     // uniform
    json::SourceRef fileRef;
    std::shared_ptr<const MeshGeometry> geometry;  // read by loadMeshes() (format/input.h); null before
};

// The `animation` section of a template or scene: frame f shows the cloud at time
// t = (f − first)/fps seconds; the file describes it at t = 0.
struct Animation {
    bool present = false;  // the file has an "animation" section (else: one still grid)
    int64_t first = 1, last = 48;  // frames [first, last]
    double fps = 24.0;
    Vec3 wind;                     // m/s: the whole cloud and its noise domain drift with it
    double evolution = 0.0;        // rad/s: how fast the coarsest octave's gradients turn (0: frozen)
    json::SourceRef framesRef;     // for errors about the frame range
};

enum class NoiseSpace { Ellipsoid, World };

struct NoiseParams {
    int64_t seed = 0;
    NoiseSpace space = NoiseSpace::Ellipsoid;
    double scale = 1.0;           // ellipsoid space: q = scale·P_i + c_i
    double feature_size = 200.0;  // world space: q = p / feature_size, world units
    int octaves = 0;              // 0: derived from the voxel size
};

struct ThresholdParams {
    double boundary = 0.6;  // t_B of eq. 2.48
    double falloff = 2.0;   // n of eq. 2.48
};

struct VariationParams {
    bool present = false;   // the template has a "variation" section
    int64_t seed = 1;
    double position = 0.5;  // eq. 2.50–2.52 factor
    double radius = 0.1;    // eq. 2.53–2.55 factor
    bool connected = true;  // redraw variations that tear the cloud apart (bake/variation.h)
};

// The member defaults above are the table's (format/keys.h); parseTemplate() fills every
// member from the table, so they only matter for templates built in code (tests).
struct Template {
    std::string name;
    std::string path;  // the file it came from (messages only)
    double voxel_size = 0.0;
    json::SourceRef voxelSizeRef;
    double density_scale = 1.0;
    NoiseParams noise;
    ThresholdParams threshold;
    std::vector<Ellipsoid> ellipsoids;
    std::vector<MeshShape> meshes;  // at least one shape in all: ellipsoids or meshes
    VariationParams variation;
    Animation animation;
};

// Parse a template document (already parsed JSON). Errors: Error(Usage) with location.
// Mesh files are not read here (loadMeshes() in format/input.h reads them).
Template parseTemplate(const json::Value& root, const std::string& file);

// Read and check every mesh file of `t` (format/mesh.h), relative to the template's folder.
// Errors: Error(Input) naming the template's key and the mesh file.
void loadMeshes(Template& t);

class Section;
// The `animation` section of a template or scene (absent: present = false, the defaults).
Animation readAnimation(Section& parent);

// True when the document looks like a template (has "ellipsoids" or "meshes").
bool isTemplateDocument(const json::Value& root);

// The file name without folder and extension ("examples/a.json" → "a").
std::string fileStem(const std::string& path);

// The format version a document declares, checked first, so a newer file says so before
// anything else fails: Error(Usage) "/cloudbake: found format version N, expected 1".
void checkVersion(const json::Value& root, const std::string& file);

} // namespace cloudbake::format
