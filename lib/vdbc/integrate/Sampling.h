/// @file Sampling.h
/// @brief Stage 3, sample: where along a ray the samples lie.
///
/// A sampling strategy is a small value type (parameters only, no per-ray state; an aggregate,
/// so no base class) that describes itself with three compile-time traits:
/// @code
/// struct MySampling {
///     static const char* name();
///     // Every sample but the entry and the exit lies exactly on an integer plane of index
///     // space (a cell face): face-only reconstructions (ReconstructionTraits::kNeedsFaces)
///     // may be combined with it.
///     static constexpr bool kOnFaces = false;
///     // Regular: the samples are t0 + k dt (k = 0 .. n - 1, by multiplication) and the exit,
///     // at positions eye + dir t (IsRay::pos), and marchSpans() hands them over in runs. The
///     // ray loop then evaluates its runs in batches of 8 (RegularBatches), counts transparent
///     // runs inside gaps, may skip values the transfer function makes transparent, and
///     // shares the record of rays without data (TypedIntegrator). False: march() alone.
///     static constexpr bool kRegular = false;
///     // The spacing of its samples is the spec's `step` (voxels, AlgorithmSpec::step).
///     static constexpr bool kHasStep = false;
///     // Call visit(t, isPos) for increasing t in [t0, t1], isPos = the index-space position
///     // (snapped exactly onto a plane where the strategy samples planes); stop when visit
///     // returns false. The first visit is at t0, the last at t1 (unless stopped).
///     template<class F> void march(const IsRay& ray, double t0, double t1, F&& visit) const;
/// };
/// @endcode
/// Traversal is kept apart from integration (OpenVDB's RayIntersector::march): a strategy
/// never reads the grid. Every strategy samples the entry t0 and the exit t1, so that the
/// segments cover the whole span of the ray inside the domain and a homogeneous volume gives
/// the closed-form opacity for every algorithm; what differs is the samples in between.
///
/// Times: a ray is isEye + t * isDir in index space, t the world distance (RayIntegrator.h).
/// The ray loop reads only the traits (never the type's name), so a new strategy is one type
/// plus one line in the registration (render/IntegratorImpl.h, withSampling()).
#pragma once

#include "vdbc/core/Inline.h"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

namespace vdbc {

using Vec3d = openvdb::Vec3d;

/// A ray in a volume's index space: isEye + t * isDir, t = world distance.
struct IsRay
{
    Vec3d eye;
    Vec3d dir;
    /// eye + dir * t, per component (Vec3's operators, which GCC leaves out of line in the
    /// large ray loops: the same arithmetic)
    VDBC_ALWAYS_INLINE Vec3d pos(double t) const
    {
        return Vec3d(eye[0] + dir[0] * t, eye[1] + dir[1] * t, eye[2] + dir[2] * t);
    }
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

/// The empty stretches of one ray: the complement, inside [t0, t1], of the spans where the
/// volume has non-zero voxels within the reconstruction's reach (the marked blocks of Render's
/// empty-space skipping, BlockOccupancy.h). A sample inside a gap reads only zeros, so
/// the integrator evaluates it without touching the tree (same result, bit for bit), and
/// regular sampling jumps over whole runs of such samples. Queries must come in increasing t.
class GapList
{
public:
    void clear()
    {
        mSpans.clear();
        mNext = 0;
    }
    /// Whether the voxels in the gaps are 0 (else: values the transfer function makes
    /// transparent, which must still be read where a sample's value or colour is needed).
    void setZeros(bool zeros) { mZeros = zeros; }
    bool zeros() const { return mZeros; }
    /// Add the next span [a, b] (increasing); overlapping or touching spans merge.
    void addSpan(double a, double b)
    {
        if (!mSpans.empty() && a <= mSpans.back().second) {
            mSpans.back().second = std::max(mSpans.back().second, b);
        } else {
            mSpans.emplace_back(a, b);
        }
    }
    void rewind() { mNext = 0; }
    /// Whether ray time @a t lies in a gap (outside every span widened by @a tol).
    bool inGap(double t, double tol)
    {
        while (mNext < mSpans.size() && mSpans[mNext].second + tol < t) ++mNext;
        return mNext == mSpans.size() || t < mSpans[mNext].first - tol;
    }
    /// After inGap(t) returned true: where the gap ends (the next span's start, widened).
    double gapEnd(double tol) const
    {
        return mNext == mSpans.size() ? std::numeric_limits<double>::infinity()
                                      : mSpans[mNext].first - tol;
    }
    /// After inGap(t) returned false: where the span holding t ends (widened).
    double spanEnd(double tol) const { return mSpans[mNext].second + tol; }
    size_t size() const { return mSpans.size(); }

private:
    std::vector<std::pair<double, double>> mSpans;
    size_t mNext = 0;
    bool mZeros = true;
};

/// Samples at t0 + k * dt for k = 0, 1, ... while inside [t0, t1], plus t1 itself; a regular
/// sample within 1e-9 dt before t1 is replaced by t1. dt = step / |isDir| (step in index
/// units). A zero-length span [t0, t0] gives the single sample t0.
struct RegularSampling
{
    static constexpr bool kOnFaces = false;
    static constexpr bool kRegular = true;
    static constexpr bool kHasStep = true;
    double step = 0.5; ///< index units (world units when world)
    /// step is a world length: ray times are world lengths (the world direction has unit length)
    bool world = false;

