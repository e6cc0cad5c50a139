#include "vdbc/access/BrickMap.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <new>
#include <cstring>
#include <limits>
#include <unordered_map>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "vdbc/core/Simd.h"

namespace vdbc {

namespace {

using FloatTree = openvdb::FloatTree;
using FloatLeaf = FloatTree::LeafNodeType;

static_assert(int(FloatLeaf::DIM) == BrickMap::kDim, "bricks are the float tree's leaves");

/// One block of the tree: its leaf, or the one value of all its voxels.
struct BlockInfo
{
    const float* leaf = nullptr; ///< the leaf's buffer, z fastest
    float value = 0.0f;          ///< without a leaf: the tile's or the background's value
};

/// What the values of a set of blocks allow as storage.
struct ValueScan
{
    bool integers = true;
    float lo = std::numeric_limits<float>::infinity();
    float hi = -std::numeric_limits<float>::infinity();

    /// A leaf's values, in loops the compiler vectorises (no early exit within a loop). lo and
    /// hi are kept only while every value is an integer (the only case that reads them).
    void addLeaf(const float* v)
    {
        // Every value an integer can be: |x| <= 2^24 (which excludes NaN and Inf) and not
        // -0.0, tested on the bits (the positive floats are ordered as their bit patterns)
        uint32_t bits[FloatLeaf::SIZE];
        std::memcpy(bits, v, sizeof bits);
        uint32_t bad = 0;
        for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i) {
            bad |= uint32_t((bits[i] & 0x7fffffffu) > 0x4b800000u) | uint32_t(bits[i] == 0x80000000u);
        }
        if (bad) {
            integers = false;
            return;
        }
        // Every |v| <= 2^24: the conversions are defined, and an integer keeps its value
        // through int32 (so the integers' range is the floats')
        int32_t l = std::numeric_limits<int32_t>::max(), h = std::numeric_limits<int32_t>::min();
        for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i) {
            const int32_t k = int32_t(v[i]);
            bad |= uint32_t(float(k) != v[i]);
            l = k < l ? k : l;
            h = k > h ? k : h;
        }
        if (bad) {
            integers = false;
            return;
        }
        lo = std::min(lo, float(l));
        hi = std::max(hi, float(h));
    }

    void add(float v)
    {
        // An integer of magnitude <= 2^24 (exact in float, and so is every offset and sum
        // below), and not -0.0 (offset + smallest would give +0.0)
        if (!(std::abs(v) <= 16777216.0f) || float(int32_t(v)) != v ||
            (v == 0.0f && std::signbit(v))) {
            integers = false;
            return;
        }
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    void join(const ValueScan& o)
    {
        integers = integers && o.integers;
        lo = std::min(lo, o.lo);
        hi = std::max(hi, o.hi);
    }
};


#ifdef VDBC_SIMD_AVX2

/// The dense copy as the SIMD batch reads it.
struct DenseView
{
    const void* store;
    int org[3];
    uint32_t last[3]; ///< the largest offset from org of a cell's lowest corner (n - 2)
    uint32_t n1, n2, sx, sy;
    float bias;
};

/// lerp(a, b, w) = a + float(double(b - a) * w) in eight lanes, w in two halves of four:
/// TrilinearRecon's (and tools::BoxSampler's) arithmetic, one rounding per operation.
__attribute__((target("avx2"))) inline __m256 lerp8(__m256 a, __m256 b, __m256d wLo,
                                                     __m256d wHi)
{
    const __m256 d = _mm256_sub_ps(b, a);
    const __m128 lo = _mm256_cvtpd_ps(_mm256_mul_pd(_mm256_cvtps_pd(_mm256_castps256_ps128(d)), wLo));
    const __m128 hi = _mm256_cvtpd_ps(_mm256_mul_pd(_mm256_cvtps_pd(_mm256_extractf128_ps(d, 1)), wHi));
    return _mm256_add_ps(a, _mm256_set_m128(hi, lo));
}

/// The 2 (8-bit storage) or 4 (16-bit) bytes at @a p, as an int.
template<class PairT>
inline int loadPair(const void* p)
{
    PairT q;
    std::memcpy(&q, p, sizeof(PairT));
    return int(q);
}

/// [a0 a1 b0 b1]: the two floats at @a a and the two at @a b.
inline __m128 twoPairs(const float* a, const float* b)
{
    const __m128 lo = _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(a)));
    return _mm_loadh_pi(lo, reinterpret_cast<const __m64*>(b));
}

