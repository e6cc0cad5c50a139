/// @file Sequence.h
/// @brief A comparison, render or grid diff over a frame sequence: one runJob (runDiff) per
/// frame, one frame in memory at a time, into DIR/frames/NNNN/ (each frame's files exactly as a single run with
/// that frame's volumes and -o DIR/frames/NNNN writes them), then the sequence summary
/// DIR/sequence.json, sequence.csv and sequence.png (docs/SEQUENCES.md).
///
/// Exit code: the worst frame's (0 pass, 1 warning, 2 failure). A frame missing on a side is
/// an InputError naming the frames before any frame runs, unless MissingPolicy::Skip records
/// them. With resume, a frame whose folder holds a summary.json and a run.ini equal to the one
/// this run would write is not run again: its summary is read back.
#pragma once

#include "vdbc/diff/DiffJob.h"
#include "vdbc/pipeline/Pipeline.h"
#include "vdbc/sequence/FramePattern.h"
#include "vdbc/sequence/Progress.h"

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace vdbc {

enum class MissingPolicy { Error, Skip };

struct SequenceJob
{
    bool compare = true;          ///< compare (else render)
    /// Side A's and B's pattern or plain path (a plain path is used for every frame); B empty:
    /// no second volume
    std::string volumeA, volumeB;
    std::optional<std::vector<int>> frames; ///< --frames; default: every frame found on disk
    MissingPolicy missing = MissingPolicy::Error;
    bool resume = false;
    bool writeSummary = true;     ///< sequence.json/csv/png (off: farm chunks, merged later)
    /// The columns of sequence.csv plotted in sequence.png (empty: image.rms and image.maxAbs
    /// for compare, A.A.mean for render)
    std::vector<std::string> plot;
    std::string outDir;
    ProgressMode progress = ProgressMode::None;
    std::function<void(const std::string&)> progressOut; ///< where the meter prints
    std::function<void(const std::string&)> log;         ///< messages (stderr)
    /// The Job of one frame: a single run of volumes @a a, @a b (b empty: none) into @a outDir,
    /// as the command line would make it (run.ini, the EXR's command line included)
    std::function<Job(int frame, const std::string& a, const std::string& b, const std::string& outDir)>
        frameJob;
    /// A `diff` sequence: set instead of frameJob, the DiffJob of one frame as the command line
    /// would make it (resume: a frame whose summary.json records the same job, summaryRecordsJob())
    std::function<DiffJob(int frame, const std::string& a, const std::string& b, const std::string& outDir)>
        frameDiffJob;
};

struct SequenceReport
{
    int exitCode = 0;
    std::string verdict;       ///< the last line of stdout
    std::string table;         ///< one line per frame
    std::string sequenceJson;  ///< the content of sequence.json
    std::vector<int> framesRun, framesResumed, framesMissing;
};

/// The folder of frame @a frame below a sequence's output folder: "frames/0042" (4 digits at
/// least).
std::string frameFolder(int frame);

/// @throw UsageError (frames, patterns), InputError (missing frames, a frame's input),
/// OutputError; a frame's error names the frame.
SequenceReport runSequence(const SequenceJob& job);

/// Rebuild DIR/sequence.json, .csv and .png of @a outDir from every DIR/frames/NNNN/summary.json
/// (the frames written by many processes with writeSummary off). @a plot as SequenceJob::plot.
/// @throw InputError when there is no frame folder or a summary cannot be read.
SequenceReport summariseSequenceFolder(const std::string& outDir, const std::vector<std::string>& plot);

/// `vdb_compare merge DIR... -o OUT` of sequence folders: every DIR/frames/NNNN/ copied into
/// OUT/frames/ (a folder that is OUT stays as it is; a frame already in OUT is replaced), then
/// summariseSequenceFolder(OUT). @throw InputError when two folders hold the same frame or a
/// folder holds no frames/, OutputError when a copy fails.
SequenceReport mergeSequenceFolders(const std::vector<std::string>& dirs, const std::string& outDir,
                                    const std::vector<std::string>& plot);

} // namespace vdbc
