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

#include <openvdb/tools/RayIntersector.h>

#include <memory>

namespace vdbc {
namespace detail {

using ConstAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, /*IsSafe=*/false>;

using Intersector = openvdb::tools::VolumeRayIntersector<openvdb::BoolGrid>;

/// The empty-space skipping structure of one volume: a mask of 8^3 blocks (active tiles at
/// the leaf level of a BoolGrid) that covers every voxel within @a reach + 1 voxels
/// (Chebyshev distance) of a non-zero value, and an intersector over it (null when the mask is
/// empty: every sample then lies in a gap). VolumeRayIntersector reports spans at the
/// granularity of leaf nodes and tiles anyway (math::VolumeHDDA), so a voxel-exact mask would
/// give the same spans; blocks are built per leaf of the volume without a morphology pass.
/// Outside the mask every voxel a stencil can read is 0: samples there are exact on zeros.
struct SkipStructure
{
    openvdb::BoolGrid::Ptr mask;
    std::unique_ptr<Intersector> intersector;

    SkipStructure(const openvdb::FloatGrid& grid, int reach)
    {
        using FloatLeaf = openvdb::FloatTree::LeafNodeType;
        constexpr int kDim = int(FloatLeaf::DIM);
        mask = openvdb::BoolGrid::create(false);
        mask->setTransform(grid.transform().copy());
        auto acc = mask->getAccessor();
        const int pad = reach + 1;
        auto markBlocks = [&](const Coord& lo, const Coord& hi) {
            // Every block that meets [lo - pad, hi + pad]
            const Coord bLo = (lo.offsetBy(-pad)) & ~(kDim - 1);
            const Coord bHi = (hi.offsetBy(pad)) & ~(kDim - 1);
            for (int x = bLo.x(); x <= bHi.x(); x += kDim)
                for (int y = bLo.y(); y <= bHi.y(); y += kDim)
                    for (int z = bLo.z(); z <= bHi.z(); z += kDim)
                        acc.addTile(1, Coord(x, y, z), true, true);
        };
        // Voxels: the bounding box of each leaf's non-zero values (active or not)
        for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
            const float* v = leaf->buffer().data();
            Coord lo(kDim), hi(-1);
            for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i) {
                if (v[i] == 0.0f) continue;
                const Coord c = FloatLeaf::offsetToLocalCoord(i);
                lo.minComponent(c);
                hi.maxComponent(c);
            }
            if (hi.x() >= 0) markBlocks(leaf->origin() + lo, leaf->origin() + hi);
        }
        // Tiles above the leaf level
        auto tile = grid.tree().cbeginValueAll();
        tile.setMaxDepth(openvdb::FloatTree::ValueAllCIter::LEAF_DEPTH - 1);
        for (; tile; ++tile) {
            if (*tile == 0.0f) continue;
            const openvdb::CoordBBox box = tile.getBoundingBox();
            mask->fill(openvdb::CoordBBox(box.min().offsetBy(-pad), box.max().offsetBy(pad)),
                       true, true);
        }
        if (!mask->empty()) intersector = std::make_unique<Intersector>(*mask);
    }

    /// True when the mask covers every block of @a domain: no ray can have a gap there, and
    /// skipping would only cost time (a dense volume).
    bool coversAll(const openvdb::CoordBBox& domain) const
    {
        constexpr int kDim = int(openvdb::BoolTree::LeafNodeType::DIM);
        const Coord lo = domain.min() & ~(kDim - 1), hi = domain.max() & ~(kDim - 1);
        const auto acc = mask->getConstAccessor();
        for (int x = lo.x(); x <= hi.x(); x += kDim)
            for (int y = lo.y(); y <= hi.y(); y += kDim)
                for (int z = lo.z(); z <= hi.z(); z += kDim)
                {
                    // A block is a tile, or (at the fringe of a filled tile) a leaf: all on
                    const Coord c(x, y, z);
                    if (const auto* leaf = acc.probeConstLeaf(c)) {
                        if (!leaf->isDense()) return false;
                    } else if (!acc.isValueOn(c)) {
                        return false;
                    }
                }
        return true;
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
        // Nothing to skip anywhere in the domain: march without gaps (the same samples)
        if (mSkip->coversAll(mVolume.isBBox)) mSkip.reset();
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

    /// The ray through pixel (x, y), clipped to the domain, handed to @a integrate(task, ray,
    /// t0, t1); a ray that misses the domain leaves an empty sample record.
    template<class F>
    void clipAndIntegrate(Task& task, int x, int y, std::vector<RaySample>* record,
                          F&& integrate) const
    {
        const IsRay ray = isRay(x, y);
        double t0, t1;
        if (clipToBox(ray, mIsLo, mIsHi, t0, t1)) {
            integrate(static_cast<AccessorTask&>(task), ray, t0, t1);
        } else if (record) {
            record->clear();
        }
    }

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
        clipAndIntegrate(task, x, y, record,
                         [&](AccessorTask& t, const IsRay& ray, double t0, double t1) {
            integrateRay<SamplingT, EvaluatorT>(ray, t0, t1, mSampling, t.acc, mClassify,
                                                mSettings, t.buffer, record, rec,
                                                findGaps(t, ray, t0, t1));
        });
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
        clipAndIntegrate(task, x, y, record,
                         [&](AccessorTask& t, const IsRay& ray, double t0, double t1) {
            integrateSplatRay(ray, t0, t1, mKernel, mVolume.isBBox, t.acc, mClassify, mSettings,
                              t.buffer, record, rec);
        });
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