/// The two floats at each of @a p0 .. @a p7 (lane j's pair at pj) as two registers: z0 the
/// first of each pair, z1 the second.
__attribute__((target("avx2"))) inline void pairsToLanes(const float* p0, const float* p1,
                                                         const float* p2, const float* p3,
                                                         const float* p4, const float* p5,
                                                         const float* p6, const float* p7,
                                                         __m256& z0, __m256& z1)
{
    // [z0 z1] of lanes j and j + 1 in one register, then the evens and the odds
    const __m128 p01 = twoPairs(p0, p1), p23 = twoPairs(p2, p3), p45 = twoPairs(p4, p5),
                 p67 = twoPairs(p6, p7);
    z0 = _mm256_set_m128(_mm_shuffle_ps(p45, p67, _MM_SHUFFLE(2, 0, 2, 0)),
                         _mm_shuffle_ps(p01, p23, _MM_SHUFFLE(2, 0, 2, 0)));
    z1 = _mm256_set_m128(_mm_shuffle_ps(p45, p67, _MM_SHUFFLE(3, 1, 3, 1)),
                         _mm_shuffle_ps(p01, p23, _MM_SHUFFLE(3, 1, 3, 1)));
}

/// The two values at z and z + 1 of every lane's cell row, which starts at element
/// ix[j] + off. Scalar loads of each lane's pair put together in registers: on the machines
/// of docs/BENCHMARKS.md the AVX2 gather instructions measured slower than these.
template<class T>
__attribute__((target("avx2"))) inline void rowPair(const DenseView& v, const uint32_t (&ix)[8],
                                                    uint32_t off, __m256& z0, __m256& z1)
{
    const T* s = static_cast<const T*>(v.store) + off;
    if constexpr (std::is_same_v<T, float>) {
        pairsToLanes(s + ix[0], s + ix[1], s + ix[2], s + ix[3], s + ix[4], s + ix[5], s + ix[6],
                     s + ix[7], z0, z1);
    } else {
        // Each lane's pair in one load of 2 (8-bit) or 4 (16-bit) bytes, little-endian,
        // inserted straight into a register (no store and reload)
        __m256i lo, hi;
        if constexpr (std::is_same_v<T, uint8_t>) {
            __m128i w = _mm_cvtsi32_si128(loadPair<uint16_t>(s + ix[0]));
            w = _mm_insert_epi16(w, loadPair<uint16_t>(s + ix[1]), 1);
            w = _mm_insert_epi16(w, loadPair<uint16_t>(s + ix[2]), 2);
            w = _mm_insert_epi16(w, loadPair<uint16_t>(s + ix[3]), 3);
            w = _mm_insert_epi16(w, loadPair<uint16_t>(s + ix[4]), 4);
            w = _mm_insert_epi16(w, loadPair<uint16_t>(s + ix[5]), 5);
            w = _mm_insert_epi16(w, loadPair<uint16_t>(s + ix[6]), 6);
            w = _mm_insert_epi16(w, loadPair<uint16_t>(s + ix[7]), 7);
            lo = _mm256_cvtepu16_epi32(_mm_and_si128(w, _mm_set1_epi16(0xff)));
            hi = _mm256_cvtepu16_epi32(_mm_srli_epi16(w, 8));
        } else {
            __m128i a = _mm_cvtsi32_si128(loadPair<uint32_t>(s + ix[0]));
            a = _mm_insert_epi32(a, loadPair<uint32_t>(s + ix[1]), 1);
            a = _mm_insert_epi32(a, loadPair<uint32_t>(s + ix[2]), 2);
            a = _mm_insert_epi32(a, loadPair<uint32_t>(s + ix[3]), 3);
            __m128i b = _mm_cvtsi32_si128(loadPair<uint32_t>(s + ix[4]));
            b = _mm_insert_epi32(b, loadPair<uint32_t>(s + ix[5]), 1);
            b = _mm_insert_epi32(b, loadPair<uint32_t>(s + ix[6]), 2);
            b = _mm_insert_epi32(b, loadPair<uint32_t>(s + ix[7]), 3);
            const __m256i w = _mm256_set_m128i(b, a);
            lo = _mm256_and_si256(w, _mm256_set1_epi32(0xffff));
            hi = _mm256_srli_epi32(w, 16);
        }
        // BrickMap::element(): float(offset) + bias, as the table holds it for 8 bits
        const __m256 bias = _mm256_set1_ps(v.bias);
        z0 = _mm256_add_ps(_mm256_cvtepi32_ps(lo), bias);
        z1 = _mm256_add_ps(_mm256_cvtepi32_ps(hi), bias);
    }
}

/// The times, cells and weights of a batch of eight regular samples: ts[j] = base + (k + j) dt,
/// position p = eye + dir ts[j], cell floor(p) (detail::floorInt: truncate, then one less where
/// that rounded up) and weights p - floor(p), lane by lane as TrilinearRecon::sample computes
/// them (times exact while k + j < 2^52). Lanes at and past n are computed too (further along
/// the ray); the callers keep them out of their decisions. An axis along which the ray does
/// not move is computed once for all lanes.
struct Cells8
{
    __m256d t[2];
    __m256d w[3][2];
    __m256i cell[3];
};

