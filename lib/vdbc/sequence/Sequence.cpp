#include "vdbc/sequence/Sequence.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/core/InputChecks.h"
#include "vdbc/core/Text.h"
#include "vdbc/io/Figure.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>

namespace vdbc {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

/// One frame of the sequence summary: its flat statistics (the columns of sequence.csv)
struct FrameRecord
{
    int frame = 0;
    std::string status;           ///< "done" (run now, resumed or read from its folder) or "missing"
    int exitCode = 0;
    std::string result, line;     ///< the gates' result word and verdict line
    Json worstPixel;              ///< the image's largest |B - A| (compare), or null
    Json gate;                    ///< the first gate at the frame's level, or null
    std::vector<std::pair<std::string, Json>> columns; ///< "image.rms" -> 0.01, ...
    std::vector<std::string> defaultPlot; ///< sequence.png's columns when --plot is not given
};

/// The text of a frame's file @a p, empty when there is none; a FIFO, a device or a file over
/// kMaxTextFileBytes is an InputError (readTextFile)
std::string readFile(const fs::path& p)
{
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(p, ec))) return {};
    return readTextFile(p.string(), "a frame's results");
}

void addStats(FrameRecord& r, const std::string& prefix, const Json& metrics)
{
    if (!metrics.is_object()) return;
    for (const auto& [name, st] : metrics.items()) {
        for (const char* k : {"min", "max", "mean", "count"}) {
            if (st.contains(k)) r.columns.emplace_back(prefix + name + "." + k, st[k]);
        }
    }
}

FrameRecord recordFromSummaryUnchecked(int frame, const std::string& status, const Json& s);

/// The record of frame @a frame from its summary.json content @a s, read from @a where.
/// @throw InputError naming @a where when a field has another type than the schema's
FrameRecord recordFromSummary(int frame, const std::string& status, const Json& s, const std::string& where)
{
    try {
        return recordFromSummaryUnchecked(frame, status, s);
    } catch (const nlohmann::json::exception& e) {
        throw InputError("'" + where + "' is malformed: " + e.what());
    }
}

/// The record of a `diff` frame: per grid NAME the columns NAME.valueDiffers, NAME.onlyA,
/// NAME.onlyB, NAME.union (voxel counts), NAME.d.maxAbs, NAME.d.mean, NAME.d.rms, NAME.psnr and
/// NAME.gate (pass, warn, fail); the worst voxel is the largest |d| of any compared grid
FrameRecord diffRecord(int frame, const std::string& status, const Json& s)
{
    FrameRecord r;
    r.frame = frame;
    r.status = status;
    const Json& gate = s.at("gate");
    r.exitCode = gate.at("exitCode").get<int>();
    const std::string level = gate.at("level").get<std::string>();
    r.result = level == "fail" ? "FAILURE" : level == "warn" ? "WARNING" : "PASS";
    r.gate = nullptr;
    double worstAbs = 0.0; // a frame without any |d| > 0 has no worst voxel
    for (const Json& g : s.at("grids")) {
        const std::string name = g.at("name").get<std::string>();
        const std::string p = name + ".";
        const Json& v = g.at("voxels");
        for (const char* k : {"valueDiffers", "onlyA", "onlyB", "union"}) r.columns.emplace_back(p + k, v.at(k));
        const Json& d = g.at("d");
        for (const char* k : {"maxAbs", "mean", "rms"}) r.columns.emplace_back(p + "d." + k, d.at(k));
        r.columns.emplace_back(p + "psnr", g.at("psnr"));
        const Json& gg = g.at("gate");
        r.columns.emplace_back(p + "gate", gg.at("level"));
        const bool compared = g.at("compared").get<bool>();
        if (compared && r.defaultPlot.empty()) r.defaultPlot = {p + "d.maxAbs", p + "d.rms"};
        if (compared && d.at("maxAbs").is_number() && d.at("maxAbs").get<double>() > worstAbs) {
            worstAbs = d.at("maxAbs").get<double>();
            r.worstPixel = {{"grid", name}, {"ijk", d.at("maxIjk")}, {"world", d.at("maxWorld")},
                            {"absDifference", d.at("maxAbs")}};
        }
        if (r.exitCode > 0 && r.gate.is_null() && gg.at("level").get<std::string>() == level) {
            const std::string why = gg.at("reason").get<std::string>();
            r.line = r.result + ": grid '" + name + "': " + why;
            r.gate = {{"text", why}, {"grid", name}, {"worst", compared ? d.at("maxAbs") : Json(nullptr)},
                      {"voxel", compared ? d.at("maxIjk") : Json(nullptr)}};
        }
    }
    if (r.line.empty()) r.line = r.result;
    r.columns.emplace_back("gate", r.gate.is_null() ? Json("") : r.gate["text"]);
    r.columns.emplace_back("gate.worst", r.gate.is_null() ? Json(nullptr) : r.gate["worst"]);
    if (r.defaultPlot.empty()) r.defaultPlot = {r.columns.front().first}; // no grid compared
    return r;
}

