/// @file Bench.h
/// @brief The library side of `vdb_compare bench`: run time against error for a list of
/// algorithms and steps, and observed convergence orders (docs/ACCURACY.md).
///
/// One entry, runBench(BenchJob) -> BenchReport, a plain struct in and out (as runJob() in
/// Pipeline.h). For every algorithm spec x step (a run) it renders the image N times
/// (renderSide), takes the median, min and max render time (SideResult::seconds, the ray loop
/// only), and measures the error of the image against a reference. The N renders of a run are
/// not back to back: the repeats are interleaved (benchRenderOrder()), repeat r rendering every
/// run once, so that load drifting on a shared machine falls on all runs alike. The reference:
///   - an analytic scene (AnalyticScenes.h): the **exact** answer of every pixel's ray
///     (AnalyticScene::exact(), closed form or adaptive quadrature of the analytic field);
///   - a volume file: a **much finer run**, by default `regular:step=<smallest step / 16>` with
///     trilinear reconstruction (the data model of regular, cellface, texture and shearwarp:
///     their errors then converge to 0 with the step; a cubic reference would add the
///     difference of the data models to every error). BenchJob::referenceSpec overrides it.
/// BenchReport::reference says which.
///
/// Errors (BenchError): RMS, mean and max absolute difference over R, G, B, A of every pixel
/// (4 W H values, as ImageDiffStats in Metrics.h), and of tau0.volDist (the volume distance at
/// which the first threshold is reached, world units) over the pixels where both the run and
/// the reference reach it; pixels where only one of them reaches it are counted apart.
///
/// Convergence (BenchJob::convergence):
///   - step refinement, for every algorithm that has a step (regular, texture): the steps
///     h_0 > h_1 > ... of the job; the error of each against the *same* algorithm at
///     h_min / 16 (so that the data-model error, common to all steps, cancels and the order
///     measures the quadrature alone); p_i = log(e_i / e_{i+1}) / log(h_i / h_{i+1});
///   - voxel-size refinement (analytic scenes only): resolutions n_0 < n_1 < ... (voxel size
///     (max - min) / (n - 1)), each algorithm at its smallest step (in voxels, so the world step
///     shrinks with the voxel); two measures: the image RMS against the exact answer, and the
///     data-level reconstruction error, the RMS over every sample of every ray of the
///     reconstructed value minus the analytic field at the sample's position.
///
/// Reach (BenchReport::reach, reachFor()): for every spec and every RMS level of
/// BenchJob::reachTolerances (default 1e-2 and 1e-3), the coarsest step of the list whose image
/// RMS is at or below the level, with the median time and RMS of that run, or "not reached".
/// The step study reuses the images of the timed runs; the voxel study renders each
/// resolution once (BenchReport::convergenceRuns, one time each, not a median).
#pragma once

#include "vdbc/scene/Camera.h"
#include "vdbc/scene/TransferFunction.h"
#include "vdbc/io/VolumeLoader.h"

#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace vdbc {

/// The bench's default view: 64 x 64 pixels, orthographic, view direction (0.3, -0.4, -1)
/// (oblique, so that no ray runs along a voxel row and colours vary along every ray).
CameraSpec defaultBenchCamera();

/// Largest BenchJob::repeats and scene resolution (voxels per axis: 2048^3 floats are 32 GiB).
constexpr int kMaxRepeats = 10000;
constexpr int kMaxSceneResolution = 2048;

