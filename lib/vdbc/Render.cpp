#include "Render.h"

#include "Exceptions.h"

#include <tbb/blocked_range2d.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>

namespace vdbc {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr int kTile = 16;

// Offsets of the fixed channels within a side's channel list
enum FixedChannel { kR, kG, kB, kA, kNSamples, kMinValue, kMaxValue, kEntry, kExit, kNumFixed };
constexpr int kPerTau = 4; // samples, eyeDist, volDist, reached

/// Store one ray's record into the planes at pixel index @a p.
void storeRecord(const RayRecord& rec, int numTau, float* const* planes, size_t p)
{
    planes[kR][p] = rec.color.r;
    planes[kG][p] = rec.color.g;
    planes[kB][p] = rec.color.b;
    planes[kA][p] = rec.color.a;
    planes[kNSamples][p] = float(rec.nSamples);
    planes[kMinValue][p] = rec.hit ? rec.minValue : kNaN;
    planes[kMaxValue][p] = rec.hit ? rec.maxValue : kNaN;
    planes[kEntry][p] = rec.hit ? float(rec.entry) : kNaN;
    planes[kExit][p] = rec.hit ? float(rec.exit) : kNaN;
    for (int i = 0; i < numTau; ++i) {
        const ThresholdRecord& t = rec.tau[i];
        float* const* q = planes + kNumFixed + kPerTau * i;
        q[0][p] = t.reached ? float(t.samples) : kNaN;
        q[1][p] = t.reached ? float(t.eyeDist) : kNaN;
        q[2][p] = t.reached ? float(t.volDist) : kNaN;
        q[3][p] = t.reached ? 1.0f : 0.0f;
    }
}

} // namespace

std::vector<std::string> sideChannelNames(int numThresholds)
{
    std::vector<std::string> names = {"R",        "G",        "B",         "A",       "nSamples",
                                      "minValue", "maxValue", "entryDist", "exitDist"};
    for (int i = 0; i < numThresholds; ++i) {
        const std::string t = "tau" + std::to_string(i) + ".";
        for (const char* n : {"samples", "eyeDist", "volDist", "reached"}) names.push_back(t + n);
    }
    return names;
}

void validateSettings(const RenderSettings& s)
{
    const IntegratorSettings& in = s.integrator;
    if (in.thresholds.empty() || in.thresholds.size() > size_t(kMaxThresholds)) {
        throw UsageError("give between 1 and " + std::to_string(kMaxThresholds) +
                         " --threshold values");
    }
    if (!(in.stopOpacity > 0.0 && in.stopOpacity <= 1.0)) {
        throw UsageError("--stop-opacity " + std::to_string(in.stopOpacity) +
                         " is invalid: it must lie in (0, 1]");
    }
    for (double t : in.thresholds) {
        if (!(t >= 0.0 && t <= 1.0)) {
            throw UsageError("--threshold " + std::to_string(t) + " must lie in [0, 1]");
        }
        if (t > in.stopOpacity) {
            throw UsageError("--threshold " + std::to_string(t) + " exceeds --stop-opacity " +
                             std::to_string(in.stopOpacity) +
                             ": rays stop before reaching it; raise --stop-opacity");
        }
    }
    if (!(in.opacityUnit > 0.0) || !std::isfinite(in.opacityUnit)) {
        throw UsageError("--opacity-unit must be a positive world length");
    }
    if (!(s.rangeHi > s.rangeLo) || !std::isfinite(s.rangeLo) || !std::isfinite(s.rangeHi)) {
        throw UsageError("value range " + std::to_string(s.rangeLo) + ".." +
                         std::to_string(s.rangeHi) + " is empty: --range LO,HI needs LO < HI");
    }
    if (s.threads < 0) throw UsageError("--threads must be 0 (all) or positive");
}

