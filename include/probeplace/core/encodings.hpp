/// @file
/// @brief Probe encodings: real spherical harmonics up to L1 (SH2) and L2 (SH3), and Valve's
/// ambient cube, behind one compile-time interface.
///
/// ## The Encoding interface (duck-typed, checked by is_encoding / PROBEPLACE_CHECK_ENCODING)
/// ```
/// struct E {
///   static constexpr int kCount;                    // coefficients per colour channel
///   static constexpr const char* kName;             // "sh2", "sh3" or "ambient_cube"
///   using Coefficients = std::array<glm::vec3, kCount>;  // RGB per coefficient
///   static void basis(const glm::dvec3& unit_dir, double* out);  // kCount basis values
///   static double irradiance_factor(int k);         // radiance -> irradiance, per coefficient
///   static double mean_factor(int k);               // coefficient k's mean over the sphere
///   static constexpr int kMeanCount;                // optional: mean_factor is 0 from here on
///   static void finish_projection(const Moments&, Coefficients&);  // moments -> coefficients
///   // Moments = std::array<glm::dvec3, kCount>: projections accumulate in double precision
/// };
/// ```
/// All other operations (projection, reconstruction, blending, batched evaluation) are free
/// functions written once against that interface.
///
/// ## Spherical harmonics convention (SH2 = first 4, SH3 = all 9)
/// Orthonormal real SH, index k = l(l+1)+m, no Condon-Shortley phase, for a unit direction
/// d = (x, y, z) in the caller's world frame (probeplace applies no axis swap):
///   Y0 = 1/(2 sqrt(pi))
///   Y1 = sqrt(3/(4pi)) y,   Y2 = sqrt(3/(4pi)) z,   Y3 = sqrt(3/(4pi)) x
///   Y4 = sqrt(15/(4pi)) xy, Y5 = sqrt(15/(4pi)) yz, Y6 = sqrt(5/(16pi)) (3z^2 - 1),
///   Y7 = sqrt(15/(4pi)) xz, Y8 = sqrt(15/(16pi)) (x^2 - y^2)
/// Coefficients are c_k = integral of L(w) Y_k(w) dw. Radiance L(d) = sum c_k Y_k(d).
/// Irradiance E(n) = sum A_l c_k Y_k(n), with the clamped-cosine convolution factors
/// A_0 = pi, A_1 = 2pi/3, A_2 = pi/4 (Ramamoorthi and Hanrahan 2001).
///
/// ## Ambient cube convention
/// Six RGB values in the order +X, -X, +Y, -Y, +Z, -Z. The basis is B_k(d) = d_a^2 when the
/// component d_a has the face's sign, else 0; the six functions sum to 1 everywhere, so
/// f(d) = sum c_k B_k(d) = x^2 c[x>=0 ? +X : -X] + y^2 c[..] + z^2 c[..].
/// Projection is the least-squares fit of f to the sampled function: it accumulates the moments
/// b_k = integral L B_k and solves G c = b with the Gram matrix G_jk = integral B_j B_k
/// (2pi/5 on the diagonal, pi/15 between faces of different axes, 0 between opposite faces).
/// As in Valve's Source engine the cube is a low-pass signal used for both quantities:
/// radiance(d) = f(d) and irradiance(n) = pi f(n), which is exact for a constant environment.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <type_traits>
#include <vector>

#include <glm/vec3.hpp>
#include <glm/geometric.hpp>

#include "probeplace/core/directions.hpp"
#include "probeplace/core/platform.hpp"

namespace probeplace {

inline constexpr double kPi = 3.14159265358979323846264338327950288;

/// Real spherical harmonics up to band `Bands - 1` (2 bands: 4 coefficients; 3 bands: 9).
template <int Bands>
struct SphericalHarmonics {
    static_assert(Bands == 2 || Bands == 3, "probeplace supports SH with 2 or 3 bands");
    static constexpr int kBands = Bands;
    static constexpr int kCount = Bands * Bands;
    static constexpr const char* kName = Bands == 2 ? "sh2" : "sh3";
    using Coefficients = std::array<glm::vec3, kCount>;

    static constexpr int band(int k) { return k == 0 ? 0 : (k < 4 ? 1 : 2); }

