// Scenes and fields of clouds (docs/CONVENTIONS.md, scene format v1), and bake input.
#include "cloudbake/bake/scene.h"

#include "cloudbake/bake/variation.h"
#include "cloudbake/error.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <sys/stat.h>

namespace cloudbake::bake {
namespace {

// Largest template file a scene may reference (a scene is not a way to read /dev/zero).
constexpr long long kMaxTemplateBytes = 64ll << 20;

std::string folderOf(const std::string& path)
{
    const auto slash = path.find_last_of('/');
    if (slash == std::string::npos) return "";
    return path.substr(0, slash + 1);
}

std::string num(double v)
{
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}


void checkFiniteRange(const json::ObjectReader& r, const std::string& key, double v, double lo, double hi)
{
    r.checkRange(key, v, lo, hi);
}

void checkVec(json::ObjectReader& r, const std::string& key, const double* v, size_t n)
{
    const json::Value& arr = *r.value().find(key);
    for (size_t k = 0; k < n; ++k)
        if (!(std::fabs(v[k]) <= kMaxCoordinate))
            json::fail(r.file(), arr.items[k].loc, r.childPointer(key) + "/" + std::to_string(k),
                       "found " + num(v[k]) + ", expected a finite number within ±1e12");
}

// Loads each referenced template once, by its path relative to the scene's folder.
class TemplateLoader {
public:
    TemplateLoader(const std::string& sceneFile, Scene& scene, std::vector<std::string>& files)
        : mFolder(folderOf(sceneFile)), mScene(scene), mFiles(files)
    {
    }

    size_t load(json::ObjectReader& r, const std::string& key)
    {
        const std::string rel = r.requireString(key);
        const SourceRef at = sourceRefOf(r, key);
        if (rel.empty()) at.fail("found an empty string, expected a template file path");
        const std::string path = (!rel.empty() && rel[0] == '/') ? rel : mFolder + rel;
        auto it = mIndex.find(path);
        if (it != mIndex.end()) return it->second;

        // Read it: a missing file is an input error (exit 3), located in the scene.
        struct stat st;
        if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode) || st.st_size > kMaxTemplateBytes) {
            std::string why = ::stat(path.c_str(), &st) != 0 ? "no such file"
                              : !S_ISREG(st.st_mode)         ? "not a regular file"
                                                             : "larger than 64 MiB";
            try {
                at.fail("cannot read template '" + path + "': " + why);
            } catch (const Error& e) {
                throw Error(ExitCode::Input, e.what());
            }
        }
        std::string text;
        try {
            text = json::readFile(path);
        } catch (const Error& e) {
            try {
                at.fail(std::string("cannot read template: ") + e.what());
            } catch (const Error& located) {
                throw Error(ExitCode::Input, located.what());
            }
        }
        const json::Value root = json::parse(text, path);
        if (!isTemplateDocument(root))
            at.fail("'" + path + "' is not a template (it has no \"ellipsoids\"); scenes cannot nest");
        mScene.templates.push_back(parseTemplate(root, path));
        mFiles.push_back(path);
        mIndex[path] = mScene.templates.size() - 1;
        return mScene.templates.size() - 1;
    }

private:
    std::string mFolder;
    Scene& mScene;
    std::vector<std::string>& mFiles;
    std::map<std::string, size_t> mIndex;
};

