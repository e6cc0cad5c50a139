// The SIMD batches of regular sampling (IntegratorSettings::simd) against the scalar code they
// stand for, bit for bit: BrickMap::trilinearRun8 against TrilinearRecon::sample on the tree
// (every storage of the dense copy, rays in every direction, batches that leave the copy), the
// batches read from the tree without a copy (leaves, tiles, the background, leaf borders),
// TransferFunction::classify8 against operator() (every preset, random functions of 2 to 17
// points, the values at and next to the points, NaN and infinities), segmentOpacities8 against
// segmentOpacity (steps of one and one half unit, and the lengths it must decline), and whole
// renders with and without SIMD on shipped and generated volumes. Without AVX2 the batches
// decline and the tests that need them are skipped.
#include "support/Bits.h"
#include "support/HitGrids.h"
#include "support/Scenes.h"

#include <vdbc/scene/Algorithm.h>
#include <vdbc/access/BrickMap.h>
#include <vdbc/scene/Camera.h>
#include <vdbc/integrate/Compositing.h>
#include <vdbc/integrate/RayIntegrator.h>
#include <vdbc/integrate/Reconstruction.h>
#include <vdbc/render/Render.h>
#include <vdbc/scene/TransferFunction.h>
#include <vdbc/io/VolumeLoader.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace vdbc;
using vdbc::test::bits;
using vdbc::test::bits64;

namespace {

bool cpuHasAvx2()
{
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
    return __builtin_cpu_supports("avx2");
#else
    return false;
#endif
}

#define REQUIRE_AVX2()                                                                             \
    if (!cpuHasAvx2()) GTEST_SKIP() << "this CPU has no AVX2: the SIMD batches decline"

using PlainAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, false>;

int mod(int x, int m) { return ((x % m) + m) % m; }

/// A grid of n^3 voxels from @a f, in index space from @a origin (negative coordinates).
openvdb::FloatGrid::Ptr shiftedGrid(int n, const openvdb::Coord& origin, const std::function<float(int, int, int)>& f)
{
    auto grid = openvdb::FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j)
            for (int k = 0; k < n; ++k) {
                const openvdb::Coord c = origin.offsetBy(i, j, k);
                acc.setValue(c, f(c.x(), c.y(), c.z()));
            }
    return grid;
}

/// A volume on shiftedGrid: its domain those voxels, index = world.
Volume shiftedVolume(int n, const openvdb::Coord& origin, const std::function<float(int, int, int)>& f)
{
    Volume v;
    v.grid = shiftedGrid(n, origin, f);
    v.isBBox = openvdb::CoordBBox(origin, origin.offsetBy(n - 1));
    v.path = "memory";
    v.format = "vdb";
    v.sourceType = "float";
    v.minValue = std::numeric_limits<float>::infinity();
    v.maxValue = -std::numeric_limits<float>::infinity();
    for (auto it = v.grid->cbeginValueOn(); it; ++it) {
        v.minValue = std::min(v.minValue, *it);
        v.maxValue = std::max(v.maxValue, *it);
    }
    return v;
}

} // namespace

