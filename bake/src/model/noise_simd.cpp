// Turbulence of many points at once with Google Highway (see noise.h, "SIMD").
//
// One lane per point: a call evaluates Lanes(float) points (4 on SSE4, 8 on AVX2, 16 on
// AVX-512) through the same float and double operations as the scalar path in noise.cpp, in
// the same order, so every lane equals thresholdedTurbulence() bit for bit:
//  - the period reduction and the per-octave doubling stay in double (two half-width double
//    vectors per axis), rounded to float per octave exactly as the scalar float(r) does;
//  - every float expression (fade, lerp, the gradient dot products) is written as explicit Mul,
//    Add and Sub in the scalar's order; this file and noise.cpp are compiled with
//    -ffp-contract=off, so no target fuses a multiply and an add;
//  - the gradient is Perlin's u ± v select, which equals noise.cpp's table product g·(x, y, z)
//    up to the sign of zero; signs of zero cannot survive |Noise| (proof in the comment below);
//  - the threshold early exit is a per-lane mask; a batch stops once every lane is decided.
// Compiled once per x86 target (foreach_target); HWY_DYNAMIC_DISPATCH picks the best at run time.
#include "cloudbake/bake/noise.h"

#include <algorithm>
#include <atomic>
#include <cstring>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "model/noise_simd.cpp"  // relative to bake/src (a private include folder)
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace cloudbake::bake::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

#if HWY_TARGET == HWY_SCALAR
// Highway's one-lane fallback (the baseline of Debian's build) cannot split a vector into
// double halves: it runs the scalar code of noise.cpp, one point at a time.
void TurbulenceBatch(const int32_t*, const Noise* noise, const double* HWY_RESTRICT qx, const double* HWY_RESTRICT qy,
                     const double* HWY_RESTRICT qz, const float* HWY_RESTRICT t, int octaves, float, size_t count,
                     float* HWY_RESTRICT out, const float* flow)
{
    for (size_t i = 0; i < count; ++i) out[i] = thresholdedTurbulence(*noise, {qx[i], qy[i], qz[i]}, octaves, t[i], flow);
}
#else

using DF = hn::ScalableTag<float>;
using DI = hn::RebindToSigned<DF>;
using DH = hn::Half<DF>;                  // half a float vector
using DD = hn::Repartition<double, DF>;   // as many doubles as DH has floats
using VF = hn::Vec<DF>;
using VI = hn::Vec<DI>;
using VD = hn::Vec<DD>;

// fade(t) = t·t·t·(t·(t·6 − 15) + 10), in noise.cpp's order.
HWY_INLINE VF Fade(VF t)
{
    const DF df;
    const VF inner = hn::Add(hn::Mul(t, hn::Sub(hn::Mul(t, hn::Set(df, 6.0f)), hn::Set(df, 15.0f))), hn::Set(df, 10.0f));
    return hn::Mul(hn::Mul(hn::Mul(t, t), t), inner);
}

// lerp(t, a, b) = a + t·(b − a).
HWY_INLINE VF Lerp(VF t, VF a, VF b) { return hn::Add(a, hn::Mul(t, hn::Sub(b, a))); }

// Perlin's improved gradient for hash h in [0, 16): u ± v with u = h < 8 ? x : y,
// v = h < 4 ? y : (h == 12 || h == 14 ? x : z), signs from bits 0 and 1. For each h this is
// noise.cpp's g·(x, y, z) = (g.x·x + g.y·y) + g.z·z with the zero terms dropped and the two
// others possibly swapped (12: y + x, 14: y − x); a + (±0) = a for a ≠ 0 and addition is
// commutative, so the two differ at most in the sign of a zero result. Signs of zero stay
// signs of zero through Sub, Mul and Add (a nonzero result never depends on them), so the
// noise differs at most by −0 versus +0, and |Noise| is the same +0.
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
// 16 float lanes: noise.cpp's gradient table fits one vector per component, so the gradient
// is the scalar's own expression (g.x·x + g.y·y) + g.z·z with g from three lane permutes
// (fewer instructions than the selects below).
alignas(64) constexpr float kGX[16] = {1, -1, 1, -1, 1, -1, 1, -1, 0, 0, 0, 0, 1, 0, -1, 0};
alignas(64) constexpr float kGY[16] = {1, 1, -1, -1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, 1, -1};
alignas(64) constexpr float kGZ[16] = {0, 0, 0, 0, 1, 1, -1, -1, 1, 1, -1, -1, 0, 1, 0, -1};

