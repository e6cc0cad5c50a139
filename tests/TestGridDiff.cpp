/// @file TestGridDiff.cpp
/// @brief The voxel-level grid diff (diff/GridDiff.h, DiffJob.h, DiffGate.h) on hand-built grids
/// whose differences are known by construction.

#include <vdbc/core/Exceptions.h>
#include <vdbc/diff/DiffGate.h>
#include <vdbc/diff/DiffJob.h>
#include <vdbc/diff/GridDiff.h>
#include <vdbc/io/Preview.h>
#include <vdbc/io/VolumeLoader.h>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <openvdb/tools/ValueTransformer.h>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include "support/Run.h"
#include "support/TempDir.h"
#include "support/VdbEdits.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

namespace {

using openvdb::Coord;
using vdbc::GridDiffOptions;
using vdbc::GridDiffResult;
using vdbc::diffGrids;
using vdbc::test::TempDir;

struct Init
{
    Init() { openvdb::initialize(); }
};
const Init sInit;

uint64_t activeCount(const openvdb::GridBase::Ptr& g) { return g ? g->activeVoxelCount() : 0; }

/// A: the box [0,15]^3 (8 leaves) active with value 10, except (15,15,15) inactive holding 10.
openvdb::FloatGrid::Ptr boxGrid()
{
    auto g = openvdb::FloatGrid::create(0.0f);
    auto acc = g->getAccessor();
    for (int k = 0; k < 16; ++k)
        for (int j = 0; j < 16; ++j)
            for (int i = 0; i < 16; ++i) acc.setValueOn(Coord(i, j, k), 10.0f);
    acc.setValueOff(Coord(15, 15, 15), 10.0f);
    g->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
    g->setName("density");
    return g;
}

// Changes made to B (a deep copy of A), all in leaf (0,0,0)
const std::vector<std::pair<Coord, float>> kChanges = {
    {Coord(3, 4, 5), 3.25f}, {Coord(1, 1, 1), 0.5f}, {Coord(2, 2, 2), -1.0f}, {Coord(0, 0, 1), 1.5f},
    {Coord(4, 4, 4), -2.0f}, {Coord(5, 5, 5), 2.5f}, {Coord(6, 6, 6), -0.25f}};
// Deactivated in B (values kept), all in leaf (8,0,0)
const std::vector<Coord> kOff = {Coord(8, 0, 0), Coord(9, 0, 0), Coord(10, 1, 2), Coord(11, 3, 3),
                                 Coord(15, 7, 7)};
// New in B, value 1, outside A's leaves
const std::vector<Coord> kNew = {Coord(16, 0, 0), Coord(100, 100, 100), Coord(-1, -1, -1)};

openvdb::FloatGrid::Ptr changedGrid(const openvdb::FloatGrid& a)
{
    auto b = a.deepCopy();
    auto acc = b->getAccessor();
    for (const auto& c : kChanges) acc.setValueOn(c.first, 10.0f + c.second);
    for (const Coord& c : kOff) acc.setValueOff(c);
    for (const Coord& c : kNew) acc.setValueOn(c, 1.0f);
    acc.setValueOff(Coord(15, 15, 15), 12.0f); // inactive on both sides, value changed
    return b;
}

TEST(GridDiff, ExactCountsOfChangedDeactivatedAndNewVoxels)
{
    auto a = boxGrid();
    auto b = changedGrid(*a);
    GridDiffOptions opt;
    opt.thresholds = {1.0, 0.3};
    vdbc::GridDiffGrids grids;
    const GridDiffResult r = diffGrids(a, b, opt, &grids);
    ASSERT_TRUE(r.compared) << r.note;
    EXPECT_EQ(r.activeA, 4095u);
    EXPECT_EQ(r.activeB, 4095u - kOff.size() + kNew.size());
    EXPECT_EQ(r.both, 4095u - kOff.size());
    EXPECT_EQ(r.onlyA, kOff.size());
    EXPECT_EQ(r.onlyB, kNew.size());
    EXPECT_EQ(r.valueDiffers, kChanges.size());
    EXPECT_EQ(r.inactiveDiffers, 1u);
    EXPECT_EQ(r.inactiveTilesDiffer, 0u);
    EXPECT_EQ(r.leavesA, 8u);
    EXPECT_EQ(r.leavesIdentical, 5u); // 8 leaves, 3 touched (changes, deactivations, inactive value)
    EXPECT_FALSE(r.transformDiffers);
    EXPECT_FALSE(r.backgroundDiffers);

    // |d| over the union: the changes, the new voxels (1 - A's background 0), zeros elsewhere
    double sum = 0, sumSq = 0;
    for (const auto& c : kChanges) {
        sum += c.second;
        sumSq += double(c.second) * c.second;
    }
    sum += double(kNew.size());
    sumSq += double(kNew.size());
    const double n = 4095.0 + double(kNew.size());
    EXPECT_EQ(r.d.count, uint64_t(n));
    EXPECT_DOUBLE_EQ(r.d.maxAbs, 3.25);
    EXPECT_EQ(r.d.maxIjk, Coord(3, 4, 5));
    EXPECT_DOUBLE_EQ(r.d.maxWorld[0], 1.5);
    EXPECT_DOUBLE_EQ(r.d.maxWorld[1], 2.0);
    EXPECT_DOUBLE_EQ(r.d.maxWorld[2], 2.5);
    EXPECT_NEAR(r.d.mean, sum / n, 1e-15);
    EXPECT_NEAR(r.d.rms, std::sqrt(sumSq / n), 1e-15);
    // value range over both sides' active values: 1 (new) .. 13.25; PSNR against it
    EXPECT_DOUBLE_EQ(r.valueMin, 1.0);
    EXPECT_DOUBLE_EQ(r.valueMax, 13.25);
    EXPECT_NEAR(r.psnr, 20.0 * std::log10(12.25 / std::sqrt(sumSq / n)), 1e-9);
    // gate counts: |d| > 1 -> 1.5, 2, 2.5, 3.25; |d| > 0.3 -> those, 0.5, 1 and the 3 new voxels
    ASSERT_EQ(r.countAbove.size(), 2u);
    EXPECT_EQ(r.countAbove[0], 4u);
    EXPECT_EQ(r.countAbove[1], 9u);
    // histogram: 64 bins of 3.25/64; the zeros in bin 0, 3.25 in the last
    ASSERT_EQ(r.histogram.size(), 64u);
    uint64_t total = 0;
    for (uint64_t c : r.histogram) total += c;
    EXPECT_EQ(total, uint64_t(n));
    EXPECT_EQ(r.histogram[0], uint64_t(n) - kChanges.size() - kNew.size());
    EXPECT_EQ(r.histogram[63], 1u);
    EXPECT_EQ(r.histogram[size_t(1.0 / 3.25 * 64)], 4u); // |d| = 1: the -1 and the 3 new voxels

    // The grids
    EXPECT_EQ(activeCount(grids.onlyA), kOff.size());
    EXPECT_EQ(activeCount(grids.onlyB), kNew.size());
    EXPECT_EQ(activeCount(grids.valueDiffers), kChanges.size());
    for (const Coord& c : kOff) EXPECT_TRUE(grids.onlyA->tree().isValueOn(c));
    for (const Coord& c : kNew) EXPECT_TRUE(grids.onlyB->tree().isValueOn(c));
    EXPECT_EQ(activeCount(grids.difference), kChanges.size() + kNew.size()); // deactivated: d = 0
    EXPECT_EQ(grids.difference->tree().getValue(Coord(3, 4, 5)), 3.25f);
    EXPECT_EQ(grids.difference->tree().getValue(Coord(4, 4, 4)), -2.0f);
    EXPECT_EQ(grids.difference->transform(), a->transform());
}

TEST(GridDiff, TolerancesAbsoluteAndRelative)
{
    auto a = boxGrid();
    auto b = changedGrid(*a);
    GridDiffOptions opt;
    opt.absTol = 1.0; // |d| > 1: 1.5, -2, 2.5, 3.25
    EXPECT_EQ(diffGrids(a, b, opt, nullptr).valueDiffers, 4u);
    opt.absTol = 0.0;
    opt.relTol = 0.1; // |d| > 0.1 max(|a|, |b|): 1.5 > 1.15, 2 > 1, 2.5 > 1.25, 3.25 > 1.325
    EXPECT_EQ(diffGrids(a, b, opt, nullptr).valueDiffers, 4u);
    opt.relTol = 0.2; // 2.5 > 2.5 no; 3.25 > 2.65 yes
    EXPECT_EQ(diffGrids(a, b, opt, nullptr).valueDiffers, 1u);
}

TEST(GridDiff, TransformBackgroundAndMetadataDifferences)
{
    auto a = openvdb::FloatGrid::create(0.0f);
    a->tree().setValueOn(Coord(0, 0, 0), 5.0f);
    auto b = openvdb::FloatGrid::create(2.0f);
    b->tree().setValueOn(Coord(0, 0, 0), 5.0f);
    b->setTransform(openvdb::math::Transform::createLinearTransform(0.25));
    b->insertMeta("author", openvdb::StringMetadata("someone"));
    const GridDiffResult r = diffGrids(a, b, GridDiffOptions(), nullptr);
    EXPECT_TRUE(r.transformDiffers);
    EXPECT_DOUBLE_EQ(r.voxelSizeA[0], 1.0);
    EXPECT_DOUBLE_EQ(r.voxelSizeB[0], 0.25);
    EXPECT_TRUE(r.backgroundDiffers);
    EXPECT_EQ(r.backgroundA, "0");
    EXPECT_EQ(r.backgroundB, "2");
    ASSERT_EQ(r.metadata.size(), 1u);
    EXPECT_EQ(r.metadata[0].key, "author");
    EXPECT_EQ(r.metadata[0].a, "");
    EXPECT_EQ(r.both, 1u);
    EXPECT_EQ(r.valueDiffers, 0u);
    EXPECT_EQ(r.inactiveDiffers, 511u); // the leaf's other voxels hold 0 in A, 2 in B
    EXPECT_EQ(r.inactiveTilesDiffer, 0u); // the internal nodes' tiles are each side's background
}

TEST(GridDiff, TilesComparedAsTiles)
{
    auto a = openvdb::FloatGrid::create(0.0f);
    auto b = openvdb::FloatGrid::create(0.0f);
    // A: a leaf-sized active tile of 3 at the origin; B: the same region as a leaf, one voxel 4
    a->tree().addTile(1, Coord(0, 0, 0), 3.0f, true);
    b->tree().addTile(1, Coord(0, 0, 0), 3.0f, true);
    b->tree().voxelizeActiveTiles();
    b->tree().setValueOn(Coord(1, 2, 3), 4.0f);
    // both: a 128^3 tile of 1; B only: a 128^3 tile of 7
    a->tree().addTile(2, Coord(128, 0, 0), 1.0f, true);
    b->tree().addTile(2, Coord(128, 0, 0), 1.0f, true);
    b->tree().addTile(2, Coord(0, 128, 0), 7.0f, true);
    vdbc::GridDiffGrids grids;
    const GridDiffResult r = diffGrids(a, b, GridDiffOptions(), &grids);
    const uint64_t big = 128ull * 128 * 128;
    EXPECT_EQ(r.both, 512u + big);
    EXPECT_EQ(r.onlyA, 0u);
    EXPECT_EQ(r.onlyB, big);
    EXPECT_EQ(r.valueDiffers, 1u);
    EXPECT_DOUBLE_EQ(r.d.maxAbs, 7.0);
    EXPECT_EQ(r.d.maxIjk, Coord(0, 128, 0));
    EXPECT_NEAR(r.d.mean, (1.0 + 7.0 * double(big)) / double(512 + 2 * big), 1e-12);
    EXPECT_EQ(activeCount(grids.onlyB), big);
    EXPECT_EQ(activeCount(grids.valueDiffers), 1u);
    EXPECT_EQ(activeCount(grids.difference), big + 1);
    EXPECT_EQ(r.histogram.back(), big);
}

TEST(GridDiff, Vec3MagnitudeAndAngle)
{
    auto a = openvdb::Vec3SGrid::create();
    for (int k = 0; k < 8; ++k)
        for (int j = 0; j < 8; ++j)
            for (int i = 0; i < 8; ++i) a->tree().setValueOn(Coord(i, j, k), openvdb::Vec3s(1, 0, 0));
    auto b = a->deepCopy();
    b->tree().setValueOn(Coord(1, 2, 3), openvdb::Vec3s(0, 1, 0)); // |d| sqrt 2, 90 degrees
    b->tree().setValueOn(Coord(4, 4, 4), openvdb::Vec3s(2, 0, 0)); // |d| 1, 0 degrees
    vdbc::GridDiffGrids grids;
    const GridDiffResult r = diffGrids(a, b, GridDiffOptions(), &grids);
    ASSERT_TRUE(r.isVector);
    EXPECT_EQ(r.valueDiffers, 2u);
    EXPECT_NEAR(r.d.maxAbs, std::sqrt(2.0), 1e-15);
    EXPECT_EQ(r.d.maxIjk, Coord(1, 2, 3));
    EXPECT_NEAR(r.d.meanAbs, (std::sqrt(2.0) + 1.0) / 512.0, 1e-15);
    EXPECT_NEAR(r.d.mean, r.d.meanAbs, 0.0);
    EXPECT_EQ(r.angleDeg.count, 512u);
    EXPECT_NEAR(r.angleDeg.maxAbs, 90.0, 1e-12);
    EXPECT_EQ(r.angleDeg.maxIjk, Coord(1, 2, 3));
    EXPECT_DOUBLE_EQ(r.valueMax, 2.0); // largest magnitude
    EXPECT_NEAR(grids.difference->tree().getValue(Coord(1, 2, 3)), std::sqrt(2.0f), 1e-6);
    EXPECT_EQ(activeCount(grids.difference), 2u);
}

TEST(GridDiff, LevelSetShiftedByAKnownDistance)
{
    const float vs = 0.5f, radius = 10.0f, shift = 0.25f; // shift: half a voxel along x
    auto a = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(radius, openvdb::Vec3f(0, 0, 0), vs, 3.0f);
    auto b = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(radius, openvdb::Vec3f(shift, 0, 0), vs, 3.0f);
    const GridDiffResult r = diffGrids(a, b, GridDiffOptions(), nullptr);
    ASSERT_TRUE(r.isLevelSet);
    // Exact distances: | |p - c - s| - |p - c| | <= s, with equality on the x axis
    EXPECT_NEAR(r.sdfVoxels.maxAbs, shift / vs, 1e-5);
    EXPECT_LE(r.sdfVoxels.maxAbs, shift / vs + 1e-5);
    EXPECT_EQ(r.sdfVoxels.maxIjk.y(), 0);
    EXPECT_EQ(r.sdfVoxels.maxIjk.z(), 0);
    EXPECT_NEAR(r.surfaceDisplacement.maxAbs, shift, 1e-5);
    // near the surface |d| ~ s |cos theta|, whose mean over a sphere is s / 2
    EXPECT_NEAR(r.surfaceDisplacement.meanAbs, shift / 2, 0.1 * shift / 2);
    EXPECT_GT(r.surfaceDisplacement.count, 1000u);
}

TEST(GridDiff, LevelSetOffsetInPlace)
{
    // B = A + 0.05 on every active voxel: same topology everywhere (the leaves' plain loops)
    const double vs = 0.5, offset = 0.05;
    auto a = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(10.0f, openvdb::Vec3f(0), float(vs), 3.0f);
    auto b = a->deepCopy();
    openvdb::tools::foreach(b->beginValueOn(), [&](const openvdb::FloatGrid::ValueOnIter& it) {
        it.setValue(*it + float(offset));
    });
    uint64_t near = 0; // brute force: A's active voxels within one voxel of the surface
    for (auto it = a->cbeginValueOn(); it; ++it) near += std::abs(double(*it)) <= vs;
    const GridDiffResult r = diffGrids(a, b, GridDiffOptions(), nullptr);
    ASSERT_TRUE(r.isLevelSet);
    EXPECT_EQ(r.both, a->activeVoxelCount());
    EXPECT_EQ(r.onlyA + r.onlyB, 0u);
    EXPECT_EQ(r.sdfVoxels.count, r.both);
    EXPECT_NEAR(r.sdfVoxels.maxAbs, offset / vs, 1e-5); // float rounding of v + 0.05
    EXPECT_NEAR(r.sdfVoxels.mean, offset / vs, 1e-5);
    EXPECT_EQ(r.surfaceDisplacement.count, near);
    EXPECT_NEAR(r.surfaceDisplacement.maxAbs, offset, 1e-6);
    EXPECT_NEAR(r.surfaceDisplacement.meanAbs, offset, 1e-6);
}

TEST(GridDiff, BoolMaskAndIntegerGrids)
{
    auto a = openvdb::BoolGrid::create(false);
    for (int i = 0; i < 10; ++i) a->tree().setValueOn(Coord(i, 0, 0), true);
    auto b = a->deepCopy();
    b->tree().setValueOn(Coord(3, 0, 0), false); // active, value changed
    b->tree().setValueOff(Coord(5, 0, 0));       // deactivated
    GridDiffResult r = diffGrids(a, b, GridDiffOptions(), nullptr);
    EXPECT_EQ(r.both, 9u);
    EXPECT_EQ(r.valueDiffers, 1u);
    EXPECT_EQ(r.onlyA, 1u);
    EXPECT_DOUBLE_EQ(r.d.maxAbs, 1.0);

    auto ma = openvdb::MaskGrid::create();
    ma->tree().topologyUnion(a->tree());
    auto mb = openvdb::MaskGrid::create();
    mb->tree().topologyUnion(b->tree());
    mb->tree().setValueOn(Coord(50, 0, 0));
    r = diffGrids(ma, mb, GridDiffOptions(), nullptr);
    EXPECT_EQ(r.both, 9u);
    EXPECT_EQ(r.onlyA, 1u);
    EXPECT_EQ(r.onlyB, 1u);
    EXPECT_EQ(r.valueDiffers, 0u);

    auto ia = openvdb::Int64Grid::create(0);
    ia->tree().setValueOn(Coord(0, 0, 0), int64_t(1) << 40);
    ia->tree().setValueOn(Coord(1, 0, 0), 5);
    auto ib = ia->deepCopy();
    ib->tree().setValueOn(Coord(0, 0, 0), (int64_t(1) << 40) + 3);
    r = diffGrids(ia, ib, GridDiffOptions(), nullptr);
    EXPECT_EQ(r.valueDiffers, 1u);
    EXPECT_DOUBLE_EQ(r.d.maxAbs, 3.0);

    // different value types are reported, not compared
    r = diffGrids(a, ia, GridDiffOptions(), nullptr);
    EXPECT_FALSE(r.compared);
    EXPECT_NE(r.note.find("value types differ"), std::string::npos);
}

TEST(GridDiff, SameNumbersWhateverTheThreadCount)
{
    auto a = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(30.0f, openvdb::Vec3f(0), 0.5f);
    auto b = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(30.0f, openvdb::Vec3f(0.1f, 0.2f, 0), 0.5f);
    GridDiffResult r1, r2;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        r1 = diffGrids(a, b, GridDiffOptions(), nullptr);
    }
    r2 = diffGrids(a, b, GridDiffOptions(), nullptr);
    EXPECT_EQ(r1.d.mean, r2.d.mean); // bit for bit
    EXPECT_EQ(r1.d.rms, r2.d.rms);
    EXPECT_EQ(r1.d.maxIjk, r2.d.maxIjk);
    EXPECT_EQ(r1.histogram, r2.histogram);
}

