/// @file Algorithm.h
/// @brief Algorithm specs: the only place where strings become the enums that select a variant
/// of the one ray integrator.
///
/// Kim & Pang's Table 4.1 expresses DVR algorithms as one ray caster with three choices; each
/// row is a named preset here, and every choice can be overridden by a key:
///
/// | name         | data model (recon)      | value  | sampling                         |
/// |--------------|-------------------------|--------|----------------------------------|
/// | `regular`    | trilinear cell          | data   | regular steps                    |
/// | `cellface`   | trilinear cell          | data   | cell faces                       |
/// | `texture`    | trilinear cell          | colour | view-aligned slices (3D texture) |
/// | `shearwarp`  | trilinear (bilinear in the slice) | colour | slices of one volume axis |
/// | `projection` | polygon approximation (triangle) | colour | cell faces              |
/// | `splat`      | voxel with a distance function   | colour | irregular (closest approach) |
/// | `ref`        | trilinear cell          | data   | exact: adaptive Gauss-Kronrod per smooth piece |
/// | `preint`     | trilinear cell, linear per segment | data | regular steps, pre-integrated segments |
/// | `adaptive`   | trilinear cell          | data   | cell faces, subdivided per cell by a bound |
///
/// Grammar: `name[:key=value[,key=value...]]`; ':' and ',' both separate key=value pairs, so
/// `regular:step=0.25:recon=nearest` and `regular:step=0.25,recon=nearest` are the same spec.
/// `step=0.5:units=world` (regular, texture) makes the step a world length: along the ray for
/// regular, along the view direction for texture; the canonical spec shows `units=world` only
/// then.
/// `vdb_compare list` prints listAlgorithms().
#pragma once

#include <string>
#include <vector>

namespace vdbc {

enum class Sampling {
    Regular,    ///< equal steps along the ray from its entry, plus the exit point
    CellFace,   ///< every crossing of an index-space integer plane (trilinear cell face)
    ViewSlices, ///< intersections with view-aligned planes (3D-texture slicing)
    AxisSlices, ///< crossings of the integer planes of one volume axis (shear-warp)
    Splat,      ///< closest approach to every voxel whose kernel the ray crosses
    Exact,      ///< `ref`: no samples; the model integrated piece by piece (ExactIntegrator.h)
    PreIntegrated, ///< `preint`: regular steps, segments from a pre-integration table
    Adaptive    ///< `adaptive`: cell faces plus a per-cell count of segments from a bound
};

enum class Reconstruction {
    Nearest,   ///< value of the nearest voxel centre (tools::PointSampler)
    Trilinear, ///< trilinear inside the cell of eight voxel centres (tools::BoxSampler)
    Quadratic, ///< triquadratic, 27 voxels (tools::QuadraticSampler)
    Cubic,     ///< tricubic Catmull-Rom, 64 voxels (interpolating, C1)
    Triangle   ///< polygon approximation on cell faces: barycentric on a face triangle
};

enum class ValueInterp { Data, Color };

/// What `step` counts: each side's own voxels (index units, the default) or world lengths, so
/// that two volumes of different voxel sizes take samples at the same world spacing.
enum class StepUnits { Voxels, World };

const char* samplingName(Sampling s);
const char* reconstructionName(Reconstruction r);

struct AlgorithmSpec
{
    std::string name = "regular";  ///< algorithm name as listed by listAlgorithms()
    Sampling sampling = Sampling::Regular;
    Reconstruction recon = Reconstruction::Trilinear;
    ValueInterp value = ValueInterp::Data;
    bool opacityWeighted = true;   ///< colour interpolation: interpolate a*rgb and a
    double step = 0.5;             ///< regular: step in voxels; texture: slice spacing in voxels
    StepUnits stepUnits = StepUnits::Voxels; ///< `units=world`: step is a world length instead
    double radius = 2.0;           ///< splat: kernel radius in voxels
    double sigma = 0.8;            ///< splat: Gaussian standard deviation in voxels
    double tol = 1e-10;            ///< ref: absolute tolerance in opacity (and each channel) per ray
    double err = 0.01;             ///< adaptive: classified change per opacity unit per segment

    /// The fully resolved spec, every key with its value (but units, shown only when world):
    /// parses back to the same spec.
    std::string canonical() const;

    /// "voxels" or "world": what step counts (for the log and the summary)
    const char* stepUnitsName() const { return stepUnits == StepUnits::World ? "world" : "voxels"; }
};

/// @throw UsageError naming the bad name, key or value and listing the valid ones.
AlgorithmSpec parseAlgorithmSpec(const std::string& text);

/// What `step` means for a side whose smallest voxel edge is @a voxelSize (world units), for the
/// log: "step 0.5 voxels = 0.25 world units" or "step 0.25 world units = 0.5 voxels"; "" when
/// the spec has no step (cellface, shearwarp, projection, splat).
std::string stepDescription(const AlgorithmSpec& spec, double voxelSize);

struct AlgorithmKey
{
    std::string key;
    std::string defaultValue;
    std::string help;
};

struct AlgorithmInfo
{
    std::string name;
    std::string description;
    std::vector<AlgorithmKey> keys;
};

std::vector<AlgorithmInfo> listAlgorithms();

} // namespace vdbc
