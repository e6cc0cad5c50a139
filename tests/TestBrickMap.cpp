// BrickMap (the voxel copy of the ray loops: padded 9^3 bricks or one dense array) and
// BrickAccessor against the plain OpenVDB tree accessor and OpenVDB's samplers: every value,
// every cell and every reconstruction bit for bit, where the copy holds the voxels and outside
// it (the fallback), for the three storage kinds and both layouts; the storage each kind of
// volume selects; the memory budget; the blocks that need a brick (counted by hand); and whole
// renders with and without the copy.
#include "support/Bits.h"
#include "support/HitGrids.h"
#include "support/Scenes.h"

#include <vdbc/scene/Algorithm.h>
#include <vdbc/access/BrickMap.h>
#include <vdbc/scene/Camera.h>
#include <vdbc/integrate/Reconstruction.h>
#include <vdbc/render/Render.h>
#include <vdbc/scene/TransferFunction.h>
#include <vdbc/io/VolumeLoader.h>

#include <gtest/gtest.h>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

using namespace vdbc;

namespace {

using openvdb::Coord;
using openvdb::CoordBBox;
using PlainAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, false>;
using CachedAccessor = LeafCacheAccessor<PlainAccessor>;
using Bricked = BrickAccessor<CachedAccessor>;
using Storage = BrickMap::Storage;

constexpr size_t kHuge = std::numeric_limits<size_t>::max();

using vdbc::test::bits;
using vdbc::test::fromBits;

const char* storageName(Storage s)
{
    switch (s) {
    case Storage::U8: return "U8";
    case Storage::U16: return "U16";
    case Storage::F32: return "F32";
    }
    return "?";
}

/// A value of OpenVDB's samplers: the same bits, or NaN on both sides (the payload of a NaN
/// that arithmetic made depends on the operand order of the sampler's own code).
::testing::AssertionResult sameSample(float got, float expected)
{
    if (bits(got) == bits(expected) || (std::isnan(got) && std::isnan(expected))) {
        return ::testing::AssertionSuccess();
    }
    return ::testing::AssertionFailure() << std::hexfloat << got << " (0x" << std::hex << bits(got)
                                         << ") != " << expected << " (0x" << bits(expected) << ")";
}

int mod(int x, int m) { return ((x % m) + m) % m; }

/// A hash of a voxel, for values that differ from voxel to voxel.
int hashOf(int i, int j, int k) { return mod(i * 7 + j * 13 + k * 29 + (i * j) % 11, 1 << 20); }

/// The box the structured grids are checked over: not aligned to blocks (blocks straddle every
/// face), negative coordinates, the dense leaves, sparse leaves inside and outside, both tiles
/// of each kind and the filled region.
const CoordBBox kBox(Coord(-21, -18, -23), Coord(33, 34, 12));

/// A grid made of every kind of node, all of its values from @a valueOf (leaf voxels), @a
/// background, @a tileA / @a tileB (tiles) and @a inactive (inactive voxels in leaves):
///  - dense leaves at [-13, 10]^3 (negative coordinates; every voxel active, valueOf);
///  - an inactive voxel of value @a inactive at (2, 2, 2) and at (-5, 7, -9);
///  - sparse leaves: one active voxel each (the rest of the leaf background, inactive) at
///    (29, -21, 3) and (5, 33, -11) (in the table), (36, 3, 3) (block 4, straddling the box's
///    x max 33), (-27, 14, -19) (block below the table: outside it);
///  - level-1 tiles (8^3, no leaf): tileA active at (16, 0, 0), next to the dense leaf block
///    at (8, 0, 0); tileB inactive at (24, 0, 0), next to tileA (two adjacent tiles of
///    different values); tileA at (16, 8, 0) and tileB at (16, 16, 0);
///  - fill of [0, 15] x [16, 31] x [-16, -1] with tileB (four level-1 tiles);
///  - everything else: background (inactive tiles inside the internal nodes, or the root's).
openvdb::FloatGrid::Ptr structuredGrid(float background, const std::function<float(int, int, int)>& valueOf,
                                       float tileA, float tileB, float inactive)
{
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(background);
    auto acc = grid->getAccessor();
    for (int i = -13; i <= 10; ++i)
        for (int j = -13; j <= 10; ++j)
            for (int k = -13; k <= 10; ++k) acc.setValue(Coord(i, j, k), valueOf(i, j, k));
    acc.setValueOff(Coord(2, 2, 2), inactive);
    acc.setValueOff(Coord(-5, 7, -9), inactive);
    for (const Coord& c : {Coord(29, -21, 3), Coord(5, 33, -11), Coord(36, 3, 3), Coord(-27, 14, -19)}) {
        acc.setValue(c, valueOf(c.x(), c.y(), c.z()));
    }
    auto& tree = grid->tree();
    tree.addTile(1, Coord(16, 0, 0), tileA, true);
    tree.addTile(1, Coord(24, 0, 0), tileB, false);
    tree.addTile(1, Coord(16, 8, 0), tileA, true);
    tree.addTile(1, Coord(16, 16, 0), tileB, true);
    tree.fill(CoordBBox(Coord(0, 16, -16), Coord(15, 31, -1)), tileB, true);
    return grid;
}

/// Non-integer smooth values.
float smooth(int i, int j, int k)
{
    return float(std::sin(0.37 * i + 0.11 * j * k) + 0.013 * k - 0.5);
}

/// The brick table's blocks of a box, by hand: block b holds voxels [8 b, 8 b + 7].
int blockOf(int v) { return int(std::floor(v / 8.0)); }
uint64_t tableBlocks(const CoordBBox& box)
{
    uint64_t n = 1;
    for (int a = 0; a < 3; ++a) n *= uint64_t(blockOf(box.max()[a]) - blockOf(box.min()[a]) + 1);
    return n;
}

/// Positions around @a box (widened by @a margin voxels): uniform, a quarter of the components
/// snapped to half integers or integers or their neighbours; then positions whose cell's lowest
/// corner lies on a block's upper border along one to three axes (x & 7 == 7: the cell spans two
/// to eight blocks), and on the table's faces.
std::vector<openvdb::Vec3d> positions(const CoordBBox& box, int margin, int n, unsigned seed)
{
    std::mt19937 rng(seed);
    std::vector<openvdb::Vec3d> ps;
    std::uniform_int_distribution<int> kind(0, 19);
    std::uniform_real_distribution<double> frac(0.0, 1.0);
    for (int i = 0; i < n; ++i) {
        openvdb::Vec3d p;
        for (int a = 0; a < 3; ++a) {
            std::uniform_real_distribution<double> u(box.min()[a] - margin, box.max()[a] + margin);
            double x = u(rng);
            switch (kind(rng)) {
            case 0: case 1: case 2: x = std::floor(x) + 0.5; break;
            case 3: case 4: x = std::floor(x); break;
            case 5: x = std::nextafter(std::floor(x) + 0.5, -INFINITY); break;
            case 6: x = std::nextafter(std::floor(x), -INFINITY); break;
            case 7: case 8: case 9: case 10: case 11:
                // A block's upper border: the cell from 8 m - 1 to 8 m
                x = 8.0 * std::floor(x / 8.0) - 1.0 + frac(rng);
                break;
            case 12:
                // The table's faces (block granularity) and the box's own faces
                x = (rng() & 1 ? 8.0 * (blockOf(box.max()[a]) + 1) - 1.0 : 8.0 * blockOf(box.min()[a]) - 1.0) +
                    frac(rng);
                break;
            case 13: x = (rng() & 1 ? box.max()[a] : box.min()[a]) + frac(rng) - 0.5; break;
            default: break;
            }
            p[a] = x;
        }
        ps.push_back(p);
    }
    return ps;
}

void checkSamples(const openvdb::FloatTree& tree, const CoordBBox& box, const BrickMap* map,
                  int margin, int samples, unsigned seed, const std::string& what);

struct CheckCounts
{
    long held = 0, fallback = 0, heldCells = 0, fallbackCells = 0;
};

const char* layoutName(const BrickMap* map)
{
    return !map ? "no map" : map->layout() == BrickMap::Layout::Dense ? "dense" : "bricks";
}

/// One voxel and its cell through a BrickAccessor over @a map against the plain tree accessor;
/// false (and a failure) on a difference.
bool checkVoxel(const Bricked& bricked, PlainAccessor& reference, const CoordBBox& box,
                const Coord& c, CheckCounts& counts, const std::string& what)
{
    const BrickMap* map = bricked.map();
    const std::string where = std::string(" [") + layoutName(map) + " " +
                              (map ? storageName(map->storage()) : "") + "]";
    float held = 0.0f;
    const bool isHeld = map && map->tryValue(c, held);
    (isHeld ? counts.held : counts.fallback) += 1;
    // The map holds every voxel and every cell of its box (it may hold more)
    if (map && box.isInside(c) && !isHeld) {
        ADD_FAILURE() << what << ": tryValue " << c << " false inside the box" << where;
        return false;
    }
    const float expected = reference.getValue(c);
    const float got = bricked.getValue(c);
    if (bits(got) != bits(expected) || (isHeld && bits(held) != bits(expected))) {
        ADD_FAILURE() << what << ": getValue " << c << " got 0x" << std::hex << bits(got) << " (tryValue 0x"
                      << bits(held) << ") expected 0x" << bits(expected) << std::dec << " (" << got
                      << " vs " << expected << ")" << (isHeld ? " from the map" : " from the fallback")
                      << where;
        return false;
    }
    float cell[2][2][2], ref[2][2][2], viaDetail[2][2][2], direct[2][2][2];
    const bool cellHeld = map && map->tryCell(c, direct);
    (cellHeld ? counts.heldCells : counts.fallbackCells) += 1;
    if (map && box.isInside(c) && !cellHeld) {
        ADD_FAILURE() << what << ": tryCell " << c << " false inside the box" << where;
        return false;
    }
    bricked.fetchCell(c, cell);
    detail::fetchCell(bricked, c, viaDetail); // the ray loops' entry point
    openvdb::tools::BoxSampler::getValues(ref, reference, c);
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j)
            for (int k = 0; k < 2; ++k) {
                if (bits(cell[i][j][k]) != bits(ref[i][j][k]) ||
                    bits(viaDetail[i][j][k]) != bits(ref[i][j][k]) ||
                    (cellHeld && bits(direct[i][j][k]) != bits(ref[i][j][k]))) {
                    ADD_FAILURE() << what << ": fetchCell " << c << " corner [" << i << "][" << j << "][" << k
                                  << "] got 0x" << std::hex << bits(cell[i][j][k]) << " (detail 0x"
                                  << bits(viaDetail[i][j][k]) << ", tryCell 0x" << bits(direct[i][j][k])
                                  << ") expected 0x" << bits(ref[i][j][k]) << std::dec
                                  << (cellHeld ? " from the map" : " from the fallback") << where;
                    return false;
                }
            }
    return true;
}

