/// @file Accuracy.h
/// @brief Helpers of the accuracy tests: render an analytic scene and measure its error
/// against the exact answer, and observed orders.
#pragma once

#include <vdbc/bench/AnalyticScenes.h>
#include <vdbc/render/Render.h>

#include <cmath>
#include <string>
#include <vector>

namespace vdbc {
namespace test {

/// An orthographic camera framing @a scene along @a viewDir with @a res x @a res pixels.
inline Camera sceneCamera(const AnalyticScene& scene, int res = 8,
                          Vec3d viewDir = Vec3d(0.3, -0.4, -1.0))
{
    CameraSpec spec;
    spec.width = spec.height = res;
    spec.viewDir = viewDir;
    return makeCamera(spec, scene.wsMin(), scene.wsMax());
}

/// RMS over R, G, B, A of every pixel of @a r against the scene's exact answer.
inline double rmsAgainstExact(const AnalyticScene& scene, const SideResult& r, const Camera& cam)
{
    double sq = 0.0;
    size_t n = 0;
    const char* names[4] = {"A.R", "A.G", "A.B", "A.A"};
    for (int y = 0; y < cam.height(); ++y) {
        for (int x = 0; x < cam.width(); ++x) {
            const ExactRay e = scene.exact(cam.ray(x, y), {0.11});
            for (int c = 0; c < 4; ++c) {
                const double d =
                    r.image.find(names[c])->data[size_t(y) * size_t(cam.width()) + size_t(x)] -
                    e.rgba[size_t(c)];
                sq += d * d;
                ++n;
            }
        }
    }
    return std::sqrt(sq / double(n));
}

/// RMS over R, G, B, A of every pixel of @a a against @a b.
inline double rmsBetween(const SideResult& a, const SideResult& b)
{
    double sq = 0.0;
    size_t n = 0;
    for (const char* c : {"A.R", "A.G", "A.B", "A.A"}) {
        const auto& x = a.image.find(c)->data;
        const auto& y = b.image.find(c)->data;
        for (size_t p = 0; p < x.size(); ++p) {
            sq += double(x[p] - y[p]) * double(x[p] - y[p]);
            ++n;
        }
    }
    return std::sqrt(sq / double(n));
}

/// log(e0 / e1) / log(h0 / h1).
inline double order(double e0, double e1, double h0, double h1)
{
    return std::log(e0 / e1) / std::log(h0 / h1);
}

/// Render @a spec on @a vol of @a scene (its settings) through @a cam.
inline SideResult renderScene(const AnalyticScene& scene, const Volume& vol, const std::string& spec,
                              const Camera& cam, int threads = 2)
{
    return renderSide(vol, parseAlgorithmSpec(spec), cam, scene.tf(),
                      scene.renderSettings({0.11}, threads), "A");
}

} // namespace test
} // namespace vdbc
