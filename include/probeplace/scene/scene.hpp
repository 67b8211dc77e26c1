/// @file
/// @brief Scene: triangles with Lambertian materials, lights, sky, probe/EP volumes and bake
/// settings, in memory. The shape every loader fills and the baker reads. GLM only.
///
/// Conventions (also in docs/scene.md):
/// - +Y is up (the sky's zenith and the walkable band use it).
/// - A triangle's front side is the one its counter-clockwise winding (a, b, c) faces:
///   normal = (b - a) x (c - a). Surfaces reflect on both sides; emission leaves the front only;
///   the baker's validity counts hits on back sides.
/// - Light quantities are linear RGB: point/spot intensity in W/sr, sun irradiance in W/m^2 on
///   a surface facing it, emission and sky in radiance (W/(m^2 sr)).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

namespace probeplace {

/// Albedo of a face that names no material (documented default: a mid grey, as in most DCC
/// tools' default material).
inline constexpr float kDefaultAlbedo = 0.5f;

struct Material {
    std::string name = "default";
    glm::vec3 albedo{kDefaultAlbedo};
    glm::vec3 emission{0.0f};
};

struct PointLight {
    glm::vec3 position{0.0f};
    glm::vec3 intensity{0.0f};  ///< W/sr
};

/// A point light restricted to a cone, with a smooth fall-off between the inner and outer
/// half-angles (smoothstep on the cosine, as PBRT does).
struct SpotLight {
    glm::vec3 position{0.0f};
    glm::vec3 direction{0.0f, -1.0f, 0.0f};  ///< where the cone points
    glm::vec3 intensity{0.0f};               ///< W/sr on the axis
    float inner_angle_degrees = 30.0f;
    float outer_angle_degrees = 45.0f;
};

/// A distant light (the sun): a uniform disc of the given angular radius.
struct SunLight {
    glm::vec3 direction{0.0f, -1.0f, 0.0f};  ///< the direction light travels (normalised on load)
    glm::vec3 irradiance{0.0f};              ///< on a surface facing the sun
    float angular_radius_degrees = 0.27f;
};

/// Environment radiance for rays that leave the scene. Gradient: linear in the direction's y
/// from horizon to zenith above, and from horizon to ground below.
struct Sky {
    enum class Type { none, constant, gradient };
    Type type = Type::none;
    glm::vec3 zenith{0.0f};   ///< the constant radiance for Type::constant
    glm::vec3 horizon{0.0f};
    glm::vec3 ground{0.0f};

    bool active() const { return type != Type::none; }
    glm::vec3 radiance(const glm::vec3& unit_dir) const {
        switch (type) {
            case Type::none: return glm::vec3(0.0f);
            case Type::constant: return zenith;
            case Type::gradient: break;
        }
        const float t = std::clamp(unit_dir.y, -1.0f, 1.0f);
        return t >= 0.0f ? horizon + (zenith - horizon) * t : horizon + (ground - horizon) * (-t);
    }
};

struct Box {
    glm::vec3 min{0.0f};
    glm::vec3 max{0.0f};

    bool empty() const { return !(min.x < max.x && min.y < max.y && min.z < max.z); }
    bool contains(const glm::vec3& p) const {
        return p.x >= min.x && p.y >= min.y && p.z >= min.z && p.x <= max.x && p.y <= max.y &&
               p.z <= max.z;
    }
    glm::vec3 extent() const { return max - min; }
};

/// How probes (and ground-truth points) are baked. With the defaults the relative noise (standard
/// error of the mean radiance) on the built-in Cornell box averages under 0.5% over a grid of
/// probes (0.33% on a 4 x 4 x 4 grid; shadowed corners reach 1.2%); tests/test_bake.cpp checks it.
struct BakeSettings {
    int samples = 32768;           ///< directions per probe (each starts one path)
    int batches = 16;              ///< independent randomisations used for the noise estimate
    int bounces = 3;               ///< surface interactions per path (0 = direct light only)
    int russian_roulette_depth = 2;  ///< roulette starts after this many bounces
    bool indirect_only = false;    ///< drop light that reaches the probe without a bounce
    std::uint64_t seed = 1;
    float validity_threshold = 0.25f;  ///< back-face hit fraction above which a probe is invalid
    bool virtual_offset = false;       ///< move invalid probes out along the back-face direction
    float virtual_offset_bias = 0.0f;  ///< extra push past the back face; 0 = 1e-3 x scene diagonal
    /// Adaptive sampling: when above 0, a probe traces batches of samples / batches paths until
    /// its relative noise (the standard error across its batches) is at most this, from
    /// `batches` batches (the minimum, so that the estimate means something) to max_samples.
    /// The batches and the stopping rule depend on the probe's own numbers only.
    double noise_target = 0.0;
    int max_samples = 0;  ///< adaptive: the most paths per probe; 0 = 8 x samples
};

/// A triangle soup with per-triangle material indices, lights and volumes.
struct Scene {
    std::string name;
    std::vector<glm::vec3> vertices;
    std::vector<glm::uvec3> triangles;
    std::vector<std::uint32_t> triangle_material;
    std::vector<Material> materials;
    std::vector<PointLight> point_lights;
    std::vector<SpotLight> spot_lights;
    std::vector<SunLight> sun_lights;
    Sky sky;
    std::vector<Box> probe_volumes;       ///< where dense probes are placed (placement layer)
    std::vector<Box> evaluation_volumes;  ///< where EPs are scattered (placement layer)
    BakeSettings bake;

