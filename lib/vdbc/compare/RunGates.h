/// @file RunGates.h
/// @brief The gates of a compare run over its channels (Gates.h's engine on the images of
/// both sides), with the world position of the τ point of each gate's worst pixel.
///
/// What each gate reads, from the very planes written to compare.exr:
///   "image"          R, G, B, A of both sides, |diff.R| ... |diff.A| (idiff's comparison)
///   a side metric    A.<name>, B.<name> and |diff.<name>| (NaN on one side only: over)
///   vec.<metric>     the sample-vector metric's value itself (NaN where undefined: no value)
/// so the worst pixel named is the worst pixel of that channel in the EXR.
#pragma once

#include "vdbc/compare/Gates.h"
#include "vdbc/core/Image.h"
#include "vdbc/scene/Camera.h"

#include <optional>
#include <string>
#include <vector>

namespace vdbc {

struct RunGateResult
{
    GateResult result;
    /// The τ threshold whose point is located: i for a gate on "tau<i>.*", else 0; -1 when the
    /// run has no tau channels
    int tau = -1;
    /// World position of the worst pixel's ray at its τ point, per side (none: no worst pixel,
    /// no tau channels, or that side's ray did not reach τ)
    std::optional<Vec3d> worldA, worldB;
};

/// The names a metric gate may read in this run: every side channel name (@a sideNames, as
/// sideChannelNames() gives them) and every sample-vector metric (@a vectorNames, the
/// VectorMetricSpec::name() of each), in that order.
std::vector<std::string> gateableMetrics(const std::vector<std::string>& sideNames,
                                         const std::vector<std::string>& vectorNames);

/// Check @a gates against the run's metrics before any work.
/// @throw UsageError naming the option (--fail-metric or --warn-metric) for an unknown metric
///        (listing the valid ones) or "<" on a side metric (its gate reads |B - A|)
void validateRunGates(const std::vector<Gate>& gates, const std::vector<std::string>& sideNames,
                      const std::vector<std::string>& vectorNames);

/// Evaluate @a gates over the run's images: @a a ("A.*"), @a b ("B.*"), @a diff ("diff.*"),
/// @a vectors ("vec.*"); @a camera gives each worst pixel's ray.
/// @throw UsageError as validateRunGates
std::vector<RunGateResult> evaluateRunGates(const std::vector<Gate>& gates, const Image& a,
                                            const Image& b, const Image& diff,
                                            const Image& vectors,
                                            const std::vector<std::string>& sideNames,
                                            const Camera& camera);

/// The results of the gates alone (for overallLevel, verdictLine).
std::vector<GateResult> gateResults(const std::vector<RunGateResult>& results);

} // namespace vdbc
