/// @file
/// @brief The scene description file `probeplace/scene@1` (JSON): meshes with transforms, unit
/// scale, lights, sky, probe and EP volumes, bake settings. Schema in docs/scene.md.
///
/// Every object rejects unknown keys, naming the file and the JSON pointer of the key; mesh
/// paths are relative to the scene file's folder.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <glm/ext/matrix_transform.hpp>
#include <glm/mat4x4.hpp>
#include <nlohmann/json.hpp>

#include "probeplace/io/probe_set.hpp"
#include "probeplace/scene/builtin.hpp"
#include "probeplace/scene/gltf_loader.hpp"
#include "probeplace/scene/mesh_loader.hpp"
#include "probeplace/scene/scene.hpp"

namespace probeplace {

inline constexpr const char* kSceneFormat = "probeplace/scene@1";

/// A scene file after loading: the scene and what the loaders warned about.
struct LoadedScene {
    Scene scene;
    std::vector<std::string> warnings;
};

namespace detail {

inline glm::mat4 mesh_transform(const JsonReader& r, const nlohmann::json& m, const std::string& p) {
    if (m.contains("transform")) {
        if (m.contains("translate") || m.contains("rotate") || m.contains("scale"))
            r.fail(p + "/transform", "give either \"transform\" or translate/rotate/scale, not both");
        const auto& t = r.array(m["transform"], p + "/transform");
        if (t.size() != 16) r.fail(p + "/transform", "expected 16 numbers (a row-major 4x4 matrix), got " + r.show(t));
        glm::mat4 out;
        for (int row = 0; row < 4; ++row)
            for (int col = 0; col < 4; ++col)
                out[col][row] = r.number(t[static_cast<std::size_t>(row * 4 + col)],
                                         p + "/transform/" + std::to_string(row * 4 + col));
        return out;
    }
    glm::mat4 out(1.0f);
    if (m.contains("translate")) out = glm::translate(out, r.vec3(m["translate"], p + "/translate"));
    if (m.contains("rotate")) {  // degrees about X, then Y, then Z: R = Rz Ry Rx
        const glm::vec3 a = glm::radians(r.vec3(m["rotate"], p + "/rotate"));
        out = glm::rotate(out, a.z, glm::vec3(0, 0, 1));
        out = glm::rotate(out, a.y, glm::vec3(0, 1, 0));
        out = glm::rotate(out, a.x, glm::vec3(1, 0, 0));
    }
    if (m.contains("scale")) {
        const auto& s = m["scale"];
        const glm::vec3 v = s.is_number() ? glm::vec3(r.number(s, p + "/scale")) : r.vec3(s, p + "/scale");
        if (v.x == 0.0f || v.y == 0.0f || v.z == 0.0f) r.fail(p + "/scale", "must not be zero, got " + r.show(s));
        out = glm::scale(out, v);
    }
    return out;
}

inline glm::vec3 non_negative_rgb(const JsonReader& r, const nlohmann::json& j, const std::string& p) {
    const glm::vec3 c = r.vec3(j, p);
    if (c.x < 0.0f || c.y < 0.0f || c.z < 0.0f) r.fail(p, "a colour must not be negative, got " + r.show(j));
    return c;
}

inline glm::vec3 unit_direction(const JsonReader& r, const nlohmann::json& j, const std::string& p) {
    const glm::vec3 d = r.vec3(j, p);
    const float n = glm::length(d);
    if (!(n > 0.0f)) r.fail(p, "a direction must not be zero, got " + r.show(j));
    return d / n;
}

inline std::vector<Box> boxes(const JsonReader& r, const nlohmann::json& j, const std::string& p) {
    std::vector<Box> out;
    r.array(j, p);
    for (std::size_t i = 0; i < j.size(); ++i) {
        const std::string q = p + "/" + std::to_string(i);
        r.only_keys(j[i], q, {"min", "max"});
        if (!j[i].contains("min") || !j[i].contains("max")) r.fail(q, "a box needs \"min\" and \"max\"");
        Box b{r.vec3(j[i]["min"], q + "/min"), r.vec3(j[i]["max"], q + "/max")};
        if (b.empty()) r.fail(q, "empty box: min must be below max on every axis, got " + r.show(j[i]));
        out.push_back(b);
    }
    return out;
}

inline void parse_light(const JsonReader& r, const nlohmann::json& l, const std::string& p, Scene& s) {
    if (!l.is_object() || !l.contains("type")) r.fail(p, "a light needs a \"type\"");
    const std::string type = r.string(l["type"], p + "/type");
    const auto need = [&](const char* key) -> const nlohmann::json& {
        if (!l.contains(key)) r.fail(p, std::string("a ") + type + " light needs \"" + key + "\"");
        return l[key];
    };
    if (type == "point") {
        r.only_keys(l, p, {"type", "position", "intensity"});
        s.point_lights.push_back({r.vec3(need("position"), p + "/position"),
                                  non_negative_rgb(r, need("intensity"), p + "/intensity")});
    } else if (type == "spot") {
        r.only_keys(l, p, {"type", "position", "direction", "intensity", "inner_angle", "outer_angle"});
        SpotLight spot;
        spot.position = r.vec3(need("position"), p + "/position");
        spot.direction = unit_direction(r, need("direction"), p + "/direction");
        spot.intensity = non_negative_rgb(r, need("intensity"), p + "/intensity");
        if (l.contains("inner_angle")) spot.inner_angle_degrees = r.number(l["inner_angle"], p + "/inner_angle");
        if (l.contains("outer_angle")) spot.outer_angle_degrees = r.number(l["outer_angle"], p + "/outer_angle");
        if (!(spot.inner_angle_degrees >= 0.0f && spot.inner_angle_degrees <= spot.outer_angle_degrees &&
              spot.outer_angle_degrees <= 180.0f))
            r.fail(p, "need 0 <= inner_angle <= outer_angle <= 180 degrees");
        s.spot_lights.push_back(spot);
    } else if (type == "sun" || type == "directional") {
        r.only_keys(l, p, {"type", "direction", "irradiance", "angular_radius"});
        SunLight sun;
        sun.direction = unit_direction(r, need("direction"), p + "/direction");
        sun.irradiance = non_negative_rgb(r, need("irradiance"), p + "/irradiance");
        if (l.contains("angular_radius")) sun.angular_radius_degrees = r.number(l["angular_radius"], p + "/angular_radius");
        if (!(sun.angular_radius_degrees >= 0.0f && sun.angular_radius_degrees < 45.0f))
            r.fail(p + "/angular_radius", "expected degrees in [0, 45), got " + r.show(l["angular_radius"]));
        s.sun_lights.push_back(sun);
    } else if (type == "quad") {
        r.only_keys(l, p, {"type", "corner", "edge1", "edge2", "radiance"});
        const glm::vec3 e1 = r.vec3(need("edge1"), p + "/edge1"), e2 = r.vec3(need("edge2"), p + "/edge2");
        if (!(glm::length(glm::cross(e1, e2)) > 0.0f)) r.fail(p, "edge1 and edge2 must span a non-zero area");
        s.add_quad_light(r.vec3(need("corner"), p + "/corner"), e1, e2,
                         non_negative_rgb(r, need("radiance"), p + "/radiance"));
    } else {
        r.fail(p + "/type", "unknown light type \"" + type + "\" (point, spot, sun, quad)");
    }
}

inline void parse_bake_settings(const JsonReader& r, const nlohmann::json& b, const std::string& p,
                                BakeSettings& out) {
    r.only_keys(b, p, {"samples", "batches", "bounces", "russian_roulette_depth", "indirect_only", "seed",
                       "validity_threshold", "virtual_offset", "virtual_offset_bias"});
    if (b.contains("samples")) out.samples = static_cast<int>(r.integer(b["samples"], p + "/samples", 1, 1 << 24));
    if (b.contains("batches")) out.batches = static_cast<int>(r.integer(b["batches"], p + "/batches", 2, 1024));
    if (b.contains("bounces")) out.bounces = static_cast<int>(r.integer(b["bounces"], p + "/bounces", 0, 64));
    if (b.contains("russian_roulette_depth"))
        out.russian_roulette_depth =
            static_cast<int>(r.integer(b["russian_roulette_depth"], p + "/russian_roulette_depth", 0, 64));
    if (b.contains("indirect_only")) out.indirect_only = r.boolean(b["indirect_only"], p + "/indirect_only");
    if (b.contains("seed"))
        out.seed = static_cast<std::uint64_t>(r.integer(b["seed"], p + "/seed", 0, INT64_MAX));
    if (b.contains("validity_threshold")) {
        out.validity_threshold = r.number(b["validity_threshold"], p + "/validity_threshold");
        if (!(out.validity_threshold >= 0.0f && out.validity_threshold <= 1.0f))
            r.fail(p + "/validity_threshold", "expected a fraction in [0, 1], got " + r.show(b["validity_threshold"]));
    }
    if (b.contains("virtual_offset")) out.virtual_offset = r.boolean(b["virtual_offset"], p + "/virtual_offset");
    if (b.contains("virtual_offset_bias")) {
        out.virtual_offset_bias = r.number(b["virtual_offset_bias"], p + "/virtual_offset_bias");
        if (out.virtual_offset_bias < 0.0f) r.fail(p + "/virtual_offset_bias", "must not be negative");
    }
    if (out.samples < out.batches)
        r.fail(p + "/samples", "must be at least \"batches\" (" + std::to_string(out.batches) + ")");
}

}  // namespace detail

/// Whether `path` names a mesh or glTF file (by its extension) rather than a scene description.
inline bool is_mesh_file(const std::string& path) {
    const std::string ext = detail::lower_extension(path);
    return ext == "obj" || ext == "ply" || ext == "off" || ext == "stl" || ext == "om" || ext == "gltf" || ext == "glb";
}

/// Appends a mesh file to `scene`: glTF (`.gltf`, `.glb`) through load_gltf, every other format
/// through load_mesh.
inline MeshLoadReport load_scene_mesh(const std::string& path, Scene& scene, const glm::mat4& transform = glm::mat4(1.0f),
                                      const DecodeLimits& limits = {}) {
    const std::string ext = detail::lower_extension(path);
    if (ext == "gltf" || ext == "glb") return load_gltf(path, scene, transform, limits);
    return load_mesh(path, scene, transform, limits);
}

/// Parses a scene description. `file` names it in errors; mesh paths are relative to `folder`.
inline LoadedScene parse_scene(const std::string& text, const std::string& file, const std::string& folder,
                               const DecodeLimits& limits = {}) {
    detail::JsonReader r{file};
    nlohmann::json j = r.parse(text);
    r.only_keys(j, "", {"format", "name", "builtin", "unit_scale", "meshes", "lights", "sky", "probe_volumes",
                        "evaluation_volumes", "bake"});
    if (j.contains("format") && j["format"] != kSceneFormat)
        r.fail("/format", std::string("expected \"") + kSceneFormat + "\", got " + r.show(j["format"]));
    LoadedScene out;
    Scene& s = out.scene;
    if (j.contains("builtin")) {
        try {
            s = builtin_scene(r.string(j["builtin"], "/builtin"));
        } catch (const InputError& e) {
            r.fail("/builtin", e.what());
        }
    }
    if (j.contains("name")) s.name = r.string(j["name"], "/name");
    float unit_scale = 1.0f;
    if (j.contains("unit_scale")) {
        unit_scale = r.number(j["unit_scale"], "/unit_scale");
        if (!(unit_scale > 0.0f)) r.fail("/unit_scale", "must be positive, got " + r.show(j["unit_scale"]));
    }
    if (j.contains("meshes")) {
        r.array(j["meshes"], "/meshes");
        for (std::size_t i = 0; i < j["meshes"].size(); ++i) {
            const std::string p = "/meshes/" + std::to_string(i);
            const auto& m = j["meshes"][i];
            r.only_keys(m, p, {"file", "transform", "translate", "rotate", "scale"});
            if (!m.contains("file")) r.fail(p, "a mesh needs \"file\"");
            const std::string& name = r.string(m["file"], p + "/file");
            const std::string path = !name.empty() && name[0] == '/' ? name : folder + name;
            const glm::mat4 transform =
                detail::mesh_transform(r, m, p) * glm::scale(glm::mat4(1.0f), glm::vec3(unit_scale));
            try {
                auto report = load_scene_mesh(path, s, transform, limits);
                for (auto& w : report.warnings) out.warnings.push_back(std::move(w));
            } catch (const FileError& e) {
                throw FileError(file + ": " + p + "/file: " + e.what());
            }
        }
    }
    if (j.contains("lights")) {
        r.array(j["lights"], "/lights");
        for (std::size_t i = 0; i < j["lights"].size(); ++i)
            detail::parse_light(r, j["lights"][i], "/lights/" + std::to_string(i), s);
    }
    if (j.contains("sky")) {
        const auto& k = j["sky"];
        if (!k.is_object() || !k.contains("type")) r.fail("/sky", "the sky needs a \"type\"");
        const std::string type = r.string(k["type"], "/sky/type");
        if (type == "none") {
            r.only_keys(k, "/sky", {"type"});
            s.sky = Sky{};
        } else if (type == "constant") {
            r.only_keys(k, "/sky", {"type", "radiance"});
            if (!k.contains("radiance")) r.fail("/sky", "a constant sky needs \"radiance\"");
            s.sky.type = Sky::Type::constant;
            s.sky.zenith = detail::non_negative_rgb(r, k["radiance"], "/sky/radiance");
        } else if (type == "gradient") {
            r.only_keys(k, "/sky", {"type", "zenith", "horizon", "ground"});
            for (const char* key : {"zenith", "horizon", "ground"})
                if (!k.contains(key)) r.fail("/sky", std::string("a gradient sky needs \"") + key + "\"");
            s.sky.type = Sky::Type::gradient;
            s.sky.zenith = detail::non_negative_rgb(r, k["zenith"], "/sky/zenith");
            s.sky.horizon = detail::non_negative_rgb(r, k["horizon"], "/sky/horizon");
            s.sky.ground = detail::non_negative_rgb(r, k["ground"], "/sky/ground");
        } else {
            r.fail("/sky/type", "unknown sky type \"" + type + "\" (none, constant, gradient)");
        }
    }
    if (j.contains("probe_volumes")) s.probe_volumes = detail::boxes(r, j["probe_volumes"], "/probe_volumes");
    if (j.contains("evaluation_volumes"))
        s.evaluation_volumes = detail::boxes(r, j["evaluation_volumes"], "/evaluation_volumes");
    if (j.contains("bake")) detail::parse_bake_settings(r, j["bake"], "/bake", s.bake);
    if (s.triangles.empty() && !s.sky.active() && s.point_lights.empty() && s.spot_lights.empty() &&
        s.sun_lights.empty())
        r.fail("", "the scene has no geometry and no light");
    return out;
}

/// Reads a scene description file (see parse_scene), or a mesh or glTF file given alone (a
/// scene of that file, with its own lights and emission, and the default volumes).
inline LoadedScene read_scene(const std::string& path, const DecodeLimits& limits = {}) {
    if (!is_mesh_file(path)) return parse_scene(read_file(path), path, detail::folder_of(path), limits);
    LoadedScene out;
    out.scene.name = path;
    MeshLoadReport report = load_scene_mesh(path, out.scene, glm::mat4(1.0f), limits);
    out.warnings = std::move(report.warnings);
    bool emits = false;
    for (const Material& m : out.scene.materials) emits = emits || m.emission != glm::vec3(0.0f);
    if (!emits && out.scene.point_lights.empty() && out.scene.spot_lights.empty() && out.scene.sun_lights.empty())
        out.warnings.push_back(path + ": holds no light and no emission, so the bake is black; give lights or a sky in a "
                               "scene file (docs/scene.md)");
    return out;
}

}  // namespace probeplace
