/// The --config reader and the option layer behind it: the input is the config file of
/// `vdb_compare render x.vdb --config FILE -o out` (nothing is loaded or written: only
/// parseCommandLine() runs).
#include "FuzzSupport.h"

#include <vdbc/cli/Options.h>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string p = vdbc_fuzz::writeScratch("run.ini", data, size);
    for (const char* cmd : {"render", "bench"}) {
        const char* argv[] = {"vdb_compare", cmd, "x.vdb", "--config", p.c_str(), "-o", "out"};
        vdbc_fuzz::expectOnlyVdbcErrors([&] { (void)vdbc::cli::parseCommandLine(7, argv); });
    }
    return 0;
}
