#include "vdbc/cli/Options.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"

#include <boost/program_options.hpp>

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <optional>
#include <set>
#include <sstream>

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace vdbc {
namespace cli {

namespace {

// ------------------------------------------------------------------------------------------------
// Values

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

/// Every number of a repeatable option whose values may also be comma-separated lists
std::vector<double> parseNumberList(const std::vector<std::string>& values, const std::string& option)
{
    std::vector<double> out;
    for (const std::string& v : values) {
        std::istringstream in(v);
        for (std::string one; std::getline(in, one, ',');) {
            out.push_back(parseNumbers(trim(one), option, 1)[0]);
        }
    }
    return out;
}

Vec3d parseVec3(const std::string& text, const std::string& option)
{
    const auto v = parseNumbers(text, option, 3);
    return Vec3d(v[0], v[1], v[2]);
}

template<class E>
E choose(const std::string& value, const std::string& option,
         const std::vector<std::pair<std::string, E>>& choices)
{
    std::vector<std::string> valid;
    for (const auto& c : choices) {
        if (c.first == value) return c.second;
        valid.push_back(c.first);
    }
    throw UsageError("--" + option + " '" + value + "' is invalid" + didYouMean(value, valid) +
                     "; valid choices: " + join(valid, ", "));
}

/// The given value of an option (not its displayed default)
bool given(const po::variables_map& vm, const char* key)
{
    return vm.count(key) && !vm[key].defaulted();
}

const std::string& text(const po::variables_map& vm, const char* key)
{
    return vm[key].as<std::string>();
}

// ------------------------------------------------------------------------------------------------
// The option groups, each declared once. A group's defaults are the library's (passed in), shown
// by `help` in shortest round-trip form; a value that is not given keeps that default.

po::typed_value<double>* number(double defaultValue)
{
    return po::value<double>()->default_value(defaultValue, shortest(defaultValue));
}

std::string vec3Text(const Vec3d& v)
{
    return shortest(v[0]) + "," + shortest(v[1]) + "," + shortest(v[2]);
}

po::options_description inputOptions()
{
    const RawLayout raw;
    po::options_description g("Input");
    g.add_options()
        ("volume", po::value<std::vector<std::string>>(),
         "volume file (also positional): .vdb, .nrrd/.nhdr, .mhd/.mha or raw")
        ("grid", po::value<std::string>(), "grid name in a .vdb (default: the first scalar grid)")
        ("levelset", po::value<std::string>()->default_value("refuse"),
         "level-set grids: refuse | fog (convert with sdfToFogVolume)")
        ("nan", po::value<std::string>()->default_value("error"), "NaN/Inf voxels: error | zero")
        ("raw-dims", po::value<std::string>(), "raw files: X,Y,Z")
        ("raw-type", po::value<std::string>(), "raw files: u8|i8|u16|i16|u32|i32|f32|f64")
        ("raw-endian", po::value<std::string>()->default_value("little"), "raw files: little|big")
        ("raw-spacing", po::value<std::string>()->default_value(
             shortest(raw.spacing[0]) + "," + shortest(raw.spacing[1]) + "," + shortest(raw.spacing[2])),
         "raw files: SX,SY,SZ")
        ("raw-offset", po::value<uint64_t>()->default_value(raw.offset),
         "raw files: header bytes to skip");
    return g;
}

po::options_description viewOptions(const CameraSpec& cam)
{
    po::options_description g("View and classification");
    g.add_options()
        ("tf", po::value<std::string>()->default_value("default"),
         "transfer function: a preset (see `list`) or a file of 'u r g b a' lines")
        ("range", po::value<std::string>(),
         "LO,HI data values mapped to the TF's 0..1 (default: the data's min..max)")
        ("opacity-unit", po::value<double>(),
         "world length the TF opacity refers to (default: one voxel of volume A)")
        ("projection", po::value<std::string>()->default_value(
             cam.projection == Projection::Orthographic ? "orthographic" : "perspective"),
         "orthographic (or ortho) | perspective")
        ("res", po::value<std::string>()->default_value(std::to_string(cam.width) + "x" +
                                                        std::to_string(cam.height)),
         "image size WxH")
        ("view-dir", po::value<std::string>()->default_value(vec3Text(cam.viewDir)),
         "view direction X,Y,Z, framing the volumes automatically")
        ("eye", po::value<std::string>(), "eye position X,Y,Z (instead of --view-dir)")
        ("lookat", po::value<std::string>(), "point looked at (default: the volumes' centre)")
        ("up", po::value<std::string>()->default_value(vec3Text(cam.up)), "up vector X,Y,Z")
        ("fov", number(cam.fovDegrees), "perspective: horizontal field of view, degrees")
        ("ortho-width", po::value<double>(), "orthographic: image width in world units");
    return g;
}

po::options_description thresholdOptions(const std::vector<double>& thresholds, double stopOpacity)
{
    po::options_description g("Thresholds");
    g.add_options()
        ("threshold", po::value<std::vector<std::string>>(),
         ("opacity threshold tau (repeatable or comma-separated; default " +
          join(thresholds, ",", [](double t) { return shortest(t); }) + ")").c_str())
        ("stop-opacity", number(stopOpacity),
         "end a ray once its opacity reaches this (front to back)")
        ("threads", po::value<int>()->default_value(0), "worker threads (0: all)");
    return g;
}

po::options_description integrationOptions(bool compare)
{
    const RenderSettings r;
    po::options_description g("Integration and metrics");
    g.add_options()
        ("direction", po::value<std::string>()->default_value("front-to-back"),
         "threshold accumulation: front-to-back | back-to-front")
        ("metrics", po::value<std::string>()->default_value("all"),
         "metric groups to compute and write, comma-separated: image (R G B A, always), "
         "samples, range, span, tau, all (docs/METRICS.md); e.g. --metrics image")
        ("no-skip", po::bool_switch(),
         "no empty-space skipping (the output is identical; for timing comparisons)")
        ("brick-mb", number(double(r.brickBudget) / 1048576.0),
         "memory per side for the padded voxel bricks of the ray loops, MB (0: read the tree; "
         "the output is identical)")
        ("no-simd", po::bool_switch(),
         "sample one by one, without the SIMD batches of regular trilinear sampling (the "
         "output is identical; for timing comparisons)");
    if (compare) {
        g.add_options()
            ("fail-above", po::value<double>(),
             "exit 1 when any pixel's |B-A| in R, G, B or A exceeds this")
            ("vector-metrics", po::value<std::string>(),
             "sample-vector metrics, KIND:CHANNEL[:VARIATION] items, e.g. "
             "dot:red,corr:data:resample-short (docs/METRICS.md)")
            ("vector-stop", po::value<double>(),
             "sample vectors end where the accumulated opacity reaches this "
             "(default: --stop-opacity)");
    }
    return g;
}

po::options_description outputOptions(bool images)
{
    po::options_description g("Output");
    g.add_options()("output,o", po::value<std::string>(), "output folder (created if missing)");
    if (images) {
        g.add_options()
            ("no-previews", po::bool_switch(), "do not write the PNG previews")
            ("no-exr", po::bool_switch(), "do not write compare.exr / render.exr")
            ("no-vdb", po::bool_switch(),
             "do not write metrics.vdb (nor collect the tau hit voxels its grids count)")
            ("exr-compression", po::value<std::string>()->default_value("zip"),
             "compare.exr / render.exr pixels: zip (deflated blocks of 16 scanlines) | none "
             "(stored as they are: larger, faster to write; the same floats)")
            ("timings", po::bool_switch(), "report stage times (also in summary.json)");
    }
    g.add_options()
        ("quiet,q", po::bool_switch(), "no progress or table output")
        ("config", po::value<std::string>(),
         "read options from an INI file of 'key = value' lines (e.g. DIR/run.ini); options "
         "given on the command line replace the file's")
        ("help,h", po::bool_switch(), "this command's options");
    return g;
}

po::options_description benchOptions(const BenchJob& b)
{
    po::options_description g("Bench");
    g.add_options()
        ("scene", po::value<std::string>(),
         "an analytic scene with an exact answer instead of a volume: box, ramp, linear-color, "
         "gaussian, sphere, marschner-lobb")
        ("scene-res", po::value<int>()->default_value(b.resolution),
         "scene voxels per axis (0: its default)")
        ("algos", po::value<std::string>()->default_value(join(b.specs, ";")),
         "algorithm specs separated by ';', one curve each")
        ("steps", po::value<std::string>()->default_value(
             join(b.steps, ",", [](double s) { return shortest(s); })),
         "steps in voxels, replacing the step of specs that have one")
        ("repeats", po::value<int>()->default_value(b.repeats),
         "renders per run (median, min, max); each repeat renders every run once")
        ("convergence", po::bool_switch(), "also measure convergence orders (step and voxel refinement)")
        ("resolutions", po::value<std::string>(), "convergence: scene voxels per axis, e.g. 9,17,33")
        ("reference", po::value<std::string>(),
         "files: the reference spec (default regular at 1/16 of the smallest step)")
        ("reach", po::value<std::string>()->default_value(
             join(b.reachTolerances, ",", [](double t) { return shortest(t); })),
         "RMS levels of the reach summary: per spec the coarsest step with RMS <= each level");
    return g;
}

// ------------------------------------------------------------------------------------------------
// The subcommands

struct CommandInfo
{
    const char* name;
    Command command;
    const char* synopsis;
};

const CommandInfo kCommands[] = {
    {"compare", Command::Compare,
     "compare VOLUME [VOLUME_B] -o DIR [--a SPEC] [--b SPEC] [options]\n"
     "      two algorithms on one volume, or one algorithm on two volumes"},
    {"render", Command::Render,
     "render VOLUME -o DIR [--algo SPEC] [options]\n      one side only"},
    {"bench", Command::Bench,
     "bench VOLUME|--scene NAME -o DIR [--algos 'SPEC;SPEC'] [--steps 1,0.5] [--repeats N]\n"
     "      [--convergence]   run time against error"},
};

/// The options of @a command (Compare, Render or Bench)
po::options_description commandOptions(Command command)
{
    po::options_description all;
    if (command == Command::Bench) {
        const BenchJob b;
        po::options_description algo("Algorithms");
        all.add(inputOptions()).add(viewOptions(b.camera))
            .add(thresholdOptions(b.thresholds, b.stopOpacity)).add(benchOptions(b))
            .add(outputOptions(false));
        return all;
    }
    const bool compare = command == Command::Compare;
    po::options_description sides("Algorithms (spec grammar: `vdb_compare list`)");
    if (compare) {
        sides.add_options()
            ("a", po::value<std::string>()->default_value("regular"), "algorithm spec of side A")
            ("b", po::value<std::string>(), "algorithm spec of side B (default: A's spec)");
    } else {
        sides.add_options()
            ("algo", po::value<std::string>()->default_value("regular"), "the algorithm spec")
            ("a", po::value<std::string>(), "the same as --algo");
    }
    const IntegratorSettings in;
    all.add(inputOptions()).add(sides).add(viewOptions(CameraSpec{}))
        .add(thresholdOptions(in.thresholds, in.stopOpacity)).add(integrationOptions(compare))
        .add(outputOptions(true));
    return all;
}

std::vector<std::string> optionNames(const po::options_description& desc)
{
    std::vector<std::string> names;
    for (const auto& o : desc.options()) names.push_back(o->long_name());
    return names;
}

/// The message for an option @a name (without dashes) that @a command does not take: the
/// closest option of this command, or which command takes it
std::string unknownOptionMessage(const std::string& name, Command command, const char* cmdName)
{
    std::string msg = "unknown option '--" + name + "' for " + cmdName;
    for (const CommandInfo& c : kCommands) {
        if (c.command == command) continue;
        const auto names = optionNames(commandOptions(c.command));
        if (std::find(names.begin(), names.end(), name) != names.end()) {
            return "--" + name + " is an option of `" + c.name + "`, not of `" + cmdName +
                   "` (see `vdb_compare help " + cmdName + "`)";
        }
    }
    return msg + didYouMean(name, optionNames(commandOptions(command)), "--") +
           " (see `vdb_compare help " + cmdName + "`)";
}

/// Parse @a tokens (an argv without the program and command names) with @a desc; po errors
/// become UsageErrors with the closest valid option. @a where prefixes the message.
po::parsed_options parseTokens(const std::vector<std::string>& tokens,
                               const po::options_description& desc, bool positional,
                               Command command, const char* cmdName, const std::string& where)
{
    po::positional_options_description pos;
    pos.add("volume", -1);
    try {
        po::command_line_parser parser(tokens);
        parser.options(desc).style(po::command_line_style::unix_style ^
                                   po::command_line_style::allow_guessing);
        if (positional) parser.positional(pos);
        return parser.run();
    } catch (const po::unknown_option& e) {
        std::string name = e.get_option_name();
        while (!name.empty() && name[0] == '-') name.erase(0, 1);
        throw UsageError(where + unknownOptionMessage(name, command, cmdName));
    } catch (const po::error& e) {
        throw UsageError(where + e.what() + " (see `vdb_compare help " + cmdName + "`)");
    }
}

/// po::store, whose value errors ("the argument ('lots') for option '--brick-mb' is invalid")
/// become UsageErrors prefixed by @a where
void storeOptions(const po::parsed_options& parsed, po::variables_map& vm, const char* cmdName,
                  const std::string& where)
{
    try {
        po::store(parsed, vm);
    } catch (const po::error& e) {
        throw UsageError(where + e.what() + " (see `vdb_compare help " + cmdName + "`)");
    }
}

/// Largest --config file read (a run.ini is a few hundred bytes)
constexpr std::uintmax_t kMaxConfigBytes = 1 << 20;

/// One 'key = value' line of a --config file
struct ConfigLine
{
    int line = 0;
    std::string key, value;
};

/// The lines of the INI file @a path ('#' and ';' comments, blank lines, '[section]' headers
/// and 'key = value'); @throw UsageError naming the file and the line of a malformed one
std::vector<ConfigLine> readConfigFile(const std::string& path)
{
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) {
        throw UsageError("--config '" + path + "' cannot be read: " + std::strerror(errno));
    }
    if (!S_ISREG(st.st_mode)) {
        throw UsageError("--config '" + path + "' is not a regular file");
    }
    if (std::uintmax_t(st.st_size) > kMaxConfigBytes) {
        throw UsageError("--config '" + path + "' is " + std::to_string(st.st_size) +
                         " bytes; a config file has at most " + std::to_string(kMaxConfigBytes));
    }
    std::ifstream f(path);
    if (!f) throw UsageError("--config '" + path + "' cannot be read");
    std::vector<ConfigLine> lines;
    std::string raw;
    for (int n = 1; std::getline(f, raw); ++n) {
        const std::string s = trim(raw);
        if (s.empty() || s[0] == '#' || s[0] == ';') continue;
        const size_t eq = s.find('=');
        if (s[0] == '[' || eq == std::string::npos || trim(s.substr(0, eq)).empty()) {
            std::string shown = s.size() > 80 ? s.substr(0, 80) + "..." : s;
            for (char& c : shown) c = (c < 32 || c > 126) ? '?' : c;
            throw UsageError(path + ":" + std::to_string(n) + ": '" + shown +
                             "' is not a 'key = value' line");
        }
        lines.push_back({n, trim(s.substr(0, eq)), trim(s.substr(eq + 1))});
    }
    return lines;
}

/// The options of the --config file @a path that the command line (@a cli) does not give:
/// every option the command line gives replaces the file's values, repeatable ones too
po::parsed_options configOptions(const std::string& path, const po::variables_map& cli,
                                 const po::options_description& desc, Command command,
                                 const char* cmdName, std::optional<int>& outputLine)
{
    po::parsed_options merged(&desc);
    for (const ConfigLine& l : readConfigFile(path)) {
        const std::string where = path + ":" + std::to_string(l.line) + ": ";
        if (l.key == "config") throw UsageError(where + "a config file cannot name another (config)");
        const auto* opt = desc.find_nothrow(l.key, false);
        if (!opt) throw UsageError(where + unknownOptionMessage(l.key, command, cmdName));
        const bool commandLineGives = cli.count(l.key) && !cli[l.key].defaulted();
        if (commandLineGives) continue;
        std::vector<std::string> tokens{"--" + l.key};
        const bool isSwitch = opt->semantic()->max_tokens() == 0;
        if (isSwitch) {
            if (l.value != "true" && l.value != "1") {
                if (l.value == "false" || l.value == "0") continue;
                throw UsageError(where + "'" + l.key + "' is a switch: true or false, got '" +
                                 l.value + "'");
            }
        } else {
            tokens.push_back(l.value);
        }
        po::parsed_options one = parseTokens(tokens, desc, false, command, cmdName, where);
        po::variables_map check; // the value's own error names the file and the line
        storeOptions(one, check, cmdName, where);
        for (auto& o : one.options) merged.options.push_back(std::move(o));
        if (l.key == "output") outputLine = l.line;
    }
    return merged;
}

// ------------------------------------------------------------------------------------------------
// From the variables to the jobs (every group applied by one function, for every subcommand)

std::optional<RawLayout> applyRawLayout(const po::variables_map& vm)
{
    if (!vm.count("raw-dims") && !vm.count("raw-type")) return std::nullopt;
    if (!vm.count("raw-dims") || !vm.count("raw-type")) {
        throw UsageError("raw input needs both --raw-dims X,Y,Z and --raw-type T");
    }
    RawLayout raw;
    const auto d = parseNumbers(text(vm, "raw-dims"), "raw-dims", 3);
    for (int i = 0; i < 3; ++i) {
        if (d[i] < 1 || d[i] != std::floor(d[i]) || d[i] > 9.2e18) {
            throw UsageError("--raw-dims '" + text(vm, "raw-dims") + "' needs three positive integers");
        }
        raw.dims[size_t(i)] = int64_t(d[i]);
    }
    raw.type = parseScalarType(text(vm, "raw-type"));
    raw.endian = choose<Endian>(text(vm, "raw-endian"), "raw-endian",
                                {{"little", Endian::Little}, {"big", Endian::Big}});
    const auto sp = parseNumbers(text(vm, "raw-spacing"), "raw-spacing", 3);
    for (int i = 0; i < 3; ++i) {
        if (!(sp[size_t(i)] > 0.0)) throw UsageError("--raw-spacing values must be positive");
        raw.spacing[size_t(i)] = sp[size_t(i)];
    }
    raw.offset = vm["raw-offset"].as<uint64_t>();
    return raw;
}

void applyInput(const po::variables_map& vm, LoadOptions& load)
{
    if (vm.count("grid")) load.gridName = text(vm, "grid");
    load.levelSet = choose<LevelSetPolicy>(text(vm, "levelset"), "levelset",
                                           {{"refuse", LevelSetPolicy::Refuse},
                                            {"fog", LevelSetPolicy::Fog}});
    load.nan = choose<NanPolicy>(text(vm, "nan"), "nan",
                                 {{"error", NanPolicy::Error}, {"zero", NanPolicy::Zero}});
    load.raw = applyRawLayout(vm);
}

void applyCamera(const po::variables_map& vm, CameraSpec& cam)
{
    cam.projection = choose<Projection>(text(vm, "projection"), "projection",
                                        {{"orthographic", Projection::Orthographic},
                                         {"ortho", Projection::Orthographic},
                                         {"perspective", Projection::Perspective}});
    const std::string& res = text(vm, "res");
    const auto wh = parseNumbers(res, "res", 2, 'x');
    if (wh[0] < 1 || wh[1] < 1 || wh[0] != std::floor(wh[0]) || wh[1] != std::floor(wh[1])) {
        throw UsageError("--res '" + res + "' needs two positive integers WxH");
    }
    cam.width = int(std::min(wh[0], 1e9));
    cam.height = int(std::min(wh[1], 1e9));
    cam.viewDir = parseVec3(text(vm, "view-dir"), "view-dir");
    if (vm.count("eye")) cam.eye = parseVec3(text(vm, "eye"), "eye");
    if (vm.count("lookat")) {
        if (!cam.eye) throw UsageError("--lookat needs --eye");
        cam.lookat = parseVec3(text(vm, "lookat"), "lookat");
    }
    cam.up = parseVec3(text(vm, "up"), "up");
    cam.fovDegrees = vm["fov"].as<double>();
    if (vm.count("ortho-width")) cam.orthoWidth = vm["ortho-width"].as<double>();
}

std::optional<std::pair<double, double>> applyRange(const po::variables_map& vm)
{
    if (!vm.count("range")) return std::nullopt;
    const auto r = parseNumbers(text(vm, "range"), "range", 2);
    return std::make_pair(r[0], r[1]);
}

std::vector<double> applyThresholds(const po::variables_map& vm, std::vector<double> defaults)
{
    if (!vm.count("threshold")) return defaults;
    return parseNumberList(vm["threshold"].as<std::vector<std::string>>(), "threshold");
}

std::vector<std::string> volumesOf(const po::variables_map& vm)
{
    return vm.count("volume") ? vm["volume"].as<std::vector<std::string>>()
                              : std::vector<std::string>{};
}

void applyBench(const po::variables_map& vm, BenchJob& b)
{
    const auto vols = volumesOf(vm);
    if (vm.count("scene") == (vols.size() == 1 ? 1u : 0u) || vols.size() > 1) {
        throw UsageError("bench takes one volume or --scene NAME");
    }
    if (vm.count("scene")) b.scene = text(vm, "scene");
    else b.volumePath = vols[0];
    b.resolution = vm["scene-res"].as<int>();
    applyInput(vm, b.load);
    if (given(vm, "tf")) b.tf = TransferFunction::fromPresetOrFile(text(vm, "tf"));
    b.range = applyRange(vm);
    if (vm.count("opacity-unit")) b.opacityUnit = vm["opacity-unit"].as<double>();
    applyCamera(vm, b.camera);
    b.specs.clear();
    std::istringstream algos(text(vm, "algos"));
    for (std::string a; std::getline(algos, a, ';');) {
        if (!trim(a).empty()) b.specs.push_back(trim(a));
    }
    b.steps = parseNumberList({text(vm, "steps")}, "steps");
    b.repeats = vm["repeats"].as<int>();
    b.threads = vm["threads"].as<int>();
    b.thresholds = applyThresholds(vm, b.thresholds);
    b.stopOpacity = vm["stop-opacity"].as<double>();
    b.convergence = vm["convergence"].as<bool>();
    if (vm.count("resolutions")) {
        for (double r : parseNumberList({text(vm, "resolutions")}, "resolutions")) {
            if (r != std::floor(r) || r < 1 || r > 1e6) {
                throw UsageError("--resolutions '" + text(vm, "resolutions") +
                                 "' needs positive integers");
            }
            b.resolutions.push_back(int(r));
        }
    }
    if (vm.count("reference")) b.referenceSpec = text(vm, "reference");
    b.reachTolerances = parseNumberList({text(vm, "reach")}, "reach");
    if (!vm.count("output")) throw UsageError("bench needs an output folder: -o DIR");
    b.outDir = text(vm, "output");
}

/// The job of compare or render
void applyJob(const po::variables_map& vm, Command command, const char* cmdName, Job& job)
{
    job.mode = command == Command::Compare ? JobMode::Compare : JobMode::Render;
    const bool compare = job.mode == JobMode::Compare;

    const auto vols = volumesOf(vm);
    const size_t maxVols = compare ? 2 : 1;
    if (vols.empty() || vols.size() > maxVols) {
        throw UsageError(std::string(cmdName) + " takes " +
                         (maxVols == 2 ? "one or two volumes" : "one volume") + ", " +
                         std::to_string(vols.size()) + " given");
    }
    job.pathA = vols[0];
    if (vols.size() > 1) job.pathB = vols[1];

    if (compare) {
        job.specA = parseAlgorithmSpec(text(vm, "a"));
        job.specB = vm.count("b") ? parseAlgorithmSpec(text(vm, "b")) : job.specA;
        if (job.pathB.empty() && !vm.count("b")) {
            throw UsageError("compare needs two volumes, or one volume and --b SPEC");
        }
    } else {
        if (vm.count("a") && given(vm, "algo")) throw UsageError("give --algo or --a, not both");
        job.specA = parseAlgorithmSpec(vm.count("a") ? text(vm, "a") : text(vm, "algo"));
        job.specB = job.specA;
    }

    applyInput(vm, job.load);
    job.tf = TransferFunction::fromPresetOrFile(text(vm, "tf"));
    job.range = applyRange(vm);
    if (vm.count("opacity-unit")) job.opacityUnit = vm["opacity-unit"].as<double>();
    applyCamera(vm, job.camera);

    IntegratorSettings& in = job.render.integrator;
    in.thresholds = applyThresholds(vm, in.thresholds);
    in.direction = choose<Direction>(text(vm, "direction"), "direction",
                                     {{"front-to-back", Direction::FrontToBack},
                                      {"back-to-front", Direction::BackToFront}});
    in.stopOpacity = vm["stop-opacity"].as<double>();
    in.simd = !vm["no-simd"].as<bool>();
    job.render.metrics = parseMetricSelection(text(vm, "metrics"));
    job.render.threads = vm["threads"].as<int>();
    job.render.skipEmpty = !vm["no-skip"].as<bool>();
    {
        const double mb = vm["brick-mb"].as<double>();
        if (!(mb >= 0.0 && mb <= 1e9)) {
            throw UsageError("--brick-mb must be a size in MB between 0 and 1e9, got " + shortest(mb));
        }
        job.render.brickBudget = size_t(mb * 1048576.0);
    }
    if (compare) {
        if (vm.count("fail-above")) job.failAbove = vm["fail-above"].as<double>();
        if (vm.count("vector-metrics")) {
            job.vectorMetrics = parseVectorMetrics(text(vm, "vector-metrics"));
        }
        if (vm.count("vector-stop")) job.vectorStop = vm["vector-stop"].as<double>();
    }

    if (!vm.count("output")) throw UsageError(std::string(cmdName) + " needs an output folder: -o DIR");
    job.outDir = text(vm, "output");
    job.writePreviews = !vm["no-previews"].as<bool>();
    job.writeExrFile = !vm["no-exr"].as<bool>();
    job.writeVdbFile = !vm["no-vdb"].as<bool>();
    job.exrCompression = choose<ExrCompression>(text(vm, "exr-compression"), "exr-compression",
                                                {{"zip", ExrCompression::Zip},
                                                 {"none", ExrCompression::None}});
    job.timings = vm["timings"].as<bool>();
}

/// The effective settings of a compare or render run, as a config file that repeats it; the
/// same key/value pairs go to Job::settingsEcho (summary.json "options")
std::string runIni(const po::variables_map& vm, const char* cmdName, Job& job)
{
    std::ostringstream ini;
    ini << "# vdb_compare " << VDBC_VERSION << ": effective settings of a `" << cmdName
        << "` run.\n# Repeat it with: vdb_compare " << cmdName << " --config run.ini -o NEW_DIR\n";
    const auto vols = volumesOf(vm);
    for (const std::string& v : vols) ini << "volume = " << fs::absolute(v).string() << "\n";
    auto put = [&](const std::string& key, const std::string& value) {
        ini << key << " = " << value << "\n";
        job.settingsEcho.emplace_back(key, value);
    };
    for (const std::string& v : vols) job.settingsEcho.emplace_back("volume", v);
    put("a", job.specA.canonical());
    if (job.mode == JobMode::Compare) put("b", job.specB.canonical());
    for (const auto& key : {"grid", "levelset", "nan", "raw-dims", "raw-type", "raw-endian",
                            "raw-spacing", "range", "projection", "res", "view-dir", "eye",
                            "lookat", "up", "direction"}) {
        if (vm.count(key) && !text(vm, key).empty()) put(key, text(vm, key));
    }
    if (vm.count("raw-dims")) put("raw-offset", std::to_string(vm["raw-offset"].as<uint64_t>()));
    {
        const std::string& tfArg = text(vm, "tf");
        const auto presets = TransferFunction::presetNames();
        const bool preset = std::find(presets.begin(), presets.end(), tfArg) != presets.end();
        put("tf", preset ? tfArg : fs::absolute(tfArg).string());
    }
    const CameraSpec& cam = job.camera;
    const IntegratorSettings& in = job.render.integrator;
    if (job.opacityUnit) put("opacity-unit", shortest(*job.opacityUnit));
    put("fov", shortest(cam.fovDegrees));
    if (cam.orthoWidth) put("ortho-width", shortest(*cam.orthoWidth));
    for (double t : in.thresholds) put("threshold", shortest(t));
    put("stop-opacity", shortest(in.stopOpacity));
    put("metrics", join(job.render.metrics.groups(), ","));
    if (vm.count("fail-above")) put("fail-above", shortest(job.failAbove));
    if (!job.vectorMetrics.empty()) {
        put("vector-metrics",
            join(job.vectorMetrics, ",", [](const VectorMetricSpec& m) { return m.canonical(); }));
    }
    if (job.vectorStop) put("vector-stop", shortest(*job.vectorStop));
    put("threads", std::to_string(job.render.threads));
    put("output", job.outDir);
    if (!job.writePreviews) put("no-previews", "true");
    if (!job.writeExrFile) put("no-exr", "true");
    if (!job.writeVdbFile) put("no-vdb", "true");
    if (job.exrCompression != ExrCompression::Zip) put("exr-compression", "none");
    if (!job.render.skipEmpty) put("no-skip", "true");
    if (!job.render.integrator.simd) put("no-simd", "true");
    if (given(vm, "brick-mb")) put("brick-mb", shortest(vm["brick-mb"].as<double>()));
    if (job.timings) put("timings", "true");
    return ini.str();
}

const CommandInfo* findCommand(const std::string& name)
{
    for (const CommandInfo& c : kCommands) {
        if (name == c.name) return &c;
    }
    return nullptr;
}

std::vector<std::string> commandNames()
{
    std::vector<std::string> names;
    for (const CommandInfo& c : kCommands) names.push_back(c.name);
    for (const char* n : {"list", "help", "version"}) names.push_back(n);
    return names;
}

} // namespace

std::string usageText(const std::string& topic)
{
    const CommandInfo* one = findCommand(topic);
    if (!topic.empty() && topic != "list" && topic != "all" && !one) {
        throw UsageError("help: unknown command '" + topic + "'" + didYouMean(topic, commandNames()) +
                         "; valid commands: " + join(commandNames(), ", "));
    }
    std::ostringstream s;
    s << "vdb_compare " << VDBC_VERSION
      << " - explain why two direct volume renderings differ (Kim & Pang 1997)\n\nusage:\n";
    for (const CommandInfo& c : kCommands) {
        if (!one || one == &c) s << "  vdb_compare " << c.synopsis << "\n";
    }
    if (!one) {
        s << "  vdb_compare list        algorithms, their keys and defaults, TF presets\n"
             "  vdb_compare help [COMMAND|all]   this text, or the options of one or every command\n"
             "  vdb_compare --version\n";
    }
    s << "\nexit codes: 0 success, 1 differences over --fail-above, 2 usage or input error,\n"
         "            3 output error, 4 internal error\n";
    if (one) {
        s << "\n" << commandOptions(one->command);
    } else if (topic == "all") {
        for (const CommandInfo& c : kCommands) {
            s << "\n" << c.name << " options:\n" << commandOptions(c.command);
        }
    } else {
        s << "\n`vdb_compare help COMMAND` (or `vdb_compare COMMAND -h`) lists a command's "
             "options, `vdb_compare help all` every command's.\n";
    }
    return s.str();
}

std::string listText()
{
    std::ostringstream s;
    s << "algorithms (spec grammar: name[:key=value,...]; ':' or ',' separate keys)\n";
    for (const AlgorithmInfo& a : listAlgorithms()) {
        s << "\n  " << a.name << "\n      " << a.description << "\n";
        for (const AlgorithmKey& k : a.keys) {
            s << "      " << std::left << std::setw(8) << k.key << " default " << std::setw(10)
              << k.defaultValue << " " << k.help << "\n";
        }
    }
    s << "\ntransfer function presets (--tf): " << join(TransferFunction::presetNames(), " ") << "\n";
    return s.str();
}

ParsedCommand parseCommandLine(int argc, const char* const* argv)
{
    ParsedCommand pc;
    if (argc < 2) {
        pc.command = Command::Help;
        pc.helpIsError = true;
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
        usageText(pc.helpTopic); // an unknown topic is a usage error
        return pc;
    }
    if (cmd == "list") {
        pc.command = Command::List;
        return pc;
    }
    const CommandInfo* info = findCommand(cmd);
    if (!info) {
        throw UsageError("unknown command '" + cmd + "'" + didYouMean(cmd, commandNames()) +
                         "; valid commands: " + join(commandNames(), ", "));
    }
    pc.command = info->command;

    // The command line, then the config file: an option the command line gives replaces the
    // file's values
    const po::options_description desc = commandOptions(info->command);
    const std::vector<std::string> tokens(argv + 2, argv + argc);
    po::variables_map vm;
    storeOptions(parseTokens(tokens, desc, true, info->command, info->name, ""), vm, info->name, "");
    if (vm["help"].as<bool>()) {
        pc.command = Command::Help;
        pc.helpTopic = info->name;
        return pc;
    }
    std::optional<int> outputLine;
    if (vm.count("config")) {
        const std::string cfg = text(vm, "config");
        storeOptions(configOptions(cfg, vm, desc, info->command, info->name, outputLine), vm,
                     info->name, cfg + ": ");
        // Re-running a run.ini without -o would write over the run it describes
        if (outputLine) {
            const fs::path dir = text(vm, "output");
            std::error_code ec;
            if (fs::exists(dir / "summary.json", ec) || fs::exists(dir / "run.ini", ec)) {
                throw UsageError(cfg + ":" + std::to_string(*outputLine) + ": output '" +
                                 dir.string() + "' holds the results of an earlier run, which "
                                 "this run would replace: give -o DIR (the same folder to "
                                 "replace them)");
            }
        }
    }
    try {
        po::notify(vm);
    } catch (const po::error& e) {
        throw UsageError(std::string(e.what()) + " (see `vdb_compare help " + info->name + "`)");
    }

    pc.quiet = vm["quiet"].as<bool>();
    if (pc.command == Command::Bench) {
        applyBench(vm, pc.bench);
        return pc;
    }
    applyJob(vm, info->command, info->name, pc.job);
    pc.runIni = runIni(vm, info->name, pc.job);
    pc.job.extraFiles.emplace_back("run.ini", pc.runIni);
    return pc;
}

} // namespace cli
} // namespace vdbc
