// cloudbake/render/exposure.h — the default extinction κ of a grid cloudbake did not write,
// and what a rendered image says about κ.
//
// The rule (README "Foreign grids"): κ is chosen so that the densest line of sight through
// the grid along the camera's view reaches optical depth kGridOpticalDepth = 4 (opacity
// 1 − e⁻⁴ ≈ 0.98 at the thickest point; thinner parts stay translucent), whatever the
// grid's units and density scale:
//     κ = 4 / C,   C = max over columns of Σ ρ·ℓ
// where the columns run along the index axis closest to the view direction, ρ are the
// positive finite active values (leaf voxels and active tiles), and ℓ is the world length
// the view ray travels per voxel along that axis. Columns are gathered in bins of s×s
// (s = 1 for grids up to 512 voxels across, else the box / 512): C is the densest bin's
// mean column. Grids with cloudbake metadata keep the scene format's physical κ
// (/shading/kappa, 0.01 per metre); --kappa and a scene file's shading.kappa win over both.
//
// After a render, the image is "nearly empty" when no pixel reaches opacity 0.05 and κ·C
// is under 0.1, and "fully opaque" when at least 90% of the pixels that show the grid
// (opacity ≥ 1/255) have opacity ≥ 0.99 and κ·C is over 20; the summary then says so and
// suggests --kappa 4/C.
#pragma once

#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/image.h"

#include <functional>
#include <string>

namespace cloudbake::render {

constexpr double kGridOpticalDepth = 4.0;
constexpr int kColumnBins = 512;  // bins per side at most, for C

// C above, in world units × density (0 for a grid without positive active values).
double densestColumn(const FogGrid& grid, const Vec3& viewDir);

// kGridOpticalDepth / densestColumn(), or 0 when the column is 0.
double gridKappa(const FogGrid& grid, const Vec3& viewDir);

// κ as the summary prints it: three significant digits ("0.0527", "2.5e+03").
std::string formatKappa(double kappa);

// "" or the sentence the summary adds about an image made with `kappa`: nearly empty or
// fully opaque because of κ, with a suggested --kappa.
// `column` is called only when the image looks empty or fully opaque (it walks the grid).
std::string kappaAdvice(const Image& img, double kappa, const std::function<double()>& column);

} // namespace cloudbake::render
