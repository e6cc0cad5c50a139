#include "vdbc/pipeline/Stages.h"

#include "vdbc/compare/SampleVectors.h"
#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <sstream>

namespace vdbc {
namespace pipeline {

namespace fs = std::filesystem;

std::string fmt(double v, int prec)
{
    if (std::isnan(v)) return "-";
    std::ostringstream s;
    s << std::setprecision(prec) << v;
    return s.str();
}

namespace {

Json volumeJson(const Volume& v)
{
    const Vec3d vs = v.grid->voxelSize();
    const auto& lo = v.isBBox.min();
    const auto& hi = v.isBBox.max();
    Vec3d wsLo(std::numeric_limits<double>::max()), wsHi(-std::numeric_limits<double>::max());
    expandWorldBounds(v, wsLo, wsHi);
    return {{"path", v.path},
            {"format", v.format},
            {"grid", v.gridName},
            {"sourceType", v.sourceType},
            {"indexBBox", {{lo.x(), lo.y(), lo.z()}, {hi.x(), hi.y(), hi.z()}}},
            {"worldBBox", {{wsLo[0], wsLo[1], wsLo[2]}, {wsHi[0], wsHi[1], wsHi[2]}}},
            {"voxelSize", {vs[0], vs[1], vs[2]}},
            {"activeVoxels", v.grid->activeVoxelCount()},
            {"valueMin", v.minValue},
            {"valueMax", v.maxValue},
            {"background", v.grid->background()},
            {"nonFiniteReplaced", v.nonFiniteCount},
            {"convertedFromLevelSet", v.convertedFromLevelSet}};
}

std::string describeAcceleration(const AccelerationInfo& a)
{
    std::string s = a.bricks.empty()
                        ? std::string("reads the tree (no voxel copy)")
                        : "voxel copy " + a.brickLayout + " " + a.bricks + ", " +
                              (a.brickLayout == "bricks" ? std::to_string(a.brickCount) + " bricks, "
                                                         : "") +
                              fmt(double(a.brickBytes) / 1048576.0, 3) + " MB";
    return s + "; skipping " +
           (a.skipping ? (a.skipsTransparent ? "zeros and transparent values" : "zeros") : "off");
}

} // namespace

void checkOutputFolder(const Job& job)
{
    if (job.outDir.empty()) throw UsageError("no output folder: give -o DIR");
    {
        std::error_code ec;
        fs::create_directories(job.writePreviews ? fs::path(job.outDir) / "preview"
                                                 : fs::path(job.outDir),
                               ec);
        if (ec || !fs::is_directory(job.outDir)) {
            throw OutputError("cannot create output folder '" + job.outDir +
                              "': " + (ec ? ec.message() : "not a folder"));
        }
        TempFile probe((fs::path(job.outDir) / ".vdbc_probe").string()); // checks writability
    }
    // Never write over an input: refuse when an input has the name of one of our outputs
    for (const std::string& in : {job.pathA, job.pathB}) {
        if (in.empty()) continue;
        std::error_code ec;
        const fs::path p = fs::weakly_canonical(in, ec);
        const fs::path dir = fs::weakly_canonical(job.outDir, ec);
        const std::string name = p.filename().string();
        const bool ours = name == "compare.exr" || name == "render.exr" || name == "metrics.vdb" ||
                          name == "summary.json" || name == "run.ini" ||
                          name == "report.html" || name.rfind("probe.", 0) == 0;
        const bool preview = p.parent_path() == dir / "preview" && p.extension() == ".png";
        if ((p.parent_path() == dir && ours) || preview) {
            throw OutputError("output folder '" + job.outDir + "' would overwrite the input '" +
                              in + "': choose another -o DIR");
        }
    }
}

namespace {

/// What each side's step means in world units; a warning when two volumes of different voxel
/// sizes count the step in their own voxels
void logStepUnits(const Job& job, const Volumes& v, const Logger& log)
{
    const auto edge = [](const Volume& vol) {
        const Vec3d vs = vol.grid->voxelSize();
        return std::min({vs[0], vs[1], vs[2]});
    };
    const std::string a = stepDescription(job.specA, edge(v.a));
    if (!a.empty()) log("A: " + a);
    if (!v.compare) return;
    const std::string b = stepDescription(job.specB, edge(v.b));
    if (!b.empty()) log("B: " + b);
    if (!a.empty() && !b.empty() && job.specA.stepUnits == StepUnits::Voxels &&
        job.specB.stepUnits == StepUnits::Voxels && edge(v.a) != edge(v.b)) {
        log("note: A and B have different voxel sizes and step counts each side's own voxels, so "
            "they sample at different world spacings; step=...:units=world gives both the same");
    }
}

} // namespace

Volumes loadVolumes(const Job& job, const Logger& log)
{
    Volumes v;
    v.compare = job.mode == JobMode::Compare;
    v.sameVolume = (job.pathB.empty() || job.pathB == job.pathA) && !job.loadB;
    v.a = loadVolume(job.pathA, job.load);
    v.b = (v.compare && !v.sameVolume)
              ? loadVolume(job.pathB.empty() ? job.pathA : job.pathB, job.loadB ? *job.loadB : job.load)
              : v.a;
    for (const Volume* p : v.compare && !v.sameVolume ? std::vector<const Volume*>{&v.a, &v.b}
                                                      : std::vector<const Volume*>{&v.a}) {
        log("loaded " + p->path + " (" + p->format + ", index bbox " +
            std::to_string(p->isBBox.dim().x()) + "x" + std::to_string(p->isBBox.dim().y()) +
            "x" + std::to_string(p->isBBox.dim().z()) + ", values " + fmt(p->minValue) + ".." +
            fmt(p->maxValue) + ")");
    }
    logStepUnits(job, v, log);
    return v;
}

Scene resolveScene(const Job& job, const Volumes& volumes, const Logger& log)
{
    SceneBounds b;
    const Volume& volA = volumes.a;
    const Volume& volB = volumes.b;
    if (job.range) {
        b.rangeLo = float(job.range->first);
        b.rangeHi = float(job.range->second);
    } else {
        double lo = std::min({double(volA.minValue), double(volA.grid->background())});
        double hi = std::max({double(volA.maxValue), double(volA.grid->background())});
        if (volumes.compare) {
            lo = std::min({lo, double(volB.minValue), double(volB.grid->background())});
            hi = std::max({hi, double(volB.maxValue), double(volB.grid->background())});
        }
        b.rangeLo = float(lo);
        b.rangeHi = float(hi);
        log("value range " + fmt(lo, 9) + ".." + fmt(hi, 9) + " (data min..max; --range sets it)");
    }
    if (job.opacityUnit) {
        b.opacityUnit = *job.opacityUnit;
    } else {
        const Vec3d vs = volA.grid->voxelSize();
        b.opacityUnit = std::min({vs[0], vs[1], vs[2]});
    }
    Vec3d wsLo(std::numeric_limits<double>::max()), wsHi(-std::numeric_limits<double>::max());
    expandWorldBounds(volA, wsLo, wsHi);
    if (volumes.compare) expandWorldBounds(volB, wsLo, wsHi);
    b.wsLo = wsLo;
    b.wsHi = wsHi;
    return sceneFromBounds(job, b, volumes.compare);
}

Scene sceneFromBounds(const Job& job, const SceneBounds& bounds, bool compare)
{
    Scene scene;
    scene.bounds = bounds;
    RenderSettings& settings = scene.settings;
    settings = job.render;
    settings.collectHits = settings.collectHits && job.writeVdbFile;
    settings.rangeLo = bounds.rangeLo;
    settings.rangeHi = bounds.rangeHi;
    settings.integrator.opacityUnit = bounds.opacityUnit;
    validateSettings(settings);
    scene.camera = makeCamera(job.camera, bounds.wsLo, bounds.wsHi);

    scene.vectorStop = job.vectorStop.value_or(settings.integrator.stopOpacity);
    if (!job.vectorMetrics.empty()) {
        if (!compare) throw UsageError("--vector-metrics compares two sides: use compare");
        if (!(scene.vectorStop >= 0.0 && scene.vectorStop <= settings.integrator.stopOpacity)) {
            throw UsageError("--vector-stop " + fmt(scene.vectorStop) + " must lie in [0, " +
                             fmt(settings.integrator.stopOpacity) +
                             "] (rays stop at --stop-opacity)");
        }
    }
    // Only the selected channels exist (Render.h, MetricSelection); the tau group carries the
    // thresholds
    scene.numTau = settings.metrics.tau ? int(settings.integrator.thresholds.size()) : 0;
    scene.names = sideChannelNames(scene.numTau, settings.metrics);
    return scene;
}

Integrators buildIntegrators(const Job& job, const Volumes& volumes, const Scene& scene,
                             const Logger& log)
{
    Integrators in;
    in.a = makeSideIntegrator(volumes.a, job.specA, scene.camera, job.tf, scene.settings);
    // A against A on the same volume with the same spec renders once
    in.renderOnce = !volumes.compare ||
                    (volumes.sameVolume && job.specA.canonical() == job.specB.canonical());
    if (!in.renderOnce) {
        in.b = makeSideIntegrator(volumes.b, job.specB, scene.camera, job.tf, scene.settings,
                                  in.a.get());
    }
    log("A: " + describeAcceleration(in.a->acceleration()));
    if (in.b) log("B: " + describeAcceleration(in.b->acceleration()));
    return in;
}

Rendered renderScene(const Job& job, Volumes& volumes, const Scene& scene,
                     Integrators& integrators, const Logger& log)
{
    Rendered r;
    // Sample-vector metrics are computed pixel by pixel while both sides render
    r.vectors.width = scene.camera.width();
    r.vectors.height = scene.camera.height();
    std::unique_ptr<VectorMetricsObserver> observer;
    if (!job.vectorMetrics.empty()) {
        observer = std::make_unique<VectorMetricsObserver>(job.vectorMetrics, scene.vectorStop,
                                                           r.vectors);
    }
    // `continue` vector metrics follow a stopped ray further with the same integrators
    // without the early stop (sharing A's voxel copy)
    std::unique_ptr<SideIntegrator> continueA, continueB;
    if (observer && observer->wantsContinuation() && !integrators.renderOnce) {
        RenderSettings free = scene.settings;
        free.integrator.stopOpacity = 1.0;
        continueA = makeSideIntegrator(volumes.a, job.specA, scene.camera, job.tf, free,
                                       integrators.a.get());
        continueB = makeSideIntegrator(volumes.b, job.specB, scene.camera, job.tf, free,
                                       integrators.a.get());
        observer->continueWith({continueA.get(), continueB.get()});
    }
    std::vector<SideResult> rendered =
        integrators.renderOnce
            ? renderSides({integrators.a.get()}, {"A"}, scene.camera, scene.settings,
                          observer.get())
            : renderSides({integrators.a.get(), integrators.b.get()}, {"A", "B"}, scene.camera,
                          scene.settings, observer.get());
    r.a = std::move(rendered[0]);
    if (volumes.compare && integrators.renderOnce) {
        r.b = r.a;
        for (Channel& c : r.b.image.channels) c.name[0] = 'B';
        log("B equals A (same volume, same spec): rendered once");
    } else if (volumes.compare) {
        r.b = std::move(rendered[1]);
    }
    // What the integrators built to run faster, for the summary; then their memory is freed
    // (the bricks and skipping masks are not needed past the render)
    r.accelA = integrators.a->acceleration();
    r.accelB = integrators.b ? integrators.b->acceleration() : r.accelA;
    integrators.a.reset();
    integrators.b.reset();
    // The volumes are not read past the render either: their summary is taken now and their
    // grids are freed, so that the metric grids and the writers' buffers reuse that memory
    // instead of adding to the peak
    r.volumeA = volumeJson(volumes.a);
    if (volumes.compare) r.volumeB = volumeJson(volumes.b);
    r.pathA = volumes.a.path;
    r.pathB = volumes.b.path;
    r.minValue = std::min(volumes.a.minValue, volumes.b.minValue);
    volumes.a.grid.reset();
    volumes.b.grid.reset();
    return r;
}

Statistics computeStatistics(const Job& job, const Scene& scene, const Rendered& rendered)
{
    Statistics s;
    s.a = channelStats(rendered.a.image);
    if (job.mode == JobMode::Compare) {
        s.b = channelStats(rendered.b.image);
        s.cmp = compareSides(rendered.a.image, rendered.b.image, scene.names);
    }
    s.vectors = channelStats(rendered.vectors);
    return s;
}

} // namespace pipeline
} // namespace vdbc