TEST(GridDiff, InactiveTilesAndOneSidedLeaves)
{
    // A: a leaf-sized inactive tile of 5, a 128^3 inactive tile of 1 and a leaf with one active
    // voxel (its other voxels hold A's background 0); B: background 2, an inactive tile of 6
    // where A has the 5, nothing elsewhere
    auto a = openvdb::FloatGrid::create(0.0f);
    a->tree().addTile(1, Coord(0, 0, 0), 5.0f, false);
    a->tree().addTile(2, Coord(128, 0, 0), 1.0f, false);
    a->tree().setValueOn(Coord(1000, 0, 0), 7.0f);
    auto b = openvdb::FloatGrid::create(2.0f);
    b->tree().addTile(1, Coord(0, 0, 0), 6.0f, false);
    vdbc::GridDiffGrids grids;
    const GridDiffResult r = diffGrids(a, b, GridDiffOptions(), &grids);
    // the 5/6 pair and the 1 against B's background 2; the other tiles are both backgrounds
    EXPECT_EQ(r.inactiveTilesDiffer, 2u);
    EXPECT_EQ(r.onlyA, 1u);
    EXPECT_EQ(r.onlyB, 0u);
    EXPECT_EQ(r.both, 0u);
    EXPECT_EQ(r.activeA, 1u);
    EXPECT_EQ(r.leavesA, 1u);
    EXPECT_EQ(r.leavesB, 0u);
    EXPECT_EQ(r.inactiveDiffers, 511u); // the leaf's inactive 0s against B's background 2
    EXPECT_DOUBLE_EQ(r.d.maxAbs, 5.0);  // B's background 2 - 7
    EXPECT_DOUBLE_EQ(r.d.mean, -5.0);
    EXPECT_EQ(r.d.maxIjk, Coord(1000, 0, 0));
    EXPECT_EQ(activeCount(grids.onlyA), 1u);
    EXPECT_TRUE(grids.onlyA->tree().isValueOn(Coord(1000, 0, 0)));
    EXPECT_EQ(grids.difference->tree().getValue(Coord(1000, 0, 0)), -5.0f);
}

