#include "vdbc/pipeline/Pipeline.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/core/OutputSet.h"
#include "vdbc/pipeline/Stages.h"
#include "vdbc/pipeline/TileRun.h"
#include "vdbc/report/Report.h"

#include <tbb/global_control.h>

#include <filesystem>
#include <optional>

namespace vdbc {

using namespace pipeline;

void validateJob(const Job& job)
{
    if (job.range && !(job.range->second > job.range->first)) {
        throw UsageError("--range " + fmt(job.range->first, 17) + "," +
                         fmt(job.range->second, 17) + ": LO,HI needs LO < HI");
    }
    if (!job.gates.empty()) {
        // On metrics this run computes: the side channels and the vector metrics
        if (job.mode != JobMode::Compare) {
            throw UsageError("gates (--fail, --fail-metric, ...) compare two sides: use compare");
        }
        const MetricSelection& sel = job.render.metrics;
        const int numTau = sel.tau ? int(job.render.integrator.thresholds.size()) : 0;
        std::vector<std::string> vectorNames;
        for (const VectorMetricSpec& m : job.vectorMetrics) vectorNames.push_back(m.name());
        validateRunGates(job.gates, sideChannelNames(numTau, sel), vectorNames);
    }
    if (job.render.threads < 0) throw UsageError("--threads must be 0 (all) or positive");
    if (!job.vectorMetrics.empty() && job.mode != JobMode::Compare) {
        throw UsageError("--vector-metrics compares two sides: use compare");
    }
    // The integration settings (the range and the opacity unit are checked once the volumes
    // give their defaults)
    validateSettings(job.render);
}

Report runJob(const Job& job)
{
    validateJob(job);
    StageTimes times;
    const Logger log{job};
    // --threads bounds every stage's TBB work while the job runs (loading, the voxel copy, the
    // skipping structures, the render, the hit grids), not only the ray loop: a batch of jobs
    // with --threads 1 each runs one thread per job
    std::optional<tbb::global_control> threadLimit;
    if (job.render.threads > 0) {
        threadLimit.emplace(tbb::global_control::max_allowed_parallelism, size_t(job.render.threads));
    }
    checkOutputFolder(job);

    times.start();
    Volumes volumes = loadVolumes(job, log);
    times.stop("load");
    checkOutputsSpareInputs(job, volumes); // every file read, the data files too

    Scene scene = resolveScene(job, volumes, log);
    if (job.tileCount > 0) restrictToTile(job, scene); // one band of rows (TileRun.h)

    times.start();
    Integrators integrators = buildIntegrators(job, volumes, scene, log);
    times.stop("accel");
    // "render" counts the acceleration structures too (from the same start)
    Rendered rendered = renderScene(job, volumes, scene, integrators, log);
    const double renderSeconds = times.sinceLap();
    times.add("render", renderSeconds);
    if (job.mode == JobMode::Render) times.add("renderA", rendered.a.seconds);
    log("rendered " + std::string(job.mode == JobMode::Compare ? "A and B" : "A") + " in " +
        fmt(renderSeconds, 3) + " s");
    if (job.tileCount > 0) return writeTile(job, scene, rendered);
    return finishRun(job, scene, rendered, times);
}

namespace pipeline {

Report finishRun(const Job& job, const Scene& scene, Rendered& rendered, StageTimes& times)
{
    const Logger log{job};
    log.stage("statistics");
    times.start();
    Statistics stats = computeStatistics(job, scene, rendered);
    // The gates read the planes that compare.exr gets, before writeOutputs moves them
    Report report;
    if (job.mode == JobMode::Compare) {
        report.gates = evaluateRunGates(job.gates, rendered.a.image, rendered.b.image,
                                        stats.cmp.diff, rendered.vectors, scene.names,
                                        scene.camera);
    }
    const std::vector<GateResult> gated = gateResults(report.gates);
    report.exitCode = int(overallLevel(gated));
    report.verdict = verdictLine(gated);
    times.stop("metrics");

    times.start();
    // The whole set into a staging folder beside the output folder, then swapped in at once
    // (OutputSet.h): a run that fails or is killed leaves the earlier results complete
    OutputSet set(job.outDir);
    Job staged = job;
    staged.outDir = set.staging();
    if (job.writePreviews) std::filesystem::create_directories(std::filesystem::path(set.staging()) / "preview");
    writeOutputs(staged, scene, rendered, stats, report);
    times.stop("write");

    report.files.push_back("summary.json");
    if (job.writeReport) report.files.push_back("report.html"); // written after the summary
    if (job.timings) times.finish();
    const StageTimes* shown = job.timings ? &times : nullptr;
    log.stage("writing summary.json");
    report.summaryJson = summarise(job, scene, rendered, stats, report, shown).dump(2) + "\n";
    writeTextFile(set.path("summary.json"), report.summaryJson);
    if (job.writeReport) {
        log.stage("writing report.html");
        ReportInput page;
        page.summaryJson = report.summaryJson;
        page.image = &rendered.written;
        page.outDir = set.staging();
        page.threads = job.render.threads;
        // The readout shows what the EXR stores: colour in half unless --exr-float
        if (!job.outputs.exrFloat) page.halfChannels = {"R", "G", "B", "A"};
        writeReport(set.path("report.html"), page);
    }
    for (const std::string& name : outputNames(job)) set.path(name); // the names it replaces
    set.commit();
    report.table = formatTable(job, scene, rendered, stats, report, shown);
    if (job.keepImage) report.image = std::move(rendered.written);
    return report;
}

} // namespace pipeline
} // namespace vdbc
