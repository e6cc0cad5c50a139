/// diff_fingerprint: every field of vdbc::diffGrids' results (doubles as hex floats) and a hash of
/// the four output grids, for 72 diffs of hand-made grids (float, double, int32, int64, bool,
/// mask, vec3s; random partial masks, one-sided leaves, +-0, tiles, level sets, differences
/// that round onto the histogram's bin edges, with and without the output grids; four option
/// sets). Two builds of lib/vdbc/diff/GridDiff.cpp give the same text exactly when their
/// results are bit-identical on these cases: `diff <(old/diff_fingerprint) <(new/diff_fingerprint)`.
#include <vdbc/diff/GridDiff.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <openvdb/tools/ValueTransformer.h>
#include <cstdio>
#include <random>
#include <cstring>
#include <cmath>
using namespace openvdb;
static void pd(const char* k, double v) { std::printf(" %s=%a", k, v); }
static void ps(const char* k, const vdbc::DiffStats& s) {
    std::printf(" %s{n=%llu", k, (unsigned long long)s.count); pd("max", s.maxAbs);
    std::printf(" ijk=%d,%d,%d", s.maxIjk.x(), s.maxIjk.y(), s.maxIjk.z());
    pd("wx", s.maxWorld[0]); pd("mean", s.mean); pd("meanAbs", s.meanAbs); pd("rms", s.rms); std::printf("}"); }
