/// @file BrickMap.h
/// @brief Stage 2, reconstruct, the fast path: a read-only copy of the voxels the ray loops
/// read, laid out so that every trilinear cell is read from one contiguous array.
///
/// The tree stores 8^3 leaf blocks; a trilinear cell whose lowest corner lies on a block's
/// upper face, edge or corner (a third of all cells) reads 2 to 8 blocks, and every block
/// change costs a tree probe. BrickMap copies the voxels of a box (the integrator's domain plus
/// its stencil's reach) in one of two layouts:
///   - Bricks: per 8^3 block at origin o, the 9^3 voxels [o, o + 8]^3 (its own plus the first
///     layer of its upper neighbours), so the cell of any corner in the block lies in the
///     brick; a block whose 9^3 voxels hold no leaf voxel and have one value (empty space, the
///     inside of a tile) keeps that one value instead; a table over the box's blocks names each block's brick or
///     value. Memory: the blocks near data, 729 values each.
///   - Dense: one array of the box's voxels and their upper neighbours, x slowest, z fastest,
///     as a dense-array renderer reads them (no table look-up). Memory: every voxel of the box.
/// build() takes the dense layout when it needs at most 1.25x the memory of the bricks (a
/// volume whose blocks nearly all hold data: 512 voxels a block against 729); otherwise the
/// bricks if they take less memory than the tree's leaves they copy (8- and 16-bit values),
/// and no copy at all for sparse float volumes (float bricks take twice their leaves' memory
/// and measured slower than the tree's leaf cache on a large sparse scene).
///
/// Values are the tree's, bit for bit: a volume whose every value (leaf voxels active or not
/// and tiles within the box's blocks and their upper neighbours, and the background) is an integer of
/// magnitude at most 2^24 spanning at most 256 (or 65536) consecutive values is stored as
/// 8-bit (16-bit) offsets from its smallest value (exact: float(offset) + smallest is the
/// integer again, and -0.0 counts as not an integer; 8-bit offsets are read through a table of
/// the 256 floats); any other volume as float. So a raw 8-bit scan costs a quarter of its
/// float leaves. build() declines (returns null) when the copy would take more than the given
/// budget (RenderSettings::brickBudget, `--brick-mb`); the integrator then reads the tree
/// through LeafCacheAccessor.
///
/// BrickAccessor is the accessor the ray loops read through: getValue() and fetchCell() from
/// the copy where it holds the voxels, from the fallback accessor elsewhere (or without a
/// map); trilinearRun() gives regular trilinear batches in SIMD, from the dense copy or,
/// without a map, from the tree's leaves (detail::TreeBatch8). It keeps no state besides two
/// pointers and two flags; the fallback is one per thread.
#pragma once

#include "vdbc/core/Inline.h"
#include "vdbc/integrate/Reconstruction.h"

#include <openvdb/openvdb.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <functional>
#include <memory>
#include <vector>

namespace vdbc {

class BrickMap
{
public:
    enum class Storage { U8, U16, F32 };
    enum class Layout { Bricks, Dense };
    static constexpr int kLog2 = 3;             ///< blocks of 8^3 (the float tree's leaves)
    static constexpr int kDim = 1 << kLog2;
    static constexpr int kSide = kDim + 1;      ///< bricks of 9^3
    static constexpr int kBrick = kSide * kSide * kSide;

    /// Which layout build() may choose: the smaller (Auto, see the file comment), or only one.
    enum class LayoutChoice { Auto, Bricks, Dense };

    /// A copy of every voxel that a stencil inside @a box (index space, inclusive) reads, or
    /// null when it would take more than @a maxBytes (or the box is empty). Runs in parallel
    /// (TBB).
    static std::unique_ptr<BrickMap> build(const openvdb::FloatTree& tree,
                                           const openvdb::CoordBBox& box, size_t maxBytes,
                                           LayoutChoice choice = LayoutChoice::Auto);

    Storage storage() const { return mStorage; }
    Layout layout() const { return mLayout; }
    /// Bricks (Layout::Bricks; 0 for the dense layout).
    size_t brickCount() const { return mBrickCount; }
    /// Memory of the values and the table.
    size_t bytes() const;

    /// Voxel @a ijk into @a v; false where the map does not hold it.
    VDBC_ALWAYS_INLINE bool tryValue(const Coord& ijk, float& v) const
    {
        uint32_t base, i, mask, sx, sy;
        if (!locate(ijk, 0, base, i, mask, sx, sy)) return false;
        withStore([&](const auto* s) VDBC_INLINE_LAMBDA { v = element(s, base + (i & mask)); });
        return true;
    }

