// OBJ and PLY meshes for a template's `meshes` (see mesh.h).
#include "cloudbake/format/mesh.h"

#include "cloudbake/error.h"
#include "cloudbake/format/keys.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <sys/stat.h>

namespace cloudbake::format {
namespace {

constexpr uint64_t kMaxVertices = uint64_t(1) << 26;  // packed edge keys need 27 bits per index

[[noreturn]] void fail(const std::string& path, const std::string& message)
{
    throw Error(ExitCode::Input, path + ": " + message);
}
[[noreturn]] void failLine(const std::string& path, size_t line, const std::string& message)
{
    fail(path + ":" + std::to_string(line), message);
}

std::string shown(const std::string& s)
{
    std::string out = s.size() > 60 ? s.substr(0, 60) + "..." : s;
    for (char& c : out)
        if (static_cast<unsigned char>(c) < 0x20) c = ' ';
    return "\"" + out + "\"";
}

// A coordinate as text: finite and within the format's coordinate range.
bool parseCoordinate(const std::string& token, double& out)
{
    if (token.empty()) return false;
    char* end = nullptr;
    errno = 0;
    out = std::strtod(token.c_str(), &end);
    return end == token.c_str() + token.size() && errno != ERANGE && std::isfinite(out) && std::fabs(out) <= kMaxCoordinate;
}

std::vector<std::string> split(const std::string& line)
{
    std::vector<std::string> out;
    std::istringstream in(line);
    std::string t;
    while (in >> t) out.push_back(t);
    return out;
}

struct Builder {
    std::string path;
    MeshGeometry mesh;
    std::vector<uint32_t> face;  // scratch

    void vertex(double x, double y, double z, size_t line)
    {
        if (mesh.vertices.size() >= kMaxVertices)
            failLine(path, line, "found more than " + std::to_string(kMaxVertices) + " vertices, expected at most that many");
        mesh.vertices.push_back({x, y, z});
    }

