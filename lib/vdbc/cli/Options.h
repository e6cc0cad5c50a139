/// @file Options.h
/// @brief The command line and --config files of every subcommand (Boost.Program_options lives
/// here only).
///
/// The options are declared once, in groups (input, view, integration, output, ...); each
/// subcommand takes the groups that apply to it and rejects every other option with a message
/// that names the closest valid one. A value that is not given keeps the library's default
/// (the Job, CameraSpec, BenchJob member initialisers), which is also what `help` shows.
/// parseCommandLine() turns argv into a vdbc::Job or vdbc::BenchJob and the text of the
/// run.ini that repeats the run; settings are validated by the library (runJob, runBench),
/// once. Unknown options and bad values throw vdbc::UsageError.
#pragma once

#include "vdbc/bench/Bench.h"
#include "vdbc/pipeline/Pipeline.h"

#include <string>
#include <vector>

namespace vdbc {
namespace cli {

enum class Command { Compare, Render, Bench, List, Help, Version };

struct ParsedCommand
{
    Command command = Command::Help;
    std::string helpTopic;     ///< for Help: "" (every command) or a command name
    bool helpIsError = false;  ///< Help because no command was given: usage on stderr, not 0
    vdbc::Job job;             ///< for Compare and Render
    vdbc::BenchJob bench;      ///< for Bench
    bool quiet = false;
    std::string runIni;        ///< effective settings in the --config format
};

/// @throw vdbc::UsageError naming the option, the value and the valid choices.
ParsedCommand parseCommandLine(int argc, const char* const* argv);

/// Usage text for @a topic: "" (every command, their options) or a command name (its options).
std::string usageText(const std::string& topic);

/// The `list` output: every algorithm with its keys and defaults, and the TF presets.
std::string listText();

} // namespace cli
} // namespace vdbc
