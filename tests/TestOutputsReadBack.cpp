// The outputs of one whole compare run read back with the format's own readers (OpenEXR,
// OpenVDB, nlohmann_json, libpng) and checked against each other and against what
// docs/OUTPUTS.md, docs/METRICS.md and docs/GATES.md say they hold: compare.exr's channels and
// typed attributes, metrics.vdb's grids, summary.json, the stdout table, every preview, bench.csv;
// and their independence of the thread count (more threads than cores).
//
// Every fact about the layout that these tests rely on is in namespace layout below, so that a
// change of layout is a change there.
#include "support/Files.h"
#include "support/Pictures.h"
#include "support/Run.h"
#include "support/TempDir.h"

#include <vdbc/io/ExrIO.h>
#include <vdbc/io/VolumeLoader.h>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfMatrixAttribute.h>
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
#include <set>
#include <sstream>
#include <tuple>

using vdbc::test::mapped;
using vdbc::test::panelPixel;
using vdbc::test::readFile;
using vdbc::test::runTool;
using vdbc::test::TempDir;
using Json = nlohmann::json;
namespace fs = std::filesystem;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

// ------------------------------------------------------------------------------------------
// The documented layout (docs/OUTPUTS.md, docs/METRICS.md, docs/GATES.md)

namespace layout {

const char* kCompareExr = "compare.exr";
const char* kMetricsVdb = "metrics.vdb";
const char* kSummary = "summary.json";

/// The sides' channel prefixes; "diff." is B - A.
const std::vector<std::string> kSides = {"A", "B"};

/// The channels of one side with every metric group and @a numTau thresholds, in the
/// documented order (METRICS.md, "Per-pixel metrics of one side").
std::vector<std::string> sideChannels(int numTau)
{
    std::vector<std::string> n = {"R", "G", "B", "A", "nSamples", "minValue", "maxValue", "entryDist", "exitDist"};
    for (int i = 0; i < numTau; ++i) {
        for (const char* m : {"samples", "eyeDist", "volDist", "reached"}) n.push_back("tau" + std::to_string(i) + "." + m);
    }
    return n;
}

/// The top-level R, G, B, A of compare.exr: the candidate side's colour.
const std::vector<std::string> kTopLevel = {"R", "G", "B", "A"};
const std::string kCandidate = "B";
bool isTopLevel(const std::string& channel) { return channel.find('.') == std::string::npos; }

/// The sample-vector metric "vec.K.C.M" has the mask channel "vec.mask.K.C.M".
std::string maskOf(const std::string& vectorMetric) { return "vec.mask." + vectorMetric.substr(4); }

/// compare.exr's attributes: the tool's numbers typed, its text strings (OUTPUTS.md,
/// "Attributes"); the range as two floats.
const std::set<std::string> kFloatAttributes = {"vdbc.opacityUnit", "vdbc.stopOpacity", "vdbc.vectorStop",
                                                 "vdbc.rangeLo", "vdbc.rangeHi"};
bool isFloatAttribute(const std::string& name)
{
    return kFloatAttributes.count(name) ||
           (name.rfind("vdbc.tau", 0) == 0 && name.find_first_not_of("0123456789", 8) == std::string::npos);
}
const std::set<std::string> kIntAttributes = {"vdbc.width", "vdbc.height"};
const std::string kAttributePrefix = "vdbc.";

/// metrics.vdb's file metadata: the same vdbc.* settings, each a string, the range as
/// "vdbc.range" = "LO,HI" and no image size.
bool inFileMetadata(const std::string& exrAttribute)
{
    return exrAttribute != "vdbc.rangeLo" && exrAttribute != "vdbc.rangeHi" && !kIntAttributes.count(exrAttribute);
}

/// The 2D grid of channel "A.tau0.volDist" is "A_tau0_volDist" (--vdb-images), with string
/// metadata "vdbc_channel" holding the channel's name; the top-level colour has none.
std::string gridName(std::string channel)
{
    std::replace(channel.begin(), channel.end(), '.', '_');
    return channel;
}
const char* kChannelMeta = "vdbc_channel";

/// Pixel (x, y) (rows from the top) is voxel (x, height - 1 - y, 0) of a 2D grid, whose
/// transform is the identity with unit voxels.
openvdb::Coord voxelOf(int x, int y, int height) { return openvdb::Coord(x, height - 1 - y, 0); }

/// The hit grids of threshold i: "<S>_tau<i>_hits" for S = A, B (fog volumes counting the rays
/// whose tau point is nearest that voxel) and "diff_tau<i>_hits" (B - A where they differ).
std::string hitGridName(const std::string& side, int i) { return side + "_tau" + std::to_string(i) + "_hits"; }
std::string hitSideMeta(const std::string& side) { return side == "diff" ? "B-A" : side; }

/// A side's 2D grids are active where its ray met the volume (its entryDist is finite),
/// diff.* where either side's did, vec.* where the metric's mask channel is set (the mask
/// channels themselves where either ray met the volume).
bool hit(const vdbc::Image& exr, const std::string& side, size_t p)
{
    return std::isfinite(exr.find(side + ".entryDist")->data[p]);
}
bool activeFor(const std::string& channel, const vdbc::Image& exr, size_t p)
{
    if (channel.rfind("vec.", 0) == 0 && channel.rfind("vec.mask.", 0) != 0) {
        return exr.find(maskOf(channel))->data[p] > 0.5f;
    }
    if (channel.rfind("A.", 0) == 0) return hit(exr, "A", p);
    if (channel.rfind("B.", 0) == 0) return hit(exr, "B", p);
    return hit(exr, "A", p) || hit(exr, "B", p);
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

/// The rays (OUTPUTS.md, summary.json's effective.camera, orthographic): pixel (x, y) is the
/// ray from eye + right u + up v along forward, u = ((x + 1/2) / w * 2 - 1) halfWidth,
/// v = (1 - (y + 1/2) / h * 2) halfWidth h / w; eyeDist is the distance along it.
struct Rays
{
    explicit Rays(const Json& camera)
    {
        for (int k = 0; k < 3; ++k) {
            eye[k] = camera["eye"][size_t(k)].get<double>();
            forward[k] = camera["forward"][size_t(k)].get<double>();
            right[k] = camera["right"][size_t(k)].get<double>();
            up[k] = camera["up"][size_t(k)].get<double>();
        }
        width = camera["width"].get<int>();
        height = camera["height"].get<int>();
        halfWidth = camera["halfWidth"].get<double>();
    }
    openvdb::Vec3d at(int x, int y, double eyeDist) const
    {
        const double u = ((x + 0.5) / width * 2.0 - 1.0) * halfWidth;
        const double v = (1.0 - (y + 0.5) / height * 2.0) * halfWidth * height / width;
        return eye + right * u + up * v + forward * eyeDist;
    }
    openvdb::Vec3d eye, forward, right, up;
    int width = 0, height = 0;
    double halfWidth = 0.0;
};

/// Previews (OUTPUTS.md, "preview/"): <S>.png the sRGB-encoded colour (bare); for every side
/// channel n but R, G, B a panel <S>.<n>.png through the side map (viridis) over min..max of
/// both sides' values, and diff.<n>.png through cool-warm over [-m, m], m the 99th percentile
/// (nearest rank) of |d| (the largest |d| when that is 0); a degenerate range maps every value
/// to the map's middle. A pixel whose ray missed (either ray, for a difference) is black, a NaN
/// where it met the volume is hatched. diff.luminance.png: Rec. 709 luminance of diff.R, G, B
/// the same way; diff.signedRGB.png (titled): +R red, -R cyan, +G green, -G magenta, +B blue,
/// -B yellow, full at the 99th percentile of the largest band |d|. Vector metrics: bare, a dot
/// of a unit-range channel over 0..1 (viridis), a correlation over -1..1 (cool-warm).
const vdbc::ColorMap kSideMap = vdbc::ColorMap::Viridis;
const vdbc::ColorMap kDiffMap = vdbc::ColorMap::CoolWarm;
bool hasPanel(const std::string& name) { return name != "R" && name != "G" && name != "B"; }
const double kRobustPercentile = 99.0;

} // namespace layout

// ------------------------------------------------------------------------------------------

const std::string kHipip = "volumes/hipip_ironProt_64x64x64_uint8.nhdr";
const int kWidth = 40, kHeight = 32, kNumTau = 2;
const double kFailAbove = 0.05;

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

double jsonNumber(const Json& j) { return j.is_null() ? kNaN : j.get<double>(); }

/// The channel names the run writes (its side channels, B - A, the vector metrics and masks;
/// the top level with @a topLevel), from the documented lists.
std::vector<std::string> expectedChannels(bool topLevel)
{
    std::vector<std::string> names;
    if (topLevel) names = layout::kTopLevel;
    for (const char* prefix : {"A.", "B.", "diff."}) {
        for (const std::string& n : layout::sideChannels(kNumTau)) names.push_back(prefix + n);
    }
    for (const char* v : {"vec.dot.opacity.index", "vec.corr.data.index"}) {
        names.push_back(v);
        names.push_back(layout::maskOf(v));
    }
    return vdbc::test::sorted(names);
}

/// @a p times the matrix @a m (row vector, Imath's convention), with the homogeneous divide.
openvdb::Vec3d times(const openvdb::Vec3d& p, const Imath::M44f& m)
{
    Imath::V3f out;
    m.multVecMatrix(Imath::V3f(float(p[0]), float(p[1]), float(p[2])), out);
    return openvdb::Vec3d(out.x, out.y, out.z);
}

} // namespace

