// BlockOccupancy: the flat two-level block marks of empty-space skipping and the DDA that turns
// them into a ray's spans, against hand-computed spans and a brute-force walk along the ray.
#include <vdbc/skip/BlockOccupancy.h>
#include <vdbc/integrate/Sampling.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <utility>
#include <vector>

using namespace vdbc;
using openvdb::Coord;
using openvdb::CoordBBox;
using openvdb::Vec3d;

namespace {

constexpr int kB = 1 << BlockOccupancy::kLog2Block; // voxels per block edge

using Spans = std::vector<std::pair<double, double>>;

Spans spansOf(const BlockOccupancy& o, const Vec3d& eye, const Vec3d& dir, double t0, double t1)
{
    Spans s;
    o.spans(eye, dir, t0, t1, [&](double a, double b) { s.emplace_back(a, b); });
    return s;
}

/// The ray's piece inside the continuous box [lo, hi] (t >= 0), as the integrator clips.
bool clip(const Vec3d& eye, const Vec3d& dir, const Vec3d& lo, const Vec3d& hi, double& t0,
          double& t1)
{
    return clipToBox(IsRay{eye, dir}, lo, hi, t0, t1);
}

int floorDiv(double p) { return int(std::floor(p / double(kB))); }

/// A voxel of @a domain, uniformly (u01 a uniform on [0, 1)).
template<class Rng, class U>
Coord randomVoxel(const CoordBBox& domain, Rng& rng, U& u01)
{
    Coord v;
    for (int a = 0; a < 3; ++a) v[a] = domain.min()[a] + int(u01(rng) * domain.dim()[a]);
    return v;
}

/// Boxes to mark in @a domain: a full group (voxels 0..63), @a second, then @a count boxes at
/// random voxels, up to @a size voxels further on each axis (every tenth up to @a bigSize).
template<class Rng, class U>
std::vector<CoordBBox> groupAndRandomBoxes(const CoordBBox& domain, const CoordBBox& second,
                                           int count, int size, int bigSize, Rng& rng, U& u01)
{
    std::vector<CoordBBox> boxes;
    boxes.emplace_back(Coord(0, 0, 0), Coord(63, 63, 63));
    boxes.push_back(second);
    for (int i = 0; i < count; ++i) {
        const Coord lo = randomVoxel(domain, rng, u01);
        const int n = i % 10 == 0 ? bigSize : size;
        boxes.emplace_back(lo, lo.offsetBy(int(u01(rng) * n), int(u01(rng) * n), int(u01(rng) * n)));
    }
    return boxes;
}

} // namespace

TEST(BlockOccupancy, OneMarkedVoxelGivesItsExactSpan)
{
    // Voxel (10, 10, 10) lies in the block of voxels 8..11 on each axis (4^3 blocks), and is
    // that block's voxel box; a ray along +x at y = z = 10.5 from x = -5 is inside the voxel for
    // x in [10, 11): t in [15, 16]
    auto o = BlockOccupancy::make(CoordBBox(Coord(0), Coord(63)));
    ASSERT_TRUE(o);
    EXPECT_TRUE(o->empty());
    o->markVoxels(CoordBBox(Coord(10), Coord(10)));
    o->finish();
    EXPECT_FALSE(o->empty());
    EXPECT_FALSE(o->coversAll());
    EXPECT_TRUE(o->isMarked(Coord(2)));
    EXPECT_FALSE(o->isMarked(Coord(3, 2, 2)));
    EXPECT_EQ(o->voxelBox(Coord(2)), CoordBBox(Coord(10), Coord(10)));
    EXPECT_TRUE(o->voxelBox(Coord(3, 2, 2)).empty());
    const Spans s = spansOf(*o, Vec3d(-5.0, 10.5, 10.5), Vec3d(1.0, 0.0, 0.0), 5.0, 68.0);
    ASSERT_EQ(s.size(), 1u);
    EXPECT_EQ(s[0].first, 15.0);
    EXPECT_EQ(s[0].second, 16.0);
    // The opposite direction, from x = 70: x in [10, 11) is t in [59, 60]
    const Spans r = spansOf(*o, Vec3d(70.0, 10.5, 10.5), Vec3d(-1.0, 0.0, 0.0), 7.0, 70.0);
    ASSERT_EQ(r.size(), 1u);
    EXPECT_EQ(r[0].first, 59.0);
    EXPECT_EQ(r[0].second, 60.0);
    // An oblique ray, direction (1, 2, 0), from (0, -10.5, 10.5): x = t, y = 2 t - 10.5. It is
    // in the voxel's x slab for t in [10, 11] and in its y slab for t in [10.25, 10.75] (in
    // the block's, 8..12 on each axis, for t in [9.25, 11.25]): the piece [10.25, 10.75]
    const Spans q = spansOf(*o, Vec3d(0.0, -10.5, 10.5), Vec3d(1.0, 2.0, 0.0), 5.25, 37.0);
    ASSERT_EQ(q.size(), 1u);
    EXPECT_EQ(q[0].first, 10.25);
    EXPECT_EQ(q[0].second, 10.75);
    // A ray through the block beside the voxel (y = 11.5: the block's row 11, not in its box)
    // meets nothing, nor does one through the next block row (y = 12.5); nor one parallel to
    // the x-y plane at z = 9.5, beside the box
    EXPECT_TRUE(spansOf(*o, Vec3d(-5.0, 11.5, 10.5), Vec3d(1.0, 0.0, 0.0), 5.0, 68.0).empty());
    EXPECT_TRUE(spansOf(*o, Vec3d(-5.0, 12.5, 10.5), Vec3d(1.0, 0.0, 0.0), 5.0, 68.0).empty());
    EXPECT_TRUE(spansOf(*o, Vec3d(-5.0, 10.5, 9.5), Vec3d(1.0, 0.0, 0.0), 5.0, 68.0).empty());
}

