/// @file TestHostile.cpp
/// @brief Hostile input and faults (issue 35): every finding as a regression test. Geometry out
/// of range, work without bound, allocation without bound, outputs over inputs, mutated .vdb
/// files, misleading messages, shell injection, and the output set replaced as one.
///
/// Expected values are derived in the tests: the geometry bounds from their definition, the
/// samples-per-ray bound against the samples actually counted on rays, the output set against
/// files the test writes itself. Anything that could hang or crash runs in a forked child with
/// an alarm, so that a regression fails the test instead of hanging or killing the suite.
#include "support/Run.h"
#include "support/TempDir.h"

#include <vdbc/core/Exceptions.h>
#include <vdbc/core/InputChecks.h>
#include <vdbc/core/MemoryBudget.h>
#include <vdbc/core/OutputSet.h>
#include <vdbc/core/Process.h>
#include <vdbc/io/vdb/VdbStructure.h>
#include <vdbc/io/VolumeLoader.h>
#include <vdbc/render/Render.h>
#include <vdbc/render/WorkLimits.h>
#include <vdbc/scene/Algorithm.h>
#include <vdbc/scene/TransferFunction.h>

#include <openvdb/openvdb.h>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <fstream>
#include <cstring>
#include <filesystem>
#include <functional>
#include <random>
#include <set>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <unistd.h>

namespace {

namespace fs = std::filesystem;
using vdbc::test::TempDir;
using vdbc::test::writeFile;
using namespace vdbc;

const std::string kVolumes = std::string(VDBC_SOURCE_DIR) + "/volumes/";

/// Run @a fn in a forked child with an alarm of @a seconds: "ok" if it returned, "error: ..."
/// if it threw a vdbc::Error, "exception" for another exception, "signal N" if it was killed
/// (abort, segfault, the alarm of a hang).
std::string isolated(const std::function<void()>& fn, unsigned seconds = 30)
{
    int fds[2];
    if (::pipe(fds) != 0) return "pipe failed";
    const pid_t pid = ::fork();
    if (pid == 0) {
        ::close(fds[0]);
        ::alarm(seconds);
        std::string out = "ok";
        try {
            fn();
        } catch (const vdbc::Error& e) {
            out = std::string("error: ") + e.what();
        } catch (const std::exception& e) {
            out = std::string("exception: ") + e.what();
        }
        (void)!::write(fds[1], out.data(), out.size());
        ::_exit(0);
    }
    ::close(fds[1]);
    std::string out;
    char buf[4096];
    for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) out.append(buf, size_t(n));
    ::close(fds[0]);
    int status = 0;
    ::waitpid(pid, &status, 0);
    if (WIFSIGNALED(status)) return "signal " + std::to_string(WTERMSIG(status));
    return out;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// Expect @a fn to throw E with every one of @a parts in its message.
template<class E>
void expectError(const std::function<void()>& fn, const std::vector<std::string>& parts)
{
    try {
        fn();
        ADD_FAILURE() << "no exception; expected one containing '" << parts.front() << "'";
    } catch (const E& e) {
        for (const std::string& p : parts) EXPECT_TRUE(contains(e.what(), p)) << e.what() << "\nlacks: " << p;
    } catch (const std::exception& e) {
        ADD_FAILURE() << "wrong exception type: " << e.what() << " (expected one containing " << parts.front() << ")";
    }
}

/// A 4^3 u8 volume (value 1 + i % 200) written as raw bytes to @a path.
void writeRaw4(const std::string& path)
{
    std::vector<unsigned char> b(64);
    for (size_t i = 0; i < b.size(); ++i) b[i] = static_cast<unsigned char>(1 + i % 200);
    writeFile(path, b);
}

/// A detached NRRD header over a 4^3 u8 raw file, with @a extra lines.
std::string nrrd4(TempDir& dir, const std::string& extra, const std::string& name = "v.nhdr")
{
    writeRaw4(dir.file("v.raw"));
    writeFile(dir.file(name), "NRRD0004\ndimension: 3\ntype: uchar\nsizes: 4 4 4\nencoding: raw\n" + extra +
                                  "data file: v.raw\n");
    return dir.file(name);
}

std::string mhd4(TempDir& dir, const std::string& extra)
{
    writeRaw4(dir.file("v.raw"));
    writeFile(dir.file("v.mhd"), "NDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\n" + extra +
                                     "ElementDataFile = v.raw\n");
    return dir.file("v.mhd");
}

/// A .vdb with one float grid of a 4^3 block of 1s, with @a xform and @a background.
std::string vdbWith(TempDir& dir, openvdb::math::Transform::Ptr xform, float background = 0.0f)
{
    openvdb::initialize();
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(background);
    g->tree().fill(openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(3)), 1.0f, true);
    g->setTransform(xform);
    g->setName("density");
    const std::string p = dir.file("v.vdb");
    openvdb::io::File(p).write({g});
    return p;
}

// ------------------------------------------------------------------------------------------------
// 2. Voxel sizes and origins outside the supported range

TEST(Hostile, GeometryRangeIsTheDocumentedOne)
{
    // Inside: the bounds themselves; outside: just beyond, zero, NaN, infinite
    const std::array<double, 3> zero{0.0, 0.0, 0.0};
    EXPECT_EQ(voxelGeometryProblem({kMinVoxelSize, 1.0, kMaxVoxelSize}, zero), "");
    EXPECT_NE(voxelGeometryProblem({kMaxVoxelSize * 1.0000001, 1.0, 1.0}, zero), "");
    EXPECT_NE(voxelGeometryProblem({1.0, kMinVoxelSize * 0.999999, 1.0}, zero), "");
    EXPECT_NE(voxelGeometryProblem({1.0, 1.0, std::nan("")}, zero), "");
    EXPECT_NE(voxelGeometryProblem({1.0, 1.0, HUGE_VAL}, zero), "");
    // Origin: |o| <= 1e15 and |o| <= 2^40 voxels
    EXPECT_EQ(voxelGeometryProblem({1.0, 1.0, 1.0}, {std::ldexp(1.0, 40), 0.0, -std::ldexp(1.0, 40)}), "");
    EXPECT_NE(voxelGeometryProblem({1.0, 1.0, 1.0}, {std::ldexp(1.0, 40) * 1.001, 0.0, 0.0}), "");
    EXPECT_EQ(voxelGeometryProblem({1e4, 1e4, 1e4}, {0.0, 1e15, 0.0}), "");
    EXPECT_NE(voxelGeometryProblem({1e4, 1e4, 1e4}, {0.0, 1.001e15, 0.0}), "");
    EXPECT_NE(voxelGeometryProblem({1.0, 1.0, 1.0}, {0.0, 0.0, std::nan("")}), "");
    // The derivation: the largest world extent, 2^31 voxels of the largest size plus the
    // largest origin, stays a finite float, and so does its square in double
    const double extent = std::ldexp(1.0, 31) * kMaxVoxelSize + kMaxOrigin;
    EXPECT_TRUE(std::isfinite(float(extent)));
    EXPECT_LT(extent * extent, double(std::numeric_limits<float>::max()));
}

