/// @file ExactIntegrator.h
/// @brief The exact reference integrator (`ref`): the model every other variant approximates,
/// integrated to a requested tolerance.
///
/// The model (docs/ACCURACY.md, "The continuous model"): along a ray, the trilinear
/// reconstruction v(t) of the voxels, classified by the piecewise-linear transfer function
/// (c, a) = TF(u), u = (v - lo) / (hi - lo) clamped to the first and last points' colours;
/// extinction sigma = -ln(1 - a) / unit (world units: the --opacity-unit correction), emission
/// c sigma, front-to-back: tau(t) = int_entry^t sigma, A = 1 - exp(-tau), C = int c sigma
/// exp(-tau) dt. This is the limit of the segment rule of every point-sampling variant
/// (Compositing.h) for vanishing segments, early stop included: the ray stops exactly where
/// A reaches IntegratorSettings::stopOpacity (the limit of stopping at the end of the segment
/// that reaches it).
///
/// Integration, per ray:
///   - cells: the ray is cut at every face of the trilinear cells (detail::marchPlanes, the
///     `cellface` DDA); inside one cell v is a cubic polynomial in t (ExactCell);
///   - pieces: each cell is cut where the cubic crosses the data value of a TF control point
///     (roots bracketed between the cubic's extrema, then safeguarded Newton): on a piece the
///     TF is one linear segment, so c and a are cubic in t and sigma = -ln(1 - a) is smooth
///     (analytic inside the piece; where a reaches 1 at a piece's end the integrand has an
///     integrable log singularity, handled by subdivision down to a minimum width);
///   - panels: each piece is integrated by adaptive Gauss-Kronrod (G7/K15), bisecting a panel
///     until its error estimate is at most tol * (panel length / chord length). Inside a panel
///     the optical depth at every Kronrod node comes from the spectral integration matrix of
///     the 15 nodes (exact for polynomials of degree 14), so emission and absorption use one
///     set of 15 integrand evaluations;
///   - thresholds and the stop: where tau + tau_panel reaches -ln(1 - tau_i) (or
///     -ln(1 - stopOpacity)), the point is solved inside the panel by safeguarded Newton on
///     the panel's K15 optical depth (derivative sigma); the stop's panel is re-integrated up
///     to the stop point.
///   - transparent cells: a cell whose value range (the cubic's extrema) maps to a transparent
///     stretch of the TF adds exactly nothing and is not integrated.
///
/// Error estimate (ExactRayStats::errorBound): the sum over panels of
/// T_start * max(|tau_K15 - tau_G7|, |C_K15 - C_G7| per channel), the classic (pessimistic)
/// Gauss-Kronrod estimate; it bounds the error in A and in each premultiplied channel for
/// integrands smooth on the panel (tested on closed forms). The default tolerance is 1e-10.
///
/// Per-ray metrics (RayRecord) mean what they mean for every variant: hit, entry, exit; colour
/// and A; nSamples = the number of smooth pieces + 1 (the piece boundaries: entry, cell faces,
/// control-point crossings, the stop point; a transparent cell is one piece), the analogue of
/// "n samples give n - 1 segments"; minValue/maxValue = the exact range of v over the part of
/// the ray integrated (cubic extrema); tau[i] = the exact point where A reaches tau_i (eyeDist,
/// volDist from the entry, or from the exit back to front) and samples = the pieces up to and
/// including the crossing one + 1. The sample record holds the cell boundaries (the entry,
/// every cell face, the exit or the stop point) with the value and colour there.
#pragma once

#include "vdbc/integrate/Compositing.h"
#include "vdbc/integrate/GaussKronrod.h"
#include "vdbc/integrate/Reconstruction.h"
#include "vdbc/integrate/Sampling.h"
#include "vdbc/scene/TransferFunction.h"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace vdbc {

