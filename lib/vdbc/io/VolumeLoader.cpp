/// @file VolumeLoader.cpp
/// @brief loadVolume() and volumeFromDense(): OpenVDB files, headerless raw arrays, NRRD and
/// MetaImage.
///
/// Every array format ends in one place. The raw, NRRD and MetaImage front ends only parse their
/// options or header into a DenseSource (where the samples are, their layout and encoding);
/// loadDense() then checks the sizes before allocating anything, reads the samples in one go as
/// their on-disk type (decompressing and byte-swapping if needed) and hands them to
/// denseToVolume(), the core of volumeFromDense(), which converts them to float while
/// tools::copyFromDense fills the grid's leaves (no float copy of the whole array is made).

#include "vdbc/io/VolumeLoader.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/InputChecks.h"
#include "vdbc/core/MemoryBudget.h"
#include "vdbc/core/Text.h"
#include "vdbc/io/VdbStructure.h"

#include <openvdb/io/Compression.h>
#include <openvdb/io/DelayedLoadMetadata.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/io/io.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tree/LeafManager.h>

#include <boost/iostreams/device/array.hpp>
#include <boost/iostreams/stream_buffer.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <vector>

#ifdef __SSE2__
#include <emmintrin.h>
#endif
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

namespace vdbc {

namespace {

namespace fs = std::filesystem;

// ------------------------------------------------------------------------------------------------
// Small text helpers

/// @a s in single quotes, the way every message names files and values.
std::string q(const std::string& s) { return "'" + s + "'"; }

/// Whitespace-separated words of @a s.
std::vector<std::string> words(const std::string& s)
{
    std::istringstream is(s);
    std::vector<std::string> out;
    for (std::string w; is >> w;) out.push_back(w);
    return out;
}

/// Parse all of @a s as an integer; false if anything else is there.
bool parseInt(const std::string& s, int64_t& out)
{
    if (s.empty()) return false;
    errno = 0;
    char* end = nullptr;
    const long long v = std::strtoll(s.c_str(), &end, 10);
    if (errno != 0 || end != s.c_str() + s.size()) return false;
    out = v;
    return true;
}

/// Parse all of @a s as a floating-point number ("nan" and "inf" included).
bool parseDouble(const std::string& s, double& out)
{
    if (s.empty()) return false;
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (errno == ERANGE || end != s.c_str() + s.size()) return false;
    out = v;
    return true;
}

/// Parse exactly three numbers from @a items.
bool parseTriple(const std::vector<std::string>& items, std::array<double, 3>& out)
{
    if (items.size() != 3) return false;
    for (int i = 0; i < 3; ++i) {
        if (!parseDouble(items[i], out[i])) return false;
    }
    return true;
}

std::string joinDims(const std::array<int64_t, 3>& d, const char* sep)
{
    return std::to_string(d[0]) + sep + std::to_string(d[1]) + sep + std::to_string(d[2]);
}

// ------------------------------------------------------------------------------------------------
// Files

/// Throw InputError unless @a path is a regular file this process can open for reading
/// (checkRegularFile: FIFOs, devices and folders are refused, symlink loops named as such).
/// @a role, if not empty, says why the file is needed ("the data file named by 'x.nhdr'").
void checkReadable(const std::string& path, const std::string& role = std::string())
{
    checkRegularFile(path, role);
}

uint64_t fileSize(const std::string& path)
{
    std::error_code ec;
    const auto size = fs::file_size(path, ec);
    if (ec) throw InputError("cannot read the size of " + q(path) + ": " + ec.message());
    return static_cast<uint64_t>(size);
}

/// Read @a count bytes of @a path from byte @a offset into @a dst in one go.
void readInto(const std::string& path, uint64_t offset, uint64_t count, unsigned char* dst)
{
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) throw InputError("cannot open " + q(path) + ": " + std::strerror(errno));
    const bool ok = ::fseeko(f, static_cast<off_t>(offset), SEEK_SET) == 0 &&
                    std::fread(dst, 1, count, f) == count;
    const int err = errno;
    std::fclose(f);
    if (!ok) {
        throw InputError("cannot read " + std::to_string(count) + " bytes at offset " +
                         std::to_string(offset) + " of " + q(path) + ": " +
                         (err ? std::strerror(err) : "the file is shorter"));
    }
}

std::vector<unsigned char> readBytes(const std::string& path, uint64_t offset, uint64_t count)
{
    std::vector<unsigned char> bytes(count);
    readInto(path, offset, count, bytes.data());
    return bytes;
}

/// The directory a relative data-file name in the header @a headerPath is relative to.
std::string siblingPath(const std::string& headerPath, const std::string& name)
{
    const fs::path p(name);
    if (p.is_absolute()) return name;
    return (fs::path(headerPath).parent_path() / p).string();
}

/// Default LoadOptions::maxVoxels: half of physical memory at 8 bytes a voxel.
uint64_t defaultMaxVoxels()
{
    const long pages = ::sysconf(_SC_PHYS_PAGES);
    const long pageSize = ::sysconf(_SC_PAGE_SIZE);
    if (pages <= 0 || pageSize <= 0) return uint64_t(1) << 31; // unknown: 2^31 voxels (16 GiB)
    return uint64_t(pages) * uint64_t(pageSize) / 2 / 8;
}

// ------------------------------------------------------------------------------------------------
// Dense arrays -> Volume, shared by volumeFromDense() and the raw, NRRD and MetaImage readers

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

std::string nonFiniteMessage(const std::string& what, uint64_t count)
{
    return what + " has " + std::to_string(count) + " non-finite (NaN or Inf) voxel" +
           (count == 1 ? "" : "s") + "; give --nan zero to replace them with 0";
}

/// The core of volumeFromDense() for samples of any type T (the on-disk type, so that no float
/// copy of the array is ever made: copyFromDense converts each value as it fills the leaves).
/// Values are judged as floats: a double beyond the float range counts as non-finite. If
/// @a writable, non-finite values are replaced in @a values itself, else in a copy.
template<typename T>
Volume denseToVolume(T* values, bool writable, const std::array<int64_t, 3>& dims,
                     const std::array<double, 3>& spacing, const std::array<double, 3>& origin,
                     NanPolicy nan, const std::string& path, const std::string& format,
                     const std::string& sourceType)
{
    openvdb::initialize();
    for (int i = 0; i < 3; ++i) {
        if (dims[i] < 1 || dims[i] > int64_t(INT32_MAX)) {
            throw InputError(q(path) + ": dims " + joinDims(dims, ",") + " are not all in 1 .. 2147483647");
        }
        if (!(spacing[i] > 0.0) || !std::isfinite(spacing[i]) || !std::isfinite(origin[i])) {
            throw InputError(q(path) + ": spacing must be positive and finite and the origin finite");
        }
    }
    checkVoxelGeometry(q(path), "the voxel size and origin", spacing, origin);
    // OpenVDB's scale maps refuse a determinant below 3e-15 (ArithmeticError, which would
    // surface as an internal error): micrometre voxels given in metres, for instance
    const double det = spacing[0] * spacing[1] * spacing[2];
    if (!(det >= 3.0 * openvdb::math::Tolerance<double>::value())) {
        std::ostringstream s;
        s << q(path) << ": voxel size " << spacing[0] << " x " << spacing[1] << " x "
          << spacing[2] << " is too small for OpenVDB's transforms (the product of the three "
          << "spacings must be at least 3e-15); give the spacing in a smaller unit (e.g. "
          << "micrometres instead of metres)";
        throw InputError(s.str());
    }
    const size_t count = size_t(dims[0]) * size_t(dims[1]) * size_t(dims[2]);

    // One parallel pass: non-finite count, range of the finite values, any non-zero value.
    ValueScan scan = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, count, size_t(1) << 16), ValueScan(),
        [&](const tbb::blocked_range<size_t>& r, ValueScan s) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                const float v = static_cast<float>(values[i]);
                if (std::isfinite(v)) s.add(v, 0.0f);
                else ++s.nonFinite;
            }
            return s;
        },
        [](ValueScan a, const ValueScan& b) { a.join(b); return a; });

    // Non-finite values: refuse, or replace by 0.
    std::vector<T> copy;
    if (scan.nonFinite > 0) {
        if (nan == NanPolicy::Error) throw InputError(nonFiniteMessage(q(path), scan.nonFinite));
        if (!writable) {
            copy.assign(values, values + count);
            values = copy.data();
        }
        for (size_t i = 0; i < count; ++i) {
            if (!std::isfinite(static_cast<float>(values[i]))) values[i] = T(0);
        }
        scan.add(0.0f, 0.0f);
    }
    if (!scan.anyNonBackground) {
        throw InputError(q(path) + " has no non-background voxels (every voxel is 0)");
    }

    // Dense x-fastest array -> sparse float grid. In tools/Dense.h LayoutXYZ's offset is
    // x + y*dimX + z*dimX*dimY, i.e. x fastest as in our C-order array[z][y][x] (LayoutZYX is
    // z fastest). Tolerance 0: exactly the zero voxels stay inactive background.
    const openvdb::CoordBBox bbox(openvdb::Coord(0, 0, 0),
                                  openvdb::Coord(int(dims[0] - 1), int(dims[1] - 1), int(dims[2] - 1)));
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    openvdb::tools::Dense<T, openvdb::tools::LayoutXYZ> dense(bbox, values);
    openvdb::tools::copyFromDense(dense, *grid, 0.0f);

    // index -> world: scale by the spacing, then move voxel (0,0,0) to the origin.
    openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(1.0);
    xform->preScale(openvdb::Vec3d(spacing[0], spacing[1], spacing[2]));
    xform->postTranslate(openvdb::Vec3d(origin[0], origin[1], origin[2]));
    grid->setTransform(xform);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);

    Volume vol;
    vol.grid = grid;
    vol.isBBox = bbox;
    vol.path = path;
    vol.format = format;
    vol.sourceType = sourceType;
    vol.minValue = scan.lo;
    vol.maxValue = scan.hi;
    vol.nonFiniteCount = scan.nonFinite;
    return vol;
}

