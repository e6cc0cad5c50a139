/// @file backends.cpp
/// @brief Google Benchmark for issue 5's question of the sampling backend: would NanoVDB
/// (Debian libnanovdb-dev, header-only) read trilinear samples faster than the paths
/// vdb_compare reads them through?
///
///     build-bench/bench/vdbc_backends VOLUME.vdb [VOLUME.vdb ...] [--benchmark_repetitions=5]
///
/// Per volume, one thread, the same positions for every backend: regular positions one voxel
/// apart along the rays of a 512^2 orthographic view (index space, direction (0.3, -0.2, -1)
/// normalised), kept where the cell's lowest corner lies in a leaf of the tree (roughly what a
/// render that skips empty space samples; every backend pays the same leaf-border crossings).
/// Backends:
///   - openvdb_box: tools::BoxSampler::sample through a tree::ValueAccessor, the reference:
///     vdb_compare's trilinear values are these, bit for bit;
///   - vdbc_tree: TrilinearRecon::sample through LeafCacheAccessor (the scalar tree path);
///   - vdbc_tree_simd: BrickAccessor without a copy, eight samples at a time in SIMD
///     (detail::TreeBatch8, the path of sparse float volumes);
///   - vdbc_copy_simd: BrickAccessor over the dense voxel copy (BrickMap, dense layout), in
///     SIMD (the path of volumes whose blocks nearly all hold data); skipped where the copy
///     would exceed 2048 MB (the default budget);
///   - nanovdb: nanovdb::SampleFromVoxels<ReadAccessor, 1, false> (trilinear) on the grid
///     nanovdb::openToNanoVDB made of the same tree;
///   - nanovdb_cached: SampleFromVoxels<ReadAccessor, 1, true>, which keeps the cell's eight
///     values while consecutive samples stay in one cell.
/// Counters: per_sample (seconds per sample, printed with an SI prefix: "12.3n" = 12.3 ns),
/// samples, and against openvdb_box's values: same_bits (the fraction of samples whose float
/// is the same bits) and max_abs_diff. setup_ms: building what the backend reads (the copy;
/// NanoVDB's conversion; 0 where it reads the tree as loaded).
#include <vdbc/access/BrickMap.h>
#include <vdbc/integrate/Reconstruction.h>
#include <vdbc/io/VolumeLoader.h>

