// The exact reference integrator `ref` (issue 37): closed forms to 1e-12 (constant box, a
// linear ramp under a linear opacity, a linear colour under a constant opacity), the error
// estimate bounding the true error, thresholds and the stop located exactly, and the regular
// variant converging to it at order 2.
#include "support/Accuracy.h"
#include "support/Scenes.h"

#include <vdbc/bench/AnalyticScenes.h>
#include <vdbc/bench/Bench.h>
#include <vdbc/core/Exceptions.h>
#include <vdbc/integrate/ExactIntegrator.h>
#include <vdbc/integrate/PreIntegrated.h>
#include <vdbc/render/Render.h>
#include <vdbc/scene/Algorithm.h>

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

using namespace vdbc;

namespace {

/// What one exact ray gives, in double.
struct Out
{
    ExactRayResult r;
    RayRecord rec;
    ExactRayStats stats;
};

IntegratorSettings settingsFor(std::vector<double> taus, double unit = 1.0, double stop = 1.0)
{
    IntegratorSettings s;
    s.thresholds = std::move(taus);
    s.opacityUnit = unit;
    s.stopOpacity = stop;
    return s;
}

/// The exact ray from @a eye along @a dir (index space = world: voxel size 1, origin 0).
Out exactRay(const Volume& vol, const TransferFunction& tf, double lo, double invRange,
             const Vec3d& eye, const Vec3d& dir, const IntegratorSettings& s, double tol = 1e-13)
{
    const ExactTransfer xtf(tf, lo, invRange);
    const IsRay ray{eye, dir.unit()};
    double t0, t1;
    Out o;
    EXPECT_TRUE(clipToBox(ray, vol.isBBox.min().asVec3d(), vol.isBBox.max().asVec3d(), t0, t1));
    const auto acc = vol.grid->getConstUnsafeAccessor();
    std::vector<ExactCell> cells;
    o.r = integrateExactRay(ray, t0, t1, acc, vol.isBBox, xtf, s, tol, o.rec, nullptr, cells,
                            &o.stats);
    return o;
}

/// The chord [t0, t1] of the ray in the volume's domain.
std::pair<double, double> chord(const Volume& vol, const Vec3d& eye, const Vec3d& dir)
{
    double t0, t1;
    clipToBox(IsRay{eye, dir.unit()}, vol.isBBox.min().asVec3d(), vol.isBBox.max().asVec3d(), t0, t1);
    return {t0, t1};
}

/// Newton on a monotone f with derivative df, from x (the tests' own root finder).
double newton(const std::function<double(double)>& f, const std::function<double(double)>& df,
              double x)
{
    for (int i = 0; i < 100; ++i) {
        const double dx = f(x) / df(x);
        x -= dx;
        if (std::abs(dx) < 1e-15 * std::max(1.0, std::abs(x))) break;
    }
    return x;
}

const Vec3d kOblique(0.83, 0.31, 0.47);

} // namespace

TEST(Exact, ConstantBoxIsBeerLambert)
{
    // a = 0.375 per unit everywhere, colour (0.875, 0.5, 0.25) (exact in float): A = 1 -
    // 0.625^(L / unit), C = c A, the thresholds at unit ln(1 - tau) / ln(0.625) from the entry
    const int n = 9;
    const Volume vol = test::constantBox(n, 0.5f);
    const TransferFunction tf({{0.0f, {0.875f, 0.5f, 0.25f, 0.375f}}, {1.0f, {0.875f, 0.5f, 0.25f, 0.375f}}});
    const double taus[] = {0.11, 0.5, 0.9};
    for (double unit : {1.0, 0.37}) {
        for (const Vec3d& dir : {Vec3d(0, 0, -1), kOblique}) {
            SCOPED_TRACE("unit " + std::to_string(unit) + " dir " + std::to_string(dir[0]));
            const Vec3d eye = Vec3d(4.1, 3.7, 4.3) - dir.unit() * 20.0;
            const auto [t0, t1] = chord(vol, eye, dir);
            const Out o = exactRay(vol, tf, 0.0, 1.0, eye, dir, settingsFor({0.11, 0.5, 0.9}, unit));
            const double A = 1.0 - std::pow(0.625, (t1 - t0) / unit);
            EXPECT_NEAR(o.r.rgba[3], A, 1e-12);
            EXPECT_NEAR(o.r.rgba[0], 0.875 * A, 1e-12);
            EXPECT_NEAR(o.r.rgba[1], 0.5 * A, 1e-12);
            EXPECT_NEAR(o.r.rgba[2], 0.25 * A, 1e-12);
            for (int i = 0; i < 3; ++i) {
                const double d = unit * std::log(1.0 - taus[i]) / std::log(0.625);
                ASSERT_TRUE(o.rec.tau[i].reached);
                EXPECT_NEAR(o.rec.tau[i].volDist, d, 1e-12);
                EXPECT_NEAR(o.rec.tau[i].eyeDist, t0 + d, 1e-12);
            }
            EXPECT_EQ(o.rec.entry, t0);
            EXPECT_EQ(o.rec.exit, t1);
            EXPECT_FLOAT_EQ(o.rec.minValue, 0.5f);
            EXPECT_FLOAT_EQ(o.rec.maxValue, 0.5f);
            EXPECT_LE(o.stats.errorBound, 1e-13);
        }
    }
}

