/// @file Figure.h
/// @brief Labelled pictures: metric images with a colour bar (min, max, unit, range rule,
/// "threshold not reached" and "no volume" swatches), the paper's signed RGB difference, a
/// height field, histograms, scatter plots and a sheet of panels. Text is drawn with FreeType
/// from DejaVu Sans (Debian fonts-dejavu-core; VDBC_FONT names another TrueType file).
///
/// Every function returns an Rgb8Image (Preview.h) to be written with writePng(); nothing here
/// touches the disk but the font. Layout sizes are in pixels; the same inputs give the same
/// pixels. A picture keeps its pixels 1:1 inside a panel (panels never resample the data), so
/// a panel's picture region can be compared pixel by pixel with the channel it shows.
#pragma once

#include "vdbc/io/Preview.h"

#include <cstdint>
#include <string>
#include <vector>

namespace vdbc {

/// What a pixel of a metric image shows.
enum class PixelState : uint8_t {
    Value = 0,      ///< a finite value, drawn through the colour map
    NotReached = 1, ///< the ray met the volume but the metric is undefined there (a threshold
                    ///< not reached, an undefined vector metric): hatched grey
    NoVolume = 2,   ///< the ray missed the volume: black
};

/// The colours of the two non-value states (hatch: two greys on alternate diagonals).
constexpr uint8_t kHatchLight[3] = {200, 200, 200};
constexpr uint8_t kHatchDark[3] = {120, 120, 120};
constexpr uint8_t kNoVolume[3] = {0, 0, 0};
/// The hatch colour of pixel (x, y): light where (x + y) / 3 is even, dark elsewhere.
inline const uint8_t* hatchColour(int x, int y) { return ((x + y) / 3) % 2 == 0 ? kHatchLight : kHatchDark; }

/// A range for a colour bar and how it was chosen (printed under the bar).
struct ScalarRange
{
    double lo = 0.0;
    double hi = 0.0;
    std::string rule; ///< "min..max", "99th percentile of |d|", "--preview-range", ...
};

/// lo..hi = the smallest and largest finite values of @a values where @a states (may be null:
/// every pixel) is Value; 0..0 if there is none. rule "min..max".
ScalarRange minMaxRange(const float* values, const PixelState* states, size_t n);

/// For signed differences: [-m, m] with m the @a percentile-th percentile (nearest rank: the
/// ceil(p/100 * k)-th smallest of the k finite |d| where @a states is Value); when that is 0
/// but some |d| is not, m = max |d| (a few differing pixels stay visible); all zero: m = 0.
/// rule "99th percentile of |d|" (the number printed is @a percentile).
ScalarRange symmetricRobustRange(const float* values, const PixelState* states, size_t n,
                                 double percentile = 99.0);

/// The value of a finite @a v mapped through @a map over [lo, hi], clamped; hi <= lo: the
/// middle colour. The colour scalarPreview() gives.
void mapValue(ColorMap map, double lo, double hi, float v, uint8_t out[3]);

/// Pixels through @a map over [range.lo, range.hi]: Value pixels by mapValue(), NotReached
/// hatched (hatchColour), NoVolume black. @a states may be null: a NaN is NotReached, any
/// other value is Value.
Rgb8Image mapScalar(const float* values, const PixelState* states, int width, int height,
                    const ScalarRange& range, ColorMap map);

/// What a colour bar says.
struct ColorBar
{
    std::string title;  ///< above the picture ("B - A  tau0.volDist")
    std::string unit;   ///< beside the numbers ("world units"); empty: none
    ScalarRange range;
    ColorMap map = ColorMap::Viridis;
    bool notReached = false; ///< show the "not reached" swatch
    bool noVolume = false;   ///< show the "no volume" swatch
    std::string notReachedLabel = "threshold not reached";
};

/// Layout of a panel (withColorBar): the title row on top, then the picture at
/// (kPanelMargin, kTitleHeight) with the bar kBarGap to its right, kBarWidth wide and as high
/// as the picture (at least kMinBarHeight), its top row the map's colour at 1 and its bottom
/// row at 0; labels right of the bar; legend rows under the picture.
constexpr int kPanelMargin = 6;
constexpr int kTitleHeight = 22;
constexpr int kBarGap = 8;
constexpr int kBarWidth = 16;
constexpr int kMinBarHeight = 120;
constexpr int kLegendRow = 18;
constexpr int kTextPx = 12;

/// @a picture in a white panel with @a bar's title, colour bar (max at the top, min at the
/// bottom, 0 in the middle for a diverging map, each number printed with the unit), the range
/// rule and the chosen legend swatches.
Rgb8Image withColorBar(const Rgb8Image& picture, const ColorBar& bar);

/// @a picture in a white panel with a title and no bar (colour images).
Rgb8Image withTitle(const Rgb8Image& picture, const std::string& title);

/// The paper's signed RGB difference (Kim & Pang 1997, Figure 2.1): per band c, a positive
/// d_c = B_c - A_c adds |d_c| / scale of the band's own hue (R: red), a negative one of its
/// complement (R: cyan, G: magenta, B: yellow); the sum is clamped to [0,1] and written as
/// 8-bit (linear: intensity is proportional to the magnitude). NaN in any band: black.
/// @a scale > 0 (a robust max of |d|).
Rgb8Image signedRgbDifference(const float* dr, const float* dg, const float* db, int width,
                              int height, double scale);

/// A height field (the paper's Figure 6.3 d): the value of pixel (x, y) raised as a surface
/// of height (v - lo) / (hi - lo) * @a relief pixels, seen from the front and above (pixel row
/// y drawn at screen row y * 0.6 + offset, lifted by its height; far rows first), its colour
/// that of @a map at v shaded by a Lambert term from a light above-left. NaN pixels leave a
/// hole (background white). hi <= lo: flat.
Rgb8Image heightField(const float* values, int width, int height, const ScalarRange& range,
                      ColorMap map, int relief = 0);

/// A histogram of the finite values with @a bins bins over [range.lo, range.hi] (values out
/// of the range fall in the end bins), bars and axes, the title, counts on the y axis.
/// @a counts (if given) receives the bin counts.
Rgb8Image histogramPlot(const float* values, size_t n, const ScalarRange& range, int bins,
                        const std::string& title, const std::string& unit,
                        std::vector<size_t>* counts = nullptr);

/// A scatter plot of (x[i], y[i]) for pixels where both are finite, over one range for both
/// axes (min..max of both), with the diagonal y = x; point density as grey levels.
Rgb8Image scatterPlot(const float* x, const float* y, size_t n, const std::string& title,
                      const std::string& xLabel, const std::string& yLabel);

/// A line plot of @a y against @a x (points in the order given, joined; a NaN y breaks the
/// line), over the finite values' ranges, with the title, the x label and both ranges on the
/// axes; each point a 3x3 dot. When @a markX is finite, a red vertical line at it labelled
/// @a markLabel.
Rgb8Image linePlot(const std::vector<double>& x, const std::vector<double>& y,
                   const std::string& title, const std::string& xLabel, double markX,
                   const std::string& markLabel);

/// Panels side by side in rows (each row's panels top-aligned, rows one under the other),
/// on white, with a heading on top if @a heading is not empty.
Rgb8Image composeSheet(const std::vector<std::vector<Rgb8Image>>& rows, const std::string& heading);

/// Text, for tests and other figures: the width in pixels of @a text at @a px, and drawing it
/// with its baseline at @a y (UTF-8; glyphs blended over the image in @a rgb).
/// @throw OutputError when no font can be loaded (naming the paths tried and the package).
int textWidth(const std::string& text, int px);
void drawText(Rgb8Image& img, int x, int y, const std::string& text, int px, const uint8_t rgb[3]);

/// The unit of a side channel (the name without its side prefix: "tau0.volDist"), from
/// docs/METRICS.md: "world units" for distances, "samples", "data units", "" for colour.
std::string channelUnit(const std::string& name);

} // namespace vdbc
