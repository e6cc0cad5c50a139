/// @file LeafBufferWriter.h
/// @brief A tree's leaf buffers encoded by OpenVDB's own LeafNode::writeBuffers on every TBB
/// worker, then written in tree order: the bytes of Tree::writeBuffers, exactly.
///
/// Contract: writeLeafBuffersInParallel(tree, os, half) appends to @a os what
/// tree.writeBuffers(os, half) appends (the leaves' buffers, depth first, nothing between them),
/// reading the encoding state io::Archive set on @a os (compression flags, background value)
/// for each leaf's copy. Memory: at most kChunkLeaves encoded leaves at a time. Not for trees
/// with multi-pass I/O (point data). ParallelBuffersGrid<GridT> is a grid sharing another's
/// tree, metadata and transform that io::File writes this way; the file's bytes equal those of
/// the shared grid written by io::File (TestOutputs, "VdbWrite*").
#pragma once

#include <openvdb/Grid.h>
#include <openvdb/io/io.h>
#include <openvdb/tree/LeafManager.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

namespace vdbc {

template<typename TreeT>
void writeLeafBuffersInParallel(const TreeT& tree, std::ostream& os, bool saveFloatAsHalf)
{
    static_assert(!openvdb::HasMultiPassIO<TreeT>::value, "multi-pass trees write in passes");
    constexpr size_t kBlockLeaves = 64;    // one task's leaves, encoded into one string
    constexpr size_t kChunkLeaves = 8192;  // leaves encoded before they are written
    const uint32_t compression = openvdb::io::getDataCompression(os);
    const void* background = openvdb::io::getGridBackgroundValuePtr(os);
    const openvdb::tree::LeafManager<const TreeT> leaves(tree);
    const size_t count = leaves.leafCount();
    std::vector<std::string> blocks;
    for (size_t first = 0; first < count; first += kChunkLeaves) {
        const size_t last = std::min(count, first + kChunkLeaves);
        blocks.assign((last - first + kBlockLeaves - 1) / kBlockLeaves, std::string());
        tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks.size(), 1), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t b = r.begin(); b != r.end(); ++b) {
                std::ostringstream block;
                openvdb::io::setDataCompression(block, compression);
                openvdb::io::setGridBackgroundValuePtr(block, background);
                const size_t from = first + b * kBlockLeaves, to = std::min(last, from + kBlockLeaves);
                for (size_t i = from; i != to; ++i) leaves.leaf(i).writeBuffers(block, saveFloatAsHalf);
                blocks[b] = std::move(block).str();
            }
        });
        for (const std::string& b : blocks) os.write(b.data(), std::streamsize(b.size()));
    }
}

/// A grid of type @a GridT that shares @a of's tree, metadata and transform and whose buffers
/// io::File writes with writeLeafBuffersInParallel(). type() is GridT's: a reader sees a GridT.
template<typename GridT>
class ParallelBuffersGrid final : public GridT
{
public:
    explicit ParallelBuffersGrid(const GridT& of)
        : GridT(openvdb::ConstPtrCast<typename GridT::TreeType>(of.constTreePtr()))
    {
        static_cast<openvdb::MetaMap&>(*this) = static_cast<const openvdb::MetaMap&>(of);
        this->setTransform(of.constTransformPtr()->copy());
    }
    void writeBuffers(std::ostream& os) const override
    {
        writeLeafBuffersInParallel(this->constTree(), os, this->saveFloatAsHalf());
    }
};

} // namespace vdbc
