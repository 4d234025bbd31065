// The sea: Pierson–Moskowitz spectral synthesis (Mastin et al. 1987) and its shading; ocean.h.
#include "cloudbake/render/ocean.h"

#include "cloudbake/error.h"
#include "cloudbake/render/camera.h"
#include "cloudbake/rng.h"
#include "cloudbake/strings.h"
#include "cloudbake/system.h"

#include <kiss_fftnd.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <memory>

namespace cloudbake::render {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A standard normal deviate from two uniforms (Box–Muller; the same numbers on every platform
// that has a correctly rounded log/cos, as glibc's are to within an ulp).
double gaussian(Rng& rng)
{
    const double u1 = 1.0 - rng.uniform(0.0, 1.0);  // (0, 1]
    const double u2 = rng.uniform(0.0, 1.0);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

struct FftPlan {
    kiss_fftnd_cfg cfg;
    explicit FftPlan(int n)
    {
        const int dims[2] = {n, n};
        cfg = kiss_fftnd_alloc(dims, 2, 1, nullptr, nullptr);
        if (!cfg) throwLimit("out of memory for the ocean's " + std::to_string(n) + "x" + std::to_string(n) + " FFT");
    }
    ~FftPlan() { kiss_fft_free(cfg); }
    void inverse(const std::vector<kiss_fft_cpx>& in, std::vector<kiss_fft_cpx>& out) const { kiss_fftnd(cfg, in.data(), out.data()); }
};

double wrap(double v, double n)
{
    const double r = v - n * std::floor(v / n);
    return r >= n ? 0.0 : r;
}

} // namespace

double piersonMoskowitz(double omega, double U)
{
    if (!(omega > 0) || !(U > 0)) return 0.0;
    const double w0 = kGravity / U;
    const double r = w0 / omega;
    return kPiersonAlpha * kGravity * kGravity * std::pow(omega, -5.0) * std::exp(-kPiersonBeta * r * r * r * r);
}

double piersonMoskowitzPeak(double U) { return std::pow(0.8 * kPiersonBeta, 0.25) * kGravity / U; }

double significantWaveHeight(double U) { return 2.0 * std::sqrt(kPiersonAlpha / kPiersonBeta) * U * U / kGravity; }

double oceanPatchSize(const format::Ocean& o)
{
    if (o.patch_size > 0) return o.patch_size;
    return std::max(1.0, 30.0 * o.wind_speed * o.wind_speed / kGravity);
}

double oceanBytes(int n) { return kOceanBytesPerSample * double(n) * double(n); }

void checkOceanMemory(const format::Ocean& o)
{
    if (!(o.wind_speed > 0)) return;  // a flat sea allocates nothing
    const double need = oceanBytes(o.resolution);
    const double have = double(physicalMemoryBytes()) / 2.0;
    if (have > 0 && need > have) {
        const json::SourceRef& r = o.resolutionRef;
        const std::string where = r.file.empty() ? std::string("/ocean/resolution")
                                                 : r.file + ":" + std::to_string(r.loc.line) + ":" + std::to_string(r.loc.column) + ": " + r.pointer;
        throwLimit(where + ": an ocean tile of " + std::to_string(o.resolution) + "x" + std::to_string(o.resolution) + " samples needs about " +
                   formatBytes(need) + ", more than half of this machine's memory (" + formatBytes(have) +
                   "); expected a smaller resolution (each halving needs a quarter)");
    }
}

OceanSurface::OceanSurface(const format::Ocean& o, bool withHeights)
{
    checkOceanMemory(o);
    const int N = o.resolution;
    const double L = oceanPatchSize(o);
    const double U = o.wind_speed;
    mN = N;
    mL = L;
    const size_t NN = size_t(N) * size_t(N);
    const double dk = 2.0 * kPi / L;
    const double wl = std::hypot(o.windX, o.windZ);
    const double wx = o.windX / wl, wz = o.windZ / wl;

    // White noise filtered by the spectrum, Hermitian (ocean.h).
    std::vector<kiss_fft_cpx> G(NN, kiss_fft_cpx{0.f, 0.f});
    Rng rng(mixSeeds(uint64_t(o.seed), 0x6f6365616eULL));  // "ocean"
    auto freq = [N](int i) { return i < N / 2 ? i : i - N; };
    for (int j = 0; j < N; ++j)
        for (int i = 0; i < N; ++i) {
            const size_t idx = size_t(j) * N + i;
            const int pi = (N - i) % N, pj = (N - j) % N;
            const size_t partner = size_t(pj) * N + pi;
            if (partner < idx) continue;  // drawn with its partner
            // Draw for every pair (also where the spectrum vanishes) so that the noise of a
            // mode depends only on the seed and the lattice, not on U or the direction.
            const double a = gaussian(rng), b = gaussian(rng);
            if (partner == idx || i == N / 2 || j == N / 2) continue;  // constant and Nyquist terms: 0
            const double kx = dk * freq(i), kz = dk * freq(j);
            const double k = std::hypot(kx, kz);
            const double omega = std::sqrt(kGravity * k);
            const double Sk = piersonMoskowitz(omega, U) * kGravity / (2.0 * omega);
            const double c = (kx * wx + kz * wz) / k;  // cos(θ − θ_wind)
            // ½(Ψ(k) + Ψ(−k)): the half-plane cos² spread, symmetrized: (1/π)cos²θ.
            const double psi = Sk * (c * c / kPi) / k;
            const double amp = std::sqrt(psi * dk * dk * 0.5);
            G[idx] = kiss_fft_cpx{float(a * amp), float(b * amp)};
            G[partner] = kiss_fft_cpx{float(a * amp), float(-b * amp)};
        }

    const FftPlan plan(N);
    std::vector<kiss_fft_cpx> out(NN);
    if (withHeights) {
        plan.inverse(G, out);
        mHeights.resize(NN);
        for (size_t n = 0; n < NN; ++n) mHeights[n] = out[n].r;
    }
    // Slopes: i·kx·G + i·(i·kz·G) = (i·kx − kz)·G, whose transform is sx + i·sz.
    std::vector<kiss_fft_cpx> D(NN);
    for (int j = 0; j < N; ++j)
        for (int i = 0; i < N; ++i) {
            const size_t idx = size_t(j) * N + i;
            const double kx = dk * freq(i), kz = dk * freq(j);
            const std::complex<double> g(G[idx].r, G[idx].i);
            const std::complex<double> d = std::complex<double>(-kz, kx) * g;
            D[idx] = kiss_fft_cpx{float(d.real()), float(d.imag())};
        }
    G.clear();
    G.shrink_to_fit();
    plan.inverse(D, out);
    D.clear();
    D.shrink_to_fit();

    // The mip pyramid of the slopes and of their squared length: 2×2 box means, periodic (ocean.h).
    size_t total = 0;
    for (int n = N; n >= 1; n /= 2) {
        mLevelOffset.push_back(total);
        total += size_t(n) * size_t(n) * kChannels;
    }
    mSlopes.resize(total);
    for (size_t n = 0; n < NN; ++n) {
        mSlopes[kChannels * n] = out[n].r;
        mSlopes[kChannels * n + 1] = out[n].i;
        mSlopes[kChannels * n + 2] = out[n].r * out[n].r + out[n].i * out[n].i;
    }
    for (size_t l = 1; l < mLevelOffset.size(); ++l) {
        const int n = N >> l, m = n * 2;
        const float* src = &mSlopes[mLevelOffset[l - 1]];
        float* dst = &mSlopes[mLevelOffset[l]];
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                for (int c = 0; c < kChannels; ++c) {
                    const float s = src[(size_t(2 * j) * m + 2 * i) * kChannels + c] + src[(size_t(2 * j) * m + 2 * i + 1) * kChannels + c] +
                                    src[(size_t(2 * j + 1) * m + 2 * i) * kChannels + c] +
                                    src[(size_t(2 * j + 1) * m + 2 * i + 1) * kChannels + c];
                    dst[(size_t(j) * n + i) * kChannels + c] = 0.25f * s;
                }
    }
}

uint64_t OceanSurface::bytes() const { return uint64_t(mSlopes.capacity() + mHeights.capacity()) * sizeof(float); }

void OceanSurface::sampleLevel(int level, double x, double z, double out[kChannels]) const
{
    level = std::max(0, std::min(level, levels() - 1));
    const int n = mN >> level;
    const double scale = double(1 << level);
    // Level-l texel i averages level-0 samples i·2^l … (i+1)·2^l − 1: its centre is at
    // i·2^l + (2^l − 1)/2 in level-0 sample units.
    const double cell0 = mL / mN;
    const double fu = wrap((x / cell0 - 0.5 * (scale - 1.0)) / scale, n), fv = wrap((z / cell0 - 0.5 * (scale - 1.0)) / scale, n);
    const int i0 = std::min(n - 1, int(fu)), j0 = std::min(n - 1, int(fv));
    const int i1 = (i0 + 1) % n, j1 = (j0 + 1) % n;
    const double wu = fu - i0, wv = fv - j0;
    const float* b = &mSlopes[mLevelOffset[size_t(level)]];
    for (int c = 0; c < kChannels; ++c) {
        const double v00 = b[(size_t(j0) * n + i0) * kChannels + c], v10 = b[(size_t(j0) * n + i1) * kChannels + c];
        const double v01 = b[(size_t(j1) * n + i0) * kChannels + c], v11 = b[(size_t(j1) * n + i1) * kChannels + c];
        out[c] = (1 - wv) * ((1 - wu) * v00 + wu * v10) + wv * ((1 - wu) * v01 + wu * v11);
    }
}

void OceanSurface::slopesAtLevel(int level, double x, double z, double& sx, double& sz) const
{
    double v[kChannels];
    sampleLevel(level, x, z, v);
    sx = v[0];
    sz = v[1];
}

FilteredSlope OceanSurface::slopes(double x, double z, double footprint) const
{
    const double cell0 = mL / mN;
    const double lambda = footprint > cell0 ? std::log2(footprint / cell0) : 0.0;
    const double top = double(levels() - 1);
    double v[kChannels];
    if (!(lambda < top)) {  // coarser than the tile: its mean slope (0) and all of its variance
        sampleLevel(levels() - 1, x, z, v);
    } else {
        const int l0 = int(lambda);
        const double w = lambda - l0;
        sampleLevel(l0, x, z, v);
        if (w > 0) {
            double a[kChannels];
            sampleLevel(l0 + 1, x, z, a);
            for (int c = 0; c < kChannels; ++c) v[c] += w * (a[c] - v[c]);
        }
    }
    FilteredSlope f;
    f.sx = v[0];
    f.sz = v[1];
    // What the filter averaged away: E|s|² − |E s|² ≥ 0 (LEAN mapping's second moment).
    f.lostVariance = std::max(0.0, v[2] - v[0] * v[0] - v[1] * v[1]);
    return f;
}

OceanView makeOceanView(const format::Ocean& o, const OceanSurface* surface, const Camera& camera, const format::Background& bg)
{
    OceanView v;
    v.params = o;
    v.surface = o.wind_speed > 0 ? surface : nullptr;
    v.pixelAngle = 2.0 * std::tan(0.5 * camera.fovDeg() * kPi / 180.0) / double(camera.height());
    v.sigma = o.visibility > 0 ? 3.912 / o.visibility : 0.0;  // Koschmieder: ln(1/0.02) = 3.912
    v.hazeColor = bg.gradient ? bg.horizon : bg.color;
    v.cameraUnderwater = !(camera.position().y > o.altitude);
    return v;
}

bool hitSea(const OceanView& v, const Ray& eye, SeaHit& hit)
{
    const double h = eye.origin.y - v.params.altitude;
    if (!(h > 0) || !(eye.dir.y < 0)) return false;
    const double t = h / -eye.dir.y;
    if (!std::isfinite(t)) return false;
    hit.distance = t;
    hit.point = Vec3{eye.origin.x + t * eye.dir.x, v.params.altitude, eye.origin.z + t * eye.dir.z};
    Vec3 n{0, 1, 0};
    if (v.surface) {
        // The footprint: d·δ across the view, d·δ/|dir.y| along it; at most 4:1 (ocean.h).
        const double across = t * v.pixelAngle, along = across / std::max(1e-9, -eye.dir.y);
        const FilteredSlope f = v.surface->slopes(hit.point.x, hit.point.z, std::max(across, 0.25 * along));
        // The facets a grazing view sees most face the viewer: the roughness the filter took
        // away tilts the normal towards the camera by its RMS along the view (ocean.h).
        const double hx = -eye.dir.x, hz = -eye.dir.z, hl = std::hypot(hx, hz);
        const double tilt = hl > 0 ? std::sqrt(0.5 * f.lostVariance) / hl : 0.0;
        n = Vec3{-f.sx + tilt * hx, 1.0, -f.sz + tilt * hz};
        n = n * (1.0 / length(n));
    }
    const double dn = dot(eye.dir, n);
    Vec3 r = eye.dir - n * (2.0 * dn);
    if (!(r.y > 0)) r.y = std::max(-r.y, 1e-6);  // a facet that reflects downwards: mirrored up
    hit.reflected = r * (1.0 / length(r));
    const double cosTheta = std::min(1.0, std::max(0.0, -dn));
    const double m = 1.0 - cosTheta;
    hit.fresnel = kWaterF0 + (1.0 - kWaterF0) * m * m * m * m * m;  // Schlick
    return true;
}

Vec3 seaRadiance(const OceanView& v, const SeaHit& hit, const Vec3& reflected, double sunT, double shadowStrength)
{
    const double s = std::min(1.0, std::max(0.0, shadowStrength)) * (1.0 - std::min(1.0, std::max(0.0, sunT)));
    return reflected * hit.fresnel + v.params.color * ((1.0 - hit.fresnel) * (1.0 - s));
}

double hazeTransmittance(const OceanView& v, double distance)
{
    if (!(v.sigma > 0) || !(distance > 0)) return 1.0;
    return std::exp(-v.sigma * distance);
}

} // namespace cloudbake::render
