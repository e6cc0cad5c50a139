/// @file PreIntegrated.h
/// @brief Pre-integrated classification (`preint`; Engel, Kraus and Ertl 2001): each segment's
/// colour and opacity from a table indexed by its front and back data values.
///
/// Samples and data model as `regular` (RegularSampling: the entry, t0 + k dt, the exit;
/// trilinear data values). Between two samples the normalised value u is taken to vary
/// linearly from u_f to u_b; the segment's optical depth and emission are those of the
/// continuous model along that linear u (ExactAccumulator on a linear ExactCell: absorption
/// inside the segment included, the TF's control points inside the segment handled), so the
/// transfer function's high frequencies are integrated exactly instead of being sampled. The
/// table holds, for the regular segment length d (step times the voxel size) and u_f, u_b on
/// an n x n grid over [0, 1] (linear on the two triangles of each table cell, split along the diagonal of constant
/// segments; values outside clamped), the per-unit
/// opacity a = 1 - exp(-tau unit / d) and the colour C / (1 - exp(-tau)); the compositing is
/// every variant's (RayAccumulator::addSlab: alpha = 1 - (1 - a)^(d / unit) gives back
/// 1 - exp(-tau); thresholds located inside the segment as for a slab of constant
/// extinction). Segments of another length (the last one of each ray; every segment of rays
/// whose index-space direction has another length, non-uniform voxels) are integrated directly
/// (PreIntegrationTable::segment), not looked up. The table is built once per render, on
/// every core.
#pragma once

#include "vdbc/integrate/Compositing.h"
#include "vdbc/integrate/ExactIntegrator.h"
#include "vdbc/integrate/RayIntegrator.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace vdbc {

class PreIntegrationTable
{
public:
    /// @param length the segment length the table is for (world), @param unit opacity unit
    PreIntegrationTable(const ExactTransfer& tf, double length, double unit, int n = 256)
        : mN(n), mLength(length)
    {
        mTable.resize(size_t(n) * size_t(n));
        tbb::parallel_for(tbb::blocked_range<int>(0, n), [&](const tbb::blocked_range<int>& r) {
            for (int i = r.begin(); i != r.end(); ++i) {
                for (int j = 0; j < n; ++j) {
                    mTable[size_t(i) * size_t(n) + size_t(j)] =
                        segment(tf, double(i) / (n - 1), double(j) / (n - 1), length, unit);
                }
            }
        });
    }

    double length() const { return mLength; }

    /// The segment of @a length from normalised value @a uf to @a ub (linear in between): its
    /// per-unit opacity and (not premultiplied) colour, from the continuous model to 1e-8 (panels
    /// no narrower than 1e-6 of the segment: a log singularity where a reaches 1 stops there).
    static Rgba segment(const ExactTransfer& tf, double uf, double ub, double length, double unit)
    {
        IntegratorSettings s;
        s.thresholds.clear();
        s.opacityUnit = unit;
        RayRecord rec;
        ExactRayStats stats;
        ExactAccumulator acc(tf, s, 1e-8, rec, 0.0, length, false, 2.0, stats, 1e-6);
        ExactCell cell;
        cell.length = length;
        const double vf = tf.denormalise(uf), vb = tf.denormalise(ub);
        cell.c[0] = vf;
        cell.c[1] = length > 0.0 ? (vb - vf) / length : 0.0;
        acc.addCell(cell, 0.0, length, nullptr);
        acc.finish();
        const ExactRayResult& r = acc.result();
        const double A = -std::expm1(-r.tau);
        if (!(A > 0.0)) return Rgba{};
        const double a = std::isinf(r.tau) ? 1.0 : -std::expm1(-r.tau * unit / length);
        auto clamp01 = [](double x) { return float(std::min(std::max(x, 0.0), 1.0)); };
        return Rgba{clamp01(r.rgba[0] / A), clamp01(r.rgba[1] / A), clamp01(r.rgba[2] / A), clamp01(a)};
    }

