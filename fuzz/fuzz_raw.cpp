/// The headerless raw loader's size logic: the first 24 bytes of the input are the layout (three
/// 16-bit dims, type, byte order, a 64-bit offset, three spacings as 16-bit exponents), the
/// rest is the file.
#include "FuzzSupport.h"

#include <vdbc/io/VolumeLoader.h>

#include <cmath>
#include <cstring>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    if (size < 24) return 0;
    vdbc::RawLayout l;
    for (int i = 0; i < 3; ++i) {
        int16_t d;
        std::memcpy(&d, data + 2 * i, 2);
        l.dims[size_t(i)] = d;
    }
    l.type = vdbc::ScalarType(data[6] % 8);
    l.endian = data[7] & 1 ? vdbc::Endian::Big : vdbc::Endian::Little;
    std::memcpy(&l.offset, data + 8, 8);
    for (int i = 0; i < 3; ++i) {
        int16_t e;
        std::memcpy(&e, data + 16 + 2 * i, 2);
        l.spacing[size_t(i)] = std::ldexp(1.0 + (data[22] & 7) / 8.0, e % 1100) * (data[23] & 1 ? -1 : 1);
    }
    const std::string p = vdbc_fuzz::writeScratch("in.raw", data + 24, size - 24);
    vdbc::LoadOptions o;
    o.raw = l;
    o.maxVoxels = uint64_t(1) << 20;
    o.maxMemory = uint64_t(64) << 20;
    vdbc_fuzz::expectOnlyVdbcErrors([&] { vdbc::loadVolume(p, o); });
    return 0;
}
