/// @file ResultFiles.cpp
/// @brief compare.exr's layout and attributes, metrics.vdb's grids and the preview pictures.

#include "vdbc/pipeline/ResultFiles.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/scene/CameraMatrices.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <iomanip>
#include <sstream>

namespace vdbc {

namespace fs = std::filesystem;

std::pair<std::string, std::pair<double, double>> parsePreviewRange(const std::string& text)
{
    auto bad = [&](const std::string& why) {
        return UsageError("--preview-range '" + text + "': " + why +
                          " (expected NAME=LO,HI, e.g. diff.tau0.volDist=-0.5,0.5)");
    };
    const size_t eq = text.find('=');
    if (eq == std::string::npos || eq == 0) throw bad("no NAME=");
    const std::string name = text.substr(0, eq), rest = text.substr(eq + 1);
    const size_t comma = rest.find(',');
    if (comma == std::string::npos) throw bad("no ',' between LO and HI");
    auto number = [&](const std::string& s) {
        char* end = nullptr;
        const double v = std::strtod(s.c_str(), &end);
        if (s.empty() || *end != '\0' || !std::isfinite(v)) throw bad("'" + s + "' is not a finite number");
        return v;
    };
    const double lo = number(rest.substr(0, comma)), hi = number(rest.substr(comma + 1));
    if (!(lo < hi)) throw bad("LO must be smaller than HI");
    return {name, {lo, hi}};
}

// --------------------------------------------------------------------------------------------
// EXR

namespace {

Imath::M44f toFloat(const Imath::M44d& m)
{
    Imath::M44f f;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) f[i][j] = float(m[i][j]);
    return f;
}

/// @a attrs typed: numbers that the pipeline records as text become float or int attributes.
std::vector<ExrAttribute> typedAttributes(const StringAttributes& attrs)
{
    std::vector<ExrAttribute> out;
    auto isFloatKey = [](const std::string& k) {
        return k == "vdbc.opacityUnit" || k == "vdbc.stopOpacity" || k == "vdbc.vectorStop" ||
               (k.rfind("vdbc.tau", 0) == 0 && k.size() > 8 &&
                std::all_of(k.begin() + 8, k.end(), [](char c) { return c >= '0' && c <= '9'; }));
    };
    for (const auto& [key, value] : attrs) {
        char* end = nullptr;
        const double number = std::strtod(value.c_str(), &end);
        // A colour threshold ("lum:0.05", ThresholdSpec.h) stays a string
        if (isFloatKey(key) && !value.empty() && end && *end == '\0') {
            out.push_back({key, float(number)});
        } else if (key == "vdbc.range") {
            const size_t comma = value.find(',');
            out.push_back({"vdbc.rangeLo", float(std::strtod(value.substr(0, comma).c_str(), nullptr))});
            out.push_back({"vdbc.rangeHi", float(std::strtod(value.substr(comma + 1).c_str(), nullptr))});
        } else {
            out.push_back({key, value});
        }
    }
    return out;
}

} // namespace

void writeResultExr(const std::string& path, const Image& all, bool compare, const Camera& camera,
                    const StringAttributes& attrs, const OutputSettings& settings, int threads,
                    ExrCompression compression)
{
    const std::vector<Channel> top = topLevelRgba(all, compare ? "B" : "A");
    ExrOptions options;
    options.compression = compression;
    options.threads = threads;
    if (!settings.exrFloat) options.halfChannels = defaultHalfChannels(channelNames(all, top));
    options.attributes.push_back({"software", std::string("vdb_compare ") + VDBC_VERSION});
    if (!settings.commandLine.empty()) options.attributes.push_back({"comments", settings.commandLine});
    options.attributes.push_back({"worldToCamera", toFloat(worldToCameraMatrix(camera))});
    options.attributes.push_back({"worldToNDC", toFloat(worldToNDCMatrix(camera))});
    options.attributes.push_back({"vdbc.width", camera.width()});
    options.attributes.push_back({"vdbc.height", camera.height()});
    for (ExrAttribute& a : typedAttributes(attrs)) options.attributes.push_back(std::move(a));
    writeExrFile(path, all, options, top);
}

