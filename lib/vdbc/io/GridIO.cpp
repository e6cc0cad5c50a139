/// @file GridIO.cpp
/// @brief Metric images as 2D OpenVDB FloatGrids, hit counts as 3D ones, and atomic .vdb output.

#include "vdbc/io/GridIO.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/io/LeafBufferWriter.h"

#include <openvdb/io/File.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <stdexcept>
#include <system_error>
#include <typeinfo>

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

/// Pixel (x, y) -> voxel (x, height-1-y, 0); only masked-in pixels become active, a value equal
/// to the background too. The same tree as setting them one by one through an accessor (which
/// is how setValue builds it), built a leaf (8 x 8 pixels) at a time: the leaves are filled on
/// their own, in parallel, then added to the tree in order.
void fillTree(openvdb::FloatTree& tree, const Channel& channel, int width, int height,
              const std::vector<uint8_t>& mask)
{
    using LeafT = openvdb::FloatTree::LeafNodeType;
    constexpr int kDim = int(LeafT::DIM);
    const int nx = (width + kDim - 1) / kDim, ny = (height + kDim - 1) / kDim;
    std::vector<std::unique_ptr<LeafT>> leaves(size_t(nx) * size_t(ny));
    tbb::parallel_for(tbb::blocked_range<int>(0, ny), [&](const tbb::blocked_range<int>& r) {
        for (int ly = r.begin(); ly != r.end(); ++ly) {
            const int vy0 = ly * kDim, vy1 = std::min(height, vy0 + kDim); // voxel rows
            for (int lx = 0; lx < nx; ++lx) {
                const int x0 = lx * kDim, x1 = std::min(width, x0 + kDim);
                std::unique_ptr<LeafT> leaf;
                float* values = nullptr;
                for (int vy = vy0; vy < vy1; ++vy) {
                    const size_t row = size_t(height - 1 - vy) * size_t(width);
                    for (int x = x0; x < x1; ++x) {
                        const size_t i = row + size_t(x);
                        if (!mask.empty() && mask[i] == 0) continue;
                        if (!leaf) {
                            leaf = std::make_unique<LeafT>(openvdb::Coord(x0, vy0, 0), 0.0f);
                            values = leaf->buffer().data();
                        }
                        // setValueOn(Coord(x, vy, 0), value), by offset: (x & 7) << 6 | (vy & 7) << 3
                        const openvdb::Index n = openvdb::Index(((x - x0) << 6) | ((vy - vy0) << 3));
                        values[n] = channel.data[i];
                        leaf->getValueMask().setOn(n);
                    }
                }
                leaves[size_t(ly) * size_t(nx) + size_t(lx)] = std::move(leaf);
            }
        }
    });
    for (std::unique_ptr<LeafT>& leaf : leaves) {
        if (leaf) tree.addLeaf(leaf.release());
    }
}

/// Count @a voxels into @a tree: each voxel's value is the number of times it occurs, and it
/// is active. The same tree as incrementing them one by one through an accessor (integer
/// counts: order-independent), built a leaf at a time: the voxels are sorted by leaf, each
/// leaf is filled on its own (in parallel), then added to the tree.
void fillCounts(openvdb::FloatTree& tree, const std::vector<openvdb::Coord>& voxels)
{
    using LeafT = openvdb::FloatTree::LeafNodeType;
    if (voxels.empty()) return;
    auto origin = [](const openvdb::Coord& c) { return c & ~int(LeafT::DIM - 1); };
    std::vector<openvdb::Coord> sorted(voxels);
    tbb::parallel_sort(sorted.begin(), sorted.end(),
                       [&](const openvdb::Coord& a, const openvdb::Coord& b) {
                           const openvdb::Coord oa = origin(a), ob = origin(b);
                           if (oa != ob) return oa < ob;
                           return LeafT::coordToOffset(a) < LeafT::coordToOffset(b);
                       });
    std::vector<size_t> runs; // where each leaf's voxels begin, and the end
    for (size_t i = 0; i < sorted.size(); ++i) {
        if (i == 0 || origin(sorted[i]) != origin(sorted[i - 1])) runs.push_back(i);
    }
    runs.push_back(sorted.size());
    std::vector<std::unique_ptr<LeafT>> leaves(runs.size() - 1);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size(), 64),
                      [&](const tbb::blocked_range<size_t>& r) {
                          for (size_t j = r.begin(); j != r.end(); ++j) {
                              auto leaf = std::make_unique<LeafT>(origin(sorted[runs[j]]), 0.0f);
                              for (size_t k = runs[j]; k != runs[j + 1]; ++k) {
                                  const openvdb::Index n = LeafT::coordToOffset(sorted[k]);
                                  leaf->setValueOn(n, leaf->getValue(n) + 1.0f);
                              }
                              leaves[j] = std::move(leaf);
                          }
                      });
    for (std::unique_ptr<LeafT>& leaf : leaves) tree.addLeaf(leaf.release());
}

