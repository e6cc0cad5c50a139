/// @file Stages.h
/// @brief Internal to pipeline/: the stages of runJob() and the typed values they pass on.
///
/// runJob (Pipeline.cpp) is the list of these stages, in this order:
///   checkOutputFolder -> loadVolumes -> resolveScene -> buildIntegrators -> renderScene ->
///   computeStatistics -> writeOutputs (Outputs.cpp) -> summarise, formatTable (Summary.cpp)
/// Each stage reads only its arguments; StageTimes collects the wall time of each by name.
#pragma once

#include "vdbc/compare/Metrics.h"
#include "vdbc/pipeline/Pipeline.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace vdbc {
namespace pipeline {

using Json = nlohmann::ordered_json;

/// Wall time per stage, in the order the stages ran (summary.json "timings", --timings)
class StageTimes
{
public:
    using Clock = std::chrono::steady_clock;
    StageTimes() : mStart(Clock::now()), mLap(mStart) {}
    /// Start timing the next stage
    void start() { mLap = Clock::now(); }
    /// Record the time since start() under @a name
    void stop(const std::string& name) { mTimes.emplace_back(name, secondsSince(mLap)); }
    void add(const std::string& name, double seconds) { mTimes.emplace_back(name, seconds); }
    /// The time since the last start()
    double sinceLap() const { return secondsSince(mLap); }
    /// Record the time since construction under "total"
    void finish() { mTimes.emplace_back("total", secondsSince(mStart)); }
    const std::vector<std::pair<std::string, double>>& times() const { return mTimes; }

private:
    static double secondsSince(Clock::time_point t)
    {
        return std::chrono::duration<double>(Clock::now() - t).count();
    }
    Clock::time_point mStart, mLap;
    std::vector<std::pair<std::string, double>> mTimes;
};

/// The job's progress lines (Job::log) and stages (Job::stage), when set
struct Logger
{
    const Job& job;
    void operator()(const std::string& m) const
    {
        if (job.log) job.log(m);
    }
    /// The stage starting (Job::stage, when set)
    void stage(const std::string& s) const
    {
        if (job.stage) job.stage(s);
    }
};

/// Stage "load": the volumes of both sides (B is A when the job names one volume)
struct Volumes
{
    Volume a, b;
    bool compare = false;     ///< the job compares two sides
    bool sameVolume = true;   ///< B renders volume A (no second path, or the same path)
};

/// What the scene takes from the volumes (resolveScene): the value range, the opacity unit and
/// the world box both sides' volumes span
struct SceneBounds
{
    float rangeLo = 0.0f, rangeHi = 1.0f;
    double opacityUnit = 1.0;
    Vec3d wsLo{0.0}, wsHi{0.0};
};

/// Stage "resolve the scene": what both sides share
struct Scene
{
    SceneBounds bounds;       ///< what it was made from (sceneFromBounds)
    RenderSettings settings;  ///< the job's, with range, opacity unit and hit collection filled in
    Camera camera;
    double vectorStop = 0.0;  ///< where the sample vectors end (vector metrics only)
    int numTau = 0;           ///< thresholds with channels (0 when the tau group is off)
    std::vector<std::string> names; ///< the per-side channel names, without the side prefix
};

/// Stage "build the integrators"; B is null when B renders as A (same volume and spec)
struct Integrators
{
    std::unique_ptr<SideIntegrator> a, b;
    bool renderOnce = false;
};

/// Stage "render": both sides' images, the vector metrics, and what the summary keeps of the
/// integrators and volumes, which are freed at the end of this stage
struct Rendered
{
    SideResult a, b;
    Image vectors;
    AccelerationInfo accelA, accelB;
    Json volumeA, volumeB;    ///< the volumes' summaries (their grids are freed)
    std::string pathA, pathB;
    float minValue = 0.0f;    ///< the smallest value of either volume (vector previews' range)
    Image written;            ///< every channel as written (writeOutputs moves them here)
};

/// Stage "statistics": per channel of each side, of B - A, of the vector metrics
struct Statistics
{
    std::vector<ChannelStats> a, b, vectors;
    CompareResult cmp;        ///< compare only
};

void checkOutputFolder(const Job& job);
Volumes loadVolumes(const Job& job, const Logger& log);
Scene resolveScene(const Job& job, const Volumes& volumes, const Logger& log);
/// The scene of @a job with @a bounds (resolveScene's second half: the merge of tiles, whose
/// volumes are not loaded again)
Scene sceneFromBounds(const Job& job, const SceneBounds& bounds, bool compare);
Integrators buildIntegrators(const Job& job, const Volumes& volumes, const Scene& scene,
                             const Logger& log);
/// Renders, then frees @a integrators and the grids of @a volumes
Rendered renderScene(const Job& job, Volumes& volumes, const Scene& scene,
                     Integrators& integrators, const Logger& log);
Statistics computeStatistics(const Job& job, const Scene& scene, const Rendered& rendered);

/// The names the job's output set replaces in Job::outDir: every name a run writes (both EXR
/// names, metrics.vdb, preview, summary.json, run.ini) and the extra files (OutputSet.h)
std::vector<std::string> outputNames(const Job& job);
/// checkInputsSpared() of every file the job reads (the volumes' files, Job::inputFiles)
/// against outputNames()
void checkOutputsSpareInputs(const Job& job, const Volumes& volumes);

/// Stage "write outputs" (Outputs.cpp): the EXR, metrics.vdb, the previews and Job::extraFiles
/// into Job::outDir; the files written are appended to @a report.files. Moves the channels
/// out of @a rendered and @a stats.
void writeOutputs(const Job& job, const Scene& scene, Rendered& rendered, Statistics& stats,
                  Report& report);

/// Stage "summarise" (Summary.cpp): summary.json's content and the stdout table
Json summarise(const Job& job, const Scene& scene, const Rendered& rendered,
               const Statistics& stats, const Report& report, const StageTimes* times);
std::string formatTable(const Job& job, const Scene& scene, const Rendered& rendered,
                        const Statistics& stats, const Report& report, const StageTimes* times);

/// The stages after the render (runJob's end): statistics, gates, the files into an OutputSet
/// of Job::outDir, the summary and the table. Also the end of a merge of tiles (TileRun.h).
Report finishRun(const Job& job, const Scene& scene, Rendered& rendered, StageTimes& times);

/// Text of a number for logs, tables and attributes: @a prec significant digits, "-" for NaN
std::string fmt(double v, int prec = 6);

} // namespace pipeline
} // namespace vdbc
