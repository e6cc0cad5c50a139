// The probe and colour-threshold commands end to end: `probe` at a pixel gives the counts and
// tau distances that `compare`'s EXR holds there; colour thresholds on the command line;
// report.html beside the outputs.
#include "support/Run.h"
#include "support/TempDir.h"

#include <vdbc/io/ExrIO.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

using vdbc::test::readFile;
using vdbc::test::runTool;
using vdbc::test::TempDir;
namespace fs = std::filesystem;

namespace {

const std::string kHipip = "volumes/hipip_ironProt_64x64x64_uint8.nhdr";
const std::string kOptions = " --a regular:step=0.5 --b cellface --res 24x20 --view-dir 1,0.6,-0.8"
                             " --threshold 0.11,0.6 --threshold lum:0.05 --exr-float -q";

float at(const vdbc::Image& img, const std::string& name, int x, int y)
{
    const vdbc::Channel* c = img.find(name);
    EXPECT_NE(c, nullptr) << name;
    return c ? c->data[size_t(y) * size_t(img.width) + size_t(x)] : NAN;
}

/// A JSON number (or null: NaN) as the float the EXR stores.
float asFloat(const nlohmann::json& v) { return v.is_null() ? NAN : float(v.get<double>()); }

bool same(float a, float b) { return a == b || (std::isnan(a) && std::isnan(b)); }

} // namespace

TEST(ProbeCli, CountsAndTauDistancesEqualTheCompareRun)
{
    TempDir dir;
    const auto c = runTool("compare " + kHipip + kOptions + " -o " + dir.path() + "/cmp");
    ASSERT_EQ(c.exitCode, 0) << c.output;
    const vdbc::Image exr = vdbc::readExr(dir.path() + "/cmp/compare.exr");
    int inside = 0;
    for (const auto& px : std::vector<std::pair<int, int>>{{12, 10}, {7, 6}, {15, 12}, {0, 0}, {20, 3}}) {
        const std::string out = dir.path() + "/p" + std::to_string(px.first) + "_" + std::to_string(px.second);
        const auto p = runTool("probe " + kHipip + kOptions + " --pixel " + std::to_string(px.first) +
                               "," + std::to_string(px.second) + " -o " + out);
        ASSERT_EQ(p.exitCode, 0) << p.output;
        const nlohmann::json j = nlohmann::json::parse(readFile(out + "/probe.json"));
        std::ifstream csv(out + "/probe.csv");
        std::map<std::string, size_t> lines;
        std::string line;
        std::getline(csv, line);
        while (std::getline(csv, line)) ++lines[line.substr(0, line.find(','))];
        for (const char* side : {"A", "B"}) {
            SCOPED_TRACE(std::string(side) + " pixel " + std::to_string(px.first) + "," +
                         std::to_string(px.second));
            const nlohmann::json& s = j["sides"][side];
            const std::string pre = std::string(side) + ".";
            const int x = px.first, y = px.second;
            EXPECT_EQ(float(s["nSamples"].get<int>()), at(exr, pre + "nSamples", x, y));
            EXPECT_EQ(lines[side], size_t(s["nSamples"].get<int>()));
            EXPECT_TRUE(same(asFloat(s["entryDist"]), at(exr, pre + "entryDist", x, y)));
            EXPECT_TRUE(same(asFloat(s["exitDist"]), at(exr, pre + "exitDist", x, y)));
            EXPECT_EQ(float(s["color"][3].get<double>()), at(exr, pre + "A", x, y));
            ASSERT_EQ(s["tau"].size(), 3u);
            for (int i = 0; i < 3; ++i) {
                const std::string t = pre + "tau" + std::to_string(i) + ".";
                const nlohmann::json& tj = s["tau"][size_t(i)];
                EXPECT_EQ(tj["reached"].get<bool>() ? 1.0f : 0.0f, at(exr, t + "reached", x, y));
                EXPECT_TRUE(same(asFloat(tj["eyeDist"]), at(exr, t + "eyeDist", x, y))) << i;
                EXPECT_TRUE(same(asFloat(tj["volDist"]), at(exr, t + "volDist", x, y))) << i;
                EXPECT_TRUE(same(asFloat(tj["samples"]), at(exr, t + "samples", x, y))) << i;
            }
            inside += s["hit"].get<bool>() && s["tau"][2]["reached"].get<bool>();
        }
        EXPECT_EQ(j["thresholds"], nlohmann::json({"0.11", "0.6", "lum:0.05"}));
    }
    EXPECT_GE(inside, 4); // most probed rays reach every threshold: the comparison bites
}

