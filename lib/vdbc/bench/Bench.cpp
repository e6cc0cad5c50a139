/// @file Bench.cpp
/// @brief runBench(): timed runs, errors against an exact or a fine reference, convergence
/// orders, CSV/JSON and gnuplot plots.
#include "vdbc/bench/Bench.h"

#include "vdbc/scene/Algorithm.h"
#include "vdbc/bench/AnalyticScenes.h"
#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/core/MemoryBudget.h"
#include "vdbc/core/Process.h"
#include "vdbc/render/Render.h"

#include <nlohmann/json.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

namespace vdbc {

namespace {

using Json = nlohmann::ordered_json;
namespace fs = std::filesystem;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Json num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

std::string fmt(double v, int prec = 6)
{
    std::ostringstream s;
    s << std::setprecision(prec) << v;
    return s.str();
}

/// A reference image: RGBA and tau0.volDist per pixel (NaN where tau0 is not reached).
struct RefImage
{
    int width = 0, height = 0;
    std::vector<double> rgba;    ///< 4 per pixel
    std::vector<double> volDist; ///< per pixel
};

RefImage fromSide(const SideResult& r)
{
    RefImage ref;
    ref.width = r.image.width;
    ref.height = r.image.height;
    const size_t n = r.image.pixelCount();
    ref.rgba.resize(4 * n);
    ref.volDist.resize(n);
    const char* names[4] = {"A.R", "A.G", "A.B", "A.A"};
    for (int c = 0; c < 4; ++c) {
        const Channel* ch = r.image.find(names[c]);
        for (size_t p = 0; p < n; ++p) ref.rgba[4 * p + size_t(c)] = ch->data[p];
    }
    const Channel* vd = r.image.find("A.tau0.volDist");
    for (size_t p = 0; p < n; ++p) ref.volDist[p] = vd->data[p];
    return ref;
}

RefImage exactImage(const AnalyticScene& scene, const Camera& camera,
                    const std::vector<double>& thresholds, int threads)
{
    RefImage ref;
    ref.width = camera.width();
    ref.height = camera.height();
    const size_t n = size_t(ref.width) * size_t(ref.height);
    ref.rgba.assign(4 * n, 0.0);
    ref.volDist.assign(n, kNaN);
    tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t p = r.begin(); p != r.end(); ++p) {
                const int x = int(p % size_t(ref.width)), y = int(p / size_t(ref.width));
                const ExactRay e = scene.exact(camera.ray(x, y), thresholds);
                for (int c = 0; c < 4; ++c) ref.rgba[4 * p + size_t(c)] = e.rgba[size_t(c)];
                ref.volDist[p] = e.volDist.empty() ? kNaN : e.volDist[0];
            }
        });
    });
    return ref;
}

BenchError compareTo(const RefImage& run, const RefImage& ref)
{
    BenchError e;
    double sq = 0.0, ab = 0.0, mx = 0.0;
    for (size_t i = 0; i < ref.rgba.size(); ++i) {
        const double d = std::abs(run.rgba[i] - ref.rgba[i]);
        sq += d * d;
        ab += d;
        mx = std::max(mx, d);
    }
    const double n = double(ref.rgba.size());
    e.rms = std::sqrt(sq / n);
    e.meanAbs = ab / n;
    e.maxAbs = mx;
    double vsq = 0.0, vab = 0.0, vmx = 0.0;
    for (size_t p = 0; p < ref.volDist.size(); ++p) {
        const bool a = !std::isnan(run.volDist[p]), b = !std::isnan(ref.volDist[p]);
        if (a != b) ++e.volDistMismatch;
        if (!(a && b)) continue;
        const double d = std::abs(run.volDist[p] - ref.volDist[p]);
        vsq += d * d;
        vab += d;
        vmx = std::max(vmx, d);
        ++e.volDistCount;
    }
    if (e.volDistCount > 0) {
        e.volDistRms = std::sqrt(vsq / double(e.volDistCount));
        e.volDistMeanAbs = vab / double(e.volDistCount);
        e.volDistMaxAbs = vmx;
    }
    return e;
}

double meanSamples(const SideResult& r)
{
    const Channel* ns = r.image.find("A.nSamples");
    double sum = 0.0;
    size_t hits = 0;
    for (size_t p = 0; p < r.hitMask.size(); ++p) {
        if (!r.hitMask[p]) continue;
        sum += ns->data[p];
        ++hits;
    }
    return hits ? sum / double(hits) : 0.0;
}

bool hasStep(const AlgorithmSpec& s)
{
    return s.sampling == Sampling::Regular || s.sampling == Sampling::ViewSlices ||
           s.sampling == Sampling::PreIntegrated;
}

/// Log-log order between consecutive refinements; NaN where an error is 0 or not finite.
std::vector<double> observedOrders(const std::vector<double>& h, const std::vector<double>& e)
{
    std::vector<double> p;
    for (size_t i = 0; i + 1 < h.size(); ++i) {
        const bool ok = e[i] > 0.0 && e[i + 1] > 0.0 && std::isfinite(e[i]) &&
                        std::isfinite(e[i + 1]) && h[i] != h[i + 1];
        p.push_back(ok ? std::log(e[i] / e[i + 1]) / std::log(h[i] / h[i + 1]) : kNaN);
    }
    return p;
}

