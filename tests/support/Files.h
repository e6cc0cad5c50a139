/// @file Files.h
/// @brief Reading the tool's output files back in tests: channel and grid names, JSON keys,
/// grids compared voxel by voxel.
#pragma once

#include <vdbc/core/Image.h>

#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

namespace vdbc {
namespace test {

inline std::vector<std::string> sorted(std::vector<std::string> v)
{
    std::sort(v.begin(), v.end());
    return v;
}

/// The channel names of @a img, sorted.
inline std::vector<std::string> channelNames(const vdbc::Image& img)
{
    std::vector<std::string> names;
    for (const vdbc::Channel& c : img.channels) names.push_back(c.name);
    return sorted(names);
}

/// The names of the grids in a .vdb file, sorted.
inline std::vector<std::string> gridNames(const std::string& path)
{
    openvdb::initialize();
    openvdb::io::File file(path);
    file.open(false);
    std::vector<std::string> names;
    for (auto it = file.beginName(); it != file.endName(); ++it) names.push_back(*it);
    file.close();
    return sorted(names);
}

/// The keys of a JSON object, sorted.
inline std::vector<std::string> keysOf(const nlohmann::json& j)
{
    std::vector<std::string> keys;
    for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
    return sorted(keys);
}

/// Float grid @a name of the .vdb file @a path, or null.
inline openvdb::FloatGrid::Ptr readFloatGrid(const std::string& path, const std::string& name)
{
    openvdb::initialize();
    openvdb::io::File file(path);
    file.open(false);
    openvdb::FloatGrid::Ptr g = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid(name));
    file.close();
    return g;
}

/// The voxels of grid @a name of @a a and of @a b are the same (coordinates and values' bits).
inline std::string sameGrid(const std::string& a, const std::string& b, const std::string& name)
{
    const openvdb::FloatGrid::Ptr g[2] = {readFloatGrid(a, name), readFloatGrid(b, name)};
    if (!g[0] || !g[1]) return "no float grid " + name + " in " + (g[0] ? b : a);
    if (g[0]->activeVoxelCount() != g[1]->activeVoxelCount()) return name + ": voxel counts differ";
    auto acc = g[1]->getConstAccessor();
    for (auto it = g[0]->cbeginValueOn(); it; ++it) {
        // Bit for bit (a NaN where a threshold was not reached equals itself)
        const float va = *it, vb = acc.getValue(it.getCoord());
        if (!acc.isValueOn(it.getCoord()) || std::memcmp(&va, &vb, sizeof(float)) != 0) {
            return name + " differs at a voxel";
        }
    }
    return "";
}

} // namespace test
} // namespace vdbc
