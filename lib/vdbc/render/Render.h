/// @file Render.h
/// @brief Render the sides of a comparison: every pixel's ray through each side's integrator.
///
/// A SideIntegrator is one algorithm bound to one volume, camera and transfer function. It is
/// made once per render by makeSideIntegrator() (Dispatch.cpp, the only runtime-to-template
/// point); integrate() then runs the monomorphic ray loop of RayIntegrator.h for one ray (one
/// indirect call per ray, none per sample). renderSides() splits the image into 16x16 tiles
/// over TBB; each task creates its own tree accessors and scratch buffers, so there is no
/// shared mutable state. Every pixel is computed independently and the hit grids sum integer
/// counts, so the output is identical bit for bit for any thread count.
///
/// Empty-space skipping (RenderSettings::skipEmpty): each integrator marks, once, the 4^3
/// blocks within the reconstruction's reach plus one voxel of a value that is not 0
/// (BlockOccupancy.h: flat, two levels); per ray, a DDA through them gives the ray's gaps
/// (GapList). (Domains too large for the flat table use a sparse mask of 8^3 blocks and
/// tools::VolumeRayIntersector.)
/// Samples in a gap read only zeros, so they are evaluated without the tree, and regular runs
/// of transparent samples are counted, not sampled: sample counts, distances, every metric and
/// the image are identical with skipping on and off. Skipping is used when the grid's
/// background is 0 and its voxels are uniform (one index space for every axis), and not
/// for splatting (which visits voxels, not positions). Without the `range` metrics
/// (IntegratorSettings::valueRange false), regular sampling also skips the blocks whose voxels
/// all lie in the value interval the transfer function makes transparent (docs/METRICS.md,
/// "Empty-space skipping"; IntegratorImpl.h SkipValues).
///
/// The voxel copy (RenderSettings::brickBudget): each integrator also copies the voxels its
/// stencils can read into a dense array or padded bricks (BrickMap.h) when that is small
/// enough, and the ray loops read it instead of the tree; the values are the tree's, bit for
/// bit. Two sides on the same Volume share one copy (makeSideIntegrator's sibling).
#pragma once

#include "vdbc/scene/Algorithm.h"
#include "vdbc/scene/Camera.h"
#include "vdbc/integrate/Compositing.h"
#include "vdbc/core/Image.h"
#include "vdbc/scene/TransferFunction.h"
#include "vdbc/core/Volume.h"
#include "vdbc/render/WorkLimits.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace vdbc {

class BrickMap;

/// The metric groups a render computes and writes (docs/METRICS.md, "Choosing the metrics").
/// The image, R G B A, is always there; each flag adds its channels to every side (and to
/// diff.*). The default is every group.
struct MetricSelection
{
    bool samples = true; ///< nSamples
    bool range = true;   ///< minValue, maxValue (the integrator's valueRange)
    bool span = true;    ///< entryDist, exitDist
    bool tau = true;     ///< tau<i>.samples/eyeDist/volDist/reached and the hit grids
                         ///< (the integrator's trackThresholds)

    static MetricSelection all() { return MetricSelection{}; }
    static MetricSelection imageOnly() { return MetricSelection{false, false, false, false}; }
    bool isAll() const { return samples && range && span && tau; }
    /// The selected groups in canonical order: "image", then "samples", "range", "span", "tau".
    std::vector<std::string> groups() const;
};

/// The valid group names of parseMetricSelection(), "all" last.
std::vector<std::string> metricGroupNames();

/// Parse a comma-separated list of groups: image, samples, range, span, tau, all (every
/// group). "image" is implied; blanks around items are ignored; a group listed twice counts
/// once. @throw UsageError for an unknown or empty item, naming it and the valid choices.
MetricSelection parseMetricSelection(const std::string& list);

struct RenderSettings
{
    IntegratorSettings integrator;
    /// The channels computed and written. makeSideIntegrator() switches the integrator's
    /// valueRange and trackThresholds off for unselected range and tau (see
    /// effectiveIntegratorSettings()).
    MetricSelection metrics;
    float rangeLo = 0.0f;   ///< data value mapped to u = 0
    float rangeHi = 1.0f;   ///< data value mapped to u = 1
    int threads = 0;        ///< 0: all hardware threads
    /// Empty-space skipping (Render.h @file); the output is the same bit for bit either way.
    bool skipEmpty = true;
    /// Memory the padded bricks (BrickMap.h) of one side may take, in bytes; above it, or 0,
    /// the ray loops read the tree. The output is the same bit for bit either way.
    size_t brickBudget = size_t(2048) << 20;
    /// Collect SideResult::hitVoxels (with the tau group): only metrics.vdb's hit grids read
    /// them, so a run that writes no metrics.vdb turns this off.
    bool collectHits = true;
    /// Largest samplesPerRayBound() (WorkLimits.h) a side may have; 0: no limit.
    uint64_t maxSamplesPerRay = kDefaultMaxSamplesPerRay;
    /// Memory limit of a render's image planes in bytes (MemoryBudget.h); 0: the default share
    /// of physical memory.
    uint64_t maxMemory = 0;
    /// Called after each finished tile (from worker threads, serialised by the renderer).
    std::function<void(size_t done, size_t total)> progress;
    /// Only the image rows [rowBegin, rowEnd) are rendered (rowEnd -1: to the last row); the
    /// other pixels keep the planes' initial 0 and miss (a band of `--tile`, TileRun.h)
    int rowBegin = 0;
    int rowEnd = -1;
};

