/// @file VdbEdits.h
/// @brief Damaging a .vdb on purpose, at a place the file format fixes.
#pragma once

#include <fstream>
#include <string>

namespace vdbc {
namespace test {

/// XOR @a bits into the first byte of the value mask in the last leaf record of @a path, a
/// file whose last grid is a float grid written without compression (each leaf record: the
/// 64-byte value mask, the flags byte, 512 float values): voxels 0-7 of the last leaf change
/// their active state in the record but not in the topology
inline void flipLastLeafRecordMaskBits(const std::string& path, unsigned char bits)
{
    const std::streamoff record = 64 + 1 + 512 * sizeof(float);
    std::fstream io(path, std::ios::in | std::ios::out | std::ios::binary);
    io.seekg(0, std::ios::end);
    const std::streamoff last = io.tellg() - record; // the grid ends the file
    char byte = 0;
    io.seekg(last);
    io.read(&byte, 1);
    byte = char(byte ^ bits);
    io.seekp(last);
    io.write(&byte, 1);
}

} // namespace test
} // namespace vdbc
