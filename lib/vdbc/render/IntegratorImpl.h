/// @file IntegratorImpl.h
/// @brief Internal to Dispatch*.cpp: the concrete SideIntegrator types.
///
/// TypedIntegrator<SamplingT, EvaluatorT> binds a sampling strategy and an evaluator
/// (reconstruction + value mode) to a volume and a camera; SplatIntegrator does the same for
/// splatting. The registrations (withReconstruction(), withSampling()) are where the spec's
/// enums pick the types, once per render; everything else reads the types' traits. Each Task owns an unregistered (unsafe) tree accessor, which is cheap to create
/// and must never be shared between threads.
#pragma once

#include "vdbc/skip/BlockOccupancy.h"
#include "vdbc/access/BrickMap.h"
#include "vdbc/render/Render.h"
#include "vdbc/integrate/RayIntegrator.h"

#include <openvdb/tools/RayIntersector.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <type_traits>
#include <vector>

namespace vdbc {
namespace detail {

using ConstAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, /*IsSafe=*/false>;

using Intersector = openvdb::tools::VolumeRayIntersector<openvdb::BoolGrid>;

/// Bricks lent by the other side of a comparison on the same volume (null: build them).
using SharedBricks = std::shared_ptr<const BrickMap>;

/// The empty-space skipping structure of one volume: the blocks that meet [v - reach - 1,
/// v + reach] (per axis) for any voxel v outside the skippable value set, and the traversal
/// that turns them into a ray's spans. A stencil of reach r at position p reads the voxels
/// floor(p) + [1 - r, r] (trilinear and nearest: r = 1, floor(p) and floor(p) + 1; quadratic
/// and cubic: r = 2, floor(p) - 1 .. floor(p) + 2), so it reads v only if floor(p) lies in
/// [v - r, v + r - 1]; the marked blocks hold that range and a margin of one voxel more on
/// either side, which absorbs the rounding of the traversal's block boundaries and of the
/// sample positions. So outside the marked blocks every voxel a stencil can read is in the
/// set. Without the margin (@a margin 0, the flat traversal only) the marked region is that
/// range alone; that is exact only for the rays marginFreeExact() accepts, and the
/// integrator gives every other ray no gaps. Blocks are marked per leaf of the volume (the
/// bounding box of its values outside the set, widened so) and per tile, without a
/// morphology pass. Two traversals, the same blocks:
///   - BlockOccupancy (4^3 blocks, a flat two-level DDA) over the domain, for domains of up to
///     @a maxGroups 64^3 groups (BlockOccupancy::kDefaultMaxGroups: 64 MB of table, a
///     16384^3 domain);
///   - beyond that, OpenVDB's VolumeRayIntersector over a sparse BoolGrid mask of 8^3 blocks
///     (active tiles at the leaf level); it reports spans at the granularity of leaf nodes
///     and tiles (math::VolumeHDDA). Null when no block is marked.
/// Two sets (SkipValues):
///   - zeros: the value 0. A sample in a gap is exact on zeros (ZeroAccessor);
///   - an interval [lo, hi] of values that the transfer function makes transparent
///     (IntegratorBase::enableSkipping): a sample in a gap, a convex combination of voxels
///     in it, is transparent, but its value (and colour) must still be read from the tree.
struct SkipValues
{
    bool zeros = true;   ///< the set {0}; otherwise [lo, hi]
    float lo = 0.0f, hi = 0.0f;
    bool contains(float v) const { return zeros ? v == 0.0f : (lo <= v && v <= hi); }
};

struct SkipStructure
{
    std::optional<BlockOccupancy> blocks;       ///< the flat traversal, or
    openvdb::BoolGrid::Ptr mask;                ///< the sparse mask (huge domains) ...
    std::unique_ptr<Intersector> intersector;   ///< ... and its intersector (null: empty)
    SkipValues values;
    int margin = 1; ///< voxels marked beyond what the stencils read, on either side (0 or 1)