/// Largest RenderSettings::threads: 4 per hardware thread, at least 16 (more threads only add
/// per-thread memory).
int maxThreads();

/// Validate the settings shared by both sides (the thresholds only when the tau group is
/// selected). @throw UsageError.
void validateSettings(const RenderSettings& settings);

/// The integrator settings a render uses: settings.integrator with valueRange and
/// trackThresholds also off where settings.metrics does not select range or tau.
IntegratorSettings effectiveIntegratorSettings(const RenderSettings& settings);

/// What an integrator built to run faster (summary.json, sides.*.acceleration). None of it
/// changes an output bit.
struct AccelerationInfo
{
    bool skipping = false;   ///< an empty-space skipping structure is in use
    bool skipsTransparent = false; ///< it skips TF-transparent values, not only zeros
    int skipMargin = 0;      ///< voxels marked beyond the stencils' reach (0 or 1; skipping)
    std::string bricks;      ///< voxel copy storage (BrickMap.h): "u8", "u16", "f32"; empty: none
    std::string brickLayout; ///< "bricks" (9^3 per block) or "dense" (one array of the box)
    size_t brickCount = 0;   ///< bricks (layout "bricks")
    size_t brickBytes = 0;   ///< memory of the copy
};

/// One algorithm bound to a volume, a camera and a transfer function.
class SideIntegrator
{
public:
    virtual ~SideIntegrator() = default;

    /// Per-task state: a tree accessor and scratch buffers (never shared between threads).
    struct Task
    {
        virtual ~Task() = default;
    };
    virtual std::unique_ptr<Task> makeTask() const = 0;

    /// Integrate the ray through pixel (x, y) into @a rec (a fresh record). @a record, if not
    /// null, receives every sample taken. @return the ray in the volume's index space.
    virtual void integrate(Task& task, int x, int y, RayRecord& rec,
                           std::vector<RaySample>* record) const = 0;

    /// The index-space position of ray time @a t on the ray through pixel (x, y).
    virtual Vec3d isPosition(int x, int y, double t) const = 0;

    virtual const Volume& volume() const = 0;

    virtual AccelerationInfo acceleration() const { return {}; }
    /// The voxel bricks the ray loops read (BrickMap.h), or null.
    virtual std::shared_ptr<const BrickMap> bricks() const { return nullptr; }
};

/// Make the integrator of @a spec. It keeps references to @a volume, @a camera and @a tf,
/// which must outlive it. @a sibling, if given and bound to the same Volume object (and made
/// with the same settings.brickBudget), lends its voxel bricks instead of building a second
/// copy (compare with two algorithms on one volume). @throw UsageError for unsupported
/// combinations.
std::unique_ptr<SideIntegrator> makeSideIntegrator(const Volume& volume, const AlgorithmSpec& spec,
                                                   const Camera& camera,
                                                   const TransferFunction& tf,
                                                   const RenderSettings& settings,
                                                   const SideIntegrator* sibling = nullptr);

/// Consumer of the samples of every side along each ray (the sample-vector metrics).
class PixelObserver
{
public:
    virtual ~PixelObserver() = default;
    struct Scratch
    {
        virtual ~Scratch() = default;
    };
    virtual std::unique_ptr<Scratch> makeScratch() const = 0;
    /// Called once per pixel with each side's record and samples (from worker threads; each
    /// thread has its own Scratch).
    virtual void observe(Scratch& scratch, size_t pixel, const RayRecord* const* records,
                         const std::vector<RaySample>* const* samples, int numSides) const = 0;
};

/// The names of a side's channels, without the "A." prefix, in output order, for
/// @a numThresholds thresholds and the groups of @a metrics (the order of the full list with
/// the unselected channels left out). docs/METRICS.md defines each.
std::vector<std::string> sideChannelNames(int numThresholds,
                                          const MetricSelection& metrics = MetricSelection{});

struct SideResult
{
    Image image;                   ///< channels "<prefix>.<name>" for sideChannelNames()
    std::vector<uint8_t> hitMask;  ///< 1 where the ray met the volume domain
    /// Per threshold: where each ray that reached tau did, as the voxel of the volume's index
    /// space nearest the point (one entry per ray, in no particular order). Empty when the tau
    /// group is not selected or RenderSettings::collectHits is off. hitCountGrid() (GridIO.h) counts them into a grid, the
    /// "<prefix>_tau<i>_hits" of metrics.vdb, in the volume's transform (hitTransform).
    std::vector<std::vector<openvdb::Coord>> hitVoxels;
    openvdb::math::Transform::ConstPtr hitTransform; ///< the volume's (with hitVoxels)
    /// Wall time of the ray loop over every pixel, from after the output planes are allocated
    /// (as peers time their ray loops once the film exists; the allocation, mostly page
    /// faults, is in the pipeline's "render" stage). The hit grids are built later, from
    /// hitVoxels, while metrics.vdb is written.
    double seconds = 0.0;
};

/// Render every side in one pass over the pixels (each pixel's rays of all sides together,
/// so that @a observer sees their samples side by side).
/// @param prefixes the channel layer of each side, "A", "B"
std::vector<SideResult> renderSides(const std::vector<const SideIntegrator*>& sides,
                                    const std::vector<std::string>& prefixes, const Camera& camera,
                                    const RenderSettings& settings,
                                    const PixelObserver* observer = nullptr);

/// Render one side (renderSides with one integrator).
SideResult renderSide(const Volume& volume, const AlgorithmSpec& spec, const Camera& camera,
                      const TransferFunction& tf, const RenderSettings& settings,
                      const std::string& prefix);

} // namespace vdbc