TEST(GridDiff, ValueRangeIgnoresNaNAndKeepsTheFirstZero)
{
    // One fully active leaf of 1 + n; the value range's minimum is a zero, and its sign is the
    // first zero's in offset order (-0 at offset 2, +0 at offset 5: different SIMD lanes)
    auto a = openvdb::FloatGrid::create(0.0f);
    {
        auto* leaf = a->tree().touchLeaf(Coord(0, 0, 0));
        float* v = leaf->buffer().data();
        for (openvdb::Index n = 0; n < 512; ++n) v[n] = 1.0f + float(n);
        v[2] = -0.0f;
        v[5] = 0.0f;
        v[0] = std::numeric_limits<float>::quiet_NaN();
        leaf->setValuesOn();
    }
    for (const bool changed : {false, true}) { // identical leaves; one value changed in B
        auto b = a->deepCopy();
        if (changed) b->tree().setValueOn(Coord(7, 7, 7), 2000.0f); // offset 511: 512 -> 2000
        const GridDiffResult r = diffGrids(a, b, GridDiffOptions(), nullptr);
        EXPECT_EQ(r.leavesIdentical, changed ? 0u : 1u);
        EXPECT_EQ(r.valueMin, 0.0);
        EXPECT_TRUE(std::signbit(r.valueMin)) << "changed " << changed;
        EXPECT_EQ(r.valueMax, changed ? 2000.0 : 512.0) << "NaN never enters the range";
    }
    // +0 first: the minimum is +0
    auto c = a->deepCopy();
    c->tree().setValueOn(Coord(0, 0, 2), 0.0f);
    c->tree().setValueOn(Coord(0, 0, 5), -0.0f);
    const GridDiffResult r = diffGrids(c, c->deepCopy(), GridDiffOptions(), nullptr);
    EXPECT_FALSE(std::signbit(r.valueMin));
}

