#include "cloudbake/render/image_io.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <cmath>

namespace cloudbake::render {

ImageFormat imageFormatFor(const std::string& path)
{
    const auto dot = path.find_last_of('.');
    std::string ext = dot == std::string::npos ? "" : path.substr(dot + 1);
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (ext == "png") return ImageFormat::Png;
    if (ext == "exr") return ImageFormat::Exr;
    throwUsage("-o " + path + ": unknown image type '." + ext + "', expected .png (8-bit sRGB) or .exr (linear half RGBA)");
}

double linearToSrgb(double v)
{
    if (!(v > 0)) return 0.0;
    if (v >= 1) return 1.0;
    return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
}

std::vector<unsigned char> toPng8(const Image& img, bool alpha)
{
    const int nc = alpha ? 4 : 3;
    std::vector<unsigned char> out(size_t(img.width) * img.height * nc);
    for (size_t p = 0, n = size_t(img.width) * img.height; p < n; ++p) {
        const float* px = &img.rgba[p * 4];
        const double a = std::min(1.0, std::max(0.0, double(px[3])));
        for (int c = 0; c < 3; ++c) {
            // PNG stores straight (unassociated) alpha: undo the premultiplication.
            double v = px[c];
            if (alpha) v = a > 0 ? v / a : 0.0;
            out[p * nc + c] = (unsigned char)std::lround(linearToSrgb(v) * 255.0);
        }
        if (alpha) out[p * nc + 3] = (unsigned char)std::lround(a * 255.0);
    }
    return out;
}

void writeImage(const Image& img, const std::string& path, bool alpha, const std::vector<std::string>& inputs)
{
    const ImageFormat format = imageFormatFor(path);
    AtomicOutput out(path, inputs);
    auto writer = OIIO::ImageOutput::create(out.tempPath());
    if (!writer) throwOutput(path + ": OpenImageIO cannot write this format: " + OIIO::geterror());
    bool ok = false;
    if (format == ImageFormat::Png) {
        const int nc = alpha ? 4 : 3;
        OIIO::ImageSpec spec(img.width, img.height, nc, OIIO::TypeDesc::UINT8);
        spec.attribute("oiio:ColorSpace", "sRGB");
        // The data is already straight alpha: OIIO must not un-premultiply it again.
        spec.attribute("oiio:UnassociatedAlpha", 1);
        const std::vector<unsigned char> data = toPng8(img, alpha);
        ok = writer->open(out.tempPath(), spec) && writer->write_image(OIIO::TypeDesc::UINT8, data.data()) && writer->close();
    } else {
        OIIO::ImageSpec spec(img.width, img.height, 4, OIIO::TypeDesc::HALF);
        spec.attribute("oiio:ColorSpace", "Linear");
        spec.attribute("compression", "zip");
        ok = writer->open(out.tempPath(), spec) && writer->write_image(OIIO::TypeDesc::FLOAT, img.rgba.data()) && writer->close();
    }
    if (!ok) {
        const std::string err = writer->geterror();
        throwOutput(path + ": cannot write the image: " + (err.empty() ? std::string("unknown OpenImageIO error") : err));
    }
    writer.reset();
    out.commit(/*minSize=*/32);
}

} // namespace cloudbake::render
