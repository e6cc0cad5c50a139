#include "vdbc/cli/Options.h"
#include "vdbc/cli/GateOptions.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/InputChecks.h"
#include "vdbc/core/MemoryBudget.h"
#include "vdbc/core/Text.h"
#include "vdbc/cli/OutputOptions.h"
#include "vdbc/cli/SequenceOptions.h"
#include "vdbc/integrate/ThresholdSpec.h"

#include <boost/program_options.hpp>

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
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

/// @a twoSides: also B's own grid and raw layout (compare, diff)
po::options_description inputOptions(bool twoSides = false)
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
        ("raw-offset", po::value<std::string>()->default_value(std::to_string(raw.offset)),
         "raw files: header bytes to skip");
    if (twoSides) {
        g.add_options()
            ("grid-b", po::value<std::string>(), "grid name in B's .vdb (default: --grid)")
            ("raw-dims-b", po::value<std::string>(), "raw B: X,Y,Z (default: A's raw options)")
            ("raw-type-b", po::value<std::string>(), "raw B: u8|i8|u16|i16|u32|i32|f32|f64")
            ("raw-endian-b", po::value<std::string>(), "raw B: little|big")
            ("raw-spacing-b", po::value<std::string>(), "raw B: SX,SY,SZ")
            ("raw-offset-b", po::value<std::string>(), "raw B: header bytes to skip");
    }
    return g;
}

po::options_description diffOptions()
{
    const GridDiffOptions d;
    const DiffGateOptions gate;
    po::options_description g("Diff and gates (on |d| = |B - A| per voxel)");
    g.add_options()
        ("abs-tol", number(d.absTol), "a value differs when |d| > abs-tol + rel-tol * max(|a|, |b|)")
        ("rel-tol", number(d.relTol), "relative tolerance (see --abs-tol)")
        ("bins", po::value<int>()->default_value(d.histogramBins), "histogram bins of |d|")
        ("fail", number(gate.fail), "a voxel fails when |d| > this")
        ("warn", number(gate.warn), "a voxel warns when |d| > this")
        ("failpercent", number(gate.failPercent), "a grid fails when more than this % of its voxels fail")
        ("warnpercent", number(gate.warnPercent), "a grid warns when more than this % of its voxels warn")
        ("hardfail", number(gate.hardFail), "a grid fails when any |d| > this")
        ("no-vdb", po::bool_switch(), "do not write diff.vdb")
        ("no-plots", po::bool_switch(), "do not write the histogram PNGs");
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
         ("threshold tau (repeatable or comma-separated; default " +
          join(thresholds, ",", [](double t) { return shortest(t); }) +
          "): compare, render, probe: [QUANTITY:]VALUE, QUANTITY what the accumulated ray is "
          "compared with: opacity (the default), lum (luminance), red, green, blue, e.g. "
          "lum:0.3 (docs/METRICS.md); bench: opacities").c_str())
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
            ("no-report", po::bool_switch(), "do not write report.html")
            ("no-vdb", po::bool_switch(),
             "do not write metrics.vdb (nor collect the tau hit voxels its grids count)")
            ("exr-compression", po::value<std::string>()->default_value("zip"),
             "compare.exr / render.exr pixels: zip (deflated blocks of 16 scanlines) | none "
             "(stored as they are: larger, faster to write; the same floats)")
            ("timings", po::bool_switch(), "report stage times (also in summary.json)")
            ("json", po::bool_switch(),
             "print the summary (summary.json) on stdout and nothing else (messages stay on "
             "stderr)");
        addOutputOptions(g); // --exr-float, --vdb-images, --colormap, ... (OutputOptions.h)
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
    {"diff", Command::Diff,
     "diff A B -o DIR [--grid NAME] [--grid-b NAME] [--abs-tol X] [--rel-tol X] [--fail X]\n"
     "      [--warn X] [--failpercent P] [--warnpercent P] [--hardfail X]\n"
     "      which voxels changed and by how much: diff.vdb masks, summary.json, gates"},
    {"probe", Command::Probe,
     "probe VOLUME [VOLUME_B] --pixel X,Y -o DIR [--a SPEC] [--b SPEC] [options of compare]\n"
     "      every sample both sides take along one pixel's ray: probe.csv, probe.json, probe.png"},
    {"bench", Command::Bench,
     "bench VOLUME|--scene NAME -o DIR [--algos 'SPEC;SPEC'] [--steps 1,0.5] [--repeats N]\n"
     "      [--convergence]   run time against error"},
};

