// Empty-space skipping changes nothing: every channel bit for bit, with skipping on and off,
// for every algorithm, both directions, early stops and the sample vectors, on real volumes.
#include "support/Scenes.h"
#include "support/TempDir.h"

#include <vdbc/render/IntegratorImpl.h>
#include <vdbc/render/Render.h>
#include <vdbc/compare/SampleVectors.h>
#include <vdbc/io/VolumeLoader.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>

using namespace vdbc;

namespace {

void expectIdentical(const Image& a, const Image& b, const std::string& what)
{
    ASSERT_EQ(a.channels.size(), b.channels.size());
    for (size_t c = 0; c < a.channels.size(); ++c) {
        const auto& x = a.channels[c].data;
        const auto& y = b.channels[c].data;
        ASSERT_EQ(x.size(), y.size());
        EXPECT_EQ(0, std::memcmp(x.data(), y.data(), x.size() * sizeof(float)))
            << what << ": channel " << a.channels[c].name;
    }
}

/// Set the 6^3 voxels from @a origin on, voxel (x, y, z) of the box to @a f(x, y, z): a small
/// feature of a hand-made volume.
template<class Acc, class F>
void setBox6(Acc& acc, const Coord& origin, F&& f)
{
    for (int x = 0; x < 6; ++x)
        for (int y = 0; y < 6; ++y)
            for (int z = 0; z < 6; ++z) acc.setValueOn(origin.offsetBy(x, y, z), f(x, y, z));
}

/// The first small feature of the hand-made volumes: 0.2 .. 0.8.
float ramp7(int x, int y, int z) { return 0.2f + 0.1f * float((x + 2 * y + 3 * z) % 7); }

/// A volume over @a grid: its active voxels' bounding box, the value range [lo, hi].
Volume volumeOf(const openvdb::FloatGrid::Ptr& grid, float lo, float hi)
{
    Volume vol;
    vol.grid = grid;
    vol.isBBox = grid->evalActiveVoxelBoundingBox();
    vol.minValue = lo;
    vol.maxValue = hi;
    return vol;
}

/// An orthographic camera of @a res^2 pixels from @a eye towards @a lookat, @a width world
/// units wide, over @a vol.
Camera placedCamera(const Volume& vol, int res, const Vec3d& eye, const Vec3d& lookat, double width)
{
    CameraSpec cs;
    cs.width = cs.height = res;
    cs.eye = eye;
    cs.lookat = lookat;
    cs.orthoWidth = width;
    Vec3d lo(1e300), hi(-1e300);
    expandWorldBounds(vol, lo, hi);
    return makeCamera(cs, lo, hi);
}

struct Scene
{
    std::string path;
    Vec3d view;
    int width = 48, height = 40;
    bool zeroBlocks = true; ///< the volume has blocks of zeros, which skipping must find
};

/// The camera of a scene (48x40 unless it says), framing the world bounds [lo, hi].
Camera sceneCamera(const Scene& scene, Projection proj, const Vec3d& lo, const Vec3d& hi)
{
    CameraSpec cs;
    cs.width = scene.width;
    cs.height = scene.height;
    cs.viewDir = scene.view;
    cs.projection = proj;
    return makeCamera(cs, lo, hi);
}

/// The settings of a scene: the volume's value range, three thresholds, one voxel per unit.
RenderSettings sceneSettings(const Volume& vol, Direction dir, double stop)
{
    RenderSettings s;
    s.rangeLo = vol.minValue;
    s.rangeHi = vol.maxValue;
    s.integrator.thresholds = {0.05, 0.5, 0.9};
    s.integrator.stopOpacity = stop;
    s.integrator.direction = dir;
    s.integrator.opacityUnit = vol.grid->voxelSize()[0];
    return s;
}

/// How much of the rays' length in the domain lies in the gaps the integrator found, and
/// whether any of those gaps were of TF-transparent values (GapList::zeros() false). Read from
/// the integrator's per-task scratch (detail::IntegratorBase::AccessorTask): the list
/// findGaps() returned for the ray (lastGaps, reset before each ray: null when the integrator
/// does not skip, and then no gap). Also counts the rays that reused a recent ray's spans.
struct GapUse
{
    double gapFraction = 0.0;
    int transparentRays = 0;
    int zeroRays = 0;
    int reusedSpans = 0;
};

GapUse gapUse(const SideIntegrator& side, const Camera& cam)
{
    const auto task = side.makeTask();
    auto* t = dynamic_cast<detail::IntegratorBase::AccessorTask*>(task.get());
    if (!t) throw std::runtime_error("not a ray-casting integrator task");
    GapUse use;
    long inGap = 0, total = 0;
    for (int y = 0; y < cam.height(); ++y) {
        for (int x = 0; x < cam.width(); ++x) {
            t->lastGaps = nullptr;
            RayRecord rec;
            side.integrate(*task, x, y, rec, nullptr);
            if (!rec.hit || !(rec.exit > rec.entry)) continue;
            bool any = false;
            GapList gaps; // a copy: inGap() moves its cursor
            if (t->lastGaps) gaps = *t->lastGaps;
            else gaps.addSpan(-std::numeric_limits<double>::infinity(),
                              std::numeric_limits<double>::infinity());
            gaps.rewind();
            for (int i = 0; i < 64; ++i) {
                const double tt = rec.entry + (i + 0.5) / 64.0 * (rec.exit - rec.entry);
                const bool g = gaps.inGap(tt, 0.0);
                inGap += g;
                any = any || g;
                ++total;
            }
            if (any) (gaps.zeros() ? use.zeroRays : use.transparentRays) += 1;
        }
    }
    use.gapFraction = total ? double(inGap) / double(total) : 0.0;
    use.reusedSpans = t->cacheHits;
    return use;
}

void checkScene(const Scene& scene, const std::vector<std::string>& specs, bool vectors)
{
    const Volume vol = loadVolume(std::string(VDBC_SOURCE_DIR) + "/" + scene.path, LoadOptions{});
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    Vec3d lo(1e300), hi(-1e300);
    expandWorldBounds(vol, lo, hi);
    int skipChecked = 0;
    for (Projection proj : {Projection::Orthographic, Projection::Perspective}) {
        const Camera cam = sceneCamera(scene, proj, lo, hi);
        for (const std::string& spec : specs) {
            for (Direction dir : {Direction::FrontToBack, Direction::BackToFront}) {
                for (double stop : {0.95, 1.0}) {
                    RenderSettings s = sceneSettings(vol, dir, stop);
                    const std::string what = scene.path + " " + spec +
                                             (dir == Direction::BackToFront ? " btf" : " ftb") +
                                             " stop " + std::to_string(stop);
                    Image vecOn, vecOff;
                    vecOn.width = vecOff.width = cam.width();
                    vecOn.height = vecOff.height = cam.height();
                    std::unique_ptr<VectorMetricsObserver> obsOn, obsOff;
                    if (vectors) {
                        const auto m = parseVectorMetrics("dot:opacity,corr:data:resample-short");
                        obsOn = std::make_unique<VectorMetricsObserver>(m, stop, vecOn);
                        obsOff = std::make_unique<VectorMetricsObserver>(m, stop, vecOff);
                    }
                    s.skipEmpty = true;
                    const auto aOn = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, s);
                    const auto bOn = makeSideIntegrator(vol, parseAlgorithmSpec("regular"), cam, tf, s);
                    const auto on = renderSides({aOn.get(), bOn.get()}, {"A", "B"}, cam, s, obsOn.get());
                    s.skipEmpty = false;
                    const auto aOff = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, s);
                    const auto bOff = makeSideIntegrator(vol, parseAlgorithmSpec("regular"), cam, tf, s);
                    const auto off = renderSides({aOff.get(), bOff.get()}, {"A", "B"}, cam, s, obsOff.get());
                    expectIdentical(on[0].image, off[0].image, what);
                    expectIdentical(on[1].image, off[1].image, what + " (B regular)");
                    if (vectors) expectIdentical(vecOn, vecOff, what + " vectors");
                }
            }
            // The equivalence must not hold because nothing was skipped: with skipping on, the
            // ray-casting integrators (every one but splatting) find gaps of zeros on a good
            // part of the rays' length (checked in the orthographic view)
            if (proj != Projection::Orthographic) continue;
            RenderSettings s = sceneSettings(vol, Direction::FrontToBack, 1.0);
            s.skipEmpty = true;
            const auto side = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, s);
            if (!dynamic_cast<detail::IntegratorBase::AccessorTask*>(side->makeTask().get())) continue;
            const GapUse use = gapUse(*side, cam);
            if (scene.zeroBlocks) {
                EXPECT_GT(use.zeroRays, cam.width() * cam.height() / 10) << scene.path << " " << spec;
                EXPECT_GT(use.gapFraction, 0.05) << scene.path << " " << spec;
            } else {
                EXPECT_EQ(use.gapFraction, 0.0) << scene.path << " " << spec;
            }
            ++skipChecked;
        }
    }
    EXPECT_EQ(skipChecked, int(specs.size())) << scene.path;
}

