#include "vdbc/compare/SampleVectors.h"

#include <cmath>
#include <limits>

namespace vdbc {

namespace {

struct VectorScratchState : PixelObserver::Scratch
{
    VectorScratch math;
    std::vector<double> pos[2];
    std::vector<float> values[2];
};

float channelValue(const RaySample& s, VectorChannel c)
{
    switch (c) {
    case VectorChannel::Data: return s.value;
    case VectorChannel::Red: return s.c.r;
    case VectorChannel::Green: return s.c.g;
    case VectorChannel::Blue: return s.c.b;
    case VectorChannel::Opacity: return s.c.a;
    case VectorChannel::AccumOpacity: return s.accum;
    }
    return 0.0f;
}

} // namespace

std::string VectorMetricsObserver::maskName(const VectorMetricSpec& spec)
{
    return "vec.mask." + spec.name().substr(4);
}

VectorMetricsObserver::VectorMetricsObserver(std::vector<VectorMetricSpec> metrics,
                                             double vectorStop, Image& image)
    : mMetrics(std::move(metrics)), mStop(vectorStop)
{
    for (const VectorMetricSpec& m : mMetrics) {
        mValues.push_back(image.addChannel(m.name(), std::numeric_limits<float>::quiet_NaN()));
    }
    for (const VectorMetricSpec& m : mMetrics) mMasks.push_back(image.addChannel(maskName(m), 0.0f));
}

std::unique_ptr<PixelObserver::Scratch> VectorMetricsObserver::makeScratch() const
{
    return std::make_unique<VectorScratchState>();
}

void VectorMetricsObserver::observe(Scratch& scratch, size_t pixel,
                                    const RayRecord* const* records,
                                    const std::vector<RaySample>* const* samples,
                                    int numSides) const
{
    auto& st = static_cast<VectorScratchState&>(scratch);

    // Each side's vector: the samples up to the vector stop, positions from its own entry
    size_t n[2] = {0, 0};
    for (int s = 0; s < 2; ++s) {
        const int side = numSides > 1 ? s : 0; // A against A renders once
        const std::vector<RaySample>& v = *samples[side];
        size_t count = v.size();
        for (size_t i = 0; i < v.size(); ++i) {
            if (double(v[i].accum) >= mStop) {
                count = i + 1;
                break;
            }
        }
        n[s] = records[side]->hit ? count : 0;
        st.pos[s].resize(n[s]);
        for (size_t i = 0; i < n[s]; ++i) st.pos[s][i] = v[i].t - records[side]->entry;
        st.values[s].resize(n[s]);
    }

    // One metric after the other; the channel values are extracted once per metric
    for (size_t m = 0; m < mMetrics.size(); ++m) {
        const VectorMetricSpec& spec = mMetrics[m];
        for (int s = 0; s < 2; ++s) {
            const std::vector<RaySample>& v = *samples[numSides > 1 ? s : 0];
            for (size_t i = 0; i < n[s]; ++i) st.values[s][i] = channelValue(v[i], spec.channel);
        }
        const SampleVectorView a{st.pos[0].data(), st.values[0].data(), n[0]};
        const SampleVectorView b{st.pos[1].data(), st.values[1].data(), n[1]};
        const double r = computeVectorMetric(spec, a, b, st.math);
        const bool valid = std::isfinite(r);
        mValues[m][pixel] = valid ? float(r) : std::numeric_limits<float>::quiet_NaN();
        mMasks[m][pixel] = valid ? 1.0f : 0.0f;
    }
}

} // namespace vdbc
