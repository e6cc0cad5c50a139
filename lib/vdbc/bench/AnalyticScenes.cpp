/// @file AnalyticScenes.cpp
/// @brief The analytic scenes, their closed forms and the independent reference quadrature.
#include "vdbc/bench/AnalyticScenes.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/io/VolumeLoader.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>

namespace vdbc {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Gauss-Legendre nodes and weights on [-1, 1] (Newton on the Legendre recurrence).
struct GaussLegendre
{
    static constexpr int N = 12;
    double x[N], w[N];
    GaussLegendre()
    {
        for (int i = 0; i < N; ++i) {
            double z = std::cos(M_PI * (i + 0.75) / (N + 0.5)), dp = 1.0;
            for (int it = 0; it < 100; ++it) {
                double p0 = 1.0, p1 = 0.0;
                for (int j = 1; j <= N; ++j) {
                    const double p2 = p1;
                    p1 = p0;
                    p0 = ((2.0 * j - 1.0) * z * p1 - (j - 1.0) * p2) / j;
                }
                dp = N * (z * p0 - p1) / (z * z - 1.0);
                const double dz = p0 / dp;
                z -= dz;
                if (std::abs(dz) < 1e-16) break;
            }
            x[i] = z;
            w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
        }
    }
};

const GaussLegendre& gaussLegendre()
{
    static const GaussLegendre gl;
    return gl;
}

/// exp(-tau) with exp(-inf) = 0.
double transmittance(double tau) { return std::exp(-tau); }

/// Threshold T -> the optical depth -ln(1 - T) at which it is reached.
double depthOf(double threshold) { return -std::log1p(-threshold); }

/// One ray of referenceIntegral(): the field's colour and extinction along it.
class RayQuadrature
{
public:
    RayQuadrature(const AnalyticScene& scene, const WsRay& ray) : mScene(scene), mRay(ray) {}

    void eval(double t, std::array<double, 3>& c, double& sigma) const
    {
        mScene.classifyAt(mRay.eye() + mRay.dir() * t, c, sigma);
    }

    double sigma(double t) const
    {
        std::array<double, 3> c;
        double s;
        eval(t, c, s);
        return s;
    }

    /// int_a^b sigma by 12-point Gauss-Legendre.
    double depth(double a, double b) const
    {
        const GaussLegendre& gl = gaussLegendre();
        const double m = 0.5 * (a + b), h = 0.5 * (b - a);
        double sum = 0.0;
        for (int j = 0; j < GaussLegendre::N; ++j) sum += gl.w[j] * sigma(m + h * gl.x[j]);
        return sum * h;
    }

    struct Panel
    {
        double a = 0.0, b = 0.0;
        double dTau = 0.0;                 ///< optical depth across the panel
        std::array<double, 3> c{0, 0, 0};  ///< emitted colour, relative to the entry transmittance
    };

    /// Integrate one panel: the colour integral by Gauss-Legendre, the optical depth at each of
    /// its nodes by a nested Gauss-Legendre rule from the panel's start.
    Panel panel(double a, double b) const
    {
        const GaussLegendre& gl = gaussLegendre();
        const double m = 0.5 * (a + b), h = 0.5 * (b - a);
        Panel p;
        p.a = a;
        p.b = b;
        for (int j = 0; j < GaussLegendre::N; ++j) {
            const double t = m + h * gl.x[j];
            std::array<double, 3> c;
            double s;
            eval(t, c, s);
            p.dTau += gl.w[j] * s;
            const double wT = gl.w[j] * s * transmittance(depth(a, t));
            for (int i = 0; i < 3; ++i) p.c[i] += wT * c[i];
        }
        p.dTau *= h;
        for (int i = 0; i < 3; ++i) p.c[i] *= h;
        return p;
    }

