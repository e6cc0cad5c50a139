/// @file make_sequence.cpp
/// @brief Two deterministic frame sequences of a sparse cache, A and B, for the sequence and
/// tile benchmark (bench/sequence_bench.sh, docs/BENCHMARKS.md "Sequences and tiles").
///
///     make_sequence OUT_DIR [--frames 100] [--first 1] [--size 1024] [--count 400] [--seed 7]
///                   [--shift 4]
///         OUT_DIR/A/blobs.NNNN.vdb and OUT_DIR/B/blobs.NNNN.vdb, frames FIRST .. FIRST+FRAMES-1
///         (four digits): one float fog grid "density" each (voxel size 1, background 0) of
///         COUNT Gaussian blobs in the SIZE^3 index box (Blobs.h: sigma in [3, 9] voxels, peak
///         in [0.5, 1], cut at 3 sigma, the maximum where they overlap). Blobs 0 and 1 sit in the
///         corners (0,0,0) and (SIZE-1,)^3 in every frame, so the active bounding box is the whole
///         box; every other blob i moves smoothly with the frame index t (from 0): on each axis a
///         its centre is c_ia + m_ia sin(2 pi t / P_ia + phi_ia), amplitude m_ia in [0, 24]
///         voxels, period P_ia in [40, 160] frames, and it stays inside the box.
///         B is A with blob 2 moved by SHIFT voxels along x in every frame (a small, local
///         change of every frame). A frame whose two files exist is kept (files are written
///         beside and renamed, so an existing file is complete): a stopped run resumes.
///         Prints per frame the active voxel count and fraction.
#include "ArgList.h"
#include "Blobs.h"

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using vdbc_bench::Blob;

struct Moving
{
    Blob base;
    openvdb::Vec3d amplitude{0.0}, period{1.0}, phase{0.0};
};

std::vector<Moving> makeBlobs(int size, int count, uint64_t seed)
{
    constexpr double kMaxAmplitude = 24.0;
    vdbc_bench::Rng rng(seed);
    std::vector<Moving> blobs;
    for (int b = 0; b < count; ++b) {
        Moving m;
        m.base.s = rng.uniform(3.0, 9.0);
        m.base.peak = rng.uniform(0.5, 1.0);
        const double r = 3.0 * m.base.s;
        if (b == 0) {
            m.base.c = openvdb::Vec3d(std::floor(r));
        } else if (b == 1) {
            m.base.c = openvdb::Vec3d(double(size - 1) - std::floor(r));
        } else {
            const double margin = r + kMaxAmplitude;
            for (int a = 0; a < 3; ++a) {
                m.base.c[a] = rng.uniform(margin, double(size - 1) - margin);
                m.amplitude[a] = rng.uniform(0.0, kMaxAmplitude);
                m.period[a] = rng.uniform(40.0, 160.0);
                m.phase[a] = rng.uniform(0.0, 2.0 * M_PI);
            }
        }
        blobs.push_back(m);
    }
    return blobs;
}

/// The blobs of frame index @a t (from 0), blob 2 moved by @a shift voxels along x
std::vector<Blob> frameBlobs(const std::vector<Moving>& blobs, int t, double shift)
{
    std::vector<Blob> out;
    for (size_t i = 0; i < blobs.size(); ++i) {
        Blob b = blobs[i].base;
        for (int a = 0; a < 3; ++a) {
            b.c[a] += blobs[i].amplitude[a] * std::sin(2.0 * M_PI * t / blobs[i].period[a] + blobs[i].phase[a]);
        }
        if (i == 2) b.c[0] += shift;
        out.push_back(b);
    }
    return out;
}

/// Writes the grid of @a blobs to @a path (beside, then renamed); returns its active voxels
openvdb::Index64 writeFrame(const std::string& path, const std::vector<Blob>& blobs, int size)
{
    auto grid = openvdb::FloatGrid::create(0.0f);
    vdbc_bench::splatBlobs(*grid, blobs, size);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    const std::string tmp = path + ".tmp";
    openvdb::io::File file(tmp);
    file.write(openvdb::GridPtrVec{grid});
    file.close();
    fs::rename(tmp, path);
    return grid->activeVoxelCount();
}

} // namespace

int main(int argc, char** argv)
{
    std::string out;
    int frames = 100, first = 1, size = 1024, count = 400;
    uint64_t seed = 7;
    double shift = 4.0;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto next = [&] { return vdbc_bench::nextArg(argc, argv, i, "make_sequence"); };
        if (a == "--frames") frames = std::stoi(next());
        else if (a == "--first") first = std::stoi(next());
        else if (a == "--size") size = std::stoi(next());
        else if (a == "--count") count = std::stoi(next());
        else if (a == "--seed") seed = std::stoull(next());
        else if (a == "--shift") shift = std::stod(next());
        else if (!a.empty() && a[0] == '-') {
            std::cerr << "usage: make_sequence OUT_DIR [--frames N] [--first F] [--size N] [--count K] "
                         "[--seed S] [--shift VOXELS]\n";
            return 2;
        } else out = a;
    }
    if (out.empty() || frames < 1 || size < 64 || count < 3) {
        std::cerr << "make_sequence: needs OUT_DIR, --frames >= 1, --size >= 64, --count >= 3\n";
        return 2;
    }
    openvdb::initialize();
    fs::create_directories(fs::path(out) / "A");
    fs::create_directories(fs::path(out) / "B");
    const std::vector<Moving> blobs = makeBlobs(size, count, seed);
    const double boxVoxels = double(size) * size * size;
    for (int t = 0; t < frames; ++t) {
        char name[32];
        std::snprintf(name, sizeof name, "blobs.%04d.vdb", first + t);
        const std::string a = (fs::path(out) / "A" / name).string(), b = (fs::path(out) / "B" / name).string();
        if (fs::exists(a) && fs::exists(b)) continue;
        const openvdb::Index64 na = writeFrame(a, frameBlobs(blobs, t, 0.0), size);
        const openvdb::Index64 nb = writeFrame(b, frameBlobs(blobs, t, shift), size);
        std::cout << "frame=" << first + t << " activeA=" << na << " activeB=" << nb
                  << " activeFractionA=" << double(na) / boxVoxels << std::endl;
    }
    std::cout << "wrote=" << out << "/A,B blobs.####.vdb frames " << first << "-" << first + frames - 1 << "\n";
    return 0;
}
