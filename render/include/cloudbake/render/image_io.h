// cloudbake/render/image_io.h — write rendered images, atomically.
//
//   .png  written here with zlib: 8-bit sRGB with the sRGB chunk (and gAMA/cHRM), RGBA with
//         straight alpha as PNG requires when `alpha` (--transparent), else RGB; rows
//         Paeth-filtered and deflated in a fixed number of bands in parallel, so the bytes
//         do not depend on the thread count.
//   .exr  linear half-float RGBA, alpha-premultiplied (OpenEXR's convention), by OpenImageIO
//         in a module (libcloudbake_render_exr.so, exr_plugin.cpp) loaded with dlopen() only
//         when an .exr is written: linked in, OIIO's ~260 libraries cost more start-up than a
//         whole render. A missing module is Error(Output).
// Both go to AtomicOutput's temporary path and are renamed into place when complete: the
// target appears whole or not at all; every failure is Error(Output).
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
using Png8Pixels = std::vector<unsigned char, vdb::PageAllocator<unsigned char>>;

// 8-bit values of the PNG written for `img` (channels: 4 with alpha, else 3).
Png8Pixels toPng8(const Image& img, bool alpha);

void writeImage(const Image& img, const std::string& path, bool alpha, const std::vector<std::string>& inputs);

} // namespace cloudbake::render
