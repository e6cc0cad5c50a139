/// @file VectorMetrics.cpp
/// @brief Sample-vector metrics: spec parsing, resampling and the dot / correlation measures.
#include "vdbc/compare/VectorMetrics.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <limits>

namespace vdbc {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

const char* const kKinds = "dot, corr";
const char* const kChannels = "data, red, green, blue, opacity, accum";
const char* const kVariations = "index, firstN[=N], resample-short, extrapolate[=hold|zero|linear]";
const char* const kRules = "hold, zero, linear";
const char* const kItemForm = "KIND:CHANNEL[:VARIATION[=ARG]]";

const VectorKind kAllKinds[] = {VectorKind::Dot, VectorKind::Corr};
const VectorChannel kAllChannels[] = {VectorChannel::Data,    VectorChannel::Red,
                                      VectorChannel::Green,   VectorChannel::Blue,
                                      VectorChannel::Opacity, VectorChannel::AccumOpacity};
const Extrapolation kAllRules[] = {Extrapolation::Hold, Extrapolation::Zero,
                                   Extrapolation::Linear};

/// @a s split at every @a sep, keeping empty fields ("a:" gives "a" and "").
std::vector<std::string> split(const std::string& s, char sep)
{
    std::vector<std::string> out;
    size_t start = 0;
    for (;;) {
        const size_t at = s.find(sep, start);
        out.push_back(s.substr(start, at == std::string::npos ? std::string::npos : at - start));
        if (at == std::string::npos) break;
        start = at + 1;
    }
    return out;
}

/// The variation field of canonical() and name(): "index", "firstN", "firstN" + sep + N, ...
std::string variationText(const VectorMetricSpec& spec, const char* argSep)
{
    switch (spec.variation) {
    case VectorVariation::Index: return "index";
    case VectorVariation::FirstN:
        return spec.firstN > 0 ? "firstN" + std::string(argSep) + std::to_string(spec.firstN)
                               : std::string("firstN");
    case VectorVariation::ResampleShort: return "resample-short";
    case VectorVariation::Extrapolate:
        return "extrapolate" + std::string(*argSep ? "=" : "-") +
               extrapolationName(spec.extrapolation);
    }
    return "index";
}

/// The prefix of every parse error: the item and the whole list it came from.
std::string itemContext(const std::string& item, const std::string& text)
{
    return "vector metric '" + item + "' (in '" + text + "'): ";
}

/// Ratio num / (√sxx · √syy) clamped to [−1, 1]; NaN when either sum of squares is zero.
/// The zero test comes before any division, so no floating-point exception is raised.
double normalisedRatio(double num, double sxx, double syy)
{
    // Zero norm or zero variance: undefined
    if (sxx == 0.0 || syy == 0.0) return kNaN;
    const double denom = std::sqrt(sxx) * std::sqrt(syy);
    if (denom == 0.0 || std::isnan(denom) || std::isnan(num)) return kNaN;

    // Rounding can push |r| an ulp past 1
    const double r = num / denom;
    return r > 1.0 ? 1.0 : (r < -1.0 ? -1.0 : r);
}

/// Cosine similarity of x[0..m) and y[0..m).
template <typename X, typename Y>
double dotMetric(const X* x, const Y* y, size_t m)
{
    if (m == 0) return kNaN;
    double sxx = 0.0, syy = 0.0, sxy = 0.0;
    for (size_t k = 0; k < m; ++k) {
        const double xv = double(x[k]), yv = double(y[k]);
        sxx += xv * xv;
        syy += yv * yv;
        sxy += xv * yv;
    }
    return normalisedRatio(sxy, sxx, syy);
}

/// Pearson correlation of x[0..m) and y[0..m), two-pass (means first).
template <typename X, typename Y>
double corrMetric(const X* x, const Y* y, size_t m)
{
    if (m < 2) return kNaN;

    // First pass: sums for the means, and min/max to detect a constant vector exactly (a
    // rounded mean of equal values need not equal them, which would fake a tiny variance)
    double sx = 0.0, sy = 0.0;
    double xMin = double(x[0]), xMax = xMin, yMin = double(y[0]), yMax = yMin;
    for (size_t k = 0; k < m; ++k) {
        const double xv = double(x[k]), yv = double(y[k]);
        sx += xv;
        sy += yv;
        xMin = std::min(xMin, xv);
        xMax = std::max(xMax, xv);
        yMin = std::min(yMin, yv);
        yMax = std::max(yMax, yv);
    }
    if (xMin == xMax || yMin == yMax) return kNaN;
    const double mx = sx / double(m), my = sy / double(m);

    // Second pass: centred sums of squares and products
    double sxx = 0.0, syy = 0.0, sxy = 0.0;
    for (size_t k = 0; k < m; ++k) {
        const double dx = double(x[k]) - mx, dy = double(y[k]) - my;
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    return normalisedRatio(sxy, sxx, syy);
}

template <typename X, typename Y>
double metric(VectorKind kind, const X* x, const Y* y, size_t m)
{
    return kind == VectorKind::Dot ? dotMetric(x, y, m) : corrMetric(x, y, m);
}

/// The value of ray @a v beyond its last sample, at position @a s > p_last, by @a rule.
double extend(const SampleVectorView& v, double s, Extrapolation rule, bool clampUnit)
{
    const double last = double(v.values[v.n - 1]);
    switch (rule) {
    case Extrapolation::Hold: return last;
    case Extrapolation::Zero: return 0.0;
    case Extrapolation::Linear: {
        // The line through the last two samples; one sample or a zero-length last segment
        // has no slope: hold
        if (v.n < 2) return last;
        const double dp = v.pos[v.n - 1] - v.pos[v.n - 2];
        if (!(dp > 0.0)) return last;
        const double slope = (last - double(v.values[v.n - 2])) / dp;
        const double value = last + (s - v.pos[v.n - 1]) * slope;
        if (!clampUnit) return value;
        return value < 0.0 ? 0.0 : (value > 1.0 ? 1.0 : value);
    }
    }
    return last;
}

/// Ray @a v at the positions q[0..m) (increasing), by linear interpolation between the two
/// neighbouring samples p_k <= s < p_{k+1} (exact at a sample position); before the first
/// sample its first value, after the last sample the extension @a rule.
void resampleAt(const SampleVectorView& v, const double* q, size_t m, double* out,
                Extrapolation rule, bool clampUnit)
{
    size_t k = 0; // the last sample with p_k <= s, found by a forward walk
    for (size_t i = 0; i < m; ++i) {
        const double s = q[i];
        if (s < v.pos[k]) k = 0; // only for non-increasing queries
        while (k + 1 < v.n && v.pos[k + 1] <= s) ++k;

        if (s <= v.pos[0] && k == 0) {
            // At or before the first sample
            out[i] = double(v.values[0]);
        } else if (k + 1 == v.n) {
            // At or after the last sample
            out[i] = s == v.pos[k] ? double(v.values[k]) : extend(v, s, rule, clampUnit);
        } else {
            // Inside segment k: p_k <= s < p_{k+1}, so the denominator is positive
            const double p0 = v.pos[k], p1 = v.pos[k + 1];
            const double v0 = double(v.values[k]), v1 = double(v.values[k + 1]);
            out[i] = v0 + (v1 - v0) * ((s - p0) / (p1 - p0));
        }
    }
}

} // namespace

const char* vectorChannelName(VectorChannel channel)
{
    switch (channel) {
    case VectorChannel::Data: return "data";
    case VectorChannel::Red: return "red";
    case VectorChannel::Green: return "green";
    case VectorChannel::Blue: return "blue";
    case VectorChannel::Opacity: return "opacity";
    case VectorChannel::AccumOpacity: return "accum";
    }
    return "data";
}

const char* vectorKindName(VectorKind kind) { return kind == VectorKind::Dot ? "dot" : "corr"; }

const char* extrapolationName(Extrapolation rule)
{
    switch (rule) {
    case Extrapolation::Hold: return "hold";
    case Extrapolation::Zero: return "zero";
    case Extrapolation::Linear: return "linear";
    }
    return "hold";
}

std::string VectorMetricSpec::name() const
{
    return std::string("vec.") + vectorKindName(kind) + "." + vectorChannelName(channel) + "." +
           variationText(*this, "");
}

std::string VectorMetricSpec::canonical() const
{
    return std::string(vectorKindName(kind)) + ":" + vectorChannelName(channel) + ":" +
           variationText(*this, "=");
}

bool operator==(const VectorMetricSpec& a, const VectorMetricSpec& b)
{
    if (a.kind != b.kind || a.channel != b.channel || a.variation != b.variation) return false;
    if (a.variation == VectorVariation::FirstN) {
        return std::max(a.firstN, 0) == std::max(b.firstN, 0);
    }
    if (a.variation == VectorVariation::Extrapolate) return a.extrapolation == b.extrapolation;
    return true;
}

std::vector<VectorMetricSpec> parseVectorMetrics(const std::string& text)
{
    std::vector<VectorMetricSpec> specs;
    std::vector<std::string> given; // the item text of each spec, for the duplicate message
    if (trim(text).empty()) return specs;

    const std::vector<std::string> items = split(text, ',');
    for (size_t index = 0; index < items.size(); ++index) {
        const std::string item = trim(items[index]);
        if (item.empty()) {
            throw UsageError("vector metric list '" + text + "' has an empty item (number " +
                             std::to_string(index + 1) + "); each item is " + kItemForm +
                             " with KIND one of " + kKinds + ", CHANNEL one of " + kChannels +
                             ", VARIATION one of " + kVariations);
        }
        const std::string where = itemContext(item, text);

        // Fields: kind, channel, optional variation
        std::vector<std::string> fields = split(item, ':');
        for (std::string& f : fields) f = trim(f);
        if (fields.size() < 2) {
            throw UsageError(where + "needs a channel: " + kItemForm + "; valid channels: " +
                             kChannels);
        }
        if (fields.size() > 3) {
            throw UsageError(where + "has more than three fields: " + kItemForm +
                             "; valid variations: " + kVariations);
        }
        VectorMetricSpec spec;

        // Kind
        bool found = false;
        for (VectorKind k : kAllKinds) {
            if (fields[0] == vectorKindName(k)) spec.kind = k, found = true;
        }
        if (!found) {
            throw UsageError(where + "unknown kind '" + fields[0] + "'; valid kinds: " + kKinds);
        }

        // Channel
        found = false;
        for (VectorChannel c : kAllChannels) {
            if (fields[1] == vectorChannelName(c)) spec.channel = c, found = true;
        }
        if (!found) {
            throw UsageError(where + "unknown channel '" + fields[1] + "'; valid channels: " +
                             kChannels);
        }

        // Variation and its argument
        if (fields.size() == 3) {
            const std::string& field = fields[2];
            const size_t eq = field.find('=');
            const std::string var = trim(field.substr(0, eq));
            const bool hasArg = eq != std::string::npos;
            const std::string arg = hasArg ? trim(field.substr(eq + 1)) : std::string();
            if (var == "index" || var == "resample-short") {
                if (hasArg) {
                    throw UsageError(where + "variation '" + var +
                                     "' takes no argument; valid variations: " + kVariations);
                }
                spec.variation =
                    var == "index" ? VectorVariation::Index : VectorVariation::ResampleShort;
            } else if (var == "firstN") {
                spec.variation = VectorVariation::FirstN;
                if (hasArg) {
                    // A whole number 0..INT_MAX, digits only
                    long long n = 0;
                    bool ok = !arg.empty() && arg.size() <= 10;
                    for (char c : arg) {
                        ok = ok && c >= '0' && c <= '9';
                        if (ok) n = n * 10 + (c - '0');
                    }
                    if (!ok || n > INT_MAX) {
                        throw UsageError(where + "bad N '" + arg +
                                         "' for firstN: N must be a whole number 0.." +
                                         std::to_string(INT_MAX) +
                                         " (firstN or firstN=0: the smaller sample count)");
                    }
                    spec.firstN = int(n);
                }
            } else if (var == "extrapolate") {
                spec.variation = VectorVariation::Extrapolate;
                if (hasArg) {
                    found = false;
                    for (Extrapolation r : kAllRules) {
                        if (arg == extrapolationName(r)) spec.extrapolation = r, found = true;
                    }
                    if (!found) {
                        throw UsageError(where + "unknown extrapolation rule '" + arg +
                                         "'; valid rules: " + kRules);
                    }
                }
            } else {
                throw UsageError(where + "unknown variation '" + var +
                                 "'; valid variations: " + kVariations);
            }
        }

        // The same metric twice would give two channels of one name
        for (size_t i = 0; i < specs.size(); ++i) {
            if (specs[i] == spec) {
                throw UsageError(where + "is listed twice (also as '" + given[i] +
                                 "'); both mean " + spec.canonical());
            }
        }
        specs.push_back(spec);
        given.push_back(item);
    }
    return specs;
}

double computeVectorMetric(const VectorMetricSpec& spec, const SampleVectorView& a,
                           const SampleVectorView& b, VectorScratch& scratch) noexcept
{
    if (a.n == 0 || b.n == 0 || !a.values || !b.values) return kNaN;
    const size_t nMin = std::min(a.n, b.n);

    switch (spec.variation) {
    case VectorVariation::Index: return metric(spec.kind, a.values, b.values, nMin);

    case VectorVariation::FirstN: {
        const size_t m = spec.firstN > 0 ? std::min(nMin, size_t(spec.firstN)) : nMin;
        return metric(spec.kind, a.values, b.values, m);
    }

    case VectorVariation::ResampleShort: {
        if (!a.pos || !b.pos) return kNaN;

        // D (more samples; B on a tie) is resampled at S's positions up to the shorter
        // volume distance
        const bool bDense = b.n >= a.n;
        const SampleVectorView& s = bDense ? a : b;
        const SampleVectorView& d = bDense ? b : a;
        const double lMin = std::min(a.pos[a.n - 1], b.pos[b.n - 1]);
        size_t m = 0;
        while (m < s.n && s.pos[m] <= lMin) ++m;
        if (m == 0) return kNaN;
        scratch.a.resize(m);
        resampleAt(d, s.pos, m, scratch.a.data(), Extrapolation::Hold, false);

        // Keep the pair order (A, B)
        return bDense ? metric(spec.kind, s.values, scratch.a.data(), m)
                      : metric(spec.kind, scratch.a.data(), s.values, m);
    }

    case VectorVariation::Extrapolate: {
        if (!a.pos || !b.pos) return kNaN;

        // M equally spaced positions over [0, L]; the last one exactly L
        const double l = std::max(a.pos[a.n - 1], b.pos[b.n - 1]);
        const size_t m = std::max(a.n, b.n);
        scratch.p.resize(m);
        for (size_t k = 0; k < m; ++k) {
            scratch.p[k] = k + 1 == m ? (m == 1 ? 0.0 : l) : l * double(k) / double(m - 1);
        }

        // Only the shorter ray has positions past its last sample, so only it is extended
        const bool clampUnit = isUnitRangeChannel(spec.channel);
        scratch.a.resize(m);
        scratch.b.resize(m);
        resampleAt(a, scratch.p.data(), m, scratch.a.data(), spec.extrapolation, clampUnit);
        resampleAt(b, scratch.p.data(), m, scratch.b.data(), spec.extrapolation, clampUnit);
        return metric(spec.kind, scratch.a.data(), scratch.b.data(), m);
    }
    }
    return kNaN;
}

} // namespace vdbc
