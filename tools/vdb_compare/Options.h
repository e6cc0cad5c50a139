/// @file Options.h
/// @brief The command line and --config files (Boost.Program_options lives here only).
///
/// parseCommandLine() turns argv into a vdbc::Job, validated before any I/O, and the text of
/// the run.ini that repeats the run. Unknown options and bad values throw vdbc::UsageError.
#pragma once

#include <vdbc/bench/Bench.h>
#include <vdbc/pipeline/Pipeline.h>

#include <string>
#include <vector>

namespace vdbc_cli {

enum class Command { Compare, Render, Bench, List, Help, Version };

struct ParsedCommand
{
    Command command = Command::Help;
    std::string helpTopic;     ///< for Help
    vdbc::Job job;             ///< for Compare and Render
    vdbc::BenchJob bench;      ///< for Bench
    bool quiet = false;
    std::string runIni;        ///< effective settings in the --config format
};

/// @throw vdbc::UsageError naming the option and the valid choices.
ParsedCommand parseCommandLine(int argc, const char* const* argv);

/// Usage text for @a topic ("", "compare", "render", "list").
std::string usageText(const std::string& topic);

/// The `list` output: every algorithm with its keys and defaults, and the TF presets.
std::string listText();

} // namespace vdbc_cli