    /// Bisect [whole.a, whole.b] until the whole agrees with its two halves within @a tol;
    /// append the accepted panels in order.
    void refine(const Panel& whole, double tol, int depthLevel, std::vector<Panel>& out) const
    {
        const double mid = 0.5 * (whole.a + whole.b);
        const Panel l = panel(whole.a, mid), r = panel(mid, whole.b);
        double err = std::abs(whole.dTau - (l.dTau + r.dTau));
        const double tl = transmittance(l.dTau);
        for (int i = 0; i < 3; ++i) err = std::max(err, std::abs(whole.c[i] - (l.c[i] + tl * r.c[i])));
        if (err <= tol || depthLevel >= 30 || !(mid > whole.a && mid < whole.b)) {
            out.push_back(l);
            out.push_back(r);
            return;
        }
        refine(l, 0.5 * tol, depthLevel + 1, out);
        refine(r, 0.5 * tol, depthLevel + 1, out);
    }

    /// The time in [p.a, p.b] where the optical depth from the panel's start reaches @a target
    /// (0 < target <= p.dTau): safeguarded Newton on the nested rule.
    double solveDepth(const Panel& p, double target) const
    {
        double lo = p.a, hi = p.b;
        double t = p.a + (p.b - p.a) * std::min(1.0, target / p.dTau);
        for (int it = 0; it < 100; ++it) {
            const double g = depth(p.a, t) - target;
            if (g == 0.0) return t;
            if (g > 0.0) hi = t;
            else lo = t;
            const double s = sigma(t);
            double next = s > 0.0 ? t - g / s : 0.5 * (lo + hi);
            if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
            if (std::abs(next - t) <= 1e-15 * std::max(1.0, std::abs(t))) return next;
            t = next;
        }
        return t;
    }

private:
    const AnalyticScene& mScene;
    WsRay mRay;
};

/// Fill in the misses and the zero-length chords.
bool startExact(const AnalyticScene& scene, const WsRay& ray, size_t numThresholds,
                ExactRay& r)
{
    r.volDist.assign(numThresholds, kNaN);
    double t0, t1;
    if (!clipWorldRay(ray, scene.wsMin(), scene.wsMax(), t0, t1)) return false;
    r.hit = true;
    r.entry = t0;
    r.exit = t1;
    return true;
}

/// Volume distances of a chord whose optical depth grows as @a tauOf(s), s = distance from
/// the entry, monotone, over [0, L]: bisection to the last bit.
void solveThresholds(const std::vector<double>& thresholds, double L, double tauTotal,
                     const std::function<double(double)>& tauOf, ExactRay& r)
{
    for (size_t k = 0; k < thresholds.size(); ++k) {
        const double target = depthOf(thresholds[k]);
        if (target == 0.0) {
            r.volDist[k] = 0.0;
            continue;
        }
        if (!(tauTotal >= target)) continue;
        double lo = 0.0, hi = L;
        for (int it = 0; it < 200 && hi - lo > 1e-16 * std::max(1.0, L); ++it) {
            const double mid = 0.5 * (lo + hi);
            if (tauOf(mid) >= target) hi = mid;
            else lo = mid;
        }
        r.volDist[k] = 0.5 * (lo + hi);
    }
}

// ------------------------------------------------------------------------------------------
// The scenes

TransferFunction twoPointTf(const Rgba& c0, const Rgba& c1, const std::string& name)
{
    return TransferFunction({ControlPoint{0.0f, c0}, ControlPoint{1.0f, c1}}, name);
}

/// Constant value 0.6 in [0, 1]^3: a = 0.15 per unit 0.1, Beer-Lambert.
class BoxScene final : public AnalyticScene
{
public:
    BoxScene()
        : AnalyticScene(Vec3d(0.0), Vec3d(1.0),
                        twoPointTf({0, 0, 0, 0}, {1.0f, 0.8f, 0.5f, 0.25f}, "box"), 0.0, 1.0,
                        0.1, 17)
    {
    }
    std::string name() const override { return "box"; }
    std::string description() const override
    {
        return "homogeneous box: value 0.6 on [0,1]^3, a = 0.15 per 0.1 world units; "
               "Beer-Lambert closed form";
    }
    double field(const Vec3d&) const override { return kValue; }
    double featureLength() const override { return 1.0; }