    // One polygon (0-based indices, already range-checked): checked, then a fan of triangles.
    void polygon(const std::vector<uint32_t>& f, const std::string& where)
    {
        if (f.size() < 3) fail(where, "found a face of " + std::to_string(f.size()) + " vertices, expected at least 3");
        std::vector<uint32_t> sorted = f;
        std::sort(sorted.begin(), sorted.end());
        if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end())
            fail(where, "found a face that uses vertex " + std::to_string(*std::adjacent_find(sorted.begin(), sorted.end()) + 1) +
                            " twice, expected distinct vertices");
        if (mesh.triangles.size() + f.size() - 2 > kMaxMeshTriangles)
            fail(where, "found more than " + std::to_string(kMaxMeshTriangles) + " triangles, expected at most that many");
        for (size_t i = 1; i + 1 < f.size(); ++i) mesh.triangles.push_back({f[0], f[i], f[i + 1]});
    }
};

// ---- OBJ ----------------------------------------------------------------------------------

MeshGeometry parseObj(const std::string& bytes, const std::string& path)
{
    Builder b{path, {}, {}};
    size_t lineNo = 0, pos = 0;
    std::vector<uint32_t> face;
    while (pos < bytes.size()) {
        size_t end = bytes.find('\n', pos);
        if (end == std::string::npos) end = bytes.size();
        std::string line = bytes.substr(pos, end - pos);
        pos = end + 1;
        ++lineNo;
        // A trailing backslash continues the line (OBJ's rule).
        while (!line.empty() && line.back() == '\\' && pos < bytes.size()) {
            line.pop_back();
            end = bytes.find('\n', pos);
            if (end == std::string::npos) end = bytes.size();
            line += " " + bytes.substr(pos, end - pos);
            pos = end + 1;
            ++lineNo;
        }
        if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
        const std::vector<std::string> t = split(line);
        if (t.empty()) continue;
        if (t[0] == "v") {
            // v x y z [w] (or v x y z r g b, the vertex colours some tools write)
            double c[3];
            if (t.size() < 4 || !parseCoordinate(t[1], c[0]) || !parseCoordinate(t[2], c[1]) || !parseCoordinate(t[3], c[2]))
                failLine(path, lineNo, "found " + shown(line) + ", expected \"v x y z\" with finite coordinates within ±1e12");
            b.vertex(c[0], c[1], c[2], lineNo);
        } else if (t[0] == "f") {
            face.clear();
            for (size_t i = 1; i < t.size(); ++i) {
                const std::string idx = t[i].substr(0, t[i].find('/'));
                char* e = nullptr;
                errno = 0;
                const long long v = std::strtoll(idx.c_str(), &e, 10);
                if (idx.empty() || e != idx.c_str() + idx.size() || errno == ERANGE || v == 0)
                    failLine(path, lineNo, "found " + shown(t[i]) + " in " + shown(line) +
                                               ", expected a vertex index (1-based, or negative from the last vertex)");
                const long long n = (long long)b.mesh.vertices.size();
                const long long zeroBased = v > 0 ? v - 1 : n + v;
                if (zeroBased < 0 || zeroBased >= n)
                    failLine(path, lineNo, "found vertex index " + std::to_string(v) + ", expected 1 to " + std::to_string(n) +
                                               " (the vertices defined so far)");
                face.push_back(uint32_t(zeroBased));
            }
            b.polygon(face, path + ":" + std::to_string(lineNo));
        }
        // vt, vn, vp, g, o, s, l, p, usemtl, mtllib, ...: not geometry of a closed surface.
    }
    return std::move(b.mesh);
}

// ---- PLY ----------------------------------------------------------------------------------

enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

bool plyType(const std::string& s, PlyType& t)
{
    static const std::pair<const char*, PlyType> names[] = {
        {"char", PlyType::Int8},      {"int8", PlyType::Int8},       {"uchar", PlyType::UInt8},   {"uint8", PlyType::UInt8},
        {"short", PlyType::Int16},    {"int16", PlyType::Int16},     {"ushort", PlyType::UInt16}, {"uint16", PlyType::UInt16},
        {"int", PlyType::Int32},      {"int32", PlyType::Int32},     {"uint", PlyType::UInt32},   {"uint32", PlyType::UInt32},
        {"float", PlyType::Float32},  {"float32", PlyType::Float32}, {"double", PlyType::Float64}, {"float64", PlyType::Float64}};
    for (const auto& n : names)
        if (s == n.first) {
            t = n.second;
            return true;
        }
    return false;
}

// Whether an ascii value fits its declared integer type (floats: any finite value). Binary
// values fit by construction; an ascii count of 1e300 would not fit the int64 the loop counts in.
bool plyFits(PlyType t, double v)
{
    switch (t) {
    case PlyType::Int8: return v >= -128 && v <= 127;
    case PlyType::UInt8: return v >= 0 && v <= 255;
    case PlyType::Int16: return v >= -32768 && v <= 32767;
    case PlyType::UInt16: return v >= 0 && v <= 65535;
    case PlyType::Int32: return v >= -2147483648.0 && v <= 2147483647.0;
    case PlyType::UInt32: return v >= 0 && v <= 4294967295.0;
    case PlyType::Float32: case PlyType::Float64: return true;
    }
    return false;
}

const char* plyName(PlyType t)
{
    switch (t) {
    case PlyType::Int8: return "char";
    case PlyType::UInt8: return "uchar";
    case PlyType::Int16: return "short";
    case PlyType::UInt16: return "ushort";
    case PlyType::Int32: return "int";
    case PlyType::UInt32: return "uint";
    case PlyType::Float32: return "float";
    case PlyType::Float64: return "double";
    }
    return "?";
}

// A value read from the file, for a message: as written for integers, %g otherwise (a cast
// of a value past int64's range, or NaN, would be undefined).
std::string shownNumber(double v)
{
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}

size_t plySize(PlyType t)
{
    switch (t) {
    case PlyType::Int8: case PlyType::UInt8: return 1;
    case PlyType::Int16: case PlyType::UInt16: return 2;
    case PlyType::Int32: case PlyType::UInt32: case PlyType::Float32: return 4;
    case PlyType::Float64: return 8;
    }
    return 0;
}

struct PlyProperty {
    std::string name;
    bool list = false;
    PlyType count = PlyType::UInt8, value = PlyType::Float32;
};

struct PlyElement {
    std::string name;
    uint64_t count = 0;
    std::vector<PlyProperty> props;
};

// Reads the values of the data section, ascii (by line) or binary little-endian.
class PlyData {
public:
    PlyData(const std::string& bytes, size_t pos, bool ascii, size_t line, const std::string& path)
        : mBytes(bytes), mPos(pos), mAscii(ascii), mLine(line), mPath(path) {}

