// Every algorithm of Table 4.1 against closed forms and independent counts (issue: every DVR
// algorithm as a variant of the one integrator).
#include "support/Crossings.h"
#include "support/Scenes.h"
#include "support/SideChannels.h"

#include <vdbc/integrate/RayIntegrator.h>
#include <vdbc/render/Render.h>
#include <vdbc/io/VolumeLoader.h>

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <tuple>

using namespace vdbc;

using vdbc::test::downZ;
using vdbc::test::linearTf;

namespace {


/// linearSettings() on two threads
RenderSettings exactSettings(std::vector<double> taus = {0.11})
{
    RenderSettings s = vdbc::test::linearSettings(std::move(taus));
    s.threads = 2;
    return s;
}


const Channel& channel(const SideResult& r, const std::string& name)
{
    const Channel* c = r.image.find("A." + name);
    if (!c) throw std::runtime_error("no channel " + name);
    return *c;
}

float at(const SideResult& r, const std::string& name, int x, int y)
{
    return channel(r, name).data[size_t(y) * size_t(r.image.width) + size_t(x)];
}

struct VariantCase
{
    std::string spec;
    double alphaTol;  ///< tolerance on the image opacity
    double distTol;   ///< tolerance on the threshold distances (voxels)
};

void PrintTo(const VariantCase& c, std::ostream* os) { *os << c.spec; }

} // namespace

// ------------------------------------------------------------------------------------------
// One parameterised test over every variant: the homogeneous box (pbrt-v4's RenderTest idea)

class EveryVariant : public ::testing::TestWithParam<VariantCase>
{
};

TEST_P(EveryVariant, ConstantBoxGivesClosedFormAlpha)
{
    // Value 0.3 everywhere (with a halo, so wide stencils see a constant field): a = 0.3 per
    // voxel, rgb = 0.3; an axis-aligned ray crosses L = n - 1 voxels of the domain
    const VariantCase& vc = GetParam();
    const int n = 9;
    const Volume vol = vdbc::test::haloVolume(n, 2, [](int, int, int) { return 0.3f; });
    const double a = 0.3, L = n - 1;
    const double alpha = 1.0 - std::pow(1.0 - a, L);
    const SideResult r = renderSide(vol, parseAlgorithmSpec(vc.spec), downZ(n), linearTf(),
                                    exactSettings({0.11, 0.5, 0.9}), "A");
    const double taus[] = {0.11, 0.5, 0.9};
    for (int y = 0; y < 8; y += 3) {
        for (int x = 0; x < 8; x += 3) {
            SCOPED_TRACE("pixel " + std::to_string(x) + "," + std::to_string(y));
            EXPECT_NEAR(at(r, "A", x, y), alpha, vc.alphaTol);
            EXPECT_NEAR(at(r, "R", x, y), 0.3 * alpha, vc.alphaTol);
            for (int i = 0; i < 3; ++i) {
                // Beer-Lambert: unit * ln(1 - tau) / ln(1 - a) below the entry face
                const double d = std::log(1.0 - taus[i]) / std::log(1.0 - a);
                EXPECT_NEAR(at(r, "tau" + std::to_string(i) + ".volDist", x, y), d, vc.distTol);
            }
        }
    }
}

INSTANTIATE_TEST_SUITE_P(
    Table41, EveryVariant,
    ::testing::Values(VariantCase{"regular", 1e-6, 1e-5},
                      VariantCase{"regular:step=0.37", 1e-6, 1e-5},
                      VariantCase{"regular:recon=nearest", 1e-6, 1e-5},
                      VariantCase{"regular:recon=quadratic", 1e-6, 1e-5},
                      VariantCase{"regular:recon=cubic", 1e-6, 1e-5},
                      VariantCase{"regular:value=color", 1e-6, 1e-5},
                      VariantCase{"regular:value=color,weighted=no", 1e-6, 1e-5},
                      VariantCase{"regular:recon=cubic,value=color", 1e-6, 1e-5},
                      VariantCase{"cellface", 1e-6, 1e-5},
                      VariantCase{"cellface:recon=nearest,value=color", 1e-6, 1e-5},
                      VariantCase{"texture", 1e-6, 1e-5},
                      VariantCase{"texture:step=0.3", 1e-6, 1e-5},
                      VariantCase{"shearwarp", 1e-6, 1e-5},
                      VariantCase{"shearwarp:recon=triangle", 1e-6, 1e-5},
                      VariantCase{"projection", 1e-6, 1e-5},
                      VariantCase{"projection:value=data", 1e-6, 1e-5},
                      // Splatting: the per-ray footprint normalisation makes the opacity exact,
                      // and the slabs laid end to end make the threshold distances exact
                      VariantCase{"splat", 1e-5, 1e-5},
                      VariantCase{"splat:radius=1.5,sigma=0.6", 1e-5, 1e-5},
                      // The exact reference: only the float image rounds
                      VariantCase{"ref", 1e-6, 1e-6},
                      VariantCase{"preint", 1e-6, 1e-5},
                      VariantCase{"preint:step=0.37", 1e-6, 1e-5},
                      VariantCase{"adaptive", 1e-6, 1e-5}),
    [](const ::testing::TestParamInfo<VariantCase>& info) {
        std::string n = info.param.spec;
        for (char& c : n) {
            if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
        }
        return n;
    });

