// libcloudbake_bake_map.so: the weather map reader over OpenImageIO, a module that
// weather/map.cpp loads with dlopen() only when a scene has a weather map. Debian's
// OpenImageIO pulls in some 260 shared libraries (FFmpeg, OpenCV, ...), whose loading costs
// more than a small bake; a bake without a map should not pay it.
//
// C interface, so the module and cloudbake need share no C++ ABI beyond malloc/free:
//   int cloudbake_read_map(path, &width, &height, &channels, &pixels, message, messageSize)
// returns 0 and a malloc'ed array of width·height·channels floats (rows from the top, the
// image's own channel order, 8- and 16-bit data normalized to [0, 1] by OpenImageIO), or 1
// and a message.
#include <OpenImageIO/imageio.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

namespace {

int failWith(char* message, size_t size, const std::string& text)
{
    std::snprintf(message, size, "%s", text.c_str());
    return 1;
}

} // namespace

extern "C" __attribute__((visibility("default"))) int cloudbake_read_map(const char* path, int* width, int* height,
                                                                         int* channels, float** pixels, char* message,
                                                                         size_t messageSize)
{
    *pixels = nullptr;
    auto in = OIIO::ImageInput::open(path);
    if (!in) {
        std::string why = OIIO::geterror();
        if (why.empty()) why = "not an image OpenImageIO can read";
        return failWith(message, messageSize, why);
    }
    const OIIO::ImageSpec& spec = in->spec();
    *width = spec.width;
    *height = spec.height;
    *channels = spec.nchannels;
    if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0 || spec.depth > 1) {
        in->close();
        return 0;  // the caller names the size
    }
    const size_t n = size_t(spec.width) * size_t(spec.height) * size_t(spec.nchannels);
    if (n > (size_t(1) << 30)) return failWith(message, messageSize, "larger than 2^30 samples");
    float* data = static_cast<float*>(std::malloc(n * sizeof(float)));
    if (!data) return failWith(message, messageSize, "out of memory");
    if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, data)) {
        std::free(data);
        return failWith(message, messageSize, "cannot decode: " + in->geterror());
    }
    in->close();
    *pixels = data;
    return 0;
}
