#include "vdbc/diff/GridDiff.h"

#include <openvdb/math/Math.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>
#include <type_traits>

namespace vdbc {
namespace {

using openvdb::Coord;
using openvdb::Index;
using openvdb::Vec3d;

// ---- values as numbers ---------------------------------------------------------------------

template<typename T>
struct IsVec : std::false_type {};
template<typename S>
struct IsVec<openvdb::math::Vec3<S>> : std::true_type {};

/// The difference of two values: a double for scalars and bool, a Vec3d for vectors.
template<typename T>
using DiffT = std::conditional_t<IsVec<T>::value, Vec3d, double>;

template<typename T>
DiffT<T> toDiff(const T& v)
{
    if constexpr (IsVec<T>::value) return Vec3d(double(v[0]), double(v[1]), double(v[2]));
    else return double(v);
}

inline double magnitude(double d) { return std::abs(d); }
inline double magnitude(const Vec3d& d) { return d.length(); }

/// Equal as values: +0 == -0, NaN == NaN.
template<typename T>
bool sameValue(const T& a, const T& b)
{
    if constexpr (IsVec<T>::value) {
        for (int i = 0; i < 3; ++i) {
            if (!sameValue(a[i], b[i])) return false;
        }
        return true;
    } else if constexpr (std::is_floating_point<T>::value) {
        return a == b || (std::isnan(a) && std::isnan(b));
    } else {
        return a == b;
    }
}

template<typename T>
std::string valueString(const T& v)
{
    std::ostringstream s;
    s.precision(9);
    if constexpr (std::is_same<T, bool>::value) s << (v ? "true" : "false");
    else s << v;
    return s.str();
}

// ---- mergeable statistics ------------------------------------------------------------------

struct Moments
{
    uint64_t n = 0;
    double sum = 0.0, sumAbs = 0.0, sumSq = 0.0, maxAbs = 0.0;
    Coord maxIjk{0};

    /// @a x signed (scalars) or a magnitude; the first voxel added keeps the max on ties
    void add(double x, const Coord& ijk)
    {
        const double ax = std::abs(x);
        if (n == 0 || ax > maxAbs) {
            maxAbs = ax;
            maxIjk = ijk;
        }
        ++n;
        sum += x;
        sumAbs += ax;
        sumSq += x * x;
    }
    /// @a count voxels of value @a x, the first at @a ijk
    void addN(double x, uint64_t count, const Coord& ijk)
    {
        if (count == 0) return;
        const double ax = std::abs(x);
        if (n == 0 || ax > maxAbs) {
            maxAbs = ax;
            maxIjk = ijk;
        }
        n += count;
        sum += x * double(count);
        sumAbs += ax * double(count);
        sumSq += x * x * double(count);
    }
    /// @a o follows this one in walk order
    void join(const Moments& o)
    {
        if (o.n == 0) return;
        if (n == 0 || o.maxAbs > maxAbs) {
            maxAbs = o.maxAbs;
            maxIjk = o.maxIjk;
        }
        n += o.n;
        sum += o.sum;
        sumAbs += o.sumAbs;
        sumSq += o.sumSq;
    }
    DiffStats stats(const openvdb::math::Transform& xform) const
    {
        DiffStats s;
        s.count = n;
        if (n == 0) return s;
        s.maxAbs = maxAbs;
        s.maxIjk = maxIjk;
        s.maxWorld = xform.indexToWorld(maxIjk);
        s.mean = sum / double(n);
        s.meanAbs = sumAbs / double(n);
        s.rms = std::sqrt(sumSq / double(n));
        return s;
    }
};

struct Acc
{
    uint64_t both = 0, onlyA = 0, onlyB = 0, valueDiffers = 0, inactiveDiffers = 0;
    uint64_t inactiveTilesDiffer = 0, leavesIdentical = 0, nonZero = 0;
    Moments d, angle, sdf, surface;
    double vmin = std::numeric_limits<double>::infinity();
    double vmax = -std::numeric_limits<double>::infinity();
    std::vector<uint64_t> above;

