// Unit tests of the image conversions (render/src/image_io.cpp).
#include "cloudbake/render/image_io.h"
#include "cloudbake/render/marcher.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace cloudbake;
using namespace cloudbake::render;

TEST(ImageIo, SrgbAndStraightAlpha)
{
    EXPECT_NEAR(linearToSrgb(0.0), 0.0, 0);
    EXPECT_NEAR(linearToSrgb(1.0), 1.0, 0);
    EXPECT_NEAR(linearToSrgb(0.214041), 0.5, 1e-4);
    // A flat premultiplied 0.5 grey at half opacity, over a whole dither tile: each code is
    // the floor or the ceiling of the exact sRGB code, and their mean is that code.
    Image img;
    img.width = 64;
    img.height = 64;
    img.rgba.assign(size_t(64 * 64 * 4), 0.f);
    for (size_t i = 0; i < img.rgba.size(); i += 4) img.rgba[i] = img.rgba[i + 1] = img.rgba[i + 2] = 0.25f, img.rgba[i + 3] = 0.5f;
    const auto px = toPng8(img, true);
    const double code = linearToSrgb(0.5) * 255.0;
    double sum = 0, sumA = 0;
    for (size_t p = 0; p < size_t(64 * 64); ++p) {
        EXPECT_TRUE(px[p * 4] == std::floor(code) || px[p * 4] == std::ceil(code)) << int(px[p * 4]);
        EXPECT_TRUE(px[p * 4 + 3] == 127 || px[p * 4 + 3] == 128) << int(px[p * 4 + 3]);
        EXPECT_EQ(px[p * 4], px[p * 4 + 1]);  // one threshold for the three colours: no colour noise
        sum += px[p * 4];
        sumA += px[p * 4 + 3];
    }
    EXPECT_NEAR(sum / (64 * 64), code, 1.0 / 1024);
    EXPECT_NEAR(sumA / (64 * 64), 127.5, 1.0 / 1024);
}

TEST(ImageIo, DitherKeepsExactCodes)
{
    // 0, 1 and any value whose code is an integer are not dithered.
    Image img;
    img.width = 32;
    img.height = 32;
    for (const float v : {0.f, 1.f, 2.5f}) {
        img.rgba.assign(size_t(32 * 32 * 4), v);
        const auto px = toPng8(img, false);
        for (const unsigned char c : px) ASSERT_EQ(c, v > 0 ? 255 : 0);
    }
    img.rgba.assign(size_t(32 * 32 * 4), 1.f);
    for (size_t i = 3; i < img.rgba.size(); i += 4) img.rgba[i] = float(51.0 / 255.0);  // alpha code 51 exactly
    for (size_t i = 0; i < img.rgba.size(); i += 4) img.rgba[i] = img.rgba[i + 1] = img.rgba[i + 2] = float(51.0 / 255.0);
    const auto pa = toPng8(img, true);
    for (size_t p = 0; p < size_t(32 * 32); ++p) {
        ASSERT_EQ(pa[p * 4 + 3], 51);
        ASSERT_EQ(pa[p * 4], 255);  // straight colour 1
    }
}
