// Bake input → placed, varied instances.
#include "cloudbake/bake/instance.h"

#include "model/field.h"
#include "model/variation.h"
#include "weather/placement.h"
#include "cloudbake/rng.h"
#include "cloudbake/strings.h"

#include <cmath>

namespace cloudbake::bake {
namespace {

VariationFactors factorsOf(const Template& t)
{
    VariationFactors f;
    if (t.variation.present) {
        f.position = t.variation.position;
        f.radius = t.variation.radius;
        f.connected = t.variation.connected;
    }
    return f;
}

// A scene's instance: varied by `seed` when it has one (its noise seed mixed with it).
Instance placed(const Template& t, const Vec3& translate, double scale, double rotate_y, std::optional<uint64_t> seed)
{
    Instance inst;
    inst.tmpl = &t;
    inst.translate = translate;
    inst.scale = scale;
    inst.rotate_y = rotate_y;
    if (seed) {
        inst.ellipsoids = varyEllipsoids(t.ellipsoids, factorsOf(t), *seed);
        // Two instances never share microstructure: mix the instance seed into the noise seed.
        inst.noiseSeed = mixSeeds(uint64_t(t.noise.seed), *seed);
    } else {
        inst.ellipsoids = t.ellipsoids;
        inst.noiseSeed = uint64_t(t.noise.seed);
    }
    return inst;
}

} // namespace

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
        for (const Template& t : in.templates)
            if (vs == 0.0 || t.voxel_size < vs) {
                vs = t.voxel_size;
                r = t.voxelSizeRef;
            }
    }
    if (!(vs > 0.0) || !std::isfinite(vs)) r.fail("found " + formatNumber(vs) + ", expected a finite voxel size > 0");
    if (ref) *ref = r;
    return vs;
}

std::vector<Instance> instantiate(const BakeInput& in, const InstanceOptions& opt)
{
    std::vector<Instance> out;
    if (in.kind == InputKind::Template) {
        const Template& t = in.tmpl;
        Instance inst;
        const int64_t seed = variationSeedOf(in, opt);
        inst.tmpl = &t;
        inst.ellipsoids = seed >= 0 ? varyEllipsoids(t.ellipsoids, factorsOf(t), uint64_t(seed)) : t.ellipsoids;
        // A single template keeps its own noise seed: `noise.seed` means what it says.
        inst.noiseSeed = uint64_t(t.noise.seed);
        out.push_back(std::move(inst));
        return out;
    }

    const format::Scene& s = in.scene;
    const uint64_t offset = opt.seed ? uint64_t(*opt.seed) : 0;
    for (size_t i = 0; i < s.clouds.size(); ++i) {
        const format::CloudPlacement& c = s.clouds[i];
        // An instance without a seed is the template as it is; with --seed every instance varies.
        std::optional<uint64_t> seed;
        if (c.seed) seed = uint64_t(*c.seed) + offset;
        else if (opt.seed) seed = mixSeeds(offset, i);
        Instance inst = placed(in.templates[c.templateIndex], c.translate, c.scale, c.rotate_y, seed);
        if (!seed) inst.noiseSeed = mixSeeds(inst.noiseSeed, 0x1000 + i);  // distinct per instance
        inst.velocity = c.velocity;
        out.push_back(std::move(inst));
    }

    std::vector<std::array<double, 2>> taken;  // x/z of field clouds, for min_spacing across fields
    for (const format::FieldSpec& f : s.fields)
        for (const FieldCloud& fc : placeField(f, offset, taken))
            out.push_back(placed(in.templates[f.templateIndex], fc.translate, fc.scale, fc.rotate_y, fc.seed));
    if (s.weather) {
        const double vs = opt.voxelSize ? *opt.voxelSize : resolveVoxelSize(in, std::nullopt, nullptr);
        const WeatherPlacement wp = placeWeather(in, vs, offset, taken);
        for (const WeatherCloud& wc : wp.clouds)
            out.push_back(placed(in.templates[wc.templateIndex], wc.translate, wc.scale, wc.rotate_y, wc.seed));
        if (opt.weatherSummary) *opt.weatherSummary = wp.summary();
    }
    return out;
}

} // namespace cloudbake::bake
