/// @file BlockOccupancy.h
/// @brief Which 4^3-voxel blocks of a domain are marked, and which voxels of each, stored flat
/// in two levels, and the spans of a ray through the marked voxels: the ray traversal of
/// empty-space skipping.
///
/// Contract:
///   - Block b (integer coordinates) covers the index-space points p with floor(p / 4) = b,
///     the half-open cube [4b, 4b + 4)^3; voxel v lies in block floor(v / 4). A *group* is 16^3
///     blocks (64^3 voxels), the coarse level. (4^3 balances the empty samples a coarser block
///     leaves in a span against the steps a finer one adds to the walk: docs/BENCHMARKS.md.)
///   - The structure covers the blocks of a domain (a voxel box, the integrator's clip box);
///     markVoxels() marks every block of the domain that meets a voxel box. Each marked block
///     also keeps its *voxel box*: the bounding box of the voxels of the block that the marked
///     boxes covered (stored as the voxel slices it spans on each axis: 12 bits). The *marked region* is the
///     union of the marked blocks' voxel boxes, as continuous cubes [v, v + 1)^3. Nothing
///     outside the domain is stored, so rays must be clipped to the domain first.
///   - spans(eye, dir, t0, t1, f) calls f(ta, tb) for increasing, non-overlapping pieces
///     [ta, tb] of [t0, t1] whose union holds every t at which eye + t dir lies in the marked
///     region, up to the rounding of the boxes' faces' ray times (a few ulps); pieces of
///     consecutive blocks whose boxes share a face touch (tb of one is exactly ta of the next).
///     It is a DDA (Amanatides & Woo) over the groups, and inside each partly marked group over
///     the blocks of the box of its marked blocks (the ray clipped to that box first: a ray
///     that misses it takes no block step), each marked block's piece clipped to its voxel box
///     (a ray that passes beside the box gets no piece): no tree, no allocation, no virtual
///     call. (On the blob scene of docs/BENCHMARKS.md the voxel boxes cut the marked volume
///     from 27.6 M to 21.7 M voxels, and the skipping ray loop's time by about a tenth.)
///   - A ray that moves along one axis alone (the rays of an orthographic view along an axis,
///     the default view) walks the groups on that axis only, and the blocks of a partly
///     marked group as the ray's column of its marks, 16 bits: no block step for an unmarked
///     block, and a run of consecutive whole blocks (voxel box the whole block, a bit of its
///     own beside the mark) as one piece. The times are the DDA's own (spansAlong() derives
///     them from the DDA's rule), so the pieces, once those that touch are joined, are
///     spansByDda()'s bit for bit (tested on every axis and direction).
///   - finish() also projects the marks along each axis: per axis a bit per column of blocks
///     (the blocks that share their coordinates on the other two axes), set when one of the
///     column's blocks is marked (columnMarked()). A ray along one axis whose column has no
///     marked block has no span; spansAlong() returns at once for it, instead of walking the
///     column's groups. (On the blob scene most rays of the default view pass no blob.)
///     Along z it then asks for the marks and voxel boxes of the column's partly marked groups
///     at once (prefetch), so that their cache misses overlap rather than come one by one.
///     Memory: a bit per column and axis (a 1024^3 domain: 3 x 8 KiB).
///   - spans() reads the ray's eye only as floor(eye[a]) on an axis that the ray is parallel
///     to (dir[a] == 0: the walk's cell on that axis, and the slab tests of the boxes' faces,
///     which lie on integer planes), and exactly on the others. So two rays with equal
///     RayKey()s get the same calls f(ta, tb), and a caller may reuse the first one's spans:
///     in an orthographic view along an axis, the rays through one voxel column (about 14 of
///     them at 3.8 pixels per voxel) share their spans.
///   - markVoxels() of many boxes at once runs on every core: first, in order, each group a
///     box meets becomes full or gets its mask; then the blocks are marked per column of
///     groups, one task per column, so that no two tasks write one group.
///   - Callers keep a margin of at least one voxel between marked data and what a gap may
///     read (Render's skipping marks one voxel beyond what its stencils read, on either
///     side: detail::SkipStructure): a position that rounding puts just outside the marked
///     region is then still exact. Without the margin only rays along one axis within 2^18
///     voxels of the origin are exact (detail::SkipStructure::marginFreeExact).
///
/// Memory: 4 bytes per group of the domain (a 1024^3 domain: 16 KiB) plus about 9 KiB per
/// partly marked group. make() declines domains of more than @a maxGroups groups (the caller then
/// uses OpenVDB's VolumeRayIntersector over a sparse mask instead).
#pragma once

