/// @file TestTiles.cpp
/// @brief `--tile I/N` and `vdb_compare merge` (issue 33): the merge of the bands of a run is
/// the run one process makes, byte for byte (compare.exr, metrics.vdb but for its header's
/// UUID, summary.json, the previews, report.html), whatever order the folders are given in;
/// missing, repeated, foreign and mismatched tiles are refused naming them.

#include "support/Run.h"
#include "support/TempDir.h"

#include <vdbc/pipeline/TileRun.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/stat.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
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

void writeFile(const std::string& path, const std::string& bytes)
{
    std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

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

TEST(Tiles, MergeTimingsSplitTheMergeIntoReadingStatisticsAndWriting)
{
    // --timings adds the merge's stages to summary.json (the files stay the tiles' run's:
    // run.ini and the EXR are unchanged); the stages are consecutive parts of the total
    TempDir dir;
    const std::string run = "compare volumes/hipip_ironProt_64x64x64_uint8.nhdr --a regular:step=0.5 "
                            "--b cellface --res 24x21 -q";
    for (int i = 1; i <= 2; ++i) {
        ASSERT_EQ(runTool(run + " --tile " + std::to_string(i) + "/2 -o '" + dir.file("t" + std::to_string(i)) + "'").exitCode, 0);
    }
    const std::string tiles = "merge '" + dir.file("t1") + "' '" + dir.file("t2") + "'";
    // Both into OUT (the files name their folder), the first moved aside
    ASSERT_LE(runTool(tiles + " -o '" + dir.file("out") + "'").exitCode, 2);
    fs::rename(dir.file("out"), dir.file("plain"));
    const auto m = runTool(tiles + " --timings -o '" + dir.file("out") + "'");
    ASSERT_LE(m.exitCode, 2) << m.output;
    const auto j = nlohmann::json::parse(readFile(dir.file("out/summary.json")));
    ASSERT_TRUE(j.contains("timings")) << j.dump();
    const auto& t = j["timings"];
    double parts = 0;
    for (const char* k : {"read", "metrics", "write"}) {
        ASSERT_TRUE(t.contains(k)) << t.dump();
        EXPECT_GE(t[k].get<double>(), 0.0) << k;
        parts += t[k].get<double>();
    }
    EXPECT_LE(parts, t.at("total").get<double>());
    EXPECT_FALSE(nlohmann::json::parse(readFile(dir.file("plain/summary.json"))).contains("timings"));
    for (const char* f : {"compare.exr", "run.ini"}) {
        EXPECT_EQ(readFile(dir.file("out/") + f), readFile(dir.file("plain/") + f)) << f;
    }
    // A merge of sequence folders writes no run: --timings is refused there
    fs::create_directories(dir.file("seq/frames"));
    const auto bad = runTool("merge '" + dir.file("seq") + "' --timings -o '" + dir.file("seqout") + "'");
    EXPECT_EQ(bad.exitCode, 3) << bad.output;
    EXPECT_NE(bad.output.find("merge --timings applies to tiles"), std::string::npos) << bad.output;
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

// A damaged or edited tile (tile.json, tile.bin) is an input error naming the file, never an
// internal error, a hang or a tree grown without bound. tile.bin's layout (TileRun.cpp): every
// channel's rows as float32 (A's, B's, the vectors'), then per side its hit mask, the number of
// hit lists, each list's count and int32 ijk triples, and the hit transform's bytes
TEST(Tiles, MergeRefusesDamagedTileFiles)
{
    TempDir dir;
    const std::string run = "compare volumes/hipip_ironProt_64x64x64_uint8.nhdr --a regular:step=0.5 "
                            "--b cellface --res 24x20 --threshold 0.11 -q";
    ASSERT_EQ(runTool(run + " --tile 1/2 -o '" + dir.file("t1") + "'").exitCode, 0);
    ASSERT_EQ(runTool(run + " --tile 2/2 -o '" + dir.file("t2") + "'").exitCode, 0);
    const std::string json = readFile(dir.file("t1/tile.json")), bin = readFile(dir.file("t1/tile.bin"));
    const auto merge = [&] {
        fs::remove_all(dir.file("m"));
        // (timeout: a merge that blocks on a FIFO fails instead of hanging the suite)
        return runTool("merge '" + dir.file("t1") + "' '" + dir.file("t2") + "' -o '" + dir.file("m") + "'",
                       "VDBC_TEST=1 timeout 60");
    };
    ASSERT_EQ(merge().exitCode, 0);
    const auto refused = [&](const std::string& what, const std::string& message) {
        const auto r = merge();
        EXPECT_EQ(r.exitCode, 4) << what << ": " << r.output;
        EXPECT_NE(r.output.find(message), std::string::npos) << what << ": " << r.output;
        EXPECT_EQ(r.output.find("internal error"), std::string::npos) << what;
        EXPECT_FALSE(fs::exists(dir.file("m/compare.exr"))) << what;
    };

    // tile.json: a field of the wrong type, a missing field, a split of 10^9 tiles, a channel
    // list too large to allocate
    nlohmann::json j = nlohmann::json::parse(json);
    const auto edited = [&](const std::function<void(nlohmann::json&)>& edit) {
        nlohmann::json e = j;
        edit(e);
        writeFile(dir.file("t1/tile.json"), e.dump(2));
    };
    edited([](nlohmann::json& e) { e["index"] = "one"; });
    refused("index of the wrong type", "t1/tile.json' is malformed");
    edited([](nlohmann::json& e) { e.erase("bounds"); });
    refused("no bounds", "t1/tile.json' is malformed");
    edited([](nlohmann::json& e) { e["bounds"]["wsHi"][0] = -1e300; });
    refused("bounds out of order", "are not finite and ordered");
    edited([](nlohmann::json& e) { e["count"] = 1000000000; });
    refused("a split of 10^9 tiles", "needs 1 <= I <= N <= 65536");
    edited([](nlohmann::json& e) {
        for (int k = 0; k < 5000; ++k) e["channels"]["A"].push_back("c" + std::to_string(k));
    });
    refused("5000 more channels", "channels of A");
    writeFile(dir.file("t1/tile.json"), json);
    ASSERT_EQ(merge().exitCode, 0);

    // tile.bin: the transform's map name damaged (OpenVDB knows no such map), a name length
    // beyond the file, a hit voxel moved far outside the volume
    const size_t name = bin.rfind("UniformScaleMap");
    ASSERT_NE(name, std::string::npos);
    std::string b = bin;
    b[name + 3] = '#';
    writeFile(dir.file("t1/tile.bin"), b);
    refused("unknown map", "tile.bin' is malformed (its transform");
    b = bin;
    const uint32_t huge = 0xfffffff0u;
    std::memcpy(&b[name - 4], &huge, sizeof huge);
    writeFile(dir.file("t1/tile.bin"), b);
    refused("a map name of 4 GB", "a transform's name of 4294967280 bytes");
    // Side B's last hit voxel: the 12 bytes before its transform's size (its one list is not
    // empty: the run reaches tau = 0.11 on most rays)
    b = bin;
    const size_t lastIjk = name - 4 - 8 - 12;
    int32_t far[3] = {1 << 28, -(1 << 28), 1 << 28};
    std::memcpy(&b[lastIjk], far, sizeof far);
    writeFile(dir.file("t1/tile.bin"), b);
    refused("a hit voxel at 2^28", "outside the volumes");
    fs::remove(dir.file("t1/tile.bin"));
    ASSERT_EQ(::mkfifo(dir.file("t1/tile.bin").c_str(), 0600), 0);
    refused("tile.bin a FIFO", "FIFO");
    fs::remove(dir.file("t1/tile.bin"));
    writeFile(dir.file("t1/tile.bin"), bin);
    EXPECT_EQ(merge().exitCode, 0);
}

} // namespace