TEST(Simd, TrilinearBatchesAreTheScalarSamplesInEveryStorage)
{
    REQUIRE_AVX2();
    struct Case
    {
        const char* name;
        BrickMap::Storage storage;
        std::function<float(int, int, int)> f;
    };
    const std::vector<Case> cases = {
        {"u8", BrickMap::Storage::U8, [](int i, int j, int k) { return float(mod(i * 7 + j * 13 + k * 29, 251) - 40); }},
        {"u16", BrickMap::Storage::U16, [](int i, int j, int k) { return float(mod(i * 977 + j * 131 + k * 7, 60000) + 3); }},
        {"f32", BrickMap::Storage::F32,
         [](int i, int j, int k) { return float(std::sin(0.37 * i + 0.11 * j * k) + 0.013 * k - 0.5); }},
    };
    const openvdb::Coord origin(-13, 5, -40);
    const int n = 30;
    for (const Case& c : cases) {
        const auto grid = shiftedGrid(n, origin, c.f);
        const openvdb::CoordBBox box(origin.offsetBy(-1), origin.offsetBy(n + 1));
        const auto map = BrickMap::build(grid->tree(), box, size_t(1) << 30, BrickMap::LayoutChoice::Dense);
        ASSERT_NE(map, nullptr) << c.name;
        ASSERT_EQ(map->storage(), c.storage) << c.name;
        ASSERT_TRUE(map->simdTrilinear()) << c.name;
        PlainAccessor tree(grid->tree());
        std::mt19937 rng(17);
        std::uniform_real_distribution<double> unit(-1.0, 1.0), inBox(-4.0, n + 4.0);
        int ran = 0, declined = 0;
        for (int trial = 0; trial < 20000; ++trial) {
            // A ray from a point in and around the box, in any direction, with a step of
            // 0.1 to 1.3 voxels; some batches start far along it
            Vec3d eye(origin.x() + inBox(rng), origin.y() + inBox(rng), origin.z() + inBox(rng));
            Vec3d dir(unit(rng), unit(rng), unit(rng));
            if (trial % 7 == 0) dir = Vec3d(0.0, 0.0, -1.0); // along an axis
            if (trial % 13 == 0) dir = Vec3d(-0.0, trial % 2 ? 1.0 : -1.0, 0.0);
            if (trial % 11 == 0) {
                // Along an axis with zeros of either sign, the eye on a zero coordinate of
                // either sign (the axes the ray does not move along are computed once per
                // batch where the eye is not zero)
                const double zs[2] = {0.0, -0.0};
                dir = Vec3d(zs[trial % 2], zs[(trial / 2) % 2], trial % 3 == 0 ? 1.0 : -1.0);
                eye[0] = zs[(trial / 3) % 2];
            }
            if (dir.length() < 1e-3) continue;
            const double dt = 0.1 + 1.2 * (0.5 + 0.5 * unit(rng));
            const uint64_t k = trial % 3 == 0 ? uint64_t(rng() % 5) : 0;
            const double base = trial % 5 == 0 ? 0.25 * unit(rng) : 0.0;
            const int count = 1 + int(rng() % 8);
            double ts[8];
            float vs[8];
            if (!map->trilinearRun8(eye, dir, base, k, dt, count, ts, vs)) {
                ++declined;
                // It declines only when a cell in use is outside the copy
                bool outside = false;
                for (int j = 0; j < count; ++j) {
                    const Vec3d p = eye + dir * (base + double(k + uint64_t(j)) * dt);
                    const openvdb::Coord ijk = detail::floorCoord(p);
                    for (int a = 0; a < 3; ++a) {
                        // (the copy holds the voxels of box and one more above: the cells
                        // whose lowest corner is in box)
                        outside = outside || ijk[a] < box.min()[a] || ijk[a] > box.max()[a];
                    }
                }
                EXPECT_TRUE(outside) << c.name << " trial " << trial << ": declined inside the copy";
                continue;
            }
            ++ran;
            for (int j = 0; j < count; ++j) {
                const double t = base + double(k + uint64_t(j)) * dt;
                ASSERT_EQ(std::memcmp(&ts[j], &t, sizeof t), 0) << c.name << " time " << j;
                const float expected = TrilinearRecon::sample(tree, eye + dir * t);
                ASSERT_EQ(bits(vs[j]), bits(expected))
                    << c.name << " trial " << trial << " sample " << j << ": " << vs[j] << " vs " << expected;
            }
        }
        // Both kinds of batch occurred
        EXPECT_GT(ran, 5000) << c.name;
        EXPECT_GT(declined, 500) << c.name;
    }
}

