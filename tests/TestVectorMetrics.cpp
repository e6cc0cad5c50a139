// Sample-vector metrics (lib/vdbc/VectorMetrics.h): every expected value is worked out by hand
// in the comments next to it, from the definitions in docs/METRICS.md.
#include <vdbc/core/Exceptions.h>
#include <vdbc/compare/VectorMetrics.h>

#include <gtest/gtest.h>

#include <cfenv>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <vector>

using namespace vdbc;

namespace {

constexpr double kTol = 1e-12;

/// One ray's samples, owned.
struct Ray
{
    std::vector<double> pos;
    std::vector<float> values;
    SampleVectorView view() const
    {
        return {pos.empty() ? nullptr : pos.data(), values.empty() ? nullptr : values.data(),
                values.size()};
    }
};

/// The ray with values @a v at positions 0, 1, 2, ...
Ray unitSpaced(std::vector<float> v)
{
    Ray r;
    r.values = std::move(v);
    for (size_t i = 0; i < r.values.size(); ++i) r.pos.push_back(double(i));
    return r;
}

/// @a r with every value mapped to alpha * v + beta (positions kept).
Ray affine(const Ray& r, float alpha, float beta)
{
    Ray out = r;
    for (float& v : out.values) v = alpha * v + beta;
    return out;
}

/// The one metric of spec text @a text (a single item) for rays @a a and @a b.
double vm(const std::string& text, const Ray& a, const Ray& b)
{
    const std::vector<VectorMetricSpec> specs = parseVectorMetrics(text);
    EXPECT_EQ(specs.size(), 1u) << text;
    VectorScratch scratch;
    return computeVectorMetric(specs.at(0), a.view(), b.view(), scratch);
}

/// The UsageError message of parsing @a text, or "<no error>".
std::string parseError(const std::string& text)
{
    try {
        parseVectorMetrics(text);
    } catch (const UsageError& e) {
        return e.what();
    }
    return "<no error>";
}

bool contains(const std::string& s, const std::string& part)
{
    return s.find(part) != std::string::npos;
}

/// Every variation, as spec-text suffixes.
const std::vector<std::string> kVariationTexts = {
    "index", "firstN", "firstN=3", "resample-short",
    "extrapolate=hold", "extrapolate=zero", "extrapolate=linear"};

} // namespace

// ---------------------------------------------------------------------------------------------
// Variations against hand-worked vectors
// ---------------------------------------------------------------------------------------------

TEST(VectorMetrics, IndexComparesSampleBySampleIgnoringPositions)
{
    // a = 1,2,3,4 (4 samples), b = 1,3,2 (3 samples, other spacing): pairs i = 0..2,
    // a' = 1,2,3 and b = 1,3,2.
    Ray a = unitSpaced({1, 2, 3, 4});
    Ray b;
    b.pos = {0.0, 0.25, 7.0};
    b.values = {1, 3, 2};
    // dot: a'.b = 1 + 6 + 6 = 13; |a'|^2 = 14, |b|^2 = 14  ->  13/14
    EXPECT_NEAR(vm("dot:data:index", a, b), 13.0 / 14.0, kTol);
    // corr: a' - 2 = -1,0,1; b - 2 = -1,1,0; Sxy = 1 + 0 + 0 = 1; Sxx = Syy = 2  ->  1/2
    EXPECT_NEAR(vm("corr:data:index", a, b), 0.5, kTol);
    // The default variation is index
    EXPECT_NEAR(vm("dot:data", a, b), 13.0 / 14.0, kTol);

    // Positions are not used: null positions give the same values
    Ray an = a, bn = b;
    an.pos.clear();
    bn.pos.clear();
    EXPECT_NEAR(vm("dot:data:index", an, bn), 13.0 / 14.0, kTol);
    EXPECT_NEAR(vm("corr:data:firstN", an, bn), 0.5, kTol);
}

TEST(VectorMetrics, FirstNTakesTheFirstNSamplesClampedToTheShorter)
{
    // a = 1,2,3,4,5; b = 1,2,3,2,1
    const Ray a = unitSpaced({1, 2, 3, 4, 5});
    const Ray b = unitSpaced({1, 2, 3, 2, 1});
    // All 5 pairs (index, firstN, firstN=0, firstN=10 clamped to 5):
    // dot = (1 + 4 + 9 + 8 + 5) / sqrt(55 * 19) = 27 / sqrt(1045)
    // corr: a - 3 = -2,-1,0,1,2; b - 1.8 = -0.8,0.2,1.2,0.2,-0.8;
    //       Sxy = 1.6 - 0.2 + 0 + 0.2 - 1.6 = 0  ->  0
    for (const char* v : {"index", "firstN", "firstN=0", "firstN=10"}) {
        EXPECT_NEAR(vm(std::string("dot:data:") + v, a, b), 27.0 / std::sqrt(1045.0), kTol) << v;
        EXPECT_NEAR(vm(std::string("corr:data:") + v, a, b), 0.0, kTol) << v;
    }
    // firstN=3: 1,2,3 against 1,2,3: identical  ->  dot 1, corr 1
    EXPECT_NEAR(vm("dot:data:firstN=3", a, b), 1.0, kTol);
    EXPECT_NEAR(vm("corr:data:firstN=3", a, b), 1.0, kTol);
    // firstN=4: 1,2,3,4 against 1,2,3,2: dot = (1+4+9+8)/sqrt(30*18) = 22/sqrt(540);
    // corr: a - 2.5 = -1.5,-.5,.5,1.5; b - 2 = -1,0,1,0; Sxy = 1.5 + 0 + .5 + 0 = 2;
    //       Sxx = 5, Syy = 2  ->  2/sqrt(10)
    EXPECT_NEAR(vm("dot:data:firstN=4", a, b), 22.0 / std::sqrt(540.0), kTol);
    EXPECT_NEAR(vm("corr:data:firstN=4", a, b), 2.0 / std::sqrt(10.0), kTol);
    // firstN=1: one pair (1, 1): dot = 1/(1*1) = 1; corr needs 2 samples  ->  NaN
    EXPECT_NEAR(vm("dot:data:firstN=1", a, b), 1.0, kTol);
    EXPECT_TRUE(std::isnan(vm("corr:data:firstN=1", a, b)));
}

