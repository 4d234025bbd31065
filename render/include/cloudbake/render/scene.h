// cloudbake/render/scene.h — the render part of a cloudbake scene file (CONVENTIONS.md).
//
//   "camera":     { "position": [x,y,z], "look_at": [x,y,z], "up": [x,y,z], "fov": deg (vertical),
//                   "resolution": [w, h] }
//   "sun":        { "direction": [x,y,z] (towards the sun), "color": [r,g,b], "strength": s }
//   "background": { "zenith": [r,g,b], "horizon": [r,g,b] }  (sky gradient)  or  { "color": [r,g,b] }
//   "shading":    { "kappa": κ, "k_bg"|"k_c"|"k_s": { "p0", "p1", "r0", "r1" },
//                   "I_c"|"I_s"|"I_l": [r,g,b], "a_k": a, "a_e": e }
// Colours are linear RGB. The baker's keys (`clouds`, `fields`, `voxel_size`, `name`,
// `cloudbake`) are accepted and ignored; any other key is an error with a "did you mean".
// The ontogenetic model does not use the sun's direction (Taxén: the sun is fixed per
// parameter set); the POV-Ray export and the Blender add-on do.
#pragma once

#include "cloudbake/render/camera.h"
#include "cloudbake/render/shading.h"

#include <string>

namespace cloudbake::render {

struct Sun {
    Vec3 direction{0.3, 1.0, 0.4};  // towards the sun, y-up world
    Vec3 color{1.0, 0.97, 0.9};
    double strength = 4.0;
};

struct RenderScene {
    CameraSpec camera;
    Sun sun;
    Background background;
    ShadingParams shading;
};

// Parse `path`; throws Error(Usage) with file:line:column, the JSON pointer, found vs expected.
RenderScene readScene(const std::string& path);
RenderScene parseScene(const std::string& text, const std::string& filename);

} // namespace cloudbake::render
