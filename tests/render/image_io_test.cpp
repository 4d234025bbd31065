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
    Image img;
    img.width = 1;
    img.height = 1;
    img.rgba = {0.25f, 0.25f, 0.25f, 0.5f};  // premultiplied 0.5 grey at half opacity
    const auto px = toPng8(img, true);
    EXPECT_EQ(px[3], 128);
    EXPECT_EQ(px[0], (unsigned char)std::lround(linearToSrgb(0.5) * 255));
}