/// Transparent below 30 % of the value range (two points of opacity 0), then rising.
TransferFunction transparentBelow30()
{
    return TransferFunction({ControlPoint{0.0f, Rgba{0.0f, 0.0f, 0.0f, 0.0f}},
                             ControlPoint{0.3f, Rgba{0.1f, 0.2f, 0.9f, 0.0f}},
                             ControlPoint{0.5f, Rgba{0.2f, 0.8f, 0.5f, 0.05f}},
                             ControlPoint{0.8f, Rgba{0.9f, 0.8f, 0.2f, 0.2f}},
                             ControlPoint{1.0f, Rgba{1.0f, 0.2f, 0.1f, 0.5f}}},
                            "transparent-below-0.3");
}

} // namespace

TEST(Skipping, ZerosAreSkippedWhenTheTransparentIntervalIsOnlyTheBackground)
{
    // The "linear" preset is transparent at u = 0 only: its transparent interval, shrunk by
    // the rounding margin, no longer holds the background 0. Without the range metrics (the
    // image-only mode) the integrator must then fall back to skipping the zeros, as with every
    // metric, not skip nothing. Found by the benchmark: --metrics image was slower than the
    // default on embryo.
    const Volume vol =
        loadVolume(std::string(VDBC_SOURCE_DIR) + "/volumes/cortex_smoke_fog.vdb", LoadOptions{});
    const TransferFunction tf = TransferFunction::fromPresetOrFile("linear");
    Vec3d lo(1e300), hi(-1e300);
    expandWorldBounds(vol, lo, hi);
    CameraSpec cs;
    cs.width = 24;
    cs.height = 20;
    cs.viewDir = Vec3d(0.3, -0.4, -1.0);
    const Camera cam = makeCamera(cs, lo, hi);
    RenderSettings s;
    s.rangeLo = vol.minValue;
    s.rangeHi = vol.maxValue;
    const GapUse all = gapUse(*makeSideIntegrator(vol, parseAlgorithmSpec("regular"), cam, tf, s), cam);
    s.metrics = parseMetricSelection("image");
    const GapUse image = gapUse(*makeSideIntegrator(vol, parseAlgorithmSpec("regular"), cam, tf, s), cam);
    EXPECT_GT(all.zeroRays, 0);
    EXPECT_EQ(all.transparentRays, 0);
    EXPECT_EQ(image.zeroRays, all.zeroRays);
    EXPECT_EQ(image.transparentRays, 0);
    EXPECT_EQ(image.gapFraction, all.gapFraction);
}

namespace {

struct TransparentSpec
{
    std::string spec;
    bool tfSkipped; ///< regular sampling with nearest/trilinear data or colour interpolation
};

/// TF-transparent skipping (IntegratorSettings::valueRange false) changes nothing: every
/// channel bit for bit with skipping on and off, with the range group left out of --metrics
/// (the CLI's way) and with valueRange switched off directly; the image and the other metrics
/// also equal those of a full-metrics run without skipping. Where the volume allows it,
/// checks that the integrator really skips transparent values (more of the rays in gaps than
/// with zero-skipping alone) for the specs that may, and never for the others.
void checkTransparentScene(const Scene& scene, const std::vector<TransparentSpec>& specs,
                           bool uniformVoxels)
{
    const Volume vol = loadVolume(std::string(VDBC_SOURCE_DIR) + "/" + scene.path, LoadOptions{});
    ASSERT_EQ(vol.grid->hasUniformVoxels(), uniformVoxels) << scene.path;
    const TransferFunction tf = transparentBelow30();
    // The background (0) is in the transparent run [-inf, 0.3] of the range min..max
    ASSERT_LT((vol.grid->background() - vol.minValue) / (vol.maxValue - vol.minValue), 0.3f);
    Vec3d lo(1e300), hi(-1e300);
    expandWorldBounds(vol, lo, hi);
    const MetricSelection noRange = parseMetricSelection("image,samples,span,tau");
    ASSERT_FALSE(noRange.range);
    for (Projection proj : {Projection::Orthographic, Projection::Perspective}) {
        const Camera cam = sceneCamera(scene, proj, lo, hi);
        for (const TransparentSpec& ts : specs) {
            const AlgorithmSpec spec = parseAlgorithmSpec(ts.spec);
            for (Direction dir : {Direction::FrontToBack, Direction::BackToFront}) {
                for (double stop : {0.95, 1.0}) {
                    RenderSettings s = sceneSettings(vol, dir, stop);
                    s.threads = 2;
                    const std::string what =
                        scene.path + " " + ts.spec + (proj == Projection::Perspective ? " persp" : " ortho") +
                        (dir == Direction::BackToFront ? " btf" : " ftb") + " stop " + std::to_string(stop);
                    // The reference: every metric, no skipping
                    s.skipEmpty = false;
                    const auto full = makeSideIntegrator(vol, spec, cam, tf, s);
                    const auto ref = renderSides({full.get()}, {"A"}, cam, s, nullptr);
                    for (int mode = 0; mode < 2; ++mode) {
                        RenderSettings m = s;
                        if (mode == 0) {
                            m.metrics = noRange; // as --metrics image,samples,span,tau
                        } else {
                            m.integrator.valueRange = false; // directly, every channel kept
                        }
                        const std::string w = what + (mode == 0 ? " (metrics without range)"
                                                                : " (valueRange false)");
                        m.skipEmpty = true;
                        const auto aOn = makeSideIntegrator(vol, spec, cam, tf, m);
                        const auto on = renderSides({aOn.get()}, {"A"}, cam, m, nullptr);
                        m.skipEmpty = false;
                        const auto aOff = makeSideIntegrator(vol, spec, cam, tf, m);
                        const auto off = renderSides({aOff.get()}, {"A"}, cam, m, nullptr);
                        expectIdentical(on[0].image, off[0].image, w);
                        // Every channel but the range equals the full run's
                        for (const Channel& c : on[0].image.channels) {
                            if (c.name == "A.minValue" || c.name == "A.maxValue") continue;
                            const Channel* r = ref[0].image.find(c.name);
                            ASSERT_NE(r, nullptr) << w << " " << c.name;
                            EXPECT_EQ(0, std::memcmp(c.data.data(), r->data.data(),
                                                     c.data.size() * sizeof(float)))
                                << w << ": channel " << c.name << " differs from the full run";
                        }
                        if (mode == 0) {
                            EXPECT_EQ(on[0].image.find("A.minValue"), nullptr) << w;
                            EXPECT_EQ(on[0].image.channels.size() + 2, ref[0].image.channels.size()) << w;
                        }
                    }
                    if (proj != Projection::Orthographic || dir != Direction::FrontToBack || stop != 1.0) {
                        continue;
                    }
                    // Does skipping engage? Zero-skipping only (valueRange on) against
                    // TF-transparent skipping (valueRange off), and no skipping at all
                    RenderSettings m = s;
                    m.skipEmpty = true;
                    const GapUse zerosOnly = gapUse(*makeSideIntegrator(vol, spec, cam, tf, m), cam);
                    m.metrics = noRange;
                    const GapUse transparent = gapUse(*makeSideIntegrator(vol, spec, cam, tf, m), cam);
                    m.skipEmpty = false;
                    const GapUse none = gapUse(*makeSideIntegrator(vol, spec, cam, tf, m), cam);
                    EXPECT_EQ(none.gapFraction, 0.0) << what;
                    EXPECT_EQ(zerosOnly.transparentRays, 0) << what;
                    if (ts.tfSkipped) {
                        EXPECT_GT(transparent.transparentRays, 0) << what;
                        EXPECT_EQ(transparent.zeroRays, 0) << what;
                        EXPECT_GT(transparent.gapFraction, zerosOnly.gapFraction) << what;
                    } else {
                        EXPECT_EQ(transparent.transparentRays, 0) << what;
                        EXPECT_EQ(transparent.gapFraction, zerosOnly.gapFraction) << what;
                    }
                    std::printf("[ gaps     ] %s: zero-skipping %.3f, transparent %.3f of the rays' length\n",
                                what.c_str(), zerosOnly.gapFraction, transparent.gapFraction);
                }
            }
        }
    }
}

const std::vector<TransparentSpec> kTransparentSpecs = {
    {"regular", true},
    {"regular:step=1", true},
    {"regular:step=0.3,recon=nearest", true},
    {"regular:value=color", true},
    {"regular:recon=cubic,value=color", true},
    // Data interpolation that can overshoot the voxels' range: not TF-skipped, still identical
    {"regular:recon=quadratic", false},
    {"regular:recon=cubic", false},
    // Not regular sampling: zero-skipping only
    {"cellface", false},
};

} // namespace