HWY_INLINE VF Grad(VI h, VF x, VF y, VF z)
{
    const DF df;
    const auto idx = hn::IndicesFromVec(df, h);
    const VF gx = hn::TableLookupLanes(hn::Load(df, kGX), idx);
    const VF gy = hn::TableLookupLanes(hn::Load(df, kGY), idx);
    const VF gz = hn::TableLookupLanes(hn::Load(df, kGZ), idx);
    return hn::Add(hn::Add(hn::Mul(gx, x), hn::Mul(gy, y)), hn::Mul(gz, z));
}

// noise.cpp's flowGrad() for h in [0, 32): c·(g·d) + s·σ·(g⊥·d), g⊥ from its kGradPerp table.
alignas(64) constexpr float kPX[16] = {1, -1, 1, -1, 1, -1, 1, -1, 0, 0, 0, 0, -1, 0, 1, 0};
alignas(64) constexpr float kPY[16] = {-1, -1, 1, 1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, 1, -1};
alignas(64) constexpr float kPZ[16] = {0, 0, 0, 0, -1, -1, 1, 1, -1, -1, 1, 1, 0, -1, 0, 1};

HWY_INLINE VF GradFlow(VI h, VF x, VF y, VF z, VF c, VF s)
{
    const DF df;
    const DI di;
    const auto idx = hn::IndicesFromVec(df, hn::And(h, hn::Set(di, 15)));
    const VF a = Grad(hn::And(h, hn::Set(di, 15)), x, y, z);
    const VF px = hn::TableLookupLanes(hn::Load(df, kPX), idx);
    const VF py = hn::TableLookupLanes(hn::Load(df, kPY), idx);
    const VF pz = hn::TableLookupLanes(hn::Load(df, kPZ), idx);
    VF b = hn::Add(hn::Add(hn::Mul(px, x), hn::Mul(py, y)), hn::Mul(pz, z));
    b = hn::Xor(b, hn::BitCast(df, hn::ShiftLeft<27>(hn::And(h, hn::Set(di, 16)))));  // −b when bit 4
    return hn::Add(hn::Mul(c, a), hn::Mul(s, b));
}
#else
HWY_INLINE VF Grad(VI h, VF x, VF y, VF z)
{
    const DF df;
    const DI di;
    const auto hLt8 = hn::RebindMask(df, hn::Lt(h, hn::Set(di, 8)));
    const auto hLt4 = hn::RebindMask(df, hn::Lt(h, hn::Set(di, 4)));
    const auto h12or14 = hn::RebindMask(df, hn::Eq(hn::And(h, hn::Set(di, 13)), hn::Set(di, 12)));
    VF u = hn::IfThenElse(hLt8, x, y);
    VF v = hn::IfThenElse(hLt4, y, hn::IfThenElse(h12or14, x, z));
    u = hn::Xor(u, hn::BitCast(df, hn::ShiftLeft<31>(hn::And(h, hn::Set(di, 1)))));  // −u when bit 0
    v = hn::Xor(v, hn::BitCast(df, hn::ShiftLeft<30>(hn::And(h, hn::Set(di, 2)))));  // −v when bit 1
    return hn::Add(u, v);
}

