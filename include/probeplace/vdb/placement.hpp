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
#include <sstream>
#include <string>
#include <tuple>
#include <unordered_map>
#include <vector>

#include <glm/geometric.hpp>
#include <openvdb/openvdb.h>

#include "probeplace/core/budget.hpp"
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

/// Whether points lie at least `min_distance` from every triangle: the field's guaranteed lower
/// bound accepts most at once; where it cannot decide (within about a voxel diagonal of the
/// threshold) the exact query does when given, so the answer is the exact distance's and does not
/// depend on where a point sits in the field's voxel lattice. Without `exact`, points the bound
/// cannot accept are refused (a conservative answer).
class Clearance {
public:
    Clearance(const DistanceField& field, double min_distance, const NearestSurfaceQuery* exact)
        : field_(&field), min_(min_distance), exact_(exact),
          // The field stores floats: its bound is trusted only with a margin above float rounding.
          slack_(1e-5 * field.band() + 1e-4 * field.voxel_size()) {}
    /// The test; `nearest` (may be null) gets the nearest surface point when the exact query ran.
    bool operator()(const glm::dvec3& p, NearestSurface* nearest = nullptr) const {
        if (field_->lower_bound(p) >= min_ + slack_) return true;
        if (!exact_) return false;
        const NearestSurface found = (*exact_)(p, field_->band());
        if (nearest) *nearest = found;
        return found.distance >= min_;
    }
    double slack() const { return slack_; }
    bool exact() const { return exact_ != nullptr; }

private:
    const DistanceField* field_;
    double min_;
    const NearestSurfaceQuery* exact_;
    double slack_;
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
/// With `region`, the field is built only from the triangles' parts inside the region's boxes
/// grown by the band (and two voxels): exact everywhere inside the boxes, and bounded in size by
/// them rather than by the whole scene (a level with a far-off terrain costs what the probe
/// volumes cover). Outside the boxes it may read "far" where a surface is near.
PROBEPLACE_VDB_INLINE DistanceField scene_distance_field(const Scene& scene, double voxel_size, double band,
                                                         const std::vector<PlacementBox>* region = nullptr);

/// The active voxels scene_distance_field will make (about: the clipped surface area times the
/// band's thickness, at most the grown region's voxels), for the resource guard
/// (core/budget.hpp: estimate::distance_field_bytes).
PROBEPLACE_VDB_INLINE double distance_field_voxels(const Scene& scene, double voxel_size, double band,
                                                   const std::vector<PlacementBox>* region = nullptr);

/// Keeps the probes at least `min_distance` from every triangle. The field's guaranteed lower
/// bound accepts most probes at once; where it cannot decide (within about a voxel diagonal of
/// the threshold) `exact` (the scene's exact nearest-surface query, bake/embree_scene.hpp) does,
/// so the decision is the exact distance's and does not depend on where a probe sits in the
/// field's voxel lattice: a translated or mirrored scene keeps the translated or mirrored probes.
/// Without `exact` the lower bound decides alone (every kept probe is far enough, but a probe
/// within a voxel diagonal of the threshold may be dropped depending on the lattice).
/// With `move`, a probe that is too close is first pushed away from its nearest surface point
/// (by the exact query, else along the field's gradient; up to 8 steps) to just past the
/// distance; it is kept if it then passes and is still inside `volumes` (when given).
PROBEPLACE_VDB_INLINE std::vector<glm::vec3> cull_probes(const std::vector<glm::vec3>& probes, const DistanceField& field,
                                                         double min_distance, bool move, CullReport& report,
                                                         const std::vector<PlacementBox>* volumes = nullptr,
                                                         const NearestSurfaceQuery* exact = nullptr);

/// What surface_layer made.
struct SurfaceLayerReport {
    std::size_t samples = 0;        ///< lattice points whose foot lies on a triangle
    std::size_t candidates = 0;     ///< one per lattice cell and facing, inside the volumes
    std::size_t too_close = 0;      ///< offset points nearer another surface than the clearance
    std::size_t near_dense = 0;     ///< dropped: within a quarter of the spacing of a dense probe
    std::size_t near_layer = 0;     ///< dropped: within an eighth of it of a layer point kept before
};

/// A layer of probe candidates in front of every surface, on both faces. The lattice of
/// `spacing` is the grid of volumes[0] (place_grid's points); each lattice point within
/// distance + spacing of a triangle's plane whose foot on the plane lies in the triangle gives the
/// foot offset by `distance` along the normal and against it; in each lattice cell the offset point
/// nearest the cell's centre is kept for each facing (the offset direction's dominant axis and
/// sign, and whether it leaves the triangle's front or its back: the two faces of a thin wall are
/// two facings, and a point behind a face, inside closed geometry, never hides one in front of
/// another). So on a wall aligned with the grid the
/// layer repeats the grid's rows at `distance` from it, and the hull faces of the grid hold layer
/// probes too. Points outside the box each volume's grid spans (the grid's outer rows: the layer
/// never moves the dense set's hull), within spacing/4 of a `dense` probe or within spacing/8 of
/// a layer point kept before them (in the output's order, which puts the front offsets first) are
/// left out, and so
/// are offset points that fail `clear` (the surface distance: those inside thin geometry, in
/// corners and behind closed walls), before the choice in each cell, so that a bad point never
/// hides a good one. The bake's validity test drops the rest inside geometry. Tetrahedra of a
/// dense set with this layer cross a wall only in the slab between the layers on its two faces:
/// the light of one side leaks no further than that. Deterministic and independent of the
/// triangles' order: the output is sorted by cell and facing, ties broken by position.
/// InputError for a bad spacing or distance.
PROBEPLACE_VDB_INLINE std::vector<glm::vec3> surface_layer(const Scene& scene, const std::vector<PlacementBox>& volumes,
                                                           double spacing, double distance, const Clearance& clear,
                                                           const std::vector<glm::vec3>& dense,
                                                           SurfaceLayerReport* report = nullptr);

/// The lattice points surface_layer visits (its cost, for the resource guard): those in each
/// triangle's bounds grown by the spacing.
PROBEPLACE_VDB_INLINE double surface_layer_samples(const Scene& scene, double spacing);

/// The volumes that overlap `bounds`, clipped to them (probes far outside the geometry light
/// nothing, and an unclipped huge volume would ask for a huge grid); the others, and every
/// clipped one, are reported in `warnings` (a volume outside the scene gives a warning and no
/// points, not an error).
PROBEPLACE_VDB_INLINE std::vector<PlacementBox> volumes_in_scene(const std::vector<Box>& volumes, const Box& bounds,
                                                                 std::vector<std::string>& warnings);

/// The first BoolGrid or MaskGrid in a .vdb file, as a MaskGrid. FileError naming the file when it
/// cannot be read or holds no such grid.
PROBEPLACE_VDB_INLINE openvdb::MaskGrid::Ptr read_mask_grid(const std::string& path, const DecodeLimits& limits = {});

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

/// Active voxels per stratum of scatter_stratified: a leaf node's worth, in tree order.
constexpr std::size_t kStratumVoxels = 512;

/// `count` points stratified over the active voxels of `mask`. The voxels, in tree order (leaf by
/// leaf, so spatially coherent), form strata of kStratumVoxels; stratum j gets its share of the
/// count by systematic sampling (floor(c_j r + u) - floor(c_{j-1} r + u) with c_j the voxels up
/// to its end, r = count / voxels and one random offset u), so every stratum holds within one
/// point of its expected count. Inside a stratum each voxel gets floor(m / s) points and the
/// remainder goes to distinct voxels drawn at random; each point lies uniformly in its voxel.
/// So every voxel holds a point once count >= voxels (a uniform scatter leaves a third of them
/// empty at one point per voxel), and below that no leaf-sized region is left out or crowded.
/// Random, not regular, inside a stratum: a regular pick would alias with probe grids.
/// Exactly `count` points (none for an empty mask); the same seed gives the same points.
PROBEPLACE_VDB_INLINE std::vector<glm::vec3> scatter_stratified(const openvdb::MaskGrid& mask, std::size_t count,
                                                               std::uint64_t seed);

}  // namespace probeplace

