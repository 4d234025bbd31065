// Template format v1: JSON → Template, through the key table.
#include "cloudbake/format/template.h"

#include "cloudbake/format/reader.h"

namespace cloudbake::format {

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

void checkVersion(const json::Value& root, const std::string& file)
{
    json::ObjectReader r(file, root, "");
    const int64_t version = r.requireInteger("cloudbake");
    if (version != 1)
        r.failAt("cloudbake", "found format version " + std::to_string(version) +
                                  ", expected 1 (the only version this cloudbake reads)");
}

Animation readAnimation(Section& parent)
{
    Animation a;
    a.present = parent.has("animation");
    Section s = parent.object("animation");
    const auto frames = s.vec2("frames");
    a.first = int64_t(frames[0]);
    a.last = int64_t(frames[1]);
    a.framesRef = s.ref("frames");
    if (a.first > a.last)
        s.failAt("frames", "found [" + std::to_string(a.first) + ", " + std::to_string(a.last) +
                               "], expected [first, last] with first <= last");
    a.fps = s.number("fps");
    a.wind = s.vec3("wind");
    a.evolution = s.number("evolution");
    s.finish();
    return a;
}

Template parseTemplate(const json::Value& root, const std::string& file)
{
    Section r(templateTable(), file, root, "", "");
    checkVersion(root, file);
    r.integer("cloudbake");
    r.string("$schema");
    Template t;
    t.path = file;
    t.name = r.has("name") ? r.string("name") : fileStem(file);
    t.voxel_size = r.number("voxel_size");
    t.voxelSizeRef = r.ref("voxel_size");
    t.density_scale = r.number("density_scale");

    Section n = r.object("noise");
    t.noise.seed = n.integer("seed");
    t.noise.space = n.choice("space") == "world" ? NoiseSpace::World : NoiseSpace::Ellipsoid;
    t.noise.scale = n.number("scale");
    t.noise.feature_size = n.number("feature_size");
    t.noise.octaves = int(n.integer("octaves"));
    n.finish();

    Section th = r.object("threshold");
    t.threshold.boundary = th.number("boundary");
    t.threshold.falloff = th.number("falloff");
    th.finish();

    for (Section& e : r.items("ellipsoids")) {
        Ellipsoid el;
        el.center = e.vec3("center");
        el.radii = e.vec3("radii");
        el.velocity = e.vec3("velocity");
        el.growth = e.vec3("growth");
        e.finish();
        t.ellipsoids.push_back(el);
    }

    t.variation.present = r.has("variation");
    Section v = r.object("variation");
    t.variation.seed = v.integer("seed");
    t.variation.position = v.number("position");
    t.variation.radius = v.number("radius");
    v.finish();

    t.animation = readAnimation(r);
    r.finish();
    return t;
}

} // namespace cloudbake::format