#include "vdbc/core/Inline.h"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

namespace vdbc {

class BlockOccupancy
{
public:
    static constexpr int kLog2Block = 2; ///< a block is 4 voxels wide
    static constexpr int kLog2Group = 4; ///< a group is 16 blocks wide
    static constexpr size_t kDefaultMaxGroups = size_t(1) << 24; ///< 64 MB of group table

    /// An empty structure over the blocks of @a domain (voxels, inclusive), or nullopt when the
    /// domain has more than @a maxGroups groups or is empty.
    static std::optional<BlockOccupancy> make(const openvdb::CoordBBox& domain,
                                              size_t maxGroups = kDefaultMaxGroups);
    /// Whether make() would accept @a domain (without allocating).
    static bool fits(const openvdb::CoordBBox& domain, size_t maxGroups = kDefaultMaxGroups);

    /// Mark every block of the domain that meets @a voxels (inclusive box; may reach outside
    /// the domain, the part outside is ignored), and the voxels of @a voxels in its voxel box.
    void markVoxels(const openvdb::CoordBBox& voxels);
    /// markVoxels() for each of @a count boxes (the same marks in any order), on every core
    /// (TBB), a column of groups per task.
    void markVoxels(const openvdb::CoordBBox* voxels, size_t count);
    /// After the marking: groups whose every block in the domain is marked whole (its voxel
    /// box the whole block) become full (the walk then needs no block level there). spans() is
    /// right before it too, only slower.
    void finish();

    /// No block is marked.
    bool empty() const;
    /// Every block of the domain is marked (after finish()).
    bool coversAll() const;
    /// Whether block @a b (block coordinates, inside the domain's blocks) is marked.
    bool isMarked(const openvdb::Coord& b) const;
    /// The voxel box of block @a b (voxels, inclusive; empty when the block is not marked).
    openvdb::CoordBBox voxelBox(const openvdb::Coord& b) const;
    /// The blocks of the domain, inclusive (block coordinates).
    const openvdb::CoordBBox& blocks() const { return mBlocks; }
    /// Whether the column of blocks along axis @a a through @a eye (its blocks on the other
    /// two axes, floor(eye / 4)) may hold a marked block: false only when the column lies in
    /// the domain and none of its blocks is marked (finish() builds the maps; before it, and
    /// outside the domain, true).
    VDBC_ALWAYS_INLINE bool columnMarked(int a, const openvdb::Vec3d& eye) const
    {
        const std::vector<uint64_t>& map = mColumns[size_t(a)];
        if (map.empty()) return true;
        const int u = a == 0 ? 1 : 0, v = a == 2 ? 1 : 2;
        constexpr double kInvBlock = 1.0 / double(kBlockDim);
        const double bu = std::floor(eye[u] * kInvBlock), bv = std::floor(eye[v] * kInvBlock);
        if (!(bu >= double(mBlocks.min()[u]) && bu <= double(mBlocks.max()[u]) &&
              bv >= double(mBlocks.min()[v]) && bv <= double(mBlocks.max()[v]))) {
            return true;
        }
        const size_t bit = columnBit(a, int(bu), int(bv));
        return (map[bit >> 6] >> (bit & 63)) & 1u;
    }

