/// @file WorkLimits.cpp
/// @brief samplesPerRayBound(), checkSamplesPerRay().

#include "vdbc/render/WorkLimits.h"

#include "vdbc/core/Exceptions.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace vdbc {

double samplesPerRayBound(const Volume& volume, const AlgorithmSpec& spec, const Camera& camera)
{
    const openvdb::Vec3d lo = volume.isBBox.min().asVec3d(), hi = volume.isBBox.max().asVec3d();
    const openvdb::Vec3d d = hi - lo;
    const double maxD = std::max({d[0], d[1], d[2]});
    switch (spec.sampling) {
    case Sampling::Regular:
        if (!(spec.step > 0.0)) return std::numeric_limits<double>::infinity();
        return d.length() / spec.step + 2.0;
    case Sampling::CellFace: return d[0] + d[1] + d[2] + 2.0;
    case Sampling::PreIntegrated:
        if (!(spec.step > 0.0)) return std::numeric_limits<double>::infinity();
        return d.length() / spec.step + 2.0;
    // ref: pieces of the cells crossed, each split at the transfer function's control points;
    // adaptive: at most 64 segments a cell (AdaptiveSampling.h). The work per piece is bounded
    // by the integrator itself (ExactIntegrator.h's panel limit).
    case Sampling::Exact:
    case Sampling::Adaptive: return 64.0 * (d[0] + d[1] + d[2] + 2.0);
    case Sampling::AxisSlices: return maxD + 2.0;
    case Sampling::ViewSlices: {
        if (!(spec.step > 0.0)) return std::numeric_limits<double>::infinity();
        const openvdb::math::MapBase& map = *volume.grid->transform().baseMap();
        const openvdb::Vec3d isForward = map.applyInverseJacobian(camera.forward());
        const double spacing = spec.step / isForward.length(); // as DispatchSlices.cpp
        double extent = 0.0;
        for (int a = 0; a < 3; ++a) {
            openvdb::Vec3d e(0.0);
            e[a] = 1.0;
            extent += std::abs(camera.forward().dot(map.applyJacobian(e))) * d[a];
        }
        return extent / spacing + 2.0;
    }
    case Sampling::Splat: {
        const double side = 2.0 * std::sqrt(3.0) * spec.radius + 2.0;
        return (maxD + 1.0) * side * side;
    }
    }
    return std::numeric_limits<double>::infinity();
}

void checkSamplesPerRay(const Volume& volume, const AlgorithmSpec& spec, const Camera& camera,
                        uint64_t maxSamplesPerRay)
{
    const double bound = samplesPerRayBound(volume, spec, camera);
    if (std::isfinite(bound) && (maxSamplesPerRay == 0 || bound <= double(maxSamplesPerRay))) return;
    std::ostringstream s;
    s.precision(6);
    s << "spec '" << spec.canonical() << "' would take up to " << bound
      << (spec.sampling == Sampling::Splat ? " voxel visits (its splat footprint)" : " samples")
      << " per ray through '" << volume.path << "', more than the limit of " << maxSamplesPerRay
      << " (raise it with --max-samples-per-ray N, or use a larger "
      << (spec.sampling == Sampling::Splat ? "volume voxel or a smaller radius" : "step") << ")";
    throw UsageError(s.str());
}

} // namespace vdbc
