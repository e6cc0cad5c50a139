/// @file TestVolumeLoader.cpp
/// @brief Tests of the load stage (lib/vdbc/VolumeLoader.h): every input format, the shipped
/// volumes against their sidecar files, and every kind of bad input.
///
/// Expected values come from the test's own formulas, from bytes the test writes by hand, or
/// from the sidecar .txt files of the shipped volumes, never from the loader's output.
#include "support/TempDir.h"
#include "support/VdbEdits.h"

#include <vdbc/core/Exceptions.h>
#include <vdbc/io/VolumeLoader.h>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <gtest/gtest.h>
#include <zlib.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

namespace {

using vdbc::test::TempDir;
using vdbc::test::writeFile;
using openvdb::Coord;

const std::string kVolumes = std::string(VDBC_SOURCE_DIR) + "/volumes/";

// ------------------------------------------------------------------------------------------------
// Helpers

/// Run @a fn, expect exception type E whose message contains every one of @a parts.
template<typename E>
void expectError(const std::function<void()>& fn, const std::vector<std::string>& parts)
{
    try {
        fn();
        ADD_FAILURE() << "no exception; expected one containing '" << parts.front() << "'";
    } catch (const E& e) {
        const std::string msg = e.what();
        for (const std::string& p : parts) {
            EXPECT_NE(msg.find(p), std::string::npos) << "message: " << msg << "\nlacks: " << p;
        }
    } catch (const std::exception& e) {
        ADD_FAILURE() << "wrong exception type: " << e.what();
    }
}

/// "key: value" fields of a sidecar .txt.
std::map<std::string, std::string> readSidecar(const std::string& path)
{
    std::map<std::string, std::string> out;
    std::istringstream in(vdbc::test::readFile(path));
    for (std::string line; std::getline(in, line);) {
        const size_t colon = line.find(": ");
        if (colon != std::string::npos) out[line.substr(0, colon)] = line.substr(colon + 2);
    }
    return out;
}

/// The leading numbers of @a text ("3.2 3.2 1.5 (quarter.nhdr)" -> 3.2, 3.2, 1.5;
/// "0 .. 3926" -> 0, 3926).
std::vector<double> numbersIn(const std::string& text)
{
    std::vector<double> out;
    std::istringstream in(text);
    for (std::string w; in >> w;) {
        if (w == "..") continue;
        char* end = nullptr;
        const double v = std::strtod(w.c_str(), &end);
        if (end == w.c_str() || *end != '\0') break;
        out.push_back(v);
    }
    return out;
}

float valueAt(const vdbc::Volume& vol, int i, int j, int k)
{
    return vol.grid->tree().getValue(Coord(i, j, k));
}

/// Append the @a size-byte two's complement / IEEE pattern @a bits in the given byte order.
void appendBits(std::vector<unsigned char>& out, uint64_t bits, size_t size, bool bigEndian)
{
    for (size_t b = 0; b < size; ++b) {
        const size_t shift = 8 * (bigEndian ? size - 1 - b : b);
        out.push_back(static_cast<unsigned char>((bits >> shift) & 0xffu));
    }
}

/// A test type: its name, size and a value formula of the voxel's x-fastest index n (0..59)
/// chosen to fill the type's range and be exact in float.
struct TypeCase
{
    vdbc::ScalarType type;
    const char* name;
    size_t size;
    std::function<double(int)> value;
    std::function<uint64_t(double)> bits;
};

uint64_t intBits(double v) { return static_cast<uint64_t>(static_cast<int64_t>(v)); }
uint64_t f32Bits(double v)
{
    const float f = static_cast<float>(v);
    uint32_t u;
    std::memcpy(&u, &f, 4);
    return u;
}
uint64_t f64Bits(double v)
{
    uint64_t u;
    std::memcpy(&u, &v, 8);
    return u;
}

std::vector<TypeCase> typeCases()
{
    using T = vdbc::ScalarType;
    return {
        {T::U8, "u8", 1, [](int n) { return n * 4.0 + 1.0; }, intBits},
        {T::I8, "i8", 1, [](int n) { return n * 2.0 - 60.0; }, intBits},
        {T::U16, "u16", 2, [](int n) { return n * 1000.0 + 7.0; }, intBits},
        {T::I16, "i16", 2, [](int n) { return n * 1000.0 - 30000.0; }, intBits},
        {T::U32, "u32", 4, [](int n) { return 4000000000.0 - n * 65536.0; }, intBits},
        {T::I32, "i32", 4, [](int n) { return -2000000000.0 + n * 67108864.0; }, intBits},
        {T::F32, "f32", 4, [](int n) { return n * 0.5 - 7.25; }, f32Bits},
        {T::F64, "f64", 8, [](int n) { return n * 0.125 - 3.0; }, f64Bits},
    };
}

/// Bytes of a 3x4x5 array (x fastest) of @a tc in the given byte order.
std::vector<unsigned char> arrayBytes(const TypeCase& tc, bool bigEndian)
{
    std::vector<unsigned char> bytes;
    for (int n = 0; n < 60; ++n) appendBits(bytes, tc.bits(tc.value(n)), tc.size, bigEndian);
    return bytes;
}

/// Expect @a vol to hold @a f(n) at voxel (i,j,k) with n = i + 3j + 12k, over the 3x4x5 box.
void expectArray345(const vdbc::Volume& vol, const std::function<double(int)>& f)
{
    EXPECT_EQ(vol.isBBox, openvdb::CoordBBox(Coord(0, 0, 0), Coord(2, 3, 4)));
    double lo = 1e300, hi = -1e300;
    for (int k = 0; k < 5; ++k) {
        for (int j = 0; j < 4; ++j) {
            for (int i = 0; i < 3; ++i) {
                const int n = i + 3 * j + 12 * k;
                ASSERT_EQ(valueAt(vol, i, j, k), static_cast<float>(f(n)))
                    << "voxel " << i << "," << j << "," << k;
                lo = std::min(lo, f(n));
                hi = std::max(hi, f(n));
            }
        }
    }
    EXPECT_EQ(vol.minValue, static_cast<float>(lo));
    EXPECT_EQ(vol.maxValue, static_cast<float>(hi));
}

vdbc::LoadOptions rawOptions(std::array<int64_t, 3> dims, vdbc::ScalarType type,
                             vdbc::Endian endian = vdbc::Endian::Little)
{
    vdbc::LoadOptions o;
    vdbc::RawLayout l;
    l.dims = dims;
    l.type = type;
    l.endian = endian;
    o.raw = l;
    return o;
}

/// Append @a data to @a path as one gzip member (gzopen "ab").
void appendGzip(const std::string& path, const std::vector<unsigned char>& data)
{
    gzFile gz = gzopen(path.c_str(), "ab");
    ASSERT_NE(gz, nullptr);
    ASSERT_EQ(gzwrite(gz, data.data(), static_cast<unsigned>(data.size())), int(data.size()));
    ASSERT_EQ(gzclose(gz), Z_OK);
}

std::vector<unsigned char> zlibCompress(const std::vector<unsigned char>& data)
{
    uLongf size = compressBound(data.size());
    std::vector<unsigned char> out(size);
    EXPECT_EQ(compress2(out.data(), &size, data.data(), data.size(), 9), Z_OK);
    out.resize(size);
    return out;
}

std::vector<unsigned char> concat(const std::string& text, const std::vector<unsigned char>& data)
{
    std::vector<unsigned char> out(text.begin(), text.end());
    out.insert(out.end(), data.begin(), data.end());
    return out;
}

/// u16 little-endian bytes of the 3x4x5 ramp n*1000+7 (the NRRD/MHD test array).
const TypeCase& u16Case()
{
    static const TypeCase tc = typeCases()[2];
    return tc;
}
double u16Value(int n) { return n * 1000.0 + 7.0; }

std::string sha256Of(const std::string& path)
{
    std::string out;
    std::FILE* p = ::popen(("sha256sum '" + path + "'").c_str(), "r");
    if (!p) return out;
    char buf[256];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    ::pclose(p);
    return out.substr(0, out.find(' '));
}

/// Write the grids to a .vdb in @a dir.
std::string writeVdb(const TempDir& dir, const std::string& name, const openvdb::GridPtrVec& grids)
{
    openvdb::initialize();
    const std::string path = dir.file(name);
    openvdb::io::File(path).write(grids);
    return path;
}

// ------------------------------------------------------------------------------------------------
// Layout and raw arrays

// OpenVDB's Dense LayoutXYZ is x fastest: offset = x + y*dimX + z*dimX*dimY (tools/Dense.h).
TEST(VolumeLoader, DenseLayoutXYZIsXFastest)
{
    std::vector<float> data(60);
    for (int n = 0; n < 60; ++n) data[n] = float(n);
    const openvdb::CoordBBox box(Coord(0, 0, 0), Coord(2, 3, 4));
    openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, data.data());
    EXPECT_EQ(dense.getValue(Coord(1, 0, 0)), 1.0f);
    EXPECT_EQ(dense.getValue(Coord(0, 1, 0)), 3.0f);
    EXPECT_EQ(dense.getValue(Coord(0, 0, 1)), 12.0f);
    EXPECT_EQ(dense.getValue(Coord(2, 3, 4)), 59.0f);
}

TEST(VolumeLoader, VolumeFromDenseKeepsOrientationSpacingAndOrigin)
{
    std::vector<float> data(60);
    for (int n = 0; n < 60; ++n) data[n] = float(n); // voxel 0 is 0: inactive, still in isBBox
    const vdbc::Volume vol = vdbc::volumeFromDense(data.data(), {3, 4, 5}, {0.5, 2.0, 3.0},
                                                   {10.0, -1.0, 0.25}, vdbc::NanPolicy::Error,
                                                   "mem", "raw", "f32");
    expectArray345(vol, [](int n) { return double(n); });
    EXPECT_FALSE(vol.grid->tree().isValueOn(Coord(0, 0, 0)));
    EXPECT_TRUE(vol.grid->tree().isValueOn(Coord(1, 0, 0)));
    EXPECT_EQ(vol.minValue, 0.0f);
    const auto& xf = vol.grid->transform();
    EXPECT_TRUE(xf.isLinear());
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.indexToWorld(openvdb::Vec3d(0, 0, 0)), openvdb::Vec3d(10, -1, 0.25)));
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.indexToWorld(openvdb::Vec3d(2, 3, 4)),
                                             openvdb::Vec3d(10 + 1.0, -1 + 6.0, 0.25 + 12.0)));
    EXPECT_EQ(vol.sourceType, "f32");
    EXPECT_EQ(vol.format, "raw");
}

