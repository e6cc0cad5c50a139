/// @file Image.h
/// @brief A float image with named planar channels, the common currency of the write stage.
///
/// Pixel (x, y) has x = column from the left and y = row from the top; plane data is row-major,
/// index y * width + x. Channel names follow the EXR "layer.channel" convention (for example
/// "A.R", "A.tau0.volDist", "diff.R"); see docs/METRICS.md for the full list.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace vdbc {

struct Channel
{
    std::string name;        ///< full EXR name, "layer.channel"
    std::vector<float> data; ///< width * height values, row-major from the top-left pixel
};

struct Image
{
    int width = 0;
    int height = 0;
    std::vector<Channel> channels;

    size_t pixelCount() const { return size_t(width) * size_t(height); }

    /// Append a channel filled with @a fill and return a pointer to its data.
    float* addChannel(const std::string& name, float fill = 0.0f)
    {
        channels.push_back(Channel{name, std::vector<float>(pixelCount(), fill)});
        return channels.back().data.data();
    }

    /// Append a channel per name, each filled with @a fill, and return pointers to their data in
    /// the order of @a names. The planes are allocated and filled on the TBB workers, a plane
    /// per task, so their pages are first touched by several threads (for a large image, most
    /// of the allocation's cost); the values are those of addChannel.
    std::vector<float*> addChannels(const std::vector<std::string>& names, float fill = 0.0f);

    /// The channel called @a name, or nullptr.
    const Channel* find(const std::string& name) const
    {
        for (const Channel& c : channels)
            if (c.name == name) return &c;
        return nullptr;
    }
};

} // namespace vdbc
