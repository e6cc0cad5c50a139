/// @file VolumeLoader.cpp
/// @brief loadVolume(): the reader for a file's extension (NrrdLoader.cpp, MetaImageLoader.cpp,
/// VdbLoader.cpp, RawLoader.cpp), and the raw sample types' names and sizes.

#include "vdbc/io/VolumeLoader.h"

#include "vdbc/io/LoaderSupport.h"

#include <openvdb/io/DelayedLoadMetadata.h>

#include <filesystem>
#include <mutex>

namespace vdbc {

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
    throw UsageError("unknown raw type " + quote(name) + " (valid types: " + loader::kRawTypes + ")");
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
    // and checked by checkVdbGridData() (io/vdb/VdbStructure.h) before OpenVDB reads it
    static std::once_flag once;
    std::call_once(once, [] {
        if (openvdb::io::DelayedLoadMetadata::isRegisteredType()) {
            openvdb::io::DelayedLoadMetadata::unregisterType();
        }
    });
    checkRegularFile(path);
    const std::string ext = toLower(std::filesystem::path(path).extension().string());
    if (ext == ".vdb") return loader::loadVdb(path, options);
    if (ext == ".nrrd" || ext == ".nhdr") return loader::loadNrrd(path, options);
    if (ext == ".mhd" || ext == ".mha") return loader::loadMetaImage(path, options);
    return loader::loadRaw(path, options);
}

} // namespace vdbc
