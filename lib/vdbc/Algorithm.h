/// @file Algorithm.h
/// @brief Algorithm specs: the only place where strings become the enums that select a variant
/// of the one ray integrator.
///
/// Grammar: `name[:key=value[,key=value...]]`; ':' and ',' both separate key=value pairs, so
/// `regular:step=0.25:recon=nearest` and `regular:step=0.25,recon=nearest` are the same spec.
/// Every algorithm is a choice of
///   - sampling: where along a ray the samples lie (Sampling),
///   - reconstruction: how a data value is obtained at a sample position (Reconstruction),
/// plus numeric parameters. `vdb_compare list` prints listAlgorithms().
#pragma once

#include <string>
#include <vector>

namespace vdbc {

enum class Sampling {
    Regular,  ///< equal steps along the ray from its entry, plus the exit point
    CellFace  ///< every crossing of an index-space integer plane (trilinear cell face)
};

enum class Reconstruction {
    Nearest,  ///< value of the nearest voxel centre (tools::PointSampler)
    Trilinear ///< trilinear inside the cell of eight voxel centres (tools::BoxSampler)
};

const char* samplingName(Sampling s);
const char* reconstructionName(Reconstruction r);

struct AlgorithmSpec
{
    std::string name = "regular";  ///< algorithm name as listed by listAlgorithms()
    Sampling sampling = Sampling::Regular;
    Reconstruction recon = Reconstruction::Trilinear;
    double step = 0.5;             ///< regular sampling: step in voxels (index units)

    /// The fully resolved spec, every key with its value: parses back to the same spec.
    std::string canonical() const;
};

/// @throw UsageError naming the bad name, key or value and listing the valid ones.
AlgorithmSpec parseAlgorithmSpec(const std::string& text);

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
