// cloudbake/json.h — strict JSON with source locations, for templates and scenes.
//
// parse() builds a small DOM where every value and key remembers its line and column,
// refuses what a strict reader should (duplicate keys, trailing commas, a byte-order
// mark, invalid UTF-8, numbers out of double range, nesting past 200 levels), and
// reports "file:line:column: message". json_object.h reads an object's members with
// their locations, so every later error names the file, position, field, what was found
// and what was expected, and refuses unknown keys with a "did you mean".
// Errors are Error(ExitCode::Usage).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace cloudbake::json {

struct Location {
    int line = 0;
    int column = 0;
};

// Where a value came from, for errors raised after parsing (a voxel size too small for the
// cloud, a field that cannot be placed, ...): a file position and JSON pointer, or a flag.
struct SourceRef {
    std::string file;
    Location loc;
    std::string pointer;  // JSON pointer; empty when the value came from a flag
    std::string flag;     // e.g. "--voxel-size" when it came from the command line

    // "file:line:col: /pointer: message" or "--flag: message"; thrown as Error(Usage).
    [[noreturn]] void fail(const std::string& message) const;
};

enum class Kind { Null, Bool, Number, String, Array, Object };

const char* kindName(Kind k);

struct Value {
    Kind kind = Kind::Null;
    Location loc;
    bool boolean = false;
    double number = 0.0;
    bool integral = false;  // written without fraction or exponent
    std::string text;       // string contents, or a number's source text
    std::vector<Value> items;                            // Array
    std::vector<std::pair<std::string, Value>> members;  // Object, in file order
    std::vector<Location> keyLocs;                       // Object: where each key stands

    const Value* find(const std::string& key) const;
    // "a number (12.5)", "a string (\"abc\")", "an object", ... for "found" messages.
    std::string describe() const;
};

// Parse a whole document. `filename` is used in messages only.
Value parse(const std::string& text, const std::string& filename);

// "-": standard input, as a file name (`cloudbake - -o x.vdb`, `cloudrender x.vdb --scene -`).
inline constexpr const char* kStdinPath = "-";
// How messages name standard input; a scene read from it finds its templates relative to
// the working directory.
inline constexpr const char* kStdinName = "<stdin>";

// Read a file (or standard input, for kStdinPath) into memory; a missing or unreadable file
// is Error(ExitCode::Input).
std::string readFile(const std::string& path);

// Escape a key for a JSON pointer (RFC 6901: ~ → ~0, / → ~1).
std::string pointerEscape(const std::string& key);

// Edit distance, for "did you mean".
size_t editDistance(const std::string& a, const std::string& b);
// The closest candidate within distance max(2, len/3), or "".
std::string closest(const std::string& word, const std::vector<std::string>& candidates);

// "file:line:col: /pointer: message" — thrown as Error(ExitCode::Usage).
[[noreturn]] void fail(const std::string& file, const Location& loc, const std::string& pointer,
                       const std::string& message);

} // namespace cloudbake::json
