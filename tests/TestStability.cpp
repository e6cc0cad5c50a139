// Numerical-stability stress suite (issue 4): every extreme input gives a finite result equal
// to its closed form or to the invariant it should keep. docs/ACCURACY.md lists the bounds.
#include "support/Crossings.h"
#include "support/Accuracy.h"
#include "support/Scenes.h"

#include <vdbc/bench/AnalyticScenes.h>
#include <vdbc/integrate/Compositing.h>
#include <vdbc/core/Exceptions.h>
#include <vdbc/integrate/RayIntegrator.h>
#include <vdbc/render/Render.h>
#include <vdbc/io/VolumeLoader.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

using namespace vdbc;

namespace {

constexpr float kInfF = std::numeric_limits<float>::infinity();

TransferFunction linearTf()
{
    return TransferFunction({{0.0f, {0, 0, 0, 0}}, {1.0f, {1, 1, 1, 1}}}, "linear");
}

TransferFunction constantTf(const Rgba& c)
{
    return TransferFunction({ControlPoint{0.0f, c}}, "constant");
}

RenderSettings settings(double unit = 1.0, std::vector<double> taus = {0.11})
{
    RenderSettings s;
    s.integrator.thresholds = std::move(taus);
    s.integrator.stopOpacity = 1.0;
    s.integrator.opacityUnit = unit;
    s.rangeLo = 0.0f;
    s.rangeHi = 1.0f;
    s.threads = 1;
    return s;
}

/// Every algorithm family (each sampling, and the colour-interpolating reconstructions).
const std::vector<std::string>& everyAlgorithm()
{
    static const std::vector<std::string> specs = {
        "regular", "regular:step=0.37,recon=cubic", "regular:recon=nearest,value=color",
        "cellface", "texture", "shearwarp", "projection", "splat"};
    return specs;
}

/// A box of @a dims voxels of @a value with spacing @a spacing, plus a halo of 2 voxels of the
/// same value outside the domain (so that wide stencils see a constant field at its faces).
Volume haloBox(const std::array<int64_t, 3>& dims, float value,
               const std::array<double, 3>& spacing = {1, 1, 1})
{
    const int h = 2;
    const std::array<int64_t, 3> m{dims[0] + 2 * h, dims[1] + 2 * h, dims[2] + 2 * h};
    std::vector<float> v(size_t(m[0] * m[1] * m[2]), value);
    Volume vol = volumeFromDense(v.data(), m, spacing, {-h * spacing[0], -h * spacing[1], -h * spacing[2]},
                                 NanPolicy::Error, "memory", "raw", "f32");
    vol.isBBox = openvdb::CoordBBox(openvdb::Coord(h), openvdb::Coord(int(h + dims[0] - 1), int(h + dims[1] - 1),
                                                                      int(h + dims[2] - 1)));
    return vol;
}

/// A 1x1 camera whose single ray is exactly eye + t dir (dir normalised by the camera).
Camera rayCamera(const Vec3d& eye, const Vec3d& dir, Projection proj = Projection::Orthographic)
{
    CameraSpec spec;
    spec.projection = proj;
    spec.width = spec.height = 1;
    spec.eye = eye;
    spec.lookat = eye + dir;
    const Vec3d d = dir.unit();
    spec.up = std::abs(d.dot(Vec3d(0, 1, 0))) > 0.9 ? Vec3d(1, 0, 0) : Vec3d(0, 1, 0);
    spec.orthoWidth = 1e-3;
    return makeCamera(spec, Vec3d(0.0), Vec3d(1.0));
}

struct OneRay
{
    RayRecord rec;
    std::vector<RaySample> samples;
};

/// The ray of pixel (0, 0) through @a spec.
OneRay integrateOne(const Volume& vol, const std::string& spec, const Camera& cam,
                    const TransferFunction& tf, const RenderSettings& s)
{
    const auto integrator = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, s);
    const auto task = integrator->makeTask();
    OneRay r;
    integrator->integrate(*task, 0, 0, r.rec, &r.samples);
    return r;
}

void expectFinite(const RayRecord& r)
{
    EXPECT_TRUE(std::isfinite(r.color.r) && std::isfinite(r.color.g) && std::isfinite(r.color.b) &&
                std::isfinite(r.color.a));
    EXPECT_GE(r.color.a, 0.0f);
    EXPECT_LE(r.color.a, 1.0f);
    if (r.hit) {
        EXPECT_TRUE(std::isfinite(r.entry) && std::isfinite(r.exit));
        EXPECT_LE(r.entry, r.exit);
    }
}

/// Chord of a world ray through the box of voxel centres of @a vol.
double chordOf(const Volume& vol, const WsRay& ray)
{
    const Vec3d lo = vol.grid->indexToWorld(vol.isBBox.min()), hi = vol.grid->indexToWorld(vol.isBBox.max());
    double t0, t1;
    if (!clipWorldRay(ray, lo, hi, t0, t1)) return 0.0;
    return t1 - t0;
}

/// Beer-Lambert opacity of a chord of length @a L with opacity @a a per @a unit.
double beerLambert(double a, double L, double unit) { return 1.0 - std::pow(1.0 - a, L / unit); }

