/// @file Compositing.h
/// @brief Stage 4, integrate: front-to-back emission-absorption compositing of segments, and
/// the per-ray threshold metrics, shared by every algorithm.
///
/// docs/METRICS.md gives the formulas. A *segment* is a piece of the ray of length d (world)
/// with one emitted colour and one opacity per unit a; its opacity is
/// alpha = 1 - (1 - a)^(d / unit) (segmentOpacity(): closed forms without a transcendental
/// function for the common lengths of 1, 1/2, 1/4 and 2 units, log1p/expm1 otherwise, so that
/// tiny and huge d, a = 0 and a = 1 are exact). The accumulated opacity A and the transmittance
/// T = 1 - A are both kept as running double sums/products: A precise where it is small
/// (faint volumes), T where the ray is nearly opaque (stop and thresholds); over 10^6 segments
/// their relative rounding error stays below 10^-10. Two ways to feed segments:
///   - addPoint(): point samples; n samples give n - 1 segments, each with the mean colour and
///     mean opacity-per-unit of its two end samples (Kim & Pang's compositing);
///   - addSlab(): a segment given directly (splatting: one slab per voxel footprint).
/// Thresholds tau are located inside the segment in which the accumulated opacity crosses
/// them, by solving that segment's opacity equation.
#pragma once

#include "vdbc/scene/TransferFunction.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace vdbc {

/// At most this many thresholds per run (fixed-size records, no allocation per ray).
constexpr int kMaxThresholds = 8;

/// Opacity and transmittance of one segment.
struct SegmentOpacity
{
    double alpha; ///< 1 - (1 - a)^r
    double trans; ///< (1 - a)^r
};

/// The opacity of a segment @a r opacity units long whose opacity per unit is @a a, for
/// 0 < a <= 1 and r > 0. Lengths within 10^-12 (relative) of 1, 1/2, 1/4 or 2 units, the
/// segments of regular sampling at the usual steps, use closed forms written without
/// cancellation (1 - sqrt(1 - a) = a / (1 + sqrt(1 - a))); the relative change of alpha from
/// treating such an r as exact is below 10^-12. Other lengths use log1p and expm1.
VDBC_ALWAYS_INLINE SegmentOpacity segmentOpacity(double a, double r)
{
    const double m = 1.0 - a;
    if (std::abs(r - 1.0) <= 1e-12) return {a, m};
    if (std::abs(r - 0.5) <= 0.5e-12) {
        const double s = std::sqrt(m);
        return {a / (1.0 + s), s};
    }
    if (std::abs(r - 0.25) <= 0.25e-12) {
        const double s = std::sqrt(m), q = std::sqrt(s);
        return {a / ((1.0 + s) * (1.0 + q)), q};
    }
    if (std::abs(r - 2.0) <= 2e-12) return {a * (1.0 + m), m * m};
    if (a >= 1.0) return {1.0, 0.0};
    const double alpha = -std::expm1(r * std::log1p(-a));
    return {alpha, 1.0 - alpha};
}

/// The opacities of the segments ending at the eight point samples of a batch, seg[j] =
/// segmentOpacity(a, d / unit) for a = 0.5 (a_(j-1) + a_j) and d = |t_j - t_(j-1)| (sample j
/// at ray time ts[j] with opacity per unit as[j]; sample -1, the one before the batch, at
/// @a tPrev with @a aPrev), bit for bit, computed four at a time in SIMD (AVX2). Only when
/// every segment is one unit long or every one half a unit in segmentOpacity()'s sense (the
/// segments of regular sampling at steps of 1 and 1/2 units): false otherwise, or without
/// AVX2, with nothing written. Only the segments of the lanes set in @a lanes (bit j: segment
/// j) are tested and used; the others are computed from whatever ts and as hold there.
/// Compositing.cpp.
bool segmentOpacities8(double tPrev, float aPrev, const double* ts, const float* as,
                       double invUnit, SegmentOpacity* seg, unsigned lanes = 0xffu);

enum class Direction { FrontToBack, BackToFront };

/// The accumulated quantity a threshold tau is compared with (docs/METRICS.md, "Thresholds"):
/// the opacity A, or a function of the premultiplied accumulated colour C = (R, G, B).
/// Inside a segment every one of them grows in proportion to the opacity, so each is located
/// by the same solution of the segment's opacity equation (RayAccumulator).
enum class ThresholdQuantity {
    Opacity,   ///< "opacity": A (the default)
    Luminance, ///< "lum": Rec. 709 luminance 0.2126 R + 0.7152 G + 0.0722 B
    Red,       ///< "red": R
    Green,     ///< "green": G
    Blue       ///< "blue": B
};

