/// @file dense_loop.cpp
/// @brief The limit of issue 5, target 3: a tight hand-written ray caster over a dense array.
///
///     dense_loop VOLUME [--raw-dims X,Y,Z --raw-type T] [--res WxH] [--view-dir X,Y,Z]
///                [--step S] [--tf PRESET|FILE] [--stop-opacity S] [--threads N]
///                [--repeat R] [--check DIR/render.exr]
///
/// Same image as `vdb_compare render VOLUME --algo regular:step=S` (docs/METRICS.md), computed
/// the plainest fast way: the volume is copied into one std::vector<float> (padded by one
/// background voxel on every side so the eight trilinear neighbours never need a bounds test);
/// every pixel's ray (vdbc::Camera, pixel centres) is clipped to the domain, sampled at
/// t_entry + k dt and t_exit, reconstructed trilinearly (the arithmetic of tools::BoxSampler),
/// classified by the transfer function over the value range (vdbc::TransferFunction), and
/// composited front to back (vdbc::segmentOpacity, as the library) with the stop opacity; TBB
/// over rows; samples evaluated in batches of 8 before they are composited, as in the library.
/// No metrics, no empty-space skipping (every sample is taken), no tree, no accessor.
///
/// Prints key=value lines: render_seconds (per repeat and the min), rays, samples (total),
/// and with --check, max_abs_dA / max_abs_dRGB: the largest difference between this image and
/// the A.R/A.G/A.B/A.A channels of vdb_compare's render.exr (the fairness check: the two compute
/// the same thing).
#include "ArgList.h"

#include <vdbc/scene/Camera.h>
#include <vdbc/integrate/Compositing.h>
#include <vdbc/core/Exceptions.h>
#include <vdbc/scene/TransferFunction.h>
#include <vdbc/io/VolumeLoader.h>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace {

using Vec3d = openvdb::Vec3d;

using vdbc_bench::parseList;

/// (b - a) * w in double, rounded back to float: tools::BoxSampler's _interpolate.
inline float lerp(float a, float b, double w) { return a + float(double(b - a) * w); }

struct Scene
{
    std::vector<float> data; ///< padded dense copy, x fastest
    int64_t nx = 0, ny = 0;  ///< padded x and y sizes
    Vec3d origin;            ///< index coordinate of data[0] (isBBox.min - 1)
    Vec3d isLo, isHi;        ///< the domain
    const openvdb::math::MapBase* map = nullptr;
    float lo = 0, invRange = 1;
    double invUnit = 1, stopT = 0, step = 0.5;
};

/// Sample the padded array at index position @a p (inside the domain, or within rounding).
inline float sampleTrilinear(const Scene& s, const Vec3d& p)
{
    // q >= 0 (the array starts one voxel before the domain): truncation is floor
    const Vec3d q = p - s.origin;
    const int64_t i = int64_t(q[0]), j = int64_t(q[1]), k = int64_t(q[2]);
    const double u = q[0] - double(i), v = q[1] - double(j), w = q[2] - double(k);
    const int64_t sx = 1, sy = s.nx, sz = s.nx * s.ny;
    const float* c = s.data.data() + (k * s.ny + j) * s.nx + i;
    const float v000 = c[0], v001 = c[sz], v010 = c[sy], v011 = c[sy + sz];
    const float v100 = c[sx], v101 = c[sx + sz], v110 = c[sx + sy], v111 = c[sx + sy + sz];
    return lerp(lerp(lerp(v000, v001, w), lerp(v010, v011, w), v),
                lerp(lerp(v100, v101, w), lerp(v110, v111, w), v), u);
}

inline bool clip(const Vec3d& eye, const Vec3d& dir, const Vec3d& lo, const Vec3d& hi,
                 double& t0, double& t1)
{
    t0 = 0.0;
    t1 = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
        if (dir[a] == 0.0) {
            if (eye[a] < lo[a] || eye[a] > hi[a]) return false;
            continue;
        }
        const double inv = 1.0 / dir[a];
        double ta = (lo[a] - eye[a]) * inv, tb = (hi[a] - eye[a]) * inv;
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    return t0 <= t1;
}

