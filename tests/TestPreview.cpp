/// @file TestPreview.cpp
/// @brief Colour maps against published values, preview conversion, PNG round trip and the
/// atomic-write guarantees of writePng.

#include <vdbc/core/Exceptions.h>
#include <vdbc/io/Preview.h>

#include "support/TempDir.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

using vdbc::test::TempDir;

/// Names of the entries of @a dir (hidden temporaries included).
std::vector<std::string> entries(const TempDir& dir)
{
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir.path())) names.push_back(e.path().filename());
    return names;
}

/// Expect @a c within @a tol of (r, g, b), channel by channel.
void expectColor(const uint8_t* c, int r, int g, int b, int tol, const std::string& what)
{
    EXPECT_NEAR(int(c[0]), r, tol) << what << " (red)";
    EXPECT_NEAR(int(c[1]), g, tol) << what << " (green)";
    EXPECT_NEAR(int(c[2]), b, tol) << what << " (blue)";
}

void expectLookup(vdbc::ColorMap map, float u, int r, int g, int b, int tol)
{
    uint8_t c[3];
    vdbc::colorMapLookup(map, u, c);
    expectColor(c, r, g, b, tol, "u = " + std::to_string(u));
}

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

} // namespace

// Published viridis colours: the ends and matplotlib's 8-bit hex values at 1/4, 1/2, 3/4
// (#3b528b, #21918c, #5ec962); entry 244 of matplotlib's table, (0.886271, 0.892374,
// 0.095374) * 255, lies between control points.
TEST(Preview, ViridisMatchesPublishedValues)
{
    using vdbc::ColorMap;
    expectLookup(ColorMap::Sequential, 0.0f, 68, 1, 84, 0);
    expectLookup(ColorMap::Sequential, 1.0f, 253, 231, 37, 0);
    expectLookup(ColorMap::Sequential, 0.25f, 0x3b, 0x52, 0x8b, 1);
    expectLookup(ColorMap::Sequential, 0.5f, 0x21, 0x91, 0x8c, 1);
    expectLookup(ColorMap::Sequential, 0.75f, 0x5e, 0xc9, 0x62, 1);
    expectLookup(ColorMap::Sequential, 244.0f / 255.0f, 226, 228, 24, 2);
}

// Moreland 2009, table of the cool-warm map: u = 0, 1/4, 1/2, 3/4, 1, and halfway between the
// first two entries (59,76,192) and (68,90,204).
TEST(Preview, CoolWarmMatchesMoreland2009)
{
    using vdbc::ColorMap;
    expectLookup(ColorMap::Diverging, 0.0f, 59, 76, 192, 0);
    expectLookup(ColorMap::Diverging, 0.25f, 141, 176, 254, 0);
    expectLookup(ColorMap::Diverging, 0.5f, 221, 221, 221, 0);
    expectLookup(ColorMap::Diverging, 0.75f, 244, 154, 123, 0);
    expectLookup(ColorMap::Diverging, 1.0f, 180, 4, 38, 0);
    expectLookup(ColorMap::Diverging, 1.0f / 64.0f, 64, 83, 198, 1);
}

TEST(Preview, LookupClampsAndNaNIsBlack)
{
    using vdbc::ColorMap;
    expectLookup(ColorMap::Sequential, -3.0f, 68, 1, 84, 0);
    expectLookup(ColorMap::Sequential, 7.0f, 253, 231, 37, 0);
    expectLookup(ColorMap::Diverging, -kInf, 59, 76, 192, 0);
    expectLookup(ColorMap::Diverging, kInf, 180, 4, 38, 0);
    expectLookup(ColorMap::Sequential, kNaN, 0, 0, 0, 0);
    expectLookup(ColorMap::Diverging, kNaN, 0, 0, 0, 0);
}

// The rainbow map's green channel on u in [3/4, 1] is the hexcone's first sector, f = 4 (1 - u):
// every float there gives lround(f * 255), the nearest byte with halves up.
TEST(Preview, ColoursRoundToTheNearestByte)
{
    int checked = 0;
    for (float u = 0.75f; u <= 1.0f; u = std::nextafter(u, 2.0f), ++checked) {
        const float f = 4.0f * (1.0f - u);
        uint8_t c[3];
        vdbc::colorMapLookup(vdbc::ColorMap::Rainbow, u, c);
        ASSERT_EQ(int(c[0]), 255) << u;
        ASSERT_EQ(long(c[1]), std::lround(std::clamp(f, 0.0f, 1.0f) * 255.0f)) << u;
        ASSERT_EQ(int(c[2]), 0) << u;
    }
    EXPECT_GT(checked, 4000000);
}

