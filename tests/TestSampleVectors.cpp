// The sample-vector metrics wired into the renderer: both sides' vectors per pixel.
#include "support/Scenes.h"

#include <vdbc/integrate/Sampling.h>
#include <vdbc/render/Render.h>
#include <vdbc/compare/SampleVectors.h>
#include <vdbc/io/VolumeLoader.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <openvdb/tools/Interpolation.h>

using namespace vdbc;

namespace {

struct PairRun
{
    std::vector<SideResult> sides;
    Image vectors;
};

PairRun renderPair(const Volume& vol, const std::string& specA, const std::string& specB,
                   const TransferFunction& tf, const std::string& metrics, double vectorStop,
                   const Camera& cam, RenderSettings settings)
{
    PairRun run;
    run.vectors.width = cam.width();
    run.vectors.height = cam.height();
    VectorMetricsObserver observer(parseVectorMetrics(metrics), vectorStop, run.vectors);
    const auto a = makeSideIntegrator(vol, parseAlgorithmSpec(specA), cam, tf, settings);
    const auto b = makeSideIntegrator(vol, parseAlgorithmSpec(specB), cam, tf, settings);
    run.sides = renderSides({a.get(), b.get()}, {"A", "B"}, cam, settings, &observer);
    return run;
}

Volume hipip()
{
    return loadVolume(std::string(VDBC_SOURCE_DIR) + "/volumes/hipip_ironProt_64x64x64_uint8.nhdr",
                      LoadOptions{});
}

RenderSettings hipipSettings()
{
    RenderSettings s;
    s.rangeLo = 0.0f;
    s.rangeHi = 255.0f;
    s.threads = 2;
    return s;
}

Camera hipipCamera(int res)
{
    CameraSpec spec;
    spec.width = spec.height = res;
    spec.viewDir = Vec3d(0.3, -0.2, -1.0);
    return makeCamera(spec, Vec3d(0.0), Vec3d(63.0));
}

} // namespace

TEST(SampleVectors, AAgainstAIsOneWhereDefined)
{
    const Volume vol = hipip();
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    const PairRun run = renderPair(vol, "cellface", "cellface", tf,
                                   "dot:data,corr:data,dot:red:resample-short,corr:opacity:extrapolate",
                                   0.99, hipipCamera(40), hipipSettings());
    int defined = 0;
    for (const Channel& c : run.vectors.channels) {
        if (c.name.rfind("vec.mask.", 0) == 0) continue;
        const Channel* mask = run.vectors.find("vec.mask." + c.name.substr(4));
        for (size_t p = 0; p < c.data.size(); ++p) {
            if (mask->data[p] == 0.0f) {
                EXPECT_TRUE(std::isnan(c.data[p]));
                continue;
            }
            ++defined;
            EXPECT_NEAR(c.data[p], 1.0, 1e-6) << c.name << " pixel " << p;
        }
    }
    EXPECT_GT(defined, 1000);
}

TEST(SampleVectors, RaysThatMissOrStopAtOnceAreMaskedNotZero)
{
    // A vector stop of 0 keeps one sample per ray: correlation needs two, so it is NaN and
    // masked everywhere; the dot product of two one-sample vectors is defined (1 or NaN)
    const Volume vol = hipip();
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    const PairRun run = renderPair(vol, "regular", "cellface", tf, "corr:data,dot:data", 0.0,
                                   hipipCamera(24), hipipSettings());
    const Channel* corrMask = run.vectors.find("vec.mask.corr.data.index");
    const Channel* corr = run.vectors.find("vec.corr.data.index");
    for (size_t p = 0; p < corr->data.size(); ++p) {
        EXPECT_EQ(corrMask->data[p], 0.0f);
        EXPECT_TRUE(std::isnan(corr->data[p]));
    }
    const Channel* dot = run.vectors.find("vec.dot.data.index");
    const Channel* dotMask = run.vectors.find("vec.mask.dot.data.index");
    const Channel* hit = run.sides[0].image.find("A.nSamples");
    // Both sides start at the same entry point with the same value: cos = 1 where the value
    // there is non-zero, NaN (masked) where it is 0; rays that miss have no vector at all. The
    // entry values are sampled here with OpenVDB's BoxSampler at each ray's entry point
    const Camera cam = hipipCamera(24);
    const auto& map = *vol.grid->transform().baseMap();
    openvdb::tree::ValueAccessor<const openvdb::FloatTree> acc(vol.grid->tree());
    int defined = 0, expectedDefined = 0, misses = 0;
    for (int y = 0; y < cam.height(); ++y) {
        for (int x = 0; x < cam.width(); ++x) {
            const size_t p = size_t(y) * size_t(cam.width()) + size_t(x);
            const WsRay w = cam.ray(x, y);
            const IsRay ray{map.applyInverseMap(w.eye()), map.applyInverseJacobian(w.dir())};
            double t0, t1;
            const bool hits = clipToBox(ray, vol.isBBox.min().asVec3d(), vol.isBBox.max().asVec3d(), t0, t1);
            EXPECT_EQ(hits, hit->data[p] > 0.0f) << "pixel " << x << "," << y;
            const bool nonZero = hits && openvdb::tools::BoxSampler::sample(acc, ray.pos(t0)) != 0.0f;
            expectedDefined += nonZero;
            misses += !hits;
            if (nonZero) {
                EXPECT_NEAR(dot->data[p], 1.0, 1e-6) << "pixel " << x << "," << y;
                EXPECT_EQ(dotMask->data[p], 1.0f) << "pixel " << x << "," << y;
            } else {
                EXPECT_TRUE(std::isnan(dot->data[p])) << "pixel " << x << "," << y;
                EXPECT_EQ(dotMask->data[p], 0.0f) << "pixel " << x << "," << y;
            }
            defined += !std::isnan(dot->data[p]);
        }
    }
    EXPECT_EQ(defined, expectedDefined);
    EXPECT_GT(expectedDefined, 0);
    EXPECT_GT(misses, 0);
    std::printf("[ info     ] one-sample dot products: %d defined, %d rays missed\n", defined, misses);
}

