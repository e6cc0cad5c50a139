/// @file TestGridIO.cpp
/// @brief Image -> 2D FloatGrid conversion (y-flip, mask, name, metadata), hit-count grids and
/// .vdb round trip.

#include <vdbc/core/Exceptions.h>
#include <vdbc/io/GridIO.h>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <tbb/global_control.h>

#include "support/TempDir.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>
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

/// A 3x2 image, no symmetry:   row 0 (top):    1 2 3
///                             row 1 (bottom): 4 5 6
/// with mask                   row 0:          1 0 1
///                             row 1:          1 7 0   (any non-zero byte counts)
vdbc::Channel makeChannel()
{
    return vdbc::Channel{"A.tau0.volDist", {1.f, 2.f, 3.f, 4.f, 5.f, 6.f}};
}
const std::vector<uint8_t> kMask = {1, 0, 1, 1, 7, 0};

using openvdb::Coord;

/// Checks the y-flipped, masked voxels of makeChannel()/kMask in @a grid.
void expectMaskedVoxels(const openvdb::FloatGrid& grid)
{
    const openvdb::FloatGrid::ConstAccessor acc = grid.getConstAccessor();
    // Top row of the image is voxel row y = height-1 = 1
    EXPECT_TRUE(acc.isValueOn(Coord(0, 1, 0)));
    EXPECT_EQ(acc.getValue(Coord(0, 1, 0)), 1.f);
    EXPECT_FALSE(acc.isValueOn(Coord(1, 1, 0)));
    EXPECT_EQ(acc.getValue(Coord(1, 1, 0)), 0.f); // background, not the pixel value 2
    EXPECT_TRUE(acc.isValueOn(Coord(2, 1, 0)));
    EXPECT_EQ(acc.getValue(Coord(2, 1, 0)), 3.f);
    // Bottom row of the image is voxel row y = 0
    EXPECT_TRUE(acc.isValueOn(Coord(0, 0, 0)));
    EXPECT_EQ(acc.getValue(Coord(0, 0, 0)), 4.f);
    EXPECT_TRUE(acc.isValueOn(Coord(1, 0, 0)));
    EXPECT_EQ(acc.getValue(Coord(1, 0, 0)), 5.f);
    EXPECT_FALSE(acc.isValueOn(Coord(2, 0, 0)));
    EXPECT_EQ(acc.getValue(Coord(2, 0, 0)), 0.f);
    EXPECT_EQ(grid.activeVoxelCount(), openvdb::Index64(4));
    EXPECT_EQ(grid.evalActiveVoxelBoundingBox(),
              openvdb::CoordBBox(Coord(0, 0, 0), Coord(2, 1, 0)));
}

} // namespace

TEST(GridIO, ImageToGridFlipsYAndAppliesMask)
{
    openvdb::initialize();
    const openvdb::FloatGrid::Ptr grid = vdbc::imageToGrid(makeChannel(), 3, 2, kMask);
    ASSERT_TRUE(grid);
    expectMaskedVoxels(*grid);
    EXPECT_EQ(grid->background(), 0.f);
    EXPECT_EQ(grid->getName(), "A_tau0_volDist");
    EXPECT_EQ(grid->getGridClass(), openvdb::GRID_UNKNOWN);
    EXPECT_EQ(grid->metaValue<std::string>("vdbc_channel"), "A.tau0.volDist");
    EXPECT_EQ(grid->voxelSize(), openvdb::Vec3d(1.0));
    EXPECT_EQ(grid->transform().indexToWorld(openvdb::Vec3d(2, 1, 0)), openvdb::Vec3d(2, 1, 0));
}

TEST(GridIO, EmptyMaskMeansAllActiveEvenAtBackgroundValue)
{
    const vdbc::Channel c{"diff.R", {0.f, -1.f, 2.5f, 0.f}};
    const openvdb::FloatGrid::Ptr grid = vdbc::imageToGrid(c, 2, 2, {});
    EXPECT_EQ(grid->activeVoxelCount(), openvdb::Index64(4));
    const auto acc = grid->getConstAccessor();
    // (x, y) -> (x, 1 - y): pixel (0,0)=0 at voxel (0,1); pixel (1,0)=-1 at (1,1); ...
    EXPECT_TRUE(acc.isValueOn(Coord(0, 1, 0)));
    EXPECT_EQ(acc.getValue(Coord(1, 1, 0)), -1.f);
    EXPECT_EQ(acc.getValue(Coord(0, 0, 0)), 2.5f);
    EXPECT_TRUE(acc.isValueOn(Coord(1, 0, 0)));
    EXPECT_EQ(grid->getName(), "diff_R");
}

