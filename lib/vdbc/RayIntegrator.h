/// @file RayIntegrator.h
/// @brief Stages 2-4 for one ray: reconstruct -> sample -> integrate, shared by every algorithm.
///
/// The one ray integrator of Kim & Pang (1997). An algorithm is a choice of three small,
/// stateless types, fixed at compile time (chosen once per render in Render.cpp):
///
///   - a *sampling strategy* turns the ray's span [tEntry, tExit] inside the volume domain into
///     sample times. Concept:
///       struct MySampling {
///           static const char* name();
///           // call visit(t) for increasing t in [t0, t1]; stop when visit returns false
///           template<class F> void march(const IsRay& ray, double t0, double t1, F&& visit) const;
///       };
///   - a *reconstruction* gives the data value at an index-space position from a tree accessor:
///       struct MyRecon { static const char* name();
///                        template<class AccT> static float sample(const AccT&, const Vec3d& isPos); };
///   - the *classifier* (transfer function over the normalised value range) gives RGBA.
///
/// RayAccumulator then composites and measures, sample by sample, exactly as docs/METRICS.md
/// defines: n samples give n-1 segments; a segment's colour and opacity-per-unit are the means
/// of its two samples'; its opacity is alpha = 1 - (1 - a)^(d / unit), d its world length, kept
/// as log-transmittance so that tiny and huge d, a = 0 and a = 1 are exact; front to back.
///
/// Times: a ray is o + t * dir with |dir| = 1 in world space, so t is the world distance from
/// the eye (orthographic: from the image plane). IsRay carries the same ray in a volume's index
/// space with the *same* t (its direction is not normalised), so one t serves every space.
#pragma once

#include "TransferFunction.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace vdbc {

using Vec3d = openvdb::Vec3d;

/// At most this many thresholds per run (fixed-size records, no allocation per ray).
constexpr int kMaxThresholds = 8;

enum class Direction { FrontToBack, BackToFront };

/// A ray in a volume's index space: isEye + t * isDir, t = world distance (see @file).
struct IsRay
{
    Vec3d eye;
    Vec3d dir;
    Vec3d pos(double t) const { return eye + dir * t; }
};

/// Clip @a ray to the box [lo, hi] (index space) and to t >= 0.
/// @return false if the ray misses; a ray that only touches the box gets t0 == t1.
inline bool clipToBox(const IsRay& ray, const Vec3d& lo, const Vec3d& hi, double& t0, double& t1)
{
    t0 = 0.0;
    t1 = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        if (ray.dir[a] == 0.0) {
            // Parallel to this slab: inside it or a miss, whatever t
            if (ray.eye[a] < lo[a] || ray.eye[a] > hi[a]) return false;
            continue;
        }
        const double inv = 1.0 / ray.dir[a];
        double ta = (lo[a] - ray.eye[a]) * inv;
        double tb = (hi[a] - ray.eye[a]) * inv;
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    return t0 <= t1;
}

// ------------------------------------------------------------------------------------------
// Sampling strategies

/// Samples at t0 + k * dt for k = 0, 1, ... while inside [t0, t1], plus t1 itself; a regular
/// sample within 1e-9 dt before t1 is replaced by t1. dt = step / |isDir| (step in index units).
/// A zero-length span [t0, t0] gives the single sample t0.
struct RegularSampling
{
    double step = 0.5; ///< index units

    static const char* name() { return "regular"; }

    template<class F>
    void march(const IsRay& ray, double t0, double t1, F&& visit) const
    {
        const double dt = step / ray.dir.length();
        const double span = t1 - t0;
        if (!(span > 0.0)) {
            visit(t0);
            return;
        }
        // Regular positions are computed by multiplication, never by accumulation (no drift);
        // a last regular position within 1e-9 dt of the exit is replaced by the exit itself
        const uint64_t n = uint64_t(std::floor(span / dt));
        const bool snap = t1 - (t0 + double(n) * dt) <= 1e-9 * dt;
        const uint64_t nRegular = (snap && n > 0) ? n : n + 1;
        for (uint64_t k = 0; k < nRegular; ++k) {
            if (!visit(t0 + double(k) * dt)) return;
        }
        visit(t1);
    }
};

/// Samples at the entry, at every crossing of an integer plane x = i, y = j or z = k of index
/// space (the faces of the trilinear cells), and at the exit. Crossings that coincide within
/// 1e-9 voxels (the ray passes through a cell edge or vertex) give one sample. A DDA in double
/// precision: the next crossing time per axis is (plane - eye) / dir, computed afresh from the
/// plane index each time (no accumulated drift).
struct CellFaceSampling
{
    static const char* name() { return "cellface"; }

