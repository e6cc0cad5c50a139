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

using ConstAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, /*IsSafe=*/false>;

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

/// The whole image for one concrete (sampling, reconstruction) pair.
template<class SamplingT, class ReconT>
void renderTyped(const Volume& volume, const SamplingT& sampling, const Camera& camera,
                 const Classifier& classify, const RenderSettings& settings, float* const* planes,
                 uint8_t* hitMask, std::vector<openvdb::FloatGrid::Ptr>& hitGrids)
{
    const int width = camera.width(), height = camera.height();
    const int numTau = int(settings.integrator.thresholds.size());
    const openvdb::math::MapBase& map = *volume.grid->transform().baseMap();
    const Vec3d isLo = volume.isBBox.min().asVec3d();
    const Vec3d isHi = volume.isBBox.max().asVec3d();
    const openvdb::FloatTree& tree = volume.grid->tree();

    // Per-thread lists of the voxels where each threshold was reached
    using VoxelLists = std::vector<std::vector<openvdb::Coord>>;
    tbb::combinable<VoxelLists> voxels([numTau] { return VoxelLists(size_t(numTau)); });

    const size_t numBands = size_t((height + kTile - 1) / kTile);
    std::atomic<size_t> bandsDone{0};
    std::mutex progressMutex;

    tbb::parallel_for(
        tbb::blocked_range2d<int>(0, height, kTile, 0, width, kTile),
        [&](const tbb::blocked_range2d<int>& r) {
            // One accessor and one scratch buffer per task, reused for every pixel
            ConstAccessor acc(tree);
            std::vector<RaySample> buffer;
            VoxelLists& myVoxels = voxels.local();
            for (int y = r.rows().begin(); y != r.rows().end(); ++y) {
                for (int x = r.cols().begin(); x != r.cols().end(); ++x) {
                    // Transform the ray to index space once; t stays the world distance
                    const WsRay wsRay = camera.ray(x, y);
                    const IsRay isRay{map.applyInverseMap(wsRay.eye()),
                                      map.applyInverseJacobian(wsRay.dir())};
                    RayRecord rec;
                    double t0, t1;
                    if (clipToBox(isRay, isLo, isHi, t0, t1)) {
                        integrateRay<SamplingT, ReconT>(isRay, t0, t1, sampling, acc, classify,
                                                        settings.integrator, buffer, rec);
                        for (int i = 0; i < numTau; ++i) {
                            if (rec.tau[i].reached) {
                                myVoxels[size_t(i)].push_back(
                                    openvdb::Coord::round(isRay.pos(rec.tau[i].eyeDist)));
                            }
                        }
                    }
                    const size_t p = size_t(y) * size_t(width) + size_t(x);
                    storeRecord(rec, numTau, planes, p);
                    hitMask[p] = rec.hit ? 1 : 0;
                }
            }
            if (settings.progress && r.cols().end() == width) {
                std::lock_guard<std::mutex> lock(progressMutex);
                settings.progress(++bandsDone, numBands);
            }
        },
        tbb::simple_partitioner());

    // Merge the per-thread voxel lists into count grids (integer sums: order-independent)
    for (int i = 0; i < numTau; ++i) {
        auto grid = openvdb::FloatGrid::create(0.0f);
        grid->setTransform(volume.grid->transform().copy());
        auto gridAcc = grid->getAccessor();
        voxels.combine_each([&](const VoxelLists& lists) {
            for (const openvdb::Coord& c : lists[size_t(i)]) {
                gridAcc.setValueOn(c, gridAcc.getValue(c) + 1.0f);
            }
        });
        hitGrids.push_back(grid);
    }
}

} // namespace

std::vector<std::string> sideChannelNames(int numThresholds)
{
    std::vector<std::string> names = {"R",        "G",        "B",          "A",        "nSamples",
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

SideResult renderSide(const Volume& volume, const AlgorithmSpec& spec, const Camera& camera,
                      const TransferFunction& tf, const RenderSettings& settings,
                      const std::string& prefix)
{
    validateSettings(settings);
    const auto start = std::chrono::steady_clock::now();
    const int numTau = int(settings.integrator.thresholds.size());

    // Allocate the side's planes
    SideResult result;
    result.image.width = camera.width();
    result.image.height = camera.height();
    std::vector<float*> planes;
    for (const std::string& n : sideChannelNames(numTau)) {
        planes.push_back(result.image.addChannel(prefix + "." + n));
    }
    result.hitMask.assign(result.image.pixelCount(), 0);

    const Classifier classify{&tf, settings.rangeLo,
                              1.0f / (settings.rangeHi - settings.rangeLo)};

    // The one runtime -> compile-time dispatch: choose the variant, then run it on every pixel
    auto run = [&](const auto& sampling) {
        using SamplingT = std::decay_t<decltype(sampling)>;
        switch (spec.recon) {
        case Reconstruction::Nearest:
            renderTyped<SamplingT, NearestRecon>(volume, sampling, camera, classify, settings,
                                                 planes.data(), result.hitMask.data(),
                                                 result.hitGrids);
            break;
        case Reconstruction::Trilinear:
            renderTyped<SamplingT, TrilinearRecon>(volume, sampling, camera, classify, settings,
                                                   planes.data(), result.hitMask.data(),
                                                   result.hitGrids);
            break;
        }
    };
    const int threads = settings.threads > 0 ? settings.threads : tbb::task_arena::automatic;
    tbb::task_arena arena(threads);
    arena.execute([&] {
        switch (spec.sampling) {
        case Sampling::Regular: run(RegularSampling{spec.step}); break;
        case Sampling::CellFace: run(CellFaceSampling{}); break;
        }
    });
    for (int i = 0; i < numTau; ++i) {
        result.hitGrids[size_t(i)]->setName(prefix + "_tau" + std::to_string(i) + "_hits");
    }
    result.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
}

} // namespace vdbc
