// cloudbake/render/image_io.h — write rendered images through OpenImageIO, atomically.
//
//   .png  8-bit sRGB (straight alpha as PNG requires; RGB only when the image is opaque)
//   .exr  linear half-float RGBA, alpha-premultiplied (OpenEXR's convention)
// The file is written to AtomicOutput's temporary path by OIIO, every OIIO error is
// checked, then renamed into place: the target appears whole or not at all.
#pragma once

#include "cloudbake/render/image.h"

#include <string>
#include <vector>

namespace cloudbake::render {

enum class ImageFormat { Png, Exr };

// From the extension (case-insensitive); Error(Usage) for anything else.
ImageFormat imageFormatFor(const std::string& path);

// sRGB transfer function (IEC 61966-2-1) of a linear value in [0, 1].
double linearToSrgb(double v);

// 8-bit rows for the PNG writer (big: in huge pages, page_buffer.h).
using Png8Pixels = std::vector<unsigned char, PageAllocator<unsigned char>>;

// 8-bit values of the PNG written for `img` (channels: 4 with alpha, else 3).
Png8Pixels toPng8(const Image& img, bool alpha);

void writeImage(const Image& img, const std::string& path, bool alpha, const std::vector<std::string>& inputs);

} // namespace cloudbake::render
