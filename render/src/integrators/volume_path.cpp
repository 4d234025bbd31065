#include "integrators/volume_path.h"

#include "cloudbake/render/light.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/ocean.h"

#include <algorithm>
#include <cmath>

namespace cloudbake::render::reference {

namespace {

constexpr double kPi = 3.14159265358979323846;

// An exponential optical depth (mean 1): −ln u from one 32-bit draw, u = (k + ½)·2⁻³² in (0, 1),
// by the float logarithm (accurate to float precision, a third of the double one's cost);
// the largest depth is 22.9, whose tail beyond weighs e^−22.9 ≈ 1e−10.
inline double exponential(SampleRng& rng)
{
    const float u = float(double(rng.next()) * 0x1p-32 + 0x1p-33);
    return -double(std::log(u));
}

} // namespace

TracerSettings tracerSettings(const RenderScene& scene, const OceanView* ocean, bool transparent)
{
    TracerSettings s;
    const ShadingParams& sp = scene.shading;
    s.kappa = sp.kappa;
    s.albedo = std::min(1.0, std::max(0.0, sp.albedo));
    s.g = anisotropyFromU(sp.anisotropy_u);
    s.phase = sp.phase;
    const double l = length(scene.sun.direction);
    s.sunDir = l > 0 ? scene.sun.direction * (1.0 / l) : Vec3{0, 1, 0};
    s.sunIrradiance = scene.sun.color * scene.sun.strength;
    s.background = scene.background;
    s.ocean = ocean;
    s.shadowStrength = std::min(1.0, std::max(0.0, sp.cast_shadow_strength));
    s.transparent = transparent;
    return s;
}

Vec3 samplePhase(format::PhaseFunction f, double g, const Vec3& d, double u1, double u2, double& weight)
{
    double cosT;
    if (std::abs(g) < 1e-3) {
        cosT = 1.0 - 2.0 * u1;
    } else {
        const double s = (1.0 - g * g) / (1.0 - g + 2.0 * g * u1);
        cosT = (1.0 + g * g - s * s) / (2.0 * g);
    }
    cosT = std::min(1.0, std::max(-1.0, cosT));
    weight = 1.0;
    if (f == format::PhaseFunction::CornetteShanks) weight = 3.0 * (1.0 + cosT * cosT) / (2.0 * (2.0 + g * g));
    const double sinT = std::sqrt(std::max(0.0, 1.0 - cosT * cosT));
    // The azimuth's cosine and sine in float (accurate to 1e−7, half the double pair's cost).
    const float phi = float(2.0 * kPi * u2);
    const double cosP = double(std::cos(phi)), sinP = double(std::sin(phi));
    // An orthonormal basis around d (Duff et al. 2017).
    const double sign = std::copysign(1.0, d.z);
    const double a = -1.0 / (sign + d.z), b = d.x * d.y * a;
    const Vec3 t1{1.0 + sign * d.x * d.x * a, sign * b, -sign * d.x};
    const Vec3 t2{b, sign + d.y * d.y * a, -d.y};
    const Vec3 w = t1 * (sinT * cosP) + t2 * (sinT * sinP) + d * cosT;
    return w * (1.0 / length(w));
}

VolumePathTracer::VolumePathTracer(const FogGrid& grid, const MajorantGrid& majorants, const TracerSettings& s)
    : mSampler(grid), mData(grid.empty() ? nullptr : &grid.data()), mMaj(majorants), mS(s), mEmpty(grid.empty() || majorants.empty())
{
    if (mEmpty) return;
    const Affine& m = mData->worldToIndex;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) mLinear[r][c] = m.m[r][c];
    // A similarity maps every direction to the same length: rows orthogonal and of equal length.
    double n2[3], off = 0;
    for (int r = 0; r < 3; ++r) n2[r] = mLinear[r][0] * mLinear[r][0] + mLinear[r][1] * mLinear[r][1] + mLinear[r][2] * mLinear[r][2];
    for (int r = 0; r < 3; ++r)
        for (int q = r + 1; q < 3; ++q)
            off = std::max(off, std::abs(mLinear[r][0] * mLinear[q][0] + mLinear[r][1] * mLinear[q][1] + mLinear[r][2] * mLinear[q][2]));
    const double tol = 1e-12 * n2[0];
    if (n2[0] > 0 && std::isfinite(n2[0]) && std::abs(n2[1] - n2[0]) <= tol && std::abs(n2[2] - n2[0]) <= tol && off <= tol)
        mScale = std::sqrt(n2[0]);
    double d[3], len;
    if (!indexDirection(s.sunDir, d, len)) return;
    mSunDirIndex.world = s.sunDir;
    std::copy(d, d + 3, mSunDirIndex.d);
    mSunDirIndex.len = len;
}