    ExactRay exact(const WsRay& ray, const std::vector<double>& thresholds) const override
    {
        ExactRay r;
        if (!startExact(*this, ray, thresholds.size(), r)) return r;
        const std::array<double, 4> c = classifyExact(mTf, kValue);
        const double L = r.exit - r.entry;
        const double logT1 = std::log1p(-c[3]) / mUnit; // log-transmittance per world unit
        r.opticalDepth = -logT1 * L;
        const double alpha = -std::expm1(logT1 * L);
        for (int i = 0; i < 3; ++i) r.rgba[i] = c[i] * alpha;
        r.rgba[3] = alpha;
        for (size_t k = 0; k < thresholds.size(); ++k) {
            const double d = std::log1p(-thresholds[k]) / logT1;
            if (d <= L) r.volDist[k] = d;
        }
        return r;
    }

    static constexpr double kValue = 0.6;
};

/// A linear field u(x) = u0 + g . x with a two-point (linear) TF: the optical depth and the
/// thresholds in closed form, the colour by adaptive Gauss-Kronrod of its closed-form
/// integrand. Shared by `ramp` (opacity linear in u) and `linear-color` (constant opacity).
class LinearScene : public AnalyticScene
{
public:
    LinearScene(double u0, const Vec3d& gradient, TransferFunction tf, int n)
        : AnalyticScene(Vec3d(0.0), Vec3d(1.0), std::move(tf), 0.0, 1.0, 0.1, n)
        , mU0(u0)
        , mGradient(gradient)
    {
    }
    double field(const Vec3d& ws) const override { return mU0 + mGradient.dot(ws); }
    double featureLength() const override { return 0.5; }

    ExactRay exact(const WsRay& ray, const std::vector<double>& thresholds) const override
    {
        ExactRay r;
        if (!startExact(*this, ray, thresholds.size(), r)) return r;
        const double L = r.exit - r.entry;
        // Along the chord, s = t - entry: u(s) = uE + k s; a(s) = a0 + da u(s), so the
        // transmittance per unit w(s) = 1 - a(s) = w0 - m s
        const double uE = field(ray.eye() + ray.dir() * r.entry);
        const double k = mGradient.dot(ray.dir());
        const ControlPoint& p0 = mTf.points().front();
        const ControlPoint& p1 = mTf.points().back();
        const double a0 = p0.c.a, da = double(p1.c.a) - double(p0.c.a);
        const double w0 = 1.0 - a0 - da * uE, m = da * k;
        auto tauOf = [=](double s) { return depthIntegral(w0, m, s) / mUnit; };
        auto sigmaOf = [=](double s) { return -std::log(w0 - m * s) / mUnit; };
        r.opticalDepth = tauOf(L);
        r.rgba[3] = -std::expm1(-r.opticalDepth);
        // C = int_0^L c(u(s)) sigma(s) exp(-tau(s)) ds, every factor in closed form
        const std::array<double, 3> col = integrateGaussKronrod<3>(
            [&](double s) {
                const std::array<double, 4> c = classifyExact(mTf, uE + k * s);
                const double w = sigmaOf(s) * std::exp(-tauOf(s));
                return std::array<double, 3>{c[0] * w, c[1] * w, c[2] * w};
            },
            0.0, L, 1e-14);
        for (int i = 0; i < 3; ++i) r.rgba[i] = col[i];
        solveThresholds(thresholds, L, r.opticalDepth, tauOf, r);
        return r;
    }

