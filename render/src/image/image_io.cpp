#include "cloudbake/render/image_io.h"

#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"
#include "cloudbake/system.h"
#include "image/modules.h"
#include "image/dither.h"

#include <zlib.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <cctype>
#include <climits>
#include <cmath>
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
// The sRGB code of a linear value as a real number in [0, 255]: a 65536-step table over
// [0, 1] with linear interpolation (its error is under 1e-4 of a code), exact at the ends.
float srgbCode(double v)
{
    constexpr int kSteps = 65536;
    static const std::vector<float> lut = [] {
        std::vector<float> t(kSteps + 2);
        for (int i = 0; i <= kSteps; ++i) t[size_t(i)] = float(linearToSrgb(double(i) / kSteps) * 255.0);
        t[kSteps + 1] = 255.f;
        return t;
    }();
    if (!(v > 0)) return 0.f;
    if (v >= 1) return 255.f;
    const double x = v * kSteps;
    const size_t i = size_t(x);
    const float f = float(x - double(i));
    return lut[i] + f * (lut[i + 1] - lut[i]);
}

// floor(code + d) with the dither threshold d in (0, 1) (dither.h): the mean over the tile
// is the code itself, integer codes stay as they are.
unsigned char dithered(float code, float d)
{
    const float q = std::floor(code + d);
    return (unsigned char)std::min(255.f, std::max(0.f, q));
}
} // namespace

Png8Pixels toPng8(const Image& img, bool alpha)
{
    const int nc = alpha ? 4 : 3;
    Png8Pixels out(size_t(img.width) * img.height * nc);
    srgbCode(0.5);  // build the tables before the threads share them
    const float* dither = blueNoiseThresholds();
    // Rows in parallel: each pixel's bytes depend on that pixel and its place only.
    tbb::parallel_for(tbb::blocked_range<int>(0, img.height, 16), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y < rows.end(); ++y) {
            const float* drow = dither + (y % kDitherSide) * kDitherSide;
            for (int x = 0; x < img.width; ++x) {
                const size_t p = size_t(y) * img.width + x;
                const float* px = &img.rgba[p * 4];
                const float d = drow[x % kDitherSide];
                const double a = std::min(1.0, std::max(0.0, double(px[3])));
                for (int c = 0; c < 3; ++c) {
                    // PNG stores straight (unassociated) alpha: undo the premultiplication.
                    double v = px[c];
                    if (alpha) v = a > 0 ? v / a : 0.0;
                    out[p * nc + c] = dithered(srgbCode(v), d);
                }
                if (alpha) out[p * nc + 3] = dithered(float(a * 255.0), d);
            }
        }
    });
    return out;
}

