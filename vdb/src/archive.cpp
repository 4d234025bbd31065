// archive.cpp — archive header, grid descriptors, metadata (see archive.h).
#include "archive.h"

#include "topology.h"
#include "transform.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>

namespace cloudbake::vdb {

namespace {

// Byte sizes of OpenVDB's fixed-size metadata types: TypedMetadata<T>::readValue reads
// sizeof(T) whatever the stored size says, so a mismatch marks a corrupt file.
const std::map<std::string, uint32_t>& fixedMetadataSizes()
{
    static const std::map<std::string, uint32_t> sizes = {
        {"bool", 1},   {"float", 4},  {"double", 8}, {"int32", 4},  {"int64", 8},
        {"vec2i", 8},  {"vec2s", 8},  {"vec2d", 16}, {"vec3i", 12}, {"vec3s", 12},
        {"vec3d", 24}, {"vec4i", 16}, {"vec4s", 16}, {"vec4d", 32}, {"mat4s", 64},
        {"mat4d", 128},
    };
    return sizes;
}

std::string jsonNumber(double x)
{
    if (!std::isfinite(x)) return "null";
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", x);
    return buf;
}

// A metadata value as JSON text (for cloudrender --info), or "" for a type not shown:
// strings (escaped by the caller's quoting rules, see jsonString), bools, numbers, and
// vectors and matrices of numbers as arrays.
std::string jsonString(const uint8_t* p, size_t n)
{
    // Valid UTF-8 passes through; a file whose string is not UTF-8 gets its high bytes
    // as \u00XX (Latin-1), so that the output is always valid JSON.
    bool utf8 = true;
    for (size_t i = 0; i < n && utf8;) {
        const uint8_t c = p[i];
        const size_t len = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
        if (len == 0 || i + len > n) utf8 = false;
        for (size_t k = 1; utf8 && k < len; ++k) utf8 = (p[i + k] >> 6) == 2;
        i += len ? len : 1;
    }
    std::string out = "\"";
    for (size_t i = 0; i < n; ++i) {
        const uint8_t c = p[i];
        char buf[8];
        if (c == '"') out += "\\\"";
        else if (c == '\\') out += "\\\\";
        else if (c < 0x20 || (c >= 0x80 && !utf8) || c == 0x7f) {
            std::snprintf(buf, sizeof buf, "\\u%04x", unsigned(c));
            out += buf;
        } else {
            out += char(c);
        }
    }
    return out + "\"";
}

std::string metadataJson(const std::string& type, const uint8_t* v, uint32_t size)
{
    if (type == "string") return jsonString(v, size);
    if (type == "bool") return v[0] ? "true" : "false";
    auto ints = [&](size_t n, size_t bytes) {
        std::string s = n > 1 ? "[" : "";
        for (size_t i = 0; i < n; ++i) {
            int64_t x = 0;
            if (bytes == 4) {
                int32_t y;
                std::memcpy(&y, v + 4 * i, 4);
                x = y;
            } else {
                std::memcpy(&x, v + 8 * i, 8);
            }
            s += (i ? ", " : "") + std::to_string(x);
        }
        return n > 1 ? s + "]" : s;
    };
    auto reals = [&](size_t n, size_t bytes) {
        std::string s = n > 1 ? "[" : "";
        for (size_t i = 0; i < n; ++i) {
            double x;
            if (bytes == 4) {
                float y;
                std::memcpy(&y, v + 4 * i, 4);
                x = y;
            } else {
                std::memcpy(&x, v + 8 * i, 8);
            }
            s += (i ? ", " : "") + jsonNumber(x);
        }
        return n > 1 ? s + "]" : s;
    };
    if (type == "int32") return ints(1, 4);
    if (type == "int64") return ints(1, 8);
    if (type == "float") return reals(1, 4);
    if (type == "double") return reals(1, 8);
    if (type.size() == 5 && (type.compare(0, 3, "vec") == 0 || type.compare(0, 3, "mat") == 0)) {
        const size_t n = size_t(type[3] - '0') * (type[0] == 'm' ? size_t(type[3] - '0') : 1);
        if (type[4] == 'i') return ints(n, 4);
        if (type[4] == 's') return reals(n, 4);
        if (type[4] == 'd') return reals(n, 8);
    }
    return "";
}

void readUuid(ByteCursor& c)
{
    c.need(kUuidBytes, "UUID");
    for (size_t i = 0; i < kUuidBytes; ++i) {
        const char ch = char(c.here()[i]);
        const bool dash = std::find(std::begin(kUuidDashes), std::end(kUuidDashes), i) != std::end(kUuidDashes);
        if (dash ? ch != '-' : !std::isxdigit(static_cast<unsigned char>(ch))) c.fail("malformed file UUID");
    }
    c.skip(kUuidBytes, "UUID");
}

} // namespace

std::string baseName(const std::string& uniqueName)
{
    const auto sep = uniqueName.find(kUniqueNameSeparator);
    return sep == std::string::npos ? uniqueName : uniqueName.substr(0, sep);
}

void readMetadata(ByteCursor& c, GridRecord* grid)
{
    const uint32_t count = c.read<uint32_t>("metadata count");
    if (uint64_t(count) * kMinMetadataRecordBytes > c.remaining())
        c.fail("metadata count " + std::to_string(count) + " does not fit in the file");
    for (uint32_t i = 0; i < count; ++i) {
        const std::string name = c.readString("metadata name");
        const std::string type = c.readString("metadata type");
        const uint32_t size = c.read<uint32_t>("metadata size");
        c.need(size, "metadata value");
        const uint8_t* value = c.here();
        const auto& fixed = fixedMetadataSizes();
        const auto it = fixed.find(type);
        if (it != fixed.end()) {
            if (size != it->second)
                c.fail("metadata '" + name + "' of type " + type + " has " + std::to_string(size) + " bytes, expected " +
                       std::to_string(it->second));
            if (type == "bool" && value[0] > 1) c.fail("metadata '" + name + "' is not a valid bool");
        }
        if (grid) {
            // Only types whose size was checked above (and strings) are decoded.
            const std::string json = (type == "string" || it != fixed.end()) ? metadataJson(type, value, size) : "";
            if (!json.empty()) grid->info.metadata.emplace_back(name, json);
            if (name == "class" && type == "string") grid->info.gridClass = std::string(reinterpret_cast<const char*>(value), size);
            if (name == "cloudbake_version" && type == "string")
                grid->info.cloudbakeVersion = std::string(reinterpret_cast<const char*>(value), size);
            if (name == "file_voxel_count" && type == "int64") {
                int64_t n;
                std::memcpy(&n, value, sizeof n);
                grid->info.hasVoxelCount = n >= 0;
                grid->info.voxelCount = uint64_t(std::max<int64_t>(n, 0));
            }
            if (name == "cloudbake_instance_boxes" && type == "string")
                grid->info.instanceBoxes = std::string(reinterpret_cast<const char*>(value), size);
            if (name == "is_saved_as_half_float") {
                if (type != "bool") c.fail("metadata 'is_saved_as_half_float' has type '" + type + "', expected bool");
                grid->readAsHalf = value[0] == 1;
            }
            if ((name == "file_bbox_min" || name == "file_bbox_max") && type == "vec3i") {
                std::memcpy(name == "file_bbox_min" ? grid->claimedMin : grid->claimedMax, value, kBboxMetadataBytes);
                grid->hasClaimedBBox = true;
            }
        }
        c.skip(size, "metadata value");
    }
}

Archive readArchive(const uint8_t* data, size_t size)
{
    Archive archive;
    ByteCursor c(data, size);
    // Archive::readHeader
    const int64_t magic = c.read<int64_t>("magic number");
    if (magic != kMagic) {
        if (size >= kNanoVdbMinBytes && std::memcmp(data, kNanoVdbMagic, std::min(size, kNanoVdbMagicBytes)) == 0)
            c.fail("starts like a NanoVDB file but has no complete NanoVDB magic number (truncated, or a NanoVDB format this reader does not know)");
        // Say what the file looks like instead: a byte offset means nothing here.
        const bool json = size > 0 && (data[0] == '{' || data[0] == '[');
        throw FormatError{json ? "it is JSON, not a grid (a template or scene? bake it with cloudbake first)"
                               : "it has no OpenVDB or NanoVDB magic number"};
    }
    archive.fileVersion = c.read<uint32_t>("file version");
    // The library version that follows says which OpenVDB wrote the file; the format
    // version alone says how to read it (OpenVDB 11 and 12, Blender 4's, still write 224).
    std::string writer;
    if (c.remaining() >= 8) {
        archive.libraryMajor = c.read<uint32_t>("library major version");
        archive.libraryMinor = c.read<uint32_t>("library minor version");
        writer = " (written by OpenVDB " + std::to_string(archive.libraryMajor) + "." + std::to_string(archive.libraryMinor) + ")";
    }
    const std::string range = std::to_string(kMinFileVersion) + " to " + std::to_string(kMaxFileVersion);
    if (archive.fileVersion < kMinFileVersion)
        c.fail("VDB file format version " + std::to_string(archive.fileVersion) + writer + " is older than this reader decodes (" +
               range + ", OpenVDB 3.0 and later); re-save it with a current OpenVDB, e.g. vdb_tool -read IN -write OUT");
    if (archive.fileVersion > kMaxFileVersion)
        c.fail("VDB file format version " + std::to_string(archive.fileVersion) + writer + " is newer than this reader decodes (" +
               range + ", OpenVDB 3.0 to 13); re-save it with one of those");
    if (writer.empty()) c.read<uint64_t>("library version");  // too short for it: fails
    // Without grid offsets (written to a stream) grids follow each other: each must be
    // walked whole to find the next one.
    archive.hasOffsets = c.readBool("grid-offsets flag");
    readUuid(c);
    readMetadata(c, nullptr);
    // Archive: grid count, then descriptors, each followed by its grid's data.
    const int32_t count = c.read<int32_t>("grid count");
    if (count < 0) c.fail("negative grid count " + std::to_string(count));
    if (uint64_t(count) * kMinDescriptorBytes > c.remaining()) c.fail("grid count " + std::to_string(count) + " does not fit in the file");
    const std::string halfSuffix = kHalfFloatTypeSuffix;
    for (int32_t i = 0; i < count; ++i) {
        GridRecord g;
        g.uniqueName = c.readString("grid name");
        g.info.name = baseName(g.uniqueName);
        std::string type = c.readString("grid type");
        if (type.size() > halfSuffix.size() && type.compare(type.size() - halfSuffix.size(), halfSuffix.size(), halfSuffix) == 0) {
            g.info.half = true;
            type.resize(type.size() - halfSuffix.size());
        }
        if (type.empty()) c.fail("grid '" + g.info.name + "' has an empty type name");
        g.info.type = type;
        g.halfTree = type == kHalfTreeType;
        g.instanceParent = c.readString("instance parent name");
        g.gridPos = c.read<int64_t>("grid position");
        g.blockPos = c.read<int64_t>("block position");
        g.endPos = c.read<int64_t>("end position");
        if (archive.hasOffsets) {
            if (g.gridPos != int64_t(c.pos()) || g.endPos < g.gridPos || g.endPos > int64_t(size) ||
                (g.instanceParent.empty() && (g.blockPos < g.gridPos || g.blockPos > g.endPos)))
                c.fail("grid '" + g.info.name + "' has inconsistent offsets (grid " + std::to_string(g.gridPos) + ", blocks " +
                       std::to_string(g.blockPos) + ", end " + std::to_string(g.endPos) + ", file size " + std::to_string(size) + ")");
        } else {
            g.gridPos = int64_t(c.pos());
            g.endPos = int64_t(size);
            if (!g.instanceParent.empty()) {
                // An instance has no tree: its compression flags, metadata and transform.
                ByteCursor ic(data, size);
                ic.seek(c.pos(), "grid position");
                ic.read<uint32_t>("grid compression flags");
                readMetadata(ic, nullptr);
                readTransform(ic);
                g.endPos = int64_t(ic.pos());
            } else if (type != kFloatTreeType && type != kHalfTreeType) {
                // The last grid needs no walk: nothing follows it, and its compression flags,
                // metadata and transform (what describes it) come before its tree. So cloudbake's
                // frames, a density then a vec3s velocity, list both; the vector grid is described
                // only (never decoded: it is not a float grid).
                if (i + 1 != count)
                    c.fail("grid '" + g.info.name + "' is a " + type +
                           " grid in a file without grid offsets; only float and half grids can be read from such files "
                           "(or a last grid of another type)");
                g.blockPos = g.endPos;
            } else {
                g.streamCounts = countTree(data, size, g, /*stream=*/true);  // sets g.blockPos and g.endPos
            }
        }
        // The grid's compression flags and metadata (for its class), bounded by its end.
        ByteCursor gc(data, size_t(g.endPos));
        gc.seek(size_t(g.gridPos), "grid position");
        const uint32_t compression = gc.read<uint32_t>("grid compression flags");
        if (compression & ~kKnownCompressionFlags)
            gc.fail("grid '" + g.info.name + "' has unknown compression flags " + std::to_string(compression));
        readMetadata(gc, &g);
        if (g.info.gridClass.empty()) g.info.gridClass = "unknown";
        g.info.floatValues = type == kFloatTreeType || g.halfTree;
        if (g.halfTree) g.info.half = true;
        // The transform follows: its voxel size is for --list only, so a transform this
        // reader cannot use is not an error here (loading that grid refuses it).
        try {
            bool linear = true;
            const Affine m = readTransform(gc, &linear);
            if (linear) {
                g.info.hasTransform = true;
                g.info.indexToWorld = m;
                g.info.voxelSize = {length(m.row(0)), length(m.row(1)), length(m.row(2))};
                g.info.hasVoxelSize = isFinite(g.info.voxelSize);
            }
        } catch (const FormatError&) {
        }
        g.info.hasBox = g.hasClaimedBBox && g.claimedMin[0] <= g.claimedMax[0] && g.claimedMin[1] <= g.claimedMax[1] &&
                        g.claimedMin[2] <= g.claimedMax[2];
        if (g.info.hasBox)
            for (int a = 0; a < 3; ++a) {
                g.info.boxMin[a] = g.claimedMin[a];
                g.info.boxMax[a] = g.claimedMax[a];
            }
        archive.grids.push_back(g);
        c.seek(size_t(g.endPos), "next grid descriptor");
    }
    return archive;
}

} // namespace cloudbake::vdb
