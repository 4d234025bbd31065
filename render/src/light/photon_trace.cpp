// The multiple-scattering field's photon walks: light/photon_trace.h.
#include "light/photon_trace.h"

#include "integrators/traversal.h"
#include "light/scatter_math.h"
#include "cloudbake/render/shading.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace cloudbake::render::scatter {

namespace {

// Cycles' volume bounce limit of the references: a photon scatters at most this often
// (the eye sample's in-scattering is one more bounce).
constexpr int kMaxScatterings = 511;
// Tentative collisions per cell side at least (see the majorant below).
constexpr double kMinTentative = 2.0;

// One photon's walk: its index-space position and direction, the lattice DDA's state, its
// weight per channel and the SH basis of its direction times its mean weight.
class PhotonWalk {
public:
    PhotonWalk(const ScatterLattice& L, const Affine& w2i, const ScatterFieldParams& P, GridSampler& g, int64_t* acc)
        : mL(L), mW2i(w2i), mP(P), mG(g), mAcc(acc)
    {
    }
    // The walk from world point `pos` along world direction `dir` with weight w0; `sky`: a sky
    // photon (deposits from the start, into the sky's sums).
    void run(Rng& rng, Vec3 pos, Vec3 dir, const double w0[3], bool sky, uint64_t& collisions);

private:
    const ScatterLattice& mL;
    const Affine& mW2i;
    const ScatterFieldParams& mP;
    GridSampler& mG;
    int64_t* mAcc;
    double p[3] = {0, 0, 0}, di[3] = {0, 0, 0}, s = 1.0;
    double w[3] = {0, 0, 0}, wy[kShCoeffs] = {};
    int c[3] = {0, 0, 0};
    // The DDA from p in direction di within cell c: distance to the next face per axis.
    double tNext[3] = {0, 0, 0}, tDelta[3] = {0, 0, 0}, t = 0.0;
    int step[3] = {0, 0, 0};

    void setDir(const Vec3& dw)
    {
        const Vec3 v = mW2i.applyLinear(dw);
        s = length(v);
        di[0] = v.x / s, di[1] = v.y / s, di[2] = v.z / s;
    }
    void setWy(const Vec3& dw)
    {
        shBasis(dw, wy);
        const double wm = (w[0] + w[1] + w[2]) / 3.0;
        for (double& v : wy) v *= wm;
    }
    bool enterLattice();
    void initDda();
    // Delta tracking through occupied cell `slot` up to tExit; true when the photon scattered
    // (its state then restarted there), and `dead` when its walk ended.
    bool track(Rng& rng, int32_t slot, double tExit, bool sky, bool& deposit, int& scatterings, Vec3& dw, uint64_t& collisions,
               bool& dead);
    // Across an empty (super-)brick at once; false when the photon left the lattice.
    bool jump(int shift, double tExit, bool& jumped);
};

bool PhotonWalk::enterLattice()
{
    double tIn = 0.0, tOut = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        const double lo = mL.origin[a], hi = mL.origin[a] + mL.n[a] * mL.cell;
        if (di[a] == 0.0) {
            if (p[a] < lo || p[a] > hi) return false;
            continue;
        }
        double ta = (lo - p[a]) / di[a], tb = (hi - p[a]) / di[a];
        if (ta > tb) std::swap(ta, tb);
        tIn = std::max(tIn, ta), tOut = std::min(tOut, tb);
    }
    if (!(tIn < tOut)) return false;
    for (int a = 0; a < 3; ++a) p[a] += di[a] * tIn;
    for (int a = 0; a < 3; ++a) c[a] = mL.cellOf(p[a], a);
    return true;
}

void PhotonWalk::initDda()
{
    const double cell = mL.cell;
    t = 0.0;
    for (int a = 0; a < 3; ++a) {
        if (di[a] > 0) {
            step[a] = 1;
            tNext[a] = std::max(0.0, (mL.origin[a] + (c[a] + 1) * cell - p[a]) / di[a]);
            tDelta[a] = cell / di[a];
        } else if (di[a] < 0) {
            step[a] = -1;
            tNext[a] = std::max(0.0, (mL.origin[a] + c[a] * cell - p[a]) / di[a]);
            tDelta[a] = -cell / di[a];
        } else {
            step[a] = 0;
            tNext[a] = tDelta[a] = std::numeric_limits<double>::infinity();
        }
    }
}