/// The transfer function in double precision, segment by segment, with the data values of its
/// control points (the breakpoints of the integrand).
class ExactTransfer
{
public:
    ExactTransfer() = default;
    /// @param lo, invRange the normalisation u = (v - lo) * invRange (Classifier's)
    ExactTransfer(const TransferFunction& tf, double lo, double invRange) : mLo(lo), mInvRange(invRange)
    {
        const std::vector<ControlPoint>& p = tf.points();
        const size_t n = p.size();
        for (const ControlPoint& q : p) {
            mU.push_back(q.u);
            mBreaks.push_back(lo + double(q.u) / invRange);
        }
        auto ch = [](const Rgba& c, int k) { return double((&c.r)[k]); };
        // Segment 0: u <= u_0 (the first colour); k = 1 .. n-1: (u_(k-1), u_k); n: u >= u_(n-1)
        mSeg.resize(n + 1);
        for (int k = 0; k < 4; ++k) {
            mSeg[0].a0[k] = ch(p.front().c, k);
            mSeg[n].a0[k] = ch(p.back().c, k);
        }
        for (size_t s = 1; s < n; ++s) {
            const double u0 = p[s - 1].u, u1 = p[s].u;
            for (int k = 0; k < 4; ++k) {
                const double c0 = ch(p[s - 1].c, k), c1 = ch(p[s].c, k);
                const double slope = (c1 - c0) / (u1 - u0);
                mSeg[s].a1[k] = slope;
                mSeg[s].a0[k] = c0 - slope * u0;
            }
        }
        for (Segment& s : mSeg) s.opaque = s.a1[3] == 0.0 && s.a0[3] >= 1.0;
    }

    double normalise(double v) const { return (v - mLo) * mInvRange; }
    double denormalise(double u) const { return mLo + u / mInvRange; }
    /// Data values of the control points, increasing (with invRange > 0).
    const std::vector<double>& breaks() const { return mBreaks; }
    /// The segment of normalised value @a u (0: at or below the first point, n: at or above the
    /// last, k: between points k - 1 and k), as TransferFunction::operator() chooses.
    int segment(double u) const
    {
        if (!(u > mU.front())) return 0;
        if (u >= mU.back()) return int(mU.size());
        return int(std::lower_bound(mU.begin(), mU.end(), u) - mU.begin());
    }
    /// RGBA at @a u, which lies in segment @a seg (its linear function, extended).
    void eval(int seg, double u, double out[4]) const
    {
        const Segment& s = mSeg[size_t(seg)];
        for (int k = 0; k < 4; ++k) out[k] = s.a0[k] + s.a1[k] * u;
    }
    double opacity(double u) const
    {
        double c[4];
        eval(segment(u), u, c);
        return c[3];
    }
    /// Whether the opacity is 0 for every u in [uLo, uHi] (piecewise linear: its largest value
    /// over the interval is at an end or at a control point inside).
    bool transparentOver(double uLo, double uHi) const
    {
        if (opacity(uLo) > 0.0 || opacity(uHi) > 0.0) return false;
        for (size_t i = 0; i < mU.size(); ++i) {
            if (mU[i] > uLo && mU[i] < uHi && opacity(mU[i]) > 0.0) return false;
        }
        return true;
    }
    /// How much the classified value can change over [uLo, uHi]: max(range of a, max a * the
    /// largest range of r, g, b), the ranges exact (values at the ends and at the control
    /// points inside: the TF is piecewise linear).
    double variation(double uLo, double uHi) const
    {
        double lo[4], hi[4];
        auto add = [&](double u, bool init) {
            double c[4];
            eval(segment(u), u, c);
            for (int k = 0; k < 4; ++k) {
                lo[k] = init ? c[k] : std::min(lo[k], c[k]);
                hi[k] = init ? c[k] : std::max(hi[k], c[k]);
            }
        };
        add(uLo, true);
        add(uHi, false);
        for (double u : mU) {
            if (u > uLo && u < uHi) add(u, false);
        }
        double rgb = 0.0;
        for (int k = 0; k < 3; ++k) rgb = std::max(rgb, hi[k] - lo[k]);
        return std::max(hi[3] - lo[3], hi[3] * rgb);
    }
    /// Segment @a seg has opacity 1 throughout (extinction infinite).
    bool opaque(int seg) const { return mSeg[size_t(seg)].opaque; }

private:
    struct Segment
    {
        double a0[4] = {0, 0, 0, 0}, a1[4] = {0, 0, 0, 0}; ///< c_k(u) = a0[k] + a1[k] u
        bool opaque = false;
    };
    double mLo = 0.0, mInvRange = 1.0;
    std::vector<double> mU, mBreaks;
    std::vector<Segment> mSeg;
};

