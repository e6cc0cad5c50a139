#include "Algorithm.h"

#include "Exceptions.h"

#include <cmath>
#include <sstream>

namespace vdbc {

const char* samplingName(Sampling s)
{
    switch (s) {
    case Sampling::Regular: return "regular";
    case Sampling::CellFace: return "cellface";
    }
    return "?";
}

const char* reconstructionName(Reconstruction r)
{
    switch (r) {
    case Reconstruction::Nearest: return "nearest";
    case Reconstruction::Trilinear: return "trilinear";
    }
    return "?";
}

std::vector<AlgorithmInfo> listAlgorithms()
{
    const AlgorithmKey recon{"recon", "trilinear",
                             "reconstruction: nearest (nearest voxel centre) | trilinear"};
    return {
        {"regular",
         "ray casting with regular steps from the ray's entry into the volume, plus the exit "
         "point; data interpolation",
         {{"step", "0.5", "distance between samples, in voxels (index units along the ray)"},
          recon}},
        {"cellface",
         "ray casting with a sample wherever the ray crosses a cell face (an integer plane of "
         "index space, found with a DDA); data interpolation",
         {recon}},
    };
}

std::string AlgorithmSpec::canonical() const
{
    std::ostringstream s;
    s.precision(17);
    s << name << ":recon=" << reconstructionName(recon);
    if (sampling == Sampling::Regular) s << ",step=" << step;
    return s.str();
}

AlgorithmSpec parseAlgorithmSpec(const std::string& text)
{
    // Split the name from the key=value list
    const size_t colon = text.find(':');
    const std::string name = text.substr(0, colon);
    const auto algorithms = listAlgorithms();
    const AlgorithmInfo* info = nullptr;
    std::string names;
    for (const AlgorithmInfo& a : algorithms) {
        if (a.name == name) info = &a;
        names += (names.empty() ? "" : ", ") + a.name;
    }
    if (!info) {
        throw UsageError("unknown algorithm '" + name + "' in spec '" + text +
                         "'; valid algorithms: " + names + " (see `vdb_compare list`)");
    }
    AlgorithmSpec spec;
    spec.name = name;
    spec.sampling = name == "cellface" ? Sampling::CellFace : Sampling::Regular;

    // Apply each key=value in turn
    std::string rest = colon == std::string::npos ? "" : text.substr(colon + 1);
    for (char& c : rest) {
        if (c == ',') c = ':';
    }
    std::istringstream pairs(rest);
    std::string pair;
    while (std::getline(pairs, pair, ':')) {
        if (pair.empty()) continue;
        const size_t eq = pair.find('=');
        const std::string key = pair.substr(0, eq);
        const std::string value = eq == std::string::npos ? "" : pair.substr(eq + 1);
        bool known = false;
        std::string keys;
        for (const AlgorithmKey& k : info->keys) {
            known = known || k.key == key;
            keys += (keys.empty() ? "" : ", ") + k.key;
        }
        if (!known) {
            throw UsageError("algorithm '" + name + "' has no key '" + key + "' (spec '" + text +
                             "'); valid keys: " + keys);
        }
        if (eq == std::string::npos || value.empty()) {
            throw UsageError("key '" + key + "' in spec '" + text + "' needs a value (" + key +
                             "=...)");
        }
        if (key == "recon") {
            if (value == "nearest") spec.recon = Reconstruction::Nearest;
            else if (value == "trilinear") spec.recon = Reconstruction::Trilinear;
            else {
                throw UsageError("recon='" + value + "' in spec '" + text +
                                 "' is unknown; valid: nearest, trilinear");
            }
        } else if (key == "step") {
            char* end = nullptr;
            const double step = std::strtod(value.c_str(), &end);
            if (end == value.c_str() || *end != '\0' || !std::isfinite(step) || !(step > 0.0)) {
                throw UsageError("step='" + value + "' in spec '" + text +
                                 "' must be a positive number of voxels");
            }
            spec.step = step;
        }
    }
    return spec;
}

} // namespace vdbc
