#include "vdbc/diff/GridDiff.h"

#include <openvdb/math/Math.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>
#include <type_traits>

namespace vdbc {
namespace {

using openvdb::Coord;
using openvdb::Index;
using openvdb::Vec3d;

/// Adds the seconds since the last lap() to a phase of GridDiffOptions::phases (when set)
class PhaseClock
{
public:
    explicit PhaseClock(DiffPhaseTimes* t) : mTimes(t), mLast(std::chrono::steady_clock::now()) {}
    void lap(double DiffPhaseTimes::*phase)
    {
        if (!mTimes) return;
        const auto now = std::chrono::steady_clock::now();
        mTimes->*phase += std::chrono::duration<double>(now - mLast).count();
        mLast = now;
    }

private:
    DiffPhaseTimes* mTimes;
    std::chrono::steady_clock::time_point mLast;
};

// ---- values as numbers ---------------------------------------------------------------------

template<typename T>
struct IsVec : std::false_type {};
template<typename S>
struct IsVec<openvdb::math::Vec3<S>> : std::true_type {};

/// The difference of two values: a double for scalars and bool, a Vec3d for vectors.
template<typename T>
using DiffT = std::conditional_t<IsVec<T>::value, Vec3d, double>;

template<typename T>
DiffT<T> toDiff(const T& v)
{
    if constexpr (IsVec<T>::value) return Vec3d(double(v[0]), double(v[1]), double(v[2]));
    else return double(v);
}

inline double magnitude(double d) { return std::abs(d); }
inline double magnitude(const Vec3d& d) { return d.length(); }

/// Equal as values: +0 == -0, NaN == NaN.
template<typename T>
bool sameValue(const T& a, const T& b)
{
    if constexpr (IsVec<T>::value) {
        for (int i = 0; i < 3; ++i) {
            if (!sameValue(a[i], b[i])) return false;
        }
        return true;
    } else if constexpr (std::is_floating_point<T>::value) {
        return a == b || (std::isnan(a) && std::isnan(b));
    } else {
        return a == b;
    }
}

template<typename T>
std::string valueString(const T& v)
{
    std::ostringstream s;
    s.precision(9);
    if constexpr (std::is_same<T, bool>::value) s << (v ? "true" : "false");
    else s << v;
    return s.str();
}

// ---- mergeable statistics ------------------------------------------------------------------

struct Moments
{
    uint64_t n = 0;
    double sum = 0.0, sumAbs = 0.0, sumSq = 0.0, maxAbs = 0.0;
    Coord maxIjk{0};

    /// @a x signed (scalars) or a magnitude; the first voxel added keeps the max on ties
    void add(double x, const Coord& ijk)
    {
        const double ax = std::abs(x);
        if (n == 0 || ax > maxAbs) {
            maxAbs = ax;
            maxIjk = ijk;
        }
        ++n;
        sum += x;
        sumAbs += ax;
        sumSq += x * x;
    }
    /// @a count voxels of value @a x, the first at @a ijk
    void addN(double x, uint64_t count, const Coord& ijk)
    {
        if (count == 0) return;
        const double ax = std::abs(x);
        if (n == 0 || ax > maxAbs) {
            maxAbs = ax;
            maxIjk = ijk;
        }
        n += count;
        sum += x * double(count);
        sumAbs += ax * double(count);
        sumSq += x * x * double(count);
    }
    /// @a o follows this one in walk order
    void join(const Moments& o)
    {
        if (o.n == 0) return;
        if (n == 0 || o.maxAbs > maxAbs) {
            maxAbs = o.maxAbs;
            maxIjk = o.maxIjk;
        }
        n += o.n;
        sum += o.sum;
        sumAbs += o.sumAbs;
        sumSq += o.sumSq;
    }
    DiffStats stats(const openvdb::math::Transform& xform) const
    {
        DiffStats s;
        s.count = n;
        if (n == 0) return s;
        s.maxAbs = maxAbs;
        s.maxIjk = maxIjk;
        s.maxWorld = xform.indexToWorld(maxIjk);
        s.mean = sum / double(n);
        s.meanAbs = sumAbs / double(n);
        s.rms = std::sqrt(sumSq / double(n));
        return s;
    }
};

struct Acc
{
    uint64_t both = 0, onlyA = 0, onlyB = 0, valueDiffers = 0, inactiveDiffers = 0;
    uint64_t inactiveTilesDiffer = 0, leavesIdentical = 0, nonZero = 0;
    Moments d, angle, sdf, surface;
    double vmin = std::numeric_limits<double>::infinity();
    double vmax = -std::numeric_limits<double>::infinity();
    std::vector<uint64_t> above;

