/// @file GridIO.cpp
/// @brief Metric images as 2D OpenVDB FloatGrids, and atomic .vdb output.

#include "GridIO.h"

#include "AtomicFile.h"
#include "Exceptions.h"

#include <openvdb/io/File.h>

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <system_error>

namespace vdbc {

openvdb::FloatGrid::Ptr imageToGrid(const Channel& channel, int width, int height,
                                    const std::vector<uint8_t>& mask)
{
    const size_t n = size_t(std::max(width, 0)) * size_t(std::max(height, 0));
    if (width < 0 || height < 0 || channel.data.size() != n) {
        throw std::invalid_argument("imageToGrid: channel '" + channel.name + "' has " +
                                    std::to_string(channel.data.size()) + " values for a " +
                                    std::to_string(width) + "x" + std::to_string(height) +
                                    " image");
    }
    if (!mask.empty() && mask.size() != n) {
        throw std::invalid_argument("imageToGrid: mask has " + std::to_string(mask.size()) +
                                    " bytes for a " + std::to_string(width) + "x" +
                                    std::to_string(height) + " image");
    }

    // Background 0, unit voxels, identity transform (the default linear transform)
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    std::string name = channel.name;
    std::replace(name.begin(), name.end(), '.', '_');
    grid->setName(name);
    grid->setGridClass(openvdb::GRID_UNKNOWN);
    grid->insertMeta("vdbc_channel", openvdb::StringMetadata(channel.name));

    // Pixel (x, y) -> voxel (x, height-1-y, 0); only masked-in pixels become active (setValue
    // activates even a value equal to the background)
    openvdb::FloatGrid::Accessor acc = grid->getAccessor();
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            const size_t i = size_t(y) * size_t(width) + size_t(x);
            if (!mask.empty() && mask[i] == 0) continue;
            acc.setValue(openvdb::Coord(x, height - 1 - y, 0), channel.data[i]);
        }
    }
    return grid;
}

void writeVdb(const std::string& path, const openvdb::GridPtrVec& grids,
              const openvdb::MetaMap& fileMetadata)
{
    openvdb::initialize();
    TempFile tmp(path);
    try {
        openvdb::io::File file(tmp.path());
        file.write(grids, fileMetadata);
        file.close();
    } catch (const std::exception& e) {
        throw OutputError("cannot write '" + path + "': " + e.what());
    }

    // io::File does not report a failed final flush: at least check that a file was written
    std::error_code ec;
    const auto size = std::filesystem::file_size(tmp.path(), ec);
    if (ec || size == 0) {
        throw OutputError("cannot write '" + path + "': the file was not written" +
                          (ec ? ": " + ec.message() : std::string()));
    }
    tmp.commit();
}

} // namespace vdbc
