/// diff_bench: the grid diff's speed targets (issue 34).
///
/// Builds two caches in a 1024^3 box: A with about 50 M active voxels in fully active leaves
/// (a deterministic hash picks 4.66 % of the 2 M leaf slots), B a copy of A whose values differ
/// in 1 % of the leaves (every voxel of those) or in every leaf (every voxel). Times, on TBB's
/// threads, best of N runs (wall and CPU seconds each the least over the runs):
///   diff      vdbc::diffGrids with the mask and difference grids built (what `diff` does)
///   diff (no grids)  the same numbers without the grids
///   full baseline  the per-voxel accessor loop over the union of the active voxels (the way
///             OpenVDB AX's CompareGrids works) producing diffGrids' results: the counts, moments,
///             value range, the histogram (a second accessor pass: its bins need max |d|) and,
///             with grids, the onlyA / onlyB / valueDiffers masks and the B - A grid written per
///             voxel through accessors. The bench checks that its results equal diffGrids' (the
///             grids voxel for voxel) and exits with 1 when they do not.
///   minimal baseline  the same loop computing counts and moments only (no histogram, no grids)
/// and prints the ratios, the peak resident memory (VmHWM) against the two grids' memUsage plus
/// the outputs', and the phases of diffGrids (GridDiffOptions::phases) of the best run.
/// Options: --leaves-fraction F (default 0.0466), --repeats N (default 3), --case some|every
/// (one case only: 1 % of the leaves differ, or every leaf), --files DIR (also time runDiff
/// from .vdb files written there: reading and writing included).
#include <vdbc/diff/DiffJob.h>
#include <vdbc/diff/GridDiff.h>
#include <vdbc/io/GridIO.h>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tree/LeafManager.h>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <ctime>
#include <fstream>
#include <limits>
#include <optional>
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

/// The minimal baseline's numbers: counts and moments only (no histogram, no grids)
struct Baseline
{
    uint64_t count = 0, differ = 0;
    double sum = 0, sumSq = 0, maxAbs = 0;
};

/// The union of the active voxels of both grids, as CompareGrids builds it
openvdb::MaskGrid::Ptr activeUnion(const FloatGrid& a, const FloatGrid& b)
{
    openvdb::MaskGrid::Ptr u = openvdb::MaskGrid::create();
    u->tree().topologyUnion(a.tree());
    u->tree().topologyUnion(b.tree());
    return u;
}

