/// @file NrrdLoader.cpp
/// @brief loadNrrd(): NRRD (.nrrd with attached data, .nhdr with a detached data file), raw and gzip encodings.

#include "vdbc/io/LoaderSupport.h"

#include <cmath>
#include <sstream>

namespace vdbc {
namespace loader {
namespace {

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

} // namespace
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
        fields.fail("encoding", "uses encoding " + quote(encoding) + ", which cannot be read (supported: raw, gzip)");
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
        src.dataRole = "the data file named by " + quote(path);
        src.start = 0;
    } else {
        if (!blankLine) {
            throw InputError(quote(path) + " has neither a 'data file:' field nor a blank line before attached data");
        }
        src.dataPath = path;
        src.start = headerEnd;
    }
    src.layoutText = "the header " + quote(path) + " (sizes " + joinDims(src.layout.dims, " ") +
                     ", type " + fields.value("type") + ")";
    return loadDense(src, options);
}

} // namespace loader
} // namespace vdbc
