/// @file
/// @brief Per-probe visibility for leak-aware interpolation: octahedral maps of the first-hit
/// distance's moments (mean and mean square per direction, 8 x 8 texels per probe, as DDGI's
/// depth maps; Majercik et al. 2019, "Dynamic Diffuse Global Illumination with Ray-Traced
/// Irradiance Fields", and NVIDIA RTXGI's DDGIGetVolumeIrradiance), and the Chebyshev test that
/// down-weights a probe for a point it cannot see (behind a wall). Standard library and GLM only:
/// an engine copies this header with runtime.hpp.
///
/// ## The data (probeplace visibility@1)
/// Per probe kVisibilityFloats = 2 x 8 x 8 floats: texel (i, j) (i across, j down, row-major,
/// j * 8 + i) holds (mean distance, mean squared distance) at floats 2 (j * 8 + i) and +1. Texel
/// centres map to directions by the octahedral map below; distances are world units, each ray's
/// first-hit distance capped at the bake's `max_distance` (a miss counts as max_distance).
///
/// ## The weighting
/// For a point x and a probe at p with d = |x - p| and (mu, m2) bilinearly fetched in direction
/// (x - p) / d: visibility 1 when d <= mu, else the one-sided Chebyshev bound
/// s = sigma^2 / (sigma^2 + (d - mu)^2) with sigma^2 = max(m2 - mu^2, kVarianceFloor * mu^2),
/// cubed (RTXGI's sharpening) and floored at kMinVisibility. The barycentric weights are multiplied by the
/// visibilities and renormalised; if every product is zero they are left as they were.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

