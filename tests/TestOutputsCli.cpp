/// @file TestOutputsCli.cpp
/// @brief The outputs of a whole `vdb_compare compare` run (issue 32), checked against the run's
/// own EXR channels: compare.exr's layout, types and attributes, metrics.vdb's hit grids
/// against the EXR's tau0.reached counts, the previews' pixels against their channels through
/// the colour map, the options' errors and files.

#include "support/Pictures.h"
#include "support/Run.h"
#include "support/TempDir.h"

#include <vdbc/io/ExrIO.h>
#include <vdbc/io/Figure.h>
#include <vdbc/io/Preview.h>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfMatrixAttribute.h>
#include <OpenEXR/ImfStringAttribute.h>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using vdbc::test::mapped;
using vdbc::test::panelPixel;
using vdbc::test::pixel;
using vdbc::test::runTool;
using vdbc::test::TempDir;

const std::string kHipip = "volumes/hipip_ironProt_64x64x64_uint8.nhdr";
const std::string kArgs = "compare " + kHipip + " --a regular:step=0.5 --b cellface --res 40x32 "
                          "--view-dir 1,0.6,-0.8 -q";

std::string readText(const std::string& path)
{
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

/// Every finite value of @a values (w x h) is drawn in @a panel's picture as @a map at u(value).
template <class U>
void expectMapped(const vdbc::Rgb8Image& panel, const std::vector<float>& values, int w, int h,
                  vdbc::ColorMap map, U u)
{
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            const float v = values[size_t(y * w + x)];
            if (!std::isfinite(v)) continue;
            ASSERT_EQ(panelPixel(panel, x, y), mapped(map, u(v)))
                << x << "," << y;
        }
    }
}

double sumOfGrid(const std::string& path, const std::string& name, std::string* cls = nullptr)
{
    openvdb::initialize();
    openvdb::io::File file(path);
    file.open();
    auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid(name));
    file.close();
    if (!g) return std::nan("");
    if (cls) *cls = openvdb::GridBase::gridClassToString(g->getGridClass());
    double sum = 0;
    for (auto it = g->cbeginValueOn(); it; ++it) sum += *it;
    return sum;
}