TEST(BlockOccupancy, VoxelBoxesInOneBlockJoinAsTheirBoundingBox)
{
    // Voxels (10, 10, 10) and (8, 11, 10) in the block 8..11: its voxel box is x 8..10,
    // y 10..11, z 10. Along +x at y = z = 10.5 from x = -5: x in [8, 11), t in [13, 16]; at
    // y = 9.5 nothing. A box reaching beyond the block leaves only its part in the block
    auto o = BlockOccupancy::make(CoordBBox(Coord(0), Coord(63)));
    ASSERT_TRUE(o);
    o->markVoxels(CoordBBox(Coord(10), Coord(10)));
    o->markVoxels(CoordBBox(Coord(8, 11, 10), Coord(8, 11, 10)));
    o->markVoxels(CoordBBox(Coord(30, 30, 30), Coord(40, 33, 45)));
    o->finish();
    EXPECT_EQ(o->voxelBox(Coord(2)), CoordBBox(Coord(8, 10, 10), Coord(10, 11, 10)));
    const Spans s = spansOf(*o, Vec3d(-5.0, 10.5, 10.5), Vec3d(1.0, 0.0, 0.0), 5.0, 68.0);
    ASSERT_EQ(s.size(), 1u);
    EXPECT_EQ(s[0].first, 13.0);
    EXPECT_EQ(s[0].second, 16.0);
    EXPECT_TRUE(spansOf(*o, Vec3d(-5.0, 9.5, 10.5), Vec3d(1.0, 0.0, 0.0), 5.0, 68.0).empty());
    // Voxels 30..40 in x: blocks 7 (28..31: 30..31), 8, 9 (whole) and 10 (40..43: 40)
    EXPECT_EQ(o->voxelBox(Coord(7, 7, 7)), CoordBBox(Coord(30, 30, 30), Coord(31, 31, 31)));
    EXPECT_EQ(o->voxelBox(Coord(9, 8, 11)), CoordBBox(Coord(36, 32, 44), Coord(39, 33, 45)));
    EXPECT_EQ(o->voxelBox(Coord(10, 7, 8)), CoordBBox(Coord(40, 30, 32), Coord(40, 31, 35)));
    // Along +x at y = 31.5, z = 40.5: x in [30, 41), touching pieces per block
    const Spans b = spansOf(*o, Vec3d(0.0, 31.5, 40.5), Vec3d(1.0, 0.0, 0.0), 0.0, 63.0);
    ASSERT_FALSE(b.empty());
    EXPECT_EQ(b.front().first, 30.0);
    EXPECT_EQ(b.back().second, 41.0);
    for (size_t i = 1; i < b.size(); ++i) EXPECT_EQ(b[i].first, b[i - 1].second);
}