/// An independent count of the samples cell-face traversal must take (support/Crossings.h).
size_t bruteForceCrossings(const IsRay& r, double t0, double t1)
{
    return vdbc::test::countPlaneCrossings(r, t0, t1);
}

} // namespace

// ------------------------------------------------------------------------------------------
// The opacity correction at its limits

TEST(Stability, OpacityZeroAndOneInTheCorrection)
{
    IntegratorSettings s;
    s.thresholds = {0.0, 0.11, 1.0};
    s.opacityUnit = 1.0;
    {
        // a = 0: nothing accumulates, no threshold but 0 is reached, no NaN from log1p(-0)
        RayRecord rec;
        RayAccumulator acc(s, rec, 0.0, true, 1.0);
        for (int i = 0; i <= 10; ++i) EXPECT_TRUE(acc.addPoint(i * 0.5, Rgba{1, 1, 1, 0}));
        acc.finishImage();
        EXPECT_EQ(rec.color.a, 0.0f);
        EXPECT_EQ(rec.color.r, 0.0f);
        EXPECT_TRUE(rec.tau[0].reached);
        EXPECT_FALSE(rec.tau[1].reached);
        EXPECT_FALSE(rec.tau[2].reached);
    }
    {
        // a = 1: the first segment is opaque (T = 0, no pow(0, 0)): A = 1
        // exactly, the colour is the segment's, every threshold is reached at its start, and the
        // ray stops (stop opacity 1 stops only at A = 1)
        RayRecord rec;
        RayAccumulator acc(s, rec, 2.0, true, 1.0);
        EXPECT_TRUE(acc.addPoint(2.0, Rgba{0.25f, 0.5f, 1.0f, 1.0f}));
        EXPECT_FALSE(acc.addPoint(2.5, Rgba{0.25f, 0.5f, 1.0f, 1.0f}));
        acc.finishImage();
        EXPECT_EQ(rec.color.a, 1.0f);
        EXPECT_EQ(rec.color.r, 0.25f);
        EXPECT_EQ(rec.color.b, 1.0f);
        for (int i = 0; i < 3; ++i) {
            EXPECT_TRUE(rec.tau[i].reached) << i;
            EXPECT_EQ(rec.tau[i].eyeDist, 2.0) << i;
            EXPECT_EQ(rec.tau[i].volDist, 0.0) << i;
        }
    }
    {
        // The mean of a = 1 and a = 0 is 0.5: finite; a just below 1 (the largest float
        // below 1) and a tiny a over a huge length stay exact in log space
        const float below1 = std::nextafter(1.0f, 0.0f);
        for (const auto& c : {std::pair<float, double>{below1, 1.0}, {1e-30f, 1e30},
                              {1e-7f, 1e7}, {0.5f, 1e-300}}) {
            RayRecord rec;
            IntegratorSettings one = s;
            one.thresholds = {0.11};
            RayAccumulator acc(one, rec, 0.0, true, 1.0);
            acc.addPoint(0.0, Rgba{1, 1, 1, c.first});
            acc.addPoint(c.second, Rgba{1, 1, 1, c.first});
            acc.finishImage();
            const double expected = -std::expm1(c.second * std::log1p(-double(c.first)));
            EXPECT_NEAR(rec.color.a, expected, 1e-6 * std::max(expected, 1e-30)) << c.first;
            EXPECT_TRUE(std::isfinite(rec.color.a));
        }
    }
}

TEST(Stability, SegmentOpacityClosedFormsAgreeWithTheDefinition)
{
    // alpha = 1 - (1 - a)^r: the closed forms for r = 1, 1/2, 1/4, 2 (and r within 1e-12 of
    // them), and the log1p/expm1 form otherwise, against long-double log1p/expm1, relative
    // 1e-14, for a from 1e-300 (no cancellation) to 1; trans = (1 - a)^r to 3e-16 absolute
    for (double r : {1.0, 0.5, 0.25, 2.0, 1.0 + 4e-13, 0.5 - 1e-13, 0.37, 3.0, 1e-9, 1e6}) {
        for (double a : {1e-300, 1e-17, 1e-12, 1e-6, 0.01, 0.3, 0.5, 0.9, 0.999999, 1.0}) {
            const SegmentOpacity seg = segmentOpacity(a, r);
            const long double rr = (long double)r;
            const long double trans = a >= 1.0 ? 0.0L : std::exp(rr * std::log1p(-(long double)a));
            const long double alpha = a >= 1.0 ? 1.0L : -std::expm1(rr * std::log1p(-(long double)a));
            // r within 1e-12 of a closed form is treated as exact: a relative change < 1e-12
            const bool near = r == 1.0 + 4e-13 || r == 0.5 - 1e-13;
            const double rel = near ? 1e-12 : 1e-14;
            EXPECT_NEAR(seg.alpha, double(alpha), rel * double(alpha) + 1e-300) << "a=" << a << " r=" << r;
            EXPECT_NEAR(seg.trans, double(trans), 3e-16 + rel) << "a=" << a << " r=" << r;
            EXPECT_TRUE(seg.alpha >= 0.0 && seg.alpha <= 1.0);
        }
    }
    // a = 1 is opaque for every length
    for (double r : {1.0, 0.5, 0.25, 2.0, 0.37}) {
        EXPECT_EQ(segmentOpacity(1.0, r).alpha, 1.0) << r;
        EXPECT_EQ(segmentOpacity(1.0, r).trans, 0.0) << r;
    }
}

