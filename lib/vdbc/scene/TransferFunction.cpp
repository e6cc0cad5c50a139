#include "vdbc/scene/TransferFunction.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>

#include "vdbc/core/Simd.h"

namespace vdbc {

namespace {

#ifdef VDBC_SIMD_AVX2
/// table[s] in every lane, for segments s < 16 (two registers of eight when @a wide).
__attribute__((target("avx2"))) inline __m256 lookup(const float* table, __m256i s, bool wide)
{
    const __m256 lo = _mm256_permutevar8x32_ps(_mm256_loadu_ps(table), s);
    if (!wide) return lo;
    const __m256 hi = _mm256_permutevar8x32_ps(_mm256_loadu_ps(table + 8), s);
    return _mm256_blendv_ps(lo, hi, _mm256_castsi256_ps(_mm256_cmpgt_epi32(s, _mm256_set1_epi32(7))));
}

/// TransferFunction::classify8 (@a t: its tables; @a front, @a back: its end points).
__attribute__((target("avx2"))) void classify8Avx2(const TransferFunction::SimdTables& t,
                                                   const ControlPoint& front,
                                                   const ControlPoint& back, const float* values,
                                                   float lo, float invRange, Rgba* out,
                                                   float* opacities)
{
    const __m256 u = _mm256_mul_ps(_mm256_sub_ps(_mm256_loadu_ps(values), _mm256_set1_ps(lo)),
                                   _mm256_set1_ps(invRange));
    // The segment: how many of u_1 .. u_(n-2) lie below u
    __m256i s = _mm256_setzero_si256();
    for (int k = 0; k + 1 < t.segments; ++k) {
        const __m256 below = _mm256_cmp_ps(_mm256_set1_ps(t.inner[k]), u, _CMP_LT_OQ);
        s = _mm256_sub_epi32(s, _mm256_castps_si256(below));
    }
    const bool wide = t.segments > 8;
    // w = (u - u0) / (u1 - u0); c = c0 + w * (c1 - c0)
    const __m256 w = _mm256_div_ps(_mm256_sub_ps(u, lookup(t.u0, s, wide)),
                                   lookup(t.du, s, wide));
    __m256 c[4];
    for (int k = 0; k < 4; ++k) {
        c[k] = t.constant[k] ? _mm256_set1_ps(t.c0[k][0])
                             : _mm256_add_ps(lookup(t.c0[k], s, wide),
                                             _mm256_mul_ps(w, lookup(t.dc[k], s, wide)));
    }
    // Below or at the first point (or NaN): the first colour; at or above the last, the last
    const __m256 atFront = _mm256_cmp_ps(u, _mm256_set1_ps(front.u), _CMP_NGT_UQ);
    const __m256 atBack = _mm256_cmp_ps(u, _mm256_set1_ps(back.u), _CMP_GE_OQ);
    const float fc[4] = {front.c.r, front.c.g, front.c.b, front.c.a};
    const float bc[4] = {back.c.r, back.c.g, back.c.b, back.c.a};
    for (int k = 0; k < 4; ++k) {
        c[k] = _mm256_blendv_ps(c[k], _mm256_set1_ps(bc[k]), atBack);
        c[k] = _mm256_blendv_ps(c[k], _mm256_set1_ps(fc[k]), atFront);
    }
    if (opacities) _mm256_storeu_ps(opacities, c[3]);
    // r, g, b, a of eight lanes -> eight Rgba
    const __m256 t0 = _mm256_unpacklo_ps(c[0], c[1]), t1 = _mm256_unpackhi_ps(c[0], c[1]);
    const __m256 t2 = _mm256_unpacklo_ps(c[2], c[3]), t3 = _mm256_unpackhi_ps(c[2], c[3]);
    const __m256 q0 = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0));
    const __m256 q1 = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
    const __m256 q2 = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0));
    const __m256 q3 = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(3, 2, 3, 2));
    static_assert(sizeof(Rgba) == 4 * sizeof(float), "Rgba is four floats");
    float* o = &out[0].r;
    _mm256_storeu_ps(o, _mm256_permute2f128_ps(q0, q1, 0x20));
    _mm256_storeu_ps(o + 8, _mm256_permute2f128_ps(q2, q3, 0x20));
    _mm256_storeu_ps(o + 16, _mm256_permute2f128_ps(q0, q1, 0x31));
    _mm256_storeu_ps(o + 24, _mm256_permute2f128_ps(q2, q3, 0x31));
}
#endif