// ------------------------------------------------------------------------------------------
// Non-constant oracles for every variant: a field that varies across the rays (linear in x
// and y, constant along the view axis z), under a linear and under a step transfer function.
// Every sample of a ray then has the same value and colour, whatever the sampling positions,
// so the pixel is Beer-Lambert of one sample's (a, rgb), and that sample is worked out here
// from the reconstruction's documented stencil: the exact field where the reconstruction
// reproduces linear fields (trilinear, quadratic, cubic, the face triangles), the nearest
// voxel, or the stencil's classified voxels for colour interpolation. Splatting: every domain
// voxel within the radius is a slab of its own colour, its footprint (the closed form below,
// from the documented sigma and radius) normalised over the ray, composited in depth order.

namespace {

constexpr int kN = 9; // the domain [0, 8]^3, seen by downZ(kN): rays along -z, L = 8

/// The field of the oracles: linear in x and y, constant in z.
double rampValue(double x, double y) { return 0.15 + 0.045 * x + 0.035 * y; }

/// World x, y of the ray of pixel (px, py) of downZ(kN, 8): eye (4, 4, 19), image 6.4 wide,
/// +y up, rows from the top.
double pixelX(int px) { return 0.8 + (px + 0.5) * 0.8; }
double pixelY(int py) { return 7.2 - (py + 0.5) * 0.8; }

/// Piecewise-linear RGBA of control points (u, r, g, b, a), clamped at the ends.
struct Tf
{
    std::vector<std::array<double, 5>> points;
    std::array<double, 4> operator()(double u) const
    {
        if (u <= points.front()[0]) return {points.front()[1], points.front()[2], points.front()[3], points.front()[4]};
        for (size_t i = 1; i < points.size(); ++i) {
            if (u <= points[i][0]) {
                const auto& p = points[i - 1];
                const auto& q = points[i];
                const double w = (u - p[0]) / (q[0] - p[0]);
                return {p[1] + w * (q[1] - p[1]), p[2] + w * (q[2] - p[2]), p[3] + w * (q[3] - p[3]),
                        p[4] + w * (q[4] - p[4])};
            }
        }
        const auto& b = points.back();
        return {b[1], b[2], b[3], b[4]};
    }
    TransferFunction toTransferFunction(const std::string& name) const
    {
        std::vector<ControlPoint> cps;
        for (const auto& p : points) {
            cps.push_back({float(p[0]), Rgba{float(p[1]), float(p[2]), float(p[3]), float(p[4])}});
        }
        return TransferFunction(cps, name);
    }
};

/// rgb = a = u (linearTf()).
Tf linearOracleTf() { return Tf{{{0, 0, 0, 0, 0}, {1, 1, 1, 1, 1}}}; }
/// A sharp step at u = 0.5 (opacity 0.08 -> 0.55, red 0.2 -> 0.9) over 0.49 .. 0.51.
Tf stepOracleTf()
{
    return Tf{{{0, 0.2, 0.5, 0.1, 0.08}, {0.49, 0.2, 0.5, 0.1, 0.08}, {0.51, 0.9, 0.3, 0.6, 0.55},
               {1, 0.9, 0.3, 0.6, 0.55}}};
}

/// Catmull-Rom weights of the points -1, 0, 1, 2 at fraction t.
std::array<double, 4> catmullRom(double t)
{
    return {0.5 * (-t + 2 * t * t - t * t * t), 0.5 * (2 - 5 * t * t + 3 * t * t * t),
            0.5 * (t + 4 * t * t - 3 * t * t * t), 0.5 * (-t * t + t * t * t)};
}

/// The voxels (i, j) and weights with which @a spec reconstructs at (x, y) (z plays no part:
/// the field is constant along it and every stencil's z weights sum to 1).
std::vector<std::tuple<int, int, double>> stencilXY(const AlgorithmSpec& spec, double x, double y)
{
    const int i = int(std::floor(x)), j = int(std::floor(y));
    const double u = x - i, v = y - j;
    switch (spec.recon) {
    case Reconstruction::Nearest: return {{int(std::lround(x)), int(std::lround(y)), 1.0}};
    case Reconstruction::Trilinear:
        return {{i, j, (1 - u) * (1 - v)}, {i + 1, j, u * (1 - v)}, {i, j + 1, (1 - u) * v}, {i + 1, j + 1, u * v}};
    case Reconstruction::Triangle:
        // The face triangles split along u = v (the ray crosses faces z = k)
        if (u >= v) return {{i, j, 1 - u}, {i + 1, j, u - v}, {i + 1, j + 1, v}};
        return {{i, j, 1 - v}, {i, j + 1, v - u}, {i + 1, j + 1, u}};
    case Reconstruction::Cubic: {
        std::vector<std::tuple<int, int, double>> out;
        const auto wx = catmullRom(u), wy = catmullRom(v);
        for (int b = 0; b < 4; ++b)
            for (int a = 0; a < 4; ++a) out.emplace_back(i - 1 + a, j - 1 + b, wx[a] * wy[b]);
        return out;
    }
    case Reconstruction::Quadratic: break;
    }
    throw std::runtime_error("no stencil oracle for " + spec.canonical());
}

double clamp01(double x) { return std::min(std::max(x, 0.0), 1.0); }

/// One sample's (r, g, b, a) at (x, y) for a ray-casting variant, from the documented models.
std::array<double, 4> sampleOracle(const AlgorithmSpec& spec, const Tf& tf, double x, double y)
{
    if (spec.value == ValueInterp::Data) {
        if (spec.recon == Reconstruction::Nearest) return tf(rampValue(std::lround(x), std::lround(y)));
        return tf(rampValue(x, y)); // every other reconstruction reproduces a linear field
    }
    double r = 0, g = 0, b = 0, a = 0;
    for (const auto& [i, j, w] : stencilXY(spec, x, y)) {
        const auto c = tf(rampValue(i, j));
        const double wc = spec.opacityWeighted ? w * c[3] : w;
        r += wc * c[0];
        g += wc * c[1];
        b += wc * c[2];
        a += w * c[3];
    }
    if (spec.opacityWeighted) {
        r /= a;
        g /= a;
        b /= a;
    }
    return {clamp01(r), clamp01(g), clamp01(b), clamp01(a)};
}

/// The kernel's footprint on a line at distance @a d from its centre: the integral over
/// s in [-l, l], l = sqrt(R^2 - d^2), of exp(-(d^2 + s^2) / 2 sigma^2) - exp(-R^2 / 2 sigma^2),
/// = sigma sqrt(2 pi) exp(-d^2 / 2 sigma^2) erf(l / (sigma sqrt 2)) - 2 l exp(-R^2 / 2 sigma^2).
double footprintOracle(double d, double radius, double sigma)
{
    if (d >= radius) return 0.0;
    const double l = std::sqrt(radius * radius - d * d);
    return sigma * std::sqrt(2 * M_PI) * std::exp(-d * d / (2 * sigma * sigma)) * std::erf(l / (sigma * std::sqrt(2.0))) -
           2 * l * std::exp(-radius * radius / (2 * sigma * sigma));
}

/// A pixel's expected A, R and threshold distances: slabs (width in voxels, r, g, b, a) in
/// order, each of opacity 1 - (1 - a)^width (unit 1), laid end to end from the entry.
struct PixelOracle
{
    double alpha = 0.0, red = 0.0;
    std::vector<double> volDist; ///< NaN where not reached
};

PixelOracle compositeSlabs(const std::vector<std::array<double, 5>>& slabs, const std::vector<double>& taus)
{
    PixelOracle o;
    o.volDist.assign(taus.size(), std::numeric_limits<double>::quiet_NaN());
    double logT = 0.0, begin = 0.0;
    for (const auto& s : slabs) {
        const double la = std::log1p(-s[4]); // ln(1 - a) per unit
        const double seg = s[0] * la;
        for (size_t i = 0; i < taus.size(); ++i) {
            const double target = std::log1p(-taus[i]);
            if (std::isnan(o.volDist[i]) && logT + seg <= target && la < 0.0) {
                o.volDist[i] = begin + (target - logT) / la;
            }
        }
        o.red += std::exp(logT) * (1.0 - std::exp(seg)) * s[1];
        logT += seg;
        begin += s[0];
    }
    o.alpha = 1.0 - std::exp(logT);
    return o;
}

/// The oracle of pixel (px, py) for @a spec under @a tf.
PixelOracle pixelOracle(const AlgorithmSpec& spec, const Tf& tf, int px, int py, const std::vector<double>& taus,
                        const std::function<double(int, int, int)>& voxel, double radius = 2.0,
                        double sigma = 0.8)
{
    const double x = pixelX(px), y = pixelY(py), L = kN - 1;
    std::vector<std::array<double, 5>> slabs;
    if (spec.sampling != Sampling::Splat) {
        const auto c = sampleOracle(spec, tf, x, y);
        slabs.push_back({L, c[0], c[1], c[2], c[3]});
        return compositeSlabs(slabs, taus);
    }
    // Splatting: every voxel of the domain within the radius, in depth order (front layer
    // z = 8 first; within a layer, x fastest), its footprint normalised to sum to L
    double sum = 0.0;
    std::vector<std::pair<double, double>> slabValue; // footprint, voxel value
    for (int k = kN - 1; k >= 0; --k)
        for (int j = 0; j < kN; ++j)
            for (int i = 0; i < kN; ++i) {
                const double d = std::hypot(i - x, j - y);
                const double f = footprintOracle(d, radius, sigma);
                if (!(f > 0.0)) continue;
                sum += f;
                slabValue.emplace_back(f, voxel(i, j, k));
            }
    for (const auto& [f, v] : slabValue) {
        const auto c = tf(v);
        slabs.push_back({f * L / sum, c[0], c[1], c[2], c[3]});
    }
    return compositeSlabs(slabs, taus);
}

} // namespace