TEST(VectorMetrics, ResampleShortDenserShorterRay)
{
    // a: positions 0,1,2,3, values 1,2,3,4 (4 samples, last position 3).
    // b: positions 0, .25, .75, 1.75, 1.875, 2, 2.5, values 1,3,0,4,5,4,6 (7 samples, last 2.5).
    // b is denser: it is resampled at a's positions <= min(3, 2.5) = 2.5, i.e. 0, 1, 2
    // (a's sample at 3 is dropped):
    //   b(0) = 1 (coincident); b(1): between .75 (0) and 1.75 (4), t = .25  ->  1;
    //   b(2) = 4 (coincident).
    // Pairs: a' = 1,2,3 and b' = 1,1,4.
    const Ray a = unitSpaced({1, 2, 3, 4});
    Ray b;
    b.pos = {0.0, 0.25, 0.75, 1.75, 1.875, 2.0, 2.5};
    b.values = {1, 3, 0, 4, 5, 4, 6};
    // dot = (1 + 2 + 12) / sqrt(14 * 18) = 15 / sqrt(252)
    EXPECT_NEAR(vm("dot:data:resample-short", a, b), 15.0 / std::sqrt(252.0), kTol);
    // corr: a' - 2 = -1,0,1; b' - 2 = -1,-1,2; Sxy = 1 + 0 + 2 = 3; Sxx = 2; Syy = 6
    //       ->  3 / sqrt(12)
    EXPECT_NEAR(vm("corr:data:resample-short", a, b), 3.0 / std::sqrt(12.0), kTol);
    // Symmetric: the denser ray is resampled whichever side it is on
    EXPECT_NEAR(vm("dot:data:resample-short", b, a), 15.0 / std::sqrt(252.0), kTol);
    EXPECT_NEAR(vm("corr:data:resample-short", b, a), 3.0 / std::sqrt(12.0), kTol);
}

TEST(VectorMetrics, ResampleShortSparseShorterRay)
{
    // a: positions 0,1,2, values 1,2,3 (last 2). b: positions 0,.5,...,3 (7 samples),
    // values 2,9,4,9,6,9,100. b is resampled at 0,1,2 (all <= min(2, 3) = 2): 2,4,6; the 9s
    // between and the 100 beyond a's last position play no part. 2,4,6 = 2 * (1,2,3):
    // dot 1, corr 1.
    const Ray a = unitSpaced({1, 2, 3});
    Ray b;
    b.pos = {0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0};
    b.values = {2, 9, 4, 9, 6, 9, 100};
    EXPECT_NEAR(vm("dot:data:resample-short", a, b), 1.0, kTol);
    EXPECT_NEAR(vm("corr:data:resample-short", a, b), 1.0, kTol);
    // index instead pairs 1,2,3 with 2,9,4: dot = (2 + 18 + 12)/sqrt(14 * 101) = 32/sqrt(1414)
    EXPECT_NEAR(vm("dot:data:index", a, b), 32.0 / std::sqrt(1414.0), kTol);
}

TEST(VectorMetrics, ResampleShortTieResamplesB)
{
    // Equal counts (3 and 3): B is resampled at A's positions.
    // a: positions 0,1,2 values 1,2,3; b: positions 0,.5,2 values 0,4,2. min last = 2.
    // b(0) = 0; b(1): between .5 (4) and 2 (2), t = .5/1.5 = 1/3  ->  4 - 2/3 = 10/3; b(2) = 2.
    // Pairs: 1,2,3 and 0,10/3,2.
    Ray a = unitSpaced({1, 2, 3});
    Ray b;
    b.pos = {0.0, 0.5, 2.0};
    b.values = {0, 4, 2};
    // dot: 0 + 20/3 + 6 = 38/3; |b'|^2 = 100/9 + 4 = 136/9  ->  (38/3)/(sqrt(14) sqrt(136)/3)
    //      = 38/sqrt(1904)
    EXPECT_NEAR(vm("dot:data:resample-short", a, b), 38.0 / std::sqrt(1904.0), kTol);
    // corr: mean b' = (16/3)/3 = 16/9; b' - 16/9 = -16/9, 14/9, 2/9; a' - 2 = -1,0,1;
    //       Sxy = 16/9 + 2/9 = 2; Sxx = 2; Syy = (256 + 196 + 4)/81 = 456/81
    //       ->  2/sqrt(2 * 456/81) = 18/sqrt(912)
    EXPECT_NEAR(vm("corr:data:resample-short", a, b), 18.0 / std::sqrt(912.0), kTol);

    // Swapped, B is now the 1,2,3 ray, resampled at positions 0,.5,2: 1, 1.5, 3.
    // Pairs: 0,4,2 and 1,1.5,3. dot: 0 + 6 + 6 = 12; |.|^2 = 20 and 12.25  ->  12/(sqrt(20)*3.5)
    EXPECT_NEAR(vm("dot:data:resample-short", b, a), 12.0 / (std::sqrt(20.0) * 3.5), kTol);
    // corr: 0,4,2 - 2 = -2,2,0; 1,1.5,3 - 11/6 = -5/6,-2/6,7/6; Sxy = 10/6 - 4/6 = 1;
    //       Sxx = 8; Syy = (25 + 4 + 49)/36 = 78/36  ->  1/sqrt(8*78/36) = 6/sqrt(624)
    EXPECT_NEAR(vm("corr:data:resample-short", b, a), 6.0 / std::sqrt(624.0), kTol);
}

