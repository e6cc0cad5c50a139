// The outputs' contents read back (compare.exr, metrics.vdb, summary.json, the stdout table,
// the previews, bench.csv) against the EXR's pixels and against each other, and their
// independence of the thread count (more threads than cores).
//
// Written against the layout documented today (README, "Output"); issue 32 changes the EXR
// layout and metrics.vdb's contents. Every fact about the layout that these tests rely on is in
// namespace layout below, so that a change of layout is a change there.
#include "support/Files.h"
#include "support/Run.h"
#include "support/TempDir.h"

#include <vdbc/io/ExrIO.h>
#include <vdbc/io/Preview.h>
#include <vdbc/io/VolumeLoader.h>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <sstream>

using vdbc::test::readFile;
using vdbc::test::runTool;
using vdbc::test::TempDir;
using Json = nlohmann::json;
namespace fs = std::filesystem;

namespace {

// ------------------------------------------------------------------------------------------
// The documented layout (README "Output", lib/vdbc/io/GridIO.h)

// DISABLED: these read-back checks were written against the layout before issue 32's outputs
// (no top-level RGBA, string attributes, 2D grids in metrics.vdb by default, bare previews);
// they need porting to the new layout (docs/OUTPUTS.md: TestOutputs.cpp and TestOutputsCli.cpp
// check it) before they run again. OutputsReadBackBench runs.
namespace layout {

const char* kCompareExr = "compare.exr";
const char* kMetricsVdb = "metrics.vdb";
const char* kSummary = "summary.json";

/// The sides' channel prefixes and the difference's ("diff." = B - A).
const std::vector<std::string> kSides = {"A", "B"};

/// The EXR's attributes are "vdbc.*" strings; metrics.vdb holds the same as file metadata.
const std::string kAttributePrefix = "vdbc.";

/// A channel "A.tau0.volDist" is the grid "A_tau0_volDist" of metrics.vdb, with string
/// metadata "vdbc_channel" holding the channel's name.
std::string gridName(std::string channel)
{
    std::replace(channel.begin(), channel.end(), '.', '_');
    return channel;
}
const char* kChannelMeta = "vdbc_channel";

/// Pixel (x, y) (rows from the top) is voxel (x, height - 1 - y, 0) of a 2D grid, whose
/// transform is the identity with unit voxels.
openvdb::Coord voxelOf(int x, int y, int height) { return openvdb::Coord(x, height - 1 - y, 0); }

/// The hit grid of side S and threshold i: "S_tau<i>_hits", in the volume's index space.
std::string hitGridName(const std::string& side, int i) { return side + "_tau" + std::to_string(i) + "_hits"; }

/// A side's 2D grids are active where its ray met the volume (its entryDist is finite),
/// diff.* where either side's did, vec.* where the metric's mask channel is set (the mask
/// channels themselves where either ray met the volume).
bool activeFor(const std::string& channel, const vdbc::Image& exr, size_t p)
{
    auto hit = [&](const std::string& side) { return std::isfinite(exr.find(side + ".entryDist")->data[p]); };
    if (channel.rfind("vec.", 0) == 0 && channel.rfind("vec.mask.", 0) != 0) {
        return exr.find("vec.mask." + channel.substr(4))->data[p] > 0.5f;
    }
    if (channel.rfind("A.", 0) == 0) return hit("A");
    if (channel.rfind("B.", 0) == 0) return hit("B");
    return hit("A") || hit("B");
}

/// summary.json: per side sides.<S>.metrics.<name>, the difference difference.metrics.<name>,
/// each {min, max, mean, count} over the finite values; the vector metrics
/// vectorMetrics.metrics.<channel>. null stands for NaN (no finite value).
const Json& statsOf(const Json& summary, const std::string& channel)
{
    if (channel.rfind("diff.", 0) == 0) return summary["difference"]["metrics"][channel.substr(5)];
    if (channel.rfind("vec.", 0) == 0) return summary["vectorMetrics"]["metrics"][channel];
    return summary["sides"][channel.substr(0, 1)]["metrics"][channel.substr(2)];
}

/// Previews: preview/<S>.png is the premultiplied colour (round(255 v), clamped); a side's
/// metric preview/<S>.<name>.png is viridis over the range the two sides share (the colour
/// channel A over 0..1); preview/diff.<name>.png cool-warm over -m..m, m = max |B - A|; NaN
/// is black. The metrics' previews are written for these channels:
const std::vector<std::string> kPreviewMetrics = {"A", "nSamples", "tau0.volDist", "tau1.eyeDist", "maxValue"};

} // namespace layout

// ------------------------------------------------------------------------------------------

const std::string kHipip = "volumes/hipip_ironProt_64x64x64_uint8.nhdr";

/// One compare run whose files every test below reads (run once for the suite).
class OutputsReadBack : public ::testing::Test
{
protected:
    static void SetUpTestSuite()
    {
        sDir = new TempDir;
        sArgs = "compare " + kHipip + " --b cellface --res 40x32 --view-dir 1,0.6,-0.8 --threshold 0.1,0.5 "
                "--fail-above 0.05 --stop-opacity 0.97 --vector-metrics dot:opacity,corr:data --vdb-images --exr-float";
        sRun = new vdbc::test::RunResult(runTool(sArgs + " -o " + sDir->path()));
    }
    static void TearDownTestSuite()
    {
        delete sRun;
        delete sDir;
    }
    void SetUp() override { ASSERT_EQ(sRun->exitCode, 2) << sRun->output; } // some pixel over 0.05: a failure