TEST(BlockOccupancy, AdjacentBlocksAcrossAGroupBoundaryTouch)
{
    // Voxels 60..67 in x: blocks 15 and 16, the last block of group 0 and the first of group 1
    // (a group is 64 voxels). The spans of consecutive blocks share their end time exactly
    auto o = BlockOccupancy::make(CoordBBox(Coord(0), Coord(127, 7, 7)));
    ASSERT_TRUE(o);
    o->markVoxels(CoordBBox(Coord(60, 0, 0), Coord(67, 0, 0)));
    o->finish();
    const Spans s = spansOf(*o, Vec3d(0.0, 0.5, 0.5), Vec3d(0.5, 0.0, 0.0), 0.0, 254.0);
    ASSERT_EQ(s.size(), 2u);
    EXPECT_EQ(s[0].first, 120.0); // x = 60
    EXPECT_EQ(s[0].second, 128.0); // x = 64, the group boundary
    EXPECT_EQ(s[1].first, 128.0);
    EXPECT_EQ(s[1].second, 136.0); // x = 68
}

TEST(BlockOccupancy, FullGroupsAndCoverage)
{
    // Domain 128 x 64 x 64 voxels: two groups. Marking the first group's voxels fills it; the
    // second, marked block by block in two halves, becomes full at finish()
    auto o = BlockOccupancy::make(CoordBBox(Coord(0), Coord(127, 63, 63)));
    ASSERT_TRUE(o);
    EXPECT_EQ(o->blocks(), CoordBBox(Coord(0), Coord(127 / kB, 63 / kB, 63 / kB)));
    o->markVoxels(CoordBBox(Coord(0), Coord(63)));
    o->finish();
    EXPECT_FALSE(o->coversAll());
    o->markVoxels(CoordBBox(Coord(64, 0, 0), Coord(127, 63, 31)));
    o->markVoxels(CoordBBox(Coord(64, 0, 32), Coord(127, 63, 63)));
    EXPECT_FALSE(o->coversAll()); // not yet promoted
    o->finish();
    EXPECT_TRUE(o->coversAll());
    // One span over the whole diagonal
    double t0, t1;
    const Vec3d eye(-1.0, -2.0, -3.0), dir = Vec3d(1.0, 0.45, 0.4).unitSafe();
    ASSERT_TRUE(clip(eye, dir, Vec3d(0.0), Vec3d(127.0, 63.0, 63.0), t0, t1));
    Spans s = spansOf(*o, eye, dir, t0, t1);
    ASSERT_FALSE(s.empty());
    for (size_t i = 1; i < s.size(); ++i) EXPECT_EQ(s[i].first, s[i - 1].second);
    EXPECT_EQ(s.front().first, t0);
    EXPECT_EQ(s.back().second, t1);
}

TEST(BlockOccupancy, PartialGroupAtTheDomainEdgeIsFullWhenItsDomainBlocksAre)
{
    // Domain -10..70 on every axis: the groups at the edges hold blocks outside the domain,
    // which are never marked; marking every voxel of the domain makes every group full
    auto o = BlockOccupancy::make(CoordBBox(Coord(-10), Coord(70)));
    ASSERT_TRUE(o);
    EXPECT_EQ(o->blocks(), CoordBBox(Coord(-3), Coord(17))); // floor(-10 / 4), floor(70 / 4)
    o->markVoxels(CoordBBox(Coord(-1000), Coord(1000)));      // clamped to the domain
    o->finish();
    EXPECT_TRUE(o->coversAll());
}

TEST(BlockOccupancy, DeclinesDomainsWithTooManyGroups)
{
    // 256^3 voxels = 4^3 groups of 64^3
    EXPECT_TRUE(BlockOccupancy::make(CoordBBox(Coord(0), Coord(255)), 64));
    EXPECT_FALSE(BlockOccupancy::make(CoordBBox(Coord(0), Coord(255)), 63));
    EXPECT_FALSE(BlockOccupancy::make(CoordBBox())); // empty
}

