/// NRRD header parser and data reader: the input is a .nrrd file (header and attached data, or
/// a detached header naming a file that may not exist).
#include "FuzzSupport.h"

#include <vdbc/io/VolumeLoader.h>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string p = vdbc_fuzz::writeScratch("in.nrrd", data, size);
    vdbc::LoadOptions o;
    o.maxVoxels = uint64_t(1) << 20; // small limits: the fuzzer looks for crashes, not RAM
    o.maxMemory = uint64_t(64) << 20;
    vdbc_fuzz::expectOnlyVdbcErrors([&] { vdbc::loadVolume(p, o); });
    return 0;
}