TEST_P(EveryVariant, RampAcrossTheRaysGivesTheReconstructionsClosedForm)
{
    const VariantCase& vc = GetParam();
    const AlgorithmSpec spec = parseAlgorithmSpec(vc.spec);
    const Volume vol = vdbc::test::haloVolume(kN, 2, [](int i, int j, int) { return float(rampValue(i, j)); });
    const std::vector<double> taus = {0.11, 0.5, 0.9};
    // Splatting: the documented default kernel (radius 2, sigma 0.8) unless the spec sets one
    const bool documentedKernel = vc.spec == "splat";
    const double radius = documentedKernel ? 2.0 : spec.radius, sigma = documentedKernel ? 0.8 : spec.sigma;
    int checked = 0, reached = 0;
    for (const auto& [tf, name] : {std::make_pair(linearOracleTf(), "linear"), std::make_pair(stepOracleTf(), "step")}) {
        const SideResult r = renderSide(vol, spec, downZ(kN), tf.toTransferFunction(name), exactSettings(taus), "A");
        for (int py = 0; py < 8; ++py) {
            for (int px = 0; px < 8; ++px) {
                // Pixels whose data value lies within the step's ramp are too sensitive to check
                if (std::string(name) == "step" && std::abs(rampValue(pixelX(px), pixelY(py)) - 0.5) < 0.02) continue;
                SCOPED_TRACE(std::string(name) + " pixel " + std::to_string(px) + "," + std::to_string(py));
                const PixelOracle o = pixelOracle(spec, tf, px, py, taus, [](int i, int j, int) { return rampValue(i, j); },
                                                  radius, sigma);
                ++checked;
                EXPECT_NEAR(at(r, "A", px, py), o.alpha, vc.alphaTol * 10);
                EXPECT_NEAR(at(r, "R", px, py), o.red, vc.alphaTol * 10);
                for (size_t i = 0; i < taus.size(); ++i) {
                    const float d = at(r, "tau" + std::to_string(i) + ".volDist", px, py);
                    if (std::isnan(o.volDist[i])) {
                        EXPECT_TRUE(std::isnan(d)) << "tau " << taus[i] << ": " << d;
                    } else {
                        ++reached;
                        EXPECT_NEAR(d, o.volDist[i], vc.distTol * 10) << "tau " << taus[i];
                    }
                }
            }
        }
    }
    EXPECT_GT(checked, 100);
    EXPECT_GT(reached, 100);
}

