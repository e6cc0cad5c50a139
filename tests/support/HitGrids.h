/// @file HitGrids.h
/// @brief A rendered side's hit grids, counted as metrics.vdb counts them, and the check that
/// two renders gave the same result bit for bit.
#pragma once

#include "Bits.h"

#include <vdbc/io/GridIO.h>
#include <vdbc/render/Render.h>

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

namespace vdbc {
namespace test {

/// hitCountGrid() of every threshold of @a r, named "<prefix>_tau<i>_hits".
inline std::vector<openvdb::FloatGrid::Ptr> hitGrids(const SideResult& r, const std::string& prefix = "A")
{
    std::vector<openvdb::FloatGrid::Ptr> grids;
    for (size_t i = 0; i < r.hitVoxels.size(); ++i) {
        grids.push_back(hitCountGrid(r.hitVoxels[i], *r.hitTransform,
                                     prefix + "_tau" + std::to_string(i) + "_hits"));
    }
    return grids;
}

/// Every channel of @a a and @a b the same bit for bit, the same hit mask and the same hit
/// grids; @a what names the case, @a nameA / @a nameB the two ways it was rendered.
inline void expectIdenticalResults(const SideResult& a, const SideResult& b, const std::string& what,
                                   const char* nameA = "first", const char* nameB = "second")
{
    ASSERT_EQ(a.image.channels.size(), b.image.channels.size()) << what;
    for (size_t c = 0; c < a.image.channels.size(); ++c) {
        const auto& x = a.image.channels[c].data;
        const auto& y = b.image.channels[c].data;
        ASSERT_EQ(a.image.channels[c].name, b.image.channels[c].name) << what;
        ASSERT_EQ(x.size(), y.size()) << what;
        if (std::memcmp(x.data(), y.data(), x.size() * sizeof(float)) != 0) {
            size_t i = 0;
            while (bits(x[i]) == bits(y[i])) ++i;
            ADD_FAILURE() << what << ": channel " << a.image.channels[c].name << " pixel " << i << " "
                          << nameA << " " << std::hexfloat << x[i] << " " << nameB << " " << y[i];
        }
    }
    EXPECT_EQ(a.hitMask, b.hitMask) << what;
    const auto gridsA = hitGrids(a), gridsB = hitGrids(b);
    ASSERT_EQ(gridsA.size(), gridsB.size()) << what;
    for (size_t g = 0; g < gridsA.size(); ++g) {
        EXPECT_EQ(gridsA[g]->activeVoxelCount(), gridsB[g]->activeVoxelCount()) << what;
        auto acc = gridsB[g]->getConstAccessor();
        for (auto it = gridsA[g]->cbeginValueOn(); it; ++it) {
            ASSERT_EQ(bits(*it), bits(acc.getValue(it.getCoord()))) << what << " hit grid " << g;
        }
    }
}

} // namespace test
} // namespace vdbc