/// One cell's stretch of a ray, in traversal order: times t = tStart + sign * s for s in
/// [0, length], value v(s) = c[0] + c[1] s + c[2] s^2 + c[3] s^3 (trilinear along a line).
struct ExactCell
{
    double tStart = 0.0;
    double sign = 1.0;
    double length = 0.0;
    double c[4] = {0, 0, 0, 0};

    double value(double s) const { return ((c[3] * s + c[2]) * s + c[1]) * s + c[0]; }
    double slope(double s) const { return (3.0 * c[3] * s + 2.0 * c[2]) * s + c[1]; }
    double t(double s) const { return tStart + sign * s; }
    /// The same stretch traversed the other way (s' = length - s).
    ExactCell reversed() const
    {
        ExactCell r;
        const double L = length;
        r.tStart = tStart + sign * L;
        r.sign = -sign;
        r.length = L;
        r.c[0] = value(L);
        r.c[1] = -slope(L);
        r.c[2] = c[2] + 3.0 * c[3] * L;
        r.c[3] = -c[3];
        return r;
    }
    /// Critical points of v inside (a, b), increasing (at most two).
    int criticalPoints(double a, double b, double out[2]) const
    {
        // v' = 3 c3 s^2 + 2 c2 s + c1; roots by the cancellation-free formula
        const double A = 3.0 * c[3], B = 2.0 * c[2], C = c[1];
        double r[2];
        int n = 0;
        if (A == 0.0) {
            if (B != 0.0) r[n++] = -C / B;
        } else {
            const double disc = B * B - 4.0 * A * C;
            if (disc >= 0.0) {
                const double q = -0.5 * (B + std::copysign(std::sqrt(disc), B));
                if (q != 0.0) r[n++] = C / q;
                r[n++] = q / A;
            }
        }
        int m = 0;
        for (int i = 0; i < n; ++i) {
            if (r[i] > a && r[i] < b) out[m++] = r[i];
        }
        if (m == 2 && out[0] > out[1]) std::swap(out[0], out[1]);
        return m;
    }
    /// The range of v over [a, b].
    void range(double a, double b, double& lo, double& hi) const
    {
        lo = std::min(value(a), value(b));
        hi = std::max(value(a), value(b));
        double cp[2];
        const int n = criticalPoints(a, b, cp);
        for (int i = 0; i < n; ++i) {
            lo = std::min(lo, value(cp[i]));
            hi = std::max(hi, value(cp[i]));
        }
    }
    /// Append to @a out (unsorted) every s in (0, length) where v crosses @a level (a sign
    /// change between the cubic's extrema), each to full double precision.
    void crossings(double level, std::vector<double>& out) const
    {
        double ends[4];
        int n = 0;
        ends[n++] = 0.0;
        double cp[2];
        const int m = criticalPoints(0.0, length, cp);
        for (int i = 0; i < m; ++i) ends[n++] = cp[i];
        ends[n++] = length;
        for (int i = 0; i + 1 < n; ++i) {
            double a = ends[i], b = ends[i + 1];
            double fa = value(a) - level, fb = value(b) - level;
            if (!((fa < 0.0 && fb > 0.0) || (fa > 0.0 && fb < 0.0))) continue;
            // Monotone on [a, b]: safeguarded Newton, bisection when a step leaves the bracket
            double s = a + (b - a) * fa / (fa - fb);
            for (int it = 0; it < 100; ++it) {
                const double f = value(s) - level;
                if (f == 0.0) break;
                if ((f < 0.0) == (fa < 0.0)) {
                    a = s;
                    fa = f;
                } else {
                    b = s;
                }
                const double d = slope(s);
                double next = d != 0.0 ? s - f / d : 0.5 * (a + b);
                if (!(next > a && next < b)) next = 0.5 * (a + b);
                if (next == s || b - a <= 4.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(b))) {
                    s = next;
                    break;
                }
                s = next;
            }
            if (s > 0.0 && s < length) out.push_back(s);
        }
    }
};

