/// @file GridIO.h
/// @brief Metric images and hit locations as OpenVDB grids (metrics.vdb).
///
/// A metric image becomes a 2D FloatGrid: pixel (x, y) is voxel (x, height-1-y, 0), so that
/// +y is up as in any VDB viewer; only pixels whose mask is non-zero are active (a ray that met
/// the volume). Grid transform: unit voxel size, identity. The grid's name is the channel name
/// with '.' replaced by '_' ("A_tau0_volDist"); its class is GRID_UNKNOWN and its string
/// metadata "vdbc_channel" holds the original channel name. Background 0: inactive voxels read 0.
/// A hit grid counts, per voxel of a volume's index space, the rays that reached a threshold
/// there (hitCountGrid()).
#pragma once

#include "vdbc/core/Image.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace vdbc {

/// @param mask width*height bytes, non-zero = active; may be empty (all active).
/// @throw std::invalid_argument if channel or mask sizes do not match width*height.
openvdb::FloatGrid::Ptr imageToGrid(const Channel& channel, int width, int height,
                                    const std::vector<uint8_t>& mask);

/// The same grid as imageToGrid(), but its tree exists only while the grid is written:
/// io::File builds it (when it takes the grid's statistics or writes its topology) and it is
/// released once the grid's voxels are written. metrics.vdb holds dozens of metric images;
/// 2D grids in 8^3 leaves take about 8x the memory of the image, so written this way the
/// peak is one grid, not all of them. @a channel and @a mask must outlive the grid.
/// @throw std::invalid_argument as imageToGrid().
openvdb::GridBase::Ptr lazyImageGrid(const Channel& channel, int width, int height,
                                     std::shared_ptr<const std::vector<uint8_t>> mask);

/// The hit grid of one threshold: in the index space of @a transform (the volume's), each
/// voxel of @a voxels (SideResult::hitVoxels, one entry per ray) active with the number of
/// times it occurs; background 0. Named @a name ("A_tau0_hits"), no other metadata.
openvdb::FloatGrid::Ptr hitCountGrid(const std::vector<openvdb::Coord>& voxels,
                                     const openvdb::math::Transform& transform,
                                     const std::string& name);

/// The same grid as hitCountGrid(), built only while it is written (as lazyImageGrid()): the
/// counting happens in the write, and the peak is one grid. @a voxels must outlive the grid.
openvdb::GridBase::Ptr lazyHitCountGrid(const std::vector<openvdb::Coord>& voxels,
                                        const openvdb::math::Transform& transform,
                                        const std::string& name);

/// What a hit grid of metrics.vdb means, as its metadata says it (vdb_print -l shows it).
struct HitGridInfo
{
    std::string side;      ///< "A", "B", or "B-A" for the difference grid
    int thresholdIndex = 0; ///< i of tau<i>
    double threshold = 0.0; ///< the value of tau_i
};

/// The hit grid of one side and threshold, as metrics.vdb holds it (built while written, as
/// lazyHitCountGrid()): named "<side>_tau<i>_hits", class GRID_FOG_VOLUME (a density of rays:
/// every active voxel holds the number >= 1 of rays whose opacity reached tau_i there),
/// metadata vdbc_side (string), vdbc_metric = "tau<i>.hits" (string), vdbc_threshold (float),
/// vdbc_threshold_index (int), vdbc_unit = "rays" (string), vdbc_description (a sentence).
openvdb::GridBase::Ptr lazyHitGrid(const std::vector<openvdb::Coord>& voxels,
                                   const openvdb::math::Transform& transform,
                                   const HitGridInfo& info);

/// Where the two sides' hits differ, in @a transformA's index space: each voxel's value is
/// (rays of B) - (rays of A) that reached tau_i there, active only where that is non-zero
/// (background 0). B's voxels are mapped through world space (voxel centre, rounded to the
/// nearest voxel of A) when the transforms differ. Named "diff_tau<i>_hits", class
/// GRID_UNKNOWN (signed counts are no fog density), metadata as lazyHitGrid() with
/// vdbc_side "B-A". Built while written; the lists must outlive the grid.
openvdb::GridBase::Ptr lazyHitDiffGrid(const std::vector<openvdb::Coord>& voxelsA,
                                       const openvdb::math::Transform& transformA,
                                       const std::vector<openvdb::Coord>& voxelsB,
                                       const openvdb::math::Transform& transformB,
                                       int thresholdIndex, double threshold);

/// How writeVdb() encodes FloatGrids' leaf buffers: Parallel, on every TBB worker
/// (io/LeafBufferWriter.h), or Serial, by io::File alone. The files' bytes are the same (but
/// for the random UUID of every .vdb header).
enum class LeafBuffers { Parallel, Serial };

/// Write @a grids with @a fileMetadata atomically (TempFile), with OpenVDB's io::File::write
/// (lazy grids build their trees while written). The grids must not change meanwhile.
/// @throw OutputError naming the file (nothing is left behind; an earlier file is kept).
void writeVdb(const std::string& path, const openvdb::GridPtrVec& grids,
              const openvdb::MetaMap& fileMetadata, LeafBuffers leafBuffers = LeafBuffers::Parallel);

} // namespace vdbc