/// What one benchmark needs to render: the volume, camera, TF and settings.
struct Scene
{
    Volume volume;
    const AnalyticScene* analytic = nullptr;
    TransferFunction tf;
    RenderSettings settings;
    Camera camera;
    int resolution = 0;
};

/// A run without timings or error yet: what it renders (BenchRun's description fields).
BenchRun plannedRun(const Scene& s, const std::string& algorithm, const AlgorithmSpec& spec,
                    double step)
{
    BenchRun run;
    run.algorithm = algorithm;
    run.spec = spec.canonical();
    run.step = step;
    run.resolution = s.resolution;
    const Vec3d vs = s.volume.grid->voxelSize();
    run.voxelSize = std::min({vs[0], vs[1], vs[2]});
    return run;
}

/// The samples per ray of @a image and its error against @a ref (if any): every render of a
/// run gives the same image, so this is done once, on its first render.
void measureImage(BenchRun& run, const SideResult& image, const RefImage* ref)
{
    run.meanSamples = meanSamples(image);
    if (ref) run.error = compareTo(fromSide(image), *ref);
}

/// Median, min and max of run.seconds (not empty).
void summarizeTimes(BenchRun& run)
{
    std::vector<double> sorted = run.seconds;
    std::sort(sorted.begin(), sorted.end());
    const size_t n = sorted.size();
    run.medianSeconds = n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
    run.minSeconds = sorted.front();
    run.maxSeconds = sorted.back();
}

/// Render @a spec once, time it and measure the image against @a ref (the voxel-refinement
/// runs of the convergence study; the timed runs of runBench() are interleaved instead).
BenchRun singleRun(const Scene& s, const std::string& algorithm, const AlgorithmSpec& spec,
                   double step, const RefImage* ref)
{
    BenchRun run = plannedRun(s, algorithm, spec, step);
    const SideResult r = renderSide(s.volume, spec, s.camera, s.tf, s.settings, "A");
    run.seconds.push_back(r.seconds);
    measureImage(run, r, ref);
    summarizeTimes(run);
    return run;
}

/// Data-level reconstruction error: RMS over every sample of every ray of the reconstructed
/// value minus the analytic field at the sample's world position.
double dataError(const Scene& s, const AlgorithmSpec& spec)
{
    const auto integrator = makeSideIntegrator(s.volume, spec, s.camera, s.tf, s.settings);
    const auto task = integrator->makeTask();
    std::vector<RaySample> samples;
    double sq = 0.0;
    size_t count = 0;
    for (int y = 0; y < s.camera.height(); ++y) {
        for (int x = 0; x < s.camera.width(); ++x) {
            RayRecord rec;
            integrator->integrate(*task, x, y, rec, &samples);
            if (!rec.hit) continue;
            const WsRay ray = s.camera.ray(x, y);
            for (const RaySample& smp : samples) {
                const double d = double(smp.value) - s.analytic->field(ray.eye() + ray.dir() * smp.t);
                sq += d * d;
                ++count;
            }
        }
    }
    return count ? std::sqrt(sq / double(count)) : kNaN;
}

Json errorJson(const BenchError& e)
{
    return {{"rms", num(e.rms)},
            {"meanAbs", num(e.meanAbs)},
            {"maxAbs", num(e.maxAbs)},
            {"volDistRms", num(e.volDistRms)},
            {"volDistMeanAbs", num(e.volDistMeanAbs)},
            {"volDistMaxAbs", num(e.volDistMaxAbs)},
            {"volDistCount", e.volDistCount},
            {"volDistMismatch", e.volDistMismatch}};
}

Json runJson(const BenchRun& r)
{
    return {{"algorithm", r.algorithm},
            {"spec", r.spec},
            {"step", num(r.step)},
            {"resolution", r.resolution},
            {"voxelSize", r.voxelSize},
            {"seconds", r.seconds},
            {"medianSeconds", r.medianSeconds},
            {"minSeconds", r.minSeconds},
            {"maxSeconds", r.maxSeconds},
            {"meanSamples", r.meanSamples},
            {"error", errorJson(r.error)}};
}


std::string csvField(const std::string& s)
{
    if (s.find_first_of(",\"\n") == std::string::npos) return s;
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
}

std::string csvNum(double v) { return std::isfinite(v) ? fmt(v, 10) : std::string(); }

