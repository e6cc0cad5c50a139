#include "vdbc/render/Render.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/MemoryBudget.h"
#include "vdbc/core/Text.h"

#include <tbb/blocked_range2d.h>
#include <tbb/combinable.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <sstream>
#include <cstdint>
#include <cstring>
#include <limits>
#include <mutex>
#include <thread>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace vdbc {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr int kTile = 16;

// Offsets of the fixed channels within a side's full channel list
enum FixedChannel { kR, kG, kB, kA, kNSamples, kMinValue, kMaxValue, kEntry, kExit, kNumFixed };
constexpr int kPerTau = 4; // samples, eyeDist, volDist, reached
const char* const kFixedNames[kNumFixed] = {"R",        "G",        "B",
                                            "A",        "nSamples", "minValue",
                                            "maxValue", "entryDist", "exitDist"};

/// Whether @a metrics selects the fixed channel @a c (R, G, B, A always).
bool selected(int c, const MetricSelection& metrics)
{
    switch (c) {
    case kNSamples: return metrics.samples;
    case kMinValue:
    case kMaxValue: return metrics.range;
    case kEntry:
    case kExit: return metrics.span;
    default: return true;
    }
}

/// Store one ray's record into the planes at pixel index @a p; a null plane is a channel
/// that is not selected.
void storeRecord(const RayRecord& rec, int numTau, float* const* planes, size_t p)
{
    planes[kR][p] = rec.color.r;
    planes[kG][p] = rec.color.g;
    planes[kB][p] = rec.color.b;
    planes[kA][p] = rec.color.a;
    if (planes[kNSamples]) planes[kNSamples][p] = float(rec.nSamples);
    if (planes[kMinValue]) {
        planes[kMinValue][p] = rec.hit ? rec.minValue : kNaN;
        planes[kMaxValue][p] = rec.hit ? rec.maxValue : kNaN;
    }
    if (planes[kEntry]) {
        planes[kEntry][p] = rec.hit ? float(rec.entry) : kNaN;
        planes[kExit][p] = rec.hit ? float(rec.exit) : kNaN;
    }
    for (int i = 0; i < numTau; ++i) {
        const ThresholdRecord& t = rec.tau[i];
        float* const* q = planes + kNumFixed + kPerTau * i;
        q[0][p] = t.reached ? float(t.samples) : kNaN;
        q[1][p] = t.reached ? float(t.eyeDist) : kNaN;
        q[2][p] = t.reached ? float(t.volDist) : kNaN;
        q[3][p] = t.reached ? 1.0f : 0.0f;
    }
}

/// A tile's planes: the records of its pixels, plane by plane (the image's planes' layout,
/// a null plane where the image has none), then copied into the image's planes with
/// non-temporal stores (the image is not read again by the ray loop).
struct TileFilm
{
    std::vector<float> values;
    std::vector<float*> planes;

    /// Planes of @a n pixels for the image's @a imagePlanes.
    void begin(const std::vector<float*>& imagePlanes, int n)
    {
        values.resize(imagePlanes.size() * size_t(n));
        planes.resize(imagePlanes.size());
        for (size_t c = 0; c < imagePlanes.size(); ++c) {
            planes[c] = imagePlanes[c] ? values.data() + c * size_t(n) : nullptr;
        }
    }

    /// Copy the tile (@a tw x @a th pixels at @a x0, @a y0) into the image's planes, rows of
    /// @a width pixels.
    void flush(const std::vector<float*>& imagePlanes, size_t width, int x0, int y0, int tw,
               int th) const
    {
        for (size_t c = 0; c < imagePlanes.size(); ++c) {
            if (!imagePlanes[c]) continue;
            for (int j = 0; j < th; ++j) {
                const float* src = planes[c] + size_t(j) * size_t(tw);
                float* dst = imagePlanes[c] + size_t(y0 + j) * width + size_t(x0);
#if defined(__SSE2__)
                if ((reinterpret_cast<uintptr_t>(dst) & 15u) == 0 && tw % 4 == 0) {
                    for (int i = 0; i < tw; i += 4) _mm_stream_ps(dst + i, _mm_loadu_ps(src + i));
                    continue;
                }
#endif
                std::memcpy(dst, src, size_t(tw) * sizeof(float));
            }
        }
#if defined(__SSE2__)
        _mm_sfence(); // the streamed stores before the tile counts as done
#endif
    }
};

} // namespace

