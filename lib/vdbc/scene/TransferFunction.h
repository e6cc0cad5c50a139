/// @file TransferFunction.h
/// @brief Classification: normalised data value -> RGBA, piecewise linear between control points.
///
/// A data value d is first normalised to u = (d - lo) / (hi - lo) by the value range (the
/// --range option, by default the data's min..max) and clamped to [0, 1]. The transfer function
/// then interpolates its control points linearly in u; below the first point it holds the first
/// point's value, above the last the last's. RGB is the emitted colour (not premultiplied);
/// A is the opacity of a slab of thickness `opacity unit` (one voxel of volume A unless
/// --opacity-unit says otherwise), corrected for the real segment length by the integrator.
///
/// Text format: one control point per line, "u r g b a", every number in [0, 1], u strictly
/// increasing; '#' starts a comment; blank lines are ignored; at least one point.
#pragma once

#include "vdbc/core/Inline.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace vdbc {

struct Rgba
{
    float r = 0, g = 0, b = 0, a = 0;
};

struct ControlPoint
{
    float u = 0;
    Rgba c;
};

class TransferFunction
{
public:
    TransferFunction() { buildIndex(); }
    /// @throw UsageError if the points are empty, not increasing or outside [0, 1].
    explicit TransferFunction(std::vector<ControlPoint> points, std::string name = "custom");

    /// RGBA at normalised value @a u (clamped to [0, 1]).
    VDBC_ALWAYS_INLINE Rgba operator()(float u) const
    {
        if (!(u > mPoints.front().u)) return mPoints.front().c; // also catches NaN
        if (u >= mPoints.back().u) return mPoints.back().c;
        // The first point at or above u: the linear search starts at the first point at or
        // above the lower edge of u's bin (u * kBins is exact in float: kBins is a power of 2)
        size_t i = mStart[std::min(int(u * float(kBins)), kBins - 1)];
        while (mPoints[i].u < u) ++i;
        const ControlPoint& p0 = mPoints[i - 1];
        const ControlPoint& p1 = mPoints[i];
        const float w = (u - p0.u) / (p1.u - p0.u);
        return Rgba{p0.c.r + w * (p1.c.r - p0.c.r), p0.c.g + w * (p1.c.g - p0.c.g),
                    p0.c.b + w * (p1.c.b - p0.c.b), p0.c.a + w * (p1.c.a - p0.c.a)};
    }

    /// operator()((values[j] - lo) * invRange) for j = 0..7 into out[j], eight at a time in
    /// SIMD (AVX2), bit for bit: the same operations in the same order, lane by lane, with
    /// the segment found by counting the points below u (the points increase, so that is the
    /// segment the bins find). False, with nothing written, where it cannot run: a transfer
    /// function of one point or of more than kSimdPoints, or a CPU without AVX2.
    /// @param opacities if not null, also receives the eight opacities out[j].a
    bool classify8(const float* values, float lo, float invRange, Rgba* out,
                   float* opacities = nullptr) const;
    /// Whether classify8() runs.
    bool simd() const { return mSimd.ok; }
    static constexpr int kSimdPoints = 17;

    /// classify8()'s tables, per segment s (points s and s + 1): u_s, u_(s+1) - u_s, and for
    /// r, g, b, a the value at s and its difference to s + 1 (the subtractions operator()
    /// makes, made once); inner: u_1 .. u_(n-2), the points a value is counted against.
    struct SimdTables
    {
        bool ok = false;
        int segments = 0;
        alignas(32) float u0[16] = {};
        alignas(32) float du[16] = {};
        alignas(32) float c0[4][16] = {};
        alignas(32) float dc[4][16] = {};
        float inner[16] = {};
        /// Channel k has one value at every point, not -0: c0 + w * 0 is that value for every
        /// finite w, and w can be infinite or NaN only where u lies outside the points' span
        /// (or is NaN), where an end point's colour is taken; so classify8() sets it without
        /// a look-up, the same bits
        bool constant[4] = {};
    };

    /// The largest interval [uA, uB] holding @a u on which the opacity is exactly 0, as
    /// operator() computes it (a run of points with opacity 0; -inf / +inf where the run
    /// holds the first / last point, whose opacity continues beyond it), or nullopt if @a u
    /// is not inside such a run.
    std::optional<std::pair<float, float>> transparentRun(float u) const;

    const std::vector<ControlPoint>& points() const { return mPoints; }
    const std::string& name() const { return mName; }
    /// The points in the text format (round-trips through parse()).
    std::string toText() const;

    /// Parse the text format; @a source names the file in messages.
    /// @throw InputError naming the source and line.
    static TransferFunction parse(const std::string& text, const std::string& source);
    /// A built-in preset by name, or a file path. @throw UsageError / InputError.
    static TransferFunction fromPresetOrFile(const std::string& nameOrPath);
    /// Names of the built-in presets.
    static std::vector<std::string> presetNames();

private:
    static constexpr int kBins = 256;
    void buildIndex();

    std::vector<ControlPoint> mPoints{ControlPoint{0.0f, {}}};
    std::array<uint32_t, kBins> mStart{}; ///< per bin b: the first i >= 1 with u_i >= b / kBins
    SimdTables mSimd;
    std::string mName = "none";
};

} // namespace vdbc
