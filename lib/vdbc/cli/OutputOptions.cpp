/// @file OutputOptions.cpp
/// @brief --exr-float, --vdb-images, --colormap, --preview-range, --sheet, --height-field,
/// --scatter, --no-plots (OutputOptions.h).

#include "vdbc/cli/OutputOptions.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"
#include "vdbc/io/Preview.h"

#include <iomanip>
#include <set>
#include <sstream>

namespace po = boost::program_options;

namespace vdbc {
namespace cli {

namespace {

/// "a,b,c" -> {a, b, c}; empty items refused.
std::vector<std::string> nameList(const std::string& text, const std::string& option)
{
    std::vector<std::string> out;
    std::istringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
        if (item.empty()) throw UsageError("--" + option + " '" + text + "': an empty name (expected NAME[,NAME...], e.g. tau0.volDist,nSamples)");
        out.push_back(item);
    }
    if (out.empty()) throw UsageError("--" + option + " needs NAME[,NAME...], e.g. tau0.volDist");
    return out;
}

} // namespace

void addOutputOptions(po::options_description& desc)
{
    desc.add_options()
        ("exr-float", po::bool_switch(),
         "colour channels of compare.exr / render.exr as 32-bit float (default: half; metrics "
         "are always float)")
        ("vdb-images", po::bool_switch(),
         "metrics.vdb also holds every 2D metric image as a grid (z = 0, pixel space); by default "
         "it holds only the 3D hit grids in the volume's transform")
        ("colormap", po::value<std::string>()->default_value("viridis"),
         "colour map of the metric pictures: viridis | magma | coolwarm | rainbow (rainbow: to "
         "reproduce the paper); differences always use coolwarm")
        ("preview-range", po::value<std::vector<std::string>>()->composing(),
         "NAME=LO,HI: the colour-bar range of channel NAME's pictures (tau0.volDist: A and B; "
         "diff.tau0.volDist: B - A; diff.luminance); repeatable")
        ("sheet", po::value<std::string>(),
         "LIST of channels (tau0.volDist,nSamples): preview/sheet.png, one labelled figure: "
         "A | B | B - A, then each channel for A, B and B - A with colour bars")
        ("height-field", po::value<std::string>(),
         "LIST of channels drawn as shaded height fields (the paper's Figure 6.3 d): "
         "preview/heightfield.A.NAME.png, heightfield.B.NAME.png")
        ("scatter", po::value<std::string>(),
         "channel of the A-vs-B scatter plot preview/scatter.NAME.png (default tau0.volDist)")
        ("no-plots", po::bool_switch(),
         "compare: no histograms of the differences (preview/hist.diff.*.png) nor scatter plot");
}

void applyOutputOptions(const po::variables_map& vm, OutputSettings& out)
{
    auto on = [&](const char* key) { return vm.count(key) && vm[key].as<bool>(); };
    out.exrFloat = on("exr-float");
    out.vdbImages = on("vdb-images");
    if (vm.count("colormap")) out.colormap = parseColorMap(vm["colormap"].as<std::string>());
    if (vm.count("preview-range")) {
        for (const std::string& r : vm["preview-range"].as<std::vector<std::string>>()) {
            out.previewRanges.push_back(parsePreviewRange(r));
        }
    }
    if (vm.count("sheet")) out.sheet = nameList(vm["sheet"].as<std::string>(), "sheet");
    if (vm.count("height-field")) {
        out.heightFields = nameList(vm["height-field"].as<std::string>(), "height-field");
    }
    if (vm.count("scatter")) out.scatter = vm["scatter"].as<std::string>();
    out.plots = !on("no-plots");
}

void echoOutputOptions(const OutputSettings& out,
                       const std::function<void(const std::string&, const std::string&)>& put)
{
    const OutputSettings defaults;
    if (out.exrFloat) put("exr-float", "true");
    if (out.vdbImages) put("vdb-images", "true");
    if (out.colormap != defaults.colormap) put("colormap", colorMapName(out.colormap));
    for (const auto& r : out.previewRanges) {
        put("preview-range", r.first + "=" + shortest(r.second.first) + "," + shortest(r.second.second));
    }
    if (!out.sheet.empty()) put("sheet", join(out.sheet, ","));
    if (!out.heightFields.empty()) put("height-field", join(out.heightFields, ","));
    if (!out.scatter.empty()) put("scatter", out.scatter);
    if (!out.plots) put("no-plots", "true");
}

std::string commandLineText(int argc, const char* const* argv)
{
    // Left out: the output folder and the switches documented to leave every output as it is
    // (so that those runs still write byte-identical EXRs)
    const std::set<std::string> withValue = {"-o", "--output", "--threads", "--brick-mb", "--progress"};
    const std::set<std::string> alone = {"-q", "--quiet", "--timings", "--no-skip", "--no-simd"};
    std::string s = "vdb_compare";
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i] ? argv[i] : "";
        const std::string key = a.substr(0, a.find('='));
        if (alone.count(a)) continue;
        if (withValue.count(key)) {
            if (key == a) ++i; // the value is the next argument
            continue;
        }
        const bool plain = !a.empty() && a.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                                             "0123456789_-+=.,:/@%") == std::string::npos;
        std::string q = a;
        if (!plain) {
            q = "'";
            for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
            q += "'";
        }
        s += " " + q;
    }
    return s;
}

} // namespace cli
} // namespace vdbc
