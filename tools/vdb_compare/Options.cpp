#include "Options.h"

#include <vdbc/core/Exceptions.h>

#include <boost/program_options.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <filesystem>
#include <iomanip>
#include <optional>
#include <sstream>

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace vdbc_cli {

namespace {

using vdbc::UsageError;

std::vector<double> parseNumbers(const std::string& text, const std::string& option, size_t n,
                                 char sep = ',')
{
    std::vector<double> v;
    std::istringstream in(text);
    std::string tok;
    while (std::getline(in, tok, sep)) {
        char* end = nullptr;
        const double x = std::strtod(tok.c_str(), &end);
        if (tok.empty() || end == tok.c_str() || *end != '\0' || !std::isfinite(x)) {
            throw UsageError("--" + option + " '" + text + "': '" + tok +
                             "' is not a finite number");
        }
        v.push_back(x);
    }
    if (v.size() != n) {
        throw UsageError("--" + option + " '" + text + "' needs " + std::to_string(n) +
                         " numbers separated by '" + std::string(1, sep) + "'");
    }
    return v;
}

vdbc::Vec3d parseVec3(const std::string& text, const std::string& option)
{
    const auto v = parseNumbers(text, option, 3);
    return vdbc::Vec3d(v[0], v[1], v[2]);
}

template<class E>
E choose(const std::string& value, const std::string& option,
         const std::vector<std::pair<std::string, E>>& choices)
{
    std::string valid;
    for (const auto& c : choices) {
        if (c.first == value) return c.second;
        valid += (valid.empty() ? "" : ", ") + c.first;
    }
    throw UsageError("--" + option + " '" + value + "' is invalid; valid choices: " + valid);
}

po::options_description optionsDescription()
{
    po::options_description input("Input");
    input.add_options()
        ("volume", po::value<std::vector<std::string>>()->composing(),
         "volume file (also positional): .vdb, .nrrd/.nhdr, .mhd/.mha or raw")
        ("grid", po::value<std::string>()->default_value(""),
         "grid name in a .vdb (default: the first scalar grid)")
        ("levelset", po::value<std::string>()->default_value("refuse"),
         "level-set grids: refuse | fog (convert with sdfToFogVolume)")
        ("nan", po::value<std::string>()->default_value("error"),
         "NaN/Inf voxels: error | zero")
        ("raw-dims", po::value<std::string>(), "raw files: X,Y,Z")
        ("raw-type", po::value<std::string>(), "raw files: u8|i8|u16|i16|u32|i32|f32|f64")
        ("raw-endian", po::value<std::string>()->default_value("little"), "raw files: little|big")
        ("raw-spacing", po::value<std::string>()->default_value("1,1,1"), "raw files: SX,SY,SZ")
        ("raw-offset", po::value<uint64_t>()->default_value(0), "raw files: header bytes to skip");

    po::options_description scene("Scene");
    scene.add_options()
        ("a", po::value<std::string>()->default_value("regular"), "algorithm spec of side A")
        ("b", po::value<std::string>(), "algorithm spec of side B (default: A's spec)")
        ("algo", po::value<std::string>(), "render: the algorithm spec (same as --a)")
        ("tf", po::value<std::string>()->default_value("default"),
         "transfer function: a preset (see `list`) or a file of 'u r g b a' lines")
        ("range", po::value<std::string>(), "LO,HI data values mapped to the TF's 0..1 "
                                            "(default: the data's min..max)")
        ("opacity-unit", po::value<double>(),
         "world length the TF opacity refers to (default: one voxel of volume A)")
        ("projection", po::value<std::string>()->default_value("orthographic"),
         "orthographic | perspective")
        ("res", po::value<std::string>()->default_value("512x512"), "image size WxH")
        ("view-dir", po::value<std::string>()->default_value("0,0,-1"),
         "view direction X,Y,Z, framing the volumes automatically")
        ("eye", po::value<std::string>(), "eye position X,Y,Z (instead of --view-dir)")
        ("lookat", po::value<std::string>(), "point looked at (default: the volumes' centre)")
        ("up", po::value<std::string>()->default_value("0,1,0"), "up vector X,Y,Z")
        ("fov", po::value<double>()->default_value(30.0), "perspective: horizontal field of view, degrees")
        ("ortho-width", po::value<double>(), "orthographic: image width in world units");

    po::options_description integ("Integration and metrics");
    integ.add_options()
        ("threshold", po::value<std::vector<std::string>>()->composing(),
         "opacity threshold tau (repeatable or comma-separated; default 0.11)")
        ("direction", po::value<std::string>()->default_value("front-to-back"),
         "threshold accumulation: front-to-back | back-to-front")
        ("stop-opacity", po::value<double>()->default_value(0.99),
         "end a ray once its opacity reaches this (front to back)")
        ("metrics", po::value<std::string>()->default_value("all"),
         "metric groups to compute and write, comma-separated: image (R G B A, always), "
         "samples, range, span, tau, all (docs/METRICS.md); e.g. --metrics image")
        ("fail-above", po::value<double>(),
         "exit 1 when any pixel's |B-A| in R, G, B or A exceeds this")
        ("vector-metrics", po::value<std::string>(),
         "compare: sample-vector metrics, KIND:CHANNEL[:VARIATION] items, e.g. "
         "dot:red,corr:data:resample-short (docs/METRICS.md)")
        ("vector-stop", po::value<double>(),
         "compare: sample vectors end where the accumulated opacity reaches this "
         "(default: --stop-opacity)")
        ("threads", po::value<int>()->default_value(0), "worker threads (0: all)")
        ("no-skip", po::bool_switch(),
         "no empty-space skipping (the output is identical; for timing comparisons)")
        ("brick-mb", po::value<double>()->default_value(2048.0),
         "memory per side for the padded voxel bricks of the ray loops, MB (0: read the tree; "
         "the output is identical)")
        ("no-simd", po::bool_switch(),
         "sample one by one, without the SIMD batches of regular trilinear sampling (the "
         "output is identical; for timing comparisons)");

    po::options_description output("Output");
    output.add_options()
        ("output,o", po::value<std::string>(), "output folder (created if missing)")
        ("no-previews", po::bool_switch(), "do not write the PNG previews")
        ("no-exr", po::bool_switch(), "do not write compare.exr / render.exr")
        ("no-vdb", po::bool_switch(),
         "do not write metrics.vdb (nor collect the tau hit voxels its grids count)")
        ("exr-compression", po::value<std::string>()->default_value("zip"),
         "compare.exr / render.exr pixels: zip (deflated blocks of 16 scanlines) | none "
         "(stored as they are: larger, faster to write; the same floats)")
        ("timings", po::bool_switch(), "report stage times (also in summary.json)")
        ("quiet,q", po::bool_switch(), "no progress or table output")
        ("config", po::value<std::string>(), "read options from an INI file (e.g. DIR/run.ini)");

    po::options_description bench("Bench (vdb_compare bench)");
    bench.add_options()
        ("scene", po::value<std::string>(),
         "an analytic scene with an exact answer instead of a volume: box, ramp, linear-color, "
         "gaussian, sphere, marschner-lobb")
        ("scene-res", po::value<int>()->default_value(0), "scene voxels per axis (0: its default)")
        ("algos", po::value<std::string>()->default_value("regular;cellface"),
         "algorithm specs separated by ';', one curve each")
        ("steps", po::value<std::string>()->default_value("1,0.5,0.25"),
         "steps in voxels, replacing the step of specs that have one")
        ("repeats", po::value<int>()->default_value(5),
         "renders per run (median, min, max); each repeat renders every run once")
        ("convergence", po::bool_switch(), "also measure convergence orders (step and voxel refinement)")
        ("resolutions", po::value<std::string>(), "convergence: scene voxels per axis, e.g. 9,17,33")
        ("reference", po::value<std::string>(),
         "files: the reference spec (default regular at 1/16 of the smallest step)")
        ("reach", po::value<std::string>()->default_value("0.01,0.001"),
         "RMS levels of the reach summary: per spec the coarsest step with RMS <= each level");

    po::options_description all;
    all.add(input).add(scene).add(integ).add(output).add(bench);
    return all;
}

/// The raw layout options, or none when neither --raw-dims nor --raw-type is given.
std::optional<vdbc::RawLayout> parseRawLayout(const po::variables_map& vm)
{
    if (!vm.count("raw-dims") && !vm.count("raw-type")) return std::nullopt;
    if (!vm.count("raw-dims") || !vm.count("raw-type")) {
        throw UsageError("raw input needs both --raw-dims X,Y,Z and --raw-type T");
    }
    vdbc::RawLayout raw;
    const auto d = parseNumbers(vm["raw-dims"].as<std::string>(), "raw-dims", 3);
    for (int i = 0; i < 3; ++i) {
        if (d[i] < 1 || d[i] != std::floor(d[i]) || d[i] > 9.2e18) {
            throw UsageError("--raw-dims '" + vm["raw-dims"].as<std::string>() +
                             "' needs three positive integers");
        }
        raw.dims[i] = int64_t(d[i]);
    }
    raw.type = vdbc::parseScalarType(vm["raw-type"].as<std::string>());
    raw.endian = choose<vdbc::Endian>(vm["raw-endian"].as<std::string>(), "raw-endian",
                                      {{"little", vdbc::Endian::Little},
                                       {"big", vdbc::Endian::Big}});
    const auto sp = parseNumbers(vm["raw-spacing"].as<std::string>(), "raw-spacing", 3);
    for (int i = 0; i < 3; ++i) {
        if (!(sp[i] > 0.0)) throw UsageError("--raw-spacing values must be positive");
        raw.spacing[i] = sp[i];
    }
    raw.offset = vm["raw-offset"].as<uint64_t>();
    return raw;
}

/// The bench job from the parsed options (the shared input and scene options apply).
void parseBench(const po::variables_map& vm, vdbc::BenchJob& b)
{
    const auto vols =
        vm.count("volume") ? vm["volume"].as<std::vector<std::string>>() : std::vector<std::string>{};
    if (vm.count("scene") == (vols.size() == 1 ? 1u : 0u) || vols.size() > 1) {
        throw UsageError("bench takes one volume or --scene NAME");
    }
    if (vm.count("scene")) b.scene = vm["scene"].as<std::string>();
    else b.volumePath = vols[0];
    b.resolution = vm["scene-res"].as<int>();
    b.load.gridName = vm["grid"].as<std::string>();
    b.load.nan = choose<vdbc::NanPolicy>(vm["nan"].as<std::string>(), "nan",
                                         {{"error", vdbc::NanPolicy::Error},
                                          {"zero", vdbc::NanPolicy::Zero}});
    b.load.raw = parseRawLayout(vm);
    if (!vm["tf"].defaulted()) b.tf = vdbc::TransferFunction::fromPresetOrFile(vm["tf"].as<std::string>());
    if (vm.count("range")) {
        const auto r = parseNumbers(vm["range"].as<std::string>(), "range", 2);
        b.range = std::make_pair(r[0], r[1]);
    }
    if (vm.count("opacity-unit")) b.opacityUnit = vm["opacity-unit"].as<double>();
    if (!vm["res"].defaulted()) {
        const auto wh = parseNumbers(vm["res"].as<std::string>(), "res", 2, 'x');
        b.camera.width = int(wh[0]);
        b.camera.height = int(wh[1]);
    }
    if (!vm["view-dir"].defaulted()) b.camera.viewDir = parseVec3(vm["view-dir"].as<std::string>(), "view-dir");
    if (!vm["projection"].defaulted()) {
        b.camera.projection = choose<vdbc::Projection>(
            vm["projection"].as<std::string>(), "projection",
            {{"orthographic", vdbc::Projection::Orthographic},
             {"perspective", vdbc::Projection::Perspective}});
    }
    b.specs.clear();
    std::istringstream algos(vm["algos"].as<std::string>());
    for (std::string a; std::getline(algos, a, ';');) {
        if (!a.empty()) b.specs.push_back(a);
    }
    b.steps.clear();
    std::istringstream steps(vm["steps"].as<std::string>());
    for (std::string x; std::getline(steps, x, ',');) b.steps.push_back(parseNumbers(x, "steps", 1)[0]);
    b.repeats = vm["repeats"].as<int>();
    b.threads = vm["threads"].as<int>();
    b.convergence = vm["convergence"].as<bool>();
    if (vm.count("resolutions")) {
        std::istringstream rs(vm["resolutions"].as<std::string>());
        for (std::string x; std::getline(rs, x, ',');) b.resolutions.push_back(int(parseNumbers(x, "resolutions", 1)[0]));
    }
    if (vm.count("reference")) b.referenceSpec = vm["reference"].as<std::string>();
    b.reachTolerances.clear();
    std::istringstream reach(vm["reach"].as<std::string>());
    for (std::string x; std::getline(reach, x, ',');) {
        if (!x.empty()) b.reachTolerances.push_back(parseNumbers(x, "reach", 1)[0]);
    }
    if (vm.count("threshold")) {
        b.thresholds.clear();
        for (const std::string& t : vm["threshold"].as<std::vector<std::string>>()) {
            b.thresholds.push_back(parseNumbers(t, "threshold", 1)[0]);
        }
    }
    if (!vm.count("output")) throw UsageError("bench needs an output folder: -o DIR");
    b.outDir = vm["output"].as<std::string>();
}

} // namespace

std::string usageText(const std::string& topic)
{
    std::ostringstream s;
    s << "vdb_compare " << VDBC_VERSION
      << " - explain why two direct volume renderings differ (Kim & Pang 1997)\n\n"
         "usage:\n"
         "  vdb_compare compare VOLUME [VOLUME_B] -o DIR [--a SPEC] [--b SPEC] [options]\n"
         "  vdb_compare render VOLUME -o DIR [--algo SPEC] [options]\n"
         "  vdb_compare bench VOLUME|--scene NAME -o DIR [--algos 'SPEC;SPEC'] [--steps 1,0.5]\n"
         "                    [--repeats N] [--convergence]   run time against error\n"
         "  vdb_compare list                 algorithms, their keys and defaults, TF presets\n"
         "  vdb_compare help [COMMAND]       this text\n"
         "  vdb_compare --version\n\n"
         "exit codes: 0 success, 1 differences over --fail-above, 2 usage or input error,\n"
         "            3 output error, 4 internal error\n";
    if (topic != "list") s << "\n" << optionsDescription();
    return s.str();
}

std::string listText()
{
    std::ostringstream s;
    s << "algorithms (spec grammar: name[:key=value,...]; ':' or ',' separate keys)\n";
    for (const vdbc::AlgorithmInfo& a : vdbc::listAlgorithms()) {
        s << "\n  " << a.name << "\n      " << a.description << "\n";
        for (const vdbc::AlgorithmKey& k : a.keys) {
            s << "      " << std::left << std::setw(8) << k.key << " default " << std::setw(10)
              << k.defaultValue << " " << k.help << "\n";
        }
    }
    s << "\ntransfer function presets (--tf):";
    for (const std::string& n : vdbc::TransferFunction::presetNames()) s << " " << n;
    s << "\n";
    return s.str();
}

ParsedCommand parseCommandLine(int argc, const char* const* argv)
{
    ParsedCommand pc;
    if (argc < 2) {
        pc.command = Command::Help;
        return pc;
    }
    const std::string cmd = argv[1];
    if (cmd == "--version" || cmd == "version") {
        pc.command = Command::Version;
        return pc;
    }
    if (cmd == "help" || cmd == "--help" || cmd == "-h") {
        pc.command = Command::Help;
        if (argc > 2) pc.helpTopic = argv[2];
        return pc;
    }
    if (cmd == "list") {
        pc.command = Command::List;
        return pc;
    }
    if (cmd != "compare" && cmd != "render" && cmd != "bench") {
        throw UsageError("unknown command '" + cmd + "'; valid commands: compare, render, bench, "
                         "list, help");
    }
    pc.command = cmd == "compare" ? Command::Compare
                                  : (cmd == "render" ? Command::Render : Command::Bench);

    // Parse the command line, then the config file (the command line wins)
    po::options_description desc = optionsDescription();
    po::positional_options_description pos;
    pos.add("volume", -1);
    po::variables_map vm;
    try {
        po::store(po::command_line_parser(argc - 1, argv + 1)
                      .options(desc)
                      .positional(pos)
                      .style(po::command_line_style::unix_style)
                      .run(),
                  vm);
        if (vm.count("config")) {
            const std::string cfg = vm["config"].as<std::string>();
            std::ifstream f(cfg);
            if (!f) throw UsageError("--config '" + cfg + "' cannot be read");
            po::store(po::parse_config_file(f, desc), vm);
        }
        po::notify(vm);
    } catch (const po::error& e) {
        throw UsageError(std::string(e.what()) + " (see `vdb_compare help`)");
    }

    pc.quiet = vm["quiet"].as<bool>();
    if (pc.command == Command::Bench) {
        parseBench(vm, pc.bench);
        return pc;
    }
    vdbc::Job& job = pc.job;
    job.mode = pc.command == Command::Compare ? vdbc::JobMode::Compare : vdbc::JobMode::Render;

    // Volumes
    const auto vols =
        vm.count("volume") ? vm["volume"].as<std::vector<std::string>>() : std::vector<std::string>{};
    const size_t maxVols = job.mode == vdbc::JobMode::Compare ? 2 : 1;
    if (vols.empty() || vols.size() > maxVols) {
        throw UsageError(cmd + " takes " + (maxVols == 2 ? "one or two volumes" : "one volume") +
                         ", " + std::to_string(vols.size()) + " given");
    }
    job.pathA = vols[0];
    if (vols.size() > 1) job.pathB = vols[1];

    // Algorithms
    std::string specA = vm["a"].as<std::string>();
    if (vm.count("algo")) {
        if (job.mode == vdbc::JobMode::Compare) throw UsageError("--algo is for render; use --a/--b");
        if (!vm["a"].defaulted()) throw UsageError("give --algo or --a, not both");
        specA = vm["algo"].as<std::string>();
    }
    if (vm.count("b") && job.mode == vdbc::JobMode::Render) throw UsageError("render has no side B: --b is for compare");
    job.specA = vdbc::parseAlgorithmSpec(specA);
    job.specB = vm.count("b") ? vdbc::parseAlgorithmSpec(vm["b"].as<std::string>()) : job.specA;
    if (job.mode == vdbc::JobMode::Compare && job.pathB.empty() && !vm.count("b")) {
        throw UsageError("compare needs two volumes, or one volume and --b SPEC");
    }

    // Loading
    job.load.gridName = vm["grid"].as<std::string>();
    job.load.levelSet = choose<vdbc::LevelSetPolicy>(
        vm["levelset"].as<std::string>(), "levelset",
        {{"refuse", vdbc::LevelSetPolicy::Refuse}, {"fog", vdbc::LevelSetPolicy::Fog}});
    job.load.nan = choose<vdbc::NanPolicy>(vm["nan"].as<std::string>(), "nan",
                                           {{"error", vdbc::NanPolicy::Error},
                                            {"zero", vdbc::NanPolicy::Zero}});
    job.load.raw = parseRawLayout(vm);

    // Scene
    job.tf = vdbc::TransferFunction::fromPresetOrFile(vm["tf"].as<std::string>());
    if (vm.count("range")) {
        const auto r = parseNumbers(vm["range"].as<std::string>(), "range", 2);
        if (!(r[1] > r[0])) throw UsageError("--range LO,HI needs LO < HI");
        job.range = std::make_pair(r[0], r[1]);
    }
    if (vm.count("opacity-unit")) job.opacityUnit = vm["opacity-unit"].as<double>();
    vdbc::CameraSpec& cam = job.camera;
    cam.projection = choose<vdbc::Projection>(
        vm["projection"].as<std::string>(), "projection",
        {{"orthographic", vdbc::Projection::Orthographic}, {"ortho", vdbc::Projection::Orthographic},
         {"perspective", vdbc::Projection::Perspective}});
    {
        const std::string res = vm["res"].as<std::string>();
        const auto wh = parseNumbers(res, "res", 2, 'x');
        if (wh[0] < 1 || wh[1] < 1 || wh[0] != std::floor(wh[0]) || wh[1] != std::floor(wh[1])) {
            throw UsageError("--res '" + res + "' needs two positive integers WxH");
        }
        cam.width = int(std::min(wh[0], 1e9));
        cam.height = int(std::min(wh[1], 1e9));
    }
    cam.viewDir = parseVec3(vm["view-dir"].as<std::string>(), "view-dir");
    if (vm.count("eye")) cam.eye = parseVec3(vm["eye"].as<std::string>(), "eye");
    if (vm.count("lookat")) {
        if (!cam.eye) throw UsageError("--lookat needs --eye");
        cam.lookat = parseVec3(vm["lookat"].as<std::string>(), "lookat");
    }
    cam.up = parseVec3(vm["up"].as<std::string>(), "up");
    cam.fovDegrees = vm["fov"].as<double>();
    if (vm.count("ortho-width")) cam.orthoWidth = vm["ortho-width"].as<double>();

    // Integration
    vdbc::IntegratorSettings& in = job.render.integrator;
    if (vm.count("threshold")) {
        in.thresholds.clear();
        for (const std::string& t : vm["threshold"].as<std::vector<std::string>>()) {
            std::istringstream ts(t);
            std::string one;
            while (std::getline(ts, one, ',')) {
                in.thresholds.push_back(parseNumbers(one, "threshold", 1)[0]);
            }
        }
    }
    in.direction = choose<vdbc::Direction>(vm["direction"].as<std::string>(), "direction",
                                           {{"front-to-back", vdbc::Direction::FrontToBack},
                                            {"back-to-front", vdbc::Direction::BackToFront}});
    in.stopOpacity = vm["stop-opacity"].as<double>();
    job.render.metrics = vdbc::parseMetricSelection(vm["metrics"].as<std::string>());
    if (vm.count("fail-above")) {
        job.failAbove = vm["fail-above"].as<double>();
        if (!(job.failAbove >= 0.0)) throw UsageError("--fail-above must be >= 0");
    }
    if (vm.count("vector-metrics")) {
        if (job.mode != vdbc::JobMode::Compare) throw UsageError("--vector-metrics is for compare");
        job.vectorMetrics = vdbc::parseVectorMetrics(vm["vector-metrics"].as<std::string>());
    }
    if (vm.count("vector-stop")) job.vectorStop = vm["vector-stop"].as<double>();
    job.render.threads = vm["threads"].as<int>();
    job.render.skipEmpty = !vm["no-skip"].as<bool>();
    job.render.integrator.simd = !vm["no-simd"].as<bool>();
    {
        const double mb = vm["brick-mb"].as<double>();
        if (!(mb >= 0.0 && mb <= 1e9)) {
            throw UsageError("--brick-mb must be a size in MB between 0 and 1e9, got " +
                             std::to_string(mb));
        }
        job.render.brickBudget = size_t(mb * 1048576.0);
    }
    if (job.render.threads < 0) throw UsageError("--threads must be 0 (all) or positive");

    // Output
    if (!vm.count("output")) throw UsageError(cmd + " needs an output folder: -o DIR");
    job.outDir = vm["output"].as<std::string>();
    job.writePreviews = !vm["no-previews"].as<bool>();
    job.writeExrFile = !vm["no-exr"].as<bool>();
    job.writeVdbFile = !vm["no-vdb"].as<bool>();
    job.exrCompression = choose<vdbc::ExrCompression>(
        vm["exr-compression"].as<std::string>(), "exr-compression",
        {{"zip", vdbc::ExrCompression::Zip}, {"none", vdbc::ExrCompression::None}});
    job.timings = vm["timings"].as<bool>();

    // Validate the integration settings before any I/O (range and unit are checked later)
    {
        vdbc::RenderSettings probe = job.render;
        vdbc::validateSettings(probe);
    }

    // The effective settings, as a config file that repeats the run
    std::ostringstream ini;
    ini << "# vdb_compare " << VDBC_VERSION << ": effective settings of a `" << cmd
        << "` run.\n# Repeat it with: vdb_compare " << cmd << " --config run.ini\n";
    ini.precision(17);
    for (const std::string& v : vols) ini << "volume = " << fs::absolute(v).string() << "\n";
    auto put = [&](const std::string& key, const std::string& value) {
        ini << key << " = " << value << "\n";
        job.settingsEcho.emplace_back(key, value);
    };
    for (const std::string& v : vols) job.settingsEcho.emplace_back("volume", v);
    put("a", job.specA.canonical());
    if (job.mode == vdbc::JobMode::Compare) put("b", job.specB.canonical());
    for (const auto& key : {"grid", "levelset", "nan", "raw-dims", "raw-type", "raw-endian",
                            "raw-spacing", "range", "projection", "res", "view-dir", "eye",
                            "lookat", "up", "direction"}) {
        if (vm.count(key) && !vm[key].as<std::string>().empty()) put(key, vm[key].as<std::string>());
    }
    if (vm.count("raw-dims")) put("raw-offset", std::to_string(vm["raw-offset"].as<uint64_t>()));
    {
        const std::string tfArg = vm["tf"].as<std::string>();
        const auto presets = vdbc::TransferFunction::presetNames();
        const bool preset = std::find(presets.begin(), presets.end(), tfArg) != presets.end();
        put("tf", preset ? tfArg : fs::absolute(tfArg).string());
    }
    auto num = [](double x) {
        std::ostringstream s;
        s.precision(17);
        s << x;
        return s.str();
    };
    if (vm.count("opacity-unit")) put("opacity-unit", num(vm["opacity-unit"].as<double>()));
    put("fov", num(cam.fovDegrees));
    if (cam.orthoWidth) put("ortho-width", num(*cam.orthoWidth));
    for (double t : in.thresholds) put("threshold", num(t));
    put("stop-opacity", num(in.stopOpacity));
    {
        std::string groups;
        for (const std::string& g : job.render.metrics.groups()) groups += (groups.empty() ? "" : ",") + g;
        put("metrics", groups);
    }
    if (vm.count("fail-above")) put("fail-above", num(job.failAbove));
    if (!job.vectorMetrics.empty()) {
        std::string list;
        for (const auto& m : job.vectorMetrics) list += (list.empty() ? "" : ",") + m.canonical();
        put("vector-metrics", list);
    }
    if (job.vectorStop) put("vector-stop", num(*job.vectorStop));
    put("threads", std::to_string(job.render.threads));
    put("output", job.outDir);
    if (!job.writePreviews) put("no-previews", "true");
    if (!job.writeExrFile) put("no-exr", "true");
    if (!job.writeVdbFile) put("no-vdb", "true");
    if (job.exrCompression != vdbc::ExrCompression::Zip) put("exr-compression", "none");
    if (!job.render.skipEmpty) put("no-skip", "true");
    if (!job.render.integrator.simd) put("no-simd", "true");
    if (vm.count("brick-mb") && !vm["brick-mb"].defaulted()) put("brick-mb", num(vm["brick-mb"].as<double>()));
    if (job.timings) put("timings", "true");
    pc.runIni = ini.str();
    job.extraFiles.emplace_back("run.ini", pc.runIni);
    return pc;
}

} // namespace vdbc_cli
