// Observed convergence orders (issue 4): the quadrature of every stepped algorithm under step
// refinement, the reconstructions under voxel-size refinement, and the exactness of the
// opacity correction on the homogeneous box. docs/ACCURACY.md derives every expected order.
#include "support/Accuracy.h"

#include <vdbc/bench/AnalyticScenes.h>
#include <vdbc/integrate/RayIntegrator.h>
#include <vdbc/render/Render.h>

#include <gtest/gtest.h>

#include <cmath>

using namespace vdbc;
using vdbc::test::order;
using vdbc::test::renderScene;
using vdbc::test::rmsAgainstExact;
using vdbc::test::rmsBetween;
using vdbc::test::sceneCamera;

namespace {

std::string stepSpec(const std::string& base, double h)
{
    return base + (base.find(':') == std::string::npos ? ":" : ",") + "step=" + std::to_string(h);
}

/// The answer a stepped render is measured against: the scene's analytic exact() (a field the
/// reconstruction reproduces), or the exact reference integrator `ref` on the same voxels (the
/// trilinear, data-interpolated model integrated to 1e-10: docs/ACCURACY.md). Either is free of
/// any step, so a bias that does not vanish with the step stays in the error.
enum class Oracle { Analytic, Ref };

/// Errors of @a base at the steps @a hs against @a oracle.
std::vector<double> stepErrors(const AnalyticScene& s, const Volume& vol, const std::string& base,
                               const std::vector<double>& hs, Oracle oracle, const Camera& cam)
{
    SideResult ref;
    if (oracle == Oracle::Ref) ref = renderScene(s, vol, "ref", cam);
    std::vector<double> e;
    for (double h : hs) {
        const SideResult r = renderScene(s, vol, stepSpec(base, h), cam);
        e.push_back(oracle == Oracle::Ref ? rmsBetween(r, ref) : rmsAgainstExact(s, r, cam));
    }
    return e;
}

void expectOrders(const std::vector<double>& hs, const std::vector<double>& e, double lo,
                  double hi, const std::string& what)
{
    for (size_t i = 0; i + 1 < hs.size(); ++i) {
        const double p = order(e[i], e[i + 1], hs[i], hs[i + 1]);
        EXPECT_GE(p, lo) << what << " h " << hs[i] << " -> " << hs[i + 1] << ": e " << e[i]
                         << " -> " << e[i + 1];
        EXPECT_LE(p, hi) << what << " h " << hs[i] << " -> " << hs[i + 1] << ": e " << e[i]
                         << " -> " << e[i + 1];
    }
}

/// RMS over every sample of every ray of (reconstructed value - analytic field at the
/// sample's world position): the data-level reconstruction error, free of any quadrature.
double dataError(const AnalyticScene& s, const Volume& vol, const std::string& spec,
                 const Camera& cam)
{
    const auto integrator = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, s.tf(),
                                               s.renderSettings({0.11}, 1));
    const auto task = integrator->makeTask();
    std::vector<RaySample> samples;
    double sq = 0.0;
    size_t n = 0;
    for (int y = 0; y < cam.height(); ++y) {
        for (int x = 0; x < cam.width(); ++x) {
            RayRecord rec;
            integrator->integrate(*task, x, y, rec, &samples);
            const WsRay r = cam.ray(x, y);
            for (const RaySample& smp : samples) {
                const double d = double(smp.value) - s.field(r.eye() + r.dir() * smp.t);
                sq += d * d;
                ++n;
            }
        }
    }
    return std::sqrt(sq / double(n));
}

} // namespace

