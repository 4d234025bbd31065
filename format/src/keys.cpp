// The key table of both formats: the one place where keys, ranges and defaults are written.
#include "cloudbake/format/keys.h"

#include "cloudbake/system.h"

#include <cmath>
#include <cstdio>

namespace cloudbake::format {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kMaxCoord = kMaxCoordinate;

Range closed(double lo, double hi) { return Range{lo, hi, false, false}; }
Range above(double lo, double hi = kInf) { return Range{lo, hi, true, false}; }
Range open(double lo, double hi) { return Range{lo, hi, true, true}; }
const Range kCoordinate = closed(-kMaxCoord, kMaxCoord);
const char* const kLengthWords = "a length within ±1e12 world units";

Key says(Key k, std::string expected)
{
    k.expected = std::move(expected);
    return k;
}
const Range kColour = closed(0, kMaxCoord);
// Seeds: integers a double holds exactly (JSON numbers are doubles).
const Range kSeed = closed(-9e15, 9e15);

Key required(std::string p, ValueType t, std::string doc)
{
    Key k;
    k.pointer = std::move(p);
    k.type = t;
    k.presence = Presence::Required;
    k.doc = std::move(doc);
    return k;
}
Key optional(std::string p, ValueType t, std::string doc)
{
    Key k = required(std::move(p), t, std::move(doc));
    k.presence = Presence::Optional;
    return k;
}
Key object(std::string p, std::string doc) { return optional(std::move(p), ValueType::Object, std::move(doc)); }
Key number(std::string p, double def, Range r, std::string doc)
{
    Key k = required(std::move(p), ValueType::Number, std::move(doc));
    k.presence = Presence::Defaulted;
    k.number = {def};
    k.range = r;
    return k;
}
Key integer(std::string p, double def, Range r, std::string doc)
{
    Key k = number(std::move(p), def, r, std::move(doc));
    k.type = ValueType::Integer;
    k.integral = true;
    return k;
}
Key vector(std::string p, std::vector<double> def, Range r, std::string doc)
{
    Key k = required(std::move(p), ValueType::Vector, std::move(doc));
    k.presence = Presence::Defaulted;
    k.components = int(def.size());
    k.number = std::move(def);
    k.range = r;
    return k;
}
Key with(Key k, Presence p)
{
    k.presence = p;
    if (p != Presence::Defaulted) k.number.clear();
    return k;
}
Key vec(std::string p, int n, Range r, Presence pr, std::string doc)
{
    Key k = vector(std::move(p), std::vector<double>(size_t(n), 0.0), r, std::move(doc));
    return with(k, pr);
}
Key array(std::string p, Presence pr, double minItems, double maxItems, std::string doc)
{
    Key k = required(std::move(p), ValueType::Array, std::move(doc));
    k.presence = pr;
    k.range = closed(minItems, maxItems);
    return k;
}
Key text(std::string p, Presence pr, std::string doc)
{
    Key k = required(std::move(p), ValueType::String, std::move(doc));
    k.presence = pr;
    return k;
}
Key boolean(std::string p, bool def, std::string doc)
{
    Key k = required(std::move(p), ValueType::Boolean, std::move(doc));
    k.presence = Presence::Defaulted;
    k.number = {def ? 1.0 : 0.0};
    k.range = closed(0, 1);
    return k;
}
Key choice(std::string p, std::string def, std::vector<std::string> choices, std::string doc)
{
    Key k = required(std::move(p), ValueType::Enum, std::move(doc));
    k.presence = Presence::Defaulted;
    k.text = std::move(def);
    k.choices = std::move(choices);
    return k;
}
Key version()
{
    Key k = required("/cloudbake", ValueType::Integer, "format version: 1");
    k.integral = true;
    k.range = closed(1, 1);
    return k;
}

void hermite(Table& t, const std::string& p, double p0, double p1, double r0, double r1, const std::string& doc)
{
    t.push_back(object(p, doc + ": a cubic Hermite spline of opacity (eq. 3.18)"));
    const Range coeff = closed(-1e6, 1e6);
    t.push_back(number(p + "/p0", p0, coeff, "value at opacity 0"));
    t.push_back(number(p + "/p1", p1, coeff, "value at opacity 1"));
    t.push_back(number(p + "/r0", r0, coeff, "slope at opacity 0"));
    t.push_back(number(p + "/r1", r1, coeff, "slope at opacity 1"));
}

// Animation: the same section in templates and scenes. Frame numbers are what
// Blender numbers frames with (≥ 0); a sequence of more than kMaxFrames is a refused limit
// when baked, not a format error.
const Range kSpeed = closed(-1e6, 1e6);  // m/s

void animation(Table& t)
{
    t.push_back(object("/animation", "a sequence of frames; absent: one still grid"));
    Key frames = vector("/animation/frames", {1, 48}, closed(0, kMaxFrameNumber), "[first, last] frame numbers, first <= last");
    frames.integral = true;
    t.push_back(frames);
    t.push_back(number("/animation/fps", 24, above(0, 1000), "frames per second: frame f is at t = (f - first) / fps"));
    t.push_back(vector("/animation/wind", {0, 0, 0}, kSpeed, "m/s: the whole cloud and its noise domain drift with it"));
    t.push_back(number("/animation/evolution", 0, closed(0, 1e3),
                       "rad/s: how fast the coarsest noise octave's gradients turn (flow noise); 0: frozen noise"));
}

Table makeTemplateTable()
{
    Table t;
    t.push_back(text("/$schema", Presence::Optional, "the schema, for editors; ignored"));
    t.push_back(version());
    t.push_back(text("/name", Presence::Optional, "default: the file's stem"));
    Key vs = number("/voxel_size", 0, above(0), "world units per voxel; --voxel-size overrides it (at least 1e-4 when baked)");
    t.push_back(says(with(vs, Presence::Required), "a finite number > 0"));
    t.push_back(number("/density_scale", 1, closed(1e-30, 1e30), "multiplies the density (eq. 2.49)"));
    t.push_back(object("/noise", "the microstructure (eq. 2.47)"));
    t.push_back(integer("/noise/seed", 0, kSeed, "selects the noise permutation"));
    Key space = required("/noise/space", ValueType::Enum, "ellipsoid: q = scale·P_i + c_i (the thesis); world: q = p / feature_size");
    space.presence = Presence::Defaulted;
    space.text = "ellipsoid";
    space.choices = {"ellipsoid", "world"};
    t.push_back(space);
    t.push_back(number("/noise/scale", 1, closed(1e-6, 1e6), "ellipsoid space: q = scale·P_i + c_i"));
    t.push_back(number("/noise/feature_size", 200, closed(1e-6, kMaxCoord), "world space: q = p / feature_size, world units"));
    t.push_back(says(integer("/noise/octaves", 0, closed(0, kMaxOctaves), "0: derived from the voxel size"),
                     "0 (derived from the voxel size) to " + std::to_string(kMaxOctaves) + " octaves"));
    t.push_back(object("/threshold", "the density threshold of eq. 2.48"));
    t.push_back(number("/threshold/boundary", 0.6, closed(0, 1e6), "t_B of eq. 2.48"));
    t.push_back(number("/threshold/falloff", 2, closed(0, 1000), "n of eq. 2.48"));
    t.push_back(array("/ellipsoids", Presence::Optional, 0, kMaxEllipsoids, "the macrostructure: ellipsoids (with meshes: at least one shape)"));
    t.push_back(object("/ellipsoids/*", "one ellipsoid, axis-aligned"));
    t.push_back(says(vec("/ellipsoids/*/center", 3, kCoordinate, Presence::Required, "world units"), kLengthWords));
    t.push_back(says(vec("/ellipsoids/*/radii", 3, above(0, kMaxCoord), Presence::Required, "world units, > 0"),
                     "a radius > 0 and at most 1e12 world units"));
    t.push_back(vector("/ellipsoids/*/velocity", {0, 0, 0}, kSpeed, "m/s: the centre moves by velocity·t"));
    t.push_back(vector("/ellipsoids/*/growth", {0, 0, 0}, kSpeed, "m/s: the radii change by growth·t"));
    t.push_back(array("/meshes", Presence::Optional, 0, kMaxTemplateMeshes, "the macrostructure: closed meshes (with ellipsoids: at least one shape)"));
    t.push_back(object("/meshes/*", "one closed mesh, OBJ or PLY"));
    t.push_back(text("/meshes/*/file", Presence::Required, "OBJ or PLY file, relative to the template file"));
    t.push_back(says(vector("/meshes/*/translate", {0, 0, 0}, kCoordinate, "world units: template space = translate + scale * file"), kLengthWords));
    t.push_back(number("/meshes/*/scale", 1, closed(1e-6, 1e6), "uniform scale of the file's coordinates"));
    t.push_back(object("/variation", "randomize by eq. 2.50-2.55; --seed overrides seed"));
    t.push_back(integer("/variation/seed", 1, kSeed, "variation seed"));
    t.push_back(number("/variation/position", 0.5, closed(0, 10), "centre factor of eq. 2.50-2.52"));
    t.push_back(number("/variation/radius", 0.1, closed(0, 0.9), "radius factor of eq. 2.53-2.55 (below 1: no radius reaches 0)"));
    t.push_back(boolean("/variation/connected", true,
                        "redraw a variation whose ellipsoids no longer overlap as the template's do; false: the plain eq. 2.50-2.55"));
    animation(t);
    return t;
}

Table makeSceneTable()
{
    Table t;
    t.push_back(text("/$schema", Presence::Optional, "the schema, for editors; ignored"));
    t.push_back(version());
    t.push_back(text("/name", Presence::Optional, "default: the file's stem"));
    t.push_back(says(with(number("/voxel_size", 0, above(0), "default: the smallest template voxel size"), Presence::Optional),
                     "a finite number > 0"));
    // The baker's sections.
    t.push_back(array("/clouds", Presence::Optional, 0, kMaxClouds, "placed templates"));
    t.push_back(object("/clouds/*", "one placed template"));
    t.push_back(text("/clouds/*/template", Presence::Required, "template file, relative to the scene file"));
    t.push_back(says(vector("/clouds/*/translate", {0, 0, 0}, kCoordinate, "world units"), kLengthWords));
    t.push_back(number("/clouds/*/scale", 1, closed(1e-6, 1e6), "uniform, about the template's origin"));
    t.push_back(number("/clouds/*/rotate_y", 0, closed(-1e6, 1e6), "degrees about +y, right-handed"));
    t.push_back(with(integer("/clouds/*/seed", 0, kSeed, "variation seed of this instance (eq. 2.50-2.55)"),
                     Presence::Optional));
    t.push_back(vector("/clouds/*/velocity", {0, 0, 0}, kSpeed, "m/s, world: the instance moves by velocity·t"));
    t.push_back(array("/fields", Presence::Optional, 0, kMaxFields, "fields of clouds"));
    t.push_back(object("/fields/*", "clouds placed by seeded dart throwing"));
    t.push_back(text("/fields/*/template", Presence::Required, "template file, relative to the scene file"));
    t.push_back(with(integer("/fields/*/count", 1, closed(1, kMaxFieldCount), "clouds in the field"), Presence::Required));
    Key area = object("/fields/*/area", "the x/z rectangle");
    area.presence = Presence::Required;
    t.push_back(area);
    t.push_back(vec("/fields/*/area/min", 2, kCoordinate, Presence::Required, "[x, z]"));
    t.push_back(vec("/fields/*/area/max", 2, kCoordinate, Presence::Required, "[x, z], not below min"));
    t.push_back(number("/fields/*/altitude", 0, kCoordinate, "y offset of every cloud"));
    t.push_back(number("/fields/*/min_spacing", 0, closed(0, kMaxCoord), "centre to centre in x/z"));
    t.push_back(vector("/fields/*/scale", {1, 1}, closed(1e-6, 1e6), "[lo, hi] of the uniform scale"));
    t.push_back(integer("/fields/*/seed", 0, kSeed, "placement seed"));
    animation(t);
    // The renderer's sections.
    t.push_back(object("/camera", "a pinhole camera; without position it frames the grid from the +z side"));
    t.push_back(vec("/camera/position", 3, kCoordinate, Presence::Optional, "default: framed from the +z side"));
    t.push_back(vec("/camera/look_at", 3, kCoordinate, Presence::Optional, "default: the centre of the grid's active box"));
    t.push_back(vector("/camera/up", {0, 1, 0}, kCoordinate, "up vector"));
    t.push_back(number("/camera/fov", 30, open(0, 180), "vertical field of view, degrees"));
    Key res = vector("/camera/resolution", {540, 360}, closed(1, kMaxImageSide), "[width, height], pixels");
    res.integral = true;
    t.push_back(res);
    t.push_back(number("/camera/shutter", 0, closed(0, kMaxShutterFrames),
                       "motion blur from the grid's velocity: the shutter's length in frames, centred on the frame (0: none)"));
    t.push_back(object("/sun", "the sun"));
    t.push_back(vector("/sun/direction", {0.3, 1.0, 0.4}, kCoordinate, "towards the sun, y-up; not zero"));
    t.push_back(vector("/sun/color", {1.0, 0.97, 0.9}, kColour, "linear RGB"));
    t.push_back(number("/sun/strength", 4.0, closed(0, 1e6), "irradiance, as Blender's Sun lamp"));
    t.push_back(object("/background", "a sky gradient (zenith, horizon) or a constant color"));
    t.push_back(vector("/background/zenith", {0.16, 0.34, 0.72}, kColour, "sky colour straight up, linear RGB"));
    t.push_back(vector("/background/horizon", {0.58, 0.70, 0.88}, kColour, "sky colour at and below the horizon"));
    t.push_back(vec("/background/color", 3, kColour, Presence::Optional, "a constant background instead of the gradient"));
    t.push_back(object("/shading", "the ontogenetic shading model (eq. 3.16-3.20)"));
    t.push_back(number("/shading/kappa", 0.01, closed(0, 1e12), "extinction per metre per unit density (eq. 3.17)"));
    hermite(t, "/shading/k_bg", 1.0, 0.0, -1.0, -1.0, "background weight");
    hermite(t, "/shading/k_c", 0.0, 0.8, 2.0, 0.0, "sunlit-colour weight");
    hermite(t, "/shading/k_s", 0.0, 0.2, 0.0, 0.6, "shadow-colour weight");
    t.push_back(vector("/shading/I_c", {1.0, 1.0, 1.0}, kColour, "sunlit cloud colour"));
    t.push_back(vector("/shading/I_s", {0.55, 0.60, 0.70}, kColour, "shadowed cloud colour"));
    t.push_back(vector("/shading/I_l", {0.42, 0.45, 0.52}, kColour, "base-shadow colour (eq. 3.19)"));
    t.push_back(number("/shading/a_k", 0.8, closed(0, 1e6), "base-shadow strength (eq. 3.19)"));
    t.push_back(number("/shading/a_e", 3.0, closed(0, 1e6), "base-shadow exponent (eq. 3.20)"));
    // Light: the light pass, cast shadows, the physical model.
    t.push_back(choice("/shading/model", "ontogenetic", {"ontogenetic", "physical", "reference"},
                       "ontogenetic: Taxén's eq. 3.16-3.20; physical: the sun single-scattered and a multiple-scattering light field (section 3.1.1 optics); "
                       "reference: the same optics by unbiased volumetric path tracing"));
    t.push_back(integer("/shading/spp", 64, closed(1, kMaxReferenceSpp), "reference: samples per pixel of the path tracer"));
    t.push_back(boolean("/shading/cast_shadows", true, "ontogenetic: darken by the sun transmittance of the light pass"));
    t.push_back(vector("/shading/cast_shadow_color", {0.36, 0.40, 0.50}, kColour, "colour a fully shadowed cloud takes"));
    t.push_back(number("/shading/cast_shadow_strength", 0.75, closed(0, 1), "0: no cast shadow, 1: full"));
    t.push_back(choice("/shading/cast_shadow_mode", "mean", {"mean", "boundary"},
                       "ontogenetic: a ray's sun transmittance, the opacity-weighted mean along it or at the cloud boundary where it enters (chapter 5)"));
    t.push_back(number("/shading/albedo", 0.99, closed(0, 1), "physical: single-scattering albedo"));
    t.push_back(number("/shading/anisotropy_u", 0.75, closed(0, 0.99), "physical: u of eq. 3.14-3.15 (g = 0.69 at 0.75)"));
    t.push_back(choice("/shading/phase", "henyey_greenstein", {"henyey_greenstein", "cornette_shanks"},
                       "physical: phase function with g from eq. 3.14-3.15 (Cornette-Shanks is eq. 3.13)"));
    t.push_back(number("/shading/exposure", 0, closed(-20, 20), "physical, reference: PNG exposure in stops before the tone curve"));
    // The sea (Mastin et al. 1987: Pierson-Moskowitz spectrum, FFT synthesis; render/ocean.h).
    t.push_back(object("/ocean", "a spectral-synthesis sea; absent: none (--ocean adds one with every default)"));
    t.push_back(says(number("/ocean/altitude", 0, kCoordinate, "height of the mean sea surface, metres (y)"), kLengthWords));
    t.push_back(number("/ocean/wind_speed", 7, closed(0, 60), "U of the Pierson-Moskowitz spectrum, m/s; 0: a mirror-flat sea"));
    t.push_back(vector("/ocean/wind_direction", {1, 0}, kCoordinate, "[x, z] the wind blows towards; not zero"));
    t.push_back(integer("/ocean/seed", 0, kSeed, "the white noise of the synthesis"));
    t.push_back(number("/ocean/patch_size", 0, closed(0, 1e6), "side of the periodic height-field tile, metres; 0: 30 U^2/g"));
    t.push_back(integer("/ocean/resolution", 512, closed(2, 65536), "samples per side of the tile, a power of two"));
    t.push_back(vector("/ocean/color", {0.004, 0.018, 0.030}, kColour, "deep-water colour, linear RGB"));
    t.push_back(number("/ocean/visibility", 120000, closed(0, 1e12), "aerial perspective: distance at which contrast falls to 2 %, metres; 0: no haze"));
    return t;
}

// Range ends as people write them: 1e-30, 0.0001, 1e12, 65536.
std::string shortNumber(double v)
{
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    std::string s = buf;
    const auto e = s.find("e+");
    if (e != std::string::npos) s.erase(e + 1, 1);  // 1e+12 -> 1e12
    return s;
}

std::string exactNumber(double v)
{
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}

std::string jsonString(const std::string& s)
{
    std::string out = "\"";
    for (char c : s) {
        if (c == '"' || c == '\\') out += '\\';
        out += c;
    }
    return out + "\"";
}

const char* typeName(ValueType t)
{
    switch (t) {
    case ValueType::Integer: return "integer";
    case ValueType::Number: return "number";
    case ValueType::Boolean: return "boolean";
    case ValueType::String: return "string";
    case ValueType::Enum: return "enum";
    case ValueType::Vector: return "vector";
    case ValueType::Object: return "object";
    case ValueType::Array: return "array";
    }
    return "?";
}

std::string jsonNumber(double v) { return std::isfinite(v) ? exactNumber(v) : "null"; }

} // namespace

