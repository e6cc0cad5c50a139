/// @file TestExrIO.cpp
/// @brief EXR round trip (bit-exact floats, NaN payloads, attributes), header layout,
/// byte-for-byte determinism and the atomic-write guarantees of writeExrFile, and its ZIP
/// blocks decoded by hand (zlib) as the file format defines them.

#include <vdbc/core/Exceptions.h>
#include <vdbc/io/ExrIO.h>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>

#include "support/Bits.h"
#include "support/TempDir.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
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

/// writeExrFile with string attributes only and every channel FLOAT.
void writeExr(const std::string& path, const vdbc::Image& image,
              const vdbc::StringAttributes& attributes, int threads = 1,
              vdbc::ExrCompression compression = vdbc::ExrCompression::Zip)
{
    vdbc::ExrOptions options;
    options.compression = compression;
    options.threads = threads;
    for (const auto& [name, value] : attributes) options.attributes.push_back({name, value});
    vdbc::writeExrFile(path, image, options);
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
    writeExr(path, img, attrs);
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
    writeExr(path, makeImage(), {});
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

    writeExr(dir.file("a.exr"), img, attrs);
    writeExr(dir.file("b.exr"), img, attrs);
    // Blocks encoded by 2 threads, and by one per hardware thread: written in order, the
    // same bytes
    writeExr(dir.file("c.exr"), img, attrs, 2);
    writeExr(dir.file("d.exr"), img, attrs, 0);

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
        writeExr(missing + "/m.exr", makeImage(), {});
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
    EXPECT_THROW(writeExr(dir.file("taken.exr"), makeImage(), {}), vdbc::OutputError);
    EXPECT_TRUE(fs::is_directory(dir.file("taken.exr")));
    EXPECT_EQ(entries(dir), std::vector<std::string>{"taken.exr"});
}