/// What the exact integration of one ray cost and how exact it is.
struct ExactRayStats
{
    double errorBound = 0.0;  ///< sum of the panels' Gauss-Kronrod estimates (see @file)
    uint64_t panels = 0;      ///< K15 panels accepted
    uint64_t evaluations = 0; ///< integrand evaluations (15 per panel tried, and the solves')
    uint64_t pieces = 0;      ///< smooth pieces (RayRecord::nSamples - 1)
    uint64_t skippedCells = 0;///< transparent cells, not integrated
};

/// The result of one ray in double precision (RayRecord holds it in float).
struct ExactRayResult
{
    double rgba[4] = {0, 0, 0, 0}; ///< premultiplied R, G, B and A
    double tau = 0.0;              ///< optical depth accumulated (inf: opaque)
};

namespace detail {

/// The 15 Kronrod nodes on [-1, 1] (increasing), their K15 and G7 weights (0 off the Gauss
/// nodes, the odd indices) and the spectral integration matrix W: int_-1^x_j p = sum_k W[j][k]
/// p(x_k) for every polynomial p of degree <= 14.
struct KronrodRule
{
    static constexpr int N = 15;
    double x[N], wK[N], wG[N], W[N][N];

    static const KronrodRule& get()
    {
        static const KronrodRule r;
        return r;
    }

private:
    KronrodRule()
    {
        const double* xgk = Qk15::xgk;
        const double* wgk = Qk15::wgk;
        const double* wg = Qk15::wg;
        for (int j = 0; j < N; ++j) {
            const int i = j < 7 ? j : N - 1 - j; // index into the positive half
            x[j] = j < 7 ? -xgk[i] : xgk[i];
            wK[j] = wgk[i];
            wG[j] = (i % 2 == 1 || i == 7) ? wg[i / 2] : 0.0;
        }
        // W[j][k] = int_-1^x_j L_k, by K15 on [-1, x_j] (exact: L_k has degree 14 <= 22)
        auto lagrange = [&](int k, double y) {
            double p = 1.0;
            for (int i = 0; i < N; ++i) {
                if (i != k) p *= (y - x[i]) / (x[k] - x[i]);
            }
            return p;
        };
        for (int j = 0; j < N; ++j) {
            const double half = 0.5 * (x[j] + 1.0);
            for (int k = 0; k < N; ++k) {
                double sum = 0.0;
                for (int m = 0; m < N; ++m) sum += wK[m] * lagrange(k, -1.0 + half * (x[m] + 1.0));
                W[j][k] = half * sum;
            }
        }
    }
};

} // namespace detail

/// Integrates the model exactly, piece by piece, in traversal order (front to back for the
/// image; back to front for the thresholds of Direction::BackToFront). Drives RayRecord's
/// thresholds itself; see the @file comment for every definition.
class ExactAccumulator
{
public:
    /// @param origin ray time volume distances are measured from
    /// @param chord the ray's length in the domain (world): the tolerance is spread over it
    /// @param minWidth no panel narrower than this fraction of the chord is bisected
    ExactAccumulator(const ExactTransfer& tf, const IntegratorSettings& s, double tol,
                     RayRecord& rec, double origin, double chord, bool thresholds,
                     double stopOpacity, ExactRayStats& stats, double minWidth = 1e-12)
        : mTf(tf)
        , mInvUnit(1.0 / s.opacityUnit)
        , mTolRate(tol / std::max(chord, std::numeric_limits<double>::min()))
        , mMinWidth(minWidth * std::max(chord, 1e-300))
        , mRec(rec)
        , mOrigin(origin)
        , mStats(stats)
    {
        mStopTau = stopOpacity >= 1.0 ? std::numeric_limits<double>::infinity()
                                      : -std::log1p(-stopOpacity);
        mNumTau = thresholds ? int(s.thresholds.size()) : 0;
        for (int i = 0; i < mNumTau; ++i) {
            mTauTarget[i] = s.thresholds[i] >= 1.0 ? std::numeric_limits<double>::infinity()
                                                   : -std::log1p(-s.thresholds[i]);
        }
    }

