// Closed-form checks of the one ray integrator: sampling positions, compositing, thresholds.
#include "support/SideChannels.h"
#include "support/Crossings.h"
#include "support/HitGrids.h"
#include "support/Scenes.h"

#include <vdbc/core/Exceptions.h>
#include <vdbc/integrate/RayIntegrator.h>
#include <vdbc/render/Render.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <set>

using namespace vdbc;

using vdbc::test::downZ;
using vdbc::test::hitGrids;
using vdbc::test::linearTf;

namespace {

std::vector<double> regularTimes(const RegularSampling& s, const IsRay& r, double t0, double t1)
{
    std::vector<double> ts;
    s.march(r, t0, t1, [&](double t, const Vec3d&) {
        ts.push_back(t);
        return true;
    });
    return ts;
}

std::vector<double> cellFaceTimes(const IsRay& r, double t0, double t1)
{
    std::vector<double> ts;
    CellFaceSampling{}.march(r, t0, t1, [&](double t, const Vec3d&) {
        ts.push_back(t);
        return true;
    });
    return ts;
}

using vdbc::test::countPlaneCrossings;

using vdbc::test::linearSettings;

float at(const SideResult& r, const std::string& name, int x, int y) { return vdbc::test::sideAt(r, name, x, y); }

} // namespace

TEST(RegularSampling, StepsFromEntryPlusExit)
{
    const IsRay r{Vec3d(0.0), Vec3d(1, 0, 0)};
    // 0, 0.5, ..., 3.0, then the exit 3.2
    auto ts = regularTimes(RegularSampling{0.5}, r, 0.0, 3.2);
    ASSERT_EQ(ts.size(), 8u);
    for (int k = 0; k < 7; ++k) EXPECT_DOUBLE_EQ(ts[k], 0.5 * k);
    EXPECT_DOUBLE_EQ(ts.back(), 3.2);
    // An exit on a regular position is not sampled twice
    ts = regularTimes(RegularSampling{0.5}, r, 1.0, 3.0);
    ASSERT_EQ(ts.size(), 5u);
    EXPECT_DOUBLE_EQ(ts.back(), 3.0);
    // A step larger than the span: entry and exit
    ts = regularTimes(RegularSampling{100.0}, r, 1.0, 3.0);
    ASSERT_EQ(ts.size(), 2u);
    // A zero-length span: one sample
    EXPECT_EQ(regularTimes(RegularSampling{0.5}, r, 2.0, 2.0).size(), 1u);
}

TEST(RegularSampling, StepIsInIndexUnits)
{
    // Voxel size 2: index direction has length 1/2, so 0.5 voxels = 1 world unit
    const IsRay r{Vec3d(0.0), Vec3d(0.5, 0, 0)};
    auto ts = regularTimes(RegularSampling{0.5}, r, 0.0, 4.0);
    ASSERT_EQ(ts.size(), 5u);
    EXPECT_DOUBLE_EQ(ts[1], 1.0);
}

TEST(CellFaceSampling, AxisAlignedRayThroughCube)
{
    // Along z through the 4x4x4 cube of voxel centres [0, 3]^3: planes z = 0, 1, 2, 3
    const IsRay r{Vec3d(1.5, 1.5, 10.0), Vec3d(0, 0, -1)};
    double t0, t1;
    ASSERT_TRUE(clipToBox(r, Vec3d(0.0), Vec3d(3.0), t0, t1));
    EXPECT_DOUBLE_EQ(t0, 7.0);
    EXPECT_DOUBLE_EQ(t1, 10.0);
    const auto ts = cellFaceTimes(r, t0, t1);
    ASSERT_EQ(ts.size(), 4u);
    EXPECT_EQ(ts.size(), countPlaneCrossings(r, t0, t1));
    for (int k = 0; k < 4; ++k) EXPECT_DOUBLE_EQ(ts[k], 7.0 + k);
}

