#include "BlockOccupancy.h"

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

void BlockOccupancy::markVoxels(const CoordBBox& voxels)
{
    if (voxels.empty()) return;
    const Coord bLo = Coord::maxComponent(voxels.min() >> kLog2Block, mBlocks.min());
    const Coord bHi = Coord::minComponent(voxels.max() >> kLog2Block, mBlocks.max());
    if (bLo.x() > bHi.x() || bLo.y() > bHi.y() || bLo.z() > bHi.z()) return;
    const Coord gLo = bLo >> kLog2Group, gHi = bHi >> kLog2Group;
    constexpr int n = 1 << kLog2Group;
    for (int gx = gLo.x(); gx <= gHi.x(); ++gx)
        for (int gy = gLo.y(); gy <= gHi.y(); ++gy)
            for (int gz = gLo.z(); gz <= gHi.z(); ++gz) {
                const Coord g(gx, gy, gz);
                int32_t& e = mGroups[groupIndex(g)];
                if (e == kFull) continue;
                // The group's blocks inside the domain, and the part of them to mark
                const Coord g0 = firstBlock(g);
                const Coord inLo = Coord::maxComponent(g0, mBlocks.min());
                const Coord inHi = Coord::minComponent(g0.offsetBy(n - 1), mBlocks.max());
                const Coord lo = Coord::maxComponent(inLo, bLo), hi = Coord::minComponent(inHi, bHi);
                if (lo == inLo && hi == inHi) {
                    e = kFull; // (a mask it had stays unused)
                    continue;
                }
                if (e == kEmpty) {
                    e = int32_t(mMasks.size());
                    mMasks.push_back(Mask{});
                    mMarkedBoxes.emplace_back(); // empty
                }
                Mask& m = mMasks[size_t(e)];
                mMarkedBoxes[size_t(e)].expand(CoordBBox(lo, hi));
                for (int x = lo.x(); x <= hi.x(); ++x)
                    for (int y = lo.y(); y <= hi.y(); ++y)
                        for (int z = lo.z(); z <= hi.z(); ++z) {
                            const Coord l = Coord(x, y, z) - g0;
                            const int bit = (((l[0] << kLog2Group) | l[1]) << kLog2Group) | l[2];
                            m[size_t(bit >> 6)] |= uint64_t(1) << (bit & 63);
                        }
            }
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
                // outside the domain are never set)
                const Coord g0 = firstBlock(g);
                const Coord inLo = Coord::maxComponent(g0, mBlocks.min());
                const Coord inHi = Coord::minComponent(g0.offsetBy(n - 1), mBlocks.max());
                const int64_t inDomain = int64_t(inHi.x() - inLo.x() + 1) *
                                         (inHi.y() - inLo.y() + 1) * (inHi.z() - inLo.z() + 1);
                int64_t marked = 0;
                for (uint64_t w : mMasks[size_t(e)]) marked += __builtin_popcountll(w);
                if (marked == inDomain) e = kFull;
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

} // namespace vdbc
