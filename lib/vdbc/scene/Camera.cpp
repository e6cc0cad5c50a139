#include "vdbc/scene/Camera.h"

#include "vdbc/core/Exceptions.h"

#include <cmath>
#include <sstream>

namespace vdbc {

Camera::Camera(Projection proj, int width, int height, const Vec3d& eye, const Vec3d& forward,
               const Vec3d& up, double halfWidth)
    : mProjection(proj), mWidth(width), mHeight(height), mEye(eye), mHalfWidth(halfWidth)
{
    // Build an orthonormal frame: forward, right = forward x up, up' = right x forward
    mForward = forward.unitSafe();
    mRight = mForward.cross(up).unitSafe();
    mUp = mRight.cross(mForward).unitSafe();
}

WsRay Camera::ray(int x, int y) const
{
    const double halfHeight = mHalfWidth * double(mHeight) / double(mWidth);
    const double u = ((double(x) + 0.5) / double(mWidth) * 2.0 - 1.0) * mHalfWidth;
    const double v = (1.0 - (double(y) + 0.5) / double(mHeight) * 2.0) * halfHeight;
    if (mProjection == Projection::Orthographic) {
        return WsRay(mEye + mRight * u + mUp * v, mForward, 0.0);
    }
    const Vec3d dir = (mForward + mRight * u + mUp * v).unitSafe();
    return WsRay(mEye, dir, 0.0);
}

std::string Camera::describe() const
{
    std::ostringstream s;
    s.precision(17);
    s << (mProjection == Projection::Orthographic ? "orthographic" : "perspective") << " "
      << mWidth << "x" << mHeight << " eye " << mEye << " forward " << mForward << " up " << mUp
      << (mProjection == Projection::Orthographic ? " halfWidth " : " tanHalfFov ")
      << mHalfWidth;
    return s.str();
}

Camera makeCamera(const CameraSpec& spec, const Vec3d& wsMin, const Vec3d& wsMax)
{
    if (spec.width <= 0 || spec.height <= 0 || spec.width > 65536 || spec.height > 65536) {
        throw UsageError("resolution " + std::to_string(spec.width) + "x" +
                         std::to_string(spec.height) + " is invalid (1..65536 per side)");
    }
    if (spec.projection == Projection::Perspective &&
        !(spec.fovDegrees > 0.0 && spec.fovDegrees < 180.0)) {
        throw UsageError("--fov " + std::to_string(spec.fovDegrees) +
                         " is invalid: it must lie strictly between 0 and 180 degrees");
    }
    const Vec3d centre = (wsMin + wsMax) * 0.5;
    const double radius = std::max(0.5 * (wsMax - wsMin).length(), 1e-300);

    // Orientation: explicit eye/lookat, or the view direction through the box centre
    Vec3d forward;
    Vec3d eye;
    const bool placed = spec.eye.has_value();
    if (placed) {
        const Vec3d target = spec.lookat ? *spec.lookat : centre;
        forward = target - *spec.eye;
        if (forward.length() == 0.0) throw UsageError("--eye and --lookat are the same point");
    } else {
        forward = spec.viewDir;
        if (forward.length() == 0.0 || !std::isfinite(forward.length())) {
            throw UsageError("--view-dir must be a finite, non-zero vector");
        }
    }
    forward.normalize();
    Vec3d up = spec.up;
    if (up.length() == 0.0) throw UsageError("--up must be a non-zero vector");
    if (forward.cross(up.unitSafe()).length() < 1e-9) {
        // A view straight along the default up: pick another up, unless the user chose it
        if (placed || spec.up != Vec3d(0, 1, 0)) {
            throw UsageError("--up is parallel to the view direction");
        }
        up = Vec3d(0, 0, 1);
    }

    const double aspectMin = std::min(1.0, double(spec.height) / double(spec.width));
    if (spec.projection == Projection::Orthographic) {
        double halfWidth = spec.orthoWidth ? 0.5 * *spec.orthoWidth : radius / aspectMin;
        if (!(halfWidth > 0.0)) throw UsageError("--ortho-width must be positive");
        eye = placed ? *spec.eye : centre - forward * radius;
        return Camera(Projection::Orthographic, spec.width, spec.height, eye, forward, up,
                      halfWidth);
    }
    const double tanHalfX = std::tan(0.5 * spec.fovDegrees * M_PI / 180.0);
    const double tanHalfMin = tanHalfX * aspectMin;
    const double sinHalfMin = tanHalfMin / std::sqrt(1.0 + tanHalfMin * tanHalfMin);
    eye = placed ? *spec.eye : centre - forward * (radius / sinHalfMin);
    return Camera(Projection::Perspective, spec.width, spec.height, eye, forward, up, tanHalfX);
}

} // namespace vdbc
