/// @file HitGrids.h
/// @brief A rendered side's hit grids, counted as metrics.vdb counts them.
#pragma once

#include <vdbc/GridIO.h>
#include <vdbc/Render.h>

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

} // namespace test
} // namespace vdbc
