// Scene format v1: JSON → Scene, through the key table.
#include "cloudbake/format/scene.h"

#include "cloudbake/format/keys.h"
#include "cloudbake/format/reader.h"
#include "cloudbake/format/template.h"
#include "cloudbake/strings.h"

#include <cmath>

namespace cloudbake::format {
namespace {

Vec3 colour(Section& s, const char* key) { return s.vec3(key); }

Hermite hermite(Section& parent, const char* key)
{
    Section s = parent.object(key);
    Hermite h{s.number("p0"), s.number("p1"), s.number("r0"), s.number("r1")};
    s.finish();
    return h;
}

// The template an entry names, with where it stands (for "cannot read template" later).
void readTemplate(Section& entry, std::string& path, json::SourceRef& ref)
{
    path = entry.string("template");
    ref = entry.ref("template");
    if (path.empty()) ref.fail("found an empty string, expected a template file path");
}

void readClouds(Section& r, Scene& s)
{
    for (Section& c : r.items("clouds")) {
        CloudPlacement p;
        readTemplate(c, p.templatePath, p.templateRef);
        p.translate = c.vec3("translate");
        p.scale = c.number("scale");
        p.rotate_y = c.number("rotate_y");
        p.seed = c.optionalInteger("seed");
        p.velocity = c.vec3("velocity");
        c.finish();
        s.clouds.push_back(p);
    }
}

void readFields(Section& r, Scene& s)
{
    for (Section& f : r.items("fields")) {
        FieldSpec fs;
        readTemplate(f, fs.templatePath, fs.templateRef);
        fs.count = f.integer("count");
        fs.countRef = f.ref("count");
        Section area = f.object("area");
        const auto mn = area.vec2("min");
        const auto mx = area.vec2("max");
        for (int k = 0; k < 2; ++k)
            if (!(mx[size_t(k)] >= mn[size_t(k)]))
                area.failAt("max", "found max " + formatNumber(mx[size_t(k)]) + " below min " + formatNumber(mn[size_t(k)]) +
                                       ", expected max ≥ min for x and z");
        area.finish();
        fs.areaMin[0] = mn[0];
        fs.areaMin[1] = mn[1];
        fs.areaMax[0] = mx[0];
        fs.areaMax[1] = mx[1];
        fs.altitude = f.number("altitude");
        fs.min_spacing = f.number("min_spacing");
        const auto sc = f.vec2("scale");
        if (!(sc[0] <= sc[1]))
            f.failAt("scale", "found [" + formatNumber(sc[0]) + ", " + formatNumber(sc[1]) + "], expected [lo, hi] with lo ≤ hi");
        fs.scaleLo = sc[0];
        fs.scaleHi = sc[1];
        fs.seed = f.integer("seed");
        f.finish();
        s.fields.push_back(fs);
    }
}

void readCamera(Section& r, Scene& s)
{
    Section c = r.object("camera");
    CameraSettings& cam = s.camera;
    cam.position = c.optionalVec3("position");
    cam.lookAt = c.optionalVec3("look_at");
    cam.up = c.vec3("up");
    cam.fovDeg = c.number("fov");
    cam.shutter = c.number("shutter");
    const auto res = c.vec2("resolution");
    cam.width = int(res[0]);
    cam.height = int(res[1]);
    c.finish();
}

void readSun(Section& r, Scene& s)
{
    Section c = r.object("sun");
    s.sun.direction = c.vec3("direction");
    if (!(length(s.sun.direction) > 0)) c.failAt("direction", "found a zero vector, expected a direction towards the sun");
    s.sun.color = colour(c, "color");
    s.sun.strength = c.number("strength");
    c.finish();
}

void readBackground(Section& r, Scene& s)
{
    Section c = r.object("background");
    Background& b = s.background;
    b.zenith = colour(c, "zenith");
    b.horizon = colour(c, "horizon");
    const std::optional<Vec3> constant = c.optionalVec3("color");
    if (constant) {
        if (c.has("zenith") || c.has("horizon"))
            c.failAt("color", "found both a constant colour and a gradient, expected one of them");
        b.gradient = false;
        b.color = *constant;
    } else {
        b.gradient = true;
        b.color = b.horizon;
    }
    c.finish();
}

void readShading(Section& r, Scene& s)
{
    Section c = r.object("shading");
    Shading& p = s.shading;
    p.kappaGiven = c.has("kappa");
    p.kappa = c.number("kappa");
    p.k_bg = hermite(c, "k_bg");
    p.k_c = hermite(c, "k_c");
    p.k_s = hermite(c, "k_s");
    p.I_c = colour(c, "I_c");
    p.I_s = colour(c, "I_s");
    p.I_l = colour(c, "I_l");
    p.a_k = c.number("a_k");
    p.a_e = c.number("a_e");
    const std::string model = c.choice("model");
    p.model = model == "physical" ? ShadingModel::Physical : model == "reference" ? ShadingModel::Reference : ShadingModel::Ontogenetic;
    p.spp = int(c.integer("spp"));
    p.cast_shadows = c.boolean("cast_shadows");
    p.cast_shadow_color = colour(c, "cast_shadow_color");
    p.cast_shadow_strength = c.number("cast_shadow_strength");
    p.cast_shadow_at_boundary = c.choice("cast_shadow_mode") == "boundary";
    p.albedo = c.number("albedo");
    p.anisotropy_u = c.number("anisotropy_u");
    p.phase = c.choice("phase") == "cornette_shanks" ? PhaseFunction::CornetteShanks : PhaseFunction::HenyeyGreenstein;
    p.exposure = c.number("exposure");
    c.finish();
}

Ocean readOcean(Section& c)
{
    Ocean o;
    o.altitude = c.number("altitude");
    o.wind_speed = c.number("wind_speed");
    const auto w = c.vec2("wind_direction");
    if (!(std::hypot(w[0], w[1]) > 0)) c.failAt("wind_direction", "found [0, 0], expected a direction [x, z] the wind blows towards, not zero");
    o.windX = w[0];
    o.windZ = w[1];
    o.seed = c.integer("seed");
    o.patch_size = c.number("patch_size");
    const int64_t n = c.integer("resolution");
    if (n & (n - 1))
        c.failAt("resolution", "found " + std::to_string(n) + ", expected a power of two (2, 4, ..., 512, 1024, ...)");
    o.resolution = int(n);
    o.resolutionRef = c.ref("resolution");
    o.color = colour(c, "color");
    o.visibility = c.number("visibility");
    c.finish();
    return o;
}

void readOcean(Section& r, Scene& s)
{
    if (!r.has("ocean")) return;
    Section c = r.object("ocean");
    s.ocean = readOcean(c);
}

} // namespace

Scene parseScene(const json::Value& root, const std::string& file)
{
    if (root.kind != json::Kind::Object)
        json::fail(file, root.loc, "/", "found " + root.describe() + ", expected a scene object");
    if (isTemplateDocument(root))
        json::fail(file, root.loc, "/",
                   "found a cloudbake template (it has \"ellipsoids\" or \"meshes\"), expected a scene file (see docs/FORMATS.md)");
    Section r(sceneTable(), file, root, "", "");
    checkVersion(root, file);
    r.integer("cloudbake");
    r.string("$schema");
    Scene s;
    s.name = r.has("name") ? r.string("name") : fileStem(file);
    s.voxel_size = r.optionalNumber("voxel_size");
    if (s.voxel_size) s.voxelSizeRef = r.ref("voxel_size");
    readClouds(r, s);
    readFields(r, s);
    s.animation = readAnimation(r);
    readCamera(r, s);
    readSun(r, s);
    readBackground(r, s);
    readShading(r, s);
    readOcean(r, s);
    r.finish();
    return s;
}

Scene parseScene(const std::string& text, const std::string& file) { return parseScene(json::parse(text, file), file); }

Scene readScene(const std::string& path)
{
    return parseScene(json::readFile(path), path == json::kStdinPath ? json::kStdinName : path);
}

Scene defaultScene() { return parseScene(std::string("{\"cloudbake\": 1}"), "(defaults)"); }

Ocean defaultOcean() { return *parseScene(std::string("{\"cloudbake\": 1, \"ocean\": {}}"), "(defaults)").ocean; }

} // namespace cloudbake::format