/// cells8 (Cells8) and lerpCorners8 are always inlined, so that their corners and weights
/// stay in registers rather than pass through the stack.
__attribute__((target("avx2"), always_inline)) inline void cells8(const Vec3d& eye,
                                                                  const Vec3d& dir, double base,
                                                                  uint64_t k, double dt,
                                                                  Cells8& c)
{
    const __m256d kd = _mm256_set1_pd(double(k)), dtv = _mm256_set1_pd(dt),
                  basev = _mm256_set1_pd(base);
    c.t[0] = _mm256_add_pd(basev, _mm256_mul_pd(_mm256_add_pd(kd, _mm256_setr_pd(0, 1, 2, 3)), dtv));
    c.t[1] = _mm256_add_pd(basev, _mm256_mul_pd(_mm256_add_pd(kd, _mm256_setr_pd(4, 5, 6, 7)), dtv));
    const __m256d one = _mm256_set1_pd(1.0);
    // Every lane's time finite (t - t is zero only then): asked only for an axis the ray does
    // not move along
    auto finiteTimes = [&c]() __attribute__((target("avx2"))) {
        const __m256d zero = _mm256_setzero_pd();
        return (_mm256_movemask_pd(_mm256_cmp_pd(_mm256_sub_pd(c.t[0], c.t[0]), zero, _CMP_EQ_OQ)) &
                _mm256_movemask_pd(_mm256_cmp_pd(_mm256_sub_pd(c.t[1], c.t[1]), zero, _CMP_EQ_OQ))) == 0xf;
    };
    for (int a = 0; a < 3; ++a) {
        if (dir[a] == 0.0 && eye[a] != 0.0 && std::isfinite(eye[a]) && finiteTimes()) {
            // The ray does not move along this axis (an axis-aligned view): eye + dir t is
            // the eye itself at every finite time, whatever the signs of the zeros (the eye
            // is not zero), so the cell and weight are those of every lane, computed once
            // by the same operations
            const __m128d p = _mm_set_sd(eye[a]);
            const __m128d tr = _mm_cvtepi32_pd(_mm_cvttpd_epi32(p));
            const __m128d fl = _mm_sub_sd(tr, _mm_and_pd(_mm_cmplt_sd(p, tr), _mm_set_sd(1.0)));
            c.w[a][0] = c.w[a][1] = _mm256_broadcastsd_pd(_mm_sub_sd(p, fl));
            c.cell[a] = _mm256_set1_epi32(_mm_cvttsd_si32(fl));
            continue;
        }
        __m128i cell[2];
        for (int h = 0; h < 2; ++h) {
            const __m256d p = _mm256_add_pd(_mm256_set1_pd(eye[a]),
                                            _mm256_mul_pd(_mm256_set1_pd(dir[a]), c.t[h]));
            const __m256d tr = _mm256_cvtepi32_pd(_mm256_cvttpd_epi32(p));
            const __m256d fl = _mm256_sub_pd(tr, _mm256_and_pd(_mm256_cmp_pd(p, tr, _CMP_LT_OQ), one));
            c.w[a][h] = _mm256_sub_pd(p, fl);
            cell[h] = _mm256_cvttpd_epi32(fl);
        }
        c.cell[a] = _mm256_set_m128i(cell[1], cell[0]);
    }
}

/// The trilinear values of eight cells from their corners, d[di][dj][dk] in eight lanes:
/// z, then y, then x (TrilinearRecon::sample), into vs.
__attribute__((target("avx2"), always_inline)) inline void lerpCorners8(
    const __m256 (&d)[2][2][2], const __m256d (&w)[3][2], float* vs)
{
    const __m256 c00 = lerp8(d[0][0][0], d[0][0][1], w[2][0], w[2][1]);
    const __m256 c01 = lerp8(d[0][1][0], d[0][1][1], w[2][0], w[2][1]);
    const __m256 c10 = lerp8(d[1][0][0], d[1][0][1], w[2][0], w[2][1]);
    const __m256 c11 = lerp8(d[1][1][0], d[1][1][1], w[2][0], w[2][1]);
    const __m256 c0 = lerp8(c00, c01, w[1][0], w[1][1]);
    const __m256 c1 = lerp8(c10, c11, w[1][0], w[1][1]);
    _mm256_storeu_ps(vs, lerp8(c0, c1, w[0][0], w[0][1]));
}

