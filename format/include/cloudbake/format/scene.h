// cloudbake/format/scene.h — the scene file, format version 1 (docs/FORMATS.md): placed
// templates and fields of clouds for the baker; camera, sun, background and shading for the
// renderer. One parser, with the keys, ranges and defaults of format/keys.h, for both.
//
// parseScene() reads the scene file itself and no other file: the templates it names are
// read by loadInput() (format/input.h), which the baker uses; the renderer does not need them.
#pragma once

#include "cloudbake/format/template.h"
#include "cloudbake/json.h"
#include "cloudbake/vecmath.h"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cloudbake::format {

// world = translate + R_y(rotate_y) · (scale · local), varied first by `seed` (eq. 2.50–2.55).
struct CloudPlacement {
    std::string templatePath;  // as written, relative to the scene file
    json::SourceRef templateRef;
    size_t templateIndex = 0;  // into Input::templates, set by loadInput()
    Vec3 translate;
    double scale = 1.0;
    double rotate_y = 0.0;  // degrees, right-handed about +y
    std::optional<int64_t> seed;
    Vec3 velocity;  // m/s, world: the instance moves by velocity·t (animation)
};

struct FieldSpec {
    std::string templatePath;
    json::SourceRef templateRef;
    size_t templateIndex = 0;
    int64_t count = 1;
    double areaMin[2] = {0, 0};  // x, z
    double areaMax[2] = {0, 0};
    double altitude = 0.0;
    double min_spacing = 0.0;
    double scaleLo = 1.0, scaleHi = 1.0;
    int64_t seed = 0;
    json::SourceRef countRef;  // for "could not place" errors
};

// Eq. 3.18: k(t) = (2t³ − 3t² + 1)p0 + (−2t³ + 3t²)p1 + (t³ − 2t² + t)r0 + (t³ − t²)r1
struct Hermite {
    double p0 = 0, p1 = 0, r0 = 0, r1 = 0;
    double operator()(double t) const
    {
        const double t2 = t * t, t3 = t2 * t;
        return (2 * t3 - 3 * t2 + 1) * p0 + (-2 * t3 + 3 * t2) * p1 + (t3 - 2 * t2 + t) * r0 + (t3 - t2) * r1;
    }
    double derivative(double t) const
    {
        const double t2 = t * t;
        return (6 * t2 - 6 * t) * p0 + (-6 * t2 + 6 * t) * p1 + (3 * t2 - 4 * t + 1) * r0 + (3 * t2 - 2 * t) * r1;
    }
};

// What the user asked of the camera; what is unset is framed from the grid by the renderer.
struct CameraSettings {
    std::optional<Vec3> position;
    std::optional<Vec3> lookAt;
    Vec3 up;
    double fovDeg = 0;  // vertical, degrees
    int width = 0, height = 0;
    double shutter = 0;  // motion blur: the shutter's length in frames, centred on the frame (0: none)
};

struct Sun {
    Vec3 direction;  // towards the sun, y-up world, not zero
    Vec3 color;      // linear RGB
    double strength = 0;  // irradiance (Blender's Sun strength)
};

// A sky gradient by the ray's elevation, or a constant colour.
struct Background {
    bool gradient = true;
    Vec3 zenith, horizon;
    Vec3 color;  // when !gradient
};

enum class ShadingModel { Ontogenetic, Physical, Reference };
enum class PhaseFunction { HenyeyGreenstein, CornetteShanks };

// The shading parameters: the ontogenetic model's (Taxén 1999 §3.2.2), its cast shadows and
// the physical model's (§3.1.1); render/shading.h says how they are used.
struct Shading {
    double kappa = 0;  // κ of eq. 3.17, per world unit per unit density
    bool kappaGiven = false;  // the scene file sets kappa (else the renderer may choose one per grid)
    Hermite k_bg, k_c, k_s;
    Vec3 I_c, I_s, I_l;
    double a_k = 0, a_e = 0;
    ShadingModel model = ShadingModel::Ontogenetic;
    int spp = 64;  // model reference: the path tracer's samples per pixel
    bool cast_shadows = true;
    Vec3 cast_shadow_color;
    double cast_shadow_strength = 0;
    bool cast_shadow_at_boundary = false;  // cast_shadow_mode "boundary": the sun transmittance where the ray enters the cloud
    double albedo = 1;
    double anisotropy_u = 0;
    PhaseFunction phase = PhaseFunction::HenyeyGreenstein;
    double exposure = 0;  // stops
};

// The sea (render/ocean.h): a periodic height field synthesized from the Pierson–Moskowitz
// spectrum (Mastin, Watterberg & Mareda 1987), tiling the plane y = altitude.
struct Ocean {
    double altitude = 0;      // metres
    double wind_speed = 0;    // U, m/s; 0: mirror-flat
    double windX = 1, windZ = 0;  // towards which the wind blows (not normalized)
    int64_t seed = 0;
    double patch_size = 0;    // metres; 0: derived from the wind (30 U²/g)
    int resolution = 0;       // samples per side, a power of two
    json::SourceRef resolutionRef;  // for the memory refusal
    Vec3 color;               // deep-water colour, linear RGB
    double visibility = 0;    // metres; 0: no haze
};

struct Scene {
    std::string name;
    std::optional<double> voxel_size;
    json::SourceRef voxelSizeRef;
    std::vector<CloudPlacement> clouds;
    std::vector<FieldSpec> fields;
    CameraSettings camera;
    Sun sun;
    Background background;
    Shading shading;
    Animation animation;
    std::optional<Ocean> ocean;  // absent: no sea
};

// Parse a scene document. Errors: Error(Usage) with file:line:column, the JSON pointer,
// found and expected. A template (a document with "ellipsoids") is refused with that said.
Scene parseScene(const json::Value& root, const std::string& file);
Scene parseScene(const std::string& text, const std::string& file);
Scene readScene(const std::string& path);

// Every default of the table: what a render without a scene file uses.
Scene defaultScene();
// The ocean with every default of the table (`cloudrender --ocean`).
Ocean defaultOcean();

} // namespace cloudbake::format