    explicit Acc(size_t thresholds = 0) : above(thresholds, 0) {}
    void value(double v)
    {
        vmin = std::min(vmin, v);
        vmax = std::max(vmax, v);
    }
    void join(const Acc& o)
    {
        both += o.both;
        onlyA += o.onlyA;
        onlyB += o.onlyB;
        valueDiffers += o.valueDiffers;
        inactiveDiffers += o.inactiveDiffers;
        inactiveTilesDiffer += o.inactiveTilesDiffer;
        leavesIdentical += o.leavesIdentical;
        nonZero += o.nonZero;
        d.join(o.d);
        angle.join(o.angle);
        sdf.join(o.sdf);
        surface.join(o.surface);
        vmin = std::min(vmin, o.vmin);
        vmax = std::max(vmax, o.vmax);
        for (size_t i = 0; i < above.size(); ++i) above[i] += o.above[i];
    }
};

// ---- the walk ------------------------------------------------------------------------------

template<typename GridT>
class Differ
{
public:
    using TreeT = typename GridT::TreeType;
    using RootT = typename TreeT::RootNodeType;
    using LeafT = typename TreeT::LeafNodeType;
    using T = typename GridT::ValueType;
    using D = DiffT<T>;
    using FloatLeaf = openvdb::FloatTree::LeafNodeType;
    using MaskLeaf = openvdb::MaskTree::LeafNodeType;
    static constexpr bool kVec = IsVec<T>::value;
    static constexpr bool kMaskType = std::is_same<typename TreeT::BuildType, openvdb::ValueMask>::value;

    Differ(const GridT& a, const GridT& b, const GridDiffOptions& opt, bool levelSet, GridDiffGrids* grids)
        : mA(a), mB(b), mOpt(opt), mLevelSet(levelSet), mVoxel(a.voxelSize()[0]), mGrids(grids),
          mSerial(opt.thresholds.size())
    {
    }

    void run(GridDiffResult& r)
    {
        walkRoots();
        const size_t nItems = mItems.size();
        mOut.assign(mGrids ? nItems : 0, Out{});
        mNonZero.assign(nItems, 0);

        // Pass 1: counts, moments, value range, the output leaves
        Acc acc = tbb::parallel_deterministic_reduce(
            tbb::blocked_range<size_t>(0, nItems, 16), Acc(mOpt.thresholds.size()),
            [&](const tbb::blocked_range<size_t>& range, Acc a) {
                for (size_t i = range.begin(); i != range.end(); ++i) compareItem(i, a);
                return a;
            },
            [](Acc l, const Acc& rr) {
                l.join(rr);
                return l;
            });
        Acc total = mSerial; // the tiles, walked first
        total.join(acc);

        // Pass 2: the histogram of |d| over [0, max]; zeros are not revisited
        const int bins = std::max(1, mOpt.histogramBins);
        const double maxAbs = total.d.maxAbs;
        std::vector<uint64_t> hist = tbb::parallel_deterministic_reduce(
            tbb::blocked_range<size_t>(0, nItems, 16), std::vector<uint64_t>(size_t(bins), 0),
            [&](const tbb::blocked_range<size_t>& range, std::vector<uint64_t> h) {
                for (size_t i = range.begin(); i != range.end(); ++i) {
                    if (mNonZero[i]) binItem(mItems[i], maxAbs, h);
                }
                return h;
            },
            [](std::vector<uint64_t> l, const std::vector<uint64_t>& rr) {
                for (size_t i = 0; i < l.size(); ++i) l[i] += rr[i];
                return l;
            });
        for (const auto& t : mTileHist) {
            if (!std::isnan(t.first)) hist[size_t(binOf(t.first, maxAbs, bins))] += t.second;
        }
        // the voxels of the union with d == 0 (never revisited); NaN differences are not binned
        hist[0] += total.d.n - total.nonZero;

        if (mGrids) {
            for (const Out& o : mOut) {
                if (o.diff) mGrids->difference->tree().addLeaf(o.diff);
                if (o.onlyA) mGrids->onlyA->tree().addLeaf(o.onlyA);
                if (o.onlyB) mGrids->onlyB->tree().addLeaf(o.onlyB);
                if (o.differs) mGrids->valueDiffers->tree().addLeaf(o.differs);
            }
        }

        const openvdb::math::Transform& xf = mA.transform();
        r.both = total.both;
        r.onlyA = total.onlyA;
        r.onlyB = total.onlyB;
        r.valueDiffers = total.valueDiffers;
        r.inactiveDiffers = total.inactiveDiffers;
        r.inactiveTilesDiffer = total.inactiveTilesDiffer;
        r.leavesIdentical = total.leavesIdentical;
        r.d = total.d.stats(xf);
        if (kVec) r.d.mean = r.d.meanAbs;
        r.angleDeg = total.angle.stats(xf);
        r.sdfVoxels = total.sdf.stats(xf);
        r.surfaceDisplacement = total.surface.stats(xf);
        if (total.vmin <= total.vmax) {
            r.valueMin = total.vmin;
            r.valueMax = total.vmax;
        }
        r.valueRange = std::is_same<T, bool>::value ? 1.0
                       : kVec                       ? r.valueMax
                                                    : r.valueMax - r.valueMin;
        if (r.d.count > 0 && r.d.rms == 0.0) r.psnr = std::numeric_limits<double>::infinity();
        else if (r.d.count > 0 && r.valueRange > 0.0) r.psnr = 20.0 * std::log10(r.valueRange / r.d.rms);
        r.histogramMax = maxAbs;
        r.histogram = std::move(hist);
        r.countAbove = total.above;
    }

private:
    /// One side of a leaf-sized region: a leaf, or a tile covering it
    struct Side
    {
        const LeafT* leaf = nullptr;
        T tile{};
        bool on = false;
        bool isOn(Index n) const { return leaf ? leaf->isValueOn(n) : on; }
        T value(Index n) const { return leaf ? T(leaf->getValue(n)) : tile; }
    };
    struct Item
    {
        Side a, b;
        Coord origin;
    };
    struct Out
    {
        FloatLeaf* diff = nullptr;
        MaskLeaf *onlyA = nullptr, *onlyB = nullptr, *differs = nullptr;
    };

