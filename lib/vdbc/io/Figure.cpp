/// @file Figure.cpp
/// @brief Colour bars, legends, plots and sheets drawn into 8-bit RGB images; text by FreeType.

#include "vdbc/io/Figure.h"

#include "vdbc/core/Exceptions.h"

#include <ft2build.h>
#include FT_FREETYPE_H

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iomanip>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

namespace vdbc {

namespace {

constexpr uint8_t kWhite[3] = {255, 255, 255};
constexpr uint8_t kBlack[3] = {0, 0, 0};
constexpr uint8_t kGrey[3] = {90, 90, 90};

/// One FreeType face, loaded once, and the glyphs it rendered; FreeType faces are not
/// thread-safe, so every use locks.
class Font
{
public:
    static Font& get()
    {
        static Font font;
        if (!font.mFace) throw OutputError(font.mError);
        return font;
    }

    /// A rendered glyph: its coverage (rows x width bytes, row by row), offsets and advance;
    /// ok false where FreeType has none for the code point (it is skipped, with no advance).
    struct Glyph
    {
        bool ok = false;
        int left = 0, top = 0, advance = 0;
        unsigned rows = 0, width = 0;
        std::vector<unsigned char> coverage;
    };

    /// The glyph of code point @a cp at @a px pixels, rendered on first use and kept (the
    /// same bitmap FreeType renders each time). Thread-safe; the reference stays valid.
    const Glyph& glyph(int px, uint32_t cp)
    {
        std::lock_guard<std::mutex> lock(mMutex);
        auto [it, fresh] = mGlyphs.try_emplace(std::make_pair(px, cp));
        Glyph& g = it->second;
        if (!fresh) return g;
        FT_Set_Pixel_Sizes(mFace, 0, FT_UInt(px));
        if (FT_Load_Char(mFace, cp, FT_LOAD_RENDER) != 0) return g;
        const FT_GlyphSlot slot = mFace->glyph;
        const FT_Bitmap& bm = slot->bitmap;
        g.ok = true;
        g.left = slot->bitmap_left;
        g.top = slot->bitmap_top;
        g.advance = int(slot->advance.x >> 6);
        g.rows = bm.rows;
        g.width = bm.width;
        g.coverage.resize(size_t(bm.rows) * size_t(bm.width));
        for (unsigned r = 0; r < bm.rows; ++r)
            for (unsigned c = 0; c < bm.width; ++c) g.coverage[size_t(r) * bm.width + c] = bm.buffer[r * unsigned(bm.pitch) + c];
        return g;
    }

private:
    Font()
    {
        if (FT_Init_FreeType(&mLibrary) != 0) {
            mError = "cannot initialise FreeType";
            return;
        }
        std::vector<std::string> paths;
        if (const char* env = std::getenv("VDBC_FONT")) paths.emplace_back(env);
        paths.emplace_back("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf");
        paths.emplace_back("/usr/share/fonts/TTF/DejaVuSans.ttf");
        std::string tried;
        for (const std::string& p : paths) {
            if (FT_New_Face(mLibrary, p.c_str(), 0, &mFace) == 0) return;
            mFace = nullptr;
            tried += (tried.empty() ? "" : ", ") + p;
        }
        mError = "no font for the figures' text (tried " + tried +
                 "): install the Debian package fonts-dejavu-core or set VDBC_FONT to a TrueType file";
    }
    ~Font()
    {
        if (mFace) FT_Done_Face(mFace);
        if (mLibrary) FT_Done_FreeType(mLibrary);
    }
    FT_Library mLibrary = nullptr;
    FT_Face mFace = nullptr;
    std::string mError;
    std::mutex mMutex;
    std::map<std::pair<int, uint32_t>, Glyph> mGlyphs; ///< by pixel size and code point
};

/// UTF-8 -> code points (invalid bytes become U+FFFD).
std::vector<uint32_t> decodeUtf8(const std::string& s)
{
    std::vector<uint32_t> out;
    for (size_t i = 0; i < s.size();) {
        const unsigned char c = static_cast<unsigned char>(s[i]);
        int len = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
        if (len == 0 || i + size_t(len) > s.size()) {
            out.push_back(0xfffd);
            ++i;
            continue;
        }
        uint32_t cp = len == 1 ? c : c & (0x7f >> len);
        for (int k = 1; k < len; ++k) cp = (cp << 6) | (static_cast<unsigned char>(s[i + size_t(k)]) & 0x3f);
        out.push_back(cp);
        i += size_t(len);
    }
    return out;
}

/// Lays out (and with @a img, draws) @a text; returns its advance width in pixels.
int layoutText(Rgb8Image* img, int x, int y, const std::string& text, int px, const uint8_t rgb[3])
{
    Font& font = Font::get();
    int pen = 0;
    for (uint32_t cp : decodeUtf8(text)) {
        const Font::Glyph& g = font.glyph(px, cp);
        if (!g.ok) continue;
        if (img) {
            for (unsigned r = 0; r < g.rows; ++r) {
                const int py = y - g.top + int(r);
                if (py < 0 || py >= img->height) continue;
                for (unsigned c = 0; c < g.width; ++c) {
                    const int qx = x + pen + g.left + int(c);
                    if (qx < 0 || qx >= img->width) continue;
                    const unsigned a = g.coverage[size_t(r) * g.width + c];
                    if (a == 0) continue;
                    uint8_t* p = &img->rgb[(size_t(py) * size_t(img->width) + size_t(qx)) * 3];
                    for (int k = 0; k < 3; ++k) p[k] = uint8_t((p[k] * (255 - a) + rgb[k] * a + 127) / 255);
                }
            }
        }
        pen += g.advance;
    }
    return pen;
}

/// Pixels [p, p + n) set to @a rgb: the first one, then copies of what is set, doubling.
void fillPixels(uint8_t* p, size_t n, const uint8_t rgb[3])
{
    if (n == 0) return;
    std::copy(rgb, rgb + 3, p);
    const size_t bytes = 3 * n;
    for (size_t done = 3; done < bytes; done *= 2) {
        std::memcpy(p + done, p, std::min(done, bytes - done));
    }
}

Rgb8Image blank(int w, int h, const uint8_t rgb[3] = kWhite)
{
    Rgb8Image img;
    img.width = w;
    img.height = h;
    img.rgb.resize(size_t(w) * size_t(h) * 3); // zeros: black
    if (rgb[0] || rgb[1] || rgb[2]) fillPixels(img.rgb.data(), size_t(w) * size_t(h), rgb);
    return img;
}

void setPixel(Rgb8Image& img, int x, int y, const uint8_t rgb[3])
{
    if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
    std::copy(rgb, rgb + 3, &img.rgb[(size_t(y) * size_t(img.width) + size_t(x)) * 3]);
}

void fillRect(Rgb8Image& img, int x0, int y0, int w, int h, const uint8_t rgb[3])
{
    // Clipped to the image, then a row at a time
    const int xa = std::max(x0, 0), xb = std::min(x0 + w, img.width);
    const int ya = std::max(y0, 0), yb = std::min(y0 + h, img.height);
    if (xa >= xb) return;
    for (int y = ya; y < yb; ++y) {
        fillPixels(&img.rgb[(size_t(y) * size_t(img.width) + size_t(xa)) * 3], size_t(xb - xa), rgb);
    }
}

void frame(Rgb8Image& img, int x0, int y0, int w, int h, const uint8_t rgb[3])
{
    fillRect(img, x0, y0, w, 1, rgb);
    fillRect(img, x0, y0 + h - 1, w, 1, rgb);
    fillRect(img, x0, y0, 1, h, rgb);
    fillRect(img, x0 + w - 1, y0, 1, h, rgb);
}

void blit(Rgb8Image& dst, const Rgb8Image& src, int x0, int y0)
{
    // The source columns that land inside dst, a row at a time
    const int xa = std::max(0, -x0), xb = std::min(src.width, dst.width - x0);
    if (xa >= xb) return;
    for (int y = 0; y < src.height; ++y) {
        const int dy = y0 + y;
        if (dy < 0 || dy >= dst.height) continue;
        std::memcpy(&dst.rgb[(size_t(dy) * size_t(dst.width) + size_t(x0 + xa)) * 3],
                    &src.rgb[(size_t(y) * size_t(src.width) + size_t(xa)) * 3], size_t(xb - xa) * 3);
    }
}

/// A number for a label: 4 significant digits, no trailing noise.
std::string number(double v)
{
    if (std::isnan(v)) return "-";
    std::ostringstream s;
    s << std::setprecision(4) << v;
    return s.str();
}

void line(Rgb8Image& img, int x0, int y0, int x1, int y1, const uint8_t rgb[3])
{
    const int n = std::max(std::abs(x1 - x0), std::abs(y1 - y0));
    for (int i = 0; i <= n; ++i) {
        const double t = n ? double(i) / n : 0.0;
        setPixel(img, int(std::lround(x0 + t * (x1 - x0))), int(std::lround(y0 + t * (y1 - y0))), rgb);
    }
}

} // namespace

int textWidth(const std::string& text, int px) { return layoutText(nullptr, 0, 0, text, px, kBlack); }

void drawText(Rgb8Image& img, int x, int y, const std::string& text, int px, const uint8_t rgb[3])
{
    layoutText(&img, x, y, text, px, rgb);
}

std::string channelUnit(const std::string& name)
{
    auto ends = [&](const char* suffix) {
        const std::string s(suffix);
        return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0;
    };
    if (ends("Dist")) return "world units";
    if (ends("nSamples") || ends(".samples")) return "samples";
    if (ends("minValue") || ends("maxValue")) return "data units";
    return "";
}

ScalarRange minMaxRange(const float* values, const PixelState* states, size_t n)
{
    ScalarRange r{0.0, 0.0, "min..max"};
    bool any = false;
    for (size_t i = 0; i < n; ++i) {
        if ((states && states[i] != PixelState::Value) || !std::isfinite(values[i])) continue;
        const double v = values[i];
        r.lo = any ? std::min(r.lo, v) : v;
        r.hi = any ? std::max(r.hi, v) : v;
        any = true;
    }
    return r;
}

ScalarRange symmetricRobustRange(const float* values, const PixelState* states, size_t n,
                                 double percentile)
{
    std::vector<float> mags;
    for (size_t i = 0; i < n; ++i) {
        if ((states && states[i] != PixelState::Value) || !std::isfinite(values[i])) continue;
        mags.push_back(std::abs(values[i]));
    }
    std::ostringstream rule;
    rule << percentile << (percentile == 99.0 ? "th" : "th") << " percentile of |d|";
    ScalarRange r{0.0, 0.0, rule.str()};
    if (mags.empty()) return r;
    const double p = std::clamp(percentile, 0.0, 100.0);
    const size_t k = mags.size();
    size_t rank = size_t(std::ceil(p / 100.0 * double(k))); // 1-based nearest rank
    rank = std::clamp<size_t>(rank, 1, k);
    std::nth_element(mags.begin(), mags.begin() + long(rank - 1), mags.end());
    double m = mags[rank - 1];
    if (m == 0.0) {
        m = *std::max_element(mags.begin(), mags.end());
        if (m > 0.0) r.rule = "max |d| (the " + rule.str() + " is 0)";
    }
    r.lo = -m;
    r.hi = m;
    return r;
}

void mapValue(ColorMap map, double lo, double hi, float v, uint8_t out[3])
{
    if (!(hi > lo)) {
        colorMapLookup(map, 0.5f, out);
        return;
    }
    colorMapLookup(map, float((double(v) - lo) / (hi - lo)), out);
}

Rgb8Image mapScalar(const float* values, const PixelState* states, int width, int height,
                    const ScalarRange& range, ColorMap map)
{
    if (width <= 0 || height <= 0) throw std::invalid_argument("mapScalar: empty image");
    Rgb8Image img = blank(width, height, kBlack);
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            const size_t i = size_t(y) * size_t(width) + size_t(x);
            const float v = values[i];
            PixelState s = states ? states[i] : (std::isnan(v) ? PixelState::NotReached : PixelState::Value);
            if (s == PixelState::Value && std::isnan(v)) s = PixelState::NotReached;
            uint8_t* out = &img.rgb[3 * i];
            if (s == PixelState::NoVolume) {
                std::copy(kNoVolume, kNoVolume + 3, out);
            } else if (s == PixelState::NotReached) {
                const uint8_t* c = hatchColour(x, y);
                std::copy(c, c + 3, out);
            } else if (std::isinf(v)) {
                colorMapLookup(map, v > 0 ? 1.0f : 0.0f, out);
            } else {
                mapValue(map, range.lo, range.hi, v, out);
            }
        }
    }
    return img;
}

