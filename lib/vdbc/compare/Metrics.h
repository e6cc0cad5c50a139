/// @file Metrics.h
/// @brief Stage 5, metrics: per-channel statistics of each side and the B - A comparison.
///
/// A pure function of two rendered sides returning a plain result struct (OpenImageIO's
/// ImageBufAlgo::compare pattern); thresholds and exit codes are the caller's policy.
/// docs/METRICS.md gives every formula.
#pragma once

#include "vdbc/core/Image.h"

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace vdbc {

/// min/max/mean over the finite values of one channel (NaN pixels are not counted).
struct ChannelStats
{
    std::string name;
    uint64_t count = 0; ///< finite values
    double min = std::numeric_limits<double>::quiet_NaN();
    double max = std::numeric_limits<double>::quiet_NaN();
    double mean = std::numeric_limits<double>::quiet_NaN();
};

/// Image-level difference of the RGBA channels of B and A.
struct ImageDiffStats
{
    double rms = 0.0;      ///< sqrt of the mean of (B - A)^2 over every pixel and R, G, B, A
    double meanAbs = 0.0;  ///< mean of |B - A| over every pixel and R, G, B, A
    double maxAbs = 0.0;   ///< largest |B - A|
    int maxX = -1, maxY = -1;
    std::string maxChannel;
    double psnr = std::numeric_limits<double>::infinity(); ///< 10 log10(1 / MSE), peak 1
};

struct CompareResult
{
    Image diff;                 ///< "diff.<name>" = B - A for every side channel
    ImageDiffStats image;
    std::vector<ChannelStats> diffStats;
};

/// Statistics of every channel of @a image.
std::vector<ChannelStats> channelStats(const Image& image);

/// B - A for every channel name in @a names (side channels "A.<name>" and "B.<name>"), and the
/// image-level RGBA statistics. NaN on either side gives NaN.
CompareResult compareSides(const Image& a, const Image& b, const std::vector<std::string>& names);

} // namespace vdbc
