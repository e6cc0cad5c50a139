// The ray probe: one pixel's samples on both sides, against the render's channels at that
// pixel and against the closed form of a homogeneous medium; its CSV, JSON and plot.
#include "support/Hipip.h"
#include "support/Scenes.h"
#include "support/TempDir.h"

#include <vdbc/core/Exceptions.h>
#include <vdbc/core/Process.h>
#include <vdbc/io/VolumeLoader.h>
#include <vdbc/render/Render.h>
#include <vdbc/report/Probe.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

using namespace vdbc;

namespace {

float channel(const SideResult& r, const std::string& name, int x, int y)
{
    const Channel* c = r.image.find(name);
    EXPECT_NE(c, nullptr) << name;
    return c ? c->data[size_t(y) * size_t(r.image.width) + size_t(x)] : NAN;
}

} // namespace

TEST(Probe, RecordsEqualTheRenderAtThatPixel)
{
    const Volume vol = test::hipipVolume();
    const Camera cam = test::hipipObliqueCamera(20);
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    RenderSettings s = test::hipipRenderSettings();
    s.integrator.thresholds = {0.0, 0.11, 0.5, 0.9};
    for (const Direction dir : {Direction::FrontToBack, Direction::BackToFront}) {
        s.integrator.direction = dir;
        const auto a = makeSideIntegrator(vol, parseAlgorithmSpec("regular:step=0.5"), cam, tf, s);
        const auto b = makeSideIntegrator(vol, parseAlgorithmSpec("cellface"), cam, tf, s, a.get());
        const std::vector<SideResult> sides = renderSides({a.get(), b.get()}, {"A", "B"}, cam, s);
        int hits = 0;
        for (int y = 0; y < 20; y += 3) {
            for (int x = 0; x < 20; x += 3) {
                const ProbeResult p = probePixel({a.get(), b.get()}, {"A", "B"}, {"a", "b"}, cam,
                                                 effectiveIntegratorSettings(s), x, y);
                ASSERT_EQ(p.sides.size(), 2u);
                for (int k = 0; k < 2; ++k) {
                    const ProbeSide& ps = p.sides[size_t(k)];
                    const SideResult& r = sides[size_t(k)];
                    const std::string pre = ps.name + ".";
                    SCOPED_TRACE(pre + " pixel " + std::to_string(x) + "," + std::to_string(y));
                    if (!ps.record.hit) {
                        EXPECT_EQ(channel(r, pre + "nSamples", x, y), 0.0f);
                        EXPECT_TRUE(ps.samples.empty());
                        continue;
                    }
                    ++hits;
                    EXPECT_EQ(float(ps.record.nSamples), channel(r, pre + "nSamples", x, y));
                    EXPECT_EQ(ps.samples.size(), size_t(ps.record.nSamples));
                    EXPECT_EQ(float(ps.record.entry), channel(r, pre + "entryDist", x, y));
                    EXPECT_EQ(ps.record.color.a, channel(r, pre + "A", x, y));
                    // Front to back, the last sample's accumulated opacity is the image's
                    if (dir == Direction::FrontToBack) {
                        EXPECT_EQ(ps.samples.back().accum, channel(r, pre + "A", x, y));
                    }
                    for (int i = 0; i < 4; ++i) {
                        const std::string t = pre + "tau" + std::to_string(i) + ".";
                        const ThresholdRecord& tr = ps.record.tau[i];
                        EXPECT_EQ(tr.reached ? 1.0f : 0.0f, channel(r, t + "reached", x, y));
                        if (!tr.reached) continue;
                        EXPECT_EQ(float(tr.eyeDist), channel(r, t + "eyeDist", x, y));
                        EXPECT_EQ(float(tr.volDist), channel(r, t + "volDist", x, y));
                        EXPECT_EQ(float(tr.samples), channel(r, t + "samples", x, y));
                    }
                }
            }
        }
        EXPECT_GT(hits, 20);
    }
}

