#include "vdbc/skip/BlockOccupancy.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace vdbc {

using openvdb::Coord;
using openvdb::CoordBBox;

namespace {

/// Groups per axis of @a domain's blocks; false when there are more than @a maxGroups.
bool groupDims(const CoordBBox& domain, size_t maxGroups, Coord& dim, size_t& count)
{
    if (domain.empty()) return false;
    constexpr int kShift = BlockOccupancy::kLog2Block + BlockOccupancy::kLog2Group;
    const Coord gLo = domain.min() >> kShift, gHi = domain.max() >> kShift;
    count = 1;
    for (int a = 0; a < 3; ++a) {
        dim[a] = gHi[a] - gLo[a] + 1;
        count *= size_t(dim[a]);
        if (count > maxGroups) return false;
    }
    return true;
}

} // namespace

bool BlockOccupancy::fits(const CoordBBox& domain, size_t maxGroups)
{
    Coord dim;
    size_t n;
    return groupDims(domain, maxGroups, dim, n);
}

std::optional<BlockOccupancy> BlockOccupancy::make(const CoordBBox& domain, size_t maxGroups)
{
    BlockOccupancy o;
    size_t n;
    if (!groupDims(domain, maxGroups, o.mGroupDim, n)) return std::nullopt;
    o.mBlocks = CoordBBox(domain.min() >> kLog2Block, domain.max() >> kLog2Block);
    o.mGroups.assign(n, kEmpty);
    return o;
}

bool BlockOccupancy::groupRange(const CoordBBox& voxels, Coord& bLo, Coord& bHi, Coord& gLo,
                                Coord& gHi) const
{
    if (voxels.empty()) return false;
    bLo = Coord::maxComponent(voxels.min() >> kLog2Block, mBlocks.min());
    bHi = Coord::minComponent(voxels.max() >> kLog2Block, mBlocks.max());
    if (bLo.x() > bHi.x() || bLo.y() > bHi.y() || bLo.z() > bHi.z()) return false;
    gLo = bLo >> kLog2Group;
    gHi = bHi >> kLog2Group;
    return true;
}

void BlockOccupancy::prepareGroup(const CoordBBox& voxels, const Coord& g)
{
    int32_t& e = mGroups[groupIndex(g)];
    if (e == kFull) return;
    // Full when the box covers every voxel of the group's blocks in the domain
    const Coord g0 = firstBlock(g);
    const Coord inLo = Coord::maxComponent(g0, mBlocks.min());
    const Coord inHi = Coord::minComponent(g0.offsetBy((1 << kLog2Group) - 1), mBlocks.max());
    bool whole = true;
    for (int a = 0; a < 3 && whole; ++a) {
        whole = voxels.min()[a] <= inLo[a] * kBlockDim &&
                voxels.max()[a] >= inHi[a] * kBlockDim + kBlockDim - 1;
    }
    if (whole) {
        e = kFull; // (a mask it had stays unused)
    } else if (e == kEmpty) {
        e = int32_t(mMasks.size());
        mMasks.push_back(Mask{});
        mSubBoxes.emplace_back(); // allocated by the caller
        mMarkedBoxes.emplace_back(); // empty
    }
}

void BlockOccupancy::markInGroup(const CoordBBox& voxels, const Coord& bLo, const Coord& bHi,
                                 const Coord& g)
{
    const int32_t e = mGroups[groupIndex(g)];
    if (e < 0) return; // full (prepareGroup made every group it meets full or masked)
    // The group's blocks that the box meets
    const Coord g0 = firstBlock(g);
    const Coord lo = Coord::maxComponent(g0, bLo);
    const Coord hi = Coord::minComponent(g0.offsetBy((1 << kLog2Group) - 1), bHi);
    // The voxel-box code of block x on axis a: the slices of the block the box covers
    auto axisCode = [&](int a, int x) {
        const int v0 = x * kBlockDim;
        const int vLo = std::max(voxels.min()[a] - v0, 0);
        const int vHi = std::min(voxels.max()[a] - v0, kBlockDim - 1);
        return uint16_t(((2u << vHi) - (1u << vLo)) << (4 * a));
    };
    Mask& m = mMasks[size_t(e)];
    SubBoxes& boxes = *mSubBoxes[size_t(e)];
    mMarkedBoxes[size_t(e)].expand(CoordBBox(lo, hi));
    // The z codes of the run of blocks, once (a box spans a few blocks)
    uint16_t zCodes[1 << kLog2Group];
    for (int z = lo.z(); z <= hi.z(); ++z) zCodes[z - lo.z()] = axisCode(2, z);
    for (int x = lo.x(); x <= hi.x(); ++x) {
        const uint16_t cx = axisCode(0, x);
        for (int y = lo.y(); y <= hi.y(); ++y) {
            const uint16_t cxy = uint16_t(cx | axisCode(1, y));
            const int row = bitIndex(Coord(x, y, lo.z()) - g0);
            for (int z = 0; z <= hi.z() - lo.z(); ++z) {
                const int bit = row + z;
                const uint16_t code = uint16_t(boxes[size_t(bit)] | cxy | zCodes[z]);
                boxes[size_t(bit)] = code;
                const uint64_t b = uint64_t(1) << (bit & 63);
                m[size_t(2 * (bit >> 6))] |= b;
                if (code == kWholeBlock) m[size_t(2 * (bit >> 6) + 1)] |= b;
            }
        }
    }
}