TEST(Exact, StopAndBackToFrontAreExact)
{
    const int n = 9;
    const Volume vol = test::constantBox(n, 0.5f);
    const TransferFunction tf({{0.0f, {0.875f, 0.5f, 0.25f, 0.625f}}, {1.0f, {0.875f, 0.5f, 0.25f, 0.625f}}});
    const Vec3d eye(4.1, 3.7, 30.0), dir(0, 0, -1);
    // Stop at A = 0.99: exactly there, at ln(0.01) / ln(0.375) from the entry
    const Out s = exactRay(vol, tf, 0.0, 1.0, eye, dir, settingsFor({0.5, 0.995}, 1.0, 0.99));
    EXPECT_NEAR(s.r.rgba[3], 0.99, 1e-12);
    EXPECT_NEAR(s.r.rgba[0], 0.875 * 0.99, 1e-12);
    EXPECT_TRUE(s.rec.tau[0].reached);
    EXPECT_FALSE(s.rec.tau[1].reached); // beyond the stop
    // The cells up to the stop: the entry's cell and the ones crossed before it
    const double dStop = std::log(0.01) / std::log(0.375);
    EXPECT_EQ(s.rec.nSamples, uint32_t(std::ceil(dStop)) + 1);
    // Back to front: the image of the whole ray, thresholds measured from the exit
    IntegratorSettings b = settingsFor({0.11, 0.5});
    b.direction = Direction::BackToFront;
    const Out r = exactRay(vol, tf, 0.0, 1.0, eye, dir, b);
    const double A = 1.0 - std::pow(0.375, n - 1.0);
    EXPECT_NEAR(r.r.rgba[3], A, 1e-12);
    for (int i = 0; i < 2; ++i) {
        const double tau = i == 0 ? 0.11 : 0.5;
        const double d = std::log(1.0 - tau) / std::log(0.375);
        EXPECT_NEAR(r.rec.tau[i].volDist, d, 1e-12);
        EXPECT_NEAR(r.rec.tau[i].eyeDist, r.rec.exit - d, 1e-12);
    }
}

namespace {

/// v = i + 2 j + 3 k (exact in float), normalised by 1/64: u(t) = u0 + m s along any ray.
Volume rampVolume(int n)
{
    return test::denseVolume(n, n, n, [](int i, int j, int k) { return float(i + 2 * j + 3 * k); });
}
constexpr double kInv = 1.0 / 64.0;

} // namespace

TEST(Exact, LinearRampUnderLinearOpacityIsElementary)
{
    // a(u) = amax u, constant colour: sigma(s) = -ln(w(s)) / unit with w = 1 - amax (u0 + m s)
    // linear, so tau(s) = (F(w(s)) - F(w0)) / (amax m) / unit, F(w) = w ln w - w; A = 1 - e^-tau,
    // C = c A; the thresholds solve tau(s) = -ln(1 - tau_i) (Newton, here)
    const int n = 9;
    const Volume vol = rampVolume(n);
    const double amax = 0.875;
    const TransferFunction tf({{0.0f, {0.75f, 0.5f, 0.25f, 0.0f}}, {1.0f, {0.75f, 0.5f, 0.25f, 0.875f}}});
    const double unit = 2.5;
    for (const Vec3d& dir : {Vec3d(1, 0, 0), kOblique, Vec3d(-0.2, 0.5, 0.9)}) {
        SCOPED_TRACE("dir " + std::to_string(dir[0]) + "," + std::to_string(dir[1]));
        const Vec3d eye = Vec3d(4.1, 3.7, 3.3) - dir.unit() * 20.0;
        const auto [t0, t1] = chord(vol, eye, dir);
        const Vec3d d = dir.unit(), p0 = eye + d * t0;
        const double u0 = (p0[0] + 2 * p0[1] + 3 * p0[2]) * kInv, m = (d[0] + 2 * d[1] + 3 * d[2]) * kInv;
        auto w = [&](double s) { return 1.0 - amax * (u0 + m * s); };
        auto F = [](double x) { return x * std::log(x) - x; };
        auto tau = [&](double s) { return (F(w(s)) - F(w(0))) / (amax * m) / unit; };
        const double L = t1 - t0;
        const Out o = exactRay(vol, tf, 0.0, kInv, eye, dir, settingsFor({0.11, 0.5}, unit));
        const double A = -std::expm1(-tau(L));
        EXPECT_NEAR(o.r.rgba[3], A, 1e-12);
        EXPECT_NEAR(o.r.rgba[0], 0.75 * A, 1e-12);
        EXPECT_NEAR(o.r.rgba[2], 0.25 * A, 1e-12);
        for (int i = 0; i < 2; ++i) {
            const double target = -std::log1p(-(i == 0 ? 0.11 : 0.5));
            const double s = newton([&](double x) { return tau(x) - target; },
                                    [&](double x) { return -std::log(w(x)) / unit; }, 0.5 * L);
            ASSERT_TRUE(o.rec.tau[i].reached);
            EXPECT_NEAR(o.rec.tau[i].volDist, s, 1e-12);
        }
        // The value range: the ramp's values at the chord's ends
        const Vec3d p1 = eye + d * t1;
        const double v0 = p0[0] + 2 * p0[1] + 3 * p0[2], v1 = p1[0] + 2 * p1[1] + 3 * p1[2];
        EXPECT_FLOAT_EQ(o.rec.minValue, float(std::min(v0, v1)));
        EXPECT_FLOAT_EQ(o.rec.maxValue, float(std::max(v0, v1)));
    }
}