Scene parseScene(const json::Value& root, const std::string& file, std::vector<std::string>& files)
{
    json::ObjectReader r(file, root, "");
    Scene s;
    const int64_t version = r.requireInteger("cloudbake");
    if (version != 1)
        r.failAt("cloudbake", "found format version " + std::to_string(version) +
                                  ", expected 1 (the only version this cloudbake reads)");
    r.allow({"$schema", "camera", "sun", "background", "shading"});
    s.name = r.string("name", fileStem(file));
    if (r.has("voxel_size")) {
        const double vs = r.requireNumber("voxel_size");
        r.checkPositive("voxel_size", vs);
        s.voxel_size = vs;
        s.voxelSizeRef = sourceRefOf(r, "voxel_size");
    }
    TemplateLoader loader(file, s, files);

    if (r.has("clouds")) {
        const auto& list = r.requireArray("clouds");
        if (list.size() > size_t(kMaxFieldCount) * 10)
            r.failAt("clouds", "found " + std::to_string(list.size()) + " clouds, expected at most 10000");
        for (size_t i = 0; i < list.size(); ++i) {
            json::ObjectReader c(file, list[i], r.childPointer("clouds") + "/" + std::to_string(i));
            CloudPlacement p;
            p.templateIndex = loader.load(c, "template");
            p.translate = c.vec3("translate", {0, 0, 0});
            if (c.has("translate")) checkVec(c, "translate", p.translate.data(), 3);
            p.scale = c.number("scale", 1.0);
            checkFiniteRange(c, "scale", p.scale, 1e-6, 1e6);
            p.rotate_y = c.number("rotate_y", 0.0);
            checkFiniteRange(c, "rotate_y", p.rotate_y, -1e6, 1e6);
            if (c.has("seed")) p.seed = c.integer("seed", 0);
            c.finish();
            s.clouds.push_back(p);
        }
    }

    if (r.has("fields")) {
        const auto& list = r.requireArray("fields");
        if (list.size() > 1000) r.failAt("fields", "found " + std::to_string(list.size()) + " fields, expected at most 1000");
        for (size_t i = 0; i < list.size(); ++i) {
            json::ObjectReader f(file, list[i], r.childPointer("fields") + "/" + std::to_string(i));
            FieldSpec fs;
            fs.templateIndex = loader.load(f, "template");
            fs.count = f.requireInteger("count");
            if (fs.count < 1 || fs.count > kMaxFieldCount)
                f.failAt("count", "found " + std::to_string(fs.count) + ", expected 1 to " + std::to_string(kMaxFieldCount) +
                                      " clouds per field");
            fs.countRef = sourceRefOf(f, "count");
            json::ObjectReader area = f.object("area");
            const auto mn = area.requireVec2("min");
            const auto mx = area.requireVec2("max");
            checkVec(area, "min", mn.data(), 2);
            checkVec(area, "max", mx.data(), 2);
            for (int k = 0; k < 2; ++k)
                if (!(mx[size_t(k)] >= mn[size_t(k)]))
                    area.failAt("max", "found max " + num(mx[size_t(k)]) + " below min " + num(mn[size_t(k)]) +
                                           ", expected max ≥ min for x and z");
            area.finish();
            fs.areaMin[0] = mn[0];
            fs.areaMin[1] = mn[1];
            fs.areaMax[0] = mx[0];
            fs.areaMax[1] = mx[1];
            fs.altitude = f.number("altitude", 0.0);
            checkFiniteRange(f, "altitude", fs.altitude, -kMaxCoordinate, kMaxCoordinate);
            fs.min_spacing = f.number("min_spacing", 0.0);
            checkFiniteRange(f, "min_spacing", fs.min_spacing, 0.0, kMaxCoordinate);
            if (f.has("scale")) {
                const auto sc = f.requireVec2("scale");
                if (!(sc[0] >= 1e-6 && sc[1] <= 1e6 && sc[0] <= sc[1]))
                    f.failAt("scale", "found [" + num(sc[0]) + ", " + num(sc[1]) +
                                          "], expected [lo, hi] with 1e-6 ≤ lo ≤ hi ≤ 1e6");
                fs.scaleLo = sc[0];
                fs.scaleHi = sc[1];
            }
            fs.seed = f.integer("seed", 0);
            f.finish();
            s.fields.push_back(fs);
        }
    }

    if (s.clouds.empty() && s.fields.empty())
        r.failHere("found a scene without clouds, expected a non-empty \"clouds\" or \"fields\" array "
                   "(or \"ellipsoids\" for a template)");
    r.finish();
    return s;
}

struct Placement {
    size_t templateIndex;
    Vec3 translate;
    double scale;
    double rotate_y;
    std::optional<uint64_t> seed;
};

} // namespace

BakeInput parseInput(const std::string& text, const std::string& filename)
{
    BakeInput in;
    in.path = filename;
    in.text = text;
    in.files.push_back(filename);
    const json::Value root = json::parse(text, filename);
    if (root.kind != json::Kind::Object)
        json::fail(filename, root.loc, "/", "found " + root.describe() + ", expected an object (a template or a scene)");
    if (isTemplateDocument(root)) {
        in.kind = InputKind::Template;
        in.tmpl = parseTemplate(root, filename);
    } else if (root.find("clouds") || root.find("fields")) {
        in.kind = InputKind::Scene;
        in.scene = parseScene(root, filename, in.files);
    } else {
        // Neither: report what a template needs (the common case), after the version check.
        in.kind = InputKind::Template;
        in.tmpl = parseTemplate(root, filename);
    }
    return in;
}

BakeInput loadInput(const std::string& path)
{
    struct stat st;
    if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
        throwInput(path + ": is a folder, expected a template or scene file");
    return parseInput(json::readFile(path), path);
}

int64_t variationSeedOf(const BakeInput& in, const InstanceOptions& opt)
{
    if (in.kind == InputKind::Scene) return opt.seed ? *opt.seed : 0;
    if (opt.seed) return *opt.seed;
    return in.tmpl.variation.present ? in.tmpl.variation.seed : -1;
}

