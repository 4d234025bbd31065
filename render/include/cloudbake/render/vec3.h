// cloudbake/render/vec3.h — the renderer's names for the shared vocabulary (cloudbake/vecmath.h).
#pragma once

#include "cloudbake/vecmath.h"

namespace cloudbake::render {
using cloudbake::BBox3;
using cloudbake::Vec3;
} // namespace cloudbake::render