std::vector<SideResult> renderSides(const std::vector<const SideIntegrator*>& sides,
                                    const std::vector<std::string>& prefixes, const Camera& camera,
                                    const RenderSettings& settings, const PixelObserver* observer)
{
    validateSettings(settings);
    const auto start = std::chrono::steady_clock::now();
    const int width = camera.width(), height = camera.height();
    const int numTau = int(settings.integrator.thresholds.size());
    const int numSides = int(sides.size());

    // Allocate every side's planes
    std::vector<SideResult> results(static_cast<size_t>(numSides));
    std::vector<std::vector<float*>> planes(static_cast<size_t>(numSides));
    for (int s = 0; s < numSides; ++s) {
        SideResult& r = results[size_t(s)];
        r.image.width = width;
        r.image.height = height;
        for (const std::string& n : sideChannelNames(numTau)) {
            planes[size_t(s)].push_back(r.image.addChannel(prefixes[size_t(s)] + "." + n));
        }
        r.hitMask.assign(r.image.pixelCount(), 0);
    }

    // Per-thread lists of the voxels where each threshold was reached, per side
    using VoxelLists = std::vector<std::vector<openvdb::Coord>>;
    tbb::combinable<VoxelLists> voxels(
        [&] { return VoxelLists(size_t(numSides * numTau)); });
    const size_t numTiles = size_t((height + kTile - 1) / kTile) * size_t((width + kTile - 1) / kTile);
    std::atomic<size_t> tilesDone{0};
    std::mutex progressMutex;

    auto body = [&](const tbb::blocked_range2d<int>& r) {
        // One task state per side and one observer scratch per task, reused for every pixel
        std::vector<std::unique_ptr<SideIntegrator::Task>> tasks;
        for (const SideIntegrator* side : sides) tasks.push_back(side->makeTask());
        std::unique_ptr<PixelObserver::Scratch> scratch =
            observer ? observer->makeScratch() : nullptr;
        std::vector<std::vector<RaySample>> samples(static_cast<size_t>(numSides));
        const std::vector<RaySample>* samplePtrs[2] = {nullptr, nullptr};
        VoxelLists& myVoxels = voxels.local();
        for (int y = r.rows().begin(); y != r.rows().end(); ++y) {
            for (int x = r.cols().begin(); x != r.cols().end(); ++x) {
                const size_t p = size_t(y) * size_t(width) + size_t(x);
                RayRecord recs[2];
                for (int s = 0; s < numSides; ++s) {
                    RayRecord& rec = recs[s];
                    sides[size_t(s)]->integrate(*tasks[size_t(s)], x, y, rec,
                                                observer ? &samples[size_t(s)] : nullptr);
                    for (int i = 0; i < numTau; ++i) {
                        if (rec.tau[i].reached) {
                            myVoxels[size_t(s * numTau + i)].push_back(openvdb::Coord::round(
                                sides[size_t(s)]->isPosition(x, y, rec.tau[i].eyeDist)));
                        }
                    }
                    storeRecord(rec, numTau, planes[size_t(s)].data(), p);
                    results[size_t(s)].hitMask[p] = rec.hit ? 1 : 0;
                    samplePtrs[s] = &samples[size_t(s)];
                }
                if (observer) {
                    const RayRecord* recPtrs[2] = {&recs[0], &recs[1]};
                    observer->observe(*scratch, p, recPtrs, samplePtrs, numSides);
                }
            }
        }
        if (settings.progress) {
            std::lock_guard<std::mutex> lock(progressMutex);
            settings.progress(++tilesDone, numTiles);
        }
    };
    const int threads = settings.threads > 0 ? settings.threads : tbb::task_arena::automatic;
    tbb::task_arena arena(threads);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range2d<int>(0, height, kTile, 0, width, kTile), body,
                          tbb::simple_partitioner());
    });

    // Merge the per-thread voxel lists into count grids (integer sums: order-independent)
    for (int s = 0; s < numSides; ++s) {
        for (int i = 0; i < numTau; ++i) {
            auto grid = openvdb::FloatGrid::create(0.0f);
            grid->setTransform(sides[size_t(s)]->volume().grid->transform().copy());
            grid->setName(prefixes[size_t(s)] + "_tau" + std::to_string(i) + "_hits");
            auto acc = grid->getAccessor();
            voxels.combine_each([&](const VoxelLists& lists) {
                for (const openvdb::Coord& c : lists[size_t(s * numTau + i)]) {
                    acc.setValueOn(c, acc.getValue(c) + 1.0f);
                }
            });
            results[size_t(s)].hitGrids.push_back(grid);
        }
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    for (SideResult& r : results) r.seconds = seconds;
    return results;
}

SideResult renderSide(const Volume& volume, const AlgorithmSpec& spec, const Camera& camera,
                      const TransferFunction& tf, const RenderSettings& settings,
                      const std::string& prefix)
{
    validateSettings(settings);
    const auto integrator = makeSideIntegrator(volume, spec, camera, tf, settings);
    return std::move(renderSides({integrator.get()}, {prefix}, camera, settings).front());
}

} // namespace vdbc
