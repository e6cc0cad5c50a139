// Instantiations for the ray-casting samplings (regular steps, cell faces).
#include "vdbc/render/IntegratorImpl.h"

namespace vdbc {
namespace detail {

std::unique_ptr<SideIntegrator> makeRayCastIntegrator(const Volume& volume,
                                                      const AlgorithmSpec& spec,
                                                      const Camera& camera,
                                                      const TransferFunction& tf,
                                                      const RenderSettings& settings,
                                                      const SharedBricks& shared)
{
    if (spec.sampling == Sampling::Regular) {
        return makeForSampling(volume, spec, camera, tf, settings, shared, RegularSampling{spec.step, spec.stepUnits == StepUnits::World});
    }
    return makeForSampling(volume, spec, camera, tf, settings, shared, CellFaceSampling{});
}

} // namespace detail
} // namespace vdbc
