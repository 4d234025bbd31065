// cloudbake/render/camera.h — a pinhole camera in the VDB's y-up world coordinates.
//
// The camera flags (docs/FORMATS.md): --res WxH, --camera X,Y,Z, --look-at X,Y,Z, --up X,Y,Z
// (default 0,1,0), --fov DEG = the vertical field of view. Right-handed: the image's
// x axis is forward × up. Rays go through pixel centres; pixel (0,0) is the top left.
#pragma once

#include "cloudbake/format/scene.h"
#include "cloudbake/vecmath.h"

#include <optional>
#include <string>

namespace cloudbake::render {

// What the user asked for (scene file `camera`, flags); anything unset is filled by frameCamera().
using CameraSpec = format::CameraSettings;

struct Ray {
    Vec3 origin;
    Vec3 dir;  // unit length
    double time = 0.0;  // seconds from the frame's instant (motion blur, marcher.h); 0: the frame
};

class Camera {
public:
    // Throws Error(Usage) naming the flag when the view is degenerate (look-at equal to
    // the position, up parallel to the view direction, fov outside (0, 180)).
    Camera(const Vec3& position, const Vec3& lookAt, const Vec3& up, double fovDeg, int width, int height);

    Ray ray(double px, double py) const;  // px, py in pixels from the top-left corner

    const Vec3& position() const { return mPos; }
    const Vec3& lookAt() const { return mLookAt; }
    const Vec3& forward() const { return mForward; }
    const Vec3& right() const { return mRight; }
    const Vec3& up() const { return mUp; }      // orthonormalized
    const Vec3& upHint() const { return mUpHint; }  // as given
    double fovDeg() const { return mFovDeg; }
    // Horizontal field of view for this aspect ratio (POV-Ray's `angle`).
    double horizontalFovDeg() const;
    int width() const { return mWidth; }
    int height() const { return mHeight; }

private:
    Vec3 mPos, mLookAt, mUpHint, mForward, mRight, mUp;
    double mFovDeg;
    double mTanHalf;
    int mWidth, mHeight;
};

// Complete a CameraSpec: without a position, look at the box's centre from the +z side
// at the distance where the box (with a 10% margin) fills the frame; without look-at,
// look at the box's centre (or along -z when the box is empty).
Camera frameCamera(const CameraSpec& spec, const BBox3& worldBox);

struct ImageSize {
    int width = 0, height = 0;
};

// The one check of an image size, before anything is allocated: whole numbers (else
// Error(Usage)), sides in 1..kMaxImageSide, w·h < 2^32 and the image within half the
// machine's memory (else Error(Limit), with the size in the message).
ImageSize checkImageSize(double width, double height);

} // namespace cloudbake::render