/// BrickMap::trilinearRun8 on the dense copy, stored as T.
template<class T>
__attribute__((target("avx2"))) bool denseTrilinear8(const DenseView& v, const Vec3d& eye,
                                                     const Vec3d& dir, double base, uint64_t k,
                                                     double dt, int n, double* ts, float* vs)
{
    if (k >= (uint64_t(1) << 52)) return false;
    Cells8 c;
    cells8(eye, dir, base, k, dt, c);
    const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const __m256i valid = _mm256_cmpgt_epi32(_mm256_set1_epi32(n), lanes);
    __m256i rel[3];
    __m256i inside = valid;
    for (int a = 0; a < 3; ++a) {
        // Offsets from the copy's origin, as unsigned (below it: huge, outside)
        const __m256i r = _mm256_sub_epi32(c.cell[a], _mm256_set1_epi32(v.org[a]));
        const __m256i lim = _mm256_set1_epi32(int(v.last[a]));
        inside = _mm256_and_si256(inside, _mm256_cmpeq_epi32(_mm256_min_epu32(r, lim), r));
        rel[a] = _mm256_and_si256(r, valid); // lanes past n read the first cell
    }
    // Every lane in use must have its cell inside the copy
    if (_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(inside, valid))) != 0xff) {
        return false;
    }
    alignas(32) uint32_t ix[8];
    const __m256i idx = _mm256_add_epi32(
        _mm256_mullo_epi32(_mm256_add_epi32(_mm256_mullo_epi32(rel[0], _mm256_set1_epi32(int(v.n1))),
                                            rel[1]),
                           _mm256_set1_epi32(int(v.n2))),
        rel[2]);
    _mm256_store_si256(reinterpret_cast<__m256i*>(ix), idx);
    // The eight corners, data[di][dj][dk] as BoxSampler lays them out
    __m256 d[2][2][2];
    rowPair<T>(v, ix, 0, d[0][0][0], d[0][0][1]);
    rowPair<T>(v, ix, v.sy, d[0][1][0], d[0][1][1]);
    rowPair<T>(v, ix, v.sx, d[1][0][0], d[1][0][1]);
    rowPair<T>(v, ix, v.sx + v.sy, d[1][1][0], d[1][1][1]);
    lerpCorners8(d, c.w, vs);
    _mm256_storeu_pd(ts, c.t[0]);
    _mm256_storeu_pd(ts + 4, c.t[1]);
    return true;
}

/// detail::treeCells8 (BrickMap.h).
__attribute__((target("avx2"))) bool treeCells8Avx2(const Vec3d& eye, const Vec3d& dir,
                                                    double base, uint64_t k, double dt, int n,
                                                    detail::TreeBatch8& b)
{
    if (k >= (uint64_t(1) << 52)) return false;
    Cells8 c;
    cells8(eye, dir, base, k, dt, c);
    // Every lane in use has its cell within +-2^30 (a position beyond int range, or NaN,
    // truncates to INT_MIN)
    const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const __m256i valid = _mm256_cmpgt_epi32(_mm256_set1_epi32(n), lanes);
    const __m256i lo = _mm256_set1_epi32(-(1 << 30)), hi = _mm256_set1_epi32(1 << 30);
    __m256i in = valid;
    for (int a = 0; a < 3; ++a) {
        in = _mm256_and_si256(in, _mm256_and_si256(_mm256_cmpgt_epi32(c.cell[a], lo),
                                                   _mm256_cmpgt_epi32(hi, c.cell[a])));
        _mm256_store_si256(reinterpret_cast<__m256i*>(b.cell[a]), c.cell[a]);
        _mm256_store_pd(b.w[a], c.w[a][0]);
        _mm256_store_pd(b.w[a] + 4, c.w[a][1]);
    }
    if (_mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(in, valid))) != 0xff) {
        return false;
    }
    _mm256_store_pd(b.ts, c.t[0]);
    _mm256_store_pd(b.ts + 4, c.t[1]);
    return true;
}

/// detail::treeLerp8 (BrickMap.h).
__attribute__((target("avx2"))) void treeLerp8Avx2(const detail::TreeBatch8& b, float* vs)
{
    __m256 d[2][2][2];
    for (int r = 0; r < 4; ++r) {
        const float* const* p = b.rows[r];
        pairsToLanes(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], d[r >> 1][r & 1][0],
                     d[r >> 1][r & 1][1]);
    }
    __m256d w[3][2];
    for (int a = 0; a < 3; ++a) {
        w[a][0] = _mm256_load_pd(b.w[a]);
        w[a][1] = _mm256_load_pd(b.w[a] + 4);
    }
    lerpCorners8(d, w, vs);
}

#endif // VDBC_SIMD_AVX2

} // namespace

struct BrickMapBuilder
{
    /// @a f(store) with the typed view of the map's storage (uint8_t*, uint16_t* or float*).
    template<class F>
    static void withStore(BrickMap& map, F&& f)
    {
        switch (map.mStorage) {
        case BrickMap::Storage::U8: f(map.mU8); return;
        case BrickMap::Storage::U16: f(map.mU16); return;
        case BrickMap::Storage::F32: f(map.mF32); return;
        }
    }

    /// Storage for @a n elements of T, uninitialised. Blocks of megabytes are aligned to 2 MiB
    /// and marked for transparent huge pages (Linux): a fresh 4 KiB page costs a fault on
    /// first touch (about 15 us on the virtual machines of docs/BENCHMARKS.md), a huge page one
    /// fault per 2 MiB.
    template<class T>
    static T* allocate(BrickMap& map, size_t n)
    {
        constexpr size_t kHuge = size_t(2) << 20;
        const size_t bytes = std::max<size_t>(n * sizeof(T), 1);
        void* p = nullptr;
        if (bytes >= 2 * kHuge) {
            p = std::aligned_alloc(kHuge, (bytes + kHuge - 1) / kHuge * kHuge);
#if defined(__linux__) && defined(MADV_HUGEPAGE)
            if (p) ::madvise(p, (bytes + kHuge - 1) / kHuge * kHuge, MADV_HUGEPAGE);
#endif
        } else {
            p = std::malloc(bytes);
        }
        if (!p) throw std::bad_alloc();
        map.mStore.reset(p);
        return static_cast<T*>(p);
    }