    static void basis(const glm::dvec3& d, double* out) {
        const double c0 = 0.28209479177387814347;  // 1/(2 sqrt(pi))
        const double c1 = 0.48860251190291992159;  // sqrt(3/(4pi))
        out[0] = c0;
        out[1] = c1 * d.y;
        out[2] = c1 * d.z;
        out[3] = c1 * d.x;
        if constexpr (Bands == 3) {
            const double c2 = 1.09254843059207907054;  // sqrt(15/(4pi))
            const double c6 = 0.31539156525252000603;  // sqrt(5/(16pi))
            const double c8 = 0.54627421529603953527;  // sqrt(15/(16pi))
            out[4] = c2 * d.x * d.y;
            out[5] = c2 * d.y * d.z;
            out[6] = c6 * (3.0 * d.z * d.z - 1.0);
            out[7] = c2 * d.x * d.z;
            out[8] = c8 * (d.x * d.x - d.y * d.y);
        }
    }
    static double irradiance_factor(int k) {
        const int l = band(k);
        return l == 0 ? kPi : (l == 1 ? 2.0 * kPi / 3.0 : kPi / 4.0);
    }
    static double mean_factor(int k) { return k == 0 ? 0.28209479177387814347 : 0.0; }
    static constexpr int kMeanCount = 1;  // the mean is the DC term's
    /// Orthonormal basis: the moments are the coefficients.
    static void finish_projection(const std::array<glm::dvec3, kCount>& m, Coefficients& c) {
        for (int k = 0; k < kCount; ++k) c[k] = glm::vec3(m[k]);
    }
};

using SH2 = SphericalHarmonics<2>;
using SH3 = SphericalHarmonics<3>;

/// Valve's ambient cube (see the file comment for the convention).
struct AmbientCube {
    static constexpr int kCount = 6;
    static constexpr const char* kName = "ambient_cube";
    using Coefficients = std::array<glm::vec3, kCount>;

    static void basis(const glm::dvec3& d, double* out) {
        out[0] = d.x >= 0.0 ? d.x * d.x : 0.0;
        out[1] = d.x < 0.0 ? d.x * d.x : 0.0;
        out[2] = d.y >= 0.0 ? d.y * d.y : 0.0;
        out[3] = d.y < 0.0 ? d.y * d.y : 0.0;
        out[4] = d.z >= 0.0 ? d.z * d.z : 0.0;
        out[5] = d.z < 0.0 ? d.z * d.z : 0.0;
    }
    static double irradiance_factor(int) { return kPi; }
    static double mean_factor(int) { return 1.0 / 6.0; }  // integral of B_k is 2pi/3

