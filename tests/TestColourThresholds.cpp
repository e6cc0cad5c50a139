// Colour thresholds (ThresholdQuantity): the distance at which the accumulated luminance or a
// colour channel reaches tau, against the closed form of a homogeneous medium, for every
// algorithm family and both directions; their parsing.
#include "support/SideChannels.h"
#include "support/Scenes.h"

#include <vdbc/core/Exceptions.h>
#include <vdbc/integrate/Compositing.h>
#include <vdbc/integrate/ThresholdSpec.h>
#include <vdbc/render/Render.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace vdbc;

namespace {

// Colour (0.2, 0.6, 0.9) and opacity 0.5 at u = 1, linear from 0: value 0.6 classifies to
// c = (0.12, 0.36, 0.54), a = 0.3 per unit
TransferFunction tintedTf()
{
    return TransferFunction({{0.0f, {0, 0, 0, 0}}, {1.0f, {0.2f, 0.6f, 0.9f, 0.5f}}}, "tinted");
}

struct Threshold
{
    ThresholdQuantity q;
    double tau;
};

RenderSettings settingsWith(const std::vector<Threshold>& taus)
{
    RenderSettings s = vdbc::test::linearSettings({});
    for (const Threshold& t : taus) {
        s.integrator.thresholds.push_back(t.tau);
        s.integrator.thresholdQuantities.push_back(t.q);
    }
    return s;
}

float at(const SideResult& r, const std::string& name, int x, int y) { return vdbc::test::sideAt(r, name, x, y); }

} // namespace

TEST(ColourThresholds, HomogeneousMediumMatchesTheClosedForm)
{
    // In a medium of constant colour c and opacity a per unit, the premultiplied colour is
    // C(d) = c A(d) with A(d) = 1 - (1 - a)^d, so q = w . C reaches tau at
    // A = tau / (w . c): d = ln(1 - tau / (w . c)) / ln(1 - a). The ray crosses L = 8 units.
    const int n = 9;
    const Volume vol = test::constantBox(n, 0.6f);
    const Camera cam = test::downZ(n);
    const double a = 0.3, r = 0.12, g = 0.36, b = 0.54;
    const double lum = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    const std::vector<Threshold> taus = {{ThresholdQuantity::Luminance, 0.2},
                                         {ThresholdQuantity::Red, 0.05},
                                         {ThresholdQuantity::Blue, 0.3},
                                         {ThresholdQuantity::Opacity, 0.5},
                                         // green reaches at most 0.36 (1 - 0.7^8) = 0.339
                                         {ThresholdQuantity::Green, 0.34},
                                         {ThresholdQuantity::Luminance, 0.0}};
    const double rate[] = {lum, r, b, 1.0};
    for (const std::string specText : {"regular:step=1", "regular:step=0.3", "regular:step=0.25",
                                       "cellface", "regular:step=0.5,value=color"}) {
        for (Direction dir : {Direction::FrontToBack, Direction::BackToFront}) {
            SCOPED_TRACE(specText + (dir == Direction::FrontToBack ? " ftb" : " btf"));
            RenderSettings s = settingsWith(taus);
            s.integrator.direction = dir;
            const SideResult res =
                renderSide(vol, parseAlgorithmSpec(specText), cam, tintedTf(), s, "A");
            for (int i = 0; i < 4; ++i) {
                const std::string t = "tau" + std::to_string(i) + ".";
                const double d = std::log(1.0 - taus[size_t(i)].tau / rate[i]) / std::log(1.0 - a);
                EXPECT_EQ(at(res, t + "reached", 4, 4), 1.0f) << i;
                EXPECT_NEAR(at(res, t + "volDist", 4, 4), d, 2e-5) << i;
                // Entry at eye distance 11, exit at 19
                const double eye = dir == Direction::FrontToBack ? 11.0 + d : 19.0 - d;
                EXPECT_NEAR(at(res, t + "eyeDist", 4, 4), eye, 2e-5) << i;
            }
            EXPECT_EQ(at(res, "tau4.reached", 4, 4), 0.0f);
            EXPECT_TRUE(std::isnan(at(res, "tau4.volDist", 4, 4)));
            // tau = 0 is reached at the first sample, as an opacity threshold
            EXPECT_EQ(at(res, "tau5.volDist", 4, 4), 0.0f);
            EXPECT_EQ(at(res, "tau5.samples", 4, 4), 1.0f);
        }
    }
}

TEST(ColourThresholds, SampleCountsAndTheImageAreUnchanged)
{
    // Step 1: the luminance reaches 0.2 at d = ln(1 - 0.2 / lum) / ln 0.7 = 2.72 units, inside
    // the segment between the samples at 2 and 3, so 4 samples were needed. Adding colour
    // thresholds changes no other channel: the image and counts equal a run without them.
    const Volume vol = test::constantBox(9, 0.6f);
    const Camera cam = test::downZ(9);
    const AlgorithmSpec spec = parseAlgorithmSpec("regular:step=1");
    RenderSettings s = settingsWith({{ThresholdQuantity::Opacity, 0.11},
                                     {ThresholdQuantity::Luminance, 0.2}});
    s.integrator.stopOpacity = 0.99;
    const SideResult with = renderSide(vol, spec, cam, tintedTf(), s, "A");
    EXPECT_EQ(at(with, "tau1.samples", 4, 4), 4.0f);
    RenderSettings plain = s;
    plain.integrator.thresholds = {0.11};
    plain.integrator.thresholdQuantities.clear();
    const SideResult without = renderSide(vol, spec, cam, tintedTf(), plain, "A");
    for (const char* c : {"R", "G", "B", "A", "nSamples", "tau0.volDist", "tau0.samples"}) {
        const Channel* x = with.image.find(std::string("A.") + c);
        const Channel* y = without.image.find(std::string("A.") + c);
        ASSERT_TRUE(x && y) << c;
        EXPECT_EQ(0, std::memcmp(x->data.data(), y->data.data(), x->data.size() * sizeof(float)))
            << c;
    }
}

