/// @file Camera.h
/// @brief Pixel -> world-space ray, orthographic (the paper's setting) or perspective.
///
/// Pixel convention: pixel (x, y) has x = column from the left, y = row from the top, and its
/// ray passes through the pixel's centre (x + 0.5, y + 0.5). One ray per pixel, no jitter.
/// Screen coordinates: u = ((x + 0.5) / width * 2 - 1) * halfWidth, v = (1 - (y + 0.5) /
/// height * 2) * halfHeight, with halfHeight = halfWidth * height / width.
///
/// Orthographic: every ray starts on the image plane through the eye, at eye + u*right + v*up,
/// with direction `forward`; halfWidth is in world units. Perspective: every ray starts at the
/// eye and goes through the point forward + u*right + v*up, halfWidth = tan(fov/2) where fov is
/// the horizontal field of view. Ray directions are unit length in world space, so ray times
/// are world distances from the eye (orthographic: from the image plane).
#pragma once

#include <openvdb/openvdb.h>
#include <openvdb/math/Ray.h>

#include <optional>
#include <string>

namespace vdbc {

using Vec3d = openvdb::Vec3d;
using WsRay = openvdb::math::Ray<double>;

enum class Projection { Orthographic, Perspective };

/// What the user asked for; resolved against the scene bounds by makeCamera().
struct CameraSpec
{
    Projection projection = Projection::Orthographic;
    int width = 512;
    int height = 512;
    Vec3d viewDir{0.0, 0.0, -1.0};        ///< used when eye/lookat are not given
    std::optional<Vec3d> eye;             ///< explicit placement: eye, lookat (and up)
    std::optional<Vec3d> lookat;
    Vec3d up{0.0, 1.0, 0.0};
    double fovDegrees = 30.0;             ///< perspective, horizontal
    std::optional<double> orthoWidth;     ///< orthographic image width in world units
};

class Camera
{
public:
    Camera() = default;
    Camera(Projection proj, int width, int height, const Vec3d& eye, const Vec3d& forward,
           const Vec3d& up, double halfWidth);

    /// The ray through the centre of pixel (x, y); direction unit length.
    WsRay ray(int x, int y) const;

    Projection projection() const { return mProjection; }
    int width() const { return mWidth; }
    int height() const { return mHeight; }
    const Vec3d& eye() const { return mEye; }
    const Vec3d& forward() const { return mForward; }
    const Vec3d& right() const { return mRight; }
    const Vec3d& up() const { return mUp; }
    double halfWidth() const { return mHalfWidth; }
    std::string describe() const;

private:
    Projection mProjection = Projection::Orthographic;
    int mWidth = 0, mHeight = 0;
    Vec3d mEye{0.0}, mForward{0, 0, -1}, mRight{1, 0, 0}, mUp{0, 1, 0};
    double mHalfWidth = 1.0;
};

/// Resolve @a spec against the world-space bounds [wsMin, wsMax] of the scene (the union of
/// the compared volumes' domains). Automatic framing (no eye given): look at the box centre
/// along viewDir; the bounding sphere of the box (radius r) fits the image's shorter side;
/// orthographic: the image plane lies at distance r before the centre; perspective: the eye is
/// at distance r / sin(fov_min / 2) from the centre, fov_min being the smaller field of view.
/// @throw UsageError for a zero view direction, up parallel to the view, bad resolution/fov.
Camera makeCamera(const CameraSpec& spec, const Vec3d& wsMin, const Vec3d& wsMax);

} // namespace vdbc
