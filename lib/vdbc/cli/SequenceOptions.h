/// @file SequenceOptions.h
/// @brief The options of sequences and farm runs (--frames, --missing, --resume, --plot,
/// --no-sequence-summary, --progress) and the per-frame jobs of a sequence, made by parsing
/// the command line again with the frame's volumes and -o DIR/frames/NNNN (so that each
/// frame's Job, run.ini and EXR command line are those of a single run of that frame).
#pragma once

#include "vdbc/sequence/Sequence.h"

#include <boost/program_options.hpp>

#include <optional>
#include <string>
#include <vector>

namespace vdbc {
namespace cli {

/// The group, for compare and render; diff's (@a tiles false) has no --tile (it renders no image)
boost::program_options::options_description sequenceOptions(bool tiles = true);

/// The sequence of a compare, render or diff (@a command) command line, or nullopt when no volume
/// holds a frame token and no --frames is given. @a tokens: the arguments after the command
/// name. @throw UsageError.
std::optional<SequenceJob> sequenceFromOptions(const boost::program_options::variables_map& vm,
                                               const std::string& command,
                                               const std::vector<std::string>& tokens);

struct ParsedCommand;

/// `--tile I/N` into @a job (Job::tileIndex, tileCount; Job::arguments = @a tokens).
/// @throw UsageError for a bad I/N.
void applyTile(const boost::program_options::variables_map& vm, Job& job,
               const std::vector<std::string>& tokens);

/// `vdb_compare merge DIR... -o OUT [--threads N] [--timings] [--plot LIST] [--json] [-q]`
/// (@a tokens after "merge"): tile folders (tile.json) give ParsedCommand::job, the whole run
/// made from the first tile's arguments without --tile and with -o OUT; otherwise the folders
/// are sequence folders.
ParsedCommand parseMerge(const std::vector<std::string>& tokens);

/// `vdb_compare help merge`: merge's options, as parseMerge reads them
std::string mergeOptionsText();

/// @a tokens with the output folder @a outDir (-o replaced, or added when not given)
std::vector<std::string> withOutput(const std::vector<std::string>& tokens, const std::string& outDir);

/// @a tokens without the sequence and tile options (--tile too), which change no output of a
/// frame or of the whole run (for the frames' and the merged run's command lines)
std::vector<std::string> withoutSequenceOptions(const std::vector<std::string>& tokens);

} // namespace cli
} // namespace vdbc
