// copyDenseToGrid: the dense array straight into leaves (SSE2 builds), with OpenVDB's
// copyFromDense as the fallback and reference path (DenseCopy::Library); both build the same
// tree (tests/TestDenseToGrid.cpp compares them leaf for leaf and tile for tile).
// copyFromDense fills a leaf voxel by voxel through the dense layout's strides, with a branch
// and a mask update per voxel, and scans every leaf of zeros for constancy; here a block's
// rows are read where they lie (x fastest), transposed into the leaf's order (z fastest) four
// by four with their on bits, and a leaf whose bits are all off is background without a scan.
// (Measured in docs/BENCHMARKS.md, "Loading a dense array".)
#include "vdbc/io/DenseToGrid.h"

#include <openvdb/tools/Dense.h>
#include <openvdb/tools/Prune.h>
#include <openvdb/tree/ValueAccessor.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#ifdef __SSE2__
#include <xmmintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

namespace vdbc::loader {

namespace {

#ifdef __SSE2__
/// copyFromDense's voxel rule on a block: @a tmp [z][y][x] into @a out [x][y][z] (a leaf's
/// order), each value v kept where math::isApproxEqual(0, v, 0) is false (|v| > 0: on) and 0
/// elsewhere (off, -0 and NaN included), and the on bits into @a words (word x, bit y * 8 + z).
void transposeBlock(const float (&tmp)[8][8][8], float* out, uint64_t (&words)[8])
{
    for (int x = 0; x < 8; ++x) words[x] = 0;
    // Per y, the 8 x 8 plane (z, x) transposed in four 4 x 4 blocks
    const __m128 sign = _mm_set1_ps(-0.0f), zero = _mm_setzero_ps();
    for (int y = 0; y < 8; ++y) {
        for (int z0 = 0; z0 < 8; z0 += 4) {
            for (int x0 = 0; x0 < 8; x0 += 4) {
                __m128 r0 = _mm_load_ps(&tmp[z0 + 0][y][x0]), r1 = _mm_load_ps(&tmp[z0 + 1][y][x0]);
                __m128 r2 = _mm_load_ps(&tmp[z0 + 2][y][x0]), r3 = _mm_load_ps(&tmp[z0 + 3][y][x0]);
                _MM_TRANSPOSE4_PS(r0, r1, r2, r3); // now r_k: x0 + k, z0 .. z0 + 3
                __m128 rows[4] = {r0, r1, r2, r3};
                for (int k = 0; k < 4; ++k) {
                    const __m128 on = _mm_cmpgt_ps(_mm_andnot_ps(sign, rows[k]), zero);
                    _mm_storeu_ps(out + (x0 + k) * 64 + y * 8 + z0, _mm_and_ps(rows[k], on));
                    words[x0 + k] |= uint64_t(_mm_movemask_ps(on)) << (y * 8 + z0);
                }
            }
        }
    }
}
#endif

} // namespace

template<typename T>
void copyDenseToGrid(T* values, const std::array<int64_t, 3>& dims, openvdb::FloatGrid& grid,
                     DenseCopy how)
{
    using openvdb::Coord;
    using Leaf = openvdb::FloatTree::LeafNodeType;
    static_assert(Leaf::LOG2DIM == 3, "8^3 leaves: a 64-bit mask word per x slice");
    const openvdb::CoordBBox bbox(Coord(0, 0, 0),
                                  Coord(int(dims[0] - 1), int(dims[1] - 1), int(dims[2] - 1)));
#ifndef __SSE2__
    how = DenseCopy::Library; // (the block transpose is SSE2)
#endif
    if (how == DenseCopy::Library) {
        openvdb::tools::Dense<T, openvdb::tools::LayoutXYZ> dense(bbox, values);
        openvdb::tools::copyFromDense(dense, grid, 0.0f);
        return;
    }
#ifdef __SSE2__
    // The blocks in copyFromDense's order (x slowest, z fastest), each into a leaf, or a
    // tile where the leaf is constant (isConstant, as copyFromDense asks)
    const int64_t nb[3] = {(dims[0] + 7) / 8, (dims[1] + 7) / 8, (dims[2] + 7) / 8};
    struct Block
    {
        std::unique_ptr<Leaf> leaf;
        float value = 0.0f;
        bool activeTile = false;
    };
    std::vector<Block> blocks(size_t(nb[0] * nb[1] * nb[2]));
    auto originOf = [&](size_t b) {
        const int64_t i = int64_t(b);
        return Coord(int(8 * (i / (nb[1] * nb[2]))), int(8 * ((i / nb[2]) % nb[1])), int(8 * (i % nb[2])));
    };
    const size_t rowStride = size_t(dims[0]), sliceStride = size_t(dims[0]) * size_t(dims[1]);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks.size()), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t b = r.begin(); b != r.end(); ++b) {
            const Coord origin = originOf(b);
            const int ex = int(std::min<int64_t>(8, dims[0] - origin.x()));
            const int ey = int(std::min<int64_t>(8, dims[1] - origin.y()));
            const int ez = int(std::min<int64_t>(8, dims[2] - origin.z()));
            // The block's rows as they lie (x fastest), zeros beyond the array: the voxels
            // of a leaf outside the bounding box stay background and off, as copyFromDense
            // leaves them
            alignas(16) float tmp[8][8][8]; // [z][y][x]
            if (ex < 8 || ey < 8 || ez < 8) std::fill(&tmp[0][0][0], &tmp[0][0][0] + 512, 0.0f);
            for (int z = 0; z < ez; ++z) {
                for (int y = 0; y < ey; ++y) {
                    const T* row = values + size_t(origin.z() + z) * sliceStride +
                                   size_t(origin.y() + y) * rowStride + size_t(origin.x());
                    for (int x = 0; x < ex; ++x) tmp[z][y][x] = float(row[x]);
                }
            }
            auto leaf = std::make_unique<Leaf>(origin, 0.0f, false);
            float* buf = leaf->buffer().data(); // [x][y][z]
            uint64_t words[8];                   // word x: bit y * 8 + z
            transposeBlock(tmp, buf, words);
            auto& mask = leaf->getValueMask();
            for (int x = 0; x < 8; ++x) mask.template getWord<uint64_t>(openvdb::Index(x)) = words[x];
            Block& block = blocks[b];
            bool none = true, mixed = false;
            for (int x = 0; x < 8; ++x) {
                none = none && words[x] == 0;
                mixed = mixed || (words[x] != 0 && words[x] != ~uint64_t(0));
            }
            if (none) continue; // every voxel 0 and off: constant, the background (no tile)
            bool state = false;
            if (!mixed && leaf->isConstant(block.value, state, 0.0f)) {
                block.activeTile = state;
            } else {
                block.leaf = std::move(leaf);
            }
        }
    });
    // Into the tree in the blocks' order, then the tiles pruned, as copyFromDense does
    openvdb::tree::ValueAccessor<openvdb::FloatTree> acc(grid.tree());
    for (size_t b = 0; b < blocks.size(); ++b) {
        Block& block = blocks[b];
        if (block.leaf) {
            acc.addLeaf(block.leaf.release());
        } else if (block.activeTile) {
            acc.addTile(1, originOf(b), block.value, true);
        }
    }
    openvdb::tools::pruneTiles(grid.tree(), 0.0f);
#endif
}

#define VDBC_DENSE_TO_GRID(T) \
    template void copyDenseToGrid<T>(T*, const std::array<int64_t, 3>&, openvdb::FloatGrid&, DenseCopy);
VDBC_DENSE_TO_GRID(uint8_t)
VDBC_DENSE_TO_GRID(int8_t)
VDBC_DENSE_TO_GRID(uint16_t)
VDBC_DENSE_TO_GRID(int16_t)
VDBC_DENSE_TO_GRID(uint32_t)
VDBC_DENSE_TO_GRID(int32_t)
VDBC_DENSE_TO_GRID(float)
VDBC_DENSE_TO_GRID(double)
#undef VDBC_DENSE_TO_GRID

} // namespace vdbc::loader
