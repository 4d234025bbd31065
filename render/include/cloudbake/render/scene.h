// cloudbake/render/scene.h — what the renderer takes from a scene file: the camera, sun,
// background and shading sections, as cloudbake::format reads them (format/scene.h; keys,
// ranges and defaults in format/keys.h; documented in docs/FORMATS.md). The baker's sections
// (clouds, fields, voxel_size) are read and checked by the same parser, then not used here.
// The ontogenetic model does not use the sun's direction (Taxén: the sun is fixed per
// parameter set); the POV-Ray export and the Blender add-on do.
#pragma once

#include "cloudbake/format/scene.h"
#include "cloudbake/render/camera.h"
#include "cloudbake/render/shading.h"

#include <optional>
#include <string>

namespace cloudbake::render {

using format::Sun;

struct RenderScene {
    CameraSpec camera;
    Sun sun;
    Background background;
    ShadingParams shading;
    std::optional<format::Ocean> ocean;  // the sea (ocean.h), or none

    RenderScene();  // every default of the format: a render without --scene
    explicit RenderScene(const format::Scene& s);
};

// Parse a scene file; Error(Usage) with file:line:column, the JSON pointer, found vs expected.
RenderScene readScene(const std::string& path);
RenderScene parseScene(const std::string& text, const std::string& filename);

} // namespace cloudbake::render