// A colour map is piecewise linear: neighbouring floats give colours at most one level apart
// everywhere, at and beside its control points too (a lookup that took another segment than
// the one holding u gives that segment's nearer end, a jump away from u's colour).
TEST(Preview, LookupIsContinuousAcrossControlPoints)
{
    for (vdbc::ColorMap map : {vdbc::ColorMap::Sequential, vdbc::ColorMap::Diverging,
                               vdbc::ColorMap::Magma}) {
        uint8_t prev[3];
        vdbc::colorMapLookup(map, 0.0f, prev);
        for (int k = 0; k <= 255 * 32 * 4; ++k) {
            const float centre = float(k) / float(255 * 32 * 4);
            for (float u : {std::nextafter(centre, -1.0f), centre, std::nextafter(centre, 2.0f)}) {
                uint8_t c[3];
                vdbc::colorMapLookup(map, u, c);
                for (int q = 0; q < 3; ++q) ASSERT_LE(std::abs(int(c[q]) - int(prev[q])), 1) << u;
                std::copy(c, c + 3, prev);
            }
        }
    }
}

TEST(Preview, ScalarPreviewMapsClampsAndBlackensNaN)
{
    // Range [0, 10]: below, at lo, middle, at hi, above, NaN, +inf, -inf
    const std::vector<float> v = {-10.0f, 0.0f, 5.0f, 10.0f, 20.0f, kNaN, kInf, -kInf};
    const vdbc::Rgb8Image img =
        vdbc::scalarPreview(v.data(), 4, 2, 0.0f, 10.0f, vdbc::ColorMap::Sequential);
    ASSERT_EQ(img.width, 4);
    ASSERT_EQ(img.height, 2);
    ASSERT_EQ(img.rgb.size(), 4u * 2u * 3u);
    expectColor(&img.rgb[0], 68, 1, 84, 0, "below lo");
    expectColor(&img.rgb[3], 68, 1, 84, 0, "at lo");
    expectColor(&img.rgb[6], 0x21, 0x91, 0x8c, 1, "middle");
    expectColor(&img.rgb[9], 253, 231, 37, 0, "at hi");
    expectColor(&img.rgb[12], 253, 231, 37, 0, "above hi");
    expectColor(&img.rgb[15], 0, 0, 0, 0, "NaN");
    expectColor(&img.rgb[18], 253, 231, 37, 0, "+inf");
    expectColor(&img.rgb[21], 68, 1, 84, 0, "-inf");
}

TEST(Preview, DivergingPreviewIsSymmetricAboutZero)
{
    const std::vector<float> v = {-2.0f, -1.0f, 0.0f, 1.0f, 2.0f};
    const vdbc::Rgb8Image img =
        vdbc::scalarPreview(v.data(), 5, 1, -1.0f, 1.0f, vdbc::ColorMap::Diverging);
    expectColor(&img.rgb[0], 59, 76, 192, 0, "clamped negative");
    expectColor(&img.rgb[3], 59, 76, 192, 0, "-1");
    expectColor(&img.rgb[6], 221, 221, 221, 0, "0");
    expectColor(&img.rgb[9], 180, 4, 38, 0, "+1");
    expectColor(&img.rgb[12], 180, 4, 38, 0, "clamped positive");
}

TEST(Preview, DegenerateRangeGivesMiddleColour)
{
    const std::vector<float> v = {3.0f, -100.0f, kNaN};
    const vdbc::Rgb8Image seq =
        vdbc::scalarPreview(v.data(), 3, 1, 3.0f, 3.0f, vdbc::ColorMap::Sequential);
    expectColor(&seq.rgb[0], 0x21, 0x91, 0x8c, 1, "viridis middle");
    expectColor(&seq.rgb[3], 0x21, 0x91, 0x8c, 1, "viridis middle");
    expectColor(&seq.rgb[6], 0, 0, 0, 0, "NaN");
    const vdbc::Rgb8Image div =
        vdbc::scalarPreview(v.data(), 3, 1, 1.0f, -1.0f, vdbc::ColorMap::Diverging);
    expectColor(&div.rgb[0], 221, 221, 221, 0, "cool-warm middle");
    expectColor(&div.rgb[6], 0, 0, 0, 0, "NaN");
}

TEST(Preview, ColorPreviewRoundsAndClamps)
{
    // sRGB-encoded (IEC 61966-2-1, by hand): pixel 0: 0.5 -> 1.055 * 0.5^(1/2.4) - 0.055 =
    // 0.73536 -> 187.5 -> 188; 1/255 -> 0.04984 -> 12.7 -> 13; 0 -> 0.
    // Pixel 1: clamped, 1.5 -> 255, -0.2 -> 0, 1 -> 255.
    // Pixel 2: a NaN in one plane blackens the pixel.
    const std::vector<float> r = {0.5f, 1.5f, 0.3f};
    const std::vector<float> g = {1.0f / 255.0f, -0.2f, kNaN};
    const std::vector<float> b = {0.0f, 1.0f, 0.3f};
    const vdbc::Rgb8Image img = vdbc::colorPreview(r.data(), g.data(), b.data(), 3, 1);
    const std::vector<uint8_t> expected = {188, 13, 0, 255, 0, 255, 0, 0, 0};
    EXPECT_EQ(img.rgb, expected);
}

