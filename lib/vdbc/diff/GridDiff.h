/// @file GridDiff.h
/// @brief Voxel-level comparison of two grids of one value type: what changed, where, by how much.
///
/// Voxels are compared by index coordinate (the transforms are compared and reported, never used
/// to resample). d = B(ijk) - A(ijk) with each side's *stored* value (an inactive voxel has one
/// too: a leaf's inactive value, a tile's value or the background); for vectors |d| = |B - A|.
/// Sets, counted in voxels:
///   both        active in A and in B
///   onlyA/onlyB active on one side only (the other side's stored value enters d)
///   union       both + onlyA + onlyB: the statistics of |d| (mean, RMS, max, histogram, gate
///               counts) are taken over it
///   valueDiffers  voxels of `both` with |d| > absTol + relTol * max(|a|, |b|) (|.| the
///               magnitude for vectors, 0/1 for bool); with both tolerances 0, any change
///   inactiveDiffers  voxels inactive on both sides, inside a leaf of either side, whose stored
///               values differ (bitwise; +0 and -0 are equal); inactive *tiles* whose values differ
///               (and are not both the background) are counted as tiles in inactiveTilesDiffer
/// The region outside both trees holds each side's background: a background change is reported
/// as such, never counted in voxels.
///
/// Speed: both trees are walked node by node together (same tree configuration: OpenVDB's
/// standard 5-4-3 trees); a pair of leaves whose value masks and value buffers are bytewise
/// equal is counted by popcount and a pass over its active values (value range), without any
/// voxel lookup; a leaf facing an inactive tile (one side only) is counted by popcount; tiles
/// are compared as tiles; only the other leaves are compared voxel by voxel, by offset within
/// the leaf (no accessor; float leaves with equal masks in SIMD lanes, the sums in offset order).
/// The leaves run in parallel (TBB, deterministic reduction: the same inputs give the same
/// numbers, bit for bit, whatever the thread count). Both grids are read once: the histogram's
/// bins (which need the global max |d|) are found afterwards from the difference leaves' float
/// values, and from both sides again only for a voxel whose float(|d|) equals the float of a bin
/// start (rounding is monotone, so any other float decides the bin of the double |d|). Value range: NaN values never enter it; a
/// zero minimum or maximum has the sign of the first such zero in walk order.
#pragma once

#include <openvdb/openvdb.h>

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace vdbc {

/// Wall-clock seconds of diffGrids' phases (see GridDiffOptions::phases)
struct DiffPhaseTimes
{
    double setup = 0.0;     ///< counts of active voxels and leaves, metadata, output grids created
    double walk = 0.0;      ///< the serial node walk (tiles compared, leaf pairs collected)
    double leaves = 0.0;    ///< pass 1: the leaf pairs in parallel (counts, moments, output leaves)
    /// pass 2: the histogram of |d| from pass 1's difference leaves (the grids are not read again
    /// but at voxels whose float difference does not decide the bin)
    double histogram = 0.0;
    double assembly = 0.0;  ///< output leaves put into the mask and difference grids
    double total = 0.0;
};

struct GridDiffOptions
{
    double absTol = 0.0;
    double relTol = 0.0;
    int histogramBins = 64;            ///< bins of |d| over [0, max |d|]
    /// Voxels of the union with |d| > t are counted for each t (GridDiffResult::countAbove):
    /// the gates' fail and warn thresholds.
    std::vector<double> thresholds;
    /// fill GridDiffGrids (mask and difference grids); without, the difference leaves are still
    /// made (the histogram reads them) and freed before diffGrids returns
    bool buildGrids = true;
    DiffPhaseTimes* phases = nullptr;  ///< when set, receives the phases' times (benchmarks)
};

/// Statistics of a quantity over a set of voxels (count 0: every other field 0).
struct DiffStats
{
    uint64_t count = 0;
    double maxAbs = 0.0;               ///< largest |x|; on ties the first voxel of the walk
    openvdb::Coord maxIjk{0};
    openvdb::Vec3d maxWorld{0.0};      ///< maxIjk through A's transform (B's for a B-only grid)
    double mean = 0.0;                 ///< mean of x (signed; scalars only, else of |x|)
    double meanAbs = 0.0;
    double rms = 0.0;
};

struct MetadataDiff
{
    std::string key;
    std::string a;                     ///< "" when absent on that side
    std::string b;
};

struct GridDiffResult
{
    std::string name;                  ///< A's grid name (B's if the grid is only in B)
    std::string nameB;                 ///< B's grid name (differs from name with --grid-b)
    bool inA = false, inB = false;
    std::string typeA, typeB;          ///< OpenVDB type names ("float", "vec3s", "mask", ...)
    bool compared = false;             ///< false: one side missing or the value types differ
    std::string note;                  ///< why not compared, or what to know about the numbers

    std::string classA, classB;        ///< "fog volume", "level set", "staggered", "unknown"
    bool transformDiffers = false;     ///< math::Transform::operator!=
    openvdb::Vec3d voxelSizeA{0.0}, voxelSizeB{0.0};
    std::vector<MetadataDiff> metadata; ///< keys whose values differ (file_* and class left out)
    std::string backgroundA, backgroundB;
    bool backgroundDiffers = false;

    uint64_t activeA = 0, activeB = 0, both = 0, onlyA = 0, onlyB = 0;
    uint64_t valueDiffers = 0, inactiveDiffers = 0, inactiveTilesDiffer = 0;
    uint64_t leavesA = 0, leavesB = 0;
    uint64_t leavesIdentical = 0;      ///< leaf pairs found equal by mask and buffer alone

    DiffStats d;                       ///< |d| (signed mean for scalars) over the union
    double valueMin = 0.0, valueMax = 0.0; ///< active values of both sides (magnitudes: vectors)
    double valueRange = 0.0;           ///< max - min (scalars), max |v| (vectors), 1 (bool)
    /// 20 log10(valueRange / RMS(d)); +inf when RMS is 0, else NaN when the range is 0
    double psnr = std::numeric_limits<double>::quiet_NaN();
    double histogramMax = 0.0;         ///< bin k holds |d| in [k w, (k+1) w), w = max/bins;
    std::vector<uint64_t> histogram;   ///< the last bin also holds |d| == max
    std::vector<uint64_t> countAbove;  ///< one per GridDiffOptions::thresholds

    bool isVector = false;
    DiffStats angleDeg;                ///< vectors: angle between A and B (both active, both non-zero)

    bool isLevelSet = false;           ///< either side has class level set
    DiffStats sdfVoxels;               ///< level sets: d / voxel size of A, voxels of `both`
    /// level sets: |d| in world units at voxels of `both` within one voxel of A's zero surface
    /// (|a| <= voxel size): how far the surface moved there
    DiffStats surfaceDisplacement;
};

/// Grids of a diff, in A's transform (B's when only B has the grid); any of them may be empty.
struct GridDiffGrids
{
    openvdb::MaskGrid::Ptr onlyA, onlyB, valueDiffers;
    /// B - A as float (|B - A| for vectors, B - A in {-1, 0, 1} for bool/mask): active where the
    /// union has d != 0; background 0, class unknown (a level set's difference is no level set)
    openvdb::FloatGrid::Ptr difference;
};

/// Compare @a a and @a b (either may be null: the grid is reported as missing on that side).
/// @a grids receives the mask and difference grids when options.buildGrids (may be null).
GridDiffResult diffGrids(const openvdb::GridBase::ConstPtr& a, const openvdb::GridBase::ConstPtr& b,
                         const GridDiffOptions& options, GridDiffGrids* grids);

} // namespace vdbc
