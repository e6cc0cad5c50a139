// Empty-space skipping changes nothing: every channel bit for bit, with skipping on and off,
// for every algorithm, both directions, early stops and the sample vectors, on real volumes.
#include "support/Scenes.h"

#include <vdbc/Render.h>
#include <vdbc/SampleVectors.h>
#include <vdbc/VolumeLoader.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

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

struct Scene
{
    std::string path;
    Vec3d view;
};

void checkScene(const Scene& scene, const std::vector<std::string>& specs, bool vectors)
{
    const Volume vol = loadVolume(std::string(VDBC_SOURCE_DIR) + "/" + scene.path, LoadOptions{});
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    Vec3d lo(1e300), hi(-1e300);
    expandWorldBounds(vol, lo, hi);
    for (Projection proj : {Projection::Orthographic, Projection::Perspective}) {
        CameraSpec cs;
        cs.width = 48;
        cs.height = 40;
        cs.viewDir = scene.view;
        cs.projection = proj;
        const Camera cam = makeCamera(cs, lo, hi);
        for (const std::string& spec : specs) {
            for (Direction dir : {Direction::FrontToBack, Direction::BackToFront}) {
                for (double stop : {0.95, 1.0}) {
                    RenderSettings s;
                    s.rangeLo = vol.minValue;
                    s.rangeHi = vol.maxValue;
                    s.integrator.thresholds = {0.05, 0.5, 0.9};
                    s.integrator.stopOpacity = stop;
                    s.integrator.direction = dir;
                    s.integrator.opacityUnit = vol.grid->voxelSize()[0];
                    const std::string what = scene.path + " " + spec +
                                             (dir == Direction::BackToFront ? " btf" : " ftb") +
                                             " stop " + std::to_string(stop);
                    Image vecOn, vecOff;
                    vecOn.width = vecOff.width = cs.width;
                    vecOn.height = vecOff.height = cs.height;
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
        }
    }
}

} // namespace

TEST(Skipping, SparseSmokeCacheIsBitIdentical)
{
    checkScene({"volumes/cortex_smoke_fog.vdb", Vec3d(0.3, -0.4, -1.0)},
               {"regular", "regular:step=0.3,recon=nearest", "regular:recon=cubic,value=color",
                "cellface", "texture", "shearwarp", "projection"},
               true);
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
    // Non-uniform voxels: skipping is off (VolumeRayIntersector needs uniform voxels); the
    // output must still be the same
    checkScene({"volumes/headsq_quarter_64x64x93_uint16le.nhdr", Vec3d(0.2, 1.0, -0.3)},
               {"regular", "cellface"}, false);
}
