/// @file kernels.cpp
/// @brief Google Benchmark target for the per-sample kernels (issue 5): nanoseconds per sample
/// for each sampling strategy x reconstruction x value mode of the one ray integrator.
///
///     build-bench/bench/vdbc_kernels [--benchmark_filter=regular] [--benchmark_repetitions=5]
///
/// Each benchmark integrates the rays of a 64x64 orthographic image (one thread) through a
/// dense 64^3 volume of a smooth field whose every voxel has a non-zero opacity, with the
/// library's own integrator (makeSideIntegrator, the code path of `vdb_compare render`; no
/// skipping: nothing to skip), and reports `per_sample` (wall time / samples taken, the
/// per-ray set-up included) and `samples_per_ray`. The view is oblique, so that cell-face and
/// slice sampling meet all three axes, and the stop opacity is 1 (every ray runs through).
#include <vdbc/scene/Algorithm.h>
#include <vdbc/scene/Camera.h>
#include <vdbc/render/Render.h>
#include <vdbc/scene/TransferFunction.h>
#include <vdbc/io/VolumeLoader.h>

#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

namespace {

struct Scene
{
    vdbc::Volume volume;
    vdbc::TransferFunction tf;
    vdbc::Camera camera;
    vdbc::RenderSettings settings;
};

const Scene& scene()
{
    static const Scene s = [] {
        constexpr int n = 64;
        std::vector<float> v(size_t(n) * n * n);
        for (int k = 0; k < n; ++k)
            for (int j = 0; j < n; ++j)
                for (int i = 0; i < n; ++i)
                    v[(size_t(k) * n + j) * n + i] =
                        float(0.55 + 0.4 * std::sin(0.21 * i) * std::cos(0.17 * j + 0.05 * k));
        Scene r;
        r.volume = vdbc::volumeFromDense(v.data(), {n, n, n}, {1.0, 1.0, 1.0}, {0, 0, 0},
                                         vdbc::NanPolicy::Error, "kernels", "raw", "f32");
        // Opacity 0.005..0.05 per voxel: no ray becomes opaque in 64 voxels
        r.tf = vdbc::TransferFunction::parse("0 0.2 0.3 0.9 0.005\n0.5 0.9 0.8 0.2 0.02\n"
                                             "1 1 0.2 0.1 0.05\n",
                                             "kernels");
        vdbc::CameraSpec cs;
        cs.width = cs.height = 64;
        cs.viewDir = vdbc::Vec3d(0.3, -0.2, -1.0);
        const vdbc::Vec3d lo = r.volume.isBBox.min().asVec3d(), hi = r.volume.isBBox.max().asVec3d();
        r.camera = vdbc::makeCamera(cs, lo, hi);
        r.settings.rangeLo = 0.0f;
        r.settings.rangeHi = 1.0f;
        r.settings.threads = 1;
        r.settings.skipEmpty = false;
        r.settings.integrator.stopOpacity = 1.0;
        return r;
    }();
    return s;
}

void integrateImage(benchmark::State& state, const std::string& specText)
{
    const Scene& s = scene();
    const vdbc::AlgorithmSpec spec = vdbc::parseAlgorithmSpec(specText);
    const std::unique_ptr<vdbc::SideIntegrator> side =
        vdbc::makeSideIntegrator(s.volume, spec, s.camera, s.tf, s.settings);
    const std::unique_ptr<vdbc::SideIntegrator::Task> task = side->makeTask();
    uint64_t samples = 0, rays = 0;
    for (auto _ : state) {
        for (int y = 0; y < s.camera.height(); ++y) {
            for (int x = 0; x < s.camera.width(); ++x) {
                vdbc::RayRecord rec;
                side->integrate(*task, x, y, rec, nullptr);
                benchmark::DoNotOptimize(rec.color);
                samples += rec.nSamples;
                ++rays;
            }
        }
    }
    // Seconds per sample, printed with an SI prefix ("48.7n" = 48.7 ns)
    state.counters["per_sample"] = benchmark::Counter(
        double(samples), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
    state.counters["samples_per_ray"] = double(samples) / double(std::max<uint64_t>(rays, 1));
    state.SetItemsProcessed(int64_t(samples));
}

} // namespace

int main(int argc, char** argv)
{
    // Sampling strategy x reconstruction x value mode: every combination the algorithms use
    const std::vector<std::string> specs = {
        "regular:recon=nearest",        "regular:recon=trilinear",
        "regular:recon=quadratic",      "regular:recon=cubic",
        "regular:value=color",          "regular:value=color,weighted=no",
        "regular:step=1",               "regular:step=0.25",
        "cellface",                     "cellface:recon=nearest,value=color",
        "texture",                      "shearwarp",
        "shearwarp:recon=triangle",     "projection",
        "projection:value=data",        "splat",
    };
    for (const std::string& spec : specs) {
        benchmark::RegisterBenchmark(spec.c_str(), [spec](benchmark::State& st) {
            integrateImage(st, spec);
        })->Unit(benchmark::kMillisecond);
    }
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
