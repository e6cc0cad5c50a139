// runBench() (issue 4, the library side of `vdb_compare bench`): runs, errors against the
// exact or the fine reference, observed orders, and the files it writes.
#include "support/TempDir.h"

#include <vdbc/scene/Algorithm.h>
#include <vdbc/bench/Bench.h>
#include <vdbc/core/Exceptions.h>
#include <vdbc/io/VolumeLoader.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <string>
#include <utility>
#include <vector>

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

TEST(Bench, RenderOrderInterleavesTheRepeats)
{
    using Order = std::vector<std::pair<int, size_t>>;
    // Forward on even repeats, reversed on odd ones; every run once per repeat
    EXPECT_EQ(benchRenderOrder(3, 4), (Order{{0, 0}, {0, 1}, {0, 2}, {1, 2}, {1, 1}, {1, 0},
                                             {2, 0}, {2, 1}, {2, 2}, {3, 2}, {3, 1}, {3, 0}}));
    EXPECT_EQ(benchRenderOrder(2, 1), (Order{{0, 0}, {0, 1}}));
    EXPECT_EQ(benchRenderOrder(1, 3), (Order{{0, 0}, {1, 0}, {2, 0}}));
    EXPECT_TRUE(benchRenderOrder(0, 5).empty());
    EXPECT_TRUE(benchRenderOrder(4, 0).empty());
}

TEST(Bench, RepeatsAreInterleavedAndChangeOnlyTheTimings)
{
    // The same job with 1 and 3 repeats: the same runs, samples, errors and orders (every
    // render of a run gives the same image); 3 timings per run with 3 repeats
    BenchJob job = smallJob();
    job.convergence = true;
    job.resolutions = {9, 17};
    job.repeats = 1;
    const BenchReport one = runBench(job);
    job.repeats = 3;
    std::vector<std::string> lines;
    job.log = [&](const std::string& m) { lines.push_back(m); };
    const BenchReport three = runBench(job);

    ASSERT_EQ(one.runs.size(), 4u);
    ASSERT_EQ(three.runs.size(), one.runs.size());
    for (size_t k = 0; k < one.runs.size(); ++k) {
        SCOPED_TRACE(k);
        const BenchRun &a = one.runs[k], &b = three.runs[k];
        EXPECT_EQ(a.seconds.size(), 1u);
        EXPECT_EQ(b.seconds.size(), 3u);
        EXPECT_EQ(b.algorithm, a.algorithm);
        EXPECT_EQ(b.spec, a.spec);
        EXPECT_EQ(std::isnan(b.step), std::isnan(a.step));
        if (!std::isnan(a.step)) {
            EXPECT_EQ(b.step, a.step);
        }
        EXPECT_EQ(b.meanSamples, a.meanSamples);
        EXPECT_EQ(b.error.rms, a.error.rms);
        EXPECT_EQ(b.error.meanAbs, a.error.meanAbs);
        EXPECT_EQ(b.error.maxAbs, a.error.maxAbs);
        EXPECT_EQ(b.error.volDistRms, a.error.volDistRms);
        EXPECT_EQ(b.error.volDistCount, a.error.volDistCount);
        EXPECT_EQ(b.error.volDistMismatch, a.error.volDistMismatch);
        EXPECT_EQ(*std::min_element(b.seconds.begin(), b.seconds.end()), b.minSeconds);
        EXPECT_EQ(*std::max_element(b.seconds.begin(), b.seconds.end()), b.maxSeconds);
        std::vector<double> sorted = b.seconds;
        std::sort(sorted.begin(), sorted.end());
        EXPECT_EQ(b.medianSeconds, sorted[1]);
    }
    // The step orders use the first image of every timed run
    ASSERT_EQ(three.orders.size(), one.orders.size());
    for (size_t i = 0; i < one.orders.size(); ++i) {
        EXPECT_EQ(three.orders[i].error, one.orders[i].error) << i;
    }
    ASSERT_EQ(three.convergenceRuns.size(), one.convergenceRuns.size());
    for (const BenchRun& c : three.convergenceRuns) EXPECT_EQ(c.seconds.size(), 1u);

    // Progress: every run named once (in repeat 0, in order), then one line per later repeat
    std::vector<std::string> runLines, repeatLines;
    for (const std::string& l : lines) {
        if (l.rfind("run ", 0) == 0) runLines.push_back(l);
        if (l.rfind("repeat ", 0) == 0) repeatLines.push_back(l);
    }
    ASSERT_EQ(runLines.size(), 4u);
    for (size_t k = 0; k < 4; ++k) EXPECT_EQ(runLines[k], "run " + three.runs[k].spec);
    ASSERT_EQ(repeatLines.size(), 2u);
    EXPECT_EQ(repeatLines[0].rfind("repeat 2/3", 0), 0u) << repeatLines[0];
    EXPECT_NE(repeatLines[0].find("reverse"), std::string::npos) << repeatLines[0];
    EXPECT_EQ(repeatLines[1].rfind("repeat 3/3", 0), 0u) << repeatLines[1];
    const auto j = nlohmann::json::parse(three.json);
    EXPECT_EQ(j["repeats"], 3);
    EXPECT_EQ(j["timing"].get<std::string>().rfind("interleaved", 0), 0u);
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
    job = smallJob();
    job.reachTolerances = {1e-2, 0.0};
    EXPECT_THROW(runBench(job), UsageError);
}

