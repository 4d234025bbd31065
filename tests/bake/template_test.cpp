// Template and scene parsing (docs/FORMATS.md): typed values and located errors.
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/instance.h"
#include "cloudbake/error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdlib.h>
#include <unistd.h>

using namespace cloudbake;
using namespace cloudbake::bake;
using cloudbake::Error;
using cloudbake::ExitCode;

namespace {

const char* kSpecExample = R"({
  "cloudbake": 1,
  "name": "cumulus humilis",
  "voxel_size": 10.0,
  "density_scale": 1.0,
  "noise": { "seed": 0, "space": "ellipsoid", "scale": 1.0, "octaves": 0 },
  "threshold": { "boundary": 0.6, "falloff": 2.0 },
  "ellipsoids": [
    { "center": [0, 1200, 0], "radii": [700, 350, 500] },
    { "center": [350, 1400, 100], "radii": [400, 300, 350] }
  ],
  "variation": { "seed": 1, "position": 0.5, "radius": 0.1 }
})";

// Parse and return the error (code and message); fails the test when parsing succeeds.
std::pair<ExitCode, std::string> errorOf(const std::string& text, const std::string& file = "t.json")
{
    try {
        parseInput(text, file);
    } catch (const Error& e) {
        return {e.code(), e.what()};
    }
    ADD_FAILURE() << "expected an error for: " << text;
    return {ExitCode::Ok, ""};
}

std::string replace(std::string s, const std::string& from, const std::string& to)
{
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return s;
}

struct TempDir {
    std::string path;
    TempDir()
    {
        char buf[] = "/tmp/cloudbake-test-XXXXXX";
        path = ::mkdtemp(buf);
    }
    ~TempDir() { std::system(("rm -rf '" + path + "'").c_str()); }
    std::string write(const std::string& name, const std::string& text) const
    {
        const std::string p = path + "/" + name;
        std::ofstream(p) << text;
        return p;
    }
};

} // namespace

TEST(Template, ParsesTheSpecExample)
{
    const BakeInput in = parseInput(kSpecExample, "humilis.json");
    ASSERT_EQ(in.kind, InputKind::Template);
    const Template& t = in.tmpl;
    EXPECT_EQ(t.name, "cumulus humilis");
    EXPECT_EQ(t.voxel_size, 10.0);
    EXPECT_EQ(t.threshold.boundary, 0.6);
    EXPECT_EQ(t.threshold.falloff, 2.0);
    ASSERT_EQ(t.ellipsoids.size(), 2u);
    EXPECT_EQ(t.ellipsoids[1].center[1], 1400.0);
    EXPECT_EQ(t.ellipsoids[1].radii[2], 350.0);
    EXPECT_TRUE(t.variation.present);
    EXPECT_EQ(t.variation.seed, 1);
    EXPECT_EQ(t.voxelSizeRef.pointer, "/voxel_size");
    EXPECT_EQ(t.voxelSizeRef.loc.line, 4);
}

TEST(Template, ErrorsNameFileLineColumnPointerFoundAndExpected)
{
    struct Case {
        const char* what;
        std::string text;
        std::string expect;  // substring of the message
    };
    const std::string s = kSpecExample;
    const Case cases[] = {
        {"unknown key", replace(s, "\"density_scale\"", "\"density_scal\""), "t.json:5:3: /density_scal: unknown field \"density_scal\"; did you mean \"density_scale\"?"},
        {"wrong type", replace(s, "\"voxel_size\": 10.0", "\"voxel_size\": \"10\""), "t.json:4:17: /voxel_size: found the string \"10\", expected a number"},
        {"missing field", replace(s, "\"voxel_size\": 10.0,", ""), "missing required field \"voxel_size\""},
        {"version", replace(s, "\"cloudbake\": 1", "\"cloudbake\": 2"), "/cloudbake: found format version 2, expected 1"},
        {"zero voxel", replace(s, "10.0", "0"), "/voxel_size: found 0, expected a finite number > 0"},
        {"negative voxel", replace(s, "10.0", "-3"), "/voxel_size: found -3"},
        {"empty ellipsoids", s.substr(0, s.find("\"ellipsoids\"")) + "\"ellipsoids\": [] }", "/ellipsoids: found an empty array"},
        {"zero radius", replace(s, "[400, 300, 350]", "[400, 0, 350]"), "t.json:10:50: /ellipsoids/1/radii/1: found 0, expected a radius > 0"},
        {"short vector", replace(s, "[0, 1200, 0]", "[0, 1200]"), "/ellipsoids/0/center: found an array"},
        {"octaves", replace(s, "\"octaves\": 0", "\"octaves\": 31"), "/noise/octaves: found 31, expected 0"},
        {"space", replace(s, "\"ellipsoid\"", "\"cube\""), "/noise/space: found \"cube\", expected \"ellipsoid\" or \"world\""},
        {"scale in world space", replace(s, "\"ellipsoid\"", "\"world\""),
         "/noise/scale: found \"scale\" in world space, where it means nothing (world-space noise is q = p / feature_size); did you mean \"feature_size\"?"},
        {"feature_size in ellipsoid space", replace(s, "\"scale\": 1.0", "\"feature_size\": 300"),
         "/noise/feature_size: found \"feature_size\" in ellipsoid space, where it means nothing"},
        {"connected", replace(s, "\"radius\": 0.1", "\"radius\": 0.1, \"connected\": 1"), "/variation/connected: found the number 1"},
        {"density scale", replace(s, "\"density_scale\": 1.0", "\"density_scale\": 1e31"), "t.json:5:20: /density_scale: found 1e31, expected a number in [1e-30, 1e30]"},
        {"huge center", replace(s, "[0, 1200, 0]", "[0, 1e300, 0]"), "/ellipsoids/0/center/1: found 1e300, expected a length within ±1e12"},
        {"variation radius", replace(s, "\"radius\": 0.1", "\"radius\": 1.5"), "/variation/radius: found 1.5"},
        {"nested unknown", replace(s, "\"falloff\"", "\"fallof\""), "/threshold/fallof: unknown field \"fallof\"; did you mean \"falloff\"?"},
        {"duplicate key", replace(s, "\"name\": \"cumulus humilis\",", "\"name\": \"a\", \"name\": \"b\","), "t.json:3"},
        {"trailing comma", replace(s, "\"radius\": 0.1 }", "\"radius\": 0.1, }"), "t.json:12:61: /variation: trailing comma"},
        {"not an object", "[1, 2]", "t.json:1:1: /: found an array of 2, expected an object"},
        {"empty file", "", "t.json:1:1"},
    };
    for (const Case& c : cases) {
        const auto [code, msg] = errorOf(c.text);
        EXPECT_EQ(code, ExitCode::Usage) << c.what;
        EXPECT_NE(msg.find(c.expect), std::string::npos) << c.what << ": " << msg;
    }
}