TEST(VectorMetrics, ResampleShortBeforeTheDenserRaysFirstSample)
{
    // a: positions 0,1 values 1,3; b (denser): positions .5,1,1.5 values 2,4,8.
    // min last = 1: a's positions 0 and 1. b(0) is before b's first sample: b's first value 2;
    // b(1) = 4. Pairs 1,3 and 2,4.
    Ray a;
    a.pos = {0.0, 1.0};
    a.values = {1, 3};
    Ray b;
    b.pos = {0.5, 1.0, 1.5};
    b.values = {2, 4, 8};
    // dot = (2 + 12)/sqrt(10 * 20) = 14/sqrt(200); corr of two increasing pairs = 1
    EXPECT_NEAR(vm("dot:data:resample-short", a, b), 14.0 / std::sqrt(200.0), kTol);
    EXPECT_NEAR(vm("corr:data:resample-short", a, b), 1.0, kTol);
}

TEST(VectorMetrics, ExtrapolateHoldZeroLinear)
{
    // a: positions 0,1,2,3 values 1,2,3,4 (na = 4, last 3).
    // b: positions 0,.5,1,1.5,2 values 1,2,2,3,4 (nb = 5, last 2): b is the shorter ray.
    // L = 3, M = 5: positions 0, .75, 1.5, 2.25, 3.
    // a at these (a = 1 + p): 1, 1.75, 2.5, 3.25, 4;  |a'|^2 = 1 + 3.0625 + 6.25 + 10.5625 + 16
    //                                                      = 36.875
    // b: b(0) = 1; b(.75) between .5 (2) and 1 (2) = 2; b(1.5) = 3; beyond 2 the rule:
    //   hold:   4, 4        -> b' = 1,2,3,4,4
    //   zero:   0, 0        -> b' = 1,2,3,0,0
    //   linear: slope (4 - 3)/(2 - 1.5) = 2: 4 + 2*.25 = 4.5, 4 + 2*1 = 6 (data: unclamped)
    //                       -> b' = 1,2,3,4.5,6
    // corr: a' is affine in k = 0..4, so corr(a', b') = corr(k, b'); k - 2 = -2,-1,0,1,2,
    // Skk = 10.
    const Ray a = unitSpaced({1, 2, 3, 4});
    Ray b;
    b.pos = {0.0, 0.5, 1.0, 1.5, 2.0};
    b.values = {1, 2, 2, 3, 4};

    // hold: dot = (1 + 3.5 + 7.5 + 13 + 16)/sqrt(36.875 * 46) = 41/sqrt(1696.25)
    // corr: b' - 2.8 = -1.8,-.8,.2,1.2,1.2; Sxy = 3.6 + .8 + 0 + 1.2 + 2.4 = 8;
    //       Syy = 3.24 + .64 + .04 + 1.44 + 1.44 = 6.8  ->  8/sqrt(68)
    EXPECT_NEAR(vm("dot:data:extrapolate=hold", a, b), 41.0 / std::sqrt(1696.25), kTol);
    EXPECT_NEAR(vm("corr:data:extrapolate=hold", a, b), 8.0 / std::sqrt(68.0), kTol);
    // The default rule is hold
    EXPECT_NEAR(vm("corr:data:extrapolate", a, b), 8.0 / std::sqrt(68.0), kTol);

    // zero: dot = (1 + 3.5 + 7.5)/sqrt(36.875 * 14) = 12/sqrt(516.25)
    // corr: b' - 1.2 = -.2,.8,1.8,-1.2,-1.2; Sxy = .4 - .8 + 0 - 1.2 - 2.4 = -4; Syy = 6.8
    //       ->  -4/sqrt(68)
    EXPECT_NEAR(vm("dot:data:extrapolate=zero", a, b), 12.0 / std::sqrt(516.25), kTol);
    EXPECT_NEAR(vm("corr:data:extrapolate=zero", a, b), -4.0 / std::sqrt(68.0), kTol);

    // linear: dot = (1 + 3.5 + 7.5 + 14.625 + 24)/sqrt(36.875 * 70.25) = 50.625/sqrt(2590.46875)
    // corr: b' - 3.3 = -2.3,-1.3,-.3,1.2,2.7; Sxy = 4.6 + 1.3 + 0 + 1.2 + 5.4 = 12.5;
    //       Syy = 5.29 + 1.69 + .09 + 1.44 + 7.29 = 15.8  ->  12.5/sqrt(158)
    EXPECT_NEAR(vm("dot:data:extrapolate=linear", a, b), 50.625 / std::sqrt(36.875 * 70.25), kTol);
    EXPECT_NEAR(vm("corr:data:extrapolate=linear", a, b), 12.5 / std::sqrt(158.0), kTol);

    // Which side is shorter does not matter
    EXPECT_NEAR(vm("corr:data:extrapolate=zero", b, a), -4.0 / std::sqrt(68.0), kTol);
}