    static int binOf(double ad, double maxAbs, int bins)
    {
        if (!(maxAbs > 0.0)) return 0;
        const int k = int(ad / maxAbs * bins);
        return std::min(std::max(k, 0), bins - 1);
    }

    bool beyondTolerance(double ad, const T& va, const T& vb) const
    {
        const double m = std::max(magnitude(toDiff(va)), magnitude(toDiff(vb)));
        return ad > mOpt.absTol + mOpt.relTol * m;
    }

    // ---- the serial walk: tiles compared as tiles, leaf-sized regions collected -----------

    void walkRoots()
    {
        using N2 = typename RootT::ChildNodeType;
        struct Entry // one root table key: per side a child, a tile, or nothing (the background)
        {
            const N2* node[2] = {nullptr, nullptr};
            T value[2];
            bool on[2] = {false, false};
        };
        std::map<Coord, Entry> table;
        auto entry = [&](const Coord& key) -> Entry& {
            const auto added = table.try_emplace(key);
            if (added.second) {
                added.first->second.value[0] = mA.background();
                added.first->second.value[1] = mB.background();
            }
            return added.first->second;
        };
        auto fill = [&](const RootT& root, int side) {
            for (auto it = root.cbeginChildOn(); it; ++it) entry(it.getCoord()).node[side] = &*it;
            for (auto it = root.cbeginValueAll(); it; ++it) {
                Entry& e = entry(it.getCoord());
                e.value[side] = *it;
                e.on[side] = it.isValueOn();
            }
        };
        fill(mA.tree().root(), 0);
        fill(mB.tree().root(), 1);
        for (auto& kv : table) {
            const Entry& e = kv.second;
            if (e.node[0] || e.node[1]) {
                descend<N2>(e.node[0], e.value[0], e.on[0], e.node[1], e.value[1], e.on[1]);
            } else {
                tiles(RootT::LEVEL, kv.first, N2::DIM, e.value[0], e.on[0], e.value[1], e.on[1]);
            }
        }
    }