/// One ray: returns premultiplied RGBA, counts samples.
inline void castRay(const Scene& s, const vdbc::TransferFunction& tf, const Vec3d& eye, const Vec3d& dir,
                    float* out, uint64_t& samples)
{
    out[0] = out[1] = out[2] = out[3] = 0.0f;
    double t0, t1;
    if (!clip(eye, dir, s.isLo, s.isHi, t0, t1)) return;

    double R = 0, G = 0, B = 0, A = 0, T = 1;
    double prevT = 0;
    float pr = 0, pg = 0, pb = 0, pa = 0;
    uint64_t count = 0;
    bool go = true;
    auto add = [&](double t, const vdbc::Rgba& c) {
        const float cr = c.r, cg = c.g, cb = c.b, ca = c.a;
        if (++count > 1) {
            const double d = t - prevT;
            const double a = 0.5 * (double(pa) + double(ca));
            if (d > 0.0 && a > 0.0) {
                // The segment opacity of the library (docs/METRICS.md)
                const vdbc::SegmentOpacity seg = vdbc::segmentOpacity(a, d * s.invUnit);
                const double wT = T * seg.alpha;
                R += wT * double(0.5f * (pr + cr));
                G += wT * double(0.5f * (pg + cg));
                B += wT * double(0.5f * (pb + cb));
                if (seg.trans > 0.0) {
                    A += wT;
                    T *= seg.trans;
                } else {
                    A = 1.0;
                    T = 0.0;
                }
            }
            go = T > s.stopT;
        }
        prevT = t;
        pr = cr, pg = cg, pb = cb, pa = ca;
    };

    // Sample and classify (the library's classification) ...
    auto classify = [&](double t) {
        return tf((sampleTrilinear(s, eye + dir * t) - s.lo) * s.invRange);
    };
    const double dt = s.step / dir.length();
    const double span = t1 - t0;
    if (!(span > 0.0)) {
        add(t0, classify(t0));
    } else {
        const uint64_t n = uint64_t(std::floor(span / dt));
        const bool snap = t1 - (t0 + double(n) * dt) <= 1e-9 * dt;
        const uint64_t nRegular = (snap && n > 0) ? n : n + 1;
        // ... in batches of 8 independent samples, composited in order: the batching of the
        // library's regular sampling (RayIntegrator.h), for the same instruction-level
        // parallelism; a ray that stops inside a batch has sampled up to 7 more
        constexpr uint64_t kBatch = 8;
        double ts[kBatch];
        float vs[kBatch];
        for (uint64_t k = 0; k < nRegular && go; k += kBatch) {
            const int m = int(std::min(kBatch, nRegular - k));
            for (int j = 0; j < m; ++j) {
                ts[j] = t0 + double(k + uint64_t(j)) * dt;
                vs[j] = sampleTrilinear(s, eye + dir * ts[j]);
            }
            vdbc::Rgba cs[kBatch];
            for (int j = 0; j < m; ++j) cs[j] = tf((vs[j] - s.lo) * s.invRange);
            for (int j = 0; j < m && go; ++j) add(ts[j], cs[j]);
        }
        if (go) add(t1, classify(t1));
    }
    samples += count;
    out[0] = float(R);
    out[1] = float(G);
    out[2] = float(B);
    out[3] = float(std::min(A, 1.0));
}

/// Read channels of an EXR written by vdb_compare.
std::vector<std::vector<float>> readExr(const std::string& path, const std::vector<std::string>& names,
                                        int& w, int& h)
{
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    w = dw.max.x - dw.min.x + 1;
    h = dw.max.y - dw.min.y + 1;
    std::vector<std::vector<float>> planes(names.size(), std::vector<float>(size_t(w) * h));
    Imf::FrameBuffer fb;
    for (size_t c = 0; c < names.size(); ++c) {
        if (!file.header().channels().findChannel(names[c])) {
            throw vdbc::InputError("'" + path + "' has no channel " + names[c]);
        }
        char* base = reinterpret_cast<char*>(planes[c].data()) -
                     (ptrdiff_t(dw.min.x) + ptrdiff_t(dw.min.y) * w) * ptrdiff_t(sizeof(float));
        fb.insert(names[c], Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * size_t(w)));
    }
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return planes;
}

} // namespace