bool VolumePathTracer::indexDirection(const Vec3& w, double d[3], double& len) const
{
    for (int c = 0; c < 3; ++c) d[c] = w.x * mLinear[0][c] + w.y * mLinear[1][c] + w.z * mLinear[2][c];
    if (mScale > 0) {
        len = mScale;
    } else {
        len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        if (!(len > 0) || !std::isfinite(len)) return false;
    }
    const double inv = 1.0 / len;
    for (int c = 0; c < 3; ++c) d[c] *= inv;
    return true;
}

bool VolumePathTracer::toIndex(const Ray& r, double tMax, IndexSegment& s)
{
    if (mEmpty || !(mS.kappa > 0)) return false;
    const Vec3 oI = mData->worldToIndex.apply(r.origin);
    s.o[0] = oI.x, s.o[1] = oI.y, s.o[2] = oI.z;
    if (r.dir.x == mSunDirIndex.world.x && r.dir.y == mSunDirIndex.world.y && r.dir.z == mSunDirIndex.world.z) {
        std::copy(mSunDirIndex.d, mSunDirIndex.d + 3, s.d);
        s.len = mSunDirIndex.len;
    } else if (!indexDirection(r.dir, s.d, s.len)) {
        return false;
    }
    // The majorant lattice (which covers the grid's widened node box) clips the segment.
    s.t0 = 0.0;
    s.t1 = tMax * s.len;
    return true;
}

bool VolumePathTracer::sampleCollision(const Ray& r, double tMax, SampleRng& rng, double& tHit)
{
    IndexSegment s;
    double tI;
    if (!toIndex(r, tMax, s) || !collide(s, rng, tI)) return false;
    tHit = tI / s.len;
    return true;
}

double VolumePathTracer::transmittance(const Ray& r, double tMax, SampleRng& rng)
{
    IndexSegment s;
    return toIndex(r, tMax, s) ? transmittanceIndex(s, rng) : 1.0;
}

bool VolumePathTracer::collide(const IndexSegment& s, SampleRng& rng, double& tI)
{
    // σ_t per index unit along this ray per unit density: κ · world length per index length.
    const double sigmaPerRho = mS.kappa / s.len;
    bool hit = false;
    // Decomposition tracking (Kutz et al. 2017): σ = σ_c + σ_r with the cell's minorant as the
    // control σ_c, whose collisions are real without a lookup, and delta tracking of the
    // residual against majorant − minorant; the first real collision of the two wins. Each
    // process's next event is an exponential optical depth drawn once and spent cell by cell
    // (the processes are Poisson with a piecewise constant rate), so that crossing a cell costs
    // no random number and no logarithm.
    // Drawn at the first cell of density (a ray that misses the cloud draws nothing).
    double depthC = -1, depthR = 0;
    mMaj.forEachSegment(s.o, s.d, s.t0, s.t1, [&](double ta, double tb, float M, float m) {
        if (!(M > 0.f)) return true;
        if (depthC < 0) {
            depthC = exponential(rng);
            depthR = exponential(rng);
        }
        const double sc = sigmaPerRho * double(m), range = double(M) - double(m), sr = sigmaPerRho * range;
        // Compared in optical depth, the divisions only where an event falls in the cell.
        const bool controlHere = depthC < sc * (tb - ta);
        const double tControl = controlHere ? ta + depthC / sc : std::numeric_limits<double>::infinity();
        double t = ta;
        for (;;) {
            const double tr = depthR < sr * (tb - t) ? t + depthR / sr : std::numeric_limits<double>::infinity();
            if (controlHere && tControl <= tr) {
                hit = true;
                tI = tControl;
                return false;
            }
            if (!(tr < tb)) {
                depthC = std::max(0.0, depthC - sc * (tb - ta));
                depthR = std::max(0.0, depthR - sr * (tb - t));
                return true;
            }
            t = tr;
            depthR = exponential(rng);
            const double p[3] = {s.o[0] + t * s.d[0], s.o[1] + t * s.d[1], s.o[2] + t * s.d[2]};
            ++mLookups;
            const float rho = mSampler.sample(p);
            if (rho > 0.f && rng.uniform() * range < double(rho) - double(m)) {
                hit = true;
                tI = t;
                return false;
            }
        }
    });
    return hit;
}