TEST(Splatting, SingleVoxelIsItsFootprintsSlab)
{
    // One voxel of value 0.8 at (4, 4, 4), 0 elsewhere (transparent under the linear TF): each
    // ray's image is the voxel's slab alone, of width footprint(d) * L / sum of the footprints
    // of every domain voxel within the radius (closed form, documented sigma 0.8, radius 2)
    const Volume vol = vdbc::test::denseVolume(kN, kN, kN, [](int i, int j, int k) {
        return i == 4 && j == 4 && k == 4 ? 0.8f : 0.0f;
    });
    const AlgorithmSpec spec = parseAlgorithmSpec("splat");
    const std::vector<double> taus = {0.05};
    const SideResult r = renderSide(vol, spec, downZ(kN), linearTf(), exactSettings(taus), "A");
    int inside = 0;
    for (int py = 0; py < 8; ++py) {
        for (int px = 0; px < 8; ++px) {
            SCOPED_TRACE("pixel " + std::to_string(px) + "," + std::to_string(py));
            const double d = std::hypot(pixelX(px) - 4.0, pixelY(py) - 4.0);
            const PixelOracle o = pixelOracle(spec, linearOracleTf(), px, py, taus, [](int i, int j, int k) {
                return i == 4 && j == 4 && k == 4 ? 0.8 : 0.0;
            });
            EXPECT_NEAR(at(r, "A", px, py), o.alpha, 1e-6);
            EXPECT_NEAR(at(r, "R", px, py), 0.8 * o.alpha, 1e-6);
            if (d < 2.0) {
                ++inside;
                EXPECT_GT(o.alpha, 1e-3);
            } else {
                EXPECT_EQ(o.alpha, 0.0);
            }
        }
    }
    EXPECT_GE(inside, 12);
}

// ------------------------------------------------------------------------------------------
// Data against colour interpolation

TEST(ValueInterpolation, LinearTransferFunctionCommutes)
{
    // rgb = a = u: classifying then interpolating equals interpolating then classifying, for
    // independent (not opacity-weighted) colour interpolation, whatever the field
    const Volume vol = vdbc::test::denseVolume(12, 10, 11, [](int i, int j, int k) {
        return float((i * 7 + j * 3 + k * 5) % 13) / 12.0f;
    });
    CameraSpec spec;
    spec.width = 24;
    spec.height = 20;
    spec.viewDir = Vec3d(0.3, -0.4, -1.0);
    const Camera cam = makeCamera(spec, Vec3d(0.0), Vec3d(11, 9, 10));
    for (const char* recon : {"trilinear", "nearest", "quadratic", "cubic"}) {
        const std::string base = std::string("regular:step=0.3,recon=") + recon;
        const SideResult d =
            renderSide(vol, parseAlgorithmSpec(base + ",value=data"), cam, linearTf(),
                       exactSettings(), "A");
        const SideResult c =
            renderSide(vol, parseAlgorithmSpec(base + ",value=color,weighted=no"), cam,
                       linearTf(), exactSettings(), "A");
        for (const char* ch : {"R", "A", "tau0.volDist"}) {
            const auto& x = channel(d, ch).data;
            const auto& y = channel(c, ch).data;
            for (size_t p = 0; p < x.size(); ++p) {
                if (std::isnan(x[p])) {
                    EXPECT_TRUE(std::isnan(y[p]));
                    continue;
                }
                // Quadratic/cubic colours are clamped to [0, 1]; this field stays inside
                ASSERT_NEAR(x[p], y[p], 2e-5) << recon << " " << ch << " pixel " << p;
            }
        }
    }
}