TEST(Stability, OpaqueAndTransparentTransferFunctionsThroughEveryAlgorithm)
{
    const Volume vol = haloBox({5, 5, 5}, 0.5f);
    const Camera cam = rayCamera(Vec3d(2.1, 1.7, 10.0), Vec3d(0.1, 0.05, -1.0));
    for (const std::string& spec : everyAlgorithm()) {
        SCOPED_TRACE(spec);
        const OneRay opaque = integrateOne(vol, spec, cam, constantTf({0.2f, 0.4f, 0.6f, 1.0f}),
                                           settings(1.0, {0.0, 0.11, 1.0}));
        expectFinite(opaque.rec);
        EXPECT_EQ(opaque.rec.color.a, 1.0f);
        EXPECT_NEAR(opaque.rec.color.g, 0.4f, 1e-7);
        for (int i = 0; i < 3; ++i) {
            EXPECT_TRUE(opaque.rec.tau[i].reached);
            EXPECT_EQ(opaque.rec.tau[i].volDist, 0.0);
        }
        const OneRay clear = integrateOne(vol, spec, cam, constantTf({0.2f, 0.4f, 0.6f, 0.0f}),
                                          settings(1.0, {0.0, 0.11, 1.0}));
        expectFinite(clear.rec);
        EXPECT_EQ(clear.rec.color.a, 0.0f);
        EXPECT_EQ(clear.rec.color.r, 0.0f);
        EXPECT_TRUE(clear.rec.tau[0].reached);
        EXPECT_FALSE(clear.rec.tau[1].reached);
        EXPECT_FALSE(clear.rec.tau[2].reached);
    }
}

// ------------------------------------------------------------------------------------------
// Step sizes and sample counts

TEST(Stability, TinyStepsOnAShortRay)
{
    // The ramp scene at 3^3 (voxel 0.5 world): a ray of 2 voxels sampled every 1e-4 voxels
    // (20001 samples) matches the exact answer to float precision
    const auto s = makeAnalyticScene("ramp");
    const Volume vol = s->makeVolume(3);
    const Camera cam = rayCamera(Vec3d(0.4, 0.6, 3.0), Vec3d(0, 0, -1));
    const OneRay r = integrateOne(vol, "regular:step=0.0001", cam, s->tf(), s->renderSettings({0.11}, 1));
    const ExactRay e = s->exact(cam.ray(0, 0), {0.11});
    expectFinite(r.rec);
    EXPECT_NEAR(double(r.rec.nSamples), 20001.0, 1.0);
    EXPECT_NEAR(r.rec.color.a, e.rgba[3], 1e-6);
    EXPECT_NEAR(r.rec.color.r, e.rgba[0], 1e-6);
    EXPECT_NEAR(r.rec.color.b, e.rgba[2], 1e-6);
    EXPECT_NEAR(r.rec.tau[0].volDist, e.volDist[0], 1e-6);
    // Strictly increasing sample times, none closer than a tenth of the step
    const double dt = 0.0001 * 0.5;
    for (size_t i = 1; i < r.samples.size(); ++i) {
        ASSERT_GT(r.samples[i].t - r.samples[i - 1].t, 0.1 * dt) << i;
    }
}

TEST(Stability, HugeStepsLargerThanTheVolume)
{
    // Steps of 1e3 and 1e12 voxels: only the entry and the exit are sampled; one segment with
    // the mean of their opacities, corrected for the whole chord
    const auto s = makeAnalyticScene("ramp");
    const Volume vol = s->makeVolume(9);
    const Camera cam = rayCamera(Vec3d(0.1, 0.2, 3.0), Vec3d(0.3, 0.2, -1.0));
    const WsRay ray = cam.ray(0, 0);
    double t0, t1;
    ASSERT_TRUE(clipWorldRay(ray, s->wsMin(), s->wsMax(), t0, t1));
    const Rgba c0 = s->tf()(float(s->field(ray.eye() + ray.dir() * t0)));
    const Rgba c1 = s->tf()(float(s->field(ray.eye() + ray.dir() * t1)));
    const double a = 0.5 * (double(c0.a) + double(c1.a));
    const double alpha = beerLambert(a, t1 - t0, s->opacityUnit());
    for (const char* spec : {"regular:step=1000", "regular:step=1e12", "texture:step=1e6,weighted=no"}) {
        SCOPED_TRACE(spec);
        const OneRay r = integrateOne(vol, spec, cam, s->tf(), s->renderSettings({0.11}, 1));
        expectFinite(r.rec);
        EXPECT_EQ(r.rec.nSamples, 2u);
        EXPECT_NEAR(r.rec.color.a, alpha, 2e-6);
        EXPECT_NEAR(r.rec.color.r, alpha * 0.5 * (c0.r + c1.r), 2e-6);
    }
    // The box stays exact
    const auto box = makeAnalyticScene("box");
    const Volume bv = box->makeVolume(9);
    const OneRay r = integrateOne(bv, "regular:step=1e12", cam, box->tf(), box->renderSettings({0.11}, 1));
    const ExactRay e = box->exact(ray, {0.11});
    EXPECT_NEAR(r.rec.color.a, e.rgba[3], 1e-6);
    EXPECT_NEAR(r.rec.tau[0].volDist, e.volDist[0], 1e-6);
}

