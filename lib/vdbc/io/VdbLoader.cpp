/// @file VdbLoader.cpp
/// @brief loadVdb(): one scalar grid of an OpenVDB file (float, double, int32, int64; a level
/// set converted to fog on request), its structure checked before OpenVDB reads it.

#include "vdbc/io/LoaderSupport.h"

#include "vdbc/io/vdb/VdbStructure.h"

#include <openvdb/io/GridDescriptor.h>
#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tree/LeafManager.h>
#include <openvdb/io/File.h>

#include <tbb/parallel_reduce.h>

#include <cmath>
#include <sstream>

#ifdef __SSE2__
#include <emmintrin.h>
#endif

namespace vdbc {
namespace loader {
namespace {

/// The grid types read from a .vdb (then converted to float).
using VdbScalarGrids = openvdb::TypeList<openvdb::FloatGrid, openvdb::DoubleGrid, openvdb::Int32Grid,
                                         openvdb::Int64Grid>;

bool isScalarGrid(const openvdb::GridBase& g)
{
    return g.apply<VdbScalarGrids>([](const auto&) {});
}

/// "density (float, fog volume), v (vec3s)": the grids of a file for messages.
std::string describeGrids(const openvdb::GridPtrVec& grids)
{
    if (grids.empty()) return "none";
    std::vector<std::string> items;
    for (const auto& g : grids) {
        std::string cls;
        if (g->getGridClass() != openvdb::GRID_UNKNOWN) {
            cls = ", " + openvdb::GridBase::gridClassToString(g->getGridClass());
        }
        items.push_back(quote(g->getName()) + " (" + g->valueType() + cls + ")");
    }
    return join(items, ", ");
}

/// A float grid with the topology, values, transform, background and metadata of @a in.
template<typename GridT>
openvdb::FloatGrid::Ptr convertToFloat(const GridT& in)
{
    // Tree's value-converting copy constructor keeps the topology and casts every value.
    auto tree = std::make_shared<openvdb::FloatTree>(in.tree());
    openvdb::FloatGrid::Ptr out = openvdb::FloatGrid::create(tree);
    out->setTransform(in.transform().copy());
    out->insertMeta(in);
    return out;
}

/// ValueScan::add() of a leaf's active values in index order, four at a time in SSE2 lanes over
/// whole mask words and by the set bits of the others, when every value of the leaf (active
/// or not) is finite; false, with @a s unchanged, otherwise. The same result as one add() per
/// active value: the running minimum keeps the first of equal values (so of 0 and -0, the
/// first in index order), and so does this: it takes the leaf's smallest and largest active
/// value, then, where one is a zero, the first active zero in index order.
bool scanFiniteLeaf(const float* values, const openvdb::FloatTree::LeafNodeType::NodeMaskType& mask,
                    float bg, ValueScan& s)
{
    using LeafT = openvdb::FloatTree::LeafNodeType;
    constexpr openvdb::Index kN = LeafT::SIZE, kWord = 64;
    static_assert(kN % kWord == 0, "whole mask words");
    float lo = std::numeric_limits<float>::infinity(), hi = -lo;
    bool other = false; // an active value other than the background
    bool any = false;
#ifdef __SSE2__
    {
        // |v| <= FLT_MAX for every value (false for NaN and the infinities)
        const __m128 absMask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
        const __m128 fmax = _mm_set1_ps(std::numeric_limits<float>::max());
        __m128 ok = _mm_castsi128_ps(_mm_set1_epi32(-1));
        for (openvdb::Index i = 0; i < kN; i += 4) {
            ok = _mm_and_ps(ok, _mm_cmple_ps(_mm_and_ps(_mm_loadu_ps(values + i), absMask), fmax));
        }
        if (_mm_movemask_ps(ok) != 0xf) return false;
    }
    __m128 l4 = _mm_set1_ps(lo), h4 = _mm_set1_ps(hi), other4 = _mm_setzero_ps();
    const __m128 bg4 = _mm_set1_ps(bg);
#else
    for (openvdb::Index i = 0; i < kN; ++i) {
        if (!(std::fabs(values[i]) <= std::numeric_limits<float>::max())) return false;
    }
#endif
    for (openvdb::Index w = 0; w < kN / kWord; ++w) {
        uint64_t bits = mask.getWord<uint64_t>(w);
        if (bits == 0) continue;
        any = true;
        const float* v = values + w * kWord;
        if (bits == ~uint64_t(0)) {
#ifdef __SSE2__
            // (minps/maxps: of two equal values the second; only zeros differ, fixed below)
            for (openvdb::Index i = 0; i < kWord; i += 4) {
                const __m128 x = _mm_loadu_ps(v + i);
                l4 = _mm_min_ps(x, l4);
                h4 = _mm_max_ps(x, h4);
                other4 = _mm_or_ps(other4, _mm_cmpneq_ps(x, bg4));
            }
            continue;
#endif
        }
        for (; bits; bits &= bits - 1) {
            const float x = v[openvdb::util::FindLowestOn(bits)];
            lo = x < lo ? x : lo;
            hi = x > hi ? x : hi;
            other = other || x != bg;
        }
    }
    if (!any) return true;
#ifdef __SSE2__
    alignas(16) float ls[4], hs[4];
    _mm_store_ps(ls, l4);
    _mm_store_ps(hs, h4);
    for (int j = 0; j < 4; ++j) {
        lo = ls[j] < lo ? ls[j] : lo;
        hi = hs[j] > hi ? hs[j] : hi;
    }
    other = other || _mm_movemask_ps(other4) != 0;
#endif
    // Of equal values only 0 and -0 differ in their bits: take the first active one
    auto firstZero = [&]() {
        for (openvdb::Index i = 0; i < kN; ++i) {
            if (mask.isOn(i) && values[i] == 0.0f) return values[i];
        }
        return 0.0f; // (not reached: a zero is active)
    };
    if (lo == 0.0f) lo = firstZero();
    if (hi == 0.0f) hi = firstZero();
    s.lo = std::min(s.lo, lo);
    s.hi = std::max(s.hi, hi);
    if (other) s.anyNonBackground = true;
    return true;
}

/// Min/max, non-finite count and "anything but background" over the active values of @a grid
/// (voxels and tiles). With @a zeroNonFinite, non-finite values become 0 (and count as 0).
ValueScan scanActiveValues(openvdb::FloatGrid& grid, bool zeroNonFinite)
{
    openvdb::FloatTree& tree = grid.tree();
    const float bg = tree.background();
    auto visit = [&](ValueScan& s, float v, uint64_t voxels) -> bool {
        if (!std::isfinite(v)) {
            s.nonFinite += voxels;
            if (!zeroNonFinite) return false;
            s.add(0.0f, bg);
            return true; // replace
        }
        s.add(v, bg);
        return false;
    };

    // Active tiles (serial: there are few).
    ValueScan scan;
    auto tileIter = tree.beginValueOn();
    tileIter.setMaxDepth(openvdb::FloatTree::ValueOnIter::LEAF_DEPTH - 1);
    for (; tileIter; ++tileIter) {
        if (visit(scan, *tileIter, tileIter.getVoxelCount())) tileIter.setValue(0.0f);
    }

    // Leaf voxels, in parallel.
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(tree);
    const ValueScan leafScan = tbb::parallel_reduce(
        leaves.leafRange(), ValueScan(),
        [&](const openvdb::tree::LeafManager<openvdb::FloatTree>::LeafRange& range, ValueScan s) {
            // The active values in index order, as beginValueOn() visits them, through the
            // buffer's pointer (LeafBuffer's operator[] checks for out-of-core data per value)
            using LeafT = openvdb::FloatTree::LeafNodeType;
            for (auto leaf = range.begin(); leaf; ++leaf) {
                const LeafT::NodeMaskType& mask = leaf->getValueMask();
                float* values = leaf->buffer().data();
                if (scanFiniteLeaf(values, mask, bg, s)) continue;
                // A non-finite value in the leaf: one by one (counted, or replaced by 0)
                const bool full = mask.isOn();
                for (openvdb::Index i = 0; i < LeafT::SIZE; ++i) {
                    if ((full || mask.isOn(i)) && visit(s, values[i], 1)) values[i] = 0.0f;
                }
            }
            return s;
        },
        [](ValueScan a, const ValueScan& b) { a.join(b); return a; });
    scan.join(leafScan);
    return scan;
}

/// checkVoxelGeometry() of a .vdb grid's linear transform: its voxel size (the lengths of the
/// map's columns) and the world position of index (0,0,0); a zero, NaN or infinite voxel size
/// or a singular map is named as such.
void checkVdbTransform(const std::string& what, const openvdb::math::Transform& xform)
{
    const openvdb::Vec3d vs = xform.voxelSize();
    const openvdb::Vec3d o = xform.indexToWorld(openvdb::Vec3d(0.0));
    if (!(vs[0] > 0.0 && vs[1] > 0.0 && vs[2] > 0.0) || !std::isfinite(vs[0] * vs[1] * vs[2])) {
        std::ostringstream s;
        s << what << ": its transform has voxel size " << vs[0] << ", " << vs[1] << ", " << vs[2]
          << ", which is not positive and finite";
        throw InputError(s.str());
    }
    checkVoxelGeometry(what, "its transform", {vs[0], vs[1], vs[2]}, {o[0], o[1], o[2]});
}

} // namespace

Volume loadVdb(const std::string& path, const LoadOptions& options)
{
    // Check the structure ourselves first, then open and list the grids in file order
    // (metadata and transforms only).
    const VdbDirectory dir = readVdbStructure(path);
    openvdb::io::File file(path);
    openvdb::GridPtrVec metas;
    try {
        // Eager: readGrid decodes every leaf. OpenVDB's delayed loading is never used: a
        // delayed leaf whose chunk fails to decompress is left corrupt, and destroying the grid
        // then crashes
        file.open(/*delayLoad=*/false);
        if (dir.grids.empty()) {
            metas = *file.readAllGridMetadata();
        } else {
            for (const VdbGridPlace& g : dir.grids) {
                metas.push_back(file.readGridMetadata(g.name));
                metas.back()->setName(g.name); // "name[N]" for repeated names, as --grid takes it
            }
        }
    } catch (const std::exception& e) {
        throw notReadableVdb(path, e.what());
    }

    // Choose the grid: by name, or the first scalar one.
    openvdb::GridBase::Ptr meta;
    if (!options.gridName.empty()) {
        if (!file.hasGrid(options.gridName)) {
            throw InputError(quote(path) + " has no grid named " + quote(options.gridName) +
                             "; its grids: " + describeGrids(metas));
        }
        try {
            meta = file.readGridMetadata(options.gridName);
        } catch (const std::exception& e) {
            throw notReadableVdb(path, e.what());
        }
        if (!isScalarGrid(*meta)) {
            throw InputError(quote(path) + " grid " + quote(options.gridName) + " holds " +
                             meta->valueType() + " values, not scalars (float, double, int32, "
                             "int64); its grids: " + describeGrids(metas));
        }
    } else {
        for (const auto& g : metas) {
            if (isScalarGrid(*g)) { meta = g; break; }
        }
        if (!meta) {
            throw InputError(quote(path) + " has no scalar grid (float, double, int32 or int64); its grids: " +
                             describeGrids(metas));
        }
    }
    const std::string name = options.gridName.empty() ? meta->getName() : options.gridName;
    const std::string what = quote(path) + " grid " + quote(name);

    // Refuse what cannot be compared before reading the voxels.
    if (!meta->transform().isLinear()) {
        throw InputError(what + " has a non-linear transform (" + meta->transform().mapType() +
                         "); only linear (affine) transforms are supported");
    }
    checkVdbTransform(what, meta->transform());
    const bool levelSet = meta->getGridClass() == openvdb::GRID_LEVEL_SET;
    if (levelSet && options.levelSet == LevelSetPolicy::Refuse) {
        throw InputError(what + " is a level set (a signed distance field), not a density; "
                         "give --levelset fog to convert it to a fog volume");
    }

    // Read only this grid, then convert it to float.
    openvdb::GridBase::Ptr base;
    // The grid io::File::readGrid reads for this name: the one of that name, else the first
    // whose name is that without its "[N]" suffix (File::findDescriptor); its topology and
    // leaf buffers are checked before OpenVDB reads them
    const VdbGridPlace* place = dir.find(name);
    for (auto g = dir.grids.begin(); !place && g != dir.grids.end(); ++g) {
        if (openvdb::io::GridDescriptor::stripSuffix(g->uniqueName) == name) place = &*g;
    }
    if (dir.hasGridOffsets && !place) throw notReadableVdb(path, "grid " + quote(name) + " has no descriptor");
    if (place) checkVdbGridData(path, dir, *place);
    try {
        base = file.readGrid(name);
        file.close();
    } catch (const std::exception& e) {
        throw notReadableVdb(path, e.what());
    }
    Volume vol;
    openvdb::FloatGrid::Ptr grid;
    if (auto g = openvdb::gridPtrCast<openvdb::FloatGrid>(base)) {
        grid = g;
        vol.sourceType = base->saveFloatAsHalf() ? "half" : "float";
    } else if (auto d = openvdb::gridPtrCast<openvdb::DoubleGrid>(base)) {
        grid = convertToFloat(*d);
        vol.sourceType = "double";
    } else if (auto i = openvdb::gridPtrCast<openvdb::Int32Grid>(base)) {
        grid = convertToFloat(*i);
        vol.sourceType = "int32";
    } else if (auto l = openvdb::gridPtrCast<openvdb::Int64Grid>(base)) {
        grid = convertToFloat(*l);
        vol.sourceType = "int64";
    } else {
        throw InputError(what + " holds " + base->valueType() + " values, not scalars");
    }
    if (levelSet) {
        openvdb::tools::sdfToFogVolume(*grid);
        vol.convertedFromLevelSet = true;
    }

    // Values: the background (every voxel outside the leaves), non-finite policy, range,
    // all-background check.
    if (!std::isfinite(grid->background())) {
        std::ostringstream bg;
        bg << grid->background();
        throw InputError(what + " has a non-finite background value (" + bg.str() +
                         "): every voxel outside its active data would be " + bg.str());
    }
    // Active values: non-finite policy, range, all-background check.
    const ValueScan scan = scanActiveValues(*grid, options.nan == NanPolicy::Zero);
    if (scan.nonFinite > 0 && options.nan == NanPolicy::Error) throw InputError(nonFiniteMessage(what, scan.nonFinite));
    if (grid->tree().activeVoxelCount() == 0) {
        throw InputError(what + " has no non-background voxels (no active voxels)");
    }
    if (!scan.anyNonBackground) {
        std::ostringstream bg;
        bg << grid->background();
        throw InputError(what + " has no non-background voxels (every active value equals the background " +
                         bg.str() + ")");
    }

    vol.grid = grid;
    vol.isBBox = grid->evalActiveVoxelBoundingBox();
    vol.path = path;
    vol.files = {path};
    vol.format = "vdb";
    vol.gridName = name;
    vol.minValue = scan.lo;
    vol.maxValue = scan.hi;
    vol.nonFiniteCount = scan.nonFinite;
    return vol;
}

} // namespace loader
} // namespace vdbc
