/// @file
/// @brief The Setup stage on OpenVDB grids: the scene's unsigned distance field, probe culling and
/// offset against it, mask volumes, the evaluation-point occupancy (free space, walkable band,
/// mask file, boxes) and EP scatter with OpenVDB's uniform point scatterer.
///
/// The distance field is unsigned (openvdb::tools::meshToUnsignedDistanceField) because scenes are
/// often open (the Cornell box's front); inside/outside is the baker's back-face validity.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <openvdb/openvdb.h>

#include "probeplace/core/error.hpp"
#include "probeplace/core/placement.hpp"
#include "probeplace/scene/scene.hpp"
#include "probeplace/vdb/compiled.hpp"
#include "probeplace/vdb/probe_field.hpp"

namespace probeplace {

/// The scene's unsigned distance within a narrow band; beyond it, distance() returns the band.
class DistanceField {
public:
    DistanceField() = default;
    DistanceField(openvdb::FloatGrid::Ptr grid, double voxel_size, double band)
        : grid_(std::move(grid)), voxel_(voxel_size), band_(band) {}

    double voxel_size() const { return voxel_; }
    double band() const { return band_; }
    const openvdb::FloatGrid::Ptr& grid() const { return grid_; }

    /// Trilinear distance at p (world units), capped at band().
    double distance(const glm::dvec3& p) const { return std::min(band_, corners(p, nullptr)); }

    /// A guaranteed lower bound on the true distance from p to the triangles: each surrounding
    /// voxel value is exact at its centre v and the distance is 1-Lipschitz, so d(p) >= d(v) - |p - v|;
    /// the bound is the best of the 8 (corners beyond the band contribute band - |p - v|).
    double lower_bound(const glm::dvec3& p) const {
        const openvdb::Vec3d q = grid_->transform().worldToIndex(openvdb::Vec3d(p.x, p.y, p.z));
        const openvdb::Coord base(static_cast<int>(std::floor(q.x())), static_cast<int>(std::floor(q.y())),
                                  static_cast<int>(std::floor(q.z())));
        auto accessor = grid_->getConstAccessor();
        double best = -band_;
        for (int c = 0; c < 8; ++c) {
            const openvdb::Coord v = base.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1);
            const openvdb::Vec3d w = grid_->transform().indexToWorld(v);
            const double gap = std::sqrt((w.x() - p.x) * (w.x() - p.x) + (w.y() - p.y) * (w.y() - p.y) +
                                         (w.z() - p.z) * (w.z() - p.z));
            best = std::max(best, std::min(band_, double(accessor.getValue(v))) - gap);
        }
        return best;
    }

    /// Central-difference gradient of distance() (points away from the nearest surface).
    glm::dvec3 gradient(const glm::dvec3& p) const {
        glm::dvec3 g;
        for (int a = 0; a < 3; ++a) {
            glm::dvec3 e(0.0);
            e[a] = 0.5 * voxel_;
            g[a] = (distance(p + e) - distance(p - e)) / voxel_;
        }
        return g;
    }

private:
    double corners(const glm::dvec3& p, double* smallest) const {
        const openvdb::Vec3d q = grid_->transform().worldToIndex(openvdb::Vec3d(p.x, p.y, p.z));
        const openvdb::Coord base(static_cast<int>(std::floor(q.x())), static_cast<int>(std::floor(q.y())),
                                  static_cast<int>(std::floor(q.z())));
        const double fx = q.x() - base.x(), fy = q.y() - base.y(), fz = q.z() - base.z();
        auto accessor = grid_->getConstAccessor();
        double value = 0.0, low = band_;
        for (int c = 0; c < 8; ++c) {
            const openvdb::Coord v = base.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1);
            const double d = std::min(band_, double(accessor.getValue(v)));
            low = std::min(low, d);
            value += d * ((c & 1) ? fx : 1.0 - fx) * ((c & 2) ? fy : 1.0 - fy) * ((c & 4) ? fz : 1.0 - fz);
        }
        if (smallest) *smallest = low;
        return value;
    }

    openvdb::FloatGrid::Ptr grid_;
    double voxel_ = 1.0;
    double band_ = 1.0;
};