/// Every voxel and every cell of @a region, and @a randomVoxels random ones of @a box widened
/// by @a margin, read through a BrickAccessor over @a map (built over @a box; may be null) and
/// a LeafCacheAccessor, against the plain tree accessor; then the four reconstructions at
/// @a samples random positions against the same through the plain accessor and OpenVDB's
/// samplers. Everything bit for bit.
CheckCounts checkMap(const openvdb::FloatTree& tree, const CoordBBox& box, const BrickMap* map,
                     const CoordBBox& region, int randomVoxels, int margin, int samples, unsigned seed,
                     const std::string& what, const CoordBBox* randomBox = nullptr)
{
    PlainAccessor fallbackAcc(tree);
    const CachedAccessor cached(fallbackAcc);
    const Bricked bricked(map, cached);
    PlainAccessor reference(tree);
    CheckCounts counts;
    EXPECT_EQ(bricked.map(), map);
    for (auto it = region.begin(); it; ++it) {
        if (!checkVoxel(bricked, reference, box, *it, counts, what)) return counts;
    }
    std::mt19937 rng(seed + 1000);
    const CoordBBox& rb = randomBox ? *randomBox : box;
    std::uniform_int_distribution<int> ux(rb.min().x() - margin, rb.max().x() + margin),
        uy(rb.min().y() - margin, rb.max().y() + margin), uz(rb.min().z() - margin, rb.max().z() + margin);
    for (int n = 0; n < randomVoxels; ++n) {
        if (!checkVoxel(bricked, reference, box, Coord(ux(rng), uy(rng), uz(rng)), counts, what)) return counts;
    }
    checkSamples(tree, box, map, margin, samples, seed, what);
    return counts;
}

/// checkMap over all of @a box widened by @a margin.
CheckCounts checkMap(const openvdb::FloatTree& tree, const CoordBBox& box, const BrickMap* map,
                     int margin, int samples, unsigned seed, const std::string& what)
{
    return checkMap(tree, box, map, CoordBBox(box.min().offsetBy(-margin), box.max().offsetBy(margin)), 0,
                    margin, samples, seed, what);
}

/// The four reconstructions through a BrickAccessor at random positions around @a box, against
/// the same through the plain accessor and OpenVDB's samplers.
void checkSamples(const openvdb::FloatTree& tree, const CoordBBox& box, const BrickMap* map,
                  int margin, int samples, unsigned seed, const std::string& what)
{
    PlainAccessor fallbackAcc(tree);
    const CachedAccessor cached(fallbackAcc);
    const Bricked bricked(map, cached);
    PlainAccessor reference(tree);
    std::vector<openvdb::Vec3d> ps = positions(box, margin, samples, seed);
    // Far from the table and the data: the fallback reads the root's background
    for (int n = 0; n < 50; ++n) ps.emplace_back(9000.25 + n, -9000.5 - n, 9000.75 + 0.5 * n);
    for (const openvdb::Vec3d& p : ps) {
        const float tri = TrilinearRecon::sample(bricked, p);
        ASSERT_TRUE(sameSample(tri, TrilinearRecon::sample(reference, p))) << what << " trilinear " << p;
        ASSERT_TRUE(sameSample(tri, openvdb::tools::BoxSampler::sample(reference, p)))
            << what << " BoxSampler " << p;
        const float nearest = NearestRecon::sample(bricked, p);
        ASSERT_EQ(bits(nearest), bits(openvdb::tools::PointSampler::sample(reference, p)))
            << what << " nearest " << p;
        const float quad = QuadraticRecon::sample(bricked, p);
        ASSERT_TRUE(sameSample(quad, QuadraticRecon::sample(reference, p))) << what << " quadratic " << p;
        ASSERT_TRUE(sameSample(quad, openvdb::tools::QuadraticSampler::sample(reference, p)))
            << what << " QuadraticSampler " << p;
        ASSERT_TRUE(sameSample(CubicRecon::sample(bricked, p), CubicRecon::sample(reference, p)))
            << what << " cubic " << p;
    }
}

/// Bounds on the brick count of a map over @a box, from the tree by hand. Lower: the table's
/// blocks whose 9^3 voxels [o, o + 8]^3 are not all of one value (bits); upper: those among
/// whose eight blocks (the block and its upper neighbours) one has a leaf or whose one values
/// differ (bits).
void brickBounds(const openvdb::FloatTree& tree, const CoordBBox& box, size_t& lower, size_t& upper)
{
    PlainAccessor acc(tree);
    lower = upper = 0;
    for (int bx = blockOf(box.min().x()); bx <= blockOf(box.max().x()); ++bx)
        for (int by = blockOf(box.min().y()); by <= blockOf(box.max().y()); ++by)
            for (int bz = blockOf(box.min().z()); bz <= blockOf(box.max().z()); ++bz) {
                const Coord o(8 * bx, 8 * by, 8 * bz);
                const uint32_t first = bits(acc.getValue(o));
                bool differ = false;
                for (int i = 0; i <= 8 && !differ; ++i)
                    for (int j = 0; j <= 8 && !differ; ++j)
                        for (int k = 0; k <= 8 && !differ; ++k) {
                            differ = bits(acc.getValue(o.offsetBy(i, j, k))) != first;
                        }
                bool leafOrDiffer = false;
                for (int d = 0; d < 8; ++d) {
                    const Coord n = o.offsetBy(8 * (d & 1), 8 * ((d >> 1) & 1), 8 * (d >> 2));
                    leafOrDiffer = leafOrDiffer || acc.probeConstLeaf(n) != nullptr ||
                                   bits(acc.getValue(n)) != first;
                }
                lower += differ;
                upper += leafOrDiffer;
            }
}

using Choice = BrickMap::LayoutChoice;

size_t elemSize(Storage s) { return s == Storage::U8 ? 1 : s == Storage::U16 ? 2 : 4; }

/// The elements of the dense layout: the box and one layer above it per axis.
uint64_t denseElements(const CoordBBox& box)
{
    uint64_t n = 1;
    for (int a = 0; a < 3; ++a) n *= uint64_t(box.max()[a] - box.min()[a]) + 2;
    return n;
}