TEST(Skipping, SparseSmokeCacheIsBitIdentical)
{
    checkScene({"volumes/cortex_smoke_fog.vdb", Vec3d(0.3, -0.4, -1.0)},
               {"regular", "regular:step=0.3,recon=nearest", "regular:recon=cubic,value=color",
                "cellface", "texture", "shearwarp", "projection"},
               true);
}

TEST(Skipping, AxisAlignedViewsWithPixelsSmallerThanVoxelsAreBitIdentical)
{
    // Orthographic rays along an axis, more pixels than voxels across: the rays through one
    // voxel column share their spans (BlockOccupancy::RayKey, reused from the task's recent
    // rays). Skipping on and off must still give the same bits, and the reuse must happen
    for (const Vec3d& view : {Vec3d(0.0, 0.0, -1.0), Vec3d(1.0, 0.0, 0.0), Vec3d(0.0, -1.0, 0.0),
                              Vec3d(0.0, 0.6, -0.8)}) {
        // (the last one parallel to one axis only: its rays share spans along a row, not
        // across rows)
        const std::string path = "volumes/hipip_ironProt_64x64x64_uint8.nhdr";
        checkScene({path, view, 160, 150}, {"regular", "cellface", "texture"}, false);
        const Volume vol = loadVolume(std::string(VDBC_SOURCE_DIR) + "/" + path, LoadOptions{});
        Vec3d lo(1e300), hi(-1e300);
        expandWorldBounds(vol, lo, hi);
        const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
        const RenderSettings s = sceneSettings(vol, Direction::FrontToBack, 0.95);
        for (int res : {160, 480}) {
            const Camera cam = sceneCamera({path, view, res, res}, Projection::Orthographic, lo, hi);
            const GapUse use = gapUse(*makeSideIntegrator(vol, parseAlgorithmSpec("regular"), cam, tf, s), cam);
            EXPECT_GT(use.zeroRays, res * res / 6) << view << " " << res;
            EXPECT_GT(use.reusedSpans, 0) << view << " " << res;
            const int parallelAxes = (view[0] == 0.0) + (view[1] == 0.0) + (view[2] == 0.0);
            if (res == 480 && parallelAxes == 2) {
                // The frame holds the volume's bounding sphere, so about 4 pixels per voxel:
                // one task over the whole frame reuses at least the spans of each ray whose
                // left neighbour lies in its voxel column, most of them
                EXPECT_GT(use.reusedSpans, use.zeroRays / 2) << view;
            }
        }
    }
}

TEST(Skipping, HipipIsBitIdentical)
{
    checkScene({"volumes/hipip_ironProt_64x64x64_uint8.nhdr", Vec3d(1.0, 0.6, -0.8)},
               {"regular", "regular:recon=quadratic", "regular:value=color,weighted=no",
                "cellface:recon=cubic", "texture:step=0.7"},
               false);
}

TEST(Skipping, CtHeadWithAnisotropicSpacingIsBitIdentical)
{
    // Non-uniform voxels: the block traversal works in index space, so skipping is on as for
    // any other volume; the output must be the same. The scan's zeros are scattered in its
    // noise, never a whole block: zero-skipping finds no gap here (the skipping of its
    // transparent values is checked in TransparentValuesOnAnisotropicCtHeadAreBitIdentical)
    checkScene({"volumes/headsq_quarter_64x64x93_uint16le.nhdr", Vec3d(0.2, 1.0, -0.3), 48, 40, false},
               {"regular", "cellface"}, false);
}

TEST(Skipping, TransparentValuesOnHipipAreBitIdentical)
{
    checkTransparentScene({"volumes/hipip_ironProt_64x64x64_uint8.nhdr", Vec3d(1.0, 0.6, -0.8)},
                          kTransparentSpecs, true);
}

TEST(Skipping, TransparentValuesOnSmokeAreBitIdentical)
{
    checkTransparentScene({"volumes/cortex_smoke_fog.vdb", Vec3d(0.3, -0.4, -1.0)},
                          kTransparentSpecs, true);
}

TEST(Skipping, TransparentValuesOnMrHeadAreBitIdentical)
{
    checkTransparentScene({"volumes/HeadMRVolume_48x62x42_uint8.mhd", Vec3d(-0.4, 1.0, 0.3)},
                          kTransparentSpecs, true);
}

