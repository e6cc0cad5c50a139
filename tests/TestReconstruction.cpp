// The exact integer helpers of Reconstruction.h, NearestRecon against tools::PointSampler, and
// LeafCacheAccessor against the plain tree accessor it wraps: every value bit for bit, on grids
// with leaves, tiles and background, including negative coordinates and leaf borders.
#include <vdbc/integrate/Reconstruction.h>

#include "support/Bits.h"

#include <gtest/gtest.h>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

using namespace vdbc;

namespace {

using PlainAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, false>;
using CachedAccessor = LeafCacheAccessor<PlainAccessor>;

using vdbc::test::bits;

/// Doubles on which floor and round are easy to get wrong, all with |x| < 2^31.
std::vector<double> trickyDoubles()
{
    std::vector<double> xs = {0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 0.49999999999999994,
                              -0.49999999999999994, 1e-300, -1e-300,
                              std::numeric_limits<double>::denorm_min(),
                              -std::numeric_limits<double>::denorm_min(),
                              std::numeric_limits<double>::min(), -std::numeric_limits<double>::min()};
    auto around = [&](double x) {
        xs.push_back(x);
        xs.push_back(std::nextafter(x, -INFINITY));
        xs.push_back(std::nextafter(x, INFINITY));
    };
    for (int n = -20; n <= 20; ++n) {
        around(double(n));
        around(double(n) + 0.5);
    }
    // Large magnitudes: the fraction has few bits left (2^30 + 0.5 still exact)
    const double p30 = 1073741824.0;
    for (double base : {p30, -p30, p30 - 1.0, -p30 + 1.0, 2147483000.0, -2147483000.0,
                        2147483646.0, -2147483647.0}) {
        for (double off : {0.0, 0.25, 0.5, 0.75, -0.25, -0.5, -0.75}) around(base + off);
    }
    // Random doubles over several scales
    std::mt19937_64 rng(1234);
    for (double scale : {1.0, 10.0, 1e4, 1e9, 2e9}) {
        std::uniform_real_distribution<double> u(-scale, scale);
        for (int i = 0; i < 20000; ++i) xs.push_back(u(rng));
    }
    // Random bit patterns, exponent kept below 2^31
    std::uniform_int_distribution<uint64_t> anyBits;
    for (int i = 0; i < 20000; ++i) {
        const uint64_t b = anyBits(rng);
        double x;
        std::memcpy(&x, &b, sizeof x);
        if (std::isfinite(x) && std::abs(x) < 2147483647.0) xs.push_back(x);
    }
    return xs;
}

/// A grid with background 0.25, leaves around the origin (negative coordinates included), an
/// inactive non-zero voxel, an active and an inactive leaf-sized tile (level 1, no leaf), and
/// a 16^3-aligned box filled with a constant (level-1 tiles). Every other voxel is background.
openvdb::FloatGrid::Ptr mixedGrid()
{
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.25f);
    auto acc = grid->getAccessor();
    for (int k = -10; k <= 13; ++k)
        for (int j = -10; j <= 13; ++j)
            for (int i = -10; i <= 13; ++i)
                acc.setValue(openvdb::Coord(i, j, k),
                             float(std::sin(0.37 * i + 0.11 * j * k) + 0.013 * k - 0.5));
    acc.setValueOff(openvdb::Coord(3, 3, 3), 0.75f);   // inactive, non-background
    acc.setValueOff(openvdb::Coord(-9, 12, 0));        // inactive, its old value
    grid->tree().addTile(1, openvdb::Coord(16, 0, 0), 3.5f, true);    // x 16..23, y z 0..7
    grid->tree().addTile(1, openvdb::Coord(16, 8, 0), -1.25f, false); // inactive tile
    grid->tree().fill(openvdb::CoordBBox(openvdb::Coord(0, 16, 0), openvdb::Coord(15, 31, 15)),
                      2.0f, true);
    return grid;
}

/// The box that the tests visit: leaves, both tiles, the filled box and empty space.
const openvdb::CoordBBox kBox(openvdb::Coord(-12, -4, -4), openvdb::Coord(27, 35, 19));
/// A box far from every node of the tree (the root's background).
const openvdb::CoordBBox kFar(openvdb::Coord(9000, -9000, 9000), openvdb::Coord(9009, -8991, 9009));