TEST(Simd, TreeBatchesAreTheScalarSamplesAcrossLeavesTilesAndBackground)
{
    REQUIRE_AVX2();
    // A sparse float tree at negative and positive coordinates: leaves with varied values, a
    // leaf-sized active tile and a large inactive tile (both not the background), the
    // background (0.25) elsewhere. Rays in every direction through all of them, read through
    // the ray loops' accessor without a voxel copy (BrickAccessor over a LeafCacheAccessor)
    auto grid = openvdb::FloatGrid::create(0.25f);
    {
        auto acc = grid->getAccessor();
        std::mt19937 rng(5);
        std::uniform_real_distribution<float> value(-2.0f, 3.0f);
        for (int i = -20; i < 20; ++i)
            for (int j = -12; j < 14; ++j)
                for (int k = -9; k < 25; ++k) {
                    if ((i * i + j * j + (k - 8) * (k - 8)) < 260 && (i + j + k) % 5 != 0) acc.setValue(openvdb::Coord(i, j, k), value(rng));
                }
        grid->tree().addTile(1, openvdb::Coord(24, 0, 0), 1.5f, true);                  // one 8^3 tile
        grid->tree().addTile(2, openvdb::Coord(-128, -128, 128), -0.75f, false);       // one 128^3 tile
    }
    using Cached = LeafCacheAccessor<PlainAccessor>;
    PlainAccessor tree(grid->tree()), plain(grid->tree());
    Cached cached(tree);
    const BrickAccessor<Cached> acc(nullptr, cached, true);
    const BrickAccessor<Cached> off(nullptr, cached, false);
    std::mt19937 rng(23);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    double ts[8];
    float vs[8];
    EXPECT_FALSE(off.trilinearRun(Vec3d(0.0), Vec3d(0, 0, 1), 0.0, 0, 1.0, 8, ts, vs)) << "--no-simd";
    int ran = 0;
    for (int trial = 0; trial < 30000; ++trial) {
        Vec3d eye(30.0 * unit(rng), 20.0 * unit(rng), 8.0 + 30.0 * unit(rng));
        if (trial % 11 == 0) eye = Vec3d(26.0 + 3.0 * unit(rng), 4.0 + 3.0 * unit(rng), 4.0 + 3.0 * unit(rng)); // the tile
        if (trial % 13 == 0) eye = Vec3d(-60.0 + 10.0 * unit(rng), -60.0, 140.0 + 10.0 * unit(rng));      // the big tile
        Vec3d dir(unit(rng), unit(rng), unit(rng));
        if (trial % 5 == 0) dir = Vec3d(0.0, 0.0, trial % 10 == 0 ? 1.0 : -1.0); // along an axis
        if (trial % 7 == 0) dir = Vec3d(trial % 14 == 0 ? 1.0 : -1.0, 0.0, 0.0);
        if (trial % 17 == 0) {
            // Zeros of either sign in the direction and the eye
            const double zs[2] = {0.0, -0.0};
            dir = Vec3d(zs[trial % 2], trial % 3 == 0 ? 1.0 : -1.0, zs[(trial / 2) % 2]);
            eye[0] = zs[(trial / 3) % 2];
            if (trial % 4 == 0) eye[2] = zs[(trial / 5) % 2];
        }
        if (dir.length() < 1e-3) continue;
        const double dt = trial % 3 == 0 ? 1.0 : 0.1 + 1.2 * (0.5 + 0.5 * unit(rng));
        const uint64_t k = uint64_t(rng() % 40);
        const double base = trial % 4 == 0 ? 0.25 * unit(rng) : 0.0;
        const int count = trial % 2 == 0 ? 8 : 1 + int(rng() % 8);
        ASSERT_TRUE(acc.trilinearRun(eye, dir, base, k, dt, count, ts, vs)) << "trial " << trial;
        ++ran;
        for (int j = 0; j < count; ++j) {
            const double t = base + double(k + uint64_t(j)) * dt;
            ASSERT_EQ(std::memcmp(&ts[j], &t, sizeof t), 0) << "trial " << trial << " time " << j;
            const float expected = TrilinearRecon::sample(plain, eye + dir * t);
            ASSERT_EQ(bits(vs[j]), bits(expected))
                << "trial " << trial << " sample " << j << ": " << vs[j] << " vs " << expected;
        }
    }
    EXPECT_GT(ran, 29000);
    // Beyond +-2^30 (and for positions that are not numbers) the batch declines
    EXPECT_FALSE(acc.trilinearRun(Vec3d(1.5e9, 0.0, 0.0), Vec3d(0, 0, 1), 0.0, 0, 1.0, 8, ts, vs));
    EXPECT_FALSE(acc.trilinearRun(Vec3d(0.0, -1.2e9, 0.0), Vec3d(0, 0, 1), 0.0, 0, 1.0, 8, ts, vs));
    EXPECT_FALSE(acc.trilinearRun(Vec3d(0.0), Vec3d(0, 0, 1), std::nan(""), 0, 1.0, 8, ts, vs));
    // but only for the lanes in use: the first sample alone is inside
    EXPECT_TRUE(acc.trilinearRun(Vec3d(0.0, 0.0, 1.0e9 - 0.5), Vec3d(0, 0, 1), 0.0, 0, 1.0e8, 1, ts, vs));
}

TEST(Simd, TrilinearBatchesDeclineWithoutTheDenseCopy)
{
    // The brick layout has no SIMD path (the ray loop then samples one by one)
    const Volume vol = test::denseVolume(20, 20, 20, [](int i, int j, int k) { return float((i + j + k) % 7); });
    const openvdb::CoordBBox box(vol.isBBox.min().offsetBy(-1), vol.isBBox.max().offsetBy(2));
    const auto bricks = BrickMap::build(vol.grid->tree(), box, size_t(1) << 30, BrickMap::LayoutChoice::Bricks);
    ASSERT_NE(bricks, nullptr);
    EXPECT_FALSE(bricks->simdTrilinear());
    double ts[8];
    float vs[8];
    EXPECT_FALSE(bricks->trilinearRun8(Vec3d(5.0), Vec3d(0, 0, 1), 0.0, 0, 0.5, 8, ts, vs));
    const auto dense = BrickMap::build(vol.grid->tree(), box, size_t(1) << 30, BrickMap::LayoutChoice::Dense);
    ASSERT_NE(dense, nullptr);
    EXPECT_EQ(dense->simdTrilinear(), cpuHasAvx2());
}

