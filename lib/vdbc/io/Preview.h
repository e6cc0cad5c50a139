/// @file Preview.h
/// @brief 8-bit PNG previews of images and metric channels (written with libpng).
///
/// Colour maps (ColorMap): viridis and magma (perceptually uniform, for metrics with a natural
/// lo..hi range; viridis is the default), Moreland's cool-warm (blue for negative, near-white
/// for zero, red for positive; for signed differences, always over a range symmetric about 0)
/// and rainbow (HSV hue 240 deg -> 0 deg at full saturation and value, blue -> red, for
/// reproducing the paper's figures; not perceptually uniform). The tables are sRGB-encoded
/// colours, as published. NaN pixels are black in every map. Values are clamped to [lo, hi].
/// Colour previews show premultiplied RGB over black, clamped to [0,1], sRGB-encoded
/// (IEC 61966-2-1); every PNG carries an sRGB chunk (rendering intent perceptual).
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

/// Sequential and Diverging name the defaults of the two kinds.
enum class ColorMap { Viridis, Magma, CoolWarm, Rainbow, Sequential = Viridis, Diverging = CoolWarm };

/// "viridis", "magma", "coolwarm", "rainbow" -> the map.
/// @throw UsageError naming @a option, the value and the choices.
ColorMap parseColorMap(const std::string& name, const std::string& option = "--colormap");
/// The map's name as parseColorMap() reads it.
const char* colorMapName(ColorMap map);
/// True for the maps meant for signed data (cool-warm): the middle colour is zero.
bool isDivergingMap(ColorMap map);

/// The sRGB transfer function of IEC 61966-2-1 on linear [0,1] (clamped; NaN -> 0):
/// 12.92 v for v <= 0.0031308, else 1.055 v^(1/2.4) - 0.055.
float srgbEncode(float linear);
/// srgbEncode() to 8 bits, rounding to nearest.
uint8_t srgbByte(float linear);

/// Map @a values (width*height, row-major) through @a map over [lo, hi]; NaN -> black.
/// If hi <= lo every finite pixel gets the map's middle colour. +inf / -inf get the map's end
/// colours.
Rgb8Image scalarPreview(const float* values, int width, int height, float lo, float hi,
                        ColorMap map);

/// Premultiplied colour planes (linear) -> 8-bit sRGB-encoded RGB (srgbByte: clamp to [0,1],
/// encode, round to nearest); a pixel with a NaN in any plane is black.
Rgb8Image colorPreview(const float* r, const float* g, const float* b, int width, int height);

/// The colour of @a map at @a u in [0,1], as 8-bit RGB (exposed for tests and legends).
/// @a u is clamped to [0,1]; NaN gives black.
void colorMapLookup(ColorMap map, float u, uint8_t out[3]);

/// Write @a img as an 8-bit RGB PNG with an sRGB chunk (and the gAMA/cHRM chunks libpng
/// writes beside it for older readers), atomically (TempFile). No time chunk: the same image
/// gives the same bytes.
/// @throw OutputError naming the file on failure (also if img.rgb does not hold w*h*3 bytes).
void writePng(const std::string& path, const Rgb8Image& img);

/// Read an 8-bit RGB or RGBA PNG (alpha dropped; grey, palette and 16-bit PNGs are converted
/// to 8-bit RGB); for tests. @a srgb (if given) tells whether the file has an sRGB chunk.
/// @throw InputError naming the file.
Rgb8Image readPng(const std::string& path, bool* srgb = nullptr);

} // namespace vdbc