    template<typename NodeT>
    void descend(const NodeT* na, const T& ta, bool oa, const NodeT* nb, const T& tb, bool ob)
    {
        using ChildT = typename NodeT::ChildNodeType;
        const NodeT* any = na ? na : nb;
        for (Index n = 0; n < NodeT::NUM_VALUES; ++n) {
            const ChildT* ca = (na && na->isChildMaskOn(n)) ? na->getTable()[n].getChild() : nullptr;
            const ChildT* cb = (nb && nb->isChildMaskOn(n)) ? nb->getTable()[n].getChild() : nullptr;
            const T va = na ? (ca ? T{} : T(na->getTable()[n].getValue())) : ta;
            const T vb = nb ? (cb ? T{} : T(nb->getTable()[n].getValue())) : tb;
            const bool sa = na ? (!ca && na->isValueMaskOn(n)) : oa;
            const bool sb = nb ? (!cb && nb->isValueMaskOn(n)) : ob;
            const Coord origin = any->offsetToGlobalCoord(n);
            if (!ca && !cb) {
                tiles(NodeT::LEVEL, origin, ChildT::DIM, va, sa, vb, sb);
            } else if constexpr (std::is_same<ChildT, LeafT>::value) {
                Item item;
                item.a = Side{ca, va, sa};
                item.b = Side{cb, vb, sb};
                item.origin = origin;
                mItems.push_back(item);
            } else {
                descend<ChildT>(ca, va, sa, cb, vb, sb);
            }
        }
    }

    /// Two tiles over the cube of edge @a dim at @a origin, held by nodes of level @a level
    void tiles(Index level, const Coord& origin, Index dim, const T& va, bool oa, const T& vb, bool ob)
    {
        Acc& acc = mSerial;
        if (!oa && !ob) {
            if (!sameValue(va, vb) &&
                !(sameValue(va, mA.background()) && sameValue(vb, mB.background()))) {
                ++acc.inactiveTilesDiffer;
            }
            return;
        }
        const uint64_t count = uint64_t(dim) * dim * dim;
        const D dv = toDiff(vb) - toDiff(va);
        const double ad = magnitude(dv);
        addUnion(acc, dv, ad, count, origin);
        if (oa) acc.value(valueOf(va));
        if (ob) acc.value(valueOf(vb));
        bool differs = false;
        if (oa && ob) {
            acc.both += count;
            differs = beyondTolerance(ad, va, vb);
            if (differs) acc.valueDiffers += count;
            bothExtras(acc, va, vb, dv, ad, count, origin);
        } else if (oa) {
            acc.onlyA += count;
        } else {
            acc.onlyB += count;
        }
        if (ad != 0.0) {
            acc.nonZero += count;
            mTileHist.emplace_back(ad, count);
        }
        if (mGrids) {
            if (oa && !ob) mGrids->onlyA->tree().addTile(level, origin, true, true);
            if (ob && !oa) mGrids->onlyB->tree().addTile(level, origin, true, true);
            if (differs) mGrids->valueDiffers->tree().addTile(level, origin, true, true);
            if (ad != 0.0) mGrids->difference->tree().addTile(level, origin, diffValue(dv), true);
        }
    }

    static double valueOf(const T& v)
    {
        if constexpr (kVec) return toDiff(v).length();
        else return toDiff(v);
    }

    static float diffValue(const D& dv)
    {
        if constexpr (kVec) return float(dv.length());
        else return float(dv);
    }

    void addUnion(Acc& acc, const D& dv, double ad, uint64_t count, const Coord& ijk) const
    {
        if constexpr (kVec) acc.d.addN(ad, count, ijk);
        else acc.d.addN(dv, count, ijk);
        for (size_t t = 0; t < mOpt.thresholds.size(); ++t) {
            if (ad > mOpt.thresholds[t]) acc.above[t] += count;
        }
    }

    /// Statistics of voxels active on both sides beyond |d|: angle, signed distance
    void bothExtras(Acc& acc, const T& va, const T& vb, const D& dv, double ad, uint64_t count,
                    const Coord& ijk) const
    {
        if constexpr (kVec) {
            const Vec3d a = toDiff(va), b = toDiff(vb);
            if (a.lengthSqr() > 0.0 && b.lengthSqr() > 0.0) {
                const double deg = std::atan2(a.cross(b).length(), a.dot(b)) * (180.0 / M_PI);
                acc.angle.addN(deg, count, ijk);
            }
        } else if (mLevelSet) {
            acc.sdf.addN(dv / mVoxel, count, ijk);
            if (std::abs(double(va)) <= mVoxel) acc.surface.addN(ad, count, ijk);
        }
    }

    // ---- the parallel part: leaf-sized regions ---------------------------------------------