/// The weights (w_R, w_G, w_B) with which quantity @a q sums the accumulated colour; zeros for
/// Opacity.
inline std::array<double, 3> thresholdColourWeights(ThresholdQuantity q)
{
    switch (q) {
    case ThresholdQuantity::Luminance: return {0.2126, 0.7152, 0.0722};
    case ThresholdQuantity::Red: return {1.0, 0.0, 0.0};
    case ThresholdQuantity::Green: return {0.0, 1.0, 0.0};
    case ThresholdQuantity::Blue: return {0.0, 0.0, 1.0};
    case ThresholdQuantity::Opacity: break;
    }
    return {0.0, 0.0, 0.0};
}

struct IntegratorSettings
{
    std::vector<double> thresholds{0.11}; ///< opacities tau in [0, 1], at most kMaxThresholds
    /// What each threshold is compared with: empty (every threshold an opacity) or one entry
    /// per threshold.
    std::vector<ThresholdQuantity> thresholdQuantities;
    double stopOpacity = 0.99;            ///< front to back: stop once the opacity reaches it
    Direction direction = Direction::FrontToBack;
    double opacityUnit = 1.0;             ///< world length the TF's opacity refers to
    bool valueRange = true;      ///< compute the per-ray min/max of the sample values
    bool trackThresholds = true; ///< locate the thresholds (false: tau[] stays unreached)
    /// Regular sampling evaluates its batches of 8 samples in SIMD where it can (CPUs with
    /// AVX2): trilinear values inside a dense voxel copy (BrickMap::trilinearRun8) and colours
    /// (TransferFunction::classify8); false: one by one. The output is the same bit for bit
    /// either way (`--no-simd`).
    bool simd = true;
};

struct ThresholdRecord
{
    bool reached = false;
    uint32_t samples = 0;  ///< samples up to and including the end of the crossing segment
    double eyeDist = 0.0;  ///< ray time of the point where tau is reached
    double volDist = 0.0;  ///< distance from where accumulation started (entry, or exit if BTF)
};

/// Everything one ray yields (per side); docs/METRICS.md defines each field.
struct RayRecord
{
    bool hit = false;       ///< the ray met the volume domain
    Rgba color;             ///< premultiplied RGB and opacity A
    uint32_t nSamples = 0;  ///< samples taken (front to back: until the stop opacity)
    float minValue = std::numeric_limits<float>::quiet_NaN();
    float maxValue = std::numeric_limits<float>::quiet_NaN();
    double entry = 0.0;     ///< ray time of the entry into the domain
    double exit = 0.0;      ///< ray time of the exit from the domain
    ThresholdRecord tau[kMaxThresholds];

    /// Back to the state of a new record, but for the thresholds from @a numTau on, which a
    /// ray tracking numTau thresholds never writes (renderSides reuses one record per side
    /// for every pixel, so its cost is per threshold used, not per threshold stored).
    void reset(int numTau)
    {
        hit = false;
        color = Rgba{};
        nSamples = 0;
        minValue = maxValue = std::numeric_limits<float>::quiet_NaN();
        entry = exit = 0.0;
        for (int i = 0; i < numTau; ++i) tau[i] = ThresholdRecord{};
    }
};

/// One sample as seen by the integrator: kept in per-thread buffers for back-to-front
/// accumulation and for the sample-vector metrics.
struct RaySample
{
    double t;        ///< ray time (world)
    float value;     ///< reconstructed data value
    Rgba c;          ///< classified colour and opacity per unit
    double width;    ///< slab samples (splatting): the slab's length; 0 for point samples
    float accum;     ///< accumulated opacity after this sample (front to back)
    double key = 0.0; ///< splats: depth-order key, (voxel - domain min) . direction
};

