#include "vdbc/pipeline/Stages.h"

#include <cmath>
#include <iomanip>
#include <sstream>

namespace vdbc {
namespace pipeline {

namespace {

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

Json accelerationJson(const AccelerationInfo& a)
{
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
}

const char* directionName(Direction d)
{
    return d == Direction::FrontToBack ? "front-to-back" : "back-to-front";
}

/// The paper's Table 6.1: per metric, min/max/mean of each side and of B - A
std::string metricTable(const std::vector<std::string>& names, const std::vector<ChannelStats>& a,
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

Json summarise(const Job& job, const Scene& scene, const Rendered& r, const Statistics& st,
               const Report& report, const StageTimes* times)
{
    const bool compare = job.mode == JobMode::Compare;
    const RenderSettings& settings = scene.settings;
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
    for (const std::string& g : settings.metrics.groups()) groupsJson.push_back(g);
    summary["effective"] = {
        {"camera", scene.camera.describe()},
        {"resolution", {scene.camera.width(), scene.camera.height()}},
        {"range", {settings.rangeLo, settings.rangeHi}},
        {"opacityUnit", settings.integrator.opacityUnit},
        {"stopOpacity", settings.integrator.stopOpacity},
        {"thresholds", tauJson},
        {"metrics", groupsJson},
        {"direction", directionName(settings.integrator.direction)},
        {"transferFunction", {{"name", job.tf.name()}, {"points", job.tf.toText()}}},
        {"failAbove", num(job.failAbove)}};
    Json sides;
    sides["A"] = {{"volume", r.volumeA}, {"spec", job.specA.canonical()},
                  {"metrics", statsJson(st.a, 2)}};
    if (compare) {
        sides["B"] = {{"volume", r.volumeB}, {"spec", job.specB.canonical()},
                      {"metrics", statsJson(st.b, 2)}};
        const ImageDiffStats& im = st.cmp.image;
        summary["difference"] = {
            {"metrics", statsJson(st.cmp.diffStats, 5)},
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
    sides["A"]["acceleration"] = accelerationJson(r.accelA);
    if (compare) sides["B"]["acceleration"] = accelerationJson(r.accelB);
    summary["sides"] = sides;
    if (!job.vectorMetrics.empty()) {
        Json vec = Json::object();
        for (const VectorMetricSpec& m : job.vectorMetrics) {
            for (const ChannelStats& cs : st.vectors) {
                if (cs.name != m.name()) continue;
                vec[m.name()] = {{"spec", m.canonical()}, {"min", num(cs.min)},
                                 {"max", num(cs.max)},    {"mean", num(cs.mean)},
                                 {"count", cs.count}};
            }
        }
        summary["vectorMetrics"] = {{"stopOpacity", scene.vectorStop}, {"metrics", vec}};
    }
    summary["exitCode"] = report.exitCode;
    summary["files"] = report.files;
    if (times) {
        Json t = Json::object();
        for (const auto& kv : times->times()) t[kv.first] = kv.second;
        summary["timings"] = t;
    }
    return summary;
}

std::string formatTable(const Job& job, const Scene& scene, const Rendered& r,
                        const Statistics& st, const StageTimes* times)
{
    const bool compare = job.mode == JobMode::Compare;
    std::ostringstream table;
    table << "A: " << r.pathA << "  " << job.specA.canonical() << "\n";
    if (compare) table << "B: " << r.pathB << "  " << job.specB.canonical() << "\n";
    table << "\n"
          << metricTable(scene.names, st.a, compare ? &st.b : nullptr,
                         compare ? &st.cmp.diffStats : nullptr);
    if (compare) {
        const ImageDiffStats& im = st.cmp.image;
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
        table << "\nsample vectors (to opacity " << fmt(scene.vectorStop)
              << ")      min        max       mean  rays\n";
        for (const ChannelStats& cs : st.vectors) {
            if (cs.name.rfind("vec.mask.", 0) == 0) continue;
            table << std::left << std::setw(34) << cs.name << std::right << std::setw(10)
                  << fmt(cs.min, 5) << " " << std::setw(10) << fmt(cs.max, 5) << " "
                  << std::setw(10) << fmt(cs.mean, 5) << " " << cs.count << "\n";
        }
    }
    if (times) {
        table << "\ntimings (s):";
        for (const auto& kv : times->times()) table << " " << kv.first << " " << fmt(kv.second, 4);
        table << "\n";
    }
    table << "\nresults in " << job.outDir << "\n";
    return table.str();
}

} // namespace pipeline
} // namespace vdbc
