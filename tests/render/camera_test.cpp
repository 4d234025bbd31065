// Unit tests of the pinhole camera and the image-size limits (render/src/camera.cpp).
#include "cloudbake/render/camera.h"

#include "cloudbake/error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

using namespace cloudbake;
using namespace cloudbake::render;

TEST(Camera, VerticalFovAndHandedness)
{
    const Camera cam({0, 0, 10}, {0, 0, 0}, {0, 1, 0}, 60.0, 200, 100);
    // The top edge's centre ray makes half the vertical fov with the view axis.
    const Ray top = cam.ray(100, 0);
    EXPECT_NEAR(std::acos(dot(top.dir, cam.forward())) * 180 / M_PI, 30.0, 1e-9);
    // Right-handed: looking down -z with y up, image right is +x.
    EXPECT_GT(cam.ray(199.5, 50).dir.x, 0.0);
    EXPECT_NEAR(cam.horizontalFovDeg(), 2 * std::atan(std::tan(M_PI / 6) * 2.0) * 180 / M_PI, 1e-9);
    EXPECT_THROW(Camera({0, 0, 0}, {0, 0, 0}, {0, 1, 0}, 30, 10, 10), Error);
    EXPECT_THROW(Camera({0, 0, 10}, {0, 0, 0}, {0, 0, 1}, 30, 10, 10), Error);
}

TEST(Camera, ImageSizeLimitsBeforeAllocation)
{
    auto code = [](int w, int h) {
        try {
            checkImageSize(w, h);
            return 0;
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find(std::to_string(w) + "x" + std::to_string(h)), std::string::npos) << e.what();
            return int(e.code());
        }
    };
    EXPECT_EQ(code(65537, 10), 4);
    EXPECT_EQ(code(65536, 65536), 4);  // 2^32 pixels overflow 32 bits
    EXPECT_EQ(code(0, 10), 2);
    EXPECT_EQ(code(540, 360), 0);
}