    template<class T>
    static void fillDense(BrickMap& map, T*& store,
                          const std::vector<BlockInfo>& info, const uint32_t (&ext)[3],
                          const int (&blockLo)[3]);

    template<class T>
    static void fill(BrickMap& map, T*& store, const std::vector<BlockInfo>& info,
                     const uint32_t (&ext)[3], const std::vector<uint32_t>& brickBlocks,
                     const std::vector<float>& constants)
    {
        constexpr int S = BrickMap::kSide, D = BrickMap::kDim;
        const float bias = map.mBias;
        auto encode = [bias](float v) -> T {
            if constexpr (std::is_same_v<T, float>) {
                return v;
            } else {
                return T(int32_t(v) - int32_t(bias));
            }
        };
        // Every element is written below: no zero-fill first
        store = allocate<T>(map, size_t(map.mBrickCount) * BrickMap::kBrick + constants.size());
        const size_t constBase = size_t(map.mBrickCount) * BrickMap::kBrick;
        for (size_t i = 0; i < constants.size(); ++i) store[constBase + i] = encode(constants[i]);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, brickBlocks.size(), 64),
                          [&](const tbb::blocked_range<size_t>& r) {
            for (size_t n = r.begin(); n != r.end(); ++n) {
                const uint32_t b = brickBlocks[n];
                const uint32_t bz = b % map.mDim[2], by = (b / map.mDim[2]) % map.mDim[1],
                               bx = b / (map.mDim[2] * map.mDim[1]);
                T* out = store + map.mTable[b];
                // The 9^3 voxels come from the block and its 7 upper neighbours
                const BlockInfo* nbr[2][2][2];
                for (int i = 0; i < 2; ++i)
                    for (int j = 0; j < 2; ++j)
                        for (int k = 0; k < 2; ++k)
                            nbr[i][j][k] = &info[(size_t(bx + i) * ext[1] + (by + j)) * ext[2] + (bz + k)];
                for (int x = 0; x < S; ++x) {
                    for (int y = 0; y < S; ++y) {
                        T* row = out + (x * S + y) * S;
                        for (int k = 0; k < 2; ++k) {
                            const BlockInfo& bi = *nbr[x >> 3][y >> 3][k];
                            const int z0 = k * D, z1 = k ? S : D; // z in [z0, z1)
                            if (bi.leaf) {
                                const float* src = bi.leaf + ((x & 7) << 6) + ((y & 7) << 3);
                                for (int z = z0; z < z1; ++z) row[z] = encode(src[z & 7]);
                            } else {
                                const T v = encode(bi.value);
                                for (int z = z0; z < z1; ++z) row[z] = v;
                            }
                        }
                    }
                }
            }
        });
    }
};

/// The dense layout: every voxel of [org, org + n - 1], x slowest, z fastest, from the blocks
/// of the extended table.
template<class T>
void BrickMapBuilder::fillDense(BrickMap& map, T*& store, const std::vector<BlockInfo>& info,
               const uint32_t (&ext)[3], const int (&blockLo)[3])
{
    const uint32_t n0 = map.mN[0], n1 = map.mN[1], n2 = map.mN[2];
    store = allocate<T>(map, size_t(n0) * n1 * n2);
    const float bias = map.mBias;
    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n0), [&](const tbb::blocked_range<uint32_t>& r) {
        for (uint32_t x = r.begin(); x != r.end(); ++x) {
            const int ax = map.mOrg[0] + int(x);
            const size_t bx = size_t((ax >> BrickMap::kLog2) - blockLo[0]);
            for (uint32_t y = 0; y < n1; ++y) {
                const int ay = map.mOrg[1] + int(y);
                const size_t by = size_t((ay >> BrickMap::kLog2) - blockLo[1]);
                T* row = store + (size_t(x) * n1 + y) * n2;
                const int local = ((ax & 7) << 6) | ((ay & 7) << 3);
                uint32_t z = 0;
                while (z < n2) {
                    const int az = map.mOrg[2] + int(z);
                    const BlockInfo& bi =
                        info[(bx * ext[1] + by) * ext[2] + size_t((az >> BrickMap::kLog2) - blockLo[2])];
                    // The run of z inside this block
                    const uint32_t end = std::min(n2, z + uint32_t(8 - (az & 7)));
                    auto encode = [bias](float v) -> T {
                        if constexpr (std::is_same_v<T, float>) {
                            return v;
                        } else {
                            return T(int32_t(v) - int32_t(bias));
                        }
                    };
                    if (bi.leaf) {
                        const float* src = bi.leaf + (local | (az & 7)) - z;
                        for (; z < end; ++z) row[z] = encode(src[z]);
                    } else {
                        const T v = encode(bi.value);
                        for (; z < end; ++z) row[z] = v;
                    }
                }
            }
        }
    });
}

