/// @file
/// @brief What an engine includes at run time: a probe volume exported by probeplace
/// (positions, tetrahedra, coefficients), looked up by walking the tetrahedra from the previous
/// query's tetrahedron (temporal coherence, as in Unity; Cupisz 2012). Needs GLM, the standard
/// library, probeplace/core/geometry.hpp (standard library only; the nearest-point rule the
/// library itself uses) and probeplace/core/visibility.hpp (GLM: the optional visibility
/// weighting): an engine copies these three headers.
///
/// - With set_visibility (the probes' probeplace/visibility@1 data from probes@1), sample and
///   visible_weights reweight the four barycentric weights by each probe's Chebyshev visibility
///   towards the point and renormalise (core/visibility.hpp): light does not leak through a
///   wall from probes that cannot see the point. The same weighting as the library's
///   VisibleDelaunayConnectivity, so a set simplified with it is judged as it is shown.
///
/// - Construction builds face adjacency once (allocates). Queries never allocate and are
///   thread-safe for concurrent const use; each caller keeps its own hint.
/// - Inside the hull, weights are barycentric. Outside, the point is clamped to its nearest
///   point on the hull and takes that point's weights on the nearest hull triangle: the same
///   rule as the library (probeplace/core/delaunay.hpp). Outside queries scan the hull
///   triangles (O(hull size)).
/// - A walk that has not arrived after walk_limit() steps (a very long way from the hint, or a
///   cycle of the floating-point predicates on near-degenerate tetrahedra) scans every
///   tetrahedron for the one that holds the point (O(tetrahedra)); only a point that none holds
///   is clamped. So a point inside the hull never gets hull weights from a cut-off walk.
/// - Predicates here are plain floating point: on a shared face or edge the weights agree with
///   the library's to rounding.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <glm/vec3.hpp>
#include <glm/geometric.hpp>

#include "probeplace/core/geometry.hpp"
#include "probeplace/core/visibility.hpp"

namespace probeplace {
namespace runtime {

inline constexpr std::uint32_t kNoTet = 0xFFFFFFFFu;

/// Result of a lookup: four probe indices and weights summing to 1 (unused slots weight 0).
struct Weights {
    std::uint32_t probes[4] = {0, 0, 0, 0};
    float weights[4] = {0, 0, 0, 0};
    bool outside = false;
};

class ProbeVolume {
public:
    /// positions: N probes; tetrahedra: T quadruples of probe indices (either orientation);
    /// coefficients: N * floats_per_probe floats (coefficient-major, RGB inside, as in
    /// probeplace/probes@1). Throws std::invalid_argument on inconsistent input.
    ProbeVolume(std::vector<glm::vec3> positions, std::vector<std::array<std::uint32_t, 4>> tetrahedra,
                std::vector<float> coefficients, std::size_t floats_per_probe)
        : positions_(std::move(positions)), tets_(std::move(tetrahedra)),
          coefficients_(std::move(coefficients)), stride_(floats_per_probe) {
        if (tets_.empty()) throw std::invalid_argument("ProbeVolume: no tetrahedra");
        if (coefficients_.size() != positions_.size() * stride_)
            throw std::invalid_argument("ProbeVolume: coefficient count does not match probes");
        for (auto& t : tets_) {
            for (const std::uint32_t v : t)
                if (v >= positions_.size()) throw std::invalid_argument("ProbeVolume: tetrahedron index out of range");
            if (volume(t) < 0) std::swap(t[2], t[3]);  // make every tetrahedron positive
        }
        neighbors_.assign(tets_.size(), {kNoTet, kNoTet, kNoTet, kNoTet});
        // Pair faces by sorting (sorted vertex triple, tet*4 + face): shared faces end up adjacent.
        std::vector<std::pair<std::array<std::uint32_t, 3>, std::uint32_t>> faces;
        faces.reserve(4 * tets_.size());
        for (std::uint32_t t = 0; t < tets_.size(); ++t)
            for (int i = 0; i < 4; ++i) {
                auto f = face(t, i);
                std::sort(f.begin(), f.end());
                faces.push_back({f, t * 4 + static_cast<std::uint32_t>(i)});
            }
        std::sort(faces.begin(), faces.end());
        for (std::size_t i = 0; i < faces.size();) {
            if (i + 1 < faces.size() && faces[i].first == faces[i + 1].first) {
                if (i + 2 < faces.size() && faces[i + 2].first == faces[i].first)
                    throw std::invalid_argument("ProbeVolume: a face is shared by more than two tetrahedra");
                const std::uint32_t x = faces[i].second, y = faces[i + 1].second;
                neighbors_[x / 4][x % 4] = y;
                neighbors_[y / 4][y % 4] = x;
                i += 2;
            } else {
                hull_.push_back(faces[i].second);
                i += 1;
            }
        }
        std::sort(hull_.begin(), hull_.end());
    }

