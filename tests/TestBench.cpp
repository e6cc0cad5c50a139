// runBench() (issue 4, the library side of `vdb_compare bench`): runs, errors against the
// exact or the fine reference, observed orders, and the files it writes.
#include "support/TempDir.h"

#include <vdbc/Algorithm.h>
#include <vdbc/Bench.h>
#include <vdbc/Exceptions.h>
#include <vdbc/VolumeLoader.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

using namespace vdbc;

namespace {

BenchJob smallJob()
{
    BenchJob job;
    job.scene = "ramp";
    job.camera.width = job.camera.height = 8;
    job.specs = {"regular", "cellface"};
    job.steps = {1.0, 0.5, 0.25};
    job.repeats = 2;
    job.threads = 2;
    return job;
}

} // namespace

TEST(Bench, RunsEverySpecAndStepAgainstTheExactAnswer)
{
    const BenchReport r = runBench(smallJob());
    EXPECT_EQ(r.source, "scene:ramp");
    EXPECT_EQ(r.reference.rfind("exact: ", 0), 0u) << r.reference;
    // regular x 3 steps, cellface once (no step)
    ASSERT_EQ(r.runs.size(), 4u);
    EXPECT_EQ(r.runs[0].algorithm, "regular");
    EXPECT_EQ(r.runs[0].step, 1.0);
    EXPECT_EQ(r.runs[2].step, 0.25);
    EXPECT_EQ(r.runs[3].algorithm, "cellface");
    EXPECT_TRUE(std::isnan(r.runs[3].step));
    for (const BenchRun& run : r.runs) {
        EXPECT_EQ(run.seconds.size(), 2u);
        EXPECT_LE(run.minSeconds, run.medianSeconds);
        EXPECT_LE(run.medianSeconds, run.maxSeconds);
        EXPECT_GT(run.meanSamples, 1.0);
        EXPECT_GT(run.error.rms, 0.0);
        EXPECT_LE(run.error.meanAbs, run.error.rms);
        EXPECT_LE(run.error.rms, run.error.maxAbs);
        EXPECT_GT(run.error.volDistCount, 0u);
    }
    // Second order in the step on the ramp (trilinear and the TF are exact there)
    EXPECT_NEAR(r.runs[0].error.rms / r.runs[1].error.rms, 4.0, 0.4);
    EXPECT_NEAR(r.runs[1].error.rms / r.runs[2].error.rms, 4.0, 0.4);
    EXPECT_TRUE(r.files.empty());
    EXPECT_NE(r.table.find("cellface"), std::string::npos);
}

TEST(Bench, ConvergenceReportsStepAndVoxelOrders)
{
    BenchJob job = smallJob();
    job.scene = "gaussian";
    job.specs = {"regular", "regular:recon=cubic"};
    job.steps = {1.0, 0.5, 0.25};
    job.repeats = 1;
    job.convergence = true;
    job.resolutions = {9, 17, 33};
    const BenchReport r = runBench(job);
    // Per spec: one step order and two voxel orders (image, data)
    ASSERT_EQ(r.orders.size(), 6u);
    for (const ConvergenceOrder& o : r.orders) {
        SCOPED_TRACE(o.algorithm + " " + o.refinement + " " + o.measure);
        ASSERT_EQ(o.order.size(), o.h.size() - 1);
        const bool cubic = o.algorithm.find("cubic") != std::string::npos;
        for (double p : o.order) {
            if (o.refinement == "step") {
                EXPECT_NEAR(p, 2.0, 0.2);
            } else if (o.measure == "rms-data" && !cubic) {
                EXPECT_NEAR(p, 2.0, 0.2);
            } else {
                // cubic: 3 asymptotically (TestConvergence), above it on these coarse grids
                EXPECT_GT(p, cubic ? 2.7 : 1.8);
            }
        }
    }
    EXPECT_EQ(r.convergenceRuns.size(), 6u);
}

TEST(Bench, FileSourceUsesAFineReferenceAndWritesTheFiles)
{
    vdbc::test::TempDir dir;
    // A small raw volume
    std::vector<unsigned char> bytes(12 * 10 * 8);
    for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<unsigned char>((i * 37) % 251);
    const std::string raw = dir.file("v.raw");
    vdbc::test::writeFile(raw, bytes);
    BenchJob job;
    job.volumePath = raw;
    job.load.raw = RawLayout{{12, 10, 8}, ScalarType::U8, Endian::Little, {1, 1, 1}, 0};
    job.camera.width = job.camera.height = 8;
    job.specs = {"regular", "texture"};
    job.steps = {1.0, 0.5};
    job.repeats = 1;
    job.convergence = true;
    job.outDir = dir.file("out");
    const BenchReport r = runBench(job);
    EXPECT_EQ(r.reference, "run: " + parseAlgorithmSpec("regular:step=0.03125").canonical());
    ASSERT_EQ(r.runs.size(), 4u);
    ASSERT_EQ(r.orders.size(), 2u); // step refinement only: a file has no analytic field
    for (const char* f : {"bench.csv", "bench.json", "bench.gp", "bench.dat", "convergence.csv",
                          "convergence_step.gp", "convergence_step.dat"}) {
        EXPECT_TRUE(std::filesystem::exists(dir.file("out/") + f)) << f;
    }
    const auto j = nlohmann::json::parse(vdbc::test::readFile(dir.file("out/bench.json")));
    EXPECT_EQ(j["runs"].size(), 4u);
    EXPECT_EQ(j["orders"].size(), 2u);
    const std::string csv = vdbc::test::readFile(dir.file("out/bench.csv"));
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);
    // gnuplot draws the PNGs when it is installed; otherwise the report says why not
    if (r.plotMessage.empty()) {
        EXPECT_TRUE(std::filesystem::exists(dir.file("out/bench.png")));
        EXPECT_TRUE(std::filesystem::exists(dir.file("out/convergence_step.png")));
    } else {
        EXPECT_NE(r.plotMessage.find("gnuplot"), std::string::npos) << r.plotMessage;
    }
}

TEST(Bench, RefusesBadJobs)
{
    BenchJob job = smallJob();
    job.scene.clear();
    EXPECT_THROW(runBench(job), UsageError); // no source
    job = smallJob();
    job.volumePath = "x.vdb";
    EXPECT_THROW(runBench(job), UsageError); // two sources
    job = smallJob();
    job.tf = TransferFunction::fromPresetOrFile("grey");
    EXPECT_THROW(runBench(job), UsageError); // a scene's TF is its own
    job = smallJob();
    job.steps = {0.5, -1.0};
    EXPECT_THROW(runBench(job), UsageError);
    job = smallJob();
    job.convergence = true;
    job.steps = {0.5};
    EXPECT_THROW(runBench(job), UsageError);
    job = smallJob();
    job.scene = "nope";
    EXPECT_THROW(runBench(job), UsageError);
    job = smallJob();
    job.specs = {"regular:stepp=1"};
    EXPECT_THROW(runBench(job), UsageError);
}
