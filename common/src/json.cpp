#include "cloudbake/json.h"

#include "cloudbake/error.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <sstream>

namespace cloudbake::json {

const char* kindName(Kind k)
{
    switch (k) {
    case Kind::Null: return "null";
    case Kind::Bool: return "a boolean";
    case Kind::Number: return "a number";
    case Kind::String: return "a string";
    case Kind::Array: return "an array";
    case Kind::Object: return "an object";
    }
    return "?";
}

const Value* Value::find(const std::string& key) const
{
    for (const auto& m : members)
        if (m.first == key) return &m.second;
    return nullptr;
}

std::string Value::describe() const
{
    switch (kind) {
    case Kind::Null: return "null";
    case Kind::Bool: return boolean ? "true" : "false";
    case Kind::Number: return "the number " + text;
    case Kind::String: {
        std::string s = text.size() > 40 ? text.substr(0, 40) + "..." : text;
        return "the string \"" + s + "\"";
    }
    case Kind::Array: return "an array of " + std::to_string(items.size());
    case Kind::Object: return "an object";
    }
    return "?";
}

void fail(const std::string& file, const Location& loc, const std::string& pointer, const std::string& message)
{
    std::string m = file + ":" + std::to_string(loc.line) + ":" + std::to_string(loc.column) + ": ";
    if (!pointer.empty()) m += pointer + ": ";
    throw Error(ExitCode::Usage, m + message);
}

std::string readFile(const std::string& path)
{
    if (path == kStdinPath) {
        std::ostringstream ss;
        ss << std::cin.rdbuf();
        if (std::cin.bad()) throw Error(ExitCode::Input, "standard input: cannot read");
        return ss.str();
    }
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error(ExitCode::Input, path + ": cannot open: " + std::strerror(errno));
    std::ostringstream ss;
    ss << in.rdbuf();
    if (in.bad()) throw Error(ExitCode::Input, path + ": cannot read");
    return ss.str();
}

std::string pointerEscape(const std::string& key)
{
    std::string out;
    for (char c : key) {
        if (c == '~') out += "~0";
        else if (c == '/') out += "~1";
        else out += c;
    }
    return out;
}

size_t editDistance(const std::string& a, const std::string& b)
{
    std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        cur[0] = i;
        for (size_t j = 1; j <= b.size(); ++j) {
            const size_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
            cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
        }
        std::swap(prev, cur);
    }
    return prev[b.size()];
}

std::string closest(const std::string& word, const std::vector<std::string>& candidates)
{
    std::string best;
    size_t bestD = std::max<size_t>(2, word.size() / 3) + 1;
    for (const auto& c : candidates) {
        const size_t d = editDistance(word, c);
        if (d < bestD) {
            bestD = d;
            best = c;
        }
    }
    return best;
}

namespace {

constexpr int kMaxDepth = 200;

class Parser {
public:
    Parser(const std::string& text, const std::string& file) : s(text), file(file) {}

    Value document()
    {
        if (s.size() >= 3 && uint8_t(s[0]) == 0xEF && uint8_t(s[1]) == 0xBB && uint8_t(s[2]) == 0xBF)
            error("the file starts with a UTF-8 byte-order mark; save it as UTF-8 without BOM");
        if (s.size() >= 2 && ((uint8_t(s[0]) == 0xFF && uint8_t(s[1]) == 0xFE) || (uint8_t(s[0]) == 0xFE && uint8_t(s[1]) == 0xFF)))
            error("the file is UTF-16; save it as UTF-8");
        skipWs();
        if (pos >= s.size()) error("the file is empty, expected a JSON object");
        Value v = value(0);
        skipWs();
        if (pos < s.size()) error("unexpected " + here() + " after the end of the document");
        return v;
    }

private:
    const std::string& s;
    const std::string& file;
    size_t pos = 0;
    int line = 1;
    size_t lineStart = 0;
    // JSON pointer of the value being parsed, so syntax errors inside a field name it too.
    std::vector<std::string> path;

