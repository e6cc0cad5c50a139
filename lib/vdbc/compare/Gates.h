/// @file Gates.h
/// @brief Pass / warning / failure gates over per-element values (pixels of an image, voxels of
/// a grid), with the semantics of OpenImageIO's idiff; a plain engine with no image type.
///
/// A gate reads one quantity per element and counts the elements "over" its threshold:
///   - two-sided (GateChannel::a set): the difference f = |B - A| of each channel; an element
///     is over when any channel has f > threshold and, with a relative threshold r > 0, also
///     f / mean(|A|, |B|) > r (idiff's -fail/-failrelative: both must be exceeded). A channel
///     with NaN on both sides has no value there (neither side has one: not over); NaN or an
///     infinity on one side only ("one side reached the threshold, the other did not") is over
///     whatever the threshold; the same infinity on both sides matches (f = 0).
///   - one-sided (GateChannel::a null): the value v itself (a sample-vector metric, which
///     compares both sides already, or a voxel |d|); NaN has no value; over when v > threshold
///     (GateOp::Above) or v < threshold (GateOp::Below).
/// Exactly at the threshold is not over. The gate trips (yields its level, Warning or Failure)
/// when more than `percent` % of all elements are over AND more than `allowed` elements are
/// over (idiff's -failpercent and -allowfailures), or when any element's value exceeds `hard`
/// (idiff's -hardfail, GateOp::Above only; a one-side-only element exceeds every finite hard
/// limit). The run's result is the highest level of its tripped gates; no gate passes.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace vdbc {

enum class GateLevel { Pass = 0, Warning = 1, Failure = 2 };

/// "PASS", "WARNING", "FAILURE" (idiff's words)
const char* gateLevelWord(GateLevel level);

enum class GateOp { Above, Below };

struct Gate
{
    std::string name;   ///< what it reads: "image" (RGBA) or a metric channel ("tau0.volDist")
    std::string text;   ///< as given, for messages ("tau0.volDist>2@1%", "--fail 0.05")
    GateLevel level = GateLevel::Failure; ///< what the gate yields when it trips
    GateOp op = GateOp::Above;
    double threshold = 0.0;
    double relative = 0.0;  ///< two-sided only; 0: the absolute threshold alone
    double percent = 0.0;   ///< in [0, 100]
    uint64_t allowed = 0;   ///< elements over that never trip the gate by count
    double hard = std::numeric_limits<double>::infinity();
};

/// One gated channel over GateField::count elements. Arrays are read, never kept.
struct GateChannel
{
    std::string name;          ///< reported with the worst element ("R", "tau0.volDist")
    const float* a = nullptr;  ///< side A; nullptr: one-sided, b holds the value itself
    const float* b = nullptr;  ///< side B, or the value
    const float* d = nullptr;  ///< two-sided: B - A as stored (nullptr: b - a in float)
};

struct GateField
{
    size_t count = 0;  ///< elements; every channel has this many values
    int width = 0;     ///< > 0: elements are pixels, x = i % width, y = i / width (row-major)
    std::vector<GateChannel> channels;
};

/// A gate's outcome and the statistics of the values it read (the same elements).
struct GateResult
{
    Gate gate;
    GateLevel result = GateLevel::Pass;  ///< Pass or gate.level
    uint64_t count = 0;      ///< elements
    bool pixels = false;     ///< the elements are pixels (GateField::width > 0)
    uint64_t defined = 0;    ///< elements with a value on some channel
    uint64_t over = 0;       ///< elements over the threshold (one-sided ones included)
    uint64_t oneSided = 0;   ///< two-sided: elements with a value on one side only
    double percent = 0.0;    ///< 100 * over / count
    bool countTripped = false; ///< over > percent % of count and over > allowed
    bool hardTripped = false;  ///< an element's value > hard
    /// The largest finite value (GateOp::Below: the smallest), its element and channel; NaN
    /// and -1 when no element has a finite value. Ties: the first element in index order.
    double worst = std::numeric_limits<double>::quiet_NaN();
    int64_t worstIndex = -1;
    int worstX = -1, worstY = -1;
    std::string worstChannel;
    /// min, max, mean of the elements' finite values (an element's value: the largest f over
    /// its channels)
    uint64_t finite = 0;
    double min = std::numeric_limits<double>::quiet_NaN();
    double max = std::numeric_limits<double>::quiet_NaN();
    double mean = std::numeric_limits<double>::quiet_NaN();

    /// "tau0.volDist>2: 153 pixels (0.584%) over 2 (40 on one side only), worst 7.3 at (12, 40)"
    std::string reason() const;
};

/// Evaluate @a gate over @a field. @throw Error if the field's channels do not fit the gate
/// (no channel, a null array, a relative threshold or GateOp::Below on a two-sided channel).
GateResult evaluateGate(const Gate& gate, const GateField& field);

/// Evaluate @a gate from counts taken elsewhere, for element sets too large to pass as arrays (a
/// grid's voxels): @a count elements, @a over of them over the gate's threshold, @a worst the
/// largest value (NaN: none). The same count and hard rules as evaluateGate's; in the result,
/// defined = count, worst = max = @a worst, and finite, min, mean and the worst's index unset.
GateResult evaluateGateCounts(const Gate& gate, uint64_t count, uint64_t over, double worst);

/// The highest level of the tripped gates (Pass for none).
GateLevel overallLevel(const std::vector<GateResult>& results);

/// idiff's last line with the reason: "PASS (no gates)", "PASS (3 gates)", "WARNING: <reason of
/// each tripped warning gate>", "FAILURE: <reason of each tripped failure gate>" ("; " between).
std::string verdictLine(const std::vector<GateResult>& results);

/// A metric gate "NAME>VALUE[@P%]" or "NAME<VALUE[@P%]" (P in [0, 100]; VALUE finite), given
/// with @a option (for messages: "--fail-metric"). The name is not checked here (see
/// checkGateNames). @throw UsageError naming the option, the text and the grammar.
Gate parseMetricGate(const std::string& text, GateLevel level, const std::string& option);

/// @throw UsageError for a gate whose name is not in @a valid, listing the valid names.
void checkGateNames(const std::vector<Gate>& gates, const std::vector<std::string>& valid,
                    const std::string& option);

/// The image thresholds of idiff; unset fields take idiff's defaults (fail/warn 1e-6, percent
/// 0, relative 0, hard infinite, allowed 0). Any field set turns both image gates on.
struct ImageGateOptions
{
    double fail = 1e-6, warn = 1e-6;
    double failRelative = 0.0, warnRelative = 0.0;
    double failPercent = 0.0, warnPercent = 0.0;
    double hardFail = std::numeric_limits<double>::infinity();
    double hardWarn = std::numeric_limits<double>::infinity();
    uint64_t allowFailures = 0;
    bool enabled = false;

    /// The failure and warning gates on "image" (none when not enabled).
    /// @throw UsageError for a negative or non-finite threshold or a percent outside [0, 100]
    std::vector<Gate> gates() const;
};

} // namespace vdbc
