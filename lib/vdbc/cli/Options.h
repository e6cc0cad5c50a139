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
#include "vdbc/diff/DiffJob.h"
#include "vdbc/pipeline/Pipeline.h"
#include "vdbc/sequence/Sequence.h"

#include <optional>

#include <string>
#include <vector>

namespace vdbc {
namespace cli {

enum class Command { Compare, Render, Probe, Bench, Diff, List, Help, Version, Merge };

struct ParsedCommand
{
    Command command = Command::Help;
    std::string helpTopic;     ///< for Help: "" (every command) or a command name
    bool helpIsError = false;  ///< Help because no command was given: usage on stderr, not 0
    vdbc::Job job;             ///< for Compare, Render and Probe
    int probeX = 0, probeY = 0; ///< for Probe: --pixel X,Y
    vdbc::BenchJob bench;      ///< for Bench
    vdbc::DiffJob diff;        ///< for Diff
    bool quiet = false;
    bool json = false;         ///< --json: the summary on stdout, nothing else
    std::string runIni;        ///< effective settings in the --config format
    std::string progress = "auto"; ///< --progress (Progress.h: parseProgressMode)
    /// compare, render of a frame sequence (a volume pattern, --frames): its frames' jobs; job
    /// is then unset
    std::optional<vdbc::SequenceJob> sequence;
    /// merge: the folders, the output folder; tile folders (then job is the whole run) or
    /// sequence folders (their frames, then the sequence summary with the columns of plot)
    std::vector<std::string> mergeDirs;
    std::string mergeOut;
    bool mergeTiles = false;
    std::vector<std::string> plot;
};

/// @throw vdbc::UsageError naming the option, the value and the valid choices.
ParsedCommand parseCommandLine(int argc, const char* const* argv);

/// Usage text for @a topic: "" (every command, their options) or a command name (its options).
std::string usageText(const std::string& topic);

/// The `list` output: every algorithm with its keys and defaults, and the TF presets.
std::string listText();

} // namespace cli
} // namespace vdbc