TEST(GridDiff, HistogramBinsAsDefined)
{
    // |d| at and next to every bin edge k max / bins: each voxel's bin by brute force from the
    // definition min(int(|d| / max * bins), bins - 1)
    const int bins = 1000;
    const double maxAbs = 0.7;
    auto a = openvdb::DoubleGrid::create(0.0);
    auto b = openvdb::DoubleGrid::create(0.0);
    std::vector<double> ds;
    for (int k = 0; k <= bins; ++k) {
        const double edge = k == bins ? maxAbs : double(k) * maxAbs / bins;
        for (double x : {std::nextafter(edge, 0.0), edge, std::nextafter(edge, 1.0)}) {
            if (x > 0.0 && x <= maxAbs) ds.push_back(x);
        }
    }
    std::vector<uint64_t> expected(size_t(bins), 0);
    for (size_t i = 0; i < ds.size(); ++i) {
        const Coord c(int(i % 64), int(i / 64), 0);
        a->tree().setValueOn(c, 1.0);
        b->tree().setValueOn(c, 1.0 + ds[i]);
    }
    // the d each voxel really gets (1 + x - 1 rounds), binned by the definition
    double top = 0.0;
    std::vector<double> got;
    for (size_t i = 0; i < ds.size(); ++i) {
        got.push_back(std::abs((1.0 + ds[i]) - 1.0));
        top = std::max(top, got.back());
    }
    for (double x : got) expected[size_t(std::min(int(x / top * bins), bins - 1))] += 1;
    GridDiffOptions opt;
    opt.histogramBins = bins;
    const GridDiffResult r = diffGrids(a, b, opt, nullptr);
    EXPECT_EQ(r.histogramMax, top);
    EXPECT_EQ(r.histogram, expected);
}

