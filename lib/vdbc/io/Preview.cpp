/// @file Preview.cpp
/// @brief Colour maps and 8-bit PNG previews (libpng, setjmp error handling, atomic writes).

#include "vdbc/io/Preview.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"

#include <png.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace vdbc {

namespace {

/// One colour-map control point: position in [0,1] and linear-interpolable RGB in [0,1].
struct ControlPoint
{
    float u, r, g, b;
};

// Viridis control points: every 8th entry (and the last) of matplotlib's 256-entry table
// `_viridis_data` in lib/matplotlib/_cm_listed.py (by Stéfan van der Walt and Nathaniel Smith,
// CC0). Entry i sits at u = i / 255, as in matplotlib's own 256-colour lookup, so the control
// points reproduce the published table exactly; linear interpolation between neighbours 8
// entries apart stays within two 8-bit levels of the full table (the largest deviation is near
// the minimum of the blue channel around entry 244).
constexpr ControlPoint kViridis[] = {
    {0.f / 255.f, 0.267004f, 0.004874f, 0.329415f},
    {8.f / 255.f, 0.277018f, 0.050344f, 0.375715f},
    {16.f / 255.f, 0.282327f, 0.094955f, 0.417331f},
    {24.f / 255.f, 0.282884f, 0.135920f, 0.453427f},
    {32.f / 255.f, 0.278826f, 0.175490f, 0.483397f},
    {40.f / 255.f, 0.270595f, 0.214069f, 0.507052f},
    {48.f / 255.f, 0.258965f, 0.251537f, 0.524736f},
    {56.f / 255.f, 0.244972f, 0.287675f, 0.537260f},
    {64.f / 255.f, 0.229739f, 0.322361f, 0.545706f},
    {72.f / 255.f, 0.214298f, 0.355619f, 0.551184f},
    {80.f / 255.f, 0.199430f, 0.387607f, 0.554642f},
    {88.f / 255.f, 0.185556f, 0.418570f, 0.556753f},
    {96.f / 255.f, 0.172719f, 0.448791f, 0.557885f},
    {104.f / 255.f, 0.160665f, 0.478540f, 0.558115f},
    {112.f / 255.f, 0.149039f, 0.508051f, 0.557250f},
    {120.f / 255.f, 0.137770f, 0.537492f, 0.554906f},
    {128.f / 255.f, 0.127568f, 0.566949f, 0.550556f},
    {136.f / 255.f, 0.120565f, 0.596422f, 0.543611f},
    {144.f / 255.f, 0.120638f, 0.625828f, 0.533488f},
    {152.f / 255.f, 0.132268f, 0.655014f, 0.519661f},
    {160.f / 255.f, 0.157851f, 0.683765f, 0.501686f},
    {168.f / 255.f, 0.196571f, 0.711827f, 0.479221f},
    {176.f / 255.f, 0.246070f, 0.738910f, 0.452024f},
    {184.f / 255.f, 0.304148f, 0.764704f, 0.419943f},
    {192.f / 255.f, 0.369214f, 0.788888f, 0.382914f},
    {200.f / 255.f, 0.440137f, 0.811138f, 0.340967f},
    {208.f / 255.f, 0.515992f, 0.831158f, 0.294279f},
    {216.f / 255.f, 0.595839f, 0.848717f, 0.243329f},
    {224.f / 255.f, 0.678489f, 0.863742f, 0.189503f},
    {232.f / 255.f, 0.762373f, 0.876424f, 0.137064f},
    {240.f / 255.f, 0.845561f, 0.887322f, 0.099702f},
    {248.f / 255.f, 0.926106f, 0.897330f, 0.104071f},
    {255.f / 255.f, 0.993248f, 0.906157f, 0.143936f},
};

// Magma control points: every 8th entry (and the last) of the 256-entry table `_magma_data` of
// the same source (van der Walt and Smith's colormaps.py, CC0), chosen as for viridis; linear
// interpolation between them stays within two 8-bit levels of the full table.
constexpr ControlPoint kMagma[] = {
    {0.f / 255.f, 0.001462f, 0.000466f, 0.013866f},
    {8.f / 255.f, 0.013708f, 0.011771f, 0.068667f},
    {16.f / 255.f, 0.039608f, 0.031090f, 0.133515f},
    {24.f / 255.f, 0.074257f, 0.052017f, 0.202660f},
    {32.f / 255.f, 0.113094f, 0.065492f, 0.276784f},
    {40.f / 255.f, 0.159018f, 0.068354f, 0.352688f},
    {48.f / 255.f, 0.211718f, 0.061992f, 0.418647f},
    {56.f / 255.f, 0.265447f, 0.060237f, 0.461840f},
    {64.f / 255.f, 0.316654f, 0.071690f, 0.485380f},
    {72.f / 255.f, 0.366012f, 0.090314f, 0.497960f},
    {80.f / 255.f, 0.414709f, 0.110431f, 0.504662f},
    {88.f / 255.f, 0.463508f, 0.129893f, 0.507652f},
    {96.f / 255.f, 0.512831f, 0.148179f, 0.507648f},
    {104.f / 255.f, 0.562866f, 0.165368f, 0.504692f},
    {112.f / 255.f, 0.613617f, 0.181811f, 0.498536f},
    {120.f / 255.f, 0.664915f, 0.198075f, 0.488836f},
    {128.f / 255.f, 0.716387f, 0.214982f, 0.475290f},
    {136.f / 255.f, 0.767398f, 0.233705f, 0.457755f},
    {144.f / 255.f, 0.816914f, 0.255895f, 0.436461f},
    {152.f / 255.f, 0.863320f, 0.283729f, 0.412403f},
    {160.f / 255.f, 0.904281f, 0.319610f, 0.388137f},
    {168.f / 255.f, 0.937221f, 0.364929f, 0.368567f},
    {176.f / 255.f, 0.960949f, 0.418323f, 0.359630f},
    {184.f / 255.f, 0.976690f, 0.476226f, 0.364466f},
    {192.f / 255.f, 0.986700f, 0.535582f, 0.382210f},
    {200.f / 255.f, 0.992785f, 0.594891f, 0.410283f},
    {208.f / 255.f, 0.996096f, 0.653659f, 0.446213f},
    {216.f / 255.f, 0.997325f, 0.711848f, 0.488154f},
    {224.f / 255.f, 0.996898f, 0.769591f, 0.534892f},
    {232.f / 255.f, 0.995131f, 0.827052f, 0.585701f},
    {240.f / 255.f, 0.992440f, 0.884330f, 0.640099f},
    {248.f / 255.f, 0.989434f, 0.941470f, 0.697519f},
    {255.f / 255.f, 0.987053f, 0.991438f, 0.749504f},
};

// Moreland's cool-warm diverging map: the 33 control points (u = k / 32) of the 8-bit table
// in K. Moreland, "Diverging Color Maps for Scientific Visualization", ISVC 2009, computed by
// interpolation in his Msh colour space from blue (59,76,192) through (221,221,221) to red
// (180,4,38). Between these points, 1/32 apart, the map is interpolated linearly in RGB, which
// is visually smooth (Moreland publishes this table for exactly that use).
constexpr ControlPoint cw(int k, int r, int g, int b)
{
    return {float(k) / 32.f, float(r) / 255.f, float(g) / 255.f, float(b) / 255.f};
}
constexpr ControlPoint kCoolWarm[] = {
    cw(0, 59, 76, 192),    cw(1, 68, 90, 204),    cw(2, 77, 104, 215),
    cw(3, 87, 117, 225),   cw(4, 98, 130, 234),   cw(5, 108, 142, 241),
    cw(6, 119, 154, 247),  cw(7, 130, 165, 251),  cw(8, 141, 176, 254),
    cw(9, 152, 185, 255),  cw(10, 163, 194, 255), cw(11, 174, 201, 253),
    cw(12, 184, 208, 249), cw(13, 194, 213, 244), cw(14, 204, 217, 238),
    cw(15, 213, 219, 230), cw(16, 221, 221, 221), cw(17, 229, 216, 209),
    cw(18, 236, 211, 197), cw(19, 241, 204, 185), cw(20, 245, 196, 173),
    cw(21, 247, 187, 160), cw(22, 247, 177, 148), cw(23, 247, 166, 135),
    cw(24, 244, 154, 123), cw(25, 241, 141, 111), cw(26, 236, 127, 99),
    cw(27, 229, 112, 88),  cw(28, 222, 96, 77),   cw(29, 213, 80, 66),
    cw(30, 203, 62, 56),   cw(31, 192, 40, 47),   cw(32, 180, 4, 38),
};

/// [0,1] -> 0..255, rounding to nearest, halves up: lround(clamp(v, 0, 1) * 255) without the
/// library call (x - trunc(x) is exact for x in [0, 255]); NaN -> 0.
inline uint8_t toByte(float v)
{
    const float x = std::clamp(v, 0.0f, 1.0f) * 255.0f;
    if (!(x >= 0.5f)) return 0;
    const int i = int(x);
    return uint8_t(i + int(x - float(i) >= 0.5f));
}

/// Piecewise-linear lookup in a table of control points with increasing u, u[0]=0, u[n-1]=1.
template <size_t N>
void lookup(const ControlPoint (&table)[N], float u, uint8_t out[3])
{
    // Clamp (callers handle NaN)
    if (u < 0.0f) u = 0.0f;
    if (u > 1.0f) u = 1.0f;

    // The first control point (from the second) whose position is >= u ends the segment, or
    // the last: found from a guess at evenly spaced points, then moved to it
    size_t hi = std::min(std::max(size_t(u * float(N - 1)), size_t(1)), N - 1);
    while (hi > 1 && table[hi - 1].u >= u) --hi;
    while (hi < N - 1 && table[hi].u < u) ++hi;
    const ControlPoint& a = table[hi - 1];
    const ControlPoint& b = table[hi];
    const float t = (b.u > a.u) ? std::clamp((u - a.u) / (b.u - a.u), 0.0f, 1.0f) : 0.0f;
    out[0] = toByte(a.r + t * (b.r - a.r));
    out[1] = toByte(a.g + t * (b.g - a.g));
    out[2] = toByte(a.b + t * (b.b - a.b));
}

/// Error state shared with libpng's callbacks. Owned by the caller of every function that
/// calls setjmp, so that nothing local to those functions is modified after setjmp.
struct PngState
{
    std::jmp_buf jmp;
    char message[256] = "unknown libpng error";
};

extern "C" void pngErrorFn(png_structp png, png_const_charp msg)
{
    auto* state = static_cast<PngState*>(png_get_error_ptr(png));
    std::snprintf(state->message, sizeof(state->message), "%s", msg ? msg : "libpng error");
    std::longjmp(state->jmp, 1);
}

extern "C" void pngWarningFn(png_structp, png_const_charp) {}

/// libpng write structures, destroyed on every path.
struct PngWriteHandles
{
    png_structp png = nullptr;
    png_infop info = nullptr;
    ~PngWriteHandles() { png_destroy_write_struct(&png, info ? &info : nullptr); }
};

/// libpng read structures, destroyed on every path.
struct PngReadHandles
{
    png_structp png = nullptr;
    png_infop info = nullptr;
    ~PngReadHandles() { png_destroy_read_struct(&png, info ? &info : nullptr, nullptr); }
};

/// Encode @a img to @a fp. Returns false (message in @a state) on a libpng error.
/// No object local to this function is modified after setjmp.
bool encodePng(FILE* fp, const Rgb8Image& img, png_bytep* rows, PngWriteHandles& h,
               PngState& state)
{
    if (setjmp(state.jmp)) return false;
    png_init_io(h.png, fp);
    png_set_IHDR(h.png, h.info, png_uint_32(img.width), png_uint_32(img.height), 8,
                 PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
                 PNG_FILTER_TYPE_DEFAULT);
    png_set_sRGB_gAMA_and_cHRM(h.png, h.info, PNG_sRGB_INTENT_PERCEPTUAL);
    // Fast rather than small: zlib level 1 and the SUB filter only (libpng's default tries all
    // five filters on every row at level 6, several times slower on colour-mapped pictures of
    // flat regions, for files about a third smaller)
    png_set_compression_level(h.png, 1);
    png_set_filter(h.png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
    png_write_info(h.png, h.info);
    png_write_image(h.png, rows);
    png_write_end(h.png, nullptr);
    return true;
}

/// Read the header and set up transformations to 8-bit RGB. Returns false on a libpng error.
bool decodePngHeader(FILE* fp, PngReadHandles& h, PngState& state, png_uint_32& width,
                     png_uint_32& height, size_t& rowBytes, bool& srgb)
{
    if (setjmp(state.jmp)) return false;
    png_init_io(h.png, fp);
    png_set_sig_bytes(h.png, 8);
    png_read_info(h.png, h.info);
    width = png_get_image_width(h.png, h.info);
    height = png_get_image_height(h.png, h.info);
    const int colorType = png_get_color_type(h.png, h.info);
    int intent = 0;
    srgb = png_get_sRGB(h.png, h.info, &intent) != 0;

    // Normalise every colour type to 8-bit RGB
    png_set_strip_16(h.png);
    png_set_strip_alpha(h.png);
    if (colorType == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(h.png);
    if (colorType == PNG_COLOR_TYPE_GRAY || colorType == PNG_COLOR_TYPE_GRAY_ALPHA) {
        png_set_expand_gray_1_2_4_to_8(h.png);
        png_set_gray_to_rgb(h.png);
    }
    png_set_interlace_handling(h.png);
    png_read_update_info(h.png, h.info);
    rowBytes = png_get_rowbytes(h.png, h.info);
    return true;
}

/// Read the pixel rows. Returns false on a libpng error.
bool decodePngRows(PngReadHandles& h, PngState& state, png_bytep* rows)
{
    if (setjmp(state.jmp)) return false;
    png_read_image(h.png, rows);
    png_read_end(h.png, nullptr);
    return true;
}

/// Closes a FILE on every path.
struct FileCloser
{
    FILE* fp = nullptr;
    ~FileCloser()
    {
        if (fp) std::fclose(fp);
    }
    /// Close now; returns an empty string on success, else the reason of the failure.
    std::string close()
    {
        errno = 0;
        const bool streamError = std::ferror(fp) != 0;
        const bool closeError = std::fclose(fp) != 0;
        fp = nullptr;
        if (!streamError && !closeError) return {};
        return errno != 0 ? std::string(std::strerror(errno)) : std::string("write error");
    }
};

} // namespace

ColorMap parseColorMap(const std::string& name, const std::string& option)
{
    for (ColorMap m : {ColorMap::Viridis, ColorMap::Magma, ColorMap::CoolWarm, ColorMap::Rainbow}) {
        if (name == colorMapName(m)) return m;
    }
    throw UsageError(option + " '" + name + "' is not a colour map: choose viridis, magma, " +
                     "coolwarm or rainbow");
}

const char* colorMapName(ColorMap map)
{
    switch (map) {
    case ColorMap::Viridis: return "viridis";
    case ColorMap::Magma: return "magma";
    case ColorMap::CoolWarm: return "coolwarm";
    case ColorMap::Rainbow: return "rainbow";
    }
    return "viridis";
}

bool isDivergingMap(ColorMap map) { return map == ColorMap::CoolWarm; }

float srgbEncode(float v)
{
    if (!(v > 0.0f)) return 0.0f; // also NaN
    if (v >= 1.0f) return 1.0f;
    return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

uint8_t srgbByte(float linear) { return toByte(srgbEncode(linear)); }

void colorMapLookup(ColorMap map, float u, uint8_t out[3])
{
    // NaN is black in every map
    if (std::isnan(u)) {
        out[0] = out[1] = out[2] = 0;
        return;
    }
    switch (map) {
    case ColorMap::Viridis: lookup(kViridis, u, out); return;
    case ColorMap::Magma: lookup(kMagma, u, out); return;
    case ColorMap::CoolWarm: lookup(kCoolWarm, u, out); return;
    case ColorMap::Rainbow: {
        // HSV with S = V = 1 and hue h = 240 (1 - u) degrees: the six 60-degree sectors of
        // the hexcone; from blue (u = 0) through cyan, green, yellow to red (u = 1)
        const float h = 4.0f * (1.0f - std::clamp(u, 0.0f, 1.0f)); // in sectors, [0, 4]
        const int sector = std::min(int(h), 3);
        const float f = h - float(sector);
        float r = 0, g = 0, b = 0;
        switch (sector) {
        case 0: r = 1; g = f; break;        // red -> yellow
        case 1: r = 1 - f; g = 1; break;    // yellow -> green
        case 2: g = 1; b = f; break;        // green -> cyan
        default: g = 1 - f; b = 1; break;   // cyan -> blue
        }
        out[0] = toByte(r);
        out[1] = toByte(g);
        out[2] = toByte(b);
        return;
    }
    }
}

Rgb8Image scalarPreview(const float* values, int width, int height, float lo, float hi,
                        ColorMap map)
{
    if (width < 0 || height < 0) throw std::invalid_argument("scalarPreview: negative size");
    Rgb8Image img;
    img.width = width;
    img.height = height;
    const size_t n = size_t(width) * size_t(height);
    img.rgb.assign(n * 3, 0);

    // A degenerate (or NaN) range maps every finite value to the middle colour
    const bool degenerate = !(hi > lo);
    const double range = double(hi) - double(lo);
    uint8_t middle[3];
    colorMapLookup(map, 0.5f, middle);

    for (size_t i = 0; i < n; ++i) {
        const float v = values[i];
        uint8_t* out = &img.rgb[3 * i];
        if (std::isnan(v)) continue; // black
        if (std::isinf(v)) {
            colorMapLookup(map, v > 0 ? 1.0f : 0.0f, out);
        } else if (degenerate) {
            std::copy(middle, middle + 3, out);
        } else {
            colorMapLookup(map, float((double(v) - double(lo)) / range), out);
        }
    }
    return img;
}

Rgb8Image colorPreview(const float* r, const float* g, const float* b, int width, int height)
{
    if (width < 0 || height < 0) throw std::invalid_argument("colorPreview: negative size");
    Rgb8Image img;
    img.width = width;
    img.height = height;
    const size_t n = size_t(width) * size_t(height);
    img.rgb.assign(n * 3, 0);
    for (size_t i = 0; i < n; ++i) {
        // A pixel with a NaN in any plane is black (NaN marks a pixel as invalid)
        if (std::isnan(r[i]) || std::isnan(g[i]) || std::isnan(b[i])) continue;
        img.rgb[3 * i + 0] = srgbByte(r[i]);
        img.rgb[3 * i + 1] = srgbByte(g[i]);
        img.rgb[3 * i + 2] = srgbByte(b[i]);
    }
    return img;
}

void writePng(const std::string& path, const Rgb8Image& img)
{
    if (img.width <= 0 || img.height <= 0 ||
        img.rgb.size() != size_t(img.width) * size_t(img.height) * 3) {
        throw OutputError("cannot write '" + path + "': the image is empty or its pixel buffer (" +
                          std::to_string(img.rgb.size()) + " bytes) does not match " +
                          std::to_string(img.width) + "x" + std::to_string(img.height) + " RGB");
    }

    // Row pointers (libpng takes non-const pointers but only reads them when writing)
    std::vector<png_bytep> rows(size_t(img.height));
    for (int y = 0; y < img.height; ++y) {
        rows[size_t(y)] = const_cast<png_bytep>(&img.rgb[size_t(y) * size_t(img.width) * 3]);
    }

    TempFile tmp(path);
    FileCloser file;
    file.fp = std::fopen(tmp.path().c_str(), "wb");
    if (!file.fp) {
        throw OutputError("cannot write '" + path + "': " + std::strerror(errno));
    }

    PngState state;
    PngWriteHandles handles;
    handles.png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &state, pngErrorFn, pngWarningFn);
    if (handles.png) handles.info = png_create_info_struct(handles.png);
    if (!handles.png || !handles.info) {
        throw OutputError("cannot write '" + path + "': out of memory in libpng");
    }
    if (!encodePng(file.fp, img, rows.data(), handles, state)) {
        throw OutputError("cannot write '" + path + "': " + state.message);
    }
    const std::string closeError = file.close();
    if (!closeError.empty()) throw OutputError("cannot write '" + path + "': " + closeError);
    tmp.commit();
}

Rgb8Image readPng(const std::string& path, bool* srgb)
{
    FileCloser file;
    file.fp = std::fopen(path.c_str(), "rb");
    if (!file.fp) throw InputError("cannot open '" + path + "': " + std::strerror(errno));

    // Signature
    png_byte sig[8];
    if (std::fread(sig, 1, 8, file.fp) != 8 || png_sig_cmp(sig, 0, 8) != 0) {
        throw InputError("'" + path + "' is not a PNG file");
    }

    PngState state;
    PngReadHandles handles;
    handles.png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &state, pngErrorFn, pngWarningFn);
    if (handles.png) handles.info = png_create_info_struct(handles.png);
    if (!handles.png || !handles.info) {
        throw InputError("cannot read '" + path + "': out of memory in libpng");
    }

    // Header, then the rows into a buffer allocated here (outside any setjmp frame)
    png_uint_32 width = 0, height = 0;
    size_t rowBytes = 0;
    bool hasSrgb = false;
    if (!decodePngHeader(file.fp, handles, state, width, height, rowBytes, hasSrgb)) {
        throw InputError("cannot read '" + path + "': " + state.message);
    }
    if (rowBytes != size_t(width) * 3) {
        throw InputError("cannot read '" + path + "': unsupported PNG pixel format");
    }
    Rgb8Image img;
    img.width = int(width);
    img.height = int(height);
    img.rgb.assign(size_t(height) * rowBytes, 0);
    std::vector<png_bytep> rows(height);
    for (png_uint_32 y = 0; y < height; ++y) rows[y] = &img.rgb[size_t(y) * rowBytes];
    if (!decodePngRows(handles, state, rows.data())) {
        throw InputError("cannot read '" + path + "': " + state.message);
    }
    if (srgb) *srgb = hasSrgb;
    return img;
}

} // namespace vdbc
