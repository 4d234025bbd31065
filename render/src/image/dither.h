// dither.h — the blue-noise threshold tile the PNG writer dithers 8-bit output with.
//
// An 8-bit sRGB code is floor(v·255 + d) with d from a 32×32 tile of thresholds in (0, 1)
// laid over the image (pixel (x, y) takes d[y mod 32][x mod 32]). Each threshold rank
// 0..1023 appears once, so d is uniform and the mean code equals v·255: a gradient that
// changes by less than one code over many pixels comes out as a fine mix of the two
// neighbouring codes instead of flat bands with a step between them. Exact codes (0, 255,
// any v·255 that is an integer) are kept. The ranks are a void-and-cluster pattern
// (Ulichney, "The void-and-cluster method for dither array generation", 1993): neighbouring
// thresholds differ as much as possible, so the mix has no visible texture (blue noise).
// It is computed once, deterministically, in about a millisecond.
#pragma once

namespace cloudbake::render {

constexpr int kDitherSide = 32;

// kDitherSide² thresholds (row-major), each (rank + ½) / kDitherSide².
const float* blueNoiseThresholds();

} // namespace cloudbake::render
