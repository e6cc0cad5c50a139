#include "vdbc/report/Report.h"

#include "vdbc/core/AtomicFile.h"
#include "vdbc/core/Exceptions.h"

#include <libdeflate.h>
#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

namespace vdbc {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

namespace {

std::string escapeHtml(const std::string& s)
{
    std::string o;
    for (char c : s) {
        switch (c) {
        case '&': o += "&amp;"; break;
        case '<': o += "&lt;"; break;
        case '>': o += "&gt;"; break;
        case '"': o += "&quot;"; break;
        case '\'': o += "&#39;"; break;
        default: o += c;
        }
    }
    return o;
}

/// A path inside an href/src: percent-encode what is not a safe path character.
std::string escapeUrl(const std::string& s)
{
    static const char* hex = "0123456789ABCDEF";
    std::string o;
    for (unsigned char c : s) {
        if (std::isalnum(c) || c == '/' || c == '.' || c == '-' || c == '_' || c == '~') {
            o += char(c);
        } else {
            o += '%';
            o += hex[c >> 4];
            o += hex[c & 15];
        }
    }
    return o;
}

/// JSON text safe inside a <script> element ("</" cannot end it).
std::string scriptJson(const Json& j)
{
    std::string s = j.dump();
    std::string o;
    for (size_t i = 0; i < s.size(); ++i) {
        if (s[i] == '<' && i + 1 < s.size() && s[i + 1] == '/') {
            o += "<\\/";
            ++i;
        } else {
            o += s[i];
        }
    }
    return o;
}

std::string base64(const std::vector<uint8_t>& in)
{
    static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string o;
    o.reserve((in.size() + 2) / 3 * 4);
    size_t i = 0;
    for (; i + 2 < in.size(); i += 3) {
        const uint32_t v = uint32_t(in[i]) << 16 | uint32_t(in[i + 1]) << 8 | in[i + 2];
        o += t[v >> 18];
        o += t[(v >> 12) & 63];
        o += t[(v >> 6) & 63];
        o += t[v & 63];
    }
    if (i < in.size()) {
        const uint32_t v = uint32_t(in[i]) << 16 | (i + 1 < in.size() ? uint32_t(in[i + 1]) << 8 : 0u);
        o += t[v >> 18];
        o += t[(v >> 12) & 63];
        o += i + 1 < in.size() ? t[(v >> 6) & 63] : '=';
        o += '=';
    }
    return o;
}

/// A number of the statistics (JSON null: "-").
std::string cell(const Json& v)
{
    if (!v.is_number()) return "-";
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6g", v.get<double>());
    return buf;
}

/// A JSON value of any type as short text (for the gates and the image statistics).
std::string valueText(const Json& v)
{
    if (v.is_string()) return v.get<std::string>();
    if (v.is_number_float()) return cell(v);
    if (v.is_null()) return "-";
    return v.dump();
}

const Json& at(const Json& j, std::initializer_list<const char*> path)
{
    static const Json null;
    const Json* p = &j;
    for (const char* k : path) {
        if (!p->is_object() || !p->contains(k)) return null;
        p = &(*p)[k];
    }
    return *p;
}

bool isFile(const fs::path& p)
{
    std::error_code ec;
    return fs::is_regular_file(p, ec);
}

/// The gate section: the run's verdict (exit code), the image statistics it rests on, and
/// every gate summary.json lists (under "gates": an array of objects or an object of them).
void gateSection(std::ostringstream& h, const Json& summary)
{
    const Json& code = summary.contains("exitCode") ? summary["exitCode"] : Json();
    const Json& gateBlock = summary.contains("gates") ? summary["gates"] : Json();
    // The gates' own verdict ({"result", "line", "gates": [...]}) when the summary has one,
    // else the exit code's
    const bool typed = gateBlock.is_object() && gateBlock.contains("result");
    const std::string result = typed ? valueText(gateBlock["result"])
                                     : (code.is_number() && code.get<int>() == 0 ? "PASS" : "FAIL");
    h << "<section id=\"gate\"><h2>Gate</h2><p class=\"verdict "
      << (result == "PASS" ? "pass" : "fail") << "\" id=\"verdict\">" << escapeHtml(result)
      << " (exit code " << escapeHtml(valueText(code)) << ")</p>\n";
    if (typed && gateBlock.contains("line")) {
        h << "<p id=\"verdict-line\">" << escapeHtml(valueText(gateBlock["line"])) << "</p>\n";
    }
    const Json& image = at(summary, {"difference", "image"});
    if (image.is_object()) {
        h << "<table class=\"kv\">";
        for (auto it = image.begin(); it != image.end(); ++it) {
            h << "<tr><th>" << escapeHtml(it.key()) << "</th><td>" << escapeHtml(valueText(it.value()))
              << "</td></tr>";
        }
        h << "</table>\n";
    }
    const Json& gates = typed && gateBlock.contains("gates") ? gateBlock["gates"] : gateBlock;
    std::vector<std::pair<std::string, Json>> rows;
    if (gates.is_array()) {
        for (const Json& g : gates) rows.push_back({"", g});
    } else if (gates.is_object()) {
        for (auto it = gates.begin(); it != gates.end(); ++it) rows.push_back({it.key(), it.value()});
    }
    if (!rows.empty()) {
        // Columns: every key any gate has, in order of appearance
        std::vector<std::string> keys;
        for (const auto& r : rows) {
            if (!r.second.is_object()) continue;
            for (auto it = r.second.begin(); it != r.second.end(); ++it) {
                if (std::find(keys.begin(), keys.end(), it.key()) == keys.end()) keys.push_back(it.key());
            }
        }
        h << "<table class=\"gates\"><tr><th>gate</th>";
        for (const std::string& k : keys) h << "<th>" << escapeHtml(k) << "</th>";
        h << "</tr>\n";
        for (const auto& r : rows) {
            h << "<tr><th>" << escapeHtml(r.first) << "</th>";
            if (r.second.is_object()) {
                for (const std::string& k : keys) {
                    h << "<td>" << (r.second.contains(k) ? escapeHtml(valueText(r.second[k])) : "")
                      << "</td>";
                }
            } else {
                h << "<td colspan=\"" << keys.size() << "\">" << escapeHtml(valueText(r.second))
                  << "</td>";
            }
            h << "</tr>\n";
        }
        h << "</table>\n";
    }
    h << "</section>\n";
}

/// The statistics table (Table 6.1) from the summary's per-channel statistics.
void statsSection(std::ostringstream& h, const Json& summary, bool compare)
{
    const Json& a = at(summary, {"sides", "A", "metrics"});
    const Json& b = at(summary, {"sides", "B", "metrics"});
    const Json& d = at(summary, {"difference", "metrics"});
    h << "<section id=\"stats\"><h2>Statistics</h2>\n<table class=\"stats\"><tr><th rowspan=\"2\">"
         "channel</th>";
    const std::vector<std::pair<const char*, const Json*>> sides =
        compare ? std::vector<std::pair<const char*, const Json*>>{{"A", &a}, {"B", &b}, {"B &minus; A", &d}}
                : std::vector<std::pair<const char*, const Json*>>{{"A", &a}};
    for (const auto& s : sides) h << "<th colspan=\"4\">" << s.first << "</th>";
    h << "</tr><tr>";
    for (size_t i = 0; i < sides.size(); ++i) h << "<th>min</th><th>max</th><th>mean</th><th>count</th>";
    h << "</tr>\n";
    if (a.is_object()) {
        for (auto it = a.begin(); it != a.end(); ++it) {
            h << "<tr><th>" << escapeHtml(it.key()) << "</th>";
            for (const auto& s : sides) {
                const Json& c = s.second->is_object() && s.second->contains(it.key())
                                    ? (*s.second)[it.key()]
                                    : Json();
                for (const char* k : {"min", "max", "mean", "count"}) {
                    h << "<td>" << (c.is_object() && c.contains(k) ? cell(c[k]) : "-") << "</td>";
                }
            }
            h << "</tr>\n";
        }
    }
    h << "</table></section>\n";
}

const char* const kStyle = R"(
body{font-family:sans-serif;margin:1.5em;color:#222;background:#fafafa}
h1{font-size:1.4em}h2{font-size:1.15em;border-bottom:1px solid #ccc;padding-bottom:.2em}
table{border-collapse:collapse;font-size:.85em;margin:.5em 0}
td,th{border:1px solid #ccc;padding:.15em .5em;text-align:right}th{background:#eee}
td{font-family:monospace}.kv th,.stats tr th:first-child{text-align:left}
.verdict{font-weight:bold;font-size:1.2em}.pass{color:#1a7f37}.fail{color:#c62828}
.views{display:flex;flex-wrap:wrap;gap:1em;align-items:flex-start}
figure{margin:0}figcaption{font-size:.85em;text-align:center}
canvas{image-rendering:pixelated;border:1px solid #999;cursor:crosshair;background:#000}
.previews img{max-width:320px;border:1px solid #ccc}
#readout{position:sticky;top:0}
#readout td.a,#readout td.b,#readout td.d,#readout td.v{min-width:8em}
)";

const char* const kScript = R"JS(
'use strict';
(async function () {
  const meta = JSON.parse(document.getElementById('vdbc-meta').textContent);
  const W = meta.width, H = meta.height, N = W * H;
  async function plane(id) {
    const bin = atob(document.getElementById(id).textContent.trim());
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream('deflate'));
    const buf = await new Response(stream).arrayBuffer();
    if (buf.byteLength !== 4 * N) throw new Error('plane ' + id + ': ' + buf.byteLength + ' bytes, expected ' + 4 * N);
    return new Float32Array(buf);
  }
  const data = {};
  for (const row of meta.rows) {
    for (const side of ['a', 'b', 'v']) if (row[side]) data[row[side]] = await plane(row[side]);
  }
  // The shortest decimal that reads back as the same float32
  function f32(v) {
    if (Number.isNaN(v)) return 'NaN';
    if (!Number.isFinite(v)) return v > 0 ? 'inf' : '-inf';
    for (let p = 1; p <= 9; ++p) {
      const x = parseFloat(v.toPrecision(p));
      if (Math.fround(x) === v) return String(x);
    }
    return String(v);
  }
  // The half nearest a float32 (ties to even), as a number: what the EXR stores for a HALF
  // channel (Imath's float-to-half conversion)
  const bits = new DataView(new ArrayBuffer(4));
  function half(v) {
    if (!Number.isFinite(v) || v === 0) return v;
    const a = Math.abs(v);
    if (a >= 65520) return v > 0 ? Infinity : -Infinity;
    bits.setFloat32(0, a);
    const e = Math.max(((bits.getUint32(0) >>> 23) & 255) - 127, -14);
    const ulp = Math.pow(2, e - 10);
    const q = a / ulp;
    let r = Math.floor(q);
    if (q - r > 0.5 || (q - r === 0.5 && r % 2 === 1)) r += 1;
    return Math.sign(v) * r * ulp;
  }
  const srgb = c => c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055;
  const to8 = c => Math.max(0, Math.min(255, Math.round(255 * c)));
  function draw(canvas, pixel) {
    canvas.width = W; canvas.height = H;
    const scale = Math.max(1, Math.floor(360 / Math.max(W, H)));
    canvas.style.width = (W * scale) + 'px'; canvas.style.height = (H * scale) + 'px';
    const ctx = canvas.getContext('2d');
    const img = ctx.createImageData(W, H);
    for (let p = 0; p < N; ++p) {
      const c = pixel(p);
      img.data[4 * p] = c[0]; img.data[4 * p + 1] = c[1]; img.data[4 * p + 2] = c[2]; img.data[4 * p + 3] = 255;
    }
    ctx.putImageData(img, 0, 0);
  }
  const col = (side, ch) => data[meta.colour[side][ch]];
  for (const side of Object.keys(meta.colour)) {
    const r = col(side, 0), g = col(side, 1), b = col(side, 2);
    // Premultiplied colour over black, sRGB-encoded
    draw(document.getElementById('view-' + side), p => [to8(srgb(r[p])), to8(srgb(g[p])), to8(srgb(b[p]))]);
  }
  if (meta.colour.A && meta.colour.B) {
    let m = 0;
    const d = [0, 1, 2].map(ch => { const a = col('A', ch), b = col('B', ch), o = new Float32Array(N);
      for (let p = 0; p < N; ++p) { o[p] = Math.abs(Math.fround(b[p] - a[p])); if (o[p] > m) m = o[p]; } return o; });
    const s = m > 0 ? 1 / m : 0;
    draw(document.getElementById('view-diff'), p => [to8(d[0][p] * s), to8(d[1][p] * s), to8(d[2][p] * s)]);
    document.getElementById('diff-scale').textContent = '|B \u2212 A| of R, G, B, scaled by 1/' + f32(m);
  }
  const cells = {};
  for (const tr of document.querySelectorAll('#readout tr[data-channel]')) cells[tr.dataset.channel] = tr;
  function show(x, y) {
    const p = y * W + x;
    document.getElementById('pixel').textContent = x + ', ' + y;
    for (const row of meta.rows) {
      const tr = cells[row.name];
      if (row.v) { tr.querySelector('.v').textContent = f32(data[row.v][p]); continue; }
      const a = row.a ? data[row.a][p] : NaN, b = row.b ? data[row.b][p] : NaN;
      const shown = x => row.half ? f32(half(x)) : f32(x);
      if (row.a) tr.querySelector('.a').textContent = shown(a);
      if (row.b) { tr.querySelector('.b').textContent = shown(b); tr.querySelector('.d').textContent = f32(Math.fround(b - a)); }
    }
  }
  for (const canvas of document.querySelectorAll('canvas.view')) {
    canvas.addEventListener('mousemove', e => {
      const r = canvas.getBoundingClientRect();
      const x = Math.min(W - 1, Math.max(0, Math.floor((e.clientX - r.left - canvas.clientLeft) * W / canvas.clientWidth)));
      const y = Math.min(H - 1, Math.max(0, Math.floor((e.clientY - r.top - canvas.clientTop) * H / canvas.clientHeight)));
      show(x, y);
    });
  }
  show(meta.start[0], meta.start[1]);
  document.body.dataset.ready = '1';
})().catch(e => { document.body.dataset.ready = 'error'; document.getElementById('pixel').textContent = String(e); throw e; });
)JS";

} // namespace

std::string reportHtml(const ReportInput& in)
{
    Json summary;
    try {
        summary = Json::parse(in.summaryJson);
    } catch (const std::exception& e) {
        throw InputError(std::string("report.html: summary.json is not JSON: ") + e.what());
    }
    const Image& img = *in.image;
    const bool compare = at(summary, {"command"}) == "compare";
    const fs::path out(in.outDir);

    // The planes of the readout: per side channel A.X and B.X, then vec.*
    struct Row
    {
        std::string name;
        const Channel* a = nullptr;
        const Channel* b = nullptr;
        const Channel* v = nullptr;
    };
    std::vector<Row> rows;
    for (const Channel& c : img.channels) {
        if (c.name.rfind("A.", 0) == 0) {
            Row r;
            r.name = c.name.substr(2);
            r.a = &c;
            r.b = compare ? img.find("B." + r.name) : nullptr;
            rows.push_back(r);
        } else if (c.name.rfind("vec.", 0) == 0) {
            Row r;
            r.name = c.name;
            r.v = &c;
            rows.push_back(r);
        }
    }
    std::vector<const Channel*> planes;
    for (const Row& r : rows) {
        for (const Channel* c : {r.a, r.b, r.v}) {
            if (c) planes.push_back(c);
        }
    }
    // Each plane compressed on its own (zlib format, DecompressionStream('deflate'))
    std::vector<std::string> encoded(planes.size());
    const int threads = in.threads > 0 ? in.threads : tbb::task_arena::automatic;
    tbb::task_arena arena(threads);
    arena.execute([&] {
        tbb::parallel_for(size_t(0), planes.size(), [&](size_t i) {
            std::unique_ptr<libdeflate_compressor, void (*)(libdeflate_compressor*)> comp(
                libdeflate_alloc_compressor(in.level), libdeflate_free_compressor);
            if (!comp) throw OutputError("report.html: cannot allocate a compressor");
            const std::vector<float>& d = planes[i]->data;
            const size_t bytes = d.size() * sizeof(float);
            std::vector<uint8_t> buf(libdeflate_zlib_compress_bound(comp.get(), bytes));
            const size_t n = libdeflate_zlib_compress(comp.get(), d.data(), bytes, buf.data(), buf.size());
            if (n == 0) throw OutputError("report.html: compression failed");
            buf.resize(n);
            encoded[i] = base64(buf);
        });
    });
    auto planeId = [&](const Channel* c) -> Json {
        if (!c) return Json(nullptr);
        for (size_t i = 0; i < planes.size(); ++i) {
            if (planes[i] == c) return "p" + std::to_string(i);
        }
        return Json(nullptr);
    };
    Json meta;
    meta["width"] = img.width;
    meta["height"] = img.height;
    Json jrows = Json::array();
    for (const Row& r : rows) {
        const bool half = std::find(in.halfChannels.begin(), in.halfChannels.end(), r.name) !=
                          in.halfChannels.end();
        jrows.push_back({{"name", r.name}, {"a", planeId(r.a)}, {"b", planeId(r.b)},
                         {"v", planeId(r.v)}, {"half", half && !r.v}});
    }
    meta["rows"] = jrows;
    Json colour = Json::object();
    for (const char* side : compare ? std::vector<const char*>{"A", "B"} : std::vector<const char*>{"A"}) {
        const std::string s(side);
        const Channel *r = img.find(s + ".R"), *g = img.find(s + ".G"), *b = img.find(s + ".B");
        if (r && g && b) colour[s] = {planeId(r), planeId(g), planeId(b)};
    }
    meta["colour"] = colour;
    // The readout starts at the pixel of the largest difference, else the centre
    const Json& maxPixel = at(summary, {"difference", "image", "maxPixel"});
    int sx = img.width / 2, sy = img.height / 2;
    if (maxPixel.is_array() && maxPixel.size() == 2 && maxPixel[0].is_number_integer() &&
        maxPixel[0].get<int>() >= 0 && maxPixel[0].get<int>() < img.width &&
        maxPixel[1].get<int>() >= 0 && maxPixel[1].get<int>() < img.height) {
        sx = maxPixel[0].get<int>();
        sy = maxPixel[1].get<int>();
    }
    meta["start"] = {sx, sy};

    std::ostringstream h;
    const std::string command = valueText(at(summary, {"command"}));
    h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
      << "<link rel=\"icon\" href=\"data:,\">"
      << "<title>vdb_compare " << escapeHtml(command) << " report</title><style>" << kStyle
      << "</style></head>\n<body>\n<h1>vdb_compare " << escapeHtml(command) << " "
      << escapeHtml(valueText(at(summary, {"version"}))) << "</h1>\n<table class=\"kv\">";
    for (const char* side : compare ? std::vector<const char*>{"A", "B"} : std::vector<const char*>{"A"}) {
        h << "<tr><th>" << side << "</th><td>"
          << escapeHtml(valueText(at(summary, {"sides", side, "volume", "path"}))) << "</td><td>"
          << escapeHtml(valueText(at(summary, {"sides", side, "spec"}))) << "</td></tr>";
    }
    h << "<tr><th>camera</th><td colspan=\"2\">" << escapeHtml(valueText(at(summary, {"effective", "camera"})))
      << "</td></tr></table>\n";
    if (compare) gateSection(h, summary);
    statsSection(h, summary, compare);
    if (isFile(out / "sheet.png")) {
        h << "<section id=\"sheet\"><h2>Sheet</h2><a href=\"sheet.png\"><img src=\"sheet.png\" "
             "alt=\"sheet\" style=\"max-width:100%\"></a></section>\n";
    }

    // The viewer and the readout
    h << "<section id=\"viewer\"><h2>Pixel readout</h2><p>Move the mouse over an image: the "
         "table shows every channel at that pixel (the exact float32 values of the EXR).</p>"
         "<div class=\"views\">";
    for (const auto& kv : colour.items()) {
        h << "<figure><canvas class=\"view\" id=\"view-" << kv.key() << "\"></canvas><figcaption>"
          << kv.key() << "</figcaption></figure>";
    }
    if (colour.contains("A") && colour.contains("B")) {
        h << "<figure><canvas class=\"view\" id=\"view-diff\"></canvas><figcaption id=\"diff-scale\">"
             "|B &minus; A|</figcaption></figure>";
    }
    h << "<div><p>pixel <b id=\"pixel\">-</b></p><table id=\"readout\"><tr><th>channel</th>"
      << (compare ? "<th>A</th><th>B</th><th>B &minus; A</th>" : "<th>A</th>") << "</tr>\n";
    for (const Row& r : rows) {
        h << "<tr data-channel=\"" << escapeHtml(r.name) << "\"><th>" << escapeHtml(r.name) << "</th>";
        if (r.v) {
            h << "<td class=\"v\" colspan=\"" << (compare ? 3 : 1) << "\"></td>";
        } else {
            h << "<td class=\"a\"></td>";
            if (compare) h << "<td class=\"b\"></td><td class=\"d\"></td>";
        }
        h << "</tr>\n";
    }
    h << "</table></div></div></section>\n";

    // Every channel's previews (written by the run, with their colour bars)
    std::ostringstream previews;
    for (const Row& r : rows) {
        std::vector<std::string> names;
        if (r.v) {
            names.push_back(r.name);
        } else {
            for (const char* side : {"A.", "B.", "diff."}) names.push_back(side + r.name);
        }
        std::ostringstream figs;
        for (const std::string& n : names) {
            const std::string rel = "preview/" + n + ".png";
            if (!isFile(out / rel)) continue;
            figs << "<figure><a href=\"" << escapeUrl(rel) << "\"><img src=\"" << escapeUrl(rel)
                 << "\" alt=\"" << escapeHtml(n) << "\"></a><figcaption>" << escapeHtml(n)
                 << "</figcaption></figure>";
        }
        if (!figs.str().empty()) {
            previews << "<h3>" << escapeHtml(r.name) << "</h3><div class=\"views\">" << figs.str()
                     << "</div>\n";
        }
    }
    if (!previews.str().empty()) {
        h << "<section id=\"channels\" class=\"previews\"><h2>Channels</h2>\n" << previews.str()
          << "</section>\n";
    }

    // Links to the outputs
    h << "<section id=\"files\"><h2>Outputs</h2><ul>";
    const Json& files = at(summary, {"files"});
    if (files.is_array()) {
        for (const Json& f : files) {
            if (!f.is_string()) continue;
            const std::string name = f.get<std::string>();
            h << "<li><a href=\"" << escapeUrl(name) << "\">" << escapeHtml(name) << "</a></li>";
        }
    }
    h << "</ul></section>\n";

    h << "<script type=\"application/json\" id=\"vdbc-meta\">" << scriptJson(meta) << "</script>\n";
    for (size_t i = 0; i < planes.size(); ++i) {
        h << "<script type=\"application/octet-stream\" id=\"p" << i << "\" data-channel=\""
          << escapeHtml(planes[i]->name) << "\">" << encoded[i] << "</script>\n";
    }
    h << "<script>" << kScript << "</script>\n</body></html>\n";
    return h.str();
}

void writeReport(const std::string& path, const ReportInput& in)
{
    writeTextFile(path, reportHtml(in));
}

} // namespace vdbc
