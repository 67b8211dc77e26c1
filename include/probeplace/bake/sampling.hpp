/// @file
/// @brief Sampling for the baker: a counter-based random stream, the R2 low-discrepancy sequence
/// with Cranley-Patterson rotation, and the warps (sphere, cosine hemisphere, cone, triangle).
/// GLM only.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

#include <glm/geometric.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "probeplace/core/encodings.hpp"
#include "probeplace/core/geometry.hpp"

namespace probeplace {

/// A random stream keyed by (seed, a, b): the same key gives the same numbers on any thread,
/// which is what makes a bake independent of the thread count. SplitMix64 (Steele et al. 2014)
/// in counter mode.
class RandomStream {
public:
    RandomStream(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0)
        : state_(detail::splitmix64(detail::splitmix64(seed ^ 0x5851F42D4C957F2Dull) ^ a) ^
                 detail::splitmix64(b + 0x14057B7EF767814Full)) {}
    std::uint64_t next() { return detail::splitmix64(state_++); }
    /// Uniform in [0, 1).
    double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }

private:
    std::uint64_t state_;
};

/// The key of a point's random numbers: its position's float bits, hashed. A probe's bake then
/// depends on where it is, never on its place in a list, the thread count or how the work is
/// split into shards (two probes at one position are one probe and bake alike).
inline std::uint64_t point_key(const glm::vec3& p) {
    std::uint32_t bits[3];
    static_assert(sizeof bits == sizeof(glm::vec3), "glm::vec3 is three floats");
    std::memcpy(bits, &p, sizeof bits);
    // -0 and +0 are one position.
    for (auto& b : bits)
        if (b == 0x80000000u) b = 0;
    std::uint64_t h = 0x243F6A8885A308D3ull;
    for (const auto b : bits) h = detail::splitmix64(h ^ b);
    return h;
}

/// The R_d low-discrepancy sequence (Roberts 2018, "The unreasonable effectiveness of
/// quasirandom sequences"): point n is frac(0.5 + n alpha_i) with alpha_i = phi_d^-(i+1) and phi_d
/// the positive root of x^(d+1) = x + 1 (d = 2 is the R2 sequence, phi_2 the plastic number).
/// `shift` rotates each coordinate modulo 1 (Cranley & Patterson 1976), which makes independent
/// randomised copies for the noise estimate.
template <int D>
class KroneckerSequence {
public:
    KroneckerSequence() {
        double phi = 2.0;
        for (int i = 0; i < 64; ++i) phi -= (std::pow(phi, D + 1) - phi - 1.0) / ((D + 1) * std::pow(phi, D) - 1.0);
        double a = 1.0;
        for (int i = 0; i < D; ++i) alpha_[i] = (a /= phi);
    }
    /// Coordinates of point n, shifted: out[i] in [0, 1).
    void point(std::uint64_t n, const double* shift, double* out) const {
        for (int i = 0; i < D; ++i) {
            const double x = 0.5 + alpha_[i] * static_cast<double>(n) + shift[i];
            out[i] = x - std::floor(x);
        }
    }
    double alpha(int i) const { return alpha_[i]; }

private:
    double alpha_[D];
};

/// sin and cos of an angle in [0, 2 pi] to 2e-9 absolute: quadrant reduction and Taylor
/// polynomials to degree 9 (sin) and 10 (cos) on [-pi/4, pi/4], whose remainders are below
/// (pi/4)^11 / 11! = 1.8e-9. The warps call it once per path vertex; libm's sincos was 11% of the
/// baker's time on the Cornell box (perf), this is a few nanoseconds and deterministic everywhere.
inline void fast_sincos(double x, double& s, double& c) {
    const double half_pi = 1.57079632679489661923;
    const double q = std::nearbyint(x / half_pi);
    const double r = x - q * half_pi, r2 = r * r;
    const double sr = r * (1.0 + r2 * (-1.0 / 6 + r2 * (1.0 / 120 + r2 * (-1.0 / 5040 + r2 * (1.0 / 362880)))));
    const double cr = 1.0 + r2 * (-0.5 + r2 * (1.0 / 24 + r2 * (-1.0 / 720 + r2 * (1.0 / 40320 + r2 * (-1.0 / 3628800)))));
    switch (static_cast<int>(q) & 3) {
        case 0: s = sr; c = cr; break;
        case 1: s = cr; c = -sr; break;
        case 2: s = -sr; c = -cr; break;
        default: s = -cr; c = sr; break;
    }
}

/// Uniform direction on the unit sphere (Archimedes' map: z uniform in [-1, 1]).
inline glm::dvec3 uniform_sphere(const glm::dvec2& u) {
    const double z = 1.0 - 2.0 * u.x;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    double sin_phi, cos_phi;
    fast_sincos(2.0 * kPi * u.y, sin_phi, cos_phi);
    return {r * cos_phi, r * sin_phi, z};
}

/// An orthonormal basis with n as the third axis (Duff et al. 2017, "Building an orthonormal
/// basis, revisited").
inline void orthonormal_basis(const glm::dvec3& n, glm::dvec3& t, glm::dvec3& b) {
    const double sign = std::copysign(1.0, n.z);
    const double a = -1.0 / (sign + n.z);
    const double c = n.x * n.y * a;
    t = {1.0 + sign * n.x * n.x * a, sign * c, -sign * n.x};
    b = {c, sign + n.y * n.y * a, -n.y};
}

/// Cosine-weighted direction about unit n (pdf cos/pi).
inline glm::dvec3 cosine_hemisphere(const glm::dvec3& n, const glm::dvec2& u) {
    const double r = std::sqrt(u.x);
    double sin_phi, cos_phi;
    fast_sincos(2.0 * kPi * u.y, sin_phi, cos_phi);
    glm::dvec3 t, b;
    orthonormal_basis(n, t, b);
    // Unit by construction (t, b, n orthonormal; r^2 + (1 - u.x) = 1): no normalisation needed.
    return t * (r * cos_phi) + b * (r * sin_phi) + n * std::sqrt(std::max(0.0, 1.0 - u.x));
}

/// Uniform direction in the cone of half-angle acos(cos_max) about unit axis.
inline glm::dvec3 uniform_cone(const glm::dvec3& axis, double cos_max, const glm::dvec2& u) {
    const double c = 1.0 - u.x * (1.0 - cos_max);
    const double s = std::sqrt(std::max(0.0, 1.0 - c * c));
    double sin_phi, cos_phi;
    fast_sincos(2.0 * kPi * u.y, sin_phi, cos_phi);
    glm::dvec3 t, b;
    orthonormal_basis(axis, t, b);
    return t * (s * cos_phi) + b * (s * sin_phi) + axis * c;  // unit by construction
}

/// Barycentric weights (w1, w2) of a uniform point on a triangle (w0 = 1 - w1 - w2).
inline glm::dvec2 uniform_triangle(const glm::dvec2& u) {
    const double s = std::sqrt(u.x);
    return {u.y * s, 1.0 - s};
}

/// Power heuristic with beta = 2 (Veach 1997), one sample per strategy.
inline double power_heuristic(double pdf, double other) {
    const double a = pdf * pdf, b = other * other;
    return a + b > 0.0 ? a / (a + b) : 0.0;
}

/// power_heuristic(pdf, other) / pdf for pdf > 0 (what a light sample's contribution needs), with
/// one division instead of two.
inline double power_heuristic_over_pdf(double pdf, double other) {
    return pdf / (pdf * pdf + other * other);
}

}  // namespace probeplace
