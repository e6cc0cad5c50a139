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
/// no virtual call, allocation or string test per sample. Splatting (a voxel with a distance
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
            // Trilinear: the cell's eight values in one fetch (the same values)
            [[maybe_unused]] float cell[2][2][2];
            [[maybe_unused]] Coord base;
            if constexpr (std::is_same_v<ReconT, TrilinearRecon>) {
                base = detail::floorCoord(isPos);
                detail::fetchCell(acc, base, cell);
            }
            ReconT::stencil(isPos, [&](const openvdb::Coord& ijk, double w) {
                float x;
                if constexpr (std::is_same_v<ReconT, TrilinearRecon>) {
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
/// Accessors that sample a batch of regular trilinear positions themselves (BrickAccessor).
template<class AccT, class = void>
struct HasTrilinearRun : std::false_type
{
};
template<class AccT>
struct HasTrilinearRun<AccT, std::void_t<decltype(std::declval<const AccT&>().trilinearRun(
                                 std::declval<Vec3d>(), std::declval<Vec3d>(), 0.0, uint64_t(0),
                                 0.0, 0, std::declval<double*>(), std::declval<float*>()))>>
    : std::true_type
{
};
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

/// Integrate one ray already clipped to [t0, t1] (t0 <= t1) in a volume's index space.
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
    // Gap membership tolerance: 1e-9 voxels along the ray
    const double gapTol = 1e-9 / ray.dir.length();
    if (gaps) gaps->rewind();

    // Evaluate one sample, from the tree or, inside a gap, from zeros
    auto evaluate = [&](double t, const Vec3d& isPos, float& v, Rgba& c) VDBC_INLINE_LAMBDA {
        if (gaps && gaps->zeros() && gaps->inGap(t, gapTol)) {
            EvaluatorT::eval(ZeroAccessor{}, isPos, classify, v, c);
        } else {
            EvaluatorT::eval(acc, isPos, classify, v, c);
        }
    };

    if (s.direction == Direction::FrontToBack) {
        // Stream: sample, classify, composite and measure in one pass, stop when opaque
        RayAccumulator accum(s, rec, t0, s.trackThresholds, s.stopOpacity);
        // Composite an evaluated sample (and record it)
        auto take = [&](double t, float v, const Rgba& c) VDBC_INLINE_LAMBDA {
            if (s.valueRange) range.add(v);
            const bool more = accum.addPoint(t, c);
            if (record) record->push_back(RaySample{t, v, c, 0.0, accum.opacity()});
            return more;
        };
        if constexpr (std::is_same_v<SamplingT, RegularSampling>) {
            // The samples between two gaps (all of them without skipping), read from the tree
            // in batches: a batch's positions, values and colours do not depend on each other,
            // so they are evaluated together (instruction-level parallelism) before the
            // compositing takes them one by one, in order. A ray that stops inside a batch
            // evaluates up to kBatch - 1 samples it does not take; what it takes, and so every
            // output, is the same as sample by sample.
            auto treeRun = [&](uint64_t kFirst, uint64_t kLast, double base, double dt) {
                constexpr uint64_t kBatch = 8;
                struct Batch
                {
                    // Every lane is written before it is read: the colours are not zeroed
                    // at each run (Rgba's default initialisation cost a rep stos per run)
                    Batch() {}
                    double ts[kBatch];
                    float vs[kBatch];
                    union { Rgba cs[kBatch]; };
                    float as[kBatch]; ///< cs[j].a, where classified in SIMD
                    int n = 0;
                    bool simdColours = false; ///< classified in SIMD (as[] holds the opacities)
                };
                // Evaluate the batch of samples k .. k + n - 1 (positions, values, colours).
                // Trilinear batches read from the tree's leaves first prefetch two cells of
                // the next batch (LeafCacheAccessor::prefetchCell; only while the ray is in
                // leaves, so that a march through empty tiles does no look-up for nothing)
                constexpr bool kPrefetch =
                    std::is_same_v<typename EvaluatorT::Recon, TrilinearRecon> &&
                    detail::HasCellPrefetch<AccT>::value;
                bool inLeaves = true;
                auto evaluateBatch = [&](Batch& b, uint64_t k) VDBC_INLINE_LAMBDA {
                    const int n = b.n = int(std::min(kBatch, kLast - k + 1));
                    b.simdColours = false;
                    double* ts = b.ts;
                    float* vs = b.vs;
                    if constexpr (EvaluatorT::kMode == ValueMode::Data) {
                        // Reconstruct the batch, then classify it (EvaluatorT::eval in two
                        // passes: the same values and colours). Trilinear batches run in SIMD
                        // inside a dense voxel copy (BrickMap::trilinearRun8) and on the tree
                        // without a copy (detail::TreeBatch8): the same times and values
                        bool simd = false;
                        if constexpr (std::is_same_v<typename EvaluatorT::Recon, TrilinearRecon> &&
                                      detail::HasTrilinearRun<AccT>::value) {
                            simd = acc.trilinearRun(ray.eye, ray.dir, base, k, dt, n, ts, vs);
                        }
                        if (!simd) {
                            if constexpr (kPrefetch) {
                                if (inLeaves) {
                                    for (uint64_t j = kBatch; j < 2 * kBatch && k + j <= kLast;
                                         j += kBatch / 2) {
                                        acc.prefetchCell(detail::floorCoord(
                                            ray.pos(base + double(k + j) * dt)));
                                    }
                                }
                            }
                            for (int j = 0; j < n; ++j) {
                                ts[j] = base + double(k + uint64_t(j)) * dt;
                                vs[j] = EvaluatorT::Recon::sample(acc, ray.pos(ts[j]));
                            }
                            if constexpr (kPrefetch) {
                                inLeaves = acc.readsLeafAt(detail::floorCoord(ray.pos(ts[n - 1])));
                            }
                        }
                        // Classified in SIMD where the transfer function allows
                        // (TransferFunction::classify8: the same colours); a short batch's
                        // unused lanes repeat its last sample
                        for (int j = n; j < int(kBatch); ++j) {
                            ts[j] = ts[n - 1];
                            vs[j] = vs[n - 1];
                        }
                        b.simdColours = s.simd && classify.batch(vs, b.cs, b.as);
                        if (!b.simdColours) {
                            for (int j = 0; j < n; ++j) b.cs[j] = classify(vs[j]);
                        }
                    } else {
                        for (int j = 0; j < n; ++j) {
                            ts[j] = base + double(k + uint64_t(j)) * dt;
                            EvaluatorT::eval(acc, ray.pos(ts[j]), classify, vs[j], b.cs[j]);
                        }
                    }
                };
                // Each batch is evaluated one batch ahead of the compositing, so that the
                // next batch's reads and arithmetic overlap this one's (serial) compositing.
                // A ray that stops evaluates up to 2 kBatch - 1 samples it does not take;
                // what it takes, and so every output, is the same as sample by sample.
                Batch batches[2];
                SegmentOpacity pre[kBatch];
                evaluateBatch(batches[0], kFirst);
                int cur = 0;
                for (uint64_t k = kFirst; k <= kLast; k += kBatch, cur ^= 1) {
                    const Batch& b = batches[cur];
                    if (k + kBatch <= kLast) evaluateBatch(batches[cur ^ 1], k + kBatch);
                    const int n = b.n;
                    // The segments' opacities in SIMD (RayAccumulator::nextSegments8), then
                    // the batch composited at once and the value range over the samples it
                    // took; or sample by sample
                    if (b.simdColours && !record && accum.nextSegments8(b.ts, b.as, n, pre)) {
                        bool more;
                        const int taken = accum.addPoints(b.ts, b.cs, pre, n, more);
                        if (s.valueRange) range.add(b.vs, taken);
                        if (!more) return false;
                    } else {
                        for (int j = 0; j < n; ++j) {
                            if (!take(b.ts[j], b.vs[j], b.cs[j])) return false;
                        }
                    }
                }
                return true;
            };
            // A run of regular samples in a gap: the first closes the previous segment; if
            // the gap is transparent, the rest add nothing but their count, and only the last
            // is evaluated (its colour enters the next segment). Gaps of zeros are evaluated
            // on zeros, gaps of transparent values (GapList::zeros() false) on the tree
            auto evalGap = [&](double t, float& v, Rgba& c) VDBC_INLINE_LAMBDA {
                if (gaps->zeros()) {
                    EvaluatorT::eval(ZeroAccessor{}, ray.pos(t), classify, v, c);
                } else {
                    EvaluatorT::eval(acc, ray.pos(t), classify, v, c);
                }
            };
            auto gapRun = [&](uint64_t kFirst, uint64_t kLast, double base, double dt) {
                const double tFirst = base + double(kFirst) * dt;
                float v;
                Rgba c;
                evalGap(tFirst, v, c);
                bool more = take(tFirst, v, c);
                if (!more || kLast == kFirst) return more;
                if (c.a == 0.0f && !record) {
                    const double tLast = base + double(kLast) * dt;
                    evalGap(tLast, v, c);
                    accum.addTransparentRun(uint32_t(kLast - kFirst), tLast, c);
                    return true;
                }
                for (uint64_t k = kFirst + 1; k <= kLast && more; ++k) {
                    const double t = base + double(k) * dt;
                    evalGap(t, v, c);
                    more = take(t, v, c);
                }
                return more;
            };
            // The exit sample: from the tree, or from zeros where it lies in a gap of zeros
            auto visitTree = [&](double t, const Vec3d& isPos) {
                float v;
                Rgba c;
                evaluate(t, isPos, v, c);
                return take(t, v, c);
            };
            sampling.marchSpans(ray, t0, t1, gaps, gapTol, treeRun, gapRun, visitTree);
        } else {
            sampling.march(ray, t0, t1, [&](double t, const Vec3d& isPos) VDBC_INLINE_LAMBDA {
                float v;
                Rgba c;
                evaluate(t, isPos, v, c);
                return take(t, v, c);
            });
        }
        accum.finishImage();
        rec.nSamples = accum.count();
    } else {
        // Back to front: the whole ray is needed; the image is still composited front to back
        // (the same result), thresholds accumulate from the exit towards the eye
        buffer.clear();
        sampling.march(ray, t0, t1, [&](double t, const Vec3d& isPos) {
            float v;
            Rgba c;
            evaluate(t, isPos, v, c);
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