TEST(Skipping, TransparentValuesOnAnisotropicCtHeadAreBitIdentical)
{
    // Non-uniform voxels (index-space skipping, as for uniform ones): the same output, and
    // the transparent values are skipped
    checkTransparentScene({"volumes/headsq_quarter_64x64x93_uint16le.nhdr", Vec3d(0.2, 1.0, -0.3)},
                          {{"regular", true}, {"regular:value=color", true}, {"regular:recon=quadratic", false}},
                          false);
}

TEST(Skipping, TransparentValuesNextToHugeInactiveValuesAreBitIdentical)
{
    // A .vdb whose inactive voxels hold a huge transparent value (-1e7, below the TF's
    // transparent run [-inf, 0.9]) next to active voxels of 0.8 (also transparent). The
    // volume's min/max (and so the skipping margin) see only the active 0.8, but trilinear
    // interpolation between -1e7 and 0.8 rounds: b - a = 10000000.8 is 10000001 in float, so
    // at w > 1 - 5e-8 the sample is -1e7 + 10000001 = 1, opaque. A single orthographic ray
    // (1x1 image: the pixel centre is the eye) drifts in x from w = 1 - 3e-7 (value 0,
    // transparent: the gap's first sample) to w = 1 - 1e-9 (value 1) through the cells x = 2..3.
    //
    // This was a bug found by this test: the skipping margin was scaled by
    // Volume::minValue/maxValue (active voxels of the domain only), while the gaps admit every
    // leaf value. The margin is now scaled by the largest magnitude of every value the tree
    // holds (IntegratorBase::largestMagnitude()): with -1e7 in the tree, the 0.8 voxels lie
    // outside the shrunk transparent interval and their cells are sampled.
    vdbc::test::TempDir dir;
    {
        openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
        auto acc = grid->getAccessor();
        for (int k = 0; k < 16; ++k)
            for (int j = 0; j < 16; ++j)
                for (int i = 0; i < 16; ++i) {
                    if (i % 2) {
                        acc.setValue(Coord(i, j, k), 0.8f);
                    } else {
                        acc.setValueOff(Coord(i, j, k), -1e7f);
                    }
                }
        grid->setName("density");
        grid->setGridClass(openvdb::GRID_FOG_VOLUME);
        openvdb::io::File(dir.file("huge.vdb")).write({grid});
    }
    const Volume vol = loadVolume(dir.file("huge.vdb"), LoadOptions{});
    ASSERT_EQ(vol.maxValue, 0.8f);
    const TransferFunction tf({ControlPoint{0.0f, Rgba{0.2f, 0.2f, 0.2f, 0.0f}},
                               ControlPoint{0.9f, Rgba{0.5f, 0.5f, 0.5f, 0.0f}},
                               ControlPoint{1.0f, Rgba{1.0f, 1.0f, 1.0f, 1.0f}}});
    // The ray: z from 50 down, x = 3 - 3e-7 at z = 15 and 3 - 1e-9 at z = 0
    const double slope = (3e-7 - 1e-9) / 15.0;
    const Vec3d eye(3.0 - 3e-7 - 35.0 * slope, 4.5, 50.0);
    const Camera cam(Projection::Orthographic, 1, 1, eye, Vec3d(slope, 0.0, -1.0).unit(),
                     Vec3d(0, 1, 0), 1.0);
    RenderSettings s;
    s.rangeLo = 0.0f;
    s.rangeHi = 1.0f;
    s.integrator.thresholds = {0.5};
    s.integrator.stopOpacity = 1.0;
    s.metrics = parseMetricSelection("image,samples,span,tau");
    s.threads = 1;
    for (const char* spec : {"regular", "regular:step=0.25"}) {
        s.skipEmpty = false;
        const auto off = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, s);
        const auto a = renderSides({off.get()}, {"A"}, cam, s, nullptr);
        s.skipEmpty = true;
        const auto on = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, s);
        const auto b = renderSides({on.get()}, {"A"}, cam, s, nullptr);
        // The reference sees the opaque overshoot
        EXPECT_GT(a[0].image.find("A.A")->data[0], 0.0f) << spec;
        expectIdentical(b[0].image, a[0].image, std::string("huge inactive values ") + spec);
    }
}

TEST(Skipping, TransparentSkippingSeesTheLargestMagnitudeInAnyLeaf)
{
    // IntegratorBase::largestMagnitude() folds the leaves in parallel chunks: one value far
    // outside the others, in any one of 512 leaves, must still reach the margin. The TF is
    // transparent up to u = 0.5 and the leaves hold 0.1..0.3 (range 0..1): alone, they leave
    // the transparent interval [-inf, 0.5 - margin] around the background 0, so transparent
    // values are skipped. One inactive NaN or infinity anywhere makes the magnitude infinite
    // (no transparent interval); one inactive -1e7 makes the margin 16 eps (1 + 1e7) ~ 19, so
    // the interval ends near u = -18.6 and no longer holds the background. Either way only
    // the zeros are skipped.
    const TransferFunction tf({ControlPoint{0.0f, Rgba{0.2f, 0.2f, 0.2f, 0.0f}},
                               ControlPoint{0.5f, Rgba{0.5f, 0.5f, 0.5f, 0.0f}},
                               ControlPoint{1.0f, Rgba{1.0f, 1.0f, 1.0f, 1.0f}}});
    RenderSettings s;
    s.rangeLo = 0.0f;
    s.rangeHi = 1.0f;
    s.metrics = parseMetricSelection("image");
    s.threads = 2;
    auto skipsTransparent = [&](int leafIndex, float outlier) -> bool {
        openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
        auto acc = grid->getAccessor();
        // 8 x 8 x 8 leaves, each 8^3 voxels of 0.1..0.3 (active); the outlier at one voxel of
        // leaf leafIndex (x slowest), inactive
        for (int i = 0; i < 64; ++i)
            for (int j = 0; j < 64; ++j)
                for (int k = 0; k < 64; ++k) {
                    acc.setValue(Coord(i, j, k), 0.1f + 0.2f * float((i + j + k) % 7) / 6.0f);
                }
        if (leafIndex >= 0) {
            const Coord o(8 * (leafIndex / 64), 8 * ((leafIndex / 8) % 8), 8 * (leafIndex % 8));
            acc.setValueOff(o.offsetBy(3, 4, 5), outlier);
        }
        EXPECT_EQ(grid->tree().leafCount(), 512u);
        Volume vol;
        vol.grid = grid;
        vol.isBBox = openvdb::CoordBBox(Coord(0), Coord(63));
        vol.minValue = 0.1f;
        vol.maxValue = 0.3f;
        CameraSpec cs;
        cs.width = cs.height = 4;
        Vec3d lo(1e300), hi(-1e300);
        expandWorldBounds(vol, lo, hi);
        const Camera cam = makeCamera(cs, lo, hi);
        const auto side = makeSideIntegrator(vol, parseAlgorithmSpec("regular"), cam, tf, s);
        const AccelerationInfo a = side->acceleration();
        // Skipping only the zeros, of which this volume has none inside the domain, builds
        // no structure at all (every block holds data)
        EXPECT_EQ(a.skipping, a.skipsTransparent) << leafIndex;
        return a.skipsTransparent;
    };
    EXPECT_TRUE(skipsTransparent(-1, 0.0f));
    for (int leaf : {0, 137, 300, 511}) {
        EXPECT_FALSE(skipsTransparent(leaf, std::numeric_limits<float>::quiet_NaN())) << leaf;
        EXPECT_FALSE(skipsTransparent(leaf, -1e7f)) << leaf;
        EXPECT_FALSE(skipsTransparent(leaf, std::numeric_limits<float>::infinity())) << leaf;
    }
    // A magnitude that keeps the interval around the background: 2 (margin 16 eps 3 ~ 6e-6)
    EXPECT_TRUE(skipsTransparent(300, 2.0f));
}

