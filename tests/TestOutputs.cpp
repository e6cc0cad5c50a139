/// @file TestOutputs.cpp
/// @brief The outputs people open (issue 32): sRGB PNGs, colour maps and colour bars, robust
/// symmetric ranges, the signed RGB difference, plots; compare.exr's layout, half colour and
/// typed attributes (read back with OpenEXR, and with oiiotool when installed); metrics.vdb's
/// hit grids (class, metadata, transform, values; vdb_print when installed).

#include <vdbc/core/Exceptions.h>
#include <vdbc/io/ExrIO.h>
#include <vdbc/io/Figure.h>
#include <vdbc/io/GridIO.h>
#include <vdbc/io/Preview.h>
#include <vdbc/scene/CameraMatrices.h>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfMatrixAttribute.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <Imath/half.h>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include "support/Pictures.h"
#include "support/TempDir.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace {

using vdbc::ColorMap;
using vdbc::PixelState;
using vdbc::Rgb8Image;
using vdbc::test::pixel;
using vdbc::test::TempDir;

const float kNaN = std::numeric_limits<float>::quiet_NaN();

std::vector<int> rgb255(double r, double g, double b)
{
    return {int(std::lround(r * 255)), int(std::lround(g * 255)), int(std::lround(b * 255))};
}

/// The sRGB formula of IEC 61966-2-1, in double, written out here.
double srgbFormula(double v)
{
    return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
}

/// stdout of a shell command (empty if it cannot run).
std::string run(const std::string& cmd, int* status = nullptr)
{
    std::string out;
    FILE* p = popen((cmd + " 2>&1").c_str(), "r");
    if (!p) return out;
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    const int rc = pclose(p);
    if (status) *status = rc;
    return out;
}

bool haveTool(const char* name) { return std::system((std::string("command -v ") + name + " >/dev/null 2>&1").c_str()) == 0; }

// --------------------------------------------------------------------------------------------
// Pictures

TEST(Outputs, SrgbEncodingIsTheStandardsFormula)
{
    for (double v : {0.0, 0.001, 0.0031308, 0.004, 0.018, 0.2, 0.5, 0.73, 0.999, 1.0}) {
        EXPECT_NEAR(vdbc::srgbEncode(float(v)), srgbFormula(v), 2e-6) << v;
        EXPECT_EQ(int(vdbc::srgbByte(float(v))), int(std::lround(srgbFormula(v) * 255))) << v;
    }
    EXPECT_EQ(vdbc::srgbEncode(-1.0f), 0.0f);
    EXPECT_EQ(vdbc::srgbEncode(7.0f), 1.0f);
    EXPECT_EQ(vdbc::srgbEncode(kNaN), 0.0f);
    // A colour preview is the encoded premultiplied colour: linear 0.5 -> 188, 0.2 -> 124
    const std::vector<float> r = {0.5f}, g = {0.2f}, b = {0.0f};
    const Rgb8Image img = vdbc::colorPreview(r.data(), g.data(), b.data(), 1, 1);
    EXPECT_EQ(pixel(img, 0, 0), (std::vector<int>{188, 124, 0}));
}

TEST(Outputs, PngsCarryAnSrgbChunk)
{
    TempDir dir;
    Rgb8Image img;
    img.width = 2;
    img.height = 1;
    img.rgb = {1, 2, 3, 4, 5, 6};
    const std::string path = dir.path() + "/x.png";
    vdbc::writePng(path, img);
    bool srgb = false;
    const Rgb8Image back = vdbc::readPng(path, &srgb);
    EXPECT_TRUE(srgb);
    EXPECT_EQ(back.rgb, img.rgb);
}