TEST(ValueInterpolation, StepTransferFunctionDiffersOnlyInTheStraddlingCell)
{
    // A ramp in x, u = i / 10 + 0.05 for voxel column i, constant along the view axis z. The
    // step TF jumps from a = 0 to a = 0.5 between u = 0.499 and 0.501. Data interpolation
    // classifies u(x) = x / 10 + 0.05: a = 0 below x = 4.49, 0.5 above x = 4.51. Colour
    // interpolation classifies the voxels (columns 0..4 transparent, 5..10 a = 0.5) and
    // interpolates: between x = 4 and x = 5 the opacity ramps as 0.5 (x - 4). So the two
    // differ exactly for rays with 4 < x < 5; each ray crosses L = 4 voxels.
    const TransferFunction step = TransferFunction::fromPresetOrFile("step");
    const Volume vol =
        vdbc::test::denseVolume(11, 5, 5, [](int i, int, int) { return i / 10.0f + 0.05f; });
    CameraSpec spec;
    spec.width = 100;
    spec.height = 1;
    spec.eye = Vec3d(5.0, 2.0, 20.0);
    spec.lookat = Vec3d(5.0, 2.0, 0.0);
    spec.orthoWidth = 10.0; // pixel x centre at world x = (px + 0.5) / 10
    const Camera cam = makeCamera(spec, Vec3d(0.0), Vec3d(10, 4, 4));
    const SideResult d =
        renderSide(vol, parseAlgorithmSpec("regular:value=data"), cam, step, exactSettings(), "A");
    const SideResult c =
        renderSide(vol, parseAlgorithmSpec("regular:value=color"), cam, step, exactSettings(), "A");
    int differing = 0;
    for (int px = 0; px < 100; ++px) {
        const double x = (px + 0.5) / 10.0;
        const float ad = at(d, "A", px, 0), ac = at(c, "A", px, 0);
        if (x > 4.0 && x < 5.0) {
            const double a = 0.5 * (x - 4.0);
            EXPECT_NEAR(ac, 1.0 - std::pow(1.0 - a, 4.0), 1e-5) << x;
            EXPECT_NEAR(ad, x < 4.5 ? 0.0 : 1.0 - std::pow(0.5, 4.0), 1e-6) << x;
            EXPECT_GT(std::abs(ad - ac), 1e-3) << x;
            ++differing;
        } else {
            EXPECT_NEAR(ad, ac, 1e-6) << x;
        }
    }
    EXPECT_EQ(differing, 10);
}

// ------------------------------------------------------------------------------------------
// Texture slicing against regular sampling

TEST(TextureSlicing, EqualsRegularSamplingInOrthographicViews)
{
    // Axis-aligned orthographic view: the first slice passes through the entry face, so the
    // slices are the regular positions from each ray's entry
    const Volume vol = vdbc::test::denseVolume(10, 10, 10, [](int i, int j, int k) {
        return float((i * 5 + j * 11 + k * 3) % 7) / 6.0f;
    });
    const Camera cam = downZ(10, 16);
    const SideResult tex = renderSide(vol, parseAlgorithmSpec("texture:step=0.4"), cam,
                                      linearTf(), exactSettings(), "A");
    const SideResult reg = renderSide(vol, parseAlgorithmSpec("regular:step=0.4,value=color"),
                                      cam, linearTf(), exactSettings(), "A");
    for (const char* ch : {"R", "A", "nSamples", "tau0.volDist"}) {
        const auto& x = channel(tex, ch).data;
        const auto& y = channel(reg, ch).data;
        for (size_t p = 0; p < x.size(); ++p) ASSERT_NEAR(x[p], y[p], 1e-5) << ch << " " << p;
    }
}

TEST(TextureSlicing, PerspectiveSpacingGrowsAsOneOverCosine)
{
    // Planes z = 9 - k * 0.5 seen from the eye at (0, 0, 20) looking down -z: a ray at angle
    // theta to the axis meets them 0.5 / cos(theta) apart, while regular steps stay 0.5 apart
    const ViewSliceSampling slices{Vec3d(0, 0, -1), -9.0, 0.5}; // n = J^T forward, c0 = n . (corner z = 9)
    const Vec3d dir = Vec3d(0.3, 0.2, -1.0).unit();
    const IsRay ray{Vec3d(0, 0, 20), dir};
    const double cosTheta = -dir[2];
    const double t0 = 11.0 / cosTheta, t1 = 20.0 / cosTheta; // z = 9 and z = 0
    std::vector<double> ts;
    slices.march(ray, t0, t1, [&](double t, const Vec3d& p) {
        ts.push_back(t);
        return true;
    });
    // Entry, the planes z = 8.5, 8, ..., 0.5 (17 of them), the exit
    ASSERT_EQ(ts.size(), 19u);
    for (size_t k = 1; k + 1 < ts.size(); ++k) {
        EXPECT_NEAR(ts[k] - ts[k - 1], 0.5 / cosTheta, 1e-9);
        EXPECT_NEAR(ray.pos(ts[k])[2], 9.0 - 0.5 * double(k), 1e-9);
    }
    std::vector<double> rs;
    RegularSampling{0.5}.march(ray, t0, t1, [&](double t, const Vec3d&) {
        rs.push_back(t);
        return true;
    });
    EXPECT_NEAR(rs[1] - rs[0], 0.5, 1e-12);
    EXPECT_GT(ts[1] - ts[0], rs[1] - rs[0] + 0.02);
}

// ------------------------------------------------------------------------------------------
// Sample counts against independently counted plane crossings

