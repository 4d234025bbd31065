#include "cloudbake/error.h"
#include "cloudbake/json.h"
#include "cloudbake/json_object.h"

#include <gtest/gtest.h>

using namespace cloudbake;

namespace {
std::string errorOf(const std::string& text)
{
    try {
        json::parse(text, "t.json");
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Usage);
        return e.what();
    }
    return "";
}
} // namespace

TEST(Json, ParsesNestedValuesWithLocations)
{
    const auto v = json::parse("{\n  \"a\": [1, 2.5, -3e2],\n  \"b\": {\"c\": \"x\\u00e9\"}\n}", "t.json");
    ASSERT_EQ(v.kind, json::Kind::Object);
    const auto* a = v.find("a");
    ASSERT_NE(a, nullptr);
    EXPECT_EQ(a->loc.line, 2);
    EXPECT_EQ(a->loc.column, 8);
    EXPECT_DOUBLE_EQ(a->items[2].number, -300.0);
    EXPECT_TRUE(a->items[0].integral);
    EXPECT_FALSE(a->items[1].integral);
    EXPECT_EQ(v.find("b")->find("c")->text, "x\xc3\xa9");
}

TEST(Json, RefusesMalformedInputWithPosition)
{
    EXPECT_NE(errorOf("").find("empty"), std::string::npos);
    EXPECT_NE(errorOf("{\"a\": 1,}").find("t.json:1:9: trailing comma"), std::string::npos) << errorOf("{\"a\": 1,}");
    EXPECT_NE(errorOf("{\"a\": 1, \"a\": 2}").find("duplicate key \"a\""), std::string::npos);
    EXPECT_NE(errorOf("\xEF\xBB\xBF{}").find("byte-order mark"), std::string::npos);
    EXPECT_NE(errorOf("{\"a\": \"\xff\"}").find("invalid UTF-8"), std::string::npos);
    EXPECT_NE(errorOf("{\"a\": 1e400}").find("out of range"), std::string::npos);
    EXPECT_NE(errorOf("{\"a\": [1, 2").find("truncated"), std::string::npos);
    EXPECT_NE(errorOf(std::string(500, '[')).find("nesting"), std::string::npos);
}

TEST(Json, ObjectReaderRefusesUnknownKeysWithSuggestion)
{
    const auto v = json::parse("{\"voxel_sise\": 1}", "t.json");
    json::ObjectReader r("t.json", v, "");
    r.number("voxel_size", 1.0);
    try {
        r.finish();
        FAIL() << "unknown key accepted";
    } catch (const Error& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("t.json:1:2: /voxel_sise: unknown field"), std::string::npos) << m;
        EXPECT_NE(m.find("did you mean \"voxel_size\""), std::string::npos) << m;
    }
}

TEST(Json, ObjectReaderNamesFoundAndExpected)
{
    const auto v = json::parse("{\"r\": \"x\", \"n\": 1.5}", "t.json");
    json::ObjectReader r("t.json", v, "");
    try {
        r.number("r", 0.0);
        FAIL();
    } catch (const Error& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("t.json:1:7: /r: found the string \"x\", expected a number"), std::string::npos) << m;
    }
    try {
        r.integer("n", 0);
        FAIL();
    } catch (const Error& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("/n: found the number 1.5, expected an integer"), std::string::npos) << m;
    }
}