    Location loc() const { return {line, int(pos - lineStart) + 1}; }

    std::string pointer() const
    {
        std::string p;
        for (const auto& seg : path) p += "/" + pointerEscape(seg);
        return p;
    }

    [[noreturn]] void error(const std::string& msg) const { fail(file, loc(), pointer(), msg); }

    std::string here() const
    {
        if (pos >= s.size()) return "end of file";
        const unsigned char c = uint8_t(s[pos]);
        if (c >= 0x20 && c < 0x7f) return std::string("'") + char(c) + "'";
        char buf[16];
        std::snprintf(buf, sizeof buf, "byte 0x%02X", c);
        return buf;
    }

    void skipWs()
    {
        while (pos < s.size()) {
            const char c = s[pos];
            if (c == '\n') {
                ++pos;
                ++line;
                lineStart = pos;
            } else if (c == ' ' || c == '\t' || c == '\r') {
                ++pos;
            } else {
                break;
            }
        }
    }

    Value value(int depth)
    {
        if (depth > kMaxDepth) error("nesting deeper than " + std::to_string(kMaxDepth) + " levels");
        skipWs();
        if (pos >= s.size()) error("unexpected end of file (truncated?), expected a value");
        const char c = s[pos];
        if (c == '{') return object(depth);
        if (c == '[') return array(depth);
        if (c == '"') {
            Value v;
            v.kind = Kind::String;
            v.loc = loc();
            v.text = string();
            return v;
        }
        if (c == '-' || (c >= '0' && c <= '9')) return number();
        if (literal("true")) return make(Kind::Bool, true);
        if (literal("false")) return make(Kind::Bool, false);
        if (literal("null")) return make(Kind::Null, false);
        if (c == 'N' || c == 'I' || c == 'n' || c == 'i')
            error("unexpected " + here() + ": NaN and Infinity are not JSON numbers, expected a finite number");
        error("unexpected " + here() + ", expected a value (object, array, string, number, true, false or null)");
    }

    Value make(Kind k, bool b)
    {
        Value v;
        v.kind = k;
        v.boolean = b;
        v.loc = lastLoc;
        return v;
    }
    Location lastLoc;

    bool literal(const char* word)
    {
        const size_t n = std::strlen(word);
        if (s.compare(pos, n, word) == 0) {
            lastLoc = loc();
            pos += n;
            return true;
        }
        return false;
    }

    Value object(int depth)
    {
        Value v;
        v.kind = Kind::Object;
        v.loc = loc();
        ++pos;  // {
        skipWs();
        if (pos < s.size() && s[pos] == '}') {
            ++pos;
            return v;
        }
        while (true) {
            skipWs();
            if (pos >= s.size()) error("unexpected end of file (truncated?), expected '\"' to start a key");
            if (s[pos] == '}') error("trailing comma before '}'; remove the last ','");
            if (s[pos] != '"') error("unexpected " + here() + ", expected '\"' to start a key");
            const Location keyLoc = loc();
            std::string key = string();
            for (size_t i = 0; i < v.members.size(); ++i) {
                if (v.members[i].first == key)
                    fail(file, keyLoc, pointer() + "/" + pointerEscape(key), "duplicate key \"" + key + "\" (first at line " +
                                               std::to_string(v.keyLocs[i].line) + ", column " +
                                               std::to_string(v.keyLocs[i].column) + ")");
            }
            skipWs();
            if (pos >= s.size()) error("unexpected end of file (truncated?), expected ':'");
            if (s[pos] != ':') error("unexpected " + here() + ", expected ':' after the key \"" + key + "\"");
            ++pos;
            path.push_back(key);
            Value member = value(depth + 1);
            path.pop_back();
            v.members.emplace_back(std::move(key), std::move(member));
            v.keyLocs.push_back(keyLoc);
            skipWs();
            if (pos >= s.size()) error("unexpected end of file (truncated?), expected ',' or '}'");
            if (s[pos] == ',') {
                ++pos;
                continue;
            }
            if (s[pos] == '}') {
                ++pos;
                return v;
            }
            error("unexpected " + here() + ", expected ',' or '}'");
        }
    }