TEST(Exact, LinearColourUnderConstantOpacityIsElementary)
{
    // sigma constant, c(s) = c_e + c' s: C = c_e (1 - e^-sigma L) + c' ((1 - e^-sigma L) / sigma
    // - L e^-sigma L) (AnalyticScenes' linear-color closed form, by hand here)
    const int n = 9;
    const Volume vol = rampVolume(n);
    const TransferFunction tf({{0.0f, {0.0f, 1.0f, 0.25f, 0.375f}}, {1.0f, {1.0f, 0.0f, 0.75f, 0.375f}}});
    const double sigma = -std::log(0.625);
    const Vec3d dir = kOblique, eye = Vec3d(4.1, 3.7, 3.3) - dir.unit() * 20.0;
    const auto [t0, t1] = chord(vol, eye, dir);
    const Vec3d d = dir.unit(), p0 = eye + d * t0;
    const double u0 = (p0[0] + 2 * p0[1] + 3 * p0[2]) * kInv, m = (d[0] + 2 * d[1] + 3 * d[2]) * kInv;
    const double L = t1 - t0, E = std::exp(-sigma * L);
    const Out o = exactRay(vol, tf, 0.0, kInv, eye, dir, settingsFor({0.11}));
    const double c0[3] = {0.0, 1.0, 0.25}, c1[3] = {1.0, 0.0, 0.75};
    for (int k = 0; k < 3; ++k) {
        const double ce = c0[k] + (c1[k] - c0[k]) * u0, cp = (c1[k] - c0[k]) * m;
        EXPECT_NEAR(o.r.rgba[k], ce * (1.0 - E) + cp * ((1.0 - E) / sigma - L * E), 1e-12) << k;
    }
    EXPECT_NEAR(o.r.rgba[3], 1.0 - E, 1e-12);
}

TEST(Exact, ControlPointCrossingsAndTransparentCells)
{
    // a = 0 below u = 0.5, then rising linearly to 0.75 at u = 1; constant colour. Along +x
    // v = x + 2 * 3.7 + 3 * 3.3 = x + 17.3; with u = v / 40 the crossing of u = 0.5 is at
    // x = 2.7, inside [0, 8]
    const int n = 9;
    const Volume vol = rampVolume(n);
    const TransferFunction tf({{0.0f, {1, 1, 1, 0}}, {0.5f, {1, 1, 1, 0}}, {1.0f, {1, 1, 1, 0.75f}}});
    const double inv = 1.0 / 40.0;
    const Vec3d eye(-10.0, 3.7, 3.3), dir(1, 0, 0);
    const double xc = 20.0 - 17.3; // v = 20
    // sigma = -ln(1 - 0.75 (u - 0.5) / 0.5) = -ln(w), w = 1 - 1.5 (u - 0.5), u = (x + 17.3) / 40
    auto w = [&](double x) { return 1.0 - 1.5 * ((x + 17.3) * inv - 0.5); };
    auto F = [](double x) { return x * std::log(x) - x; };
    const double mw = 1.5 * inv; // -dw/dx
    const double tau = (F(w(8.0)) - F(w(xc))) / mw;
    const Out o = exactRay(vol, tf, 0.0, inv, eye, dir, settingsFor({0.11}));
    EXPECT_NEAR(o.r.rgba[3], -std::expm1(-tau), 1e-12);
    // 8 cells, one of them split at the crossing: 9 pieces; cells 0 and 1 are transparent
    EXPECT_EQ(o.stats.pieces, 9u);
    EXPECT_EQ(o.rec.nSamples, 10u);
    EXPECT_EQ(o.stats.skippedCells, 2u);
}