    static std::string file(const std::string& name) { return sDir->file(name); }
    static Json summary() { return Json::parse(readFile(file(layout::kSummary))); }

    static TempDir* sDir;
    static std::string sArgs;
    static vdbc::test::RunResult* sRun;
};
TempDir* OutputsReadBack::sDir = nullptr;
std::string OutputsReadBack::sArgs;
vdbc::test::RunResult* OutputsReadBack::sRun = nullptr;

/// min, max, mean and count of the finite values of @a v (the documented statistics).
struct Stats
{
    double min = std::numeric_limits<double>::infinity(), max = -std::numeric_limits<double>::infinity();
    double sum = 0.0;
    uint64_t count = 0;
};
Stats statsOf(const std::vector<float>& v)
{
    Stats s;
    for (float x : v) {
        if (!std::isfinite(x)) continue;
        s.min = std::min(s.min, double(x));
        s.max = std::max(s.max, double(x));
        s.sum += x;
        ++s.count;
    }
    return s;
}

double jsonNumber(const Json& j) { return j.is_null() ? std::numeric_limits<double>::quiet_NaN() : j.get<double>(); }

} // namespace

TEST_F(OutputsReadBack, DISABLED_ExrAttributesHoldTheSettings)
{
    vdbc::StringAttributes attrs;
    const vdbc::Image exr = vdbc::readExr(file(layout::kCompareExr), &attrs);
    std::map<std::string, std::string> a(attrs.begin(), attrs.end());
    EXPECT_EQ(a["vdbc.command"], "compare");
    EXPECT_EQ(a["vdbc.A.volume"], kHipip);
    EXPECT_EQ(a["vdbc.B.volume"], kHipip);
    EXPECT_EQ(a["vdbc.A.spec"], "regular:recon=trilinear,value=data,step=0.5");
    EXPECT_EQ(a["vdbc.B.spec"], "cellface:recon=trilinear,value=data");
    EXPECT_EQ(std::stod(a["vdbc.tau0"]), 0.1);
    EXPECT_EQ(std::stod(a["vdbc.tau1"]), 0.5);
    EXPECT_EQ(a.count("vdbc.tau2"), 0u);
    EXPECT_EQ(std::stod(a["vdbc.stopOpacity"]), 0.97);
    EXPECT_EQ(std::stod(a["vdbc.opacityUnit"]), 1.0); // one voxel of hipip (spacing 1)
    EXPECT_EQ(a["vdbc.direction"], "front-to-back");
    EXPECT_EQ(a["vdbc.range"], "0,255"); // hipip's values span 0..255
    EXPECT_EQ(a["vdbc.vectorMetrics"], "dot:opacity:index,corr:data:index");
    EXPECT_EQ(std::stod(a["vdbc.vectorStop"]), 0.97); // defaults to the stop opacity
    EXPECT_NE(a["vdbc.camera"].find("orthographic 40x32"), std::string::npos) << a["vdbc.camera"];
    EXPECT_EQ(a.count("vdbc.metrics"), 0u); // written only for a subset of the metrics
    // The pixels: 40 x 32, every channel FLOAT
    EXPECT_EQ(exr.width, 40);
    EXPECT_EQ(exr.height, 32);
    Imf::InputFile in(file(layout::kCompareExr).c_str());
    const Imath::Box2i dw = in.header().dataWindow();
    EXPECT_EQ(dw.max.x - dw.min.x + 1, 40);
    EXPECT_EQ(dw.max.y - dw.min.y + 1, 32);
    int channels = 0;
    for (auto it = in.header().channels().begin(); it != in.header().channels().end(); ++it, ++channels) {
        EXPECT_EQ(it.channel().type, Imf::FLOAT) << it.name();
    }
    EXPECT_EQ(channels, 3 * 17 + 4); // A, B, diff x 17 channels (two thresholds), 2 metrics + masks
}

