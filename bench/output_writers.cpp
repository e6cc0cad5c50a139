/// @file output_writers.cpp
/// @brief Times the writers of compare.exr and metrics.vdb on one run's outputs (issue 32: keep a
/// hand-written writer only if it wins >= 10 % of the default run's wall time).
///
///   output_writers RUN_DIR [REPEATS] [THREADS]
///
/// RUN_DIR holds a compare.exr and a metrics.vdb of a default `compare` run (any version: the
/// EXR's channels are read as float, the hit grids' counts turned back into voxel lists). Each
/// writer writes into RUN_DIR/.bench_* REPEATS times (default 7); printed: min, median and max
/// wall seconds of each, one line per writer:
///   exr.deflate.float   the libdeflate writer (OpenEXR Core), every channel FLOAT
///   exr.openexr.float   OpenEXR's Imf::OutputFile, every channel FLOAT (like for like)
///   exr.openexr.layout  OpenEXR's writer with compare.exr's layout: top-level RGBA, colour HALF
///   vdb.openvdb.hits    the hit grids (A, B, B-A) through io::File
///   vdb.parallel.hits   the same grids through the parallel writer
///   vdb.openvdb.images  hit grids and every 2D channel (--vdb-images) through io::File
///   vdb.parallel.images the same through the parallel writer

#include <vdbc/io/ExrIO.h>
#include <vdbc/io/GridIO.h>
#include <vdbc/pipeline/ResultFiles.h>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

namespace {

double seconds(const std::function<void()>& f)
{
    const auto t = std::chrono::steady_clock::now();
    f();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

void report(const char* name, int repeats, const std::function<void()>& f)
{
    std::vector<double> t;
    for (int i = 0; i < repeats; ++i) t.push_back(seconds(f));
    std::sort(t.begin(), t.end());
    std::printf("%-22s min %.4f  median %.4f  max %.4f s  (%d runs)\n", name, t.front(),
                t[t.size() / 2], t.back(), repeats);
    std::fflush(stdout);
}

std::vector<openvdb::Coord> voxelList(const openvdb::FloatGrid& grid)
{
    std::vector<openvdb::Coord> v;
    for (auto it = grid.cbeginValueOn(); it; ++it) {
        for (int k = 0; k < int(*it); ++k) v.push_back(it.getCoord());
    }
    return v;
}

} // namespace

int main(int argc, char** argv)
{
    if (argc < 2) {
        std::cerr << "usage: output_writers RUN_DIR [REPEATS] [THREADS]\n";
        return 2;
    }
    namespace fs = std::filesystem;
    const fs::path dir(argv[1]);
    const int repeats = argc > 2 ? std::max(1, std::atoi(argv[2])) : 7;
    const int threads = argc > 3 ? std::max(1, std::atoi(argv[3])) : 2;
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
    openvdb::initialize();

    vdbc::StringAttributes attrs;
    const vdbc::Image all = vdbc::readExr((dir / "compare.exr").string(), &attrs);
    // (the run's own top-level RGBA, if any, is dropped: it is added back by the layout)
    vdbc::Image sides = all;
    sides.channels.erase(std::remove_if(sides.channels.begin(), sides.channels.end(),
                                        [](const vdbc::Channel& c) { return c.name.find('.') == std::string::npos; }),
                         sides.channels.end());
    std::printf("%s: %dx%d, %zu channels; %d threads\n", dir.c_str(), all.width, all.height,
                sides.channels.size(), threads);

    const std::string exr = (dir / ".bench.exr").string();
    vdbc::ExrOptions floats;
    floats.threads = threads;
    report("exr.openexr.float", repeats, [&] { vdbc::writeExrFile(exr, sides, floats); });
    report("exr.openexr.layout", repeats, [&] {
        const std::vector<vdbc::Channel> top = vdbc::topLevelRgba(sides, "B");
        vdbc::ExrOptions o;
        o.threads = threads;
        o.halfChannels = vdbc::defaultHalfChannels(vdbc::channelNames(sides, top));
        vdbc::writeExrFile(exr, sides, o, top);
    });

    // The hit voxel lists, back from the run's hit grids
    openvdb::io::File in((dir / "metrics.vdb").string());
    in.open();
    std::vector<std::vector<openvdb::Coord>> lists;
    openvdb::math::Transform::Ptr transform;
    for (const char* name : {"A_tau0_hits", "B_tau0_hits"}) {
        auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(in.readGrid(name));
        if (!g) {
            std::cerr << "no grid " << name << " in metrics.vdb\n";
            return 1;
        }
        transform = g->transform().copy();
        lists.push_back(voxelList(*g));
    }
    in.close();
    std::printf("hit voxels: A %zu, B %zu\n", lists[0].size(), lists[1].size());
    vdbc::SideResult a, b;
    a.hitVoxels = {lists[0]};
    b.hitVoxels = {lists[1]};
    a.hitTransform = b.hitTransform = transform;
    const size_t n = sides.pixelCount();
    a.hitMask.assign(n, 1);
    b.hitMask.assign(n, 1);
    const vdbc::Channel* alpha = sides.find("A.A");
    const vdbc::Channel* alphaB = sides.find("B.A");
    for (size_t p = 0; p < n; ++p) {
        a.hitMask[p] = alpha && alpha->data[p] > 0 ? 1 : 0;
        b.hitMask[p] = alphaB && alphaB->data[p] > 0 ? 1 : 0;
    }
    const std::string vdb = (dir / ".bench.vdb").string();
    for (bool images : {false, true}) {
        vdbc::OutputSettings s;
        s.vdbImages = images;
        report(images ? "vdb.images" : "vdb.hits", repeats, [&] {
            const openvdb::GridPtrVec grids = vdbc::resultGrids(sides, a, &b, {0.11}, s);
            vdbc::writeVdb(vdb, grids, openvdb::MetaMap());
        });
    }
    fs::remove(exr);
    fs::remove(vdb);
    return 0;
}