TEST(Exact, ErrorEstimateBoundsTheTrueError)
{
    // The ramp under an opacity that reaches 1 at the exit (a log singularity of sigma there)
    // and a loose tolerance: the panels then carry real quadrature errors; the estimate must
    // bound the true error in A and in every channel, and stay within the tolerance
    const int n = 9;
    const Volume vol = rampVolume(n);
    const TransferFunction tf({{0.0f, {0.75f, 0.5f, 0.25f, 0.0f}}, {1.0f, {0.75f, 0.5f, 0.25f, 1.0f}}});
    // u = v / 48 reaches 1 at the corner (8, 8, 8); a ray along the diagonal ends there
    const double inv = 1.0 / 48.0;
    const Vec3d dir(1, 1, 1), eye(-5, -5, -5);
    const auto [t0, t1] = chord(vol, eye, dir);
    const double m = 6.0 / std::sqrt(3.0) * inv; // du/dt
    const double u0 = 0.0;
    auto w = [&](double s) { return 1.0 - (u0 + m * s); };
    auto F = [](double x) { return x > 0.0 ? x * std::log(x) - x : 0.0; };
    for (double tol : {1e-4, 1e-7, 1e-10}) {
        const double unit = 4.0;
        const Out o = exactRay(vol, tf, 0.0, inv, eye, dir, settingsFor({0.11}, unit), tol);
        const double tauL = (F(w(t1 - t0)) - F(w(0))) / m / unit;
        const double A = -std::expm1(-tauL);
        const double err = std::max(std::abs(o.r.rgba[3] - A), std::abs(o.r.rgba[0] - 0.75 * A));
        SCOPED_TRACE("tol " + std::to_string(tol));
        EXPECT_LE(err, o.stats.errorBound);
        EXPECT_LE(o.stats.errorBound, tol);
        EXPECT_GT(o.stats.panels, 8u); // the singular end was subdivided
    }
}

TEST(Exact, SpecParsesAndRefusesBadTolerances)
{
    const AlgorithmSpec s = parseAlgorithmSpec("ref");
    EXPECT_EQ(s.sampling, Sampling::Exact);
    EXPECT_EQ(s.tol, 1e-10);
    EXPECT_EQ(parseAlgorithmSpec("ref:tol=1e-6").tol, 1e-6);
    EXPECT_EQ(parseAlgorithmSpec(s.canonical()).tol, s.tol);
    EXPECT_THROW(parseAlgorithmSpec("ref:tol=0"), UsageError);
    EXPECT_THROW(parseAlgorithmSpec("ref:tol=abc"), UsageError);
    EXPECT_THROW(parseAlgorithmSpec("ref:step=1"), UsageError);
    bool listed = false;
    for (const AlgorithmInfo& a : listAlgorithms()) listed = listed || a.name == "ref";
    EXPECT_TRUE(listed);
}

TEST(Exact, RendersTheRampSceneExactly)
{
    // The ramp scene's field is linear, which trilinear reconstruction reproduces: ref must give
    // the scene's exact() up to the float voxels and the float image (and the regular variant
    // does not)
    const auto scene = makeAnalyticScene("ramp");
    const Volume vol = scene->makeVolume(scene->defaultResolution());
    const Camera cam = test::sceneCamera(*scene, 8);
    const SideResult r = test::renderScene(*scene, vol, "ref", cam);
    EXPECT_LT(test::rmsAgainstExact(*scene, r, cam), 2e-7);
    const SideResult g = test::renderScene(*scene, vol, "regular:step=1", cam);
    EXPECT_GT(test::rmsAgainstExact(*scene, g, cam), 1e-5);
}

TEST(Exact, RegularConvergesToRefAtOrderTwo)
{
    // A true oracle: on the Gaussian scene (a curved field, trilinear between voxels, 33^3) the
    // regular variant's error against ref falls as step^2 (docs/ACCURACY.md: the segment rule;
    // the kinks of the trilinear model at cell faces cost O(h^2) each, with a constant that
    // depends on where the steps fall, so the order between two steps scatters around 2 and
    // the order over the whole range, 8x in the step, is the sharper test)
    const auto scene = makeAnalyticScene("gaussian");
    const Volume vol = scene->makeVolume(scene->defaultResolution());
    const Camera cam = test::sceneCamera(*scene, 8);
    const SideResult ref = test::renderScene(*scene, vol, "ref", cam);
    std::vector<double> e;
    const std::vector<double> hs{0.5, 0.25, 0.125, 0.0625};
    for (double h : hs) {
        e.push_back(test::rmsBetween(
            test::renderScene(*scene, vol, "regular:step=" + std::to_string(h), cam), ref));
    }
    for (size_t i = 0; i + 1 < hs.size(); ++i) {
        const double p = test::order(e[i], e[i + 1], hs[i], hs[i + 1]);
        EXPECT_GE(p, 1.6) << e[i] << " -> " << e[i + 1];
        EXPECT_LE(p, 2.4) << e[i] << " -> " << e[i + 1];
    }
    const double p = test::order(e.front(), e.back(), hs.front(), hs.back());
    EXPECT_GE(p, 1.85) << e.front() << " -> " << e.back();
    EXPECT_LE(p, 2.15) << e.front() << " -> " << e.back();
}