    /// The eight values of the cell whose lowest corner is @a ijk into @a data, in
    /// BoxSampler's layout data[di][dj][dk]; false where the map does not hold the cell.
    VDBC_ALWAYS_INLINE bool tryCell(const Coord& ijk, float (&data)[2][2][2]) const
    {
        uint32_t base, i, mask, sx, sy;
        if (!locate(ijk, 1, base, i, mask, sx, sy)) return false;
        withStore([&](const auto* s) VDBC_INLINE_LAMBDA { readCell(s, base, i, mask, sx, sy, data); });
        return true;
    }

    /// The N^3 values of the box whose lowest corner is @a lo into @a data[dx][dy][dz] (the
    /// stencils of quadratic, N = 3, and cubic, N = 4, reconstruction); false where the map
    /// does not hold the whole box in one piece (dense: inside the array; bricks: inside one
    /// 9^3 brick).
    template<int N>
    VDBC_ALWAYS_INLINE bool tryBox(const Coord& lo, float (&data)[N][N][N]) const
    {
        uint32_t base, i, mask, sx, sy;
        if (!locateBox(lo, N - 1, base, i, mask, sx, sy)) return false;
        withStore([&](const auto* s) VDBC_INLINE_LAMBDA { readBox(s, base, i, mask, sx, sy, data); });
        return true;
    }

    /// Trilinear samples at @a n (1..8) regular positions along a ray, eight at a time in
    /// SIMD (AVX2): sample j at ray time ts[j] = base + (k + j) dt, position eye + dir ts[j],
    /// value vs[j] = TrilinearRecon::sample there, bit for bit (the same operations in the
    /// same order, lane by lane; no fused multiply-add). False, with nothing of use in ts or
    /// vs, when the batch cannot run: no SIMD path (simdTrilinear()), or a cell of the batch
    /// not inside the dense copy (the caller then samples one by one). BrickMap.cpp.
    bool trilinearRun8(const Vec3d& eye, const Vec3d& dir, double base, uint64_t k, double dt,
                       int n, double* ts, float* vs) const;
    /// Whether trilinearRun8() can run: the dense layout, on a CPU with AVX2.
    bool simdTrilinear() const { return mSimd; }

private:
    BrickMap() = default;

    /// f(the store as its element type): the storage chosen once per read.
    template<class F>
    VDBC_ALWAYS_INLINE void withStore(F&& f) const
    {
        switch (mStorage) {
        case Storage::U8: f(static_cast<const uint8_t*>(mU8)); return;
        case Storage::U16: f(static_cast<const uint16_t*>(mU16)); return;
        case Storage::F32: break;
        }
        f(static_cast<const float*>(mF32));
    }

    /// Element @a k of the store @a s as a value (8-bit offsets through the table, 16-bit ones
    /// plus the bias).
    template<class T>
    VDBC_ALWAYS_INLINE float element(const T* s, uint32_t k) const
    {
        if constexpr (std::is_same_v<T, float>) {
            return s[k];
        } else if constexpr (std::is_same_v<T, uint8_t>) {
            return mLut[s[k]];
        } else {
            return float(s[k]) + mBias;
        }
    }

    /// locate() for the box [lo, lo + extent]^3.
    VDBC_ALWAYS_INLINE bool locateBox(const Coord& lo, uint32_t extent, uint32_t& base,
                                      uint32_t& i, uint32_t& mask, uint32_t& sx,
                                      uint32_t& sy) const
    {
        if (mLayout == Layout::Dense) {
            // (A coordinate below the origin wraps to a huge unsigned value: outside too)
            for (int a = 0; a < 3; ++a) {
                if (uint64_t(uint32_t(lo[a] - mOrg[a])) + extent >= mN[a]) return false;
            }
            return locate(lo, 0, base, i, mask, sx, sy);
        }
        constexpr int m = kDim - 1;
        if ((uint32_t(lo[0] & m) + extent > uint32_t(kDim)) |
            (uint32_t(lo[1] & m) + extent > uint32_t(kDim)) |
            (uint32_t(lo[2] & m) + extent > uint32_t(kDim))) {
            return false;
        }
        return locate(lo, 0, base, i, mask, sx, sy);
    }

