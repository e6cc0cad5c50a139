/// @file ProbeRun.h
/// @brief The `probe` command: the job's scene and integrators, as for compare, and the ray
/// of one pixel written as probe.csv, probe.json and probe.png (report/Probe.h).
#pragma once

#include "vdbc/pipeline/Pipeline.h"

namespace vdbc {

/// Probe pixel (@a x, @a y) of @a job (compare: both sides; render: side A): load, resolve
/// the scene and build the integrators as runJob does, then integrate that one ray per side
/// and write probe.csv, probe.json, probe.gp, probe.dat, probe.png (with gnuplot) and
/// Job::extraFiles into Job::outDir. Report::table lists each side's counts, entry and exit
/// and thresholds. @throw UsageError (also for a pixel outside the image), InputError,
/// OutputError.
Report runProbe(const Job& job, int x, int y);

} // namespace vdbc
