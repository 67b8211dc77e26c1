/// @file
/// @brief The 3D viewer's page (probeplace/viewer@1): one self-contained HTML file that shows a
/// run in the browser with three.js. This header builds the page's data from a run (dense set,
/// removal record, kept set, EPs, scene) and fills the page template (viewer/viewer.html) with it
/// and with three.js (third_party/three), which the caller passes in: probeplace's tool embeds
/// both at build time. GLM, nlohmann-json and the core layer.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "probeplace/core/encodings.hpp"
#include "probeplace/core/error.hpp"
#include "probeplace/core/metric.hpp"
#include "probeplace/core/simplifier.hpp"
#include "probeplace/simplify_probe_set.hpp"

namespace probeplace {
namespace viewer {

inline constexpr const char* kFormat = "probeplace/viewer@1";

/// The real SH basis the page's shader evaluates (bands 0 to 2; the order and constants of
/// viewer/viewer.html): Y00, Y1-1 ~ y, Y10 ~ z, Y11 ~ x, Y2-2 ~ xy, Y2-1 ~ yz, Y20, Y21 ~ xz, Y22.
inline std::array<double, 9> basis(const glm::dvec3& d) {
    return {0.282094792,         0.488602512 * d.y,       0.488602512 * d.z,
            0.488602512 * d.x,   1.092548431 * d.x * d.y, 1.092548431 * d.y * d.z,
            0.315391565 * (3.0 * d.z * d.z - 1.0), 1.092548431 * d.x * d.z, 0.546274215 * (d.x * d.x - d.y * d.y)};
}

/// How the page evaluates a probe's irradiance from its 9 RGB slots e_k: "sh9", E(n) = sum_k
/// e_k basis(n)_k; or "cube6", E(n) = sum_i max(n_i, 0)^2 e_{2i} + max(-n_i, 0)^2 e_{2i+1} (the
/// irradiance at +x, -x, +y, -y, +z, -z; slots 6 to 8 unused).
template <class E>
constexpr const char* irradiance_kind() {
    return std::is_same_v<E, AmbientCube> ? "cube6" : "sh9";
}

/// The page's evaluation of slots `e` at unit n (irradiance_kind).
inline glm::dvec3 evaluate(const std::string& kind, const std::array<glm::vec3, 9>& e, const glm::dvec3& n) {
    glm::dvec3 sum(0.0);
    if (kind == "cube6") {
        for (int i = 0; i < 3; ++i) {
            const double p = std::max(n[i], 0.0), m = std::max(-n[i], 0.0);
            sum += p * p * glm::dvec3(e[2 * i]) + m * m * glm::dvec3(e[2 * i + 1]);
        }
        return sum;
    }
    const auto y = basis(n);
    for (int k = 0; k < 9; ++k) sum += y[k] * glm::dvec3(e[k]);
    return sum;
}

/// The slots of a probe's irradiance, exact for every encoding: an SH encoding's irradiance
/// (bands 0 to 2) is a polynomial of degree at most 2 in n, so projecting it onto the basis is
/// exact with the 12 vertices of the icosahedron, a spherical 5-design: e_k = (4 pi / 12)
/// sum_v E(v) Y_k(v). The ambient cube's is n_i^2 times the face on n's side, so its slots are
/// its irradiance at the six axes.
template <class E>
std::array<glm::vec3, 9> irradiance_basis(const typename E::Coefficients& c) {
    std::array<glm::vec3, 9> out{};
    if constexpr (std::is_same_v<E, AmbientCube>) {
        for (int i = 0; i < 3; ++i) {
            glm::dvec3 axis(0.0);
            axis[i] = 1.0;
            out[2 * i] = irradiance<E>(c, axis);
            out[2 * i + 1] = irradiance<E>(c, -axis);
        }
        return out;
    }
    static const std::array<glm::dvec3, 12> design = [] {
        const double p = (1.0 + std::sqrt(5.0)) / 2.0;
        std::array<glm::dvec3, 12> v{};
        int k = 0;
        for (const double a : {-1.0, 1.0})
            for (const double b : {-p, p}) {
                v[k++] = glm::normalize(glm::dvec3(0, a, b));
                v[k++] = glm::normalize(glm::dvec3(a, b, 0));
                v[k++] = glm::normalize(glm::dvec3(b, 0, a));
            }
        return v;
    }();
    std::array<glm::dvec3, 9> sum{};
    for (const auto& v : design) {
        const glm::dvec3 e(irradiance<E>(c, v));
        const auto y = basis(v);
        for (int k = 0; k < 9; ++k) sum[k] += e * y[k];
    }
    for (int k = 0; k < 9; ++k) out[k] = glm::vec3(sum[k] * (4.0 * kPi / 12.0));
    return out;
}

/// Standard base64 (RFC 4648) of raw bytes: how the page carries its arrays.
inline std::string base64(const void* data, std::size_t size) {
    static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    const auto* p = static_cast<const unsigned char*>(data);
    std::string out;
    out.reserve((size + 2) / 3 * 4);
    for (std::size_t i = 0; i < size; i += 3) {
        const std::uint32_t a = p[i], b = i + 1 < size ? p[i + 1] : 0, c = i + 2 < size ? p[i + 2] : 0;
        const std::uint32_t v = (a << 16) | (b << 8) | c;
        out += kAlphabet[(v >> 18) & 63];
        out += kAlphabet[(v >> 12) & 63];
        out += i + 1 < size ? kAlphabet[(v >> 6) & 63] : '=';
        out += i + 2 < size ? kAlphabet[v & 63] : '=';
    }
    return out;
}
template <class T>
std::string base64(const std::vector<T>& v) {
    return base64(v.data(), v.size() * sizeof(T));
}

/// What the page shows of a run.
struct Run {
    std::string name;                            ///< the scene's name
    std::vector<glm::vec3> scene_positions;      ///< display triangles (scene/display_mesh.hpp)
    std::vector<std::uint32_t> scene_indices;
    std::size_t scene_triangles = 0;             ///< the scene's own count
    const ProbeSet* dense = nullptr;             ///< the dense set with its EPs and their reference
    const RemovalRecord* record = nullptr;       ///< the removal order: any prefix is a valid set
    std::size_t kept_count = 0;                  ///< probes kept at the stop
    std::vector<std::array<std::uint32_t, 4>> tetrahedra;  ///< of the kept set at the stop, dense ids
    MetricSettings metric;                       ///< the run's criterion
    std::string criterion, reference;            ///< for the legend
    double tolerance = -1.0;
    double lattice = 0.0;                        ///< the run's lattice (SimplifyResult::lattice; 0: the dense set's)
    int neighbours = 0;
    std::size_t max_eps = 20000;                 ///< EPs shown (an even subsample past this)
    std::size_t counts = 9;                      ///< kept counts at which the EPs' errors are computed
};

/// The page's data (probeplace/viewer@1, docs/formats.md): the EPs' errors come from
/// interpolating the kept set of `counts` prefixes of the record (from the stop to the dense
/// set) with connectivity C, each EP's error being the metric's at that EP (in percent).
template <class E, class C>
nlohmann::json page_data(const Run& run) {
    if (!run.dense || !run.record) throw InputError("viewer: a run needs its dense set and removal record");
    const ProbeSet& dense = *run.dense;
    const std::size_t n = dense.positions.size(), row = 3 * static_cast<std::size_t>(E::kCount);
    const RemovalRecord& record = *run.record;
    if (record.order.size() > n || run.kept_count > n) throw InputError("viewer: the removal record is longer than the dense set");
    const auto probes = coefficient_rows<E>(dense.coefficients);
    std::vector<float> irr;
    irr.reserve(n * 27);
    for (const auto& c : probes)
        for (const auto& e : irradiance_basis<E>(c)) irr.insert(irr.end(), {e.x, e.y, e.z});
    std::vector<std::uint32_t> step(n, static_cast<std::uint32_t>(n));
    for (std::size_t r = 0; r < record.order.size(); ++r) step[record.order[r]] = static_cast<std::uint32_t>(r);
    const float exposure = display_exposure<E>(probes);  // as the run's pictures

    glm::vec3 lo(std::numeric_limits<float>::max()), hi(std::numeric_limits<float>::lowest());
    for (const auto& p : dense.positions) { lo = glm::min(lo, p); hi = glm::max(hi, p); }
    for (const auto& p : run.scene_positions) { lo = glm::min(lo, p); hi = glm::max(hi, p); }
    // Probe radius: a fifth of the mean spacing of the dense set in its box.
    const glm::vec3 extent = glm::max(hi - lo, glm::vec3(1e-6f));
    const double radius = 0.2 * std::cbrt(double(extent.x) * extent.y * extent.z / std::max<std::size_t>(1, n));

    // EPs: an even subsample, and their error at each of the counts.
    std::vector<glm::vec3> eps;
    std::vector<typename E::Coefficients> reference;
    const auto refs = coefficient_rows<E>(dense.reference);
    const std::size_t stride = std::max<std::size_t>(1, (dense.evaluation_points.size() + run.max_eps - 1) / run.max_eps);
    for (std::size_t i = 0; i < dense.evaluation_points.size(); i += stride) {
        eps.push_back(dense.evaluation_points[i]);
        if (!refs.empty()) reference.push_back(refs[i]);
    }
    std::vector<std::uint32_t> all(n);
    for (std::uint32_t i = 0; i < n; ++i) all[i] = i;
    // The dense set's connectivity fixes the lattice every subset is built on (as in the run).
    const std::vector<float>* visibility = dense.visibility.empty() ? nullptr : &dense.visibility;
    ConnectivityBuilder<C> builder{&dense.positions, &eps, run.lattice, run.neighbours, visibility};
    if (!eps.empty()) {
        C whole;
        builder(all, whole);
        builder.keep_lattice_of(whole);
        if (reference.empty()) reference = interpolate_points<E>(whole, probes.data());  // the simplifier's reference
    }
    const std::size_t lowest = n - record.order.size();
    std::vector<std::size_t> counts;
    const std::size_t steps = std::max<std::size_t>(2, run.counts);
    for (std::size_t j = 0; j < steps; ++j) {
        const std::size_t c = lowest + (n - lowest) * j / (steps - 1);
        if (counts.empty() || counts.back() != c) counts.push_back(c);
    }
    if (std::find(counts.begin(), counts.end(), run.kept_count) == counts.end()) counts.push_back(run.kept_count);
    std::sort(counts.begin(), counts.end());
    std::vector<float> errors;
    errors.reserve(counts.size() * eps.size());
    std::vector<float> finals;
    Metric<E> m(run.metric);
    if (!eps.empty()) m.set_reference(reference.data(), reference.size());
    for (const std::size_t c : counts) {
        const std::vector<std::uint32_t> kept = apply_prefix(record, n - c, n);
        const auto values = eps.empty() ? std::vector<typename E::Coefficients>{}
                                        : interpolate_subset<E, C>(dense.positions, kept, probes, eps, builder.lattice, run.neighbours,
                                                                   visibility);
        for (std::size_t i = 0; i < eps.size(); ++i)
            errors.push_back(static_cast<float>(100.0 * m.point_error(i, values[i]) / double(m.samples_per_point())));
        if (c == run.kept_count) finals.assign(errors.end() - static_cast<std::ptrdiff_t>(eps.size()), errors.end());
    }
    // The colour scale: the 95th percentile of the errors at the stop.
    float scale = 1.0f;
    if (!finals.empty()) {
        const std::size_t k = std::min(finals.size() - 1, finals.size() * 95 / 100);
        std::nth_element(finals.begin(), finals.begin() + static_cast<std::ptrdiff_t>(k), finals.end());
        scale = std::max(finals[k], 1e-3f);
    }
    // Unique edges of the kept set's tetrahedra.
    std::vector<std::uint64_t> keys;
    for (const auto& t : run.tetrahedra)
        for (int a = 0; a < 4; ++a)
            for (int b = a + 1; b < 4; ++b) {
                const std::uint32_t u = std::min(t[a], t[b]), v = std::max(t[a], t[b]);
                if (v >= n) throw InputError("viewer: a tetrahedron names probe " + std::to_string(v) + " of " + std::to_string(n));
                keys.push_back((std::uint64_t(u) << 32) | v);
            }
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    std::vector<std::uint32_t> edges;
    for (const auto k : keys) edges.insert(edges.end(), {std::uint32_t(k >> 32), std::uint32_t(k & 0xFFFFFFFFu)});
    std::vector<float> error_after(record.error_after.begin(), record.error_after.end());
    std::vector<float> positions, eps_flat;
    for (const auto& p : dense.positions) positions.insert(positions.end(), {p.x, p.y, p.z});
    for (const auto& p : eps) eps_flat.insert(eps_flat.end(), {p.x, p.y, p.z});
    std::vector<float> scene_flat;
    for (const auto& p : run.scene_positions) scene_flat.insert(scene_flat.end(), {p.x, p.y, p.z});
    std::vector<float> noise = dense.noise;
    noise.resize(n, 0.0f);
    return nlohmann::json{
        {"format", kFormat},
        {"encoding", E::kName},
        {"irradiance_kind", irradiance_kind<E>()},
        {"criterion", run.criterion},
        {"reference", run.reference},
        {"tolerance", run.tolerance},
        {"stop", to_string(record.stop)},
        {"kept_count", run.kept_count},
        {"training_eps", dense.evaluation_points.size()},
        {"exposure", exposure},
        {"probe_radius", radius},
        {"bounds", {{"min", {lo.x, lo.y, lo.z}}, {"max", {hi.x, hi.y, hi.z}}}},
        {"scene", {{"name", run.name}, {"triangles", run.scene_triangles}, {"triangles_shown", run.scene_indices.size() / 3},
                   {"positions", base64(scene_flat)}, {"indices", base64(run.scene_indices)}}},
        {"probes", {{"count", n}, {"row", row}, {"positions", base64(positions)}, {"irradiance", base64(irr)},
                    {"coefficients", base64(dense.coefficients)}, {"noise", base64(noise)}, {"removal_step", base64(step)}}},
        {"record", {{"initial_error", record.initial_error}, {"error_after", base64(error_after)}}},
        {"eps", {{"positions", base64(eps_flat)}, {"counts", counts}, {"errors", base64(errors)}, {"scale", scale},
                 {"shown", eps.size()}, {"of", dense.evaluation_points.size()}}},
        {"tetrahedra_edges", base64(edges)}};
}

/// three.js as the page embeds it: the sources of build/three.core.js, build/three.module.js and
/// examples/jsm/controls/OrbitControls.js, base64-encoded.
struct Three {
    std::string core, module, orbit_controls;
};

/// The page: `page_template` (viewer/viewer.html) with its placeholders filled. The data's JSON
/// is written with "</" as "<\/" (the same JSON) so that no text in it can close the script.
inline std::string page(const std::string& page_template, const nlohmann::json& data, const Three& three) {
    std::string text = data.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    for (std::size_t at = 0; (at = text.find("</", at)) != std::string::npos; at += 3) text.replace(at, 2, "<\\/");
    std::string out = page_template;
    const auto fill = [&](const std::string& key, const std::string& value) {
        const std::size_t at = out.find(key);
        if (at == std::string::npos) throw InputError("viewer: the page template lacks " + key);
        out.replace(at, key.size(), value);
    };
    // three.js first (base64 holds no "/*"), the data last: nothing is looked for inside it.
    fill("/*PROBEPLACE_THREE_CORE*/", three.core);
    fill("/*PROBEPLACE_THREE_MODULE*/", three.module);
    fill("/*PROBEPLACE_THREE_ORBIT*/", three.orbit_controls);
    fill("/*PROBEPLACE_DATA*/", text);
    return out;
}

}  // namespace viewer
}  // namespace probeplace