/// A FloatGrid whose tree is filled (by @a fill) on the first of copyGrid() (io::Archive's
/// shallow copy for the statistics metadata) and writeTopology(), and emptied after
/// writeBuffers(): the order in which io::Archive::writeGrid calls them, once per grid, so
/// that only the grid being written holds its tree.
class LazyGrid final : public openvdb::FloatGrid
{
public:
    explicit LazyGrid(std::function<void(openvdb::FloatTree&)> fill)
        : openvdb::FloatGrid(0.0f), mFill(std::move(fill))
    {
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
        if (mParallelBuffers) {
            writeLeafBuffersInParallel(constTree(), os, saveFloatAsHalf());
        } else {
            openvdb::FloatGrid::writeBuffers(os);
        }
        release();
    }
    void setParallelBuffers(bool parallel) const { mParallelBuffers = parallel; }

    void build() const
    {
        if (mBuilt) return;
        mFill(const_cast<openvdb::FloatTree&>(constTree()));
        mBuilt = true;
    }
    void release() const
    {
        const_cast<openvdb::FloatTree&>(constTree()).clear();
        mBuilt = false;
    }

private:
    std::function<void(openvdb::FloatTree&)> mFill;
    mutable bool mBuilt = false;
    mutable bool mParallelBuffers = true;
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
    auto grid = std::make_shared<LazyGrid>(
        [&channel, width, height, mask](openvdb::FloatTree& tree) {
            fillTree(tree, channel, width, height, *mask);
        });
    describe(*grid, channel);
    return grid;
}

openvdb::FloatGrid::Ptr hitCountGrid(const std::vector<openvdb::Coord>& voxels,
                                     const openvdb::math::Transform& transform,
                                     const std::string& name)
{
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    grid->setTransform(transform.copy());
    grid->setName(name);
    fillCounts(grid->tree(), voxels);
    return grid;
}

namespace {

void describeHits(openvdb::GridBase& grid, const HitGridInfo& info, const std::string& description)
{
    grid.insertMeta("vdbc_side", openvdb::StringMetadata(info.side));
    grid.insertMeta("vdbc_metric", openvdb::StringMetadata("tau" + std::to_string(info.thresholdIndex) + ".hits"));
    grid.insertMeta("vdbc_threshold", openvdb::FloatMetadata(float(info.threshold)));
    grid.insertMeta("vdbc_threshold_index", openvdb::Int32Metadata(info.thresholdIndex));
    grid.insertMeta("vdbc_unit", openvdb::StringMetadata("rays"));
    grid.insertMeta("vdbc_description", openvdb::StringMetadata(description));
}

std::string tauText(const HitGridInfo& info)
{
    std::ostringstream s;
    s << "tau" << info.thresholdIndex << " = " << info.threshold;
    return s.str();
}

} // namespace

openvdb::GridBase::Ptr lazyHitGrid(const std::vector<openvdb::Coord>& voxels,
                                   const openvdb::math::Transform& transform,
                                   const HitGridInfo& info)
{
    openvdb::GridBase::Ptr grid = lazyHitCountGrid(
        voxels, transform, info.side + "_tau" + std::to_string(info.thresholdIndex) + "_hits");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    describeHits(*grid, info,
                 "side " + info.side + ": number of rays whose accumulated opacity reached " +
                     tauText(info) + " in this voxel (the voxel nearest the point)");
    return grid;
}