    template<class T, int N>
    VDBC_ALWAYS_INLINE void readBox(const T* s, uint32_t base, uint32_t i, uint32_t mask,
                                    uint32_t sx, uint32_t sy, float (&data)[N][N][N]) const
    {
        for (int dx = 0; dx < N; ++dx)
            for (int dy = 0; dy < N; ++dy)
                for (int dz = 0; dz < N; ++dz) {
                    data[dx][dy][dz] =
                        element(s, base + ((i + uint32_t(dx) * sx + uint32_t(dy) * sy + uint32_t(dz)) & mask));
                }
    }

    /// Where voxel @a ijk (and, with @a reach 1, its cell's upper corners) is stored: element
    /// base + ((i + d) & mask) for the offset d = dx sx + dy sy + dz.
    VDBC_ALWAYS_INLINE bool locate(const Coord& ijk, uint32_t reach, uint32_t& base, uint32_t& i,
                                   uint32_t& mask, uint32_t& sx, uint32_t& sy) const
    {
        if (mLayout == Layout::Dense) {
            const uint32_t x = uint32_t(ijk[0] - mOrg[0]), y = uint32_t(ijk[1] - mOrg[1]),
                           z = uint32_t(ijk[2] - mOrg[2]);
            // (A coordinate below the origin wraps to a huge unsigned value: outside too)
            if ((x >= mN[0] - reach) | (y >= mN[1] - reach) | (z >= mN[2] - reach)) return false;
            base = 0;
            i = (x * mN[1] + y) * mN[2] + z;
            mask = ~0u;
            sx = mSx;
            sy = mN[2];
            return true;
        }
        const uint32_t bx = uint32_t((ijk[0] >> kLog2) - mLo[0]);
        const uint32_t by = uint32_t((ijk[1] >> kLog2) - mLo[1]);
        const uint32_t bz = uint32_t((ijk[2] >> kLog2) - mLo[2]);
        if ((bx >= mDim[0]) | (by >= mDim[1]) | (bz >= mDim[2])) return false;
        // Bit 31 marks a block of one value (every voxel reads its one element), bits 0-30
        // the element offset of the block's brick or value
        const uint32_t e = mTable[(size_t(bx) * mDim[1] + by) * mDim[2] + bz];
        constexpr int m = kDim - 1;
        base = e & 0x7fffffffu;
        mask = (e >> 31) - 1u;
        i = uint32_t((ijk[0] & m) * kSide * kSide + (ijk[1] & m) * kSide + (ijk[2] & m));
        sx = kSide * kSide;
        sy = kSide;
        return true;
    }

    template<class T>
    VDBC_ALWAYS_INLINE void readCell(const T* s, uint32_t base, uint32_t i, uint32_t mask,
                                     uint32_t sx, uint32_t sy, float (&data)[2][2][2]) const
    {
        auto at = [&](uint32_t d) VDBC_INLINE_LAMBDA { return element(s, base + ((i + d) & mask)); };
        data[0][0][0] = at(0);
        data[0][0][1] = at(1);
        data[0][1][0] = at(sy);
        data[0][1][1] = at(sy + 1);
        data[1][0][0] = at(sx);
        data[1][0][1] = at(sx + 1);
        data[1][1][0] = at(sx + sy);
        data[1][1][1] = at(sx + sy + 1);
    }

    Storage mStorage = Storage::F32;
    Layout mLayout = Layout::Bricks;
    float mBias = 0.0f;            ///< integer storage: the value of offset 0
    float mLut[256] = {};          ///< 8-bit storage: offset -> value (float(offset) + bias)
    // Layout::Bricks
    int mLo[3] = {0, 0, 0};        ///< the table's first block (block coordinates)
    uint32_t mDim[3] = {0, 0, 0};  ///< the table's size in blocks
    std::vector<uint32_t> mTable;  ///< per block: bit 31 one value, bits 0-30 element offset
    size_t mBrickCount = 0;
    // Layout::Dense: voxels mOrg .. mOrg + mN - 1, x slowest, z fastest
    int mOrg[3] = {0, 0, 0};
    uint32_t mN[3] = {0, 0, 0};
    uint32_t mSx = 0;              ///< mN[1] * mN[2]
    bool mSimd = false;            ///< trilinearRun8() runs
    size_t mElements = 0;          ///< elements of the store
    struct FreeStore
    {
        void operator()(void* p) const;
    };
    std::unique_ptr<void, FreeStore> mStore; ///< the elements (BrickMapBuilder::allocate)
    uint8_t* mU8 = nullptr; // typed views of mStore
    uint16_t* mU16 = nullptr;
    float* mF32 = nullptr;