    /// @a skip must hold the grid's background (the value of everything outside the leaves
    /// and tiles; IntegratorBase::enableSkipping ensures it). @a domain: the voxels rays are
    /// clipped to. @a marginVoxels: 1, or 0 for no margin (taken only with the flat traversal;
    /// the sparse mask keeps 1).
    SkipStructure(const openvdb::FloatGrid& grid, const openvdb::CoordBBox& domain, int reach,
                  const SkipValues& skip,
                  size_t maxGroups = BlockOccupancy::kDefaultMaxGroups, int marginVoxels = 1)
        : blocks(BlockOccupancy::make(domain, maxGroups))
        , values(skip)
        , margin(blocks && marginVoxels == 0 ? 0 : 1)
    {
        using FloatLeaf = openvdb::FloatTree::LeafNodeType;
        constexpr int kDim = int(FloatLeaf::DIM);
        const int padLo = reach + margin, padHi = reach - 1 + margin; // see the struct's comment
        std::optional<openvdb::BoolGrid::Accessor> sparseAcc; // the sparse mask's, if any
        if (!blocks) {
            mask = openvdb::BoolGrid::create(false);
            mask->setTransform(grid.transform().copy());
            sparseAcc.emplace(mask->getAccessor());
        }
        auto markBlocks = [&](const Coord& lo, const Coord& hi) {
            // Every block that meets [lo - padLo, hi + padHi]
            if (blocks) {
                blocks->markVoxels(openvdb::CoordBBox(lo.offsetBy(-padLo), hi.offsetBy(padHi)));
                return;
            }
            const Coord bLo = (lo.offsetBy(-padLo)) & ~(kDim - 1);
            const Coord bHi = (hi.offsetBy(padHi)) & ~(kDim - 1);
            for (int x = bLo.x(); x <= bHi.x(); x += kDim)
                for (int y = bLo.y(); y <= bHi.y(); y += kDim)
                    for (int z = bLo.z(); z <= bHi.z(); z += kDim)
                        sparseAcc->addTile(1, Coord(x, y, z), true, true);
        };
        // Voxels: the bounding box of each leaf's values outside the set (active or not),
        // the leaves on every core; then marked, on every core too with BlockOccupancy
        std::vector<const FloatLeaf*> leaves;
        leaves.reserve(grid.tree().leafCount());
        grid.tree().getNodes(leaves);
        std::vector<openvdb::CoordBBox> boxes(leaves.size());
        tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), 64),
                          [&](const tbb::blocked_range<size_t>& r) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const openvdb::CoordBBox b = leafBox(leaves[i]->buffer().data(), skip);
                if (b.empty()) continue; // (stays empty)
                const Coord o = leaves[i]->origin();
                boxes[i] = openvdb::CoordBBox((o + b.min()).offsetBy(-padLo),
                                              (o + b.max()).offsetBy(padHi));
            }
        });
        if (blocks) {
            blocks->markVoxels(boxes.data(), boxes.size()); // (empty boxes mark nothing)
        } else {
            for (const openvdb::CoordBBox& b : boxes) {
                if (!b.empty()) markBlocks(b.min().offsetBy(padLo), b.max().offsetBy(-padHi));
            }
        }
        // Tiles above the leaf level; those of the background's value are in the set
        forEachNonBackgroundTile(grid.tree(), [&](const openvdb::CoordBBox& box, float v) {
            if (skip.contains(v)) return;
            if (blocks) {
                markBlocks(box.min(), box.max());
            } else {
                mask->fill(openvdb::CoordBBox(box.min().offsetBy(-padLo), box.max().offsetBy(padHi)),
                           true, true);
            }
        });
        if (blocks) {
            blocks->finish();
        } else if (!mask->empty()) {
            intersector = std::make_unique<Intersector>(*mask);
        }
    }

    /// The bounding box (local coordinates) of the voxels of an 8^3 leaf's values @a v
    /// outside @a skip; empty if there are none. From a bit mask, one 64-bit word per x slice
    /// (bit y * 8 + z), built without branches: the x range is that of the non-zero words,
    /// the y range that of the non-zero bytes of their union, the z range that of the bits
    /// of the union of those bytes.
    static openvdb::CoordBBox leafBox(const float* v, const SkipValues& skip)
    {
        using FloatLeaf = openvdb::FloatTree::LeafNodeType;
        static_assert(FloatLeaf::LOG2DIM == 3, "8^3 leaves: a word per x slice");
        uint64_t words[8];
        for (int x = 0; x < 8; ++x) {
            uint64_t w = 0;
            const float* s = v + 64 * x;
            if (skip.zeros) {
                for (int j = 0; j < 64; ++j) w |= uint64_t(s[j] != 0.0f) << j;
            } else {
                for (int j = 0; j < 64; ++j) {
                    w |= uint64_t(!(skip.lo <= s[j] && s[j] <= skip.hi)) << j;
                }
            }
            words[x] = w;
        }
        int xLo = 8, xHi = -1;
        uint64_t all = 0;
        for (int x = 0; x < 8; ++x) {
            if (words[x] == 0) continue;
            xLo = std::min(xLo, x);
            xHi = x;
            all |= words[x];
        }
        if (xHi < 0) return openvdb::CoordBBox(); // empty
        int yLo = 8, yHi = -1;
        unsigned zBits = 0;
        for (int y = 0; y < 8; ++y) {
            const unsigned row = unsigned(all >> (8 * y)) & 0xffu;
            if (row == 0) continue;
            yLo = std::min(yLo, y);
            yHi = y;
            zBits |= row;
        }
        const int zLo = __builtin_ctz(zBits), zHi = 31 - __builtin_clz(zBits);
        return openvdb::CoordBBox(Coord(xLo, yLo, zLo), Coord(xHi, yHi, zHi));
    }

    /// Whether skipping without the margin is exact for @a ray over [t0, t1]. The ray must move
    /// along one axis a only (dir zero on the other two: there its positions are the eye's
    /// coordinates, exactly, and the traversal reads the eye's voxel column exactly), and
    /// |eye[a]| and |dir[a]| max(|t0|, |t1|) must be at most 2^18 voxels. Then along a, the
    /// block faces' ray times ((face - eye) / dir, three roundings) and the sample positions
    /// (eye + dir t, two roundings) are each within 3 u 2^18 voxels (u = 2^-53) of the exact
    /// ones, 2e-10 together, less than the 1e-9 voxels by which a sample must lie outside
    /// every span to be in a gap (GapList::inGap with integrateRay's tolerance): a sample in a
    /// gap has its position outside the marked region, and so reads only voxels of the set.
    static bool marginFreeExact(const IsRay& ray, double t0, double t1)
    {
        constexpr double kLimit = double(1 << 18);
        const int moving = BlockOccupancy::soleAxis(ray.dir);
        if (moving < 0) return false;
        const double d = std::abs(ray.dir[moving]);
        // (false for a NaN or an infinity)
        return std::abs(ray.eye[moving]) <= kLimit && d * std::abs(t0) <= kLimit &&
               d * std::abs(t1) <= kLimit;
    }

    /// The ray's spans in [t0, t1] (inside @a domain) into @a gaps.
    template<class GapsT>
    void findSpans(const IsRay& ray, double t0, double t1, Intersector* rayIntersector,
                   GapsT& gaps) const
    {
        if (blocks) {
            blocks->spans(ray.eye, ray.dir, t0, t1,
                          [&](double a, double b) { gaps.addSpan(a, b); });
        } else if (rayIntersector) {
            const openvdb::math::Ray<double> r(ray.eye, ray.dir, t0, t1);
            if (rayIntersector->setIndexRay(r)) {
                double a, b;
                while (rayIntersector->march(a, b)) gaps.addSpan(a, b);
            }
        }
    }

    /// A quick sufficient test for coversAll() before the structure is built: every block of
    /// @a domain holds a value outside @a skip (a leaf voxel, or a tile), so its own voxel
    /// marks it. Stops at the first block without one; in a dense volume it reads one value
    /// per block.
    static bool everyBlockHoldsData(const openvdb::FloatGrid& grid, const openvdb::CoordBBox& domain,
                                    const SkipValues& skip)
    {
        using FloatLeaf = openvdb::FloatTree::LeafNodeType;
        constexpr int kDim = int(FloatLeaf::DIM);
        const Coord lo = domain.min() & ~(kDim - 1), hi = domain.max() & ~(kDim - 1);
        const auto acc = grid.getConstUnsafeAccessor();
        for (int x = lo.x(); x <= hi.x(); x += kDim)
            for (int y = lo.y(); y <= hi.y(); y += kDim)
                for (int z = lo.z(); z <= hi.z(); z += kDim) {
                    const Coord c(x, y, z);
                    if (const FloatLeaf* leaf = acc.probeConstLeaf(c)) {
                        const float* v = leaf->buffer().data();
                        openvdb::Index i = 0;
                        while (i < FloatLeaf::SIZE && skip.contains(v[i])) ++i;
                        if (i == FloatLeaf::SIZE) return false;
                    } else if (skip.contains(acc.getValue(c))) {
                        return false;
                    }
                }
        return true;
    }

    /// True when the mask covers every block of @a domain: no ray can have a gap there, and
    /// skipping would only cost time (a dense volume).
    bool coversAll(const openvdb::CoordBBox& domain) const
    {
        if (blocks) return blocks->coversAll();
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

/// What every concrete integrator shares: the volume, the camera, the classifier, the domain.
class IntegratorBase : public SideIntegrator
{
public:
    /// What an integrator that skips empty space asks of enableSkipping().
    struct SkipRequest
    {
        int reach;          ///< its stencil's (ReconstructionTraits::kReach)
        bool transparentOk; ///< it can skip values the transfer function makes transparent
        /// its samples' positions are eye + dir t at the times it tests against the gaps,
        /// and its stencil reads only the cell floor(p) + {0, 1}^3: regular sampling
        /// (SamplingTraits kRegular) with a reconstruction of kReadsCellOnly
        /// (SkipStructure::marginFreeExact)
        bool marginFreeOk = false;
    };

    /// Builds the voxel copy (or takes @a shared) and, with @a skip, the skipping structure.
    IntegratorBase(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                   const RenderSettings& settings, const SharedBricks& shared,
                   const std::optional<SkipRequest>& skip = std::nullopt)
        : mVolume(volume)
        , mCamera(camera)
        , mMap(volume.grid->transform().baseMap())
        , mClassify{&tf, settings.rangeLo, 1.0f / (settings.rangeHi - settings.rangeLo)}
        , mSettings(settings.integrator)
        , mIsLo(volume.isBBox.min().asVec3d())
        , mIsHi(volume.isBBox.max().asVec3d())
    {
        // Bricks over every voxel a stencil can read (cubic: floor(p) - 1 .. floor(p) + 2)
        auto buildBricks = [&] {
            const openvdb::CoordBBox& box = volume.isBBox;
            mBricks = shared ? shared
                             : SharedBricks(BrickMap::build(
                                   volume.grid->tree(),
                                   openvdb::CoordBBox(box.min().offsetBy(-1), box.max().offsetBy(2)),
                                   settings.brickBudget));
        };
        if (!skip) {
            buildBricks();
            return;
        }
        // The two only read the tree, and each writes its own member: built side by side, so
        // that the serial steps of either (the skipping structure's leaf list and marking, the
        // copy's table) run while the other keeps the second core busy (the copy's first
        // touch of its pages, mostly). Both are deterministic whatever the schedule.
        tbb::parallel_invoke(buildBricks, [&] {
            enableSkipping(settings, *skip);
        });
    }

    struct AccessorTask : Task
    {
        AccessorTask(const openvdb::FloatTree& tree, const SkipStructure* skip,
                     const BrickMap* bricks, bool simd)
            : acc(tree), cached(acc), bricked(bricks, cached, simd)
        {
            if (skip && skip->intersector) intersector = std::make_unique<Intersector>(*skip->intersector);
        }
        ConstAccessor acc;
        LeafCacheAccessor<ConstAccessor> cached; ///< over acc
        BrickAccessor<LeafCacheAccessor<ConstAccessor>> bricked; ///< what the ray loops read
        std::vector<RaySample> buffer;
        std::unique_ptr<Intersector> intersector; ///< shallow copy, one per task
        GapList gaps;
        /// The spans of recent rays from the block walk, by their keys (findGaps): a
        /// direct-mapped cache, a slot per key hash
        static constexpr size_t kCachedGaps = 32;
        std::array<std::optional<BlockOccupancy::RayKey>, kCachedGaps> cachedKeys;
        std::array<GapList, kCachedGaps> cachedGaps;
        /// The cache is given up for the rest of the task after this many misses without a hit
        /// (rays that never share spans: a view with larger pixels than voxels)
        static constexpr int kGiveUpMisses = 32;
        int cacheHits = 0, cacheMisses = 0;
        /// The list findGaps() returned last (gaps or a cache slot; null without skipping),
        /// for tests that look at a ray's gaps
        const GapList* lastGaps = nullptr;
        /// The record of the last ray without a span (TypedIntegrator::integrate), by the
        /// times and direction it depends on alone
        struct EmptyRay
        {
            bool valid = false;
            double t0 = 0.0, t1 = 0.0;
            Vec3d dir;
            RayRecord rec;
            uint64_t reuses = 0; ///< rays that took it (for tests)
        } emptyRay;
    };

    std::unique_ptr<Task> makeTask() const override
    {
        return std::make_unique<AccessorTask>(mVolume.grid->tree(), mSkip.get(), mBricks.get(),
                                              mSettings.simd);
    }

    /// Build the skipping structure when the settings ask for it and the grid allows it, for
    /// @a request's stencil reach. Its transparentOk: the integrator can skip values the
    /// transfer function makes transparent (regular sampling, and a sample that is transparent
    /// wherever its stencil's voxels are: colour interpolation, or data interpolation that
    /// stays inside the voxels' range, ReconstructionTraits::kConvex); its marginFreeOk: see
    /// below.
    void enableSkipping(const RenderSettings& settings, const SkipRequest& request)
    {
        const float bg = mVolume.grid->background();
        if (!settings.skipEmpty) return;
        // VolumeRayIntersector, the traversal of domains too large for the flat one, needs
        // uniform voxels; BlockOccupancy works in index space, whatever the voxels' shape
        if (!mVolume.grid->hasUniformVoxels() && !BlockOccupancy::fits(mVolume.isBBox)) return;
        std::optional<SkipValues> skip;
        // Transparent values: only when no metric needs the values themselves (the per-ray
        // minimum and maximum are over every sample, and skipped samples are not read)
        if (request.transparentOk && !settings.integrator.valueRange) skip = transparentValues();
        // The skippable set must hold the background (the value of everything outside the
        // tree's leaves and tiles); when the transparent interval, shrunk by its margin, does
        // not (a TF transparent only at the background's value itself), skip the zeros
        if (skip && !skip->contains(bg)) skip.reset();
        if (!skip && bg == 0.0f) skip = SkipValues{};
        if (!skip) return;
        // Nothing to skip anywhere in the domain (a dense volume): march without gaps
        if (SkipStructure::everyBlockHoldsData(*mVolume.grid, mVolume.isBBox, *skip)) return;
        // Without the margin where the view's rays allow it (marginFreeExact): an
        // orthographic view along an axis of index space (the default view), whose rays share
        // one direction, within 2^18 voxels of the origin, judged by its four corner rays.
        // Such a view reads about a tenth fewer samples on small features (two voxels fewer
        // per crossing). findGapsOf checks every ray again: one that does not qualify gets no
        // gaps, the same output without skipping
        int margin = 1;
        if (request.marginFreeOk && mCamera.projection() == Projection::Orthographic) {
            bool all = true;
            for (int y : {0, mCamera.height() - 1}) {
                for (int x : {0, mCamera.width() - 1}) {
                    const IsRay ray = isRay(x, y);
                    double t0, t1;
                    // (a corner ray that misses the domain: its eye alone)
                    if (!clipToBox(ray, mIsLo, mIsHi, t0, t1)) t0 = t1 = 0.0;
                    all = all && SkipStructure::marginFreeExact(ray, t0, t1);
                }
            }
            if (all) margin = 0;
        }
        mSkip = std::make_unique<SkipStructure>(*mVolume.grid, mVolume.isBBox, request.reach,
                                                *skip, BlockOccupancy::kDefaultMaxGroups, margin);
        // Nothing to skip anywhere in the domain: march without gaps (the same samples)
        if (mSkip->coversAll(mVolume.isBBox)) mSkip.reset();
    }

    /// The largest magnitude of any value a stencil can read: every leaf value, active or
    /// not, every tile and the background (Volume::minValue/maxValue see only the active
    /// voxels of the domain). Infinite if any value is not finite.
    float largestMagnitude() const
    {
        // (tools::minMax sees active values only.) A NaN counts as infinite. Each leaf's
        // largest magnitude is found on every core, into its own slot, then the slots are
        // folded in order (the same result whatever the schedule)
        auto fold = [](float m, float v) {
            const float a = std::abs(v);
            return a > m ? a : (a == a ? m : std::numeric_limits<float>::infinity());
        };
        const openvdb::FloatTree& tree = mVolume.grid->tree();
        float m = fold(0.0f, tree.background());
        std::vector<const openvdb::FloatTree::LeafNodeType*> leaves;
        leaves.reserve(tree.leafCount());
        tree.getNodes(leaves);
        std::vector<float> perLeaf(leaves.size());
        tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), 64),
                          [&](const tbb::blocked_range<size_t>& r) {
            for (size_t n = r.begin(); n != r.end(); ++n) {
                // In a loop the compiler vectorises
                const float* v = leaves[n]->buffer().data();
                float mx = 0.0f;
                int nan = 0;
                for (openvdb::Index i = 0; i < openvdb::FloatTree::LeafNodeType::SIZE; ++i) {
                    const float a = std::fabs(v[i]);
                    mx = a > mx ? a : mx;
                    nan |= int(a != a);
                }
                perLeaf[n] = nan ? std::numeric_limits<float>::quiet_NaN() : mx;
            }
        });
        for (const float v : perLeaf) m = fold(m, v);
        // Tiles of the background's value are folded with it
        forEachNonBackgroundTile(tree, [&](const openvdb::CoordBBox&, float v) { m = fold(m, v); });
        return m;
    }

    /// The data values around the background that the transfer function makes transparent,
    /// [lo, hi] in value space, shrunk by a margin for the rounding of trilinear
    /// interpolation; nullopt if there are none beyond 0 itself.
    std::optional<SkipValues> transparentValues() const
    {
        const float bg = mVolume.grid->background();
        const auto run = mClassify.tf->transparentRun(mClassify.normalise(bg));
        if (!run) return std::nullopt;
        // u = (v - lo) * invRange is monotone in v: test the voxels in u, with the margin.
        // Each of the 7 lerps a + float(double(b - a) * w) of a trilinear sample rounds three
        // times, by at most half an ulp of a value no larger than the largest magnitude M the
        // cell holds: the sample lies within ~10 eps M of its voxels' range. The margin is
        // 16 eps (1 + (M + |lo|) / range), in u, with M over every value the tree holds.
        const float scale = std::max(std::abs(mClassify.lo), largestMagnitude());
        if (!std::isfinite(scale)) return std::nullopt;
        const float margin =
            16.0f * std::numeric_limits<float>::epsilon() * (1.0f + scale * mClassify.invRange);
        const float uA = run->first + margin, uB = run->second - margin;
        if (!(uA < uB)) return std::nullopt;
        // Back to value space: the widest [lo, hi] whose every value normalises into [uA, uB]
        const float inv = 1.0f / mClassify.invRange;
        float lo = std::isinf(uA) ? -std::numeric_limits<float>::infinity()
                                  : mClassify.lo + uA * inv;
        float hi = std::isinf(uB) ? std::numeric_limits<float>::infinity()
                                  : mClassify.lo + uB * inv;
        while (std::isfinite(lo) && mClassify.normalise(lo) < uA) lo = std::nextafter(lo, hi);
        while (std::isfinite(hi) && mClassify.normalise(hi) > uB) hi = std::nextafter(hi, lo);
        if (!(lo < hi)) return std::nullopt;
        return SkipValues{false, lo, hi};
    }

    /// The ray's gaps in [t0, t1], or null without skipping.
    GapList* findGaps(AccessorTask& task, const IsRay& ray, double t0, double t1) const
    {
        GapList* gaps = findGapsOf(task, ray, t0, t1);
        task.lastGaps = gaps;
        return gaps;
    }

    /// findGaps() but for noting the list it returns.
    GapList* findGapsOf(AccessorTask& task, const IsRay& ray, double t0, double t1) const
    {
        if (!mSkip) return nullptr;
        // Without the margin, only the rays for which that is exact have gaps
        if (mSkip->margin == 0 && !SkipStructure::marginFreeExact(ray, t0, t1)) return nullptr;
        // A ray with the key of a recent ray of this task has its spans
        // (BlockOccupancy::RayKey): the rays of an orthographic view along an axis that pass
        // through one voxel column, in this row of the tile and the rows before. Only a ray
        // parallel to an axis can share its key with another one of a view (an oblique ray's
        // key holds its whole eye and direction)
        GapList* gaps = &task.gaps; // (a missed key's spans go to its cache slot instead)
        if (mSkip->blocks && (ray.dir[0] == 0.0 || ray.dir[1] == 0.0 || ray.dir[2] == 0.0) &&
            (task.cacheHits > 0 || task.cacheMisses < AccessorTask::kGiveUpMisses)) {
            const BlockOccupancy::RayKey key(ray.eye, ray.dir, t0, t1);
            const size_t slot = size_t(key.hash() % AccessorTask::kCachedGaps);
            std::optional<BlockOccupancy::RayKey>& cachedKey = task.cachedKeys[slot];
            gaps = &task.cachedGaps[slot];
            if (cachedKey && *cachedKey == key) {
                ++task.cacheHits;
                gaps->rewind();
                return gaps;
            }
            ++task.cacheMisses;
            cachedKey = key;
        }
        gaps->clear();
        gaps->setZeros(mSkip->values.zeros);
        mSkip->findSpans(ray, t0, t1, task.intersector.get(), *gaps);
        return gaps;
    }

    const Volume& volume() const override { return mVolume; }

    std::shared_ptr<const BrickMap> bricks() const override { return mBricks; }

    AccelerationInfo acceleration() const override
    {
        AccelerationInfo a;
        a.skipping = mSkip != nullptr;
        a.skipsTransparent = mSkip && !mSkip->values.zeros;
        a.skipMargin = mSkip ? mSkip->margin : 0;
        if (mBricks) {
            const BrickMap::Storage st = mBricks->storage();
            a.bricks = st == BrickMap::Storage::U8 ? "u8" : st == BrickMap::Storage::U16 ? "u16" : "f32";
            a.brickLayout = mBricks->layout() == BrickMap::Layout::Dense ? "dense" : "bricks";
            a.brickCount = mBricks->brickCount();
            a.brickBytes = mBricks->bytes();
        }
        return a;
    }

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
        // A ray whose index-space eye, direction or times are not finite (a transform outside
        // checkVoxelGeometry's range, built by a caller of the library) is a miss: no sampling
        // loop ever runs on a non-finite time
        if (clipToBox(ray, mIsLo, mIsHi, t0, t1) && std::isfinite(t0) && std::isfinite(t1) &&
            ray.eye.isFinite() && ray.dir.isFinite() && ray.dir.lengthSqr() > 0.0 &&
            std::isfinite(ray.dir.lengthSqr())) {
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
    SharedBricks mBricks; ///< null: the ray loops read the tree
};