TEST_F(OutputsReadBack, DISABLED_MetricsVdbGridsAreTheExrChannelsWithMetadataAndTransforms)
{
    vdbc::StringAttributes attrs;
    const vdbc::Image exr = vdbc::readExr(file(layout::kCompareExr), &attrs);
    openvdb::initialize();
    openvdb::io::File vdb(file(layout::kMetricsVdb));
    vdb.open(false);
    // File metadata: the EXR's settings
    const openvdb::MetaMap::Ptr meta = vdb.getMetadata();
    for (const auto& [key, value] : attrs) {
        if (key.rfind(layout::kAttributePrefix, 0) != 0) continue;
        EXPECT_EQ(meta->metaValue<std::string>(key), value) << key;
    }
    size_t grids2d = 0;
    for (const vdbc::Channel& c : exr.channels) {
        SCOPED_TRACE(c.name);
        const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(vdb.readGrid(layout::gridName(c.name)));
        ASSERT_TRUE(grid);
        ++grids2d;
        EXPECT_EQ(grid->metaValue<std::string>(layout::kChannelMeta), c.name);
        EXPECT_EQ(grid->transform(), openvdb::math::Transform()) << grid->transform();
        EXPECT_EQ(grid->background(), 0.0f);
        // Every pixel: active exactly where the layout says, with the channel's value, bit for bit
        auto acc = grid->getConstAccessor();
        uint64_t active = 0;
        for (int y = 0; y < exr.height; ++y) {
            for (int x = 0; x < exr.width; ++x) {
                const size_t p = size_t(y) * size_t(exr.width) + size_t(x);
                const openvdb::Coord v = layout::voxelOf(x, y, exr.height);
                const bool on = layout::activeFor(c.name, exr, p);
                ASSERT_EQ(acc.isValueOn(v), on) << "pixel " << x << "," << y;
                if (!on) continue;
                ++active;
                const float g = acc.getValue(v);
                ASSERT_EQ(std::memcmp(&g, &c.data[p], sizeof(float)), 0)
                    << "pixel " << x << "," << y << ": grid " << g << " exr " << c.data[p];
            }
        }
        EXPECT_EQ(grid->activeVoxelCount(), active);
    }
    // The hit grids: in hipip's index space (its transform), one count per ray that reached the
    // threshold, at the voxel of its eye distance (checked per voxel in TestRayIntegrator.cpp)
    const vdbc::Volume vol = vdbc::loadVolume(std::string(VDBC_SOURCE_DIR) + "/" + kHipip, {});
    size_t grids3d = 0;
    for (const std::string& side : layout::kSides) {
        for (int i = 0; i < 2; ++i) {
            SCOPED_TRACE(layout::hitGridName(side, i));
            const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(vdb.readGrid(layout::hitGridName(side, i)));
            ASSERT_TRUE(grid);
            ++grids3d;
            EXPECT_EQ(grid->transform(), vol.grid->transform());
            double total = 0.0;
            for (auto it = grid->cbeginValueOn(); it; ++it) {
                total += *it;
                EXPECT_TRUE(vol.isBBox.isInside(it.getCoord())) << it.getCoord();
            }
            double reached = 0.0;
            for (float r : exr.find(side + ".tau" + std::to_string(i) + ".reached")->data) reached += r;
            EXPECT_EQ(total, reached);
            EXPECT_GT(total, 50.0);
        }
    }
    EXPECT_EQ(vdbc::test::gridNames(file(layout::kMetricsVdb)).size(), grids2d + grids3d);
    vdb.close();
}

