/// @file Render.h
/// @brief One side of a comparison: render a volume with one algorithm into metric channels.
///
/// The variant is chosen once here (a switch over the spec's enums in Render.cpp, the only
/// runtime-to-template point); every pixel then runs the monomorphic integrateRay<> of
/// RayIntegrator.h. TBB splits the image into 16x16 tiles; each task creates its own tree
/// accessor and scratch buffer. Every pixel is computed independently and the hit grids sum
/// integer counts, so the output is identical bit for bit for any thread count.
#pragma once

#include "Algorithm.h"
#include "Camera.h"
#include "Image.h"
#include "RayIntegrator.h"
#include "TransferFunction.h"
#include "Volume.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace vdbc {

struct RenderSettings
{
    IntegratorSettings integrator;
    float rangeLo = 0.0f;   ///< data value mapped to u = 0
    float rangeHi = 1.0f;   ///< data value mapped to u = 1
    int threads = 0;        ///< 0: all hardware threads
    /// Called after each finished tile row band (from worker threads, serialised by Render).
    std::function<void(size_t done, size_t total)> progress;
};

/// The names of a side's channels, without the "A." prefix, in output order, for
/// @a numThresholds thresholds. docs/METRICS.md defines each.
std::vector<std::string> sideChannelNames(int numThresholds);

struct SideResult
{
    Image image;                   ///< channels "<prefix>.<name>" for sideChannelNames()
    std::vector<uint8_t> hitMask;  ///< 1 where the ray met the volume domain
    /// Per threshold: in the volume's index space (its transform), the number of rays that
    /// reached tau inside each voxel (the voxel nearest the point where tau was reached).
    std::vector<openvdb::FloatGrid::Ptr> hitGrids;
    double seconds = 0.0;          ///< wall time of the render
};

/// Render @a volume with @a spec through @a camera.
/// @param prefix channel layer name, "A" or "B"
/// @throw UsageError for invalid settings (thresholds, stop opacity, opacity unit)
SideResult renderSide(const Volume& volume, const AlgorithmSpec& spec, const Camera& camera,
                      const TransferFunction& tf, const RenderSettings& settings,
                      const std::string& prefix);

/// Validate the settings shared by both sides. @throw UsageError.
void validateSettings(const RenderSettings& settings);

} // namespace vdbc