TEST(OutputsCli, CompareExrLayoutTypesAndAttributes)
{
    TempDir dir;
    const auto r = runTool(kArgs + " -o " + dir.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const std::string path = dir.path() + "/compare.exr";
    Imf::InputFile in(path.c_str());
    const Imf::Header& h = in.header();
    for (const char* n : {"R", "G", "B", "A", "A.R", "B.A"}) {
        ASSERT_NE(h.channels().findChannel(n), nullptr) << n;
        EXPECT_EQ(h.channels().findChannel(n)->type, Imf::HALF) << n;
    }
    for (const char* n : {"A.tau0.volDist", "B.nSamples", "diff.R", "diff.tau0.volDist"}) {
        ASSERT_NE(h.channels().findChannel(n), nullptr) << n;
        EXPECT_EQ(h.channels().findChannel(n)->type, Imf::FLOAT) << n;
    }
    const vdbc::Image img = vdbc::readExr(path);
    for (const char* n : {"R", "G", "B", "A"}) {
        const auto& top = img.find(n)->data;
        const auto& b = img.find(std::string("B.") + n)->data; // the candidate side
        ASSERT_EQ(top.size(), b.size());
        EXPECT_EQ(std::memcmp(top.data(), b.data(), top.size() * sizeof(float)), 0) << n;
    }
    const auto* software = h.findTypedAttribute<Imf::StringAttribute>("software");
    ASSERT_NE(software, nullptr);
    EXPECT_EQ(software->value().rfind("vdb_compare ", 0), 0u);
    const auto* comments = h.findTypedAttribute<Imf::StringAttribute>("comments");
    ASSERT_NE(comments, nullptr);
    EXPECT_NE(comments->value().find("compare " + kHipip + " --a regular:step=0.5 --b cellface"),
              std::string::npos) << comments->value();
    EXPECT_NE(h.findTypedAttribute<Imf::M44fAttribute>("worldToCamera"), nullptr);
    EXPECT_NE(h.findTypedAttribute<Imf::M44fAttribute>("worldToNDC"), nullptr);
    ASSERT_NE(h.findTypedAttribute<Imf::FloatAttribute>("vdbc.tau0"), nullptr);
    EXPECT_EQ(h.findTypedAttribute<Imf::FloatAttribute>("vdbc.tau0")->value(), 0.11f);
    ASSERT_NE(h.findTypedAttribute<Imf::FloatAttribute>("vdbc.stopOpacity"), nullptr);
    EXPECT_EQ(h.findTypedAttribute<Imf::FloatAttribute>("vdbc.stopOpacity")->value(), 0.99f);
    ASSERT_NE(h.findTypedAttribute<Imf::IntAttribute>("vdbc.width"), nullptr);
    EXPECT_EQ(h.findTypedAttribute<Imf::IntAttribute>("vdbc.width")->value(), 40);
    ASSERT_NE(h.findTypedAttribute<Imf::IntAttribute>("vdbc.height"), nullptr);
    EXPECT_EQ(h.findTypedAttribute<Imf::IntAttribute>("vdbc.height")->value(), 32);
    EXPECT_NE(h.findTypedAttribute<Imf::FloatAttribute>("vdbc.rangeHi"), nullptr);
    EXPECT_NE(h.findTypedAttribute<Imf::StringAttribute>("vdbc.A.spec"), nullptr);

    // --exr-float: colour in float; the metrics the same bits
    TempDir f;
    ASSERT_EQ(runTool(kArgs + " --exr-float -o " + f.path()).exitCode, 0);
    Imf::InputFile inF((f.path() + "/compare.exr").c_str());
    EXPECT_EQ(inF.header().channels().findChannel("R")->type, Imf::FLOAT);
    const vdbc::Image imgF = vdbc::readExr(f.path() + "/compare.exr"); // (kept: fv refers into it)
    const auto& fv = imgF.find("A.tau0.volDist")->data;
    const auto& hv = img.find("A.tau0.volDist")->data;
    ASSERT_EQ(fv.size(), hv.size());
    EXPECT_EQ(std::memcmp(fv.data(), hv.data(), fv.size() * sizeof(float)), 0);
}

TEST(OutputsCli, MetricsVdbHoldsTheHitGridsOfTheEXRsRays)
{
    TempDir dir;
    ASSERT_EQ(runTool(kArgs + " -o " + dir.path()).exitCode, 0);
    const vdbc::Image img = vdbc::readExr(dir.path() + "/compare.exr");
    // One voxel per ray that reached tau0: the grids' counts sum to the EXR's reached pixels
    double reachedA = 0, reachedB = 0;
    for (float v : img.find("A.tau0.reached")->data) reachedA += v;
    for (float v : img.find("B.tau0.reached")->data) reachedB += v;
    ASSERT_GT(reachedA, 0);
    const std::string vdb = dir.path() + "/metrics.vdb";
    std::string cls;
    EXPECT_EQ(sumOfGrid(vdb, "A_tau0_hits", &cls), reachedA);
    EXPECT_EQ(cls, "fog volume");
    EXPECT_EQ(sumOfGrid(vdb, "B_tau0_hits"), reachedB);
    EXPECT_EQ(sumOfGrid(vdb, "diff_tau0_hits"), reachedB - reachedA);
    openvdb::io::File file(vdb);
    file.open();
    std::vector<std::string> names;
    for (auto it = file.beginName(); it != file.endName(); ++it) names.push_back(*it);
    file.close();
    std::sort(names.begin(), names.end());
    EXPECT_EQ(names, (std::vector<std::string>{"A_tau0_hits", "B_tau0_hits", "diff_tau0_hits"}));

    // --vdb-images: the 2D images too
    TempDir im;
    ASSERT_EQ(runTool(kArgs + " --vdb-images -o " + im.path()).exitCode, 0);
    double samples = 0;
    for (float v : img.find("A.nSamples")->data) samples += v;
    EXPECT_EQ(sumOfGrid(im.path() + "/metrics.vdb", "A_nSamples"), samples); // 2D, active where hit
    EXPECT_EQ(sumOfGrid(im.path() + "/metrics.vdb", "A_tau0_hits"), reachedA);
}

TEST(OutputsCli, PreviewPixelsAreTheirChannelsThroughTheMap)
{
    TempDir dir;
    ASSERT_EQ(runTool(kArgs + " --exr-float -o " + dir.path()).exitCode, 0);
    const vdbc::Image img = vdbc::readExr(dir.path() + "/compare.exr");
    const int w = img.width, h = img.height;

    // A.png: the sRGB formula of the linear colour, with an sRGB chunk
    bool srgb = false;
    const vdbc::Rgb8Image a = vdbc::readPng(dir.path() + "/preview/A.png", &srgb);
    EXPECT_TRUE(srgb);
    const auto& ar = img.find("A.R")->data;
    int nonBlack = 0;
    for (int p = 0; p < w * h; ++p) {
        const double v = std::clamp(double(ar[size_t(p)]), 0.0, 1.0);
        const double e = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
        ASSERT_EQ(int(a.rgb[size_t(p) * 3]), int(std::lround(e * 255))) << p;
        nonBlack += a.rgb[size_t(p) * 3] != 0;
    }
    EXPECT_GT(nonBlack, 10);

    // A.tau0.volDist.png: viridis over min..max of both sides; hatched where the ray met the
    // volume and tau was not reached; black where it missed (entryDist NaN)
    const auto& va = img.find("A.tau0.volDist")->data;
    const auto& vb = img.find("B.tau0.volDist")->data;
    const auto& entry = img.find("A.entryDist")->data;
    double lo = INFINITY, hi = -INFINITY;
    for (const auto* v : {&va, &vb}) {
        for (float x : *v) {
            if (std::isfinite(x)) lo = std::min(lo, double(x)), hi = std::max(hi, double(x));
        }
    }
    const vdbc::Rgb8Image panel = vdbc::readPng(dir.path() + "/preview/A.tau0.volDist.png");
    int values = 0, hatched = 0, missed = 0;
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            const float v = va[size_t(y * w + x)];
            const std::vector<int> got = panelPixel(panel, x, y);
            if (std::isfinite(v)) {
                ASSERT_EQ(got, mapped(vdbc::ColorMap::Viridis, (v - lo) / (hi - lo))) << x << "," << y;
                ++values;
            } else if (std::isfinite(entry[size_t(y * w + x)])) {
                const uint8_t* c = vdbc::hatchColour(x, y);
                ASSERT_EQ(got, (std::vector<int>{c[0], c[1], c[2]})) << x << "," << y;
                ++hatched;
            } else {
                ASSERT_EQ(got, (std::vector<int>{0, 0, 0})) << x << "," << y;
                ++missed;
            }
        }
    }
    EXPECT_GT(values, 10);
    EXPECT_GT(missed, 10);

    // B.tau0.eyeDist.png: the range is both sides' (here B's minimum is below A's, so a range
    // of one side alone would map B's pixels differently)
    const auto& ea = img.find("A.tau0.eyeDist")->data;
    const auto& eb = img.find("B.tau0.eyeDist")->data;
    double loA = INFINITY, loB = INFINITY, hiAB = -INFINITY;
    for (float x : ea)
        if (std::isfinite(x)) loA = std::min(loA, double(x)), hiAB = std::max(hiAB, double(x));
    for (float x : eb)
        if (std::isfinite(x)) loB = std::min(loB, double(x)), hiAB = std::max(hiAB, double(x));
    ASSERT_LT(loB, loA);
    const vdbc::Rgb8Image pe = vdbc::readPng(dir.path() + "/preview/B.tau0.eyeDist.png");
    expectMapped(pe, eb, w, h, vdbc::ColorMap::Viridis, [&](float v) { return (v - loB) / (hiAB - loB); });

    // diff.tau0.volDist.png: cool-warm over [-m, m], m the 99th percentile (nearest rank) of |d|
    const auto& d = img.find("diff.tau0.volDist")->data;
    std::vector<double> mags;
    for (float x : d)
        if (std::isfinite(x)) mags.push_back(std::abs(double(x)));
    std::sort(mags.begin(), mags.end());
    const double m = mags[size_t(std::ceil(0.99 * double(mags.size()))) - 1];
    ASSERT_GT(m, 0.0);
    const vdbc::Rgb8Image dp = vdbc::readPng(dir.path() + "/preview/diff.tau0.volDist.png");
    expectMapped(dp, d, w, h, vdbc::ColorMap::CoolWarm,
                 [&](float v) { return std::clamp((v + m) / (2 * m), 0.0, 1.0); });
    // The bar beside it: +m at the top, -m at the bottom
    const int barX = vdbc::kPanelMargin + w + vdbc::kBarGap + 2;
    EXPECT_EQ(pixel(dp, barX, vdbc::kTitleHeight), mapped(vdbc::ColorMap::CoolWarm, 1.0));
    EXPECT_EQ(pixel(dp, barX, vdbc::kTitleHeight + std::max(h, vdbc::kMinBarHeight) - 1),
              mapped(vdbc::ColorMap::CoolWarm, 0.0));

    // --preview-range sets it, --colormap magma maps the sides
    TempDir r2;
    ASSERT_EQ(runTool(kArgs + " --exr-float --colormap magma --preview-range tau0.volDist=0,100 -o " +
                      r2.path()).exitCode, 0);
    const vdbc::Rgb8Image p2 = vdbc::readPng(r2.path() + "/preview/B.tau0.volDist.png");
    expectMapped(p2, vb, w, h, vdbc::ColorMap::Magma, [](float v) { return v / 100.0; });
    EXPECT_NE(readText(r2.path() + "/run.ini").find("colormap = magma\n"), std::string::npos);
    EXPECT_NE(readText(r2.path() + "/run.ini").find("preview-range = tau0.volDist=0,100\n"), std::string::npos);
}