namespace {

/// A hand-made run: only the fields reachFor() reads
BenchRun madeRun(const std::string& algorithm, double step, double rms, double median,
                 double samples = 10.0)
{
    BenchRun r;
    r.algorithm = algorithm;
    r.step = step;
    r.error.rms = rms;
    r.medianSeconds = median;
    r.meanSamples = samples;
    return r;
}

} // namespace

TEST(Bench, ReachPicksTheCoarsestStepAtOrBelowTheLevel)
{
    const double none = std::numeric_limits<double>::quiet_NaN();
    // Runs of several algorithms interleaved, steps not sorted
    const std::vector<BenchRun> runs = {
        madeRun("regular", 0.25, 8e-4, 0.40),    // 0
        madeRun("regular", 2.0, 5e-2, 0.05),     // 1
        madeRun("texture", 2.0, 9e-3, 0.03),     // 2: below 1e-2 at the coarsest step ...
        madeRun("regular", 1.0, 1e-2, 0.10),     // 3: exactly at the level: reaches it
        madeRun("texture", 1.0, 1.1e-2, 0.06),   // 4: ... above it at the next one
        madeRun("regular", 0.5, 3e-3, 0.20),     // 5
        madeRun("regular", 0.125, 2e-4, 0.80),   // 6
        madeRun("texture", 0.5, 4e-3, 0.12),     // 7
        madeRun("cellface", none, 5e-3, 0.07),   // 8: no step
        madeRun("splat", none, 2e-2, 0.30),      // 9: no step, above both levels
        madeRun("shearwarp", none, none, 0.01),  // 10: no error measured
    };

    // regular: 1e-2 first reached at step 1 (RMS exactly 1e-2), 1e-3 at 0.25 (8e-4; 0.5 has 3e-3)
    BenchReach r = reachFor(runs, "regular", 1e-2);
    EXPECT_EQ(r.algorithm, "regular");
    EXPECT_EQ(r.tolerance, 1e-2);
    ASSERT_TRUE(r.reached);
    EXPECT_TRUE(r.hasStep);
    EXPECT_EQ(r.run, 3u);
    EXPECT_EQ(r.step, 1.0);
    EXPECT_EQ(r.rms, 1e-2);
    EXPECT_EQ(r.medianSeconds, 0.10);
    r = reachFor(runs, "regular", 1e-3);
    ASSERT_TRUE(r.reached);
    EXPECT_EQ(r.run, 0u);
    EXPECT_EQ(r.step, 0.25);
    EXPECT_EQ(r.medianSeconds, 0.40);
    // A level below every run: not reached, but the algorithm has a step
    r = reachFor(runs, "regular", 1e-4);
    EXPECT_FALSE(r.reached);
    EXPECT_TRUE(r.hasStep);
    EXPECT_TRUE(std::isnan(r.step));
    EXPECT_TRUE(std::isnan(r.medianSeconds));

    // texture: the coarsest step at or below the level, even though step 1 is above it
    r = reachFor(runs, "texture", 1e-2);
    ASSERT_TRUE(r.reached);
    EXPECT_EQ(r.step, 2.0);
    EXPECT_EQ(r.medianSeconds, 0.03);
    EXPECT_FALSE(reachFor(runs, "texture", 1e-3).reached); // best is 4e-3

    // cellface: its one run reaches 1e-2, not 1e-3
    r = reachFor(runs, "cellface", 1e-2);
    ASSERT_TRUE(r.reached);
    EXPECT_FALSE(r.hasStep);
    EXPECT_EQ(r.run, 8u);
    EXPECT_TRUE(std::isnan(r.step));
    EXPECT_EQ(r.medianSeconds, 0.07);
    EXPECT_EQ(r.meanSamples, 10.0);
    EXPECT_FALSE(reachFor(runs, "cellface", 1e-3).reached);

    // splat above both levels; shearwarp without an error (NaN) reaches nothing
    EXPECT_FALSE(reachFor(runs, "splat", 1e-2).reached);
    r = reachFor(runs, "shearwarp", 1.0);
    EXPECT_FALSE(r.reached);
    EXPECT_FALSE(r.hasStep);
    // An algorithm without runs
    r = reachFor(runs, "projection", 1e-2);
    EXPECT_FALSE(r.reached);
    EXPECT_FALSE(r.hasStep);
    EXPECT_EQ(r.algorithm, "projection");
}

