// End-to-end checks of the vdb_compare tool: outputs, exit codes, messages, reproducibility.
#include "support/Files.h"
#include "support/Run.h"
#include "support/TempDir.h"

#include <vdbc/io/ExrIO.h>
#include <vdbc/pipeline/Pipeline.h>

#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <thread>

using vdbc::test::channelNames;
using vdbc::test::gridNames;
using vdbc::test::keysOf;
using vdbc::test::readFile;
using vdbc::test::sameGrid;
using vdbc::test::sorted;
using vdbc::test::runTool;
using vdbc::test::TempDir;
namespace fs = std::filesystem;

namespace {

const std::string kHipip = "volumes/hipip_ironProt_64x64x64_uint8.nhdr";
const std::string kCube = "volumes/cube_4x4x4.vdb";

std::string contains(const std::string& haystack, const std::string& needle)
{
    return haystack.find(needle) != std::string::npos ? "" : "missing '" + needle + "' in:\n" + haystack;
}

/// The error message of a failed run without the command line that the tool echoes after it
/// ("\n  command: ..."), so that a check finds the message's own words, not the arguments.
std::string errorMessage(const vdbc::test::RunResult& r)
{
    const size_t start = r.output.find("vdb_compare: ");
    if (start == std::string::npos) return "";
    const size_t end = r.output.find("\n  command: ", start);
    return r.output.substr(start, end == std::string::npos ? std::string::npos : end - start);
}

} // namespace

TEST(Cli, ListShowsEveryAlgorithmAndKey)
{
    const auto r = runTool("list");
    EXPECT_EQ(r.exitCode, 0);
    for (const char* s : {"regular", "cellface", "texture", "shearwarp", "projection", "splat", "step", "recon", "value", "weighted", "radius", "sigma", "0.5", "trilinear"}) {
        EXPECT_EQ(contains(r.output, s), "");
    }
}

// The tool's allocator (README, "Memory allocator"): mimalloc when the build found it, answering
// malloc for the whole process, with large OS pages unless the environment turns them off
TEST(Cli, VersionNamesTheAllocatorInUse)
{
    const auto r = runTool("--version");
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_EQ(contains(r.output, "vdb_compare "), "");
#if defined(VDBC_EXPECT_MIMALLOC)
    EXPECT_EQ(contains(r.output, "allocator: mimalloc 2."), "");
    EXPECT_EQ(contains(r.output, ", large OS pages"), "");
    EXPECT_EQ(r.output.find("glibc's malloc answers"), std::string::npos) << r.output;
    const auto off = runTool("--version", "MIMALLOC_LARGE_OS_PAGES=0");
    ASSERT_EQ(off.exitCode, 0) << off.output;
    EXPECT_EQ(contains(off.output, "allocator: mimalloc 2."), "");
    EXPECT_EQ(off.output.find("large OS pages"), std::string::npos) << off.output;
#else
    EXPECT_EQ(contains(r.output, "allocator: system malloc"), "");
#endif
}

TEST(Cli, CompareAgainstItselfIsExactlyZero)
{
    // Both sides rendered, not copied: (1) two different files with the same content (a copy
    // of hipip's header, pointing at the same samples) under one spec; (2) one volume under
    // two specs of the same model, cellface and projection with cellface's reconstruction
    // and value mode (the same sampling, reconstruction and compositing). Every difference is
    // exactly 0 where both sides have a value, NaN where neither has
    TempDir copy;
    const std::string header = copy.file("same.nhdr");
    std::string text = readFile(std::string(VDBC_SOURCE_DIR) + "/" + kHipip);
    const std::string raw = "data file: hipip_ironProt_64x64x64_uint8.raw";
    ASSERT_NE(text.find(raw), std::string::npos) << text;
    text.replace(text.find(raw), raw.size(),
                 "data file: " + std::string(VDBC_SOURCE_DIR) + "/volumes/hipip_ironProt_64x64x64_uint8.raw");
    vdbc::test::writeFile(header, text);
    const std::vector<std::pair<std::string, std::string>> runs = {
        {kHipip + " " + header, "--a regular:step=0.37"},
        {kHipip, "--a cellface --b projection:recon=trilinear,value=data"}};
    for (const auto& [volumes, specs] : runs) {
        TempDir dir;
        const auto r = runTool("compare " + volumes + " " + specs + " --res 48x40 --view-dir 1,0.5,-1 -q -o " + dir.path());
        ASSERT_EQ(r.exitCode, 0) << r.output;
        const vdbc::Image img = vdbc::readExr(dir.path() + "/compare.exr");
        int diffChannels = 0, values = 0;
        for (const vdbc::Channel& c : img.channels) {
            if (c.name.rfind("diff.", 0) != 0) continue;
            ++diffChannels;
            for (float v : c.data) {
                // 0 where both sides have a value, NaN where neither has (a ray that missed)
                ASSERT_TRUE(v == 0.0f || std::isnan(v)) << specs << " " << c.name << " " << v;
                values += v == 0.0f;
            }
        }
        EXPECT_EQ(diffChannels, 13);
        EXPECT_GT(values, 13 * 48 * 40 / 4);
        const auto summary = nlohmann::json::parse(readFile(dir.path() + "/summary.json"));
        EXPECT_EQ(summary["difference"]["image"]["rms"].get<double>(), 0.0);
        EXPECT_EQ(summary["exitCode"].get<int>(), 0);
        // The sides really differ in what was run: two volumes, or two specs
        const auto& sides = summary["sides"];
        EXPECT_TRUE(sides["A"]["volume"]["path"] != sides["B"]["volume"]["path"] ||
                    sides["A"]["spec"] != sides["B"]["spec"])
            << specs;
        for (const char* f : {"compare.exr", "metrics.vdb", "summary.json", "run.ini",
                              "preview/A.png", "preview/B.png", "preview/diff.luminance.png",
                              "preview/A.tau0.volDist.png", "preview/diff.tau0.volDist.png"}) {
            EXPECT_TRUE(fs::exists(dir.path() + "/" + f)) << f;
        }
    }
}

