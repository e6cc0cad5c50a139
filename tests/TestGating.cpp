// Gates through the tool: every documented exit code, the verdict line, --json, and a gate's
// counts, worst pixel and world position against values recounted here from compare.exr.
#include "support/Run.h"
#include "support/TempDir.h"

#include <vdbc/io/ExrIO.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <string>

using vdbc::test::readFile;
using vdbc::test::runTool;
using vdbc::test::TempDir;

namespace {

const std::string kHipip = "volumes/hipip_ironProt_64x64x64_uint8.nhdr";
const std::string kPair = "compare " + kHipip + " --a regular:step=0.5 --b cellface --res 24x20 "
                          "--view-dir 1,0.6,-0.8 --no-previews --no-vdb";

std::string lastLine(const std::string& out)
{
    std::string s = out;
    while (!s.empty() && s.back() == '\n') s.pop_back();
    const size_t nl = s.rfind('\n');
    return nl == std::string::npos ? s : s.substr(nl + 1);
}

/// The tool's stdout alone (stderr dropped): `ARGS 2>/dev/null` inside a shell whose stderr
/// runTool joins to stdout
vdbc::test::RunResult stdoutOf(const std::string& args, const std::string& env = "")
{
    const std::string inner = "'" + std::string(VDBC_TOOL_PATH) + "' " + args + " 2>/dev/null";
    std::string quoted;
    for (char c : inner) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
    const std::string shell = "sh -c '" + quoted + "'";
    const std::string cmd = std::string("cd '") + VDBC_SOURCE_DIR + "' && " +
                            (env.empty() ? "" : "env " + env + " ") + shell;
    vdbc::test::RunResult r;
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) return r;
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
    const int status = ::pclose(p);
    r.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

} // namespace

TEST(Gating, EveryExitCode)
{
    TempDir dir;
    const std::string o = " -o " + dir.path() + "/o";
    struct Case
    {
        std::string args;
        int code;
        std::string text; ///< in stdout's last line (0-2) or in the message (3-6)
        std::string env;
    };
    const std::vector<Case> cases = {
        {kPair + o, 0, "PASS (no gates)", ""},
        {kPair + " --warn-metric 'nSamples>0'" + o, 1, "WARNING: nSamples>0: ", ""},
        {kPair + " --fail 0" + o, 2, "FAILURE: image --fail 0: ", ""},
        {kPair + " --bogus 1" + o, 3, "usage error: ", ""},
        {kPair + " --fail-metric 'tau9.volDist>1'" + o, 3,
         "--fail-metric 'tau9.volDist>1': unknown metric 'tau9.volDist'; the metrics of this run: R, G, B, A, nSamples", ""},
        {kPair + " --failpercent 150" + o, 3, "--failpercent 150 must lie in [0, 100]", ""},
        {"compare volumes/nope.vdb --b cellface" + o, 4, "input error: ", ""},
        {kPair + " -o /proc/forbidden", 5, "output error: ", ""},
        {kPair + o, 6, "internal error: VDBC_TEST_INTERNAL_ERROR", "VDBC_TEST_INTERNAL_ERROR=1"},
    };
    for (const Case& c : cases) {
        const auto r = runTool(c.args, c.env);
        EXPECT_EQ(r.exitCode, c.code) << c.args << "\n" << r.output;
        if (c.code <= 2) {
            EXPECT_EQ(lastLine(stdoutOf(c.args, c.env).output).rfind(c.text, 0), 0u)
                << c.args << "\n" << r.output;
        } else {
            EXPECT_NE(r.output.find(c.text), std::string::npos) << c.args << "\n" << r.output;
        }
    }
}

TEST(Gating, AAgainstAPassesEveryGateAtZero)
{
    TempDir dir;
    const auto r = stdoutOf("compare " + kHipip + " --a regular --b regular --res 16x16 "
                            "--threshold 0.11,0.5 --no-previews --fail 0 --warn 0 --hardfail 0 "
                            "--hardwarn 0 --fail-metric 'nSamples>0' --fail-metric "
                            "'tau0.volDist>0' --warn-metric 'tau1.eyeDist>0' -o " + dir.path());
    EXPECT_EQ(r.exitCode, 0) << r.output;
    EXPECT_EQ(lastLine(r.output), "PASS (5 gates)");
}

