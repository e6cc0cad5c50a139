#include "Image.h"

#include <tbb/parallel_for.h>

namespace vdbc {

std::vector<float*> Image::addChannels(const std::vector<std::string>& names, float fill)
{
    const size_t first = channels.size(), n = pixelCount();
    channels.resize(first + names.size());
    tbb::parallel_for(size_t(0), names.size(), [&](size_t i) {
        channels[first + i].name = names[i];
        channels[first + i].data.assign(n, fill);
    });
    std::vector<float*> out;
    for (size_t i = 0; i < names.size(); ++i) out.push_back(channels[first + i].data.data());
    return out;
}

} // namespace vdbc
