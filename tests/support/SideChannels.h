/// @file SideChannels.h
/// @brief What the render tests of one side share: settings that make the closed forms exact
/// (linear TF range 0..1, opacity per world unit, no early stop, one thread) and a pixel of
/// one of side A's channels.
#pragma once

#include <vdbc/render/Render.h>

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace vdbc {
namespace test {

/// Opacity thresholds @a taus; value range 0..1, opacity unit 1, stop opacity 1, one thread.
inline RenderSettings linearSettings(std::vector<double> taus = {0.11})
{
    RenderSettings s;
    s.integrator.thresholds = std::move(taus);
    s.integrator.stopOpacity = 1.0;
    s.integrator.opacityUnit = 1.0;
    s.rangeLo = 0.0f;
    s.rangeHi = 1.0f;
    s.threads = 1;
    return s;
}

/// Pixel (x, y) of channel "A.<name>" of @a r; NaN (and a test failure) if there is none.
inline float sideAt(const SideResult& r, const std::string& name, int x, int y)
{
    const Channel* c = r.image.find("A." + name);
    EXPECT_NE(c, nullptr) << name;
    return c ? c->data[size_t(y) * size_t(r.image.width) + size_t(x)] : NAN;
}

} // namespace test
} // namespace vdbc