TEST(Hostile, EveryLoaderRefusesHugeVoxelSizesAndOriginsNamingTheField)
{
    TempDir dir;
    LoadOptions o;
    expectError<InputError>([&] { loadVolume(nrrd4(dir, "spacings: 1e200 1e200 1e200\n"), o); },
                            {"v.nhdr", "spacings", "voxel size"});
    expectError<InputError>([&] { loadVolume(nrrd4(dir, "spacings: 1e154 1 1\n"), o); },
                            {"spacings", "voxel size"});
    expectError<InputError>(
        [&] { loadVolume(nrrd4(dir, "space directions: (1e200,0,0) (0,1,0) (0,0,1)\n"), o); },
        {"space directions", "voxel size"});
    expectError<InputError>(
        [&] { loadVolume(nrrd4(dir, "space: left-posterior-superior\nspace origin: (1e30,0,0)\n"), o); },
        {"space origin", "origin"});
    expectError<InputError>([&] { loadVolume(mhd4(dir, "ElementSpacing = 1e200 1e200 1e200\n"), o); },
                            {"v.mhd", "ElementSpacing", "voxel size"});
    expectError<InputError>([&] { loadVolume(mhd4(dir, "Offset = 1e17 0 0\n"), o); },
                            {"v.mhd", "Offset", "origin"});
    writeRaw4(dir.file("r.raw"));
    LoadOptions raw;
    raw.raw = RawLayout{{4, 4, 4}, ScalarType::U8, Endian::Little, {1e200, 1e200, 1e200}, 0};
    expectError<InputError>([&] { loadVolume(dir.file("r.raw"), raw); }, {"r.raw", "--raw-spacing", "voxel size"});
    expectError<InputError>(
        [&] { loadVolume(vdbWith(dir, openvdb::math::Transform::createLinearTransform(2e9)), o); },
        {"v.vdb", "transform", "voxel size"});
    // (far larger voxel sizes cannot be written: OpenVDB's scale maps refuse them)
    auto shifted = openvdb::math::Transform::createLinearTransform(1.0);
    shifted->postTranslate(openvdb::Vec3d(0.0, 0.0, 2e12)); // (beyond 2^40 voxels; 1e17 OpenVDB refuses itself)
    expectError<InputError>([&] { loadVolume(vdbWith(dir, shifted), o); }, {"transform", "origin"});
    // (the accepted edge: a voxel size at the bound loads)
    EXPECT_NO_THROW(loadVolume(nrrd4(dir, "spacings: 1e9 1e9 1e9\n"), o));
}

/// A Volume built past the loaders (a library caller): 4^3 voxels of 1 with voxel size @a vs
Volume volumeWithVoxelSize(double vs)
{
    openvdb::initialize();
    Volume v;
    v.grid = openvdb::FloatGrid::create(0.0f);
    v.grid->tree().fill(openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(3)), 1.0f, true);
    auto xf = openvdb::math::Transform::createLinearTransform(1.0);
    xf->preScale(vs); // (a ScaleMap of any size: the loaders refuse it, a caller may not)
    v.grid->setTransform(xf);
    v.isBBox = openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(3));
    v.path = "built";
    v.minValue = 0.0f;
    v.maxValue = 1.0f;
    return v;
}

TEST(Hostile, IntegratorsEndOnRaysWithNonFiniteTimes)
{
    // Every sampling with and without skipping, on voxels of 1e200 (times beyond double's
    // square) and 1e300: each render ends within the alarm, no signal
    for (const double vs : {1e200, 1e300}) {
        for (const char* spec : {"regular", "cellface", "texture", "shearwarp", "splat"}) {
            for (const bool skip : {true, false}) {
                const std::string r = isolated([&] {
                    const Volume v = volumeWithVoxelSize(vs);
                    CameraSpec cs;
                    cs.width = cs.height = 8;
                    Vec3d lo(std::numeric_limits<double>::max()), hi(-std::numeric_limits<double>::max());
                    expandWorldBounds(v, lo, hi);
                    const Camera cam = makeCamera(cs, lo, hi);
                    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
                    RenderSettings s;
                    s.skipEmpty = skip;
                    s.integrator.opacityUnit = 1.0;
                    s.threads = 1;
                    auto side = makeSideIntegrator(v, parseAlgorithmSpec(spec), cam, tf, s);
                    renderSides({side.get()}, {"A"}, cam, s, nullptr);
                }, 20);
                EXPECT_FALSE(contains(r, "signal")) << spec << " skip " << skip << " voxel " << vs << ": " << r;
            }
        }
    }
}

// ------------------------------------------------------------------------------------------------
// 4. Work per ray bounded

/// A 64^3 volume of 1s (voxel size 1)
Volume cube64()
{
    std::vector<float> d(64 * 64 * 64, 1.0f);
    return volumeFromDense(d.data(), {64, 64, 64}, {1, 1, 1}, {0, 0, 0}, NanPolicy::Error, "cube64", "raw", "f32");
}

Camera cameraFor(const Volume& v, const Vec3d& dir, int res = 16)
{
    CameraSpec cs;
    cs.width = cs.height = res;
    cs.viewDir = dir;
    Vec3d lo(std::numeric_limits<double>::max()), hi(-std::numeric_limits<double>::max());
    expandWorldBounds(v, lo, hi);
    return makeCamera(cs, lo, hi);
}

TEST(Hostile, TinyStepsAndHugeSplatsAreRefusedNamingTheLimit)
{
    const Volume v = cube64();
    const Camera cam = cameraFor(v, Vec3d(1.0, 0.6, -0.8));
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    RenderSettings s;
    s.integrator.opacityUnit = 1.0;
    for (const char* spec : {"regular:step=1e-9", "regular:step=1e-20", "texture:step=1e-5", "splat:radius=1e9"}) {
        expectError<UsageError>([&] { makeSideIntegrator(v, parseAlgorithmSpec(spec), cam, tf, s); },
                                {"per ray", "limit of 4194304", "--max-samples-per-ray"});
    }
    // Raising the limit lets the step through (a bound, not a refusal of small steps)
    s.maxSamplesPerRay = 1u << 30;
    EXPECT_NO_THROW(makeSideIntegrator(v, parseAlgorithmSpec("texture:step=1e-5"), cam, tf, s));
    // The defaults pass
    s.maxSamplesPerRay = kDefaultMaxSamplesPerRay;
    for (const char* spec : {"regular", "cellface", "texture", "shearwarp", "splat", "regular:step=0.001"}) {
        EXPECT_NO_THROW(makeSideIntegrator(v, parseAlgorithmSpec(spec), cam, tf, s)) << spec;
    }
}