TEST(ColourThresholds, SpecsParseAndNameTheBadPart)
{
    EXPECT_EQ(parseThresholdSpec("0.11").quantity, ThresholdQuantity::Opacity);
    EXPECT_EQ(parseThresholdSpec(" 0.11 ").value, 0.11);
    const ThresholdSpec lum = parseThresholdSpec("lum:0.3");
    EXPECT_EQ(lum.quantity, ThresholdQuantity::Luminance);
    EXPECT_EQ(lum.value, 0.3);
    EXPECT_EQ(parseThresholdSpec("red : 0.2").quantity, ThresholdQuantity::Red);
    EXPECT_EQ(parseThresholdSpec("opacity:1").value, 1.0);
    EXPECT_EQ(thresholdSpecText(ThresholdQuantity::Luminance, 0.5), "lum:0.5");
    EXPECT_EQ(thresholdSpecText(ThresholdQuantity::Opacity, 0.11), "0.11");
    for (const ThresholdQuantity q : {ThresholdQuantity::Opacity, ThresholdQuantity::Luminance,
                                      ThresholdQuantity::Red, ThresholdQuantity::Green,
                                      ThresholdQuantity::Blue}) {
        const ThresholdSpec back = parseThresholdSpec(thresholdSpecText(q, 0.37));
        EXPECT_EQ(back.quantity, q);
        EXPECT_EQ(back.value, 0.37);
    }
    auto message = [](const std::string& text) {
        try {
            parseThresholdSpec(text);
        } catch (const UsageError& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    EXPECT_NE(message("luma:0.3").find("unknown quantity 'luma'"), std::string::npos);
    EXPECT_NE(message("luma:0.3").find("opacity, lum, red, green, blue"), std::string::npos);
    EXPECT_NE(message("lum:1.5").find("'1.5' must be a number in [0, 1]"), std::string::npos);
    EXPECT_NE(message("lum:").find("must be a number"), std::string::npos);
    EXPECT_NE(message("0.3x").find("must be a number"), std::string::npos);
    // A colour threshold above the stop opacity is allowed (it may be reached after the
    // stop, or never); an opacity threshold is not
    RenderSettings s = settingsWith({{ThresholdQuantity::Luminance, 0.995}});
    s.integrator.stopOpacity = 0.99;
    EXPECT_NO_THROW(validateSettings(s));
    s.integrator.thresholdQuantities = {ThresholdQuantity::Opacity};
    EXPECT_THROW(validateSettings(s), UsageError);
    s.integrator.thresholdQuantities = {ThresholdQuantity::Red, ThresholdQuantity::Red};
    EXPECT_THROW(validateSettings(s), UsageError);
}

TEST(ColourThresholds, AccumulatorLocatesTheCrossingInsideASegment)
{
    // The accumulator alone, point samples of constant colour c and opacity a every 0.7
    // units: q = w . C reaches tau at d = ln(1 - tau / (w . c)) / ln(1 - a), inside a segment
    const Rgba c{0.12f, 0.36f, 0.54f, 0.3f};
    const double a = double(c.a);
    IntegratorSettings s;
    s.thresholds = {0.2, 0.05, 0.0};
    s.thresholdQuantities = {ThresholdQuantity::Luminance, ThresholdQuantity::Red,
                             ThresholdQuantity::Green};
    RayRecord rec;
    RayAccumulator acc(s, rec, 2.0, true, 2.0);
    for (int k = 0; k < 20; ++k) acc.addPoint(2.0 + 0.7 * k, c);
    const double lum = 0.2126 * double(c.r) + 0.7152 * double(c.g) + 0.0722 * double(c.b);
    const double dLum = std::log(1.0 - 0.2 / lum) / std::log(1.0 - a);
    const double dRed = std::log(1.0 - 0.05 / double(c.r)) / std::log(1.0 - a);
    ASSERT_TRUE(rec.tau[0].reached);
    EXPECT_NEAR(rec.tau[0].volDist, dLum, 1e-12);
    EXPECT_NEAR(rec.tau[0].eyeDist, 2.0 + dLum, 1e-12);
    EXPECT_EQ(rec.tau[0].samples, uint32_t(std::ceil(dLum / 0.7)) + 1);
    EXPECT_NEAR(rec.tau[1].volDist, dRed, 1e-12);
    EXPECT_EQ(rec.tau[2].volDist, 0.0);
    EXPECT_EQ(rec.tau[2].samples, 1u);
}