    std::uint32_t add_material(const Material& m) {
        materials.push_back(m);
        return static_cast<std::uint32_t>(materials.size() - 1);
    }
    std::uint32_t add_vertex(const glm::vec3& p) {
        vertices.push_back(p);
        return static_cast<std::uint32_t>(vertices.size() - 1);
    }
    void add_triangle(std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t material) {
        triangles.emplace_back(a, b, c);
        triangle_material.push_back(material);
    }
    /// A planar quad a-b-c-d (counter-clockwise seen from its front) as two triangles.
    void add_quad(const glm::vec3& a, const glm::vec3& b, const glm::vec3& c, const glm::vec3& d,
                  std::uint32_t material) {
        const std::uint32_t ia = add_vertex(a), ib = add_vertex(b), ic = add_vertex(c),
                            id = add_vertex(d);
        add_triangle(ia, ib, ic, material);
        add_triangle(ia, ic, id, material);
    }
    /// An emitting quad light: corner + s*edge1 + t*edge2, emitting towards edge1 x edge2.
    void add_quad_light(const glm::vec3& corner, const glm::vec3& edge1, const glm::vec3& edge2,
                        const glm::vec3& radiance, const std::string& name = "quad_light") {
        const std::uint32_t m = add_material({name, glm::vec3(0.0f), radiance});
        add_quad(corner, corner + edge1, corner + edge1 + edge2, corner + edge2, m);
    }

    /// Bounds of the triangles (empty box when there are none).
    Box bounds() const {
        Box b{glm::vec3(std::numeric_limits<float>::max()),
              glm::vec3(std::numeric_limits<float>::lowest())};
        for (const auto& t : triangles)
            for (int k = 0; k < 3; ++k) {
                b.min = glm::min(b.min, vertices[t[k]]);
                b.max = glm::max(b.max, vertices[t[k]]);
            }
        if (triangles.empty()) b = Box{};
        return b;
    }
    glm::vec3 normal(std::size_t triangle) const {
        const auto& t = triangles[triangle];
        return glm::cross(vertices[t[1]] - vertices[t[0]], vertices[t[2]] - vertices[t[0]]);
    }
    bool has_lights() const {
        if (!point_lights.empty() || !spot_lights.empty() || !sun_lights.empty() || sky.active())
            return true;
        for (const auto& m : materials)
            if (m.emission.x > 0.0f || m.emission.y > 0.0f || m.emission.z > 0.0f) return true;
        return false;
    }
};

/// A 64-bit hash of everything that a placement and a bake of the scene read: geometry,
/// materials, lights, sky, volumes and bake settings (not the name). Two scenes with one hash
/// bake alike; `probeplace merge` and `run --dense` compare it to tell a bake's scene from an
/// edited one.
inline std::uint64_t content_hash(const Scene& s) {
    std::uint64_t h = 0x6A09E667F3BCC908ull;
    const auto word = [&h](std::uint64_t v) {
        // SplitMix64's finaliser on each word, chained: any change of a bit changes the hash.
        std::uint64_t x = (h ^ v) + 0x9E3779B97F4A7C15ull;
        x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
        x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
        h = x ^ (x >> 31);
    };
    const auto real = [&](float f) {
        std::uint32_t bits;
        std::memcpy(&bits, &f, sizeof bits);
        word(bits);
    };
    const auto vec = [&](const glm::vec3& v) { real(v.x); real(v.y); real(v.z); };
    word(s.vertices.size());
    for (const auto& v : s.vertices) vec(v);
    word(s.triangles.size());
    for (std::size_t i = 0; i < s.triangles.size(); ++i) {
        word(s.triangles[i].x); word(s.triangles[i].y); word(s.triangles[i].z);
        word(i < s.triangle_material.size() ? s.triangle_material[i] : ~0ull);
    }
    word(s.materials.size());
    for (const auto& m : s.materials) { vec(m.albedo); vec(m.emission); }
    word(s.point_lights.size());
    for (const auto& l : s.point_lights) { vec(l.position); vec(l.intensity); }
    word(s.spot_lights.size());
    for (const auto& l : s.spot_lights) { vec(l.position); vec(l.direction); vec(l.intensity); real(l.inner_angle_degrees); real(l.outer_angle_degrees); }
    word(s.sun_lights.size());
    for (const auto& l : s.sun_lights) { vec(l.direction); vec(l.irradiance); real(l.angular_radius_degrees); }
    word(static_cast<std::uint64_t>(s.sky.type)); vec(s.sky.zenith); vec(s.sky.horizon); vec(s.sky.ground);
    for (const auto* boxes : {&s.probe_volumes, &s.evaluation_volumes}) {
        word(boxes->size());
        for (const auto& b : *boxes) { vec(b.min); vec(b.max); }
    }
    const BakeSettings& b = s.bake;
    for (const std::uint64_t v : {std::uint64_t(b.samples), std::uint64_t(b.batches), std::uint64_t(b.bounces),
                                  std::uint64_t(b.russian_roulette_depth), std::uint64_t(b.indirect_only), b.seed,
                                  std::uint64_t(b.virtual_offset), std::uint64_t(b.max_samples)})
        word(v);
    real(b.validity_threshold); real(b.virtual_offset_bias);
    std::uint64_t target;
    std::memcpy(&target, &b.noise_target, sizeof target);
    word(target);
    return h;
}

}  // namespace probeplace
