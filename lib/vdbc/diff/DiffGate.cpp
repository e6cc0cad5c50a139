#include "vdbc/diff/DiffGate.h"

#include "vdbc/core/Exceptions.h"

#include <cmath>
#include <sstream>

namespace vdbc {

std::vector<Gate> DiffGateOptions::gates() const
{
    auto check = [](const char* option, double v, double hi) {
        if (std::isnan(v) || v < 0.0 || v > hi) {
            std::ostringstream s;
            s << option << " " << v << " is invalid: it must be a number in [0, "
              << (std::isinf(hi) ? std::string("inf") : std::to_string(int(hi))) << "]";
            throw UsageError(s.str());
        }
    };
    const double inf = std::numeric_limits<double>::infinity();
    check("--fail", fail, inf);
    check("--warn", warn, inf);
    check("--hardfail", hardFail, inf);
    check("--failpercent", failPercent, 100.0);
    check("--warnpercent", warnPercent, 100.0);
    auto gate = [](GateLevel level, const char* option, double threshold, double percent, double hard) {
        // name, text, level, op, threshold, relative, percent, allowed, hard
        return Gate{"|d|", option, level, GateOp::Above, threshold, 0.0, percent, 0, hard};
    };
    return {gate(GateLevel::Failure, "--fail", fail, failPercent, hardFail),
            gate(GateLevel::Warning, "--warn", warn, warnPercent, inf)};
}

GridGateOutcome gateGrid(const std::vector<Gate>& gates, const GridDiffResult& r)
{
    std::vector<GateResult> results;
    for (size_t i = 0; i < gates.size(); ++i) {
        results.push_back(evaluateGateCounts(gates[i], r.d.count, r.countAbove.at(i), r.d.maxAbs));
    }
    GridGateOutcome out;
    out.level = overallLevel(results);
    for (const GateResult& g : results) {
        if (g.result != out.level || out.level == GateLevel::Pass) continue;
        std::ostringstream s;
        s.precision(6);
        if (g.hardTripped) {
            s << "max |d| " << g.worst << " > --hardfail " << g.gate.hard;
        } else {
            s << g.over << " of " << g.count << " voxels have |d| > " << g.gate.text << " " << g.gate.threshold
              << " (allowed: " << g.gate.percent << " %)";
        }
        out.reason = s.str();
        break;
    }
    return out;
}

const char* diffLevelName(GateLevel level)
{
    static const char* const kNames[] = {"pass", "warn", "fail"}; // GateLevel's order
    const int i = int(level);
    return i >= 0 && i < 3 ? kNames[i] : "?";
}

} // namespace vdbc