TEST(ProbeCli, ColourThresholdsAreRecordedAndBadOnesNamed)
{
    TempDir dir;
    const auto c = runTool("compare " + kHipip + kOptions + " -o " + dir.path());
    ASSERT_EQ(c.exitCode, 0) << c.output;
    const nlohmann::json s = nlohmann::json::parse(readFile(dir.path() + "/summary.json"));
    EXPECT_EQ(s["effective"]["thresholdSpecs"], nlohmann::json({"0.11", "0.6", "lum:0.05"}));
    vdbc::StringAttributes attrs;
    vdbc::readExr(dir.path() + "/compare.exr", &attrs);
    bool found = false;
    for (const auto& kv : attrs) found = found || (kv.first == "vdbc.tau2" && kv.second == "lum:0.05");
    EXPECT_TRUE(found);
    EXPECT_NE(readFile(dir.path() + "/run.ini").find("threshold = lum:0.05"), std::string::npos);
    // The run.ini repeats it
    const auto again = runTool("compare --config " + dir.path() + "/run.ini -q -o " + dir.path() + "/again");
    EXPECT_EQ(again.exitCode, 0) << again.output;
    const vdbc::Image first = vdbc::readExr(dir.path() + "/compare.exr");
    const vdbc::Image second = vdbc::readExr(dir.path() + "/again/compare.exr");
    ASSERT_EQ(first.channels.size(), second.channels.size());
    for (size_t i = 0; i < first.channels.size(); ++i) {
        EXPECT_EQ(first.channels[i].name, second.channels[i].name);
        EXPECT_EQ(0, std::memcmp(first.channels[i].data.data(), second.channels[i].data.data(),
                                 first.channels[i].data.size() * sizeof(float)))
            << first.channels[i].name;
    }
    // A plain opacity run has no thresholdSpecs
    const auto plain = runTool("compare " + kHipip + " --b cellface --res 8x8 -q -o " + dir.path() + "/plain");
    ASSERT_EQ(plain.exitCode, 0) << plain.output;
    EXPECT_FALSE(nlohmann::json::parse(readFile(dir.path() + "/plain/summary.json"))["effective"].contains("thresholdSpecs"));
    const auto bad = runTool("compare " + kHipip + " --b cellface --threshold luma:0.3 -o " + dir.path() + "/bad");
    EXPECT_EQ(bad.exitCode, 3);
    EXPECT_NE(bad.output.find("unknown quantity 'luma'"), std::string::npos) << bad.output;
}

TEST(ProbeCli, BadPixelsAndOneSide)
{
    TempDir dir;
    auto r = runTool("probe " + kHipip + " --b cellface --res 8x8 --pixel 8,0 -o " + dir.path());
    EXPECT_EQ(r.exitCode, 3);
    EXPECT_NE(r.output.find("x must lie in 0..7"), std::string::npos) << r.output;
    r = runTool("probe " + kHipip + " --b cellface --res 8x8 --pixel 1.5,2 -o " + dir.path());
    EXPECT_EQ(r.exitCode, 3);
    EXPECT_NE(r.output.find("whole numbers"), std::string::npos) << r.output;
    r = runTool("probe " + kHipip + " --b cellface -o " + dir.path());
    EXPECT_EQ(r.exitCode, 3);
    EXPECT_NE(r.output.find("--pixel X,Y"), std::string::npos) << r.output;
    // One volume without --b: side A alone
    r = runTool("probe " + kHipip + " --res 8x8 --pixel 4,4 -q -o " + dir.path() + "/one");
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const nlohmann::json j = nlohmann::json::parse(readFile(dir.path() + "/one/probe.json"));
    EXPECT_EQ(j["sides"].size(), 1u);
    EXPECT_TRUE(j["sides"]["A"]["hit"].get<bool>());
}

TEST(ReportCli, ReportHtmlIsWrittenAndListed)
{
    TempDir dir;
    const auto r = runTool("compare " + kHipip + " --b cellface --res 16x12 -q -o " + dir.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const std::string html = readFile(dir.path() + "/report.html");
    EXPECT_NE(html.find("<h2>Statistics</h2>"), std::string::npos);
    EXPECT_NE(html.find("id=\"vdbc-meta\""), std::string::npos);
    const nlohmann::json s = nlohmann::json::parse(readFile(dir.path() + "/summary.json"));
    bool listed = false;
    for (const auto& f : s["files"]) listed = listed || f == "report.html";
    EXPECT_TRUE(listed);
    const auto none = runTool("compare " + kHipip + " --b cellface --res 16x12 --no-report -q -o " +
                              dir.path() + "/none");
    ASSERT_EQ(none.exitCode, 0) << none.output;
    EXPECT_FALSE(fs::exists(dir.path() + "/none/report.html"));
}
