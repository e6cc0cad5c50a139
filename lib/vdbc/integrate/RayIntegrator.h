/// @file RayIntegrator.h
/// @brief The one ray integrator: reconstruct -> sample -> integrate for one ray, shared by
/// every algorithm (Kim & Pang 1997, Table 4.1).
///
/// An algorithm is three compile-time choices, made once per render (Dispatch.cpp):
///   - a sampling strategy (Sampling.h): where the samples lie along the ray;
///   - a reconstruction (Reconstruction.h): the data model around a sample position;
///   - a value mode: *data* interpolation (reconstruct the value, then classify it with the
///     transfer function) or *colour* interpolation (classify the voxels of the stencil, then
///     interpolate their RGBA; plain or opacity-weighted).
/// integrateRay<SamplingT, EvaluatorT>() then runs the whole ray loop on the concrete types:
/// no virtual call, allocation or string test per sample. The loop reads the types' traits
/// (ReconstructionTraits, the sampling traits of Sampling.h), never their names. Its pieces:
/// detail::SampleSource (evaluate a sample from the tree or, in a gap, from zeros),
/// detail::FrontToBackSink (composite and measure samples as they come),
/// detail::RegularBatches (the 8-wide batch path of regular sampling), detail::marchRegular
/// (regular sampling's runs of tree and gap samples) and detail::integrateBackToFront. Splatting (a voxel with a distance
/// function, irregular samples) has its own loop, integrateSplatRay(), over the same
/// compositing (Compositing.h).
///
/// Times: a ray is o + t * dir with |dir| = 1 in world space, so t is the world distance from
/// the eye (orthographic: from the image plane). IsRay carries the same ray in a volume's index
/// space with the *same* t (its direction is not normalised), so one t serves every space.
#pragma once

#include "vdbc/integrate/Compositing.h"
#include "vdbc/integrate/Reconstruction.h"
#include "vdbc/integrate/Sampling.h"
#include "vdbc/scene/TransferFunction.h"

#include <openvdb/openvdb.h>

#ifdef __SSE2__
#include <emmintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

namespace vdbc {

/// Data value -> RGBA through the value range and the transfer function.
struct Classifier
{
    const TransferFunction* tf = nullptr;
    float lo = 0.0f;
    float invRange = 1.0f;
    VDBC_ALWAYS_INLINE float normalise(float value) const { return (value - lo) * invRange; }
    VDBC_ALWAYS_INLINE Rgba operator()(float value) const { return (*tf)(normalise(value)); }
    /// operator() of eight values, in SIMD (TransferFunction::classify8); false: not done.
    bool batch(const float* values, Rgba* out, float* opacities = nullptr) const
    {
        return tf->classify8(values, lo, invRange, out, opacities);
    }
};

enum class ValueMode {
    Data,        ///< reconstruct the data value, then classify it
    Color,       ///< classify the stencil's voxels, interpolate r, g, b, a independently
    ColorWeighted///< classify, then interpolate a and a*rgb (opacity-weighted colour)
};

/// Evaluates a sample: the data value and the classified colour at an index-space position.
template<class ReconT, ValueMode Mode>
struct Evaluator
{
    using Recon = ReconT;
    static constexpr ValueMode kMode = Mode;