TEST(Outputs, ColourMapsMatchTheirPublishedTables)
{
    uint8_t c[3];
    auto at = [&](ColorMap m, float u) {
        vdbc::colorMapLookup(m, u, c);
        return std::vector<int>{c[0], c[1], c[2]};
    };
    // magma (_magma_data entries 0, 128, 255)
    EXPECT_EQ(at(ColorMap::Magma, 0.0f), rgb255(0.001462, 0.000466, 0.013866));
    EXPECT_EQ(at(ColorMap::Magma, 128.0f / 255.0f), rgb255(0.716387, 0.214982, 0.475290));
    EXPECT_EQ(at(ColorMap::Magma, 1.0f), rgb255(0.987053, 0.991438, 0.749504));
    // rainbow: HSV hue 240 (1 - u) degrees, S = V = 1
    EXPECT_EQ(at(ColorMap::Rainbow, 0.0f), (std::vector<int>{0, 0, 255}));
    EXPECT_EQ(at(ColorMap::Rainbow, 0.125f), (std::vector<int>{0, 128, 255})); // hue 210
    EXPECT_EQ(at(ColorMap::Rainbow, 0.25f), (std::vector<int>{0, 255, 255}));
    EXPECT_EQ(at(ColorMap::Rainbow, 0.5f), (std::vector<int>{0, 255, 0}));
    EXPECT_EQ(at(ColorMap::Rainbow, 0.75f), (std::vector<int>{255, 255, 0}));
    EXPECT_EQ(at(ColorMap::Rainbow, 0.875f), (std::vector<int>{255, 128, 0})); // hue 30
    EXPECT_EQ(at(ColorMap::Rainbow, 1.0f), (std::vector<int>{255, 0, 0}));
    // names
    EXPECT_EQ(vdbc::parseColorMap("magma"), ColorMap::Magma);
    EXPECT_EQ(vdbc::parseColorMap("coolwarm"), ColorMap::CoolWarm);
    EXPECT_EQ(vdbc::parseColorMap("rainbow"), ColorMap::Rainbow);
    EXPECT_EQ(vdbc::parseColorMap("viridis"), ColorMap::Viridis);
    try {
        vdbc::parseColorMap("jet");
        FAIL() << "no throw";
    } catch (const vdbc::UsageError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("--colormap 'jet'"), std::string::npos) << m;
        EXPECT_NE(m.find("viridis, magma, coolwarm or rainbow"), std::string::npos) << m;
    }
}

TEST(Outputs, MappedPixelsAreTheirValuesThroughTheMap)
{
    // Values at viridis's table entries 0, 8, 128, 255 over [0, 255]; a NaN (not reached:
    // hatched) and a missed ray (black)
    const std::vector<float> v = {0.f, 8.f, 128.f, 255.f, kNaN, 3.f};
    const std::vector<PixelState> s = {PixelState::Value, PixelState::Value, PixelState::Value,
                                       PixelState::Value, PixelState::NotReached, PixelState::NoVolume};
    const vdbc::ScalarRange range{0.0, 255.0, "test"};
    const Rgb8Image img = vdbc::mapScalar(v.data(), s.data(), 6, 1, range, ColorMap::Viridis);
    EXPECT_EQ(pixel(img, 0, 0), rgb255(0.267004, 0.004874, 0.329415));
    EXPECT_EQ(pixel(img, 1, 0), rgb255(0.277018, 0.050344, 0.375715));
    EXPECT_EQ(pixel(img, 2, 0), rgb255(0.127568, 0.566949, 0.550556));
    EXPECT_EQ(pixel(img, 3, 0), rgb255(0.993248, 0.906157, 0.143936));
    const uint8_t* hatch = vdbc::hatchColour(4, 0);
    EXPECT_EQ(pixel(img, 4, 0), (std::vector<int>{hatch[0], hatch[1], hatch[2]}));
    EXPECT_EQ(pixel(img, 5, 0), (std::vector<int>{0, 0, 0}));
    // The hatch alternates, and neither grey is a colour of viridis's ends
    EXPECT_NE(vdbc::hatchColour(0, 0), vdbc::hatchColour(3, 0));
}

TEST(Outputs, SymmetricRangeIsThe99thPercentileOfMagnitudes)
{
    // |d| = 1..100, alternating signs: nearest rank ceil(0.99 * 100) = 99 -> 99
    std::vector<float> d;
    for (int i = 1; i <= 100; ++i) d.push_back(i % 2 ? float(i) : -float(i));
    d.push_back(kNaN);   // left out
    d.push_back(1e6f);   // not a Value pixel: left out
    std::vector<PixelState> s(d.size(), PixelState::Value);
    s.back() = PixelState::NotReached;
    const vdbc::ScalarRange r = vdbc::symmetricRobustRange(d.data(), s.data(), d.size());
    EXPECT_EQ(r.lo, -99.0);
    EXPECT_EQ(r.hi, 99.0);
    EXPECT_NE(r.rule.find("99th percentile of |d|"), std::string::npos) << r.rule;
    // 50 values: rank ceil(49.5) = 50, the largest
    std::vector<float> e;
    for (int i = 1; i <= 50; ++i) e.push_back(-float(i));
    EXPECT_EQ(vdbc::symmetricRobustRange(e.data(), nullptr, e.size()).hi, 50.0);
    // and the 90th percentile of 1..50: rank 45
    EXPECT_EQ(vdbc::symmetricRobustRange(e.data(), nullptr, e.size(), 90.0).hi, 45.0);
    // One outlier among zeros: the percentile is 0, so the range is max |d|
    std::vector<float> z(1000, 0.0f);
    z[17] = -5.0f;
    const vdbc::ScalarRange r2 = vdbc::symmetricRobustRange(z.data(), nullptr, z.size());
    EXPECT_EQ(r2.lo, -5.0);
    EXPECT_EQ(r2.hi, 5.0);
}