TEST(CellFaceSampling, ObliqueRaysMatchPlaneCrossings)
{
    const Vec3d dirs[] = {Vec3d(1, 0.3, -0.7), Vec3d(-0.2, 1, 0.45), Vec3d(1, 1, 1),
                          Vec3d(0.3, -0.9, 0.1), Vec3d(1, 2, 0)};
    const Vec3d eyes[] = {Vec3d(-5.0, 0.7, 4.2), Vec3d(2.3, -6.0, 0.1), Vec3d(-2.0, -2.0, -2.0),
                          Vec3d(1.1, 8.0, 1.3), Vec3d(-1.0, -3.0, 1.0)};
    for (int i = 0; i < 5; ++i) {
        const IsRay r{eyes[i], dirs[i].unit()};
        double t0, t1;
        ASSERT_TRUE(clipToBox(r, Vec3d(0.0), Vec3d(3.0), t0, t1)) << i;
        const auto ts = cellFaceTimes(r, t0, t1);
        EXPECT_EQ(ts.size(), countPlaneCrossings(r, t0, t1)) << "ray " << i;
        EXPECT_TRUE(std::is_sorted(ts.begin(), ts.end()));
        // Every interior sample lies on an integer plane
        for (size_t k = 1; k + 1 < ts.size(); ++k) {
            const Vec3d p = r.pos(ts[k]);
            const double off = std::min({std::abs(p[0] - std::round(p[0])),
                                         std::abs(p[1] - std::round(p[1])),
                                         std::abs(p[2] - std::round(p[2]))});
            EXPECT_LT(off, 1e-9) << "ray " << i << " sample " << k;
        }
    }
}

TEST(CellFaceSampling, ThroughCellVerticesCountsEachCrossingOnce)
{
    // The main diagonal passes through vertices (k, k, k): each is one crossing of 3 planes
    const IsRay r{Vec3d(-1.0), Vec3d(1, 1, 1).unit()};
    double t0, t1;
    ASSERT_TRUE(clipToBox(r, Vec3d(0.0), Vec3d(3.0), t0, t1));
    EXPECT_EQ(cellFaceTimes(r, t0, t1).size(), 4u);
}

TEST(Integrator, ConstantBoxMatchesBeerLambert)
{
    // Value 0.3 under the linear TF: a = 0.3 per voxel, colour 0.3; the box is 9 voxel
    // centres deep, so a ray along z crosses L = 8 voxels of it
    const int n = 9;
    const float c = 0.3f;
    const Volume vol = vdbc::test::constantBox(n, c);
    const Camera cam = downZ(n);
    const TransferFunction tf = linearTf();
    const double a = c, L = n - 1;
    const double alpha = 1.0 - std::pow(1.0 - a, L);
    const double taus[] = {0.11, 0.5, 0.9};
    for (const std::string specText :
         {"regular:step=1", "regular:step=0.5", "regular:step=0.3", "regular:step=0.7",
          "regular:step=3", "regular:step=0.25,recon=nearest", "cellface"}) {
        const AlgorithmSpec spec = parseAlgorithmSpec(specText);
        const SideResult r = renderSide(vol, spec, cam, tf, linearSettings({0.11, 0.5, 0.9}), "A");
        for (int y = 0; y < 8; y += 3) {
            for (int x = 0; x < 8; x += 3) {
                SCOPED_TRACE(specText + " pixel " + std::to_string(x) + "," + std::to_string(y));
                EXPECT_NEAR(at(r, "A", x, y), alpha, 1e-6);
                EXPECT_NEAR(at(r, "R", x, y), c * alpha, 1e-6);
                EXPECT_NEAR(at(r, "entryDist", x, y), 10.0 + 1.0, 1e-5); // eye z = 19, face z = 8
                EXPECT_NEAR(at(r, "exitDist", x, y), 19.0, 1e-5);
                for (int i = 0; i < 3; ++i) {
                    const std::string t = "tau" + std::to_string(i) + ".";
                    const double d = std::log(1.0 - taus[i]) / std::log(1.0 - a);
                    EXPECT_EQ(at(r, t + "reached", x, y), 1.0f);
                    EXPECT_NEAR(at(r, t + "volDist", x, y), d, 1e-5);
                    EXPECT_NEAR(at(r, t + "eyeDist", x, y), 11.0 + d, 1e-5);
                }
            }
        }
    }
}