    /// int_0^s -ln(w0 - m x) dx: (F(w0 - m s) - F(w0)) / m with F(w) = w ln w - w, or its
    /// Taylor series in m when |m s| is tiny (where the difference would cancel).
    static double depthIntegral(double w0, double m, double s)
    {
        const double e = m / w0;
        if (std::abs(e * s) < 1e-4) {
            const double es = e * s;
            return -s * std::log(w0) + s * es * (0.5 + es * (1.0 / 6.0 + es * (1.0 / 12.0 + es / 20.0)));
        }
        auto F = [](double w) { return w * std::log(w) - w; };
        return (F(w0 - m * s) - F(w0)) / m;
    }

protected:
    double mU0;
    Vec3d mGradient;
};

class RampScene final : public LinearScene
{
public:
    RampScene()
        : LinearScene(0.1, Vec3d(0.8 / 3.0),
                      twoPointTf({0.0f, 0.2f, 1.0f, 0.0f}, {1.0f, 0.6f, 0.0f, 0.5f}, "ramp"), 17)
    {
    }
    std::string name() const override { return "ramp"; }
    std::string description() const override
    {
        return "linear ramp u = 0.1 + 0.8 (x+y+z)/3 on [0,1]^3, linear TF (colour and opacity "
               "linear in u, a = 0.5 u per 0.1 world units); tau closed form, C by adaptive "
               "Gauss-Kronrod of its closed-form integrand";
    }
};

class LinearColorScene final : public LinearScene
{
public:
    LinearColorScene()
        : LinearScene(0.05, Vec3d(0.9 / 6.0, 1.8 / 6.0, 2.7 / 6.0),
                      twoPointTf({0.0f, 0.1f, 1.0f, 0.2f}, {1.0f, 0.9f, 0.0f, 0.2f},
                                 "linear-color"),
                      17)
    {
    }
    std::string name() const override { return "linear-color"; }
    std::string description() const override
    {
        return "linear colour, constant extinction: u = 0.05 + 0.9 (x+2y+3z)/6 on [0,1]^3, "
               "colour linear in u, a = 0.2 per 0.1 world units everywhere; closed form";
    }

    ExactRay exact(const WsRay& ray, const std::vector<double>& thresholds) const override
    {
        ExactRay r;
        if (!startExact(*this, ray, thresholds.size(), r)) return r;
        const double L = r.exit - r.entry;
        const double sigma = -std::log1p(-double(mTf.points().front().c.a)) / mUnit;
        const double uE = field(ray.eye() + ray.dir() * r.entry);
        const double k = mGradient.dot(ray.dir());
        const std::array<double, 4> cE = classifyExact(mTf, uE);
        const std::array<double, 4> c1 = classifyExact(mTf, 1.0), c0 = classifyExact(mTf, 0.0);
        // c(s) = cE + c' s; int_0^L (cE + c' s) sigma exp(-sigma s) ds
        //      = cE (1 - e^{-sigma L}) + c' ((1 - e^{-sigma L}) / sigma - L e^{-sigma L})
        const double oneMinusT = -std::expm1(-sigma * L), T = std::exp(-sigma * L);
        for (int i = 0; i < 3; ++i) {
            const double slope = (c1[i] - c0[i]) * k;
            r.rgba[i] = cE[i] * oneMinusT + slope * (oneMinusT / sigma - L * T);
        }
        r.rgba[3] = oneMinusT;
        r.opticalDepth = sigma * L;
        for (size_t j = 0; j < thresholds.size(); ++j) {
            const double d = depthOf(thresholds[j]) / sigma;
            if (d <= L) r.volDist[j] = d;
        }
        return r;
    }
};

class GaussianScene final : public AnalyticScene
{
public:
    GaussianScene()
        : AnalyticScene(Vec3d(0.0), Vec3d(1.0),
                        twoPointTf({0.2f, 0.4f, 1.0f, 0.0f}, {1.0f, 0.8f, 0.2f, 0.3f},
                                   "gaussian"),
                        0.0, 1.0, 0.1, 33)
    {
    }
    std::string name() const override { return "gaussian"; }
    std::string description() const override
    {
        return "Gaussian blob exp(-|x-c|^2/(2 s^2)), c = (0.5,0.5,0.5), s = 0.2, on [0,1]^3, "
               "linear TF (a = 0.3 v per 0.1 world units); reference by adaptive quadrature";
    }
    double field(const Vec3d& ws) const override
    {
        return std::exp(-(ws - Vec3d(0.5)).lengthSqr() / (2.0 * kSigma * kSigma));
    }
    double featureLength() const override { return 0.1; }
    static constexpr double kSigma = 0.2;
};

class SphereScene final : public AnalyticScene
{
public:
    SphereScene()
        : AnalyticScene(Vec3d(0.0), Vec3d(1.0),
                        twoPointTf({0, 0, 0, 0}, {1.0f, 0.7f, 0.3f, 0.3f}, "sphere"), 0.0, 1.0,
                        0.1, 33)
    {
    }
    std::string name() const override { return "sphere"; }
    std::string description() const override
    {
        return "constant ball: value 1 inside |x-c| <= 0.35, c = (0.5,0.5,0.5), 0 outside, on "
               "[0,1]^3 (hard boundary); a = 0.3 per 0.1 world units; chord-length closed form";
    }
    double field(const Vec3d& ws) const override
    {
        return (ws - kCentre).lengthSqr() <= kRadius * kRadius ? 1.0 : 0.0;
    }
    double featureLength() const override { return 0.25; }

