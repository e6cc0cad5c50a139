/// @file TestTiles.cpp
/// @brief `--tile I/N` and `vdb_compare merge` (issue 33): the merge of the bands of a run is
/// the run one process makes, byte for byte (compare.exr, metrics.vdb but for its header's
/// UUID, summary.json, the previews, report.html), whatever order the folders are given in;
/// missing, repeated, foreign and mismatched tiles are refused naming them.

#include "support/Run.h"
#include "support/TempDir.h"

#include <vdbc/pipeline/TileRun.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace {

namespace fs = std::filesystem;
using vdbc::test::readFile;
using vdbc::test::runTool;
using vdbc::test::TempDir;

// An odd height (37 rows: bands of 12, 12, 13), vector metrics and gates
const std::string kRun = "compare volumes/hipip_ironProt_64x64x64_uint8.nhdr --a regular:step=0.5 "
                         "--b cellface --res 40x37 --view-dir 1,0.6,-0.8 --threshold 0.11,0.5 "
                         "--vector-metrics corr:data --fail 0.02 --warn-metric 'nSamples>3@5%' -q";

/// @a path's bytes but the header's UUID (bytes [21, 57), drawn anew by every write)
std::string withoutUuid(const std::string& path)
{
    std::string s = readFile(path);
    if (s.size() > 57) s.erase(21, 36);
    return s;
}

TEST(Tiles, RowsCoverTheImageOnce)
{
    for (int h : {1, 7, 37, 512}) {
        for (int n = 1; n <= std::min(h, 9); ++n) {
            int next = 0;
            for (int i = 1; i <= n; ++i) {
                const auto [r0, r1] = vdbc::tileRows(i, n, h);
                EXPECT_EQ(r0, next) << h << " " << i << "/" << n;
                EXPECT_GE(r1 - r0, h / n);
                EXPECT_LE(r1 - r0, h / n + 1);
                next = r1;
            }
            EXPECT_EQ(next, h);
        }
    }
}

TEST(Tiles, MergeOfThreeIsOneProcessByteForByte)
{
    TempDir dir;
    const std::string out = dir.file("out");
    // One process into OUT, moved aside: the merge writes OUT too (the files name their folder)
    const auto one = runTool(kRun + " -o '" + out + "'");
    ASSERT_LE(one.exitCode, 2) << one.output;
    fs::rename(out, dir.file("one"));
    for (int i = 1; i <= 3; ++i) {
        const auto r = runTool(kRun + " --tile " + std::to_string(i) + "/3 -o '" + dir.file("t" + std::to_string(i)) + "'");
        ASSERT_EQ(r.exitCode, 0) << r.output; // a tile has no gate result yet
        EXPECT_TRUE(fs::exists(dir.file("t" + std::to_string(i) + "/tile.bin")));
        EXPECT_FALSE(fs::exists(dir.file("t" + std::to_string(i) + "/compare.exr")));
    }
    const auto m = runTool("merge '" + dir.file("t3") + "' '" + dir.file("t1") + "' '" + dir.file("t2") + "' -o '" + out + "'");
    EXPECT_EQ(m.exitCode, one.exitCode) << m.output;
    const std::string a = dir.file("one"), b = out;
    EXPECT_EQ(readFile(b + "/compare.exr"), readFile(a + "/compare.exr"));
    EXPECT_EQ(withoutUuid(b + "/metrics.vdb"), withoutUuid(a + "/metrics.vdb"));
    EXPECT_EQ(readFile(b + "/summary.json"), readFile(a + "/summary.json"));
    EXPECT_EQ(readFile(b + "/run.ini"), readFile(a + "/run.ini"));
    EXPECT_EQ(readFile(b + "/report.html"), readFile(a + "/report.html"));
    for (const auto& e : fs::directory_iterator(a + "/preview")) {
        EXPECT_EQ(readFile(b + "/preview/" + e.path().filename().string()), readFile(e.path().string()))
            << e.path().filename();
    }
}

