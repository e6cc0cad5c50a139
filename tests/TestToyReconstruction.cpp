// A reconstruction added in one file: a toy type that describes itself with the traits of
// Reconstruction.h (ReconstructionTraits), registered once (makeTentIntegrator below, as
// withReconstruction() in render/IntegratorImpl.h registers the built-in ones), rendered
// through the normal dispatch (withSampling: sampling strategy, value mode, skipping, voxel
// copy). The walk-through of docs/DESIGN.md, "Add a reconstruction".
#include "support/Scenes.h"

#include <vdbc/core/Exceptions.h>
#include <vdbc/render/IntegratorImpl.h>
#include <vdbc/render/Render.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

using namespace vdbc;

namespace {

/// The toy: a separable tent of half-width R voxels, w(d) = (R - |d|) / R^2 for |d| < R, over
/// the voxels floor(p) - (R - 1) .. floor(p) + R per axis (reach R). Its weights are not
/// negative (convex) and, for every integer R, sum to 1 and reproduce linear functions
/// exactly: sum_i w(p - i) i = p (a symmetric kernel with a partition of unity).
template<int R>
struct TentRecon : ReconstructionTraits
{
    static const char* name() { return "tent"; }
    static constexpr int kReach = R;
    static constexpr bool kConvex = true;

    template<class F>
    static void stencil(const Vec3d& isPos, F&& visit)
    {
        detail::separableStencil<2 * R, 1 - R>(
            isPos,
            [](double t, double* w) {
                for (int i = 0; i < 2 * R; ++i) w[i] = (R - std::abs(t - double(i + 1 - R))) / (R * R);
            },
            visit);
    }
    template<class AccT>
    static float sample(const AccT& acc, const Vec3d& isPos)
    {
        double v = 0.0;
        stencil(isPos, [&](const Coord& ijk, double w) { v += w * double(acc.getValue(ijk)); });
        return float(v);
    }
};

/// The registration of the toy: makeSideIntegrator's dispatch of the sampling strategies
/// (withSampling: every strategy and value mode of the spec) with TentRecon<R> in place of the
/// spec's reconstruction (makeForSampling's withReconstruction).
template<int R>
std::unique_ptr<SideIntegrator> makeTentIntegrator(const Volume& vol, const AlgorithmSpec& spec,
                                                   const Camera& cam, const TransferFunction& tf,
                                                   const RenderSettings& given)
{
    RenderSettings settings = given;
    settings.integrator = effectiveIntegratorSettings(given);
    const detail::IntegratorArgs args{vol, spec, cam, tf, settings, nullptr};
    return detail::withSampling(args, [&](const auto& sampling) {
        return detail::makeTypedIntegrator<TentRecon<R>>(args, sampling);
    });
}

/// Every sample of the ray through pixel (x, y).
std::vector<RaySample> samplesOf(const SideIntegrator& side, int x, int y, RayRecord& rec)
{
    const auto task = side.makeTask();
    std::vector<RaySample> samples;
    side.integrate(*task, x, y, rec, &samples);
    return samples;
}

RenderSettings settingsFor(float lo, float hi)
{
    RenderSettings s;
    s.rangeLo = lo;
    s.rangeHi = hi;
    s.integrator.stopOpacity = 2.0; // never stop: every sample of the ray
    return s;
}

} // namespace

