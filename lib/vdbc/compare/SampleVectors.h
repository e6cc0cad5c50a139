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

private:
    std::vector<VectorMetricSpec> mMetrics;
    double mStop;
    std::vector<float*> mValues, mMasks;
};

} // namespace vdbc