// The leaves are filled on their own, in parallel: the tree must be the one that setting every
// masked-in pixel through an accessor builds (OpenVDB's own way), down to the written bytes
TEST(GridIO, ImageToGridIsTheTreeAnAccessorBuilds)
{
    openvdb::initialize();
    std::mt19937 rng(11);
    for (const auto& [w, h] : std::vector<std::pair<int, int>>{{37, 23}, {8, 8}, {1, 17}, {64, 9}}) {
        vdbc::Channel c{"A.R", std::vector<float>(size_t(w) * size_t(h))};
        std::vector<uint8_t> mask(c.data.size());
        std::uniform_real_distribution<float> value(-2.0f, 2.0f);
        for (size_t i = 0; i < c.data.size(); ++i) {
            const unsigned r = rng() % 8;
            c.data[i] = r == 0 ? 0.0f : (r == 1 ? -0.0f : value(rng)); // background values too
            mask[i] = (rng() % 3) != 0 ? 1 : 0;
        }
        for (const bool masked : {true, false}) {
            SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h) + (masked ? " masked" : ""));
            const std::vector<uint8_t> m = masked ? mask : std::vector<uint8_t>{};
            openvdb::FloatGrid::Ptr ref = openvdb::FloatGrid::create(0.0f);
            auto acc = ref->getAccessor();
            for (int y = 0; y < h; ++y) {
                for (int x = 0; x < w; ++x) {
                    const size_t i = size_t(y) * size_t(w) + size_t(x);
                    if (masked && !mask[i]) continue;
                    acc.setValue(Coord(x, h - 1 - y, 0), c.data[i]);
                }
            }
            const openvdb::FloatGrid::Ptr g = vdbc::imageToGrid(c, w, h, m);
            EXPECT_EQ(g->activeVoxelCount(), ref->activeVoxelCount());
            EXPECT_EQ(g->tree().leafCount(), ref->tree().leafCount());
            std::ostringstream a, b;
            g->tree().writeTopology(a);
            g->tree().writeBuffers(a);
            ref->tree().writeTopology(b);
            ref->tree().writeBuffers(b);
            EXPECT_TRUE(a.str() == b.str()) << "the serialised trees differ";
        }
    }
}

TEST(GridIO, SizeMismatchIsRefused)
{
    EXPECT_THROW(vdbc::imageToGrid(makeChannel(), 2, 2, {}), std::invalid_argument);
    EXPECT_THROW(vdbc::imageToGrid(makeChannel(), 3, 2, {1, 0}), std::invalid_argument);
}

TEST(GridIO, VdbRoundTrip)
{
    TempDir dir("vdbc_grid_");
    const std::string path = dir.file("metrics.vdb");
    openvdb::GridPtrVec grids;
    grids.push_back(vdbc::imageToGrid(makeChannel(), 3, 2, kMask));
    grids.push_back(vdbc::imageToGrid(vdbc::Channel{"A.R", {0.5f, 0.25f, 0.f, 1.f, 2.f, 3.f}},
                                      3, 2, {}));
    openvdb::MetaMap meta;
    meta.insertMeta("vdbc_version", openvdb::StringMetadata("0.1.0"));
    meta.insertMeta("vdbc_spec_a", openvdb::StringMetadata("volume=a.vdb"));
    vdbc::writeVdb(path, grids, meta);
    EXPECT_EQ(entries(dir), std::vector<std::string>{"metrics.vdb"});

    openvdb::io::File file(path);
    file.open();
    const openvdb::MetaMap::Ptr fileMeta = file.getMetadata();
    EXPECT_EQ(fileMeta->metaValue<std::string>("vdbc_version"), "0.1.0");
    EXPECT_EQ(fileMeta->metaValue<std::string>("vdbc_spec_a"), "volume=a.vdb");

    const auto dist = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("A_tau0_volDist"));
    ASSERT_TRUE(dist);
    expectMaskedVoxels(*dist);
    EXPECT_EQ(dist->metaValue<std::string>("vdbc_channel"), "A.tau0.volDist");
    EXPECT_EQ(dist->getGridClass(), openvdb::GRID_UNKNOWN);

    const auto r = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("A_R"));
    ASSERT_TRUE(r);
    EXPECT_EQ(r->activeVoxelCount(), openvdb::Index64(6));
    EXPECT_EQ(r->tree().getValue(Coord(0, 1, 0)), 0.5f); // top-left pixel
    EXPECT_EQ(r->tree().getValue(Coord(2, 0, 0)), 3.f);  // bottom-right pixel
    EXPECT_EQ(r->metaValue<std::string>("vdbc_channel"), "A.R");
    file.close();
}