TEST(Integrator, ThresholdSampleCountsOnConstantBox)
{
    // Step 1: tau = 0.5 is reached at d = ln 0.5 / ln 0.7 = 1.943 voxels, inside the segment
    // between samples 2 and 3 (times 1 and 2), so 3 samples were needed
    const Volume vol = vdbc::test::constantBox(9, 0.3f);
    const SideResult r = renderSide(vol, parseAlgorithmSpec("regular:step=1"), downZ(9),
                                    linearTf(), linearSettings({0.5}), "A");
    EXPECT_EQ(at(r, "tau0.samples", 3, 3), 3.0f);
    EXPECT_EQ(at(r, "nSamples", 3, 3), 9.0f);
    EXPECT_EQ(at(r, "minValue", 3, 3), 0.3f);
    EXPECT_EQ(at(r, "maxValue", 3, 3), 0.3f);
}

TEST(Integrator, OpacityUnitScalesTheExponent)
{
    // Opacity unit 2 world units: alpha = 1 - (1 - a)^(L / 2)
    const Volume vol = vdbc::test::constantBox(9, 0.3f);
    RenderSettings s = linearSettings();
    s.integrator.opacityUnit = 2.0;
    const SideResult r = renderSide(vol, parseAlgorithmSpec("regular:step=0.5"), downZ(9),
                                    linearTf(), s, "A");
    EXPECT_NEAR(at(r, "A", 4, 4), 1.0 - std::pow(0.7, 4.0), 1e-6);
}

TEST(Integrator, StopOpacityEndsTheRay)
{
    // Stop at 0.9 with step 1 on a = 0.3: after k segments A = 1 - 0.7^k >= 0.9 at k = 7,
    // so 8 samples are taken and the image opacity is 1 - 0.7^7
    const Volume vol = vdbc::test::constantBox(12, 0.3f);
    RenderSettings s = linearSettings();
    s.integrator.stopOpacity = 0.9;
    const SideResult r =
        renderSide(vol, parseAlgorithmSpec("regular:step=1"), downZ(12), linearTf(), s, "A");
    EXPECT_EQ(at(r, "nSamples", 4, 4), 8.0f);
    EXPECT_NEAR(at(r, "A", 4, 4), 1.0 - std::pow(0.7, 7.0), 1e-6);
}

TEST(Integrator, BackToFrontMeasuresFromTheExit)
{
    // A ramp along z, value z/8 for voxel z = 0..8: from the back (z = 0, low values) the
    // opacity builds slowly. Threshold distances are measured from the exit.
    const Volume vol = vdbc::test::denseVolume(9, 9, 9, [](int, int, int k) { return k / 8.0f; });
    RenderSettings s = linearSettings({0.2});
    const Camera cam = downZ(9);
    const SideResult f =
        renderSide(vol, parseAlgorithmSpec("regular:step=1"), cam, linearTf(), s, "A");
    s.integrator.direction = Direction::BackToFront;
    const SideResult b =
        renderSide(vol, parseAlgorithmSpec("regular:step=1"), cam, linearTf(), s, "A");
    // The image is the same either way
    EXPECT_NEAR(at(f, "A", 4, 4), at(b, "A", 4, 4), 1e-7);

    // Front to back: samples at z = 8, 7, ... with a = 1, 7/8, ...; the first segment has
    // mean a = 15/16 -> opacity 15/16 >= 0.2 inside it
    const double dFront = std::log(1.0 - 0.2) / std::log(1.0 - 15.0 / 16.0);
    EXPECT_NEAR(at(f, "tau0.volDist", 4, 4), dFront, 1e-5);
    // Back to front: segments z in [0,1] (a = 1/16), [1,2] (3/16), ...: after k segments
    // T = prod (1 - (2j+1)/16); solve inside the crossing segment
    double logT = 0.0, dist = 0.0;
    for (int j = 0; j < 8; ++j) {
        const double seg = std::log(1.0 - (2.0 * j + 1.0) / 16.0);
        if (logT + seg <= std::log(0.8)) {
            dist = j + (std::log(0.8) - logT) / seg;
            break;
        }
        logT += seg;
    }
    EXPECT_NEAR(at(b, "tau0.volDist", 4, 4), dist, 1e-5);
    // Eye distance: entry at 11 (z = 8), exit at 19 (z = 0)
    EXPECT_NEAR(at(b, "tau0.eyeDist", 4, 4), 19.0 - dist, 1e-5);
}