#include <nanovdb/NanoVDB.h>
#include <nanovdb/util/OpenToNanoVDB.h>
#include <nanovdb/util/SampleFromVoxels.h>
#include <openvdb/tools/Interpolation.h>

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace {

using vdbc::Coord;
using vdbc::Vec3d;
using ConstAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, /*IsSafe=*/false>;
using TreeCache = vdbc::LeafCacheAccessor<ConstAccessor>;

/// A run of positions eye + dir (base + k dt), k = k0 .. k1, dt = 1.
struct Run
{
    Vec3d eye;
    double base;
    uint32_t k0, k1;
};

struct Workload
{
    std::string name;
    vdbc::Volume volume;
    Vec3d dir;
    std::vector<Run> runs;
    uint64_t samples = 0;
    std::vector<float> reference; ///< openvdb_box's value of every sample, in run order
};

constexpr int kRes = 512;
constexpr double kDt = 1.0;

Workload makeWorkload(const std::string& path)
{
    Workload w;
    w.name = std::filesystem::path(path).stem().string();
    w.volume = vdbc::loadVolume(path, vdbc::LoadOptions{});
    const openvdb::FloatTree& tree = w.volume.grid->tree();
    const Vec3d lo = w.volume.isBBox.min().asVec3d(), hi = w.volume.isBBox.max().asVec3d();
    w.dir = Vec3d(0.3, -0.2, -1.0);
    w.dir.normalize();
    // An orthonormal frame around the direction, and a square of rays covering the box
    Vec3d u = w.dir.cross(Vec3d(0.0, 1.0, 0.0));
    u.normalize();
    const Vec3d v = u.cross(w.dir);
    const Vec3d centre = 0.5 * (lo + hi);
    const double radius = 0.5 * (hi - lo).length();
    ConstAccessor acc(tree);
    for (int y = 0; y < kRes; ++y) {
        for (int x = 0; x < kRes; ++x) {
            const double a = ((x + 0.5) / kRes * 2.0 - 1.0) * radius;
            const double b = ((y + 0.5) / kRes * 2.0 - 1.0) * radius;
            const Vec3d eye = centre + a * u + b * v - 1.01 * radius * w.dir;
            // Clip to the box of the voxel centres (slabs)
            double t0 = 0.0, t1 = std::numeric_limits<double>::max();
            for (int i = 0; i < 3; ++i) {
                if (w.dir[i] == 0.0) {
                    if (eye[i] < lo[i] || eye[i] > hi[i]) t1 = -1.0;
                    continue;
                }
                double ta = (lo[i] - eye[i]) / w.dir[i], tb = (hi[i] - eye[i]) / w.dir[i];
                if (ta > tb) std::swap(ta, tb);
                t0 = std::max(t0, ta);
                t1 = std::min(t1, tb);
            }
            if (!(t0 < t1)) continue;
            const uint32_t kLast = uint32_t(std::floor((t1 - t0) / kDt));
            // Runs of positions whose cell's lowest corner lies in a leaf
            bool open = false;
            for (uint32_t k = 0; k <= kLast; ++k) {
                const Vec3d p = eye + w.dir * (t0 + double(k) * kDt);
                const bool inLeaf = acc.probeConstLeaf(vdbc::detail::floorCoord(p)) != nullptr;
                if (inLeaf && !open) {
                    w.runs.push_back(Run{eye, t0, k, k});
                    open = true;
                } else if (inLeaf) {
                    w.runs.back().k1 = k;
                } else {
                    open = false;
                }
            }
        }
    }
    for (const Run& r : w.runs) w.samples += uint64_t(r.k1 - r.k0) + 1;
    // The reference values
    w.reference.reserve(w.samples);
    for (const Run& r : w.runs) {
        for (uint32_t k = r.k0; k <= r.k1; ++k) {
            w.reference.push_back(
                openvdb::tools::BoxSampler::sample(acc, r.eye + w.dir * (r.base + double(k) * kDt)));
        }
    }
    return w;
}

/// Every sample through @a sampleRun(run, out) (which writes the run's values to out), timed;
/// then the values compared with the reference.
template<class SampleRunT>
void timeBackend(benchmark::State& state, const Workload& w, double setupSeconds,
                 SampleRunT&& sampleRun)
{
    std::vector<float> values(w.samples);
    for (auto _ : state) {
        float* out = values.data();
        for (const Run& r : w.runs) out = sampleRun(r, out);
        benchmark::DoNotOptimize(values.data());
        benchmark::ClobberMemory();
    }
    uint64_t same = 0;
    double maxDiff = 0.0;
    for (size_t i = 0; i < values.size(); ++i) {
        same += std::memcmp(&values[i], &w.reference[i], sizeof(float)) == 0 ? 1 : 0;
        maxDiff = std::max(maxDiff, std::abs(double(values[i]) - double(w.reference[i])));
    }
    state.counters["per_sample"] = benchmark::Counter(
        double(w.samples), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
    state.counters["samples"] = double(w.samples);
    state.counters["same_bits"] = double(same) / double(std::max<size_t>(values.size(), 1));
    state.counters["max_abs_diff"] = maxDiff;
    state.counters["setup_ms"] = setupSeconds * 1e3;
}

double secondsOf(const std::function<void()>& f)
{
    const auto t = std::chrono::steady_clock::now();
    f();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

/// Scalar samples of a run through @a sample(position).
template<class F>
float* scalarRun(const Workload& w, const Run& r, float* out, F&& sample)
{
    for (uint32_t k = r.k0; k <= r.k1; ++k) *out++ = sample(r.eye + w.dir * (r.base + double(k) * kDt));
    return out;
}

/// A run through BrickAccessor::trilinearRun, eight at a time (one by one where a batch
/// declines, as the ray loop does).
template<class AccT>
float* simdRun(const Workload& w, const AccT& acc, const Run& r, float* out)
{
    alignas(32) double ts[8];
    alignas(32) float vs[8];
    for (uint64_t k = r.k0; k <= r.k1; k += 8) {
        const int n = int(std::min<uint64_t>(8, uint64_t(r.k1) - k + 1));
        if (!acc.trilinearRun(r.eye, w.dir, r.base, k, kDt, n, ts, vs)) {
            for (int j = 0; j < n; ++j) {
                vs[j] = vdbc::TrilinearRecon::sample(acc, r.eye + w.dir * (r.base + double(k + j) * kDt));
            }
        }
        std::memcpy(out, vs, sizeof(float) * size_t(n));
        out += n;
    }
    return out;
}

void registerVolume(const std::shared_ptr<const Workload>& wp)
{
    const std::string& name = wp->name;
    auto reg = [&](const std::string& backend, std::function<void(benchmark::State&)> f) {
        benchmark::RegisterBenchmark((name + "/" + backend).c_str(), std::move(f))
            ->Unit(benchmark::kMillisecond);
    };
    reg("openvdb_box", [wp](benchmark::State& st) {
        const Workload& w = *wp;
        ConstAccessor acc(w.volume.grid->tree());
        timeBackend(st, w, 0.0, [&](const Run& r, float* out) {
            return scalarRun(w, r, out, [&](const Vec3d& p) { return openvdb::tools::BoxSampler::sample(acc, p); });
        });
    });
    reg("vdbc_tree", [wp](benchmark::State& st) {
        const Workload& w = *wp;
        ConstAccessor acc(w.volume.grid->tree());
        TreeCache cached(acc);
        timeBackend(st, w, 0.0, [&](const Run& r, float* out) {
            return scalarRun(w, r, out, [&](const Vec3d& p) { return vdbc::TrilinearRecon::sample(cached, p); });
        });
    });
    reg("vdbc_tree_simd", [wp](benchmark::State& st) {
        const Workload& w = *wp;
        ConstAccessor acc(w.volume.grid->tree());
        TreeCache cached(acc);
        const vdbc::BrickAccessor<TreeCache> bricked(nullptr, cached, true);
        timeBackend(st, w, 0.0, [&](const Run& r, float* out) { return simdRun(w, bricked, r, out); });
    });
    reg("vdbc_copy_simd", [wp](benchmark::State& st) {
        const Workload& w = *wp;
        const openvdb::CoordBBox& box = w.volume.isBBox;
        std::unique_ptr<vdbc::BrickMap> map;
        const double setup = secondsOf([&] {
            map = vdbc::BrickMap::build(w.volume.grid->tree(),
                                        openvdb::CoordBBox(box.min().offsetBy(-1), box.max().offsetBy(2)),
                                        size_t(2048) << 20, vdbc::BrickMap::LayoutChoice::Dense);
        });
        if (!map) {
            st.SkipWithError("no dense copy within 2048 MB");
            return;
        }
        ConstAccessor acc(w.volume.grid->tree());
        TreeCache cached(acc);
        const vdbc::BrickAccessor<TreeCache> bricked(map.get(), cached, true);
        timeBackend(st, w, setup, [&](const Run& r, float* out) { return simdRun(w, bricked, r, out); });
    });
    auto nano = [wp](benchmark::State& st, auto useCache) {
        const Workload& w = *wp;
        nanovdb::GridHandle<nanovdb::HostBuffer> handle;
        const double setup = secondsOf([&] { handle = nanovdb::openToNanoVDB(*w.volume.grid); });
        const nanovdb::FloatGrid* grid = handle.grid<float>();
        if (!grid) {
            st.SkipWithError("openToNanoVDB gave no float grid");
            return;
        }
        const auto acc = grid->getAccessor();
        const nanovdb::SampleFromVoxels<std::decay_t<decltype(acc)>, 1, decltype(useCache)::value> sampler(acc);
        st.counters["nanovdb_MB"] = double(handle.size()) / 1048576.0;
        timeBackend(st, w, setup, [&](const Run& r, float* out) {
            return scalarRun(w, r, out, [&](const Vec3d& p) { return sampler(nanovdb::Vec3d(p[0], p[1], p[2])); });
        });
    };
    reg("nanovdb", [nano](benchmark::State& st) { nano(st, std::false_type{}); });
    reg("nanovdb_cached", [nano](benchmark::State& st) { nano(st, std::true_type{}); });
}

} // namespace

int main(int argc, char** argv)
{
    benchmark::Initialize(&argc, argv);
    // What is left after Google Benchmark's own flags: the volumes
    if (argc < 2) {
        std::fprintf(stderr, "usage: %s VOLUME.vdb [VOLUME.vdb ...] [--benchmark_...]\n", argv[0]);
        return 2;
    }
    openvdb::initialize();
    for (int i = 1; i < argc; ++i) {
        if (argv[i][0] == '-') {
            std::fprintf(stderr, "%s: unknown option '%s' (Google Benchmark's are --benchmark_...)\n",
                         argv[0], argv[i]);
            return 2;
        }
        auto w = std::make_shared<const Workload>(makeWorkload(argv[i]));
        std::fprintf(stderr, "%s: %zu runs, %llu samples\n", w->name.c_str(), w->runs.size(),
                     static_cast<unsigned long long>(w->samples));
        registerVolume(w);
    }
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
