/// @file VdbStructure.cpp
/// @brief Bounded checks of a .vdb file's structure, in the order and layout OpenVDB 10 reads
/// it (io::File, io::Archive, io::GridDescriptor, MetaMap, math::Transform, Tree, RootNode,
/// InternalNode, LeafNode, io::readCompressedValues).

#include "vdbc/io/vdb/VdbStructure.h"

#include "vdbc/core/Exceptions.h"
#include "vdbc/core/Text.h"
#include "vdbc/io/vdb/MappedBytes.h"

#include <openvdb/Metadata.h>
#include <openvdb/io/Compression.h>
#include <openvdb/io/DelayedLoadMetadata.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/math/Maps.h>
#include <openvdb/version.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <limits>
#include <sstream>

namespace vdbc {

const VdbGridPlace* VdbDirectory::find(const std::string& name) const
{
    for (const VdbGridPlace& g : grids) {
        if (g.name == name) return &g;
    }
    return nullptr;
}

InputError notReadableVdb(const std::string& path, const std::string& why)
{
    return InputError(quote(path) + " is not a readable OpenVDB file (" + why + ")");
}

namespace {

namespace io = openvdb::io;

/// Reads a file's bytes in order, each read checked against the bytes left; every failure is
/// an InputError naming the file, the part being read (@a where: the grid) and the byte.
class Cursor
{
public:
    Cursor(const MappedBytes& bytes, const std::string& path) : mBytes(bytes), mPath(path) {}

    uint64_t pos() const { return mPos; }
    uint64_t left() const { return mBytes.size() - mPos; }
    const char* here() const { return mBytes.data() + mPos; }
    const char* at(uint64_t pos) const { return mBytes.data() + pos; }
    void setWhere(std::string where) { mWhere = std::move(where); }

    [[noreturn]] void fail(const std::string& why) const
    {
        throw notReadableVdb(mPath, (mWhere.empty() ? std::string() : mWhere + ": ") + why +
                                        ", at byte " + std::to_string(mPos));
    }

