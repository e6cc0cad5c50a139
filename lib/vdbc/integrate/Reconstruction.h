/// @file Reconstruction.h
/// @brief Stage 2, reconstruct: how a data value (or a classified colour) is obtained at an
/// index-space position from the voxels around it.
///
/// A reconstruction is a small stateless type (OpenVDB Interpolation.h style) that describes
/// itself with compile-time traits, as OpenVDB's samplers state radius(), mipmap() and
/// consistent(). It derives from ReconstructionTraits (conservative defaults) and states what
/// differs:
/// @code
/// struct MyRecon : ReconstructionTraits {
///     static const char* name();
///     static constexpr int kReach = 2;        // required: voxels floor(p) + [1 - r, r] per axis
///     static constexpr bool kConvex = true;   // optional: see ReconstructionTraits
///     // Data interpolation: the reconstructed value at isPos.
///     template<class AccT> static float sample(const AccT& acc, const Vec3d& isPos);
///     // The stencil: call visit(ijk, weight) for every voxel that contributes at isPos;
///     // the weights sum to 1. Colour interpolation classifies each voxel and sums.
///     template<class F> static void stencil(const Vec3d& isPos, F&& visit);
/// };
/// @endcode
/// The ray loop, the skipping structure and the dispatch read only the traits (never the
/// type's name), so a new reconstruction is this one type plus one line in the registration
/// (render/IntegratorImpl.h, withReconstruction()).
///
/// The fetch of voxel values is kept apart from the arithmetic (NanoVDB's SampleFromVoxels):
/// stencil() only computes coordinates and weights, so the same weights serve data and colour
/// interpolation and the tests check them with hand-made values.
///
/// | type           | stencil                 | data interpolation      | exact for              | reach | convex |
/// |----------------|-------------------------|-------------------------|------------------------|-------|--------|
/// | NearestRecon   | 1 voxel, round half out | tools::PointSampler     | constants              | 1     | yes    |
/// | TrilinearRecon | 2^3, cell of floor(p)   | tools::BoxSampler       | trilinear fields       | 1     | yes    |
/// | QuadraticRecon | 3^3, centred on floor(p)| tools::QuadraticSampler | quadratics (per axis Lagrange through -1,0,1) | 2 | no |
/// | CubicRecon     | 4^3, Catmull-Rom        | own stencil             | quadratics; C1, interpolating | 2 | no  |
/// | TriangleRecon  | 3 voxels of a cell face | own stencil             | linear on each face triangle  | 1 | yes |
///
/// TrilinearRecon alone has the 8-wide SIMD batch path (kBatch8) and the one-fetch cell
/// stencil (kCellStencil); nearest and trilinear read only the cell floor(p) + {0, 1}^3
/// (kReadsCellOnly); triangle needs samples on cell faces (kNeedsFaces).
///
/// TriangleRecon is the polygon approximation of coherent projection: the position must lie on
/// a cell face (an integer plane); the face square is split along its diagonal (u = v in the
/// face's local coordinates) and the three vertices of the containing triangle are weighted
/// barycentrically (Gouraud interpolation).
#pragma once

#include "vdbc/core/Inline.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <utility>