TEST(Skipping, BothTraversalsCoverEverySampleThatReadsData)
{
    // The flat block traversal (BlockOccupancy) and the fallback for huge domains (a sparse
    // mask and VolumeRayIntersector, forced here with maxGroups 0) on the real smoke cache:
    // along random rays through the domain, every position whose stencil (trilinear: reach 1;
    // cubic: reach 2) reads a non-zero voxel lies outside the gaps of both, and the flat one's
    // finer blocks leave at least as much of the rays in gaps
    const Volume vol = loadVolume(std::string(VDBC_SOURCE_DIR) + "/volumes/cortex_smoke_fog.vdb",
                                  LoadOptions{});
    const openvdb::FloatGrid& grid = *vol.grid;
    const auto acc = grid.getConstAccessor();
    for (int reach : {1, 2}) {
        const detail::SkipStructure flat(grid, vol.isBBox, reach, detail::SkipValues{});
        const detail::SkipStructure sparse(grid, vol.isBBox, reach, detail::SkipValues{}, 0);
        ASSERT_TRUE(flat.blocks);
        ASSERT_FALSE(sparse.blocks);
        ASSERT_TRUE(sparse.intersector);
        std::unique_ptr<detail::Intersector> rayIntersector =
            std::make_unique<detail::Intersector>(*sparse.intersector);
        std::mt19937_64 rng(uint64_t(11 + reach));
        std::uniform_real_distribution<double> u01(0.0, 1.0);
        const Vec3d lo = vol.isBBox.min().asVec3d(), hi = vol.isBBox.max().asVec3d();
        long inGapFlat = 0, inGapSparse = 0, dataSamples = 0;
        for (int r = 0; r < 300; ++r) {
            const Vec3d target = lo + (hi - lo) * Vec3d(u01(rng), u01(rng), u01(rng));
            Vec3d dir(u01(rng) - 0.5, u01(rng) - 0.5, u01(rng) - 0.5);
            if (r % 4 == 1) dir = Vec3d(0.0, 0.0, r % 8 == 1 ? 1.0 : -1.0);
            const IsRay ray{target - dir * 400.0, dir};
            double t0, t1;
            if (!clipToBox(ray, lo, hi, t0, t1)) continue;
            GapList gFlat, gSparse;
            flat.findSpans(ray, t0, t1, nullptr, gFlat);
            sparse.findSpans(ray, t0, t1, rayIntersector.get(), gSparse);
            const double tol = 1e-9 / ray.dir.length();
            for (int k = 0; k <= 2000; ++k) {
                const double t = t0 + (t1 - t0) * k / 2000.0;
                const Vec3d p = ray.pos(t);
                const Coord base(int(std::floor(p[0])), int(std::floor(p[1])), int(std::floor(p[2])));
                bool data = false;
                for (int i = 1 - reach; i <= reach && !data; ++i)
                    for (int j = 1 - reach; j <= reach && !data; ++j)
                        for (int l = 1 - reach; l <= reach && !data; ++l)
                            data = acc.getValue(base.offsetBy(i, j, l)) != 0.0f;
                const bool gf = gFlat.inGap(t, tol), gs = gSparse.inGap(t, tol);
                inGapFlat += gf;
                inGapSparse += gs;
                if (data) {
                    ++dataSamples;
                    ASSERT_FALSE(gf) << "flat, reach " << reach << ", ray " << r << ", p " << p;
                    ASSERT_FALSE(gs) << "sparse, reach " << reach << ", ray " << r << ", p " << p;
                }
            }
        }
        EXPECT_GT(dataSamples, 10000);
        EXPECT_GE(inGapFlat, inGapSparse) << "reach " << reach;
        EXPECT_GT(inGapSparse, 0) << "reach " << reach;
        std::printf("[ gaps     ] reach %d: flat %ld, sparse %ld positions in gaps\n", reach,
                    inGapFlat, inGapSparse);
    }
}

TEST(Skipping, HugeDomainFallbackRendersBitIdentical)
{
    // A domain of 17001^3 voxels (266^3 groups of 64^3, more than BlockOccupancy's 2^24):
    // skipping falls back to the sparse mask and OpenVDB's VolumeRayIntersector. Two small
    // boxes 16000 voxels apart on the same rays, a far voxel that makes the domain huge; the
    // whole render, with skipping and without, must be the same bit for bit
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    setBox6(acc, Coord(0, 0, 0), ramp7);
    setBox6(acc, Coord(0, 0, 16000), [](int x, int y, int z) { return 0.9f - 0.1f * float((x * y + z) % 5); });
    acc.setValueOn(Coord(17000, 17000, 17000), 0.5f);
    const Volume vol = volumeOf(grid, 0.2f, 0.9f);
    ASSERT_EQ(vol.isBBox, openvdb::CoordBBox(Coord(0), Coord(17000)));
    ASSERT_FALSE(BlockOccupancy::fits(vol.isBBox));

    const Camera cam = placedCamera(vol, 12, Vec3d(2.5, 2.5, 17100.0), Vec3d(2.5, 2.5, 0.0), 7.0);
    const TransferFunction tf = vdbc::test::linearTf();
    for (const char* spec : {"regular", "regular:recon=cubic", "cellface"}) {
        RenderSettings s;
        s.integrator.thresholds = {0.05, 0.5};
        s.integrator.stopOpacity = 1.0; // every ray runs through both boxes
        s.skipEmpty = true;
        const auto on = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, s);
        EXPECT_TRUE(on->acceleration().skipping) << spec;
        const SideResult a = renderSides({on.get()}, {"A"}, cam, s).front();
        s.skipEmpty = false;
        const auto off = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, s);
        EXPECT_FALSE(off->acceleration().skipping) << spec;
        const SideResult b = renderSides({off.get()}, {"A"}, cam, s).front();
        expectIdentical(a.image, b.image, spec);
        // Not a vacuous comparison: rays through both boxes, opacity from both
        const Channel* alpha = a.image.find("A.A");
        const Channel* samples = a.image.find("A.nSamples");
        ASSERT_TRUE(alpha && samples);
        int both = 0;
        for (size_t p = 0; p < alpha->data.size(); ++p) both += alpha->data[p] > 0.5f && samples->data[p] > 16000.0f;
        EXPECT_GT(both, 20) << spec;
    }
}

