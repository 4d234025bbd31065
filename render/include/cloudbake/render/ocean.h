// cloudbake/render/ocean.h — the sea under the clouds: a bump-mapped plane whose bump map is
// synthesized as Mastin, Watterberg & Mareda did ("Fourier Synthesis of Ocean Scenes", IEEE
// CG&A 7(3), 1987), and how an eye ray that reaches it is shaded.
//
// Scene section `ocean` (format/scene.h; keys in docs/FORMATS.md), `cloudrender --ocean`:
//   altitude        the plane y = altitude, metres (default 0)
//   wind_speed      U, m/s (default 7); 0: a mirror-flat sea, nothing is synthesized
//   wind_direction  [x, z] the wind blows towards (default [1, 0])
//   seed            the white noise (default 0)
//   patch_size      L, the side of the periodic tile, metres (default 0: 30·U²/g, which holds
//                   the spectrum's energy from 0.4× to well past 8× its peak wavenumber)
//   resolution      N samples per side, a power of two (default 512); the tile's memory is
//                   checked before anything is allocated (about 48 bytes per sample)
//   color           the deep-water colour, linear RGB (default 0.004, 0.018, 0.030)
//   visibility      aerial perspective (below), metres (default 120000; 0: no haze)
//
// Synthesis (deterministic per seed: SplitMix64 white noise, one single-threaded KissFFT):
//  - The Pierson–Moskowitz frequency spectrum of a fully developed sea, with ω₀ = g/U,
//        S(ω) = α g² ω⁻⁵ exp(−β (ω₀/ω)⁴),   α = 8.1·10⁻³, β = 0.74       [m²·s]
//    whose variance is m₀ = α U⁴/(4β g²), so H_s = 4√m₀ = 2√(α/β)·U²/g ≈ 0.21·U²/g, and
//    whose peak is at ω_p = (4β/5)^¼·g/U ≈ 0.877·g/U.
//  - Deep-water dispersion ω² = g·k turns it into a wavenumber spectrum S_k(k) = S(ω)·g/(2ω);
//    spread over directions by D(θ) = (2/π)·cos²(θ − θ_wind) on the half plane the wind blows
//    towards, Ψ(k) = S_k(|k|)·D(θ)/|k| per unit area of the k plane (∫Ψ d²k = m₀).
//  - White noise filtered by it (Mastin et al.): on the N×N lattice k = (2π/L)·(i, j),
//    complex Gaussian coefficients G_k with E|G_k|² = ½(Ψ(k) + Ψ(−k))·Δk², G_{−k} = conj(G_k)
//    so that the field is real (a static height field cannot tell k from −k), no constant
//    and no Nyquist terms. One inverse FFT gives the heights h (tests), one more the slopes
//    (∂h/∂x, ∂h/∂z) from the spectral derivatives i·k·G_k (packed as sx + i·sz).
//  - The tile repeats over the whole plane.
//
// Shading an eye ray that reaches the plane at distance d (world):
//  - Normal-map filtering by distance: the slopes and their squared length are stored as a
//    mip pyramid (2×2 box means, periodic). The pixel's footprint on the plane is d·δ across
//    the view and d·δ/|dir.y| along it (δ the pixel's angle); the level is log2 of
//    max(across, along/4) over the sample spacing, blended between the two nearest levels
//    (trilinear), so ripples smaller than a pixel average out instead of aliasing into moiré
//    at the horizon. What the filter averages away is not flat water: its slope variance
//    σ² = E|s|² − |E s|² (the second moment of LEAN mapping, Olano & Baker 2010) tilts the
//    normal towards the camera by σ/√2, the RMS slope along the view — at grazing angles the
//    facets one sees most are those facing one, which reflect higher, bluer sky at a lower
//    Fresnel factor; so the far sea stays darker than the horizon instead of turning into a
//    mirror of it.
//  - n = normalize(−∂h/∂x, 1, −∂h/∂z); the reflected ray r = dir − 2(dir·n)n marches the cloud
//    grid from the sea point like an eye ray, with the same shading model, over the sky in
//    direction r (a reflected ray that a steep facet sends below the horizon is mirrored up),
//    at kReflectedStepFactor (2) times the eye rays' step: what it gathers is seen through
//    F < 1 and the waves, and the reflected rays are a third of a sea picture's rays.
//  - Fresnel after Schlick, F = F₀ + (1 − F₀)(1 − cos θ)⁵, cos θ = −dir·n, F₀ = 0.02 (water):
//        L_sea = F·L_reflected + (1 − F)·color·(1 − s·(1 − T_sun))
//    where T_sun is the light pass's sun transmittance at the sea point (the clouds' shadows
//    on the water) and s = shading.cast_shadow_strength (no light pass: T_sun = 1).
//  - Aerial perspective (Koschmieder): over a distance d the scene's radiance is blended
//    towards the sky's horizon colour L_h by the transmittance f = exp(−σd), σ = 3.912/V
//    (V = visibility: contrast falls to 2 % at V),
//        L = f·L_scene + (1 − f)·L_h
//    applied to the sea at its distance and to the clouds' own light at their opacity-weighted
//    mean distance (the sky itself already is the colour of the air). So the sea meets the sky
//    at the horizon and far clouds fade into it, as in a photograph.
//  - A camera at or under the surface (ocean above the camera): every ray sees the water's
//    colour, and cloudrender says so in a note.
#pragma once

