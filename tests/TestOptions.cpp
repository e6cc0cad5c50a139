// The option layer (lib/vdbc/cli/Options.cpp): one set of option groups for every subcommand,
// --config files read line by line, the command line replacing the file's values.

#include "support/TempDir.h"

#include <vdbc/cli/Options.h>
#include <vdbc/core/Exceptions.h>
#include <vdbc/core/Text.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using vdbc::cli::Command;
using vdbc::cli::ParsedCommand;
using vdbc::test::TempDir;

const std::string kHipip = std::string(VDBC_SOURCE_DIR) + "/volumes/hipip_ironProt_64x64x64_uint8.nhdr";

ParsedCommand parse(std::vector<std::string> args)
{
    args.insert(args.begin(), "vdb_compare");
    std::vector<const char*> argv;
    for (const std::string& a : args) argv.push_back(a.c_str());
    return vdbc::cli::parseCommandLine(int(argv.size()), argv.data());
}

/// The UsageError message of parsing @a args ("" when it parses)
std::string usageError(const std::vector<std::string>& args)
{
    try {
        parse(args);
    } catch (const vdbc::UsageError& e) {
        return e.what();
    }
    return "";
}

void writeText(const fs::path& p, const std::string& text)
{
    std::ofstream f(p);
    f << text;
}

TEST(Options, CommandLineThresholdsReplaceTheConfigFilesInsteadOfAddingToThem)
{
    TempDir dir;
    const fs::path ini = fs::path(dir.path()) / "run.ini";
    writeText(ini, "volume = " + kHipip + "\nb = cellface\nthreshold = 0.11\nthreshold = 0.2\n"
                   "threshold = 0.5\n");
    const ParsedCommand pc =
        parse({"compare", "--config", ini.string(), "--threshold", "0.3", "-o", (fs::path(dir.path()) / "o").string()});
    EXPECT_EQ(pc.job.render.integrator.thresholds, std::vector<double>{0.3});
    // Without the command line's value the file's three stay
    const ParsedCommand fromFile =
        parse({"compare", "--config", ini.string(), "-o", (fs::path(dir.path()) / "o").string()});
    EXPECT_EQ(fromFile.job.render.integrator.thresholds, (std::vector<double>{0.11, 0.2, 0.5}));
}

TEST(Options, ACommandLineVolumeReplacesTheConfigFilesVolumes)
{
    TempDir dir;
    const fs::path ini = fs::path(dir.path()) / "run.ini";
    const std::string other = std::string(VDBC_SOURCE_DIR) + "/volumes/HeadMRVolume_48x62x42_uint8.mhd";
    writeText(ini, "volume = " + kHipip + "\nb = cellface\n");
    const ParsedCommand pc =
        parse({"compare", "--config", ini.string(), other, "-o", (fs::path(dir.path()) / "o").string()});
    EXPECT_EQ(pc.job.pathA, other);
    EXPECT_TRUE(pc.job.pathB.empty()) << "became a two-volume compare: " << pc.job.pathB;
}

TEST(Options, ConfigErrorsNameTheFileTheLineAndTheClosestOption)
{
    TempDir dir;
    const fs::path ini = fs::path(dir.path()) / "bad.ini";
    writeText(ini, "# a comment\nb = cellface\nthresold = 0.3\n");
    const std::string msg = usageError({"compare", kHipip, "--config", ini.string(), "-o", "x"});
    EXPECT_NE(msg.find(ini.string() + ":3:"), std::string::npos) << msg;
    EXPECT_NE(msg.find("did you mean '--threshold'"), std::string::npos) << msg;

    writeText(ini, "b = cellface\nthis line has no equals sign\n");
    const std::string malformed = usageError({"compare", kHipip, "--config", ini.string(), "-o", "x"});
    EXPECT_NE(malformed.find(ini.string() + ":2:"), std::string::npos) << malformed;
    EXPECT_NE(malformed.find("not a 'key = value' line"), std::string::npos) << malformed;

    writeText(ini, "b = cellface\nstop-opacity = lots\n");
    const std::string value = usageError({"compare", kHipip, "--config", ini.string(), "-o", "x"});
    EXPECT_NE(value.find(ini.string() + ":2:"), std::string::npos) << value;

    const std::string folder = usageError({"compare", kHipip, "--config", dir.path(), "-o", "x"});
    EXPECT_NE(folder.find("is not a regular file"), std::string::npos) << folder;
}

