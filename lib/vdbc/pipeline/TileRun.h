/// @file TileRun.h
/// @brief `--tile I/N` (a band of rows of one run) and `vdb_compare merge` of the bands into the
/// outputs of the whole run, bit for bit (docs/SEQUENCES.md).
///
/// A tile run renders rows [tileRows(I, N, H)) and writes into its folder tile.json (the split,
/// the run's arguments and settings, what the summary keeps of the volumes and integrators,
/// the scene's bounds) and tile.bin (its rows of every channel and hit mask as float32/bytes,
/// its hit voxels, the volumes' transforms), plus run.ini. mergeTiles() reads every band into
/// whole images and runs the stages after the render (statistics, gates, files, summary) on
/// them: the statistics are those of the whole image, so RMS, means, minima and maxima and
/// the gates' counts and percentiles are exact, and the EXR, metrics.vdb (but for its header's
/// UUID), the previews and summary.json are those one process writes.
#pragma once

#include "vdbc/pipeline/Pipeline.h"

#include <string>
#include <utility>
#include <vector>

namespace vdbc {

/// Rows [first, second) of band @a index (1..@a count) of @a height rows:
/// floor((I - 1) H / N) .. floor(I H / N)
std::pair<int, int> tileRows(int index, int count, int height);

/// What tile.json says of its run
struct TileInfo
{
    std::string dir;
    std::string command;                 ///< "compare" or "render"
    int index = 0, count = 0;
    std::vector<std::string> arguments;  ///< the run's arguments after the command name
};

/// The tile.json of @a dir. @throw InputError when it is missing or unreadable.
TileInfo readTileInfo(const std::string& dir);

/// Assemble the tiles in @a dirs into @a job's outputs (@a job: the whole run, without a tile;
/// the command line layer makes it from the tiles' arguments). @throw InputError naming the
/// folders when a tile is missing, given twice, from another split or from other settings.
Report mergeTiles(const Job& job, const std::vector<std::string>& dirs);

namespace pipeline {
struct Scene;
struct Rendered;
/// Restrict @a scene's render to @a job's band. @throw UsageError for a bad I/N.
void restrictToTile(const Job& job, Scene& scene);
/// Write @a job's tile files (an OutputSet of Job::outDir)
Report writeTile(const Job& job, const Scene& scene, const Rendered& rendered);
} // namespace pipeline

} // namespace vdbc