double VolumePathTracer::transmittanceIndex(const IndexSegment& s, SampleRng& rng)
{
    const double sigmaPerRho = mS.kappa / s.len;
    double T = 1.0;
    double depthR = exponential(rng);  // the residual's next event, spent cell by cell as in collide()
    // Residual ratio tracking (Novák et al. 2014) with the minorant as the control: the
    // control's transmittance is exact, the residual's is ratio-tracked against
    // majorant − minorant (factors in [0, 1]), with few steps and little variance in a core.
    mMaj.forEachSegment(s.o, s.d, s.t0, s.t1, [&](double ta, double tb, float M, float m) {
        if (!(M > 0.f)) return true;
        if (m > 0.f) T *= std::exp(-sigmaPerRho * double(m) * (tb - ta));
        const double range = double(M) - double(m);
        if (!(range > 0)) return true;
        const double sr = sigmaPerRho * range, inv = 1.0 / range;
        double t = ta;
        for (;;) {
            if (!(depthR < sr * (tb - t))) {
                depthR = std::max(0.0, depthR - sr * (tb - t));
                break;
            }
            const double tr = t + depthR / sr;
            t = tr;
            depthR = exponential(rng);
            const double p[3] = {s.o[0] + t * s.d[0], s.o[1] + t * s.d[1], s.o[2] + t * s.d[2]};
            ++mLookups;
            const float rho = mSampler.sample(p);
            const double res = (rho > 0.f ? double(rho) : 0.0) - double(m);
            T *= std::min(1.0, std::max(0.0, 1.0 - res * inv));
        }
        // Russian roulette once the estimate is small (as pbrt-v4's ratio tracking): unbiased,
        // and a shadow ray deep in a cloud stops after a few cells.
        if (T < 0.05) {
            if (rng.uniform() < 0.75) {
                T = 0.0;
                return false;
            }
            T /= 0.25;
        }
        return true;
    });
    return T;
}