TEST(GridDiff, HistogramOfFloatsWhoseDifferenceRoundsOntoABinEdge)
{
    // Float grids: d = b - a in double lies a hair below, at, or a hair above each bin start k/64
    // (b = k/64, a = +-2^-40 or 0), so float(d) is the bin start in all three cases and only
    // the double decides the bin. Expected bins by brute force from the definition
    // min(int(|d| / max * bins), bins - 1), max = 1 (a voxel with a = 0, b = 1).
    const int bins = 64;
    auto a = openvdb::FloatGrid::create(0.0f);
    auto b = openvdb::FloatGrid::create(0.0f);
    std::vector<std::pair<float, float>> ab = {{0.0f, 1.0f}};
    const float tiny = std::ldexp(1.0f, -40);
    for (int k = 1; k < bins; ++k) {
        for (float x : {tiny, 0.0f, -tiny}) ab.emplace_back(x, float(k) / float(bins));
    }
    std::vector<uint64_t> expected(size_t(bins), 0);
    for (size_t i = 0; i < ab.size(); ++i) {
        const Coord c(int(i % 16), int(i / 16), 0);
        a->tree().setValueOn(c, ab[i].first);
        b->tree().setValueOn(c, ab[i].second);
        const double ad = std::abs(double(ab[i].second) - double(ab[i].first));
        expected[size_t(std::min(int(ad / 1.0 * bins), bins - 1))] += 1;
    }
    EXPECT_EQ(expected[0], 1u);        // 1/64 - 2^-40 (no voxel has d = 0)
    EXPECT_EQ(expected[bins - 1], 3u); // 63/64, 63/64 + 2^-40 and 1
    GridDiffOptions opt;
    opt.histogramBins = bins;
    for (bool grids : {true, false}) {
        vdbc::GridDiffGrids out;
        const GridDiffResult r = diffGrids(a, b, opt, grids ? &out : nullptr);
        EXPECT_EQ(r.histogramMax, 1.0);
        EXPECT_EQ(r.histogram, expected) << (grids ? "with grids" : "without grids");
    }
}

/// A compared grid's gate counts: @a total union voxels, @a failing over --fail, @a warning over
/// --warn, the largest |d|
GridDiffResult gateCounts(uint64_t total, uint64_t failing, uint64_t warning, double maxAbs)
{
    GridDiffResult r;
    r.compared = true;
    r.d.count = total;
    r.d.maxAbs = maxAbs;
    r.countAbove = {failing, warning};
    return r;
}

vdbc::DiffGateOptions gateOptions(double fail, double warn, double failPercent, double warnPercent,
                                  double hardFail = std::numeric_limits<double>::infinity())
{
    vdbc::DiffGateOptions g;
    g.fail = fail;
    g.warn = warn;
    g.failPercent = failPercent;
    g.warnPercent = warnPercent;
    g.hardFail = hardFail;
    return g;
}

TEST(DiffGate, IdiffRules)
{
    vdbc::DiffGateOptions g = gateOptions(0.1, 0.01, 5, 0);
    using vdbc::GateLevel;
    using vdbc::gateGrid;
    EXPECT_EQ(gateGrid(g.gates(), gateCounts(100, 5, 5, 0.5)).level, GateLevel::Warning); // 5 > 5 % of 100: no
    EXPECT_EQ(gateGrid(g.gates(), gateCounts(100, 6, 6, 0.5)).level, GateLevel::Failure);
    EXPECT_EQ(gateGrid(g.gates(), gateCounts(100, 0, 0, 0.0)).level, GateLevel::Pass);
    EXPECT_EQ(gateGrid(g.gates(), gateCounts(100, 0, 0, 0.0)).reason, "");
    g.hardFail = 0.4;
    EXPECT_EQ(gateGrid(g.gates(), gateCounts(100, 1, 1, 0.5)).level, GateLevel::Failure);
    g.failPercent = 150;
    EXPECT_THROW(g.gates(), vdbc::UsageError);
}