TEST(VolumeLoader, RawRoundTripEveryTypeAndByteOrder)
{
    TempDir dir;
    for (const TypeCase& tc : typeCases()) {
        for (bool big : {false, true}) {
            SCOPED_TRACE(std::string(tc.name) + (big ? " big" : " little"));
            const std::string path = dir.file(std::string(tc.name) + (big ? "_be" : "_le") + ".raw");
            writeFile(path, arrayBytes(tc, big));
            const auto opts = rawOptions({3, 4, 5}, tc.type, big ? vdbc::Endian::Big : vdbc::Endian::Little);
            const vdbc::Volume vol = vdbc::loadVolume(path, opts);
            expectArray345(vol, tc.value);
            // x fastest: file element 1 is voxel (1,0,0), element 3 is (0,1,0), 12 is (0,0,1).
            EXPECT_EQ(valueAt(vol, 1, 0, 0), float(tc.value(1)));
            EXPECT_EQ(valueAt(vol, 0, 1, 0), float(tc.value(3)));
            EXPECT_EQ(valueAt(vol, 0, 0, 1), float(tc.value(12)));
            EXPECT_EQ(vol.sourceType, tc.name);
            EXPECT_EQ(vol.format, "raw");
            EXPECT_EQ(vol.path, path);
            EXPECT_FALSE(vol.convertedFromLevelSet);
        }
    }
}

TEST(VolumeLoader, RawSpacingAndOffsetAreKept)
{
    TempDir dir;
    const std::string path = dir.file("a.bin");
    const std::vector<unsigned char> data = arrayBytes(typeCases()[0], false);
    writeFile(path, concat("HEADER!", data)); // 7 bytes to skip
    auto opts = rawOptions({3, 4, 5}, vdbc::ScalarType::U8);
    opts.raw->offset = 7;
    opts.raw->spacing = {0.5, 2.0, 3.0};
    const vdbc::Volume vol = vdbc::loadVolume(path, opts);
    expectArray345(vol, typeCases()[0].value);
    const auto& xf = vol.grid->transform();
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.voxelSize(), openvdb::Vec3d(0.5, 2.0, 3.0)));
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.indexToWorld(openvdb::Vec3d(1, 2, 3)), openvdb::Vec3d(0.5, 4.0, 9.0)));
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.indexToWorld(openvdb::Vec3d(0, 0, 0)), openvdb::Vec3d(0, 0, 0)));
}

TEST(VolumeLoader, ScalarTypeNames)
{
    for (const TypeCase& tc : typeCases()) {
        EXPECT_EQ(vdbc::parseScalarType(tc.name), tc.type);
        EXPECT_STREQ(vdbc::scalarTypeName(tc.type), tc.name);
        EXPECT_EQ(vdbc::scalarTypeSize(tc.type), tc.size);
    }
    expectError<vdbc::UsageError>([] { vdbc::parseScalarType("uint8"); },
                                  {"'uint8'", "u8 i8 u16 i16 u32 i32 f32 f64"});
}

TEST(VolumeLoader, Raw256CubedLoadsEveryVoxel)
{
    TempDir dir;
    const std::string path = dir.file("big.raw");
    std::vector<unsigned char> data(size_t(256) * 256 * 256);
    for (size_t n = 0; n < data.size(); ++n) data[n] = static_cast<unsigned char>((n * 7919u) >> 13);
    writeFile(path, data);
    const auto t0 = std::chrono::steady_clock::now();
    const vdbc::Volume vol = vdbc::loadVolume(path, rawOptions({256, 256, 256}, vdbc::ScalarType::U8));
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // The load time target (0.3 s) is a benchmark (docs/BENCHMARKS.md, target 7), not a test:
    // the time is only reported
    std::printf("[ info     ] 256^3 u8 raw loaded in %.3f s\n", seconds);
    EXPECT_EQ(valueAt(vol, 255, 0, 0), float(data[255]));
    EXPECT_EQ(valueAt(vol, 3, 200, 17), float(data[3 + 256 * (200 + 256 * 17)]));
}

// ------------------------------------------------------------------------------------------------
// NRRD

/// The MetaImage header of the 3x4x5 u16 test array, without ElementDataFile.
const char* kMhdU16Text = "ObjectType = Image\n"
                          "NDims = 3\n"
                          "DimSize = 3 4 5\n"
                          "ElementSpacing = 0.5 2 3\n"
                          "Offset = 10 -1 0.25\n"
                          "ElementType = MET_USHORT\n";

const char* kNrrdU16 = "NRRD0004\n"
                       "# a comment\n"
                       "dimension: 3\n"
                       "type: unsigned short\n"
                       "sizes: 3 4 5\n"
                       "endian: little\n"
                       "units:=mm\n"
                       "spacings: 0.5 2 3\n";

TEST(VolumeLoader, NrrdAttachedRaw)
{
    TempDir dir;
    const std::string path = dir.file("a.nrrd");
    writeFile(path, concat(std::string(kNrrdU16) + "encoding: raw\n\n", arrayBytes(u16Case(), false)));
    const vdbc::Volume vol = vdbc::loadVolume(path, {});
    expectArray345(vol, u16Value);
    EXPECT_EQ(vol.format, "nrrd");
    EXPECT_EQ(vol.sourceType, "u16");
    EXPECT_TRUE(openvdb::math::isApproxEqual(vol.grid->transform().voxelSize(), openvdb::Vec3d(0.5, 2, 3)));
}

TEST(VolumeLoader, NrrdDetachedRawBothDataFileSpellings)
{
    TempDir dir;
    writeFile(dir.file("a.raw"), arrayBytes(u16Case(), false));
    for (const char* field : {"data file", "datafile"}) {
        const std::string path = dir.file("a.nhdr");
        writeFile(path, std::string(kNrrdU16) + "encoding: raw\n" + field + ": a.raw\n");
        expectArray345(vdbc::loadVolume(path, {}), u16Value);
    }
}

TEST(VolumeLoader, NrrdGzipAttachedAndDetached)
{
    TempDir dir;
    const auto data = arrayBytes(u16Case(), false);
    const std::string attached = dir.file("g.nrrd");
    writeFile(attached, std::string(kNrrdU16) + "encoding: gzip\n\n");
    appendGzip(attached, data);
    expectArray345(vdbc::loadVolume(attached, {}), u16Value);

    writeFile(dir.file("g.raw.gz"), std::string());
    appendGzip(dir.file("g.raw.gz"), data);
    const std::string detached = dir.file("g.nhdr");
    writeFile(detached, std::string(kNrrdU16) + "encoding: gz\ndata file: g.raw.gz\n");
    expectArray345(vdbc::loadVolume(detached, {}), u16Value);
}

TEST(VolumeLoader, NrrdBigEndianSpaceDirectionsOriginAndSkips)
{
    TempDir dir;
    const TypeCase i16 = typeCases()[3];
    const auto data = arrayBytes(i16, true);
    const std::string header = "NRRD0005\n"
                               "dimension: 3\n"
                               "type: short int\n"
                               "sizes: 3 4 5\n"
                               "endian: big\n"
                               "space: right-anterior-superior\n"
                               "space directions: (0.5,0,0) (0,2,0) (0,0,3)\n"
                               "space origin: (10,-1,0.25)\n"
                               "encoding: raw\n";
    // byte skip and line skip in a detached file
    writeFile(dir.file("s.raw"), concat("line one\nline two\nXYZ", data));
    writeFile(dir.file("s.nhdr"), header + "line skip: 2\nbyte skip: 3\ndata file: s.raw\n");
    const vdbc::Volume vol = vdbc::loadVolume(dir.file("s.nhdr"), {});
    expectArray345(vol, i16.value);
    const auto& xf = vol.grid->transform();
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.indexToWorld(openvdb::Vec3d(0, 0, 0)), openvdb::Vec3d(10, -1, 0.25)));
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.indexToWorld(openvdb::Vec3d(2, 3, 4)), openvdb::Vec3d(11, 5, 12.25)));

    // byte skip -1: the data are the file's last bytes
    writeFile(dir.file("e.raw"), concat("some preamble of any length", data));
    writeFile(dir.file("e.nhdr"), header + "byte skip: -1\ndata file: e.raw\n");
    expectArray345(vdbc::loadVolume(dir.file("e.nhdr"), {}), i16.value);
}

TEST(VolumeLoader, NrrdTypeSpellings)
{
    TempDir dir;
    const std::vector<std::pair<std::string, int>> spellings = {
        {"uchar", 0}, {"unsigned char", 0}, {"uint8", 0}, {"uint8_t", 0},
        {"signed char", 1}, {"int8", 1}, {"int8_t", 1},
        {"ushort", 2}, {"unsigned short", 2}, {"unsigned short int", 2}, {"uint16", 2}, {"uint16_t", 2},
        {"short", 3}, {"short int", 3}, {"signed short", 3}, {"signed short int", 3}, {"int16", 3}, {"int16_t", 3},
        {"uint", 4}, {"unsigned int", 4}, {"uint32", 4}, {"uint32_t", 4},
        {"int", 5}, {"signed int", 5}, {"int32", 5}, {"int32_t", 5},
        {"float", 6}, {"double", 7},
    };
    const auto cases = typeCases();
    for (const auto& [spelling, index] : spellings) {
        SCOPED_TRACE(spelling);
        const TypeCase& tc = cases[index];
        const std::string path = dir.file("t.nrrd");
        writeFile(path, concat("NRRD0004\ndimension: 3\ntype: " + spelling +
                                   "\nsizes: 3 4 5\nendian: little\nencoding: raw\n\n",
                               arrayBytes(tc, false)));
        expectArray345(vdbc::loadVolume(path, {}), tc.value);
    }
}

