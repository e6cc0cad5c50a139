/// @file TestGlyphs.cpp
/// @brief The figures' text (drawText, textWidth: glyphs rendered once and kept) against
/// FreeType's rendering drawn here directly, glyph by glyph, with the figures' blend.
/// (Compiled on its own with FreeType's include path, as Figure.cpp is.)

#include <vdbc/io/Figure.h>

#include <ft2build.h>
#include FT_FREETYPE_H

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>
#include <vector>

namespace {

/// @a img white, @a w x @a h.
vdbc::Rgb8Image white(int w, int h)
{
    vdbc::Rgb8Image img;
    img.width = w;
    img.height = h;
    img.rgb.assign(size_t(w) * size_t(h) * 3, 255);
    return img;
}

} // namespace

// Twice each string (the second time from the kept glyphs), at sizes and with code points the
// other tests use and do not use, against each glyph loaded and rendered by FreeType here and
// blended by the figures' rule (p * (255 - a) + ink * a + 127) / 255, its pen moved by the
// glyph's advance; textWidth is the sum of the advances.
TEST(Glyphs, TextIsFreeTypesRenderingBlendedAtItsAdvances)
{
    const char* env = std::getenv("VDBC_FONT");
    const std::string path = env ? env : "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
    FT_Library lib = nullptr;
    ASSERT_EQ(FT_Init_FreeType(&lib), 0);
    FT_Face face = nullptr;
    ASSERT_EQ(FT_New_Face(lib, path.c_str(), 0, &face), 0) << path;
    const uint8_t ink[3] = {20, 40, 200};
    struct Case
    {
        std::string text;
        std::vector<uint32_t> codePoints;
        int px;
    };
    const std::vector<Case> cases = {
        {"range: 0.25 data", {'r', 'a', 'n', 'g', 'e', ':', ' ', '0', '.', '2', '5', ' ', 'd', 'a', 't', 'a'}, 13},
        {"\u03a9\u00b5\u00bc q|", {0x3a9, 0xb5, 0xbc, ' ', 'q', '|'}, 37},
    };
    for (const Case& c : cases) {
        vdbc::Rgb8Image ref = white(320, 60);
        FT_Set_Pixel_Sizes(face, 0, FT_UInt(c.px));
        int pen = 0;
        const int x = 5, y = 45;
        for (uint32_t cp : c.codePoints) {
            ASSERT_EQ(FT_Load_Char(face, cp, FT_LOAD_RENDER), 0);
            const FT_GlyphSlot g = face->glyph;
            const FT_Bitmap& bm = g->bitmap;
            for (unsigned r = 0; r < bm.rows; ++r) {
                for (unsigned col = 0; col < bm.width; ++col) {
                    const int py = y - g->bitmap_top + int(r), qx = x + pen + g->bitmap_left + int(col);
                    if (py < 0 || py >= ref.height || qx < 0 || qx >= ref.width) continue;
                    const unsigned a = bm.buffer[r * unsigned(bm.pitch) + col];
                    uint8_t* p = &ref.rgb[(size_t(py) * size_t(ref.width) + size_t(qx)) * 3];
                    for (int k = 0; k < 3; ++k) p[k] = uint8_t((p[k] * (255 - a) + ink[k] * a + 127) / 255);
                }
            }
            pen += int(g->advance.x >> 6);
        }
        for (int round = 0; round < 2; ++round) {
            vdbc::Rgb8Image img = white(320, 60);
            vdbc::drawText(img, x, y, c.text, c.px, ink);
            EXPECT_EQ(img.rgb, ref.rgb) << c.text << " round " << round;
            EXPECT_EQ(vdbc::textWidth(c.text, c.px), pen) << c.text;
        }
        EXPECT_NE(ref.rgb, white(320, 60).rgb) << c.text; // ink was drawn
    }
    FT_Done_Face(face);
    FT_Done_FreeType(lib);
}
