/// @file VectorMetrics.h
/// @brief Sample-vector metrics (Kim & Pang 1997, combined metrics): how alike are the
/// sequences of values two runs saw along the same ray?
///
/// Two images can differ because the algorithms sampled different data, or because they turned
/// the same data into colour differently. Comparing the *sample vectors* of a ray (the data
/// value, colour or opacity of every sample, in order) separates the two. This file is the pure
/// math of one ray; the renderer records the vectors and writes one channel per metric.
/// docs/METRICS.md ("Sample-vector metrics") holds the same definitions as below.
///
/// @par Metrics (over the m compared pairs (x_k, y_k), accumulated in double)
/// - `dot`: the dot product of the normalised vectors, cos θ = Σ x_k y_k / (‖x‖ ‖y‖), with
///   ‖x‖ = √(Σ x_k²) taken over the same m compared samples (not the whole ray): "normalised"
///   means each compared vector divided by its Euclidean norm. −1..1, 0..1 for non-negative
///   channels; 1 = the same shape. Invariant under scaling x → αx (α > 0), not under offsets.
/// - `corr`: Pearson's r = Σ (x_k − x̄)(y_k − ȳ) / √(Σ (x_k − x̄)² · Σ (y_k − ȳ)²), two-pass
///   (means first). −1..1. Invariant under any affine change x → αx + β (α > 0).
///
/// Both results are clamped to [−1, 1] (rounding can overshoot by an ulp).
/// @par Undefined: NaN (quiet), never an exception or a floating-point trap
/// - no sample on either side, or no compared pair (m = 0);
/// - `dot`: a compared vector that is all zeros (zero norm);
/// - `corr`: m < 2, or a compared vector whose values are all equal (zero variance; detected
///   exactly, by min = max, not by a rounded variance).
///
/// @par Variations (which pairs are compared)
/// Ray A has samples (p_i, a_i), i < n_a, ray B (q_j, b_j), j < n_b; positions are volume
/// distances from the ray's entry (world units), increasing.
/// - `index`: pairs (a_i, b_i), i = 0 … min(n_a, n_b) − 1, positions ignored.
/// - `firstN[=N]`: pairs (a_i, b_i), i = 0 … N' − 1, N' = min(N, n_a, n_b). Without N (or N = 0)
///   N' = min(n_a, n_b) and `firstN` equals `index`; it differs only when N < min(n_a, n_b).
/// - `resample-short` (the paper's variation 1): the ray with more samples, D, is resampled at
///   the sample positions of the other, S (equal counts: D = B, S = A), keeping only the S
///   positions s ≤ L_min = min(last position of A, last position of B). Pairs: S's own value and
///   D(s), where D(s) interpolates linearly between D's two neighbouring samples
///   d_k ≤ s < d_{k+1}: D(s) = v_k + (v_{k+1} − v_k)(s − d_k)/(d_{k+1} − d_k), exactly v_k at
///   a coincident position; s before D's first sample takes D's first value.
///   S samples beyond L_min (S reaches further than D) are dropped, not extrapolated.
/// - `extrapolate[=hold|zero|linear]` (the paper's variation 2; default hold): L = the larger
///   last position, M = max(n_a, n_b). The ray whose last position is smaller is extended from
///   its last position p_last to L by the rule, for positions s > p_last:
///   `hold`: its last value; `zero`: 0; `linear`: the line through its last two samples,
///   v_last + (s − p_last)(v_last − v_prev)/(p_last − p_prev), clamped to [0, 1] for every
///   channel except `data` (colour and opacity channels live in [0, 1]; data is unclamped);
///   with a single sample (or equal last two positions) `linear` falls back to `hold`.
///   Both rays are then resampled, by the linear interpolation above (before the first sample:
///   the first value), at the M equally spaced positions s_k = k·L/(M − 1), k = 0 … M − 1
///   (s_{M−1} = L exactly; M = 1: s_0 = 0). Pairs: (A(s_k), B(s_k)).
/// - `continue` (the paper's variation 2 read literally: "collects data up to the same
///   physical location"): as `extrapolate`, but the ray whose last position is smaller takes
///   its own further samples (SampleVectorView::more, the samples its ray took past the
///   vector's end) instead of a synthetic extension: those at positions ≤ L, and the first one
///   beyond L, so that linear interpolation gives its value up to L. Where its samples end
///   before L (the ray left the volume or stopped) it holds its last value. M = max of the
///   longer ray's n and the number of the continued ray's samples at positions ≤ L.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace vdbc {

/// The per-sample quantity a sample vector holds.
enum class VectorChannel {
    Data,        ///< "data": the reconstructed data value (data units)
    Red,         ///< "red": the classified colour's red
    Green,       ///< "green"
    Blue,        ///< "blue"
    Opacity,     ///< "opacity": the classified opacity of the sample
    AccumOpacity ///< "accum": the accumulated opacity of the ray at the sample
};

