/// @file TestDenseToGrid.cpp
/// @brief copyDenseToGrid's own path builds the tree of OpenVDB's copyFromDense (its
/// DenseCopy::Library path) leaf for leaf and tile for tile, for every sample type, on arrays
/// with partial blocks, zeros, -0, values that round to 0 in float, constant blocks (tiles)
/// and a constant region that prunes to a larger tile.

#include <vdbc/io/DenseToGrid.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

using vdbc::loader::copyDenseToGrid;
using vdbc::loader::DenseCopy;

namespace {

/// The trees of @a a and @a b are the same: background, every leaf (origin, value mask, buffer
/// bytes) and every tile (level, bounding box, value, state), in iteration order.
void expectSameTree(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b, const std::string& what)
{
    const openvdb::FloatTree &ta = a.tree(), &tb = b.tree();
    EXPECT_EQ(ta.background(), tb.background()) << what;
    ASSERT_EQ(ta.leafCount(), tb.leafCount()) << what;
    EXPECT_EQ(ta.activeVoxelCount(), tb.activeVoxelCount()) << what;
    EXPECT_EQ(ta.activeTileCount(), tb.activeTileCount()) << what;
    auto la = ta.cbeginLeaf();
    auto lb = tb.cbeginLeaf();
    for (; la && lb; ++la, ++lb) {
        ASSERT_EQ(la->origin(), lb->origin()) << what;
        EXPECT_TRUE(la->getValueMask() == lb->getValueMask()) << what << " at " << la->origin();
        EXPECT_EQ(0, std::memcmp(la->buffer().data(), lb->buffer().data(), sizeof(float) * 512))
            << what << " at " << la->origin();
    }
    EXPECT_FALSE(la || lb) << what;
    auto tiles = [](const openvdb::FloatTree& t) {
        std::vector<std::string> out;
        for (auto it = t.cbeginValueAll(); it; ++it) {
            if (!it.isTileValue()) continue;
            const openvdb::Coord c = it.getCoord();
            out.push_back(std::to_string(it.getLevel()) + " " + std::to_string(c.x()) + "," +
                          std::to_string(c.y()) + "," + std::to_string(c.z()) + " " +
                          std::to_string(*it) + (it.isValueOn() ? " on" : " off"));
        }
        return out;
    };
    const std::vector<std::string> tilesA = tiles(ta), tilesB = tiles(tb);
    EXPECT_EQ(tilesA, tilesB) << what;
}

template<typename T>
void checkBothAgree(std::vector<T> values, const std::array<int64_t, 3>& dims, const std::string& what)
{
    openvdb::initialize();
    std::vector<T> copy = values;
    auto fast = openvdb::FloatGrid::create(0.0f);
    auto lib = openvdb::FloatGrid::create(0.0f);
    copyDenseToGrid(values.data(), dims, *fast, DenseCopy::Leaves);
    copyDenseToGrid(copy.data(), dims, *lib, DenseCopy::Library);
    expectSameTree(*fast, *lib, what);
}

/// dims of 21 x 10 x 19 (partial blocks on every axis) and 16 x 24 x 8 (whole blocks): a
/// noise of values and zeros, a whole block of zeros, a whole block of one value (a tile), a
/// block of one value but one voxel, and @a special values at a few voxels.
template<typename T>
std::vector<T> patterned(const std::array<int64_t, 3>& d, const std::vector<T>& special, uint32_t seed)
{
    std::mt19937 rng(seed);
    std::vector<T> v(size_t(d[0] * d[1] * d[2]));
    auto at = [&](int64_t x, int64_t y, int64_t z) -> T& { return v[size_t((z * d[1] + y) * d[0] + x)]; };
    for (int64_t z = 0; z < d[2]; ++z)
        for (int64_t y = 0; y < d[1]; ++y)
            for (int64_t x = 0; x < d[0]; ++x) {
                const uint32_t r = rng();
                at(x, y, z) = (r % 3 == 0) ? T(0) : T(1 + r % 100);
            }
    auto fillBlock = [&](int64_t bx, int64_t by, int64_t bz, T value) {
        for (int64_t z = 8 * bz; z < std::min<int64_t>(8 * bz + 8, d[2]); ++z)
            for (int64_t y = 8 * by; y < std::min<int64_t>(8 * by + 8, d[1]); ++y)
                for (int64_t x = 8 * bx; x < std::min<int64_t>(8 * bx + 8, d[0]); ++x) at(x, y, z) = value;
    };
    fillBlock(0, 0, 0, T(0));
    fillBlock(1, 0, 0, T(7));
    fillBlock(0, 1, 0, T(9));
    at(3, 8 + 2, 1) = T(10);
    for (size_t i = 0; i < special.size(); ++i) v[(i * 7919 + 13) % v.size()] = special[i];
    return v;
}

template<typename T>
void checkType(const std::vector<T>& special, const std::string& name)
{
    for (const std::array<int64_t, 3>& dims : {std::array<int64_t, 3>{21, 10, 19}, std::array<int64_t, 3>{16, 24, 8}}) {
        const std::string what = name + " " + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" +
                                 std::to_string(dims[2]);
        checkBothAgree(patterned<T>(dims, special, 7u), dims, what);
        checkBothAgree(std::vector<T>(size_t(dims[0] * dims[1] * dims[2]), T(0)), dims, what + " zeros");
        checkBothAgree(std::vector<T>(size_t(dims[0] * dims[1] * dims[2]), T(3)), dims, what + " constant");
    }
}

} // namespace

