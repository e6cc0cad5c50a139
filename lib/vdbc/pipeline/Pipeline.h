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
#include "vdbc/compare/RunGates.h"
#include "vdbc/compare/VectorMetrics.h"
#include "vdbc/io/VolumeLoader.h"
#include "vdbc/pipeline/ResultFiles.h"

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
    /// B's own load options (--grid-b, --raw-*-b); default: load. With loadB and no pathB, B is
    /// pathA loaded with loadB.
    std::optional<LoadOptions> loadB;
    CameraSpec camera;
    TransferFunction tf;
    std::optional<std::pair<double, double>> range; ///< default: both volumes' min..max
    std::optional<double> opacityUnit;              ///< default: smallest voxel edge of A
    /// range and opacity unit are filled in by runJob; render.metrics selects the metric
    /// groups computed and written (default all)
    RenderSettings render;
    /// compare only: the gates (compare/Gates.h: image and metric gates, in the order given);
    /// Report::exitCode is their level (0 pass, also with none; 1 warning; 2 failure)
    std::vector<Gate> gates;
    bool keepImage = false;         ///< return every channel in Report::image (Python module)
    std::vector<VectorMetricSpec> vectorMetrics;    ///< compare only; empty: none computed
    std::optional<double> vectorStop;               ///< default: the stop opacity
    std::string outDir;
    bool timings = false;           ///< add stage times to the summary (makes it run-dependent)
    bool writePreviews = true;
    bool writeExrFile = true;       ///< compare.exr / render.exr
    bool writeVdbFile = true;       ///< metrics.vdb (off: the tau hit voxels are not collected)
    bool writeReport = true;        ///< report.html (report/Report.h), after summary.json
    ExrCompression exrCompression = ExrCompression::Zip;
    OutputSettings outputs;         ///< EXR layout, metrics.vdb's grids, the pictures (ResultFiles.h)
    std::vector<std::pair<std::string, std::string>> extraFiles; ///< name -> content
    /// Files the job reads besides the volumes (role, path): --tf, --config. No output may be
    /// one of them (checkInputsSpared), nor a volume's file or detached data file.
    std::vector<std::pair<std::string, std::string>> inputFiles;
    std::vector<std::pair<std::string, std::string>> settingsEcho; ///< recorded in the summary
    std::function<void(const std::string&)> log;    ///< progress lines (may be empty)
    /// The stage the run enters after the render, for progress meters (Progress.h): "statistics",
    /// "writing compare.exr", "writing metrics.vdb", "writing previews", "writing summary.json",
    /// "writing report.html" (may be empty; not a log line)
    std::function<void(const std::string&)> stage;
    /// `--tile I/N` (1 <= I <= N): render only band I of N of the rows and write the partial
    /// outputs that `vdb_compare merge` assembles (TileRun.h); 0: the whole image
    int tileIndex = 0, tileCount = 0;
    /// The command line's arguments after the command name (tile.json records them, so that
    /// merge makes the Job of the whole run)
    std::vector<std::string> arguments;
};

struct Report
{
    int exitCode = 0;            ///< the gates' level: 0 pass, 1 warning, 2 failure
    std::string verdict;         ///< "PASS (no gates)", "FAILURE: <reason>", ... (Gates.h)
    std::vector<RunGateResult> gates; ///< every gate's result, in Job::gates' order
    Image image;                 ///< every channel, with Job::keepImage (else empty)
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