/// The minimal baseline: a per-voxel accessor loop over the union of the active voxels computing
/// counts and moments only
Baseline accessorLoop(const FloatGrid& a, const FloatGrid& b)
{
    openvdb::MaskGrid::Ptr u = activeUnion(a, b);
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

/// The full baseline's numbers: what diffGrids reports for these caches, computed voxel by voxel
struct FullBaseline
{
    uint64_t count = 0, both = 0, onlyA = 0, onlyB = 0, valueDiffers = 0, nonZero = 0;
    double sum = 0, sumAbs = 0, sumSq = 0, maxAbs = 0;
    Coord maxIjk{0};
    double vmin = std::numeric_limits<double>::infinity(), vmax = -std::numeric_limits<double>::infinity();
    std::vector<uint64_t> above, histogram;
    double pass1 = 0, merge = 0, pass2 = 0; ///< wall seconds of the phases
};

/// The full baseline: the per-voxel accessor loop over the union of the active voxels (the way
/// OpenVDB AX's CompareGrids works: a MaskGrid union, a LeafManager over its leaves, each voxel
/// read through one accessor per side, the difference masks written through accessors) producing
/// diffGrids' results for these caches: counts (both, onlyA, onlyB, valueDiffers beyond the
/// tolerances, voxels above each threshold), the moments of d = B - A with the first voxel of the
/// largest |d|, the value range, and, with @a grids, the onlyA / onlyB / valueDiffers masks and
/// the B - A grid (written per voxel through accessors into per-thread grids, then merged). The
/// histogram of |d| over [0, max |d|] (bin min(int(|d| / max * bins), bins - 1), d == 0 in bin 0)
/// needs the global max first: a second accessor pass over the union. Inactive values are not
/// read (the caches' leaves are fully active: diffGrids' inactiveDiffers is 0 too).
FullBaseline fullAccessorLoop(const FloatGrid& a, const FloatGrid& b, const vdbc::GridDiffOptions& opt,
                              vdbc::GridDiffGrids* grids)
{
    const auto t0 = Clock::now();
    openvdb::MaskGrid::Ptr u = activeUnion(a, b);
    openvdb::tree::LeafManager<const openvdb::MaskTree> leaves(u->tree());
    const size_t nLeaves = leaves.leafCount();
    const size_t nThr = opt.thresholds.size();
    std::vector<FullBaseline> perLeaf(nLeaves); // joined in leaf order: the first max wins ties
    struct Outputs
    {
        openvdb::MaskGrid::Ptr onlyA = openvdb::MaskGrid::create(), onlyB = openvdb::MaskGrid::create(),
                               differs = openvdb::MaskGrid::create();
        FloatGrid::Ptr diff = FloatGrid::create(0.0f);
    };
    tbb::enumerable_thread_specific<Outputs> outs;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nLeaves), [&](const tbb::blocked_range<size_t>& range) {
        FloatGrid::ConstUnsafeAccessor accA(a.tree()), accB(b.tree());
        Outputs* o = grids ? &outs.local() : nullptr;
        std::optional<openvdb::MaskGrid::Accessor> wA, wB, wD;
        std::optional<FloatGrid::Accessor> wDiff;
        if (o) {
            wA.emplace(o->onlyA->getAccessor());
            wB.emplace(o->onlyB->getAccessor());
            wD.emplace(o->differs->getAccessor());
            wDiff.emplace(o->diff->getAccessor());
        }
        for (size_t i = range.begin(); i != range.end(); ++i) {
            FullBaseline& s = perLeaf[i];
            s.above.assign(nThr, 0);
            for (auto it = leaves.leaf(i).cbeginValueOn(); it; ++it) {
                const Coord ijk = it.getCoord();
                const double va = double(accA.getValue(ijk)), vb = double(accB.getValue(ijk));
                const bool onA = accA.isValueOn(ijk), onB = accB.isValueOn(ijk);
                const double d = vb - va, ad = std::abs(d);
                if (s.count == 0 || ad > s.maxAbs) {
                    s.maxAbs = ad;
                    s.maxIjk = ijk;
                }
                ++s.count;
                s.sum += d;
                s.sumAbs += ad;
                s.sumSq += d * d;
                for (size_t t = 0; t < nThr; ++t) s.above[t] += ad > opt.thresholds[t];
                if (onA) s.vmin = std::min(s.vmin, va), s.vmax = std::max(s.vmax, va);
                if (onB) s.vmin = std::min(s.vmin, vb), s.vmax = std::max(s.vmax, vb);
                if (onA && onB) {
                    ++s.both;
                    if (ad > opt.absTol + opt.relTol * std::max(std::abs(va), std::abs(vb))) {
                        ++s.valueDiffers;
                        if (o) wD->setValueOn(ijk);
                    }
                } else if (onA) {
                    ++s.onlyA;
                    if (o) wA->setValueOn(ijk);
                } else {
                    ++s.onlyB;
                    if (o) wB->setValueOn(ijk);
                }
                if (ad != 0.0) {
                    ++s.nonZero;
                    if (o) wDiff->setValueOn(ijk, float(d));
                }
            }
        }
    });
    FullBaseline t;
    t.above.assign(nThr, 0);
    for (const FullBaseline& s : perLeaf) {
        if (s.count == 0) continue;
        if (t.count == 0 || s.maxAbs > t.maxAbs) {
            t.maxAbs = s.maxAbs;
            t.maxIjk = s.maxIjk;
        }
        t.count += s.count;
        t.both += s.both;
        t.onlyA += s.onlyA;
        t.onlyB += s.onlyB;
        t.valueDiffers += s.valueDiffers;
        t.nonZero += s.nonZero;
        t.sum += s.sum;
        t.sumAbs += s.sumAbs;
        t.sumSq += s.sumSq;
        t.vmin = std::min(t.vmin, s.vmin);
        t.vmax = std::max(t.vmax, s.vmax);
        for (size_t k = 0; k < nThr; ++k) t.above[k] += s.above[k];
    }
    const auto t1 = Clock::now();
    if (grids) { // the per-thread grids merged (their leaves are disjoint: moved, not copied)
        Outputs all;
        for (Outputs& o : outs) {
            all.onlyA->tree().merge(o.onlyA->tree());
            all.onlyB->tree().merge(o.onlyB->tree());
            all.differs->tree().merge(o.differs->tree());
            all.diff->tree().merge(o.diff->tree());
        }
        grids->onlyA = all.onlyA;
        grids->onlyB = all.onlyB;
        grids->valueDiffers = all.differs;
        grids->difference = all.diff;
    }
    const auto t2 = Clock::now();
    // Pass 2: the histogram, the bins known now
    const int bins = std::max(1, opt.histogramBins);
    const double maxAbs = t.maxAbs;
    using Hist = std::vector<uint64_t>;
    tbb::enumerable_thread_specific<Hist> hists(Hist(size_t(bins), 0));
    leaves.foreach([&](const openvdb::MaskTree::LeafNodeType& leaf, size_t) {
        Hist& h = hists.local();
        FloatGrid::ConstUnsafeAccessor accA(a.tree()), accB(b.tree());
        for (auto it = leaf.cbeginValueOn(); it; ++it) {
            const Coord ijk = it.getCoord();
            const double ad = std::abs(double(accB.getValue(ijk)) - double(accA.getValue(ijk)));
            if (std::isnan(ad)) continue;
            const int k = maxAbs > 0.0 ? std::min(int(ad / maxAbs * bins), bins - 1) : 0;
            ++h[size_t(k)];
        }
    });
    t.histogram.assign(size_t(bins), 0);
    for (const Hist& h : hists) {
        for (size_t k = 0; k < h.size(); ++k) t.histogram[k] += h[k];
    }
    const auto t3 = Clock::now();
    t.pass1 = std::chrono::duration<double>(t1 - t0).count();
    t.merge = std::chrono::duration<double>(t2 - t1).count();
    t.pass2 = std::chrono::duration<double>(t3 - t2).count();
    return t;
}