TEST(DiffGate, ReasonsNameTheOptionThatTripped)
{
    const vdbc::DiffGateOptions g = gateOptions(0.1, 0.01, 5, 0, 0.4);
    // the hard limit first, then the failure count, then the warning count
    EXPECT_EQ(vdbc::gateGrid(g.gates(), gateCounts(100, 6, 6, 0.5)).reason, "max |d| 0.5 > --hardfail 0.4");
    EXPECT_EQ(vdbc::gateGrid(g.gates(), gateCounts(100, 6, 6, 0.25)).reason,
              "6 of 100 voxels have |d| > --fail 0.1 (allowed: 5 %)");
    EXPECT_EQ(vdbc::gateGrid(g.gates(), gateCounts(100, 5, 7, 0.25)).reason,
              "7 of 100 voxels have |d| > --warn 0.01 (allowed: 0 %)");
}

TEST(DiffGate, ExactlyThePercentageDoesNotTrip)
{
    // "more than P %": 29 of 100 voxels is 29 %, not more (29 / 100 * 100 rounds below 29 in
    // doubles; the rule compares 100 * count with P * total)
    vdbc::DiffGateOptions g = gateOptions(0.1, 0.1, 29, 29);
    EXPECT_EQ(vdbc::gateGrid(g.gates(), gateCounts(100, 29, 29, 0.5)).level, vdbc::GateLevel::Pass);
    EXPECT_EQ(vdbc::gateGrid(g.gates(), gateCounts(100, 30, 30, 0.5)).level, vdbc::GateLevel::Failure);
    g.failPercent = 58;
    g.warnPercent = 0;
    EXPECT_EQ(vdbc::gateGrid(g.gates(), gateCounts(50, 29, 29, 0.5)).level, vdbc::GateLevel::Warning);
}

