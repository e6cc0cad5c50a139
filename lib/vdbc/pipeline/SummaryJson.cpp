#include "vdbc/pipeline/SummaryJson.h"

#include "vdbc/core/Text.h"

#include <cmath>
#include <map>

namespace vdbc {

namespace {

SummaryJson vec3(const Vec3d& v) { return SummaryJson::array({v[0], v[1], v[2]}); }

SummaryJson optionalVec3(const std::optional<Vec3d>& v)
{
    return v ? vec3(*v) : SummaryJson(nullptr);
}

} // namespace

SummaryJson jsonNumber(double v) { return std::isfinite(v) ? SummaryJson(v) : SummaryJson(nullptr); }

SummaryJson typedValue(const std::string& text)
{
    if (text == "true") return true;
    if (text == "false") return false;
    double v = 0.0;
    if (parseFinite(text, v)) {
        // integers stay integers ("threads": 1, not 1.0)
        if (std::floor(v) == v && std::abs(v) < 9.0e15 && text.find_first_of(".eE") == std::string::npos) {
            return SummaryJson(int64_t(v));
        }
        return SummaryJson(v);
    }
    if (text.find(',') != std::string::npos) {
        SummaryJson list = SummaryJson::array();
        size_t start = 0;
        while (true) {
            const size_t comma = text.find(',', start);
            const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
            if (!parseFinite(item, v)) return text; // not a list of numbers
            list.push_back(v);
            if (comma == std::string::npos) break;
            start = comma + 1;
        }
        return list;
    }
    return text;
}

SummaryJson specJson(const AlgorithmSpec& spec)
{
    const std::string canonical = spec.canonical();
    SummaryJson keys = SummaryJson::object();
    const size_t colon = canonical.find(':');
    if (colon != std::string::npos) {
        size_t start = colon + 1;
        while (start <= canonical.size()) {
            size_t end = canonical.find_first_of(",:", start);
            if (end == std::string::npos) end = canonical.size();
            const std::string item = canonical.substr(start, end - start);
            const size_t eq = item.find('=');
            if (eq != std::string::npos) keys[item.substr(0, eq)] = typedValue(item.substr(eq + 1));
            start = end + 1;
        }
    }
    return {{"name", spec.name}, {"canonical", canonical}, {"keys", keys}};
}

SummaryJson optionsJson(const std::vector<std::pair<std::string, std::string>>& echo)
{
    // The repeatable options are arrays however often they are given; another key given more
    // than once becomes one too
    std::map<std::string, int> times;
    for (const auto& kv : echo) ++times[kv.first];
    for (const char* key : {"volume", "threshold", "fail-metric", "warn-metric"}) times[key] += 2;
    SummaryJson out = SummaryJson::object();
    for (const auto& kv : echo) {
        SummaryJson value;
        if (kv.first == "a" || kv.first == "b") {
            value = specJson(parseAlgorithmSpec(kv.second));
        } else if (kv.first == "volume" || kv.first == "output" || kv.first == "tf" ||
                   kv.first == "grid") {
            value = kv.second; // names stay strings even when they look like numbers
        } else {
            value = typedValue(kv.second);
        }
        if (times[kv.first] > 1) {
            if (!out.contains(kv.first)) out[kv.first] = SummaryJson::array();
            out[kv.first].push_back(value);
        } else {
            out[kv.first] = value;
        }
    }
    return out;
}

SummaryJson cameraJson(const Camera& camera)
{
    const bool ortho = camera.projection() == Projection::Orthographic;
    return {{"projection", ortho ? "orthographic" : "perspective"},
            {"width", camera.width()},
            {"height", camera.height()},
            {"eye", vec3(camera.eye())},
            {"forward", vec3(camera.forward())},
            {"right", vec3(camera.right())},
            {"up", vec3(camera.up())},
            {ortho ? "halfWidth" : "tanHalfFov", camera.halfWidth()},
            {"text", camera.describe()}};
}

SummaryJson gatesJson(const std::vector<RunGateResult>& results)
{
    const std::vector<GateResult> plain = gateResults(results);
    const GateLevel level = overallLevel(plain);
    SummaryJson list = SummaryJson::array();
    for (const RunGateResult& rr : results) {
        const GateResult& r = rr.result;
        const Gate& g = r.gate;
        SummaryJson worst = {{"value", jsonNumber(r.worst)},
                             {"pixel", r.worstIndex >= 0 && r.pixels
                                           ? SummaryJson::array({r.worstX, r.worstY})
                                           : SummaryJson(nullptr)},
                             {"channel", r.worstIndex >= 0 ? SummaryJson(r.worstChannel)
                                                           : SummaryJson(nullptr)},
                             {"tau", rr.tau >= 0 ? SummaryJson(rr.tau) : SummaryJson(nullptr)},
                             {"worldA", optionalVec3(rr.worldA)},
                             {"worldB", optionalVec3(rr.worldB)}};
        list.push_back({{"text", g.text},
                        {"metric", g.name},
                        {"level", g.level == GateLevel::Failure ? "failure" : "warning"},
                        {"op", g.op == GateOp::Above ? ">" : "<"},
                        {"threshold", g.threshold},
                        {"relative", g.relative},
                        {"percentAllowed", g.percent},
                        {"allowFailures", g.allowed},
                        {"hard", jsonNumber(g.hard)},
                        {"result", gateLevelWord(r.result)},
                        {"pixels", r.count},
                        {"defined", r.defined},
                        {"over", r.over},
                        {"oneSided", r.oneSided},
                        {"percent", r.percent},
                        {"countTripped", r.countTripped},
                        {"hardTripped", r.hardTripped},
                        {"worst", worst},
                        {"stats",
                         {{"count", r.finite},
                          {"min", jsonNumber(r.min)},
                          {"max", jsonNumber(r.max)},
                          {"mean", jsonNumber(r.mean)}}}});
    }
    return {{"result", gateLevelWord(level)},
            {"exitCode", int(level)},
            {"line", verdictLine(plain)},
            {"gates", list}};
}

} // namespace vdbc
