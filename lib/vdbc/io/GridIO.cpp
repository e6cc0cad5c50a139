/// @file GridIO.cpp
/// @brief Metric images as 2D OpenVDB FloatGrids, hit counts as 3D ones, and atomic .vdb output.

#include "vdbc/io/GridIO.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"

#include <openvdb/io/DelayedLoadMetadata.h>
#include <openvdb/io/File.h>
#include <openvdb/io/GridDescriptor.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <set>
#include <sstream>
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
/// writeBuffers(): the order in which io::Archive::writeGrid calls them, once per grid.
/// writeVdb writes these grids' records itself (lazyRecord), with build() and release(), and
/// relies on @a fill leaving every inactive value the background.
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
        openvdb::FloatGrid::writeBuffers(os);
        release();
    }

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

namespace {

/// Grow @a box by the active voxels of @a leaf: the box LeafNode::evalActiveBoundingBox gives,
/// from the 8 words of its value mask (word x holds the voxels of row x, bit 8 y + z).
template<class LeafT>
void expandByActiveVoxels(openvdb::CoordBBox& box, const LeafT& leaf)
{
    static_assert(LeafT::LOG2DIM == 3, "8^3 leaves: one 64-bit word per x");
    const auto& mask = leaf.valueMask();
    uint64_t any = 0;
    int x0 = 8, x1 = -1;
    for (int x = 0; x < 8; ++x) {
        const uint64_t w = mask.template getWord<uint64_t>(openvdb::Index(x));
        if (w == 0) continue;
        x0 = std::min(x0, x);
        x1 = x;
        any |= w;
    }
    if (x1 < 0) return;
    unsigned rows = 0, cols = 0; // bit y: some voxel at y; bit z: some voxel at z
    for (int y = 0; y < 8; ++y) {
        const unsigned byte = unsigned(any >> (8 * y)) & 0xffu;
        if (byte) rows |= 1u << y;
        cols |= byte;
    }
    const openvdb::Coord& o = leaf.origin();
    box.expand(openvdb::CoordBBox(o + openvdb::Coord(x0, __builtin_ctz(rows), __builtin_ctz(cols)),
                                  o + openvdb::Coord(x1, 31 - __builtin_clz(rows), 31 - __builtin_clz(cols))));
}

/// io::Archive's writer for a stream of our own (Archive::write(std::ostream&, ...) is
/// protected; io::File::write calls it the same way, seekable, on its file stream). One per
/// archive written: an Archive keeps the UUID of the last header it wrote.
class ArchiveWriter final : public openvdb::io::Archive
{
public:
    static std::string bytes(const openvdb::GridCPtrVec& grids, const openvdb::MetaMap& meta)
    {
        const ArchiveWriter writer;
        std::ostringstream os(std::ios_base::out | std::ios_base::binary);
        writer.write(os, grids, /*seekable=*/true, meta);
        return std::move(os).str();
    }