namespace detail {

void forEachNonBackgroundTile(const openvdb::FloatTree& tree,
                              const std::function<void(const openvdb::CoordBBox&, float)>& visit)
{
    const float bg = tree.background();
    uint32_t bgBits;
    std::memcpy(&bgBits, &bg, 4);
    auto differs = [bgBits](float v) {
        uint32_t b;
        std::memcpy(&b, &v, 4);
        return b != bgBits;
    };
    using Root = FloatTree::RootNodeType;
    using Upper = Root::ChildNodeType;  // 4096^3
    using Lower = Upper::ChildNodeType; // 128^3
    const Root& root = tree.root();
    for (auto it = root.cbeginValueAll(); it; ++it) { // (the root's tiles)
        const float v = it.getValue();
        if (differs(v)) visit(openvdb::CoordBBox::createCube(it.getCoord(), Upper::DIM), v);
    }
    std::vector<const Upper*> uppers;
    tree.getNodes(uppers);
    for (const Upper* u : uppers) {
        for (auto it = u->cbeginChildOff(); it; ++it) {
            if (differs(*it)) visit(openvdb::CoordBBox::createCube(it.getCoord(), Lower::DIM), *it);
        }
    }
    std::vector<const Lower*> lowers;
    tree.getNodes(lowers);
    for (const Lower* l : lowers) {
        for (auto it = l->cbeginChildOff(); it; ++it) {
            if (differs(*it)) visit(openvdb::CoordBBox::createCube(it.getCoord(), FloatLeaf::DIM), *it);
        }
    }
}

} // namespace detail

void BrickMap::FreeStore::operator()(void* p) const { std::free(p); }

size_t BrickMap::bytes() const
{
    const size_t elem = mStorage == Storage::U8 ? 1 : mStorage == Storage::U16 ? 2 : 4;
    return mTable.size() * sizeof(uint32_t) + mElements * elem;
}

