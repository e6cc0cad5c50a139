/// @file ExrIO.cpp
/// @brief Multi-channel float EXR output (OpenEXR Core, ZIP blocks compressed by libdeflate) and
/// input (OpenEXR 3).

#include "vdbc/io/ExrIO.h"

#include <thread>

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfMatrixAttribute.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/openexr.h>
#include <Imath/half.h>

#include <libdeflate.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_pipeline.h>

#include <algorithm>
#include <cstdint>
#include <vector>

#include <cerrno>
#include <cstring>
#include <set>
#include <stdexcept>

namespace vdbc {

namespace {

/// Check the Image before anything touches the disk; a malformed Image is a programming error.
void validate(const Image& image)
{
    if (image.width <= 0 || image.height <= 0) {
        throw std::invalid_argument("writeExr: image size " + std::to_string(image.width) + "x" +
                                    std::to_string(image.height) + " is empty");
    }
    std::set<std::string> names;
    for (const Channel& c : image.channels) {
        if (c.data.size() != image.pixelCount()) {
            throw std::invalid_argument("writeExr: channel '" + c.name + "' has " +
                                        std::to_string(c.data.size()) + " values, expected " +
                                        std::to_string(image.pixelCount()));
        }
        if (!names.insert(c.name).second) {
            throw std::invalid_argument("writeExr: duplicate channel '" + c.name + "'");
        }
    }
}

/// OpenEXR's ZIP_COMPRESSION block: 16 scanlines.
constexpr int kZipLines = 16;

/// One encoded block of scanlines: its first line and the chunk's bytes, bytes[0, size).
struct ZipBlock
{
    int y = 0;
    std::vector<uint8_t> bytes; ///< (kept at its largest size: no zero-fill per block)
    size_t size = 0;
};

/// Encodes blocks as OpenEXR's ZIP compressor does (ImfZip.cpp, the file format's definition
/// of ZIP_COMPRESSION): the block's scanlines one after the other, each with its channels in
/// the file's order (little-endian floats); those bytes split into the even-indexed then the
/// odd-indexed ones; each byte then replaced by its difference from the one before plus 128
/// (mod 256); then a zlib stream, here compressed by libdeflate (README: about half zlib's
/// time, for a slightly smaller file). A block that does not get smaller is stored as it is,
/// which readers recognise by its size. One encoder per thread (libdeflate's compressor is not
/// shared); its buffers are reused from block to block.
class ZipBlockEncoder
{
public:
    ZipBlockEncoder() : mCompressor(libdeflate_alloc_compressor(kLevel))
    {
        if (!mCompressor) throw std::bad_alloc();
    }
    ~ZipBlockEncoder() { libdeflate_free_compressor(mCompressor); }
    ZipBlockEncoder(const ZipBlockEncoder&) = delete;
    ZipBlockEncoder& operator=(const ZipBlockEncoder&) = delete;

    void encode(const Image& image, const std::vector<const Channel*>& channels, int y0,
                ZipBlock& out)
    {
        static_assert(sizeof(float) == sizeof(uint32_t), "EXR FLOAT channels are 32-bit");
        const int y1 = std::min(image.height, y0 + kZipLines);
        const size_t w = size_t(image.width);
        const size_t size = size_t(y1 - y0) * channels.size() * w * sizeof(float);
        grow(mSplit, size);
        grow(mDiff, size);
        // The even and the odd bytes of the scanlines' bytes. Every row holds 4w bytes, so a
        // float's bytes 0 and 2 are even, 1 and 3 odd (little-endian, as the file is: x86 and
        // every target this builds for)
        uint8_t* even = mSplit.data();
        uint8_t* odd = mSplit.data() + size / 2;
        for (int y = y0; y < y1; ++y) {
            for (const Channel* c : channels) {
                const float* row = c->data.data() + size_t(y) * w;
                for (size_t x = 0; x < w; ++x) {
                    uint32_t b;
                    std::memcpy(&b, row + x, 4);
                    const uint16_t e = uint16_t((b & 0xffu) | ((b >> 8) & 0xff00u));
                    const uint16_t o = uint16_t(((b >> 8) & 0xffu) | ((b >> 16) & 0xff00u));
                    std::memcpy(even + 2 * x, &e, 2);
                    std::memcpy(odd + 2 * x, &o, 2);
                }
                even += 2 * w;
                odd += 2 * w;
            }
        }
        // The differences
        const uint8_t* t = mSplit.data();
        uint8_t* d = mDiff.data();
        d[0] = t[0];
        for (size_t i = 1; i < size; ++i) d[i] = uint8_t(t[i] - t[i - 1] + 128u);

        out.y = y0;
        grow(out.bytes, libdeflate_zlib_compress_bound(mCompressor, size));
        out.size = libdeflate_zlib_compress(mCompressor, d, size, out.bytes.data(), out.bytes.size());
        if (out.size == 0 || out.size >= size) {
            // Stored: the scanlines' bytes as they are
            grow(out.bytes, size);
            uint8_t* p = out.bytes.data();
            for (int y = y0; y < y1; ++y) {
                for (const Channel* c : channels) {
                    std::memcpy(p, c->data.data() + size_t(y) * w, w * sizeof(float));
                    p += w * sizeof(float);
                }
            }
            out.size = size;
        }
    }

private:
    static void grow(std::vector<uint8_t>& v, size_t n)
    {
        if (v.size() < n) v.resize(n);
    }
    static constexpr int kLevel = 6; ///< libdeflate's default
    libdeflate_compressor* mCompressor;
    std::vector<uint8_t> mSplit, mDiff;
};

/// The message of the last OpenEXR Core error in this thread (its error handler's output).
thread_local std::string tLastExrError;

void recordExrError(exr_const_context_t, exr_result_t code, const char* message)
{
    tLastExrError = message ? message : exr_get_default_error_message(code);
}

/// An OpenEXR Core write context, closed (and its file removed, on error) when it goes out
/// of scope; check() turns an error code into an OutputError naming the file.
struct ExrContext
{
    explicit ExrContext(const std::string& path) : path(path) {}
    ~ExrContext()
    {
        if (ctxt) exr_finish(&ctxt);
    }
    ExrContext(const ExrContext&) = delete;
    ExrContext& operator=(const ExrContext&) = delete;