TEST(VolumeLoader, NrrdRefusals)
{
    TempDir dir;
    const std::string path = dir.file("x.nhdr");
    writeFile(dir.file("x.raw"), arrayBytes(u16Case(), false));
    auto load = [&](const std::string& text) {
        return [text, path] { writeFile(path, text); vdbc::loadVolume(path, {}); };
    };
    const std::string base = "NRRD0004\ndimension: 3\ntype: ushort\nendian: little\ndata file: x.raw\n";
    // malformed lines name the file, the line number and its text
    expectError<vdbc::InputError>(load(base + "sizes: 64 64\nencoding: raw\n"),
                                  {"'" + path + "' line 6: 'sizes: 64 64' needs 3 sizes for dimension 3"});
    expectError<vdbc::InputError>(load("NRRD0004\ndimension: 3\nthis line has no colon\n"),
                                  {"'" + path + "' line 3", "'this line has no colon'"});
    expectError<vdbc::InputError>(load("P6 not nrrd\n"), {"line 1", "NRRD magic"});
    expectError<vdbc::InputError>(load("NRRD0004\ndimension: 2\nsizes: 3 4\n"),
                                  {"line 2", "must be 3"});
    expectError<vdbc::InputError>(load(base + "sizes: 3 4 -5\nencoding: raw\n"),
                                  {"line 6", "not a positive integer"});
    // missing fields are named
    expectError<vdbc::InputError>(load("NRRD0004\ndimension: 3\n"),
                                  {"lacks the required fields type, sizes, encoding"});
    expectError<vdbc::InputError>(load("NRRD0004\ndimension: 3\ntype: short\nsizes: 3 4 5\n"
                                       "encoding: raw\ndata file: x.raw\n"),
                                  {"lacks the required field endian"});
    // unsupported encodings, types and geometry
    expectError<vdbc::InputError>(load(base + "sizes: 3 4 5\nencoding: bzip2\n"),
                                  {"line 7", "'bzip2'", "supported: raw, gzip"});
    expectError<vdbc::InputError>(load("NRRD0004\ndimension: 3\ntype: int64\nsizes: 3 4 5\n"
                                       "endian: little\nencoding: raw\ndata file: x.raw\n"),
                                  {"line 3", "64-bit"});
    expectError<vdbc::InputError>(load(base + "sizes: 3 4 5\nencoding: raw\n"
                                              "space directions: (1,0.5,0) (0,1,0) (0,0,1)\n"),
                                  {"line 8", "not diagonal"});
    expectError<vdbc::InputError>(load(base + "sizes: 3 4 5\nencoding: raw\nsizes: 3 4 5\n"),
                                  {"line 8", "repeats the field of line 6"});
    // data of the wrong size: both numbers
    expectError<vdbc::InputError>(load(base + "sizes: 3 4 6\nencoding: raw\n"),
                                  {"holds 120 bytes", "needs 144"});
    // missing data file: named, with the header that names it
    expectError<vdbc::InputError>(load("NRRD0004\ndimension: 3\ntype: uchar\nsizes: 3 4 5\n"
                                       "encoding: raw\ndata file: nothere.raw\n"),
                                  {"nothere.raw", "no such file", "data file named by '" + path + "'"});
    // truncated gzip
    const std::string gz = dir.file("t.nrrd");
    writeFile(gz, "NRRD0004\ndimension: 3\ntype: ushort\nsizes: 3 4 5\nendian: little\nencoding: gzip\n\n");
    appendGzip(gz, arrayBytes(u16Case(), false));
    std::string bytes = vdbc::test::readFile(gz);
    writeFile(gz, bytes.substr(0, bytes.size() - 30));
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(gz, {}); }, {"'" + gz + "'", "gzip"});
}

// ------------------------------------------------------------------------------------------------
// NRRD edge cases (the format's definition, teem.sourceforge.net/nrrd/format.html: line skip and
// byte skip count from the start of the data, attached or detached; byte skip counts decompressed
// bytes and -1 means "the last bytes" for raw data only; "nan" is an unknown spacing; an axis
// with a space direction has no spacing; header lines may end in CRLF; 8-bit data needs no endian)

TEST(VolumeLoader, NrrdAttachedDataWithLineSkipCountsFromTheDataStart)
{
    // Two text lines between the header's blank line and the samples: skipped from there (from
    // the file start they would skip two header lines and misplace the data)
    TempDir dir;
    const std::string path = dir.file("ls.nrrd");
    writeFile(path, concat(std::string(kNrrdU16) + "encoding: raw\nline skip: 2\n\nfirst skipped line\nsecond\n",
                           arrayBytes(u16Case(), false)));
    expectArray345(vdbc::loadVolume(path, {}), u16Value);
    // ... and together with a byte skip after the lines
    writeFile(path, concat(std::string(kNrrdU16) + "encoding: raw\nline skip: 1\nbyte skip: 4\n\nline\nABCD",
                           arrayBytes(u16Case(), false)));
    expectArray345(vdbc::loadVolume(path, {}), u16Value);
}

TEST(VolumeLoader, NrrdGzipByteSkipCountsDecompressedBytes)
{
    // The gzip stream holds 7 bytes of preamble, then the samples: byte skip 7 skips them after
    // decompression (skipping 7 compressed bytes would break the stream), attached and detached
    TempDir dir;
    std::vector<unsigned char> data = {'p', 'r', 'e', 'a', 'm', 'b', 'l'};
    const auto samples = arrayBytes(u16Case(), false);
    data.insert(data.end(), samples.begin(), samples.end());
    const std::string attached = dir.file("bs.nrrd");
    writeFile(attached, std::string(kNrrdU16) + "encoding: gzip\nbyte skip: 7\n\n");
    appendGzip(attached, data);
    expectArray345(vdbc::loadVolume(attached, {}), u16Value);
    writeFile(dir.file("bs.raw.gz"), std::string());
    appendGzip(dir.file("bs.raw.gz"), data);
    const std::string detached = dir.file("bs.nhdr");
    writeFile(detached, std::string(kNrrdU16) + "encoding: gzip\nbyte skip: 7\ndata file: bs.raw.gz\n");
    expectArray345(vdbc::loadVolume(detached, {}), u16Value);
    // byte skip -1 ("the last bytes of the file") is defined for raw data only
    writeFile(detached, std::string(kNrrdU16) + "encoding: gzip\nbyte skip: -1\ndata file: bs.raw.gz\n");
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(detached, {}); },
                                  {"'" + detached + "' line 10: 'byte skip: -1'", "-1 needs encoding raw"});
}

TEST(VolumeLoader, NrrdSpacingsNanIsAnUnknownSpacingOfOne)
{
    TempDir dir;
    const std::string path = dir.file("nan.nrrd");
    writeFile(path, concat("NRRD0004\ndimension: 3\ntype: ushort\nsizes: 3 4 5\nendian: little\n"
                           "spacings: 0.5 nan 3\nencoding: raw\n\n",
                           arrayBytes(u16Case(), false)));
    const vdbc::Volume vol = vdbc::loadVolume(path, {});
    expectArray345(vol, u16Value);
    EXPECT_TRUE(openvdb::math::isApproxEqual(vol.grid->transform().voxelSize(), openvdb::Vec3d(0.5, 1, 3)))
        << vol.grid->transform().voxelSize();
}

TEST(VolumeLoader, NrrdSpacingsBesideSpaceDirectionsMustBeNan)
{
    // An axis with a space direction has no spacing (teem refuses a header that sets both):
    // "nan" spacings are fine and the directions give the voxel size; real ones are refused,
    // naming the line, rather than one of two contradicting sizes silently chosen
    TempDir dir;
    const std::string path = dir.file("both.nrrd");
    const std::string head = "NRRD0005\ndimension: 3\ntype: ushort\nsizes: 3 4 5\nendian: little\nspace: 3D-right-handed\n"
                             "space directions: (0.5,0,0) (0,2,0) (0,0,3)\n";
    writeFile(path, concat(head + "spacings: nan nan nan\nencoding: raw\n\n", arrayBytes(u16Case(), false)));
    const vdbc::Volume vol = vdbc::loadVolume(path, {});
    expectArray345(vol, u16Value);
    EXPECT_TRUE(openvdb::math::isApproxEqual(vol.grid->transform().voxelSize(), openvdb::Vec3d(0.5, 2, 3)));
    writeFile(path, concat(head + "spacings: 1 1 1\nencoding: raw\n\n", arrayBytes(u16Case(), false)));
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, {}); },
                                  {"'" + path + "' line 8: 'spacings: 1 1 1'", "space directions"});
}

TEST(VolumeLoader, NrrdFlippedAxesAreRefused)
{
    // A negative spacing in the space directions mirrors an axis, which the loader cannot
    // represent with a positive voxel size: refused, naming the line
    TempDir dir;
    const std::string path = dir.file("flip.nrrd");
    writeFile(path, concat("NRRD0005\ndimension: 3\ntype: ushort\nsizes: 3 4 5\nendian: little\n"
                           "space directions: (0.5,0,0) (0,-2,0) (0,0,3)\nencoding: raw\n\n",
                           arrayBytes(u16Case(), false)));
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, {}); },
                                  {"'" + path + "' line 6", "flipped axes are not supported"});
}

TEST(VolumeLoader, NrrdAndMetaImageHeadersWithCrlfLineEnds)
{
    // Every header line ends in "\r\n" (written on Windows), the NRRD's blank line too; the
    // attached samples start right after its "\n"
    TempDir dir;
    auto crlf = [](const std::string& text) {
        std::string out;
        for (char c : text) out += c == '\n' ? std::string("\r\n") : std::string(1, c);
        return out;
    };
    const std::string nrrd = dir.file("crlf.nrrd");
    writeFile(nrrd, concat(crlf(std::string(kNrrdU16) + "encoding: raw\n\n"), arrayBytes(u16Case(), false)));
    const vdbc::Volume a = vdbc::loadVolume(nrrd, {});
    expectArray345(a, u16Value);
    EXPECT_TRUE(openvdb::math::isApproxEqual(a.grid->transform().voxelSize(), openvdb::Vec3d(0.5, 2, 3)));
    writeFile(dir.file("crlf.raw"), arrayBytes(u16Case(), false));
    writeFile(dir.file("crlf.nhdr"), crlf(std::string(kNrrdU16) + "encoding: raw\ndata file: crlf.raw\n"));
    expectArray345(vdbc::loadVolume(dir.file("crlf.nhdr"), {}), u16Value);
    const std::string mha = dir.file("crlf.mha");
    writeFile(mha, concat(crlf(std::string(kMhdU16Text) + "ElementDataFile = LOCAL\n"), arrayBytes(u16Case(), false)));
    const vdbc::Volume m = vdbc::loadVolume(mha, {});
    expectArray345(m, u16Value);
    EXPECT_TRUE(openvdb::math::isApproxEqual(m.grid->transform().voxelSize(), openvdb::Vec3d(0.5, 2, 3)));
}

