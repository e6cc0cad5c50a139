/// @file ExrIO.cpp
/// @brief Multi-channel float EXR output and input with OpenEXR 3.

#include "ExrIO.h"

#include <thread>

#include "AtomicFile.h"
#include "Exceptions.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStdIO.h>
#include <OpenEXR/ImfStringAttribute.h>

#include <cerrno>
#include <cstring>
#include <fstream>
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

} // namespace

void writeExr(const std::string& path, const Image& image, const StringAttributes& attributes,
              int threads)
{
    validate(image);

    // Header: data window = display window = [0,w-1]x[0,h-1], scanlines, ZIP. No attribute that
    // depends on time, host or threads is added, so the same Image gives the same bytes.
    Imf::Header header(image.width, image.height);
    header.compression() = Imf::ZIP_COMPRESSION;
    header.lineOrder() = Imf::INCREASING_Y;

    Imf::FrameBuffer frameBuffer;
    const size_t xStride = sizeof(float);
    const size_t yStride = sizeof(float) * size_t(image.width);

    TempFile tmp(path);
    std::ofstream os;
    try {
        // Attributes: the standard ones are reserved, and a name may appear only once
        std::set<std::string> attributeNames;
        for (const auto& [name, value] : attributes) {
            if (header.find(name) != header.end()) {
                throw OutputError("cannot write '" + path + "': attribute name '" + name +
                                  "' is reserved by OpenEXR");
            }
            if (!attributeNames.insert(name).second) {
                throw OutputError("cannot write '" + path + "': duplicate attribute '" + name +
                                  "'");
            }
            header.insert(name, Imf::StringAttribute(value));
        }

        // One FLOAT channel per Image channel, read straight from the planar data
        for (const Channel& c : image.channels) {
            header.channels().insert(c.name, Imf::Channel(Imf::FLOAT));
            frameBuffer.insert(c.name, Imf::Slice(Imf::FLOAT,
                                                  reinterpret_cast<char*>(
                                                      const_cast<float*>(c.data.data())),
                                                  xStride, yStride));
        }

        os.open(tmp.path(), std::ios::binary | std::ios::trunc);
        if (!os) throw OutputError("cannot write '" + path + "': " + std::strerror(errno));
        {
            Imf::StdOFStream stream(os, tmp.path().c_str());
            // OpenEXR's worker threads beside the caller (0: the caller alone), from its global
            // pool, which the application sizes (Imf::setGlobalThreadCount; the tool's main)
            const int n = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
            Imf::OutputFile out(stream, header, n > 1 ? n : 0);
            out.setFrameBuffer(frameBuffer);
            out.writePixels(image.height);
        } // the OutputFile destructor writes the line offset table: errors show on the stream
        os.close();
        if (os.fail()) {
            throw OutputError("cannot write '" + path + "': error while writing the file");
        }
    } catch (const OutputError&) {
        throw;
    } catch (const std::exception& e) {
        throw OutputError("cannot write '" + path + "': " + e.what());
    }
    tmp.commit();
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