Rgb8Image withTitle(const Rgb8Image& picture, const std::string& title)
{
    const int w = std::max(picture.width + 2 * kPanelMargin, textWidth(title, kTextPx + 1) + 2 * kPanelMargin);
    Rgb8Image panel = blank(w, kTitleHeight + picture.height + kPanelMargin);
    drawText(panel, kPanelMargin, kTitleHeight - 7, title, kTextPx + 1, kBlack);
    blit(panel, picture, kPanelMargin, kTitleHeight);
    return panel;
}

Rgb8Image withColorBar(const Rgb8Image& picture, const ColorBar& bar)
{
    const int barH = std::max(picture.height, kMinBarHeight);
    const bool diverging = isDivergingMap(bar.map);
    const std::string unit = bar.unit.empty() ? "" : " " + bar.unit;
    const std::string hiText = number(bar.range.hi) + unit;
    const std::string loText = number(bar.range.lo) + unit;
    const std::string midText = diverging ? "0" + unit : "";
    const int labelW = std::max({textWidth(hiText, kTextPx), textWidth(loText, kTextPx),
                                 textWidth(midText, kTextPx)});
    std::vector<std::pair<const uint8_t*, std::string>> legend; // swatch (null: hatch), text
    if (bar.notReached) legend.push_back({nullptr, bar.notReachedLabel});
    if (bar.noVolume) legend.push_back({kNoVolume, "no volume (ray missed)"});
    const std::string rangeText = "range: " + bar.range.rule;
    int legendW = textWidth(rangeText, kTextPx);
    for (const auto& l : legend) legendW = std::max(legendW, 20 + textWidth(l.second, kTextPx));
    const int barX = kPanelMargin + picture.width + kBarGap;
    const int w = std::max({barX + kBarWidth + 4 + labelW + kPanelMargin,
                            kPanelMargin + legendW + kPanelMargin,
                            textWidth(bar.title, kTextPx + 1) + 2 * kPanelMargin});
    const int contentH = std::max(picture.height, barH);
    const int legendY = kTitleHeight + contentH + 4;
    const int h = legendY + int(legend.size() + 1) * kLegendRow + kPanelMargin;
    Rgb8Image panel = blank(w, h);
    drawText(panel, kPanelMargin, kTitleHeight - 7, bar.title, kTextPx + 1, kBlack);
    blit(panel, picture, kPanelMargin, kTitleHeight);
    // The bar: row r (0 at the top) shows u = 1 - r / (barH - 1)
    for (int r = 0; r < barH; ++r) {
        uint8_t c[3];
        colorMapLookup(bar.map, barH > 1 ? 1.0f - float(r) / float(barH - 1) : 0.5f, c);
        fillRect(panel, barX, kTitleHeight + r, kBarWidth, 1, c);
    }
    const int tx = barX + kBarWidth + 4;
    drawText(panel, tx, kTitleHeight + kTextPx, hiText, kTextPx, kBlack);
    drawText(panel, tx, kTitleHeight + barH - 2, loText, kTextPx, kBlack);
    if (diverging) drawText(panel, tx, kTitleHeight + barH / 2 + kTextPx / 2, midText, kTextPx, kBlack);
    int y = legendY;
    for (const auto& l : legend) {
        for (int sy = 0; sy < 12; ++sy) {
            for (int sx = 0; sx < 14; ++sx) {
                setPixel(panel, kPanelMargin + sx, y + sy, l.first ? l.first : hatchColour(sx, sy));
            }
        }
        frame(panel, kPanelMargin, y, 14, 12, kGrey);
        drawText(panel, kPanelMargin + 20, y + 11, l.second, kTextPx, kBlack);
        y += kLegendRow;
    }
    drawText(panel, kPanelMargin, y + 11, rangeText, kTextPx, kGrey);
    return panel;
}