    /// What spans() reads of a ray (see the file's contract): dir and [t0, t1] exactly, the
    /// eye exactly on axes where dir is not 0 and as its floor on the others. Two rays with
    /// equal keys get the same spans.
    struct RayKey
    {
        double eye[3], dir[3], t0, t1;

        RayKey(const openvdb::Vec3d& e, const openvdb::Vec3d& d, double a, double b)
            : t0(a), t1(b)
        {
            for (int i = 0; i < 3; ++i) {
                dir[i] = d[i];
                eye[i] = d[i] == 0.0 ? std::floor(e[i]) : e[i];
            }
        }
        /// A hash of the bits, every bit of it mixed (equal keys that differ in the sign of a
        /// zero hash apart). The floors of integer-valued eyes differ only in their high bits,
        /// so the product's high bits are folded down (MurmurHash3's finaliser).
        uint64_t hash() const
        {
            uint64_t h = 0;
            for (const double* x : {eye, eye + 1, eye + 2, dir, dir + 1, dir + 2, &t0, &t1}) {
                uint64_t b;
                std::memcpy(&b, x, sizeof b);
                h = (h ^ b) * 0x9E3779B97F4A7C15ull;
                h ^= h >> 32;
            }
            h ^= h >> 33;
            h *= 0xFF51AFD7ED558CCDull;
            h ^= h >> 33;
            return h;
        }
        /// Value equality (a NaN equals nothing, so such a key is never reused; -0.0 equals
        /// 0.0, which spans() treats alike).
        bool operator==(const RayKey& o) const
        {
            return eye[0] == o.eye[0] && eye[1] == o.eye[1] && eye[2] == o.eye[2] &&
                   dir[0] == o.dir[0] && dir[1] == o.dir[1] && dir[2] == o.dir[2] &&
                   t0 == o.t0 && t1 == o.t1;
        }
    };

    /// The pieces of [t0, t1] (t0 <= t1, a ray already clipped to the domain) in marked blocks,
    /// as f(ta, tb) in increasing order (see the file's contract). @a dir must not be zero.
    template<class F>
    void spans(const openvdb::Vec3d& eye, const openvdb::Vec3d& dir, double t0, double t1,
               F&& f) const
    {
        const openvdb::Vec3d inv = inverse(dir);
        const int axis = soleAxis(dir);
        if (axis >= 0) {
            spansAlong(axis, eye, dir, inv, t0, t1, f);
        } else {
            walkSpans(eye, dir, inv, t0, t1, f);
        }
    }

    /// The one axis along which @a dir moves (finitely), when it is parallel to the other two;
    /// else -1.
    static int soleAxis(const openvdb::Vec3d& dir)
    {
        int axis = -1;
        for (int a = 0; a < 3; ++a) {
            if (dir[a] == 0.0) continue;
            if (axis >= 0 || !std::isfinite(dir[a])) return -1;
            axis = a;
        }
        return axis;
    }

    /// spans() by the DDA at both levels whatever the direction, a call per marked block (no
    /// run of whole blocks joined): the reference that spans() of a ray along an axis is
    /// tested against.
    template<class F>
    void spansByDda(const openvdb::Vec3d& eye, const openvdb::Vec3d& dir, double t0, double t1,
                    F&& f) const
    {
        walkSpans(eye, dir, inverse(dir), t0, t1, f);
    }

private:
    static openvdb::Vec3d inverse(const openvdb::Vec3d& dir)
    {
        openvdb::Vec3d inv;
        for (int a = 0; a < 3; ++a) {
            inv[a] = dir[a] != 0.0 ? 1.0 / dir[a] : std::numeric_limits<double>::infinity();
        }
        return inv;
    }