TEST(Preview, PngRoundTrip)
{
    TempDir dir("vdbc_preview_");
    // A 3x2 image, every byte distinct, so a transposition or row flip would show
    vdbc::Rgb8Image img;
    img.width = 3;
    img.height = 2;
    img.rgb = {0, 1, 2, 10, 20, 30, 255, 254, 253, 7, 77, 177, 128, 64, 32, 90, 180, 45};
    const std::string path = dir.file("round.png");
    vdbc::writePng(path, img);
    const vdbc::Rgb8Image back = vdbc::readPng(path);
    EXPECT_EQ(back.width, 3);
    EXPECT_EQ(back.height, 2);
    EXPECT_EQ(back.rgb, img.rgb);
    // Only the final file remains
    EXPECT_EQ(entries(dir), std::vector<std::string>{"round.png"});
}

TEST(Preview, PngIsDeterministic)
{
    TempDir dir("vdbc_preview_");
    vdbc::Rgb8Image img;
    img.width = 17;
    img.height = 9;
    for (int i = 0; i < 17 * 9 * 3; ++i) img.rgb.push_back(uint8_t(i * 37));
    vdbc::writePng(dir.file("a.png"), img);
    vdbc::writePng(dir.file("b.png"), img);
    EXPECT_EQ(vdbc::test::readFile(dir.file("a.png")), vdbc::test::readFile(dir.file("b.png")));
}

TEST(Preview, PngIntoMissingFolderThrowsNamingIt)
{
    TempDir dir("vdbc_preview_");
    vdbc::Rgb8Image img{1, 1, {1, 2, 3}};
    const std::string missing = dir.file("no_such_folder");
    try {
        vdbc::writePng(missing + "/x.png", img);
        FAIL() << "expected OutputError";
    } catch (const vdbc::OutputError& e) {
        EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
    }
    EXPECT_TRUE(entries(dir).empty());
}

TEST(Preview, PngOntoDirectoryFailsAndLeavesNoTemporary)
{
    TempDir dir("vdbc_preview_");
    fs::create_directory(dir.file("taken.png"));
    vdbc::Rgb8Image img{1, 1, {1, 2, 3}};
    EXPECT_THROW(vdbc::writePng(dir.file("taken.png"), img), vdbc::OutputError);
    EXPECT_TRUE(fs::is_directory(dir.file("taken.png")));
    EXPECT_EQ(entries(dir), std::vector<std::string>{"taken.png"});
}

TEST(Preview, FailedPngWriteKeepsEarlierFile)
{
    TempDir dir("vdbc_preview_");
    const std::string path = dir.file("keep.png");
    vdbc::Rgb8Image good{2, 1, {9, 8, 7, 6, 5, 4}};
    vdbc::writePng(path, good);
    const std::string before = vdbc::test::readFile(path);

    // A pixel buffer that does not match the size is refused
    vdbc::Rgb8Image bad{2, 2, {1, 2, 3}};
    EXPECT_THROW(vdbc::writePng(path, bad), vdbc::OutputError);
    EXPECT_EQ(vdbc::test::readFile(path), before);
    EXPECT_EQ(entries(dir), std::vector<std::string>{"keep.png"});
}

TEST(Preview, ReadPngErrorsAreInputErrors)
{
    TempDir dir("vdbc_preview_");
    const std::string missing = dir.file("missing.png");
    try {
        vdbc::readPng(missing);
        FAIL() << "expected InputError";
    } catch (const vdbc::InputError& e) {
        EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
    }
    const std::string text = dir.file("text.png");
    vdbc::test::writeFile(text, "not a png at all");
    EXPECT_THROW(vdbc::readPng(text), vdbc::InputError);

    // A truncated PNG: a valid file cut in the middle of its image data
    vdbc::Rgb8Image img{8, 8, std::vector<uint8_t>(8 * 8 * 3, 200)};
    for (size_t i = 0; i < img.rgb.size(); ++i) img.rgb[i] = uint8_t(i * 13);
    const std::string full = dir.file("full.png");
    vdbc::writePng(full, img);
    std::string bytes = vdbc::test::readFile(full);
    bytes.resize(bytes.size() / 2);
    const std::string cut = dir.file("cut.png");
    vdbc::test::writeFile(cut, bytes);
    EXPECT_THROW(vdbc::readPng(cut), vdbc::InputError);
}