Rgb8Image signedRgbDifference(const float* dr, const float* dg, const float* db, int width,
                              int height, double scale)
{
    if (width <= 0 || height <= 0) throw std::invalid_argument("signedRgbDifference: empty image");
    Rgb8Image img = blank(width, height, kBlack);
    const double inv = scale > 0.0 ? 1.0 / scale : 0.0;
    const float* bands[3] = {dr, dg, db};
    for (size_t i = 0; i < size_t(width) * size_t(height); ++i) {
        if (std::isnan(dr[i]) || std::isnan(dg[i]) || std::isnan(db[i])) continue;
        double rgb[3] = {0, 0, 0};
        for (int c = 0; c < 3; ++c) {
            const double d = double(bands[c][i]) * inv;
            if (d > 0) {
                rgb[c] += d; // the band's own hue
            } else if (d < 0) {
                for (int k = 0; k < 3; ++k) if (k != c) rgb[k] -= d; // its complement
            }
        }
        for (int k = 0; k < 3; ++k) {
            img.rgb[3 * i + size_t(k)] = uint8_t(std::lround(std::clamp(rgb[k], 0.0, 1.0) * 255.0));
        }
    }
    return img;
}

Rgb8Image heightField(const float* values, int width, int height, const ScalarRange& range,
                      ColorMap map, int relief)
{
    if (width <= 0 || height <= 0) throw std::invalid_argument("heightField: empty image");
    if (relief <= 0) relief = std::max(16, std::min(width, height) / 3);
    const double k = 0.6; // screen rows per data row (the view's tilt)
    const int top = relief + 2;
    Rgb8Image img = blank(width, top + int(std::ceil(k * height)) + 2);
    const double span = range.hi > range.lo ? range.hi - range.lo : 0.0;
    auto heightAt = [&](int x, int y) -> double {
        const float v = values[size_t(y) * size_t(width) + size_t(x)];
        if (!std::isfinite(v)) return std::nan("");
        return span > 0 ? std::clamp((double(v) - range.lo) / span, 0.0, 1.0) * relief : 0.0;
    };
    // Light from above-left-front, unit vector
    const double lx = -0.5, ly = -0.5, lz = 0.7071;
    // Far rows (y = 0, the top of the image) first; each column of a row is drawn from its
    // lifted top down to the top of the next row's surface (a painter's algorithm)
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x) {
            const double z = heightAt(x, y);
            if (std::isnan(z)) continue;
            const double zx = (x + 1 < width && !std::isnan(heightAt(x + 1, y)) ? heightAt(x + 1, y) : z) -
                              (x > 0 && !std::isnan(heightAt(x - 1, y)) ? heightAt(x - 1, y) : z);
            const double zy = (y + 1 < height && !std::isnan(heightAt(x, y + 1)) ? heightAt(x, y + 1) : z) -
                              (y > 0 && !std::isnan(heightAt(x, y - 1)) ? heightAt(x, y - 1) : z);
            // Surface normal of z(x, y) (data rows are 1/k screen rows deep)
            double nx = -zx * 0.5, ny = -zy * 0.5, nz = 1.0;
            const double len = std::sqrt(nx * nx + ny * ny + nz * nz);
            nx /= len, ny /= len, nz /= len;
            const double shade = 0.35 + 0.65 * std::max(0.0, nx * lx + ny * ly + nz * lz);
            uint8_t c[3];
            mapValue(map, range.lo, range.hi, values[size_t(y) * size_t(width) + size_t(x)], c);
            for (int q = 0; q < 3; ++q) c[q] = uint8_t(std::lround(std::min(255.0, c[q] * shade)));
            const int base = top + int(std::lround(k * y));
            const int sy0 = base - int(std::lround(z));
            const int sy1 = base + 1;
            for (int sy = sy0; sy <= sy1; ++sy) setPixel(img, x, sy, c);
        }
    }
    return img;
}