namespace {

/// Check the nSamples image of @a spec against countCrossings for every pixel.
void expectCountsAreCrossings(const Volume& vol, const Camera& cam, const std::string& spec,
                              int mask)
{
    // A transfer function that never becomes opaque, so that no ray stops early
    const TransferFunction grey = TransferFunction::fromPresetOrFile("grey");
    RenderSettings settings = exactSettings();
    settings.rangeLo = vol.minValue;
    settings.rangeHi = vol.maxValue;
    const SideResult r = renderSide(vol, parseAlgorithmSpec(spec), cam, grey, settings, "A");
    const Vec3d lo = vol.isBBox.min().asVec3d(), hi = vol.isBBox.max().asVec3d();
    int hits = 0;
    for (int y = 0; y < cam.height(); ++y) {
        for (int x = 0; x < cam.width(); ++x) {
            const WsRay w = cam.ray(x, y);
            const auto& map = *vol.grid->transform().baseMap();
            const IsRay ray{map.applyInverseMap(w.eye()), map.applyInverseJacobian(w.dir())};
            double t0, t1;
            if (!clipToBox(ray, lo, hi, t0, t1)) continue;
            ++hits;
            ASSERT_EQ(size_t(at(r, "nSamples", x, y)), vdbc::test::countPlaneCrossings(ray, t0, t1, mask))
                << spec << " pixel " << x << "," << y;
        }
    }
    EXPECT_GT(hits, cam.width() * cam.height() / 4);
}

Volume cube()
{
    return loadVolume(std::string(VDBC_SOURCE_DIR) + "/volumes/cube_4x4x4.vdb", LoadOptions{});
}

} // namespace

TEST(SampleCounts, CellFaceAndShearWarpOnTheCubeMatchPlaneCrossings)
{
    const Volume vol = cube();
    for (const Vec3d& view : {Vec3d(0, 0, -1), Vec3d(0.3, -0.2, -1), Vec3d(1, 1, 1),
                              Vec3d(-1, 0.4, 0.2), Vec3d(0.2, 1, 0.05)}) {
        CameraSpec spec;
        spec.width = spec.height = 23;
        spec.viewDir = view;
        const Camera cam = makeCamera(spec, Vec3d(0.0), Vec3d(3.0));
        expectCountsAreCrossings(vol, cam, "cellface", 0b111);
        expectCountsAreCrossings(vol, cam, "projection", 0b111);
        // Shear-warp: the integer planes of the axis most parallel to the view only
        int axis = 0;
        for (int a = 1; a < 3; ++a) {
            if (std::abs(view[a]) > std::abs(view[axis])) axis = a;
        }
        expectCountsAreCrossings(vol, cam, "shearwarp", 1 << axis);
    }
}

TEST(SampleCounts, HipipCellFaceCountImageHasThePlaneCrossingPattern)
{
    // The paper's Figure 6.1: the cell-face sample-count image of hipip is cross-hatched by
    // the integer planes the rays cross. Each pixel's count equals its ray's plane crossings,
    // and along an image row the count changes in unit steps where a ray starts crossing one
    // more plane.
    const Volume vol =
        loadVolume(std::string(VDBC_SOURCE_DIR) + "/volumes/hipip_ironProt_64x64x64_uint8.nhdr",
                   LoadOptions{});
    CameraSpec spec;
    spec.width = spec.height = 96;
    spec.viewDir = Vec3d(0.35, -0.25, -1.0);
    const Camera cam = makeCamera(spec, Vec3d(0.0), Vec3d(63.0));
    expectCountsAreCrossings(vol, cam, "cellface", 0b111);
}

// ------------------------------------------------------------------------------------------
// Reconstructions

TEST(Reconstruction, StencilsMatchOpenVdbSamplers)
{
    const Volume vol = vdbc::test::denseVolume(8, 8, 8, [](int i, int j, int k) {
        return float(std::sin(i * 1.3 + j * 0.7) + std::cos(k * 0.9 + i * 0.2));
    });
    openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> acc(vol.grid->tree());
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(1.0, 6.0);
    auto viaStencil = [&](auto recon, const Vec3d& p) {
        double v = 0.0, wsum = 0.0;
        decltype(recon)::stencil(p, [&](const openvdb::Coord& c, double w) {
            v += w * acc.getValue(c);
            wsum += w;
        });
        EXPECT_NEAR(wsum, 1.0, 1e-12);
        return v;
    };
    for (int i = 0; i < 200; ++i) {
        const Vec3d p(u(rng), u(rng), u(rng));
        EXPECT_NEAR(viaStencil(TrilinearRecon{}, p), TrilinearRecon::sample(acc, p), 1e-5);
        EXPECT_NEAR(viaStencil(QuadraticRecon{}, p), QuadraticRecon::sample(acc, p), 1e-5);
        EXPECT_NEAR(viaStencil(NearestRecon{}, p), NearestRecon::sample(acc, p), 1e-6);
    }
}

TEST(Reconstruction, TrilinearLeafFetchIsBoxSamplerBitForBit)
{
    // TrilinearRecon reads the eight values from the leaf buffer when the cell lies in one
    // leaf, through the accessor otherwise: every case must give BoxSampler's value exactly.
    // A 20^3 block spans the leaf borders at 8 and 16, with background around it, an inactive
    // voxel with a non-zero value, and a constant 128^3 tile (no leaf) at x = 128.
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    auto wacc = grid->getAccessor();
    for (int k = 0; k < 20; ++k)
        for (int j = 0; j < 20; ++j)
            for (int i = 0; i < 20; ++i)
                wacc.setValue(Coord(i, j, k), float(std::sin(0.37 * i + 0.11 * j * k) + 0.01 * k));
    wacc.setValueOff(Coord(9, 9, 9), 0.75f);                         // inactive, non-zero
    grid->tree().addTile(2, Coord(128, 0, 0), 0.5f, true);          // a 128^3 active tile
    openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> acc(grid->tree());
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(-2.0, 22.0), far(120.0, 140.0);
    int inLeaf = 0, across = 0;
    for (int n = 0; n < 20000; ++n) {
        const Vec3d p = n % 4 == 3 ? Vec3d(far(rng), u(rng), u(rng)) : Vec3d(u(rng), u(rng), u(rng));
        const Coord c = Coord::floor(p);
        ((c.x() & 7) != 7 && (c.y() & 7) != 7 && (c.z() & 7) != 7 ? inLeaf : across) += 1;
        const float expected = openvdb::tools::BoxSampler::sample(acc, p);
        ASSERT_EQ(TrilinearRecon::sample(acc, p), expected) << p;
    }
    // Cell corners on the leaf borders, exactly
    for (double x : {7.0, 7.5, 8.0, 15.999, 16.0}) {
        const Vec3d p(x, x - 0.25, 8.5);
        EXPECT_EQ(TrilinearRecon::sample(acc, p), openvdb::tools::BoxSampler::sample(acc, p)) << p;
    }
    EXPECT_GT(inLeaf, 1000);
    EXPECT_GT(across, 1000);
}