/// Positions in @a box (widened by one voxel), a quarter of the components snapped to half
/// integers, a tenth to integers, some to the neighbours of half integers.
std::vector<openvdb::Vec3d> positions(const openvdb::CoordBBox& box, int n, unsigned seed)
{
    std::mt19937 rng(seed);
    std::vector<openvdb::Vec3d> ps;
    std::uniform_int_distribution<int> kind(0, 19);
    for (int i = 0; i < n; ++i) {
        openvdb::Vec3d p;
        for (int a = 0; a < 3; ++a) {
            std::uniform_real_distribution<double> u(box.min()[a] - 1.0, box.max()[a] + 1.0);
            double x = u(rng);
            switch (kind(rng)) {
            case 0: case 1: case 2: case 3: case 4: x = std::floor(x) + 0.5; break;
            case 5: case 6: x = std::floor(x); break;
            case 7: x = std::nextafter(std::floor(x) + 0.5, -INFINITY); break;
            case 8: x = std::nextafter(std::floor(x) + 0.5, INFINITY); break;
            case 9: x = std::nextafter(std::floor(x), -INFINITY); break;
            default: break;
            }
            p[a] = x;
        }
        ps.push_back(p);
    }
    return ps;
}

} // namespace

TEST(MixedGrid, HasLeavesTilesAndBackground)
{
    // The structure the other tests rely on
    const openvdb::FloatGrid::Ptr grid = mixedGrid();
    PlainAccessor acc(grid->tree());
    EXPECT_NE(acc.probeConstLeaf(openvdb::Coord(-10, -10, -10)), nullptr);
    EXPECT_NE(acc.probeConstLeaf(openvdb::Coord(13, 13, 13)), nullptr);
    EXPECT_EQ(acc.probeConstLeaf(openvdb::Coord(16, 0, 0)), nullptr);
    EXPECT_EQ(acc.getValueDepth(openvdb::Coord(20, 3, 3)), 2); // a level-1 tile: depth 2
    EXPECT_TRUE(acc.isValueOn(openvdb::Coord(20, 3, 3)));
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(20, 10, 3)));
    EXPECT_EQ(acc.probeConstLeaf(openvdb::Coord(5, 20, 5)), nullptr);
    EXPECT_EQ(acc.getValue(openvdb::Coord(5, 20, 5)), 2.0f);
    EXPECT_EQ(acc.getValueDepth(openvdb::Coord(5, 20, 5)), 2);
    // Background near the data: an inactive tile of the background value inside the
    // internal nodes; far away: nothing in the tree at all (depth -1, the root's background)
    EXPECT_EQ(acc.getValue(openvdb::Coord(-12, 30, 19)), 0.25f);
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(-12, 30, 19)));
    EXPECT_EQ(acc.getValue(kFar.min()), 0.25f);
    EXPECT_EQ(acc.getValueDepth(kFar.min()), -1);
    EXPECT_EQ(acc.getValueDepth(kFar.max()), -1);
    EXPECT_GE(grid->tree().activeTileCount(), openvdb::Index64(9));
}

TEST(Reconstruction, FloorIntAndRoundIntAreFloorAndRound)
{
    int checked = 0;
    for (double x : trickyDoubles()) {
        ASSERT_EQ(detail::floorInt(x), int(std::floor(x))) << std::hexfloat << x;
        ASSERT_EQ(detail::roundInt(x), int(std::round(x))) << std::hexfloat << x;
        ++checked;
    }
    EXPECT_GT(checked, 100000);
    // By hand: halves away from zero, floor towards -inf
    EXPECT_EQ(detail::roundInt(-0.5), -1);
    EXPECT_EQ(detail::roundInt(0.5), 1);
    EXPECT_EQ(detail::roundInt(-2.5), -3);
    EXPECT_EQ(detail::roundInt(0.49999999999999994), 0);
    EXPECT_EQ(detail::roundInt(-0.49999999999999994), 0);
    EXPECT_EQ(detail::floorInt(-1e-300), -1);
    EXPECT_EQ(detail::floorInt(-0.0), 0);
    EXPECT_EQ(detail::floorInt(1073741824.5), 1073741824);
    EXPECT_EQ(detail::roundInt(1073741824.5), 1073741825);
    EXPECT_EQ(detail::roundInt(-1073741824.5), -1073741825);
    EXPECT_EQ(detail::floorInt(-1073741824.5), -1073741825);
}

TEST(Reconstruction, FloorCoordIsCoordFloor)
{
    const std::vector<double> xs = trickyDoubles();
    for (size_t i = 0; i + 2 < xs.size(); i += 3) {
        const openvdb::Vec3d p(xs[i], xs[i + 1], xs[i + 2]);
        ASSERT_EQ(detail::floorCoord(p), openvdb::Coord::floor(p)) << p;
    }
}