/// Equal to the last bit: the same active voxels with the same values (NaN never occurs here)
template<typename GridT>
bool sameVoxels(const GridT& x, const GridT& y)
{
    if (x.activeVoxelCount() != y.activeVoxelCount()) return false;
    openvdb::tree::LeafManager<const typename GridT::TreeType> leaves(x.tree());
    std::atomic<bool> same{x.tree().hasActiveTiles() == y.tree().hasActiveTiles()};
    leaves.foreach([&](const typename GridT::TreeType::LeafNodeType& leaf, size_t) {
        typename GridT::ConstUnsafeAccessor acc(y.tree());
        for (auto it = leaf.cbeginValueOn(); it && same; ++it) {
            typename GridT::ValueType v;
            if (!acc.probeValue(it.getCoord(), v) || !(v == *it)) same = false;
        }
    });
    return same;
}

/// Checks that the full baseline gave diffGrids' results: counts, max and its voxel, value range,
/// histogram and grids exactly; the sums (taken in another order) to 1e-12 relative. Prints each
/// mismatch; @return whether all agree.
bool sameResults(const vdbc::GridDiffResult& r, const vdbc::GridDiffGrids* grids, const FullBaseline& f,
                 const vdbc::GridDiffGrids* fg)
{
    bool ok = true;
    auto check = [&](const char* what, bool same) {
        if (!same) std::printf("  MISMATCH: %s\n", what);
        ok = ok && same;
    };
    auto near = [](double x, double y) { return std::abs(x - y) <= 1e-12 * std::max(std::abs(x), std::abs(y)); };
    const double n = double(f.count);
    check("union", r.d.count == f.count);
    check("both / onlyA / onlyB", r.both == f.both && r.onlyA == f.onlyA && r.onlyB == f.onlyB);
    check("valueDiffers", r.valueDiffers == f.valueDiffers);
    check("inactiveDiffers (0: fully active leaves)", r.inactiveDiffers == 0 && r.inactiveTilesDiffer == 0);
    check("voxels above the thresholds", r.countAbove == f.above);
    check("max |d| and its voxel", r.d.maxAbs == f.maxAbs && r.d.maxIjk == f.maxIjk);
    check("mean, mean |d|, RMS", near(r.d.mean, f.sum / n) && near(r.d.meanAbs, f.sumAbs / n) &&
                                     near(r.d.rms, std::sqrt(f.sumSq / n)));
    check("value range", r.valueMin == f.vmin && r.valueMax == f.vmax);
    check("histogram", r.histogramMax == f.maxAbs && r.histogram == f.histogram);
    if (grids && fg) {
        check("difference grid", sameVoxels(*grids->difference, *fg->difference));
        check("onlyA grid", sameVoxels(*grids->onlyA, *fg->onlyA));
        check("onlyB grid", sameVoxels(*grids->onlyB, *fg->onlyB));
        check("valueDiffers grid", sameVoxels(*grids->valueDiffers, *fg->valueDiffers));
    }
    return ok;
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
    bool allSame = true;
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
        vdbc::GridDiffGrids baseGrids;
        FullBaseline full, fullNoGrids;
        const Times tFull = best(repeats, [&] {
            baseGrids = vdbc::GridDiffGrids(); // the previous run's outputs freed (inside the timing)
            full = fullAccessorLoop(*a, *b, opt, &baseGrids);
        });
        const Times tFullNoGrids = best(repeats, [&] { fullNoGrids = fullAccessorLoop(*a, *b, opt, nullptr); });
        Baseline base;
        const Times tBase = best(repeats, [&] { base = accessorLoop(*a, *b); });
        const vdbc::GridDiffResult rGrids = vdbc::diffGrids(a, b, opt, &grids);
        const bool same = sameResults(rGrids, &grids, full, &baseGrids) && sameResults(r, nullptr, fullNoGrids, nullptr);
        allSame = allSame && same;
        std::printf("\n%s: union %llu voxels, %llu values differ (full baseline %llu, minimal %llu), "
                    "%llu identical leaves\n",
                    everyLeaf ? "every leaf differs" : "1 % of the leaves differ",
                    (unsigned long long)r.d.count, (unsigned long long)r.valueDiffers,
                    (unsigned long long)full.valueDiffers, (unsigned long long)base.differ,
                    (unsigned long long)r.leavesIdentical);
        std::printf("  full baseline's results = diffGrids': %s (counts, max |d| and its voxel, value range, "
                    "histogram, the four grids voxel for voxel exactly; the sums to 1e-12)\n",
                    same ? "yes" : "NO");
        std::printf("  wall: diff (grids) %.3f s   diff (no grids) %.3f s   full baseline (grids) %.3f s   "
                    "full baseline (no grids) %.3f s   minimal baseline %.3f s\n",
                    tDiff.wall, tNoGrids.wall, tFull.wall, tFullNoGrids.wall, tBase.wall);
        std::printf("  CPU:  diff (grids) %.3f s   diff (no grids) %.3f s   full baseline (grids) %.3f s   "
                    "full baseline (no grids) %.3f s   minimal baseline %.3f s\n",
                    tDiff.cpu, tNoGrids.cpu, tFull.cpu, tFullNoGrids.cpu, tBase.cpu);
        std::printf("  speed-up against the full baseline (same results): %.1fx with grids, %.1fx without "
                    "(CPU %.1fx, %.1fx)\n",
                    tFull.wall / tDiff.wall, tFullNoGrids.wall / tNoGrids.wall, tFull.cpu / tDiff.cpu,
                    tFullNoGrids.cpu / tNoGrids.cpu);
        std::printf("  speed-up against the minimal baseline (counts and moments only): %.1fx with grids, "
                    "%.1fx without (CPU %.1fx, %.1fx)\n",
                    tBase.wall / tDiff.wall, tBase.wall / tNoGrids.wall, tBase.cpu / tDiff.cpu,
                    tBase.cpu / tNoGrids.cpu);
        std::printf("    full baseline's phases (last run with grids): pass 1 %.4f  merge %.4f  histogram "
                    "pass %.4f s\n",
                    full.pass1, full.merge, full.pass2);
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
            // diff.vdb's four grids written by io::File alone, then with their leaves encoded on
            // every worker (io/LeafBufferWriter.h): the same bytes but for the header's UUID
            const openvdb::GridPtrVec outGrids = {grids.difference, grids.onlyA, grids.onlyB, grids.valueDiffers};
            for (size_t k = 0; k < outGrids.size(); ++k) outGrids[k]->setName("g" + std::to_string(k));
            const std::string outVdb = filesDir + "/write_bench.vdb";
            const Times tSerial = best(repeats, [&] {
                vdbc::writeVdb(outVdb, outGrids, openvdb::MetaMap(), vdbc::LeafBuffers::Serial);
            });
            const Times tParallel = best(repeats, [&] {
                vdbc::writeVdb(outVdb, outGrids, openvdb::MetaMap(), vdbc::LeafBuffers::Parallel);
            });
            std::printf("  writing diff.vdb's grids (%.0f MB): io::File alone %.3f s wall / %.3f s CPU, leaves "
                        "encoded in parallel %.3f s / %.3f s (%.2fx wall)\n",
                        std::filesystem::file_size(outVdb) / 1e6, tSerial.wall, tSerial.cpu, tParallel.wall,
                        tParallel.cpu, tSerial.wall / tParallel.wall);
            std::filesystem::remove(outVdb);
            const Times tJob = best(1, [&] { vdbc::runDiff(job); });
            std::printf("  runDiff from files (read both, diff, write diff.vdb, summary, plot): %.3f s wall, "
                        "%.3f s CPU\n",
                        tJob.wall, tJob.cpu);
        }
    }
    return allSame ? 0 : 1;
}