TEST(Skipping, LeafBoxIsTheBoundingBoxOfTheValuesOutsideTheSet)
{
    // SkipStructure::leafBox (bit masks) against the direct definition, the smallest box of
    // the local coordinates whose values are outside the set, on random sparse leaves (one
    // voxel at any corner, a few voxels, NaN, -0, values at the interval's ends), for the
    // zeros and for an interval
    using FloatLeaf = openvdb::FloatTree::LeafNodeType;
    std::mt19937_64 rng(5);
    std::uniform_int_distribution<int> voxel(0, int(FloatLeaf::SIZE) - 1), count(0, 6);
    const float specials[] = {0.0f, -0.0f, 0.25f, 0.5f, 1.0f, 2.0f,
                              std::numeric_limits<float>::quiet_NaN(),
                              -std::numeric_limits<float>::infinity()};
    std::uniform_int_distribution<int> special(0, 7);
    detail::SkipValues interval;
    interval.zeros = false;
    interval.lo = 0.25f;
    interval.hi = 1.0f;
    for (const detail::SkipValues& skip : {detail::SkipValues{}, interval}) {
        for (int trial = 0; trial < 4000; ++trial) {
            std::vector<float> v(FloatLeaf::SIZE, skip.zeros ? 0.0f : 0.5f);
            const int n = trial < 8 ? 1 : count(rng);
            for (int i = 0; i < n; ++i) {
                // The first trials: one voxel at each corner of the leaf
                const int at = trial < 8 ? int(FloatLeaf::coordToOffset(
                                               Coord(trial & 4 ? 7 : 0, trial & 2 ? 7 : 0, trial & 1 ? 7 : 0)))
                                         : voxel(rng);
                v[size_t(at)] = trial < 8 ? 3.0f : specials[special(rng)];
            }
            Coord lo(8), hi(-1);
            for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i) {
                if (skip.contains(v[i])) continue;
                const Coord c = FloatLeaf::offsetToLocalCoord(i);
                lo.minComponent(c);
                hi.maxComponent(c);
            }
            const openvdb::CoordBBox box = detail::SkipStructure::leafBox(v.data(), skip);
            if (hi.x() < 0) {
                EXPECT_TRUE(box.empty()) << "trial " << trial;
            } else {
                EXPECT_EQ(openvdb::CoordBBox(lo, hi), box) << "trial " << trial;
            }
        }
    }
}

TEST(Skipping, MarkedBlocksAreWhatTheStencilsReadAndTheMargin)
{
    // One voxel v outside the set: exactly the 4^3 blocks that meet [v - reach - m, v + reach
    // - 1 + m] per axis are marked, m the margin (a stencil of reach r at p reads floor(p) +
    // [1 - r, r], so it reads v only from floor(p) in [v - r, v + r - 1]; with the margin 1,
    // one voxel more on either side absorbs the traversal's rounding). Every offset of v
    // within a block, both reaches, both margins
    const openvdb::CoordBBox domain(Coord(-40), Coord(40));
    for (int margin : {1, 0}) {
        for (int reach : {1, 2}) {
            for (int off = 0; off < 4; ++off) {
                const Coord v(off - 4, 8 + off, -off);
                auto grid = openvdb::FloatGrid::create(0.0f);
                grid->tree().setValue(v, 1.0f);
                const detail::SkipStructure skip(*grid, domain, reach, detail::SkipValues{},
                                                 BlockOccupancy::kDefaultMaxGroups, margin);
                ASSERT_TRUE(skip.blocks);
                ASSERT_EQ(skip.margin, margin);
                for (auto b = skip.blocks->blocks().begin(); b; ++b) {
                    bool meets = true;
                    for (int a = 0; a < 3; ++a) {
                        const int lo = (*b)[a] * 4, hi = lo + 3;
                        meets = meets && hi >= v[a] - reach - margin && lo <= v[a] + reach - 1 + margin;
                    }
                    ASSERT_EQ(meets, skip.blocks->isMarked(*b)) << "margin " << margin << " reach "
                                                                << reach << " voxel " << v << " block " << *b;
                }
            }
        }
    }
    // The sparse mask of huge domains keeps the margin
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->tree().setValue(Coord(3), 1.0f);
    const detail::SkipStructure sparse(*grid, domain, 1, detail::SkipValues{}, 0, 0);
    EXPECT_FALSE(sparse.blocks);
    EXPECT_EQ(sparse.margin, 1);
}

TEST(Skipping, MarginFreeExactOnlyForRaysAlongOneAxisWithin2To18Voxels)
{
    using S = detail::SkipStructure;
    const double lim = double(1 << 18);
    EXPECT_TRUE(S::marginFreeExact(IsRay{Vec3d(3.5, -7.25, 400.0), Vec3d(0.0, 0.0, -1.0)}, 10.0, 300.0));
    EXPECT_TRUE(S::marginFreeExact(IsRay{Vec3d(-1e9, 1e9, -lim), Vec3d(-0.0, 0.0, 0.5)}, 0.0, 2.0 * lim));
    EXPECT_TRUE(S::marginFreeExact(IsRay{Vec3d(1.0, lim, 2.0), Vec3d(0.0, -3.0, 0.0)}, 0.0, lim / 3.0));
    // Two axes moving, or none
    EXPECT_FALSE(S::marginFreeExact(IsRay{Vec3d(0.5), Vec3d(1e-300, 0.0, 1.0)}, 0.0, 10.0));
    EXPECT_FALSE(S::marginFreeExact(IsRay{Vec3d(0.5), Vec3d(0.0)}, 0.0, 10.0));
    // Beyond 2^18 voxels: the eye, or the reach of the ray along its axis
    EXPECT_FALSE(S::marginFreeExact(IsRay{Vec3d(0.0, 0.0, std::nextafter(lim, 1e300)), Vec3d(0.0, 0.0, -1.0)}, 0.0, 1.0));
    EXPECT_FALSE(S::marginFreeExact(IsRay{Vec3d(0.0), Vec3d(2.0, 0.0, 0.0)}, 0.0, lim / 2.0 + 1.0));
    EXPECT_FALSE(S::marginFreeExact(IsRay{Vec3d(0.0), Vec3d(1.0, 0.0, 0.0)}, -lim - 1.0, 0.0));
    // Not a number, or an infinite direction
    const double nan = std::numeric_limits<double>::quiet_NaN();
    EXPECT_FALSE(S::marginFreeExact(IsRay{Vec3d(0.0, 0.0, nan), Vec3d(0.0, 0.0, 1.0)}, 0.0, 1.0));
    EXPECT_FALSE(S::marginFreeExact(IsRay{Vec3d(0.0), Vec3d(0.0, 0.0, 1.0)}, 0.0, nan));
    EXPECT_FALSE(S::marginFreeExact(IsRay{Vec3d(0.0), Vec3d(0.0, std::numeric_limits<double>::infinity(), 0.0)}, 0.0, 1.0));
}