/// build() with no budget limit in the layout @a choice (Bricks or Dense); checks the layout,
/// the storage and the memory (the dense array; or the table, the bricks, their count within
/// brickBounds, and at most one one-value element per block).
std::unique_ptr<BrickMap> buildAs(const openvdb::FloatTree& tree, const CoordBBox& box, Choice choice,
                                  Storage expected, const std::string& what)
{
    auto map = BrickMap::build(tree, box, kHuge, choice);
    EXPECT_NE(map, nullptr) << what;
    if (!map) return map;
    EXPECT_EQ(storageName(map->storage()), std::string(storageName(expected))) << what;
    const size_t elem = elemSize(expected);
    if (choice == Choice::Dense) {
        EXPECT_EQ(map->layout(), BrickMap::Layout::Dense) << what;
        EXPECT_EQ(map->brickCount(), 0u) << what;
        EXPECT_EQ(map->bytes(), denseElements(box) * elem) << what;
    } else {
        EXPECT_EQ(map->layout(), BrickMap::Layout::Bricks) << what;
        size_t lower = 0, upper = 0;
        brickBounds(tree, box, lower, upper);
        EXPECT_GE(map->brickCount(), lower) << what;
        EXPECT_LE(map->brickCount(), upper) << what;
        EXPECT_GE(map->bytes(), tableBlocks(box) * 4 + map->brickCount() * 729 * elem) << what;
        EXPECT_LE(map->bytes(), tableBlocks(box) * (4 + elem) + map->brickCount() * 729 * elem) << what;
    }
    return map;
}

/// Both layouts over @a box (every voxel and cell of the box widened by 10, random positions
/// for the reconstructions), and the layout build() chooses by itself (Auto: the same memory as
/// the forced one of its layout, or none; random voxels).
void checkLayouts(const openvdb::FloatGrid::Ptr& grid, const CoordBBox& box, Storage expected,
                  const std::string& what, int samples = 3000, unsigned seed = 7, int margin = 10)
{
    const auto& tree = grid->tree();
    size_t bytes[2] = {0, 0};
    for (Choice choice : {Choice::Bricks, Choice::Dense}) {
        const std::string w = what + (choice == Choice::Dense ? " (dense)" : " (bricks)");
        const auto map = buildAs(tree, box, choice, expected, w);
        ASSERT_NE(map, nullptr) << w;
        // The bricks' memory as build() weighs it: the table and the bricks
        bytes[choice == Choice::Dense] = choice == Choice::Dense
                                             ? map->bytes()
                                             : tableBlocks(box) * 4 + map->brickCount() * 729 * elemSize(expected);
        const CheckCounts n = checkMap(tree, box, map.get(), margin, samples, seed, w);
        EXPECT_GT(n.held, 1000) << w;
        EXPECT_GT(n.fallback, 1000) << w;
    }
    const auto automatic = BrickMap::build(tree, box, kHuge);
    if (automatic) {
        const bool dense = automatic->layout() == BrickMap::Layout::Dense;
        EXPECT_EQ(automatic->storage(), expected) << what;
        if (dense) {
            EXPECT_EQ(automatic->bytes(), bytes[1]) << what;
        } else {
            EXPECT_GE(automatic->bytes(), bytes[0]) << what;
            EXPECT_LE(automatic->bytes(), bytes[0] + tableBlocks(box) * elemSize(expected)) << what;
        }
        // The rule of the file comment: dense within 1.25x of the bricks, else bricks
        EXPECT_EQ(dense, 4 * bytes[1] <= 5 * bytes[0]) << what << " bricks " << bytes[0] << " dense " << bytes[1];
        checkMap(tree, box, automatic.get(), CoordBBox(box.min(), box.min()), 5000, 10, samples / 4, seed + 3,
                 what + " (auto)");
    }
}

/// checkLayouts over kBox.
void checkLayouts(const openvdb::FloatGrid::Ptr& grid, Storage expected, const std::string& what,
                  int samples = 3000, unsigned seed = 7, int margin = 10)
{
    checkLayouts(grid, kBox, expected, what, samples, seed, margin);
}

/// Integer values 0..255 at the leaves (with an offset @a base), tiles and background too.
float u8Value(int i, int j, int k) { return float(mod(hashOf(i, j, k), 256)); }

} // namespace

TEST(BrickMap, StructuredGridHasEveryKindOfNode)
{
    // The structure the other tests rely on
    const auto grid = structuredGrid(0.0f, u8Value, 200.0f, 17.0f, 77.0f);
    PlainAccessor acc(grid->tree());
    EXPECT_NE(acc.probeConstLeaf(Coord(-13, -13, -13)), nullptr);
    EXPECT_NE(acc.probeConstLeaf(Coord(10, 10, 10)), nullptr);
    EXPECT_NE(acc.probeConstLeaf(Coord(29, -21, 3)), nullptr);
    EXPECT_NE(acc.probeConstLeaf(Coord(36, 3, 3)), nullptr);
    EXPECT_FALSE(acc.isValueOn(Coord(2, 2, 2)));
    EXPECT_EQ(acc.getValue(Coord(2, 2, 2)), 77.0f);
    for (const Coord& c : {Coord(16, 0, 0), Coord(24, 0, 0), Coord(16, 8, 0), Coord(16, 16, 0), Coord(0, 16, -16),
                           Coord(8, 24, -8)}) {
        EXPECT_EQ(acc.probeConstLeaf(c), nullptr) << c;
        EXPECT_EQ(acc.getValueDepth(c), 2) << c; // a level-1 tile
    }
    EXPECT_EQ(acc.getValue(Coord(20, 3, 3)), 200.0f);
    EXPECT_EQ(acc.getValue(Coord(27, 3, 3)), 17.0f);
    EXPECT_FALSE(acc.isValueOn(Coord(27, 3, 3)));
    EXPECT_EQ(acc.getValue(Coord(3, 20, -3)), 17.0f);
    // Sparse leaf: the rest of the leaf is background
    EXPECT_EQ(acc.getValue(Coord(30, -21, 3)), 0.0f);
    // The box straddles blocks on every face
    for (int a = 0; a < 3; ++a) {
        EXPECT_NE(kBox.min()[a] & 7, 0);
        EXPECT_NE(kBox.max()[a] & 7, 7);
    }
}

TEST(BrickMap, StorageU8ForIntegersSpanningAtMost255)
{
    // 0..255 everywhere (the tiles hit both ends): 8-bit offsets from 0
    checkLayouts(structuredGrid(0.0f, u8Value, 255.0f, 0.0f, 77.0f), Storage::U8, "0..255");
    // 1000..1255 with background 1000: offsets from 1000
    checkLayouts(structuredGrid(1000.0f, [](int i, int j, int k) { return 1000.0f + u8Value(i, j, k); },
                                   1255.0f, 1001.0f, 1100.0f),
                    Storage::U8, "1000..1255");
    // Negative: -128..127 (the offset 128 is +0.0, not -0.0)
    checkLayouts(structuredGrid(-3.0f, [](int i, int j, int k) { return u8Value(i, j, k) - 128.0f; },
                                   127.0f, -128.0f, 0.0f),
                    Storage::U8, "-128..127");
    // The magnitude limit: 2^24 - 255 .. 2^24 (every value and offset exact in float)
    checkLayouts(structuredGrid(16777216.0f,
                                   [](int i, int j, int k) { return 16777216.0f - u8Value(i, j, k); },
                                   16776961.0f, 16777216.0f, 16777000.0f),
                    Storage::U8, "2^24 - 255 .. 2^24");
    checkLayouts(structuredGrid(-16777216.0f,
                                   [](int i, int j, int k) { return -16777216.0f + u8Value(i, j, k); },
                                   -16776961.0f, -16777216.0f, -16777000.0f),
                    Storage::U8, "-2^24 .. -2^24 + 255");
}

TEST(BrickMap, StorageU16ForIntegersSpanningMoreThan255UpTo65535)
{
    // -100..199 (span 299), negative values, background 3
    checkLayouts(structuredGrid(3.0f, [](int i, int j, int k) { return float(mod(hashOf(i, j, k), 300) - 100); },
                                   -100.0f, 199.0f, 150.0f),
                    Storage::U16, "-100..199", 8000, 11);
    // Span exactly 256: no longer 8-bit
    checkLayouts(structuredGrid(0.0f, u8Value, 256.0f, 0.0f, 5.0f), Storage::U16, "0..256");
    // Span exactly 65535: -30000 .. 35535
    checkLayouts(structuredGrid(0.0f, [](int i, int j, int k) { return float(mod(hashOf(i, j, k), 65536) - 30000); },
                                   35535.0f, -30000.0f, 12345.0f),
                    Storage::U16, "-30000..35535");
}

TEST(BrickMap, StorageF32OtherwiseAndValuesStillTheTrees)
{
    // Span 65536
    checkLayouts(structuredGrid(0.0f, [](int i, int j, int k) { return float(mod(hashOf(i, j, k), 65536) - 30000); },
                                   35536.0f, -30000.0f, 12345.0f),
                    Storage::F32, "span 65536");
    // Span far above: integers up to 70000 * 37
    checkLayouts(structuredGrid(0.0f, [](int i, int j, int k) { return float(mod(hashOf(i, j, k), 70000) * 37); },
                                   5.0f, 6.0f, 7.0f),
                    Storage::F32, "span 2.6e6");
    // Non-integer values everywhere (smooth leaves, non-integer tiles and background)
    checkLayouts(structuredGrid(0.25f, smooth, 3.5f, -1.25f, 0.75f), Storage::F32, "smooth", 20000, 13);
    // Integers beyond 2^24 (not every offset exact): 2^24 + 2
    checkLayouts(structuredGrid(16777216.0f, [](int, int, int) { return 16777216.0f; }, 16777218.0f,
                                   16777216.0f, 16777216.0f),
                    Storage::F32, "2^24 + 2");
    checkLayouts(structuredGrid(0.0f, [](int, int, int) { return 0.0f; }, -16777218.0f, 0.0f, 0.0f),
                    Storage::F32, "-2^24 - 2");
}

