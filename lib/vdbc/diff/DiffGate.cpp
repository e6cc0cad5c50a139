#include "vdbc/diff/DiffGate.h"

#include "vdbc/core/Exceptions.h"

#include <cmath>
#include <sstream>

namespace vdbc {

void DiffGate::validate() const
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
}

const char* diffLevelName(DiffLevel level)
{
    switch (level) {
    case DiffLevel::Pass: return "pass";
    case DiffLevel::Warn: return "warn";
    case DiffLevel::Fail: return "fail";
    }
    return "?";
}

GateOutcome evaluateGate(const DiffGate& gate, uint64_t total, uint64_t failing, uint64_t warning,
                         double maxAbs)
{
    GateOutcome out;
    std::ostringstream s;
    s.precision(6);
    const double n = double(total);
    if (maxAbs > gate.hardFail) {
        out.level = DiffLevel::Fail;
        s << "max |d| " << maxAbs << " > --hardfail " << gate.hardFail;
    } else if (double(failing) > gate.failPercent / 100.0 * n) {
        out.level = DiffLevel::Fail;
        s << failing << " of " << total << " voxels have |d| > --fail " << gate.fail
          << " (allowed: " << gate.failPercent << " %)";
    } else if (double(warning) > gate.warnPercent / 100.0 * n) {
        out.level = DiffLevel::Warn;
        s << warning << " of " << total << " voxels have |d| > --warn " << gate.warn
          << " (allowed: " << gate.warnPercent << " %)";
    }
    out.reason = s.str();
    return out;
}

} // namespace vdbc