    /// The record of @a grid (descriptor, compression, metadata, transform, topology, leaf
    /// buffers) as Archive::write(os, {grid}, seekable) of OpenVDB 10 writes it after the
    /// archive's header, its stream positions counted from the record's start; false (and
    /// nothing written) if the grid is saved as half floats or the compression leaves out the
    /// active mask (not the defaults). Every inactive value of a lazy grid is the background
    /// (fillTree and fillCounts set active values only).
    /// Archive::writeGrid goes over every leaf twice, each time scanning its inactive values
    /// (io::MaskCompress) and compressing its active ones: for the grid's delayed-load
    /// metadata, then in io::writeCompressedValues. Here each leaf's buffer is
    /// written as writeCompressedValues writes it when the inactive values are the
    /// background (the value mask, the flag NO_MASK_OR_INACTIVE_VALS, the active values by
    /// io::writeData), once, on the workers, and the delayed-load metadata (that flag and the
    /// size of each data block) taken from it. The bytes are io::File's (tests/TestGridIO.cpp).
    static bool lazyRecord(const LazyGrid& grid, std::string& record)
    {
        namespace io = openvdb::io;
        using LeafT = openvdb::FloatTree::LeafNodeType;
        using MaskT = LeafT::NodeMaskType;
        const ArchiveWriter writer;
#if OPENVDB_LIBRARY_MAJOR_VERSION_NUMBER != 10
        return false; // what follows is OpenVDB 10's layout; other versions write their own
#endif
        if (grid.saveFloatAsHalf() || !(writer.compression() & io::COMPRESS_ACTIVE_MASK)) return false;
        std::ostringstream os(std::ios_base::out | std::ios_base::binary);
        // The stream state of Archive::write, then Archive::writeGrid's copy for the grid
        io::StreamMetadata::Ptr fileMeta(new io::StreamMetadata);
        io::setStreamMetadataPtr(os, fileMeta, /*transfer=*/false);
        io::setDataCompression(os, writer.compression());
        io::setWriteGridStatsMetadata(os, writer.isGridStatsMetadataEnabled());
        io::StreamMetadata::Ptr gridMeta(new io::StreamMetadata(*fileMeta));
        gridMeta->setHalfFloat(false);
        gridMeta->gridMetadata() = static_cast<const openvdb::MetaMap&>(grid);
        io::setStreamMetadataPtr(os, gridMeta, /*transfer=*/false);

        io::GridDescriptor gd(grid.getName(), grid.type(), false);
        gd.writeHeader(os);
        const std::streamoff offsetPos = os.tellp();
        gd.writeStreamPos(os); // placeholders, rewritten below
        gd.setGridPos(os.tellp());
        writer.setGridCompression(os, grid);
        const uint32_t compression = io::getDataCompression(os);
        const bool sized = (writer.compression() & (io::COMPRESS_BLOSC | io::COMPRESS_ZIP)) != 0;

        // Every leaf's buffer in the tree's order, which is that of io::Archive's leaf
        // manager and of Tree::writeBuffers
        grid.build();
        const openvdb::FloatTree& tree = grid.constTree();
        std::vector<const LeafT*> leaves;
        leaves.reserve(tree.leafCount());
        for (auto it = tree.cbeginLeaf(); it; ++it) leaves.push_back(it.getLeaf());
        constexpr size_t kChunk = 64;
        const size_t n = leaves.size(), chunks = (n + kChunk - 1) / kChunk;
        std::vector<std::string> bytes(chunks);
        std::vector<int64_t> sizes(n);
        std::vector<openvdb::CoordBBox> boxes(chunks); // of the active voxels, per chunk
        tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks, 1), [&](const tbb::blocked_range<size_t>& r) {
            float active[LeafT::SIZE];
            for (size_t c = r.begin(); c != r.end(); ++c) {
                std::ostringstream cs(std::ios_base::out | std::ios_base::binary);
                for (size_t i = c * kChunk; i < std::min(n, (c + 1) * kChunk); ++i) {
                    const LeafT& leaf = *leaves[i];
                    const MaskT& mask = leaf.valueMask();
                    expandByActiveVoxels(boxes[c], leaf);
                    const float* values = leaf.buffer().data();
                    mask.save(cs);
                    const int8_t flag = io::NO_MASK_OR_INACTIVE_VALS;
                    cs.write(reinterpret_cast<const char*>(&flag), 1);
                    // The active values in offset order (mask.beginOn()'s), a word at a time
                    openvdb::Index count = 0;
                    for (openvdb::Index w = 0; w < MaskT::WORD_COUNT; ++w) {
                        for (uint64_t bits = mask.getWord<uint64_t>(w); bits != 0; bits &= bits - 1) {
                            active[count++] = values[64 * w + openvdb::Index(__builtin_ctzll(bits))];
                        }
                    }
                    const std::streamoff start = cs.tellp();
                    io::writeData(cs, active, count, compression);
                    sizes[i] = int64_t(cs.tellp() - start);
                }
                bytes[c] = std::move(cs).str();
            }
        });

        // The metadata: the grid's own, the delayed-load information, the statistics
        const openvdb::GridBase::Ptr copy = openvdb::ConstPtrCast<openvdb::GridBase>(grid.copyGrid());
        io::DelayedLoadMetadata delayed;
        delayed.resizeMask(n);
        if (sized) delayed.resizeCompressedSize(n);
        for (size_t i = 0; i < n; ++i) {
            delayed.setMask(i, io::NO_MASK_OR_INACTIVE_VALS);
            if (sized) delayed.setCompressedSize(i, sizes[i]);
        }
        copy->insertMeta(openvdb::GridBase::META_FILE_DELAYED_LOAD, delayed);
        if (io::getWriteGridStatsMetadata(os)) {
            // GridBase::addStatsMetadata's four values. Its box, evalActiveVoxelBoundingBox,
            // visits every active voxel; the same box comes from the leaves' masks, 8 words a
            // leaf, above (a lazy grid has leaves only, no active tiles)
            openvdb::CoordBBox box;
            for (const openvdb::CoordBBox& b : boxes) box.expand(b);
            if (tree.activeTileCount() == 0 && n > 0) {
                copy->insertMeta(openvdb::GridBase::META_FILE_BBOX_MIN, openvdb::Vec3IMetadata(box.min().asVec3i()));
                copy->insertMeta(openvdb::GridBase::META_FILE_BBOX_MAX, openvdb::Vec3IMetadata(box.max().asVec3i()));
                copy->insertMeta(openvdb::GridBase::META_FILE_MEM_BYTES, openvdb::Int64Metadata(int64_t(copy->memUsage())));
                copy->insertMeta(openvdb::GridBase::META_FILE_VOXEL_COUNT,
                                 openvdb::Int64Metadata(int64_t(copy->activeVoxelCount())));
            } else {
                copy->addStatsMetadata();
            }
            copy->insertMeta(openvdb::GridBase::META_FILE_COMPRESSION,
                             openvdb::StringMetadata(io::compressionToString(compression)));
        }
        copy->writeMeta(os);
        grid.writeTransform(os);
        grid.writeTopology(os);
        gd.setBlockPos(os.tellp());
        for (const std::string& b : bytes) os.write(b.data(), std::streamsize(b.size()));
        gd.setEndPos(os.tellp());
        os.seekp(offsetPos, std::ios_base::beg);
        gd.writeStreamPos(os);
        gd.seekToEnd(os);
        grid.release();
        record = std::move(os).str();
        return true;
    }
};

