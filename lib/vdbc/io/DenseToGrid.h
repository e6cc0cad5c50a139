// Dense samples into an OpenVDB float grid: the loaders' one conversion of an array.
#pragma once

#include <openvdb/openvdb.h>

#include <array>
#include <cstdint>

namespace vdbc::loader {

/// How copyDenseToGrid builds the tree.
enum class DenseCopy {
    Leaves,  ///< each 8^3 block straight into a leaf, on every core (the default; builds
             ///< without SSE2 take Library)
    Library  ///< openvdb::tools::copyFromDense (the reference both must agree with)
};

/// Samples @a values, x fastest (array[z][y][x] of @a dims, voxel (0,0,0) first), into the
/// empty tree of @a grid (background 0): exactly the tree openvdb::tools::copyFromDense builds
/// from a Dense<T, LayoutXYZ> over [0, dims - 1] with tolerance 0. A voxel is active where
/// float(value) is not 0 and holds float(value); the others hold 0 and are inactive; blocks
/// whose voxels are one value and one state are tiles, and constant tiles are pruned
/// (tools::pruneTiles). Defined for uint8/int8/uint16/int16/uint32/int32/float/double.
template<typename T>
void copyDenseToGrid(T* values, const std::array<int64_t, 3>& dims, openvdb::FloatGrid& grid,
                     DenseCopy how = DenseCopy::Leaves);

} // namespace vdbc::loader