    void need(uint64_t n, const char* what) const
    {
        if (n > left()) {
            fail(std::string(what) + " needs " + std::to_string(n) + " bytes but the file has " +
                 std::to_string(left()) + " left");
        }
    }
    void skip(uint64_t n, const char* what)
    {
        need(n, what);
        mPos += n;
    }
    void seek(uint64_t pos, const char* what)
    {
        if (pos > mBytes.size()) {
            fail(std::string(what) + " at byte " + std::to_string(pos) + " is past the end of the " +
                 std::to_string(mBytes.size()) + "-byte file");
        }
        mPos = pos;
    }
    template<class T>
    T get(const char* what)
    {
        need(sizeof(T), what);
        T v;
        std::memcpy(&v, here(), sizeof(T));
        mPos += sizeof(T);
        return v;
    }
    /// openvdb::readString's layout: a uint32 length, then the characters
    std::string string(const char* what)
    {
        const uint32_t n = get<uint32_t>(what);
        need(n, what);
        std::string s(here(), n);
        mPos += n;
        return s;
    }

private:
    const MappedBytes& mBytes;
    const std::string& mPath;
    uint64_t mPos = 0;
    std::string mWhere;
};

// ------------------------------------------------------------------------------------------------
// Metadata and transforms

/// MetaMap::readMeta's layout: a uint32 count, then per entry its name, its type name and the
/// value as a uint32 size and that many bytes. A registered type is read by OpenVDB with the
/// size of its own value whatever the size field says (TypedMetadata::readValue), so a
/// fixed-size type's size must be its own; a bool must be 0 or 1. Unregistered types (and
/// OpenVDB's delayed-load metadata, which vdb_compare unregisters) are kept as opaque bytes.
void checkMetaMap(Cursor& c, const char* whose)
{
    const uint32_t count = c.get<uint32_t>("the metadata count");
    for (uint32_t i = 0; i < count; ++i) {
        const std::string name = c.string("a metadata name");
        const std::string type = c.string("a metadata type name");
        const uint32_t size = c.get<uint32_t>("a metadata size");
        c.need(size, "a metadata value");
        if (openvdb::Metadata::isRegisteredType(type) && type != openvdb::StringMetadata::staticTypeName() &&
            type != io::DelayedLoadMetadata::staticTypeName()) {
            const uint32_t own = openvdb::Metadata::createMetadata(type)->size();
            if (size != own) {
                c.fail(std::string(whose) + " metadata " + quote(name) + " of type " + type + " holds " +
                       std::to_string(size) + " bytes, not " + std::to_string(own));
            }
            if (type == openvdb::BoolMetadata::staticTypeName() && uint8_t(*c.here()) > 1) {
                c.fail(std::string(whose) + " bool metadata " + quote(name) + " is neither 0 nor 1");
            }
        }
        c.skip(size, "a metadata value");
    }
}

/// The bytes a linear map of @a type writes (Map::write of a default one): fixed per type.
/// 0 for a type that is not a registered linear map.
uint64_t linearMapSize(const std::string& type)
{
    if (type == openvdb::math::NonlinearFrustumMap::mapType() ||
        !openvdb::math::MapRegistry::isRegistered(type)) {
        return 0;
    }
    std::ostringstream os(std::ios_base::out | std::ios_base::binary);
    openvdb::math::MapRegistry::createMap(type)->write(os);
    return uint64_t(os.tellp());
}

/// math::Transform::read's layout: the map's type name, then the map. A frustum map holds a
/// bounding box, taper and depth (two Vec3d and two doubles), then a linear map with its type.
void checkTransform(Cursor& c)
{
    const std::string type = c.string("the transform's map type");
    if (type == openvdb::math::NonlinearFrustumMap::mapType()) {
        c.skip(6 * sizeof(double) + 2 * sizeof(double), "a frustum map");
        const std::string second = c.string("a frustum map's linear map type");
        const uint64_t n = linearMapSize(second);
        if (n == 0) c.fail("a frustum map's second map has the unknown type " + quote(second.substr(0, 40)));
        c.skip(n, "a frustum map's linear map");
        return;
    }
    const uint64_t n = linearMapSize(type);
    if (n == 0) c.fail("the transform has the unknown map type " + quote(type.substr(0, 40)));
    c.skip(n, "the transform's map");
}

// ------------------------------------------------------------------------------------------------
// Topology and leaf buffers

/// How a tree's values are stored: sizeof(ValueT) (backgrounds, tile values, inactive values
/// of a compressed record) and the bytes of one value in a record's value array (2 for a
/// floating-point grid saved as half floats).
struct ValueLayout
{
    uint64_t value = 0;
    uint64_t stored = 0;
    bool half = false; ///< a floating-point grid saved as halves (io::HalfReader)
};

/// The value layout of one of the scalar trees vdb_compare reads; false for any other type.
bool scalarLayout(const VdbGridPlace& g, ValueLayout& layout)
{
    struct Known { const char* type; uint64_t size; bool real; };
    static const Known kKnown[] = {
        {"Tree_float_5_4_3", 4, true}, {"Tree_double_5_4_3", 8, true},
        {"Tree_int32_5_4_3", 4, false}, {"Tree_int64_5_4_3", 8, false}};
    for (const Known& k : kKnown) {
        if (g.type != k.type) continue;
        layout.value = k.size;
        layout.half = g.half && k.real;
        layout.stored = layout.half ? 2 : k.size;
        return true;
    }
    return false;
}

uint64_t countOn(const char* mask, uint64_t bytes)
{
    uint64_t n = 0;
    for (uint64_t i = 0; i < bytes; i += 8) {
        uint64_t w;
        std::memcpy(&w, mask + i, 8);
        n += uint64_t(__builtin_popcountll(w));
    }
    return n;
}

/// io::readCompressedValues' record of @a total values of which @a active are active (file
/// version 222 on): a flags byte, the inactive values and selection mask it announces (mask
/// compression only; without it the byte must say "all values"), then the values, as one
/// chunk (an int64 size and the bytes: negative for stored bytes, positive for compressed
/// ones; a Blosc chunk's header must give the same sizes) when compressed. @a maskBytes: the
/// size of a selection mask of this node.
void skipValues(Cursor& c, uint32_t compression, const ValueLayout& v, uint64_t total,
                uint64_t active, uint64_t maskBytes, const char* what)
{
    const bool maskCompressed = (compression & io::COMPRESS_ACTIVE_MASK) != 0;
    const int8_t flags = c.get<int8_t>(what);
    if (flags < io::NO_MASK_OR_INACTIVE_VALS || flags > io::NO_MASK_AND_ALL_VALS ||
        (!maskCompressed && flags != io::NO_MASK_AND_ALL_VALS)) {
        c.fail(std::string(what) + " have the invalid compression flag " + std::to_string(int(flags)));
    }
    if (flags == io::NO_MASK_AND_ONE_INACTIVE_VAL || flags == io::MASK_AND_ONE_INACTIVE_VAL) {
        c.skip(v.value, what);
    } else if (flags == io::MASK_AND_TWO_INACTIVE_VALS) {
        c.skip(2 * v.value, what);
    }
    if (flags == io::MASK_AND_NO_INACTIVE_VALS || flags == io::MASK_AND_ONE_INACTIVE_VAL ||
        flags == io::MASK_AND_TWO_INACTIVE_VALS) {
        c.skip(maskBytes, what);
    }
    const uint64_t count = maskCompressed && flags != io::NO_MASK_AND_ALL_VALS ? active : total;
    const uint64_t bytes = count * v.stored;
    if (v.half && count == 0) return; // io::HalfReader reads nothing
    if (!(compression & (io::COMPRESS_BLOSC | io::COMPRESS_ZIP))) {
        c.skip(bytes, what);
        return;
    }
    const int64_t chunk = c.get<int64_t>(what);
    if (chunk <= 0) {
        if (chunk == std::numeric_limits<int64_t>::min() || uint64_t(-chunk) != bytes) {
            c.fail(std::string(what) + " hold a stored chunk of " + std::to_string(chunk) +
                   " bytes, not -" + std::to_string(bytes));
        }
        c.skip(bytes, what);
        return;
    }
    c.need(uint64_t(chunk), what);
    if (compression & io::COMPRESS_BLOSC) {
        // Blosc's 16-byte header (blosc.h): version, its codec's version, flags, type size,
        // then the uncompressed size, block size and compressed size as uint32 at bytes 4, 8
        // and 12. blosc_decompress reads as far as the compressed size says, and OpenVDB
        // checks the uncompressed size only after decompressing: both must be the record's
        constexpr int64_t kHeader = 16;
        if (chunk < kHeader) {
            c.fail(std::string(what) + " hold a " + std::to_string(chunk) +
                   "-byte Blosc chunk, shorter than Blosc's 16-byte header");
        }
        uint32_t nbytes = 0, cbytes = 0;
        std::memcpy(&nbytes, c.here() + 4, 4);
        std::memcpy(&cbytes, c.here() + 12, 4);
        if (nbytes != bytes || cbytes != uint64_t(chunk)) {
            c.fail(std::string(what) + " hold a " + std::to_string(chunk) + "-byte Blosc chunk whose header gives " +
                   std::to_string(nbytes) + " uncompressed and " + std::to_string(cbytes) +
                   " compressed bytes, not " + std::to_string(bytes) + " and " + std::to_string(chunk));
        }
    }
    c.skip(uint64_t(chunk), what);
}

constexpr uint64_t kLeafMaskBytes = 64;     // NodeMask<3>: 512 bits
constexpr uint64_t kLeafValues = 512;

/// InternalNode::readTopology of a node with 2^(3 log2Dim) entries (5: the root's children,
/// 4: theirs): the child and value masks (disjoint: a child replaces a tile), the node's
/// values, then each child's topology in offset order; a leaf's topology is its value mask,
/// whose position is kept in @a leafMasks.
void checkInternal(Cursor& c, int log2Dim, uint32_t compression, const ValueLayout& v,
                   std::vector<uint64_t>& leafMasks)
{
    const uint64_t entries = uint64_t(1) << (3 * log2Dim), maskBytes = entries / 8;
    c.need(2 * maskBytes, "an internal node's masks");
    const char* childMask = c.here();
    const char* valueMask = childMask + maskBytes;
    for (uint64_t i = 0; i < maskBytes; i += 8) {
        uint64_t a, b;
        std::memcpy(&a, childMask + i, 8);
        std::memcpy(&b, valueMask + i, 8);
        if (a & b) c.fail("an internal node has a child and an active tile at the same place");
    }
    const uint64_t active = countOn(valueMask, maskBytes);
    c.skip(2 * maskBytes, "an internal node's masks");
    skipValues(c, compression, v, entries, active, maskBytes, "an internal node's values");
    for (uint64_t i = 0; i < maskBytes; i += 8) {
        uint64_t w;
        std::memcpy(&w, childMask + i, 8);
        for (; w; w &= w - 1) {
            if (log2Dim > 4) {
                checkInternal(c, log2Dim - 1, compression, v, leafMasks);
            } else {
                c.need(kLeafMaskBytes, "a leaf's value mask");
                leafMasks.push_back(c.pos());
                c.skip(kLeafMaskBytes, "a leaf's value mask");
            }
        }
    }
}

/// Tree::readTopology: the buffer count (1), then RootNode::readTopology: the background, the
/// tile and child counts, the tiles (origin, value, active flag) and the children (origin and
/// topology). Origins must be those of root entries (multiples of 4096), each group in
/// ascending order (the order of the root's table, which its buffers are read in) and no
/// origin twice: a valid file holds nothing else.
std::vector<uint64_t> checkTopology(Cursor& c, uint32_t compression, const ValueLayout& v)
{
    using Origin = std::array<int32_t, 3>;
    constexpr int32_t kRootChild = 4096; // 32 * 16 * 8
    if (c.get<int32_t>("the tree's buffer count") != 1) c.fail("the tree's buffer count is not 1");
    c.skip(v.value, "the background value");
    const uint32_t tiles = c.get<uint32_t>("the root's tile count");
    const uint32_t children = c.get<uint32_t>("the root's child count");
    c.need(uint64_t(tiles) * (12 + v.value + 1) + uint64_t(children) * 12, "the root's tiles and children");
    auto origin = [&](const char* what) {
        Origin o{};
        for (int32_t& x : o) {
            x = c.get<int32_t>(what);
            if (x % kRootChild != 0) c.fail(std::string(what) + " is not a multiple of 4096");
        }
        return o;
    };
    std::vector<Origin> tileOrigins;
    tileOrigins.reserve(tiles);
    for (uint32_t i = 0; i < tiles; ++i) {
        const Origin o = origin("a root tile's origin");
        if (!tileOrigins.empty() && !(tileOrigins.back() < o)) c.fail("the root's tiles are not in ascending order");
        tileOrigins.push_back(o);
        c.skip(v.value, "a root tile's value");
        if (c.get<uint8_t>("a root tile's active flag") > 1) c.fail("a root tile's active flag is neither 0 nor 1");
    }
    std::vector<uint64_t> leafMasks;
    Origin last{};
    for (uint32_t i = 0; i < children; ++i) {
        const Origin o = origin("a root child's origin");
        if ((i > 0 && !(last < o)) || std::binary_search(tileOrigins.begin(), tileOrigins.end(), o)) {
            c.fail("the root's children are not in ascending order, or one is at a tile's place");
        }
        last = o;
        checkInternal(c, 5, compression, v, leafMasks);
    }
    return leafMasks;
}

/// Tree::readBuffers: each leaf's value mask (the topology's) and its values, in leaf order.
void checkLeafBuffers(Cursor& c, uint32_t compression, const ValueLayout& v,
                      const std::vector<uint64_t>& leafMasks)
{
    for (size_t leaf = 0; leaf < leafMasks.size(); ++leaf) {
        c.need(kLeafMaskBytes, "a leaf buffer's value mask");
        if (std::memcmp(c.here(), c.at(leafMasks[leaf]), kLeafMaskBytes) != 0) {
            c.fail("leaf " + std::to_string(leaf) + "'s value mask in its buffer is not the one in the topology");
        }
        const uint64_t active = countOn(c.here(), kLeafMaskBytes);
        c.skip(kLeafMaskBytes, "a leaf buffer's value mask");
        skipValues(c, compression, v, kLeafValues, active, kLeafMaskBytes, "a leaf's values");
    }
}

/// A grid's topology and leaf buffers from c.pos(), for a scalar tree
void checkTreeRecords(Cursor& c, const VdbGridPlace& g)
{
    ValueLayout v;
    if (!scalarLayout(g, v)) {
        c.fail("grid type " + quote(g.type.substr(0, 40)) + " is not one vdb_compare reads (float, double, "
               "int32 or int64 trees)");
    }
    const std::vector<uint64_t> leafMasks = checkTopology(c, g.compression, v);
    if (g.blockPos != 0 && c.pos() != uint64_t(g.blockPos)) {
        c.fail("the topology ends before the leaf buffers' position " + std::to_string(g.blockPos));
    }
    checkLeafBuffers(c, g.compression, v, leafMasks);
    if (g.endPos != 0 && c.pos() != uint64_t(g.endPos)) {
        c.fail("the leaf buffers do not end at the grid's end " + std::to_string(g.endPos));
    }
}

} // namespace

VdbDirectory readVdbStructure(const std::string& path)
{
    const MappedBytes bytes(path);
    Cursor c(bytes, path);
    VdbDirectory dir;

    // io::Archive::readHeader: magic, file version, library version, grid-offsets flag, UUID
    if (c.left() < 8 || c.get<int64_t>("the magic number") != openvdb::OPENVDB_MAGIC) {
        c.fail(c.pos() < 8 ? "the file is shorter than a VDB header" : "it does not start with the VDB magic number");
    }
    dir.fileVersion = c.get<uint32_t>("the file format version");
    if (dir.fileVersion < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION ||
        dir.fileVersion > openvdb::OPENVDB_FILE_VERSION) {
        c.fail("file format version " + std::to_string(dir.fileVersion) + "; OpenVDB " +
               OPENVDB_LIBRARY_VERSION_STRING + " reads versions " +
               std::to_string(openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION) + " to " +
               std::to_string(openvdb::OPENVDB_FILE_VERSION));
    }
    dir.libraryMajor = c.get<uint32_t>("the library version");
    dir.libraryMinor = c.get<uint32_t>("the library version");
    const uint8_t offsets = c.get<uint8_t>("the grid-offsets flag");
    if (offsets > 1) c.fail("the grid-offsets flag is neither 0 nor 1");
    dir.hasGridOffsets = offsets == 1;
    c.skip(36, "the file's UUID");

    checkMetaMap(c, "the file's");
    const int32_t count = c.get<int32_t>("the grid count");
    if (count < 0) c.fail("negative grid count " + std::to_string(count));
    for (int32_t i = 0; i < count; ++i) {
        // io::GridDescriptor::read: unique name, type (with a suffix for half floats),
        // instance parent, then the grid, block and end positions
        c.setWhere("grid " + std::to_string(i + 1));
        VdbGridPlace g;
        g.uniqueName = c.string("a grid's name");
        g.name = io::GridDescriptor::nameAsString(g.uniqueName);
        c.setWhere("grid " + quote(g.name.substr(0, 80)));
        g.type = c.string("a grid's type");
        static const std::string kHalf = "_HalfFloat"; // GridDescriptor's HALF_FLOAT_TYPENAME_SUFFIX
        if (g.type.size() > kHalf.size() && g.type.compare(g.type.size() - kHalf.size(), kHalf.size(), kHalf) == 0) {
            g.type.resize(g.type.size() - kHalf.size());
            g.half = true;
        }
        g.parent = c.string("a grid's instance parent");
        g.gridPos = c.get<int64_t>("a grid's position");
        g.blockPos = c.get<int64_t>("a grid's position");
        g.endPos = c.get<int64_t>("a grid's position");
        if (dir.hasGridOffsets) {
            // io::Archive's writer puts the record right after its descriptor
            const int64_t size = int64_t(bytes.size());
            if (g.gridPos != int64_t(c.pos()) || g.endPos < g.gridPos || g.endPos > size ||
                (!g.instance() && (g.blockPos < g.gridPos || g.blockPos > g.endPos))) {
                c.fail("its positions (grid " + std::to_string(g.gridPos) + ", buffers " +
                       std::to_string(g.blockPos) + ", end " + std::to_string(g.endPos) +
                       ") do not lie in order after its descriptor, inside the " + std::to_string(size) +
                       "-byte file");
            }
        } else {
            g.gridPos = int64_t(c.pos());
            g.blockPos = g.endPos = 0;
        }

        // io::Archive::readGrid: compression flags, metadata, transform, then (not for an
        // instance) the topology and the leaf buffers
        g.compression = c.get<uint32_t>("a grid's compression flags");
        if (g.compression & ~uint32_t(io::COMPRESS_ZIP | io::COMPRESS_ACTIVE_MASK | io::COMPRESS_BLOSC)) {
            c.fail("unknown compression flags " + std::to_string(g.compression));
        }
        checkMetaMap(c, "its");
        checkTransform(c);
        g.topologyPos = int64_t(c.pos());
        if (dir.hasGridOffsets) {
            if (g.instance() ? c.pos() != uint64_t(g.endPos) : c.pos() > uint64_t(g.blockPos)) {
                c.fail("its metadata and transform do not end where its " +
                       std::string(g.instance() ? "record ends" : "topology starts"));
            }
            c.seek(uint64_t(g.endPos), "the next grid descriptor");
            dir.grids.push_back(g);
        } else if (!g.instance()) {
            // io::File::open reads every grid of such a file at once
            checkTreeRecords(c, g);
        }
        c.setWhere("");
    }
    return dir;
}

void checkVdbGridData(const std::string& path, const VdbDirectory& dir, const VdbGridPlace& place)
{
    const VdbGridPlace* tree = &place;
    if (place.instance()) {
        // io::File::readGrid reads the parent's tree; without one it throws (a KeyError)
        tree = nullptr;
        for (const VdbGridPlace& g : dir.grids) {
            if (g.uniqueName == place.parent) tree = &g;
        }
        if (!tree || tree->instance()) return;
    }
    const MappedBytes bytes(path);
    bytes.populate(uint64_t(std::max<int64_t>(tree->topologyPos, 0)), uint64_t(std::max<int64_t>(tree->endPos, 0)));
    Cursor c(bytes, path);
    c.setWhere("grid " + quote(tree->name.substr(0, 80)));
    c.seek(uint64_t(tree->topologyPos), "the topology");
    checkTreeRecords(c, *tree);
}

} // namespace vdbc