void BlockOccupancy::allocateSubBoxes(size_t from)
{
    // Zeroed (unmarked) on every core: most of the cost is the first touch of their pages
    tbb::parallel_for(tbb::blocked_range<size_t>(from, mSubBoxes.size(), 16),
                      [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) mSubBoxes[i] = std::make_unique<SubBoxes>();
    });
}

void BlockOccupancy::markVoxels(const CoordBBox& voxels)
{
    markVoxels(&voxels, 1);
}

void BlockOccupancy::markVoxels(const CoordBBox* voxels, size_t count)
{
    mColumns = {}; // built again by finish()
    // 1. In order, on one core: each group a box meets becomes full or gets its mask (cheap:
    //    a few groups per box)
    const size_t firstNew = mSubBoxes.size();
    Coord bLo, bHi, gLo, gHi;
    for (size_t i = 0; i < count; ++i) {
        if (!groupRange(voxels[i], bLo, bHi, gLo, gHi)) continue;
        for (int gx = gLo.x(); gx <= gHi.x(); ++gx)
            for (int gy = gLo.y(); gy <= gHi.y(); ++gy)
                for (int gz = gLo.z(); gz <= gHi.z(); ++gz) prepareGroup(voxels[i], Coord(gx, gy, gz));
    }
    allocateSubBoxes(firstNew);
    // 2. The blocks. A handful of boxes (a tile, a test) in order, on this core
    if (count < 64) {
        for (size_t i = 0; i < count; ++i) {
            if (!groupRange(voxels[i], bLo, bHi, gLo, gHi)) continue;
            for (int gx = gLo.x(); gx <= gHi.x(); ++gx)
                for (int gy = gLo.y(); gy <= gHi.y(); ++gy)
                    for (int gz = gLo.z(); gz <= gHi.z(); ++gz) markInGroup(voxels[i], bLo, bHi, Coord(gx, gy, gz));
        }
        return;
    }
    //    Many: on every core, a column of groups (fixed gx, gy) per task, so that no two tasks
    //    write one group; the boxes bucketed by the columns they meet. The marks are unions
    //    (bits and voxel-box codes ORed), so the order does not matter
    const size_t columns = size_t(mGroupDim[0]) * size_t(mGroupDim[1]);
    const Coord gMin = mBlocks.min() >> kLog2Group;
    auto column = [&](int gx, int gy) { return size_t(gx - gMin[0]) * size_t(mGroupDim[1]) + size_t(gy - gMin[1]); };
    std::vector<uint32_t> start(columns + 1, 0);
    for (size_t i = 0; i < count; ++i) {
        if (!groupRange(voxels[i], bLo, bHi, gLo, gHi)) continue;
        for (int gx = gLo.x(); gx <= gHi.x(); ++gx)
            for (int gy = gLo.y(); gy <= gHi.y(); ++gy) ++start[column(gx, gy) + 1];
    }
    for (size_t c = 0; c < columns; ++c) start[c + 1] += start[c];
    std::vector<uint32_t> order(start[columns]);
    {
        std::vector<uint32_t> fill(start.begin(), start.end() - 1);
        for (size_t i = 0; i < count; ++i) {
            if (!groupRange(voxels[i], bLo, bHi, gLo, gHi)) continue;
            for (int gx = gLo.x(); gx <= gHi.x(); ++gx)
                for (int gy = gLo.y(); gy <= gHi.y(); ++gy) order[fill[column(gx, gy)]++] = uint32_t(i);
        }
    }
    auto markColumn = [&](size_t c) {
        const int gx = gMin[0] + int(c / size_t(mGroupDim[1]));
        const int gy = gMin[1] + int(c % size_t(mGroupDim[1]));
        Coord lo, hi, ggLo, ggHi;
        for (uint32_t k = start[c]; k != start[c + 1]; ++k) {
            const CoordBBox& box = voxels[order[k]];
            groupRange(box, lo, hi, ggLo, ggHi);
            for (int gz = ggLo.z(); gz <= ggHi.z(); ++gz) markInGroup(box, lo, hi, Coord(gx, gy, gz));
        }
    };
    tbb::parallel_for(tbb::blocked_range<size_t>(0, columns), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t c = r.begin(); c != r.end(); ++c) markColumn(c);
    });
}