// ------------------------------------------------------------------------------------------
// Pre-integrated classification and adaptive sampling against ref

namespace {

/// RMS over RGBA of @a spec against ref on the Gaussian scene (17^3, 8 x 8 rays) under @a tf.
double rmsAgainstRef(const std::string& spec, const TransferFunction& tf, const Camera& cam,
                     const Volume& vol, const RenderSettings& rs, double* meanSamples = nullptr)
{
    const SideResult ref = renderSide(vol, parseAlgorithmSpec("ref"), cam, tf, rs, "A");
    const SideResult r = renderSide(vol, parseAlgorithmSpec(spec), cam, tf, rs, "A");
    if (meanSamples) {
        const auto& ns = r.image.find("A.nSamples")->data;
        double sum = 0.0;
        for (float v : ns) sum += v;
        *meanSamples = sum / double(ns.size());
    }
    return test::rmsBetween(r, ref);
}

/// A transfer function with a sharp opacity ramp (a quarter of the range wide per side).
TransferFunction sharpTf()
{
    return TransferFunction({{0.0f, {0.2f, 0.3f, 0.9f, 0.0f}},
                             {0.4f, {0.2f, 0.3f, 0.9f, 0.0f}},
                             {0.45f, {0.9f, 0.8f, 0.2f, 0.75f}},
                             {0.5f, {0.9f, 0.3f, 0.2f, 0.0f}},
                             {1.0f, {1.0f, 1.0f, 1.0f, 0.5f}}});
}

} // namespace

TEST(PreIntegrated, TableEntriesAreTheModelsSegments)
{
    // A constant segment (u_f = u_b) of a TF with constant a: per-unit opacity a, colour c; a
    // linear-opacity segment: 1 - exp(-tau) with tau by the closed form of the ramp test
    const TransferFunction tf({{0.0f, {0.75f, 0.5f, 0.25f, 0.0f}}, {1.0f, {0.75f, 0.5f, 0.25f, 0.875f}}});
    const ExactTransfer xtf(tf, 0.0, 1.0);
    const double d = 0.7, unit = 0.5;
    const Rgba c = PreIntegrationTable::segment(xtf, 0.5, 0.5, d, unit);
    EXPECT_NEAR(c.a, 0.4375, 1e-7);
    EXPECT_NEAR(c.r, 0.75, 1e-7);
    // w = 1 - 0.875 u from u = 0.2 to 0.9 over d: tau = (F(w_b) - F(w_f)) / (0.875 * 0.7 / d) / unit
    auto F = [](double x) { return x * std::log(x) - x; };
    const double wf = 1.0 - 0.875 * 0.2, wb = 1.0 - 0.875 * 0.9;
    const double tau = (F(wb) - F(wf)) / (0.875 * 0.7 / d) / unit;
    const Rgba s = PreIntegrationTable::segment(xtf, 0.2, 0.9, d, unit);
    EXPECT_NEAR(s.a, -std::expm1(-tau * unit / d), 1e-7);
    // The table at its nodes is segment() there
    const PreIntegrationTable table(xtf, d, unit, 33);
    const Rgba t = table.lookup(0.25f, 0.75f);
    const Rgba e = PreIntegrationTable::segment(xtf, 0.25, 0.75, d, unit);
    EXPECT_FLOAT_EQ(t.a, e.a);
    EXPECT_FLOAT_EQ(t.g, e.g);
}

TEST(PreIntegrated, BeatsRegularOnASharpTransferFunction)
{
    // The same samples as regular, but the TF integrated between them: against ref, far
    // smaller an error at the same step on a transfer function sharper than the step
    const auto scene = makeAnalyticScene("gaussian");
    const Volume vol = scene->makeVolume(17);
    const Camera cam = test::sceneCamera(*scene, 8);
    const RenderSettings rs = scene->renderSettings({0.11}, 2);
    const TransferFunction tf = sharpTf();
    for (double h : {1.0, 0.5}) {
        const std::string step = ":step=" + std::to_string(h);
        const double eReg = rmsAgainstRef("regular" + step, tf, cam, vol, rs);
        const double ePre = rmsAgainstRef("preint" + step, tf, cam, vol, rs);
        EXPECT_LT(ePre, 0.25 * eReg) << "step " << h << ": " << ePre << " vs " << eReg;
    }
    // and it converges to ref with the step (its data model: linear between samples, O(h^2))
    const double e1 = rmsAgainstRef("preint:step=0.5", tf, cam, vol, rs);
    const double e2 = rmsAgainstRef("preint:step=0.25", tf, cam, vol, rs);
    EXPECT_GT(test::order(e1, e2, 0.5, 0.25), 1.5) << e1 << " -> " << e2;
}

