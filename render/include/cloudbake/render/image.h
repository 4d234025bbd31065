// cloudbake/render/image.h — a rendered image: linear RGBA, alpha-premultiplied, rows from
// the top, in huge pages (page_buffer.h). renderImage() makes one; image_io.h writes it.
#pragma once

#include "cloudbake/vdb/page_buffer.h"

#include <cstdint>
#include <vector>

namespace cloudbake::render {

struct Image {
    int width = 0, height = 0;
    std::vector<float, vdb::PageAllocator<float>> rgba;  // width·height·4 floats
    uint64_t samples = 0;  // density samples taken (work measure for summaries)
    uint32_t levelsUsed = 0;  // the levels of detail the eye rays read, one bit each (marcher.h)
    // Opacity of the pixels' rays (exposure.h's κ diagnosis): how many reach 1/255 (show
    // the grid) and 0.99 (opaque), and the largest.
    uint64_t visiblePixels = 0, opaquePixels = 0;
    double maxOpacity = 0.0;
    int pixelSamples = 1;        // rays per refined pixel (marcher.h, anti-aliasing)
    uint64_t refinedPixels = 0;  // pixels that got more than one ray
    uint64_t refinedRays = 0;    // the rays they got
};

} // namespace cloudbake::render
