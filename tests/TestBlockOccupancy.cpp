// BlockOccupancy: the flat two-level block marks of empty-space skipping and the DDA that turns
// them into a ray's spans, against hand-computed spans and a brute-force walk along the ray.
#include <vdbc/BlockOccupancy.h>
#include <vdbc/Sampling.h>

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

} // namespace

TEST(BlockOccupancy, OneMarkedBlockGivesItsExactSpan)
{
    // Voxel (10, 10, 10) lies in the block of voxels 8..11 on each axis (4^3 blocks); a ray
    // along +x at y = z = 10.5 from x = -5 is inside that block for x in [8, 12): t in [13, 17]
    auto o = BlockOccupancy::make(CoordBBox(Coord(0), Coord(63)));
    ASSERT_TRUE(o);
    EXPECT_TRUE(o->empty());
    o->markVoxels(CoordBBox(Coord(10), Coord(10)));
    o->finish();
    EXPECT_FALSE(o->empty());
    EXPECT_FALSE(o->coversAll());
    EXPECT_TRUE(o->isMarked(Coord(2)));
    EXPECT_FALSE(o->isMarked(Coord(3, 2, 2)));
    const Spans s = spansOf(*o, Vec3d(-5.0, 10.5, 10.5), Vec3d(1.0, 0.0, 0.0), 5.0, 68.0);
    ASSERT_EQ(s.size(), 1u);
    EXPECT_EQ(s[0].first, 13.0);
    EXPECT_EQ(s[0].second, 17.0);
    // The opposite direction, from x = 70: x in [8, 12) is t in [58, 62]
    const Spans r = spansOf(*o, Vec3d(70.0, 10.5, 10.5), Vec3d(-1.0, 0.0, 0.0), 7.0, 70.0);
    ASSERT_EQ(r.size(), 1u);
    EXPECT_EQ(r[0].first, 58.0);
    EXPECT_EQ(r[0].second, 62.0);
    // A ray beside the block (y = 12.5: the next block row) meets nothing
    EXPECT_TRUE(spansOf(*o, Vec3d(-5.0, 12.5, 10.5), Vec3d(1.0, 0.0, 0.0), 5.0, 68.0).empty());
}

TEST(BlockOccupancy, AdjacentBlocksAcrossAGroupBoundaryTouch)
{
    // Voxels 60..67 in x: blocks 15 and 16, the last block of group 0 and the first of group 1
    // (a group is 64 voxels). The spans of consecutive blocks share their end time exactly
    auto o = BlockOccupancy::make(CoordBBox(Coord(0), Coord(127, 7, 7)));
    ASSERT_TRUE(o);
    o->markVoxels(CoordBBox(Coord(60, 0, 0), Coord(67, 0, 0)));
    o->finish();
    const Spans s = spansOf(*o, Vec3d(0.0, 1.5, 1.5), Vec3d(0.5, 0.0, 0.0), 0.0, 254.0);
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

TEST(BlockOccupancy, SpansHoldEveryMarkedPositionAndNoClearlyUnmarkedOne)
{
    // Random boxes in a domain with negative corners, random rays (oblique, axis-parallel, and
    // parallel to two axes). Walking each ray in small steps: every position whose whole 1e-6
    // neighbourhood lies in marked blocks lies in a span (within 1e-9 of the ray's length),
    // and every position whose whole neighbourhood lies in unmarked blocks lies outside every
    // span (a position on a block face may go either way: the contract's rounding)
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const CoordBBox domain(Coord(-37, -20, -5), Coord(150, 90, 100));
    auto o = BlockOccupancy::make(domain);
    ASSERT_TRUE(o);
    for (int i = 0; i < 40; ++i) {
        Coord lo, hi;
        for (int a = 0; a < 3; ++a) {
            const int d = domain.dim()[a];
            lo[a] = domain.min()[a] - 10 + int(u01(rng) * (d + 10));
            hi[a] = lo[a] + int(u01(rng) * (i < 4 ? 70 : 9));
        }
        o->markVoxels(CoordBBox(lo, hi));
    }
    o->finish();
    const Vec3d lo = domain.min().asVec3d(), hi = domain.max().asVec3d();
    const Vec3d centre = (lo + hi) * 0.5;
    auto marked = [&](const Vec3d& p) {
        Coord b(floorDiv(p[0]), floorDiv(p[1]), floorDiv(p[2]));
        b = Coord::maxComponent(Coord::minComponent(b, o->blocks().max()), o->blocks().min());
        return o->isMarked(b);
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
