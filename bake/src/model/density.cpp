// The density field, Taxén (1999) eq. 2.47–2.49 (see density.h for the definitions).
#include "cloudbake/bake/density.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cloudbake::bake {
namespace {
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
}

Vec3 FieldEllipsoid::normalized(const Vec3& p) const
{
    const double dx = p[0] - center[0], dy = p[1] - center[1], dz = p[2] - center[2];
    // R_yᵀ · d: undo the instance's rotation about +y.
    const double lx = cosY * dx - sinY * dz;
    const double lz = sinY * dx + cosY * dz;
    return {lx / radii[0], dy / radii[1], lz / radii[2]};
}

float FieldEllipsoid::thresholdAt(double r2) const
{
    // eq. 2.48: t = t_B · ‖P_i‖^n (n = 2 and 1 are common; skip pow for them).
    double rn;
    if (n == 2.0) rn = r2;
    else if (n == 1.0) rn = std::sqrt(r2);
    else if (n == 0.0) rn = 1.0;
    else rn = std::pow(r2, 0.5 * n);
    return float(t_B * rn);
}

Vec3 FieldEllipsoid::velocityAt(const Vec3& p) const
{
    if (growthRate[0] == 0.0 && growthRate[1] == 0.0 && growthRate[2] == 0.0) return velocity;
    const Vec3 P = normalized(p);
    const double gx = growthRate[0] * P[0], gy = growthRate[1] * P[1], gz = growthRate[2] * P[2];
    // R_y maps local (x, z) to world (x c + z s, −x s + z c), as buildDensityField's toWorld.
    return {velocity[0] + cosY * gx + sinY * gz, velocity[1] + gy, velocity[2] - sinY * gx + cosY * gz};
}

double FieldEllipsoid::minRadius() const { return std::min({radii[0], radii[1], radii[2]}); }

DensityField::DensityField(std::vector<FieldEllipsoid> ellipsoids, std::vector<Noise> noises, FlowAngles flow)
    : mEllipsoids(std::move(ellipsoids)), mNoises(std::move(noises)), mFlow(flow)
{
    mAll.resize(mEllipsoids.size());
    for (const FieldEllipsoid& e : mEllipsoids) mHasMeshes = mHasMeshes || e.mesh;
    for (size_t i = 0; i < mAll.size(); ++i) mAll[i] = uint32_t(i);
    for (size_t i = 0; i < mEllipsoids.size(); ++i)
        for (int k = 0; k < 3; ++k) {
            mBoxMin[size_t(k)] = i == 0 ? mEllipsoids[i].boxMin[size_t(k)] : std::min(mBoxMin[size_t(k)], mEllipsoids[i].boxMin[size_t(k)]);
            mBoxMax[size_t(k)] = i == 0 ? mEllipsoids[i].boxMax[size_t(k)] : std::max(mBoxMax[size_t(k)], mEllipsoids[i].boxMax[size_t(k)]);
        }
}

float DensityField::contribution(size_t i, const Vec3& p) const
{
    const FieldEllipsoid& e = mEllipsoids[i];
    const Vec3 P = e.normalized(p);
    const double r2 = e.mesh ? e.mesh->r2At(p) : P[0] * P[0] + P[1] * P[1] + P[2] * P[2];
    if (!(r2 < 1.0)) return 0.0f;  // outside: ρ_i = 0 (eq. 2.49 sums only containing ellipsoids)

    const float t = e.thresholdAt(r2);  // eq. 2.48

    // Noise coordinates: the thesis's q_i = scale·P_i + c_i, or world space p / feature_size.
    Vec3 q;
    if (e.space == NoiseSpace::Ellipsoid)
        q = {e.scale * P[0] + e.noiseOrigin[0], e.scale * P[1] + e.noiseOrigin[1], e.scale * P[2] + e.noiseOrigin[2]};
    else
        q = {(p[0] - e.noiseShift[0]) * e.invFeature, (p[1] - e.noiseShift[1]) * e.invFeature,
             (p[2] - e.noiseShift[2]) * e.invFeature};

    // eq. 2.47: ρ_i = Turbulence(q_i) where it exceeds t, else 0.
    return thresholdedTurbulence(mNoises[e.noiseIndex], q, e.octaves, t, mFlow.data()) * e.densityScale;
}

