#include "vdbc/compare/Gates.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"

#include <cmath>
#include <iomanip>
#include <sstream>

namespace vdbc {

namespace {

std::string fmt(double v)
{
    std::ostringstream s;
    s << std::setprecision(6) << v;
    return s.str();
}

void checkPercent(double p, const std::string& what)
{
    if (!(p >= 0.0 && p <= 100.0)) {
        throw UsageError(what + " " + fmt(p) + " must lie in [0, 100] (percent of the pixels)");
    }
}

void checkThreshold(double t, const std::string& what)
{
    if (!(t >= 0.0) || std::isnan(t)) {
        throw UsageError(what + " " + fmt(t) + " must be a number >= 0");
    }
}

/// The count rule: over > P % of count (in integers times 100, so that exactly P % does not
/// trip) and over > allowed
bool countTrips(const Gate& gate, uint64_t over, uint64_t count)
{
    return double(over) * 100.0 > gate.percent * double(count) && over > gate.allowed;
}

} // namespace

const char* gateLevelWord(GateLevel level)
{
    switch (level) {
    case GateLevel::Pass: return "PASS";
    case GateLevel::Warning: return "WARNING";
    case GateLevel::Failure: return "FAILURE";
    }
    return "?";
}

GateResult evaluateGate(const Gate& gate, const GateField& field)
{
    if (field.channels.empty()) throw Error("internal: gate '" + gate.text + "' has no channel");
    for (const GateChannel& c : field.channels) {
        if (!c.b) {
            throw Error("internal: gate '" + gate.text + "' channel '" + c.name + "' has no values");
        }
        if (c.a && (gate.op == GateOp::Below)) {
            throw Error("internal: gate '" + gate.text + "' compares |B - A| from below");
        }
        if (!c.a && gate.relative > 0.0) {
            throw Error("internal: gate '" + gate.text + "' has a relative threshold on one side");
        }
    }
    GateResult r;
    r.gate = gate;
    r.count = field.count;
    r.pixels = field.width > 0;
    const bool below = gate.op == GateOp::Below;
    double sum = 0.0;
    for (size_t i = 0; i < field.count; ++i) {
        bool defined = false, over = false, oneSided = false;
        double value = std::numeric_limits<double>::quiet_NaN(); // the element's finite value
        size_t valueChannel = 0;
        for (size_t c = 0; c < field.channels.size(); ++c) {
            const GateChannel& ch = field.channels[c];
            const float b = ch.b[i];
            double f;
            if (ch.a) {
                const float a = ch.a[i];
                if (std::isnan(a) && std::isnan(b)) continue; // neither side has a value
                defined = true;
                if (!std::isfinite(a) || !std::isfinite(b)) {
                    if (a == b) {
                        f = 0.0; // the same infinity on both sides
                    } else {
                        oneSided = true;
                        over = true;
                        continue;
                    }
                } else {
                    f = std::abs(double(ch.d ? ch.d[i] : b - a));
                }
                const double mean = 0.5 * (std::abs(double(a)) + std::abs(double(b)));
                const double rel = mean > 0.0 ? f / mean : 0.0;
                if (f > gate.threshold && (gate.relative <= 0.0 || rel > gate.relative)) over = true;
            } else {
                if (std::isnan(b)) continue;
                defined = true;
                f = b;
                if (below ? f < gate.threshold : f > gate.threshold) over = true;
                if (!std::isfinite(f)) continue;
            }
            if (std::isnan(value) || (below ? f < value : f > value)) {
                value = f;
                valueChannel = c;
            }
        }
        if (!defined) continue;
        ++r.defined;
        if (over) ++r.over;
        if (oneSided) ++r.oneSided;
        // A one-side-only element differs by an infinite amount (idiff: only a finite hard
        // limit trips on it)
        const double elementMax = oneSided ? std::numeric_limits<double>::infinity() : value;
        if (!below && elementMax > gate.hard) r.hardTripped = true;
        if (std::isnan(value)) continue;
        ++r.finite;
        sum += value;
        if (r.finite == 1 || value < r.min) r.min = value;
        if (r.finite == 1 || value > r.max) r.max = value;
        if (r.worstIndex < 0 || (below ? value < r.worst : value > r.worst)) {
            r.worst = value;
            r.worstIndex = int64_t(i);
            r.worstChannel = field.channels[valueChannel].name;
        }
    }
    if (r.finite > 0) r.mean = sum / double(r.finite);
    if (r.worstIndex >= 0 && field.width > 0) {
        r.worstX = int(size_t(r.worstIndex) % size_t(field.width));
        r.worstY = int(size_t(r.worstIndex) / size_t(field.width));
    }
    r.percent = r.count ? 100.0 * double(r.over) / double(r.count) : 0.0;
    r.countTripped = countTrips(gate, r.over, r.count);
    r.result = (r.countTripped || r.hardTripped) ? gate.level : GateLevel::Pass;
    return r;
}

GateResult evaluateGateCounts(const Gate& gate, uint64_t count, uint64_t over, double worst)
{
    GateResult r;
    r.gate = gate;
    r.count = r.defined = count;
    r.over = over;
    r.percent = count ? 100.0 * double(over) / double(count) : 0.0;
    r.worst = worst;
    r.max = worst;
    r.countTripped = countTrips(gate, over, count);
    r.hardTripped = gate.op == GateOp::Above && worst > gate.hard;
    r.result = (r.countTripped || r.hardTripped) ? gate.level : GateLevel::Pass;
    return r;
}

std::string GateResult::reason() const
{
    std::ostringstream s;
    s << gate.text << ": " << over << (pixels ? " pixels" : " elements") << " ("
      << std::setprecision(3) << percent << "%) " << (gate.op == GateOp::Below ? "under " : "over ")
      << fmt(gate.threshold);
    if (oneSided) s << " (" << oneSided << " on one side only)";
    if (worstIndex >= 0) {
        s << ", worst " << fmt(worst);
        if (worstX >= 0) {
            s << " at (" << worstX << ", " << worstY << ")";
        } else {
            s << " at " << worstIndex;
        }
        if (worstChannel != gate.name) s << " " << worstChannel;
    }
    if (hardTripped && !countTripped) s << ", over the hard limit " << fmt(gate.hard);
    return s.str();
}

GateLevel overallLevel(const std::vector<GateResult>& results)
{
    GateLevel level = GateLevel::Pass;
    for (const GateResult& r : results) level = std::max(level, r.result);
    return level;
}

std::string verdictLine(const std::vector<GateResult>& results)
{
    if (results.empty()) return "PASS (no gates)";
    const GateLevel level = overallLevel(results);
    if (level == GateLevel::Pass) {
        return "PASS (" + std::to_string(results.size()) + (results.size() == 1 ? " gate)" : " gates)");
    }
    std::string line = std::string(gateLevelWord(level)) + ": ";
    bool first = true;
    for (const GateResult& r : results) {
        if (r.result != level) continue;
        line += (first ? "" : "; ") + r.reason();
        first = false;
    }
    return line;
}

Gate parseMetricGate(const std::string& text, GateLevel level, const std::string& option)
{
    const std::string grammar = " (grammar NAME>VALUE or NAME<VALUE, optionally @P% with P in "
                                "[0, 100], e.g. 'tau0.volDist>2@1%')";
    const size_t op = text.find_first_of("<>");
    if (op == std::string::npos || op == 0) {
        throw UsageError(option + " '" + text + "': no metric name and comparison" + grammar);
    }
    Gate g;
    g.text = text;
    g.level = level;
    g.name = text.substr(0, op);
    g.op = text[op] == '>' ? GateOp::Above : GateOp::Below;
    std::string value = text.substr(op + 1);
    const size_t at = value.find('@');
    if (at != std::string::npos) {
        std::string p = value.substr(at + 1);
        value = value.substr(0, at);
        if (p.empty() || p.back() != '%') {
            throw UsageError(option + " '" + text + "': the percent must end in '%'" + grammar);
        }
        p.pop_back();
        if (!parseFinite(p, g.percent)) {
            throw UsageError(option + " '" + text + "': '" + p + "' is not a number" + grammar);
        }
        checkPercent(g.percent, option + " '" + text + "': percent");
    }
    if (!parseFinite(value, g.threshold)) {
        throw UsageError(option + " '" + text + "': '" + value + "' is not a number" + grammar);
    }
    return g;
}

void checkGateNames(const std::vector<Gate>& gates, const std::vector<std::string>& valid,
                    const std::string& option)
{
    for (const Gate& g : gates) {
        bool found = false;
        for (const std::string& v : valid) found = found || v == g.name;
        if (found) continue;
        std::string list;
        for (const std::string& v : valid) list += (list.empty() ? "" : ", ") + v;
        throw UsageError(option + " '" + g.text + "': unknown metric '" + g.name +
                         "'; the metrics of this run: " + list);
    }
}

std::vector<Gate> ImageGateOptions::gates() const
{
    if (!enabled) return {};
    checkThreshold(fail, "--fail");
    checkThreshold(warn, "--warn");
    checkThreshold(failRelative, "--failrelative");
    checkThreshold(warnRelative, "--warnrelative");
    checkThreshold(hardFail, "--hardfail");
    checkThreshold(hardWarn, "--hardwarn");
    checkPercent(failPercent, "--failpercent");
    checkPercent(warnPercent, "--warnpercent");
    auto gate = [](GateLevel level, const std::string& word, double t, double rel, double pct,
                   double hard, uint64_t allowed) {
        Gate g;
        g.name = "image";
        g.level = level;
        g.threshold = t;
        g.relative = rel;
        g.percent = pct;
        g.hard = hard;
        g.allowed = allowed;
        std::ostringstream s;
        s << "image --" << word << " " << fmt(t);
        if (rel > 0.0) s << " --" << word << "relative " << fmt(rel);
        if (pct > 0.0) s << " --" << word << "percent " << fmt(pct);
        if (std::isfinite(hard)) s << " --hard" << word << " " << fmt(hard);
        if (allowed > 0) s << " --allow-failures " << allowed;
        g.text = s.str();
        return g;
    };
    return {gate(GateLevel::Failure, "fail", fail, failRelative, failPercent, hardFail, allowFailures),
            gate(GateLevel::Warning, "warn", warn, warnRelative, warnPercent, hardWarn, 0)};
}

} // namespace vdbc