template<typename G> uint64_t hashGrid(const G& g) {
    uint64_t h = 1469598103934665603ull;
    auto mixb = [&](const void* p, size_t n) { const unsigned char* c = (const unsigned char*)p; for (size_t i = 0; i < n; ++i) { h ^= c[i]; h *= 1099511628211ull; } };
    for (auto it = g.tree().cbeginLeaf(); it; ++it) {
        Coord o = it->origin(); mixb(&o, sizeof o);
        mixb(&it->getValueMask(), sizeof(it->getValueMask()));
        if constexpr (!std::is_same<typename G::ValueType, bool>::value) mixb(it->buffer().data(), 512 * sizeof(typename G::ValueType));
    }
    for (auto it = g.tree().cbeginValueOn(); it; ++it) { if (it.isVoxelValue()) continue; Coord c = it.getCoord(); mixb(&c, sizeof c); auto v = *it; mixb(&v, sizeof v); }
    return h;
}
static void run(const char* name, GridBase::Ptr a, GridBase::Ptr b, vdbc::GridDiffOptions opt) {
    vdbc::GridDiffGrids grids;
    vdbc::GridDiffResult r = vdbc::diffGrids(a, b, opt, &grids);
    std::printf("%s: compared=%d note=%s act=%llu,%llu both=%llu onlyA=%llu onlyB=%llu vd=%llu id=%llu itd=%llu leaves=%llu,%llu ident=%llu",
        name, r.compared, r.note.c_str(), (unsigned long long)r.activeA, (unsigned long long)r.activeB, (unsigned long long)r.both,
        (unsigned long long)r.onlyA, (unsigned long long)r.onlyB, (unsigned long long)r.valueDiffers, (unsigned long long)r.inactiveDiffers,
        (unsigned long long)r.inactiveTilesDiffer, (unsigned long long)r.leavesA, (unsigned long long)r.leavesB, (unsigned long long)r.leavesIdentical);
    ps("d", r.d); pd("vmin", r.valueMin); pd("vmax", r.valueMax); pd("range", r.valueRange); pd("psnr", r.psnr); pd("hmax", r.histogramMax);
    std::printf(" hist=["); for (auto c : r.histogram) std::printf("%llu ", (unsigned long long)c); std::printf("] above=[");
    for (auto c : r.countAbove) std::printf("%llu ", (unsigned long long)c); std::printf("]");
    ps("angle", r.angleDeg); ps("sdf", r.sdfVoxels); ps("surf", r.surfaceDisplacement);
    if (grids.difference) std::printf(" g=%llx,%llx,%llx,%llx", (unsigned long long)hashGrid(*grids.difference), (unsigned long long)hashGrid(*grids.onlyA),
        (unsigned long long)hashGrid(*grids.onlyB), (unsigned long long)hashGrid(*grids.valueDiffers));
    std::printf("\n");
}
template<typename G, typename F> typename G::Ptr randomGrid(uint32_t seed, int n, F&& value) {
    auto g = G::create(); std::mt19937 rng(seed); std::uniform_int_distribution<int> c(-40, 40);
    for (int i = 0; i < n; ++i) g->tree().setValueOn(Coord(c(rng), c(rng), c(rng)), value(rng));
    return g;
}
template<typename G, typename F> typename G::Ptr perturb(const G& a, uint32_t seed, double p, F&& value) {
    auto b = a.deepCopy(); std::mt19937 rng(seed); std::uniform_real_distribution<double> u(0, 1);
    for (auto it = b->tree().beginLeaf(); it; ++it) {
        if (u(rng) < 0.3) continue; // leaves untouched
        for (Index n = 0; n < 512; ++n) {
            const double x = u(rng);
            if (x < p) it->setValueOn(n, value(rng));
            else if (x < 1.3 * p) it->setValueOff(n);
            else if (x < 1.4 * p) it->setValueOff(n, value(rng));
        }
    }
    std::uniform_int_distribution<int> c(-60, 60);
    for (int i = 0; i < 300; ++i) b->tree().setValueOn(Coord(c(rng), c(rng), c(rng)), value(rng));
    return b;
}
int main() {
    openvdb::initialize();
    std::vector<vdbc::GridDiffOptions> opts(4);
    opts[0].thresholds = {1e-6, 1e-6}; opts[1].thresholds = {0.3, 0.0, 2.0}; opts[1].absTol = 0.1; opts[1].histogramBins = 7;
    opts[2].relTol = 0.05; opts[2].histogramBins = 1000; opts[2].thresholds = {0.5}; opts[3].histogramBins = 1;
    for (size_t k = 0; k < opts.size(); ++k) {
        char nm[64];
        auto fv = [](std::mt19937& r) { std::uniform_real_distribution<float> u(-3, 3); float x = u(r); if (r() % 17 == 0) x = 0.0f; if (r() % 19 == 0) x = -0.0f; return x; };
        auto fa = randomGrid<FloatGrid>(1, 20000, fv);
        // dense leaves too
        for (int i = 0; i < 16; ++i) for (int j = 0; j < 16; ++j) for (int l = 0; l < 16; ++l) fa->tree().setValueOn(Coord(100 + i, j, l), float(i + j * 0.5 + l * 0.25));
        auto fb = perturb(*fa, 2, 0.05, fv);
        std::snprintf(nm, sizeof nm, "float%zu", k); run(nm, fa, fb, opts[k]);
        std::snprintf(nm, sizeof nm, "floatSame%zu", k); run(nm, fa, fa->deepCopy(), opts[k]);
        auto za = FloatGrid::create(); for (int i = 0; i < 8; ++i) for (int j = 0; j < 8; ++j) for (int l = 0; l < 8; ++l) za->tree().setValueOn(Coord(i, j, l), (i + j + l) % 3 == 0 ? -0.0f : 0.0f);
        auto zb = za->deepCopy(); zb->tree().setValueOn(Coord(7, 7, 7), 0.5f);
        std::snprintf(nm, sizeof nm, "zeros%zu", k); run(nm, za, zb, opts[k]); run(nm, za, za->deepCopy(), opts[k]);
        auto dv = [](std::mt19937& r) { std::uniform_real_distribution<double> u(-1e3, 1e3); return u(r); };
        auto da = randomGrid<DoubleGrid>(3, 20000, dv); auto db = perturb(*da, 4, 0.05, dv);
        std::snprintf(nm, sizeof nm, "double%zu", k); run(nm, da, db, opts[k]);
        auto iv = [](std::mt19937& r) { return int32_t(r() % 100) - 50; };
        auto ia = randomGrid<Int32Grid>(5, 20000, iv); auto ib = perturb(*ia, 6, 0.05, iv);
        std::snprintf(nm, sizeof nm, "int%zu", k); run(nm, ia, ib, opts[k]);
        auto lv = [](std::mt19937& r) { return int64_t(r()) << 20; };
        auto la = randomGrid<Int64Grid>(7, 20000, lv); auto lb = perturb(*la, 8, 0.05, lv);
        std::snprintf(nm, sizeof nm, "int64_%zu", k); run(nm, la, lb, opts[k]);
        auto bv = [](std::mt19937& r) { return bool(r() & 1); };
        auto ba = randomGrid<BoolGrid>(9, 20000, bv); auto bb = perturb(*ba, 10, 0.05, bv);
        std::snprintf(nm, sizeof nm, "bool%zu", k); run(nm, ba, bb, opts[k]);
        auto vv = [](std::mt19937& r) { std::uniform_real_distribution<float> u(-1, 1); return Vec3s(u(r), u(r), u(r)); };
        auto va = randomGrid<Vec3SGrid>(11, 20000, vv); auto vb = perturb(*va, 12, 0.05, vv);
        std::snprintf(nm, sizeof nm, "vec%zu", k); run(nm, va, vb, opts[k]);
        auto ma = MaskGrid::create(); ma->tree().topologyUnion(ia->tree()); auto mb = MaskGrid::create(); mb->tree().topologyUnion(ib->tree());
        std::snprintf(nm, sizeof nm, "mask%zu", k); run(nm, ma, mb, opts[k]);
        auto s1 = tools::createLevelSetSphere<FloatGrid>(20.0f, Vec3f(0), 0.5f, 3.0f);
        auto s2 = tools::createLevelSetSphere<FloatGrid>(20.0f, Vec3f(0.3f, 0.1f, 0), 0.5f, 3.0f);
        std::snprintf(nm, sizeof nm, "sphere%zu", k); run(nm, s1, s2, opts[k]);
        auto s3 = s1->deepCopy();
        tools::foreach(s3->beginValueOn(), [](const FloatGrid::ValueOnIter& it) { if (it.getCoord().x() > 0) it.setValue(*it + 0.05f); });
        std::snprintf(nm, sizeof nm, "sphereOffset%zu", k); run(nm, s1, s3, opts[k]);
        auto ta = FloatGrid::create(0.0f), tb = FloatGrid::create(0.5f);
        ta->tree().addTile(1, Coord(0, 0, 0), 3.0f, true); tb->tree().addTile(1, Coord(0, 0, 0), 3.0f, true);
        tb->tree().voxelizeActiveTiles(); tb->tree().setValueOn(Coord(1, 2, 3), 4.0f);
        ta->tree().addTile(2, Coord(128, 0, 0), 1.0f, true); tb->tree().addTile(2, Coord(128, 0, 0), 1.0f, true);
        tb->tree().addTile(2, Coord(0, 128, 0), 7.0f, true); ta->tree().addTile(2, Coord(0, 0, 128), 2.0f, false);
        ta->tree().setValueOn(Coord(5000, 5, 5), 1.0f);
        std::snprintf(nm, sizeof nm, "tiles%zu", k); run(nm, ta, tb, opts[k]);
        { // float differences rounding onto the bin edges k/64 (and the no-grids path)
            auto ea = FloatGrid::create(), eb = FloatGrid::create(); int i = 0;
            ea->tree().setValueOn(Coord(0, 0, 0), 0.0f); eb->tree().setValueOn(Coord(0, 0, 0), 1.0f);
            for (int q = 1; q < 1000; ++q) for (float x : {std::ldexp(1.0f, -40), 0.0f, -std::ldexp(1.0f, -40)}) {
                ++i; Coord c(i % 32, (i / 32) % 32, i / 1024); ea->tree().setValueOn(c, x); eb->tree().setValueOn(c, float(q) / 64.0f / 16.0f); }
            std::snprintf(nm, sizeof nm, "edges%zu", k); run(nm, ea, eb, opts[k]);
            vdbc::GridDiffResult r2 = vdbc::diffGrids(ea, eb, opts[k], nullptr);
            std::printf("edgesNoGrids%zu: hist=[", k); for (auto c : r2.histogram) std::printf("%llu ", (unsigned long long)c); std::printf("]\n");
            vdbc::GridDiffResult r3 = vdbc::diffGrids(fa, fb, opts[k], nullptr);
            std::printf("floatNoGrids%zu: hist=[", k); for (auto c : r3.histogram) std::printf("%llu ", (unsigned long long)c); std::printf("]\n");
        }
        run("missing", fa, nullptr, opts[k]); run("types", fa, da, opts[k]);
    }
    return 0;
}