    void check(exr_result_t rv) const
    {
        if (rv == EXR_ERR_SUCCESS) return;
        throw OutputError("cannot write '" + path + "': " +
                          (tLastExrError.empty() ? std::string(exr_get_default_error_message(rv))
                                                 : tLastExrError));
    }
    void finish()
    {
        tLastExrError.clear();
        const exr_result_t rv = exr_finish(&ctxt);
        ctxt = nullptr;
        check(rv);
    }

    std::string path;
    exr_context_t ctxt = nullptr;
};

} // namespace

void writeExr(const std::string& path, const Image& image, const StringAttributes& attributes,
              int threads, ExrCompression compression)
{
    validate(image);

    // Attributes: the standard ones (those of a default header, and the part attributes
    // "type", which the Core writer sets, and "name") are reserved, and a name may appear
    // only once
    {
        const Imf::Header standard(image.width, image.height);
        std::set<std::string> attributeNames;
        for (const auto& [name, value] : attributes) {
            if (standard.find(name) != standard.end() || name == "type" || name == "name") {
                throw OutputError("cannot write '" + path + "': attribute name '" + name +
                                  "' is reserved by OpenEXR");
            }
            if (!attributeNames.insert(name).second) {
                throw OutputError("cannot write '" + path + "': duplicate attribute '" + name +
                                  "'");
            }
        }
    }

    // Channels in the file's order (by name, byte by byte, as the channel list stores them)
    std::vector<const Channel*> channels;
    for (const Channel& c : image.channels) channels.push_back(&c);
    std::sort(channels.begin(), channels.end(), [](const Channel* a, const Channel* b) {
        return std::strcmp(a->name.c_str(), b->name.c_str()) < 0;
    });

    TempFile tmp(path);
    tLastExrError.clear();
    ExrContext out(path);
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = &recordExrError;
    out.check(exr_start_write(&out.ctxt, tmp.path().c_str(), EXR_WRITE_FILE_DIRECTLY, &init));
    // Names of more than 31 bytes need the file's long-name flag (which readers older than
    // OpenEXR 1.7 lack): set, as OpenEXR's C++ writer does, only when a name needs it
    bool longNames = false;
    for (const Channel* c : channels) longNames = longNames || c->name.size() > 31;
    for (const auto& kv : attributes) longNames = longNames || kv.first.size() > 31;
    if (longNames) out.check(exr_set_longname_support(out.ctxt, 1));
    int part = 0;
    out.check(exr_add_part(out.ctxt, nullptr, EXR_STORAGE_SCANLINE, &part));
    out.check(exr_initialize_required_attr_simple(
        out.ctxt, part, image.width, image.height,
        compression == ExrCompression::None ? EXR_COMPRESSION_NONE : EXR_COMPRESSION_ZIP));
    for (const Channel* c : channels) {
        out.check(exr_add_channel(out.ctxt, part, c->name.c_str(), EXR_PIXEL_FLOAT,
                                  EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1));
    }
    for (const auto& [name, value] : attributes) {
        out.check(exr_attr_set_string(out.ctxt, part, name.c_str(), value.c_str()));
    }
    out.check(exr_write_header(out.ctxt));

    if (compression == ExrCompression::None) {
        // One chunk per scanline: its channels one after the other, in the file's order
        // (little-endian floats, as in memory on every target this builds for)
        const size_t w = size_t(image.width);
        std::vector<float> row(channels.size() * w);
        for (int y = 0; y < image.height; ++y) {
            float* p = row.data();
            for (const Channel* c : channels) {
                std::memcpy(p, c->data.data() + size_t(y) * w, w * sizeof(float));
                p += w;
            }
            out.check(exr_write_scanline_chunk(out.ctxt, part, y, row.data(),
                                               uint64_t(row.size() * sizeof(float))));
        }
        out.finish();
        tmp.commit();
        return;
    }

    // The blocks of kZipLines scanlines, encoded (ZipBlockEncoder) on up to @a threads workers
    // and written in order, so the bytes do not depend on the thread count
    const int blocks = (image.height + kZipLines - 1) / kZipLines;
    const int n = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
    auto writeBlock = [&](const ZipBlock& b) {
        out.check(exr_write_scanline_chunk(out.ctxt, part, b.y, b.bytes.data(), b.size));
    };
    if (n == 1 || blocks == 1) {
        ZipBlockEncoder encoder;
        ZipBlock b;
        for (int i = 0; i < blocks; ++i) {
            encoder.encode(image, channels, i * kZipLines, b);
            writeBlock(b);
        }
    } else {
        // At most 2n blocks in flight, each in its own slot: block i + 2n enters only after
        // block i has been written (the last stage is serial and in order)
        const size_t tokens = size_t(2 * n);
        std::vector<ZipBlock> slots(tokens);
        tbb::enumerable_thread_specific<ZipBlockEncoder> encoders;
        int next = 0;
        tbb::parallel_pipeline(
            tokens,
            tbb::make_filter<void, ZipBlock*>(
                tbb::filter_mode::serial_in_order,
                [&](tbb::flow_control& fc) -> ZipBlock* {
                    if (next == blocks) {
                        fc.stop();
                        return nullptr;
                    }
                    ZipBlock* b = &slots[size_t(next) % tokens];
                    b->y = next++ * kZipLines;
                    return b;
                }) &
                tbb::make_filter<ZipBlock*, ZipBlock*>(
                    tbb::filter_mode::parallel,
                    [&](ZipBlock* b) {
                        encoders.local().encode(image, channels, b->y, *b);
                        return b;
                    }) &
                tbb::make_filter<ZipBlock*, void>(tbb::filter_mode::serial_in_order,
                                                  [&](ZipBlock* b) { writeBlock(*b); }));
    }
    out.finish(); // the offset table; errors show here too
    tmp.commit();
}

void writeExrFile(const std::string& path, const Image& image, const ExrOptions& options,
                  const std::vector<Channel>& extra)
{
    validate(image);
    for (const Channel& c : extra) {
        if (c.data.size() != image.pixelCount() || image.find(c.name)) {
            throw std::invalid_argument("writeExrFile: extra channel '" + c.name +
                                        "' has the wrong size or a name already used");
        }
    }
    Imf::Header header(image.width, image.height);
    header.compression() = options.compression == ExrCompression::None ? Imf::NO_COMPRESSION
                                                                       : Imf::ZIP_COMPRESSION;
    std::set<std::string> names;
    for (const ExrAttribute& a : options.attributes) {
        if (header.find(a.name) != header.end() || a.name == "type" || a.name == "name") {
            throw OutputError("cannot write '" + path + "': attribute name '" + a.name +
                              "' is reserved by OpenEXR");
        }
        if (!names.insert(a.name).second) {
            throw OutputError("cannot write '" + path + "': duplicate attribute '" + a.name + "'");
        }
    }
    for (const ExrAttribute& a : options.attributes) {
        if (auto* s = std::get_if<std::string>(&a.value)) {
            header.insert(a.name, Imf::StringAttribute(*s));
        } else if (auto* i = std::get_if<int>(&a.value)) {
            header.insert(a.name, Imf::IntAttribute(*i));
        } else if (auto* f = std::get_if<float>(&a.value)) {
            header.insert(a.name, Imf::FloatAttribute(*f));
        } else {
            header.insert(a.name, Imf::M44fAttribute(std::get<Imath::M44f>(a.value)));
        }
    }
    Imf::FrameBuffer frameBuffer;
    std::vector<std::vector<half>> halves; // the HALF channels' pixels, rounded to nearest
    halves.reserve(image.channels.size() + extra.size());
    auto add = [&](const Channel& c) {
        const size_t w = size_t(image.width);
        if (options.halfChannels.count(c.name) != 0) {
            header.channels().insert(c.name, Imf::Channel(Imf::HALF));
            halves.emplace_back(c.data.begin(), c.data.end());
            frameBuffer.insert(c.name, Imf::Slice(Imf::HALF, reinterpret_cast<char*>(halves.back().data()),
                                                  sizeof(half), sizeof(half) * w));
        } else {
            header.channels().insert(c.name, Imf::Channel(Imf::FLOAT));
            frameBuffer.insert(c.name, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(c.data.data())),
                                                  sizeof(float), sizeof(float) * w));
        }
    };
    for (const Channel& c : image.channels) add(c);
    for (const Channel& c : extra) add(c);
    TempFile tmp(path);
    try {
        const int threads = options.threads > 0 ? options.threads
                                                : int(std::max(1u, std::thread::hardware_concurrency()));
        Imf::OutputFile file(tmp.path().c_str(), header, threads > 1 ? threads : 0);
        file.setFrameBuffer(frameBuffer);
        file.writePixels(image.height);
    } catch (const std::exception& e) {
        throw OutputError("cannot write '" + path + "': " + e.what());
    }
    tmp.commit();
}

