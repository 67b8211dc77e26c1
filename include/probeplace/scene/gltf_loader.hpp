/// @file
/// @brief Loads glTF 2.0 scenes (`.gltf` with external or data-URI buffers and images, `.glb`)
/// into a Scene through tinygltf (Debian's libtinygltf-dev; CMake target TinyGLTF::TinyGLTF).
///
/// What is read (docs/scene.md, "glTF"):
/// - The default scene's node hierarchy (all root nodes of every scene when none is set): TRS
///   or matrix transforms, instanced meshes, negative determinants (the winding flips so that
///   fronts stay fronts).
/// - Primitives of mode TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN, with or without indices of
///   any index type; POINTS and LINES are skipped with one warning. Positions of any accessor
///   component type (normalised or not: KHR_mesh_quantization).
/// - Albedo: `baseColorFactor` times `baseColorTexture` (decoded by tinygltf's stb_image, sRGB to
///   linear, averaged over 16 points of each triangle's UV footprint, nearest texel, wrapping
///   repeat) times the average `COLOR_0` of the triangle's vertices. A textured triangle gets
///   the mean of its footprint, not its pattern: the bake sees plausible mean albedo.
/// - Emission: `emissiveFactor` times `emissiveTexture` (averaged the same way) times
///   `KHR_materials_emissive_strength`, as radiance (W/(m^2 sr)), leaving the front face.
/// - `KHR_lights_punctual`: point and spot lights (candela) become W/sr as candela / 683, and
///   directional lights (lux) become W/m^2 as lux / 683 (the luminous efficacy at 555 nm, the
///   factor Blender's glTF exporter uses), times the light's colour; spot cone angles are
///   glTF's (inner default 0, outer pi/4); lights point along the node's -Z. `range` is ignored
///   (our lights fall off with the square of distance only), with a warning.
/// - glTF is metres, +Y up, right-handed: the frame of our scenes; nothing is converted.
///
/// Bad input is an InputError naming the file and the glTF JSON pointer (an accessor or buffer
/// view out of range, a missing buffer or image, an index beyond the vertex count, a non-finite
/// position, sparse accessors). Extensions that change geometry or materials and that we do not
/// read are refused by name when the file requires them, and warned about when optional.
/// tinygltf decodes the file in a child process under `limits` (io/sandbox.hpp), like OpenMesh.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>
#include <glm/mat4x4.hpp>
#include <glm/matrix.hpp>
#include <glm/vec2.hpp>
#include <glm/vec4.hpp>

#include <tiny_gltf.h>

#include "probeplace/core/error.hpp"
#include "probeplace/io/sandbox.hpp"
#include "probeplace/scene/mesh_loader.hpp"
#include "probeplace/scene/scene.hpp"