// --------------------------------------------------------------------------------------------
// metrics.vdb

openvdb::GridPtrVec resultGrids(const Image& all, const SideResult& a, const SideResult* b,
                                const std::vector<double>& thresholds,
                                const OutputSettings& settings)
{
    openvdb::GridPtrVec grids;
    for (size_t i = 0; i < a.hitVoxels.size(); ++i) {
        grids.push_back(lazyHitGrid(a.hitVoxels[i], *a.hitTransform, {"A", int(i), thresholds[i]}));
    }
    if (b) {
        for (size_t i = 0; i < b->hitVoxels.size(); ++i) {
            grids.push_back(lazyHitGrid(b->hitVoxels[i], *b->hitTransform, {"B", int(i), thresholds[i]}));
        }
        for (size_t i = 0; i < std::min(a.hitVoxels.size(), b->hitVoxels.size()); ++i) {
            grids.push_back(lazyHitDiffGrid(a.hitVoxels[i], *a.hitTransform, b->hitVoxels[i],
                                            *b->hitTransform, int(i), thresholds[i]));
        }
    }
    if (!settings.vdbImages) return grids;
    // The 2D images, each active where its ray met the volume
    using Mask = std::vector<uint8_t>;
    auto maskA = std::make_shared<const Mask>(a.hitMask);
    auto maskB = std::make_shared<const Mask>(b ? b->hitMask : Mask{});
    Mask any(a.hitMask);
    if (b) {
        for (size_t p = 0; p < any.size(); ++p) any[p] |= b->hitMask[p];
    }
    auto maskAny = std::make_shared<const Mask>(std::move(any));
    for (const Channel& c : all.channels) {
        if (c.name.rfind("vec.", 0) == 0) {
            // Active where the metric is defined (its mask channel), the mask where a ray hit
            auto valid = std::make_shared<Mask>(*maskAny);
            if (c.name.rfind("vec.mask.", 0) != 0) {
                const Channel* m = all.find("vec.mask." + c.name.substr(4));
                for (size_t p = 0; p < valid->size(); ++p) (*valid)[p] = m->data[p] > 0.5f;
            }
            grids.push_back(lazyImageGrid(c, all.width, all.height, std::move(valid)));
            continue;
        }
        grids.push_back(lazyImageGrid(c, all.width, all.height,
                                      c.name[0] == 'A' ? maskA : (c.name[0] == 'B' ? maskB : maskAny)));
    }
    return grids;
}

// --------------------------------------------------------------------------------------------
// Pictures

std::vector<PixelState> pixelStates(const Channel& channel, const std::vector<uint8_t>* mask)
{
    std::vector<PixelState> s(channel.data.size(), PixelState::Value);
    for (size_t i = 0; i < s.size(); ++i) {
        if (mask && !mask->empty() && (*mask)[i] == 0) {
            s[i] = PixelState::NoVolume;
        } else if (std::isnan(channel.data[i])) {
            s[i] = PixelState::NotReached;
        }
    }
    return s;
}

namespace {

bool isColourName(const std::string& n) { return n == "R" || n == "G" || n == "B" || n == "A"; }

/// The label of an undefined value of channel @a n.
std::string undefinedLabel(const std::string& n)
{
    if (n.rfind("tau", 0) == 0) return "threshold not reached";
    return "undefined (no sample)";
}

const std::pair<double, double>* findRange(const OutputSettings& s, const std::string& name)
{
    for (const auto& r : s.previewRanges)
        if (r.first == name) return &r.second;
    return nullptr;
}

class PictureWriter
{
public:
    PictureWriter(const std::string& dir, const PictureInputs& in, const OutputSettings& s)
        : mDir(dir), mIn(in), mS(s), mW(in.all->width), mH(in.all->height)
    {
        if (in.compare && in.maskA && in.maskB) {
            mMaskAny = *in.maskA;
            for (size_t p = 0; p < mMaskAny.size(); ++p) mMaskAny[p] |= (*in.maskB)[p];
        }
    }