    explicit Acc(size_t thresholds = 0) : above(thresholds, 0) {}
    void value(double v)
    {
        vmin = std::min(vmin, v);
        vmax = std::max(vmax, v);
    }
    void join(const Acc& o)
    {
        both += o.both;
        onlyA += o.onlyA;
        onlyB += o.onlyB;
        valueDiffers += o.valueDiffers;
        inactiveDiffers += o.inactiveDiffers;
        inactiveTilesDiffer += o.inactiveTilesDiffer;
        leavesIdentical += o.leavesIdentical;
        nonZero += o.nonZero;
        d.join(o.d);
        angle.join(o.angle);
        sdf.join(o.sdf);
        surface.join(o.surface);
        vmin = std::min(vmin, o.vmin);
        vmax = std::max(vmax, o.vmax);
        for (size_t i = 0; i < above.size(); ++i) above[i] += o.above[i];
    }
};

// ---- leaf kernels: the per-voxel numbers of a leaf pair with equal value masks ------------

using LeafMask = openvdb::util::NodeMask<3>;
constexpr Index kLeafSize = LeafMask::SIZE;
constexpr Index kLeafWords = LeafMask::WORD_COUNT;

/// Calls f(n) for each on bit n of @a m, in increasing order
template<typename F>
inline void forEachOn(const LeafMask& m, F&& f)
{
    for (Index w = 0; w < kLeafWords; ++w) {
        for (uint64_t bits = m.template getWord<uint64_t>(w); bits; bits &= bits - 1) {
            f(Index(w * 64 + Index(__builtin_ctzll(bits))));
        }
    }
}

/// The first on bit n of @a sel with ad[n] == @a value (the first on bit when none is; 0 when
/// @a sel is off)
inline Index firstOf(const LeafMask& sel, const double* ad, double value)
{
    Index first = kLeafSize, hit = kLeafSize;
    for (Index w = 0; w < kLeafWords && hit == kLeafSize; ++w) {
        for (uint64_t bits = sel.template getWord<uint64_t>(w); bits; bits &= bits - 1) {
            const Index n = w * 64 + Index(__builtin_ctzll(bits));
            if (first == kLeafSize) first = n;
            if (ad[n] == value) {
                hit = n;
                break;
            }
        }
    }
    return hit != kLeafSize ? hit : (first == kLeafSize ? 0 : first);
}

/// The numbers of a leaf pair of scalars with equal value masks. Each is the value the
/// sequential loop over the voxels in offset order gives (checked by the tests against brute
/// force): d and ad are B - A and |B - A| where active, +0 where not; lo/hi are
/// min/max over active voxels of min(a, b)/max(a, b) with std::min/std::max semantics (NaN
/// never enters; among equal values the first one, so the sign of a zero is the first zero's).
struct LeafNums
{
    alignas(64) double d[kLeafSize];
    alignas(64) double ad[kLeafSize];
    LeafMask nonZero, differs, near; ///< ad != 0 (NaN included); beyond tolerance; |a| <= voxel
    uint64_t inactiveDiffers = 0;    ///< inactive voxels whose values differ (+0 = -0, NaN = NaN)
    double lo = std::numeric_limits<double>::infinity();
    double hi = -std::numeric_limits<double>::infinity();
    double maxAbs = 0.0;             ///< max of ad (NaN never enters)
};

/// The reference kernel, any scalar type: one voxel at a time. @a voxel < 0: no level set.
template<typename T>
void leafNumsScalar(const T* pa, const T* pb, const LeafMask& act, double absTol, double relTol,
                    double voxel, LeafNums& r)
{
    for (Index n = 0; n < kLeafSize; ++n) {
        const bool on = act.isOn(n);
        const double va = double(pa[n]), vb = double(pb[n]);
        const double x = vb - va;
        r.d[n] = on ? x : 0.0;
        r.ad[n] = on ? std::abs(x) : 0.0;
        if (!on) {
            r.inactiveDiffers += !sameValue(pa[n], pb[n]);
            continue;
        }
        r.lo = std::min(r.lo, std::min(va, vb));
        r.hi = std::max(r.hi, std::max(va, vb));
        r.maxAbs = std::max(r.maxAbs, r.ad[n]);
        if (r.ad[n] != 0.0) r.nonZero.setOn(n);
        if (r.ad[n] > absTol + relTol * std::max(std::abs(va), std::abs(vb))) r.differs.setOn(n);
        if (voxel >= 0.0 && std::abs(va) <= voxel) r.near.setOn(n);
    }
}

#if defined(__SSE2__)
/// On bits of 0 .. 15 (no popcnt instruction in the baseline x86-64)
constexpr uint64_t kBits4[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};

/// The least of the lanes of @a lo and the largest of @a hi (the sign of a zero result is not
/// that of the first zero: the callers fix it)
inline void mergeLanes(__m128 lo, __m128 hi, float& fl, float& fh)
{
    alignas(16) float l[4], u[4];
    _mm_store_ps(l, lo);
    _mm_store_ps(u, hi);
    fl = std::min(std::min(l[0], l[1]), std::min(l[2], l[3]));
    fh = std::max(std::max(u[0], u[1]), std::max(u[2], u[3]));
}

/// The float kernel in SSE2 lanes, the same numbers as leafNumsScalar<float>: element-wise IEEE
/// operations are exact in any lane width; min/max run per lane and are merged, then a zero
/// result takes the sign of the first zero in offset order (what the sequential loop keeps).
inline void leafNumsFloat(const float* pa, const float* pb, const LeafMask& act, double absTol,
                          double relTol, double voxel, LeafNums& r)
{
    const __m128 inf = _mm_set1_ps(std::numeric_limits<float>::infinity());
    const __m128 ninf = _mm_set1_ps(-std::numeric_limits<float>::infinity());
    const __m128d sign = _mm_set1_pd(-0.0), zero = _mm_setzero_pd();
    const __m128d absT = _mm_set1_pd(absTol), relT = _mm_set1_pd(relTol), vox = _mm_set1_pd(voxel);
    const bool levelSet = voxel >= 0.0;
    __m128 lo = inf, hi = ninf;
    __m128d mx = zero;
    for (Index w = 0; w < kLeafWords; ++w) {
        const uint64_t word = act.template getWord<uint64_t>(w);
        uint64_t nz = 0, df = 0, nr = 0;
        for (Index q = 0; q < 64; q += 4) {
            const Index n = w * 64 + q;
            const int bits = int(word >> q) & 15;
            const __m128 m4 = _mm_castsi128_ps(_mm_set_epi32(-(bits >> 3 & 1), -(bits >> 2 & 1),
                                                             -(bits >> 1 & 1), -(bits & 1)));
            const __m128 a = _mm_loadu_ps(pa + n), b = _mm_loadu_ps(pb + n);
            // std::min(a, b) = b < a ? b : a; std::min(lo, t) = t < lo ? t : lo (max alike)
            const __m128 tlo = _mm_min_ps(b, a), thi = _mm_max_ps(b, a);
            lo = _mm_min_ps(_mm_or_ps(_mm_and_ps(m4, tlo), _mm_andnot_ps(m4, inf)), lo);
            hi = _mm_max_ps(_mm_or_ps(_mm_and_ps(m4, thi), _mm_andnot_ps(m4, ninf)), hi);
            const __m128 same = _mm_or_ps(_mm_cmpeq_ps(a, b),
                                          _mm_and_ps(_mm_cmpunord_ps(a, a), _mm_cmpunord_ps(b, b)));
            r.inactiveDiffers += kBits4[~_mm_movemask_ps(same) & ~bits & 15];
            for (int h = 0; h < 2; ++h) {
                const __m128d va = _mm_cvtps_pd(h ? _mm_movehl_ps(a, a) : a);
                const __m128d vb = _mm_cvtps_pd(h ? _mm_movehl_ps(b, b) : b);
                const int b2 = bits >> (2 * h) & 3;
                const __m128d m2 = _mm_castsi128_pd(_mm_set_epi64x(-int64_t(b2 >> 1), -int64_t(b2 & 1)));
                const __m128d d = _mm_and_pd(m2, _mm_sub_pd(vb, va));
                const __m128d ad = _mm_andnot_pd(sign, d);
                _mm_store_pd(r.d + n + 2 * h, d);
                _mm_store_pd(r.ad + n + 2 * h, ad);
                mx = _mm_max_pd(ad, mx);
                const int shift = int(q) + 2 * h;
                nz |= uint64_t(_mm_movemask_pd(_mm_cmpneq_pd(ad, zero))) << shift;
                // std::max(|a|, |b|) = |a| < |b| ? |b| : |a|
                const __m128d m = _mm_max_pd(_mm_andnot_pd(sign, vb), _mm_andnot_pd(sign, va));
                const __m128d tol = _mm_add_pd(absT, _mm_mul_pd(relT, m));
                df |= uint64_t(_mm_movemask_pd(_mm_and_pd(m2, _mm_cmpgt_pd(ad, tol)))) << shift;
                if (levelSet) {
                    const __m128d near = _mm_cmple_pd(_mm_andnot_pd(sign, va), vox);
                    nr |= uint64_t(_mm_movemask_pd(_mm_and_pd(m2, near))) << shift;
                }
            }
        }
        r.nonZero.template getWord<uint64_t>(w) = nz;
        r.differs.template getWord<uint64_t>(w) = df;
        r.near.template getWord<uint64_t>(w) = nr;
    }
    alignas(16) double m[2];
    _mm_store_pd(m, mx);
    float fl, fh;
    mergeLanes(lo, hi, fl, fh);
    if (fl == 0.0f || fh == 0.0f) { // the sign of a zero: the first one's
        bool needLo = fl == 0.0f, needHi = fh == 0.0f;
        forEachOn(act, [&](Index n) {
            const float tl = std::min(pa[n], pb[n]), th = std::max(pa[n], pb[n]);
            if (needLo && tl == 0.0f) {
                fl = tl;
                needLo = false;
            }
            if (needHi && th == 0.0f) {
                fh = th;
                needHi = false;
            }
        });
    }
    r.lo = double(fl);
    r.hi = double(fh);
    r.maxAbs = std::max(m[0], m[1]);
}
#endif

template<typename T>
void leafNums(const T* pa, const T* pb, const LeafMask& act, double absTol, double relTol, double voxel,
              LeafNums& r)
{
#if defined(__SSE2__)
    if constexpr (std::is_same<T, float>::value) {
        leafNumsFloat(pa, pb, act, absTol, relTol, voxel, r);
        return;
    }
#endif
    leafNumsScalar(pa, pb, act, absTol, relTol, voxel, r);
}

/// min/max over the active values of one leaf (NaN never enters; among equal values the first
/// one): false when no active value is a number
template<typename T>
bool activeRange(const T* v, const LeafMask& act, double& lo, double& hi)
{
#if defined(__SSE2__)
    if constexpr (std::is_same<T, float>::value) {
        const __m128 inf = _mm_set1_ps(std::numeric_limits<float>::infinity());
        const __m128 ninf = _mm_set1_ps(-std::numeric_limits<float>::infinity());
        __m128 l4 = inf, h4 = ninf;
        if (act.isOn()) {
            for (Index n = 0; n < kLeafSize; n += 4) {
                const __m128 x = _mm_loadu_ps(v + n);
                l4 = _mm_min_ps(x, l4); // x < lo ? x : lo
                h4 = _mm_max_ps(x, h4);
            }
        } else {
            for (Index n = 0; n < kLeafSize; n += 4) {
                const int bits = int(act.template getWord<uint64_t>(n >> 6) >> (n & 63)) & 15;
                const __m128 m4 = _mm_castsi128_ps(_mm_set_epi32(-(bits >> 3 & 1), -(bits >> 2 & 1),
                                                                 -(bits >> 1 & 1), -(bits & 1)));
                const __m128 x = _mm_loadu_ps(v + n);
                l4 = _mm_min_ps(_mm_or_ps(_mm_and_ps(m4, x), _mm_andnot_ps(m4, inf)), l4);
                h4 = _mm_max_ps(_mm_or_ps(_mm_and_ps(m4, x), _mm_andnot_ps(m4, ninf)), h4);
            }
        }
        float fl, fh;
        mergeLanes(l4, h4, fl, fh);
        if (fl == 0.0f || fh == 0.0f) { // the sign of a zero: the first one's
            bool needLo = fl == 0.0f, needHi = fh == 0.0f;
            forEachOn(act, [&](Index n) {
                if (v[n] != 0.0f) return;
                if (needLo) fl = v[n];
                if (needHi) fh = v[n];
                needLo = needHi = false;
            });
        }
        if (!(fl <= fh)) return false;
        lo = double(fl);
        hi = double(fh);
        return true;
    }
#endif
    bool any = false;
    T l{}, h{};
    forEachOn(act, [&](Index n) {
        const T x = v[n];
        if constexpr (std::is_floating_point<T>::value) {
            if (std::isnan(x)) return;
        }
        if (!any) {
            l = h = x;
            any = true;
        } else {
            l = std::min(l, x);
            h = std::max(h, x);
        }
    });
    if (any) {
        lo = double(l);
        hi = double(h);
    }
    return any;
}

/// The histogram's bin of |d| = ad in [0, max]: min(int(ad / max * bins), bins - 1), the
/// definition, found without a division per voxel: that function of ad is monotone (IEEE
/// division and multiplication by positive numbers are), so bin k starts at the least double
/// t[k] it maps to k or above; t is found once by bisection over the doubles' bit patterns.
class Binner
{
public:
    Binner(double maxAbs, int bins) : mMax(maxAbs), mBins(bins)
    {
        mFast = std::isfinite(maxAbs) && maxAbs > 0.0 && bins > 1;
        if (!mFast) return;
        mScale = double(bins) / maxAbs;
        mStart.assign(size_t(bins) + 1, 0.0);
        for (int k = 1; k < bins; ++k) {
            // least x in [0, max] with exact(x) >= k; exact(max) = bins >= k
            uint64_t lo = 0, hi = bitsOf(maxAbs);
            const double guess = double(k) * (maxAbs / double(bins));
            const uint64_t g = bitsOf(guess);
            if (g > 64 && g + 64 < hi && exact(fromBits(g - 64)) < k && exact(fromBits(g + 64)) >= k) {
                lo = g - 64;
                hi = g + 64;
            }
            while (lo < hi) { // invariant: exact(hi) >= k; the answer is in [lo, hi]
                const uint64_t mid = lo + (hi - lo) / 2;
                if (exact(fromBits(mid)) >= k) hi = mid;
                else lo = mid + 1;
            }
            mStart[size_t(k)] = fromBits(hi);
        }
        mStart[size_t(bins)] = std::numeric_limits<double>::infinity();
        mStartF.resize(mStart.size());
        for (size_t k = 0; k < mStart.size(); ++k) mStartF[k] = float(mStart[k]);
        mLowF = mStartF;
        mLowF[0] = -1.0f; // below every f >= 0: bin 0 has no lower edge to decide
        mScaleF = float(mScale);
    }