namespace {

// Ellipsoids that share one noise field: world space, same permutation, octaves and scale.
bool sameWorldNoise(const FieldEllipsoid& a, const FieldEllipsoid& b)
{
    return a.space == NoiseSpace::World && b.space == NoiseSpace::World && a.noiseIndex == b.noiseIndex &&
           a.octaves == b.octaves && a.invFeature == b.invFeature && a.noiseShift[0] == b.noiseShift[0] &&
           a.noiseShift[1] == b.noiseShift[1] && a.noiseShift[2] == b.noiseShift[2];
}

} // namespace

float DensityField::densityOver(const uint32_t* indices, size_t count, const Vec3& p) const
{
    // eq. 2.49: ρ(P) = Σ ρ_i over the ellipsoids containing P, in ascending index order.
    float rho = 0.0f;
    size_t k = 0;
    while (k < count) {
        const FieldEllipsoid& e = mEllipsoids[indices[k]];
        if (e.space != NoiseSpace::World) {
            rho += contribution(indices[k], p);
            ++k;
            continue;
        }
        // World space: one Turbulence serves every ellipsoid of the run (same q = p / feature_size).
        // Evaluated once against the smallest threshold t_min, it yields exactly each ρ_i:
        // T > t_i ⇒ T > t_min, so the early exit never drops a value any ellipsoid keeps.
        constexpr size_t kRun = 32;
        float t[kRun];
        bool inside[kRun];
        size_t n = 0;
        float tMin = 0.0f;
        bool any = false;
        while (k + n < count && n < kRun && sameWorldNoise(e, mEllipsoids[indices[k + n]])) {
            const FieldEllipsoid& ei = mEllipsoids[indices[k + n]];
            const Vec3 P = ei.normalized(p);
            const double r2 = ei.mesh ? ei.mesh->r2At(p) : P[0] * P[0] + P[1] * P[1] + P[2] * P[2];
            inside[n] = r2 < 1.0;
            t[n] = inside[n] ? ei.thresholdAt(r2) : 0.0f;
            if (inside[n]) {
                tMin = any ? std::min(tMin, t[n]) : t[n];
                any = true;
            }
            ++n;
        }
        if (any) {
            const Vec3 q = {(p[0] - e.noiseShift[0]) * e.invFeature, (p[1] - e.noiseShift[1]) * e.invFeature,
                            (p[2] - e.noiseShift[2]) * e.invFeature};
            const float T = thresholdedTurbulence(mNoises[e.noiseIndex], q, e.octaves, tMin, mFlow.data());
            for (size_t j = 0; j < n; ++j)
                if (inside[j]) rho += (T > t[j] ? T : 0.0f) * mEllipsoids[indices[k + j]].densityScale;
        }
        k += n;
    }
    return rho;
}

namespace {

constexpr size_t kLeafVoxels = 512;
constexpr size_t kMaxRun = 32;  // densityOver()'s kRun

// Per-thread buffers of densityLeaf() (about 100 KiB, reused for every leaf).
struct LeafScratch {
    double px[kLeafVoxels], py[kLeafVoxels], pz[kLeafVoxels];  // world positions
    double qx[kLeafVoxels], qy[kLeafVoxels], qz[kLeafVoxels];  // noise coordinates of the listed voxels
    float t[kLeafVoxels], T[kLeafVoxels];                       // their thresholds and Turbulence
    uint16_t voxel[kLeafVoxels];                                // the listed voxels
    double P0[kLeafVoxels], P1[kLeafVoxels], P2[kLeafVoxels], r2[kLeafVoxels];  // one ellipsoid's P and ‖P‖²
    float tj[kMaxRun][kLeafVoxels];                             // thresholds per ellipsoid (+inf outside)
    double w[kLeafVoxels], vx[kLeafVoxels], vy[kLeafVoxels], vz[kLeafVoxels];  // velocity: Σc_i, Σc_i·v_i
};

LeafScratch& leafScratch()
{
    thread_local std::unique_ptr<LeafScratch> s = std::make_unique<LeafScratch>();
    return *s;
}

} // namespace