    /// The sphere's chord [ts0, ts1] on @a ray (unit direction); false if it misses.
    static bool chord(const WsRay& ray, double& ts0, double& ts1)
    {
        const Vec3d oc = kCentre - ray.eye();
        const double tc = oc.dot(ray.dir());
        const double b2 = std::max(oc.lengthSqr() - tc * tc, 0.0);
        if (!(b2 < kRadius * kRadius)) return false;
        const double half = std::sqrt(kRadius * kRadius - b2);
        ts0 = tc - half;
        ts1 = tc + half;
        return true;
    }

    std::vector<double> breakpoints(const WsRay& ray, double t0, double t1) const override
    {
        std::vector<double> b;
        double s0, s1;
        if (chord(ray, s0, s1)) {
            for (double s : {s0, s1}) {
                if (s > t0 && s < t1) b.push_back(s);
            }
        }
        return b;
    }

    ExactRay exact(const WsRay& ray, const std::vector<double>& thresholds) const override
    {
        ExactRay r;
        if (!startExact(*this, ray, thresholds.size(), r)) return r;
        double s0 = 0.0, s1 = 0.0;
        if (chord(ray, s0, s1)) {
            s0 = std::max(s0, r.entry);
            s1 = std::min(s1, r.exit);
        }
        const double len = std::max(s1 - s0, 0.0);
        const std::array<double, 4> c = classifyExact(mTf, 1.0);
        const double logT1 = std::log1p(-c[3]) / mUnit;
        r.opticalDepth = -logT1 * len;
        const double alpha = -std::expm1(logT1 * len);
        for (int i = 0; i < 3; ++i) r.rgba[i] = c[i] * alpha;
        r.rgba[3] = alpha;
        for (size_t k = 0; k < thresholds.size(); ++k) {
            if (thresholds[k] == 0.0) {
                r.volDist[k] = 0.0;
                continue;
            }
            const double d = std::log1p(-thresholds[k]) / logT1;
            if (len > 0.0 && d <= len) r.volDist[k] = (s0 - r.entry) + d;
        }
        return r;
    }

    static const Vec3d kCentre;
    static constexpr double kRadius = 0.35;
};

const Vec3d SphereScene::kCentre(0.5, 0.5, 0.5);

/// Marschner & Lobb (1994): rho = (1 - sin(pi z / 2) + alpha (1 + rho_r(sqrt(x^2 + y^2))))
/// / (2 (1 + alpha)), rho_r(r) = cos(2 pi f_M cos(pi r / 2)), f_M = 6, alpha = 0.25.
class MarschnerLobbScene final : public AnalyticScene
{
public:
    MarschnerLobbScene()
        : AnalyticScene(Vec3d(-1.0), Vec3d(1.0),
                        twoPointTf({0, 0, 0, 0}, {1.0f, 1.0f, 1.0f, 0.25f}, "marschner-lobb"),
                        0.0, 1.0, 0.2, 41)
    {
    }
    std::string name() const override { return "marschner-lobb"; }
    std::string description() const override
    {
        return "Marschner-Lobb (f_M = 6, alpha = 0.25) on [-1,1]^3, linear TF (a = 0.25 rho per "
               "0.2 world units); reference by adaptive quadrature of the analytic formula";
    }
    double field(const Vec3d& p) const override
    {
        const double fM = 6.0, alpha = 0.25;
        const double r = std::sqrt(p[0] * p[0] + p[1] * p[1]);
        const double rhoR = std::cos(2.0 * M_PI * fM * std::cos(M_PI * r / 2.0));
        return (1.0 - std::sin(M_PI * p[2] / 2.0) + alpha * (1.0 + rhoR)) / (2.0 * (1.0 + alpha));
    }
    double featureLength() const override { return 0.05; }
};

} // namespace

// ------------------------------------------------------------------------------------------