    /// Queue picture @a name, drawn by @a draw (run() draws and writes them on the TBB workers)
    void write(const std::string& name, std::function<Rgb8Image()> draw)
    {
        mJobs.push_back({(fs::path(mDir) / (name + ".png")).string(), std::move(draw)});
    }

    const Channel& channel(const std::string& n) const
    {
        const Channel* c = mIn.all->find(n);
        if (!c) throw std::logic_error("writePictures: no channel '" + n + "'");
        return *c;
    }
    const std::vector<uint8_t>* mask(char side) const
    {
        if (side == 'A') return mIn.maskA;
        if (side == 'B') return mIn.maskB;
        return mIn.compare ? &mMaskAny : mIn.maskA;
    }

    /// The range of side channel @a n: --preview-range, else min..max over the sides' Value
    /// pixels
    ScalarRange sideRange(const std::string& n) const
    {
        if (const auto* r = findRange(mS, n)) return {r->first, r->second, "--preview-range"};
        ScalarRange range{0, 0, "min..max of both sides"};
        bool any = false;
        for (char side : sides()) {
            const Channel& c = channel(std::string(1, side) + "." + n);
            const std::vector<PixelState> st = pixelStates(c, mask(side));
            const ScalarRange r = minMaxRange(c.data.data(), st.data(), c.data.size());
            if (r.lo == 0 && r.hi == 0 && std::none_of(st.begin(), st.end(), [](PixelState p) { return p == PixelState::Value; })) continue;
            range.lo = any ? std::min(range.lo, r.lo) : r.lo;
            range.hi = any ? std::max(range.hi, r.hi) : r.hi;
            any = true;
        }
        if (!mIn.compare) range.rule = "min..max";
        return range;
    }
    ScalarRange diffRange(const std::string& n, const Channel& c, const std::vector<PixelState>& st) const
    {
        if (const auto* r = findRange(mS, "diff." + n)) return {r->first, r->second, "--preview-range"};
        return symmetricRobustRange(c.data.data(), st.data(), c.data.size());
    }

    std::string sides() const { return mIn.compare ? "AB" : "A"; }
    std::string title(char side, const std::string& n) const
    {
        if (side == 'd') return "B - A  " + n;
        return (side == 'A' ? mIn.labelA : mIn.labelB) + "  " + n;
    }

    /// The panel of side channel @a n for @a side ('A', 'B', or 'd' for the difference)
    Rgb8Image panel(char side, const std::string& n) const
    {
        const bool diff = side == 'd';
        const Channel& c = channel(diff ? "diff." + n : std::string(1, side) + "." + n);
        const std::vector<PixelState> st = pixelStates(c, mask(side));
        ColorBar bar;
        bar.title = title(side, n);
        bar.unit = channelUnit(n);
        bar.map = diff ? ColorMap::CoolWarm : mS.colormap;
        bar.range = diff ? diffRange(n, c, st) : sideRange(n);
        bar.notReached = std::any_of(st.begin(), st.end(), [](PixelState p) { return p == PixelState::NotReached; });
        bar.noVolume = std::any_of(st.begin(), st.end(), [](PixelState p) { return p == PixelState::NoVolume; });
        bar.notReachedLabel = undefinedLabel(n);
        return withColorBar(mapScalar(c.data.data(), st.data(), mW, mH, bar.range, bar.map), bar);
    }

    Rgb8Image colour(char side) const
    {
        const std::string s(1, side);
        return colorPreview(channel(s + ".R").data.data(), channel(s + ".G").data.data(),
                            channel(s + ".B").data.data(), mW, mH);
    }

