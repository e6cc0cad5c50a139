/// @file TestSequence.cpp
/// @brief Frame sequences (issue 33): patterns and frame lists, the progress meter's redraw
/// limit, and whole `vdb_compare compare` (and `diff`) sequences of tiny raw and .vdb volumes written here:
/// each frame's outputs against a single run of that frame, the exit code against the frames'
/// gates, missing frames, --resume, sequence.json/csv/png.

#include "support/Run.h"
#include "support/TempDir.h"

#include <vdbc/core/Exceptions.h>
#include <vdbc/io/Preview.h>
#include <vdbc/sequence/FramePattern.h>
#include <vdbc/sequence/Progress.h>

#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>
#include <openvdb/io/File.h>

#include <gtest/gtest.h>

#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using vdbc::test::readFile;
using vdbc::test::runTool;
using vdbc::test::TempDir;
using vdbc::test::writeFile;

// ------------------------------------------------------------------------------------------------
// Patterns and frame lists

TEST(FramePattern, TokensPadAndExpand)
{
    const auto hashes = vdbc::parseFramePattern("cache/smoke.####.vdb");
    ASSERT_TRUE(hashes);
    EXPECT_EQ(hashes->path(7), "cache/smoke.0007.vdb");
    EXPECT_EQ(hashes->path(12345), "cache/smoke.12345.vdb"); // wider than the padding: in full
    EXPECT_EQ(vdbc::parseFramePattern("a.%04d.nhdr")->path(42), "a.0042.nhdr");
    EXPECT_EQ(vdbc::parseFramePattern("a.%d.raw")->path(42), "a.42.raw");
    EXPECT_EQ(vdbc::parseFramePattern("a.$F4.vdb")->path(3), "a.0003.vdb");
    EXPECT_EQ(vdbc::parseFramePattern("a.$F.vdb")->path(3), "a.3.vdb");
    EXPECT_EQ(vdbc::parseFramePattern("dir.#/a.#.vdb")->path(3), "dir.#/a.3.vdb"); // the file name only
    EXPECT_FALSE(vdbc::parseFramePattern("volumes/plain_64.vdb"));
    EXPECT_FALSE(vdbc::parseFramePattern("100%.vdb"));
    EXPECT_THROW(vdbc::parseFramePattern("a.####.$F4.vdb"), vdbc::UsageError);
}

TEST(FramePattern, FramesOnDiskReadBackExactly)
{
    TempDir dir;
    for (const char* n : {"s.0001.vdb", "s.0002.vdb", "s.0010.vdb", "s.12345.vdb", "s.02.vdb",
                          "s.00003.vdb", "s.0004.vdb.bak", "t.0005.vdb"}) {
        writeFile(dir.file(n), "x");
    }
    const auto p = vdbc::parseFramePattern(dir.file("s.####.vdb"));
    // s.02 and s.00003 are not what path() writes for 2 and 3
    EXPECT_EQ(p->framesOnDisk(), (std::vector<int>{1, 2, 10, 12345}));
}

TEST(FrameList, Grammar)
{
    EXPECT_EQ(vdbc::parseFrameList("1001-1003"), (std::vector<int>{1001, 1002, 1003}));
    EXPECT_EQ(vdbc::parseFrameList("1-9x4,8,2"), (std::vector<int>{1, 2, 5, 8, 9}));
    EXPECT_EQ(vdbc::parseFrameList("7"), (std::vector<int>{7}));
    for (const char* bad : {"", "5-1", "1-3x0", "a", "1-", "-3", "1,,2", "1-3x"}) {
        EXPECT_THROW(vdbc::parseFrameList(bad), vdbc::UsageError) << bad;
    }
    try {
        vdbc::parseFrameList("9-2");
    } catch (const vdbc::UsageError& e) {
        EXPECT_NE(std::string(e.what()).find("--frames '9-2'"), std::string::npos) << e.what();
    }
    EXPECT_EQ(vdbc::frameListText({1, 2, 3, 7, 9, 10}), "1-3,7,9-10");
}

// ------------------------------------------------------------------------------------------------
// Progress

TEST(Progress, BarRedrawsAtMostFourTimesASecond)
{
    using Clock = vdbc::ProgressMeter::Clock;
    Clock::time_point now{};
    std::string out;
    vdbc::ProgressMeter m(vdbc::ProgressMode::Bar, 2, [&](const std::string& s) { out += s; },
                          [&] { return now; });
    m.beginFrame(0, 1001); // drawn: the start of a frame
    EXPECT_EQ(m.draws(), 1);
    // 2000 tiles in 1.6 s: a draw at most every 0.25 s, so 1.6 / 0.25 = 6 more at most
    for (int i = 1; i <= 2000; ++i) {
        now = Clock::time_point{} + std::chrono::microseconds(800 * i);
        m.renderProgress(size_t(i), 2000);
    }
    EXPECT_LE(m.draws(), 1 + 7);
    EXPECT_GE(m.draws(), 1 + 5);
    const int before = m.draws();
    m.endFrame("PASS"); // the end of a frame is always drawn
    EXPECT_EQ(m.draws(), before + 1);
    EXPECT_NE(out.find("frame 1/2 (1001)  50%"), std::string::npos) << out;
    // Half the work in 1.6 s: 1.6 s left
    EXPECT_NE(out.find("ETA 2s"), std::string::npos) << out;
    EXPECT_EQ(out.find('\n'), std::string::npos); // redrawn in place
}