    static const char* name() { return "regular"; }

    /// How many regular positions t0 + k dt precede the exit sample: positions are computed
    /// by multiplication, never by accumulation (no drift), and a last regular position within
    /// 1e-9 dt of the exit is replaced by the exit itself.
    static uint64_t regularCount(double t0, double t1, double dt)
    {
        // (a count that is not finite or beyond 2^53, which no checked render reaches: one
        // sample, never a loop without end)
        const double steps = std::floor((t1 - t0) / dt);
        if (!(steps >= 0.0 && steps < 9.0e15)) return 1;
        const uint64_t n = uint64_t(steps);
        const bool snap = t1 - (t0 + double(n) * dt) <= 1e-9 * dt;
        return (snap && n > 0) ? n : n + 1;
    }

    template<class F>
    void march(const IsRay& ray, double t0, double t1, F&& visit) const
    {
        const double dt = world ? step : step / ray.dir.length();
        if (!(t1 - t0 > 0.0)) {
            visit(t0, ray.pos(t0));
            return;
        }
        const uint64_t nRegular = regularCount(t0, t1, dt);
        for (uint64_t k = 0; k < nRegular; ++k) {
            const double t = t0 + double(k) * dt;
            if (!visit(t, ray.pos(t))) return;
        }
        visit(t1, ray.pos(t1));
    }

