// A 5x7 pixel font (capitals, digits, a few signs) for labels on the images
// svi draws itself (the bench charts, the gallery's contact sheets), so that
// no font library is needed for a few words.
#pragma once

#include <cstdint>
#include <string_view>

namespace svi::render {

/// The glyph of `c` (letters case-folded) as 7 rows, bit 4 the leftmost of
/// the 5 columns; null for characters without one (space among them).
const uint8_t* glyph5x7(char c);

/// Calls plot(x, y) for every lit pixel of `text` drawn at (x0, y0), each
/// font pixel `scale` pixels square; glyphs advance 6 * scale pixels.
template <class Plot>
void drawText5x7(std::string_view text, int x0, int y0, int scale, Plot&& plot) {
    for (size_t k = 0; k < text.size(); ++k) {
        const uint8_t* rows = glyph5x7(text[k]);
        if (!rows) continue;
        for (int r = 0; r < 7; ++r)
            for (int c = 0; c < 5; ++c)
                if (rows[r] & (16 >> c))
                    for (int dy = 0; dy < scale; ++dy)
                        for (int dx = 0; dx < scale; ++dx)
                            plot(x0 + (int(k) * 6 + c) * scale + dx, y0 + r * scale + dy);
    }
}

inline int textWidth5x7(std::string_view text, int scale) { return int(text.size()) * 6 * scale; }

}  // namespace svi::render