std::string runsCsv(const std::string& source, const std::string& reference,
                    const std::vector<BenchRun>& runs)
{
    std::ostringstream s;
    s << "source,algorithm,spec,step,resolution,voxel_size,repeats,median_s,min_s,max_s,"
         "mean_samples,rms,mean_abs,max_abs,voldist_rms,voldist_mean_abs,voldist_max_abs,"
         "voldist_count,voldist_mismatch,reference\n";
    for (const BenchRun& r : runs) {
        s << csvField(source) << ',' << csvField(r.algorithm) << ',' << csvField(r.spec) << ','
          << csvNum(r.step) << ',' << r.resolution << ',' << csvNum(r.voxelSize) << ','
          << r.seconds.size() << ',' << csvNum(r.medianSeconds) << ',' << csvNum(r.minSeconds)
          << ',' << csvNum(r.maxSeconds) << ',' << csvNum(r.meanSamples) << ','
          << csvNum(r.error.rms) << ',' << csvNum(r.error.meanAbs) << ','
          << csvNum(r.error.maxAbs) << ',' << csvNum(r.error.volDistRms) << ','
          << csvNum(r.error.volDistMeanAbs) << ',' << csvNum(r.error.volDistMaxAbs) << ','
          << r.error.volDistCount << ',' << r.error.volDistMismatch << ','
          << csvField(reference) << '\n';
    }
    return s.str();
}

std::string ordersCsv(const std::vector<ConvergenceOrder>& orders)
{
    std::ostringstream s;
    s << "algorithm,refinement,measure,h,error,order_to_next,reference\n";
    for (const ConvergenceOrder& o : orders) {
        for (size_t i = 0; i < o.h.size(); ++i) {
            s << csvField(o.algorithm) << ',' << o.refinement << ',' << o.measure << ','
              << csvNum(o.h[i]) << ',' << csvNum(o.error[i]) << ','
              << (i < o.order.size() ? csvNum(o.order[i]) : std::string()) << ','
              << csvField(o.reference) << '\n';
        }
    }
    return s.str();
}

/// One curve of a plot: a title and its (x, y) points; with xRange (one [lo, hi] per point:
/// the measured min and max of x) the points carry horizontal error bars.
struct Curve
{
    std::string title;
    std::vector<std::pair<double, double>> points;
    std::vector<std::pair<double, double>> xRange;
};

std::string gnuplotQuote(const std::string& s)
{
    std::string q;
    for (char c : s) q += c == '"' || c == '\\' ? std::string("\\") + c : std::string(1, c);
    return "\"" + q + "\"";
}

/// Write NAME.dat and NAME.gp into @a dir and, if gnuplot is installed, draw NAME.png
/// (through a TempFile). @return an empty string, or why the PNG was not drawn.
std::string plotCurves(const std::string& dir, const std::string& name, const std::string& title,
                       const std::string& xLabel, const std::string& yLabel,
                       const std::vector<Curve>& curves, bool draw, std::vector<std::string>& files)
{
    // Data: one block per curve, separated by two blank lines (gnuplot's `index`)
    std::ostringstream dat;
    for (const Curve& c : curves) {
        dat << "# " << c.title << "\n";
        for (size_t i = 0; i < c.points.size(); ++i) {
            const auto& p = c.points[i];
            dat << std::setprecision(12) << p.first << ' ' << p.second;
            if (i < c.xRange.size()) dat << ' ' << c.xRange[i].first << ' ' << c.xRange[i].second;
            dat << '\n';
        }
        dat << "\n\n";
    }
    std::ostringstream gp;
    gp << "# Generated by vdb_compare bench: gnuplot " << name << ".gp draws " << name << ".png\n"
       << "if (!exists(\"outfile\")) outfile = '" << name << ".png'\n"
       << "set terminal pngcairo size 900,650 enhanced font 'sans,11'\n"
       << "set output outfile\n"
       << "set logscale xy\nset grid xtics ytics mxtics mytics\nset key outside right top\n"
       << "set format x '10^{%L}'\nset format y '10^{%L}'\n"
       << "set title " << gnuplotQuote(title) << " noenhanced\n"
       << "set xlabel " << gnuplotQuote(xLabel) << "\nset ylabel " << gnuplotQuote(yLabel) << "\n"
       << "plot ";
    for (size_t i = 0; i < curves.size(); ++i) {
        // Eight colours, then dashed lines; a different point type for every curve
        gp << (i ? ", \\\n     " : "") << "'" << name << ".dat' index " << i
           << (curves[i].xRange.empty() ? " using 1:2 with linespoints" : " using 1:2:3:4 with xerrorlines")
           << " lw 2 lt " << (i % 8 + 1) << " dt " << (i / 8 + 1)
           << " pt " << (i % 13 + 1) << " title " << gnuplotQuote(curves[i].title) << " noenhanced";
    }
    gp << "\n";
    const std::string datPath = (fs::path(dir) / (name + ".dat")).string();
    const std::string gpPath = (fs::path(dir) / (name + ".gp")).string();
    writeTextFile(datPath, dat.str());
    writeTextFile(gpPath, gp.str());
    files.push_back(datPath);
    files.push_back(gpPath);
    if (!draw) return std::string();
    bool drawable = false;
    for (const Curve& c : curves) {
        for (const auto& p : c.points) {
            drawable = drawable || (p.first > 0.0 && p.second > 0.0 && std::isfinite(p.first) &&
                                    std::isfinite(p.second));
        }
    }
    if (!drawable) return name + ".png not drawn: every error is 0 (nothing to show on log axes)";
    if (!programInPath("gnuplot")) {
        return "gnuplot not found (Debian: apt-get install gnuplot-nox): " + name +
               ".png not drawn; run `gnuplot " + name + ".gp` in " + dir + " to draw it";
    }
    const std::string pngPath = (fs::path(dir) / (name + ".png")).string();
    TempFile png(pngPath);
    // An argument vector in the output folder, never a shell: the folder's name is only a
    // working directory, and gnuplot sees file names this function made
    const ProcessResult run = runProcess(
        {"gnuplot", "-e", "outfile='" + fs::path(png.path()).filename().string() + "'", name + ".gp"},
        dir, 120.0);
    if (!run.started) return "gnuplot could not be started: " + name + ".png not drawn";
    if (run.timedOut) return "gnuplot took over 120 s on " + name + ".gp: " + name + ".png not drawn";
    const std::string& output = run.output;
    const int status = run.exitCode;
    std::error_code ec;
    if (status != 0 || !fs::exists(png.path(), ec) || fs::file_size(png.path(), ec) == 0) {
        return "gnuplot failed on " + name + ".gp, " + name + ".png not drawn: " + output;
    }
    png.commit();
    files.push_back(pngPath);
    return std::string();
}

