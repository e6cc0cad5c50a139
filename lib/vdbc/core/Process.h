/// @file Process.h
/// @brief Run an external program from an argument vector (no shell, so no quoting or
/// injection through file names), with a time limit.
#pragma once

#include <string>
#include <vector>

namespace vdbc {

struct ProcessResult
{
    bool started = false;  ///< false: the program was not found or could not be started
    bool timedOut = false; ///< killed (SIGKILL) after the time limit
    int exitCode = -1;     ///< its exit status; -1 when it did not exit normally
    std::string output;    ///< its standard output and error, interleaved
};

/// Run @a argv (argv[0] looked up in PATH) in the folder @a cwd (empty: the current one),
/// stdin from /dev/null, waiting at most @a timeoutSeconds. Never throws for the program's
/// failure: the result says what happened.
ProcessResult runProcess(const std::vector<std::string>& argv, const std::string& cwd,
                         double timeoutSeconds);

/// True when @a program is an executable file in a folder of PATH.
bool programInPath(const std::string& program);

} // namespace vdbc
