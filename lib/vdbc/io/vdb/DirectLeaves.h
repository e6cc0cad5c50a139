/// @file DirectLeaves.h
/// @brief The project's decoder of .vdb leaf buffers (LoadOptions::VdbLeaves::Direct), beside
/// OpenVDB's own eager read (VdbLeaves::OpenVdb), which gives the same grid (tests).
#pragma once

#include "vdbc/io/vdb/VdbStructure.h"

#include <openvdb/openvdb.h>

#include <cstddef>
#include <string>

namespace vdbc {

/// The grid types read from a .vdb (then converted to float).
using VdbScalarGrids = openvdb::TypeList<openvdb::FloatGrid, openvdb::DoubleGrid, openvdb::Int32Grid,
                                         openvdb::Int64Grid>;

/// Decode every leaf buffer of @a grid (one of VdbScalarGrids), just read with delayed loading (topology only, each
/// leaf's values out of core), straight from the file's bytes, on every core. Returns the
/// number of leaves it decoded (all of them, or none if they are not out of core).
///
/// OpenVDB loads an out-of-core leaf through io::MappedFile::createBuffer(), which checks the
/// file's modification time (a stat() system call) and allocates a stream buffer, for every
/// leaf: 17.6 k stat() calls for embryo, 47.9 k for the blob scene of docs/BENCHMARKS.md. Here
/// the leaf records that checkVdbGridData() found and checked (@a records: where each starts,
/// in leaf order) are decoded in parallel, each through decodeLeafValues() on a stream set up
/// as OpenVDB sets it for that grid (file and library version, the grid's compression flags,
/// background, half floats): OpenVDB's reading of the record and its decompression on the same
/// bytes, so the same values (tests: every value against OpenVDB's eager read).
///
/// Every leaf is decoded here, or an InputError thrown: OpenVDB's own delayed load of a leaf
/// leaves the leaf's buffer corrupt when its decompression throws (a damaged zip or Blosc
/// chunk), and the tree's destructor then frees a wild pointer. @a records are the leaf
/// records of the tree the grid holds (an instance's: its parent's).
size_t readLeavesDirect(openvdb::GridBase& grid, const std::string& path, const VdbDirectory& dir,
                        const VdbLeafRecords& records);

} // namespace vdbc