    /// As march(), but the regular samples are handed over in runs: the samples k = kFirst ..
    /// kLast that fall into one gap of @a gaps as gapRun(kFirst, kLast, t0, dt), unsampled, and
    /// those between two gaps as treeRun(kFirst, kLast, t0, dt) (sample k at t0 + k dt, the
    /// same times as march()); both return false to stop. The exit sample t1 goes to
    /// visit(t1, isPos). Without @a gaps, every regular sample is one tree run. Gap
    /// membership is tested exactly per sample at the run's ends (GapList::inGap's rule).
    template<class T, class G, class F>
    void marchSpans(const IsRay& ray, double t0, double t1, GapList* gaps, double tol,
                    T&& treeRun, G&& gapRun, F&& visit) const
    {
        const double dt = world ? step : step / ray.dir.length();
        if (!(t1 - t0 > 0.0)) {
            visit(t0, ray.pos(t0));
            return;
        }
        const uint64_t nRegular = regularCount(t0, t1, dt);
        if (!gaps) {
            if (treeRun(uint64_t(0), nRegular - 1, t0, dt)) visit(t1, ray.pos(t1));
            return;
        }
        gaps->rewind();
        // The last regular sample k' >= k whose time satisfies before(t'), a monotone test
        auto lastBefore = [&](uint64_t k, double end, auto&& before) {
            uint64_t kLast = nRegular - 1;
            if (!before(t0 + double(kLast) * dt)) {
                const double guess = std::floor((end - t0) / dt);
                kLast = std::min(nRegular - 1,
                                 std::max<uint64_t>(k, uint64_t(std::max(guess, 0.0))));
                while (kLast > k && !before(t0 + double(kLast) * dt)) --kLast;
                while (kLast + 1 < nRegular && before(t0 + double(kLast + 1) * dt)) ++kLast;
            }
            return kLast;
        };
        for (uint64_t k = 0; k < nRegular;) {
            const double t = t0 + double(k) * dt;
            uint64_t kLast;
            if (gaps->inGap(t, tol)) {
                // Up to the last sample before the next span starts
                const double end = gaps->gapEnd(tol);
                kLast = lastBefore(k, end, [end](double x) { return x < end; });
                if (!gapRun(k, kLast, t0, dt)) return;
            } else {
                // Up to the last sample inside the current span (widened)
                const double end = gaps->spanEnd(tol);
                kLast = lastBefore(k, end, [end](double x) { return x <= end; });
                if (!treeRun(k, kLast, t0, dt)) return;
            }
            k = kLast + 1;
        }
        visit(t1, ray.pos(t1));
    }
};

namespace detail {

/// Crossings of the integer planes of the axes in @a axisMask (bit a = axis a) by @a ray
/// inside [t0, t1], plus t0 and t1. Crossings within 1e-9 voxels (relative to the position
/// scale) are one sample: a ray through an edge or vertex of a cell. The next crossing time
/// per axis is (plane - eye) / dir, computed afresh from the plane index (no drift), and the
/// sample position is snapped exactly onto every plane it crosses.
template<class F>
inline void marchPlanes(const IsRay& ray, double t0, double t1, int axisMask, F&& visit)
{
    const double dirLen = ray.dir.length();
    const Vec3d p0 = ray.pos(t0);
    const double scale = std::max({1.0, std::abs(p0[0]), std::abs(p0[1]), std::abs(p0[2])});
    const double tol = 1e-9 * scale / dirLen;

    double plane[3] = {0.0, 0.0, 0.0}, tNext[3];
    int sign[3];
    for (int a = 0; a < 3; ++a) {
        sign[a] = ray.dir[a] > 0.0 ? 1 : (ray.dir[a] < 0.0 ? -1 : 0);
        if (sign[a] == 0 || !(axisMask & (1 << a))) {
            tNext[a] = std::numeric_limits<double>::infinity();
            continue;
        }
        // The first plane strictly beyond the entry point along this axis
        plane[a] = sign[a] > 0 ? std::floor(p0[a]) + 1.0 : std::ceil(p0[a]) - 1.0;
        tNext[a] = (plane[a] - ray.eye[a]) / ray.dir[a];
    }
    if (!visit(t0, p0)) return;
    double tLast = t0;
    // Each step crosses at least one plane, and the ray crosses at most |p1 - p0|_1 + 3 of
    // them: a bound that ends the loop even where plane + sign rounds to plane (positions
    // beyond 2^53) or a time is not finite
    const Vec3d p1 = ray.pos(t1);
    const double planes = std::abs(p1[0] - p0[0]) + std::abs(p1[1] - p0[1]) + std::abs(p1[2] - p0[2]) + 4.0;
    if (!(planes < 9.0e15)) return;
    for (uint64_t steps = uint64_t(planes); steps > 0; --steps) {
        const double t = std::min({tNext[0], tNext[1], tNext[2]});
        if (!(t < t1 - tol)) break;
        // Snap onto every plane crossed here, then advance those axes
        Vec3d p = ray.pos(t);
        bool crossed[3] = {false, false, false};
        for (int a = 0; a < 3; ++a) {
            if (tNext[a] <= t + tol) {
                p[a] = plane[a];
                crossed[a] = true;
            }
        }
        if (t > tLast + tol) {
            if (!visit(t, p)) return;
            tLast = t;
        }
        for (int a = 0; a < 3; ++a) {
            if (crossed[a]) {
                plane[a] += sign[a];
                tNext[a] = (plane[a] - ray.eye[a]) / ray.dir[a];
            }
        }
    }
    if (t1 > tLast + tol) visit(t1, ray.pos(t1));
}

} // namespace detail

/// Samples at the entry, at every crossing of an integer plane x = i, y = j or z = k of index
/// space (the faces of the trilinear cells), and at the exit (detail::marchPlanes).
struct CellFaceSampling
{
    static constexpr bool kOnFaces = true;
    static constexpr bool kRegular = false;
    static constexpr bool kHasStep = false;
    static const char* name() { return "cellface"; }

