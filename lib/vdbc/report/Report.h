/// @file Report.h
/// @brief report.html: one self-contained page per run that a browser opens from the output
/// folder (no server, no network).
///
/// The page holds: the run (volumes and specs), the gate result, the statistics table (the
/// paper's Table 6.1: min, max, mean and count of every channel for A, B and B - A), the sheet
/// when one was written, every channel's preview (with its colour bar) and a viewer of A, B
/// and |B - A| whose hover readout shows every channel's A, B and B - A value at the pixel
/// under the mouse, and links to every output. Everything but the tables comes from
/// summary.json's text, so the page shows what the run recorded. The readout's data are the
/// written channels as float32 planes, each zlib-compressed (libdeflate) and base64-encoded,
/// decoded in the browser (DecompressionStream); B - A is computed there as
/// Math.fround(B - A), the same single rounding as diff.* (Metrics.cpp), and the channels the
/// EXR stores as half are shown rounded to half, so every value shown equals the EXR's. Images are linked beside the page
/// (preview/, sheet.png), not embedded.
#pragma once

#include "vdbc/core/Image.h"

#include <string>
#include <vector>

namespace vdbc {

struct ReportInput
{
    std::string summaryJson; ///< the text of summary.json
    /// Every channel the run wrote: "A.X", "B.X" (diff.X is recomputed in the page and may be
    /// absent), "vec.*"
    const Image* image = nullptr;
    std::string outDir;      ///< the output folder: the page links files relative to it
    /// Side channels ("R", "A", ...) the EXR stores as HALF: the readout shows their A and B
    /// values rounded to half as the EXR does (to nearest, ties to even); B - A stays the
    /// float difference of the floats, as diff.* is written. Empty: every channel float.
    std::vector<std::string> halfChannels;
    /// Compression effort 1..12 (libdeflate); 1 is about 4x faster than 6 and the planes of
    /// metrics (NaN or 0 off the volume) still shrink to a few percent.
    int level = 1;
    int threads = 0;         ///< compression tasks (0: all)
};

/// The page's text. @throw InputError when @a in.summaryJson is not JSON.
std::string reportHtml(const ReportInput& in);

/// Write reportHtml() to @a path (through a TempFile). @throw OutputError.
void writeReport(const std::string& path, const ReportInput& in);

} // namespace vdbc