    static bool identicalLeaves(const LeafT& a, const LeafT& b)
    {
        if (a.getValueMask() != b.getValueMask()) return false;
        if constexpr (kMaskType) {
            return true; // the mask is the value
        } else if constexpr (std::is_same<T, bool>::value) {
            return a.buffer() == b.buffer();
        } else {
            return std::memcmp(a.buffer().data(), b.buffer().data(), LeafT::SIZE * sizeof(T)) == 0;
        }
    }

    /// Scalars compared leaf against leaf in plain loops over the buffers when both leaves have
    /// the same value mask (the common case of values that changed in place)
    static constexpr bool kPlainScalar = !kVec && !std::is_same<T, bool>::value;

    static bool sameMask(const Item& it)
    {
        return it.a.leaf && it.b.leaf && it.a.leaf->getValueMask() == it.b.leaf->getValueMask();
    }

    void compareItem(size_t i, Acc& acc)
    {
        const Item& it = mItems[i];
        if (it.a.leaf && it.b.leaf && identicalLeaves(*it.a.leaf, *it.b.leaf)) {
            identical(*it.a.leaf, acc);
            return;
        }
        Out* out = mGrids ? &mOut[i] : nullptr;
        if constexpr (kPlainScalar) {
            if (sameMask(it)) {
                mNonZero[i] = sameTopology(it, acc, out);
                return;
            }
        }
        const uint64_t nonZeroBefore = acc.nonZero;
        for (Index n = 0; n < LeafT::SIZE; ++n) voxel(it, n, acc, out);
        mNonZero[i] = acc.nonZero != nonZeroBefore;
    }

    /// A leaf pair equal in mask and values: every active voxel is in `both` with d = 0
    void identical(const LeafT& leaf, Acc& acc) const
    {
        ++acc.leavesIdentical;
        const auto& mask = leaf.getValueMask();
        const uint64_t count = mask.countOn();
        if (count == 0) return;
        const Coord first = leaf.origin() + LeafT::offsetToLocalCoord(mask.findFirstOn());
        acc.both += count;
        addUnion(acc, D(0.0), 0.0, count, first);
        if constexpr (!kVec && !std::is_same<T, bool>::value) {
            if (mask.isOn() && !mLevelSet) { // the common case: a plain loop the compiler vectorises
                const T* v = leaf.buffer().data();
                T lo = v[0], hi = v[0];
                for (Index n = 1; n < LeafT::SIZE; ++n) {
                    lo = std::min(lo, v[n]);
                    hi = std::max(hi, v[n]);
                }
                acc.value(double(lo));
                acc.value(double(hi));
                return;
            }
        }
        uint64_t nonZeroVectors = 0, nearSurface = 0;
        Coord firstSurface{0};
        auto visit = [&](Index n) {
            const T v = T(leaf.getValue(n));
            const double x = valueOf(v);
            acc.value(x);
            if constexpr (kVec) {
                nonZeroVectors += x > 0.0;
            } else if (mLevelSet) {
                if (std::abs(x) <= mVoxel) {
                    if (nearSurface++ == 0) firstSurface = leaf.origin() + LeafT::offsetToLocalCoord(n);
                }
            }
        };
        if (mask.isOn()) {
            for (Index n = 0; n < LeafT::SIZE; ++n) visit(n);
        } else {
            for (auto on = mask.beginOn(); on; ++on) visit(on.pos());
        }
        if constexpr (kVec) acc.angle.addN(0.0, nonZeroVectors, first);
        if (mLevelSet) {
            acc.sdf.addN(0.0, count, first);
            acc.surface.addN(0.0, nearSurface, firstSurface);
        }
    }

