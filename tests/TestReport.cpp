// report.html without a browser: the embedded planes decode (base64, zlib) to the image's
// floats bit for bit, the tables show the summary's numbers, the gate and the links. The
// browser half (readout, console, screenshot) is tests/browser/report_page_test.py.
#include "support/TempDir.h"

#include <vdbc/core/Exceptions.h>
#include <vdbc/report/Report.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

using namespace vdbc;

namespace {

std::vector<uint8_t> unbase64(const std::string& s)
{
    auto val = [](char c) -> int {
        if (c >= 'A' && c <= 'Z') return c - 'A';
        if (c >= 'a' && c <= 'z') return c - 'a' + 26;
        if (c >= '0' && c <= '9') return c - '0' + 52;
        return c == '+' ? 62 : (c == '/' ? 63 : -1);
    };
    std::vector<uint8_t> out;
    uint32_t acc = 0;
    int bits = 0;
    for (char c : s) {
        const int v = val(c);
        if (v < 0) continue;
        acc = (acc << 6) | uint32_t(v);
        bits += 6;
        if (bits >= 8) {
            bits -= 8;
            out.push_back(uint8_t(acc >> bits));
        }
    }
    return out;
}

/// The text of <script ... id="ID" ...>TEXT</script>.
std::string scriptText(const std::string& html, const std::string& id)
{
    const size_t at = html.find("id=\"" + id + "\"");
    if (at == std::string::npos) return "";
    const size_t begin = html.find('>', at) + 1;
    return html.substr(begin, html.find("</script>", begin) - begin);
}

Image smallImage()
{
    Image img;
    img.width = 5;
    img.height = 3;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (const char* side : {"A", "B"}) {
        for (const char* c : {"R", "G", "B", "A", "tau0.volDist"}) {
            float* d = img.addChannel(std::string(side) + "." + c);
            for (size_t p = 0; p < img.pixelCount(); ++p) {
                d[p] = p % 4 == 3 ? nan : float(p) * (side[0] == 'A' ? 0.1f : 0.13f) + 1e-7f;
            }
        }
    }
    img.addChannel("vec.corr.data.index", 0.25f);
    return img;
}

const char* const kSummary = R"({"tool": "vdb_compare", "version": "0.1.0", "command": "compare",
  "effective": {"camera": "orthographic 5x3"},
  "sides": {"A": {"volume": {"path": "a<&>.vdb"}, "spec": "regular:step=0.5",
                  "metrics": {"R": {"min": 0.5, "max": 1.25, "mean": 0.75, "count": 15}}},
            "B": {"volume": {"path": "b.vdb"}, "spec": "cellface",
                  "metrics": {"R": {"min": 0.25, "max": 2.5, "mean": null, "count": 0}}}},
  "difference": {"metrics": {"R": {"min": -0.125, "max": 0.375, "mean": 0.0625, "count": 15}},
                 "image": {"rms": 0.01, "maxPixel": [2, 1], "pixelsOverFail": 3}},
  "gates": [{"name": "rms", "value": 0.01, "limit": 0.005, "pass": false}],
  "exitCode": 1, "files": ["compare.exr", "summary.json", "preview/A.png"]})";

ReportInput input(const std::string& summary, const Image& img, const std::string& dir)
{
    ReportInput in;
    in.summaryJson = summary;
    in.image = &img;
    in.outDir = dir;
    return in;
}

} // namespace