FrameRecord recordFromSummaryUnchecked(int frame, const std::string& status, const Json& s)
{
    if (s.is_object() && s.contains("command") && s["command"] == "diff") return diffRecord(frame, status, s);
    FrameRecord r;
    r.frame = frame;
    r.status = status;
    r.exitCode = s.value("exitCode", 0);
    const Json& gates = s.contains("gates") ? s["gates"] : Json::object();
    r.result = gates.value("result", std::string("PASS"));
    r.line = gates.value("line", std::string());
    if (s.contains("difference")) {
        const Json& im = s["difference"]["image"];
        for (const char* k : {"rms", "meanAbs", "maxAbs"}) r.columns.emplace_back(std::string("image.") + k, im[k]);
        r.columns.emplace_back("image.maxX", im["maxPixel"][0]);
        r.columns.emplace_back("image.maxY", im["maxPixel"][1]);
        r.columns.emplace_back("image.maxChannel", im["maxChannel"]);
        r.columns.emplace_back("image.psnr", im["psnr"]);
        r.worstPixel = {{"x", im["maxPixel"][0]}, {"y", im["maxPixel"][1]},
                        {"channel", im["maxChannel"]}, {"absDifference", im["maxAbs"]}};
    }
    r.gate = nullptr;
    if (gates.contains("gates")) {
        for (const Json& g : gates["gates"]) {
            if (g.value("result", std::string()) != r.result || r.exitCode == 0) continue;
            r.gate = {{"text", g["text"]}, {"worst", g["worst"]["value"]}, {"pixel", g["worst"]["pixel"]},
                      {"channel", g["worst"]["channel"]}};
            break;
        }
    }
    r.columns.emplace_back("gate", r.gate.is_null() ? Json("") : r.gate["text"]);
    r.columns.emplace_back("gate.worst", r.gate.is_null() ? Json(nullptr) : r.gate["worst"]);
    const Json gatePixel = r.gate.is_null() ? Json(nullptr) : r.gate["pixel"];
    r.columns.emplace_back("gate.worstX", gatePixel.is_array() ? gatePixel[0] : Json(nullptr));
    r.columns.emplace_back("gate.worstY", gatePixel.is_array() ? gatePixel[1] : Json(nullptr));
    if (s.contains("sides")) {
        for (const char* side : {"A", "B"}) {
            if (s["sides"].contains(side)) addStats(r, std::string(side) + ".", s["sides"][side]["metrics"]);
        }
    }
    if (s.contains("difference")) addStats(r, "diff.", s["difference"]["metrics"]);
    if (s.contains("vectorMetrics")) addStats(r, "", s["vectorMetrics"]["metrics"]);
    r.defaultPlot = s.contains("difference") ? std::vector<std::string>{"image.rms", "image.maxAbs"}
                                             : std::vector<std::string>{"A.A.mean"};
    return r;
}