/// Why probes were dropped or moved (the placement report).
struct CullReport {
    std::size_t input = 0;
    std::size_t kept = 0;
    std::size_t moved = 0;                 ///< pushed away from a surface and kept
    std::size_t dropped_near_surface = 0;  ///< closer than the minimum distance (and not movable)
    std::size_t dropped_outside_mask = 0;
    std::vector<std::uint32_t> kept_indices;  ///< index of each kept probe in the input
};

/// Where evaluation points go.
struct OccupancySettings {
    enum class Source { free_space, walkable, mask_file, boxes };
    Source source = Source::free_space;
    double voxel_size = 0.1;
    double clearance = 0.05;      ///< free space: at least this far from geometry
    double band_min = 0.0;        ///< walkable: height band above upward-facing surfaces
    double band_max = 2.0;
    double up_cosine = 0.7;       ///< walkable: a triangle faces up when n.y / |n| >= this (45 degrees)
    std::string mask_file;        ///< mask_file source
    std::vector<Box> boxes;       ///< boxes source
};

/// The unsigned distance field of the scene's triangles at `voxel_size`, exact at voxel centres
/// within `band` world units of a triangle. InputError for a non-positive voxel size or band.
PROBEPLACE_VDB_INLINE DistanceField scene_distance_field(const Scene& scene, double voxel_size, double band);

/// Keeps the probes at least `min_distance` from every triangle, judged by the field's guaranteed
/// lower bound (so every kept probe truly is that far). With `move`, a probe that is too close is
/// first pushed along the field's gradient (up to 8 steps); it is kept if it then passes and is
/// still inside `volumes` (when given).
PROBEPLACE_VDB_INLINE std::vector<glm::vec3> cull_probes(const std::vector<glm::vec3>& probes, const DistanceField& field,
                                                         double min_distance, bool move, CullReport& report,
                                                         const std::vector<PlacementBox>* volumes = nullptr);

/// The volumes that overlap `bounds`, clipped to them (probes far outside the geometry light
/// nothing, and an unclipped huge volume would ask for a huge grid); the others, and every
/// clipped one, are reported in `warnings` (a volume outside the scene gives a warning and no
/// points, not an error).
PROBEPLACE_VDB_INLINE std::vector<PlacementBox> volumes_in_scene(const std::vector<Box>& volumes, const Box& bounds,
                                                                 std::vector<std::string>& warnings);

/// The first BoolGrid or MaskGrid in a .vdb file, as a MaskGrid. FileError naming the file when it
/// cannot be read or holds no such grid.
PROBEPLACE_VDB_INLINE openvdb::MaskGrid::Ptr read_mask_grid(const std::string& path);

/// The points whose voxel is active in `mask`.
PROBEPLACE_VDB_INLINE std::vector<glm::vec3> inside_mask(const std::vector<glm::vec3>& points, const openvdb::MaskGrid& mask,
                                                         CullReport* report = nullptr);

/// The EP occupancy as a MaskGrid at settings.voxel_size, restricted to `volumes` (except for the
/// mask-file source, which is taken as given). InputError for bad settings; FileError for the mask.
PROBEPLACE_VDB_INLINE openvdb::MaskGrid::Ptr evaluation_occupancy(const Scene& scene, const DistanceField& field,
                                                                  const std::vector<PlacementBox>& volumes,
                                                                  const OccupancySettings& settings);

/// `count` points uniformly distributed over the active voxels of `mask`, with OpenVDB's
/// UniformPointScatter and a std::mt19937 seeded with `seed` (same seed, same points).
/// An empty mask gives no points (callers warn).
PROBEPLACE_VDB_INLINE std::vector<glm::vec3> scatter_points(const openvdb::MaskGrid& mask, std::size_t count, std::uint64_t seed);

}  // namespace probeplace

#if PROBEPLACE_VDB_DEFINITIONS
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/PointScatter.h>