TEST(Simd, ClassifyEightIsOperatorBitForBit)
{
    REQUIRE_AVX2();
    std::vector<TransferFunction> tfs;
    for (const std::string& name : TransferFunction::presetNames()) tfs.push_back(TransferFunction::fromPresetOrFile(name));
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u01(0.0f, 1.0f);
    for (int points : {2, 3, 5, 8, 9, 10, 16, 17}) {
        for (int rep = 0; rep < 3; ++rep) {
            std::vector<float> us;
            for (int i = 0; i < points; ++i) us.push_back(u01(rng));
            std::sort(us.begin(), us.end());
            us.erase(std::unique(us.begin(), us.end()), us.end());
            if (rep == 0) {
                us.front() = 0.0f; // the ends at 0 and 1, as most functions have them
                us.back() = 1.0f;
            }
            std::vector<ControlPoint> cps;
            for (float u : us) cps.push_back({u, {u01(rng), u01(rng), u01(rng), u01(rng)}});
            tfs.emplace_back(cps, "random" + std::to_string(points));
        }
    }
    // Channels with one value at every point (classify8 sets them without a look-up): white
    // with a rising opacity (the benchmarks' function), black, a constant opacity, and zeros
    // of either sign in one channel (-0 first, then +0 first), which must come out as
    // operator() has them
    std::vector<ControlPoint> white, black, flat, negZero, posZero;
    for (int i = 0; i < 9; ++i) {
        const float u = float(i) / 8.0f, a = 1.0f - std::exp(-0.1f * u);
        white.push_back({u, {1.0f, 1.0f, 1.0f, a}});
        black.push_back({u, {0.0f, 0.0f, 0.0f, a}});
        flat.push_back({u, {u, 0.3f, 1.0f - u, 0.25f}});
        negZero.push_back({u, {i % 2 ? 0.0f : -0.0f, -0.0f, u, a}});
        posZero.push_back({u, {i % 2 ? -0.0f : 0.0f, 0.0f, u, a}});
    }
    tfs.emplace_back(white, "white");
    tfs.emplace_back(black, "black");
    tfs.emplace_back(flat, "flat opacity");
    tfs.emplace_back(negZero, "-0 and +0");
    tfs.emplace_back(posZero, "+0 and -0");
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    for (const TransferFunction& tf : tfs) {
        ASSERT_EQ(tf.simd(), tf.points().size() >= 2 && tf.points().size() <= size_t(TransferFunction::kSimdPoints))
            << tf.name();
        if (!tf.simd()) continue;
        // Values: the points, one ulp either side, random ones in and beyond [0, 1], the
        // specials; through a value range so that the normalisation is tested too
        std::vector<float> us = {0.0f, 1.0f, -0.0f, -1.0f, 2.0f, inf, -inf, nan, 1e-30f, 1.0f - 1e-7f};
        for (const ControlPoint& p : tf.points()) {
            us.push_back(p.u);
            us.push_back(std::nextafter(p.u, -1.0f));
            us.push_back(std::nextafter(p.u, 2.0f));
        }
        for (int i = 0; i < 4000; ++i) us.push_back(-0.1f + 1.2f * u01(rng));
        while (us.size() % 8) us.push_back(0.5f);
        const float lo = 3.25f, invRange = 1.0f / 7.5f;
        for (size_t i = 0; i < us.size(); i += 8) {
            float values[8];
            for (int j = 0; j < 8; ++j) values[j] = us[i + j] / invRange + lo;
            Rgba out[8];
            float alphas[8];
            ASSERT_TRUE(tf.classify8(values, lo, invRange, out, alphas)) << tf.name();
            for (int j = 0; j < 8; ++j) {
                const Rgba e = tf((values[j] - lo) * invRange);
                const float got[4] = {out[j].r, out[j].g, out[j].b, out[j].a};
                const float exp[4] = {e.r, e.g, e.b, e.a};
                for (int ch = 0; ch < 4; ++ch) {
                    ASSERT_EQ(bits(got[ch]), bits(exp[ch]))
                        << tf.name() << " value " << values[j] << " channel " << ch << ": " << got[ch] << " vs " << exp[ch];
                }
                ASSERT_EQ(bits(alphas[j]), bits(e.a)) << tf.name();
            }
        }
    }
    // More points than the tables hold, and a single point: declined
    std::vector<ControlPoint> many;
    for (int i = 0; i <= TransferFunction::kSimdPoints; ++i) many.push_back({float(i) / TransferFunction::kSimdPoints, {}});
    const TransferFunction big(many, "big");
    const TransferFunction one({{0.5f, {1, 1, 1, 1}}}, "one");
    float values[8] = {};
    Rgba out[8];
    EXPECT_FALSE(big.classify8(values, 0.0f, 1.0f, out));
    EXPECT_FALSE(one.classify8(values, 0.0f, 1.0f, out));
}

