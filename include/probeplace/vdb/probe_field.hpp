/// @file
/// @brief The probe field as OpenVDB: the binary form of `probeplace/probes@1`, a `.vdb` file
/// that Houdini, Blender and other VDB tools open.
///
/// Layout (docs/formats.md):
/// - grid "probes": an openvdb::points::PointDataGrid, one point per probe, with metadata
///   `probeplace_format` = "probeplace/probes@1" and `encoding` = "sh2" | "sh3" | "ambient_cube",
///   and attributes
///     P             position (voxel-relative, NullCodec: what VDB tools display),
///     index (int32) the probe's index in the set (VDB stores points by voxel, not in order),
///     position (Vec3f) the exact float position, for bit-identical round trips,
///     coefficients (float, stride 3*count) coefficient-major, RGB inside,
///     pinned (int32) 1 for pinned probes,
///     source_index (int32, optional) index in the dense input,
///     valid (int32) 0 for probes the bake found inside geometry, else 1,
///     noise (float, optional) the bake's relative noise estimate,
///     visibility (float, stride 128, optional) probeplace/visibility@1 distance moments, with
///       grid metadata `visibility_format` = "probeplace/visibility@1" (core/visibility.hpp).
/// - grid "evaluation_points" (optional): one point per EP with P, index, position and, when
///   the set has a reference, reference (float, stride 3*count).
/// - with FieldExtras (bake files: `probeplace bake`, its shards and dense.vdb): further probe
///   attributes, a grid "validation_points" (P, index, position, reference, source_index) and a
///   JSON text in the probes grid's metadata. Readers of probes@1 ignore them.
/// Tetrahedra are not stored: they are a function of the positions (see delaunay.hpp) and the
/// JSON form carries them for engines.
#pragma once

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "probeplace/core/error.hpp"
#include "probeplace/core/probe_set.hpp"
#include "probeplace/core/visibility.hpp"
#include "probeplace/io/output_files.hpp"
#include "probeplace/io/sandbox.hpp"
#include "probeplace/vdb/compiled.hpp"

namespace probeplace {

/// What a bake file adds to a probe field (docs/formats.md, "Bake files"). Every vector is empty
/// or holds one value per probe (per held-out point for the held_out ones).
struct FieldExtras {
    std::string metadata_key;  ///< grid metadata of "probes" holding `metadata` (empty: none)
    std::string metadata;      ///< a JSON text
    std::vector<std::pair<std::string, std::vector<float>>> probe_floats;        ///< stride 1
    std::vector<std::pair<std::string, std::vector<std::int32_t>>> probe_ints;   ///< stride 1
    std::vector<glm::vec3> held_out;             ///< grid "validation_points"
    std::vector<float> held_out_reference;       ///< rows as the coefficients, or empty
    std::vector<std::int32_t> held_out_source;   ///< each point's index in the whole set, or empty
};

/// Writes the probe set as `.vdb` (see the file comment), through a temporary file and a
/// rename, with `extras` when given. Throws FileError when the file cannot be written.
PROBEPLACE_VDB_INLINE void write_probe_set_vdb(const std::string& path, const ProbeSet& s, const FieldExtras& extras = {});

/// Reads a `.vdb` probe set. Missing grids, attributes of the wrong type or stride, and
/// indices that are not a permutation give an InputError naming the file, grid and attribute.
/// The file's layout is checked first; OpenVDB then decodes it in a child process under
/// `limits` (io/sandbox.hpp), so that a damaged file is refused rather than crashing the caller.
PROBEPLACE_VDB_INLINE ProbeSet read_probe_set_vdb(const std::string& path, const DecodeLimits& limits = {});

/// read_probe_set_vdb, and the extras named in `extras` (metadata_key, and the names of
/// probe_floats and probe_ints, whose vectors it fills); a named one that is missing, or of
/// the wrong type, gives an InputError naming the file, grid and attribute. The held-out grid
/// is read when present.
PROBEPLACE_VDB_INLINE ProbeSet read_probe_set_vdb(const std::string& path, FieldExtras& extras, const DecodeLimits& limits = {});

}  // namespace probeplace

#if PROBEPLACE_VDB_DEFINITIONS
#include <openvdb/openvdb.h>
#include <openvdb/points/PointConversion.h>
#include <openvdb/points/PointCount.h>
#include <openvdb/tools/PointIndexGrid.h>