TEST_F(OutputsReadBack, DISABLED_SummaryJsonStatisticsAreTheExrsChannels)
{
    const vdbc::Image exr = vdbc::readExr(file(layout::kCompareExr));
    const Json s = summary();
    int checked = 0;
    for (const vdbc::Channel& c : exr.channels) {
        if (c.name.rfind("vec.mask.", 0) == 0) continue; // the masks have no statistics
        SCOPED_TRACE(c.name);
        const Json& j = layout::statsOf(s, c.name);
        ASSERT_FALSE(j.is_null());
        const Stats e = statsOf(c.data);
        EXPECT_EQ(j["count"].get<uint64_t>(), e.count);
        if (e.count == 0) {
            EXPECT_TRUE(j["min"].is_null() && j["max"].is_null() && j["mean"].is_null());
            continue;
        }
        EXPECT_EQ(jsonNumber(j["min"]), e.min);
        EXPECT_EQ(jsonNumber(j["max"]), e.max);
        EXPECT_NEAR(jsonNumber(j["mean"]), e.sum / double(e.count), 1e-12 * std::max(1.0, std::abs(e.max)));
        ++checked;
    }
    EXPECT_GE(checked, 3 * 17 - 3); // all but channels without a finite value
    // The image difference over R, G, B, A: sums of |d| and d^2 over 4 n values, the first
    // largest |d| in pixel order (R, G, B, A within a pixel), the pixels whose largest |d|
    // exceeds --fail-above 0.05, PSNR 10 log10(1 / MSE)
    const char* rgba[] = {"R", "G", "B", "A"};
    double sumSq = 0.0, sumAbs = 0.0, maxAbs = 0.0;
    int maxX = -1, maxY = -1, over = 0;
    std::string maxChannel;
    for (size_t p = 0; p < exr.pixelCount(); ++p) {
        double pixelMax = 0.0;
        for (const char* ch : rgba) {
            const double d = std::abs(double(exr.find(std::string("diff.") + ch)->data[p]));
            EXPECT_EQ(float(d), std::abs(exr.find(std::string("B.") + ch)->data[p] - exr.find(std::string("A.") + ch)->data[p]));
            sumSq += d * d;
            sumAbs += d;
            pixelMax = std::max(pixelMax, d);
            if (d > maxAbs) {
                maxAbs = d;
                maxX = int(p % size_t(exr.width));
                maxY = int(p / size_t(exr.width));
                maxChannel = ch;
            }
        }
        over += pixelMax > 0.05;
    }
    const double n = 4.0 * double(exr.pixelCount());
    const Json& im = s["difference"]["image"];
    EXPECT_NEAR(im["rms"].get<double>(), std::sqrt(sumSq / n), 1e-15);
    EXPECT_NEAR(im["meanAbs"].get<double>(), sumAbs / n, 1e-15);
    EXPECT_EQ(im["maxAbs"].get<double>(), maxAbs);
    EXPECT_EQ(im["maxPixel"], Json({maxX, maxY}));
    EXPECT_EQ(im["maxChannel"], maxChannel);
    EXPECT_NEAR(im["psnr"].get<double>(), 10.0 * std::log10(n / sumSq), 1e-9);
    EXPECT_EQ(im["pixelsOverFail"].get<int>(), over);
    EXPECT_GT(over, 0);
    EXPECT_EQ(im["failAbove"].get<double>(), 0.05);
    EXPECT_EQ(s["exitCode"].get<int>(), 1);
    // The settings as resolved
    EXPECT_EQ(s["effective"]["resolution"], Json({40, 32}));
    EXPECT_EQ(s["effective"]["thresholds"], Json({0.1, 0.5}));
    EXPECT_EQ(s["effective"]["range"], Json({0.0, 255.0}));
    EXPECT_EQ(s["effective"]["stopOpacity"].get<double>(), 0.97);
    EXPECT_EQ(s["sides"]["B"]["spec"], "cellface:recon=trilinear,value=data");
    // The files written, each of which exists
    int files = 0;
    for (const Json& f : s["files"]) {
        EXPECT_TRUE(fs::exists(file(f.get<std::string>()))) << f;
        ++files;
    }
    EXPECT_GT(files, 10);
}