    template<class F>
    void march(const IsRay& ray, double t0, double t1, F&& visit) const
    {
        detail::marchPlanes(ray, t0, t1, 0b111, visit);
    }
};

/// Shear-warp's sampling as a ray caster: the entry, every crossing of an integer plane of
/// one axis (the volume axis most parallel to the view direction, chosen once per render),
/// and the exit. Each sample lies exactly on a voxel slice, so trilinear reconstruction there
/// is the bilinear interpolation inside the slice.
struct AxisSliceSampling
{
    static constexpr bool kOnFaces = true;
    static constexpr bool kRegular = false;
    static constexpr bool kHasStep = false;
    int axis = 2;

    static const char* name() { return "shearwarp"; }

    /// The principal axis of a view: the volume axis most parallel to @a isForward (the view
    /// direction in index space; the first of equal ones).
    static AxisSliceSampling along(const Vec3d& isForward)
    {
        int axis = 0;
        for (int a = 1; a < 3; ++a) {
            if (std::abs(isForward[a]) > std::abs(isForward[axis])) axis = a;
        }
        return AxisSliceSampling{axis};
    }

    template<class F>
    void march(const IsRay& ray, double t0, double t1, F&& visit) const
    {
        detail::marchPlanes(ray, t0, t1, 1 << axis, visit);
    }
};

/// 3D-texture slicing's sampling: the entry, every intersection with a family of view-aligned
/// planes, and the exit. The planes are perpendicular to the camera's forward direction,
/// spaced `spacing` world units apart, the first one through the domain corner nearest to the
/// eye. In index space (a linear transform) plane k is n . x = c0 + k * spacing with
/// n = J^T forward, so along a ray t_k = (c0 + k * spacing - n . isEye) / (n . isDir).
/// Orthographic: n . isDir is the same for every ray, so the planes are regular steps whose
/// phase is set by the plane family, not by the ray's entry. Perspective: the spacing along
/// a ray grows as 1 / cos of the ray's angle to the view direction.
struct ViewSliceSampling
{
    static constexpr bool kOnFaces = false;
    static constexpr bool kRegular = false;
    static constexpr bool kHasStep = true;
    Vec3d normal{0, 0, 1};   ///< n = J^T forward (index space)
    double c0 = 0.0;         ///< n . (nearest domain corner)
    double spacing = 0.5;    ///< world units between planes along forward

    static const char* name() { return "texture"; }

    /// The plane family of a view: @a normal n = J^T forward, @a isForward the view direction
    /// in index space, the domain's corners @a lo and @a hi (index space); the first plane
    /// passes through the corner with the smallest n . x, the planes @a step voxels apart
    /// along the view direction (step / |isForward| world units).
    static ViewSliceSampling forView(const Vec3d& normal, const Vec3d& lo, const Vec3d& hi,
                                     double spacing)
    {
        double c0 = std::numeric_limits<double>::infinity();
        for (int i = 0; i < 8; ++i) {
            const Vec3d c((i & 1) ? hi[0] : lo[0], (i & 2) ? hi[1] : lo[1], (i & 4) ? hi[2] : lo[2]);
            c0 = std::min(c0, normal.dot(c));
        }
        return ViewSliceSampling{normal, c0, spacing};
    }

    template<class F>
    void march(const IsRay& ray, double t0, double t1, F&& visit) const
    {
        const double nd = normal.dot(ray.dir);
        if (!visit(t0, ray.pos(t0))) return;
        if (!(t1 > t0) || nd == 0.0) return;
        const double ne = normal.dot(ray.eye);
        // Plane index range strictly inside (t0, t1); t_k increases with k since nd > 0
        const double kLo = (ne + t0 * nd - c0) / spacing, kHi = (ne + t1 * nd - c0) / spacing;
        const double tol = 1e-9;
        const int64_t kFirst = int64_t(std::floor(std::min(kLo, kHi) + tol)) + 1;
        const int64_t kLast = int64_t(std::ceil(std::max(kLo, kHi) - tol)) - 1;
        const int64_t dk = nd > 0.0 ? 1 : -1;
        const int64_t kBegin = nd > 0.0 ? kFirst : kLast, kEnd = nd > 0.0 ? kLast + 1 : kFirst - 1;
        for (int64_t k = kBegin; k != kEnd; k += dk) {
            const double t = (c0 + double(k) * spacing - ne) / nd;
            if (t <= t0 || t >= t1) continue;
            if (!visit(t, ray.pos(t))) return;
        }
        visit(t1, ray.pos(t1));
    }
};

} // namespace vdbc