    std::size_t probe_count() const { return positions_.size(); }
    /// Steps a walk may take before locate() scans instead (default: 4 per tetrahedron, which
    /// no walk on a Delaunay tetrahedralization needs). An engine with a per-query budget may
    /// lower it: the result is the same, the worst case cheaper or dearer.
    std::size_t walk_limit() const { return walk_limit_; }
    void set_walk_limit(std::size_t steps) { walk_limit_ = steps; }
    std::size_t floats_per_probe() const { return stride_; }
    const std::vector<std::array<std::uint32_t, 4>>& tetrahedra() const { return tets_; }

    /// Interpolation weights at p. hint: the tetrahedron of the caller's previous query (or
    /// kNoTet); updated to this query's tetrahedron.
    Weights locate(const glm::vec3& p, std::uint32_t& hint) const {
        std::uint32_t t = hint < tets_.size() ? hint : 0;
        for (std::size_t step = 0;; ++step) {
            if (step == walk_limit_) return scan(p, hint);
            int exit = -1;
            double worst = 0.0;
            for (int i = 0; i < 4; ++i) {
                const auto f = face(t, i);
                const double o = orient(positions_[f[0]], positions_[f[1]], positions_[f[2]], p);
                if (o < worst) { worst = o; exit = i; }
            }
            if (exit < 0) {
                hint = t;
                return barycentric(t, p);
            }
            const std::uint32_t next = neighbors_[t][exit];
            if (next == kNoTet) break;  // leaving through the hull
            t = next / 4;
        }
        return clamp(p, hint);
    }

    /// Visibility data for every probe (kVisibilityFloats each, probes@1's "visibility"); an
    /// empty vector turns the weighting off. Throws std::invalid_argument on a wrong size.
    void set_visibility(std::vector<float> moments) {
        if (!moments.empty() && moments.size() != positions_.size() * kVisibilityFloats)
            throw std::invalid_argument("ProbeVolume: visibility needs " + std::to_string(kVisibilityFloats) +
                                        " floats per probe");
        visibility_ = std::move(moments);
    }
    bool has_visibility() const { return !visibility_.empty(); }

    /// locate's weights, reweighted by visibility when set (else the same).
    Weights visible_weights(const glm::vec3& p, std::uint32_t& hint) const {
        Weights w = locate(p, hint);
        if (!visibility_.empty())
            weight_by_visibility(positions_.data(), visibility_.data(), w.probes, w.weights, 4, glm::dvec3(p));
        return w;
    }