const Json* column(const FrameRecord& r, const std::string& name)
{
    for (const auto& kv : r.columns) {
        if (kv.first == name) return &kv.second;
    }
    return nullptr;
}

double columnNumber(const FrameRecord& r, const std::string& name)
{
    const Json* v = column(r, name);
    return v && v->is_number() ? v->get<double>() : std::numeric_limits<double>::quiet_NaN();
}

/// The text of a CSV cell: numbers in shortest round-trip form (as summary.json has them),
/// null empty, text quoted when it holds a comma or a quote
std::string csvCell(const Json& v)
{
    if (v.is_null()) return "";
    if (v.is_string()) {
        const std::string s = v.get<std::string>();
        if (s.find_first_of(",\"\n") == std::string::npos) return s;
        std::string q = "\"";
        for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
        return q + "\"";
    }
    return v.dump();
}

struct Summary
{
    std::vector<FrameRecord> records; ///< ascending frames, missing ones included
    int worst = -1;                   ///< index into records
    int exitCode = 0;
};

/// The worst frame: the highest exit code, then the largest value of the first plotted column,
/// then the earliest frame
void findWorst(Summary& s, const std::string& key)
{
    for (size_t i = 0; i < s.records.size(); ++i) {
        const FrameRecord& r = s.records[i];
        if (r.status == "missing") continue;
        s.exitCode = std::max(s.exitCode, r.exitCode);
        if (s.worst < 0) {
            s.worst = int(i);
            continue;
        }
        const FrameRecord& w = s.records[size_t(s.worst)];
        const double v = columnNumber(r, key), wv = columnNumber(w, key);
        if (r.exitCode > w.exitCode || (r.exitCode == w.exitCode && v > wv)) s.worst = int(i);
    }
}

/// @throw UsageError when a --plot column is not one of @a r's
void checkPlotColumns(const std::vector<std::string>& plot, const FrameRecord& r)
{
    std::vector<std::string> valid;
    for (const auto& kv : r.columns) valid.push_back(kv.first);
    for (const std::string& p : plot) {
        if (!column(r, p)) {
            throw UsageError("--plot '" + p + "' is not a column of sequence.csv" + didYouMean(p, valid) +
                             "; valid columns: " + join(valid, ", "));
        }
    }
}

std::vector<std::string> plotColumns(const std::vector<std::string>& plot, const Summary& s)
{
    for (const FrameRecord& r : s.records) {
        if (r.status != "missing") {
            checkPlotColumns(plot, r);
            break;
        }
    }
    if (!plot.empty()) return plot;
    for (const FrameRecord& r : s.records) {
        if (r.status != "missing" && !r.defaultPlot.empty()) return r.defaultPlot;
    }
    return {"A.A.mean"};
}

std::string verdictOf(const Summary& s, size_t missing)
{
    int ran = 0;
    for (const FrameRecord& r : s.records) ran += r.status == "missing" ? 0 : 1;
    const std::string tail = missing ? ", " + std::to_string(missing) + " missing frame" +
                                           (missing > 1 ? "s" : "") + " skipped"
                                     : "";
    if (s.exitCode == 0 || s.worst < 0) {
        return "PASS (" + std::to_string(ran) + " frame" + (ran == 1 ? "" : "s") + tail + ")";
    }
    const FrameRecord& w = s.records[size_t(s.worst)];
    int atLevel = 0;
    for (const FrameRecord& r : s.records) atLevel += r.status != "missing" && r.exitCode == w.exitCode ? 1 : 0;
    const std::string word = w.exitCode >= 2 ? "FAILURE" : "WARNING";
    std::string reason = w.line;
    const size_t colon = reason.find(": ");
    if (colon != std::string::npos) reason = reason.substr(colon + 2);
    return word + ": frame " + std::to_string(w.frame) + " (" + std::to_string(atLevel) + " of " +
           std::to_string(ran) + " frames " + (w.exitCode >= 2 ? "failed" : "warned") + tail + "): " + reason;
}