/// Composites segments in the order given and tracks when each threshold is reached.
class RayAccumulator
{
public:
    /// @param origin ray time from which volume distances are measured
    /// @param thresholds whether to track the thresholds
    /// @param stopOpacity add*() returns false once the opacity reaches it (> 1: never)
    RayAccumulator(const IntegratorSettings& s, RayRecord& rec, double origin, bool thresholds,
                   double stopOpacity)
        : mRec(rec)
        , mInvUnit(1.0 / s.opacityUnit)
        , mOrigin(origin)
        , mStopT(stopOpacity >= 1.0 ? 0.0 : 1.0 - stopOpacity)
        , mNumTau(thresholds ? int(s.thresholds.size()) : 0)
    {
        for (int i = 0; i < mNumTau; ++i) {
            mTau[i] = s.thresholds[i];
            mOneMinusTau[i] = 1.0 - s.thresholds[i];
            mQuantity[i] = size_t(i) < s.thresholdQuantities.size() ? s.thresholdQuantities[i]
                                                                    : ThresholdQuantity::Opacity;
        }
        updateNextTau();
    }

    /// segmentOpacities8() for the next @a n (1..8) point samples (times @a ts, opacities per
    /// unit @a as; eight of each readable), to be added with addPoint(t, c, &seg[j]) (the
    /// ray's first sample ends no segment: seg[0] is then not computed); false where
    /// segmentOpacities8 declines.
    bool nextSegments8(const double* ts, const float* as, int n, SegmentOpacity* seg) const
    {
        if (mColourPending) return false; // colour thresholds are tested in composite()
        const unsigned lanes = ((1u << n) - 1u) & (mCount == 0 ? ~1u : ~0u);
        return segmentOpacities8(mPrevT, mPrev.a, ts, as, mInvUnit, seg, lanes);
    }

    /// Add the next point sample. @return false when later samples cannot change anything.
    VDBC_ALWAYS_INLINE bool addPoint(double t, const Rgba& c)
    {
        ++mCount;
        if (mCount == 1) {
            // The first sample: no segment yet; tau = 0 is reached right here
            settleZeroThresholds(t);
            mPrevT = t;
            mPrev = c;
            return true;
        }
        // Segment [prev, this]: mean colour and mean opacity per unit
        const bool more = composite(mSums, mPrevT, t, meanColour(mPrev, c), meanOpacity(mPrev, c),
                                    nullptr);
        mPrevT = t;
        mPrev = c;
        return more;
    }

    /// addPoint(ts[j], cs[j], &pre[j]) for j = 0 .. n - 1 in turn, until one returns false,
    /// with the running sums in registers (the members are written back before a threshold
    /// is located and at the end). The ray's first sample is added by addPoint() itself.
    /// @return the number of samples added; @a more: the last addPoint()'s result
    VDBC_ALWAYS_INLINE int addPoints(const double* ts, const Rgba* cs, const SegmentOpacity* pre,
                                     int n, bool& more)
    {
        int j = 0;
        more = true;
        if (mCount == 0) {
            more = addPoint(ts[0], cs[0]);
            j = 1;
            if (!more) return 1;
        }
#if defined(__SSE2__)
        // composite() sample by sample, its operations lane by lane (the same roundings): the
        // sums as (r, g) and (b, A) pairs, so that the serial chains stay in registers
        static_assert(sizeof(Rgba) == 4 * sizeof(float), "Rgba is four floats");
        PairSums sums(mSums);
        double prevT = mPrevT;
        __m128 prev = _mm_loadu_ps(&mPrev.r);
        float prevA = mPrev.a;
        uint32_t count = mCount;
        double nextTau = mNextTau;
        const double stopT = mStopT;
        const __m128 half = _mm_set1_ps(0.5f);
        for (; j < n && more; ++j) {
            ++count;
            const __m128 c = _mm_loadu_ps(&cs[j].r);
            const float cA = cs[j].a;
            const double a = 0.5 * (double(prevA) + double(cA)); // meanOpacity()
            const double dt = ts[j] - prevT;
            // Unlike composite(), no test of a > 0: where a is 0, pre[j] is exactly {0, 1}
            // (segmentOpacities8), so the block adds +0 to the sums (the mean colour is
            // finite and not negative, the sums are never -0) and leaves t as it is, and t
            // is still above nextTau (the last test of it failed, or crossThresholds() has
            // settled every threshold t reaches). The same bits, without a branch that the
            // data decides at every start and end of a run of transparent samples.
            if (std::abs(dt) > 0.0) {
                const PairSums before = sums;
                compositeSegment(sums, pre[j], _mm_mul_ps(half, _mm_add_ps(prev, c))); // meanColour()
                if (sums.t <= nextTau) {
                    mCount = count;
                    sums.store(mSums);
                    crossThresholds(prevT, dt, a, before.t, before.a());
                    nextTau = mNextTau;
                }
            }
            more = sums.t > stopT;
            prevT = ts[j];
            prev = c;
            prevA = cA;
        }
        mCount = count;
        sums.store(mSums);
        mPrevT = prevT;
        _mm_storeu_ps(&mPrev.r, prev);
#else
        Sums sums = mSums; // in registers for the batch
        double prevT = mPrevT;
        Rgba prev = mPrev;
        for (; j < n && more; ++j) {
            ++mCount;
            const Rgba& c = cs[j];
            more = composite(sums, prevT, ts[j], meanColour(prev, c), meanOpacity(prev, c), &pre[j]);
            prevT = ts[j];
            prev = c;
        }
        mSums = sums;
        mPrevT = prevT;
        mPrev = prev;
#endif
        return j;
    }

