/// @file SampleVectors.h
/// @brief The sample-vector metrics of a pair of sides, computed while both rays of a pixel
/// are rendered (a PixelObserver of renderSides()).
///
/// For each pixel, the renderer hands over both sides' samples (kept in per-thread buffers
/// only for that pixel: memory is O(samples per ray) per thread, nothing per image); this
/// observer cuts each vector at the vector stop opacity (the first sample whose accumulated
/// opacity reaches it is the last one kept), extracts the requested channels and writes one
/// value per metric (VectorMetrics.h) and a validity mask. Positions are volume distances
/// from each side's own entry.
#pragma once

#include "vdbc/core/Image.h"
#include "vdbc/render/Render.h"
#include "vdbc/compare/VectorMetrics.h"

#include <string>
#include <vector>

namespace vdbc {

class VectorMetricsObserver final : public PixelObserver
{
public:
    /// @param image receives the channels "<metric name>" and "vec.mask.<kind.channel.var>"
    ///        (allocated here, width x height of the image)
    /// @param vectorStop vectors end at the first sample whose accumulated opacity >= this
    VectorMetricsObserver(std::vector<VectorMetricSpec> metrics, double vectorStop, Image& image);

    std::unique_ptr<Scratch> makeScratch() const override;
    void observe(Scratch& scratch, size_t pixel, const RayRecord* const* records,
                 const std::vector<RaySample>* const* samples, int numSides) const override;

    /// "vec.mask.dot.red.index" for "vec.dot.red.index".
    static std::string maskName(const VectorMetricSpec& spec);

    /// True when a metric of the `continue` variation is requested.
    bool wantsContinuation() const;

    /// The integrators (one per rendered side, the rendered ones' volume, spec and camera)
    /// that `continue` metrics integrate a ray with again when its rendered ray stopped (at
    /// the stop opacity) before the other side's vector end: made with the stop opacity 1
    /// and otherwise the render's settings, they take the same samples and then go on to the
    /// exit. Without them, `continue` uses the samples the rendered ray took past the vector.
    /// The pointers must outlive the render.
    void continueWith(std::vector<const SideIntegrator*> sides);

private:
    std::vector<VectorMetricSpec> mMetrics;
    double mStop;
    int mWidth;
    std::vector<float*> mValues, mMasks;
    std::vector<const SideIntegrator*> mContinuation;
};

} // namespace vdbc