    template<class F>
    void march(const IsRay& ray, double t0, double t1, F&& visit) const
    {
        const double dirLen = ray.dir.length();
        // Tolerance in t for "the same crossing": 1e-9 voxels, relative to the position scale
        const Vec3d p0 = ray.pos(t0);
        const double scale = std::max({1.0, std::abs(p0[0]), std::abs(p0[1]), std::abs(p0[2])});
        const double tol = 1e-9 * scale / dirLen;

        double plane[3] = {0.0, 0.0, 0.0}, tNext[3];
        int dirSign[3];
        for (int a = 0; a < 3; ++a) {
            dirSign[a] = ray.dir[a] > 0.0 ? 1 : (ray.dir[a] < 0.0 ? -1 : 0);
            if (dirSign[a] == 0) {
                tNext[a] = std::numeric_limits<double>::infinity();
                continue;
            }
            // The first plane strictly beyond the entry point along this axis
            plane[a] = dirSign[a] > 0 ? std::floor(p0[a]) + 1.0 : std::ceil(p0[a]) - 1.0;
            tNext[a] = (plane[a] - ray.eye[a]) / ray.dir[a];
        }
        if (!visit(t0)) return;
        double tLast = t0;
        while (true) {
            const double t = std::min({tNext[0], tNext[1], tNext[2]});
            if (!(t < t1 - tol)) break;
            if (t > tLast + tol) {
                if (!visit(t)) return;
                tLast = t;
            }
            // Advance every axis whose crossing coincides with this one
            for (int a = 0; a < 3; ++a) {
                if (tNext[a] <= t + tol) {
                    plane[a] += dirSign[a];
                    tNext[a] = (plane[a] - ray.eye[a]) / ray.dir[a];
                }
            }
        }
        if (t1 > tLast + tol) visit(t1);
    }
};

// ------------------------------------------------------------------------------------------
// Reconstructions

struct NearestRecon
{
    static const char* name() { return "nearest"; }
    template<class AccT>
    static float sample(const AccT& acc, const Vec3d& isPos)
    {
        return openvdb::tools::PointSampler::sample(acc, isPos);
    }
};

struct TrilinearRecon
{
    static const char* name() { return "trilinear"; }
    template<class AccT>
    static float sample(const AccT& acc, const Vec3d& isPos)
    {
        return openvdb::tools::BoxSampler::sample(acc, isPos);
    }
};

// ------------------------------------------------------------------------------------------
// Classification and accumulation

/// Data value -> RGBA through the value range and the transfer function.
struct Classifier
{
    const TransferFunction* tf = nullptr;
    float lo = 0.0f;
    float invRange = 1.0f;
    Rgba operator()(float value) const { return (*tf)((value - lo) * invRange); }
};

struct IntegratorSettings
{
    std::vector<double> thresholds{0.11}; ///< opacities tau in [0, 1], at most kMaxThresholds
    double stopOpacity = 0.99;            ///< front to back: stop once the opacity reaches it
    Direction direction = Direction::FrontToBack;
    double opacityUnit = 1.0;             ///< world length the TF's opacity refers to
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
};

/// Composites samples in the order given and tracks when each threshold is reached.
class RayAccumulator
{
public:
    /// @param origin ray time from which volume distances are measured
    /// @param stopOpacity return false from add() once the opacity reaches it (> 1: never)
    RayAccumulator(const IntegratorSettings& s, RayRecord& rec, double origin, bool thresholds,
                   double stopOpacity)
        : mRec(rec)
        , mInvUnit(1.0 / s.opacityUnit)
        , mOrigin(origin)
        , mStop(stopOpacity >= 1.0 ? -std::numeric_limits<double>::infinity()
                                   : std::log1p(-stopOpacity))
        , mStopAtOne(stopOpacity >= 1.0)
        , mNumTau(thresholds ? int(s.thresholds.size()) : 0)
    {
        for (int i = 0; i < mNumTau; ++i) mLogOneMinusTau[i] = std::log1p(-s.thresholds[i]);
    }