TEST(GridIO, LazyGridsWriteTheSameFileAndReleaseTheirTrees)
{
    // The lazy grids of metrics.vdb: the same voxels, names, metadata and statistics in the
    // file as imageToGrid's, and no tree left in memory once written
    TempDir dir("vdbc_grid_");
    const vdbc::Channel dist = makeChannel();
    const vdbc::Channel red{"A.R", {0.5f, 0.25f, 0.f, 1.f, 2.f, 3.f}};
    auto mask = std::make_shared<const std::vector<uint8_t>>(kMask);
    openvdb::GridPtrVec lazy{vdbc::lazyImageGrid(dist, 3, 2, mask), vdbc::lazyImageGrid(red, 3, 2, nullptr)};
    EXPECT_EQ(lazy[0]->activeVoxelCount(), openvdb::Index64(0)); // nothing built yet
    vdbc::writeVdb(dir.file("lazy.vdb"), lazy, openvdb::MetaMap());
    for (const auto& g : lazy) EXPECT_EQ(g->activeVoxelCount(), openvdb::Index64(0)) << g->getName();
    openvdb::GridPtrVec eager{vdbc::imageToGrid(dist, 3, 2, kMask), vdbc::imageToGrid(red, 3, 2, {})};
    vdbc::writeVdb(dir.file("eager.vdb"), eager, openvdb::MetaMap());

    openvdb::io::File a(dir.file("lazy.vdb")), b(dir.file("eager.vdb"));
    a.open();
    b.open();
    for (const char* name : {"A_tau0_volDist", "A_R"}) {
        SCOPED_TRACE(name);
        const auto ga = openvdb::gridPtrCast<openvdb::FloatGrid>(a.readGrid(name));
        const auto gb = openvdb::gridPtrCast<openvdb::FloatGrid>(b.readGrid(name));
        ASSERT_TRUE(ga && gb);
        EXPECT_EQ(ga->activeVoxelCount(), gb->activeVoxelCount());
        for (auto it = gb->cbeginValueOn(); it; ++it) {
            EXPECT_EQ(ga->tree().getValue(it.getCoord()), *it);
            EXPECT_TRUE(ga->tree().isValueOn(it.getCoord()));
        }
        EXPECT_EQ(ga->metaValue<std::string>("vdbc_channel"), gb->metaValue<std::string>("vdbc_channel"));
        // The statistics io::File adds (file_bbox_min/max, file_voxel_count) describe the grid
        EXPECT_EQ(ga->metaValue<openvdb::Vec3i>("file_bbox_min"), gb->metaValue<openvdb::Vec3i>("file_bbox_min"));
        EXPECT_EQ(ga->metaValue<openvdb::Vec3i>("file_bbox_max"), gb->metaValue<openvdb::Vec3i>("file_bbox_max"));
        EXPECT_EQ(ga->metaValue<openvdb::Int64>("file_voxel_count"), gb->metaValue<openvdb::Int64>("file_voxel_count"));
    }
    expectMaskedVoxels(*openvdb::gridPtrCast<openvdb::FloatGrid>(a.readGrid("A_tau0_volDist")));
    EXPECT_THROW(vdbc::lazyImageGrid(dist, 2, 2, nullptr), std::invalid_argument);
}