    /// the definition (also the bin of a NaN max or ad: 0)
    int exact(double ad) const
    {
        if (!(mMax > 0.0)) return 0;
        const int k = int(ad / mMax * mBins);
        return std::min(std::max(k, 0), mBins - 1);
    }

    /// @a ad in [0, max], not NaN
    __attribute__((always_inline)) int operator()(double ad) const
    {
        if (!mFast) return exact(ad);
        const double* start = mStart.data();
        int k = int(ad * mScale);
        k = std::min(std::max(k, 0), mBins - 1);
        while (k > 0 && ad < start[k]) --k;
        while (k + 1 < mBins && ad >= start[k + 1]) ++k;
        return k;
    }

    /// The bin of |d| from f = float(|d|) alone (rounded to nearest, as float(d) is): rounding is
    /// monotone, so f > float(start[k]) implies |d| >= start[k] and f < float(start[k]) implies
    /// |d| < start[k]. @return false when that does not decide the bin (f equals the float of a
    /// bin start, or no fast binning: max |d| 0, infinite or NaN); @a k is then unset.
    /// @a f >= 0, not NaN.
    __attribute__((always_inline)) bool fromFloat(float f, int& k) const
    {
        if (mBins == 1) {
            k = 0;
            return true;
        }
        if (!mFast) return false;
        const double x = double(f) * mScale;
        k = x < double(mBins) ? int(x) : mBins - 1;
        const float* start = mStartF.data();
        while (k > 0 && f < start[k]) --k;
        while (k + 1 < mBins && f > start[k + 1]) ++k;
        return !((k > 0 && f == start[k]) || (k + 1 < mBins && f == start[k + 1]));
    }

