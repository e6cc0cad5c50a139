// The gate engine (lib/vdbc/compare/Gates.h): counts, percent, worst element and verdict on
// small hand-made arrays whose expected values are worked out in the comments.
#include <vdbc/compare/Gates.h>
#include <vdbc/core/Exceptions.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

using namespace vdbc;

namespace {

const float kNaN = std::numeric_limits<float>::quiet_NaN();
const float kInf = std::numeric_limits<float>::infinity();

Gate above(double threshold, double percent = 0.0, uint64_t allowed = 0)
{
    Gate g;
    g.name = "m";
    g.text = "m>" + std::to_string(threshold);
    g.threshold = threshold;
    g.percent = percent;
    g.allowed = allowed;
    return g;
}

/// A two-sided single-channel field over @a a and @a b (d computed as b - a)
GateField twoSided(const std::vector<float>& a, const std::vector<float>& b, int width = 0)
{
    GateField f;
    f.count = a.size();
    f.width = width;
    f.channels.push_back({"m", a.data(), b.data(), nullptr});
    return f;
}

GateField oneSided(const std::vector<float>& v)
{
    GateField f;
    f.count = v.size();
    f.channels.push_back({"m", nullptr, v.data(), nullptr});
    return f;
}

/// @a n elements of which the first @a over have |B - A| = 1, the rest 0
struct Counted
{
    std::vector<float> a, b;
    Counted(size_t n, size_t over) : a(n, 0.0f), b(n, 0.0f)
    {
        for (size_t i = 0; i < over; ++i) b[i] = 1.0f;
    }
    GateField field() const { return twoSided(a, b); }
};

} // namespace

TEST(Gates, ExactlyAtTheThresholdIsNotOverOneAboveIs)
{
    // |B - A| = 0, 2, 2, 3: only the 3 exceeds 2
    const std::vector<float> a = {1, 1, 3, 0}, b = {1, 3, 1, 3};
    const GateResult r = evaluateGate(above(2.0), twoSided(a, b));
    EXPECT_EQ(r.count, 4u);
    EXPECT_EQ(r.defined, 4u);
    EXPECT_EQ(r.over, 1u);
    EXPECT_DOUBLE_EQ(r.percent, 25.0);
    EXPECT_EQ(r.worstIndex, 3);
    EXPECT_DOUBLE_EQ(r.worst, 3.0);
    EXPECT_EQ(r.result, GateLevel::Failure);
    // at 3 nothing is over
    EXPECT_EQ(evaluateGate(above(3.0), twoSided(a, b)).over, 0u);
    EXPECT_EQ(evaluateGate(above(3.0), twoSided(a, b)).result, GateLevel::Pass);
}

TEST(Gates, PercentExactlyPDoesNotTripOneMoreDoes)
{
    // 5 % of 200 is 10 pixels: 10 over passes, 11 over fails
    EXPECT_EQ(evaluateGate(above(0.5, 5.0), Counted(200, 10).field()).result, GateLevel::Pass);
    const GateResult r = evaluateGate(above(0.5, 5.0), Counted(200, 11).field());
    EXPECT_EQ(r.result, GateLevel::Failure);
    EXPECT_TRUE(r.countTripped);
    EXPECT_DOUBLE_EQ(r.percent, 5.5);
    // a percent that is not a binary fraction: 0.1 % of 1000 is 1 pixel
    EXPECT_EQ(evaluateGate(above(0.5, 0.1), Counted(1000, 1).field()).result, GateLevel::Pass);
    EXPECT_EQ(evaluateGate(above(0.5, 0.1), Counted(1000, 2).field()).result, GateLevel::Failure);
    // percent 0: one pixel over trips
    EXPECT_EQ(evaluateGate(above(0.5), Counted(1000, 1).field()).result, GateLevel::Failure);
    EXPECT_EQ(evaluateGate(above(0.5), Counted(1000, 0).field()).result, GateLevel::Pass);
}

