/// @file Preview.h
/// @brief 8-bit PNG previews of images and metric channels (written with libpng).
///
/// Colour maps: ColorMap::Sequential is viridis (perceptually uniform, for metrics with a
/// natural 0..max range); ColorMap::Diverging is Moreland's cool-warm map (blue for negative,
/// near-white for zero, red for positive; for signed differences, always with a range symmetric
/// about 0). NaN pixels are black in every map. Values are clamped to [lo, hi].
/// Colour previews show premultiplied RGB over black, clamped to [0,1], without a transfer curve.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace vdbc {

struct Rgb8Image
{
    int width = 0;
    int height = 0;
    std::vector<uint8_t> rgb; ///< 3 bytes per pixel, rows from the top
};

enum class ColorMap { Sequential, Diverging };

/// Map @a values (width*height, row-major) through @a map over [lo, hi]; NaN -> black.
/// If hi <= lo every finite pixel gets the map's middle colour. +inf / -inf get the map's end
/// colours.
Rgb8Image scalarPreview(const float* values, int width, int height, float lo, float hi,
                        ColorMap map);

/// Premultiplied colour planes -> 8-bit RGB (round to nearest, clamp to [0,1]); a pixel with
/// a NaN in any plane is black.
Rgb8Image colorPreview(const float* r, const float* g, const float* b, int width, int height);

/// The colour of @a map at @a u in [0,1], as 8-bit RGB (exposed for tests and legends).
/// @a u is clamped to [0,1]; NaN gives black.
void colorMapLookup(ColorMap map, float u, uint8_t out[3]);

/// Write @a img as an 8-bit RGB PNG, atomically (TempFile). No time chunk: the same image
/// gives the same bytes.
/// @throw OutputError naming the file on failure (also if img.rgb does not hold w*h*3 bytes).
void writePng(const std::string& path, const Rgb8Image& img);

/// Read an 8-bit RGB or RGBA PNG (alpha dropped; grey, palette and 16-bit PNGs are converted
/// to 8-bit RGB); for tests. @throw InputError naming the file.
Rgb8Image readPng(const std::string& path);

} // namespace vdbc
