// libFuzzer target: cloudbake::json::parse (common/json.h) on arbitrary bytes.
//
// Properties checked on every input, beyond "does not crash":
//  - the only exception is cloudbake::Error with ExitCode::Usage, and its message starts
//    with "fuzz.json:LINE:COLUMN: " (line, column >= 1), as docs/FORMATS.md says of JSON errors;
//  - a document that parses is re-serialized and parsed again to the same tree
//    (kinds, numbers, strings, key order): the parser neither invents nor loses data;
//  - every number it accepts is finite (NaN/Inf never leave the parser);
//  - ObjectReader over any object either reads fields or refuses with a located Error.
#include "cloudbake/error.h"
#include "cloudbake/json.h"
#include "cloudbake/json_object.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

using cloudbake::json::Kind;
using cloudbake::json::Value;

[[noreturn]] void violated(const char* what, const std::string& detail)
{
    std::fprintf(stderr, "fuzz_json: property violated: %s: %s\n", what, detail.c_str());
    std::abort();
}

void checkLocatedMessage(const cloudbake::Error& e, const char* file)
{
    const std::string m = e.what();
    const std::string prefix = std::string(file) + ":";
    if (m.compare(0, prefix.size(), prefix) != 0) violated("message names the file", m);
    int line = 0, column = 0;
    if (std::sscanf(m.c_str() + prefix.size(), "%d:%d: ", &line, &column) != 2 || line < 1 || column < 1)
        violated("message carries line:column >= 1", m);
}

void escape(const std::string& s, std::string& out)
{
    out += '"';
    for (unsigned char c : s) {
        if (c == '"' || c == '\\') {
            out += '\\';
            out += char(c);
        } else if (c < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            out += buf;
        } else {
            out += char(c);
        }
    }
    out += '"';
}

void serialize(const Value& v, std::string& out)
{
    switch (v.kind) {
    case Kind::Null: out += "null"; break;
    case Kind::Bool: out += v.boolean ? "true" : "false"; break;
    case Kind::Number: {
        if (!std::isfinite(v.number)) violated("numbers are finite", v.text);
        char buf[40];
        std::snprintf(buf, sizeof buf, "%.17g", v.number);
        out += buf;
        break;
    }
    case Kind::String: escape(v.text, out); break;
    case Kind::Array:
        out += '[';
        for (size_t i = 0; i < v.items.size(); ++i) {
            if (i) out += ',';
            serialize(v.items[i], out);
        }
        out += ']';
        break;
    case Kind::Object:
        out += '{';
        for (size_t i = 0; i < v.members.size(); ++i) {
            if (i) out += ',';
            escape(v.members[i].first, out);
            out += ':';
            serialize(v.members[i].second, out);
        }
        out += '}';
        break;
    }
}

bool same(const Value& a, const Value& b)
{
    if (a.kind != b.kind) return false;
    switch (a.kind) {
    case Kind::Null: return true;
    case Kind::Bool: return a.boolean == b.boolean;
    case Kind::Number: return a.number == b.number;
    case Kind::String: return a.text == b.text;
    case Kind::Array:
        if (a.items.size() != b.items.size()) return false;
        for (size_t i = 0; i < a.items.size(); ++i)
            if (!same(a.items[i], b.items[i])) return false;
        return true;
    case Kind::Object:
        if (a.members.size() != b.members.size() || a.keyLocs.size() != a.members.size()) return false;
        for (size_t i = 0; i < a.members.size(); ++i)
            if (a.members[i].first != b.members[i].first || !same(a.members[i].second, b.members[i].second))
                return false;
        return true;
    }
    return false;
}

// Read every member of an object through ObjectReader the way a template reader would.
void readAll(const Value& v, const std::string& pointer, int depth)
{
    if (v.kind != Kind::Object || depth > 8) return;
    try {
        cloudbake::json::ObjectReader r("fuzz.json", v, pointer);
        for (const auto& m : v.members) {
            const std::string& key = m.first;
            switch (m.second.kind) {
            case Kind::Number: {
                const double x = r.number(key, 0.0);
                if (!std::isfinite(x)) violated("ObjectReader numbers are finite", key);
                if (m.second.integral) (void)r.integer(key, 0);
                break;
            }
            case Kind::String: (void)r.string(key, ""); break;
            case Kind::Bool: (void)r.get(key); break;
            case Kind::Array:
                for (size_t i = 0; i < m.second.items.size(); ++i)
                    if (m.second.items[i].kind == Kind::Number)
                        (void)cloudbake::json::asNumber("fuzz.json", m.second.items[i], r.childPointer(key));
                (void)r.requireArray(key);
                break;
            case Kind::Object: readAll(m.second, r.childPointer(key), depth + 1); (void)r.get(key); break;
            case Kind::Null: (void)r.get(key); break;
            }
        }
        r.finish();  // every key was read: must not throw
    } catch (const cloudbake::Error& e) {
        if (e.code() != cloudbake::ExitCode::Usage) violated("ObjectReader errors are usage errors", e.what());
        checkLocatedMessage(e, "fuzz.json");
    }
    // A reader that reads nothing refuses the first key, with a location.
    if (!v.members.empty()) {
        try {
            cloudbake::json::ObjectReader r("fuzz.json", v, pointer);
            r.finish();
            violated("finish() refuses unknown keys", v.members.front().first);
        } catch (const cloudbake::Error& e) {
            checkLocatedMessage(e, "fuzz.json");
        }
    }
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string text(reinterpret_cast<const char*>(data), size);
    Value v;
    try {
        v = cloudbake::json::parse(text, "fuzz.json");
    } catch (const cloudbake::Error& e) {
        if (e.code() != cloudbake::ExitCode::Usage) violated("parse errors are usage errors", e.what());
        checkLocatedMessage(e, "fuzz.json");
        return 0;
    }
    // Round trip: what was accepted serializes to a document that parses to the same tree.
    std::string again;
    serialize(v, again);
    Value w;
    try {
        w = cloudbake::json::parse(again, "again.json");
    } catch (const cloudbake::Error& e) {
        violated("re-serialized document parses", std::string(e.what()) + " in " + again.substr(0, 200));
    }
    if (!same(v, w)) violated("round trip keeps the tree", again.substr(0, 200));
    readAll(v, "", 0);
    return 0;
}
