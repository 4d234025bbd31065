#include "cloudbake/json_object.h"

#include "cloudbake/error.h"

#include <cmath>

namespace cloudbake::json {

ObjectReader::ObjectReader(const std::string& file, const Value& value, std::string pointer)
    : mFile(file), mValue(&value), mPointer(std::move(pointer))
{
    if (value.kind != Kind::Object)
        fail(mFile, value.loc, mPointer.empty() ? "/" : mPointer, "found " + value.describe() + ", expected an object");
}

bool ObjectReader::has(const std::string& key)
{
    mKnown.insert(key);
    return mValue->find(key) != nullptr;
}

const Value* ObjectReader::get(const std::string& key)
{
    mKnown.insert(key);
    return mValue->find(key);
}

void ObjectReader::failHere(const std::string& message) const
{
    fail(mFile, mValue->loc, mPointer.empty() ? "/" : mPointer, message);
}

void ObjectReader::failAt(const std::string& key, const std::string& message) const
{
    const Value* v = mValue->find(key);
    fail(mFile, v ? v->loc : mValue->loc, childPointer(key), message);
}

const Value& ObjectReader::require(const std::string& key, const char* expected)
{
    const Value* v = get(key);
    if (!v) {
        // A missing required field is most often a typo of it: point at the typo instead.
        for (size_t i = 0; i < mValue->members.size(); ++i) {
            const std::string& other = mValue->members[i].first;
            if (!mKnown.count(other) && !closest(other, {key}).empty())
                fail(mFile, mValue->keyLocs[i], childPointer(other),
                     "unknown field \"" + other + "\"; did you mean \"" + key + "\"? (a required field, expected " +
                         expected + ")");
        }
        failHere(std::string("missing required field \"") + key + "\", expected " + expected);
    }
    return *v;
}

double asNumber(const std::string& file, const Value& v, const std::string& pointer)
{
    if (v.kind != Kind::Number) fail(file, v.loc, pointer, "found " + v.describe() + ", expected a number");
    return v.number;
}

static int64_t asInteger(const std::string& file, const Value& v, const std::string& pointer)
{
    if (v.kind != Kind::Number || std::floor(v.number) != v.number || std::fabs(v.number) > 9.0e15)
        fail(file, v.loc, pointer, "found " + v.describe() + ", expected an integer");
    return int64_t(v.number);
}

double ObjectReader::number(const std::string& key, double fallback)
{
    const Value* v = get(key);
    return v ? asNumber(mFile, *v, childPointer(key)) : fallback;
}

int64_t ObjectReader::integer(const std::string& key, int64_t fallback)
{
    const Value* v = get(key);
    return v ? asInteger(mFile, *v, childPointer(key)) : fallback;
}

int64_t ObjectReader::requireInteger(const std::string& key)
{
    return asInteger(mFile, require(key, "an integer"), childPointer(key));
}

std::string ObjectReader::string(const std::string& key, const std::string& fallback)
{
    const Value* v = get(key);
    if (!v) return fallback;
    if (v->kind != Kind::String) fail(mFile, v->loc, childPointer(key), "found " + v->describe() + ", expected a string");
    return v->text;
}

const std::vector<Value>& ObjectReader::requireArray(const std::string& key)
{
    const Value& v = require(key, "an array");
    if (v.kind != Kind::Array) fail(mFile, v.loc, childPointer(key), "found " + v.describe() + ", expected an array");
    return v.items;
}

SourceRef ObjectReader::ref(const std::string& key) const
{
    SourceRef r;
    r.file = mFile;
    const Value* v = mValue->find(key);
    r.loc = v ? v->loc : mValue->loc;
    r.pointer = childPointer(key);
    return r;
}

void ObjectReader::allow(std::initializer_list<const char*> keys)
{
    for (const char* k : keys) mKnown.insert(k);
}

void ObjectReader::finish() const
{
    const std::vector<std::string> known(mKnown.begin(), mKnown.end());
    for (size_t i = 0; i < mValue->members.size(); ++i) {
        const std::string& key = mValue->members[i].first;
        if (mKnown.count(key)) continue;
        std::string msg = "unknown field \"" + key + "\"";
        const std::string near = closest(key, known);
        if (!near.empty()) msg += "; did you mean \"" + near + "\"?";
        else {
            msg += "; expected one of:";
            for (const auto& k : known) msg += " " + k;
        }
        fail(mFile, mValue->keyLocs[i], childPointer(key), msg);
    }
}

} // namespace cloudbake::json