/// Whether every grid can be written as its own archive and the records put together: the
/// names are unique and not empty (Archive::write would add suffixes otherwise), and no two
/// grids share a tree (it would write the second as an instance of the first).
bool separable(const openvdb::GridPtrVec& grids)
{
    std::set<std::string> names;
    std::set<const openvdb::TreeBase*> trees;
    for (const openvdb::GridBase::Ptr& g : grids) {
        if (!g) continue;
        if (g->getName().empty() || !names.insert(g->getName()).second) return false;
        if (!trees.insert(&g->constBaseTree()).second) return false;
    }
    return true;
}

/// A grid's serialised record: the bytes after the first @a prefix (a one-grid archive's
/// header, empty file metadata and grid count; 0 for a record alone)
struct Piece
{
    std::string bytes;
    size_t prefix = 0;
};

/// Make the one-grid archive @a archive's record (the bytes after its first @a prefix: the
/// header, the empty file metadata and the grid count) fit at file offset @a at: the three
/// stream positions of its descriptor (io::GridDescriptor: unique name, type and instance
/// parent as strings of a uint32 length and the characters, then the grid, block and end
/// positions as int64) are moved from where the record starts in @a archive to @a at.
void placeRecord(std::string& archive, size_t prefix, int64_t at)
{
    size_t p = prefix;
    for (int k = 0; k < 3; ++k) {
        uint32_t n;
        if (p + 4 > archive.size()) throw std::runtime_error("short grid descriptor");
        std::memcpy(&n, archive.data() + p, 4);
        p += 4 + size_t(n);
    }
    if (p + 24 > archive.size()) throw std::runtime_error("short grid descriptor");
    for (int k = 0; k < 3; ++k) {
        int64_t pos;
        std::memcpy(&pos, archive.data() + p + 8 * size_t(k), 8);
        pos = pos - int64_t(prefix) + at;
        std::memcpy(&archive[p + 8 * size_t(k)], &pos, 8);
    }
}

} // namespace

void writeVdb(const std::string& path, const openvdb::GridPtrVec& grids,
              const openvdb::MetaMap& fileMetadata, VdbWriter writer)
{
    openvdb::initialize();
    TempFile tmp(path);
    try {
        if (writer == VdbWriter::OpenVDB || !separable(grids)) {
            openvdb::io::File file(tmp.path());
            file.write(grids, fileMetadata);
            file.close();
        } else {
            // Every grid written as an archive of its own, several at a time, and the records
            // put together in order after the file's header and metadata: the bytes of
            // io::File::write but for the header's random UUID (tests/TestGridIO.cpp)
            std::string head = ArchiveWriter::bytes({}, fileMetadata);
            const size_t prefix = ArchiveWriter::bytes({}, openvdb::MetaMap()).size();
            std::vector<openvdb::GridBase::ConstPtr> live;
            for (const openvdb::GridBase::Ptr& g : grids) {
                if (g) live.push_back(g);
            }
            const int32_t count = int32_t(live.size());
            std::memcpy(&head[head.size() - 4], &count, 4); // the grid count
            std::ofstream os(tmp.path(), std::ios_base::out | std::ios_base::binary | std::ios_base::trunc);
            if (!os) throw std::runtime_error(std::strerror(errno));
            os.write(head.data(), std::streamsize(head.size()));
            int64_t at = int64_t(head.size());
            // At most as many grids in flight as workers (each holds its tree while it is
            // serialised: the peak is that many grids, not all of them)
            const size_t tokens = size_t(std::max(1, tbb::this_task_arena::max_concurrency()));
            size_t next = 0;
            tbb::parallel_pipeline(
                tokens,
                tbb::make_filter<void, size_t>(tbb::filter_mode::serial_in_order,
                                               [&](tbb::flow_control& fc) -> size_t {
                                                   if (next == live.size()) {
                                                       fc.stop();
                                                       return 0;
                                                   }
                                                   return next++;
                                               }) &
                    tbb::make_filter<size_t, Piece>(
                        tbb::filter_mode::parallel,
                        [&](size_t i) {
                            // A lazy grid's record alone; other grids as archives of their own
                            Piece piece;
                            const auto* lazy = dynamic_cast<const LazyGrid*>(live[i].get());
                            if (lazy && ArchiveWriter::lazyRecord(*lazy, piece.bytes)) return piece;
                            piece.bytes = ArchiveWriter::bytes({live[i]}, openvdb::MetaMap());
                            piece.prefix = prefix;
                            return piece;
                        }) &
                    tbb::make_filter<Piece, void>(
                        tbb::filter_mode::serial_in_order, [&](Piece piece) {
                            placeRecord(piece.bytes, piece.prefix, at);
                            const size_t size = piece.bytes.size() - piece.prefix;
                            os.write(piece.bytes.data() + piece.prefix, std::streamsize(size));
                            at += int64_t(size);
                        }));
            os.close();
            if (os.fail()) throw std::runtime_error("error while writing the file");
        }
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
