/// @file
/// @brief Small geometric kernels shared by the triangulation and the runtime lookup:
/// face tables, Hilbert keys, barycentric weights and nearest points on triangles.
/// GLM-free and allocation-free except hilbert_sorted.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

namespace probeplace {
namespace detail {

/// Face i of a positive tetrahedron (v0..v3): these three vertices, in this order, have v_i on
/// their positive side. For an infinite tetrahedron the same table gives its faces.
inline constexpr int kFace[4][3] = {{1, 3, 2}, {0, 2, 3}, {0, 3, 1}, {0, 1, 2}};

/// Orders a and b (a <= b after) without a branch, and returns whether they were swapped. GCC
/// compiles std::min and std::max on integers to compare-and-jump here, which mispredicts on
/// data-dependent orders; a mask of the comparison does not.
inline std::uint32_t exchange_ids(std::uint32_t& a, std::uint32_t& b) {
    const std::uint32_t x = a, y = b;
    const std::uint32_t swapped = static_cast<std::uint32_t>(x > y);
    const std::uint32_t d = (x ^ y) & (0u - swapped);
    a = x ^ d;
    b = y ^ d;
    return swapped;
}
/// Branch-free min and max of two ids (see exchange_ids).
inline std::uint32_t min_id(std::uint32_t a, std::uint32_t b) {
    return b ^ ((a ^ b) & (0u - static_cast<std::uint32_t>(a < b)));
}
inline std::uint32_t max_id(std::uint32_t a, std::uint32_t b) {
    return a ^ ((a ^ b) & (0u - static_cast<std::uint32_t>(a < b)));
}

/// Sorts n = 3 or 4 ids ascending with a fixed network of min/max exchanges: no branches (the
/// order of a tetrahedron's or triangle's ids is data, and std::sort's insertion sort
/// mispredicted on it for every located point).
template <int N>
inline void sort_ids(std::uint32_t* v) {
    static_assert(N == 3 || N == 4, "networks for 3 and 4 ids");
    auto exchange = [v](int i, int j) { exchange_ids(v[i], v[j]); };
    if constexpr (N == 4) {
        exchange(0, 1); exchange(2, 3); exchange(0, 2); exchange(1, 3); exchange(1, 2);
    } else {
        exchange(0, 1); exchange(1, 2); exchange(0, 1);
    }
}

inline std::uint64_t splitmix64(std::uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

/// 63-bit Hilbert key of 21-bit integer coordinates (Skilling 2004, "Programming the Hilbert
/// curve").
inline std::uint64_t hilbert_key(std::uint32_t x, std::uint32_t y, std::uint32_t z) {
    const int bits = 21;
    std::uint32_t X[3] = {x, y, z};
    const std::uint32_t m = 1u << (bits - 1);
    for (std::uint32_t q = m; q > 1; q >>= 1) {
        const std::uint32_t p = q - 1;
        for (int i = 0; i < 3; ++i) {
            if (X[i] & q) {
                X[0] ^= p;
            } else {
                const std::uint32_t t = (X[0] ^ X[i]) & p;
                X[0] ^= t;
                X[i] ^= t;
            }
        }
    }
    X[1] ^= X[0];
    X[2] ^= X[1];
    std::uint32_t t = 0;
    for (std::uint32_t q = m; q > 1; q >>= 1)
        if (X[2] & q) t ^= q - 1;
    for (int i = 0; i < 3; ++i) X[i] ^= t;
    std::uint64_t key = 0;
    for (int b = bits - 1; b >= 0; --b)
        for (int i = 0; i < 3; ++i) key = (key << 1) | ((X[i] >> b) & 1u);
    return key;
}

/// Closed-containment barycentric weights of q in tetrahedron (a, b, c, d), computed in the given
/// vertex order (callers pass ascending ids for reproducibility).
inline void barycentric(const double* a, const double* b, const double* c, const double* d,
                        const double* q, double* w) {
    auto vol = [](const double* p0, const double* p1, const double* p2, const double* p3) {
        const double u[3] = {p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]};
        const double v[3] = {p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]};
        const double x[3] = {p3[0] - p0[0], p3[1] - p0[1], p3[2] - p0[2]};
        return u[0] * (v[1] * x[2] - v[2] * x[1]) - u[1] * (v[0] * x[2] - v[2] * x[0]) +
               u[2] * (v[0] * x[1] - v[1] * x[0]);
    };
    const double total = vol(a, b, c, d);
    w[0] = vol(q, b, c, d) / total;
    w[1] = vol(a, q, c, d) / total;
    w[2] = vol(a, b, q, d) / total;
    w[3] = vol(a, b, c, q) / total;
}

/// Nearest point of triangle (a, b, c) to q, as barycentric weights w[3], plus its squared
/// distance. Vertex and edge regions are recomputed from the vertex or edge alone (in the given
/// order), so a point nearest to a shared edge gets the same weights from either triangle.
inline double closest_on_triangle(const double* a, const double* b, const double* c,
                                  const double* q, double* w) {
    auto sub = [](const double* x, const double* y, double* r) {
        r[0] = x[0] - y[0]; r[1] = x[1] - y[1]; r[2] = x[2] - y[2];
    };
    auto dot = [](const double* x, const double* y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
    double ab[3], ac[3], ap[3], bp[3], cp[3];
    sub(b, a, ab); sub(c, a, ac); sub(q, a, ap); sub(q, b, bp); sub(q, c, cp);
    const double d1 = dot(ab, ap), d2 = dot(ac, ap), d3 = dot(ab, bp), d4 = dot(ac, bp),
                 d5 = dot(ab, cp), d6 = dot(ac, cp);
    const double vc = d1 * d4 - d3 * d2, vb = d5 * d2 - d1 * d6, va = d3 * d6 - d5 * d4;
    auto edge = [&](const double* p0, const double* p1, int i0, int i1) {
        double e[3], f[3];
        sub(p1, p0, e); sub(q, p0, f);
        const double len = dot(e, e);
        double t = len > 0 ? dot(f, e) / len : 0.0;
        t = std::min(1.0, std::max(0.0, t));
        w[0] = w[1] = w[2] = 0.0;
        w[i0] = 1.0 - t;
        w[i1] = t;
    };
    if (d1 <= 0 && d2 <= 0) { w[0] = 1; w[1] = w[2] = 0; }
    else if (d3 >= 0 && d4 <= d3) { w[1] = 1; w[0] = w[2] = 0; }
    else if (d6 >= 0 && d5 <= d6) { w[2] = 1; w[0] = w[1] = 0; }
    else if (vc <= 0 && d1 >= 0 && d3 <= 0) edge(a, b, 0, 1);
    else if (vb <= 0 && d2 >= 0 && d6 <= 0) edge(a, c, 0, 2);
    else if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) edge(b, c, 1, 2);
    else {
        const double denom = 1.0 / (va + vb + vc);
        w[1] = vb * denom;
        w[2] = vc * denom;
        w[0] = 1.0 - w[1] - w[2];
    }
    double r[3];
    for (int k = 0; k < 3; ++k) r[k] = w[0] * a[k] + w[1] * b[k] + w[2] * c[k] - q[k];
    return dot(r, r);
}

/// Indices 0..n-1 of n points (xyz: 3 doubles each) sorted along a Hilbert curve over their
/// bounding box, each paired with its key; `round` (optional) is put in the key's top bits.
inline std::vector<std::pair<std::uint64_t, std::uint32_t>> hilbert_sorted(
    const double* xyz, std::size_t n, const std::uint8_t* round = nullptr) {
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (std::size_t i = 0; i < n; ++i)
        for (int k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], xyz[3 * i + k]);
            hi[k] = std::max(hi[k], xyz[3 * i + k]);
        }
    double extent = 0;
    for (int k = 0; k < 3; ++k) extent = std::max(extent, hi[k] - lo[k]);
    const double scale = extent > 0 ? ((1u << 21) - 1) / extent : 0.0;
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(n);
    for (std::size_t i = 0; i < n; ++i) {
        std::uint32_t c[3];
        for (int k = 0; k < 3; ++k) c[k] = static_cast<std::uint32_t>((xyz[3 * i + k] - lo[k]) * scale);
        const std::uint64_t key = hilbert_key(c[0], c[1], c[2]) >> 5;
        keyed[i] = {(round ? (static_cast<std::uint64_t>(round[i]) << 58) : 0) | key, static_cast<std::uint32_t>(i)};
    }
    std::sort(keyed.begin(), keyed.end());
    return keyed;
}

}  // namespace detail

/// The order of n points (anything with x, y, z) along a Hilbert curve over their bounding box:
/// order[i] is the index of the i-th point. The simplifier visits the EPs of one star together,
/// so EPs stored in this order share cache lines and pages: give the connectivity and the
/// metric EPs (and reference rows) in this order when they come in no spatial order (the
/// `probeplace simplify` tool does; the pipeline's scattered EPs already come in VDB leaf
/// order; docs/performance.md has what random order costs).
template <class Vec3>
std::vector<std::uint32_t> spatial_order(const Vec3* points, std::size_t n) {
    std::vector<double> xyz(3 * n);
    for (std::size_t i = 0; i < n; ++i) {
        xyz[3 * i] = static_cast<double>(points[i].x);
        xyz[3 * i + 1] = static_cast<double>(points[i].y);
        xyz[3 * i + 2] = static_cast<double>(points[i].z);
    }
    const auto keyed = detail::hilbert_sorted(xyz.data(), n);
    std::vector<std::uint32_t> order(n);
    for (std::size_t i = 0; i < n; ++i) order[i] = keyed[i].second;
    return order;
}
}  // namespace probeplace