TEST(VectorMetrics, ExtrapolateLinearClampsUnitChannelsOnly)
{
    // a: positions 0,1,2,3 values 0,0,1,1 (|a|^2 = 2; a - .5 = -.5,-.5,.5,.5, Saa = 1).
    // L = 3, M = 4: positions 0,1,2,3, where a is exact.
    const Ray a = unitSpaced({0, 0, 1, 1});

    // Rising b: positions 0,1 values .25,.75, slope .5: at 2: 1.25, at 3: 1.75.
    const Ray up = unitSpaced({0.25f, 0.75f});
    // opacity (clamped to [0, 1]): b' = .25,.75,1,1
    //   dot = (0 + 0 + 1 + 1)/sqrt(2 * (.0625 + .5625 + 1 + 1)) = 2/sqrt(5.25)
    //   corr: b' - .75 = -.5,0,.25,.25; Sxy = .25 + 0 + .125 + .125 = .5; Syy = .375
    //         ->  .5/sqrt(.375)
    EXPECT_NEAR(vm("dot:opacity:extrapolate=linear", a, up), 2.0 / std::sqrt(5.25), kTol);
    EXPECT_NEAR(vm("corr:opacity:extrapolate=linear", a, up), 0.5 / std::sqrt(0.375), kTol);
    // accum and red are clamped the same way
    EXPECT_NEAR(vm("dot:accum:extrapolate=linear", a, up), 2.0 / std::sqrt(5.25), kTol);
    EXPECT_NEAR(vm("dot:red:extrapolate=linear", a, up), 2.0 / std::sqrt(5.25), kTol);
    // data (unclamped): b' = .25,.75,1.25,1.75
    //   dot = (1.25 + 1.75)/sqrt(2 * (.0625 + .5625 + 1.5625 + 3.0625)) = 3/sqrt(10.5)
    //   corr: b' is affine in k: corr(a, k); k - 1.5 = -1.5,-.5,.5,1.5; Sxy = .75+.25+.25+.75 = 2;
    //         Skk = 5  ->  2/sqrt(5)
    EXPECT_NEAR(vm("dot:data:extrapolate=linear", a, up), 3.0 / std::sqrt(10.5), kTol);
    EXPECT_NEAR(vm("corr:data:extrapolate=linear", a, up), 2.0 / std::sqrt(5.0), kTol);

    // Falling b: values .75,.25, slope -.5: at 2: -.25, at 3: -.75.
    const Ray down = unitSpaced({0.75f, 0.25f});
    // opacity: b' = .75,.25,0,0: a.b' = 0  ->  dot 0 (defined: both norms are non-zero)
    //   corr: b' - .25 = .5,0,-.25,-.25; Sxy = -.25 + 0 - .125 - .125 = -.5; Syy = .375
    EXPECT_NEAR(vm("dot:opacity:extrapolate=linear", a, down), 0.0, kTol);
    EXPECT_NEAR(vm("corr:opacity:extrapolate=linear", a, down), -0.5 / std::sqrt(0.375), kTol);
    // data: b' = .75,.25,-.25,-.75: a.b' = -1; |b'|^2 = 1.25  ->  -1/sqrt(2.5); corr -2/sqrt(5)
    EXPECT_NEAR(vm("dot:data:extrapolate=linear", a, down), -1.0 / std::sqrt(2.5), kTol);
    EXPECT_NEAR(vm("corr:data:extrapolate=linear", a, down), -2.0 / std::sqrt(5.0), kTol);
}

TEST(VectorMetrics, ExtrapolateOneSampleAndEqualLengths)
{
    // b has one sample (position 0, value .5); a: positions 0,1,2 values 1,2,3. L = 2, M = 3.
    // linear has no slope: hold  ->  b' = .5,.5,.5;  dot = 3/(sqrt(14) * sqrt(.75)) = 3/sqrt(10.5)
    // corr: b' constant  ->  NaN
    const Ray a = unitSpaced({1, 2, 3});
    const Ray one = unitSpaced({0.5f});
    for (const char* rule : {"hold", "linear"}) {
        EXPECT_NEAR(vm(std::string("dot:data:extrapolate=") + rule, a, one), 3.0 / std::sqrt(10.5),
                    kTol) << rule;
        EXPECT_TRUE(std::isnan(vm(std::string("corr:data:extrapolate=") + rule, a, one))) << rule;
    }
    // zero: b' = .5,0,0  ->  dot = .5/(sqrt(14) * .5) = 1/sqrt(14);
    // corr: b' - 1/6 = 1/3,-1/6,-1/6; a - 2 = -1,0,1; Sxy = -1/3 - 1/6 = -1/2;
    //       Syy = 1/9 + 1/36 + 1/36 = 1/6  ->  -.5/sqrt(2/6) = -sqrt(3)/2
    EXPECT_NEAR(vm("dot:data:extrapolate=zero", a, one), 1.0 / std::sqrt(14.0), kTol);
    EXPECT_NEAR(vm("corr:data:extrapolate=zero", a, one), -std::sqrt(3.0) / 2.0, kTol);

    // Equal volume distances: nothing is extended. b: positions 0,2 values 1,3: at 0,1,2 it is
    // 1,2,3 = a  ->  1 for every rule.
    Ray b;
    b.pos = {0.0, 2.0};
    b.values = {1, 3};
    for (const char* rule : {"hold", "zero", "linear"}) {
        EXPECT_NEAR(vm(std::string("dot:data:extrapolate=") + rule, a, b), 1.0, kTol) << rule;
        EXPECT_NEAR(vm(std::string("corr:data:extrapolate=") + rule, a, b), 1.0, kTol) << rule;
    }
}

// ---------------------------------------------------------------------------------------------
// Invariances
// ---------------------------------------------------------------------------------------------

TEST(VectorMetrics, SelfComparisonIsOneForEveryVariation)
{
    // A non-zero, non-constant ray against itself: identical pairs, so dot = corr = 1
    Ray a;
    a.pos = {0.0, 0.3, 0.9, 1.4, 2.2};
    a.values = {0.5f, 2.0f, 1.0f, 3.0f, 0.25f};
    for (const std::string& v : kVariationTexts) {
        for (const char* kind : {"dot", "corr"}) {
            for (const char* channel : {"data", "opacity"}) {
                const std::string spec = std::string(kind) + ":" + channel + ":" + v;
                EXPECT_NEAR(vm(spec, a, a), 1.0, kTol) << spec;
            }
        }
    }
}

