/// @file DiffGate.h
/// @brief diff's options of the gates on |d| per voxel, evaluated by the project's gate engine
/// (compare/Gates.h) from the counts diffGrids takes.
///
/// Two gates with idiff's rules: a voxel of the union *fails* when |d| > fail and *warns* when
/// |d| > warn. A grid fails when more than failPercent % of its union voxels fail or when
/// max |d| > hardFail; otherwise it warns when more than warnPercent % of them warn (exactly
/// P % is not more). A grid in one file only, or of different value types on the two sides,
/// fails (DiffJob). The run's level is the worst grid's. Exit codes as idiff's: 0 pass,
/// 1 warning, 2 failure.
#pragma once

#include "vdbc/compare/Gates.h"
#include "vdbc/diff/GridDiff.h"

#include <limits>
#include <string>
#include <vector>

namespace vdbc {

struct DiffGateOptions
{
    double fail = 1e-6;
    double warn = 1e-6;
    double failPercent = 0.0;
    double warnPercent = 0.0;
    double hardFail = std::numeric_limits<double>::infinity();

    /// The failure gate (fail, failPercent, hardFail), then the warning gate (warn, warnPercent).
    /// @throw UsageError naming the option when a threshold is negative or NaN or a percentage
    /// lies outside [0, 100].
    std::vector<Gate> gates() const;
};

struct GridGateOutcome
{
    GateLevel level = GateLevel::Pass;
    std::string reason;                 ///< one line; empty when the grid passes
};

/// The level of a compared grid under @a gates (DiffGateOptions::gates()): gates[i] reads
/// r.countAbove[i] of the r.d.count union voxels and max |d| = r.d.maxAbs. The reason names the
/// option that tripped: "max |d| M > --hardfail H", "N of T voxels have |d| > --fail F
/// (allowed: P %)", or the same with --warn.
GridGateOutcome gateGrid(const std::vector<Gate>& gates, const GridDiffResult& r);

const char* diffLevelName(GateLevel level); ///< "pass", "warn", "fail"

} // namespace vdbc