TEST(BrickMap, OneNonIntegerAnywhereInTheTableForcesF32)
{
    // One value of an otherwise 8-bit grid, each in another kind of place
    struct Case
    {
        std::string what;
        std::function<void(openvdb::FloatGrid&)> change;
    };
    const std::vector<Case> cases = {
        {"active leaf voxel 0.5", [](openvdb::FloatGrid& g) { g.tree().setValue(Coord(-3, 4, 5), 0.5f); }},
        {"-0.0 voxel", [](openvdb::FloatGrid& g) { g.tree().setValue(Coord(-3, 4, 5), -0.0f); }},
        {"inactive voxel 2.5", [](openvdb::FloatGrid& g) { g.tree().setValueOff(Coord(7, -8, 1), 2.5f); }},
        {"inactive voxel of a sparse leaf 1e-30",
         [](openvdb::FloatGrid& g) { g.tree().setValueOff(Coord(5, 34, -12), 1e-30f); }},
        {"tile 100.5", [](openvdb::FloatGrid& g) { g.tree().addTile(1, Coord(24, 8, 0), 100.5f, true); }},
        {"inactive tile 0.125", [](openvdb::FloatGrid& g) { g.tree().addTile(1, Coord(24, 8, 0), 0.125f, false); }},
        {"tile -0.0", [](openvdb::FloatGrid& g) { g.tree().addTile(1, Coord(24, 8, 0), -0.0f, false); }},
        {"quiet NaN in a leaf",
         [](openvdb::FloatGrid& g) { g.tree().setValue(Coord(-3, 4, 5), fromBits(0x7fc01234u)); }},
        {"negative NaN in a leaf, inactive",
         [](openvdb::FloatGrid& g) { g.tree().setValueOff(Coord(-13, -13, -13), fromBits(0xffc00005u)); }},
        {"+inf in a leaf",
         [](openvdb::FloatGrid& g) { g.tree().setValue(Coord(8, 8, 8), std::numeric_limits<float>::infinity()); }},
        {"-inf in a leaf on a block border",
         [](openvdb::FloatGrid& g) { g.tree().setValue(Coord(7, -1, -9), -std::numeric_limits<float>::infinity()); }},
        {"NaN tile", [](openvdb::FloatGrid& g) { g.tree().addTile(1, Coord(24, 8, 0), fromBits(0x7fc00042u), true); }},
        {"denormal in a leaf",
         [](openvdb::FloatGrid& g) { g.tree().setValue(Coord(0, 0, 0), std::numeric_limits<float>::denorm_min()); }},
        // The first layer of the table's upper neighbour along x (block 5: x 40..47, box x max
        // 33 in block 4): the bricks of block 4 pad with it
        {"upper neighbour's first layer 0.5",
         [](openvdb::FloatGrid& g) { g.tree().setValue(Coord(40, 3, 3), 0.5f); }},
        {"upper neighbour tile along z 0.5",
         [](openvdb::FloatGrid& g) { g.tree().addTile(1, Coord(0, 0, 16), 0.5f, true); }},
        // A non-integer background (the blocks of the table without leaf or tile read it)
        {"background 0.25", [](openvdb::FloatGrid& g) {
             // Rebuild with another background: the inactive tiles of the background value
             // follow (tools::changeBackground's rule, done by hand: a new grid)
             auto fresh = structuredGrid(0.25f, u8Value, 200.0f, 17.0f, 77.0f);
             g.setTree(fresh->treePtr());
         }},
    };
    for (const Case& c : cases) {
        auto grid = structuredGrid(0.0f, u8Value, 200.0f, 17.0f, 77.0f);
        c.change(*grid);
        checkLayouts(grid, Storage::F32, c.what, 1500, 17, 2);
    }
    // The bits of the special values come back as they are
    auto grid = structuredGrid(0.0f, u8Value, 200.0f, 17.0f, 77.0f);
    grid->tree().setValue(Coord(-3, 4, 5), fromBits(0x7fc01234u));
    grid->tree().setValueOff(Coord(-3, 4, 6), fromBits(0xffc00005u));
    grid->tree().setValue(Coord(-3, 4, 7), -0.0f);
    grid->tree().setValue(Coord(7, 7, 7), fromBits(0x7f800000u));
    grid->tree().setValue(Coord(8, 7, 7), fromBits(0xff800000u));
    const auto map = BrickMap::build(grid->tree(), kBox, kHuge);
    ASSERT_NE(map, nullptr);
    EXPECT_EQ(map->storage(), Storage::F32);
    PlainAccessor acc(grid->tree());
    const CachedAccessor cached(acc);
    const Bricked bricked(map.get(), cached);
    EXPECT_EQ(bits(bricked.getValue(Coord(-3, 4, 5))), 0x7fc01234u);
    EXPECT_EQ(bits(bricked.getValue(Coord(-3, 4, 6))), 0xffc00005u);
    EXPECT_EQ(bits(bricked.getValue(Coord(-3, 4, 7))), 0x80000000u);
    float cell[2][2][2];
    bricked.fetchCell(Coord(-3, 4, 5), cell);
    EXPECT_EQ(bits(cell[0][0][0]), 0x7fc01234u);
    EXPECT_EQ(bits(cell[0][0][1]), 0xffc00005u);
    bricked.fetchCell(Coord(7, 7, 6), cell); // across the x border: +inf then -inf
    EXPECT_EQ(bits(cell[0][0][1]), 0x7f800000u);
    EXPECT_EQ(bits(cell[1][0][1]), 0xff800000u);
    checkMap(grid->tree(), kBox, map.get(), 10, 3000, 19, "special bits");
}

TEST(BrickMap, ValuesOutsideTheTableAndItsUpperNeighboursDoNotChangeTheStorage)
{
    // A non-integer in the block just below the table (x block -4: x -32..-25, box x min -21
    // in block -3), two blocks above it or far away is never read: still 8-bit
    {
        auto grid = structuredGrid(0.0f, u8Value, 200.0f, 17.0f, 77.0f);
        grid->tree().setValue(Coord(-25, 3, 3), 0.5f); // lower neighbour: never read
        grid->tree().setValue(Coord(-27, 14, -19), 1e6f + 0.5f);
        grid->tree().setValue(Coord(300, 300, 300), 0.5f);
        grid->tree().addTile(1, Coord(48, 0, 0), 0.75f, true); // two blocks above: never read
        checkLayouts(grid, Storage::U8, "non-integers outside the table and its upper neighbours");
    }
    {
        // The other corner of the extended table: the upper neighbour along all three axes
        // (block (5, 5, 2): x 40..47, y 40..47, z 16..23) holds the padding of block (4, 4, 1)
        auto grid = structuredGrid(0.0f, u8Value, 200.0f, 17.0f, 77.0f);
        grid->tree().setValue(Coord(40, 40, 16), 1000.0f);
        checkLayouts(grid, Storage::U16, "1000 in the upper corner neighbour");
    }
}