TEST(Skipping, WithoutTheMarginNoPositionInAGapReadsData)
{
    // The margin-free structure over thin data (single voxels, slabs one voxel thick, small
    // boxes, at every offset within the 4^3 blocks) and rays along each axis in both
    // directions, from eyes on integers, halves and random points, with direction lengths
    // 1, 0.5, 3 and 1/3 (anisotropic voxels). Times: regular runs of several steps, and every
    // span end and the tolerance around it, each +- a few ulps. Wherever a time is in a gap
    // (integrateRay's rule: outside every span by more than 1e-9 voxels), the trilinear
    // stencil at the position eye + dir t reads no voxel outside the set
    auto grid = openvdb::FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    std::mt19937_64 rng(5);
    std::uniform_int_distribution<int> coord(-30, 30);
    for (int i = 0; i < 60; ++i) acc.setValueOn(Coord(coord(rng), coord(rng), coord(rng)), 1.0f);
    for (int i = -30; i <= 30; i += 3)
        for (int j = -30; j <= 30; j += 2) acc.setValueOn(Coord(i, j, 7), 0.5f); // a sparse slab
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 2; ++j)
            for (int k = 0; k < 5; ++k) acc.setValueOn(Coord(-9 + i, 13 + j, -21 + k), 0.25f);
    const openvdb::CoordBBox domain(Coord(-32), Coord(32));
    const detail::SkipStructure skip(*grid, domain, 1, detail::SkipValues{},
                                     BlockOccupancy::kDefaultMaxGroups, 0);
    ASSERT_EQ(skip.margin, 0);
    const auto readsData = [&](const Vec3d& p) {
        const Coord c(int(std::floor(p[0])), int(std::floor(p[1])), int(std::floor(p[2])));
        for (int i = 0; i < 2; ++i)
            for (int j = 0; j < 2; ++j)
                for (int k = 0; k < 2; ++k)
                    if (acc.getValue(c.offsetBy(i, j, k)) != 0.0f) return true;
        return false;
    };
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const Vec3d lo = domain.min().asVec3d(), hi = domain.max().asVec3d();
    long tested = 0, nearEnds = 0, data = 0;
    for (int r = 0; r < 1200; ++r) {
        const int axis = r % 3;
        const double len[4] = {1.0, 0.5, 3.0, 1.0 / 3.0};
        Vec3d dir(0.0);
        dir[axis] = ((r / 3) % 2 ? -1.0 : 1.0) * len[(r / 6) % 4];
        Vec3d eye;
        for (int a = 0; a < 3; ++a) {
            const double x = -31.0 + 62.0 * u01(rng);
            eye[a] = r % 5 == 0 ? std::floor(x) : (r % 5 == 1 ? std::floor(x) + 0.5 : x);
        }
        eye[axis] = dir[axis] > 0.0 ? -100.25 - 50.0 * u01(rng) : 100.0 + 50.0 * u01(rng);
        const IsRay ray{eye, dir};
        double t0, t1;
        if (!clipToBox(ray, lo, hi, t0, t1)) continue;
        ASSERT_TRUE(detail::SkipStructure::marginFreeExact(ray, t0, t1));
        GapList gaps;
        skip.findSpans(ray, t0, t1, nullptr, gaps);
        const double tol = 1e-9 / ray.dir.length();
        std::vector<double> times;
        for (double step : {1.0, 0.5, 0.25, 0.3, 1.0 / 3.0}) {
            const double dt = step / ray.dir.length();
            for (uint64_t k = 0; t0 + double(k) * dt <= t1; ++k) times.push_back(t0 + double(k) * dt);
        }
        // Every span end and the tolerance around it, a few ulps either way
        GapList copy = gaps;
        std::vector<double> ends;
        for (double t = t0; t <= t1;) {
            copy.rewind();
            if (copy.inGap(t, 0.0)) {
                const double e = copy.gapEnd(0.0);
                if (!(e <= t1)) break;
                ends.push_back(e);
                t = std::nextafter(e, 1e300);
            } else {
                const double e = copy.spanEnd(0.0);
                ends.push_back(e);
                t = std::nextafter(e, 1e300);
            }
        }
        for (double e : ends) {
            for (double c : {e, e - tol, e + tol}) {
                double x = c;
                for (int u = 0; u < 6; ++u) x = std::nextafter(x, -1e300);
                for (int u = 0; u < 13; ++u, x = std::nextafter(x, 1e300)) {
                    times.push_back(x);
                    ++nearEnds;
                }
            }
        }
        std::sort(times.begin(), times.end());
        gaps.rewind();
        for (double t : times) {
            if (t < t0 || t > t1) continue;
            const Vec3d p = ray.pos(t);
            const bool d = readsData(p);
            data += d;
            ++tested;
            if (gaps.inGap(t, tol)) {
                ASSERT_FALSE(d) << "ray " << r << " eye " << eye << " dir " << dir << " t " << t << " p " << p;
            }
        }
    }
    EXPECT_GT(tested, 100000);
    EXPECT_GT(nearEnds, 20000);
    EXPECT_GT(data, 5000);
}

TEST(Skipping, OrthographicViewsAlongAnAxisSkipWithoutTheMarginBitIdentical)
{
    // The default view and the views along the other axes: regular sampling with trilinear
    // or nearest reconstruction skips without the margin (summary: skipMargin 0), and the
    // output is the same bit for bit as without skipping, at steps that put samples on and
    // next to voxel faces; the other algorithms, an oblique view and a perspective one keep
    // the margin (1)
    for (const std::string& path : {std::string("volumes/cortex_smoke_fog.vdb"),
                                   std::string("volumes/hipip_ironProt_64x64x64_uint8.nhdr")}) {
        const Volume vol = loadVolume(std::string(VDBC_SOURCE_DIR) + "/" + path, LoadOptions{});
        Vec3d lo(1e300), hi(-1e300);
        expandWorldBounds(vol, lo, hi);
        const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
        struct View
        {
            Vec3d dir;
            Projection proj;
        };
        for (const View& v : {View{Vec3d(0.0, 0.0, -1.0), Projection::Orthographic},
                              View{Vec3d(0.0, 0.0, 1.0), Projection::Orthographic},
                              View{Vec3d(-1.0, 0.0, 0.0), Projection::Orthographic},
                              View{Vec3d(0.0, 1.0, 0.0), Projection::Orthographic},
                              View{Vec3d(0.0, 0.6, -0.8), Projection::Orthographic},
                              View{Vec3d(0.0, 0.0, -1.0), Projection::Perspective}}) {
            const Camera cam = sceneCamera({path, v.dir, 57, 43}, v.proj, lo, hi);
            const bool along = v.proj == Projection::Orthographic &&
                               ((v.dir[0] != 0.0) + (v.dir[1] != 0.0) + (v.dir[2] != 0.0)) == 1;
            for (const std::string spec : {"regular:step=1", "regular:step=0.5", "regular:step=0.3",
                                           "regular:recon=nearest,step=0.25",
                                           "regular:value=color,step=0.7", "regular:recon=cubic",
                                           "cellface"}) {
                const bool marginFree = along && spec.rfind("regular", 0) == 0 &&
                                        spec.find("cubic") == std::string::npos;
                for (Direction dir : {Direction::FrontToBack, Direction::BackToFront}) {
                    RenderSettings s = sceneSettings(vol, dir, 0.95);
                    const std::string what = path + " " + spec + " view " +
                                             std::to_string(v.dir[0]) + "," + std::to_string(v.dir[1]) + "," +
                                             std::to_string(v.dir[2]) +
                                             (v.proj == Projection::Perspective ? " perspective" : "");
                    s.skipEmpty = true;
                    const auto on = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, s);
                    ASSERT_TRUE(on->acceleration().skipping) << what;
                    EXPECT_EQ(on->acceleration().skipMargin, marginFree ? 0 : 1) << what;
                    const SideResult a = renderSides({on.get()}, {"A"}, cam, s).front();
                    s.skipEmpty = false;
                    const auto off = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, tf, s);
                    const SideResult b = renderSides({off.get()}, {"A"}, cam, s).front();
                    expectIdentical(a.image, b.image, what);
                }
            }
        }
    }
}

