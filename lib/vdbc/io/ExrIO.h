/// @file ExrIO.h
/// @brief Multi-channel float EXR output (OpenEXR 3's Core library, ZIP blocks deflated by
/// libdeflate), and a reader for tests and tools (OpenEXR's C++ library).
///
/// Every channel of the Image becomes a FLOAT channel with its full name ("A.R", "diff.tau0.
/// volDist", ...), so OpenImageIO and Nuke group them into one layer per prefix. ZIP
/// compression (or none: ExrCompression), scanline, data window = display window =
/// [0,w-1]x[0,h-1]. String attributes are written into the header (vdbc settings, resolved
/// specs, thresholds). The blocks are encoded as OpenEXR's own ZIP compressor lays them out,
/// and any EXR reader decodes them; the DEFLATE
/// streams are libdeflate's (level 6) rather than zlib's, so the compressed bytes differ from
/// OpenEXR's writer's, not the pixels (README, "Dependencies").
#pragma once

#include "vdbc/core/Image.h"

#include <string>
#include <utility>
#include <vector>

namespace vdbc {

using StringAttributes = std::vector<std::pair<std::string, std::string>>;

/// How writeExr() stores the pixels. Either way every reader decodes the same floats.
///   - Zip: ZIP_COMPRESSION, blocks of 16 scanlines deflated on the TBB workers (the default;
///     a mostly empty metric image shrinks to a few percent of its size).
///   - None: NO_COMPRESSION, one scanline per chunk, the floats as they are. Several times
///     faster to write (a 1024^2 RGBA image is 16 MiB either way in memory), for runs whose
///     file is read once and deleted (as vdb_render's `-compression none`).
enum class ExrCompression { Zip, None };

/// Write atomically (TempFile). The same Image and attributes give byte-identical files (no
/// time, host or thread-dependent content). @a threads encode blocks of 16 scanlines in
/// parallel (0: one per hardware thread, 1: in the calling thread) on TBB's workers, as far as
/// the caller's TBB limits allow; the blocks are written in order, so the bytes do not depend
/// on it.
/// @throw OutputError naming the file (also for an attribute name used twice or reserved by
/// OpenEXR: a standard attribute such as "compression", or the part attributes "type" and
/// "name").
/// @throw std::invalid_argument if the Image is empty, a channel has the wrong number of
/// values or two channels share a name (a programming error; nothing is written).
void writeExr(const std::string& path, const Image& image, const StringAttributes& attributes,
              int threads = 1, ExrCompression compression = ExrCompression::Zip);

/// Read every channel as float (channels sorted by name, as EXR stores them). Pixel (0,0) is
/// the data window's minimum corner. @a attributes receives the string attributes in name
/// order, but for OpenEXR's part attributes "type" (which writeExr's OpenEXR Core writer
/// adds: "scanlineimage") and "name".
/// @throw InputError naming the file.
Image readExr(const std::string& path, StringAttributes* attributes = nullptr);

} // namespace vdbc
