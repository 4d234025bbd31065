// Template format v1: JSON → Template, through the key table.
#include "cloudbake/format/template.h"

#include "cloudbake/format/mesh.h"
#include "cloudbake/format/reader.h"

#include "cloudbake/error.h"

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
    return root.kind == json::Kind::Object && (root.find("ellipsoids") != nullptr || root.find("meshes") != nullptr);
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
    // Each space has one frequency key: the other one would change nothing, so it is refused.
    if (t.noise.space == NoiseSpace::World && n.has("scale"))
        n.failAt("scale", "found \"scale\" in world space, where it means nothing (world-space noise is "
                          "q = p / feature_size); did you mean \"feature_size\"? (or \"space\": \"ellipsoid\", "
                          "where q = scale·P_i + c_i)");
    if (t.noise.space == NoiseSpace::Ellipsoid && n.has("feature_size"))
        n.failAt("feature_size", "found \"feature_size\" in ellipsoid space, where it means nothing (eq. 2.47's "
                                 "q = scale·P_i + c_i); did you mean \"scale\"? (or \"space\": \"world\", "
                                 "where q = p / feature_size)");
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
    const auto slash = file.find_last_of('/');
    const std::string folder = slash == std::string::npos ? "" : file.substr(0, slash + 1);
    for (Section& m : r.items("meshes")) {
        MeshShape ms;
        ms.file = m.string("file");
        ms.fileRef = m.ref("file");
        if (ms.file.empty()) m.failAt("file", "found \"\", expected a mesh file (OBJ or PLY), relative to the template");
        ms.path = ms.file[0] == '/' || file == json::kStdinName ? ms.file : folder + ms.file;
        ms.translate = m.vec3("translate");
        ms.scale = m.number("scale");
        m.finish();
        t.meshes.push_back(ms);
    }

    t.variation.present = r.has("variation");
    Section v = r.object("variation");
    t.variation.seed = v.integer("seed");
    t.variation.position = v.number("position");
    t.variation.radius = v.number("radius");
    t.variation.connected = v.boolean("connected");
    v.finish();

    t.animation = readAnimation(r);
    r.finish();
    // At least one shape: ellipsoids, meshes or both.
    if (t.ellipsoids.empty() && t.meshes.empty()) {
        const char* expected = ", expected at least 1 item (or a non-empty \"meshes\" array: a template needs a shape)";
        if (r.has("ellipsoids")) r.failAt("ellipsoids", std::string("found an empty array") + expected);
        if (r.has("meshes"))
            r.failAt("meshes", "found an empty array, expected at least 1 item (or a non-empty \"ellipsoids\" array: a "
                               "template needs a shape)");
        r.failHere("missing required field \"ellipsoids\" (or \"meshes\"), expected an array of the cloud's shapes");
    }
    return t;
}

void loadMeshes(Template& t)
{
    for (MeshShape& m : t.meshes) {
        if (m.geometry) continue;
        try {
            m.geometry = std::make_shared<const MeshGeometry>(readMesh(m.path));
        } catch (const Error& e) {
            try {
                m.fileRef.fail(std::string("bad mesh: ") + e.what());
            } catch (const Error& located) {
                throw Error(ExitCode::Input, located.what());
            }
        }
    }
}

} // namespace cloudbake::format
