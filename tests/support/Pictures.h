/// @file Pictures.h
/// @brief Reading the preview pictures back in tests: a pixel's RGB, a colour map's entry, the
/// pixels of a panel's picture.
#pragma once

#include <vdbc/io/Figure.h>
#include <vdbc/io/Preview.h>

#include <cstdint>
#include <vector>

namespace vdbc {
namespace test {

/// The 8-bit RGB of pixel (x, y) of @a img (rows from the top).
inline std::vector<int> pixel(const Rgb8Image& img, int x, int y)
{
    const uint8_t* p = &img.rgb[(size_t(y) * size_t(img.width) + size_t(x)) * 3];
    return {p[0], p[1], p[2]};
}

/// @a map's colour at @a u (0..1).
inline std::vector<int> mapped(ColorMap map, double u)
{
    uint8_t c[3];
    colorMapLookup(map, float(u), c);
    return {c[0], c[1], c[2]};
}

/// Pixel (x, y) of the picture in @a panel: withColorBar() and withTitle() draw it 1:1 with its
/// top-left corner at (kPanelMargin, kTitleHeight).
inline std::vector<int> panelPixel(const Rgb8Image& panel, int x, int y)
{
    return pixel(panel, kPanelMargin + x, kTitleHeight + y);
}

} // namespace test
} // namespace vdbc