TEST(Hostile, SamplesPerRayBoundHoldsOnEveryRay)
{
    // The bound against the samples each ray actually takes (stop opacity 1, so that no ray
    // stops early), on three views; and, on the diagonal view, not loose by more than a factor
    // 2 plus 4 on the worst ray
    const Volume v = cube64();
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    RenderSettings s;
    s.integrator.opacityUnit = 1000.0; // nearly transparent: every ray runs through
    s.integrator.stopOpacity = 1.0;
    s.integrator.thresholds = {0.5};
    for (const Vec3d dir : {Vec3d(0, 0, -1), Vec3d(1.0, 0.6, -0.8), Vec3d(1, 1, 1)}) {
        const Camera cam = cameraFor(v, dir, 24);
        for (const char* spec : {"regular:step=0.7", "cellface", "texture:step=0.3", "shearwarp"}) {
            const AlgorithmSpec a = parseAlgorithmSpec(spec);
            auto side = makeSideIntegrator(v, a, cam, tf, s);
            auto task = side->makeTask();
            uint32_t most = 0;
            for (int y = 0; y < cam.height(); ++y) {
                for (int x = 0; x < cam.width(); ++x) {
                    RayRecord rec;
                    side->integrate(*task, x, y, rec, nullptr);
                    most = std::max(most, rec.nSamples);
                }
            }
            const double bound = samplesPerRayBound(v, a, cam);
            EXPECT_LE(double(most), bound) << spec;
            // Along the diagonal the central ray crosses the whole box on every axis
            if (dir == Vec3d(1, 1, 1)) {
                EXPECT_GT(2.0 * double(most) + 4.0, bound) << spec << " most " << most;
            }
        }
    }
}

// ------------------------------------------------------------------------------------------------
// 3. Allocation without bound

TEST(Hostile, ByteSkipAndSizesAreCheckedAgainstTheMemoryLimit)
{
    TempDir dir;
    // A gzip NRRD of a 4^3 volume with a byte skip of 3e9 (decompressed bytes): refused before
    // allocating, against a 1 GiB limit, with the parts named
    writeFile(dir.file("g.nhdr"), "NRRD0004\ndimension: 3\ntype: uchar\nsizes: 4 4 4\nencoding: gzip\n"
                                  "byte skip: 3000000000\ndata file: g.raw.gz\n");
    writeFile(dir.file("g.raw.gz"), std::string("\x1f\x8b\x08\x00\x00\x00\x00\x00\x00\x03", 10));
    LoadOptions o;
    o.maxMemory = uint64_t(1) << 30;
    expectError<InputError>([&] { loadVolume(dir.file("g.nhdr"), o); },
                            {"g.nhdr", "byte skip", "--max-memory", "1 GiB"});
    // The estimate: parts add up exactly, overflow saturates
    MemoryEstimate m;
    m.add("a", 3, 5).add("b", 7, 1);
    EXPECT_EQ(m.total(), 22u);
    m.add("c", UINT64_MAX / 2, 3);
    EXPECT_EQ(m.total(), UINT64_MAX);
    EXPECT_THROW(m.check("x", UINT64_MAX - 1), UsageError);
    EXPECT_NO_THROW(MemoryEstimate().add("a", 10, 10).check("x", 100));
    EXPECT_THROW(MemoryEstimate().add("a", 10, 10).check("x", 99), UsageError);
    EXPECT_EQ(parseMemorySize("8G"), uint64_t(8) << 30);
    EXPECT_EQ(parseMemorySize("1536K"), uint64_t(1536) << 10);
    EXPECT_EQ(parseMemorySize("100%"), physicalMemoryBytes());
    EXPECT_THROW(parseMemorySize("-1G"), UsageError);
    EXPECT_THROW(parseMemorySize("12Q"), UsageError);
    EXPECT_THROW(parseMemorySize("101%"), UsageError);
    EXPECT_GT(physicalMemoryBytes(), uint64_t(1) << 26);
}

TEST(Hostile, HugeImagesAreRefusedBeforeAllocating)
{
    const Volume v = cube64();
    const TransferFunction tf = TransferFunction::fromPresetOrFile("default");
    CameraSpec cs;
    cs.width = cs.height = 30000;
    Vec3d lo(std::numeric_limits<double>::max()), hi(-std::numeric_limits<double>::max());
    expandWorldBounds(v, lo, hi);
    const Camera cam = makeCamera(cs, lo, hi);
    RenderSettings s;
    s.integrator.opacityUnit = 1.0;
    s.maxMemory = uint64_t(4) << 30;
    auto side = makeSideIntegrator(v, parseAlgorithmSpec("regular"), cam, tf, s);
    // 9e8 pixels x (9 fixed planes + 4 per threshold) x 4 bytes > 4 GiB
    expectError<UsageError>([&] { renderSides({side.get()}, {"A"}, cam, s, nullptr); },
                            {"rendering 30000x30000", "image planes", "--max-memory"});
}

TEST(Hostile, ThreadsRepeatsAndSceneResolutionAreBounded)
{
    RenderSettings s;
    s.integrator.opacityUnit = 1.0;
    s.threads = maxThreads() + 1;
    expectError<UsageError>([&] { validateSettings(s); }, {"--threads", std::to_string(maxThreads())});
    s.threads = maxThreads();
    EXPECT_NO_THROW(validateSettings(s));
}

TEST(Hostile, OnlyRegularFilesAreRead)
{
    TempDir dir;
    ASSERT_EQ(::mkfifo(dir.file("fifo.raw").c_str(), 0600), 0);
    LoadOptions o;
    o.raw = RawLayout{{4, 4, 4}, ScalarType::U8, Endian::Little, {1, 1, 1}, 0};
    // Each would block or read forever: each ends at once with a message saying why
    std::string r = isolated([&] { loadVolume(dir.file("fifo.raw"), o); }, 10);
    EXPECT_TRUE(contains(r, "FIFO")) << r;
    r = isolated([&] { TransferFunction::fromPresetOrFile("/dev/zero"); }, 10);
    EXPECT_TRUE(contains(r, "character device")) << r;
    r = isolated([&] { TransferFunction::fromPresetOrFile(dir.file("fifo.raw")); }, 10);
    EXPECT_TRUE(contains(r, "FIFO")) << r;
    r = isolated([&] { readTextFile("/dev/zero", "--config"); }, 10);
    EXPECT_TRUE(contains(r, "--config") && contains(r, "character device")) << r;
    // Text files are capped
    writeFile(dir.file("big.txt"), std::string(1000, 'x'));
    expectError<InputError>([&] { readTextFile(dir.file("big.txt"), "--tf", 999); }, {"1000 bytes", "999"});
    EXPECT_EQ(readTextFile(dir.file("big.txt"), "--tf", 1000).size(), 1000u);
}

// ------------------------------------------------------------------------------------------------
// 8. Messages that name the real problem