namespace vdbc {

using Vec3d = openvdb::Vec3d;
using openvdb::Coord;

namespace detail {

/// floor(x) and round(x) (half away from zero, std::round's rule) as int, for |x| < 2^31:
/// exact (x - trunc(x) is exact in double), without a libm call or SSE4.1.
VDBC_ALWAYS_INLINE int floorInt(double x)
{
    const int i = int(x); // truncation
    return i - int(x < double(i));
}
VDBC_ALWAYS_INLINE int roundInt(double x)
{
    const int i = int(x);
    const double f = x - double(i);
    return i + int(f >= 0.5) - int(f <= -0.5);
}
VDBC_ALWAYS_INLINE Coord floorCoord(const Vec3d& p)
{
    return Coord(floorInt(p[0]), floorInt(p[1]), floorInt(p[2]));
}

/// Coord arithmetic of the per-sample paths, per component: in the large ray-loop functions
/// GCC leaves Coord's own operators (&, !=, offsetBy) out of line, a call each per sample.
VDBC_ALWAYS_INLINE Coord maskCoord(const Coord& c, int mask)
{
    return Coord(c[0] & mask, c[1] & mask, c[2] & mask);
}
VDBC_ALWAYS_INLINE bool sameCoord(const Coord& a, const Coord& b)
{
    return ((a[0] ^ b[0]) | (a[1] ^ b[1]) | (a[2] ^ b[2])) == 0;
}
VDBC_ALWAYS_INLINE Coord offsetCoord(const Coord& c, int dx, int dy, int dz)
{
    return Coord(c[0] + dx, c[1] + dy, c[2] + dz);
}
/// LeafT::coordToOffset, inline: the linear index of @a ijk's voxel in its leaf.
template<class LeafT>
VDBC_ALWAYS_INLINE openvdb::Index leafOffset(const Coord& ijk)
{
    constexpr int kMask = int(LeafT::DIM) - 1, kLog2 = int(LeafT::LOG2DIM);
    return openvdb::Index((((ijk[0] & kMask) << kLog2 | (ijk[1] & kMask)) << kLog2) |
                          (ijk[2] & kMask));
}

/// Separable stencil: per-axis weights from a fractional offset, width N from offset Lo.
template<int N, int Lo, class WeightsF, class F>
inline void separableStencil(const Vec3d& isPos, WeightsF&& weights, F&& visit)
{
    const Coord base = floorCoord(isPos);
    double w[3][N];
    for (int a = 0; a < 3; ++a) weights(isPos[a] - double(base[a]), w[a]);
    for (int k = 0; k < N; ++k) {
        for (int j = 0; j < N; ++j) {
            const double wjk = w[1][j] * w[2][k];
            for (int i = 0; i < N; ++i) {
                visit(base.offsetBy(i + Lo, j + Lo, k + Lo), w[0][i] * wjk);
            }
        }
    }
}

/// Accessors with a cache of leaf-sized blocks (LeafCacheAccessor).
template<class AccT, class = void>
struct HasBlockCache : std::false_type
{
};
template<class AccT>
struct HasBlockCache<AccT, std::void_t<decltype(std::declval<const AccT&>().block(
                             std::declval<Coord>()))>> : std::true_type
{
};

/// Accessors that fetch a whole cell themselves (BrickAccessor).
template<class AccT, class = void>
struct HasCellFetch : std::false_type
{
};
template<class AccT>
struct HasCellFetch<AccT, std::void_t<decltype(std::declval<const AccT&>().fetchCell(
                            std::declval<Coord>(), std::declval<float (&)[2][2][2]>()))>>
    : std::true_type
{
};

/// Accessors that fetch an N^3 box of voxels themselves (BrickAccessor::fetchBox).
template<class AccT, class = void>
struct HasBoxFetch : std::false_type
{
};
template<class AccT>
struct HasBoxFetch<AccT, std::void_t<decltype(std::declval<const AccT&>().template fetchBox<3>(
                           std::declval<Coord>(), std::declval<float (&)[3][3][3]>()))>>
    : std::true_type
{
};

/// Accessors that sample a batch of regular trilinear positions themselves (BrickAccessor).
template<class AccT, class = void>
struct HasTrilinearRun : std::false_type
{
};
template<class AccT>
struct HasTrilinearRun<AccT, std::void_t<decltype(std::declval<const AccT&>().trilinearRun(
                                 std::declval<Vec3d>(), std::declval<Vec3d>(), 0.0, uint64_t(0),
                                 0.0, 0, std::declval<double*>(), std::declval<float*>()))>>
    : std::true_type
{
};

/// The eight values of a cell that lies inside one leaf, from the leaf buffer at the cell's
/// lowest corner @a c, in BoxSampler's layout data[di][dj][dk] (z fastest in the buffer).
template<class LeafT>
VDBC_ALWAYS_INLINE void readCellInLeaf(const float* c, float (&data)[2][2][2])
{
    constexpr int sx = 1 << (2 * LeafT::LOG2DIM), sy = 1 << LeafT::LOG2DIM;
    data[0][0][0] = c[0];
    data[0][0][1] = c[1];
    data[0][1][0] = c[sy];
    data[0][1][1] = c[sy + 1];
    data[1][0][0] = c[sx];
    data[1][0][1] = c[sx + 1];
    data[1][1][0] = c[sx + sy];
    data[1][1][1] = c[sx + sy + 1];
}

/// The eight voxel values of the cell whose lowest corner is @a ijk, as
/// tools::BoxSampler::getValues lays them out (data[di][dj][dk]), the same values. Through a
/// LeafCacheAccessor: inside one leaf-sized block (7 of 8 cells per axis) one cache look-up and
/// eight reads of the block; across block borders one look-up per block the cell touches (2, 4
/// or 8). An accessor with its own fetchCell() (BrickAccessor): that. Any other accessor (a
/// plain tree accessor, ZeroAccessor): BoxSampler::getValues.
template<class AccT>
VDBC_ALWAYS_INLINE void fetchCell(const AccT& acc, const Coord& ijk, float (&data)[2][2][2])
{
    if constexpr (HasCellFetch<AccT>::value) {
        acc.fetchCell(ijk, data);
    } else if constexpr (HasBlockCache<AccT>::value) {
        // One cache look-up inside a leaf-sized block; at its borders one per block the cell
        // touches (the cache holds all of them at once)
        using LeafT = typename AccT::LeafT;
        constexpr int kMask = int(LeafT::DIM) - 1;
        constexpr int sx = 1 << (2 * LeafT::LOG2DIM), sy = 1 << LeafT::LOG2DIM;
        const int ex = (ijk[0] & kMask) == kMask, ey = (ijk[1] & kMask) == kMask,
                  ez = (ijk[2] & kMask) == kMask;
        if (!(ex | ey | ez)) {
            const auto b = acc.block(ijk);
            if (b.mask) {
                readCellInLeaf<LeafT>(b.data + leafOffset<LeafT>(ijk), data);
            } else {
                // A tile or the background: one value for the whole cell
                for (int i = 0; i < 8; ++i) (&data[0][0][0])[i] = b.data[0];
            }
            return;
        }
        // Uninitialised (Block is trivial, and a zeroing store per cell is not free): only the
        // blocks the cell touches are set, and only they are read
        typename AccT::Block buf[2][2][2];
        buf[0][0][0] = acc.block(ijk);
        if (ex) buf[1][0][0] = acc.block(offsetCoord(ijk, 1, 0, 0));
        if (ey) buf[0][1][0] = acc.block(offsetCoord(ijk, 0, 1, 0));
        if (ez) buf[0][0][1] = acc.block(offsetCoord(ijk, 0, 0, 1));
        if (ex & ey) buf[1][1][0] = acc.block(offsetCoord(ijk, 1, 1, 0));
        if (ex & ez) buf[1][0][1] = acc.block(offsetCoord(ijk, 1, 0, 1));
        if (ey & ez) buf[0][1][1] = acc.block(offsetCoord(ijk, 0, 1, 1));
        if (ex & ey & ez) buf[1][1][1] = acc.block(offsetCoord(ijk, 1, 1, 1));
        const int lx[2] = {ijk[0] & kMask, (ijk[0] + 1) & kMask};
        const int ly[2] = {ijk[1] & kMask, (ijk[1] + 1) & kMask};
        const int lz[2] = {ijk[2] & kMask, (ijk[2] + 1) & kMask};
        for (int i = 0; i < 2; ++i)
            for (int j = 0; j < 2; ++j)
                for (int k = 0; k < 2; ++k) {
                    const auto& v = buf[i & ex][j & ey][k & ez];
                    data[i][j][k] = v.data[openvdb::Index(lx[i] * sx + ly[j] * sy + lz[k]) & v.mask];
                }
    } else {
        openvdb::tools::BoxSampler::getValues(data, acc, ijk);
    }
}

/// The prefetch rule of regular batches read from the tree, in one place: the batch of
/// samples k .. k + 7 of a run that ends at sample kLast (sample j at ray time base + j dt,
/// position eye + dir t) asks @a acc to prefetchCell() the cells of samples k + 8 and k + 12,
/// the next batch's first and middle, as far as the run goes and where the position is
/// within 1e9 voxels of the origin (so that its cell is ints). It is asked only while the ray
/// reads leaves of the tree (a batch read one by one: the previous batch's last cell lay in
/// one, RegularBatches; a SIMD batch from the tree: its own last cell, BrickAccessor), so
/// that a march through empty tiles does no look-up for nothing. A hint: no value changes.
template<class AccT>
VDBC_ALWAYS_INLINE void prefetchNextBatch(const AccT& acc, const Vec3d& eye, const Vec3d& dir,
                                          double base, uint64_t k, double dt, uint64_t kLast)
{
    for (uint64_t j = 8; j < 16 && k + j <= kLast; j += 4) {
        const double t = base + double(k + j) * dt;
        const Vec3d p(eye[0] + dir[0] * t, eye[1] + dir[1] * t, eye[2] + dir[2] * t);
        if (std::abs(p[0]) < 1e9 && std::abs(p[1]) < 1e9 && std::abs(p[2]) < 1e9) {
            acc.prefetchCell(floorCoord(p));
        }
    }
}

} // namespace detail

/// A tree accessor (tree::ValueAccessor over a float tree) with a direct-mapped cache of the
/// eight leaf-sized blocks last read, indexed by the parity of the block's position along each
/// axis: the (up to eight) blocks that one cell or a 2x2x2 neighbourhood touches never evict
/// each other, and a ray that walks from block to block refills one entry per block. A block
/// is a leaf node (its value buffer) or, where the tree has no leaf, one value for all its
/// voxels (the tile above it or the background, read once). A hit costs one comparison of the
/// block origin; a miss one probe of the underlying accessor (which keeps its own node cache).
/// The values are the tree's, bit for bit. Like the accessor it wraps, one per thread: the
/// cache is mutable state (and points into itself: not copyable), and so is the copy of the
/// accessor that prefetchCell() looks leaves up with.
template<class AccT>
class LeafCacheAccessor
{
public:
    using ValueType = float;
    using LeafT = typename AccT::TreeType::LeafNodeType;
    static_assert(std::is_same_v<typename LeafT::ValueType, float>, "a float tree");