namespace {

// FieldEllipsoid::normalized() and r² = ‖P‖² for the 512 voxels at once, the same double
// operations in the same order per voxel (simple loops the compiler vectorises; no FMA in this
// file), so each value equals the per-voxel call bit for bit.
void normalizeLeaf(const FieldEllipsoid& e, const LeafScratch& S, double* P0, double* P1, double* P2, double* r2)
{
    const double cx = e.center[0], cy = e.center[1], cz = e.center[2], c = e.cosY, s = e.sinY;
    const double ax = e.radii[0], ay = e.radii[1], az = e.radii[2];
    for (size_t v = 0; v < kLeafVoxels; ++v) {
        const double dx = S.px[v] - cx, dy = S.py[v] - cy, dz = S.pz[v] - cz;
        const double lx = c * dx - s * dz;
        const double lz = s * dx + c * dz;
        const double x = lx / ax, y = dy / ay, z = lz / az;
        P0[v] = x, P1[v] = y, P2[v] = z;
        r2[v] = x * x + y * y + z * z;
    }
}

// FieldEllipsoid::thresholdAt() where r² < 1, +inf elsewhere (no Turbulence exceeds it).
void thresholdsLeaf(const FieldEllipsoid& e, const double* r2, float* t)
{
    constexpr float kInf = std::numeric_limits<float>::infinity();
    if (e.n == 2.0) {
        const double tB = double(e.t_B);
        for (size_t v = 0; v < kLeafVoxels; ++v) t[v] = r2[v] < 1.0 ? float(tB * r2[v]) : kInf;  // thresholdAt's n = 2 case
    } else {
        for (size_t v = 0; v < kLeafVoxels; ++v) t[v] = r2[v] < 1.0 ? e.thresholdAt(r2[v]) : kInf;
    }
}

} // namespace