void BlockOccupancy::finish()
{
    constexpr int n = 1 << kLog2Group;
    const Coord gLo = mBlocks.min() >> kLog2Group;
    for (int x = 0; x < mGroupDim[0]; ++x)
        for (int y = 0; y < mGroupDim[1]; ++y)
            for (int z = 0; z < mGroupDim[2]; ++z) {
                const Coord g = gLo + Coord(x, y, z);
                int32_t& e = mGroups[groupIndex(g)];
                if (e < 0) continue;
                // Full when the mask holds every block of the group inside the domain (bits
                // outside the domain are never set), each whole
                const Coord g0 = firstBlock(g);
                const Coord inLo = Coord::maxComponent(g0, mBlocks.min());
                const Coord inHi = Coord::minComponent(g0.offsetBy(n - 1), mBlocks.max());
                const int64_t inDomain = int64_t(inHi.x() - inLo.x() + 1) *
                                         (inHi.y() - inLo.y() + 1) * (inHi.z() - inLo.z() + 1);
                // (blocks outside the domain are never marked)
                const Mask& m = mMasks[size_t(e)];
                int64_t whole = 0;
                for (size_t w = 1; w < m.size(); w += 2) whole += __builtin_popcountll(m[w]);
                if (whole == inDomain) e = kFull;
            }
    // The column maps, one axis a task (each writes its own map)
    tbb::parallel_for(0, 3, [this](int a) { buildColumns(a); });
}

void BlockOccupancy::buildColumns(int a)
{
    constexpr int n = 1 << kLog2Group;
    const int u = a == 0 ? 1 : 0, v = a == 2 ? 1 : 2;
    const Coord bDim = mBlocks.dim();
    std::vector<uint64_t>& map = mColumns[size_t(a)];
    map.assign((size_t(bDim[u]) * size_t(bDim[v]) + 63) / 64, 0);
    auto set = [&](int bu, int bv) {
        const size_t bit = columnBit(a, bu, bv);
        map[bit >> 6] |= uint64_t(1) << (bit & 63);
    };
    const Coord gLo = mBlocks.min() >> kLog2Group;
    for (int x = 0; x < mGroupDim[0]; ++x)
        for (int y = 0; y < mGroupDim[1]; ++y)
            for (int z = 0; z < mGroupDim[2]; ++z) {
                const Coord g = gLo + Coord(x, y, z);
                const int32_t e = mGroups[groupIndex(g)];
                if (e == kEmpty) continue;
                const Coord g0 = firstBlock(g);
                if (e == kFull) { // every block of the group inside the domain
                    const Coord inLo = Coord::maxComponent(g0, mBlocks.min());
                    const Coord inHi = Coord::minComponent(g0.offsetBy(n - 1), mBlocks.max());
                    for (int bu = inLo[u]; bu <= inHi[u]; ++bu)
                        for (int bv = inLo[v]; bv <= inHi[v]; ++bv) set(bu, bv);
                    continue;
                }
                // The group's marks projected along a: proj[i] bit j for the blocks at
                // (g0[u] + i, g0[v] + j). Mask chunk (i, j) holds the 16 blocks (i, j, 0..15)
                // of x, y, z; blocks outside the domain are never marked
                const Mask& m = mMasks[size_t(e)];
                uint32_t proj[n] = {};
                for (int i = 0; i < n; ++i)
                    for (int j = 0; j < n; ++j) {
                        const int c = i * n + j;
                        const uint32_t chunk = uint32_t(m[size_t(2 * (c >> 2))] >> (16 * (c & 3))) & 0xFFFFu;
                        if (a == 2) {
                            proj[i] |= uint32_t(chunk != 0) << j;
                        } else if (a == 1) {
                            proj[i] |= chunk;
                        } else {
                            proj[j] |= chunk;
                        }
                    }
                for (int i = 0; i < n; ++i) {
                    for (uint32_t bits = proj[i]; bits; bits &= bits - 1u) {
                        set(g0[u] + i, g0[v] + __builtin_ctz(bits));
                    }
                }
            }
}

bool BlockOccupancy::empty() const
{
    return std::all_of(mGroups.begin(), mGroups.end(), [](int32_t e) { return e == kEmpty; });
}

bool BlockOccupancy::coversAll() const
{
    // finish() turns a group whose every block in the domain is marked into kFull
    return std::all_of(mGroups.begin(), mGroups.end(), [](int32_t e) { return e == kFull; });
}

bool BlockOccupancy::isMarked(const Coord& b) const
{
    const Coord g = b >> kLog2Group;
    const int32_t e = mGroups[groupIndex(g)];
    if (e == kEmpty || e == kFull) return e == kFull;
    return testBit(mMasks[size_t(e)], b - firstBlock(g));
}

CoordBBox BlockOccupancy::voxelBox(const Coord& b) const
{
    if (!isMarked(b)) return CoordBBox(); // empty
    const Coord v0(b[0] * kBlockDim, b[1] * kBlockDim, b[2] * kBlockDim);
    const Coord g = b >> kLog2Group;
    const int32_t e = mGroups[groupIndex(g)];
    const uint16_t code =
        e == kFull ? kWholeBlock : (*mSubBoxes[size_t(e)])[size_t(bitIndex(b - firstBlock(g)))];
    Coord lo, hi;
    for (int a = 0; a < 3; ++a) {
        const unsigned slices = (code >> (4 * a)) & 0xFu;
        lo[a] = v0[a] + __builtin_ctz(slices);
        hi[a] = v0[a] + 31 - __builtin_clz(slices);
    }
    return CoordBBox(lo, hi);
}

} // namespace vdbc