TEST(Probe, SamplesOfAHomogeneousMediumByHand)
{
    // A constant box of a = 0.3 per unit (linear TF, value 0.3), looked at down -z: the ray
    // enters at eye distance 11 and leaves at 19 (8 units); regular step 0.5 takes the samples
    // t = 11 + k/2, k = 0 .. 16, world z = 8 - k/2, accumulated opacity 1 - 0.7^(k/2), segments
    // of 0.5 (0 after the last).
    const Volume vol = test::constantBox(9, 0.3f);
    const Camera cam = test::downZ(9);
    RenderSettings s;
    s.integrator.thresholds = {0.5};
    s.integrator.stopOpacity = 1.0;
    s.rangeLo = 0.0f;
    s.rangeHi = 1.0f;
    // (the integrator keeps references to the volume, camera and transfer function)
    const TransferFunction tf = test::linearTf();
    const auto a = makeSideIntegrator(vol, parseAlgorithmSpec("regular:step=0.5"), cam, tf, s);
    const ProbeResult p =
        probePixel({a.get()}, {"A"}, {"regular:step=0.5"}, cam, effectiveIntegratorSettings(s), 4, 4);
    const ProbeSide& side = p.sides.at(0);
    ASSERT_EQ(side.samples.size(), 17u);
    const Vec3d origin = cam.ray(4, 4).eye();
    for (size_t k = 0; k < 17; ++k) {
        const RaySample& x = side.samples[k];
        EXPECT_NEAR(x.t, 11.0 + 0.5 * double(k), 1e-9) << k;
        EXPECT_NEAR(side.world[k][2], 8.0 - 0.5 * double(k), 1e-9) << k;
        EXPECT_NEAR(side.world[k][0], origin[0], 1e-12);
        EXPECT_FLOAT_EQ(x.value, 0.3f);
        EXPECT_FLOAT_EQ(x.c.a, 0.3f);
        EXPECT_NEAR(x.accum, 1.0 - std::pow(0.7, 0.5 * double(k)), 1e-6) << k;
    }
    // The CSV: a header and 17 lines; the segment column 0.5 but for the last
    std::istringstream csv(probeCsv(p));
    std::string line;
    std::getline(csv, line);
    EXPECT_EQ(line, "side,i,eyeDist,volDist,x,y,z,value,r,g,b,a,accum,segment");
    int lines = 0;
    std::string last;
    while (std::getline(csv, line)) {
        ++lines;
        EXPECT_EQ(line.rfind("A," + std::to_string(lines - 1) + ",", 0), 0u) << line;
        last = line;
        const std::string seg = line.substr(line.rfind(',') + 1);
        EXPECT_EQ(std::stod(seg), lines == 17 ? 0.0 : 0.5) << line;
    }
    EXPECT_EQ(lines, 17);
    // The JSON: the same columns, the threshold where Beer-Lambert puts it
    const nlohmann::json j = nlohmann::json::parse(probeJson(p));
    EXPECT_EQ(j["pixel"], nlohmann::json({4, 4}));
    const nlohmann::json& A = j["sides"]["A"];
    EXPECT_EQ(A["nSamples"], 17);
    EXPECT_EQ(A["samples"]["eyeDist"].size(), 17u);
    EXPECT_EQ(A["samples"]["segment"][16], 0.0);
    EXPECT_EQ(A["tau"][0]["threshold"], "0.5");
    EXPECT_EQ(A["tau"][0]["reached"], true);
    // Beer-Lambert with the voxels' opacity as stored, 0.3f: 1 - (1 - 0.3f)^d = 0.5
    EXPECT_NEAR(A["tau"][0]["volDist"].get<double>(), std::log(0.5) / std::log(1.0 - double(0.3f)), 1e-9);
    EXPECT_NEAR(A["entryDist"].get<double>(), 11.0, 1e-9);
    // Outside the image: a usage error naming the valid range
    try {
        probePixel({a.get()}, {"A"}, {"x"}, cam, effectiveIntegratorSettings(s), 8, 0);
        FAIL();
    } catch (const UsageError& e) {
        EXPECT_NE(std::string(e.what()).find("x must lie in 0..7"), std::string::npos) << e.what();
    }
}

TEST(Probe, PlotMarksEveryTauCrossing)
{
    const Volume vol = test::constantBox(9, 0.3f);
    const Camera cam = test::downZ(9);
    RenderSettings s;
    s.integrator.thresholds = {0.11, 0.5, 0.999};
    s.integrator.stopOpacity = 1.0;
    s.rangeLo = 0.0f;
    s.rangeHi = 1.0f;
    const TransferFunction tf = test::linearTf();
    const auto a = makeSideIntegrator(vol, parseAlgorithmSpec("regular:step=0.5"), cam, tf, s);
    const auto b = makeSideIntegrator(vol, parseAlgorithmSpec("cellface"), cam, tf, s, a.get());
    const ProbeResult p = probePixel({a.get(), b.get()}, {"A", "B"}, {"regular", "cellface"}, cam,
                                     effectiveIntegratorSettings(s), 3, 5);
    test::TempDir dir;
    std::vector<std::string> files;
    const std::string why = writeProbePlot(p, dir.path(), "probe", files);
    std::ifstream gp(dir.file("probe.gp"));
    std::stringstream text;
    text << gp.rdbuf();
    // tau 0.999 is not reached in 8 units (1 - 0.7^8 = 0.94): two crossings per side
    size_t arrows = 0;
    for (size_t at = text.str().find("set arrow"); at != std::string::npos;
         at = text.str().find("set arrow", at + 1)) {
        ++arrows;
    }
    EXPECT_EQ(arrows, 4u);
    EXPECT_NE(text.str().find("A tau1 0.5"), std::string::npos);
    if (programInPath("gnuplot")) {
        EXPECT_EQ(why, "");
        EXPECT_GT(std::filesystem::file_size(dir.file("probe.png")), 1000u);
        EXPECT_EQ(files.size(), 3u);
    } else {
        EXPECT_NE(why.find("gnuplot not found"), std::string::npos);
    }
}

TEST(Process, RunsAnArgumentVectorWithoutAShell)
{
    // A file name with a quote and a semicolon reaches the program as one argument
    test::TempDir dir;
    const ProcessResult r = runProcess({"printf", "%s|", "a'b; echo no", "c"}, dir.path(), 10.0);
    EXPECT_TRUE(r.started);
    EXPECT_EQ(r.exitCode, 0);
    EXPECT_EQ(r.output, "a'b; echo no|c|");
    EXPECT_FALSE(runProcess({"vdbc-no-such-program"}, "", 10.0).started);
    const ProcessResult slow = runProcess({"sleep", "5"}, "", 0.2);
    EXPECT_TRUE(slow.timedOut);
    EXPECT_EQ(runProcess({"sh", "-c", "exit 3"}, "", 10.0).exitCode, 3);
    EXPECT_TRUE(programInPath("sh"));
    EXPECT_FALSE(programInPath("vdbc-no-such-program"));
}
