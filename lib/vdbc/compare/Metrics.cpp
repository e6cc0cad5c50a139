#include "vdbc/compare/Metrics.h"

#include "vdbc/core/Exceptions.h"

#include <tbb/parallel_for.h>

#include <cmath>
#include <limits>
#include <vector>

namespace vdbc {

std::vector<ChannelStats> channelStats(const Image& image)
{
    // One channel per task (each channel's sums in pixel order, as one by one)
    std::vector<ChannelStats> out(image.channels.size());
    tbb::parallel_for(size_t(0), image.channels.size(), [&](size_t i) {
        const Channel& c = image.channels[i];
        ChannelStats& s = out[i];
        s.name = c.name;
        double sum = 0.0, lo = std::numeric_limits<double>::infinity(), hi = -lo;
        for (float v : c.data) {
            if (!std::isfinite(v)) continue;
            ++s.count;
            sum += v;
            lo = std::min(lo, double(v));
            hi = std::max(hi, double(v));
        }
        if (s.count > 0) {
            s.min = lo;
            s.max = hi;
            s.mean = sum / double(s.count);
        }
    });
    return out;
}

CompareResult compareSides(const Image& a, const Image& b, const std::vector<std::string>& names)
{
    if (a.width != b.width || a.height != b.height) {
        throw Error("internal: compared sides differ in size");
    }
    CompareResult r;
    r.diff.width = a.width;
    r.diff.height = a.height;
    const size_t n = a.pixelCount();

    // B - A per channel, a channel per task
    std::vector<const Channel*> as, bs;
    std::vector<std::string> diffNames;
    for (const std::string& name : names) {
        const Channel* ca = a.find("A." + name);
        const Channel* cb = b.find("B." + name);
        if (!ca || !cb) throw Error("internal: channel '" + name + "' missing on one side");
        as.push_back(ca);
        bs.push_back(cb);
        diffNames.push_back("diff." + name);
    }
    const std::vector<float*> ds = r.diff.addChannels(diffNames);
    tbb::parallel_for(size_t(0), ds.size(), [&](size_t i) {
        const float *pa = as[i]->data.data(), *pb = bs[i]->data.data();
        float* d = ds[i];
        for (size_t p = 0; p < n; ++p) d[p] = pb[p] - pa[p];
    });
    r.diffStats = channelStats(r.diff);

    // Image-level statistics over R, G, B, A
    ImageDiffStats& s = r.image;
    static const char* rgba[4] = {"R", "G", "B", "A"};
    const float* d[4];
    for (int c = 0; c < 4; ++c) d[c] = r.diff.find(std::string("diff.") + rgba[c])->data.data();
    double sumSq = 0.0, sumAbs = 0.0;
    for (size_t p = 0; p < n; ++p) {
        for (int c = 0; c < 4; ++c) {
            const double v = std::abs(double(d[c][p]));
            sumSq += v * v;
            sumAbs += v;
            if (v > s.maxAbs) {
                s.maxAbs = v;
                s.maxX = int(p % size_t(a.width));
                s.maxY = int(p / size_t(a.width));
                s.maxChannel = rgba[c];
            }
        }
    }
    const double count = 4.0 * double(n);
    const double mse = n > 0 ? sumSq / count : 0.0;
    s.rms = std::sqrt(mse);
    s.meanAbs = n > 0 ? sumAbs / count : 0.0;
    s.psnr = mse > 0.0 ? 10.0 * std::log10(1.0 / mse) : std::numeric_limits<double>::infinity();
    return r;
}

} // namespace vdbc