std::array<double, 4> classifyExact(const TransferFunction& tf, double u)
{
    const std::vector<ControlPoint>& p = tf.points();
    auto rgba = [](const Rgba& c) { return std::array<double, 4>{c.r, c.g, c.b, c.a}; };
    if (!(u > double(p.front().u))) return rgba(p.front().c); // also NaN
    if (u >= double(p.back().u)) return rgba(p.back().c);
    size_t i = 1;
    while (double(p[i].u) < u) ++i;
    const std::array<double, 4> c0 = rgba(p[i - 1].c), c1 = rgba(p[i].c);
    const double w = (u - double(p[i - 1].u)) / (double(p[i].u) - double(p[i - 1].u));
    std::array<double, 4> c;
    for (int k = 0; k < 4; ++k) c[k] = c0[k] + w * (c1[k] - c0[k]);
    return c;
}

bool clipWorldRay(const WsRay& ray, const Vec3d& lo, const Vec3d& hi, double& t0, double& t1)
{
    t0 = 0.0;
    t1 = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        const double o = ray.eye()[a], d = ray.dir()[a];
        if (d == 0.0) {
            if (o < lo[a] || o > hi[a]) return false;
            continue;
        }
        double ta = (lo[a] - o) / d, tb = (hi[a] - o) / d;
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    return t0 <= t1;
}

AnalyticScene::AnalyticScene(Vec3d wsMin, Vec3d wsMax, TransferFunction tf, double rangeLo,
                             double rangeHi, double unit, int defaultResolution)
    : mWsMin(wsMin)
    , mWsMax(wsMax)
    , mTf(std::move(tf))
    , mRangeLo(rangeLo)
    , mRangeHi(rangeHi)
    , mUnit(unit)
    , mDefaultResolution(defaultResolution)
{
}

ExactRay AnalyticScene::exact(const WsRay& ray, const std::vector<double>& thresholds) const
{
    return referenceIntegral(*this, ray, thresholds);
}

std::vector<double> AnalyticScene::breakpoints(const WsRay&, double, double) const { return {}; }

void AnalyticScene::classifyAt(const Vec3d& ws, std::array<double, 3>& color, double& sigma) const
{
    const double u = (field(ws) - mRangeLo) / (mRangeHi - mRangeLo);
    const std::array<double, 4> c = classifyExact(mTf, u);
    color = {c[0], c[1], c[2]};
    sigma = c[3] >= 1.0 ? std::numeric_limits<double>::infinity()
                        : -std::log1p(-std::max(c[3], 0.0)) / mUnit;
}

Vec3d AnalyticScene::voxelSize(int n) const { return (mWsMax - mWsMin) / double(n - 1); }

Volume AnalyticScene::makeVolume(int n, int halo) const
{
    if (n < 2 || halo < 0) {
        throw UsageError("scene '" + name() + "': the resolution must be at least 2 voxels per "
                         "axis and the halo non-negative (got " + std::to_string(n) + ", " +
                         std::to_string(halo) + ")");
    }
    const Vec3d h = voxelSize(n);
    const int m = n + 2 * halo;
    const Vec3d origin = mWsMin - h * double(halo);
    std::vector<float> values(size_t(m) * size_t(m) * size_t(m));
    float lo = std::numeric_limits<float>::infinity(), hi = -lo;
    for (int k = 0; k < m; ++k) {
        for (int j = 0; j < m; ++j) {
            for (int i = 0; i < m; ++i) {
                const Vec3d ws = origin + Vec3d(i * h[0], j * h[1], k * h[2]);
                const float v = float(field(ws));
                values[(size_t(k) * size_t(m) + size_t(j)) * size_t(m) + size_t(i)] = v;
                const bool inDomain = i >= halo && i < halo + n && j >= halo && j < halo + n &&
                                      k >= halo && k < halo + n;
                if (inDomain) {
                    lo = std::min(lo, v);
                    hi = std::max(hi, v);
                }
            }
        }
    }
    Volume vol = volumeFromDense(values.data(), {m, m, m}, {h[0], h[1], h[2]},
                                 {origin[0], origin[1], origin[2]}, NanPolicy::Error,
                                 "scene:" + name(), "analytic", "f64");
    // Every voxel active (volumeFromDense leaves the zero voxels inactive background)
    openvdb::MaskTree mask(false);
    mask.sparseFill(openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(m - 1)), true, true);
    vol.grid->tree().topologyUnion(mask);
    vol.grid->tree().voxelizeActiveTiles();
    vol.isBBox = openvdb::CoordBBox(openvdb::Coord(halo), openvdb::Coord(halo + n - 1));
    vol.gridName = name();
    vol.minValue = lo;
    vol.maxValue = hi;
    return vol;
}

