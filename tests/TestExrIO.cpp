/// @file TestExrIO.cpp
/// @brief EXR round trip (bit-exact floats, NaN payloads, attributes), header layout,
/// byte-for-byte determinism and the atomic-write guarantees of writeExr.

#include <vdbc/Exceptions.h>
#include <vdbc/ExrIO.h>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfThreading.h>

#include "support/Bits.h"
#include "support/TempDir.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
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

using vdbc::test::fromBits;
using vdbc::test::bits;

/// A 5x3 image with three layers, given out of name order. "A.R" holds special values:
/// NaNs with distinct payloads and signs, infinities, -0 and a denormal.
vdbc::Image makeImage()
{
    vdbc::Image img;
    img.width = 5;
    img.height = 3;
    float* diff = img.addChannel("diff.R");
    float* a = img.addChannel("A.R");
    float* dist = img.addChannel("A.tau0.volDist");
    for (int i = 0; i < 15; ++i) {
        a[i] = 0.25f * float(i) - 1.0f;
        dist[i] = 100.0f + 3.5f * float(i);
        diff[i] = -0.125f * float(i);
    }
    a[1] = fromBits(0x7fc00123u);  // quiet NaN with a payload
    a[4] = fromBits(0xffc00001u);  // negative quiet NaN
    a[7] = std::numeric_limits<float>::infinity();
    a[8] = -std::numeric_limits<float>::infinity();
    a[9] = fromBits(0x80000000u);  // -0
    a[10] = fromBits(0x00000005u); // denormal
    return img;
}

const vdbc::Channel& channelOf(const vdbc::Image& img, const std::string& name)
{
    const vdbc::Channel* c = img.find(name);
    if (!c) throw std::runtime_error("no channel " + name);
    return *c;
}

} // namespace

TEST(ExrIO, RoundTripIsBitExact)
{
    TempDir dir("vdbc_exr_");
    const vdbc::Image img = makeImage();
    const vdbc::StringAttributes attrs = {{"vdbc.version", "0.1.0"},
                                          {"vdbc.specA", "volume=a.vdb step=0.5"},
                                          {"vdbc.threshold", ""}};
    const std::string path = dir.file("metrics.exr");
    vdbc::writeExr(path, img, attrs);
    EXPECT_EQ(entries(dir), std::vector<std::string>{"metrics.exr"});

    vdbc::StringAttributes backAttrs;
    const vdbc::Image back = vdbc::readExr(path, &backAttrs);
    EXPECT_EQ(back.width, 5);
    EXPECT_EQ(back.height, 3);

    // Channels come back sorted by name
    ASSERT_EQ(back.channels.size(), 3u);
    EXPECT_EQ(back.channels[0].name, "A.R");
    EXPECT_EQ(back.channels[1].name, "A.tau0.volDist");
    EXPECT_EQ(back.channels[2].name, "diff.R");

    // Every value, NaN payloads included, bit for bit
    for (const char* name : {"A.R", "A.tau0.volDist", "diff.R"}) {
        const vdbc::Channel& want = channelOf(img, name);
        const vdbc::Channel& got = channelOf(back, name);
        ASSERT_EQ(got.data.size(), 15u) << name;
        for (size_t i = 0; i < 15; ++i) {
            EXPECT_EQ(bits(got.data[i]), bits(want.data[i])) << name << " [" << i << "]";
        }
    }
    EXPECT_EQ(bits(channelOf(back, "A.R").data[1]), 0x7fc00123u);
    EXPECT_EQ(bits(channelOf(back, "A.R").data[4]), 0xffc00001u);
    EXPECT_EQ(channelOf(back, "A.tau0.volDist").data[14], 149.0f); // 100 + 3.5 * 14

    // String attributes, in name order (the header holds no other string attributes)
    const vdbc::StringAttributes expected = {{"vdbc.specA", "volume=a.vdb step=0.5"},
                                             {"vdbc.threshold", ""},
                                             {"vdbc.version", "0.1.0"}};
    EXPECT_EQ(backAttrs, expected);
}

TEST(ExrIO, HeaderLayout)
{
    TempDir dir("vdbc_exr_");
    const std::string path = dir.file("layout.exr");
    vdbc::writeExr(path, makeImage(), {});
    Imf::InputFile in(path.c_str());
    const Imf::Header& h = in.header();
    EXPECT_EQ(h.compression(), Imf::ZIP_COMPRESSION);
    EXPECT_EQ(h.lineOrder(), Imf::INCREASING_Y);
    EXPECT_EQ(h.dataWindow().min, Imath::V2i(0, 0));
    EXPECT_EQ(h.dataWindow().max, Imath::V2i(4, 2));
    EXPECT_EQ(h.displayWindow().min, Imath::V2i(0, 0));
    EXPECT_EQ(h.displayWindow().max, Imath::V2i(4, 2));
    EXPECT_FALSE(h.hasTileDescription());
    int count = 0;
    for (auto it = h.channels().begin(); it != h.channels().end(); ++it, ++count) {
        EXPECT_EQ(it.channel().type, Imf::FLOAT) << it.name();
    }
    EXPECT_EQ(count, 3);
}

