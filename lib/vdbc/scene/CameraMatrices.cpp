/// @file CameraMatrices.cpp
/// @brief worldToCamera and worldToNDC of a Camera (CameraMatrices.h).

#include "vdbc/scene/CameraMatrices.h"

namespace vdbc {

Imath::M44d worldToCameraMatrix(const Camera& camera)
{
    const Vec3d axes[3] = {camera.right(), camera.up(), camera.forward()};
    Imath::M44d m; // identity
    for (int j = 0; j < 3; ++j) {
        for (int i = 0; i < 3; ++i) m[i][j] = axes[j][i];
        m[3][j] = -camera.eye().dot(axes[j]);
    }
    return m;
}

Imath::M44d worldToNDCMatrix(const Camera& camera)
{
    const double hw = camera.halfWidth();
    const double hh = hw * double(camera.height()) / double(camera.width());
    // Camera space -> NDC: x_ndc = 0.5 + 0.5 x / hw, y_ndc = 0.5 - 0.5 y / hh, orthographic;
    // perspective divides x and y by the depth z first (w = z)
    Imath::M44d p(0.0, 0.0, 0.0, 0.0, //
                  0.0, 0.0, 0.0, 0.0, //
                  0.0, 0.0, 0.0, 0.0, //
                  0.0, 0.0, 0.0, 0.0);
    p[0][0] = 0.5 / hw;
    p[1][1] = -0.5 / hh;
    p[2][2] = 1.0;
    if (camera.projection() == Projection::Perspective) {
        p[2][0] = 0.5;
        p[2][1] = 0.5;
        p[2][3] = 1.0;
    } else {
        p[3][0] = 0.5;
        p[3][1] = 0.5;
        p[3][3] = 1.0;
    }
    return worldToCameraMatrix(camera) * p;
}

} // namespace vdbc
