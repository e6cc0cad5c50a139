// The analytic scenes (issue 4): every scene's closed form against an independent computation,
// its volume against its field, and the renderer converging to each.
#include "support/Accuracy.h"

#include <vdbc/bench/AnalyticScenes.h>
#include <vdbc/core/Exceptions.h>
#include <vdbc/render/Render.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

using namespace vdbc;

namespace {

/// A world ray from @a eye along @a dir (normalised here).
WsRay ray(const Vec3d& eye, const Vec3d& dir) { return WsRay(eye, dir.unit()); }

/// The emission-absorption integral by the composite midpoint rule with @a n steps: the
/// plainest independent check of the closed forms and of referenceIntegral(). The optical
/// depth is accumulated exactly per step (sigma at the midpoint times the step), and the
/// step's emission is c sigma exp(-tau) at the midpoint, so the rule is second order.
ExactRay midpointRule(const AnalyticScene& scene, const WsRay& r, double threshold, int n)
{
    ExactRay e;
    double t0, t1;
    e.volDist.assign(1, std::numeric_limits<double>::quiet_NaN());
    if (!clipWorldRay(r, scene.wsMin(), scene.wsMax(), t0, t1)) return e;
    e.hit = true;
    e.entry = t0;
    e.exit = t1;
    const double dt = (t1 - t0) / n, target = -std::log1p(-threshold);
    double tau = 0.0;
    for (int i = 0; i < n; ++i) {
        const double t = t0 + (i + 0.5) * dt;
        std::array<double, 3> c;
        double sigma;
        scene.classifyAt(r.eye() + r.dir() * t, c, sigma);
        const double tauMid = tau + 0.5 * sigma * dt;
        for (int k = 0; k < 3; ++k) e.rgba[size_t(k)] += c[size_t(k)] * sigma * std::exp(-tauMid) * dt;
        if (std::isnan(e.volDist[0]) && tau + sigma * dt >= target) {
            e.volDist[0] = i * dt + (target - tau) / sigma;
        }
        tau += sigma * dt;
    }
    e.opticalDepth = tau;
    e.rgba[3] = -std::expm1(-tau);
    return e;
}

const std::vector<WsRay>& probeRays()
{
    static const std::vector<WsRay> rays = {
        ray(Vec3d(0.5, 0.5, 3.0), Vec3d(0, 0, -1)),          // along an axis, through the centre
        ray(Vec3d(0.21, 0.63, 3.0), Vec3d(0.1, -0.2, -1.0)), // oblique
        ray(Vec3d(-2.0, 0.4, 0.55), Vec3d(1.0, 0.05, 0.02)), // nearly along x
        ray(Vec3d(2.0, 2.0, 2.0), Vec3d(-1.0, -1.1, -0.9)),  // near the diagonal
    };
    return rays;
}

void expectSameAnswer(const ExactRay& a, const ExactRay& b, double tol, double distTol)
{
    ASSERT_EQ(a.hit, b.hit);
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(a.rgba[size_t(c)], b.rgba[size_t(c)], tol) << "channel " << c;
    EXPECT_NEAR(a.opticalDepth, b.opticalDepth, tol * std::max(1.0, a.opticalDepth));
    ASSERT_EQ(a.volDist.size(), b.volDist.size());
    for (size_t k = 0; k < a.volDist.size(); ++k) {
        EXPECT_EQ(std::isnan(a.volDist[k]), std::isnan(b.volDist[k])) << k;
        if (!std::isnan(a.volDist[k])) {
            EXPECT_NEAR(a.volDist[k], b.volDist[k], distTol) << k;
        }
    }
}

} // namespace

