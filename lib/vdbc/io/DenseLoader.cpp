/// @file DenseLoader.cpp
/// @brief loadDense() (LoaderSupport.h) and volumeFromDense(): dense arrays of any sample type
/// to a float grid, with the size, memory, decompression and byte-order checks.

#include "vdbc/io/LoaderSupport.h"

#include "vdbc/core/MemoryBudget.h"

#include "vdbc/io/DenseToGrid.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <zlib.h>

#include <climits>
#include <cmath>
#include <functional>
#include <memory>
#include <sstream>
#include <type_traits>

namespace vdbc {
namespace loader {
namespace {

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
            throw InputError(quote(path) + ": dims " + joinDims(dims, ",") + " are not all in 1 .. 2147483647");
        }
        if (!(spacing[i] > 0.0) || !std::isfinite(spacing[i]) || !std::isfinite(origin[i])) {
            throw InputError(quote(path) + ": spacing must be positive and finite and the origin finite");
        }
    }
    checkVoxelGeometry(quote(path), "the voxel size and origin", spacing, origin);
    // OpenVDB's scale maps refuse a determinant below 3e-15 (ArithmeticError, which would
    // surface as an internal error): micrometre voxels given in metres, for instance
    const double det = spacing[0] * spacing[1] * spacing[2];
    if (!(det >= 3.0 * openvdb::math::Tolerance<double>::value())) {
        std::ostringstream s;
        s << quote(path) << ": voxel size " << spacing[0] << " x " << spacing[1] << " x "
          << spacing[2] << " is too small for OpenVDB's transforms (the product of the three "
          << "spacings must be at least 3e-15); give the spacing in a smaller unit (e.g. "
          << "micrometres instead of metres)";
        throw InputError(s.str());
    }
    const size_t count = size_t(dims[0]) * size_t(dims[1]) * size_t(dims[2]);

    // One parallel pass: non-finite count, range of the finite values, any non-zero value.
    // Integer samples are all finite and are compared in their own type (loops the compiler
    // vectorises); the conversion to float is monotonic, so float(min) is the min of the
    // floats, and it maps only 0 to 0.
    ValueScan scan = tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, count, size_t(1) << 16), ValueScan(),
        [&](const tbb::blocked_range<size_t>& r, ValueScan s) {
            if constexpr (std::is_integral_v<T>) {
                T lo = values[r.begin()], hi = lo;
                for (size_t i = r.begin(); i != r.end(); ++i) {
                    lo = values[i] < lo ? values[i] : lo;
                    hi = values[i] > hi ? values[i] : hi;
                }
                s.add(static_cast<float>(lo), 0.0f);
                s.add(static_cast<float>(hi), 0.0f);
            } else {
                for (size_t i = r.begin(); i != r.end(); ++i) {
                    const float v = static_cast<float>(values[i]);
                    if (std::isfinite(v)) s.add(v, 0.0f);
                    else ++s.nonFinite;
                }
            }
            return s;
        },
        [](ValueScan a, const ValueScan& b) { a.join(b); return a; });

    // Non-finite values: refuse, or replace by 0.
    std::vector<T> copy;
    if (scan.nonFinite > 0) {
        if (nan == NanPolicy::Error) throw InputError(nonFiniteMessage(quote(path), scan.nonFinite));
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
        throw InputError(quote(path) + " has no non-background voxels (every voxel is 0)");
    }

    // Dense x-fastest array -> sparse float grid (copyFromDense's tree, tolerance 0: exactly
    // the zero voxels stay inactive background)
    const openvdb::CoordBBox bbox(openvdb::Coord(0, 0, 0),
                                  openvdb::Coord(int(dims[0] - 1), int(dims[1] - 1), int(dims[2] - 1)));
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    copyDenseToGrid(values, dims, *grid);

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

/// Check the dims and return the voxel count; @throw InputError before anything is allocated if
/// they are not positive, overflow 64 bits or exceed @a maxVoxels.
uint64_t checkedVoxelCount(const DenseSource& src, uint64_t maxVoxels, uint64_t& byteCount)
{
    const auto& d = src.layout.dims;
    const std::string where = quote(src.path) + ": " + src.layoutText;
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
    const std::string holds = quote(src.dataPath) + " holds " + std::to_string(size) + " bytes but " + src.layoutText;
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

} // namespace

Volume loadDense(const DenseSource& src, const LoadOptions& options)
{
    uint64_t needed = 0;
    const uint64_t count = checkedVoxelCount(src, options.maxVoxels, needed);
    checkRegularFile(src.dataPath, src.dataRole);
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
    memory.check("reading " + quote(src.path) + " (" + src.layoutText + ")",
                 options.maxMemory ? options.maxMemory : defaultMaxMemoryBytes(), /*usage=*/false);
    if (inFile) {
        offset = plainDataOffset(src, size, src.start, needed);
    } else {
        if (src.start > size) {
            throw InputError(quote(src.dataPath) + " ends before its data starts (byte " + std::to_string(src.start) + ")");
        }
        buffer = readBytes(src.dataPath, 0, size);
        const uint64_t begin = skipLines(buffer, src.start, src.lineSkip, quote(src.dataPath));
        if (src.compression == Compression::None) {
            offset = plainDataOffset(src, size, begin, needed);
        } else {
            // NRRD's byte skip counts decompressed bytes
            const uint64_t skip = src.layout.offset;
            const std::string kind = src.compression == Compression::Gzip ? " (gzip)" : " (zlib)";
            buffer = inflateExactly(buffer.data() + begin, static_cast<size_t>(size - begin), skip + needed,
                                    src.compression, quote(src.dataPath) + kind,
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
    default: throw InputError(quote(src.path) + ": unknown sample type");
    }
    vol.files = {src.path};
    if (src.dataPath != src.path) vol.files.push_back(src.dataPath);
    return vol;
}

} // namespace loader

Volume volumeFromDense(const float* values, const std::array<int64_t, 3>& dims,
                       const std::array<double, 3>& spacing, const std::array<double, 3>& origin,
                       NanPolicy nan, const std::string& path, const std::string& format,
                       const std::string& sourceType)
{
    // Not writable: the caller's array is never modified (a copy takes any NaN replacement).
    return loader::denseToVolume(const_cast<float*>(values), /*writable=*/false, dims, spacing, origin,
                         nan, path, format, sourceType);
}

} // namespace vdbc