TEST(Options, RunIniRepeatsTheRunWithRawInputTfFileRangeEyeAndTwoThresholds)
{
    TempDir dir;
    const fs::path raw = fs::path(dir.path()) / "cube.raw";
    writeText(raw, std::string(4 * 4 * 4, '\x40'));
    const fs::path tf = fs::path(dir.path()) / "ramp.tf";
    writeText(tf, "0 0 0 0 0\n1 1 0.5 0.25 0.8\n");
    const ParsedCommand first =
        parse({"compare", raw.string(), "--raw-dims", "4,4,4", "--raw-type", "u8", "--raw-spacing",
               "0.5,1,2", "--b", "cellface", "--tf", tf.string(), "--range", "0,255", "--eye",
               "10,-3,2.5", "--lookat", "1,2,3", "--threshold", "0.25,0.75", "--stop-opacity", "0.9",
               "-o", (fs::path(dir.path()) / "one").string()});
    const fs::path ini = fs::path(dir.path()) / "run.ini";
    writeText(ini, first.runIni);
    const ParsedCommand again =
        parse({"compare", "--config", ini.string(), "-o", (fs::path(dir.path()) / "two").string()});
    const vdbc::Job& a = first.job;
    const vdbc::Job& b = again.job;
    EXPECT_EQ(fs::absolute(a.pathA), fs::path(b.pathA));
    EXPECT_EQ(a.specA.canonical(), b.specA.canonical());
    EXPECT_EQ(b.specB.canonical(), vdbc::parseAlgorithmSpec("cellface").canonical());
    ASSERT_TRUE(b.load.raw);
    EXPECT_EQ(b.load.raw->dims, (std::array<int64_t, 3>{4, 4, 4}));
    EXPECT_EQ(b.load.raw->spacing, (std::array<double, 3>{0.5, 1.0, 2.0}));
    EXPECT_EQ(b.load.raw->type, vdbc::ScalarType::U8);
    EXPECT_EQ(a.tf.toText(), b.tf.toText());
    ASSERT_TRUE(b.range);
    EXPECT_EQ(*b.range, std::make_pair(0.0, 255.0));
    ASSERT_TRUE(b.camera.eye && b.camera.lookat);
    EXPECT_EQ(*b.camera.eye, vdbc::Vec3d(10.0, -3.0, 2.5));
    EXPECT_EQ(*b.camera.lookat, vdbc::Vec3d(1.0, 2.0, 3.0));
    EXPECT_EQ(b.render.integrator.thresholds, (std::vector<double>{0.25, 0.75}));
    EXPECT_EQ(b.render.integrator.stopOpacity, 0.9);
    EXPECT_EQ(b.outDir, (fs::path(dir.path()) / "two").string());
    // Numbers in shortest round-trip form
    EXPECT_NE(first.runIni.find("stop-opacity = 0.9\n"), std::string::npos) << first.runIni;
    EXPECT_EQ(first.runIni.find("0.90000"), std::string::npos) << first.runIni;
}

TEST(Options, RerunningARunIniWithoutOutputRefusesToReplaceTheEarlierResults)
{
    TempDir dir;
    const fs::path out = fs::path(dir.path()) / "earlier";
    fs::create_directories(out);
    writeText(out / "summary.json", "{}\n");
    const fs::path ini = out / "run.ini";
    writeText(ini, "volume = " + kHipip + "\nb = cellface\noutput = " + out.string() + "\n");
    const std::string msg = usageError({"compare", "--config", ini.string()});
    EXPECT_NE(msg.find("earlier run"), std::string::npos) << msg;
    EXPECT_NE(msg.find("-o DIR"), std::string::npos) << msg;
    // Naming the folder on the command line is the way to replace it
    EXPECT_EQ(usageError({"compare", "--config", ini.string(), "-o", out.string()}), "");
}

TEST(Options, NoPrefixGuessingAndTheClosestOptionIsNamed)
{
    const std::string both = usageError({"render", kHipip, "--thread", "1", "--threads", "1", "-o", "x"});
    EXPECT_NE(both.find("unknown option '--thread'"), std::string::npos) << both;
    EXPECT_NE(both.find("did you mean '--threads'"), std::string::npos) << both;
    const std::string typo = usageError({"compare", kHipip, "--b", "cellface", "--treshold", "0.3", "-o", "x"});
    EXPECT_NE(typo.find("did you mean '--threshold'"), std::string::npos) << typo;
}

TEST(Options, AnOptionOfAnotherCommandIsRefusedWithThatCommandsName)
{
    const std::string bench = usageError({"bench", "--scene", "box", "--fail-above", "0.1", "-o", "x"});
    EXPECT_NE(bench.find("--fail-above is an option of `compare`, not of `bench`"), std::string::npos)
        << bench;
    const std::string render = usageError({"render", kHipip, "--b", "cellface", "-o", "x"});
    EXPECT_NE(render.find("--b is an option of `compare`, not of `render`"), std::string::npos)
        << render;
}

