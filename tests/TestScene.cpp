// Camera, transfer function, algorithm specs and image metrics.
#include <vdbc/scene/Algorithm.h>
#include <vdbc/scene/Camera.h>
#include <vdbc/core/Exceptions.h>
#include <vdbc/compare/Metrics.h>
#include <vdbc/scene/TransferFunction.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

using namespace vdbc;

TEST(Camera, OrthographicPixelCentres)
{
    // 4x2 pixels, half width 2: pixel centres at u = -1.5, -0.5, 0.5, 1.5; v = 0.5, -0.5
    const Camera cam(Projection::Orthographic, 4, 2, Vec3d(0, 0, 10), Vec3d(0, 0, -1),
                     Vec3d(0, 1, 0), 2.0);
    const WsRay r = cam.ray(0, 0);
    EXPECT_NEAR(r.eye()[0], -1.5, 1e-12);
    EXPECT_NEAR(r.eye()[1], 0.5, 1e-12);
    EXPECT_NEAR(r.eye()[2], 10.0, 1e-12);
    EXPECT_NEAR(r.dir()[2], -1.0, 1e-12);
    const WsRay q = cam.ray(3, 1);
    EXPECT_NEAR(q.eye()[0], 1.5, 1e-12);
    EXPECT_NEAR(q.eye()[1], -0.5, 1e-12);
}

TEST(Camera, PerspectiveRaysStartAtTheEye)
{
    // 90 degree horizontal fov: the right edge of the image is at 45 degrees
    const Camera cam(Projection::Perspective, 2, 2, Vec3d(1, 2, 3), Vec3d(0, 0, -1),
                     Vec3d(0, 1, 0), std::tan(M_PI / 4));
    const WsRay r = cam.ray(1, 0);
    EXPECT_NEAR((r.eye() - Vec3d(1, 2, 3)).length(), 0.0, 1e-12);
    EXPECT_NEAR(r.dir().length(), 1.0, 1e-12);
    // pixel centre u = 0.5, v = 0.5 -> direction (0.5, 0.5, -1) normalised
    const Vec3d d = Vec3d(0.5, 0.5, -1).unit();
    EXPECT_NEAR((r.dir() - d).length(), 0.0, 1e-12);
}

TEST(Camera, AutomaticFramingFitsTheBoundingSphere)
{
    CameraSpec spec;
    spec.width = 100;
    spec.height = 50;
    spec.viewDir = Vec3d(0, 0, -1);
    const Camera cam = makeCamera(spec, Vec3d(0.0), Vec3d(2.0));
    const double r = std::sqrt(3.0);
    // the shorter side (height) spans the sphere's diameter: half height = r
    EXPECT_NEAR(cam.halfWidth() * 50.0 / 100.0, r, 1e-12);
    EXPECT_NEAR((cam.eye() - Vec3d(1, 1, 1 + r)).length(), 0.0, 1e-12);
    // Looking straight down the default up vector: up becomes +z, so right = forward x up =
    // (0,-1,0) x (0,0,1) = (-1,0,0). Ray of pixel (x, y): origin eye + u right + v up with
    // u = ((x + 0.5) / 50 - 1) hw, v = (1 - (y + 0.5) / 25) hw / 2, hw = 2 sqrt 3 (the
    // height spans the diameter), eye = centre + (0, r, 0); direction (0, -1, 0)
    spec.viewDir = Vec3d(0, -1, 0);
    const Camera down = makeCamera(spec, Vec3d(0.0), Vec3d(2.0));
    const double hw = 2.0 * r;
    for (const auto& [x, y] : {std::pair<int, int>{0, 0}, {99, 49}, {37, 11}}) {
        const double u = ((x + 0.5) / 50.0 - 1.0) * hw, v = (1.0 - (y + 0.5) / 25.0) * hw * 0.5;
        const WsRay ray = down.ray(x, y);
        EXPECT_NEAR((ray.eye() - Vec3d(1.0 - u, 1.0 + r, 1.0 + v)).length(), 0.0, 1e-12) << x << "," << y;
        EXPECT_NEAR((ray.dir() - Vec3d(0, -1, 0)).length(), 0.0, 1e-12) << x << "," << y;
    }
    // Perspective, the same view, fov 60: every ray starts at the eye, r / sin(h) from the
    // centre, where h is the shorter side's half angle (tan h = tan 30 deg / 2: the sphere
    // fits it), and points along forward + u right + v up with u, v in units of tan 30 deg
    spec.projection = Projection::Perspective;
    spec.fovDegrees = 60.0;
    const Camera persp = makeCamera(spec, Vec3d(0.0), Vec3d(2.0));
    const double t = std::tan(M_PI / 6.0), tMin = 0.5 * t;
    const double dist = r / (tMin / std::sqrt(1.0 + tMin * tMin));
    for (const auto& [x, y] : {std::pair<int, int>{0, 0}, {99, 49}, {60, 3}}) {
        const double u = ((x + 0.5) / 50.0 - 1.0) * t, v = (1.0 - (y + 0.5) / 25.0) * t * 0.5;
        const WsRay ray = persp.ray(x, y);
        EXPECT_NEAR((ray.eye() - Vec3d(1.0, 1.0 + dist, 1.0)).length(), 0.0, 1e-12) << x << "," << y;
        EXPECT_NEAR((ray.dir() - Vec3d(-u, -1.0, v).unit()).length(), 0.0, 1e-12) << x << "," << y;
    }
    spec.projection = Projection::Orthographic;
    spec.viewDir = Vec3d(0, 0, 0);
    EXPECT_THROW(makeCamera(spec, Vec3d(0.0), Vec3d(2.0)), UsageError);
}

