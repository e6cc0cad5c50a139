/// @file AnalyticScenes.h
/// @brief Analytic volumes whose ray integrals are known: the ground truth of the accuracy
/// studies (docs/ACCURACY.md, `vdb_compare bench --scene NAME`).
///
/// A scene is an analytic data field f(x) on a world-space box (the domain), a transfer
/// function, a value range and an opacity unit. It gives
///   - makeVolume(n, halo): the field sampled at the voxel centres of an n-per-axis grid whose
///     voxel centres span the domain exactly (voxel size (max - min) / (n - 1) per axis), plus
///     @a halo voxels of the same field outside it (so that wide stencils, quadratic and cubic,
///     see the field and not the background near the domain's faces); every voxel of the grid
///     is active, isBBox is the domain;
///   - exact(ray): the continuous answer for a world ray: premultiplied colour, opacity and the
///     volume distance at which each threshold is reached.
///
/// The continuous model is the limit of the renderer's compositing (docs/METRICS.md) for
/// vanishing segments, applied to the *analytic* field: with u(x) = (f(x) - lo) / (hi - lo)
/// and (c, a) = TF(u) evaluated in double precision, the extinction is
/// sigma(x) = -ln(1 - a(x)) / unit and along the ray, from the domain entry t_e,
///
///     tau(t) = int_{t_e}^{t} sigma,   A = 1 - exp(-tau(t_x)),   C = int_{t_e}^{t_x} c sigma exp(-tau) dt,
///
/// and threshold T is reached where tau(t) = -ln(1 - T) (volume distance t - t_e).
///
/// | scene            | field                                     | exact(): how                                  |
/// |------------------|-------------------------------------------|-----------------------------------------------|
/// | `box`            | constant 0.6                              | Beer-Lambert closed form                      |
/// | `ramp`           | linear, u = 0.1 + 0.8 (x + y + z) / 3     | tau and the thresholds closed form; C by adaptive Gauss-Kronrod of the closed-form integrand |
/// | `linear-color`   | linear in x, TF of constant opacity       | closed form (constant sigma, linear colour)   |
/// | `gaussian`       | exp(-|x - c|^2 / (2 s^2)), s = 0.2        | referenceIntegral()                           |
/// | `sphere`         | 1 inside a ball of radius 0.35, 0 outside | chord length closed form (hard boundary)      |
/// | `marschner-lobb` | Marschner & Lobb (1994), f_M = 6, alpha = 0.25, on [-1, 1]^3 | referenceIntegral() |
///
/// Trilinear reconstruction reproduces the linear fields (`ramp`, `linear-color`), so on them
/// the renderer converges to exact() as the step shrinks; on the others it converges to the
/// integral of the reconstructed field, and to exact() only as the voxel size shrinks too.
#pragma once

#include "vdbc/scene/Camera.h"
#include "vdbc/integrate/Compositing.h"
#include "vdbc/integrate/GaussKronrod.h"
#include "vdbc/render/Render.h"
#include "vdbc/scene/TransferFunction.h"
#include "vdbc/core/Volume.h"

#include <openvdb/openvdb.h>

#include <array>
#include <memory>
#include <string>
#include <vector>

namespace vdbc {

/// The continuous answer for one world ray.
struct ExactRay
{
    bool hit = false;          ///< the ray meets the domain
    double entry = 0.0;        ///< ray time of the domain entry (world)
    double exit = 0.0;         ///< ray time of the domain exit (world)
    std::array<double, 4> rgba{0.0, 0.0, 0.0, 0.0}; ///< premultiplied R, G, B and opacity A
    double opticalDepth = 0.0; ///< tau over the whole chord
    /// Per threshold: the volume distance t_T - t_entry where the opacity reaches it; NaN if
    /// the ray leaves the domain first (or misses it).
    std::vector<double> volDist;
};

/// RGBA of @a tf at normalised value @a u, in double precision (the same piecewise-linear
/// function as TransferFunction::operator(), clamped to the first and last control points).
std::array<double, 4> classifyExact(const TransferFunction& tf, double u);

class AnalyticScene
{
public:
    virtual ~AnalyticScene() = default;

    virtual std::string name() const = 0;
    virtual std::string description() const = 0;
    /// The analytic data value at a world-space point (inside the domain and its halo).
    virtual double field(const Vec3d& ws) const = 0;
    /// The exact answer; the default is referenceIntegral().
    virtual ExactRay exact(const WsRay& ray, const std::vector<double>& thresholds) const;
    /// Ray times in (t0, t1) where the classified field is not smooth (the sphere's surface):
    /// referenceIntegral() splits its panels there. Default: none.
    virtual std::vector<double> breakpoints(const WsRay& ray, double t0, double t1) const;
    /// A length (world) below which the field has no structure: the initial panel size of
    /// referenceIntegral().
    virtual double featureLength() const { return 0.05; }

    const Vec3d& wsMin() const { return mWsMin; }
    const Vec3d& wsMax() const { return mWsMax; }
    const TransferFunction& tf() const { return mTf; }
    double rangeLo() const { return mRangeLo; }
    double rangeHi() const { return mRangeHi; }
    double opacityUnit() const { return mUnit; }
    /// Voxels per axis of the default volume.
    int defaultResolution() const { return mDefaultResolution; }