// The built-in presets, in the text format so that they document themselves
const std::map<std::string, std::string>& presets()
{
    static const std::map<std::string, std::string> sPresets = {
        // Opacity and brightness rise linearly with the value: classification commutes with
        // interpolation, so data and colour interpolation agree.
        {"linear", "0 0 0 0 0\n1 1 1 1 1\n"},
        // A soft grey ramp for dense scans: at most 10 % opacity per voxel.
        {"grey", "0 0 0 0 0\n1 1 1 1 0.1\n"},
        // Transparent low values, a blue-green-yellow-red ramp above 10 % of the range.
        {"default", "0 0 0 0 0\n"
                    "0.1 0.1 0.2 0.9 0\n"
                    "0.35 0.1 0.8 0.6 0.02\n"
                    "0.6 0.95 0.85 0.2 0.08\n"
                    "1 1 0.15 0.1 0.3\n"},
        // A sharp feature at the middle of the range (paper, Figure 6.4 situation).
        {"step", "0 1 1 1 0\n0.499 1 1 1 0\n0.501 1 0.5 0.2 0.5\n1 1 0.5 0.2 0.5\n"},
    };
    return sPresets;
}

} // namespace

TransferFunction::TransferFunction(std::vector<ControlPoint> points, std::string name)
    : mPoints(std::move(points)), mName(std::move(name))
{
    if (mPoints.empty()) throw UsageError("transfer function '" + mName + "' has no points");
    for (size_t i = 0; i < mPoints.size(); ++i) {
        const ControlPoint& p = mPoints[i];
        for (float v : {p.u, p.c.r, p.c.g, p.c.b, p.c.a}) {
            if (!(v >= 0.0f && v <= 1.0f)) {
                throw UsageError("transfer function '" + mName + "' point " +
                                 std::to_string(i + 1) + ": values must lie in [0, 1]");
            }
        }
        if (i > 0 && !(p.u > mPoints[i - 1].u)) {
            throw UsageError("transfer function '" + mName + "' point " + std::to_string(i + 1) +
                             ": positions must be strictly increasing");
        }
    }
    buildIndex();
}

std::optional<std::pair<float, float>> TransferFunction::transparentRun(float u) const
{
    // Between two points of opacity 0 operator() gives 0 + w * 0 = 0; at a point of opacity
    // 0 reached from a neighbour of opacity a, a + 1 * (0 - a) = 0: a run of such points is
    // transparent over its whole span
    const size_t n = mPoints.size();
    const float inf = std::numeric_limits<float>::infinity();
    for (size_t i = 0; i < n;) {
        if (mPoints[i].c.a != 0.0f) {
            ++i;
            continue;
        }
        size_t j = i;
        while (j + 1 < n && mPoints[j + 1].c.a == 0.0f) ++j;
        const float uA = i == 0 ? -inf : mPoints[i].u;
        const float uB = j == n - 1 ? inf : mPoints[j].u;
        if (uA <= u && u <= uB) return std::make_pair(uA, uB);
        i = j + 1;
    }
    return std::nullopt;
}

