/// @file make_blobs.cpp
/// @brief Benchmark scenes, deterministic (the same bytes on every machine).
///
///     make_blobs OUT.vdb [--size 1024] [--count 400] [--seed 1]
///         Gaussian blobs in a SIZE^3 index box (voxel size 1, background 0, fog volume "density"):
///         blob i has centre c_i, standard deviation s_i in [3, 9] voxels and peak p_i in
///         [0.5, 1]; its voxels lie within 3 s_i of c_i (value p_i exp(-r^2 / 2 s_i^2) >= ~0.011
///         p_i), overlapping blobs keep the maximum. Blobs 0 and 1 touch the corners (0,0,0) and
///         (SIZE-1,)^3, so the active bounding box is the whole SIZE^3 box while only ~1-2 % of it
///         is active (printed as activeFraction).
///     make_blobs --dense OUT.raw [--size 256]
///         A dense SIZE^3 u8 raw array (x fastest) in which every voxel is >= 16 (no empty space,
///         nothing for a renderer to skip): a smooth ellipsoidal falloff modulated by low-frequency
///         waves, values 16..255.
///
/// Randomness: Blobs.h.
#include "ArgList.h"
#include "Blobs.h"

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

namespace {

using vdbc_bench::Blob;
using vdbc_bench::Rng;

int makeDense(const std::string& out, int n)
{
    std::vector<uint8_t> data(size_t(n) * size_t(n) * size_t(n));
    const double c = 0.5 * (n - 1);
    tbb::parallel_for(0, n, [&](int k) {
        for (int j = 0; j < n; ++j) {
            for (int i = 0; i < n; ++i) {
                const double x = (i - c) / c, y = (j - c) / c, z = (k - c) / c; // [-1, 1]
                const double r2 = x * x / 0.8 + y * y / 0.6 + z * z / 0.9;
                const double wave = 0.5 + 0.5 * std::sin(7.0 * x + 2.0) * std::sin(5.0 * y - 1.0) *
                                              std::cos(6.0 * z + 0.5);
                const double f = std::exp(-1.5 * r2) * (0.6 + 0.4 * wave); // (0, 1]
                const double v = 16.0 + 239.0 * std::min(1.0, std::max(0.0, f));
                data[(size_t(k) * size_t(n) + size_t(j)) * size_t(n) + size_t(i)] =
                    uint8_t(std::lround(v));
            }
        }
    });
    std::ofstream f(out, std::ios::binary);
    f.write(reinterpret_cast<const char*>(data.data()), std::streamsize(data.size()));
    if (!f) {
        std::cerr << "make_blobs: cannot write " << out << "\n";
        return 3;
    }
    std::cout << "wrote=" << out << "\ndims=" << n << "," << n << "," << n << "\ntype=u8\n";
    return 0;
}

int makeBlobs(const std::string& out, int size, int count, uint64_t seed)
{
    Rng rng(seed);
    std::vector<Blob> blobs;
    for (int b = 0; b < count; ++b) {
        Blob blob;
        blob.s = rng.uniform(3.0, 9.0);
        blob.peak = rng.uniform(0.5, 1.0);
        const double r = 3.0 * blob.s;
        if (b == 0) {
            blob.c = openvdb::Vec3d(std::floor(r));
        } else if (b == 1) {
            blob.c = openvdb::Vec3d(double(size - 1) - std::floor(r));
        } else {
            for (int a = 0; a < 3; ++a) blob.c[a] = rng.uniform(r, double(size - 1) - r);
        }
        blobs.push_back(blob);
    }

    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.0f);
    vdbc_bench::splatBlobs(*grid, blobs, size);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    const openvdb::CoordBBox bbox = grid->evalActiveVoxelBoundingBox();
    const double fraction = double(grid->activeVoxelCount()) / (double(size) * size * size);
    openvdb::io::File file(out);
    file.write(openvdb::GridPtrVec{grid});
    file.close();
    std::cout << "wrote=" << out << "\nblobs=" << count << "\nactiveVoxels="
              << grid->activeVoxelCount() << "\nactiveFraction=" << fraction
              << "\nbbox=" << bbox.min() << "-" << bbox.max() << "\nmemUsage=" << grid->memUsage()
              << "\n";
    return 0;
}

} // namespace

int main(int argc, char** argv)
{
    std::string out;
    bool dense = false;
    int size = -1, count = 400;
    uint64_t seed = 1;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto next = [&] { return vdbc_bench::nextArg(argc, argv, i, "make_blobs"); };
        if (a == "--dense") dense = true;
        else if (a == "--size") size = std::stoi(next());
        else if (a == "--count") count = std::stoi(next());
        else if (a == "--seed") seed = std::stoull(next());
        else if (!a.empty() && a[0] == '-') {
            std::cerr << "usage: make_blobs OUT.vdb [--size N] [--count K] [--seed S]\n"
                         "       make_blobs --dense OUT.raw [--size N]\n";
            return 2;
        } else out = a;
    }
    if (out.empty()) {
        std::cerr << "make_blobs: no output file\n";
        return 2;
    }
    if (dense) return makeDense(out, size > 0 ? size : 256);
    return makeBlobs(out, size > 0 ? size : 1024, count, seed);
}