TEST(DiffGate, InvalidOptionsNameTheOptionAndTheRange)
{
    auto message = [](auto edit) {
        vdbc::DiffGateOptions g;
        edit(g);
        try {
            g.gates();
        } catch (const vdbc::UsageError& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    EXPECT_EQ(message([](auto& g) { g.fail = -1; }), "--fail -1 is invalid: it must be a number in [0, inf]");
    EXPECT_EQ(message([](auto& g) { g.warn = std::nan(""); }), "--warn nan is invalid: it must be a number in [0, inf]");
    EXPECT_EQ(message([](auto& g) { g.hardFail = -2; }), "--hardfail -2 is invalid: it must be a number in [0, inf]");
    EXPECT_EQ(message([](auto& g) { g.failPercent = 101; }),
              "--failpercent 101 is invalid: it must be a number in [0, 100]");
    EXPECT_EQ(message([](auto& g) { g.warnPercent = -0.5; }),
              "--warnpercent -0.5 is invalid: it must be a number in [0, 100]");
    EXPECT_EQ(message([](auto&) {}), "no error");
}

// ---- files ---------------------------------------------------------------------------------

void writeGrids(const std::string& path, const openvdb::GridPtrVec& grids, bool half = false)
{
    if (half) {
        for (const auto& g : grids) g->setSaveFloatAsHalf(true);
    }
    openvdb::io::File(path).write(grids);
}

vdbc::DiffJob job(const std::string& a, const std::string& b, const std::string& out)
{
    vdbc::DiffJob j;
    j.pathA = a;
    j.pathB = b;
    j.outDir = out;
    return j;
}

TEST(DiffJob, FileAgainstItselfPassesWithToleranceZero)
{
    TempDir dir;
    auto a = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(20.0f, openvdb::Vec3f(0), 0.5f);
    a->setName("surface");
    writeGrids(dir.file("a.vdb"), {a, boxGrid()});
    vdbc::DiffJob j = job(dir.file("a.vdb"), dir.file("a.vdb"), dir.file("out"));
    j.gate.fail = 0.0;
    j.gate.warn = 0.0;
    const vdbc::DiffReport rep = vdbc::runDiff(j);
    EXPECT_EQ(rep.exitCode, 0) << rep.table;
    ASSERT_EQ(rep.grids.size(), 2u);
    for (const GridDiffResult& r : rep.grids) {
        EXPECT_EQ(r.valueDiffers, 0u);
        EXPECT_EQ(r.onlyA + r.onlyB + r.inactiveDiffers, 0u);
        EXPECT_EQ(r.leavesIdentical, r.leavesA);
        EXPECT_EQ(r.histogram[0], r.d.count);
        EXPECT_TRUE(std::isinf(r.psnr));
    }
    const auto s = nlohmann::json::parse(std::ifstream(dir.file("out/summary.json")));
    EXPECT_EQ(s["schemaVersion"], 1);
    EXPECT_EQ(s["gate"]["exitCode"], 0);
    EXPECT_TRUE(s["grids"][0]["psnr"].is_null());
    EXPECT_TRUE(s["grids"][0]["psnrInfinite"].get<bool>());
    EXPECT_TRUE(s["grids"][1]["voxels"]["both"].is_number_unsigned());
}

TEST(DiffJob, VdbStructureIsCheckedBeforeOpenVdbReadsAGrid)
{
    // A bit of the last leaf's value mask flipped in its record (no compression, so the
    // records' lengths still add up): OpenVDB would read it without complaint, the structure
    // checks (io/vdb/VdbStructure.h) refuse it, naming the file; and a file cut short
    TempDir dir;
    auto g = boxGrid();
    g->setName("box");
    const std::string good = dir.file("good.vdb"), bad = dir.file("bad.vdb");
    {
        openvdb::io::File out(bad);
        out.setCompression(openvdb::io::COMPRESS_NONE);
        out.write({g});
    }
    openvdb::io::File(good).write({g});
    const size_t leaves = g->constTree().leafCount();
    vdbc::test::flipLastLeafRecordMaskBits(bad, 0x01); // voxel 0 of the last leaf
    for (const auto& [a, b] : {std::pair<std::string, std::string>{good, bad}, {bad, good}}) {
        try {
            vdbc::runDiff(job(a, b, dir.file("out")));
            ADD_FAILURE() << "no error for " << bad;
        } catch (const vdbc::InputError& e) {
            EXPECT_NE(std::string(e.what()).find("'" + bad + "'"), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find("leaf " + std::to_string(leaves - 1) +
                                                 "'s value mask in its buffer is not the one in the topology"),
                      std::string::npos) << e.what();
        }
    }
    std::filesystem::resize_file(bad, std::filesystem::file_size(good) / 2);
    EXPECT_THROW(vdbc::runDiff(job(good, bad, dir.file("out"))), vdbc::InputError);
}

TEST(DiffJob, HalfFloatCopyWithinHalfPrecision)
{
    TempDir dir;
    auto a = openvdb::FloatGrid::create(0.0f);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> mag(0.01f, 1000.0f);
    for (int k = 0; k < 20; ++k)
        for (int j = 0; j < 20; ++j)
            for (int i = 0; i < 20; ++i)
                a->tree().setValueOn(Coord(i, j, k), ((i + j + k) % 2 ? -1.0f : 1.0f) * mag(rng));
    a->setName("density");
    writeGrids(dir.file("a.vdb"), {a});
    writeGrids(dir.file("h.vdb"), {a->deepCopy()}, /*half=*/true);
    const double eps = std::ldexp(1.0, -11); // half: 11 significant bits, round to nearest

    vdbc::DiffJob j = job(dir.file("a.vdb"), dir.file("h.vdb"), dir.file("out"));
    j.writeVdbFile = false;
    j.writePlots = false;
    vdbc::DiffReport rep = vdbc::runDiff(j);
    ASSERT_EQ(rep.grids.size(), 1u);
    const GridDiffResult& r0 = rep.grids[0];
    EXPECT_GT(r0.valueDiffers, 7000u);               // nearly every value is rounded
    EXPECT_LE(r0.d.maxAbs, eps * 1000.0);            // |d| <= 2^-11 |a|
    EXPECT_GT(r0.d.maxAbs, 0.25 * eps * 512.0);      // and of that order near the top
    ASSERT_EQ(r0.metadata.size(), 1u);
    EXPECT_EQ(r0.metadata[0].key, "is_saved_as_half_float");
    EXPECT_EQ(rep.exitCode, 2);                      // default --fail 1e-6

    j.diff.relTol = eps;                             // every value within 2^-11 relative
    rep = vdbc::runDiff(j);
    EXPECT_EQ(rep.grids[0].valueDiffers, 0u);
    j.diff.relTol = eps / 4;                         // most are not within a quarter of it
    rep = vdbc::runDiff(j);
    EXPECT_GT(rep.grids[0].valueDiffers, 1000u);
}

TEST(DiffJob, GridMissingOnOneSideIsReportedAndFails)
{
    TempDir dir;
    auto a = boxGrid();
    auto t = boxGrid();
    t->setName("temperature");
    auto b = changedGrid(*a);
    auto v = openvdb::Vec3SGrid::create();
    v->setName("vel");
    v->tree().setValueOn(Coord(0), openvdb::Vec3s(1, 2, 3));
    writeGrids(dir.file("a.vdb"), {a, t});
    writeGrids(dir.file("b.vdb"), {b, v});
    vdbc::DiffJob j = job(dir.file("a.vdb"), dir.file("b.vdb"), dir.file("out"));
    j.gate.fail = 100.0; // density's differences pass: only the missing grids fail
    j.gate.warn = 100.0;
    const vdbc::DiffReport rep = vdbc::runDiff(j);
    ASSERT_EQ(rep.grids.size(), 3u);
    EXPECT_EQ(rep.grids[0].name, "density");
    EXPECT_TRUE(rep.grids[0].compared);
    EXPECT_EQ(rep.gates[0].level, vdbc::GateLevel::Pass);
    EXPECT_EQ(rep.grids[1].name, "temperature");
    EXPECT_TRUE(rep.grids[1].inA);
    EXPECT_FALSE(rep.grids[1].inB);
    EXPECT_EQ(rep.grids[1].activeA, 4095u);
    EXPECT_EQ(rep.grids[2].name, "vel");
    EXPECT_FALSE(rep.grids[2].inA);
    EXPECT_EQ(rep.exitCode, 2);

    // diff.vdb: density's difference first (what `render` picks), then its masks, A's transform
    openvdb::io::File f(dir.file("out/diff.vdb"));
    f.open();
    auto grids = f.getGrids();
    ASSERT_EQ(grids->size(), 4u);
    EXPECT_EQ((*grids)[0]->getName(), "density_diff");
    EXPECT_EQ((*grids)[0]->metaValue<std::string>("vdbc_grid"), "density");
    EXPECT_EQ((*grids)[0]->metaValue<std::string>("vdbc_side"), "B-A");
    EXPECT_EQ((*grids)[1]->getName(), "density_onlyA");
    EXPECT_TRUE((*grids)[1]->isType<openvdb::MaskGrid>());
    EXPECT_EQ((*grids)[1]->activeVoxelCount(), openvdb::Index64(kOff.size()));
    EXPECT_EQ((*grids)[0]->transform(), a->transform());
    const vdbc::Volume vol = vdbc::loadVolume(dir.file("out/diff.vdb"), vdbc::LoadOptions());
    EXPECT_EQ(vol.gridName, "density_diff");
    EXPECT_FLOAT_EQ(vol.maxValue, 3.25f);

    const vdbc::Rgb8Image plot = vdbc::readPng(dir.file("out/histogram_density.png"));
    EXPECT_GT(plot.width, 64);
    const auto s = nlohmann::json::parse(std::ifstream(dir.file("out/summary.json")));
    EXPECT_EQ(s["grids"][1]["gate"]["level"], "fail");
    EXPECT_EQ(s["grids"][0]["voxels"]["onlyB"], kNew.size());
    // no staging folder left behind
    for (const auto& e : std::filesystem::directory_iterator(dir.file("out"))) {
        EXPECT_EQ(e.path().filename().string().find(".vdbc_diff_stage"), std::string::npos);
    }
}

TEST(DiffJob, NamedGridsAndBadInput)
{
    TempDir dir;
    auto a = boxGrid();
    auto b = changedGrid(*a);
    b->setName("other");
    writeGrids(dir.file("a.vdb"), {a});
    writeGrids(dir.file("b.vdb"), {b});
    vdbc::DiffJob j = job(dir.file("a.vdb"), dir.file("b.vdb"), dir.file("out"));
    j.gridA = "density";
    j.gridB = "other";
    const vdbc::DiffReport rep = vdbc::runDiff(j);
    ASSERT_EQ(rep.grids.size(), 1u);
    EXPECT_EQ(rep.grids[0].nameB, "other");
    EXPECT_EQ(rep.grids[0].valueDiffers, kChanges.size());

    j.gridB = "nope";
    try {
        vdbc::runDiff(j);
        FAIL() << "no exception";
    } catch (const vdbc::InputError& e) {
        EXPECT_NE(std::string(e.what()).find("'other'"), std::string::npos) << e.what(); // lists grids
    }
    j.gridB = "other";
    j.pathB = dir.file("missing.vdb");
    EXPECT_THROW(vdbc::runDiff(j), vdbc::InputError);
    std::ofstream(dir.file("junk.vdb")) << "not a vdb";
    j.pathB = dir.file("junk.vdb");
    EXPECT_THROW(vdbc::runDiff(j), vdbc::InputError);
    // never over an input
    j = job(dir.file("a.vdb"), dir.file("out/summary.json"), dir.file("out"));
    EXPECT_THROW(vdbc::runDiff(j), vdbc::OutputError);
}

TEST(DiffCli, ExitCodesPerSideOptionsAndARenderOfTheDifference)
{
    using vdbc::test::runTool;
    TempDir dir;
    auto a = boxGrid();
    auto b = changedGrid(*a);
    writeGrids(dir.file("a.vdb"), {a});
    writeGrids(dir.file("b.vdb"), {b});
    const std::string A = dir.file("a.vdb"), B = dir.file("b.vdb");
    auto r = runTool("diff " + A + " " + A + " -o " + dir.file("same") + " --fail 0 --warn 0");
    EXPECT_EQ(r.exitCode, 0) << r.output;
    r = runTool("diff " + A + " " + B + " -o " + dir.file("fail"));
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_NE(r.output.find("result: fail"), std::string::npos) << r.output;
    // 9 voxels have |d| > 0.3, none > 10: a warning
    r = runTool("diff " + A + " " + B + " -o " + dir.file("warn") + " --fail 10 --warn 0.3");
    EXPECT_EQ(r.exitCode, 1) << r.output;
    r = runTool("diff " + A + " " + B + " -o " + dir.file("warn") + " --fail 10 --warn 0.3 --warnpercent 0.5");
    EXPECT_EQ(r.exitCode, 0) << r.output; // 9 of 4098 is 0.22 %
    // max |d| 3.25 (the change at (3,4,5)) over --hardfail 3, though no voxel is over --fail 10
    r = runTool("diff " + A + " " + B + " -o " + dir.file("hard") + " --fail 10 --warn 10 --hardfail 3");
    EXPECT_EQ(r.exitCode, 2) << r.output;
    {
        const auto h = nlohmann::json::parse(std::ifstream(dir.file("hard/summary.json")));
        EXPECT_EQ(h["grids"][0]["gate"]["reason"], "max |d| 3.25 > --hardfail 3");
        EXPECT_EQ(h["gate"]["hardFail"], 3.0);
    }
    // 4 of the 4098 union voxels have |d| > 1.2 (1.5, -2, 2.5, 3.25): 0.098 %, more than 0.09 %
    r = runTool("diff " + A + " " + B + " -o " + dir.file("pct") + " --fail 1.2 --warn 10 --failpercent 0.09");
    EXPECT_EQ(r.exitCode, 2) << r.output;
    r = runTool("diff " + A + " " + B + " -o " + dir.file("pct") + " --fail 1.2 --warn 10 --failpercent 0.1");
    EXPECT_EQ(r.exitCode, 0) << r.output;
    r = runTool("diff " + A + " " + B + " -o " + dir.file("bad") + " --failpercent 101");
    EXPECT_EQ(r.exitCode, 3) << r.output;
    EXPECT_NE(r.output.find("--failpercent 101 is invalid: it must be a number in [0, 100]"), std::string::npos)
        << r.output;
    r = runTool("diff " + A + " " + B + " -o " + dir.file("bad") + " --rel-tol -1");
    EXPECT_EQ(r.exitCode, 3) << r.output;
    EXPECT_NE(r.output.find("usage error"), std::string::npos) << r.output;

    // the difference grid renders (the loader takes the first scalar grid: density_diff)
    r = runTool("render " + dir.file("fail/diff.vdb") + " -o " + dir.file("render") + " --res 16x16 --no-exr --no-vdb --no-previews");
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto s = nlohmann::json::parse(std::ifstream(dir.file("render/summary.json")));
    EXPECT_EQ(s["sides"]["A"]["volume"]["grid"], "density_diff") << s.dump(1);

    // compare with B's own grid name
    auto other = b->deepCopy();
    other->setName("other");
    writeGrids(dir.file("o.vdb"), {other});
    r = runTool("compare " + A + " " + dir.file("o.vdb") + " --grid density --grid-b other -o " + dir.file("cmp") +
                " --res 16x16 --no-exr --no-vdb --no-previews");
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto c = nlohmann::json::parse(std::ifstream(dir.file("cmp/summary.json")));
    EXPECT_EQ(c["sides"]["B"]["volume"]["grid"], "other");
    EXPECT_EQ(c["sides"]["B"]["stepUnits"], "voxels");
}

} // namespace