    // Start an element item (ascii: the next non-empty line).
    void beginItem()
    {
        if (!mAscii) return;
        mTokens.clear();
        mNext = 0;
        while (mPos < mBytes.size()) {
            size_t end = mBytes.find('\n', mPos);
            if (end == std::string::npos) end = mBytes.size();
            const std::string line = mBytes.substr(mPos, end - mPos);
            mPos = end + 1;
            ++mLine;
            mTokens = split(line);
            mText = line;
            if (!mTokens.empty()) return;
        }
        fail(mPath, "ended in the data section, expected more element lines (the header's counts)");
    }

    double read(PlyType t, const char* what)
    {
        if (mAscii) {
            if (mNext >= mTokens.size())
                failLine(mPath, mLine, "found " + shown(mText) + ", expected more values (" + what + ")");
            const std::string& tok = mTokens[mNext++];
            double v;
            char* e = nullptr;
            errno = 0;
            v = std::strtod(tok.c_str(), &e);
            if (e != tok.c_str() + tok.size() || errno == ERANGE || !std::isfinite(v))
                failLine(mPath, mLine, "found " + shown(tok) + ", expected a number (" + what + ")");
            if (t != PlyType::Float32 && t != PlyType::Float64 && std::floor(v) != v)
                failLine(mPath, mLine, "found " + shown(tok) + ", expected an integer (" + what + ")");
            if (!plyFits(t, v))
                failLine(mPath, mLine, "found " + shown(tok) + ", expected a value of type " + plyName(t) + " (" + what + ")");
            return v;
        }
        const size_t n = plySize(t);
        if (mPos + n > mBytes.size())
            fail(mPath, "ends at byte " + std::to_string(mBytes.size()) + ", expected more binary data (" + what +
                            "; the header's counts)");
        unsigned char b[8];
        std::memcpy(b, mBytes.data() + mPos, n);
        mPos += n;
        uint64_t u = 0;
        for (size_t i = 0; i < n; ++i) u |= uint64_t(b[i]) << (8 * i);  // little-endian
        switch (t) {
        case PlyType::Int8: return double(int8_t(u));
        case PlyType::UInt8: return double(uint8_t(u));
        case PlyType::Int16: return double(int16_t(u));
        case PlyType::UInt16: return double(uint16_t(u));
        case PlyType::Int32: return double(int32_t(u));
        case PlyType::UInt32: return double(uint32_t(u));
        case PlyType::Float32: {
            float f;
            const uint32_t w = uint32_t(u);
            std::memcpy(&f, &w, 4);
            return double(f);
        }
        case PlyType::Float64: {
            double d;
            std::memcpy(&d, &u, 8);
            return d;
        }
        }
        return 0;
    }