    Value array(int depth)
    {
        Value v;
        v.kind = Kind::Array;
        v.loc = loc();
        ++pos;  // [
        skipWs();
        if (pos < s.size() && s[pos] == ']') {
            ++pos;
            return v;
        }
        while (true) {
            skipWs();
            if (pos < s.size() && s[pos] == ']') error("trailing comma before ']'; remove the last ','");
            path.push_back(std::to_string(v.items.size()));
            v.items.push_back(value(depth + 1));
            path.pop_back();
            skipWs();
            if (pos >= s.size()) error("unexpected end of file (truncated?), expected ',' or ']'");
            if (s[pos] == ',') {
                ++pos;
                continue;
            }
            if (s[pos] == ']') {
                ++pos;
                return v;
            }
            error("unexpected " + here() + ", expected ',' or ']'");
        }
    }

    static void appendUtf8(std::string& out, uint32_t cp)
    {
        if (cp < 0x80) out += char(cp);
        else if (cp < 0x800) {
            out += char(0xC0 | (cp >> 6));
            out += char(0x80 | (cp & 0x3F));
        } else if (cp < 0x10000) {
            out += char(0xE0 | (cp >> 12));
            out += char(0x80 | ((cp >> 6) & 0x3F));
            out += char(0x80 | (cp & 0x3F));
        } else {
            out += char(0xF0 | (cp >> 18));
            out += char(0x80 | ((cp >> 12) & 0x3F));
            out += char(0x80 | ((cp >> 6) & 0x3F));
            out += char(0x80 | (cp & 0x3F));
        }
    }

    uint32_t hex4()
    {
        if (pos + 4 > s.size()) error("truncated \\u escape, expected four hex digits");
        uint32_t v = 0;
        for (int i = 0; i < 4; ++i) {
            const char c = s[pos++];
            v <<= 4;
            if (c >= '0' && c <= '9') v |= uint32_t(c - '0');
            else if (c >= 'a' && c <= 'f') v |= uint32_t(c - 'a' + 10);
            else if (c >= 'A' && c <= 'F') v |= uint32_t(c - 'A' + 10);
            else {
                --pos;
                error("unexpected " + here() + " in a \\u escape, expected a hex digit");
            }
        }
        return v;
    }

