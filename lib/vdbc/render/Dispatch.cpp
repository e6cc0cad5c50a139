/// The one runtime -> compile-time point: choose the variant of the spec, once per render
/// (the registrations: IntegratorImpl.h, withSampling() and withReconstruction()).
#include "vdbc/core/Exceptions.h"
#include "vdbc/render/IntegratorImpl.h"
#include "vdbc/render/WorkLimits.h"

namespace vdbc {

std::unique_ptr<SideIntegrator> makeSideIntegrator(const Volume& volume, const AlgorithmSpec& spec,
                                                   const Camera& camera,
                                                   const TransferFunction& tf,
                                                   const RenderSettings& given,
                                                   const SideIntegrator* sibling)
{
    checkSamplesPerRay(volume, spec, camera, given.maxSamplesPerRay);
    // The integrator computes only what the metric selection keeps
    RenderSettings settings = given;
    settings.integrator = effectiveIntegratorSettings(given);
    // The sibling's bricks, when it reads the same volume (the same box and budget)
    const std::shared_ptr<const BrickMap> shared =
        sibling && &sibling->volume() == &volume ? sibling->bricks() : nullptr;
    std::unique_ptr<SideIntegrator> integrator;
    switch (spec.sampling) {
    case Sampling::Regular:
    case Sampling::CellFace:
    case Sampling::ViewSlices:
    case Sampling::AxisSlices: {
        // A sampling strategy of the one ray integrator, with the spec's reconstruction
        const detail::IntegratorArgs args{volume, spec, camera, tf, settings, shared};
        integrator = detail::withSampling(args, [&](const auto& sampling) {
            return detail::makeForSampling(args, sampling);
        });
        break;
    }
    case Sampling::Splat:
        integrator = std::make_unique<detail::SplatIntegrator>(
            volume, camera, tf, settings, shared, SplatKernel{spec.radius, spec.sigma});
        break;
    case Sampling::Exact:
    case Sampling::PreIntegrated:
    case Sampling::Adaptive:
        integrator = detail::makeExactIntegrator(volume, spec, camera, tf, settings, shared);
        break;
    }
    if (!integrator) {
        throw UsageError("spec '" + spec.canonical() + "' is not a supported combination");
    }
    return integrator;
}

} // namespace vdbc