bool hostIsLittleEndian()
{
    const uint16_t one = 1;
    unsigned char first = 0;
    std::memcpy(&first, &one, 1);
    return first == 1;
}

/// Reverse the bytes of each of the @a count @a size-byte samples at @a p.
void swapBytes(unsigned char* p, size_t count, size_t size)
{
    tbb::parallel_for(tbb::blocked_range<size_t>(0, count, size_t(1) << 16),
                      [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) std::reverse(p + i * size, p + (i + 1) * size);
    });
}

enum class Compression { None, Gzip, Zlib };

/// Inflate the gzip or zlib stream @a in into exactly @a expected bytes.
/// @a describe names the data for messages ("'x.nrrd' (gzip)").
std::vector<unsigned char> inflateExactly(const unsigned char* in, size_t inSize,
                                          uint64_t expected, Compression compression,
                                          const std::string& describe,
                                          const std::string& layoutText)
{
    const bool gzip = compression == Compression::Gzip;
    const char* kind = gzip ? "gzip" : "zlib";
    z_stream zs{};
    if (inflateInit2(&zs, gzip ? 16 + MAX_WBITS : MAX_WBITS) != Z_OK) {
        throw InputError("cannot start zlib to read " + describe);
    }
    std::vector<unsigned char> out(expected);
    constexpr size_t kChunk = size_t(1) << 30; // z_stream counts in 32-bit uInt
    size_t inPos = 0;
    uint64_t outPos = 0;
    unsigned char spare = 0; // catches output beyond the expected size
    std::string failure;
    bool tooLong = false;
    for (;;) {
        const size_t inChunk = std::min(inSize - inPos, kChunk);
        const bool full = outPos >= expected;
        const size_t outChunk = full ? 1 : static_cast<size_t>(std::min<uint64_t>(expected - outPos, kChunk));
        zs.next_in = const_cast<Bytef*>(in + inPos);
        zs.avail_in = static_cast<uInt>(inChunk);
        zs.next_out = full ? &spare : out.data() + outPos;
        zs.avail_out = static_cast<uInt>(outChunk);
        const int rc = inflate(&zs, Z_NO_FLUSH);
        const size_t consumed = inChunk - zs.avail_in;
        const size_t produced = outChunk - zs.avail_out;
        inPos += consumed;
        if (full && produced > 0) { tooLong = true; break; }
        outPos += produced;
        if (rc == Z_STREAM_END) {
            // gzip files may hold several members back to back
            if (gzip && inSize - inPos >= 2 && in[inPos] == 0x1f && in[inPos + 1] == 0x8b) {
                inflateReset(&zs);
                continue;
            }
            break;
        }
        if (rc == Z_BUF_ERROR || (rc == Z_OK && consumed == 0 && produced == 0)) {
            if (inPos >= inSize) { failure = std::string("the ") + kind + " data ends early"; break; }
            continue;
        }
        if (rc != Z_OK) {
            failure = std::string("corrupt ") + kind + " data (zlib: " + (zs.msg ? zs.msg : "error " + std::to_string(rc)) + ")";
            break;
        }
    }
    inflateEnd(&zs);
    if (tooLong) {
        throw InputError(describe + " decompresses to more than the " + std::to_string(expected) +
                         " bytes that " + layoutText + " needs");
    }
    if (!failure.empty()) {
        throw InputError(describe + ": " + failure + " (" + std::to_string(outPos) + " of " +
                         std::to_string(expected) + " bytes decompressed)");
    }
    if (outPos != expected) {
        throw InputError(describe + " decompresses to " + std::to_string(outPos) +
                         " bytes but " + layoutText + " needs " + std::to_string(expected));
    }
    return out;
}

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
/// they are not positive, overflow 64 bits or exceed @a maxVoxels.
uint64_t checkedVoxelCount(const DenseSource& src, uint64_t maxVoxels, uint64_t& byteCount)
{
    const auto& d = src.layout.dims;
    const std::string where = q(src.path) + ": " + src.layoutText;
    for (int i = 0; i < 3; ++i) {
        if (d[i] < 1) throw InputError(where + " has a dimension below 1 (" + joinDims(d, ",") + ")");
    }
    uint64_t count = 0;
    const uint64_t size = scalarTypeSize(src.layout.type);
    if (__builtin_mul_overflow(uint64_t(d[0]), uint64_t(d[1]), &count) ||
        __builtin_mul_overflow(count, uint64_t(d[2]), &count) ||
        __builtin_mul_overflow(count, size, &byteCount)) {
        throw InputError(where + " describes " + joinDims(d, " x ") +
                         " voxels, more bytes than a 64-bit size can count");
    }
    for (int i = 0; i < 3; ++i) {
        if (d[i] > int64_t(INT32_MAX)) {
            throw InputError(where + " has a dimension above 2147483647, the largest OpenVDB index");
        }
    }
    const uint64_t limit = maxVoxels ? maxVoxels : defaultMaxVoxels();
    if (count > limit) {
        throw InputError(where + " describes " + std::to_string(count) +
                         " voxels, more than the limit of " + std::to_string(limit) +
                         (maxVoxels ? " voxels" : " voxels (half of this machine's memory at 8 bytes a voxel)"));
    }
    return count;
}

/// Position just after @a lines text lines of @a bytes from @a from; @throw if they run out.
uint64_t skipLines(const std::vector<unsigned char>& bytes, uint64_t from, uint64_t lines,
                   const std::string& describe)
{
    uint64_t pos = from;
    for (uint64_t n = 0; n < lines; ++n) {
        const auto* begin = bytes.data() + pos;
        const auto* nl = static_cast<const unsigned char*>(std::memchr(begin, '\n', bytes.size() - pos));
        if (!nl) {
            throw InputError(describe + " ends before the " + std::to_string(lines) +
                             " lines of its line skip");
        }
        pos = static_cast<uint64_t>(nl - bytes.data()) + 1;
    }
    return pos;
}

/// Check that a data file of @a size bytes holds the samples after byte @a begin plus the byte
/// skip (exactly: nothing may follow them), or as its last bytes; return their offset.
uint64_t plainDataOffset(const DenseSource& src, uint64_t size, uint64_t begin, uint64_t needed)
{
    const std::string holds = q(src.dataPath) + " holds " + std::to_string(size) + " bytes but " + src.layoutText;
    uint64_t offset = begin + src.layout.offset;
    if (src.dataAtEnd) {
        if (size < begin + needed) throw InputError(holds + " needs at least " + std::to_string(begin + needed));
        offset = size - needed;
    }
    if (size != offset + needed) {
        throw InputError(holds + " with offset " + std::to_string(offset) + " needs " +
                         std::to_string(offset + needed));
    }
    return offset;
}

/// Allocate the samples as their on-disk type T, let @a fill write their bytes, fix the byte
/// order in place and build the volume. No float copy of the array is made.
template<typename T>
Volume samplesToVolume(const DenseSource& src, const LoadOptions& options, uint64_t count,
                       const std::function<void(unsigned char*)>& fill)
{
    std::unique_ptr<T[]> samples(new T[count]); // uninitialised: only the read touches the pages
    fill(reinterpret_cast<unsigned char*>(samples.get()));
    if (sizeof(T) > 1 && (src.layout.endian == Endian::Little) != hostIsLittleEndian()) {
        swapBytes(reinterpret_cast<unsigned char*>(samples.get()), count, sizeof(T));
    }
    return denseToVolume(samples.get(), /*writable=*/true, src.layout.dims, src.layout.spacing,
                         src.origin, options.nan, src.path, src.format,
                         scalarTypeName(src.layout.type));
}

