#include "cloudbake/render/camera.h"

#include "cloudbake/error.h"
#include "cloudbake/strings.h"
#include "cloudbake/system.h"

#include <cmath>
#include <cstdint>

namespace cloudbake::render {

namespace {
constexpr double kPi = 3.14159265358979323846;
std::string fmt(const Vec3& v)
{
    char buf[96];
    std::snprintf(buf, sizeof buf, "%g,%g,%g", v.x, v.y, v.z);
    return buf;
}
} // namespace

Camera::Camera(const Vec3& position, const Vec3& lookAt, const Vec3& up, double fovDeg, int width, int height)
    : mPos(position), mLookAt(lookAt), mUpHint(up), mFovDeg(fovDeg), mWidth(width), mHeight(height)
{
    if (!isFinite(position)) throwUsage("--camera " + fmt(position) + ": expected finite numbers");
    if (!isFinite(lookAt)) throwUsage("--look-at " + fmt(lookAt) + ": expected finite numbers");
    if (!isFinite(up) || length(up) == 0) throwUsage("--up " + fmt(up) + ": expected a non-zero vector");
    if (!(fovDeg > 0 && fovDeg < 180)) throwUsage("--fov " + std::to_string(fovDeg) + ": expected degrees in (0, 180)");
    const Vec3 view = lookAt - position;
    if (!(length(view) > 0)) throwUsage("--look-at " + fmt(lookAt) + " equals --camera: expected a point the camera looks at");
    mForward = normalize(view);
    const Vec3 side = cross(mForward, normalize(up));
    if (!(length(side) > 1e-9)) throwUsage("--up " + fmt(up) + " is parallel to the view direction: expected another up vector");
    mRight = normalize(side);
    mUp = cross(mRight, mForward);
    mTanHalf = std::tan(fovDeg * kPi / 360.0);
}

double Camera::horizontalFovDeg() const
{
    const double aspect = double(mWidth) / double(mHeight);
    return 2.0 * std::atan(mTanHalf * aspect) * 180.0 / kPi;
}

Ray Camera::ray(double px, double py) const
{
    // Screen coordinates in [-1, 1] vertically (y up), scaled by the aspect horizontally.
    const double aspect = double(mWidth) / double(mHeight);
    const double sx = (2.0 * px / mWidth - 1.0) * mTanHalf * aspect;
    const double sy = (1.0 - 2.0 * py / mHeight) * mTanHalf;
    return {mPos, normalize(mForward + mRight * sx + mUp * sy)};
}

Camera frameCamera(const CameraSpec& spec, const BBox3& box)
{
    checkImageSize(spec.width, spec.height);
    const Vec3 center = box.empty() ? Vec3{0, 0, 0} : box.center();
    Vec3 lookAt = spec.lookAt ? *spec.lookAt : center;
    Vec3 position;
    if (spec.position) {
        position = *spec.position;
        if (!spec.lookAt && box.empty()) lookAt = position - Vec3{0, 0, 1};
    } else {
        // Frame the box from +z: the box's x/y extent (with a 10% margin) must fit both the
        // vertical fov and the horizontal one; the distance is measured to the box's front face.
        const double tanHalf = std::tan(spec.fovDeg * kPi / 360.0);
        const double aspect = double(spec.width) / double(spec.height);
        const Vec3 ext = box.empty() ? Vec3{1, 1, 1} : box.extent();
        const double halfH = 0.55 * ext.y, halfW = 0.55 * ext.x;
        double dist = std::max(halfH / tanHalf, halfW / (tanHalf * aspect));
        if (!(dist > 0)) dist = 1.0;
        position = Vec3{lookAt.x, lookAt.y, (box.empty() ? center.z : box.max.z) + dist};
    }
    return Camera(position, lookAt, spec.up, spec.fovDeg, spec.width, spec.height);
}

ImageSize checkImageSize(double w, double h)
{
    const std::string size = formatNumber(w) + "x" + formatNumber(h);
    if (!(w == std::floor(w) && h == std::floor(h))) throwUsage("--res " + size + ": expected whole pixel counts");
    if (!(w >= 1 && h >= 1)) throwUsage("--res " + size + ": expected a size of at least 1x1");
    if (w > kMaxImageSide || h > kMaxImageSide)
        throwLimit("--res " + size + ": an image side may be at most " + std::to_string(kMaxImageSide) + " pixels");
    const int width = int(w), height = int(h);
    if (uint64_t(width) * uint64_t(height) >= (uint64_t(1) << 32))
        throwLimit("--res " + size + ": " + std::to_string(uint64_t(width) * uint64_t(height)) + " pixels overflow 32 bits");
    // The float RGBA image plus the 8-bit or half copy written out.
    const double bytes = double(width) * double(height) * (4 * sizeof(float) + 8);
    const uint64_t mem = physicalMemoryBytes();
    if (mem && bytes > double(mem) / 2)
        throwLimit("--res " + size + ": the image needs " + formatBytes(bytes) + ", more than half of this machine's " + formatBytes(double(mem)));
    return {width, height};
}

} // namespace cloudbake::render
