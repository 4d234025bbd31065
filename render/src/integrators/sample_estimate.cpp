// sample_estimate.cpp — how many samples a render takes, estimated before it starts
// (marcher.h): the progress bar's total and the work per thread.
#include "cloudbake/render/marcher.h"

#include <cmath>

namespace cloudbake::render {

double estimateSamples(const FogGrid& grid, const Camera& camera, double stepVoxels)
{
    if (grid.empty()) return 0.0;
    const BBox3 ib = grid.indexBBox();
    const Vec3 e = ib.extent();
    const double diag = std::sqrt((e.x + 3) * (e.x + 3) + (e.y + 3) * (e.y + 3) + (e.z + 3) * (e.z + 3));
    return double(camera.width()) * double(camera.height()) * (diag / stepVoxels + 2.0);
}

} // namespace cloudbake::render