TEST(VolumeLoader, EightBitDataNeedsNoEndian)
{
    // Byte order is meaningless for 1-byte samples: no "endian" field (NRRD) is needed
    TempDir dir;
    const TypeCase u8 = typeCases()[0];
    const TypeCase i8 = typeCases()[1];
    const std::string path = dir.file("u8.nrrd");
    writeFile(path, concat("NRRD0004\ndimension: 3\ntype: uchar\nsizes: 3 4 5\nencoding: raw\n\n", arrayBytes(u8, false)));
    expectArray345(vdbc::loadVolume(path, {}), u8.value);
    writeFile(path, concat("NRRD0004\ndimension: 3\ntype: signed char\nsizes: 3 4 5\nencoding: gzip\n\n",
                           std::vector<unsigned char>{}));
    appendGzip(path, arrayBytes(i8, false));
    expectArray345(vdbc::loadVolume(path, {}), i8.value);
    // ... while 16-bit data without it is refused
    writeFile(path, concat("NRRD0004\ndimension: 3\ntype: ushort\nsizes: 3 4 5\nencoding: raw\n\n",
                           arrayBytes(u16Case(), false)));
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, {}); }, {"endian"});
}

// ------------------------------------------------------------------------------------------------
// MetaImage

const char* kMhdU16 = "ObjectType = Image\n"
                      "NDims = 3\n"
                      "DimSize = 3 4 5\n"
                      "ElementSpacing = 0.5 2 3\n"
                      "Offset = 10 -1 0.25\n"
                      "ElementType = MET_USHORT\n";

TEST(VolumeLoader, MetaImageLocalDetachedCompressedAndMsb)
{
    TempDir dir;
    const auto le = arrayBytes(u16Case(), false);
    // LOCAL: data right after the header in an .mha
    writeFile(dir.file("a.mha"), concat(std::string(kMhdU16) + "ElementDataFile = LOCAL\n", le));
    const vdbc::Volume local = vdbc::loadVolume(dir.file("a.mha"), {});
    expectArray345(local, u16Value);
    EXPECT_EQ(local.format, "mhd");
    const auto& xf = local.grid->transform();
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.indexToWorld(openvdb::Vec3d(0, 0, 0)), openvdb::Vec3d(10, -1, 0.25)));
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.voxelSize(), openvdb::Vec3d(0.5, 2, 3)));

    // detached, with a big-endian HeaderSize-prefixed data file
    writeFile(dir.file("b.raw"), concat("12345", arrayBytes(u16Case(), true)));
    writeFile(dir.file("b.mhd"), std::string(kMhdU16) + "ElementByteOrderMSB = True\nHeaderSize = 5\n"
                                                        "ElementDataFile = b.raw\n");
    expectArray345(vdbc::loadVolume(dir.file("b.mhd"), {}), u16Value);

    // HeaderSize -1: data at the end; BinaryDataByteOrderMSB spelling
    writeFile(dir.file("c.raw"), concat("whatever", le));
    writeFile(dir.file("c.mhd"), std::string(kMhdU16) + "BinaryDataByteOrderMSB = False\nHeaderSize = -1\n"
                                                        "ElementDataFile = c.raw\n");
    expectArray345(vdbc::loadVolume(dir.file("c.mhd"), {}), u16Value);

    // CompressedData: zlib stream, LOCAL and detached
    writeFile(dir.file("z.mha"), concat(std::string(kMhdU16) + "CompressedData = True\nElementDataFile = LOCAL\n",
                                        zlibCompress(le)));
    expectArray345(vdbc::loadVolume(dir.file("z.mha"), {}), u16Value);
    writeFile(dir.file("z.zraw"), zlibCompress(le));
    writeFile(dir.file("z.mhd"), std::string(kMhdU16) + "CompressedData = True\nElementDataFile = z.zraw\n");
    expectArray345(vdbc::loadVolume(dir.file("z.mhd"), {}), u16Value);

    // ElementSize stands in for a missing ElementSpacing; identity TransformMatrix is fine
    writeFile(dir.file("d.mha"),
              concat("NDims = 3\nDimSize = 3 4 5\nElementSize = 4 4 4\nTransformMatrix = 1 0 0 0 1 0 0 0 1\n"
                     "ElementNumberOfChannels = 1\nElementType = MET_USHORT\nElementDataFile = LOCAL\n", le));
    EXPECT_TRUE(openvdb::math::isApproxEqual(vdbc::loadVolume(dir.file("d.mha"), {}).grid->transform().voxelSize(),
                                             openvdb::Vec3d(4, 4, 4)));
}

TEST(VolumeLoader, MetaImageElementTypes)
{
    TempDir dir;
    const char* names[] = {"MET_UCHAR", "MET_CHAR", "MET_USHORT", "MET_SHORT",
                           "MET_UINT", "MET_INT", "MET_FLOAT", "MET_DOUBLE"};
    const auto cases = typeCases();
    for (size_t t = 0; t < cases.size(); ++t) {
        SCOPED_TRACE(names[t]);
        writeFile(dir.file("t.mha"), concat(std::string("NDims = 3\nDimSize = 3 4 5\nElementType = ") + names[t] +
                                                "\nElementDataFile = LOCAL\n",
                                            arrayBytes(cases[t], false)));
        expectArray345(vdbc::loadVolume(dir.file("t.mha"), {}), cases[t].value);
    }
}

TEST(VolumeLoader, MetaImageRefusals)
{
    TempDir dir;
    const std::string path = dir.file("x.mhd");
    writeFile(dir.file("x.raw"), arrayBytes(u16Case(), false));
    auto load = [&](const std::string& text) {
        return [text, path] { writeFile(path, text); vdbc::loadVolume(path, {}); };
    };
    expectError<vdbc::InputError>(load("NDims = 3\nDimSize 3 4 5\n"),
                                  {"'" + path + "' line 2: 'DimSize 3 4 5'", "Key = Value"});
    expectError<vdbc::InputError>(load("NDims = 3\nDimSize = 3 4\nElementType = MET_USHORT\nElementDataFile = x.raw\n"),
                                  {"line 2", "needs 3 sizes"});
    expectError<vdbc::InputError>(load("NDims = 3\nDimSize = 3 4 5\nElementType = MET_LONG_LONG\n"
                                       "ElementDataFile = x.raw\n"),
                                  {"line 3", "MET_LONG_LONG", "MET_UCHAR"});
    expectError<vdbc::InputError>(load("NDims = 3\nDimSize = 3 4 5\nElementNumberOfChannels = 3\n"
                                       "ElementType = MET_USHORT\nElementDataFile = x.raw\n"),
                                  {"line 3", "must be 1"});
    expectError<vdbc::InputError>(load("NDims = 3\nDimSize = 3 4 5\nTransformMatrix = 0 1 0 1 0 0 0 0 1\n"
                                       "ElementType = MET_USHORT\nElementDataFile = x.raw\n"),
                                  {"line 3", "not the identity"});
    expectError<vdbc::InputError>(load("NDims = 3\nDimSize = 3 4 5\n"),
                                  {"lacks the required fields ElementType, ElementDataFile"});
    expectError<vdbc::InputError>(load("ObjectType = Image\nNDims = 2\nDimSize = 3 4\n"),
                                  {"line 2: 'NDims = 2' must be 3"});
    expectError<vdbc::InputError>(load("NDims = 3\nDimSize = 3 4 6\nElementType = MET_USHORT\nElementDataFile = x.raw\n"),
                                  {"holds 120 bytes", "needs 144"});
}

TEST(VolumeLoader, MetaImageHeaderSizeMinusOneWithCompressedDataIsRefused)
{
    // HeaderSize -1 means "the samples are the file's last bytes", which a compressed stream of
    // unknown length cannot be: refused, naming the line, for LOCAL and detached data
    TempDir dir;
    const auto z = zlibCompress(arrayBytes(u16Case(), false));
    writeFile(dir.file("z.mha"), concat(std::string(kMhdU16) + "CompressedData = True\nHeaderSize = -1\n"
                                                               "ElementDataFile = LOCAL\n", z));
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(dir.file("z.mha"), {}); },
                                  {"'" + dir.file("z.mha") + "' line 8: 'HeaderSize = -1'",
                                   "-1 cannot be used with CompressedData = True"});
    writeFile(dir.file("z.zraw"), z);
    writeFile(dir.file("z.mhd"), std::string(kMhdU16) + "HeaderSize = -1\nCompressedData = True\n"
                                                        "ElementDataFile = z.zraw\n");
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(dir.file("z.mhd"), {}); },
                                  {"line 7: 'HeaderSize = -1'", "CompressedData"});
}

TEST(VolumeLoader, MetaImageAndNrrdKeysInLowerCase)
{
    // MetaImage keys and NRRD field names are matched without regard to case
    TempDir dir;
    const auto le = arrayBytes(u16Case(), false);
    writeFile(dir.file("lc.mha"), concat("objecttype = Image\nndims = 3\ndimsize = 3 4 5\nelementspacing = 0.5 2 3\n"
                                         "offset = 10 -1 0.25\nelementtype = met_ushort\nelementbyteordermsb = false\n"
                                         "elementdatafile = local\n",
                                         le));
    const vdbc::Volume m = vdbc::loadVolume(dir.file("lc.mha"), {});
    expectArray345(m, u16Value);
    EXPECT_TRUE(openvdb::math::isApproxEqual(m.grid->transform().voxelSize(), openvdb::Vec3d(0.5, 2, 3)));
    EXPECT_TRUE(openvdb::math::isApproxEqual(m.grid->transform().indexToWorld(openvdb::Vec3d(0, 0, 0)),
                                             openvdb::Vec3d(10, -1, 0.25)));
    writeFile(dir.file("lc.nrrd"), concat("NRRD0004\nDimension: 3\nTYPE: unsigned short\nSizes: 3 4 5\nEndian: little\n"
                                          "Spacings: 0.5 2 3\nEncoding: raw\n\n",
                                          le));
    const vdbc::Volume n = vdbc::loadVolume(dir.file("lc.nrrd"), {});
    expectArray345(n, u16Value);
    EXPECT_TRUE(openvdb::math::isApproxEqual(n.grid->transform().voxelSize(), openvdb::Vec3d(0.5, 2, 3)));
}

