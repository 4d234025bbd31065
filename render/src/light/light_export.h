// light/light_export.h (private to render/src) — `cloudrender --export-light OUT.vdb`: the
// density grid and the light the physical model computed for it, as fog-volume grids beside
// it (docs/FORMATS.md "Light grids"), so that other renderers can show the physical look as
// emission. Written by the OpenVDB module libcloudbake_render_vdbout.so (vdbout_plugin.h),
// loaded only for an export, atomically (cloudbake/atomic_output.h).
#pragma once

#include "cloudbake/render/grid_io.h"
#include "cloudbake/vecmath.h"

#include <string>
#include <vector>

namespace cloudbake::render {

class LightPass;
class ScatterField;

// The grids' names (FORMATS.md "Light grids").
inline constexpr const char* kSunTransmittanceGrid = "sun_transmittance";
inline constexpr const char* kMultipleScatteringGrid = "multiple_scattering";

// What can be checked before the grid is read: OUT ends in .vdb, its folder exists and is
// writable, it is not an input. Error(Usage) or Error(Output).
void checkLightExportPath(const std::string& path, const std::vector<std::string>& inputs);

struct LightExportParams {
    Vec3 sunDir;         // unit, towards the sun (world)
    Vec3 sunIrradiance;  // sun.color × sun.strength
    double kappa = 0, albedo = 1;
    // The phase function of the sun's single scattering ("henyey_greenstein" or
    // "cornette_shanks") and its g: written as metadata so that an importer can make that
    // light view-dependent as cloudrender's is (the grids hold T_sun, not the phase).
    std::string phase = "henyey_greenstein";
    double g = 0;
    int threads = 0;  // --threads (0: all cores)
};

struct LightExportResult {
    size_t leaves = 0;
    uint64_t voxels = 0;
};

// Refuse (Error(Usage)) a grid whose file already holds a grid of a light grid's name.
void checkNoLightGrids(const FogGrid& grid);

// Write density + sun_transmittance + multiple_scattering to `path` (field may be null: zero).
LightExportResult exportLight(const FogGrid& grid, const LightPass& sun, const ScatterField* field,
                              const LightExportParams& params, const std::string& path,
                              const std::vector<std::string>& inputs);

} // namespace cloudbake::render
