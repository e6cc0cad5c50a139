/// @file Volume.h
/// @brief The output of the load stage: a float grid placed in world space, plus what the loader
/// learned about it.
///
/// Conventions (docs/METRICS.md, "Coordinate spaces"): an integer index coordinate is a voxel
/// centre; the grid's transform maps index space to world space and is kept exactly as the file
/// gave it. The volume's *domain* is the box spanned by the voxel centres of isBBox, i.e. the
/// union of the trilinear cells [i, i+1]^3 that lie inside the data; rays enter and leave the
/// volume at the faces of that box for every algorithm.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <string>
#include <vector>

namespace vdbc {

struct Volume
{
    openvdb::FloatGrid::Ptr grid;  ///< data as float, background 0 for raw inputs
    openvdb::CoordBBox isBBox;     ///< index-space box of the data's voxel centres (inclusive)
    std::string path;              ///< file it came from
    /// Every file read to make it: path, then a detached data file (NRRD `data file`, MetaImage
    /// ElementDataFile) when there is one. Outputs must spare them (checkInputsSpared).
    std::vector<std::string> files;
    std::string format;            ///< "vdb", "raw", "nrrd" or "mhd"
    std::string gridName;          ///< grid name in a .vdb (empty otherwise)
    std::string sourceType;        ///< voxel type on disk: "u8", "f32", "float", "half", ...
    float minValue = 0.0f;         ///< smallest value over isBBox (finite values only)
    float maxValue = 0.0f;         ///< largest value over isBBox (finite values only)
    uint64_t nonFiniteCount = 0;   ///< NaN/Inf voxels found (and replaced by 0 under --nan zero)
    bool convertedFromLevelSet = false;
};

/// Grow [wsLo, wsHi] to contain the world-space image of the volume's domain (the box of its
/// voxel centres, through the grid's transform: the 8 corners).
inline void expandWorldBounds(const Volume& v, openvdb::Vec3d& wsLo, openvdb::Vec3d& wsHi)
{
    const openvdb::Vec3d a = v.isBBox.min().asVec3d(), b = v.isBBox.max().asVec3d();
    for (int i = 0; i < 8; ++i) {
        const openvdb::Vec3d c((i & 1) ? b[0] : a[0], (i & 2) ? b[1] : a[1], (i & 4) ? b[2] : a[2]);
        const openvdb::Vec3d w = v.grid->transform().indexToWorld(c);
        wsLo = openvdb::math::minComponent(wsLo, w);
        wsHi = openvdb::math::maxComponent(wsHi, w);
    }
}

} // namespace vdbc
