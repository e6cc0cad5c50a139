/// @file Run.h
/// @brief Run the built vdb_compare tool and capture its exit code and output.
#pragma once

#include "TempDir.h"

#include <array>
#include <cstdio>
#include <string>
#include <sys/wait.h>

namespace vdbc {
namespace test {

struct RunResult
{
    int exitCode = -1;
    std::string output; ///< stdout and stderr together
};

/// Run `vdb_compare ARGS` through the shell from the source folder, with the variables
/// @a environment ("NAME=value ...") added to its environment.
inline RunResult runTool(const std::string& args, const std::string& environment = "")
{
    const std::string cmd = std::string("cd '") + VDBC_SOURCE_DIR + "' && " +
                            (environment.empty() ? "" : "env " + environment + " ") + "'" +
                            VDBC_TOOL_PATH + "' " + args + " 2>&1";
    RunResult r;
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) return r;
    std::array<char, 4096> buf;
    size_t n;
    while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
    const int status = ::pclose(p);
    r.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

} // namespace test
} // namespace vdbc