TEST(Bench, ReachPrefersASteppedRunAndTheFirstOfEqualSteps)
{
    const double none = std::numeric_limits<double>::quiet_NaN();
    const std::vector<BenchRun> runs = {
        madeRun("a", none, 1e-4, 1.0),  // 0: the spec as given, no step
        madeRun("a", 0.5, 5e-3, 2.0),   // 1
        madeRun("a", 0.5, 6e-3, 3.0),   // 2: the same step again
        madeRun("a", 0.25, 1e-3, 4.0),  // 3
    };
    BenchReach r = reachFor(runs, "a", 1e-2);
    ASSERT_TRUE(r.reached);
    EXPECT_EQ(r.run, 1u);
    EXPECT_EQ(r.step, 0.5);
    EXPECT_EQ(r.medianSeconds, 2.0);
    // Only the unstepped run is at or below 1e-4
    r = reachFor(runs, "a", 1e-4);
    ASSERT_TRUE(r.reached);
    EXPECT_EQ(r.run, 0u);
    EXPECT_FALSE(r.hasStep);
}

TEST(Bench, ReportsTheReachOfEverySpecAndLevel)
{
    // The box is exact for every step (constant opacity: the correction is exact), so every
    // algorithm reaches both levels at its coarsest step
    BenchJob job = smallJob();
    job.scene = "box";
    job.specs = {"regular", "cellface"};
    job.steps = {0.25, 1.0, 0.5};
    job.repeats = 1;
    job.reachTolerances = {1e-2, 1e-3, 1e-5};
    vdbc::test::TempDir dir;
    job.outDir = dir.file("out");
    const BenchReport rep = runBench(job);
    ASSERT_EQ(rep.reach.size(), 6u);
    const char* algos[] = {"regular", "regular", "regular", "cellface", "cellface", "cellface"};
    const double levels[] = {1e-2, 1e-3, 1e-5, 1e-2, 1e-3, 1e-5};
    for (size_t i = 0; i < rep.reach.size(); ++i) {
        SCOPED_TRACE(i);
        const BenchReach& r = rep.reach[i];
        EXPECT_EQ(r.algorithm, algos[i]);
        EXPECT_EQ(r.tolerance, levels[i]);
        ASSERT_TRUE(r.reached);
        EXPECT_EQ(r.rms, rep.runs[r.run].error.rms);
        EXPECT_EQ(r.medianSeconds, rep.runs[r.run].medianSeconds);
        if (i < 3) EXPECT_EQ(r.step, 1.0);
        else EXPECT_FALSE(r.hasStep);
    }
    EXPECT_NE(rep.table.find("reach:"), std::string::npos) << rep.table;
    const auto j = nlohmann::json::parse(vdbc::test::readFile(dir.file("out/bench.json")));
    ASSERT_EQ(j["reach"]["results"].size(), 6u) << j["reach"].dump();
    EXPECT_EQ(j["reach"]["results"][0]["step"], 1.0);
    EXPECT_EQ(j["reach"]["results"][3]["step"], nullptr);
    EXPECT_EQ(j["reach"]["results"][3]["reached"], true);
}