TEST(Progress, LinesPerFrameAndPerTenPercent)
{
    std::string out;
    vdbc::ProgressMeter m(vdbc::ProgressMode::Lines, 4, [&](const std::string& s) { out += s; });
    m.beginFrame(0, 7);
    for (int i = 1; i <= 256; ++i) m.renderProgress(size_t(i), 256);
    m.endFrame("PASS");
    int lines = 0;
    for (char c : out) lines += c == '\n';
    EXPECT_EQ(lines, 10 + 1) << out;
    EXPECT_NE(out.find("frame 7: rendering 10%\n"), std::string::npos) << out;
    EXPECT_NE(out.find("frame 7: rendering 100%\n"), std::string::npos) << out;
    EXPECT_NE(out.find("frame 7 PASS (1/4, 25%, ETA"), std::string::npos) << out;
    EXPECT_THROW(vdbc::parseProgressMode("loud", true), vdbc::UsageError);
    EXPECT_EQ(vdbc::parseProgressMode("auto", false), vdbc::ProgressMode::Lines);
    EXPECT_EQ(vdbc::parseProgressMode("auto", true), vdbc::ProgressMode::Bar);
}

TEST(Progress, BarShowsTheStagesAfterTheRenderWithTheirEta)
{
    using Clock = vdbc::ProgressMeter::Clock;
    Clock::time_point now{};
    const auto at = [&](int ms) { now = Clock::time_point{} + std::chrono::milliseconds(ms); };
    std::string out;
    vdbc::ProgressMeter m(vdbc::ProgressMode::Bar, 2, [&](const std::string& s) { out += s; },
                          [&] { return now; });
    m.beginFrame(0, 1001); // draw 1 at 0 s
    for (int i = 1; i <= 100; ++i) { // the render: 0.1 s, every call within 0.25 s of draw 1
        at(i);
        m.renderProgress(size_t(i), 100);
    }
    at(120);
    m.stage("statistics");
    at(200);
    m.stage("writing compare.exr");
    EXPECT_EQ(m.draws(), 1); // both within 0.25 s of the last draw
    // The ticker's call after 0.25 s shows the stage. Before any finished frame the render is
    // half a frame: done = 0.5 / 2 frames = 25 %; ETA 0.26 s * 0.75 / 0.25 = 0.78 s -> 1 s
    out.clear();
    at(260);
    m.tick();
    EXPECT_EQ(m.draws(), 2);
    EXPECT_NE(out.find("frame 1/2 (1001)  25% ETA 1s  writing compare.exr"), std::string::npos) << out;
    at(300);
    m.tick(); // 0.04 s after the last draw: none
    EXPECT_EQ(m.draws(), 2);
    at(1000);
    m.endFrame("PASS"); // draw 3. The render's share of frame 1001: 0.1 s of 1.0 s
    m.beginFrame(1, 1002); // draw 4 at 1.0 s
    at(1300);
    out.clear();
    m.renderProgress(50, 100); // half the render = 0.05 of the frame: (1 + 0.05) / 2 = 52.5 %
    // ETA 1.3 s * 0.475 / 0.525 = 1.18 s -> 2 s
    EXPECT_NE(out.find("frame 2/2 (1002)  52% ETA 2s  rendering"), std::string::npos) << out;
    EXPECT_EQ(m.draws(), 5);
    // A tick every 10 ms for 1 s redraws every 0.25 s: at 1.55, 1.80, 2.05 and 2.30 s
    for (int t = 1310; t <= 2300; t += 10) {
        at(t);
        m.tick();
    }
    EXPECT_EQ(m.draws(), 5 + 4);
}