void validate(const BenchJob& job)
{
    if (job.volumePath.empty() == job.scene.empty()) {
        throw UsageError("bench needs exactly one source: a volume file or --scene NAME");
    }
    if (!job.scene.empty() && (job.tf || job.range || job.opacityUnit)) {
        throw UsageError("scene '" + job.scene +
                         "': its exact answer is for its own transfer function, value range and "
                         "opacity unit; --tf, --range and --opacity-unit apply to volume files only");
    }
    if (job.specs.empty()) throw UsageError("bench needs at least one algorithm spec (--algos)");
    for (size_t i = 0; i < job.specs.size(); ++i) {
        if (std::find(job.specs.begin(), job.specs.begin() + long(i), job.specs[i]) !=
            job.specs.begin() + long(i)) {
            throw UsageError("--algos lists '" + job.specs[i] + "' twice");
        }
    }
    for (double s : job.steps) {
        if (!(s > 0.0) || !std::isfinite(s)) {
            throw UsageError("--steps: every step must be a positive number of voxels (got " +
                             fmt(s) + ")");
        }
    }
    for (double t : job.reachTolerances) {
        if (!(t > 0.0) || !std::isfinite(t)) {
            throw UsageError("--reach: every RMS level must be a positive number (got " + fmt(t) +
                             ")");
        }
    }
    if (job.repeats < 1 || job.repeats > kMaxRepeats) {
        throw UsageError("--repeats " + std::to_string(job.repeats) + " is invalid: give 1.." +
                         std::to_string(kMaxRepeats));
    }
    if (job.threads < 0 || job.threads > maxThreads()) {
        throw UsageError("--threads " + std::to_string(job.threads) + " is invalid: give 0 (all) or 1.." +
                         std::to_string(maxThreads()));
    }
    if (job.resolution != 0 && (job.resolution < 2 || job.resolution > kMaxSceneResolution)) {
        throw UsageError("--scene-res " + std::to_string(job.resolution) + " is invalid: give 2.." +
                         std::to_string(kMaxSceneResolution) + " voxels per axis");
    }
    // The scene's voxels (a dense float grid and its voxel copy), before building it
    for (const int res : job.resolutions) {
        if (res > kMaxSceneResolution) {
            throw UsageError("convergence resolution " + std::to_string(res) + " is above " +
                             std::to_string(kMaxSceneResolution) + " voxels per axis");
        }
    }
    if (job.resolution > 0) {
        const uint64_t n = uint64_t(job.resolution);
        MemoryEstimate memory;
        memory.add("the scene's voxels and their copy", n * n * n, 2 * sizeof(float));
        memory.check("--scene-res " + std::to_string(job.resolution),
                     job.maxMemory ? job.maxMemory : defaultMaxMemoryBytes());
    }
    if (job.convergence) {
        std::vector<double> s = job.steps;
        std::sort(s.begin(), s.end());
        const bool distinctSteps = std::adjacent_find(s.begin(), s.end()) == s.end();
        if (s.size() < 2 || !distinctSteps) {
            throw UsageError("--convergence needs at least two distinct --steps (h, h/2, ...)");
        }
        for (size_t i = 1; i < job.resolutions.size(); ++i) {
            if (job.resolutions[i] <= job.resolutions[i - 1] || job.resolutions[i - 1] < 2) {
                throw UsageError("convergence resolutions must increase and be at least 2");
            }
        }
    }
}

Json reachJson(const BenchReach& r)
{
    return {{"algorithm", r.algorithm},
            {"tolerance", r.tolerance},
            {"reached", r.reached},
            {"run", r.reached ? Json(r.run) : Json(nullptr)},
            {"hasStep", r.hasStep},
            {"step", num(r.step)},
            {"rms", num(r.rms)},
            {"medianSeconds", num(r.medianSeconds)},
            {"meanSamples", num(r.meanSamples)}};
}

/// The reach step as text: the step, "(no step)" for algorithms without one, or "not reached"
std::string reachStepText(const BenchReach& r)
{
    if (!r.reached) return "not reached";
    return r.hasStep ? fmt(r.step, 4) : std::string("(no step)");
}

} // namespace