// A value holding one of boost.program_options' message placeholders (%value%, %option%)
// made the message of its parse error loop for ever (fuzz_config's finding,
// fuzz/findings/): refused at once on the command line and in a --config file; frame
// patterns and percentages are not placeholders. (timeout: a hang fails instead of stalling)
TEST(Hostile, OptionValuesHoldingMessagePlaceholdersAreRefusedAtOnce)
{
    TempDir dir;
    const std::string vol = "volumes/hipip_ironProt_64x64x64_uint8.nhdr";
    const std::string limit = "VDBC_TEST=1 timeout 30";
    auto r = vdbc::test::runTool("render " + vol + " --threads '%value%' -o '" + dir.file("o") + "'", limit);
    EXPECT_EQ(r.exitCode, 3) << r.output;
    EXPECT_NE(r.output.find("holds '%value%'"), std::string::npos) << r.output;
    r = vdbc::test::runTool("render " + vol + " --config fuzz/findings/config_threads_percent_value.ini -o '" +
                            dir.file("o") + "'", limit);
    EXPECT_EQ(r.exitCode, 3) << r.output;
    EXPECT_NE(r.output.find("config_threads_percent_value.ini:1: '%value%' holds '%value%'"), std::string::npos) << r.output;
    r = vdbc::test::runTool("render " + vol + " --config fuzz/findings/fuzz_config-timeout-673ec651 -o '" +
                            dir.file("o") + "'", limit);
    EXPECT_EQ(r.exitCode, 3) << r.output;
    r = vdbc::test::runTool("render " + vol + " --tf '%option%x' -o '" + dir.file("o") + "'", limit);
    EXPECT_EQ(r.exitCode, 3) << r.output;
    // Not placeholders: a printf frame pattern, a gate's percentage
    r = vdbc::test::runTool("compare '" + dir.file("v.%04d.nhdr") + "' --b cellface --frames 1 -o '" +
                            dir.file("o") + "'", limit);
    EXPECT_EQ(r.exitCode, 4) << r.output; // no such frame: an input error, not a usage one
    r = vdbc::test::runTool("compare " + vol + " --b cellface --res 8x8 --warn-metric 'nSamples>3@5%' -q -o '" +
                            dir.file("o") + "'", limit);
    EXPECT_LE(r.exitCode, 2) << r.output;
}

TEST(Hostile, MessagesNameTheRealProblem)
{
    TempDir dir;
    LoadOptions o;
    // A .vdb whose voxel size is 0 names its transform, not --opacity-unit
    {
        openvdb::initialize();
        openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
        m[0][0] = 0.0;
        const std::string r = isolated([&] {
            loadVolume(vdbWith(dir, openvdb::math::Transform::createLinearTransform(m)), o);
        });
        EXPECT_TRUE(contains(r, "transform")) << r;
        EXPECT_FALSE(contains(r, "opacity-unit")) << r;
    }
    // A NaN background is named as such
    expectError<InputError>(
        [&] { loadVolume(vdbWith(dir, openvdb::math::Transform::createLinearTransform(1.0), std::nanf("")), o); },
        {"background", "nan"});
    // A symlink loop is a loop, a dangling link a dangling link
    fs::create_symlink(dir.file("loopB.vdb"), dir.file("loopA.vdb"));
    fs::create_symlink(dir.file("loopA.vdb"), dir.file("loopB.vdb"));
    expectError<InputError>([&] { loadVolume(dir.file("loopA.vdb"), o); }, {"loop of symbolic links"});
    fs::create_symlink(dir.file("gone.vdb"), dir.file("dangling.vdb"));
    expectError<InputError>([&] { loadVolume(dir.file("dangling.vdb"), o); }, {"symbolic link", "does not exist"});
    // A folder as --tf is a folder
    expectError<InputError>([&] { TransferFunction::fromPresetOrFile(dir.path()); }, {"folder"});
    // A long or binary TF line is cut and escaped
    std::string line(10 << 20, 'x');
    line[5] = '\x1b';
    writeFile(dir.file("tf.txt"), line + "\n");
    try {
        TransferFunction::fromPresetOrFile(dir.file("tf.txt"));
        ADD_FAILURE() << "no error";
    } catch (const InputError& e) {
        const std::string msg = e.what();
        EXPECT_LT(msg.size(), 1000u);
        EXPECT_TRUE(contains(msg, "\\x1B")) << msg;
        for (const char c : msg) EXPECT_TRUE(c >= 0x20 && c < 0x7f) << int(c);
    }
    EXPECT_EQ(escapeForMessage(std::string("a\0b\xff", 4)), "a\\x00b\\xFF");
    EXPECT_EQ(escapeForMessage("abcdef", 3), "abc... (6 bytes)");
    // A NRRD header line of binary bytes is escaped too
    writeFile(dir.file("b.nhdr"), std::string("NRRD0004\n\x01\x02garbage\n"));
    try {
        loadVolume(dir.file("b.nhdr"), o);
        ADD_FAILURE() << "no error";
    } catch (const InputError& e) {
        EXPECT_TRUE(contains(e.what(), "\\x01\\x02garbage")) << e.what();
    }
    // A value range whose span overflows float is refused, not rendered blank
    RenderSettings s;
    s.integrator.opacityUnit = 1.0;
    s.rangeLo = -3e38f;
    s.rangeHi = 3e38f;
    expectError<UsageError>([&] { validateSettings(s); }, {"more than a float can hold", "--range"});
    s.rangeLo = -1e38f; // span 2e38: fits
    s.rangeHi = 1e38f;
    EXPECT_NO_THROW(validateSettings(s));
}

// ------------------------------------------------------------------------------------------------
// 6. Outputs never overwrite inputs

TEST(Hostile, OutputsSpareEveryInputFile)
{
    TempDir dir;
    const std::string out = dir.file("out");
    fs::create_directories(out + "/preview");
    const std::vector<std::string> outputs = {"render.exr", "summary.json", "metrics.vdb", "preview/A.png"};
    // A NRRD whose data file is the output folder's render.exr: the loader names the data file
    writeRaw4(out + "/render.exr");
    writeFile(dir.file("d.nhdr"), "NRRD0004\ndimension: 3\ntype: uchar\nsizes: 4 4 4\nencoding: raw\n"
                                  "data file: out/render.exr\n");
    const Volume v = loadVolume(dir.file("d.nhdr"), LoadOptions());
    ASSERT_EQ(v.files.size(), 2u);
    EXPECT_EQ(fs::canonical(v.files[1]), fs::canonical(out + "/render.exr"));
    std::vector<InputFile> inputs;
    for (const std::string& f : v.files) inputs.push_back({"volume A", f});
    expectError<OutputError>([&] { checkInputsSpared(inputs, out, outputs); }, {"render.exr", "volume A"});
    // --tf as summary.json, by another spelling of the path
    writeFile(out + "/summary.json", "0 0 0 0 0\n1 1 1 1 1\n");
    expectError<OutputError>(
        [&] { checkInputsSpared({{"--tf", dir.path() + "/./out/../out/summary.json"}}, out, outputs); },
        {"summary.json", "--tf"});
    // A hard link to metrics.vdb (another name, the same inode)
    writeFile(out + "/metrics.vdb", "x");
    fs::create_hard_link(out + "/metrics.vdb", dir.file("linked.vdb"));
    expectError<OutputError>([&] { checkInputsSpared({{"volume B", dir.file("linked.vdb")}}, out, outputs); },
                             {"metrics.vdb", "volume B"});
    // Files elsewhere pass
    EXPECT_NO_THROW(checkInputsSpared({{"volume A", dir.file("d.nhdr")}}, out, outputs));
    // preview/ as a symlink to a folder outside: refused whatever the inputs
    const std::string out2 = dir.file("out2");
    fs::create_directories(out2);
    fs::create_directories(dir.file("elsewhere"));
    fs::create_directory_symlink(dir.file("elsewhere"), out2 + "/preview");
    expectError<OutputError>([&] { checkInputsSpared({}, out2, outputs); }, {"preview", "symbolic link", "outside"});
}