TEST(Progress, LinesHaveOneLinePerStageWithTheEta)
{
    using Clock = vdbc::ProgressMeter::Clock;
    Clock::time_point now{};
    std::string out;
    vdbc::ProgressMeter m(vdbc::ProgressMode::Lines, 4, [&](const std::string& s) { out += s; },
                          [&] { return now; });
    m.beginFrame(0, 7);
    for (int i = 1; i <= 10; ++i) m.renderProgress(size_t(i), 10);
    now = Clock::time_point{} + std::chrono::seconds(1);
    m.stage("writing compare.exr");
    m.tick(); // nothing in Lines mode
    m.endFrame("PASS");
    int lines = 0;
    for (char c : out) lines += c == '\n';
    EXPECT_EQ(lines, 10 + 1 + 1) << out;
    // Half of frame 1 of 4 done: 12.5 %; ETA 1 s * 0.875 / 0.125 = 7 s
    EXPECT_NE(out.find("frame 7: rendering 100%\nframe 7: writing compare.exr (1/4, 12%, ETA 7s)\nframe 7 PASS"),
              std::string::npos) << out;
    // A single run: no frame
    std::string one;
    vdbc::ProgressMeter s(vdbc::ProgressMode::Lines, 1, [&](const std::string& t) { one += t; },
                          [&] { return now; });
    s.beginFrame(0, -1);
    s.stage("statistics");
    EXPECT_EQ(one, "statistics (0%, ETA --)\n");
}

// ------------------------------------------------------------------------------------------------
// Whole sequences through the tool

constexpr int kN = 6; // voxels per axis

/// Frame k of side A: (7x + 3y + kz) mod 120, u8, x fastest; frame 3 is 1 everywhere
std::vector<unsigned char> volumeA(int k)
{
    std::vector<unsigned char> v(size_t(kN * kN * kN));
    for (int z = 0; z < kN; ++z)
        for (int y = 0; y < kN; ++y)
            for (int x = 0; x < kN; ++x)
                v[size_t((z * kN + y) * kN + x)] = k == 3 ? 1 : (unsigned char)((7 * x + 3 * y + k * z) % 120);
    return v;
}

/// Side B: A, but frame 2 has voxel (3,3,3) one step higher and frame 3 is 255 everywhere.
/// With the grey TF (opacity 0.1 u per voxel, colour white, u = value / 255 in frame 3's range
/// 0..255): frame 3's B opacity through the centre of the 5-voxel-wide volume is at least
/// 1 - 0.9^5 = 0.41 against A's at most 1 - (1 - 0.1 / 255)^(6 sqrt 3) = 0.004, |d| > 0.3; frame 2's one step (du = 1/255 within the
/// voxel's trilinear support, at most 2 sqrt(3) voxels of any ray) changes a pixel by at most
/// about 0.1 * 3.5 / 255 = 0.0014 < 0.3, and the pixel nearest the voxel by far more than 1e-6.
std::vector<unsigned char> volumeB(int k)
{
    std::vector<unsigned char> v = volumeA(k);
    if (k == 2) v[size_t((3 * kN + 3) * kN + 3)] += 1;
    if (k == 3) std::fill(v.begin(), v.end(), 255);
    return v;
}

/// Frames 1..4 of both sides: a.NNNN.raw and b.NNNN.raw
void writeRawFrames(const TempDir& dir)
{
    for (int k = 1; k <= 4; ++k) {
        char a[32], b[32];
        std::snprintf(a, sizeof a, "a.%04d.raw", k);
        std::snprintf(b, sizeof b, "b.%04d.raw", k);
        writeFile(dir.file(a), volumeA(k));
        writeFile(dir.file(b), volumeB(k));
    }
}

/// The options of every run: frame 2 warns (|d| > 1e-6), frame 3 fails (|d| > 0.3)
const std::string kOpts = " --raw-dims 6,6,6 --raw-type u8 --tf grey --res 16x16 --warn 1e-6 --fail 0.3";

Json readJson(const std::string& path) { return Json::parse(readFile(path)); }

std::string seqArgs(const TempDir& dir, const std::string& out)
{
    return "compare '" + dir.file("a.####.raw") + "' '" + dir.file("b.$F4.raw") + "'" + kOpts +
           " -o '" + dir.file(out) + "'";
}

TEST(Sequence, ExitCodeIsTheWorstFrames)
{
    TempDir dir;
    writeRawFrames(dir);
    // Frames 1 and 4: A = B, PASS; frame 2 warns; frame 3 fails
    EXPECT_EQ(runTool(seqArgs(dir, "all") + " -q").exitCode, 2);
    EXPECT_EQ(runTool(seqArgs(dir, "p124") + " --frames 1-2,4 -q").exitCode, 1);
    EXPECT_EQ(runTool(seqArgs(dir, "p14") + " --frames 1-4x3 -q").exitCode, 0);
    const Json s = readJson(dir.file("all/sequence.json"));
    ASSERT_EQ(s["frames"].size(), 4u);
    const int expected[4] = {0, 1, 2, 0};
    for (int i = 0; i < 4; ++i) {
        EXPECT_EQ(s["frames"][i]["frame"], i + 1);
        EXPECT_EQ(s["frames"][i]["exitCode"], expected[i]) << i;
        EXPECT_EQ(s["frames"][i]["folder"], "frames/000" + std::to_string(i + 1));
    }
    EXPECT_EQ(s["worstFrame"], 3);
    EXPECT_EQ(s["exitCode"], 2);
    // A = B: exactly zero difference
    EXPECT_EQ(s["frames"][0]["statistics"]["image.rms"], 0.0);
    EXPECT_EQ(s["frames"][3]["statistics"]["image.maxAbs"], 0.0);
    EXPECT_EQ(s["frames"][2]["result"], "FAILURE");
    EXPECT_EQ(s["frames"][2]["gate"]["text"], "image --fail 0.3");
    EXPECT_EQ(readJson(dir.file("p14/sequence.json"))["worstFrame"], 1); // ties: the first
    const auto out = runTool(seqArgs(dir, "all"));
    EXPECT_NE(out.output.find("FAILURE: frame 3 (1 of 4 frames failed)"), std::string::npos) << out.output;
}