    /// A block's values: voxel at leaf offset i is data[i & mask] (mask 0: one value).
    /// Trivial (no member initialisers), so that fetchCell()'s array of them costs nothing.
    struct Block
    {
        const float* data;
        openvdb::Index mask;
    };

    explicit LeafCacheAccessor(const AccT& acc) : mAcc(&acc), mAhead(acc) {}
    LeafCacheAccessor(const LeafCacheAccessor&) = delete;
    LeafCacheAccessor& operator=(const LeafCacheAccessor&) = delete;

    /// The values of the leaf-sized block that holds @a ijk.
    VDBC_ALWAYS_INLINE Block block(const Coord& ijk) const { return entry(ijk).block; }
    /// The buffer of the leaf that holds @a ijk, or null where there is no leaf.
    VDBC_ALWAYS_INLINE const float* leafData(const Coord& ijk) const
    {
        const Entry& e = entry(ijk);
        return e.block.mask ? e.block.data : nullptr;
    }
    VDBC_ALWAYS_INLINE float getValue(const Coord& ijk) const
    {
        const Block& b = entry(ijk).block;
        return b.data[detail::leafOffset<LeafT>(ijk) & b.mask];
    }
    bool probeValue(const Coord& ijk, float& value) const
    {
        const Entry& e = entry(ijk);
        if (!e.leaf) return mAcc->probeValue(ijk, value);
        const openvdb::Index i = LeafT::coordToOffset(ijk);
        value = e.block.data[i];
        return e.leaf->isValueOn(i);
    }
    const AccT& accessor() const { return *mAcc; }