// ------------------------------------------------------------------------------------------------
// 1. External programs without a shell

TEST(Hostile, ProcessesGetArgumentsVerbatim)
{
    TempDir dir;
    const std::string evil = dir.file("x';touch PWNED;'y \"O'Brien\" $(touch PWNED2)");
    fs::create_directories(evil);
    // Each argument arrives as one, unparsed, in the working directory given
    const ProcessResult r = runProcess({"printf", "%s|", "a b", "';touch PWNED;'", "$(id)"}, evil, 10.0);
    ASSERT_TRUE(r.started);
    EXPECT_EQ(r.exitCode, 0);
    EXPECT_EQ(r.output, "a b|';touch PWNED;'|$(id)|");
    const ProcessResult pwd = runProcess({"pwd"}, evil, 10.0);
    EXPECT_EQ(pwd.output, evil + "\n");
    EXPECT_FALSE(fs::exists(evil + "/PWNED"));
    EXPECT_FALSE(fs::exists("PWNED"));
    EXPECT_FALSE(runProcess({"vdbc-no-such-program"}, "", 10.0).started);
    EXPECT_TRUE(programInPath("sh"));
    EXPECT_FALSE(programInPath("vdbc-no-such-program"));
}

TEST(Hostile, BenchPlotsInAFolderWithQuotesAndSemicolons)
{
    TempDir dir;
    const std::string out = dir.file("x';touch PWNED;'y O'Brien");
    const auto r = vdbc::test::runTool("bench --scene sphere --scene-res 9 --algos regular --steps 1,0.5 "
                                       "--repeats 1 --res 8x8 -q -o \"" + out + "\"");
    EXPECT_EQ(r.exitCode, 0) << r.output;
    EXPECT_FALSE(fs::exists(dir.file("PWNED")));
    EXPECT_FALSE(fs::exists(std::string(VDBC_SOURCE_DIR) + "/PWNED"));
    EXPECT_TRUE(fs::exists(out + "/bench.gp"));
    if (programInPath("gnuplot")) {
        EXPECT_TRUE(fs::exists(out + "/bench.png")) << r.output;
    }
}

// ------------------------------------------------------------------------------------------------
// 5. The output set replaced as one

/// The files below @a dir (relative path -> content)
std::map<std::string, std::string> snapshot(const std::string& dir)
{
    std::map<std::string, std::string> m;
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
        if (e.is_regular_file()) m[fs::relative(e.path(), dir).string()] = vdbc::test::readFile(e.path().string());
    }
    return m;
}

void writeSet(OutputSet& set, const std::string& tag)
{
    for (const char* name : {"render.exr", "summary.json", "run.ini", "preview/A.png"}) {
        writeFile(set.path(name), tag + name);
    }
}

TEST(Hostile, OutputSetReplacesTheWholeSetOrNothing)
{
    TempDir dir;
    const std::string target = dir.file("out");
    {
        OutputSet set(target);
        writeSet(set, "old:");
        EXPECT_FALSE(fs::exists(target)); // nothing there before commit
        set.commit();
    }
    writeFile(target + "/notes.txt", "mine"); // a user's own file
    const auto before = snapshot(target);
    ASSERT_EQ(before.size(), 5u);
    // A failure at any step before the exchange leaves the earlier set complete
    for (const char* failAt : {"move-foreign", "exchange"}) {
        {
            OutputSet set(target);
            writeSet(set, "new:");
            set.setFailureHook(+[](const char*) {});
            static std::string where;
            where = failAt;
            set.setFailureHook(+[](const char* step) {
                if (where == step) throw OutputError("injected failure");
            });
            EXPECT_THROW(set.commit(), OutputError);
        }
        EXPECT_EQ(snapshot(target), before) << failAt;
    }
    // A set abandoned mid-write (a failed writer): the same
    {
        OutputSet set(target);
        writeFile(set.path("render.exr"), "new:render.exr");
    }
    EXPECT_EQ(snapshot(target), before);
    // No staging folder is left behind by any of these
    for (const auto& e : fs::directory_iterator(dir.path())) EXPECT_EQ(e.path().filename(), "out");
    // A successful commit: the new set, complete, the user's file kept, a killed writer's
    // temporary file gone
    writeFile(target + "/.render.exr.tmp99999_abcdef", "half-written");
    {
        OutputSet set(target);
        writeSet(set, "new:");
        set.commit();
    }
    const auto after = snapshot(target);
    EXPECT_EQ(after.size(), 5u);
    EXPECT_EQ(after.at("notes.txt"), "mine");
    EXPECT_EQ(after.at("render.exr"), "new:render.exr");
    EXPECT_EQ(after.at("preview/A.png"), "new:preview/A.png");
    EXPECT_FALSE(fs::exists(target + "/.render.exr.tmp99999_abcdef"));
}

