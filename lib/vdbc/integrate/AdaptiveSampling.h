/// @file AdaptiveSampling.h
/// @brief Adaptive sampling (`adaptive`): a step chosen per trilinear cell from a bound on how
/// much the classified colour and opacity can change in it, with exact skipping of the cells
/// the bound says are transparent.
///
/// The one sampling strategy that reads the grid (Sampling.h's strategies never do): per cell
/// the ray crosses (detail::marchPlanes, the `cellface` DDA) it reads the cell's eight voxels,
/// whose range [v_lo, v_hi] bounds the trilinear reconstruction inside the cell. Over the
/// normalised range [u_lo, u_hi] the piecewise-linear transfer function's opacity a and colour
/// c vary by at most V = max(range of a, max(a) * range of c_k) (ExactTransfer::variation: its
/// values at the range's ends and at the control points inside). The cell's stretch of the ray,
/// d world units long, is cut into n = ceil(V * d / (unit * err)) equal segments (at most
/// maxSegments; n = 1 where V = 0), so that the classified value changes by at most about
/// err per opacity unit of path along each segment. Where the opacity is 0 over the whole
/// range (ExactTransfer::transparentOver) the cell is one segment between its faces: both
/// ends are transparent, and the segment adds exactly nothing, as the exact model does.
/// Samples: the entry, every cell face, the n - 1 points inside each cell, the exit; data
/// interpolation with trilinear reconstruction, composited as every variant (Compositing.h).
#pragma once

#include "vdbc/integrate/ExactIntegrator.h"
#include "vdbc/integrate/Reconstruction.h"
#include "vdbc/integrate/Sampling.h"

#include <algorithm>
#include <cmath>

namespace vdbc {

/// A per-ray value (it holds the task's accessor): see the @file comment.
template<class AccT>
struct AdaptiveSampling
{
    static constexpr bool kOnFaces = false; ///< (the points inside a cell are not on faces)
    static constexpr bool kRegular = false;
    static constexpr bool kHasStep = false; ///< (its spacing follows `err`, per cell)
    const AccT* acc = nullptr;
    const ExactTransfer* tf = nullptr;
    openvdb::CoordBBox domain;
    double err = 0.01;        ///< classified change per opacity unit of path per segment
    double invUnit = 1.0;     ///< 1 / opacity unit (world)
    int maxSegments = 64;     ///< per cell

    static const char* name() { return "adaptive"; }

    /// How many equal segments the cell stretch [ta, tb] of @a ray gets.
    int segments(const IsRay& ray, double ta, double tb) const
    {
        const Vec3d pm = ray.pos(0.5 * (ta + tb));
        Coord base;
        for (int a = 0; a < 3; ++a) {
            const int lo = domain.min()[a], hi = std::max(domain.min()[a], domain.max()[a] - 1);
            base[a] = std::min(std::max(int(std::floor(pm[a])), lo), hi);
        }
        float v[2][2][2];
        detail::fetchCell(*acc, base, v);
        const float* f = &v[0][0][0];
        const auto [mn, mx] = std::minmax_element(f, f + 8);
        const double uA = tf->normalise(*mn), uB = tf->normalise(*mx);
        const double uLo = std::min(uA, uB), uHi = std::max(uA, uB);
        if (tf->transparentOver(uLo, uHi)) return 1;
        const double n = std::ceil(tf->variation(uLo, uHi) * (tb - ta) * invUnit / err);
        return int(std::min(std::max(n, 1.0), double(maxSegments)));
    }

    template<class F>
    void march(const IsRay& ray, double t0, double t1, F&& visit) const
    {
        bool first = true;
        double tPrev = t0;
        detail::marchPlanes(ray, t0, t1, 0b111, [&](double t, const Vec3d& p) {
            if (first) {
                first = false;
                tPrev = t;
                return bool(visit(t, p));
            }
            const int n = segments(ray, tPrev, t);
            for (int k = 1; k < n; ++k) {
                const double tk = tPrev + (t - tPrev) * (double(k) / double(n));
                if (!visit(tk, ray.pos(tk))) return false;
            }
            tPrev = t;
            return bool(visit(t, p));
        });
    }
};

} // namespace vdbc