TEST(BrickMap, ValuesAreTheTreesOnDenseSparseAndTiledGrids)
{
    // Larger samples on the three main grids; the boxes of one voxel and of one block; a box
    // far into negative coordinates; the node levels above leaf tiles.
    checkLayouts(structuredGrid(0.0f, u8Value, 200.0f, 17.0f, 77.0f), Storage::U8, "u8 main", 30000, 23);
    checkLayouts(structuredGrid(-7.0f, [](int i, int j, int k) { return float(mod(hashOf(i, j, k), 3000) - 1500); },
                                   -1500.0f, 1499.0f, 1.0f),
                    Storage::U16, "u16 main", 30000, 29);

    const auto grid = structuredGrid(0.25f, smooth, 3.5f, -1.25f, 0.75f);
    for (const CoordBBox& box : {CoordBBox(Coord(7, 7, 7), Coord(7, 7, 7)),       // one voxel, at a block's upper corner
                                 CoordBBox(Coord(-8, -8, -8), Coord(-1, -1, -1)), // exactly one block
                                 CoordBBox(Coord(-9, 15, 23), Coord(-9, 17, 24)), // thin, straddling
                                 CoordBBox(Coord(-13, -13, -13), Coord(10, 10, 10))}) {
        for (Choice choice : {Choice::Bricks, Choice::Dense}) {
            std::ostringstream what;
            what << "smooth over " << box << (choice == Choice::Dense ? " dense" : " bricks");
            const auto map = buildAs(grid->tree(), box, choice, Storage::F32, what.str());
            ASSERT_NE(map, nullptr) << what.str();
            checkMap(grid->tree(), box, map.get(), 12, 3000, 31, what.str());
        }
    }

    // Far into negative coordinates, with a level-2 tile (128^3) and leaves next to it
    {
        openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(-2.0f);
        g->tree().addTile(2, Coord(-1024, -1024, -1024), 9.0f, true); // [-1024, -897]^3
        auto acc = g->getAccessor();
        for (int i = -900; i < -890; ++i)
            for (int j = -1030; j < -1020; ++j)
                for (int k = -905; k < -893; ++k) {
                    if (i > -897 || j < -1024 || k > -897) acc.setValue(Coord(i, j, k), float(mod(i * j + k, 17)));
                }
        PlainAccessor probe(g->tree());
        ASSERT_EQ(probe.getValueDepth(Coord(-1000, -1000, -1000)), 1); // the level-2 tile
        const CoordBBox box(Coord(-905, -1029, -903), Coord(-886, -1015, -890));
        checkLayouts(g, box, Storage::U8, "level-2 tile at -1024", 10000, 37);
    }
    // A root tile (4096^3, [-4096, -1]^3) meeting leaves and the background at the origin
    {
        openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(1.0f);
        g->tree().addTile(3, Coord(-4096), 40.0f, false);
        auto acc = g->getAccessor();
        for (int i = 0; i < 12; ++i)
            for (int j = -6; j < 5; ++j)
                for (int k = -9; k < 3; ++k) acc.setValue(Coord(i, j, k), float(mod(i * 5 + j * j + k, 60)));
        acc.setValue(Coord(-3, 4, -2), 7.0f); // y >= 0: outside the root tile
        PlainAccessor probe(g->tree());
        ASSERT_EQ(probe.getValueDepth(Coord(-5, -5, -5)), 0); // the root's tile
        ASSERT_EQ(probe.getValue(Coord(-5, -5, -5)), 40.0f);
        checkLayouts(g, CoordBBox(Coord(-19, -21, -17), Coord(13, 10, 9)), Storage::U8, "root tile", 10000, 39);
    }
}

TEST(BrickMap, NoMapReadsTheFallback)
{
    const auto grid = structuredGrid(0.25f, smooth, 3.5f, -1.25f, 0.75f);
    const CheckCounts n = checkMap(grid->tree(), kBox, nullptr, 4, 5000, 41, "null map");
    EXPECT_EQ(n.held, 0);
    EXPECT_EQ(n.heldCells, 0);
    EXPECT_GT(n.fallback, 100000);
    const auto u8 = structuredGrid(0.0f, u8Value, 200.0f, 17.0f, 77.0f);
    checkMap(u8->tree(), kBox, nullptr, 4, 2000, 43, "null map u8");
}

namespace {

/// The smallest budget for which build(@a choice) succeeds, by bisection (build is monotonic
/// in the budget); @a hi must succeed.
size_t smallestBudget(const openvdb::FloatTree& tree, const CoordBBox& box, size_t hi, Choice choice)
{
    size_t lo = 0; // build(0) declines
    while (hi - lo > 1) {
        const size_t mid = lo + (hi - lo) / 2;
        (BrickMap::build(tree, box, mid, choice) ? hi : lo) = mid;
    }
    return hi;
}

} // namespace

TEST(BrickMap, BudgetDeclinesBelowTheNeedAndEmptyBoxes)
{
    // Table by hand: x blocks -3..4, y -3..4, z -3..1; the dense array 56 x 54 x 37 (the box
    // and one layer above it)
    ASSERT_EQ(tableBlocks(kBox), 320u);
    ASSERT_EQ(denseElements(kBox), 56u * 54u * 37u);
    const size_t table = 320 * 4;
    struct Case
    {
        openvdb::FloatGrid::Ptr grid;
        Storage storage;
    };
    for (const Case& c : {Case{structuredGrid(0.0f, u8Value, 200.0f, 17.0f, 77.0f), Storage::U8},
                          Case{structuredGrid(0.0f, u8Value, 300.0f, 17.0f, 77.0f), Storage::U16},
                          Case{structuredGrid(0.0f, smooth, 3.5f, 17.0f, 77.0f), Storage::F32}}) {
        const auto& tree = c.grid->tree();
        const std::string what = storageName(c.storage);
        const size_t elem = elemSize(c.storage);
        for (Choice choice : {Choice::Auto, Choice::Bricks, Choice::Dense}) {
            EXPECT_EQ(BrickMap::build(tree, kBox, 0, choice), nullptr) << what;
            EXPECT_EQ(BrickMap::build(tree, kBox, 1, choice), nullptr) << what;
        }

        // Bricks: the table and 729 values a brick (and one value per distinct one-value block)
        const auto bricked = buildAs(tree, kBox, Choice::Bricks, c.storage, what + " bricks");
        ASSERT_NE(bricked, nullptr);
        const size_t bricks = bricked->brickCount();
        EXPECT_GT(bricks, 0u);
        const size_t need = table + bricks * 729 * elem; // without the one-value slots
        EXPECT_EQ(BrickMap::build(tree, kBox, table, Choice::Bricks), nullptr) << what; // the table alone
        EXPECT_EQ(BrickMap::build(tree, kBox, need - 729 * elem, Choice::Bricks), nullptr) << what;
        EXPECT_EQ(BrickMap::build(tree, kBox, need - 1, Choice::Bricks), nullptr) << what;
        EXPECT_NE(BrickMap::build(tree, kBox, bricked->bytes(), Choice::Bricks), nullptr) << what;
        // The smallest budget that succeeds: the map it gives takes no more than it
        const size_t tightBricks = smallestBudget(tree, kBox, bricked->bytes(), Choice::Bricks);
        EXPECT_GE(tightBricks, need) << what;
        const auto tight = BrickMap::build(tree, kBox, tightBricks, Choice::Bricks);
        ASSERT_NE(tight, nullptr);
        EXPECT_EQ(tight->brickCount(), bricks);
        EXPECT_LE(tight->bytes(), tightBricks)
            << what << ": build(" << tightBricks << ", Bricks) succeeded with bytes() " << tight->bytes()
            << " (table " << table << " + bricks " << bricks * 729 * elem << " + one-value slots "
            << tight->bytes() - need << ")";
        checkMap(tree, kBox, tight.get(), 2, 500, 47, what + " tight budget, bricks");

        // Dense: every voxel of the box and the layer above it
        const size_t dense = 56 * 54 * 37 * elem;
        EXPECT_EQ(BrickMap::build(tree, kBox, dense - 1, Choice::Dense), nullptr) << what;
        const auto exact = BrickMap::build(tree, kBox, dense, Choice::Dense);
        ASSERT_NE(exact, nullptr) << what;
        EXPECT_EQ(exact->layout(), BrickMap::Layout::Dense);
        EXPECT_EQ(exact->bytes(), dense);
        EXPECT_EQ(smallestBudget(tree, kBox, dense, Choice::Dense), dense) << what;
        checkMap(tree, kBox, exact.get(), 2, 500, 49, what + " exact budget, dense");

        // Auto: whatever it builds fits the budget
        std::vector<size_t> budgets = {need - 1, need, need + 1, tightBricks, dense - 1, dense, dense + 1,
                                       bricked->bytes(), bricked->bytes() - 1, kHuge};
        for (double b = 1000.0; b < 4e6; b *= 1.15) budgets.push_back(size_t(b));
        int built = 0;
        for (size_t budget : budgets) {
            const auto m = BrickMap::build(tree, kBox, budget);
            if (!m) continue;
            ++built;
            EXPECT_LE(m->bytes(), budget) << what << " auto, " << layoutName(m.get());
        }
        EXPECT_GT(built, 0) << what;
    }

    // Auto choosing the bricks (8-bit values in a box mostly empty), at the smallest budget
    // it accepts
    const auto grid = structuredGrid(0.0f, u8Value, 200.0f, 17.0f, 77.0f);
    {
        const CoordBBox sparse(Coord(-16, -15, -18), Coord(202, 31, 6));
        const auto automatic = BrickMap::build(grid->tree(), sparse, kHuge);
        ASSERT_NE(automatic, nullptr);
        ASSERT_EQ(automatic->layout(), BrickMap::Layout::Bricks);
        const size_t least = smallestBudget(grid->tree(), sparse, automatic->bytes(), Choice::Auto);
        const auto tight = BrickMap::build(grid->tree(), sparse, least);
        ASSERT_NE(tight, nullptr);
        EXPECT_LE(tight->bytes(), least) << "build(" << least << ", Auto) succeeded with bytes() " << tight->bytes()
                                         << " (" << layoutName(tight.get()) << ")";
    }

    // Empty boxes
    const auto& tree = grid->tree();
    for (Choice choice : {Choice::Auto, Choice::Bricks, Choice::Dense}) {
        EXPECT_EQ(BrickMap::build(tree, CoordBBox(), kHuge, choice), nullptr);
        EXPECT_EQ(BrickMap::build(tree, CoordBBox(Coord(0, 0, 0), Coord(5, -1, 5)), kHuge, choice), nullptr);
        EXPECT_EQ(BrickMap::build(tree, CoordBBox(Coord(3, 3, 3), Coord(2, 2, 2)), kHuge, choice), nullptr);
        // A box whose table alone would not fit in any memory declines at once
        EXPECT_EQ(BrickMap::build(tree, CoordBBox(Coord(-(1 << 20)), Coord(1 << 20)), kHuge, choice), nullptr);
        EXPECT_EQ(BrickMap::build(tree, CoordBBox(Coord(-(1 << 20)), Coord(1 << 20)), size_t(1) << 20, choice),
                  nullptr);
    }
}