TEST(Sequence, EachFrameIsASingleRunOfThatFrame)
{
    TempDir dir;
    writeRawFrames(dir);
    ASSERT_EQ(runTool(seqArgs(dir, "seq") + " -q").exitCode, 2);
    for (int k = 2; k <= 3; ++k) {
        const std::string f = "000" + std::to_string(k);
        const std::string single = "s" + f;
        // the same command line, with the frame's files
        const auto r = runTool("compare '" + dir.file("a." + f + ".raw") + "' '" + dir.file("b." + f + ".raw") +
                               "'" + kOpts + " -o '" + dir.file(single) + "' -q");
        ASSERT_EQ(r.exitCode, k == 2 ? 1 : 2) << r.output;
        const std::string frameDir = dir.file("seq/frames/" + f);
        // The EXR byte for byte (its attributes hold the command line and the volumes' paths)
        EXPECT_EQ(readFile(frameDir + "/compare.exr"), readFile(dir.file(single + "/compare.exr")));
        EXPECT_EQ(readFile(frameDir + "/preview/diff.luminance.png"), readFile(dir.file(single + "/preview/diff.luminance.png")));
        const Json a = readJson(frameDir + "/summary.json"), b = readJson(dir.file(single + "/summary.json"));
        for (const char* key : {"sides", "difference", "gates", "effective", "exitCode", "files"}) {
            EXPECT_EQ(a[key], b[key]) << key;
        }
        // run.ini: the single run's, but for its folder
        std::string ini = readFile(dir.file(single + "/run.ini"));
        const size_t o = ini.find("output = ");
        ini.replace(o, ini.find('\n', o) - o, "output = " + frameDir);
        EXPECT_EQ(readFile(frameDir + "/run.ini"), ini);
        // sequence.csv's row of the frame: the summary's numbers
        const Json s = readJson(dir.file("seq/sequence.json"));
        EXPECT_EQ(s["frames"][k - 1]["statistics"]["image.rms"], b["difference"]["image"]["rms"]);
        EXPECT_EQ(s["frames"][k - 1]["statistics"]["diff.tau0.volDist.max"], b["difference"]["metrics"]["tau0.volDist"]["max"]);
        EXPECT_EQ(s["frames"][k - 1]["worstPixel"]["x"], b["difference"]["image"]["maxPixel"][0]);
    }
    // sequence.csv: a header and one row per frame, the frame's exit code in column 3
    std::istringstream csv(readFile(dir.file("seq/sequence.csv")));
    std::vector<std::string> rows;
    for (std::string l; std::getline(csv, l);) rows.push_back(l);
    ASSERT_EQ(rows.size(), 5u);
    EXPECT_EQ(rows[0].rfind("frame,status,exitCode,result,image.rms,", 0), 0u) << rows[0];
    EXPECT_EQ(rows[3].rfind("3,done,2,FAILURE,", 0), 0u) << rows[3];
    const vdbc::Rgb8Image png = vdbc::readPng(dir.file("seq/sequence.png"));
    EXPECT_GT(png.width, 400);
    EXPECT_GT(png.height, 400); // two plots, one under the other
}