    /// A leaf pair with equal value masks and scalar values, in plain loops over the 512
    /// voxels (inactive voxels masked to d = 0). The same numbers as voxel() for every voxel
    /// but for the order of the sums within the leaf. @return whether some d != 0.
    bool sameTopology(const Item& it, Acc& acc, Out* out) const
    {
        constexpr Index N = LeafT::SIZE;
        const T* pa = it.a.leaf->buffer().data();
        const T* pb = it.b.leaf->buffer().data();
        const auto& mask = it.a.leaf->getValueMask();
        const uint64_t count = mask.countOn();
        alignas(64) double d[N], ad[N];
        alignas(64) bool act[N];
        for (Index n = 0; n < N; ++n) act[n] = mask.isOn(n);

        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        uint64_t inactive = 0;
        for (Index n = 0; n < N; ++n) {
            const double va = double(pa[n]), vb = double(pb[n]);
            const double x = vb - va;
            d[n] = act[n] ? x : 0.0;
            ad[n] = act[n] ? std::abs(x) : 0.0;
            lo = act[n] ? std::min(lo, std::min(va, vb)) : lo;
            hi = act[n] ? std::max(hi, std::max(va, vb)) : hi;
            inactive += !act[n] && !sameValue(pa[n], pb[n]);
        }
        acc.inactiveDiffers += inactive;
        if (count == 0) return false;
        acc.value(lo);
        acc.value(hi);
        acc.both += count;

        Moments m;
        double maxAbs = 0.0;
        uint64_t nonZero = 0;
        for (Index n = 0; n < N; ++n) {
            m.sum += d[n];
            m.sumAbs += ad[n];
            m.sumSq += d[n] * d[n];
            maxAbs = std::max(maxAbs, ad[n]);
            nonZero += ad[n] != 0.0;
        }
        m.n = count;
        m.maxAbs = maxAbs;
        m.maxIjk = it.origin + LeafT::offsetToLocalCoord(firstOf(act, ad, maxAbs));
        acc.d.join(m);
        acc.nonZero += nonZero;
        for (size_t t = 0; t < mOpt.thresholds.size(); ++t) {
            uint64_t above = 0;
            const double thr = mOpt.thresholds[t];
            for (Index n = 0; n < N; ++n) above += ad[n] > thr;
            acc.above[t] += above;
        }
        openvdb::util::NodeMask<LeafT::LOG2DIM> differs;
        for (Index n = 0; n < N; ++n) {
            const double tol = mOpt.absTol + mOpt.relTol * std::max(std::abs(double(pa[n])),
                                                                    std::abs(double(pb[n])));
            if (act[n] && ad[n] > tol) differs.setOn(n);
        }
        acc.valueDiffers += differs.countOn();
        if (mLevelSet) {
            Moments sdf = m;
            sdf.sum /= mVoxel;
            sdf.sumAbs /= mVoxel;
            sdf.sumSq /= mVoxel * mVoxel;
            sdf.maxAbs /= mVoxel;
            acc.sdf.join(sdf);
            Moments surface;
            alignas(64) bool near[N];
            for (Index n = 0; n < N; ++n) near[n] = act[n] && std::abs(double(pa[n])) <= mVoxel;
            double smax = 0.0;
            for (Index n = 0; n < N; ++n) {
                const double x = near[n] ? ad[n] : 0.0;
                surface.n += near[n];
                surface.sum += x;
                surface.sumAbs += x;
                surface.sumSq += x * x;
                smax = std::max(smax, x);
            }
            if (surface.n > 0) {
                surface.maxAbs = smax;
                surface.maxIjk = it.origin + LeafT::offsetToLocalCoord(firstOf(near, ad, smax));
                acc.surface.join(surface);
            }
        }
        if (out && nonZero > 0) {
            FloatLeaf* leaf = new FloatLeaf(it.origin, 0.0f, false);
            float* o = leaf->buffer().data();
            openvdb::util::NodeMask<LeafT::LOG2DIM> on;
            for (Index n = 0; n < N; ++n) {
                if (ad[n] != 0.0) {
                    o[n] = float(d[n]);
                    on.setOn(n);
                }
            }
            leaf->setValueMask(on);
            out->diff = leaf;
        }
        if (out && !differs.isOff()) {
            MaskLeaf* leaf = new MaskLeaf(it.origin, false, false);
            leaf->setValueMask(differs);
            out->differs = leaf;
        }
        return nonZero > 0;
    }

    /// The first voxel with @a sel and ad == @a value (the first selected one when none is)
    static Index firstOf(const bool* sel, const double* ad, double value)
    {
        Index first = LeafT::SIZE;
        for (Index n = 0; n < LeafT::SIZE; ++n) {
            if (!sel[n]) continue;
            if (first == LeafT::SIZE) first = n;
            if (ad[n] == value) return n;
        }
        return first == LeafT::SIZE ? 0 : first;
    }