TEST(Adaptive, ConvergesToRefAndSkipsTransparentCells)
{
    const auto scene = makeAnalyticScene("gaussian");
    const Volume vol = scene->makeVolume(17);
    const Camera cam = test::sceneCamera(*scene, 8);
    const RenderSettings rs = scene->renderSettings({0.11}, 2);
    const TransferFunction tf = sharpTf();
    // Error falls as the allowed change per segment shrinks (segments ~ err, error ~ err^2
    // where cells are subdivided), and samples grow
    double n1, n2;
    const double e1 = rmsAgainstRef("adaptive:err=0.04", tf, cam, vol, rs, &n1);
    const double e2 = rmsAgainstRef("adaptive:err=0.01", tf, cam, vol, rs, &n2);
    EXPECT_LT(e2, e1 / 4.0) << e1 << " -> " << e2;
    EXPECT_GT(n2, n1);
    // An opacity of 0 everywhere: every cell is one segment, the samples are the cell faces
    const TransferFunction clear({{0.0f, {1, 1, 1, 0}}, {1.0f, {1, 1, 1, 0}}});
    const SideResult a = renderSide(vol, parseAlgorithmSpec("adaptive:err=0.0001"), cam, clear, rs, "A");
    const SideResult c = renderSide(vol, parseAlgorithmSpec("cellface"), cam, clear, rs, "A");
    EXPECT_EQ(a.image.find("A.nSamples")->data, c.image.find("A.nSamples")->data);
    EXPECT_EQ(a.image.find("A.A")->data, c.image.find("A.A")->data);
}

TEST(BenchFront, ParetoFrontIsTheRunsNoOtherBeats)
{
    // Hand-made runs (time, RMS, volDist RMS): the front in increasing time keeps a run when
    // its error is below every faster run's
    auto run = [](double s, double rms, double vd) {
        BenchRun r;
        r.medianSeconds = s;
        r.error.rms = rms;
        r.error.volDistRms = vd;
        return r;
    };
    const std::vector<BenchRun> runs{run(1.0, 1e-2, 0.5),  run(2.0, 1e-3, 0.6),
                                     run(1.5, 2e-2, 0.1),  run(3.0, 1e-3, 0.05),
                                     run(0.5, std::nan(""), 0.9), run(4.0, 1e-4, std::nan(""))};
    EXPECT_EQ(paretoFront(runs), (std::vector<size_t>{0, 1, 5}));
    EXPECT_EQ(paretoFront(runs, true), (std::vector<size_t>{4, 0, 2, 3}));
    EXPECT_TRUE(paretoFront({}).empty());
}

// ------------------------------------------------------------------------------------------
// Back to front on a curved field, and pre-integration's skipping

TEST(Exact, ReversedCellIsTheSameCubicTraversedBackwards)
{
    // v(s) = c0 + c1 s + c2 s^2 + c3 s^3 on [0, L] from ray time tStart along sign: the reversed
    // cell at s' is the cell at L - s', at the same ray time (the polynomial evaluated here)
    ExactCell c;
    c.tStart = 2.5;
    c.sign = 1.0;
    c.length = 0.83;
    c.c[0] = 0.3;
    c.c[1] = -0.7;
    c.c[2] = 1.1;
    c.c[3] = -0.45;
    auto v = [&](double s) { return 0.3 + s * (-0.7 + s * (1.1 + s * -0.45)); };
    const ExactCell r = c.reversed();
    EXPECT_EQ(r.length, c.length);
    for (double s : {0.0, 0.1, 0.4, 0.6, 0.83}) {
        EXPECT_NEAR(r.value(s), v(0.83 - s), 1e-14) << s;
        EXPECT_NEAR(r.t(s), 2.5 + (0.83 - s), 1e-14) << s;
    }
    // and back again
    const ExactCell rr = r.reversed();
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(rr.c[k], c.c[k], 1e-14) << k;
}

