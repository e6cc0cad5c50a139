/// @file CameraMatrices.h
/// @brief The camera as OpenEXR's standard matrices (worldToCamera, worldToNDC), in Imath's
/// convention: a point is a row vector multiplied on the left, p' = p * M (translation in the
/// last row), with the homogeneous divide of Imath::M44f::multVecMatrix.
///
/// Camera space (OpenEXR's definition, left-handed): origin at the camera's eye (orthographic:
/// the image plane's centre), +x = Camera::right(), +y = Camera::up(), +z = Camera::forward().
/// NDC (OpenEXR's definition, as RenderMan's): (0, 0) the upper-left and (1, 1) the lower-right
/// corner of the display window; the centre of pixel (x, y) is at ((x + 0.5) / width,
/// (y + 0.5) / height), the point every ray of that pixel passes through (Camera.h). The z of
/// NDC is the camera-space depth for orthographic cameras and 1 for perspective ones
/// (OpenEXR discards it).
#pragma once

#include "vdbc/scene/Camera.h"

#include <Imath/ImathMatrix.h>

namespace vdbc {

Imath::M44d worldToCameraMatrix(const Camera& camera);
Imath::M44d worldToNDCMatrix(const Camera& camera);

} // namespace vdbc
