/// The loaders of header formats and .vdb files: the input is written as the file
/// FUZZ_FILE_NAME and read by loadVolume() (compiled once per format, fuzz/CMakeLists.txt):
///   fuzz_nrrd  "in.nrrd": the NRRD header parser, attached or detached data, raw and gzip
///   fuzz_mhd   "in.mha":  the MetaImage header parser, LOCAL data, zlib
///   fuzz_vdb   "in.vdb":  the structure check (io/vdb/VdbStructure.h) and OpenVDB's eager
///              reader behind it, as density and as a level set converted to fog
#include "FuzzSupport.h"

#include <vdbc/io/VolumeLoader.h>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string p = vdbc_fuzz::writeScratch(FUZZ_FILE_NAME, data, size);
    vdbc::LoadOptions o;
    o.maxVoxels = uint64_t(1) << 20; // small limits: the fuzzer looks for crashes, not RAM
    o.maxMemory = uint64_t(64) << 20;
    vdbc_fuzz::expectOnlyVdbcErrors([&] { vdbc::loadVolume(p, o); });
#ifdef FUZZ_ALSO_FOG
    o.levelSet = vdbc::LevelSetPolicy::Fog;
    vdbc_fuzz::expectOnlyVdbcErrors([&] { vdbc::loadVolume(p, o); });
#endif
    return 0;
}
