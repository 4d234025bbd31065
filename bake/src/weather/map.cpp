// The weather map: an image through the OpenImageIO module, or an fBm pattern.
#include "weather/map.h"

#include "cloudbake/error.h"
#include "cloudbake/rng.h"
#include "cloudbake/strings.h"
#include "cloudbake/system.h"

#include <dlfcn.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>

namespace cloudbake::bake {
namespace {

using ReadMapFn = int (*)(const char*, int*, int*, int*, float**, char*, size_t);

// The reader module: beside the executable, at its install path relative to it, in the build
// tree, at its install path, then on the loader's path (as cloudrender finds its EXR module).
ReadMapFn readerModule()
{
    static const ReadMapFn fn = []() -> ReadMapFn {
        const std::string name = "libcloudbake_bake_map.so";
        std::vector<std::string> candidates;
        if (const std::string exe = executablePath(); !exe.empty()) {
            const std::string dir = exe.substr(0, exe.find_last_of('/'));
            candidates.push_back(dir + "/" + name);
#ifdef CLOUDBAKE_BAKE_MAP_MODULE_FROM_BIN
            candidates.push_back(dir + "/" + CLOUDBAKE_BAKE_MAP_MODULE_FROM_BIN);
#endif
        }
#ifdef CLOUDBAKE_BAKE_MAP_MODULE
        candidates.push_back(CLOUDBAKE_BAKE_MAP_MODULE);
#endif
#ifdef CLOUDBAKE_BAKE_MAP_MODULE_INSTALLED
        candidates.push_back(CLOUDBAKE_BAKE_MAP_MODULE_INSTALLED);
#endif
        candidates.push_back(name);
        for (const auto& c : candidates)
            if (void* h = ::dlopen(c.c_str(), RTLD_NOW | RTLD_LOCAL))
                if (void* sym = ::dlsym(h, "cloudbake_read_map")) return reinterpret_cast<ReadMapFn>(sym);
        return nullptr;
    }();
    return fn;
}

[[noreturn]] void failInput(const json::SourceRef& at, const std::string& message)
{
    try {
        at.fail(message);
    } catch (const Error& e) {
        throw Error(ExitCode::Input, e.what());
    }
}

WeatherMap readImage(const format::WeatherSpec& w)
{
    const std::string& path = w.mapPath;
    struct stat st;
    if (::stat(path.c_str(), &st) != 0) failInput(w.mapRef, "cannot read weather map '" + path + "': no such file");
    if (!S_ISREG(st.st_mode)) failInput(w.mapRef, "cannot read weather map '" + path + "': not a regular file");
    if (st.st_size == 0) w.mapRef.fail("'" + path + "' is empty (0 bytes), expected a PNG, EXR or TIFF image");
    const ReadMapFn read = readerModule();
    if (!read) failInput(w.mapRef, "cannot read weather map '" + path + "': the image module libcloudbake_bake_map.so (OpenImageIO) is not installed beside cloudbake");
    int width = 0, height = 0, channels = 0;
    float* raw = nullptr;
    char message[512] = {0};
    if (read(path.c_str(), &width, &height, &channels, &raw, message, sizeof message) != 0)
        w.mapRef.fail("'" + path + "' is not an image cloudbake can read (" + message + "), expected a PNG, EXR or TIFF file");
    std::unique_ptr<float, decltype(&std::free)> pixels(raw, &std::free);
    if (width <= 0 || height <= 0 || channels <= 0 || !raw)
        w.mapRef.fail("'" + path + "' is " + std::to_string(width) + "×" + std::to_string(height) +
                      " pixels, expected an image of at least 1×1 pixel");
    WeatherMap m;
    m.width = width;
    m.height = height;
    const size_t n = size_t(width) * size_t(height);
    m.coverage.resize(n);
    m.type.assign(n, 0.0f);
    // One channel: coverage; two: grey and alpha (type 0); three or more: red, green, ...
    const bool hasType = channels >= 3;
    for (size_t p = 0; p < n; ++p) {
        const float r = raw[p * size_t(channels)];
        const float g = hasType ? raw[p * size_t(channels) + 1] : 0.0f;
        for (int c = 0; c < (hasType ? 2 : 1); ++c) {
            const float v = c == 0 ? r : g;
            if (!(v >= 0.0f && v <= 1.0f))
                w.mapRef.fail("'" + path + "': pixel x=" + std::to_string(p % size_t(width)) + ", y=" + std::to_string(p / size_t(width)) +
                              " (from the top left) has " + (c == 0 ? "coverage (red) " : "cloud type (green) ") +
                              (std::isnan(v) ? std::string("NaN") : formatNumber(v)) + ", expected a value in [0, 1]");
        }
        m.coverage[p] = r;
        m.type[p] = g;
    }
    return m;
}

// Value noise on the integer lattice, smoothly interpolated: a hash per lattice point.
double lattice(uint64_t seed, int64_t i, int64_t j)
{
    const uint64_t h = mixSeeds(mixSeeds(seed, uint64_t(i)), uint64_t(j));
    return double(h >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

double valueNoise(uint64_t seed, double x, double y)
{
    const double fx = std::floor(x), fy = std::floor(y);
    const int64_t i = int64_t(fx), j = int64_t(fy);
    const double u = x - fx, v = y - fy;
    const double su = u * u * (3 - 2 * u), sv = v * v * (3 - 2 * v);
    const double a = lattice(seed, i, j), b = lattice(seed, i + 1, j), c = lattice(seed, i, j + 1), d = lattice(seed, i + 1, j + 1);
    return (a + (b - a) * su) + ((c + (d - c) * su) - (a + (b - a) * su)) * sv;
}

// Five octaves, lacunarity 2, gain 1/2: features from featureSize down to featureSize/16.
double fbm(uint64_t seed, double x, double y)
{
    double sum = 0, amp = 0.5, freq = 1;
    for (int o = 0; o < 5; ++o) {
        sum += amp * valueNoise(mixSeeds(seed, uint64_t(o)), x * freq, y * freq);
        amp *= 0.5;
        freq *= 2;
    }
    return sum;
}

} // namespace

int WeatherMap::columnOf(double x) const
{
    const double u = (x - x0) / (x1 - x0) * width;
    return std::clamp(int(std::floor(u)), 0, width - 1);
}

int WeatherMap::rowOf(double z) const
{
    const double v = (z - z0) / (z1 - z0) * height;
    return std::clamp(int(std::floor(v)), 0, height - 1);
}

double WeatherMap::mean() const
{
    double s = 0;
    for (float c : coverage) s += c;
    return coverage.empty() ? 0.0 : s / double(coverage.size());
}

WeatherMap fbmCoverage(const format::WeatherSpec& w, double mean, uint64_t seed, int cells)
{
    WeatherMap m;
    m.width = m.height = cells;
    const size_t n = size_t(cells) * size_t(cells);
    std::vector<double> raw(n);
    const double sx = (w.areaMax[0] - w.areaMin[0]) / w.feature_size, sz = (w.areaMax[1] - w.areaMin[1]) / w.feature_size;
    for (int j = 0; j < cells; ++j)
        for (int i = 0; i < cells; ++i)
            raw[size_t(j) * size_t(cells) + size_t(i)] = fbm(seed, (i + 0.5) / cells * sx, (j + 0.5) / cells * sz);
    // Contrast: fBm spans about ±0.6; times 2.5 the pattern saturates to clear sky and overcast
    // over part of the area, then an offset found by bisection sets the mean.
    const double contrast = 2.5;
    auto meanAt = [&](double offset) {
        double s = 0;
        for (double r : raw) s += std::clamp(offset + contrast * r, 0.0, 1.0);
        return s / double(n);
    };
    double lo = -2.0, hi = 3.0;
    for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        (meanAt(mid) < mean ? lo : hi) = mid;
    }
    const double offset = mean <= 0 ? -10.0 : mean >= 1 ? 10.0 : 0.5 * (lo + hi);
    m.coverage.resize(n);
    for (size_t p = 0; p < n; ++p) m.coverage[p] = float(std::clamp(offset + contrast * raw[p], 0.0, 1.0));
    m.type.assign(n, 0.0f);
    return m;
}

WeatherMap loadWeatherMap(const format::WeatherSpec& w, uint64_t seedOffset)
{
    // The pattern's finest octave (feature_size / 16) gets about one sample.
    const double side = std::max(w.areaMax[0] - w.areaMin[0], w.areaMax[1] - w.areaMin[1]);
    const int cells = int(std::clamp(std::ceil(16.0 * side / w.feature_size), 64.0, 1024.0));
    WeatherMap m = w.map.empty()
                       ? fbmCoverage(w, *w.coverage, mixSeeds(uint64_t(w.seed) + seedOffset, 0x66626dULL /* "fbm" */), cells)
                       : readImage(w);
    m.x0 = w.areaMin[0];
    m.z0 = w.areaMin[1];
    m.x1 = w.areaMax[0];
    m.z1 = w.areaMax[1];
    return m;
}

} // namespace cloudbake::bake