TEST(Gates, AllowedFailuresAndPercentMustBothBeExceeded)
{
    // 11 of 200 over: percent 5 (10 pixels) is exceeded; 11 allowed holds it, 10 allowed not
    EXPECT_EQ(evaluateGate(above(0.5, 5.0, 11), Counted(200, 11).field()).result, GateLevel::Pass);
    EXPECT_EQ(evaluateGate(above(0.5, 5.0, 10), Counted(200, 11).field()).result, GateLevel::Failure);
    // allowed exceeded but the percent not (20 % of 200 = 40)
    EXPECT_EQ(evaluateGate(above(0.5, 20.0, 3), Counted(200, 11).field()).result, GateLevel::Pass);
}

TEST(Gates, HardLimitTripsWhateverThePercent)
{
    // one pixel of 100 differs by 0.3: under 50 % by count, over a hard limit of 0.25
    std::vector<float> a(100, 0.0f), b(100, 0.0f);
    b[42] = 0.3f;
    Gate g = above(0.1, 50.0);
    g.hard = 0.25;
    GateResult r = evaluateGate(g, twoSided(a, b));
    EXPECT_FALSE(r.countTripped);
    EXPECT_TRUE(r.hardTripped);
    EXPECT_EQ(r.result, GateLevel::Failure);
    // exactly at the hard limit does not trip
    g.hard = double(0.3f);
    EXPECT_EQ(evaluateGate(g, twoSided(a, b)).result, GateLevel::Pass);
}

TEST(Gates, RelativeThresholdMustAlsoBeExceeded)
{
    // A = 1, B = 1.5: f = 0.5, mean(|A|, |B|) = 1.25, relative 0.4
    const std::vector<float> a = {1.0f}, b = {1.5f};
    Gate g = above(0.1);
    g.relative = 0.5;
    EXPECT_EQ(evaluateGate(g, twoSided(a, b)).over, 0u);
    g.relative = 0.3;
    EXPECT_EQ(evaluateGate(g, twoSided(a, b)).over, 1u);
    // the absolute threshold still applies: 0.5 is not over 0.6 whatever the relative one
    g.threshold = 0.6;
    EXPECT_EQ(evaluateGate(g, twoSided(a, b)).over, 0u);
}

TEST(Gates, OneSideOnlyIsOverNeitherSideHasNoValue)
{
    // pixel 0: both NaN (no value); 1: A only; 2: B only; 3: |d| = 1; 4: +inf both sides
    const std::vector<float> a = {kNaN, 5.0f, kNaN, 2.0f, kInf}, b = {kNaN, kNaN, 7.0f, 3.0f, kInf};
    const GateResult r = evaluateGate(above(1e9), twoSided(a, b));
    EXPECT_EQ(r.defined, 4u);
    EXPECT_EQ(r.oneSided, 2u);
    EXPECT_EQ(r.over, 2u); // the one-sided ones, whatever the threshold
    EXPECT_FALSE(r.hardTripped); // infinite hard limit
    // worst: the largest finite value, 1 at pixel 3 (inf - inf matches: 0)
    EXPECT_DOUBLE_EQ(r.worst, 1.0);
    EXPECT_EQ(r.worstIndex, 3);
    EXPECT_EQ(r.finite, 2u);
    EXPECT_DOUBLE_EQ(r.mean, 0.5);
    Gate g = above(1e9);
    g.hard = 1e30;
    EXPECT_TRUE(evaluateGate(g, twoSided(a, b)).hardTripped);
}

TEST(Gates, OneSidedValuesFromBelow)
{
    // a correlation gate <0.95: 0.94 is under, 0.95 is not, NaN has no value
    const std::vector<float> v = {0.99f, 0.95f, 0.94f, kNaN, 0.97f};
    Gate g = above(double(0.95f));
    g.op = GateOp::Below;
    const GateResult r = evaluateGate(g, oneSided(v));
    EXPECT_EQ(r.defined, 4u);
    EXPECT_EQ(r.over, 1u);
    EXPECT_EQ(r.worstIndex, 2);
    EXPECT_DOUBLE_EQ(r.worst, double(0.94f));
    EXPECT_DOUBLE_EQ(r.min, double(0.94f));
    EXPECT_DOUBLE_EQ(r.max, double(0.99f));
    EXPECT_DOUBLE_EQ(r.percent, 20.0); // of all 5 elements
    // from above, 0.97 and 0.99 exceed 0.95; worst 0.99 at 0
    const GateResult up = evaluateGate(above(double(0.95f)), oneSided(v));
    EXPECT_EQ(up.over, 2u);
    EXPECT_EQ(up.worstIndex, 0);
}