    /// The classified colour and extinction sigma = -ln(1 - a) / unit at a world point.
    void classifyAt(const Vec3d& ws, std::array<double, 3>& color, double& sigma) const;

    /// The field sampled on n voxel centres per axis spanning the domain, plus @a halo voxels
    /// on every side; all voxels active. @throw UsageError if n < 2 or halo < 0.
    Volume makeVolume(int n, int halo = 2) const;
    /// The voxel size (world, per axis) of makeVolume(n).
    Vec3d voxelSize(int n) const;

    /// Render settings that match exact(): the scene's range and opacity unit, @a thresholds,
    /// no early stop (stop opacity 1), front to back.
    RenderSettings renderSettings(const std::vector<double>& thresholds = {0.11},
                                  int threads = 0) const;

protected:
    AnalyticScene(Vec3d wsMin, Vec3d wsMax, TransferFunction tf, double rangeLo, double rangeHi,
                  double unit, int defaultResolution);

    Vec3d mWsMin, mWsMax;
    TransferFunction mTf;
    double mRangeLo, mRangeHi, mUnit;
    int mDefaultResolution;
};

/// Clip a world ray to the box [lo, hi] and t >= 0 (double precision slab test).
/// @return false if it misses.
bool clipWorldRay(const WsRay& ray, const Vec3d& lo, const Vec3d& hi, double& t0, double& t1);

/// The continuous answer by adaptive quadrature of the analytic field along the ray,
/// independent of the renderer: the chord is split into panels no longer than
/// featureLength() and at the breakpoints; each panel is integrated by 12-point
/// Gauss-Legendre, the optical depth at every node by a nested 12-point Gauss-Legendre rule,
/// and a panel is bisected (up to 30 levels) until its optical depth and colour agree with the
/// sum of its halves within @a tol (absolute, scaled by the panel's share of the chord).
/// Thresholds are located in their panel by safeguarded Newton iteration on the nested rule.
ExactRay referenceIntegral(const AnalyticScene& scene, const WsRay& ray,
                           const std::vector<double>& thresholds, double tol = 1e-12);

/// `box`, `ramp`, `linear-color`, `gaussian`, `sphere`, `marschner-lobb`.
std::vector<std::string> analyticSceneNames();

/// @throw UsageError naming @a name and listing analyticSceneNames().
std::unique_ptr<AnalyticScene> makeAnalyticScene(const std::string& name);

/// Adaptive 15-point Gauss-Kronrod quadrature of a vector-valued function on [a, b]: bisects
/// until |K15 - G7| <= tol * (share of the interval) in every component (up to 40 levels).
template<size_t N, class F>
std::array<double, N> integrateGaussKronrod(F&& f, double a, double b, double tol);

} // namespace vdbc

// ------------------------------------------------------------------------------------------
// Implementation of the template

namespace vdbc {
namespace detail {

template<size_t N, class F>
void gaussKronrodPanel(F& f, double a, double b, std::array<double, N>& k15,
                       std::array<double, N>& g7)
{
    // QUADPACK's qk15 nodes and weights
    const double* xgk = Qk15::xgk;
    const double* wgk = Qk15::wgk;
    const double* wg = Qk15::wg;
    const double c = 0.5 * (a + b), h = 0.5 * (b - a);
    k15.fill(0.0);
    g7.fill(0.0);
    const std::array<double, N> fc = f(c);
    for (size_t i = 0; i < N; ++i) {
        k15[i] = wgk[7] * fc[i];
        g7[i] = wg[3] * fc[i];
    }
    for (int j = 0; j < 7; ++j) {
        const std::array<double, N> f1 = f(c - h * xgk[j]), f2 = f(c + h * xgk[j]);
        for (size_t i = 0; i < N; ++i) {
            k15[i] += wgk[j] * (f1[i] + f2[i]);
            if (j % 2 == 1) g7[i] += wg[j / 2] * (f1[i] + f2[i]);
        }
    }
    for (size_t i = 0; i < N; ++i) {
        k15[i] *= h;
        g7[i] *= h;
    }
}

template<size_t N, class F>
void gaussKronrodRecurse(F& f, double a, double b, double tol, int depth,
                         std::array<double, N>& sum)
{
    std::array<double, N> k15, g7;
    gaussKronrodPanel<N>(f, a, b, k15, g7);
    bool ok = true;
    for (size_t i = 0; i < N; ++i) ok = ok && std::abs(k15[i] - g7[i]) <= tol;
    if (ok || depth >= 40) {
        for (size_t i = 0; i < N; ++i) sum[i] += k15[i];
        return;
    }
    const double m = 0.5 * (a + b);
    gaussKronrodRecurse<N>(f, a, m, 0.5 * tol, depth + 1, sum);
    gaussKronrodRecurse<N>(f, m, b, 0.5 * tol, depth + 1, sum);
}

} // namespace detail

template<size_t N, class F>
std::array<double, N> integrateGaussKronrod(F&& f, double a, double b, double tol)
{
    std::array<double, N> sum{};
    if (!(b > a)) return sum;
    detail::gaussKronrodRecurse<N>(f, a, b, tol, 0, sum);
    return sum;
}

} // namespace vdbc
