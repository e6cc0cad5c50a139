/// @file DiffJob.h
/// @brief `vdb_compare diff A B -o DIR`: every grid of two files compared voxel by voxel, with
/// the results as VDB grids, numbers and plots, and a pass/warn/fail level.
///
/// Inputs: two .vdb files, or volumes vdb_compare loads (raw, NRRD, MetaImage: one float grid
/// each, named "volume"). Without a grid name every grid of A is matched with B's grid of the
/// same name (A's file order, then B's grids A lacks); a grid in one file only is reported and
/// fails the gate, it is not an error. With gridA (and gridB, default gridA) exactly those two
/// grids are compared. A non-.vdb side pairs its volume with the other side's chosen grid, or
/// that file's first grid.
///
/// Files written into outDir, replaced together (written into a staging folder inside outDir,
/// then renamed one by one; a failure before the renames leaves the earlier outputs as they were):
///   diff.vdb        per compared grid NAME: NAME_diff (float, B - A, |B - A| for vectors; first
///                   in the file, so `vdb_compare render DIR/diff.vdb` shows the first grid's
///                   difference), then the masks NAME_onlyA, NAME_onlyB, NAME_valueDiffers
///                   (MaskGrid); A's transform; metadata vdbc_grid (NAME), vdbc_side (A, B or
///                   B-A) and vdbc_meaning (a sentence)
///   summary.json    schemaVersion 1: settings, per-grid results (GridDiff.h), the gate
///   histogram_NAME.png  per compared grid: |d| over [0, max |d|] in bins, bar height
///                   log10(1 + count) (summary.json has the numbers)
#pragma once

#include "vdbc/diff/DiffGate.h"
#include "vdbc/diff/GridDiff.h"
#include "vdbc/io/VolumeLoader.h"

#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace vdbc {

struct DiffJob
{
    std::string pathA, pathB;
    std::string gridA;                 ///< empty: every grid, matched by name
    std::string gridB;                 ///< empty: gridA
    LoadOptions loadA, loadB;          ///< non-.vdb inputs (raw layout, NaN policy)
    GridDiffOptions diff;              ///< thresholds are set from the gates
    DiffGateOptions gate;
    std::string outDir;
    bool writeVdbFile = true;          ///< diff.vdb
    bool writePlots = true;            ///< histogram_*.png
    std::vector<std::pair<std::string, std::string>> settingsEcho; ///< recorded in the summary
    std::function<void(const std::string&)> log;                  ///< progress lines
};

struct DiffReport
{
    int exitCode = 0;                  ///< 0 pass, 1 warning, 2 failure (DiffGate.h)
    std::vector<GridDiffResult> grids;
    std::vector<GridGateOutcome> gates; ///< one per grid
    std::string summaryJson;
    std::string table;                 ///< human-readable, for stdout
    std::vector<std::string> files;    ///< names inside outDir
};

/// @throw UsageError (options), InputError (a file missing, unreadable, not a volume, a named
/// grid missing: the message lists the grids there), OutputError (outDir not writable, or an
/// output would overwrite an input).
DiffReport runDiff(const DiffJob& job);

/// Whether @a summaryJson (a summary.json's content) is a diff's that records @a job: the same
/// inputs, options, settings and gate thresholds as runDiff(@a job) writes (a sequence's
/// --resume); false for any other or unreadable text.
bool summaryRecordsJob(const std::string& summaryJson, const DiffJob& job);

/// A name made safe for a file name: characters other than [A-Za-z0-9._-] become '_'.
std::string fileSafeName(const std::string& name);

} // namespace vdbc
