#include "vdbc/compare/RunGates.h"

#include "vdbc/core/Exceptions.h"

#include <cctype>
#include <cmath>

namespace vdbc {

namespace {

/// i for "tau<i>.<metric>", else -1
int tauIndexOf(const std::string& name)
{
    if (name.rfind("tau", 0) != 0) return -1;
    const size_t dot = name.find('.');
    if (dot == std::string::npos || dot == 3) return -1;
    int i = 0;
    for (size_t k = 3; k < dot; ++k) {
        if (!std::isdigit(static_cast<unsigned char>(name[k]))) return -1;
        i = i * 10 + (name[k] - '0');
    }
    return i;
}

const float* plane(const Image& img, const std::string& name)
{
    const Channel* c = img.find(name);
    if (!c) throw Error("internal: gated channel '" + name + "' missing");
    return c->data.data();
}

} // namespace

std::vector<std::string> gateableMetrics(const std::vector<std::string>& sideNames,
                                         const std::vector<std::string>& vectorNames)
{
    std::vector<std::string> names = sideNames;
    names.insert(names.end(), vectorNames.begin(), vectorNames.end());
    return names;
}

void validateRunGates(const std::vector<Gate>& gates, const std::vector<std::string>& sideNames,
                      const std::vector<std::string>& vectorNames)
{
    const std::vector<std::string> valid = gateableMetrics(sideNames, vectorNames);
    for (const Gate& g : gates) {
        if (g.name == "image") continue;
        const std::string option =
            g.level == GateLevel::Failure ? "--fail-metric" : "--warn-metric";
        checkGateNames({g}, valid, option);
        if (g.op == GateOp::Below && g.name.rfind("vec.", 0) != 0) {
            throw UsageError(option + " '" + g.text + "': a gate on " + g.name +
                             " reads |B - A| per pixel: use '>' (only the vec.* metrics, "
                             "which compare both sides themselves, take '<')");
        }
    }
}

std::vector<RunGateResult> evaluateRunGates(const std::vector<Gate>& gates, const Image& a,
                                            const Image& b, const Image& diff,
                                            const Image& vectors,
                                            const std::vector<std::string>& sideNames,
                                            const Camera& camera)
{
    std::vector<std::string> vectorNames;
    for (const Channel& c : vectors.channels) {
        if (c.name.rfind("vec.mask.", 0) != 0) vectorNames.push_back(c.name);
    }
    validateRunGates(gates, sideNames, vectorNames);
    bool hasTau = false;
    for (const std::string& n : sideNames) hasTau = hasTau || tauIndexOf(n) >= 0;

    std::vector<RunGateResult> out;
    for (const Gate& g : gates) {
        GateField field;
        field.count = a.pixelCount();
        field.width = a.width;
        if (g.name == "image") {
            for (const char* c : {"R", "G", "B", "A"}) {
                const std::string n(c);
                field.channels.push_back(
                    {n, plane(a, "A." + n), plane(b, "B." + n), plane(diff, "diff." + n)});
            }
        } else if (g.name.rfind("vec.", 0) == 0) {
            field.channels.push_back({g.name, nullptr, plane(vectors, g.name), nullptr});
        } else {
            field.channels.push_back({g.name, plane(a, "A." + g.name), plane(b, "B." + g.name),
                                      plane(diff, "diff." + g.name)});
        }
        RunGateResult r;
        r.result = evaluateGate(g, field);
        const int own = tauIndexOf(g.name);
        r.tau = own >= 0 ? own : (hasTau ? 0 : -1);
        if (r.tau >= 0 && r.result.worstIndex >= 0) {
            const size_t p = size_t(r.result.worstIndex);
            const WsRay ray = camera.ray(r.result.worstX, r.result.worstY);
            const std::string eye = "tau" + std::to_string(r.tau) + ".eyeDist";
            auto at = [&](const Image& side, const std::string& prefix) -> std::optional<Vec3d> {
                const Channel* c = side.find(prefix + "." + eye);
                if (!c || !std::isfinite(c->data[p])) return std::nullopt;
                return ray(double(c->data[p]));
            };
            r.worldA = at(a, "A");
            r.worldB = at(b, "B");
        }
        out.push_back(std::move(r));
    }
    return out;
}

std::vector<GateResult> gateResults(const std::vector<RunGateResult>& results)
{
    std::vector<GateResult> out;
    for (const RunGateResult& r : results) out.push_back(r.result);
    return out;
}

} // namespace vdbc