namespace {

void putU32(std::string& out, uint32_t v)
{
    const char b[4] = {char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
    out.append(b, 4);
}

void putChunk(std::string& out, const char type[4], const std::string& data)
{
    putU32(out, uint32_t(data.size()));
    const size_t start = out.size();
    out.append(type, 4);
    out += data;
    const uLong crc = ::crc32(0L, reinterpret_cast<const Bytef*>(out.data() + start), uInt(out.size() - start));
    putU32(out, uint32_t(crc));
}

// One PNG scanline with the Paeth filter (filter type 4), `bpp` bytes per pixel.
void paethRow(const unsigned char* row, const unsigned char* prev, size_t n, int bpp, unsigned char* out)
{
    out[0] = 4;
    for (size_t i = 0; i < n; ++i) {
        const int a = i >= size_t(bpp) ? row[i - bpp] : 0, b = prev ? prev[i] : 0, c = (prev && i >= size_t(bpp)) ? prev[i - bpp] : 0;
        const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        const int pred = (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
        out[i + 1] = (unsigned char)(row[i] - pred);
    }
}

// An 8-bit RGB(A) PNG with the sRGB chunk (and gAMA/cHRM for readers without sRGB). The
// filtered scanlines are deflated in a fixed number of row bands in parallel, each band a
// raw deflate stream ending on a byte boundary (Z_SYNC_FLUSH), the last finished: their
// concatenation is one valid zlib stream, and the bytes do not depend on the thread count.
std::string encodePng(const Png8Pixels& pixels, int width, int height, bool alpha)
{
    const int bpp = alpha ? 4 : 3;
    const size_t stride = size_t(width) * bpp, line = stride + 1;
    Png8Pixels filtered(line * size_t(height));
    tbb::parallel_for(tbb::blocked_range<int>(0, height, 16), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y < rows.end(); ++y)
            paethRow(pixels.data() + size_t(y) * stride, y > 0 ? pixels.data() + size_t(y - 1) * stride : nullptr, stride, bpp,
                     filtered.data() + size_t(y) * line);
    });
    constexpr int kBands = 8;
    const int bands = std::min(kBands, height), rowsPerBand = (height + bands - 1) / bands;
    // zlib's state (about 260 KiB per stream) and each band's output come from one arena
    // in huge pages: fresh malloc'd memory cost more page faults than the compression.
    struct Band {
        const Bytef* in = nullptr;
        size_t n = 0;
        uLong adler = 1L;
        char* out = nullptr;
        size_t outCapacity = 0, outSize = 0;
        char* heap = nullptr;  // bump allocator for zalloc
        size_t heapUsed = 0;
    };
    constexpr size_t kStateBytes = 320u << 10;
    std::vector<Band> band(static_cast<size_t>(bands));
    size_t arenaBytes = 0;
    for (int i = 0; i < bands; ++i) {
        Band& b = band[size_t(i)];
        const int y0 = i * rowsPerBand, y1 = std::min(height, y0 + rowsPerBand);
        b.in = filtered.data() + size_t(y0) * line;
        b.n = y1 > y0 ? size_t(y1 - y0) * line : 0;
        b.outCapacity = size_t(compressBound(uLong(b.n))) + 64;
        arenaBytes += kStateBytes + (b.outCapacity + 63) / 64 * 64;
    }
    vdb::PageBuffer arena(arenaBytes);
    char* cursor = static_cast<char*>(arena.data());
    for (Band& b : band) {
        b.heap = cursor;
        b.out = cursor + kStateBytes;
        cursor += kStateBytes + (b.outCapacity + 63) / 64 * 64;
    }
    std::atomic<bool> failed{false};
    tbb::parallel_for(0, bands, [&](int i) {
        Band& b = band[size_t(i)];
        b.adler = ::adler32(1L, b.in, uInt(b.n));
        z_stream z{};
        z.opaque = &b;
        z.zalloc = [](voidpf opaque, uInt items, uInt size) -> voidpf {
            Band& self = *static_cast<Band*>(opaque);
            const size_t bytes = (size_t(items) * size + 15) / 16 * 16;
            if (self.heapUsed + bytes > kStateBytes) return std::calloc(items, size);  // not expected
            void* p = self.heap + self.heapUsed;
            self.heapUsed += bytes;
            return p;
        };
        z.zfree = [](voidpf opaque, voidpf p) {
            Band& self = *static_cast<Band*>(opaque);
            if (p < static_cast<void*>(self.heap) || p >= static_cast<void*>(self.heap + kStateBytes)) std::free(p);
        };
        // Level 3 and one filter: zlib's default level 6 costs more than the render for sky images.
        if (deflateInit2(&z, 3, Z_DEFLATED, -15, 8, Z_DEFAULT_STRATEGY) != Z_OK) {
            failed = true;
            return;
        }
        z.next_in = const_cast<Bytef*>(b.in);
        z.avail_in = uInt(b.n);
        z.next_out = reinterpret_cast<Bytef*>(b.out);
        z.avail_out = uInt(b.outCapacity);
        const bool last = i == bands - 1;
        const int rc = ::deflate(&z, last ? Z_FINISH : Z_SYNC_FLUSH);
        if ((last ? rc != Z_STREAM_END : rc != Z_OK) || z.avail_in != 0) failed = true;
        b.outSize = b.outCapacity - z.avail_out;
        deflateEnd(&z);
    });
    if (failed) throwOutput("zlib: cannot compress the image");
    std::string zlib = {char(0x78), char(0x5e)};  // deflate, 32 KiB window, level 2-5
    uLong checksum = 1L;
    for (const Band& b : band) {
        zlib.append(b.out, b.outSize);
        checksum = ::adler32_combine(checksum, b.adler, z_off_t(b.n));
    }
    putU32(zlib, uint32_t(checksum));

    std::string png("\x89PNG\r\n\x1a\n", 8);
    std::string ihdr;
    putU32(ihdr, uint32_t(width));
    putU32(ihdr, uint32_t(height));
    ihdr += {char(8), char(alpha ? 6 : 2), char(0), char(0), char(0)};  // 8 bits, RGBA/RGB, deflate, filters, no interlace
    putChunk(png, "IHDR", ihdr);
    putChunk(png, "sRGB", std::string(1, char(0)));  // perceptual intent
    std::string gama;
    putU32(gama, 45455);
    putChunk(png, "gAMA", gama);
    std::string chrm;
    for (uint32_t v : {31270u, 32900u, 64000u, 33000u, 30000u, 60000u, 15000u, 6000u}) putU32(chrm, v);
    putChunk(png, "cHRM", chrm);
    putChunk(png, "IDAT", zlib);
    putChunk(png, "IEND", std::string());
    return png;
}

using WriteExrFn = int (*)(const char*, int, int, const float*, char*, size_t);

// The OIIO EXR module (image/modules.h).
WriteExrFn loadExrWriter()
{
    static const WriteExrFn fn = [] {
        return reinterpret_cast<WriteExrFn>(findModuleSymbol(exrModulePaths(), "cloudbake_write_exr"));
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