    /// A quicker fromFloat() for the common case: the bin k guessed from f * float(bins / max)
    /// is returned when f lies strictly between the floats of bin k's start and the next bin's
    /// (so the guess is right and f decides it); false otherwise (a wrong guess, f on a bin
    /// start's float, NaN, no fast binning), and fromFloat() decides. @a f >= 0 or NaN.
    __attribute__((always_inline)) bool quick(float f, int& k) const
    {
        if (!mFast) return false;
        const float x = f * mScaleF;
        k = x < float(mBins - 1) ? int(x) : mBins - 1; // (NaN and inf: the last bin, then refused)
        return mLowF[size_t(k)] < f && f < mStartF[size_t(k) + 1];
    }

private:
    static uint64_t bitsOf(double x)
    {
        uint64_t b;
        std::memcpy(&b, &x, sizeof b);
        return b;
    }
    static double fromBits(uint64_t b)
    {
        double x;
        std::memcpy(&x, &b, sizeof x);
        return x;
    }

    double mMax;
    int mBins;
    bool mFast = false;
    double mScale = 0.0;
    std::vector<double> mStart; ///< mStart[k]: least |d| of bin k (k = 1 .. bins - 1)
    std::vector<float> mStartF; ///< float(mStart[k])
    std::vector<float> mLowF;   ///< mStartF, but -1 for bin 0
    float mScaleF = 0.0f;       ///< float(bins / max)
};

// ---- the walk ------------------------------------------------------------------------------

template<typename GridT>
class Differ
{
public:
    using TreeT = typename GridT::TreeType;
    using RootT = typename TreeT::RootNodeType;
    using LeafT = typename TreeT::LeafNodeType;
    using T = typename GridT::ValueType;
    using D = DiffT<T>;
    using FloatLeaf = openvdb::FloatTree::LeafNodeType;
    using MaskLeaf = openvdb::MaskTree::LeafNodeType;
    static constexpr bool kVec = IsVec<T>::value;
    static constexpr bool kMaskType = std::is_same<typename TreeT::BuildType, openvdb::ValueMask>::value;

    Differ(const GridT& a, const GridT& b, const GridDiffOptions& opt, bool levelSet, GridDiffGrids* grids)
        : mA(a), mB(b), mOpt(opt), mLevelSet(levelSet), mVoxel(a.voxelSize()[0]), mGrids(grids),
          mSerial(opt.thresholds.size())
    {
    }

    void run(GridDiffResult& r, PhaseClock& clock)
    {
        walkRoots();
        clock.lap(&DiffPhaseTimes::walk);
        const size_t nItems = mItems.size();
        mOut.assign(nItems, Out{});

        // Pass 1: counts, moments, value range, the output leaves
        Acc acc = tbb::parallel_deterministic_reduce(
            tbb::blocked_range<size_t>(0, nItems, 16), Acc(mOpt.thresholds.size()),
            [&](const tbb::blocked_range<size_t>& range, Acc a) {
                // the leaves are scattered on the heap: fetch them (then their values) ahead
                for (size_t i = range.begin(); i != range.end(); ++i) prefetchLeaves(i);
                for (size_t i = range.begin(); i != range.end(); ++i) {
                    if (i + 2 < range.end()) prefetchValues(i + 2);
                    compareItem(i, a);
                }
                return a;
            },
            [](Acc l, const Acc& rr) {
                l.join(rr);
                return l;
            });
        Acc total = mSerial; // the tiles, walked first
        total.join(acc);
        clock.lap(&DiffPhaseTimes::leaves);

        // Pass 2: the histogram of |d| over [0, max] from pass 1's difference leaves (float(d) where
        // d != 0; zeros are not revisited); the grids are read again only at the rare voxels whose
        // float difference leaves the bin open (Binner::fromFloat)
        const int bins = std::max(1, mOpt.histogramBins);
        const double maxAbs = total.d.maxAbs;
        const Binner bin(maxAbs, bins);
        std::vector<uint64_t> hist = tbb::parallel_deterministic_reduce(
            tbb::blocked_range<size_t>(0, nItems, 16), std::vector<uint64_t>(size_t(bins), 0),
            [&](const tbb::blocked_range<size_t>& range, std::vector<uint64_t> h) {
                for (size_t i = range.begin(); i != range.end(); ++i) {
                    if (mOut[i].diff) binLeaf(i, bin, h);
                }
                return h;
            },
            [](std::vector<uint64_t> l, const std::vector<uint64_t>& rr) {
                for (size_t i = 0; i < l.size(); ++i) l[i] += rr[i];
                return l;
            });
        for (const auto& t : mTileHist) {
            if (!std::isnan(t.first)) hist[size_t(bin(t.first))] += t.second;
        }
        // the voxels of the union with d == 0 (never revisited); NaN differences are not binned
        hist[0] += total.d.n - total.nonZero;
        if (!mGrids) {
            for (Out& o : mOut) delete o.diff; // only the histogram wanted them
        }
        clock.lap(&DiffPhaseTimes::histogram);

        if (mGrids) {
            for (const Out& o : mOut) {
                if (o.diff) mGrids->difference->tree().addLeaf(o.diff);
                if (o.onlyA) mGrids->onlyA->tree().addLeaf(o.onlyA);
                if (o.onlyB) mGrids->onlyB->tree().addLeaf(o.onlyB);
                if (o.differs) mGrids->valueDiffers->tree().addLeaf(o.differs);
            }
        }
        clock.lap(&DiffPhaseTimes::assembly);

        const openvdb::math::Transform& xf = mA.transform();
        r.both = total.both;
        r.onlyA = total.onlyA;
        r.onlyB = total.onlyB;
        r.valueDiffers = total.valueDiffers;
        r.inactiveDiffers = total.inactiveDiffers;
        r.inactiveTilesDiffer = total.inactiveTilesDiffer;
        r.leavesIdentical = total.leavesIdentical;
        r.activeA = total.both + total.onlyA; // the walk covers both trees
        r.activeB = total.both + total.onlyB;
        r.leavesA = r.leavesB = 0;
        for (const Item& it : mItems) {
            r.leavesA += it.a.leaf != nullptr;
            r.leavesB += it.b.leaf != nullptr;
        }
        r.d = total.d.stats(xf);
        if (kVec) r.d.mean = r.d.meanAbs;
        r.angleDeg = total.angle.stats(xf);
        r.sdfVoxels = total.sdf.stats(xf);
        r.surfaceDisplacement = total.surface.stats(xf);
        if (total.vmin <= total.vmax) {
            r.valueMin = total.vmin;
            r.valueMax = total.vmax;
        }
        r.valueRange = std::is_same<T, bool>::value ? 1.0
                       : kVec                       ? r.valueMax
                                                    : r.valueMax - r.valueMin;
        if (r.d.count > 0 && r.d.rms == 0.0) r.psnr = std::numeric_limits<double>::infinity();
        else if (r.d.count > 0 && r.valueRange > 0.0) r.psnr = 20.0 * std::log10(r.valueRange / r.d.rms);
        r.histogramMax = maxAbs;
        r.histogram = std::move(hist);
        r.countAbove = total.above;
    }

private:
    /// One side of a leaf-sized region: a leaf, or a tile covering it
    struct Side
    {
        const LeafT* leaf = nullptr;
        T tile{};
        bool on = false;
        bool isOn(Index n) const { return leaf ? leaf->isValueOn(n) : on; }
        T value(Index n) const { return leaf ? T(leaf->getValue(n)) : tile; }
    };
    struct Item
    {
        Side a, b;
        Coord origin;
    };
    struct Out
    {
        FloatLeaf* diff = nullptr;
        MaskLeaf *onlyA = nullptr, *onlyB = nullptr, *differs = nullptr;
    };