    /// Whether a leaf holds @a ijk (not a tile or the background).
    VDBC_ALWAYS_INLINE bool inLeaf(const Coord& ijk) const { return leafData(ijk) != nullptr; }
    /// A hint, no value changes: start loading the memory of the cell whose lowest corner is
    /// @a ijk, as far as its leaf holds it (its four rows of two voxels). The leaf is found
    /// through an accessor of its own, so the block cache is left as it is. A leaf's voxels
    /// are not in the processor's caches the first time a frame reads them; the ray loop asks
    /// for the next batch's cells while it reads this batch's (detail::prefetchNextBatch).
    VDBC_ALWAYS_INLINE void prefetchCell(const Coord& ijk) const
    {
        const LeafT* leaf = mAhead.probeConstLeaf(ijk);
        if (!leaf) return;
        constexpr int kMax = int(LeafT::DIM) - 1;
        const float* d = leaf->buffer().data();
        const int x0 = ijk[0] & kMax, y0 = ijk[1] & kMax, z = ijk[2] & kMax;
        const int x1 = std::min(x0 + 1, kMax), y1 = std::min(y0 + 1, kMax);
        auto row = [&](int x, int y) VDBC_INLINE_LAMBDA {
#if defined(__GNUC__) || defined(__clang__)
            __builtin_prefetch(d + ((x << LeafT::LOG2DIM | y) << LeafT::LOG2DIM | z));
#else
            (void)x, (void)y;
#endif
        };
        row(x0, y0);
        row(x0, y1);
        row(x1, y0);
        row(x1, y1);
    }

private:
    struct Entry
    {
        // Never a block origin (origins are multiples of DIM): the entry starts empty
        Coord origin{std::numeric_limits<int>::max()};
        const LeafT* leaf = nullptr;
        Block block{nullptr, 0};
        float tile = 0.0f;
    };
    VDBC_ALWAYS_INLINE const Entry& entry(const Coord& ijk) const
    {
        constexpr int kLog2 = int(LeafT::LOG2DIM);
        const Coord origin = detail::maskCoord(ijk, ~(int(LeafT::DIM) - 1));
        Entry& e = mEntries[((ijk[0] >> kLog2) & 1) | (((ijk[1] >> kLog2) & 1) << 1) |
                            (((ijk[2] >> kLog2) & 1) << 2)];
        if (!detail::sameCoord(e.origin, origin)) refill(e, origin);
        return e;
    }
    void refill(Entry& e, const Coord& origin) const
    {
        e.origin = origin;
        e.leaf = mAcc->probeConstLeaf(origin);
        if (e.leaf) {
            e.block = Block{e.leaf->buffer().data(), LeafT::SIZE - 1};
        } else {
            // No leaf: every voxel of the block has the value of the tile (or background)
            e.tile = mAcc->getValue(origin);
            e.block = Block{&e.tile, 0};
        }
    }