TEST_F(OutputsReadBack, ExrAttributesHoldTheSettings)
{
    const Json s = summary();
    Imf::InputFile in(file(layout::kCompareExr).c_str());
    const Imf::Header& h = in.header();
    auto text = [&](const std::string& n) -> std::string {
        const auto* a = h.findTypedAttribute<Imf::StringAttribute>(n);
        return a ? a->value() : "(no string attribute " + n + ")";
    };
    auto number = [&](const std::string& n) -> double {
        const auto* a = h.findTypedAttribute<Imf::FloatAttribute>(n);
        return a ? double(a->value()) : kNaN;
    };
    auto integer = [&](const std::string& n) -> int {
        const auto* a = h.findTypedAttribute<Imf::IntAttribute>(n);
        return a ? a->value() : -1;
    };
    EXPECT_EQ(text("software"), "vdb_compare " + s["version"].get<std::string>());
    EXPECT_EQ(text("comments"), "vdb_compare " + sArgs); // the command line but -o
    // The tool's text settings as strings
    EXPECT_EQ(text("vdbc.version"), s["version"].get<std::string>());
    EXPECT_EQ(text("vdbc.command"), "compare");
    EXPECT_EQ(text("vdbc.A.volume"), kHipip);
    EXPECT_EQ(text("vdbc.B.volume"), kHipip);
    EXPECT_EQ(text("vdbc.A.spec"), "regular:recon=trilinear,value=data,step=0.5");
    EXPECT_EQ(text("vdbc.B.spec"), "cellface:recon=trilinear,value=data");
    EXPECT_EQ(text("vdbc.direction"), "front-to-back");
    EXPECT_EQ(text("vdbc.vectorMetrics"), "dot:opacity:index,corr:data:index");
    EXPECT_EQ(text("vdbc.camera"), s["effective"]["camera"]["text"].get<std::string>());
    EXPECT_EQ(text("vdbc.camera").rfind("orthographic 40x32 ", 0), 0u) << text("vdbc.camera");
    EXPECT_EQ(text("vdbc.transferFunction"), s["effective"]["transferFunction"]["points"].get<std::string>());
    // Its numbers typed: float, the image size int
    EXPECT_EQ(number("vdbc.tau0"), double(0.1f));
    EXPECT_EQ(number("vdbc.tau1"), double(0.5f));
    EXPECT_EQ(number("vdbc.stopOpacity"), double(0.97f));
    EXPECT_EQ(number("vdbc.vectorStop"), double(0.97f)); // defaults to the stop opacity
    EXPECT_EQ(number("vdbc.opacityUnit"), 1.0);           // one voxel of hipip (spacing 1)
    EXPECT_EQ(number("vdbc.rangeLo"), 0.0);               // hipip's values span 0..255
    EXPECT_EQ(number("vdbc.rangeHi"), 255.0);
    EXPECT_EQ(integer("vdbc.width"), kWidth);
    EXPECT_EQ(integer("vdbc.height"), kHeight);
    // Every vdbc.* attribute has its documented type, and there are no others (no vdbc.tau2,
    // no vdbc.metrics: written only for a subset of the metrics, no vdbc.range: two floats)
    std::set<std::string> seen;
    for (auto it = h.begin(); it != h.end(); ++it) {
        const std::string name = it.name();
        if (name.rfind(layout::kAttributePrefix, 0) != 0) continue;
        seen.insert(name);
        const std::string type = it.attribute().typeName();
        const char* documented = layout::isFloatAttribute(name)          ? "float"
                                 : layout::kIntAttributes.count(name) ? "int"
                                                                      : "string";
        EXPECT_EQ(type, documented) << name;
    }
    EXPECT_EQ(seen, (std::set<std::string>{"vdbc.version", "vdbc.command", "vdbc.A.volume", "vdbc.B.volume",
                                           "vdbc.A.spec", "vdbc.B.spec", "vdbc.camera", "vdbc.transferFunction",
                                           "vdbc.opacityUnit", "vdbc.stopOpacity", "vdbc.direction",
                                           "vdbc.vectorMetrics", "vdbc.vectorStop", "vdbc.tau0", "vdbc.tau1",
                                           "vdbc.rangeLo", "vdbc.rangeHi", "vdbc.width", "vdbc.height"}));

    // worldToCamera: the eye at the origin, right, up and forward the unit axes; worldToNDC:
    // the image plane's centre (the orthographic eye) at (1/2, 1/2), its right edge at x = 1,
    // its top edge at y = 0, every point of a ray at its pixel's centre
    const auto* toCam = h.findTypedAttribute<Imf::M44fAttribute>("worldToCamera");
    const auto* toNdc = h.findTypedAttribute<Imf::M44fAttribute>("worldToNDC");
    ASSERT_TRUE(toCam && toNdc);
    const layout::Rays rays(s["effective"]["camera"]);
    const double tol = 1e-5 * rays.halfWidth; // float matrices, world coordinates ~ 100
    auto expectNear = [&](const openvdb::Vec3d& got, const openvdb::Vec3d& want, const char* what) {
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(got[k], want[k], tol) << what << " [" << k << "]";
    };
    expectNear(times(rays.eye, toCam->value()), openvdb::Vec3d(0, 0, 0), "eye");
    expectNear(times(rays.eye + rays.right, toCam->value()), openvdb::Vec3d(1, 0, 0), "right");
    expectNear(times(rays.eye + rays.up, toCam->value()), openvdb::Vec3d(0, 1, 0), "up");
    expectNear(times(rays.eye + rays.forward * 7.0, toCam->value()), openvdb::Vec3d(0, 0, 7), "forward");
    const openvdb::Vec3d centre = times(rays.eye, toNdc->value());
    EXPECT_NEAR(centre[0], 0.5, 1e-5);
    EXPECT_NEAR(centre[1], 0.5, 1e-5);
    EXPECT_NEAR(times(rays.eye + rays.right * rays.halfWidth, toNdc->value())[0], 1.0, 1e-5);
    EXPECT_NEAR(times(rays.eye + rays.up * (rays.halfWidth * kHeight / kWidth), toNdc->value())[1], 0.0, 1e-5);
    for (auto [x, y] : {std::pair{0, 0}, std::pair{39, 31}, std::pair{17, 5}}) {
        const openvdb::Vec3d q = times(rays.at(x, y, 60.0), toNdc->value());
        EXPECT_NEAR(q[0], (x + 0.5) / kWidth, 1e-5) << x << "," << y;
        EXPECT_NEAR(q[1], (y + 0.5) / kHeight, 1e-5) << x << "," << y;
    }

    // The pixels: 40 x 32, one part, the documented channels, every one FLOAT (--exr-float),
    // the top level the candidate side's colour bit for bit
    const Imath::Box2i dw = h.dataWindow();
    EXPECT_EQ(dw.max.x - dw.min.x + 1, kWidth);
    EXPECT_EQ(dw.max.y - dw.min.y + 1, kHeight);
    std::vector<std::string> names;
    for (auto it = h.channels().begin(); it != h.channels().end(); ++it) {
        names.push_back(it.name());
        EXPECT_EQ(it.channel().type, Imf::FLOAT) << it.name();
    }
    EXPECT_EQ(vdbc::test::sorted(names), expectedChannels(true));
    const vdbc::Image exr = vdbc::readExr(file(layout::kCompareExr));
    for (const std::string& c : layout::kTopLevel) {
        const std::vector<float>& top = exr.find(c)->data;
        const std::vector<float>& side = exr.find(layout::kCandidate + "." + c)->data;
        ASSERT_EQ(top.size(), side.size());
        EXPECT_EQ(std::memcmp(top.data(), side.data(), top.size() * sizeof(float)), 0) << c;
    }
}

