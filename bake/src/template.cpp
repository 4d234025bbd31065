// Template format v1 (SPEC §4): JSON → Template, with located errors.
#include "cloudbake/bake/template.h"

#include "cloudbake/error.h"

#include <cmath>
#include <cstdio>

namespace cloudbake::bake {

void SourceRef::fail(const std::string& message) const
{
    if (!flag.empty()) throwUsage(flag + ": " + message);
    json::fail(file, loc, pointer.empty() ? "/" : pointer, message);
}

SourceRef sourceRefOf(const json::ObjectReader& r, const std::string& key)
{
    SourceRef ref;
    ref.file = r.file();
    const json::Value* v = r.value().find(key);
    ref.loc = v ? v->loc : r.value().loc;
    ref.pointer = r.childPointer(key);
    return ref;
}

std::string fileStem(const std::string& path)
{
    const auto slash = path.find_last_of('/');
    std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
    const auto dot = base.find_last_of('.');
    if (dot != std::string::npos && dot > 0) base.erase(dot);
    return base;
}

bool isTemplateDocument(const json::Value& root)
{
    return root.kind == json::Kind::Object && root.find("ellipsoids") != nullptr;
}

namespace {

// A number as the file wrote it ("1e300", not "1.0000000000000001e+300").
std::string found(const json::Value& v)
{
    if (v.kind == json::Kind::Number && !v.text.empty()) return v.text;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g", v.number);
    return buf;
}

// Range check that quotes the number as written.
void checkIn(json::ObjectReader& r, const std::string& key, double v, double lo, double hi, const char* expected)
{
    if (v >= lo && v <= hi) return;
    const json::Value* val = r.value().find(key);
    r.failAt(key, "found " + (val ? found(*val) : std::string("?")) + ", expected " + expected);
}


// A located vec3 member whose items must each satisfy a predicate.
Vec3 readVec3(json::ObjectReader& r, const std::string& key, bool positive)
{
    const Vec3 v = r.requireVec3(key);
    const json::Value& arr = *r.value().find(key);
    for (size_t k = 0; k < 3; ++k) {
        const std::string p = r.childPointer(key) + "/" + std::to_string(k);
        const double x = v[k];
        const std::string f = found(arr.items[k]);
        if (!std::isfinite(x)) json::fail(r.file(), arr.items[k].loc, p, "found " + f + ", expected a finite number");
        if (positive && !(x > 0.0)) json::fail(r.file(), arr.items[k].loc, p, "found " + f + ", expected a radius > 0");
        if (std::fabs(x) > kMaxCoordinate)
            json::fail(r.file(), arr.items[k].loc, p, "found " + f + ", expected a length within ±1e12 world units");
    }
    return v;
}

} // namespace

Template parseTemplate(const json::Value& root, const std::string& file)
{
    json::ObjectReader r(file, root, "");
    Template t;
    t.path = file;

    // Format version first: a newer file should say so before anything else fails.
    const int64_t version = r.requireInteger("cloudbake");
    if (version != 1)
        r.failAt("cloudbake", "found format version " + std::to_string(version) +
                                  ", expected 1 (the only version this cloudbake reads)");
    r.allow({"$schema"});

    t.name = r.string("name", fileStem(file));

    t.voxel_size = r.requireNumber("voxel_size");
    r.checkPositive("voxel_size", t.voxel_size);
    t.voxelSizeRef = sourceRefOf(r, "voxel_size");

    t.density_scale = r.number("density_scale", 1.0);
    // ρ ≤ density_scale · 2 (the Turbulence bound); keep it comfortably inside float range.
    checkIn(r, "density_scale", t.density_scale, 1e-30, 1e30, "a number in [1e-30, 1e30]");

    if (r.has("noise")) {
        json::ObjectReader n = r.object("noise");
        t.noise.seed = n.integer("seed", 0);
        const std::string space = n.string("space", "ellipsoid");
        if (space == "ellipsoid") t.noise.space = NoiseSpace::Ellipsoid;
        else if (space == "world") t.noise.space = NoiseSpace::World;
        else n.failAt("space", "found \"" + space + "\", expected \"ellipsoid\" or \"world\"");
        t.noise.scale = n.number("scale", 1.0);
        checkIn(n, "scale", t.noise.scale, 1e-6, 1e6, "a number in [1e-6, 1e6]");
        t.noise.feature_size = n.number("feature_size", 200.0);
        checkIn(n, "feature_size", t.noise.feature_size, 1e-6, kMaxCoordinate, "a length in [1e-6, 1e12]");
        const int64_t octaves = n.integer("octaves", 0);
        if (octaves < 0 || octaves > kMaxOctaves)
            n.failAt("octaves", "found " + std::to_string(octaves) + ", expected 0 (derived from the voxel size) to " +
                                    std::to_string(kMaxOctaves) + " octaves");
        t.noise.octaves = int(octaves);
        n.finish();
    }

    if (r.has("threshold")) {
        json::ObjectReader th = r.object("threshold");
        t.threshold.boundary = th.number("boundary", 0.6);
        checkIn(th, "boundary", t.threshold.boundary, 0.0, 1e6, "t_B in [0, 1e6]");
        t.threshold.falloff = th.number("falloff", 2.0);
        checkIn(th, "falloff", t.threshold.falloff, 0.0, 1000.0, "n in [0, 1000]");
        th.finish();
    }

    const std::vector<json::Value>& list = r.requireArray("ellipsoids");
    if (list.empty()) r.failAt("ellipsoids", "found an empty array, expected at least one ellipsoid");
    if (list.size() > 100000)
        r.failAt("ellipsoids", "found " + std::to_string(list.size()) + " ellipsoids, expected at most 100000");
    t.ellipsoids.reserve(list.size());
    for (size_t i = 0; i < list.size(); ++i) {
        json::ObjectReader e(file, list[i], r.childPointer("ellipsoids") + "/" + std::to_string(i));
        Ellipsoid el;
        el.center = readVec3(e, "center", false);
        el.radii = readVec3(e, "radii", true);
        e.finish();
        t.ellipsoids.push_back(el);
    }

    if (r.has("variation")) {
        json::ObjectReader v = r.object("variation");
        t.variation.present = true;
        t.variation.seed = v.integer("seed", 1);
        t.variation.position = v.number("position", 0.5);
        checkIn(v, "position", t.variation.position, 0.0, 10.0, "a factor in [0, 10]");
        // A radius factor of 1 could shrink a radius to 0 (eq. 2.53): stay below.
        t.variation.radius = v.number("radius", 0.1);
        checkIn(v, "radius", t.variation.radius, 0.0, 0.9, "a factor in [0, 0.9]");
        v.finish();
    }

    r.finish();
    return t;
}

} // namespace cloudbake::bake