template<class SamplingT, class EvaluatorT>
class TypedIntegrator final : public IntegratorBase
{
public:
    TypedIntegrator(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                    const RenderSettings& settings, const SharedBricks& shared,
                    const SamplingT& sampling)
        : IntegratorBase(volume, camera, tf, settings, shared,
                         SkipRequest{Recon::kReach, kTransparentOk, kMarginFreeOk})
        , mSampling(sampling)
    {
    }

    void integrate(Task& task, int x, int y, RayRecord& rec,
                   std::vector<RaySample>* record) const override
    {
        clipAndIntegrate(task, x, y, record,
                         [&](AccessorTask& t, const IsRay& ray, double t0, double t1) {
            GapList* gaps = findGaps(t, ray, t0, t1);
            bool empty = false;
            if constexpr (SamplingT::kRegular) {
                // A ray without a span reads only zeros (every sample, the exit's too, lies in
                // the one gap, and reconstructs 0 there whatever its position), at the times
                // t0 + k dt and t1: its record depends on t0, t1 and the direction alone. The
                // rays of an orthographic view that pass beside the data share those, so the
                // record of the last such ray of the task is taken for the next one
                empty = gaps && !record && gaps->size() == 0 && gaps->zeros();
            }
            typename AccessorTask::EmptyRay& e = t.emptyRay;
            if (empty && e.valid && e.t0 == t0 && e.t1 == t1 && e.dir == ray.dir) {
                rec = e.rec;
                ++e.reuses;
                return;
            }
            integrateRay<SamplingT, EvaluatorT>(ray, t0, t1, mSampling, t.bricked, mClassify,
                                                mSettings, t.buffer, record, rec, gaps);
            if (empty) {
                e.valid = true;
                e.t0 = t0;
                e.t1 = t1;
                e.dir = ray.dir;
                e.rec = rec;
            }
        });
    }

private:
    using Recon = typename EvaluatorT::Recon;
    static_assert(Recon::kReach >= 1, "a reconstruction states its reach (ReconstructionTraits)");
    /// Transparent values can be skipped: regular sampling, and a sample that is transparent
    /// wherever its stencil's voxels are (colour interpolation, or data interpolation that
    /// stays inside the voxels' range: a convex reconstruction)
    static constexpr bool kTransparentOk =
        SamplingT::kRegular && (EvaluatorT::kMode != ValueMode::Data || Recon::kConvex);