TEST(Outputs, ColourBarPanelHoldsThePictureTheBarAndItsLabels)
{
    const int w = 40, h = 30;
    std::vector<float> v(size_t(w * h));
    for (int i = 0; i < w * h; ++i) v[size_t(i)] = float(i % w) - 20.0f; // -20..19
    const vdbc::ScalarRange range = vdbc::symmetricRobustRange(v.data(), nullptr, v.size());
    const Rgb8Image picture = vdbc::mapScalar(v.data(), nullptr, w, h, range, ColorMap::CoolWarm);
    vdbc::ColorBar bar;
    bar.title = "B - A  tau0.volDist";
    bar.unit = "world units";
    bar.range = range;
    bar.map = ColorMap::CoolWarm;
    bar.notReached = true;
    const Rgb8Image panel = vdbc::withColorBar(picture, bar);
    // The picture, pixel for pixel
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            ASSERT_EQ(pixel(panel, vdbc::kPanelMargin + x, vdbc::kTitleHeight + y), pixel(picture, x, y));
    // The bar: top = the map at 1, bottom = at 0, middle row = at 0.5 (near-white 221)
    const int barX = vdbc::kPanelMargin + w + vdbc::kBarGap;
    const int barH = std::max(h, vdbc::kMinBarHeight);
    uint8_t c[3];
    vdbc::colorMapLookup(ColorMap::CoolWarm, 1.0f, c);
    EXPECT_EQ(pixel(panel, barX + 3, vdbc::kTitleHeight), (std::vector<int>{c[0], c[1], c[2]}));
    vdbc::colorMapLookup(ColorMap::CoolWarm, 0.0f, c);
    EXPECT_EQ(pixel(panel, barX + 3, vdbc::kTitleHeight + barH - 1), (std::vector<int>{c[0], c[1], c[2]}));
    // Labels: dark text right of the bar at its top and bottom rows, and in the title row
    auto darkIn = [&](int x0, int y0, int x1, int y1) {
        int n = 0;
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1 && x < panel.width; ++x)
                if (pixel(panel, x, y)[0] < 100) ++n;
        return n;
    };
    const int tx = barX + vdbc::kBarWidth + 2;
    EXPECT_GT(darkIn(tx, vdbc::kTitleHeight, panel.width, vdbc::kTitleHeight + 14), 10);
    EXPECT_GT(darkIn(tx, vdbc::kTitleHeight + barH - 14, panel.width, vdbc::kTitleHeight + barH), 10);
    EXPECT_GT(darkIn(0, 0, panel.width, vdbc::kTitleHeight), 10);
    // The max label is wider than the bar alone: the panel reaches past it
    EXPECT_GT(panel.width, tx + vdbc::textWidth("19", vdbc::kTextPx));
    // The legend's hatch swatch under the picture
    const int legendY = vdbc::kTitleHeight + barH + 4;
    const uint8_t* hc = vdbc::hatchColour(1, 1);
    EXPECT_EQ(pixel(panel, vdbc::kPanelMargin + 1, legendY + 1), (std::vector<int>{hc[0], hc[1], hc[2]}));
}

TEST(Outputs, SignedRgbDifferenceIsBandHueAndMagnitude)
{
    const std::vector<float> dr = {0.5f, -0.5f, 0.0f, 0.2f, kNaN};
    const std::vector<float> dg = {0.0f, 0.0f, -1.0f, -0.2f, 0.0f};
    const std::vector<float> db = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
    const Rgb8Image img = vdbc::signedRgbDifference(dr.data(), dg.data(), db.data(), 5, 1, 1.0);
    EXPECT_EQ(pixel(img, 0, 0), (std::vector<int>{128, 0, 0}));     // +R: red
    EXPECT_EQ(pixel(img, 1, 0), (std::vector<int>{0, 128, 128}));   // -R: cyan
    EXPECT_EQ(pixel(img, 2, 0), (std::vector<int>{255, 0, 255}));   // -G: magenta
    EXPECT_EQ(pixel(img, 3, 0), (std::vector<int>{102, 0, 51}));     // 0.2 red + 0.2 magenta
    EXPECT_EQ(pixel(img, 4, 0), (std::vector<int>{0, 0, 0}));        // NaN
}

