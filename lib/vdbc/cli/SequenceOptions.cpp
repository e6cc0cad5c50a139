#include "vdbc/cli/SequenceOptions.h"

#include "vdbc/cli/Options.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"
#include "vdbc/pipeline/TileRun.h"

#include <cstdlib>
#include <filesystem>
#include <set>
#include <sstream>
#include <typeinfo>

namespace po = boost::program_options;

namespace vdbc {
namespace cli {

namespace {

/// Options of this group that take a value, and switches
const std::set<std::string> kWithValue = {"--frames", "--missing", "--plot", "--progress", "--tile"};
const std::set<std::string> kSwitches = {"--resume", "--no-sequence-summary"};

std::vector<std::string> splitList(const std::string& text)
{
    std::vector<std::string> out;
    std::istringstream in(text);
    for (std::string one; std::getline(in, one, ',');) {
        if (!trim(one).empty()) out.push_back(trim(one));
    }
    return out;
}

} // namespace

po::options_description sequenceOptions(bool tiles)
{
    po::options_description g("Sequences (docs/SEQUENCES.md)");
    g.add_options()
        ("frames", po::value<std::string>(),
         "frames of a sequence whose volume names hold a frame token (name.####.vdb, "
         "name.%04d.vdb, name.$F4.vdb): A-B[xSTEP] items, comma-separated (default: every "
         "frame found on disk)")
        ("missing", po::value<std::string>()->default_value("error"),
         "a frame missing on a side: error (an input error naming the frames) | skip (run the "
         "others, record it in sequence.json)")
        ("resume", po::bool_switch(),
         "skip the frames whose folder holds the outputs of a run with the same run.ini")
        ("plot", po::value<std::string>(),
         "sequence.png: columns of sequence.csv against frame number, comma-separated "
         "(default image.rms,image.maxAbs; render: A.A.mean; diff: the first grid's "
         "NAME.d.maxAbs,NAME.d.rms)")
        ("no-sequence-summary", po::bool_switch(),
         "write the frames only, not sequence.json/csv/png (farm chunks: `vdb_compare merge "
         "DIR -o DIR` writes them once every chunk is done)")
        ("progress", po::value<std::string>()->default_value("auto"),
         "progress on stderr: auto (bar on a terminal, else lines) | bar | lines (farm logs: "
         "one line per frame and per 10 % of a render) | none");
    if (!tiles) return g;
    g.add_options()
        ("tile", po::value<std::string>(),
         "I/N: render only band I (1..N) of N bands of rows and write the partial outputs "
         "(tile.json, tile.bin) that `vdb_compare merge DIR... -o OUT` assembles into the "
         "whole run's files, bit for bit");
    return g;
}

std::vector<std::string> withOutput(const std::vector<std::string>& tokens, const std::string& outDir)
{
    std::vector<std::string> out;
    bool given = false;
    for (size_t i = 0; i < tokens.size(); ++i) {
        const std::string& t = tokens[i];
        if (t == "-o" || t == "--output") {
            out.push_back(t);
            out.push_back(outDir);
            ++i;
            given = true;
        } else if (t.rfind("--output=", 0) == 0) {
            out.push_back("--output=" + outDir);
            given = true;
        } else if (t.rfind("-o", 0) == 0 && t.size() > 2 && t[2] != '-') {
            out.push_back("-o" + outDir);
            given = true;
        } else {
            out.push_back(t);
        }
    }
    if (!given) { // the folder of a --config file: the command line's replaces it
        out.push_back("-o");
        out.push_back(outDir);
    }
    return out;
}

void applyTile(const po::variables_map& vm, Job& job, const std::vector<std::string>& tokens)
{
    if (!vm.count("tile")) return;
    const std::string t = vm["tile"].as<std::string>();
    const size_t slash = t.find('/');
    int i = 0, n = 0;
    char* end = nullptr;
    if (slash != std::string::npos) {
        // (named: strtol's end points into the text, which must outlive the check of *end)
        const std::string first = t.substr(0, slash), second = t.substr(slash + 1);
        i = int(std::strtol(first.c_str(), &end, 10));
        const bool okI = *end == '\0' && slash > 0;
        n = int(std::strtol(second.c_str(), &end, 10));
        if (!okI || *end != '\0' || second.empty()) i = n = 0;
    }
    if (i < 1 || n < 1 || i > n || n > 1000000) {
        throw UsageError("--tile '" + t + "' is invalid: give I/N, band I of N bands of rows, 1 <= I <= N (e.g. 2/4)");
    }
    job.tileIndex = i;
    job.tileCount = n;
    job.arguments = tokens;
}

namespace {

po::options_description mergeOptions()
{
    po::options_description desc("merge");
    desc.add_options()
        ("dir", po::value<std::vector<std::string>>(), "tile or sequence folders")
        ("output,o", po::value<std::string>(), "output folder")
        ("plot", po::value<std::string>(), "sequence.png's columns (sequences)")
        ("threads", po::value<int>(), "threads of a merge of tiles (default: the tiles' --threads); "
         "the outputs are the same for every value")
        ("timings", po::bool_switch(), "a merge of tiles: stage times in summary.json and the table "
         "(reading the tiles, the statistics, the writing)")
        ("json", po::bool_switch(), "the summary on stdout")
        ("quiet,q", po::bool_switch(), "no table");
    return desc;
}

} // namespace

std::string mergeOptionsText()
{
    std::ostringstream s;
    s << "merge DIR... -o OUT: DIR... the --tile folders of one run, or sequence folders\n" << mergeOptions();
    return s.str();
}

ParsedCommand parseMerge(const std::vector<std::string>& tokens)
{
    const po::options_description desc = mergeOptions();
    po::positional_options_description pos;
    pos.add("dir", -1);
    po::variables_map vm;
    try {
        po::store(po::command_line_parser(tokens).options(desc).positional(pos)
                      .style(po::command_line_style::unix_style ^ po::command_line_style::allow_guessing).run(), vm);
        po::notify(vm);
    } catch (const po::error& e) {
        throw UsageError(std::string(e.what()) + " (merge DIR... -o OUT [--threads N] [--timings] [--plot LIST] [--json] [-q])");
    }
    ParsedCommand pc;
    pc.command = Command::Merge;
    if (!vm.count("dir")) throw UsageError("merge needs the folders to merge: vdb_compare merge DIR... -o OUT");
    if (!vm.count("output")) throw UsageError("merge needs an output folder: -o OUT");
    pc.mergeDirs = vm["dir"].as<std::vector<std::string>>();
    pc.mergeOut = vm["output"].as<std::string>();
    pc.quiet = vm["quiet"].as<bool>();
    pc.json = vm["json"].as<bool>();
    if (vm.count("plot")) pc.plot = splitList(vm["plot"].as<std::string>());
    std::error_code ec;
    pc.mergeTiles = std::filesystem::exists(std::filesystem::path(pc.mergeDirs[0]) / "tile.json", ec);
    if (pc.mergeTiles) {
        // The whole run: the tiles' command line without --tile, into OUT
        const TileInfo first = readTileInfo(pc.mergeDirs[0]);
        std::vector<std::string> argv{"vdb_compare", first.command};
        for (const std::string& t : withOutput(withoutSequenceOptions(first.arguments), pc.mergeOut)) argv.push_back(t);
        std::vector<const char*> ptrs;
        for (const std::string& x : argv) ptrs.push_back(x.c_str());
        pc.job = parseCommandLine(int(ptrs.size()), ptrs.data()).job;
        // Only the parallelism and the stage times: run.ini and the files' command line stay the
        // tiles' (parsed above)
        if (vm.count("threads")) {
            const int threads = vm["threads"].as<int>();
            if (threads < 0) {
                throw UsageError("merge --threads " + std::to_string(threads) + ": must be 0 (all) or positive");
            }
            pc.job.render.threads = threads;
        }
        if (vm["timings"].as<bool>()) pc.job.timings = true;
    } else if (vm.count("threads") || vm["timings"].as<bool>()) {
        throw UsageError(std::string("merge ") + (vm.count("threads") ? "--threads" : "--timings") +
                         " applies to tiles; '" + pc.mergeDirs[0] +
                         "' is a sequence folder (its merge writes only the sequence summary)");
    }
    return pc;
}

std::vector<std::string> withoutSequenceOptions(const std::vector<std::string>& tokens)
{
    std::vector<std::string> out;
    for (size_t i = 0; i < tokens.size(); ++i) {
        const std::string& t = tokens[i];
        const std::string key = t.substr(0, t.find('='));
        if (kSwitches.count(t)) continue;
        if (kWithValue.count(key)) {
            if (key == t) ++i; // the value is the next token
            continue;
        }
        out.push_back(t);
    }
    return out;
}

std::optional<SequenceJob> sequenceFromOptions(const po::variables_map& vm, const std::string& command,
                                               const std::vector<std::string>& tokens)
{
    const std::vector<std::string> vols =
        vm.count("volume") ? vm["volume"].as<std::vector<std::string>>() : std::vector<std::string>{};
    bool anyPattern = false;
    for (const std::string& v : vols) anyPattern = anyPattern || parseFramePattern(v).has_value();
    if (!anyPattern) {
        for (const char* k : {"frames", "plot", "missing", "resume", "no-sequence-summary"}) {
            const bool given = vm.count(k) && !vm[k].defaulted() &&
                               (vm[k].value().type() != typeid(bool) || vm[k].as<bool>());
            if (given) {
                throw UsageError(std::string("--") + k + " needs a sequence: a volume whose file name "
                                 "holds a frame token (name.####.vdb, name.%04d.vdb, name.$F4.vdb)");
            }
        }
        return std::nullopt;
    }
    if (vols.empty()) return std::nullopt;
    if (vm.count("tile")) {
        throw UsageError("--tile splits one image; a sequence splits by frames: give each job its "
                         "--frames instead");
    }
    SequenceJob s;
    s.compare = command == "compare";
    s.volumeA = vols[0];
    if (vols.size() > 1) s.volumeB = vols[1];
    if (vm.count("frames")) s.frames = parseFrameList(vm["frames"].as<std::string>());
    const std::string missing = vm["missing"].as<std::string>();
    if (missing == "skip") {
        s.missing = MissingPolicy::Skip;
    } else if (missing != "error") {
        throw UsageError("--missing '" + missing + "' is invalid; valid choices: error, skip");
    }
    s.resume = vm["resume"].as<bool>();
    s.writeSummary = !vm["no-sequence-summary"].as<bool>();
    if (vm.count("plot")) s.plot = splitList(vm["plot"].as<std::string>());
    if (!vm.count("output")) throw UsageError(command + " needs an output folder: -o DIR");
    s.outDir = vm["output"].as<std::string>();

    // Each frame: the command line again, with the frame's volumes and folder
    const std::vector<std::string> base = withoutSequenceOptions(tokens);
    const std::string patA = s.volumeA, patB = s.volumeB;
    const auto frameCommand = [base, command, patA, patB](const std::string& a, const std::string& b,
                                                          const std::string& outDir) {
        std::vector<std::string> argv{"vdb_compare", command};
        bool volumeGiven = false;
        const auto volume = [&](const std::string& v) {
            if (v == patA) return a;
            if (!patB.empty() && v == patB) return b;
            return v;
        };
        const std::vector<std::string> tokens = withOutput(base, outDir);
        for (size_t i = 0; i < tokens.size(); ++i) {
            const std::string& t = tokens[i];
            if (t == "--volume" && i + 1 < tokens.size()) {
                argv.push_back(t);
                argv.push_back(volume(tokens[++i]));
                volumeGiven = true;
            } else if (t.rfind("--volume=", 0) == 0) {
                argv.push_back("--volume=" + volume(t.substr(9)));
                volumeGiven = true;
            } else if (t == patA || (!patB.empty() && t == patB)) {
                argv.push_back(volume(t));
                volumeGiven = true;
            } else {
                argv.push_back(t);
            }
        }
        // Volumes from a --config file: the command line's replace them
        if (!volumeGiven) {
            argv.push_back(a);
            if (!b.empty()) argv.push_back(b);
        }
        std::vector<const char*> ptrs;
        for (const std::string& x : argv) ptrs.push_back(x.c_str());
        return parseCommandLine(int(ptrs.size()), ptrs.data());
    };
    if (command == "diff") {
        s.frameDiffJob = [frameCommand](int, const std::string& a, const std::string& b, const std::string& outDir) {
            return frameCommand(a, b, outDir).diff;
        };
    } else {
        s.frameJob = [frameCommand](int, const std::string& a, const std::string& b, const std::string& outDir) {
            return frameCommand(a, b, outDir).job;
        };
    }
    return s;
}

} // namespace cli
} // namespace vdbc
