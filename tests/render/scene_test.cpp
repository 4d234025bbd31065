// Unit tests of the render part of a scene file (render/src/scene.cpp).
#include "cloudbake/render/scene.h"

#include "cloudbake/error.h"

#include <gtest/gtest.h>

#include <string>

using namespace cloudbake;
using namespace cloudbake::render;

TEST(Scene, ReadsRenderKeysAndIgnoresTheBakers)
{
    const RenderScene s = parseScene(R"({"cloudbake": 1, "name": "x", "voxel_size": 10, "clouds": [], "fields": [],
        "camera": {"position": [0, 800, 9000], "look_at": [0, 1200, 0], "fov": 40, "resolution": [320, 200]},
        "background": {"color": [0.1, 0.2, 0.3]},
        "shading": {"kappa": 0.02, "k_c": {"p1": 0.7}, "a_e": 2}})", "s.json");
    EXPECT_EQ(s.camera.width, 320);
    EXPECT_NEAR(s.camera.fovDeg, 40, 0);
    EXPECT_FALSE(s.background.gradient);
    EXPECT_NEAR(s.shading.kappa, 0.02, 0);
    EXPECT_NEAR(s.shading.k_c.p1, 0.7, 0);
    EXPECT_NEAR(s.shading.k_c.r0, defaultShading().k_c.r0, 0);  // unset fields keep defaults
    EXPECT_NEAR(s.shading.a_e, 2, 0);
}

TEST(Scene, UnknownKeysAndBadValuesAreUsageErrors)
{
    auto message = [](const std::string& text) {
        try {
            parseScene(text, "s.json");
        } catch (const Error& e) {
            EXPECT_EQ(e.code(), ExitCode::Usage);
            return std::string(e.what());
        }
        return std::string("no error");
    };
    EXPECT_NE(message(R"({"cloudbake": 1, "shading": {"kapa": 0.1}})").find("kappa"), std::string::npos);
    EXPECT_NE(message(R"({"cloudbake": 1, "shading": {"kappa": -1}})").find("/shading/kappa"), std::string::npos);
    EXPECT_NE(message(R"({"cloudbake": 2})").find("version"), std::string::npos);
    EXPECT_NE(message(R"({"cloudbake": 1, "camera": {"resolution": [0, 10]}})").find("/camera/resolution"), std::string::npos);
}

TEST(Scene, AcceptsTheSchemaKeyEditorsAdd)
{
    // "$schema" points editors at schema/scene.schema.json; every reader accepts and ignores it.
    const RenderScene s = parseScene(R"({"$schema": "../schema/scene.schema.json", "cloudbake": 1,
        "camera": {"fov": 20}})", "s.json");
    EXPECT_NEAR(s.camera.fovDeg, 20, 0);
}

TEST(Scene, DefaultsAreTheFormatTablesWithOrWithoutAFile)
{
    // No scene file and an empty one resolve to the same values: the key table's defaults.
    const RenderScene none;
    const RenderScene empty = parseScene(R"({"cloudbake": 1})", "s.json");
    EXPECT_EQ(none.camera.width, 540);
    EXPECT_EQ(none.camera.height, 360);
    EXPECT_NEAR(none.camera.fovDeg, 30, 0);
    EXPECT_NEAR(none.shading.kappa, 0.01, 0);
    EXPECT_EQ(none.sun.color, (Vec3{1.0, 0.97, 0.9}));
    EXPECT_EQ(empty.sun.color, none.sun.color);
    EXPECT_EQ(empty.background.zenith, none.background.zenith);
    EXPECT_NEAR(empty.shading.k_s.r1, none.shading.k_s.r1, 0);
}