    template<class AccT>
    VDBC_ALWAYS_INLINE static void eval(const AccT& acc, const Vec3d& isPos, const Classifier& classify,
                     float& value, Rgba& c)
    {
        if constexpr (Mode == ValueMode::Data) {
            value = ReconT::sample(acc, isPos);
            c = classify(value);
        } else {
            // Classify every voxel of the stencil and interpolate the colours with the
            // reconstruction's weights; the data value uses the same weights
            double v = 0.0, r = 0.0, g = 0.0, b = 0.0, a = 0.0;
            // A stencil of the cell's eight voxels: them in one fetch (the same values)
            [[maybe_unused]] float cell[2][2][2];
            [[maybe_unused]] Coord base;
            if constexpr (ReconT::kCellStencil) {
                base = detail::floorCoord(isPos);
                detail::fetchCell(acc, base, cell);
            }
            ReconT::stencil(isPos, [&](const openvdb::Coord& ijk, double w) {
                float x;
                if constexpr (ReconT::kCellStencil) {
                    x = cell[ijk[0] - base[0]][ijk[1] - base[1]][ijk[2] - base[2]];
                } else {
                    x = acc.getValue(ijk);
                }
                const Rgba k = classify(x);
                v += w * double(x);
                a += w * double(k.a);
                const double wc = Mode == ValueMode::ColorWeighted ? w * double(k.a) : w;
                r += wc * double(k.r);
                g += wc * double(k.g);
                b += wc * double(k.b);
            });
            if constexpr (Mode == ValueMode::ColorWeighted) {
                // Divide the opacity-weighted colour by the interpolated opacity (where it is 0
                // the colour does not contribute; keep 0)
                const double inv = a > 0.0 ? 1.0 / a : 0.0;
                r *= inv;
                g *= inv;
                b *= inv;
            }
            // Higher-order weights can overshoot: keep colour and opacity inside [0, 1]
            auto clamp01 = [](double x) { return float(std::min(std::max(x, 0.0), 1.0)); };
            value = float(v);
            c = Rgba{clamp01(r), clamp01(g), clamp01(b), clamp01(a)};
        }
    }
};

namespace detail {
/// Accessors that can prefetch a cell of the tree (BrickAccessor over a LeafCacheAccessor).
template<class AccT, class = void>
struct HasCellPrefetch : std::false_type
{
};
template<class AccT>
struct HasCellPrefetch<AccT, std::void_t<decltype(std::declval<const AccT&>().readsLeafAt(
                                 std::declval<Coord>()))>> : std::true_type
{
};
} // namespace detail

/// The running minimum and maximum of a ray's sample values, exactly what std::min and
/// std::max give taken one sample at a time in order (of equal values, such as 0 and -0, the
/// first; a NaN never). Full batches of 8 values without a NaN or a -0 go into per-lane
/// accumulators (SSE2) instead: among them equal values have the same bits, so the lanes'
/// order cannot change the result. The accumulators are folded in, as later samples than
/// the running values, before any other value is added and at the end.
class ValueRange
{
public:
    VDBC_ALWAYS_INLINE void add(float v)
    {
        flush();
        mLo = std::min(mLo, v);
        mHi = std::max(mHi, v);
    }
    VDBC_ALWAYS_INLINE void add(const float* v, int n)
    {
#ifdef __SSE2__
        if (n == 8) {
            const __m128 a = _mm_loadu_ps(v), b = _mm_loadu_ps(v + 4), zero = _mm_setzero_ps();
            // A NaN in either half (unordered lanes) or a -0 (equal to 0, sign bit set)
            const int odd = _mm_movemask_ps(_mm_or_ps(_mm_cmpunord_ps(a, b),
                                                      _mm_and_ps(_mm_cmpeq_ps(a, zero), a))) |
                            _mm_movemask_ps(_mm_and_ps(_mm_cmpeq_ps(b, zero), b));
            if (!odd) {
                if (!mPending) {
                    mLanesLo = _mm_min_ps(a, b);
                    mLanesHi = _mm_max_ps(a, b);
                    mPending = true;
                } else {
                    mLanesLo = _mm_min_ps(mLanesLo, _mm_min_ps(a, b));
                    mLanesHi = _mm_max_ps(mLanesHi, _mm_max_ps(a, b));
                }
                return;
            }
        }
#endif
        for (int j = 0; j < n; ++j) add(v[j]);
    }
    VDBC_ALWAYS_INLINE float lo()
    {
        flush();
        return mLo;
    }
    VDBC_ALWAYS_INLINE float hi()
    {
        flush();
        return mHi;
    }

private:
    VDBC_ALWAYS_INLINE void flush()
    {
#ifdef __SSE2__
        if (!mPending) return;
        mPending = false;
        __m128 l = _mm_min_ps(mLanesLo, _mm_movehl_ps(mLanesLo, mLanesLo));
        l = _mm_min_ss(l, _mm_shuffle_ps(l, l, 1));
        __m128 h = _mm_max_ps(mLanesHi, _mm_movehl_ps(mLanesHi, mLanesHi));
        h = _mm_max_ss(h, _mm_shuffle_ps(h, h, 1));
        mLo = std::min(mLo, _mm_cvtss_f32(l));
        mHi = std::max(mHi, _mm_cvtss_f32(h));
#endif
    }

