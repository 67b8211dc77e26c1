// An independent validity checker for tetrahedralizations: it sees only the exported
// tetrahedra and positions, and uses exact predicates (tested on their own against integer
// arithmetic in test_predicates.cpp).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/core/predicates.hpp"

namespace test {

using Tet = std::array<std::uint32_t, 4>;

struct Validity {
    std::string error;  // empty when valid
    double volume = 0;
    std::size_t hull_faces = 0;
};

/// Checks orientation, face adjacency (every face shared by at most two tetrahedra, with
/// opposite orientations), the empty-circumsphere property against every vertex (candidates
/// from a uniform grid), that every live vertex is used, and returns the total volume.
inline Validity check_delaunay(const std::vector<glm::dvec3>& p, const std::vector<std::uint8_t>& live,
                               const std::vector<Tet>& tets) {
    Validity v;
    auto P = [&](std::uint32_t i) { return &p[i].x; };
    std::vector<std::uint8_t> used(p.size(), 0);
    for (const Tet& t : tets) {
        for (auto i : t) {
            if (i >= p.size() || !live[i]) { v.error = "tetrahedron uses a dead or invalid vertex"; return v; }
            used[i] = 1;
        }
        if (probeplace::orient3d(P(t[0]), P(t[1]), P(t[2]), P(t[3])) <= 0) { v.error = "non-positive tetrahedron"; return v; }
        const glm::dvec3 a = p[t[1]] - p[t[0]], b = p[t[2]] - p[t[0]], c = p[t[3]] - p[t[0]];
        v.volume += (a.x * (b.y * c.z - b.z * c.y) - a.y * (b.x * c.z - b.z * c.x) + a.z * (b.x * c.y - b.y * c.x)) / 6.0;
    }
    for (std::size_t i = 0; i < p.size(); ++i)
        if (live[i] && !used[i]) { v.error = "vertex " + std::to_string(i) + " is in no tetrahedron"; return v; }
    // Faces: sorted triple -> count and orientation parity.
    std::map<std::array<std::uint32_t, 3>, std::vector<int>> faces;
    static const int kFace[4][3] = {{1, 3, 2}, {0, 2, 3}, {0, 3, 1}, {0, 1, 2}};
    for (const Tet& t : tets)
        for (int i = 0; i < 4; ++i) {
            std::array<std::uint32_t, 3> f = {t[kFace[i][0]], t[kFace[i][1]], t[kFace[i][2]]};
            // parity of the sort permutation tells the face's orientation
            int parity = 0;
            for (int x = 0; x < 3; ++x)
                for (int y = x + 1; y < 3; ++y) parity ^= f[x] > f[y];
            std::sort(f.begin(), f.end());
            faces[f].push_back(parity);
        }
    for (const auto& [f, list] : faces) {
        if (list.size() > 2) { v.error = "a face is shared by more than two tetrahedra"; return v; }
        if (list.size() == 2 && list[0] == list[1]) { v.error = "adjacent tetrahedra overlap (same face orientation)"; return v; }
        if (list.size() == 1) ++v.hull_faces;
    }
    // Empty circumspheres, exactly; candidates from a grid of the live vertices.
    glm::dvec3 lo(INFINITY), hi(-INFINITY);
    std::size_t n_live = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
        if (live[i]) { lo = glm::min(lo, p[i]); hi = glm::max(hi, p[i]); ++n_live; }
    const int res = std::max(1, static_cast<int>(std::cbrt(static_cast<double>(n_live) / 2.0)));
    const glm::dvec3 cell = glm::max((hi - lo) / double(res), glm::dvec3(1e-300));
    std::vector<std::vector<std::uint32_t>> grid(static_cast<std::size_t>(res) * res * res);
    auto cell_of = [&](double x, double l, double c) { return std::min(res - 1, std::max(0, static_cast<int>((x - l) / c))); };
    for (std::uint32_t i = 0; i < p.size(); ++i)
        if (live[i]) grid[(cell_of(p[i].x, lo.x, cell.x) * res + cell_of(p[i].y, lo.y, cell.y)) * res + cell_of(p[i].z, lo.z, cell.z)].push_back(i);
    for (const Tet& t : tets) {
        // circumsphere in floating point, inflated for the candidate search only
        const glm::dvec3 a = p[t[0]];
        const glm::dvec3 b = p[t[1]] - a, c = p[t[2]] - a, d = p[t[3]] - a;
        const glm::dvec3 bc = glm::cross(b, c), cd = glm::cross(c, d), db = glm::cross(d, b);
        const double den = 2.0 * glm::dot(b, cd);
        const glm::dvec3 center = a + (glm::dot(b, b) * cd + glm::dot(c, c) * db + glm::dot(d, d) * bc) / den;
        const double r = glm::length(center - a) * (1 + 1e-9) + 1e-12 * glm::length(hi - lo);
        const int x0 = cell_of(center.x - r, lo.x, cell.x), x1 = cell_of(center.x + r, lo.x, cell.x);
        const int y0 = cell_of(center.y - r, lo.y, cell.y), y1 = cell_of(center.y + r, lo.y, cell.y);
        const int z0 = cell_of(center.z - r, lo.z, cell.z), z1 = cell_of(center.z + r, lo.z, cell.z);
        for (int x = x0; x <= x1; ++x)
            for (int y = y0; y <= y1; ++y)
                for (int z = z0; z <= z1; ++z)
                    for (const std::uint32_t q : grid[(std::size_t(x) * res + y) * res + z]) {
                        if (q == t[0] || q == t[1] || q == t[2] || q == t[3]) continue;
                        if (probeplace::insphere(P(t[0]), P(t[1]), P(t[2]), P(t[3]), P(q)) > 0) {
                            v.error = "vertex " + std::to_string(q) + " is strictly inside a circumsphere";
                            return v;
                        }
                    }
    }
    return v;
}

/// The tetrahedra as a sorted list of sorted quadruples (for set comparisons).
inline std::vector<Tet> canonical(std::vector<Tet> tets) {
    for (auto& t : tets) std::sort(t.begin(), t.end());
    std::sort(tets.begin(), tets.end());
    return tets;
}

}  // namespace test
