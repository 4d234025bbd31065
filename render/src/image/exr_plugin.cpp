// exr_plugin.cpp — the OpenImageIO EXR writer, built as a module that image_io.cpp loads
// with dlopen() only when an .exr is written. Debian's OpenImageIO pulls in ~260 shared
// libraries (OpenCV, FFmpeg, GStreamer, DCMTK, ...): linked into cloudrender they cost
// over a second of process start-up here, more than a whole 540x360 render, so PNG is
// written by image_io.cpp itself with zlib and only EXR pays for OIIO.
#include <OpenImageIO/imageio.h>

#include <cstdio>
#include <cstring>
#include <string>

extern "C" __attribute__((visibility("default"))) int cloudbake_write_exr(const char* path, int width, int height,
                                                                         const float* rgba, char* error, size_t errorSize)
{
    auto fail = [&](const std::string& m) {
        std::snprintf(error, errorSize, "%s", m.c_str());
        return 1;
    };
    try {
        // Few worker threads: an image this size does not need OIIO's pool (one thread is
        // all "threads" 1 leaves), and -1 turns OpenEXR's own pool off (0 would size it like
        // OIIO's: two IlmThread workers here). The same bytes either way. (The sanitizer
        // suite's rare "Tracer caught signal 11" at exit was not these threads but clang 14's
        // __tls_get_addr interception misreading the thread-local block of a library this
        // module brings in: google/sanitizers#1322; see .ci/sanitize.sh.)
        OIIO::attribute("threads", 1);
        OIIO::attribute("exr_threads", -1);
        auto out = OIIO::ImageOutput::create(path);
        if (!out) return fail("OpenImageIO cannot write EXR: " + OIIO::geterror());
        // Linear half-float RGBA, alpha-premultiplied (OpenEXR's convention).
        OIIO::ImageSpec spec(width, height, 4, OIIO::TypeDesc::HALF);
        spec.attribute("oiio:ColorSpace", "Linear");
        spec.attribute("compression", "zip");
        // A fixed DateTime: OIIO stamps the current time otherwise, and the same render must
        // give the same bytes.
        spec.attribute("DateTime", "2000:01:01 00:00:00");
        spec.attribute("Software", "cloudrender");
        if (!out->open(path, spec)) return fail(out->geterror());
        if (!out->write_image(OIIO::TypeDesc::FLOAT, rgba)) return fail(out->geterror());
        if (!out->close()) return fail(out->geterror());
        return 0;
    } catch (const std::exception& e) {
        return fail(e.what());
    }
}
