/// @file
/// @brief Analytic light fields for tests, benchmarks and demos, projected onto any encoding.
///
/// `synthetic_room`: a unit box room (scaled by `size`), with a warm ceiling light over its
/// centre, a red wall at x = 0 and a green wall at x = size.x that bleed colour over a falloff
/// of 0.3 * size.x, and a dim blue-grey ambient term. Radiance arriving from direction w at x:
///   L(x, w) = sum_i c_i a_i(x) max(0, w . d_i(x))^4 + ambient,
/// where d_i points from x to lobe i (the light, or the wall's normal reversed). It is not a
/// bake of the real Cornell box (that is the bake layer's job); it has its features: a
/// luminance peak under the light and chrominance gradients near the coloured walls.
#pragma once

#include <cmath>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include "probeplace/core/directions.hpp"
#include "probeplace/core/encodings.hpp"

namespace probeplace {

/// Radiance of the synthetic room at x from unit direction w (see the file comment).
inline glm::dvec3 synthetic_room_radiance(const glm::dvec3& x, const glm::dvec3& w,
                                          const glm::dvec3& size = glm::dvec3(1.0)) {
    const glm::dvec3 light_pos(0.5 * size.x, 0.98 * size.y, 0.5 * size.z);
    const glm::dvec3 to_light = light_pos - x;
    const double d2 = glm::dot(to_light, to_light) / (size.y * size.y);
    const glm::dvec3 light_dir = to_light / std::sqrt(glm::dot(to_light, to_light) + 1e-12);
    auto lobe = [](double c) { const double m = std::fmax(0.0, c); return (m * m) * (m * m); };
    glm::dvec3 l = glm::dvec3(6.0, 5.0, 3.5) / (d2 + 0.05) * lobe(glm::dot(w, light_dir)) * 0.05;
    const double falloff = 0.3 * size.x;
    l += glm::dvec3(0.9, 0.08, 0.05) * std::exp(-x.x / falloff) * lobe(-w.x);             // red wall
    l += glm::dvec3(0.1, 0.7, 0.08) * std::exp(-(size.x - x.x) / falloff) * lobe(w.x);    // green wall
    l += glm::dvec3(0.35, 0.34, 0.33) * lobe(-w.y) * (0.5 + 0.5 * std::exp(-x.y / (0.5 * size.y)));  // floor
    l += glm::dvec3(0.03, 0.035, 0.045);
    return l;
}

/// Projects a radiance function f(w) onto encoding E with `samples` Fibonacci directions
/// (equal weights 4pi/samples), then finishes the projection.
template <class E, class F>
typename E::Coefficients project_function(F&& f, std::size_t samples = 1024) {
    Moments<E> m{};
    const double weight = 4.0 * kPi / static_cast<double>(samples);
    for (std::size_t i = 0; i < samples; ++i) {
        const glm::dvec3 w = fibonacci_direction(i, samples);
        accumulate<E>(m, w, f(w), weight);
    }
    return finish_projection<E>(m);
}

/// The synthetic room at x, projected onto E.
template <class E>
typename E::Coefficients synthetic_room(const glm::dvec3& x, const glm::dvec3& size = glm::dvec3(1.0)) {
    return project_function<E>([&](const glm::dvec3& w) { return synthetic_room_radiance(x, w, size); });
}

}  // namespace probeplace
