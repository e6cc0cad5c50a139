/// @file ResultFiles.h
/// @brief The files people open, from one run's channels: compare.exr / render.exr (layout,
/// half colour, typed and standard attributes), metrics.vdb's grids of the volume, and the
/// pictures in preview/ (colour bars, sheet, height fields, histograms, scatter). docs/OUTPUTS.md
/// describes each file and how to open it.
#pragma once

#include "vdbc/core/Image.h"
#include "vdbc/io/ExrIO.h"
#include "vdbc/io/Figure.h"
#include "vdbc/io/GridIO.h"
#include "vdbc/render/Render.h"
#include "vdbc/scene/Camera.h"

#include <openvdb/openvdb.h>

#include <string>
#include <utility>
#include <vector>

namespace vdbc {

/// The user's choices for the outputs (the CLI's --exr-float, --vdb-images, --colormap,
/// --preview-range, --sheet, --height-field, --scatter).
struct OutputSettings
{
    bool exrFloat = false;   ///< colour channels as FLOAT too (default HALF)
    bool vdbImages = false;  ///< metrics.vdb also holds every 2D metric image as a grid
    ColorMap colormap = ColorMap::Viridis; ///< for unsigned metrics; differences: cool-warm
    /// NAME -> [lo, hi] for the pictures of channel NAME: a side channel's name without the
    /// side ("tau0.volDist": A's and B's pictures) or a difference's ("diff.tau0.volDist")
    std::vector<std::pair<std::string, std::pair<double, double>>> previewRanges;
    std::vector<std::string> sheet;        ///< side channel names for sheet.png; empty: none
    std::vector<std::string> heightFields; ///< side channel names drawn as height fields
    std::string scatter;    ///< side channel of the A-vs-B scatter; empty: tau0.volDist if any
    bool plots = true;      ///< histograms of every diff channel and the scatter (compare)
    std::string commandLine; ///< the EXR's "comments" attribute
};

/// "NAME=LO,HI" -> (NAME, (LO, HI)). @throw UsageError naming --preview-range, the value and
/// the form, for a missing '=' or ',', numbers that do not parse, or LO >= HI.
std::pair<std::string, std::pair<double, double>> parsePreviewRange(const std::string& text);

/// compare.exr / render.exr: every channel of @a all, plus top-level R, G, B, A copied from
/// the candidate side (B for compare, A for render); colour channels HALF unless
/// settings.exrFloat, metrics and differences FLOAT. Attributes: "software" (vdb_compare and
/// its version), "comments" (the command line, if any), "worldToCamera" and "worldToNDC"
/// (CameraMatrices.h), then @a attrs, typed: the thresholds, opacity unit, stop opacity and
/// vector stop as float, the value range as the floats vdbc.rangeLo and vdbc.rangeHi, the
/// image size as the ints vdbc.width and vdbc.height, the rest as strings.
void writeResultExr(const std::string& path, const Image& all, bool compare, const Camera& camera,
                    const StringAttributes& attrs, const OutputSettings& settings, int threads,
                    ExrCompression compression);

/// metrics.vdb's grids: for each side and threshold the hit grid (lazyHitGrid), and for
/// compare the difference of hits (lazyHitDiffGrid); with settings.vdbImages also every 2D
/// channel of @a all (lazyImageGrid; active where that side's ray met the volume, diff
/// where either did, vec.* where the metric is defined). The grids refer to @a all and the
/// sides: they must outlive the write.
openvdb::GridPtrVec resultGrids(const Image& all, const SideResult& a, const SideResult* b,
                                const std::vector<double>& thresholds,
                                const OutputSettings& settings);

/// Everything the pictures are drawn from.
struct PictureInputs
{
    const Image* all = nullptr;            ///< A.*, B.*, diff.* (and vec.*)
    bool compare = true;
    std::vector<std::string> names;        ///< side channel names ("R", "tau0.volDist", ...)
    const std::vector<uint8_t>* maskA = nullptr; ///< 1 where A's ray met the volume
    const std::vector<uint8_t>* maskB = nullptr;
    std::string labelA = "A", labelB = "B"; ///< titles ("A: regular:step=0.5")
};

/// Write preview/*.png into @a dir and return the paths written, in order:
///   A.png, B.png: the colour images, sRGB-encoded, as they are (no border);
///   diff.luminance.png: signed Rec. 709 luminance difference with its colour bar;
///   diff.signedRGB.png: the paper's signed RGB difference with its scale;
///   A.X.png, B.X.png, diff.X.png for every channel X but R, G, B: a panel (withColorBar)
///     whose picture shows the channel 1:1, sides over one shared range (min..max of both,
///     or --preview-range), differences over a symmetric robust range; hatched where the
///     ray met the volume but the value is undefined (threshold not reached), black where
///     it missed;
///   hist.diff.X.png for every difference X and scatter.X.png (compare, settings.plots);
///   heightfield.{A,B}.X.png for settings.heightFields; sheet.png for settings.sheet.
/// @throw UsageError for a --sheet / --height-field / --scatter / --preview-range name that
/// is not a channel of the run (naming the option and the channels there are).
std::vector<std::string> writePictures(const std::string& dir, const PictureInputs& in,
                                       const OutputSettings& settings);

/// Refuse a --sheet / --height-field / --scatter / --preview-range name that is not one of
/// @a names (the run's side channels), naming the option and the channels there are.
/// @throw UsageError
void checkPictureNames(const std::vector<std::string>& names, const OutputSettings& settings);

/// The states of a channel's pixels: NoVolume where @a mask is 0 (null: none), NotReached
/// where the value is NaN, else Value.
std::vector<PixelState> pixelStates(const Channel& channel, const std::vector<uint8_t>* mask);

} // namespace vdbc