namespace probeplace {

PROBEPLACE_VDB_INLINE DistanceField scene_distance_field(const Scene& scene, double voxel_size, double band) {
    if (!(voxel_size > 0.0)) throw InputError("distance field: voxel size must be positive, got " + std::to_string(voxel_size));
    if (!(band > 0.0)) throw InputError("distance field: band must be positive, got " + std::to_string(band));
    openvdb::initialize();
    const auto transform = openvdb::math::Transform::createLinearTransform(voxel_size);
    std::vector<openvdb::Vec3s> points;
    points.reserve(scene.vertices.size());
    for (const auto& v : scene.vertices) points.emplace_back(v.x, v.y, v.z);
    std::vector<openvdb::Vec3I> triangles;
    triangles.reserve(scene.triangles.size());
    for (const auto& t : scene.triangles) triangles.emplace_back(t.x, t.y, t.z);
    const std::vector<openvdb::Vec4I> quads;
    const float band_voxels = static_cast<float>(std::ceil(band / voxel_size) + 2.0);
    openvdb::FloatGrid::Ptr grid;
    if (triangles.empty()) {
        grid = openvdb::FloatGrid::create(static_cast<float>(band));
        grid->setTransform(transform);
    } else {
        grid = openvdb::tools::meshToUnsignedDistanceField<openvdb::FloatGrid>(*transform, points, triangles, quads,
                                                                                 band_voxels);
    }
    grid->setName("distance");
    return DistanceField(grid, voxel_size, band);
}

PROBEPLACE_VDB_INLINE std::vector<glm::vec3> cull_probes(const std::vector<glm::vec3>& probes, const DistanceField& field,
                                                         double min_distance, bool move, CullReport& report,
                                                         const std::vector<PlacementBox>* volumes) {
    if (!(min_distance >= 0.0)) throw InputError("culling: minimum distance must not be negative");
    if (min_distance + 2.0 * field.voxel_size() * std::sqrt(3.0) > field.band())
        throw InputError("culling: the distance field's band (" + std::to_string(field.band()) +
                         ") must exceed the minimum distance plus two voxel diagonals");
    const auto inside = [&](const glm::dvec3& p) {
        if (!volumes) return true;
        for (const auto& b : *volumes)
            if (p.x >= b.min.x && p.y >= b.min.y && p.z >= b.min.z && p.x <= b.max.x && p.y <= b.max.y && p.z <= b.max.z)
                return true;
        return false;
    };
    report.input += probes.size();
    std::vector<glm::vec3> out;
    for (std::size_t i = 0; i < probes.size(); ++i) {
        glm::dvec3 p(probes[i]);
        bool ok = field.lower_bound(p) >= min_distance;
        bool moved = false;
        for (int step = 0; move && !ok && step < 8; ++step) {
            const glm::dvec3 g = field.gradient(p);
            const double length = glm::length(g);
            if (!(length > 1e-6)) break;
            p += g / length * (min_distance + 2.0 * field.voxel_size() * std::sqrt(3.0) - field.distance(p));
            moved = true;
            ok = field.lower_bound(p) >= min_distance && inside(p);
        }
        if (!ok) {
            ++report.dropped_near_surface;
            continue;
        }
        report.moved += moved ? 1 : 0;
        report.kept_indices.push_back(static_cast<std::uint32_t>(i));
        out.emplace_back(p);
    }
    report.kept += out.size();
    return out;
}

PROBEPLACE_VDB_INLINE std::vector<PlacementBox> volumes_in_scene(const std::vector<Box>& volumes, const Box& bounds,
                                                                 std::vector<std::string>& warnings) {
    std::vector<PlacementBox> out;
    for (std::size_t i = 0; i < volumes.size(); ++i) {
        const Box& v = volumes[i];
        const bool overlaps = !bounds.empty() && v.min.x <= bounds.max.x && v.min.y <= bounds.max.y &&
                              v.min.z <= bounds.max.z && v.max.x >= bounds.min.x && v.max.y >= bounds.min.y &&
                              v.max.z >= bounds.min.z;
        if (bounds.empty()) {
            out.push_back({v.min, v.max});
        } else if (overlaps) {
            const PlacementBox clipped{glm::max(v.min, bounds.min), glm::min(v.max, bounds.max)};
            if (clipped.min != v.min || clipped.max != v.max)
                warnings.push_back("volume " + std::to_string(i) + " extends past the scene bounds; it is clipped to them");
            out.push_back(clipped);
        } else
            warnings.push_back("volume " + std::to_string(i) + " lies outside the scene bounds; it is ignored");
    }
    return out;
}

PROBEPLACE_VDB_INLINE openvdb::MaskGrid::Ptr read_mask_grid(const std::string& path) {
    const openvdb::GridPtrVecPtr grids = vdb_detail::read_grids(path, /*checked=*/false);
    std::string found;
    for (const auto& g : *grids) {
        if (auto mask = openvdb::gridPtrCast<openvdb::MaskGrid>(g)) return mask;
        if (auto b = openvdb::gridPtrCast<openvdb::BoolGrid>(g)) {
            auto mask = openvdb::MaskGrid::create();
            mask->setTransform(b->transform().copy());
            mask->topologyUnion(*b);
            return mask;
        }
        found += (found.empty() ? "" : ", ") + g->getName() + " (" + g->valueType() + ")";
    }
    throw FileError(path + ": no mask grid (a BoolGrid or MaskGrid) in the file; it holds " +
                    (found.empty() ? std::string("no grids") : found));
}

PROBEPLACE_VDB_INLINE std::vector<glm::vec3> inside_mask(const std::vector<glm::vec3>& points, const openvdb::MaskGrid& mask,
                                                         CullReport* report) {
    std::vector<glm::vec3> out;
    auto accessor = mask.getConstAccessor();
    for (const auto& p : points) {
        const openvdb::Coord c = mask.transform().worldToIndexCellCentered(openvdb::Vec3d(p.x, p.y, p.z));
        if (accessor.isValueOn(c))
            out.push_back(p);
        else if (report)
            ++report->dropped_outside_mask;
    }
    return out;
}

PROBEPLACE_VDB_INLINE openvdb::MaskGrid::Ptr evaluation_occupancy(const Scene& scene, const DistanceField& field,
                                                                  const std::vector<PlacementBox>& volumes,
                                                                  const OccupancySettings& settings) {
    openvdb::initialize();
    using Source = OccupancySettings::Source;
    if (settings.source == Source::mask_file) return read_mask_grid(settings.mask_file);
    const double h = settings.voxel_size;
    if (!(h > 0.0)) throw InputError("occupancy: voxel size must be positive, got " + std::to_string(h));
    auto mask = openvdb::MaskGrid::create();
    mask->setTransform(openvdb::math::Transform::createLinearTransform(h));
    mask->setName("evaluation_occupancy");
    auto accessor = mask->getAccessor();
    const auto in_volumes = [&](const glm::dvec3& p) {
        for (const auto& b : volumes)
            if (p.x >= b.min.x && p.y >= b.min.y && p.z >= b.min.z && p.x <= b.max.x && p.y <= b.max.y && p.z <= b.max.z)
                return true;
        return false;
    };
    const auto voxel_centre = [&](const openvdb::Coord& c) { return glm::dvec3(c.x() * h, c.y() * h, c.z() * h); };
    const auto for_each_voxel = [&](const PlacementBox& b, auto&& visit) {
        const openvdb::Coord lo = mask->transform().worldToIndexCellCentered(openvdb::Vec3d(b.min.x, b.min.y, b.min.z));
        const openvdb::Coord hi = mask->transform().worldToIndexCellCentered(openvdb::Vec3d(b.max.x, b.max.y, b.max.z));
        for (int i = lo.x(); i <= hi.x(); ++i)
            for (int j = lo.y(); j <= hi.y(); ++j)
                for (int k = lo.z(); k <= hi.z(); ++k) visit(openvdb::Coord(i, j, k));
    };
    if (settings.source == Source::boxes) {
        if (settings.boxes.empty()) throw InputError("occupancy: the boxes source needs at least one box");
        for (const auto& b : settings.boxes)
            for_each_voxel({b.min, b.max}, [&](const openvdb::Coord& c) {
                const glm::dvec3 p = voxel_centre(c);
                if (b.contains(glm::vec3(p)) && in_volumes(p)) accessor.setValueOn(c);
            });
        return mask;
    }
    if (settings.clearance + h * std::sqrt(3.0) > field.band())
        throw InputError("occupancy: the clearance must be below the distance field's band minus a voxel diagonal");
    if (settings.source == Source::free_space) {
        for (const auto& b : volumes)
            for_each_voxel(b, [&](const openvdb::Coord& c) {
                const glm::dvec3 p = voxel_centre(c);
                if (in_volumes(p) && field.distance(p) >= settings.clearance) accessor.setValueOn(c);
            });
        return mask;
    }
    // Walkable: for each voxel column whose centre lies over an upward-facing triangle (in the xz
    // projection), the voxels from band_min to band_max above the triangle's surface there, skipping
    // voxels closer than the clearance and stopping where the column meets a surface (distance under
    // half a voxel: a ceiling or an overhang).
    if (!(settings.band_min >= 0.0 && settings.band_max > settings.band_min))
        throw InputError("occupancy: the walkable band needs 0 <= band_min < band_max");
    for (std::size_t t = 0; t < scene.triangles.size(); ++t) {
        const glm::dvec3 n(scene.normal(t));
        const double length = glm::length(n);
        if (!(length > 0.0) || n.y / length < settings.up_cosine) continue;
        const glm::dvec3 a(scene.vertices[scene.triangles[t][0]]), b(scene.vertices[scene.triangles[t][1]]),
            c(scene.vertices[scene.triangles[t][2]]);
        const double area2 = (b.x - a.x) * (c.z - a.z) - (c.x - a.x) * (b.z - a.z);  // signed, xz projection
        if (area2 == 0.0) continue;
        const int x0 = static_cast<int>(std::ceil(std::min({a.x, b.x, c.x}) / h - 0.5));
        const int x1 = static_cast<int>(std::floor(std::max({a.x, b.x, c.x}) / h + 0.5));
        const int z0 = static_cast<int>(std::ceil(std::min({a.z, b.z, c.z}) / h - 0.5));
        const int z1 = static_cast<int>(std::floor(std::max({a.z, b.z, c.z}) / h + 0.5));
        for (int i = x0; i <= x1; ++i)
            for (int k = z0; k <= z1; ++k) {
                const double x = i * h, z = k * h;
                const double wb = ((x - a.x) * (c.z - a.z) - (c.x - a.x) * (z - a.z)) / area2;
                const double wc = ((b.x - a.x) * (z - a.z) - (x - a.x) * (b.z - a.z)) / area2;
                if (wb < 0.0 || wc < 0.0 || wb + wc > 1.0) continue;
                const double surface = a.y + wb * (b.y - a.y) + wc * (c.y - a.y);
                const int j0 = static_cast<int>(std::ceil((surface + settings.band_min) / h));
                const int j1 = static_cast<int>(std::floor((surface + settings.band_max) / h));
                for (int j = std::max(j0, static_cast<int>(std::floor(surface / h)) + 1); j <= j1; ++j) {
                    const glm::dvec3 p(x, j * h, z);
                    const double d = field.distance(p);
                    if (d < 0.5 * h && p.y - surface > h) break;
                    if (d < settings.clearance || !in_volumes(p)) continue;
                    accessor.setValueOn(openvdb::Coord(i, j, k));
                }
            }
    }
    return mask;
}

PROBEPLACE_VDB_INLINE std::vector<glm::vec3> scatter_points(const openvdb::MaskGrid& mask, std::size_t count, std::uint64_t seed) {
    struct Sink {
        std::vector<glm::vec3>* out;
        void add(const openvdb::Vec3R& p) { out->emplace_back(float(p.x()), float(p.y()), float(p.z())); }
    };
    std::vector<glm::vec3> out;
    if (count == 0 || mask.activeVoxelCount() == 0) return out;
    out.reserve(count);
    Sink sink{&out};
    std::mt19937 random(static_cast<std::mt19937::result_type>(seed ^ (seed >> 32)));
    openvdb::tools::UniformPointScatter<Sink, std::mt19937> scatter(sink, openvdb::Index64(count), random);
    scatter(mask);
    return out;
}

}  // namespace probeplace

#endif  // PROBEPLACE_VDB_DEFINITIONS
