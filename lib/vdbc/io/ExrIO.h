/// @file ExrIO.h
/// @brief Multi-channel EXR output and input (OpenEXR 3's C++ library).
///
/// Every channel of the Image keeps its full name ("A.R", "diff.tau0.volDist", ...), so
/// OpenImageIO and Nuke group them into one layer per prefix. Scanline, ZIP compression (or
/// none: ExrCompression), data window = display window = [0,w-1]x[0,h-1], typed header
/// attributes (vdbc settings, resolved specs, thresholds).
#pragma once

#include "vdbc/core/Image.h"

#include <Imath/ImathMatrix.h>

#include <set>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace vdbc {

using StringAttributes = std::vector<std::pair<std::string, std::string>>;

/// How writeExrFile() stores the pixels. Either way every reader decodes the same floats.
///   - Zip: ZIP_COMPRESSION, blocks of 16 scanlines deflated by OpenEXR (the default; a
///     mostly empty metric image shrinks to a few percent of its size).
///   - None: NO_COMPRESSION, one scanline per chunk, the floats as they are. Several times
///     faster to write (a 1024^2 RGBA image is 16 MiB either way in memory), for runs whose
///     file is read once and deleted (as vdb_render's `-compression none`).
enum class ExrCompression { Zip, None };

/// A typed header attribute: a string, an int, a float or an Imath 4x4 float matrix (as
/// OpenEXR's StringAttribute, IntAttribute, FloatAttribute, M44fAttribute).
struct ExrAttribute
{
    std::string name;
    std::variant<std::string, int, float, Imath::M44f> value;
};

/// How writeExrFile() writes an Image.
struct ExrOptions
{
    ExrCompression compression = ExrCompression::Zip;
    std::set<std::string> halfChannels; ///< stored as HALF (rounded to nearest); others FLOAT
    int threads = 1;                    ///< OpenEXR's worker threads (0: one per core)
    /// Written in this order after OpenEXR's required ones; names must be unique and not a
    /// required attribute's ("channels", "compression", ...) nor "type" or "name". The
    /// standard optional ones ("software", "comments", "worldToCamera", "worldToNDC") are
    /// given here with their standard types.
    std::vector<ExrAttribute> attributes;
};

/// Write the channels of @a image and then @a extra with OpenEXR's own writer
/// (Imf::OutputFile; ZIP blocks of 16 scanlines or none), atomically (TempFile), each channel
/// HALF or FLOAT as @a options say, data window = display window = [0,w-1]x[0,h-1]. The same
/// input gives byte-identical files.
/// @throw OutputError naming the file (also for an attribute name used twice or reserved by
/// OpenEXR: a standard attribute such as "compression", or the part attributes "type" and
/// "name"); nothing is left behind and an earlier file at @a path is kept.
/// @throw std::invalid_argument if the Image is empty, a channel (or an @a extra one) has the
/// wrong number of values or two channels share a name (a programming error; nothing is
/// written).
void writeExrFile(const std::string& path, const Image& image, const ExrOptions& options,
                  const std::vector<Channel>& extra = {});

/// Which channels of compare.exr / render.exr are stored as HALF by default: among @a names,
/// the colour channels (last component R, G, B or A) of the top level and of the layers "A"
/// and "B"; every metric and every diff.* channel stays FLOAT.
std::set<std::string> defaultHalfChannels(const std::vector<std::string>& names);

/// The top-level R, G, B, A of compare.exr / render.exr: copies of "<side>.R" ... "<side>.A"
/// (the candidate side: B for compare, A for render), so that any viewer shows that side's
/// colour image by default.
/// @throw std::invalid_argument if @a side's colour channels are missing.
std::vector<Channel> topLevelRgba(const Image& image, const std::string& side);

/// The names of @a image's channels and then of @a extra's.
std::vector<std::string> channelNames(const Image& image, const std::vector<Channel>& extra = {});

/// Read every channel as float (channels sorted by name, as EXR stores them). Pixel (0,0) is
/// the data window's minimum corner. @a attributes receives the string attributes in name
/// order, but for OpenEXR's part attributes "type" and "name".
/// @throw InputError naming the file.
Image readExr(const std::string& path, StringAttributes* attributes = nullptr);

} // namespace vdbc