    float mLo = std::numeric_limits<float>::infinity();
    float mHi = -std::numeric_limits<float>::infinity();
#ifdef __SSE2__
    __m128 mLanesLo = _mm_setzero_ps(), mLanesHi = _mm_setzero_ps();
    bool mPending = false;
#endif
};

/// A stand-in accessor for samples inside a gap of GapList: every voxel there is 0, so
/// reconstructing from it gives exactly what the tree would give, without touching the tree.
struct ZeroAccessor
{
    using ValueType = float;
    float getValue(const openvdb::Coord&) const { return 0.0f; }
};

namespace detail {

/// What a sample evaluates from, per ray: the accessor, or, inside a gap of zeros, zeros.
/// evaluate(t, isPos): the sample at ray time t (world), position isPos (index space); in a gap
/// of zeros (GapList::zeros(), the time outside every span by more than gapTol) it reads
/// ZeroAccessor (the same value and colour, without the tree). Queries in increasing t.
template<class EvaluatorT, class AccT>
struct SampleSource
{
    const IsRay& ray;
    const AccT& acc;
    const Classifier& classify;
    GapList* gaps;       ///< the ray's gaps, or null (no skipping)
    double gapTol;       ///< ray-time tolerance of gap membership: 1e-9 voxels along the ray

    VDBC_ALWAYS_INLINE void evaluate(double t, const Vec3d& isPos, float& v, Rgba& c) const
    {
        if (gaps && gaps->zeros() && gaps->inGap(t, gapTol)) {
            EvaluatorT::eval(ZeroAccessor{}, isPos, classify, v, c);
        } else {
            EvaluatorT::eval(acc, isPos, classify, v, c);
        }
    }
    /// A sample known to lie in a gap (a gap run of marchSpans): zeros, or, in a gap of
    /// TF-transparent values, the tree.
    VDBC_ALWAYS_INLINE void evaluateInGap(double t, float& v, Rgba& c) const
    {
        if (gaps->zeros()) {
            EvaluatorT::eval(ZeroAccessor{}, ray.pos(t), classify, v, c);
        } else {
            EvaluatorT::eval(acc, ray.pos(t), classify, v, c);
        }
    }
};

/// Front-to-back compositing of one ray's samples as they come, in order: the image and the
/// thresholds (RayAccumulator, stopping at the stop opacity), the value range and, if asked
/// for, the record of every sample taken. take() and takeBatch() return false once later
/// samples cannot change anything (the ray stops).
struct FrontToBackSink
{
    RayAccumulator accum;
    ValueRange& range;
    const IntegratorSettings& s;
    std::vector<RaySample>* record;

    FrontToBackSink(const IntegratorSettings& settings, RayRecord& rec, double t0,
                    ValueRange& valueRange, std::vector<RaySample>* samples)
        : accum(settings, rec, t0, settings.trackThresholds, settings.stopOpacity)
        , range(valueRange)
        , s(settings)
        , record(samples)
    {
    }

