#include "vdbc/diff/DiffJob.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/io/GridIO.h"
#include "vdbc/io/Preview.h"
#include "vdbc/io/vdb/VdbStructure.h"

#include <nlohmann/json.hpp>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <optional>
#include <set>
#include <sstream>

#include <unistd.h>

namespace vdbc {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

Json num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }
Json vec3(const openvdb::Vec3d& v) { return Json::array({num(v[0]), num(v[1]), num(v[2])}); }
Json ijk(const openvdb::Coord& c) { return Json::array({c.x(), c.y(), c.z()}); }

Json statsJson(const DiffStats& s)
{
    return {{"count", s.count}, {"maxAbs", num(s.maxAbs)}, {"maxIjk", ijk(s.maxIjk)},
            {"maxWorld", vec3(s.maxWorld)}, {"mean", num(s.mean)}, {"meanAbs", num(s.meanAbs)},
            {"rms", num(s.rms)}};
}

bool isVdbPath(const std::string& path)
{
    std::string ext = fs::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    return ext == ".vdb";
}

/// One input: an open .vdb file (grids read on demand) or one loaded volume
class Input
{
public:
    Input(const std::string& path, const LoadOptions& load) : mPath(path)
    {
        std::error_code ec;
        if (!fs::is_regular_file(path, ec)) {
            throw InputError("input '" + path + "' does not exist or is not a file");
        }
        if (!isVdbPath(path)) {
            Volume v = loadVolume(path, load);
            v.grid->setName("volume");
            mVolume = v.grid;
            mNames = {"volume"};
            return;
        }
        openvdb::initialize();
        // The structure checks of every .vdb read (io/vdb/VdbStructure.h) before OpenVDB
        // trusts any count or length in the file; InputErrors naming the file and the field
        mDirectory = readVdbStructure(path);
        try {
            mFile = std::make_unique<openvdb::io::File>(path);
            mFile->open(/*delayLoad=*/false);
            openvdb::GridPtrVecPtr meta = mFile->readAllGridMetadata();
            for (const auto& g : *meta) {
                if (std::find(mNames.begin(), mNames.end(), g->getName()) == mNames.end()) {
                    mNames.push_back(g->getName());
                }
            }
        } catch (const std::exception& e) {
            throw InputError("input '" + path + "' is not a readable .vdb file: " + e.what());
        }
    }

    bool isVdb() const { return bool(mFile); }
    const std::vector<std::string>& names() const { return mNames; }
    bool has(const std::string& name) const
    {
        return std::find(mNames.begin(), mNames.end(), name) != mNames.end();
    }

    std::string listing() const
    {
        std::string s;
        for (const std::string& n : mNames) s += (s.empty() ? "" : ", ") + ("'" + n + "'");
        return s.empty() ? std::string("none") : s;
    }

    /// The grid @a name (a volume input has one grid, whatever the name)
    openvdb::GridBase::ConstPtr read(const std::string& name) const
    {
        if (mVolume) return mVolume;
        if (!has(name)) {
            throw InputError("input '" + mPath + "' has no grid '" + name + "'; its grids: " + listing());
        }
        // A scalar tree's topology and leaf records are checked too (the checks know those
        // layouts; other grid types are read by OpenVDB after the file-level checks only)
        if (const VdbGridPlace* place = mDirectory.find(name); place && isScalarTree(place->type)) {
            checkVdbGridData(mPath, mDirectory, *place);
        }
        try {
            return mFile->readGrid(name);
        } catch (const std::exception& e) {
            throw InputError("input '" + mPath + "': grid '" + name + "' cannot be read: " + e.what());
        }
    }

private:
    static bool isScalarTree(const std::string& type)
    {
        for (const char* t : {"Tree_float_5_4_3", "Tree_double_5_4_3", "Tree_int32_5_4_3", "Tree_int64_5_4_3"}) {
            if (type == t) return true;
        }
        return false;
    }

    std::string mPath;
    VdbDirectory mDirectory;
    std::unique_ptr<openvdb::io::File> mFile;
    openvdb::GridBase::Ptr mVolume;
    std::vector<std::string> mNames;
};