    /// Group @a g's part of the walk, [ta, tb]: nothing if it is empty, one piece if it is
    /// full, else the ray clipped to the box of its marked blocks handed to
    /// blocks(mask index, first block, box, sa, sb) (a ray that misses the box: no call).
    template<class F, class B>
    VDBC_ALWAYS_INLINE void visitGroup(const openvdb::Coord& g, double ta, double tb,
                                       const openvdb::Vec3d& eye, const openvdb::Vec3d& dir,
                                       const openvdb::Vec3d& inv, F& f, B&& blocks) const
    {
        const int32_t e = mGroups[groupIndex(g)];
        if (e == kEmpty) return;
        if (e == kFull) {
            f(ta, tb);
            return;
        }
        // Only the box of the group's marked blocks: a ray that misses it takes no block step
        // there, and one that crosses it walks only its blocks
        const openvdb::CoordBBox& box = mMarkedBoxes[size_t(e)];
        double sa = ta, sb = tb;
        for (int a = 0; a < 3; ++a) {
            constexpr double kSize = double(1 << kLog2Block);
            if (!clipToSlab(eye, dir, inv, a, double(box.min()[a]) * kSize,
                            double(box.max()[a] + 1) * kSize, sa, sb)) {
                return;
            }
        }
        if (!(sa <= sb)) return;
        blocks(e, firstBlock(g), box, sa, sb);
    }

    /// A marked block @a b's part of the walk, [ba, bb] (@a code its voxel box): the part
    /// clipped to its voxel box, axis by axis, if the ray meets that.
    template<class F>
    static VDBC_ALWAYS_INLINE void visitPartBlock(const openvdb::Coord& b, uint16_t code,
                                                  double ba, double bb,
                                                  const openvdb::Vec3d& eye,
                                                  const openvdb::Vec3d& dir,
                                                  const openvdb::Vec3d& inv, F& f)
    {
        for (int a = 0; a < 3; ++a) {
            const unsigned slices = (code >> (4 * a)) & 0xFu;
            if (slices == 0xFu) continue;
            const int lo = __builtin_ctz(slices), hi = 31 - __builtin_clz(slices);
            if (!clipToSlab(eye, dir, inv, a, double(b[a] * kBlockDim + lo),
                            double(b[a] * kBlockDim + hi + 1), ba, bb)) {
                return;
            }
        }
        if (ba <= bb) f(ba, bb);
    }

    /// spansByDda(), given the direction's inverse.
    template<class F>
    void walkSpans(const openvdb::Vec3d& eye, const openvdb::Vec3d& dir,
                   const openvdb::Vec3d& inv, double t0, double t1, F& f) const
    {
        const openvdb::Coord gLo = mBlocks.min() >> kLog2Group, gHi = mBlocks.max() >> kLog2Group;
        walk<kLog2Block + kLog2Group>(eye, dir, inv, t0, t1, gLo, gHi,
                                      [&](const openvdb::Coord& g, double ta, double tb) {
            visitGroup(g, ta, tb, eye, dir, inv, f,
                       [&](int32_t e, const openvdb::Coord& g0, const openvdb::CoordBBox& box,
                           double sa, double sb) {
                const Mask& m = mMasks[size_t(e)];
                const SubBoxes& boxes = *mSubBoxes[size_t(e)];
                walk<kLog2Block>(eye, dir, inv, sa, sb, box.min(), box.max(),
                                 [&](const openvdb::Coord& b, double ba, double bb) {
                    const int bit = bitIndex(b - g0);
                    if (!testBit(m, bit)) return;
                    if (testBit(m, bit, true)) {
                        f(ba, bb);
                    } else {
                        visitPartBlock(b, boxes[size_t(bit)], ba, bb, eye, dir, inv, f);
                    }
                });
            });
        });
    }