    /// Add a slab [tBegin, tEnd] (tEnd < tBegin when accumulating back to front) of one colour.
    bool addSlab(double tBegin, double tEnd, const Rgba& c)
    {
        ++mCount;
        if (mCount == 1) settleZeroThresholds(tBegin);
        return composite(mSums, tBegin, tEnd, c, double(c.a), nullptr);
    }

    /// @a count further point samples, the last at @a tLast with colour @a cLast, that like the
    /// previous sample have opacity 0: their segments add nothing (alpha = 0, the threshold
    /// tests cannot change), so only the count and the last sample are updated. The result
    /// is the same, bit for bit, as adding them one by one with addPoint().
    void addTransparentRun(uint32_t count, double tLast, const Rgba& cLast)
    {
        mCount += count;
        mPrevT = tLast;
        mPrev = cLast;
    }

    /// Write the composited colour into the record.
    void finishImage()
    {
        mRec.color = Rgba{float(mSums.r), float(mSums.g), float(mSums.b), opacity()};
    }

    uint32_t count() const { return mCount; }
    /// A sample has been added and had opacity 0: further samples of opacity 0 may come
    /// through addTransparentRun().
    bool lastTransparent() const { return mCount > 0 && mPrev.a == 0.0f; }
    /// The opacity accumulated so far.
    float opacity() const { return float(std::min(mSums.a, 1.0)); }
    /// The running sums in double: premultiplied r, g, b, opacity A and transmittance T (in
    /// that order; tests compare them to the bit).
    std::array<double, 5> sums() const { return {mSums.r, mSums.g, mSums.b, mSums.a, mSums.t}; }

private:
    /// The segment between point samples @a p and @a c: its mean colour, and its mean opacity
    /// per unit in double.
    static VDBC_ALWAYS_INLINE Rgba meanColour(const Rgba& p, const Rgba& c)
    {
        return Rgba{0.5f * (p.r + c.r), 0.5f * (p.g + c.g), 0.5f * (p.b + c.b), 0.5f * (p.a + c.a)};
    }
    static VDBC_ALWAYS_INLINE double meanOpacity(const Rgba& p, const Rgba& c)
    {
        return 0.5 * (double(p.a) + double(c.a));
    }

    /// The running sums: accumulated opacity A, transmittance T = 1 - A, premultiplied colour.
    struct Sums
    {
        double a = 0.0;
        double t = 1.0;
        double r = 0.0, g = 0.0, b = 0.0;

        /// (r, g, b, A) += wT (c.r, c.g, c.b, 1), each in double
        VDBC_ALWAYS_INLINE void addWeighted(double wT, const Rgba& c)
        {
            r += wT * double(c.r);
            g += wT * double(c.g);
            b += wT * double(c.b);
            a += wT;
        }
        VDBC_ALWAYS_INLINE void setOpaque()
        {
            a = 1.0;
            t = 0.0;
        }
    };

#if defined(__SSE2__)
    /// Sums's layout for the batches (addPoints): (r, g) and (b, A) as pairs of doubles in
    /// SSE2 registers, so that the serial chains stay in registers. Its operations are
    /// Sums's lane by lane (the same roundings: products and sums of doubles, no fused
    /// multiply-add).
    struct PairSums
    {
        __m128d rg, ba;
        double t;