    /// Add the next sample. @return false when later samples cannot change anything.
    bool add(double t, float value, const Rgba& c)
    {
        ++mCount;
        if (mCount == 1) {
            // The first sample: no segment yet; tau = 0 is reached right here
            for (int i = 0; i < mNumTau; ++i) {
                if (mLogOneMinusTau[i] == 0.0) settle(i, t);
            }
            mPrevT = t;
            mPrev = c;
            return true;
        }

        // Segment [prev, this]: mean colour and opacity per unit, length-corrected opacity
        const double dt = t - mPrevT; // negative when accumulating back to front
        const double d = std::abs(dt);
        const double a = 0.5 * (double(mPrev.a) + double(c.a));
        double logTSeg = 0.0;
        if (d > 0.0 && a > 0.0) {
            logTSeg = a >= 1.0 ? -std::numeric_limits<double>::infinity()
                               : d * mInvUnit * std::log1p(-a);
        }
        const double alpha = -std::expm1(logTSeg);
        const double wT = std::exp(mLogT) * alpha;
        mR += wT * 0.5 * (double(mPrev.r) + double(c.r));
        mG += wT * 0.5 * (double(mPrev.g) + double(c.g));
        mB += wT * 0.5 * (double(mPrev.b) + double(c.b));
        const double logTAfter = mLogT + logTSeg;

        // Thresholds crossed inside this segment: solve 1 - T(s) = tau for s in [0, d]
        for (int i = 0; i < mNumTau; ++i) {
            if (mRec.tau[i].reached || !(logTAfter <= mLogOneMinusTau[i])) continue;
            double s = 0.0;
            if (std::isfinite(logTSeg) && logTSeg < 0.0) {
                s = d * (mLogOneMinusTau[i] - mLogT) / logTSeg;
                s = std::min(std::max(s, 0.0), d);
            }
            settle(i, dt >= 0.0 ? mPrevT + s : mPrevT - s);
        }
        mLogT = logTAfter;
        mPrevT = t;
        mPrev = c;
        return mStopAtOne ? mLogT != -std::numeric_limits<double>::infinity() : mLogT > mStop;
    }

    /// Write the composited colour into the record.
    void finishImage()
    {
        mRec.color = Rgba{float(mR), float(mG), float(mB), float(-std::expm1(mLogT))};
    }

    uint32_t count() const { return mCount; }

private:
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
    double mStop;
    bool mStopAtOne;
    int mNumTau;
    double mLogOneMinusTau[kMaxThresholds] = {};
    uint32_t mCount = 0;
    double mPrevT = 0.0;
    Rgba mPrev;
    double mLogT = 0.0;
    double mR = 0.0, mG = 0.0, mB = 0.0;
};

/// One sample as kept in the per-thread buffer (back-to-front metrics).
struct RaySample
{
    double t;
    float value;
    Rgba c;
};

/// Integrate one ray already clipped to [t0, t1] (t0 <= t1) in a volume's index space.
/// @param buffer per-thread scratch space, used only for back-to-front (reused, not shrunk)
template<class SamplingT, class ReconT, class AccT>
void integrateRay(const IsRay& ray, double t0, double t1, const SamplingT& sampling,
                  const AccT& acc, const Classifier& classify, const IntegratorSettings& s,
                  std::vector<RaySample>& buffer, RayRecord& rec)
{
    rec.hit = true;
    rec.entry = t0;
    rec.exit = t1;
    float vMin = std::numeric_limits<float>::infinity();
    float vMax = -std::numeric_limits<float>::infinity();

    if (s.direction == Direction::FrontToBack) {
        // Stream: sample, classify, composite and measure in one pass, stop when opaque
        RayAccumulator accum(s, rec, t0, true, s.stopOpacity);
        sampling.march(ray, t0, t1, [&](double t) {
            const float v = ReconT::sample(acc, ray.pos(t));
            vMin = std::min(vMin, v);
            vMax = std::max(vMax, v);
            return accum.add(t, v, classify(v));
        });
        accum.finishImage();
        rec.nSamples = accum.count();
    } else {
        // Back to front: the whole ray is needed; the image is still composited front to back
        // (the same result), thresholds accumulate from the exit towards the eye
        buffer.clear();
        sampling.march(ray, t0, t1, [&](double t) {
            const float v = ReconT::sample(acc, ray.pos(t));
            vMin = std::min(vMin, v);
            vMax = std::max(vMax, v);
            buffer.push_back(RaySample{t, v, classify(v)});
            return true;
        });
        RayAccumulator image(s, rec, t0, false, 2.0);
        for (const RaySample& x : buffer) image.add(x.t, x.value, x.c);
        image.finishImage();
        RayAccumulator back(s, rec, t1, true, 2.0);
        for (auto it = buffer.rbegin(); it != buffer.rend(); ++it) back.add(it->t, it->value, it->c);
        rec.nSamples = uint32_t(buffer.size());
    }
    if (rec.nSamples > 0) {
        rec.minValue = vMin;
        rec.maxValue = vMax;
    }
}

} // namespace vdbc