/// The one raw-decoding path of raw, NRRD and MetaImage: sizes checked before allocating, one
/// read, optional line skip and inflate, byte order, then denseToVolume().
Volume loadDense(const DenseSource& src, const LoadOptions& options)
{
    uint64_t needed = 0;
    const uint64_t count = checkedVoxelCount(src, options.maxVoxels, needed);
    checkReadable(src.dataPath, src.dataRole);
    const uint64_t size = fileSize(src.dataPath);

    // Where the samples are: a checked range of the data file, or a buffer (after a line skip
    // or decompression, which need the whole file read first).
    std::vector<unsigned char> buffer;
    uint64_t offset = 0;
    const bool inFile = src.compression == Compression::None && src.lineSkip == 0;

    // Memory, before any allocation: the samples, the file's bytes when they are read whole,
    // the decompressed bytes (with the byte skip, which counts decompressed bytes) and the
    // float grid's leaves (4 bytes a voxel, at most)
    MemoryEstimate memory;
    memory.add("the samples", needed, 1);
    if (!inFile) memory.add("the file's bytes", size, 1);
    if (src.compression != Compression::None) memory.add("the decompressed bytes with the byte skip", src.layout.offset + needed, 1);
    memory.add("the float grid", count, sizeof(float));
    memory.check("reading " + q(src.path) + " (" + src.layoutText + ")",
                 options.maxMemory ? options.maxMemory : defaultMaxMemoryBytes(), /*usage=*/false);
    if (inFile) {
        offset = plainDataOffset(src, size, src.start, needed);
    } else {
        if (src.start > size) {
            throw InputError(q(src.dataPath) + " ends before its data starts (byte " + std::to_string(src.start) + ")");
        }
        buffer = readBytes(src.dataPath, 0, size);
        const uint64_t begin = skipLines(buffer, src.start, src.lineSkip, q(src.dataPath));
        if (src.compression == Compression::None) {
            offset = plainDataOffset(src, size, begin, needed);
        } else {
            // NRRD's byte skip counts decompressed bytes
            const uint64_t skip = src.layout.offset;
            const std::string kind = src.compression == Compression::Gzip ? " (gzip)" : " (zlib)";
            buffer = inflateExactly(buffer.data() + begin, static_cast<size_t>(size - begin), skip + needed,
                                    src.compression, q(src.dataPath) + kind,
                                    src.layoutText + (skip ? " with byte skip " + std::to_string(skip) : ""));
            offset = skip;
        }
    }
    const auto fill = [&](unsigned char* dst) {
        if (inFile) {
            readInto(src.dataPath, offset, needed, dst);
        } else {
            std::memcpy(dst, buffer.data() + offset, needed);
            std::vector<unsigned char>().swap(buffer);
        }
    };

    Volume vol;
    switch (src.layout.type) {
    case ScalarType::U8: vol = samplesToVolume<uint8_t>(src, options, count, fill); break;
    case ScalarType::I8: vol = samplesToVolume<int8_t>(src, options, count, fill); break;
    case ScalarType::U16: vol = samplesToVolume<uint16_t>(src, options, count, fill); break;
    case ScalarType::I16: vol = samplesToVolume<int16_t>(src, options, count, fill); break;
    case ScalarType::U32: vol = samplesToVolume<uint32_t>(src, options, count, fill); break;
    case ScalarType::I32: vol = samplesToVolume<int32_t>(src, options, count, fill); break;
    case ScalarType::F32: vol = samplesToVolume<float>(src, options, count, fill); break;
    case ScalarType::F64: vol = samplesToVolume<double>(src, options, count, fill); break;
    default: throw InputError(q(src.path) + ": unknown sample type");
    }
    vol.files = {src.path};
    if (src.dataPath != src.path) vol.files.push_back(src.dataPath);
    return vol;
}

// ------------------------------------------------------------------------------------------------
// Text headers (NRRD, MetaImage)

/// One line of a text header, kept for messages.
struct HeaderLine
{
    int number = 0;
    std::string text;
};

[[noreturn]] void headerError(const std::string& path, const HeaderLine& line, const std::string& why)
{
    throw InputError(q(path) + " line " + std::to_string(line.number) + ": " +
                     q(escapeForMessage(line.text)) + " " + why);
}