// noise.cpp's flowGrad() for h in [0, 32): with U = s_u·u and V = s_v·v as above, g·d = U + V
// and g⊥·d = U − V (equal to the table products up to the sign of zero, as for Grad), turned:
// c·(U + V) + s·σ·(U − V), σ = −1 when bit 4 is set.
HWY_INLINE VF GradFlow(VI h16, VF x, VF y, VF z, VF c, VF s)
{
    const DF df;
    const DI di;
    const VI h = hn::And(h16, hn::Set(di, 15));
    const auto hLt8 = hn::RebindMask(df, hn::Lt(h, hn::Set(di, 8)));
    const auto hLt4 = hn::RebindMask(df, hn::Lt(h, hn::Set(di, 4)));
    const auto h12or14 = hn::RebindMask(df, hn::Eq(hn::And(h, hn::Set(di, 13)), hn::Set(di, 12)));
    VF u = hn::IfThenElse(hLt8, x, y);
    VF v = hn::IfThenElse(hLt4, y, hn::IfThenElse(h12or14, x, z));
    u = hn::Xor(u, hn::BitCast(df, hn::ShiftLeft<31>(hn::And(h, hn::Set(di, 1)))));
    v = hn::Xor(v, hn::BitCast(df, hn::ShiftLeft<30>(hn::And(h, hn::Set(di, 2)))));
    const VF a = hn::Add(u, v);
    VF b = hn::Sub(u, v);
    b = hn::Xor(b, hn::BitCast(df, hn::ShiftLeft<27>(hn::And(h16, hn::Set(di, 16)))));  // −b when bit 4
    return hn::Add(hn::Mul(c, a), hn::Mul(s, b));
}
#endif

// Improved noise at lanes (x, y, z) in [0, 256]; `pairs[i]` = p[i] | p[i + 1] << 16.
// kFlow: flow noise, every gradient turned by the angle with cosine c and sine s.
template <bool kFlow>
HWY_INLINE VF Noise3(const int32_t* HWY_RESTRICT pairs, VF x, VF y, VF z, VF c, VF s)
{
    const DF df;
    const DI di;
    const VI one = hn::Set(di, 1), mask8 = hn::Set(di, 255), low16 = hn::Set(di, 0xffff), mask4 = hn::Set(di, 15);
    // fastFloor: i = int(x) (truncation), minus 1 where x < float(i).
    auto floorI = [&](VF v) {
        const VI i = hn::ConvertTo(di, v);
        return hn::IfThenElse(hn::RebindMask(di, hn::Lt(v, hn::ConvertTo(df, i))), hn::Sub(i, one), i);
    };
    const VI ix = floorI(x), iy = floorI(y), iz = floorI(z);
    const VI X = hn::And(ix, mask8), Y = hn::And(iy, mask8), Z = hn::And(iz, mask8);
    x = hn::Sub(x, hn::ConvertTo(df, ix));
    y = hn::Sub(y, hn::ConvertTo(df, iy));
    z = hn::Sub(z, hn::ConvertTo(df, iz));
    const VF u = Fade(x), v = Fade(y), w = Fade(z);

    const VI pX = hn::GatherIndex(di, pairs, X);  // p[X], p[X + 1]
    const VI A = hn::Add(hn::And(pX, low16), Y), B = hn::Add(hn::ShiftRight<16>(pX), Y);
    const VI pA = hn::GatherIndex(di, pairs, A), pB = hn::GatherIndex(di, pairs, B);
    const VI AA = hn::Add(hn::And(pA, low16), Z), AB = hn::Add(hn::ShiftRight<16>(pA), Z);
    const VI BA = hn::Add(hn::And(pB, low16), Z), BB = hn::Add(hn::ShiftRight<16>(pB), Z);
    const VI hAA = hn::GatherIndex(di, pairs, AA), hAB = hn::GatherIndex(di, pairs, AB);
    const VI hBA = hn::GatherIndex(di, pairs, BA), hBB = hn::GatherIndex(di, pairs, BB);
    // p[i] & 15 and p[i + 1] & 15 (flow noise: & 31, bit 4 is the gradient's sense of turning)
    const VI mask = kFlow ? hn::Set(di, 31) : mask4;
    auto lo = [&](VI h) { return hn::And(h, mask); };
    auto hi = [&](VI h) { return hn::And(hn::ShiftRight<16>(h), mask); };
    auto gradAt = [&](VI h, VF gx, VF gy, VF gz) {
        if constexpr (kFlow) return GradFlow(h, gx, gy, gz, c, s);
        else return Grad(h, gx, gy, gz);
    };

    const VF x1 = hn::Sub(x, hn::Set(df, 1.0f)), y1 = hn::Sub(y, hn::Set(df, 1.0f)), z1 = hn::Sub(z, hn::Set(df, 1.0f));
    const VF n = Lerp(w,
                      Lerp(v, Lerp(u, gradAt(lo(hAA), x, y, z), gradAt(lo(hBA), x1, y, z)),
                           Lerp(u, gradAt(lo(hAB), x, y1, z), gradAt(lo(hBB), x1, y1, z))),
                      Lerp(v, Lerp(u, gradAt(hi(hAA), x, y, z1), gradAt(hi(hBA), x1, y, z1)),
                           Lerp(u, gradAt(hi(hAB), x, y1, z1), gradAt(hi(hBB), x1, y1, z1))));
    return hn::Min(hn::Max(n, hn::Set(df, -1.0f)), hn::Set(df, 1.0f));  // std::clamp (no NaN here)
}