/// Runs @a fa and @a fb at once (the two inputs are read on two cores); an exception of @a fa
/// is thrown before one of @a fb, as if they had run one after the other
template<typename FA, typename FB>
void bothAtOnce(FA&& fa, FB&& fb)
{
    std::exception_ptr ea, eb;
    tbb::parallel_invoke(
        [&] {
            try {
                fa();
            } catch (...) {
                ea = std::current_exception();
            }
        },
        [&] {
            try {
                fb();
            } catch (...) {
                eb = std::current_exception();
            }
        });
    if (ea) std::rethrow_exception(ea);
    if (eb) std::rethrow_exception(eb);
}

/// The pairs of grid names to compare ("" on a side: the grid is missing there)
std::vector<std::pair<std::string, std::string>> pairs(const DiffJob& job, const Input& a, const Input& b)
{
    std::vector<std::pair<std::string, std::string>> out;
    if (!job.gridA.empty() || !job.gridB.empty()) {
        const std::string na = job.gridA.empty() ? (a.names().empty() ? "" : a.names()[0]) : job.gridA;
        const std::string nb = job.gridB.empty() ? na : job.gridB;
        if (a.isVdb() && !a.has(na)) {
            throw InputError("input '" + job.pathA + "' has no grid '" + na + "' (--grid); its grids: " +
                             a.listing());
        }
        if (b.isVdb() && !b.has(nb)) {
            throw InputError("input '" + job.pathB + "' has no grid '" + nb + "' (--grid-b); its grids: " +
                             b.listing());
        }
        out.emplace_back(na, nb);
        return out;
    }
    if (!a.isVdb() || !b.isVdb()) {
        const Input& vdb = a.isVdb() ? a : b;
        const std::string n = vdb.names().empty() ? "volume" : vdb.names()[0];
        out.emplace_back(n, n);
        return out;
    }
    for (const std::string& n : a.names()) out.emplace_back(n, b.has(n) ? n : "");
    for (const std::string& n : b.names()) {
        if (!a.has(n)) out.emplace_back("", n);
    }
    return out;
}

std::string fmt(double v, int precision = 6)
{
    std::ostringstream s;
    s.precision(precision);
    s << v;
    return s.str();
}

/// A bar chart of the histogram: bins left to right over [0, max |d|], heights log10(1 + count)
Rgb8Image histogramPlot(const std::vector<uint64_t>& counts)
{
    const int bar = std::max(2, 512 / std::max<int>(1, int(counts.size())));
    const int margin = 8, plotH = 200;
    Rgb8Image img;
    img.width = bar * int(counts.size()) + 2 * margin;
    img.height = plotH + 2 * margin;
    img.rgb.assign(size_t(img.width) * img.height * 3, 255);
    auto put = [&](int x, int y, const uint8_t c[3]) {
        uint8_t* p = &img.rgb[(size_t(y) * img.width + x) * 3];
        p[0] = c[0];
        p[1] = c[1];
        p[2] = c[2];
    };
    double top = 0.0;
    for (uint64_t c : counts) top = std::max(top, std::log10(1.0 + double(c)));
    const uint8_t axis[3] = {0, 0, 0};
    for (size_t k = 0; k < counts.size(); ++k) {
        const double h = top > 0.0 ? std::log10(1.0 + double(counts[k])) / top : 0.0;
        const int px = int(std::lround(h * plotH));
        uint8_t colour[3];
        colorMapLookup(ColorMap::Sequential, counts.size() > 1 ? float(k) / float(counts.size() - 1) : 0.f,
                       colour);
        for (int x = 0; x < bar - 1; ++x) {
            for (int y = 0; y < px; ++y) put(margin + int(k) * bar + x, margin + plotH - 1 - y, colour);
        }
    }
    for (int x = margin - 1; x < img.width - margin; ++x) put(x, margin + plotH, axis);
    for (int y = margin; y <= margin + plotH; ++y) put(margin - 1, y, axis);
    return img;
}

void setMeta(openvdb::GridBase& g, const std::string& name, const std::string& grid,
             const std::string& side, const std::string& meaning)
{
    g.setName(name);
    g.insertMeta("vdbc_grid", openvdb::StringMetadata(grid));
    g.insertMeta("vdbc_side", openvdb::StringMetadata(side));
    g.insertMeta("vdbc_meaning", openvdb::StringMetadata(meaning));
}

