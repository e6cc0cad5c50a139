/// @file Pipeline.h
/// @brief A whole run, in the one-way order load -> render (reconstruct, sample, integrate) ->
/// metrics -> write, as a plain Job in and a plain Report out.
///
/// The command-line tool fills a Job from its options and maps Report::exitCode and the
/// exceptions to exit codes; tests drive the same function directly.
///
/// Files written into Job::outDir (each to a temporary file renamed when complete, so a failed
/// run leaves earlier results intact):
///   compare.exr / render.exr   every selected channel (A.*, B.*, diff.*, vec.*), see
///                              docs/METRICS.md
///   metrics.vdb                every channel as a 2D grid + (tau group) per side and threshold
///                              a 3D grid in the volume's index space counting the rays that
///                              reached tau
///   preview/*.png              previews of the images, the signed differences, every metric
///   summary.json               settings, per-channel statistics, image statistics, files
///   plus Job::extraFiles (the tool's run.ini)
/// The EXR, metrics.vdb and the previews can each be left out (Job::writeExrFile,
/// writeVdbFile, writePreviews); summary.json is always written.
#pragma once

#include "vdbc/scene/Algorithm.h"
#include "vdbc/scene/Camera.h"
#include "vdbc/io/ExrIO.h"
#include "vdbc/render/Render.h"
#include "vdbc/scene/TransferFunction.h"
#include "vdbc/compare/VectorMetrics.h"
#include "vdbc/io/VolumeLoader.h"

#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace vdbc {

enum class JobMode { Render, Compare };

struct Job
{
    JobMode mode = JobMode::Compare;
    std::string pathA;
    std::string pathB;              ///< empty: B renders volume A
    AlgorithmSpec specA;
    AlgorithmSpec specB;
    LoadOptions load;
    CameraSpec camera;
    TransferFunction tf;
    std::optional<std::pair<double, double>> range; ///< default: both volumes' min..max
    std::optional<double> opacityUnit;              ///< default: smallest voxel edge of A
    /// range and opacity unit are filled in by runJob; render.metrics selects the metric
    /// groups computed and written (default all)
    RenderSettings render;
    double failAbove = std::numeric_limits<double>::infinity();
    std::vector<VectorMetricSpec> vectorMetrics;    ///< compare only; empty: none computed
    std::optional<double> vectorStop;               ///< default: the stop opacity
    std::string outDir;
    bool timings = false;           ///< add stage times to the summary (makes it run-dependent)
    bool writePreviews = true;
    bool writeExrFile = true;       ///< compare.exr / render.exr
    bool writeVdbFile = true;       ///< metrics.vdb (off: the tau hit voxels are not collected)
    ExrCompression exrCompression = ExrCompression::Zip;
    std::vector<std::pair<std::string, std::string>> extraFiles; ///< name -> content
    std::vector<std::pair<std::string, std::string>> settingsEcho; ///< recorded in the summary
    std::function<void(const std::string&)> log;    ///< progress lines (may be empty)
};

struct Report
{
    int exitCode = 0;            ///< 0, or 1 when pixels differ by more than failAbove
    std::string summaryJson;     ///< the content of summary.json
    std::string table;           ///< the human-readable table printed on stdout
    std::vector<std::string> files;
};

/// @throw UsageError for a setting of @a job that no volume can make valid (runJob calls it
/// first, before any I/O)
void validateJob(const Job& job);

/// Run @a job: the stages of pipeline/Stages.h in order. @throw UsageError, InputError,
/// OutputError (see Exceptions.h).
Report runJob(const Job& job);

} // namespace vdbc