// reducePeriod() of noise.cpp: r = x − 256·floor(x/256); r ≥ 256 → r − 256; r < 0 → 0.
HWY_INLINE VD Reduce(VD x)
{
    const DD dd;
    const VD P = hn::Set(dd, 256.0);
    VD r = hn::Sub(x, hn::Mul(P, hn::Floor(hn::Mul(x, hn::Set(dd, 1.0 / 256.0)))));
    r = hn::IfThenElse(hn::Ge(r, P), hn::Sub(r, P), r);
    return hn::IfThenElse(hn::Lt(r, hn::Zero(dd)), hn::Zero(dd), r);
}

// OctaveCoords::next(): double (exact), subtract the period once.
HWY_INLINE VD Next(VD r)
{
    const DD dd;
    const VD P = hn::Set(dd, 256.0);
    r = hn::Mul(r, hn::Set(dd, 2.0));
    return hn::IfThenElse(hn::Ge(r, P), hn::Sub(r, P), r);
}

HWY_INLINE VF ToFloat(VD lo, VD hi)
{
    const DF df;
    const DH dh;
    return hn::Combine(df, hn::DemoteTo(dh, hi), hn::DemoteTo(dh, lo));
}

// One full vector of points at q + i.
HWY_INLINE void Batch(const int32_t* HWY_RESTRICT pairs, const double* HWY_RESTRICT qx, const double* HWY_RESTRICT qy,
                      const double* HWY_RESTRICT qz, const float* HWY_RESTRICT t, int octaves, float bound,
                      float* HWY_RESTRICT out, const float* flow)
{
    const DF df;
    const DD dd;
    const size_t h = hn::Lanes(dd);
    VD rx0 = Reduce(hn::LoadU(dd, qx)), rx1 = Reduce(hn::LoadU(dd, qx + h));
    VD ry0 = Reduce(hn::LoadU(dd, qy)), ry1 = Reduce(hn::LoadU(dd, qy + h));
    VD rz0 = Reduce(hn::LoadU(dd, qz)), rz1 = Reduce(hn::LoadU(dd, qz + h));
    const VF tv = hn::LoadU(df, t);
    VF sum = hn::Zero(df);
    auto dead = hn::Lt(sum, sum);  // all false: no lane decided yet
    float s = 1.0f, remaining = bound;
    for (int k = 0; k < octaves; ++k) {
        if (k > 0) {
            rx0 = Next(rx0), rx1 = Next(rx1), ry0 = Next(ry0), ry1 = Next(ry1), rz0 = Next(rz0), rz1 = Next(rz1);
        }
        // Scalar: if (sum + remaining * 1.0001f <= t) return 0.
        const float lim = remaining * 1.0001f;
        dead = hn::Or(dead, hn::Le(hn::Add(sum, hn::Set(df, lim)), tv));
        if (hn::AllTrue(df, dead)) {
            hn::StoreU(hn::Zero(df), df, out);
            return;
        }
        const VF n = flow ? Noise3<true>(pairs, ToFloat(rx0, rx1), ToFloat(ry0, ry1), ToFloat(rz0, rz1),
                                         hn::Set(df, flow[2 * k]), hn::Set(df, flow[2 * k + 1]))
                          : Noise3<false>(pairs, ToFloat(rx0, rx1), ToFloat(ry0, ry1), ToFloat(rz0, rz1), sum, sum);
        sum = hn::Add(sum, hn::Mul(hn::Abs(n), hn::Set(df, s)));
        remaining -= s;
        s *= 0.5f;
    }
    // Scalar: return sum > t ? sum : 0 (for lanes not decided earlier).
    hn::StoreU(hn::IfThenZeroElse(dead, hn::IfThenElseZero(hn::Gt(sum, tv), sum)), df, out);
}