bool PhotonWalk::track(Rng& rng, int32_t slot, double tExit, bool sky, bool& deposit, int& scatterings, Vec3& dw,
                       uint64_t& collisions, bool& dead)
{
    const double kappa = mP.kappa;
    // The majorant per index length, at least kMinTentative per cell side: in thin cloud the
    // extra null collisions are extra deposits (each of weight σ/σ_maj), which brings the
    // collision estimator's noise down towards a track length's.
    const double sigma = std::max(kappa * double(mL.slotMaj[size_t(slot)]) / s, kMinTentative / mL.cell);
    const double rhoToRatio = kappa / (s * sigma);
    for (;;) {
        const double dt = -std::log(1.0 - rng.next()) / sigma;
        if (t + dt >= tExit) return false;
        t += dt;
        const double x[3] = {p[0] + di[0] * t, p[1] + di[1] * t, p[2] + di[2] * t};
        const float rho = mG.sample(x);
        if (!(rho > 0.f)) continue;
        const double r = std::min(1.0, double(rho) * rhoToRatio);
        ++collisions;
        if (deposit) {
            int64_t* A = mAcc + size_t(slot) * kAcc;
            if (!sky) {
                for (int k = 0; k < kShCoeffs; ++k) add(A + k, wy[k] * r);
            } else {
                for (int k = 0; k < kShCoeffs; ++k) add(A + kShCoeffs + k, wy[k] * r);
                for (int k = 0; k < 3; ++k) add(A + 2 * kShCoeffs + k, w[k] * r);
            }
        }
        if (rng.next() < r) {
            // A real collision: scatter.
            if (++scatterings > kMaxScatterings) return dead = true;
            deposit = true;
            for (double& v : w) v *= mP.albedo;
            const double wmax = std::max({w[0], w[1], w[2]});
            if (wmax < 0.05) {  // Russian roulette
                if (rng.next() < 0.5) return dead = true;
                for (double& v : w) v *= 2.0;
            }
            for (int k = 0; k < 3; ++k) p[k] = x[k];
            dw = samplePhase(mP.phase, mP.g, dw, rng);
            setDir(dw);
            setWy(dw);
            initDda();
            return true;
        }
    }
}

bool PhotonWalk::jump(int shift, double tExit, bool& jumped)
{
    // To the (super-)brick's far face along the ray, then on from the cell there.
    jumped = false;
    const double cell = mL.cell;
    double tb = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) {
        if (di[k] == 0.0) continue;
        const int b0 = (c[k] >> shift) << shift;
        const double face = mL.origin[k] + double(di[k] > 0 ? b0 + (1 << shift) : b0) * cell;
        tb = std::min(tb, (face - p[k]) / di[k]);
    }
    const double tNew = tb + 1e-7 * cell;
    if (!(tNew > tExit)) return true;
    for (int k = 0; k < 3; ++k) {
        const double x = p[k] + di[k] * tNew;
        const int ck = int(std::floor((x - mL.origin[k]) * mL.invCell));
        if (ck < 0 || ck >= mL.n[k]) return false;
        c[k] = ck;
        if (di[k] == 0.0) continue;
        tNext[k] = (mL.origin[k] + double(di[k] > 0 ? ck + 1 : ck) * cell - p[k]) / di[k];
        // A direction almost parallel to a face (a component of 1e-16) moves the point by less
        // than a rounding step across it: the cell found is then behind the ray's t, and the
        // walk would pick that face again forever. Step on as the DDA does.
        while (tNext[k] <= tNew) {
            c[k] += step[k];
            if (c[k] < 0 || c[k] >= mL.n[k]) return false;
            tNext[k] += tDelta[k];
        }
    }
    t = tNew;
    jumped = true;
    return true;
}

void PhotonWalk::run(Rng& rng, Vec3 pos, Vec3 dir, const double w0[3], bool sky, uint64_t& collisions)
{
    const Vec3 pw = mW2i.apply(pos);
    p[0] = pw.x, p[1] = pw.y, p[2] = pw.z;
    setDir(dir);
    if (!enterLattice()) return;
    for (int k = 0; k < 3; ++k) w[k] = w0[k];
    bool deposit = sky;  // sun photons deposit only once they have scattered
    int scatterings = 0;
    initDda();
    Vec3 dw = dir;
    setWy(dw);
    for (;;) {
        const int a = tNext[0] < tNext[1] ? (tNext[0] < tNext[2] ? 0 : 2) : (tNext[1] < tNext[2] ? 1 : 2);
        const double tExit = tNext[a];
        const int32_t slot = mL.brickFull[mL.brickIndex(c[0], c[1], c[2])] ? mL.slot[mL.slotIndex(c[0], c[1], c[2])] : -1;
        if (slot >= 0) {
            bool dead = false;
            const bool scattered = track(rng, slot, tExit, sky, deposit, scatterings, dw, collisions, dead);
            if (dead) return;
            if (scattered) continue;
        }
        const int shift = slot >= 0 ? 0 : !mL.superFull[mL.superIndex(c[0], c[1], c[2])] ? 4 : !mL.brickFull[mL.brickIndex(c[0], c[1], c[2])] ? 2 : 0;
        if (shift) {
            bool jumped;
            if (!jump(shift, tExit, jumped)) return;
            if (jumped) continue;
        }
        // To the next cell.
        t = tExit;
        c[a] += step[a];
        if (c[a] < 0 || c[a] >= mL.n[a]) return;
        tNext[a] += tDelta[a];
    }
}

} // namespace