RenderSettings AnalyticScene::renderSettings(const std::vector<double>& thresholds,
                                             int threads) const
{
    RenderSettings s;
    s.integrator.thresholds = thresholds;
    s.integrator.stopOpacity = 1.0;
    s.integrator.direction = Direction::FrontToBack;
    s.integrator.opacityUnit = mUnit;
    s.rangeLo = float(mRangeLo);
    s.rangeHi = float(mRangeHi);
    s.threads = threads;
    return s;
}

ExactRay referenceIntegral(const AnalyticScene& scene, const WsRay& ray,
                           const std::vector<double>& thresholds, double tol)
{
    ExactRay r;
    if (!startExact(scene, ray, thresholds.size(), r)) return r;
    const double L = r.exit - r.entry;
    for (size_t k = 0; k < thresholds.size(); ++k) {
        if (thresholds[k] == 0.0) r.volDist[k] = 0.0;
    }
    if (!(L > 0.0)) return r;

    // Initial panels: split at the breakpoints, then into pieces of at most featureLength
    std::vector<double> cuts{r.entry};
    for (double b : scene.breakpoints(ray, r.entry, r.exit)) cuts.push_back(b);
    cuts.push_back(r.exit);
    std::sort(cuts.begin(), cuts.end());
    const RayQuadrature q(scene, ray);
    std::vector<RayQuadrature::Panel> panels;
    const double maxLen = scene.featureLength();
    for (size_t i = 0; i + 1 < cuts.size(); ++i) {
        const double a = cuts[i], b = cuts[i + 1];
        if (!(b > a)) continue;
        const int pieces = std::max(1, int(std::ceil((b - a) / maxLen)));
        for (int p = 0; p < pieces; ++p) {
            const double pa = a + (b - a) * p / pieces;
            const double pb = p + 1 == pieces ? b : a + (b - a) * (p + 1) / pieces;
            q.refine(q.panel(pa, pb), tol * (pb - pa) / L, 0, panels);
        }
    }

    // Accumulate front to back; locate the thresholds in their panels
    double tau = 0.0;
    for (const RayQuadrature::Panel& p : panels) {
        const double T = transmittance(tau);
        for (int i = 0; i < 3; ++i) r.rgba[i] += T * p.c[i];
        for (size_t k = 0; k < thresholds.size(); ++k) {
            const double target = depthOf(thresholds[k]);
            if (!std::isnan(r.volDist[k]) || !(tau + p.dTau >= target) || target == 0.0) continue;
            r.volDist[k] = q.solveDepth(p, target - tau) - r.entry;
        }
        tau += p.dTau;
    }
    r.opticalDepth = tau;
    r.rgba[3] = -std::expm1(-tau);
    return r;
}

std::vector<std::string> analyticSceneNames()
{
    return {"box", "ramp", "linear-color", "gaussian", "sphere", "marschner-lobb"};
}

std::unique_ptr<AnalyticScene> makeAnalyticScene(const std::string& name)
{
    if (name == "box") return std::make_unique<BoxScene>();
    if (name == "ramp") return std::make_unique<RampScene>();
    if (name == "linear-color") return std::make_unique<LinearColorScene>();
    if (name == "gaussian") return std::make_unique<GaussianScene>();
    if (name == "sphere") return std::make_unique<SphereScene>();
    if (name == "marschner-lobb") return std::make_unique<MarschnerLobbScene>();
    std::ostringstream s;
    s << "unknown analytic scene '" << name << "'; valid scenes:";
    for (const std::string& n : analyticSceneNames()) s << " " << n;
    throw UsageError(s.str());
}

} // namespace vdbc