TEST(Outputs, HistogramCountsEveryFiniteValueOnce)
{
    const std::vector<float> v = {0.0f, 0.1f, 0.26f, 0.5f, 0.99f, 1.0f, 7.0f, -3.0f, kNaN};
    std::vector<size_t> counts;
    const Rgb8Image img =
        vdbc::histogramPlot(v.data(), v.size(), vdbc::ScalarRange{0.0, 1.0, ""}, 4, "h", "", &counts);
    // bins [0,.25) [.25,.5) [.5,.75) [.75,1]; -3 -> first, 1.0 and 7 -> last
    EXPECT_EQ(counts, (std::vector<size_t>{3, 1, 1, 3}));
    EXPECT_GT(img.width, 0);
}

TEST(Outputs, HeightFieldShadesAFlatFieldUniformly)
{
    const int w = 8, h = 6;
    std::vector<float> v(size_t(w * h), 2.0f);
    v[0] = kNaN; // a hole
    const Rgb8Image img = vdbc::heightField(v.data(), w, h, vdbc::ScalarRange{0.0, 4.0, ""},
                                            ColorMap::Viridis, 16);
    // Flat (z = half the relief everywhere): normal (0, 0, 1), shade 0.35 + 0.65 * 0.7071
    uint8_t c[3];
    vdbc::colorMapLookup(ColorMap::Viridis, 0.5f, c);
    const double shade = 0.35 + 0.65 * 0.7071;
    const std::vector<int> expected = {int(std::lround(c[0] * shade)), int(std::lround(c[1] * shade)),
                                       int(std::lround(c[2] * shade))};
    // Pixel (4, 3): screen row top + round(0.6 * 3) - 8 .. + 1
    const int top = 16 + 2;
    const int base = top + int(std::lround(0.6 * 3));
    EXPECT_EQ(pixel(img, 4, base - 8), expected);
    EXPECT_EQ(pixel(img, 4, base), expected);
    EXPECT_EQ(pixel(img, 0, top - 8), (std::vector<int>{255, 255, 255})); // the hole
}

// --------------------------------------------------------------------------------------------
// EXR

vdbc::Image compareImage(int w, int h)
{
    vdbc::Image img;
    img.width = w;
    img.height = h;
    for (const char* side : {"A", "B"}) {
        for (const char* n : {"R", "G", "B", "A", "tau0.volDist"}) {
            float* p = img.addChannel(std::string(side) + "." + n);
            for (size_t i = 0; i < img.pixelCount(); ++i) p[i] = float(i + 1) / 3.0f + 0.01f + (side[0] == 'B');
        }
    }
    float* d = img.addChannel("diff.R");
    for (size_t i = 0; i < img.pixelCount(); ++i) d[i] = 1e-5f / 3.0f * float(i + 1);
    return img;
}

TEST(Outputs, CompareExrHasTopLevelRgbaInHalfAndMetricsInFloat)
{
    TempDir dir;
    vdbc::Image img = compareImage(4, 3);
    const std::vector<vdbc::Channel> top = vdbc::topLevelRgba(img, "B");
    vdbc::ExrOptions options;
    options.halfChannels = vdbc::defaultHalfChannels(vdbc::channelNames(img, top));
    const std::string path = dir.path() + "/compare.exr";
    vdbc::writeExrFile(path, img, options, top);

    Imf::InputFile in(path.c_str());
    const Imf::ChannelList& ch = in.header().channels();
    for (const char* n : {"R", "G", "B", "A", "A.R", "A.A", "B.R", "B.G", "B.B", "B.A"}) {
        ASSERT_NE(ch.findChannel(n), nullptr) << n;
        EXPECT_EQ(ch.findChannel(n)->type, Imf::HALF) << n;
    }
    for (const char* n : {"A.tau0.volDist", "B.tau0.volDist", "diff.R"}) {
        ASSERT_NE(ch.findChannel(n), nullptr) << n;
        EXPECT_EQ(ch.findChannel(n)->type, Imf::FLOAT) << n;
    }
    const vdbc::Image back = vdbc::readExr(path);
    const vdbc::Image orig = compareImage(4, 3);
    for (size_t i = 0; i < orig.pixelCount(); ++i) {
        // Colour rounded to the nearest half; top-level R is B.R
        const float bR = orig.find("B.R")->data[i];
        EXPECT_EQ(back.find("R")->data[i], float(half(bR))) << i;
        EXPECT_EQ(back.find("B.R")->data[i], float(half(bR))) << i;
        EXPECT_NE(float(half(bR)), bR) << i; // (so the test sees the rounding)
        // Metrics and differences exact
        EXPECT_EQ(back.find("B.tau0.volDist")->data[i], orig.find("B.tau0.volDist")->data[i]);
        EXPECT_EQ(back.find("diff.R")->data[i], orig.find("diff.R")->data[i]);
    }
    // --exr-float: everything FLOAT
    options.halfChannels.clear();
    vdbc::writeExrFile(path, img, options, top);
    Imf::InputFile in2(path.c_str());
    EXPECT_EQ(in2.header().channels().findChannel("R")->type, Imf::FLOAT);
    EXPECT_THROW(vdbc::writeExrFile(path, img, options, {vdbc::Channel{"A.R", std::vector<float>(12)}}),
                 std::invalid_argument); // a name used twice
    EXPECT_THROW(vdbc::topLevelRgba(img, "C"), std::invalid_argument);
}