TEST(Reconstruction, CubicInterpolatesAndReproducesQuadratics)
{
    // f = 0.5 + 0.1 x - 0.02 y^2 + 0.03 x z: Catmull-Rom reproduces polynomials of degree 2 per
    // axis (and their products) exactly
    auto f = [](double x, double y, double z) { return 0.5 + 0.1 * x - 0.02 * y * y + 0.03 * x * z; };
    const Volume vol = vdbc::test::denseVolume(8, 8, 8, [&](int i, int j, int k) {
        return float(f(i, j, k));
    });
    openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> acc(vol.grid->tree());
    for (const Vec3d& p : {Vec3d(3.25, 2.5, 4.75), Vec3d(2.1, 3.9, 3.3), Vec3d(4, 4, 4)}) {
        EXPECT_NEAR(CubicRecon::sample(acc, p), f(p[0], p[1], p[2]), 2e-5);
    }
    EXPECT_NEAR(CubicRecon::sample(acc, Vec3d(3, 2, 5)), f(3, 2, 5), 1e-6);
}

TEST(Reconstruction, TriangleIsBarycentricOnTheFace)
{
    // On the face z = 2 of the cell at (1, 1): vertices f(1,1), f(2,1), f(2,2) for u >= v
    const Volume vol = vdbc::test::denseVolume(4, 4, 4, [](int i, int j, int k) {
        return float(i * 10 + j * 3 + k * 100);
    });
    openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> acc(vol.grid->tree());
    const double u = 0.7, v = 0.2; // x = 1.7, y = 1.2, u >= v
    const double f00 = 213, f10 = 223, f11 = 226;
    EXPECT_NEAR(TriangleRecon::sample(acc, Vec3d(1.7, 1.2, 2.0)),
                (1 - u) * f00 + (u - v) * f10 + v * f11, 1e-4);
    // A linear field is reproduced exactly on either triangle
    EXPECT_NEAR(TriangleRecon::sample(acc, Vec3d(1.3, 1.8, 2.0)), 13 + 5.4 + 200, 1e-4);
}

// ------------------------------------------------------------------------------------------
// Splatting

namespace {

/// The kernel of the default splat spec (documented: radius 2, sigma 0.8 voxels).
SplatKernel defaultKernel()
{
    const AlgorithmSpec spec = parseAlgorithmSpec("splat");
    return SplatKernel{spec.radius, spec.sigma};
}

/// The documented kernel, written here: exp(-r^2 / 2 sigma^2) - exp(-R^2 / 2 sigma^2) inside R.
double kernelOracle(double r, double radius = 2.0, double sigma = 0.8)
{
    return r < radius ? std::exp(-r * r / (2 * sigma * sigma)) - std::exp(-radius * radius / (2 * sigma * sigma)) : 0.0;
}

/// Its integral over space in closed form: 4 pi int_0^R r^2 k(r) dr
/// = (2 pi)^(3/2) sigma^3 erf(R / (sigma sqrt 2)) - 4 pi sigma^2 R e - 4/3 pi R^3 e,
/// e = exp(-R^2 / 2 sigma^2).
double kernelVolumeOracle(double radius = 2.0, double sigma = 0.8)
{
    const double e = std::exp(-radius * radius / (2 * sigma * sigma));
    return std::pow(2 * M_PI, 1.5) * sigma * sigma * sigma * std::erf(radius / (sigma * std::sqrt(2.0))) -
           4 * M_PI * sigma * sigma * radius * e - 4.0 / 3.0 * M_PI * radius * radius * radius * e;
}

} // namespace

TEST(Splatting, FootprintEqualsTheDocumentedKernelsIntegral)
{
    // Against the documented kernel written here (sigma 0.8, radius 2): its values, its
    // footprint by midpoint quadrature of that kernel, and the closed form of the footprint
    const SplatKernel k = defaultKernel();
    for (double r : {0.0, 0.3, 0.8, 1.0, 1.7, 1.99}) {
        EXPECT_NEAR(k.value(r), kernelOracle(r), 1e-15) << r;
        const double l = std::sqrt(4.0 - r * r);
        const int n = 200000;
        double sum = 0.0;
        for (int i = 0; i < n; ++i) {
            const double s = -l + (i + 0.5) * 2.0 * l / n;
            sum += kernelOracle(std::sqrt(r * r + s * s)) * 2.0 * l / n;
        }
        EXPECT_NEAR(k.footprint(r), sum, 1e-7) << r;
        EXPECT_NEAR(k.footprint(r), footprintOracle(r, 2.0, 0.8), 1e-12) << r;
    }
    // Values a wrong sigma or radius could not give: the centre's footprint
    // 0.8 sqrt(2 pi) erf(2 / (0.8 sqrt 2)) - 4 exp(-3.125)
    EXPECT_NEAR(k.footprint(0.0), 0.8 * std::sqrt(2 * M_PI) * std::erf(2.0 / (0.8 * std::sqrt(2.0))) - 4.0 * std::exp(-3.125), 1e-12);
    EXPECT_EQ(k.footprint(2.0), 0.0);
    EXPECT_EQ(k.value(2.0), 0.0);
}

