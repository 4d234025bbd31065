// Clouds from a weather map: darts by coverage, kept when they bring the local expected
// coverage nearer to the map's (placement.h).
#include "weather/placement.h"

#include "weather/map.h"
#include "model/variation.h"
#include "cloudbake/bake/density.h"
#include "cloudbake/error.h"
#include "cloudbake/format/keys.h"
#include "cloudbake/format/mesh.h"
#include "cloudbake/rng.h"
#include "cloudbake/strings.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace cloudbake::bake {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

// One shape's ellipse on x/z, in template space (axis-aligned there).
struct Ellipse {
    double cx, cz, rx, rz;
};

struct TemplateFootprint {
    const Template* tmpl = nullptr;
    std::vector<Ellipse> meshes;  // the meshes' ellipses (not varied)
    double radius = 0;            // from the template's origin, at scale 1
    double area = 0;              // of the footprint, at scale 1, m²
    double fill = 1;              // fraction of the footprint's columns with density
};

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

std::vector<Ellipse> ellipsesOf(const std::vector<Ellipsoid>& es, const std::vector<Ellipse>& meshes)
{
    std::vector<Ellipse> out = meshes;
    for (const Ellipsoid& e : es) out.push_back({e.center[0], e.center[2], e.radii[0], e.radii[2]});
    return out;
}

bool inside(const std::vector<Ellipse>& es, double x, double z)
{
    for (const Ellipse& e : es) {
        const double u = (x - e.cx) / e.rx, v = (z - e.cz) / e.rz;
        if (u * u + v * v < 1.0) return true;
    }
    return false;
}

// The footprint, its area and its fill factor: the columns of voxels (at the bake's voxel
// size, at most 48 × 48 of them, evenly strided) inside the footprint that the density field
// of the unvaried template gives any density.
TemplateFootprint measure(const Template& t, double voxelSize)
{
    TemplateFootprint fp;
    fp.tmpl = &t;
    for (const format::MeshShape& m : t.meshes) {
        const Vec3 lo = m.geometry->boxMin, hi = m.geometry->boxMax;
        // The ellipse through the box's corners (√2 × its half sides).
        fp.meshes.push_back({m.translate[0] + m.scale * 0.5 * (lo[0] + hi[0]), m.translate[2] + m.scale * 0.5 * (lo[2] + hi[2]),
                             m.scale * 0.5 * (hi[0] - lo[0]) * std::sqrt(2.0), m.scale * 0.5 * (hi[2] - lo[2]) * std::sqrt(2.0)});
    }
    const std::vector<Ellipse> es = ellipsesOf(t.ellipsoids, fp.meshes);
    double x0 = 1e300, x1 = -1e300, z0 = 1e300, z1 = -1e300;
    for (const Ellipse& e : es) {
        fp.radius = std::max(fp.radius, std::hypot(e.cx, e.cz) + std::max(e.rx, e.rz));
        x0 = std::min(x0, e.cx - e.rx), x1 = std::max(x1, e.cx + e.rx);
        z0 = std::min(z0, e.cz - e.rz), z1 = std::max(z1, e.cz + e.rz);
    }
    Instance inst;
    inst.tmpl = &t;
    inst.ellipsoids = t.ellipsoids;
    inst.noiseSeed = uint64_t(t.noise.seed);
    const DensityField field = buildDensityField({inst}, voxelSize);
    if (field.hasMeshes()) field.prepareMeshes();
    const double y0 = field.boxMin()[1], y1 = field.boxMax()[1];
    // Voxel columns sit at index·voxelSize (vertex-centred voxels).
    const int64_t i0 = int64_t(std::ceil(x0 / voxelSize)), i1 = int64_t(std::floor(x1 / voxelSize));
    const int64_t k0 = int64_t(std::ceil(z0 / voxelSize)), k1 = int64_t(std::floor(z1 / voxelSize));
    const int64_t si = std::max<int64_t>(1, (i1 - i0 + 48) / 48), sk = std::max<int64_t>(1, (k1 - k0 + 48) / 48);
    int64_t in = 0, filled = 0;
    for (int64_t i = i0; i <= i1; i += si)
        for (int64_t k = k0; k <= k1; k += sk) {
            const double x = double(i) * voxelSize, z = double(k) * voxelSize;
            if (!inside(es, x, z)) continue;
            ++in;
            for (int64_t j = int64_t(std::ceil(y0 / voxelSize)); double(j) * voxelSize <= y1; ++j)
                if (field.density({x, double(j) * voxelSize, z}) > 0.0f) {
                    ++filled;
                    break;
                }
        }
    fp.fill = in > 0 ? std::clamp(double(filled) / double(in), 0.05, 0.99) : 0.99;
    // The area on a 64 × 64 lattice over the box.
    int64_t hits = 0;
    for (int a = 0; a < 64; ++a)
        for (int b = 0; b < 64; ++b)
            hits += inside(es, x0 + (a + 0.5) / 64 * (x1 - x0), z0 + (b + 0.5) / 64 * (z1 - z0));
    fp.area = double(hits) / 4096.0 * (x1 - x0) * (z1 - z0);
    return fp;
}