    /// The entry point: thresholds of 0 are reached here.
    void start(double t)
    {
        for (int i = 0; i < mNumTau; ++i) {
            if (mTauTarget[i] <= 0.0) settle(i, t);
        }
    }

    /// Integrate @a cell over [s0, s1]; false once the ray stops (then *sStop is where).
    /// Cut at control-point crossings; transparent stretches are skipped.
    bool addCell(const ExactCell& cell, double s0, double s1, double* sStop)
    {
        double vLo, vHi;
        cell.range(s0, s1, vLo, vHi);
        const double uA = mTf.normalise(vLo), uB = mTf.normalise(vHi);
        if (!(s1 > s0)) return true; // a zero-length chord: no piece
        if (mTf.transparentOver(std::min(uA, uB), std::max(uA, uB))) {
            ++mStats.skippedCells;
            ++mPieces;
            return true;
        }
        mCuts.clear();
        mCuts.push_back(s0);
        for (double b : mTf.breaks()) {
            if (b > vLo && b < vHi) {
                const size_t before = mCuts.size();
                cell.crossings(b, mCuts);
                // (only the crossings inside [s0, s1])
                mCuts.erase(std::remove_if(mCuts.begin() + long(before), mCuts.end(),
                                           [&](double s) { return !(s > s0 && s < s1); }),
                            mCuts.end());
            }
        }
        std::sort(mCuts.begin() + 1, mCuts.end());
        mCuts.push_back(s1);
        for (size_t i = 0; i + 1 < mCuts.size(); ++i) {
            const double a = mCuts[i], b = mCuts[i + 1];
            if (!(b > a)) continue;
            ++mPieces;
            if (!addPiece(cell, a, b, sStop)) return false;
        }
        return true;
    }

    uint32_t pieces() const { return uint32_t(std::min<uint64_t>(mPieces, UINT32_MAX)); }
    const ExactRayResult& result() const { return mResult; }
    bool stopped() const { return mStopped; }

private:
    /// Integrand at s of a piece in TF segment @a seg: sigma and c sigma (rgb).
    struct Node
    {
        double sigma, e[3];
    };
    Node eval(const ExactCell& cell, int seg, double s) const
    {
        double c[4];
        mTf.eval(seg, mTf.normalise(cell.value(s)), c);
        const double a = std::min(std::max(c[3], 0.0), 1.0);
        Node n;
        n.sigma = a >= 1.0 ? std::numeric_limits<double>::infinity() : -std::log1p(-a) * mInvUnit;
        for (int k = 0; k < 3; ++k) n.e[k] = c[k] * n.sigma;
        return n;
    }

    /// K15 and G7 of one panel [a, b]: optical depth and emission (relative to the panel's
    /// start transmittance).
    struct Panel
    {
        double tauK, tauG, eK[3], eG[3];
    };
    Panel panel(const ExactCell& cell, int seg, double a, double b) const
    {
        const detail::KronrodRule& q = detail::KronrodRule::get();
        constexpr int N = detail::KronrodRule::N;
        const double half = 0.5 * (b - a), mid = 0.5 * (a + b);
        Node nodes[N];
        for (int j = 0; j < N; ++j) nodes[j] = eval(cell, seg, mid + half * q.x[j]);
        mStats.evaluations += N;
        Panel p{0.0, 0.0, {0, 0, 0}, {0, 0, 0}};
        for (int j = 0; j < N; ++j) {
            p.tauK += q.wK[j] * nodes[j].sigma;
            p.tauG += q.wG[j] * nodes[j].sigma;
        }
        p.tauK *= half;
        p.tauG *= half;
        if (!(p.tauK > 0.0)) return p; // transparent: no emission
        for (int j = 0; j < N; ++j) {
            double tj = 0.0;
            for (int k = 0; k < N; ++k) tj += q.W[j][k] * nodes[k].sigma;
            const double att = std::exp(-half * tj);
            for (int k = 0; k < 3; ++k) {
                const double e = nodes[j].e[k] * att;
                p.eK[k] += q.wK[j] * e;
                p.eG[k] += q.wG[j] * e;
            }
        }
        for (int k = 0; k < 3; ++k) {
            p.eK[k] *= half;
            p.eG[k] *= half;
        }
        return p;
    }