std::unique_ptr<BrickMap> BrickMap::build(const openvdb::FloatTree& tree,
                                          const openvdb::CoordBBox& box, size_t maxBytes,
                                          LayoutChoice choice)
{
    if (box.empty() || maxBytes == 0) return nullptr;
    std::unique_ptr<BrickMap> map(new BrickMap);
    uint64_t nb = 1, next = 1;
    uint32_t ext[3]; // the table plus one block per axis (the upper neighbours)
    for (int a = 0; a < 3; ++a) {
        map->mLo[a] = box.min()[a] >> kLog2;
        const int hi = box.max()[a] >> kLog2;
        map->mDim[a] = uint32_t(hi - map->mLo[a] + 1);
        ext[a] = map->mDim[a] + 1;
        nb *= map->mDim[a];
        next *= ext[a];
    }
    // The table alone must fit (and offsets must fit in 31 bits)
    if (nb * sizeof(uint32_t) > maxBytes || next > (uint64_t(1) << 31)) return nullptr;

    // 1. The leaves and tiles that meet the extended table, and the scan of their values (and
    //    of the background: every other block). Visits the leaves and tiles, not every block
    //    of the box (a large sparse box has millions of empty blocks)
    const float background = tree.background();
    auto blockIndex = [&](const Coord& origin, size_t& n) {
        uint32_t b[3];
        for (int a = 0; a < 3; ++a) {
            b[a] = uint32_t((origin[a] >> kLog2) - map->mLo[a]);
            if (b[a] >= ext[a]) return false;
        }
        n = (size_t(b[0]) * ext[1] + b[1]) * ext[2] + b[2];
        return true;
    };
    ValueScan scan;
    scan.add(background);
    struct TileBlocks
    {
        int lo[3], hi[3]; ///< blocks, clamped to the extended table
        float value;
    };
    std::vector<TileBlocks> tiles;
    detail::forEachNonBackgroundTile(tree, [&](const openvdb::CoordBBox& tb, float value) {
        TileBlocks t;
        for (int a = 0; a < 3; ++a) {
            t.lo[a] = std::max(tb.min()[a] >> kLog2, map->mLo[a]);
            t.hi[a] = std::min(tb.max()[a] >> kLog2, map->mLo[a] + int(ext[a]) - 1);
            if (t.lo[a] > t.hi[a]) return;
        }
        t.value = value;
        scan.add(value);
        tiles.push_back(t);
    });
    std::vector<std::pair<size_t, const FloatLeaf*>> leaves; // (block index, leaf)
    uint64_t leavesInTable = 0; // leaves of the table's own blocks (not the upper layer)
    for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
        size_t n;
        if (!blockIndex(leaf->origin(), n)) continue;
        leaves.emplace_back(n, leaf.getLeaf());
        bool inside = true;
        for (int a = 0; a < 3; ++a) {
            inside = inside && uint32_t((leaf->origin()[a] >> kLog2) - map->mLo[a]) < map->mDim[a];
        }
        leavesInTable += inside ? 1 : 0;
    }
    scan.join(tbb::parallel_reduce(
        tbb::blocked_range<size_t>(0, leaves.size(), 64), ValueScan{},
        [&](const tbb::blocked_range<size_t>& r, ValueScan s) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                if (s.integers) s.addLeaf(leaves[i].second->buffer().data());
            }
            return s;
        },
        [](ValueScan a, const ValueScan& b) {
            a.join(b);
            return a;
        }));

    // 2. The storage
    size_t elemSize = 4;
    if (scan.integers && scan.hi >= scan.lo) {
        const double span = double(scan.hi) - double(scan.lo);
        if (span <= 255.0) {
            map->mStorage = Storage::U8;
            elemSize = 1;
        } else if (span <= 65535.0) {
            map->mStorage = Storage::U16;
            elemSize = 2;
        }
        if (elemSize < 4) map->mBias = scan.lo;
        for (int i = 0; i < 256; ++i) map->mLut[i] = float(i) + map->mBias;
    }

    // 2b. Decline early, before the per-block arrays are allocated, when no layout can be
    //     chosen: each leaf's block and at most its 7 lower neighbours hold a brick, so the
    //     bricks take at most min(blocks, 8 leaves) * 729 values (without tiles); Auto takes the dense layout
    //     only within 1.25x of the bricks, and bricks only below the leaves' memory
    uint64_t nDense = 1;
    for (int a = 0; a < 3; ++a) nDense *= uint64_t(box.max()[a] - box.min()[a]) + 2;
    const uint64_t denseBytes = nDense * elemSize;
    const bool denseFits = nDense < (uint64_t(1) << 31) && denseBytes <= maxBytes;
    if (choice == LayoutChoice::Auto) {
        // (Tiles of differing values add bricks at their borders: no bound then)
        const uint64_t maxBricks =
            tiles.empty() ? std::min<uint64_t>(nb, 8 * uint64_t(leaves.size())) : nb;
        const uint64_t maxBrickBytes = nb * sizeof(uint32_t) + maxBricks * kBrick * elemSize;
        // (every leaf of the table's own blocks has a brick; the one-value slots are left out)
        const uint64_t minBrickBytes = nb * sizeof(uint32_t) + leavesInTable * kBrick * elemSize;
        const bool denseMay = denseFits && 4 * denseBytes <= 5 * (maxBrickBytes + 4 * nb);
        const bool bricksMay = minBrickBytes <= maxBytes &&
                               minBrickBytes <= uint64_t(leaves.size()) * FloatLeaf::SIZE * sizeof(float);
        if (!denseMay && !bricksMay) return nullptr;
    }

    // 1b. Every block of the extended table: its leaf or its value
    std::vector<BlockInfo> info(next, BlockInfo{nullptr, background});
    for (const TileBlocks& t : tiles) {
        for (int x = t.lo[0]; x <= t.hi[0]; ++x)
            for (int y = t.lo[1]; y <= t.hi[1]; ++y)
                for (int z = t.lo[2]; z <= t.hi[2]; ++z) {
                    info[(size_t(x - map->mLo[0]) * ext[1] + size_t(y - map->mLo[1])) * ext[2] +
                         size_t(z - map->mLo[2])].value = t.value;
                }
    }
    for (const auto& [n, leaf] : leaves) info[n].leaf = leaf->buffer().data();

    // 3. Which blocks need a brick: those whose 9^3 voxels are not one value
    map->mTable.assign(nb, 0);
    std::vector<uint32_t> brickBlocks;
    std::vector<float> constants;
    std::unordered_map<uint32_t, uint32_t> constSlot; // value bits -> index in constants
    std::vector<uint8_t> needs(nb, 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nb, 256), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t n = r.begin(); n != r.end(); ++n) {
            const uint32_t bz = uint32_t(n % map->mDim[2]),
                           by = uint32_t((n / map->mDim[2]) % map->mDim[1]),
                           bx = uint32_t(n / (size_t(map->mDim[2]) * map->mDim[1]));
            const BlockInfo& self = info[(size_t(bx) * ext[1] + by) * ext[2] + bz];
            bool one = !self.leaf;
            for (int c = 1; c < 8 && one; ++c) {
                const BlockInfo& o =
                    info[(size_t(bx + (c & 1)) * ext[1] + by + ((c >> 1) & 1)) * ext[2] + bz + (c >> 2)];
                // One value: no leaf, and the same bits (so -0.0 and +0.0 differ, and NaNs
                // agree only with the same payload)
                uint32_t p, q;
                std::memcpy(&p, &self.value, 4);
                std::memcpy(&q, &o.value, 4);
                one = !o.leaf && p == q;
            }
            needs[n] = one ? 0 : 1;
        }
    });
    size_t bricks = 0;
    for (uint64_t n = 0; n < nb; ++n) bricks += needs[n];
    // The one-value blocks: one slot per distinct value, after the bricks
    const uint64_t constBase = uint64_t(bricks) * kBrick;
    for (uint64_t n = 0; n < nb; ++n) {
        if (needs[n]) continue;
        const uint32_t bz = uint32_t(n % map->mDim[2]), by = uint32_t((n / map->mDim[2]) % map->mDim[1]),
                       bx = uint32_t(n / (uint64_t(map->mDim[2]) * map->mDim[1]));
        const float v = info[(size_t(bx) * ext[1] + by) * ext[2] + bz].value;
        uint32_t key;
        std::memcpy(&key, &v, 4);
        auto it = constSlot.find(key);
        if (it == constSlot.end()) {
            it = constSlot.emplace(key, uint32_t(constants.size())).first;
            constants.push_back(v);
        }
        map->mTable[n] = uint32_t(constBase + it->second) | 0x80000000u;
    }
    const uint64_t brickBytes =
        nb * sizeof(uint32_t) + (constBase + uint64_t(constants.size())) * elemSize;

    // 3b. The layout: one dense array of the box's voxels and their upper neighbours when it
    //     takes at most 1.25x the memory of the bricks (its reads need no table look-up, and a
    //     volume whose blocks all hold data is smaller dense: 512 against 729 values a block),
    //     the bricks otherwise
    if (denseFits && (choice == LayoutChoice::Dense ||
                      (choice == LayoutChoice::Auto && 4 * denseBytes <= 5 * brickBytes))) {
        map->mLayout = Layout::Dense;
        for (int a = 0; a < 3; ++a) {
            map->mOrg[a] = box.min()[a];
            map->mN[a] = uint32_t(box.max()[a] - box.min()[a]) + 2;
        }
        map->mSx = map->mN[1] * map->mN[2];
        map->mElements = size_t(nDense);
        map->mSimd = detail::cpuHasAvx2() && map->mN[0] >= 2 && map->mN[1] >= 2 && map->mN[2] >= 2;
        map->mTable.clear();
        map->mTable.shrink_to_fit();
        BrickMapBuilder::withStore(*map, [&](auto*& store) {
            BrickMapBuilder::fillDense(*map, store, info, ext, map->mLo);
        });
        return map;
    }
    if (brickBytes > maxBytes || choice == LayoutChoice::Dense) return nullptr;
    if (choice == LayoutChoice::Auto) {
        // Bricks only where they are smaller than the leaves they copy (8- and 16-bit values:
        // 729 or 1458 bytes against 2048 a leaf). Float bricks of a large sparse volume take
        // about twice its leaves' memory, and measured slower than the tree's leaf cache
        // (docs/BENCHMARKS.md): the first touch of that much memory and the cache misses of
        // the table cost more than the block changes they save
        if (brickBytes > uint64_t(leaves.size()) * FloatLeaf::SIZE * sizeof(float)) return nullptr;
    }
    brickBlocks.reserve(bricks);
    for (uint64_t n = 0; n < nb; ++n) {
        if (needs[n]) {
            map->mTable[n] = uint32_t(brickBlocks.size() * kBrick);
            brickBlocks.push_back(uint32_t(n));
        }
    }
    map->mBrickCount = bricks;
    if (constBase + constants.size() >= (uint64_t(1) << 31)) return nullptr;

    // 4. The bricks
    map->mElements = size_t(constBase) + constants.size();
    BrickMapBuilder::withStore(*map, [&](auto*& store) {
        BrickMapBuilder::fill(*map, store, info, ext, brickBlocks, constants);
    });
    return map;
}

