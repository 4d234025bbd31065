// cloudbake/render/pov_export.h — hand the same grid, camera, sun, background and κ to
// POV-Ray: `cloudrender IN.vdb --export-pov OUT.pov` writes OUT.pov plus OUT.df3, and
// `povray +IOUT.pov` renders it (docs/blender.md, "Exporting to POV-Ray").
//
// OUT.df3: POV-Ray's density file — three big-endian uint16 sizes, then big-endian uint16
// voxels with x fastest — holding the grid's active index box padded by one empty voxel
// on every side (POV-Ray's trilinear lookup wraps around at the faces otherwise), values
// scaled to 0..65535 of the grid's largest value ρ_max. With `interpolate 1` POV-Ray's
// sample i of n sits at u = i/n of the unit cube (vertex-centred, like OpenVDB), so the
// unit cube is scaled by n, moved to the padded box's first index and then mapped by the
// grid's index-to-world matrix: every df3 sample lands on its VDB voxel's world position.
//
// Camera: POV-Ray is left-handed; the scene keeps our right-handed y-up coordinates and
// gives the camera a negative `right` vector, which mirrors the image back. Its `angle` is
// the horizontal field of view, computed from our vertical one and the aspect ratio.
//
// Extinction: the df3 holds ρ/ρ_max, so the media coefficient is κ·ρ_max per world unit:
// the same optical depth τ = κ∫ρ ds as cloudrender. The media scatters the sun (a parallel
// light, with media attenuation for self-shadowing) and emits a little sky-coloured light
// as ambient. With `transparent`, no background or sky_sphere is written, so
// `povray +IOUT.pov +W.. +H.. +UA` gives alpha = the cloud's opacity.
#pragma once

#include "cloudbake/render/camera.h"
#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/scene.h"

#include <string>
#include <vector>

namespace cloudbake::render {

struct PovExportResult {
    std::string povPath, df3Path;
    std::string oceanPath;  // the sea's height tile (a 16-bit PGM), when the scene has a rough sea
    int nx = 0, ny = 0, nz = 0;
};

// OUT.df3 next to OUT.pov (the extension replaced, or appended when it is not .pov).
std::string df3PathFor(const std::string& povPath);

// OUT_ocean.pgm next to OUT.pov: the sea's heights for POV-Ray's normal.
std::string oceanPathFor(const std::string& povPath);

constexpr double kMaxDf3Voxels = 1024.0 * 1024.0 * 1024.0;  // 2 GiB of uint16

PovExportResult exportPov(const FogGrid& grid, const Camera& camera, const RenderScene& scene, bool transparent,
                          const std::string& povPath, const std::vector<std::string>& inputs);

} // namespace cloudbake::render