std::vector<std::string> sideChannelNames(int numThresholds, const MetricSelection& metrics)
{
    std::vector<std::string> names;
    for (int c = 0; c < kNumFixed; ++c) {
        if (selected(c, metrics)) names.push_back(kFixedNames[c]);
    }
    if (!metrics.tau) return names;
    for (int i = 0; i < numThresholds; ++i) {
        const std::string t = "tau" + std::to_string(i) + ".";
        for (const char* n : {"samples", "eyeDist", "volDist", "reached"}) names.push_back(t + n);
    }
    return names;
}

IntegratorSettings effectiveIntegratorSettings(const RenderSettings& settings)
{
    IntegratorSettings in = settings.integrator;
    in.valueRange = in.valueRange && settings.metrics.range;
    in.trackThresholds = in.trackThresholds && settings.metrics.tau;
    return in;
}

int maxThreads()
{
    return std::max(16, 4 * int(std::thread::hardware_concurrency()));
}

void validateSettings(const RenderSettings& s)
{
    const IntegratorSettings& in = s.integrator;
    // Without the tau group the thresholds are not tracked: whatever they are, they are unused
    const std::vector<double> none;
    const std::vector<double>& thresholds = s.metrics.tau ? in.thresholds : none;
    if (s.metrics.tau &&
        (in.thresholds.empty() || in.thresholds.size() > size_t(kMaxThresholds))) {
        throw UsageError("give between 1 and " + std::to_string(kMaxThresholds) +
                         " --threshold values");
    }
    if (!(in.stopOpacity > 0.0 && in.stopOpacity <= 1.0)) {
        throw UsageError("--stop-opacity " + shortest(in.stopOpacity) +
                         " is invalid: it must lie in (0, 1]");
    }
    if (!in.thresholdQuantities.empty() && in.thresholdQuantities.size() != in.thresholds.size()) {
        throw UsageError("the thresholds' quantities (" +
                         std::to_string(in.thresholdQuantities.size()) +
                         ") do not match the thresholds (" + std::to_string(in.thresholds.size()) +
                         ")");
    }
    for (size_t i = 0; i < thresholds.size(); ++i) {
        const double t = thresholds[i];
        if (!(t >= 0.0 && t <= 1.0)) {
            throw UsageError("--threshold " + shortest(t) + " must lie in [0, 1]");
        }
        // A colour threshold is located among the samples taken: it may be reached after the
        // stop or never (docs/METRICS.md, "Thresholds")
        const bool opacity = in.thresholdQuantities.empty() ||
                             in.thresholdQuantities[i] == ThresholdQuantity::Opacity;
        if (opacity && t > in.stopOpacity) {
            throw UsageError("--threshold " + shortest(t) + " exceeds --stop-opacity " +
                             shortest(in.stopOpacity) +
                             ": rays stop before reaching it; raise --stop-opacity");
        }
    }
    if (!(in.opacityUnit > 0.0) || !std::isfinite(in.opacityUnit)) {
        throw UsageError("--opacity-unit must be a positive world length");
    }
    if (!(s.rangeHi > s.rangeLo) || !std::isfinite(s.rangeLo) || !std::isfinite(s.rangeHi)) {
        throw UsageError("value range " + shortest(s.rangeLo) + ".." +
                         shortest(s.rangeHi) + " is empty: --range LO,HI needs LO < HI");
    }
    // The classifier normalises with 1 / (hi - lo) in float: a span beyond the float range
    // would make every value map to 0 (a blank image), so it is refused
    if (!std::isfinite(s.rangeHi - s.rangeLo) || !(1.0f / (s.rangeHi - s.rangeLo) > 0.0f)) {
        std::ostringstream m;
        m << "value range " << s.rangeLo << ".." << s.rangeHi << " spans " << double(s.rangeHi) - double(s.rangeLo)
          << ", more than a float can hold (" << std::numeric_limits<float>::max()
          << "): give a narrower --range LO,HI";
        throw UsageError(m.str());
    }
    if (s.threads < 0 || s.threads > maxThreads()) {
        throw UsageError("--threads " + std::to_string(s.threads) + " is invalid: give 0 (all) or 1.." +
                         std::to_string(maxThreads()) + " (4 per hardware thread)");
    }
}

