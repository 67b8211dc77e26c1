/// @file
/// @brief A display copy of a scene's triangles for viewers: vertices welded and, past a
/// triangle budget, simplified by meshoptimizer (Debian libmeshoptimizer-dev). For looking at
/// only: the bake and the placement always use the scene itself.
#pragma once

#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>
#include <meshoptimizer.h>

#include "probeplace/scene/scene.hpp"

namespace probeplace {

struct DisplayMesh {
    std::vector<glm::vec3> positions;
    std::vector<std::uint32_t> indices;  ///< three per triangle, the scene's winding kept
    std::size_t source_triangles = 0;    ///< the scene's triangle count
};

/// The scene's triangles with coincident vertices welded (meshopt_generateVertexRemap) and, when
/// more than `max_triangles`, simplified towards that count: meshopt_simplify first (it keeps
/// the shape's borders and so stops early on a level of many separate parts), then
/// meshopt_simplifySloppy on what is left above the count. Vertices no triangle uses are dropped.
inline DisplayMesh display_mesh(const Scene& s, std::size_t max_triangles) {
    DisplayMesh out;
    out.source_triangles = s.triangles.size();
    if (s.triangles.empty()) return out;
    std::vector<std::uint32_t> indices;
    indices.reserve(s.triangles.size() * 3);
    for (const auto& t : s.triangles) indices.insert(indices.end(), {t.x, t.y, t.z});
    std::vector<std::uint32_t> remap(s.vertices.size());
    const std::size_t unique =
        meshopt_generateVertexRemap(remap.data(), indices.data(), indices.size(), s.vertices.data(), s.vertices.size(), sizeof(glm::vec3));
    std::vector<glm::vec3> vertices(unique);
    meshopt_remapVertexBuffer(vertices.data(), s.vertices.data(), s.vertices.size(), sizeof(glm::vec3), remap.data());
    meshopt_remapIndexBuffer(indices.data(), indices.data(), indices.size(), remap.data());
    const std::size_t target = 3 * std::max<std::size_t>(1, max_triangles);
    if (indices.size() > target) {
        std::vector<std::uint32_t> simplified(indices.size());
        float error = 0.0f;
        simplified.resize(meshopt_simplify(simplified.data(), indices.data(), indices.size(), &vertices[0].x, vertices.size(),
                                           sizeof(glm::vec3), target, 0.05f, 0, &error));
        if (simplified.size() > target) {
            std::vector<std::uint32_t> sloppy(simplified.size());
            sloppy.resize(meshopt_simplifySloppy(sloppy.data(), simplified.data(), simplified.size(), &vertices[0].x,
                                                 vertices.size(), sizeof(glm::vec3), target, 1.0f, &error));
            simplified.swap(sloppy);
        }
        indices.swap(simplified);
    }
    std::vector<std::uint32_t> compact(vertices.size());
    const std::size_t used = meshopt_optimizeVertexFetchRemap(compact.data(), indices.data(), indices.size(), vertices.size());
    out.positions.resize(used);
    meshopt_remapVertexBuffer(out.positions.data(), vertices.data(), vertices.size(), sizeof(glm::vec3), compact.data());
    out.indices.resize(indices.size());
    meshopt_remapIndexBuffer(out.indices.data(), indices.data(), indices.size(), compact.data());
    return out;
}

}  // namespace probeplace