namespace {

/// Random boxes in a domain with negative corners, random rays (oblique, axis-parallel, and
/// parallel to two axes). The marked region, computed here from the boxes: in each block of
/// the domain, the bounding box of the boxes' voxels in it. Walking each ray in small steps:
/// every position whose whole 1e-6 neighbourhood lies in the region lies in a span (within
/// 1e-9 of the ray's length), and every position whose whole neighbourhood lies outside lies
/// outside every span (a position on a box face may go either way: the contract's rounding).
/// @a batched: the boxes marked in one call (on every core) instead of one by one.
void checkSpansAgainstTheRegion(int numBoxes, bool batched, uint64_t seed)
{
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const CoordBBox domain(Coord(-37, -20, -5), Coord(150, 90, 100));
    auto o = BlockOccupancy::make(domain);
    ASSERT_TRUE(o);
    std::vector<CoordBBox> boxes;
    for (int i = 0; i < numBoxes; ++i) {
        Coord lo, hi;
        for (int a = 0; a < 3; ++a) {
            const int d = domain.dim()[a];
            lo[a] = domain.min()[a] - 10 + int(u01(rng) * (d + 10));
            hi[a] = lo[a] + int(u01(rng) * (i < 4 ? 70 : 9));
        }
        boxes.emplace_back(lo, hi);
        if (!batched) o->markVoxels(boxes.back());
    }
    if (batched) {
        boxes.emplace_back(); // an empty box marks nothing
        o->markVoxels(boxes.data(), boxes.size());
        boxes.pop_back();
    }
    o->finish();
    // The region per block of the domain, and the structure's voxel boxes against it
    const CoordBBox blocks(Coord(floorDiv(domain.min()[0]), floorDiv(domain.min()[1]),
                                 floorDiv(domain.min()[2])),
                           Coord(floorDiv(domain.max()[0]), floorDiv(domain.max()[1]),
                                 floorDiv(domain.max()[2])));
    ASSERT_EQ(o->blocks(), blocks);
    auto blockIndex = [&](const Coord& b) {
        const Coord l = b - blocks.min();
        return (size_t(l[0]) * size_t(blocks.dim()[1]) + size_t(l[1])) * size_t(blocks.dim()[2]) +
               size_t(l[2]);
    };
    std::vector<CoordBBox> region(blocks.volume());
    for (auto it = blocks.begin(); it; ++it) {
        const Coord b = *it;
        const Coord v0(b[0] * kB, b[1] * kB, b[2] * kB);
        const CoordBBox own(v0, v0.offsetBy(kB - 1));
        CoordBBox& r = region[blockIndex(b)];
        for (const CoordBBox& box : boxes) {
            CoordBBox part = own;
            part.intersect(box);
            if (!part.empty()) r.expand(part);
        }
        ASSERT_EQ(o->isMarked(b), !r.empty()) << b;
        if (!r.empty()) {
            ASSERT_EQ(o->voxelBox(b), r) << b;
        }
    }
    const Vec3d lo = domain.min().asVec3d(), hi = domain.max().asVec3d();
    const Vec3d centre = (lo + hi) * 0.5;
    auto marked = [&](const Vec3d& p) {
        Coord b(floorDiv(p[0]), floorDiv(p[1]), floorDiv(p[2]));
        b = Coord::maxComponent(Coord::minComponent(b, blocks.max()), blocks.min());
        const CoordBBox& r = region[blockIndex(b)];
        const Coord v(int(std::floor(p[0])), int(std::floor(p[1])), int(std::floor(p[2])));
        return !r.empty() && r.isInside(v);
    };
    int checkedIn = 0, checkedOut = 0;
    for (int r = 0; r < 400; ++r) {
        Vec3d dir(u01(rng) - 0.5, u01(rng) - 0.5, u01(rng) - 0.5);
        if (r % 5 == 1) dir[r % 3] = 0.0;                 // parallel to one axis' planes
        if (r % 5 == 2) dir = Vec3d(0.0), dir[r % 3] = (r % 2 ? 1.0 : -1.0); // along an axis
        dir *= 0.5 + 2.0 * u01(rng); // not unit length (index-space rays are not)
        Vec3d off(u01(rng) - 0.5, u01(rng) - 0.5, u01(rng) - 0.5);
        const Vec3d eye = centre + off * 150.0 - dir * 300.0;
        double t0, t1;
        if (!clip(eye, dir, lo, hi, t0, t1)) continue;
        const Spans s = spansOf(*o, eye, dir, t0, t1);
        for (size_t i = 0; i < s.size(); ++i) {
            ASSERT_LE(s[i].first, s[i].second);
            ASSERT_GE(s[i].first, t0);
            ASSERT_LE(s[i].second, t1);
            if (i) {
                ASSERT_GE(s[i].first, s[i - 1].second);
            }
        }
        const double tol = 1e-9 * (t1 - t0 + 1.0);
        auto inSpan = [&](double t) {
            for (const auto& x : s)
                if (t >= x.first - tol && t <= x.second + tol) return true;
            return false;
        };
        const int n = 3000;
        for (int k = 0; k <= n; ++k) {
            const double t = t0 + (t1 - t0) * double(k) / n;
            const Vec3d p = eye + dir * t;
            int near = 0;
            for (int c = 0; c < 8; ++c) {
                const Vec3d q(p[0] + (c & 1 ? 1e-6 : -1e-6), p[1] + (c & 2 ? 1e-6 : -1e-6),
                              p[2] + (c & 4 ? 1e-6 : -1e-6));
                near += marked(q);
            }
            if (near == 8) {
                ASSERT_TRUE(inSpan(t)) << "ray " << r << " t " << t << " p " << p;
                ++checkedIn;
            } else if (near == 0) {
                ASSERT_FALSE(inSpan(t)) << "ray " << r << " t " << t << " p " << p;
                ++checkedOut;
            }
        }
    }
    EXPECT_GT(checkedIn, 10000);
    EXPECT_GT(checkedOut, 10000);
}

} // namespace