std::set<std::string> defaultHalfChannels(const std::vector<std::string>& names)
{
    std::set<std::string> half;
    for (const std::string& n : names) {
        const size_t dot = n.rfind('.');
        const std::string last = dot == std::string::npos ? n : n.substr(dot + 1);
        const std::string layer = dot == std::string::npos ? "" : n.substr(0, dot);
        const bool colour = last == "R" || last == "G" || last == "B" || last == "A";
        if (colour && (layer.empty() || layer == "A" || layer == "B")) half.insert(n);
    }
    return half;
}

std::vector<Channel> topLevelRgba(const Image& image, const std::string& side)
{
    std::vector<Channel> out;
    for (const char* n : {"R", "G", "B", "A"}) {
        const Channel* src = image.find(side + "." + n);
        if (!src) throw std::invalid_argument("topLevelRgba: no channel '" + side + "." + n + "'");
        out.push_back(Channel{n, src->data});
    }
    return out;
}

std::vector<std::string> channelNames(const Image& image, const std::vector<Channel>& extra)
{
    std::vector<std::string> names;
    for (const Channel& c : image.channels) names.push_back(c.name);
    for (const Channel& c : extra) names.push_back(c.name);
    return names;
}

Image readExr(const std::string& path, StringAttributes* attributes)
{
    try {
        Imf::InputFile in(path.c_str());
        const Imf::Header& header = in.header();
        const Imath::Box2i dataWindow = header.dataWindow();

        Image image;
        image.width = dataWindow.max.x - dataWindow.min.x + 1;
        image.height = dataWindow.max.y - dataWindow.min.y + 1;

        // Create every channel first (so no pointer moves), then point the frame buffer at them
        for (auto it = header.channels().begin(); it != header.channels().end(); ++it) {
            if (it.channel().xSampling != 1 || it.channel().ySampling != 1) {
                throw InputError("cannot read '" + path + "': channel '" + it.name() +
                                 "' is subsampled, which vdbc does not support");
            }
            image.addChannel(it.name());
        }
        Imf::FrameBuffer frameBuffer;
        for (Channel& c : image.channels) {
            frameBuffer.insert(c.name, Imf::Slice::Make(Imf::FLOAT, c.data.data(), dataWindow,
                                                        sizeof(float),
                                                        sizeof(float) * size_t(image.width)));
        }
        in.setFrameBuffer(frameBuffer);
        in.readPixels(dataWindow.min.y, dataWindow.max.y);

        // String attributes, in name order
        if (attributes) {
            attributes->clear();
            for (auto it = header.begin(); it != header.end(); ++it) {
                // (OpenEXR's own part attributes are not the writer's: "type", which the
                // Core writer adds to every part, and "name")
                if (std::strcmp(it.name(), "type") == 0 || std::strcmp(it.name(), "name") == 0) continue;
                if (auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute())) {
                    attributes->emplace_back(it.name(), s->value());
                }
            }
        }
        return image;
    } catch (const InputError&) {
        throw;
    } catch (const std::exception& e) {
        throw InputError("cannot read '" + path + "': " + e.what());
    }
}

} // namespace vdbc
