// Where the multiple-scattering field's photons start, and how many: light/photon_sources.h.
#include "light/photon_sources.h"

#include "light/scatter_math.h"
#include "cloudbake/render/shading.h"

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <limits>
#include <memory>

namespace cloudbake::render::scatter {

namespace {

constexpr double kMinPhotons = 32768.0, kMaxPhotons = 524288.0;
constexpr double kMinSourcePhotons = 8192.0;

using CellBox = std::array<int, 6>;  // x0, y0, z0, x1, y1, z1; x1 < 0: none

// The boxes of the groups of 26-connected units (bricks or super-bricks, m per axis) that
// hold any, each the union of its units' cell boxes; false when there are more than
// kMaxSourceBoxes (out then holds them all the same).
bool group(const int m[3], const std::vector<CellBox>& ub, std::vector<CellBox>& out)
{
    std::vector<int32_t> parent(ub.size(), -1);
    for (size_t i = 0; i < ub.size(); ++i)
        if (ub[i][3] >= 0) parent[i] = int32_t(i);
    auto find = [&](int32_t a) {
        while (parent[size_t(a)] != a) a = parent[size_t(a)] = parent[size_t(parent[size_t(a)])];
        return a;
    };
    auto idx = [&](int x, int y, int z) { return (size_t(x) * size_t(m[1]) + size_t(y)) * size_t(m[2]) + size_t(z); };
    for (int x = 0; x < m[0]; ++x)
        for (int y = 0; y < m[1]; ++y)
            for (int z = 0; z < m[2]; ++z) {
                const size_t i = idx(x, y, z);
                if (parent[i] < 0) continue;
                for (int dx = 0; dx <= 1; ++dx)
                    for (int dy = -1; dy <= 1; ++dy)
                        for (int dz = -1; dz <= 1; ++dz) {
                            if (dx == 0 && (dy < 0 || (dy == 0 && dz <= 0))) continue;
                            const int X = x + dx, Y = y + dy, Z = z + dz;
                            if (X >= m[0] || Y < 0 || Y >= m[1] || Z < 0 || Z >= m[2]) continue;
                            const size_t j = idx(X, Y, Z);
                            if (parent[j] < 0) continue;
                            const int32_t a = find(int32_t(i)), b = find(int32_t(j));
                            if (a != b) parent[size_t(std::max(a, b))] = std::min(a, b);
                        }
            }
    std::vector<int32_t> slotOf(ub.size(), -1);
    out.clear();
    for (size_t i = 0; i < ub.size(); ++i) {
        if (parent[i] < 0) continue;
        const int32_t r = find(int32_t(i));
        if (slotOf[size_t(r)] < 0) {
            slotOf[size_t(r)] = int32_t(out.size());
            out.push_back(ub[i]);
            continue;
        }
        CellBox& b = out[size_t(slotOf[size_t(r)])];
        for (int a = 0; a < 3; ++a) b[a] = std::min(b[a], ub[i][a]), b[a + 3] = std::max(b[a + 3], ub[i][a + 3]);
    }
    return out.size() <= size_t(kMaxSourceBoxes);
}

// The cell boxes of the sources: connected bricks, else connected super-bricks, else one box.
std::vector<CellBox> sourceCellBoxes(const ScatterLattice& L)
{
    std::vector<CellBox> cellBoxes;
    if (group(L.nb, L.brickBox, cellBoxes)) return cellBoxes;
    std::vector<CellBox> superBox(L.superFull.size(), CellBox{INT32_MAX, INT32_MAX, INT32_MAX, -1, -1, -1});
    for (int x = 0; x < L.nb[0]; ++x)
        for (int y = 0; y < L.nb[1]; ++y)
            for (int z = 0; z < L.nb[2]; ++z) {
                const CellBox& b = L.brickBox[L.brickIndex(x * 4, y * 4, z * 4)];
                if (b[3] < 0) continue;
                CellBox& s = superBox[L.superIndex(x * 4, y * 4, z * 4)];
                for (int a = 0; a < 3; ++a) s[a] = std::min(s[a], b[a]), s[a + 3] = std::max(s[a + 3], b[a + 3]);
            }
    if (group(L.ns, superBox, cellBoxes)) return cellBoxes;
    CellBox all{INT32_MAX, INT32_MAX, INT32_MAX, -1, -1, -1};
    for (const CellBox& b : cellBoxes)
        for (int a = 0; a < 3; ++a) all[a] = std::min(all[a], b[a]), all[a + 3] = std::max(all[a + 3], b[a + 3]);
    cellBoxes.assign(1, all);
    return cellBoxes;
}

} // namespace

PhotonSources::PhotonSources(const ScatterLattice& L, const FogGridData& d) : mWorld(d.worldBBox)
{
    centre = mWorld.center();
    radius = 0.5 * length(mWorld.extent()) + 1e-9;
    for (const CellBox& b : sourceCellBoxes(L)) {
        BBox3 w;
        for (int k = 0; k < 8; ++k) {
            const Vec3 corner{L.origin[0] + double((k & 1) ? b[3] + 1 : b[0]) * L.cell, L.origin[1] + double((k & 2) ? b[4] + 1 : b[1]) * L.cell,
                              L.origin[2] + double((k & 4) ? b[5] + 1 : b[2]) * L.cell};
            w.expand(d.indexToWorld.apply(corner));
        }
        mBoxes.push_back(Box{w.center(), w.extent() * 0.5});
    }
    reach = radius;
    for (const Box& b : mBoxes) reach = std::max(reach, length(b.c - centre) + length(b.h));
    reach += 1.0;
}

void PhotonSources::projectedRect(const Vec3& dir, Vec3& U, Vec3& V, double r[4]) const
{
    const BBox3& wb = mWorld;
    basis(dir, U, V);
    r[0] = r[2] = std::numeric_limits<double>::infinity();
    r[1] = r[3] = -std::numeric_limits<double>::infinity();
    for (int k = 0; k < 8; ++k) {
        const Vec3 c{(k & 1) ? wb.max.x : wb.min.x, (k & 2) ? wb.max.y : wb.min.y, (k & 4) ? wb.max.z : wb.min.z};
        const double u = dot(c - centre, U), v = dot(c - centre, V);
        r[0] = std::min(r[0], u), r[1] = std::max(r[1], u);
        r[2] = std::min(r[2], v), r[3] = std::max(r[3], v);
    }
}

void PhotonSources::shadows(const Vec3& U, const Vec3& V, Shadows& s) const
{
    const size_t nSources = mBoxes.size();
    s.cdf[0] = 0.0;
    for (size_t k = 0; k < nSources; ++k) {
        const Vec3& c = mBoxes[k].c;
        const Vec3& h = mBoxes[k].h;
        const double cu = dot(c - centre, U), cv = dot(c - centre, V);
        const double hu = std::fabs(U.x) * h.x + std::fabs(U.y) * h.y + std::fabs(U.z) * h.z;
        const double hv = std::fabs(V.x) * h.x + std::fabs(V.y) * h.y + std::fabs(V.z) * h.z;
        s.rect[k][0] = cu - hu, s.rect[k][1] = cu + hu, s.rect[k][2] = cv - hv, s.rect[k][3] = cv + hv;
        s.cdf[k + 1] = s.cdf[k] + 4.0 * hu * hv;
    }
}

int PhotonSources::pickShadow(const Shadows& s, double a, double b, double& u, double& v) const
{
    const size_t nSources = mBoxes.size();
    const double total = s.cdf[nSources];
    const double at = a * total;
    size_t k = size_t(std::upper_bound(s.cdf + 1, s.cdf + nSources + 1, at) - (s.cdf + 1));
    k = std::min(k, nSources - 1);
    const double area = s.cdf[k + 1] - s.cdf[k];
    const double f = area > 0 ? std::min(1.0, std::max(0.0, (at - s.cdf[k]) / area)) : 0.5;
    u = s.rect[k][0] + f * (s.rect[k][1] - s.rect[k][0]);
    v = s.rect[k][2] + b * (s.rect[k][3] - s.rect[k][2]);
    int count = 0;
    for (size_t j = 0; j < nSources; ++j)
        count += u >= s.rect[j][0] && u <= s.rect[j][1] && v >= s.rect[j][2] && v <= s.rect[j][3];
    return std::max(1, count);
}

double PhotonSources::skyFraction() const
{
    auto s = std::make_unique<Shadows>();
    constexpr int kDirs = 256;
    double sum = 0.0;
    for (int j = 0; j < kDirs; ++j) {
        const double z = 1.0 - 2.0 * frac(0.5 + j * 0.8566748838545029), phi = 2.0 * kPi * frac(0.5 + j * 0.7338918566271260);
        const double rz = std::sqrt(std::max(0.0, 1.0 - z * z));
        Vec3 U, V;
        double rect[4];
        projectedRect(Vec3{rz * std::cos(phi), rz * std::sin(phi), z}, U, V, rect);
        shadows(U, V, *s);
        sum += std::min(1.0, s->cdf[mBoxes.size()] / std::max(1e-300, (rect[1] - rect[0]) * (rect[3] - rect[2])));
    }
    return sum / kDirs;
}

PhotonBudget planPhotons(const ScatterFieldParams& P, const PhotonSources& src, size_t nSlots, Shadows& sunShadows)
{
    PhotonBudget B;
    const format::Background& bg = P.background;
    for (const Vec3& c : {bg.color, bg.zenith, bg.horizon}) B.skyMax = std::max({B.skyMax, c.x, c.y, c.z});
    B.sunOn = std::max({P.sunIrradiance.x, P.sunIrradiance.y, P.sunIrradiance.z}) > 0.0 && length(P.sunDir) > 0;
    B.skyOn = B.skyMax > 0.0;
    if (!B.sunOn && !B.skyOn) return B;
    double sunRect[4] = {0, 0, 0, 0};
    B.sunTravel = B.sunOn ? normalize(P.sunDir) * -1.0 : Vec3{0, -1, 0};
    src.projectedRect(B.sunTravel, B.sunU, B.sunV, sunRect);
    const double sunArea = (sunRect[1] - sunRect[0]) * (sunRect[3] - sunRect[2]);
    src.shadows(B.sunU, B.sunV, sunShadows);
    const double sunShadowArea = sunShadows.cdf[src.count()];
    const double photons = std::min(kMaxPhotons, std::max(kMinPhotons, P.photonsPerCell * double(nSlots)));
    const double sunPower = B.sunOn ? (P.sunIrradiance.x + P.sunIrradiance.y + P.sunIrradiance.z) / 3.0 * sunArea : 0.0;
    const double skyPower = B.skyOn ? B.skyMax * 4.0 * kPi * src.radius * src.radius : 0.0;
    double sunShare = sunPower / (sunPower + skyPower);
    if (B.sunOn && B.skyOn) sunShare = std::min(0.75, std::max(0.25, sunShare));
    // The budget was the grid's box's; of it, the sources' shadows take about their share of
    // its area (the sky's averaged over directions): as many photons reach the clouds as a
    // launch over the whole box would bring there, at a fraction of the cost.
    const double skyFraction = src.skyFraction();
    const double sunFraction = std::min(1.0, sunShadowArea / std::max(1e-300, sunArea));
    auto budget = [&](double n, double fraction) { return uint64_t(std::llround(std::min(n, std::max(kMinSourcePhotons, n * fraction)))); };
    B.nSun = B.sunOn && sunShadowArea > 0 ? budget(photons * sunShare, sunFraction) : 0;
    B.nSky = B.skyOn ? budget(photons * (1.0 - sunShare), skyFraction) : 0;
    B.sunUnit = B.nSun ? sunShadowArea / double(B.nSun) : 0.0;
    B.skyArea = 4.0 * src.radius * src.radius;
    B.skyUnit = B.nSky ? B.skyMax * B.skyArea * 4.0 * kPi / double(B.nSky) : 0.0;
    return B;
}

} // namespace cloudbake::render::scatter