TEST(Integrator, LinearRampIsExactUnderTrilinear)
{
    // u(z) = z / 8 along the ray; the linear TF makes rgb = a = u. Trilinear reconstruction
    // reproduces the linear field exactly, so the image equals the segment-averaged composite
    // of the exact values (computed here), and converges to the continuous integral
    // C = int_0^L u(s) sigma(s) exp(-int_0^s sigma) ds, sigma = -ln(1 - u).
    const Volume vol = vdbc::test::denseVolume(9, 9, 9, [](int i, int j, int k) {
        return 0.1f + 0.8f * k / 8.0f;
    });
    const Camera cam = downZ(9);
    auto u = [](double z) { return 0.1 + 0.8 * z / 8.0; };
    for (double step : {1.0, 0.5, 0.1}) {
        const SideResult r =
            renderSide(vol, parseAlgorithmSpec("regular:step=" + std::to_string(step)), cam,
                       linearTf(), linearSettings(), "A");
        // Discrete model, front to back from z = 8
        double logT = 0.0, C = 0.0;
        const int n = int(std::round(8.0 / step));
        for (int k = 0; k < n; ++k) {
            const double z0 = 8.0 - k * step, z1 = 8.0 - (k + 1) * step;
            const double a = 0.5 * (u(z0) + u(z1));
            const double seg = step * std::log(1.0 - a);
            C += std::exp(logT) * (1.0 - std::exp(seg)) * a;
            logT += seg;
        }
        EXPECT_NEAR(at(r, "R", 4, 4), C, 1e-6) << "step " << step;
        EXPECT_NEAR(at(r, "A", 4, 4), 1.0 - std::exp(logT), 1e-6) << "step " << step;
    }
    // Continuous integral by fine quadrature (midpoint, 1e5 steps), against step 0.1
    double logT = 0.0, C = 0.0;
    const int m = 100000;
    for (int k = 0; k < m; ++k) {
        const double z = 8.0 - (k + 0.5) * 8.0 / m;
        const double sigma = -std::log(1.0 - u(z));
        C += std::exp(logT) * sigma * u(z) * 8.0 / m;
        logT -= sigma * 8.0 / m;
    }
    const SideResult fine = renderSide(vol, parseAlgorithmSpec("regular:step=0.1"), cam,
                                       linearTf(), linearSettings(), "A");
    EXPECT_NEAR(at(fine, "R", 4, 4), C, 2e-3);
    EXPECT_NEAR(at(fine, "A", 4, 4), 1.0 - std::exp(logT), 2e-3);
}

