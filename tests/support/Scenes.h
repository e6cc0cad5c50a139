/// @file Scenes.h
/// @brief Analytic test volumes with closed-form answers, built in memory.
#pragma once

#include <vdbc/scene/Camera.h>
#include <vdbc/scene/TransferFunction.h>
#include <vdbc/io/VolumeLoader.h>

#include <cmath>

#include <functional>
#include <vector>

namespace vdbc {
namespace test {

/// A dense N0 x N1 x N2 volume with value f(i, j, k) at voxel (i, j, k), voxel size @a vs.
inline vdbc::Volume denseVolume(int n0, int n1, int n2,
                                const std::function<float(int, int, int)>& f, double vs = 1.0,
                                std::array<double, 3> origin = {0, 0, 0})
{
    std::vector<float> v(size_t(n0) * n1 * n2);
    for (int k = 0; k < n2; ++k)
        for (int j = 0; j < n1; ++j)
            for (int i = 0; i < n0; ++i) v[(size_t(k) * n1 + j) * n0 + i] = f(i, j, k);
    return vdbc::volumeFromDense(v.data(), {n0, n1, n2}, {vs, vs, vs}, origin,
                                 vdbc::NanPolicy::Error, "memory", "raw", "f32");
}

/// Constant value @a c in an N^3 box.
inline vdbc::Volume constantBox(int n, float c, double vs = 1.0)
{
    return denseVolume(n, n, n, [c](int, int, int) { return c; }, vs);
}

} // namespace test
} // namespace vdbc

namespace vdbc {
namespace test {

/// A volume whose domain is [0, n-1]^3 (voxel size 1, index = world) but whose grid also holds
/// a halo of @a halo voxels around it with the same formula, so that reconstructions with wide
/// stencils (quadratic, cubic) see the formula, not the background, near the domain's faces.
inline vdbc::Volume haloVolume(int n, int halo, const std::function<float(int, int, int)>& f)
{
    const int m = n + 2 * halo;
    vdbc::Volume v = denseVolume(
        m, m, m, [&](int i, int j, int k) { return f(i - halo, j - halo, k - halo); }, 1.0,
        {double(-halo), double(-halo), double(-halo)});
    v.isBBox = openvdb::CoordBBox(openvdb::Coord(halo), openvdb::Coord(halo + n - 1));
    return v;
}

} // namespace test
} // namespace vdbc

namespace vdbc {
namespace test {

/// rgb = a = u: the transfer function under which classification commutes with interpolation.
inline vdbc::TransferFunction linearTf()
{
    return vdbc::TransferFunction({{0.0f, {0, 0, 0, 0}}, {1.0f, {1, 1, 1, 1}}}, "linear");
}

/// Looking down -z at the domain [0, n-1]^3 from z = n + 10, res x res pixels whose rays all
/// pass through the interior of its x-y face (orthographic width, or the field of view, 0.8 of
/// the face).
inline vdbc::Camera downZ(int n, int res = 8,
                          vdbc::Projection proj = vdbc::Projection::Orthographic)
{
    const double half = 0.5 * (n - 1);
    vdbc::CameraSpec spec;
    spec.projection = proj;
    spec.width = spec.height = res;
    spec.eye = vdbc::Vec3d(half, half, n + 10.0);
    spec.lookat = vdbc::Vec3d(half, half, 0.0);
    spec.orthoWidth = 0.8 * (n - 1);
    spec.fovDegrees = 2.0 * std::atan(0.4 * (n - 1) / (n + 10.0 - (n - 1))) * 180.0 / M_PI;
    return vdbc::makeCamera(spec, vdbc::Vec3d(0.0), vdbc::Vec3d(n - 1.0));
}

} // namespace test
} // namespace vdbc