    Rgb8Image luminanceDiff() const
    {
        Channel luma{"diff.luminance", std::vector<float>(size_t(mW) * size_t(mH))};
        const float *dr = channel("diff.R").data.data(), *dg = channel("diff.G").data.data(),
                    *db = channel("diff.B").data.data();
        for (size_t p = 0; p < luma.data.size(); ++p) luma.data[p] = 0.2126f * dr[p] + 0.7152f * dg[p] + 0.0722f * db[p];
        const std::vector<PixelState> st = pixelStates(luma, &mMaskAny); // (both rays missed: black)
        ColorBar bar;
        bar.title = "B - A  luminance (Rec. 709, linear)";
        bar.map = ColorMap::CoolWarm;
        const auto* r = findRange(mS, "diff.luminance");
        bar.range = r ? ScalarRange{r->first, r->second, "--preview-range"}
                      : symmetricRobustRange(luma.data.data(), st.data(), luma.data.size());
        bar.noVolume = std::any_of(st.begin(), st.end(), [](PixelState p) { return p == PixelState::NoVolume; });
        return withColorBar(mapScalar(luma.data.data(), st.data(), mW, mH, bar.range, bar.map), bar);
    }

    Rgb8Image signedRgb() const
    {
        const Channel &dr = channel("diff.R"), &dg = channel("diff.G"), &db = channel("diff.B");
        Channel mag{"m", std::vector<float>(dr.data.size())};
        for (size_t p = 0; p < mag.data.size(); ++p) {
            mag.data[p] = std::max({std::abs(dr.data[p]), std::abs(dg.data[p]), std::abs(db.data[p])});
        }
        const auto* r = findRange(mS, "diff.signedRGB");
        const ScalarRange range = r ? ScalarRange{-r->second, r->second, "--preview-range"}
                                    : symmetricRobustRange(mag.data.data(), pixelStates(mag, &mMaskAny).data(),
                                                           mag.data.size());
        const double scale = range.hi > 0 ? range.hi : 1.0;
        const Rgb8Image img = signedRgbDifference(dr.data.data(), dg.data.data(), db.data.data(), mW, mH, scale);
        std::ostringstream t;
        t << "B - A  signed RGB: +R red, -R cyan, +G green, -G magenta, +B blue, -B yellow; full at |d| = "
          << std::setprecision(4) << scale << " (" << range.rule << ")";
        return withTitle(img, t.str());
    }

    std::vector<std::string> run()
    {
        checkPictureNames(mIn.names, mS);
        for (char side : sides()) write(std::string(1, side), [this, side] { return colour(side); });
        if (mIn.compare) {
            write("diff.luminance", [this] { return luminanceDiff(); });
            write("diff.signedRGB", [this] { return signedRgb(); });
        }
        for (const std::string& n : mIn.names) {
            if (isColourName(n) && n != "A") continue; // the colour image shows R, G, B
            for (char side : sides()) write(std::string(1, side) + "." + n, [this, side, n] { return panel(side, n); });
            if (mIn.compare) write("diff." + n, [this, n] { return panel('d', n); });
        }
        if (mIn.compare && mS.plots) {
            for (const std::string& n : mIn.names) write("hist.diff." + n, [this, n] { return histogram(n); });
            std::string s = mS.scatter;
            if (s.empty() && std::find(mIn.names.begin(), mIn.names.end(), "tau0.volDist") != mIn.names.end()) s = "tau0.volDist";
            if (!s.empty()) write("scatter." + s, [this, s] { return scatter(s); });
        }
        for (const std::string& n : mS.heightFields) {
            for (char side : sides()) {
                write("heightfield." + std::string(1, side) + "." + n, [this, side, n] { return height(side, n); });
            }
        }
        if (!mS.sheet.empty()) write("sheet", [this] { return sheet(); });
        // Drawn and written on the workers (each picture and file on its own), listed in order
        tbb::parallel_for(size_t(0), mJobs.size(), [&](size_t i) { writePng(mJobs[i].path, mJobs[i].draw()); });
        std::vector<std::string> files;
        for (const PictureJob& j : mJobs) files.push_back(j.path);
        return files;
    }