TEST_F(OutputsReadBack, DISABLED_StdoutTableIsTheSummarysStatistics)
{
    // "metric A min A max A mean B min ... B-A mean" rows: each of the 9 numbers is the
    // summary's, to the table's 5 significant digits; then the image line
    const Json s = summary();
    std::istringstream out(sRun->output);
    int rows = 0;
    bool header = false;
    for (std::string line; std::getline(out, line);) {
        std::istringstream words(line);
        std::string name;
        words >> name;
        if (name == "metric") {
            header = true;
            continue;
        }
        if (!header || name.empty() || !s["sides"]["A"]["metrics"].contains(name)) continue;
        SCOPED_TRACE(line);
        std::vector<double> cells;
        for (std::string w; words >> w;) cells.push_back(w == "nan" ? std::numeric_limits<double>::quiet_NaN() : std::stod(w));
        ASSERT_EQ(cells.size(), 9u);
        const Json* parts[3] = {&s["sides"]["A"]["metrics"][name], &s["sides"]["B"]["metrics"][name],
                                &s["difference"]["metrics"][name]};
        for (int k = 0; k < 3; ++k) {
            const char* keys[3] = {"min", "max", "mean"};
            for (int m = 0; m < 3; ++m) {
                const double expected = jsonNumber((*parts[k])[keys[m]]);
                const double got = cells[size_t(3 * k + m)];
                if (std::isnan(expected)) {
                    EXPECT_TRUE(std::isnan(got)) << keys[m];
                } else {
                    EXPECT_NEAR(got, expected, 6e-5 * std::abs(expected) + 1e-300) << k << " " << keys[m];
                }
            }
        }
        ++rows;
    }
    EXPECT_EQ(rows, 17);
    const Json& im = s["difference"]["image"];
    const size_t at = sRun->output.find("image B-A over RGBA: RMS ");
    ASSERT_NE(at, std::string::npos) << sRun->output;
    EXPECT_NEAR(std::stod(sRun->output.substr(at + 25)), im["rms"].get<double>(), 1e-5 * im["rms"].get<double>());
    std::ostringstream maxAt;
    maxAt << "at (" << im["maxPixel"][0].get<int>() << "," << im["maxPixel"][1].get<int>() << ") "
          << im["maxChannel"].get<std::string>();
    EXPECT_NE(sRun->output.find(maxAt.str()), std::string::npos) << maxAt.str() << "\n" << sRun->output;
    EXPECT_NE(sRun->output.find("pixels over --fail-above 0.05: " + std::to_string(im["pixelsOverFail"].get<int>())),
              std::string::npos);
}