    bool beyondTolerance(double ad, const T& va, const T& vb) const
    {
        const double m = std::max(magnitude(toDiff(va)), magnitude(toDiff(vb)));
        return ad > mOpt.absTol + mOpt.relTol * m;
    }

    // ---- the serial walk: tiles compared as tiles, leaf-sized regions collected -----------

    void walkRoots()
    {
        using N2 = typename RootT::ChildNodeType;
        struct Entry // one root table key: per side a child, a tile, or nothing (the background)
        {
            const N2* node[2] = {nullptr, nullptr};
            T value[2];
            bool on[2] = {false, false};
        };
        std::map<Coord, Entry> table;
        auto entry = [&](const Coord& key) -> Entry& {
            const auto added = table.try_emplace(key);
            if (added.second) {
                added.first->second.value[0] = mA.background();
                added.first->second.value[1] = mB.background();
            }
            return added.first->second;
        };
        auto fill = [&](const RootT& root, int side) {
            for (auto it = root.cbeginChildOn(); it; ++it) entry(it.getCoord()).node[side] = &*it;
            for (auto it = root.cbeginValueAll(); it; ++it) {
                Entry& e = entry(it.getCoord());
                e.value[side] = *it;
                e.on[side] = it.isValueOn();
            }
        };
        fill(mA.tree().root(), 0);
        fill(mB.tree().root(), 1);
        for (auto& kv : table) {
            const Entry& e = kv.second;
            if (e.node[0] || e.node[1]) {
                descend<N2>(e.node[0], e.value[0], e.on[0], e.node[1], e.value[1], e.on[1]);
            } else {
                tiles(RootT::LEVEL, kv.first, N2::DIM, e.value[0], e.on[0], e.value[1], e.on[1]);
            }
        }
    }

    template<typename NodeT>
    void descend(const NodeT* na, const T& ta, bool oa, const NodeT* nb, const T& tb, bool ob)
    {
        // Slots with a child or an active tile on either side get the full treatment, in order;
        // the others hold inactive tiles on both sides, which only count when their values differ
        auto busy = [](const NodeT* node, bool on, Index w) -> uint64_t {
            if (!node) return on ? ~uint64_t(0) : 0;
            return node->getChildMask().template getWord<uint64_t>(w) |
                   node->getValueMask().template getWord<uint64_t>(w);
        };
        for (Index w = 0; w < NodeT::NUM_VALUES / 64; ++w) {
            const uint64_t full = busy(na, oa, w) | busy(nb, ob, w);
            for (Index k = 0; k < 64; ++k) {
                const Index n = w * 64 + k;
                if (full >> k & 1) {
                    slot(na, ta, oa, nb, tb, ob, n);
                    continue;
                }
                const T va = na ? T(na->getTable()[n].getValue()) : ta;
                const T vb = nb ? T(nb->getTable()[n].getValue()) : tb;
                if (!sameValue(va, vb) && !(sameValue(va, mA.background()) && sameValue(vb, mB.background()))) {
                    ++mSerial.inactiveTilesDiffer;
                }
            }
        }
    }

    /// Slot @a n of the nodes @a na and @a nb (null: the parent's tile ta/oa, tb/ob there)
    template<typename NodeT>
    void slot(const NodeT* na, const T& ta, bool oa, const NodeT* nb, const T& tb, bool ob, Index n)
    {
        using ChildT = typename NodeT::ChildNodeType;
        const NodeT* any = na ? na : nb;
        const ChildT* ca = (na && na->isChildMaskOn(n)) ? na->getTable()[n].getChild() : nullptr;
        const ChildT* cb = (nb && nb->isChildMaskOn(n)) ? nb->getTable()[n].getChild() : nullptr;
        const T va = na ? (ca ? T{} : T(na->getTable()[n].getValue())) : ta;
        const T vb = nb ? (cb ? T{} : T(nb->getTable()[n].getValue())) : tb;
        const bool sa = na ? (!ca && na->isValueMaskOn(n)) : oa;
        const bool sb = nb ? (!cb && nb->isValueMaskOn(n)) : ob;
        const Coord origin = any->offsetToGlobalCoord(n);
        if (!ca && !cb) {
            tiles(NodeT::LEVEL, origin, ChildT::DIM, va, sa, vb, sb);
        } else if constexpr (std::is_same<ChildT, LeafT>::value) {
            Item item;
            item.a = Side{ca, va, sa};
            item.b = Side{cb, vb, sb};
            item.origin = origin;
            mItems.push_back(item);
        } else {
            descend<ChildT>(ca, va, sa, cb, vb, sb);
        }
    }

    /// Two tiles over the cube of edge @a dim at @a origin, held by nodes of level @a level
    void tiles(Index level, const Coord& origin, Index dim, const T& va, bool oa, const T& vb, bool ob)
    {
        Acc& acc = mSerial;
        if (!oa && !ob) {
            if (!sameValue(va, vb) &&
                !(sameValue(va, mA.background()) && sameValue(vb, mB.background()))) {
                ++acc.inactiveTilesDiffer;
            }
            return;
        }
        const uint64_t count = uint64_t(dim) * dim * dim;
        const D dv = toDiff(vb) - toDiff(va);
        const double ad = magnitude(dv);
        addUnion(acc, dv, ad, count, origin);
        if (oa) acc.value(valueOf(va));
        if (ob) acc.value(valueOf(vb));
        bool differs = false;
        if (oa && ob) {
            acc.both += count;
            differs = beyondTolerance(ad, va, vb);
            if (differs) acc.valueDiffers += count;
            bothExtras(acc, va, vb, dv, ad, count, origin);
        } else if (oa) {
            acc.onlyA += count;
        } else {
            acc.onlyB += count;
        }
        if (ad != 0.0) {
            acc.nonZero += count;
            mTileHist.emplace_back(ad, count);
        }
        if (mGrids) {
            if (oa && !ob) mGrids->onlyA->tree().addTile(level, origin, true, true);
            if (ob && !oa) mGrids->onlyB->tree().addTile(level, origin, true, true);
            if (differs) mGrids->valueDiffers->tree().addTile(level, origin, true, true);
            if (ad != 0.0) mGrids->difference->tree().addTile(level, origin, diffValue(dv), true);
        }
    }