// The raster of expected coverage over the area.
struct Raster {
    int nx = 0, nz = 0;
    double x0 = 0, z0 = 0, h = 1;
    std::vector<float> target;  // the map at the cell's centre
    std::vector<uint8_t> zero;  // a map pixel of coverage 0 overlaps the cell
    std::vector<double> p;      // expected coverage: 1 − Π(1 − fill)
    size_t at(int i, int k) const { return size_t(k) * size_t(nx) + size_t(i); }
};

Raster makeRaster(const WeatherMap& m, double cell)
{
    Raster r;
    const double w = m.x1 - m.x0, d = m.z1 - m.z0;
    r.h = std::max({cell, w / 1024.0, d / 1024.0});
    r.nx = std::max(1, int(std::ceil(w / r.h)));
    r.nz = std::max(1, int(std::ceil(d / r.h)));
    r.x0 = m.x0;
    r.z0 = m.z0;
    r.target.resize(size_t(r.nx) * size_t(r.nz));
    r.zero.assign(r.target.size(), 0);
    r.p.assign(r.target.size(), 0.0);
    for (int k = 0; k < r.nz; ++k)
        for (int i = 0; i < r.nx; ++i) {
            const double xa = r.x0 + i * r.h, za = r.z0 + k * r.h;
            r.target[r.at(i, k)] = m.coverageAt(xa + 0.5 * r.h, za + 0.5 * r.h);
            const int c0 = m.columnOf(xa), c1 = m.columnOf(std::min(m.x1, xa + r.h) - 1e-9 * r.h);
            const int r0 = m.rowOf(za), r1 = m.rowOf(std::min(m.z1, za + r.h) - 1e-9 * r.h);
            bool z = false;
            for (int row = r0; row <= r1 && !z; ++row)
                for (int col = c0; col <= c1 && !z; ++col) z = m.coverage[size_t(row) * size_t(m.width) + size_t(col)] == 0.0f;
            r.zero[r.at(i, k)] = z;
        }
    return r;
}

// A placed cloud: its footprint's raster cells, its window, its fill factor.
struct Placed {
    WeatherCloud cloud;
    std::vector<size_t> cells;
    int i0 = 0, i1 = 0, k0 = 0, k1 = 0;  // the window, in cells
    double fill = 1;
    bool alive = true;
};

size_t chooseTemplate(double type, double u, size_t count)
{
    if (count == 1) return 0;
    const double pos = std::clamp(type, 0.0, 1.0) * double(count - 1);
    const size_t i = std::min(size_t(std::floor(pos)), count - 2);
    return u < pos - double(i) ? i + 1 : i;
}

} // namespace