/// sequence.json, sequence.csv, sequence.png into @a outDir; @return sequence.json's content
std::string writeSummary(const std::string& outDir, const Summary& s, const std::vector<std::string>& plot,
                         const std::string& command, const std::string& verdict, bool write)
{
    // Every column of any frame, in the order first met
    std::vector<std::string> names;
    std::set<std::string> seen;
    for (const FrameRecord& r : s.records) {
        for (const auto& kv : r.columns) {
            if (seen.insert(kv.first).second) names.push_back(kv.first);
        }
    }
    Json frames = Json::array();
    std::vector<int> missing;
    std::ostringstream csv;
    csv << "frame,status,exitCode,result";
    for (const std::string& n : names) csv << "," << csvCell(n);
    csv << "\n";
    for (const FrameRecord& r : s.records) {
        if (r.status == "missing") missing.push_back(r.frame);
        Json stats = Json::object();
        for (const auto& kv : r.columns) stats[kv.first] = kv.second;
        Json f = {{"frame", r.frame}, {"status", r.status}, {"folder", frameFolder(r.frame)}};
        if (r.status != "missing") {
            f["exitCode"] = r.exitCode;
            f["result"] = r.result;
            f["line"] = r.line;
            f["worstPixel"] = r.worstPixel;
            f["gate"] = r.gate;
            f["statistics"] = stats;
        }
        frames.push_back(f);
        csv << r.frame << "," << r.status << ",";
        if (r.status != "missing") csv << r.exitCode << "," << csvCell(r.result);
        else csv << ",";
        for (const std::string& n : names) {
            const Json* v = column(r, n);
            csv << "," << (v ? csvCell(*v) : std::string());
        }
        csv << "\n";
    }
    Json j;
    j["schemaVersion"] = 1;
    j["tool"] = "vdb_compare";
    j["version"] = VDBC_VERSION;
    j["command"] = command;
    j["frames"] = frames;
    j["framesMissing"] = missing;
    j["worstFrame"] = s.worst >= 0 ? Json(s.records[size_t(s.worst)].frame) : Json(nullptr);
    j["exitCode"] = s.exitCode;
    j["line"] = verdict;
    j["plot"] = plot;
    j["files"] = {"sequence.json", "sequence.csv", "sequence.png"};
    const std::string text = j.dump(2) + "\n";
    if (!write) return text;
    writeTextFile((fs::path(outDir) / "sequence.csv").string(), csv.str());
    std::vector<std::vector<Rgb8Image>> rows;
    const double markX = s.worst >= 0 ? double(s.records[size_t(s.worst)].frame) : std::nan("");
    const std::string markLabel = s.worst >= 0 ? "worst: frame " + std::to_string(s.records[size_t(s.worst)].frame) : "";
    for (const std::string& name : plot) {
        std::vector<double> x, y;
        for (const FrameRecord& r : s.records) {
            x.push_back(double(r.frame));
            y.push_back(columnNumber(r, name)); // NaN for missing frames: a break in the line
        }
        rows.push_back({linePlot(x, y, name, "frame", markX, markLabel)});
    }
    writePng((fs::path(outDir) / "sequence.png").string(), composeSheet(rows, "vdb_compare " + command + " over frames"));
    writeTextFile((fs::path(outDir) / "sequence.json").string(), text);
    return text;
}