    /// Inverse of the Gram matrix G (see the file comment), solved once in double precision.
    static const std::array<std::array<double, 6>, 6>& inverse_gram() {
        static const std::array<std::array<double, 6>, 6> inverse = [] {
            double g[6][12] = {};
            for (int j = 0; j < 6; ++j) {
                for (int k = 0; k < 6; ++k) {
                    g[j][k] = j == k ? 2.0 * kPi / 5.0 : ((j / 2) == (k / 2) ? 0.0 : kPi / 15.0);
                }
                g[j][6 + j] = 1.0;
            }
            for (int c = 0; c < 6; ++c) {  // Gauss-Jordan; G is symmetric positive definite
                const double pivot = g[c][c];
                for (int k = 0; k < 12; ++k) g[c][k] /= pivot;
                for (int r = 0; r < 6; ++r) {
                    if (r == c) continue;
                    const double f = g[r][c];
                    for (int k = 0; k < 12; ++k) g[r][k] -= f * g[c][k];
                }
            }
            std::array<std::array<double, 6>, 6> out{};
            for (int j = 0; j < 6; ++j)
                for (int k = 0; k < 6; ++k) out[j][k] = g[j][6 + k];
            return out;
        }();
        return inverse;
    }
    static void finish_projection(const std::array<glm::dvec3, kCount>& m, Coefficients& c) {
        const auto& inv = inverse_gram();
        for (int j = 0; j < 6; ++j) {
            glm::dvec3 sum(0.0);
            for (int k = 0; k < 6; ++k) sum += inv[j][k] * m[k];
            c[j] = glm::vec3(sum);
        }
    }
};

// ------------------------------------------------------------------ interface check
namespace detail {
template <class E, class = void>
struct IsEncoding : std::false_type {};
template <class E>
struct IsEncoding<E, std::void_t<decltype(E::kCount), decltype(E::kName), typename E::Coefficients,
                                 decltype(E::basis(std::declval<const glm::dvec3&>(),
                                                   std::declval<double*>())),
                                 decltype(E::irradiance_factor(0)), decltype(E::mean_factor(0)),
                                 decltype(E::finish_projection(
                                     std::declval<const std::array<glm::dvec3, static_cast<std::size_t>(E::kCount)>&>(),
                                     std::declval<typename E::Coefficients&>()))>>
    : std::bool_constant<std::is_same_v<typename E::Coefficients,
                                        std::array<glm::vec3, static_cast<std::size_t>(E::kCount)>>> {};
}  // namespace detail

/// True when E satisfies the Encoding interface documented at the top of this file.
template <class E>
inline constexpr bool is_encoding_v = detail::IsEncoding<E>::value;

#if defined(__cpp_concepts) && __cpp_concepts >= 201907L
template <class E>
concept Encoding = is_encoding_v<E>;
#endif

#define PROBEPLACE_CHECK_ENCODING(E)                                                        \
    static_assert(::probeplace::is_encoding_v<E>,                                          \
                  "probeplace: " #E " does not satisfy the Encoding interface "            \
                  "(kCount, kName, Coefficients, basis, irradiance_factor, mean_factor, "   \
                  "finish_projection(moments, out)); see probeplace/core/encodings.hpp")

PROBEPLACE_CHECK_ENCODING(SH2);
PROBEPLACE_CHECK_ENCODING(SH3);
PROBEPLACE_CHECK_ENCODING(AmbientCube);

/// What the metric and the evaluators compare: incoming radiance in a direction, or the
/// irradiance on a surface facing that direction.
enum class Quantity { irradiance, radiance };

// ------------------------------------------------------------------ projection
/// Projection moments b_k = integral L B_k, accumulated in double precision (a bake adds
/// thousands of samples per probe; float sums would lose the 1e-4 the metric can see).
template <class E>
using Moments = std::array<glm::dvec3, static_cast<std::size_t>(E::kCount)>;

/// Monte-Carlo projection: adds weight * radiance * B_k(dir) to the moments. For uniform sphere
/// sampling with n samples the weight is 4pi/n. Call finish_projection once at the end.
template <class E>
void accumulate(Moments<E>& moments, const glm::dvec3& unit_dir, const glm::dvec3& radiance,
                double weight) {
    double b[E::kCount];
    E::basis(unit_dir, b);
    for (int k = 0; k < E::kCount; ++k) moments[k] += radiance * (weight * b[k]);
}

/// Coefficients from accumulated moments (identity for SH, the least-squares solve for the cube).
template <class E>
typename E::Coefficients finish_projection(const Moments<E>& moments) {
    typename E::Coefficients c{};
    E::finish_projection(moments, c);
    return c;
}

// ------------------------------------------------------------------ reconstruction
/// Radiance arriving from unit direction d. May be negative for SH (ringing); see
/// has_negative_lobes.
template <class E>
glm::vec3 radiance(const typename E::Coefficients& c, const glm::dvec3& d) {
    double b[E::kCount];
    E::basis(d, b);
    glm::dvec3 sum(0.0);
    for (int k = 0; k < E::kCount; ++k) sum += b[k] * glm::dvec3(c[k]);
    return glm::vec3(sum);
}

/// Irradiance on a surface with unit normal n (clamped-cosine convolution, see file comment).
template <class E>
glm::vec3 irradiance(const typename E::Coefficients& c, const glm::dvec3& n) {
    double b[E::kCount];
    E::basis(n, b);
    glm::dvec3 sum(0.0);
    for (int k = 0; k < E::kCount; ++k) sum += (b[k] * E::irradiance_factor(k)) * glm::dvec3(c[k]);
    return glm::vec3(sum);
}

/// Luminance of linear RGB with the metric's YCoCg weights: Y = (R + 2G + B) / 4.
inline float luminance(const glm::vec3& c) { return 0.25f * (c.x + 2.0f * c.y + c.z); }

/// A display exposure for a probe set: 1 / the median luminance of its upward (+y) irradiance,
/// 1 when that is not positive. Shared by the run's pictures and the viewer.
template <class E>
float display_exposure(const std::vector<typename E::Coefficients>& probes) {
    std::vector<float> lum;
    lum.reserve(probes.size());
    for (const auto& c : probes) lum.push_back(luminance(irradiance<E>(c, glm::dvec3(0, 1, 0))));
    if (lum.empty()) return 1.0f;
    std::nth_element(lum.begin(), lum.begin() + static_cast<std::ptrdiff_t>(lum.size() / 2), lum.end());
    const float m = lum[lum.size() / 2];
    return m > 0.0f && std::isfinite(m) ? 1.0f / m : 1.0f;
}

/// How many leading coefficients the sphere mean reads: E::kMeanCount when the encoding
/// declares it (its mean_factor is 0 beyond), else all kCount.
template <class E, class = void>
struct mean_count : std::integral_constant<int, E::kCount> {};
template <class E>
struct mean_count<E, std::void_t<decltype(E::kMeanCount)>> : std::integral_constant<int, E::kMeanCount> {};

/// Mean radiance over the sphere. The mean irradiance over all normals is pi times this. Reads
/// only the first mean_count<E> coefficients (the terms skipped are zeros, so the sum is the
/// same; callers that need the mean alone may leave the others unset).
template <class E>
glm::vec3 mean(const typename E::Coefficients& c) {
    glm::dvec3 sum(0.0);
    for (int k = 0; k < mean_count<E>::value; ++k) sum += E::mean_factor(k) * glm::dvec3(c[k]);
    return glm::vec3(sum);
}

/// out = sum_i weights[i] * probes[i] (linear blend for interpolation). count may be 0.
template <class E>
void blend(const typename E::Coefficients* const* probes, const float* weights, int count,
           typename E::Coefficients& out) {
    for (int k = 0; k < E::kCount; ++k) out[k] = glm::vec3(0.0f);
    for (int i = 0; i < count; ++i)
        for (int k = 0; k < E::kCount; ++k) out[k] += weights[i] * (*probes[i])[k];
}

// ------------------------------------------------------------------ de-ringing
/// Hanning window of strength s in [0, 1]: band l is scaled by h_l = (1 + cos(pi s l / lmax)) / 2.
/// s = 0 changes nothing; s = 1 removes the top band. DC (l = 0) is never changed, so the mean
/// and any constant environment are preserved. Only defined for SH encodings.
template <class E>
void apply_hanning_window(typename E::Coefficients& c, double strength) {
    static_assert(E::kCount == 4 || E::kCount == 9, "de-ringing is defined for SH encodings only");
    const int lmax = E::kBands - 1;
    for (int k = 1; k < E::kCount; ++k) {
        const double h = 0.5 * (1.0 + std::cos(kPi * strength * E::band(k) / lmax));
        c[k] *= static_cast<float>(h);
    }
}

/// Smallest reconstructed value (over colour channels and `samples` Fibonacci directions) of
/// the given quantity. Negative means the reconstruction has negative lobes (dark rings).
template <class E>
float min_reconstruction(const typename E::Coefficients& c, Quantity q = Quantity::radiance,
                         std::size_t samples = 2048) {
    float lowest = INFINITY;
    for (std::size_t i = 0; i < samples; ++i) {
        const glm::dvec3 d = fibonacci_direction(i, samples);
        const glm::vec3 v = q == Quantity::radiance ? radiance<E>(c, d) : irradiance<E>(c, d);
        lowest = std::fmin(lowest, std::fmin(v.x, std::fmin(v.y, v.z)));
    }
    return lowest;
}

/// Whether the reconstruction goes negative anywhere (checked on a dense direction set).
template <class E>
bool has_negative_lobes(const typename E::Coefficients& c, Quantity q = Quantity::radiance) {
    return min_reconstruction<E>(c, q) < 0.0f;
}

/// The smallest Hanning strength (to 1/1024) that makes the reconstruction non-negative, or 1
/// when even the full window does not (then the top band is already gone).
template <class E>
double deringing_strength(const typename E::Coefficients& c, Quantity q = Quantity::radiance) {
    if (!has_negative_lobes<E>(c, q)) return 0.0;
    double lo = 0.0, hi = 1.0;
    for (int it = 0; it < 10; ++it) {
        const double mid = 0.5 * (lo + hi);
        auto w = c;
        apply_hanning_window<E>(w, mid);
        (has_negative_lobes<E>(w, q) ? lo : hi) = mid;
    }
    return hi;
}

// ------------------------------------------------------------------ batched evaluation
/// A fixed set of D unit directions with the basis (for radiance and irradiance) precomputed as
/// a kCount x D matrix, so that evaluating one coefficient set is kCount*D*3 fused multiply-adds
/// with no allocation. Directions are stored contiguously per coefficient for vectorisation.
template <class E>
class EvaluationBasis {
public:
    EvaluationBasis() = default;
    explicit EvaluationBasis(const std::vector<glm::dvec3>& directions) { reset(directions); }

