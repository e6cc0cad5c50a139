#include "vdbc/pipeline/Stages.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/io/ExrIO.h"
#include "vdbc/io/GridIO.h"
#include "vdbc/io/Preview.h"

#include <cmath>
#include <filesystem>

namespace vdbc {
namespace pipeline {

namespace fs = std::filesystem;

namespace {

/// The settings echoed into every file's metadata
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
                              {"vdbc.range", fmt(settings.rangeLo, 9) + "," + fmt(settings.rangeHi, 9)},
                              {"vdbc.opacityUnit", fmt(settings.integrator.opacityUnit, 17)},
                              {"vdbc.stopOpacity", fmt(settings.integrator.stopOpacity, 17)},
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
        attrs.push_back({"vdbc.vectorStop", fmt(scene.vectorStop, 17)});
    }
    for (int i = 0; i < scene.numTau; ++i) {
        attrs.push_back({"vdbc.tau" + std::to_string(i),
                         fmt(settings.integrator.thresholds[size_t(i)], 17)});
    }
    std::string groupList;
    for (const std::string& g : settings.metrics.groups()) groupList += (groupList.empty() ? "" : ",") + g;
    // Written for a subset only: the files of the default selection stay as they were
    if (!settings.metrics.isAll()) attrs.push_back({"vdbc.metrics", groupList});
    return attrs;
}

/// metrics.vdb's grids: the 2D metric grids (active where the ray met the volume) and the 3D
/// hit grids. Every grid is built one at a time while the file is written (lazyImageGrid,
/// lazyHitCountGrid): all at once the 2D grids would take about 8x the memory of the images.
openvdb::GridPtrVec metricGrids(bool compare, const Image& all, const SideResult& a,
                                const SideResult& b)
{
    openvdb::GridPtrVec grids;
    using Mask = std::vector<uint8_t>;
    auto maskA = std::make_shared<const Mask>(a.hitMask);
    auto maskB = std::make_shared<const Mask>(compare ? b.hitMask : Mask{});
    Mask any(a.hitMask);
    if (compare) {
        for (size_t p = 0; p < any.size(); ++p) any[p] |= b.hitMask[p];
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
    addHitGrids("A", a);
    if (compare) addHitGrids("B", b);
    return grids;
}

/// preview/*.png: the colour images, the signed luminance difference, every metric of each side
/// and of B - A, the vector metrics
void writePreviews(const Job& job, const Scene& scene, const Rendered& r, const Statistics& st,
                   const Image& all, const std::function<void(const fs::path&)>& record)
{
    const bool compare = job.mode == JobMode::Compare;
    const fs::path out(job.outDir);
    const int w = all.width, h = all.height;
    auto plane = [&](const std::string& n) { return all.find(n)->data.data(); };
    auto png = [&](const std::string& name, const Rgb8Image& img) {
        const fs::path p = out / "preview" / (name + ".png");
        writePng(p.string(), img);
        record(p);
    };
    const std::vector<const char*> sides =
        compare ? std::vector<const char*>{"A", "B"} : std::vector<const char*>{"A"};
    for (const char* side : sides) {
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
    for (size_t i = 0; i < scene.names.size(); ++i) {
        // Sequential maps share one range across the sides so that they compare by eye
        const std::string& n = scene.names[i];
        double lo = st.a[i].min, hi = st.a[i].max;
        if (compare && st.b[i].count) {
            lo = st.a[i].count ? std::min(lo, st.b[i].min) : st.b[i].min;
            hi = st.a[i].count ? std::max(hi, st.b[i].max) : st.b[i].max;
        }
        const bool colour = n == "R" || n == "G" || n == "B" || n == "A";
        if (colour) lo = 0.0, hi = 1.0;
        for (const char* side : sides) {
            if (colour && n != "A") continue; // the colour preview shows R, G, B
            const std::string c = std::string(side) + "." + n;
            png(c, scalarPreview(plane(c), w, h, float(lo), float(hi), ColorMap::Sequential));
        }
        if (compare) {
            const ChannelStats& d = st.cmp.diffStats[i];
            const double m = d.count ? std::max(std::abs(d.min), std::abs(d.max)) : 0.0;
            png("diff." + n, scalarPreview(plane("diff." + n), w, h, float(-m), float(m),
                                           ColorMap::Diverging));
        }
    }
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

void writeOutputs(const Job& job, const Scene& scene, Rendered& rendered, Statistics& stats,
                  Report& report)
{
    const bool compare = job.mode == JobMode::Compare;
    const fs::path out(job.outDir);
    auto record = [&](const fs::path& p) { report.files.push_back(p.lexically_relative(out).string()); };
    const StringAttributes attrs = fileAttributes(job, scene, rendered);

    // One image with every channel: A, then B, then B - A, then the vector metrics
    Image all;
    all.width = scene.camera.width();
    all.height = scene.camera.height();
    for (Image* img : {&rendered.a.image, &rendered.b.image, &stats.cmp.diff, &rendered.vectors}) {
        for (Channel& c : img->channels) all.channels.push_back(std::move(c));
        img->channels.clear();
    }
    // The EXR, then metrics.vdb, each on the TBB workers (the EXR's blocks of scanlines
    // compressed in parallel, the grids serialised a few at a time), one after the other: the
    // peak memory of one writer at a time
    const fs::path exrPath = out / (compare ? "compare.exr" : "render.exr");
    const fs::path vdbPath = out / "metrics.vdb";
    openvdb::GridPtrVec grids;
    openvdb::MetaMap meta;
    if (job.writeVdbFile) {
        grids = metricGrids(compare, all, rendered.a, rendered.b);
        for (const auto& kv : attrs) meta.insertMeta(kv.first, openvdb::StringMetadata(kv.second));
    }
    if (job.writeExrFile) {
        writeExr(exrPath.string(), all, attrs, scene.settings.threads, job.exrCompression);
        record(exrPath);
    }
    if (job.writeVdbFile) {
        writeVdb(vdbPath.string(), grids, meta);
        record(vdbPath);
    }
    if (job.writePreviews) writePreviews(job, scene, rendered, stats, all, record);

    // Extra files (the tool's run.ini)
    for (const auto& kv : job.extraFiles) {
        const fs::path p = out / kv.first;
        writeTextFile(p.string(), kv.second);
        record(p);
    }
}

} // namespace pipeline
} // namespace vdbc