TEST(Stability, AMillionSamplesOnOneRayDoNotDrift)
{
    // One voxel of a = 0.3 sampled every 1e-6 voxels: 10^6 segments. Opacity, colour and the
    // threshold distance stay within 1e-6 of Beer-Lambert (the transmittance is a product of
    // 10^6 equal doubles, the opacity a sum: relative rounding errors below 1e-10)
    const Volume vol = vdbc::test::constantBox(2, 0.3f);
    const Camera cam = rayCamera(Vec3d(0.5, 0.5, 5.0), Vec3d(0, 0, -1));
    const OneRay r = integrateOne(vol, "regular:step=0.000001", cam, linearTf(), settings());
    expectFinite(r.rec);
    EXPECT_NEAR(double(r.rec.nSamples), 1e6 + 1.0, 1.0);
    EXPECT_NEAR(r.rec.color.a, 0.3, 1e-6);
    EXPECT_NEAR(r.rec.color.r, 0.3 * 0.3, 1e-6);
    EXPECT_NEAR(r.rec.tau[0].volDist, std::log(0.89) / std::log(0.7), 1e-6);
    // The accumulated opacity recorded along the ray follows 1 - 0.7^s everywhere
    double worst = 0.0;
    for (size_t i = 0; i < r.samples.size(); i += 997) {
        const double sDist = r.samples[i].t - r.rec.entry;
        worst = std::max(worst, std::abs(double(r.samples[i].accum) - beerLambert(0.3, sDist, 1.0)));
    }
    EXPECT_LT(worst, 1e-6);
}

// ------------------------------------------------------------------------------------------
// Positions and directions

TEST(Stability, EyeFarFromTheOriginKeepsTheSamplePlacement)
{
    // The same view from 10, 1e4 and 1e6 world units away (orthographic): sample counts equal,
    // threshold distances and colours within float precision of the near view
    const auto s = makeAnalyticScene("gaussian");
    const Volume vol = s->makeVolume(9);
    const Vec3d centre(0.5), dir = Vec3d(0.3, -0.4, -1.0).unit();
    auto render = [&](double dist, const std::string& spec) {
        CameraSpec c;
        c.width = c.height = 4;
        c.eye = centre - dir * dist;
        c.lookat = centre;
        c.orthoWidth = 0.8;
        return vdbc::test::renderScene(*s, vol, spec, makeCamera(c, s->wsMin(), s->wsMax()), 1);
    };
    for (const char* spec : {"regular", "cellface", "texture", "shearwarp"}) {
        SCOPED_TRACE(spec);
        const SideResult near = render(10.0, spec);
        for (double dist : {1e4, 1e6}) {
            SCOPED_TRACE(dist);
            const SideResult far = render(dist, spec);
            for (size_t p = 0; p < 16; ++p) {
                EXPECT_EQ(far.image.find("A.nSamples")->data[p], near.image.find("A.nSamples")->data[p]);
                const float vf = far.image.find("A.tau0.volDist")->data[p];
                const float vn = near.image.find("A.tau0.volDist")->data[p];
                EXPECT_EQ(std::isnan(vf), std::isnan(vn)) << p;
                if (!std::isnan(vn)) {
                    EXPECT_NEAR(vf, vn, 1e-5) << p;
                }
                EXPECT_NEAR(far.image.find("A.A")->data[p], near.image.find("A.A")->data[p], 1e-6);
                EXPECT_NEAR(far.image.find("A.entryDist")->data[p] - float(dist),
                            near.image.find("A.entryDist")->data[p] - 10.0f, 0.1); // float output
            }
        }
    }
}

TEST(Stability, VolumeFarFromTheOriginRendersLikeAtTheOrigin)
{
    // The same linear field at origin 0 and translated by (1e6, -1e6, 5e5), seen by cameras
    // translated alike: the same images (index-space sampling is translation-invariant)
    auto f = [](int i, int j, int k) { return float(i + 2 * j + 3 * k) / 24.0f; };
    const Vec3d off(1e6, -1e6, 5e5);
    const Volume a = vdbc::test::denseVolume(5, 5, 5, f);
    const Volume b = vdbc::test::denseVolume(5, 5, 5, f, 1.0, {off[0], off[1], off[2]});
    for (const char* spec : {"regular:step=0.3", "cellface", "texture", "shearwarp", "projection"}) {
        SCOPED_TRACE(spec);
        CameraSpec c;
        c.width = c.height = 4;
        c.viewDir = Vec3d(0.2, 0.3, -1.0);
        const SideResult ra = renderSide(a, parseAlgorithmSpec(spec), makeCamera(c, Vec3d(0.0), Vec3d(4.0)),
                                         linearTf(), settings(), "A");
        const SideResult rb = renderSide(b, parseAlgorithmSpec(spec),
                                         makeCamera(c, off, off + Vec3d(4.0)), linearTf(), settings(), "A");
        for (const char* ch : {"A.A", "A.R", "A.nSamples", "A.tau0.volDist"}) {
            for (size_t p = 0; p < 16; ++p) {
                const float x = rb.image.find(ch)->data[p], y = ra.image.find(ch)->data[p];
                EXPECT_EQ(std::isnan(x), std::isnan(y)) << ch << p;
                if (!std::isnan(y)) {
                    EXPECT_NEAR(x, y, 1e-5) << ch << p;
                }
            }
        }
    }
}