TEST(BrickMap, AutoBuildsTheBricksThatFitTheBudget)
{
    // The table [0, 7] x [0, 7] x [-800, 7] (blocks (0, 0, -100..0)), all background but for
    // 7 leaves outside it, the upper neighbours of block (0, 0, 0) (+x, +y, +z and their
    // combinations): the bricks are block (0, 0, 0) (padded by all 7) and (0, 0, -1) (whose
    // upper neighbours (1, 0, 0), (0, 1, 0), (1, 1, 0) are leaves); every other block is
    // background. The bricks take 101 * 4 + 2 * 729 = 1862 bytes (+ one one-value slot), less
    // than the 7 leaves' 7 * 2048; the dense array 9 * 9 * 809. A budget of 2000 fits the
    // bricks, not the dense array: build() must give the bricks (the docs: null only when the
    // copy would take more than the budget)
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    for (int d = 1; d < 8; ++d) {
        grid->tree().setValue(Coord(8 * (d & 1), 8 * ((d >> 1) & 1), 8 * (d >> 2)), float(d));
    }
    ASSERT_EQ(grid->tree().leafCount(), 7u);
    const CoordBBox box(Coord(0, 0, -800), Coord(7, 7, 7));
    ASSERT_EQ(tableBlocks(box), 101u);
    const auto forced = buildAs(grid->tree(), box, Choice::Bricks, Storage::U8, "corner leaves");
    ASSERT_NE(forced, nullptr);
    EXPECT_EQ(forced->brickCount(), 2u);
    EXPECT_EQ(forced->bytes(), 101u * 4u + 2u * 729u + 1u);
    EXPECT_NE(BrickMap::build(grid->tree(), box, 2000, Choice::Bricks), nullptr);
    const auto huge = BrickMap::build(grid->tree(), box, kHuge);
    ASSERT_NE(huge, nullptr);
    EXPECT_EQ(huge->layout(), BrickMap::Layout::Bricks);
    const auto limited = BrickMap::build(grid->tree(), box, 2000);
    EXPECT_NE(limited, nullptr) << "Auto declined a budget of 2000 bytes that its bricks (" << forced->bytes()
                                << " bytes) fit";
    checkMap(grid->tree(), box, forced.get(), CoordBBox(Coord(-9, -9, -20), Coord(17, 17, 17)), 5000, 9, 2000, 79,
             "corner leaves");
}

TEST(BrickMap, OneValueBlocksNeedNoBrick)
{
    // All background except one leaf at block (3, -2, 5) (origin (24, -16, 40)), a few
    // voxels set: the bricks are the blocks whose 9^3 voxels [o, o + 8]^3 meet the leaf, the
    // leaf's own block and its 7 lower neighbours (-x, -y, -z and their combinations)
    for (float background : {0.0f, 3.0f, 0.25f}) {
        openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(background);
        auto acc = grid->getAccessor();
        acc.setValue(Coord(24, -16, 40), 1.0f); // the leaf's lowest corner: in the lower bricks' padding
        acc.setValue(Coord(29, -10, 47), 2.0f);
        ASSERT_EQ(grid->tree().leafCount(), 1u);
        const auto& tree = grid->tree();
        struct Case
        {
            CoordBBox box;
            size_t bricks;
            const char* why;
        };
        const std::vector<Case> cases = {
            // Blocks 0..6 x -5..1 x 2..8: the leaf's block and its lower neighbours inside
            {CoordBBox(Coord(4, -36, 20), Coord(50, 10, 70)), 8, "leaf inside"},
            // The table ends at the leaf's block along x (x blocks 2..3): still all 8
            {CoordBBox(Coord(16, -36, 20), Coord(24, 10, 70)), 8, "table ends at the leaf's block"},
            // The leaf's block is the table's upper neighbour along x (x blocks 1..2): the 4
            // blocks (2, -3..-2, 4..5)
            {CoordBBox(Coord(8, -36, 20), Coord(23, 10, 70)), 4, "leaf beyond x max"},
            // ... along x and y: (2, -3, 4..5)
            {CoordBBox(Coord(8, -36, 20), Coord(23, -17, 70)), 2, "leaf beyond x and y max"},
            // ... along all three: (2, -3, 4) only
            {CoordBBox(Coord(8, -36, 20), Coord(23, -17, 39)), 1, "leaf beyond the upper corner"},
            // The leaf's block below the table (x blocks 4..6): nothing reads it
            {CoordBBox(Coord(32, -36, 20), Coord(50, 10, 70)), 0, "leaf below x min"},
            // The lower neighbours only (x blocks 0..2, the leaf's block beyond x max... and
            // the table starts at the leaf's block along y: y blocks -2..1): (2, -2, 4..5)
            {CoordBBox(Coord(0, -16, 20), Coord(20, 10, 70)), 2, "beyond x max, from the leaf's y"},
            // Far away: no bricks at all
            {CoordBBox(Coord(-100, -100, -100), Coord(-50, -60, -70)), 0, "far"},
        };
        for (const Case& c : cases) {
            const auto map = BrickMap::build(tree, c.box, kHuge, Choice::Bricks);
            ASSERT_NE(map, nullptr) << c.why;
            ASSERT_EQ(map->layout(), BrickMap::Layout::Bricks) << c.why;
            EXPECT_EQ(map->brickCount(), c.bricks) << c.why << " background " << background;
            // One-value blocks take one element each at most, the table 4 bytes per block
            const size_t elem = elemSize(map->storage());
            EXPECT_GE(map->bytes(), tableBlocks(c.box) * 4 + c.bricks * 729 * elem) << c.why;
            EXPECT_LE(map->bytes(), tableBlocks(c.box) * (4 + elem) + c.bricks * 729 * elem) << c.why;
            EXPECT_EQ(map->storage(), background == 0.25f ? Storage::F32 : Storage::U8) << c.why;
            checkMap(tree, c.box, map.get(), 9, 2000, 53, c.why);
        }
    }

    // The boxes below reach far along one axis into one value (their bricks are the same);
    // every voxel is checked near the tiles, random ones elsewhere
    auto bricksOver = [](const openvdb::FloatTree& tree, const CoordBBox& box, const char* why) {
        auto map = BrickMap::build(tree, box, kHuge, Choice::Bricks);
        EXPECT_NE(map, nullptr) << why;
        if (map) {
            EXPECT_EQ(map->layout(), BrickMap::Layout::Bricks) << why;
        }
        return map;
    };
    // Tiles only: [0, 31]^3 filled with 2 (64 level-1 tiles), background 0. Over blocks
    // -1..3 along x and y, -1..28 along z, a block needs a brick unless its 8 blocks (itself
    // and its upper neighbours) are all in the fill (blocks 0..2 per axis: 27) or all outside
    // (z >= 4; below, every block from -1 to 3 has a neighbour in 0..3 per axis):
    // 5 * 5 * 5 - 27 = 98
    {
        openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
        grid->tree().fill(CoordBBox(Coord(0), Coord(31)), 2.0f, true);
        ASSERT_EQ(grid->tree().leafCount(), 0u);
        const CoordBBox near(Coord(-17), Coord(40));
        const CoordBBox allBox(Coord(-8), Coord(31, 31, 231));
        const auto all = bricksOver(grid->tree(), allBox, "filled tiles");
        ASSERT_NE(all, nullptr);
        EXPECT_EQ(all->brickCount(), 98u);
        EXPECT_EQ(all->storage(), Storage::U8);
        checkMap(grid->tree(), allBox, all.get(), near, 20000, 9, 2000, 59, "filled tiles");
        // From the fill's corner, blocks 0..3 x 0..3 x 0..28: 64 - 27 = 37
        const CoordBBox insideBox(Coord(0), Coord(31, 31, 231));
        const auto inside = bricksOver(grid->tree(), insideBox, "filled tiles from 0");
        ASSERT_NE(inside, nullptr);
        EXPECT_EQ(inside->brickCount(), 37u);
        checkMap(grid->tree(), insideBox, inside.get(), near, 20000, 9, 2000, 60, "filled tiles from 0");
        // The interior blocks [8, 23]^3: 8 blocks, all neighbours in the fill: none
        const CoordBBox interiorBox(Coord(8), Coord(23));
        const auto interior = bricksOver(grid->tree(), interiorBox, "interior tiles");
        ASSERT_NE(interior, nullptr);
        EXPECT_EQ(interior->brickCount(), 0u);
        checkMap(grid->tree(), interiorBox, interior.get(), 9, 2000, 61, "interior tiles");
    }
    // Two adjacent tiles of different values at x blocks 2 and 3, background 0. Over x
    // 16..31, y 0..207, z 0..7 the block (2, 0, 0) pads with tile 5 and (3, 0, 0) with the
    // background, every other block reads the background only: 2 bricks; over x 16..23 only:
    // 1 (block (2, 0, 0))
    {
        openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
        grid->tree().addTile(1, Coord(16, 0, 0), 3.0f, true);
        grid->tree().addTile(1, Coord(24, 0, 0), 5.0f, false);
        const CoordBBox near(Coord(7, -9, -9), Coord(40, 16, 16));
        const CoordBBox twoBox(Coord(16, 0, 0), Coord(31, 207, 7));
        const auto two = bricksOver(grid->tree(), twoBox, "two tiles");
        ASSERT_NE(two, nullptr);
        EXPECT_EQ(two->brickCount(), 2u);
        checkMap(grid->tree(), twoBox, two.get(), near, 20000, 9, 2000, 67, "two tiles");
        const CoordBBox oneBox(Coord(16, 1, 1), Coord(23, 6, 206));
        const auto one = bricksOver(grid->tree(), oneBox, "one tile");
        ASSERT_NE(one, nullptr);
        EXPECT_EQ(one->brickCount(), 1u);
        checkMap(grid->tree(), oneBox, one.get(), near, 20000, 9, 2000, 71, "one tile");
        // Tiles of the same bits do not differ
        openvdb::FloatGrid::Ptr same = openvdb::FloatGrid::create(3.0f);
        same->tree().addTile(1, Coord(16, 0, 0), 3.0f, true);
        same->tree().addTile(1, Coord(24, 0, 0), 3.0f, false);
        const auto none = bricksOver(same->tree(), CoordBBox(Coord(0), Coord(40)), "same tiles");
        ASSERT_NE(none, nullptr);
        EXPECT_EQ(none->brickCount(), 0u);
        checkMap(same->tree(), CoordBBox(Coord(0), Coord(40)), none.get(), 4, 1000, 72, "same tiles");
        // -0.0 and +0.0 do (and -0.0 is not an integer): blocks (1, 0, 0) and (2, 0, 0) meet
        // the -0.0 tile
        openvdb::FloatGrid::Ptr zeros = openvdb::FloatGrid::create(0.0f);
        zeros->tree().addTile(1, Coord(16, 0, 0), -0.0f, true);
        const CoordBBox zbox(Coord(8, 0, 0), Coord(23, 7, 207));
        const auto z = bricksOver(zeros->tree(), zbox, "-0.0 tile");
        ASSERT_NE(z, nullptr);
        EXPECT_EQ(z->brickCount(), 2u);
        EXPECT_EQ(z->storage(), Storage::F32);
        checkMap(zeros->tree(), zbox, z.get(), near, 20000, 9, 2000, 73, "-0.0 tile");
    }
}

