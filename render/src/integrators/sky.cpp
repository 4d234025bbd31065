// sky.cpp — the six directions the sky's light passes come from (marcher.h).
#include "cloudbake/render/marcher.h"

namespace cloudbake::render {

Vec3 skyDirection(int d)
{
    static const Vec3 dirs[kSkyDirections] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    return dirs[d];
}

} // namespace cloudbake::render