    /// Look-up at (uf, ub), each clamped to [0, 1]: linear on the two triangles of each table
    /// cell split along its diagonal u_f = u_b, so that a segment of constant value (on the
    /// diagonal) interpolates between the two diagonal nodes only (exact for a linear TF).
    Rgba lookup(float uf, float ub) const
    {
        const float m = float(mN - 1);
        const float x = std::min(std::max(uf, 0.0f), 1.0f) * m, y = std::min(std::max(ub, 0.0f), 1.0f) * m;
        const int i = std::min(int(x), mN - 2), j = std::min(int(y), mN - 2);
        const float fx = x - float(i), fy = y - float(j);
        const Rgba& v00 = mTable[size_t(i) * size_t(mN) + size_t(j)];
        const Rgba& v11 = mTable[size_t(i + 1) * size_t(mN) + size_t(j + 1)];
        // The third corner and the three weights of the triangle holding (fx, fy)
        const bool lower = fx >= fy;
        const Rgba& v3 = lower ? mTable[size_t(i + 1) * size_t(mN) + size_t(j)]
                               : mTable[size_t(i) * size_t(mN) + size_t(j + 1)];
        const float w00 = lower ? 1.0f - fx : 1.0f - fy;
        const float w3 = lower ? fx - fy : fy - fx;
        const float w11 = lower ? fy : fx;
        return Rgba{w00 * v00.r + w3 * v3.r + w11 * v11.r, w00 * v00.g + w3 * v3.g + w11 * v11.g,
                    w00 * v00.b + w3 * v3.b + w11 * v11.b, w00 * v00.a + w3 * v3.a + w11 * v11.a};
    }

private:
    int mN;
    double mLength;
    std::vector<Rgba> mTable; ///< [i * n + j]: u_f = i / (n - 1), u_b = j / (n - 1)
};

/// One ray of pre-integrated classification (see the @file comment); metrics as `regular`:
/// nSamples = samples (segments + 1), the value range over the samples, thresholds inside the
/// segment that crosses them (front to back from the entry, or back to front from the exit).
template<class AccT>
void integratePreIntegratedRay(const IsRay& ray, double t0, double t1, const RegularSampling& sampling,
                               const AccT& acc, const Classifier& classify, const ExactTransfer& xtf,
                               const PreIntegrationTable& table, const IntegratorSettings& s,
                               std::vector<RaySample>& buffer, std::vector<RaySample>* record,
                               RayRecord& rec)
{
    rec.hit = true;
    rec.entry = t0;
    rec.exit = t1;
    if (record) record->clear();
    ValueRange range;
    const double dStd = table.length();
    auto segColour = [&](double ta, float ua, double tb, float ub) {
        const double d = std::abs(tb - ta);
        if (std::abs(d - dStd) <= 1e-9 * dStd) return table.lookup(ua, ub);
        return PreIntegrationTable::segment(xtf, ua, ub, d, s.opacityUnit);
    };
    const bool ftb = s.direction == Direction::FrontToBack;
    RayAccumulator image(s, rec, t0, ftb && s.trackThresholds, ftb ? s.stopOpacity : 2.0);
    bool first = true;
    double tPrev = t0;
    float uPrev = 0.0f;
    buffer.clear();
    sampling.march(ray, t0, t1, [&](double t, const Vec3d& isPos) {
        const float v = TrilinearRecon::sample(acc, isPos);
        const float u = classify.normalise(v);
        if (s.valueRange) range.add(v);
        // The first sample ends no segment (and settles the thresholds of 0)
        const bool more = first ? image.addPoint(t, Rgba{})
                                : image.addSlab(tPrev, t, segColour(tPrev, uPrev, t, u));
        first = false;
        if (!ftb) buffer.push_back(RaySample{t, v, Rgba{}, 0.0, 0.0f, double(u)});
        if (record) record->push_back(RaySample{t, v, classify(v), 0.0, image.opacity()});
        tPrev = t;
        uPrev = u;
        return more;
    });
    image.finishImage();
    rec.nSamples = image.count();
    if (!ftb && s.trackThresholds && !buffer.empty()) {
        // The thresholds from the exit: the same segments (the same optical depth) backwards
        RayAccumulator back(s, rec, t1, true, 2.0);
        back.addPoint(buffer.back().t, Rgba{});
        for (size_t i = buffer.size() - 1; i > 0; --i) {
            const RaySample& b = buffer[i];
            const RaySample& f = buffer[i - 1];
            back.addSlab(b.t, f.t, segColour(f.t, float(f.key), b.t, float(b.key)));
        }
    }
    if (rec.nSamples > 0 && s.valueRange) {
        rec.minValue = range.lo();
        rec.maxValue = range.hi();
    }
}

} // namespace vdbc
