#include "vdbc/cli/GateOptions.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"

namespace po = boost::program_options;

namespace vdbc {
namespace cli {

po::options_description gateOptions()
{
    po::options_description g("Gates (idiff's; exit 0 pass, 1 warning, 2 failure)");
    g.add_options()
        ("fail", po::value<double>(),
         "failure threshold of |B-A| in any of R, G, B, A at a pixel (idiff's -fail; "
         "default 1e-6 when another image option is given)")
        ("failrelative", po::value<double>(),
         "a pixel fails only if also |B-A| / mean(|A|, |B|) exceeds this (0: off)")
        ("failpercent", po::value<double>(),
         "fail only when more than this percent of the pixels are over --fail (default 0)")
        ("allow-failures", po::value<uint64_t>(),
         "... and more than this many pixels are (default 0)")
        ("hardfail", po::value<double>(), "fail when any pixel's |B-A| exceeds this")
        ("warn", po::value<double>(), "warning threshold (idiff's -warn; default 1e-6)")
        ("warnrelative", po::value<double>(), "the warning's relative threshold")
        ("warnpercent", po::value<double>(), "warn only when more than this percent are over --warn")
        ("hardwarn", po::value<double>(), "warn when any pixel's |B-A| exceeds this")
        ("fail-above", po::value<double>(),
         "alias of --fail T that also sets --warn T unless given (a run under T passes)")
        ("fail-metric", po::value<std::vector<std::string>>()->composing(),
         "failure gate on a metric, repeatable: 'tau0.volDist>2@1%' (|B-A| per pixel over 2 "
         "voxels on more than 1% of the pixels; one side only counts as over), "
         "'vec.corr.data.index<0.95' (a vector metric's value)")
        ("warn-metric", po::value<std::vector<std::string>>()->composing(),
         "warning gate on a metric, repeatable, as --fail-metric");
    return g;
}

std::vector<vdbc::Gate> gatesFromOptions(
    const po::variables_map& vm,
    const std::function<void(const std::string&, const std::string&)>& put)
{
    vdbc::ImageGateOptions img;
    auto number = [&](const char* key, double& field) {
        if (!vm.count(key)) return;
        field = vm[key].as<double>();
        img.enabled = true;
        put(key, shortest(field));
    };
    if (vm.count("fail-above")) {
        if (vm.count("fail")) {
            throw vdbc::UsageError("--fail-above is an alias of --fail: give one of them");
        }
        img.fail = img.warn = vm["fail-above"].as<double>();
        img.enabled = true;
        put("fail", shortest(img.fail));
        if (!vm.count("warn")) put("warn", shortest(img.warn));
    }
    number("fail", img.fail);
    number("failrelative", img.failRelative);
    number("failpercent", img.failPercent);
    number("hardfail", img.hardFail);
    number("warn", img.warn);
    number("warnrelative", img.warnRelative);
    number("warnpercent", img.warnPercent);
    number("hardwarn", img.hardWarn);
    if (vm.count("allow-failures")) {
        img.allowFailures = vm["allow-failures"].as<uint64_t>();
        img.enabled = true;
        put("allow-failures", std::to_string(img.allowFailures));
    }
    std::vector<vdbc::Gate> gates = img.gates();
    for (const auto& [key, level] : {std::pair<const char*, vdbc::GateLevel>{"fail-metric", vdbc::GateLevel::Failure},
                                     {"warn-metric", vdbc::GateLevel::Warning}}) {
        if (!vm.count(key)) continue;
        for (const std::string& t : vm[key].as<std::vector<std::string>>()) {
            gates.push_back(vdbc::parseMetricGate(t, level, std::string("--") + key));
            put(key, t);
        }
    }
    return gates;
}

} // namespace cli
} // namespace vdbc