/// Reads the text header at the start of a file one line at a time, so that attached binary
/// data is never read as text.
class HeaderReader
{
public:
    explicit HeaderReader(const std::string& path) : mPath(path), mStream(path, std::ios::binary)
    {
        if (!mStream) throw InputError("cannot open " + q(path) + ": " + std::strerror(errno));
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
                throw InputError(q(mPath) + " line " + std::to_string(mLineNumber + 1) +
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
            throw InputError(q(mPath) + " lacks the required field" + (missing.size() > 1 ? "s " : " ") +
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
void geometryFail(const HeaderFields& fields, const std::string& key,
                  const std::array<double, 3>& spacing, const std::array<double, 3>& origin)
{
    const std::string problem = voxelGeometryProblem(spacing, origin);
    if (!problem.empty()) fields.fail(key, "has a " + problem);
}

// ------------------------------------------------------------------------------------------------
// NRRD

/// NRRD "type" spellings -> ScalarType; 64-bit integers and "block" are refused by the caller.
bool nrrdType(const std::string& spelling, ScalarType& type, bool& is64)
{
    static const std::map<std::string, ScalarType> kTypes = {
        {"signed char", ScalarType::I8}, {"int8", ScalarType::I8}, {"int8_t", ScalarType::I8},
        {"uchar", ScalarType::U8}, {"unsigned char", ScalarType::U8}, {"uint8", ScalarType::U8},
        {"uint8_t", ScalarType::U8},
        {"short", ScalarType::I16}, {"short int", ScalarType::I16}, {"signed short", ScalarType::I16},
        {"signed short int", ScalarType::I16}, {"int16", ScalarType::I16}, {"int16_t", ScalarType::I16},
        {"ushort", ScalarType::U16}, {"unsigned short", ScalarType::U16},
        {"unsigned short int", ScalarType::U16}, {"uint16", ScalarType::U16},
        {"uint16_t", ScalarType::U16},
        {"int", ScalarType::I32}, {"signed int", ScalarType::I32}, {"int32", ScalarType::I32},
        {"int32_t", ScalarType::I32},
        {"uint", ScalarType::U32}, {"unsigned int", ScalarType::U32}, {"uint32", ScalarType::U32},
        {"uint32_t", ScalarType::U32},
        {"float", ScalarType::F32}, {"double", ScalarType::F64},
    };
    static const char* k64[] = {"longlong", "long long", "long long int", "signed long long",
                                "signed long long int", "int64", "int64_t", "ulonglong",
                                "unsigned long long", "unsigned long long int", "uint64",
                                "uint64_t"};
    // Canonical spelling: lower case, single spaces.
    std::string canon;
    for (const std::string& w : words(toLower(spelling))) canon += (canon.empty() ? "" : " ") + w;
    is64 = std::find(std::begin(k64), std::end(k64), canon) != std::end(k64);
    const auto it = kTypes.find(canon);
    if (it == kTypes.end()) return false;
    type = it->second;
    return true;
}

/// Parse "(a,b,c) (d,e,f) (g,h,i)" into three vectors; false if malformed; @a hasNone set if an
/// axis says "none".
bool parseDirections(const std::string& value, std::array<std::array<double, 3>, 3>& dirs, bool& hasNone)
{
    hasNone = false;
    std::vector<std::string> vectors;
    size_t pos = 0;
    while (true) {
        pos = value.find_first_not_of(" \t", pos);
        if (pos == std::string::npos) break;
        if (value.compare(pos, 4, "none") == 0) {
            hasNone = true;
            vectors.emplace_back();
            pos += 4;
            continue;
        }
        if (value[pos] != '(') return false;
        const size_t close = value.find(')', pos);
        if (close == std::string::npos) return false;
        vectors.push_back(value.substr(pos + 1, close - pos - 1));
        pos = close + 1;
    }
    if (vectors.size() != 3 || hasNone) return vectors.size() == 3;
    for (int a = 0; a < 3; ++a) {
        std::vector<std::string> parts;
        std::stringstream ss(vectors[a]);
        for (std::string part; std::getline(ss, part, ',');) parts.push_back(trim(part));
        if (!parseTriple(parts, dirs[a])) return false;
    }
    return true;
}

Volume loadNrrd(const std::string& path, const LoadOptions& options)
{
    HeaderReader reader(path);
    HeaderLine line;
    const bool gotMagic = reader.next(line);
    if (!gotMagic) line.number = 1;
    if (!gotMagic || line.text.size() != 8 || line.text.compare(0, 7, "NRRD000") != 0 ||
        line.text[7] < '1' || line.text[7] > '5') {
        headerError(path, line, "is not a NRRD magic line (NRRD0001 .. NRRD0005)");
    }

    // Header lines up to the blank line (or the end of a detached header).
    HeaderFields fields(path);
    bool blankLine = false;
    while (reader.next(line)) {
        if (trim(line.text).empty()) { blankLine = true; break; }
        if (line.text[0] == '#') continue;
        const size_t colon = line.text.find(':');
        if (colon == std::string::npos) headerError(path, line, "is not a 'field: value' line");
        if (line.text.compare(colon, 2, ":=") == 0) continue; // key:=value pairs carry no layout
        // Canonical field name: lower case without spaces ("data file" == "datafile").
        std::string key;
        for (char c : toLower(line.text.substr(0, colon))) {
            if (!std::isspace(static_cast<unsigned char>(c))) key.push_back(c);
        }
        fields.add(key, trim(line.text.substr(colon + 1)), line);
    }
    const uint64_t headerEnd = reader.offset();

    // dimension first (a 2D file would otherwise be told about missing fields), then the rest
    if (fields.has("dimension")) {
        int64_t dimension = 0;
        if (!parseInt(fields.value("dimension"), dimension)) fields.fail("dimension", "is not an integer");
        if (dimension != 3) fields.fail("dimension", "must be 3: only 3D volumes can be read");
    }
    fields.require({{"dimension", "dimension"}, {"type", "type"}, {"sizes", "sizes"},
                    {"encoding", "encoding"}});

    DenseSource src;
    src.path = path;
    src.format = "nrrd";

    // type, sizes
    bool is64 = false;
    if (!nrrdType(fields.value("type"), src.layout.type, is64)) {
        if (is64) fields.fail("type", "is a 64-bit integer type, which is not supported (use 8, 16 or 32-bit integers, float or double)");
        fields.fail("type", "is not a supported NRRD type (signed/unsigned 8, 16 or 32-bit integers, float, double)");
    }
    const std::vector<std::string> sizes = words(fields.value("sizes"));
    if (sizes.size() != 3) fields.fail("sizes", "needs 3 sizes for dimension 3");
    for (int i = 0; i < 3; ++i) {
        if (!parseInt(sizes[i], src.layout.dims[i]) || src.layout.dims[i] < 1) {
            fields.fail("sizes", "has a size that is not a positive integer");
        }
    }

    // encoding, endian
    const std::string encoding = toLower(fields.value("encoding"));
    if (encoding == "gzip" || encoding == "gz") src.compression = Compression::Gzip;
    else if (encoding != "raw") {
        fields.fail("encoding", "uses encoding " + q(encoding) + ", which cannot be read (supported: raw, gzip)");
    }
    if (fields.has("endian")) {
        const std::string e = toLower(fields.value("endian"));
        if (e == "little") src.layout.endian = Endian::Little;
        else if (e == "big") src.layout.endian = Endian::Big;
        else fields.fail("endian", "must be 'little' or 'big'");
    } else if (scalarTypeSize(src.layout.type) > 1) {
        fields.require({{"endian", "endian (needed for multi-byte types)"}});
    }

    // spacing: space directions (diagonal only) or spacings; space origin
    if (fields.has("spacedirections")) {
        std::array<std::array<double, 3>, 3> dirs{};
        bool hasNone = false;
        if (!parseDirections(fields.value("spacedirections"), dirs, hasNone)) {
            fields.fail("spacedirections", "needs three vectors like (1,0,0) (0,1,0) (0,0,1)");
        }
        if (hasNone) fields.fail("spacedirections", "has a non-spatial axis ('none'): only 3 spatial axes are supported");
        for (int a = 0; a < 3; ++a) {
            for (int c = 0; c < 3; ++c) {
                if (c != a && dirs[a][c] != 0.0) {
                    fields.fail("spacedirections", "is not diagonal: rotated or sheared volumes are not supported");
                }
            }
            if (!(dirs[a][a] > 0.0) || !std::isfinite(dirs[a][a])) {
                fields.fail("spacedirections", "has a spacing that is not positive: flipped axes are not supported");
            }
            src.layout.spacing[a] = dirs[a][a];
        }
        // An axis with a space direction has no spacing of its own (NRRD: only "nan" there)
        if (fields.has("spacings")) {
            for (const std::string& item : words(fields.value("spacings"))) {
                double s = 0.0;
                if (!parseDouble(item, s) || !std::isnan(s)) {
                    fields.fail("spacings", "gives a spacing for an axis that has space directions "
                                            "(line " + std::to_string(fields.line("spacedirections").number) +
                                            "), which give its spacing: only 'nan' may be given there");
                }
            }
        }
    } else if (fields.has("spacings")) {
        const std::vector<std::string> items = words(fields.value("spacings"));
        if (items.size() != 3) fields.fail("spacings", "needs 3 spacings for dimension 3");
        for (int i = 0; i < 3; ++i) {
            double s = 0.0;
            if (!parseDouble(items[i], s)) fields.fail("spacings", "has a spacing that is not a number");
            if (std::isnan(s)) s = 1.0; // NRRD "nan": unknown spacing
            if (!(s > 0.0) || !std::isfinite(s)) fields.fail("spacings", "has a spacing that is not positive");
            src.layout.spacing[i] = s;
        }
    }
    if (fields.has("spaceorigin")) {
        std::string v = trim(fields.value("spaceorigin"));
        bool ok = v.size() >= 2 && v.front() == '(' && v.back() == ')';
        if (ok) {
            std::vector<std::string> parts;
            std::stringstream ss(v.substr(1, v.size() - 2));
            for (std::string part; std::getline(ss, part, ',');) parts.push_back(trim(part));
            ok = parseTriple(parts, src.origin) && std::isfinite(src.origin[0]) &&
                 std::isfinite(src.origin[1]) && std::isfinite(src.origin[2]);
        }
        if (!ok) fields.fail("spaceorigin", "needs one vector like (0,0,0)");
    }
    const char* nrrdSpacingKey = fields.has("spacedirections") ? "spacedirections"
                               : fields.has("spacings")        ? "spacings" : nullptr;
    if (nrrdSpacingKey) geometryFail(fields, nrrdSpacingKey, src.layout.spacing, {0.0, 0.0, 0.0});
    if (fields.has("spaceorigin")) geometryFail(fields, "spaceorigin", src.layout.spacing, src.origin);

    // line skip, byte skip
    if (fields.has("lineskip")) {
        int64_t n = 0;
        if (!parseInt(fields.value("lineskip"), n) || n < 0) fields.fail("lineskip", "must be an integer >= 0");
        src.lineSkip = static_cast<uint64_t>(n);
    }
    if (fields.has("byteskip")) {
        int64_t n = 0;
        if (!parseInt(fields.value("byteskip"), n) || n < -1) fields.fail("byteskip", "must be an integer >= -1");
        if (n == -1) {
            if (src.compression != Compression::None) fields.fail("byteskip", "-1 needs encoding raw");
            src.dataAtEnd = true;
        } else {
            src.layout.offset = static_cast<uint64_t>(n);
        }
    }

    // data file: detached (relative to the header's folder) or attached after the blank line
    if (fields.has("datafile")) {
        const std::string name = fields.value("datafile");
        if (name.empty() || name.rfind("LIST", 0) == 0 || name.find('%') != std::string::npos) {
            fields.fail("datafile", "names a list or pattern of data files, which is not supported: give one file");
        }
        src.dataPath = siblingPath(path, name);
        src.dataRole = "the data file named by " + q(path);
        src.start = 0;
    } else {
        if (!blankLine) {
            throw InputError(q(path) + " has neither a 'data file:' field nor a blank line before attached data");
        }
        src.dataPath = path;
        src.start = headerEnd;
    }
    src.layoutText = "the header " + q(path) + " (sizes " + joinDims(src.layout.dims, " ") +
                     ", type " + fields.value("type") + ")";
    return loadDense(src, options);
}

// ------------------------------------------------------------------------------------------------
// MetaImage

bool parseBool(const std::string& s, bool& out)
{
    const std::string v = toLower(s);
    if (v == "true" || v == "1") { out = true; return true; }
    if (v == "false" || v == "0") { out = false; return true; }
    return false;
}

Volume loadMetaImage(const std::string& path, const LoadOptions& options)
{
    // "Key = Value" lines up to ElementDataFile, which is always last.
    HeaderReader reader(path);
    HeaderFields fields(path);
    HeaderLine line;
    while (reader.next(line)) {
        if (trim(line.text).empty()) continue;
        const size_t eq = line.text.find('=');
        if (eq == std::string::npos) headerError(path, line, "is not a 'Key = Value' line");
        const std::string key = toLower(trim(line.text.substr(0, eq)));
        if (key.empty()) headerError(path, line, "has no key before '='");
        fields.add(key, trim(line.text.substr(eq + 1)), line);
        if (key == "elementdatafile") break; // the data (if LOCAL) follows this line
    }
    const uint64_t headerEnd = reader.offset();

    // NDims first (a 2D file would otherwise be told about missing fields), then the rest
    if (fields.has("ndims")) {
        int64_t ndims = 0;
        if (!parseInt(fields.value("ndims"), ndims)) fields.fail("ndims", "is not an integer");
        if (ndims != 3) fields.fail("ndims", "must be 3: only 3D volumes can be read");
    }
    fields.require({{"ndims", "NDims"}, {"dimsize", "DimSize"}, {"elementtype", "ElementType"},
                    {"elementdatafile", "ElementDataFile"}});

    DenseSource src;
    src.path = path;
    src.format = "mhd";

    // DimSize, ElementType, channels
    const std::vector<std::string> sizes = words(fields.value("dimsize"));
    if (sizes.size() != 3) fields.fail("dimsize", "needs 3 sizes for NDims 3");
    for (int i = 0; i < 3; ++i) {
        if (!parseInt(sizes[i], src.layout.dims[i]) || src.layout.dims[i] < 1) {
            fields.fail("dimsize", "has a size that is not a positive integer");
        }
    }
    static const std::map<std::string, ScalarType> kTypes = {
        {"MET_UCHAR", ScalarType::U8}, {"MET_CHAR", ScalarType::I8},
        {"MET_USHORT", ScalarType::U16}, {"MET_SHORT", ScalarType::I16},
        {"MET_UINT", ScalarType::U32}, {"MET_INT", ScalarType::I32},
        {"MET_FLOAT", ScalarType::F32}, {"MET_DOUBLE", ScalarType::F64},
    };
    std::string elementType = fields.value("elementtype");
    for (char& c : elementType) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    const auto type = kTypes.find(elementType);
    if (type == kTypes.end()) {
        fields.fail("elementtype", "is not a supported ElementType (MET_UCHAR, MET_CHAR, MET_USHORT, "
                                   "MET_SHORT, MET_UINT, MET_INT, MET_FLOAT, MET_DOUBLE)");
    }
    src.layout.type = type->second;
    if (fields.has("elementnumberofchannels")) {
        int64_t channels = 0;
        if (!parseInt(fields.value("elementnumberofchannels"), channels) || channels != 1) {
            fields.fail("elementnumberofchannels", "must be 1: only scalar volumes can be read");
        }
    }
    if (fields.has("binarydata")) {
        bool binary = true;
        if (!parseBool(fields.value("binarydata"), binary)) fields.fail("binarydata", "must be True or False");
        if (!binary) fields.fail("binarydata", "says the data is text, which is not supported");
    }

    // Geometry: spacing, origin, orientation
    const char* spacingKey = fields.has("elementspacing") ? "elementspacing"
                           : fields.has("elementsize")  ? "elementsize" : nullptr;
    if (spacingKey) {
        if (!parseTriple(words(fields.value(spacingKey)), src.layout.spacing)) {
            fields.fail(spacingKey, "needs 3 numbers");
        }
        for (double s : src.layout.spacing) {
            if (!(s > 0.0) || !std::isfinite(s)) fields.fail(spacingKey, "has a spacing that is not positive");
        }
    }
    if (spacingKey) geometryFail(fields, spacingKey, src.layout.spacing, {0.0, 0.0, 0.0});
    for (const char* key : {"offset", "origin", "position"}) {
        if (!fields.has(key)) continue;
        if (!parseTriple(words(fields.value(key)), src.origin) || !std::isfinite(src.origin[0]) ||
            !std::isfinite(src.origin[1]) || !std::isfinite(src.origin[2])) {
            fields.fail(key, "needs 3 numbers");
        }
        geometryFail(fields, key, src.layout.spacing, src.origin);
        break;
    }
    for (const char* key : {"transformmatrix", "rotation", "orientation"}) {
        if (!fields.has(key)) continue;
        const std::vector<std::string> items = words(fields.value(key));
        if (items.size() != 9) fields.fail(key, "needs 9 numbers");
        for (int i = 0; i < 9; ++i) {
            double v = 0.0;
            if (!parseDouble(items[i], v)) fields.fail(key, "needs 9 numbers");
            if (std::abs(v - (i % 4 == 0 ? 1.0 : 0.0)) > 1e-9) {
                fields.fail(key, "is not the identity: rotated volumes are not supported");
            }
        }
    }

    // Byte order, compression, header size
    for (const char* key : {"elementbyteordermsb", "binarydatabyteordermsb"}) {
        if (!fields.has(key)) continue;
        bool msb = false;
        if (!parseBool(fields.value(key), msb)) fields.fail(key, "must be True or False");
        src.layout.endian = msb ? Endian::Big : Endian::Little;
        break;
    }
    if (fields.has("compresseddata")) {
        bool compressed = false;
        if (!parseBool(fields.value("compresseddata"), compressed)) fields.fail("compresseddata", "must be True or False");
        if (compressed) src.compression = Compression::Zlib;
    }
    int64_t headerSize = 0;
    if (fields.has("headersize")) {
        if (!parseInt(fields.value("headersize"), headerSize) || headerSize < -1) {
            fields.fail("headersize", "must be an integer >= -1");
        }
        if (headerSize == -1 && src.compression != Compression::None) {
            fields.fail("headersize", "-1 cannot be used with CompressedData = True");
        }
    }

    // Data file: LOCAL (right after this header) or a file relative to the header's folder
    const std::string name = fields.value("elementdatafile");
    if (toLower(name) == "local") {
        src.dataPath = path;
        src.start = headerEnd;
    } else {
        if (name.empty() || toLower(name).rfind("list", 0) == 0 || name.find('%') != std::string::npos) {
            fields.fail("elementdatafile", "names a list or pattern of data files, which is not supported: give one file or LOCAL");
        }
        src.dataPath = siblingPath(path, name);
        src.dataRole = "the data file named by " + q(path);
    }
    if (headerSize == -1) src.dataAtEnd = true;
    else src.start += static_cast<uint64_t>(headerSize);
    src.layoutText = "the header " + q(path) + " (DimSize " + joinDims(src.layout.dims, " ") +
                     ", ElementType " + elementType + ")";
    return loadDense(src, options);
}

// ------------------------------------------------------------------------------------------------
// OpenVDB files

/// The grid types read from a .vdb (then converted to float).
using ScalarGrids = openvdb::TypeList<openvdb::FloatGrid, openvdb::DoubleGrid, openvdb::Int32Grid,
                                      openvdb::Int64Grid>;

bool isScalarGrid(const openvdb::GridBase& g)
{
    return g.apply<ScalarGrids>([](const auto&) {});
}

/// "density (float, fog volume), v (vec3s)": the grids of a file for messages.
std::string describeGrids(const openvdb::GridPtrVec& grids)
{
    if (grids.empty()) return "none";
    std::vector<std::string> items;
    for (const auto& g : grids) {
        std::string cls;
        if (g->getGridClass() != openvdb::GRID_UNKNOWN) {
            cls = ", " + openvdb::GridBase::gridClassToString(g->getGridClass());
        }
        items.push_back(q(g->getName()) + " (" + g->valueType() + cls + ")");
    }
    return join(items, ", ");
}

/// A float grid with the topology, values, transform, background and metadata of @a in.
template<typename GridT>
openvdb::FloatGrid::Ptr convertToFloat(const GridT& in)
{
    // Tree's value-converting copy constructor keeps the topology and casts every value.
    auto tree = std::make_shared<openvdb::FloatTree>(in.tree());
    openvdb::FloatGrid::Ptr out = openvdb::FloatGrid::create(tree);
    out->setTransform(in.transform().copy());
    out->insertMeta(in);
    return out;
}

/// ValueScan::add() of a leaf's active values in index order, four at a time in SSE2 lanes over
/// whole mask words and by the set bits of the others, when every value of the leaf (active
/// or not) is finite; false, with @a s unchanged, otherwise. The same result as one add() per
/// active value: the running minimum keeps the first of equal values (so of 0 and -0, the
/// first in index order), and so does this: it takes the leaf's smallest and largest active
/// value, then, where one is a zero, the first active zero in index order.
bool scanFiniteLeaf(const float* values, const openvdb::FloatTree::LeafNodeType::NodeMaskType& mask,
                    float bg, ValueScan& s)
{
    using LeafT = openvdb::FloatTree::LeafNodeType;
    constexpr openvdb::Index kN = LeafT::SIZE, kWord = 64;
    static_assert(kN % kWord == 0, "whole mask words");
    float lo = std::numeric_limits<float>::infinity(), hi = -lo;
    bool other = false; // an active value other than the background
    bool any = false;
#ifdef __SSE2__
    {
        // |v| <= FLT_MAX for every value (false for NaN and the infinities)
        const __m128 absMask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
        const __m128 fmax = _mm_set1_ps(std::numeric_limits<float>::max());
        __m128 ok = _mm_castsi128_ps(_mm_set1_epi32(-1));
        for (openvdb::Index i = 0; i < kN; i += 4) {
            ok = _mm_and_ps(ok, _mm_cmple_ps(_mm_and_ps(_mm_loadu_ps(values + i), absMask), fmax));
        }
        if (_mm_movemask_ps(ok) != 0xf) return false;
    }
    __m128 l4 = _mm_set1_ps(lo), h4 = _mm_set1_ps(hi), other4 = _mm_setzero_ps();
    const __m128 bg4 = _mm_set1_ps(bg);
#else
    for (openvdb::Index i = 0; i < kN; ++i) {
        if (!(std::fabs(values[i]) <= std::numeric_limits<float>::max())) return false;
    }
#endif
    for (openvdb::Index w = 0; w < kN / kWord; ++w) {
        uint64_t bits = mask.getWord<uint64_t>(w);
        if (bits == 0) continue;
        any = true;
        const float* v = values + w * kWord;
        if (bits == ~uint64_t(0)) {
#ifdef __SSE2__
            // (minps/maxps: of two equal values the second; only zeros differ, fixed below)
            for (openvdb::Index i = 0; i < kWord; i += 4) {
                const __m128 x = _mm_loadu_ps(v + i);
                l4 = _mm_min_ps(x, l4);
                h4 = _mm_max_ps(x, h4);
                other4 = _mm_or_ps(other4, _mm_cmpneq_ps(x, bg4));
            }
            continue;
#endif
        }
        for (; bits; bits &= bits - 1) {
            const float x = v[openvdb::util::FindLowestOn(bits)];
            lo = x < lo ? x : lo;
            hi = x > hi ? x : hi;
            other = other || x != bg;
        }
    }
    if (!any) return true;
#ifdef __SSE2__
    alignas(16) float ls[4], hs[4];
    _mm_store_ps(ls, l4);
    _mm_store_ps(hs, h4);
    for (int j = 0; j < 4; ++j) {
        lo = ls[j] < lo ? ls[j] : lo;
        hi = hs[j] > hi ? hs[j] : hi;
    }
    other = other || _mm_movemask_ps(other4) != 0;
#endif
    // Of equal values only 0 and -0 differ in their bits: take the first active one
    auto firstZero = [&]() {
        for (openvdb::Index i = 0; i < kN; ++i) {
            if (mask.isOn(i) && values[i] == 0.0f) return values[i];
        }
        return 0.0f; // (not reached: a zero is active)
    };
    if (lo == 0.0f) lo = firstZero();
    if (hi == 0.0f) hi = firstZero();
    s.lo = std::min(s.lo, lo);
    s.hi = std::max(s.hi, hi);
    if (other) s.anyNonBackground = true;
    return true;
}

/// Min/max, non-finite count and "anything but background" over the active values of @a grid
/// (voxels and tiles). With @a zeroNonFinite, non-finite values become 0 (and count as 0).
ValueScan scanActiveValues(openvdb::FloatGrid& grid, bool zeroNonFinite)
{
    openvdb::FloatTree& tree = grid.tree();
    const float bg = tree.background();
    auto visit = [&](ValueScan& s, float v, uint64_t voxels) -> bool {
        if (!std::isfinite(v)) {
            s.nonFinite += voxels;
            if (!zeroNonFinite) return false;
            s.add(0.0f, bg);
            return true; // replace
        }
        s.add(v, bg);
        return false;
    };

    // Active tiles (serial: there are few).
    ValueScan scan;
    auto tileIter = tree.beginValueOn();
    tileIter.setMaxDepth(openvdb::FloatTree::ValueOnIter::LEAF_DEPTH - 1);
    for (; tileIter; ++tileIter) {
        if (visit(scan, *tileIter, tileIter.getVoxelCount())) tileIter.setValue(0.0f);
    }

    // Leaf voxels, in parallel.
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(tree);
    const ValueScan leafScan = tbb::parallel_reduce(
        leaves.leafRange(), ValueScan(),
        [&](const openvdb::tree::LeafManager<openvdb::FloatTree>::LeafRange& range, ValueScan s) {
            // The active values in index order, as beginValueOn() visits them, through the
            // buffer's pointer (LeafBuffer's operator[] checks for out-of-core data per value)
            using LeafT = openvdb::FloatTree::LeafNodeType;
            for (auto leaf = range.begin(); leaf; ++leaf) {
                const LeafT::NodeMaskType& mask = leaf->getValueMask();
                float* values = leaf->buffer().data();
                if (scanFiniteLeaf(values, mask, bg, s)) continue;
                // A non-finite value in the leaf: one by one (counted, or replaced by 0)
                const bool full = mask.isOn();
                for (openvdb::Index i = 0; i < LeafT::SIZE; ++i) {
                    if ((full || mask.isOn(i)) && visit(s, values[i], 1)) values[i] = 0.0f;
                }
            }
            return s;
        },
        [](ValueScan a, const ValueScan& b) { a.join(b); return a; });
    scan.join(leafScan);
    return scan;
}

/// checkVoxelGeometry() of a .vdb grid's linear transform: its voxel size (the lengths of the
/// map's columns) and the world position of index (0,0,0); a zero, NaN or infinite voxel size
/// or a singular map is named as such.
void checkVdbTransform(const std::string& what, const openvdb::math::Transform& xform)
{
    const openvdb::Vec3d vs = xform.voxelSize();
    const openvdb::Vec3d o = xform.indexToWorld(openvdb::Vec3d(0.0));
    if (!(vs[0] > 0.0 && vs[1] > 0.0 && vs[2] > 0.0) || !std::isfinite(vs[0] * vs[1] * vs[2])) {
        std::ostringstream s;
        s << what << ": its transform has voxel size " << vs[0] << ", " << vs[1] << ", " << vs[2]
          << ", which is not positive and finite";
        throw InputError(s.str());
    }
    checkVoxelGeometry(what, "its transform", {vs[0], vs[1], vs[2]}, {o[0], o[1], o[2]});
}

InputError notVdb(const std::string& path, const std::string& why)
{
    return InputError(q(path) + " is not a readable OpenVDB file (" + why + ")");
}

/// Read-only bytes [begin, end) of a file, memory-mapped from the page before @a begin and
/// populated at once (one call instead of a fault per page). Empty if the file cannot be
/// mapped; the caller then takes another way.
class FileBytes
{
public:
    FileBytes(const std::string& path, int64_t begin, int64_t end)
    {
        const long page = ::sysconf(_SC_PAGESIZE);
        if (begin < 0 || end <= begin || page <= 0) return;
        const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd < 0) return;
        mStart = begin - begin % page;
        mSize = size_t(end - mStart);
#ifdef MAP_POPULATE
        constexpr int kFlags = MAP_PRIVATE | MAP_POPULATE; // Linux
#else
        constexpr int kFlags = MAP_PRIVATE;
#endif
        void* p = ::mmap(nullptr, mSize, PROT_READ, kFlags, fd, off_t(mStart));
        ::close(fd);
        if (p != MAP_FAILED) mData = static_cast<const char*>(p);
    }
    ~FileBytes()
    {
        if (mData) ::munmap(const_cast<char*>(mData), mSize);
    }
    FileBytes(const FileBytes&) = delete;
    FileBytes& operator=(const FileBytes&) = delete;

    explicit operator bool() const { return mData != nullptr; }
    const char* data() const { return mData; }
    size_t size() const { return mSize; }
    /// Position of file offset @a filePos in data()
    int64_t at(int64_t filePos) const { return filePos - mStart; }

private:
    const char* mData = nullptr;
    int64_t mStart = 0;
    size_t mSize = 0;
};

/// A seekable std::streambuf over bytes in memory: Boost.Iostreams' array source, the one
/// io::MappedFile::createBuffer() hands each delayed leaf load (here without its stat() call),
/// for the reads and seeks of io::readCompressedValues and NodeMask::load
using MemoryStreamBuf = boost::iostreams::stream_buffer<boost::iostreams::array_source>;

/// io::readCompressedValues(is, dest, MaskT::SIZE, valueMask, fromHalf) for a leaf buffer read
/// in full (not skipped, no delayed-load metadata): the record is read the same way (the
/// flags byte, the inactive values and selection mask it announces, then the values through
/// io::readData: the same decompression), but the inactive values are restored a mask word at
/// a time and the active values stored by their set bits (OpenVDB's loop branches per
/// voxel), and the active values go through @a temp's reused storage rather than a fresh
/// array per leaf. Half-float grids and files older than per-leaf flags go to OpenVDB's.
template<class ValueT, class MaskT>
void decodeLeafValues(std::istream& is, ValueT* dest, const MaskT& valueMask, bool fromHalf,
                      std::vector<ValueT>& temp)
{
    namespace io = openvdb::io;
    if (fromHalf || io::getFormatVersion(is) < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION) {
        io::readCompressedValues(is, dest, MaskT::SIZE, valueMask, fromHalf);
        return;
    }
    const uint32_t compression = io::getDataCompression(is);
    int8_t flags = io::NO_MASK_AND_ALL_VALS;
    is.read(reinterpret_cast<char*>(&flags), 1);
    ValueT background = openvdb::zeroVal<ValueT>();
    if (const void* bg = io::getGridBackgroundValuePtr(is)) background = *static_cast<const ValueT*>(bg);
    ValueT inactive1 = background;
    ValueT inactive0 =
        flags == io::NO_MASK_OR_INACTIVE_VALS ? background : openvdb::math::negative(background);
    if (flags == io::NO_MASK_AND_ONE_INACTIVE_VAL || flags == io::MASK_AND_ONE_INACTIVE_VAL ||
        flags == io::MASK_AND_TWO_INACTIVE_VALS) {
        is.read(reinterpret_cast<char*>(&inactive0), sizeof(ValueT));
        if (flags == io::MASK_AND_TWO_INACTIVE_VALS) {
            is.read(reinterpret_cast<char*>(&inactive1), sizeof(ValueT));
        }
    }
    MaskT selection;
    if (flags == io::MASK_AND_NO_INACTIVE_VALS || flags == io::MASK_AND_ONE_INACTIVE_VAL ||
        flags == io::MASK_AND_TWO_INACTIVE_VALS) {
        selection.load(is);
    }
    const bool masked = (compression & io::COMPRESS_ACTIVE_MASK) && flags != io::NO_MASK_AND_ALL_VALS;
    const openvdb::Index count = masked ? valueMask.countOn() : MaskT::SIZE;
    if (count == MaskT::SIZE) {
        io::readData<ValueT>(is, dest, count, compression);
        return;
    }
    // The active values; the storage is never null (io::readData skips the values for a null
    // pointer)
    temp.resize(std::max<size_t>(count, 1));
    io::readData<ValueT>(is, temp.data(), count, compression);
    if (!is) return;
    const ValueT* src = temp.data();
    constexpr openvdb::Index kWord = 64;
    for (openvdb::Index w = 0; w < MaskT::SIZE / kWord; ++w) {
        const uint64_t on = valueMask.template getWord<uint64_t>(w);
        const uint64_t sel = selection.template getWord<uint64_t>(w);
        ValueT* d = dest + w * kWord;
        if (on == ~uint64_t(0)) {
            std::copy(src, src + kWord, d);
            src += kWord;
            continue;
        }
        // The inactive values of the word first (selected by index, not by a branch), then
        // the active values over them, one per set bit
        if (sel == 0) {
            std::fill(d, d + kWord, inactive0);
        } else {
            const ValueT inactive[2] = {inactive0, inactive1};
            for (openvdb::Index i = 0; i < kWord; ++i) d[i] = inactive[(sel >> i) & 1];
        }
        for (uint64_t bits = on; bits; bits &= bits - 1) d[openvdb::util::FindLowestOn(bits)] = *src++;
    }
}

/// Decode every leaf buffer of @a grid, just read with delayed loading (topology only, each
/// leaf's values out of core), straight from the file's bytes, on every core. Returns the
/// number of leaves it decoded (all of them, or none if they are not out of core).
///
/// OpenVDB loads an out-of-core leaf through io::MappedFile::createBuffer(), which checks the
/// file's modification time (a stat() system call) and allocates a stream buffer, for every
/// leaf: 17.6 k stat() calls for embryo, 47.9 k for the blob scene of docs/BENCHMARKS.md. Here
/// the leaf records that checkVdbGridData() found and checked (@a records: where each starts,
/// in leaf order) are decoded in parallel, each through decodeLeafValues() on a stream set up
/// as OpenVDB sets it for that grid (file and library version, the grid's compression flags,
/// background, half floats): OpenVDB's reading of the record and its decompression on the same
/// bytes, so the same values (tests: every value against OpenVDB's eager read).
///
/// Every leaf is decoded here, or an InputError thrown: OpenVDB's own delayed load of a leaf
/// leaves the leaf's buffer corrupt when its decompression throws (a damaged zip or Blosc
/// chunk), and the tree's destructor then frees a wild pointer. @a records are the leaf
/// records of the tree the grid holds (an instance's: its parent's).
template<class GridT>
size_t readLeavesDirect(GridT& grid, const std::string& path, const VdbDirectory& dir,
                        const VdbLeafRecords& records)
{
    namespace io = openvdb::io;
    using TreeT = typename GridT::TreeType;
    using LeafT = typename TreeT::LeafNodeType;
    using ValueT = typename GridT::ValueType;
    using MaskT = typename LeafT::NodeMaskType;
    const VdbGridPlace& place = records.tree;
    openvdb::tree::LeafManager<TreeT> leaves(grid.tree());
    const size_t n = leaves.leafCount();
    if (n == 0 || !leaves.leaf(0).buffer().isOutOfCore()) return 0;
    if (n != records.starts.size()) {
        throw notVdb(path, "grid " + q(place.name) + " has " + std::to_string(n) + " leaves but " +
                               std::to_string(records.starts.size()) + " leaf records");
    }
    const FileBytes bytes(path, place.gridPos, place.endPos);
    if (!bytes || place.endPos - place.gridPos < int64_t(sizeof(uint32_t))) {
        throw InputError("cannot map the leaf buffers of " + q(path) + " grid " + q(place.name) +
                         ": " + std::strerror(errno));
    }

    // The grid's compression flags open its record (io::Archive::readGridCompression)
    uint32_t compression = 0;
    std::memcpy(&compression, bytes.data() + bytes.at(place.gridPos), sizeof compression);
    const ValueT background = grid.background();
    const bool fromHalf = place.half;
    const openvdb::VersionId library(dir.libraryMajor, dir.libraryMinor);
    auto prepare = [&](std::istream& is) {
        io::setVersion(is, library, dir.fileVersion);
        io::setDataCompression(is, compression);
        io::setGridBackgroundValuePtr(is, &background);
        io::setHalfFloat(is, fromHalf);
    };

    std::atomic<size_t> decoded{0};
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
        MemoryStreamBuf buf(bytes.data(), bytes.size());
        std::istream is(&buf);
        prepare(is);
        std::vector<ValueT> temp;
        size_t count = 0;
        for (size_t i = r.begin(); i != r.end(); ++i) {
            LeafT& leaf = leaves.leaf(i);
            if (!leaf.buffer().isOutOfCore()) continue;
            is.seekg(bytes.at(records.starts[i]));
            MaskT mask;
            mask.load(is);
            if (!is || mask != leaf.getValueMask()) {
                throw notVdb(path, "grid " + q(place.name) + ": leaf " + std::to_string(i) +
                                       "'s record does not match its topology");
            }
            typename LeafT::Buffer values; // allocated, not filled: every value is decoded
            decodeLeafValues(is, values.data(), mask, fromHalf, temp);
            if (!is) {
                throw notVdb(path, "grid " + q(place.name) + ": leaf " + std::to_string(i) +
                                       "'s values cannot be read");
            }
            leaf.swap(values); // `values` now holds the file reference, and frees it
            ++count;
        }
        decoded += count;
    });
    return decoded;
}

/// Read every leaf buffer still out of core now, on every core: what readLeavesDirect() did
/// did not decode (a file without grid offsets, read by io::File::open). readGrid() with delayed loading
/// only reads the topology and notes where each leaf's values lie in the memory-mapped file;
/// OpenVDB loads a leaf on its first access, thread-safely. Loading them all here, in
/// parallel, decompresses and allocates the leaves on every core instead of one (reading a
/// 256^3 float grid: 0.47 -> 0.26 s against an eager read on the 2-core machine of
/// docs/BENCHMARKS.md). The values are the same: the same decoder reads the same bytes.
/// Afterwards the tree holds no reference to the file, so the mapping is released and later
/// changes to the file cannot reach the grid (until then, as with any memory-mapped read, a
/// file truncated by another process would fault).
void loadAllLeaves(const openvdb::GridBase& base)
{
    base.apply<ScalarGrids>([](const auto& grid) {
        using TreeT = typename std::decay_t<decltype(grid)>::TreeType;
        openvdb::tree::LeafManager<const TreeT> leaves(grid.constTree());
        leaves.foreach([](const typename TreeT::LeafNodeType& leaf, size_t) {
            leaf.buffer().data(); // loads an out-of-core buffer
        });
    });
}

Volume loadVdb(const std::string& path, const LoadOptions& options)
{
    // Check the structure ourselves first, then open and list the grids in file order
    // (metadata and transforms only).
    const VdbDirectory dir = readVdbStructure(path);
    openvdb::io::File file(path);
    openvdb::GridPtrVec metas;
    try {
        // Delayed loading (loadAllLeaves() reads the voxels right after the grid), on the file
        // itself: OpenVDB's private copy of the file for delayed loading is not needed
        file.setCopyMaxBytes(0);
        // A file without grid offsets is read whole here, eagerly: OpenVDB's delayed load of a
        // leaf whose chunk fails to decompress leaves the leaf corrupt (see readLeavesDirect())
        file.open(/*delayLoad=*/dir.hasGridOffsets);
        if (dir.grids.empty()) {
            metas = *file.readAllGridMetadata();
        } else {
            for (const VdbGridPlace& g : dir.grids) {
                metas.push_back(file.readGridMetadata(g.name));
                metas.back()->setName(g.name); // "name[N]" for repeated names, as --grid takes it
            }
        }
    } catch (const std::exception& e) {
        throw notVdb(path, e.what());
    }

    // Choose the grid: by name, or the first scalar one.
    openvdb::GridBase::Ptr meta;
    if (!options.gridName.empty()) {
        if (!file.hasGrid(options.gridName)) {
            throw InputError(q(path) + " has no grid named " + q(options.gridName) +
                             "; its grids: " + describeGrids(metas));
        }
        try {
            meta = file.readGridMetadata(options.gridName);
        } catch (const std::exception& e) {
            throw notVdb(path, e.what());
        }
        if (!isScalarGrid(*meta)) {
            throw InputError(q(path) + " grid " + q(options.gridName) + " holds " +
                             meta->valueType() + " values, not scalars (float, double, int32, "
                             "int64); its grids: " + describeGrids(metas));
        }
    } else {
        for (const auto& g : metas) {
            if (isScalarGrid(*g)) { meta = g; break; }
        }
        if (!meta) {
            throw InputError(q(path) + " has no scalar grid (float, double, int32 or int64); its grids: " +
                             describeGrids(metas));
        }
    }
    const std::string name = options.gridName.empty() ? meta->getName() : options.gridName;
    const std::string what = q(path) + " grid " + q(name);

    // Refuse what cannot be compared before reading the voxels.
    if (!meta->transform().isLinear()) {
        throw InputError(what + " has a non-linear transform (" + meta->transform().mapType() +
                         "); only linear (affine) transforms are supported");
    }
    checkVdbTransform(what, meta->transform());
    const bool levelSet = meta->getGridClass() == openvdb::GRID_LEVEL_SET;
    if (levelSet && options.levelSet == LevelSetPolicy::Refuse) {
        throw InputError(what + " is a level set (a signed distance field), not a density; "
                         "give --levelset fog to convert it to a fog volume");
    }

    // Read only this grid, then convert it to float.
    openvdb::GridBase::Ptr base;
    size_t directLeaves = 0;
    // The grid io::File::readGrid reads for this name: the one of that name, else the first
    // whose name is that without its "[N]" suffix (File::findDescriptor); its topology and
    // leaf buffers are checked before OpenVDB reads them
    const VdbGridPlace* place = dir.find(name);
    for (auto g = dir.grids.begin(); !place && g != dir.grids.end(); ++g) {
        if (openvdb::io::GridDescriptor::stripSuffix(g->uniqueName) == name) place = &*g;
    }
    if (dir.hasGridOffsets && !place) throw notVdb(path, "grid " + q(name) + " has no descriptor");
    const VdbLeafRecords records = place ? checkVdbGridData(path, dir, *place) : VdbLeafRecords();
    try {
        base = file.readGrid(name);
        file.close();
        if (place) {
            base->apply<ScalarGrids>([&](auto& grid) { directLeaves = readLeavesDirect(grid, path, dir, records); });
        }
        loadAllLeaves(*base); // what readLeavesDirect() left out of core, if anything
    } catch (const InputError&) {
        throw;
    } catch (const std::exception& e) {
        throw notVdb(path, e.what());
    }
    Volume vol;
    openvdb::FloatGrid::Ptr grid;
    if (auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base)) {
        grid = g;
        vol.sourceType = base->saveFloatAsHalf() ? "half" : "float";
    } else if (auto d = openvdb::gridPtrCast<openvdb::DoubleGrid>(base)) {
        grid = convertToFloat(*d);
        vol.sourceType = "double";
    } else if (auto i = openvdb::gridPtrCast<openvdb::Int32Grid>(base)) {
        grid = convertToFloat(*i);
        vol.sourceType = "int32";
    } else if (auto l = openvdb::gridPtrCast<openvdb::Int64Grid>(base)) {
        grid = convertToFloat(*l);
        vol.sourceType = "int64";
    } else {
        throw InputError(what + " holds " + base->valueType() + " values, not scalars");
    }
    if (levelSet) {
        openvdb::tools::sdfToFogVolume(*grid);
        vol.convertedFromLevelSet = true;
    }