size_t DensityField::densityLeaf(const uint32_t* indices, size_t count, const int32_t origin[3], double voxelSize,
                                 float* out, float* velocity) const
{
    LeafScratch& S = leafScratch();
    // The velocity's sums: the contribution c (the float the density adds) weighs v_i(p).
    const auto addVelocity = [&](const FieldEllipsoid& e, size_t v, float c) {
        if (!velocity || !(c > 0.0f)) return;
        const Vec3 u = e.velocityAt({S.px[v], S.py[v], S.pz[v]});
        S.w[v] += double(c);
        S.vx[v] += double(c) * u[0];
        S.vy[v] += double(c) * u[1];
        S.vz[v] += double(c) * u[2];
    };
    if (velocity)
        for (size_t v = 0; v < kLeafVoxels; ++v) S.w[v] = S.vx[v] = S.vy[v] = S.vz[v] = 0.0;
    for (size_t v = 0; v < kLeafVoxels; ++v) {
        // The baker's world position: index (int) times the voxel size, in double.
        S.px[v] = double(origin[0] + int32_t(v >> 6)) * voxelSize;
        S.py[v] = double(origin[1] + int32_t((v >> 3) & 7)) * voxelSize;
        S.pz[v] = double(origin[2] + int32_t(v & 7)) * voxelSize;
        out[v] = 0.0f;
    }
    size_t evaluated = 0;
    size_t k = 0;
    while (k < count) {
        const FieldEllipsoid& e = mEllipsoids[indices[k]];
        size_t listed = 0;
        if (e.space != NoiseSpace::World) {
            // contribution(): inside voxels only, q_i = scale·P_i + c_i, threshold of eq. 2.48.
            normalizeLeaf(e, S, S.P0, S.P1, S.P2, S.r2);
            if (e.mesh) e.mesh->leafR2(origin, S.r2);  // ‖P_i‖² from the mesh's depth
            thresholdsLeaf(e, S.r2, S.tj[0]);
            for (size_t v = 0; v < kLeafVoxels; ++v) {
                if (!(S.r2[v] < 1.0)) continue;
                S.t[listed] = S.tj[0][v];
                S.qx[listed] = e.scale * S.P0[v] + e.noiseOrigin[0];
                S.qy[listed] = e.scale * S.P1[v] + e.noiseOrigin[1];
                S.qz[listed] = e.scale * S.P2[v] + e.noiseOrigin[2];
                S.voxel[listed++] = uint16_t(v);
            }
            thresholdedTurbulenceBatch(mNoises[e.noiseIndex], S.qx, S.qy, S.qz, S.t, e.octaves, listed, S.T, mFlow.data());
            for (size_t m = 0; m < listed; ++m) {
                const float c = S.T[m] * e.densityScale;
                out[S.voxel[m]] += c;
                addVelocity(e, S.voxel[m], c);
            }
            evaluated += listed;
            ++k;
            continue;
        }
        // A world-space run, as densityOver(): one Turbulence per voxel against the smallest
        // threshold of the run's ellipsoids containing it.
        size_t n = 0;
        while (k + n < count && n < kMaxRun && sameWorldNoise(e, mEllipsoids[indices[k + n]])) ++n;
        for (size_t j = 0; j < n; ++j) {
            const FieldEllipsoid& ei = mEllipsoids[indices[k + j]];
            normalizeLeaf(ei, S, S.P0, S.P1, S.P2, S.r2);
            if (ei.mesh) ei.mesh->leafR2(origin, S.r2);
            thresholdsLeaf(ei, S.r2, S.tj[j]);
        }
        for (size_t v = 0; v < kLeafVoxels; ++v) {
            // The smallest threshold of the ellipsoids containing v (+inf: none does).
            float tMin = S.tj[0][v];
            for (size_t j = 1; j < n; ++j) tMin = std::min(tMin, S.tj[j][v]);
            if (!(tMin < std::numeric_limits<float>::infinity())) continue;
            S.t[listed] = tMin;
            // p − 0 = p exactly: a still cloud's q is p / feature_size as before.
            S.qx[listed] = (S.px[v] - e.noiseShift[0]) * e.invFeature;
            S.qy[listed] = (S.py[v] - e.noiseShift[1]) * e.invFeature;
            S.qz[listed] = (S.pz[v] - e.noiseShift[2]) * e.invFeature;
            S.voxel[listed++] = uint16_t(v);
        }
        thresholdedTurbulenceBatch(mNoises[e.noiseIndex], S.qx, S.qy, S.qz, S.t, e.octaves, listed, S.T, mFlow.data());
        for (size_t m = 0; m < listed; ++m) {
            const float T = S.T[m];
            if (!(T > 0.0f)) continue;  // T = 0 would add only zeros: rho + (±0) = rho (rho is never −0)
            const size_t v = S.voxel[m];
            for (size_t j = 0; j < n; ++j)
                if (T > S.tj[j][v]) {
                    const float c = T * mEllipsoids[indices[k + j]].densityScale;
                    out[v] += c;
                    addVelocity(mEllipsoids[indices[k + j]], v, c);
                }
        }
        evaluated += listed;
        k += n;
    }
    if (velocity)
        for (size_t v = 0; v < kLeafVoxels; ++v) {
            const bool any = S.w[v] > 0.0;
            velocity[3 * v + 0] = any ? float(S.vx[v] / S.w[v]) : 0.0f;
            velocity[3 * v + 1] = any ? float(S.vy[v] / S.w[v]) : 0.0f;
            velocity[3 * v + 2] = any ? float(S.vz[v] / S.w[v]) : 0.0f;
        }
    return evaluated;
}

float DensityField::density(const Vec3& p) const
{
    // Same order and arithmetic as the baker's densityOver(), so sparse and dense evaluations
    // agree exactly.
    return densityOver(mAll.data(), mAll.size(), p);
}

void DensityField::prepareMeshes() const
{
    for (const FieldEllipsoid& e : mEllipsoids)
        if (e.mesh) e.mesh->build();
}