TEST(Simd, SegmentOpacitiesAreTheScalarOnesAtStepsOfOneAndHalfAUnit)
{
    REQUIRE_AVX2();
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u01(0.0f, 1.0f);
    int checked = 0;
    for (double unit : {1.0, 0.7, 3.0}) {
        for (double r : {1.0, 0.5}) {
            for (int trial = 0; trial < 3000; ++trial) {
                // Regular times t0 + k dt (as RegularSampling computes them), dt = r units
                const double dt = r * unit, t0 = 10.0 * u01(rng);
                const uint64_t k = rng() % 200;
                double ts[8];
                float as[8];
                for (int j = 0; j < 8; ++j) {
                    ts[j] = t0 + double(k + 1 + uint64_t(j)) * dt;
                    const int kind = int(rng() % 6);
                    as[j] = kind == 0 ? 0.0f : kind == 1 ? 1.0f : kind == 2 ? 1e-7f * u01(rng) : u01(rng);
                }
                const double tPrev = t0 + double(k) * dt;
                const float aPrev = u01(rng);
                SegmentOpacity seg[8];
                ASSERT_TRUE(segmentOpacities8(tPrev, aPrev, ts, as, 1.0 / unit, seg)) << "r " << r << " unit " << unit;
                for (int j = 0; j < 8; ++j) {
                    const double tb = j == 0 ? tPrev : ts[j - 1];
                    const double a = 0.5 * (double(j == 0 ? aPrev : as[j - 1]) + double(as[j]));
                    const SegmentOpacity e = segmentOpacity(a, std::abs(ts[j] - tb) * (1.0 / unit));
                    ASSERT_EQ(std::memcmp(&seg[j].alpha, &e.alpha, sizeof(double)), 0) << a;
                    ASSERT_EQ(std::memcmp(&seg[j].trans, &e.trans, sizeof(double)), 0) << a;
                    ++checked;
                }
            }
        }
    }
    EXPECT_EQ(checked, 3 * 2 * 3000 * 8);
    // Other lengths, or one segment of another length among them: declined
    double ts[8];
    float as[8];
    for (int j = 0; j < 8; ++j) {
        ts[j] = 0.3 * (j + 1);
        as[j] = 0.5f;
    }
    SegmentOpacity seg[8];
    EXPECT_FALSE(segmentOpacities8(0.0, 0.5f, ts, as, 1.0, seg)) << "0.3 units";
    for (int j = 0; j < 8; ++j) ts[j] = 0.5 * (j + 1);
    EXPECT_TRUE(segmentOpacities8(0.0, 0.5f, ts, as, 1.0, seg));
    ts[5] += 0.01;
    EXPECT_FALSE(segmentOpacities8(0.0, 0.5f, ts, as, 1.0, seg)) << "one longer segment";
    // Only the lanes in use are tested: segments 0-4 (the ones before the longer one), or all
    // but the two it ends and starts; and they are still the scalar opacities
    EXPECT_TRUE(segmentOpacities8(0.0, 0.5f, ts, as, 1.0, seg, 0x1fu));
    EXPECT_FALSE(segmentOpacities8(0.0, 0.5f, ts, as, 1.0, seg, 0x3fu));
    ASSERT_TRUE(segmentOpacities8(0.0, 0.5f, ts, as, 1.0, seg, 0xffu & ~0x60u));
    for (int j : {0, 1, 2, 3, 4, 7}) {
        const SegmentOpacity e = segmentOpacity(0.5, std::abs(ts[j] - (j == 0 ? 0.0 : ts[j - 1])));
        EXPECT_EQ(std::memcmp(&seg[j], &e, sizeof e), 0) << j;
    }
    EXPECT_FALSE(segmentOpacities8(0.0, 0.5f, ts, as, 1.0, seg, 0u)) << "no lane";
}