#include "cloudbake/format/scene.h"
#include "cloudbake/vecmath.h"

#include <cstdint>
#include <vector>

namespace cloudbake::render {

struct Ray;
class Camera;

constexpr double kGravity = 9.80665;       // m/s²
constexpr double kPiersonAlpha = 8.1e-3;   // Pierson & Moskowitz (1964), dimensionless
constexpr double kPiersonBeta = 0.74;
constexpr double kWaterF0 = 0.02;          // Schlick's F₀ for water (n ≈ 1.33)
constexpr double kOceanBytesPerSample = 48.0;  // spectrum, FFT work and tmp buffers, slope mips (3 floats × 4/3)

// S(ω) of the Pierson–Moskowitz spectrum, m²·s (0 for ω ≤ 0 or U ≤ 0).
double piersonMoskowitz(double omega, double windSpeed);
double piersonMoskowitzPeak(double windSpeed);            // ω_p, rad/s
double significantWaveHeight(double windSpeed);           // 2√(α/β)·U²/g, metres
double oceanPatchSize(const format::Ocean& o);            // patch_size, or 30·U²/g (at least 1 m)
double oceanBytes(int resolution);                        // the estimate checked before allocating
// Error(Limit), naming /ocean/resolution, when the tile would not fit in half the memory.
void checkOceanMemory(const format::Ocean& o);

// Slopes filtered over a footprint, and the variance of the slopes the filter averaged away.
struct FilteredSlope {
    double sx = 0, sz = 0;
    double lostVariance = 0;
};

// The synthesized tile (absent for wind_speed 0: the plane is flat).
class OceanSurface {
public:
    // withHeights: keep the height field too (tests); rendering needs only the slopes.
    explicit OceanSurface(const format::Ocean& o, bool withHeights = false);

    int resolution() const { return mN; }
    double patchSize() const { return mL; }
    int levels() const { return int(mLevelOffset.size()); }
    const std::vector<float>& heights() const { return mHeights; }  // h[j·N + i] at (x, z) = (i, j)·L/N, metres
    // The slopes (∂h/∂x, ∂h/∂z) at world (x, z) filtered over a footprint of `footprint` metres.
    FilteredSlope slopes(double x, double z, double footprint) const;
    // Slopes at one level, bilinear (tests).
    void slopesAtLevel(int level, double x, double z, double& sx, double& sz) const;
    uint64_t bytes() const;

private:
    static constexpr int kChannels = 3;  // ∂h/∂x, ∂h/∂z, (∂h/∂x)² + (∂h/∂z)²
    void sampleLevel(int level, double x, double z, double out[kChannels]) const;
    int mN = 0;
    double mL = 0;
    std::vector<float> mHeights;
    std::vector<float> mSlopes;  // interleaved sx, sz, |s|², all levels
    std::vector<size_t> mLevelOffset;
};

// What the eye rays need of the sea, fixed per image.
struct OceanView {
    format::Ocean params;
    const OceanSurface* surface = nullptr;  // null: mirror-flat
    double pixelAngle = 0;   // δ, radians per pixel
    double sigma = 0;        // haze extinction 3.912/visibility per metre (0: no haze)
    Vec3 hazeColor;          // the sky's horizon colour
    bool cameraUnderwater = false;
};
OceanView makeOceanView(const format::Ocean& o, const OceanSurface* surface, const Camera& camera, const format::Background& bg);

// An eye ray that reaches the plane: where, how far, the reflected ray and Fresnel's F.
struct SeaHit {
    Vec3 point;
    double distance = 0;
    Vec3 reflected;  // unit, y > 0
    double fresnel = 0;
};
// False when the ray does not reach the plane (camera above it, looking up or level).
bool hitSea(const OceanView& v, const Ray& eye, SeaHit& hit);
// L_sea from the radiance gathered along the reflected ray and the sun transmittance there.
Vec3 seaRadiance(const OceanView& v, const SeaHit& hit, const Vec3& reflected, double sunT, double shadowStrength);
// f = exp(−σd), the aerial-perspective transmittance over d metres.
double hazeTransmittance(const OceanView& v, double distance);

} // namespace cloudbake::render