struct BenchJob
{
    std::string volumePath;  ///< a volume file (loadVolume() with `load`) ...
    std::string scene;       ///< ... or an analytic scene name: exactly one of the two
    int resolution = 0;      ///< scene: voxels per axis (0: the scene's default)
    LoadOptions load;
    CameraSpec camera = defaultBenchCamera(); ///< resolved against the volume's world domain
    /// Files only (a scene's exact answer is for its own TF, range and unit: overriding them
    /// for a scene is a UsageError). Defaults: the "default" preset; the volume's min..max
    /// (and the background 0); the smallest voxel edge.
    std::optional<TransferFunction> tf;
    std::optional<std::pair<double, double>> range;
    std::optional<double> opacityUnit;
    std::vector<double> thresholds{0.11}; ///< the errors use tau0.volDist
    double stopOpacity = 1.0;             ///< 1: no early stop (the exact answers have none)
    /// Algorithm specs (Algorithm.h grammar), each a curve; the steps below replace the step
    /// of those that have one (regular, texture); the others run once.
    std::vector<std::string> specs{"regular", "cellface"};
    std::vector<double> steps{1.0, 0.5, 0.25}; ///< voxels; empty: each spec as given
    int repeats = 5;         ///< renders per run (median, min, max of their times), interleaved
                             ///< over the runs (benchRenderOrder())
    int threads = 0;         ///< 0: all hardware threads; at most maxThreads() (Render.h)
    /// Memory limit of the scene's voxels (MemoryBudget.h); 0: the default share.
    uint64_t maxMemory = 0;
    bool convergence = false;
    /// Voxel refinement (scenes, convergence only): voxels per axis, increasing; empty:
    /// {d, 2d - 1, 4d - 3} with d = (the scene's default resolution + 1) / 2, i.e. voxel sizes
    /// h, h/2, h/4 (box, ramp, linear-color: 9, 17, 33; gaussian, sphere: 17, 33, 65;
    /// marschner-lobb: 21, 41, 81).
    std::vector<int> resolutions;
    std::string referenceSpec; ///< files: the reference run; empty: regular:step=<min/16>
    /// RMS (RGBA) levels of the reach summary (BenchReport::reach): for each spec and level the
    /// coarsest step of the list that reaches it. Each in (0, infinity).
    std::vector<double> reachTolerances{1e-2, 1e-3};
    std::string outDir;      ///< empty: write nothing
    bool plot = true;        ///< draw the PNG plots with gnuplot (skipped if not installed)
    std::function<void(const std::string&)> log; ///< progress lines (may be empty)
};

struct BenchError
{
    double rms = std::numeric_limits<double>::quiet_NaN();     ///< over R, G, B, A
    double meanAbs = std::numeric_limits<double>::quiet_NaN();
    double maxAbs = std::numeric_limits<double>::quiet_NaN();
    double volDistRms = std::numeric_limits<double>::quiet_NaN(); ///< tau0.volDist, world
    double volDistMeanAbs = std::numeric_limits<double>::quiet_NaN();
    double volDistMaxAbs = std::numeric_limits<double>::quiet_NaN();
    uint64_t volDistCount = 0;    ///< pixels where both reach tau0
    uint64_t volDistMismatch = 0; ///< pixels where only one of them reaches it
};

struct BenchRun
{
    std::string algorithm;   ///< the spec as given: the curve this run belongs to
    std::string spec;        ///< the canonical spec that ran
    double step = std::numeric_limits<double>::quiet_NaN(); ///< NaN: the algorithm has none
    int resolution = 0;      ///< scene voxels per axis (0: a file)
    double voxelSize = 0.0;  ///< smallest voxel edge, world
    std::vector<double> seconds; ///< one per repeat, in repeat order (benchRenderOrder())
    double medianSeconds = 0.0, minSeconds = 0.0, maxSeconds = 0.0;
    double meanSamples = 0.0; ///< samples per ray over the rays that hit the volume
    BenchError error;         ///< against BenchReport::reference
};

struct ConvergenceOrder
{
    std::string algorithm;
    std::string refinement;   ///< "step" (h in voxels) or "voxel" (h = voxel size, world)
    std::string measure;      ///< "rms-rgba" (image) or "rms-data" (reconstructed values)
    std::string reference;    ///< what the errors are measured against
    std::vector<double> h, error;
    std::vector<double> order; ///< order[i] between h[i] and h[i + 1]; NaN if an error is 0
};

