/// @file LoaderSupport.h
/// @brief What the per-format volume readers share (internal to io/): file and header
/// helpers, the DenseSource every array format is parsed into, loadDense(), and the readers.
///
/// Each array format (raw, NRRD, MetaImage) only parses its options or header into a
/// DenseSource: where the samples are, their layout and encoding. loadDense() then checks the
/// sizes before allocating anything, reads the samples in one go as their on-disk type
/// (decompressing and byte-swapping if needed) and converts them to float while
/// tools::copyFromDense fills the grid's leaves (no float copy of the whole array is made).
#pragma once

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/InputChecks.h"
#include "vdbc/core/Text.h"
#include "vdbc/io/VolumeLoader.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <cerrno>
#include <fstream>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace vdbc {
namespace loader {

/// The raw sample types as --raw-type spells them, for messages
inline constexpr const char* kRawTypes = "u8 i8 u16 i16 u32 i32 f32 f64";

// ------------------------------------------------------------------------------------------------
// Small text and file helpers

/// Parse exactly three numbers from @a items.
inline bool parseTriple(const std::vector<std::string>& items, std::array<double, 3>& out)
{
    if (items.size() != 3) return false;
    for (int i = 0; i < 3; ++i) {
        if (!parseDouble(items[i], out[i])) return false;
    }
    return true;
}

/// "X<sep>Y<sep>Z"
inline std::string joinDims(const std::array<int64_t, 3>& d, const char* sep)
{
    return std::to_string(d[0]) + sep + std::to_string(d[1]) + sep + std::to_string(d[2]);
}

/// The size of @a path in bytes; @throw InputError if it cannot be read.
uint64_t fileSize(const std::string& path);

/// Read @a count bytes of @a path from byte @a offset into @a dst in one go; @throw InputError
/// if the file is shorter or unreadable.
void readInto(const std::string& path, uint64_t offset, uint64_t count, unsigned char* dst);

/// readInto() into a new buffer.
std::vector<unsigned char> readBytes(const std::string& path, uint64_t offset, uint64_t count);

/// A data-file name given in the header @a headerPath: absolute as given, relative to the
/// header's folder otherwise.
std::string siblingPath(const std::string& headerPath, const std::string& name);

/// Default LoadOptions::maxVoxels: half of physical memory at 8 bytes a voxel.
uint64_t defaultMaxVoxels();

// ------------------------------------------------------------------------------------------------
// Values and dense arrays

/// What a scan of values found: range of the finite values, non-finite count, and whether any
/// value differs from the background.
struct ValueScan
{
    uint64_t nonFinite = 0;
    float lo = std::numeric_limits<float>::infinity();
    float hi = -std::numeric_limits<float>::infinity();
    bool anyNonBackground = false;

    void add(float v, float background)
    {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
        if (v != background) anyNonBackground = true;
    }
    void join(const ValueScan& o)
    {
        nonFinite += o.nonFinite;
        lo = std::min(lo, o.lo);
        hi = std::max(hi, o.hi);
        anyNonBackground = anyNonBackground || o.anyNonBackground;
    }
};

inline std::string nonFiniteMessage(const std::string& what, uint64_t count)
{
    return what + " has " + std::to_string(count) + " non-finite (NaN or Inf) voxel" +
           (count == 1 ? "" : "s") + "; give --nan zero to replace them with 0";
}

enum class Compression { None, Gzip, Zlib };

/// Where a dense array's samples are and how they are stored. Filled by the raw, NRRD and
/// MetaImage front ends, read by loadDense().
struct DenseSource
{
    std::string path;       ///< the file the user named (messages, Volume::path)
    std::string format;     ///< "raw", "nrrd" or "mhd"
    std::string dataPath;   ///< file holding the samples (== path when they are attached)
    std::string dataRole;   ///< why dataPath is read, for messages ("" when it is path)
    std::string layoutText; ///< how the layout was given, for messages
    RawLayout layout;       ///< dims, type, byte order, spacing; offset = bytes skipped after
                            ///< lineSkip (in the decompressed data when compressed)
    std::array<double, 3> origin{0.0, 0.0, 0.0};
    uint64_t start = 0;     ///< where the data section begins in dataPath
    uint64_t lineSkip = 0;  ///< text lines skipped from start before the data (NRRD line skip)
    bool dataAtEnd = false; ///< the samples are the file's last bytes (byte skip -1, HeaderSize -1)
    Compression compression = Compression::None;
};

/// Check the dims and return the voxel count; @throw InputError before anything is allocated if

/// The one decoding path of raw, NRRD and MetaImage: sizes and memory checked before
/// allocating, one read, optional line skip and inflate, byte order, then the float grid.
Volume loadDense(const DenseSource& src, const LoadOptions& options);

// ------------------------------------------------------------------------------------------------
// Text headers (NRRD, MetaImage)

/// One line of a text header, kept for messages.
struct HeaderLine
{
    int number = 0;
    std::string text;
};

[[noreturn]] inline void headerError(const std::string& path, const HeaderLine& line, const std::string& why)
{
    throw InputError(quote(path) + " line " + std::to_string(line.number) + ": " +
                     quote(escapeForMessage(line.text)) + " " + why);
}

/// Reads the text header at the start of a file one line at a time, so that attached binary
/// data is never read as text.
class HeaderReader
{
public:
    explicit HeaderReader(const std::string& path) : mPath(path), mStream(path, std::ios::binary)
    {
        if (!mStream) throw InputError("cannot open " + quote(path) + ": " + std::strerror(errno));
    }