TEST_F(OutputsReadBack, DISABLED_PreviewPixelsAreTheirChannelThroughTheColourMap)
{
    const vdbc::Image exr = vdbc::readExr(file(layout::kCompareExr));
    const Json s = summary();
    const size_t n = exr.pixelCount();
    auto expectPng = [&](const std::string& name, const std::function<void(size_t, uint8_t[3])>& colour) {
        SCOPED_TRACE(name);
        const vdbc::Rgb8Image png = vdbc::readPng(file("preview/" + name + ".png"));
        ASSERT_EQ(png.width, exr.width);
        ASSERT_EQ(png.height, exr.height);
        int differ = 0, nonBlack = 0;
        for (size_t p = 0; p < n; ++p) {
            uint8_t e[3];
            colour(p, e);
            for (int k = 0; k < 3; ++k) differ += png.rgb[3 * p + size_t(k)] != e[k];
            nonBlack += e[0] || e[1] || e[2];
        }
        EXPECT_EQ(differ, 0);
        EXPECT_GT(nonBlack, 0);
    };
    // Colour previews: premultiplied R, G, B rounded to 8 bits
    for (const std::string& side : layout::kSides) {
        const float *r = exr.find(side + ".R")->data.data(), *g = exr.find(side + ".G")->data.data(),
                    *b = exr.find(side + ".B")->data.data();
        expectPng(side, [&](size_t p, uint8_t e[3]) {
            const float c[3] = {r[p], g[p], b[p]};
            for (int k = 0; k < 3; ++k) e[k] = uint8_t(std::lround(std::min(std::max(double(c[k]), 0.0), 1.0) * 255.0));
        });
    }
    for (const std::string& metric : layout::kPreviewMetrics) {
        // Each side through viridis over the range of both (0..1 for the opacity)
        const Json& a = s["sides"]["A"]["metrics"][metric];
        const Json& b = s["sides"]["B"]["metrics"][metric];
        double lo = std::min(jsonNumber(a["min"]), jsonNumber(b["min"]));
        double hi = std::max(jsonNumber(a["max"]), jsonNumber(b["max"]));
        if (metric == "A") lo = 0.0, hi = 1.0;
        for (const std::string& side : layout::kSides) {
            const std::vector<float>& v = exr.find(side + "." + metric)->data;
            expectPng(side + "." + metric, [&](size_t p, uint8_t e[3]) {
                const float flo = float(lo), fhi = float(hi);
                vdbc::colorMapLookup(vdbc::ColorMap::Sequential,
                                     float((double(v[p]) - double(flo)) / (double(fhi) - double(flo))), e);
            });
        }
        // The difference through cool-warm, symmetric about 0
        const Json& d = s["difference"]["metrics"][metric];
        const double m = std::max(std::abs(jsonNumber(d["min"])), std::abs(jsonNumber(d["max"])));
        const std::vector<float>& v = exr.find("diff." + metric)->data;
        expectPng("diff." + metric, [&](size_t p, uint8_t e[3]) {
            const float fm = float(m);
            vdbc::colorMapLookup(vdbc::ColorMap::Diverging,
                                 float((double(v[p]) + double(fm)) / (2.0 * double(fm))), e);
        });
    }
}

namespace {

/// summary.json without what records the run rather than its result: the options as given
/// (--threads) and the timings.
Json resultOf(Json s)
{
    s.erase("options");
    s.erase("timings");
    return s;
}

} // namespace