TEST(GridIO, HitCountGridCountsEveryEntry)
{
    // Hand-made lists: repeats, negative coordinates, both sides of leaf borders (7|8, -1|0,
    // -8|-9), and a far voxel in its own internal node
    const std::vector<Coord> voxels = {Coord(7, 0, 0),  Coord(8, 0, 0),   Coord(7, 0, 0),
                                       Coord(-1, 0, 0), Coord(0, -1, 0),  Coord(0, 0, -1),
                                       Coord(-8, 3, 5), Coord(-9, 3, 5),  Coord(-1, 0, 0),
                                       Coord(7, 0, 0),  Coord(5000, -7000, 123)};
    auto xform = openvdb::math::Transform::createLinearTransform(0.5);
    const auto g = vdbc::hitCountGrid(voxels, *xform, "B_tau1_hits");
    EXPECT_EQ(g->getName(), "B_tau1_hits");
    EXPECT_EQ(g->background(), 0.0f);
    EXPECT_EQ(g->transform(), *xform);
    EXPECT_EQ(g->activeVoxelCount(), openvdb::Index64(8));
    const std::vector<std::pair<Coord, float>> expected = {
        {Coord(7, 0, 0), 3.f},  {Coord(8, 0, 0), 1.f},  {Coord(-1, 0, 0), 2.f},
        {Coord(0, -1, 0), 1.f}, {Coord(0, 0, -1), 1.f}, {Coord(-8, 3, 5), 1.f},
        {Coord(-9, 3, 5), 1.f}, {Coord(5000, -7000, 123), 1.f}};
    for (const auto& [c, n] : expected) {
        EXPECT_TRUE(g->tree().isValueOn(c)) << c;
        EXPECT_EQ(g->tree().getValue(c), n) << c;
    }
    // Leaves of origins (0,0,0), (8,0,0), (-8,0,0) (for (-1,0,0) and (-8,3,5)), (0,-8,0),
    // (0,0,-8), (-16,0,0) and the far voxel's
    EXPECT_EQ(g->tree().leafCount(), openvdb::Index32(7));
    EXPECT_EQ(vdbc::hitCountGrid({}, *xform, "x")->activeVoxelCount(), openvdb::Index64(0));

    // The same tree as counting through an accessor, on 20000 random entries
    std::mt19937 rng(7);
    std::uniform_int_distribution<int> d(-40, 40);
    std::vector<Coord> many;
    openvdb::FloatGrid::Ptr ref = openvdb::FloatGrid::create(0.0f);
    auto acc = ref->getAccessor();
    for (int i = 0; i < 20000; ++i) {
        many.emplace_back(d(rng), d(rng), d(rng) * 20);
        acc.setValueOn(many.back(), acc.getValue(many.back()) + 1.0f);
    }
    const auto h = vdbc::hitCountGrid(many, *xform, "A_tau0_hits");
    EXPECT_EQ(h->activeVoxelCount(), ref->activeVoxelCount());
    EXPECT_EQ(h->tree().leafCount(), ref->tree().leafCount());
    double total = 0.0;
    for (auto it = h->cbeginValueOn(); it; ++it) {
        total += *it;
        EXPECT_EQ(*it, ref->tree().getValue(it.getCoord())) << it.getCoord();
    }
    EXPECT_EQ(total, 20000.0);
}

TEST(GridIO, LazyHitCountGridWritesTheSameGrid)
{
    TempDir dir("vdbc_grid_");
    const std::vector<Coord> voxels = {Coord(1, 2, 3), Coord(1, 2, 3), Coord(-20, 9, 0)};
    auto xform = openvdb::math::Transform::createLinearTransform(2.0);
    openvdb::GridPtrVec lazy{vdbc::lazyHitCountGrid(voxels, *xform, "A_tau0_hits")};
    EXPECT_EQ(lazy[0]->activeVoxelCount(), openvdb::Index64(0)); // nothing built yet
    vdbc::writeVdb(dir.file("lazy.vdb"), lazy, openvdb::MetaMap());
    EXPECT_EQ(lazy[0]->activeVoxelCount(), openvdb::Index64(0)); // released
    vdbc::writeVdb(dir.file("eager.vdb"), {vdbc::hitCountGrid(voxels, *xform, "A_tau0_hits")},
                   openvdb::MetaMap());
    openvdb::io::File a(dir.file("lazy.vdb")), b(dir.file("eager.vdb"));
    a.open();
    b.open();
    for (openvdb::io::File* f : {&a, &b}) {
        const auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(f->readGrid("A_tau0_hits"));
        ASSERT_TRUE(g);
        EXPECT_EQ(g->tree().getValue(Coord(1, 2, 3)), 2.0f);
        EXPECT_EQ(g->tree().getValue(Coord(-20, 9, 0)), 1.0f);
        EXPECT_EQ(g->activeVoxelCount(), openvdb::Index64(2));
        EXPECT_EQ(g->voxelSize(), openvdb::Vec3d(2.0));
        EXPECT_EQ(g->metaValue<openvdb::Vec3i>("file_bbox_min"), openvdb::Vec3i(-20, 2, 0));
        EXPECT_EQ(g->metaValue<openvdb::Vec3i>("file_bbox_max"), openvdb::Vec3i(1, 9, 3));
    }
}