std::string tableOf(const Summary& s, const std::vector<std::string>& plot)
{
    std::ostringstream t;
    t << std::left << std::setw(8) << "frame" << std::setw(10) << "result";
    for (const std::string& p : plot) t << std::right << std::setw(16) << p;
    bool voxels = false; // a diff's worst voxel, else a compare's worst pixel
    for (const FrameRecord& r : s.records) voxels = voxels || (r.worstPixel.is_object() && r.worstPixel.contains("ijk"));
    t << (voxels ? "  worst voxel\n" : "  worst pixel\n");
    for (const FrameRecord& r : s.records) {
        t << std::left << std::setw(8) << r.frame << std::setw(10) << (r.status == "missing" ? "missing" : r.result);
        for (const std::string& p : plot) {
            const double v = columnNumber(r, p);
            std::ostringstream c;
            if (std::isnan(v)) c << "-";
            else c << std::setprecision(6) << v;
            t << std::right << std::setw(16) << c.str();
        }
        if (r.worstPixel.is_object() && r.worstPixel.contains("ijk") && r.worstPixel["ijk"].is_array()) {
            const Json& ijk = r.worstPixel["ijk"];
            t << "  (" << ijk[0].dump() << "," << ijk[1].dump() << "," << ijk[2].dump() << ") "
              << r.worstPixel["grid"].get<std::string>();
        } else if (r.worstPixel.is_object() && r.worstPixel.contains("x") && r.worstPixel["x"].is_number() &&
                   r.worstPixel["x"].get<int>() >= 0) {
            t << "  (" << r.worstPixel["x"].dump() << "," << r.worstPixel["y"].dump() << ") "
              << r.worstPixel["channel"].get<std::string>();
        }
        t << "\n";
    }
    return t.str();
}

SequenceReport finishReport(const std::string& outDir, Summary& s, const std::vector<std::string>& plotIn,
                            const std::string& command, size_t missing, bool write)
{
    const std::vector<std::string> plot = plotColumns(plotIn, s);
    findWorst(s, plot.front());
    SequenceReport report;
    report.exitCode = s.exitCode;
    report.verdict = verdictOf(s, missing);
    report.sequenceJson = writeSummary(outDir, s, plot, command, report.verdict, write);
    report.table = tableOf(s, plot) + (write ? "\nresults in " + outDir + " (sequence.json, sequence.csv, sequence.png)\n" : "");
    return report;
}

Json parseSummary(const std::string& text, const std::string& where)
{
    try {
        return Json::parse(text);
    } catch (const std::exception& e) {
        throw InputError("'" + where + "' is not a summary.json: " + e.what());
    }
}

std::string runIniOf(const Job& job)
{
    for (const auto& kv : job.extraFiles) {
        if (kv.first == "run.ini") return kv.second;
    }
    return {};
}

/// The frame's error, of the same type, prefixed by the frame
template<class E>
[[noreturn]] void rethrowForFrame(const E& e, int frame)
{
    throw E("frame " + std::to_string(frame) + ": " + e.what());
}

} // namespace

std::string frameFolder(int frame)
{
    char buf[32];
    std::snprintf(buf, sizeof buf, "frames/%04d", frame);
    return buf;
}