BenchReach reachFor(const std::vector<BenchRun>& runs, const std::string& algorithm,
                    double tolerance)
{
    BenchReach best;
    best.algorithm = algorithm;
    best.tolerance = tolerance;
    for (size_t i = 0; i < runs.size(); ++i) {
        const BenchRun& r = runs[i];
        if (r.algorithm != algorithm) continue;
        const bool stepped = !std::isnan(r.step);
        best.hasStep = best.hasStep || stepped;
        if (!(r.error.rms <= tolerance)) continue; // NaN never reaches
        // Better: the first candidate; a stepped run over an unstepped one; a larger step
        const bool better = !best.reached || (stepped && std::isnan(best.step)) ||
                            (stepped && r.step > best.step);
        if (!better) continue;
        best.reached = true;
        best.run = i;
        best.step = r.step;
        best.rms = r.error.rms;
        best.medianSeconds = r.medianSeconds;
        best.meanSamples = r.meanSamples;
    }
    // hasStep describes the reaching run when there is one
    if (best.reached) best.hasStep = !std::isnan(best.step);
    return best;
}

std::vector<size_t> paretoFront(const std::vector<BenchRun>& runs, bool volDist)
{
    auto error = [&](size_t i) { return volDist ? runs[i].error.volDistRms : runs[i].error.rms; };
    std::vector<size_t> order;
    for (size_t i = 0; i < runs.size(); ++i) {
        if (!std::isnan(error(i))) order.push_back(i);
    }
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
        if (runs[a].medianSeconds != runs[b].medianSeconds) {
            return runs[a].medianSeconds < runs[b].medianSeconds;
        }
        return error(a) < error(b);
    });
    // In increasing time, a run is on the front when its error is below every faster run's
    std::vector<size_t> front;
    double best = std::numeric_limits<double>::infinity();
    for (size_t i : order) {
        if (error(i) < best) {
            front.push_back(i);
            best = error(i);
        }
    }
    return front;
}

std::vector<std::pair<int, size_t>> benchRenderOrder(size_t runs, int repeats)
{
    std::vector<std::pair<int, size_t>> order;
    order.reserve(runs * size_t(std::max(repeats, 0)));
    for (int r = 0; r < repeats; ++r) {
        for (size_t i = 0; i < runs; ++i) order.emplace_back(r, r % 2 ? runs - 1 - i : i);
    }
    return order;
}

CameraSpec defaultBenchCamera()
{
    CameraSpec c;
    c.width = c.height = 64;
    c.viewDir = Vec3d(0.3, -0.4, -1.0);
    return c;
}

