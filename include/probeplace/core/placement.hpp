/// @file
/// @brief Dense probe placement in boxes, in world units: a regular grid, a jittered grid, and
/// Poisson-disk sampling (dart throwing with a background grid, then a fill sweep that makes the
/// set maximal). GLM and the standard library only; the distance-field culling is in vdb/.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include "probeplace/core/error.hpp"
#include "probeplace/core/geometry.hpp"

namespace probeplace {

/// An axis-aligned box in world units (the same shape as the scene's volumes).
struct PlacementBox {
    glm::vec3 min{0.0f};
    glm::vec3 max{0.0f};
};

/// The nearest point of a scene's triangles to a query point, and its distance (exact, in double
/// from the triangles' vertices). No triangle within the query's radius: distance is infinite.
struct NearestSurface {
    double distance = std::numeric_limits<double>::infinity();
    glm::dvec3 point{0.0};
};

/// An exact nearest-surface query: (point, radius) to the nearest triangle point within radius.
/// bake/embree_scene.hpp makes one from Embree's closest-point query (nearest_surface_query);
/// the culling in vdb/ uses it where its distance field cannot decide.
using NearestSurfaceQuery = std::function<NearestSurface(const glm::dvec3& point, double radius)>;

namespace detail {

inline void check_spacing(double spacing, const char* what) {
    if (!(spacing > 0.0) || !std::isfinite(spacing))
        throw InputError(std::string("placement: ") + what + " must be a positive number, got " + std::to_string(spacing));
}

inline void check_boxes(const std::vector<PlacementBox>& boxes) {
    if (boxes.empty()) throw InputError("placement: no probe volume (the volume list is empty)");
    for (std::size_t i = 0; i < boxes.size(); ++i) {
        const auto& b = boxes[i];
        if (!(b.min.x < b.max.x && b.min.y < b.max.y && b.min.z < b.max.z))
            throw InputError("placement: volume " + std::to_string(i) + " is empty (min must be below max on every axis)");
    }
}

/// Samples per axis of a grid with the given spacing in [lo, hi]: floor(extent / spacing) + 1.
inline int grid_count(float lo, float hi, double spacing) {
    return static_cast<int>(std::floor((double(hi) - double(lo)) / spacing + 1e-9)) + 1;
}

/// Uniform in [0, 1) from a key (counter-based, so results do not depend on the visit order).
inline double hash_uniform(std::uint64_t seed, std::uint64_t key, std::uint64_t stream) {
    return static_cast<double>(splitmix64(splitmix64(seed ^ (stream * 0x9E3779B97F4A7C15ull)) ^ key) >> 11) *
           (1.0 / 9007199254740992.0);
}

template <class Visit>
void for_each_grid_cell(const std::vector<PlacementBox>& boxes, double spacing, Visit&& visit) {
    std::uint64_t key = 0;
    for (const auto& b : boxes) {
        int n[3];
        double start[3];
        for (int a = 0; a < 3; ++a) {
            n[a] = grid_count(b.min[a], b.max[a], spacing);
            start[a] = b.min[a] + 0.5 * ((double(b.max[a]) - b.min[a]) - (n[a] - 1) * spacing);  // centred
        }
        for (int i = 0; i < n[0]; ++i)
            for (int j = 0; j < n[1]; ++j)
                for (int k = 0; k < n[2]; ++k)
                    visit(glm::dvec3(start[0] + i * spacing, start[1] + j * spacing, start[2] + k * spacing), key++);
    }
}

}  // namespace detail

/// A regular grid in each box: per axis floor(extent / spacing) + 1 points at the given spacing,
/// centred in the box (so the margins on both sides are equal). Boxes are filled independently.
inline std::vector<glm::vec3> place_grid(const std::vector<PlacementBox>& boxes, double spacing) {
    detail::check_spacing(spacing, "grid spacing");
    detail::check_boxes(boxes);
    std::vector<glm::vec3> out;
    detail::for_each_grid_cell(boxes, spacing, [&](const glm::dvec3& p, std::uint64_t) { out.emplace_back(p); });
    return out;
}

/// The grid of place_grid with every point moved uniformly within +-jitter * spacing / 2 per axis
/// (jitter in [0, 1]; 1 = stratified sampling of the grid's cells), clamped to its box.
inline std::vector<glm::vec3> place_jittered_grid(const std::vector<PlacementBox>& boxes, double spacing,
                                                  double jitter, std::uint64_t seed) {
    detail::check_spacing(spacing, "grid spacing");
    detail::check_boxes(boxes);
    if (!(jitter >= 0.0 && jitter <= 1.0)) throw InputError("placement: jitter must be in [0, 1], got " + std::to_string(jitter));
    std::vector<glm::vec3> out;
    std::size_t box = 0, in_box = 0, box_size = 0;
    const auto size_of = [&](const PlacementBox& b) {
        std::size_t n = 1;
        for (int a = 0; a < 3; ++a) n *= static_cast<std::size_t>(detail::grid_count(b.min[a], b.max[a], spacing));
        return n;
    };
    box_size = size_of(boxes[0]);
    detail::for_each_grid_cell(boxes, spacing, [&](const glm::dvec3& p, std::uint64_t key) {
        while (in_box == box_size) {
            ++box;
            in_box = 0;
            box_size = size_of(boxes[box]);
        }
        ++in_box;
        glm::dvec3 q = p;
        for (int a = 0; a < 3; ++a) {
            q[a] += (detail::hash_uniform(seed, key, static_cast<std::uint64_t>(a)) - 0.5) * jitter * spacing;
            q[a] = std::clamp(q[a], double(boxes[box].min[a]), double(boxes[box].max[a]));
        }
        out.emplace_back(q);
    });
    return out;
}

/// Maximal Poisson-disk sampling of the union of the boxes with the given minimum distance r:
/// Bridson's dart throwing (2007; 30 candidates per active point in the annulus [r, 2r]) seeded at
/// box centres, then a sweep of candidates on a lattice of spacing r/8 that adds every candidate
/// still farther than r from all points, so that no gap that could hold a point is left larger
/// than that lattice. Deterministic for a seed. Points keep the minimum distance across boxes.
inline std::vector<glm::vec3> place_poisson_disk(const std::vector<PlacementBox>& boxes, double min_distance,
                                                 std::uint64_t seed) {
    detail::check_spacing(min_distance, "Poisson-disk minimum distance");
    detail::check_boxes(boxes);
    glm::dvec3 lo(boxes[0].min), hi(boxes[0].max);
    for (const auto& b : boxes) {
        lo = glm::min(lo, glm::dvec3(b.min));
        hi = glm::max(hi, glm::dvec3(b.max));
    }
    const double r = min_distance, r2 = r * r, cell = r / std::sqrt(3.0);
    int dims[3];
    for (int a = 0; a < 3; ++a) dims[a] = std::max(1, static_cast<int>(std::ceil((hi[a] - lo[a]) / cell)));
    const std::size_t cells = std::size_t(dims[0]) * dims[1] * dims[2];
    if (cells > (std::size_t(1) << 31))
        throw InputError("placement: Poisson-disk distance " + std::to_string(r) + " is too small for the volume (" +
                         std::to_string(cells) + " background cells)");
    std::vector<std::int32_t> grid(cells, -1);  // at most one point per cell (cell diagonal = r)
    std::vector<glm::dvec3> points;
    const auto cell_of = [&](const glm::dvec3& p, int* c) {
        for (int a = 0; a < 3; ++a) c[a] = std::clamp(static_cast<int>((p[a] - lo[a]) / cell), 0, dims[a] - 1);
    };
    const auto inside = [&](const glm::dvec3& p) {
        for (const auto& b : boxes)
            if (p.x >= b.min.x && p.y >= b.min.y && p.z >= b.min.z && p.x <= b.max.x && p.y <= b.max.y && p.z <= b.max.z)
                return true;
        return false;
    };
    const auto fits = [&](const glm::dvec3& p) {
        int c[3];
        cell_of(p, c);
        for (int i = std::max(0, c[0] - 2); i <= std::min(dims[0] - 1, c[0] + 2); ++i)
            for (int j = std::max(0, c[1] - 2); j <= std::min(dims[1] - 1, c[1] + 2); ++j)
                for (int k = std::max(0, c[2] - 2); k <= std::min(dims[2] - 1, c[2] + 2); ++k) {
                    const std::int32_t q = grid[(std::size_t(i) * dims[1] + j) * dims[2] + k];
                    if (q >= 0) {
                        const glm::dvec3 d = points[static_cast<std::size_t>(q)] - p;
                        if (glm::dot(d, d) < r2) return false;
                    }
                }
        return true;
    };
    const auto add = [&](const glm::dvec3& p) {
        int c[3];
        cell_of(p, c);
        grid[(std::size_t(c[0]) * dims[1] + c[1]) * dims[2] + c[2]] = static_cast<std::int32_t>(points.size());
        points.push_back(p);
    };
    std::uint64_t draws = 0;
    const auto uniform = [&] { return detail::hash_uniform(seed, draws++, 7); };
    std::vector<std::size_t> active;
    for (const auto& b : boxes) {
        const glm::dvec3 centre = (glm::dvec3(b.min) + glm::dvec3(b.max)) * 0.5;
        if (!fits(centre)) continue;
        active.push_back(points.size());
        add(centre);
        while (!active.empty()) {
            const std::size_t pick = static_cast<std::size_t>(uniform() * active.size()) % active.size();
            const glm::dvec3 base = points[active[pick]];
            bool found = false;
            for (int attempt = 0; attempt < 30 && !found; ++attempt) {
                // Uniform in the spherical shell [r, 2r]: radius by inverse CDF of r^3, direction on the sphere.
                const double radius = std::cbrt(r * r * r + uniform() * 7.0 * r * r * r);
                const double z = 1.0 - 2.0 * uniform(), phi = 2.0 * 3.14159265358979323846 * uniform();
                const double s = std::sqrt(std::max(0.0, 1.0 - z * z));
                const glm::dvec3 p = base + radius * glm::dvec3(s * std::cos(phi), s * std::sin(phi), z);
                if (inside(p) && fits(p)) {
                    active.push_back(points.size());
                    add(p);
                    found = true;
                }
            }
            if (!found) {
                active[pick] = active.back();
                active.pop_back();
            }
        }
    }
    // Fill sweep: dart throwing leaves rare gaps; a lattice at r/8 and the same lattice shifted by
    // r/16 on every axis close all but slivers.
    const double step = r / 8.0;
    for (const double shift : {0.0, step / 2.0})
        for (const auto& b : boxes) {
            int n[3];
            for (int a = 0; a < 3; ++a) n[a] = detail::grid_count(b.min[a], b.max[a], step);
            for (int i = 0; i < n[0]; ++i)
                for (int j = 0; j < n[1]; ++j)
                    for (int k = 0; k < n[2]; ++k) {
                        const glm::dvec3 p(b.min.x + i * step + shift, b.min.y + j * step + shift,
                                           b.min.z + k * step + shift);
                        if (inside(p) && fits(p)) add(p);
                    }
        }
    std::vector<glm::vec3> out;
    out.reserve(points.size());
    for (const auto& p : points) out.emplace_back(p);
    return out;
}

}  // namespace probeplace