SequenceReport runSequence(const SequenceJob& job)
{
    const std::optional<FramePattern> pa = parseFramePattern(job.volumeA);
    const std::optional<FramePattern> pb = job.volumeB.empty() ? std::nullopt : parseFramePattern(job.volumeB);
    if (!pa && !pb) {
        throw UsageError("a sequence needs a frame token (####, %04d or $F4) in a volume's file name");
    }
    std::vector<int> frames;
    if (job.frames) {
        frames = *job.frames;
    } else {
        std::set<int> all;
        for (const auto* p : {&pa, &pb}) {
            if (!*p) continue;
            for (int f : (*p)->framesOnDisk()) all.insert(f);
        }
        if (all.empty()) {
            throw InputError("no frame of '" + (pa ? pa->text : pb->text) +
                             "' found on disk (give --frames A-B, or check the pattern)");
        }
        frames.assign(all.begin(), all.end());
    }
    const auto pathOf = [](const std::optional<FramePattern>& p, const std::string& plain, int f) {
        return p ? p->path(f) : plain;
    };
    // Every frame's files before any frame runs
    std::vector<int> missingA, missingB;
    std::set<int> missing;
    for (int f : frames) {
        std::error_code ec;
        if (pa && !fs::exists(pa->path(f), ec)) missingA.push_back(f);
        if (pb && !fs::exists(pb->path(f), ec)) missingB.push_back(f);
    }
    missing.insert(missingA.begin(), missingA.end());
    missing.insert(missingB.begin(), missingB.end());
    if (!missing.empty() && (job.missing == MissingPolicy::Error || missing.size() == frames.size())) {
        std::string msg = std::to_string(missing.size()) + " of " + std::to_string(frames.size()) + " frames missing:";
        if (!missingA.empty()) msg += " A '" + pa->text + "' frames " + frameListText(missingA) + ";";
        if (!missingB.empty()) msg += " B '" + pb->text + "' frames " + frameListText(missingB) + ";";
        msg += missing.size() == frames.size() ? " no frame to compare"
                                               : " --missing skip runs the others and records these";
        throw InputError(msg);
    }
    {
        std::error_code ec;
        fs::create_directories(fs::path(job.outDir) / "frames", ec);
        if (ec) throw OutputError("cannot create output folder '" + job.outDir + "/frames': " + ec.message());
    }

    SequenceReport report;
    Summary summary;
    const int toRun = int(frames.size() - missing.size());
    ProgressMeter meter(job.progress, toRun, job.progressOut ? job.progressOut : [](const std::string&) {});
    meter.startTicker(); // the bar stays current while a frame writes its outputs
    int index = 0;
    for (int f : frames) {
        if (missing.count(f)) {
            FrameRecord r;
            r.frame = f;
            r.status = "missing";
            summary.records.push_back(r);
            report.framesMissing.push_back(f);
            continue;
        }
        const std::string dir = (fs::path(job.outDir) / frameFolder(f)).string();
        const std::string fa = pathOf(pa, job.volumeA, f), fb = job.volumeB.empty() ? "" : pathOf(pb, job.volumeB, f);
        // The frame's job: a compare or render (Job), or a diff (DiffJob)
        std::optional<Job> fj;
        std::optional<DiffJob> dj;
        if (job.frameDiffJob) dj = job.frameDiffJob(f, fa, fb, dir);
        else fj = job.frameJob(f, fa, fb, dir);
        meter.beginFrame(index++, f);
        if (job.resume) {
            // The same run (run.ini, or a diff's record of its job) and a readable summary, else
            // the frame runs again (also when its earlier results are damaged or not regular files)
            std::optional<FrameRecord> done;
            try {
                const std::string summaryText = readFile(fs::path(dir) / "summary.json");
                bool same = false;
                if (dj) {
                    same = summaryRecordsJob(summaryText, *dj);
                } else {
                    const std::string before = readFile(fs::path(dir) / "run.ini");
                    same = !before.empty() && before == runIniOf(*fj) && !summaryText.empty();
                }
                if (same) {
                    done = recordFromSummary(f, "done", parseSummary(summaryText, dir + "/summary.json"),
                                             dir + "/summary.json");
                }
            } catch (const InputError&) {
            }
            if (done) {
                summary.records.push_back(std::move(*done));
                report.framesResumed.push_back(f);
                meter.endFrame("resumed");
                continue;
            }
        }
        std::function<void(const std::string&)> log;
        if (job.progress == ProgressMode::Bar) {
            log = [&meter](const std::string& m) { meter.note(m); };
        } else if (job.progress == ProgressMode::Lines && job.log) {
            log = [&job, f](const std::string& m) { job.log("frame " + std::to_string(f) + ": " + m); };
        }
        std::string summaryJson;
        try {
            if (dj) {
                dj->log = log;
                summaryJson = runDiff(*dj).summaryJson;
            } else {
                fj->log = log;
                if (job.progress != ProgressMode::None) {
                    fj->render.progress = [&meter](size_t done, size_t total) { meter.renderProgress(done, total); };
                    fj->stage = [&meter](const std::string& s) { meter.stage(s); };
                }
                summaryJson = runJob(*fj).summaryJson;
            }
        } catch (const UsageError& e) {
            rethrowForFrame(e, f);
        } catch (const InputError& e) {
            rethrowForFrame(e, f);
        } catch (const OutputError& e) {
            rethrowForFrame(e, f);
        }
        summary.records.push_back(recordFromSummary(f, "done", parseSummary(summaryJson, dir + "/summary.json"),
                                                    dir + "/summary.json"));
        if (report.framesRun.empty()) checkPlotColumns(job.plot, summary.records.back()); // early
        report.framesRun.push_back(f);
        meter.endFrame(summary.records.back().result); // PASS, WARNING, FAILURE
    }
    meter.finish();
    SequenceReport done = finishReport(job.outDir, summary, job.plot,
                                       job.frameDiffJob ? "diff" : job.compare ? "compare" : "render",
                                       missing.size(), job.writeSummary);
    done.framesRun = report.framesRun;
    done.framesResumed = report.framesResumed;
    done.framesMissing = report.framesMissing;
    return done;
}

