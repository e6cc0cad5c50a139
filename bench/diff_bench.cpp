/// diff_bench: the grid diff's speed targets (issue 34).
///
/// Builds two caches in a 1024^3 box: A with about 50 M active voxels in fully active leaves
/// (a deterministic hash picks 4.66 % of the 2 M leaf slots), B a copy of A whose values differ
/// in 1 % of the leaves (every voxel of those) or in every leaf (every voxel). Times, on TBB's
/// threads:
///   diff      vdbc::diffGrids with the mask and difference grids built (what `diff` does)
///   diff-nogrids  the same numbers without the grids
///   accessor  the baseline: the union of the active voxels (a MaskGrid topology union), then a
///             per-voxel loop over it with one accessor per side per task, the same statistics
///             (the way OpenVDB's CompareGrids works)
/// and prints the ratio, the peak resident memory (VmHWM) against the two grids' memUsage plus
/// the outputs', and the phases of diffGrids (GridDiffOptions::phases) of the best run.
/// Options: --leaves-fraction F (default 0.0466), --repeats N (default 3), --case some|every
/// (one case only: 1 % of the leaves differ, or every leaf), --files DIR (also time runDiff
/// from .vdb files written there: reading and writing included).
#include <vdbc/diff/DiffJob.h>
#include <vdbc/diff/GridDiff.h>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tree/LeafManager.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <string>
#include <vector>

