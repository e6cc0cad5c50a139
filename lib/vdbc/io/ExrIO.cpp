/// @file ExrIO.cpp
/// @brief Multi-channel EXR output and input (OpenEXR 3's C++ library).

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
#include <OpenEXR/ImfThreading.h>
#include <Imath/half.h>


#include <algorithm>
#include <cstdint>
#include <vector>

#include <set>
#include <stdexcept>

namespace vdbc {

namespace {

/// Check the Image before anything touches the disk; a malformed Image is a programming error.
void validate(const Image& image)
{
    if (image.width <= 0 || image.height <= 0) {
        throw std::invalid_argument("writeExrFile: image size " + std::to_string(image.width) + "x" +
                                    std::to_string(image.height) + " is empty");
    }
    std::set<std::string> names;
    for (const Channel& c : image.channels) {
        if (c.data.size() != image.pixelCount()) {
            throw std::invalid_argument("writeExrFile: channel '" + c.name + "' has " +
                                        std::to_string(c.data.size()) + " values, expected " +
                                        std::to_string(image.pixelCount()));
        }
        if (!names.insert(c.name).second) {
            throw std::invalid_argument("writeExrFile: duplicate channel '" + c.name + "'");
        }
    }
}

} // namespace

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
        // The file's blocks of scanlines are compressed on the workers of OpenEXR's global
        // thread pool, which has none until the process gives it some: it is grown to
        // `threads` (never shrunk, so that a file another thread writes keeps its workers).
        // The bytes written do not depend on the number of workers.
        if (threads > 1 && Imf::globalThreadCount() < threads) Imf::setGlobalThreadCount(threads);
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