TEST(Tiles, MergeThreadsChangeNoByteAndOutputParentsAreCreated)
{
    // Tiles and the one process with one thread; the merge with two: the same files (the
    // parallelism of the merge is not a setting of the run). OUT's parents do not exist when
    // the merge starts: it creates them as a run does
    TempDir dir;
    const std::string run = "compare volumes/hipip_ironProt_64x64x64_uint8.nhdr --a regular:step=0.5 "
                            "--b cellface --res 24x21 --threads 1 -q";
    const std::string out = dir.file("new/deeper/out");
    ASSERT_LE(runTool(run + " -o '" + out + "'").exitCode, 2);
    fs::rename(out, dir.file("one"));
    fs::remove_all(dir.file("new"));
    for (int i = 1; i <= 2; ++i) {
        ASSERT_EQ(runTool(run + " --tile " + std::to_string(i) + "/2 -o '" + dir.file("t" + std::to_string(i)) + "'").exitCode, 0);
    }
    const std::string tiles = "merge '" + dir.file("t1") + "' '" + dir.file("t2") + "'";
    const auto m = runTool(tiles + " --threads 2 -o '" + out + "'");
    ASSERT_LE(m.exitCode, 2) << m.output;
    for (const char* f : {"compare.exr", "summary.json", "run.ini", "report.html", "preview/A.png", "preview/diff.luminance.png"}) {
        EXPECT_EQ(readFile(out + "/" + f), readFile(dir.file("one") + "/" + f)) << f;
    }
    const auto bad = runTool(tiles + " --threads -1 -o '" + dir.file("bad") + "'");
    EXPECT_EQ(bad.exitCode, 3) << bad.output;
    EXPECT_NE(bad.output.find("merge --threads -1: must be 0 (all) or positive"), std::string::npos) << bad.output;
}

TEST(Tiles, MergeRefusesMissingRepeatedAndForeignTiles)
{
    TempDir dir;
    for (const char* t : {"1/3", "2/3", "3/3"}) {
        ASSERT_EQ(runTool(kRun + " --tile " + t + " -o '" + dir.file(std::string("t") + t[0]) + "'").exitCode, 0);
    }
    ASSERT_EQ(runTool(kRun + " --tile 1/2 -o '" + dir.file("half") + "'").exitCode, 0);
    ASSERT_EQ(runTool(kRun + " --stop-opacity 0.95 --tile 3/3 -o '" + dir.file("other") + "'").exitCode, 0);
    const auto merge = [&](const std::string& dirs) { return runTool("merge " + dirs + " -o '" + dir.file("m") + "'"); };
    const std::string t1 = "'" + dir.file("t1") + "' ", t2 = "'" + dir.file("t2") + "' ", t3 = "'" + dir.file("t3") + "' ";
    auto r = merge(t1 + t2);
    EXPECT_EQ(r.exitCode, 4);
    EXPECT_NE(r.output.find("1 of 3 tiles missing: 3"), std::string::npos) << r.output;
    r = merge(t1 + t2 + t3 + t2);
    EXPECT_EQ(r.exitCode, 4);
    EXPECT_NE(r.output.find("tile 2/3 given twice"), std::string::npos) << r.output;
    r = merge(t1 + t2 + "'" + dir.file("half") + "'");
    EXPECT_EQ(r.exitCode, 4);
    EXPECT_NE(r.output.find("tiles of different splits"), std::string::npos) << r.output;
    r = merge(t1 + t2 + "'" + dir.file("other") + "'");
    EXPECT_EQ(r.exitCode, 4);
    EXPECT_NE(r.output.find("other settings"), std::string::npos) << r.output;
    r = merge(t1 + "'" + dir.path() + "'");
    EXPECT_EQ(r.exitCode, 4);
    EXPECT_NE(r.output.find("holds no tile.json"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir.file("m/compare.exr")));
    for (const char* bad : {"0/3", "4/3", "3", "a/b", "1/0", "/3"}) {
        r = runTool(kRun + " --tile " + bad + " -o '" + dir.file("x") + "'");
        EXPECT_EQ(r.exitCode, 3) << bad << r.output;
    }
    r = runTool(kRun + " --tile 38/38 -o '" + dir.file("x") + "'"); // 37 rows
    EXPECT_EQ(r.exitCode, 3) << r.output;
}

} // namespace