namespace {

using openvdb::Coord;
using openvdb::FloatGrid;
using Clock = std::chrono::steady_clock;

uint64_t mix(uint64_t x)
{
    x ^= x >> 33;
    x *= 0xff51afd7ed558ccdULL;
    x ^= x >> 33;
    x *= 0xc4ceb9fe1a85ec53ULL;
    x ^= x >> 33;
    return x;
}

double uniform(uint64_t h) { return double(mix(h) >> 11) * (1.0 / 9007199254740992.0); }

/// A: fully active leaves at the leaf slots the hash picks, values from the hash
FloatGrid::Ptr makeA(double fraction)
{
    auto grid = FloatGrid::create(0.0f);
    grid->setName("density");
    using LeafT = FloatGrid::TreeType::LeafNodeType;
    std::vector<Coord> origins;
    for (int k = 0; k < 128; ++k)
        for (int j = 0; j < 128; ++j)
            for (int i = 0; i < 128; ++i) {
                if (uniform((uint64_t(k) << 16 | uint64_t(j) << 8 | uint64_t(i)) + 1) < fraction) {
                    origins.emplace_back(i * 8, j * 8, k * 8);
                }
            }
    std::vector<LeafT*> leaves(origins.size());
    tbb::parallel_for(size_t(0), origins.size(), [&](size_t n) {
        auto* leaf = new LeafT(origins[n], 0.0f, true);
        float* v = leaf->buffer().data();
        for (openvdb::Index m = 0; m < LeafT::SIZE; ++m) v[m] = float(uniform(n * 512 + m));
        leaves[n] = leaf;
    });
    for (LeafT* leaf : leaves) grid->tree().addLeaf(leaf);
    return grid;
}

/// B: A with every value of the chosen leaves changed (every leaf when @a everyLeaf)
FloatGrid::Ptr makeB(const FloatGrid& a, bool everyLeaf)
{
    auto b = a.deepCopy();
    openvdb::tree::LeafManager<FloatGrid::TreeType> leaves(b->tree());
    leaves.foreach([&](FloatGrid::TreeType::LeafNodeType& leaf, size_t n) {
        if (!everyLeaf && uniform(n * 7919 + 13) >= 0.01) return;
        float* v = leaf.buffer().data();
        for (openvdb::Index m = 0; m < 512; ++m) v[m] += 1e-3f * float(uniform(n * 131 + m));
    });
    return b;
}

struct Baseline
{
    uint64_t count = 0, differ = 0;
    double sum = 0, sumSq = 0, maxAbs = 0;
};

/// The per-voxel accessor loop over the union of the active voxels
Baseline accessorLoop(const FloatGrid& a, const FloatGrid& b)
{
    openvdb::MaskGrid::Ptr u = openvdb::MaskGrid::create();
    u->tree().topologyUnion(a.tree());
    u->tree().topologyUnion(b.tree());
    openvdb::tree::LeafManager<const openvdb::MaskTree> leaves(u->tree());
    tbb::enumerable_thread_specific<Baseline> local;
    leaves.foreach([&](const openvdb::MaskTree::LeafNodeType& leaf, size_t) {
        Baseline& s = local.local();
        FloatGrid::ConstUnsafeAccessor accA(a.tree()), accB(b.tree());
        for (auto it = leaf.cbeginValueOn(); it; ++it) {
            const Coord ijk = it.getCoord();
            const double d = double(accB.getValue(ijk)) - double(accA.getValue(ijk));
            const bool onA = accA.isValueOn(ijk), onB = accB.isValueOn(ijk);
            ++s.count;
            s.differ += (onA && onB && d != 0.0);
            s.sum += d;
            s.sumSq += d * d;
            s.maxAbs = std::max(s.maxAbs, std::abs(d));
        }
    });
    Baseline t;
    for (const Baseline& s : local) {
        t.count += s.count;
        t.differ += s.differ;
        t.sum += s.sum;
        t.sumSq += s.sumSq;
        t.maxAbs = std::max(t.maxAbs, s.maxAbs);
    }
    return t;
}

long peakKb()
{
    std::ifstream f("/proc/self/status");
    std::string line;
    while (std::getline(f, line)) {
        if (line.rfind("VmHWM:", 0) == 0) return std::atol(line.c_str() + 6);
    }
    return -1;
}

/// CPU seconds of the process (all threads): on a shared machine a steadier measure of the work
/// than the wall clock
double cpuSeconds()
{
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

/// Wall and CPU seconds of a run
struct Times
{
    double wall = 1e30, cpu = 1e30;
};

/// The best of @a repeats runs of f (wall and CPU time each the least over the runs)
template<typename F>
Times best(int repeats, F&& f)
{
    Times t;
    for (int r = 0; r < repeats; ++r) {
        const auto t0 = Clock::now();
        const double c0 = cpuSeconds();
        f();
        t.cpu = std::min(t.cpu, cpuSeconds() - c0);
        t.wall = std::min(t.wall, std::chrono::duration<double>(Clock::now() - t0).count());
    }
    return t;
}

/// diffGrids best of @a repeats, with the phases of the best run (wall clock) in @a phases
Times timeDiff(int repeats, const FloatGrid::Ptr& a, const FloatGrid::Ptr& b, vdbc::GridDiffOptions opt,
                vdbc::GridDiffGrids* grids, vdbc::GridDiffResult& r, vdbc::DiffPhaseTimes& phases)
{
    vdbc::DiffPhaseTimes times;
    opt.phases = &times;
    Times t;
    for (int k = 0; k < repeats; ++k) {
        if (grids) *grids = vdbc::GridDiffGrids(); // the previous outputs freed outside the timing
        const auto t0 = Clock::now();
        const double c0 = cpuSeconds();
        r = vdbc::diffGrids(a, b, opt, grids);
        t.cpu = std::min(t.cpu, cpuSeconds() - c0);
        const double s = std::chrono::duration<double>(Clock::now() - t0).count();
        if (s < t.wall) {
            t.wall = s;
            phases = times;
        }
    }
    return t;
}

void printPhases(const char* what, const vdbc::DiffPhaseTimes& p)
{
    std::printf("    phases (%s): setup %.4f  walk %.4f  leaves %.4f  histogram %.4f  assembly %.4f  "
                "(total %.4f s)\n",
                what, p.setup, p.walk, p.leaves, p.histogram, p.assembly, p.total);
}

} // namespace

int main(int argc, char** argv)
{
    double fraction = 0.0466;
    int repeats = 3;
    std::string filesDir, only;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        if (arg == "--leaves-fraction" && i + 1 < argc) fraction = std::atof(argv[++i]);
        else if (arg == "--repeats" && i + 1 < argc) repeats = std::atoi(argv[++i]);
        else if (arg == "--files" && i + 1 < argc) filesDir = argv[++i];
        else if (arg == "--case" && i + 1 < argc && (std::strcmp(argv[i + 1], "some") == 0 ||
                                                     std::strcmp(argv[i + 1], "every") == 0)) {
            only = argv[++i];
        } else {
            std::fprintf(stderr, "usage: diff_bench [--leaves-fraction F] [--repeats N] [--files DIR] "
                                 "[--case some|every]\n");
            return 2;
        }
    }
    openvdb::initialize();
    const auto tb = Clock::now();
    FloatGrid::Ptr a = makeA(fraction);
    std::printf("threads %d; A: %llu active voxels in %llu leaves (1024^3 box), %.0f MB; built in %.2f s\n",
                tbb::this_task_arena::max_concurrency(), (unsigned long long)a->activeVoxelCount(),
                (unsigned long long)a->tree().leafCount(), a->memUsage() / 1e6,
                std::chrono::duration<double>(Clock::now() - tb).count());
    for (const bool everyLeaf : {false, true}) {
        if (!only.empty() && everyLeaf != (only == "every")) continue;
        FloatGrid::Ptr b = makeB(*a, everyLeaf);
        const long before = peakKb();
        vdbc::GridDiffResult r;
        vdbc::GridDiffGrids grids;
        vdbc::GridDiffOptions opt;
        opt.thresholds = {1e-6, 1e-6};
        vdbc::DiffPhaseTimes phasesGrids, phasesNoGrids;
        const Times tDiff = timeDiff(repeats, a, b, opt, &grids, r, phasesGrids);
        const long afterDiff = peakKb();
        double outMb = 0;
        for (const openvdb::GridBase::Ptr& g :
             {openvdb::GridBase::Ptr(grids.difference), openvdb::GridBase::Ptr(grids.onlyA),
              openvdb::GridBase::Ptr(grids.onlyB), openvdb::GridBase::Ptr(grids.valueDiffers)}) {
            outMb += g->memUsage() / 1e6;
        }
        const Times tNoGrids = timeDiff(repeats, a, b, opt, nullptr, r, phasesNoGrids);
        Baseline base;
        const Times tBase = best(repeats, [&] { base = accessorLoop(*a, *b); });
        std::printf("\n%s: union %llu voxels, %llu values differ (baseline %llu), %llu identical leaves\n",
                    everyLeaf ? "every leaf differs" : "1 % of the leaves differ",
                    (unsigned long long)r.d.count, (unsigned long long)r.valueDiffers,
                    (unsigned long long)base.differ, (unsigned long long)r.leavesIdentical);
        std::printf("  wall: diff (grids built) %.3f s   diff (no grids) %.3f s   accessor loop %.3f s\n",
                    tDiff.wall, tNoGrids.wall, tBase.wall);
        std::printf("  speed-up: %.1fx (with grids), %.1fx (without)\n", tBase.wall / tDiff.wall,
                    tBase.wall / tNoGrids.wall);
        std::printf("  CPU (both threads): diff (grids built) %.3f s   diff (no grids) %.3f s   accessor loop %.3f s"
                    " -> %.1fx, %.1fx\n",
                    tDiff.cpu, tNoGrids.cpu, tBase.cpu, tBase.cpu / tDiff.cpu, tBase.cpu / tNoGrids.cpu);
        printPhases("grids", phasesGrids);
        printPhases("no grids", phasesNoGrids);
        std::printf("  memory: A %.0f MB + B %.0f MB, outputs %.1f MB; peak RSS before the diff %.0f MB, "
                    "after %.0f MB\n",
                    a->memUsage() / 1e6, b->memUsage() / 1e6, outMb, before / 1e3, afterDiff / 1e3);
        if (!filesDir.empty()) {
            const std::string pa = filesDir + "/bench_a.vdb", pb = filesDir + "/bench_b.vdb";
            openvdb::io::File(pa).write({a});
            openvdb::io::File(pb).write({b});
            vdbc::DiffJob job;
            job.pathA = pa;
            job.pathB = pb;
            job.outDir = filesDir + "/out";
            job.writePlots = true;
            const Times tJob = best(1, [&] { vdbc::runDiff(job); });
            std::printf("  runDiff from files (read both, diff, write diff.vdb, summary, plot): %.3f s wall, "
                        "%.3f s CPU\n",
                        tJob.wall, tJob.cpu);
        }
    }
    return 0;
}