TEST(Stability, SplatDepthOrderIsTranslationInvariant)
{
    auto f = [](int i, int j, int k) { return float(i + 2 * j + 3 * k) / 24.0f; };
    const Vec3d off(1e6, -1e6, 5e5);
    const Volume a = vdbc::test::denseVolume(5, 5, 5, f);
    const Volume b = vdbc::test::denseVolume(5, 5, 5, f, 1.0, {off[0], off[1], off[2]});
    CameraSpec c;
    c.width = c.height = 4;
    c.viewDir = Vec3d(0.2, 0.3, -1.0);
    const SideResult ra = renderSide(a, parseAlgorithmSpec("splat"), makeCamera(c, Vec3d(0.0), Vec3d(4.0)),
                                     linearTf(), settings(), "A");
    const SideResult rb = renderSide(b, parseAlgorithmSpec("splat"), makeCamera(c, off, off + Vec3d(4.0)),
                                     linearTf(), settings(), "A");
    for (const char* ch : {"A.A", "A.R", "A.nSamples"}) {
        for (size_t p = 0; p < 16; ++p) {
            EXPECT_NEAR(rb.image.find(ch)->data[p], ra.image.find(ch)->data[p], 1e-6) << ch << p;
        }
    }
}

TEST(Stability, CellFaceCountsEveryCrossingOnceOnFacesEdgesAndVertices)
{
    // Index-space rays in the box [0, 8]^3 whose direction has zero components, that run
    // inside a cell face or along a cell edge, or pass through cell vertices: the samples are
    // exactly the distinct plane crossings (no duplicate, none dropped)
    struct Case
    {
        Vec3d eye, dir;
        size_t expected; ///< by hand
    };
    const Case cases[] = {
        {Vec3d(3.0, 2.5, 10.0), Vec3d(0, 0, -1), 9},        // inside the face x = 3
        {Vec3d(3.0, 2.0, 10.0), Vec3d(0, 0, -1), 9},        // along the edge x = 3, y = 2
        {Vec3d(0.0, 0.0, 0.0), Vec3d(1, 1, 1), 9},          // through every vertex (i, i, i)
        {Vec3d(0.0, 2.0, 0.0), Vec3d(1, 0, 1), 9},          // in the face y = 2, through vertices
        {Vec3d(0.0, 2.0, 0.0), Vec3d(1, 0, 2), 9},          // x-crossings coincide with even z
        {Vec3d(-1.0, 4.0, -2.0), Vec3d(1, 0, 2), 9},        // the same, entering at z = 0
        {Vec3d(0.5, -1.0, 8.0), Vec3d(0, 1, 0), 9},         // inside the domain's face z = 8
        {Vec3d(0.0, 0.0, 8.0), Vec3d(1, 1, 0), 9},          // along the face diagonal of z = 8
        {Vec3d(0.25, 0.5, 0.0), Vec3d(1, 2, 4), 0},         // generic: brute force only
        {Vec3d(8.0, 8.0, 8.0), Vec3d(-3, -2, -1), 0},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(::testing::Message() << "eye " << c.eye << " dir " << c.dir);
        const IsRay ray{c.eye, c.dir};
        double t0, t1;
        ASSERT_TRUE(clipToBox(ray, Vec3d(0.0), Vec3d(8.0), t0, t1));
        std::vector<double> ts;
        std::vector<Vec3d> ps;
        CellFaceSampling{}.march(ray, t0, t1, [&](double t, const Vec3d& p) {
            ts.push_back(t);
            ps.push_back(p);
            return true;
        });
        const size_t brute = bruteForceCrossings(ray, t0, t1);
        EXPECT_EQ(ts.size(), brute);
        if (c.expected) {
            EXPECT_EQ(ts.size(), c.expected);
        }
        for (size_t i = 1; i < ts.size(); ++i) EXPECT_GT(ts[i] - ts[i - 1], 1e-7) << i;
        // Every sample between the entry and the exit is snapped exactly onto a plane
        for (size_t i = 1; i + 1 < ps.size(); ++i) {
            const Vec3d& p = ps[i];
            bool onPlane = false;
            for (int a = 0; a < 3; ++a) onPlane = onPlane || p[a] == std::round(p[a]);
            EXPECT_TRUE(onPlane) << p;
        }
    }
}

TEST(Stability, DenormalAndZeroDirectionComponents)
{
    // A direction component of 1e-320 (its inverse overflows to inf; 0 * inf = NaN in the slab
    // test) on the domain's face plane: the ray is inside the slab, clipped by the other axes
    const IsRay ray{Vec3d(0.0, 1.0, 10.0), Vec3d(1e-320, 0.0, -1.0)};
    double t0, t1;
    ASSERT_TRUE(clipToBox(ray, Vec3d(0.0), Vec3d(8.0), t0, t1));
    EXPECT_EQ(t0, 2.0);
    EXPECT_EQ(t1, 10.0);
    std::vector<double> ts;
    CellFaceSampling{}.march(ray, t0, t1, [&](double t, const Vec3d&) {
        ts.push_back(t);
        return true;
    });
    EXPECT_EQ(ts.size(), 9u);
    RegularSampling reg{0.5};
    size_t n = 0;
    reg.march(ray, t0, t1, [&](double t, const Vec3d& p) {
        EXPECT_TRUE(std::isfinite(t) && std::isfinite(p[0]));
        ++n;
        return true;
    });
    EXPECT_EQ(n, 17u);
}