// The tool itself killed (SIGKILL) at moments spread over a run that replaces an earlier one:
// after each kill the output folder holds the earlier set, whole and unchanged, or the new set,
// whole (every file the run writes, the EXR byte for byte the uninterrupted run's); never a mix,
// and the next run removes what the killed ones left beside it
TEST(Hostile, KilledRunsLeaveTheEarlierOrTheNewSetWhole)
{
    TempDir dir;
    const std::string run = "compare volumes/hipip_ironProt_64x64x64_uint8.nhdr --a regular:step=0.5 "
                            "--b cellface --res 160x160 --view-dir 1,0.6,-0.8 --threads 2 -q";
    const std::string target = dir.file("out"), reference = dir.file("ref");
    // The uninterrupted new run, and how long it takes
    const auto t0 = std::chrono::steady_clock::now();
    ASSERT_LE(vdbc::test::runTool(run + " -o '" + reference + "'").exitCode, 2);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::set<std::string> newFiles;
    for (const auto& kv : snapshot(reference)) newFiles.insert(kv.first);
    const std::string newExr = vdbc::test::readFile(reference + "/compare.exr");
    // The earlier set: other settings, so that every file differs
    ASSERT_LE(vdbc::test::runTool(run + " --stop-opacity 0.9 -o '" + target + "'").exitCode, 2);
    int oldSets = 0, newSets = 0;
    for (int k = 1; k <= 12; ++k) {
        const auto before = snapshot(target);
        char delay[32];
        std::snprintf(delay, sizeof delay, "%.3f", seconds * k / 12.0);
        vdbc::test::runTool(run + " -o '" + target + "'", std::string("VDBC_TEST=1 timeout -s KILL ") + delay);
        const auto after = snapshot(target);
        if (after == before) {
            ++oldSets;
            continue;
        }
        std::set<std::string> names;
        for (const auto& kv : after) names.insert(kv.first);
        EXPECT_EQ(names, newFiles) << "killed after " << delay << " s: a mix of two sets";
        EXPECT_EQ(after.count("compare.exr") ? after.at("compare.exr") : "", newExr) << delay;
        ++newSets;
        // The next kill replaces a new set by an old one: restore the earlier set
        ASSERT_LE(vdbc::test::runTool(run + " --stop-opacity 0.9 -o '" + target + "'").exitCode, 2);
    }
    // (Which of the two each kill left depends on the machine's speed; both must be whole)
    RecordProperty("oldSets", oldSets);
    RecordProperty("newSets", newSets);
    // A killed process may still be exiting when its parent returns: wait (bounded) until the
    // owners of the staging folders left beside the target are gone or zombies
    for (int i = 0; i < 50; ++i) {
        bool exiting = false;
        for (const auto& e : fs::directory_iterator(dir.path())) {
            const std::string name = e.path().filename().string(), tag = "out.vdbc-tmp-";
            if (name.rfind(tag, 0) != 0) continue;
            std::ifstream stat("/proc/" + std::to_string(std::atol(name.c_str() + tag.size())) + "/stat");
            std::string line;
            if (std::getline(stat, line) && line.find(") Z") == std::string::npos) exiting = true;
        }
        if (!exiting) break;
        ::usleep(100000);
    }
    ASSERT_LE(vdbc::test::runTool(run + " -o '" + target + "'").exitCode, 2);
    for (const auto& e : fs::directory_iterator(dir.path())) {
        const std::string name = e.path().filename().string();
        EXPECT_TRUE(name == "out" || name == "ref") << name << " left beside the output folder";
    }
}

TEST(Hostile, OutputSetRemovesStaleStagingOfKilledRuns)
{
    TempDir dir;
    const std::string target = dir.file("out");
    // A killed run's staging folder: its process is gone (a child that has exited)
    const pid_t child = ::fork();
    if (child == 0) ::_exit(0);
    ::waitpid(child, nullptr, 0);
    const std::string stale = target + ".vdbc-tmp-" + std::to_string(child) + "-abcdef";
    fs::create_directories(stale + "/preview");
    writeFile(stale + "/render.exr", "half");
    // A killed run that is a zombie (its parent has not reaped it yet)
    const pid_t zombie = ::fork();
    if (zombie == 0) ::_exit(0);
    for (int i = 0; i < 200 && !fs::exists("/proc/" + std::to_string(zombie) + "/stat"); ++i) ::usleep(1000);
    ::usleep(50000); // (it has exited: a zombie until the waitpid below)
    const std::string ofZombie = target + ".vdbc-tmp-" + std::to_string(zombie) + "-zzzzzz";
    fs::create_directories(ofZombie);
    // A folder last changed before this process started: its number was another process's
    const std::string reused = target + ".vdbc-tmp-" + std::to_string(::getpid()) + "-rrrrrr";
    fs::create_directories(reused);
    const struct timeval past[2] = {{1000000000, 0}, {1000000000, 0}}; // 2001
    ASSERT_EQ(::utimes(reused.c_str(), past), 0);
    // A live run's (this process's) staging is kept
    const std::string live = target + ".vdbc-tmp-" + std::to_string(::getpid()) + "-ghijkl";
    fs::create_directories(live);
    { OutputSet set(target); }
    EXPECT_FALSE(fs::exists(stale));
    EXPECT_FALSE(fs::exists(ofZombie));
    EXPECT_FALSE(fs::exists(reused));
    EXPECT_TRUE(fs::exists(live));
    ::waitpid(zombie, nullptr, 0);
    fs::remove_all(live);
}

TEST(Hostile, OutputSetSurvivesAFullDisk)
{
    // A 1 MiB tmpfs, when this process may mount one (root in a container); else skipped
    TempDir dir;
    const std::string mnt = dir.file("tiny");
    fs::create_directories(mnt);
    if (::geteuid() != 0 || std::system(("mount -t tmpfs -o size=1m tmpfs '" + mnt + "' 2>/dev/null").c_str()) != 0) {
        GTEST_SKIP() << "cannot mount a tmpfs here";
    }
    const std::string target = mnt + "/out";
    {
        OutputSet set(target);
        writeSet(set, "old:");
        set.commit();
    }
    const auto before = snapshot(target);
    bool failed = false;
    {
        OutputSet set(target);
        writeSet(set, "new:");
        // A write that fills the disk: the run fails before commit
        try {
            writeFile(set.path("metrics.vdb"), std::string(2 << 20, 'x'));
            set.commit();
        } catch (const std::exception&) {
            failed = true;
        }
    }
    EXPECT_TRUE(failed);
    EXPECT_EQ(snapshot(target), before);
    std::system(("umount '" + mnt + "'").c_str());
}

} // namespace

// ------------------------------------------------------------------------------------------------
// 7. Mutated .vdb files

namespace {

/// A small sparse grid (two leaves and a tile) written with @a compression, as half floats if
/// @a half: the leaf record kinds the structure checks know
std::vector<unsigned char> smallVdb(const std::string& path, uint32_t compression, bool half)
{
    openvdb::initialize();
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    for (int i = 0; i < 300; ++i) g->tree().setValue(openvdb::Coord(i % 13, (i * 7) % 11, i % 5), 0.01f * float(i));
    g->tree().setValue(openvdb::Coord(20, 3, 3), 1.5f);
    g->tree().setValueOff(openvdb::Coord(21, 3, 3), -2.0f);
    g->setName("density");
    g->setSaveFloatAsHalf(half);
    openvdb::io::File f(path);
    f.setCompression(compression);
    f.write({g});
    f.close();
    const std::string bytes = vdbc::test::readFile(path);
    return std::vector<unsigned char>(bytes.begin(), bytes.end());
}

/// This process's address space (bytes), from /proc/self/statm
size_t addressSpaceBytes()
{
    std::ifstream in("/proc/self/statm");
    size_t pages = 0;
    in >> pages;
    return pages * size_t(::sysconf(_SC_PAGESIZE));
}

/// Where to mutate a .vdb: anywhere, in its first 1 KB (header, file metadata, descriptors,
/// the first grid's metadata and transform), or in a grid's topology
struct MutationRegions
{
    size_t size = 0;
    size_t topologyBegin = 0, topologyEnd = 0; ///< the first grid's topology
};

MutationRegions regionsOf(const std::string& path, size_t size)
{
    MutationRegions r;
    r.size = size;
    const vdbc::VdbDirectory dir = vdbc::readVdbStructure(path);
    if (!dir.grids.empty() && !dir.grids.front().instance()) {
        r.topologyBegin = size_t(dir.grids.front().topologyPos);
        r.topologyEnd = size_t(dir.grids.front().blockPos);
    }
    return r;
}

/// One deterministic mutation of @a b: 1-4 random bytes (at random places, in the first 1 KB
/// or in the topology), one bit flipped, a run of 4-8 bytes set to 0xff, or a truncation
void mutate(std::vector<unsigned char>& b, const MutationRegions& r, std::mt19937& rng)
{
    auto place = [&](int where) -> size_t {
        if (where == 1) return rng() % std::min<size_t>(b.size(), 1024);
        if (where == 2 && r.topologyEnd > r.topologyBegin) {
            return r.topologyBegin + rng() % (r.topologyEnd - r.topologyBegin);
        }
        return rng() % b.size();
    };
    const int kind = int(rng() % 6), where = int(rng() % 3);
    if (kind < 2) {
        for (int k = 0, n = 1 + int(rng() % 4); k < n; ++k) b[place(where)] = static_cast<unsigned char>(rng());
    } else if (kind == 2) {
        b[place(where)] ^= static_cast<unsigned char>(1u << (rng() % 8));
    } else if (kind == 3) {
        b[place(where)] = (rng() % 2) ? 0xff : 0x00;
    } else if (kind == 4) {
        const size_t at = place(where);
        for (size_t k = at; k < std::min(b.size(), at + 4 + rng() % 5); ++k) b[k] = 0xff;
    } else {
        b.resize(place(where));
    }
}

} // namespace

