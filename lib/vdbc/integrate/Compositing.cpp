#include "vdbc/integrate/Compositing.h"

#include "vdbc/core/Simd.h"

namespace vdbc {

namespace {

#ifdef VDBC_SIMD_AVX2
/// Whether every lane of r0 (lanes 0-3) and r1 (4-7) set in @a lanes is within tol of c
/// (std::abs(r - c) <= tol).
__attribute__((target("avx2"))) inline bool allWithin(__m256d r0, __m256d r1, double c, double tol,
                                                      unsigned lanes)
{
    const __m256d sign = _mm256_set1_pd(-0.0), cv = _mm256_set1_pd(c), tv = _mm256_set1_pd(tol);
    const __m256d in0 = _mm256_cmp_pd(_mm256_andnot_pd(sign, _mm256_sub_pd(r0, cv)), tv, _CMP_LE_OQ);
    const __m256d in1 = _mm256_cmp_pd(_mm256_andnot_pd(sign, _mm256_sub_pd(r1, cv)), tv, _CMP_LE_OQ);
    const unsigned in = unsigned(_mm256_movemask_pd(in0)) | (unsigned(_mm256_movemask_pd(in1)) << 4);
    return (in & lanes) == lanes;
}

/// seg[j] = {alpha_j, trans_j} for four lanes.
__attribute__((target("avx2"))) inline void storePairs(__m256d alpha, __m256d trans,
                                                       SegmentOpacity* seg)
{
    static_assert(sizeof(SegmentOpacity) == 2 * sizeof(double), "two doubles");
    const __m256d lo = _mm256_unpacklo_pd(alpha, trans); // a0 t0 | a2 t2
    const __m256d hi = _mm256_unpackhi_pd(alpha, trans); // a1 t1 | a3 t3
    double* o = &seg[0].alpha;
    _mm256_storeu_pd(o, _mm256_permute2f128_pd(lo, hi, 0x20));
    _mm256_storeu_pd(o + 4, _mm256_permute2f128_pd(lo, hi, 0x31));
}

__attribute__((target("avx2"))) bool segments8(double tPrev, float aPrev, const double* ts,
                                               const float* as, double invUnit,
                                               SegmentOpacity* seg, unsigned lanes)
{
    // Each segment's ends: sample j - 1 and sample j
    const __m256d tEnd0 = _mm256_loadu_pd(ts), tEnd1 = _mm256_loadu_pd(ts + 4);
    const __m256d tBegin0 = _mm256_blend_pd(_mm256_permute4x64_pd(tEnd0, _MM_SHUFFLE(2, 1, 0, 0)),
                                            _mm256_set1_pd(tPrev), 0x1);
    const __m256d tBegin1 = _mm256_loadu_pd(ts + 3);
    const __m256 aEnd = _mm256_loadu_ps(as);
    const __m256 aBegin = _mm256_blend_ps(
        _mm256_permutevar8x32_ps(aEnd, _mm256_setr_epi32(0, 0, 1, 2, 3, 4, 5, 6)),
        _mm256_set1_ps(aPrev), 0x1);
    // r = |t_j - t_(j-1)| / unit
    const __m256d sign = _mm256_set1_pd(-0.0), inv = _mm256_set1_pd(invUnit);
    const __m256d r0 = _mm256_mul_pd(_mm256_andnot_pd(sign, _mm256_sub_pd(tEnd0, tBegin0)), inv);
    const __m256d r1 = _mm256_mul_pd(_mm256_andnot_pd(sign, _mm256_sub_pd(tEnd1, tBegin1)), inv);
    const bool unit = allWithin(r0, r1, 1.0, 1e-12, lanes);
    if (!unit && !allWithin(r0, r1, 0.5, 0.5e-12, lanes)) return false;
    // a = 0.5 (a_(j-1) + a_j) in double, m = 1 - a
    const __m256d half = _mm256_set1_pd(0.5), one = _mm256_set1_pd(1.0);
    const __m256d a[2] = {
        _mm256_mul_pd(half, _mm256_add_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(aBegin)),
                                          _mm256_cvtps_pd(_mm256_castps256_ps128(aEnd)))),
        _mm256_mul_pd(half, _mm256_add_pd(_mm256_cvtps_pd(_mm256_extractf128_ps(aBegin, 1)),
                                          _mm256_cvtps_pd(_mm256_extractf128_ps(aEnd, 1))))};
    for (int h = 0; h < 2; ++h) {
        const __m256d m = _mm256_sub_pd(one, a[h]);
        if (unit) {
            storePairs(a[h], m, seg + 4 * h); // {a, 1 - a}
        } else {
            // {a / (1 + sqrt(1 - a)), sqrt(1 - a)}
            const __m256d s = _mm256_sqrt_pd(m);
            storePairs(_mm256_div_pd(a[h], _mm256_add_pd(one, s)), s, seg + 4 * h);
        }
    }
    return true;
}

#endif

} // namespace

bool segmentOpacities8(double tPrev, float aPrev, const double* ts, const float* as,
                       double invUnit, SegmentOpacity* seg, unsigned lanes)
{
#ifdef VDBC_SIMD_AVX2
    return lanes != 0 && detail::cpuHasAvx2() &&
           segments8(tPrev, aPrev, ts, as, invUnit, seg, lanes & 0xffu);
#else
    (void)tPrev, (void)aPrev, (void)ts, (void)as, (void)invUnit, (void)seg, (void)lanes;
    return false;
#endif
}

} // namespace vdbc