// ------------------------------------------------------------------------------------------------
// Shipped volumes against their sidecars

TEST(VolumeLoader, ShippedHeadsqNrrd)
{
    const auto side = readSidecar(kVolumes + "headsq_quarter_64x64x93_uint16le.txt");
    const auto dims = numbersIn(side.at("dims"));
    const auto spacing = numbersIn(side.at("spacing"));
    const auto range = numbersIn(side.at("value_range"));
    ASSERT_EQ(dims.size(), 3u);
    const vdbc::Volume vol = vdbc::loadVolume(kVolumes + "headsq_quarter_64x64x93_uint16le.nhdr", {});
    EXPECT_EQ(vol.isBBox, openvdb::CoordBBox(Coord(0), Coord(int(dims[0]) - 1, int(dims[1]) - 1, int(dims[2]) - 1)));
    EXPECT_TRUE(openvdb::math::isApproxEqual(vol.grid->transform().voxelSize(),
                                             openvdb::Vec3d(spacing[0], spacing[1], spacing[2])));
    EXPECT_EQ(vol.minValue, float(range[0]));
    EXPECT_EQ(vol.maxValue, float(range[1]));
    EXPECT_EQ(vol.format, "nrrd");
}

TEST(VolumeLoader, ShippedHeadMRMetaImage)
{
    const auto side = readSidecar(kVolumes + "HeadMRVolume_48x62x42_uint8.txt");
    const auto dims = numbersIn(side.at("dims"));
    const auto spacing = numbersIn(side.at("spacing"));
    const auto range = numbersIn(side.at("value_range"));
    const vdbc::Volume vol = vdbc::loadVolume(kVolumes + "HeadMRVolume_48x62x42_uint8.mhd", {});
    EXPECT_EQ(vol.isBBox, openvdb::CoordBBox(Coord(0), Coord(int(dims[0]) - 1, int(dims[1]) - 1, int(dims[2]) - 1)));
    EXPECT_TRUE(openvdb::math::isApproxEqual(vol.grid->transform().voxelSize(),
                                             openvdb::Vec3d(spacing[0], spacing[1], spacing[2])));
    EXPECT_EQ(vol.minValue, float(range[0]));
    EXPECT_EQ(vol.maxValue, float(range[1]));
    EXPECT_EQ(vol.format, "mhd");
}

/// Write the volume's isBBox values as u8, x fastest, to @a path.
void writeU8(const vdbc::Volume& vol, const std::string& path)
{
    const auto& b = vol.isBBox;
    std::vector<unsigned char> out;
    for (int k = b.min().z(); k <= b.max().z(); ++k)
        for (int j = b.min().y(); j <= b.max().y(); ++j)
            for (int i = b.min().x(); i <= b.max().x(); ++i)
                out.push_back(static_cast<unsigned char>(valueAt(vol, i, j, k)));
    writeFile(path, out);
}

TEST(VolumeLoader, ShippedHipip68MatchesSidecarSha256)
{
    const auto side = readSidecar(kVolumes + "hipip_ironProt_68x68x68_uint8.txt");
    const auto range = numbersIn(side.at("value_range"));
    const vdbc::Volume vol = vdbc::loadVolume(kVolumes + "hipip_ironProt_68x68x68_uint8.raw",
                                              rawOptions({68, 68, 68}, vdbc::ScalarType::U8));
    EXPECT_EQ(vol.isBBox, openvdb::CoordBBox(Coord(0), Coord(67)));
    EXPECT_EQ(vol.minValue, float(range[0]));
    EXPECT_EQ(vol.maxValue, float(range[1]));
    TempDir dir;
    writeU8(vol, dir.file("back.raw"));
    EXPECT_EQ(sha256Of(dir.file("back.raw")), side.at("sha256"));
}

TEST(VolumeLoader, ShippedHipip64NrrdHeaderMatchesRaw)
{
    const auto side = readSidecar(kVolumes + "hipip_ironProt_64x64x64_uint8.txt");
    const vdbc::Volume vol = vdbc::loadVolume(kVolumes + "hipip_ironProt_64x64x64_uint8.nhdr", {});
    EXPECT_EQ(vol.isBBox, openvdb::CoordBBox(Coord(0), Coord(63)));
    TempDir dir;
    writeU8(vol, dir.file("back.raw"));
    EXPECT_EQ(sha256Of(dir.file("back.raw")), side.at("sha256"));
}

TEST(VolumeLoader, ShippedCortexSmokeFog)
{
    const vdbc::Volume vol = vdbc::loadVolume(kVolumes + "cortex_smoke_fog.vdb", {});
    // cortex_smoke_fog.txt: 1049275 active voxels, bbox (1,2,1) -> (111,223,112), values 1.0e-5 .. 5.71
    EXPECT_EQ(vol.grid->activeVoxelCount(), 1049275u);
    EXPECT_EQ(vol.isBBox, openvdb::CoordBBox(Coord(1, 2, 1), Coord(111, 223, 112)));
    EXPECT_NEAR(vol.minValue, 1.0e-5, 0.5e-5);
    EXPECT_NEAR(vol.maxValue, 5.71, 0.01);
    EXPECT_EQ(vol.gridName, "density");
    EXPECT_EQ(vol.format, "vdb");
    EXPECT_EQ(vol.sourceType, "half");
    EXPECT_NEAR(vol.grid->voxelSize()[0], 0.47619, 1e-5);
}

TEST(VolumeLoader, ShippedLevelSetRefusedThenConvertedWithFog)
{
    const std::string path = kVolumes + "cortex_sphere_levelset.vdb";
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, {}); },
                                  {"'ls_sphere'", "level set", "--levelset fog"});
    vdbc::LoadOptions opts;
    opts.levelSet = vdbc::LevelSetPolicy::Fog;
    const vdbc::Volume vol = vdbc::loadVolume(path, opts);
    EXPECT_TRUE(vol.convertedFromLevelSet);
    EXPECT_EQ(vol.grid->getGridClass(), openvdb::GRID_FOG_VOLUME);
    EXPECT_EQ(vol.maxValue, 1.0f); // interior
    EXPECT_GE(vol.minValue, 0.0f);
    EXPECT_EQ(vol.grid->tree().getValue(Coord(0, 0, 0)), 1.0f);  // centre of the sphere
    EXPECT_EQ(vol.grid->tree().getValue(Coord(80, 0, 0)), 0.0f); // outside (radius ~62)
}

double marschnerLobb(double x, double y, double z)
{
    const double pi = 3.14159265358979323846, fM = 6.0, alpha = 0.25;
    const double r = std::sqrt(x * x + y * y);
    return (1.0 - std::sin(pi * z / 2.0) + alpha * (1.0 + std::cos(2.0 * pi * fM * std::cos(pi * r / 2.0)))) /
           (2.0 * (1.0 + alpha));
}

TEST(VolumeLoader, ShippedMarschnerLobb)
{
    const vdbc::Volume vol = vdbc::loadVolume(kVolumes + "marschner_lobb_41.vdb", {});
    EXPECT_EQ(vol.isBBox, openvdb::CoordBBox(Coord(0), Coord(40)));
    EXPECT_EQ(vol.grid->activeVoxelCount(), 41u * 41u * 41u);
    EXPECT_EQ(vol.gridName, "density");
    EXPECT_EQ(vol.grid->getGridClass(), openvdb::GRID_FOG_VOLUME);
    const auto& xf = vol.grid->transform();
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.indexToWorld(openvdb::Vec3d(0, 0, 0)), openvdb::Vec3d(-1, -1, -1)));
    EXPECT_TRUE(openvdb::math::isApproxEqual(xf.indexToWorld(openvdb::Vec3d(40, 40, 40)), openvdb::Vec3d(1, 1, 1)));
    for (const Coord& c : {Coord(0, 0, 0), Coord(20, 20, 20), Coord(40, 40, 40), Coord(3, 17, 29),
                           Coord(40, 0, 11), Coord(25, 31, 5)}) {
        const double x = -1 + 0.05 * c.x(), y = -1 + 0.05 * c.y(), z = -1 + 0.05 * c.z();
        EXPECT_NEAR(vol.grid->tree().getValue(c), marschnerLobb(x, y, z), 1e-6) << c;
    }
    // centre: r = 0, z = 0 -> (1 + 0.25 * 2) / 2.5 = 0.6
    EXPECT_NEAR(vol.grid->tree().getValue(Coord(20, 20, 20)), 0.6, 1e-6);
}

TEST(VolumeLoader, ShippedCube4)
{
    const vdbc::Volume vol = vdbc::loadVolume(kVolumes + "cube_4x4x4.vdb", {});
    EXPECT_EQ(vol.isBBox, openvdb::CoordBBox(Coord(0), Coord(3)));
    EXPECT_EQ(vol.grid->activeVoxelCount(), 64u);
    EXPECT_TRUE(openvdb::math::isApproxEqual(vol.grid->voxelSize(), openvdb::Vec3d(1, 1, 1)));
    EXPECT_TRUE(openvdb::math::isApproxEqual(vol.grid->transform().indexToWorld(openvdb::Vec3d(0, 0, 0)),
                                             openvdb::Vec3d(0, 0, 0)));
    for (int z = 0; z < 4; ++z)
        for (int y = 0; y < 4; ++y)
            for (int x = 0; x < 4; ++x)
                EXPECT_FLOAT_EQ(valueAt(vol, x, y, z), float((x + 2 * y + 4 * z + 1) / 22.0));
    EXPECT_FLOAT_EQ(vol.minValue, 1.0f / 22.0f);
    EXPECT_FLOAT_EQ(vol.maxValue, 1.0f);
}