TEST(Convergence, OpacityCorrectionMakesTheBoxExactForEveryStep)
{
    // A homogeneous medium: every segment has the same opacity per unit, and its opacity is
    // corrected for its exact length, so any step (smaller or larger than a voxel, or than the
    // whole volume) gives Beer-Lambert to float precision
    const auto s = makeAnalyticScene("box");
    const Volume vol = s->makeVolume(9);
    const Camera cam = sceneCamera(*s, 8);
    for (const char* spec :
         {"regular:step=0.013", "regular:step=0.1", "regular:step=0.37", "regular:step=0.5",
          "regular:step=1", "regular:step=3.7", "regular:step=100", "texture:step=0.29",
          "texture:step=2.5", "cellface", "shearwarp", "projection", "splat",
          "regular:step=0.7,recon=cubic", "regular:step=0.7,recon=nearest,value=color"}) {
        SCOPED_TRACE(spec);
        const SideResult r = renderScene(*s, vol, spec, cam);
        double maxA = 0.0, maxVd = 0.0;
        for (int y = 0; y < 8; ++y) {
            for (int x = 0; x < 8; ++x) {
                const ExactRay e = s->exact(cam.ray(x, y), {0.11});
                const size_t p = size_t(y) * 8 + size_t(x);
                for (int c = 0; c < 4; ++c) {
                    const char* names[4] = {"A.R", "A.G", "A.B", "A.A"};
                    maxA = std::max(maxA, std::abs(r.image.find(names[c])->data[p] - e.rgba[size_t(c)]));
                }
                const float vd = r.image.find("A.tau0.volDist")->data[p];
                ASSERT_EQ(std::isnan(vd), std::isnan(e.volDist[0])) << p;
                if (!std::isnan(vd)) maxVd = std::max(maxVd, std::abs(vd - e.volDist[0]));
            }
        }
        EXPECT_LT(maxA, 2e-6);
        EXPECT_LT(maxVd, 2e-6);
    }
}

TEST(Convergence, RegularStepOrderIsTwoOnLinearFields)
{
    // Trilinear reconstruction and the two-point TF are exact on these fields, so the only
    // error is the segment-averaged compositing: local error O(d^3), global O(h^2)
    const std::vector<double> hs{1.0, 0.5, 0.25, 0.125};
    for (const char* name : {"ramp", "linear-color"}) {
        const auto s = makeAnalyticScene(name);
        const Volume vol = s->makeVolume(17);
        const Camera cam = sceneCamera(*s, 8);
        const std::vector<double> e = stepErrors(*s, vol, "regular", hs, Oracle::Analytic, cam);
        expectOrders(hs, e, 1.9, 2.1, name);
        // Data and unweighted colour interpolation commute for a linear TF: same order
        expectOrders(hs, stepErrors(*s, vol, "regular:value=color,weighted=no", hs, Oracle::Analytic, cam),
                     1.9, 2.1, std::string(name) + " colour");
        // 3D-texture slicing: regular planes along every (orthographic) ray
        expectOrders(hs, stepErrors(*s, vol, "texture:weighted=no", hs, Oracle::Analytic, cam), 1.9, 2.1,
                     std::string(name) + " texture");
        // Catmull-Rom reproduces linear fields too: the same quadrature error
        expectOrders(hs, stepErrors(*s, vol, "regular:recon=cubic", hs, Oracle::Analytic, cam), 1.9, 2.1,
                     std::string(name) + " cubic");
    }
}

TEST(Convergence, RegularStepOrderIsTwoOnSmoothFields)
{
    // Against ref on the same voxels: the reconstruction is the model ref integrates exactly, so
    // the whole error is the quadrature's, second order (the segment rule; the kinks of the
    // trilinear model at the cell faces add O(h^2) per cell face). A bias that does not vanish
    // with the step would level the error off and the order with it. ref integrates the
    // trilinear, data-interpolated model: cubic and the colour-interpolating variants are
    // measured on the linear fields above, against exact().
    const std::vector<double> hs{1.0, 0.5, 0.25};
    {
        const auto s = makeAnalyticScene("gaussian");
        const Volume vol = s->makeVolume(33);
        const Camera cam = sceneCamera(*s, 8);
        expectOrders(hs, stepErrors(*s, vol, "regular", hs, Oracle::Ref, cam), 1.85, 2.15, "gaussian");
        expectOrders(hs, stepErrors(*s, vol, "texture:value=data", hs, Oracle::Ref, cam), 1.85, 2.15,
                     "gaussian texture");
    }
    {
        // Marschner-Lobb at 41^3 is barely resolved: the asymptotic regime starts later
        const auto s = makeAnalyticScene("marschner-lobb");
        const Volume vol = s->makeVolume(41);
        const Camera cam = sceneCamera(*s, 8);
        expectOrders(hs, stepErrors(*s, vol, "regular", hs, Oracle::Ref, cam), 1.7, 2.3, "marschner-lobb");
    }
}

