// The physical model's multiply scattered light field: light/scatter_field.h. The lattice
// is built in light/scatter_lattice.cpp, the photons planned in light/photon_sources.cpp and
// traced in light/photon_trace.cpp; here the deposits become the cells' radiance, smoothed,
// and are looked up.
#include "light/scatter_field.h"

#include "light/photon_sources.h"
#include "light/photon_trace.h"
#include "light/scatter_lattice.h"
#include "light/scatter_math.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

namespace cloudbake::render {

ScatterField::ScatterField(const FogGrid& grid, const ScatterFieldParams& P)
{
    const auto t0 = std::chrono::steady_clock::now();
    mSunColor = P.sunIrradiance;
    scatter::phaseMoments(P.phase, P.g, mMoment);
    if (grid.empty() || !(P.kappa > 0)) return;
    const FogGridData& d = grid.data();
    scatter::ScatterLattice lattice = scatter::buildScatterLattice(d, P.threads);
    for (int a = 0; a < 3; ++a) {
        mOrigin[a] = lattice.origin[a];
        mN[a] = lattice.n[a];
        mNb[a] = lattice.nb[a];
    }
    mInvCell = lattice.invCell;
    const size_t nSlots = lattice.slots();
    if (nSlots == 0) {
        mSlot.swap(lattice.slot);
        return;
    }
    mEmpty = false;
    const scatter::PhotonSources sources(lattice, d);
    auto sunShadows = std::make_unique<scatter::Shadows>();
    const scatter::PhotonBudget budget = scatter::planPhotons(P, sources, nSlots, *sunShadows);
    if (!budget.sunOn && !budget.skyOn) {
        // No light to scatter: every lookup is 0 (there are no cells to read).
        mEmpty = true;
        mSlot.swap(lattice.slot);
        return;
    }
    const scatter::PhotonDeposits dep = scatter::tracePhotons(grid, P, lattice, sources, budget, *sunShadows);
    mSlot.swap(lattice.slot);
    setCells(dep.acc, lattice.slotMass, budget.sunUnit, budget.skyUnit, P.kappa, std::fabs(d.indexToWorld.det3()));
    smooth(lattice.cell, P.kappa, std::fabs(d.indexToWorld.det3()), P.threads);
    mStats.photons = dep.photons;
    mStats.collisions = dep.collisions;
    mStats.nx = mN[0], mStats.ny = mN[1], mStats.nz = mN[2];
    mStats.cells = nSlots;
    mStats.cell = lattice.cell;
    mStats.bytes = mSlot.capacity() * sizeof(int32_t) + mCells.capacity() * sizeof(Cell);
    mStats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void ScatterField::setCells(const std::vector<int64_t>& acc, const std::vector<float>& slotMass, double sunUnit, double skyUnit,
                            double kappa, double voxelVolume)
{
    // The cells: mass Σρ and the deposits over κ·V_voxel, so that deposits / mass is the
    // density-weighted fluence (scatter_field.h).
    const double norm = 1.0 / (scatter::kFixed * kappa * voxelVolume);
    const size_t nSlots = slotMass.size();
    mCells.resize(nSlots);
    for (size_t k = 0; k < nSlots; ++k) {
        const int64_t* A = &acc[k * scatter::kAcc];
        Cell& cl = mCells[k];
        cl.mass = slotMass[k];
        const double su = sunUnit * norm, sk = skyUnit * norm;
        for (int c = 0; c < kShCoeffs; ++c) {
            cl.sun[c] = float(double(A[c]) * su);
            cl.sky[c] = float(double(A[kShCoeffs + c]) * sk);
        }
        for (int c = 0; c < 3; ++c) cl.skyRgb[c] = float(double(A[2 * kShCoeffs + c]) * sk);
    }
}

void ScatterField::smooth(double cell, double kappa, double voxelVolume, int threads)
{
    // A [1 2 1]/4 filter per axis over the cells' sums (mass and deposits alike, so that a
    // cell's fluence becomes the mass-weighted mean of its neighbourhood's): the photon noise
    // drops about fivefold in variance, and the field is smooth on the scale of a cell but
    // where the light enters, which the sun's exact single scattering carries.
    const size_t nSlots = mCells.size();
    std::vector<Cell> out(nSlots);
    constexpr int kFloats = int(sizeof(Cell) / sizeof(float));
    static_assert(sizeof(Cell) == kFloats * sizeof(float), "a cell is floats");
    const double cellVoxels = cell * cell * cell, cellWorld = cell * std::cbrt(voxelVolume);
    tbb::task_arena smoothArena(threads > 0 ? threads : tbb::task_arena::automatic);
    smoothArena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, mN[0]), [&](const tbb::blocked_range<int>& r) {
            for (int x = r.begin(); x < r.end(); ++x)
                for (int y = 0; y < mN[1]; ++y)
                    for (int z = 0; z < mN[2]; ++z) {
                        const int32_t self = mSlot[slotIndex(x, y, z)];
                        if (self < 0) continue;
                        double sum[kFloats] = {};
                        for (int dx = -1; dx <= 1; ++dx)
                            for (int dy = -1; dy <= 1; ++dy)
                                for (int dz = -1; dz <= 1; ++dz) {
                                    const int X = x + dx, Y = y + dy, Z = z + dz;
                                    if (X < 0 || Y < 0 || Z < 0 || X >= mN[0] || Y >= mN[1] || Z >= mN[2]) continue;
                                    const int32_t n = mSlot[slotIndex(X, Y, Z)];
                                    if (n < 0) continue;
                                    const double wgt = double((2 - std::abs(dx)) * (2 - std::abs(dy)) * (2 - std::abs(dz))) / 64.0;
                                    const float* v = reinterpret_cast<const float*>(&mCells[size_t(n)]);
                                    for (int k = 0; k < kFloats; ++k) sum[k] += wgt * double(v[k]);
                                }
                        // Optically thick cells hold many collisions (little noise) and steep
                        // light gradients (the lit face of a dense cloud): they keep their own
                        // values, blended out over optical thickness 2 to 6.
                        const Cell& own = mCells[size_t(self)];
                        const double tauCell = kappa * double(own.mass) / cellVoxels * cellWorld;
                        const double keep = std::min(1.0, std::max(0.0, (tauCell - 2.0) / 4.0));
                        const float* v = reinterpret_cast<const float*>(&own);
                        float* o = reinterpret_cast<float*>(&out[size_t(self)]);
                        for (int k = 0; k < kFloats; ++k) o[k] = float(keep * double(v[k]) + (1.0 - keep) * sum[k]);
                    }
        });
    });
    mCells.swap(out);
}

