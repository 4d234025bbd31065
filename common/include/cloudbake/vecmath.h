// cloudbake/vecmath.h — the one vector, box and transform vocabulary of the project (after
// pbrt-v4's util/vecmath.h): Vec3 (double x, y, z), BBox3 and Affine, used by the formats,
// the baker and the renderer alike. No OpenVDB here: the renderer does not link it.
//
// Conventions: the world is y-up, lengths in world units (metres for cloudbake's grids);
// "index" space is a grid's voxel lattice, where voxel (i,j,k) sits at index position
// (i,j,k) (vertex-centred, OpenVDB's convention). See docs/CONVENTIONS.md.
#pragma once

#include <algorithm>
#include <cmath>

namespace cloudbake {

struct Vec3 {
    double x = 0, y = 0, z = 0;
    constexpr Vec3() = default;
    constexpr Vec3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
    // Component i (0: x, 1: y, 2: z); constant indices compile to a member access.
    constexpr double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    constexpr double& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    friend constexpr bool operator==(const Vec3& a, const Vec3& b) { return a.x == b.x && a.y == b.y && a.z == b.z; }
    friend constexpr bool operator!=(const Vec3& a, const Vec3& b) { return !(a == b); }
};

constexpr Vec3 operator+(const Vec3& a, const Vec3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
constexpr Vec3 operator-(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
constexpr Vec3 operator-(const Vec3& a) { return {-a.x, -a.y, -a.z}; }
constexpr Vec3 operator*(const Vec3& a, double s) { return {a.x * s, a.y * s, a.z * s}; }
constexpr Vec3 operator*(double s, const Vec3& a) { return a * s; }
// Component-wise product.
constexpr Vec3 mul(const Vec3& a, const Vec3& b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
constexpr double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
constexpr Vec3 cross(const Vec3& a, const Vec3& b)
{
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double length(const Vec3& a) { return std::sqrt(dot(a, a)); }
inline Vec3 normalize(const Vec3& a) { return a * (1.0 / length(a)); }
inline bool isFinite(const Vec3& a) { return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z); }
constexpr Vec3 lerp(const Vec3& a, const Vec3& b, double t) { return a + (b - a) * t; }
inline Vec3 componentMin(const Vec3& a, const Vec3& b) { return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)}; }
inline Vec3 componentMax(const Vec3& a, const Vec3& b) { return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)}; }

// An axis-aligned box; empty when min > max on any axis (the default).
struct BBox3 {
    Vec3 min{1, 1, 1}, max{0, 0, 0};
    bool empty() const { return min.x > max.x || min.y > max.y || min.z > max.z; }
    Vec3 center() const { return (min + max) * 0.5; }
    Vec3 extent() const { return max - min; }
    // The distances from p to the box's nearest point (0 inside it) and to its farthest corner.
    void distancesFrom(const Vec3& p, double& nearest, double& farthest) const
    {
        const double c[3] = {p.x, p.y, p.z}, lo[3] = {min.x, min.y, min.z}, hi[3] = {max.x, max.y, max.z};
        double near2 = 0.0, far2 = 0.0;
        for (int a = 0; a < 3; ++a) {
            const double d = c[a] < lo[a] ? lo[a] - c[a] : c[a] > hi[a] ? c[a] - hi[a] : 0.0;
            const double f = std::max(std::abs(c[a] - lo[a]), std::abs(c[a] - hi[a]));
            near2 += d * d, far2 += f * f;
        }
        nearest = std::sqrt(near2), farthest = std::sqrt(far2);
    }
    void expand(const Vec3& p)
    {
        if (empty()) {
            min = max = p;
            return;
        }
        min = componentMin(min, p);
        max = componentMax(max, p);
    }
};

// A row-vector affine map (OpenVDB's convention): world = [i j k 1] · M.
struct Affine {
    double m[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
    Vec3 apply(const Vec3& p) const
    {
        return {p.x * m[0][0] + p.y * m[1][0] + p.z * m[2][0] + m[3][0], p.x * m[0][1] + p.y * m[1][1] + p.z * m[2][1] + m[3][1],
                p.x * m[0][2] + p.y * m[1][2] + p.z * m[2][2] + m[3][2]};
    }
    Vec3 applyLinear(const Vec3& d) const
    {
        return {d.x * m[0][0] + d.y * m[1][0] + d.z * m[2][0], d.x * m[0][1] + d.y * m[1][1] + d.z * m[2][1],
                d.x * m[0][2] + d.y * m[1][2] + d.z * m[2][2]};
    }
    Vec3 row(int r) const { return {m[r][0], m[r][1], m[r][2]}; }
    double det3() const
    {
        return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
               m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    }
    // Inverse of an invertible affine map (the caller checks det3()).
    Affine inverse() const
    {
        Affine r;
        const double id = 1.0 / det3();
        r.m[0][0] = (m[1][1] * m[2][2] - m[1][2] * m[2][1]) * id;
        r.m[0][1] = (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * id;
        r.m[0][2] = (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * id;
        r.m[1][0] = (m[1][2] * m[2][0] - m[1][0] * m[2][2]) * id;
        r.m[1][1] = (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * id;
        r.m[1][2] = (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * id;
        r.m[2][0] = (m[1][0] * m[2][1] - m[1][1] * m[2][0]) * id;
        r.m[2][1] = (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * id;
        r.m[2][2] = (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * id;
        const Vec3 t = r.applyLinear(Vec3{m[3][0], m[3][1], m[3][2]});
        r.m[3][0] = -t.x;
        r.m[3][1] = -t.y;
        r.m[3][2] = -t.z;
        return r;
    }
};

} // namespace cloudbake
