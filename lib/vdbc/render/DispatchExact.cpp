// The variants integrated against the continuous model: the exact reference `ref`
// (ExactIntegrator.h), pre-integrated classification `preint` (PreIntegrated.h) and adaptive
// sampling `adaptive` (AdaptiveSampling.h), as SideIntegrators.
#include "vdbc/integrate/AdaptiveSampling.h"
#include "vdbc/integrate/ExactIntegrator.h"
#include "vdbc/integrate/PreIntegrated.h"
#include "vdbc/render/IntegratorImpl.h"

#include <cmath>
#include <optional>

namespace vdbc {
namespace detail {

namespace {

/// What the three share: the transfer function in double precision (ExactTransfer). `ref` and
/// `adaptive` skip transparent cells themselves; `preint`, whose samples are regular's, asks
/// for regular's skipping structure (@a skip).
class ModelIntegratorBase : public IntegratorBase
{
public:
    ModelIntegratorBase(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                        const RenderSettings& settings, const SharedBricks& shared,
                        const std::optional<SkipRequest>& skip = std::nullopt)
        : IntegratorBase(volume, camera, tf, settings, shared, skip)
        , mTf(tf, double(mClassify.lo), double(mClassify.invRange))
    {
    }

    struct ModelTask : AccessorTask
    {
        using AccessorTask::AccessorTask;
        std::vector<ExactCell> cells;
    };

    std::unique_ptr<Task> makeTask() const override
    {
        return std::make_unique<ModelTask>(mVolume.grid->tree(), mSkip.get(), mBricks.get(),
                                           mSettings.simd);
    }

protected:
    ExactTransfer mTf;
};

class ExactIntegrator final : public ModelIntegratorBase
{
public:
    ExactIntegrator(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                    const RenderSettings& settings, const SharedBricks& shared, double tol)
        : ModelIntegratorBase(volume, camera, tf, settings, shared), mTol(tol)
    {
    }

    void integrate(Task& task, int x, int y, RayRecord& rec,
                   std::vector<RaySample>* record) const override
    {
        clipAndIntegrate(task, x, y, record,
                         [&](AccessorTask& t, const IsRay& ray, double t0, double t1) {
            integrateExactRay(ray, t0, t1, t.bricked, mVolume.isBBox, mTf, mSettings, mTol, rec,
                              record, static_cast<ModelTask&>(t).cells);
        });
    }

private:
    double mTol;
};

class PreIntegratedIntegrator final : public ModelIntegratorBase
{
public:
    /// The table is for the regular segment length: step voxels along the ray, world
    /// step / |isDir| (uniform voxels: step times the voxel size, whatever the direction).
    /// Skipping as `regular` with trilinear data interpolation asks for it (TypedIntegrator):
    /// the samples are regular's positions and read only their cell, and a linear value
    /// between two samples of a transparent interval stays in it
    PreIntegratedIntegrator(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                            const RenderSettings& settings, const SharedBricks& shared,
                            double step)
        : ModelIntegratorBase(volume, camera, tf, settings, shared,
                              SkipRequest{TrilinearRecon::kReach, true, true})
        , mSampling{step}
        , mTable(mTf, step / isRay(camera.width() / 2, camera.height() / 2).dir.length(),
                 mSettings.opacityUnit)
    {
    }

    void integrate(Task& task, int x, int y, RayRecord& rec,
                   std::vector<RaySample>* record) const override
    {
        clipAndIntegrate(task, x, y, record,
                         [&](AccessorTask& t, const IsRay& ray, double t0, double t1) {
            integratePreIntegratedRay(ray, t0, t1, mSampling, t.bricked, mClassify, mTf, mTable,
                                      mSettings, t.buffer, record, rec, findGaps(t, ray, t0, t1));
        });
    }

private:
    RegularSampling mSampling;
    PreIntegrationTable mTable;
};

class AdaptiveIntegrator final : public ModelIntegratorBase
{
public:
    AdaptiveIntegrator(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                       const RenderSettings& settings, const SharedBricks& shared, double err)
        : ModelIntegratorBase(volume, camera, tf, settings, shared), mErr(err)
    {
    }

    void integrate(Task& task, int x, int y, RayRecord& rec,
                   std::vector<RaySample>* record) const override
    {
        clipAndIntegrate(task, x, y, record,
                         [&](AccessorTask& t, const IsRay& ray, double t0, double t1) {
            using Acc = std::decay_t<decltype(t.bricked)>;
            AdaptiveSampling<Acc> sampling;
            sampling.acc = &t.bricked;
            sampling.tf = &mTf;
            sampling.domain = mVolume.isBBox;
            sampling.err = mErr;
            sampling.invUnit = 1.0 / mSettings.opacityUnit;
            integrateRay<AdaptiveSampling<Acc>, Evaluator<TrilinearRecon, ValueMode::Data>>(
                ray, t0, t1, sampling, t.bricked, mClassify, mSettings, t.buffer, record, rec);
        });
    }

private:
    double mErr;
};

} // namespace

std::unique_ptr<SideIntegrator> makeExactIntegrator(const Volume& volume, const AlgorithmSpec& spec,
                                                    const Camera& camera,
                                                    const TransferFunction& tf,
                                                    const RenderSettings& settings,
                                                    const SharedBricks& shared)
{
    switch (spec.sampling) {
    case Sampling::Exact:
        return std::make_unique<ExactIntegrator>(volume, camera, tf, settings, shared, spec.tol);
    case Sampling::PreIntegrated:
        return std::make_unique<PreIntegratedIntegrator>(volume, camera, tf, settings, shared,
                                                         spec.step);
    case Sampling::Adaptive:
        return std::make_unique<AdaptiveIntegrator>(volume, camera, tf, settings, shared, spec.err);
    default: return nullptr;
    }
}

} // namespace detail
} // namespace vdbc