namespace {

/// Axes box of a plot: left margin for numbers, bottom for the label.
struct PlotFrame
{
    int x0 = 56, y0 = 28, w = 320, h = 200;
};

} // namespace

Rgb8Image histogramPlot(const float* values, size_t n, const ScalarRange& range, int bins,
                        const std::string& title, const std::string& unit,
                        std::vector<size_t>* countsOut)
{
    bins = std::max(1, bins);
    std::vector<size_t> counts(size_t(bins), 0);
    const double span = range.hi - range.lo;
    for (size_t i = 0; i < n; ++i) {
        if (!std::isfinite(values[i])) continue;
        int b = span > 0 ? int(std::floor((double(values[i]) - range.lo) / span * bins)) : bins / 2;
        b = std::clamp(b, 0, bins - 1);
        ++counts[size_t(b)];
    }
    const PlotFrame f;
    Rgb8Image img = blank(f.x0 + f.w + 16, f.y0 + f.h + 40);
    drawText(img, 8, 18, title, kTextPx + 1, kBlack);
    const size_t maxCount = std::max<size_t>(1, *std::max_element(counts.begin(), counts.end()));
    const uint8_t barColour[3] = {70, 110, 170};
    for (int b = 0; b < bins; ++b) {
        const int bx0 = f.x0 + b * f.w / bins, bx1 = f.x0 + (b + 1) * f.w / bins;
        const int bh = int(std::lround(double(counts[size_t(b)]) / double(maxCount) * (f.h - 1)));
        fillRect(img, bx0, f.y0 + f.h - bh, std::max(1, bx1 - bx0 - (bins < f.w / 2 ? 1 : 0)), bh, barColour);
    }
    frame(img, f.x0 - 1, f.y0 - 1, f.w + 2, f.h + 2, kBlack);
    const std::string u = unit.empty() ? "" : " " + unit;
    drawText(img, f.x0, f.y0 + f.h + 15, number(range.lo), kTextPx, kBlack);
    const std::string hiText = number(range.hi);
    drawText(img, f.x0 + f.w - textWidth(hiText, kTextPx), f.y0 + f.h + 15, hiText, kTextPx, kBlack);
    const std::string axis = "value" + u + ", " + std::to_string(bins) + " bins";
    drawText(img, f.x0 + (f.w - textWidth(axis, kTextPx)) / 2, f.y0 + f.h + 32, axis, kTextPx, kGrey);
    const std::string top = std::to_string(maxCount);
    drawText(img, f.x0 - 4 - textWidth(top, kTextPx), f.y0 + kTextPx, top, kTextPx, kBlack);
    drawText(img, f.x0 - 4 - textWidth("0", kTextPx), f.y0 + f.h, "0", kTextPx, kBlack);
    drawText(img, 4, f.y0 + f.h / 2, "pixels", kTextPx, kGrey);
    if (countsOut) *countsOut = counts;
    return img;
}

