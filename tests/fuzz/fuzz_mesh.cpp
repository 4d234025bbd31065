// libFuzzer target: cloudbake::format::parseMesh (format/mesh.h), the OBJ and PLY reader of a
// template's `meshes`, on arbitrary bytes. Mesh files come from users and other tools, so the
// reader sees untrusted input.
//
// Properties checked on every input, beyond "does not crash, hang, leak or hit UB":
//  - the only exception is cloudbake::Error with ExitCode::Input (exit 3, as mesh.h and
//    docs/FORMATS.md "Meshes" say), its message starts with the path ("fuzz.mesh"), and a
//    line it names ("fuzz.mesh:LINE: ") or a byte ("fuzz.mesh (byte N): ") lies in the input;
//  - an accepted mesh has at least one triangle, every index in range and three distinct
//    indices per triangle, finite coordinates within ±1e12, a box (min < max on every axis)
//    that holds every vertex the faces use, a finite volume > 0 no larger than the box's, at
//    most kMaxMeshTriangles triangles, and the FNV-1a hash of the bytes it was given.
// parseMesh works on bytes in memory: no file per input (readMesh only adds stat and read).
#include "cloudbake/error.h"
#include "cloudbake/format/mesh.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

const char* const kPath = "fuzz.mesh";

[[noreturn]] void violated(const char* what, const std::string& detail)
{
    std::fprintf(stderr, "fuzz_mesh: property violated: %s: %s\n", what, detail.substr(0, 300).c_str());
    std::abort();
}

void checkRefusal(const cloudbake::Error& e, const std::string& bytes)
{
    const std::string m = e.what();
    if (e.code() != cloudbake::ExitCode::Input)
        violated("mesh errors are input errors (exit 3)", std::to_string(int(e.code())) + ": " + m);
    const std::string path = kPath;
    if (m.compare(0, path.size(), path) != 0) violated("the message names the mesh file", m);
    const char* rest = m.c_str() + path.size();
    unsigned long long n = 0;
    int used = 0;
    if (std::sscanf(rest, ":%llu: %n", &n, &used) == 1 && used > 0) {
        // Lines counted from 1; the last line may be unterminated.
        const unsigned long long lines = 1 + uint64_t(std::count(bytes.begin(), bytes.end(), '\n'));
        if (n < 1 || n > lines) violated("the line it names is in the input", m);
    } else if (std::sscanf(rest, " (byte %llu): %n", &n, &used) == 1 && used > 0) {
        if (n > bytes.size()) violated("the byte it names is in the input", m);
    } else if (std::string(rest).compare(0, 2, ": ") != 0) {
        violated("the message is \"PATH: ...\", \"PATH:LINE: ...\" or \"PATH (byte N): ...\"", m);
    }
}

void checkMesh(const cloudbake::format::MeshGeometry& g, const std::string& bytes)
{
    using cloudbake::format::kMaxMeshTriangles;
    if (g.triangles.empty()) violated("an accepted mesh has faces", "");
    if (g.triangles.size() > kMaxMeshTriangles) violated("at most kMaxMeshTriangles triangles", std::to_string(g.triangles.size()));
    for (const auto& v : g.vertices)
        for (int k = 0; k < 3; ++k)
            if (!std::isfinite(v[k]) || std::fabs(v[k]) > 1e12) violated("coordinates finite within ±1e12", std::to_string(v[k]));
    for (int k = 0; k < 3; ++k)
        if (!(g.boxMin[k] < g.boxMax[k])) violated("the box has an extent on every axis", std::to_string(k));
    for (const auto& t : g.triangles) {
        for (uint32_t i : t) {
            if (i >= g.vertices.size())
                violated("face indices in range", std::to_string(i) + " of " + std::to_string(g.vertices.size()));
            for (int k = 0; k < 3; ++k)
                if (g.vertices[i][k] < g.boxMin[k] || g.vertices[i][k] > g.boxMax[k]) violated("the box holds the faces' vertices", "");
        }
        if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) violated("a triangle has three distinct vertices", "");
    }
    const double box = (g.boxMax[0] - g.boxMin[0]) * (g.boxMax[1] - g.boxMin[1]) * (g.boxMax[2] - g.boxMin[2]);
    if (!std::isfinite(g.volume) || !(g.volume > 0.0)) violated("the volume is finite and > 0", std::to_string(g.volume));
    // Rounding of the divergence sum: a little over the box is allowed, not more.
    if (g.volume > box * (1 + 1e-9)) violated("the volume fits in the box", std::to_string(g.volume) + " > " + std::to_string(box));
    uint64_t h = 0xcbf29ce484222325ULL;
    for (unsigned char ch : bytes) h = (h ^ ch) * 0x100000001b3ULL;
    if (g.hash != h) violated("the hash is FNV-1a of the bytes", "");
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string bytes(reinterpret_cast<const char*>(data), size);
    cloudbake::format::MeshGeometry g;
    try {
        g = cloudbake::format::parseMesh(bytes, kPath);
    } catch (const cloudbake::Error& e) {
        checkRefusal(e, bytes);
        return 0;
    }
    checkMesh(g, bytes);
    return 0;
}