TEST(Integrator, MissedRaysAreNaNAndTransparent)
{
    const Volume vol = vdbc::test::constantBox(5, 0.5f);
    CameraSpec spec;
    spec.width = spec.height = 4;
    spec.eye = Vec3d(100, 100, 100);
    spec.lookat = Vec3d(100, 100, 0);
    const Camera cam = makeCamera(spec, Vec3d(0.0), Vec3d(4.0));
    const SideResult r =
        renderSide(vol, parseAlgorithmSpec("regular"), cam, linearTf(), linearSettings(), "A");
    EXPECT_EQ(at(r, "A", 1, 1), 0.0f);
    EXPECT_EQ(at(r, "nSamples", 1, 1), 0.0f);
    EXPECT_TRUE(std::isnan(at(r, "tau0.volDist", 1, 1)));
    EXPECT_TRUE(std::isnan(at(r, "entryDist", 1, 1)));
    EXPECT_EQ(at(r, "tau0.reached", 1, 1), 0.0f);
    EXPECT_EQ(r.hitMask[5], 0);
}

TEST(Integrator, ThreadCountDoesNotChangeABit)
{
    // 1, 2 and 7 threads (more than this machine's cores): every channel, the hit mask and
    // every hit grid voxel by voxel are the same bits
    const Volume vol = vdbc::test::denseVolume(20, 17, 23, [](int i, int j, int k) {
        return float((i * 7 + j * 13 + k * 3) % 11) / 10.0f;
    });
    CameraSpec spec;
    spec.width = 61;
    spec.height = 47;
    spec.viewDir = Vec3d(0.3, -0.5, -1.0);
    spec.projection = Projection::Perspective;
    const Camera cam = makeCamera(spec, Vec3d(0.0), Vec3d(19, 16, 22));
    for (const char* specText : {"regular:step=0.37", "cellface"}) {
        RenderSettings s = linearSettings({0.1, 0.6});
        s.integrator.stopOpacity = 0.95;
        s.threads = 1;
        const SideResult one =
            renderSide(vol, parseAlgorithmSpec(specText), cam, linearTf(), s, "A");
        ASSERT_EQ(hitGrids(one).size(), 2u);
        EXPECT_GT(hitGrids(one)[0]->activeVoxelCount(), 100u);
        for (int threads : {2, 7}) {
            s.threads = threads;
            const SideResult many =
                renderSide(vol, parseAlgorithmSpec(specText), cam, linearTf(), s, "A");
            vdbc::test::expectIdenticalResults(one, many, std::string(specText) + " threads " + std::to_string(threads),
                                               "1 thread", "more threads");
        }
    }
}

TEST(Integrator, HitGridCountsEveryRayThatReachedTau)
{
    const Volume vol = vdbc::test::constantBox(9, 0.3f);
    const SideResult r = renderSide(vol, parseAlgorithmSpec("regular"), downZ(9, 8), linearTf(),
                                    linearSettings(), "A");
    ASSERT_EQ(r.hitVoxels.size(), 1u);
    EXPECT_EQ(r.hitVoxels[0].size(), 64u); // one entry per ray (8 x 8)
    const openvdb::FloatGrid::Ptr grid = hitGrids(r)[0];
    EXPECT_EQ(grid->getName(), "A_tau0_hits");
    EXPECT_EQ(grid->transform(), vol.grid->transform());
    double total = 0.0;
    for (auto it = grid->cbeginValueOn(); it; ++it) total += *it;
    EXPECT_EQ(total, 64.0);
    // tau = 0.11 at d = ln 0.89 / ln 0.7 = 0.327 below the face z = 8: voxel z = 8 (round)
    for (auto it = grid->cbeginValueOn(); it; ++it) EXPECT_EQ(it.getCoord().z(), 8);
}