    const AccT* mAcc;
    mutable AccT mAhead; ///< prefetchCell()'s look-ups
    mutable Entry mEntries[8];
};

/// The traits of a reconstruction, with the defaults a type that states nothing else gets:
/// each default is the safe answer (no skipping of transparent values, the skipping margin,
/// one sample at a time, any sampling). A reconstruction must state kReach itself.
struct ReconstructionTraits
{
    /// Reach r (voxels): along each axis the stencil at position p reads only voxels
    /// floor(p) + [1 - r, r] (r = 1: floor(p) and floor(p) + 1). Empty-space skipping marks
    /// the blocks within this reach of every value it cannot skip (IntegratorImpl.h).
    /// (No default: a reconstruction must state it.)
    /// Convex: the reconstructed value lies within the minimum and maximum of the voxels the
    /// stencil reads (non-negative weights), up to the rounding of trilinear interpolation
    /// (~10 eps of the largest magnitude, IntegratorBase::transparentValues' margin). Then a
    /// sample whose voxels are all transparent is transparent, and regular sampling may skip
    /// values the transfer function makes transparent.
    static constexpr bool kConvex = false;
    /// Reads only voxels of the cell floor(p) + {0, 1}^3, computed from p as given (no
    /// snapping): skipping without the margin may then be exact (SkipStructure::marginFreeExact).
    static constexpr bool kReadsCellOnly = false;
    /// stencil() visits exactly the eight voxels of the cell floor(p), so colour interpolation
    /// reads them in one fetch (detail::fetchCell, the same values).
    static constexpr bool kCellStencil = false;
    /// sample8() gives eight regular samples along a ray at once in SIMD (the same values as
    /// sample()), and regular batches read from the tree prefetch the next batch's cells.
    static constexpr bool kBatch8 = false;
    /// The samples must lie on cell faces (integer planes): only samplings with kOnFaces
    /// are combined with it (Sampling.h).
    static constexpr bool kNeedsFaces = false;