TEST(Skipping, ViewFarFromTheOriginKeepsTheMargin)
{
    // Data near the origin, an orthographic view along z from 3e5 voxels away (beyond the
    // 2^18 voxels of SkipStructure::marginFreeExact): the margin stays, the output is exact
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    setBox6(acc, Coord(0, 0, 0), ramp7);
    acc.setValueOn(Coord(20, 20, 20), 0.5f);
    const Volume vol = volumeOf(grid, 0.2f, 0.8f);
    for (double eyeZ : {3e5, 100.0}) {
        const Camera cam = placedCamera(vol, 16, Vec3d(10.5, 10.5, eyeZ), Vec3d(10.5, 10.5, 0.0), 24.0);
        const TransferFunction tf = vdbc::test::linearTf();
        RenderSettings s;
        s.integrator.thresholds = {0.05, 0.5};
        s.skipEmpty = true;
        const auto on = makeSideIntegrator(vol, parseAlgorithmSpec("regular"), cam, tf, s);
        ASSERT_TRUE(on->acceleration().skipping);
        EXPECT_EQ(on->acceleration().skipMargin, eyeZ > 262144.0 ? 1 : 0) << eyeZ;
        const SideResult a = renderSides({on.get()}, {"A"}, cam, s).front();
        s.skipEmpty = false;
        const auto off = makeSideIntegrator(vol, parseAlgorithmSpec("regular"), cam, tf, s);
        const SideResult b = renderSides({off.get()}, {"A"}, cam, s).front();
        expectIdentical(a.image, b.image, "eye z " + std::to_string(eyeZ));
    }
}

// A ray with no span reads only zeros, so its record depends on its times and direction alone,
// and a task hands the record of its last such ray to the next one with the same t0, t1 and
// direction (TypedIntegrator::integrate). Every pixel's record through one task (which reuses)
// is the record of a fresh task (which cannot), field by field and bit for bit: views along
// three axes (rays beside the data share their times), an oblique orthographic view (rays of a
// row share them) and a perspective one (no two rays share a direction: no reuse), regular
// sampling at steps on and off the voxels, nearest and colour interpolation, both directions,
// and a transfer function whose zero is not transparent (empty rays composite, and reach a
// threshold).
TEST(Skipping, RaysBesideTheDataShareOneRecordBitForBit)
{
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    setBox6(acc, Coord(5, 8, 30), ramp7);
    setBox6(acc, Coord(33, 36, 9), [](int x, int y, int z) { return 0.8f - 0.1f * float((3 * x + y + z) % 5); });
    acc.setValueOn(Coord(0, 0, 0), 0.0f); // the domain: 48^3 voxels, mostly zeros
    acc.setValueOn(Coord(47, 47, 47), 0.0f);
    const Volume vol = volumeOf(grid, 0.0f, 0.8f);
    const TransferFunction clear = vdbc::test::linearTf();
    const TransferFunction foggy({ControlPoint{0.0f, Rgba{0.2f, 0.3f, 0.4f, 0.02f}},
                                  ControlPoint{1.0f, Rgba{1.0f, 1.0f, 1.0f, 0.5f}}},
                                 "foggy");
    auto bits = [](auto v) {
        uint64_t b = 0;
        std::memcpy(&b, &v, sizeof v);
        return b;
    };
    struct View
    {
        Vec3d eye, lookat;
        bool perspective;
        bool shares; ///< rays beside the data share their times and direction
    };
    const Vec3d c(24.0, 24.0, 24.0);
    for (const View& v : {View{c + Vec3d(0, 0, 90), c, false, true},
                          View{c - Vec3d(90, 0, 0), c, false, true},
                          View{c + Vec3d(0, 90, 0), c, false, true},
                          View{c + Vec3d(0, 54, 72), c, false, true},
                          View{c + Vec3d(7, 9, 80), c, true, false}}) {
        CameraSpec cs;
        cs.width = 37;
        cs.height = 29;
        cs.eye = v.eye;
        cs.lookat = v.lookat;
        cs.orthoWidth = 60.0;
        cs.projection = v.perspective ? Projection::Perspective : Projection::Orthographic;
        if (v.eye[0] == c[0] && v.eye[2] == c[2]) cs.up = Vec3d(0.0, 0.0, 1.0); // the view along y
        Vec3d lo(1e300), hi(-1e300);
        expandWorldBounds(vol, lo, hi);
        const Camera cam = makeCamera(cs, lo, hi);
        for (const TransferFunction* tf : {&clear, &foggy}) {
            for (const char* spec : {"regular:step=1", "regular:step=0.37", "regular:recon=nearest",
                                     "regular:value=color,step=0.5"}) {
                for (Direction dir : {Direction::FrontToBack, Direction::BackToFront}) {
                    RenderSettings s;
                    s.rangeLo = 0.0f;
                    s.rangeHi = 0.8f;
                    s.integrator.thresholds = {0.05, 0.3, 0.9};
                    s.integrator.direction = dir;
                    s.skipEmpty = true;
                    const std::string what = std::string(spec) + " " + tf->name() + " eye " +
                                             std::to_string(v.eye[0]) + "," + std::to_string(v.eye[1]) +
                                             "," + std::to_string(v.eye[2]) +
                                             (dir == Direction::BackToFront ? " btf" : " ftb");
                    const auto side = makeSideIntegrator(vol, parseAlgorithmSpec(spec), cam, *tf, s);
                    ASSERT_TRUE(side->acceleration().skipping) << what;
                    const auto shared = side->makeTask();
                    auto* t = dynamic_cast<detail::IntegratorBase::AccessorTask*>(shared.get());
                    ASSERT_TRUE(t) << what;
                    int emptyRays = 0;
                    for (int y = 0; y < cam.height(); ++y) {
                        for (int x = 0; x < cam.width(); ++x) {
                            RayRecord a, b;
                            side->integrate(*shared, x, y, a, nullptr);
                            const auto fresh = side->makeTask();
                            side->integrate(*fresh, x, y, b, nullptr);
                            const std::string at = what + " pixel " + std::to_string(x) + "," + std::to_string(y);
                            ASSERT_EQ(a.hit, b.hit) << at;
                            ASSERT_EQ(a.nSamples, b.nSamples) << at;
                            for (int k = 0; k < 4; ++k) {
                                ASSERT_EQ(bits((&a.color.r)[k]), bits((&b.color.r)[k])) << at;
                            }
                            ASSERT_EQ(bits(a.minValue), bits(b.minValue)) << at;
                            ASSERT_EQ(bits(a.maxValue), bits(b.maxValue)) << at;
                            ASSERT_EQ(bits(a.entry), bits(b.entry)) << at;
                            ASSERT_EQ(bits(a.exit), bits(b.exit)) << at;
                            for (int i = 0; i < 3; ++i) {
                                ASSERT_EQ(a.tau[i].reached, b.tau[i].reached) << at << " tau " << i;
                                ASSERT_EQ(a.tau[i].samples, b.tau[i].samples) << at << " tau " << i;
                                ASSERT_EQ(bits(a.tau[i].eyeDist), bits(b.tau[i].eyeDist)) << at;
                                ASSERT_EQ(bits(a.tau[i].volDist), bits(b.tau[i].volDist)) << at;
                            }
                            emptyRays += a.hit && a.maxValue == 0.0f;
                            if (tf == &foggy && a.hit && a.maxValue == 0.0f && a.exit - a.entry > 30.0) {
                                EXPECT_TRUE(a.tau[0].reached) << at; // empty rays composite
                            }
                        }
                    }
                    EXPECT_GT(emptyRays, 200) << what;
                    if (v.shares) {
                        EXPECT_GT(t->emptyRay.reuses, uint64_t(emptyRays / 2)) << what;
                    } else {
                        EXPECT_EQ(t->emptyRay.reuses, uint64_t(0)) << what;
                    }
                }
            }
        }
    }
}