    std::string string()
    {
        ++pos;  // "
        std::string out;
        while (true) {
            if (pos >= s.size()) error("unexpected end of file inside a string (missing '\"'?)");
            const unsigned char c = uint8_t(s[pos]);
            if (c == '"') {
                ++pos;
                return out;
            }
            if (c == '\n') error("unexpected end of line inside a string (missing '\"'?)");
            if (c < 0x20) error("unexpected control character " + here() + " inside a string; escape it");
            if (c == '\\') {
                ++pos;
                if (pos >= s.size()) error("unexpected end of file in an escape sequence");
                const char e = s[pos++];
                switch (e) {
                case '"': out += '"'; break;
                case '\\': out += '\\'; break;
                case '/': out += '/'; break;
                case 'b': out += '\b'; break;
                case 'f': out += '\f'; break;
                case 'n': out += '\n'; break;
                case 'r': out += '\r'; break;
                case 't': out += '\t'; break;
                case 'u': {
                    uint32_t cp = hex4();
                    if (cp >= 0xD800 && cp <= 0xDBFF) {
                        if (pos + 6 <= s.size() && s[pos] == '\\' && s[pos + 1] == 'u') {
                            pos += 2;
                            const uint32_t lo = hex4();
                            if (lo < 0xDC00 || lo > 0xDFFF) error("invalid UTF-16 surrogate pair in a \\u escape");
                            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
                        } else {
                            error("lone UTF-16 surrogate in a \\u escape");
                        }
                    } else if (cp >= 0xDC00 && cp <= 0xDFFF) {
                        error("lone UTF-16 surrogate in a \\u escape");
                    }
                    appendUtf8(out, cp);
                    break;
                }
                default:
                    --pos;
                    error("invalid escape " + here() + ", expected one of \\\" \\\\ \\/ \\b \\f \\n \\r \\t \\u");
                }
                continue;
            }
            if (c < 0x80) {
                out += char(c);
                ++pos;
                continue;
            }
            // Validate one UTF-8 sequence (no overlongs, no surrogates, <= U+10FFFF).
            int len = 0;
            uint32_t cp = 0;
            if (c >= 0xC2 && c <= 0xDF) { len = 2; cp = c & 0x1F; }
            else if (c >= 0xE0 && c <= 0xEF) { len = 3; cp = c & 0x0F; }
            else if (c >= 0xF0 && c <= 0xF4) { len = 4; cp = c & 0x07; }
            else error("invalid UTF-8 " + here() + " inside a string; the file must be UTF-8");
            if (pos + size_t(len) > s.size()) error("truncated UTF-8 sequence inside a string");
            for (int i = 1; i < len; ++i) {
                const unsigned char cc = uint8_t(s[pos + size_t(i)]);
                if ((cc & 0xC0) != 0x80) {
                    pos += size_t(i);
                    error("invalid UTF-8 " + here() + " inside a string; the file must be UTF-8");
                }
                cp = (cp << 6) | (cc & 0x3F);
            }
            if ((len == 3 && cp < 0x800) || (len == 4 && (cp < 0x10000 || cp > 0x10FFFF)) ||
                (cp >= 0xD800 && cp <= 0xDFFF))
                error("invalid UTF-8 " + here() + " inside a string; the file must be UTF-8");
            out.append(s, pos, size_t(len));
            pos += size_t(len);
        }
    }

    Value number()
    {
        Value v;
        v.kind = Kind::Number;
        v.loc = loc();
        const size_t start = pos;
        bool integral = true;
        if (s[pos] == '-') ++pos;
        if (pos >= s.size() || !(s[pos] >= '0' && s[pos] <= '9')) error("unexpected " + here() + ", expected a digit");
        if (s[pos] == '0') {
            ++pos;
            if (pos < s.size() && s[pos] >= '0' && s[pos] <= '9') error("a number may not have a leading zero");
        } else {
            while (pos < s.size() && s[pos] >= '0' && s[pos] <= '9') ++pos;
        }
        if (pos < s.size() && s[pos] == '.') {
            integral = false;
            ++pos;
            if (pos >= s.size() || !(s[pos] >= '0' && s[pos] <= '9')) error("unexpected " + here() + ", expected a digit after '.'");
            while (pos < s.size() && s[pos] >= '0' && s[pos] <= '9') ++pos;
        }
        if (pos < s.size() && (s[pos] == 'e' || s[pos] == 'E')) {
            integral = false;
            ++pos;
            if (pos < s.size() && (s[pos] == '+' || s[pos] == '-')) ++pos;
            if (pos >= s.size() || !(s[pos] >= '0' && s[pos] <= '9')) error("unexpected " + here() + ", expected a digit in the exponent");
            while (pos < s.size() && s[pos] >= '0' && s[pos] <= '9') ++pos;
        }
        v.text = s.substr(start, pos - start);
        v.integral = integral;
        errno = 0;
        v.number = std::strtod(v.text.c_str(), nullptr);
        if (!std::isfinite(v.number))
            fail(file, v.loc, pointer(), "the number " + v.text + " is out of range, expected a finite number");
        return v;
    }
};

} // namespace

Value parse(const std::string& text, const std::string& filename)
{
    Parser p(text, filename);
    return p.document();
}

void SourceRef::fail(const std::string& message) const
{
    if (!flag.empty()) throw Error(ExitCode::Usage, flag + ": " + message);
    json::fail(file, loc, pointer.empty() ? "/" : pointer, message);
}

} // namespace cloudbake::json
