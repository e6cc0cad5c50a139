/// @file WorkLimits.h
/// @brief Upper bounds of the work one ray of an algorithm can take, checked before a render
/// so that no spec (a tiny step, a huge splat radius) runs for hours or silently degrades.
#pragma once

#include "vdbc/core/Volume.h"
#include "vdbc/scene/Algorithm.h"
#include "vdbc/scene/Camera.h"

#include <cstdint>

namespace vdbc {

/// Default RenderSettings::maxSamplesPerRay: 2^22 = 4,194,304 samples (a 512^3 volume's
/// diagonal at step 0.0002).
constexpr uint64_t kDefaultMaxSamplesPerRay = uint64_t(1) << 22;

/// An upper bound of the samples one ray of @a spec takes through @a volume's domain (splat:
/// of the voxels whose kernel it visits, the footprint not clipped to the domain), whatever
/// the ray. Index space, with L the box's diagonal and D its sizes (voxel centres):
///   regular     L / step + 2          (samples every `step` voxels, plus entry and exit)
///   cellface    D_x + D_y + D_z + 2   (every integer plane crossed, plus entry and exit)
///   shearwarp   max D + 2
///   texture     sum_a |n_a| D_a / spacing + 2   (planes n . x = c0 + k spacing, n = J^T forward)
///   splat       (max D + 1) (2 sqrt(3) radius + 2)^2 (slices of the dominant axis, each a
///                square of half-side radius / |dHat_a| <= sqrt(3) radius, plus one voxel)
/// Infinite (or NaN) for a step that is not positive.
double samplesPerRayBound(const Volume& volume, const AlgorithmSpec& spec, const Camera& camera);

/// @throw UsageError naming the spec, the bound, the limit and how to raise it if
/// samplesPerRayBound() exceeds @a maxSamplesPerRay (0: no limit) or is not finite.
void checkSamplesPerRay(const Volume& volume, const AlgorithmSpec& spec, const Camera& camera,
                        uint64_t maxSamplesPerRay);

} // namespace vdbc
