/// @file IntegratorImpl.h
/// @brief Internal to Dispatch*.cpp: the concrete SideIntegrator types.
///
/// TypedIntegrator<SamplingT, EvaluatorT> binds a sampling strategy and an evaluator
/// (reconstruction + value mode) to a volume and a camera; SplatIntegrator does the same for
/// splatting. Each Task owns an unregistered (unsafe) tree accessor, which is cheap to create
/// and must never be shared between threads.
#pragma once

#include "Render.h"
#include "RayIntegrator.h"

#include <memory>

namespace vdbc {
namespace detail {

using ConstAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, /*IsSafe=*/false>;

/// What every concrete integrator shares: the volume, the camera, the classifier, the domain.
class IntegratorBase : public SideIntegrator
{
public:
    IntegratorBase(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                   const RenderSettings& settings)
        : mVolume(volume)
        , mCamera(camera)
        , mMap(volume.grid->transform().baseMap())
        , mClassify{&tf, settings.rangeLo, 1.0f / (settings.rangeHi - settings.rangeLo)}
        , mSettings(settings.integrator)
        , mIsLo(volume.isBBox.min().asVec3d())
        , mIsHi(volume.isBBox.max().asVec3d())
    {
    }

    struct AccessorTask : Task
    {
        explicit AccessorTask(const openvdb::FloatTree& tree) : acc(tree) {}
        ConstAccessor acc;
        std::vector<RaySample> buffer;
    };

    std::unique_ptr<Task> makeTask() const override
    {
        return std::make_unique<AccessorTask>(mVolume.grid->tree());
    }

    const Volume& volume() const override { return mVolume; }

    /// The ray through pixel (x, y) in index space, same t as in world space.
    IsRay isRay(int x, int y) const
    {
        const WsRay wsRay = mCamera.ray(x, y);
        return IsRay{mMap->applyInverseMap(wsRay.eye()), mMap->applyInverseJacobian(wsRay.dir())};
    }

    Vec3d isPosition(int x, int y, double t) const override { return isRay(x, y).pos(t); }

protected:
    const Volume& mVolume;
    const Camera& mCamera;
    openvdb::math::MapBase::ConstPtr mMap;
    Classifier mClassify;
    IntegratorSettings mSettings;
    Vec3d mIsLo, mIsHi;
};

template<class SamplingT, class EvaluatorT>
class TypedIntegrator final : public IntegratorBase
{
public:
    TypedIntegrator(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                    const RenderSettings& settings, const SamplingT& sampling)
        : IntegratorBase(volume, camera, tf, settings), mSampling(sampling)
    {
    }

    void integrate(Task& task, int x, int y, RayRecord& rec,
                   std::vector<RaySample>* record) const override
    {
        auto& t = static_cast<AccessorTask&>(task);
        const IsRay ray = isRay(x, y);
        double t0, t1;
        if (clipToBox(ray, mIsLo, mIsHi, t0, t1)) {
            integrateRay<SamplingT, EvaluatorT>(ray, t0, t1, mSampling, t.acc, mClassify,
                                                mSettings, t.buffer, record, rec);
        } else if (record) {
            record->clear();
        }
    }

private:
    SamplingT mSampling;
};

class SplatIntegrator final : public IntegratorBase
{
public:
    SplatIntegrator(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                    const RenderSettings& settings, const SplatKernel& kernel)
        : IntegratorBase(volume, camera, tf, settings), mKernel(kernel)
    {
    }

    void integrate(Task& task, int x, int y, RayRecord& rec,
                   std::vector<RaySample>* record) const override
    {
        auto& t = static_cast<AccessorTask&>(task);
        const IsRay ray = isRay(x, y);
        double t0, t1;
        if (clipToBox(ray, mIsLo, mIsHi, t0, t1)) {
            integrateSplatRay(ray, t0, t1, mKernel, mVolume.isBBox, t.acc, mClassify, mSettings,
                              t.buffer, record, rec);
        } else if (record) {
            record->clear();
        }
    }

private:
    SplatKernel mKernel;
};

/// The reconstruction x value-mode switch for one sampling strategy.
template<class SamplingT>
std::unique_ptr<SideIntegrator> makeForSampling(const Volume& volume, const AlgorithmSpec& spec,
                                                const Camera& camera, const TransferFunction& tf,
                                                const RenderSettings& settings,
                                                const SamplingT& sampling)
{
    auto make = [&](auto recon) -> std::unique_ptr<SideIntegrator> {
        using R = decltype(recon);
        if (spec.value == ValueInterp::Data) {
            return std::make_unique<TypedIntegrator<SamplingT, Evaluator<R, ValueMode::Data>>>(
                volume, camera, tf, settings, sampling);
        }
        if (spec.opacityWeighted) {
            return std::make_unique<
                TypedIntegrator<SamplingT, Evaluator<R, ValueMode::ColorWeighted>>>(
                volume, camera, tf, settings, sampling);
        }
        return std::make_unique<TypedIntegrator<SamplingT, Evaluator<R, ValueMode::Color>>>(
            volume, camera, tf, settings, sampling);
    };
    switch (spec.recon) {
    case Reconstruction::Nearest: return make(NearestRecon{});
    case Reconstruction::Trilinear: return make(TrilinearRecon{});
    case Reconstruction::Quadratic: return make(QuadraticRecon{});
    case Reconstruction::Cubic: return make(CubicRecon{});
    case Reconstruction::Triangle:
        if constexpr (std::is_same_v<SamplingT, CellFaceSampling> ||
                      std::is_same_v<SamplingT, AxisSliceSampling>) {
            return make(TriangleRecon{});
        }
        break;
    }
    return nullptr;
}

// One translation unit per group of samplings keeps compile times and memory bounded
std::unique_ptr<SideIntegrator> makeRayCastIntegrator(const Volume&, const AlgorithmSpec&,
                                                      const Camera&, const TransferFunction&,
                                                      const RenderSettings&);
std::unique_ptr<SideIntegrator> makeSliceIntegrator(const Volume&, const AlgorithmSpec&,
                                                    const Camera&, const TransferFunction&,
                                                    const RenderSettings&);

} // namespace detail
} // namespace vdbc