TEST(Outputs, ExrAttributesAreTyped)
{
    TempDir dir;
    vdbc::Image img = compareImage(2, 2);
    vdbc::ExrOptions options;
    Imath::M44f m;
    m[3][0] = 5.0f;
    options.attributes = {{"software", std::string("vdb_compare 1.2")},
                          {"comments", std::string("vdb_compare compare a.vdb")},
                          {"worldToCamera", m},
                          {"vdbc.tau0", 0.25f},
                          {"vdbc.width", 2}};
    const std::string path = dir.path() + "/t.exr";
    vdbc::writeExrFile(path, img, options);
    Imf::InputFile in(path.c_str());
    const Imf::Header& hd = in.header();
    ASSERT_NE(hd.findTypedAttribute<Imf::StringAttribute>("software"), nullptr);
    EXPECT_EQ(hd.findTypedAttribute<Imf::StringAttribute>("software")->value(), "vdb_compare 1.2");
    EXPECT_EQ(hd.findTypedAttribute<Imf::StringAttribute>("comments")->value(), "vdb_compare compare a.vdb");
    ASSERT_NE(hd.findTypedAttribute<Imf::M44fAttribute>("worldToCamera"), nullptr);
    EXPECT_EQ(hd.findTypedAttribute<Imf::M44fAttribute>("worldToCamera")->value()[3][0], 5.0f);
    ASSERT_NE(hd.findTypedAttribute<Imf::FloatAttribute>("vdbc.tau0"), nullptr);
    EXPECT_EQ(hd.findTypedAttribute<Imf::FloatAttribute>("vdbc.tau0")->value(), 0.25f);
    ASSERT_NE(hd.findTypedAttribute<Imf::IntAttribute>("vdbc.width"), nullptr);
    EXPECT_EQ(hd.findTypedAttribute<Imf::IntAttribute>("vdbc.width")->value(), 2);
    // Reserved and repeated names are refused, naming the file
    options.attributes = {{"compression", 1}};
    EXPECT_THROW(vdbc::writeExrFile(path, img, options), vdbc::OutputError);
    options.attributes = {{"x", 1}, {"x", 2.0f}};
    EXPECT_THROW(vdbc::writeExrFile(path, img, options), vdbc::OutputError);
}

/// NDC of world point @a p through @a m (row vector, homogeneous divide).
Imath::V3d ndc(const Imath::M44d& m, const vdbc::Vec3d& p)
{
    Imath::V3d out;
    m.multVecMatrix(Imath::V3d(p[0], p[1], p[2]), out);
    return out;
}

TEST(Outputs, WorldToNdcSendsEveryPixelsRayToItsCentre)
{
    for (vdbc::Projection proj : {vdbc::Projection::Orthographic, vdbc::Projection::Perspective}) {
        vdbc::CameraSpec spec;
        spec.projection = proj;
        spec.width = 64;
        spec.height = 48;
        spec.viewDir = vdbc::Vec3d(1.0, 0.6, -0.8);
        const vdbc::Camera cam = vdbc::makeCamera(spec, vdbc::Vec3d(-1, -2, -3), vdbc::Vec3d(4, 5, 6));
        const Imath::M44d toNdc = vdbc::worldToNDCMatrix(cam);
        const Imath::M44d toCam = vdbc::worldToCameraMatrix(cam);
        for (auto [x, y] : {std::pair{0, 0}, std::pair{63, 47}, std::pair{20, 31}}) {
            const vdbc::WsRay ray = cam.ray(x, y);
            for (double t : {0.5, 3.0, 10.0}) {
                const Imath::V3d q = ndc(toNdc, ray(t));
                EXPECT_NEAR(q.x, (x + 0.5) / 64.0, 1e-9) << int(proj) << " " << x << "," << y << " t " << t;
                EXPECT_NEAR(q.y, (y + 0.5) / 48.0, 1e-9) << int(proj) << " " << x << "," << y << " t " << t;
            }
            // Camera space: the eye at the origin, +z along the view
            Imath::V3d e;
            toCam.multVecMatrix(Imath::V3d(cam.eye()[0], cam.eye()[1], cam.eye()[2]), e);
            EXPECT_NEAR(e.length(), 0.0, 1e-9);
            const vdbc::Vec3d f = cam.eye() + cam.forward() * 2.0;
            toCam.multVecMatrix(Imath::V3d(f[0], f[1], f[2]), e);
            EXPECT_NEAR(e.z, 2.0, 1e-9);
            EXPECT_NEAR(e.x, 0.0, 1e-9);
        }
    }
}

