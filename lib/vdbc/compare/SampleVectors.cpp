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
    // `continue`: the continuation integrators' tasks (made at first use) and samples
    std::vector<std::unique_ptr<SideIntegrator::Task>> tasks;
    std::vector<RaySample> continued[2];
    RayRecord record;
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
    : mMetrics(std::move(metrics)), mStop(vectorStop), mWidth(image.width)
{
    std::vector<std::string> values, masks;
    for (const VectorMetricSpec& m : mMetrics) {
        values.push_back(m.name());
        masks.push_back(maskName(m));
    }
    mValues = image.addChannels(values, std::numeric_limits<float>::quiet_NaN());
    mMasks = image.addChannels(masks, 0.0f);
}

bool VectorMetricsObserver::wantsContinuation() const
{
    for (const VectorMetricSpec& m : mMetrics) {
        if (m.variation == VectorVariation::Continue) return true;
    }
    return false;
}

void VectorMetricsObserver::continueWith(std::vector<const SideIntegrator*> sides)
{
    mContinuation = std::move(sides);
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

    // Each side's vector: the samples up to the vector stop, positions from its own entry;
    // the samples its ray took after the vector follow it (`continue` reads them)
    size_t n[2] = {0, 0}, total[2] = {0, 0};
    const std::vector<RaySample>* ray[2];
    for (int s = 0; s < 2; ++s) {
        const int side = numSides > 1 ? s : 0; // A against A renders once
        const std::vector<RaySample>& v = *samples[side];
        ray[s] = &v;
        size_t count = v.size();
        for (size_t i = 0; i < v.size(); ++i) {
            if (double(v[i].accum) >= mStop) {
                count = i + 1;
                break;
            }
        }
        n[s] = records[side]->hit ? count : 0;
    }
    // A ray that stopped (its last sample before its exit) before the other side's vector
    // end is integrated again without the stop, so that `continue` can follow it there
    if (!mContinuation.empty() && numSides > 1 && n[0] > 0 && n[1] > 0) {
        double end[2];
        for (int s = 0; s < 2; ++s) end[s] = (*ray[s])[n[s] - 1].t - records[s]->entry;
        const double l = std::max(end[0], end[1]);
        for (int s = 0; s < 2; ++s) {
            const RaySample& last = ray[s]->back();
            if (!(last.t - records[s]->entry < l && last.t < records[s]->exit)) continue;
            if (st.tasks.empty()) {
                for (const SideIntegrator* c : mContinuation) st.tasks.push_back(c->makeTask());
            }
            st.record.reset(0);
            mContinuation[size_t(s)]->integrate(*st.tasks[size_t(s)], int(pixel % size_t(mWidth)),
                                                int(pixel / size_t(mWidth)), st.record,
                                                &st.continued[s]);
            ray[s] = &st.continued[s];
        }
    }
    for (int s = 0; s < 2; ++s) {
        const int side = numSides > 1 ? s : 0;
        total[s] = n[s] > 0 ? ray[s]->size() : 0;
        st.pos[s].resize(total[s]);
        for (size_t i = 0; i < total[s]; ++i) st.pos[s][i] = (*ray[s])[i].t - records[side]->entry;
        st.values[s].resize(total[s]);
    }

    // One metric after the other; the channel values are extracted once per metric
    for (size_t m = 0; m < mMetrics.size(); ++m) {
        const VectorMetricSpec& spec = mMetrics[m];
        for (int s = 0; s < 2; ++s) {
            const std::vector<RaySample>& v = *ray[s];
            for (size_t i = 0; i < total[s]; ++i) st.values[s][i] = channelValue(v[i], spec.channel);
        }
        const SampleVectorView a{st.pos[0].data(), st.values[0].data(), n[0], total[0] - n[0]};
        const SampleVectorView b{st.pos[1].data(), st.values[1].data(), n[1], total[1] - n[1]};
        const double r = computeVectorMetric(spec, a, b, st.math);
        const bool valid = std::isfinite(r);
        mValues[m][pixel] = valid ? float(r) : std::numeric_limits<float>::quiet_NaN();
        mMasks[m][pixel] = valid ? 1.0f : 0.0f;
    }
}

} // namespace vdbc
