#include "vdbc/scene/Algorithm.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"

#include <cmath>
#include <sstream>

namespace vdbc {

const char* samplingName(Sampling s)
{
    switch (s) {
    case Sampling::Regular: return "regular";
    case Sampling::CellFace: return "cellface";
    case Sampling::ViewSlices: return "view slices";
    case Sampling::AxisSlices: return "axis slices";
    case Sampling::Splat: return "splat";
    }
    return "?";
}

const char* reconstructionName(Reconstruction r)
{
    switch (r) {
    case Reconstruction::Nearest: return "nearest";
    case Reconstruction::Trilinear: return "trilinear";
    case Reconstruction::Quadratic: return "quadratic";
    case Reconstruction::Cubic: return "cubic";
    case Reconstruction::Triangle: return "triangle";
    }
    return "?";
}

namespace {

struct Preset
{
    AlgorithmInfo info;
    AlgorithmSpec spec;
};

const std::vector<Preset>& presets()
{
    static const std::vector<Preset> sPresets = [] {
        const AlgorithmKey recon{"recon", "", "nearest | trilinear | quadratic | cubic | triangle"};
        const AlgorithmKey value{"value", "", "data (interpolate, then classify) | color "
                                              "(classify the voxels, then interpolate)"};
        const AlgorithmKey weighted{"weighted", "yes",
                                    "color: yes = opacity-weighted (interpolate a*rgb and a), "
                                    "no = interpolate r, g, b, a independently"};
        auto with = [](AlgorithmKey k, const std::string& def) {
            k.defaultValue = def;
            return k;
        };
        std::vector<Preset> p;
        AlgorithmSpec s;
        s.name = "regular";
        p.push_back({{"regular", "ray casting, regular steps from the ray's entry plus the exit",
                      {{"step", "0.5", "distance between samples in voxels (index units)"},
                       with(recon, "trilinear"), with(value, "data"), weighted}},
                     s});
        s.name = "cellface";
        s.sampling = Sampling::CellFace;
        p.push_back({{"cellface",
                      "ray casting with a sample wherever the ray crosses a cell face (DDA)",
                      {with(recon, "trilinear"), with(value, "data"), weighted}},
                     s});
        s.name = "texture";
        s.sampling = Sampling::ViewSlices;
        s.value = ValueInterp::Color;
        p.push_back({{"texture",
                      "3D-texture slicing: samples on view-aligned planes, trilinear colour "
                      "interpolation",
                      {{"step", "0.5", "slice spacing in voxels along the view direction"},
                       with(recon, "trilinear"), with(value, "color"), weighted}},
                     s});
        s.name = "shearwarp";
        s.sampling = Sampling::AxisSlices;
        p.push_back({{"shearwarp",
                      "shear-warp as a ray caster: samples on the voxel slices of the axis most "
                      "parallel to the view, bilinear colour interpolation in each slice",
                      {with(recon, "trilinear"), with(value, "color"), weighted}},
                     s});
        s.name = "projection";
        s.sampling = Sampling::CellFace;
        s.recon = Reconstruction::Triangle;
        p.push_back({{"projection",
                      "coherent projection (polygon approximation): at each cell face the ray "
                      "crosses, colours classified at the face's vertices are Gouraud-"
                      "interpolated over the face triangle",
                      {with(recon, "triangle"), with(value, "color"), weighted}},
                     s});
        s.name = "splat";
        s.sampling = Sampling::Splat;
        s.recon = Reconstruction::Trilinear; // unused: the kernel is the data model
        p.push_back({{"splat",
                      "splatting: a truncated Gaussian per voxel, one sample at the closest "
                      "approach to each voxel whose kernel the ray crosses, weighted by the "
                      "kernel's footprint",
                      {{"radius", "2", "kernel radius in voxels (truncation)"},
                       {"sigma", "0.8", "Gaussian standard deviation in voxels"}}},
                     s});
        return p;
    }();
    return sPresets;
}

double positive(const std::string& key, const std::string& value, const std::string& text)
{
    char* end = nullptr;
    const double x = std::strtod(value.c_str(), &end);
    if (end == value.c_str() || *end != '\0' || !std::isfinite(x) || !(x > 0.0)) {
        throw UsageError(key + "='" + value + "' in spec '" + text +
                         "' must be a positive number of voxels");
    }
    return x;
}

} // namespace

std::vector<AlgorithmInfo> listAlgorithms()
{
    std::vector<AlgorithmInfo> out;
    for (const Preset& p : presets()) out.push_back(p.info);
    return out;
}

std::string AlgorithmSpec::canonical() const
{
    std::ostringstream s;
    s.precision(17);
    s << name;
    if (sampling == Sampling::Splat) {
        s << ":radius=" << radius << ",sigma=" << sigma;
        return s.str();
    }
    s << ":recon=" << reconstructionName(recon)
      << ",value=" << (value == ValueInterp::Data ? "data" : "color");
    if (value == ValueInterp::Color) s << ",weighted=" << (opacityWeighted ? "yes" : "no");
    if (sampling == Sampling::Regular || sampling == Sampling::ViewSlices) s << ",step=" << step;
    return s.str();
}

AlgorithmSpec parseAlgorithmSpec(const std::string& text)
{
    // Split the name from the key=value list
    const size_t colon = text.find(':');
    const std::string name = text.substr(0, colon);
    const Preset* preset = nullptr;
    std::vector<std::string> names;
    for (const Preset& p : presets()) {
        if (p.info.name == name) preset = &p;
        names.push_back(p.info.name);
    }
    if (!preset) {
        throw UsageError("unknown algorithm '" + name + "' in spec '" + text + "'" +
                         didYouMean(name, names) + "; valid algorithms: " + join(names, ", ") +
                         " (see `vdb_compare list`)");
    }
    AlgorithmSpec spec = preset->spec;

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
        std::vector<std::string> keys;
        for (const AlgorithmKey& k : preset->info.keys) {
            known = known || k.key == key;
            keys.push_back(k.key);
        }
        if (!known) {
            throw UsageError("algorithm '" + name + "' has no key '" + key + "' (spec '" + text +
                             "')" + didYouMean(key, keys) + "; valid keys: " + join(keys, ", "));
        }
        if (eq == std::string::npos || value.empty()) {
            throw UsageError("key '" + key + "' in spec '" + text + "' needs a value (" + key +
                             "=...)");
        }
        auto invalid = [&](const std::string& valid) {
            return UsageError(key + "='" + value + "' in spec '" + text + "' is unknown; valid: " +
                              valid);
        };
        if (key == "recon") {
            if (value == "nearest") spec.recon = Reconstruction::Nearest;
            else if (value == "trilinear") spec.recon = Reconstruction::Trilinear;
            else if (value == "quadratic") spec.recon = Reconstruction::Quadratic;
            else if (value == "cubic") spec.recon = Reconstruction::Cubic;
            else if (value == "triangle") spec.recon = Reconstruction::Triangle;
            else throw invalid("nearest, trilinear, quadratic, cubic, triangle");
        } else if (key == "value") {
            if (value == "data") spec.value = ValueInterp::Data;
            else if (value == "color" || value == "colour") spec.value = ValueInterp::Color;
            else throw invalid("data, color");
        } else if (key == "weighted") {
            if (value == "yes" || value == "1" || value == "true") spec.opacityWeighted = true;
            else if (value == "no" || value == "0" || value == "false") spec.opacityWeighted = false;
            else throw invalid("yes, no");
        } else if (key == "step") {
            spec.step = positive(key, value, text);
        } else if (key == "radius") {
            spec.radius = positive(key, value, text);
        } else if (key == "sigma") {
            spec.sigma = positive(key, value, text);
        }
    }
    // The polygon approximation needs samples on cell faces
    if (spec.recon == Reconstruction::Triangle && spec.sampling != Sampling::CellFace &&
        spec.sampling != Sampling::AxisSlices) {
        throw UsageError("recon=triangle in spec '" + text +
                         "' needs samples on cell faces: use it with cellface, projection or "
                         "shearwarp");
    }
    return spec;
}

} // namespace vdbc
