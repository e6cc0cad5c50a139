/// @file TestStepUnits.cpp
/// @brief `units=world` in the regular and texture specs: the step as a world length.

#include <vdbc/core/Exceptions.h>
#include <vdbc/integrate/Sampling.h>
#include <vdbc/scene/Algorithm.h>

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace {

using namespace vdbc;

std::vector<double> times(const RegularSampling& s, const IsRay& r, double t0, double t1)
{
    std::vector<double> ts;
    s.march(r, t0, t1, [&](double t, const openvdb::Vec3d&) {
        ts.push_back(t);
        return true;
    });
    return ts;
}

TEST(StepUnits, ParsedShownOnlyWhenWorldAndRefusedElsewhere)
{
    const AlgorithmSpec w = parseAlgorithmSpec("regular:step=0.5:units=world");
    EXPECT_EQ(w.stepUnits, StepUnits::World);
    EXPECT_STREQ(w.stepUnitsName(), "world");
    EXPECT_EQ(w.canonical(), "regular:recon=trilinear,value=data,step=0.5,units=world");
    EXPECT_EQ(parseAlgorithmSpec(w.canonical()).canonical(), w.canonical());
    // the default is unchanged, in the canonical spec too (existing outputs keep their bytes)
    const AlgorithmSpec v = parseAlgorithmSpec("regular:step=0.5");
    EXPECT_EQ(v.stepUnits, StepUnits::Voxels);
    EXPECT_EQ(v.canonical(), "regular:recon=trilinear,value=data,step=0.5");
    EXPECT_EQ(parseAlgorithmSpec("regular:units=voxels").canonical(), v.canonical());
    EXPECT_EQ(parseAlgorithmSpec("texture:step=2,units=world").stepUnits, StepUnits::World);
    try {
        parseAlgorithmSpec("regular:units=metres");
        FAIL();
    } catch (const UsageError& e) {
        EXPECT_NE(std::string(e.what()).find("voxels, index, world"), std::string::npos) << e.what();
    }
    EXPECT_THROW(parseAlgorithmSpec("cellface:units=world"), UsageError);
    EXPECT_EQ(stepDescription(w, 0.25), "step 0.5 world units = 2 voxels");
    EXPECT_EQ(stepDescription(v, 0.25), "step 0.5 voxels = 0.125 world units");
    EXPECT_EQ(stepDescription(parseAlgorithmSpec("cellface"), 0.25), "");
}

TEST(StepUnits, WorldStepIsTheSameWorldSpacingForAnyVoxelSize)
{
    // A unit world ray through voxels of size 0.5 has index direction length 2, of size 2 has 1/2
    const IsRay fine{openvdb::Vec3d(0.0), openvdb::Vec3d(2, 0, 0)};
    const IsRay coarse{openvdb::Vec3d(0.0), openvdb::Vec3d(0.5, 0, 0)};
    const RegularSampling world{0.5, true};
    const std::vector<double> a = times(world, fine, 0.0, 3.0), b = times(world, coarse, 0.0, 3.0);
    ASSERT_EQ(a.size(), 7u); // 0, 0.5, ..., 3: world times, whatever the voxel size
    EXPECT_EQ(a, b);
    // in voxels the fine side takes 4x the samples of the coarse one
    EXPECT_EQ(times(RegularSampling{0.5}, fine, 0.0, 3.0).size(), 13u);
    EXPECT_EQ(times(RegularSampling{0.5}, coarse, 0.0, 3.0).size(), 4u);
}

} // namespace
