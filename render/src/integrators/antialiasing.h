// antialiasing.h — which pixels get more rays (marcher.h): the contrast test of pass 2 and
// the first rays that decide, used by renderImage (integrators/render_image.cpp).
#pragma once

#include "cloudbake/render/image.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>

namespace cloudbake::render {

// A pixel needs more rays when its centre value differs from a neighbour's (8-connected) by
// more than kPixelContrast in a colour channel (clamped to [0, 1]: the displayed range) or
// in opacity; after its first kFirstPixelSamples rays, it gets the rest only if those
// still differ by as much (marcher.h).
constexpr double kPixelContrast = 0.1;
constexpr int kFirstPixelSamples = 4;

// Which pixels of one tile pass 2 refines (marcher.h): not those whose 3×3 neighbourhood
// (clamped to the image) saw only a rippled sea (renderImage), and of the others those whose
// centre value differs from a neighbour's (8-connected) by more than kPixelContrast in a
// colour channel (clamped to [0, 1]: the displayed range) or in opacity. Exactly the test
// pixel by pixel, made with 3×3 minima and maxima (separable): |n − c| > δ for some
// neighbour n ⟺ max n − c > δ or c − min n > δ, since rounded subtraction is monotone in
// each operand and c − c = 0 (the centre's own value in the window changes nothing).
// needs[(y − y0)·kTile + (x − x0)].
template <int kTile>
void refineMask(const Image& img, const float* opacity, const uint8_t* seaMask, int x0, int y0, int x1, int y1, uint8_t* needs)
{
    constexpr int kCh = 5;          // r, g, b, a clamped to 1; opacity as it is
    constexpr int kW = kTile + 2;   // the tile and its one-pixel border
    const int w = img.width, h = img.height;
    // The window's values, the border clamped to the image (a repeated pixel changes no
    // minimum or maximum: it is in the window already); also past x1, y1 (not read back).
    float g[kCh][kW][kW];
    uint8_t sea[kW][kW];
    for (int r = 0; r < kW; ++r) {
        const size_t row = size_t(std::min(h - 1, std::max(0, y0 - 1 + r))) * size_t(w);
        for (int q = 0; q < kW; ++q) {
            const size_t p = row + size_t(std::min(w - 1, std::max(0, x0 - 1 + q)));
            for (int c = 0; c < 4; ++c) g[c][r][q] = std::min(1.f, img.rgba[p * 4 + size_t(c)]);
            g[4][r][q] = opacity[p];
            sea[r][q] = seaMask[p];
        }
    }
    // Horizontal 3-minima and maxima, and whether all three saw a rippled sea.
    float lo[kCh][kW][kTile], hi[kCh][kW][kTile];
    uint8_t hs[kW][kTile];
    for (int c = 0; c < kCh; ++c)
        for (int r = 0; r < kW; ++r)
            for (int q = 0; q < kTile; ++q) {
                lo[c][r][q] = std::min(std::min(g[c][r][q], g[c][r][q + 1]), g[c][r][q + 2]);
                hi[c][r][q] = std::max(std::max(g[c][r][q], g[c][r][q + 1]), g[c][r][q + 2]);
            }
    for (int r = 0; r < kW; ++r)
        for (int q = 0; q < kTile; ++q) hs[r][q] = sea[r][q] & sea[r][q + 1] & sea[r][q + 2];
    for (int r = 0; r < y1 - y0; ++r) {
        uint8_t refine[kTile] = {};
        for (int c = 0; c < kCh; ++c)
            for (int q = 0; q < kTile; ++q) {
                const float vlo = std::min(std::min(lo[c][r][q], lo[c][r + 1][q]), lo[c][r + 2][q]);
                const float vhi = std::max(std::max(hi[c][r][q], hi[c][r + 1][q]), hi[c][r + 2][q]);
                const double v = double(g[c][r + 1][q + 1]);
                refine[q] |= uint8_t((double(vhi) - v > kPixelContrast) | (v - double(vlo) > kPixelContrast));
            }
        for (int q = 0; q < x1 - x0; ++q)
            needs[size_t(r) * kTile + size_t(q)] = refine[q] & uint8_t(!(hs[r][q] & hs[r + 1][q] & hs[r + 2][q]));
    }
}

} // namespace cloudbake::render