    /// Skipping without the margin may be exact (SkipRequest::marginFreeOk): regular
    /// sampling (positions eye + dir t, RegularSampling::marchSpans) with a reconstruction
    /// that reads only the cell floor(p) + {0, 1}^3
    static constexpr bool kMarginFreeOk = SamplingT::kRegular && Recon::kReadsCellOnly;

    SamplingT mSampling;
};

class SplatIntegrator final : public IntegratorBase
{
public:
    SplatIntegrator(const Volume& volume, const Camera& camera, const TransferFunction& tf,
                    const RenderSettings& settings, const SharedBricks& shared,
                    const SplatKernel& kernel)
        : IntegratorBase(volume, camera, tf, settings, shared), mKernel(kernel)
    {
    }

    void integrate(Task& task, int x, int y, RayRecord& rec,
                   std::vector<RaySample>* record) const override
    {
        clipAndIntegrate(task, x, y, record,
                         [&](AccessorTask& t, const IsRay& ray, double t0, double t1) {
            integrateSplatRay(ray, t0, t1, mKernel, mVolume.isBBox, t.bricked, mClassify, mSettings,
                              t.buffer, record, rec);
        });
    }

private:
    SplatKernel mKernel;
};

/// What every ray-marching integrator is built from: makeSideIntegrator()'s arguments, with
/// the settings the render uses (settings.integrator from effectiveIntegratorSettings) and the
/// bricks lent by a sibling (or null).
struct IntegratorArgs
{
    const Volume& volume;
    const AlgorithmSpec& spec;
    const Camera& camera;
    const TransferFunction& tf;
    const RenderSettings& settings;
    SharedBricks shared;
};