void TransferFunction::buildIndex()
{
    mSimd = SimdTables{};
    const size_t n = mPoints.size();
    if (n >= 2 && n <= size_t(kSimdPoints) && detail::cpuHasAvx2()) {
        mSimd.ok = true;
        mSimd.segments = int(n - 1);
        for (size_t s = 0; s + 1 < n; ++s) {
            const ControlPoint& p0 = mPoints[s];
            const ControlPoint& p1 = mPoints[s + 1];
            mSimd.u0[s] = p0.u;
            mSimd.du[s] = p1.u - p0.u;
            const float c0[4] = {p0.c.r, p0.c.g, p0.c.b, p0.c.a};
            const float c1[4] = {p1.c.r, p1.c.g, p1.c.b, p1.c.a};
            for (int k = 0; k < 4; ++k) {
                mSimd.c0[k][s] = c0[k];
                mSimd.dc[k][s] = c1[k] - c0[k];
            }
        }
        for (size_t i = 1; i + 1 < n; ++i) mSimd.inner[i - 1] = mPoints[i].u;
        // (positions strictly increase, so every du > 0 and w is finite wherever u is)
        for (int k = 0; k < 4; ++k) {
            const float v = mSimd.c0[k][0];
            bool same = !std::signbit(v);
            for (size_t s = 0; s + 1 < n; ++s) {
                same = same && mSimd.c0[k][s] == v && mSimd.dc[k][s] == 0.0f;
            }
            mSimd.constant[k] = same;
        }
    }

    size_t i = std::min<size_t>(1, mPoints.size() - 1);
    for (int b = 0; b < kBins; ++b) {
        const float edge = float(b) / float(kBins);
        while (i + 1 < mPoints.size() && mPoints[i].u < edge) ++i;
        mStart[b] = uint32_t(i);
    }
}

std::string TransferFunction::toText() const
{
    std::ostringstream s;
    s << std::setprecision(9);
    for (const ControlPoint& p : mPoints) {
        s << p.u << ' ' << p.c.r << ' ' << p.c.g << ' ' << p.c.b << ' ' << p.c.a << '\n';
    }
    return s.str();
}

TransferFunction TransferFunction::parse(const std::string& text, const std::string& source)
{
    std::vector<ControlPoint> points;
    std::istringstream in(text);
    std::string line;
    int lineNo = 0;
    while (std::getline(in, line)) {
        ++lineNo;
        const std::string where = "transfer function '" + source + "' line " +
                                  std::to_string(lineNo) + " ('" + line + "')";
        if (const size_t hash = line.find('#'); hash != std::string::npos) line.erase(hash);
        std::istringstream fields(line);
        std::vector<double> v;
        std::string tok;
        while (fields >> tok) {
            char* end = nullptr;
            const double x = std::strtod(tok.c_str(), &end);
            if (end == tok.c_str() || *end != '\0') {
                throw InputError(where + ": '" + tok + "' is not a number");
            }
            v.push_back(x);
        }
        if (v.empty()) continue;
        if (v.size() != 5) {
            throw InputError(where + ": expected 5 numbers 'value r g b a', found " +
                             std::to_string(v.size()));
        }
        for (double x : v) {
            if (!(x >= 0.0 && x <= 1.0)) {
                throw InputError(where + ": every number must lie in [0, 1]");
            }
        }
        if (!points.empty() && !(float(v[0]) > points.back().u)) {
            throw InputError(where + ": positions must be strictly increasing");
        }
        points.push_back(
            ControlPoint{float(v[0]), Rgba{float(v[1]), float(v[2]), float(v[3]), float(v[4])}});
    }
    if (points.empty()) throw InputError("transfer function '" + source + "' has no points");
    return TransferFunction(std::move(points), source);
}

TransferFunction TransferFunction::fromPresetOrFile(const std::string& nameOrPath)
{
    const auto& p = presets();
    if (auto it = p.find(nameOrPath); it != p.end()) {
        TransferFunction tf = parse(it->second, it->first);
        return tf;
    }
    std::ifstream f(nameOrPath);
    if (!f) {
        const std::vector<std::string> names = presetNames();
        throw InputError("transfer function '" + nameOrPath + "' is neither a built-in preset" +
                         didYouMean(nameOrPath, names) + " (" + join(names, ", ") +
                         ") nor a readable file");
    }
    std::ostringstream s;
    s << f.rdbuf();
    return parse(s.str(), nameOrPath);
}

std::vector<std::string> TransferFunction::presetNames()
{
    std::vector<std::string> names;
    for (const auto& kv : presets()) names.push_back(kv.first);
    return names;
}

bool TransferFunction::classify8(const float* values, float lo, float invRange, Rgba* out,
                                 float* opacities) const
{
#ifdef VDBC_SIMD_AVX2
    if (!mSimd.ok) return false;
    classify8Avx2(mSimd, mPoints.front(), mPoints.back(), values, lo, invRange, out, opacities);
    return true;
#else
    return false;
#endif
}

} // namespace vdbc