    static double valueOf(const T& v)
    {
        if constexpr (kVec) return toDiff(v).length();
        else return toDiff(v);
    }

    static float diffValue(const D& dv)
    {
        if constexpr (kVec) return float(dv.length());
        else return float(dv);
    }

    void addUnion(Acc& acc, const D& dv, double ad, uint64_t count, const Coord& ijk) const
    {
        if constexpr (kVec) acc.d.addN(ad, count, ijk);
        else acc.d.addN(dv, count, ijk);
        for (size_t t = 0; t < mOpt.thresholds.size(); ++t) {
            if (ad > mOpt.thresholds[t]) acc.above[t] += count;
        }
    }

    /// Statistics of voxels active on both sides beyond |d|: angle, signed distance
    void bothExtras(Acc& acc, const T& va, const T& vb, const D& dv, double ad, uint64_t count,
                    const Coord& ijk) const
    {
        if constexpr (kVec) {
            const Vec3d a = toDiff(va), b = toDiff(vb);
            if (a.lengthSqr() > 0.0 && b.lengthSqr() > 0.0) {
                const double deg = std::atan2(a.cross(b).length(), a.dot(b)) * (180.0 / M_PI);
                acc.angle.addN(deg, count, ijk);
            }
        } else if (mLevelSet) {
            acc.sdf.addN(dv / mVoxel, count, ijk);
            if (std::abs(double(va)) <= mVoxel) acc.surface.addN(ad, count, ijk);
        }
    }

    // ---- the parallel part: leaf-sized regions ---------------------------------------------

    static bool identicalLeaves(const LeafT& a, const LeafT& b)
    {
        if (a.getValueMask() != b.getValueMask()) return false;
        if constexpr (kMaskType) {
            return true; // the mask is the value
        } else if constexpr (std::is_same<T, bool>::value) {
            return a.buffer() == b.buffer();
        } else {
            return std::memcmp(a.buffer().data(), b.buffer().data(), LeafT::SIZE * sizeof(T)) == 0;
        }
    }

    /// Scalars compared leaf against leaf in plain loops over the buffers when both leaves have
    /// the same value mask (the common case of values that changed in place)
    static constexpr bool kPlainScalar = !kVec && !std::is_same<T, bool>::value;

    static bool sameMask(const Item& it)
    {
        return it.a.leaf && it.b.leaf && it.a.leaf->getValueMask() == it.b.leaf->getValueMask();
    }

    void prefetchLeaves(size_t i) const
    {
        for (const LeafT* leaf : {mItems[i].a.leaf, mItems[i].b.leaf}) {
            if (!leaf) continue;
            __builtin_prefetch(leaf);
            __builtin_prefetch(reinterpret_cast<const char*>(leaf) + 64);
        }
    }

    void prefetchValues(size_t i) const
    {
        if constexpr (kPlainScalar) {
            for (const LeafT* leaf : {mItems[i].a.leaf, mItems[i].b.leaf}) {
                if (!leaf || leaf->buffer().isOutOfCore()) continue;
                const char* p = reinterpret_cast<const char*>(leaf->buffer().data());
                for (int k = 0; k < 4; ++k) __builtin_prefetch(p + 64 * k);
            }
        }
    }

    void compareItem(size_t i, Acc& acc)
    {
        const Item& it = mItems[i];
        if (it.a.leaf && it.b.leaf && identicalLeaves(*it.a.leaf, *it.b.leaf)) {
            identical(*it.a.leaf, acc);
            return;
        }
        Out* out = &mOut[i];
        if (!it.a.leaf != !it.b.leaf && !(it.a.leaf ? it.b.on : it.a.on)) {
            oneSided(it, acc, out);
            return;
        }
        if constexpr (kPlainScalar) {
            if (sameMask(it)) {
                sameTopology(it, acc, out);
                return;
            }
        }
        for (Index n = 0; n < LeafT::SIZE; ++n) voxel(it, n, acc, out);
    }

    /// A leaf facing an inactive tile (or nothing: the background) on the other side: its active
    /// voxels are onlyA (onlyB) by popcount, its mask is the output mask leaf; d, in offset
    /// order, as voxel() gives it.
    void oneSided(const Item& it, Acc& acc, Out* out) const
    {
        const bool inA = it.a.leaf != nullptr;
        const LeafT& leaf = inA ? *it.a.leaf : *it.b.leaf;
        const T tile = inA ? it.b.tile : it.a.tile;
        const LeafMask& mask = leaf.getValueMask();
        const uint64_t count = mask.countOn();
        (inA ? acc.onlyA : acc.onlyB) += count;
        forEachOn(!mask, [&](Index n) { acc.inactiveDiffers += !sameValue(T(leaf.getValue(n)), tile); });
        forEachOn(mask, [&](Index n) {
            const T v = T(leaf.getValue(n));
            const D dv = inA ? D(toDiff(tile) - toDiff(v)) : D(toDiff(v) - toDiff(tile));
            const double ad = magnitude(dv);
            addUnion(acc, dv, ad, 1, it.origin + LeafT::offsetToLocalCoord(n));
            acc.value(valueOf(v));
            if (ad != 0.0) {
                ++acc.nonZero;
                leafFor(out->diff, it.origin)->setValueOn(n, diffValue(dv));
            }
        });
        if (mGrids && count > 0) {
            MaskLeaf* m = new MaskLeaf(it.origin, false, false);
            m->setValueMask(mask);
            (inA ? out->onlyA : out->onlyB) = m;
        }
    }

    /// A leaf pair equal in mask and values: every active voxel is in `both` with d = 0
    void identical(const LeafT& leaf, Acc& acc) const
    {
        ++acc.leavesIdentical;
        const auto& mask = leaf.getValueMask();
        const uint64_t count = mask.countOn();
        if (count == 0) return;
        const Coord first = leaf.origin() + LeafT::offsetToLocalCoord(mask.findFirstOn());
        acc.both += count;
        addUnion(acc, D(0.0), 0.0, count, first);
        if constexpr (kPlainScalar) {
            const T* v = leaf.buffer().data();
            double lo = 0.0, hi = 0.0;
            if (activeRange(v, mask, lo, hi)) {
                acc.value(lo);
                acc.value(hi);
            }
            if (mLevelSet) {
                uint64_t nearSurface = 0;
                Coord firstSurface{0};
                forEachOn(mask, [&](Index n) {
                    if (std::abs(double(v[n])) <= mVoxel && nearSurface++ == 0) {
                        firstSurface = leaf.origin() + LeafT::offsetToLocalCoord(n);
                    }
                });
                acc.sdf.addN(0.0, count, first);
                acc.surface.addN(0.0, nearSurface, firstSurface);
            }
            return;
        }
        uint64_t nonZeroVectors = 0, nearSurface = 0;
        Coord firstSurface{0};
        auto visit = [&](Index n) {
            const T v = T(leaf.getValue(n));
            const double x = valueOf(v);
            acc.value(x);
            if constexpr (kVec) {
                nonZeroVectors += x > 0.0;
            } else if (mLevelSet) {
                if (std::abs(x) <= mVoxel) {
                    if (nearSurface++ == 0) firstSurface = leaf.origin() + LeafT::offsetToLocalCoord(n);
                }
            }
        };
        if (mask.isOn()) {
            for (Index n = 0; n < LeafT::SIZE; ++n) visit(n);
        } else {
            for (auto on = mask.beginOn(); on; ++on) visit(on.pos());
        }
        if constexpr (kVec) acc.angle.addN(0.0, nonZeroVectors, first);
        if (mLevelSet) {
            acc.sdf.addN(0.0, count, first);
            acc.surface.addN(0.0, nearSurface, firstSurface);
        }
    }