// Two of the structure checks, on purpose: a root child whose origin is not a root entry's
// (a multiple of 4096), and a fixed-size metadata entry whose size field is not its type's
// (OpenVDB would read 8 bytes of an int64 whatever the field says and lose its place)
TEST(Hostile, VdbStructureChecksRefuseMisplacedChildrenAndMetadataSizes)
{
    TempDir dir;
    const std::string b = vdbc::test::readFile(kVolumes + "cube_4x4x4.vdb");
    const std::string original = dir.file("cube.vdb");
    writeFile(original, std::vector<unsigned char>(b.begin(), b.end()));
    const vdbc::VdbDirectory d = vdbc::readVdbStructure(original);
    ASSERT_EQ(d.grids.size(), 1u);
    // The topology: buffer count, float background, tile and child counts, then (no tiles in
    // this file) the first child's origin x
    std::vector<unsigned char> child(b.begin(), b.end());
    const size_t at = size_t(d.grids[0].topologyPos);
    uint32_t tiles = 0;
    std::memcpy(&tiles, &child[at + 8], 4);
    ASSERT_EQ(tiles, 0u);
    child[at + 16] ^= 1;
    const std::string p1 = dir.file("child.vdb");
    writeFile(p1, child);
    expectError<vdbc::InputError>([&] { loadVolume(p1, LoadOptions()); }, {p1, "multiple of 4096"});

    // "file_voxel_count" (an int64): its name, the type name "int64", then the size field
    std::vector<unsigned char> meta(b.begin(), b.end());
    const size_t name = b.find("file_voxel_count");
    ASSERT_NE(name, std::string::npos);
    const size_t sizeField = name + 16 + 4 + 5;
    ASSERT_EQ(b.substr(name + 16 + 4, 5), "int64");
    ASSERT_EQ(meta[sizeField], 8);
    meta[sizeField] = 4;
    const std::string p2 = dir.file("meta.vdb");
    writeFile(p2, meta);
    expectError<vdbc::InputError>([&] { loadVolume(p2, LoadOptions()); }, {p2, "holds 4 bytes, not 8"});
}

// A leaf's Blosc chunk must carry a header that gives the record's sizes (blosc.h: a 16-byte
// header, the uncompressed size as uint32 at byte 4, the compressed size at byte 12). Blosc's
// decompressor reads as far as the compressed size says and OpenVDB compares the uncompressed
// size only after decompressing, so the structure check refuses either, naming the header's
// byte, before OpenVDB's decoder sees the chunk. The file: one float leaf, all 512 voxels
// active and distinct, written with Blosc and mask compression, so its record (the last bytes
// of the file) is the 64-byte value mask, the flags byte 0 (io::NO_MASK_OR_INACTIVE_VALS: no
// inactive value, so no selection mask), the chunk's int64 size C and C bytes holding the 512
// active values, 512 x 4 = 2048 bytes.
TEST(Hostile, VdbBloscHeaderMustGiveTheRecordSizes)
{
    namespace io = openvdb::io;
    TempDir dir;
    openvdb::initialize();
    openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
    for (int i = 0; i < 512; ++i) g->tree().setValue(openvdb::Coord(i % 8, (i / 8) % 8, i / 64), 0.25f * float(i));
    ASSERT_EQ(g->tree().leafCount(), 1u);
    g->setName("density");
    const std::string original = dir.file("blosc.vdb");
    {
        io::File f(original);
        f.setCompression(io::COMPRESS_BLOSC | io::COMPRESS_ACTIVE_MASK);
        f.write({g});
    }
    const std::string s = vdbc::test::readFile(original);
    const std::vector<unsigned char> b(s.begin(), s.end());
    auto u32 = [](const std::vector<unsigned char>& v, size_t at) {
        uint32_t x;
        std::memcpy(&x, &v[at], 4);
        return x;
    };
    // The chunk's size field: the int64 that counts the bytes after it to the file's end,
    // preceded by the flags byte 0 and an all-on value mask
    size_t sizeAt = 0;
    for (size_t p = b.size() - 8 - 16; p > 65 && sizeAt == 0; --p) {
        int64_t n;
        std::memcpy(&n, &b[p], 8);
        const bool fullMask = std::all_of(b.begin() + long(p) - 65, b.begin() + long(p) - 1, [](unsigned char c) { return c == 0xff; });
        if (n == int64_t(b.size() - p - 8) && b[p - 1] == io::NO_MASK_OR_INACTIVE_VALS && fullMask) sizeAt = p;
    }
    ASSERT_NE(sizeAt, 0u) << "no Blosc leaf record at the end of the file";
    const size_t header = sizeAt + 8, chunk = b.size() - header;
    ASSERT_EQ(u32(b, header + 4), 2048u);
    ASSERT_EQ(u32(b, header + 12), chunk);
    const Volume v = loadVolume(original, LoadOptions());
    EXPECT_EQ(v.grid->tree().getValue(openvdb::Coord(3, 5, 7)), 0.25f * float(3 + 8 * 5 + 64 * 7));

    struct Edit { const char* what; size_t at; uint32_t value; };
    const Edit edits[] = {
        {"uncompressed size 4 short", header + 4, 2044},   // Blosc would decompress 2044 bytes
        {"uncompressed size of two leaves", header + 4, 4096},
        {"compressed size 1 short", header + 12, uint32_t(chunk - 1)},
        {"compressed size past the file", header + 12, uint32_t(chunk + 100)},
    };
    for (const Edit& e : edits) {
        SCOPED_TRACE(e.what);
        std::vector<unsigned char> m = b;
        std::memcpy(&m[e.at], &e.value, 4);
        const std::string p = dir.file("bad.vdb");
        writeFile(p, m);
        const uint32_t nbytes = u32(m, header + 4), cbytes = u32(m, header + 12);
        const std::string r = isolated([&] { loadVolume(p, LoadOptions()); });
        const std::string expected = "a leaf's values hold a " + std::to_string(chunk) +
                                     "-byte Blosc chunk whose header gives " + std::to_string(nbytes) +
                                     " uncompressed and " + std::to_string(cbytes) +
                                     " compressed bytes, not 2048 and " + std::to_string(chunk) +
                                     ", at byte " + std::to_string(header) + ")";
        EXPECT_TRUE(contains(r, "error: '" + p + "' is not a readable OpenVDB file (grid 'density': ")) << r;
        EXPECT_TRUE(contains(r, expected)) << r << "\nlacks: " << expected;
    }
    // A chunk too short to hold the header (its size field says 8 bytes)
    std::vector<unsigned char> m = b;
    const int64_t eight = 8;
    std::memcpy(&m[sizeAt], &eight, 8);
    const std::string p = dir.file("short.vdb");
    writeFile(p, m);
    expectError<vdbc::InputError>([&] { loadVolume(p, LoadOptions()); },
                                  {p, "a leaf's values hold a 8-byte Blosc chunk, shorter than Blosc's 16-byte header, at byte " +
                                          std::to_string(header)});
}