bool BrickMap::trilinearRun8(const Vec3d& eye, const Vec3d& dir, double base, uint64_t k,
                             double dt, int n, double* ts, float* vs) const
{
#ifdef VDBC_SIMD_AVX2
    if (!mSimd) return false;
    const DenseView v{mStore.get(), {mOrg[0], mOrg[1], mOrg[2]}, {mN[0] - 2, mN[1] - 2, mN[2] - 2},
                      mN[1], mN[2], mSx, mN[2], mBias};
    switch (mStorage) {
    case Storage::U8: return denseTrilinear8<uint8_t>(v, eye, dir, base, k, dt, n, ts, vs);
    case Storage::U16: return denseTrilinear8<uint16_t>(v, eye, dir, base, k, dt, n, ts, vs);
    case Storage::F32: break;
    }
    return denseTrilinear8<float>(v, eye, dir, base, k, dt, n, ts, vs);
#else
    return false;
#endif
}

namespace detail {

bool treeBatchesRun()
{
    return cpuHasAvx2();
}

bool treeCells8(const Vec3d& eye, const Vec3d& dir, double base, uint64_t k, double dt, int n,
                TreeBatch8& b)
{
#ifdef VDBC_SIMD_AVX2
    return treeCells8Avx2(eye, dir, base, k, dt, n, b);
#else
    (void)eye, (void)dir, (void)base, (void)k, (void)dt, (void)n, (void)b;
    return false;
#endif
}

void treeLerp8(const TreeBatch8& b, float* vs)
{
#ifdef VDBC_SIMD_AVX2
    treeLerp8Avx2(b, vs);
#else
    (void)b, (void)vs;
#endif
}

} // namespace detail

} // namespace vdbc