    /// Optical depth over [a, s] by one K15 rule (the solves for thresholds and the stop).
    double depth(const ExactCell& cell, int seg, double a, double s) const
    {
        const detail::KronrodRule& q = detail::KronrodRule::get();
        const double half = 0.5 * (s - a), mid = 0.5 * (a + s);
        double sum = 0.0;
        for (int j = 0; j < detail::KronrodRule::N; ++j) sum += q.wK[j] * eval(cell, seg, mid + half * q.x[j]).sigma;
        mStats.evaluations += detail::KronrodRule::N;
        return half * sum;
    }

    /// The s in [a, b] where mTau + depth(a, s) = target (target in (mTau, mTau + tauK]).
    double solve(const ExactCell& cell, int seg, double a, double b, double tauK, double target) const
    {
        double lo = a, hi = b;
        double s = a + (b - a) * std::min(std::max((target - mTau) / tauK, 0.0), 1.0);
        for (int it = 0; it < 60; ++it) {
            const double f = mTau + depth(cell, seg, a, s) - target;
            if (f == 0.0) return s;
            if (f < 0.0) lo = s;
            else hi = s;
            const double d = eval(cell, seg, s).sigma;
            double next = d > 0.0 && std::isfinite(d) ? s - f / d : 0.5 * (lo + hi);
            if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
            if (std::abs(next - s) <= 1e-15 * std::max(1.0, std::abs(cell.tStart) + b)) return next;
            s = next;
        }
        return s;
    }

    void settle(int i, double t)
    {
        ThresholdRecord& r = mRec.tau[i];
        r.reached = true;
        r.samples = pieces() + 1;
        r.eyeDist = t;
        r.volDist = std::abs(t - mOrigin);
    }

    /// Add a panel's contribution (accepted, or cut at the stop).
    void accept(const Panel& p, double err)
    {
        const double T = std::exp(-mTau);
        for (int k = 0; k < 3; ++k) mResult.rgba[k] += T * p.eK[k];
        mTau += p.tauK;
        mStats.errorBound += T * err;
        ++mStats.panels;
    }

    static double estimate(const Panel& p)
    {
        double e = std::abs(p.tauK - p.tauG);
        for (int k = 0; k < 3; ++k) e = std::max(e, std::abs(p.eK[k] - p.eG[k]));
        return e;
    }

    /// Thresholds reached inside the accepted panel [a, b], then the stop; false: stopped.
    bool crossings(const ExactCell& cell, int seg, double a, double b, const Panel& p, double* sStop)
    {
        const double tauEnd = mTau + p.tauK;
        for (int i = 0; i < mNumTau; ++i) {
            if (mRec.tau[i].reached || !(mTauTarget[i] <= tauEnd) || mTauTarget[i] > mStopTau) continue;
            settle(i, cell.t(solve(cell, seg, a, b, p.tauK, mTauTarget[i])));
        }
        if (!(mStopTau <= tauEnd)) return true;
        const double s = solve(cell, seg, a, b, p.tauK, mStopTau);
        const Panel cut = panel(cell, seg, a, s);
        accept(cut, estimate(cut));
        mTau = std::max(mTau, mStopTau); // the stop point itself
        mStopped = true;
        if (sStop) *sStop = s;
        return false;
    }