TEST(BlockOccupancy, SpansHoldEveryMarkedPositionAndNoClearlyUnmarkedOne)
{
    checkSpansAgainstTheRegion(40, false, 7);
}

TEST(BlockOccupancy, BoxesMarkedInOneCallOnEveryCoreGiveTheSameRegion)
{
    // 300 boxes: enough for the batched marking to hand out tasks
    checkSpansAgainstTheRegion(300, true, 11);
}

// The contract's RayKey: on an axis the ray is parallel to, spans() reads the eye only as its
// floor. Rays parallel to one or two axes, each against a second ray whose eye moves anywhere
// inside the same unit interval on those axes (and onto the interval's lower plane): the same
// key and the very same spans. Moving across a plane gives another key.
TEST(BlockOccupancy, RaysWithEqualKeysGetTheSameSpans)
{
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const CoordBBox domain(Coord(-21, -9, -30), Coord(90, 70, 60));
    auto o = BlockOccupancy::make(domain);
    ASSERT_TRUE(o);
    for (int i = 0; i < 250; ++i) {
        const Coord lo = randomVoxel(domain, rng, u01);
        o->markVoxels(CoordBBox(lo, lo.offsetBy(int(u01(rng) * 12), int(u01(rng) * 9), int(u01(rng) * 10))));
    }
    o->finish();
    const Vec3d lo = domain.min().asVec3d(), hi = domain.max().asVec3d();
    int compared = 0, nonEmpty = 0;
    for (int r = 0; r < 600; ++r) {
        Vec3d dir(u01(rng) - 0.5, u01(rng) - 0.5, u01(rng) - 0.5);
        const int along = r % 3;
        if (r % 2) {
            dir = Vec3d(0.0);
            dir[along] = (r % 4 == 1 ? 1.0 : -0.7); // parallel to two axes
        } else {
            dir[along] = 0.0; // parallel to one axis
        }
        Vec3d eye;
        for (int a = 0; a < 3; ++a) eye[a] = lo[a] - 5.0 + u01(rng) * (hi[a] - lo[a] + 10.0);
        eye -= dir * 200.0;
        double t0, t1;
        if (!clip(eye, dir, lo, hi, t0, t1)) continue;
        Vec3d moved = eye;
        for (int a = 0; a < 3; ++a) {
            if (dir[a] == 0.0) moved[a] = std::floor(eye[a]) + (r % 7 == 0 ? 0.0 : u01(rng));
        }
        const BlockOccupancy::RayKey k(eye, dir, t0, t1), km(moved, dir, t0, t1);
        ASSERT_TRUE(k == km) << r;
        const Spans s = spansOf(*o, eye, dir, t0, t1);
        ASSERT_EQ(spansOf(*o, moved, dir, t0, t1), s) << "ray " << r << " eye " << eye;
        ++compared;
        nonEmpty += !s.empty();
        // One voxel over on a parallel axis: another key
        Vec3d next = eye;
        for (int a = 0; a < 3; ++a) {
            if (dir[a] == 0.0) {
                next[a] = std::floor(eye[a]) + 1.0;
                break;
            }
        }
        EXPECT_FALSE(BlockOccupancy::RayKey(next, dir, t0, t1) == k);
        // A quarter voxel along an axis the ray is not parallel to: another key (the walk's
        // times depend on the eye there exactly)
        Vec3d shifted = eye;
        for (int a = 0; a < 3; ++a) {
            if (dir[a] != 0.0) {
                shifted[a] += 0.25;
                break;
            }
        }
        EXPECT_FALSE(BlockOccupancy::RayKey(shifted, dir, t0, t1) == k);
        EXPECT_FALSE(BlockOccupancy::RayKey(eye, dir, t0, std::nextafter(t1, 1e300)) == k);
    }
    EXPECT_GT(compared, 300);
    EXPECT_GT(nonEmpty, 150);
}

