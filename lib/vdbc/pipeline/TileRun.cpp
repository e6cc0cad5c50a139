#include "vdbc/pipeline/TileRun.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/core/OutputSet.h"
#include "vdbc/pipeline/Stages.h"

#include <openvdb/io/io.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

namespace vdbc {

namespace fs = std::filesystem;
using pipeline::Json;

namespace {

constexpr int kTileFormat = 1;
const char kMagic[] = "VDBCTILE1\n";

/// The run.ini of @a job without its output line: equal for every tile of one run and for
/// the merged run
std::string settingsSignature(const Job& job)
{
    for (const auto& kv : job.extraFiles) {
        if (kv.first != "run.ini") continue;
        std::istringstream in(kv.second);
        std::string out;
        for (std::string l; std::getline(in, l);) {
            if (l.rfind("output = ", 0) != 0) out += l + "\n";
        }
        return out;
    }
    return {};
}

Json accelToJson(const AccelerationInfo& a)
{
    return {{"skipping", a.skipping}, {"skipsTransparent", a.skipsTransparent},
            {"skipMargin", a.skipMargin}, {"bricks", a.bricks}, {"brickLayout", a.brickLayout},
            {"brickCount", a.brickCount}, {"brickBytes", a.brickBytes}};
}

AccelerationInfo accelFromJson(const Json& j)
{
    AccelerationInfo a;
    a.skipping = j.at("skipping").get<bool>();
    a.skipsTransparent = j.at("skipsTransparent").get<bool>();
    a.skipMargin = j.at("skipMargin").get<int>();
    a.bricks = j.at("bricks").get<std::string>();
    a.brickLayout = j.at("brickLayout").get<std::string>();
    a.brickCount = j.at("brickCount").get<size_t>();
    a.brickBytes = j.at("brickBytes").get<size_t>();
    return a;
}

template<class T>
void put(std::ostream& out, const T& v)
{
    out.write(reinterpret_cast<const char*>(&v), sizeof(T));
}

/// Reads of tile.bin; a short or malformed file is an InputError naming it
class Reader
{
public:
    explicit Reader(const std::string& path) : mPath(path), mIn(path, std::ios::binary)
    {
        if (!mIn) throw InputError("cannot read '" + path + "'");
        char magic[sizeof kMagic - 1];
        bytes(magic, sizeof magic);
        if (std::memcmp(magic, kMagic, sizeof magic) != 0) throw InputError("'" + path + "' is not a tile.bin");
    }
    void bytes(void* p, size_t n)
    {
        mIn.read(static_cast<char*>(p), std::streamsize(n));
        if (!mIn) throw InputError("'" + mPath + "' ends early: the tile's files are incomplete");
    }
    template<class T>
    T get()
    {
        T v;
        bytes(&v, sizeof v);
        return v;
    }
    uint64_t count(uint64_t limit)
    {
        const uint64_t n = get<uint64_t>();
        if (n > limit) throw InputError("'" + mPath + "' is malformed (a count of " + std::to_string(n) + ")");
        return n;
    }

private:
    std::string mPath;
    std::ifstream mIn;
};

struct Side
{
    SideResult* result;
    const char* key;
};

} // namespace

std::pair<int, int> tileRows(int index, int count, int height)
{
    return {int(int64_t(index - 1) * height / count), int(int64_t(index) * height / count)};
}

namespace pipeline {

void restrictToTile(const Job& job, Scene& scene)
{
    const int h = scene.camera.height();
    if (job.tileCount < 1 || job.tileIndex < 1 || job.tileIndex > job.tileCount || job.tileCount > h) {
        throw UsageError("--tile " + std::to_string(job.tileIndex) + "/" + std::to_string(job.tileCount) +
                         ": needs 1 <= I <= N <= " + std::to_string(h) + " (the image's rows)");
    }
    const auto [r0, r1] = tileRows(job.tileIndex, job.tileCount, h);
    scene.settings.rowBegin = r0;
    scene.settings.rowEnd = r1;
}

Report writeTile(const Job& job, const Scene& scene, const Rendered& r)
{
    const bool compare = job.mode == JobMode::Compare;
    const int w = scene.camera.width(), h = scene.camera.height();
    const auto [r0, r1] = tileRows(job.tileIndex, job.tileCount, h);
    OutputSet set(job.outDir);
    std::vector<Side> sides{{const_cast<SideResult*>(&r.a), "A"}};
    if (compare) sides.push_back({const_cast<SideResult*>(&r.b), "B"});

    Json info;
    info["tileFormat"] = kTileFormat;
    info["command"] = compare ? "compare" : "render";
    info["index"] = job.tileIndex;
    info["count"] = job.tileCount;
    info["rows"] = {r0, r1};
    info["resolution"] = {w, h};
    info["arguments"] = job.arguments;
    info["settings"] = settingsSignature(job);
    info["bounds"] = {{"rangeLo", scene.bounds.rangeLo}, {"rangeHi", scene.bounds.rangeHi},
                      {"opacityUnit", scene.bounds.opacityUnit},
                      {"wsLo", {scene.bounds.wsLo[0], scene.bounds.wsLo[1], scene.bounds.wsLo[2]}},
                      {"wsHi", {scene.bounds.wsHi[0], scene.bounds.wsHi[1], scene.bounds.wsHi[2]}}};
    info["volumeA"] = r.volumeA;
    info["volumeB"] = r.volumeB;
    info["pathA"] = r.pathA;
    info["pathB"] = r.pathB;
    info["minValue"] = r.minValue;
    info["accelA"] = accelToJson(r.accelA);
    info["accelB"] = accelToJson(r.accelB);
    info["channels"] = {{"A", channelNames(r.a.image)}, {"B", channelNames(r.b.image)},
                        {"vectors", channelNames(r.vectors)}};

    Logger{job}.stage("writing tile.bin");
    {
        const std::string bin = set.path("tile.bin");
        TempFile tmp(bin);
        std::ofstream out(tmp.path(), std::ios::binary);
        out.write(kMagic, sizeof kMagic - 1);
        const size_t begin = size_t(r0) * size_t(w), n = size_t(r1 - r0) * size_t(w);
        for (const Image* img : {&r.a.image, &r.b.image, &r.vectors}) {
            for (const Channel& c : img->channels) out.write(reinterpret_cast<const char*>(c.data.data() + begin), std::streamsize(n * sizeof(float)));
        }
        for (const Side& s : sides) {
            out.write(reinterpret_cast<const char*>(s.result->hitMask.data() + begin), std::streamsize(n));
            put(out, uint64_t(s.result->hitVoxels.size()));
            for (const auto& list : s.result->hitVoxels) {
                put(out, uint64_t(list.size()));
                for (const openvdb::Coord& c : list) {
                    for (int k = 0; k < 3; ++k) put(out, int32_t(c[k]));
                }
            }
            std::ostringstream xf;
            if (s.result->hitTransform) s.result->hitTransform->write(xf);
            put(out, uint64_t(xf.str().size()));
            out << xf.str();
        }
        out.close();
        if (!out) throw OutputError("cannot write '" + bin + "'");
        tmp.commit();
    }
    writeTextFile(set.path("tile.json"), info.dump(2) + "\n");
    for (const auto& kv : job.extraFiles) writeTextFile(set.path(kv.first), kv.second);
    for (const std::string& name : outputNames(job)) set.path(name); // an earlier run's files go
    set.commit();

    Report report;
    report.verdict = "TILE " + std::to_string(job.tileIndex) + "/" + std::to_string(job.tileCount) +
                     " written (rows " + std::to_string(r0) + "-" + std::to_string(r1 - 1) + ")";
    report.summaryJson = info.dump(2) + "\n";
    report.files = {"tile.json", "tile.bin"};
    report.table = "tile " + std::to_string(job.tileIndex) + " of " + std::to_string(job.tileCount) +
                   ": rows " + std::to_string(r0) + " to " + std::to_string(r1 - 1) + " of " +
                   std::to_string(h) + " in " + job.outDir +
                   "\nassemble the tiles with: vdb_compare merge TILE_DIR... -o OUT\n";
    return report;
}

} // namespace pipeline

TileInfo readTileInfo(const std::string& dir)
{
    const fs::path p = fs::path(dir) / "tile.json";
    std::ifstream in(p);
    if (!in) {
        throw InputError("'" + dir + "' holds no tile.json: not the folder of a `--tile I/N` run");
    }
    try {
        const Json j = Json::parse(in);
        TileInfo t;
        t.dir = dir;
        t.command = j.at("command").get<std::string>();
        t.index = j.at("index").get<int>();
        t.count = j.at("count").get<int>();
        t.arguments = j.at("arguments").get<std::vector<std::string>>();
        return t;
    } catch (const nlohmann::json::exception& e) {
        throw InputError("'" + p.string() + "' is not a tile.json: " + e.what());
    }
}

Report mergeTiles(const Job& job, const std::vector<std::string>& dirs)
{
    using namespace pipeline;
    openvdb::initialize();
    std::optional<tbb::global_control> threadLimit;
    if (job.render.threads > 0) {
        threadLimit.emplace(tbb::global_control::max_allowed_parallelism, size_t(job.render.threads));
    }
    if (dirs.empty()) throw UsageError("merge needs the tile folders: vdb_compare merge DIR... -o OUT");
    checkOutputFolder(job); // created (with its parents) and writable, and no input in its way
    // Every tile of one split, each once, from the same settings
    std::map<int, std::pair<std::string, Json>> tiles;
    int count = 0;
    std::string first;
    for (const std::string& d : dirs) {
        readTileInfo(d); // the message for a folder without tile.json
        std::ifstream in(fs::path(d) / "tile.json");
        Json j = Json::parse(in, nullptr, false);
        if (j.is_discarded() || !j.contains("tileFormat") || j["tileFormat"] != kTileFormat) {
            throw InputError("'" + d + "/tile.json' is not a tile.json of this version (tileFormat " +
                             std::to_string(kTileFormat) + ")");
        }
        const int i = j["index"].get<int>(), n = j["count"].get<int>();
        if (first.empty()) {
            first = d;
            count = n;
        } else if (n != count) {
            throw InputError("tiles of different splits: '" + first + "' is one of " + std::to_string(count) +
                             " tiles, '" + d + "' tile " + std::to_string(i) + "/" + std::to_string(n));
        }
        if (tiles.count(i)) {
            throw InputError("tile " + std::to_string(i) + "/" + std::to_string(n) + " given twice: '" +
                             tiles[i].first + "' and '" + d + "'");
        }
        if (!tiles.empty() && j["settings"] != tiles.begin()->second.second["settings"]) {
            throw InputError("'" + d + "' was rendered with other settings than '" + first +
                             "' (their run.ini differ): tiles of one run only");
        }
        tiles[i] = {d, std::move(j)};
    }
    std::vector<int> missing;
    for (int i = 1; i <= count; ++i) {
        if (!tiles.count(i)) missing.push_back(i);
    }
    if (!missing.empty()) {
        std::string list;
        for (int i : missing) list += (list.empty() ? "" : ", ") + std::to_string(i);
        throw InputError(std::to_string(missing.size()) + " of " + std::to_string(count) +
                         " tiles missing: " + list + " (give every folder of the split)");
    }
    const Json& info = tiles.begin()->second.second;
    if (info["settings"].get<std::string>() != settingsSignature(job)) {
        throw InputError("the tiles' settings ('" + first + "/run.ini') differ from the merged run's");
    }

    // The scene and the empty whole images
    const Json& b = info["bounds"];
    SceneBounds bounds;
    bounds.rangeLo = b["rangeLo"].get<float>();
    bounds.rangeHi = b["rangeHi"].get<float>();
    bounds.opacityUnit = b["opacityUnit"].get<double>();
    for (int k = 0; k < 3; ++k) {
        bounds.wsLo[k] = b["wsLo"][k].get<double>();
        bounds.wsHi[k] = b["wsHi"][k].get<double>();
    }
    const bool compare = job.mode == JobMode::Compare;
    const Scene scene = sceneFromBounds(job, bounds, compare);
    const int w = scene.camera.width(), h = scene.camera.height();
    if (info["resolution"] != Json::array({w, h})) {
        throw InputError("'" + first + "' holds a " + info["resolution"].dump() + " image, the run " +
                         std::to_string(w) + "x" + std::to_string(h));
    }
    Rendered r;
    std::vector<Side> sides{{&r.a, "A"}};
    if (compare) sides.push_back({&r.b, "B"});
    for (auto [img, key] : {std::pair<Image*, const char*>{&r.a.image, "A"}, std::pair<Image*, const char*>{&r.b.image, "B"},
                            std::pair<Image*, const char*>{&r.vectors, "vectors"}}) {
        if (img == &r.b.image && !compare) continue;
        img->width = w;
        img->height = h;
        for (const std::string& n : info["channels"][key].get<std::vector<std::string>>()) img->addChannel(n);
    }
    for (const Side& s : sides) s.result->hitMask.assign(size_t(w) * size_t(h), 0);
    r.volumeA = info["volumeA"];
    r.volumeB = info["volumeB"];
    r.pathA = info["pathA"].get<std::string>();
    r.pathB = info["pathB"].get<std::string>();
    r.minValue = info["minValue"].get<float>();
    r.accelA = accelFromJson(info["accelA"]);
    r.accelB = accelFromJson(info["accelB"]);

    // Each band's rows, its hit voxels appended (metrics.vdb counts them in any order)
    for (const auto& [index, tile] : tiles) {
        const auto [r0, r1] = tileRows(index, count, h);
        if (tile.second["rows"] != Json::array({r0, r1}) || tile.second["channels"] != info["channels"]) {
            throw InputError("'" + tile.first + "/tile.json' does not match its split");
        }
        Reader in((fs::path(tile.first) / "tile.bin").string());
        const size_t begin = size_t(r0) * size_t(w), n = size_t(r1 - r0) * size_t(w);
        for (Image* img : {&r.a.image, &r.b.image, &r.vectors}) {
            for (Channel& c : img->channels) in.bytes(c.data.data() + begin, n * sizeof(float));
        }
        for (const Side& s : sides) {
            in.bytes(s.result->hitMask.data() + begin, n);
            const uint64_t lists = in.count(64);
            s.result->hitVoxels.resize(size_t(lists));
            for (uint64_t l = 0; l < lists; ++l) {
                const uint64_t m = in.count(uint64_t(n) + 1);
                std::vector<openvdb::Coord>& list = s.result->hitVoxels[size_t(l)];
                list.reserve(list.size() + size_t(m));
                for (uint64_t k = 0; k < m; ++k) {
                    int32_t c[3];
                    in.bytes(c, sizeof c);
                    list.emplace_back(c[0], c[1], c[2]);
                }
            }
            std::string xf(size_t(in.count(1 << 20)), '\0');
            in.bytes(xf.data(), xf.size());
            if (!s.result->hitTransform && !xf.empty()) {
                std::istringstream xin(xf);
                openvdb::io::setCurrentVersion(xin); // the format Transform::write wrote
                auto t = openvdb::math::Transform::createLinearTransform();
                t->read(xin);
                s.result->hitTransform = t;
            }
        }
    }
    StageTimes times;
    return finishRun(job, scene, r, times);
}

} // namespace vdbc