TEST(Outputs, OiiotoolReadsTheTopLevelImageAndTheAttributes)
{
    if (!haveTool("oiiotool")) GTEST_SKIP() << "oiiotool not installed (Debian openimageio-tools; tools/bootstrap.sh installs it)";
    TempDir dir;
    vdbc::Image img = compareImage(4, 3);
    const std::vector<vdbc::Channel> top = vdbc::topLevelRgba(img, "B");
    vdbc::ExrOptions options;
    options.halfChannels = vdbc::defaultHalfChannels(vdbc::channelNames(img, top));
    options.attributes = {{"software", std::string("vdb_compare test")}, {"vdbc.tau0", 0.25f}};
    const std::string path = dir.path() + "/compare.exr";
    vdbc::writeExrFile(path, img, options, top);
    int status = 0;
    const std::string info = run("oiiotool --info -v " + path, &status);
    EXPECT_EQ(status, 0) << info;
    EXPECT_NE(info.find("vdb_compare test"), std::string::npos) << info;
    EXPECT_NE(info.find("vdbc.tau0: 0.25"), std::string::npos) << info;
    EXPECT_NE(info.find("channel list: R (half), G (half), B (half), A (half), A.R (half)"), std::string::npos) << info; // top level first
    const std::string outPath = dir.path() + "/rgba.exr";
    const std::string msg = run("oiiotool " + path + " --ch R,G,B,A -o " + outPath, &status);
    ASSERT_EQ(status, 0) << msg;
    EXPECT_EQ(msg.find("Unknown channel"), std::string::npos) << msg;
    const vdbc::Image rgba = vdbc::readExr(outPath);
    ASSERT_EQ(rgba.channels.size(), 4u);
    const vdbc::Image orig = compareImage(4, 3);
    for (size_t i = 0; i < orig.pixelCount(); ++i) {
        EXPECT_EQ(rgba.find("R")->data[i], float(half(orig.find("B.R")->data[i])));
    }
}

// --------------------------------------------------------------------------------------------
// metrics.vdb

// The bytes of a .vdb file but for its header's random UUID (bytes 21..56: after the magic
// number, the three version numbers and the grid-offsets flag)
std::string vdbBytesButUuid(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_GT(bytes.size(), 57u) << path;
    if (bytes.size() > 57) bytes.erase(21, 36);
    return bytes;
}

