/// @file Blobs.h
/// @brief Deterministic Gaussian blobs in an index box, shared by make_blobs and make_sequence.
///
/// Randomness: std::mt19937_64 (its output sequence is fixed by the C++ standard) mapped to
/// [0, 1) by hand (std::uniform_real_distribution is implementation-defined), so the same seed
/// gives the same bytes on every machine.
#pragma once

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace vdbc_bench {

struct Rng
{
    std::mt19937_64 gen;
    explicit Rng(uint64_t seed) : gen(seed) {}
    double uniform() { return double(gen() >> 11) * (1.0 / 9007199254740992.0); } // [0, 1)
    double uniform(double a, double b) { return a + (b - a) * uniform(); }
};

/// Centre c (index space), standard deviation s (voxels), peak value
struct Blob
{
    openvdb::Vec3d c;
    double s, peak;
};

/// Adds every blob to @a grid within the index box [0, size)^3: the voxels within 3 s of c get
/// peak exp(-r^2 / 2 s^2) (>= ~0.011 peak), overlapping blobs keep the maximum (in the order
/// given; the result does not depend on it).
inline void splatBlobs(openvdb::FloatGrid& grid, const std::vector<Blob>& blobs, int size)
{
    auto acc = grid.getAccessor();
    for (const Blob& b : blobs) {
        const double r = 3.0 * b.s;
        const openvdb::Coord lo = openvdb::Coord::ceil(b.c - openvdb::Vec3d(r));
        const openvdb::Coord hi = openvdb::Coord::floor(b.c + openvdb::Vec3d(r));
        const double inv2s2 = 1.0 / (2.0 * b.s * b.s);
        for (int k = std::max(0, lo.z()); k <= std::min(size - 1, hi.z()); ++k) {
            for (int j = std::max(0, lo.y()); j <= std::min(size - 1, hi.y()); ++j) {
                for (int i = std::max(0, lo.x()); i <= std::min(size - 1, hi.x()); ++i) {
                    const double d2 = (openvdb::Vec3d(i, j, k) - b.c).lengthSqr();
                    if (d2 > r * r) continue;
                    const float v = float(b.peak * std::exp(-d2 * inv2s2));
                    const openvdb::Coord ijk(i, j, k);
                    if (v > acc.getValue(ijk)) acc.setValue(ijk, v);
                }
            }
        }
    }
}

} // namespace vdbc_bench
