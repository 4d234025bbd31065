// sample_estimate.cpp — how many samples a render takes, estimated before it starts
// (marcher.h): the progress bar's total and the work per thread.
#include "cloudbake/render/marcher.h"

#include <cmath>

namespace cloudbake::render {

double estimateSamples(const FogGrid& grid, const Camera& camera, double stepVoxels, const LevelsOfDetail& lod)
{
    if (grid.empty()) return 0.0;
    const BBox3 ib = grid.indexBBox();
    const Vec3 e = ib.extent();
    const double diag = std::sqrt((e.x + 3) * (e.x + 3) + (e.y + 3) * (e.y + 3) + (e.z + 3) * (e.z + 3));
    const int n = lod.levels ? int(lod.levels->size()) : 0;
    if (n < 2 || !(lod.pixelAngle > 0)) return double(camera.width()) * double(camera.height()) * (diag / stepVoxels + 2.0);
    // With levels (level_sampler.h), the stretch before B_0 and each band up to the last
    // level's are 2^-bias/θ voxels of their own level long, sampled every `stepVoxels` of them;
    // the last level samples the rest of the ray at its own voxel. Each is at most the
    // diagonal at its lattice.
    const double band = std::exp2(-lod.bias) / lod.pixelAngle / stepVoxels;
    double perRay = 0.0;
    for (int l = -1; l < n - 1; ++l) perRay += std::min(band, diag / std::exp2(double(std::max(l, 0))) / stepVoxels) + 2.0;
    perRay += diag / std::exp2(double(n - 1)) / stepVoxels + 2.0;
    return double(camera.width()) * double(camera.height()) * perRay;
}

} // namespace cloudbake::render