TEST(Stability, GrazingRaysThatTouchTheBox)
{
    // Domain [0, 4]^3 of a = 0.3 per voxel. (1) a ray touching only the corner (0, 0, 0), (2)
    // one touching only the edge x = z = 0: zero-length chords, A = 0; (3) a ray inside the
    // top face z = 4: the chord is in the face, A = Beer-Lambert of its length
    const Volume vol = haloBox({5, 5, 5}, 0.3f);
    struct Case
    {
        Vec3d eye, dir;
    };
    const Case cases[] = {{Vec3d(-1, 1, 0), Vec3d(1, -1, 0)},
                          {Vec3d(-1, 2, 1), Vec3d(1, 0, -1)},
                          {Vec3d(-1, 1.3, 4), Vec3d(1, 0.4, 0)}};
    for (const Case& c : cases) {
        const Camera cam = rayCamera(c.eye, c.dir);
        const double L = chordOf(vol, cam.ray(0, 0));
        for (const std::string& spec : everyAlgorithm()) {
            SCOPED_TRACE(::testing::Message() << spec << " eye " << c.eye << " dir " << c.dir);
            const OneRay r = integrateOne(vol, spec, cam, linearTf(), settings());
            expectFinite(r.rec);
            EXPECT_TRUE(r.rec.hit);
            EXPECT_NEAR(r.rec.exit - r.rec.entry, L, 1e-12);
            EXPECT_NEAR(r.rec.color.a, beerLambert(0.3, L, 1.0), 2e-6);
        }
    }
}

TEST(Stability, ZeroLengthSegments)
{
    // Repeated sample times (d = 0) add nothing, even with a = 1, and cross no threshold
    IntegratorSettings s;
    s.thresholds = {0.11};
    RayRecord rec;
    RayAccumulator acc(s, rec, 0.0, true, 1.0);
    acc.addPoint(1.0, Rgba{1, 1, 1, 1});
    acc.addPoint(1.0, Rgba{1, 1, 1, 1});
    acc.addPoint(1.0, Rgba{1, 0, 0, 0.5f});
    EXPECT_EQ(acc.opacity(), 0.0f);
    EXPECT_FALSE(rec.tau[0].reached);
    acc.addPoint(3.0, Rgba{1, 0, 0, 0.5f});
    acc.finishImage();
    EXPECT_NEAR(rec.color.a, 0.75, 1e-7);
    EXPECT_NEAR(rec.color.r, 0.75, 1e-7);
    EXPECT_NEAR(rec.tau[0].volDist, 1.0 + std::log(0.89) / std::log(0.5), 1e-12);
    // Regular sampling: an exit within 1e-9 steps of a regular position replaces it (no
    // near-zero segment), a span of zero length gives one sample
    const IsRay ray{Vec3d(0, 0, 0), Vec3d(1, 0, 0)};
    size_t n = 0;
    RegularSampling{0.5}.march(ray, 0.0, 2.0 * (1.0 + 1e-13), [&](double, const Vec3d&) {
        ++n;
        return true;
    });
    EXPECT_EQ(n, 5u);
    n = 0;
    RegularSampling{0.5}.march(ray, 1.0, 1.0, [&](double, const Vec3d&) {
        ++n;
        return true;
    });
    EXPECT_EQ(n, 1u);
}

// ------------------------------------------------------------------------------------------
// Values

TEST(Stability, ValuesAtTheControlPointsAndOutsideTheRange)
{
    // Values exactly at the TF's control points classify to the point; values below and above
    // the range clamp to the first and last point
    const TransferFunction tf({{0.0f, {0.1f, 0, 0, 0.1f}},
                               {0.25f, {0.2f, 0, 0, 0.2f}},
                               {0.5f, {0.3f, 0, 0, 0.05f}},
                               {1.0f, {0.9f, 0, 0, 0.4f}}},
                              "points");
    const Camera cam = rayCamera(Vec3d(2.2, 1.9, 10.0), Vec3d(0.05, 0.1, -1.0));
    struct Case
    {
        float value;
        float r, a;
    };
    // (u = 0 itself cannot be a volume of zeros: volumeFromDense refuses all-background data;
    // -3 and -1e30 clamp to it)
    const Case cases[] = {{0.25f, 0.2f, 0.2f},  {0.5f, 0.3f, 0.05f}, {1.0f, 0.9f, 0.4f},
                          {-3.0f, 0.1f, 0.1f},  {7.0f, 0.9f, 0.4f},  {-1e30f, 0.1f, 0.1f},
                          {1e30f, 0.9f, 0.4f}};
    for (const Case& c : cases) {
        const Volume vol = haloBox({5, 5, 5}, c.value);
        const double L = chordOf(vol, cam.ray(0, 0));
        for (const std::string& spec : everyAlgorithm()) {
            SCOPED_TRACE(::testing::Message() << spec << " value " << c.value);
            const OneRay r = integrateOne(vol, spec, cam, tf, settings());
            expectFinite(r.rec);
            const double A = beerLambert(c.a, L, 1.0);
            EXPECT_NEAR(r.rec.color.a, A, 2e-6);
            EXPECT_NEAR(r.rec.color.r, c.r * A, 2e-6);
        }
    }
}