    /// A leaf pair with equal value masks and scalar values: the per-voxel numbers in lanes
    /// (leafNums), then the sums in offset order. The same numbers as voxel() for every voxel
    /// but for the order of the sums within the leaf.
    void sameTopology(const Item& it, Acc& acc, Out* out) const
    {
        constexpr Index N = LeafT::SIZE;
        const T* pa = it.a.leaf->buffer().data();
        const T* pb = it.b.leaf->buffer().data();
        const LeafMask& mask = it.a.leaf->getValueMask();
        LeafNums nums;
        leafNums(pa, pb, mask, mOpt.absTol, mOpt.relTol, mLevelSet ? mVoxel : -1.0, nums);
        acc.inactiveDiffers += nums.inactiveDiffers;
        const uint64_t count = mask.countOn();
        if (count == 0) return;
        acc.value(nums.lo);
        acc.value(nums.hi);
        acc.both += count;

        // The sums in offset order; a d of +-0 adds nothing (a sum from +0 is never -0)
        const double* d = nums.d;
        const double* ad = nums.ad;
        const uint64_t nonZero = nums.nonZero.countOn();
        Moments m;
        if (nonZero == N) {
            for (Index n = 0; n < N; ++n) {
                m.sum += d[n];
                m.sumAbs += ad[n];
                m.sumSq += d[n] * d[n];
            }
        } else {
            forEachOn(nums.nonZero, [&](Index n) {
                m.sum += d[n];
                m.sumAbs += ad[n];
                m.sumSq += d[n] * d[n];
            });
        }
        m.n = count;
        m.maxAbs = nums.maxAbs;
        m.maxIjk = it.origin + LeafT::offsetToLocalCoord(firstOf(mask, ad, nums.maxAbs));
        acc.d.join(m);
        acc.nonZero += nonZero;
        for (size_t t = 0; t < mOpt.thresholds.size(); ++t) {
            const double thr = mOpt.thresholds[t];
            uint64_t above = 0; // ad is 0 where inactive (a threshold is >= 0: DiffGateOptions::gates checks it)
            for (Index n = 0; n < N; ++n) above += ad[n] > thr;
            acc.above[t] += above;
        }
        acc.valueDiffers += nums.differs.countOn();
        if (mLevelSet) {
            Moments sdf = m;
            sdf.sum /= mVoxel;
            sdf.sumAbs /= mVoxel;
            sdf.sumSq /= mVoxel * mVoxel;
            sdf.maxAbs /= mVoxel;
            acc.sdf.join(sdf);
            Moments surface;
            surface.n = nums.near.countOn();
            double smax = 0.0;
            forEachOn(nums.near, [&](Index n) {
                const double x = ad[n];
                surface.sum += x;
                surface.sumSq += x * x;
                smax = std::max(smax, x);
            });
            surface.sumAbs = surface.sum;
            if (surface.n > 0) {
                surface.maxAbs = smax;
                surface.maxIjk = it.origin + LeafT::offsetToLocalCoord(firstOf(nums.near, ad, smax));
                acc.surface.join(surface);
            }
        }
        if (nonZero > 0) {
            FloatLeaf* leaf = new FloatLeaf(it.origin, 0.0f, false);
            float* o = leaf->buffer().data();
            if (nonZero == N) {
                for (Index n = 0; n < N; ++n) o[n] = float(d[n]);
            } else {
                forEachOn(nums.nonZero, [&](Index n) { o[n] = float(d[n]); });
            }
            leaf->setValueMask(nums.nonZero);
            out->diff = leaf;
        }
        if (mGrids && !nums.differs.isOff()) {
            MaskLeaf* leaf = new MaskLeaf(it.origin, false, false);
            leaf->setValueMask(nums.differs);
            out->differs = leaf;
        }
    }

    template<typename LeafOut>
    static LeafOut* leafFor(LeafOut*& slot, const Coord& origin)
    {
        if (!slot) slot = new LeafOut(origin, typename LeafOut::ValueType(0), false);
        return slot;
    }

    void voxel(const Item& it, Index n, Acc& acc, Out* out) const
    {
        const bool oa = it.a.isOn(n), ob = it.b.isOn(n);
        const T va = it.a.value(n), vb = it.b.value(n);
        if (!oa && !ob) {
            if (!sameValue(va, vb)) ++acc.inactiveDiffers;
            return;
        }
        const Coord ijk = it.origin + LeafT::offsetToLocalCoord(n);
        const D dv = toDiff(vb) - toDiff(va);
        const double ad = magnitude(dv);
        addUnion(acc, dv, ad, 1, ijk);
        if (oa) acc.value(valueOf(va));
        if (ob) acc.value(valueOf(vb));
        if (oa && ob) {
            ++acc.both;
            if (beyondTolerance(ad, va, vb)) {
                ++acc.valueDiffers;
                if (mGrids) leafFor(out->differs, it.origin)->setValueOn(n);
            }
            bothExtras(acc, va, vb, dv, ad, 1, ijk);
        } else if (oa) {
            ++acc.onlyA;
            if (mGrids) leafFor(out->onlyA, it.origin)->setValueOn(n);
        } else {
            ++acc.onlyB;
            if (mGrids) leafFor(out->onlyB, it.origin)->setValueOn(n);
        }
        if (ad != 0.0) {
            ++acc.nonZero;
            leafFor(out->diff, it.origin)->setValueOn(n, diffValue(dv));
        }
    }

