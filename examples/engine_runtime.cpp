// What an engine does with probeplace's export: load probes.json with its own JSON reader (here
// nlohmann-json, standing in for the engine's), build probeplace::runtime::ProbeVolume from
// probeplace/runtime.hpp alone (no other probeplace header), and shade a moving point by walking
// the tetrahedra from the previous frame's tetrahedron.
//
//   engine_runtime probes.json                    prints irradiance along a path through the volume
//   engine_runtime probes.json points.txt out.txt writes interpolated coefficients at given points
//                                                 (one "x y z" per line), for the export test
#include <probeplace/runtime.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

int fail(const std::string& message) {
    std::fprintf(stderr, "engine_runtime: %s\n", message.c_str());
    return 2;
}

/// Irradiance facing n from SH2/SH3 coefficients (Ramamoorthi & Hanrahan 2001), as an engine
/// shader computes it: band factors pi, 2pi/3, pi/4 times the real SH basis (probeplace's order
/// and signs: docs/formats.md).
void irradiance(const float* c, int count, const float n[3], float out[3]) {
    const float x = n[0], y = n[1], z = n[2];
    float b[9] = {0.282095f, 0.488603f * y, 0.488603f * z, 0.488603f * x,
                  1.092548f * x * y, 1.092548f * y * z, 0.315392f * (3 * z * z - 1), 1.092548f * x * z,
                  0.546274f * (x * x - y * y)};
    const float a[9] = {3.141593f, 2.094395f, 2.094395f, 2.094395f, 0.785398f, 0.785398f, 0.785398f, 0.785398f, 0.785398f};
    for (int k = 0; k < 3; ++k) out[k] = 0.0f;
    for (int i = 0; i < count && i < 9; ++i)
        for (int k = 0; k < 3; ++k) out[k] += a[i] * b[i] * c[3 * i + k];
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2 && argc != 4) return fail("usage: engine_runtime probes.json [points.txt out.txt]");
    std::ifstream in(argv[1]);
    if (!in) return fail(std::string(argv[1]) + ": cannot open");
    nlohmann::json j;
    try {
        in >> j;
    } catch (const std::exception& e) {
        return fail(std::string(argv[1]) + ": not valid JSON: " + e.what());
    }
    if (j.value("format", "") != "probeplace/probes@1") return fail(std::string(argv[1]) + ": not probeplace/probes@1");
    const std::string encoding = j.value("encoding", "");
    const int count = encoding == "sh2" ? 4 : encoding == "sh3" ? 9 : encoding == "ambient_cube" ? 6 : 0;
    if (count == 0 || !j.contains("tetrahedra")) return fail(std::string(argv[1]) + ": needs an encoding and tetrahedra");
    std::vector<glm::vec3> positions;
    for (const auto& p : j["positions"]) positions.push_back({p[0].get<float>(), p[1].get<float>(), p[2].get<float>()});
    std::vector<std::array<std::uint32_t, 4>> tets;
    for (const auto& t : j["tetrahedra"]) tets.push_back({t[0].get<std::uint32_t>(), t[1].get<std::uint32_t>(), t[2].get<std::uint32_t>(), t[3].get<std::uint32_t>()});
    std::vector<float> coefficients;
    for (const auto& row : j["coefficients"])
        for (const auto& v : row) coefficients.push_back(v.get<float>());
    const std::size_t stride = static_cast<std::size_t>(3 * count);
    probeplace::runtime::ProbeVolume volume(positions, tets, coefficients, stride);
    if (j.contains("visibility")) {  // probeplace/visibility@1: weight by what each probe sees
        std::vector<float> moments;
        for (const auto& row : j["visibility"]["moments"])
            for (const auto& v : row) moments.push_back(v.get<float>());
        volume.set_visibility(std::move(moments));
    }
    std::vector<float> sample(stride);
    std::uint32_t hint = probeplace::runtime::kNoTet;

    if (argc == 4) {
        std::ifstream points(argv[2]);
        if (!points) return fail(std::string(argv[2]) + ": cannot open");
        std::ostringstream out;
        out.precision(9);
        float x, y, z;
        while (points >> x >> y >> z) {
            volume.sample({x, y, z}, hint, sample.data());
            for (std::size_t k = 0; k < stride; ++k) out << sample[k] << (k + 1 < stride ? ' ' : '\n');
        }
        std::ofstream(argv[3]) << out.str();
        return 0;
    }
    // A point circling through the volume, as a moving character would: one lookup per frame,
    // each starting from the previous frame's tetrahedron.
    glm::vec3 lo = positions[0], hi = positions[0];
    for (const auto& p : positions) {
        lo = glm::min(lo, p);
        hi = glm::max(hi, p);
    }
    const glm::vec3 centre = 0.5f * (lo + hi), radius = 0.4f * (hi - lo);
    const float up[3] = {0, 1, 0};
    for (int frame = 0; frame <= 8; ++frame) {
        const float t = 6.2831853f * frame / 8;
        const glm::vec3 p = centre + glm::vec3(radius.x * std::cos(t), 0.0f, radius.z * std::sin(t));
        volume.sample(p, hint, sample.data());
        float e[3] = {sample[0], sample[1], sample[2]};
        if (encoding != "ambient_cube") irradiance(sample.data(), count, up, e);
        std::printf("frame %d at (%.3f %.3f %.3f): tetrahedron %u, irradiance up %.4f %.4f %.4f\n", frame, p.x, p.y, p.z, hint,
                    e[0], e[1], e[2]);
    }
    return 0;
}