ScatterField::Direction ScatterField::direction(const Vec3& wo) const
{
    Direction d;
    scatter::shBasis(wo, d.y);
    for (int l = 0, k = 0; l < kShBands; ++l)
        for (int m = -l; m <= l; ++m, ++k) d.y[k] *= mMoment[l];
    return d;
}

Vec3 ScatterField::inscatter(const Vec3& p, const Direction& dir) const
{
    if (mEmpty) return Vec3{0, 0, 0};
    const double q[3] = {(p.x - mOrigin[0]) * mInvCell - 0.5, (p.y - mOrigin[1]) * mInvCell - 0.5, (p.z - mOrigin[2]) * mInvCell - 0.5};
    int i0[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
        if (!std::isfinite(q[a])) return Vec3{0, 0, 0};
        const double fl = std::floor(q[a]);
        i0[a] = int(std::max(-2.0, std::min(double(mN[a]) + 1.0, fl)));
        f[a] = q[a] - fl;
    }
    double den = 0.0, sun = 0.0, sky = 0.0, rgb[3] = {0, 0, 0};
    for (int k = 0; k < 8; ++k) {
        const int x = i0[0] + ((k >> 2) & 1), y = i0[1] + ((k >> 1) & 1), z = i0[2] + (k & 1);
        if (x < 0 || y < 0 || z < 0 || x >= mN[0] || y >= mN[1] || z >= mN[2]) continue;
        const int32_t s = mSlot[slotIndex(x, y, z)];
        if (s < 0) continue;
        const Cell& c = mCells[size_t(s)];
        const double w = ((k >> 2) & 1 ? f[0] : 1.0 - f[0]) * ((k >> 1) & 1 ? f[1] : 1.0 - f[1]) * (k & 1 ? f[2] : 1.0 - f[2]);
        double su = 0.0, sk = 0.0;
        for (int j = 0; j < kShCoeffs; ++j) {
            su += double(c.sun[j]) * dir.y[j];
            sk += double(c.sky[j]) * dir.y[j];
        }
        den += w * double(c.mass);
        sun += w * su;
        sky += w * sk;
        for (int a = 0; a < 3; ++a) rgb[a] += w * double(c.skyRgb[a]);
    }
    if (!(den > 0)) return Vec3{0, 0, 0};
    // Band 0 of the sky's mean channel is the mean of its RGB band 0 (times Y_00·2√π = 1 per
    // unit): the colour of the sky light scales the mean channel's angular shape.
    const double skyMean = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
    const double inv = 1.0 / den;
    const double sunL = std::max(0.0, sun * inv);
    const double skyL = skyMean > 0 ? std::max(0.0, sky * inv) / skyMean : 0.0;
    return Vec3{mSunColor.x * sunL + rgb[0] * skyL, mSunColor.y * sunL + rgb[1] * skyL, mSunColor.z * sunL + rgb[2] * skyL};
}

} // namespace cloudbake::render
