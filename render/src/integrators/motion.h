// integrators/motion.h (private to render/src) — motion blur from a velocity grid: the density
// looked up where the point was at the ray's time (cloudrender --shutter).
//
// A ray carries a time t in seconds from the frame's instant (Ray::time, drawn per pixel and
// ray by render_image.cpp over the shutter interval, centred on the frame as Blender's
// default). At a sample p the density is the frame's density at the point advected back,
//     ρ(p, t) ≈ ρ(p − v(p)·t, 0),
// one fixed-point (first-order semi-Lagrangian) step with the velocity v sampled trilinearly at
// p, as Cycles and Arnold do. The light (sun pass, scatter field) stays at the frame's
// instant. The velocity is active where the density is (velocity_field.h), so a cloud is
// smeared within the volume its frame occupies, as in Cycles.
#pragma once

#include "cloudbake/render/marcher.h"
#include "integrators/traversal.h"
#include "volume/velocity_field.h"

#include <memory>

namespace cloudbake::render {

// The density lookup of one march: the frame's density, or with motion blur and a ray time
// ≠ 0 the density at p − v(p)·t. One per Marcher (it holds accessors).
class DensityLookup {
public:
    DensityLookup(GridSampler& density, const MotionBlur& motion) : mDensity(density)
    {
        if (!motion.velocity) return;
        for (int a = 0; a < 3; ++a) mVelocity[a] = std::make_unique<GridSampler>(motion.velocity->component[a]);
        mWorldToIndex = density.d.worldToIndex;
    }

    // The ray's time in seconds (0: the frame itself, the lookup is the density's own).
    void setTime(double seconds) { mTime = mVelocity[0] ? seconds : 0.0; }
    // Whether a lookup moves at all (else the caller samples the density directly).
    bool moving() const { return mTime != 0.0; }

    float sample(const double p[3])
    {
        if (mTime == 0.0) return mDensity.sample(p);
        const Vec3 v{mVelocity[0]->sample(p), mVelocity[1]->sample(p), mVelocity[2]->sample(p)};
        const Vec3 d = mWorldToIndex.applyLinear(v) * mTime;  // world m/s → index units moved
        const double q[3] = {p[0] - d.x, p[1] - d.y, p[2] - d.z};
        return mDensity.sample(q);
    }

private:
    GridSampler& mDensity;
    std::unique_ptr<GridSampler> mVelocity[3];
    Affine mWorldToIndex;
    double mTime = 0.0;
};

} // namespace cloudbake::render