    /// spans() of a ray that moves along axis @a a alone, with the very times of
    /// spansByDda(), the walk's pieces of consecutive whole blocks joined (they touch). The
    /// groups: walk() on one axis. The blocks of a partly marked group: the ray's column of
    /// the group's mask (16 bits), its marked blocks taken in order from the one the walk
    /// starts in, each with the times the walk gives it. Those follow from the walk's rule
    /// (tn = max(t, min(exit, sb)), the exits increasing along the ray): the start block
    /// begins at sa and any later block c at max(sa, exit of the block before c); block c is
    /// reached if sa < sb and that exit is < sb; it ends at max(its start, min(its exit, sb)).
    template<class F>
    void spansAlong(int a, const openvdb::Vec3d& eye, const openvdb::Vec3d& dir,
                    const openvdb::Vec3d& inv, double t0, double t1, F& f) const
    {
        // A column without a marked block has no span: one bit instead of the walk
        if (!columnMarked(a, eye)) return;
        const int step = dir[a] > 0.0 ? 1 : -1;
        const openvdb::Coord gLo = mBlocks.min() >> kLog2Group, gHi = mBlocks.max() >> kLog2Group;
        if (a == 2) {
            // The walk waits on the first read of each partly marked group's marks and voxel
            // boxes (its own cache lines, a group apart): asked for all of the column's
            // groups at once, so that the misses overlap. Along z the column's 16 marks and 16
            // voxel boxes are contiguous (bits and entries (i * 16 + j) * 16 + k)
            const openvdb::Coord c = startCell<kLog2Block>(eye, dir, t0, mBlocks.min(), mBlocks.max());
            openvdb::Coord g = c >> kLog2Group;
            const int base = bitIndex(c - firstBlock(g)) & ~((1 << kLog2Group) - 1);
            for (int z = gLo[2]; z <= gHi[2]; ++z) {
                g[2] = z;
                const int32_t e = mGroups[groupIndex(g)];
                if (e < 0) continue;
                __builtin_prefetch(&mMasks[size_t(e)][size_t(2 * (base >> 6))]);
                __builtin_prefetch(&(*mSubBoxes[size_t(e)])[size_t(base)]);
            }
        }
        walkAlong<kLog2Block + kLog2Group>(a, step, eye, dir, inv, t0, t1, gLo, gHi,
                                           [&](const openvdb::Coord& g, double ta, double tb) {
            visitGroup(g, ta, tb, eye, dir, inv, f,
                       [&](int32_t e, const openvdb::Coord& g0, const openvdb::CoordBBox& box,
                           double sa, double sb) {
                // The start block, as walk() finds it (on the other axes the eye's block,
                // inside the box: the clip above tested that)
                openvdb::Coord b = startCell<kLog2Block>(eye, dir, sa, box.min(), box.max());
                const openvdb::Coord l = b - g0;
                const int j0 = l[a];
                // The column's marks (bit j: the block at j along the axis)
                const Mask& m = mMasks[size_t(e)];
                uint32_t column = 0, wholes = 0;
                if (a == 2) {
                    const int base = bitIndex(openvdb::Coord(l[0], l[1], 0));
                    const size_t w = size_t(2 * (base >> 6));
                    column = uint32_t(m[w] >> (base & 63)) & 0xFFFFu;
                    wholes = uint32_t(m[w + 1] >> (base & 63)) & 0xFFFFu;
                } else {
                    openvdb::Coord c = l;
                    for (int j = 0; j < (1 << kLog2Group); ++j) {
                        c[a] = j;
                        const int bit = bitIndex(c);
                        column |= uint32_t(testBit(m, bit)) << j;
                        wholes |= uint32_t(testBit(m, bit, true)) << j;
                    }
                }
                // In the walk's order (bit i: the i-th block along the ray), from the start
                // block on
                if (step < 0) {
                    column = reverse16(column);
                    wholes = reverse16(wholes);
                }
                const int i0 = step > 0 ? j0 : 15 - j0;
                column &= ~((1u << i0) - 1u);
                wholes &= column;
                const SubBoxes& boxes = *mSubBoxes[size_t(e)];
                auto cellOf = [&](int i) VDBC_INLINE_LAMBDA {
                    return g0[a] + (step > 0 ? i : 15 - i);
                };
                auto exitTime = [&](int cell) VDBC_INLINE_LAMBDA {
                    return (double(step > 0 ? cell + 1 : cell) * kBlockDim - eye[a]) * inv[a];
                };
                while (column) {
                    const int i = __builtin_ctz(column);
                    b[a] = cellOf(i);
                    double ba = sa;
                    if (i != i0) {
                        const double before = exitTime(b[a] - step);
                        if (!(sa < sb) || before >= sb) return; // the walk ended before b
                        ba = std::max(sa, before);
                    }
                    if ((wholes >> i) & 1u) {
                        // The run of whole blocks from b on, one piece: it ends where the
                        // walk's piece of its last block (or of the block where the walk
                        // stops, which then ends at sb) ends
                        const int last = i + __builtin_ctz(~(wholes >> i)) - 1;
                        f(ba, std::max(ba, std::min(exitTime(cellOf(last)), sb)));
                        column &= ~((2u << last) - 1u);
                        continue;
                    }
                    visitPartBlock(b, boxes[size_t(bitIndex(b - g0))], ba,
                                   std::max(ba, std::min(exitTime(b[a]), sb)), eye, dir, inv, f);
                    column &= column - 1u;
                }
            });
        });
    }