SequenceReport summariseSequenceFolder(const std::string& outDir, const std::vector<std::string>& plot)
{
    const fs::path framesDir = fs::path(outDir) / "frames";
    std::vector<int> frames;
    std::error_code ec;
    for (fs::directory_iterator it(framesDir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.empty() || name.size() > 9 || name.find_first_not_of("0123456789") != std::string::npos) continue;
        if (!fs::exists(it->path() / "summary.json")) continue;
        frames.push_back(std::stoi(name));
    }
    if (frames.empty()) {
        throw InputError("'" + framesDir.string() + "' holds no frame folder with a summary.json");
    }
    std::sort(frames.begin(), frames.end());
    Summary summary;
    std::string command = "compare";
    for (int f : frames) {
        const fs::path p = fs::path(outDir) / frameFolder(f) / "summary.json";
        const Json s = parseSummary(readFile(p), p.string());
        if (s.contains("command") && s["command"].is_string()) command = s["command"].get<std::string>();
        summary.records.push_back(recordFromSummary(f, "done", s, p.string()));
    }
    SequenceReport report = finishReport(outDir, summary, plot, command, 0, true);
    report.framesRun = frames;
    return report;
}

SequenceReport mergeSequenceFolders(const std::vector<std::string>& dirs, const std::string& outDir,
                                    const std::vector<std::string>& plot)
{
    std::error_code ec;
    for (const std::string& d : dirs) {
        if (!fs::is_directory(fs::path(d) / "frames", ec)) {
            throw InputError("'" + d + "' holds no frames/ folder and no tile.json: neither a sequence "
                             "nor a tile folder");
        }
    }
    fs::create_directories(fs::path(outDir) / "frames", ec);
    if (ec) throw OutputError("cannot create output folder '" + outDir + "/frames': " + ec.message());
    const fs::path out = fs::canonical(outDir, ec);
    std::map<std::string, std::string> from; // frame folder name -> the input folder holding it
    for (const std::string& d : dirs) {
        const fs::path frames = fs::path(d) / "frames";
        const bool isOut = fs::canonical(d, ec) == out;
        for (fs::directory_iterator it(frames, ec), end; !ec && it != end; it.increment(ec)) {
            const std::string name = it->path().filename().string();
            if (name.find_first_not_of("0123456789") != std::string::npos || !it->is_directory()) continue;
            auto [pos, fresh] = from.emplace(name, d);
            if (!fresh) {
                throw InputError("frame " + name + " is in both '" + pos->second + "' and '" + d +
                                 "': give each frame once");
            }
            if (isOut) continue;
            // Only folders and regular files are copied: a FIFO or a device in a frame's folder
            // is refused as the input it is (checkRegularFile says which)
            for (fs::recursive_directory_iterator f(it->path(), ec), fend; !ec && f != fend; f.increment(ec)) {
                if (!f->is_directory()) checkRegularFile(f->path().string(), "a frame's results");
            }
            const fs::path target = fs::path(outDir) / "frames" / name;
            std::error_code cec;
            fs::remove_all(target, cec);
            fs::copy(it->path(), target, fs::copy_options::recursive, cec);
            if (cec) throw OutputError("cannot copy '" + it->path().string() + "' to '" + target.string() + "': " + cec.message());
        }
    }
    return summariseSequenceFolder(outDir, plot);
}

} // namespace vdbc