    // Values: the background (every voxel outside the leaves), non-finite policy, range,
    // all-background check.
    if (!std::isfinite(grid->background())) {
        std::ostringstream bg;
        bg << grid->background();
        throw InputError(what + " has a non-finite background value (" + bg.str() +
                         "): every voxel outside its active data would be " + bg.str());
    }
    // Active values: non-finite policy, range, all-background check.
    const ValueScan scan = scanActiveValues(*grid, options.nan == NanPolicy::Zero);
    if (scan.nonFinite > 0 && options.nan == NanPolicy::Error) throw InputError(nonFiniteMessage(what, scan.nonFinite));
    if (grid->tree().activeVoxelCount() == 0) {
        throw InputError(what + " has no non-background voxels (no active voxels)");
    }
    if (!scan.anyNonBackground) {
        std::ostringstream bg;
        bg << grid->background();
        throw InputError(what + " has no non-background voxels (every active value equals the background " +
                         bg.str() + ")");
    }

    vol.grid = grid;
    vol.isBBox = grid->evalActiveVoxelBoundingBox();
    vol.path = path;
    vol.files = {path};
    vol.format = "vdb";
    vol.gridName = name;
    vol.minValue = scan.lo;
    vol.maxValue = scan.hi;
    vol.nonFiniteCount = scan.nonFinite;
    vol.directLeaves = directLeaves;
    return vol;
}