    /// The bit of the column map of axis @a a for the blocks (@a bu, @a bv) on its other two
    /// axes (u < v), inside the domain.
    size_t columnBit(int a, int bu, int bv) const
    {
        const int u = a == 0 ? 1 : 0, v = a == 2 ? 1 : 2;
        return size_t(bu - mBlocks.min()[u]) * size_t(mBlocks.dim()[v]) +
               size_t(bv - mBlocks.min()[v]);
    }
    /// finish()'s column map of axis @a a.
    void buildColumns(int a);

    static constexpr int32_t kEmpty = -1, kFull = -2;
    static constexpr int kGroupBlocks = 1 << (3 * kLog2Group); ///< 4096
    static constexpr int kBlockDim = 1 << kLog2Block;
    /// The marked blocks of a partly marked group, and which of them are whole (their voxel box
    /// the whole block, so that the walk needs no voxel box there): per 64 blocks (block bit
    /// (i * 16 + j) * 16 + k), word 2w the marks of blocks 64w.., word 2w + 1 the whole ones,
    /// side by side so that the walk reads both from one cache line.
    using Mask = std::array<uint64_t, 2 * kGroupBlocks / 64>;
    /// Per block of a group (index as the mask's bits), its voxel box, local to the block:
    /// bits 4a..4a+3 hold the voxel slices 0..3 of the block on axis a that marked boxes
    /// covered; the box spans the lowest to the highest (the union of two boxes' codes is
    /// their OR). 0 for an unmarked block.
    using SubBoxes = std::array<uint16_t, kGroupBlocks>;
    static constexpr uint16_t kWholeBlock = 0xFFF; ///< slices 0..3 on every axis

    /// The blocks and groups of the domain that @a voxels meets; false if none.
    bool groupRange(const openvdb::CoordBBox& voxels, openvdb::Coord& bLo, openvdb::Coord& bHi,
                    openvdb::Coord& gLo, openvdb::Coord& gHi) const;
    /// Before marking @a voxels in group @a g: make the group full if the box covers its
    /// every voxel in the domain, else give it a mask (its voxel boxes left for
    /// allocateSubBoxes()) if it has none.
    void prepareGroup(const openvdb::CoordBBox& voxels, const openvdb::Coord& g);
    /// Zeroed voxel boxes for the masks from index @a from on.
    void allocateSubBoxes(size_t from);
    /// Mark the blocks [bLo, bHi] (those of @a voxels) that lie in group @a g, prepared.
    void markInGroup(const openvdb::CoordBBox& voxels, const openvdb::Coord& bLo,
                     const openvdb::Coord& bHi, const openvdb::Coord& g);

    /// The first block of group @a g (g * 16, written without shifting a negative value).
    static openvdb::Coord firstBlock(const openvdb::Coord& g)
    {
        constexpr int n = 1 << kLog2Group;
        return openvdb::Coord(g[0] * n, g[1] * n, g[2] * n);
    }