namespace {

/// v = i j k (exact in float), u = v / 512 on [0, 8]^3: trilinear reconstruction reproduces
/// it, and along an oblique ray it is a cubic (c3 = d_x d_y d_z / 512 != 0).
Volume productVolume()
{
    return test::denseVolume(9, 9, 9, [](int i, int j, int k) { return float(i * j * k); });
}

/// The distance back from the exit at which 1 - exp(-tau) reaches @a threshold, tau(s) =
/// int_0^s sigma(L - x) dx: composite Simpson over @a n panels, then Simpson on a part of the
/// crossing panel solved by bisection (the tests' own quadrature).
double backCrossing(const std::function<double(double)>& sigmaFromEntry, double L, double threshold,
                    int n = 20000)
{
    const double target = -std::log1p(-threshold);
    auto simpson = [&](double a, double b) {
        auto f = [&](double x) { return sigmaFromEntry(L - x); };
        return (b - a) / 6.0 * (f(a) + 4.0 * f(0.5 * (a + b)) + f(b));
    };
    const double h = L / n;
    double tau = 0.0;
    for (int i = 0; i < n; ++i) {
        const double a = i * h, step = simpson(a, a + h);
        if (tau + step >= target) {
            double lo = a, hi = a + h;
            for (int it = 0; it < 100; ++it) {
                const double mid = 0.5 * (lo + hi);
                (tau + simpson(a, mid) < target ? lo : hi) = mid;
            }
            return 0.5 * (lo + hi);
        }
        tau += step;
    }
    return std::nan("");
}

} // namespace

TEST(Exact, BackToFrontThresholdsOnACurvedField)
{
    // ref from the exit over a field that is a cubic along the ray (each cell traversed
    // backwards: ExactCell::reversed): the thresholds' distances from the exit against the
    // tests' own quadrature of sigma = -ln(1 - amax u) / unit, u = x y z / 512
    const Volume vol = productVolume();
    const double amax = 0.875, unit = 1.5;
    const TransferFunction tf({{0.0f, {0.75f, 0.5f, 0.25f, 0.0f}}, {1.0f, {0.75f, 0.5f, 0.25f, 0.875f}}});
    IntegratorSettings s = settingsFor({0.11, 0.5}, unit);
    s.direction = Direction::BackToFront;
    for (const Vec3d& dir : {kOblique, Vec3d(-0.2, 0.5, 0.9)}) {
        SCOPED_TRACE("dir " + std::to_string(dir[0]) + "," + std::to_string(dir[1]));
        const Vec3d eye = Vec3d(4.1, 3.7, 3.3) - dir.unit() * 20.0;
        const auto [t0, t1] = chord(vol, eye, dir);
        const Vec3d d = dir.unit(), p0 = eye + d * t0;
        auto sigma = [&](double x) {
            const Vec3d p = p0 + d * x;
            return -std::log1p(-amax * p[0] * p[1] * p[2] / 512.0) / unit;
        };
        const double L = t1 - t0;
        const Out o = exactRay(vol, tf, 0.0, 1.0 / 512.0, eye, dir, s);
        for (int i = 0; i < 2; ++i) {
            const double dist = backCrossing(sigma, L, i == 0 ? 0.11 : 0.5);
            ASSERT_TRUE(o.rec.tau[i].reached) << i;
            EXPECT_NEAR(o.rec.tau[i].volDist, dist, 1e-9) << i;
            EXPECT_NEAR(o.rec.tau[i].eyeDist, t1 - dist, 1e-9) << i;
        }
    }
}

TEST(PreIntegrated, BackToFrontThresholdsAreItsSegmentsFromTheExit)
{
    // preint's model on the same field: u linear between the samples t0 + k dt (and the exit),
    // each segment's optical depth (F(w_b) - F(w_f)) / (amax (u_b - u_f) / d) / unit (F(w) =
    // w ln w - w, w = 1 - amax u), the crossing inside its segment as for constant extinction;
    // summed here from the exit. Tolerance: the table's interpolation (256^2 nodes)
    const Volume vol = productVolume();
    const double amax = 0.875, unit = 1.5, step = 0.5;
    const TransferFunction tf({{0.0f, {0.75f, 0.5f, 0.25f, 0.0f}}, {1.0f, {0.75f, 0.5f, 0.25f, 0.875f}}});
    const ExactTransfer xtf(tf, 0.0, 1.0 / 512.0);
    const Classifier classify{&tf, 0.0f, 1.0f / 512.0f};
    IntegratorSettings s = settingsFor({0.11, 0.5}, unit);
    s.direction = Direction::BackToFront;
    const PreIntegrationTable table(xtf, step, unit);
    const auto acc = vol.grid->getConstUnsafeAccessor();
    auto F = [](double w) { return w * std::log(w) - w; };
    for (const Vec3d& dir : {kOblique, Vec3d(-0.2, 0.5, 0.9)}) {
        SCOPED_TRACE("dir " + std::to_string(dir[0]) + "," + std::to_string(dir[1]));
        const IsRay ray{Vec3d(4.1, 3.7, 3.3) - dir.unit() * 20.0, dir.unit()};
        const auto [t0, t1] = chord(vol, ray.eye, dir);
        RayRecord rec;
        std::vector<RaySample> buffer;
        integratePreIntegratedRay(ray, t0, t1, RegularSampling{step}, acc, classify, xtf, table, s,
                                  buffer, nullptr, rec);
        // The samples: t0 + k step while before the exit (one within 1e-9 step of it is the
        // exit), then the exit
        std::vector<double> ts;
        for (int k = 0; t0 + k * step < t1 - 1e-9 * step; ++k) ts.push_back(t0 + k * step);
        ts.push_back(t1);
        auto u = [&](double t) {
            const Vec3d p = ray.pos(t);
            return p[0] * p[1] * p[2] / 512.0;
        };
        for (int i = 0; i < 2; ++i) {
            const double target = -std::log1p(-(i == 0 ? 0.11 : 0.5));
            double tau = 0.0, dist = std::nan("");
            for (size_t j = ts.size() - 1; j > 0; --j) {
                const double dseg = ts[j] - ts[j - 1];
                const double wf = 1.0 - amax * u(ts[j - 1]), wb = 1.0 - amax * u(ts[j]);
                const double seg = std::abs(wb - wf) < 1e-9
                                       ? -std::log(0.5 * (wf + wb)) * dseg / unit
                                       : (F(wb) - F(wf)) / ((wf - wb) / dseg) / unit;
                if (tau + seg >= target) {
                    dist = (t1 - ts[j]) + dseg * (target - tau) / seg;
                    break;
                }
                tau += seg;
            }
            ASSERT_TRUE(rec.tau[i].reached) << i;
            EXPECT_NEAR(rec.tau[i].volDist, dist, 2e-4) << i;
            EXPECT_NEAR(rec.tau[i].eyeDist, t1 - dist, 2e-4) << i;
        }
        EXPECT_EQ(rec.nSamples, uint32_t(ts.size()));
    }
}