TEST(Convergence, CellFaceOrderIsTwoUnderVoxelRefinement)
{
    // Cell-face sampling has no step: its segments are the cell crossings, O(h) long, so on a
    // field the reconstruction reproduces the error is O(h^2) in the voxel size h
    const auto s = makeAnalyticScene("ramp");
    const Camera cam = sceneCamera(*s, 8);
    std::vector<double> hs, e;
    for (int n : {9, 17, 33}) {
        hs.push_back(1.0 / (n - 1));
        e.push_back(rmsAgainstExact(*s, renderScene(*s, s->makeVolume(n), "cellface", cam), cam));
    }
    expectOrders(hs, e, 1.85, 2.15, "cellface");
}

TEST(Convergence, ReconstructionOrdersByVoxelRefinement)
{
    // Data level: the reconstructed value at each sample against the analytic Gaussian. An
    // interpolating filter that reproduces polynomials of degree k - 1 has error O(h^k):
    // nearest k = 1, trilinear 2, quadratic (Lagrange, degree 2) 3, Catmull-Rom 3
    const auto s = makeAnalyticScene("gaussian");
    const Camera cam = sceneCamera(*s, 6);
    struct Case
    {
        const char* recon;
        double lo, hi;
    };
    const Case cases[] = {{"nearest", 0.85, 1.15},
                          {"trilinear", 1.85, 2.15},
                          {"quadratic", 2.7, 3.3},
                          {"cubic", 2.7, 3.3}};
    for (const Case& c : cases) {
        std::vector<double> hs, e;
        for (int n : {17, 33, 65}) {
            hs.push_back(1.0 / (n - 1));
            e.push_back(dataError(*s, s->makeVolume(n),
                                  std::string("regular:step=0.37,recon=") + c.recon, cam));
        }
        expectOrders(hs, e, c.lo, c.hi, c.recon);
    }
}

TEST(Convergence, ImageOrderUnderVoxelRefinement)
{
    // Image level, step 0.1 voxels (its quadrature error, 100x below the reconstruction's):
    // trilinear 2, quadratic 3, cubic >= 3 (Catmull-Rom's h^3 term is odd and largely cancels
    // along the ray: close to 4 observed). Nearest is 2 here, not 1: along an oblique ray the
    // rounding offset is equidistributed and its O(h) error averages out (docs/ACCURACY.md)
    const auto s = makeAnalyticScene("gaussian");
    const Camera cam = sceneCamera(*s, 8);
    struct Case
    {
        const char* recon;
        double lo, hi;
    };
    const Case cases[] = {{"nearest", 1.7, 2.3},
                          {"trilinear", 1.85, 2.15},
                          {"quadratic", 2.7, 3.3},
                          {"cubic", 3.0, 4.3}};
    for (const Case& c : cases) {
        std::vector<double> hs, e;
        for (int n : {9, 17, 33}) {
            hs.push_back(1.0 / (n - 1));
            e.push_back(rmsAgainstExact(
                *s, renderScene(*s, s->makeVolume(n), std::string("regular:step=0.1,recon=") + c.recon, cam),
                cam));
        }
        expectOrders(hs, e, c.lo, c.hi, c.recon);
    }
}