TEST(VectorMetrics, ScalingLeavesDotAndCorrUnchanged)
{
    // Rays of different counts and spacings, b shorter (so extrapolate extends b and
    // resample-short resamples b): every variation, both kinds, b and a scaled by 2.5.
    const Ray a = unitSpaced({1, 2, 3, 4});
    Ray b;
    b.pos = {0.0, 0.5, 1.0, 1.5, 2.0};
    b.values = {1, 2, 2, 3, 4};
    for (const std::string& v : kVariationTexts) {
        for (const char* kind : {"dot", "corr"}) {
            const std::string spec = std::string(kind) + ":data:" + v;
            const double ref = vm(spec, a, b);
            ASSERT_FALSE(std::isnan(ref)) << spec;
            EXPECT_NEAR(vm(spec, a, affine(b, 2.5f, 0.0f)), ref, kTol) << spec;
            EXPECT_NEAR(vm(spec, affine(a, 2.5f, 0.0f), b), ref, kTol) << spec;
        }
    }
}

TEST(VectorMetrics, AffineChangeLeavesCorrUnchangedAndChangesDot)
{
    const Ray a = unitSpaced({1, 2, 3, 4});
    Ray b;
    b.pos = {0.0, 0.5, 1.0, 1.5, 2.0};
    b.values = {1, 2, 2, 3, 4};
    // corr is invariant under b -> 2b + 1 for every variation except zero-extension of the
    // extended (shorter) ray, whose appended 0 is not mapped to 1
    for (const std::string& v : kVariationTexts) {
        if (v == "extrapolate=zero") continue;
        const std::string spec = "corr:data:" + v;
        EXPECT_NEAR(vm(spec, a, affine(b, 2.0f, 1.0f)), vm(spec, a, b), kTol) << spec;
        EXPECT_NEAR(vm(spec, affine(a, 3.0f, -5.0f), b), vm(spec, a, b), kTol) << spec;
    }
    // zero-extension, b -> 2b + 1 = 3,5,5,7,9: at 0,.75,1.5 it is 3,5,7, then 0,0.
    // b' - 3 = 0,2,4,-3,-3; k - 2 = -2,-1,0,1,2; Sxy = 0 - 2 + 0 - 3 - 6 = -11;
    // Syy = 0 + 4 + 16 + 9 + 9 = 38  ->  -11/sqrt(380) (was -4/sqrt(68))
    EXPECT_NEAR(vm("corr:data:extrapolate=zero", a, affine(b, 2.0f, 1.0f)),
                -11.0 / std::sqrt(380.0), kTol);

    // dot changes under an offset: index on a = 1,2,3 and b = 1,3,2 is 13/14 (see above);
    // 2b + 1 = 3,7,5: dot = (3 + 14 + 15)/sqrt(14 * (9 + 49 + 25)) = 32/sqrt(1162)
    const Ray a3 = unitSpaced({1, 2, 3});
    const Ray b3 = unitSpaced({1, 3, 2});
    EXPECT_NEAR(vm("dot:data:index", a3, b3), 13.0 / 14.0, kTol);
    EXPECT_NEAR(vm("dot:data:index", a3, affine(b3, 2.0f, 1.0f)), 32.0 / std::sqrt(1162.0), kTol);
    EXPECT_GT(std::abs(32.0 / std::sqrt(1162.0) - 13.0 / 14.0), 1e-3);
    // ... while corr stays 1/2
    EXPECT_NEAR(vm("corr:data:index", a3, affine(b3, 2.0f, 1.0f)), 0.5, kTol);
}

// ---------------------------------------------------------------------------------------------
// Degenerate cases and robustness
// ---------------------------------------------------------------------------------------------

