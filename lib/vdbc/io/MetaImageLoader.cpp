/// @file MetaImageLoader.cpp
/// @brief loadMetaImage(): MetaImage (.mhd with a data file, .mha with LOCAL data), raw and zlib.

#include "vdbc/io/LoaderSupport.h"

#include <cmath>
#include <sstream>

namespace vdbc {
namespace loader {
namespace {

bool parseBool(const std::string& s, bool& out)
{
    const std::string v = toLower(s);
    if (v == "true" || v == "1") { out = true; return true; }
    if (v == "false" || v == "0") { out = false; return true; }
    return false;
}

} // namespace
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
        src.dataRole = "the data file named by " + quote(path);
    }
    if (headerSize == -1) src.dataAtEnd = true;
    else src.start += static_cast<uint64_t>(headerSize);
    src.layoutText = "the header " + quote(path) + " (DimSize " + joinDims(src.layout.dims, " ") +
                     ", ElementType " + elementType + ")";
    return loadDense(src, options);
}

} // namespace loader
} // namespace vdbc
