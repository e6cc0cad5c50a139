/// @file Subprocess.h
/// @brief Run an external program with an argument vector (posix_spawnp), never through a
/// shell: no argument, file name or folder name is ever parsed as shell syntax.
#pragma once

#include <string>
#include <vector>

namespace vdbc {

struct ProcessResult
{
    bool started = false; ///< the program was found and started
    int exitStatus = -1;  ///< its exit status (-1 if it did not exit normally, e.g. a signal)
    std::string output;   ///< what it wrote to stdout and stderr, interleaved
    std::string error;    ///< why it did not start (when !started)
};

/// Run @a argv[0] (looked up in PATH when it has no '/') with the arguments @a argv, in the
/// folder @a workDir (empty: the current one), stdin from /dev/null, stdout and stderr
/// captured; waits for it to end.
ProcessResult runProcess(const std::vector<std::string>& argv, const std::string& workDir = std::string());

/// Whether @a program (no '/') is an executable file in a folder of PATH.
bool programInPath(const std::string& program);

} // namespace vdbc