bool DensityField::mayTouchBall(size_t i, const Vec3& c, double radius) const
{
    if (mEllipsoids[i].mesh) {
        // A mesh: the ball against its vertices' box.
        const FieldEllipsoid& e = mEllipsoids[i];
        double d2 = 0.0;
        for (int k = 0; k < 3; ++k) {
            const double lo = e.boxMin[size_t(k)] - c[size_t(k)], hi = c[size_t(k)] - e.boxMax[size_t(k)];
            const double out = std::max({lo, hi, 0.0});
            d2 += out * out;
        }
        return d2 <= radius * radius;
    }
    // P is Lipschitz with constant 1/minRadius, so a ball of radius r around c maps into a
    // ball of radius r/minRadius around P(c): it can reach ‖P‖ < 1 only if ‖P(c)‖ < 1 + that.
    const FieldEllipsoid& e = mEllipsoids[i];
    const Vec3 P = e.normalized(c);
    const double reach = 1.0 + radius / e.minRadius();
    return P[0] * P[0] + P[1] * P[1] + P[2] * P[2] < reach * reach;
}

DensityField buildDensityField(const std::vector<Instance>& instances, double voxelSize, const FrameTime& time)
{
    std::vector<FieldEllipsoid> out;
    std::vector<Noise> noises;
    noises.reserve(instances.size());
    const bool moving = time.t != 0.0;  // t = 0 skips the motion arithmetic: the still bake's bytes
    for (size_t ii = 0; ii < instances.size(); ++ii) {
        const Instance& inst = instances[ii];
        const Template& t = *inst.tmpl;
        const uint32_t noiseIndex = uint32_t(noises.size());
        noises.emplace_back(inst.noiseSeed);
        const double theta = inst.rotate_y * kDegToRad;
        const double c = std::cos(theta), s = std::sin(theta);
        // world = translate + R_y(θ)·(scale·local); R_y maps (x, z) to (x c + z s, −x s + z c).
        auto toWorld = [&](const Vec3& translate, const Vec3& local) {
            const Vec3 l = {local[0] * inst.scale, local[1] * inst.scale, local[2] * inst.scale};
            return Vec3{translate[0] + c * l[0] + s * l[2], translate[1] + l[1], translate[2] - s * l[0] + c * l[2]};
        };
        Vec3 translateNow = inst.translate;
        if (moving)
            for (int k = 0; k < 3; ++k) translateNow[k] = inst.translate[k] + (inst.velocity[k] + time.wind[k]) * time.t;
        // What a shape takes from its template and instance, ellipsoid or mesh. Octaves: the
        // thesis's loop with pixelsize = one voxel in the noise domain (density.h).
        auto setShared = [&](FieldEllipsoid& e, double minRadius) {
            if (moving && t.noise.space == NoiseSpace::World)
                e.noiseShift = {time.wind[0] * time.t, time.wind[1] * time.t, time.wind[2] * time.t};
            e.cosY = c;
            e.sinY = s;
            e.space = t.noise.space;
            e.scale = t.noise.scale;
            e.invFeature = 1.0 / t.noise.feature_size;
            const double pixelSize = t.noise.space == NoiseSpace::Ellipsoid ? voxelSize * t.noise.scale / minRadius
                                                                            : voxelSize * e.invFeature;
            e.octaves = t.noise.octaves > 0 ? t.noise.octaves : octavesForPixelSize(pixelSize);
            e.t_B = float(t.threshold.boundary);
            e.n = t.threshold.falloff;
            e.densityScale = float(t.density_scale);
            e.noiseIndex = noiseIndex;
            e.instanceIndex = uint32_t(ii);
        };
        // The instance's world velocity: its own and the wind's (translateNow's rate).
        const Vec3 instanceVelocity = {inst.velocity[0] + time.wind[0], inst.velocity[1] + time.wind[1], inst.velocity[2] + time.wind[2]};
        for (const Ellipsoid& el : inst.ellipsoids) {
            FieldEllipsoid e;
            // The ellipsoid at t (template space): centre + velocity·t, radii + growth·t.
            Vec3 centerNow = el.center, radiiNow = el.radii;
            if (moving) {
                for (int k = 0; k < 3; ++k) {
                    centerNow[k] = el.center[k] + el.velocity[k] * time.t;
                    radiiNow[k] = el.radii[k] + el.growth[k] * time.t;
                }
                if (!(radiiNow[0] > 0.0 && radiiNow[1] > 0.0 && radiiNow[2] > 0.0)) continue;  // shrunk away
            }
            e.center = toWorld(translateNow, centerNow);
            e.noiseOrigin = moving ? toWorld(inst.translate, el.center) : e.center;  // the centre at t = 0
            e.radii = {radiiNow[0] * inst.scale, radiiNow[1] * inst.scale, radiiNow[2] * inst.scale};
            // Octaves from the radii at t = 0, so that the count stays the same over a sequence.
            setShared(e, std::min({el.radii[0], el.radii[1], el.radii[2]}) * inst.scale);
            // e.center's rate: the instance's, plus R_y·(scale·velocity) (toWorld's linear part).
            {
                const Vec3 l = {el.velocity[0] * inst.scale, el.velocity[1] * inst.scale, el.velocity[2] * inst.scale};
                e.velocity = {instanceVelocity[0] + c * l[0] + s * l[2], instanceVelocity[1] + l[1],
                              instanceVelocity[2] - s * l[0] + c * l[2]};
                e.growthRate = {el.growth[0] * inst.scale, el.growth[1] * inst.scale, el.growth[2] * inst.scale};
            }
            // World box of the rotated ellipsoid: half extents of R·diag(a,b,c) along x, y, z.
            const double hx = std::hypot(c * e.radii[0], s * e.radii[2]);
            const double hz = std::hypot(s * e.radii[0], c * e.radii[2]);
            const Vec3 h = {hx, e.radii[1], hz};
            for (int k = 0; k < 3; ++k) {
                e.boxMin[size_t(k)] = e.center[size_t(k)] - h[size_t(k)];
                e.boxMax[size_t(k)] = e.center[size_t(k)] + h[size_t(k)];
            }
            out.push_back(e);
        }
        for (const format::MeshShape& ms : t.meshes) {
            const format::MeshGeometry& g = *ms.geometry;
            FieldEllipsoid e;
            // Template space: translate + scale·v; the box's centre and half sizes frame the noise.
            const auto local = [&](const Vec3& v) {
                return Vec3{ms.translate[0] + ms.scale * v[0], ms.translate[1] + ms.scale * v[1], ms.translate[2] + ms.scale * v[2]};
            };
            const Vec3 lo = local(g.boxMin), hi = local(g.boxMax);
            const Vec3 centre = {(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2};
            std::vector<Vec3> world(g.vertices.size());
            for (size_t v = 0; v < world.size(); ++v) world[v] = toWorld(translateNow, local(g.vertices[v]));
            e.center = toWorld(translateNow, centre);
            e.noiseOrigin = moving ? toWorld(inst.translate, centre) : e.center;
            e.radii = {(hi[0] - lo[0]) / 2 * inst.scale, (hi[1] - lo[1]) / 2 * inst.scale, (hi[2] - lo[2]) / 2 * inst.scale};
            setShared(e, e.minRadius());
            e.velocity = instanceVelocity;  // a mesh moves with its instance only
            e.meshVolume = g.volume * std::pow(ms.scale * inst.scale, 3.0);
            // The world box of the placed vertices the faces use (unused vertices do not count).
            e.boxMin = e.boxMax = world[g.triangles[0][0]];
            for (const auto& tri : g.triangles)
                for (uint32_t v : tri)
                    for (size_t k = 0; k < 3; ++k) {
                        e.boxMin[k] = std::min(e.boxMin[k], world[v][k]);
                        e.boxMax[k] = std::max(e.boxMax[k], world[v][k]);
                    }
            e.mesh = std::make_shared<const MeshDepth>(std::move(world), ms.geometry, voxelSize, ms.path);
            out.push_back(std::move(e));
        }
    }
    return DensityField(std::move(out), std::move(noises), FlowAngles(time.evolution, time.t));
}

} // namespace cloudbake::bake