    /// Narrow [ta, tb] to the ray's times inside the slab p0 <= x_a < p1 of axis @a a (@a inv
    /// the reciprocal direction). A ray parallel to the slab lies inside it or misses it
    /// whole: false when it misses.
    static VDBC_ALWAYS_INLINE bool clipToSlab(const openvdb::Vec3d& eye, const openvdb::Vec3d& dir,
                                              const openvdb::Vec3d& inv, int a, double p0,
                                              double p1, double& ta, double& tb)
    {
        if (dir[a] == 0.0) return eye[a] >= p0 && eye[a] < p1;
        double tn = (p0 - eye[a]) * inv[a], tf = (p1 - eye[a]) * inv[a];
        if (tn > tf) std::swap(tn, tf);
        ta = std::max(ta, tn);
        tb = std::min(tb, tf);
        return true;
    }

    /// The 16 bits of @a x in reverse order.
    static VDBC_ALWAYS_INLINE uint32_t reverse16(uint32_t x)
    {
        static_assert(kLog2Group == 4, "16 blocks a group");
        x = ((x & 0x5555u) << 1) | ((x >> 1) & 0x5555u);
        x = ((x & 0x3333u) << 2) | ((x >> 2) & 0x3333u);
        x = ((x & 0x0F0Fu) << 4) | ((x >> 4) & 0x0F0Fu);
        return ((x & 0x00FFu) << 8) | ((x >> 8) & 0x00FFu);
    }

    static VDBC_ALWAYS_INLINE int bitIndex(const openvdb::Coord& l)
    {
        return (((l[0] << kLog2Group) | l[1]) << kLog2Group) | l[2];
    }

    /// Whether the block of bit @a bit is marked (@a whole false) or whole (true).
    static VDBC_ALWAYS_INLINE bool testBit(const Mask& m, int bit, bool whole = false)
    {
        return (m[size_t(2 * (bit >> 6) + (whole ? 1 : 0))] >> (bit & 63)) & 1u;
    }
    static VDBC_ALWAYS_INLINE bool testBit(const Mask& m, const openvdb::Coord& l)
    {
        return testBit(m, bitIndex(l));
    }

    size_t groupIndex(const openvdb::Coord& g) const
    {
        const openvdb::Coord l = g - (mBlocks.min() >> kLog2Group);
        return (size_t(l[0]) * size_t(mGroupDim[1]) + size_t(l[1])) * size_t(mGroupDim[2]) +
               size_t(l[2]);
    }

    /// A DDA over cells 2^Log2Size voxels wide, limited to the cells [lo, hi] (inclusive):
    /// visit(cell, ta, tb) for each cell the ray crosses in [t0, t1], in order, with
    /// consecutive cells sharing their boundary time. The start cell is where eye + t0 dir
    /// rounds to, clamped into [lo, hi]; the walk ends at t1 or on leaving [lo, hi].
    /// The cell (2^Log2Size voxels wide) where eye + t dir rounds to, clamped into [lo, hi].
    template<int Log2Size>
    static VDBC_ALWAYS_INLINE openvdb::Coord startCell(const openvdb::Vec3d& eye,
                                                       const openvdb::Vec3d& dir, double t,
                                                       const openvdb::Coord& lo,
                                                       const openvdb::Coord& hi)
    {
        constexpr double kInvSize = 1.0 / double(1 << Log2Size);
        openvdb::Coord c;
        for (int a = 0; a < 3; ++a) {
            const double p = eye[a] + dir[a] * t;
            const double cell = std::floor(p * kInvSize); // exact: the size is a power of 2
            c[a] = cell < double(lo[a]) ? lo[a] : (cell > double(hi[a]) ? hi[a] : int(cell));
        }
        return c;
    }