    /// Adaptive G7/K15 over the piece [s0, s1] of @a cell (one TF segment).
    bool addPiece(const ExactCell& cell, double s0, double s1, double* sStop)
    {
        const int seg = mTf.segment(mTf.normalise(cell.value(0.5 * (s0 + s1))));
        if (mTf.opaque(seg)) {
            // Infinite extinction: everything left is absorbed at the piece's start, with the
            // colour there
            double c[4];
            mTf.eval(seg, mTf.normalise(cell.value(s0)), c);
            const double T = std::exp(-mTau);
            for (int k = 0; k < 3; ++k) mResult.rgba[k] += T * c[k];
            mTau = std::numeric_limits<double>::infinity();
            for (int i = 0; i < mNumTau; ++i) {
                if (!mRec.tau[i].reached) settle(i, cell.t(s0));
            }
            mStopped = true;
            if (sStop) *sStop = s0;
            return false;
        }
        // Depth-first over the panels, left first (traversal order)
        mStack.clear();
        mStack.emplace_back(s0, s1);
        while (!mStack.empty()) {
            const auto [a, b] = mStack.back();
            mStack.pop_back();
            const Panel p = panel(cell, seg, a, b);
            const double err = estimate(p);
            const double T = std::exp(-mTau);
            if (T * err > mTolRate * (b - a) && b - a > mMinWidth) {
                const double m = 0.5 * (a + b);
                mStack.emplace_back(m, b);
                mStack.emplace_back(a, m);
                continue;
            }
            if (!crossings(cell, seg, a, b, p, sStop)) return false;
            accept(p, err);
        }
        return true;
    }

public:
    /// The final colour and opacity (call once, at the end).
    void finish()
    {
        mResult.tau = mTau;
        mResult.rgba[3] = -std::expm1(-mTau);
        mRec.color = Rgba{float(mResult.rgba[0]), float(mResult.rgba[1]), float(mResult.rgba[2]),
                          float(mResult.rgba[3])};
    }

private:
    const ExactTransfer& mTf;
    double mInvUnit;
    double mTolRate;
    double mMinWidth;
    RayRecord& mRec;
    double mOrigin;
    ExactRayStats& mStats;
    double mStopTau = std::numeric_limits<double>::infinity();
    int mNumTau = 0;
    double mTauTarget[kMaxThresholds] = {};
    double mTau = 0.0;
    uint64_t mPieces = 0;
    bool mStopped = false;
    ExactRayResult mResult;
    std::vector<double> mCuts;
    std::vector<std::pair<double, double>> mStack;
};

namespace detail {

/// The cell of [ta, tb] on @a ray (its midpoint's, clamped into the domain's cells) and the
/// cubic of its trilinear values along the ray from ta.
template<class AccT>
ExactCell exactCell(const IsRay& ray, double ta, double tb, const AccT& acc,
                    const openvdb::CoordBBox& domain)
{
    const Vec3d pm = ray.pos(0.5 * (ta + tb));
    Coord base;
    for (int a = 0; a < 3; ++a) {
        int i = int(std::floor(pm[a]));
        const int lo = domain.min()[a], hi = std::max(domain.min()[a], domain.max()[a] - 1);
        base[a] = std::min(std::max(i, lo), hi);
    }
    float v[2][2][2];
    fetchCell(acc, base, v);
    const Vec3d p0 = ray.pos(ta);
    // Per axis the linear weight x_a(s) = x0 + d s; lerps of polynomials (coefficients by degree)
    double x0[3], d[3];
    for (int a = 0; a < 3; ++a) {
        x0[a] = p0[a] - double(base[a]);
        d[a] = ray.dir[a];
    }
    // along x: e[j][k](s) = v0 + x(s) (v1 - v0), degree 1
    double e[2][2][2];
    for (int j = 0; j < 2; ++j)
        for (int k = 0; k < 2; ++k) {
            const double a0 = v[0][j][k], a1 = v[1][j][k];
            e[j][k][0] = a0 + x0[0] * (a1 - a0);
            e[j][k][1] = d[0] * (a1 - a0);
        }
    // along y: g[k](s) = e0 + y(s) (e1 - e0), degree 2
    double g[2][3];
    for (int k = 0; k < 2; ++k) {
        const double* a0 = e[0][k];
        const double* a1 = e[1][k];
        const double q0 = a1[0] - a0[0], q1 = a1[1] - a0[1];
        g[k][0] = a0[0] + x0[1] * q0;
        g[k][1] = a0[1] + x0[1] * q1 + d[1] * q0;
        g[k][2] = d[1] * q1;
    }
    ExactCell cell;
    cell.tStart = ta;
    cell.sign = 1.0;
    cell.length = tb - ta;
    const double q0 = g[1][0] - g[0][0], q1 = g[1][1] - g[0][1], q2 = g[1][2] - g[0][2];
    cell.c[0] = g[0][0] + x0[2] * q0;
    cell.c[1] = g[0][1] + x0[2] * q1 + d[2] * q0;
    cell.c[2] = g[0][2] + x0[2] * q2 + d[2] * q1;
    cell.c[3] = d[2] * q2;
    return cell;
}

} // namespace detail