TEST(VectorMetrics, DegenerateCasesAreNaNWithoutFloatingPointExceptions)
{
    const Ray empty;
    const Ray ramp = unitSpaced({1, 2, 3});
    const Ray zeros = unitSpaced({0, 0, 0});
    const Ray twos = unitSpaced({2, 2, 2});
    const Ray tenths = unitSpaced({0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f}); // not dyadic
    const Ray ramp7 = unitSpaced({1, 2, 3, 4, 5, 6, 7});
    const Ray one3 = unitSpaced({3});
    const Ray one4 = unitSpaced({4});
    const Ray oneNeg = unitSpaced({-3});
    Ray late; // starts after the other ray ends: no common sample for resample-short
    late.pos = {5.0, 6.0};
    late.values = {1, 2};
    Ray noPos = ramp;
    noPos.pos.clear();

    // Every spec, parsed before the floating-point flags are cleared
    std::vector<VectorMetricSpec> specs;
    for (const std::string& v : kVariationTexts) {
        for (const char* kind : {"dot", "corr"}) {
            specs.push_back(parseVectorMetrics(std::string(kind) + ":data:" + v).at(0));
        }
    }
    struct Case
    {
        const char* what;
        const Ray* a;
        const Ray* b;
    };
    const std::vector<Case> cases = {
        {"empty a", &empty, &ramp},        {"empty b", &ramp, &empty},
        {"both empty", &empty, &empty},    {"zeros a", &zeros, &ramp},
        {"zeros b", &ramp, &zeros},        {"constant", &twos, &ramp},
        {"tenths", &tenths, &ramp7},       {"one sample", &one3, &one4},
        {"negative one", &oneNeg, &one4},  {"late", &late, &ramp},
        {"no positions", &noPos, &ramp}};

    // Compute everything with the flags cleared, check the flags before any gtest code runs
    std::vector<double> results;
    VectorScratch scratch;
    std::feclearexcept(FE_ALL_EXCEPT);
    for (const Case& c : cases) {
        for (const VectorMetricSpec& s : specs) {
            results.push_back(computeVectorMetric(s, c.a->view(), c.b->view(), scratch));
        }
    }
    const int raised = std::fetestexcept(FE_DIVBYZERO | FE_INVALID | FE_OVERFLOW);
    EXPECT_EQ(raised & FE_DIVBYZERO, 0) << "division by zero raised";
    EXPECT_EQ(raised & FE_INVALID, 0) << "invalid operation raised";
    EXPECT_EQ(raised & FE_OVERFLOW, 0) << "overflow raised";

    size_t r = 0, asserted = 0;
    for (const Case& c : cases) {
        for (const VectorMetricSpec& s : specs) {
            const double value = results[r++];
            const std::string what = std::string(c.what) + " " + s.canonical();
            const std::string name = c.what;
            const bool dot = s.kind == VectorKind::Dot;
            const bool positional = s.variation == VectorVariation::ResampleShort ||
                                    s.variation == VectorVariation::Extrapolate;
            if (name == "empty a" || name == "empty b" || name == "both empty" ||
                name == "zeros a" || name == "zeros b") {
                // No sample, or a zero vector (zero norm and zero variance)
                EXPECT_TRUE(std::isnan(value)) << what;
            } else if (name == "constant" || name == "tenths") {
                // Zero variance: corr NaN (also for the inexact 0.1f). dot is defined: constant
                // 2,2,2 against 1,2,3 is (2 + 4 + 6)/(sqrt(12) sqrt(14)) = 12/sqrt(168) for
                // every variation (all compare at positions 0,1,2, where both are exact);
                // for tenths it is only checked to be finite.
                if (!dot) {
                    EXPECT_TRUE(std::isnan(value)) << what;
                } else if (name == "constant") {
                    EXPECT_NEAR(value, 12.0 / std::sqrt(168.0), kTol) << what;
                } else {
                    EXPECT_TRUE(std::isfinite(value)) << what;
                }
            } else if (name == "one sample" || name == "negative one") {
                // One pair: corr NaN (fewer than 2); dot = 3*4/(3*4) = 1, or -1 for -3 and 4
                if (dot) {
                    EXPECT_NEAR(value, name == "one sample" ? 1.0 : -1.0, kTol) << what;
                } else {
                    EXPECT_TRUE(std::isnan(value)) << what;
                }
            } else if (name == "late" || name == "no positions") {
                // resample-short: min last = min(6, 2) = 2 and no position of the sparser ray
                // ("late", 5 and 6) is <= 2; missing positions: both positional variations
                // are undefined
                if (s.variation == VectorVariation::ResampleShort ||
                    (name == "no positions" && positional)) {
                    EXPECT_TRUE(std::isnan(value)) << what;
                } else if (!positional) {
                    // By index: "late" pairs 1,2 with 1,2, "no positions" 1,2,3 with 1,2,3
                    EXPECT_NEAR(value, 1.0, kTol) << what;
                } else {
                    continue; // "late" extrapolated: not worked out by hand
                }
            }
            ++asserted;
        }
    }
    // Every case and spec was checked (a value left unchecked, e.g. NaN where none is
    // expected, cannot pass silently), but the 6 extrapolations of "late"
    EXPECT_EQ(asserted, cases.size() * specs.size() - 6);
}

TEST(VectorMetrics, CorrelationIsTwoPassRobustToLargeOffsets)
{
    // 1000 samples a_k = 16000000 + (k mod 2) (exact floats, below 2^24) against
    // b_k = k mod 2 = a_k - 16000000: corr 1, and -1 against 1 - b_k. The naive formula
    // Sxx = sum a^2 - (sum a)^2 / n cancels sums near 2.56e17, where doubles are 32 apart,
    // against the true Sxx = 1000 * 0.25 = 250 (it gives -256 here: NaN). Two-pass: the mean
    // 16000000.5 and the deviations +-0.5 are exact.
    Ray a, b, c;
    for (int k = 0; k < 1000; ++k) {
        a.pos.push_back(double(k));
        a.values.push_back(16000000.0f + float(k % 2));
        b.values.push_back(float(k % 2));
        c.values.push_back(float(1 - k % 2));
    }
    b.pos = c.pos = a.pos;
    for (const std::string& v : kVariationTexts) {
        EXPECT_NEAR(vm("corr:data:" + v, a, b), 1.0, kTol) << v;
        EXPECT_NEAR(vm("corr:data:" + v, a, c), -1.0, kTol) << v;
    }
    // Three samples 16000001, 16000002, 16000003 against 1,3,2: deviations -1,0,1 and
    // -1,1,0  ->  1/2
    EXPECT_NEAR(vm("corr:data:index", unitSpaced({16000001.0f, 16000002.0f, 16000003.0f}),
                   unitSpaced({1, 3, 2})),
                0.5, kTol);
    // Tiny values: 1e-30 * (1,2,3) against 1,3,2: corr 1/2 and dot 13/14 (scale invariance),
    // to the float precision of the inputs
    const Ray tiny = unitSpaced({1e-30f, 2e-30f, 3e-30f});
    EXPECT_NEAR(vm("corr:data:index", tiny, unitSpaced({1, 3, 2})), 0.5, 1e-6);
    EXPECT_NEAR(vm("dot:data:index", tiny, unitSpaced({1, 3, 2})), 13.0 / 14.0, 1e-6);
}

