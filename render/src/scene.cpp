#include "cloudbake/render/scene.h"

#include "cloudbake/error.h"
#include "cloudbake/json.h"

#include <cmath>

namespace cloudbake::render {

namespace {

Vec3 toVec(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }
std::array<double, 3> toArr(const Vec3& v) { return {v.x, v.y, v.z}; }

Vec3 colour(json::ObjectReader& r, const char* key, const Vec3& fallback)
{
    const Vec3 c = toVec(r.vec3(key, toArr(fallback)));
    for (int i = 0; i < 3; ++i)
        if (!(c[i] >= 0) || !std::isfinite(c[i])) r.failAt(key, "found a negative or non-finite component, expected colour components >= 0");
    return c;
}

Hermite hermite(json::ObjectReader& parent, const char* key, const Hermite& fallback)
{
    if (!parent.has(key)) return fallback;
    json::ObjectReader r = parent.object(key);
    Hermite h;
    h.p0 = r.number("p0", fallback.p0);
    h.p1 = r.number("p1", fallback.p1);
    h.r0 = r.number("r0", fallback.r0);
    h.r1 = r.number("r1", fallback.r1);
    r.finish();
    return h;
}

} // namespace

RenderScene parseScene(const std::string& text, const std::string& filename)
{
    const json::Value root = json::parse(text, filename);
    if (root.kind != json::Kind::Object) json::fail(filename, root.loc, "", "found " + root.describe() + ", expected a scene object");
    if (root.find("ellipsoids"))
        json::fail(filename, root.loc, "", "found a cloudbake template (it has \"ellipsoids\"), expected a scene file with camera, sun, "
                                           "background or shading (see docs/CONVENTIONS.md)");
    json::ObjectReader r(filename, root, "");
    const int64_t version = r.requireInteger("cloudbake");
    if (version != 1) r.failAt("cloudbake", "found format version " + std::to_string(version) + ", expected 1");
    r.allow({"clouds", "fields", "voxel_size", "name"});
    RenderScene s;
    if (r.has("camera")) {
        json::ObjectReader c = r.object("camera");
        if (c.has("position")) s.camera.position = toVec(c.requireVec3("position"));
        if (c.has("look_at")) s.camera.lookAt = toVec(c.requireVec3("look_at"));
        s.camera.up = toVec(c.vec3("up", toArr(s.camera.up)));
        s.camera.fovDeg = c.number("fov", s.camera.fovDeg);
        c.checkRange("fov", s.camera.fovDeg, 1e-6, 179.999);
        if (c.has("resolution")) {
            const auto res = c.requireVec2("resolution");
            for (double v : res)
                if (!(v >= 1 && v <= 65536 && v == std::floor(v)))
                    c.failAt("resolution", "found " + std::to_string(v) + ", expected whole pixel counts in 1..65536");
            s.camera.width = int(res[0]);
            s.camera.height = int(res[1]);
        }
        c.finish();
    }
    if (r.has("sun")) {
        json::ObjectReader c = r.object("sun");
        s.sun.direction = toVec(c.vec3("direction", toArr(s.sun.direction)));
        if (!(length(s.sun.direction) > 0)) c.failAt("direction", "found a zero vector, expected a direction towards the sun");
        s.sun.color = colour(c, "color", s.sun.color);
        s.sun.strength = c.number("strength", s.sun.strength);
        c.checkRange("strength", s.sun.strength, 0, 1e6);
        c.finish();
    }
    if (r.has("background")) {
        json::ObjectReader c = r.object("background");
        if (c.has("color")) {
            if (c.has("zenith") || c.has("horizon")) c.failAt("color", "found both a constant colour and a gradient, expected one of them");
            s.background.gradient = false;
            s.background.color = colour(c, "color", s.background.color);
        } else {
            s.background.zenith = colour(c, "zenith", s.background.zenith);
            s.background.horizon = colour(c, "horizon", s.background.horizon);
        }
        c.finish();
    }
    if (r.has("shading")) {
        json::ObjectReader c = r.object("shading");
        ShadingParams& p = s.shading;
        p.kappa = c.number("kappa", p.kappa);
        c.checkRange("kappa", p.kappa, 0, 1e12);
        p.k_bg = hermite(c, "k_bg", p.k_bg);
        p.k_c = hermite(c, "k_c", p.k_c);
        p.k_s = hermite(c, "k_s", p.k_s);
        p.I_c = colour(c, "I_c", p.I_c);
        p.I_s = colour(c, "I_s", p.I_s);
        p.I_l = colour(c, "I_l", p.I_l);
        p.a_k = c.number("a_k", p.a_k);
        c.checkRange("a_k", p.a_k, 0, 1e6);
        p.a_e = c.number("a_e", p.a_e);
        c.checkRange("a_e", p.a_e, 0, 1e6);
        c.finish();
    }
    r.finish();
    return s;
}

RenderScene readScene(const std::string& path) { return parseScene(json::readFile(path), path); }

} // namespace cloudbake::render