// A ray that moves along one axis alone takes spans()'s column walk (the group's marks along
// the ray as 16 bits, a run of whole blocks as one piece; none where finish()'s column map
// has no marked block in its column) instead of the DDA. Its spans must
// be the DDA's to the bit once touching pieces are joined (what GapList::addSpan does): on a
// domain with negative corners, full and partly marked groups, whole and partly covered
// blocks; rays in both directions along each axis, eyes on voxel planes, on block and group
// planes and between them, the walked interval the clipped ray or a random piece of it (also
// empty, and starting or ending on a block face).
TEST(BlockOccupancy, RaysAlongAnAxisGetTheSpansOfTheWalk)
{
    std::mt19937_64 rng(17);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const CoordBBox domain(Coord(-70, -45, -33), Coord(150, 100, 140));
    auto o = BlockOccupancy::make(domain);
    ASSERT_TRUE(o);
    // A full group, runs of whole blocks, small boxes
    const std::vector<CoordBBox> boxes = groupAndRandomBoxes(
        domain, CoordBBox(Coord(-64, -40, 64), Coord(-1, 10, 100)), 700, 9, 30, rng, u01);
    o->markVoxels(boxes.data(), boxes.size());
    o->finish();
    const Vec3d lo = domain.min().asVec3d(), hi = domain.max().asVec3d();
    auto joined = [](auto&& walk) {
        Spans s;
        walk([&](double a, double b) {
            if (!s.empty() && a <= s.back().second) {
                s.back().second = std::max(s.back().second, b);
            } else {
                s.emplace_back(a, b);
            }
        });
        return s;
    };
    int compared = 0, nonEmpty = 0, fewerCalls = 0, unmarkedColumns = 0;
    for (int r = 0; r < 20000; ++r) {
        const int along = r % 3;
        Vec3d dir(0.0);
        dir[along] = (r / 3) % 2 ? 0.37 + u01(rng) : -(0.37 + u01(rng));
        Vec3d eye;
        for (int a = 0; a < 3; ++a) {
            const double x = lo[a] + u01(rng) * (hi[a] - lo[a]);
            switch (r % 5) {
            case 0: eye[a] = std::floor(x); break;                 // a voxel plane
            case 1: eye[a] = 4.0 * std::floor(x / 4.0); break;     // a block plane
            case 2: eye[a] = 64.0 * std::floor(x / 64.0) + (x > 0 ? 0.0 : 64.0); break;
            default: eye[a] = x; break;
            }
        }
        eye[along] -= dir[along] * 400.0;
        double t0, t1;
        if (!clip(eye, dir, lo, hi, t0, t1)) continue;
        if (r % 4 == 1) { // a random piece
            const double a = t0 + u01(rng) * (t1 - t0), b = t0 + u01(rng) * (t1 - t0);
            t0 = std::min(a, b);
            t1 = std::max(a, b);
        } else if (r % 4 == 2) { // from a block face on
            const double face = 4.0 * std::floor((eye[along] + dir[along] * (t0 + t1) * 0.5) / 4.0);
            t0 = std::min((face - eye[along]) / dir[along], t1);
        } else if (r % 4 == 3 && r % 8 == 3) {
            t1 = t0; // empty
        }
        int calls = 0, ddaCalls = 0;
        const Spans s = joined([&](auto&& f) {
            o->spans(eye, dir, t0, t1, [&](double a, double b) { ++calls; f(a, b); });
        });
        const Spans ref = joined([&](auto&& f) {
            o->spansByDda(eye, dir, t0, t1, [&](double a, double b) { ++ddaCalls; f(a, b); });
        });
        ASSERT_EQ(s.size(), ref.size()) << "ray " << r << " eye " << eye << " dir " << dir;
        for (size_t i = 0; i < s.size(); ++i) {
            ASSERT_EQ(s[i].first, ref[i].first) << "ray " << r << " span " << i;
            ASSERT_EQ(s[i].second, ref[i].second) << "ray " << r << " span " << i;
        }
        EXPECT_LE(calls, ddaCalls);
        fewerCalls += calls < ddaCalls;
        unmarkedColumns += !o->columnMarked(along, eye); // spans() took no walk
        ++compared;
        nonEmpty += !s.empty();
    }
    EXPECT_GT(compared, 16000);
    EXPECT_GT(nonEmpty, 8000);
    EXPECT_GT(fewerCalls, 2000); // runs of whole blocks were joined
    EXPECT_GT(unmarkedColumns, 1000); // columns without a marked block: no walk
}