BenchReport runBench(const BenchJob& job)
{
    validate(job);
    auto log = [&](const std::string& m) {
        if (job.log) job.log(m);
    };
    BenchReport report;

    // The source: an analytic scene (exact reference) or a volume file (fine reference)
    std::unique_ptr<AnalyticScene> analytic;
    Scene base;
    Vec3d wsLo, wsHi;
    if (!job.scene.empty()) {
        analytic = makeAnalyticScene(job.scene);
        base.analytic = analytic.get();
        base.resolution = job.resolution ? job.resolution : analytic->defaultResolution();
        base.volume = analytic->makeVolume(base.resolution);
        base.tf = analytic->tf();
        base.settings = analytic->renderSettings(job.thresholds, job.threads);
        wsLo = analytic->wsMin();
        wsHi = analytic->wsMax();
        report.source = "scene:" + job.scene;
    } else {
        base.volume = loadVolume(job.volumePath, job.load);
        base.tf = job.tf ? *job.tf : TransferFunction::fromPresetOrFile("default");
        base.settings.integrator.thresholds = job.thresholds;
        base.settings.threads = job.threads;
        const double lo = job.range ? job.range->first : std::min(0.0, double(base.volume.minValue));
        const double hi = job.range ? job.range->second : std::max(0.0, double(base.volume.maxValue));
        base.settings.rangeLo = float(lo);
        base.settings.rangeHi = float(hi);
        const Vec3d vs = base.volume.grid->voxelSize();
        base.settings.integrator.opacityUnit =
            job.opacityUnit ? *job.opacityUnit : std::min({vs[0], vs[1], vs[2]});
        wsLo = Vec3d(std::numeric_limits<double>::max());
        wsHi = Vec3d(-std::numeric_limits<double>::max());
        expandWorldBounds(base.volume, wsLo, wsHi);
        report.source = job.volumePath;
    }
    base.settings.integrator.stopOpacity = job.stopOpacity;
    // The bench reads the image and the thresholds only: without the value range, which it
    // never uses, every variant that can skip transparent space does (enableSkipping)
    base.settings.metrics.range = false;
    validateSettings(base.settings);
    base.camera = makeCamera(job.camera, wsLo, wsHi);
    report.camera = base.camera.describe();
    report.width = base.camera.width();
    report.height = base.camera.height();

    // Parse every spec up front (a bad one fails before any rendering)
    std::vector<AlgorithmSpec> specs;
    for (const std::string& s : job.specs) specs.push_back(parseAlgorithmSpec(s));
    std::vector<double> steps = job.steps;
    std::sort(steps.begin(), steps.end(), std::greater<double>());
    const double minStep = steps.empty() ? kNaN : steps.back();

    // The reference
    RefImage ref;
    if (analytic) {
        log("reference: exact (" + analytic->description() + ")");
        ref = exactImage(*analytic, base.camera, job.thresholds, job.threads);
        report.reference = "exact: " + analytic->description();
    } else {
        AlgorithmSpec r;
        if (!job.referenceSpec.empty()) {
            r = parseAlgorithmSpec(job.referenceSpec);
        } else {
            double smallest = std::isnan(minStep) ? 0.5 : minStep;
            for (const AlgorithmSpec& s : specs) {
                if (hasStep(s)) smallest = std::min(smallest, s.step);
            }
            r = parseAlgorithmSpec("regular:recon=trilinear,value=data");
            r.step = smallest / 16.0;
        }
        report.reference = "run: " + r.canonical();
        log("reference: " + r.canonical());
        ref = fromSide(renderSide(base.volume, r, base.camera, base.tf, base.settings, "A"));
    }

    // Specs x steps (the convergence study reuses their images)
    std::vector<AlgorithmSpec> runSpecs;
    for (size_t i = 0; i < specs.size(); ++i) {
        if (!hasStep(specs[i]) || steps.empty()) {
            runSpecs.push_back(specs[i]);
            report.runs.push_back(plannedRun(base, job.specs[i], specs[i],
                                             hasStep(specs[i]) ? specs[i].step : kNaN));
            continue;
        }
        for (double h : steps) {
            AlgorithmSpec s = specs[i];
            s.step = h;
            runSpecs.push_back(s);
            report.runs.push_back(plannedRun(base, job.specs[i], s, h));
        }
    }
    // Interleaved timing (benchRenderOrder()): repeat r renders every run once, so that load
    // drifting on a shared machine is spread over all runs alike instead of falling on the
    // runs that happen to be rendered at that moment. seconds[r] is the run's time in repeat
    // r. Every render of a run gives the same image: the samples per ray, the error and the
    // convergence image come from its first render (repeat 0), which is then dropped.
    std::vector<RefImage> images(job.convergence ? runSpecs.size() : 0);
    int repeat = -1;
    for (const auto& [r, k] : benchRenderOrder(runSpecs.size(), job.repeats)) {
        if (r != repeat) {
            repeat = r;
            if (r > 0) {
                log("repeat " + std::to_string(r + 1) + "/" + std::to_string(job.repeats) +
                    (r % 2 ? " (every run, in reverse order)" : " (every run, in order)"));
            }
        }
        if (r == 0) log("run " + runSpecs[k].canonical());
        const SideResult img =
            renderSide(base.volume, runSpecs[k], base.camera, base.tf, base.settings, "A");
        BenchRun& run = report.runs[k];
        run.seconds.push_back(img.seconds);
        if (r == 0) {
            measureImage(run, img, &ref);
            if (job.convergence) images[k] = fromSide(img);
        }
    }
    for (BenchRun& run : report.runs) summarizeTimes(run);

    // Reach: per spec and RMS level, the coarsest step that reaches it
    for (const std::string& a : job.specs) {
        for (double t : job.reachTolerances) report.reach.push_back(reachFor(report.runs, a, t));
    }

    report.front = paretoFront(report.runs);
    report.volDistFront = paretoFront(report.runs, true);

    // Convergence: step refinement against the same algorithm at h_min / 16
    if (job.convergence) {
        for (size_t i = 0; i < specs.size(); ++i) {
            if (!hasStep(specs[i])) continue;
            AlgorithmSpec fine = specs[i];
            fine.step = minStep / 16.0;
            log("convergence reference " + fine.canonical());
            const RefImage self = fromSide(
                renderSide(base.volume, fine, base.camera, base.tf, base.settings, "A"));
            ConvergenceOrder o;
            o.algorithm = job.specs[i];
            o.refinement = "step";
            o.measure = "rms-rgba";
            o.reference = "run: " + fine.canonical();
            for (size_t k = 0; k < report.runs.size(); ++k) {
                if (report.runs[k].algorithm != job.specs[i]) continue;
                o.h.push_back(report.runs[k].step);
                o.error.push_back(compareTo(images[k], self).rms);
            }
            o.order = observedOrders(o.h, o.error);
            report.orders.push_back(o);
        }

        // Voxel-size refinement of the analytic field
        if (analytic) {
            std::vector<int> res = job.resolutions;
            if (res.empty()) {
                // Voxel size h, h/2, h/4 around the scene's default resolution
                const int d = std::max(3, (analytic->defaultResolution() + 1) / 2);
                res = {d, 2 * d - 1, 4 * d - 3};
            }
            std::map<std::string, ConvergenceOrder> image, data;
            for (int n : res) {
                Scene s = base;
                s.resolution = n;
                s.volume = analytic->makeVolume(n);
                const double h = analytic->voxelSize(n)[0];
                for (size_t i = 0; i < specs.size(); ++i) {
                    AlgorithmSpec spec = specs[i];
                    if (hasStep(spec) && !std::isnan(minStep)) spec.step = minStep;
                    log("voxel refinement " + std::to_string(n) + "^3 " + spec.canonical());
                    BenchRun run = singleRun(s, job.specs[i], spec,
                                             hasStep(spec) ? spec.step : kNaN, &ref);
                    ConvergenceOrder& oi = image[job.specs[i]];
                    oi.h.push_back(h);
                    oi.error.push_back(run.error.rms);
                    ConvergenceOrder& od = data[job.specs[i]];
                    od.h.push_back(h);
                    od.error.push_back(dataError(s, spec));
                    report.convergenceRuns.push_back(std::move(run));
                }
            }
            for (size_t i = 0; i < specs.size(); ++i) {
                for (auto* m : {&image, &data}) {
                    ConvergenceOrder o = (*m)[job.specs[i]];
                    o.algorithm = job.specs[i];
                    o.refinement = "voxel";
                    o.measure = m == &image ? "rms-rgba" : "rms-data";
                    o.reference = m == &image ? "exact" : "analytic field at the sample positions";
                    o.order = observedOrders(o.h, o.error);
                    report.orders.push_back(o);
                }
            }
        }
    }

    // The table
    {
        std::ostringstream t;
        t << "bench " << report.source << ", " << report.width << "x" << report.height
          << ", reference " << report.reference << "\n";
        t << std::left << std::setw(28) << "algorithm" << std::right << std::setw(9) << "step"
          << std::setw(5) << "res" << std::setw(11) << "median s" << std::setw(11) << "min s"
          << std::setw(11) << "max s" << std::setw(9) << "samples" << std::setw(12) << "RMS"
          << std::setw(12) << "max|d|" << std::setw(12) << "volDist RMS" << "\n";
        for (const BenchRun& r : report.runs) {
            t << std::left << std::setw(28) << r.algorithm << std::right << std::setw(9)
              << (std::isnan(r.step) ? std::string("-") : fmt(r.step, 4)) << std::setw(5)
              << r.resolution << std::setw(11) << fmt(r.medianSeconds, 4) << std::setw(11)
              << fmt(r.minSeconds, 4) << std::setw(11) << fmt(r.maxSeconds, 4) << std::setw(9)
              << fmt(r.meanSamples, 4) << std::setw(12) << fmt(r.error.rms, 4) << std::setw(12)
              << fmt(r.error.maxAbs, 4) << std::setw(12) << fmt(r.error.volDistRms, 4) << "\n";
        }
        if (!report.reach.empty()) {
            t << "reach: the coarsest step with RMS <= level, its median time and RMS\n";
            t << std::left << std::setw(28) << "algorithm" << std::right << std::setw(10)
              << "RMS <=" << std::setw(13) << "step" << std::setw(11) << "median s"
              << std::setw(12) << "RMS" << std::setw(9) << "samples" << "\n";
            for (const BenchReach& r : report.reach) {
                t << std::left << std::setw(28) << r.algorithm << std::right << std::setw(10)
                  << fmt(r.tolerance, 3) << std::setw(13) << reachStepText(r);
                if (r.reached) {
                    t << std::setw(11) << fmt(r.medianSeconds, 4) << std::setw(12)
                      << fmt(r.rms, 4) << std::setw(9) << fmt(r.meanSamples, 4);
                }
                t << "\n";
            }
        }
        for (const bool vd : {false, true}) {
            t << "Pareto front (" << (vd ? "tau0.volDist RMS" : "RMS over RGBA")
              << " against median time):";
            for (size_t i : vd ? report.volDistFront : report.front) {
                const BenchRun& r = report.runs[i];
                t << " " << r.algorithm
                  << (std::isnan(r.step) ? std::string() : "@" + fmt(r.step, 4)) << " ("
                  << fmt(r.medianSeconds, 3) << " s, "
                  << fmt(vd ? r.error.volDistRms : r.error.rms, 3) << ")";
            }
            t << "\n";
        }
        for (const ConvergenceOrder& o : report.orders) {
            t << "order " << o.algorithm << " (" << o.refinement << ", " << o.measure << "):";
            for (size_t i = 0; i < o.h.size(); ++i) {
                t << " h=" << fmt(o.h[i], 4) << " e=" << fmt(o.error[i], 3);
                if (i < o.order.size()) t << " [p=" << fmt(o.order[i], 3) << "]";
            }
            t << "\n";
        }
        report.table = t.str();
    }

    // JSON
    Json j;
    j["version"] = VDBC_VERSION;
    j["source"] = report.source;
    j["reference"] = report.reference;
    j["camera"] = report.camera;
    j["resolution"] = {report.width, report.height};
    j["thresholds"] = job.thresholds;
    j["stopOpacity"] = job.stopOpacity;
    j["repeats"] = job.repeats;
    j["timing"] = "interleaved: repeat r renders every run once, in the order of runs on even r, "
                  "reversed on odd r; seconds[r] is a run's time in repeat r";
    j["threads"] = job.threads;
    j["specs"] = job.specs;
    j["steps"] = job.steps;
    j["runs"] = Json::array();
    for (const BenchRun& r : report.runs) j["runs"].push_back(runJson(r));
    j["reach"] = {{"measure", "rms over RGBA against the reference"},
                  {"rule", "per algorithm and level: the largest step of the runs whose RMS is "
                           "<= the level (algorithms without a step: their one run); "
                           "reached false when none is"},
                  {"tolerances", job.reachTolerances},
                  {"results", Json::array()}};
    for (const BenchReach& r : report.reach) j["reach"]["results"].push_back(reachJson(r));
    j["front"] = {{"rule", "runs no other run beats in both median time and error, in "
                           "increasing time (indices into runs)"},
                  {"rms", report.front},
                  {"volDistRms", report.volDistFront}};
    if (job.convergence) {
        j["convergenceRuns"] = Json::array();
        for (const BenchRun& r : report.convergenceRuns) j["convergenceRuns"].push_back(runJson(r));
        j["orders"] = Json::array();
        for (const ConvergenceOrder& o : report.orders) {
            Json orders = Json::array();
            for (double p : o.order) orders.push_back(num(p));
            Json errors = Json::array();
            for (double e : o.error) errors.push_back(num(e));
            j["orders"].push_back({{"algorithm", o.algorithm},
                                   {"refinement", o.refinement},
                                   {"measure", o.measure},
                                   {"reference", o.reference},
                                   {"h", o.h},
                                   {"error", errors},
                                   {"order", orders}});
        }
    }

    // Files
    if (!job.outDir.empty()) {
        std::error_code ec;
        fs::create_directories(job.outDir, ec);
        if (ec || !fs::is_directory(job.outDir)) {
            throw OutputError("cannot create the output folder '" + job.outDir + "': " + ec.message());
        }
        const std::string csv = (fs::path(job.outDir) / "bench.csv").string();
        writeTextFile(csv, runsCsv(report.source, report.reference, report.runs));
        report.files.push_back(csv);
        std::vector<std::string> messages;
        for (const bool vd : {false, true}) {
            // One curve per algorithm, and the Pareto front over all of them
            std::map<std::string, Curve> byAlgo;
            std::vector<std::string> order;
            for (const BenchRun& r : report.runs) {
                if (!byAlgo.count(r.algorithm)) order.push_back(r.algorithm);
                byAlgo[r.algorithm].title = r.algorithm;
                byAlgo[r.algorithm].points.emplace_back(
                    r.medianSeconds, vd ? r.error.volDistRms : r.error.rms);
                byAlgo[r.algorithm].xRange.emplace_back(r.minSeconds, r.maxSeconds);
            }
            std::vector<Curve> curves;
            for (const std::string& a : order) curves.push_back(byAlgo[a]);
            Curve front;
            front.title = "Pareto front";
            for (size_t i : vd ? report.volDistFront : report.front) {
                front.points.emplace_back(report.runs[i].medianSeconds,
                                          vd ? report.runs[i].error.volDistRms
                                             : report.runs[i].error.rms);
            }
            curves.push_back(front);
            const std::string refName = analytic ? "exact reference" : report.reference;
            const std::string m = plotCurves(
                job.outDir, vd ? "bench_voldist" : "bench",
                "run time against error: " + report.source,
                "median render time (s), bars: min..max of the repeats",
                (vd ? "RMS error of tau0.volDist (" : "RMS error over RGBA (") + refName + ")",
                curves, job.plot, report.files);
            if (!m.empty()) messages.push_back(m);
        }
        if (job.convergence) {
            const std::string ccsv = (fs::path(job.outDir) / "convergence.csv").string();
            writeTextFile(ccsv, ordersCsv(report.orders));
            report.files.push_back(ccsv);
            for (const char* refinement : {"step", "voxel"}) {
                std::vector<Curve> curves;
                for (const ConvergenceOrder& o : report.orders) {
                    if (o.refinement != refinement) continue;
                    Curve c;
                    c.title = o.algorithm + " (" + o.measure + ")";
                    for (size_t i = 0; i < o.h.size(); ++i) c.points.emplace_back(o.h[i], o.error[i]);
                    curves.push_back(c);
                }
                if (curves.empty()) continue;
                const bool step = std::string(refinement) == "step";
                const std::string m = plotCurves(
                    job.outDir, std::string("convergence_") + refinement,
                    std::string(step ? "step refinement: " : "voxel-size refinement: ") + report.source,
                    step ? "step h (voxels)" : "voxel size h (world)", "RMS error", curves,
                    job.plot, report.files);
                if (!m.empty()) messages.push_back(m);
            }
        }
        for (const std::string& m : messages) {
            report.plotMessage += (report.plotMessage.empty() ? "" : "\n") + m;
            log(m);
        }
        const std::string jsonPath = (fs::path(job.outDir) / "bench.json").string();
        report.files.push_back(jsonPath);
        j["files"] = report.files;
        j["plotMessage"] = report.plotMessage;
        report.json = j.dump(2) + "\n";
        writeTextFile(jsonPath, report.json);
    } else {
        report.json = j.dump(2) + "\n";
    }
    return report;
}

} // namespace vdbc