TEST(PreIntegrated, SkipsTransparentSpaceWithTheSameResult)
{
    // Values 0.25 (transparent: the TF's opacity is 0 up to u = 0.5) around a cube of 0.9,
    // background 0. With the image metrics alone preint skips the transparent blocks
    // (regular's structure, of TF-transparent values); segments between two transparent
    // samples add nothing, as the table (exactly 0 at every node of u <= 127/255) does without
    // skipping: the same image and counts, bit for bit, axis-aligned (no margin) and oblique
    const int n = 40;
    const Volume vol = test::denseVolume(n, n, n, [](int i, int j, int k) {
        const bool in = i >= 16 && i <= 22 && j >= 14 && j <= 24 && k >= 18 && k <= 23;
        return in ? 0.9f : 0.25f;
    });
    const TransferFunction tf({{0.0f, {0.2f, 0.4f, 0.6f, 0.0f}},
                               {0.5f, {0.2f, 0.4f, 0.6f, 0.0f}},
                               {1.0f, {0.9f, 0.7f, 0.1f, 0.8f}}});
    RenderSettings rs;
    rs.rangeLo = 0.0f;
    rs.rangeHi = 1.0f;
    rs.metrics = parseMetricSelection("image,samples,tau");
    rs.integrator.thresholds = {0.11, 0.5};
    rs.threads = 2;
    CameraSpec oblique;
    oblique.width = oblique.height = 24;
    oblique.viewDir = Vec3d(0.3, -0.4, -1.0);
    const Camera cams[] = {test::downZ(n, 24),
                           makeCamera(oblique, Vec3d(0.0), Vec3d(n - 1.0))};
    for (const Camera& cam : cams) {
        // (step 0.7 from the entry face: the first sample after a gap, one voxel above the
        // cube, reads it; steps 0.5 and 1 land on the block faces)
        for (const char* spec : {"preint:step=0.5", "preint:step=1", "preint:step=0.7"}) {
            SCOPED_TRACE(spec);
            const AlgorithmSpec a = parseAlgorithmSpec(spec);
            const auto side = makeSideIntegrator(vol, a, cam, tf, rs);
            EXPECT_TRUE(side->acceleration().skipsTransparent);
            RenderSettings off = rs;
            off.skipEmpty = false;
            EXPECT_FALSE(makeSideIntegrator(vol, a, cam, tf, off)->acceleration().skipping);
            const SideResult with = renderSide(vol, a, cam, tf, rs, "A");
            const SideResult without = renderSide(vol, a, cam, tf, off, "A");
            double alpha = 0.0;
            for (const char* c : {"R", "G", "B", "A", "nSamples", "tau0.volDist", "tau1.volDist"}) {
                const std::string name = std::string("A.") + c;
                ASSERT_NE(with.image.find(name), nullptr) << name;
                const std::vector<float>& x = with.image.find(name)->data;
                const std::vector<float>& y = without.image.find(name)->data;
                ASSERT_EQ(x.size(), y.size());
                for (size_t p = 0; p < x.size(); ++p) {
                    EXPECT_TRUE(x[p] == y[p] || (std::isnan(x[p]) && std::isnan(y[p])))
                        << name << " pixel " << p << ": " << x[p] << " vs " << y[p];
                }
            }
            for (float v : with.image.find("A.A")->data) alpha = std::max(alpha, double(v));
            EXPECT_GT(alpha, 0.5); // the cube is seen
        }
    }
}