Rgb8Image scatterPlot(const float* x, const float* y, size_t n, const std::string& title,
                      const std::string& xLabel, const std::string& yLabel)
{
    double lo = 0, hi = 0;
    bool any = false;
    for (size_t i = 0; i < n; ++i) {
        if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
        const double a = std::min(x[i], y[i]), b = std::max(x[i], y[i]);
        lo = any ? std::min(lo, a) : a;
        hi = any ? std::max(hi, b) : b;
        any = true;
    }
    if (!(hi > lo)) hi = lo + 1.0;
    PlotFrame f;
    f.h = f.w = 280;
    Rgb8Image img = blank(f.x0 + f.w + 16, f.y0 + f.h + 40);
    drawText(img, 8, 18, title, kTextPx + 1, kBlack);
    std::vector<uint32_t> density(size_t(f.w) * size_t(f.h), 0);
    uint32_t maxD = 0;
    for (size_t i = 0; i < n; ++i) {
        if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
        const int px = std::clamp(int((x[i] - lo) / (hi - lo) * (f.w - 1) + 0.5), 0, f.w - 1);
        const int py = std::clamp(int((y[i] - lo) / (hi - lo) * (f.h - 1) + 0.5), 0, f.h - 1);
        uint32_t& d = density[size_t(f.h - 1 - py) * size_t(f.w) + size_t(px)];
        maxD = std::max(maxD, ++d);
    }
    const uint8_t diag[3] = {200, 60, 60};
    line(img, f.x0, f.y0 + f.h - 1, f.x0 + f.w - 1, f.y0, diag);
    for (int py = 0; py < f.h; ++py) {
        for (int px = 0; px < f.w; ++px) {
            const uint32_t d = density[size_t(py) * size_t(f.w) + size_t(px)];
            if (d == 0) continue;
            // Grey level by log density: one point is mid grey, the densest black
            const double t = maxD > 1 ? std::log(double(d)) / std::log(double(maxD)) : 1.0;
            const uint8_t g = uint8_t(std::lround(140.0 * (1.0 - t)));
            const uint8_t c[3] = {g, g, g};
            setPixel(img, f.x0 + px, f.y0 + py, c);
        }
    }
    frame(img, f.x0 - 1, f.y0 - 1, f.w + 2, f.h + 2, kBlack);
    drawText(img, f.x0, f.y0 + f.h + 15, number(lo), kTextPx, kBlack);
    const std::string hiText = number(hi);
    drawText(img, f.x0 + f.w - textWidth(hiText, kTextPx), f.y0 + f.h + 15, hiText, kTextPx, kBlack);
    drawText(img, f.x0 + (f.w - textWidth(xLabel, kTextPx)) / 2, f.y0 + f.h + 32, xLabel, kTextPx, kGrey);
    drawText(img, f.x0 - 4 - textWidth(hiText, kTextPx), f.y0 + kTextPx, hiText, kTextPx, kBlack);
    drawText(img, 4, f.y0 + f.h / 2, yLabel, kTextPx, kGrey);
    return img;
}

