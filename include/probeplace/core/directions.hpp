/// @file
/// @brief Well-spread direction sets on the unit sphere (spherical Fibonacci).
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include <glm/vec3.hpp>

namespace probeplace {

/// The i-th of n spherical Fibonacci points (Keinert et al. 2015): z_i = 1 - (2i+1)/n,
/// phi_i = 2*pi*i/golden_ratio. Unit length; n >= 1. Equal-area and free of the octahedral
/// symmetry that makes axis-aligned sets cancel every odd SH band.
inline glm::dvec3 fibonacci_direction(std::size_t i, std::size_t n) {
    const double golden = (1.0 + std::sqrt(5.0)) / 2.0;
    const double z = 1.0 - (2.0 * static_cast<double>(i) + 1.0) / static_cast<double>(n);
    const double r = std::sqrt(std::fmax(0.0, 1.0 - z * z));
    const double two_pi = 6.283185307179586476925286766559;
    double turns = static_cast<double>(i) / golden;
    turns -= std::floor(turns);
    const double phi = two_pi * turns;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

/// n spherical Fibonacci directions (see fibonacci_direction).
inline std::vector<glm::dvec3> fibonacci_directions(std::size_t n) {
    std::vector<glm::dvec3> out(n);
    for (std::size_t i = 0; i < n; ++i) out[i] = fibonacci_direction(i, n);
    return out;
}

} // namespace probeplace