TEST(Template, TinyVoxelSizeIsATemplateErrorHugeEstimateALimit)
{
    const std::string s = kSpecExample;
    auto boundsError = [&](const std::string& text, uint64_t maxVoxels) -> std::pair<ExitCode, std::string> {
        const BakeInput in = parseInput(text, "t.json");
        SourceRef ref;
        const double vs = resolveVoxelSize(in, std::nullopt, &ref);
        const DensityField f = buildDensityField(instantiate(in, {}), vs);
        try {
            checkBakeLimits(estimateBake(f, vs), vs, maxVoxels, ref);
        } catch (const Error& e) {
            return {e.code(), e.what()};
        }
        return {ExitCode::Ok, ""};
    };
    auto [code, msg] = boundsError(replace(s, "10.0", "1e-300"), 1u << 30);
    EXPECT_EQ(code, ExitCode::Usage);
    EXPECT_NE(msg.find("t.json:4:17: /voxel_size: found voxel size 1e-300, too small for the cloud"), std::string::npos) << msg;

    std::tie(code, msg) = boundsError(replace(s, "10.0", "0.01"), 1u << 30);
    EXPECT_EQ(code, ExitCode::Limit);
    EXPECT_NE(msg.find("an estimated 6.53e+14 active voxels"), std::string::npos) << msg;

    std::tie(code, msg) = boundsError(s, 1000);
    EXPECT_EQ(code, ExitCode::Limit);
    EXPECT_NE(msg.find("exceeds --max-voxels 1000"), std::string::npos) << msg;

    std::tie(code, msg) = boundsError(s, 1u << 30);
    EXPECT_EQ(code, ExitCode::Ok) << msg;
}

TEST(Scene, PlacesCloudsAndFieldsRelativeToTheSceneFile)
{
    TempDir dir;
    dir.write("cloud.json", kSpecExample);
    const std::string scenePath = dir.write("scene.json", R"({
  "cloudbake": 1, "name": "two and a field",
  "clouds": [
    { "template": "cloud.json", "translate": [5000, 0, 0], "scale": 2.0, "rotate_y": 90, "seed": 3 },
    { "template": "cloud.json" }
  ],
  "fields": [
    { "template": "cloud.json", "count": 6, "area": { "min": [-8000, -8000], "max": [8000, 8000] },
      "altitude": 100, "min_spacing": 3000, "scale": [0.8, 1.2], "seed": 7 }
  ],
  "camera": { "position": [0, 0, 1] }, "sun": {}, "background": {}, "shading": { "kappa": 0.01 }
})");
    const BakeInput in = loadInput(scenePath);
    ASSERT_EQ(in.kind, InputKind::Scene);
    EXPECT_EQ(in.templates.size(), 1u);  // loaded once
    EXPECT_EQ(in.files.size(), 2u);
    const auto inst = instantiate(in, {});
    ASSERT_EQ(inst.size(), 8u);
    EXPECT_EQ(inst[0].translate[0], 5000.0);
    EXPECT_EQ(inst[0].scale, 2.0);
    EXPECT_NE(inst[0].noiseSeed, inst[1].noiseSeed);
    // Field clouds: inside the area, at the altitude, min_spacing apart, scale in range.
    for (size_t i = 2; i < inst.size(); ++i) {
        EXPECT_LE(std::fabs(inst[i].translate[0]), 8000.0);
        EXPECT_LE(std::fabs(inst[i].translate[2]), 8000.0);
        EXPECT_EQ(inst[i].translate[1], 100.0);
        EXPECT_GE(inst[i].scale, 0.8);
        EXPECT_LE(inst[i].scale, 1.2);
        for (size_t j = 2; j < i; ++j)
            EXPECT_GE(std::hypot(inst[i].translate[0] - inst[j].translate[0], inst[i].translate[2] - inst[j].translate[2]),
                      3000.0);
    }
    // Same seed repeats; --seed moves the field.
    const auto again = instantiate(in, {});
    const auto other = instantiate(in, InstanceOptions{5});
    EXPECT_EQ(again[4].translate, inst[4].translate);
    EXPECT_NE(other[4].translate, inst[4].translate);
    // Voxel size: the template's when the scene has none.
    EXPECT_EQ(resolveVoxelSize(in, std::nullopt, nullptr), 10.0);
    EXPECT_EQ(resolveVoxelSize(in, 4.0, nullptr), 4.0);
}