// ------------------------------------------------------------------------------------------------
// .vdb files written here

TEST(VolumeLoader, VdbLeavesAreReadInFullAndAsAnEagerReadReadsThem)
{
    // Every leaf is read when the grid is: none may be left out of core (bound to the file),
    // and every value, converted to float, must be what an eager read gives:
    // the shipped smoke (zip-compressed leaves), a half-float grid and a double grid (then
    // converted) written here, with leaves of many values and a second grid after the first
    TempDir dir;
    openvdb::initialize();
    auto wavy = [](openvdb::Coord c) {
        return float(std::sin(0.37 * c.x()) * std::cos(0.21 * c.y()) + 0.01 * c.z());
    };
    auto half = openvdb::FloatGrid::create(0.0f);
    half->setName("half");
    half->setSaveFloatAsHalf(true);
    auto dbl = openvdb::DoubleGrid::create(0.0);
    dbl->setName("dbl");
    for (int x = -20; x < 20; ++x)
        for (int y = 0; y < 30; ++y)
            for (int z = 0; z < 17; z += 2) {
                half->tree().setValueOn(Coord(x, y, z), wavy(Coord(x, y, z)));
                dbl->tree().setValueOn(Coord(x, y, z), double(wavy(Coord(x, y, z))) / 3.0);
            }
    const std::string written = writeVdb(dir, "two.vdb", {half, dbl});
    const std::vector<std::pair<std::string, std::string>> cases = {
        {kVolumes + "cortex_smoke_fog.vdb", ""}, {written, "half"}, {written, "dbl"}};
    for (const auto& [path, gridName] : cases) {
        SCOPED_TRACE(path + " " + gridName);
        vdbc::LoadOptions o;
        o.gridName = gridName;
        const vdbc::Volume vol = vdbc::loadVolume(path, o);
        openvdb::io::File f(path);
        f.open(/*delayLoad=*/false);
        const openvdb::GridBase::Ptr eagerBase =
            f.readGrid(gridName.empty() ? f.beginName().gridName() : gridName);
        openvdb::FloatGrid::Ptr eager = openvdb::gridPtrCast<openvdb::FloatGrid>(eagerBase);
        if (auto d = openvdb::gridPtrCast<openvdb::DoubleGrid>(eagerBase)) {
            eager = openvdb::FloatGrid::create(float(d->background()));
            for (auto it = d->cbeginValueOn(); it; ++it) eager->tree().setValueOn(it.getCoord(), float(*it));
        }
        ASSERT_TRUE(eager);
        EXPECT_EQ(vol.grid->activeVoxelCount(), eager->activeVoxelCount());
        size_t leaves = 0;
        for (auto it = vol.grid->constTree().cbeginLeaf(); it; ++it) {
            EXPECT_FALSE(it->buffer().isOutOfCore()) << it->origin();
            ++leaves;
        }
        EXPECT_GT(leaves, 10u);
        auto acc = vol.grid->getConstAccessor();
        size_t differ = 0;
        for (auto it = eager->cbeginValueOn(); it; ++it) {
            const float v = acc.getValue(it.getCoord());
            differ += std::memcmp(&v, &*it, sizeof v) != 0 || !acc.isValueOn(it.getCoord());
        }
        EXPECT_EQ(differ, 0u);
    }
}

/// Every leaf of @a loaded against the same leaf of an eager read (io::File without delayed
/// loading) of @a path's grid @a name: the same value mask and the same bits for all 512
/// values, active and inactive. @a loaded is a float grid: the eager grid's values are cast.
template<class GridT>
size_t leavesDifferingFromEagerRead(const openvdb::FloatGrid& loaded, const std::string& path,
                                    const std::string& name)
{
    openvdb::io::File f(path);
    f.open(/*delayLoad=*/false);
    const auto eager = openvdb::gridPtrCast<GridT>(f.readGrid(name));
    if (!eager) return size_t(-1);
    size_t differ = 0, leaves = 0;
    for (auto it = eager->constTree().cbeginLeaf(); it; ++it, ++leaves) {
        const auto* leaf = loaded.constTree().probeConstLeaf(it->origin());
        if (!leaf || leaf->getValueMask() != it->getValueMask()) {
            ++differ;
            continue;
        }
        for (openvdb::Index i = 0; i < 512; ++i) {
            const float want = float(it->getValue(i)), got = leaf->getValue(i);
            if (std::memcmp(&want, &got, sizeof want) != 0) {
                ++differ;
                break;
            }
        }
    }
    return leaves == loaded.constTree().leafCount() ? differ : size_t(-2);
}

TEST(VolumeLoader, VdbLeavesOfEveryRecordLayoutAndCompressionComeBackAsWritten)
{
    // Every way io::writeCompressedValues can store a leaf must pass the structure checks
    // (io/vdb/VdbStructure.h) and come back with the values written, every value of every
    // leaf, converted to float as an eager read's values are. The leaves below hold inactive values that are
    // the background, minus the background, one other value, two other values, and more than
    // two (each a different record layout), in every compression io::File writes.
    TempDir dir;
    openvdb::initialize();
    using openvdb::Coord;
    // Leaf k (origin (16k, 0, 0)): voxel i active with value unit * (1 + i) when i % 3 == 0,
    // inactive otherwise with the value inactiveValue(k, i, background)
    auto inactiveValue = [](int k, int i, double bg) -> double {
        switch (k) {
        case 1: return -bg;                                // all minus the background
        case 2: return 7;                                  // all one other value
        case 3: return i % 2 ? bg : -bg;                   // selected: +-background
        case 4: return i % 2 ? bg : 7;                     // selected: background and one other
        case 5: return i % 2 ? 7 : 9;                      // selected: two others
        case 6: return i % 3 == 1 ? bg : (i % 2 ? 7 : 9); // three: every value stored
        case 9: return i % 2 ? 7 : 9;                      // no active voxel: two others
        case 10: return 7;                                 // (whole words inactive) one other
        default: return bg;                                // the background
        }
    };
    // 0-6 as above, 7 all active, 8 one active voxel, 9 none, 10 one mask word all active
    // (i in [64, 128)), three none (i < 64, [128, 256)) and the rest in part
    constexpr int kLeaves = 11;
    auto voxel = [](int k, int i) { return Coord(16 * k + (i >> 6), (i >> 3) & 7, i & 7); };
    auto active = [](int k, int i) {
        return k == 7 || (k == 8 ? i == 5 : k == 9 ? false : k == 10 ? (i >= 64 && i < 128) || (i >= 256 && i % 5 == 0) : i % 3 == 0);
    };
    auto fill = [&](auto& grid, double unit) {
        using V = typename std::decay_t<decltype(grid)>::ValueType;
        auto acc = grid.getAccessor();
        for (int k = 0; k < kLeaves; ++k)
            for (int i = 0; i < 512; ++i) {
                if (active(k, i)) acc.setValueOn(voxel(k, i), V(unit * (1 + i)));
                else acc.setValueOff(voxel(k, i), V(inactiveValue(k, i, double(grid.background()))));
            }
    };
    auto f = openvdb::FloatGrid::create(0.5f);
    f->setName("f");
    fill(*f, 0.25);
    auto h = openvdb::FloatGrid::create(0.5f);
    h->setName("h");
    h->setSaveFloatAsHalf(true); // every value here is exact in 16 bits
    fill(*h, 0.25);
    auto d = openvdb::DoubleGrid::create(0.5);
    d->setName("d");
    fill(*d, 0.125);
    auto i32 = openvdb::Int32Grid::create(2);
    i32->setName("i32");
    fill(*i32, 3.0);
    auto i64 = openvdb::Int64Grid::create(2);
    i64->setName("i64");
    fill(*i64, double(int64_t(1) << 33));

    using C = uint32_t;
    const std::vector<std::pair<std::string, C>> compressions = {
        {"blosc", C(openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK)},
        {"zip", C(openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK)},
        {"mask", C(openvdb::io::COMPRESS_ACTIVE_MASK)},
        {"none", C(openvdb::io::COMPRESS_NONE)}};
    for (const auto& [label, compression] : compressions) {
        const std::string path = dir.file(label + ".vdb");
        openvdb::io::File out(path);
        out.setCompression(compression);
        out.write({f, h, d, i32, i64});
        out.close();
        for (const std::string name : {"f", "h", "d", "i32", "i64"}) {
            SCOPED_TRACE(label + " " + name);
            vdbc::LoadOptions o;
            o.gridName = name;
            const vdbc::Volume vol = vdbc::loadVolume(path, o);
            EXPECT_EQ(vol.grid->constTree().leafCount(), size_t(kLeaves));
            size_t differ = 0;
            if (name == "d") differ = leavesDifferingFromEagerRead<openvdb::DoubleGrid>(*vol.grid, path, name);
            else if (name == "i32") differ = leavesDifferingFromEagerRead<openvdb::Int32Grid>(*vol.grid, path, name);
            else if (name == "i64") differ = leavesDifferingFromEagerRead<openvdb::Int64Grid>(*vol.grid, path, name);
            else differ = leavesDifferingFromEagerRead<openvdb::FloatGrid>(*vol.grid, path, name);
            EXPECT_EQ(differ, 0u);
            // And against the values written, independently of OpenVDB's reader
            const double unit = name == "d" ? 0.125 : name == "i32" ? 3.0 : name == "i64" ? double(int64_t(1) << 33) : 0.25;
            const double bg = name[0] == 'i' ? 2.0 : 0.5;
            auto acc = vol.grid->getConstAccessor();
            size_t wrong = 0;
            for (int k = 0; k < kLeaves; ++k)
                for (int i = 0; i < 512; ++i) {
                    const float want = float(active(k, i) ? unit * (1 + i) : inactiveValue(k, i, bg));
                    wrong += acc.getValue(voxel(k, i)) != want || acc.isValueOn(voxel(k, i)) != active(k, i);
                }
            EXPECT_EQ(wrong, 0u);
        }
    }

    // A leaf whose record disagrees with the topology (a bit of the last leaf's value mask
    // flipped in its record; without compression every value is stored, so the records'
    // lengths still add up): a damaged file (OpenVDB's eager and delayed reads would disagree
    // on that voxel), refused naming the file and the leaf
    {
        const std::string path = dir.file("flipped.vdb");
        openvdb::io::File out(path);
        out.setCompression(openvdb::io::COMPRESS_NONE);
        out.write({f});
        out.close();
        vdbc::test::flipLastLeafRecordMaskBits(path, 0x02); // voxel 1, inactive in the topology
        vdbc::LoadOptions o;
        o.gridName = "f";
        expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, o); },
                                      {"'" + path + "'", "leaf " + std::to_string(kLeaves - 1) +
                                                             "'s value mask in its buffer is not the one in the topology"});
    }

    // An instance (its tree is another grid's, written once): its parent's records checked,
    // the same values
    auto twin = f->copyGrid(); // shares f's tree
    twin->setName("twin");
    const std::string path = dir.file("instance.vdb");
    openvdb::io::File(path).write({f, twin});
    vdbc::LoadOptions o;
    o.gridName = "twin";
    const vdbc::Volume vol = vdbc::loadVolume(path, o);
    EXPECT_EQ(vol.grid->constTree().leafCount(), size_t(kLeaves));
    EXPECT_EQ(leavesDifferingFromEagerRead<openvdb::FloatGrid>(*vol.grid, path, "twin"), 0u);
    o.gridName = "f";
    EXPECT_EQ(vdbc::loadVolume(path, o).grid->constTree().leafCount(), size_t(kLeaves));
}