TEST(ToyReconstruction, TentReproducesARampExactlyAndReadsTwoVoxelsBeyondTheCell)
{
    // v = x over [0, 31]^3 (background 0 outside); one ray down -z at (x, y) = (10.5, 20.25),
    // steps of 0.5 from z = 31 to z = 0: every position is a multiple of 1/4, so the tent's
    // weights (multiples of 1/16) and sums are exact in double. Along x: voxels 9 .. 12,
    // weights 1/8, 3/8, 3/8, 1/8, sum 10.5 (the ramp); along y the weights sum to exactly 1.
    // Along z the stencil reaches two voxels beyond the cell: inside [1, 30] it reads only
    // the ramp (10.5), at z = 0 and 31 a quarter of its weight lies on voxel -1 or 32
    // (background): 10.5 * 3/4 = 7.875; at z = 0.5 and 30.5 an eighth: 10.5 * 7/8 = 9.1875.
    // (Trilinear reads only the cell: 10.5 everywhere.)
    const Volume vol = test::denseVolume(32, 32, 32, [](int i, int, int) { return float(i); });
    const Camera cam(Projection::Orthographic, 1, 1, Vec3d(10.5, 20.25, 50.0), Vec3d(0, 0, -1),
                     Vec3d(0, 1, 0), 1.0);
    ASSERT_EQ(cam.ray(0, 0).eye(), Vec3d(10.5, 20.25, 50.0));
    const TransferFunction tf = test::linearTf();
    for (const char* specText : {"regular:step=0.5", "regular:step=0.5,value=color"}) {
        SCOPED_TRACE(specText);
        const AlgorithmSpec spec = parseAlgorithmSpec(specText);
        const auto side = makeTentIntegrator<2>(vol, spec, cam, tf, settingsFor(0.0f, 32.0f));
        RayRecord rec;
        const std::vector<RaySample> samples = samplesOf(*side, 0, 0, rec);
        ASSERT_EQ(samples.size(), 63u); // z = 31, 30.5, ..., 0: 62 steps and the exit
        EXPECT_EQ(rec.nSamples, 63u);
        for (const RaySample& s : samples) {
            const double z = 50.0 - s.t;
            const double d = std::min(z, 31.0 - z); // distance to the nearer z face
            const float expected = d == 0.0 ? 7.875f : d == 0.5 ? 9.1875f : 10.5f;
            ASSERT_EQ(s.value, expected) << "z " << z;
        }
        EXPECT_EQ(rec.minValue, 7.875f);
        EXPECT_EQ(rec.maxValue, 10.5f);
    }
    // The same ray with the built-in trilinear reconstruction: the ramp at every sample
    const auto tri = makeSideIntegrator(vol, parseAlgorithmSpec("regular:step=0.5"), cam, tf,
                                        settingsFor(0.0f, 32.0f));
    RayRecord rec;
    for (const RaySample& s : samplesOf(*tri, 0, 0, rec)) ASSERT_EQ(s.value, 10.5f);
}

TEST(ToyReconstruction, SkippingUsesTheStatedReach)
{
    // A wide tent (reach 4) over a small feature (voxels [18, 19]^3) in a 40^3 domain of zeros:
    // skipping marks the blocks within the stated reach, so every ray, including those that
    // pass up to four voxels beside the feature, gives the same record with skipping on and
    // off, for each sampling strategy the toy can combine with
    auto grid = openvdb::FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    for (int x = 18; x <= 19; ++x)
        for (int y = 18; y <= 19; ++y)
            for (int z = 18; z <= 19; ++z) acc.setValueOn(Coord(x, y, z), float(1 + x + y + z));
    acc.setValueOn(Coord(0), 0.0f);
    acc.setValueOn(Coord(39), 0.0f);
    Volume vol;
    vol.grid = grid;
    vol.isBBox = openvdb::CoordBBox(Coord(0), Coord(39));
    vol.minValue = 0.0f;
    vol.maxValue = 58.0f;
    const TransferFunction tf = test::linearTf();
    // 40 x 40 pixels a quarter voxel apart, centred on the feature, down -z and obliquely
    for (const Vec3d& forward : {Vec3d(0, 0, -1), Vec3d(0.3, -0.2, -1).unit()}) {
        const Camera cam(Projection::Orthographic, 40, 40, Vec3d(18.5, 18.5, 18.5) - forward * 40.0,
                         forward, Vec3d(0, 1, 0), 5.0);
        for (const char* specText : {"regular:step=0.5", "regular:step=0.7,value=color",
                                     "cellface", "texture"}) {
            SCOPED_TRACE(specText);
            const AlgorithmSpec spec = parseAlgorithmSpec(specText);
            RenderSettings on = settingsFor(0.0f, 58.0f), off = on;
            off.skipEmpty = false;
            const auto a = makeTentIntegrator<4>(vol, spec, cam, tf, on);
            const auto b = makeTentIntegrator<4>(vol, spec, cam, tf, off);
            ASSERT_TRUE(a->acceleration().skipping);
            ASSERT_FALSE(b->acceleration().skipping);
            const auto ta = a->makeTask(), tb = b->makeTask();
            int farNonZero = 0; // samples beyond the reach-1 stencil's voxels that read the feature
            for (int y = 0; y < 40; ++y) {
                for (int x = 0; x < 40; ++x) {
                    RayRecord ra, rb;
                    std::vector<RaySample> sa, sb;
                    a->integrate(*ta, x, y, ra, &sa);
                    b->integrate(*tb, x, y, rb, &sb);
                    ASSERT_EQ(sa.size(), sb.size()) << x << " " << y;
                    for (size_t i = 0; i < sa.size(); ++i) {
                        ASSERT_EQ(sa[i].value, sb[i].value) << x << " " << y << " sample " << i;
                        ASSERT_EQ(std::memcmp(&sa[i].c, &sb[i].c, sizeof(Rgba)), 0);
                        const Vec3d p = a->isPosition(x, y, sb[i].t);
                        bool beyond = false;
                        for (int k = 0; k < 3; ++k) {
                            beyond = beyond || std::floor(p[k]) < 17.0 || std::floor(p[k]) > 19.0;
                        }
                        farNonZero += beyond && sb[i].value != 0.0f;
                    }
                    ASSERT_EQ(std::memcmp(&ra.color, &rb.color, sizeof(Rgba)), 0);
                }
            }
            EXPECT_GT(farNonZero, 100); // the test can see a reach that is stated too short
        }
    }
}