TEST(Sequence, VdbFramesFoundOnDisk)
{
    openvdb::initialize();
    TempDir dir;
    for (int k : {5, 6, 8}) {
        auto g = openvdb::FloatGrid::create(0.0f);
        g->setName("density");
        g->tree().setValue(openvdb::Coord(1, 2, 3), float(k));
        g->tree().setValue(openvdb::Coord(2, 2, 3), 1.0f);
        char name[32];
        std::snprintf(name, sizeof name, "v.%04d.vdb", k);
        openvdb::io::File(dir.file(name)).write({g});
    }
    // Every frame found (5, 6, 8), B the same volumes: PASS
    const auto r = runTool("compare '" + dir.file("v.%04d.vdb") + "' '" + dir.file("v.%04d.vdb") +
                           "' --res 8x8 --fail 0.1 -o '" + dir.file("out") + "' --progress lines");
    EXPECT_EQ(r.exitCode, 0) << r.output;
    const Json s = readJson(dir.file("out/sequence.json"));
    ASSERT_EQ(s["frames"].size(), 3u);
    EXPECT_EQ(s["frames"][2]["frame"], 8);
    EXPECT_TRUE(fs::exists(dir.file("out/frames/0008/compare.exr")));
    EXPECT_NE(r.output.find("frame 8 PASS (3/3, 100%"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("PASS (3 frames)"), std::string::npos) << r.output;
}

TEST(Sequence, ProgressShowsEveryStageAfterTheRender)
{
    TempDir dir;
    writeRawFrames(dir);
    // Lines: per frame, after its render's 100 % line, one line per stage in the order the run
    // writes (Pipeline.h's Job::stage), each once, then the frame's line
    const auto r = runTool(seqArgs(dir, "lines") + " --frames 1-2 --progress lines");
    ASSERT_EQ(r.exitCode, 1) << r.output;
    const std::vector<std::string> stages{"statistics", "writing compare.exr", "writing metrics.vdb",
                                          "writing previews", "writing summary.json", "writing report.html"};
    for (int f : {1, 2}) {
        const std::string pre = "frame " + std::to_string(f) + ": ";
        size_t at = r.output.find(pre + "rendering 100%\n");
        ASSERT_NE(at, std::string::npos) << r.output;
        for (const std::string& st : stages) {
            const std::string line = "\n" + pre + st + " (" + std::to_string(f) + "/2, ";
            const size_t next = r.output.find(line, at);
            ASSERT_NE(next, std::string::npos) << st << "\n" << r.output;
            EXPECT_EQ(r.output.find(line, next + 1), std::string::npos) << st << " twice";
            at = next;
        }
        EXPECT_NE(r.output.find("\nframe " + std::to_string(f) + (f == 1 ? " PASS (" : " WARNING ("), at),
                  std::string::npos) << r.output; // the frame's line after its stages
    }
    // The bar, forced off a terminal: drawn at each frame's start and end, otherwise at most
    // once per 0.25 s of the run
    const auto t0 = std::chrono::steady_clock::now();
    const auto b = runTool(seqArgs(dir, "bar") + " --progress bar");
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_EQ(b.exitCode, 2) << b.output;
    const auto draws = std::count(b.output.begin(), b.output.end(), '\r');
    EXPECT_GE(draws, 2 * 4);
    EXPECT_LE(double(draws), 2 * 4 + wall / 0.25 + 1) << b.output;
    EXPECT_NE(b.output.find("frame 4/4 (4) 100%"), std::string::npos) << b.output;
}

TEST(Sequence, MissingFramesAreAnInputErrorOrSkipped)
{
    TempDir dir;
    writeRawFrames(dir);
    fs::remove(dir.file("b.0002.raw"));
    fs::remove(dir.file("a.0004.raw"));
    auto r = runTool(seqArgs(dir, "out"));
    EXPECT_EQ(r.exitCode, 4) << r.output;
    EXPECT_NE(r.output.find("2 of 4 frames missing: A '" + dir.file("a.####.raw") + "' frames 4; B '" +
                            dir.file("b.$F4.raw") + "' frames 2"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir.file("out/frames/0001"))); // refused before any frame ran
    r = runTool(seqArgs(dir, "out") + " --missing skip -q");
    EXPECT_EQ(r.exitCode, 2) << r.output; // frame 3 still fails
    const Json s = readJson(dir.file("out/sequence.json"));
    EXPECT_EQ(s["framesMissing"], Json::array({2, 4}));
    EXPECT_EQ(s["frames"][1]["status"], "missing");
    EXPECT_EQ(runTool(seqArgs(dir, "x") + " --missing ignore").exitCode, 3);
    EXPECT_EQ(runTool(seqArgs(dir, "x") + " --frames 3-1").exitCode, 3);
    // --frames without a pattern
    EXPECT_EQ(runTool("compare '" + dir.file("a.0001.raw") + "' --b cellface" + kOpts + " --frames 1 -o '" +
                      dir.file("x") + "'").exitCode, 3);
}

TEST(Sequence, ChunksMergedEqualOneProcess)
{
    TempDir dir;
    writeRawFrames(dir);
    // One process into out, moved aside (the frames' files name their folder)
    ASSERT_EQ(runTool(seqArgs(dir, "out") + " -q").exitCode, 2);
    fs::rename(dir.file("out"), dir.file("one"));
    // Two chunks into the same folder, then the summary
    ASSERT_EQ(runTool(seqArgs(dir, "out") + " --frames 3-4 --no-sequence-summary -q").exitCode, 2);
    ASSERT_EQ(runTool(seqArgs(dir, "out") + " --frames 1-2 --no-sequence-summary -q").exitCode, 1);
    EXPECT_FALSE(fs::exists(dir.file("out/sequence.json")));
    EXPECT_EQ(runTool("merge '" + dir.file("out") + "' -o '" + dir.file("out") + "' -q").exitCode, 2);
    for (const char* f : {"sequence.json", "sequence.csv", "sequence.png", "frames/0003/compare.exr"}) {
        EXPECT_EQ(readFile(dir.file(std::string("out/") + f)), readFile(dir.file(std::string("one/") + f))) << f;
    }
    // Chunks in two folders: the frames copied, the same summary
    ASSERT_EQ(runTool(seqArgs(dir, "c1") + " --frames 1-2 --no-sequence-summary -q").exitCode, 1);
    ASSERT_EQ(runTool(seqArgs(dir, "c2") + " --frames 3-4 --no-sequence-summary -q").exitCode, 2);
    EXPECT_EQ(runTool("merge '" + dir.file("c1") + "' '" + dir.file("c2") + "' -o '" + dir.file("m") + "' -q").exitCode, 2);
    EXPECT_EQ(readFile(dir.file("m/sequence.json")), readFile(dir.file("one/sequence.json")));
    EXPECT_TRUE(fs::exists(dir.file("m/frames/0004/compare.exr")));
    const auto r = runTool("merge '" + dir.file("c1") + "' '" + dir.file("m") + "' -o '" + dir.file("m2") + "'");
    EXPECT_EQ(r.exitCode, 4);
    EXPECT_NE(r.output.find("frame 0001 is in both"), std::string::npos) << r.output;
    // An unknown --plot column, with the closest valid one
    const auto p = runTool(seqArgs(dir, "p") + " --plot image.rmss");
    EXPECT_EQ(p.exitCode, 3);
    EXPECT_NE(p.output.find("did you mean 'image.rms'"), std::string::npos) << p.output;
}

/// @a args (a sequence of frames 1-3 into DIR) run for frames 1-2 (exit 1), then with --resume
/// for frames 1-3 (exit 2): frames 1 and 2 are resumed (frame 1's @a file in DIR/frames/0001,
/// replaced meanwhile, is not written again), frame 3 runs and fails. @return the second run
vdbc::test::RunResult resumeAfterTwoFrames(const std::string& args, const std::string& dir, const std::string& file)
{
    EXPECT_EQ(runTool(args + " --frames 1-2 -q").exitCode, 1);
    const std::string kept = dir + "/frames/0001/" + file;
    writeFile(kept, "kept");
    const auto r = runTool(args + " --frames 1-3 --resume --progress lines");
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_EQ(readFile(kept), "kept");
    for (const char* line : {"frame 1 resumed (1/3", "frame 2 resumed (2/3", "frame 3 FAILURE (3/3"}) {
        EXPECT_NE(r.output.find(line), std::string::npos) << line << "\n" << r.output;
    }
    return r;
}

TEST(Sequence, ResumeSkipsFramesWithTheSameRunIni)
{
    TempDir dir;
    writeRawFrames(dir);
    auto r = resumeAfterTwoFrames(seqArgs(dir, "out"), dir.file("out"), "compare.exr");
    const Json s = readJson(dir.file("out/sequence.json"));
    EXPECT_EQ(s["frames"][1]["exitCode"], 1); // frame 2's record read back
    // Other settings: every frame runs again
    r = runTool(seqArgs(dir, "out") + " --frames 1 --resume --stop-opacity 0.95 -q");
    EXPECT_EQ(r.exitCode, 0) << r.output;
    EXPECT_NE(readFile(dir.file("out/frames/0001/compare.exr")), "kept");
    EXPECT_EQ(readJson(dir.file("out/frames/0001/summary.json"))["effective"]["stopOpacity"], 0.95);
}

// A frame's summary.json is read back by `merge` and `--resume`: a damaged one (a field of
// another type, a FIFO) is an input error naming it for merge, and a frame that runs again for
// --resume; never an internal error or a hang
TEST(Sequence, DamagedFrameSummariesAreInputErrorsOrRunAgain)
{
    TempDir dir;
    writeRawFrames(dir);
    ASSERT_EQ(runTool(seqArgs(dir, "out") + " --frames 1-2 -q").exitCode, 1);
    const std::string summary = dir.file("out/frames/0002/summary.json");
    const std::string good = readFile(summary);
    Json s = Json::parse(good);
    s["gates"]["result"] = 7; // a string in the schema
    writeFile(summary, s.dump());
    auto r = runTool("merge '" + dir.file("out") + "' -o '" + dir.file("m") + "'");
    EXPECT_EQ(r.exitCode, 4) << r.output;
    EXPECT_NE(r.output.find("frames/0002/summary.json' is malformed"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("internal error"), std::string::npos) << r.output;
    // --resume runs the damaged frame again and keeps the other
    writeFile(dir.file("out/frames/0001/compare.exr"), "kept");
    r = runTool(seqArgs(dir, "out") + " --frames 1-2 --resume --progress lines");
    EXPECT_EQ(r.exitCode, 1) << r.output;
    EXPECT_NE(r.output.find("frame 1 resumed"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("frame 2 resumed"), std::string::npos) << r.output;
    EXPECT_EQ(readFile(dir.file("out/frames/0001/compare.exr")), "kept");
    EXPECT_EQ(readJson(summary)["gates"]["result"], "WARNING");
    // A FIFO in a summary's place: refused at once (timeout: a read that blocks fails the test)
    fs::remove(summary);
    ASSERT_EQ(::mkfifo(summary.c_str(), 0600), 0);
    r = runTool("merge '" + dir.file("out") + "' -o '" + dir.file("m") + "'", "VDBC_TEST=1 timeout 60");
    EXPECT_EQ(r.exitCode, 4) << r.output;
    EXPECT_NE(r.output.find("FIFO"), std::string::npos) << r.output;
}

} // namespace

// ------------------------------------------------------------------------------------------------
// `diff` over frames (issue 34): the same sequence machinery, one runDiff per frame

/// Frames 1..3 of two caches, grid "density": 20 active voxels (i,0,0), i < 20, of value 1 in
/// A; in B frame 1 is A, frame 2 has voxel (3,0,0) at 1.5, frame 3 voxels i < 10 at 3. So,
/// by hand: values differing 0, 1, 10 of the 20; max |d| 0, 0.5, 2; mean d 0, 0.5/20, 20/20;
/// RMS 0, sqrt(0.25/20), sqrt(40/20)
void writeDiffFrames(const TempDir& dir)
{
    openvdb::initialize();
    for (int k = 1; k <= 3; ++k) {
        for (const char* side : {"a", "b"}) {
            auto g = openvdb::FloatGrid::create(0.0f);
            g->setName("density");
            for (int i = 0; i < 20; ++i) g->tree().setValue(openvdb::Coord(i, 0, 0), 1.0f);
            if (side[0] == 'b' && k == 2) g->tree().setValue(openvdb::Coord(3, 0, 0), 1.5f);
            if (side[0] == 'b' && k == 3) {
                for (int i = 0; i < 10; ++i) g->tree().setValue(openvdb::Coord(i, 0, 0), 3.0f);
            }
            char name[32];
            std::snprintf(name, sizeof name, "%s.%04d.vdb", side, k);
            openvdb::io::File(dir.file(name)).write({g});
        }
    }
}

std::string diffSeqArgs(const TempDir& dir, const std::string& out)
{
    return "diff '" + dir.file("a.####.vdb") + "' '" + dir.file("b.%04d.vdb") + "' --warn 0.1 --fail 1 -o '" +
           dir.file(out) + "'";
}

TEST(Sequence, DiffComparesCachesFrameByFrame)
{
    TempDir dir;
    writeDiffFrames(dir);
    const auto r = runTool(diffSeqArgs(dir, "seq"));
    EXPECT_EQ(r.exitCode, 2) << r.output; // frame 3 fails: 10 voxels have |d| = 2 > 1
    EXPECT_NE(r.output.find("FAILURE: frame 3 (1 of 3 frames failed): grid 'density': 10 of 20 voxels"),
              std::string::npos) << r.output;
    const Json s = readJson(dir.file("seq/sequence.json"));
    EXPECT_EQ(s["command"], "diff");
    ASSERT_EQ(s["frames"].size(), 3u);
    EXPECT_EQ(s["worstFrame"], 3);
    EXPECT_EQ(s["exitCode"], 2);
    const int exitCodes[3] = {0, 1, 2}, differ[3] = {0, 1, 10};
    const double maxAbs[3] = {0.0, 0.5, 2.0}, mean[3] = {0.0, 0.5 / 20, 1.0};
    const double rms[3] = {0.0, std::sqrt(0.25 / 20), std::sqrt(2.0)};
    for (int i = 0; i < 3; ++i) {
        const Json& st = s["frames"][i]["statistics"];
        EXPECT_EQ(s["frames"][i]["exitCode"], exitCodes[i]) << i;
        EXPECT_EQ(st["density.valueDiffers"], differ[i]) << i;
        EXPECT_EQ(st["density.union"], 20) << i;
        EXPECT_EQ(st["density.onlyA"], 0) << i;
        EXPECT_DOUBLE_EQ(st["density.d.maxAbs"].get<double>(), maxAbs[i]) << i;
        EXPECT_NEAR(st["density.d.mean"].get<double>(), mean[i], 1e-15) << i;
        EXPECT_NEAR(st["density.d.rms"].get<double>(), rms[i], 1e-15) << i;
    }
    EXPECT_TRUE(s["frames"][0]["worstPixel"].is_null()); // no |d| > 0
    EXPECT_EQ(s["frames"][1]["worstPixel"]["ijk"], Json::array({3, 0, 0}));
    EXPECT_EQ(s["frames"][1]["result"], "WARNING");
    EXPECT_EQ(s["plot"], Json::array({"density.d.maxAbs", "density.d.rms"}));
    EXPECT_TRUE(fs::exists(dir.file("seq/sequence.png")));
    std::istringstream csv(readFile(dir.file("seq/sequence.csv")));
    std::vector<std::string> rows;
    for (std::string l; std::getline(csv, l);) rows.push_back(l);
    ASSERT_EQ(rows.size(), 4u);
    EXPECT_EQ(rows[0].rfind("frame,status,exitCode,result,density.valueDiffers,", 0), 0u) << rows[0];
    EXPECT_EQ(rows[2].rfind("2,done,1,WARNING,1,", 0), 0u) << rows[2];

    // Each frame's folder holds what a single diff of that frame's files writes there: its
    // summary.json byte for byte, diff.vdb of the same size (its header's UUID is random)
    const std::string frameSummary = readFile(dir.file("seq/frames/0002/summary.json"));
    const auto frameVdbSize = fs::file_size(dir.file("seq/frames/0002/diff.vdb"));
    const auto one = runTool("diff '" + dir.file("a.0002.vdb") + "' '" + dir.file("b.0002.vdb") +
                             "' --warn 0.1 --fail 1 -o '" + dir.file("seq/frames/0002") + "' -q");
    EXPECT_EQ(one.exitCode, 1) << one.output;
    EXPECT_EQ(readFile(dir.file("seq/frames/0002/summary.json")), frameSummary);
    EXPECT_EQ(fs::file_size(dir.file("seq/frames/0002/diff.vdb")), frameVdbSize);

    // Farm chunks, then merge: the same sequence summary
    EXPECT_EQ(runTool(diffSeqArgs(dir, "c") + " --frames 1-2 --no-sequence-summary -q").exitCode, 1);
    EXPECT_EQ(runTool(diffSeqArgs(dir, "c") + " --frames 3 --no-sequence-summary -q").exitCode, 2);
    EXPECT_FALSE(fs::exists(dir.file("c/sequence.json")));
    EXPECT_EQ(runTool("merge '" + dir.file("c") + "' -o '" + dir.file("c") + "' -q").exitCode, 2);
    const Json m = readJson(dir.file("c/sequence.json"));
    EXPECT_EQ(m["command"], "diff");
    EXPECT_EQ(m["worstFrame"], 3);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(m["frames"][i]["statistics"], s["frames"][i]["statistics"]) << i;
}

TEST(Sequence, DiffResumesFramesOfTheSameJobOnly)
{
    TempDir dir;
    writeDiffFrames(dir);
    auto r = resumeAfterTwoFrames(diffSeqArgs(dir, "out"), dir.file("out"), "diff.vdb");
    // Another tolerance: every frame runs again
    r = runTool(diffSeqArgs(dir, "out") + " --resume --abs-tol 0.01 --progress lines");
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_EQ(r.output.find("resumed"), std::string::npos) << r.output;
    EXPECT_NE(readFile(dir.file("out/frames/0001/diff.vdb")), "kept");
}

TEST(Sequence, DiffMissingFramesAndTilesAreRefused)
{
    TempDir dir;
    writeDiffFrames(dir);
    fs::remove(dir.file("b.0002.vdb"));
    auto r = runTool(diffSeqArgs(dir, "out"));
    EXPECT_EQ(r.exitCode, 4) << r.output; // an input error naming the frame
    EXPECT_NE(r.output.find("frames 2"), std::string::npos) << r.output;
    r = runTool(diffSeqArgs(dir, "out") + " --missing skip -q");
    EXPECT_EQ(r.exitCode, 2) << r.output;
    EXPECT_EQ(readJson(dir.file("out/sequence.json"))["framesMissing"], Json::array({2}));
    r = runTool("diff '" + dir.file("a.0001.vdb") + "' '" + dir.file("b.0001.vdb") + "' --tile 1/2 -o '" +
                dir.file("t") + "'");
    EXPECT_EQ(r.exitCode, 3) << r.output;
    EXPECT_NE(r.output.find("--tile"), std::string::npos) << r.output;
    r = runTool("diff '" + dir.file("a.0001.vdb") + "' '" + dir.file("b.0001.vdb") + "' --frames 1 -o '" +
                dir.file("t") + "'");
    EXPECT_EQ(r.exitCode, 3) << r.output; // --frames needs a pattern
}
