/// @file
/// @brief Loads OBJ (with MTL), PLY, OFF, STL and OM meshes into a Scene through OpenMesh.
///
/// Albedo: per face from the OBJ's MTL Kd (the material each face names), from PLY/OFF/OM face
/// colours, else from vertex colours averaged over the face, else kDefaultAlbedo. Emission: the
/// MTL's Ke (OpenMesh ignores it; see obj_materials.hpp). File colours are taken as linear.
/// Polygons are fan-triangulated in their vertex order (exact for the convex polygons OBJ
/// exporters write). A transform with negative determinant flips the winding so that front
/// sides stay front sides.
#pragma once

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <cstdint>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>
#include <glm/mat4x4.hpp>
#include <glm/matrix.hpp>
#include <glm/vec4.hpp>

#include "probeplace/core/error.hpp"
#include "probeplace/scene/obj_materials.hpp"
#include "probeplace/scene/scene.hpp"

namespace probeplace {
namespace detail {
struct OpenMeshTraits : OpenMesh::DefaultTraits {
    typedef OpenMesh::Vec3f Point;
    typedef OpenMesh::Vec3f Color;  // float colours keep Kd exact (the default is 8-bit)
};
using OpenMeshPolyMesh = OpenMesh::PolyMesh_ArrayKernelT<OpenMeshTraits>;

/// Before OpenMesh allocates what a PLY, OFF or binary STL header announces: every element
/// takes at least one byte, so a header claiming more elements than the file has bytes is
/// refused (OpenMesh would try to allocate them first), as is a PLY header over 64 KiB.
inline void check_mesh_header(const std::string& path, const std::string& ext) {
    std::ifstream in(path, std::ios::binary);
    in.seekg(0, std::ios::end);
    const std::uint64_t size = static_cast<std::uint64_t>(std::max<std::streamoff>(0, in.tellg()));
    in.seekg(0);
    const auto refuse = [&](const std::string& what) { throw InputError(path + ": " + what); };
    const auto too_many = [&](std::uint64_t count, const std::string& what) {
        if (count > size)
            refuse("the header announces " + std::to_string(count) + " " + what + " but the file has " +
                   std::to_string(size) + " bytes");
    };
    if (ext == "ply") {
        constexpr std::size_t kMaxHeader = 64 * 1024;
        std::string line;
        std::size_t read = 0;
        std::uint64_t elements = 0;
        while (std::getline(in, line)) {
            read += line.size() + 1;
            if (read > kMaxHeader) refuse("the PLY header is longer than 64 KiB");
            if (line.rfind("end_header", 0) == 0) {
                too_many(elements, "elements");
                return;
            }
            if (line.rfind("element ", 0) == 0) {
                const std::size_t last = line.find_last_of(" \t");
                char* end = nullptr;
                const unsigned long long count = std::strtoull(line.c_str() + last + 1, &end, 10);
                if (*end != '\0' && *end != '\r') refuse("bad PLY element line '" + line.substr(0, 80) + "'");
                elements += count;
                too_many(elements, "elements");
            }
        }
        refuse("the PLY header has no end_header");
    } else if (ext == "off") {
        std::string word;
        unsigned long long counts[2] = {0, 0};
        in >> word;  // OFF, COFF, NOFF, STOFF, 4OFF ...
        if (word.size() < 3 || word.compare(word.size() - 3, 3, "OFF") != 0) return;  // OpenMesh refuses it
        for (auto& c : counts)
            if (!(in >> c)) return;
        too_many(counts[0] + counts[1], "vertices and faces");
    } else if (ext == "stl") {
        char head[84] = {};
        in.read(head, sizeof head);
        if (in.gcount() < 84 || std::string(head, 5) == "solid") return;  // ASCII, or too short for OpenMesh
        std::uint32_t triangles;
        std::memcpy(&triangles, head + 80, sizeof triangles);
        if (84 + 50 * std::uint64_t(triangles) > size)
            refuse("the binary STL header announces " + std::to_string(triangles) + " triangles (" +
                   std::to_string(84 + 50 * std::uint64_t(triangles)) + " bytes) but the file has " +
                   std::to_string(size) + " bytes");
    }
}

inline std::string lower_extension(const std::string& path) {
    const auto dot = path.find_last_of('.');
    std::string ext = dot == std::string::npos ? std::string() : path.substr(dot + 1);
    for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return ext;
}
}  // namespace detail

/// What load_mesh did.
struct MeshLoadReport {
    std::size_t faces = 0;      ///< polygons read
    std::size_t triangles = 0;  ///< triangles added to the scene
    std::vector<std::string> warnings;
};

/// Appends the mesh at `path` to `scene`, with positions mapped by `transform`. Throws FileError
/// naming the file (and line, for OBJ) when the file is missing, malformed or has no faces.
inline MeshLoadReport load_mesh(const std::string& path, Scene& scene,
                                const glm::mat4& transform = glm::mat4(1.0f)) {
    const std::string ext = detail::lower_extension(path);
    if (ext != "obj" && ext != "ply" && ext != "off" && ext != "stl" && ext != "om")
        throw FileError(path + ": unsupported mesh format '." + ext + "' (use obj, ply, off, stl or om)");
    if (!detail::file_exists(path)) throw FileError(path + ": cannot open for reading");

    detail::check_mesh_header(path, ext);
    MeshLoadReport report;
    ObjScan scan;
    if (ext == "obj") {
        scan = scan_obj(path);  // validates lines before OpenMesh reads them
        report.warnings = scan.warnings;
    }

    detail::OpenMeshPolyMesh mesh;
    mesh.request_face_colors();
    mesh.request_vertex_colors();
    OpenMesh::IO::Options options;
    options += OpenMesh::IO::Options::FaceColor;
    options += OpenMesh::IO::Options::VertexColor;
    if (!OpenMesh::IO::read_mesh(mesh, path, options))
        throw FileError(path + ": OpenMesh cannot parse this ." + ext + " file");
    // STL has no standard colour, and OpenMesh's STL reader leaves the colour flags as requested.
    if (ext == "stl") options = OpenMesh::IO::Options();
    if (mesh.n_faces() == 0) throw FileError(path + ": the mesh has no faces");

    // OBJ faces map to their `f` lines in order; OpenMesh keeps every face (it duplicates
    // non-manifold vertices), which the count check confirms.
    const bool by_obj_line = ext == "obj" && scan.face_material.size() == mesh.n_faces();
    if (ext == "obj" && !by_obj_line)
        report.warnings.push_back(path + ": OpenMesh read " + std::to_string(mesh.n_faces()) + " faces for " +
                                  std::to_string(scan.face_material.size()) +
                                  " face lines; materials come from face colours (no emission)");

    std::vector<std::uint32_t> obj_material(scan.materials.size());
    for (std::size_t i = 0; i < scan.materials.size(); ++i) obj_material[i] = scene.add_material(scan.materials[i]);
    std::uint32_t default_material = UINT32_MAX;
    std::map<std::tuple<float, float, float>, std::uint32_t> by_colour;
    const auto colour_material = [&](const OpenMesh::Vec3f& c) {
        const auto key = std::make_tuple(c[0], c[1], c[2]);
        auto it = by_colour.find(key);
        if (it == by_colour.end())
            it = by_colour.emplace(key, scene.add_material({"colour", glm::vec3(c[0], c[1], c[2]), glm::vec3(0.0f)}))
                     .first;
        return it->second;
    };
    const auto fallback = [&] {
        if (default_material == UINT32_MAX) default_material = scene.add_material(Material{});
        return default_material;
    };

    const std::uint32_t first_vertex = static_cast<std::uint32_t>(scene.vertices.size());
    for (const auto v : mesh.vertices()) {
        const auto p = mesh.point(v);
        const glm::vec4 q = transform * glm::vec4(p[0], p[1], p[2], 1.0f);
        const glm::vec3 x(q.x / q.w, q.y / q.w, q.z / q.w);
        // A coordinate past float range (OBJ "v 1e39 0 0"), or a transform with w = 0.
        if (!std::isfinite(x.x) || !std::isfinite(x.y) || !std::isfinite(x.z))
            throw InputError(path + ": vertex " + std::to_string(v.idx() + 1) + " (" + std::to_string(p[0]) + ", " +
                             std::to_string(p[1]) + ", " + std::to_string(p[2]) +
                             ") is not a finite float position after the mesh's transform");
        scene.vertices.push_back(x);
    }
    const bool flip = glm::determinant(transform) < 0.0f;
    std::vector<std::uint32_t> ring;
    for (const auto f : mesh.faces()) {
        std::uint32_t material;
        if (by_obj_line) {
            const std::int32_t m = scan.face_material[static_cast<std::size_t>(f.idx())];
            material = m >= 0 ? obj_material[static_cast<std::size_t>(m)] : fallback();
        } else if (options.face_has_color()) {
            material = colour_material(mesh.color(f));
        } else if (options.vertex_has_color()) {
            OpenMesh::Vec3f sum(0.0f, 0.0f, 0.0f);
            int n = 0;
            for (const auto v : mesh.fv_range(f)) {
                sum += mesh.color(v);
                ++n;
            }
            material = colour_material(sum / static_cast<float>(std::max(1, n)));
        } else {
            material = fallback();
        }
        ring.clear();
        for (const auto v : mesh.fv_range(f)) ring.push_back(first_vertex + static_cast<std::uint32_t>(v.idx()));
        ++report.faces;
        for (std::size_t k = 1; k + 1 < ring.size(); ++k) {
            if (flip)
                scene.add_triangle(ring[0], ring[k + 1], ring[k], material);
            else
                scene.add_triangle(ring[0], ring[k], ring[k + 1], material);
            ++report.triangles;
        }
    }
    return report;
}

}  // namespace probeplace