TEST(TransferFunction, PiecewiseLinearAndClamped)
{
    const TransferFunction tf = TransferFunction::parse(
        "# a comment\n0.2 0 0 0 0\n\n0.6 1 0.5 0.25 0.8  # trailing\n", "test");
    EXPECT_FLOAT_EQ(tf(0.4f).r, 0.5f);
    EXPECT_FLOAT_EQ(tf(0.4f).a, 0.4f);
    EXPECT_FLOAT_EQ(tf(0.0f).a, 0.0f);   // below the first point: its value
    EXPECT_FLOAT_EQ(tf(1.0f).a, 0.8f);   // above the last
    EXPECT_FLOAT_EQ(tf(0.6f).g, 0.5f);   // at a control point
    EXPECT_FLOAT_EQ(tf(NAN).a, 0.0f);
    // The text form parses back to the same function
    const TransferFunction back = TransferFunction::parse(tf.toText(), "again");
    EXPECT_FLOAT_EQ(back(0.5f).b, tf(0.5f).b);
}

TEST(TransferFunction, BinnedLookupEqualsTheLinearSearch)
{
    // operator() starts its search at a per-bin index: it must give exactly what the plain
    // search over the points gives, for points crowded into one bin, spread, at bin edges
    auto plain = [](const TransferFunction& tf, float u) {
        const auto& p = tf.points();
        if (!(u > p.front().u)) return p.front().c;
        if (u >= p.back().u) return p.back().c;
        size_t i = 1;
        while (p[i].u < u) ++i;
        const float w = (u - p[i - 1].u) / (p[i].u - p[i - 1].u);
        return Rgba{p[i - 1].c.r + w * (p[i].c.r - p[i - 1].c.r), p[i - 1].c.g + w * (p[i].c.g - p[i - 1].c.g),
                    p[i - 1].c.b + w * (p[i].c.b - p[i - 1].c.b), p[i - 1].c.a + w * (p[i].c.a - p[i - 1].c.a)};
    };
    const std::vector<std::string> texts = {
        "0 0 0 0 0\n1 1 1 1 1\n",
        "0.5 1 0 0 1\n",                                                    // one point
        "0.1 0 0 0 0\n0.1001 1 0 0 0.5\n0.1002 0 1 0 0.2\n0.1003 0 0 1 1\n0.9 1 1 1 0\n",
        "0 0 0 0 0\n0.25 1 0 0 0.1\n0.5 0 1 0 0.9\n0.75 0 0 1 0.3\n1 1 1 1 1\n", // on bin edges
        "0.00390625 0.2 0.2 0.2 0.2\n0.0078125 1 1 1 1\n0.99 0 0 0 0\n",
    };
    for (const std::string& text : texts) {
        const TransferFunction tf = TransferFunction::parse(text, "binned");
        for (int n = -10; n <= 100010; ++n) {
            const float u = float(n) / 100000.0f;
            const Rgba a = tf(u), b = plain(tf, u);
            ASSERT_EQ(a.r, b.r) << text << " u=" << u;
            ASSERT_EQ(a.g, b.g);
            ASSERT_EQ(a.b, b.b);
            ASSERT_EQ(a.a, b.a);
        }
        for (const ControlPoint& p : tf.points()) {
            for (float u : {p.u, std::nextafter(p.u, 0.0f), std::nextafter(p.u, 1.0f)}) {
                ASSERT_EQ(tf(u).a, plain(tf, u).a) << text << " u=" << u;
            }
        }
    }
}