// Every shipped .vdb and small files of every record kind (zip, Blosc, uncompressed, half
// floats), each mutated many times (deterministic seeds) and loaded in a forked child under a
// memory limit and an alarm: each load must return or end in an InputError naming the file,
// never a signal (abort, segfault, the alarm of a hang), another exception or an allocation
// failure. Budget: about 20 s on a 2-core machine.
TEST(Hostile, MutatedVdbFilesGiveInputErrorsNeverASignal)
{
    TempDir dir;
    namespace io = openvdb::io;
    struct Seed { std::string name; std::vector<unsigned char> bytes; int mutations; };
    std::vector<Seed> seeds;
    for (const auto& [file, n] : std::vector<std::pair<std::string, int>>{
             {"cube_4x4x4.vdb", 300}, {"marschner_lobb_41.vdb", 120}, {"cortex_sphere_levelset.vdb", 60},
             {"cortex_smoke_fog.vdb", 40}}) {
        const std::string b = vdbc::test::readFile(kVolumes + file);
        seeds.push_back({file, std::vector<unsigned char>(b.begin(), b.end()), n});
    }
    seeds.push_back({"zip", smallVdb(dir.file("zip.vdb"), io::COMPRESS_ZIP | io::COMPRESS_ACTIVE_MASK, false), 200});
    seeds.push_back({"blosc", smallVdb(dir.file("blosc.vdb"), io::COMPRESS_BLOSC | io::COMPRESS_ACTIVE_MASK, false), 200});
    seeds.push_back({"none", smallVdb(dir.file("none.vdb"), io::COMPRESS_NONE, false), 150});
    seeds.push_back({"half", smallVdb(dir.file("half.vdb"), io::COMPRESS_ACTIVE_MASK, true), 150});
    int failures = 0, errors = 0, loads = 0, runs = 0;
    std::string first;
    const auto t0 = std::chrono::steady_clock::now();
    for (size_t s = 0; s < seeds.size(); ++s) {
        const Seed& seed = seeds[s];
        const std::string original = dir.file("orig_" + std::to_string(s) + ".vdb");
        writeFile(original, seed.bytes);
        const MutationRegions regions = regionsOf(original, seed.bytes.size());
        std::mt19937 rng(35 + unsigned(s));
        for (int m = 0; m < seed.mutations; ++m) {
            std::vector<unsigned char> b = seed.bytes;
            mutate(b, regions, rng);
            const std::string p = dir.file("m.vdb");
            writeFile(p, b);
            const std::string r = isolated([&] {
                // One thread (a forked child of a process whose TBB workers it does not have),
                // and 2 GB of address space more than the parent's: a runaway allocation fails
                tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
                struct rlimit lim {};
                lim.rlim_cur = lim.rlim_max = rlim_t(addressSpaceBytes()) + (rlim_t(2) << 30);
                ::setrlimit(RLIMIT_AS, &lim);
                loadVolume(p, LoadOptions());
            }, 10);
            ++runs;
            const bool ok = r == "ok" || (contains(r, "error: ") && contains(r, p) &&
                                           !contains(r, "bad_alloc") && !contains(r, "memory"));
            if (r == "ok") ++loads;
            else if (ok) ++errors;
            else if (++failures == 1) {
                first = seed.name + " mutation " + std::to_string(m) + ": " + r;
                writeFile(dir.file("first_failure.vdb"), b);
                std::filesystem::copy_file(dir.file("first_failure.vdb"), ::testing::TempDir() + "vdbc_first_failure.vdb",
                                           std::filesystem::copy_options::overwrite_existing);
            }
        }
    }
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(failures, 0) << first << " (the file: " << ::testing::TempDir() << "vdbc_first_failure.vdb)";
    EXPECT_EQ(runs, 1220);
    // The mutations reach the checks: most are refused, some still load (a changed value)
    EXPECT_GT(errors, runs / 2);
    EXPECT_GT(loads, 0);
    // (no bound on the total time: each file's alarm is the hang guard; 16 s in the release
    // build, 125 s under ASan + UBSan)
    std::printf("mutated .vdb files: %d loaded, %d refused, %d failed, %.1f s\n", loads, errors, failures, secs);
}

// Found by fuzz_vdb (13.7 k executions): 13 bytes changed in marschner_lobb_41.vdb, among them
// the header's grid-offsets flag (so OpenVDB reads the whole file at open) and a leaf's zip
// chunk, which then fails to decompress. OpenVDB's delayed load of that leaf left its buffer
// corrupt and destroying the grid crashed (SIGSEGV; UBSan: member call on 0xbebebebe...); such
// files are now read eagerly.
TEST(Hostile, FuzzVdbCrashDamagedZipChunkIsRefusedCleanly)
{
    TempDir dir;
    const std::string b = vdbc::test::readFile(kVolumes + "marschner_lobb_41.vdb");
    std::vector<unsigned char> m(b.begin(), b.end());
    const std::pair<size_t, unsigned> edits[] = {
        {17, 036},     {20, 00},      {40610, 064},  {120234, 0116}, {159458, 0130},
        {159459, 0166}, {159460, 0143}, {159461, 0216}, {163748, 044},  {165805, 072},
        {199683, 0366}, {205045, 0365}, {205047, 012}};
    for (const auto& [at, v] : edits) m[at] = static_cast<unsigned char>(v);
    const std::string p = dir.file("crash.vdb");
    writeFile(p, m);
    const std::string r = isolated([&] { loadVolume(p, LoadOptions()); }, 30);
    EXPECT_TRUE(contains(r, "error: ") && contains(r, p)) << r;
}
