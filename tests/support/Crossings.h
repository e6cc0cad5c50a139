/// @file Crossings.h
/// @brief An independent, brute-force count of a ray's integer-plane crossings (tests only).
#pragma once

#include <vdbc/integrate/Sampling.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace vdbc {
namespace test {

/// Every t in [t0, t1] where the ray crosses an integer plane of an axis in @a axisMask
/// (bit a = axis a), plus t0 and t1, merged when closer than 1e-7: enumerates the planes of
/// each axis between the end points, sorts, and counts distinct times.
inline size_t countPlaneCrossings(const IsRay& r, double t0, double t1, int axisMask = 0b111)
{
    std::vector<double> ts{t0, t1};
    for (int a = 0; a < 3; ++a) {
        if (!(axisMask & (1 << a)) || r.dir[a] == 0.0) continue;
        const double p0 = r.eye[a] + t0 * r.dir[a], p1 = r.eye[a] + t1 * r.dir[a];
        for (double plane = std::ceil(std::min(p0, p1) - 1e-12);
             plane <= std::max(p0, p1) + 1e-12; plane += 1.0) {
            ts.push_back((plane - r.eye[a]) / r.dir[a]);
        }
    }
    std::sort(ts.begin(), ts.end());
    size_t n = 0;
    double last = -1e300;
    for (double t : ts) {
        if (t < t0 - 1e-7 || t > t1 + 1e-7) continue;
        if (t - last > 1e-7) ++n;
        last = t;
    }
    return n;
}

} // namespace test
} // namespace vdbc