TEST(AnalyticScenes, ListsEverySceneAndRefusesUnknownNames)
{
    const std::vector<std::string> names = analyticSceneNames();
    EXPECT_EQ(names, (std::vector<std::string>{"box", "ramp", "linear-color", "gaussian", "sphere",
                                               "marschner-lobb"}));
    for (const std::string& n : names) {
        const auto s = makeAnalyticScene(n);
        EXPECT_EQ(s->name(), n);
        EXPECT_FALSE(s->description().empty());
    }
    try {
        makeAnalyticScene("cube");
        FAIL() << "no exception";
    } catch (const UsageError& e) {
        EXPECT_NE(std::string(e.what()).find("'cube'"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find("marschner-lobb"), std::string::npos);
    }
}

TEST(AnalyticScenes, VolumeSamplesTheFieldOnEveryActiveVoxel)
{
    for (const std::string& n : analyticSceneNames()) {
        SCOPED_TRACE(n);
        const auto s = makeAnalyticScene(n);
        const Volume v = s->makeVolume(9, 2);
        // 13^3 voxels, all active; the domain is the box of the inner 9^3 voxel centres
        EXPECT_EQ(v.grid->activeVoxelCount(), 13u * 13u * 13u);
        EXPECT_EQ(v.isBBox, openvdb::CoordBBox(openvdb::Coord(2), openvdb::Coord(10)));
        const Vec3d lo = v.grid->indexToWorld(v.isBBox.min()), hi = v.grid->indexToWorld(v.isBBox.max());
        for (int a = 0; a < 3; ++a) {
            EXPECT_NEAR(lo[a], s->wsMin()[a], 1e-12);
            EXPECT_NEAR(hi[a], s->wsMax()[a], 1e-12);
        }
        const auto acc = v.grid->getConstAccessor();
        for (const openvdb::Coord& ijk : {openvdb::Coord(0), openvdb::Coord(2, 5, 7),
                                          openvdb::Coord(12, 3, 10), openvdb::Coord(6)}) {
            EXPECT_TRUE(acc.isValueOn(ijk));
            EXPECT_FLOAT_EQ(acc.getValue(ijk), float(s->field(v.grid->indexToWorld(ijk))));
        }
    }
}

TEST(AnalyticScenes, BoxIsBeerLambert)
{
    // Along an axis through [0, 1]: L = 1 world, a = 0.15 per 0.1: A = 1 - 0.85^10; colour
    // (0.6, 0.48, 0.3) A; tau reached at 0.1 ln(1 - tau) / ln(0.85)
    const auto s = makeAnalyticScene("box");
    const ExactRay e = s->exact(ray(Vec3d(0.3, 0.7, 5.0), Vec3d(0, 0, -1)), {0.11, 0.5, 0.999999});
    const double A = 1.0 - std::pow(0.85, 10.0);
    EXPECT_NEAR(e.entry, 4.0, 1e-15);
    EXPECT_NEAR(e.exit, 5.0, 1e-15);
    EXPECT_NEAR(e.rgba[3], A, 1e-7); // the TF holds 0.25f * 0.6: float rounding
    EXPECT_NEAR(e.rgba[0], 0.6 * A, 1e-7);
    EXPECT_NEAR(e.rgba[1], 0.48 * A, 1e-7);
    EXPECT_NEAR(e.rgba[2], 0.3 * A, 1e-7);
    EXPECT_NEAR(e.volDist[0], 0.1 * std::log(0.89) / std::log(0.85), 1e-7);
    EXPECT_NEAR(e.volDist[1], 0.1 * std::log(0.5) / std::log(0.85), 1e-7);
    EXPECT_TRUE(std::isnan(e.volDist[2])); // needs 8.5 world units
    for (const WsRay& r : probeRays()) expectSameAnswer(s->exact(r, {0.11, 0.5}),
                                                        referenceIntegral(*s, r, {0.11, 0.5}), 1e-11, 1e-10);
}

TEST(AnalyticScenes, RampAndLinearColorClosedFormsMatchTheQuadrature)
{
    for (const char* name : {"ramp", "linear-color"}) {
        SCOPED_TRACE(name);
        const auto s = makeAnalyticScene(name);
        for (const WsRay& r : probeRays()) {
            expectSameAnswer(s->exact(r, {0.11, 0.5, 0.9}), referenceIntegral(*s, r, {0.11, 0.5, 0.9}),
                             1e-11, 1e-10);
            const ExactRay m = midpointRule(*s, r, 0.11, 20000);
            const ExactRay e = s->exact(r, {0.11});
            for (int c = 0; c < 4; ++c) EXPECT_NEAR(e.rgba[size_t(c)], m.rgba[size_t(c)], 1e-8);
        }
        // A ray perpendicular to the gradient: constant value, the Taylor branch of the ramp's
        // optical depth; the answer is Beer-Lambert of that value
        const Vec3d dir = name == std::string("ramp") ? Vec3d(1, -1, 0) : Vec3d(2, -1, 0);
        const ExactRay e = s->exact(ray(Vec3d(0.2, 0.8, 0.4) - dir.unit() * 2.0, dir), {0.11});
        const ExactRay q = referenceIntegral(*s, ray(Vec3d(0.2, 0.8, 0.4) - dir.unit() * 2.0, dir), {0.11});
        expectSameAnswer(e, q, 1e-12, 1e-10);
    }
}

TEST(AnalyticScenes, LinearColorHasTheClosedFormOfConstantExtinction)
{
    // Along z through x = y = 0: u(z) = 0.05 + 0.45 z, colour r = u, sigma = -ln(0.8) / 0.1:
    // R = int_0^1 u(z) sigma e^{-sigma z} dz by parts, checked here with its own arithmetic
    const auto s = makeAnalyticScene("linear-color");
    const ExactRay e = s->exact(ray(Vec3d(0, 0, -1), Vec3d(0, 0, 1)), {0.11});
    const double sigma = -std::log(1.0 - double(0.2f)) / 0.1; // the TF holds 0.2f
    const double T = std::exp(-sigma);
    const double R = 0.05 * (1 - T) + 0.45 * ((1 - T) / sigma - T);
    EXPECT_NEAR(e.rgba[0], R, 1e-12);
    EXPECT_NEAR(e.rgba[3], 1 - T, 1e-12);
    EXPECT_NEAR(e.volDist[0], -std::log(0.89) / sigma, 1e-12);
}

TEST(AnalyticScenes, SphereChordIsGeometric)
{
    const auto s = makeAnalyticScene("sphere");
    const double R = 0.35, unit = 0.1, a = double(0.3f);
    for (double b : {0.0, 0.1, 0.2, 0.3, 0.349}) {
        SCOPED_TRACE(b);
        // A ray along -z at distance b from the centre: chord 2 sqrt(R^2 - b^2)
        const WsRay r = ray(Vec3d(0.5 + b * 0.6, 0.5 + b * 0.8, 4.0), Vec3d(0, 0, -1));
        const double chord = 2.0 * std::sqrt(R * R - b * b);
        const double A = 1.0 - std::pow(1.0 - a, chord / unit);
        const ExactRay e = s->exact(r, {0.11});
        EXPECT_NEAR(e.rgba[3], A, 1e-12);
        EXPECT_NEAR(e.rgba[0], A, 1e-12);
        EXPECT_NEAR(e.rgba[1], double(0.7f) * A, 1e-12);
        // tau is reached d = unit ln(0.89) / ln(1 - a) past the sphere's entry, which lies
        // 0.5 - chord / 2 below the domain's entry face z = 1
        const double d = unit * std::log(0.89) / std::log(1.0 - a);
        if (d <= chord) {
            EXPECT_NEAR(e.volDist[0], 0.5 - 0.5 * chord + d, 1e-12);
        } else {
            EXPECT_TRUE(std::isnan(e.volDist[0]));
        }
        // The quadrature, split at the sphere's surface, agrees
        expectSameAnswer(e, referenceIntegral(*s, r, {0.11}), 1e-11, 1e-10);
    }
    // A miss
    const ExactRay m = s->exact(ray(Vec3d(0.5 + 0.36, 0.5, 4.0), Vec3d(0, 0, -1)), {0.11});
    EXPECT_TRUE(m.hit);
    EXPECT_EQ(m.rgba[3], 0.0);
    EXPECT_TRUE(std::isnan(m.volDist[0]));
}

TEST(AnalyticScenes, GaussianAndMarschnerLobbQuadratureMatchesTheMidpointRule)
{
    for (const char* name : {"gaussian", "marschner-lobb"}) {
        SCOPED_TRACE(name);
        const auto s = makeAnalyticScene(name);
        for (const WsRay& r0 : probeRays()) {
            // Scale the probe rays into the scene's domain
            const Vec3d c = (s->wsMin() + s->wsMax()) * 0.5, size = s->wsMax() - s->wsMin();
            const WsRay r(c + (r0.eye() - Vec3d(0.5)) * size[0], r0.dir());
            const ExactRay e = s->exact(r, {0.11});
            const ExactRay m = midpointRule(*s, r, 0.11, 100000);
            ASSERT_TRUE(e.hit);
            // The midpoint rule's error is O(dt^2) ~ 1e-10 here
            for (int k = 0; k < 4; ++k) EXPECT_NEAR(e.rgba[size_t(k)], m.rgba[size_t(k)], 2e-8) << k;
            if (!std::isnan(e.volDist[0])) {
                EXPECT_NEAR(e.volDist[0], m.volDist[0], 1e-6);
            }
            EXPECT_GT(e.rgba[3], 0.05);
        }
    }
    // Marschner-Lobb's formula: rho(0, 0, 0) = (1 + 0.25 (1 + cos(12 pi))) / 2.5 = 0.6 and
    // rho(0, 0, 1) = 0.25 * 2 / 2.5 = 0.2
    const auto ml = makeAnalyticScene("marschner-lobb");
    EXPECT_NEAR(ml->field(Vec3d(0, 0, 0)), 0.6, 1e-15);
    EXPECT_NEAR(ml->field(Vec3d(0, 0, 1)), 0.2, 1e-15);
}

TEST(AnalyticScenes, RendererConvergesToEveryScene)
{
    // Refining the voxel size (with the step fixed in voxels, so it refines too) brings the
    // image to the exact answer. Sphere: rays within 0.6 R of the centre (near tangency the
    // hard boundary needs voxels much smaller than R - b, see docs/ACCURACY.md)
    struct Case
    {
        const char* scene;
        const char* spec;
        int n0, n1;
        double maxFine; ///< RMS at n1
    };
    const Case cases[] = {{"box", "regular:step=0.5", 9, 17, 1e-6},
                          {"ramp", "regular:step=0.5", 9, 17, 5e-5},
                          {"linear-color", "cellface", 9, 17, 2e-4},
                          {"gaussian", "regular:step=0.25,recon=cubic", 17, 33, 5e-5},
                          {"sphere", "regular:step=0.25", 17, 65, 1.5e-2},
                          {"marschner-lobb", "regular:step=0.5,recon=cubic", 41, 81, 2e-3}};
    for (const Case& c : cases) {
        SCOPED_TRACE(c.scene);
        const auto s = makeAnalyticScene(c.scene);
        CameraSpec spec;
        spec.width = spec.height = 8;
        spec.viewDir = Vec3d(0.3, -0.4, -1.0);
        if (std::string(c.scene) == "sphere") spec.orthoWidth = 0.35 * 1.2;
        const Camera cam = makeCamera(spec, s->wsMin(), s->wsMax());
        const double e0 = vdbc::test::rmsAgainstExact(
            *s, vdbc::test::renderScene(*s, s->makeVolume(c.n0), c.spec, cam), cam);
        const double e1 = vdbc::test::rmsAgainstExact(
            *s, vdbc::test::renderScene(*s, s->makeVolume(c.n1), c.spec, cam), cam);
        EXPECT_LT(e1, c.maxFine);
        if (std::string(c.scene) != "box") {
            EXPECT_LT(e1, 0.5 * e0);
        }
        std::printf("[ accuracy ] %s %s: RMS %d^3 %.3g -> %d^3 %.3g\n", c.scene, c.spec, c.n0, e0,
                    c.n1, e1);
    }
}