std::string Range::describe(bool integral) const
{
    const char* what = integral ? "an integer" : "a number";
    const bool loFinite = std::isfinite(lo), hiFinite = std::isfinite(hi);
    if (loFinite && hiFinite && lo == hi) return std::string("exactly ") + shortNumber(lo);
    if (loFinite && hiFinite)
        return std::string(what) + " in " + (loOpen ? "(" : "[") + shortNumber(lo) + ", " + shortNumber(hi) + (hiOpen ? ")" : "]");
    if (loFinite) return std::string(what) + (loOpen ? " > " : " >= ") + shortNumber(lo);
    if (hiFinite) return std::string(what) + (hiOpen ? " < " : " <= ") + shortNumber(hi);
    return std::string("a finite ") + (integral ? "integer" : "number");
}

const Table& templateTable()
{
    static const Table t = makeTemplateTable();
    return t;
}

const Table& sceneTable()
{
    static const Table t = makeSceneTable();
    return t;
}

const Key* findKey(const Table& table, const std::string& pattern)
{
    for (const Key& k : table)
        if (k.pointer == pattern) return &k;
    return nullptr;
}

std::vector<std::string> childKeys(const Table& table, const std::string& pattern)
{
    std::vector<std::string> out;
    const std::string prefix = pattern + "/";
    for (const Key& k : table)
        if (k.pointer.compare(0, prefix.size(), prefix) == 0 && k.pointer.find('/', prefix.size()) == std::string::npos)
            out.push_back(k.pointer.substr(prefix.size()));
    return out;
}