    template<typename LeafOut>
    static LeafOut* leafFor(LeafOut*& slot, const Coord& origin)
    {
        if (!slot) slot = new LeafOut(origin, typename LeafOut::ValueType(0), false);
        return slot;
    }

    void voxel(const Item& it, Index n, Acc& acc, Out* out) const
    {
        const bool oa = it.a.isOn(n), ob = it.b.isOn(n);
        const T va = it.a.value(n), vb = it.b.value(n);
        if (!oa && !ob) {
            if (!sameValue(va, vb)) ++acc.inactiveDiffers;
            return;
        }
        const Coord ijk = it.origin + LeafT::offsetToLocalCoord(n);
        const D dv = toDiff(vb) - toDiff(va);
        const double ad = magnitude(dv);
        addUnion(acc, dv, ad, 1, ijk);
        if (oa) acc.value(valueOf(va));
        if (ob) acc.value(valueOf(vb));
        if (oa && ob) {
            ++acc.both;
            if (beyondTolerance(ad, va, vb)) {
                ++acc.valueDiffers;
                if (out) leafFor(out->differs, it.origin)->setValueOn(n);
            }
            bothExtras(acc, va, vb, dv, ad, 1, ijk);
        } else if (oa) {
            ++acc.onlyA;
            if (out) leafFor(out->onlyA, it.origin)->setValueOn(n);
        } else {
            ++acc.onlyB;
            if (out) leafFor(out->onlyB, it.origin)->setValueOn(n);
        }
        if (ad != 0.0) {
            ++acc.nonZero;
            if (out) leafFor(out->diff, it.origin)->setValueOn(n, diffValue(dv));
        }
    }

    void binItem(const Item& it, double maxAbs, std::vector<uint64_t>& h) const
    {
        const int bins = int(h.size());
        if constexpr (kPlainScalar) {
            if (sameMask(it)) {
                const T* pa = it.a.leaf->buffer().data();
                const T* pb = it.b.leaf->buffer().data();
                for (auto on = it.a.leaf->getValueMask().beginOn(); on; ++on) {
                    const double ad = std::abs(double(pb[on.pos()]) - double(pa[on.pos()]));
                    if (ad != 0.0 && !std::isnan(ad)) ++h[size_t(binOf(ad, maxAbs, bins))];
                }
                return;
            }
        }
        for (Index n = 0; n < LeafT::SIZE; ++n) {
            if (!it.a.isOn(n) && !it.b.isOn(n)) continue;
            const double ad = magnitude(toDiff(it.b.value(n)) - toDiff(it.a.value(n)));
            if (ad != 0.0 && !std::isnan(ad)) ++h[size_t(binOf(ad, maxAbs, bins))];
        }
    }