/// The options of @a command (Compare, Render or Bench)
/// Resource limits (issue 35): memory of a request and, for renders, samples per ray
po::options_description limitOptions(bool render)
{
    po::options_description g("Limits");
    g.add_options()
        ("max-memory", po::value<std::string>(),
         "refuse a request whose estimated memory (voxels, image planes, decompressed bytes) "
         "exceeds this: bytes with K, M, G or T (8G) or a share of physical memory (50%); "
         "default 50%");
    if (render) {
        g.add_options()
            ("max-samples-per-ray", po::value<uint64_t>()->default_value(RenderSettings().maxSamplesPerRay),
             "refuse a spec that can take more samples (splat: voxel visits) per ray; 0: no limit");
    }
    return g;
}

/// --max-memory in bytes, 0 when not given (the library's default)
uint64_t applyMaxMemory(const po::variables_map& vm)
{
    return vm.count("max-memory") ? parseMemorySize(text(vm, "max-memory")) : 0;
}

po::options_description commandOptions(Command command)
{
    po::options_description all;
    if (command == Command::Bench) {
        const BenchJob b;
        po::options_description algo("Algorithms");
        all.add(inputOptions()).add(viewOptions(b.camera))
            .add(thresholdOptions(b.thresholds, b.stopOpacity)).add(benchOptions(b))
            .add(outputOptions(false)).add(limitOptions(false));
        return all;
    }
    if (command == Command::Diff) {
        all.add(inputOptions(true)).add(diffOptions()).add(outputOptions(false)).add(sequenceOptions(false));
        return all;
    }
    const bool compare = command == Command::Compare || command == Command::Probe;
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
    all.add(inputOptions(compare)).add(sides).add(viewOptions(CameraSpec{}))
        .add(thresholdOptions(in.thresholds, in.stopOpacity)).add(integrationOptions(compare));
    if (command == Command::Compare) all.add(gateOptions());
    all.add(outputOptions(true)).add(limitOptions(true));
    if (command != Command::Probe) all.add(sequenceOptions()); // SequenceOptions.h
    if (command == Command::Probe) {
        po::options_description probe("Probe");
        probe.add_options()("pixel", po::value<std::string>(),
                            "the pixel X,Y whose ray is probed (x from the left, y from the top)");
        all.add(probe);
    }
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

/// Boost.Program_options formats its error messages by replacing %NAME% placeholders
/// (%value%, %option%, ...) with the option's name and value until none is left, so a value
/// that itself holds one never finishes formatting. @throw UsageError naming @a token (after
/// @a where) when it holds a %NAME% (letters and underscores between two '%'); frame patterns
/// (%04d) and percentages (@1%) do not.
void refuseMessagePlaceholders(const std::string& token, const std::string& where)
{
    for (size_t a = token.find('%'); a != std::string::npos; a = token.find('%', a + 1)) {
        size_t b = a + 1;
        while (b < token.size() && (std::isalpha(static_cast<unsigned char>(token[b])) || token[b] == '_')) ++b;
        if (b > a + 1 && b < token.size() && token[b] == '%') {
            throw UsageError(where + "'" + escapeForMessage(token) + "' holds '" + escapeForMessage(token.substr(a, b - a + 1), 40) +
                             "': an option or a value may not hold %NAME% (a '%', letters, a '%')");
        }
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
            refuseMessagePlaceholders(l.value, where);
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

/// The raw layout of the options named NAME@a suffix ("" for A, "-b" for B), or none when
/// neither raw-dims nor raw-type is given; B's options not given take A's values
std::optional<RawLayout> applyRawLayout(const po::variables_map& vm, const std::string& suffix = "")
{
    const auto key = [&](const char* base) {
        const std::string k = base + suffix;
        return vm.count(k) ? k : std::string(base);
    };
    const std::string dims = key("raw-dims"), type = key("raw-type");
    if (!vm.count(dims) && !vm.count(type)) return std::nullopt;
    if (!vm.count(dims) || !vm.count(type)) {
        throw UsageError("raw input needs both --raw-dims" + suffix + " X,Y,Z and --raw-type" +
                         suffix + " T");
    }
    RawLayout raw;
    const auto d = parseNumbers(text(vm, dims.c_str()), dims, 3);
    for (int i = 0; i < 3; ++i) {
        if (d[i] < 1 || d[i] != std::floor(d[i]) || d[i] > 9.2e18) {
            throw UsageError("--" + dims + " '" + text(vm, dims.c_str()) + "' needs three positive integers");
        }
        raw.dims[size_t(i)] = int64_t(d[i]);
    }
    raw.type = parseScalarType(text(vm, type.c_str()));
    const std::string endian = key("raw-endian"), spacing = key("raw-spacing");
    raw.endian = choose<Endian>(text(vm, endian.c_str()), endian,
                                {{"little", Endian::Little}, {"big", Endian::Big}});
    const auto sp = parseNumbers(text(vm, spacing.c_str()), spacing, 3);
    for (int i = 0; i < 3; ++i) {
        if (!(sp[size_t(i)] > 0.0)) throw UsageError("--" + spacing + " values must be positive");
        raw.spacing[size_t(i)] = sp[size_t(i)];
    }
    {
        // (as text: a uint64 option would take "-1" as 18446744073709551615)
        const std::string offset = key("raw-offset");
        const std::string o = trim(text(vm, offset.c_str()));
        errno = 0;
        char* end = nullptr;
        const long long v = std::strtoll(o.c_str(), &end, 10);
        if (o.empty() || *end != '\0' || errno != 0 || v < 0) {
            throw UsageError("--" + offset + " '" + o + "' is not a byte count (an integer >= 0)");
        }
        raw.offset = uint64_t(v);
    }
    return raw;
}

/// Whether any of B's own input options is given
bool givesSideB(const po::variables_map& vm)
{
    for (const char* k : {"grid-b", "raw-dims-b", "raw-type-b", "raw-endian-b", "raw-spacing-b", "raw-offset-b"}) {
        if (vm.count(k)) return true;
    }
    return false;
}

void applyInput(const po::variables_map& vm, LoadOptions& load, const std::string& suffix = "")
{
    if (vm.count("grid")) load.gridName = text(vm, "grid");
    if (!suffix.empty() && vm.count("grid" + suffix)) load.gridName = text(vm, ("grid" + suffix).c_str());
    load.levelSet = choose<LevelSetPolicy>(text(vm, "levelset"), "levelset",
                                           {{"refuse", LevelSetPolicy::Refuse},
                                            {"fog", LevelSetPolicy::Fog}});
    load.nan = choose<NanPolicy>(text(vm, "nan"), "nan",
                                 {{"error", NanPolicy::Error}, {"zero", NanPolicy::Zero}});
    load.raw = applyRawLayout(vm, suffix);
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
    b.maxMemory = b.load.maxMemory = applyMaxMemory(vm);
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

void applyDiff(const po::variables_map& vm, DiffJob& d)
{
    const auto vols = volumesOf(vm);
    if (vols.size() != 2) {
        throw UsageError("diff takes two files, " + std::to_string(vols.size()) + " given");
    }
    d.pathA = vols[0];
    d.pathB = vols[1];
    applyInput(vm, d.loadA);
    applyInput(vm, d.loadB, "-b");
    if (vm.count("grid")) d.gridA = text(vm, "grid");
    if (vm.count("grid-b")) d.gridB = text(vm, "grid-b");
    d.diff.absTol = vm["abs-tol"].as<double>();
    d.diff.relTol = vm["rel-tol"].as<double>();
    d.diff.histogramBins = vm["bins"].as<int>();
    d.gate.fail = vm["fail"].as<double>();
    d.gate.warn = vm["warn"].as<double>();
    d.gate.failPercent = vm["failpercent"].as<double>();
    d.gate.warnPercent = vm["warnpercent"].as<double>();
    d.gate.hardFail = vm["hardfail"].as<double>();
    d.writeVdbFile = !vm["no-vdb"].as<bool>();
    d.writePlots = !vm["no-plots"].as<bool>();
    if (!vm.count("output")) throw UsageError("diff needs an output folder: -o DIR");
    d.outDir = text(vm, "output");
    for (const auto& o : vm) {
        // (what is printed, not what is compared, stays out: -q, --progress)
        if (o.first == "volume" || o.first == "quiet" || o.first == "progress" || o.second.defaulted()) continue;
        const boost::any& v = o.second.value();
        if (const auto* str = boost::any_cast<std::string>(&v)) d.settingsEcho.emplace_back(o.first, *str);
        else if (const auto* x = boost::any_cast<double>(&v)) d.settingsEcho.emplace_back(o.first, shortest(*x));
        else if (const auto* n = boost::any_cast<int>(&v)) d.settingsEcho.emplace_back(o.first, std::to_string(*n));
        else if (const auto* b = boost::any_cast<bool>(&v)) d.settingsEcho.emplace_back(o.first, *b ? "true" : "false");
    }
}

/// The job of compare or render
void applyJob(const po::variables_map& vm, Command command, const char* cmdName, Job& job)
{
    const auto vols = volumesOf(vm);
    // probe compares two sides when given two volumes or --b, else probes side A alone
    const bool probe = command == Command::Probe;
    job.mode = command == Command::Compare || (probe && (vols.size() > 1 || vm.count("b")))
                   ? JobMode::Compare
                   : JobMode::Render;
    const bool compare = job.mode == JobMode::Compare;
    const size_t maxVols = compare || probe ? 2 : 1;
    if (vols.empty() || vols.size() > maxVols) {
        throw UsageError(std::string(cmdName) + " takes " +
                         (maxVols == 2 ? "one or two volumes" : "one volume") + ", " +
                         std::to_string(vols.size()) + " given");
    }
    job.pathA = vols[0];
    if (vols.size() > 1) job.pathB = vols[1];

    if (probe && !compare) {
        job.specA = job.specB = parseAlgorithmSpec(text(vm, "a"));
    } else if (compare) {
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
    if (compare && givesSideB(vm)) {
        job.loadB = job.load;
        applyInput(vm, *job.loadB, "-b");
    }
    job.render.maxMemory = job.load.maxMemory = applyMaxMemory(vm);
    job.render.maxSamplesPerRay = vm["max-samples-per-ray"].as<uint64_t>();
    job.tf = TransferFunction::fromPresetOrFile(text(vm, "tf"));
    {
        const auto presets = TransferFunction::presetNames();
        if (std::find(presets.begin(), presets.end(), text(vm, "tf")) == presets.end()) {
            job.inputFiles.emplace_back("--tf", text(vm, "tf"));
        }
    }
    job.range = applyRange(vm);
    if (vm.count("opacity-unit")) job.opacityUnit = vm["opacity-unit"].as<double>();
    applyCamera(vm, job.camera);

    IntegratorSettings& in = job.render.integrator;
    if (vm.count("threshold")) {
        // Each item [QUANTITY:]VALUE (ThresholdSpec.h); the quantities only when one is not
        // an opacity, so that a run of opacities keeps the library's plain settings
        in.thresholds.clear();
        in.thresholdQuantities.clear();
        for (const std::string& v : vm["threshold"].as<std::vector<std::string>>()) {
            std::istringstream items(v);
            for (std::string one; std::getline(items, one, ',');) {
                const ThresholdSpec t = parseThresholdSpec(one);
                in.thresholds.push_back(t.value);
                in.thresholdQuantities.push_back(t.quantity);
            }
        }
        if (!hasColourThresholds(in)) in.thresholdQuantities.clear();
    }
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
    if (command == Command::Compare || probe) {
        if (vm.count("vector-metrics")) {
            job.vectorMetrics = parseVectorMetrics(text(vm, "vector-metrics"));
        }
        if (vm.count("vector-stop")) job.vectorStop = vm["vector-stop"].as<double>();
    }

    if (!vm.count("output")) throw UsageError(std::string(cmdName) + " needs an output folder: -o DIR");
    job.outDir = text(vm, "output");
    job.writePreviews = !vm["no-previews"].as<bool>();
    job.writeExrFile = !vm["no-exr"].as<bool>();
    job.writeReport = !vm["no-report"].as<bool>();
    job.writeVdbFile = !vm["no-vdb"].as<bool>();
    job.exrCompression = choose<ExrCompression>(text(vm, "exr-compression"), "exr-compression",
                                                {{"zip", ExrCompression::Zip},
                                                 {"none", ExrCompression::None}});
    job.timings = vm["timings"].as<bool>();
    applyOutputOptions(vm, job.outputs);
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
                            "raw-spacing", "grid-b", "raw-dims-b", "raw-type-b", "raw-endian-b",
                            "raw-spacing-b", "range", "projection", "res", "view-dir", "eye",
                            "lookat", "up", "direction", "pixel"}) {
        if (vm.count(key) && !text(vm, key).empty()) put(key, text(vm, key));
    }
    if (vm.count("raw-dims") && job.load.raw) put("raw-offset", std::to_string(job.load.raw->offset));
    if (vm.count("raw-offset-b") && job.loadB && job.loadB->raw) put("raw-offset-b", std::to_string(job.loadB->raw->offset));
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
    for (size_t i = 0; i < in.thresholds.size(); ++i) {
        const ThresholdQuantity q = i < in.thresholdQuantities.size() ? in.thresholdQuantities[i]
                                                                      : ThresholdQuantity::Opacity;
        put("threshold", q == ThresholdQuantity::Opacity
                             ? shortest(in.thresholds[i])
                             : std::string(thresholdQuantityName(q)) + ":" + shortest(in.thresholds[i]));
    }
    put("stop-opacity", shortest(in.stopOpacity));
    put("metrics", join(job.render.metrics.groups(), ","));
    if (job.mode == JobMode::Compare) job.gates = gatesFromOptions(vm, put);
    if (!job.vectorMetrics.empty()) {
        put("vector-metrics",
            join(job.vectorMetrics, ",", [](const VectorMetricSpec& m) { return m.canonical(); }));
    }
    if (job.vectorStop) put("vector-stop", shortest(*job.vectorStop));
    put("threads", std::to_string(job.render.threads));
    put("output", job.outDir);
    if (!job.writePreviews) put("no-previews", "true");
    if (!job.writeExrFile) put("no-exr", "true");
    if (!job.writeReport) put("no-report", "true");
    if (!job.writeVdbFile) put("no-vdb", "true");
    if (job.exrCompression != ExrCompression::Zip) put("exr-compression", "none");
    if (!job.render.skipEmpty) put("no-skip", "true");
    if (!job.render.integrator.simd) put("no-simd", "true");
    if (given(vm, "brick-mb")) put("brick-mb", shortest(vm["brick-mb"].as<double>()));
    if (job.timings) put("timings", "true");
    echoOutputOptions(job.outputs, put);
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
    for (const char* n : {"list", "help", "version", "merge"}) names.push_back(n);
    return names;
}

} // namespace

std::string usageText(const std::string& topic)
{
    const CommandInfo* one = findCommand(topic);
    if (!topic.empty() && topic != "list" && topic != "all" && topic != "merge" && !one) {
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
        s << "  vdb_compare merge DIR... -o OUT   the --tile folders of one run into its outputs, or\n"
             "      sequence folders (frames written by many jobs) into one sequence summary\n"
             "  vdb_compare list        algorithms, their keys and defaults, TF presets\n"
             "  vdb_compare help [COMMAND|all]   this text, or the options of one or every command\n"
             "  vdb_compare --version\n";
    }
    s << "\nexit codes (0-2 as OIIO's idiff): 0 pass (also when no gate is given), 1 warning,\n"
         "  2 failure, 3 usage error, 4 input error (unreadable or invalid), 5 output error,\n"
         "  6 internal error\n"
         "gates (compare): --fail/--warn T, --failpercent/--warnpercent P, --hardfail/--hardwarn H,\n"
         "  --failrelative/--warnrelative R, --allow-failures N: idiff's, on R, G, B, A;\n"
         "  --fail-metric/--warn-metric 'NAME>V[@P%]': |B-A| of a metric (vec.*: its value, also\n"
         "  'NAME<V'). The last line of stdout: PASS, WARNING or FAILURE and the reason.\n"
         "  --fail-above T is kept as an alias of --fail T that also sets --warn T.\n";
    if (one) {
        s << "\n" << commandOptions(one->command);
    } else if (topic == "merge") {
        s << "\n" << mergeOptionsText();
    } else if (topic == "all") {
        for (const CommandInfo& c : kCommands) {
            s << "\n" << c.name << " options:\n" << commandOptions(c.command);
        }
        s << "\n" << mergeOptionsText();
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
    for (int i = 1; i < argc; ++i) refuseMessagePlaceholders(argv[i], "");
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
    if (cmd == "merge") return parseMerge(std::vector<std::string>(argv + 2, argv + argc));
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
    if (pc.command == Command::Diff) {
        if (vm.count("progress")) pc.progress = text(vm, "progress");
        pc.sequence = sequenceFromOptions(vm, info->name, tokens); // a frame pattern: one diff per frame
        if (pc.sequence) return pc;
        applyDiff(vm, pc.diff);
        return pc;
    }
    if (vm.count("progress")) pc.progress = text(vm, "progress");
    if (pc.command != Command::Probe) { // a frame sequence: one job per frame (SequenceOptions.h)
        pc.sequence = sequenceFromOptions(vm, info->name, tokens);
        if (pc.sequence) {
            pc.json = vm["json"].as<bool>();
            return pc;
        }
    }
    applyJob(vm, info->command, info->name, pc.job);
    if (pc.command != Command::Probe) applyTile(vm, pc.job, tokens); // --tile I/N
    pc.job.outputs.commandLine = commandLineText(argc, argv);
    if (pc.command == Command::Probe) {
        if (!vm.count("pixel")) throw UsageError("probe needs the pixel: --pixel X,Y");
        const auto p = parseNumbers(text(vm, "pixel"), "pixel", 2);
        if (p[0] != std::floor(p[0]) || p[1] != std::floor(p[1]) || p[0] < 0 || p[1] < 0 ||
            p[0] > 1e9 || p[1] > 1e9) {
            throw UsageError("--pixel '" + text(vm, "pixel") +
                             "': X and Y must be whole numbers >= 0 (x from the left, y from the top)");
        }
        pc.probeX = int(p[0]);
        pc.probeY = int(p[1]);
    }
    pc.json = vm["json"].as<bool>();
    if (vm.count("config")) pc.job.inputFiles.emplace_back("--config", text(vm, "config"));
    pc.runIni = runIni(vm, info->name, pc.job);
    pc.job.extraFiles.emplace_back("run.ini", pc.runIni);
    return pc;
}

} // namespace cli
} // namespace vdbc