/// The integrator of reconstruction ReconT and @a sampling in the spec's value mode (data,
/// colour, opacity-weighted colour); null where ReconT needs samples on cell faces
/// (kNeedsFaces) and SamplingT does not give them (kOnFaces): makeSideIntegrator() reports
/// the combination as unsupported. (A test renders a reconstruction of its own through
/// withSampling() and this.)
template<class ReconT, class SamplingT>
std::unique_ptr<SideIntegrator> makeTypedIntegrator(const IntegratorArgs& a,
                                                    const SamplingT& sampling)
{
    if constexpr (ReconT::kNeedsFaces && !SamplingT::kOnFaces) {
        (void)a, (void)sampling;
        return nullptr;
    } else {
        auto make = [&](auto mode) -> std::unique_ptr<SideIntegrator> {
            return std::make_unique<TypedIntegrator<SamplingT, Evaluator<ReconT, decltype(mode)::value>>>(
                a.volume, a.camera, a.tf, a.settings, a.shared, sampling);
        };
        if (a.spec.value == ValueInterp::Data) {
            return make(std::integral_constant<ValueMode, ValueMode::Data>{});
        }
        if (a.spec.opacityWeighted) {
            return make(std::integral_constant<ValueMode, ValueMode::ColorWeighted>{});
        }
        return make(std::integral_constant<ValueMode, ValueMode::Color>{});
    }
}