    /// Interpolated coefficients at p into out[floats_per_probe()] (visibility-weighted when set).
    void sample(const glm::vec3& p, std::uint32_t& hint, float* out) const {
        const Weights w = visible_weights(p, hint);
        for (std::size_t k = 0; k < stride_; ++k) out[k] = 0.0f;
        for (int j = 0; j < 4; ++j) {
            if (w.weights[j] == 0.0f) continue;
            const float* c = coefficients_.data() + w.probes[j] * stride_;
            for (std::size_t k = 0; k < stride_; ++k) out[k] += w.weights[j] * c[k];
        }
    }

private:
    std::array<std::uint32_t, 3> face(std::uint32_t t, int i) const {
        using detail::kFace;
        return {tets_[t][kFace[i][0]], tets_[t][kFace[i][1]], tets_[t][kFace[i][2]]};
    }
    static double orient(const glm::vec3& a, const glm::vec3& b, const glm::vec3& c, const glm::vec3& d) {
        const glm::dvec3 u = glm::dvec3(b) - glm::dvec3(a), v = glm::dvec3(c) - glm::dvec3(a),
                         w = glm::dvec3(d) - glm::dvec3(a);
        return glm::dot(u, glm::cross(v, w));
    }
    double volume(const std::array<std::uint32_t, 4>& t) const {
        return orient(positions_[t[0]], positions_[t[1]], positions_[t[2]], positions_[t[3]]);
    }
    Weights barycentric(std::uint32_t t, const glm::vec3& p) const {
        std::array<std::uint32_t, 4> v = tets_[t];
        std::sort(v.begin(), v.end());  // same vertex order as the library
        const glm::vec3 &a = positions_[v[0]], &b = positions_[v[1]], &c = positions_[v[2]], &d = positions_[v[3]];
        const double total = orient(a, b, c, d);
        Weights w;
        const double l[4] = {orient(p, b, c, d) / total, orient(a, p, c, d) / total,
                             orient(a, b, p, d) / total, orient(a, b, c, p) / total};
        for (int j = 0; j < 4; ++j) {
            w.probes[j] = v[j];
            w.weights[j] = static_cast<float>(l[j]);
        }
        return w;
    }
    /// Every tetrahedron's orientation tests at p, as the walk makes them: the first one with
    /// p on no face's outer side holds it; none: p is outside, and is clamped.
    Weights scan(const glm::vec3& p, std::uint32_t& hint) const {
        for (std::uint32_t t = 0; t < tets_.size(); ++t) {
            bool inside = true;
            for (int i = 0; i < 4 && inside; ++i) {
                const auto f = face(t, i);
                inside = orient(positions_[f[0]], positions_[f[1]], positions_[f[2]], p) >= 0.0;
            }
            if (inside) {
                hint = t;
                return barycentric(t, p);
            }
        }
        return clamp(p, hint);
    }
    Weights clamp(const glm::vec3& p, std::uint32_t& hint) const {
        double best = INFINITY;
        Weights result;
        result.outside = true;
        for (const std::uint32_t hf : hull_) {
            auto f = face(hf / 4, static_cast<int>(hf % 4));
            std::sort(f.begin(), f.end());
            double w[3];
            const double d2 = closest(positions_[f[0]], positions_[f[1]], positions_[f[2]], p, w);
            if (d2 < best) {
                best = d2;
                hint = hf / 4;
                for (int j = 0; j < 3; ++j) {
                    result.probes[j] = f[j];
                    result.weights[j] = static_cast<float>(w[j]);
                }
                result.probes[3] = f[0];
                result.weights[3] = 0.0f;
            }
        }
        return result;
    }
    /// The library's nearest-point rule (probeplace/core/geometry.hpp), in double precision.
    static double closest(const glm::vec3& a, const glm::vec3& b, const glm::vec3& c, const glm::vec3& p, double* w) {
        const double da[3] = {a.x, a.y, a.z}, db[3] = {b.x, b.y, b.z}, dc[3] = {c.x, c.y, c.z}, dp[3] = {p.x, p.y, p.z};
        return detail::closest_on_triangle(da, db, dc, dp, w);
    }

    std::vector<float> visibility_;
    std::vector<glm::vec3> positions_;
    std::vector<std::array<std::uint32_t, 4>> tets_;
    std::vector<std::array<std::uint32_t, 4>> neighbors_;
    std::vector<std::uint32_t> hull_;
    std::vector<float> coefficients_;
    std::size_t stride_;
    std::size_t walk_limit_ = 4 * tets_.size() + 16;
};

}  // namespace runtime
}  // namespace probeplace