TEST(VolumeLoader, VdbScalarGridsConvertedToFloat)
{
    TempDir dir;
    openvdb::initialize();
    auto vec = openvdb::Vec3SGrid::create();
    vec->setName("velocity");
    vec->tree().setValueOn(Coord(1, 1, 1), openvdb::Vec3s(1, 2, 3));
    auto f = openvdb::FloatGrid::create(0.0f);
    f->setName("f");
    f->tree().setValueOn(Coord(1, 2, 3), 0.75f);
    f->tree().setValueOn(Coord(-4, 0, 9), 2.5f);
    f->setTransform(openvdb::math::Transform::createLinearTransform(0.25));
    auto d = openvdb::DoubleGrid::create(0.5);
    d->setName("d");
    d->tree().setValueOn(Coord(0, 0, 0), 1.25);
    d->tree().setValueOn(Coord(5, 6, 7), -3.5);
    d->tree().setValueOn(Coord(9, 9, 9), 0.5); // active but equal to the background
    auto xf = openvdb::math::Transform::createLinearTransform(2.0);
    xf->postTranslate(openvdb::Vec3d(1, 2, 3));
    d->setTransform(xf);
    auto i32 = openvdb::Int32Grid::create(0);
    i32->setName("i32");
    i32->tree().setValueOn(Coord(2, 2, 2), 7);
    i32->tree().setValueOn(Coord(3, 2, 2), -9);
    i32->tree().addTile(1, Coord(64, 0, 0), 4, true); // an active 8^3 tile
    auto i64 = openvdb::Int64Grid::create(0);
    i64->setName("i64");
    i64->tree().setValueOn(Coord(1, 0, 0), int64_t(1) << 40);
    const std::string path = writeVdb(dir, "g.vdb", {vec, f, d, i32, i64});

    // default: the first scalar grid, "f"
    const vdbc::Volume vf = vdbc::loadVolume(path, {});
    EXPECT_EQ(vf.gridName, "f");
    EXPECT_EQ(vf.sourceType, "float");
    EXPECT_EQ(valueAt(vf, 1, 2, 3), 0.75f);
    EXPECT_EQ(vf.isBBox, openvdb::CoordBBox(Coord(-4, 0, 3), Coord(1, 2, 9)));
    EXPECT_EQ(vf.minValue, 0.75f);
    EXPECT_EQ(vf.maxValue, 2.5f);
    EXPECT_DOUBLE_EQ(vf.grid->voxelSize()[0], 0.25);

    vdbc::LoadOptions o;
    o.gridName = "d";
    const vdbc::Volume vd = vdbc::loadVolume(path, o);
    EXPECT_EQ(vd.sourceType, "double");
    EXPECT_EQ(vd.grid->background(), 0.5f);
    EXPECT_EQ(vd.grid->activeVoxelCount(), 3u);
    EXPECT_EQ(valueAt(vd, 0, 0, 0), 1.25f);
    EXPECT_EQ(valueAt(vd, 5, 6, 7), -3.5f);
    EXPECT_EQ(valueAt(vd, 100, 100, 100), 0.5f);
    EXPECT_EQ(vd.minValue, -3.5f);
    EXPECT_EQ(vd.maxValue, 1.25f);
    EXPECT_TRUE(openvdb::math::isApproxEqual(vd.grid->transform().indexToWorld(openvdb::Vec3d(1, 1, 1)),
                                             openvdb::Vec3d(3, 4, 5)));
    EXPECT_EQ(vd.grid->getName(), "d");

    o.gridName = "i32";
    const vdbc::Volume vi = vdbc::loadVolume(path, o);
    EXPECT_EQ(vi.sourceType, "int32");
    EXPECT_EQ(vi.grid->activeVoxelCount(), 2u + 512u);
    EXPECT_EQ(vi.grid->tree().activeTileCount(), 1u);
    EXPECT_EQ(valueAt(vi, 3, 2, 2), -9.0f);
    EXPECT_EQ(valueAt(vi, 70, 7, 7), 4.0f);
    EXPECT_EQ(vi.minValue, -9.0f);
    EXPECT_EQ(vi.maxValue, 7.0f);
    EXPECT_EQ(vi.isBBox, openvdb::CoordBBox(Coord(2, 0, 0), Coord(71, 7, 7)));

    o.gridName = "i64";
    const vdbc::Volume vl = vdbc::loadVolume(path, o);
    EXPECT_EQ(vl.sourceType, "int64");
    EXPECT_EQ(valueAt(vl, 1, 0, 0), 1099511627776.0f);

    // not a scalar grid / unknown name: the message lists the grids with their types
    o.gridName = "velocity";
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, o); }, {"'velocity'", "vec3s", "'f' (float"});
    o.gridName = "nope";
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, o); },
                                  {"no grid named 'nope'", "'velocity' (vec3s", "'f' (float", "'d' (double",
                                   "'i32' (int32", "'i64' (int64"});
}

TEST(VolumeLoader, VdbLevelSetWrittenHere)
{
    TempDir dir;
    openvdb::initialize();
    auto ls = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(5.0f, openvdb::Vec3f(0), 0.5f);
    ls->setName("sphere");
    const std::string path = writeVdb(dir, "ls.vdb", {ls});
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, {}); },
                                  {"'" + path + "' grid 'sphere' is a level set", "--levelset fog"});
    vdbc::LoadOptions o;
    o.levelSet = vdbc::LevelSetPolicy::Fog;
    const vdbc::Volume vol = vdbc::loadVolume(path, o);
    EXPECT_TRUE(vol.convertedFromLevelSet);
    EXPECT_EQ(valueAt(vol, 0, 0, 0), 1.0f);
    EXPECT_EQ(valueAt(vol, 30, 0, 0), 0.0f);
    EXPECT_EQ(vol.maxValue, 1.0f);
}

// ------------------------------------------------------------------------------------------------
// Bad input

TEST(VolumeLoader, MissingAndUnreadableFiles)
{
    TempDir dir;
    for (const char* name : {"none.vdb", "none.raw", "none.nrrd", "none.mhd"}) {
        expectError<vdbc::InputError>([&] { vdbc::loadVolume(dir.file(name), {}); },
                                      {"'" + dir.file(name) + "'", "no such file"});
    }
    if (::geteuid() == 0) {
        std::printf("[ info     ] running as root: chmod 000 sub-case skipped\n");
    } else {
        const std::string path = dir.file("locked.vdb");
        writeFile(path, std::string("x"));
        ::chmod(path.c_str(), 0);
        expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, {}); }, {"'" + path + "'", "Permission denied"});
    }
}

TEST(VolumeLoader, NotAVdbAndTruncatedVdb)
{
    TempDir dir;
    const std::string text = dir.file("x.vdb");
    writeFile(text, std::string("this is a text file, not a VDB\n"));
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(text, {}); },
                                  {"'" + text + "' is not a readable OpenVDB file ("});

    const std::string full = vdbc::test::readFile(kVolumes + "cortex_smoke_fog.vdb");
    const std::string half = dir.file("half.vdb");
    writeFile(half, full.substr(0, full.size() / 2));
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(half, {}); },
                                  {"'" + half + "' is not a readable OpenVDB file ("});
    const std::string tiny = dir.file("tiny.vdb");
    writeFile(tiny, full.substr(0, 40));
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(tiny, {}); },
                                  {"'" + tiny + "' is not a readable OpenVDB file ("});
}

TEST(VolumeLoader, VdbWithoutScalarGrid)
{
    TempDir dir;
    openvdb::initialize();
    auto vec = openvdb::Vec3SGrid::create();
    vec->setName("vel");
    vec->tree().setValueOn(Coord(0), openvdb::Vec3s(1, 0, 0));
    const std::string path = writeVdb(dir, "v.vdb", {vec});
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, {}); },
                                  {"'" + path + "' has no scalar grid", "'vel' (vec3s"});
}

TEST(VolumeLoader, VdbNonLinearTransformRefused)
{
    TempDir dir;
    openvdb::initialize();
    auto g = openvdb::FloatGrid::create(0.0f);
    g->setName("frustum");
    g->tree().setValueOn(Coord(1, 1, 1), 1.0f);
    g->setTransform(openvdb::math::Transform::createFrustumTransform(
        openvdb::BBoxd(openvdb::Vec3d(0), openvdb::Vec3d(10)), /*taper=*/0.5, /*depth=*/5.0));
    ASSERT_FALSE(g->transform().isLinear());
    const std::string path = writeVdb(dir, "f.vdb", {g});
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, {}); },
                                  {"'" + path + "' grid 'frustum' has a non-linear transform"});
}