TEST(Reconstruction, NearestIsPointSamplerBitForBit)
{
    const openvdb::FloatGrid::Ptr grid = mixedGrid();
    PlainAccessor acc(grid->tree());
    const CachedAccessor cached(acc);
    int halves = 0;
    std::vector<openvdb::Vec3d> ps = positions(kBox, 40000, 5);
    for (const openvdb::Vec3d& p : positions(kFar, 2000, 6)) ps.push_back(p);
    for (const openvdb::Vec3d& p : ps) {
        const float expected = openvdb::tools::PointSampler::sample(acc, p);
        ASSERT_EQ(bits(NearestRecon::sample(acc, p)), bits(expected)) << p;
        ASSERT_EQ(bits(NearestRecon::sample(cached, p)), bits(expected)) << p;
        // The stencil visits the same voxel with weight 1
        int visits = 0;
        NearestRecon::stencil(p, [&](const openvdb::Coord& c, double w) {
            ++visits;
            EXPECT_EQ(w, 1.0);
            EXPECT_EQ(bits(acc.getValue(c)), bits(expected)) << p;
        });
        EXPECT_EQ(visits, 1);
        for (int a = 0; a < 3; ++a) halves += p[a] - std::floor(p[a]) == 0.5;
    }
    EXPECT_GT(halves, 10000);
    // Negative half integers round away from zero: -0.5 -> -1 (the leaf at -10..13 has a
    // distinct value at every voxel along x)
    for (double x : {-0.5, -1.5, -2.5, 0.5, 1.5}) {
        const openvdb::Vec3d p(x, 1.0, 2.0);
        EXPECT_EQ(bits(NearestRecon::sample(acc, p)),
                  bits(acc.getValue(openvdb::Coord(int(std::round(x)), 1, 2))))
            << x;
        EXPECT_EQ(bits(NearestRecon::sample(acc, p)),
                  bits(openvdb::tools::PointSampler::sample(acc, p)))
            << x;
    }
}

TEST(LeafCacheAccessor, ValuesAndActiveStatesAreTheTreesInAnyOrder)
{
    const openvdb::FloatGrid::Ptr grid = mixedGrid();
    PlainAccessor acc(grid->tree());
    PlainAccessor reference(grid->tree());
    const CachedAccessor cached(acc);
    std::vector<openvdb::Coord> coords;
    for (auto it = kBox.begin(); it; ++it) coords.push_back(*it);
    for (auto it = kFar.begin(); it; ++it) coords.push_back(*it);
    std::mt19937 rng(17);
    std::shuffle(coords.begin(), coords.end(), rng);
    int inLeaf = 0, inTile = 0, inBackground = 0, inRoot = 0, active = 0, inactive = 0;
    for (const openvdb::Coord& c : coords) {
        float expected = 0.0f, got = 0.0f;
        const bool expectedOn = reference.probeValue(c, expected);
        ASSERT_EQ(bits(cached.getValue(c)), bits(reference.getValue(c))) << c;
        ASSERT_EQ(cached.probeValue(c, got), expectedOn) << c;
        ASSERT_EQ(bits(got), bits(expected)) << c;
        // leafData: the leaf's buffer where there is a leaf, null elsewhere
        const auto* leaf = reference.probeConstLeaf(c);
        const float* data = cached.leafData(c);
        if (leaf) {
            ASSERT_EQ(data, leaf->buffer().data()) << c;
            ++inLeaf;
        } else {
            ASSERT_EQ(data, nullptr) << c;
            const bool background = !expectedOn && expected == grid->background();
            (background ? inBackground : inTile) += 1;
            inRoot += reference.getValueDepth(c) < 0;
        }
        // block(): the voxel at leaf offset i is data[i & mask]
        const auto b = cached.block(c);
        const openvdb::Index i = openvdb::FloatTree::LeafNodeType::coordToOffset(c);
        ASSERT_EQ(bits(b.data[i & b.mask]), bits(expected)) << c;
        ASSERT_EQ(b.mask, leaf ? openvdb::FloatTree::LeafNodeType::SIZE - 1 : 0u) << c;
        (expectedOn ? active : inactive) += 1;
    }
    EXPECT_GT(inLeaf, 10000);
    EXPECT_GT(inTile, 4000);
    EXPECT_GT(inBackground, 10000);
    EXPECT_EQ(inRoot, 1000);
    EXPECT_GT(active, 10000);
    EXPECT_GT(inactive, 10000);
}