// RayAccumulator::addPoints (the batched compositing of the SIMD path, its sums in pairs of
// registers) against addPoint() sample by sample: the same record to the bit, over rays of
// regular samples at one and half a unit with opacities 0, 1 (an exactly opaque segment), tiny
// and random, runs of zeros (addPoints composites their segments without a test), thresholds
// crossed inside batches and stop opacities that end a ray inside one. The double sums too.
TEST(Simd, BatchedCompositingIsAddPointBitForBit)
{
    std::mt19937 rng(29);
    std::uniform_real_distribution<float> u01(0.0f, 1.0f);
    int batches = 0, stoppedInside = 0, opaque = 0, zeroRuns = 0;
    for (double stop : {0.95, 0.999, 1.0}) {
        for (double r : {1.0, 0.5}) {
            for (int trial = 0; trial < 400; ++trial) {
                IntegratorSettings s;
                s.opacityUnit = 0.8;
                s.thresholds = {0.02, 0.3, 0.9, 0.999};
                const double dt = r * s.opacityUnit, t0 = 5.0 * u01(rng);
                const int n = 1 + int(rng() % 60);
                const int kind = trial % 5; // the opacities of this ray
                // kind 4: runs of transparent samples (segments of mean opacity 0), the first
                // at the ray's start, between random ones
                const int run = 1 + int(rng() % 12);
                std::vector<double> ts(size_t(n) + 8);
                std::vector<Rgba> cs(size_t(n) + 8);
                for (int k = 0; k < n + 8; ++k) {
                    ts[size_t(k)] = t0 + double(k) * dt;
                    const int pick = int(rng() % 8);
                    float a = kind == 0 ? 0.05f * u01(rng) : u01(rng);
                    if (pick == 0) a = 0.0f;
                    if (pick == 1 && kind == 3) a = 1.0f;
                    if (pick == 2) a = 1e-7f * u01(rng);
                    if (kind == 4 && (k / run) % 2 == 0) a = 0.0f;
                    cs[size_t(k)] = Rgba{u01(rng), u01(rng), u01(rng), a};
                }
                RayRecord one, batched;
                RayAccumulator a(s, one, t0, true, stop), b(s, batched, t0, true, stop);
                int takenOne = 0;
                while (takenOne < n && a.addPoint(ts[size_t(takenOne)], cs[size_t(takenOne)])) ++takenOne;
                takenOne = std::min(takenOne + 1, n);
                int takenBatched = 0;
                bool more = true;
                while (takenBatched < n && more) {
                    const int m = std::min(8, n - takenBatched);
                    float as[8];
                    for (int j = 0; j < 8; ++j) as[j] = cs[size_t(takenBatched + j)].a;
                    SegmentOpacity pre[8];
                    if (b.nextSegments8(&ts[size_t(takenBatched)], as, m, pre)) {
                        const int got = b.addPoints(&ts[size_t(takenBatched)], &cs[size_t(takenBatched)], pre, m, more);
                        stoppedInside += !more && got < m;
                        takenBatched += got;
                        ++batches;
                    } else {
                        more = b.addPoint(ts[size_t(takenBatched)], cs[size_t(takenBatched)]);
                        ++takenBatched;
                    }
                }
                const std::array<double, 5> sumsOne = a.sums(), sumsBatched = b.sums();
                a.finishImage();
                b.finishImage();
                const std::string what = "stop " + std::to_string(stop) + " r " + std::to_string(r) +
                                         " trial " + std::to_string(trial);
                ASSERT_EQ(takenBatched, takenOne) << what;
                ASSERT_EQ(a.count(), b.count()) << what;
                for (int k = 0; k < 4; ++k) {
                    ASSERT_EQ(bits((&one.color.r)[k]), bits((&batched.color.r)[k])) << what << " channel " << k;
                }
                for (int k = 0; k < 5; ++k) {
                    ASSERT_EQ(bits64(sumsOne[size_t(k)]), bits64(sumsBatched[size_t(k)])) << what << " sum " << k;
                }
                zeroRuns += kind == 4;
                for (int i = 0; i < 4; ++i) {
                    ASSERT_EQ(one.tau[i].reached, batched.tau[i].reached) << what << " tau " << i;
                    ASSERT_EQ(one.tau[i].samples, batched.tau[i].samples) << what << " tau " << i;
                    ASSERT_EQ(bits64(one.tau[i].eyeDist), bits64(batched.tau[i].eyeDist)) << what << " tau " << i;
                    ASSERT_EQ(bits64(one.tau[i].volDist), bits64(batched.tau[i].volDist)) << what << " tau " << i;
                }
                opaque += one.color.a == 1.0f;
            }
        }
    }
    EXPECT_GT(batches, 3000);
    EXPECT_GT(stoppedInside, 50);
    EXPECT_GT(opaque, 50);
    EXPECT_GT(zeroRuns, 400);
}

