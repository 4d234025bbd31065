// cloudbake/format/mesh.h — the closed triangle meshes a template may use as macrostructure
// (the template's `meshes`, docs/FORMATS.md "Meshes").
//
// Two small readers, no third-party code:
//   - Wavefront OBJ: `v x y z` and `f a b c ...` lines (1-based or negative indices,
//     `a/t/n` forms); polygons are triangulated as fans; vt, vn, g, o, s, usemtl, mtllib,
//     l, comments and other statements are ignored.
//   - PLY, `ascii` or `binary_little_endian`: the `vertex` element's x, y, z (float or
//     double) and the `face` element's `vertex_indices` (or `vertex_index`) list; other
//     properties and elements are skipped.
// A mesh is checked when read: at least one face, every index in range, no face with fewer
// than three distinct vertices, finite coordinates within ±1e12, and closed: every edge is
// shared by exactly two faces (a manifold surface; its orientation may vary, the inside is
// found by OpenVDB's mesh-to-volume flood fill). Errors are Error(Input) (exit 3) naming
// the mesh file, with the line (OBJ, ascii PLY) and what was expected.
#pragma once

#include "cloudbake/vecmath.h"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace cloudbake::format {

struct MeshGeometry {
    std::vector<Vec3> vertices;                    // in the file's units (template space before translate/scale)
    std::vector<std::array<uint32_t, 3>> triangles;
    Vec3 boxMin, boxMax;                           // of the vertices the faces use
    double volume = 0.0;                           // enclosed volume, file units³ (> 0)
    uint64_t hash = 0;                             // FNV-1a of the file's bytes (a tiled bake's identity)
};

// Limits: a mesh file past these is refused before it is parsed (exit 3).
constexpr long long kMaxMeshBytes = 1ll << 30;        // 1 GiB
constexpr uint64_t kMaxMeshTriangles = 20000000;      // after triangulation

// Read and check the mesh at `path` (OBJ by default, PLY when the file starts with "ply").
// Error(Input) "PATH:LINE: found X, expected Y" or "PATH: not closed: ...".
MeshGeometry readMesh(const std::string& path);

// The same from bytes already read (`path` names them in messages).
MeshGeometry parseMesh(const std::string& bytes, const std::string& path);

} // namespace cloudbake::format