TEST(OutputsCli, SheetHeightFieldsPlotsAndTheirErrors)
{
    TempDir dir;
    const auto r = runTool(kArgs + " --sheet tau0.volDist,nSamples --height-field tau0.volDist -o " + dir.path());
    ASSERT_EQ(r.exitCode, 0) << r.output;
    for (const char* f : {"sheet.png", "heightfield.A.tau0.volDist.png", "heightfield.B.tau0.volDist.png",
                          "hist.diff.nSamples.png", "hist.diff.tau0.volDist.png", "scatter.tau0.volDist.png",
                          "diff.signedRGB.png", "diff.luminance.png"}) {
        EXPECT_TRUE(fs::exists(dir.path() + "/preview/" + f)) << f;
    }
    // The sheet: three rows (A | B | B - A, then the two metrics), each three panels wide
    const vdbc::Rgb8Image sheet = vdbc::readPng(dir.path() + "/preview/sheet.png");
    int rowWidth = 0, rowHeight = 0;
    for (const char* p : {"A.tau0.volDist.png", "B.tau0.volDist.png", "diff.tau0.volDist.png"}) {
        const vdbc::Rgb8Image panel = vdbc::readPng(dir.path() + "/preview/" + p);
        rowWidth += panel.width;
        rowHeight = std::max(rowHeight, panel.height);
    }
    EXPECT_GE(sheet.width, rowWidth);
    EXPECT_GE(sheet.height, 2 * rowHeight + 32);
    EXPECT_NE(readText(dir.path() + "/run.ini").find("sheet = tau0.volDist,nSamples\n"), std::string::npos);

    // Unknown names and bad values: usage errors naming the option, before any file
    for (const std::string& bad : {std::string("--sheet tau0.volDist,bogus"), std::string("--height-field nope"),
                                   std::string("--colormap jet"), std::string("--preview-range tau0.volDist=1"),
                                   std::string("--preview-range tau0.volDist=2,1")}) {
        TempDir out;
        const auto e = runTool(kArgs + " " + bad + " -o " + out.path() + "/o");
        EXPECT_EQ(e.exitCode, 3) << bad << "\n" << e.output;
        const std::string opt = bad.substr(0, bad.find(' '));
        EXPECT_NE(e.output.find(opt), std::string::npos) << bad << "\n" << e.output;
        EXPECT_FALSE(fs::exists(out.path() + "/o/compare.exr")) << bad;
    }
    const auto e = runTool(kArgs + " --sheet bogus -o " + dir.path() + "/x");
    EXPECT_NE(e.output.find("choose one of R, G, B, A, nSamples"), std::string::npos) << e.output;
}

} // namespace