    /// One evaluated sample at ray time t: value v, colour c.
    VDBC_ALWAYS_INLINE bool take(double t, float v, const Rgba& c)
    {
        if (s.valueRange) range.add(v);
        const bool more = accum.addPoint(t, c);
        if (record) record->push_back(RaySample{t, v, c, 0.0, accum.opacity()});
        return more;
    }
    /// Samples ts[0 .. n - 1] in order (eight of each array readable, lanes past n repeating
    /// sample n - 1; as[] the opacities when @a simdColours), no record kept: all transparent
    /// after a transparent sample, only counted (RayAccumulator::addTransparentRun); else
    /// their segments' opacities in SIMD and composited at once (RayAccumulator::nextSegments8,
    /// addPoints) where that runs; else one by one through take(). The same result every way.
    VDBC_ALWAYS_INLINE bool takeBatch(const double* ts, const float* vs, const Rgba* cs,
                                      const float* as, int n, bool simdColours)
    {
        // Transparent samples after a transparent one add nothing but their count and the
        // last sample (RayAccumulator::addTransparentRun; their values still enter the range)
        if (!record && accum.lastTransparent() && transparent(cs, as, n, simdColours)) {
            if (s.valueRange) range.add(vs, n);
            accum.addTransparentRun(uint32_t(n), ts[n - 1], cs[n - 1]);
            return true;
        }
        SegmentOpacity pre[8];
        if (simdColours && !record && accum.nextSegments8(ts, as, n, pre)) {
            bool more;
            const int taken = accum.addPoints(ts, cs, pre, n, more);
            if (s.valueRange) range.add(vs, taken);
            return more;
        }
        for (int j = 0; j < n; ++j) {
            if (!take(ts[j], vs[j], cs[j])) return false;
        }
        return true;
    }

private:
    /// Every sample of the batch has opacity 0 (as[] holds eight opacities when @a simd)
    static VDBC_ALWAYS_INLINE bool transparent(const Rgba* cs, const float* as, int n, bool simd)
    {
#ifdef __SSE2__
        if (simd) {
            const __m128 zero = _mm_setzero_ps();
            const __m128 any = _mm_or_ps(_mm_cmpneq_ps(_mm_loadu_ps(as), zero),
                                         _mm_cmpneq_ps(_mm_loadu_ps(as + 4), zero));
            // lanes past n repeat the last sample (RegularBatches)
            return _mm_movemask_ps(any) == 0;
        }
#endif
        for (int j = 0; j < n; ++j) {
            if (cs[j].a != 0.0f) return false;
        }
        return true;
    }
};

/// The 8-wide batch path of regular sampling: the samples of a tree run (between two gaps, or
/// the whole ray without skipping) evaluated eight at a time, one batch ahead of the
/// compositing, so that the next batch's reads and arithmetic overlap this one's (serial)
/// compositing. A batch's positions, values and colours do not depend on each other, so they
/// are evaluated together: values by the reconstruction's sample8() in SIMD where it has one
/// (ReconstructionTraits::kBatch8) and it runs, else one by one; colours by the transfer
/// function in SIMD where it allows (Classifier::batch), else one by one; then the
/// compositing takes them in order (FrontToBackSink::takeBatch). A ray that stops evaluates
/// up to 2 kBatch - 1 samples it does not take; what it takes, and so every output, is the
/// same as sample by sample.
template<class EvaluatorT, class AccT>
class RegularBatches
{
public:
    static constexpr int kBatch = 8;
    using Recon = typename EvaluatorT::Recon;

    RegularBatches(const IsRay& ray, const AccT& acc, const Classifier& classify, bool simd)
        : mRay(ray), mAcc(acc), mClassify(classify), mSimd(simd)
    {
    }

    /// Composite samples kFirst .. kLast (kFirst <= kLast) of a regular run, sample k at ray
    /// time base + k dt (world), position ray.pos(t), into @a sink; false once the ray stops.
    VDBC_ALWAYS_INLINE bool run(uint64_t kFirst, uint64_t kLast, double base, double dt,
                                FrontToBackSink& sink)
    {
        mInLeaves = true;
        Batch batches[2];
        evaluate(batches[0], kFirst, kLast, base, dt);
        int cur = 0;
        for (uint64_t k = kFirst; k <= kLast; k += kBatch, cur ^= 1) {
            const Batch& b = batches[cur];
            if (k + kBatch <= kLast) evaluate(batches[cur ^ 1], k + kBatch, kLast, base, dt);
            if (!sink.takeBatch(b.ts, b.vs, b.cs, b.as, b.n, b.simdColours)) return false;
        }
        return true;
    }

private:
    struct Batch
    {
        // Every lane is written before it is read: the colours are not zeroed at each run
        // (Rgba's default initialisation cost a rep stos per run)
        Batch() {}
        double ts[kBatch];
        float vs[kBatch];
        union { Rgba cs[kBatch]; };
        float as[kBatch]; ///< cs[j].a, where classified in SIMD
        int n = 0;
        bool simdColours = false; ///< classified in SIMD (as[] holds the opacities)
    };

