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

#include <openvdb/tools/Morphology.h>
#include <openvdb/tools/Prune.h>
#include <openvdb/tools/RayIntersector.h>

#include <memory>

namespace vdbc {
namespace detail {

using ConstAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, /*IsSafe=*/false>;

using Intersector = openvdb::tools::VolumeRayIntersector<openvdb::BoolGrid>;

/// The empty-space skipping structure of one volume: a mask of its non-zero voxels dilated by
/// @a reach + 1 voxels, and an intersector over it (null when the mask is empty: every
/// sample then lies in a gap).
struct SkipStructure
{
    openvdb::BoolGrid::Ptr mask;
    std::unique_ptr<Intersector> intersector;

    SkipStructure(const openvdb::FloatGrid& grid, int reach)
    {
        mask = openvdb::BoolGrid::create(false);
        mask->setTransform(grid.transform().copy());
        auto acc = mask->getAccessor();
        // Voxels: each leaf's non-zero values (active or not) become one mask leaf's active
        // states, 512 comparisons and one insertion per leaf
        for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
            openvdb::BoolTree::LeafNodeType::NodeMaskType on;
            const float* v = leaf->buffer().data();
            for (openvdb::Index i = 0; i < openvdb::FloatTree::LeafNodeType::SIZE; ++i) {
                if (v[i] != 0.0f) on.setOn(i);
            }
            if (!on.isOff()) acc.touchLeaf(leaf->origin())->setValueMask(on);
        }
        // Tiles above the leaf level
        auto tile = grid.tree().cbeginValueAll();
        tile.setMaxDepth(openvdb::FloatTree::ValueAllCIter::LEAF_DEPTH - 1);
        for (; tile; ++tile) {
            if (*tile != 0.0f) mask->fill(tile.getBoundingBox(), true, true);
        }
        openvdb::tools::dilateActiveValues(mask->tree(), reach + 1,
                                           openvdb::tools::NN_FACE_EDGE_VERTEX,
                                           openvdb::tools::IGNORE_TILES);
        openvdb::tools::pruneInactive(mask->tree());
        if (!mask->empty()) intersector = std::make_unique<Intersector>(*mask);
    }
};

/// How far (voxels) a reconstruction's stencil reaches from the sample position.
template<class ReconT>
constexpr int stencilReach()
{
    if constexpr (std::is_same_v<ReconT, QuadraticRecon> || std::is_same_v<ReconT, CubicRecon>) {
        return 2;
    }
    return 1;
}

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
        explicit AccessorTask(const openvdb::FloatTree& tree, const SkipStructure* skip)
            : acc(tree)
        {
            if (skip && skip->intersector) intersector = std::make_unique<Intersector>(*skip->intersector);
        }
        ConstAccessor acc;
        std::vector<RaySample> buffer;
        std::unique_ptr<Intersector> intersector; ///< shallow copy, one per task
        GapList gaps;
    };

    std::unique_ptr<Task> makeTask() const override
    {
        return std::make_unique<AccessorTask>(mVolume.grid->tree(), mSkip.get());
    }

    /// Build the skipping structure when the settings ask for it and the grid allows it.
    void enableSkipping(const RenderSettings& settings, int reach)
    {
        if (!settings.skipEmpty || mVolume.grid->background() != 0.0f ||
            !mVolume.grid->hasUniformVoxels()) {
            return;
        }
        mSkip = std::make_unique<SkipStructure>(*mVolume.grid, reach);
    }

    /// The ray's gaps in [t0, t1], or null without skipping.
    GapList* findGaps(AccessorTask& task, const IsRay& ray, double t0, double t1) const
    {
        if (!mSkip) return nullptr;
        task.gaps.clear();
        if (task.intersector) {
            const openvdb::math::Ray<double> r(ray.eye, ray.dir, t0, t1);
            if (task.intersector->setIndexRay(r)) {
                double a, b;
                while (task.intersector->march(a, b)) task.gaps.addSpan(a, b);
            }
        }
        return &task.gaps;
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
    std::unique_ptr<SkipStructure> mSkip;
};

template<class SamplingT, class EvaluatorT>
class TypedIntegrator final : public IntegratorBase
{
public:
    TypedIntegrator(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                    const RenderSettings& settings, const SamplingT& sampling)
        : IntegratorBase(volume, camera, tf, settings), mSampling(sampling)
    {
        enableSkipping(settings, stencilReach<typename EvaluatorT::Recon>());
    }

    void integrate(Task& task, int x, int y, RayRecord& rec,
                   std::vector<RaySample>* record) const override
    {
        auto& t = static_cast<AccessorTask&>(task);
        const IsRay ray = isRay(x, y);
        double t0, t1;
        if (clipToBox(ray, mIsLo, mIsHi, t0, t1)) {
            integrateRay<SamplingT, EvaluatorT>(ray, t0, t1, mSampling, t.acc, mClassify,
                                                mSettings, t.buffer, record, rec,
                                                findGaps(t, ray, t0, t1));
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
