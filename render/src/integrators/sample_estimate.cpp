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
    const double pixels = double(camera.width()) * double(camera.height());
    const double plain = diag / stepVoxels + 2.0;
    const int n = lod.levels ? int(lod.levels->size()) : 0;
    if (n < 2 || !(lod.pixelAngle > 0)) return pixels * plain;
    // With levels (level_sampler.h) a ray's samples inside the box lie between its nearest and
    // farthest points from the camera, each segment's at its own level's lattice: before B_0
    // and band 0 at level 0's, band l at 2^l of it, the last level's from B_{n−1} on.
    double tNear = 0.0, tFar = 0.0;
    grid.worldBBox().distancesFrom(camera.position(), tNear, tFar);
    const Vec3 vs = grid.voxelSize();
    const double v0 = std::min(vs.x, std::min(vs.y, vs.z));
    auto bandStart = [&](int l) { return v0 * std::exp2(double(l) - lod.bias) / lod.pixelAngle; };
    double perRay = 0.0;
    for (int seg = -1; seg < n; ++seg) {
        const int l = std::max(seg, 0);
        const double a = seg < 0 ? 0.0 : bandStart(l), b = seg < 0 ? bandStart(0) : l + 1 < n ? bandStart(l + 1) : tFar;
        const double len = std::min(b, tFar) - std::max(a, tNear);
        if (len > 0) perRay += len / (stepVoxels * v0 * std::exp2(double(l))) + 2.0;
    }
    return pixels * std::min(plain, perRay);
}

double estimateRenderSamples(const FogGrid& grid, const Camera& camera, const RenderOptions& opt)
{
    // Motion blur marches level 0 alone.
    const LevelsOfDetail none;
    const LevelsOfDetail& lod = opt.motion.velocity ? none : opt.lod;
    double work = estimateSamples(grid, camera, opt.stepVoxels, lod);
    // With levels the eye rays are counted band by band, far below the plain diagonal, so the
    // sea's reflected rays, which march level 0 alone across the grid, are no longer within
    // the plain estimate's margin: they are counted as well.
    if (opt.ocean && lod.levels && lod.levels->size() >= 2) work += estimateSamples(grid, camera, kReflectedStepFactor * opt.stepVoxels);
    return work;
}

} // namespace cloudbake::render