TEST(OutputsReadBackThreads, DISABLED_MoreThreadsThanCoresGiveTheSameFiles)
{
    // --threads 1 against --threads 7 (this machine and CI have 2 cores): every file the same,
    // metrics.vdb grid by grid (its header has a random UUID), the vector metrics included
    TempDir one, many;
    const std::string args = "compare " + kHipip + " --b splat --res 36x30 --view-dir 0.2,1,-0.4 "
                             "--threshold 0.1,0.5 --vector-metrics dot:opacity,corr:data:resample-short -q";
    ASSERT_EQ(runTool(args + " --threads 1 -o " + one.path()).exitCode, 0);
    ASSERT_EQ(runTool(args + " --threads 7 -o " + many.path()).exitCode, 0);
    const Json s1 = Json::parse(readFile(one.file(layout::kSummary)));
    const Json s7 = Json::parse(readFile(many.file(layout::kSummary)));
    EXPECT_EQ(resultOf(s1), resultOf(s7));
    EXPECT_EQ(s1["files"], s7["files"]);
    EXPECT_GT(s1["vectorMetrics"]["metrics"]["vec.dot.opacity.index"]["count"].get<int>(), 100);
    for (const Json& f : s1["files"]) {
        const std::string name = f.get<std::string>();
        if (name == layout::kMetricsVdb || name == layout::kSummary) continue;
        if (name == "run.ini") {
            // The options as given: only the thread count and the output folder differ
            auto settings = [](const std::string& text) {
                std::string kept;
                std::istringstream in(text);
                for (std::string line; std::getline(in, line);) {
                    if (line.rfind("threads = ", 0) != 0 && line.rfind("output = ", 0) != 0) kept += line + "\n";
                }
                return kept;
            };
            EXPECT_EQ(settings(readFile(one.file(name))), settings(readFile(many.file(name))));
            EXPECT_NE(readFile(one.file(name)).find("threads = 1\n"), std::string::npos);
            continue;
        }
        EXPECT_TRUE(readFile(one.file(name)) == readFile(many.file(name))) << name;
    }
    const auto grids = vdbc::test::gridNames(one.file(layout::kMetricsVdb));
    EXPECT_EQ(vdbc::test::gridNames(many.file(layout::kMetricsVdb)), grids);
    for (const std::string& g : grids) {
        EXPECT_EQ(vdbc::test::sameGrid(one.file(layout::kMetricsVdb), many.file(layout::kMetricsVdb), g), "");
    }
    EXPECT_NE(std::find(grids.begin(), grids.end(), "vec_corr_data_resample-short"), grids.end());
}

namespace {

/// The rows of a CSV file as columns (RFC 4180: a field in double quotes may hold commas,
/// and "" stands for one quote).
std::vector<std::vector<std::string>> csvRows(const std::string& text)
{
    std::vector<std::vector<std::string>> rows;
    std::vector<std::string> row;
    std::string field;
    bool quoted = false;
    for (size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (quoted) {
            if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') field += '"', ++i;
            else if (c == '"') quoted = false;
            else field += c;
        } else if (c == '"') {
            quoted = true;
        } else if (c == ',') {
            row.push_back(field), field.clear();
        } else if (c == '\n') {
            row.push_back(field), field.clear();
            rows.push_back(row), row.clear();
        } else {
            field += c;
        }
    }
    return rows;
}

/// bench.csv's documented columns.
const std::vector<std::string> kBenchColumns = {
    "source", "algorithm", "spec", "step", "resolution", "voxel_size", "repeats", "median_s", "min_s", "max_s",
    "mean_samples", "rms", "mean_abs", "max_abs", "voldist_rms", "voldist_mean_abs", "voldist_max_abs",
    "voldist_count", "voldist_mismatch", "reference"};

/// The columns of bench.csv that are timings (the rest must not depend on the threads).
bool isTiming(const std::string& column) { return column == "median_s" || column == "min_s" || column == "max_s"; }

} // namespace

