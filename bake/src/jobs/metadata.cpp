// The metadata of one baked grid (metadata.h).
#include "jobs/metadata.h"

#include <algorithm>
#include <array>
#include <vector>

namespace cloudbake::bake {
namespace {

// The metadata's instance boxes: the union of each instance's ellipsoid boxes, in instance
// order (an instance whose ellipsoids have all shrunk away at this frame has none).
std::vector<std::array<double, 6>> instanceBoxes(const DensityField& field, size_t instances)
{
    std::vector<std::array<double, 6>> boxes(instances, {1e300, 1e300, 1e300, -1e300, -1e300, -1e300});
    for (const FieldEllipsoid& fe : field.ellipsoids()) {
        auto& b = boxes[fe.instanceIndex];
        const double lo[3] = {fe.boxMin.x, fe.boxMin.y, fe.boxMin.z}, hi[3] = {fe.boxMax.x, fe.boxMax.y, fe.boxMax.z};
        for (int a = 0; a < 3; ++a) {
            b[size_t(a)] = std::min(b[size_t(a)], lo[a]);
            b[size_t(a) + 3] = std::max(b[size_t(a) + 3], hi[a]);
        }
    }
    std::vector<std::array<double, 6>> out;
    for (const auto& b : boxes)
        if (b[0] <= b[3]) out.push_back(b);
    return out;
}

} // namespace

GridMetadata gridMetadata(const BakeInput& input, const InstanceOptions& opt, const DensityField& field,
                          size_t instanceCount, double voxelSize, int64_t frame, const FrameTime& time, double fps)
{
    GridMetadata meta;
    meta.name = input.name();
    meta.source = input.text;
    meta.sourceKind = input.kindName();
    meta.seed = variationSeedOf(input, opt);
    meta.noiseSeed = input.kind == InputKind::Template ? input.tmpl.noise.seed : -1;
    meta.voxelSize = voxelSize;
    meta.instanceBoxes = instanceBoxes(field, instanceCount);
    meta.frame = frame;
    meta.time = time.t;
    meta.fps = fps;
    return meta;
}

} // namespace cloudbake::bake