namespace probeplace {

inline constexpr int kVisibilityTexels = 8;  ///< texels per side of a probe's octahedral map
inline constexpr std::size_t kVisibilityFloats = 2u * kVisibilityTexels * kVisibilityTexels;
inline constexpr const char* kVisibilityFormat = "probeplace/visibility@1";
/// The smallest variance, relative to mu^2: a flat wall seen by a texel has m2 = mu^2 exactly,
/// and a zero variance would make the test a step at the wall's distance.
inline constexpr double kVarianceFloor = 1e-4;
/// The smallest visibility weight: a probe is never ignored outright, so that a point every
/// probe of its tetrahedron fails to see still gets a blend.
inline constexpr double kMinVisibility = 1e-3;

/// The octahedral map (Cigolle et al. 2014): a unit direction to [0, 1]^2 and back.
inline glm::dvec2 octahedral_uv(const glm::dvec3& d) {
    const double l1 = std::fabs(d.x) + std::fabs(d.y) + std::fabs(d.z);
    double u = d.x / l1, v = d.z / l1;
    if (d.y < 0.0) {
        const double fu = (1.0 - std::fabs(v)) * (u >= 0.0 ? 1.0 : -1.0);
        const double fv = (1.0 - std::fabs(u)) * (v >= 0.0 ? 1.0 : -1.0);
        u = fu;
        v = fv;
    }
    return {0.5 * (u + 1.0), 0.5 * (v + 1.0)};
}

inline glm::dvec3 octahedral_direction(const glm::dvec2& uv) {
    const double u = 2.0 * uv.x - 1.0, v = 2.0 * uv.y - 1.0;
    glm::dvec3 d(u, 1.0 - std::fabs(u) - std::fabs(v), v);
    if (d.y < 0.0) {
        const double x = (1.0 - std::fabs(v)) * (u >= 0.0 ? 1.0 : -1.0);
        const double z = (1.0 - std::fabs(u)) * (v >= 0.0 ? 1.0 : -1.0);
        d.x = x;
        d.z = z;
    }
    return glm::normalize(d);
}

/// The direction of texel (i, j)'s centre.
inline glm::dvec3 texel_direction(int i, int j) {
    return octahedral_direction({(i + 0.5) / kVisibilityTexels, (j + 0.5) / kVisibilityTexels});
}

namespace detail {
/// Texel (i, j) with the octahedral map's borders wrapped: stepping off an edge lands on the
/// same edge mirrored (the map folds there), and off a corner on the opposite corner.
inline int wrapped_texel(int i, int j) {
    const int n = kVisibilityTexels;
    if (i < 0 || i >= n) {
        i = i < 0 ? 0 : n - 1;
        j = n - 1 - j;
    }
    if (j < 0 || j >= n) {
        j = j < 0 ? 0 : n - 1;
        i = n - 1 - i;
    }
    return j * n + i;
}
}  // namespace detail

/// (mean, mean square) of `moments` (kVisibilityFloats floats) in direction d, bilinear between
/// the four nearest texel centres (wrapped across the map's folds).
inline glm::dvec2 visibility_moments(const float* moments, const glm::dvec3& d) {
    const glm::dvec2 uv = octahedral_uv(d) * double(kVisibilityTexels) - 0.5;
    const int i0 = static_cast<int>(std::floor(uv.x)), j0 = static_cast<int>(std::floor(uv.y));
    const double fx = uv.x - i0, fy = uv.y - j0;
    glm::dvec2 out(0.0);
    for (int c = 0; c < 4; ++c) {
        const int di = c & 1, dj = c >> 1;
        const double w = (di ? fx : 1.0 - fx) * (dj ? fy : 1.0 - fy);
        const int t = detail::wrapped_texel(i0 + di, j0 + dj);
        out += w * glm::dvec2(moments[2 * t], moments[2 * t + 1]);
    }
    return out;
}

/// How far a probe at `probe` with `moments` sees towards `point`: 1 when the point is nearer
/// than the mean first-hit distance that way, else the cubed Chebyshev bound (floored at
/// kMinVisibility).
inline double chebyshev_visibility(const float* moments, const glm::dvec3& probe, const glm::dvec3& point) {
    const glm::dvec3 to = point - probe;
    const double d = glm::length(to);
    if (!(d > 0.0)) return 1.0;
    const glm::dvec2 m = visibility_moments(moments, to / d);
    if (d <= m.x) return 1.0;
    const double variance = std::max(m.y - m.x * m.x, kVarianceFloor * m.x * m.x);
    const double s = variance / (variance + (d - m.x) * (d - m.x));
    return std::max(s * s * s, kMinVisibility);
}

/// Multiplies `count` weights of the probes `ids` by their visibility towards `point` and
/// renormalises (unchanged when every product is zero). `visibility` holds kVisibilityFloats
/// per probe, indexed by id; `positions` likewise. Weights of zero stay zero. count <= 16 (the
/// four of a tetrahedron; more are left unweighted).
template <class Vec3>
void weight_by_visibility(const Vec3* positions, const float* visibility, const std::uint32_t* ids, float* weights,
                          int count, const glm::dvec3& point) {
    double w[16], sum = 0.0;
    count = std::min(count, 16);
    for (int k = 0; k < count; ++k) {
        w[k] = 0.0;
        if (weights[k] == 0.0f) continue;
        const glm::dvec3 p(positions[ids[k]].x, positions[ids[k]].y, positions[ids[k]].z);
        w[k] = double(weights[k]) * chebyshev_visibility(visibility + std::size_t(ids[k]) * kVisibilityFloats, p, point);
        sum += w[k];
    }
    if (!(sum > 0.0)) return;
    for (int k = 0; k < count; ++k) weights[k] = static_cast<float>(w[k] / sum);
}

/// Accumulates one probe's rays into its map: each ray adds its capped distance and square to
/// every texel with weight max(0, cos)^kLobePower of the angle to the texel's centre (DDGI's
/// depth lobe), so each texel holds the moments over a narrow cone around its direction.
class VisibilityAccumulator {
public:
    static constexpr int kLobePower = 32;
    VisibilityAccumulator() {
        for (int j = 0; j < kVisibilityTexels; ++j)
            for (int i = 0; i < kVisibilityTexels; ++i) centres_[std::size_t(j * kVisibilityTexels + i)] = texel_direction(i, j);
    }
    void add(const glm::dvec3& direction, double distance) {
        for (std::size_t t = 0; t < centres_.size(); ++t) {
            const double c = glm::dot(direction, centres_[t]);
            if (c <= 0.0) continue;
            double w = c;
            for (int k = 0; k < 5; ++k) w *= w;  // c^32
            sum_[t] += glm::dvec3(w, w * distance, w * distance * distance);
        }
    }
    /// The moments (kVisibilityFloats floats); a texel no ray reached holds `fallback`.
    void finish(float* out, double fallback) const {
        for (std::size_t t = 0; t < centres_.size(); ++t) {
            const bool seen = sum_[t].x > 0.0;
            out[2 * t] = static_cast<float>(seen ? sum_[t].y / sum_[t].x : fallback);
            out[2 * t + 1] = static_cast<float>(seen ? sum_[t].z / sum_[t].x : fallback * fallback);
        }
    }

private:
    std::array<glm::dvec3, kVisibilityTexels * kVisibilityTexels> centres_{};
    std::array<glm::dvec3, kVisibilityTexels * kVisibilityTexels> sum_{};
};

}  // namespace probeplace