TEST(Cli, TwoAlgorithmsDifferAndFailAboveSetsExitCode2)
{
    TempDir dir;
    const std::string base = "compare " + kHipip +
                             " --a regular:step=0.5 --b cellface --res 32x32 -q -o " + dir.path();
    auto r = runTool(base);
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto summary = nlohmann::json::parse(readFile(dir.path() + "/summary.json"));
    EXPECT_GT(summary["difference"]["image"]["rms"].get<double>(), 0.0);
    EXPECT_EQ(summary["sides"]["B"]["spec"]["canonical"].get<std::string>(),
              "cellface:recon=trilinear,value=data");
    r = runTool(base + " --fail-above 0");
    EXPECT_EQ(r.exitCode, 2) << r.output; // a failure, as idiff's
    r = runTool(base + " --fail-above 1");
    EXPECT_EQ(r.exitCode, 0) << r.output;
}

TEST(Cli, OneThreadAndManyGiveIdenticalFiles)
{
    TempDir one, many;
    const std::string args = "compare " + kHipip +
                             " --b cellface --res 40x36 --view-dir 0.2,1,-0.4 --threshold 0.1,0.5 -q";
    ASSERT_EQ(runTool(args + " --threads 1 -o " + one.path()).exitCode, 0);
    ASSERT_EQ(runTool(args + " --threads 2 -o " + many.path()).exitCode, 0);
    for (const char* f : {"preview/A.png", "preview/diff.tau1.eyeDist.png", "metrics.vdb"}) {
        if (std::string(f) == "metrics.vdb") continue; // (its header holds a random UUID)
        EXPECT_TRUE(readFile(one.path() + "/" + f) == readFile(many.path() + "/" + f)) << f;
    }
    // compare.exr: the same channels bit for bit and the same attributes, but for "comments",
    // which holds the command line (--threads, -o)
    vdbc::StringAttributes attrsOne, attrsMany;
    const vdbc::Image a = vdbc::readExr(one.path() + "/compare.exr", &attrsOne);
    const vdbc::Image b = vdbc::readExr(many.path() + "/compare.exr", &attrsMany);
    ASSERT_EQ(a.channels.size(), b.channels.size());
    for (size_t c = 0; c < a.channels.size(); ++c) {
        EXPECT_EQ(a.channels[c].name, b.channels[c].name);
        EXPECT_EQ(0, std::memcmp(a.channels[c].data.data(), b.channels[c].data.data(),
                                 a.channels[c].data.size() * sizeof(float))) << a.channels[c].name;
    }
    auto withoutComments = [](vdbc::StringAttributes v) {
        v.erase(std::remove_if(v.begin(), v.end(), [](const auto& kv) { return kv.first == "comments"; }), v.end());
        return v;
    };
    EXPECT_EQ(withoutComments(attrsOne), withoutComments(attrsMany));
}

TEST(Cli, RunIniRepeatsTheRunExactly)
{
    TempDir first, second;
    ASSERT_EQ(runTool("compare " + kCube + " --b regular:step=0.2,recon=nearest --res 20x20 "
                      "--projection perspective --tf linear --threshold 0.05 -q -o " + first.path())
                  .exitCode,
              0);
    std::string ini = readFile(first.path() + "/run.ini");
    ASSERT_NE(ini.find("recon=nearest"), std::string::npos) << ini;
    // Point the copy at another folder; everything else is repeated from the file
    const std::string copy = second.path() + "/repeat.ini";
    std::ofstream(copy) << ini;
    const auto r = runTool("compare --config " + copy + " -q -o " + second.path() + "/out");
    ASSERT_EQ(r.exitCode, 0) << r.output;
    // Every pixel of every channel is the same (the file metadata records the volume path as
    // given, relative in the first run and absolute in run.ini)
    const vdbc::Image a = vdbc::readExr(first.path() + "/compare.exr");
    const vdbc::Image b = vdbc::readExr(second.path() + "/out/compare.exr");
    ASSERT_EQ(a.channels.size(), b.channels.size());
    for (size_t c = 0; c < a.channels.size(); ++c) {
        EXPECT_EQ(a.channels[c].name, b.channels[c].name);
        EXPECT_EQ(0, std::memcmp(a.channels[c].data.data(), b.channels[c].data.data(),
                                 a.channels[c].data.size() * sizeof(float)))
            << a.channels[c].name;
    }
}