TEST(ToyReconstruction, TraitsOfTheBuiltInTypes)
{
    // What the ray loop, the skipping and the dispatch rely on, stated by the types
    static_assert(NearestRecon::kReach == 1 && TrilinearRecon::kReach == 1 &&
                  QuadraticRecon::kReach == 2 && CubicRecon::kReach == 2 &&
                  TriangleRecon::kReach == 1);
    static_assert(NearestRecon::kConvex && TrilinearRecon::kConvex && TriangleRecon::kConvex &&
                  !QuadraticRecon::kConvex && !CubicRecon::kConvex);
    static_assert(TrilinearRecon::kBatch8 && !NearestRecon::kBatch8 && !CubicRecon::kBatch8);
    static_assert(TriangleRecon::kNeedsFaces && CellFaceSampling::kOnFaces &&
                  AxisSliceSampling::kOnFaces && !RegularSampling::kOnFaces &&
                  !ViewSliceSampling::kOnFaces);
    static_assert(RegularSampling::kRegular && !CellFaceSampling::kRegular &&
                  !ViewSliceSampling::kRegular && !AxisSliceSampling::kRegular);
    static_assert(TentRecon<2>::kReach == 2 && !TentRecon<2>::kBatch8 &&
                  !TentRecon<2>::kReadsCellOnly, "the defaults of ReconstructionTraits");
    // kHasStep: exactly the strategies whose canonical spec carries a step
    const auto hasStep = [](const char* text) {
        return parseAlgorithmSpec(text).canonical().find("step=") != std::string::npos;
    };
    EXPECT_EQ(hasStep("regular"), RegularSampling::kHasStep);
    EXPECT_EQ(hasStep("cellface"), CellFaceSampling::kHasStep);
    EXPECT_EQ(hasStep("texture"), ViewSliceSampling::kHasStep);
    EXPECT_EQ(hasStep("shearwarp"), AxisSliceSampling::kHasStep);
    // A face-only reconstruction is refused where the samples are not on faces
    const Volume vol = test::constantBox(4, 1.0f);
    const Camera cam = test::downZ(4);
    AlgorithmSpec spec = parseAlgorithmSpec("regular");
    spec.recon = Reconstruction::Triangle;
    EXPECT_THROW(makeSideIntegrator(vol, spec, cam, test::linearTf(), RenderSettings{}), UsageError);
}