TEST(ExrIO, OutputIsDeterministic)
{
    TempDir dir("vdbc_exr_");
    // Big enough for many ZIP line buffers (16 lines each), so threads could reorder them
    vdbc::Image img;
    img.width = 61;
    img.height = 97;
    float* r = img.addChannel("A.R");
    float* d = img.addChannel("diff.R");
    for (size_t i = 0; i < img.pixelCount(); ++i) {
        r[i] = float(i % 251) * 0.01f;
        d[i] = (i % 7 == 0) ? std::numeric_limits<float>::quiet_NaN() : float(i) * -1e-3f;
    }
    const vdbc::StringAttributes attrs = {{"vdbc.version", "0.1.0"}};

    const int savedThreads = Imf::globalThreadCount();
    Imf::setGlobalThreadCount(0);
    vdbc::writeExr(dir.file("a.exr"), img, attrs);
    vdbc::writeExr(dir.file("b.exr"), img, attrs);
    // Line blocks compressed by 2 workers, and by one per hardware thread (writeExr's
    // threads; the global pool has the workers): written in order, the same bytes
    Imf::setGlobalThreadCount(2);
    vdbc::writeExr(dir.file("c.exr"), img, attrs, 2);
    vdbc::writeExr(dir.file("d.exr"), img, attrs, 0);
    Imf::setGlobalThreadCount(savedThreads);

    const std::string a = vdbc::test::readFile(dir.file("a.exr"));
    ASSERT_FALSE(a.empty());
    EXPECT_EQ(a, vdbc::test::readFile(dir.file("b.exr")));
    EXPECT_EQ(a, vdbc::test::readFile(dir.file("c.exr")));
    EXPECT_EQ(a, vdbc::test::readFile(dir.file("d.exr")));
}

TEST(ExrIO, MissingFolderThrowsNamingItAndLeavesNothing)
{
    TempDir dir("vdbc_exr_");
    const std::string missing = dir.file("no_such_folder");
    try {
        vdbc::writeExr(missing + "/m.exr", makeImage(), {});
        FAIL() << "expected OutputError";
    } catch (const vdbc::OutputError& e) {
        EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
    }
    EXPECT_TRUE(entries(dir).empty());
}

TEST(ExrIO, TargetIsDirectoryFailsAndLeavesNoTemporary)
{
    TempDir dir("vdbc_exr_");
    fs::create_directory(dir.file("taken.exr"));
    EXPECT_THROW(vdbc::writeExr(dir.file("taken.exr"), makeImage(), {}), vdbc::OutputError);
    EXPECT_TRUE(fs::is_directory(dir.file("taken.exr")));
    EXPECT_EQ(entries(dir), std::vector<std::string>{"taken.exr"});
}

TEST(ExrIO, FailedWriteKeepsEarlierFile)
{
    TempDir dir("vdbc_exr_");
    const std::string path = dir.file("keep.exr");
    vdbc::writeExr(path, makeImage(), {{"run", "first"}});
    const std::string before = vdbc::test::readFile(path);
    ASSERT_FALSE(before.empty());

    // "compression" is a standard attribute: refused after the temporary file was set up
    try {
        vdbc::writeExr(path, makeImage(), {{"compression", "none"}});
        FAIL() << "expected OutputError";
    } catch (const vdbc::OutputError& e) {
        EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
    // A duplicate attribute name is refused too
    EXPECT_THROW(vdbc::writeExr(path, makeImage(), {{"run", "a"}, {"run", "b"}}),
                 vdbc::OutputError);
    EXPECT_EQ(vdbc::test::readFile(path), before);
    EXPECT_EQ(entries(dir), std::vector<std::string>{"keep.exr"});
}

TEST(ExrIO, ReadErrorsAreInputErrorsNamingTheFile)
{
    TempDir dir("vdbc_exr_");
    const std::string missing = dir.file("missing.exr");
    try {
        vdbc::readExr(missing);
        FAIL() << "expected InputError";
    } catch (const vdbc::InputError& e) {
        EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
    }
    const std::string text = dir.file("text.exr");
    vdbc::test::writeFile(text, "this is not an OpenEXR file");
    try {
        vdbc::readExr(text);
        FAIL() << "expected InputError";
    } catch (const vdbc::InputError& e) {
        EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
}

TEST(ExrIO, MalformedImageIsRefusedBeforeWriting)
{
    TempDir dir("vdbc_exr_");
    vdbc::Image img = makeImage();
    img.channels[0].data.pop_back();
    EXPECT_THROW(vdbc::writeExr(dir.file("bad.exr"), img, {}), std::invalid_argument);
    vdbc::Image dup = makeImage();
    dup.channels[1].name = dup.channels[0].name;
    EXPECT_THROW(vdbc::writeExr(dir.file("bad.exr"), dup, {}), std::invalid_argument);
    EXPECT_TRUE(entries(dir).empty());
}
