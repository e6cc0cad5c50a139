/// @file make_volumes/main.cpp
/// @brief vdbc_make_volumes: writes the project's generated test volumes, deterministically.
///
/// Usage: vdbc_make_volumes [OUTPUT_FOLDER]   (default: volumes)
///
/// Writes, each with a sidecar .txt:
/// - marschner_lobb_41.vdb: the Marschner-Lobb signal on 41^3 samples of [-1,1]^3
///   (voxel size 0.05, voxel (0,0,0) centred at world (-1,-1,-1)), every voxel active;
/// - cube_4x4x4.vdb: a 4^3 linear ramp (x + 2y + 4z + 1)/22, voxel size 1, voxel (0,0,0) at the
///   world origin, every voxel active.
/// Both are FloatGrid "density" of class fog volume. Files are written to a temporary name and
/// renamed; the random UUID OpenVDB writes into each file header is replaced by a fixed one so
/// that regenerating gives byte-identical files.
#include <vdbc/core/AtomicFile.h>
#include <vdbc/core/Exceptions.h>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Count.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <string>

namespace {

constexpr double kPi = 3.14159265358979323846;

/// The Marschner-Lobb signal (Marschner & Lobb 1994) with f_M = 6, alpha = 0.25.
double marschnerLobb(double x, double y, double z)
{
    const double fM = 6.0, alpha = 0.25;
    const double r = std::sqrt(x * x + y * y);
    const double rho = std::cos(2.0 * kPi * fM * std::cos(kPi * r / 2.0));
    return (1.0 - std::sin(kPi * z / 2.0) + alpha * (1.0 + rho)) / (2.0 * (1.0 + alpha));
}

/// A dense FloatGrid "density" (fog volume) of n^3 voxels, every one active, value f(i, j, k).
openvdb::FloatGrid::Ptr makeDenseGrid(int n, double voxelSize, const openvdb::Vec3d& origin,
                                      const std::function<float(int, int, int)>& f)
{
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    for (int k = 0; k < n; ++k) {
        for (int j = 0; j < n; ++j) {
            for (int i = 0; i < n; ++i) {
                acc.setValueOn(openvdb::Coord(i, j, k), f(i, j, k)); // on even when tiny or 0
            }
        }
    }
    openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(voxelSize);
    xform->postTranslate(origin);
    grid->setTransform(xform);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    return grid;
}

/// Overwrite the UUID in an OpenVDB file header (36 ASCII characters right after the magic
/// number, three version numbers and the grid-offsets flag) with @a uuid, if it is there.
void fixUuid(const std::string& path, const std::string& uuid)
{
    constexpr std::streamoff kUuidOffset = 8 + 4 + 4 + 4 + 1;
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    char old[36];
    f.seekg(kUuidOffset);
    if (!f.read(old, 36)) return;
    for (int i = 0; i < 36; ++i) {
        const bool dash = (i == 8 || i == 13 || i == 18 || i == 23);
        if (dash ? old[i] != '-' : !std::isxdigit(static_cast<unsigned char>(old[i]))) return;
    }
    f.seekp(kUuidOffset);
    f.write(uuid.data(), 36);
}

/// Write @a grid to @a path through a temporary file, then a sidecar @a path.txt.
void writeVolume(const std::string& path, openvdb::FloatGrid::Ptr grid, const std::string& uuid,
                 const std::string& sidecar)
{
    {
        vdbc::TempFile tmp(path);
        openvdb::io::File file(tmp.path());
        file.write(openvdb::GridCPtrVec{grid});
        file.close();
        fixUuid(tmp.path(), uuid);
        tmp.commit();
    }
    const std::string txtPath = std::filesystem::path(path).replace_extension(".txt").string();
    const auto range = openvdb::tools::minMax(grid->tree());
    vdbc::TempFile tmp(txtPath);
    {
        std::ofstream out(tmp.path());
        out.precision(9);
        out << sidecar << "value_range: " << range.min() << " .. " << range.max()
            << " (float values in the file)\n";
        if (!out) throw vdbc::OutputError("cannot write '" + txtPath + "'");
    }
    tmp.commit();
    std::cout << "wrote " << path << " (" << grid->activeVoxelCount() << " active voxels)\n";
}

const char* kHowGenerated = "generated: build/tools/vdbc_make_volumes volumes "
                            "(source tools/make_volumes/main.cpp); deterministic, byte-identical "
                            "on regeneration (the OpenVDB header UUID is fixed)\n";

} // namespace