double resolveVoxelSize(const BakeInput& in, std::optional<double> flag, SourceRef* ref)
{
    SourceRef r;
    double vs = 0.0;
    if (flag) {
        vs = *flag;
        r.flag = "--voxel-size";
    } else if (in.kind == InputKind::Template) {
        vs = in.tmpl.voxel_size;
        r = in.tmpl.voxelSizeRef;
    } else if (in.scene.voxel_size) {
        vs = *in.scene.voxel_size;
        r = in.scene.voxelSizeRef;
    } else {
        for (const Template& t : in.scene.templates)
            if (vs == 0.0 || t.voxel_size < vs) {
                vs = t.voxel_size;
                r = t.voxelSizeRef;
            }
    }
    if (!(vs > 0.0) || !std::isfinite(vs)) r.fail("found " + num(vs) + ", expected a finite voxel size > 0");
    if (ref) *ref = r;
    return vs;
}

namespace {

Instance makeInstance(const Template& t, const Placement& p)
{
    Instance inst;
    inst.tmpl = &t;
    inst.translate = p.translate;
    inst.scale = p.scale;
    inst.rotate_y = p.rotate_y;
    if (p.seed) {
        VariationFactors f;
        if (t.variation.present) {
            f.position = t.variation.position;
            f.radius = t.variation.radius;
        }
        inst.ellipsoids = varyEllipsoids(t.ellipsoids, f, *p.seed);
        // Two instances never share microstructure: mix the instance seed into the noise seed.
        inst.noiseSeed = mixSeeds(uint64_t(t.noise.seed), *p.seed);
    } else {
        inst.ellipsoids = t.ellipsoids;
        inst.noiseSeed = uint64_t(t.noise.seed);
    }
    return inst;
}

} // namespace

std::vector<Instance> instantiate(const BakeInput& in, const InstanceOptions& opt)
{
    std::vector<Instance> out;
    if (in.kind == InputKind::Template) {
        const Template& t = in.tmpl;
        Instance inst;
        const int64_t seed = variationSeedOf(in, opt);
        inst.tmpl = &t;
        if (seed >= 0) {
            VariationFactors f;
            if (t.variation.present) {
                f.position = t.variation.position;
                f.radius = t.variation.radius;
            }
            inst.ellipsoids = varyEllipsoids(t.ellipsoids, f, uint64_t(seed));
        } else {
            inst.ellipsoids = t.ellipsoids;
        }
        // A single template keeps its own noise seed: `noise.seed` means what it says.
        inst.noiseSeed = uint64_t(t.noise.seed);
        out.push_back(std::move(inst));
        return out;
    }

    const Scene& s = in.scene;
    const uint64_t offset = opt.seed ? uint64_t(*opt.seed) : 0;
    for (size_t i = 0; i < s.clouds.size(); ++i) {
        const CloudPlacement& c = s.clouds[i];
        Placement p{c.templateIndex, c.translate, c.scale, c.rotate_y, std::nullopt};
        // An instance without a seed is the template as it is; with --seed every instance varies.
        if (c.seed) p.seed = uint64_t(*c.seed) + offset;
        else if (opt.seed) p.seed = mixSeeds(offset, i);
        Instance inst = makeInstance(s.templates[c.templateIndex], p);
        if (!c.seed && !opt.seed) inst.noiseSeed = mixSeeds(inst.noiseSeed, 0x1000 + i);  // distinct per instance
        out.push_back(std::move(inst));
    }

    // Fields: seeded dart throwing in the x/z rectangle (rejection below min_spacing).
    std::vector<std::array<double, 2>> placed;
    for (size_t fi = 0; fi < s.fields.size(); ++fi) {
        const FieldSpec& f = s.fields[fi];
        Rng rng(mixSeeds(uint64_t(f.seed) + offset, 0x6669656c64ULL /* "field" */));
        const double spacing2 = f.min_spacing * f.min_spacing;
        int64_t made = 0;
        const int64_t budget = 200 * f.count + 1000;  // attempts before giving up
        for (int64_t attempt = 0; attempt < budget && made < f.count; ++attempt) {
            const double x = rng.uniform(f.areaMin[0], f.areaMax[0]);
            const double z = rng.uniform(f.areaMin[1], f.areaMax[1]);
            const double scale = f.scaleLo == f.scaleHi ? f.scaleLo : rng.uniform(f.scaleLo, f.scaleHi);
            const double rot = rng.uniform(0.0, 360.0);
            const uint64_t seed = rng.next();
            bool ok = true;
            for (const auto& q : placed) {
                const double dx = q[0] - x, dz = q[1] - z;
                if (dx * dx + dz * dz < spacing2) {
                    ok = false;
                    break;
                }
            }
            if (!ok) continue;
            placed.push_back({x, z});
            Placement p{f.templateIndex, {x, f.altitude, z}, scale, rot, seed};
            out.push_back(makeInstance(s.templates[f.templateIndex], p));
            ++made;
        }
        if (made < f.count)
            f.countRef.fail("placed only " + std::to_string(made) + " of " + std::to_string(f.count) +
                            " clouds at least " + num(f.min_spacing) +
                            " apart in the area; expected a larger area, a smaller min_spacing or a smaller count");
    }
    return out;
}

} // namespace cloudbake::bake