PhotonDeposits tracePhotons(const FogGrid& grid, const ScatterFieldParams& P, const ScatterLattice& L, const PhotonSources& src,
                            const PhotonBudget& B, const Shadows& sunShadows)
{
    const size_t nSlots = L.slots();
    const uint64_t nSun = B.nSun, total = B.nSun + B.nSky;
    const Affine& w2i = grid.data().worldToIndex;
    const format::Background& bg = P.background;
    tbb::enumerable_thread_specific<std::vector<int64_t>> threadAcc([&] { return std::vector<int64_t>(nSlots * kAcc, 0); });
    tbb::enumerable_thread_specific<Shadows> threadShadows;
    std::vector<uint64_t> blockCollisions((total + 255) / 256, 0);
    tbb::task_arena arena(P.threads > 0 ? P.threads : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<uint64_t>(0, blockCollisions.size(), 1), [&](const tbb::blocked_range<uint64_t>& br) {
            GridSampler g(grid);
            PhotonWalk walk(L, w2i, P, g, threadAcc.local().data());
            Shadows& sh = threadShadows.local();
            for (uint64_t blk = br.begin(); blk < br.end(); ++blk) {
                uint64_t coll = 0;
                for (uint64_t i = blk * 256; i < std::min(total, blk * 256 + 256); ++i) {
                    Rng rng(i);
                    if (i < nSun) {
                        // R2 (Roberts 2018) over the sun's rectangle.
                        const double a = frac(0.5 + double(i) * 0.7548776662466927), b = frac(0.5 + double(i) * 0.5698402909980532);
                        double u, v;
                        const double inv = 1.0 / double(src.pickShadow(sunShadows, a, b, u, v));
                        const Vec3 start = src.centre + B.sunU * u + B.sunV * v - B.sunTravel * src.reach;
                        const double w0[3] = {inv, inv, inv};
                        walk.run(rng, start, B.sunTravel, w0, false, coll);
                    } else {
                        // A 4D Kronecker sequence: direction uniform on the sphere, then a point of
                        // the box's rectangle seen from it.
                        const double j = double(i - nSun);
                        const double q1 = 0.8566748838545029, q2 = 0.7338918566271260, q3 = 0.6287067210378087, q4 = 0.5385972572236101;
                        const double z = 1.0 - 2.0 * frac(0.5 + j * q1), phi = 2.0 * kPi * frac(0.5 + j * q2);
                        const double rz = std::sqrt(std::max(0.0, 1.0 - z * z));
                        const Vec3 travel{rz * std::cos(phi), rz * std::sin(phi), z};
                        Vec3 U, V;
                        basis(travel, U, V);
                        src.shadows(U, V, sh);
                        double u, v;
                        const int count = src.pickShadow(sh, frac(0.5 + j * q3), frac(0.5 + j * q4), u, v);
                        const Vec3 Lsky = skyRadiance(bg, travel * -1.0);
                        const double scale = sh.cdf[src.count()] / (double(count) * B.skyArea * B.skyMax);
                        const double w0[3] = {Lsky.x * scale, Lsky.y * scale, Lsky.z * scale};
                        if (!(w0[0] > 0 || w0[1] > 0 || w0[2] > 0)) continue;
                        const Vec3 start = src.centre + U * u + V * v - travel * src.reach;
                        walk.run(rng, start, travel, w0, true, coll);
                    }
                }
                blockCollisions[blk] = coll;
            }
        }, tbb::simple_partitioner());
    });
    PhotonDeposits out;
    out.acc.assign(nSlots * kAcc, 0);
    for (const std::vector<int64_t>& t : threadAcc)
        for (size_t k = 0; k < out.acc.size(); ++k) out.acc[k] += t[k];
    out.photons = total;
    for (uint64_t c : blockCollisions) out.collisions += c;
    return out;
}

} // namespace cloudbake::render::scatter
