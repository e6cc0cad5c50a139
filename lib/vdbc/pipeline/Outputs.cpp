#include "vdbc/pipeline/Stages.h"
#include "vdbc/core/OutputSet.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Text.h"
#include "vdbc/integrate/ThresholdSpec.h"
#include "vdbc/io/ExrIO.h"
#include "vdbc/io/GridIO.h"
#include "vdbc/io/Preview.h"
#include "vdbc/pipeline/ResultFiles.h"

#include <tbb/task_group.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <sstream>

namespace vdbc {
namespace pipeline {

namespace fs = std::filesystem;

namespace {

/// The shortest text that reads back as exactly @a x as a float (0.1, not 0.100000001)
std::string shortestFloat(float x)
{
    for (int digits = 1; digits <= 9; ++digits) {
        std::ostringstream s;
        s << std::setprecision(digits) << x;
        if (std::strtof(s.str().c_str(), nullptr) == x) return s.str();
    }
    return shortest(x);
}

/// The settings echoed into every file's metadata (as strings; ResultFiles.h's
/// writeResultExr() stores the numbers of the EXR's as float attributes)
StringAttributes fileAttributes(const Job& job, const Scene& scene, const Rendered& r)
{
    const bool compare = job.mode == JobMode::Compare;
    const RenderSettings& settings = scene.settings;
    StringAttributes attrs = {{"vdbc.version", VDBC_VERSION},
                              {"vdbc.command", compare ? "compare" : "render"},
                              {"vdbc.A.volume", r.pathA},
                              {"vdbc.A.spec", job.specA.canonical()},
                              {"vdbc.camera", scene.camera.describe()},
                              {"vdbc.transferFunction", job.tf.toText()},
                              {"vdbc.range", shortestFloat(settings.rangeLo) + "," + shortestFloat(settings.rangeHi)},
                              {"vdbc.opacityUnit", shortest(settings.integrator.opacityUnit)},
                              {"vdbc.stopOpacity", shortest(settings.integrator.stopOpacity)},
                              {"vdbc.direction", settings.integrator.direction ==
                                                         Direction::FrontToBack
                                                     ? "front-to-back"
                                                     : "back-to-front"}};
    if (compare) {
        attrs.push_back({"vdbc.B.volume", r.pathB});
        attrs.push_back({"vdbc.B.spec", job.specB.canonical()});
    }
    if (!job.vectorMetrics.empty()) {
        std::string list;
        for (const VectorMetricSpec& m : job.vectorMetrics) list += (list.empty() ? "" : ",") + m.canonical();
        attrs.push_back({"vdbc.vectorMetrics", list});
        attrs.push_back({"vdbc.vectorStop", shortest(scene.vectorStop)});
    }
    const std::vector<std::string> tauSpecs = thresholdSpecTexts(settings.integrator);
    for (int i = 0; i < scene.numTau; ++i) {
        // An opacity threshold as its number, a colour one as QUANTITY:VALUE (ThresholdSpec.h)
        attrs.push_back({"vdbc.tau" + std::to_string(i),
                         tauSpecs[size_t(i)].find(':') == std::string::npos
                             ? shortest(settings.integrator.thresholds[size_t(i)])
                             : tauSpecs[size_t(i)]});
    }
    std::string groupList;
    for (const std::string& g : settings.metrics.groups()) groupList += (groupList.empty() ? "" : ",") + g;
    // Written for a subset only: the files of the default selection stay as they were
    if (!settings.metrics.isAll()) attrs.push_back({"vdbc.metrics", groupList});
    return attrs;
}

/// preview/*.png: the pictures of ResultFiles.h (colour images, differences, every metric
/// with its colour bar, plots, sheet, height fields), then the vector metrics
void writePreviews(const Job& job, const Scene& scene, const Rendered& r, const Statistics& st,
                   const Image& all, const std::function<void(const fs::path&)>& record)
{
    const bool compare = job.mode == JobMode::Compare;
    const fs::path out(job.outDir);
    const int w = all.width, h = all.height;
    PictureInputs in;
    in.all = &all;
    in.compare = compare;
    in.names = scene.names;
    in.maskA = &r.a.hitMask;
    in.maskB = compare ? &r.b.hitMask : nullptr;
    in.labelA = "A " + job.specA.canonical();
    in.labelB = "B " + job.specB.canonical();
    for (const std::string& p : writePictures((out / "preview").string(), in, job.outputs)) record(p);
    auto png = [&](const std::string& name, const Rgb8Image& img) {
        const fs::path p = out / "preview" / (name + ".png");
        writePng(p.string(), img);
        record(p);
    };
    // Vector metrics: dot products of non-negative channels on 0..1 (sequential), correlations
    // and dot products of data that can be negative on -1..1 (diverging)
    for (const VectorMetricSpec& m : job.vectorMetrics) {
        const Channel* c = all.find(m.name());
        const bool sequential = m.kind == VectorKind::Dot &&
                                (isUnitRangeChannel(m.channel) || r.minValue >= 0.0f);
        png(m.name(), scalarPreview(c->data.data(), w, h, sequential ? 0.0f : -1.0f, 1.0f,
                                    sequential ? ColorMap::Sequential : ColorMap::Diverging));
    }
}

} // namespace

std::vector<std::string> outputNames(const Job& job)
{
    // Every name a run writes, whatever this job writes: an earlier run's render.exr does not
    // stay beside a new compare's summary.json
    std::vector<std::string> names{"summary.json", "compare.exr", "render.exr", "metrics.vdb",
                                   "preview", "run.ini", "report.html",
                                   "tile.json", "tile.bin"}; // (TileRun.h)
    for (const auto& kv : job.extraFiles) {
        if (std::find(names.begin(), names.end(), kv.first) == names.end()) names.push_back(kv.first);
    }
    return names;
}

void checkOutputsSpareInputs(const Job& job, const Volumes& volumes)
{
    std::vector<InputFile> inputs;
    for (const std::string& f : volumes.a.files) inputs.push_back({"volume A", f});
    for (const std::string& f : volumes.b.files) inputs.push_back({"volume B", f});
    for (const auto& [role, path] : job.inputFiles) inputs.push_back({role, path});
    std::vector<std::string> outputs = outputNames(job);
    outputs.push_back("preview/A.png"); // (a symlinked preview/ is refused)
    checkInputsSpared(inputs, job.outDir, outputs);
}

void writeOutputs(const Job& job, const Scene& scene, Rendered& rendered, Statistics& stats,
                  Report& report)
{
    const bool compare = job.mode == JobMode::Compare;
    const fs::path out(job.outDir);
    auto record = [&](const fs::path& p) { report.files.push_back(p.lexically_relative(out).string()); };
    if (job.writePreviews) checkPictureNames(scene.names, job.outputs); // before any file
    const StringAttributes attrs = fileAttributes(job, scene, rendered);

    // One image with every channel: A, then B, then B - A, then the vector metrics
    Image all;
    all.width = scene.camera.width();
    all.height = scene.camera.height();
    for (Image* img : {&rendered.a.image, &rendered.b.image, &stats.cmp.diff, &rendered.vectors}) {
        for (Channel& c : img->channels) all.channels.push_back(std::move(c));
        img->channels.clear();
    }
    // The EXR, metrics.vdb and the pictures are independent files, written at once: the EXR's
    // blocks of scanlines compressed on OpenEXR's workers, the grids and the pictures on the
    // TBB workers. Each file's bytes are those of writing them one after the other (as with
    // --threads 1, where the tasks run in turn); report.files lists them in that order
    const fs::path exrPath = out / (compare ? "compare.exr" : "render.exr");
    const fs::path vdbPath = out / "metrics.vdb";
    openvdb::GridPtrVec grids;
    openvdb::MetaMap meta;
    if (job.writeVdbFile) {
        grids = resultGrids(all, rendered.a, compare ? &rendered.b : nullptr,
                            scene.settings.integrator.thresholds, job.outputs);
        for (const auto& kv : attrs) meta.insertMeta(kv.first, openvdb::StringMetadata(kv.second));
    }
    const Logger log{job};
    tbb::task_group writers;
    if (job.writeExrFile) {
        log.stage("writing " + exrPath.filename().string());
        writers.run([&] {
            writeResultExr(exrPath.string(), all, compare, scene.camera, attrs, job.outputs,
                           scene.settings.threads, job.exrCompression);
        });
    }
    if (job.writeVdbFile) {
        log.stage("writing metrics.vdb");
        writers.run([&] { writeVdb(vdbPath.string(), grids, meta); });
    }
    std::vector<fs::path> pictures;
    if (job.writePreviews) {
        log.stage("writing previews");
        writers.run([&] {
            writePreviews(job, scene, rendered, stats, all,
                          [&](const fs::path& p) { pictures.push_back(p); });
        });
    }
    writers.wait();
    if (job.writeExrFile) record(exrPath);
    if (job.writeVdbFile) record(vdbPath);
    for (const fs::path& p : pictures) record(p);

    // Extra files (the tool's run.ini)
    for (const auto& kv : job.extraFiles) {
        const fs::path p = out / kv.first;
        writeTextFile(p.string(), kv.second);
        record(p);
    }
    rendered.written = std::move(all); // report.html reads them after the summary
}

} // namespace pipeline
} // namespace vdbc
