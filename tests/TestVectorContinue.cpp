// The `continue` variation of the sample-vector metrics: the shorter ray's own further
// samples up to the longer one's end, by hand-computed resampling, and in the renderer the
// continuation of rays that stopped early.
#include "support/Hipip.h"
#include "support/Scenes.h"

#include <vdbc/compare/SampleVectors.h>
#include <vdbc/core/Exceptions.h>
#include <vdbc/compare/VectorMetrics.h>
#include <vdbc/io/VolumeLoader.h>
#include <vdbc/render/Render.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace vdbc;

namespace {

/// Pearson's r of two equal-length lists, textbook two-pass.
double pearson(const std::vector<double>& x, const std::vector<double>& y)
{
    double mx = 0, my = 0;
    for (size_t i = 0; i < x.size(); ++i) mx += x[i], my += y[i];
    mx /= double(x.size());
    my /= double(y.size());
    double sxy = 0, sxx = 0, syy = 0;
    for (size_t i = 0; i < x.size(); ++i) {
        sxy += (x[i] - mx) * (y[i] - my);
        sxx += (x[i] - mx) * (x[i] - mx);
        syy += (y[i] - my) * (y[i] - my);
    }
    return sxy / std::sqrt(sxx * syy);
}

double metricOf(const std::string& spec, const SampleVectorView& a, const SampleVectorView& b)
{
    VectorScratch scratch;
    return computeVectorMetric(parseVectorMetrics(spec).at(0), a, b, scratch);
}

} // namespace

TEST(VectorContinue, ShorterRayContinuesWithItsOwnSamples)
{
    // A: 0, 1, 2, 3 -> 1, 2, 3, 4. B's vector: 0, 0.5, 1 -> 1, 2, 2, then its ray's further
    // samples 1.5, 2, 2.5, 3.5 -> 3, 4, 5, 7. L = 3; B's samples at <= 3 are six, so M = 6 and
    // s = 0, 0.6, 1.2, 1.8, 2.4, 3. A(s) = 1 + s; B(s) by hand: 1, 2, 2.4, 3.6, 4.8, 6
    // (s = 3 between 2.5 -> 5 and 3.5 -> 7).
    const double pa[] = {0, 1, 2, 3};
    const float va[] = {1, 2, 3, 4};
    const double pb[] = {0, 0.5, 1, 1.5, 2, 2.5, 3.5};
    const float vb[] = {1, 2, 2, 3, 4, 5, 7};
    const SampleVectorView a{pa, va, 4, 0};
    const SampleVectorView b{pb, vb, 3, 4};
    const std::vector<double> xa = {1, 1.6, 2.2, 2.8, 3.4, 4};
    const std::vector<double> xb = {1, 2, 2.4, 3.6, 4.8, 6};
    EXPECT_NEAR(metricOf("corr:data:continue", a, b), pearson(xa, xb), 1e-12);
    // The same with the sides swapped (A is then the continued one)
    EXPECT_NEAR(metricOf("corr:data:continue", b, a), pearson(xb, xa), 1e-12);
    // Its samples end at 1.5 before L: held from there. M = max(4, 4) = 4, s = 0, 1, 2, 3:
    // B(s) = 1, 2, 3, 3
    const SampleVectorView bShort{pb, vb, 3, 1};
    EXPECT_NEAR(metricOf("corr:data:continue", a, bShort), pearson({1, 2, 3, 4}, {1, 2, 3, 3}),
                1e-12);
    // Without further samples `continue` is `extrapolate=hold`
    const SampleVectorView bNone{pb, vb, 3, 0};
    EXPECT_EQ(metricOf("corr:data:continue", a, bNone),
              metricOf("corr:data:extrapolate=hold", a, bNone));
    // The longer ray's own further samples are not used (it is not continued)
    const SampleVectorView aMore{pa, va, 3, 1};
    const SampleVectorView bLong{pb, vb, 7, 0};
    EXPECT_EQ(metricOf("dot:data:continue", bLong, aMore),
              metricOf("dot:data:continue", bLong, SampleVectorView{pa, va, 4, 0}));
}