#if PROBEPLACE_VDB_DEFINITIONS
#include <openvdb/io/Stream.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/PointScatter.h>

namespace probeplace {

namespace vdb_detail {
/// The triangles (or their parts) inside the boxes grown by `margin`: a triangle inside a grown
/// box is kept whole, one that crosses it is clipped to it (Sutherland-Hodgman against its six
/// planes) and fan-triangulated. Every point of a triangle that lies in a grown box lies on a
/// kept piece, so distances shorter than `margin` from points inside a box are unchanged.
struct ClippedMesh {
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> triangles;
    double area = 0.0;

    /// Length of the edges that only one triangle uses (the surface's open boundary and the
    /// cuts of the clipping), for the field's size: the band around a surface is a slab of
    /// 2 x band over its area plus half-cylinders along its boundary.
    double boundary_length() const {
        std::unordered_map<std::uint64_t, int> uses;
        uses.reserve(triangles.size() * 3);
        for (const auto& t : triangles)
            for (int k = 0; k < 3; ++k) {
                const std::uint64_t a = t[k], b = t[(k + 1) % 3];
                ++uses[std::min(a, b) << 32 | std::max(a, b)];
            }
        double length = 0.0;
        for (const auto& [key, n] : uses)
            if (n == 1) length += (points[key >> 32] - points[key & 0xffffffffu]).length();
        return length;
    }
};
inline ClippedMesh clip_to_region(const Scene& scene, const std::vector<PlacementBox>* region, double margin) {
    ClippedMesh out;
    const auto area_of = [](const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
        return 0.5 * glm::length(glm::cross(b - a, c - a));
    };
    if (!region) {
        out.points.reserve(scene.vertices.size());
        for (const auto& v : scene.vertices) out.points.emplace_back(v.x, v.y, v.z);
        out.triangles.reserve(scene.triangles.size());
        for (const auto& t : scene.triangles) {
            out.triangles.emplace_back(t.x, t.y, t.z);
            out.area += area_of(scene.vertices[t.x], scene.vertices[t.y], scene.vertices[t.z]);
        }
        return out;
    }
    std::vector<std::uint32_t> index(scene.vertices.size(), UINT32_MAX);  // kept whole: shared vertices
    std::vector<glm::dvec3> polygon, next;
    for (const auto& t : scene.triangles) {
        const glm::dvec3 v[3] = {scene.vertices[t.x], scene.vertices[t.y], scene.vertices[t.z]};
        const glm::dvec3 lo = glm::min(v[0], glm::min(v[1], v[2])), hi = glm::max(v[0], glm::max(v[1], v[2]));
        for (const auto& b : *region) {
            const glm::dvec3 blo = glm::dvec3(b.min) - margin, bhi = glm::dvec3(b.max) + margin;
            if (lo.x > bhi.x || lo.y > bhi.y || lo.z > bhi.z || hi.x < blo.x || hi.y < blo.y || hi.z < blo.z) continue;
            if (lo.x >= blo.x && lo.y >= blo.y && lo.z >= blo.z && hi.x <= bhi.x && hi.y <= bhi.y && hi.z <= bhi.z) {
                std::uint32_t ids[3];
                for (int k = 0; k < 3; ++k) {
                    const std::uint32_t vi = t[k];
                    if (index[vi] == UINT32_MAX) {
                        index[vi] = static_cast<std::uint32_t>(out.points.size());
                        out.points.emplace_back(scene.vertices[vi].x, scene.vertices[vi].y, scene.vertices[vi].z);
                    }
                    ids[k] = index[vi];
                }
                out.triangles.emplace_back(ids[0], ids[1], ids[2]);
                out.area += area_of(v[0], v[1], v[2]);
                break;  // whole inside one box: the other boxes add nothing
            }
            polygon.assign(v, v + 3);
            for (int axis = 0; axis < 3 && !polygon.empty(); ++axis)
                for (int side = 0; side < 2 && !polygon.empty(); ++side) {
                    const double plane = side == 0 ? blo[axis] : bhi[axis];
                    const auto inside = [&](const glm::dvec3& p) { return side == 0 ? p[axis] >= plane : p[axis] <= plane; };
                    next.clear();
                    for (std::size_t i = 0; i < polygon.size(); ++i) {
                        const glm::dvec3& p = polygon[i];
                        const glm::dvec3& q = polygon[(i + 1) % polygon.size()];
                        if (inside(p)) next.push_back(p);
                        if (inside(p) != inside(q)) {
                            const double s = (plane - p[axis]) / (q[axis] - p[axis]);
                            glm::dvec3 x = p + s * (q - p);
                            x[axis] = plane;
                            next.push_back(x);
                        }
                    }
                    polygon.swap(next);
                }
            if (polygon.size() < 3) continue;
            const std::uint32_t first = static_cast<std::uint32_t>(out.points.size());
            for (const auto& p : polygon) out.points.emplace_back(float(p.x), float(p.y), float(p.z));
            for (std::uint32_t k = 1; k + 1 < polygon.size(); ++k) {
                out.triangles.emplace_back(first, first + k, first + k + 1);
                out.area += area_of(polygon[0], polygon[k], polygon[k + 1]);
            }
        }
    }
    return out;
}

inline double region_margin(double voxel_size, double band) { return band + 2.0 * voxel_size; }

/// The band the field is built with: no point of the region is farther from a surface than the
/// diagonal of the box around the region and the surfaces, so a larger band
/// (--surface-distance 1e9) would only make OpenVDB grow the narrow band into empty space.
inline double band_reach(const ClippedMesh& mesh, const std::vector<PlacementBox>* region, double band, double voxel_size) {
    if (!region || mesh.points.empty()) return band;
    glm::dvec3 lo(mesh.points[0].x(), mesh.points[0].y(), mesh.points[0].z()), hi = lo;
    for (const auto& p : mesh.points) {
        lo = glm::min(lo, glm::dvec3(p.x(), p.y(), p.z()));
        hi = glm::max(hi, glm::dvec3(p.x(), p.y(), p.z()));
    }
    for (const auto& b : *region) {
        lo = glm::min(lo, glm::dvec3(b.min));
        hi = glm::max(hi, glm::dvec3(b.max));
    }
    return std::min(band, glm::length(hi - lo) + voxel_size);
}
}  // namespace vdb_detail

PROBEPLACE_VDB_INLINE double distance_field_voxels(const Scene& scene, double voxel_size, double band,
                                                   const std::vector<PlacementBox>* region) {
    if (!(voxel_size > 0.0) || !(band > 0.0)) return 0.0;
    const double margin = vdb_detail::region_margin(voxel_size, band);
    const vdb_detail::ClippedMesh mesh = vdb_detail::clip_to_region(scene, region, margin);
    // The band's volume (Steiner's formula without the corner spheres): a slab of 2R over the
    // area and half-cylinders of radius R along the open edges, R the band in whole voxels.
    const double r = (std::ceil(vdb_detail::band_reach(mesh, region, band, voxel_size) / voxel_size) + 2.0) * voxel_size;
    const double slab = (2.0 * r * mesh.area + 0.5 * std::acos(-1.0) * r * r * mesh.boundary_length()) /
                        (voxel_size * voxel_size * voxel_size);
    if (!region) return slab;
    // At most every voxel of the grown boxes, cut to the scene's bounds grown by the band
    // (nothing beyond the surfaces' band is stored).
    Box bounds = scene.bounds();
    std::vector<PlacementBox> grown;
    for (const auto& b : *region) {
        // The clipped pieces reach `margin` past the box; their band reaches r past them.
        PlacementBox g{b.min - glm::vec3(static_cast<float>(margin + r)), b.max + glm::vec3(static_cast<float>(margin + r))};
        if (!bounds.empty()) {
            g.min = glm::max(g.min, bounds.min - glm::vec3(static_cast<float>(r)));
            g.max = glm::min(g.max, bounds.max + glm::vec3(static_cast<float>(r)));
        }
        if (g.min.x < g.max.x && g.min.y < g.max.y && g.min.z < g.max.z) grown.push_back(g);
    }
    return std::min(slab, estimate::box_voxels(grown, voxel_size));
}

PROBEPLACE_VDB_INLINE DistanceField scene_distance_field(const Scene& scene, double voxel_size, double band,
                                                         const std::vector<PlacementBox>* region) {
    if (!(voxel_size > 0.0)) throw InputError("distance field: voxel size must be positive, got " + std::to_string(voxel_size));
    if (!(band > 0.0)) throw InputError("distance field: band must be positive, got " + std::to_string(band));
    openvdb::initialize();
    const auto transform = openvdb::math::Transform::createLinearTransform(voxel_size);
    vdb_detail::ClippedMesh mesh = vdb_detail::clip_to_region(scene, region, vdb_detail::region_margin(voxel_size, band));
    std::vector<openvdb::Vec3s>& points = mesh.points;
    std::vector<openvdb::Vec3I>& triangles = mesh.triangles;
    const std::vector<openvdb::Vec4I> quads;
    const double reach = vdb_detail::band_reach(mesh, region, band, voxel_size);
    const float band_voxels = static_cast<float>(std::ceil(reach / voxel_size) + 2.0);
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
                                                         const std::vector<PlacementBox>* volumes,
                                                         const NearestSurfaceQuery* exact) {
    if (!(min_distance >= 0.0)) throw InputError("culling: minimum distance must not be negative");
    const double diagonal = field.voxel_size() * std::sqrt(3.0);
    if (min_distance + 2.0 * diagonal > field.band())
        throw InputError("culling: the distance field's band (" + std::to_string(field.band()) +
                         ") must exceed the minimum distance plus two voxel diagonals");
    const auto inside = [&](const glm::dvec3& p) {
        if (!volumes) return true;
        for (const auto& b : *volumes)
            if (p.x >= b.min.x && p.y >= b.min.y && p.z >= b.min.z && p.x <= b.max.x && p.y <= b.max.y && p.z <= b.max.z)
                return true;
        return false;
    };
    const Clearance far_enough(field, min_distance, exact);
    const double slack = far_enough.slack();
    // Just past the distance after a push (exact), or past the lower bound's slack (field only).
    const double target = exact ? min_distance * (1.0 + 1.0 / 1024.0) + slack : min_distance + 2.0 * diagonal;
    report.input += probes.size();
    std::vector<glm::vec3> out;
    for (std::size_t i = 0; i < probes.size(); ++i) {
        glm::dvec3 p(probes[i]);
        NearestSurface nearest;
        bool ok = far_enough(p, &nearest);
        bool moved = false;
        for (int step = 0; move && !ok && step < 8; ++step) {
            if (exact && nearest.distance > 1e-9 * (1.0 + glm::length(p))) {
                p = nearest.point + (p - nearest.point) * (target / nearest.distance);
            } else {
                const glm::dvec3 g = field.gradient(p);
                const double length = glm::length(g);
                if (!(length > 1e-6)) break;
                p += g / length * (target - (exact ? 0.0 : field.distance(p)));
            }
            moved = true;
            ok = far_enough(p, &nearest) && inside(p);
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

PROBEPLACE_VDB_INLINE double surface_layer_samples(const Scene& scene, double spacing) {
    double cells = 0.0;
    const double reach = spacing;
    for (const auto& tri : scene.triangles) {
        const glm::dvec3 a(scene.vertices[tri.x]), b(scene.vertices[tri.y]), c(scene.vertices[tri.z]);
        const glm::dvec3 extent = (glm::max(a, glm::max(b, c)) - glm::min(a, glm::min(b, c)) + 2.0 * reach) / spacing + 1.0;
        cells += extent.x * extent.y * extent.z;
    }
    return cells;
}

PROBEPLACE_VDB_INLINE std::vector<glm::vec3> surface_layer(const Scene& scene, const std::vector<PlacementBox>& volumes,
                                                           double spacing, double distance, const Clearance& clear,
                                                           const std::vector<glm::vec3>& dense, SurfaceLayerReport* report) {
    detail::check_spacing(spacing, "the surface layer's spacing");
    if (!(distance > 0.0) || !std::isfinite(distance))
        throw InputError("surface layer: the distance must be a positive number, got " + std::to_string(distance));
    detail::check_boxes(volumes);
    SurfaceLayerReport local;
    SurfaceLayerReport& r = report ? *report : local;
    // The lattice: cells of the spacing centred on place_grid's points in volumes[0]. The layer
    // stays inside the box each volume's grid spans: a layer probe past the grid's outer rows
    // would move the dense set's hull, and the long thin tetrahedra from it to the grid's far
    // rows would blend a wall's light across a room (measured on two-rooms: the unlit room's
    // floor three times too bright).
    std::vector<PlacementBox> spans;
    glm::dvec3 origin(0.0);
    for (std::size_t v = 0; v < volumes.size(); ++v) {
        const PlacementBox& b = volumes[v];
        PlacementBox span;
        for (int a = 0; a < 3; ++a) {
            const int n = detail::grid_count(b.min[a], b.max[a], spacing);
            const double start = b.min[a] + 0.5 * ((double(b.max[a]) - b.min[a]) - (n - 1) * spacing);
            // Grown by a little: layer points on the grid's outer rows are computed in double.
            span.min[a] = static_cast<float>(start - 1e-4 * spacing);
            span.max[a] = static_cast<float>(start + (n - 1) * spacing + 1e-4 * spacing);
            if (v == 0) origin[a] = start;
        }
        spans.push_back(span);
    }
    const auto inside = [&](const glm::dvec3& p) {
        for (const auto& b : spans)
            if (p.x >= b.min.x && p.y >= b.min.y && p.z >= b.min.z && p.x <= b.max.x && p.y <= b.max.y && p.z <= b.max.z)
                return true;
        return false;
    };
    struct Key {
        std::int64_t i, j, k;
        int facing;
        bool operator==(const Key& o) const { return i == o.i && j == o.j && k == o.k && facing == o.facing; }
        bool operator<(const Key& o) const {
            // Front offsets (facing < 6) before back ones: see the dedupe below.
            const bool back = facing >= 6, other_back = o.facing >= 6;
            if (back != other_back) return other_back;
            return i != o.i ? i < o.i : j != o.j ? j < o.j : k != o.k ? k < o.k : facing < o.facing;
        }
    };
    struct KeyHash {
        std::size_t operator()(const Key& key) const {
            return static_cast<std::size_t>(detail::splitmix64(static_cast<std::uint64_t>(key.i) * 0x9E3779B97F4A7C15ull ^
                                                               static_cast<std::uint64_t>(key.j) * 0xC2B2AE3D27D4EB4Full ^
                                                               static_cast<std::uint64_t>(key.k) * 0x165667B19E3779F9ull ^
                                                               static_cast<std::uint64_t>(key.facing)));
        }
    };
    struct Best {
        double gap;
        glm::dvec3 p;
    };
    std::unordered_map<Key, Best, KeyHash> cells;
    // Lattice points this near a triangle's plane project onto it: every lattice column across
    // the plane has one, so the layer lies on the grid's rows wherever a wall is aligned with it.
    const double reach = spacing;
    for (std::size_t t = 0; t < scene.triangles.size(); ++t) {
        const auto& tri = scene.triangles[t];
        const glm::dvec3 a(scene.vertices[tri.x]), b(scene.vertices[tri.y]), c(scene.vertices[tri.z]);
        glm::dvec3 n = glm::cross(b - a, c - a);
        const double length = glm::length(n);
        if (!(length > 0.0) || !std::isfinite(length)) continue;
        n /= length;
        // Barycentric coordinates in the triangle's plane (Ericson's dot-product form).
        const glm::dvec3 e0 = b - a, e1 = c - a;
        const double d00 = glm::dot(e0, e0), d01 = glm::dot(e0, e1), d11 = glm::dot(e1, e1), denominator = d00 * d11 - d01 * d01;
        if (!(denominator > 0.0)) continue;
        const glm::dvec3 lo = glm::min(a, glm::min(b, c)) - reach, hi = glm::max(a, glm::max(b, c)) + reach;
        const glm::dvec3 first = glm::ceil((lo - origin) / spacing), last = glm::floor((hi - origin) / spacing);
        for (double i = first.x; i <= last.x; ++i)
            for (double j = first.y; j <= last.y; ++j)
                for (double k = first.z; k <= last.z; ++k) {
                    const glm::dvec3 centre = origin + glm::dvec3(i, j, k) * spacing;
                    const double height = glm::dot(centre - a, n);
                    if (std::fabs(height) > reach) continue;
                    const glm::dvec3 p = centre - height * n, f = p - a;  // the lattice point's foot on the plane
                    const double d20 = glm::dot(f, e0), d21 = glm::dot(f, e1);
                    const double v = (d11 * d20 - d01 * d21) / denominator, w = (d00 * d21 - d01 * d20) / denominator;
                    // A foot on an edge belongs to both triangles whatever the rounding (the
                    // cell's choice removes the duplicate): a translated scene rounds differently.
                    if (v < -1e-4 || w < -1e-4 || v + w > 1.0 + 1e-4) continue;
                    ++r.samples;
                    for (const double side : {1.0, -1.0}) {
                        const glm::dvec3 q = p + side * distance * n;
                        if (!inside(q)) continue;
                        if (!clear(q)) {
                            ++r.too_close;
                            continue;
                        }
                        const glm::dvec3 d = side * n;
                        int axis = 0;
                        for (int e = 1; e < 3; ++e)
                            if (std::fabs(d[e]) > std::fabs(d[axis])) axis = e;
                        const glm::dvec3 cell = glm::round((q - origin) / spacing);
                        const Key key{static_cast<std::int64_t>(cell.x), static_cast<std::int64_t>(cell.y),
                                      static_cast<std::int64_t>(cell.z),
                                      2 * axis + (d[axis] < 0.0 ? 1 : 0) + (side < 0.0 ? 6 : 0)};
                        const double gap = glm::length(q - (origin + cell * spacing));
                        auto [it, added] = cells.try_emplace(key, Best{gap, q});
                        if (!added && (gap < it->second.gap ||
                                       (gap == it->second.gap && std::tie(q.x, q.y, q.z) < std::tie(it->second.p.x, it->second.p.y, it->second.p.z))))
                            it->second = Best{gap, q};
                    }
                }
    }
    std::vector<std::pair<Key, glm::dvec3>> sorted;
    sorted.reserve(cells.size());
    for (const auto& [key, best] : cells) sorted.emplace_back(key, best.p);
    std::sort(sorted.begin(), sorted.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
    r.candidates += sorted.size();
    // Dense probes (and the layer's kept points) hashed in cells of spacing/4: a candidate closer
    // than that to a dense probe, or than spacing/8 to a layer point kept before it (where two
    // faces meet at a corner), is left out.
    const double near = 0.25 * spacing;
    std::unordered_map<Key, std::vector<std::pair<glm::dvec3, bool>>, KeyHash> buckets;  // point, from the layer
    const auto bucket_of = [&](const glm::dvec3& p) {
        const glm::dvec3 c = glm::floor((p - origin) / near);
        return Key{static_cast<std::int64_t>(c.x), static_cast<std::int64_t>(c.y), static_cast<std::int64_t>(c.z), 0};
    };
    for (const auto& p : dense) buckets[bucket_of(glm::dvec3(p))].emplace_back(glm::dvec3(p), false);
    std::vector<glm::vec3> out;
    for (const auto& [key, q] : sorted) {
        const Key c = bucket_of(q);
        bool close_dense = false, close_layer = false;
        for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dz = -1; dz <= 1; ++dz) {
                    const auto found = buckets.find(Key{c.i + dx, c.j + dy, c.k + dz, 0});
                    if (found == buckets.end()) continue;
                    for (const auto& [p, layered] : found->second) {
                        const double gap = glm::length(p - q);
                        if (!layered && gap < near) close_dense = true;
                        if (layered && gap < 0.5 * near) close_layer = true;
                    }
                }
        if (close_dense || close_layer) {
            ++(close_dense ? r.near_dense : r.near_layer);
            continue;
        }
        buckets[c].emplace_back(q, true);
        out.emplace_back(q);
    }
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

/// OpenVDB decodes the file in a child process (io/sandbox.hpp), which sends the mask back as
/// an uncompressed VDB stream of its own making.
PROBEPLACE_VDB_INLINE openvdb::MaskGrid::Ptr read_mask_grid(const std::string& path, const DecodeLimits& limits) {
    openvdb::initialize();
    const std::string bytes = decode_isolated(path, "OpenVDB", limits.with_format_bound(1100.0), [&] {
        const openvdb::GridPtrVecPtr grids = vdb_detail::read_grids(path, /*checked=*/false);
        std::string found;
        openvdb::MaskGrid::Ptr mask;
        for (const auto& g : *grids) {
            if ((mask = openvdb::gridPtrCast<openvdb::MaskGrid>(g))) break;
            if (auto b = openvdb::gridPtrCast<openvdb::BoolGrid>(g)) {
                mask = openvdb::MaskGrid::create();
                mask->setTransform(b->transform().copy());
                mask->topologyUnion(*b);
                break;
            }
            found += (found.empty() ? "" : ", ") + g->getName() + " (" + g->valueType() + ")";
        }
        if (!mask)
            throw FileError(path + ": no mask grid (a BoolGrid or MaskGrid) in the file; it holds " +
                            (found.empty() ? std::string("no grids") : found));
        std::ostringstream out(std::ios::binary);
        openvdb::io::Stream stream(out);
        stream.setCompression(openvdb::io::COMPRESS_NONE);
        stream.write(openvdb::GridCPtrVec{mask});
        return out.str();
    });
    std::istringstream in(bytes, std::ios::binary);
    openvdb::io::Stream stream(in);
    const openvdb::GridPtrVecPtr grids = stream.getGrids();
    auto mask = grids && grids->size() == 1 ? openvdb::gridPtrCast<openvdb::MaskGrid>((*grids)[0]) : nullptr;
    if (!mask) throw std::logic_error("read_mask_grid: the decoder's stream holds no mask");
    return mask;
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

// Our own: OpenVDB's DenseUniformPointScatter draws each voxel's count at random (a point per
// voxel with probability count / voxels below one), which leaves holes the stratification is
// meant to close, and gives no exact total.
PROBEPLACE_VDB_INLINE std::vector<glm::vec3> scatter_stratified(const openvdb::MaskGrid& mask, std::size_t count,
                                                               std::uint64_t seed) {
    std::vector<glm::vec3> out;
    const openvdb::Index64 voxels = mask.activeVoxelCount();
    if (count == 0 || voxels == 0) return out;
    out.reserve(count);
    std::mt19937_64 random(seed ^ 0x5BD1E9955BD1E995ull);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    const double rate = double(count) / double(voxels), offset = unit(random);
    std::size_t placed = 0, seen = 0;
    std::vector<openvdb::Coord> block;
    std::vector<std::uint32_t> extra;
    block.reserve(kStratumVoxels);
    // One block: its share of the count by systematic sampling over the blocks, floor(m / s) in
    // each voxel and the rest in distinct voxels drawn at random (a partial Fisher-Yates shuffle).
    const auto place_block = [&] {
        seen += block.size();
        const std::size_t upto =
            seen == voxels ? count : std::min<std::size_t>(count, static_cast<std::size_t>(std::floor(double(seen) * rate + offset)));
        const std::size_t m = upto - placed, each = m / block.size(), rest = m % block.size();
        extra.assign(block.size(), 0);
        std::vector<std::uint32_t> order(block.size());
        for (std::uint32_t i = 0; i < order.size(); ++i) order[i] = i;
        for (std::size_t i = 0; i < rest; ++i) {
            const std::size_t j = i + static_cast<std::size_t>(unit(random) * double(order.size() - i));
            std::swap(order[i], order[std::min(j, order.size() - 1)]);
            extra[order[i]] = 1;
        }
        for (std::size_t v = 0; v < block.size(); ++v)
            for (std::size_t k = 0; k < each + extra[v]; ++k) {
                const double dx = unit(random), dy = unit(random), dz = unit(random);
                const openvdb::Coord& ijk = block[v];
                const openvdb::Vec3d p =
                    mask.transform().indexToWorld(openvdb::Vec3d(ijk.x() + dx - 0.5, ijk.y() + dy - 0.5, ijk.z() + dz - 0.5));
                out.emplace_back(float(p.x()), float(p.y()), float(p.z()));
            }
        placed = upto;
        block.clear();
    };
    for (auto voxel = mask.tree().cbeginValueOn(); voxel; ++voxel) {
        // Tiles (whole active nodes) count as their voxels, in index order within the tile.
        openvdb::CoordBBox box;
        voxel.getBoundingBox(box);
        for (auto c = box.begin(); c != box.end(); ++c) {
            block.push_back(*c);
            if (block.size() == kStratumVoxels) place_block();
        }
    }
    if (!block.empty()) place_block();
    return out;
}

}  // namespace probeplace

#endif  // PROBEPLACE_VDB_DEFINITIONS