    /// The next line without its line ending; false at the end of the file.
    bool next(HeaderLine& line)
    {
        std::string text;
        bool any = false;
        for (int c; (c = mStream.get()) != EOF;) {
            ++mOffset;
            any = true;
            if (c == '\n') break;
            text.push_back(static_cast<char>(c));
            if (text.size() > kMaxLine) {
                throw InputError(quote(mPath) + " line " + std::to_string(mLineNumber + 1) +
                                 " is longer than " + std::to_string(kMaxLine) +
                                 " bytes: not a text header");
            }
        }
        if (!any) return false;
        if (!text.empty() && text.back() == '\r') text.pop_back();
        line.number = ++mLineNumber;
        line.text = std::move(text);
        return true;
    }

    /// Bytes consumed so far: where the line after the last one returned begins.
    uint64_t offset() const { return mOffset; }

private:
    static constexpr size_t kMaxLine = 1 << 16;
    std::string mPath;
    std::ifstream mStream;
    uint64_t mOffset = 0;
    int mLineNumber = 0;
};

/// The fields of a header by canonical key, each with the line it came from.
class HeaderFields
{
public:
    explicit HeaderFields(std::string path) : mPath(std::move(path)) {}

    void add(const std::string& key, const std::string& value, const HeaderLine& line)
    {
        const auto it = mFields.find(key);
        if (it != mFields.end()) {
            headerError(mPath, line, "repeats the field of line " + std::to_string(it->second.line.number));
        }
        mFields[key] = Field{value, line};
    }

    bool has(const std::string& key) const { return mFields.count(key) != 0; }
    const std::string& value(const std::string& key) const { return mFields.at(key).value; }
    const HeaderLine& line(const std::string& key) const { return mFields.at(key).line; }

    /// @throw InputError naming every key in @a required that is missing (shown as @a names).
    void require(const std::vector<std::pair<std::string, std::string>>& required) const
    {
        std::vector<std::string> missing;
        for (const auto& [key, name] : required) {
            if (!has(key)) missing.push_back(name);
        }
        if (!missing.empty()) {
            throw InputError(quote(mPath) + " lacks the required field" + (missing.size() > 1 ? "s " : " ") +
                             join(missing, ", "));
        }
    }

    [[noreturn]] void fail(const std::string& key, const std::string& why) const
    {
        headerError(mPath, line(key), why);
    }

private:
    struct Field
    {
        std::string value;
        HeaderLine line;
    };
    std::string mPath;
    std::map<std::string, Field> mFields;
};

/// checkVoxelGeometry() of a header's spacing and origin, the message naming the line of
/// @a key.
inline void geometryFail(const HeaderFields& fields, const std::string& key,
                  const std::array<double, 3>& spacing, const std::array<double, 3>& origin)
{
    const std::string problem = voxelGeometryProblem(spacing, origin);
    if (!problem.empty()) fields.fail(key, "has a " + problem);
}

// ------------------------------------------------------------------------------------------------
// The readers, one file each; loadVolume() (VolumeLoader.cpp) picks one by the extension

Volume loadNrrd(const std::string& path, const LoadOptions& options);       // NrrdLoader.cpp
Volume loadMetaImage(const std::string& path, const LoadOptions& options);  // MetaImageLoader.cpp
Volume loadRaw(const std::string& path, const LoadOptions& options);        // RawLoader.cpp
Volume loadVdb(const std::string& path, const LoadOptions& options);        // VdbLoader.cpp

} // namespace loader
} // namespace vdbc
