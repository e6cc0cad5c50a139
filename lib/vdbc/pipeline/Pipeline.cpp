#include "vdbc/pipeline/Pipeline.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/io/ExrIO.h"
#include "vdbc/io/GridIO.h"
#include "vdbc/compare/Metrics.h"
#include "vdbc/io/Preview.h"
#include "vdbc/compare/SampleVectors.h"

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <memory>
#include <sstream>

namespace vdbc {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

using Clock = std::chrono::steady_clock;
double secondsSince(Clock::time_point t)
{
    return std::chrono::duration<double>(Clock::now() - t).count();
}

/// JSON numbers cannot be NaN or infinite: those become null.
Json num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

Json statsJson(const std::vector<ChannelStats>& stats, size_t prefixLen)
{
    Json j = Json::object();
    for (const ChannelStats& s : stats) {
        j[s.name.substr(prefixLen)] = {
            {"min", num(s.min)}, {"max", num(s.max)}, {"mean", num(s.mean)}, {"count", s.count}};
    }
    return j;
}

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

std::string fmt(double v, int prec = 6)
{
    if (std::isnan(v)) return "-";
    std::ostringstream s;
    s << std::setprecision(prec) << v;
    return s.str();
}

/// The stdout table: per metric, min/max/mean of each side and of B - A (paper's Table 6.1).
std::string makeTable(const std::vector<std::string>& names, const std::vector<ChannelStats>& a,
                      const std::vector<ChannelStats>* b, const std::vector<ChannelStats>* d)
{
    std::ostringstream s;
    auto cell = [&](const ChannelStats& c) {
        s << " " << std::setw(10) << fmt(c.min, 5) << " " << std::setw(10) << fmt(c.max, 5) << " "
          << std::setw(10) << fmt(c.mean, 5);
    };
    s << std::left << std::setw(18) << "metric" << std::right;
    for (const char* side : b ? std::vector<const char*>{"A", "B", "B-A"}
                              : std::vector<const char*>{"A"}) {
        s << " " << std::setw(10) << (std::string(side) + " min") << " " << std::setw(10)
          << (std::string(side) + " max") << " " << std::setw(10) << (std::string(side) + " mean");
    }
    s << "\n";
    for (size_t i = 0; i < names.size(); ++i) {
        s << std::left << std::setw(18) << names[i] << std::right;
        cell(a[i]);
        if (b) {
            cell((*b)[i]);
            cell((*d)[i]);
        }
        s << "\n";
    }
    return s.str();
}


} // namespace