TEST(DenseToGrid, LeavesAreCopyFromDensesTreeForEveryType)
{
    checkType<uint8_t>({255, 0, 1}, "u8");
    checkType<int8_t>({-128, 127, -1}, "i8");
    checkType<uint16_t>({65535, 0}, "u16");
    checkType<int16_t>({-32768, 32767}, "i16");
    checkType<uint32_t>({4294967295u, 16777217u}, "u32");
    checkType<int32_t>({-2147483647 - 1, 2147483647}, "i32");
    checkType<float>({-0.0f, 1e-45f, -1e-45f, 3.4e38f, -2.5f}, "f32");
    // 1e-300 and -1e-300 are 0 and -0 in float: background and off, as copyFromDense has them
    checkType<double>({-0.0, 1e-300, -1e-300, 1e300 * 0.0, 0.1, -1e10}, "f64");
}

TEST(DenseToGrid, ConstantRegionsPruneAsTheLibraryPrunesThem)
{
    // 136^3 of one value but a few voxels: a 128^3 internal node whose children are all the
    // same active tile prunes to a tile of its own, in both paths
    const std::array<int64_t, 3> dims{136, 136, 136};
    std::vector<uint8_t> v(size_t(136) * 136 * 136, 5);
    v[size_t((130 * 136 + 131) * 136 + 132)] = 0;
    v[size_t((133 * 136 + 2) * 136 + 7)] = 200;
    checkBothAgree(v, dims, "136^3 constant region");
    auto grid = openvdb::FloatGrid::create(0.0f);
    copyDenseToGrid(v.data(), dims, *grid, DenseCopy::Leaves);
    bool bigTile = false;
    for (auto it = grid->tree().cbeginValueOn(); it; ++it) bigTile = bigTile || (it.isTileValue() && it.getLevel() >= 2);
    EXPECT_TRUE(bigTile);
    EXPECT_EQ(grid->tree().getValue(openvdb::Coord(132, 131, 130)), 0.0f);
    EXPECT_FALSE(grid->tree().isValueOn(openvdb::Coord(132, 131, 130)));
    EXPECT_EQ(grid->tree().getValue(openvdb::Coord(7, 2, 133)), 200.0f);
    EXPECT_EQ(grid->tree().getValue(openvdb::Coord(0, 0, 0)), 5.0f);
}