/// What a summary.json records of the job itself: its inputs, options, settings and gates'
/// thresholds (the fields "inputs", "options", "settings" and five of "gate")
Json jobRecord(const DiffJob& job)
{
    Json settings = Json::object();
    for (const auto& kv : job.settingsEcho) settings[kv.first] = kv.second;
    return {{"inputs", {{"A", job.pathA}, {"B", job.pathB}}},
            {"options", {{"grid", job.gridA},
                         {"gridB", job.gridB.empty() ? job.gridA : job.gridB},
                         {"absTol", job.diff.absTol},
                         {"relTol", job.diff.relTol},
                         {"histogramBins", job.diff.histogramBins}}},
            {"settings", settings},
            {"gate", {{"fail", num(job.gate.fail)},
                      {"warn", num(job.gate.warn)},
                      {"failPercent", job.gate.failPercent},
                      {"warnPercent", job.gate.warnPercent},
                      {"hardFail", num(job.gate.hardFail)}}}};
}

} // namespace

bool summaryRecordsJob(const std::string& summaryJson, const DiffJob& job)
{
    try {
        const Json s = Json::parse(summaryJson);
        if (!s.is_object() || s.value("command", std::string()) != "diff") return false;
        // every field jobRecord() writes, as the summary holds it ("gate" holds more: its level)
        const Json record = jobRecord(job);
        for (const auto& [key, value] : record.items()) {
            if (key != "gate") {
                if (s.at(key) != value) return false;
                continue;
            }
            for (const auto& [k, v] : value.items()) {
                if (s.at("gate").at(k) != v) return false;
            }
        }
        return true;
    } catch (const std::exception&) {
        return false;
    }
}

std::string fileSafeName(const std::string& name)
{
    std::string s = name.empty() ? std::string("unnamed") : name;
    for (char& c : s) {
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-')) c = '_';
    }
    return s;
}