Rgb8Image linePlot(const std::vector<double>& x, const std::vector<double>& y,
                   const std::string& title, const std::string& xLabel, double markX,
                   const std::string& markLabel)
{
    const size_t n = std::min(x.size(), y.size());
    double xlo = 0, xhi = 0, ylo = 0, yhi = 0;
    bool any = false;
    for (size_t i = 0; i < n; ++i) {
        if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
        xlo = any ? std::min(xlo, x[i]) : x[i];
        xhi = any ? std::max(xhi, x[i]) : x[i];
        ylo = any ? std::min(ylo, y[i]) : y[i];
        yhi = any ? std::max(yhi, y[i]) : y[i];
        any = true;
    }
    if (!(xhi > xlo)) xhi = xlo + 1.0;
    if (!(yhi > ylo)) yhi = ylo + (ylo == 0.0 ? 1.0 : std::abs(ylo));
    PlotFrame f;
    f.w = 480;
    Rgb8Image img = blank(f.x0 + f.w + 16, f.y0 + f.h + 40);
    drawText(img, 8, 18, title, kTextPx + 1, kBlack);
    const auto px = [&](double v) { return f.x0 + int(std::lround((v - xlo) / (xhi - xlo) * (f.w - 1))); };
    const auto py = [&](double v) { return f.y0 + f.h - 1 - int(std::lround((v - ylo) / (yhi - ylo) * (f.h - 1))); };
    const uint8_t red[3] = {200, 40, 40};
    if (std::isfinite(markX)) {
        const int mx = std::clamp(px(markX), f.x0, f.x0 + f.w - 1);
        fillRect(img, mx, f.y0, 1, f.h, red);
        const int tw = textWidth(markLabel, kTextPx);
        drawText(img, std::clamp(mx - tw / 2, 0, std::max(0, img.width - tw)), f.y0 - 4, markLabel, kTextPx, red);
    }
    const uint8_t ink[3] = {40, 80, 160};
    int lastX = 0, lastY = 0;
    bool joined = false;
    for (size_t i = 0; i < n; ++i) {
        if (!std::isfinite(x[i]) || !std::isfinite(y[i])) {
            joined = false;
            continue;
        }
        const int cx = px(x[i]), cy = py(y[i]);
        if (joined) line(img, lastX, lastY, cx, cy, ink);
        fillRect(img, cx - 1, cy - 1, 3, 3, ink);
        lastX = cx;
        lastY = cy;
        joined = true;
    }
    frame(img, f.x0 - 1, f.y0 - 1, f.w + 2, f.h + 2, kBlack);
    drawText(img, f.x0, f.y0 + f.h + 15, number(xlo), kTextPx, kBlack);
    const std::string xhiText = number(xhi);
    drawText(img, f.x0 + f.w - textWidth(xhiText, kTextPx), f.y0 + f.h + 15, xhiText, kTextPx, kBlack);
    drawText(img, f.x0 + (f.w - textWidth(xLabel, kTextPx)) / 2, f.y0 + f.h + 32, xLabel, kTextPx, kGrey);
    const std::string yhiText = number(yhi), yloText = number(ylo);
    drawText(img, std::max(0, f.x0 - 4 - textWidth(yhiText, kTextPx)), f.y0 + kTextPx, yhiText, kTextPx, kBlack);
    drawText(img, std::max(0, f.x0 - 4 - textWidth(yloText, kTextPx)), f.y0 + f.h, yloText, kTextPx, kBlack);
    return img;
}

Rgb8Image composeSheet(const std::vector<std::vector<Rgb8Image>>& rows, const std::string& heading)
{
    const int gap = 4;
    int w = 0, h = heading.empty() ? 0 : 28;
    for (const auto& row : rows) {
        int rw = 0, rh = 0;
        for (const Rgb8Image& p : row) {
            rw += p.width + gap;
            rh = std::max(rh, p.height);
        }
        w = std::max(w, rw);
        h += rh + gap;
    }
    if (!heading.empty()) w = std::max(w, textWidth(heading, 16) + 16);
    Rgb8Image sheet = blank(std::max(w, 1), std::max(h, 1));
    int y = 0;
    if (!heading.empty()) {
        drawText(sheet, 8, 20, heading, 16, kBlack);
        y = 28;
    }
    for (const auto& row : rows) {
        int x = 0, rh = 0;
        for (const Rgb8Image& p : row) {
            blit(sheet, p, x, y);
            x += p.width + gap;
            rh = std::max(rh, p.height);
        }
        y += rh + gap;
    }
    return sheet;
}

} // namespace vdbc
