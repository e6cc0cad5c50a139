/// @file RawLoader.cpp
/// @brief loadRaw(): a headerless raw array, its layout given by --raw-dims, --raw-type and the other --raw options.

#include "vdbc/io/LoaderSupport.h"

#include <cmath>

namespace vdbc {
namespace loader {
Volume loadRaw(const std::string& path, const LoadOptions& options)
{
    if (!options.raw) {
        throw InputError(quote(path) + " is not a .vdb, .nrrd, .nhdr, .mhd or .mha file, so it is read as "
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
            throw UsageError("raw spacing must be positive and finite for " + quote(path));
        }
    }
    checkVoxelGeometry(quote(path), "--raw-spacing", src.layout.spacing, src.origin);
    return loadDense(src, options);
}

} // namespace loader
} // namespace vdbc