DiffReport runDiff(const DiffJob& job)
{
    auto log = [&](const std::string& m) {
        if (job.log) job.log(m);
    };
    const std::vector<Gate> gates = job.gate.gates(); // validates the options
    if (!(job.diff.absTol >= 0.0) || !(job.diff.relTol >= 0.0)) {
        throw UsageError("--abs-tol " + fmt(job.diff.absTol) + " / --rel-tol " + fmt(job.diff.relTol) +
                         ": tolerances must be numbers >= 0");
    }
    if (job.diff.histogramBins < 1 || job.diff.histogramBins > 100000) {
        throw UsageError("--bins " + std::to_string(job.diff.histogramBins) + " must lie in [1, 100000]");
    }
    if (job.outDir.empty()) throw UsageError("no output folder: give -o DIR");
    {
        std::error_code ec;
        fs::create_directories(job.outDir, ec);
        if (ec || !fs::is_directory(job.outDir)) {
            throw OutputError("cannot create output folder '" + job.outDir +
                              "': " + (ec ? ec.message() : "not a folder"));
        }
        TempFile probe((fs::path(job.outDir) / ".vdbc_probe").string()); // checks writability
    }
    // Never write over an input
    for (const std::string& in : {job.pathA, job.pathB}) {
        std::error_code ec;
        const fs::path p = fs::weakly_canonical(in, ec);
        const fs::path dir = fs::weakly_canonical(job.outDir, ec);
        const std::string name = p.filename().string();
        const bool ours = name == "diff.vdb" || name == "summary.json" ||
                          (name.rfind("histogram_", 0) == 0 && p.extension() == ".png");
        if (p.parent_path() == dir && ours) {
            throw OutputError("output folder '" + job.outDir + "' would overwrite the input '" + in +
                              "': choose another -o DIR");
        }
    }

    const auto t0 = std::chrono::steady_clock::now();
    openvdb::initialize(); // once, before the two readers start
    std::optional<Input> inA, inB;
    bothAtOnce([&] { inA.emplace(job.pathA, job.loadA); }, [&] { inB.emplace(job.pathB, job.loadB); });
    const Input& a = *inA;
    const Input& b = *inB;
    GridDiffOptions opt = job.diff;
    opt.thresholds.clear();
    for (const Gate& g : gates) opt.thresholds.push_back(g.threshold); // countAbove[i]: gates[i]
    opt.buildGrids = job.writeVdbFile;

    DiffReport report;
    openvdb::GridPtrVec diffGridsOut, maskGridsOut;
    std::vector<std::pair<std::string, Rgb8Image>> plots;
    GateLevel worst = GateLevel::Pass;
    for (const auto& pr : pairs(job, a, b)) {
        openvdb::GridBase::ConstPtr ga, gb;
        bothAtOnce([&] { ga = pr.first.empty() ? nullptr : a.read(pr.first); },
                   [&] { gb = pr.second.empty() ? nullptr : b.read(pr.second); });
        GridDiffGrids grids;
        GridDiffResult r = diffGrids(ga, gb, opt, job.writeVdbFile ? &grids : nullptr);
        GridGateOutcome gate;
        if (!r.compared) {
            gate.level = GateLevel::Failure;
            gate.reason = r.note;
        } else {
            gate = gateGrid(gates, r);
        }
        worst = std::max(worst, gate.level);
        log("grid '" + r.name + "': " + (r.compared ? std::to_string(r.valueDiffers) + " values differ, " +
                                                          std::to_string(r.onlyA) + " only in A, " +
                                                          std::to_string(r.onlyB) + " only in B, max |d| " +
                                                          fmt(r.d.maxAbs)
                                                    : r.note) +
            " -> " + diffLevelName(gate.level));
        if (r.compared && job.writeVdbFile) {
            const std::string& n = r.name;
            setMeta(*grids.difference, n + "_diff", n, "B-A",
                    r.isVector ? "|B - A| where it is not 0, over the voxels active in A or B"
                               : "B - A where it is not 0, over the voxels active in A or B");
            setMeta(*grids.onlyA, n + "_onlyA", n, "A", "voxels active in A only");
            setMeta(*grids.onlyB, n + "_onlyB", n, "B", "voxels active in B only");
            setMeta(*grids.valueDiffers, n + "_valueDiffers", n, "B-A",
                    "voxels active on both sides whose values differ beyond the tolerances");
            diffGridsOut.push_back(grids.difference);
            for (const auto& g : {grids.onlyA, grids.onlyB, grids.valueDiffers}) maskGridsOut.push_back(g);
        }
        if (r.compared && job.writePlots) plots.emplace_back(r.name, histogramPlot(r.histogram));
        report.grids.push_back(std::move(r));
        report.gates.push_back(gate);
    }
    report.exitCode = int(worst);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    // summary.json
    Json grids = Json::array();
    for (size_t i = 0; i < report.grids.size(); ++i) {
        const GridDiffResult& r = report.grids[i];
        Json meta = Json::array();
        for (const MetadataDiff& m : r.metadata) meta.push_back({{"key", m.key}, {"A", m.a}, {"B", m.b}});
        Json j = {{"name", r.name},
                  {"nameB", r.nameB},
                  {"inA", r.inA},
                  {"inB", r.inB},
                  {"compared", r.compared},
                  {"note", r.note},
                  {"type", {{"A", r.typeA}, {"B", r.typeB}}},
                  {"class", {{"A", r.classA}, {"B", r.classB}}},
                  {"transform", {{"differs", r.transformDiffers},
                                 {"voxelSizeA", vec3(r.voxelSizeA)},
                                 {"voxelSizeB", vec3(r.voxelSizeB)}}},
                  {"metadataDiffers", meta},
                  {"background", {{"A", r.backgroundA}, {"B", r.backgroundB}, {"differs", r.backgroundDiffers}}},
                  {"voxels", {{"activeA", r.activeA},
                              {"activeB", r.activeB},
                              {"both", r.both},
                              {"onlyA", r.onlyA},
                              {"onlyB", r.onlyB},
                              {"union", r.d.count},
                              {"valueDiffers", r.valueDiffers},
                              {"inactiveDiffers", r.inactiveDiffers},
                              {"inactiveTilesDiffer", r.inactiveTilesDiffer}}},
                  {"leaves", {{"A", r.leavesA}, {"B", r.leavesB}, {"identical", r.leavesIdentical}}},
                  {"d", statsJson(r.d)},
                  {"valueRange", {{"min", num(r.valueMin)}, {"max", num(r.valueMax)}, {"range", num(r.valueRange)}}},
                  {"psnr", num(r.psnr)},
                  {"psnrInfinite", std::isinf(r.psnr)},
                  {"histogram", {{"max", num(r.histogramMax)}, {"bins", r.histogram.size()}, {"counts", r.histogram}}}};
        if (r.isVector) j["vector"] = {{"angleDeg", statsJson(r.angleDeg)}};
        if (r.isLevelSet) {
            j["levelSet"] = {{"sdfVoxels", statsJson(r.sdfVoxels)},
                             {"surfaceDisplacement", statsJson(r.surfaceDisplacement)}};
        }
        j["gate"] = {{"level", diffLevelName(report.gates[i].level)},
                     {"reason", report.gates[i].reason},
                     {"failing", r.countAbove.empty() ? 0 : r.countAbove[0]},
                     {"warning", r.countAbove.size() < 2 ? 0 : r.countAbove[1]}};
        grids.push_back(j);
    }
    std::vector<std::string> files;
    if (job.writeVdbFile) files.push_back("diff.vdb");
    for (const auto& p : plots) files.push_back("histogram_" + fileSafeName(p.first) + ".png");
    files.push_back("summary.json");
    {
        std::set<std::string> unique(files.begin(), files.end());
        if (unique.size() != files.size()) {
            throw UsageError("two grids' names give the same file name (histogram_*.png): rename one, "
                             "or compare one grid with --grid");
        }
    }
    const Json record = jobRecord(job);
    Json gateJson = record["gate"];
    gateJson["level"] = diffLevelName(worst);
    gateJson["exitCode"] = report.exitCode;
    Json summary = {{"schemaVersion", 1},
                    {"tool", "vdb_compare"},
                    {"version", VDBC_VERSION},
                    {"command", "diff"},
                    {"inputs", record["inputs"]},
                    {"options", record["options"]},
                    {"settings", record["settings"]},
                    {"gate", gateJson},
                    {"grids", grids},
                    {"files", files}};
    report.summaryJson = summary.dump(2) + "\n";
    report.files = files;

    // The table
    std::ostringstream table;
    table << "A: " << job.pathA << "\nB: " << job.pathB << "\n";
    for (size_t i = 0; i < report.grids.size(); ++i) {
        const GridDiffResult& r = report.grids[i];
        table << "  " << r.name << (r.nameB != r.name && !r.nameB.empty() ? " / " + r.nameB : "") << ": ";
        if (!r.compared) {
            table << r.note;
        } else {
            table << r.valueDiffers << " of " << r.both << " values differ, " << r.onlyA << " only in A, "
                  << r.onlyB << " only in B, max |d| " << fmt(r.d.maxAbs) << " at (" << r.d.maxIjk.x() << ","
                  << r.d.maxIjk.y() << "," << r.d.maxIjk.z() << "), RMS " << fmt(r.d.rms);
            if (r.transformDiffers) table << ", transform differs";
            if (r.backgroundDiffers) table << ", background differs";
            if (!r.metadata.empty()) table << ", " << r.metadata.size() << " metadata differ";
        }
        table << "  [" << diffLevelName(report.gates[i].level) << "]\n";
    }
    table << "result: " << diffLevelName(worst) << " (exit " << report.exitCode << ")\n";
    report.table = table.str();

    // The outputs, as a set: staged, then renamed
    const fs::path out(job.outDir);
    const fs::path stage = out / (".vdbc_diff_stage." + std::to_string(::getpid()));
    std::error_code ec;
    fs::remove_all(stage, ec);
    fs::create_directory(stage, ec);
    if (ec) throw OutputError("cannot create the staging folder '" + stage.string() + "': " + ec.message());
    try {
        if (job.writeVdbFile) {
            openvdb::GridPtrVec all = diffGridsOut;
            all.insert(all.end(), maskGridsOut.begin(), maskGridsOut.end());
            openvdb::MetaMap fileMeta;
            fileMeta.insertMeta("vdbc_command", openvdb::StringMetadata("diff"));
            fileMeta.insertMeta("vdbc_A", openvdb::StringMetadata(job.pathA));
            fileMeta.insertMeta("vdbc_B", openvdb::StringMetadata(job.pathB));
            writeVdb((stage / "diff.vdb").string(), all, fileMeta);
        }
        for (const auto& p : plots) {
            writePng((stage / ("histogram_" + fileSafeName(p.first) + ".png")).string(), p.second);
        }
        writeTextFile((stage / "summary.json").string(), report.summaryJson);
        for (const std::string& f : files) {
            fs::rename(stage / f, out / f, ec);
            if (ec) throw OutputError("cannot move '" + f + "' into '" + job.outDir + "': " + ec.message());
        }
    } catch (...) {
        fs::remove_all(stage, ec);
        throw;
    }
    fs::remove_all(stage, ec);
    log("diff took " + fmt(seconds, 3) + " s (reading included)");
    return report;
}

} // namespace vdbc
