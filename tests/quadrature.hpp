// Independent sphere quadrature for tests: a midpoint rule in (theta, phi) with sin(theta)
// weights. It shares nothing with the Fibonacci sets the library uses.
#pragma once

#include <cmath>
#include <functional>

#include <glm/vec3.hpp>

namespace test {

inline constexpr double kPi = 3.14159265358979323846;

/// Calls f(direction, weight) for a (2n x n) latitude-longitude grid whose weights sum to 4 pi.
inline void sphere_quadrature(int n, const std::function<void(const glm::dvec3&, double)>& f) {
    const double dt = kPi / n, dp = 2.0 * kPi / (2 * n);
    for (int i = 0; i < n; ++i) {
        const double theta = (i + 0.5) * dt;
        // exact band area instead of sin(theta) dt, so constants integrate exactly
        const double w = (std::cos(i * dt) - std::cos((i + 1) * dt)) * dp;
        for (int j = 0; j < 2 * n; ++j) {
            const double phi = (j + 0.5) * dp;
            f({std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)}, w);
        }
    }
}

}  // namespace test
