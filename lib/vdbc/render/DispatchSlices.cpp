// Instantiations for the slice samplings (3D texture, shear-warp).
#include "vdbc/render/IntegratorImpl.h"

#include <cmath>

namespace vdbc {
namespace detail {

std::unique_ptr<SideIntegrator> makeSliceIntegrator(const Volume& volume,
                                                    const AlgorithmSpec& spec,
                                                    const Camera& camera,
                                                    const TransferFunction& tf,
                                                    const RenderSettings& settings,
                                                    const SharedBricks& shared)
{
    const openvdb::math::MapBase& map = *volume.grid->transform().baseMap();
    // The view direction in index space
    const Vec3d isForward = map.applyInverseJacobian(camera.forward());
    if (spec.sampling == Sampling::AxisSlices) {
        // Shear-warp's principal axis: the volume axis most parallel to the view direction
        int axis = 0;
        for (int a = 1; a < 3; ++a) {
            if (std::abs(isForward[a]) > std::abs(isForward[axis])) axis = a;
        }
        return makeForSampling(volume, spec, camera, tf, settings, shared, AxisSliceSampling{axis});
    }

    // View-aligned planes: world plane forward . x = c, in index space n . x = c - forward . b
    // with n = J^T forward (J the linear part of the map, b its translation)
    Vec3d n;
    for (int a = 0; a < 3; ++a) {
        Vec3d e(0.0);
        e[a] = 1.0;
        n[a] = camera.forward().dot(map.applyJacobian(e));
    }
    // The first plane passes through the domain corner nearest to the eye (smallest n . x)
    const Vec3d lo = volume.isBBox.min().asVec3d(), hi = volume.isBBox.max().asVec3d();
    double c0 = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 8; ++i) {
        const Vec3d c((i & 1) ? hi[0] : lo[0], (i & 2) ? hi[1] : lo[1], (i & 4) ? hi[2] : lo[2]);
        c0 = std::min(c0, n.dot(c));
    }
    // Spacing: `step` voxels along the view direction (or `step` world units), in world units
    const double spacing =
        spec.stepUnits == StepUnits::World ? spec.step : spec.step / isForward.length();
    return makeForSampling(volume, spec, camera, tf, settings, shared,
                           ViewSliceSampling{n, c0, spacing});
}

} // namespace detail
} // namespace vdbc