// ------------------------------------------------------------------------------------------------
// Headerless raw

constexpr const char* kRawTypes = "u8 i8 u16 i16 u32 i32 f32 f64";

Volume loadRaw(const std::string& path, const LoadOptions& options)
{
    if (!options.raw) {
        throw InputError(q(path) + " is not a .vdb, .nrrd, .nhdr, .mhd or .mha file, so it is read as "
                         "a headerless raw array: give --raw-dims X,Y,Z and --raw-type T (valid types: " +
                         std::string(kRawTypes) + ")");
    }
    DenseSource src;
    src.path = path;
    src.format = "raw";
    src.dataPath = path;
    src.layout = *options.raw;
    src.layoutText = "--raw-dims " + joinDims(src.layout.dims, ",") + " --raw-type " +
                     scalarTypeName(src.layout.type);
    for (double s : src.layout.spacing) {
        if (!(s > 0.0) || !std::isfinite(s)) {
            throw UsageError("raw spacing must be positive and finite for " + q(path));
        }
    }
    checkVoxelGeometry(q(path), "--raw-spacing", src.layout.spacing, src.origin);
    return loadDense(src, options);
}

} // namespace

// ------------------------------------------------------------------------------------------------
// Public functions

ScalarType parseScalarType(const std::string& name)
{
    static const std::pair<const char*, ScalarType> kNames[] = {
        {"u8", ScalarType::U8},   {"i8", ScalarType::I8},   {"u16", ScalarType::U16},
        {"i16", ScalarType::I16}, {"u32", ScalarType::U32}, {"i32", ScalarType::I32},
        {"f32", ScalarType::F32}, {"f64", ScalarType::F64},
    };
    for (const auto& [n, t] : kNames) {
        if (name == n) return t;
    }
    throw UsageError("unknown raw type " + q(name) + " (valid types: " + kRawTypes + ")");
}