TEST(LeafCacheAccessor, ManyCachesOverOneAccessorAgree)
{
    // Two caches over the same accessor, each read in its own random order, interleaved
    const openvdb::FloatGrid::Ptr grid = mixedGrid();
    PlainAccessor acc(grid->tree());
    const CachedAccessor one(acc), two(acc);
    std::mt19937 rng(23);
    std::uniform_int_distribution<int> x(kBox.min().x(), kBox.max().x()),
        y(kBox.min().y(), kBox.max().y()), z(kBox.min().z(), kBox.max().z());
    for (int n = 0; n < 50000; ++n) {
        const openvdb::Coord a(x(rng), y(rng), z(rng)), b(x(rng), y(rng), z(rng));
        ASSERT_EQ(bits(one.getValue(a)), bits(grid->tree().getValue(a))) << a;
        ASSERT_EQ(bits(two.getValue(b)), bits(grid->tree().getValue(b))) << b;
    }
}

TEST(LeafCacheAccessor, TrilinearIsBoxSamplerBitForBit)
{
    const openvdb::FloatGrid::Ptr grid = mixedGrid();
    PlainAccessor acc(grid->tree());
    PlainAccessor reference(grid->tree());
    const CachedAccessor cached(acc);
    std::mt19937 rng(29);
    // Random positions; then cells whose lowest corner lies on a leaf's upper border (x, y or
    // z = 8 m - 1: the cell spans two to eight blocks), and cells inside the tiles
    std::vector<openvdb::Vec3d> ps = positions(kBox, 30000, 31);
    std::uniform_real_distribution<double> frac(0.0, 1.0);
    std::uniform_int_distribution<int> block(-2, 3), axisMask(1, 7);
    for (int n = 0; n < 20000; ++n) {
        openvdb::Vec3d p;
        const int m = axisMask(rng);
        for (int a = 0; a < 3; ++a) {
            const double base = (m >> a) & 1 ? 8.0 * block(rng) - 1.0
                                             : std::floor(kBox.min()[a] + frac(rng) * 30.0);
            p[a] = base + (n % 5 == 0 ? 0.5 : frac(rng));
        }
        ps.push_back(p);
    }
    std::uniform_real_distribution<double> tx(15.0, 24.0), ty(-1.0, 16.0), tz(-1.0, 8.0);
    std::uniform_real_distribution<double> fx(-1.0, 16.0), fy(15.0, 32.0), fz(-1.0, 16.0);
    for (int n = 0; n < 5000; ++n) {
        ps.emplace_back(tx(rng), ty(rng), tz(rng)); // the two level-1 tiles and their borders
        ps.emplace_back(fx(rng), fy(rng), fz(rng)); // the filled box
    }
    for (const openvdb::Vec3d& p : positions(kFar, 2000, 41)) ps.push_back(p);
    int across = 0;
    for (const openvdb::Vec3d& p : ps) {
        const openvdb::Coord c = openvdb::Coord::floor(p);
        across += (c.x() & 7) == 7 || (c.y() & 7) == 7 || (c.z() & 7) == 7;
        const float expected = openvdb::tools::BoxSampler::sample(reference, p);
        ASSERT_EQ(bits(TrilinearRecon::sample(cached, p)), bits(expected)) << p;
        ASSERT_EQ(bits(TrilinearRecon::sample(acc, p)), bits(expected)) << p;
    }
    EXPECT_GT(across, 20000);
}

TEST(LeafCacheAccessor, QuadraticAndCubicEqualThePlainAccessors)
{
    const openvdb::FloatGrid::Ptr grid = mixedGrid();
    PlainAccessor acc(grid->tree());
    PlainAccessor reference(grid->tree());
    const CachedAccessor cached(acc);
    for (const openvdb::Vec3d& p : positions(kBox, 30000, 37)) {
        ASSERT_EQ(bits(QuadraticRecon::sample(cached, p)), bits(QuadraticRecon::sample(reference, p)))
            << p;
        ASSERT_EQ(bits(QuadraticRecon::sample(cached, p)),
                  bits(openvdb::tools::QuadraticSampler::sample(reference, p)))
            << p;
        ASSERT_EQ(bits(CubicRecon::sample(cached, p)), bits(CubicRecon::sample(reference, p))) << p;
    }
}