openvdb::GridBase::Ptr lazyHitDiffGrid(const std::vector<openvdb::Coord>& voxelsA,
                                       const openvdb::math::Transform& transformA,
                                       const std::vector<openvdb::Coord>& voxelsB,
                                       const openvdb::math::Transform& transformB,
                                       int thresholdIndex, double threshold)
{
    const bool same = transformA == transformB;
    openvdb::math::Transform::Ptr tA = transformA.copy(), tB = transformB.copy();
    auto grid = std::make_shared<LazyGrid>([&voxelsA, &voxelsB, same, tA, tB](openvdb::FloatTree& tree) {
        // B's counts, then A's subtracted (integer counts: exact), then the zeros turned off
        std::vector<openvdb::Coord> mapped;
        const std::vector<openvdb::Coord>* b = &voxelsB;
        if (!same) {
            mapped.resize(voxelsB.size());
            tbb::parallel_for(tbb::blocked_range<size_t>(0, voxelsB.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
                for (size_t i = r.begin(); i != r.end(); ++i) {
                    mapped[i] = openvdb::Coord::round(tA->worldToIndex(tB->indexToWorld(voxelsB[i])));
                }
            });
            b = &mapped;
        }
        fillCounts(tree, *b);
        openvdb::FloatTree counts(0.0f);
        fillCounts(counts, voxelsA);
        openvdb::tree::ValueAccessor<openvdb::FloatTree> acc(tree);
        for (auto it = counts.cbeginValueOn(); it; ++it) {
            const openvdb::Coord c = it.getCoord();
            const float v = acc.getValue(c) - *it;
            if (v == 0.0f) {
                acc.setValueOff(c, 0.0f);
            } else {
                acc.setValueOn(c, v);
            }
        }
        // Leaves left with no active voxel go (every inactive value is the background 0)
        std::vector<openvdb::Coord> empty;
        for (auto it = tree.cbeginLeaf(); it; ++it) {
            if (it->isEmpty()) empty.push_back(it->origin());
        }
        for (const openvdb::Coord& o : empty) delete tree.stealNode<openvdb::FloatTree::LeafNodeType>(o, 0.0f, false);
    });
    grid->setTransform(transformA.copy());
    grid->setName("diff_tau" + std::to_string(thresholdIndex) + "_hits");
    grid->setGridClass(openvdb::GRID_UNKNOWN);
    const HitGridInfo info{"B-A", thresholdIndex, threshold};
    describeHits(*grid, info,
                 "rays of B minus rays of A whose accumulated opacity reached " + tauText(info) +
                     " in this voxel; active where the sides differ");
    return grid;
}

openvdb::GridBase::Ptr lazyHitCountGrid(const std::vector<openvdb::Coord>& voxels,
                                        const openvdb::math::Transform& transform,
                                        const std::string& name)
{
    auto grid = std::make_shared<LazyGrid>(
        [&voxels](openvdb::FloatTree& tree) { fillCounts(tree, voxels); });
    grid->setTransform(transform.copy());
    grid->setName(name);
    return grid;
}


void writeVdb(const std::string& path, const openvdb::GridPtrVec& grids,
              const openvdb::MetaMap& fileMetadata, LeafBuffers leafBuffers)
{
    openvdb::initialize();
    const bool parallel = leafBuffers == LeafBuffers::Parallel;
    openvdb::GridPtrVec written;
    for (const openvdb::GridBase::Ptr& g : grids) {
        if (const auto* lazy = dynamic_cast<const LazyGrid*>(g.get())) {
            lazy->setParallelBuffers(parallel);
            written.push_back(g);
        } else if (parallel && g && typeid(*g) == typeid(openvdb::FloatGrid)) {
            written.push_back(std::make_shared<ParallelBuffersGrid<openvdb::FloatGrid>>(
                static_cast<const openvdb::FloatGrid&>(*g)));
        } else {
            written.push_back(g);
        }
    }
    TempFile tmp(path);
    try {
        openvdb::io::File file(tmp.path());
        file.write(written, fileMetadata);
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