TEST(ExrIO, FailedWriteKeepsEarlierFile)
{
    TempDir dir("vdbc_exr_");
    const std::string path = dir.file("keep.exr");
    writeExr(path, makeImage(), {{"run", "first"}});
    const std::string before = vdbc::test::readFile(path);
    ASSERT_FALSE(before.empty());

    // "compression" is a standard attribute: refused after the temporary file was set up
    try {
        writeExr(path, makeImage(), {{"compression", "none"}});
        FAIL() << "expected OutputError";
    } catch (const vdbc::OutputError& e) {
        EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
    // A duplicate attribute name is refused too, and so are the part attributes the file's
    // writer sets itself
    EXPECT_THROW(writeExr(path, makeImage(), {{"run", "a"}, {"run", "b"}}),
                 vdbc::OutputError);
    EXPECT_THROW(writeExr(path, makeImage(), {{"type", "deepscanline"}}), vdbc::OutputError);
    EXPECT_THROW(writeExr(path, makeImage(), {{"name", "left"}}), vdbc::OutputError);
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
    EXPECT_THROW(writeExr(dir.file("bad.exr"), img, {}), std::invalid_argument);
    vdbc::Image dup = makeImage();
    dup.channels[1].name = dup.channels[0].name;
    EXPECT_THROW(writeExr(dir.file("bad.exr"), dup, {}), std::invalid_argument);
    EXPECT_TRUE(entries(dir).empty());
}

namespace {

/// A little-endian integer at @a p.
template<class T>
T le(const std::string& f, size_t p)
{
    T v;
    std::memcpy(&v, f.data() + p, sizeof(T));
    return v;
}

/// Decode a single-part scanline ZIP EXR by the file format's definition alone (zlib for the
/// DEFLATE, no OpenEXR code): the header's attributes are skipped to the end marker, then the
/// offset table (one uint64 per block of 16 lines), then each block: y, size, data. A block
/// smaller than its lines' bytes is a zlib stream of the predicted bytes: undo the predictor
/// (each byte plus the previous decoded one, minus 128) and the split (the first half holds
/// the even-indexed bytes, the second the odd ones). Returns the lines' bytes of every block,
/// in order, and counts the stored (uncompressed) blocks.
std::string decodeZipExr(const std::string& f, size_t lineBytes, int height, int* stored)
{
    EXPECT_EQ(le<uint32_t>(f, 0), 20000630u); // the magic number
    size_t p = 8;
    while (f.at(p) != 0) {                     // name, type, size, value
        p = f.find('\0', p) + 1;
        p = f.find('\0', p) + 1;
        p += 4 + le<int32_t>(f, p);
    }
    ++p;
    const int blocks = (height + 15) / 16;
    std::string lines;
    *stored = 0;
    for (int b = 0; b < blocks; ++b) {
        const size_t at = size_t(le<uint64_t>(f, p + 8 * size_t(b)));
        EXPECT_EQ(le<int32_t>(f, at), 16 * b);
        const size_t size = size_t(le<int32_t>(f, at + 4));
        const std::string data = f.substr(at + 8, size);
        const size_t raw = size_t(std::min(16, height - 16 * b)) * lineBytes;
        if (size == raw) {
            ++*stored;
            lines += data;
            continue;
        }
        std::string pred(raw, '\0');
        uLongf n = uLongf(raw);
        EXPECT_EQ(uncompress(reinterpret_cast<Bytef*>(&pred[0]), &n,
                             reinterpret_cast<const Bytef*>(data.data()), uLong(size)),
                  Z_OK);
        EXPECT_EQ(size_t(n), raw);
        for (size_t i = 1; i < raw; ++i) pred[i] = char(uint8_t(pred[i - 1]) + uint8_t(pred[i]) - 128);
        std::string block(raw, '\0');
        const size_t half = (raw + 1) / 2;
        for (size_t i = 0; i < raw; ++i) block[i] = pred[i % 2 ? half + i / 2 : i / 2];
        lines += block;
    }
    return lines;
}

/// The lines' bytes the format prescribes: each scanline, its channels in name order.
std::string expectedLines(const vdbc::Image& img)
{
    std::vector<const vdbc::Channel*> sorted;
    for (const vdbc::Channel& c : img.channels) sorted.push_back(&c);
    std::sort(sorted.begin(), sorted.end(),
              [](const vdbc::Channel* a, const vdbc::Channel* b) { return a->name < b->name; });
    std::string lines;
    for (int y = 0; y < img.height; ++y) {
        for (const vdbc::Channel* c : sorted) {
            lines.append(reinterpret_cast<const char*>(c->data.data() + size_t(y) * size_t(img.width)),
                         size_t(img.width) * sizeof(float));
        }
    }
    return lines;
}

} // namespace

TEST(ExrIO, ZipBlocksDecodeByTheFormatsDefinition)
{
    TempDir dir("vdbc_exr_");
    // 37 lines: two full blocks of 16 and a short one of 5. Smooth channels compress; random
    // bits do not, and such blocks are stored as they are
    vdbc::Image img;
    img.width = 29;
    img.height = 37;
    float* r = img.addChannel("B.R");
    float* g = img.addChannel("A.G");
    for (size_t i = 0; i < img.pixelCount(); ++i) {
        r[i] = float(i % 29) * 0.5f;
        g[i] = -float(i / 29);
    }
    int stored = -1;
    writeExr(dir.file("smooth.exr"), img, {{"vdbc.version", "0.1.0"}}, 2);
    const std::string smooth = vdbc::test::readFile(dir.file("smooth.exr"));
    EXPECT_EQ(decodeZipExr(smooth, 2 * 29 * 4, 37, &stored), expectedLines(img));
    EXPECT_EQ(stored, 0);

    std::mt19937 rng(7);
    float* noise = img.addChannel("noise");
    for (size_t i = 0; i < img.pixelCount(); ++i) noise[i] = fromBits(uint32_t(rng()));
    for (size_t i = 0; i < img.pixelCount(); ++i) r[i] = fromBits(uint32_t(rng()));
    for (size_t i = 0; i < img.pixelCount(); ++i) g[i] = fromBits(uint32_t(rng()));
    writeExr(dir.file("noise.exr"), img, {}, 1);
    const std::string noisy = vdbc::test::readFile(dir.file("noise.exr"));
    EXPECT_EQ(decodeZipExr(noisy, 3 * 29 * 4, 37, &stored), expectedLines(img));
    EXPECT_EQ(stored, 3);
}

TEST(ExrIO, LongNamesRoundTrip)
{
    // More than 31 bytes need the file's long-name flag (bit 10 of the version field)
    TempDir dir("vdbc_exr_");
    vdbc::Image img;
    img.width = 3;
    img.height = 2;
    const std::string name = "vec.mask.corr.data.resample-short"; // 33 bytes
    float* v = img.addChannel(name);
    for (int i = 0; i < 6; ++i) v[i] = float(i);
    const std::string key(40, 'k');
    writeExr(dir.file("long.exr"), img, {{key, "value"}});
    const std::string f = vdbc::test::readFile(dir.file("long.exr"));
    EXPECT_NE(le<uint32_t>(f, 4) & 0x400u, 0u);
    vdbc::StringAttributes attrs;
    const vdbc::Image back = vdbc::readExr(dir.file("long.exr"), &attrs);
    ASSERT_EQ(back.channels.size(), 1u);
    EXPECT_EQ(back.channels[0].name, name);
    EXPECT_EQ(back.channels[0].data, img.channels[0].data);
    EXPECT_EQ(attrs, (vdbc::StringAttributes{{key, "value"}}));

    // Short names leave the flag off, as OpenEXR's own writer does
    writeExr(dir.file("short.exr"), makeImage(), {});
    EXPECT_EQ(le<uint32_t>(vdbc::test::readFile(dir.file("short.exr")), 4) & 0x400u, 0u);
}

// ExrCompression::None: NO_COMPRESSION, read by the file format's definition alone: one chunk
// per scanline (y, size, the line's channels in name order as they are), offsets in order
TEST(ExrIO, UncompressedLinesAreTheFloatsAsTheyAre)
{
    TempDir dir("vdbc_exr_");
    const vdbc::Image img = makeImage(); // 5x3, three channels, NaN payloads, -0, a denormal
    const std::string path = dir.file("none.exr");
    writeExr(path, img, {{"vdbc.version", "0.1.0"}}, 2, vdbc::ExrCompression::None);
    EXPECT_EQ(entries(dir), std::vector<std::string>{"none.exr"});
    {
        Imf::InputFile in(path.c_str());
        EXPECT_EQ(in.header().compression(), Imf::NO_COMPRESSION);
    }
    const std::string f = vdbc::test::readFile(path);
    ASSERT_EQ(le<uint32_t>(f, 0), 20000630u);
    size_t p = 8;
    while (f.at(p) != 0) {
        p = f.find('\0', p) + 1;
        p = f.find('\0', p) + 1;
        p += 4 + le<int32_t>(f, p);
    }
    ++p;
    const size_t lineBytes = 3 * 5 * sizeof(float);
    const std::string want = expectedLines(img);
    std::string lines;
    for (int y = 0; y < 3; ++y) {
        const size_t at = size_t(le<uint64_t>(f, p + 8 * size_t(y)));
        EXPECT_EQ(le<int32_t>(f, at), y);
        ASSERT_EQ(size_t(le<int32_t>(f, at + 4)), lineBytes);
        lines += f.substr(at + 8, lineBytes);
    }
    EXPECT_EQ(lines, want);
    // The last chunk ends the file; and the reader gives every value back, bit for bit
    EXPECT_EQ(size_t(le<uint64_t>(f, p + 16)) + 8 + lineBytes, f.size());
    const vdbc::Image back = vdbc::readExr(path);
    EXPECT_EQ(bits(channelOf(back, "A.R").data[1]), 0x7fc00123u);
    EXPECT_EQ(bits(channelOf(back, "A.R").data[9]), 0x80000000u);
    EXPECT_EQ(channelOf(back, "A.tau0.volDist").data[14], 149.0f);
}
