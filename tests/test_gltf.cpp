// The glTF 2.0 loader (scene/gltf_loader.hpp): glTFs written here with hand-computed answers
// (node transforms, strips and fans, instancing, a mirrored instance, textures averaged over UV
// footprints, vertex colours, emission strength, punctual lights in glTF's units), bad input
// refused naming the JSON pointer, and the shared Cornell box and Sponza converted by two real
// converters (assimp export, gltfpack) loading as the OBJ does.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>
#include <stb/stb_image_write.h>  // declarations; the implementation is Debian's libstb

#include "probeplace/scene.hpp"
#include "shared_scenes.hpp"

using namespace probeplace;
using nlohmann::json;

namespace {

std::string folder() {
    static const std::string dir = [] {
        const auto d = std::filesystem::temp_directory_path() / ("probeplace_gltf_" + std::to_string(::getpid()));
        std::filesystem::create_directories(d);
        return d.string();
    }();
    return dir;
}

/// The folder goes when the tests end (the converted Sponza is 10 MB).
struct RemoveFolder {
    std::string path = folder();  // its own copy: folder()'s static is gone by the time this goes
    ~RemoveFolder() {
        std::error_code ignored;
        std::filesystem::remove_all(path, ignored);
    }
} remove_folder;

std::string base64(const std::string& bytes) {
    static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    std::size_t i = 0;
    for (; i + 2 < bytes.size(); i += 3) {
        const unsigned v = (unsigned char)bytes[i] << 16 | (unsigned char)bytes[i + 1] << 8 | (unsigned char)bytes[i + 2];
        out += {k[v >> 18], k[(v >> 12) & 63], k[(v >> 6) & 63], k[v & 63]};
    }
    if (i + 1 == bytes.size()) {
        const unsigned v = (unsigned char)bytes[i] << 16;
        out += {k[v >> 18], k[(v >> 12) & 63], '=', '='};
    } else if (i + 2 == bytes.size()) {
        const unsigned v = (unsigned char)bytes[i] << 16 | (unsigned char)bytes[i + 1] << 8;
        out += {k[v >> 18], k[(v >> 12) & 63], k[(v >> 6) & 63], '='};
    }
    return out;
}

/// A glTF under construction: one buffer, views and accessors appended as data goes in.
struct Builder {
    json j = {{"asset", {{"version", "2.0"}}}, {"buffers", json::array()}, {"bufferViews", json::array()},
              {"accessors", json::array()}, {"meshes", json::array()}, {"nodes", json::array()}};
    std::string bin;

    template <class T>
    int accessor(const std::vector<T>& data, int components, int component_type, const char* type) {
        while (bin.size() % 4) bin.push_back('\0');
        const std::size_t offset = bin.size();
        bin.append(reinterpret_cast<const char*>(data.data()), data.size() * sizeof(T));
        j["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", offset}, {"byteLength", data.size() * sizeof(T)}});
        j["accessors"].push_back({{"bufferView", j["bufferViews"].size() - 1}, {"componentType", component_type},
                                  {"count", data.size() / std::size_t(components)}, {"type", type}});
        return int(j["accessors"].size() - 1);
    }
    int positions(const std::vector<float>& p) { return accessor(p, 3, 5126, "VEC3"); }
    std::string write(const std::string& name) {
        json out = j;
        out["buffers"] = json::array({{{"byteLength", bin.size()}, {"uri", "data:application/octet-stream;base64," + base64(bin)}}});
        const std::string path = folder() + "/" + name;
        std::ofstream(path) << out.dump();
        return path;
    }
};

std::string png_2x2(const unsigned char rgb[12]) {
    std::string out;
    stbi_write_png_to_func([](void* ctx, void* data, int size) { static_cast<std::string*>(ctx)->append(static_cast<char*>(data), std::size_t(size)); },
                           &out, 2, 2, 3, rgb, 6);
    return out;
}

float area(const Scene& s, std::size_t t) {
    const auto& tr = s.triangles[t];
    return 0.5f * glm::length(glm::cross(s.vertices[tr.y] - s.vertices[tr.x], s.vertices[tr.z] - s.vertices[tr.x]));
}
glm::vec3 normal(const Scene& s, std::size_t t) {
    const auto& tr = s.triangles[t];
    return glm::normalize(glm::cross(s.vertices[tr.y] - s.vertices[tr.x], s.vertices[tr.z] - s.vertices[tr.x]));
}
float srgb(float c) { return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f); }