TEST(Scene, ErrorsPointIntoTheSceneOrTheTemplate)
{
    TempDir dir;
    dir.write("cloud.json", kSpecExample);
    dir.write("bad.json", replace(kSpecExample, "\"radii\": [700", "\"radi\": [700"));
    auto sceneError = [&](const std::string& body) {
        const std::string p = dir.write("scene.json", body);
        try {
            loadInput(p);
        } catch (const Error& e) {
            return std::make_pair(e.code(), std::string(e.what()));
        }
        return std::make_pair(ExitCode::Ok, std::string());
    };
    auto [code, msg] = sceneError(R"({"cloudbake": 1, "clouds": [{"template": "missing.json"}]})");
    EXPECT_EQ(code, ExitCode::Input);
    EXPECT_NE(msg.find("scene.json:1:42: /clouds/0/template: cannot read template"), std::string::npos) << msg;

    std::tie(code, msg) = sceneError(R"({"cloudbake": 1, "clouds": [{"template": "bad.json"}]})");
    EXPECT_EQ(code, ExitCode::Usage);
    EXPECT_NE(msg.find("bad.json:9:31: /ellipsoids/0/radi: unknown field"), std::string::npos) << msg;

    std::tie(code, msg) = sceneError(R"({"cloudbake": 1, "clouds": [{"template": "cloud.json", "scael": 2}]})");
    EXPECT_EQ(code, ExitCode::Usage);
    EXPECT_NE(msg.find("/clouds/0/scael: unknown field \"scael\"; did you mean \"scale\"?"), std::string::npos) << msg;

    std::tie(code, msg) = sceneError(R"({"cloudbake": 1, "clouds": []})");
    EXPECT_EQ(code, ExitCode::Usage);
    EXPECT_NE(msg.find("scene without clouds"), std::string::npos) << msg;

    std::tie(code, msg) = sceneError(R"({"cloudbake": 1, "clouds": [{"template": "/dev/zero"}]})");
    EXPECT_EQ(code, ExitCode::Input);
    EXPECT_NE(msg.find("not a regular file"), std::string::npos) << msg;

    std::tie(code, msg) = sceneError(R"({"cloudbake": 1, "clouds": [{"template": "scene.json"}]})");
    EXPECT_EQ(code, ExitCode::Usage);
    EXPECT_NE(msg.find("is not a template"), std::string::npos) << msg;

    // A field that cannot fit: reported at its count.
    const std::string p = dir.write("crowded.json", R"({"cloudbake": 1, "fields": [{"template": "cloud.json", "count": 50,
      "area": {"min": [0, 0], "max": [100, 100]}, "min_spacing": 1000}]})");
    const BakeInput in = loadInput(p);
    try {
        instantiate(in, {});
        ADD_FAILURE() << "expected a placement error";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Usage);
        EXPECT_NE(std::string(e.what()).find("crowded.json:1:65: /fields/0/count: placed only 1 of 50"), std::string::npos)
            << e.what();
    }
}

TEST(Template, NeverCrashesOnMutatedInput)
{
    // A cheap in-process fuzz: byte mutations of a valid template either parse or throw Error.
    std::string s = kSpecExample;
    uint64_t state = 12345;
    int parsed = 0, refused = 0;
    for (int i = 0; i < 3000; ++i) {
        std::string m = s;
        for (int k = 0; k < 3; ++k) {
            state = state * 6364136223846793005ULL + 1442695040888963407ULL;
            const size_t at = size_t(state >> 33) % m.size();
            m[at] = char(state >> 20);
        }
        try {
            parseInput(m, "m.json");
            ++parsed;
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Usage);
            // A refusal says where: the file name and a line:column.
            EXPECT_EQ(std::string(e.what()).rfind("m.json:", 0), 0u) << e.what();
            ++refused;
        }
    }
    // Three random bytes almost always break the syntax, a key or a value: most mutations
    // are refused (a parser that accepted everything would pass the loop above), while
    // the unmutated text parses (so the refusals are the mutations' doing).
    EXPECT_GT(refused, 1500) << parsed << " mutations parsed";
    EXPECT_NO_THROW(parseInput(s, "m.json"));
}