    /// Adds the voxels of item @a i's difference leaf (float(d) at the voxels with d != 0) to @a h:
    /// each in the bin of its float value when that decides it, else (rarely) in the bin of |d|
    /// recomputed from both sides; NaN differences are not binned
    void binLeaf(size_t i, const Binner& bin, std::vector<uint64_t>& h) const
    {
        const FloatLeaf& leaf = *mOut[i].diff;
        const float* v = leaf.buffer().data();
        uint64_t* counts = h.data();
        auto one = [&](Index n) {
            const float f = std::abs(v[n]);
            int k;
            if (bin.quick(f, k)) {
                ++counts[k];
                return;
            }
            if (std::isnan(f)) return;
            if (!bin.fromFloat(f, k)) {
                const Item& it = mItems[i];
                k = bin(magnitude(toDiff(it.b.value(n)) - toDiff(it.a.value(n))));
            }
            ++counts[k];
        };
        const LeafMask& mask = leaf.getValueMask();
        if (mask.isOn()) {
            for (Index n = 0; n < LeafT::SIZE; ++n) one(n);
        } else {
            forEachOn(mask, one);
        }
    }

    const GridT& mA;
    const GridT& mB;
    const GridDiffOptions& mOpt;
    const bool mLevelSet;
    const double mVoxel;
    GridDiffGrids* mGrids;
    Acc mSerial;
    std::vector<Item> mItems;
    std::vector<Out> mOut;
    std::vector<std::pair<double, uint64_t>> mTileHist;
};

// ---- grid-level facts ----------------------------------------------------------------------

std::vector<MetadataDiff> metadataDiffs(const openvdb::GridBase& a, const openvdb::GridBase& b)
{
    auto skip = [](const std::string& key) {
        return key == "name" || key == openvdb::GridBase::META_GRID_CLASS || key.rfind("file_", 0) == 0;
    };
    auto text = [](const openvdb::Metadata::ConstPtr& m) {
        return m ? std::string(m->typeName()) + " " + m->str() : std::string();
    };
    std::map<std::string, std::pair<std::string, std::string>> all;
    for (auto it = a.beginMeta(); it != a.endMeta(); ++it) {
        if (!skip(it->first)) all[it->first].first = text(it->second);
    }
    for (auto it = b.beginMeta(); it != b.endMeta(); ++it) {
        if (!skip(it->first)) all[it->first].second = text(it->second);
    }
    std::vector<MetadataDiff> out;
    for (const auto& kv : all) {
        if (kv.second.first != kv.second.second) out.push_back({kv.first, kv.second.first, kv.second.second});
    }
    return out;
}

template<typename GridT>
void diffTyped(const GridT& a, const GridT& b, const GridDiffOptions& opt, GridDiffResult& r,
               GridDiffGrids* grids, PhaseClock& clock)
{
    using T = typename GridT::ValueType;
    r.backgroundA = valueString(a.background());
    r.backgroundB = valueString(b.background());
    r.backgroundDiffers = !sameValue(a.background(), b.background());
    r.isVector = IsVec<T>::value;
    r.isLevelSet = std::is_floating_point<T>::value &&
                   (a.getGridClass() == openvdb::GRID_LEVEL_SET ||
                    b.getGridClass() == openvdb::GRID_LEVEL_SET);
    if (grids) {
        grids->onlyA = openvdb::MaskGrid::create();
        grids->onlyB = openvdb::MaskGrid::create();
        grids->valueDiffers = openvdb::MaskGrid::create();
        grids->difference = openvdb::FloatGrid::create(0.0f);
        for (openvdb::GridBase* g : std::initializer_list<openvdb::GridBase*>{
                 grids->onlyA.get(), grids->onlyB.get(), grids->valueDiffers.get(),
                 grids->difference.get()}) {
            g->setTransform(a.transform().copy());
        }
    }
    clock.lap(&DiffPhaseTimes::setup);
    Differ<GridT>(a, b, opt, r.isLevelSet, grids).run(r, clock);
}

/// Call f(typed A, typed B) for the value types vdb_compare diffs; false if not one of them.
template<typename F>
bool dispatch(const openvdb::GridBase& a, const openvdb::GridBase& b, F&& f)
{
    bool done = false;
    auto one = [&](auto* tag) {
        using GridT = std::remove_pointer_t<decltype(tag)>;
        if (done || !a.isType<GridT>() || !b.isType<GridT>()) return;
        f(static_cast<const GridT&>(a), static_cast<const GridT&>(b));
        done = true;
    };
    one((openvdb::FloatGrid*)nullptr);
    one((openvdb::DoubleGrid*)nullptr);
    one((openvdb::Int32Grid*)nullptr);
    one((openvdb::Int64Grid*)nullptr);
    one((openvdb::BoolGrid*)nullptr);
    one((openvdb::MaskGrid*)nullptr);
    one((openvdb::Vec3SGrid*)nullptr);
    one((openvdb::Vec3DGrid*)nullptr);
    return done;
}

} // namespace

GridDiffResult diffGrids(const openvdb::GridBase::ConstPtr& a, const openvdb::GridBase::ConstPtr& b,
                         const GridDiffOptions& options, GridDiffGrids* grids)
{
    if (options.phases) *options.phases = DiffPhaseTimes();
    const auto start = std::chrono::steady_clock::now();
    PhaseClock clock(options.phases);
    GridDiffResult r;
    r.inA = bool(a);
    r.inB = bool(b);
    r.name = a ? a->getName() : (b ? b->getName() : std::string());
    r.nameB = b ? b->getName() : std::string();
    r.countAbove.assign(options.thresholds.size(), 0);
    r.histogram.assign(size_t(std::max(1, options.histogramBins)), 0);
    for (const auto* g : {a.get(), b.get()}) {
        if (!g) continue;
        const bool isA = g == a.get();
        (isA ? r.typeA : r.typeB) = g->valueType();
        (isA ? r.classA : r.classB) = openvdb::GridBase::gridClassToString(g->getGridClass());
        (isA ? r.voxelSizeA : r.voxelSizeB) = g->voxelSize();
    }
    // Grids not compared voxel by voxel: their own counts (a diff counts them on its walk)
    auto ownCounts = [&] {
        for (const auto* g : {a.get(), b.get()}) {
            if (!g) continue;
            (g == a.get() ? r.activeA : r.activeB) = g->activeVoxelCount();
            (g == a.get() ? r.leavesA : r.leavesB) = g->baseTree().leafCount();
        }
    };
    if (!a || !b) {
        ownCounts();
        r.note = std::string("grid only in ") + (a ? "A" : "B");
        return r;
    }
    r.transformDiffers = a->transform() != b->transform();
    r.voxelSizeB = b->voxelSize();
    r.metadata = metadataDiffs(*a, *b);
    if (r.typeA != r.typeB) {
        r.note = "value types differ (" + r.typeA + " in A, " + r.typeB + " in B): voxels not compared";
        ownCounts();
        return r;
    }
    r.compared = dispatch(*a, *b, [&](const auto& ta, const auto& tb) {
        diffTyped(ta, tb, options, r, grids, clock);
    });
    if (options.phases) {
        options.phases->total = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    if (!r.compared) {
        ownCounts();
        r.note = "value type " + r.typeA +
                 " is not compared (valid: float, double, int32, int64, bool, mask, vec3s, vec3d)";
    } else if (r.transformDiffers) {
        r.note = "transforms differ: voxels compared by index coordinate, not resampled";
    }
    return r;
}

} // namespace vdbc
