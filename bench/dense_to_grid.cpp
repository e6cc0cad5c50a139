/// @file dense_to_grid.cpp
/// @brief The dense loaders' conversion, both paths side by side: copyDenseToGrid's leaves
/// against OpenVDB's copyFromDense (DenseCopy::Library), on a u8 raw array, alternating.
///
///   dense_to_grid RAW_U8 X,Y,Z [REPEATS] [THREADS]
///
/// Reads the array once, then converts it REPEATS times (default 5) each way, alternating,
/// and prints per path min / median / max wall seconds, the ratio of the medians, and whether
/// the two trees have the same leaf and tile counts.

#include "ArgList.h"

#include <vdbc/io/DenseToGrid.h>

#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <vector>

int main(int argc, char** argv)
{
    if (argc < 3) {
        std::cerr << "usage: dense_to_grid RAW_U8 X,Y,Z [REPEATS] [THREADS]\n";
        return 2;
    }
    const auto dims = vdbc_bench::parseList<int64_t, 3>(argv[2], "dims");
    const int repeats = argc > 3 ? std::max(1, std::atoi(argv[3])) : 5;
    const int threads = argc > 4 ? std::max(1, std::atoi(argv[4])) : 2;
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
    openvdb::initialize();
    const size_t n = size_t(dims[0] * dims[1] * dims[2]);
    std::vector<uint8_t> values(n);
    std::ifstream in(argv[1], std::ios::binary);
    if (!in.read(reinterpret_cast<char*>(values.data()), std::streamsize(n))) {
        std::cerr << "dense_to_grid: cannot read " << n << " bytes from " << argv[1] << "\n";
        return 2;
    }
    std::vector<double> t[2];
    openvdb::Index64 leaves[2] = {0, 0}, tiles[2] = {0, 0};
    for (int r = 0; r < repeats; ++r) {
        for (int how = 0; how < 2; ++how) {
            auto grid = openvdb::FloatGrid::create(0.0f);
            const auto start = std::chrono::steady_clock::now();
            vdbc::loader::copyDenseToGrid(values.data(), dims, *grid,
                                          how == 0 ? vdbc::loader::DenseCopy::Leaves
                                                   : vdbc::loader::DenseCopy::Library);
            t[how].push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
            leaves[how] = grid->tree().leafCount();
            tiles[how] = grid->tree().activeTileCount();
            // (the grid is freed outside the timing)
        }
    }
    double med[2];
    const char* names[2] = {"leaves (copyDenseToGrid)", "library (copyFromDense)"};
    for (int how = 0; how < 2; ++how) {
        std::sort(t[how].begin(), t[how].end());
        med[how] = t[how][t[how].size() / 2];
        std::printf("%-26s min %.4f  median %.4f  max %.4f s  (%d runs, %d threads)\n", names[how],
                    t[how].front(), med[how], t[how].back(), repeats, threads);
    }
    std::printf("library / leaves (medians) %.2fx; same leaf and tile counts: %s\n", med[1] / med[0],
                leaves[0] == leaves[1] && tiles[0] == tiles[1] ? "yes" : "NO");
    return leaves[0] == leaves[1] && tiles[0] == tiles[1] ? 0 : 1;
}