TEST(Stability, NonFiniteDataUnderNanPolicyZero)
{
    std::vector<float> v(5 * 5 * 5, 0.5f), z = v;
    const size_t bad[] = {0, 31, 62, 93, 124};
    v[bad[0]] = std::numeric_limits<float>::quiet_NaN();
    v[bad[1]] = kInfF;
    v[bad[2]] = -kInfF;
    v[bad[3]] = std::numeric_limits<float>::signaling_NaN();
    v[bad[4]] = -std::numeric_limits<float>::quiet_NaN();
    for (size_t i : bad) z[i] = 0.0f;
    EXPECT_THROW(volumeFromDense(v.data(), {5, 5, 5}, {1, 1, 1}, {0, 0, 0}, NanPolicy::Error, "m",
                                 "raw", "f32"),
                 InputError);
    const Volume a = volumeFromDense(v.data(), {5, 5, 5}, {1, 1, 1}, {0, 0, 0}, NanPolicy::Zero,
                                     "m", "raw", "f32");
    const Volume b = volumeFromDense(z.data(), {5, 5, 5}, {1, 1, 1}, {0, 0, 0}, NanPolicy::Error,
                                     "m", "raw", "f32");
    EXPECT_EQ(a.nonFiniteCount, 5u);
    EXPECT_EQ(a.minValue, 0.0f);
    EXPECT_EQ(a.maxValue, 0.5f);
    CameraSpec c;
    c.width = c.height = 6;
    c.viewDir = Vec3d(0.3, -0.2, -1.0);
    const Camera cam = makeCamera(c, Vec3d(0.0), Vec3d(4.0));
    for (const std::string& spec : everyAlgorithm()) {
        SCOPED_TRACE(spec);
        const SideResult ra = renderSide(a, parseAlgorithmSpec(spec), cam, linearTf(), settings(), "A");
        const SideResult rb = renderSide(b, parseAlgorithmSpec(spec), cam, linearTf(), settings(), "A");
        for (size_t ch = 0; ch < ra.image.channels.size(); ++ch) {
            const auto& x = ra.image.channels[ch].data;
            const auto& y = rb.image.channels[ch].data;
            for (size_t p = 0; p < x.size(); ++p) {
                if (std::isnan(y[p])) {
                    EXPECT_TRUE(std::isnan(x[p]));
                    continue;
                }
                EXPECT_TRUE(std::isfinite(x[p]));
                ASSERT_EQ(x[p], y[p]) << ra.image.channels[ch].name << " pixel " << p;
            }
        }
    }
}

TEST(Stability, VoxelSizesFromMicroToMegaAndNonUniformScale)
{
    // A constant box of a = 0.3 per unit, the opacity unit one voxel: for every voxel size the
    // opacity of a ray is Beer-Lambert of its chord in voxels, the threshold distance scales
    // with the voxel. OpenVDB's scale maps need a determinant >= 3e-15, i.e. isotropic voxels
    // of at least 1.45e-5: smaller ones are an input error naming the file, not an internal one
    for (double vs : {2e-5, 1e-3, 1.0, 1e3, 1e6}) {
        const Volume vol = haloBox({5, 5, 5}, 0.3f, {vs, vs, vs});
        const Camera cam = rayCamera(Vec3d(2.1, 1.8, 10.0) * vs, Vec3d(0.1, 0.2, -1.0));
        const double L = chordOf(vol, cam.ray(0, 0));
        EXPECT_GT(L, 3.9 * vs);
        for (const std::string& spec : everyAlgorithm()) {
            SCOPED_TRACE(::testing::Message() << spec << " voxel " << vs);
            const OneRay r = integrateOne(vol, spec, cam, linearTf(), settings(vs));
            expectFinite(r.rec);
            EXPECT_NEAR(r.rec.color.a, beerLambert(0.3, L, vs), 2e-6);
            EXPECT_NEAR(r.rec.tau[0].volDist / vs, std::log(0.89) / std::log(0.7), 1e-5);
        }
    }
    for (double vs : {1e-6, 1e-5}) {
        std::vector<float> v(8, 0.3f);
        try {
            volumeFromDense(v.data(), {2, 2, 2}, {vs, vs, vs}, {0, 0, 0}, NanPolicy::Error,
                            "tiny.raw", "raw", "f32");
            FAIL() << "no exception for voxel size " << vs;
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("'tiny.raw'"), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find("voxel size"), std::string::npos) << e.what();
        }
    }
    // Non-uniform spacing (1, 2, 0.5) x vs: axis rays cross 4, 8 and 2 units; oblique rays
    // their world chord
    for (double vs : {1e-4, 1.0, 1e6}) {
        const Volume vol = haloBox({5, 5, 5}, 0.3f, {vs, 2 * vs, 0.5 * vs});
        const Vec3d c = Vec3d(2.1 * vs, 4.3 * vs, 0.9 * vs);
        for (const Vec3d& dir : {Vec3d(0, 0, -1), Vec3d(-1, 0, 0), Vec3d(0, -1, 0), Vec3d(0.3, -0.5, -1)}) {
            const Camera cam = rayCamera(c - dir.unit() * (20.0 * vs), dir);
            const double L = chordOf(vol, cam.ray(0, 0));
            for (const std::string& spec : everyAlgorithm()) {
                SCOPED_TRACE(::testing::Message() << spec << " voxel " << vs << " dir " << dir);
                const OneRay r = integrateOne(vol, spec, cam, linearTf(), settings(vs));
                expectFinite(r.rec);
                EXPECT_NEAR(r.rec.color.a, beerLambert(0.3, L, vs), 2e-6);
            }
        }
    }
}

