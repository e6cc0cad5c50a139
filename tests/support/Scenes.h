/// @file Scenes.h
/// @brief Analytic test volumes with closed-form answers, built in memory.
#pragma once

#include <vdbc/VolumeLoader.h>

#include <functional>
#include <vector>

namespace vdbc {
namespace test {

/// A dense N0 x N1 x N2 volume with value f(i, j, k) at voxel (i, j, k), voxel size @a vs.
inline vdbc::Volume denseVolume(int n0, int n1, int n2,
                                const std::function<float(int, int, int)>& f, double vs = 1.0,
                                std::array<double, 3> origin = {0, 0, 0})
{
    std::vector<float> v(size_t(n0) * n1 * n2);
    for (int k = 0; k < n2; ++k)
        for (int j = 0; j < n1; ++j)
            for (int i = 0; i < n0; ++i) v[(size_t(k) * n1 + j) * n0 + i] = f(i, j, k);
    return vdbc::volumeFromDense(v.data(), {n0, n1, n2}, {vs, vs, vs}, origin,
                                 vdbc::NanPolicy::Error, "memory", "raw", "f32");
}

/// Constant value @a c in an N^3 box.
inline vdbc::Volume constantBox(int n, float c, double vs = 1.0)
{
    return denseVolume(n, n, n, [c](int, int, int) { return c; }, vs);
}

} // namespace test
} // namespace vdbc
