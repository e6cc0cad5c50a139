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
/// extinction). A shorter segment (the last one of each ray) is looked up too: the opacity per
/// unit of a linear segment does not depend on its length (tau = d int_0^1 sigma(u_f + (u_b -
/// u_f) x) dx), so the table's is its own; its colour is that of the regular length, whose
/// self-absorption differs: that colour, a weighted mean of c along the segment, is off by at
/// most the range of c over the segment times the regular segment's opacity. Every segment of
/// a ray whose regular step has another world length (non-uniform voxels) is integrated
/// directly (PreIntegrationTable::segment), not looked up. The table is built once per
/// render, on every core.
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
///
/// Front to back, the samples come in the runs of RegularSampling::marchSpans over @a gaps
/// (the skip structure `regular` uses, IntegratorBase::findGaps; null: none). A tree run's
/// values are read eight at a time (TrilinearRecon::sample8: the dense copy in SIMD, the same
/// values as one by one). In a gap, the first sample closes the segment before it; the
/// segments between two samples of the gap add nothing, exactly as the model says, when the
/// gap is of values the transfer function makes transparent (their linear values between two
/// such samples stay inside the transparent interval) or of zeros whose constant segment
/// looks up as transparent; then only the last sample of the gap is read (its value starts the
/// next segment), and the count grows by the samples of the gap. Back to front reads every
/// sample (no gaps).
template<class AccT>
void integratePreIntegratedRay(const IsRay& ray, double t0, double t1, const RegularSampling& sampling,
                               const AccT& acc, const Classifier& classify, const ExactTransfer& xtf,
                               const PreIntegrationTable& table, const IntegratorSettings& s,
                               std::vector<RaySample>& buffer, std::vector<RaySample>* record,
                               RayRecord& rec, GapList* gaps = nullptr)
{
    rec.hit = true;
    rec.entry = t0;
    rec.exit = t1;
    if (record) record->clear();
    ValueRange range;
    // The table serves the ray when its regular segments have the table's length: then for
    // them and for the shorter last one (see the @file comment)
    const double dStd = table.length();
    const double dtRay = sampling.world ? sampling.step : sampling.step / ray.dir.length();
    const bool tabled = std::abs(dtRay - dStd) <= 1e-9 * dStd;
    auto segColour = [&](double ta, float ua, double tb, float ub) {
        const double d = std::abs(tb - ta);
        if (tabled && d <= dStd * (1.0 + 1e-9)) return table.lookup(ua, ub);
        return PreIntegrationTable::segment(xtf, ua, ub, d, s.opacityUnit);
    };
    const bool ftb = s.direction == Direction::FrontToBack;
    RayAccumulator image(s, rec, t0, ftb && s.trackThresholds, ftb ? s.stopOpacity : 2.0);
    bool first = true;
    double tPrev = t0;
    float uPrev = 0.0f;
    buffer.clear();
    // The sample at t of value v: it ends the segment from the previous one, composited
    // (or, @a clear, known to add nothing: only counted)
    auto take = [&](double t, float v, bool clear = false) VDBC_INLINE_LAMBDA {
        const float u = classify.normalise(v);
        if (s.valueRange) range.add(v);
        bool more = true;
        if (first) {
            more = image.addPoint(t, Rgba{}); // (ends no segment; settles the thresholds of 0)
        } else if (clear) {
            image.addTransparentRun(1, t, Rgba{});
        } else {
            more = image.addSlab(tPrev, t, segColour(tPrev, uPrev, t, u));
        }
        first = false;
        if (!ftb) buffer.push_back(RaySample{t, v, Rgba{}, 0.0, 0.0f, double(u)});
        if (record) record->push_back(RaySample{t, v, classify(v), 0.0, image.opacity()});
        tPrev = t;
        uPrev = u;
        return more;
    };
    if (ftb) {
        auto treeRun = [&](uint64_t kFirst, uint64_t kLast, double base, double dt) {
            double ts[8];
            float vs[8];
            for (uint64_t k = kFirst; k <= kLast; k += 8) {
                const int n = int(std::min(uint64_t(8), kLast - k + 1));
                if (!TrilinearRecon::sample8(acc, ray.eye, ray.dir, base, k, dt, n, kLast, ts, vs)) {
                    for (int j = 0; j < n; ++j) {
                        ts[j] = base + double(k + uint64_t(j)) * dt;
                        vs[j] = TrilinearRecon::sample(acc, ray.pos(ts[j]));
                    }
                }
                for (int j = 0; j < n; ++j) {
                    if (!take(ts[j], vs[j])) return false;
                }
            }
            return true;
        };
        // (only called with gaps)
        auto valueInGap = [&](double t) {
            return gaps->zeros() ? TrilinearRecon::sample(ZeroAccessor{}, ray.pos(t))
                                 : TrilinearRecon::sample(acc, ray.pos(t));
        };
        auto gapRun = [&](uint64_t kFirst, uint64_t kLast, double base, double dt) {
            const double tFirst = base + double(kFirst) * dt;
            if (!take(tFirst, valueInGap(tFirst))) return false;
            if (kLast == kFirst) return true;
            // Segments inside the gap: transparent values, or zeros (one constant segment)
            const bool clear = !gaps->zeros() || !(segColour(0.0, uPrev, dt, uPrev).a > 0.0f);
            if (clear && !record) {
                const double tLast = base + double(kLast) * dt;
                image.addTransparentRun(uint32_t(kLast - kFirst), tLast, Rgba{});
                tPrev = tLast;
                uPrev = classify.normalise(valueInGap(tLast));
                return true;
            }
            for (uint64_t k = kFirst + 1; k <= kLast; ++k) {
                const double t = base + double(k) * dt;
                if (!take(t, valueInGap(t), clear)) return false;
            }
            return true;
        };
        const double gapTol = 1e-9 / ray.dir.length(); // (integrateRay's)
        auto visitExit = [&](double t, const Vec3d& isPos) {
            const bool zero = gaps && gaps->zeros() && gaps->inGap(t, gapTol);
            return take(t, zero ? TrilinearRecon::sample(ZeroAccessor{}, isPos)
                                : TrilinearRecon::sample(acc, isPos));
        };
        sampling.marchSpans(ray, t0, t1, gaps, gapTol, treeRun, gapRun, visitExit);
    } else {
        sampling.march(ray, t0, t1, [&](double t, const Vec3d& isPos) {
            return take(t, TrilinearRecon::sample(acc, isPos));
        });
    }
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
