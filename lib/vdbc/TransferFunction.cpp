#include "TransferFunction.h"

#include "Exceptions.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>

namespace vdbc {

namespace {

// The built-in presets, in the text format so that they document themselves
const std::map<std::string, std::string>& presets()
{
    static const std::map<std::string, std::string> sPresets = {
        // Opacity and brightness rise linearly with the value: classification commutes with
        // interpolation, so data and colour interpolation agree.
        {"linear", "0 0 0 0 0\n1 1 1 1 1\n"},
        // A soft grey ramp for dense scans: at most 10 % opacity per voxel.
        {"grey", "0 0 0 0 0\n1 1 1 1 0.1\n"},
        // Transparent low values, a blue-green-yellow-red ramp above 10 % of the range.
        {"default", "0 0 0 0 0\n"
                    "0.1 0.1 0.2 0.9 0\n"
                    "0.35 0.1 0.8 0.6 0.02\n"
                    "0.6 0.95 0.85 0.2 0.08\n"
                    "1 1 0.15 0.1 0.3\n"},
        // A sharp feature at the middle of the range (paper, Figure 6.4 situation).
        {"step", "0 1 1 1 0\n0.499 1 1 1 0\n0.501 1 0.5 0.2 0.5\n1 1 0.5 0.2 0.5\n"},
    };
    return sPresets;
}

} // namespace

TransferFunction::TransferFunction(std::vector<ControlPoint> points, std::string name)
    : mPoints(std::move(points)), mName(std::move(name))
{
    if (mPoints.empty()) throw UsageError("transfer function '" + mName + "' has no points");
    for (size_t i = 0; i < mPoints.size(); ++i) {
        const ControlPoint& p = mPoints[i];
        for (float v : {p.u, p.c.r, p.c.g, p.c.b, p.c.a}) {
            if (!(v >= 0.0f && v <= 1.0f)) {
                throw UsageError("transfer function '" + mName + "' point " +
                                 std::to_string(i + 1) + ": values must lie in [0, 1]");
            }
        }
        if (i > 0 && !(p.u > mPoints[i - 1].u)) {
            throw UsageError("transfer function '" + mName + "' point " + std::to_string(i + 1) +
                             ": positions must be strictly increasing");
        }
    }
    buildIndex();
}

std::optional<std::pair<float, float>> TransferFunction::transparentRun(float u) const
{
    // Between two points of opacity 0 operator() gives 0 + w * 0 = 0; at a point of opacity
    // 0 reached from a neighbour of opacity a, a + 1 * (0 - a) = 0: a run of such points is
    // transparent over its whole span
    const size_t n = mPoints.size();
    const float inf = std::numeric_limits<float>::infinity();
    for (size_t i = 0; i < n;) {
        if (mPoints[i].c.a != 0.0f) {
            ++i;
            continue;
        }
        size_t j = i;
        while (j + 1 < n && mPoints[j + 1].c.a == 0.0f) ++j;
        const float uA = i == 0 ? -inf : mPoints[i].u;
        const float uB = j == n - 1 ? inf : mPoints[j].u;
        if (uA <= u && u <= uB) return std::make_pair(uA, uB);
        i = j + 1;
    }
    return std::nullopt;
}

void TransferFunction::buildIndex()
{
    size_t i = std::min<size_t>(1, mPoints.size() - 1);
    for (int b = 0; b < kBins; ++b) {
        const float edge = float(b) / float(kBins);
        while (i + 1 < mPoints.size() && mPoints[i].u < edge) ++i;
        mStart[b] = uint32_t(i);
    }
}

std::string TransferFunction::toText() const
{
    std::ostringstream s;
    s << std::setprecision(9);
    for (const ControlPoint& p : mPoints) {
        s << p.u << ' ' << p.c.r << ' ' << p.c.g << ' ' << p.c.b << ' ' << p.c.a << '\n';
    }
    return s.str();
}

TransferFunction TransferFunction::parse(const std::string& text, const std::string& source)
{
    std::vector<ControlPoint> points;
    std::istringstream in(text);
    std::string line;
    int lineNo = 0;
    while (std::getline(in, line)) {
        ++lineNo;
        const std::string where = "transfer function '" + source + "' line " +
                                  std::to_string(lineNo) + " ('" + line + "')";
        if (const size_t hash = line.find('#'); hash != std::string::npos) line.erase(hash);
        std::istringstream fields(line);
        std::vector<double> v;
        std::string tok;
        while (fields >> tok) {
            char* end = nullptr;
            const double x = std::strtod(tok.c_str(), &end);
            if (end == tok.c_str() || *end != '\0') {
                throw InputError(where + ": '" + tok + "' is not a number");
            }
            v.push_back(x);
        }
        if (v.empty()) continue;
        if (v.size() != 5) {
            throw InputError(where + ": expected 5 numbers 'value r g b a', found " +
                             std::to_string(v.size()));
        }
        for (double x : v) {
            if (!(x >= 0.0 && x <= 1.0)) {
                throw InputError(where + ": every number must lie in [0, 1]");
            }
        }
        if (!points.empty() && !(float(v[0]) > points.back().u)) {
            throw InputError(where + ": positions must be strictly increasing");
        }
        points.push_back(
            ControlPoint{float(v[0]), Rgba{float(v[1]), float(v[2]), float(v[3]), float(v[4])}});
    }
    if (points.empty()) throw InputError("transfer function '" + source + "' has no points");
    return TransferFunction(std::move(points), source);
}

TransferFunction TransferFunction::fromPresetOrFile(const std::string& nameOrPath)
{
    const auto& p = presets();
    if (auto it = p.find(nameOrPath); it != p.end()) {
        TransferFunction tf = parse(it->second, it->first);
        return tf;
    }
    std::ifstream f(nameOrPath);
    if (!f) {
        std::string names;
        for (const auto& kv : p) names += (names.empty() ? "" : ", ") + kv.first;
        throw InputError("transfer function '" + nameOrPath +
                         "' is neither a built-in preset (" + names + ") nor a readable file");
    }
    std::ostringstream s;
    s << f.rdbuf();
    return parse(s.str(), nameOrPath);
}

std::vector<std::string> TransferFunction::presetNames()
{
    std::vector<std::string> names;
    for (const auto& kv : presets()) names.push_back(kv.first);
    return names;
}

} // namespace vdbc