int main(int argc, char** argv)
{
    const std::string outDir = argc > 1 ? argv[1] : "volumes";
    if (argc > 2 || (argc == 2 && (std::strcmp(argv[1], "-h") == 0 || std::strcmp(argv[1], "--help") == 0))) {
        std::cout << "usage: vdbc_make_volumes [OUTPUT_FOLDER]   (default: volumes)\n";
        return argc > 2 ? 2 : 0;
    }
    try {
        openvdb::initialize();
        const auto join = [&](const char* name) { return (std::filesystem::path(outDir) / name).string(); };

        // Marschner-Lobb, 41^3 samples of [-1,1]^3.
        const int n = 41;
        const double h = 2.0 / (n - 1); // 0.05
        auto ml = makeDenseGrid(n, h, openvdb::Vec3d(-1.0), [&](int i, int j, int k) {
            return static_cast<float>(marschnerLobb(-1.0 + h * i, -1.0 + h * j, -1.0 + h * k));
        });
        writeVolume(join("marschner_lobb_41.vdb"), ml, "6d61726c-6f62-4134-8100-000000000041",
                    "file: marschner_lobb_41.vdb\n"
                    "dataset: Marschner-Lobb test signal (S. R. Marschner and R. J. Lobb, An "
                    "evaluation of reconstruction filters for volume rendering, IEEE Visualization 1994)\n"
                    "formula: rho(x,y,z) = [1 - sin(pi z/2) + alpha (1 + cos(2 pi f_M cos(pi r/2)))] "
                    "/ (2 (1 + alpha)), r = sqrt(x^2 + y^2), f_M = 6, alpha = 0.25\n"
                    "format: OpenVDB file, FloatGrid \"density\", class fog volume, background 0, "
                    "stored as 32-bit float\n"
                    "dims: 41 41 41 samples, all 68921 voxels active (active bbox (0,0,0) -> (40,40,40))\n"
                    "sampling: voxel (i,j,k) holds rho(-1 + 0.05 i, -1 + 0.05 j, -1 + 0.05 k), "
                    "evaluated in double and rounded to float\n"
                    "spacing: voxel size 0.05; voxel (0,0,0) centre at world (-1,-1,-1), voxel "
                    "(40,40,40) at (1,1,1)\n"
                    "formula_range: 0 .. 1\n"
                    "license: generated by this project from a published formula; no third-party data\n" +
                        std::string(kHowGenerated));

        // 4^3 linear ramp, value (x + 2y + 4z + 1) / 22 in (0, 1].
        auto cube = makeDenseGrid(4, 1.0, openvdb::Vec3d(0.0), [](int i, int j, int k) {
            return static_cast<float>((i + 2.0 * j + 4.0 * k + 1.0) / 22.0);
        });
        writeVolume(join("cube_4x4x4.vdb"), cube, "63756265-3478-4434-8100-000000000004",
                    "file: cube_4x4x4.vdb\n"
                    "dataset: 4x4x4 cube holding a linear ramp (a hand-checkable test volume)\n"
                    "formula: value(x,y,z) = (x + 2y + 4z + 1) / 22 for integer x, y, z in 0..3\n"
                    "format: OpenVDB file, FloatGrid \"density\", class fog volume, background 0, "
                    "stored as 32-bit float\n"
                    "dims: 4 4 4, all 64 voxels active (active bbox (0,0,0) -> (3,3,3))\n"
                    "spacing: voxel size 1; voxel (0,0,0) centre at world (0,0,0)\n"
                    "formula_range: 1/22 .. 1\n"
                    "license: generated by this project; no third-party data\n" +
                        std::string(kHowGenerated));
    } catch (const vdbc::Error& e) {
        std::cerr << "vdbc_make_volumes: " << e.what() << "\n";
        return 3;
    } catch (const std::exception& e) {
        std::cerr << "vdbc_make_volumes: internal error: " << e.what() << "\n";
        return 4;
    }
    return 0;
}