TEST_F(OutputsReadBack, MetricsVdbGridsAreTheExrChannelsWithMetadataAndTransforms)
{
    const Json s = summary();
    const vdbc::Image exr = vdbc::readExr(file(layout::kCompareExr));
    Imf::InputFile in(file(layout::kCompareExr).c_str());
    openvdb::initialize();
    openvdb::io::File vdb(file(layout::kMetricsVdb));
    vdb.open(false);
    // File metadata: the EXR's settings, as strings
    const openvdb::MetaMap::Ptr meta = vdb.getMetadata();
    size_t settings = 0;
    for (auto it = in.header().begin(); it != in.header().end(); ++it) {
        const std::string key = it.name();
        if (key.rfind(layout::kAttributePrefix, 0) != 0 || !layout::inFileMetadata(key)) continue;
        SCOPED_TRACE(key);
        ++settings;
        const std::string value = meta->metaValue<std::string>(key);
        if (const auto* f = dynamic_cast<const Imf::FloatAttribute*>(&it.attribute())) {
            EXPECT_EQ(std::stof(value), f->value()) << value;
        } else {
            EXPECT_EQ(value, dynamic_cast<const Imf::StringAttribute&>(it.attribute()).value());
        }
    }
    const std::string range = meta->metaValue<std::string>("vdbc.range");
    EXPECT_EQ(std::stof(range.substr(0, range.find(','))), in.header().typedAttribute<Imf::FloatAttribute>("vdbc.rangeLo").value());
    EXPECT_EQ(std::stof(range.substr(range.find(',') + 1)), in.header().typedAttribute<Imf::FloatAttribute>("vdbc.rangeHi").value());
    size_t vdbcMeta = 0;
    for (auto it = meta->beginMeta(); it != meta->endMeta(); ++it) vdbcMeta += it->first.rfind(layout::kAttributePrefix, 0) == 0;
    EXPECT_EQ(vdbcMeta, settings + 1); // and vdbc.range
    EXPECT_GT(settings, 10u);

    // --vdb-images: every channel but the top level, active exactly where the layout says,
    // with the channel's value, bit for bit
    std::vector<std::string> expectedGrids;
    for (const vdbc::Channel& c : exr.channels) {
        if (layout::isTopLevel(c.name)) continue;
        SCOPED_TRACE(c.name);
        expectedGrids.push_back(layout::gridName(c.name));
        const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(vdb.readGrid(layout::gridName(c.name)));
        ASSERT_TRUE(grid);
        EXPECT_EQ(grid->metaValue<std::string>(layout::kChannelMeta), c.name);
        EXPECT_EQ(grid->getGridClass(), openvdb::GRID_UNKNOWN);
        EXPECT_EQ(grid->transform(), openvdb::math::Transform()) << grid->transform();
        EXPECT_EQ(grid->background(), 0.0f);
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
        EXPECT_GT(active, 100u);
    }

    // The hit grids, in hipip's index space (its transform): each ray that reached tau_i counts
    // once at the voxel nearest its tau point, found here from the EXR's eyeDist along the
    // summary's camera ray; B - A voxel by voxel where the sides differ
    const vdbc::Volume vol = vdbc::loadVolume(std::string(VDBC_SOURCE_DIR) + "/" + kHipip, {});
    const layout::Rays rays(s["effective"]["camera"]);
    for (int i = 0; i < kNumTau; ++i) {
        std::map<std::string, openvdb::FloatGrid::Ptr> grids;
        for (const char* side : {"A", "B", "diff"}) {
            SCOPED_TRACE(layout::hitGridName(side, i));
            expectedGrids.push_back(layout::hitGridName(side, i));
            auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(vdb.readGrid(layout::hitGridName(side, i)));
            ASSERT_TRUE(g);
            EXPECT_EQ(g->getGridClass(), std::string(side) == "diff" ? openvdb::GRID_UNKNOWN : openvdb::GRID_FOG_VOLUME);
            EXPECT_EQ(g->transform(), vol.grid->transform());
            EXPECT_EQ(g->metaValue<std::string>("vdbc_side"), layout::hitSideMeta(side));
            EXPECT_EQ(g->metaValue<std::string>("vdbc_metric"), "tau" + std::to_string(i) + ".hits");
            EXPECT_EQ(g->metaValue<float>("vdbc_threshold"), float(s["effective"]["thresholds"][size_t(i)].get<double>()));
            EXPECT_EQ(g->metaValue<int32_t>("vdbc_threshold_index"), i);
            EXPECT_EQ(g->metaValue<std::string>("vdbc_unit"), "rays");
            EXPECT_FALSE(g->metaValue<std::string>("vdbc_description").empty());
            grids[side] = g;
        }
        for (const std::string& side : layout::kSides) {
            SCOPED_TRACE(layout::hitGridName(side, i));
            const std::string tau = side + ".tau" + std::to_string(i);
            const std::vector<float>& reached = exr.find(tau + ".reached")->data;
            const std::vector<float>& eyeDist = exr.find(tau + ".eyeDist")->data;
            std::map<openvdb::Coord, int> expected;
            int reachedRays = 0, ambiguous = 0;
            for (int y = 0; y < kHeight; ++y) {
                for (int x = 0; x < kWidth; ++x) {
                    const size_t p = size_t(y) * kWidth + size_t(x);
                    if (reached[p] != 1.0f) continue;
                    ++reachedRays;
                    const openvdb::Vec3d ijk = vol.grid->transform().worldToIndex(rays.at(x, y, eyeDist[p]));
                    bool nearHalf = false;
                    for (int k = 0; k < 3; ++k) nearHalf |= std::abs(ijk[k] - std::floor(ijk[k]) - 0.5) < 1e-3;
                    if (nearHalf) {
                        ++ambiguous; // (the float eyeDist cannot say which voxel is nearest)
                        continue;
                    }
                    ++expected[openvdb::Coord::round(ijk)];
                }
            }
            EXPECT_GT(reachedRays, 50);
            EXPECT_LT(ambiguous, reachedRays / 10);
            double total = 0.0;
            for (auto it = grids[side]->cbeginValueOn(); it; ++it) total += *it;
            EXPECT_EQ(total, double(reachedRays));
            auto acc = grids[side]->getConstAccessor();
            for (const auto& [voxel, n] : expected) {
                EXPECT_GE(acc.getValue(voxel), float(n)) << voxel; // ambiguous rays may add one
                EXPECT_TRUE(acc.isValueOn(voxel)) << voxel;
            }
            if (ambiguous == 0) {
                EXPECT_EQ(grids[side]->activeVoxelCount(), expected.size());
            }
        }
        // diff = B - A, active exactly where that is not 0
        std::set<openvdb::Coord> voxels;
        for (const std::string& side : layout::kSides) {
            for (auto it = grids[side]->cbeginValueOn(); it; ++it) voxels.insert(it.getCoord());
        }
        auto a = grids["A"]->getConstAccessor(), b = grids["B"]->getConstAccessor(), d = grids["diff"]->getConstAccessor();
        size_t differ = 0;
        for (const openvdb::Coord& c : voxels) {
            const float want = b.getValue(c) - a.getValue(c);
            EXPECT_EQ(d.isValueOn(c), want != 0.0f) << c;
            if (want != 0.0f) {
                EXPECT_EQ(d.getValue(c), want) << c;
            }
            differ += want != 0.0f;
        }
        EXPECT_EQ(grids["diff"]->activeVoxelCount(), differ);
        EXPECT_GT(differ, 0u);
    }
    EXPECT_EQ(vdbc::test::gridNames(file(layout::kMetricsVdb)), vdbc::test::sorted(expectedGrids));
    vdb.close();
}

