// cloudbake/format/reader.h — typed, located reading of one JSON object against the key
// table (format/keys.h): the value or the table's default, the table's range check, and
// unknown keys refused with a "did you mean" among the table's keys.
//
//   Section s(sceneTable(), file, root, "");      // the document
//   Section shading = s.object("shading");         // absent: an empty object, defaults apply
//   double kappa = shading.number("kappa");        // "/shading/kappa" in the table
//   shading.finish();
//
// Array items read under the pattern "*" ("/clouds/*/scale") with their real pointer in
// messages ("/clouds/3/scale"). Errors are Error(Usage): "file:line:col: /pointer: found X,
// expected Y". Asking for a key the table does not have is a programming error (logic_error).
#pragma once

#include "cloudbake/format/keys.h"
#include "cloudbake/json_object.h"
#include "cloudbake/vecmath.h"

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace cloudbake::format {

class Section {
public:
    Section(const Table& table, const std::string& file, const json::Value& value, std::string pointer,
            std::string pattern);

    const std::string& file() const { return mReader.file(); }
    const std::string& pointer() const { return mReader.pointer(); }
    const json::Value& value() const { return mReader.value(); }

    bool has(const std::string& key) const { return mReader.value().find(key) != nullptr; }

    double number(const std::string& key);
    int64_t integer(const std::string& key);
    std::string string(const std::string& key);  // Optional and absent: ""
    std::string choice(const std::string& key);  // an Enum key
    bool boolean(const std::string& key);        // a Boolean key: true or false
    Vec3 vec3(const std::string& key);
    std::array<double, 2> vec2(const std::string& key);
    std::optional<double> optionalNumber(const std::string& key);
    std::optional<int64_t> optionalInteger(const std::string& key);
    std::optional<Vec3> optionalVec3(const std::string& key);

    // A member object (absent and not required: an empty object, so its defaults apply).
    Section object(const std::string& key);
    // The items of an array of objects, its length checked against the table.
    std::vector<Section> items(const std::string& key);
    // The items of an array of non-empty strings (the table's key/* is a String), its length
    // checked against the table; each with where it stands.
    std::vector<std::pair<std::string, json::SourceRef>> texts(const std::string& key);

    json::SourceRef ref(const std::string& key) const { return mReader.ref(key); }
    [[noreturn]] void failAt(const std::string& key, const std::string& message) const { mReader.failAt(key, message); }
    [[noreturn]] void failHere(const std::string& message) const { mReader.failHere(message); }

    // Refuse every key the table does not list here.
    void finish() const { mReader.finish(); }

private:
    const Key& key(const std::string& name, ValueType type) const;
    const json::Value* member(const Key& k, const std::string& name);
    void checkNumber(const Key& k, const std::string& name, const json::Value& v, const std::string& pointer,
                     double x) const;
    std::vector<double> components(const Key& k, const std::string& name);

    const Table* mTable;
    std::string mPattern;
    json::ObjectReader mReader;
    std::shared_ptr<const json::Value> mOwned;  // the empty object of an absent section
};

} // namespace cloudbake::format