const char* scalarTypeName(ScalarType t)
{
    switch (t) {
    case ScalarType::U8: return "u8";
    case ScalarType::I8: return "i8";
    case ScalarType::U16: return "u16";
    case ScalarType::I16: return "i16";
    case ScalarType::U32: return "u32";
    case ScalarType::I32: return "i32";
    case ScalarType::F32: return "f32";
    case ScalarType::F64: return "f64";
    }
    return "?";
}

size_t scalarTypeSize(ScalarType t)
{
    switch (t) {
    case ScalarType::U8:
    case ScalarType::I8: return 1;
    case ScalarType::U16:
    case ScalarType::I16: return 2;
    case ScalarType::U32:
    case ScalarType::I32:
    case ScalarType::F32: return 4;
    case ScalarType::F64: return 8;
    }
    return 0;
}

Volume loadVolume(const std::string& path, const LoadOptions& options)
{
    openvdb::initialize();
    // OpenVDB's delayed-load metadata (a grid's "file.delayedload": per-leaf mask flags and
    // compressed sizes, a hint for skipping leaves) is parsed by OpenVDB without checks: a
    // mutated one fails an assertion or decompresses past its buffer. Unregistered, it is read
    // as opaque bytes (UnknownMetadata, skipped by its length), and every leaf record is found
    // and checked by checkVdbGridData() (io/VdbStructure.h) before OpenVDB reads it
    static std::once_flag once;
    std::call_once(once, [] {
        if (openvdb::io::DelayedLoadMetadata::isRegisteredType()) {
            openvdb::io::DelayedLoadMetadata::unregisterType();
        }
    });
    checkReadable(path);
    const std::string ext = toLower(fs::path(path).extension().string());
    if (ext == ".vdb") return loadVdb(path, options);
    if (ext == ".nrrd" || ext == ".nhdr") return loadNrrd(path, options);
    if (ext == ".mhd" || ext == ".mha") return loadMetaImage(path, options);
    return loadRaw(path, options);
}

Volume volumeFromDense(const float* values, const std::array<int64_t, 3>& dims,
                       const std::array<double, 3>& spacing, const std::array<double, 3>& origin,
                       NanPolicy nan, const std::string& path, const std::string& format,
                       const std::string& sourceType)
{
    // Not writable: the caller's array is never modified (a copy takes any NaN replacement).
    return denseToVolume(const_cast<float*>(values), /*writable=*/false, dims, spacing, origin,
                         nan, path, format, sourceType);
}

} // namespace vdbc