    friend struct BrickMapBuilder;
};

namespace detail {

/// A batch of eight regular trilinear samples read from the tree (no voxel copy), in three
/// steps: treeCells8() computes the times, cells and weights in SIMD, the caller points each
/// lane's rows at its cell's corners (BrickAccessor::trilinearRun: into the leaf buffer, or
/// into a copy of the eight values where the cell crosses a leaf border or lies in a tile),
/// treeLerp8() interpolates in SIMD. The values are TrilinearRecon::sample's, bit for bit
/// (the same operations in the same order, lane by lane, as BrickMap::trilinearRun8).
struct TreeBatch8
{
    alignas(32) double ts[8];      ///< ts[j] = base + (k + j) dt
    alignas(32) double w[3][8];    ///< per axis, lane j's weight p - floor(p)
    alignas(32) int32_t cell[3][8]; ///< per axis, lane j's cell floor(p)
    /// rows[2 di + dj][j]: lane j's two corner values at (di, dj), z and z + 1, one after the
    /// other (data[di][dj][0..1] in BoxSampler's layout)
    const float* rows[4][8];
};
/// Whether treeCells8() and treeLerp8() run on this CPU (AVX2); they must not be called
/// otherwise.
bool treeBatchesRun();
/// Fills @a b's times, cells and weights for samples k .. k + n - 1 (lanes past n: further
/// along the ray, not to be used); false when the batch cannot run: k >= 2^52, or a cell in
/// use beyond +-2^30 (or a position that is not a number). BrickMap.cpp.
bool treeCells8(const Vec3d& eye, const Vec3d& dir, double base, uint64_t k, double dt, int n,
                TreeBatch8& b);
/// The eight values from @a b's rows and weights into vs[0..7] (every lane's rows must point
/// at readable values). BrickMap.cpp.
void treeLerp8(const TreeBatch8& b, float* vs);

/// Calls @a visit(box, value) for every tile of @a tree above the leaf level (root, and both
/// internal levels, active or not) whose value differs (bitwise) from the background: the
/// voxels outside leaves and such tiles have the background's value. Walks the nodes' child
/// masks, which is much cheaper than a tree-level value iterator over millions of background
/// tiles.
void forEachNonBackgroundTile(const openvdb::FloatTree& tree,
                              const std::function<void(const openvdb::CoordBBox&, float)>& visit);

} // namespace detail

/// Reads a volume through a BrickMap where it has one, else through @a FallbackT (a
/// LeafCacheAccessor). The values are the tree's, bit for bit.
template<class FallbackT>
class BrickAccessor
{
public:
    using ValueType = float;

    /// @param simd let regular trilinear sampling read batches in SIMD (the same values):
    ///        from the dense copy (BrickMap::trilinearRun8) where the map allows, and from
    ///        the tree's leaves (detail::TreeBatch8) without a map; or always sample one by one
    BrickAccessor(const BrickMap* map, const FallbackT& fallback, bool simd = true)
        : mMap(map), mFallback(&fallback), mSimd(simd && map && map->simdTrilinear()),
          mTreeSimd(simd && !map && detail::HasBlockCache<FallbackT>::value &&
                    detail::treeBatchesRun())
    {
    }

    /// Trilinear samples k .. k + n - 1 of a regular run (BrickMap::trilinearRun8's
    /// contract): from the dense copy, or, without a map, from the tree (treeRun8()); false:
    /// sample one by one.
    /// @a kLast: the run's last sample (for the tree's prefetch, detail::prefetchNextBatch).
    VDBC_ALWAYS_INLINE bool trilinearRun(const Vec3d& eye, const Vec3d& dir, double base,
                                         uint64_t k, double dt, int n, double* ts, float* vs,
                                         uint64_t kLast = ~uint64_t(0)) const
    {
        if (mSimd) return mMap->trilinearRun8(eye, dir, base, k, dt, n, ts, vs);
        if constexpr (detail::HasBlockCache<FallbackT>::value) {
            if (mTreeSimd) return treeRun8(eye, dir, base, k, dt, n, ts, vs, kLast);
        }
        return false;
    }

    VDBC_ALWAYS_INLINE float getValue(const Coord& ijk) const
    {
        float v;
        if (mMap && mMap->tryValue(ijk, v)) return v;
        return mFallback->getValue(ijk);
    }

    /// The eight values of the cell whose lowest corner is @a ijk (BoxSampler's layout).
    VDBC_ALWAYS_INLINE void fetchCell(const Coord& ijk, float (&data)[2][2][2]) const
    {
        if (!(mMap && mMap->tryCell(ijk, data))) detail::fetchCell(*mFallback, ijk, data);
    }

