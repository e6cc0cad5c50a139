#include "vdbc/pipeline/Pipeline.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/pipeline/Stages.h"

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
    if (!(job.failAbove >= 0.0)) throw UsageError("--fail-above must be >= 0");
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

    const Scene scene = resolveScene(job, volumes, log);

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

    times.start();
    Statistics stats = computeStatistics(job, scene, rendered);
    times.stop("metrics");

    times.start();
    Report report;
    report.exitCode = job.mode == JobMode::Compare && stats.cmp.image.pixelsOverFail > 0 ? 1 : 0;
    writeOutputs(job, scene, rendered, stats, report);
    times.stop("write");

    report.files.push_back("summary.json");
    if (job.timings) times.finish();
    const StageTimes* shown = job.timings ? &times : nullptr;
    report.summaryJson = summarise(job, scene, rendered, stats, report, shown).dump(2) + "\n";
    writeTextFile((std::filesystem::path(job.outDir) / "summary.json").string(), report.summaryJson);
    report.table = formatTable(job, scene, rendered, stats, shown);
    return report;
}

} // namespace vdbc