    std::string where() const { return mAscii ? mPath + ":" + std::to_string(mLine) : mPath + " (byte " + std::to_string(mPos) + ")"; }
    std::string text() const { return mText; }

private:
    const std::string& mBytes;
    size_t mPos;
    bool mAscii;
    size_t mLine;
    const std::string& mPath;
    std::vector<std::string> mTokens;
    size_t mNext = 0;
    std::string mText;
};

MeshGeometry parsePly(const std::string& bytes, const std::string& path)
{
    // The header: lines up to "end_header".
    size_t pos = 0, lineNo = 0;
    bool ascii = false, haveFormat = false;
    std::vector<PlyElement> elements;
    for (;;) {
        if (pos >= bytes.size()) fail(path, "ended in the header, expected \"end_header\"");
        size_t end = bytes.find('\n', pos);
        if (end == std::string::npos) end = bytes.size();
        std::string line = bytes.substr(pos, end - pos);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        pos = end + 1;
        ++lineNo;
        const std::vector<std::string> t = split(line);
        if (lineNo == 1) {
            if (t.size() != 1 || t[0] != "ply") failLine(path, 1, "found " + shown(line) + ", expected \"ply\"");
            continue;
        }
        if (t.empty() || t[0] == "comment" || t[0] == "obj_info") continue;
        if (t[0] == "end_header") break;
        if (t[0] == "format") {
            if (t.size() != 3 || (t[1] != "ascii" && t[1] != "binary_little_endian"))
                failLine(path, lineNo, "found " + shown(line) + ", expected \"format ascii 1.0\" or \"format binary_little_endian 1.0\"");
            ascii = t[1] == "ascii";
            haveFormat = true;
        } else if (t[0] == "element") {
            char* e = nullptr;
            const unsigned long long n = t.size() == 3 ? std::strtoull(t[2].c_str(), &e, 10) : 0;
            if (t.size() != 3 || e != t[2].c_str() + t[2].size() || t[2][0] == '-')
                failLine(path, lineNo, "found " + shown(line) + ", expected \"element NAME COUNT\"");
            elements.push_back({t[1], uint64_t(n), {}});
        } else if (t[0] == "property") {
            if (elements.empty()) failLine(path, lineNo, "found " + shown(line) + " before any element, expected \"element NAME COUNT\" first");
            PlyProperty p;
            bool ok;
            if (t.size() == 5 && t[1] == "list") {
                p.list = true;
                ok = plyType(t[2], p.count) && plyType(t[3], p.value) && p.count != PlyType::Float32 && p.count != PlyType::Float64;
                p.name = t[4];
            } else {
                ok = t.size() == 3 && plyType(t[1], p.value);
                p.name = t.size() == 3 ? t[2] : "";
            }
            if (!ok)
                failLine(path, lineNo, "found " + shown(line) + ", expected \"property TYPE NAME\" or \"property list COUNT_TYPE TYPE NAME\"");
            elements.back().props.push_back(p);
        } else {
            failLine(path, lineNo, "found " + shown(line) + ", expected a PLY header line (format, element, property, comment, end_header)");
        }
    }
    if (!haveFormat) fail(path, "has no \"format\" line in its header, expected \"format ascii 1.0\" or \"format binary_little_endian 1.0\"");

    Builder b{path, {}, {}};
    const PlyElement* vertexEl = nullptr;
    const PlyElement* faceEl = nullptr;
    for (const PlyElement& el : elements) {
        if (el.name == "vertex") vertexEl = &el;
        if (el.name == "face") faceEl = &el;
    }
    if (!vertexEl || !faceEl) fail(path, "has no \"vertex\" or no \"face\" element, expected both");
    int xyz[3] = {-1, -1, -1};
    for (size_t i = 0; i < vertexEl->props.size(); ++i)
        for (int k = 0; k < 3; ++k)
            if (!vertexEl->props[i].list && vertexEl->props[i].name == std::string(1, char('x' + k))) xyz[k] = int(i);
    if (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0) fail(path, "has no vertex properties x, y and z, expected all three");
    int indices = -1;
    for (size_t i = 0; i < faceEl->props.size(); ++i)
        if (faceEl->props[i].list && (faceEl->props[i].name == "vertex_indices" || faceEl->props[i].name == "vertex_index"))
            indices = int(i);
    if (indices < 0) fail(path, "has no face property \"list ... vertex_indices\", expected one");
    if (vertexEl->count > kMaxVertices) fail(path, "declares " + std::to_string(vertexEl->count) + " vertices, expected at most " + std::to_string(kMaxVertices));
    if (faceEl->count > kMaxMeshTriangles) fail(path, "declares " + std::to_string(faceEl->count) + " faces, expected at most " + std::to_string(kMaxMeshTriangles));

    PlyData data(bytes, pos, ascii, lineNo, path);
    std::vector<uint32_t> face;
    for (const PlyElement& el : elements) {
        // A binary item of no properties holds no bytes: its count, up to 2^64 - 1, reads nothing.
        if (!ascii && el.props.empty()) continue;
        for (uint64_t item = 0; item < el.count; ++item) {
            data.beginItem();
            double c[3] = {0, 0, 0};
            for (size_t pi = 0; pi < el.props.size(); ++pi) {
                const PlyProperty& p = el.props[pi];
                if (!p.list) {
                    const double v = data.read(p.value, p.name.c_str());
                    if (&el == vertexEl)
                        for (int k = 0; k < 3; ++k)
                            if (int(pi) == xyz[k]) c[k] = v;
                    continue;
                }
                const double n = data.read(p.count, (p.name + " count").c_str());
                if (n < 0) fail(data.where(), "found a list of " + std::to_string(n) + " items, expected a count >= 0");
                const bool isFace = &el == faceEl && int(pi) == indices;
                if (isFace) face.clear();
                for (int64_t k = 0; k < int64_t(n); ++k) {
                    const double v = data.read(p.value, p.name.c_str());
                    if (!isFace) continue;
                    const uint64_t nv = vertexEl->count;
                    // Negated so that NaN is refused too (a float or double index list).
                    if (!(v >= 0 && v < double(nv) && std::floor(v) == v))
                        fail(data.where(), "found vertex index " + shownNumber(v) + ", expected 0 to " +
                                               std::to_string(int64_t(nv) - 1) + " (0-based integers, the vertex element's count)");
                    face.push_back(uint32_t(v));
                }
                if (isFace) {
                    if (vertexEl > faceEl)
                        fail(path, "lists its faces before its vertices, expected the vertex element first");
                    b.polygon(face, data.where());
                }
            }
            if (&el == vertexEl) {
                for (int k = 0; k < 3; ++k)
                    if (!std::isfinite(c[k]) || std::fabs(c[k]) > kMaxCoordinate)
                        fail(data.where(), "found a vertex coordinate " + std::to_string(c[k]) + ", expected a finite coordinate within ±1e12");
                b.mesh.vertices.push_back({c[0], c[1], c[2]});
            }
        }
    }
    return std::move(b.mesh);
}

// ---- checks -------------------------------------------------------------------------------

void checkClosed(MeshGeometry& m, const std::string& path)
{
    if (m.triangles.empty()) fail(path, "has no faces, expected a closed mesh (OBJ \"f\" lines, or a PLY face element)");
    // Every undirected edge exactly twice; consistently oriented when each direction occurs once.
    std::vector<uint64_t> edges;
    edges.reserve(m.triangles.size() * 3);
    for (const auto& t : m.triangles)
        for (int k = 0; k < 3; ++k) {
            const uint64_t a = t[size_t(k)], b = t[size_t((k + 1) % 3)];
            const uint64_t lo = std::min(a, b), hi = std::max(a, b);
            edges.push_back(((lo << 27 | hi) << 1) | (a < b ? 0u : 1u));
        }
    std::sort(edges.begin(), edges.end());
    bool consistent = true;
    size_t bad = 0;
    uint64_t firstBad = 0, firstCount = 0;
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && (edges[j] >> 1) == (edges[i] >> 1)) ++j;
        const size_t count = j - i;
        if (count != 2) {
            if (bad++ == 0) firstBad = edges[i] >> 1, firstCount = count;
        } else if ((edges[i] & 1) == (edges[i + 1] & 1)) {
            consistent = false;
        }
        i = j;
    }
    if (bad > 0) {
        const uint64_t lo = firstBad >> 27, hi = firstBad & ((uint64_t(1) << 27) - 1);
        fail(path, std::string(firstCount == 1 ? "is not closed" : "is not a manifold surface") +
                       ": the edge between vertices " + std::to_string(lo + 1) + " and " + std::to_string(hi + 1) +
                       " (1-based) belongs to " + std::to_string(firstCount) + " face" + (firstCount == 1 ? "" : "s") +
                       ", expected 2 (" + std::to_string(bad) + " edge" + (bad == 1 ? "" : "s") +
                       " like it); a mesh shape must be a closed surface, each edge shared by exactly two faces");
    }
    // The box of the vertices the faces use, and the enclosed volume.
    bool first = true;
    for (const auto& t : m.triangles)
        for (uint32_t v : t) {
            const Vec3& p = m.vertices[v];
            for (int k = 0; k < 3; ++k) {
                m.boxMin[k] = first ? p[k] : std::min(m.boxMin[k], p[k]);
                m.boxMax[k] = first ? p[k] : std::max(m.boxMax[k], p[k]);
            }
            first = false;
        }
    for (int k = 0; k < 3; ++k)
        if (!(m.boxMax[k] > m.boxMin[k]))
            fail(path, std::string("is flat (no extent along ") + char('x' + k) + "), expected a closed mesh that encloses a volume");
    // Divergence theorem about the box centre (smaller rounding); exact only when oriented
    // consistently, else the box's volume bounds it (the bake's estimate needs an upper bound).
    const Vec3 c = {(m.boxMin[0] + m.boxMax[0]) / 2, (m.boxMin[1] + m.boxMax[1]) / 2, (m.boxMin[2] + m.boxMax[2]) / 2};
    double six = 0;
    for (const auto& t : m.triangles) {
        const Vec3& p0 = m.vertices[t[0]];
        const Vec3& p1 = m.vertices[t[1]];
        const Vec3& p2 = m.vertices[t[2]];
        const double a[3] = {p0[0] - c[0], p0[1] - c[1], p0[2] - c[2]};
        const double b[3] = {p1[0] - c[0], p1[1] - c[1], p1[2] - c[2]};
        const double d[3] = {p2[0] - c[0], p2[1] - c[1], p2[2] - c[2]};
        six += a[0] * (b[1] * d[2] - b[2] * d[1]) - a[1] * (b[0] * d[2] - b[2] * d[0]) + a[2] * (b[0] * d[1] - b[1] * d[0]);
    }
    const double boxVolume = (m.boxMax[0] - m.boxMin[0]) * (m.boxMax[1] - m.boxMin[1]) * (m.boxMax[2] - m.boxMin[2]);
    m.volume = consistent ? std::fabs(six) / 6.0 : boxVolume;
    if (consistent && !(m.volume > 1e-9 * boxVolume))
        fail(path, "encloses no volume, expected a closed mesh around a solid");
}

} // namespace

