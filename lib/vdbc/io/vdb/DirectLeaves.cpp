/// @file DirectLeaves.cpp
/// @brief readLeavesDirect(): a grid's leaf buffers decoded from the file's bytes, in parallel,
/// with OpenVDB's record reading and decompression.

#include "vdbc/io/vdb/DirectLeaves.h"

#include "vdbc/core/Text.h"
#include "vdbc/io/vdb/MappedBytes.h"

#include <openvdb/io/Compression.h>
#include <openvdb/io/io.h>
#include <openvdb/tree/LeafManager.h>

#include <boost/iostreams/device/array.hpp>
#include <boost/iostreams/stream_buffer.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <istream>
#include <vector>

namespace vdbc {
namespace {

/// A seekable std::streambuf over bytes in memory: Boost.Iostreams' array source, the one
/// io::MappedFile::createBuffer() hands each delayed leaf load (here without its stat() call),
/// for the reads and seeks of io::readCompressedValues and NodeMask::load
using MemoryStreamBuf = boost::iostreams::stream_buffer<boost::iostreams::array_source>;

/// io::readCompressedValues(is, dest, MaskT::SIZE, valueMask, fromHalf) for a leaf buffer read
/// in full (not skipped, no delayed-load metadata): the record is read the same way (the
/// flags byte, the inactive values and selection mask it announces, then the values through
/// io::readData: the same decompression), but the inactive values are restored a mask word at
/// a time and the active values stored by their set bits (OpenVDB's loop branches per
/// voxel), and the active values go through @a temp's reused storage rather than a fresh
/// array per leaf. Half-float grids and files older than per-leaf flags go to OpenVDB's.
template<class ValueT, class MaskT>
void decodeLeafValues(std::istream& is, ValueT* dest, const MaskT& valueMask, bool fromHalf,
                      std::vector<ValueT>& temp)
{
    namespace io = openvdb::io;
    if (fromHalf || io::getFormatVersion(is) < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION) {
        io::readCompressedValues(is, dest, MaskT::SIZE, valueMask, fromHalf);
        return;
    }
    const uint32_t compression = io::getDataCompression(is);
    int8_t flags = io::NO_MASK_AND_ALL_VALS;
    is.read(reinterpret_cast<char*>(&flags), 1);
    ValueT background = openvdb::zeroVal<ValueT>();
    if (const void* bg = io::getGridBackgroundValuePtr(is)) background = *static_cast<const ValueT*>(bg);
    ValueT inactive1 = background;
    ValueT inactive0 =
        flags == io::NO_MASK_OR_INACTIVE_VALS ? background : openvdb::math::negative(background);
    if (flags == io::NO_MASK_AND_ONE_INACTIVE_VAL || flags == io::MASK_AND_ONE_INACTIVE_VAL ||
        flags == io::MASK_AND_TWO_INACTIVE_VALS) {
        is.read(reinterpret_cast<char*>(&inactive0), sizeof(ValueT));
        if (flags == io::MASK_AND_TWO_INACTIVE_VALS) {
            is.read(reinterpret_cast<char*>(&inactive1), sizeof(ValueT));
        }
    }
    MaskT selection;
    if (flags == io::MASK_AND_NO_INACTIVE_VALS || flags == io::MASK_AND_ONE_INACTIVE_VAL ||
        flags == io::MASK_AND_TWO_INACTIVE_VALS) {
        selection.load(is);
    }
    const bool masked = (compression & io::COMPRESS_ACTIVE_MASK) && flags != io::NO_MASK_AND_ALL_VALS;
    const openvdb::Index count = masked ? valueMask.countOn() : MaskT::SIZE;
    if (count == MaskT::SIZE) {
        io::readData<ValueT>(is, dest, count, compression);
        return;
    }
    // The active values; the storage is never null (io::readData skips the values for a null
    // pointer)
    temp.resize(std::max<size_t>(count, 1));
    io::readData<ValueT>(is, temp.data(), count, compression);
    if (!is) return;
    const ValueT* src = temp.data();
    constexpr openvdb::Index kWord = 64;
    for (openvdb::Index w = 0; w < MaskT::SIZE / kWord; ++w) {
        const uint64_t on = valueMask.template getWord<uint64_t>(w);
        const uint64_t sel = selection.template getWord<uint64_t>(w);
        ValueT* d = dest + w * kWord;
        if (on == ~uint64_t(0)) {
            std::copy(src, src + kWord, d);
            src += kWord;
            continue;
        }
        // The inactive values of the word first (selected by index, not by a branch), then
        // the active values over them, one per set bit
        if (sel == 0) {
            std::fill(d, d + kWord, inactive0);
        } else {
            const ValueT inactive[2] = {inactive0, inactive1};
            for (openvdb::Index i = 0; i < kWord; ++i) d[i] = inactive[(sel >> i) & 1];
        }
        for (uint64_t bits = on; bits; bits &= bits - 1) d[openvdb::util::FindLowestOn(bits)] = *src++;
    }
}

template<class GridT>
size_t decodeLeaves(GridT& grid, const std::string& path, const VdbDirectory& dir,
                        const VdbLeafRecords& records)
{
    namespace io = openvdb::io;
    using TreeT = typename GridT::TreeType;
    using LeafT = typename TreeT::LeafNodeType;
    using ValueT = typename GridT::ValueType;
    using MaskT = typename LeafT::NodeMaskType;
    const VdbGridPlace& place = records.tree;
    openvdb::tree::LeafManager<TreeT> leaves(grid.tree());
    const size_t n = leaves.leafCount();
    if (n == 0 || !leaves.leaf(0).buffer().isOutOfCore()) return 0;
    if (n != records.starts.size()) {
        throw notReadableVdb(path, "grid " + quote(place.name) + " has " + std::to_string(n) + " leaves but " +
                               std::to_string(records.starts.size()) + " leaf records");
    }
    const MappedBytes bytes(path);
    if (place.gridPos < 0 || place.endPos - place.gridPos < int64_t(sizeof(uint32_t)) ||
        uint64_t(place.endPos) > bytes.size()) {
        throw notReadableVdb(path, "grid " + quote(place.name) + "'s record lies outside the file");
    }
    bytes.populate(uint64_t(place.gridPos), uint64_t(place.endPos));

    // The grid's compression flags open its record (io::Archive::readGridCompression)
    uint32_t compression = 0;
    std::memcpy(&compression, bytes.data() + place.gridPos, sizeof compression);
    const ValueT background = grid.background();
    const bool fromHalf = place.half;
    const openvdb::VersionId library(dir.libraryMajor, dir.libraryMinor);
    auto prepare = [&](std::istream& is) {
        io::setVersion(is, library, dir.fileVersion);
        io::setDataCompression(is, compression);
        io::setGridBackgroundValuePtr(is, &background);
        io::setHalfFloat(is, fromHalf);
    };

    std::atomic<size_t> decoded{0};
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
        MemoryStreamBuf buf(bytes.data(), bytes.size());
        std::istream is(&buf);
        prepare(is);
        std::vector<ValueT> temp;
        size_t count = 0;
        for (size_t i = r.begin(); i != r.end(); ++i) {
            LeafT& leaf = leaves.leaf(i);
            if (!leaf.buffer().isOutOfCore()) continue;
            is.seekg(records.starts[i]);
            MaskT mask;
            mask.load(is);
            if (!is || mask != leaf.getValueMask()) {
                throw notReadableVdb(path, "grid " + quote(place.name) + ": leaf " + std::to_string(i) +
                                       "'s record does not match its topology");
            }
            typename LeafT::Buffer values; // allocated, not filled: every value is decoded
            decodeLeafValues(is, values.data(), mask, fromHalf, temp);
            if (!is) {
                throw notReadableVdb(path, "grid " + quote(place.name) + ": leaf " + std::to_string(i) +
                                       "'s values cannot be read");
            }
            leaf.swap(values); // `values` now holds the file reference, and frees it
            ++count;
        }
        decoded += count;
    });
    return decoded;
}

/// Read every leaf buffer still out of core now, on every core: what readLeavesDirect() did
/// did not decode (a file without grid offsets, read by io::File::open). readGrid() with delayed loading
/// only reads the topology and notes where each leaf's values lie in the memory-mapped file;
/// OpenVDB loads a leaf on its first access, thread-safely. Loading them all here, in
/// parallel, decompresses and allocates the leaves on every core instead of one (reading a
/// 256^3 float grid: 0.47 -> 0.26 s against an eager read on the 2-core machine of
/// docs/BENCHMARKS.md). The values are the same: the same decoder reads the same bytes.
/// Afterwards the tree holds no reference to the file, so the mapping is released and later
/// changes to the file cannot reach the grid (until then, as with any memory-mapped read, a

} // namespace

size_t readLeavesDirect(openvdb::GridBase& grid, const std::string& path, const VdbDirectory& dir,
                        const VdbLeafRecords& records)
{
    size_t decoded = 0;
    grid.apply<VdbScalarGrids>([&](auto& g) { decoded = decodeLeaves(g, path, dir, records); });
    return decoded;
}

} // namespace vdbc