TEST(Integrator, HitGridVoxelsAreWhereEachRayReachedTauInAllThreeAxes)
{
    // u = 0.1 + 0.05 x + 0.02 y, constant along the view axis z (trilinear reproduces it):
    // the ray through (x, y) has a = u(x, y) per voxel and reaches tau at depth
    // d = ln(1 - tau) / ln(1 - a) below the face z = 8, so its voxel is
    // (round x, round y, round(8 - d)). x and y differ for most rays, and every ray has its
    // own depth: a grid with x and y swapped, or the wrong depth, has other voxels
    auto u = [](double x, double y) { return 0.1 + 0.05 * x + 0.02 * y; };
    const Volume vol = vdbc::test::denseVolume(9, 9, 9, [&](int i, int j, int) { return float(u(i, j)); });
    const std::vector<double> taus = {0.11, 0.5};
    const SideResult r = renderSide(vol, parseAlgorithmSpec("regular"), downZ(9, 8), linearTf(),
                                    linearSettings(taus), "A");
    const auto grids = hitGrids(r);
    ASSERT_EQ(grids.size(), 2u);
    for (size_t t = 0; t < taus.size(); ++t) {
        std::map<openvdb::Coord, int> expected;
        int ambiguous = 0;
        for (int py = 0; py < 8; ++py) {
            for (int px = 0; px < 8; ++px) {
                // downZ(9, 8): eye (4, 4, 19), 6.4 wide, +y up, rows from the top
                const double x = 0.8 + (px + 0.5) * 0.8, y = 7.2 - (py + 0.5) * 0.8;
                const double z = 8.0 - std::log(1.0 - taus[t]) / std::log(1.0 - u(x, y));
                if (std::abs(z - std::floor(z) - 0.5) < 1e-4) ++ambiguous;
                ++expected[openvdb::Coord(int(std::lround(x)), int(std::lround(y)), int(std::lround(z)))];
            }
        }
        ASSERT_EQ(ambiguous, 0) << "tau " << taus[t];
        std::set<int> depths;
        for (const auto& [c, n] : expected) depths.insert(c.z());
        EXPECT_GE(depths.size(), 2u) << "tau " << taus[t];
        EXPECT_EQ(grids[t]->activeVoxelCount(), expected.size()) << "tau " << taus[t];
        auto acc = grids[t]->getConstAccessor();
        for (const auto& [c, n] : expected) {
            EXPECT_TRUE(acc.isValueOn(c)) << "tau " << taus[t] << " voxel " << c;
            EXPECT_EQ(acc.getValue(c), float(n)) << "tau " << taus[t] << " voxel " << c;
        }
    }
}

TEST(CellFaceSampling, SamplesSnapOntoEveryCoincidentPlane)
{
    // Rays through cell edges and vertices: the crossings of two or three planes at one point
    // are computed per axis and differ by rounding; the sample there must lie exactly on every
    // one of those planes (the contract of detail::marchPlanes), not only on the first
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> dirU(-1.0, 1.0), frac(0.05, 0.95);
    std::uniform_int_distribution<int> cell(1, 5);
    int coincident = 0, samples = 0;
    for (int n = 0; n < 400; ++n) {
        // A point with two (edge) or three (vertex) integer coordinates, a ray through it
        Vec3d c(cell(rng), cell(rng), cell(rng));
        if (n % 2 == 0) c[n % 3] += frac(rng);
        Vec3d d(dirU(rng), dirU(rng), dirU(rng));
        for (int a = 0; a < 3; ++a) {
            if (std::abs(d[a]) < 0.05) d[a] = 0.3;
        }
        const IsRay ray{c - d * (7.3 + frac(rng)), d};
        double t0, t1;
        ASSERT_TRUE(clipToBox(ray, Vec3d(0.0), Vec3d(6.0), t0, t1));
        CellFaceSampling{}.march(ray, t0, t1, [&](double t, const Vec3d& p) {
            if (t == t0 || t == t1) return true;
            ++samples;
            int onPlanes = 0;
            for (int a = 0; a < 3; ++a) {
                if (std::abs(p[a] - std::round(p[a])) < 1e-6) {
                    ++onPlanes;
                    EXPECT_EQ(p[a], std::round(p[a])) << "ray " << n << " axis " << a << " t " << t;
                }
            }
            EXPECT_GE(onPlanes, 1) << "ray " << n;
            coincident += onPlanes >= 2;
            return true;
        });
    }
    EXPECT_GT(coincident, 300);
    EXPECT_GT(samples, 2000);
}

