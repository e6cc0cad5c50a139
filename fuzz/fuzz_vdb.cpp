/// The .vdb reader: the project's directory check and direct leaf decoder (readLeavesDirect,
/// leafRecordLength, decodeLeafValues) and OpenVDB's reader behind them. The input is a .vdb
/// file.
#include "FuzzSupport.h"

#include <vdbc/io/VolumeLoader.h>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string p = vdbc_fuzz::writeScratch("in.vdb", data, size);
    vdbc::LoadOptions o;
    o.maxVoxels = uint64_t(1) << 20;
    o.maxMemory = uint64_t(64) << 20;
    vdbc_fuzz::expectOnlyVdbcErrors([&] { vdbc::loadVolume(p, o); });
    o.levelSet = vdbc::LevelSetPolicy::Fog;
    vdbc_fuzz::expectOnlyVdbcErrors([&] { vdbc::loadVolume(p, o); });
    return 0;
}