TEST(Outputs, VdbWriteEncodingLeavesInParallelGivesIoFilesBytes)
{
    openvdb::initialize();
    TempDir dir;
    using openvdb::Coord;
    // 12,000 leaves (more than one chunk of LeafBufferWriter.h) of every kind io::File's mask
    // compression tells apart: all active, part active with inactive values at the background,
    // at one other value, at two others; inactive leaves; a tile; a half-float copy; a fog
    // volume; a mask grid; an empty grid; two grids sharing one tree (an instance); a lazy grid
    auto sparse = openvdb::FloatGrid::create(0.5f);
    sparse->setName("sparse");
    sparse->setTransform(openvdb::math::Transform::createLinearTransform(0.25));
    auto acc = sparse->getAccessor();
    for (int n = 0; n < 12000; ++n) {
        const Coord o(8 * (n % 40), 8 * ((n / 40) % 30), 8 * (n / 1200));
        switch (n % 5) {
        case 0: // all active, values vary
            for (int i = 0; i < 512; ++i) acc.setValueOn(o + Coord(i & 7, (i >> 3) & 7, i >> 6), float(n + i) * 1e-3f);
            break;
        case 1: // one active voxel, the rest at the background
            acc.setValueOn(o + Coord(1, 2, 3), float(n));
            break;
        case 2: // one active voxel, the rest inactive at -0.5
            for (int i = 0; i < 512; ++i) acc.setValueOff(o + Coord(i & 7, (i >> 3) & 7, i >> 6), -0.5f);
            acc.setValueOn(o + Coord(7, 7, 7), 2.0f);
            break;
        case 3: // inactive values at two values
            for (int i = 0; i < 512; ++i) acc.setValueOff(o + Coord(i & 7, (i >> 3) & 7, i >> 6), i % 2 ? 3.0f : 4.0f);
            acc.setValueOn(o, 1.0f);
            break;
        default: // inactive values of many values
            for (int i = 0; i < 512; ++i) acc.setValueOff(o + Coord(i & 7, (i >> 3) & 7, i >> 6), float(i));
        }
    }
    sparse->tree().addTile(2, Coord(4096, 0, 0), 7.0f, true);
    sparse->insertMeta("note", openvdb::StringMetadata("hand-made"));
    auto half = openvdb::gridPtrCast<openvdb::FloatGrid>(sparse->deepCopyGrid());
    half->setName("half");
    half->setSaveFloatAsHalf(true);
    auto fog = openvdb::gridPtrCast<openvdb::FloatGrid>(sparse->deepCopyGrid());
    fog->setName("fog");
    fog->setGridClass(openvdb::GRID_FOG_VOLUME);
    auto instance = openvdb::gridPtrCast<openvdb::FloatGrid>(sparse->copyGrid());
    instance->setName("instance");
    auto mask = openvdb::MaskGrid::create();
    mask->setName("mask");
    mask->topologyUnion(*sparse);
    auto empty = openvdb::FloatGrid::create(1.0f);
    empty->setName("empty");
    vdbc::Channel ch;
    ch.name = "A.tau0.volDist";
    ch.data.resize(300 * 200);
    for (size_t i = 0; i < ch.data.size(); ++i) ch.data[i] = float(i % 977) * 0.25f;
    std::vector<uint8_t> m(ch.data.size());
    for (size_t i = 0; i < m.size(); ++i) m[i] = uint8_t(i % 7 != 0);
    const openvdb::GridPtrVec grids = {sparse, half, fog, instance, mask, empty,
                                       vdbc::lazyImageGrid(ch, 300, 200, std::make_shared<const std::vector<uint8_t>>(m))};
    openvdb::MetaMap fileMeta;
    fileMeta.insertMeta("vdbc_command", openvdb::StringMetadata("test"));

    const std::string parallel = dir.path() + "/parallel.vdb", serial = dir.path() + "/serial.vdb";
    vdbc::writeVdb(parallel, grids, fileMeta, vdbc::LeafBuffers::Parallel);
    vdbc::writeVdb(serial, grids, fileMeta, vdbc::LeafBuffers::Serial);
    const std::string p = vdbBytesButUuid(parallel), s = vdbBytesButUuid(serial);
    EXPECT_GT(s.size(), size_t(12000) * 64);
    EXPECT_TRUE(p == s) << "the files differ (" << p.size() << " and " << s.size() << " bytes)";

    // And what was written is the grids: values and the instance read back
    openvdb::io::File file(parallel);
    file.open();
    auto back = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("sparse"));
    auto inst = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("instance"));
    ASSERT_TRUE(back && inst);
    EXPECT_EQ(back->activeVoxelCount(), sparse->activeVoxelCount());
    EXPECT_EQ(back->tree().leafCount(), sparse->tree().leafCount());
    EXPECT_EQ(back->tree().getValue(Coord(8 * 2, 0, 0) + Coord(7, 7, 7)), 2.0f);
    EXPECT_EQ(back->tree().getValue(Coord(8 * 4, 0, 0) + Coord(3, 0, 0)), 3.0f);
    EXPECT_EQ(inst->activeVoxelCount(), sparse->activeVoxelCount());
    file.close();
}