TEST(Stability, OneVoxelVolumeAndOneVoxelThickSlab)
{
    // One voxel: the domain is a point; every ray misses it or has a zero-length chord
    {
        std::vector<float> v{0.7f};
        const Volume vol = volumeFromDense(v.data(), {1, 1, 1}, {1, 1, 1}, {0, 0, 0},
                                           NanPolicy::Error, "m", "raw", "f32");
        for (Projection proj : {Projection::Orthographic, Projection::Perspective}) {
            CameraSpec c;
            c.projection = proj;
            c.width = c.height = 3;
            c.viewDir = Vec3d(0.2, 0.1, -1.0);
            const Camera cam = makeCamera(c, Vec3d(0.0), Vec3d(0.0));
            for (const std::string& spec : everyAlgorithm()) {
                SCOPED_TRACE(spec);
                const SideResult r = renderSide(vol, parseAlgorithmSpec(spec), cam, linearTf(), settings(), "A");
                for (const char* ch : {"A.R", "A.A", "A.nSamples"}) {
                    for (float x : r.image.find(ch)->data) {
                        EXPECT_TRUE(std::isfinite(x)) << ch;
                        if (ch[2] != 'n') {
                            EXPECT_EQ(x, 0.0f) << ch;
                        }
                    }
                }
            }
        }
    }
    // A 1 x 5 x 5 slab: rays crossing it have zero-length chords (A = 0); a ray inside its
    // plane x = 0 integrates its chord
    {
        const Volume vol = haloBox({1, 5, 5}, 0.3f);
        const Camera across = rayCamera(Vec3d(-3.0, 2.2, 1.9), Vec3d(1.0, 0.1, 0.05));
        const Camera inside = rayCamera(Vec3d(0.0, 1.1, 10.0), Vec3d(0.0, 0.2, -1.0));
        const double L = chordOf(vol, inside.ray(0, 0));
        EXPECT_GT(L, 3.0);
        for (const std::string& spec : everyAlgorithm()) {
            SCOPED_TRACE(spec);
            const OneRay a = integrateOne(vol, spec, across, linearTf(), settings());
            expectFinite(a.rec);
            EXPECT_EQ(a.rec.color.a, 0.0f);
            const OneRay b = integrateOne(vol, spec, inside, linearTf(), settings());
            expectFinite(b.rec);
            EXPECT_NEAR(b.rec.color.a, beerLambert(0.3, L, 1.0), 2e-6);
        }
    }
}

TEST(Stability, ThresholdsZeroAndOne)
{
    // tau = 0 is reached at the entry by the first sample; tau = 1 only by an opaque segment
    const Volume vol = haloBox({5, 5, 5}, 0.3f);
    const Camera cam = rayCamera(Vec3d(2.2, 1.9, 10.0), Vec3d(0.05, 0.1, -1.0));
    for (const std::string& spec : everyAlgorithm()) {
        SCOPED_TRACE(spec);
        const OneRay r = integrateOne(vol, spec, cam, linearTf(), settings(1.0, {0.0, 1.0}));
        expectFinite(r.rec);
        EXPECT_TRUE(r.rec.tau[0].reached);
        EXPECT_EQ(r.rec.tau[0].samples, 1u);
        EXPECT_EQ(r.rec.tau[0].volDist, 0.0);
        EXPECT_EQ(r.rec.tau[0].eyeDist, r.rec.entry);
        EXPECT_FALSE(r.rec.tau[1].reached);
    }
    // Through the image planes: NaN where not reached, 0/1 in the reached channel
    CameraSpec c;
    c.width = c.height = 4;
    c.viewDir = Vec3d(0.1, 0.2, -1.0);
    const SideResult img = renderSide(vol, parseAlgorithmSpec("regular"),
                                      makeCamera(c, Vec3d(0.0), Vec3d(4.0)), linearTf(),
                                      settings(1.0, {0.0, 1.0}), "A");
    for (size_t p = 0; p < 16; ++p) {
        if (img.hitMask[p]) {
            EXPECT_EQ(img.image.find("A.tau0.volDist")->data[p], 0.0f);
            EXPECT_EQ(img.image.find("A.tau0.reached")->data[p], 1.0f);
        }
        EXPECT_TRUE(std::isnan(img.image.find("A.tau1.volDist")->data[p]));
        EXPECT_EQ(img.image.find("A.tau1.reached")->data[p], 0.0f);
    }
}