TEST(Options, BenchSharesTheSceneOptionsOfCompare)
{
    const ParsedCommand pc = parse({"bench", "--scene", "box", "--projection", "ortho", "--threshold",
                                    "0.1,0.2", "--res", "40x30", "--eye", "5,5,5", "-o", "x"});
    EXPECT_EQ(pc.bench.camera.projection, vdbc::Projection::Orthographic);
    EXPECT_EQ(pc.bench.thresholds, (std::vector<double>{0.1, 0.2}));
    EXPECT_EQ(pc.bench.camera.width, 40);
    EXPECT_EQ(pc.bench.camera.height, 30);
    ASSERT_TRUE(pc.bench.camera.eye);
    EXPECT_EQ(*pc.bench.camera.eye, vdbc::Vec3d(5.0, 5.0, 5.0));
    // Not given: the bench's own defaults, not compare's
    const ParsedCommand defaults = parse({"bench", "--scene", "box", "-o", "x"});
    EXPECT_EQ(defaults.bench.camera.width, vdbc::defaultBenchCamera().width);
    EXPECT_EQ(defaults.bench.stopOpacity, vdbc::BenchJob{}.stopOpacity);
    for (const std::vector<std::string>& args :
         {std::vector<std::string>{"bench", kHipip, "--res", "1.5x2", "-o", "x"},
          std::vector<std::string>{"compare", kHipip, "--b", "cellface", "--res", "1.5x2", "-o", "x"}}) {
        const std::string msg = usageError(args);
        EXPECT_NE(msg.find("--res '1.5x2' needs two positive integers"), std::string::npos)
            << args[0] << ": " << msg;
    }
}

TEST(Options, HelpIsPerCommandWithShortestDefaultsAndNoArgumentsIsAnError)
{
    const ParsedCommand none = parse({});
    EXPECT_EQ(none.command, Command::Help);
    EXPECT_TRUE(none.helpIsError);
    for (const char* flag : {"--help", "-h"}) {
        const ParsedCommand h = parse({"compare", flag});
        EXPECT_EQ(h.command, Command::Help);
        EXPECT_EQ(h.helpTopic, "compare");
        EXPECT_FALSE(h.helpIsError);
    }
    const std::string compare = vdbc::cli::usageText("compare");
    EXPECT_NE(compare.find("--stop-opacity arg (=0.99)"), std::string::npos) << compare;
    EXPECT_EQ(compare.find("0.98999"), std::string::npos);
    EXPECT_NE(compare.find("--b arg"), std::string::npos);
    EXPECT_EQ(compare.find("--algos"), std::string::npos) << "bench's options in compare's help";
    const std::string bench = vdbc::cli::usageText("bench");
    EXPECT_NE(bench.find("--stop-opacity arg (=1)"), std::string::npos) << "bench's own default";
    EXPECT_NE(usageError({"help", "comapre"}).find("did you mean 'compare'"), std::string::npos);
    // merge's own options (parseMerge's), in `help merge` and `help all`
    for (const char* topic : {"merge", "all"}) {
        const std::string merge = vdbc::cli::usageText(topic);
        const size_t at = merge.find("merge DIR... -o OUT: ");
        EXPECT_NE(at, std::string::npos) << topic;
        for (const char* o : {"--threads", "--timings", "--plot", "--json", "--quiet"}) {
            EXPECT_NE(merge.find(o, at), std::string::npos) << topic << " " << o;
        }
    }
}

TEST(Options, UnknownAlgorithmsKeysPresetsAndCommandsNameTheClosestValidOne)
{
    EXPECT_NE(usageError({"compare", kHipip, "--b", "celface", "-o", "x"}).find("did you mean 'cellface'"),
              std::string::npos);
    EXPECT_NE(usageError({"compare", kHipip, "--b", "regular:stpe=1", "-o", "x"}).find("did you mean 'step'"),
              std::string::npos);
    EXPECT_NE(usageError({"comapre", kHipip}).find("did you mean 'compare'"), std::string::npos);
    EXPECT_NE(usageError({"compare", kHipip, "--b", "cellface", "--projection", "perspectve", "-o", "x"})
                  .find("did you mean 'perspective'"),
              std::string::npos);
    try {
        vdbc::TransferFunction::fromPresetOrFile("gray");
        FAIL() << "no such preset or file";
    } catch (const vdbc::InputError& e) {
        EXPECT_NE(std::string(e.what()).find("did you mean 'grey'"), std::string::npos) << e.what();
    }
}

TEST(Text, ShortestRoundTripAndClosestName)
{
    EXPECT_EQ(vdbc::shortest(0.99), "0.99");
    EXPECT_EQ(vdbc::shortest(0.1 + 0.2), "0.30000000000000004");
    EXPECT_EQ(vdbc::shortest(1e-300), "1e-300");
    EXPECT_EQ(vdbc::editDistance("kitten", "sitting"), 3u);
    EXPECT_EQ(vdbc::closestName("thread", {"threads", "threshold"}), "threads");
    EXPECT_EQ(vdbc::closestName("zzzzzz", {"threads", "threshold"}), "");
    EXPECT_EQ(vdbc::trim(" \t a b \r\n"), "a b");
    EXPECT_EQ(vdbc::join(std::vector<std::string>{"a", "b", "c"}, ", "), "a, b, c");
}

} // namespace