TEST(Report, PlanesDecodeToTheImageBitForBit)
{
    const Image img = smallImage();
    test::TempDir dir;
    const std::string html = reportHtml(input(kSummary, img, dir.path()));
    const nlohmann::json meta = nlohmann::json::parse(scriptText(html, "vdbc-meta"));
    EXPECT_EQ(meta["width"], 5);
    EXPECT_EQ(meta["height"], 3);
    EXPECT_EQ(meta["start"], nlohmann::json({2, 1})); // the pixel of the largest difference
    size_t planes = 0;
    for (const auto& row : meta["rows"]) {
        for (const char* k : {"a", "b", "v"}) {
            if (row[k].is_null()) continue;
            const std::string id = row[k];
            const std::string name = row["v"].is_null() ? std::string(k[0] == 'a' ? "A." : "B.") +
                                                              row["name"].get<std::string>()
                                                        : row["name"].get<std::string>();
            const Channel* c = img.find(name);
            ASSERT_NE(c, nullptr) << name;
            const std::vector<uint8_t> z = unbase64(scriptText(html, id));
            std::vector<float> back(img.pixelCount() + 1);
            uLongf n = uLongf(back.size() * sizeof(float));
            ASSERT_EQ(uncompress(reinterpret_cast<Bytef*>(back.data()), &n, z.data(), uLong(z.size())), Z_OK);
            ASSERT_EQ(n, img.pixelCount() * sizeof(float)) << name;
            EXPECT_EQ(0, std::memcmp(back.data(), c->data.data(), n)) << name;
            ++planes;
        }
    }
    EXPECT_EQ(planes, 11u); // 5 channels per side, one vector metric
}

TEST(Report, TablesGateAndLinksComeFromTheSummary)
{
    const Image img = smallImage();
    test::TempDir dir;
    { std::ofstream(dir.file("sheet.png")) << "png"; }
    const std::string html = reportHtml(input(kSummary, img, dir.path()));
    // The statistics row of R: A, B (its mean null), B - A
    EXPECT_NE(html.find("<tr><th>R</th><td>0.5</td><td>1.25</td><td>0.75</td><td>15</td>"
                        "<td>0.25</td><td>2.5</td><td>-</td><td>0</td>"
                        "<td>-0.125</td><td>0.375</td><td>0.0625</td><td>15</td></tr>"),
              std::string::npos);
    EXPECT_NE(html.find("FAIL (exit code 1)"), std::string::npos);
    EXPECT_NE(html.find("<td>0.005</td><td>false</td>"), std::string::npos); // the gate's row
    EXPECT_NE(html.find("<a href=\"preview/A.png\">preview/A.png</a>"), std::string::npos);
    EXPECT_NE(html.find("<img src=\"sheet.png\""), std::string::npos);
    EXPECT_NE(html.find("a&lt;&amp;&gt;.vdb"), std::string::npos); // escaped
    EXPECT_EQ(html.find("a<&>.vdb"), std::string::npos);
    EXPECT_NE(html.find("data-channel=\"tau0.volDist\""), std::string::npos);
    // Without a sheet, no sheet section; a summary that is not JSON is an input error
    std::filesystem::remove(dir.file("sheet.png"));
    EXPECT_EQ(reportHtml(input(kSummary, img, dir.path())).find("sheet.png"), std::string::npos);
    EXPECT_THROW(reportHtml(input("{not json", img, dir.path())), InputError);
}

TEST(Report, TheGatesOwnVerdictWhenTheSummaryHasOne)
{
    const Image img = smallImage();
    test::TempDir dir;
    nlohmann::json j = nlohmann::json::parse(kSummary);
    j["gates"] = {{"result", "WARNING"}, {"exitCode", 0}, {"line", "WARNING rms 0.01 > 0.005"},
                  {"gates", {{{"metric", "rms"}, {"limit", 0.005}, {"status", "warn"}}}}};
    j["exitCode"] = 0;
    const std::string html = reportHtml(input(j.dump(), img, dir.path()));
    EXPECT_NE(html.find(">WARNING (exit code 0)</p>"), std::string::npos);
    EXPECT_NE(html.find("WARNING rms 0.01 &gt; 0.005"), std::string::npos);
    // (nlohmann::json sorts the keys)
    EXPECT_NE(html.find("<th>limit</th><th>metric</th><th>status</th>"), std::string::npos);
    EXPECT_NE(html.find("<td>0.005</td><td>rms</td><td>warn</td>"), std::string::npos);
}