std::string WeatherPlacement::summary() const
{
    char buf[200];
    std::snprintf(buf, sizeof buf, "weather: placed %zu clouds of %lld asked; expected coverage %.3f of the map's %.3f",
                  clouds.size(), (long long)asked, expected, mapMean);
    return buf;
}

WeatherPlacement placeWeather(const format::Input& in, double voxelSize, uint64_t seedOffset,
                              std::vector<std::array<double, 2>>& placed)
{
    const format::WeatherSpec& w = *in.scene.weather;
    const WeatherMap map = loadWeatherMap(w, seedOffset);
    std::vector<TemplateFootprint> fps;
    for (const format::WeatherTemplate& t : w.templates) fps.push_back(measure(in.templates[t.templateIndex], voxelSize));

    double minRadius = 1e300, meanArea = 0;
    const double meanScale2 = (w.scaleLo * w.scaleLo + w.scaleLo * w.scaleHi + w.scaleHi * w.scaleHi) / 3.0;
    for (const TemplateFootprint& f : fps) {
        minRadius = std::min(minRadius, f.radius * w.scaleLo);
        meanArea += f.fill * f.area * meanScale2 / double(fps.size());
    }
    Raster r = makeRaster(map, minRadius / 4.0);
    const double areaM2 = (w.areaMax[0] - w.areaMin[0]) * (w.areaMax[1] - w.areaMin[1]);

    WeatherPlacement out;
    out.mapMean = map.mean();
    out.asked = int64_t(std::llround(out.mapMean * areaM2 / std::max(meanArea, 1e-300)));
    if (out.asked > format::kMaxWeatherClouds)
        w.areaRef.fail("the map's coverage " + formatNumber(out.mapMean) + " over this area asks for about " +
                       std::to_string(out.asked) + " clouds, expected at most " + std::to_string(format::kMaxWeatherClouds) +
                       " (a larger scale, larger templates or a smaller area)");

    const std::vector<float> mapTarget = r.target;
    const double spacing2 = w.min_spacing * w.min_spacing;
    const size_t fieldClouds = placed.size();  // the fields' clouds come first in `placed`
    double gain = 1.0;  // the target's correction, pass by pass
    for (int pass = 0; pass < 3; ++pass) {
        Rng rng(mixSeeds(uint64_t(w.seed) + seedOffset, 0x77656174686572ULL /* "weather" */));
        for (size_t c = 0; c < mapTarget.size(); ++c) r.target[c] = float(std::min(1.0, gain * mapTarget[c]));
        std::fill(r.p.begin(), r.p.end(), 0.0);
        placed.resize(fieldClouds);
        std::vector<Placed> sky;
        std::vector<uint32_t> stamp(r.p.size(), 0);
        uint32_t generation = 0;

        // The window of a footprint: its cells' box grown by half the cloud's radius.
        auto windowSums = [&](const Placed& c, double& sumT, double& sumP) {
            sumT = sumP = 0;
            for (int k = c.k0; k <= c.k1; ++k)
                for (int i = c.i0; i <= c.i1; ++i) {
                    sumT += r.target[r.at(i, k)];
                    sumP += r.p[r.at(i, k)];
                }
        };
        auto spaced = [&](double x, double z) {
            if (spacing2 <= 0) return true;
            for (const auto& q : placed)
                if ((q[0] - x) * (q[0] - x) + (q[1] - z) * (q[1] - z) < spacing2) return false;
            return true;
        };
        // The footprint of a candidate inside the area, or false when it touches a 0 (past the
        // area's edge a cloud may reach: the map says nothing there).
        auto footprint = [&](const TemplateFootprint& fp, double x, double z, double scale, double rot, uint64_t seed, Placed& c) {
            const std::vector<Ellipse> local = ellipsesOf(varyEllipsoids(fp.tmpl->ellipsoids, factorsOf(*fp.tmpl), seed), fp.meshes);
            // World ellipses: world = (x, z) + R_y · (scale · local), R_y(x, z) = (x c + z s, −x s + z c).
            const double cs = std::cos(rot * kDegToRad), sn = std::sin(rot * kDegToRad);
            ++generation;
            c.cells.clear();
            int bi0 = r.nx, bi1 = -1, bk0 = r.nz, bk1 = -1;
            for (const Ellipse& e : local) {
                const double ex = x + scale * (cs * e.cx + sn * e.cz), ez = z + scale * (-sn * e.cx + cs * e.cz);
                const double a = scale * e.rx, b = scale * e.rz;
                const double hx = std::hypot(a * cs, b * sn), hz = std::hypot(a * sn, b * cs);
                const int i0 = std::max(0, int(std::floor((ex - hx - r.x0) / r.h))), i1 = std::min(r.nx - 1, int(std::floor((ex + hx - r.x0) / r.h)));
                const int k0 = std::max(0, int(std::floor((ez - hz - r.z0) / r.h))), k1 = std::min(r.nz - 1, int(std::floor((ez + hz - r.z0) / r.h)));
                for (int k = k0; k <= k1; ++k)
                    for (int i = i0; i <= i1; ++i) {
                        const size_t ci = r.at(i, k);
                        // Any cell the ellipse's box overlaps: conservative, so no column over a 0 gets density.
                        if (r.zero[ci]) return false;
                        if (stamp[ci] == generation) continue;
                        const double dx = r.x0 + (i + 0.5) * r.h - ex, dz = r.z0 + (k + 0.5) * r.h - ez;
                        const double lx = cs * dx - sn * dz, lz = sn * dx + cs * dz;
                        if ((lx / a) * (lx / a) + (lz / b) * (lz / b) < 1.0) {
                            stamp[ci] = generation;
                            c.cells.push_back(ci);
                            bi0 = std::min(bi0, i), bi1 = std::max(bi1, i), bk0 = std::min(bk0, k), bk1 = std::max(bk1, k);
                        }
                    }
            }
            if (c.cells.empty()) return false;
            const int grow = int(std::ceil(0.5 * fp.radius * scale / r.h));
            c.i0 = std::max(0, bi0 - grow), c.i1 = std::min(r.nx - 1, bi1 + grow);
            c.k0 = std::max(0, bk0 - grow), c.k1 = std::min(r.nz - 1, bk1 + grow);
            return true;
        };
        auto throwDarts = [&](int64_t budget, int64_t patience) {
            int64_t misses = 0;
            Placed c;
            for (int64_t attempt = 0; attempt < budget && misses < patience; ++attempt, ++misses) {
                const double x = rng.uniform(w.areaMin[0], w.areaMax[0]);
                const double z = rng.uniform(w.areaMin[1], w.areaMax[1]);
                const double keep = rng.uniform(0.0, 1.0);
                const double pick = rng.uniform(0.0, 1.0);
                const double scale = w.scaleLo == w.scaleHi ? w.scaleLo : rng.uniform(w.scaleLo, w.scaleHi);
                const double rot = rng.uniform(0.0, 360.0);
                const uint64_t seed = rng.next();
                if (!(keep < map.coverageAt(x, z)) || !spaced(x, z)) continue;
                const size_t ti = chooseTemplate(map.typeAt(x, z), pick, fps.size());
                const TemplateFootprint& fp = fps[ti];
                // Before the variation (the costly part): the window about the centre must lack
                // at least the third of a footprint the test below asks of the real one.
                {
                    const double reach = 1.5 * fp.radius * scale;
                    Placed box;
                    box.i0 = std::max(0, int(std::floor((x - reach - r.x0) / r.h))), box.i1 = std::min(r.nx - 1, int(std::floor((x + reach - r.x0) / r.h)));
                    box.k0 = std::max(0, int(std::floor((z - reach - r.z0) / r.h))), box.k1 = std::min(r.nz - 1, int(std::floor((z + reach - r.z0) / r.h)));
                    double sumT, sumP;
                    windowSums(box, sumT, sumP);
                    if (sumT - sumP < fp.fill * fp.area * scale * scale / (r.h * r.h) / 3.0) continue;
                }
                if (!footprint(fp, x, z, scale, rot, seed, c)) continue;
                double sumT, sumP, delta = 0;
                windowSums(c, sumT, sumP);
                for (size_t ci : c.cells) delta += fp.fill * (1.0 - r.p[ci]);
                // Kept when the window stays at or below the map with it, and when at least a
                // third of it covers sky that was clear (no clouds stacked on clouds for nothing).
                if (!(sumP + delta <= sumT) || delta < fp.fill * double(c.cells.size()) / 3.0) continue;
                for (size_t ci : c.cells) r.p[ci] += fp.fill * (1.0 - r.p[ci]);
                c.fill = fp.fill;
                c.cloud = {w.templates[ti].templateIndex, {x, w.altitude, z}, scale, rot, seed};
                c.alive = true;
                sky.push_back(c);
                placed.push_back({x, z});
                if (int64_t(sky.size()) > format::kMaxWeatherClouds)
                    w.areaRef.fail("the map needs more than " + std::to_string(format::kMaxWeatherClouds) +
                                   " clouds, expected fewer (a larger scale, larger templates or a smaller area)");
                misses = 0;
            }
        };
        // Windows overlap, so a cloud kept by its own window can push a neighbour's past the map:
        // take back every cloud whose window is over the map by more than half of what it adds.
        auto thin = [&] {
            size_t removed = 0;
            for (Placed& c : sky) {
                if (!c.alive) continue;
                double sumT, sumP, part = 0;
                windowSums(c, sumT, sumP);
                for (size_t ci : c.cells) part += r.p[ci] - (1.0 - (1.0 - r.p[ci]) / (1.0 - c.fill));
                if (!(sumP - 0.5 * part > sumT)) continue;
                for (size_t ci : c.cells) r.p[ci] = std::max(0.0, 1.0 - (1.0 - r.p[ci]) / (1.0 - c.fill));
                c.alive = false;
                ++removed;
            }
            placed.resize(fieldClouds);
            for (const Placed& c : sky)
                if (c.alive) placed.push_back({c.cloud.translate[0], c.cloud.translate[2]});
            return removed;
        };
        const int64_t budget = std::min<int64_t>(400 * out.asked + 20000, 4000000);
        const int64_t patience = std::max<int64_t>(20000, 40 * out.asked);  // refusals in a row before stopping
        throwDarts(budget, patience);
        for (int round = 0; round < 3; ++round) {
            if (thin() == 0) break;
            throwDarts(budget / 4, patience / 2);
        }
        double sumP = 0;
        for (double v : r.p) sumP += v;
        out.expected = sumP / double(r.p.size());
        // Overlapping windows leave the whole a little over (or under) the map: the next pass
        // aims at the map scaled by what this one missed by, from the same darts.
        const bool last = pass == 2 || std::abs(out.expected - out.mapMean) < 0.01 || out.expected <= 0;
        if (last) {
            out.clouds.clear();
            for (const Placed& c : sky)
                if (c.alive) out.clouds.push_back(c.cloud);
            break;
        }
        gain *= out.mapMean / out.expected;
    }
    if (w.min_spacing > 0 && out.expected < out.mapMean - 0.1)
        w.spacingRef.fail("placed " + std::to_string(out.clouds.size()) + " clouds of " + std::to_string(out.asked) +
                          " asked at least " + formatNumber(w.min_spacing) + " apart: the expected coverage " +
                          formatNumber(std::round(out.expected * 1000) / 1000) + " falls short of the map's " +
                          formatNumber(std::round(out.mapMean * 1000) / 1000) +
                          "; expected a smaller min_spacing (or a larger scale) that can hold the coverage");
    return out;
}

} // namespace cloudbake::bake