TEST(VectorMetrics, ScratchIsReusedWithoutReallocation)
{
    const Ray a = unitSpaced({1, 2, 3, 4});
    Ray b;
    b.pos = {0.0, 0.5, 1.0, 1.5, 2.0};
    b.values = {1, 2, 2, 3, 4};
    const VectorMetricSpec ex = parseVectorMetrics("corr:data:extrapolate=linear").at(0);
    const VectorMetricSpec rs = parseVectorMetrics("dot:data:resample-short").at(0);
    VectorScratch scratch;
    computeVectorMetric(ex, a.view(), b.view(), scratch); // warm-up: M = 5
    const double* pa = scratch.a.data();
    const double* pb = scratch.b.data();
    const double* pp = scratch.p.data();
    for (int i = 0; i < 3; ++i) {
        EXPECT_NEAR(computeVectorMetric(ex, a.view(), b.view(), scratch),
                    12.5 / std::sqrt(158.0), kTol);
        computeVectorMetric(rs, a.view(), b.view(), scratch);
        EXPECT_EQ(scratch.a.data(), pa);
        EXPECT_EQ(scratch.b.data(), pb);
        EXPECT_EQ(scratch.p.data(), pp);
    }
}

// ---------------------------------------------------------------------------------------------
// Parser, names
// ---------------------------------------------------------------------------------------------

TEST(VectorMetrics, ParseValidLists)
{
    const std::vector<VectorMetricSpec> s = parseVectorMetrics(
        "dot:red,corr:data:resample-short,dot:opacity:extrapolate=linear,corr:green:firstN=8");
    ASSERT_EQ(s.size(), 4u);
    EXPECT_EQ(s[0].kind, VectorKind::Dot);
    EXPECT_EQ(s[0].channel, VectorChannel::Red);
    EXPECT_EQ(s[0].variation, VectorVariation::Index);
    EXPECT_EQ(s[1].kind, VectorKind::Corr);
    EXPECT_EQ(s[1].channel, VectorChannel::Data);
    EXPECT_EQ(s[1].variation, VectorVariation::ResampleShort);
    EXPECT_EQ(s[2].kind, VectorKind::Dot);
    EXPECT_EQ(s[2].channel, VectorChannel::Opacity);
    EXPECT_EQ(s[2].variation, VectorVariation::Extrapolate);
    EXPECT_EQ(s[2].extrapolation, Extrapolation::Linear);
    EXPECT_EQ(s[3].kind, VectorKind::Corr);
    EXPECT_EQ(s[3].channel, VectorChannel::Green);
    EXPECT_EQ(s[3].variation, VectorVariation::FirstN);
    EXPECT_EQ(s[3].firstN, 8);

    // Defaults, blanks, every channel name
    const std::vector<VectorMetricSpec> d = parseVectorMetrics(
        " corr:blue:extrapolate , dot : accum : firstN ,dot:data:extrapolate=zero,"
        "corr:accum:firstN=0,dot:blue:extrapolate=hold");
    ASSERT_EQ(d.size(), 3u + 2u);
    EXPECT_EQ(d[0].channel, VectorChannel::Blue);
    EXPECT_EQ(d[0].variation, VectorVariation::Extrapolate);
    EXPECT_EQ(d[0].extrapolation, Extrapolation::Hold);
    EXPECT_EQ(d[1].channel, VectorChannel::AccumOpacity);
    EXPECT_EQ(d[1].variation, VectorVariation::FirstN);
    EXPECT_EQ(d[1].firstN, 0);
    EXPECT_EQ(d[2].extrapolation, Extrapolation::Zero);
    EXPECT_EQ(d[3].firstN, 0);
    EXPECT_EQ(d[3].kind, VectorKind::Corr);

    // Empty text: no metrics
    EXPECT_TRUE(parseVectorMetrics("").empty());
    EXPECT_TRUE(parseVectorMetrics("  ").empty());
}

