#include "cloudbake/format/dump.h"

#include "cloudbake/strings.h"

#include <cmath>
#include <vector>

namespace cloudbake::format {
namespace {

// A small pretty-printing JSON writer: one member per line, numbers as short as exact.
class Writer {
public:
    void open(const char* key) { member(key); mOut += "{"; mFirst.push_back(true); }
    void close() { end('}'); }
    void openArray(const char* key) { member(key); mOut += "["; mFirst.push_back(true); }
    void closeArray() { end(']'); }
    void openItem() { member(nullptr); mOut += "{"; mFirst.push_back(true); }
    void number(const char* key, double v) { member(key); mOut += std::isfinite(v) ? formatNumber(v) : "null"; }
    void integer(const char* key, int64_t v) { member(key); mOut += std::to_string(v); }
    void boolean(const char* key, bool v) { member(key); mOut += v ? "true" : "false"; }
    void text(const char* key, const std::string& s)
    {
        member(key);
        quote(s);
    }
    void vec(const char* key, const Vec3& v) { numbers(key, {v.x, v.y, v.z}); }
    void numbers(const char* key, const std::vector<double>& v)
    {
        member(key);
        mOut += "[";
        for (size_t i = 0; i < v.size(); ++i) mOut += (i ? ", " : "") + formatNumber(v[i]);
        mOut += "]";
    }
    std::string finish() { return mOut + "\n"; }

private:
    void member(const char* key)
    {
        if (!mFirst.empty()) {
            if (!mFirst.back()) mOut += ",";
            mFirst.back() = false;
            mOut += "\n" + std::string(2 * mFirst.size(), ' ');
        }
        if (key) {
            quote(key);
            mOut += ": ";
        }
    }
    void end(char c)
    {
        const bool empty = mFirst.back();
        mFirst.pop_back();
        if (!empty) mOut += "\n" + std::string(2 * mFirst.size(), ' ');
        mOut += c;
    }
    void quote(const std::string& s)
    {
        mOut += '"';
        for (unsigned char c : s) {
            if (c == '"' || c == '\\') mOut += '\\';
            if (c < 0x20) {
                char buf[8];
                std::snprintf(buf, sizeof buf, "\\u%04x", c);
                mOut += buf;
            } else mOut += char(c);
        }
        mOut += '"';
    }
    std::string mOut;
    std::vector<bool> mFirst;
};

void hermite(Writer& w, const char* key, const Hermite& h)
{
    w.open(key);
    w.number("p0", h.p0);
    w.number("p1", h.p1);
    w.number("r0", h.r0);
    w.number("r1", h.r1);
    w.close();
}

// Printed only when the file has one: absent means a still grid, and printing the defaults
// would animate it.
void animation(Writer& w, const Animation& a)
{
    if (!a.present) return;
    w.open("animation");
    w.numbers("frames", {double(a.first), double(a.last)});
    w.number("fps", a.fps);
    w.vec("wind", a.wind);
    w.number("evolution", a.evolution);
    w.close();
}

} // namespace

std::string toJson(const Template& t)
{
    Writer w;
    w.open(nullptr);
    w.integer("cloudbake", 1);
    w.text("name", t.name);
    w.number("voxel_size", t.voxel_size);
    w.number("density_scale", t.density_scale);
    w.open("noise");
    w.integer("seed", t.noise.seed);
    w.text("space", t.noise.space == NoiseSpace::World ? "world" : "ellipsoid");
    // Each space has its own frequency key; the other one is refused there, so not printed.
    if (t.noise.space == NoiseSpace::Ellipsoid) w.number("scale", t.noise.scale);
    else w.number("feature_size", t.noise.feature_size);
    w.integer("octaves", t.noise.octaves);
    w.close();
    w.open("threshold");
    w.number("boundary", t.threshold.boundary);
    w.number("falloff", t.threshold.falloff);
    w.close();
    if (!t.ellipsoids.empty() || t.meshes.empty()) {  // a mesh-only template has none
        w.openArray("ellipsoids");
        for (const Ellipsoid& e : t.ellipsoids) {
            w.openItem();
            w.vec("center", e.center);
            w.vec("radii", e.radii);
            w.vec("velocity", e.velocity);
            w.vec("growth", e.growth);
            w.close();
        }
        w.closeArray();
    }
    if (!t.meshes.empty()) {
        w.openArray("meshes");
        for (const MeshShape& m : t.meshes) {
            w.openItem();
            w.text("file", m.file);  // as written: the printout reads back beside the template
            w.vec("translate", m.translate);
            w.number("scale", m.scale);
            w.close();
        }
        w.closeArray();
    }
    if (t.variation.present) {  // absent means "not varied": printing the defaults would vary it
        w.open("variation");
        w.integer("seed", t.variation.seed);
        w.number("position", t.variation.position);
        w.number("radius", t.variation.radius);
        w.boolean("connected", t.variation.connected);
        w.close();
    }
    animation(w, t.animation);
    w.close();
    return w.finish();
}

std::string toJson(const Scene& s, SceneParts parts)
{
    Writer w;
    w.open(nullptr);
    if (parts == SceneParts::All) {
        w.integer("cloudbake", 1);
        w.text("name", s.name);
        if (s.voxel_size) w.number("voxel_size", *s.voxel_size);
        w.openArray("clouds");
        for (const CloudPlacement& c : s.clouds) {
            w.openItem();
            w.text("template", c.templatePath);
            w.vec("translate", c.translate);
            w.number("scale", c.scale);
            w.number("rotate_y", c.rotate_y);
            if (c.seed) w.integer("seed", *c.seed);
            w.vec("velocity", c.velocity);
            w.close();
        }
        w.closeArray();
        w.openArray("fields");
        for (const FieldSpec& f : s.fields) {
            w.openItem();
            w.text("template", f.templatePath);
            w.integer("count", f.count);
            w.open("area");
            w.numbers("min", {f.areaMin[0], f.areaMin[1]});
            w.numbers("max", {f.areaMax[0], f.areaMax[1]});
            w.close();
            w.number("altitude", f.altitude);
            w.number("min_spacing", f.min_spacing);
            w.numbers("scale", {f.scaleLo, f.scaleHi});
            w.integer("seed", f.seed);
            w.close();
        }
        w.closeArray();
        animation(w, s.animation);
    }
    w.open("camera");
    if (s.camera.position) w.vec("position", *s.camera.position);
    if (s.camera.lookAt) w.vec("look_at", *s.camera.lookAt);
    w.vec("up", s.camera.up);
    w.number("fov", s.camera.fovDeg);
    w.numbers("resolution", {double(s.camera.width), double(s.camera.height)});
    w.number("shutter", s.camera.shutter);
    w.close();
    w.open("sun");
    w.vec("direction", s.sun.direction);
    w.vec("color", s.sun.color);
    w.number("strength", s.sun.strength);
    w.close();
    w.open("background");
    if (s.background.gradient) {
        w.vec("zenith", s.background.zenith);
        w.vec("horizon", s.background.horizon);
    } else {
        w.vec("color", s.background.color);  // a constant colour excludes the gradient
    }
    w.close();
    w.open("shading");
    w.number("kappa", s.shading.kappa);
    hermite(w, "k_bg", s.shading.k_bg);
    hermite(w, "k_c", s.shading.k_c);
    hermite(w, "k_s", s.shading.k_s);
    w.vec("I_c", s.shading.I_c);
    w.vec("I_s", s.shading.I_s);
    w.vec("I_l", s.shading.I_l);
    w.number("a_k", s.shading.a_k);
    w.number("a_e", s.shading.a_e);
    w.text("model", s.shading.model == ShadingModel::Physical    ? "physical"
                    : s.shading.model == ShadingModel::Reference ? "reference"
                                                                 : "ontogenetic");
    w.integer("spp", s.shading.spp);
    w.boolean("cast_shadows", s.shading.cast_shadows);
    w.vec("cast_shadow_color", s.shading.cast_shadow_color);
    w.number("cast_shadow_strength", s.shading.cast_shadow_strength);
    w.text("cast_shadow_mode", s.shading.cast_shadow_at_boundary ? "boundary" : "mean");
    w.number("albedo", s.shading.albedo);
    w.number("anisotropy_u", s.shading.anisotropy_u);
    w.text("phase", s.shading.phase == PhaseFunction::CornetteShanks ? "cornette_shanks" : "henyey_greenstein");
    w.number("exposure", s.shading.exposure);
    w.close();
    if (s.ocean) {  // absent means no sea: printing the defaults would add one
        const Ocean& o = *s.ocean;
        w.open("ocean");
        w.number("altitude", o.altitude);
        w.number("wind_speed", o.wind_speed);
        w.numbers("wind_direction", {o.windX, o.windZ});
        w.integer("seed", o.seed);
        w.number("patch_size", o.patch_size);
        w.integer("resolution", o.resolution);
        w.vec("color", o.color);
        w.number("visibility", o.visibility);
        w.close();
    }
    w.close();
    return w.finish();
}

} // namespace cloudbake::format
