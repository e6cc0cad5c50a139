#include "vdbc/pipeline/ProbeRun.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/pipeline/Stages.h"
#include "vdbc/report/Probe.h"

#include <tbb/global_control.h>

#include <filesystem>
#include <optional>
#include <sstream>

namespace vdbc {

using namespace pipeline;

Report runProbe(const Job& jobIn, int x, int y)
{
    Job job = jobIn;
    job.writePreviews = false; // no preview/ folder
    validateJob(job);
    const Logger log{job};
    std::optional<tbb::global_control> threadLimit;
    if (job.render.threads > 0) {
        threadLimit.emplace(tbb::global_control::max_allowed_parallelism, size_t(job.render.threads));
    }
    checkOutputFolder(job);
    Volumes volumes = loadVolumes(job, log);
    const Scene scene = resolveScene(job, volumes, log);
    const Integrators in = buildIntegrators(job, volumes, scene, log);
    const bool compare = job.mode == JobMode::Compare;
    std::vector<const SideIntegrator*> sides = {in.a.get()};
    std::vector<std::string> names = {"A"}, specs = {job.specA.canonical()};
    if (compare) {
        sides.push_back(in.b ? in.b.get() : in.a.get()); // B renders as A: the same ray
        names.push_back("B");
        specs.push_back(job.specB.canonical());
    }
    const ProbeResult probe = probePixel(sides, names, specs, scene.camera,
                                         effectiveIntegratorSettings(scene.settings), x, y);

    Report report;
    const std::filesystem::path out(job.outDir);
    writeTextFile((out / "probe.csv").string(), probeCsv(probe));
    writeTextFile((out / "probe.json").string(), probeJson(probe));
    report.files = {"probe.csv", "probe.json"};
    std::vector<std::string> plotFiles;
    const std::string why = writeProbePlot(probe, job.outDir, "probe", plotFiles);
    for (const std::string& f : plotFiles) {
        report.files.push_back(std::filesystem::path(f).lexically_relative(out).string());
    }
    for (const auto& kv : job.extraFiles) {
        writeTextFile((out / kv.first).string(), kv.second);
        report.files.push_back(kv.first);
    }

    std::ostringstream t;
    t << "ray of pixel " << x << "," << y << "\n";
    for (const ProbeSide& s : probe.sides) {
        const RayRecord& r = s.record;
        t << s.name << ": " << s.volume << "  " << s.spec << "\n";
        if (!r.hit) {
            t << "   misses the volume\n";
            continue;
        }
        t << "   " << r.nSamples << " samples, entry " << fmt(r.entry, 9) << ", exit "
          << fmt(r.exit, 9) << ", opacity " << fmt(r.color.a, 6) << "\n";
        for (size_t i = 0; i < probe.thresholds.size() && probe.trackThresholds; ++i) {
            const ThresholdRecord& tr = r.tau[i];
            t << "   tau" << i << " " << probe.thresholds[i] << ": ";
            if (tr.reached) {
                t << "at eye distance " << fmt(tr.eyeDist, 9) << " (volume distance "
                  << fmt(tr.volDist, 9) << "), sample " << tr.samples << "\n";
            } else {
                t << "not reached\n";
            }
        }
    }
    if (!why.empty()) t << why << "\n";
    t << "\nresults in " << job.outDir << " (probe.csv, probe.json"
      << (why.empty() ? ", probe.png" : "") << ")\n";
    report.table = t.str();
    return report;
}

} // namespace vdbc