        explicit PairSums(const Sums& s)
            : rg(_mm_set_pd(s.g, s.r)), ba(_mm_set_pd(s.a, s.b)), t(s.t)
        {
        }
        /// (r, g, b, A) += wT (c.r, c.g, c.b, 1) for @a c = (r, g, b, a) four floats
        VDBC_ALWAYS_INLINE void addWeighted(double wT, __m128 c)
        {
            const __m128d w = _mm_set1_pd(wT);
            rg = _mm_add_pd(rg, _mm_mul_pd(w, _mm_cvtps_pd(c)));
            // (b, A) += wT (b, 1): wT * 1 is wT, as Sums adds it
            ba = _mm_add_pd(ba, _mm_mul_pd(w, _mm_unpacklo_pd(_mm_cvtps_pd(_mm_movehl_ps(c, c)),
                                                               _mm_set1_pd(1.0))));
        }
        VDBC_ALWAYS_INLINE void setOpaque()
        {
            ba = _mm_move_sd(_mm_set1_pd(1.0), ba); // (b, 1)
            t = 0.0;
        }
        double a() const { return _mm_cvtsd_f64(_mm_unpackhi_pd(ba, ba)); }
        void store(Sums& s) const
        {
            _mm_storel_pd(&s.r, rg);
            _mm_storeh_pd(&s.g, rg);
            _mm_storel_pd(&s.b, ba);
            _mm_storeh_pd(&s.a, ba);
            s.t = t;
        }
    };
#endif

    /// The compositing formula, the one definition that both layouts of the sums (Sums, and
    /// PairSums in the batches) run: a segment of opacity alpha and transmittance trans
    /// (segmentOpacity()) and mean colour c adds wT = T alpha times (c.r, c.g, c.b, 1) to
    /// (r, g, b, A), and T becomes T trans; an opaque segment (trans 0) makes A exactly 1 and T
    /// exactly 0.
    template<class SumsT, class ColourT>
    static VDBC_ALWAYS_INLINE void compositeSegment(SumsT& sums, const SegmentOpacity& seg,
                                                    const ColourT& c)
    {
        const double wT = sums.t * seg.alpha;
        sums.addWeighted(wT, c);
        if (seg.trans > 0.0) {
            sums.t *= seg.trans;
        } else {
            sums.setOpaque();
        }
    }

    /// Composite a segment into @a sums: mSums, or a batch's copy of it in registers
    /// (addPoints), which is written back to mSums before a threshold is located. @a pre: the
    /// segment's opacity computed in advance (segmentOpacities8), or null.
    VDBC_ALWAYS_INLINE bool composite(Sums& sums, double tBegin, double tEnd, const Rgba& c,
                                      double a, const SegmentOpacity* pre)
    {
        const double dt = tEnd - tBegin; // negative when accumulating back to front
        const double d = std::abs(dt);
        if (d > 0.0 && a > 0.0) {
            // (A transparent segment adds nothing and changes no threshold test)
            const SegmentOpacity seg = pre ? *pre : segmentOpacity(a, d * mInvUnit);
            const double wT = sums.t * seg.alpha; // as compositeSegment() adds it
            const double colourBefore[3] = {sums.r, sums.g, sums.b};
            const double tBefore = sums.t, aBefore = sums.a;
            compositeSegment(sums, seg, c);
            if (sums.t <= mNextTau) {
                mSums = sums;
                crossThresholds(tBegin, dt, a, tBefore, aBefore);
            }
            if (mColourPending) {
                mSums = sums;
                crossColourThresholds(tBegin, dt, a, tBefore, aBefore, wT, c, colourBefore);
            }
        }
        return sums.t > mStopT;
    }

    /// The log-transmittance of a segment of length |dt| and opacity per unit @a a (-inf when
    /// opaque), and log T_before from whichever of A and T holds it more precisely.
    double segmentLogT(double dt, double a) const
    {
        return a >= 1.0 ? -std::numeric_limits<double>::infinity()
                        : std::abs(dt) * mInvUnit * std::log1p(-a);
    }
    static double logTransmittance(double aBefore, double tBefore)
    {
        return aBefore < 0.5 ? std::log1p(-aBefore) : std::log(tBefore);
    }

    /// The distance s in [0, d] into a segment (log-transmittance @a logTSeg) at which the
    /// opacity reaches A_before + @a dA, from log T_before @a logBefore: the solution of
    /// 1 - T_before (1 - a)^(s / unit) = A_before + dA.
    static double crossingDistance(double d, double logTSeg, double logBefore, double aBefore,
                                   double tBefore, double dA)
    {
        if (!(std::isfinite(logTSeg) && logTSeg < 0.0)) return 0.0; // opaque: at once
        const double target = aBefore + dA;
        const double logTarget = target < 0.5 ? std::log1p(-target) : std::log(tBefore - dA);
        const double s = d * (logTarget - logBefore) / logTSeg;
        return std::isnan(s) ? d : std::min(std::max(s, 0.0), d);
    }

