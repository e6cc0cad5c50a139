#include "vdbc/report/Probe.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Process.h"
#include "vdbc/integrate/ThresholdSpec.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

namespace vdbc {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

std::string number(double v, int digits)
{
    if (std::isnan(v)) return "nan";
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    return buf;
}

Json jsonNumber(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

/// The segment length after sample @a i (0 for the last; splats: the slab's length).
double segmentLength(const std::vector<RaySample>& s, size_t i)
{
    if (s[i].width > 0.0) return s[i].width;
    return i + 1 < s.size() ? s[i + 1].t - s[i].t : 0.0;
}

const char* const kColumns[] = {"i", "eyeDist", "volDist", "x", "y", "z", "value",
                                "r", "g", "b", "a", "accum", "segment"};

/// The columns of sample @a i, as doubles (floats converted exactly).
std::vector<double> row(const ProbeSide& side, size_t i)
{
    const RaySample& s = side.samples[i];
    return {double(i),         s.t,         s.t - side.record.entry, side.world[i][0],
            side.world[i][1],  side.world[i][2], double(s.value),    double(s.c.r),
            double(s.c.g),     double(s.c.b),    double(s.c.a),      double(s.accum),
            segmentLength(side.samples, i)};
}

/// Columns 1 to 5 and 12 are doubles (17 digits); the others floats (9 digits, exact).
int digitsOf(size_t column) { return column >= 1 && (column <= 5 || column == 12) ? 17 : 9; }

std::string gnuplotQuoted(const std::string& s)
{
    std::string q;
    for (char c : s) q += c == '"' || c == '\\' ? std::string("\\") + c : std::string(1, c);
    return "\"" + q + "\"";
}

} // namespace

ProbeResult probePixel(const std::vector<const SideIntegrator*>& sides,
                       const std::vector<std::string>& names, const std::vector<std::string>& specs,
                       const Camera& camera, const IntegratorSettings& settings, int x, int y)
{
    if (x < 0 || y < 0 || x >= camera.width() || y >= camera.height()) {
        throw UsageError("--pixel " + std::to_string(x) + "," + std::to_string(y) +
                         " lies outside the image: x must lie in 0.." +
                         std::to_string(camera.width() - 1) + " and y in 0.." +
                         std::to_string(camera.height() - 1));
    }
    ProbeResult r;
    r.x = x;
    r.y = y;
    r.thresholds = thresholdSpecTexts(settings);
    r.trackThresholds = settings.trackThresholds;
    r.stopOpacity = settings.stopOpacity;
    const WsRay ray = camera.ray(x, y);
    for (size_t s = 0; s < sides.size(); ++s) {
        ProbeSide side;
        side.name = names[s];
        side.spec = specs[s];
        side.volume = sides[s]->volume().path;
        const auto task = sides[s]->makeTask();
        side.record.reset(kMaxThresholds);
        sides[s]->integrate(*task, x, y, side.record, &side.samples);
        if (!side.record.hit) side.samples.clear();
        for (const RaySample& smp : side.samples) side.world.push_back(ray(smp.t));
        r.sides.push_back(std::move(side));
    }
    return r;
}

std::string probeCsv(const ProbeResult& probe)
{
    std::ostringstream s;
    s << "side";
    for (const char* c : kColumns) s << ',' << c;
    s << '\n';
    for (const ProbeSide& side : probe.sides) {
        for (size_t i = 0; i < side.samples.size(); ++i) {
            s << side.name;
            const std::vector<double> v = row(side, i);
            for (size_t c = 0; c < v.size(); ++c) s << ',' << (c == 0 ? std::to_string(i) : number(v[c], digitsOf(c)));
            s << '\n';
        }
    }
    return s.str();
}

std::string probeJson(const ProbeResult& probe)
{
    Json j;
    j["pixel"] = {probe.x, probe.y};
    j["stopOpacity"] = probe.stopOpacity;
    j["thresholds"] = probe.trackThresholds ? Json(probe.thresholds) : Json::array();
    Json sides = Json::object();
    for (const ProbeSide& side : probe.sides) {
        const RayRecord& rec = side.record;
        Json o;
        o["spec"] = side.spec;
        o["volume"] = side.volume;
        o["hit"] = rec.hit;
        o["nSamples"] = rec.hit ? rec.nSamples : 0u;
        o["entryDist"] = rec.hit ? jsonNumber(rec.entry) : Json(nullptr);
        o["exitDist"] = rec.hit ? jsonNumber(rec.exit) : Json(nullptr);
        o["color"] = {rec.color.r, rec.color.g, rec.color.b, rec.color.a};
        Json taus = Json::array();
        for (size_t i = 0; probe.trackThresholds && i < probe.thresholds.size(); ++i) {
            const ThresholdRecord& t = rec.tau[i];
            const bool reached = rec.hit && t.reached;
            taus.push_back({{"threshold", probe.thresholds[i]},
                            {"reached", reached},
                            {"samples", reached ? Json(t.samples) : Json(nullptr)},
                            {"eyeDist", reached ? jsonNumber(t.eyeDist) : Json(nullptr)},
                            {"volDist", reached ? jsonNumber(t.volDist) : Json(nullptr)}});
        }
        o["tau"] = taus;
        Json cols = Json::object();
        for (size_t c = 0; c < std::size(kColumns); ++c) {
            Json values = Json::array();
            for (size_t i = 0; i < side.samples.size(); ++i) {
                const double v = row(side, i)[c];
                values.push_back(c == 0 ? Json(i) : jsonNumber(v));
            }
            cols[kColumns[c]] = values;
        }
        o["samples"] = cols;
        sides[side.name] = o;
    }
    j["sides"] = sides;
    return j.dump(1) + "\n";
}

std::string writeProbePlot(const ProbeResult& probe, const std::string& dir,
                           const std::string& name, std::vector<std::string>& files)
{
    // Data: one block per side (gnuplot's `index`): eyeDist value a accum
    std::ostringstream dat;
    for (const ProbeSide& side : probe.sides) {
        dat << "# side " << side.name << " (" << side.spec << "): eyeDist value a accum\n";
        for (size_t i = 0; i < side.samples.size(); ++i) {
            const RaySample& s = side.samples[i];
            dat << number(s.t, 17) << ' ' << number(s.value, 9) << ' ' << number(s.c.a, 9) << ' '
                << number(s.accum, 9) << '\n';
        }
        if (side.samples.empty()) dat << "nan nan nan nan\n"; // an empty block would end the file
        dat << "\n\n";
    }
    const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd"};
    std::ostringstream gp;
    gp << "# Generated by vdb_compare probe: gnuplot " << name << ".gp draws " << name << ".png\n"
       << "if (!exists(\"outfile\")) outfile = '" << name << ".png'\n"
       << "set terminal pngcairo size 1000,760 font 'sans,10'\n"
       << "set output outfile\n"
       << "set datafile missing 'nan'\n"
       << "set multiplot layout 2,1 title "
       << gnuplotQuoted("ray of pixel " + std::to_string(probe.x) + "," + std::to_string(probe.y))
       << " noenhanced\n"
       << "set grid\nset key outside right top\nset lmargin at screen 0.07\nset rmargin at screen 0.68\n"
       << "set xlabel 'eye distance (world)'\n";
    // The tau crossings: a dashed vertical line per side and threshold, labelled
    std::ostringstream marks;
    int arrow = 0;
    for (size_t s = 0; s < probe.sides.size(); ++s) {
        const ProbeSide& side = probe.sides[s];
        for (size_t i = 0; probe.trackThresholds && i < probe.thresholds.size(); ++i) {
            const ThresholdRecord& t = side.record.tau[i];
            if (!side.record.hit || !t.reached) continue;
            ++arrow;
            marks << "set arrow " << arrow << " from first " << number(t.eyeDist, 17)
                  << ", graph 0 to first " << number(t.eyeDist, 17)
                  << ", graph 1 nohead dt 2 lw 1.5 lc rgb '" << colours[s % 4] << "'\n"
                  << "set label " << arrow << " "
                  << gnuplotQuoted(side.name + " tau" + std::to_string(i) + " " + probe.thresholds[i])
                  << " at first " << number(t.eyeDist, 17) << ", graph " << (0.95 - 0.07 * double(s))
                  << " rotate by 90 right offset 0.8,0 font ',8' tc rgb '" << colours[s % 4]
                  << "' noenhanced\n";
        }
    }
    gp << "set ylabel 'data value'\nplot ";
    for (size_t s = 0; s < probe.sides.size(); ++s) {
        gp << (s ? ", \\\n     " : "") << "'" << name << ".dat' index " << s
           << " using 1:2 with linespoints pt 7 ps 0.4 lw 1.5 lc rgb '" << colours[s % 4]
           << "' title " << gnuplotQuoted(probe.sides[s].name + " data (" + probe.sides[s].spec + ")")
           << " noenhanced";
    }
    gp << "\n" << marks.str() << "set ylabel 'opacity'\nset yrange [0:1.02]\nplot ";
    for (size_t s = 0; s < probe.sides.size(); ++s) {
        gp << (s ? ", \\\n     " : "") << "'" << name << ".dat' index " << s
           << " using 1:3 with linespoints pt 7 ps 0.3 lw 1 dt 3 lc rgb '" << colours[s % 4]
           << "' title " << gnuplotQuoted(probe.sides[s].name + " opacity per unit a") << ", \\\n     '"
           << name << ".dat' index " << s << " using 1:4 with lines lw 2 lc rgb '" << colours[s % 4]
           << "' title " << gnuplotQuoted(probe.sides[s].name + " accumulated opacity");
    }
    gp << "\nunset multiplot\n";

    const fs::path datPath = fs::path(dir) / (name + ".dat");
    const fs::path gpPath = fs::path(dir) / (name + ".gp");
    writeTextFile(datPath.string(), dat.str());
    writeTextFile(gpPath.string(), gp.str());
    files.push_back(datPath.string());
    files.push_back(gpPath.string());
    if (!programInPath("gnuplot")) {
        return "gnuplot not found (Debian: apt-get install gnuplot-nox): " + name +
               ".png not drawn; run `gnuplot " + name + ".gp` in " + dir + " to draw it";
    }
    const fs::path pngPath = fs::path(dir) / (name + ".png");
    TempFile png(pngPath.string());
    const ProcessResult run = runProcess(
        {"gnuplot", "-e", "outfile=" + gnuplotQuoted(fs::path(png.path()).filename().string()),
         name + ".gp"},
        dir, 60.0);
    std::error_code ec;
    if (!run.started) return "cannot run gnuplot: " + name + ".png not drawn";
    if (run.timedOut) return "gnuplot took over 60 s on " + name + ".gp: " + name + ".png not drawn";
    if (run.exitCode != 0 || !fs::exists(png.path(), ec) || fs::file_size(png.path(), ec) == 0) {
        return "gnuplot failed on " + name + ".gp, " + name + ".png not drawn: " + run.output;
    }
    png.commit();
    files.push_back(pngPath.string());
    return std::string();
}

} // namespace vdbc