    /// The N^3 voxels from @a lo, data[dx][dy][dz] = value at lo + (dx, dy, dz).
    template<int N>
    VDBC_ALWAYS_INLINE void fetchBox(const Coord& lo, float (&data)[N][N][N]) const
    {
        if (mMap && mMap->tryBox(lo, data)) return;
        for (int dx = 0; dx < N; ++dx)
            for (int dy = 0; dy < N; ++dy)
                for (int dz = 0; dz < N; ++dz) data[dx][dy][dz] = mFallback->getValue(detail::offsetCoord(lo, dx, dy, dz));
    }

    const BrickMap* map() const { return mMap; }

    /// Reads come from the tree through a leaf (no voxel copy; a leaf, not a tile, holds
    /// @a ijk): where prefetchCell() is worth its look-up.
    VDBC_ALWAYS_INLINE bool readsLeafAt(const Coord& ijk) const
    {
        return !mMap && mFallback->inLeaf(ijk);
    }
    /// LeafCacheAccessor::prefetchCell (a hint), where reads come from the tree (no copy).
    VDBC_ALWAYS_INLINE void prefetchCell(const Coord& ijk) const
    {
        if (!mMap) mFallback->prefetchCell(ijk);
    }

private:
    /// A batch from the tree through the fallback's block cache (detail::TreeBatch8): a cell
    /// inside one leaf is read from the leaf buffer where it lies, one across a leaf border
    /// through detail::fetchCell into a copy of its eight values, one inside a tile or the
    /// background from eight copies of that value. While the batch's last cell lies in a leaf,
    /// the next batch's cells are prefetched (detail::prefetchNextBatch, the rule the
    /// one-by-one path follows too).
    bool treeRun8(const Vec3d& eye, const Vec3d& dir, double base, uint64_t k, double dt, int n,
                  double* ts, float* vs, uint64_t kLast) const
    {
        using LeafT = typename FallbackT::LeafT;
        constexpr int kMask = int(LeafT::DIM) - 1;
        constexpr int sx = 1 << (2 * LeafT::LOG2DIM), sy = 1 << LeafT::LOG2DIM;
        detail::TreeBatch8 b;
        if (!detail::treeCells8(eye, dir, base, k, dt, n, b)) return false;
        float copies[8][2][2][2]; // uninitialised: only the lanes that need a copy write one
        bool lastInLeaf = false;
        for (int j = 0; j < n; ++j) {
            const Coord ijk(b.cell[0][j], b.cell[1][j], b.cell[2][j]);
            if (((ijk[0] & kMask) != kMask) & ((ijk[1] & kMask) != kMask) &
                ((ijk[2] & kMask) != kMask)) {
                const auto block = mFallback->block(ijk);
                if (block.mask) {
                    const float* c = block.data + detail::leafOffset<LeafT>(ijk);
                    b.rows[0][j] = c;
                    b.rows[1][j] = c + sy;
                    b.rows[2][j] = c + sx;
                    b.rows[3][j] = c + sx + sy;
                    lastInLeaf = true;
                    continue;
                }
                // A tile or the background: one value for the whole cell (as fetchCell
                // gives it, without a second look-up)
                for (int i = 0; i < 8; ++i) (&copies[j][0][0][0])[i] = block.data[0];
                lastInLeaf = false;
            } else {
                // Across a leaf border: one look-up per block the cell touches
                detail::fetchCell(*mFallback, ijk, copies[j]);
                if (j == n - 1) lastInLeaf = mFallback->inLeaf(ijk);
            }
            b.rows[0][j] = copies[j][0][0];
            b.rows[1][j] = copies[j][0][1];
            b.rows[2][j] = copies[j][1][0];
            b.rows[3][j] = copies[j][1][1];
        }
        // Lanes past n read lane 0's cell
        for (int j = n; j < 8; ++j) {
            for (int r = 0; r < 4; ++r) b.rows[r][j] = b.rows[r][0];
        }
        if (lastInLeaf) detail::prefetchNextBatch(*mFallback, eye, dir, base, k, dt, kLast);
        detail::treeLerp8(b, vs);
        std::memcpy(ts, b.ts, sizeof b.ts);
        return true;
    }

    const BrickMap* mMap;
    const FallbackT* mFallback;
    bool mSimd;
    bool mTreeSimd;
};

} // namespace vdbc