TEST(VectorMetrics, ParseErrorsNameTheItemAndListTheChoices)
{
    const std::string kinds = "dot, corr";
    const std::string channels = "data, red, green, blue, opacity, accum";
    const std::string variations =
        "index, firstN[=N], resample-short, extrapolate[=hold|zero|linear]";
    const std::string rules = "hold, zero, linear";
    struct Bad
    {
        const char* text;
        const char* item;
        const char* choices; // which list the message must carry
        const char* says;    // and what it must say
    };
    const std::vector<Bad> bads = {
        {"dot:red,cos:red", "'cos:red'", "kinds", "unknown kind 'cos'"},
        {"dot:purple", "'dot:purple'", "channels", "unknown channel 'purple'"},
        {"Dot:red", "'Dot:red'", "kinds", "unknown kind 'Dot'"},
        {"corr:data:median", "'corr:data:median'", "variations", "unknown variation 'median'"},
        {"corr:data:firstn=3", "'corr:data:firstn=3'", "variations", "unknown variation 'firstn'"},
        {"corr:data:firstN=-1", "'corr:data:firstN=-1'", "N", "bad N '-1'"},
        {"corr:data:firstN=abc", "'corr:data:firstN=abc'", "N", "bad N 'abc'"},
        {"corr:data:firstN=", "'corr:data:firstN='", "N", "bad N ''"},
        {"corr:data:firstN=2.5", "'corr:data:firstN=2.5'", "N", "bad N '2.5'"},
        {"corr:data:firstN=99999999999", "'corr:data:firstN=99999999999'", "N", "bad N"},
        {"corr:data:firstN=2147483648", "'corr:data:firstN=2147483648'", "N", "bad N"},
        {"dot:opacity:extrapolate=cubic", "'dot:opacity:extrapolate=cubic'", "rules",
         "unknown extrapolation rule 'cubic'"},
        {"dot:opacity:extrapolate=", "'dot:opacity:extrapolate='", "rules",
         "unknown extrapolation rule ''"},
        {"dot:red:index=2", "'dot:red:index=2'", "variations", "takes no argument"},
        {"dot:red:resample-short=1", "'dot:red:resample-short=1'", "variations",
         "takes no argument"},
        {"dot", "'dot'", "channels", "needs a channel"},
        {"dot:red:index:x", "'dot:red:index:x'", "variations", "more than three fields"},
        {"dot:red:", "'dot:red:'", "variations", "unknown variation ''"},
        {"dot:red,,corr:data", "'dot:red,,corr:data'", "all", "empty item (number 2)"},
        {"dot:red,", "'dot:red,'", "all", "empty item (number 2)"},
        {"dot:red,dot:red:index", "'dot:red:index'", "none", "listed twice (also as 'dot:red')"},
        {"corr:data:firstN,corr:data:firstN=0", "'corr:data:firstN=0'", "none", "listed twice"},
    };
    for (const Bad& bad : bads) {
        const std::string msg = parseError(bad.text);
        EXPECT_TRUE(contains(msg, bad.item)) << bad.text << ": " << msg;
        EXPECT_TRUE(contains(msg, bad.says)) << bad.text << ": " << msg;
        const std::string choices = bad.choices;
        if (choices == "kinds") {
            EXPECT_TRUE(contains(msg, kinds)) << msg;
        }
        if (choices == "channels") {
            EXPECT_TRUE(contains(msg, channels)) << msg;
        }
        if (choices == "variations") {
            EXPECT_TRUE(contains(msg, variations)) << msg;
        }
        if (choices == "rules") {
            EXPECT_TRUE(contains(msg, rules)) << msg;
        }
        if (choices == "N") {
            EXPECT_TRUE(contains(msg, "whole number 0..2147483647")) << msg;
        }
        if (choices == "all") {
            EXPECT_TRUE(contains(msg, kinds) && contains(msg, channels) &&
                        contains(msg, variations)) << msg;
        }
        EXPECT_THROW(parseVectorMetrics(bad.text), UsageError) << bad.text;
    }
    // The largest N is accepted
    EXPECT_EQ(parseVectorMetrics("corr:data:firstN=2147483647").at(0).firstN, 2147483647);
}

TEST(VectorMetrics, NameAndCanonicalRoundTrip)
{
    // The documented examples
    VectorMetricSpec s;
    s.kind = VectorKind::Dot;
    s.channel = VectorChannel::Red;
    EXPECT_EQ(s.name(), "vec.dot.red.index");
    EXPECT_EQ(s.canonical(), "dot:red:index");
    s.kind = VectorKind::Corr;
    s.channel = VectorChannel::Data;
    s.variation = VectorVariation::FirstN;
    s.firstN = 10;
    EXPECT_EQ(s.name(), "vec.corr.data.firstN10");
    EXPECT_EQ(s.canonical(), "corr:data:firstN=10");
    s.firstN = 0;
    EXPECT_EQ(s.name(), "vec.corr.data.firstN");
    EXPECT_EQ(s.canonical(), "corr:data:firstN");
    s.kind = VectorKind::Dot;
    s.channel = VectorChannel::Opacity;
    s.variation = VectorVariation::Extrapolate;
    EXPECT_EQ(s.name(), "vec.dot.opacity.extrapolate-hold");
    EXPECT_EQ(s.canonical(), "dot:opacity:extrapolate=hold");
    s.channel = VectorChannel::AccumOpacity;
    s.variation = VectorVariation::ResampleShort;
    EXPECT_EQ(s.name(), "vec.dot.accum.resample-short");
    EXPECT_EQ(s.canonical(), "dot:accum:resample-short");

    // Every combination: canonical() parses back to an equal spec with the same canonical
    // text; names are unique and use only [A-Za-z0-9.-]; the whole list parses at once
    std::set<std::string> names;
    std::string all;
    size_t count = 0;
    for (const char* kind : {"dot", "corr"}) {
        for (const char* channel : {"data", "red", "green", "blue", "opacity", "accum"}) {
            for (const char* variation : {"index", "firstN", "firstN=10", "resample-short",
                                          "extrapolate=hold", "extrapolate=zero",
                                          "extrapolate=linear"}) {
                const std::string v = variation;
                const std::string text = std::string(kind) + ":" + channel + ":" + v;
                const VectorMetricSpec spec = parseVectorMetrics(text).at(0);
                EXPECT_EQ(spec.canonical(), text);
                const std::vector<VectorMetricSpec> back = parseVectorMetrics(spec.canonical());
                ASSERT_EQ(back.size(), 1u);
                EXPECT_TRUE(back[0] == spec) << text;
                EXPECT_EQ(back[0].name(), spec.name());
                EXPECT_TRUE(names.insert(spec.name()).second) << "duplicate " << spec.name();
                for (char c : spec.name()) {
                    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
                                    (c >= '0' && c <= '9') || c == '.' || c == '-';
                    EXPECT_TRUE(ok) << spec.name();
                }
                all += (all.empty() ? "" : ",") + text;
                ++count;
            }
        }
    }
    EXPECT_EQ(names.size(), 2u * 6u * 7u);
    EXPECT_EQ(parseVectorMetrics(all).size(), count);

    // Equality ignores the fields a variation does not use
    VectorMetricSpec x, y;
    x.firstN = 5;
    y.extrapolation = Extrapolation::Zero;
    EXPECT_TRUE(x == y);
    EXPECT_EQ(x.canonical(), y.canonical());
    x.variation = y.variation = VectorVariation::FirstN;
    EXPECT_TRUE(x != y);
}