TEST(Splatting, KernelsFormAPartitionOfUnity)
{
    // Sum over the lattice of k(x - v), divided by the kernel's integral over space in closed
    // form (so a unit-density field has density 1), is 1 up to the Gaussian's ripple; so is
    // the sum of the footprints of the lattice columns around a line along z, per unit length
    const SplatKernel k = defaultKernel();
    const double volume = kernelVolumeOracle();
    // The closed form against shells of the documented kernel
    double shells = 0.0;
    const int n = 100000;
    for (int i = 0; i < n; ++i) {
        const double r = (i + 0.5) * 2.0 / n;
        shells += 4.0 * M_PI * r * r * kernelOracle(r) * 2.0 / n;
    }
    EXPECT_NEAR(volume, shells, 1e-9);
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    double worst = 0.0, worstLine = 0.0;
    for (int s = 0; s < 50; ++s) {
        const Vec3d x(u(rng), u(rng), u(rng));
        double sum = 0.0, line = 0.0;
        for (int i = -3; i <= 3; ++i)
            for (int j = -3; j <= 3; ++j) {
                line += k.footprint(std::hypot(x[0] - i, x[1] - j));
                for (int l = -3; l <= 3; ++l) sum += k.value((x - Vec3d(i, j, l)).length());
            }
        worst = std::max(worst, std::abs(sum / volume - 1.0));
        worstLine = std::max(worstLine, std::abs(line / volume - 1.0));
    }
    // The truncation at R = 2.5 sigma leaves a ripple below 1 %; per-ray normalisation of the
    // footprints removes it for rendering
    EXPECT_LT(worst, 1e-2);
    EXPECT_LT(worstLine, 1e-2);
}

TEST(Splatting, SamplePositionsMatchBruteForce)
{
    // Every domain voxel within R of the ray, at its closest approach, in depth order
    const Volume vol = vdbc::test::denseVolume(6, 5, 7, [](int i, int j, int k) {
        return 0.1f + 0.001f * float(i + 6 * j + 30 * k);
    });
    const SplatKernel kernel{1.6, 0.7};
    const IsRay ray{Vec3d(-3.0, 1.3, 2.2), Vec3d(1.0, 0.25, 0.4).unit() * 0.5};
    double t0, t1;
    ASSERT_TRUE(clipToBox(ray, Vec3d(0.0), Vec3d(5, 4, 6), t0, t1));
    openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> acc(vol.grid->tree());
    const TransferFunction tf = linearTf();
    const Classifier classify{&tf, 0.0f, 1.0f};
    std::vector<RaySample> buffer, record;
    RayRecord rec;
    integrateSplatRay(ray, t0, t1, kernel, vol.isBBox, acc, classify, exactSettings().integrator,
                      buffer, &record, rec);

    // Brute force over every voxel of the domain
    std::vector<std::pair<double, float>> expected;
    const Vec3d dHat = ray.dir.unit();
    for (int k = 0; k < 7; ++k)
        for (int j = 0; j < 5; ++j)
            for (int i = 0; i < 6; ++i) {
                const Vec3d w = Vec3d(i, j, k) - ray.eye;
                const double along = w.dot(dHat);
                const double dist = (w - dHat * along).length();
                if (dist < kernel.radius) {
                    const double t = std::min(std::max(along / ray.dir.length(), t0), t1);
                    expected.emplace_back(t, 0.1f + 0.001f * float(i + 6 * j + 30 * k));
                }
            }
    std::stable_sort(expected.begin(), expected.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    ASSERT_EQ(record.size(), expected.size());
    double widthSum = 0.0;
    for (size_t i = 0; i < record.size(); ++i) {
        EXPECT_NEAR(record[i].t, expected[i].first, 1e-9);
        widthSum += record[i].width;
    }
    // Each sample holds its own voxel's value (a neighbour's differs by 0.001 or more): the
    // (time, value) pairs are the same, compared in one order (samples of equal time, e.g. the
    // ones clamped to the entry, may come in any order)
    auto byTimeThenValue = [](std::vector<std::pair<double, float>> v) {
        for (auto& p : v) p.first = std::round(p.first * 1e6);
        std::sort(v.begin(), v.end());
        return v;
    };
    std::vector<std::pair<double, float>> got;
    for (const RaySample& x : record) got.emplace_back(x.t, x.value);
    const auto g = byTimeThenValue(got), e = byTimeThenValue(expected);
    for (size_t i = 0; i < g.size(); ++i) {
        EXPECT_EQ(g[i].first, e[i].first) << "sample " << i;
        EXPECT_EQ(g[i].second, e[i].second) << "sample " << i;
    }
    // Normalised footprints sum to the ray's length in the domain
    EXPECT_NEAR(widthSum, t1 - t0, 1e-9);
    EXPECT_EQ(rec.nSamples, record.size());
}