TEST(Gating, KnownPairCountsAndWorstPixelFromTheExr)
{
    TempDir dir;
    const auto r = stdoutOf(kPair + " --json --fail-metric 'tau0.volDist>2@1%' "
                                    "--warn-metric 'nSamples>5' -o " + dir.path());
    const auto s = nlohmann::json::parse(r.output); // --json: stdout is the summary alone
    EXPECT_EQ(s, nlohmann::json::parse(readFile(dir.path() + "/summary.json")));
    const vdbc::Image exr = vdbc::readExr(dir.path() + "/compare.exr");
    const float* a = exr.find("A.tau0.volDist")->data.data();
    const float* b = exr.find("B.tau0.volDist")->data.data();
    const float* d = exr.find("diff.tau0.volDist")->data.data();
    const float* eyeA = exr.find("A.tau0.eyeDist")->data.data();
    // recount: over 2 or on one side only; worst = largest finite |diff|, first in scan order
    size_t over = 0, oneSided = 0, worst = 0;
    double worstValue = -1.0;
    for (size_t p = 0; p < exr.pixelCount(); ++p) {
        if (std::isnan(a[p]) != std::isnan(b[p])) {
            ++over;
            ++oneSided;
        } else if (!std::isnan(d[p])) {
            if (std::abs(d[p]) > 2.0f) ++over;
            if (std::abs(double(d[p])) > worstValue) worstValue = std::abs(double(d[p])), worst = p;
        }
    }
    const auto& g = s["gates"]["gates"][0];
    ASSERT_EQ(g["text"], "tau0.volDist>2@1%");
    EXPECT_EQ(g["over"].get<size_t>(), over);
    EXPECT_EQ(g["oneSided"].get<size_t>(), oneSided);
    EXPECT_DOUBLE_EQ(g["percent"].get<double>(), 100.0 * double(over) / 480.0);
    EXPECT_DOUBLE_EQ(g["worst"]["value"].get<double>(), worstValue);
    const int x = int(worst % 24), y = int(worst / 24);
    EXPECT_EQ(g["worst"]["pixel"], nlohmann::json::array({x, y}));
    // the pair differs (cell faces against half-voxel steps): the gate must have work to do
    ASSERT_GT(over, 0u);
    const int expected = over * 100 > 480 ? 2 : (s["gates"]["gates"][1]["over"].get<int>() > 0 ? 1 : 0);
    EXPECT_EQ(r.exitCode, expected);
    EXPECT_EQ(s["gates"]["exitCode"].get<int>(), expected);
    EXPECT_EQ(s["exitCode"].get<int>(), expected);
    // world position of the worst ray's tau point: the orthographic ray through the pixel's
    // centre (Camera.h), from the camera in the summary, at A's eye distance
    const auto& cam = s["effective"]["camera"];
    const double hw = cam["halfWidth"].get<double>(), hh = hw * 20.0 / 24.0;
    const double u = ((x + 0.5) / 24.0 * 2.0 - 1.0) * hw, v = (1.0 - (y + 0.5) / 20.0 * 2.0) * hh;
    for (int k = 0; k < 3; ++k) {
        const double expect = cam["eye"][k].get<double>() + u * cam["right"][k].get<double>() +
                              v * cam["up"][k].get<double>() +
                              double(eyeA[worst]) * cam["forward"][k].get<double>();
        EXPECT_NEAR(g["worst"]["worldA"][k].get<double>(), expect, 1e-9) << k;
    }
}

TEST(Gating, FailAboveIsAnAliasOfFail)
{
    TempDir dir;
    // 0: every differing pixel fails; 1: nothing is over, and no warning (--warn set to 1 too)
    EXPECT_EQ(runTool(kPair + " -q --fail-above 0 -o " + dir.path()).exitCode, 2);
    EXPECT_EQ(runTool(kPair + " -q --fail-above 1 -o " + dir.path()).exitCode, 0);
    const std::string ini = readFile(dir.path() + "/run.ini");
    EXPECT_NE(ini.find("fail = 1\n"), std::string::npos) << ini;
    EXPECT_NE(ini.find("warn = 1\n"), std::string::npos) << ini;
    // --fail alone keeps idiff's warning threshold of 1e-6: the differing pair warns
    EXPECT_EQ(runTool(kPair + " -q --fail 1 -o " + dir.path()).exitCode, 1);
    const auto both = runTool(kPair + " --fail 1 --fail-above 1 -o " + dir.path());
    EXPECT_EQ(both.exitCode, 3);
    EXPECT_NE(both.output.find("alias of --fail"), std::string::npos) << both.output;
}

TEST(Gating, ConfigRepeatsTheGates)
{
    TempDir one, two;
    const auto r = runTool(kPair + " -q --fail-metric 'tau0.volDist>2@1%' --warn-metric "
                                   "'nSamples>5' --failpercent 2 -o " + one.path());
    const auto again = runTool("compare --config " + one.path() + "/run.ini -q -o " + two.path());
    EXPECT_EQ(again.exitCode, r.exitCode) << again.output;
    const auto s1 = nlohmann::json::parse(readFile(one.path() + "/summary.json"));
    const auto s2 = nlohmann::json::parse(readFile(two.path() + "/summary.json"));
    EXPECT_EQ(s1["gates"], s2["gates"]);
}
