#include "vdbc/pipeline/TileRun.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"
#include "vdbc/core/InputChecks.h"
#include "vdbc/core/MemoryBudget.h"
#include "vdbc/core/OutputSet.h"
#include "vdbc/pipeline/Stages.h"

#include <openvdb/io/io.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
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
    explicit Reader(const std::string& path) : mPath(path)
    {
        checkRegularFile(path, "a tile's planes");
        mIn.open(path, std::ios::binary);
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

/// Most tiles of one split that merge accepts (a split has at most one tile per row)
constexpr int kMaxTiles = 1 << 16;
/// Most channels a tile may declare per image (every metric of 8 thresholds is about 50)
constexpr size_t kMaxChannels = 4096;

/// The parsed tile.json of @a dir (a regular file of at most kMaxTextFileBytes).
/// @throw InputError naming it when it is missing, unreadable or not JSON
Json readTileJson(const std::string& dir)
{
    const std::string p = (fs::path(dir) / "tile.json").string();
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(p, ec))) {
        throw InputError("'" + dir + "' holds no tile.json: not the folder of a `--tile I/N` run");
    }
    Json j = Json::parse(readTextFile(p, "a tile's description"), nullptr, false);
    if (j.is_discarded() || !j.is_object()) throw InputError("'" + p + "' is not a tile.json (not a JSON object)");
    return j;
}

/// The hit-voxel transform a tile wrote (Transform::write). @throw InputError naming @a path
/// when the bytes are not one.
openvdb::math::Transform::Ptr readHitTransform(const std::string& bytes, const std::string& path)
{
    // Transform::read starts with the map's type name, a uint32 length and its characters:
    // bound the length by the bytes there are before OpenVDB allocates it
    uint32_t nameLength = 0;
    if (bytes.size() < sizeof nameLength) throw InputError("'" + path + "' is malformed (a transform of " + std::to_string(bytes.size()) + " bytes)");
    std::memcpy(&nameLength, bytes.data(), sizeof nameLength);
    if (nameLength > bytes.size() - sizeof nameLength) {
        throw InputError("'" + path + "' is malformed (a transform's name of " + std::to_string(nameLength) + " bytes)");
    }
    try {
        std::istringstream in(bytes);
        openvdb::io::setCurrentVersion(in); // the format Transform::write wrote
        auto t = openvdb::math::Transform::createLinearTransform();
        t->read(in);
        if (!in) throw InputError("'" + path + "' is malformed (a transform ends early)");
        return t;
    } catch (const openvdb::Exception& e) {
        throw InputError("'" + path + "' is malformed (its transform: " + std::string(e.what()) + ")");
    }
}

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
    const Json j = readTileJson(dir);
    try {
        TileInfo t;
        t.dir = dir;
        t.command = j.at("command").get<std::string>();
        t.index = j.at("index").get<int>();
        t.count = j.at("count").get<int>();
        t.arguments = j.at("arguments").get<std::vector<std::string>>();
        return t;
    } catch (const nlohmann::json::exception& e) {
        throw InputError("'" + (fs::path(dir) / "tile.json").string() + "' is malformed: " + e.what());
    }
}

namespace {
/// mergeTiles() once the output folder is checked; @a current: the tile.json being read
Report mergeChecked(const Job& job, const std::vector<std::string>& dirs, std::string& current);
} // namespace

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
    // Every tile of one split, each once, from the same settings. A tile.json is the tool's
    // own file but may be damaged or edited: every field is checked before it sizes anything
    std::string current; // the tile.json being read, for the messages
    try {
        return mergeChecked(job, dirs, current);
    } catch (const nlohmann::json::exception& e) {
        throw InputError("'" + current + "' is malformed: " + e.what());
    }
}