TEST(OutputsReadBackBench, CsvColumnsAndValuesAreTheRunsAndDoNotDependOnTheThreads)
{
    TempDir one, many;
    const std::string args = "bench --scene box --algos 'regular;cellface' --steps 1,0.5 --repeats 2 --res 16x16 -q";
    ASSERT_EQ(runTool(args + " --threads 1 -o " + one.path()).exitCode, 0);
    ASSERT_EQ(runTool(args + " --threads 7 -o " + many.path()).exitCode, 0);
    const auto rows = csvRows(readFile(one.file("bench.csv")));
    ASSERT_EQ(rows.size(), 4u); // the header, regular at steps 1 and 0.5, cellface (no step)
    EXPECT_EQ(rows[0], kBenchColumns);
    const Json j = Json::parse(readFile(one.file("bench.json")));
    ASSERT_EQ(j["runs"].size(), 3u);
    auto col = [&](const std::vector<std::string>& row, const std::string& name) {
        return row.at(size_t(std::find(kBenchColumns.begin(), kBenchColumns.end(), name) - kBenchColumns.begin()));
    };
    const char* algorithms[] = {"regular", "regular", "cellface"};
    const char* steps[] = {"1", "0.5", ""};
    for (size_t r = 1; r < rows.size(); ++r) {
        SCOPED_TRACE("row " + std::to_string(r));
        const auto& row = rows[r];
        const Json& run = j["runs"][r - 1];
        ASSERT_EQ(row.size(), kBenchColumns.size());
        EXPECT_EQ(col(row, "source"), "scene:box");
        EXPECT_EQ(col(row, "algorithm"), algorithms[r - 1]);
        EXPECT_EQ(col(row, "spec"), run["spec"].get<std::string>());
        EXPECT_EQ(col(row, "spec").rfind(algorithms[r - 1], 0), 0u);
        EXPECT_EQ(col(row, "step"), steps[r - 1]);
        EXPECT_EQ(col(row, "repeats"), "2");
        EXPECT_EQ(run["seconds"].size(), 2u);
        // The timings are the repeats' median, min and max
        const double t0 = run["seconds"][0].get<double>(), t1 = run["seconds"][1].get<double>();
        EXPECT_NEAR(std::stod(col(row, "min_s")), std::min(t0, t1), 1e-9 * std::max(t0, t1) + 1e-12);
        EXPECT_NEAR(std::stod(col(row, "max_s")), std::max(t0, t1), 1e-9 * std::max(t0, t1) + 1e-12);
        EXPECT_LE(std::stod(col(row, "min_s")), std::stod(col(row, "median_s")));
        EXPECT_LE(std::stod(col(row, "median_s")), std::stod(col(row, "max_s")));
        // The box is rendered exactly by every algorithm at every step (docs/ACCURACY.md)
        EXPECT_LT(std::stod(col(row, "rms")), 1e-6);
        EXPECT_NEAR(std::stod(col(row, "rms")), run["error"]["rms"].get<double>(), 1e-15);
        EXPECT_NEAR(std::stod(col(row, "max_abs")), run["error"]["maxAbs"].get<double>(), 1e-15);
        EXPECT_NEAR(std::stod(col(row, "mean_samples")), run["meanSamples"].get<double>(), 1e-9 * run["meanSamples"].get<double>());
        EXPECT_GT(std::stod(col(row, "mean_samples")), 1.0);
        EXPECT_EQ(col(row, "voldist_count"), std::to_string(run["error"]["volDistCount"].get<int>()));
        EXPECT_EQ(col(row, "reference"), j["reference"].get<std::string>());
    }
    // Regular at step 0.5 takes about twice the samples of step 1
    EXPECT_GT(std::stod(col(rows[2], "mean_samples")), 1.7 * std::stod(col(rows[1], "mean_samples")));
    // With 7 threads: every column but the timings the same
    const auto rows7 = csvRows(readFile(many.file("bench.csv")));
    ASSERT_EQ(rows7.size(), rows.size());
    for (size_t r = 0; r < rows.size(); ++r) {
        for (size_t c = 0; c < kBenchColumns.size(); ++c) {
            if (r > 0 && isTiming(kBenchColumns[c])) continue;
            EXPECT_EQ(rows7[r][c], rows[r][c]) << "row " << r << " " << kBenchColumns[c];
        }
    }
}