// detail::FrontToBackSink::takeBatch (the ray loop's batches) against take() sample by sample:
// a batch of transparent samples after a transparent sample adds only its count and its last
// sample (RayAccumulator::addTransparentRun), so the record, the value range and the count
// must be those of taking the samples one by one, to the bit: rays with runs of transparent
// samples of every length (shorter and longer than a batch, at the ray's start and between
// visible ones), opacity and luminance thresholds, stops inside a batch, batches classified
// in SIMD (as[] the opacities, lanes past n repeating the last sample) or not.
TEST(Simd, TransparentBatchesAreTakeOneByOneBitForBit)
{
    std::mt19937 rng(41);
    std::uniform_real_distribution<float> u01(0.0f, 1.0f);
    int transparentBatches = 0, stoppedInside = 0;
    for (double stop : {0.9, 0.999}) {
        for (bool luminance : {false, true}) {
            for (int trial = 0; trial < 600; ++trial) {
                IntegratorSettings s;
                s.opacityUnit = 1.0;
                s.stopOpacity = stop;
                s.thresholds = {0.05, 0.4, 0.8};
                if (luminance) {
                    s.thresholdQuantities = {ThresholdQuantity::Opacity, ThresholdQuantity::Luminance,
                                             ThresholdQuantity::Opacity};
                }
                const double dt = trial % 2 ? 1.0 : 0.5, t0 = 3.0 * u01(rng);
                const int n = 1 + int(rng() % 90);
                // Alternating runs: transparent ones of 1..24 samples, visible ones of 1..6
                const size_t count = static_cast<size_t>(n);
                std::vector<double> ts(count);
                std::vector<float> vs(count);
                std::vector<Rgba> cs(count);
                bool clear = rng() % 2 == 0;
                int left = 1 + int(rng() % 24);
                for (int k = 0; k < n; ++k) {
                    if (left-- == 0) {
                        clear = !clear;
                        left = clear ? int(rng() % 24) : int(rng() % 6);
                    }
                    ts[size_t(k)] = t0 + double(k) * dt;
                    vs[size_t(k)] = rng() % 16 == 0 ? -0.0f : 10.0f * u01(rng) - 5.0f;
                    const float a = clear ? 0.0f : 0.3f * u01(rng);
                    cs[size_t(k)] = Rgba{u01(rng), u01(rng), u01(rng), a};
                }
                RayRecord one, batched;
                ValueRange rangeOne, rangeBatched;
                detail::FrontToBackSink a(s, one, t0, rangeOne, nullptr), b(s, batched, t0, rangeBatched, nullptr);
                for (int k = 0; k < n && a.take(ts[size_t(k)], vs[size_t(k)], cs[size_t(k)]); ++k) {
                }
                const bool simd = trial % 3 != 0;
                for (int k = 0; k < n; k += 8) {
                    const int m = std::min(8, n - k);
                    double bt[8];
                    float bv[8], ba[8];
                    Rgba bc[8];
                    for (int j = 0; j < 8; ++j) {
                        const size_t i = size_t(k + std::min(j, m - 1));
                        bt[j] = ts[i];
                        bv[j] = vs[i];
                        bc[j] = cs[i];
                        ba[j] = cs[i].a;
                    }
                    bool allClear = b.accum.lastTransparent();
                    for (int j = 0; j < m; ++j) allClear = allClear && bc[j].a == 0.0f;
                    transparentBatches += allClear;
                    const uint32_t before = b.accum.count();
                    if (!b.takeBatch(bt, bv, bc, ba, m, simd)) {
                        stoppedInside += b.accum.count() - before < uint32_t(m);
                        break;
                    }
                }
                const std::string what = "stop " + std::to_string(stop) + " luminance " +
                                         std::to_string(luminance) + " trial " + std::to_string(trial);
                ASSERT_EQ(a.accum.count(), b.accum.count()) << what;
                const std::array<double, 5> sa = a.accum.sums(), sb = b.accum.sums();
                for (int k = 0; k < 5; ++k) ASSERT_EQ(bits64(sa[size_t(k)]), bits64(sb[size_t(k)])) << what << " sum " << k;
                a.accum.finishImage();
                b.accum.finishImage();
                for (int k = 0; k < 4; ++k) {
                    ASSERT_EQ(bits((&one.color.r)[k]), bits((&batched.color.r)[k])) << what << " channel " << k;
                }
                for (int i = 0; i < 3; ++i) {
                    ASSERT_EQ(one.tau[i].reached, batched.tau[i].reached) << what << " tau " << i;
                    ASSERT_EQ(one.tau[i].samples, batched.tau[i].samples) << what << " tau " << i;
                    ASSERT_EQ(bits64(one.tau[i].eyeDist), bits64(batched.tau[i].eyeDist)) << what << " tau " << i;
                    ASSERT_EQ(bits64(one.tau[i].volDist), bits64(batched.tau[i].volDist)) << what << " tau " << i;
                }
                ASSERT_EQ(bits(rangeOne.lo()), bits(rangeBatched.lo())) << what;
                ASSERT_EQ(bits(rangeOne.hi()), bits(rangeBatched.hi())) << what;
            }
        }
    }
    EXPECT_GT(transparentBatches, 1000);
    EXPECT_GT(stoppedInside, 20);
}