namespace {

Report mergeChecked(const Job& job, const std::vector<std::string>& dirs, std::string& current)
{
    using namespace pipeline;
    StageTimes times; // "read": the tiles' files, up to the whole images (the merge's own part)
    std::map<int, std::pair<std::string, Json>> tiles;
    int count = 0;
    std::string first;
    for (const std::string& d : dirs) {
        current = (fs::path(d) / "tile.json").string();
        Json j = readTileJson(d);
        if (!j.contains("tileFormat") || j["tileFormat"] != kTileFormat) {
            throw InputError("'" + d + "/tile.json' is not a tile.json of this version (tileFormat " +
                             std::to_string(kTileFormat) + ")");
        }
        const int i = j.at("index").get<int>(), n = j.at("count").get<int>();
        if (n < 1 || n > kMaxTiles || i < 1 || i > n) {
            throw InputError("'" + current + "' is malformed: tile " + std::to_string(i) + "/" + std::to_string(n) +
                             " (needs 1 <= I <= N <= " + std::to_string(kMaxTiles) + ")");
        }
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
        for (size_t k = 0; k < missing.size() && k < 20; ++k) list += (k ? ", " : "") + std::to_string(missing[k]);
        if (missing.size() > 20) list += ", ...";
        throw InputError(std::to_string(missing.size()) + " of " + std::to_string(count) +
                         " tiles missing: " + list + " (give every folder of the split)");
    }
    const Json& info = tiles.begin()->second.second;
    current = (fs::path(first) / "tile.json").string();
    if (info.at("settings").get<std::string>() != settingsSignature(job)) {
        throw InputError("the tiles' settings ('" + first + "/run.ini') differ from the merged run's");
    }

    // The scene and the empty whole images
    const Json& b = info.at("bounds");
    SceneBounds bounds;
    bounds.rangeLo = b.at("rangeLo").get<float>();
    bounds.rangeHi = b.at("rangeHi").get<float>();
    bounds.opacityUnit = b.at("opacityUnit").get<double>();
    bool finite = std::isfinite(bounds.rangeLo) && std::isfinite(bounds.rangeHi) && bounds.rangeLo <= bounds.rangeHi &&
                  std::isfinite(bounds.opacityUnit) && bounds.opacityUnit > 0.0;
    for (int k = 0; k < 3; ++k) {
        bounds.wsLo[k] = b.at("wsLo").at(k).get<double>();
        bounds.wsHi[k] = b.at("wsHi").at(k).get<double>();
        finite = finite && std::isfinite(bounds.wsLo[k]) && std::isfinite(bounds.wsHi[k]) && bounds.wsLo[k] <= bounds.wsHi[k];
    }
    if (!finite) throw InputError("'" + current + "' is malformed: its bounds " + b.dump() + " are not finite and ordered");
    const bool compare = job.mode == JobMode::Compare;
    const Scene scene = sceneFromBounds(job, bounds, compare);
    const int w = scene.camera.width(), h = scene.camera.height();
    if (info.at("resolution") != Json::array({w, h})) {
        throw InputError("'" + first + "' holds a " + info["resolution"].dump() + " image, the run " +
                         std::to_string(w) + "x" + std::to_string(h));
    }
    Rendered r;
    std::vector<Side> sides{{&r.a, "A"}};
    if (compare) sides.push_back({&r.b, "B"});
    const std::pair<Image*, const char*> images[] = {{&r.a.image, "A"}, {&r.b.image, "B"}, {&r.vectors, "vectors"}};
    {
        // Memory of the whole images before allocating them
        uint64_t planes = 0;
        for (auto [img, key] : images) {
            const size_t n = info.at("channels").at(key).size();
            if (n > kMaxChannels) {
                throw InputError("'" + current + "' is malformed: " + std::to_string(n) + " channels of " + key);
            }
            planes += n;
        }
        const uint64_t pixels = uint64_t(w) * uint64_t(h);
        MemoryEstimate memory;
        memory.add(std::to_string(planes) + " image planes", pixels * planes, sizeof(float));
        memory.add("hit masks", pixels * sides.size(), 1);
        memory.check("merging " + std::to_string(w) + "x" + std::to_string(h),
                     job.render.maxMemory ? job.render.maxMemory : defaultMaxMemoryBytes(), false);
    }
    for (auto [img, key] : images) {
        if (img == &r.b.image && !compare) continue;
        img->width = w;
        img->height = h;
        const std::vector<std::string> names = info["channels"][key].get<std::vector<std::string>>();
        std::set<std::string> seen;
        for (const std::string& n : names) {
            if (!seen.insert(n).second) throw InputError("'" + current + "' is malformed: channel '" + escapeForMessage(n) + "' twice");
        }
        img->addChannels(names);
    }
    for (const Side& s : sides) s.result->hitMask.assign(size_t(w) * size_t(h), 0);
    r.volumeA = info.at("volumeA");
    r.volumeB = info.at("volumeB");
    r.pathA = info.at("pathA").get<std::string>();
    r.pathB = info.at("pathB").get<std::string>();
    r.minValue = info.at("minValue").get<float>();
    r.accelA = accelFromJson(info.at("accelA"));
    r.accelB = accelFromJson(info.at("accelB"));

    // Each band's rows, its hit voxels appended (metrics.vdb counts them in any order)
    for (const auto& [index, tile] : tiles) {
        current = (fs::path(tile.first) / "tile.json").string();
        const auto [r0, r1] = tileRows(index, count, h);
        if (tile.second.at("rows") != Json::array({r0, r1}) || tile.second.at("channels") != info["channels"]) {
            throw InputError("'" + tile.first + "/tile.json' does not match its split");
        }
        const std::string bin = (fs::path(tile.first) / "tile.bin").string();
        Reader in(bin);
        const size_t begin = size_t(r0) * size_t(w), n = size_t(r1 - r0) * size_t(w);
        for (Image* img : {&r.a.image, &r.b.image, &r.vectors}) {
            for (Channel& c : img->channels) in.bytes(c.data.data() + begin, n * sizeof(float));
        }
        for (const Side& s : sides) {
            in.bytes(s.result->hitMask.data() + begin, n);
            const uint64_t lists = in.count(64);
            s.result->hitVoxels.resize(std::max(s.result->hitVoxels.size(), size_t(lists)));
            std::vector<std::vector<openvdb::Coord>> band(static_cast<size_t>(lists));
            for (uint64_t l = 0; l < lists; ++l) {
                const uint64_t m = in.count(uint64_t(n) + 1);
                band[size_t(l)].reserve(size_t(m));
                for (uint64_t k = 0; k < m; ++k) {
                    int32_t c[3];
                    in.bytes(c, sizeof c);
                    band[size_t(l)].emplace_back(c[0], c[1], c[2]);
                }
            }
            std::string xf(size_t(in.count(1 << 20)), '\0');
            in.bytes(xf.data(), xf.size());
            if (!s.result->hitTransform && !xf.empty()) s.result->hitTransform = readHitTransform(xf, bin);
            // A hit voxel lies in its volume, inside the scene's world bounds: a voxel outside
            // them (a damaged file) would grow metrics.vdb's tree without bound
            const bool anyHit = std::any_of(band.begin(), band.end(), [](const auto& l) { return !l.empty(); });
            if (anyHit && !s.result->hitTransform) throw InputError("'" + bin + "' is malformed: hit voxels without a transform");
            if (anyHit) {
                openvdb::BBoxd is = s.result->hitTransform->worldToIndex(openvdb::BBoxd(bounds.wsLo, bounds.wsHi));
                is.expand(2.0);
                for (const auto& list : band) {
                    for (const openvdb::Coord& c : list) {
                        if (!is.isInside(c.asVec3d())) {
                            throw InputError("'" + bin + "' is malformed: a hit voxel (" + std::to_string(c[0]) + ", " +
                                             std::to_string(c[1]) + ", " + std::to_string(c[2]) + ") outside the volumes");
                        }
                    }
                }
            }
            for (uint64_t l = 0; l < lists; ++l) {
                auto& list = s.result->hitVoxels[size_t(l)];
                list.insert(list.end(), band[size_t(l)].begin(), band[size_t(l)].end());
            }
        }
    }
    times.stop("read");
    return finishRun(job, scene, r, times);
}

} // namespace

} // namespace vdbc