    void reset(const std::vector<glm::dvec3>& directions) {
        directions_ = directions;
        count_ = directions.size();
        radiance_.assign(static_cast<std::size_t>(E::kCount) * count_, 0.0f);
        irradiance_.assign(static_cast<std::size_t>(E::kCount) * count_, 0.0f);
        for (std::size_t d = 0; d < count_; ++d) {
            double b[E::kCount];
            E::basis(directions[d], b);
            for (int k = 0; k < E::kCount; ++k) {
                radiance_[k * count_ + d] = static_cast<float>(b[k]);
                irradiance_[k * count_ + d] = static_cast<float>(b[k] * E::irradiance_factor(k));
            }
        }
    }
    std::size_t size() const { return count_; }
    const std::vector<glm::dvec3>& directions() const { return directions_; }
    /// The basis values of quantity q, coefficient-major: entry (k, d) at [k * size() + d].
    const float* matrix(Quantity q) const {
        return q == Quantity::radiance ? radiance_.data() : irradiance_.data();
    }

    /// Writes the quantity in every direction to r[D], g[D], b[D] (distinct buffers).
    void evaluate(const typename E::Coefficients& c, Quantity q, float* PROBEPLACE_RESTRICT r,
                  float* PROBEPLACE_RESTRICT g, float* PROBEPLACE_RESTRICT b) const {
        evaluate_fixed<0>(c, q, r, g, b);
    }
    /// evaluate() for a basis of exactly N directions (N = 0: any), so that the loops unroll.
    /// Out of line: one body per N, so that every caller (the metric's stored reference samples
    /// and its candidates) gets bit-identical values. Inlined, GCC contracted the multiply-adds
    /// differently per call site, and a reference differed from itself in the last bit.
    template <std::size_t N>
#if defined(__GNUC__)
    __attribute__((noinline))
#endif
    void evaluate_fixed(const typename E::Coefficients& c, Quantity q, float* PROBEPLACE_RESTRICT r,
                        float* PROBEPLACE_RESTRICT g, float* PROBEPLACE_RESTRICT b) const {
        const float* PROBEPLACE_RESTRICT m = q == Quantity::radiance ? radiance_.data() : irradiance_.data();
        const std::size_t n = N > 0 ? N : count_;
        {
            const float cr = c[0].x, cg = c[0].y, cb = c[0].z;
            for (std::size_t d = 0; d < n; ++d) {
                r[d] = m[d] * cr;
                g[d] = m[d] * cg;
                b[d] = m[d] * cb;
            }
        }
        for (int k = 1; k < E::kCount; ++k) {
            const float* PROBEPLACE_RESTRICT row = m + k * n;
            const float cr = c[k].x, cg = c[k].y, cb = c[k].z;
            for (std::size_t d = 0; d < n; ++d) {
                r[d] += row[d] * cr;
                g[d] += row[d] * cg;
                b[d] += row[d] * cb;
            }
        }
    }

private:
    std::vector<glm::dvec3> directions_;
    std::size_t count_ = 0;
    std::vector<float> radiance_, irradiance_;
};

}  // namespace probeplace