std::vector<SideResult> renderSides(const std::vector<const SideIntegrator*>& sides,
                                    const std::vector<std::string>& prefixes, const Camera& camera,
                                    const RenderSettings& settings, const PixelObserver* observer)
{
    validateSettings(settings);
    const int width = camera.width(), height = camera.height();
    const MetricSelection& metrics = settings.metrics;
    // The thresholds are tracked (and stored) only with the tau group
    const int numTau = metrics.tau ? int(settings.integrator.thresholds.size()) : 0;
    const int numSides = int(sides.size());
    // The voxels where each threshold was reached, only where metrics.vdb will count them
    const int numHitLists = settings.collectHits ? numTau : 0;

    // Memory of the planes and hit masks below, before allocating them
    {
        int perSide = numTau * 4;
        for (int c = 0; c < kNumFixed; ++c) perSide += selected(c, metrics) ? 1 : 0;
        const uint64_t pixels = uint64_t(width) * uint64_t(height);
        MemoryEstimate memory;
        memory.add(std::to_string(numSides * perSide) + " image planes", pixels * uint64_t(numSides * perSide), sizeof(float));
        memory.add("hit masks", pixels * uint64_t(numSides), 1);
        memory.check("rendering " + std::to_string(width) + "x" + std::to_string(height),
                     settings.maxMemory ? settings.maxMemory : defaultMaxMemoryBytes());
    }

    // Allocate every side's selected planes, in the order of sideChannelNames(); the planes of
    // unselected channels stay null
    std::vector<SideResult> results(static_cast<size_t>(numSides));
    std::vector<std::vector<float*>> planes(static_cast<size_t>(numSides));
    for (int s = 0; s < numSides; ++s) {
        SideResult& r = results[size_t(s)];
        r.image.width = width;
        r.image.height = height;
        const std::string prefix = prefixes[size_t(s)] + ".";
        std::vector<std::string> names;
        for (int c = 0; c < kNumFixed; ++c) {
            if (selected(c, metrics)) names.push_back(prefix + kFixedNames[c]);
        }
        for (int i = 0; i < numTau; ++i) {
            const std::string t = prefix + "tau" + std::to_string(i) + ".";
            for (const char* n : {"samples", "eyeDist", "volDist", "reached"}) names.push_back(t + n);
        }
        const std::vector<float*> allocated = r.image.addChannels(names);
        auto next = allocated.begin();
        for (int c = 0; c < kNumFixed; ++c) planes[size_t(s)].push_back(selected(c, metrics) ? *next++ : nullptr);
        planes[size_t(s)].insert(planes[size_t(s)].end(), next, allocated.end());
        r.hitMask.assign(r.image.pixelCount(), 0);
    }
    // The ray loop's clock starts once the film exists (SideResult::seconds)
    const auto start = std::chrono::steady_clock::now();

    // Per-thread lists of the voxels where each threshold was reached, per side
    using VoxelLists = std::vector<std::vector<openvdb::Coord>>;
    tbb::combinable<VoxelLists> voxels(
        [&] { return VoxelLists(size_t(numSides * numTau)); });
    const int rowBegin = std::clamp(settings.rowBegin, 0, height);
    const int rowEnd = settings.rowEnd < 0 ? height : std::clamp(settings.rowEnd, rowBegin, height);
    const size_t numTiles = size_t((rowEnd - rowBegin + kTile - 1) / kTile) * size_t((width + kTile - 1) / kTile);
    std::atomic<size_t> tilesDone{0};
    std::mutex progressMutex;

    tbb::enumerable_thread_specific<std::vector<TileFilm>> films;
    auto body = [&](const tbb::blocked_range2d<int>& r) {
        std::vector<TileFilm>& tileFilm = films.local();
        // One task state per side and one observer scratch per task, reused for every pixel
        std::vector<std::unique_ptr<SideIntegrator::Task>> tasks;
        for (const SideIntegrator* side : sides) tasks.push_back(side->makeTask());
        std::unique_ptr<PixelObserver::Scratch> scratch =
            observer ? observer->makeScratch() : nullptr;
        std::vector<std::vector<RaySample>> samples(static_cast<size_t>(numSides));
        const std::vector<RaySample>* samplePtrs[2] = {nullptr, nullptr};
        VoxelLists& myVoxels = voxels.local();
        RayRecord recs[2]; // reset per pixel, as far as the accumulator writes them
        const int numReset = std::min(int(settings.integrator.thresholds.size()), kMaxThresholds);
        // The tile's records go to planes of the tile's own first (in the cache), which are
        // then streamed to the image (TileFilm): the image's planes, many megabytes, do not
        // push the voxels out of the caches
        const int x0 = r.cols().begin(), y0 = r.rows().begin();
        const int tw = int(r.cols().size()), th = int(r.rows().size());
        tileFilm.resize(size_t(numSides));
        for (int s = 0; s < numSides; ++s) tileFilm[size_t(s)].begin(planes[size_t(s)], tw * th);
        for (int y = r.rows().begin(); y != r.rows().end(); ++y) {
            for (int x = r.cols().begin(); x != r.cols().end(); ++x) {
                const size_t p = size_t(y) * size_t(width) + size_t(x);
                const size_t tp = size_t(y - y0) * size_t(tw) + size_t(x - x0);
                for (int s = 0; s < numSides; ++s) {
                    RayRecord& rec = recs[s];
                    rec.reset(numReset);
                    sides[size_t(s)]->integrate(*tasks[size_t(s)], x, y, rec,
                                                observer ? &samples[size_t(s)] : nullptr);
                    for (int i = 0; i < numHitLists; ++i) {
                        if (rec.tau[i].reached) {
                            myVoxels[size_t(s * numTau + i)].push_back(openvdb::Coord::round(
                                sides[size_t(s)]->isPosition(x, y, rec.tau[i].eyeDist)));
                        }
                    }
                    storeRecord(rec, numTau, tileFilm[size_t(s)].planes.data(), tp);
                    results[size_t(s)].hitMask[p] = rec.hit ? 1 : 0;
                    samplePtrs[s] = &samples[size_t(s)];
                }
                if (observer) {
                    const RayRecord* recPtrs[2] = {&recs[0], &recs[1]};
                    observer->observe(*scratch, p, recPtrs, samplePtrs, numSides);
                }
            }
        }
        for (int s = 0; s < numSides; ++s) {
            tileFilm[size_t(s)].flush(planes[size_t(s)], size_t(width), x0, y0, tw, th);
        }
        if (settings.progress) {
            std::lock_guard<std::mutex> lock(progressMutex);
            settings.progress(++tilesDone, numTiles);
        }
    };
    const int threads = settings.threads > 0 ? settings.threads : tbb::task_arena::automatic;
    tbb::task_arena arena(threads);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range2d<int>(rowBegin, rowEnd, kTile, 0, width, kTile), body,
                          tbb::simple_partitioner());
    });

    // The per-thread voxel lists, joined per side and threshold (counted into grids later:
    // GridIO.h, hitCountGrid())
    for (int s = 0; s < numSides; ++s) {
        SideResult& r = results[size_t(s)];
        r.hitTransform = sides[size_t(s)]->volume().grid->transform().copy();
        r.hitVoxels.resize(size_t(numHitLists));
        for (int i = 0; i < numHitLists; ++i) {
            std::vector<openvdb::Coord>& all = r.hitVoxels[size_t(i)];
            size_t n = 0;
            voxels.combine_each(
                [&](const VoxelLists& lists) { n += lists[size_t(s * numTau + i)].size(); });
            all.reserve(n);
            voxels.combine_each([&](const VoxelLists& lists) {
                const std::vector<openvdb::Coord>& l = lists[size_t(s * numTau + i)];
                all.insert(all.end(), l.begin(), l.end());
            });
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