/// Integrate one ray exactly (see the @file comment) over [t0, t1] (clipped to @a domain, the
/// volume's box of voxel centres). Fills @a rec as every variant does; @a record (if not null)
/// receives the cell boundaries; @a cells is per-thread scratch (back to front only).
/// @return the double-precision colour and opacity
template<class AccT>
ExactRayResult integrateExactRay(const IsRay& ray, double t0, double t1, const AccT& acc,
                                 const openvdb::CoordBBox& domain, const ExactTransfer& tf,
                                 const IntegratorSettings& s, double tol, RayRecord& rec,
                                 std::vector<RaySample>* record, std::vector<ExactCell>& cells,
                                 ExactRayStats* statsOut = nullptr)
{
    rec.hit = true;
    rec.entry = t0;
    rec.exit = t1;
    if (record) record->clear();
    ExactRayStats stats;
    const bool ftb = s.direction == Direction::FrontToBack;
    ExactAccumulator image(tf, s, tol, rec, t0, t1 - t0, ftb && s.trackThresholds,
                           ftb ? s.stopOpacity : 2.0, stats);
    image.start(t0);
    double vLo = std::numeric_limits<double>::infinity(), vHi = -vLo;
    // A piece boundary of the sample record: value and colour at s of the cell
    auto boundary = [&](const ExactCell& c, double sEnd, float accum) {
        double col[4];
        const double u = tf.normalise(c.value(sEnd));
        tf.eval(tf.segment(u), u, col);
        record->push_back(RaySample{c.t(sEnd), float(c.value(sEnd)),
                                    Rgba{float(col[0]), float(col[1]), float(col[2]), float(col[3])},
                                    0.0, accum});
    };
    if (!ftb) cells.clear();
    bool first = true;
    double tPrev = t0;
    detail::marchPlanes(ray, t0, t1, 0b111, [&](double t, const Vec3d&) {
        if (first) {
            first = false;
            if (t1 > t0) return true;
        }
        const double ta = tPrev, tb = std::max(t, tPrev);
        tPrev = t;
        const ExactCell cell = detail::exactCell(ray, ta, tb, acc, domain);
        if (record && record->empty()) boundary(cell, 0.0, 0.0f);
        double sEnd = cell.length;
        const bool more = image.addCell(cell, 0.0, cell.length, &sEnd);
        if (s.valueRange) {
            double lo, hi;
            cell.range(0.0, sEnd, lo, hi);
            vLo = std::min(vLo, lo);
            vHi = std::max(vHi, hi);
        }
        if (!ftb) cells.push_back(cell);
        if (record) {
            boundary(cell, sEnd, float(std::min(-std::expm1(-image.result().tau), 1.0)));
        }
        return more;
    });
    image.finish();
    rec.nSamples = image.pieces() + 1;
    if (!ftb && s.trackThresholds) {
        // Thresholds from the exit towards the eye, over the whole ray
        ExactRayStats backStats;
        ExactAccumulator back(tf, s, tol, rec, t1, t1 - t0, true, 2.0, backStats);
        back.start(t1);
        for (auto it = cells.rbegin(); it != cells.rend(); ++it) {
            const ExactCell r = it->reversed();
            if (!back.addCell(r, 0.0, r.length, nullptr)) break;
        }
    }
    if (s.valueRange && vLo <= vHi) {
        rec.minValue = float(vLo);
        rec.maxValue = float(vHi);
    }
    stats.pieces = image.pieces();
    if (statsOut) *statsOut = stats;
    ExactRayResult out = image.result();
    out.rgba[3] = -std::expm1(-out.tau);
    return out;
}

} // namespace vdbc