/// `ref`, `preint`, `adaptive` (DispatchExact.cpp: ExactIntegrator.h, PreIntegrated.h,
/// AdaptiveSampling.h)
std::unique_ptr<SideIntegrator> makeExactIntegrator(const Volume&, const AlgorithmSpec&,
                                                    const Camera&, const TransferFunction&,
                                                    const RenderSettings&, const SharedBricks&);

// ------------------------------------------------------------------------------------------
// The registrations: where the spec's enums pick the types, once per render. A new
// reconstruction or sampling strategy is its type (describing itself with its traits,
// Reconstruction.h, Sampling.h) plus one case here (and its enum value and name in
// scene/Algorithm.*).

/// @a f(ReconT{}) for the reconstruction of @a r.
template<class F>
auto withReconstruction(Reconstruction r, F&& f)
{
    switch (r) {
    case Reconstruction::Nearest: return f(NearestRecon{});
    case Reconstruction::Trilinear: return f(TrilinearRecon{});
    case Reconstruction::Quadratic: return f(QuadraticRecon{});
    case Reconstruction::Cubic: return f(CubicRecon{});
    case Reconstruction::Triangle: return f(TriangleRecon{});
    }
    return decltype(f(TrilinearRecon{})){};
}

/// @a f(sampling) for the sampling strategy of @a a.spec, its parameters set for the view;
/// f's default result for the samplings that are not strategies of the ray integrator
/// (Sampling::Splat, a voxel walk: SplatIntegrator).
template<class F>
auto withSampling(const IntegratorArgs& a, F&& f)
{
    const openvdb::math::MapBase& map = *a.volume.grid->transform().baseMap();
    // The view direction in index space
    auto isForward = [&] { return map.applyInverseJacobian(a.camera.forward()); };
    switch (a.spec.sampling) {
    case Sampling::Regular:
        return f(RegularSampling{a.spec.step, a.spec.stepUnits == StepUnits::World});
    case Sampling::CellFace: return f(CellFaceSampling{});
    case Sampling::AxisSlices: return f(AxisSliceSampling::along(isForward()));
    case Sampling::ViewSlices: {
        // View-aligned planes: world plane forward . x = c, in index space n . x = c - forward . b
        // with n = J^T forward (J the linear part of the map, b its translation)
        Vec3d n;
        for (int i = 0; i < 3; ++i) {
            Vec3d e(0.0);
            e[i] = 1.0;
            n[i] = a.camera.forward().dot(map.applyJacobian(e));
        }
        // Spacing: `step` voxels along the view direction (or `step` world units), in world units
        const double spacing = a.spec.stepUnits == StepUnits::World
                                   ? a.spec.step
                                   : a.spec.step / isForward().length();
        return f(ViewSliceSampling::forView(n, a.volume.isBBox.min().asVec3d(),
                                            a.volume.isBBox.max().asVec3d(), spacing));
    }
    default: break; // the others are integrators of their own (Dispatch.cpp: splatting)
    }
    return decltype(f(RegularSampling{})){};
}

/// makeTypedIntegrator() for the spec's reconstruction: the instantiations of one sampling
/// strategy, each compiled in one Dispatch*.cpp (explicit instantiations below) so that
/// compile time and memory stay bounded.
template<class SamplingT>
std::unique_ptr<SideIntegrator> makeForSampling(const IntegratorArgs& a, const SamplingT& sampling)
{
    return withReconstruction(a.spec.recon, [&](auto recon) {
        return makeTypedIntegrator<decltype(recon)>(a, sampling);
    });
}
extern template std::unique_ptr<SideIntegrator> makeForSampling(const IntegratorArgs&, const RegularSampling&);
extern template std::unique_ptr<SideIntegrator> makeForSampling(const IntegratorArgs&, const CellFaceSampling&);
extern template std::unique_ptr<SideIntegrator> makeForSampling(const IntegratorArgs&, const AxisSliceSampling&);
extern template std::unique_ptr<SideIntegrator> makeForSampling(const IntegratorArgs&, const ViewSliceSampling&);

} // namespace detail
} // namespace vdbc