// ---- End to end: renders with and without bricks ------------------------------------------

namespace {

/// The same result from the copy (@a a) as from the tree (@a b).
void expectIdenticalResults(const SideResult& a, const SideResult& b, const std::string& what)
{
    vdbc::test::expectIdenticalResults(a, b, what, "bricks", "tree");
}

const std::vector<std::string> kSpecs = {
    "regular",         "regular:recon=nearest", "regular:recon=quadratic", "regular:recon=cubic,value=color",
    "regular:value=color", "cellface",          "texture",                 "shearwarp",
    "projection",      "splat"};

/// Render @a vol with every spec, with the voxel copy of the default budget, with the other
/// layout where a budget can force it (a dense copy declined by a budget one byte short of it
/// leaves the bricks, when they fit), and without a copy (budget 0): every channel, the hit
/// mask and the hit grids the same bits. The integrator's map (isBBox widened by [-1, +2])
/// must be built with the default budget, with @a storage.
void checkRenders(const Volume& vol, Storage storage, const Vec3d& viewDir, const std::string& name,
                  const std::vector<std::string>& specs = kSpecs)
{
    const CoordBBox box(vol.isBBox.min().offsetBy(-1), vol.isBBox.max().offsetBy(2));
    RenderSettings s;
    s.rangeLo = vol.minValue;
    s.rangeHi = vol.maxValue;
    s.integrator.thresholds = {0.05, 0.5, 0.9};
    s.integrator.stopOpacity = 0.95;
    s.integrator.opacityUnit = vol.grid->voxelSize()[0];
    const auto map = BrickMap::build(vol.grid->tree(), box, s.brickBudget);
    ASSERT_NE(map, nullptr) << name << ": the default budget builds a copy";
    EXPECT_EQ(storageName(map->storage()), std::string(storageName(storage))) << name;
    std::vector<size_t> budgets = {s.brickBudget};
    if (map->layout() == BrickMap::Layout::Dense) {
        const auto other = BrickMap::build(vol.grid->tree(), box, map->bytes() - 1);
        if (other) {
            EXPECT_EQ(other->layout(), BrickMap::Layout::Bricks) << name;
            budgets.push_back(map->bytes() - 1);
        }
    }
    std::printf("[ bricks   ] %s: %s %s, %zu bricks, %zu bytes; %s\n", name.c_str(), layoutName(map.get()),
                storageName(map->storage()), map->brickCount(), map->bytes(),
                budgets.size() > 1 ? "bricks forced by a smaller budget too" : "one layout");
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    Vec3d lo(1e300), hi(-1e300);
    expandWorldBounds(vol, lo, hi);
    for (Projection proj : {Projection::Orthographic, Projection::Perspective}) {
        CameraSpec cs;
        cs.width = 40;
        cs.height = 36;
        cs.viewDir = viewDir;
        cs.projection = proj;
        const Camera cam = makeCamera(cs, lo, hi);
        for (const std::string& spec : specs) {
            const std::string what = name + " " + spec + (proj == Projection::Perspective ? " persp" : " ortho");
            RenderSettings off = s;
            off.brickBudget = 0;
            if (proj == Projection::Perspective) off.integrator.direction = Direction::BackToFront;
            const auto offSide = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, off);
            EXPECT_EQ(offSide->bricks(), nullptr) << what;
            EXPECT_EQ(offSide->acceleration().bricks, "") << what;
            const SideResult b = renderSides({offSide.get()}, {"A"}, cam, off, nullptr)[0];
            for (size_t budget : budgets) {
                RenderSettings on = off;
                on.brickBudget = budget;
                const auto onSide = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, on);
                ASSERT_NE(onSide->bricks(), nullptr) << what << " budget " << budget;
                EXPECT_EQ(onSide->acceleration().brickLayout, layoutName(onSide->bricks().get())) << what;
                const SideResult a = renderSides({onSide.get()}, {"A"}, cam, on, nullptr)[0];
                expectIdenticalResults(a, b, what + " budget " + std::to_string(budget) + " (" +
                                                 layoutName(onSide->bricks().get()) + ")");
            }
        }
        // Two sides on the same volume share one copy; the result is the same as apart
        if (specs.size() >= 2) {
            const std::string what = name + " shared " + specs[0] + " + " + specs[1];
            const auto first = makeSideIntegrator(vol, parseAlgorithmSpec(specs[0]), cam, tf, s);
            const auto second = makeSideIntegrator(vol, parseAlgorithmSpec(specs[1]), cam, tf, s, first.get());
            ASSERT_NE(first->bricks(), nullptr) << what;
            EXPECT_EQ(first->bricks().get(), second->bricks().get()) << what;
            RenderSettings off = s;
            off.brickBudget = 0;
            const auto firstOff = makeSideIntegrator(vol, parseAlgorithmSpec(specs[0]), cam, tf, off);
            const auto secondOff = makeSideIntegrator(vol, parseAlgorithmSpec(specs[1]), cam, tf, off, firstOff.get());
            EXPECT_EQ(secondOff->bricks(), nullptr) << what;
            const auto on = renderSides({first.get(), second.get()}, {"A", "B"}, cam, s, nullptr);
            const auto offR = renderSides({firstOff.get(), secondOff.get()}, {"A", "B"}, cam, off, nullptr);
            expectIdenticalResults(on[0], offR[0], what + " (A)");
            expectIdenticalResults(on[1], offR[1], what + " (B)");
        }
    }
}