namespace probeplace {
namespace gltf_detail {

/// glTF's luminous efficacy convention: W = lm / 683.
constexpr double kLumensPerWatt = 683.0;

/// The extensions this loader reads; any other one that a file requires is refused.
inline bool understood(const std::string& name) {
    return name == "KHR_lights_punctual" || name == "KHR_materials_emissive_strength" || name == "KHR_mesh_quantization";
}

inline float srgb_to_linear(float c) {
    return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

class Reader {
public:
    Reader(const std::string& path, const tinygltf::Model& model, const glm::mat4& transform, Scene& scene,
           MeshLoadReport& report)
        : path_(path), m_(model), transform_(transform), scene_(scene), report_(report) {}

    void run() {
        for (const auto& name : m_.extensionsRequired)
            if (!understood(name))
                fail("/extensionsRequired", "requires the extension " + name + ", which probeplace does not read");
        for (const auto& name : m_.extensionsUsed)
            if (!understood(name)) warn("uses the optional extension " + name + ", which probeplace ignores");
        std::vector<int> roots;
        if (m_.defaultScene >= 0) {
            if (std::size_t(m_.defaultScene) >= m_.scenes.size()) fail("/scene", "names scene " + std::to_string(m_.defaultScene) + ", which does not exist");
            roots = m_.scenes[std::size_t(m_.defaultScene)].nodes;
        } else if (!m_.scenes.empty()) {
            for (const auto& sc : m_.scenes) roots.insert(roots.end(), sc.nodes.begin(), sc.nodes.end());
        } else {  // no scene at all: every node that is nobody's child
            std::vector<char> child(m_.nodes.size(), 0);
            for (const auto& n : m_.nodes)
                for (const int c : n.children)
                    if (c >= 0 && std::size_t(c) < child.size()) child[std::size_t(c)] = 1;
            for (std::size_t i = 0; i < m_.nodes.size(); ++i)
                if (!child[i]) roots.push_back(int(i));
        }
        std::vector<char> on_path(m_.nodes.size(), 0);
        for (const int r : roots) visit(r, transform_, on_path);
        if (skipped_modes_) warn(std::to_string(skipped_modes_) + " primitives of mode POINTS or LINES were skipped");
        if (ranged_lights_) warn(std::to_string(ranged_lights_) + " lights have a range, which is ignored (inverse-square fall-off only)");
    }

private:
    [[noreturn]] void fail(const std::string& pointer, const std::string& what) const {
        throw InputError(path_ + ": " + pointer + ": " + what);
    }
    void warn(const std::string& what) { report_.warnings.push_back(path_ + ": " + what); }

    static glm::mat4 local_matrix(const tinygltf::Node& n) {
        if (n.matrix.size() == 16) {
            glm::mat4 m;
            for (int c = 0; c < 4; ++c)
                for (int r = 0; r < 4; ++r) m[c][r] = float(n.matrix[std::size_t(4 * c + r)]);  // column-major, as glTF
            return m;
        }
        glm::mat4 t(1.0f), r(1.0f), s(1.0f);
        if (n.translation.size() == 3) t[3] = glm::vec4(float(n.translation[0]), float(n.translation[1]), float(n.translation[2]), 1.0f);
        if (n.rotation.size() == 4)
            r = glm::mat4_cast(glm::quat(float(n.rotation[3]), float(n.rotation[0]), float(n.rotation[1]), float(n.rotation[2])));
        if (n.scale.size() == 3) s = glm::mat4(glm::vec4(float(n.scale[0]), 0, 0, 0), glm::vec4(0, float(n.scale[1]), 0, 0),
                                              glm::vec4(0, 0, float(n.scale[2]), 0), glm::vec4(0, 0, 0, 1));
        return t * r * s;
    }

    void visit(int index, const glm::mat4& parent, std::vector<char>& on_path) {
        const std::string pointer = "/nodes/" + std::to_string(index);
        if (index < 0 || std::size_t(index) >= m_.nodes.size()) fail(pointer, "does not exist");
        if (on_path[std::size_t(index)]) fail(pointer, "is its own ancestor (the node hierarchy has a cycle)");
        on_path[std::size_t(index)] = 1;
        const tinygltf::Node& n = m_.nodes[std::size_t(index)];
        const glm::mat4 world = parent * local_matrix(n);
        for (int c = 0; c < 4; ++c)
            for (int r = 0; r < 4; ++r)
                if (!std::isfinite(world[c][r])) fail(pointer, "has a transform that is not finite");
        if (n.mesh >= 0) mesh(n.mesh, world);
        const auto light = n.extensions.find("KHR_lights_punctual");
        if (light != n.extensions.end() && light->second.Has("light")) punctual(light->second.Get("light").GetNumberAsInt(), world, pointer);
        for (const int c : n.children) visit(c, world, on_path);
        on_path[std::size_t(index)] = 0;
    }

    /// The accessor's elements as floats (`components` each), whatever the component type.
    std::vector<float> read_accessor(int index, int components, const std::string& pointer) const {
        const std::string p = "/accessors/" + std::to_string(index);
        if (index < 0 || std::size_t(index) >= m_.accessors.size()) fail(pointer, "names accessor " + std::to_string(index) + ", which does not exist");
        const tinygltf::Accessor& a = m_.accessors[std::size_t(index)];
        if (a.sparse.isSparse) fail(p + "/sparse", "sparse accessors are not supported");
        if (tinygltf::GetNumComponentsInType(std::uint32_t(a.type)) != components)
            fail(p + "/type", "has " + std::to_string(tinygltf::GetNumComponentsInType(std::uint32_t(a.type))) + " components, expected " +
                                  std::to_string(components));
        std::vector<float> out(a.count * std::size_t(components), 0.0f);
        if (a.bufferView < 0) return out;  // all zeros (the spec's default without a buffer view)
        if (std::size_t(a.bufferView) >= m_.bufferViews.size()) fail(p + "/bufferView", "names a buffer view that does not exist");
        const tinygltf::BufferView& v = m_.bufferViews[std::size_t(a.bufferView)];
        const std::string vp = "/bufferViews/" + std::to_string(a.bufferView);
        if (v.buffer < 0 || std::size_t(v.buffer) >= m_.buffers.size()) fail(vp + "/buffer", "names a buffer that does not exist");
        const auto& data = m_.buffers[std::size_t(v.buffer)].data;
        const int size = tinygltf::GetComponentSizeInBytes(std::uint32_t(a.componentType));
        if (size <= 0) fail(p + "/componentType", "is not a glTF component type");
        const std::size_t element = std::size_t(size) * std::size_t(components);
        const std::size_t stride = v.byteStride ? v.byteStride : element;
        if (a.count == 0) return out;
        const std::size_t start = v.byteOffset + a.byteOffset;
        const std::size_t last = a.byteOffset + (a.count - 1) * stride + element;
        if (last > v.byteLength || v.byteOffset + v.byteLength > data.size() || start + (a.count - 1) * stride + element > data.size())
            fail(p, "reads past the end of its buffer view or buffer (" + std::to_string(a.count) + " elements of " +
                        std::to_string(element) + " bytes, stride " + std::to_string(stride) + ")");
        const unsigned char* base = data.data() + start;
        for (std::size_t i = 0; i < a.count; ++i)
            for (int c = 0; c < components; ++c) {
                const unsigned char* q = base + i * stride + std::size_t(c * size);
                out[i * std::size_t(components) + std::size_t(c)] = component(q, a.componentType, a.normalized);
            }
        return out;
    }

    static float component(const unsigned char* q, int type, bool normalized) {
        switch (type) {
            case TINYGLTF_COMPONENT_TYPE_FLOAT: { float v; std::memcpy(&v, q, 4); return v; }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? float(q[0]) / 255.0f : float(q[0]);
            case TINYGLTF_COMPONENT_TYPE_BYTE: { const float v = float(std::int8_t(q[0])); return normalized ? std::max(v / 127.0f, -1.0f) : v; }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { std::uint16_t v; std::memcpy(&v, q, 2); return normalized ? float(v) / 65535.0f : float(v); }
            case TINYGLTF_COMPONENT_TYPE_SHORT: { std::int16_t v; std::memcpy(&v, q, 2); return normalized ? std::max(float(v) / 32767.0f, -1.0f) : float(v); }
            case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: { std::uint32_t v; std::memcpy(&v, q, 4); return float(v); }
            case TINYGLTF_COMPONENT_TYPE_INT: { std::int32_t v; std::memcpy(&v, q, 4); return float(v); }
            default: return 0.0f;
        }
    }

    /// Indices as integers (exact for every index type, which floats are not past 2^24).
    std::vector<std::uint32_t> read_indices(int index, const std::string& pointer) const {
        const std::string p = "/accessors/" + std::to_string(index);
        if (index < 0 || std::size_t(index) >= m_.accessors.size()) fail(pointer, "names accessor " + std::to_string(index) + ", which does not exist");
        const tinygltf::Accessor& a = m_.accessors[std::size_t(index)];
        if (a.type != TINYGLTF_TYPE_SCALAR) fail(p + "/type", "indices must be SCALAR");
        if (a.sparse.isSparse) fail(p + "/sparse", "sparse accessors are not supported");
        const int size = tinygltf::GetComponentSizeInBytes(std::uint32_t(a.componentType));
        if (a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
            a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
            fail(p + "/componentType", "indices must be unsigned byte, short or int");
        std::vector<std::uint32_t> out(a.count, 0);
        if (a.bufferView < 0 || std::size_t(a.bufferView) >= m_.bufferViews.size()) fail(p + "/bufferView", "indices need a buffer view");
        const tinygltf::BufferView& v = m_.bufferViews[std::size_t(a.bufferView)];
        if (v.buffer < 0 || std::size_t(v.buffer) >= m_.buffers.size())
            fail("/bufferViews/" + std::to_string(a.bufferView) + "/buffer", "names a buffer that does not exist");
        const auto& data = m_.buffers[std::size_t(v.buffer)].data;
        const std::size_t stride = v.byteStride ? v.byteStride : std::size_t(size);
        if (a.count == 0) return out;
        const std::size_t start = v.byteOffset + a.byteOffset;
        if (a.byteOffset + (a.count - 1) * stride + std::size_t(size) > v.byteLength || v.byteOffset + v.byteLength > data.size() ||
            start + (a.count - 1) * stride + std::size_t(size) > data.size())
            fail(p, "reads past the end of its buffer view or buffer");
        for (std::size_t i = 0; i < a.count; ++i) {
            const unsigned char* q = data.data() + start + i * stride;
            if (size == 1) out[i] = q[0];
            else if (size == 2) { std::uint16_t x; std::memcpy(&x, q, 2); out[i] = x; }
            else std::memcpy(&out[i], q, 4);
        }
        return out;
    }

    struct Texture {
        const tinygltf::Image* image = nullptr;
        int set = 0;  // TEXCOORD_n
    };
    Texture texture(const tinygltf::TextureInfo& info, const std::string& pointer) const {
        Texture t;
        if (info.index < 0) return t;
        if (std::size_t(info.index) >= m_.textures.size()) fail(pointer + "/index", "names a texture that does not exist");
        const int source = m_.textures[std::size_t(info.index)].source;
        if (source < 0) return t;  // an extension's image (KHR_texture_basisu and the like): factor only
        if (std::size_t(source) >= m_.images.size())
            fail("/textures/" + std::to_string(info.index) + "/source", "names an image that does not exist");
        const tinygltf::Image& img = m_.images[std::size_t(source)];
        if (img.image.empty() || img.width <= 0 || img.height <= 0)
            fail("/images/" + std::to_string(source), "could not be read (a missing file or an undecodable image)");
        if (img.bits != 8 && img.bits != 16) fail("/images/" + std::to_string(source), "has " + std::to_string(img.bits) + "-bit channels");
        if (std::size_t(img.width) * std::size_t(img.height) * std::size_t(img.component) * std::size_t(img.bits / 8) > img.image.size())
            fail("/images/" + std::to_string(source), "holds fewer bytes than its size says");
        t.image = &img;
        t.set = info.texCoord;
        return t;
    }

    /// The texel at uv (nearest, wrapping repeat), RGB; sRGB-decoded when `srgb`.
    static glm::vec3 texel(const tinygltf::Image& img, glm::vec2 uv, bool srgb) {
        uv -= glm::floor(uv);
        const int x = std::min(img.width - 1, int(uv.x * float(img.width)));
        const int y = std::min(img.height - 1, int(uv.y * float(img.height)));  // glTF's v runs down the image
        const std::size_t bytes = std::size_t(img.bits / 8);
        const std::size_t at = (std::size_t(y) * std::size_t(img.width) + std::size_t(x)) * std::size_t(img.component) * bytes;
        glm::vec3 c(1.0f);
        for (int k = 0; k < std::min(3, img.component); ++k) {
            float v;
            if (bytes == 1) v = float(img.image[at + std::size_t(k)]) / 255.0f;
            else { std::uint16_t w; std::memcpy(&w, &img.image[at + 2 * std::size_t(k)], 2); v = float(w) / 65535.0f; }
            c[k] = srgb ? srgb_to_linear(v) : v;
        }
        if (img.component < 3) c = glm::vec3(c.x);  // grey (and grey with alpha)
        return c;
    }

    /// The mean of a texture over a triangle's UV footprint (16 interior points).
    static glm::vec3 footprint_mean(const tinygltf::Image& img, const glm::vec2 uv[3], bool srgb) {
        glm::vec3 sum(0.0f);
        int n = 0;
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4 - i; ++j) {  // a barycentric lattice of 10 points, plus the 6 edge midpoints below
                const float a = (float(i) + 1.0f / 3.0f) / 4.0f, b = (float(j) + 1.0f / 3.0f) / 4.0f;
                sum += texel(img, uv[0] + a * (uv[1] - uv[0]) + b * (uv[2] - uv[0]), srgb);
                ++n;
            }
        for (int e = 0; e < 3; ++e)
            for (const float t : {0.25f, 0.75f}) {
                sum += texel(img, uv[e] + t * (uv[(e + 1) % 3] - uv[e]), srgb);
                ++n;
            }
        return sum / float(n);
    }

    std::uint32_t material_for(const glm::vec3& albedo, const glm::vec3& emission, const std::string& name) {
        const auto q = [](float v) { return int(std::lround(std::min(v, 1e6f) * 4096.0f)); };
        const auto key = std::make_tuple(q(albedo.x), q(albedo.y), q(albedo.z), q(emission.x), q(emission.y), q(emission.z));
        auto it = materials_.find(key);
        if (it == materials_.end()) it = materials_.emplace(key, scene_.add_material({name, albedo, emission})).first;
        return it->second;
    }

    void mesh(int index, const glm::mat4& world) {
        const std::string mp = "/meshes/" + std::to_string(index);
        if (std::size_t(index) >= m_.meshes.size()) fail(mp, "does not exist");
        const bool flip = glm::determinant(glm::mat3(world)) < 0.0f;
        const auto& prims = m_.meshes[std::size_t(index)].primitives;
        for (std::size_t pi = 0; pi < prims.size(); ++pi) {
            const tinygltf::Primitive& prim = prims[pi];
            const std::string pp = mp + "/primitives/" + std::to_string(pi);
            if (prim.mode >= 0 && prim.mode <= 3) {
                ++skipped_modes_;
                continue;
            }
            if (prim.mode >= 0 && prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
                prim.mode != TINYGLTF_MODE_TRIANGLE_FAN)  // -1: the spec's default, TRIANGLES
                fail(pp + "/mode", "is not a glTF primitive mode: " + std::to_string(prim.mode));
            const auto position = prim.attributes.find("POSITION");
            if (position == prim.attributes.end()) fail(pp + "/attributes", "has no POSITION");
            const std::vector<float> p = read_accessor(position->second, 3, pp + "/attributes/POSITION");
            const std::size_t vertices = p.size() / 3;
            std::vector<std::uint32_t> idx;
            if (prim.indices >= 0) {
                idx = read_indices(prim.indices, pp + "/indices");
                for (std::size_t i = 0; i < idx.size(); ++i)
                    if (idx[i] >= vertices)
                        fail("/accessors/" + std::to_string(prim.indices), "index " + std::to_string(i) + " is " + std::to_string(idx[i]) +
                                                                               ", beyond the " + std::to_string(vertices) + " vertices of " + pp);
            } else {
                idx.resize(vertices);
                for (std::uint32_t i = 0; i < idx.size(); ++i) idx[i] = i;
            }
            // The material: factors, textures and their UV sets.
            glm::vec3 base(1.0f), emissive(0.0f);
            Texture base_tex, emit_tex;
            std::string name = "gltf default";
            if (prim.material >= 0) {
                if (std::size_t(prim.material) >= m_.materials.size()) fail(pp + "/material", "names a material that does not exist");
                const tinygltf::Material& mat = m_.materials[std::size_t(prim.material)];
                const std::string matp = "/materials/" + std::to_string(prim.material);
                name = mat.name.empty() ? "gltf material " + std::to_string(prim.material) : mat.name;
                const auto& f = mat.pbrMetallicRoughness.baseColorFactor;
                if (f.size() >= 3) base = glm::vec3(float(f[0]), float(f[1]), float(f[2]));
                if (mat.emissiveFactor.size() == 3)
                    emissive = glm::vec3(float(mat.emissiveFactor[0]), float(mat.emissiveFactor[1]), float(mat.emissiveFactor[2]));
                const auto strength = mat.extensions.find("KHR_materials_emissive_strength");
                if (strength != mat.extensions.end() && strength->second.Has("emissiveStrength"))
                    emissive *= float(strength->second.Get("emissiveStrength").GetNumberAsDouble());
                base_tex = texture(mat.pbrMetallicRoughness.baseColorTexture, matp + "/pbrMetallicRoughness/baseColorTexture");
                emit_tex = texture(mat.emissiveTexture, matp + "/emissiveTexture");
                for (const glm::vec3& v : {base, emissive})
                    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z) || v.x < 0 || v.y < 0 || v.z < 0)
                        fail(matp, "has a colour factor that is negative or not finite");
                base = glm::min(base, glm::vec3(1.0f));
            }
            const auto uv_set = [&](int set) -> std::vector<float> {
                const auto it = prim.attributes.find("TEXCOORD_" + std::to_string(set));
                if (it == prim.attributes.end()) return {};
                return read_accessor(it->second, 2, pp + "/attributes/TEXCOORD_" + std::to_string(set));
            };
            const std::vector<float> base_uv = base_tex.image ? uv_set(base_tex.set) : std::vector<float>{};
            const std::vector<float> emit_uv = emit_tex.image ? uv_set(emit_tex.set) : std::vector<float>{};
            std::vector<float> colours;
            const auto colour = prim.attributes.find("COLOR_0");
            if (colour != prim.attributes.end()) {
                const int components = tinygltf::GetNumComponentsInType(std::uint32_t(m_.accessors.at(std::size_t(colour->second)).type));
                const auto raw = read_accessor(colour->second, components == 4 ? 4 : 3, pp + "/attributes/COLOR_0");
                const std::size_t stride = components == 4 ? 4 : 3;
                for (std::size_t i = 0; i < raw.size() / stride; ++i) colours.insert(colours.end(), {raw[i * stride], raw[i * stride + 1], raw[i * stride + 2]});
                if (colours.size() != p.size()) fail(pp + "/attributes/COLOR_0", "has a count other than POSITION's");
            }
            // Positions into the scene (once per primitive instance).
            const std::uint32_t first = static_cast<std::uint32_t>(scene_.vertices.size());
            for (std::size_t v = 0; v < vertices; ++v) {
                const glm::vec4 x = world * glm::vec4(p[3 * v], p[3 * v + 1], p[3 * v + 2], 1.0f);
                if (!std::isfinite(x.x) || !std::isfinite(x.y) || !std::isfinite(x.z))
                    fail("/accessors/" + std::to_string(position->second), "position " + std::to_string(v) + " is not finite");
                scene_.vertices.push_back(glm::vec3(x));
            }
            // The triangles of the primitive's mode.
            std::vector<std::array<std::uint32_t, 3>> tris;
            if (prim.mode == TINYGLTF_MODE_TRIANGLES || prim.mode < 0) {
                for (std::size_t i = 0; i + 2 < idx.size(); i += 3) tris.push_back({idx[i], idx[i + 1], idx[i + 2]});
            } else if (prim.mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
                for (std::size_t i = 0; i + 2 < idx.size(); ++i)
                    tris.push_back(i % 2 == 0 ? std::array<std::uint32_t, 3>{idx[i], idx[i + 1], idx[i + 2]}
                                              : std::array<std::uint32_t, 3>{idx[i + 1], idx[i], idx[i + 2]});
            } else {
                for (std::size_t i = 1; i + 1 < idx.size(); ++i) tris.push_back({idx[0], idx[i], idx[i + 1]});
            }
            for (const auto& t : tris) {
                if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;  // degenerate (strips restart with these)
                glm::vec3 albedo = base, emission = emissive;
                const auto uvs = [&](const std::vector<float>& set, glm::vec2 out[3]) {
                    for (int k = 0; k < 3; ++k) out[k] = glm::vec2(set[2 * t[std::size_t(k)]], set[2 * t[std::size_t(k)] + 1]);
                };
                glm::vec2 uv[3];
                if (base_tex.image && base_uv.size() == 2 * vertices) {
                    uvs(base_uv, uv);
                    albedo *= footprint_mean(*base_tex.image, uv, true);
                }
                if (emit_tex.image && emit_uv.size() == 2 * vertices) {
                    uvs(emit_uv, uv);
                    emission *= footprint_mean(*emit_tex.image, uv, true);
                }
                if (!colours.empty()) {
                    glm::vec3 c(0.0f);
                    for (int k = 0; k < 3; ++k) c += glm::vec3(colours[3 * t[std::size_t(k)]], colours[3 * t[std::size_t(k)] + 1], colours[3 * t[std::size_t(k)] + 2]);
                    albedo *= glm::clamp(c / 3.0f, 0.0f, 1.0f);
                }
                const std::uint32_t material = material_for(albedo, emission, name);
                if (flip) scene_.add_triangle(first + t[0], first + t[2], first + t[1], material);
                else scene_.add_triangle(first + t[0], first + t[1], first + t[2], material);
                ++report_.triangles;
            }
            ++report_.faces;
        }
    }

