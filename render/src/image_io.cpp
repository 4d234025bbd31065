#include "cloudbake/render/image_io.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"

#include <png.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cctype>
#include <climits>
#include <cmath>
#include <csetjmp>
#include <dlfcn.h>
#include <unistd.h>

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

namespace {
// 8-bit sRGB code of a linear value: a 4096-entry table over [0, 1] (the transfer curve's
// steepest step, near 0, is 12.92/4096 ≈ 0.0032 < half an 8-bit step), exact at the ends.
unsigned char srgb8(double v)
{
    static const std::vector<unsigned char> lut = [] {
        std::vector<unsigned char> t(4097);
        for (int i = 0; i <= 4096; ++i) t[size_t(i)] = (unsigned char)std::lround(linearToSrgb(i / 4096.0) * 255.0);
        return t;
    }();
    if (!(v > 0)) return 0;
    if (v >= 1) return 255;
    return lut[size_t(v * 4096.0 + 0.5)];  // v in (0, 1): the same as lround
}
} // namespace

std::vector<unsigned char> toPng8(const Image& img, bool alpha)
{
    const int nc = alpha ? 4 : 3;
    std::vector<unsigned char> out(size_t(img.width) * img.height * nc);
    srgb8(0.5);  // build the table before the threads share it
    // Rows in parallel: each pixel's bytes depend on that pixel only.
    tbb::parallel_for(tbb::blocked_range<int>(0, img.height, 16), [&](const tbb::blocked_range<int>& rows) {
        for (size_t p = size_t(rows.begin()) * img.width, n = size_t(rows.end()) * img.width; p < n; ++p) {
            const float* px = &img.rgba[p * 4];
            const double a = std::min(1.0, std::max(0.0, double(px[3])));
            for (int c = 0; c < 3; ++c) {
                // PNG stores straight (unassociated) alpha: undo the premultiplication.
                double v = px[c];
                if (alpha) v = a > 0 ? v / a : 0.0;
                out[p * nc + c] = srgb8(v);
            }
            if (alpha) out[p * nc + 3] = (unsigned char)std::lround(a * 255.0);
        }
    });
    return out;
}

namespace {

struct PngSink {
    std::string bytes;
    std::string error;
};

extern "C" void pngWrite(png_structp png, png_bytep data, png_size_t n)
{
    static_cast<PngSink*>(png_get_io_ptr(png))->bytes.append(reinterpret_cast<const char*>(data), n);
}
extern "C" void pngFlush(png_structp) {}
extern "C" void pngError(png_structp png, png_const_charp msg)
{
    static_cast<PngSink*>(png_get_error_ptr(png))->error = msg;
    png_longjmp(png, 1);
}
extern "C" void pngWarning(png_structp, png_const_charp) {}

// Encode in memory (libpng reports errors by longjmp, which must not cross C++ frames that
// own resources), then write the bytes through AtomicOutput.
std::string encodePng(const std::vector<unsigned char>& pixels, int width, int height, bool alpha)
{
    PngSink sink;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &sink, pngError, pngWarning);
    if (!png) throwOutput("libpng: cannot create a writer");
    png_infop info = png_create_info_struct(png);
    std::vector<png_bytep> rows{size_t(height)};
    const size_t stride = size_t(width) * (alpha ? 4 : 3);
    for (int y = 0; y < height; ++y) rows[size_t(y)] = const_cast<png_bytep>(pixels.data() + size_t(y) * stride);
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, info ? &info : nullptr);
        throwOutput("libpng: " + (sink.error.empty() ? std::string("cannot encode the image") : sink.error));
    }
    png_set_write_fn(png, &sink, pngWrite, pngFlush);
    png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, alpha ? PNG_COLOR_TYPE_RGBA : PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_sRGB_gAMA_and_cHRM(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
    // Fast settings: libpng's default adaptive filtering and zlib level 6 cost more than the
    // render itself for smooth sky images; one filter and level 3 lose a few percent of size.
    png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_PAETH);
    png_set_compression_level(png, 3);
    png_set_rows(png, info, rows.data());
    png_write_png(png, info, PNG_TRANSFORM_IDENTITY, nullptr);
    png_destroy_write_struct(&png, &info);
    return sink.bytes;
}

using WriteExrFn = int (*)(const char*, int, int, const float*, char*, size_t);

// Find the OIIO EXR module next to the executable (build tree), in ../lib (install), or
// on the loader's path.
WriteExrFn loadExrWriter()
{
    static WriteExrFn fn = [] () -> WriteExrFn {
        std::vector<std::string> candidates;
        char exe[PATH_MAX];
        const ssize_t n = ::readlink("/proc/self/exe", exe, sizeof exe - 1);
        if (n > 0) {
            exe[n] = '\0';
            std::string dir(exe);
            dir = dir.substr(0, dir.find_last_of('/'));
            candidates.push_back(dir + "/libcloudbake_render_exr.so");
            candidates.push_back(dir + "/../lib/libcloudbake_render_exr.so");
            candidates.push_back(dir + "/../render/libcloudbake_render_exr.so");
        }
#ifdef CLOUDBAKE_RENDER_EXR_MODULE
        candidates.push_back(CLOUDBAKE_RENDER_EXR_MODULE);
#endif
        candidates.push_back("libcloudbake_render_exr.so");
        for (const auto& c : candidates) {
            if (void* h = ::dlopen(c.c_str(), RTLD_NOW | RTLD_LOCAL))
                if (void* sym = ::dlsym(h, "cloudbake_write_exr")) return reinterpret_cast<WriteExrFn>(sym);
        }
        return nullptr;
    }();
    return fn;
}

} // namespace

void writeImage(const Image& img, const std::string& path, bool alpha, const std::vector<std::string>& inputs)
{
    const ImageFormat format = imageFormatFor(path);
    if (format == ImageFormat::Png) {
        const std::string bytes = encodePng(toPng8(img, alpha), img.width, img.height, alpha);
        writeFileAtomic(path, bytes, inputs);
        return;
    }
    const WriteExrFn writeExr = loadExrWriter();
    if (!writeExr) throwOutput(path + ": cannot load the EXR writer module libcloudbake_render_exr.so (OpenImageIO): " + ::dlerror());
    AtomicOutput out(path, inputs);
    char err[1024] = {0};
    if (writeExr(out.tempPath().c_str(), img.width, img.height, img.rgba.data(), err, sizeof err) != 0)
        throwOutput(path + ": cannot write the image: " + (err[0] ? err : "unknown OpenImageIO error"));
    out.commit(/*minSize=*/32);
}

} // namespace cloudbake::render
