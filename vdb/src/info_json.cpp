// info_json.cpp — `cloudrender --info`: a file's grids as JSON (see reader.h; the schema is
// in docs/FORMATS.md). Programs such as the Blender add-on read grids through this, so the
// file format is parsed in one place.
#include "cloudbake/vdb/reader.h"

#include <cmath>
#include <cstdio>
#include <string>

namespace cloudbake::vdb {

namespace {

std::string number(double x)
{
    if (!std::isfinite(x)) return "null";
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", x);
    return buf;
}

std::string quoted(const std::string& s)
{
    std::string out = "\"";
    for (const char ch : s) {
        const unsigned char c = static_cast<unsigned char>(ch);
        if (c == '"') out += "\\\"";
        else if (c == '\\') out += "\\\\";
        else if (c == '\n') out += "\\n";
        else if (c == '\t') out += "\\t";
        else if (c == '\r') out += "\\r";
        else if (c < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            out += buf;
        } else {
            out += ch;  // UTF-8 passes through; other bytes are the file's
        }
    }
    return out + "\"";
}

std::string vec3(const Vec3& v) { return "[" + number(v.x) + ", " + number(v.y) + ", " + number(v.z) + "]"; }
std::string coord(const int32_t c[3])
{
    return "[" + std::to_string(c[0]) + ", " + std::to_string(c[1]) + ", " + std::to_string(c[2]) + "]";
}

} // namespace

std::string fileInfoJson(const FileInfo& fi)
{
    std::string o = "{\n  \"path\": " + quoted(fi.path) + ",\n";
    o += "  \"format\": " + quoted(fi.fileVersion ? "openvdb" : "nanovdb") + ",\n";
    o += "  \"description\": " + quoted(fi.format) + ",\n";
    o += "  \"file_version\": " + (fi.fileVersion ? std::to_string(fi.fileVersion) : std::string("null")) + ",\n";
    o += "  \"grids\": [";
    for (size_t gi = 0; gi < fi.grids.size(); ++gi) {
        const GridInfo& g = fi.grids[gi];
        o += gi ? ",\n    {\n" : "\n    {\n";
        o += "      \"name\": " + quoted(g.name) + ",\n";
        o += "      \"type\": " + quoted(g.type) + ",\n";
        o += "      \"class\": " + quoted(g.gridClass) + ",\n";
        o += "      \"float\": " + std::string(g.floatValues ? "true" : "false") + ",\n";
        o += "      \"half\": " + std::string(g.half ? "true" : "false") + ",\n";
        o += "      \"voxel_size\": " + (g.hasVoxelSize ? vec3(g.voxelSize) : std::string("null")) + ",\n";
        if (g.hasTransform) {
            o += "      \"transform\": [";
            for (int r = 0; r < 4; ++r) {
                o += r ? ", [" : "[";
                for (int c = 0; c < 4; ++c) o += (c ? ", " : "") + number(g.indexToWorld.m[r][c]);
                o += "]";
            }
            o += "],\n";
        } else {
            o += "      \"transform\": null,\n";
        }
        o += "      \"active_voxel_count\": " + (g.hasVoxelCount ? std::to_string(g.voxelCount) : std::string("null")) + ",\n";
        if (g.hasBox) {
            o += "      \"index_bbox\": [" + coord(g.boxMin) + ", " + coord(g.boxMax) + "],\n";
            if (g.hasTransform) {
                // The box of the active voxels' centres in world space (OpenVDB's
                // Transform::indexToWorld of the index box: its eight corners).
                BBox3 w;
                for (int c = 0; c < 8; ++c)
                    w.expand(g.indexToWorld.apply(Vec3((c & 1) ? g.boxMax[0] : g.boxMin[0], (c & 2) ? g.boxMax[1] : g.boxMin[1],
                                                       (c & 4) ? g.boxMax[2] : g.boxMin[2])));
                o += "      \"world_bbox\": [" + vec3(w.min) + ", " + vec3(w.max) + "],\n";
            } else {
                o += "      \"world_bbox\": null,\n";
            }
        } else {
            o += "      \"index_bbox\": null,\n      \"world_bbox\": null,\n";
        }
        o += "      \"cloudbake_version\": " + (g.cloudbakeVersion.empty() ? std::string("null") : quoted(g.cloudbakeVersion)) + ",\n";
        o += "      \"metadata\": {";
        for (size_t i = 0; i < g.metadata.size(); ++i)
            o += (i ? ",\n        " : "\n        ") + quoted(g.metadata[i].first) + ": " + g.metadata[i].second;
        o += g.metadata.empty() ? "}\n" : "\n      }\n";
        o += "    }";
    }
    o += fi.grids.empty() ? "]\n}\n" : "\n  ]\n}\n";
    return o;
}

} // namespace cloudbake::vdb