TEST_F(OutputsReadBack, SummaryJsonStatisticsAreTheExrsChannels)
{
    const vdbc::Image exr = vdbc::readExr(file(layout::kCompareExr));
    const Json s = summary();
    int checked = 0;
    for (const vdbc::Channel& c : exr.channels) {
        // (the masks have no statistics; the top level is B's colour)
        if (c.name.rfind("vec.mask.", 0) == 0 || layout::isTopLevel(c.name)) continue;
        SCOPED_TRACE(c.name);
        const Json& j = layout::statsOf(s, c.name);
        ASSERT_TRUE(j.is_object());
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
    EXPECT_EQ(checked, 3 * 17 + 2); // every channel has a finite value here
    EXPECT_EQ(s["sides"]["A"]["metrics"].size(), 17u);
    EXPECT_EQ(s["vectorMetrics"]["metrics"].size(), 2u);
    EXPECT_EQ(s["vectorMetrics"]["stopOpacity"].get<double>(), 0.97);

    // The image difference over R, G, B, A: sums of |d| and d^2 over 4 n values, the first
    // largest |d| in pixel order (R, G, B, A within a pixel), PSNR 10 log10(1 / MSE)
    const char* rgba[] = {"R", "G", "B", "A"};
    double sumSq = 0.0, sumAbs = 0.0, maxAbs = 0.0;
    int maxX = -1, maxY = -1;
    std::string maxChannel;
    // and per pixel the largest |d| of the four (what the image gates read, docs/GATES.md)
    std::vector<double> pixelMax(exr.pixelCount(), 0.0);
    for (size_t p = 0; p < exr.pixelCount(); ++p) {
        for (const char* ch : rgba) {
            const double d = std::abs(double(exr.find(std::string("diff.") + ch)->data[p]));
            EXPECT_EQ(float(d), std::abs(exr.find(std::string("B.") + ch)->data[p] - exr.find(std::string("A.") + ch)->data[p]));
            sumSq += d * d;
            sumAbs += d;
            pixelMax[p] = std::max(pixelMax[p], d);
            if (d > maxAbs) {
                maxAbs = d;
                maxX = int(p % size_t(exr.width));
                maxY = int(p / size_t(exr.width));
                maxChannel = ch;
            }
        }
    }
    const double n = 4.0 * double(exr.pixelCount());
    const Json& im = s["difference"]["image"];
    EXPECT_NEAR(im["rms"].get<double>(), std::sqrt(sumSq / n), 1e-15);
    EXPECT_NEAR(im["meanAbs"].get<double>(), sumAbs / n, 1e-15);
    EXPECT_EQ(im["maxAbs"].get<double>(), maxAbs);
    EXPECT_EQ(im["maxPixel"], Json({maxX, maxY}));
    EXPECT_EQ(im["maxChannel"], maxChannel);
    EXPECT_NEAR(im["psnr"].get<double>(), 10.0 * std::log10(n / sumSq), 1e-9);

    // --fail-above 0.05 is --fail 0.05 and --warn 0.05: a pixel is over when its largest |d|
    // exceeds 0.05; both gates trip, the failure decides (exit code 2)
    int over = 0;
    double sumMax = 0.0, minMax = std::numeric_limits<double>::infinity();
    for (double m : pixelMax) over += m > kFailAbove, sumMax += m, minMax = std::min(minMax, m);
    ASSERT_GT(over, 0);
    const Json& gates = s["gates"];
    EXPECT_EQ(gates["result"], "FAILURE");
    EXPECT_EQ(gates["exitCode"].get<int>(), 2);
    EXPECT_EQ(s["exitCode"].get<int>(), 2);
    ASSERT_EQ(gates["gates"].size(), 2u);
    const char* levels[] = {"failure", "warning"};
    const char* results[] = {"FAILURE", "WARNING"};
    const char* texts[] = {"image --fail 0.05", "image --warn 0.05"};
    const layout::Rays rays(s["effective"]["camera"]);
    for (size_t g = 0; g < 2; ++g) {
        const Json& gate = gates["gates"][g];
        SCOPED_TRACE(texts[g]);
        EXPECT_EQ(gate["text"], texts[g]);
        EXPECT_EQ(gate["metric"], "image");
        EXPECT_EQ(gate["level"], levels[g]);
        EXPECT_EQ(gate["result"], results[g]);
        EXPECT_EQ(gate["threshold"].get<double>(), kFailAbove);
        EXPECT_EQ(gate["pixels"].get<int>(), kWidth * kHeight);
        EXPECT_EQ(gate["over"].get<int>(), over);
        EXPECT_NEAR(gate["percent"].get<double>(), 100.0 * over / (kWidth * kHeight), 1e-12);
        EXPECT_TRUE(gate["countTripped"].get<bool>());
        EXPECT_EQ(gate["worst"]["value"].get<double>(), maxAbs);
        EXPECT_EQ(gate["worst"]["pixel"], Json({maxX, maxY}));
        EXPECT_EQ(gate["worst"]["channel"], maxChannel);
        EXPECT_EQ(gate["stats"]["count"].get<int>(), kWidth * kHeight);
        EXPECT_EQ(gate["stats"]["min"].get<double>(), minMax);
        EXPECT_EQ(gate["stats"]["max"].get<double>(), maxAbs);
        EXPECT_NEAR(gate["stats"]["mean"].get<double>(), sumMax / (kWidth * kHeight), 1e-15);
        // The world position of the worst pixel's tau0 point on each side
        for (const std::string& side : layout::kSides) {
            const float t = exr.find(side + ".tau0.eyeDist")->data[size_t(maxY * kWidth + maxX)];
            ASSERT_TRUE(std::isfinite(t));
            const openvdb::Vec3d w = rays.at(maxX, maxY, t);
            for (int k = 0; k < 3; ++k) EXPECT_NEAR(gate["worst"]["world" + side][size_t(k)].get<double>(), w[k], 1e-4) << side;
        }
    }
    EXPECT_EQ(gates["line"].get<std::string>().rfind("FAILURE: image --fail 0.05: " + std::to_string(over) + " pixels", 0), 0u)
        << gates["line"];

    // The settings as resolved
    EXPECT_EQ(s["command"], "compare");
    EXPECT_EQ(s["effective"]["resolution"], Json({kWidth, kHeight}));
    EXPECT_EQ(s["effective"]["thresholds"], Json({0.1, 0.5}));
    EXPECT_EQ(s["effective"]["range"], Json({0.0, 255.0}));
    EXPECT_EQ(s["effective"]["stopOpacity"].get<double>(), 0.97);
    EXPECT_EQ(s["effective"]["camera"]["projection"], "orthographic");
    EXPECT_EQ(s["sides"]["B"]["spec"]["canonical"], "cellface:recon=trilinear,value=data");
    EXPECT_EQ(s["sides"]["A"]["spec"]["keys"]["step"].get<double>(), 0.5);
    // The files written: each exists, and every file of the folder is listed once
    std::set<std::string> listed;
    for (const Json& f : s["files"]) {
        EXPECT_TRUE(fs::is_regular_file(file(f.get<std::string>()))) << f;
        EXPECT_TRUE(listed.insert(f.get<std::string>()).second) << f;
    }
    std::set<std::string> present;
    for (const auto& e : fs::recursive_directory_iterator(sDir->path())) {
        if (e.is_regular_file()) present.insert(fs::relative(e.path(), sDir->path()).string());
    }
    EXPECT_EQ(listed, present);
}

namespace {

/// The numbers of a line of the stdout table after its first word ("nan" for NaN).
std::vector<double> numbersOf(std::istringstream& words)
{
    std::vector<double> cells;
    for (std::string w; words >> w;) cells.push_back(w == "nan" ? kNaN : std::stod(w));
    return cells;
}

/// @a got is @a expected to the table's 5 significant digits (NaN as NaN).
void expectFiveDigits(double got, double expected, const std::string& what)
{
    if (std::isnan(expected)) {
        EXPECT_TRUE(std::isnan(got)) << what;
    } else {
        EXPECT_NEAR(got, expected, 6e-5 * std::abs(expected)) << what;
    }
}

} // namespace

TEST_F(OutputsReadBack, StdoutTableIsTheSummarysStatistics)
{
    // The sides, then "metric A min A max A mean B min ... B-A mean" and a row per channel in
    // the documented order, each of its 9 numbers the summary's to 5 significant digits; the
    // image line; the gates; the sample vectors; the verdict last
    const Json s = summary();
    std::vector<std::string> lines;
    {
        std::istringstream out(sRun->output);
        for (std::string line; std::getline(out, line);) lines.push_back(line);
    }
    auto hasLine = [&](const std::string& line) { return std::find(lines.begin(), lines.end(), line) != lines.end(); };
    auto lineStarting = [&](const std::string& start) -> std::string {
        for (const std::string& l : lines)
            if (l.rfind(start, 0) == 0) return l;
        ADD_FAILURE() << "no line starting '" << start << "' in\n" << sRun->output;
        return "";
    };
    for (const std::string& side : layout::kSides) {
        const std::string line = side + ": " + kHipip + "  " + s["sides"][side]["spec"]["canonical"].get<std::string>();
        EXPECT_TRUE(hasLine(line)) << line << "\n" << sRun->output;
    }
    const size_t header = size_t(std::find_if(lines.begin(), lines.end(),
                                              [](const std::string& l) { return l.rfind("metric ", 0) == 0; }) -
                                 lines.begin());
    ASSERT_LT(header, lines.size()) << sRun->output;
    {
        std::istringstream words(lines[header]);
        std::vector<std::string> heads;
        for (std::string w; words >> w;) heads.push_back(w);
        EXPECT_EQ(heads, (std::vector<std::string>{"metric", "A", "min", "A", "max", "A", "mean", "B", "min", "B", "max",
                                                   "B", "mean", "B-A", "min", "B-A", "max", "B-A", "mean"}));
    }
    const std::vector<std::string> names = layout::sideChannels(kNumTau);
    ASSERT_LT(header + names.size(), lines.size());
    for (size_t r = 0; r < names.size(); ++r) {
        const std::string& line = lines[header + 1 + r];
        SCOPED_TRACE(line);
        std::istringstream words(line);
        std::string name;
        words >> name;
        ASSERT_EQ(name, names[r]);
        const std::vector<double> cells = numbersOf(words);
        ASSERT_EQ(cells.size(), 9u);
        const Json* parts[3] = {&s["sides"]["A"]["metrics"][name], &s["sides"]["B"]["metrics"][name],
                                &s["difference"]["metrics"][name]};
        const char* keys[3] = {"min", "max", "mean"};
        for (int k = 0; k < 3; ++k) {
            for (int m = 0; m < 3; ++m) {
                expectFiveDigits(cells[size_t(3 * k + m)], jsonNumber((*parts[k])[keys[m]]),
                                 std::to_string(k) + " " + keys[m]);
            }
        }
    }
    // "image B-A over RGBA: RMS r  mean |d| m  max |d| x at (X,Y) C  PSNR p dB"
    const Json& im = s["difference"]["image"];
    {
        const std::string line = lineStarting("image B-A over RGBA: RMS ");
        std::istringstream words(line.substr(25));
        double rms = 0, meanAbs = 0, maxAbs = 0, psnr = 0;
        std::string w1, w2, w3, w4, at, pixel, channel, w5;
        words >> rms >> w1 >> w2 >> meanAbs >> w3 >> w4 >> maxAbs >> at >> pixel >> channel >> w5 >> psnr;
        expectFiveDigits(rms, im["rms"].get<double>(), "rms");
        expectFiveDigits(meanAbs, im["meanAbs"].get<double>(), "mean |d|");
        expectFiveDigits(maxAbs, im["maxAbs"].get<double>(), "max |d|");
        EXPECT_EQ(pixel, "(" + std::to_string(im["maxPixel"][0].get<int>()) + "," +
                             std::to_string(im["maxPixel"][1].get<int>()) + ")");
        EXPECT_EQ(channel, im["maxChannel"].get<std::string>());
        EXPECT_NEAR(psnr, im["psnr"].get<double>(), 1e-3 * im["psnr"].get<double>());
    }
    // "gates", then per gate "  RESULT  TEXT: N pixels (P%) over T, ..."
    for (const Json& g : s["gates"]["gates"]) {
        const std::string line = lineStarting("  " + g["result"].get<std::string>());
        EXPECT_NE(line.find(g["text"].get<std::string>() + ": " + std::to_string(g["over"].get<int>()) + " pixels ("),
                  std::string::npos) << line;
    }
    // The sample vectors: name, min, max, mean, rays
    for (const auto& [name, v] : s["vectorMetrics"]["metrics"].items()) {
        std::istringstream words(lineStarting(name + " "));
        std::string first;
        words >> first;
        const std::vector<double> cells = numbersOf(words);
        ASSERT_EQ(cells.size(), 4u) << name;
        expectFiveDigits(cells[0], jsonNumber(v["min"]), name + " min");
        expectFiveDigits(cells[1], jsonNumber(v["max"]), name + " max");
        expectFiveDigits(cells[2], jsonNumber(v["mean"]), name + " mean");
        EXPECT_EQ(cells[3], v["count"].get<double>()) << name;
    }
    // The verdict, last
    std::string last;
    for (auto it = lines.rbegin(); it != lines.rend() && last.empty(); ++it) last = *it;
    EXPECT_EQ(last, s["gates"]["line"].get<std::string>());
}

namespace {

/// The colour of a Value pixel @a v of a map over [lo, hi] (the middle when the range is
/// degenerate; saturated outside it).
std::vector<int> expectedColour(vdbc::ColorMap map, double lo, double hi, float v)
{
    if (!(hi > lo)) return mapped(map, 0.5);
    return mapped(map, std::clamp((double(v) - lo) / (hi - lo), 0.0, 1.0));
}

/// The nearest-rank @a percentile of |v| over @a values where @a valid; the largest |v| when
/// that is 0.
double robustMagnitude(const std::vector<float>& values, const std::function<bool(size_t)>& valid)
{
    std::vector<double> mags;
    for (size_t p = 0; p < values.size(); ++p) {
        if (valid(p) && std::isfinite(values[p])) mags.push_back(std::abs(double(values[p])));
    }
    if (mags.empty()) return 0.0;
    std::sort(mags.begin(), mags.end());
    const size_t rank = std::max<size_t>(1, size_t(std::ceil(layout::kRobustPercentile / 100.0 * double(mags.size()))));
    return mags[rank - 1] > 0.0 ? mags[rank - 1] : mags.back();
}

/// What a preview pixel shows: a value through the map, the hatch (undefined), black (no volume).
enum Kind { kValue, kHatched, kBlack };

/// The counts of the kinds of pixels a picture was checked on.
struct PixelKinds
{
    int values = 0, hatched = 0, black = 0;
};

/// @a colour, recording that it shows @a k.
std::vector<int> shows(int& kind, Kind k, std::vector<int> colour)
{
    kind = k;
    return colour;
}

} // namespace

TEST_F(OutputsReadBack, PreviewPixelsAreTheirChannelThroughTheColourMap)
{
    const vdbc::Image exr = vdbc::readExr(file(layout::kCompareExr));
    const size_t n = exr.pixelCount();
    const int w = exr.width, h = exr.height;
    auto channel = [&](const std::string& name) -> const std::vector<float>& { return exr.find(name)->data; };
    auto hitAny = [&](size_t p) { return layout::hit(exr, "A", p) || layout::hit(exr, "B", p); };
    // Every pixel of the picture of preview/NAME.png (bare, or in a panel) against @a expected,
    // which says what kind of pixel it is (a Kind) and by how much a
    // byte may differ (1 where the exact value is within 1e-3 of a rounding tie)
    using Expected = std::function<std::vector<int>(size_t, int&, int&)>;
    auto expectPicture = [&](const std::string& name, bool panel, const Expected& expected) {
        SCOPED_TRACE(name);
        PixelKinds kinds;
        const vdbc::Rgb8Image png = vdbc::readPng(file("preview/" + name + ".png"));
        const bool sized = panel ? png.width >= w + 2 * vdbc::kPanelMargin && png.height >= h + vdbc::kTitleHeight
                                 : png.width == w && png.height == h;
        if (!sized) {
            ADD_FAILURE() << png.width << "x" << png.height;
            return kinds;
        }
        int differ = 0;
        for (int y = 0; y < h; ++y) {
            for (int x = 0; x < w; ++x) {
                int kind = kValue, slack = 0;
                const std::vector<int> e = expected(size_t(y * w + x), kind, slack);
                const std::vector<int> got = panel ? panelPixel(png, x, y) : vdbc::test::pixel(png, x, y);
                bool same = true;
                for (int k = 0; k < 3; ++k) same &= std::abs(got[size_t(k)] - e[size_t(k)]) <= slack;
                if (!same && differ++ < 3) {
                    ADD_FAILURE() << "pixel " << x << "," << y << ": " << got[0] << " " << got[1] << " " << got[2]
                                  << ", expected " << e[0] << " " << e[1] << " " << e[2];
                }
                (kind == kValue ? kinds.values : kind == kHatched ? kinds.hatched : kinds.black)++;
            }
        }
        EXPECT_EQ(differ, 0);
        EXPECT_GT(kinds.values, 20);
        return kinds;
    };
    auto hatch = [](size_t p, int w_) {
        const uint8_t* c = vdbc::hatchColour(int(p % size_t(w_)), int(p / size_t(w_)));
        return std::vector<int>{c[0], c[1], c[2]};
    };
    const std::vector<int> black = {0, 0, 0};

    // The colour images: the sRGB formula (IEC 61966-2-1) of the clamped linear colour
    for (const std::string& side : layout::kSides) {
        expectPicture(side, false, [&](size_t p, int& kind, int& slack) {
            std::vector<int> e;
            for (const char* c : {".R", ".G", ".B"}) {
                const double v = std::clamp(double(channel(side + c)[p]), 0.0, 1.0);
                const double byte = 255.0 * (v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055);
                e.push_back(int(std::lround(byte)));
                if (std::abs(byte - std::floor(byte) - 0.5) < 1e-3) slack = 1;
            }
            kind = e == black ? kBlack : kValue;
            return e;
        });
    }
    // Every metric panel of each side, over the range both sides share, and of B - A
    int panels = 0, hatchedPanels = 0;
    for (const std::string& name : layout::sideChannels(kNumTau)) {
        if (!layout::hasPanel(name)) continue;
        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        for (const std::string& side : layout::kSides) {
            const std::vector<float>& v = channel(side + "." + name);
            for (size_t p = 0; p < n; ++p) {
                if (!layout::hit(exr, side, p) || !std::isfinite(v[p])) continue;
                lo = std::min(lo, double(v[p]));
                hi = std::max(hi, double(v[p]));
            }
        }
        for (const std::string& side : layout::kSides) {
            const std::vector<float>& v = channel(side + "." + name);
            const PixelKinds k = expectPicture(side + "." + name, true, [&](size_t p, int& kind, int&) {
                if (!layout::hit(exr, side, p)) return shows(kind, kBlack, black);
                if (std::isnan(v[p])) return shows(kind, kHatched, hatch(p, w));
                return expectedColour(layout::kSideMap, lo, hi, v[p]);
            });
            EXPECT_GT(k.black, 50);
            hatchedPanels += k.hatched > 0;
            ++panels;
        }
        const std::vector<float>& d = channel("diff." + name);
        const double m = robustMagnitude(d, hitAny);
        expectPicture("diff." + name, true, [&](size_t p, int& kind, int&) {
            if (!hitAny(p)) return shows(kind, kBlack, black);
            if (std::isnan(d[p])) return shows(kind, kHatched, hatch(p, w));
            return expectedColour(layout::kDiffMap, -m, m, d[p]);
        });
        ++panels;
    }
    EXPECT_EQ(panels, 3 * 14);
    EXPECT_GE(hatchedPanels, 2 * 6); // the tau channels (samples, eyeDist, volDist) of both sides
    // The luminance difference, the same way
    std::vector<float> luma(n);
    for (size_t p = 0; p < n; ++p) {
        luma[p] = 0.2126f * channel("diff.R")[p] + 0.7152f * channel("diff.G")[p] + 0.0722f * channel("diff.B")[p];
    }
    const double ml = robustMagnitude(luma, hitAny);
    expectPicture("diff.luminance", true, [&](size_t p, int& kind, int&) {
        if (!hitAny(p)) return shows(kind, kBlack, black);
        return expectedColour(layout::kDiffMap, -ml, ml, luma[p]);
    });
    // The signed RGB difference: each band's |d| / scale to its hue (sign and band), summed
    std::vector<float> bandMax(n);
    for (size_t p = 0; p < n; ++p) {
        bandMax[p] = std::max({std::abs(channel("diff.R")[p]), std::abs(channel("diff.G")[p]), std::abs(channel("diff.B")[p])});
    }
    const double scale = robustMagnitude(bandMax, hitAny);
    ASSERT_GT(scale, 0.0);
    expectPicture("diff.signedRGB", true, [&](size_t p, int& kind, int&) {
        double rgb[3] = {0, 0, 0};
        const char* bands[3] = {"diff.R", "diff.G", "diff.B"};
        for (int b = 0; b < 3; ++b) {
            const double d = channel(bands[b])[p] / scale;
            if (std::isnan(d)) return shows(kind, kBlack, black);
            for (int k = 0; k < 3; ++k) rgb[k] += d > 0 ? (k == b ? d : 0.0) : (k == b ? 0.0 : -d);
        }
        std::vector<int> e;
        for (double c : rgb) e.push_back(int(std::lround(std::min(c, 1.0) * 255.0)));
        kind = e == black ? kBlack : kValue;
        return e;
    });
    // The vector metrics (NaN black): the dot product of opacities over 0..1, the correlation
    // over -1..1
    for (auto [metric, map, lo] : {std::tuple{"vec.dot.opacity.index", layout::kSideMap, 0.0},
                                   std::tuple{"vec.corr.data.index", layout::kDiffMap, -1.0}}) {
        const std::vector<float>& v = channel(metric);
        expectPicture(metric, false, [&, map = map, lo = lo](size_t p, int& kind, int&) {
            if (std::isnan(v[p])) return shows(kind, kBlack, black);
            return expectedColour(map, lo, 1.0, v[p]);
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

TEST(OutputsReadBackThreads, MoreThreadsThanCoresGiveTheSameFiles)
{
    // --threads 1 against --threads 7 (this machine and CI have 2 cores): every file the same,
    // metrics.vdb grid by grid (its header has a random UUID) with --vdb-images, the vector
    // metrics included
    TempDir one, many;
    const std::string args = "compare " + kHipip + " --b splat --res 36x30 --view-dir 0.2,1,-0.4 "
                             "--threshold 0.1,0.5 --vector-metrics dot:opacity,corr:data:resample-short "
                             "--vdb-images -q";
    ASSERT_EQ(runTool(args + " --threads 1 -o " + one.path()).exitCode, 0);
    ASSERT_EQ(runTool(args + " --threads 7 -o " + many.path()).exitCode, 0);
    const Json s1 = Json::parse(readFile(one.file(layout::kSummary)));
    const Json s7 = Json::parse(readFile(many.file(layout::kSummary)));
    EXPECT_EQ(resultOf(s1), resultOf(s7));
    EXPECT_EQ(s1["options"]["threads"].get<int>(), 1);
    EXPECT_EQ(s7["options"]["threads"].get<int>(), 7);
    EXPECT_GT(s1["vectorMetrics"]["metrics"]["vec.dot.opacity.index"]["count"].get<int>(), 100);
    int compared = 0;
    for (const Json& f : s1["files"]) {
        const std::string name = f.get<std::string>();
        if (name == layout::kMetricsVdb || name == layout::kSummary) continue; // (compared above)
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
        ++compared;
    }
    EXPECT_GT(compared, 40); // compare.exr, report.html and the previews
    const auto grids = vdbc::test::gridNames(one.file(layout::kMetricsVdb));
    EXPECT_EQ(vdbc::test::gridNames(many.file(layout::kMetricsVdb)), grids);
    for (const std::string& g : grids) {
        EXPECT_EQ(vdbc::test::sameGrid(one.file(layout::kMetricsVdb), many.file(layout::kMetricsVdb), g), "");
    }
    for (const char* g : {"vec_corr_data_resample-short", "A_tau1_hits", "diff_tau0_hits", "B_tau0_volDist"}) {
        EXPECT_NE(std::find(grids.begin(), grids.end(), g), grids.end()) << g;
    }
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