TEST(VectorContinue, SpecSpellingAndName)
{
    const VectorMetricSpec s = parseVectorMetrics("dot:red:continue").at(0);
    EXPECT_EQ(s.variation, VectorVariation::Continue);
    EXPECT_EQ(s.name(), "vec.dot.red.continue");
    EXPECT_EQ(s.canonical(), "dot:red:continue");
    EXPECT_THROW(parseVectorMetrics("dot:red:continue=2"), UsageError);
    try {
        parseVectorMetrics("dot:red:contin");
        FAIL();
    } catch (const UsageError& e) {
        EXPECT_NE(std::string(e.what()).find("continue"), std::string::npos) << e.what();
    }
}

TEST(VectorContinue, RaysStoppedEarlyAreIntegratedAgainToTheOtherEnd)
{
    // hipip, trilinear step 1 against nearest step 0.5: the vectors end (accumulated opacity
    // 0.9) at different depths. With the rays stopping at 0.9 and continuation integrators
    // (stop 1), `continue` must equal a render whose rays never stop (stop 1, no
    // continuation): the same vector cut, the same further samples.
    const Volume vol = test::hipipVolume();
    const Camera cam = test::hipipObliqueCamera(24);
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    const AlgorithmSpec specA = parseAlgorithmSpec("regular:step=1");
    const AlgorithmSpec specB = parseAlgorithmSpec("regular:step=0.5,recon=nearest");
    RenderSettings s = test::hipipRenderSettings();
    s.integrator.stopOpacity = 0.9;
    s.integrator.thresholds = {0.5};
    const std::string list = "corr:accum:continue,dot:data:continue,corr:accum:extrapolate=hold";

    auto run = [&](const RenderSettings& rs, bool continuation) {
        Image img;
        img.width = cam.width();
        img.height = cam.height();
        VectorMetricsObserver obs(parseVectorMetrics(list), 0.9, img);
        const auto a = makeSideIntegrator(vol, specA, cam, tf, rs);
        const auto b = makeSideIntegrator(vol, specB, cam, tf, rs, a.get());
        RenderSettings free = rs;
        free.integrator.stopOpacity = 1.0;
        const auto ca = makeSideIntegrator(vol, specA, cam, tf, free, a.get());
        const auto cb = makeSideIntegrator(vol, specB, cam, tf, free, a.get());
        EXPECT_TRUE(obs.wantsContinuation());
        if (continuation) obs.continueWith({ca.get(), cb.get()});
        renderSides({a.get(), b.get()}, {"A", "B"}, cam, rs, &obs);
        return img;
    };
    const Image stopped = run(s, true);
    RenderSettings never = s;
    never.integrator.stopOpacity = 1.0;
    const Image free = run(never, false);
    const Image held = run(s, false);
    for (const char* name : {"vec.corr.accum.continue", "vec.dot.data.continue"}) {
        const Channel* x = stopped.find(name);
        const Channel* y = free.find(name);
        ASSERT_TRUE(x && y);
        EXPECT_EQ(0, std::memcmp(x->data.data(), y->data.data(), x->data.size() * sizeof(float)))
            << name;
    }
    // The test means something: continuing differs from holding on many rays, and without
    // the continuation integrators a stopped ray is held (continue = extrapolate=hold)
    const Channel* c = stopped.find("vec.corr.accum.continue");
    const Channel* h = stopped.find("vec.corr.accum.extrapolate-hold");
    const Channel* hc = held.find("vec.corr.accum.continue");
    size_t differ = 0, defined = 0;
    for (size_t p = 0; p < c->data.size(); ++p) {
        if (std::isnan(c->data[p])) continue;
        ++defined;
        differ += c->data[p] != h->data[p];
        EXPECT_TRUE(hc->data[p] == h->data[p] || (std::isnan(hc->data[p]) && std::isnan(h->data[p])));
    }
    EXPECT_GT(defined, 100u);
    EXPECT_GT(differ, 10u); // 16 of about 120 defined rays on this view
}