TEST(VolumeLoader, RawNeedsOptionsAndMatchingSize)
{
    TempDir dir;
    const std::string path = dir.file("f.raw");
    writeFile(path, std::vector<unsigned char>(1000, 1));
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, {}); },
                                  {"'" + path + "'", "give --raw-dims X,Y,Z and --raw-type T (valid types: u8 i8 u16 i16 u32 i32 f32 f64)"});
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, rawOptions({10, 10, 11}, vdbc::ScalarType::U8)); },
                                  {"'" + path + "' holds 1000 bytes but --raw-dims 10,10,11 --raw-type u8 with offset 0 needs 1100"});
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, rawOptions({10, 10, 10}, vdbc::ScalarType::U16)); },
                                  {"holds 1000 bytes", "--raw-type u16", "needs 2000"});
    auto withOffset = rawOptions({10, 10, 10}, vdbc::ScalarType::U8);
    withOffset.raw->offset = 4;
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, withOffset); },
                                  {"holds 1000 bytes", "with offset 4 needs 1004"});
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, rawOptions({10, 0, 10}, vdbc::ScalarType::U8)); },
                                  {"dimension below 1"});
}

TEST(VolumeLoader, RawDimsOverflowAndAboveLimitRefusedBeforeAllocating)
{
    TempDir dir;
    const std::string path = dir.file("f.raw");
    writeFile(path, std::vector<unsigned char>(1000, 1));
    expectError<vdbc::InputError>(
        [&] { vdbc::loadVolume(path, rawOptions({4000000000, 4000000000, 4000000000}, vdbc::ScalarType::U8)); },
        {"'" + path + "'", "4000000000 x 4000000000 x 4000000000", "64-bit"});
    // 2^21 cubed = 2^63 voxels fits, times 8 bytes does not
    expectError<vdbc::InputError>(
        [&] { vdbc::loadVolume(path, rawOptions({2097152, 2097152, 2097152}, vdbc::ScalarType::F64)); },
        {"64-bit"});
    // 100000^3 u8 (1e15 voxels) exceeds the default limit: refused by count, not by file size
    expectError<vdbc::InputError>(
        [&] { vdbc::loadVolume(path, rawOptions({100000, 100000, 100000}, vdbc::ScalarType::U8)); },
        {"1000000000000000 voxels", "more than the limit"});
    auto opts = rawOptions({10, 10, 10}, vdbc::ScalarType::U8);
    opts.maxVoxels = 999;
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, opts); },
                                  {"1000 voxels, more than the limit of 999"});
    opts.maxVoxels = 1000;
    EXPECT_NO_THROW(vdbc::loadVolume(path, opts));
}

TEST(VolumeLoader, NonFiniteVoxels)
{
    TempDir dir;
    std::vector<float> v(60, 2.0f);
    v[5] = std::numeric_limits<float>::quiet_NaN();
    v[17] = std::numeric_limits<float>::infinity();
    v[59] = -std::numeric_limits<float>::infinity();
    v[0] = -1.0f;
    const std::string path = dir.file("n.raw");
    writeFile(path, v.data(), v.size() * 4);
    auto opts = rawOptions({3, 4, 5}, vdbc::ScalarType::F32);
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(path, opts); },
                                  {"'" + path + "' has 3 non-finite", "--nan zero"});
    opts.nan = vdbc::NanPolicy::Zero;
    const vdbc::Volume vol = vdbc::loadVolume(path, opts);
    EXPECT_EQ(vol.nonFiniteCount, 3u);
    EXPECT_EQ(valueAt(vol, 2, 1, 0), 0.0f); // n = 5
    EXPECT_EQ(valueAt(vol, 2, 1, 1), 0.0f); // n = 17
    EXPECT_EQ(valueAt(vol, 2, 3, 4), 0.0f); // n = 59
    EXPECT_EQ(valueAt(vol, 1, 0, 0), 2.0f);
    EXPECT_EQ(vol.minValue, -1.0f);
    EXPECT_EQ(vol.maxValue, 2.0f);

    // the same in a .vdb grid
    openvdb::initialize();
    auto g = openvdb::FloatGrid::create(0.0f);
    g->setName("density");
    g->tree().setValueOn(Coord(0), 1.0f);
    g->tree().setValueOn(Coord(1, 0, 0), std::numeric_limits<float>::quiet_NaN());
    g->tree().setValueOn(Coord(2, 0, 0), std::numeric_limits<float>::quiet_NaN());
    const std::string vdb = writeVdb(dir, "n.vdb", {g});
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(vdb, {}); },
                                  {"grid 'density' has 2 non-finite", "--nan zero"});
    vdbc::LoadOptions z;
    z.nan = vdbc::NanPolicy::Zero;
    const vdbc::Volume vz = vdbc::loadVolume(vdb, z);
    EXPECT_EQ(vz.nonFiniteCount, 2u);
    EXPECT_EQ(valueAt(vz, 1, 0, 0), 0.0f);
    EXPECT_EQ(vz.minValue, 0.0f);
    EXPECT_EQ(vz.maxValue, 1.0f);
}

TEST(VolumeLoader, VdbValueRangeIsOverActiveValuesFirstOfEqualOnesInIndexOrder)
{
    // minValue/maxValue are std::min/std::max of the active values taken one at a time in
    // index order: inactive values (however large, or not numbers) do not count, and of 0
    // and -0 the first active one in index order is kept. Leaf offsets: x * 64 + y * 8 + z.
    TempDir dir;
    openvdb::initialize();
    auto at = [](int offset) { return Coord(offset >> 6, (offset >> 3) & 7, offset & 7); };
    auto fullLeaf = [&](const char* name) {
        auto g = openvdb::FloatGrid::create(0.0f);
        g->setName(name);
        for (int i = 0; i < 512; ++i) g->tree().setValueOn(at(i), 1.0f + float((i * 37) % 101) / 8.0f);
        return g;
    };
    // Every voxel of one leaf active (whole mask words): +0 at offset 3 comes before -0 at 70
    auto plusFirst = fullLeaf("plusFirst");
    plusFirst->tree().setValueOn(at(3), 0.0f);
    plusFirst->tree().setValueOn(at(70), -0.0f);
    auto minusFirst = fullLeaf("minusFirst");
    minusFirst->tree().setValueOn(at(3), -0.0f);
    minusFirst->tree().setValueOn(at(70), 0.0f);
    // Some voxels active (partly active words); inactive voxels hold -5 and 1e30 (and, in
    // "partialNaN", a NaN); a second leaf, later in index order, holds +0 and the largest
    // active value
    auto partialGrid = [&](const char* name, bool nan) {
        auto g = openvdb::FloatGrid::create(0.0f);
        g->setName(name);
        for (int i = 0; i < 512; i += 3) g->tree().setValueOn(at(i), 2.0f + float(i % 7));
        g->tree().setValueOn(at(201), -0.0f);
        g->tree().setValueOff(at(202), -5.0f);
        g->tree().setValueOff(at(203), 1e30f);
        if (nan) g->tree().setValueOff(at(205), std::numeric_limits<float>::quiet_NaN());
        g->tree().setValueOn(Coord(8, 0, 0), 0.0f);
        g->tree().setValueOn(Coord(8, 0, 1), 9.5f);
        return g;
    };
    auto partial = partialGrid("partial", false), partialNaN = partialGrid("partialNaN", true);
    // Every active value <= 0: the maximum is the first zero, -0 (offset 10) before +0 (400)
    auto negative = openvdb::FloatGrid::create(0.0f);
    negative->setName("negative");
    for (int i = 0; i < 512; ++i) negative->tree().setValueOn(at(i), -1.0f - float(i % 5));
    negative->tree().setValueOn(at(10), -0.0f);
    negative->tree().setValueOn(at(400), 0.0f);

    const std::string vdb = writeVdb(dir, "zeros.vdb", {plusFirst, minusFirst, partial, partialNaN, negative});
    auto load = [&](const char* name) {
        vdbc::LoadOptions o;
        o.gridName = name;
        return vdbc::loadVolume(vdb, o);
    };
    const vdbc::Volume a = load("plusFirst");
    EXPECT_EQ(a.minValue, 0.0f);
    EXPECT_FALSE(std::signbit(a.minValue));
    EXPECT_EQ(a.maxValue, 1.0f + 100.0f / 8.0f);
    const vdbc::Volume b = load("minusFirst");
    EXPECT_EQ(b.minValue, 0.0f);
    EXPECT_TRUE(std::signbit(b.minValue));
    EXPECT_EQ(b.maxValue, 1.0f + 100.0f / 8.0f);
    for (const char* name : {"partial", "partialNaN"}) {
        SCOPED_TRACE(name);
        const vdbc::Volume c = load(name);
        EXPECT_EQ(c.minValue, 0.0f);
        EXPECT_TRUE(std::signbit(c.minValue));
        EXPECT_EQ(c.maxValue, 9.5f);
        EXPECT_EQ(c.nonFiniteCount, 0u);
        EXPECT_EQ(valueAt(c, 3, 1, 2), -5.0f); // (inactive values are kept as they are)
        EXPECT_EQ(valueAt(c, 3, 1, 3), 1e30f);
    }
    const vdbc::Volume d = load("negative");
    EXPECT_EQ(d.minValue, -5.0f);
    EXPECT_EQ(d.maxValue, 0.0f);
    EXPECT_TRUE(std::signbit(d.maxValue));
}

TEST(VolumeLoader, AllBackgroundVolumesRefused)
{
    TempDir dir;
    const std::string raw = dir.file("zero.raw");
    writeFile(raw, std::vector<unsigned char>(60, 0));
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(raw, rawOptions({3, 4, 5}, vdbc::ScalarType::U8)); },
                                  {"'" + raw + "' has no non-background voxels"});
    openvdb::initialize();
    auto empty = openvdb::FloatGrid::create(0.0f);
    empty->setName("empty");
    auto flat = openvdb::FloatGrid::create(0.25f);
    flat->setName("flat");
    flat->tree().setValueOn(Coord(3), 0.25f);
    const std::string vdb = writeVdb(dir, "bg.vdb", {empty, flat});
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(vdb, {}); },
                                  {"grid 'empty' has no non-background voxels"});
    vdbc::LoadOptions o;
    o.gridName = "flat";
    expectError<vdbc::InputError>([&] { vdbc::loadVolume(vdb, o); },
                                  {"grid 'flat' has no non-background voxels"});
}

} // namespace
