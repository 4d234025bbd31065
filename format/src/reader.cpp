#include "cloudbake/format/reader.h"

#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>

namespace cloudbake::format {
namespace {

// An object with no members, standing where its parent stands: what an absent section reads as.
std::shared_ptr<const json::Value> emptyObject(const json::Location& at)
{
    auto v = std::make_shared<json::Value>();
    v->kind = json::Kind::Object;
    v->loc = at;
    return v;
}

// A number as the file wrote it ("1e300", not "1.0000000000000001e+300").
std::string asWritten(const json::Value& v)
{
    if (v.kind == json::Kind::Number && !v.text.empty()) return v.text;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g", v.number);
    return buf;
}

} // namespace

Section::Section(const Table& table, const std::string& file, const json::Value& value, std::string pointer,
                 std::string pattern)
    : mTable(&table), mPattern(std::move(pattern)), mReader(file, value, std::move(pointer))
{
    if (value.kind != json::Kind::Object)
        mReader.failHere("found " + value.describe() + ", expected an object");
    for (const std::string& child : childKeys(table, mPattern)) mReader.allow({child.c_str()});
}

const Key& Section::key(const std::string& name, ValueType type) const
{
    const Key* k = findKey(*mTable, mPattern + "/" + name);
    if (!k || (k->type != type && !(type == ValueType::Number && k->type == ValueType::Integer)))
        throw std::logic_error("format table has no key " + mPattern + "/" + name + " of the type asked for");
    return *k;
}

const json::Value* Section::member(const Key& k, const std::string& name)
{
    if (k.presence == Presence::Required) {
        const char* expected = k.type == ValueType::Integer ? "an integer"
                               : k.type == ValueType::Vector ? (k.components == 2 ? "an array of 2 numbers" : "an array of 3 numbers")
                               : k.type == ValueType::String ? "a string"
                               : k.type == ValueType::Array  ? "an array"
                               : k.type == ValueType::Object ? "an object"
                               : k.type == ValueType::Boolean ? "true or false"
                                                             : "a number";
        return &mReader.require(name, expected);
    }
    return mReader.get(name);
}

void Section::checkNumber(const Key& k, const std::string& name, const json::Value& v, const std::string& pointer,
                          double x) const
{
    (void)name;
    if (!std::isfinite(x) || !k.range.contains(x))
        json::fail(file(), v.loc, pointer,
                   "found " + asWritten(v) + ", expected " + (k.expected.empty() ? k.range.describe(k.integral) : k.expected));
}

double Section::number(const std::string& name)
{
    const Key& k = key(name, ValueType::Number);
    const json::Value* v = member(k, name);
    if (!v) return k.number.at(0);
    const double x = k.integral ? double(mReader.integer(name, 0)) : mReader.number(name, 0);
    checkNumber(k, name, *v, mReader.childPointer(name), x);
    return x;
}

int64_t Section::integer(const std::string& name)
{
    const Key& k = key(name, ValueType::Integer);
    const json::Value* v = member(k, name);
    if (!v) return int64_t(k.number.at(0));
    const int64_t x = mReader.integer(name, 0);
    checkNumber(k, name, *v, mReader.childPointer(name), double(x));
    return x;
}

std::optional<double> Section::optionalNumber(const std::string& name)
{
    if (!has(name)) {
        key(name, ValueType::Number);
        mReader.get(name);
        return std::nullopt;
    }
    return number(name);
}

std::optional<int64_t> Section::optionalInteger(const std::string& name)
{
    if (!has(name)) {
        key(name, ValueType::Integer);
        return std::nullopt;
    }
    return integer(name);
}

std::string Section::string(const std::string& name)
{
    const Key& k = key(name, ValueType::String);
    const json::Value* v = member(k, name);
    if (!v) return k.text;
    return mReader.string(name, "");
}

bool Section::boolean(const std::string& name)
{
    const Key& k = key(name, ValueType::Boolean);
    const json::Value* v = member(k, name);
    if (!v) return k.number.at(0) != 0;
    if (v->kind != json::Kind::Bool)
        json::fail(file(), v->loc, mReader.childPointer(name), "found " + v->describe() + ", expected true or false");
    return v->boolean;
}

std::string Section::choice(const std::string& name)
{
    const Key& k = key(name, ValueType::Enum);
    const json::Value* v = member(k, name);
    if (!v) return k.text;
    const std::string s = mReader.string(name, "");
    for (const std::string& c : k.choices)
        if (c == s) return s;
    std::string expected;
    for (size_t i = 0; i < k.choices.size(); ++i)
        expected += (i == 0 ? "" : i + 1 == k.choices.size() ? " or " : ", ") + ("\"" + k.choices[i] + "\"");
    failAt(name, "found \"" + s + "\", expected " + expected);
}

std::vector<double> Section::components(const Key& k, const std::string& name)
{
    const json::Value* v = member(k, name);
    if (!v) return k.number;
    const std::string p = mReader.childPointer(name);
    const size_t n = size_t(k.components);
    if (v->kind != json::Kind::Array || v->items.size() != n)
        json::fail(file(), v->loc, p,
                   "found " + v->describe() + ", expected an array of " + std::to_string(n) +
                       (k.integral ? " integers" : " numbers"));
    std::vector<double> out(n);
    for (size_t i = 0; i < n; ++i) {
        const json::Value& item = v->items[i];
        const std::string ip = p + "/" + std::to_string(i);
        out[i] = json::asNumber(file(), item, ip);
        if (k.integral && std::floor(out[i]) != out[i])
            json::fail(file(), item.loc, ip, "found " + asWritten(item) + ", expected an integer");
        checkNumber(k, name, item, ip, out[i]);
    }
    return out;
}

Vec3 Section::vec3(const std::string& name)
{
    const Key& k = key(name, ValueType::Vector);
    if (k.components != 3) throw std::logic_error("format key " + mPattern + "/" + name + " is not a 3-vector");
    const std::vector<double> c = components(k, name);
    return {c[0], c[1], c[2]};
}

std::array<double, 2> Section::vec2(const std::string& name)
{
    const Key& k = key(name, ValueType::Vector);
    if (k.components != 2) throw std::logic_error("format key " + mPattern + "/" + name + " is not a 2-vector");
    const std::vector<double> c = components(k, name);
    return {c[0], c[1]};
}

std::optional<Vec3> Section::optionalVec3(const std::string& name)
{
    if (!has(name)) {
        key(name, ValueType::Vector);
        return std::nullopt;
    }
    return vec3(name);
}

Section Section::object(const std::string& name)
{
    const Key& k = key(name, ValueType::Object);
    const json::Value* v = member(k, name);
    const std::string p = mReader.childPointer(name);
    if (!v) {
        auto empty = emptyObject(value().loc);
        Section s(*mTable, file(), *empty, p, mPattern + "/" + name);
        s.mOwned = std::move(empty);
        return s;
    }
    return Section(*mTable, file(), *v, p, mPattern + "/" + name);
}

std::vector<Section> Section::items(const std::string& name)
{
    const Key& k = key(name, ValueType::Array);
    std::vector<Section> out;
    if (!member(k, name)) return out;
    const std::vector<json::Value>& list = mReader.requireArray(name);
    if (!k.range.contains(double(list.size()))) {
        if (list.empty()) failAt(name, "found an empty array, expected at least " + std::to_string(int64_t(k.range.lo)) + " item");
        failAt(name, "found " + std::to_string(list.size()) + " items, expected at most " +
                         std::to_string(int64_t(k.range.hi)));
    }
    const std::string itemPattern = mPattern + "/" + name + "/*";
    out.reserve(list.size());
    for (size_t i = 0; i < list.size(); ++i)
        out.emplace_back(*mTable, file(), list[i], mReader.childPointer(name) + "/" + std::to_string(i), itemPattern);
    return out;
}

std::vector<std::pair<std::string, json::SourceRef>> Section::texts(const std::string& name)
{
    const Key& k = key(name, ValueType::Array);
    if (!findKey(*mTable, mPattern + "/" + name + "/*")) throw std::logic_error("format key " + mPattern + "/" + name + " lists no strings");
    std::vector<std::pair<std::string, json::SourceRef>> out;
    if (!member(k, name)) return out;
    const std::vector<json::Value>& list = mReader.requireArray(name);
    if (!k.range.contains(double(list.size()))) {
        if (list.empty()) failAt(name, "found an empty array, expected at least " + std::to_string(int64_t(k.range.lo)) + " item");
        failAt(name, "found " + std::to_string(list.size()) + " items, expected at most " +
                         std::to_string(int64_t(k.range.hi)));
    }
    for (size_t i = 0; i < list.size(); ++i) {
        const json::Value& item = list[i];
        json::SourceRef ref{file(), item.loc, mReader.childPointer(name) + "/" + std::to_string(i), ""};
        if (item.kind != json::Kind::String) ref.fail("found " + item.describe() + ", expected a string");
        if (item.text.empty()) ref.fail("found an empty string, expected a file path");
        out.emplace_back(item.text, ref);
    }
    return out;
}

} // namespace cloudbake::format