Report runJob(const Job& job)
{
    const auto tStart = Clock::now();
    // --threads bounds every stage's TBB work while the job runs (loading, the voxel copy, the
    // skipping structures, the render, the hit grids), not only the ray loop: a batch of jobs
    // with --threads 1 each runs one thread per job
    std::optional<tbb::global_control> threadLimit;
    if (job.render.threads > 0) {
        threadLimit.emplace(tbb::global_control::max_allowed_parallelism, size_t(job.render.threads));
    }
    Json timings = Json::object();
    auto log = [&](const std::string& m) {
        if (job.log) job.log(m);
    };
    const bool compare = job.mode == JobMode::Compare;

    // Check the output folder before any work, so a bad path fails fast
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
                          name == "summary.json" || name == "run.ini";
        const bool preview = p.parent_path() == dir / "preview" && p.extension() == ".png";
        if ((p.parent_path() == dir && ours) || preview) {
            throw OutputError("output folder '" + job.outDir + "' would overwrite the input '" +
                              in + "': choose another -o DIR");
        }
    }

    // Stage 1: load (a second path equal to the first is loaded once)
    auto t = Clock::now();
    Volume volA = loadVolume(job.pathA, job.load);
    const bool sameVolume = job.pathB.empty() || job.pathB == job.pathA;
    Volume volB = (compare && !sameVolume) ? loadVolume(job.pathB, job.load) : volA;
    timings["load"] = secondsSince(t);
    for (const Volume* v : compare && !sameVolume ? std::vector<const Volume*>{&volA, &volB}
                                                  : std::vector<const Volume*>{&volA}) {
        log("loaded " + v->path + " (" + v->format + ", index bbox " +
            std::to_string(v->isBBox.dim().x()) + "x" + std::to_string(v->isBBox.dim().y()) +
            "x" + std::to_string(v->isBBox.dim().z()) + ", values " + fmt(v->minValue) + ".." +
            fmt(v->maxValue) + ")");
    }

    // Scene: value range, opacity unit and camera, shared by both sides
    RenderSettings settings = job.render;
    settings.collectHits = settings.collectHits && job.writeVdbFile;
    if (job.range) {
        settings.rangeLo = float(job.range->first);
        settings.rangeHi = float(job.range->second);
    } else {
        double lo = std::min({double(volA.minValue), double(volA.grid->background())});
        double hi = std::max({double(volA.maxValue), double(volA.grid->background())});
        if (compare) {
            lo = std::min({lo, double(volB.minValue), double(volB.grid->background())});
            hi = std::max({hi, double(volB.maxValue), double(volB.grid->background())});
        }
        settings.rangeLo = float(lo);
        settings.rangeHi = float(hi);
        log("value range " + fmt(lo, 9) + ".." + fmt(hi, 9) + " (data min..max; --range sets it)");
    }
    if (job.opacityUnit) {
        settings.integrator.opacityUnit = *job.opacityUnit;
    } else {
        const Vec3d vs = volA.grid->voxelSize();
        settings.integrator.opacityUnit = std::min({vs[0], vs[1], vs[2]});
    }
    validateSettings(settings);
    Vec3d wsLo(std::numeric_limits<double>::max()), wsHi(-std::numeric_limits<double>::max());
    expandWorldBounds(volA, wsLo, wsHi);
    if (compare) expandWorldBounds(volB, wsLo, wsHi);
    const Camera camera = makeCamera(job.camera, wsLo, wsHi);

    // Stages 2-4: render both sides in one pass over the pixels (A against A on the same
    // volume with the same spec renders once)
    t = Clock::now();
    auto integratorA = makeSideIntegrator(volA, job.specA, camera, job.tf, settings);
    const bool once = !compare || (sameVolume && job.specA.canonical() == job.specB.canonical());
    std::unique_ptr<SideIntegrator> integratorB;
    if (!once) {
        integratorB = makeSideIntegrator(volB, job.specB, camera, job.tf, settings, integratorA.get());
    }
    timings["accel"] = secondsSince(t); // the integrators' acceleration structures
    auto logAccel = [&](const char* side, const SideIntegrator& in) {
        const AccelerationInfo a = in.acceleration();
        log(std::string(side) + ": " +
            (a.bricks.empty() ? std::string("reads the tree (no voxel copy)")
                              : "voxel copy " + a.brickLayout + " " + a.bricks + ", " +
                                    (a.brickLayout == "bricks" ? std::to_string(a.brickCount) + " bricks, " : "") +
                                    fmt(double(a.brickBytes) / 1048576.0, 3) + " MB") +
            "; skipping " + (a.skipping ? (a.skipsTransparent ? "zeros and transparent values" : "zeros") : "off"));
    };
    logAccel("A", *integratorA);
    if (integratorB) logAccel("B", *integratorB);
    // Sample-vector metrics are computed pixel by pixel while both sides render
    Image vectors;
    vectors.width = camera.width();
    vectors.height = camera.height();
    std::unique_ptr<VectorMetricsObserver> observer;
    const double vectorStop = job.vectorStop.value_or(settings.integrator.stopOpacity);
    if (!job.vectorMetrics.empty()) {
        if (!compare) throw UsageError("--vector-metrics compares two sides: use compare");
        if (!(vectorStop >= 0.0 && vectorStop <= settings.integrator.stopOpacity)) {
            throw UsageError("--vector-stop " + fmt(vectorStop) + " must lie in [0, " +
                             fmt(settings.integrator.stopOpacity) +
                             "] (rays stop at --stop-opacity)");
        }
        observer = std::make_unique<VectorMetricsObserver>(job.vectorMetrics, vectorStop, vectors);
    }
    std::vector<SideResult> rendered =
        once ? renderSides({integratorA.get()}, {"A"}, camera, settings, observer.get())
             : renderSides({integratorA.get(), integratorB.get()}, {"A", "B"}, camera, settings,
                           observer.get());
    SideResult sideA = std::move(rendered[0]);
    SideResult sideB;
    if (compare && once) {
        sideB = sideA;
        for (Channel& c : sideB.image.channels) c.name[0] = 'B';
        log("B equals A (same volume, same spec): rendered once");
    } else if (compare) {
        sideB = std::move(rendered[1]);
    }
    // What the integrators built to run faster, for the summary; then their memory is freed
    // (the bricks and skipping masks are not needed past the render)
    const AccelerationInfo accelA = integratorA->acceleration();
    const AccelerationInfo accelB = integratorB ? integratorB->acceleration() : accelA;
    integratorA.reset();
    integratorB.reset();
    // The volumes are not read past the render either: their summary is taken now and their
    // grids are freed, so that the metric grids and the writers' buffers reuse that memory
    // instead of adding to the peak
    const Json volumeJsonA = volumeJson(volA);
    const Json volumeJsonB = compare ? volumeJson(volB) : Json();
    volA.grid.reset();
    volB.grid.reset();
    timings["render"] = secondsSince(t);
    if (!compare) timings["renderA"] = sideA.seconds;
    log("rendered " + std::string(compare ? "A and B" : "A") + " in " +
        fmt(secondsSince(t), 3) + " s");

    // Stage 5: metrics
    t = Clock::now();
    // Only the selected channels exist (Render.h, MetricSelection); the tau group carries the
    // thresholds
    const MetricSelection& selection = settings.metrics;
    const int numTau = selection.tau ? int(settings.integrator.thresholds.size()) : 0;
    const std::vector<std::string> names = sideChannelNames(numTau, selection);
    const std::vector<ChannelStats> statsA = channelStats(sideA.image);
    std::vector<ChannelStats> statsB;
    CompareResult cmp;
    if (compare) {
        statsB = channelStats(sideB.image);
        cmp = compareSides(sideA.image, sideB.image, names, job.failAbove);
    }
    const std::vector<ChannelStats> statsVec = channelStats(vectors);
    timings["metrics"] = secondsSince(t);

    // Stage 6: write
    t = Clock::now();
    Report report;
    const fs::path out(job.outDir);
    auto record = [&](const fs::path& p) { report.files.push_back(p.lexically_relative(out).string()); };

    // Settings echoed into every file's metadata
    StringAttributes attrs = {{"vdbc.version", VDBC_VERSION},
                              {"vdbc.command", compare ? "compare" : "render"},
                              {"vdbc.A.volume", volA.path},
                              {"vdbc.A.spec", job.specA.canonical()},
                              {"vdbc.camera", camera.describe()},
                              {"vdbc.transferFunction", job.tf.toText()},
                              {"vdbc.range", fmt(settings.rangeLo, 9) + "," + fmt(settings.rangeHi, 9)},
                              {"vdbc.opacityUnit", fmt(settings.integrator.opacityUnit, 17)},
                              {"vdbc.stopOpacity", fmt(settings.integrator.stopOpacity, 17)},
                              {"vdbc.direction", settings.integrator.direction ==
                                                         Direction::FrontToBack
                                                     ? "front-to-back"
                                                     : "back-to-front"}};
    if (compare) {
        attrs.push_back({"vdbc.B.volume", volB.path});
        attrs.push_back({"vdbc.B.spec", job.specB.canonical()});
    }
    if (!job.vectorMetrics.empty()) {
        std::string list;
        for (const VectorMetricSpec& m : job.vectorMetrics) list += (list.empty() ? "" : ",") + m.canonical();
        attrs.push_back({"vdbc.vectorMetrics", list});
        attrs.push_back({"vdbc.vectorStop", fmt(vectorStop, 17)});
    }
    for (int i = 0; i < numTau; ++i) {
        attrs.push_back({"vdbc.tau" + std::to_string(i), fmt(settings.integrator.thresholds[size_t(i)], 17)});
    }
    std::string groupList;
    for (const std::string& g : selection.groups()) groupList += (groupList.empty() ? "" : ",") + g;
    // Written for a subset only: the files of the default selection stay as they were
    if (!selection.isAll()) attrs.push_back({"vdbc.metrics", groupList});

    // One image with every channel: A, then B, then B - A
    Image all;
    all.width = camera.width();
    all.height = camera.height();
    for (Image* img : {&sideA.image, &sideB.image, &cmp.diff, &vectors}) {
        for (Channel& c : img->channels) all.channels.push_back(std::move(c));
        img->channels.clear();
    }
    // render.exr, then metrics.vdb, each on the TBB workers (the EXR's blocks of scanlines
    // compressed in parallel, the grids serialised a few at a time). Written at the same time
    // on two threads they were slower on two cores (by 7 ms of 65 ms at 512^2 with every
    // metric, before writeVdb wrote the leaves itself) and took 18 MB more at the peak
    const fs::path exrPath = out / (compare ? "compare.exr" : "render.exr");
    const fs::path vdbPath = out / "metrics.vdb";
    // metrics.vdb: 2D metric grids (active where the ray met the volume) + 3D hit grids. Every
    // grid is built one at a time while the file is written (lazyImageGrid, lazyHitCountGrid):
    // all at once the 2D grids would take about 8x the memory of the images
    openvdb::GridPtrVec grids;
    openvdb::MetaMap meta;
    if (job.writeVdbFile) {
        using Mask = std::vector<uint8_t>;
        auto maskA = std::make_shared<const Mask>(sideA.hitMask);
        auto maskB = std::make_shared<const Mask>(compare ? sideB.hitMask : Mask{});
        Mask any(sideA.hitMask);
        if (compare) {
            for (size_t p = 0; p < any.size(); ++p) any[p] |= sideB.hitMask[p];
        }
        auto maskAny = std::make_shared<const Mask>(std::move(any));
        for (const Channel& c : all.channels) {
            if (c.name.rfind("vec.", 0) == 0) {
                // Active where the metric is defined (its mask channel), the mask where a ray hit
                auto valid = std::make_shared<Mask>(*maskAny);
                if (c.name.rfind("vec.mask.", 0) != 0) {
                    const Channel* m = all.find("vec.mask." + c.name.substr(4));
                    for (size_t p = 0; p < valid->size(); ++p) (*valid)[p] = m->data[p] > 0.5f;
                }
                grids.push_back(lazyImageGrid(c, all.width, all.height, std::move(valid)));
                continue;
            }
            grids.push_back(lazyImageGrid(c, all.width, all.height,
                                          c.name[0] == 'A' ? maskA
                                                           : (c.name[0] == 'B' ? maskB : maskAny)));
        }
        // The hit grids are counted from the voxel lists while they are written, too
        auto addHitGrids = [&](const std::string& prefix, const SideResult& side) {
            for (size_t i = 0; i < side.hitVoxels.size(); ++i) {
                grids.push_back(lazyHitCountGrid(side.hitVoxels[i], *side.hitTransform,
                                                 prefix + "_tau" + std::to_string(i) + "_hits"));
            }
        };
        addHitGrids("A", sideA);
        if (compare) addHitGrids("B", sideB);
        for (const auto& kv : attrs) meta.insertMeta(kv.first, openvdb::StringMetadata(kv.second));
    }
    if (job.writeExrFile) {
        writeExr(exrPath.string(), all, attrs, settings.threads, job.exrCompression);
        record(exrPath);
    }
    if (job.writeVdbFile) {
        writeVdb(vdbPath.string(), grids, meta);
        record(vdbPath);
    }

    // PNG previews
    if (job.writePreviews) {
        const int w = all.width, h = all.height;
        auto plane = [&](const std::string& n) { return all.find(n)->data.data(); };
        auto png = [&](const std::string& name, const Rgb8Image& img) {
            const fs::path p = out / "preview" / (name + ".png");
            writePng(p.string(), img);
            record(p);
        };
        for (const char* side : compare ? std::vector<const char*>{"A", "B"}
                                        : std::vector<const char*>{"A"}) {
            const std::string s(side);
            png(s, colorPreview(plane(s + ".R"), plane(s + ".G"), plane(s + ".B"), w, h));
        }
        if (compare) {
            // Signed difference of luminance (Rec. 709 weights on premultiplied RGB)
            std::vector<float> luma(all.pixelCount());
            float m = 0.0f;
            const float *dr = plane("diff.R"), *dg = plane("diff.G"), *db = plane("diff.B");
            for (size_t p = 0; p < luma.size(); ++p) {
                luma[p] = 0.2126f * dr[p] + 0.7152f * dg[p] + 0.0722f * db[p];
                m = std::max(m, std::abs(luma[p]));
            }
            png("diff.luminance", scalarPreview(luma.data(), w, h, -m, m, ColorMap::Diverging));
        }
        for (size_t i = 0; i < names.size(); ++i) {
            // Sequential maps share one range across the sides so that they compare by eye
            const std::string& n = names[i];
            double lo = statsA[i].min, hi = statsA[i].max;
            if (compare) {
                if (statsB[i].count) {
                    lo = statsA[i].count ? std::min(lo, statsB[i].min) : statsB[i].min;
                    hi = statsA[i].count ? std::max(hi, statsB[i].max) : statsB[i].max;
                }
            }
            const bool colour = n == "R" || n == "G" || n == "B" || n == "A";
            if (colour) lo = 0.0, hi = 1.0;
            for (const char* side : compare ? std::vector<const char*>{"A", "B"}
                                            : std::vector<const char*>{"A"}) {
                if (colour && n != "A") continue; // the colour preview shows R, G, B
                const std::string c = std::string(side) + "." + n;
                png(c, scalarPreview(plane(c), w, h, float(lo), float(hi), ColorMap::Sequential));
            }
            if (compare) {
                const ChannelStats& d = cmp.diffStats[i];
                const double m = d.count ? std::max(std::abs(d.min), std::abs(d.max)) : 0.0;
                png("diff." + n, scalarPreview(plane("diff." + n), w, h, float(-m), float(m),
                                               ColorMap::Diverging));
            }
        }
    }

    // Vector metric previews: dot products of non-negative channels on 0..1 (sequential),
    // correlations and dot products of data that can be negative on -1..1 (diverging)
    if (job.writePreviews) {
        for (const VectorMetricSpec& m : job.vectorMetrics) {
            const Channel* c = all.find(m.name());
            const bool sequential = m.kind == VectorKind::Dot &&
                                    (isUnitRangeChannel(m.channel) ||
                                     std::min(volA.minValue, volB.minValue) >= 0.0f);
            const fs::path p = out / "preview" / (m.name() + ".png");
            writePng(p.string(),
                     scalarPreview(c->data.data(), all.width, all.height, sequential ? 0.0f : -1.0f,
                                   1.0f, sequential ? ColorMap::Sequential : ColorMap::Diverging));
            record(p);
        }
    }

    // Exit status from the threshold policy
    report.exitCode = compare && cmp.image.pixelsOverFail > 0 ? 1 : 0;

    // Extra files (the tool's run.ini) and the summary
    for (const auto& kv : job.extraFiles) {
        const fs::path p = out / kv.first;
        writeTextFile(p.string(), kv.second);
        record(p);
    }
    timings["write"] = secondsSince(t);

    Json summary;
    summary["tool"] = "vdb_compare";
    summary["version"] = VDBC_VERSION;
    summary["command"] = compare ? "compare" : "render";
    Json settingsJson = Json::object();
    for (const auto& kv : job.settingsEcho) settingsJson[kv.first] = kv.second;
    summary["options"] = settingsJson;
    Json tauJson = Json::array();
    for (double x : settings.integrator.thresholds) tauJson.push_back(x);
    Json groupsJson = Json::array();
    for (const std::string& g : selection.groups()) groupsJson.push_back(g);
    summary["effective"] = {
        {"camera", camera.describe()},
        {"resolution", {camera.width(), camera.height()}},
        {"range", {settings.rangeLo, settings.rangeHi}},
        {"opacityUnit", settings.integrator.opacityUnit},
        {"stopOpacity", settings.integrator.stopOpacity},
        {"thresholds", tauJson},
        {"metrics", groupsJson},
        {"direction", settings.integrator.direction == Direction::FrontToBack ? "front-to-back"
                                                                              : "back-to-front"},
        {"transferFunction", {{"name", job.tf.name()}, {"points", job.tf.toText()}}},
        {"failAbove", num(job.failAbove)}};
    Json sides;
    sides["A"] = {{"volume", volumeJsonA}, {"spec", job.specA.canonical()},
                  {"metrics", statsJson(statsA, 2)}};
    if (compare) {
        sides["B"] = {{"volume", volumeJsonB}, {"spec", job.specB.canonical()},
                      {"metrics", statsJson(statsB, 2)}};
        const ImageDiffStats& im = cmp.image;
        summary["difference"] = {
            {"metrics", statsJson(cmp.diffStats, 5)},
            {"image",
             {{"rms", im.rms},
              {"meanAbs", im.meanAbs},
              {"maxAbs", im.maxAbs},
              {"maxPixel", {im.maxX, im.maxY}},
              {"maxChannel", im.maxChannel},
              {"psnr", num(im.psnr)},
              {"failAbove", num(im.failAbove)},
              {"pixelsOverFail", im.pixelsOverFail}}}};
    }
    auto accelJson = [](const AccelerationInfo& a) {
        Json j = {{"skipping", a.skipping ? (a.skipsTransparent ? "zeros+transparent" : "zeros")
                                          : "none"}};
        if (a.skipping) j["skipMargin"] = a.skipMargin;
        if (a.bricks.empty()) {
            j["bricks"] = "none";
        } else {
            j["bricks"] = {{"layout", a.brickLayout}, {"storage", a.bricks},
                           {"count", a.brickCount}, {"bytes", a.brickBytes}};
        }
        return j;
    };
    sides["A"]["acceleration"] = accelJson(accelA);
    if (compare) sides["B"]["acceleration"] = accelJson(accelB);
    summary["sides"] = sides;
    if (!job.vectorMetrics.empty()) {
        Json vec = Json::object();
        for (const VectorMetricSpec& m : job.vectorMetrics) {
            for (const ChannelStats& cs : statsVec) {
                if (cs.name != m.name()) continue;
                vec[m.name()] = {{"spec", m.canonical()}, {"min", num(cs.min)},
                                 {"max", num(cs.max)},    {"mean", num(cs.mean)},
                                 {"count", cs.count}};
            }
        }
        summary["vectorMetrics"] = {{"stopOpacity", vectorStop}, {"metrics", vec}};
    }
    summary["exitCode"] = report.exitCode;
    report.files.push_back("summary.json");
    summary["files"] = report.files;
    if (job.timings) {
        timings["total"] = secondsSince(tStart);
        summary["timings"] = timings;
    }
    report.summaryJson = summary.dump(2) + "\n";
    writeTextFile((out / "summary.json").string(), report.summaryJson);

    // The table for a person
    std::ostringstream table;
    table << "A: " << volA.path << "  " << job.specA.canonical() << "\n";
    if (compare) table << "B: " << volB.path << "  " << job.specB.canonical() << "\n";
    table << "\n"
          << makeTable(names, statsA, compare ? &statsB : nullptr,
                       compare ? &cmp.diffStats : nullptr);
    if (compare) {
        const ImageDiffStats& im = cmp.image;
        table << "\nimage B-A over RGBA: RMS " << fmt(im.rms) << "  mean |d| " << fmt(im.meanAbs)
              << "  max |d| " << fmt(im.maxAbs);
        if (im.maxX >= 0) {
            table << " at (" << im.maxX << "," << im.maxY << ") " << im.maxChannel;
        }
        table << "  PSNR " << (std::isfinite(im.psnr) ? fmt(im.psnr, 4) + " dB" : "inf")
              << "\npixels over --fail-above " << fmt(im.failAbove) << ": " << im.pixelsOverFail
              << "\n";
    }
    if (!job.vectorMetrics.empty()) {
        table << "\nsample vectors (to opacity " << fmt(vectorStop) << ")      min        max       mean  rays\n";
        for (const ChannelStats& cs : statsVec) {
            if (cs.name.rfind("vec.mask.", 0) == 0) continue;
            table << std::left << std::setw(34) << cs.name << std::right << std::setw(10)
                  << fmt(cs.min, 5) << " " << std::setw(10) << fmt(cs.max, 5) << " "
                  << std::setw(10) << fmt(cs.mean, 5) << " " << cs.count << "\n";
        }
    }
    if (job.timings) {
        table << "\ntimings (s):";
        for (auto it = timings.begin(); it != timings.end(); ++it) {
            table << " " << it.key() << " " << fmt(it.value().get<double>(), 4);
        }
        table << "\n";
    }
    table << "\nresults in " << job.outDir << "\n";
    report.table = table.str();
    return report;
}

} // namespace vdbc
