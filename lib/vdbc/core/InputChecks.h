/// @file InputChecks.h
/// @brief Checks every loader and parser applies to what it reads: regular files only, capped
/// text reads, voxel geometry in the supported range, and bytes echoed into messages cut and
/// escaped.
///
/// Every function throws InputError with a message naming the file (and the field) at fault;
/// none allocates in proportion to a size it has not checked first.
#pragma once

#include <array>
#include <cstdint>
#include <string>

namespace vdbc {

/// The supported voxel geometry (README "Bad input"). Per axis, the voxel size s must lie in
/// [kMinVoxelSize, kMaxVoxelSize] world units, and the origin o (world position of voxel 0)
/// must satisfy |o| <= kMaxOrigin and |o| <= kMaxOriginInVoxels * s.
///
/// Derivation: an index box holds at most 2^31 voxels per axis, so the world extent is at most
/// 2^31 * 1e9 + 1e15 < 2.2e18 world units. Every distance the renderer and the metrics form
/// (ray times, entry/exit distances, squared lengths in double, distances stored as float)
/// then stays below 5e36 < FLT_MAX (3.4e38), so no distance metric overflows to infinity, and
/// the extent times 2^60 stays finite in double. The origin bound in voxels keeps an index
/// position computed from a world position exact to 2^-12 voxels (double has 52 fraction bits,
/// 2^52 / 2^40 = 2^12), so that ray-box clipping and the block walk never see a stalled time.
constexpr double kMinVoxelSize = 1e-9;
constexpr double kMaxVoxelSize = 1e9;
constexpr double kMaxOrigin = 1e15;
constexpr double kMaxOriginInVoxels = 1099511627776.0; // 2^40

/// Why @a spacing and @a origin are outside the supported geometry ("voxel size ... is outside
/// ..."), or an empty string if they are inside it.
std::string voxelGeometryProblem(const std::array<double, 3>& spacing,
                                 const std::array<double, 3>& origin);

/// @throw InputError "WHERE: FIELD: PROBLEM" (voxelGeometryProblem)" unless every spacing and origin component is finite
/// and inside the ranges above. @a where names the file (and grid), @a field the header field
/// or option the values came from (e.g. "'x.nhdr' field 'spacings'").
void checkVoxelGeometry(const std::string& where, const std::string& field,
                        const std::array<double, 3>& spacing, const std::array<double, 3>& origin);

/// @throw InputError unless @a path names a regular file this process can open for reading:
/// missing, a symlink loop, a folder, a FIFO, a socket or a device (/dev/zero) is refused with
/// a message that says which. @a role, if not empty, says why the file is read ("--tf").
void checkRegularFile(const std::string& path, const std::string& role = std::string());

/// Largest text file readTextFile() reads by default: 16 MiB (a transfer function or a config
/// file is a few kilobytes).
constexpr uint64_t kMaxTextFileBytes = uint64_t(16) << 20;

/// The whole of the regular file @a path (checkRegularFile), refused above @a maxBytes.
std::string readTextFile(const std::string& path, const std::string& role,
                         uint64_t maxBytes = kMaxTextFileBytes);

/// @a text for a message: at most @a maxBytes bytes of it (then "... (N bytes)"), with control
/// and non-ASCII bytes written as \xHH, so that a binary or very long input line never reaches
/// a terminal raw.
std::string escapeForMessage(const std::string& text, size_t maxBytes = 80);

} // namespace vdbc