int main(int argc, char** argv)
{
    try {
        std::string path, check, tfName = "default";
        vdbc::LoadOptions load;
        vdbc::RawLayout raw;
        bool haveDims = false;
        vdbc::CameraSpec cam;
        double step = 0.5, stop = 0.99;
        int threads = 0, repeat = 1;
        for (int i = 1; i < argc; ++i) {
            const std::string a = argv[i];
            auto next = [&]() -> std::string {
                if (i + 1 >= argc) throw vdbc::UsageError(a + " needs a value");
                return argv[++i];
            };
            if (a == "--raw-dims") raw.dims = parseList<int64_t, 3>(next(), a.c_str()), haveDims = true;
            else if (a == "--raw-type") raw.type = vdbc::parseScalarType(next());
            else if (a == "--raw-spacing") raw.spacing = parseList<double, 3>(next(), a.c_str());
            else if (a == "--res") {
                const auto r = parseList<int, 2>(next(), a.c_str(), 'x');
                cam.width = r[0], cam.height = r[1];
            } else if (a == "--view-dir") {
                const auto v = parseList<double, 3>(next(), a.c_str());
                cam.viewDir = Vec3d(v[0], v[1], v[2]);
            } else if (a == "--step") step = std::stod(next());
            else if (a == "--tf") tfName = next();
            else if (a == "--stop-opacity") stop = std::stod(next());
            else if (a == "--threads") threads = std::stoi(next());
            else if (a == "--repeat") repeat = std::max(1, std::stoi(next()));
            else if (a == "--check") check = next();
            else if (!a.empty() && a[0] == '-') throw vdbc::UsageError("unknown option " + a);
            else path = a;
        }
        if (path.empty()) throw vdbc::UsageError("no volume given");
        if (haveDims) load.raw = raw;

        const vdbc::Volume vol = vdbc::loadVolume(path, load);
        const vdbc::TransferFunction tf = vdbc::TransferFunction::fromPresetOrFile(tfName);

        // The scene exactly as vdb_compare's Pipeline resolves it for one volume
        Scene s;
        s.map = vol.grid->transform().baseMap().get();
        s.isLo = vol.isBBox.min().asVec3d();
        s.isHi = vol.isBBox.max().asVec3d();
        const float bg = vol.grid->background();
        const float vlo = std::min(vol.minValue, bg), vhi = std::max(vol.maxValue, bg);
        s.lo = vlo;
        s.invRange = 1.0f / (vhi - vlo);
        const Vec3d vs = vol.grid->voxelSize();
        s.invUnit = 1.0 / std::min({vs[0], vs[1], vs[2]});
        s.stopT = stop >= 1.0 ? 0.0 : 1.0 - stop; // continue while T > stopT
        s.step = step;
        Vec3d wsLo(std::numeric_limits<double>::max()), wsHi(-std::numeric_limits<double>::max());
        for (int c = 0; c < 8; ++c) {
            const Vec3d p((c & 1) ? s.isHi[0] : s.isLo[0], (c & 2) ? s.isHi[1] : s.isLo[1],
                          (c & 4) ? s.isHi[2] : s.isLo[2]);
            const Vec3d w = vol.grid->transform().indexToWorld(p);
            wsLo = openvdb::math::minComponent(wsLo, w);
            wsHi = openvdb::math::maxComponent(wsHi, w);
        }
        const vdbc::Camera camera = vdbc::makeCamera(cam, wsLo, wsHi);

        // Dense copy, padded by one voxel of background on every side
        openvdb::CoordBBox padded = vol.isBBox;
        padded.expand(1);
        s.nx = padded.dim().x();
        s.ny = padded.dim().y();
        s.origin = padded.min().asVec3d();
        s.data.assign(size_t(padded.volume()), bg);
        {
            openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(padded, s.data.data());
            openvdb::tools::copyToDense(*vol.grid, dense);
        }

        const int width = camera.width(), height = camera.height();
        std::vector<float> rgba(size_t(width) * height * 4);
        tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
        double best = std::numeric_limits<double>::infinity();
        uint64_t totalSamples = 0;
        for (int rep = 0; rep < repeat; ++rep) {
            std::atomic<uint64_t> samples{0};
            const auto start = std::chrono::steady_clock::now();
            arena.execute([&] {
                tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& r) {
                    uint64_t mySamples = 0;
                    for (int y = r.begin(); y != r.end(); ++y) {
                        for (int x = 0; x < width; ++x) {
                            const vdbc::WsRay ws = camera.ray(x, y);
                            const Vec3d eye = s.map->applyInverseMap(ws.eye());
                            const Vec3d dir = s.map->applyInverseJacobian(ws.dir());
                            castRay(s, tf, eye, dir, &rgba[(size_t(y) * width + x) * 4], mySamples);
                        }
                    }
                    samples += mySamples;
                });
            });
            const double sec =
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            std::cout << "render_seconds_run" << rep << "=" << sec << "\n";
            best = std::min(best, sec);
            totalSamples = samples;
        }
        std::cout << "render_seconds=" << best << "\nrays=" << size_t(width) * height
                  << "\nsamples=" << totalSamples
                  << "\nsamples_per_ray=" << double(totalSamples) / (double(width) * height)
                  << "\n";

        if (!check.empty()) {
            int w = 0, h = 0;
            const auto planes = readExr(check, {"A.R", "A.G", "A.B", "A.A"}, w, h);
            if (w != width || h != height) throw vdbc::InputError(check + ": resolution differs");
            double maxA = 0, maxRgb = 0;
            int mx = -1, my = -1;
            for (size_t p = 0; p < size_t(w) * h; ++p) {
                const double dA = std::abs(double(planes[3][p]) - rgba[p * 4 + 3]);
                if (dA > maxA || std::isnan(dA)) {
                    maxA = std::isnan(dA) ? std::numeric_limits<double>::infinity() : dA;
                    mx = int(p % size_t(w)), my = int(p / size_t(w));
                }
                for (int c = 0; c < 3; ++c) {
                    maxRgb = std::max(maxRgb, std::abs(double(planes[size_t(c)][p]) - rgba[p * 4 + size_t(c)]));
                }
            }
            std::cout << "max_abs_dA=" << maxA << "\nmax_abs_dA_pixel=" << mx << "," << my
                      << "\nmax_abs_dRGB=" << maxRgb << "\n";
        }
        return 0;
    } catch (const std::exception& e) {
        std::cerr << "dense_loop: " << e.what() << "\n";
        return 2;
    }
}