/// Where one algorithm first reaches an error level: the coarsest (largest) step of the runs
/// whose RMS over RGBA is <= the tolerance, and what that run cost (reachFor()).
struct BenchReach
{
    std::string algorithm;   ///< BenchRun::algorithm, the spec as given
    double tolerance = 0.0;  ///< RMS level
    bool reached = false;    ///< false: no run of the algorithm reaches it ("not reached")
    bool hasStep = false;    ///< the reaching run has a step (not reached: any run has one)
    size_t run = 0;          ///< index of that run in the list given to reachFor() (if reached)
    double step = std::numeric_limits<double>::quiet_NaN(); ///< NaN: not reached or no step
    double rms = std::numeric_limits<double>::quiet_NaN();
    double medianSeconds = std::numeric_limits<double>::quiet_NaN();
    double meanSamples = std::numeric_limits<double>::quiet_NaN();
};

/// Pure: among the runs of @a algorithm in @a runs, the one with the largest step whose
/// error.rms <= @a tolerance (a NaN RMS never reaches it). Runs without a step (NaN: cellface,
/// shearwarp, projection, splat, which run once) reach it when their RMS does; if an algorithm
/// has both, a stepped run is preferred. Equal steps: the first run. Errors need not fall
/// monotonically with the step: this is the coarsest step that reaches the level, not the step
/// below which every finer one does.
BenchReach reachFor(const std::vector<BenchRun>& runs, const std::string& algorithm,
                    double tolerance);

/// Pure: the runs on the error-against-time Pareto front: those that no other run beats in
/// both median time and error (<= in both, < in one), over every algorithm and step, in
/// increasing time (ties in time: the smaller error first; identical points: the first run).
/// @a volDist: the error is error.volDistRms, else error.rms. Runs with a NaN error are left
/// out.
std::vector<size_t> paretoFront(const std::vector<BenchRun>& runs, bool volDist = false);

struct BenchReport
{
    std::string source;      ///< "scene:NAME" or the volume path
    std::string reference;   ///< "exact: ..." or "run: SPEC"
    std::string camera;      ///< Camera::describe()
    int width = 0, height = 0;
    std::vector<BenchRun> runs;          ///< specs x steps at the base resolution
    std::vector<BenchRun> convergenceRuns; ///< the extra runs of the convergence study
    std::vector<ConvergenceOrder> orders;
    /// Per spec (in the job's order), per BenchJob::reachTolerances: reachFor() over runs
    std::vector<BenchReach> reach;
    std::vector<size_t> front;        ///< paretoFront(runs): RMS over RGBA against time
    std::vector<size_t> volDistFront; ///< paretoFront(runs, true): tau0.volDist RMS
    std::string table;       ///< human-readable summary
    std::string json;        ///< the content of bench.json
    std::vector<std::string> files; ///< written files
    std::string plotMessage; ///< why a plot was not drawn (empty when drawn or not asked)
};

/// Pure: the order in which runBench() renders its timed runs, as (repeat, run index) pairs,
/// @a repeats x @a runs of them. Repeat r renders every run once: runs 0, 1, ..., runs - 1 on
/// even r, runs - 1, ..., 0 on odd r: a drift of the machine's load slower than one repeat falls
/// on all runs alike (rendered back to back, a run's repeats would all take the load of their
/// moment), and the alternation evens out a run's position within a repeat (exactly for an even
/// number of repeats). repeats <= 0 or runs == 0: empty.
/// The run index is into BenchReport::runs (specs in the job's order, each over its steps).
std::vector<std::pair<int, size_t>> benchRenderOrder(size_t runs, int repeats);

/// Run @a job. Files written into BenchJob::outDir (each through TempFile): bench.csv (one
/// row per run), bench.json (everything in the report), bench.png (log-log RMS error against
/// median time, one curve per algorithm, and the Pareto front) with its gnuplot script and data
/// (bench.gp, bench.dat), bench_voldist.png (the same for the tau0.volDist RMS); with convergence also convergence.csv and convergence_step.png /
/// convergence_voxel.png (log-log error against h) with their scripts and data.
/// @throw UsageError (bad job), InputError (volume), OutputError (files).
BenchReport runBench(const BenchJob& job);

} // namespace vdbc