namespace {

/// A side channel ("A." + @a name) of @a r, or an empty vector.
const std::vector<float>& plane(const SideResult& r, const std::string& name)
{
    static const std::vector<float> none;
    const Channel* c = r.image.find("A." + name);
    return c ? c->data : none;
}

bool sameBits(const std::vector<float>& a, const std::vector<float>& b)
{
    return !a.empty() && a.size() == b.size() &&
           std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

} // namespace

TEST(Integrator, ValueRangeAndThresholdTrackingCanBeSwitchedOff)
{
    // IntegratorSettings::valueRange = false leaves minValue/maxValue NaN, trackThresholds =
    // false leaves every threshold unreached; everything else is the same bit for bit, on
    // every path of the integrators (front to back, back to front, splatting)
    const Volume vol = vdbc::test::denseVolume(14, 12, 16, [](int i, int j, int k) {
        return float((i * 7 + j * 13 + k * 3) % 11) / 10.0f;
    });
    CameraSpec spec;
    spec.width = 23;
    spec.height = 19;
    spec.viewDir = Vec3d(0.3, -0.5, -1.0);
    const Camera cam = makeCamera(spec, Vec3d(0.0), Vec3d(13, 11, 15));
    for (const char* specText : {"regular:step=0.37", "cellface", "splat"}) {
        for (Direction dir : {Direction::FrontToBack, Direction::BackToFront}) {
            RenderSettings s = linearSettings({0.1, 0.6});
            s.integrator.stopOpacity = 0.95;
            s.integrator.direction = dir;
            const AlgorithmSpec algo = parseAlgorithmSpec(specText);
            const SideResult full = renderSide(vol, algo, cam, linearTf(), s, "A");
            s.integrator.valueRange = false;
            s.integrator.trackThresholds = false;
            const SideResult off = renderSide(vol, algo, cam, linearTf(), s, "A");
            const std::string where = std::string(specText) +
                                      (dir == Direction::FrontToBack ? " ftb" : " btf");
            ASSERT_EQ(off.image.channels.size(), full.image.channels.size()) << where;
            for (const char* n : {"R", "G", "B", "A", "nSamples", "entryDist", "exitDist"}) {
                EXPECT_TRUE(sameBits(plane(off, n), plane(full, n))) << n << " " << where;
            }
            // The full run has values and reached thresholds: the checks below are not vacuous
            size_t finite = 0, reached = 0;
            for (float v : plane(full, "minValue")) finite += std::isfinite(v) ? 1 : 0;
            for (float v : plane(full, "tau1.reached")) reached += v == 1.0f ? 1 : 0;
            EXPECT_GT(finite, 0u) << where;
            EXPECT_GT(reached, 0u) << where;
            for (const char* n : {"minValue", "maxValue", "tau0.samples", "tau0.eyeDist",
                                  "tau0.volDist", "tau1.samples", "tau1.eyeDist", "tau1.volDist"}) {
                for (float v : plane(off, n)) ASSERT_TRUE(std::isnan(v)) << n << " " << where;
            }
            for (const char* n : {"tau0.reached", "tau1.reached"}) {
                for (float v : plane(off, n)) ASSERT_EQ(v, 0.0f) << n << " " << where;
            }
            ASSERT_EQ(off.hitVoxels.size(), 2u);
            for (const auto& v : off.hitVoxels) EXPECT_TRUE(v.empty()) << where;
        }
    }
}

TEST(Integrator, MetricSelectionKeepsOnlyItsChannels)
{
    const Volume vol = vdbc::test::denseVolume(10, 9, 11, [](int i, int j, int k) {
        return float((i * 5 + j * 3 + k * 7) % 9) / 8.0f;
    });
    const Camera cam = downZ(10, 12);
    const AlgorithmSpec algo = parseAlgorithmSpec("regular:step=0.5");
    RenderSettings s = linearSettings({0.1, 0.5});
    const SideResult full = renderSide(vol, algo, cam, linearTf(), s, "A");
    struct Case
    {
        MetricSelection metrics;
        std::vector<std::string> names; // written by hand, in order
    };
    MetricSelection samples = MetricSelection::imageOnly(), range = samples, span = samples,
                    tau = samples;
    samples.samples = true;
    range.range = true;
    span.span = true;
    tau.tau = true;
    const std::vector<Case> cases = {
        {MetricSelection::imageOnly(), {"R", "G", "B", "A"}},
        {samples, {"R", "G", "B", "A", "nSamples"}},
        {range, {"R", "G", "B", "A", "minValue", "maxValue"}},
        {span, {"R", "G", "B", "A", "entryDist", "exitDist"}},
        {tau, {"R", "G", "B", "A", "tau0.samples", "tau0.eyeDist", "tau0.volDist", "tau0.reached",
               "tau1.samples", "tau1.eyeDist", "tau1.volDist", "tau1.reached"}},
    };
    for (const Case& c : cases) {
        s.metrics = c.metrics;
        EXPECT_EQ(sideChannelNames(2, c.metrics), c.names);
        const SideResult r = renderSide(vol, algo, cam, linearTf(), s, "A");
        ASSERT_EQ(r.image.channels.size(), c.names.size());
        for (size_t i = 0; i < c.names.size(); ++i) {
            EXPECT_EQ(r.image.channels[i].name, "A." + c.names[i]);
            EXPECT_TRUE(sameBits(r.image.channels[i].data, plane(full, c.names[i]))) << c.names[i];
        }
        EXPECT_EQ(r.hitVoxels.size(), c.metrics.tau ? 2u : 0u);
        // The integrator is told what not to compute
        const IntegratorSettings in = effectiveIntegratorSettings(s);
        EXPECT_EQ(in.valueRange, c.metrics.range);
        EXPECT_EQ(in.trackThresholds, c.metrics.tau);
    }
    // Without tau the thresholds are not checked: they are not used
    s.metrics = MetricSelection::imageOnly();
    s.integrator.thresholds = {1.5};
    EXPECT_NO_THROW(validateSettings(s));
    s.metrics.tau = true;
    EXPECT_THROW(validateSettings(s), UsageError);
}

TEST(MetricSelection, ParsesGroupsAndNamesTheBadOne)
{
    using Groups = std::vector<std::string>;
    EXPECT_EQ(parseMetricSelection("image").groups(), Groups({"image"}));
    EXPECT_EQ(parseMetricSelection("tau, samples").groups(), Groups({"image", "samples", "tau"}));
    EXPECT_EQ(parseMetricSelection("span,span").groups(), Groups({"image", "span"}));
    EXPECT_TRUE(parseMetricSelection("all").isAll());
    EXPECT_TRUE(parseMetricSelection("image,all").isAll());
    EXPECT_EQ(parseMetricSelection("all").groups(),
              Groups({"image", "samples", "range", "span", "tau"}));
    EXPECT_TRUE(MetricSelection{}.isAll());
    for (const char* bad : {"bogus", "samples,bogus", "Tau", "", " ", "image,,tau"}) {
        try {
            parseMetricSelection(bad);
            ADD_FAILURE() << "'" << bad << "' was accepted";
        } catch (const UsageError& e) {
            const std::string m = e.what();
            EXPECT_NE(m.find("--metrics '" + std::string(bad) + "'"), std::string::npos) << m;
            EXPECT_NE(m.find("valid choices: image, samples, range, span, tau, all"),
                      std::string::npos) << m;
        }
    }
    try {
        parseMetricSelection("samples,bogus");
    } catch (const UsageError& e) {
        EXPECT_NE(std::string(e.what()).find("unknown metric group 'bogus'"), std::string::npos);
    }
}