TEST(SampleVectors, Figure64DataCorrelationStaysHighWhileColourDotDrops)
{
    // The paper's Figure 6.4 situation: regular sampling, data against colour interpolation,
    // a transfer function with a sharp feature (the step preset: opacity 0 -> 0.5 at half the
    // range). Both sides sample the same positions with the same trilinear weights, so their
    // data vectors are identical (correlation 1); where the images differ, the opacity each
    // side saw differs, so the opacity dot product drops there, and only there.
    const Volume vol = hipip();
    const TransferFunction tf = TransferFunction::fromPresetOrFile("step");
    const PairRun run = renderPair(vol, "regular", "regular:value=color,weighted=no", tf,
                                   "corr:data,dot:opacity", 0.99, hipipCamera(96),
                                   hipipSettings());
    const auto& aA = run.sides[0].image.find("A.A")->data;
    const auto& bA = run.sides[1].image.find("B.A")->data;
    const auto& corr = run.vectors.find("vec.corr.data.index")->data;
    const auto& dot = run.vectors.find("vec.dot.opacity.index")->data;
    double dotDiffer = 0.0, dotAgree = 0.0, corrDiffer = 0.0;
    int nDiffer = 0, nAgree = 0, nCorr = 0;
    int nCorrDefined = 0;
    for (size_t p = 0; p < aA.size(); ++p) {
        if (!std::isnan(corr[p])) {
            EXPECT_NEAR(corr[p], 1.0, 1e-6);
            ++nCorrDefined;
        }
        if (std::isnan(dot[p])) continue;
        const double d = std::abs(double(bA[p]) - double(aA[p]));
        if (d > 0.05) {
            dotDiffer += dot[p];
            ++nDiffer;
            if (!std::isnan(corr[p])) {
                corrDiffer += corr[p];
                ++nCorr;
            }
        } else if (d < 1e-4) {
            dotAgree += dot[p];
            ++nAgree;
        }
    }
    // The checks above ran on most rays that hit, not on none (NaN everywhere must fail)
    int nHit = 0;
    for (float v : run.sides[0].image.find("A.nSamples")->data) nHit += v > 0.0f;
    EXPECT_GT(nCorrDefined, nHit / 2);
    ASSERT_GT(nCorr, 10);
    ASSERT_GT(nDiffer, 20);
    ASSERT_GT(nAgree, 20);
    dotDiffer /= nDiffer;
    dotAgree /= nAgree;
    // Where the images differ: data correlation 1, opacity dot product clearly lower
    EXPECT_NEAR(corrDiffer / nCorr, 1.0, 1e-6);
    EXPECT_LT(dotDiffer, 0.9);
    EXPECT_GT(dotAgree, 0.97);
    EXPECT_LT(dotDiffer, dotAgree - 0.1);
    RecordProperty("dotDiffer", std::to_string(dotDiffer));
    RecordProperty("dotAgree", std::to_string(dotAgree));
    std::printf("[ info     ] opacity dot: %.4f where images differ (%d rays), %.4f where they "
                "agree (%d rays)\n", dotDiffer, nDiffer, dotAgree, nAgree);
}