TEST(Gates, AAgainstAPassesEveryGateAtZero)
{
    std::vector<float> a = {0.0f, 1.0f, -3.5f, kNaN, kInf, 1e30f, 1e-30f};
    for (int g = 0; g < 3; ++g) {
        Gate gate = above(0.0);
        gate.level = GateLevel::Warning;
        if (g == 1) gate.hard = 0.0;
        if (g == 2) gate.relative = 0.0;
        const GateResult r = evaluateGate(gate, twoSided(a, a));
        EXPECT_EQ(r.over, 0u);
        EXPECT_EQ(r.result, GateLevel::Pass);
        EXPECT_DOUBLE_EQ(r.worst, 0.0);
    }
    EXPECT_EQ(overallLevel({evaluateGate(above(0.0), twoSided(a, a))}), GateLevel::Pass);
}

TEST(Gates, ChannelsOfAPixelCountOnceWorstNamesPixelAndChannel)
{
    // 3x2 image, channels R and G; pixel (1, 1) = index 4 is over in both, (2, 0) in G only
    std::vector<float> ra(6, 0.0f), rb(6, 0.0f), ga(6, 0.0f), gb(6, 0.0f);
    rb[4] = 0.2f;
    gb[4] = 0.1f;
    gb[2] = 0.5f;
    GateField f;
    f.count = 6;
    f.width = 3;
    f.channels = {{"R", ra.data(), rb.data(), nullptr}, {"G", ga.data(), gb.data(), nullptr}};
    Gate g = above(0.05);
    g.name = "image";
    const GateResult r = evaluateGate(g, f);
    EXPECT_EQ(r.over, 2u);
    EXPECT_EQ(r.worstX, 2);
    EXPECT_EQ(r.worstY, 0);
    EXPECT_EQ(r.worstChannel, "G");
    EXPECT_DOUBLE_EQ(r.worst, double(0.5f));
    // per-pixel values 0, 0, 0.5, 0, 0.2, 0: their mean
    EXPECT_DOUBLE_EQ(r.mean, (double(0.5f) + double(0.2f)) / 6.0);
    EXPECT_NE(r.reason().find("at (2, 0) G"), std::string::npos) << r.reason();
}

TEST(Gates, StoredDifferenceIsTheOneRead)
{
    // d given: its values are gated (the EXR's diff channel), not b - a recomputed
    const std::vector<float> a = {0.0f, 0.0f}, b = {0.0f, 0.0f}, d = {0.0f, -4.0f};
    GateField f = twoSided(a, b);
    f.channels[0].d = d.data();
    const GateResult r = evaluateGate(above(1.0), f);
    EXPECT_EQ(r.over, 1u);
    EXPECT_DOUBLE_EQ(r.worst, 4.0);
}

TEST(Gates, VerdictLine)
{
    EXPECT_EQ(verdictLine({}), "PASS (no gates)");
    const GateResult pass = evaluateGate(above(0.5), Counted(10, 0).field());
    EXPECT_EQ(verdictLine({pass}), "PASS (1 gate)");
    Gate warn = above(0.5);
    warn.level = GateLevel::Warning;
    warn.text = "w";
    const GateResult warned = evaluateGate(warn, Counted(10, 3).field());
    EXPECT_EQ(verdictLine({pass, warned}).rfind("WARNING: w: 3 elements (30%) over 0.5", 0), 0u)
        << verdictLine({pass, warned});
    Gate fail = above(0.5);
    fail.text = "f";
    const GateResult failed = evaluateGate(fail, Counted(10, 2).field());
    EXPECT_EQ(overallLevel({pass, warned, failed}), GateLevel::Failure);
    const std::string line = verdictLine({pass, warned, failed});
    EXPECT_EQ(line.rfind("FAILURE: f: 2 elements (20%) over 0.5, worst 1 at 0", 0), 0u) << line;
    EXPECT_EQ(line.find("w:"), std::string::npos) << line; // only the failing gates' reasons
}

