// cloudbake/json_object.h — the members of one parsed JSON object, read with their
// locations: the base of format::Section (format/reader.h), which adds the key table's
// types, defaults and ranges. Every key read, looked at or allowed is known; finish()
// refuses the others with a "did you mean". Errors are Error(ExitCode::Usage):
// "file:line:col: /pointer: found X, expected Y".
#pragma once

#include "cloudbake/json.h"

#include <cstdint>
#include <initializer_list>
#include <set>
#include <string>
#include <vector>

namespace cloudbake::json {

class ObjectReader {
public:
    ObjectReader(const std::string& file, const Value& value, std::string pointer);

    const std::string& file() const { return mFile; }
    const std::string& pointer() const { return mPointer; }
    const Value& value() const { return *mValue; }
    std::string childPointer(const std::string& key) const { return mPointer + "/" + pointerEscape(key); }

    bool has(const std::string& key);
    // The member or nullptr; marks the key as known.
    const Value* get(const std::string& key);
    const Value& require(const std::string& key, const char* expected);

    double number(const std::string& key, double fallback);
    int64_t integer(const std::string& key, int64_t fallback);
    int64_t requireInteger(const std::string& key);
    std::string string(const std::string& key, const std::string& fallback);
    const std::vector<Value>& requireArray(const std::string& key);

    // Where member `key` stands (the object itself when the key is absent).
    SourceRef ref(const std::string& key) const;

    // Mark keys as known without reading them (sections another program reads).
    void allow(std::initializer_list<const char*> keys);

    // Refuse every key that was neither read nor allowed, suggesting the closest known one.
    void finish() const;

    [[noreturn]] void failAt(const std::string& key, const std::string& message) const;
    [[noreturn]] void failHere(const std::string& message) const;

private:
    std::string mFile;
    const Value* mValue;
    std::string mPointer;
    std::set<std::string> mKnown;
};

// A number that is not an object member (an array item).
double asNumber(const std::string& file, const Value& v, const std::string& pointer);

} // namespace cloudbake::json