    void punctual(int index, const glm::mat4& world, const std::string& node) {
        const std::string lp = "/extensions/KHR_lights_punctual/lights/" + std::to_string(index);
        if (index < 0 || std::size_t(index) >= m_.lights.size()) fail(node + "/extensions/KHR_lights_punctual/light", "names a light that does not exist");
        const tinygltf::Light& l = m_.lights[std::size_t(index)];
        glm::vec3 colour(1.0f);
        if (l.color.size() == 3) colour = glm::vec3(float(l.color[0]), float(l.color[1]), float(l.color[2]));
        const glm::vec3 value = colour * float(l.intensity / kLumensPerWatt);
        if (!std::isfinite(value.x) || !std::isfinite(value.y) || !std::isfinite(value.z) || value.x < 0 || value.y < 0 || value.z < 0)
            fail(lp, "has a colour or intensity that is negative or not finite");
        if (l.range > 0) ++ranged_lights_;
        const glm::vec3 position = glm::vec3(world[3]);
        glm::vec3 direction = glm::vec3(world * glm::vec4(0, 0, -1, 0));
        if (!(glm::length(direction) > 0)) fail(node, "scales its light's direction to zero");
        direction = glm::normalize(direction);
        if (l.type == "point") {
            scene_.point_lights.push_back({position, value});
        } else if (l.type == "spot") {
            SpotLight s;
            s.position = position;
            s.direction = direction;
            s.intensity = value;
            s.inner_angle_degrees = float(l.spot.innerConeAngle * 180.0 / 3.14159265358979323846);
            s.outer_angle_degrees = float(l.spot.outerConeAngle * 180.0 / 3.14159265358979323846);
            if (!(s.outer_angle_degrees > s.inner_angle_degrees)) s.outer_angle_degrees = s.inner_angle_degrees + 1e-3f;
            scene_.spot_lights.push_back(s);
        } else if (l.type == "directional") {
            SunLight s;
            s.direction = direction;
            s.irradiance = value;
            scene_.sun_lights.push_back(s);
        } else {
            fail(lp + "/type", "is \"" + l.type + "\" (expected point, spot or directional)");
        }
    }

