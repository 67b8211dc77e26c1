/// @file
/// @brief Built-in scenes generated in code from published figures: `cornell-box`, `two-rooms`
/// (the light-leak case) and `courtyard` (open, sun and sky). GLM only.
#pragma once

#include <string>
#include <vector>

#include <glm/geometric.hpp>

#include "probeplace/core/error.hpp"
#include "probeplace/scene/scene.hpp"

namespace probeplace {
namespace detail {

/// Adds quad a-b-c-d (a planar convex polygon in either winding) with its front towards `target`
/// when `facing` is true, away from it otherwise. Saves hand-checking every winding.
inline void add_oriented_quad(Scene& s, glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d,
                              std::uint32_t material, const glm::vec3& target, bool facing = true) {
    const glm::vec3 n = glm::cross(b - a, c - a);
    const glm::vec3 centre = (a + b + c + d) * 0.25f;
    if ((glm::dot(n, target - centre) > 0.0f) != facing) std::swap(b, d);
    s.add_quad(a, b, c, d, material);
}

/// An axis-aligned box with outward fronts (a solid), optionally without its bottom face.
inline void add_box(Scene& s, const glm::vec3& lo, const glm::vec3& hi, std::uint32_t material,
                    bool bottom = true) {
    const glm::vec3 c = (lo + hi) * 0.5f;
    const auto p = [&](int i) {
        return glm::vec3(i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z);
    };
    add_oriented_quad(s, p(0), p(1), p(3), p(2), material, c, false);  // z = lo
    add_oriented_quad(s, p(4), p(5), p(7), p(6), material, c, false);  // z = hi
    add_oriented_quad(s, p(0), p(1), p(5), p(4), material, c, false);  // y = lo
    add_oriented_quad(s, p(2), p(3), p(7), p(6), material, c, false);  // y = hi
    add_oriented_quad(s, p(0), p(2), p(6), p(4), material, c, false);  // x = lo
    add_oriented_quad(s, p(1), p(3), p(7), p(5), material, c, false);  // x = hi
    if (!bottom) {  // drop the y = lo quad (two triangles, added third)
        const auto first = s.triangles.end() - 8;
        s.triangles.erase(first, first + 2);
        s.triangle_material.erase(s.triangle_material.end() - 8, s.triangle_material.end() - 6);
    }
}

inline const glm::vec3 kCornellRed{0.63f, 0.065f, 0.05f};
inline const glm::vec3 kCornellGreen{0.14f, 0.45f, 0.091f};
inline const glm::vec3 kCornellWhite{0.725f, 0.71f, 0.68f};

}  // namespace detail

/// The Cornell box from Cornell's published measurements
/// (https://www.graphics.cornell.edu/online/box/data.html, millimetres) mapped to the frame of
/// McGuire's OBJ: scaled by 1/278 (about 2 units wide), Y up, the open side towards +Z, the red
/// wall at x = -1. The light is the 130 x 105 mm opening (0.47 x 0.38 units) with emission
/// (17, 12, 4) and Kd 0.78; walls use the commonly used RGB albedos.
inline Scene cornell_box() {
    Scene s;
    s.name = "cornell-box";
    const float k = 1.0f / 278.0f;
    const auto P = [k](float x, float y, float z) { return glm::vec3((278.0f - x) * k, y * k, (279.6f - z) * k); };
    const glm::vec3 inside = P(278.0f, 274.4f, 279.6f);
    const auto white = s.add_material({"white", detail::kCornellWhite, glm::vec3(0.0f)});
    const auto red = s.add_material({"red", detail::kCornellRed, glm::vec3(0.0f)});
    const auto green = s.add_material({"green", detail::kCornellGreen, glm::vec3(0.0f)});
    const auto light = s.add_material({"light", glm::vec3(0.78f), glm::vec3(17.0f, 12.0f, 4.0f)});
    using detail::add_oriented_quad;
    add_oriented_quad(s, P(552.8f, 0, 0), P(0, 0, 0), P(0, 0, 559.2f), P(549.6f, 0, 559.2f), white, inside);
    add_oriented_quad(s, P(549.6f, 0, 559.2f), P(0, 0, 559.2f), P(0, 548.8f, 559.2f), P(556, 548.8f, 559.2f),
                      white, inside);
    add_oriented_quad(s, P(0, 0, 559.2f), P(0, 0, 0), P(0, 548.8f, 0), P(0, 548.8f, 559.2f), green, inside);
    add_oriented_quad(s, P(552.8f, 0, 0), P(549.6f, 0, 559.2f), P(556, 548.8f, 559.2f), P(556, 548.8f, 0), red,
                      inside);
    // Ceiling around the light's opening (x 213..343, z 227..332), and the light in it.
    const float y = 548.8f;
    add_oriented_quad(s, P(556, y, 0), P(0, y, 0), P(0, y, 227), P(556, y, 227), white, inside);
    add_oriented_quad(s, P(556, y, 332), P(0, y, 332), P(0, y, 559.2f), P(556, y, 559.2f), white, inside);
    add_oriented_quad(s, P(213, y, 227), P(0, y, 227), P(0, y, 332), P(213, y, 332), white, inside);
    add_oriented_quad(s, P(556, y, 227), P(343, y, 227), P(343, y, 332), P(556, y, 332), white, inside);
    add_oriented_quad(s, P(343, y, 227), P(343, y, 332), P(213, y, 332), P(213, y, 227), light, inside);
    // The blocks (published vertices; no bottoms), fronts outwards.
    const auto block = [&](const glm::vec3 (&top)[4], float height) {
        glm::vec3 centre(0.0f);
        for (const auto& t : top) centre += t;
        centre = centre * 0.25f;
        const glm::vec3 mid(centre.x, height * 0.5f, centre.z);
        add_oriented_quad(s, P(top[0].x, height, top[0].z), P(top[1].x, height, top[1].z),
                          P(top[2].x, height, top[2].z), P(top[3].x, height, top[3].z), white,
                          P(mid.x, mid.y, mid.z), false);
        for (int i = 0; i < 4; ++i) {
            const glm::vec3& a = top[i];
            const glm::vec3& b = top[(i + 1) % 4];
            add_oriented_quad(s, P(a.x, 0, a.z), P(a.x, height, a.z), P(b.x, height, b.z), P(b.x, 0, b.z), white,
                              P(mid.x, mid.y, mid.z), false);
        }
    };
    const glm::vec3 short_top[4] = {{130, 0, 65}, {82, 0, 225}, {240, 0, 272}, {290, 0, 114}};
    const glm::vec3 tall_top[4] = {{423, 0, 247}, {265, 0, 296}, {314, 0, 456}, {472, 0, 406}};
    block(short_top, 165.0f);
    block(tall_top, 330.0f);
    s.probe_volumes.push_back({glm::vec3(-0.95f, 0.05f, -0.95f), glm::vec3(0.95f, 1.92f, 0.95f)});
    s.evaluation_volumes = s.probe_volumes;
    return s;
}

/// Two 4 x 3 x 5 rooms side by side (x < 0 and x > 0), joined by a 1 x 2.1 doorway in a 0.1 thick
/// wall. Only the left room is lit (a 1 x 1 ceiling quad light); its far wall is red, the right
/// room's far wall is green. Probes on either side of the thin wall see different light: the
/// light-leak case for interpolation across the wall.
inline Scene two_rooms() {
    Scene s;
    s.name = "two-rooms";
    const auto white = s.add_material({"white", detail::kCornellWhite, glm::vec3(0.0f)});
    const auto red = s.add_material({"red", detail::kCornellRed, glm::vec3(0.0f)});
    const auto green = s.add_material({"green", detail::kCornellGreen, glm::vec3(0.0f)});
    const glm::vec3 lo(-4.0f, 0.0f, -2.5f), hi(4.0f, 3.0f, 2.5f);
    const glm::vec3 centre = (lo + hi) * 0.5f;
    const auto corner = [&](int i) {
        return glm::vec3(i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z);
    };
    using detail::add_oriented_quad;
    add_oriented_quad(s, corner(0), corner(1), corner(5), corner(4), white, centre);  // floor
    add_oriented_quad(s, corner(2), corner(3), corner(7), corner(6), white, centre);  // ceiling
    add_oriented_quad(s, corner(0), corner(1), corner(3), corner(2), white, centre);  // z = lo
    add_oriented_quad(s, corner(4), corner(5), corner(7), corner(6), white, centre);  // z = hi
    add_oriented_quad(s, corner(0), corner(2), corner(6), corner(4), red, centre + glm::vec3(-2, 0, 0));
    add_oriented_quad(s, corner(1), corner(3), corner(7), corner(5), green, centre + glm::vec3(2, 0, 0));
    const float t = 0.05f, door_half = 0.5f, door_height = 2.1f;
    detail::add_box(s, {-t, 0.0f, lo.z}, {t, hi.y, -door_half}, white);
    detail::add_box(s, {-t, 0.0f, door_half}, {t, hi.y, hi.z}, white);
    detail::add_box(s, {-t, door_height, -door_half}, {t, hi.y, door_half}, white);
    s.add_quad_light({-2.5f, 2.99f, -0.5f}, {1.0f, 0.0f, 0.0f}, {0.0f, 0.0f, 1.0f},
                     glm::vec3(15.0f, 13.5f, 11.25f), "ceiling_light");
    s.probe_volumes.push_back({glm::vec3(-3.85f, 0.15f, -2.35f), glm::vec3(3.85f, 2.85f, 2.35f)});
    s.evaluation_volumes = s.probe_volumes;
    return s;
}

/// An open courtyard: a 24 x 24 ground, a house, a long wall and a roofed pavilion, lit by a sun
/// (Sponza's benchmark sun: direction (-0.3, -1, -0.15), 0.27 degrees) and a gradient sky.
inline Scene courtyard() {
    Scene s;
    s.name = "courtyard";
    const auto ground = s.add_material({"ground", glm::vec3(0.45f, 0.42f, 0.38f), glm::vec3(0.0f)});
    const auto plaster = s.add_material({"plaster", glm::vec3(0.8f, 0.75f, 0.65f), glm::vec3(0.0f)});
    const auto brick = s.add_material({"brick", glm::vec3(0.55f, 0.2f, 0.12f), glm::vec3(0.0f)});
    const auto stone = s.add_material({"stone", glm::vec3(0.5f, 0.52f, 0.55f), glm::vec3(0.0f)});
    detail::add_oriented_quad(s, {-12, 0, -12}, {12, 0, -12}, {12, 0, 12}, {-12, 0, 12}, ground, {0, 1, 0});
    detail::add_box(s, {-9.0f, 0.0f, -9.0f}, {-3.0f, 5.0f, -5.0f}, plaster, false);
    detail::add_box(s, {2.0f, 0.0f, -9.5f}, {9.0f, 3.0f, -9.1f}, brick, false);
    for (float x : {3.0f, 7.0f})
        for (float z : {1.0f, 5.0f}) detail::add_box(s, {x - 0.2f, 0.0f, z - 0.2f}, {x + 0.2f, 3.0f, z + 0.2f}, stone, false);
    detail::add_box(s, {2.5f, 3.0f, 0.5f}, {7.5f, 3.3f, 5.5f}, stone);
    s.sun_lights.push_back({glm::normalize(glm::vec3(-0.3f, -1.0f, -0.15f)), 8.0f * glm::vec3(1.0f, 0.93f, 0.82f), 0.27f});
    s.sky.type = Sky::Type::gradient;
    s.sky.zenith = {0.25f, 0.4f, 0.8f};
    s.sky.horizon = {0.6f, 0.7f, 0.85f};
    s.sky.ground = {0.2f, 0.18f, 0.15f};
    s.probe_volumes.push_back({glm::vec3(-10.0f, 0.25f, -10.0f), glm::vec3(10.0f, 6.0f, 10.0f)});
    s.evaluation_volumes = s.probe_volumes;
    return s;
}

inline std::vector<std::string> builtin_scene_names() { return {"cornell-box", "two-rooms", "courtyard"}; }

/// The built-in scene of that name; InputError listing the names otherwise.
inline Scene builtin_scene(const std::string& name) {
    if (name == "cornell-box") return cornell_box();
    if (name == "two-rooms") return two_rooms();
    if (name == "courtyard") return courtyard();
    throw InputError("unknown built-in scene '" + name + "' (known: cornell-box, two-rooms, courtyard)");
}

}  // namespace probeplace