int run_tool(const std::string& command) { return std::system((command + " > /dev/null 2>&1").c_str()); }

}  // namespace

TEST(Gltf, NodesModesInstancesMaterialsAndLightsAsComputedByHand) {
    Builder b;
    // A unit right triangle in the xz plane facing +y, as TRIANGLES with uint16 indices.
    const int tri = b.positions({0, 0, 0, 0, 0, 1, 1, 0, 0});
    const int idx16 = b.accessor(std::vector<std::uint16_t>{0, 1, 2}, 1, 5123, "SCALAR");
    // A strip of 4 vertices (two triangles, a unit square in the xy plane facing +z), no indices.
    const int strip = b.positions({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0});
    // A fan of 5 vertices with uint8 indices: three triangles of a quad-and-a-half.
    const int fan = b.positions({0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, -1, 0.5f, 0});
    const int idx8 = b.accessor(std::vector<std::uint8_t>{0, 1, 2, 3, 4}, 1, 5121, "SCALAR");
    const int uv = b.accessor(std::vector<float>{0.1f, 0.1f, 0.2f, 0.1f, 0.1f, 0.2f}, 2, 5126, "VEC2");  // inside the top-left texel
    const int colours = b.accessor(std::vector<float>{0.5f, 0.5f, 0.5f, 1, 1, 1, 1, 1, 1, 0.0f, 0.0f, 0.0f}, 3, 5126, "VEC3");
    const unsigned char texels[12] = {200, 100, 50, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    b.j["images"] = json::array({{{"uri", "data:image/png;base64," + base64(png_2x2(texels))}}});
    b.j["textures"] = json::array({{{"source", 0}}});
    b.j["materials"] = json::array({
        {{"pbrMetallicRoughness", {{"baseColorFactor", {0.5, 1.0, 1.0, 1.0}}, {"baseColorTexture", {{"index", 0}}}}}},
        {{"pbrMetallicRoughness", {{"baseColorFactor", {0.8, 0.6, 0.4, 1.0}}}}},
        {{"emissiveFactor", {1.0, 0.5, 0.25}}, {"extensions", {{"KHR_materials_emissive_strength", {{"emissiveStrength", 4.0}}}}}},
    });
    b.j["meshes"] = json::array({
        {{"primitives", {{{"attributes", {{"POSITION", tri}, {"TEXCOORD_0", uv}}}, {"indices", idx16}, {"material", 0}}}}},
        {{"primitives", {{{"attributes", {{"POSITION", strip}, {"COLOR_0", colours}}}, {"mode", 5}, {"material", 1}},
                         {{"attributes", {{"POSITION", strip}}}, {"mode", 0}}}}},  // POINTS: skipped
        {{"primitives", {{{"attributes", {{"POSITION", fan}}}, {"indices", idx8}, {"mode", 6}, {"material", 2}}}}},
    });
    b.j["extensionsUsed"] = {"KHR_lights_punctual", "KHR_materials_emissive_strength"};
    b.j["extensions"] = {{"KHR_lights_punctual",
                          {{"lights", {{{"type", "point"}, {"intensity", 683.0}, {"color", {1.0, 0.5, 0.25}}},
                                       {{"type", "spot"}, {"intensity", 1366.0}, {"spot", {{"innerConeAngle", 0.2}, {"outerConeAngle", 0.6}}}},
                                       {{"type", "directional"}, {"intensity", 6830.0}}}}}}};
    const double s = std::sqrt(0.5);
    b.j["nodes"] = json::array({
        // 0: a parent moved by (10, 0, 0), rotated 90 degrees about +y (x -> -z, z -> x), children 1..5
        {{"translation", {10, 0, 0}}, {"rotation", {0, s, 0, s}}, {"children", {1, 2, 3, 4, 5, 6}}},
        {{"mesh", 0}, {"scale", {2, 2, 2}}},                      // 1: the textured triangle, doubled
        {{"mesh", 0}, {"scale", {-1, 1, 1}}},                     // 2: the same mesh, mirrored in x
        {{"mesh", 1}, {"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 5, 0, 1}}},  // 3: the strip, up by 5
        {{"mesh", 2}},                                            // 4: the fan
        {{"translation", {0, 3, 0}}, {"extensions", {{"KHR_lights_punctual", {{"light", 0}}}}}},
        {{"translation", {0, 4, 0}}, {"rotation", {-s, 0, 0, s}}, {"children", {7}}, {"extensions", {{"KHR_lights_punctual", {{"light", 1}}}}}},
        {{"extensions", {{"KHR_lights_punctual", {{"light", 2}}}}}},  // 7: the sun, under the spot's rotation
    });
    b.j["scenes"] = json::array({{{"nodes", {0}}}});
    b.j["scene"] = 0;
    const std::string path = b.write("hand.gltf");

    Scene scene;
    const MeshLoadReport r = load_gltf(path, scene);
    ASSERT_EQ(scene.triangles.size(), 1u + 1u + 2u + 3u);
    EXPECT_EQ(r.triangles, 7u);
    ASSERT_EQ(r.warnings.size(), 1u);
    EXPECT_NE(r.warnings[0].find("1 primitives of mode POINTS or LINES were skipped"), std::string::npos) << r.warnings[0];
    // Triangle 0: node 1, (0,0,0) (0,0,2) (2,0,0) rotated (x -> -z, z -> x) and moved: (10,0,0) (12,0,0) (10,0,-2).
    EXPECT_NEAR(glm::distance(scene.vertices[scene.triangles[0].x], glm::vec3(10, 0, 0)), 0.0f, 1e-5f);
    EXPECT_NEAR(glm::distance(scene.vertices[scene.triangles[0].y], glm::vec3(12, 0, 0)), 0.0f, 1e-5f);
    EXPECT_NEAR(glm::distance(scene.vertices[scene.triangles[0].z], glm::vec3(10, 0, -2)), 0.0f, 1e-5f);
    EXPECT_NEAR(area(scene, 0), 2.0f, 1e-5f);
    EXPECT_NEAR(normal(scene, 0).y, 1.0f, 1e-5f);  // (0,0,1) x (1,0,0) faces +y, kept by rotation
    // Triangle 1: the mirrored instance keeps facing +y (the winding flips with the determinant).
    EXPECT_NEAR(area(scene, 1), 0.5f, 1e-5f);
    EXPECT_NEAR(normal(scene, 1).y, 1.0f, 1e-5f);
    // The texture: the UVs lie in the top-left texel (200, 100, 50), sRGB-decoded, times the factor.
    const glm::vec3 textured = scene.materials[scene.triangle_material[0]].albedo;
    EXPECT_NEAR(textured.x, 0.5f * srgb(200 / 255.0f), 1e-4f);
    EXPECT_NEAR(textured.y, srgb(100 / 255.0f), 1e-4f);
    EXPECT_NEAR(textured.z, srgb(50 / 255.0f), 1e-4f);
    // The strip: two triangles, up by 5, in the parent's frame (the square turned to face +x).
    for (std::size_t t : {2u, 3u}) {
        EXPECT_NEAR(area(scene, t), 0.5f, 1e-5f);
        EXPECT_NEAR(std::fabs(normal(scene, t).x), 1.0f, 1e-5f);
        for (int k = 0; k < 3; ++k) EXPECT_GE(scene.vertices[scene.triangles[t][k]].y, 5.0f - 1e-5f);
    }
    EXPECT_NEAR(glm::dot(normal(scene, 2), normal(scene, 3)), 1.0f, 1e-5f);  // a strip keeps one orientation
    // COLOR_0 times the factor: triangle (v0, v1, v2) of the strip averages (0.5+1+1)/3; (v2, v1, v3) averages 2/3.
    EXPECT_NEAR(scene.materials[scene.triangle_material[2]].albedo.x, 0.8f * 2.5f / 3.0f, 1e-5f);
    EXPECT_NEAR(scene.materials[scene.triangle_material[3]].albedo.x, 0.8f * 2.0f / 3.0f, 1e-5f);
    // The fan: three triangles of total area 1 + 0.5 * 1 * 1 (the last one) ... 0.5 + 0.5 + 0.5.
    float fan_area = 0;
    for (std::size_t t = 4; t < 7; ++t) fan_area += area(scene, t);
    EXPECT_NEAR(fan_area, 1.5f, 1e-5f);
    EXPECT_EQ(scene.materials[scene.triangle_material[4]].emission, glm::vec3(4.0f, 2.0f, 1.0f));
    // Lights: candela / 683 -> W/sr, lux / 683 -> W/m^2; positions and directions (-z) through the nodes.
    ASSERT_EQ(scene.point_lights.size(), 1u);
    EXPECT_NEAR(glm::distance(scene.point_lights[0].position, glm::vec3(10, 3, 0)), 0.0f, 1e-5f);
    EXPECT_NEAR(glm::distance(scene.point_lights[0].intensity, glm::vec3(1.0f, 0.5f, 0.25f)), 0.0f, 1e-6f);
    ASSERT_EQ(scene.spot_lights.size(), 1u);
    EXPECT_NEAR(glm::distance(scene.spot_lights[0].intensity, glm::vec3(2.0f)), 0.0f, 1e-6f);
    // The spot's node turns -z to -y (rotation -90 degrees about x), under the parent (no change to y).
    EXPECT_NEAR(scene.spot_lights[0].direction.y, -1.0f, 1e-5f);
    EXPECT_NEAR(scene.spot_lights[0].inner_angle_degrees, 0.2f * 180.0f / 3.14159265f, 1e-3f);
    EXPECT_NEAR(scene.spot_lights[0].outer_angle_degrees, 0.6f * 180.0f / 3.14159265f, 1e-3f);
    ASSERT_EQ(scene.sun_lights.size(), 1u);
    EXPECT_NEAR(scene.sun_lights[0].direction.y, -1.0f, 1e-5f);
    EXPECT_NEAR(glm::distance(scene.sun_lights[0].irradiance, glm::vec3(10.0f)), 0.0f, 1e-5f);
}

TEST(Gltf, BadInputIsRefusedNamingTheFileAndTheJsonPointer) {
    const auto base = [] {
        Builder b;
        const int p = b.positions({0, 0, 0, 1, 0, 0, 0, 1, 0});
        const int i = b.accessor(std::vector<std::uint32_t>{0, 1, 3}, 1, 5125, "SCALAR");
        b.j["meshes"] = json::array({{{"primitives", {{{"attributes", {{"POSITION", p}}}, {"indices", i}}}}}});
        b.j["nodes"] = json::array({{{"mesh", 0}}});
        return b;
    };
    const auto refused = [](const std::string& path, const std::string& needle) {
        Scene s;
        try {
            load_gltf(path, s);
            ADD_FAILURE() << path << " was accepted";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
        } catch (const FileError& e) {
            EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
        }
    };
    refused(base().write("index.gltf"), "index.gltf: /accessors/1: index 2 is 3, beyond the 3 vertices of /meshes/0/primitives/0");
    {
        Builder b = base();
        b.j["accessors"][1]["count"] = 1000;
        refused(b.write("range.gltf"), "range.gltf: ");
    }
    {
        Builder b;
        const int p = b.positions({0, 0, 0, 1, 0, 0, std::nanf(""), 1, 0});
        b.j["meshes"] = json::array({{{"primitives", {{{"attributes", {{"POSITION", p}}}}}}}});
        b.j["nodes"] = json::array({{{"mesh", 0}}});
        refused(b.write("nan.gltf"), "nan.gltf: /accessors/0: position 2 is not finite");
    }
    {
        Builder b = base();
        b.j["extensionsUsed"] = {"KHR_draco_mesh_compression"};
        b.j["extensionsRequired"] = {"KHR_draco_mesh_compression"};
        refused(b.write("draco.gltf"), "draco.gltf: /extensionsRequired: requires the extension KHR_draco_mesh_compression");
    }
    {
        json j = {{"asset", {{"version", "2.0"}}}, {"buffers", {{{"byteLength", 36}, {"uri", "missing.bin"}}}}};
        const std::string path = folder() + "/missing.gltf";
        std::ofstream(path) << j.dump();
        refused(path, "missing.gltf: not a readable glTF 2.0 file");
    }
    {
        Builder b = base();
        b.j["accessors"][1]["count"] = 2;  // fine indices, but an unused optional extension
        b.j["meshes"][0]["primitives"][0].erase("indices");
        b.j["extensionsUsed"] = {"EXT_meshopt_compression"};
        Scene s;
        const MeshLoadReport r = load_gltf(b.write("optional.gltf"), s);
        ASSERT_EQ(r.warnings.size(), 1u);
        EXPECT_NE(r.warnings[0].find("EXT_meshopt_compression, which probeplace ignores"), std::string::npos);
    }
}

// Two independent converters in Debian turn the shared OBJs into glTF: the loaded triangles,
// bounds and area match the OBJ load; albedo and emission too for assimp. gltfpack 0.18's OBJ
// reader keeps textures but drops Kd and Ke (its output has one white material), so its
// materials are not compared.
TEST(Gltf, ConvertedSharedScenesLoadAsTheirObj) {
    for (const std::string relative : {"cornell-box/CornellBox-Original.obj", "sponza/sponza.obj"}) {
        const std::string obj = probeplace_test::shared_scene(relative);
        if (obj.empty()) GTEST_SKIP() << "../shared/scenes is absent";
        Scene reference;
        load_mesh(obj, reference);
        const std::string stem = folder() + "/" + std::filesystem::path(relative).stem().string();
        ASSERT_EQ(run_tool("assimp export " + obj + " " + stem + "_assimp.gltf -fgltf2"), 0) << "assimp (assimp-utils)";
        ASSERT_EQ(run_tool("gltfpack -noq -i " + obj + " -o " + stem + "_gltfpack.glb"), 0) << "gltfpack";
        for (const std::string& converted : {stem + "_assimp.gltf", stem + "_gltfpack.glb"}) {
            Scene s;
            load_gltf(converted, s);
            EXPECT_EQ(s.triangles.size(), reference.triangles.size()) << converted;
            const Box a = s.bounds(), b = reference.bounds();
            EXPECT_LT(glm::distance(a.min, b.min), 1e-3f * glm::length(b.extent())) << converted;
            EXPECT_LT(glm::distance(a.max, b.max), 1e-3f * glm::length(b.extent())) << converted;
            double area_a = 0, area_b = 0;
            glm::dvec3 albedo_a(0), albedo_b(0), emission_a(0), emission_b(0);
            for (std::size_t t = 0; t < s.triangles.size(); ++t) {
                area_a += area(s, t);
                albedo_a += double(area(s, t)) * glm::dvec3(s.materials[s.triangle_material[t]].albedo);
                emission_a += double(area(s, t)) * glm::dvec3(s.materials[s.triangle_material[t]].emission);
            }
            for (std::size_t t = 0; t < reference.triangles.size(); ++t) {
                area_b += area(reference, t);
                albedo_b += double(area(reference, t)) * glm::dvec3(reference.materials[reference.triangle_material[t]].albedo);
                emission_b += double(area(reference, t)) * glm::dvec3(reference.materials[reference.triangle_material[t]].emission);
            }
            EXPECT_NEAR(area_a, area_b, 1e-4 * area_b) << converted;
            if (converted.find("assimp") != std::string::npos) {
                EXPECT_LT(glm::distance(albedo_a / area_a, albedo_b / area_b), 1e-4) << converted;
                EXPECT_LT(glm::distance(emission_a, emission_b), 1e-4 * (1.0 + glm::length(emission_b))) << converted;
                // Triangle by triangle: the same albedo multiset, weighted by area.
                std::map<std::tuple<int, int, int>, double> by_a, by_b;
                const auto key = [](const glm::vec3& c) {
                    return std::make_tuple(int(std::lround(c.x * 1e4)), int(std::lround(c.y * 1e4)), int(std::lround(c.z * 1e4)));
                };
                for (std::size_t t = 0; t < s.triangles.size(); ++t) by_a[key(s.materials[s.triangle_material[t]].albedo)] += area(s, t);
                for (std::size_t t = 0; t < reference.triangles.size(); ++t)
                    by_b[key(reference.materials[reference.triangle_material[t]].albedo)] += area(reference, t);
                ASSERT_EQ(by_a.size(), by_b.size()) << converted;
                for (const auto& [k, v] : by_b) EXPECT_NEAR(by_a[k], v, 1e-4 * area_b) << converted;
            }
        }
    }
}