TEST(Simd, ValueRangeIsTheSequentialMinimumAndMaximum)
{
    // ValueRange (RayIntegrator.h) takes full batches in per-lane accumulators: the result
    // must be std::min/std::max one value at a time, in order, bit for bit, whatever the
    // values: 0 and -0 in either order (the first of equal values wins), NaN (never taken),
    // infinities, partial batches, single values between batches
    std::mt19937 rng(11);
    const float inf = std::numeric_limits<float>::infinity();
    const float specials[] = {0.0f, -0.0f, std::numeric_limits<float>::quiet_NaN(), inf, -inf,
                              1.0f, -1.0f, std::numeric_limits<float>::denorm_min()};
    for (int trial = 0; trial < 20000; ++trial) {
        ValueRange range;
        float lo = inf, hi = -inf;
        const int pieces = 1 + int(rng() % 6);
        for (int p = 0; p < pieces; ++p) {
            float v[8];
            const int n = rng() % 3 == 0 ? int(rng() % 9) : 8;
            const int mode = int(rng() % 4);
            for (int j = 0; j < 8; ++j) {
                const uint32_t r = rng();
                if (mode == 0) v[j] = specials[r % 8];            // mostly specials
                else if (mode == 1) v[j] = float(int(r % 5) - 2);  // small integers: ties
                else if (mode == 2) v[j] = r % 4 == 0 ? specials[(r >> 3) % 2] : float(r % 3);
                else v[j] = std::ldexp(float(int(r % 2001) - 1000), int((r >> 11) % 20) - 10);
            }
            if (rng() % 4 == 0) {
                range.add(v[0]);
                lo = std::min(lo, v[0]);
                hi = std::max(hi, v[0]);
            } else {
                range.add(v, n);
                for (int j = 0; j < n; ++j) {
                    lo = std::min(lo, v[j]);
                    hi = std::max(hi, v[j]);
                }
            }
        }
        ASSERT_EQ(bits(range.lo()), bits(lo)) << "trial " << trial;
        ASSERT_EQ(bits(range.hi()), bits(hi)) << "trial " << trial;
    }
}

TEST(Simd, RendersAreBitIdenticalWithAndWithoutSimd)
{
    // Volumes whose copy is dense in each storage (the trilinear batches run) and the ray loop
    // over every kind of batch: steps of 1 and 1/2 unit (segment opacities in SIMD), 1/4 and
    // 0.7 (scalar segments), rays that stop inside a batch, thresholds crossed inside batches,
    // front to back and back to front, orthographic and perspective, two threads
    const std::string dir = std::string(VDBC_SOURCE_DIR) + "/volumes/";
    struct Case
    {
        Volume vol;
        std::string name;
    };
    std::vector<Case> cases;
    cases.push_back({loadVolume(dir + "hipip_ironProt_64x64x64_uint8.nhdr", LoadOptions{}), "hipip u8"});
    cases.push_back({loadVolume(dir + "headsq_quarter_64x64x93_uint16le.nhdr", LoadOptions{}), "headsq u16"});
    cases.push_back({loadVolume(dir + "cortex_smoke_fog.vdb", LoadOptions{}), "smoke f32"});
    cases.push_back({shiftedVolume(40, openvdb::Coord(-20, 3, -7),
                                   [](int i, int j, int k) { return float(std::cos(0.2 * i) * std::sin(0.3 * j + 0.1 * k)); }),
                     "generated f32"});
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    for (const Case& c : cases) {
        Vec3d lo(1e300), hi(-1e300);
        expandWorldBounds(c.vol, lo, hi);
        for (Projection proj : {Projection::Orthographic, Projection::Perspective}) {
            CameraSpec cs;
            cs.width = 48;
            cs.height = 40;
            cs.projection = proj;
            cs.viewDir = proj == Projection::Orthographic ? Vec3d(0.0, 0.0, -1.0) : Vec3d(0.4, -0.7, -0.6);
            const Camera cam = makeCamera(cs, lo, hi);
            for (const std::string spec : {"regular:step=1", "regular:step=0.5", "regular:step=0.25", "regular:step=0.7"}) {
                for (Direction direction : {Direction::FrontToBack, Direction::BackToFront}) {
                    RenderSettings on;
                    on.threads = 2;
                    on.integrator.thresholds = {0.05, 0.4, 0.9};
                    on.integrator.stopOpacity = 0.95;
                    on.integrator.opacityUnit = c.vol.grid->voxelSize()[0];
                    on.integrator.direction = direction;
                    on.rangeLo = c.vol.minValue;
                    on.rangeHi = c.vol.maxValue;
                    for (const bool copy : {true, false}) {
                        // With the dense copy, and without it (the batches read the tree)
                        if (!copy) on.brickBudget = 0;
                        RenderSettings off = on;
                        off.integrator.simd = false;
                        const std::string what = c.name + " " + spec + (proj == Projection::Perspective ? " persp" : " ortho") +
                                                 (direction == Direction::FrontToBack ? " ftb" : " btf") +
                                                 (copy ? " copy" : " tree");
                        const auto sideOn = makeSideIntegrator(c.vol, parseAlgorithmSpec(spec), cam, tf, on);
                        const auto sideOff = makeSideIntegrator(c.vol, parseAlgorithmSpec(spec), cam, tf, off);
                        EXPECT_EQ(sideOn->acceleration().brickLayout, copy ? "dense" : "") << what << ": the batches run";
                        test::expectIdenticalResults(renderSides({sideOn.get()}, {"A"}, cam, on, nullptr)[0],
                                                     renderSides({sideOff.get()}, {"A"}, cam, off, nullptr)[0], what,
                                                     "SIMD", "scalar");
                    }
                }
            }
        }
    }
}