    /// Batches of a kBatch8 reconstruction read from the tree's leaves one by one prefetch the
    /// next batch's cells (detail::prefetchNextBatch; its SIMD batches do in sample8)
    static constexpr bool kPrefetch = Recon::kBatch8 && HasCellPrefetch<AccT>::value;

    /// The batch of samples k .. min(k + kBatch, kLast + 1) - 1: times, values, colours.
    VDBC_ALWAYS_INLINE void evaluate(Batch& b, uint64_t k, uint64_t kLast, double base, double dt)
    {
        const int n = b.n = int(std::min(uint64_t(kBatch), kLast - k + 1));
        b.simdColours = false;
        double* ts = b.ts;
        float* vs = b.vs;
        if constexpr (EvaluatorT::kMode == ValueMode::Data) {
            // Reconstruct the batch, then classify it (EvaluatorT::eval in two passes: the
            // same values and colours)
            bool simd = false;
            if constexpr (Recon::kBatch8) {
                simd = Recon::sample8(mAcc, mRay.eye, mRay.dir, base, k, dt, n, kLast, ts, vs);
            }
            if (!simd) {
                if constexpr (kPrefetch) {
                    if (mInLeaves) prefetchNextBatch(mAcc, mRay.eye, mRay.dir, base, k, dt, kLast);
                }
                for (int j = 0; j < n; ++j) {
                    ts[j] = base + double(k + uint64_t(j)) * dt;
                    vs[j] = Recon::sample(mAcc, mRay.pos(ts[j]));
                }
                if constexpr (kPrefetch) {
                    mInLeaves = mAcc.readsLeafAt(floorCoord(mRay.pos(ts[n - 1])));
                }
            }
            // A short batch's unused lanes repeat its last sample (classify8 reads eight)
            for (int j = n; j < kBatch; ++j) {
                ts[j] = ts[n - 1];
                vs[j] = vs[n - 1];
            }
            b.simdColours = mSimd && mClassify.batch(vs, b.cs, b.as);
            if (!b.simdColours) {
                for (int j = 0; j < n; ++j) b.cs[j] = mClassify(vs[j]);
            }
        } else {
            for (int j = 0; j < n; ++j) {
                ts[j] = base + double(k + uint64_t(j)) * dt;
                EvaluatorT::eval(mAcc, mRay.pos(ts[j]), mClassify, vs[j], b.cs[j]);
            }
        }
    }

