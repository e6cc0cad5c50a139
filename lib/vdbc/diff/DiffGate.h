/// @file DiffGate.h
/// @brief Pass / warn / fail of a grid diff on |d|, with idiff's rules and exit codes.
///
/// This is diff's own minimal gate, kept apart so that the project's gating engine (issue 31,
/// compare/Gates.*) can replace it: a voxel of the union *fails* when |d| > fail and *warns* when
/// |d| > warn. A grid fails when more than failPercent % of its union voxels fail or when
/// max |d| > hardFail; otherwise it warns when more than warnPercent % of them warn. A grid in
/// one file only, or of different value types on the two sides, fails. The run's level is the
/// worst grid's. Exit codes as idiff's: 0 pass, 1 warning, 2 failure.
#pragma once

#include <cstdint>
#include <limits>
#include <string>

namespace vdbc {

struct DiffGate
{
    double fail = 1e-6;
    double warn = 1e-6;
    double failPercent = 0.0;
    double warnPercent = 0.0;
    double hardFail = std::numeric_limits<double>::infinity();

    /// @throw UsageError naming the option when a threshold is negative or NaN or a percentage
    /// lies outside [0, 100].
    void validate() const;
};

enum class DiffLevel { Pass = 0, Warn = 1, Fail = 2 };

const char* diffLevelName(DiffLevel level); ///< "pass", "warn", "fail"

struct GateOutcome
{
    DiffLevel level = DiffLevel::Pass;
    std::string reason;                 ///< one line; empty when the grid passes
};

/// @param total union voxels; @param failing voxels with |d| > fail; @param warning |d| > warn
GateOutcome evaluateGate(const DiffGate& gate, uint64_t total, uint64_t failing, uint64_t warning,
                         double maxAbs);

} // namespace vdbc