    /// Colour thresholds crossed inside the segment just composited (mean colour @a c, weight
    /// @a wT = T_before alpha, accumulated colour @a colourBefore before it). Inside the segment the colour grows as C(s) = C_before +
    /// c (A(s) - A_before), so the quantity q = w . C reaches tau where the opacity reaches
    /// A_before + (tau - q_before) / (w . c): the opacity equation solves it.
    void crossColourThresholds(double tBegin, double dt, double a, double tBefore, double aBefore,
                               double wT, const Rgba& c, const double* colourBefore)
    {
        const double d = std::abs(dt);
        const double logTSeg = segmentLogT(dt, a);
        const double logBefore = logTransmittance(aBefore, tBefore);
        for (int i = 0; i < mNumTau; ++i) {
            if (mQuantity[i] == ThresholdQuantity::Opacity || mRec.tau[i].reached) continue;
            const std::array<double, 3> w = thresholdColourWeights(mQuantity[i]);
            const double after = w[0] * mSums.r + w[1] * mSums.g + w[2] * mSums.b;
            if (!(after >= mTau[i])) continue;
            const double rate = w[0] * double(c.r) + w[1] * double(c.g) + w[2] * double(c.b);
            const double before =
                w[0] * colourBefore[0] + w[1] * colourBefore[1] + w[2] * colourBefore[2];
            const double dA = rate > 0.0 ? std::min(std::max((mTau[i] - before) / rate, 0.0), wT)
                                         : 0.0;
            const double s = crossingDistance(d, logTSeg, logBefore, aBefore, tBefore, dA);
            settle(i, dt >= 0.0 ? tBegin + s : tBegin - s);
        }
        updateNextTau();
    }

    /// Thresholds crossed inside the segment just composited: solve 1 - T(s) = tau for s in
    /// [0, d] with T(s) = T_before (1 - a)^(s / unit).
    void crossThresholds(double tBegin, double dt, double a, double tBefore, double aBefore)
    {
        const double d = std::abs(dt);
        const double logTSeg = segmentLogT(dt, a);
        const double logBefore = logTransmittance(aBefore, tBefore);
        for (int i = 0; i < mNumTau; ++i) {
            if (mQuantity[i] != ThresholdQuantity::Opacity || mRec.tau[i].reached ||
                !(mSums.t <= mOneMinusTau[i])) {
                continue;
            }
            double s = 0.0;
            if (std::isfinite(logTSeg) && logTSeg < 0.0) {
                s = d * (std::log1p(-mTau[i]) - logBefore) / logTSeg;
                s = std::min(std::max(s, 0.0), d);
            }
            settle(i, dt >= 0.0 ? tBegin + s : tBegin - s);
        }
        updateNextTau();
    }

    void settleZeroThresholds(double t)
    {
        for (int i = 0; i < mNumTau; ++i) {
            if (mTau[i] <= 0.0) settle(i, t);
        }
        updateNextTau();
    }

    /// The transmittance at or below which the next unreached opacity threshold is crossed
    /// (-1: none), and whether a colour threshold is still unreached.
    void updateNextTau()
    {
        mNextTau = -1.0;
        mColourPending = false;
        for (int i = 0; i < mNumTau; ++i) {
            if (mRec.tau[i].reached) continue;
            if (mQuantity[i] == ThresholdQuantity::Opacity) {
                mNextTau = std::max(mNextTau, mOneMinusTau[i]);
            } else {
                mColourPending = true;
            }
        }
    }

    void settle(int i, double t)
    {
        ThresholdRecord& r = mRec.tau[i];
        r.reached = true;
        r.samples = mCount;
        r.eyeDist = t;
        r.volDist = std::abs(t - mOrigin);
    }

    RayRecord& mRec;
    double mInvUnit;
    double mOrigin;
    double mStopT;    ///< continue while T > mStopT (0: until opaque)
    int mNumTau;
    double mTau[kMaxThresholds] = {};
    double mOneMinusTau[kMaxThresholds] = {};
    ThresholdQuantity mQuantity[kMaxThresholds] = {};
    double mNextTau = -1.0;
    bool mColourPending = false; ///< a colour threshold is unreached (composite() tests it)
    uint32_t mCount = 0;
    double mPrevT = 0.0;
    Rgba mPrev;
    Sums mSums;
};

} // namespace vdbc
