// Brute-force geometric oracles over a scene's triangles, for tests: the first hit of a ray
// (Moller-Trumbore, in double) and the distance to the nearest triangle.
#pragma once

#include <cmath>
#include <cstddef>

#include <glm/geometric.hpp>

#include "probeplace/core/geometry.hpp"
#include "probeplace/scene/scene.hpp"

namespace test {

struct RayHit {
    double t = INFINITY;          ///< distance along the unit direction; INFINITY: no hit
    std::size_t triangle = 0;
};

/// The first triangle of `s` the ray o + t d (t > 1e-9) meets, by brute force.
inline RayHit first_hit(const probeplace::Scene& s, const glm::dvec3& o, const glm::dvec3& d) {
    RayHit out;
    for (std::size_t i = 0; i < s.triangles.size(); ++i) {
        const auto& tri = s.triangles[i];
        const glm::dvec3 a(s.vertices[tri[0]]), e1 = glm::dvec3(s.vertices[tri[1]]) - a, e2 = glm::dvec3(s.vertices[tri[2]]) - a;
        const glm::dvec3 p = glm::cross(d, e2);
        const double det = glm::dot(e1, p);
        if (std::fabs(det) < 1e-14) continue;
        const glm::dvec3 q = o - a;
        const double u = glm::dot(q, p) / det;
        const glm::dvec3 qv = glm::cross(q, e1);
        const double v = glm::dot(d, qv) / det, t = glm::dot(e2, qv) / det;
        if (u < 0 || v < 0 || u + v > 1 || t <= 1e-9 || t >= out.t) continue;
        out = {t, i};
    }
    return out;
}

}  // namespace test