    /// Samples k .. k + n - 1 (n <= 8) of a regular run that ends at sample kLast, sample j at
    /// ray time ts[j] = base + (k + j) dt, position eye + dir ts[j], value vs[j] = sample()
    /// there, bit for bit; false (nothing of use written) where the batch cannot run: then
    /// the caller samples one by one. This default never runs.
    template<class AccT>
    VDBC_ALWAYS_INLINE static bool sample8(const AccT&, const Vec3d&, const Vec3d&, double,
                                           uint64_t, double, int, uint64_t, double*, float*)
    {
        return false;
    }
};

struct NearestRecon : ReconstructionTraits
{
    static const char* name() { return "nearest"; }
    static constexpr int kReach = 1; ///< round(p) is floor(p) or floor(p) + 1
    static constexpr bool kConvex = true;
    static constexpr bool kReadsCellOnly = true;
    /// tools::PointSampler::sample: the voxel nearest @a isPos, halves rounded away from zero
    template<class AccT>
    VDBC_ALWAYS_INLINE static float sample(const AccT& acc, const Vec3d& isPos)
    {
        return acc.getValue(nearest(isPos));
    }
    template<class F>
    static void stencil(const Vec3d& isPos, F&& visit)
    {
        visit(nearest(isPos), 1.0);
    }
    VDBC_ALWAYS_INLINE static Coord nearest(const Vec3d& isPos)
    {
        return Coord(detail::roundInt(isPos[0]), detail::roundInt(isPos[1]),
                     detail::roundInt(isPos[2]));
    }
};

struct TrilinearRecon : ReconstructionTraits
{
    static const char* name() { return "trilinear"; }
    static constexpr int kReach = 1;
    static constexpr bool kConvex = true;
    static constexpr bool kReadsCellOnly = true;
    static constexpr bool kCellStencil = true;
    static constexpr bool kBatch8 = true;
    /// Through an accessor with trilinearRun() (BrickAccessor: the dense copy in AVX2, or the
    /// tree's leaves, detail::TreeBatch8): BrickMap::trilinearRun8's contract.
    template<class AccT>
    VDBC_ALWAYS_INLINE static bool sample8(const AccT& acc, const Vec3d& eye, const Vec3d& dir,
                                           double base, uint64_t k, double dt, int n,
                                           uint64_t kLast, double* ts, float* vs)
    {
        if constexpr (detail::HasTrilinearRun<AccT>::value) {
            return acc.trilinearRun(eye, dir, base, k, dt, n, ts, vs, kLast);
        } else {
            return false;
        }
    }
    /// tools::BoxSampler::sample, bit for bit; the eight values come from the leaf buffer in
    /// one cache look-up when the cell lies inside one leaf (fetchCell()).
    template<class AccT>
    VDBC_ALWAYS_INLINE static float sample(const AccT& acc, const Vec3d& isPos)
    {
        const Coord ijk = detail::floorCoord(isPos);
        const double uvw[3] = {isPos[0] - double(ijk[0]), isPos[1] - double(ijk[1]),
                               isPos[2] - double(ijk[2])};
        float data[2][2][2];
        detail::fetchCell(acc, ijk, data);
        // BoxSampler::trilinearInterpolation's arithmetic (z, then y, then x), inlined
        auto lerp = [](float a, float b, double w) { return a + float((b - a) * w); };
        return lerp(lerp(lerp(data[0][0][0], data[0][0][1], uvw[2]),
                         lerp(data[0][1][0], data[0][1][1], uvw[2]), uvw[1]),
                    lerp(lerp(data[1][0][0], data[1][0][1], uvw[2]),
                         lerp(data[1][1][0], data[1][1][1], uvw[2]), uvw[1]),
                    uvw[0]);
    }
    template<class F>
    static void stencil(const Vec3d& isPos, F&& visit)
    {
        detail::separableStencil<2, 0>(
            isPos,
            [](double t, double* w) {
                w[0] = 1.0 - t;
                w[1] = t;
            },
            visit);
    }
};

struct QuadraticRecon : ReconstructionTraits
{
    static const char* name() { return "quadratic"; }
    static constexpr int kReach = 2; ///< floor(p) - 1 .. floor(p) + 1
    // Not convex: the Lagrange weights 0.5 t (t - 1) are negative inside the cell
    template<class AccT>
    static float sample(const AccT& acc, const Vec3d& isPos)
    {
        if constexpr (detail::HasBoxFetch<AccT>::value) {
            // QuadraticSampler::sample with its 27 values in one fetch: the same index, offsets
            // and values, and its own arithmetic
            const openvdb::Vec3i inIdx = openvdb::tools::local_util::floorVec3(isPos);
            const Vec3d uvw = isPos - inIdx;
            float data[3][3][3];
            acc.template fetchBox<3>(Coord(inIdx.x() - 1, inIdx.y() - 1, inIdx.z() - 1), data);
            return openvdb::tools::QuadraticSampler::triquadraticInterpolation(data, uvw);
        } else {
            return openvdb::tools::QuadraticSampler::sample(acc, isPos);
        }
    }
    /// The weights of OpenVDB's triquadraticInterpolation: the Lagrange quadratic through the
    /// voxels at floor(p) - 1, floor(p), floor(p) + 1, evaluated at t = p - floor(p).
    template<class F>
    static void stencil(const Vec3d& isPos, F&& visit)
    {
        detail::separableStencil<3, -1>(
            isPos,
            [](double t, double* w) {
                w[0] = 0.5 * t * (t - 1.0);
                w[1] = 1.0 - t * t;
                w[2] = 0.5 * t * (t + 1.0);
            },
            visit);
    }
};

struct CubicRecon : ReconstructionTraits
{
    static const char* name() { return "cubic"; }
    static constexpr int kReach = 2; ///< floor(p) - 1 .. floor(p) + 2
    // Not convex: Catmull-Rom overshoots
    /// Catmull-Rom weights for the voxels at floor(p) - 1 .. floor(p) + 2.
    static void weights(double t, double* w)
    {
        const double t2 = t * t, t3 = t2 * t;
        w[0] = 0.5 * (-t3 + 2.0 * t2 - t);
        w[1] = 0.5 * (3.0 * t3 - 5.0 * t2 + 2.0);
        w[2] = 0.5 * (-3.0 * t3 + 4.0 * t2 + t);
        w[3] = 0.5 * (t3 - t2);
    }
    template<class F>
    static void stencil(const Vec3d& isPos, F&& visit)
    {
        detail::separableStencil<4, -1>(isPos, weights, visit);
    }
    template<class AccT>
    static float sample(const AccT& acc, const Vec3d& isPos)
    {
        double v = 0.0;
        if constexpr (detail::HasBoxFetch<AccT>::value) {
            // The stencil's 64 values in one fetch (the stencil starts at floor(p) - 1), then
            // the same stencil walk: the same terms in the same order
            const Coord lo = detail::floorCoord(isPos).offsetBy(-1);
            float data[4][4][4];
            acc.template fetchBox<4>(lo, data);
            stencil(isPos, [&](const Coord& ijk, double w) {
                const Coord d = ijk - lo;
                v += w * double(data[d[0]][d[1]][d[2]]);
            });
        } else {
            stencil(isPos, [&](const Coord& ijk, double w) { v += w * double(acc.getValue(ijk)); });
        }
        return float(v);
    }
};

struct TriangleRecon : ReconstructionTraits
{
    static const char* name() { return "triangle"; }
    static constexpr int kReach = 1; ///< three corners of a face of the cell floor(p)
    static constexpr bool kConvex = true; ///< barycentric weights
    static constexpr bool kNeedsFaces = true;
    template<class F>
    static void stencil(const Vec3d& isPos, F&& visit)
    {
        // The face's axis: the coordinate closest to an integer
        int axis = 0;
        double best = 2.0;
        for (int a = 0; a < 3; ++a) {
            const double off = std::abs(isPos[a] - std::round(isPos[a]));
            if (off < best) best = off, axis = a;
        }
        const int ua = (axis + 1) % 3, va = (axis + 2) % 3;
        Coord c;
        c[axis] = int(std::round(isPos[axis]));
        c[ua] = int(std::floor(isPos[ua]));
        c[va] = int(std::floor(isPos[va]));
        const double u = isPos[ua] - c[ua], v = isPos[va] - c[va];
        // Split along u = v; barycentric weights of the containing triangle
        Coord c10 = c, c01 = c, c11 = c;
        c10[ua] += 1;
        c01[va] += 1;
        c11[ua] += 1;
        c11[va] += 1;
        if (u >= v) {
            visit(c, 1.0 - u);
            visit(c10, u - v);
            visit(c11, v);
        } else {
            visit(c, 1.0 - v);
            visit(c01, v - u);
            visit(c11, u);
        }
    }
    template<class AccT>
    static float sample(const AccT& acc, const Vec3d& isPos)
    {
        double v = 0.0;
        stencil(isPos, [&](const Coord& ijk, double w) { v += w * double(acc.getValue(ijk)); });
        return float(v);
    }
};

} // namespace vdbc