std::string tableJson(const Table& table)
{
    std::string out = "[\n";
    for (size_t i = 0; i < table.size(); ++i) {
        const Key& k = table[i];
        out += "  {\"pointer\": " + jsonString(k.pointer) + ", \"type\": \"" + typeName(k.type) + "\", \"presence\": \"" +
               (k.presence == Presence::Required ? "required" : k.presence == Presence::Defaulted ? "defaulted" : "optional") +
               "\"";
        if (k.type == ValueType::Vector) out += ", \"components\": " + std::to_string(k.components);
        out += std::string(", \"integral\": ") + (k.integral ? "true" : "false");
        if (k.type != ValueType::Object && k.type != ValueType::String && k.type != ValueType::Enum &&
            k.type != ValueType::Boolean) {
            out += ", \"min\": " + jsonNumber(k.range.lo) + ", \"max\": " + jsonNumber(k.range.hi);
            out += std::string(", \"min_open\": ") + (k.range.loOpen ? "true" : "false") +
                   ", \"max_open\": " + (k.range.hiOpen ? "true" : "false");
        }
        if (!k.choices.empty()) {
            out += ", \"choices\": [";
            for (size_t c = 0; c < k.choices.size(); ++c) out += (c ? ", " : "") + jsonString(k.choices[c]);
            out += "]";
        }
        if (k.hasDefault()) {
            if (!k.text.empty()) out += ", \"default\": " + jsonString(k.text);
            else if (k.type == ValueType::Boolean) out += std::string(", \"default\": ") + (k.number[0] != 0 ? "true" : "false");
            else if (k.type == ValueType::Vector) {
                out += ", \"default\": [";
                for (size_t c = 0; c < k.number.size(); ++c) out += (c ? ", " : "") + jsonNumber(k.number[c]);
                out += "]";
            } else out += ", \"default\": " + jsonNumber(k.number[0]);
        }
        out += i + 1 < table.size() ? "},\n" : "}\n";
    }
    return out + "]\n";
}

} // namespace cloudbake::format