TEST(Gates, ParseMetricGate)
{
    Gate g = parseMetricGate("tau0.volDist>2", GateLevel::Failure, "--fail-metric");
    EXPECT_EQ(g.name, "tau0.volDist");
    EXPECT_EQ(g.op, GateOp::Above);
    EXPECT_DOUBLE_EQ(g.threshold, 2.0);
    EXPECT_DOUBLE_EQ(g.percent, 0.0);
    g = parseMetricGate("nSamples>10@5%", GateLevel::Warning, "--warn-metric");
    EXPECT_EQ(g.name, "nSamples");
    EXPECT_DOUBLE_EQ(g.threshold, 10.0);
    EXPECT_DOUBLE_EQ(g.percent, 5.0);
    EXPECT_EQ(g.level, GateLevel::Warning);
    g = parseMetricGate("vec.corr.data.index<0.95", GateLevel::Failure, "--fail-metric");
    EXPECT_EQ(g.name, "vec.corr.data.index");
    EXPECT_EQ(g.op, GateOp::Below);
    EXPECT_DOUBLE_EQ(g.threshold, 0.95);
    for (const char* bad : {"tau0>", ">2", "x>2@5", "x>2@101%", "x>abc", "x 2", "x>2@-1%",
                            "x>inf", "x> 2", "x>2@%"}) {
        EXPECT_THROW(parseMetricGate(bad, GateLevel::Failure, "--fail-metric"), UsageError) << bad;
    }
    try {
        parseMetricGate("x>2@101%", GateLevel::Failure, "--fail-metric");
    } catch (const UsageError& e) {
        EXPECT_NE(std::string(e.what()).find("--fail-metric 'x>2@101%'"), std::string::npos) << e.what();
    }
}

TEST(Gates, UnknownNamesListTheValidOnes)
{
    const Gate g = parseMetricGate("tau9.volDist>2", GateLevel::Failure, "--fail-metric");
    EXPECT_NO_THROW(checkGateNames({}, {"nSamples"}, "--fail-metric"));
    try {
        checkGateNames({g}, {"nSamples", "tau0.volDist"}, "--fail-metric");
        FAIL() << "no error";
    } catch (const UsageError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("unknown metric 'tau9.volDist'"), std::string::npos) << m;
        EXPECT_NE(m.find("nSamples, tau0.volDist"), std::string::npos) << m;
    }
}

TEST(Gates, ImageGateOptions)
{
    ImageGateOptions o;
    EXPECT_TRUE(o.gates().empty());
    o.enabled = true;
    std::vector<Gate> g = o.gates();
    ASSERT_EQ(g.size(), 2u);
    EXPECT_EQ(g[0].level, GateLevel::Failure);
    EXPECT_EQ(g[1].level, GateLevel::Warning);
    EXPECT_DOUBLE_EQ(g[0].threshold, 1e-6); // idiff's default
    EXPECT_DOUBLE_EQ(g[1].threshold, 1e-6);
    o.fail = 0.05;
    o.failPercent = 1.0;
    o.allowFailures = 7;
    o.hardFail = 0.25;
    g = o.gates();
    EXPECT_EQ(g[0].text, "image --fail 0.05 --failpercent 1 --hardfail 0.25 --allow-failures 7");
    EXPECT_EQ(g[0].allowed, 7u);
    EXPECT_EQ(g[1].allowed, 0u); // allow-failures is the failure gate's only
    o.failPercent = 100.5;
    EXPECT_THROW(o.gates(), UsageError);
    o.failPercent = 1.0;
    o.warn = -1.0;
    EXPECT_THROW(o.gates(), UsageError);
}
