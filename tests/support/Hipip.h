/// @file Hipip.h
/// @brief The shipped hipip volume (the paper's data set) with an oblique view and its value
/// range, for tests that need a real volume's rays.
#pragma once

#include <vdbc/io/VolumeLoader.h>
#include <vdbc/render/Render.h>
#include <vdbc/scene/Camera.h>
#include <vdbc/scene/TransferFunction.h>

#include <string>

namespace vdbc {
namespace test {

inline vdbc::Volume hipipVolume()
{
    return vdbc::loadVolume(std::string(VDBC_SOURCE_DIR) +
                                "/volumes/hipip_ironProt_64x64x64_uint8.nhdr",
                            vdbc::LoadOptions{});
}

/// res x res pixels looking along (0.3, -0.2, -1) at the volume's 64^3 domain.
inline vdbc::Camera hipipObliqueCamera(int res)
{
    vdbc::CameraSpec cs;
    cs.width = cs.height = res;
    cs.viewDir = vdbc::Vec3d(0.3, -0.2, -1.0);
    return vdbc::makeCamera(cs, vdbc::Vec3d(0.0), vdbc::Vec3d(63.0));
}

/// The value range 0..255 of the 8-bit data, two threads.
inline vdbc::RenderSettings hipipRenderSettings()
{
    vdbc::RenderSettings s;
    s.rangeLo = 0.0f;
    s.rangeHi = 255.0f;
    s.threads = 2;
    return s;
}

} // namespace test
} // namespace vdbc