Volume shipped(const std::string& path)
{
    return loadVolume(std::string(VDBC_SOURCE_DIR) + "/" + path, LoadOptions{});
}

/// A Volume of a grid made here, its domain @a box (index = world).
Volume memoryVolume(const openvdb::FloatGrid::Ptr& grid, const CoordBBox& box)
{
    Volume v;
    v.grid = grid;
    v.isBBox = box;
    v.path = "memory";
    v.format = "vdb";
    v.sourceType = "float";
    PlainAccessor acc(grid->tree());
    v.minValue = std::numeric_limits<float>::infinity();
    v.maxValue = -std::numeric_limits<float>::infinity();
    for (auto it = box.begin(); it; ++it) {
        const float x = acc.getValue(*it);
        v.minValue = std::min(v.minValue, x);
        v.maxValue = std::max(v.maxValue, x);
    }
    return v;
}

} // namespace

TEST(BrickMapRender, ShippedVolumesReadTheTreesValuesInBothLayouts)
{
    // The integrator's box (isBBox widened by [-1, +2]) in both layouts and the one build()
    // chooses: every voxel and cell of the box (widened by 3) for the small volumes, random
    // ones for the smoke
    struct Case
    {
        std::string path;
        Storage storage;
        int randomOnly; ///< 0: every voxel of the box; else this many random voxels
    };
    for (const Case& c : {Case{"volumes/hipip_ironProt_64x64x64_uint8.nhdr", Storage::U8, 0},
                          Case{"volumes/headsq_quarter_64x64x93_uint16le.nhdr", Storage::U16, 0},
                          Case{"volumes/HeadMRVolume_48x62x42_uint8.mhd", Storage::U8, 0},
                          Case{"volumes/cortex_smoke_fog.vdb", Storage::F32, 300000}}) {
        const Volume vol = shipped(c.path);
        const CoordBBox box(vol.isBBox.min().offsetBy(-1), vol.isBBox.max().offsetBy(2));
        const CoordBBox region(box.min().offsetBy(-3), box.max().offsetBy(3));
        for (Choice choice : {Choice::Bricks, Choice::Dense, Choice::Auto}) {
            const auto map = choice == Choice::Auto ? BrickMap::build(vol.grid->tree(), box, size_t(2048) << 20)
                                                    : buildAs(vol.grid->tree(), box, choice, c.storage, c.path);
            if (choice == Choice::Auto) {
                std::printf("[ bricks   ] %s: build() chooses %s\n", c.path.c_str(), layoutName(map.get()));
            }
            if (!map) continue;
            EXPECT_EQ(storageName(map->storage()), std::string(storageName(c.storage))) << c.path;
            const std::string what = c.path + " " + layoutName(map.get());
            if (c.randomOnly) {
                checkMap(vol.grid->tree(), box, map.get(), CoordBBox(box.min(), box.min().offsetBy(20)), c.randomOnly,
                         3, 20000, 83, what);
            } else {
                checkMap(vol.grid->tree(), box, map.get(), region, 0, 3, 20000, 89, what);
            }
        }
    }
}

TEST(BrickMapRender, HipipU8IsBitIdentical)
{
    checkRenders(shipped("volumes/hipip_ironProt_64x64x64_uint8.nhdr"), Storage::U8, Vec3d(1.0, 0.6, -0.8),
                 "hipip");
}

TEST(BrickMapRender, AnisotropicCtHeadU16IsBitIdentical)
{
    checkRenders(shipped("volumes/headsq_quarter_64x64x93_uint16le.nhdr"), Storage::U16, Vec3d(0.2, 1.0, -0.3),
                 "headsq", {"regular", "regular:recon=quadratic", "cellface", "shearwarp", "splat"});
}

TEST(BrickMapRender, SmokeF32IsBitIdentical)
{
    checkRenders(shipped("volumes/cortex_smoke_fog.vdb"), Storage::F32, Vec3d(0.3, -0.4, -1.0), "smoke",
                 {"regular", "regular:recon=nearest", "regular:recon=quadratic", "regular:value=color",
                  "cellface", "texture", "shearwarp", "splat"});
}

TEST(BrickMapRender, FloatGridWithTilesAndBackgroundIsBitIdentical)
{
    // Smooth leaves at negative coordinates, tiles of differing values, a non-zero background
    // (no skipping), a domain that straddles blocks
    const auto grid = structuredGrid(0.25f, smooth, 3.5f, -1.25f, 0.75f);
    checkRenders(memoryVolume(grid, CoordBBox(Coord(-15, -14, -17), Coord(30, 29, 4))), Storage::F32,
                 Vec3d(0.7, -0.5, -1.0), "structured float");
    // The same with integers -100..199 and background 0 (16-bit, skipping on)
    const auto ints = structuredGrid(0.0f, [](int i, int j, int k) { return float(mod(hashOf(i, j, k), 300) - 100); },
                                     -100.0f, 199.0f, 150.0f);
    checkRenders(memoryVolume(ints, CoordBBox(Coord(-15, -14, -17), Coord(30, 29, 4))), Storage::U16,
                 Vec3d(-0.4, 1.0, 0.3), "structured int", {"regular", "regular:recon=cubic", "cellface", "texture"});
}

TEST(BrickMapRender, SparseU8VolumeInBricksIsBitIdentical)
{
    // 8-bit values in a domain mostly empty (x up to 200): the integrator's copy is the bricks
    const auto grid = structuredGrid(0.0f, u8Value, 200.0f, 17.0f, 77.0f);
    const Volume vol = memoryVolume(grid, CoordBBox(Coord(-15, -14, -17), Coord(200, 29, 4)));
    const auto map = BrickMap::build(grid->tree(), CoordBBox(vol.isBBox.min().offsetBy(-1), vol.isBBox.max().offsetBy(2)),
                                     RenderSettings{}.brickBudget);
    ASSERT_NE(map, nullptr);
    EXPECT_EQ(map->layout(), BrickMap::Layout::Bricks) << "(this test is there to render through the bricks)";
    checkRenders(vol, Storage::U8, Vec3d(0.3, 0.5, -1.0), "sparse u8",
                 {"regular", "regular:recon=nearest", "regular:recon=quadratic", "regular:value=color", "cellface",
                  "texture", "shearwarp", "projection", "splat"});
}

TEST(BrickMap, TileWalkVisitsExactlyTheTilesThatDifferFromTheBackground)
{
    // detail::forEachNonBackgroundTile against OpenVDB's tree-level iterator over every tile
    // above the leaf level: the same boxes and values, those equal (bitwise) to the background
    // left out. Tiles at all three levels: the structured grid's level-1 tiles, a level-2 tile
    // (128^3) and a root tile (4096^3), one of each equal to the background
    for (float background : {0.0f, 0.25f}) {
        const auto grid = structuredGrid(background, u8Value, 200.0f, 17.0f, 77.0f);
        auto& tree = grid->tree();
        tree.addTile(2, Coord(256, 0, 0), 5.0f, false);
        tree.addTile(2, Coord(384, 0, 0), background, true);
        tree.addTile(3, Coord(8192, 0, 0), 6.0f, true);
        tree.addTile(3, Coord(-8192, 0, 0), background, false);
        tree.addTile(1, Coord(40, 40, 40), background, true);
        std::vector<std::pair<CoordBBox, uint32_t>> expected, got;
        auto tile = tree.cbeginValueAll();
        tile.setMaxDepth(openvdb::FloatTree::ValueAllCIter::LEAF_DEPTH - 1);
        for (; tile; ++tile) {
            if (bits(*tile) != bits(background)) expected.emplace_back(tile.getBoundingBox(), bits(*tile));
        }
        detail::forEachNonBackgroundTile(tree, [&](const CoordBBox& b, float v) {
            got.emplace_back(b, bits(v));
        });
        auto less = [](const std::pair<CoordBBox, uint32_t>& a, const std::pair<CoordBBox, uint32_t>& b) {
            return std::make_tuple(a.first.min().x(), a.first.min().y(), a.first.min().z(), a.first.max().x()) <
                   std::make_tuple(b.first.min().x(), b.first.min().y(), b.first.min().z(), b.first.max().x());
        };
        std::sort(expected.begin(), expected.end(), less);
        std::sort(got.begin(), got.end(), less);
        // By hand: the 4 level-1 tiles of addTile, the 8 of the fill (a 16^3 box of whole
        // blocks), the level-2 and the root tile
        EXPECT_EQ(expected.size(), 14u) << background;
        ASSERT_EQ(got.size(), expected.size()) << background;
        for (size_t i = 0; i < got.size(); ++i) {
            EXPECT_EQ(got[i].first, expected[i].first) << i;
            EXPECT_EQ(got[i].second, expected[i].second) << i;
        }
    }
}