TEST(GridIO, MissingFolderThrowsNamingIt)
{
    TempDir dir("vdbc_grid_");
    const std::string missing = dir.file("no_such_folder");
    openvdb::GridPtrVec grids{vdbc::imageToGrid(makeChannel(), 3, 2, kMask)};
    try {
        vdbc::writeVdb(missing + "/m.vdb", grids, openvdb::MetaMap());
        FAIL() << "expected OutputError";
    } catch (const vdbc::OutputError& e) {
        EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
    }
    EXPECT_TRUE(entries(dir).empty());
}

TEST(GridIO, TargetIsDirectoryFailsAndLeavesNoTemporary)
{
    TempDir dir("vdbc_grid_");
    fs::create_directory(dir.file("taken.vdb"));
    openvdb::GridPtrVec grids{vdbc::imageToGrid(makeChannel(), 3, 2, kMask)};
    EXPECT_THROW(vdbc::writeVdb(dir.file("taken.vdb"), grids, openvdb::MetaMap()),
                 vdbc::OutputError);
    EXPECT_TRUE(fs::is_directory(dir.file("taken.vdb")));
    EXPECT_EQ(entries(dir), std::vector<std::string>{"taken.vdb"});
}

namespace {

/// @a path's bytes but the header's UUID (36 characters after the magic number, the file and
/// library versions and the grid-offsets flag: bytes [21, 57)), which every write draws anew.
std::string withoutUuid(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_GT(s.size(), size_t(57)) << path;
    if (s.size() > 57) s.erase(21, 36);
    return s;
}

} // namespace

TEST(GridIO, LazyImageGridsReadBackAsTheirImages)
{
    // Lazy grids build their trees while written: images of hundreds of leaves (partial
    // leaves at the right and bottom edges, leaves with a single active pixel) whose active
    // values include the background, -0, runs of one value and values that do not compress
    // read back pixel for pixel, with one worker or several
    TempDir dir("vdbc_grid_");
    const int w = 701, h = 37;
    vdbc::Channel noisy{"A.tau0.volDist", std::vector<float>(size_t(w) * h)};
    vdbc::Channel runs{"A.nSamples", std::vector<float>(size_t(w) * h)};
    auto mask = std::make_shared<std::vector<uint8_t>>(size_t(w) * h);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-1e3f, 1e3f);
    for (size_t p = 0; p < noisy.data.size(); ++p) {
        const int x = int(p % size_t(w)), y = int(p / size_t(w));
        noisy.data[p] = p % 11 == 0 ? 0.0f : (p % 13 == 0 ? -0.0f : u(rng));
        runs.data[p] = float(x / 40);
        // Holes, whole empty leaves, and leaves where only one pixel is active
        (*mask)[p] = (x / 8) % 5 == 3 ? (x % 8 == 2 && y % 8 == 5) : ((x * 7 + y * 3) % 10 != 0);
    }
    std::vector<openvdb::Coord> hits;
    for (int i = 0; i < 5000; ++i) hits.emplace_back(int(rng() % 300) - 150, int(rng() % 90), -int(rng() % 40));
    const auto xform = openvdb::math::Transform::createLinearTransform(0.5);
    auto grids = [&] {
        return openvdb::GridPtrVec{vdbc::lazyImageGrid(noisy, w, h, mask),
                                   vdbc::lazyImageGrid(runs, w, h, nullptr),
                                   vdbc::lazyHitCountGrid(hits, *xform, "A_tau0_hits")};
    };
    vdbc::writeVdb(dir.file("ours.vdb"), grids(), openvdb::MetaMap());
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        vdbc::writeVdb(dir.file("one.vdb"), grids(), openvdb::MetaMap());
    }
    EXPECT_EQ(withoutUuid(dir.file("one.vdb")), withoutUuid(dir.file("ours.vdb")));
    // More than one chunk of leaves, the values read back
    openvdb::io::File in(dir.file("ours.vdb"));
    in.open();
    const auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(in.readGrid("A_tau0_volDist"));
    ASSERT_TRUE(g);
    EXPECT_GT(g->tree().leafCount(), openvdb::Index32(64 * 3));
    for (size_t p = 0; p < noisy.data.size(); p += 97) {
        const Coord xyz(int(p % size_t(w)), h - 1 - int(p / size_t(w)), 0);
        EXPECT_EQ(g->tree().isValueOn(xyz), (*mask)[p] != 0) << p;
        if ((*mask)[p]) {
            EXPECT_EQ(g->tree().getValue(xyz), noisy.data[p]) << p;
        }
    }
}

