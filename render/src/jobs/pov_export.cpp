#include "cloudbake/render/pov_export.h"
#include "volume/fog_tree.h"
#include "cloudbake/render/ocean.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"
#include "cloudbake/strings.h"
#include "cloudbake/system.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <sstream>

namespace cloudbake::render {

std::string df3PathFor(const std::string& povPath)
{
    const std::string ext = ".pov";
    if (povPath.size() > ext.size() && povPath.compare(povPath.size() - ext.size(), ext.size(), ext) == 0)
        return povPath.substr(0, povPath.size() - ext.size()) + ".df3";
    return povPath + ".df3";
}

std::string oceanPathFor(const std::string& povPath)
{
    const std::string df3 = df3PathFor(povPath);
    return df3.substr(0, df3.size() - 4) + "_ocean.pgm";
}

namespace {

std::string vec(const Vec3& v)
{
    char buf[160];
    std::snprintf(buf, sizeof buf, "<%.9g, %.9g, %.9g>", v.x, v.y, v.z);
    return buf;
}

std::string rgb(const Vec3& v)
{
    return "rgb " + vec(v);
}

std::string folderOf(const std::string& p)
{
    const auto s = p.find_last_of('/');
    return s == std::string::npos ? "." : (s == 0 ? "/" : p.substr(0, s));
}

std::string baseOf(const std::string& p)
{
    const auto s = p.find_last_of('/');
    return s == std::string::npos ? p : p.substr(s + 1);
}

void putU16(std::string& out, unsigned v)
{
    out.push_back(char((v >> 8) & 0xff));
    out.push_back(char(v & 0xff));
}

} // namespace

PovExportResult exportPov(const FogGrid& grid, const Camera& cam, const RenderScene& scene, bool transparent,
                          const std::string& povPath, const std::vector<std::string>& inputs)
{
    PovExportResult res;
    res.povPath = povPath;
    res.df3Path = df3PathFor(povPath);
    checkOutputPath(res.povPath, inputs);
    checkOutputPath(res.df3Path, inputs);
    const bool roughSea = scene.ocean && scene.ocean->wind_speed > 0;
    if (roughSea) {
        res.oceanPath = oceanPathFor(povPath);
        checkOutputPath(res.oceanPath, inputs);
        checkOceanMemory(*scene.ocean);
    }
    const FogGridData& d = grid.data();

    // The padded index box: active voxels plus one empty voxel on every side.
    int64_t lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    if (!grid.empty()) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = int64_t(d.indexMin[a]) - 1;
            hi[a] = int64_t(d.indexMax[a]) + 1;
        }
    }
    const int64_t nx = hi[0] - lo[0] + 1, ny = hi[1] - lo[1] + 1, nz = hi[2] - lo[2] + 1;
    const double voxels = double(nx) * double(ny) * double(nz);
    if (nx > 65535 || ny > 65535 || nz > 65535 || voxels > kMaxDf3Voxels)
        throwLimit(res.df3Path + ": a dense df3 of " + std::to_string(nx) + "x" + std::to_string(ny) + "x" + std::to_string(nz) +
                   " voxels (" + formatBytes(voxels * 2) + ") is too large (at most 65535 per side and " + formatCount(kMaxDf3Voxels) +
                   " voxels)");
    const uint64_t mem = physicalMemoryBytes();
    if (mem && voxels * 2 > double(mem) / 4)
        throwLimit(res.df3Path + ": a dense df3 of " + formatBytes(voxels * 2) + " exceeds a quarter of this machine's memory");
    res.nx = int(nx);
    res.ny = int(ny);
    res.nz = int(nz);

    // Dense, x fastest, big-endian uint16 of ρ/ρ_max.
    std::string df3;
    df3.reserve(size_t(6 + voxels * 2));
    putU16(df3, unsigned(nx));
    putU16(df3, unsigned(ny));
    putU16(df3, unsigned(nz));
    const double rhoMax = grid.maxValue() > 0 ? double(grid.maxValue()) : 1.0;
    FogAccessor acc(d.tree);
    for (int64_t k = 0; k < nz; ++k)
        for (int64_t j = 0; j < ny; ++j)
            for (int64_t i = 0; i < nx; ++i) {
                const float v = grid.empty() ? 0.f : acc.getValue(int32_t(lo[0] + i), int32_t(lo[1] + j), int32_t(lo[2] + k));
                double q = (v > 0 && std::isfinite(v)) ? std::round(65535.0 * std::min(1.0, double(v) / rhoMax)) : 0.0;
                putU16(df3, unsigned(q));
            }

    // Extinction per world unit for df3 value 1 (= ρ_max): τ = κ∫ρ ds as in cloudrender.
    const double sigma = scene.shading.kappa * rhoMax;
    const Sun& sun = scene.sun;
    const Background& bg = scene.background;
    const Vec3 ambient = bg.gradient ? (bg.zenith + bg.horizon) * 0.5 : bg.color;
    const auto& m = d.indexToWorld.m;
    const double aspect = double(cam.width()) / double(cam.height());

    std::ostringstream pov;
    pov.precision(9);
    pov << "// Written by cloudrender " << CLOUDBAKE_VERSION << " from " << grid.path() << " (grid '" << grid.name() << "').\n"
        << "// Render: povray -D +I" << baseOf(povPath) << " +W" << cam.width() << " +H" << cam.height()
        << (transparent ? " +UA" : "") << "\n"
        << "// Coordinates are the VDB's y-up right-handed world; the negative `right` vector below\n"
        << "// mirrors POV-Ray's left-handed view back. `angle` is the horizontal field of view.\n"
        << "#version 3.7;\n"
        << "global_settings { assumed_gamma 1.0 max_trace_level 8 }\n\n"
        << "camera {\n  perspective\n  location " << vec(cam.position()) << "\n  sky " << vec(cam.upHint())
        << "\n  up <0, 1, 0>\n  right <" << -aspect << ", 0, 0>\n  angle " << cam.horizontalFovDeg()
        << "  // vertical fov " << cam.fovDeg() << "\n  look_at " << vec(cam.lookAt()) << "\n}\n\n";
    if (!transparent) {
        if (bg.gradient) {
            // cloudrender's sky (shading.h, skyRadiance): mix(horizon, zenith, t(y)), the
            // smooth horizon blend. `gradient y` would repeat below the horizon (it wraps
            // modulo 1) and show zenith blue there.
            const auto root = [](double x) { return std::sqrt(0.5 * (x + std::sqrt(x * x + kSkyHorizonWidth * kSkyHorizonWidth))); };
            const double lo = root(-1.0), span = root(1.0) - lo;
            pov << "sky_sphere {\n  pigment {\n    function { (sqrt(0.5 * (y + sqrt(y * y + " << kSkyHorizonWidth * kSkyHorizonWidth
                << "))) - " << lo << ") / " << span << " }\n    color_map { [0.0 " << rgb(bg.horizon) << "] [1.0 " << rgb(bg.zenith)
                << "] }\n  }\n}\n\n";
        } else {
            pov << "background { " << rgb(bg.color) << " }\n\n";
        }
    }
    const Vec3 sunDir = normalize(sun.direction);
    const double extent = length(grid.worldBBox().extent()) + length(cam.position() - grid.worldBBox().center());
    pov << "light_source {\n  " << vec(grid.worldBBox().center() + sunDir * (10.0 * extent + 1.0)) << "\n  color "
        << rgb(sun.color) << "\n  parallel\n  point_at " << vec(grid.worldBBox().center())
        << "\n  media_interaction on\n  media_attenuation on\n}\n\n";
    // POV-Ray resolves file names against its working directory only: use the name beside
    // the .pov when povray runs there, else the absolute path of the export.
    char absBuf[PATH_MAX];
    const std::string df3Abs = ::realpath(folderOf(res.df3Path).c_str(), absBuf) ? std::string(absBuf) + "/" + baseOf(res.df3Path) : res.df3Path;
    pov << "#if (file_exists(\"" << baseOf(res.df3Path) << "\"))\n  #declare CloudDf3 = \"" << baseOf(res.df3Path)
        << "\";\n#else\n  #declare CloudDf3 = \"" << df3Abs << "\";\n#end\n";
    pov << "// κ = " << scene.shading.kappa << " per world unit per unit density, ρ_max = " << rhoMax << "\n"
        << "#declare CloudExtinction = " << sigma << ";\n\n"
        << "box {\n  <0, 0, 0>, <1, 1, 1>\n  hollow\n  pigment { rgbt 1 }\n  interior {\n    media {\n"
        << "      method 3\n      intervals 1\n      samples 40, 80\n"
        << "      scattering { 1, rgb CloudExtinction extinction 1 }\n"
        << "      emission " << rgb(ambient * (0.35 * sigma)) << "\n"
        << "      density {\n        density_file df3 CloudDf3 interpolate 1\n"
        << "        color_map { [0 rgb 0] [1 rgb 1] }\n      }\n    }\n  }\n"
        << "  // df3 sample i of n sits at i/n: scale by n, move to the padded box's first voxel,\n"
        << "  // then the grid's index-to-world matrix.\n"
        << "  scale <" << nx << ", " << ny << ", " << nz << ">\n"
        << "  translate <" << lo[0] << ", " << lo[1] << ", " << lo[2] << ">\n"
        << "  matrix <" << m[0][0] << ", " << m[0][1] << ", " << m[0][2] << ",\n          " << m[1][0] << ", " << m[1][1] << ", "
        << m[1][2] << ",\n          " << m[2][0] << ", " << m[2][1] << ", " << m[2][2] << ",\n          " << m[3][0] << ", "
        << m[3][1] << ", " << m[3][2] << ">\n}\n";

    // The sea (ocean.h): the plane with the same height tile as a normal perturbation, Fresnel
    // reflection for water (ior 1.33: F₀ = 0.02) and the deep-water colour as its own light.
    std::string pgm;
    if (scene.ocean) {
        const format::Ocean& o = *scene.ocean;
        pov << "// The sea: plane y = " << o.altitude << ", wind " << o.wind_speed << " m/s (cloudrender's ocean).\n";
        if (roughSea) {
            const OceanSurface surface(o, true);
            const std::vector<float>& h = surface.heights();
            const int N = surface.resolution();
            float hMin = h[0], hMax = h[0];
            for (float v : h) hMin = std::min(hMin, v), hMax = std::max(hMax, v);
            const double range = std::max(1e-9, double(hMax) - double(hMin));
            // 16-bit binary PGM, first row the tile's last z row (POV-Ray maps the image's
            // bottom row to v = 0), heights from hMin (0) to hMax (65535).
            pgm = "P5\n" + std::to_string(N) + " " + std::to_string(N) + "\n65535\n";
            pgm.reserve(pgm.size() + size_t(N) * N * 2);
            for (int j = N - 1; j >= 0; --j)
                for (int i = 0; i < N; ++i) {
                    const unsigned q = unsigned(std::lround(65534.0 * (double(h[size_t(j) * N + i]) - hMin) / range));
                    pgm += char(q >> 8);
                    pgm += char(q & 0xff);
                }
            const std::string base = baseOf(res.oceanPath);
            const std::string abs = ::realpath(folderOf(res.oceanPath).c_str(), absBuf) ? std::string(absBuf) + "/" + base : res.oceanPath;
            // A pattern perturbs the normal by −(2/15)·bump_size·∇value (POV-Ray 3.7's
            // Perturb_Normal: four samples on a tetrahedron, 5× and 0.02/delta factors), and
            // value = (h − h_min)/range, so bump_size = 7.5·range gives n ∝ (−∂h/∂x, 1, −∂h/∂z).
            pov << "#if (file_exists(\"" << base << "\"))\n  #declare OceanPgm = \"" << base << "\";\n#else\n  #declare OceanPgm = \"" << abs
                << "\";\n#end\n"
                << "#declare OceanHeight = function { pigment { image_map { pgm OceanPgm interpolate 2 } rotate x*90 scale <"
                << surface.patchSize() << ", 1, " << surface.patchSize() << "> } }\n";
            pov << "plane {\n  y, " << o.altitude << "\n  texture {\n    pigment { " << rgb(o.color) << " }\n"
                << "    normal { function { min(0.9999, OceanHeight(x, y, z).gray) } bump_size " << 7.5 * range << " }\n"
                << "    finish { ambient 0 diffuse 0 emission 1 reflection { 0, 1 fresnel on } conserve_energy }\n  }\n"
                << "  interior { ior 1.33 }\n  no_shadow\n}\n";
        } else {
            pov << "plane {\n  y, " << o.altitude << "\n  texture {\n    pigment { " << rgb(o.color) << " }\n"
                << "    finish { ambient 0 diffuse 0 emission 1 reflection { 0, 1 fresnel on } conserve_energy }\n  }\n"
                << "  interior { ior 1.33 }\n  no_shadow\n}\n";
        }
    }

    // The files appear whole or not at all; the data first so the .pov never names a missing file.
    if (!pgm.empty()) writeFileAtomic(res.oceanPath, pgm, inputs);
    writeFileAtomic(res.df3Path, df3, inputs);
    writeFileAtomic(res.povPath, pov.str(), inputs);
    return res;
}

} // namespace cloudbake::render