TEST(Outputs, HitGridsSayWhatTheyAre)
{
    openvdb::initialize();
    TempDir dir;
    using openvdb::Coord;
    const std::vector<Coord> a = {Coord(1, 2, 3), Coord(1, 2, 3), Coord(4, 5, 6), Coord(9, 9, 9)};
    const std::vector<Coord> b = {Coord(4, 5, 6), Coord(7, 7, 7), Coord(9, 9, 9)};
    auto tA = openvdb::math::Transform::createLinearTransform(0.5);
    tA->postTranslate(openvdb::Vec3d(1, 2, 3));
    openvdb::GridPtrVec grids = {vdbc::lazyHitGrid(a, *tA, {"A", 0, 0.11}),
                                 vdbc::lazyHitGrid(b, *tA, {"B", 0, 0.11}),
                                 vdbc::lazyHitDiffGrid(a, *tA, b, *tA, 0, 0.11)};
    const std::string path = dir.path() + "/metrics.vdb";
    vdbc::writeVdb(path, grids, openvdb::MetaMap());

    openvdb::io::File file(path);
    file.open();
    auto gA = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("A_tau0_hits"));
    auto gB = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("B_tau0_hits"));
    auto gD = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("diff_tau0_hits"));
    ASSERT_TRUE(gA && gB && gD);
    EXPECT_EQ(gA->getGridClass(), openvdb::GRID_FOG_VOLUME);
    EXPECT_EQ(gD->getGridClass(), openvdb::GRID_UNKNOWN);
    EXPECT_EQ(gA->metaValue<std::string>("vdbc_side"), "A");
    EXPECT_EQ(gB->metaValue<std::string>("vdbc_side"), "B");
    EXPECT_EQ(gD->metaValue<std::string>("vdbc_side"), "B-A");
    EXPECT_EQ(gA->metaValue<std::string>("vdbc_metric"), "tau0.hits");
    EXPECT_EQ(gA->metaValue<float>("vdbc_threshold"), 0.11f);
    EXPECT_EQ(gA->metaValue<int32_t>("vdbc_threshold_index"), 0);
    EXPECT_EQ(gA->metaValue<std::string>("vdbc_unit"), "rays");
    EXPECT_EQ(gA->transform(), *tA);
    EXPECT_EQ(gD->transform(), *tA);
    // Counts: A 2 at (1,2,3); diff B - A: (1,2,3) -2, (7,7,7) +1, equal counts inactive
    EXPECT_EQ(gA->tree().getValue(Coord(1, 2, 3)), 2.0f);
    EXPECT_EQ(gA->activeVoxelCount(), 3u);
    EXPECT_EQ(gD->activeVoxelCount(), 2u);
    EXPECT_EQ(gD->tree().getValue(Coord(1, 2, 3)), -2.0f);
    EXPECT_EQ(gD->tree().getValue(Coord(7, 7, 7)), 1.0f);
    EXPECT_FALSE(gD->tree().isValueOn(Coord(4, 5, 6)));
    EXPECT_FALSE(gD->tree().isValueOn(Coord(9, 9, 9)));
    file.close();
}

TEST(Outputs, HitDiffMapsTheOtherSidesVoxelsThroughWorldSpace)
{
    openvdb::initialize();
    TempDir dir;
    using openvdb::Coord;
    // B's voxels are twice as large: B (2,2,2) is world (2,2,2) = A (4,4,4); B (3,0,0) = A (6,0,0)
    auto tA = openvdb::math::Transform::createLinearTransform(0.5);
    auto tB = openvdb::math::Transform::createLinearTransform(1.0);
    const std::vector<Coord> a = {Coord(4, 4, 4)};
    const std::vector<Coord> b = {Coord(2, 2, 2), Coord(3, 0, 0)};
    const std::string path = dir.path() + "/d.vdb";
    vdbc::writeVdb(path, {vdbc::lazyHitDiffGrid(a, *tA, b, *tB, 1, 0.5)}, openvdb::MetaMap());
    openvdb::io::File file(path);
    file.open();
    auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("diff_tau1_hits"));
    ASSERT_TRUE(g);
    EXPECT_EQ(g->activeVoxelCount(), 1u);
    EXPECT_EQ(g->tree().getValue(Coord(6, 0, 0)), 1.0f);
    EXPECT_FALSE(g->tree().isValueOn(Coord(4, 4, 4)));
    EXPECT_EQ(g->metaValue<int32_t>("vdbc_threshold_index"), 1);
    EXPECT_EQ(g->transform(), *tA);
}

TEST(Outputs, VdbPrintExplainsTheHitGrids)
{
    if (!haveTool("vdb_print")) GTEST_SKIP() << "vdb_print not installed (Debian libopenvdb-tools; tools/bootstrap.sh installs it)";
    openvdb::initialize();
    TempDir dir;
    const std::vector<openvdb::Coord> a = {openvdb::Coord(1, 2, 3)};
    auto t = openvdb::math::Transform::createLinearTransform(0.5);
    const std::string path = dir.path() + "/metrics.vdb";
    vdbc::writeVdb(path, {vdbc::lazyHitGrid(a, *t, {"A", 0, 0.11})}, openvdb::MetaMap());
    int status = 0;
    const std::string out = run("vdb_print -l " + path, &status);
    EXPECT_EQ(status, 0) << out;
    EXPECT_NE(out.find("A_tau0_hits"), std::string::npos) << out;
    EXPECT_NE(out.find("fog volume"), std::string::npos) << out;
    EXPECT_NE(out.find("vdbc_side: A"), std::string::npos) << out;
    EXPECT_NE(out.find("vdbc_metric: tau0.hits"), std::string::npos) << out;
    EXPECT_NE(out.find("vdbc_description"), std::string::npos) << out;
}

} // namespace