    Rgb8Image histogram(const std::string& n) const
    {
        const Channel& c = channel("diff." + n);
        const std::vector<PixelState> st = pixelStates(c, &mMaskAny);
        std::vector<float> v;
        for (size_t p = 0; p < st.size(); ++p)
            if (st[p] == PixelState::Value) v.push_back(c.data[p]);
        ScalarRange r = minMaxRange(v.data(), nullptr, v.size());
        const double m = std::max(std::abs(r.lo), std::abs(r.hi));
        r = {-m, m, ""};
        return histogramPlot(v.data(), v.size(), r, 64,
                             "histogram of B - A  " + n + " (" + std::to_string(v.size()) + " pixels)",
                             channelUnit(n));
    }

    Rgb8Image scatter(const std::string& s) const
    {
        const Channel &a = channel("A." + s), &b = channel("B." + s);
        return scatterPlot(a.data.data(), b.data.data(), a.data.size(),
                           "B against A  " + s + (channelUnit(s).empty() ? "" : " [" + channelUnit(s) + "]"),
                           "A", "B");
    }

    Rgb8Image height(char side, const std::string& n) const
    {
        const ScalarRange r = sideRange(n);
        const Channel& c = channel(std::string(1, side) + "." + n);
        return withColorBar(heightField(c.data.data(), mW, mH, r, mS.colormap),
                            ColorBar{title(side, n) + " as a height field", channelUnit(n), r,
                                     mS.colormap, false, false, ""});
    }

    Rgb8Image sheet() const
    {
        std::vector<std::vector<Rgb8Image>> rows;
        std::vector<Rgb8Image> first;
        for (char side : sides()) first.push_back(withTitle(colour(side), side == 'A' ? mIn.labelA : mIn.labelB));
        if (mIn.compare) first.push_back(luminanceDiff());
        rows.push_back(std::move(first));
        for (const std::string& n : mS.sheet) {
            std::vector<Rgb8Image> row;
            for (char side : sides()) row.push_back(panel(side, n));
            if (mIn.compare) row.push_back(panel('d', n));
            rows.push_back(std::move(row));
        }
        return composeSheet(rows, mIn.compare ? "vdb_compare: A | B | B - A" : "vdb_compare render");
    }

private:
    std::string mDir;
    const PictureInputs& mIn;
    const OutputSettings& mS;
    int mW, mH;
    std::vector<uint8_t> mMaskAny;
    struct PictureJob
    {
        std::string path;
        std::function<Rgb8Image()> draw;
    };
    std::vector<PictureJob> mJobs;
};

} // namespace

void checkPictureNames(const std::vector<std::string>& names, const OutputSettings& s)
{
    auto check = [&](const std::string& option, const std::string& n) {
        if (std::find(names.begin(), names.end(), n) != names.end()) return;
        std::string list;
        for (const std::string& m : names) list += (list.empty() ? "" : ", ") + m;
        throw UsageError(option + " '" + n + "' is not a channel of this run: choose one of " + list);
    };
    for (const std::string& n : s.sheet) check("--sheet", n);
    for (const std::string& n : s.heightFields) check("--height-field", n);
    if (!s.scatter.empty()) check("--scatter", s.scatter);
    for (const auto& r : s.previewRanges) {
        const std::string n = r.first.rfind("diff.", 0) == 0 ? r.first.substr(5) : r.first;
        if (r.first == "diff.luminance" || r.first == "diff.signedRGB") continue;
        check("--preview-range", n);
    }
}

std::vector<std::string> writePictures(const std::string& dir, const PictureInputs& in,
                                       const OutputSettings& settings)
{
    PictureWriter w(dir, in, settings);
    return w.run();
}

} // namespace vdbc