PathSample VolumePathTracer::trace(const Ray& eye, SampleRng& rng)
{
    PathSample out;
    const OceanView* ocean = mS.ocean;
    if (ocean && ocean->cameraUnderwater) {
        // Under the surface the water is all a ray sees (as the marcher).
        out.L = ocean->params.color;
        out.alpha = 1.0;
        return out;
    }
    const bool sunLit = mS.sunIrradiance.x > 0 || mS.sunIrradiance.y > 0 || mS.sunIrradiance.z > 0;
    Ray ray = eye;
    double beta = 1.0;
    Vec3 L{0, 0, 0};
    bool primary = true;
    double haze = 1.0;  // the camera ray's aerial-perspective transmittance to its first event
    out.alpha = mS.transparent ? 0.0 : 1.0;
    auto firstEvent = [&](double distance) {
        if (!primary) return;
        primary = false;
        out.alpha = 1.0;
        if (ocean) haze = hazeTransmittance(*ocean, distance);
    };
    // The sun's transmittance from a point: the grid's, and none from below the sea.
    auto sunTransmittance = [&](const Vec3& p) {
        if (ocean && !(mS.sunDir.y > 0)) return 0.0;
        return transmittance(Ray{p, mS.sunDir}, std::numeric_limits<double>::infinity(), rng);
    };
    // The path in index space beside the world ray: a collision's point and the next
    // direction are carried over without mapping the ray again (the index point is exact where
    // the world point would be rounded twice), shadow rays start from the index point.
    const bool tracking = !mEmpty && mS.kappa > 0;
    const bool sunIndex = !std::isnan(mSunDirIndex.world.x);
    IndexSegment seg;
    bool segOk = tracking && toIndex(ray, std::numeric_limits<double>::infinity(), seg);
    for (;;) {
        SeaHit hit;
        const bool sea = ocean && hitSea(*ocean, ray, hit);
        seg.t1 = sea ? hit.distance * seg.len : std::numeric_limits<double>::infinity();
        double tI = 0;
        if (segOk && collide(seg, rng, tI)) {
            const double tc = tI / seg.len;
            if (primary) out.opacity = 1.0;
            firstEvent(tc);
            const Vec3 p = ray.origin + ray.dir * tc;
            const double pI[3] = {seg.o[0] + tI * seg.d[0], seg.o[1] + tI * seg.d[1], seg.o[2] + tI * seg.d[2]};
            if (sunLit) {
                // With the sun map, its transmittance as a control variate (TracerSettings::sunMap).
                // Without, the shadow ray is traced with probability q = min(1, c·4π·p(μ)) and
                // its term weighted by 1/q (Russian roulette on the phase value, c = neeScale):
                // where the phase function is small the term is small, and with g ≈ 0.7 that is
                // most of the sphere, so most shadow rays are saved for a small increase of the
                // variance.
                const double pf = phase(mS.phase, mS.g, dot(ray.dir, mS.sunDir));
                const bool belowSea = ocean && !(mS.sunDir.y > 0);
                auto shadowRay = [&]() {
                    if (!sunIndex) return 1.0;
                    IndexSegment sh;
                    std::copy(pI, pI + 3, sh.o);
                    std::copy(mSunDirIndex.d, mSunDirIndex.d + 3, sh.d);
                    sh.len = mSunDirIndex.len;
                    sh.t1 = std::numeric_limits<double>::infinity();
                    return transmittanceIndex(sh, rng);
                };
                if (belowSea) {
                    // No sun from below the sea.
                } else if (mS.sunMap) {
                    const double Tc = mS.sunMap->transmittance(Vec3{pI[0], pI[1], pI[2]});
                    const double q = std::min(1.0, 4.0 * kPi * pf * (mS.cvScale * Tc + mS.cvFloor));
                    double Ts = Tc;
                    if (q > 0 && (q >= 1.0 || rng.uniform() < q)) Ts += (shadowRay() - Tc) / q;
                    L = L + mS.sunIrradiance * (beta * mS.albedo * pf * Ts);
                } else {
                    const double q = std::min(1.0, 4.0 * kPi * pf * mS.neeScale);
                    if (q > 0 && (q >= 1.0 || rng.uniform() < q)) {
                        const double Ts = shadowRay();
                        if (Ts > 0) L = L + mS.sunIrradiance * (beta * mS.albedo * pf * Ts / q);
                    }
                }
            }
            beta *= mS.albedo;
            double w = 1.0;
            const double u1 = rng.uniform(), u2 = rng.uniform();
            const Vec3 nd = samplePhase(mS.phase, mS.g, ray.dir, u1, u2, w);
            beta *= w;
            ray = Ray{p, nd};
            std::copy(pI, pI + 3, seg.o);
            segOk = indexDirection(nd, seg.d, seg.len);
        } else if (sea) {
            firstEvent(hit.distance);
            Vec3 own = ocean->params.color * (1.0 - hit.fresnel);
            if (mS.shadowStrength > 0 && (own.x > 0 || own.y > 0 || own.z > 0))
                own = own * (1.0 - mS.shadowStrength * (1.0 - sunTransmittance(hit.point)));
            L = L + own * beta;
            beta *= hit.fresnel;
            ray = Ray{hit.point, hit.reflected};
            segOk = tracking && toIndex(ray, std::numeric_limits<double>::infinity(), seg);
        } else {
            if (!(primary && mS.transparent)) L = L + skyRadiance(mS.background, ray.dir) * beta;
            break;
        }
        ++out.bounces;
        if (!(beta > 0) || int(out.bounces) >= mS.maxBounces) break;
        if (out.bounces > 3 && beta < 1.0) {
            const double q = std::max(0.05, 1.0 - beta);
            if (rng.uniform() < q) break;
            beta /= 1.0 - q;
        }
    }
    if (haze < 1.0) L = L * haze + ocean->hazeColor * (1.0 - haze);
    out.L = L;
    return out;
}

} // namespace cloudbake::render::reference