// finish()'s column maps: columnMarked(a, eye) is false exactly for the columns of blocks along
// axis a (inside the domain) of which no block is marked, found here block by block with
// isMarked(); true before finish(), outside the domain, and after a later mark until finish()
// runs again. On a domain with negative corners, a full group, boxes reaching outside the
// domain and eyes anywhere inside each column.
TEST(BlockOccupancy, ColumnMapsHoldTheColumnsWithAMarkedBlock)
{
    std::mt19937_64 rng(23);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const CoordBBox domain(Coord(-37, -20, -70), Coord(100, 90, 60));
    auto o = BlockOccupancy::make(domain);
    ASSERT_TRUE(o);
    // A full group, a box partly outside the domain, small boxes
    const std::vector<CoordBBox> boxes = groupAndRandomBoxes(
        domain, CoordBBox(Coord(95, -30, 50), Coord(130, -15, 80)), 60, 6, 6, rng, u01);
    const CoordBBox blocks = o->blocks();
    // Every column of axis a, with an eye at a random point of it (eye[a] anywhere)
    auto check = [&](bool built) {
        int marked = 0, unmarked = 0;
        for (int a = 0; a < 3; ++a) {
            const int u = a == 0 ? 1 : 0, v = a == 2 ? 1 : 2;
            for (int bu = blocks.min()[u]; bu <= blocks.max()[u]; ++bu)
                for (int bv = blocks.min()[v]; bv <= blocks.max()[v]; ++bv) {
                    bool any = false;
                    Coord b;
                    b[u] = bu;
                    b[v] = bv;
                    for (b[a] = blocks.min()[a]; b[a] <= blocks.max()[a] && !any; ++b[a]) {
                        any = o->isMarked(b);
                    }
                    Vec3d eye;
                    eye[a] = -1000.0 + 2000.0 * u01(rng);
                    eye[u] = double(bu * kB) + u01(rng) * kB;
                    eye[v] = double(bv * kB) + u01(rng) * kB;
                    ASSERT_EQ(o->columnMarked(a, eye), any || !built)
                        << "axis " << a << " column " << bu << "," << bv;
                    (any ? marked : unmarked) += 1;
                }
            // Outside the domain on either side, on either axis: true
            Vec3d eye(0.0);
            eye[u] = double((blocks.max()[u] + 1) * kB) + 0.5;
            EXPECT_TRUE(o->columnMarked(a, eye));
            eye[u] = double(blocks.min()[u] * kB) - 0.5;
            EXPECT_TRUE(o->columnMarked(a, eye));
            eye[u] = 0.0;
            eye[v] = double(blocks.min()[v] * kB) - 1e-9;
            EXPECT_TRUE(o->columnMarked(a, eye));
        }
        EXPECT_GT(marked, 500);
        EXPECT_GT(unmarked, 500);
    };
    o->markVoxels(boxes.data(), boxes.size());
    check(false); // before finish(): every column may hold marks
    o->finish();
    check(true);
    EXPECT_TRUE(o->columnMarked(2, Vec3d(10.0, 10.0, 0.0))); // inside the full group
    // A later mark drops the maps; finish() builds them again, with the new block
    const Coord lone(-30, 80, -60);
    const Vec3d through(lone.x() + 0.5, lone.y() + 0.5, 0.0);
    ASSERT_FALSE(o->columnMarked(2, through)) << "the test needs a column without marks there";
    o->markVoxels(CoordBBox(lone, lone));
    check(false);
    o->finish();
    check(true);
    EXPECT_TRUE(o->columnMarked(2, through));
}