    const IsRay& mRay;
    const AccT& mAcc;
    const Classifier& mClassify;
    bool mSimd;            ///< IntegratorSettings::simd
    bool mInLeaves = true; ///< the last batch read one by one ended in a leaf of the tree
};

/// Front to back, regular sampling (SamplingT::kRegular): the runs of marchSpans. A tree run
/// goes through RegularBatches. A gap run's first sample closes the previous segment; if it
/// is transparent, the rest add nothing but their count (RayAccumulator::addTransparentRun)
/// and only the last is evaluated (its colour enters the next segment). The exit sample is
/// evaluated where it lies (tree, or zeros in a gap of zeros).
template<class SamplingT, class EvaluatorT, class AccT>
VDBC_ALWAYS_INLINE void marchRegular(const SampleSource<EvaluatorT, AccT>& src, double t0,
                                     double t1, const SamplingT& sampling,
                                     const IntegratorSettings& s, FrontToBackSink& sink)
{
    RegularBatches<EvaluatorT, AccT> batches(src.ray, src.acc, src.classify, s.simd);
    auto treeRun = [&](uint64_t kFirst, uint64_t kLast, double base, double dt) {
        return batches.run(kFirst, kLast, base, dt, sink);
    };
    auto gapRun = [&](uint64_t kFirst, uint64_t kLast, double base, double dt) {
        const double tFirst = base + double(kFirst) * dt;
        float v;
        Rgba c;
        src.evaluateInGap(tFirst, v, c);
        bool more = sink.take(tFirst, v, c);
        if (!more || kLast == kFirst) return more;
        if (c.a == 0.0f && !sink.record) {
            const double tLast = base + double(kLast) * dt;
            src.evaluateInGap(tLast, v, c);
            sink.accum.addTransparentRun(uint32_t(kLast - kFirst), tLast, c);
            return true;
        }
        for (uint64_t k = kFirst + 1; k <= kLast && more; ++k) {
            const double t = base + double(k) * dt;
            src.evaluateInGap(t, v, c);
            more = sink.take(t, v, c);
        }
        return more;
    };
    auto visitExit = [&](double t, const Vec3d& isPos) {
        float v;
        Rgba c;
        src.evaluate(t, isPos, v, c);
        return sink.take(t, v, c);
    };
    sampling.marchSpans(src.ray, t0, t1, src.gaps, src.gapTol, treeRun, gapRun, visitExit);
}

/// Back to front: the whole ray [t0, t1] is sampled into @a buffer first; the image is still
/// composited front to back (the same result), the thresholds accumulate from the exit t1
/// towards the eye. Fills rec's colour, thresholds and nSamples, the value range, @a record.
template<class SamplingT, class EvaluatorT, class AccT>
void integrateBackToFront(const SampleSource<EvaluatorT, AccT>& src, double t0, double t1,
                          const SamplingT& sampling, const IntegratorSettings& s,
                          ValueRange& range, std::vector<RaySample>& buffer,
                          std::vector<RaySample>* record, RayRecord& rec)
{
    buffer.clear();
    sampling.march(src.ray, t0, t1, [&](double t, const Vec3d& isPos) {
        float v;
        Rgba c;
        src.evaluate(t, isPos, v, c);
        if (s.valueRange) range.add(v);
        buffer.push_back(RaySample{t, v, c, 0.0, 0.0f});
        return true;
    });
    RayAccumulator image(s, rec, t0, false, 2.0);
    for (RaySample& x : buffer) {
        image.addPoint(x.t, x.c);
        x.accum = image.opacity();
    }
    image.finishImage();
    if (s.trackThresholds) {
        RayAccumulator back(s, rec, t1, true, 2.0);
        for (auto it = buffer.rbegin(); it != buffer.rend(); ++it) back.addPoint(it->t, it->c);
    }
    rec.nSamples = uint32_t(buffer.size());
    if (record) record->assign(buffer.begin(), buffer.end());
}

} // namespace detail

/// Integrate one ray already clipped to [t0, t1] (t0 <= t1; ray times = world distances) in a
/// volume's index space, into @a rec: hit, entry t0, exit t1, colour, thresholds, nSamples
/// and (IntegratorSettings::valueRange, at least one sample) the value range.
/// Front to back, samples stream through sample, classify, composite and measure in one pass
/// and stop at the stop opacity (regular sampling: detail::marchRegular; any other:
/// SamplingT::march, sample by sample); back to front, detail::integrateBackToFront.
/// @param buffer per-thread scratch (back to front), reused, never shrunk
/// @param record if not null, receives every sample taken (with its accumulated opacity)
/// @param gaps if not null, the ray's gaps (empty-space skipping): gaps of zeros are
///        evaluated on ZeroAccessor, gaps of TF-transparent values (GapList::zeros() false,
///        regular sampling only) on the tree; regular runs of transparent samples in a gap are
///        counted, only their first and last sample evaluated
template<class SamplingT, class EvaluatorT, class AccT>
void integrateRay(const IsRay& ray, double t0, double t1, const SamplingT& sampling,
                  const AccT& acc, const Classifier& classify, const IntegratorSettings& s,
                  std::vector<RaySample>& buffer, std::vector<RaySample>* record, RayRecord& rec,
                  GapList* gaps = nullptr)
{
    rec.hit = true;
    rec.entry = t0;
    rec.exit = t1;
    ValueRange range;
    if (record) record->clear();
    if (gaps) gaps->rewind();
    const detail::SampleSource<EvaluatorT, AccT> src{ray, acc, classify, gaps,
                                                     1e-9 / ray.dir.length()};
    if (s.direction == Direction::FrontToBack) {
        detail::FrontToBackSink sink(s, rec, t0, range, record);
        if constexpr (SamplingT::kRegular) {
            detail::marchRegular(src, t0, t1, sampling, s, sink);
        } else {
            sampling.march(ray, t0, t1, [&](double t, const Vec3d& isPos) VDBC_INLINE_LAMBDA {
                float v;
                Rgba c;
                src.evaluate(t, isPos, v, c);
                return sink.take(t, v, c);
            });
        }
        sink.accum.finishImage();
        rec.nSamples = sink.accum.count();
    } else {
        detail::integrateBackToFront(src, t0, t1, sampling, s, range, buffer, record, rec);
    }
    if (rec.nSamples > 0 && s.valueRange) {
        rec.minValue = range.lo();
        rec.maxValue = range.hi();
    }
}

// ------------------------------------------------------------------------------------------
// Splatting

/// The voxel kernel of splatting: a Gaussian of standard deviation sigma, truncated at
/// `radius` and shifted down so that it reaches 0 there (continuous):
/// k(r) = exp(-r^2 / (2 sigma^2)) - exp(-R^2 / (2 sigma^2)) for r < R, else 0 (index units).
struct SplatKernel
{
    double radius = 2.0;
    double sigma = 0.8;

