/// @file Probe.h
/// @brief The ray probe (Kim & Pang's Figure 5.1): every sample both sides take along the ray
/// of one pixel, as CSV, JSON and a plot.
///
/// probePixel() integrates the pixel's ray of each side with the same call renderSides()
/// makes (SideIntegrator::integrate with a sample record), so the records equal the render's
/// channels at that pixel bit for bit: sample count, entry and exit, and every threshold. The
/// samples are those the ray took: front to back up to the stop opacity, back to front all.
///
/// Per sample: i (0-based), eyeDist t (world distance from the eye or image plane), volDist
/// (t - entry), the world position of the sample (the camera ray at t), the reconstructed data
/// value, the classified colour r, g, b and opacity per unit a, the accumulated opacity after
/// the sample (front to back, float) and the segment length (world): t_(i+1) - t_i to the next
/// sample, 0 for the last; splats: the slab's normalised length.
#pragma once

#include "vdbc/render/Render.h"
#include "vdbc/scene/Camera.h"

#include <string>
#include <vector>

namespace vdbc {

struct ProbeSide
{
    std::string name; ///< "A", "B"
    std::string spec; ///< the algorithm's canonical spec
    std::string volume;
    RayRecord record;
    std::vector<RaySample> samples;
    std::vector<Vec3d> world; ///< world position of each sample
};

struct ProbeResult
{
    int x = 0, y = 0;
    std::vector<std::string> thresholds; ///< the threshold specs (ThresholdSpec.h), tau<i>
    bool trackThresholds = true;
    double stopOpacity = 1.0;
    std::vector<ProbeSide> sides;
};

/// Probe pixel (@a x, @a y) of every side. @a names, @a specs and @a volumes label the sides.
/// @throw UsageError when the pixel lies outside the camera's image.
ProbeResult probePixel(const std::vector<const SideIntegrator*>& sides,
                       const std::vector<std::string>& names, const std::vector<std::string>& specs,
                       const Camera& camera, const IntegratorSettings& settings, int x, int y);

/// One line per sample of every side: side,i,eyeDist,volDist,x,y,z,value,r,g,b,a,accum,segment
/// (a header line first; numbers with 17 significant digits, floats with 9).
std::string probeCsv(const ProbeResult& probe);

/// {"pixel": [x, y], "stopOpacity", "thresholds": [...], "sides": {"A": {"spec", "volume",
/// "hit", "nSamples", "entryDist", "exitDist", "color": [R, G, B, A], "tau": [{"threshold",
/// "reached", "samples", "eyeDist", "volDist"}...], "samples": {column: [...]}}}} with the
/// CSV's columns as arrays; NaN and unreached values as null.
std::string probeJson(const ProbeResult& probe);

/// Write NAME.dat and NAME.gp into @a dir (gnuplot draws NAME.png from them: data value above,
/// opacity per unit and accumulated opacity below, against the eye distance, A and B, the
/// tau crossings marked), and draw NAME.png when gnuplot is installed (run from an argument
/// vector, at most 60 s). Written files are appended to @a files. @return an empty string, or
/// why the PNG was not drawn.
std::string writeProbePlot(const ProbeResult& probe, const std::string& dir,
                           const std::string& name, std::vector<std::string>& files);

} // namespace vdbc