TEST(TransferFunction, ErrorsNameTheLine)
{
    auto message = [](const std::string& text) {
        try {
            TransferFunction::parse(text, "f.tf");
        } catch (const InputError& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    EXPECT_NE(message("0 0 0 0 0\n0.5 1 1 1\n").find("line 2"), std::string::npos);
    EXPECT_NE(message("0 0 0 0 0\n0.5 1 1 1 x\n").find("'x' is not a number"), std::string::npos);
    EXPECT_NE(message("0.5 0 0 0 0\n0.4 1 1 1 1\n").find("strictly increasing"), std::string::npos);
    EXPECT_NE(message("0 0 0 0 1.2\n").find("[0, 1]"), std::string::npos);
    EXPECT_NE(message("# nothing\n").find("no points"), std::string::npos);
    EXPECT_THROW(TransferFunction::fromPresetOrFile("no-such-preset"), InputError);
    EXPECT_NO_THROW(TransferFunction::fromPresetOrFile("step"));
}

namespace {

/// Opacity exactly 0 over the whole of @a run (sampled densely, both ends and their inner
/// neighbours), and positive just outside each finite end: the run is transparent and no
/// larger run of points is.
void expectTransparentRun(const TransferFunction& tf, std::pair<float, float> run,
                          const std::string& what)
{
    const float inf = std::numeric_limits<float>::infinity();
    // The finite part that operator() can tell apart: below / above the points it is constant
    const float lo = std::isinf(run.first) ? -0.5f : run.first;
    const float hi = std::isinf(run.second) ? 1.5f : run.second;
    ASSERT_LE(lo, hi) << what;
    for (float u : {lo, hi, std::nextafter(lo, hi), std::nextafter(hi, lo), run.first, run.second}) {
        EXPECT_EQ(tf(u).a, 0.0f) << what << " u=" << u;
    }
    for (int n = 0; n <= 20000; ++n) {
        const float u = lo + (hi - lo) * (float(n) / 20000.0f);
        if (!(u >= lo && u <= hi)) continue;
        ASSERT_EQ(tf(u).a, 0.0f) << what << " u=" << u;
        // Every u inside reports the same run
        const auto again = tf.transparentRun(u);
        ASSERT_TRUE(again.has_value()) << what << " u=" << u;
        ASSERT_EQ(again->first, run.first) << what << " u=" << u;
        ASSERT_EQ(again->second, run.second) << what << " u=" << u;
    }
    // Maximal: just outside a finite end the opacity rises (the neighbours are opaque)
    if (run.first != -inf) {
        EXPECT_GT(tf(run.first - 1e-3f).a, 0.0f) << what;
        EXPECT_FALSE(tf.transparentRun(run.first - 1e-3f).has_value()) << what;
    }
    if (run.second != inf) {
        EXPECT_GT(tf(run.second + 1e-3f).a, 0.0f) << what;
        EXPECT_FALSE(tf.transparentRun(run.second + 1e-3f).has_value()) << what;
    }
}

ControlPoint point(float u, float a) { return ControlPoint{u, Rgba{0.2f, 0.5f, 0.7f, a}}; }

} // namespace

TEST(TransferFunction, TransparentRunOfTheDefaultPreset)
{
    // default: points 0 and 0.1 have opacity 0, 0.35 has 0.02: [-inf, 0.1] from u = 0
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    const float inf = std::numeric_limits<float>::infinity();
    for (float u : {0.0f, 0.05f, 0.1f, -1.0f}) {
        const auto run = tf.transparentRun(u);
        ASSERT_TRUE(run.has_value()) << u;
        EXPECT_EQ(run->first, -inf);
        EXPECT_EQ(run->second, 0.1f);
    }
    expectTransparentRun(tf, {-inf, 0.1f}, "default");
    for (float u : {std::nextafter(0.1f, 1.0f), 0.2f, 0.35f, 0.9f, 1.0f, 2.0f}) {
        EXPECT_FALSE(tf.transparentRun(u).has_value()) << u;
        EXPECT_GT(tf(u).a, 0.0f) << u;
    }
}

TEST(TransferFunction, TransparentRunInTheMiddleAtTheEndAndIsolated)
{
    const float inf = std::numeric_limits<float>::infinity();
    struct Case
    {
        std::vector<ControlPoint> points;
        float u;
        std::pair<float, float> run;
    };
    const std::vector<Case> cases = {
        // A run of three zero points in the middle
        {{point(0.0f, 0.5f), point(0.3f, 0.0f), point(0.4f, 0.0f), point(0.45f, 0.0f),
          point(0.7f, 0.6f), point(1.0f, 1.0f)}, 0.35f, {0.3f, 0.45f}},
        {{point(0.0f, 0.5f), point(0.3f, 0.0f), point(0.4f, 0.0f), point(0.45f, 0.0f),
          point(0.7f, 0.6f), point(1.0f, 1.0f)}, 0.3f, {0.3f, 0.45f}},
        {{point(0.0f, 0.5f), point(0.3f, 0.0f), point(0.4f, 0.0f), point(0.45f, 0.0f),
          point(0.7f, 0.6f), point(1.0f, 1.0f)}, 0.45f, {0.3f, 0.45f}},
        // The last points transparent: the run continues to +inf
        {{point(0.0f, 0.4f), point(0.6f, 0.0f), point(1.0f, 0.0f)}, 0.8f, {0.6f, inf}},
        {{point(0.0f, 0.4f), point(0.8f, 0.0f)}, 0.9f, {0.8f, inf}},
        {{point(0.0f, 0.4f), point(0.8f, 0.0f)}, 0.8f, {0.8f, inf}},
        // Transparent everywhere: one point, or every point
        {{point(0.5f, 0.0f)}, 0.2f, {-inf, inf}},
        {{point(0.1f, 0.0f), point(0.9f, 0.0f)}, 0.95f, {-inf, inf}},
        // A single zero point between opaque ones: the degenerate run [u, u]
        {{point(0.0f, 0.5f), point(0.5f, 0.0f), point(1.0f, 0.7f)}, 0.5f, {0.5f, 0.5f}},
        {{point(0.0f, 0.5f), point(0.25f, 0.0f), point(0.5f, 0.3f), point(0.75f, 0.0f),
          point(1.0f, 0.7f)}, 0.75f, {0.75f, 0.75f}},
        // Two runs: the one holding u
        {{point(0.0f, 0.0f), point(0.2f, 0.0f), point(0.5f, 0.3f), point(0.7f, 0.0f),
          point(0.8f, 0.0f), point(1.0f, 0.9f)}, 0.75f, {0.7f, 0.8f}},
        {{point(0.0f, 0.0f), point(0.2f, 0.0f), point(0.5f, 0.3f), point(0.7f, 0.0f),
          point(0.8f, 0.0f), point(1.0f, 0.9f)}, 0.1f, {-inf, 0.2f}},
    };
    for (const Case& c : cases) {
        const TransferFunction tf(c.points);
        const std::string what = tf.toText() + " u=" + std::to_string(c.u);
        const auto run = tf.transparentRun(c.u);
        ASSERT_TRUE(run.has_value()) << what;
        EXPECT_EQ(run->first, c.run.first) << what;
        EXPECT_EQ(run->second, c.run.second) << what;
        expectTransparentRun(tf, *run, what);
    }
}

TEST(TransferFunction, NoTransparentRunWhereTheOpacityIsPositive)
{
    const TransferFunction mid({point(0.0f, 0.5f), point(0.3f, 0.0f), point(0.45f, 0.0f),
                                point(0.7f, 0.6f), point(1.0f, 1.0f)});
    for (float u : {0.0f, -1.0f, 0.1f, std::nextafter(0.3f, 0.0f) - 1e-4f, 0.46f, 0.7f, 1.0f, 3.0f}) {
        EXPECT_FALSE(mid.transparentRun(u).has_value()) << u;
        EXPECT_GT(mid(u).a, 0.0f) << u;
    }
    const TransferFunction isolated({point(0.0f, 0.5f), point(0.5f, 0.0f), point(1.0f, 0.7f)});
    for (float u : {0.25f, std::nextafter(0.5f, 0.0f), std::nextafter(0.5f, 1.0f), 0.75f}) {
        EXPECT_FALSE(isolated.transparentRun(u).has_value()) << u;
        EXPECT_GT(isolated(u).a, 0.0f) << u;
    }
    // Opaque everywhere, and the linear preset above 0
    const TransferFunction opaque({point(0.0f, 0.1f), point(1.0f, 0.2f)});
    for (float u : {-1.0f, 0.0f, 0.5f, 1.0f, 2.0f}) EXPECT_FALSE(opaque.transparentRun(u).has_value()) << u;
    const TransferFunction linear = TransferFunction::fromPresetOrFile("linear");
    EXPECT_TRUE(linear.transparentRun(0.0f).has_value());
    EXPECT_EQ(linear.transparentRun(0.0f)->second, 0.0f);
    EXPECT_FALSE(linear.transparentRun(1e-6f).has_value());
    // NaN lies in no interval
    EXPECT_FALSE(mid.transparentRun(NAN).has_value());
}

TEST(AlgorithmSpec, ParsesNamesKeysAndBothSeparators)
{
    const AlgorithmSpec a = parseAlgorithmSpec("regular:step=0.25:recon=nearest");
    EXPECT_EQ(a.sampling, Sampling::Regular);
    EXPECT_EQ(a.recon, Reconstruction::Nearest);
    EXPECT_DOUBLE_EQ(a.step, 0.25);
    const AlgorithmSpec b = parseAlgorithmSpec("regular:step=0.25,recon=nearest");
    EXPECT_EQ(a.canonical(), b.canonical());
    EXPECT_EQ(parseAlgorithmSpec(a.canonical()).canonical(), a.canonical());
    EXPECT_EQ(parseAlgorithmSpec("cellface").sampling, Sampling::CellFace);
    EXPECT_EQ(parseAlgorithmSpec("regular").step, 0.5);
    EXPECT_THROW(parseAlgorithmSpec("cellface:step=1"), UsageError);
    EXPECT_THROW(parseAlgorithmSpec("regular:step"), UsageError);
    EXPECT_THROW(parseAlgorithmSpec("regular:step=abc"), UsageError);
    EXPECT_THROW(parseAlgorithmSpec(""), UsageError);
}

TEST(Metrics, DifferenceStatisticsByHand)
{
    Image a, b;
    a.width = b.width = 2;
    a.height = b.height = 1;
    for (const char* c : {"R", "G", "B", "A", "x"}) {
        a.addChannel(std::string("A.") + c, 0.0f);
        b.addChannel(std::string("B.") + c, 0.0f);
    }
    // Pixel 1: B - A = 0.3 in R and -0.4 in A; channel x has a NaN on one side
    b.channels[0].data[1] = 0.3f;
    a.channels[3].data[1] = 0.4f;
    a.channels[4].data = {1.0f, NAN};
    b.channels[4].data = {3.0f, 5.0f};
    const CompareResult r = compareSides(a, b, {"R", "G", "B", "A", "x"});
    const double mse = (0.09 + 0.16) / 8.0;
    EXPECT_NEAR(r.image.rms, std::sqrt(mse), 1e-7);
    EXPECT_NEAR(r.image.meanAbs, 0.7 / 8.0, 1e-7);
    EXPECT_NEAR(r.image.maxAbs, 0.4, 1e-7);
    EXPECT_EQ(r.image.maxX, 1);
    EXPECT_EQ(r.image.maxChannel, "A");
    EXPECT_NEAR(r.image.psnr, 10.0 * std::log10(1.0 / mse), 1e-5);
    // x: 3 - 1 = 2 and NaN; statistics ignore the NaN
    EXPECT_EQ(r.diff.find("diff.x")->data[0], 2.0f);
    EXPECT_TRUE(std::isnan(r.diff.find("diff.x")->data[1]));
    EXPECT_EQ(r.diffStats[4].count, 1u);
    EXPECT_EQ(r.diffStats[4].mean, 2.0);
}