    double value(double r) const
    {
        if (!(r < radius)) return 0.0;
        return std::exp(-r * r / (2.0 * sigma * sigma)) -
               std::exp(-radius * radius / (2.0 * sigma * sigma));
    }
    /// The footprint: the kernel's integral along a line at distance @a r from the centre,
    /// sigma sqrt(2 pi) exp(-r^2 / 2 sigma^2) erf(l / (sigma sqrt 2)) - 2 l exp(-R^2 / 2 sigma^2),
    /// l = sqrt(R^2 - r^2) the half-chord.
    double footprint(double r) const
    {
        if (!(r < radius)) return 0.0;
        const double l = std::sqrt(radius * radius - r * r);
        return sigma * std::sqrt(2.0 * M_PI) * std::exp(-r * r / (2.0 * sigma * sigma)) *
                   std::erf(l / (sigma * std::sqrt(2.0))) -
               2.0 * l * std::exp(-radius * radius / (2.0 * sigma * sigma));
    }
};

/// Splatting as a ray integral: one sample per voxel of the domain whose kernel the ray
/// crosses (distance from the voxel centre to the ray < radius), at the ray's point of
/// closest approach to the voxel (clamped into [t0, t1]), ordered by depth (ties in voxel
/// order), each a slab of the voxel's classified colour (colour interpolation by the kernel)
/// whose length is the kernel's footprint on the ray. Footprints are normalised per ray so
/// that they sum to the ray's length in the domain: then a constant volume renders exactly
/// like the other algorithms (the footprints of all voxels near a line are a partition of its
/// length, up to the Gaussian's small partition-of-unity ripple, which the normalisation
/// removes).
template<class AccT>
void integrateSplatRay(const IsRay& ray, double t0, double t1, const SplatKernel& kernel,
                       const openvdb::CoordBBox& domain, const AccT& acc,
                       const Classifier& classify, const IntegratorSettings& s,
                       std::vector<RaySample>& buffer, std::vector<RaySample>* record,
                       RayRecord& rec)
{
    rec.hit = true;
    rec.entry = t0;
    rec.exit = t1;
    if (record) record->clear();
    buffer.clear();
    const double dirLen = ray.dir.length();
    const Vec3d dHat = ray.dir / dirLen;

    // Walk the slices of the axis most parallel to the ray; in each, the voxels near the
    // ray's crossing point lie within R / |dHat_a| along the two other axes
    int a = 0;
    for (int i = 1; i < 3; ++i) {
        if (std::abs(dHat[i]) > std::abs(dHat[a])) a = i;
    }
    const int ua = (a + 1) % 3, va = (a + 2) % 3;
    const double h = kernel.radius / std::abs(dHat[a]);
    const double r2 = kernel.radius * kernel.radius;
    double weightSum = 0.0;
    for (int k = domain.min()[a]; k <= domain.max()[a]; ++k) {
        const double tk = (double(k) - ray.eye[a]) / ray.dir[a];
        const Vec3d p = ray.pos(tk);
        const int iLo = std::max(domain.min()[ua], int(std::ceil(p[ua] - h)));
        const int iHi = std::min(domain.max()[ua], int(std::floor(p[ua] + h)));
        const int jLo = std::max(domain.min()[va], int(std::ceil(p[va] - h)));
        const int jHi = std::min(domain.max()[va], int(std::floor(p[va] + h)));
        for (int j = jLo; j <= jHi; ++j) {
            for (int i = iLo; i <= iHi; ++i) {
                openvdb::Coord ijk;
                ijk[a] = k;
                ijk[ua] = i;
                ijk[va] = j;
                const Vec3d w = ijk.asVec3d() - ray.eye;
                const double along = w.dot(dHat);
                const double dist2 = std::max(w.lengthSqr() - along * along, 0.0);
                if (!(dist2 < r2)) continue;
                const double f = kernel.footprint(std::sqrt(dist2));
                if (!(f > 0.0)) continue;
                weightSum += f;
                const double tv = std::min(std::max(along / dirLen, t0), t1);
                const float v = acc.getValue(ijk);
                // The depth order uses voxel offsets from the domain's corner, small integers
                // whatever the eye's position, so it does not depend on rounding far from the
                // origin; equal keys keep the (deterministic) visiting order
                const double key = (ijk - domain.min()).asVec3d().dot(dHat);
                buffer.push_back(RaySample{tv, v, Rgba{}, f, 0.0f, key});
            }
        }
    }
    std::stable_sort(buffer.begin(), buffer.end(),
                     [](const RaySample& x, const RaySample& y) { return x.key < y.key; });

    // Normalise the footprints to the ray's length in the domain (world units), classify
    const double scale = weightSum > 0.0 ? (t1 - t0) / weightSum : 0.0;
    for (RaySample& x : buffer) {
        x.width *= scale;
        x.c = classify(x.value);
    }

    // Composite the slabs in depth order, laid end to end over [t0, t1] (their normalised
    // lengths add up to t1 - t0): slab i covers [t0 + W_<i, t0 + W_<=i]. Thresholds are
    // located in that layout, front to back (stopping early) or back to front
    const bool ftb = s.direction == Direction::FrontToBack;
    RayAccumulator image(s, rec, t0, ftb && s.trackThresholds, ftb ? s.stopOpacity : 2.0);
    uint32_t used = 0;
    float vMin = std::numeric_limits<float>::infinity();
    float vMax = -std::numeric_limits<float>::infinity();
    double begin = t0;
    for (RaySample& x : buffer) {
        ++used;
        if (s.valueRange) {
            vMin = std::min(vMin, x.value);
            vMax = std::max(vMax, x.value);
        }
        const bool more = image.addSlab(begin, begin + x.width, x.c);
        begin += x.width;
        x.accum = image.opacity();
        if (!more) break;
    }
    image.finishImage();
    buffer.resize(used);
    if (!ftb) {
        RayAccumulator back(s, rec, t1, s.trackThresholds, 2.0);
        double end = t1;
        for (auto it = buffer.rbegin(); it != buffer.rend(); ++it) {
            back.addSlab(end, end - it->width, it->c);
            end -= it->width;
        }
    }
    rec.nSamples = used;
    if (used > 0 && s.valueRange) {
        rec.minValue = vMin;
        rec.maxValue = vMax;
    }
    if (record) record->assign(buffer.begin(), buffer.end());
}

} // namespace vdbc