namespace probeplace {
namespace vdb_detail {

inline openvdb::points::PointDataGrid::Ptr make_points(const std::vector<glm::vec3>& positions,
                                                       openvdb::tools::PointIndexGrid::Ptr& index_grid) {
    std::vector<openvdb::Vec3R> p(positions.size());
    for (std::size_t i = 0; i < p.size(); ++i) p[i] = openvdb::Vec3R(positions[i].x, positions[i].y, positions[i].z);
    const openvdb::points::PointAttributeVector<openvdb::Vec3R> wrapper(p);
    const float voxel = positions.size() > 1 ? openvdb::points::computeVoxelSize(wrapper, 8) : 1.0f;
    const auto transform = openvdb::math::Transform::createLinearTransform(voxel);
    index_grid = openvdb::tools::createPointIndexGrid<openvdb::tools::PointIndexGrid>(wrapper, *transform);
    return openvdb::points::createPointDataGrid<openvdb::points::NullCodec, openvdb::points::PointDataGrid>(
        *index_grid, wrapper, *transform);
}

template <class T>
void add_attribute(openvdb::points::PointDataGrid& grid, const openvdb::tools::PointIndexGrid& index,
                   const std::string& name, const std::vector<T>& values, openvdb::Index stride = 1) {
    openvdb::points::appendAttribute<T>(grid.tree(), name, T(), stride);
    openvdb::points::populateAttribute(grid.tree(), index.tree(),  name,
                                       openvdb::points::PointAttributeVector<T>(values, stride), stride);
}

/// A point grid with index, position and (when rows is non-empty) a strided float attribute;
/// `index` receives the point index grid, for adding further attributes in the same order.
inline openvdb::points::PointDataGrid::Ptr point_grid(const std::vector<glm::vec3>& positions,
                                                      const std::vector<float>* rows, const char* rows_name,
                                                      openvdb::Index stride, const std::string& name,
                                                      openvdb::tools::PointIndexGrid::Ptr& index) {
    auto grid = make_points(positions, index);
    std::vector<std::int32_t> ids(positions.size());
    std::vector<openvdb::Vec3f> exact(positions.size());
    for (std::size_t i = 0; i < ids.size(); ++i) {
        ids[i] = static_cast<std::int32_t>(i);
        exact[i] = openvdb::Vec3f(positions[i].x, positions[i].y, positions[i].z);
    }
    add_attribute(*grid, *index, "index", ids);
    add_attribute(*grid, *index, "position", exact);
    if (rows && !rows->empty()) add_attribute(*grid, *index, rows_name, *rows, stride);
    grid->setName(name);
    return grid;
}

/// Reads the per-point attributes of a point grid back into input order.
struct Reader {
    std::string file, grid_name;
    const openvdb::points::PointDataGrid* grid;