MeshGeometry parseMesh(const std::string& bytes, const std::string& path)
{
    if (bytes.empty()) fail(path, "is empty, expected an OBJ or PLY mesh");
    const bool ply = bytes.compare(0, 3, "ply") == 0 && (bytes.size() == 3 || bytes[3] == '\n' || bytes[3] == '\r');
    if (!ply && bytes.find('\0') != std::string::npos)
        fail(path, "holds binary data, expected a text OBJ file or a PLY file (starting with \"ply\")");
    MeshGeometry m = ply ? parsePly(bytes, path) : parseObj(bytes, path);
    checkClosed(m, path);
    uint64_t h = 0xcbf29ce484222325ULL;
    for (unsigned char ch : bytes) h = (h ^ ch) * 0x100000001b3ULL;
    m.hash = h;
    return m;
}

MeshGeometry readMesh(const std::string& path)
{
    struct stat st;
    if (::stat(path.c_str(), &st) != 0) fail(path, std::string("cannot read mesh: ") + std::strerror(errno));
    if (!S_ISREG(st.st_mode)) fail(path, "cannot read mesh: not a regular file");
    if (st.st_size > kMaxMeshBytes)
        fail(path, "cannot read mesh: " + std::to_string((long long)st.st_size) + " bytes, larger than the limit of 1 GiB");
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path, std::string("cannot read mesh: ") + std::strerror(errno));
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) fail(path, std::string("cannot read mesh: ") + std::strerror(errno));
    return parseMesh(bytes, path);
}

} // namespace cloudbake::format