    const GridT& mA;
    const GridT& mB;
    const GridDiffOptions& mOpt;
    const bool mLevelSet;
    const double mVoxel;
    GridDiffGrids* mGrids;
    Acc mSerial;
    std::vector<Item> mItems;
    std::vector<Out> mOut;
    std::vector<char> mNonZero;
    std::vector<std::pair<double, uint64_t>> mTileHist;
};

// ---- grid-level facts ----------------------------------------------------------------------

std::vector<MetadataDiff> metadataDiffs(const openvdb::GridBase& a, const openvdb::GridBase& b)
{
    auto skip = [](const std::string& key) {
        return key == "name" || key == openvdb::GridBase::META_GRID_CLASS || key.rfind("file_", 0) == 0;
    };
    auto text = [](const openvdb::Metadata::ConstPtr& m) {
        return m ? std::string(m->typeName()) + " " + m->str() : std::string();
    };
    std::map<std::string, std::pair<std::string, std::string>> all;
    for (auto it = a.beginMeta(); it != a.endMeta(); ++it) {
        if (!skip(it->first)) all[it->first].first = text(it->second);
    }
    for (auto it = b.beginMeta(); it != b.endMeta(); ++it) {
        if (!skip(it->first)) all[it->first].second = text(it->second);
    }
    std::vector<MetadataDiff> out;
    for (const auto& kv : all) {
        if (kv.second.first != kv.second.second) out.push_back({kv.first, kv.second.first, kv.second.second});
    }
    return out;
}

template<typename GridT>
void diffTyped(const GridT& a, const GridT& b, const GridDiffOptions& opt, GridDiffResult& r,
               GridDiffGrids* grids)
{
    using T = typename GridT::ValueType;
    r.backgroundA = valueString(a.background());
    r.backgroundB = valueString(b.background());
    r.backgroundDiffers = !sameValue(a.background(), b.background());
    r.isVector = IsVec<T>::value;
    r.isLevelSet = std::is_floating_point<T>::value &&
                   (a.getGridClass() == openvdb::GRID_LEVEL_SET ||
                    b.getGridClass() == openvdb::GRID_LEVEL_SET);
    if (grids) {
        grids->onlyA = openvdb::MaskGrid::create();
        grids->onlyB = openvdb::MaskGrid::create();
        grids->valueDiffers = openvdb::MaskGrid::create();
        grids->difference = openvdb::FloatGrid::create(0.0f);
        for (openvdb::GridBase* g : std::initializer_list<openvdb::GridBase*>{
                 grids->onlyA.get(), grids->onlyB.get(), grids->valueDiffers.get(),
                 grids->difference.get()}) {
            g->setTransform(a.transform().copy());
        }
    }
    Differ<GridT>(a, b, opt, r.isLevelSet, grids).run(r);
}

/// Call f(typed A, typed B) for the value types vdb_compare diffs; false if not one of them.
template<typename F>
bool dispatch(const openvdb::GridBase& a, const openvdb::GridBase& b, F&& f)
{
    bool done = false;
    auto one = [&](auto* tag) {
        using GridT = std::remove_pointer_t<decltype(tag)>;
        if (done || !a.isType<GridT>() || !b.isType<GridT>()) return;
        f(static_cast<const GridT&>(a), static_cast<const GridT&>(b));
        done = true;
    };
    one((openvdb::FloatGrid*)nullptr);
    one((openvdb::DoubleGrid*)nullptr);
    one((openvdb::Int32Grid*)nullptr);
    one((openvdb::Int64Grid*)nullptr);
    one((openvdb::BoolGrid*)nullptr);
    one((openvdb::MaskGrid*)nullptr);
    one((openvdb::Vec3SGrid*)nullptr);
    one((openvdb::Vec3DGrid*)nullptr);
    return done;
}

} // namespace

GridDiffResult diffGrids(const openvdb::GridBase::ConstPtr& a, const openvdb::GridBase::ConstPtr& b,
                         const GridDiffOptions& options, GridDiffGrids* grids)
{
    GridDiffResult r;
    r.inA = bool(a);
    r.inB = bool(b);
    r.name = a ? a->getName() : (b ? b->getName() : std::string());
    r.nameB = b ? b->getName() : std::string();
    r.countAbove.assign(options.thresholds.size(), 0);
    r.histogram.assign(size_t(std::max(1, options.histogramBins)), 0);
    for (const auto* g : {a.get(), b.get()}) {
        if (!g) continue;
        const bool isA = g == a.get();
        (isA ? r.typeA : r.typeB) = g->valueType();
        (isA ? r.classA : r.classB) = openvdb::GridBase::gridClassToString(g->getGridClass());
        (isA ? r.voxelSizeA : r.voxelSizeB) = g->voxelSize();
        (isA ? r.activeA : r.activeB) = g->activeVoxelCount();
        (isA ? r.leavesA : r.leavesB) = g->baseTree().leafCount();
    }
    if (!a || !b) {
        r.note = std::string("grid only in ") + (a ? "A" : "B");
        return r;
    }
    r.transformDiffers = a->transform() != b->transform();
    r.voxelSizeB = b->voxelSize();
    r.metadata = metadataDiffs(*a, *b);
    if (r.typeA != r.typeB) {
        r.note = "value types differ (" + r.typeA + " in A, " + r.typeB + " in B): voxels not compared";
        return r;
    }
    r.compared = dispatch(*a, *b, [&](const auto& ta, const auto& tb) {
        diffTyped(ta, tb, options, r, grids);
    });
    if (!r.compared) {
        r.note = "value type " + r.typeA +
                 " is not compared (valid: float, double, int32, int64, bool, mask, vec3s, vec3d)";
    } else if (r.transformDiffers) {
        r.note = "transforms differ: voxels compared by index coordinate, not resampled";
    }
    return r;
}

} // namespace vdbc
