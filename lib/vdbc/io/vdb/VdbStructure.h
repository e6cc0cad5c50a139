/// @file VdbStructure.h
/// @brief The structure of a .vdb file, checked with bounded reads before OpenVDB reads it.
///
/// OpenVDB's readers trust every count and length in a file: a string length, a metadata size,
/// a root node's tile and child counts, a node's child mask, a compressed chunk's size are used
/// to allocate or to loop before anything checks them against the bytes the file holds, so one
/// mutated byte can make it allocate without bound, read past a buffer or fail an assertion.
/// Here every such field is read from the file's bytes (memory-mapped, never past its end) and
/// checked against the bytes left and against what OpenVDB's writer produces (file format
/// versions 222 to 224, OpenVDB 3 on), in the order OpenVDB reads them:
///
/// - readVdbStructure(): the header, the file metadata, every grid descriptor (names, type,
///   stream positions inside the file and each grid's record following the previous one), and
///   every grid's compression flags, metadata and transform (what io::File::open and
///   readGridMetadata read). A file without grid offsets (written to a stream) is read whole by
///   io::File::open, so there every grid's topology and leaf buffers are checked too.
/// - checkVdbGridData(): one grid's topology (root tiles and children in OpenVDB's order, node
///   masks, the internal nodes' compressed values) and its leaf buffers (each leaf's record
///   exactly as long as OpenVDB's reader takes it, its value mask equal to the topology's, the
///   last one ending at the grid's end): what io::File::readGrid and the leaf loads read.
///
/// After both, every allocation OpenVDB makes while reading the grid is bounded by a fixed
/// multiple of the file's size, and every read stays inside the record it belongs to. A file
/// that fails is refused with an InputError naming the file, the grid, the field and the byte.
#pragma once

#include "vdbc/core/Exceptions.h"

#include <cstdint>
#include <string>
#include <vector>

namespace vdbc {

/// "'PATH' is not a readable OpenVDB file (WHY)": every refusal of a .vdb's structure or data
InputError notReadableVdb(const std::string& path, const std::string& why);

/// One grid of a .vdb as its descriptor (io::GridDescriptor) and record give it.
struct VdbGridPlace
{
    std::string name;        ///< "name", or "name[N]" for repeated names (as --grid takes it)
    std::string uniqueName;  ///< the descriptor's unique name (instance parents refer to it)
    std::string type;        ///< the grid type without the half-float suffix ("Tree_float_5_4_3")
    std::string parent;      ///< the instance parent's unique name; empty if not an instance
    bool half = false;       ///< floating-point values saved as 16-bit halves
    int64_t gridPos = 0;     ///< start of the grid's record: its compression flags
    int64_t blockPos = 0;    ///< start of its leaf buffers (the end of its topology)
    int64_t endPos = 0;      ///< end of its record
    int64_t topologyPos = 0; ///< start of its topology (the end of its transform)
    uint32_t compression = 0; ///< its io::COMPRESS_* flags
    bool instance() const { return !parent.empty(); }
};

/// A .vdb's versions and its grids in file order (empty for a file without grid offsets).
struct VdbDirectory
{
    uint32_t fileVersion = 0;
    uint32_t libraryMajor = 0, libraryMinor = 0;
    bool hasGridOffsets = true;
    std::vector<VdbGridPlace> grids;

    const VdbGridPlace* find(const std::string& name) const;
};

/// The checks of the header, the file metadata, the grid descriptors and every grid's
/// metadata and transform (and, in a file without grid offsets, everything).
/// @throw InputError naming @a path and what is wrong where.
VdbDirectory readVdbStructure(const std::string& path);

/// The checks of @a place's topology and leaf buffers (for an instance: its parent's, which
/// OpenVDB reads in its stead). @a place must come from readVdbStructure(@a path) as @a dir.
/// Grid types other than the scalar trees vdb_compare reads (float, double, int32, int64 with
/// OpenVDB's 5-4-3 configuration) are refused. An instance whose parent is missing or an
/// instance itself is not checked further (OpenVDB refuses it or reads it without a tree).
/// @throw InputError naming @a path, the grid and what is wrong where.
void checkVdbGridData(const std::string& path, const VdbDirectory& dir, const VdbGridPlace& place);

} // namespace vdbc
