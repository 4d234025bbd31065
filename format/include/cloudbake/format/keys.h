// cloudbake/format/keys.h — the single table of keys, types, ranges and defaults of the two
// file formats (templates and scenes, format version 1; docs/FORMATS.md).
//
// Every C++ reader of a template or scene goes through this table (format/reader.h): a key's
// default, its range and whether it is required are written here once. docs/FORMATS.md
// documents every key of it, and tests/format/test_formats_doc.py checks that page against
// the table (printed by `cloudbake_format_table`). The JSON Schemas in schema/ describe the
// same keys for editors and for the Blender add-on; tests/format/test_schema_table.py checks
// that they agree with the table.
//
// Pointers are JSON-pointer patterns: "/shading/kappa", with "*" for any array index
// ("/clouds/*/scale").
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace cloudbake::format {

enum class ValueType { Integer, Number, Boolean, String, Enum, Vector, Object, Array };

enum class Presence {
    Required,   // absent: an error
    Defaulted,  // absent: the table's default
    Optional,   // absent: stays absent (the reader decides what that means)
};

struct Range {
    double lo = -std::numeric_limits<double>::infinity();
    double hi = std::numeric_limits<double>::infinity();
    bool loOpen = false, hiOpen = false;  // exclusive bounds
    bool contains(double v) const
    {
        return (loOpen ? v > lo : v >= lo) && (hiOpen ? v < hi : v <= hi);
    }
    // "a number in [0, 1e6]", "a number > 0", ...
    std::string describe(bool integral) const;
};

struct Key {
    std::string pointer;
    ValueType type = ValueType::Number;
    Presence presence = Presence::Defaulted;
    std::vector<double> number;          // default of numbers, integers, booleans (0/1), vectors
    std::string text;                    // default of strings and enums
    std::vector<std::string> choices;    // enum values
    Range range;                         // of the number, of each vector component, or of an array's length
    int components = 0;                  // vectors: 2 or 3
    bool integral = false;               // integers, and vectors of integers
    std::string doc;
    std::string expected;                // what a bad value's message expects, when the range's words are not clear enough

    bool hasDefault() const { return presence == Presence::Defaulted && (!number.empty() || !text.empty()); }
};

using Table = std::vector<Key>;

const Table& templateTable();
const Table& sceneTable();

// The key at `pattern` ("/noise/seed", "/clouds/*/scale"), or nullptr.
const Key* findKey(const Table& table, const std::string& pattern);

// The names of the direct children of `pattern` ("" for the top level), in table order.
std::vector<std::string> childKeys(const Table& table, const std::string& pattern);

// The table as JSON (a list of keys with type, presence, default, range), for the schema test.
std::string tableJson(const Table& table);

// Limits that are part of the formats.
constexpr double kMaxCoordinate = 1e12;   // largest |coordinate| and radius, world units
constexpr int kMaxOctaves = 30;           // largest noise octave count
constexpr int kMaxFieldCount = 1000;      // clouds per field (dart throwing is O(count²))
constexpr int kMaxFields = 1000;          // fields per scene
constexpr int kMaxClouds = 10000;         // placed clouds per scene
constexpr int kMaxEllipsoids = 100000;    // ellipsoids per template
constexpr int kMaxTemplateMeshes = 1000;  // meshes per template
constexpr double kMaxFrameNumber = 1e7;   // largest animation frame number (cloudbake/frames.h's kLastFrameNumber)
constexpr int64_t kMaxFrames = 100000;    // frames one bake writes (a refused limit, exit 4)
constexpr double kMaxShutterFrames = 100;  // longest motion-blur shutter, frames (camera.shutter, --shutter)
constexpr int kMaxReferenceSpp = 1 << 20; // samples per pixel of the reference path tracer (shading.spp, --spp)

} // namespace cloudbake::format