    const std::string& path_;
    const tinygltf::Model& m_;
    glm::mat4 transform_;
    Scene& scene_;
    MeshLoadReport& report_;
    std::map<std::tuple<int, int, int, int, int, int>, std::uint32_t> materials_;
    std::size_t skipped_modes_ = 0, ranged_lights_ = 0;
};

/// tinygltf, then the reader, in whatever process runs it.
inline MeshLoadReport load_gltf_here(const std::string& path, Scene& scene, const glm::mat4& transform) {
    tinygltf::TinyGLTF loader;
    tinygltf::Model model;
    std::string err, warn;
    const bool binary = detail::lower_extension(path) == "glb";
    const bool ok = binary ? loader.LoadBinaryFromFile(&model, &err, &warn, path) : loader.LoadASCIIFromFile(&model, &err, &warn, path);
    if (!ok) throw InputError(path + ": not a readable glTF 2.0 file: " + (err.empty() ? std::string("tinygltf refused it") : err));
    MeshLoadReport report;
    if (!warn.empty()) report.warnings.push_back(path + ": tinygltf: " + warn);
    Reader(path, model, transform, scene, report).run();
    if (scene.triangles.empty() && scene.point_lights.empty() && scene.spot_lights.empty() && scene.sun_lights.empty())
        throw FileError(path + ": the glTF scene has no triangles and no lights");
    return report;
}
}  // namespace gltf_detail

/// Appends the glTF 2.0 scene at `path` (`.gltf` or `.glb`) to `scene`: its triangles,
/// materials and KHR_lights_punctual lights, positions mapped by `transform` (see the file
/// comment). tinygltf decodes the file in a child process under `limits` (io/sandbox.hpp).
inline MeshLoadReport load_gltf(const std::string& path, Scene& scene, const glm::mat4& transform = glm::mat4(1.0f),
                                const DecodeLimits& limits = {}) {
    if (!detail::file_exists(path)) throw FileError(path + ": cannot open for reading");
    // Images and buffers expand past the file's size (a PNG or a JPEG is compressed): a bound of
    // 2,000 bytes per byte of the glTF and its files, over the format's 256 MB floor.
    const std::string bytes = decode_isolated(path, "tinygltf", limits.with_format_bound(2000.0), [&] {
        Scene part;
        const MeshLoadReport r = gltf_detail::load_gltf_here(path, part, transform);
        return detail::encode_scene_part(part, r);
    });
    return detail::append_scene_part(bytes, scene);
}

}  // namespace probeplace