    [[noreturn]] void fail(const std::string& what) const {
        throw InputError(file + ": grid \"" + grid_name + "\": " + what);
    }
    void require(const std::string& name, const std::string& type, openvdb::Index stride) const {
        auto leaf = grid->tree().cbeginLeaf();
        if (!leaf) return;
        const auto& descriptor = leaf->attributeSet().descriptor();
        const std::size_t pos = descriptor.find(name);
        if (pos == openvdb::points::AttributeSet::INVALID_POS) fail("missing attribute \"" + name + "\"");
        if (descriptor.valueType(pos) != type)
            fail("attribute \"" + name + "\" has type " + descriptor.valueType(pos) + ", expected " + type);
        const auto& array = leaf->constAttributeArray(pos);
        if (array.stride() != stride)
            fail("attribute \"" + name + "\" has stride " + std::to_string(array.stride()) + ", expected " +
                 std::to_string(stride));
    }
    bool has(const std::string& name) const {
        auto leaf = grid->tree().cbeginLeaf();
        return leaf && leaf->attributeSet().descriptor().find(name) != openvdb::points::AttributeSet::INVALID_POS;
    }
    /// Calls f(index, leaf, offset) for every point, checking that indices are a permutation.
    template <class F>
    void for_each(std::size_t count, F&& f) const {
        std::vector<std::uint8_t> seen(count, 0);
        for (auto leaf = grid->tree().cbeginLeaf(); leaf; ++leaf) {
            openvdb::points::AttributeHandle<std::int32_t> index(leaf->constAttributeArray("index"));
            for (auto it = leaf->beginIndexOn(); it; ++it) {
                const std::int32_t i = index.get(*it);
                if (i < 0 || static_cast<std::size_t>(i) >= count || seen[static_cast<std::size_t>(i)])
                    fail("attribute \"index\" is not a permutation of 0.." + std::to_string(count) + " (value " +
                         std::to_string(i) + ")");
                seen[static_cast<std::size_t>(i)] = 1;
                f(static_cast<std::size_t>(i), *leaf, *it);
            }
        }
    }
};

/// Skips a transform's map as OpenVDB 10 writes it (math/Maps.h: each map's read()), so that
/// check_file_layout can reach the tree behind it. A frustum map holds a second map.
template <class Text, class Skip, class Fail>
void skip_transform(const std::string& map, const std::string& grid, Text& text, Skip& skip, Fail& fail) {
    constexpr std::int64_t vec3d = 3 * sizeof(double), mat4d = 16 * sizeof(double);
    if (map == "AffineMap" || map == "UnitaryMap") return skip(mat4d, "the transform");
    if (map == "ScaleMap" || map == "UniformScaleMap") return skip(5 * vec3d, "the transform");
    if (map == "TranslationMap") return skip(vec3d, "the transform");
    if (map == "ScaleTranslateMap" || map == "UniformScaleTranslateMap") return skip(6 * vec3d, "the transform");
    if (map == "NonlinearFrustumMap") {
        skip(2 * vec3d + 2 * sizeof(double), "the transform");  // box, taper, depth
        const std::string second = text("a frustum's second map");
        if (second == "NonlinearFrustumMap") fail("grid \"" + grid + "\": a frustum map inside a frustum map");
        return skip_transform(second, grid, text, skip, fail);
    }
    fail("grid \"" + grid + "\": unknown transform map \"" + map + "\"");
}

/// What can be checked of a .vdb file before OpenVDB decodes it (docs/formats.md): the header,
/// every grid descriptor with its offsets inside the file and in order, and each grid's
/// compression: blosc-compressed data is refused, since OpenVDB 10's blosc decoding trusts the
/// sizes it reads (a damaged file overflows its buffers); probeplace writes zip.
inline void check_file_layout(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw FileError(path + ": cannot open for reading");
    in.seekg(0, std::ios::end);
    const std::int64_t size = static_cast<std::int64_t>(in.tellg());
    in.seekg(0);
    const auto fail = [&](const std::string& what) -> void {
        throw InputError(path + ": not a readable OpenVDB file: " + what);
    };
    const auto read = [&](void* out, std::size_t bytes, const char* what) {
        in.read(static_cast<char*>(out), static_cast<std::streamsize>(bytes));
        if (static_cast<std::size_t>(in.gcount()) != bytes) fail(std::string("truncated in ") + what);
    };
    const auto u32 = [&](const char* what) {
        std::uint32_t v;
        read(&v, 4, what);
        return v;
    };
    const auto text = [&](const char* what) {
        const std::uint32_t n = u32(what);
        if (n > 4096) fail(std::string(what) + " is " + std::to_string(n) + " bytes long");
        std::string v(n, '\0');
        if (n) read(&v[0], n, what);
        return v;
    };
    std::int64_t magic;
    read(&magic, 8, "the header");
    if (magic != openvdb::OPENVDB_MAGIC) fail("no OpenVDB magic number");
    const std::uint32_t version = u32("the header");
    if (version < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION || version > openvdb::OPENVDB_FILE_VERSION)
        fail("file format version " + std::to_string(version) + " (this reader takes " +
             std::to_string(openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION) + ".." +
             std::to_string(openvdb::OPENVDB_FILE_VERSION) + ")");
    u32("the header");  // library version, major and minor
    u32("the header");
    char offsets = 0;
    read(&offsets, 1, "the header");
    if (offsets != 1) fail("no grid offsets");
    char uuid[36];
    read(uuid, sizeof uuid, "the header");
    const std::uint32_t meta = u32("the file metadata");
    if (meta > 1024) fail(std::to_string(meta) + " file metadata entries");
    for (std::uint32_t i = 0; i < meta; ++i) {
        text("a metadata name");
        text("a metadata type");
        const std::uint32_t bytes = u32("a metadata value");
        if (bytes > static_cast<std::uint64_t>(size)) fail("a metadata value of " + std::to_string(bytes) + " bytes");
        in.seekg(bytes, std::ios::cur);
    }
    const std::uint32_t grids = u32("the grid count");
    if (grids == 0 || grids > 64) fail(std::to_string(grids) + " grids (probeplace writes 1 or 2)");
    for (std::uint32_t g = 0; g < grids; ++g) {
        const std::string name = text("a grid name");
        const std::string type = text("a grid type");
        const std::string parent = text("a grid's instance parent");
        std::int64_t grid_pos, block_pos, end_pos;
        read(&grid_pos, 8, "a grid descriptor");
        read(&block_pos, 8, "a grid descriptor");
        read(&end_pos, 8, "a grid descriptor");
        const std::int64_t here = static_cast<std::int64_t>(in.tellg());
        if (!(here <= grid_pos && grid_pos <= block_pos && block_pos <= end_pos && end_pos <= size))
            fail("grid \"" + name + "\" lies at bytes " + std::to_string(grid_pos) + ".." + std::to_string(end_pos) +
                 " of a file of " + std::to_string(size) + " bytes");
        in.seekg(grid_pos);
        const std::uint32_t compression = u32("a grid's compression");
        if (compression & openvdb::io::COMPRESS_BLOSC)
            fail("grid \"" + name + "\" is blosc-compressed, which this reader refuses (see docs/formats.md); "
                 "probeplace writes zip-compressed files");
        if (type == openvdb::points::PointDataGrid::gridType() && parent.empty()) {
            // The root node's tile and child counts, which OpenVDB loops over without checking
            // the stream: a damaged count of 2^32 tiles spins for minutes on a 20 kB file.
            // Reaching them means walking the grid's metadata and transform.
            const auto skip = [&](std::int64_t bytes, const char* what) {
                if (bytes < 0 || bytes > block_pos - static_cast<std::int64_t>(in.tellg()))
                    fail("grid \"" + name + "\": " + what + " runs past the grid's topology");
                in.seekg(bytes, std::ios::cur);
            };
            const std::uint32_t entries = u32("a grid's metadata");
            if (entries > 1024) fail("grid \"" + name + "\" has " + std::to_string(entries) + " metadata entries");
            for (std::uint32_t i = 0; i < entries; ++i) {
                text("a grid metadata name");
                text("a grid metadata type");
                skip(u32("a grid metadata value"), "a metadata value");
            }
            skip_transform(text("a grid's transform"), name, text, skip, fail);
            u32("a grid's tree");  // buffer count
            skip(sizeof(openvdb::points::PointDataGrid::ValueType), "the background value");
            const std::uint64_t tiles = u32("the root node"), children = u32("the root node");
            const std::uint64_t tile_bytes = 3 * sizeof(std::int32_t) + sizeof(openvdb::points::PointDataGrid::ValueType) + 1;
            const std::int64_t left = block_pos - static_cast<std::int64_t>(in.tellg());
            if (tiles * tile_bytes + children * 3 * sizeof(std::int32_t) > static_cast<std::uint64_t>(std::max<std::int64_t>(left, 0)))
                fail("grid \"" + name + "\": the root node claims " + std::to_string(tiles) + " tiles and " +
                     std::to_string(children) + " children in " + std::to_string(left) + " bytes of topology");
        }
        in.seekg(end_pos);
    }
}

/// Every grid of a .vdb file; FileError naming the file when OpenVDB cannot read it. Probe
/// fields are checked first (check_file_layout); mask grids from other tools, which write blosc
/// by default, are decoded by OpenVDB as they are (`checked` false).
inline openvdb::GridPtrVecPtr read_grids(const std::string& path, bool checked = true) {
    openvdb::initialize();
    if (checked) check_file_layout(path);
    try {
        openvdb::io::File file(path);
        file.open();
        openvdb::GridPtrVecPtr grids = file.getGrids();
        file.close();
        return grids;
    } catch (const openvdb::Exception& e) {
        throw FileError(path + ": cannot read as OpenVDB: " + e.what());
    }
}

inline std::string string_meta(const openvdb::GridBase& grid, const std::string& key) {
    const auto meta = grid.getMetadata<openvdb::StringMetadata>(key);
    return meta ? meta->value() : std::string();
}

}  // namespace vdb_detail

PROBEPLACE_VDB_INLINE void write_probe_set_vdb(const std::string& path, const ProbeSet& s, const FieldExtras& extras) {
    openvdb::initialize();
    const openvdb::Index stride = static_cast<openvdb::Index>(s.row());
    openvdb::GridPtrVec grids;
    openvdb::tools::PointIndexGrid::Ptr index;
    auto probes = vdb_detail::point_grid(s.positions, &s.coefficients, "coefficients", stride, "probes", index);
    {
        std::vector<std::int32_t> pinned(s.positions.size(), 0);
        for (const auto p : s.pinned) pinned[p] = 1;
        vdb_detail::add_attribute(*probes, *index, "pinned", pinned);
        if (!s.source_indices.empty()) {
            std::vector<std::int32_t> source(s.source_indices.begin(), s.source_indices.end());
            vdb_detail::add_attribute(*probes, *index, "source_index", source);
        }
        std::vector<std::int32_t> valid(s.positions.size(), 1);
        for (const auto p : s.invalid) valid[p] = 0;
        vdb_detail::add_attribute(*probes, *index, "valid", valid);
        if (!s.noise.empty()) vdb_detail::add_attribute(*probes, *index, "noise", s.noise);
        if (!s.visibility.empty()) {
            if (s.visibility.size() != s.positions.size() * kVisibilityFloats)
                throw InputError(path + ": visibility holds " + std::to_string(s.visibility.size()) + " floats for " +
                                 std::to_string(s.positions.size()) + " probes");
            vdb_detail::add_attribute(*probes, *index, "visibility", s.visibility, static_cast<openvdb::Index>(kVisibilityFloats));
            probes->insertMeta("visibility_format", openvdb::StringMetadata(kVisibilityFormat));
        }
    }
    const auto per_probe = [&](const std::string& name, std::size_t size) {
        if (size != s.positions.size())
            throw InputError(path + ": attribute \"" + name + "\" holds " + std::to_string(size) + " values for " +
                             std::to_string(s.positions.size()) + " probes");
    };
    for (const auto& [name, values] : extras.probe_floats) {
        per_probe(name, values.size());
        vdb_detail::add_attribute(*probes, *index, name, values);
    }
    for (const auto& [name, values] : extras.probe_ints) {
        per_probe(name, values.size());
        vdb_detail::add_attribute(*probes, *index, name, values);
    }
    if (!extras.metadata_key.empty()) probes->insertMeta(extras.metadata_key, openvdb::StringMetadata(extras.metadata));
    probes->insertMeta("probeplace_format", openvdb::StringMetadata(kProbeSetFormat));
    probes->insertMeta("encoding", openvdb::StringMetadata(s.encoding));
    grids.push_back(probes);
    if (!s.evaluation_points.empty()) {
        auto eps = vdb_detail::point_grid(s.evaluation_points, &s.reference, "reference", stride, "evaluation_points", index);
        grids.push_back(eps);
    }
    if (!extras.held_out.empty()) {
        if (!extras.held_out_reference.empty() && extras.held_out_reference.size() != extras.held_out.size() * s.row())
            throw InputError(path + ": the validation points' reference holds " + std::to_string(extras.held_out_reference.size()) +
                             " values for " + std::to_string(extras.held_out.size()) + " points");
        auto held = vdb_detail::point_grid(extras.held_out, &extras.held_out_reference, "reference", stride, "validation_points", index);
        if (!extras.held_out_source.empty()) {
            if (extras.held_out_source.size() != extras.held_out.size())
                throw InputError(path + ": the validation points' source_index holds " +
                                 std::to_string(extras.held_out_source.size()) + " values for " +
                                 std::to_string(extras.held_out.size()) + " points");
            vdb_detail::add_attribute(*held, *index, "source_index", extras.held_out_source);
        }
        grids.push_back(held);
    }
    const std::string temporary = detail::temporary_name(path);
    const detail::RegisteredTemporary registered(temporary);  // removed on SIGINT and SIGTERM
    try {
        openvdb::io::File file(temporary);
        file.setCompression(openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK);  // no blosc: see check_file_layout
        file.write(grids);
        file.close();
    } catch (const openvdb::Exception& e) {
        std::remove(temporary.c_str());
        throw FileError(path + ": cannot write: " + e.what());
    }
    if (std::rename(temporary.c_str(), path.c_str()) != 0) {
        std::remove(temporary.c_str());
        throw FileError(path + ": cannot replace the file");
    }
}

namespace vdb_detail {
inline ProbeSet read_probe_set(const std::string& path, FieldExtras* extras);

/// Every value a probe set holds is a finite float: NaN or inf in a coefficient, position,
/// reference or noise value is refused, naming the grid, attribute and point.
inline void check_finite(const std::string& path, const char* grid, const char* attribute, const std::vector<float>& v,
                         std::size_t row) {
    for (std::size_t i = 0; i < v.size(); ++i)
        if (!std::isfinite(v[i]))
            throw InputError(path + ": grid \"" + grid + "\": attribute \"" + attribute + "\" of point " +
                             std::to_string(row ? i / row : i) + " is not finite");
}
inline void check_finite(const std::string& path, const char* grid, const std::vector<glm::vec3>& v) {
    for (std::size_t i = 0; i < v.size(); ++i)
        if (!std::isfinite(v[i].x) || !std::isfinite(v[i].y) || !std::isfinite(v[i].z))
            throw InputError(path + ": grid \"" + grid + "\": attribute \"position\" of point " + std::to_string(i) +
                             " is not finite");
}
}  // namespace vdb_detail

/// Decoding runs inside the error boundary and, by default, in a child process: whatever
/// OpenVDB throws on a damaged file, an allocation past the limit, a crash or a hang becomes an
/// InputError naming the file.
PROBEPLACE_VDB_INLINE ProbeSet read_probe_set_vdb(const std::string& path, const DecodeLimits& limits) {
    FieldExtras none;
    return read_probe_set_vdb(path, none, limits);
}

PROBEPLACE_VDB_INLINE ProbeSet read_probe_set_vdb(const std::string& path, FieldExtras& extras, const DecodeLimits& limits) {
    openvdb::initialize();
    vdb_detail::check_file_layout(path);  // ours, in this process: it reads only the header
    const std::string bytes = decode_isolated(path, "OpenVDB", limits.with_format_bound(1100.0), [&] {
        FieldExtras found = extras;
        const ProbeSet s = vdb_detail::read_probe_set(path, &found);
        const std::size_t row = s.row();
        vdb_detail::check_finite(path, "probes", s.positions);
        vdb_detail::check_finite(path, "probes", "coefficients", s.coefficients, row);
        vdb_detail::check_finite(path, "probes", "noise", s.noise, 1);
        vdb_detail::check_finite(path, "probes", "visibility", s.visibility, kVisibilityFloats);
        vdb_detail::check_finite(path, "evaluation_points", s.evaluation_points);
        vdb_detail::check_finite(path, "evaluation_points", "reference", s.reference, row);
        detail::ByteWriter out;
        out.text(s.encoding);
        out.values(s.positions);
        out.values(s.coefficients);
        out.values(s.pinned);
        out.values(s.evaluation_points);
        out.values(s.reference);
        out.values(s.source_indices);
        out.values(s.noise);
        out.values(s.invalid);
        out.values(s.visibility);
        for (const auto& f : found.probe_floats) vdb_detail::check_finite(path, "probes", f.first.c_str(), f.second, 1);
        vdb_detail::check_finite(path, "validation_points", found.held_out);
        vdb_detail::check_finite(path, "validation_points", "reference", found.held_out_reference, row);
        out.text(found.metadata);
        for (const auto& f : found.probe_floats) out.values(f.second);
        for (const auto& f : found.probe_ints) out.values(f.second);
        out.values(found.held_out);
        out.values(found.held_out_reference);
        out.values(found.held_out_source);
        return out.take();
    });
    detail::ByteReader in(bytes);
    ProbeSet s;
    s.encoding = in.text();
    s.positions = in.values<glm::vec3>();
    s.coefficients = in.values<float>();
    s.pinned = in.values<std::uint32_t>();
    s.evaluation_points = in.values<glm::vec3>();
    s.reference = in.values<float>();
    s.source_indices = in.values<std::uint32_t>();
    s.noise = in.values<float>();
    s.invalid = in.values<std::uint32_t>();
    s.visibility = in.values<float>();
    extras.metadata = in.text();
    for (auto& f : extras.probe_floats) f.second = in.values<float>();
    for (auto& f : extras.probe_ints) f.second = in.values<std::int32_t>();
    extras.held_out = in.values<glm::vec3>();
    extras.held_out_reference = in.values<float>();
    extras.held_out_source = in.values<std::int32_t>();
    return s;
}

namespace vdb_detail {
/// Reads one per-point attribute of stride 1 (required) into input order.
template <class T>
std::vector<T> point_values(const Reader& r, const std::string& name, const std::string& type, std::size_t count) {
    r.require(name, type, 1);
    std::vector<T> out(count);
    r.for_each(count, [&](std::size_t i, const openvdb::points::PointDataTree::LeafNodeType& leaf, openvdb::Index offset) {
        out[i] = openvdb::points::AttributeHandle<T>(leaf.constAttributeArray(name)).get(offset);
    });
    return out;
}

inline ProbeSet read_probe_set(const std::string& path, FieldExtras* extras) {
    // read_probe_set_vdb, the only caller, checked the layout in its own process.
    const openvdb::GridPtrVecPtr grids = vdb_detail::read_grids(path, /*checked=*/false);
    auto find = [&](const std::string& name) -> openvdb::points::PointDataGrid::ConstPtr {
        for (const auto& g : *grids)
            if (g->getName() == name) {
                auto p = openvdb::gridConstPtrCast<openvdb::points::PointDataGrid>(g);
                if (!p) throw InputError(path + ": grid \"" + name + "\" is not a PointDataGrid");
                return p;
            }
        return nullptr;
    };
    const auto probes = find("probes");
    if (!probes) throw InputError(path + ": no grid named \"probes\"");
    ProbeSet s;
    const std::string format = vdb_detail::string_meta(*probes, "probeplace_format");
    if (format != kProbeSetFormat)
        throw InputError(path + ": grid \"probes\": metadata probeplace_format is \"" + format + "\", expected \"" +
                         kProbeSetFormat + "\"");
    s.encoding = vdb_detail::string_meta(*probes, "encoding");
    if (coefficient_count(s.encoding) == 0)
        throw InputError(path + ": grid \"probes\": metadata encoding is \"" + s.encoding +
                         "\", expected sh2, sh3 or ambient_cube");
    const openvdb::Index stride = static_cast<openvdb::Index>(s.row());
    {
        vdb_detail::Reader r{path, "probes", probes.get()};
        r.require("index", "int32", 1);
        r.require("position", "vec3s", 1);
        r.require("coefficients", "float", stride);
        r.require("pinned", "int32", 1);
        const bool has_source = r.has("source_index");
        if (has_source) r.require("source_index", "int32", 1);
        r.require("valid", "int32", 1);
        const bool has_noise = r.has("noise");
        if (has_noise) r.require("noise", "float", 1);
        const bool has_visibility = r.has("visibility");
        if (has_visibility) {
            const std::string version = vdb_detail::string_meta(*probes, "visibility_format");
            if (version != kVisibilityFormat)
                throw InputError(path + ": grid \"probes\": metadata visibility_format is \"" + version + "\", expected \"" +
                                 kVisibilityFormat + "\"");
            r.require("visibility", "float", static_cast<openvdb::Index>(kVisibilityFloats));
        }
        const std::size_t n = static_cast<std::size_t>(openvdb::points::pointCount(probes->tree()));
        s.positions.resize(n);
        s.coefficients.resize(n * stride);
        std::vector<std::int32_t> pinned(n, 0), source(n, 0), valid(n, 1);
        if (has_noise) s.noise.resize(n);
        if (has_visibility) s.visibility.resize(n * kVisibilityFloats);
        r.for_each(n, [&](std::size_t i, const openvdb::points::PointDataTree::LeafNodeType& leaf, openvdb::Index offset) {
            openvdb::points::AttributeHandle<openvdb::Vec3f> pos(leaf.constAttributeArray("position"));
            openvdb::points::AttributeHandle<float> coeff(leaf.constAttributeArray("coefficients"));
            openvdb::points::AttributeHandle<std::int32_t> pin(leaf.constAttributeArray("pinned"));
            const openvdb::Vec3f p = pos.get(offset);
            s.positions[i] = {p.x(), p.y(), p.z()};
            for (openvdb::Index k = 0; k < stride; ++k) s.coefficients[i * stride + k] = coeff.get(offset, k);
            pinned[i] = pin.get(offset);
            if (has_source) source[i] = openvdb::points::AttributeHandle<std::int32_t>(leaf.constAttributeArray("source_index")).get(offset);
            valid[i] = openvdb::points::AttributeHandle<std::int32_t>(leaf.constAttributeArray("valid")).get(offset);
            if (has_noise) s.noise[i] = openvdb::points::AttributeHandle<float>(leaf.constAttributeArray("noise")).get(offset);
            if (has_visibility) {
                openvdb::points::AttributeHandle<float> v(leaf.constAttributeArray("visibility"));
                for (openvdb::Index k = 0; k < kVisibilityFloats; ++k) s.visibility[i * kVisibilityFloats + k] = v.get(offset, k);
            }
        });
        for (std::uint32_t i = 0; i < n; ++i)
            if (!valid[i]) s.invalid.push_back(i);
        for (std::uint32_t i = 0; i < n; ++i)
            if (pinned[i]) s.pinned.push_back(i);
        if (has_source) s.source_indices.assign(source.begin(), source.end());
    }
    if (const auto eps = find("evaluation_points")) {
        vdb_detail::Reader r{path, "evaluation_points", eps.get()};
        r.require("index", "int32", 1);
        r.require("position", "vec3s", 1);
        const bool has_reference = r.has("reference");
        if (has_reference) r.require("reference", "float", stride);
        const std::size_t m = static_cast<std::size_t>(openvdb::points::pointCount(eps->tree()));
        s.evaluation_points.resize(m);
        if (has_reference) s.reference.resize(m * stride);
        r.for_each(m, [&](std::size_t i, const openvdb::points::PointDataTree::LeafNodeType& leaf, openvdb::Index offset) {
            const openvdb::Vec3f p = openvdb::points::AttributeHandle<openvdb::Vec3f>(leaf.constAttributeArray("position")).get(offset);
            s.evaluation_points[i] = {p.x(), p.y(), p.z()};
            if (has_reference) {
                openvdb::points::AttributeHandle<float> ref(leaf.constAttributeArray("reference"));
                for (openvdb::Index k = 0; k < stride; ++k) s.reference[i * stride + k] = ref.get(offset, k);
            }
        });
    }
    if (extras) {
        const std::size_t n = s.positions.size();
        const vdb_detail::Reader r{path, "probes", probes.get()};
        if (!extras->metadata_key.empty()) {
            if (!probes->getMetadata<openvdb::StringMetadata>(extras->metadata_key))
                throw InputError(path + ": grid \"probes\": no metadata \"" + extras->metadata_key +
                                 "\" (not a file that probeplace bake wrote)");
            extras->metadata = string_meta(*probes, extras->metadata_key);
        }
        for (auto& f : extras->probe_floats) f.second = point_values<float>(r, f.first, "float", n);
        for (auto& f : extras->probe_ints) f.second = point_values<std::int32_t>(r, f.first, "int32", n);
        if (const auto held = find("validation_points")) {
            const vdb_detail::Reader h{path, "validation_points", held.get()};
            h.require("index", "int32", 1);
            h.require("position", "vec3s", 1);
            const std::size_t m = static_cast<std::size_t>(openvdb::points::pointCount(held->tree()));
            const bool has_reference = h.has("reference"), has_source = h.has("source_index");
            if (has_reference) h.require("reference", "float", stride);
            extras->held_out.resize(m);
            if (has_reference) extras->held_out_reference.resize(m * stride);
            h.for_each(m, [&](std::size_t i, const openvdb::points::PointDataTree::LeafNodeType& leaf, openvdb::Index offset) {
                const openvdb::Vec3f p = openvdb::points::AttributeHandle<openvdb::Vec3f>(leaf.constAttributeArray("position")).get(offset);
                extras->held_out[i] = {p.x(), p.y(), p.z()};
                if (has_reference) {
                    openvdb::points::AttributeHandle<float> ref(leaf.constAttributeArray("reference"));
                    for (openvdb::Index k = 0; k < stride; ++k) extras->held_out_reference[i * stride + k] = ref.get(offset, k);
                }
            });
            if (has_source) extras->held_out_source = point_values<std::int32_t>(h, "source_index", "int32", m);
        }
    }
    return s;
}
}  // namespace vdb_detail

}  // namespace probeplace

#endif  // PROBEPLACE_VDB_DEFINITIONS