/// The similarity measure.
enum class VectorKind {
    Dot, ///< "dot": dot product of the normalised vectors (cosine similarity)
    Corr ///< "corr": Pearson correlation coefficient
};

/// Which pairs of samples are compared (see the file comment).
enum class VectorVariation {
    Index,         ///< "index"
    FirstN,        ///< "firstN[=N]"
    ResampleShort, ///< "resample-short"
    Extrapolate,   ///< "extrapolate[=hold|zero|linear]"
    Continue       ///< "continue": the shorter ray's own further samples up to L
};

/// How `extrapolate` extends the ray with the shorter volume distance.
enum class Extrapolation {
    Hold,  ///< "hold": the last value
    Zero,  ///< "zero": 0
    Linear ///< "linear": the line through the last two samples (clamped to [0, 1] except data)
};

/// The spelling of each enumerator in specs and channel names.
const char* vectorChannelName(VectorChannel channel);
const char* vectorKindName(VectorKind kind);
const char* extrapolationName(Extrapolation rule);

/// True for the channels whose values lie in [0, 1] (every channel except Data).
inline bool isUnitRangeChannel(VectorChannel channel) { return channel != VectorChannel::Data; }

/// One requested sample-vector metric.
struct VectorMetricSpec
{
    VectorKind kind = VectorKind::Dot;
    VectorChannel channel = VectorChannel::Data;
    VectorVariation variation = VectorVariation::Index;
    int firstN = 0;                                   ///< FirstN only; <= 0: min(n_a, n_b)
    Extrapolation extrapolation = Extrapolation::Hold; ///< Extrapolate only

    /// The channel name used in EXR, VDB (with `_` for `.`) and JSON:
    /// "vec.KIND.CHANNEL.VARIATION" with VARIATION one of `index`, `firstN` (no N), `firstN<N>`
    /// (e.g. `firstN10`), `resample-short`, `extrapolate-hold`, `extrapolate-zero`,
    /// `extrapolate-linear`, `continue`. Examples: "vec.dot.red.index", "vec.corr.data.firstN10",
    /// "vec.dot.opacity.extrapolate-hold". Only [a-z A-Z 0-9 . -] occur.
    std::string name() const;
    /// The spec text that parses back to this spec, always with all three fields:
    /// "KIND:CHANNEL:VARIATION" with VARIATION `index`, `firstN`, `firstN=N`, `resample-short`,
    /// `extrapolate=RULE` (the rule always written) or `continue`. Examples: "dot:red:index",
    /// "corr:data:firstN=10", "dot:opacity:extrapolate=hold".
    std::string canonical() const;
};

/// Equal meaning: kind, channel, variation, and firstN (FirstN only; <= 0 all alike) and the
/// extrapolation rule (Extrapolate only). a == b exactly when a.canonical() == b.canonical().
bool operator==(const VectorMetricSpec& a, const VectorMetricSpec& b);
inline bool operator!=(const VectorMetricSpec& a, const VectorMetricSpec& b) { return !(a == b); }

/// Parse a comma-separated list of metrics, each item KIND:CHANNEL[:VARIATION[=ARG]], e.g.
/// "dot:red,corr:data:resample-short,dot:opacity:extrapolate=linear,corr:green:firstN=8".
/// KIND: dot, corr. CHANNEL: data, red, green, blue, opacity, accum. VARIATION (default index):
/// index, firstN[=N] (N a whole number >= 0; 0 or none = the smaller sample count),
/// resample-short, extrapolate[=hold|zero|linear] (default hold), continue. Spelling is case-sensitive;
/// blanks around items and fields are ignored. An empty (or blank) text gives no metrics.
/// @throw UsageError naming the bad item and listing the valid choices: unknown kind, channel,
///        variation or rule, a bad N, an argument to index or resample-short, a missing
///        channel, extra fields, an empty item, or the same metric listed twice.
std::vector<VectorMetricSpec> parseVectorMetrics(const std::string& text);

/// One run's samples along one ray: @a n positions (volume distance from the ray's entry,
/// increasing, world units) and the channel's values. @a pos may be null for index and firstN.
/// `continue` alone also reads the @a more samples that follow the vector on its ray (pos and
/// values then hold n + more entries); every other variation ignores them.
struct SampleVectorView
{
    const double* pos = nullptr;
    const float* values = nullptr;
    size_t n = 0;
    size_t more = 0;
};

/// Reusable per-thread scratch for the resampled vectors: after warm-up (vectors as long as
/// the longest ray seen) computeVectorMetric allocates nothing.
struct VectorScratch
{
    std::vector<double> a, b, p;
};

/// The metric @a spec for one ray seen by runs @a a and @a b (definitions in the file comment).
/// NaN when undefined; never divides by zero, never throws (an allocation failure while growing
/// @a scratch terminates, as in any noexcept function). Values are assumed finite.
double computeVectorMetric(const VectorMetricSpec& spec, const SampleVectorView& a,
                           const SampleVectorView& b, VectorScratch& scratch) noexcept;

} // namespace vdbc
