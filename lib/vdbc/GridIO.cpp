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

namespace {

void checkSizes(const Channel& channel, int width, int height, const std::vector<uint8_t>& mask)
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
}

/// Name, class and metadata of a metric grid (background 0, unit voxels, identity transform)
void describe(openvdb::FloatGrid& grid, const Channel& channel)
{
    std::string name = channel.name;
    std::replace(name.begin(), name.end(), '.', '_');
    grid.setName(name);
    grid.setGridClass(openvdb::GRID_UNKNOWN);
    grid.insertMeta("vdbc_channel", openvdb::StringMetadata(channel.name));
}

/// Pixel (x, y) -> voxel (x, height-1-y, 0); only masked-in pixels become active (setValue
/// activates even a value equal to the background)
void fillTree(openvdb::FloatTree& tree, const Channel& channel, int width, int height,
              const std::vector<uint8_t>& mask)
{
    openvdb::tree::ValueAccessor<openvdb::FloatTree> acc(tree);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            const size_t i = size_t(y) * size_t(width) + size_t(x);
            if (!mask.empty() && mask[i] == 0) continue;
            acc.setValue(openvdb::Coord(x, height - 1 - y, 0), channel.data[i]);
        }
    }
}

/// A FloatGrid whose tree is filled from an image on the first of copyGrid() (io::Archive's
/// shallow copy for the statistics metadata) and writeTopology(), and emptied after
/// writeBuffers(): the order in which io::Archive::writeGrid calls them, once per grid.
class LazyImageGrid final : public openvdb::FloatGrid
{
public:
    LazyImageGrid(const Channel& channel, int width, int height,
                  std::shared_ptr<const std::vector<uint8_t>> mask)
        : openvdb::FloatGrid(0.0f), mChannel(channel), mWidth(width), mHeight(height),
          mMask(std::move(mask))
    {
        describe(*this, channel);
    }

    using openvdb::FloatGrid::copyGrid;
    openvdb::GridBase::ConstPtr copyGrid() const override
    {
        build();
        return openvdb::FloatGrid::copyGrid();
    }
    void writeTopology(std::ostream& os) const override
    {
        build();
        openvdb::FloatGrid::writeTopology(os);
    }
    void writeBuffers(std::ostream& os) const override
    {
        build();
        openvdb::FloatGrid::writeBuffers(os);
        const_cast<openvdb::FloatTree&>(constTree()).clear();
        mBuilt = false;
    }

private:
    void build() const
    {
        if (mBuilt) return;
        fillTree(const_cast<openvdb::FloatTree&>(constTree()), mChannel, mWidth, mHeight, *mMask);
        mBuilt = true;
    }

    const Channel& mChannel;
    int mWidth, mHeight;
    std::shared_ptr<const std::vector<uint8_t>> mMask;
    mutable bool mBuilt = false;
};

} // namespace

openvdb::FloatGrid::Ptr imageToGrid(const Channel& channel, int width, int height,
                                    const std::vector<uint8_t>& mask)
{
    checkSizes(channel, width, height, mask);
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    describe(*grid, channel);
    fillTree(grid->tree(), channel, width, height, mask);
    return grid;
}

openvdb::GridBase::Ptr lazyImageGrid(const Channel& channel, int width, int height,
                                     std::shared_ptr<const std::vector<uint8_t>> mask)
{
    if (!mask) mask = std::make_shared<const std::vector<uint8_t>>();
    checkSizes(channel, width, height, *mask);
    return std::make_shared<LazyImageGrid>(channel, width, height, std::move(mask));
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