    /// A DDA over cells 2^Log2Size voxels wide, limited to the cells [lo, hi] (inclusive):
    /// visit(cell, ta, tb) for each cell the ray crosses in [t0, t1], in order, with
    /// consecutive cells sharing their boundary time. The start cell is startCell(t0); the
    /// walk ends at t1 or on leaving [lo, hi].
    template<int Log2Size, class V>
    static VDBC_ALWAYS_INLINE void walk(const openvdb::Vec3d& eye, const openvdb::Vec3d& dir,
                                        const openvdb::Vec3d& inv, double t0, double t1,
                                        const openvdb::Coord& lo, const openvdb::Coord& hi,
                                        V&& visit)
    {
        constexpr double kSize = double(1 << Log2Size);
        openvdb::Coord c = startCell<Log2Size>(eye, dir, t0, lo, hi);
        int step[3];
        double tMax[3];
        for (int a = 0; a < 3; ++a) {
            if (dir[a] > 0.0) {
                step[a] = 1;
                tMax[a] = (double(c[a] + 1) * kSize - eye[a]) * inv[a];
            } else if (dir[a] < 0.0) {
                step[a] = -1;
                tMax[a] = (double(c[a]) * kSize - eye[a]) * inv[a];
            } else {
                step[a] = 0;
                tMax[a] = std::numeric_limits<double>::infinity();
            }
        }
        double t = t0;
        for (;;) {
            const int m = tMax[0] < tMax[1] ? (tMax[0] < tMax[2] ? 0 : 2)
                                            : (tMax[1] < tMax[2] ? 1 : 2);
            const double tn = std::max(t, std::min(tMax[m], t1));
            visit(c, t, tn);
            if (tn >= t1) return;
            c[m] += step[m];
            if (c[m] < lo[m] || c[m] > hi[m]) return;
            t = tn;
            tMax[m] = (double(step[m] > 0 ? c[m] + 1 : c[m]) * kSize - eye[m]) * inv[m];
        }
    }

    /// walk() of a ray that moves along axis @a a alone (@a step its sign): the same cells and
    /// times (walk() then always steps on @a a: the other axes' face times are infinite).
    template<int Log2Size, class V>
    static VDBC_ALWAYS_INLINE void walkAlong(int a, int step, const openvdb::Vec3d& eye,
                                             const openvdb::Vec3d& dir,
                                             const openvdb::Vec3d& inv, double t0, double t1,
                                             const openvdb::Coord& lo, const openvdb::Coord& hi,
                                             V&& visit)
    {
        constexpr double kSize = double(1 << Log2Size);
        openvdb::Coord c = startCell<Log2Size>(eye, dir, t0, lo, hi);
        auto exitTime = [&](int cell) VDBC_INLINE_LAMBDA {
            return (double(step > 0 ? cell + 1 : cell) * kSize - eye[a]) * inv[a];
        };
        double tMax = exitTime(c[a]);
        double t = t0;
        for (;;) {
            const double tn = std::max(t, std::min(tMax, t1));
            visit(c, t, tn);
            if (tn >= t1) return;
            c[a] += step;
            if (c[a] < lo[a] || c[a] > hi[a]) return;
            t = tn;
            tMax = exitTime(c[a]);
        }
    }

    openvdb::CoordBBox mBlocks;          ///< the domain's blocks
    openvdb::Coord mGroupDim;            ///< groups per axis
    std::vector<int32_t> mGroups;        ///< per group: kEmpty, kFull or an index into mMasks
    std::vector<Mask> mMasks;            ///< the blocks of partly marked groups
    std::vector<std::unique_ptr<SubBoxes>> mSubBoxes; ///< per mask: its blocks' voxel boxes
    std::vector<openvdb::CoordBBox> mMarkedBoxes; ///< per mask: the box of its marked blocks
    /// Per axis a, after finish(): a bit per column of blocks along a (columnBit()), set when
    /// one of the column's blocks is marked. Empty before finish() and after a later mark.
    std::array<std::vector<uint64_t>, 3> mColumns;
};

} // namespace vdbc
