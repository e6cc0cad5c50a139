/// @file VolumeLoader.h
/// @brief Stage 1, load: a file (.vdb, raw array, NRRD or MetaImage) -> Volume.
///
/// Format by file name: ".vdb" is OpenVDB; ".nrrd" and ".nhdr" are NRRD (attached or detached
/// data; encodings raw and gzip); ".mhd" and ".mha" are MetaImage; anything else is a headerless
/// raw array and needs RawLayout (x fastest, then y, then z).
///
/// .vdb: the grid named LoadOptions::gridName, or the first scalar grid in file order (float,
/// double, int32, int64; half-on-disk float grids read as float). Only that grid is read.
/// Non-float grids are converted to float with the same topology, transform and background.
/// A level set (grid class) is refused unless LevelSetPolicy::Fog, which converts it with
/// tools::sdfToFogVolume. Non-linear transforms and truncated files are refused.
///
/// Raw and header formats: every voxel of the array becomes a voxel of a float grid with
/// background 0 (zero voxels are inactive, which changes no sampled value); the transform is
/// a scale by the spacing, plus the header's origin when there is one; isBBox is the array's
/// full index box [0, dims-1], whatever its values.
///
/// Non-finite voxels are counted; NanPolicy::Error refuses them (the message gives the count),
/// NanPolicy::Zero replaces them with 0. A volume whose every voxel is background is refused.
///
/// Array sizes are checked before anything is allocated: dims must be positive, their byte count
/// must fit in 64 bits and the voxel count must not exceed LoadOptions::maxVoxels; the file size
/// must match the layout exactly.
///
/// @throw InputError with a message naming the file and the problem (see README "Bad input");
/// UsageError for a RawLayout whose spacing is not positive and finite.
#pragma once

#include "vdbc/core/Volume.h"

#include <array>
#include <cstdint>
#include <optional>
#include <string>

namespace vdbc {

enum class ScalarType { U8, I8, U16, I16, U32, I32, F32, F64 };
enum class Endian { Little, Big };
enum class NanPolicy { Error, Zero };
enum class LevelSetPolicy { Refuse, Fog };

/// "u8" -> ScalarType::U8 etc.; @throw UsageError listing the valid names.
ScalarType parseScalarType(const std::string& name);
const char* scalarTypeName(ScalarType t);
size_t scalarTypeSize(ScalarType t);

struct RawLayout
{
    std::array<int64_t, 3> dims{0, 0, 0};
    ScalarType type = ScalarType::U8;
    Endian endian = Endian::Little;
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    uint64_t offset = 0; ///< bytes to skip at the start of the file
};

struct LoadOptions
{
    std::string gridName;             ///< .vdb only; empty = first scalar grid
    std::optional<RawLayout> raw;     ///< required for headerless raw files
    NanPolicy nan = NanPolicy::Error;
    LevelSetPolicy levelSet = LevelSetPolicy::Refuse;
    /// Largest voxel count accepted before allocating (default: what fits in half the
    /// machine's physical memory as float grid data).
    uint64_t maxVoxels = 0;
    /// Largest memory a raw, NRRD or MetaImage read may need (the samples, the file's bytes when
    /// read whole, the decompressed bytes with the byte skip, the float grid), checked before
    /// allocating; 0: defaultMaxMemoryBytes() (MemoryBudget.h).
    uint64_t maxMemory = 0;
};

/// Load @a path. Calls openvdb::initialize() itself.
Volume loadVolume(const std::string& path, const LoadOptions& options);

/// Build a Volume from a dense x-fastest float array (used by the raw readers, the generators
/// and the tests). @a values has dims[0]*dims[1]*dims[2] entries; non-finite values are handled
/// per @a nan. The transform scales by @a spacing and translates by @a origin.
Volume volumeFromDense(const float* values, const std::array<int64_t, 3>& dims,
                       const std::array<double, 3>& spacing, const std::array<double, 3>& origin,
                       NanPolicy nan, const std::string& path, const std::string& format,
                       const std::string& sourceType);

} // namespace vdbc
