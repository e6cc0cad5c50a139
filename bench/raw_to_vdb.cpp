/// @file raw_to_vdb.cpp
/// @brief Benchmark helper: convert any volume vdb_compare reads into a .vdb for vdb_render.
///
///     raw_to_vdb IN OUT.vdb [--raw-dims X,Y,Z --raw-type T] [--raw-spacing SX,SY,SZ]
///                [--normalize] [--name density]
///     raw_to_vdb IN --info [--raw-dims ... --raw-type ...]     (memory report only, no output)
///     raw_to_vdb IN --dense OUT.raw [raw options]   (the domain as a dense f32 array, for VTK)
///
/// The volume is loaded with vdbc::loadVolume, exactly as `vdb_compare` loads it (same topology:
/// zero voxels of a raw array are inactive background), so the grid memory printed here is the
/// grid memory of a vdb_compare run on the same input. --normalize maps the values linearly so
/// that the value range [min(min, background), max(max, background)] becomes [0, 1]: vdb_render
/// has no transfer function and uses the value as density, so a density in 0..1 makes its
/// absorption/scattering coefficients per-voxel extinctions (see docs/BENCHMARKS.md).
///
/// --dense writes the voxels of the volume's domain (isBBox) as little-endian f32, x fastest, then
/// y, then z, and prints denseDims, denseOrigin (the world position of the box's first voxel) and
/// denseSpacing (the voxel size; the transform must be scales and a translation).
///
/// Prints key=value lines: activeVoxels, leafCount, memUsage (bytes), indexBBox, valueMin,
/// valueMax, background.
#include "ArgList.h"

#include <vdbc/core/Exceptions.h>
#include <vdbc/io/VolumeLoader.h>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/ValueTransformer.h>

#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

using vdbc_bench::parseList;

int usage()
{
    std::cerr << "usage: raw_to_vdb IN OUT.vdb [--raw-dims X,Y,Z --raw-type u8|u16|f32|...]\n"
                 "                  [--raw-spacing SX,SY,SZ] [--normalize] [--name NAME]\n"
                 "       raw_to_vdb IN --info [raw options]\n"
                 "       raw_to_vdb IN --dense OUT.raw [raw options]\n";
    return 2;
}

} // namespace

int main(int argc, char** argv)
{
    try {
        std::vector<std::string> pos;
        vdbc::LoadOptions load;
        vdbc::RawLayout raw;
        bool haveDims = false, normalize = false, info = false;
        std::string name = "density", dense;
        for (int i = 1; i < argc; ++i) {
            const std::string a = argv[i];
            auto next = [&]() -> std::string {
                if (i + 1 >= argc) throw vdbc::UsageError(a + " needs a value");
                return argv[++i];
            };
            if (a == "--raw-dims") {
                raw.dims = parseList<int64_t, 3>(next(), "--raw-dims");
                haveDims = true;
            } else if (a == "--raw-type") {
                raw.type = vdbc::parseScalarType(next());
            } else if (a == "--raw-spacing") {
                raw.spacing = parseList<double, 3>(next(), "--raw-spacing");
            } else if (a == "--normalize") {
                normalize = true;
            } else if (a == "--info") {
                info = true;
            } else if (a == "--dense") {
                dense = next();
                info = true;
            } else if (a == "--name") {
                name = next();
            } else if (!a.empty() && a[0] == '-') {
                return usage();
            } else {
                pos.push_back(a);
            }
        }
        if (pos.size() != (info ? 1u : 2u)) return usage();
        if (haveDims) load.raw = raw;

        const vdbc::Volume vol = vdbc::loadVolume(pos[0], load);
        openvdb::FloatGrid::Ptr grid = vol.grid;
        const auto& lo = vol.isBBox.min();
        const auto& hi = vol.isBBox.max();
        std::cout << "activeVoxels=" << grid->activeVoxelCount() << "\n"
                  << "leafCount=" << grid->tree().leafCount() << "\n"
                  << "memUsage=" << grid->memUsage() << "\n"
                  << "indexBBox=" << lo.x() << "," << lo.y() << "," << lo.z() << ","
                  << hi.x() << "," << hi.y() << "," << hi.z() << "\n"
                  << "valueMin=" << vol.minValue << "\n"
                  << "valueMax=" << vol.maxValue << "\n"
                  << "background=" << grid->background() << "\n";
        if (!dense.empty()) {
            const openvdb::math::Transform& xf = grid->transform();
            if (!xf.isLinear() || !xf.baseMap()->getAffineMap()->isScaleTranslate())
                throw vdbc::InputError("--dense needs a transform of scales and a translation");
            // LayoutXYZ: x fastest, then y, then z, as the raw file
            openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> box(vol.isBBox);
            openvdb::tools::copyToDense(*grid, box);
            const openvdb::Coord d = vol.isBBox.dim();
            std::ofstream f(dense, std::ios::binary);
            f.write(reinterpret_cast<const char*>(box.data()), std::streamsize(box.valueCount() * sizeof(float)));
            if (!f) throw vdbc::OutputError("cannot write " + dense);
            const openvdb::Vec3d o = xf.indexToWorld(lo), s3 = xf.voxelSize();
            std::cout.precision(17);
            std::cout << "denseDims=" << d.x() << "," << d.y() << "," << d.z() << "\n"
                      << "denseOrigin=" << o.x() << "," << o.y() << "," << o.z() << "\n"
                      << "denseSpacing=" << s3.x() << "," << s3.y() << "," << s3.z() << "\n";
        }
        if (info) return 0;

        if (normalize) {
            const float bg = grid->background();
            const float vlo = std::min(vol.minValue, bg), vhi = std::max(vol.maxValue, bg);
            if (!(vhi > vlo)) throw vdbc::InputError("constant volume: cannot normalise");
            const float inv = 1.0f / (vhi - vlo);
            // Every stored value (active, inactive and tiles) and the background
            openvdb::tools::foreach(grid->beginValueAll(),
                                    [=](const openvdb::FloatGrid::ValueAllIter& it) {
                                        it.setValue((*it - vlo) * inv);
                                    });
            grid->tree().root().setBackground((bg - vlo) * inv, /*updateChildNodes=*/false);
            std::cout << "normalized=" << vlo << ".." << vhi << " -> 0..1\n";
        }
        grid->setName(name);
        grid->setGridClass(openvdb::GRID_FOG_VOLUME);
        openvdb::io::File file(pos[1]);
        openvdb::GridPtrVec grids{grid};
        file.write(grids);
        file.close();
        std::cout << "wrote=" << pos[1] << "\n";
        return 0;
    } catch (const std::exception& e) {
        std::cerr << "raw_to_vdb: " << e.what() << "\n";
        return 2;
    }
}