TEST(Cli, RenderWritesOneSide)
{
    TempDir dir;
    const auto r = runTool("render " + kCube + " --algo cellface --res 16x16 -q -o " + dir.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const vdbc::Image img = vdbc::readExr(dir.path() + "/render.exr");
    EXPECT_NE(img.find("A.tau0.volDist"), nullptr);
    EXPECT_EQ(img.find("B.R"), nullptr);
}

TEST(Cli, TimingsReportEveryStage)
{
    // --timings: load, accel (skipping structures), render (which contains accel and the ray
    // loop renderA), metrics, write, total; each finite and >= 0, the parts within the whole
    TempDir dir;
    const auto r = runTool("render " + kHipip + " --res 24x24 -q --timings -o " + dir.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto t = nlohmann::json::parse(readFile(dir.path() + "/summary.json")).at("timings");
    for (const char* k : {"load", "accel", "render", "renderA", "metrics", "write", "total"}) {
        ASSERT_TRUE(t.contains(k)) << k;
        EXPECT_GE(t[k].get<double>(), 0.0) << k;
    }
    EXPECT_LE(t["accel"].get<double>() + t["renderA"].get<double>(), t["render"].get<double>() + 1e-9);
    EXPECT_LE(t["load"].get<double>() + t["render"].get<double>() + t["metrics"].get<double>() +
                  t["write"].get<double>(),
              t["total"].get<double>() + 1e-9);
}

TEST(Cli, BadInputGivesMessageAndExitCode)
{
    TempDir dir;
    const std::string o = " -o " + dir.path() + "/out";
    struct Case
    {
        std::string args;
        int code;
        std::string message;
    };
    const std::vector<Case> cases = {
        {"frobnicate", 3, "unknown command 'frobnicate'"},
        {"compare volumes/nope.vdb --b cellface" + o, 4, "input error: cannot open 'volumes/nope.vdb': no such file"},
        {"compare " + kCube + " --b warp" + o, 3, "unknown algorithm 'warp'"},
        {"compare " + kCube + " --b regular:stepp=1" + o, 3, "valid keys: step, units, recon, value, weighted"},
        {"compare " + kCube + " --b regular:recon=bicubic" + o, 3, "valid: nearest, trilinear, quadratic, cubic, triangle"},
        {"compare " + kCube + " --b regular:recon=triangle" + o, 3, "needs samples on cell faces"},
        {"compare " + kCube + " --b regular:step=-1" + o, 3, "positive"},
        {"compare " + kCube + " --b cellface --threshold 1.5" + o, 3, "[0, 1]"},
        {"compare " + kCube + " --b cellface --threshold 0.995" + o, 3, "exceeds --stop-opacity"},
        {"compare " + kCube + " --b cellface --projection fisheye" + o, 3, "orthographic"},
        {"compare " + kCube + " --b cellface --res 0x10" + o, 3, "usage error: --res '0x10' needs two positive integers WxH"},
        {"compare " + kCube + " --b cellface --tf /nonexistent.tf" + o, 4, "neither a built-in"},
        {"compare " + kCube + " --b cellface --range 5,1" + o, 3, "LO < HI"},
        {"compare " + kCube + " --b cellface --bogus 3" + o, 3, "usage error: unknown option '--bogus' for compare"},
        {"compare " + kCube + " --b cellface", 3, "-o DIR"},
        {"compare " + kCube + o, 3, "two volumes, or one volume and --b"},
        {"compare volumes/cortex_sphere_levelset.vdb --b cellface" + o, 4, "--levelset fog"},
        {"compare " + kCube + " --b cellface -o /proc/forbidden", 5, "output"},
    };
    for (const Case& c : cases) {
        const auto r = runTool(c.args);
        EXPECT_EQ(r.exitCode, c.code) << c.args << "\n" << r.output;
        EXPECT_EQ(contains(errorMessage(r), c.message), "") << c.args;
    }
}

TEST(Cli, TransferFunctionErrorsNameTheLine)
{
    TempDir dir;
    const std::string tf = dir.path() + "/bad.tf";
    std::ofstream(tf) << "# comment\n0 0 0 0 0\n0.5 1 1 1\n";
    auto r = runTool("compare " + kCube + " --b cellface --tf " + tf + " -o " + dir.path() + "/o");
    EXPECT_EQ(r.exitCode, 4);
    EXPECT_EQ(contains(errorMessage(r), "line 3"), "");
    std::ofstream(tf) << "0 0 0 0 0\n0.7 1 1 1 1\n0.6 1 1 1 1\n";
    r = runTool("compare " + kCube + " --b cellface --tf " + tf + " -o " + dir.path() + "/o");
    EXPECT_EQ(r.exitCode, 4);
    EXPECT_EQ(contains(errorMessage(r), "strictly increasing"), "");
    std::ofstream(tf) << "0 0 0 0 0\n1 1 1 1 1.5\n";
    r = runTool("compare " + kCube + " --b cellface --tf " + tf + " -o " + dir.path() + "/o");
    EXPECT_EQ(r.exitCode, 4);
    EXPECT_EQ(contains(errorMessage(r), "[0, 1]"), "");
}

TEST(Cli, FailedRunLeavesEarlierResultsIntact)
{
    TempDir dir;
    ASSERT_EQ(runTool("compare " + kCube + " --b cellface --res 8x8 -q -o " + dir.path()).exitCode, 0);
    const std::string before = readFile(dir.path() + "/compare.exr");
    // A run that fails on input after the folder exists must not touch the old files
    const auto r = runTool("compare " + kCube + " volumes/nope.vdb --res 8x8 -q -o " + dir.path());
    EXPECT_EQ(r.exitCode, 4);
    EXPECT_TRUE(readFile(dir.path() + "/compare.exr") == before);
    // No temporary files are left behind
    for (const auto& e : fs::directory_iterator(dir.path())) {
        EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
    }
}

TEST(Cli, InputIsNeverOverwritten)
{
    // A raw input that happens to carry the name of an output file in the output folder
    TempDir dir;
    const std::string input = dir.path() + "/compare.exr";
    fs::copy_file(std::string(VDBC_SOURCE_DIR) + "/volumes/hipip_ironProt_64x64x64_uint8.raw", input);
    const std::string before = readFile(input);
    const auto r = runTool("compare " + input + " --b cellface --raw-dims 64,64,64 --raw-type u8 "
                           "--res 8x8 -q -o " + dir.path());
    EXPECT_EQ(r.exitCode, 5) << r.output;
    EXPECT_EQ(contains(errorMessage(r), "overwrite the input"), "");
    EXPECT_TRUE(readFile(input) == before);
}

TEST(Cli, VectorMetricsAreWrittenEverywhere)
{
    TempDir dir;
    const auto r = runTool("compare " + kHipip + " --b regular:value=color --tf step --res 24x24 "
                           "--vector-metrics dot:opacity,corr:data:resample-short -q -o " + dir.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const vdbc::Image img = vdbc::readExr(dir.path() + "/compare.exr");
    for (const char* c : {"vec.dot.opacity.index", "vec.mask.dot.opacity.index",
                          "vec.corr.data.resample-short"}) {
        EXPECT_NE(img.find(c), nullptr) << c;
    }
    const auto summary = nlohmann::json::parse(readFile(dir.path() + "/summary.json"));
    const auto& m = summary["vectorMetrics"]["metrics"]["vec.corr.data.resample-short"];
    EXPECT_EQ(m["spec"].get<std::string>(), "corr:data:resample-short");
    EXPECT_LE(m["max"].get<double>(), 1.0);
    EXPECT_TRUE(fs::exists(dir.path() + "/preview/vec.dot.opacity.index.png"));
    EXPECT_NE(readFile(dir.path() + "/run.ini").find("vector-metrics = dot:opacity:index"),
              std::string::npos);
    // Bad lists and render refuse with a message
    auto bad = runTool("compare " + kHipip + " --b cellface --vector-metrics dot:purple -o " + dir.path());
    EXPECT_EQ(bad.exitCode, 3);
    EXPECT_EQ(contains(errorMessage(bad), "unknown channel 'purple'; valid channels: data,"), "");
    bad = runTool("render " + kHipip + " --vector-metrics dot:red -o " + dir.path());
    EXPECT_EQ(bad.exitCode, 3);
    EXPECT_EQ(contains(errorMessage(bad), "usage error: --vector-metrics"), "");
}

TEST(Cli, BenchWritesCsvJsonAndReportsErrors)
{
    TempDir dir;
    const auto r = runTool("bench --scene box --algos 'regular;cellface' --steps 1,0.5 --repeats 1 "
                           "--res 16x16 -q -o " + dir.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    EXPECT_TRUE(fs::exists(dir.path() + "/bench.csv"));
    const auto j = nlohmann::json::parse(readFile(dir.path() + "/bench.json"));
    EXPECT_FALSE(j.empty());
    // Reach: the box is exact at every step, so both default levels (1e-2, 1e-3) are reached
    // by regular at its coarsest step and by cellface's one run
    ASSERT_EQ(j["reach"]["results"].size(), 4u) << j.dump();
    EXPECT_EQ(j["reach"]["results"][0]["algorithm"], "regular");
    EXPECT_EQ(j["reach"]["results"][1]["tolerance"], 1e-3);
    EXPECT_EQ(j["reach"]["results"][1]["step"], 1.0);
    EXPECT_EQ(j["reach"]["results"][2]["algorithm"], "cellface");
    EXPECT_EQ(j["reach"]["results"][2]["reached"], true);
    const auto bad = runTool("bench --scene nowhere -o " + dir.path());
    EXPECT_EQ(bad.exitCode, 3);
    EXPECT_EQ(contains(errorMessage(bad), "unknown analytic scene 'nowhere'; valid scenes: box"), "");
    const auto badReach = runTool("bench --scene box --reach 0.01,-1 -o " + dir.path());
    EXPECT_EQ(badReach.exitCode, 3);
    EXPECT_EQ(contains(errorMessage(badReach), "--reach: every RMS level must be a positive number (got -1)"), "");
}

namespace {

// EXR files, io::File's grid names and parsed JSON objects all list their names sorted, so
// the lists below are compared sorted (the order of the channels in memory is tested in
// TestRayIntegrator.cpp, Integrator.MetricSelectionKeepsOnlyItsChannels)

/// The layered channel names of @a img ("A.R", "diff.nSamples", ...), sorted; the top-level
/// R, G, B, A (the candidate side's copy) are left out.
std::vector<std::string> layeredChannelNames(const vdbc::Image& img)
{
    std::vector<std::string> names;
    for (const vdbc::Channel& c : img.channels) {
        if (c.name.find('.') != std::string::npos) names.push_back(c.name);
    }
    return sorted(names);
}

/// @a names for each prefix ("A." + name, "B." + name, ...), sorted; @a sep joins them.
std::vector<std::string> prefixed(const std::vector<std::string>& prefixes,
                                  const std::vector<std::string>& names, char sep = '.')
{
    std::vector<std::string> out;
    for (const std::string& p : prefixes) {
        for (const std::string& n : names) {
            std::string s = p + sep + n;
            if (sep != '.') std::replace(s.begin(), s.end(), '.', sep);
            out.push_back(s);
        }
    }
    return sorted(out);
}

/// Every channel of @a subset equals, bit for bit, the channel of the same name in @a full.
std::string sameBits(const vdbc::Image& subset, const vdbc::Image& full)
{
    for (const vdbc::Channel& c : subset.channels) {
        const vdbc::Channel* f = full.find(c.name);
        if (!f) return "channel " + c.name + " missing in the full run";
        if (f->data.size() != c.data.size() ||
            std::memcmp(f->data.data(), c.data.data(), c.data.size() * sizeof(float)) != 0) {
            return "channel " + c.name + " differs from the full run";
        }
    }
    return "";
}

const std::vector<std::string> kRgba = {"R", "G", "B", "A"};

} // namespace

TEST(Cli, MetricsDefaultIsEveryChannelInTheDocumentedOrder)
{
    TempDir dir;
    ASSERT_EQ(runTool("compare " + kHipip + " --b cellface --res 12x10 --threshold 0.1,0.5 -q -o " +
                      dir.path()).exitCode, 0);
    const std::vector<std::string> side = {
        "R", "G", "B", "A", "nSamples", "minValue", "maxValue", "entryDist", "exitDist",
        "tau0.samples", "tau0.eyeDist", "tau0.volDist", "tau0.reached",
        "tau1.samples", "tau1.eyeDist", "tau1.volDist", "tau1.reached"};
    EXPECT_EQ(layeredChannelNames(vdbc::readExr(dir.path() + "/compare.exr")),
              prefixed({"A", "B", "diff"}, side));
    const auto summary = nlohmann::json::parse(readFile(dir.path() + "/summary.json"));
    EXPECT_EQ(summary["effective"]["metrics"],
              nlohmann::json({"image", "samples", "range", "span", "tau"}));
    EXPECT_NE(readFile(dir.path() + "/run.ini").find("metrics = image,samples,range,span,tau\n"),
              std::string::npos);
}

TEST(Cli, MetricsImageWritesOnlyRgbaWithTheSamePixels)
{
    TempDir full, image;
    for (const std::string& cmd : {std::string("compare ") + kHipip + " --b cellface",
                                   std::string("render ") + kHipip + " --algo splat"}) {
        const std::string args = cmd + " --res 28x24 --view-dir 1,0.6,-0.8 -q";
        ASSERT_EQ(runTool(args + " -o " + full.path()).exitCode, 0);
        const auto r = runTool(args + " --metrics image -o " + image.path());
        ASSERT_EQ(r.exitCode, 0) << r.output;
        const bool compare = cmd.rfind("compare", 0) == 0;
        const std::string exr = compare ? "/compare.exr" : "/render.exr";
        const std::vector<std::string> prefixes =
            compare ? std::vector<std::string>{"A", "B", "diff"} : std::vector<std::string>{"A"};
        const vdbc::Image img = vdbc::readExr(image.path() + exr);
        EXPECT_EQ(layeredChannelNames(img), prefixed(prefixes, kRgba)) << cmd;
        EXPECT_EQ(sameBits(img, vdbc::readExr(full.path() + exr)), "") << cmd;
        // metrics.vdb: no hit grids without the tau group (and no 2D images by default)
        EXPECT_EQ(gridNames(image.path() + "/metrics.vdb"), std::vector<std::string>{}) << cmd;
        // Previews: no metric preview
        EXPECT_TRUE(fs::exists(image.path() + "/preview/A.png"));
        EXPECT_TRUE(fs::exists(image.path() + "/preview/A.A.png"));
        EXPECT_FALSE(fs::exists(image.path() + "/preview/A.nSamples.png"));
        EXPECT_FALSE(fs::exists(image.path() + "/preview/A.tau0.volDist.png"));
        // summary.json: the selection, and statistics of R, G, B, A only
        const auto summary = nlohmann::json::parse(readFile(image.path() + "/summary.json"));
        EXPECT_EQ(summary["effective"]["metrics"], nlohmann::json({"image"}));
        EXPECT_EQ(keysOf(summary["sides"]["A"]["metrics"]), sorted(kRgba)) << cmd;
        if (compare) {
            EXPECT_EQ(keysOf(summary["sides"]["B"]["metrics"]), sorted(kRgba)) << cmd;
            EXPECT_EQ(keysOf(summary["difference"]["metrics"]), sorted(kRgba)) << cmd;
            const auto fullSummary = nlohmann::json::parse(readFile(full.path() + "/summary.json"));
            EXPECT_EQ(summary["difference"]["image"], fullSummary["difference"]["image"]);
        }
        // run.ini repeats the selection
        EXPECT_NE(readFile(image.path() + "/run.ini").find("metrics = image\n"), std::string::npos);
    }
}

TEST(Cli, MetricsEachGroupAloneGivesExactlyItsChannelsWithTheSameValues)
{
    // Each group alone against the full run, on the paths the selection touches: front to
    // back (regular, cellface) and back to front with splatting (integrateSplatRay)
    const std::vector<std::pair<std::string, std::vector<std::string>>> groups = {
        {"samples", {"nSamples"}},
        {"range", {"minValue", "maxValue"}},
        {"span", {"entryDist", "exitDist"}},
        {"tau", {"tau0.samples", "tau0.eyeDist", "tau0.volDist", "tau0.reached",
                 "tau1.samples", "tau1.eyeDist", "tau1.volDist", "tau1.reached"}},
    };
    for (const std::string& sides : {std::string("--a regular:step=0.7 --b cellface"),
                                     std::string("--a regular --b splat --direction back-to-front")}) {
        TempDir full;
        const std::string args = "compare " + kHipip + " " + sides +
                                 " --res 20x18 --view-dir 0.3,1,-0.5 --threshold 0.1,0.5 -q";
        ASSERT_EQ(runTool(args + " -o " + full.path()).exitCode, 0);
        const vdbc::Image all = vdbc::readExr(full.path() + "/compare.exr");
        for (const auto& [group, channels] : groups) {
            TempDir dir;
            const auto r = runTool(args + " --metrics " + group + " -o " + dir.path());
            ASSERT_EQ(r.exitCode, 0) << r.output;
            std::vector<std::string> side = kRgba;
            side.insert(side.end(), channels.begin(), channels.end());
            const vdbc::Image img = vdbc::readExr(dir.path() + "/compare.exr");
            EXPECT_EQ(layeredChannelNames(img), prefixed({"A", "B", "diff"}, side)) << group << " " << sides;
            EXPECT_EQ(sameBits(img, all), "") << group << " " << sides;
            std::vector<std::string> grids;
            if (group == "tau") {
                for (const char* g : {"A_tau0_hits", "A_tau1_hits", "B_tau0_hits", "B_tau1_hits",
                                      "diff_tau0_hits", "diff_tau1_hits"}) {
                    grids.push_back(g);
                }
            }
            EXPECT_EQ(gridNames(dir.path() + "/metrics.vdb"), sorted(grids)) << group;
            if (group == "tau") {
                for (const char* g : {"A_tau0_hits", "A_tau1_hits", "B_tau0_hits", "B_tau1_hits",
                                      "diff_tau0_hits"}) {
                    EXPECT_EQ(sameGrid(dir.path() + "/metrics.vdb", full.path() + "/metrics.vdb", g),
                              "") << sides;
                }
            }
            const auto summary = nlohmann::json::parse(readFile(dir.path() + "/summary.json"));
            EXPECT_EQ(summary["effective"]["metrics"], nlohmann::json({"image", group}));
            EXPECT_EQ(keysOf(summary["sides"]["B"]["metrics"]), sorted(side)) << group;
            EXPECT_EQ(keysOf(summary["difference"]["metrics"]), sorted(side)) << group;
        }
        // Two groups, given in any order: their union
        TempDir two;
        ASSERT_EQ(runTool(args + " --metrics 'tau,samples' -o " + two.path()).exitCode, 0);
        std::vector<std::string> side = kRgba;
        side.push_back("nSamples");
        side.insert(side.end(), groups[3].second.begin(), groups[3].second.end());
        const vdbc::Image img = vdbc::readExr(two.path() + "/compare.exr");
        EXPECT_EQ(layeredChannelNames(img), prefixed({"A", "B", "diff"}, side));
        EXPECT_EQ(sameBits(img, all), "");
        const auto summary = nlohmann::json::parse(readFile(two.path() + "/summary.json"));
        EXPECT_EQ(summary["effective"]["metrics"], nlohmann::json({"image", "samples", "tau"}));
    }
}

TEST(Cli, MetricsImageKeepsTheVectorMetrics)
{
    TempDir full, image;
    const std::string args = "compare " + kHipip + " --b regular:value=color --tf step --res 24x24 "
                             "--vector-metrics dot:opacity,corr:data:resample-short,dot:accum -q";
    ASSERT_EQ(runTool(args + " -o " + full.path()).exitCode, 0);
    const auto r = runTool(args + " --metrics image -o " + image.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const vdbc::Image img = vdbc::readExr(image.path() + "/compare.exr");
    std::vector<std::string> expected = prefixed({"A", "B", "diff"}, kRgba);
    for (const char* v : {"vec.dot.opacity.index", "vec.mask.dot.opacity.index",
                          "vec.corr.data.resample-short", "vec.mask.corr.data.resample-short",
                          "vec.dot.accum.index", "vec.mask.dot.accum.index"}) {
        expected.push_back(v);
    }
    EXPECT_EQ(layeredChannelNames(img), sorted(expected));
    EXPECT_EQ(sameBits(img, vdbc::readExr(full.path() + "/compare.exr")), "");
}

TEST(Cli, MetricsUnknownGroupIsAUsageError)
{
    TempDir dir;
    const std::string choices = "valid choices: image, samples, range, span, tau, all";
    for (const std::string list : {"samples,bogus", "Image", "taus", "image,,tau", "''"}) {
        const auto r = runTool("compare " + kCube + " --b cellface --metrics " + list + " -o " +
                               dir.path() + "/out");
        EXPECT_EQ(r.exitCode, 3) << list << "\n" << r.output;
        EXPECT_EQ(contains(errorMessage(r), "usage error: --metrics"), "") << list;
        EXPECT_EQ(contains(errorMessage(r), choices), "") << list;
        EXPECT_FALSE(fs::exists(dir.path() + "/out/compare.exr")) << list;
    }
    for (const auto& [list, words] : {std::pair<std::string, std::string>{"samples,bogus", "unknown metric group 'bogus'"},
                                      {"taus", "unknown metric group 'taus'"}}) {
        const auto r = runTool("render " + kCube + " --metrics " + list + " -o " + dir.path());
        EXPECT_EQ(r.exitCode, 3) << r.output;
        EXPECT_EQ(contains(errorMessage(r), words), "");
    }
}

TEST(Cli, TransparentSkippingWithoutRangeGivesTheSameRenderExr)
{
    // --metrics without range lets regular sampling skip the values the transfer function
    // makes transparent (here below 30 % of the range); --no-skip must give the same file
    TempDir dir;
    const std::string tf = dir.file("low.tf");
    vdbc::test::writeFile(tf, "0 0 0 0 0\n0.3 0.1 0.2 0.9 0\n0.5 0.2 0.8 0.5 0.05\n"
                              "0.8 0.9 0.8 0.2 0.2\n1 1 0.2 0.1 0.5\n");
    const std::vector<std::string> runs = {
        "--algo regular",
        "--algo regular:step=0.3,recon=nearest --projection perspective",
        "--algo regular:recon=cubic,value=color --direction back-to-front",
        "--algo regular:recon=quadratic --stop-opacity 1",
    };
    for (const std::string& run : runs) {
        for (const std::string& vol : {kHipip, std::string("volumes/cortex_smoke_fog.vdb")}) {
            const std::string args = "render " + vol + " " + run + " --tf " + tf +
                                     " --res 40x32 --view-dir 1,0.6,-0.8 --threshold 0.05 "
                                     "--threshold 0.5 --metrics image,samples,span,tau -q --no-previews";
            TempDir skip, noSkip;
            auto r = runTool(args + " -o " + skip.path());
            ASSERT_EQ(r.exitCode, 0) << args << "\n" << r.output;
            r = runTool(args + " --no-skip -o " + noSkip.path());
            ASSERT_EQ(r.exitCode, 0) << args << "\n" << r.output;
            const std::string a = readFile(skip.path() + "/render.exr");
            EXPECT_FALSE(a.empty()) << args;
            EXPECT_TRUE(a == readFile(noSkip.path() + "/render.exr")) << args;
            // The range is not computed, the other groups are
            const vdbc::Image img = vdbc::readExr(skip.path() + "/render.exr");
            EXPECT_EQ(img.find("A.minValue"), nullptr) << args;
            EXPECT_NE(img.find("A.nSamples"), nullptr) << args;
            EXPECT_NE(img.find("A.tau1.volDist"), nullptr) << args;
        }
    }
}

TEST(Cli, BrickMbZeroGivesTheSameRenderExrAndBadValuesAreUsageErrors)
{
    // --brick-mb 0 reads the tree instead of the voxel copy: the same file, and summary.json
    // says which was used; a budget below the copy's need is the same as 0
    const std::string args = "render " + kHipip + " --algo regular:recon=cubic --res 24x20 --view-dir 1,0.6,-0.8 -q "
                             "--no-previews";
    TempDir copy, tree, small;
    auto r = runTool(args + " -o " + copy.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    r = runTool(args + " --brick-mb 0 -o " + tree.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    r = runTool(args + " --brick-mb 0.01 -o " + small.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const std::string a = readFile(copy.path() + "/render.exr");
    EXPECT_FALSE(a.empty());
    EXPECT_TRUE(a == readFile(tree.path() + "/render.exr"));
    EXPECT_TRUE(a == readFile(small.path() + "/render.exr"));
    const auto accel = [](const TempDir& d) {
        return nlohmann::json::parse(readFile(d.path() + "/summary.json"))["sides"]["A"]["acceleration"]["bricks"];
    };
    EXPECT_EQ(accel(copy)["storage"], "u8") << accel(copy);
    EXPECT_EQ(accel(tree), "none");
    EXPECT_EQ(accel(small), "none"); // hipip's copy takes 0.3 MB
    EXPECT_EQ(contains(readFile(tree.path() + "/run.ini"), "brick-mb"), "");
    for (const char* bad : {"-1", "nan", "2e9", "lots"}) {
        TempDir out;
        r = runTool(args + " --brick-mb " + bad + " -o " + out.path() + "/out");
        EXPECT_EQ(r.exitCode, 3) << bad << "\n" << r.output;
        EXPECT_EQ(contains(errorMessage(r), std::string(bad) == "lots"
                                                ? "the argument ('lots') for option '--brick-mb' is invalid"
                                                : "--brick-mb must be a size in MB between 0 and 1e9, got "),
                  "")
            << bad;
        EXPECT_FALSE(fs::exists(out.path() + "/out/render.exr")) << bad;
    }
}

TEST(Cli, NoSimdGivesTheSameFiles)
{
    // --no-simd samples one by one: the same render.exr (every metric channel; the hit grids of
    // metrics.vdb are compared in TestSimd.cpp, the file records the options), and run.ini
    // says so
    for (const char* algo : {"regular", "regular:step=1"}) {
        const std::string args = "render " + kHipip + " --algo " + algo + " --res 24x20 --view-dir 1,0.6,-0.8 -q "
                                 "--no-previews";
        TempDir simd, scalar;
        auto r = runTool(args + " -o " + simd.path());
        ASSERT_EQ(r.exitCode, 0) << r.output;
        r = runTool(args + " --no-simd -o " + scalar.path());
        ASSERT_EQ(r.exitCode, 0) << r.output;
        const std::string a = readFile(simd.path() + "/render.exr");
        EXPECT_FALSE(a.empty()) << algo;
        EXPECT_TRUE(a == readFile(scalar.path() + "/render.exr")) << algo;
        EXPECT_EQ(contains(readFile(scalar.path() + "/run.ini"), "no-simd"), "") << algo;
    }
}

TEST(Cli, ThreadsBoundEveryStageOfTheJob)
{
    // runJob with --threads 1: while the job runs, TBB may use one thread in every stage
    // (checked at each progress line, between the stages, with a parallel loop), and the
    // limit ends with the job
    TempDir dir;
    vdbc::Job job;
    job.mode = vdbc::JobMode::Render;
    job.pathA = std::string(VDBC_SOURCE_DIR) + "/volumes/cortex_smoke_fog.vdb";
    job.specA = vdbc::parseAlgorithmSpec("regular");
    job.camera.width = job.camera.height = 16;
    job.outDir = dir.file("out");
    job.writePreviews = false;
    job.render.threads = 1;
    std::vector<size_t> limits, threadsSeen;
    job.log = [&](const std::string&) {
        limits.push_back(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
        std::mutex m;
        std::set<std::thread::id> ids;
        tbb::parallel_for(0, 2000, [&](int) {
            volatile double x = 0.0;
            for (int k = 0; k < 2000; ++k) x = x + std::sqrt(double(k));
            std::lock_guard<std::mutex> lock(m);
            ids.insert(std::this_thread::get_id());
        });
        threadsSeen.push_back(ids.size());
    };
    const size_t before = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
    vdbc::runJob(job);
    ASSERT_GE(limits.size(), 3u);
    for (size_t v : limits) EXPECT_EQ(v, 1u);
    for (size_t n : threadsSeen) EXPECT_EQ(n, 1u);
    EXPECT_EQ(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism), before);
}

TEST(Cli, WritersAtOnceWriteTheFilesOfWritingThemInTurn)
{
    // writeOutputs writes compare.exr, metrics.vdb and the pictures at once on two threads
    // (the EXR on OpenEXR's workers); on one thread its tasks run in turn, the EXR's blocks
    // compressed one after the other. Every file has the same bytes (metrics.vdb but for its
    // random UUID in the first 64 bytes), and the files are listed in the same order
    auto run = [&](const std::string& out, int threads) {
        vdbc::Job job;
        job.mode = vdbc::JobMode::Compare;
        job.pathA = std::string(VDBC_SOURCE_DIR) + "/" + kHipip;
        job.specA = vdbc::parseAlgorithmSpec("regular:step=0.5");
        job.specB = vdbc::parseAlgorithmSpec("cellface");
        job.camera.width = 40;
        job.camera.height = 32;
        job.camera.viewDir = openvdb::Vec3d(1.0, 0.6, -0.8);
        job.outputs.commandLine = "vdb_compare compare (the same text for both runs)";
        job.outDir = out;
        job.render.threads = threads;
        return vdbc::runJob(job);
    };
    TempDir dir;
    const vdbc::Report one = run(dir.file("one"), 1), two = run(dir.file("two"), 2);
    EXPECT_EQ(one.files, two.files);
    size_t compared = 0;
    for (const std::string& f : one.files) {
        // (the summary and the report, which embeds it, name the thread count)
        if (f == "summary.json" || f == "report.html") continue;
        const std::string a = readFile(dir.file("one") + "/" + f), b = readFile(dir.file("two") + "/" + f);
        ASSERT_EQ(a.size(), b.size()) << f;
        ASSERT_GT(a.size(), 64u) << f;
        const size_t from = f == "metrics.vdb" ? 64 : 0;
        EXPECT_TRUE(a.compare(from, std::string::npos, b, from, std::string::npos) == 0) << f;
        ++compared;
    }
    // compare.exr, metrics.vdb and the pictures (two colour images, at least one panel each)
    EXPECT_GT(compared, 10u);
    EXPECT_NE(std::find(one.files.begin(), one.files.end(), "compare.exr"), one.files.end());
    EXPECT_NE(std::find(one.files.begin(), one.files.end(), "metrics.vdb"), one.files.end());
}

// --no-exr, --no-vdb, --no-previews leave their files out (summary.json lists what was
// written) without changing any other file; --exr-compression none stores the same floats
TEST(Cli, OutputFilesCanBeLeftOutAndUncompressedExrHoldsTheSamePixels)
{
    TempDir full, none, noExr, bad;
    const std::string args = "compare " + kHipip + " --b cellface --res 24x20 --threshold 0.1,0.5 -q";
    ASSERT_EQ(runTool(args + " -o " + full.path()).exitCode, 0);
    auto r = runTool(args + " --exr-compression none --no-vdb --no-previews -o " + none.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    r = runTool(args + " --no-exr -o " + noExr.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;

    auto files = [](const std::string& dir) {
        std::vector<std::string> f;
        for (const auto& e : fs::recursive_directory_iterator(dir)) {
            if (e.is_regular_file()) f.push_back(fs::relative(e.path(), dir).string());
        }
        return sorted(f);
    };
    auto summaryOf = [](const std::string& dir) {
        return nlohmann::json::parse(readFile(dir + "/summary.json"));
    };
    EXPECT_EQ(files(none.path()), sorted({"compare.exr", "report.html", "run.ini", "summary.json"}));
    EXPECT_EQ(summaryOf(none.path())["files"],
              nlohmann::json({"compare.exr", "run.ini", "summary.json", "report.html"}));
    {
        Imf::InputFile in((none.path() + "/compare.exr").c_str());
        EXPECT_EQ(in.header().compression(), Imf::NO_COMPRESSION);
        Imf::InputFile zip((full.path() + "/compare.exr").c_str());
        EXPECT_EQ(zip.header().compression(), Imf::ZIP_COMPRESSION);
    }
    const vdbc::Image fullImg = vdbc::readExr(full.path() + "/compare.exr");
    const vdbc::Image noneImg = vdbc::readExr(none.path() + "/compare.exr");
    EXPECT_EQ(layeredChannelNames(noneImg), layeredChannelNames(fullImg));
    EXPECT_EQ(sameBits(noneImg, fullImg), "");
    // The statistics do not depend on which files are written
    for (const char* key : {"sides", "difference"}) {
        EXPECT_EQ(summaryOf(none.path())[key], summaryOf(full.path())[key]) << key;
        EXPECT_EQ(summaryOf(noExr.path())[key], summaryOf(full.path())[key]) << key;
    }
    EXPECT_NE(readFile(none.path() + "/run.ini").find("no-vdb = true\n"), std::string::npos);
    EXPECT_NE(readFile(none.path() + "/run.ini").find("exr-compression = none\n"), std::string::npos);

    // Without the EXR: metrics.vdb has every grid, hit grids included, with the same voxels
    EXPECT_FALSE(fs::exists(noExr.path() + "/compare.exr"));
    EXPECT_TRUE(fs::exists(noExr.path() + "/preview/A.png"));
    const std::vector<std::string> grids = gridNames(full.path() + "/metrics.vdb");
    EXPECT_EQ(gridNames(noExr.path() + "/metrics.vdb"), grids);
    for (const char* g : {"A_tau0_hits", "B_tau1_hits", "diff_tau1_hits"}) {
        EXPECT_EQ(sameGrid(full.path() + "/metrics.vdb", noExr.path() + "/metrics.vdb", g), "");
    }
    EXPECT_NE(std::find(grids.begin(), grids.end(), "A_tau1_hits"), grids.end());

    r = runTool(args + " --exr-compression piz -o " + bad.path());
    EXPECT_EQ(r.exitCode, 3) << r.output;
    EXPECT_EQ(contains(errorMessage(r), "--exr-compression 'piz' is invalid (did you mean 'zip'?); valid choices: zip, none"), "");
    EXPECT_FALSE(fs::exists(bad.path() + "/summary.json"));
}