void TurbulenceBatch(const int32_t* HWY_RESTRICT pairs, const Noise*, const double* HWY_RESTRICT qx,
                     const double* HWY_RESTRICT qy, const double* HWY_RESTRICT qz, const float* HWY_RESTRICT t, int octaves,
                     float bound, size_t count, float* HWY_RESTRICT out, const float* flow)
{
    const DF df;
    const size_t N = hn::Lanes(df);
    size_t i = 0;
    for (; i + N <= count; i += N) Batch(pairs, qx + i, qy + i, qz + i, t + i, octaves, bound, out + i, flow);
    if (i == count) return;
    // Tail: pad with copies of the last point (its lanes are computed and dropped).
    constexpr size_t kMax = 64;
    HWY_ALIGN double px[kMax], py[kMax], pz[kMax];
    HWY_ALIGN float pt[kMax], po[kMax];
    for (size_t j = 0; j < N; ++j) {
        const size_t src = std::min(i + j, count - 1);
        px[j] = qx[src], py[j] = qy[src], pz[j] = qz[src], pt[j] = t[src];
    }
    Batch(pairs, px, py, pz, pt, octaves, bound, po, flow);
    std::memcpy(out + i, po, (count - i) * sizeof(float));
}

#endif // HWY_TARGET != HWY_SCALAR

int64_t ActiveTarget() { return HWY_TARGET; }
size_t FloatLanes() { return hn::Lanes(hn::ScalableTag<float>()); }

} // namespace cloudbake::bake::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace cloudbake::bake {

HWY_EXPORT(TurbulenceBatch);
HWY_EXPORT(ActiveTarget);
HWY_EXPORT(FloatLanes);

namespace {
std::atomic<bool> gScalarPath{false};

// Compiled and supported here, best first; taken once at start-up, before any setSimdTarget
// (whose mock changes what Highway reports as supported).
std::vector<SimdTarget> listTargets()
{
    std::vector<SimdTarget> out;
    for (int64_t bits : hwy::SupportedAndGeneratedTargets()) out.push_back({bits, hwy::TargetName(bits)});
    std::sort(out.begin(), out.end(), [](const SimdTarget& a, const SimdTarget& b) { return a.bits < b.bits; });
    return out;
}
const std::vector<SimdTarget> gTargets = listTargets();
} // namespace

void thresholdedTurbulenceBatch(const Noise& noise, const double* qx, const double* qy, const double* qz, const float* t,
                                int octaves, size_t count, float* out, const float* flow)
{
    if (count == 0) return;
    if (gScalarPath.load(std::memory_order_relaxed)) {
        for (size_t i = 0; i < count; ++i) out[i] = thresholdedTurbulence(noise, {qx[i], qy[i], qz[i]}, octaves, t[i], flow);
        return;
    }
    // The scalar computes remaining = float(turbulenceBound(octaves)) the same way.
    HWY_DYNAMIC_DISPATCH(TurbulenceBatch)(noise.pairs(), &noise, qx, qy, qz, t, octaves, float(turbulenceBound(octaves)), count,
                                          out, flow);
}

std::vector<SimdTarget> availableSimdTargets() { return gTargets; }

void setSimdTarget(int64_t bits)
{
    gScalarPath = bits == kScalarPath;
    // 0 restores the CPU's own list; otherwise only `bits` counts as supported, and the next
    // dispatch re-chooses (Highway's test hook, also right for benchmarks and bisecting).
    hwy::SetSupportedTargetsForTest(bits == kScalarPath ? 0 : bits);
}

bool setSimdTargetByName(const std::string& name)
{
    if (name == "scalar") {
        setSimdTarget(kScalarPath);
        return true;
    }
    if (name.empty() || name == "best") {
        setSimdTarget(0);
        return true;
    }
    for (const SimdTarget& t : availableSimdTargets())
        if (name == t.name) {
            setSimdTarget(t.bits);
            return true;
        }
    return false;
}

std::string activeSimdTarget()
{
    if (gScalarPath) return "scalar";
    return hwy::TargetName(HWY_DYNAMIC_DISPATCH(ActiveTarget)()) + std::string(" x") +
           std::to_string(HWY_DYNAMIC_DISPATCH(FloatLanes)());
}

} // namespace cloudbake::bake
#endif // HWY_ONCE
