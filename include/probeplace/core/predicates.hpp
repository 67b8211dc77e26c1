/// @file
/// @brief Exact geometric predicates orient3d and insphere (floating-point filter with an exact
/// expansion-arithmetic fallback, after Shewchuk 1997), and their symbolically perturbed
/// versions (Devillers and Teillaud 2011, as used by CGAL's Delaunay_triangulation_3).
///
/// Written here because the robust Delaunay with trial removal is ours (see delaunay.hpp) and no
/// permissively licensed header-only library offers these predicates with the perturbation.
///
/// Conventions (all points are `const double*` to x, y, z):
///   orient3d(a, b, c, d) = sign det[b - a; c - a; d - a]; positive when d lies on the side of
///   plane abc that (b - a) x (c - a) points to. A tetrahedron abcd is "positive" when > 0.
///   insphere(a, b, c, d, e), for positive abcd: +1 when e is strictly inside the circumsphere,
///   0 on it, -1 outside.
/// Stages: (1) a filter on the double determinant with Shewchuk's static-relative error bounds;
/// (2) when every coordinate difference is exact in double (always the case for points snapped
/// to a common lattice, which DelaunayTriangulation does), the determinant of those differences:
/// (2a) in 128/256-bit integers when they are integers of a common power-of-two unit below 2^41
/// units (lattice points; needs __int128, GCC and Clang), else (2b) in fixed-size stack
/// expansions; (3) otherwise the full expansion from the input coordinates.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <cstdint>
#include <vector>

#include "probeplace/core/platform.hpp"

namespace probeplace {
namespace detail {

// ------------------------------------------------------------------ expansion primitives
inline void two_sum(double a, double b, double& x, double& y) {
    x = a + b;
    const double bv = x - a;
    const double av = x - bv;
    y = (a - av) + (b - bv);
}
inline void fast_two_sum(double a, double b, double& x, double& y) {  // requires |a| >= |b|
    x = a + b;
    y = b - (x - a);
}
inline void two_diff(double a, double b, double& x, double& y) {
    x = a - b;
    const double bv = a - x;
    const double av = x + bv;
    y = (a - av) + (bv - b);
}
inline void two_product(double a, double b, double& x, double& y) {
    x = a * b;
    y = std::fma(a, b, -x);
}

/// h = e + f for nonoverlapping expansions (increasing magnitude), zero components removed.
/// elen, flen >= 1. Returns the length of h (>= 1). h may not alias e or f.
/// With NegateF, computes e - f instead.
template <bool NegateF = false>
inline int expansion_sum(int elen, const double* e, int flen, const double* f, double* h) {
    int ei = 0, fi = 0, hi = 0;
    double enow = e[0], fnow = NegateF ? -f[0] : f[0], q, qnew, hh;
    auto next_e = [&] { ++ei; enow = ei < elen ? e[ei] : 0.0; };
    auto next_f = [&] { ++fi; fnow = fi < flen ? (NegateF ? -f[fi] : f[fi]) : 0.0; };
    if ((fnow > enow) == (fnow > -enow)) { q = enow; next_e(); } else { q = fnow; next_f(); }
    if (ei < elen && fi < flen) {
        if ((fnow > enow) == (fnow > -enow)) { fast_two_sum(enow, q, qnew, hh); next_e(); }
        else { fast_two_sum(fnow, q, qnew, hh); next_f(); }
        q = qnew;
        if (hh != 0.0) h[hi++] = hh;
        while (ei < elen && fi < flen) {
            if ((fnow > enow) == (fnow > -enow)) { two_sum(q, enow, qnew, hh); next_e(); }
            else { two_sum(q, fnow, qnew, hh); next_f(); }
            q = qnew;
            if (hh != 0.0) h[hi++] = hh;
        }
    }
    while (ei < elen) { two_sum(q, enow, qnew, hh); next_e(); q = qnew; if (hh != 0.0) h[hi++] = hh; }
    while (fi < flen) { two_sum(q, fnow, qnew, hh); next_f(); q = qnew; if (hh != 0.0) h[hi++] = hh; }
    if (q != 0.0 || hi == 0) h[hi++] = q;
    return hi;
}

/// h = e * b, zero components removed. Returns the length of h (<= 2 elen).
inline int scale_expansion(int elen, const double* e, double b, double* h) {
    double q, hh, p1, p0, sum;
    int hi = 0;
    two_product(e[0], b, q, hh);
    if (hh != 0.0) h[hi++] = hh;
    for (int i = 1; i < elen; ++i) {
        two_product(e[i], b, p1, p0);
        two_sum(q, p0, sum, hh);
        if (hh != 0.0) h[hi++] = hh;
        fast_two_sum(p1, sum, q, hh);
        if (hh != 0.0) h[hi++] = hh;
    }
    if (q != 0.0 || hi == 0) h[hi++] = q;
    return hi;
}

/// A fixed-capacity expansion on the stack: capacity N is tracked at compile time through the
/// operators, so the exact stage never allocates.
template <int N>
struct Fixed {
    int n = 1;
    double v[N];
    int sign() const { return v[n - 1] > 0.0 ? 1 : (v[n - 1] < 0.0 ? -1 : 0); }
};
inline Fixed<1> fixed(double x) { Fixed<1> r; r.v[0] = x; return r; }
template <int A, int B>
Fixed<A + B> operator+(const Fixed<A>& a, const Fixed<B>& b) {
    Fixed<A + B> r;
    r.n = expansion_sum(a.n, a.v, b.n, b.v, r.v);
    return r;
}
template <int A, int B>
Fixed<A + B> operator-(const Fixed<A>& a, const Fixed<B>& b) {
    Fixed<A + B> r;
    r.n = expansion_sum<true>(a.n, a.v, b.n, b.v, r.v);
    return r;
}
template <int A, int B>
Fixed<2 * A * B> operator*(const Fixed<A>& a, const Fixed<B>& b) {
    // Ping-pong between the result and one scratch buffer, so that only the live components
    // are ever copied (returning a whole array would copy up to 9 KB per product).
    Fixed<2 * A * B> r;
    if constexpr (A == 1) {  // one pass: scale b by a's single component
        r.n = scale_expansion(b.n, b.v, a.v[0], r.v);
        return r;
    } else if constexpr (B == 1) {
        r.n = scale_expansion(a.n, a.v, b.v[0], r.v);
        return r;
    }
    Fixed<2 * A * B> scratch;
    Fixed<2 * A> part;
    Fixed<2 * A * B>* cur = (b.n % 2 == 1) ? &r : &scratch;  // the last write lands in r
    Fixed<2 * A * B>* other = cur == &r ? &scratch : &r;
    cur->n = scale_expansion(a.n, a.v, b.v[0], cur->v);
    for (int j = 1; j < b.n; ++j) {
        part.n = scale_expansion(a.n, a.v, b.v[j], part.v);
        other->n = expansion_sum(cur->n, cur->v, part.n, part.v, other->v);
        std::swap(cur, other);
    }
    return r;
}

/// A heap expansion for the rare stage 3 (inputs whose differences are not exact).
struct Dynamic {
    std::vector<double> v{0.0};
    int sign() const { return v.back() > 0.0 ? 1 : (v.back() < 0.0 ? -1 : 0); }
};
inline Dynamic operator+(const Dynamic& a, const Dynamic& b) {
    Dynamic r;
    r.v.resize(a.v.size() + b.v.size());
    r.v.resize(static_cast<std::size_t>(expansion_sum(static_cast<int>(a.v.size()), a.v.data(),
                                                      static_cast<int>(b.v.size()), b.v.data(),
                                                      r.v.data())));
    return r;
}
inline Dynamic operator-(const Dynamic& a, const Dynamic& b) {
    Dynamic nb = b;
    for (double& x : nb.v) x = -x;
    return a + nb;
}
inline Dynamic operator*(const Dynamic& a, const Dynamic& b) {
    Dynamic acc;
    std::vector<double> part(2 * a.v.size());
    for (std::size_t j = 0; j < b.v.size(); ++j) {
        Dynamic p;
        p.v.resize(2 * a.v.size());
        p.v.resize(static_cast<std::size_t>(
            scale_expansion(static_cast<int>(a.v.size()), a.v.data(), b.v[j], p.v.data())));
        acc = j == 0 ? p : acc + p;
    }
    return acc;
}
inline Dynamic dynamic_diff(double a, double b) {
    double x, y;
    two_diff(a, b, x, y);
    Dynamic r;
    r.v = y != 0.0 ? std::vector<double>{y, x} : std::vector<double>{x};
    return r;
}

// ------------------------------------------------------------------ determinants, generic in T
template <class T>
auto det3(const T* p, const T* q, const T* r) {
    return p[0] * (q[1] * r[2] - q[2] * r[1]) - p[1] * (q[0] * r[2] - q[2] * r[0]) +
           p[2] * (q[0] * r[1] - q[1] * r[0]);
}
template <class T>
auto det4_lifted(const T* a, const T* b, const T* c, const T* d) {
    auto lift = [](const T* p) { return p[0] * p[0] + p[1] * p[1] + p[2] * p[2]; };
    return (lift(b) * det3(a, c, d) - lift(a) * det3(b, c, d)) +
           (lift(d) * det3(a, b, c) - lift(c) * det3(a, b, d));
}

#if defined(__SIZEOF_INT128__)
// ------------------------------------------------------------------ integer exact stage
// When every coordinate difference of a predicate is an integer multiple of a common power of
// two u with |difference| < 2^41 u (always the case for points snapped to one lattice, see
// delaunay.hpp), the determinants are evaluated exactly in 128- and 256-bit integers: about ten
// times faster than the expansions, and grids hit the exact stage on most tests.
#define PROBEPLACE_HAS_INT128 1
__extension__ typedef __int128 Int128;
__extension__ typedef unsigned __int128 UInt128;

/// Converts n differences to integers in a common unit 2^(E - 41), where 2^E bounds their
/// magnitude. False when one of them is not an integer in that unit (then the expansions run).
inline bool to_common_integers(const double* d, int n, std::int64_t* out) {
    double largest = 0.0;
    for (int i = 0; i < n; ++i) largest = std::max(largest, std::fabs(d[i]));
    if (!std::isfinite(largest)) return false;
    if (largest == 0.0) {
        for (int i = 0; i < n; ++i) out[i] = 0;
        return true;
    }
    // largest < 2^e (frexp's e) and scale = 2^(41 - e), read off and built from the exponent
    // bits (frexp and ldexp are library calls, and this runs on every degenerate predicate);
    // subnormal or out-of-range cases take the library calls.
    std::uint64_t bits = 0;
    std::memcpy(&bits, &largest, sizeof bits);
    const int biased = static_cast<int>(bits >> 52);  // largest > 0: no sign bit
    int e = biased - 1022;
    const int scale_biased = 41 - e + 1023;
    double scale = 0.0;
    if (biased != 0 && scale_biased > 0 && scale_biased < 2047) {
        const std::uint64_t scale_bits = static_cast<std::uint64_t>(scale_biased) << 52;
        std::memcpy(&scale, &scale_bits, sizeof scale);
    } else {
        std::frexp(largest, &e);
        scale = std::ldexp(1.0, 41 - e);
    }
    for (int i = 0; i < n; ++i) {
        const double x = d[i] * scale;  // exact: scaling by a power of two
        const std::int64_t k = static_cast<std::int64_t>(x);
        if (static_cast<double>(k) != x) return false;
        out[i] = k;
    }
    return true;
}

/// det[u; v; w] of integers below 2^41 in magnitude: below 2^126, exact in 128 bits.
inline Int128 det3_integer(const std::int64_t* u, const std::int64_t* v, const std::int64_t* w) {
    const Int128 m0 = Int128(v[1]) * w[2] - Int128(v[2]) * w[1];
    const Int128 m1 = Int128(v[0]) * w[2] - Int128(v[2]) * w[0];
    const Int128 m2 = Int128(v[0]) * w[1] - Int128(v[1]) * w[0];
    return u[0] * m0 - u[1] * m1 + u[2] * m2;
}

inline int sign_of(Int128 x) { return x > 0 ? 1 : (x < 0 ? -1 : 0); }

/// A signed 256-bit integer in two's complement, little-endian 64-bit limbs; just enough for
/// the sign of a sum of products of 128-bit integers.
struct Int256 {
    std::uint64_t limb[4] = {0, 0, 0, 0};
    static Int256 product(Int128 a, Int128 b) {
        const bool negative = (a < 0) != (b < 0);
        const UInt128 x = a < 0 ? UInt128(0) - UInt128(a) : UInt128(a);
        const UInt128 y = b < 0 ? UInt128(0) - UInt128(b) : UInt128(b);
        const std::uint64_t x0 = std::uint64_t(x), x1 = std::uint64_t(x >> 64);
        const std::uint64_t y0 = std::uint64_t(y), y1 = std::uint64_t(y >> 64);
        const UInt128 p00 = UInt128(x0) * y0, p01 = UInt128(x0) * y1, p10 = UInt128(x1) * y0,
                      p11 = UInt128(x1) * y1;
        const UInt128 middle = (p00 >> 64) + std::uint64_t(p01) + std::uint64_t(p10);
        Int256 r;
        r.limb[0] = std::uint64_t(p00);
        r.limb[1] = std::uint64_t(middle);
        const UInt128 upper = p11 + (p01 >> 64) + (p10 >> 64) + (middle >> 64);
        r.limb[2] = std::uint64_t(upper);
        r.limb[3] = std::uint64_t(upper >> 64);
        return negative ? r.negated() : r;
    }
    Int256 negated() const {
        Int256 r;
        std::uint64_t carry = 1;
        for (int i = 0; i < 4; ++i) {
            const UInt128 t = UInt128(~limb[i]) + carry;
            r.limb[i] = std::uint64_t(t);
            carry = std::uint64_t(t >> 64);
        }
        return r;
    }
    Int256 operator+(const Int256& o) const {
        Int256 r;
        std::uint64_t carry = 0;
        for (int i = 0; i < 4; ++i) {
            const UInt128 t = UInt128(limb[i]) + o.limb[i] + carry;
            r.limb[i] = std::uint64_t(t);
            carry = std::uint64_t(t >> 64);
        }
        return r;
    }
    Int256 operator-(const Int256& o) const { return *this + o.negated(); }
    int sign() const {
        if (limb[3] >> 63) return -1;
        return (limb[0] | limb[1] | limb[2] | limb[3]) != 0 ? 1 : 0;
    }
};
#endif

constexpr double kEpsilon = 1.1102230246251565e-16;  // 2^-53
constexpr double kOrientBound = (7.0 + 56.0 * kEpsilon) * kEpsilon;
constexpr double kInsphereBound = (16.0 + 224.0 * kEpsilon) * kEpsilon;

inline int sign_of(double x) { return (x > 0.0) - (x < 0.0); }  // no branches: signs are coin tosses

}  // namespace detail

namespace detail {
/// Stage 1 of orient3d on the differences u = b - a, v = c - a, w = d - a: true (and the
/// sign) when the filter certifies it.
inline bool orient3d_filter_of(const double* u, const double* v, const double* w, int& sign) {
    const double m0 = v[1] * w[2] - v[2] * w[1], m1 = v[0] * w[2] - v[2] * w[0],
                 m2 = v[0] * w[1] - v[1] * w[0];
    const double det = u[0] * m0 - u[1] * m1 + u[2] * m2;
    const double permanent =
        std::fabs(u[0]) * (std::fabs(v[1] * w[2]) + std::fabs(v[2] * w[1])) +
        std::fabs(u[1]) * (std::fabs(v[0] * w[2]) + std::fabs(v[2] * w[0])) +
        std::fabs(u[2]) * (std::fabs(v[0] * w[1]) + std::fabs(v[1] * w[0]));
    if (std::fabs(det) > kOrientBound * permanent) {
        sign = sign_of(det);
        return true;
    }
    return false;
}

/// d9 = (b - a, c - a, d - a), what the exact stages of orient3d take.
inline void orient3d_differences(const double* a, const double* b, const double* c, const double* d,
                                 double* d9) {
    for (int k = 0; k < 3; ++k) { d9[k] = b[k] - a[k]; d9[3 + k] = c[k] - a[k]; d9[6 + k] = d[k] - a[k]; }
}

/// Stage 1 of orient3d; d9 receives the differences for the exact stages.
inline bool orient3d_filter(const double* a, const double* b, const double* c, const double* d,
                            double* d9, int& sign) {
    orient3d_differences(a, b, c, d, d9);
    return orient3d_filter_of(d9, d9 + 3, d9 + 6, sign);
}

/// Stages 2 and 3 of orient3d, given the differences of stage 1.
inline int orient3d_exact(const double* a, const double* b, const double* c, const double* d,
                          const double* d9) {
    const double* u = d9;
    const double* v = d9 + 3;
    const double* w = d9 + 6;
    bool exact = true;
    for (int k = 0; k < 3 && exact; ++k) {
        double x, t1, t2, t3;
        two_diff(b[k], a[k], x, t1);
        two_diff(c[k], a[k], x, t2);
        two_diff(d[k], a[k], x, t3);
        exact = t1 == 0.0 && t2 == 0.0 && t3 == 0.0;
    }
    if (exact) {
#if defined(PROBEPLACE_HAS_INT128)
        std::int64_t k[9];
        if (to_common_integers(d9, 9, k)) return sign_of(det3_integer(k, k + 3, k + 6));
#endif
        Fixed<1> fu[3], fv[3], fw[3];
        for (int k = 0; k < 3; ++k) { fu[k] = fixed(u[k]); fv[k] = fixed(v[k]); fw[k] = fixed(w[k]); }
        return det3(fu, fv, fw).sign();
    }
    Dynamic du[3], dv[3], dw[3];
    for (int k = 0; k < 3; ++k) {
        du[k] = dynamic_diff(b[k], a[k]);
        dv[k] = dynamic_diff(c[k], a[k]);
        dw[k] = dynamic_diff(d[k], a[k]);
    }
    return det3(du, dv, dw).sign();
}

#if defined(PROBEPLACE_HAS_INT128)
/// Differences of points on one lattice (coordinates integer multiples of 1 / inverse_unit, a
/// power of two) as integers in lattice units, when each is below 2^41 units. Such differences
/// are exact in double (their true value is representable, so the subtraction returns it), and
/// a true difference of 2^41 units or more rounds to at least that and is rejected.
inline bool to_lattice_integers(const double* d, int n, double inverse_unit, std::int64_t* out) {
    for (int i = 0; i < n; ++i) {
        const double x = d[i] * inverse_unit;  // exact: a power of two
        if (!(std::fabs(x) < 2199023255552.0)) return false;  // 2^41; also rejects NaN
        out[i] = static_cast<std::int64_t>(x);
    }
    return true;
}
#endif
}  // namespace detail

/// Exact sign of det[b - a; c - a; d - a] (see the file comment).
inline int orient3d(const double* a, const double* b, const double* c, const double* d) {
    double d9[9];
    int s = 0;
    if (detail::orient3d_filter(a, b, c, d, d9, s)) return s;
    return detail::orient3d_exact(a, b, c, d, d9);
}

/// orient3d's floating-point filter alone: true (and the sign) when it decides, which it does
/// for all but (nearly) coplanar points. For callers that can try other work first.
inline bool orient3d_decided(const double* a, const double* b, const double* c, const double* d, int& sign) {
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double w[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
    return detail::orient3d_filter_of(u, v, w, sign);
}

namespace detail {
/// The exact stages of orient3d_lattice, out of line so that the filter in front of them is
/// inlined into the walks and conflict tests (on grids they run for every exactly coplanar
/// face, but the filter decides most calls).
#if defined(__GNUC__)
__attribute__((noinline))
#endif
inline int orient3d_lattice_exact(const double* a, const double* b, const double* c, const double* d,
                                  double inverse_unit) {
    // Four points with one coordinate in common lie in an axis-aligned plane: what grids send
    // here most of the time, answered without the determinant (and with one branch, not nine
    // that mispredicted).
    bool axis_plane = false;
    for (int k = 0; k < 3; ++k) axis_plane |= (a[k] == b[k]) & (a[k] == c[k]) & (a[k] == d[k]);
    if (axis_plane) return 0;
    double d9[9];
    orient3d_differences(a, b, c, d, d9);
#if defined(PROBEPLACE_HAS_INT128)
    std::int64_t k[9];
    if (inverse_unit > 0 && detail::to_lattice_integers(d9, 9, inverse_unit, k))
        return detail::sign_of(detail::det3_integer(k, k + 3, k + 6));
#else
    (void)inverse_unit;
#endif
    return orient3d_exact(a, b, c, d, d9);
}
}  // namespace detail

/// orient3d for points on a lattice of step 1 / inverse_unit (a power of two; 0 = unknown, the
/// generic stages): after the filter, differences below 2^41 units go straight to the integer
/// determinant, skipping the generic stage's exactness checks and unit search. The caller
/// guarantees that every coordinate is a multiple of the step (DelaunayTriangulation snaps all
/// its points, queries included).
inline int orient3d_lattice(const double* a, const double* b, const double* c, const double* d,
                            double inverse_unit) {
    int s = 0;
    if (orient3d_decided(a, b, c, d, s)) return s;
    return detail::orient3d_lattice_exact(a, b, c, d, inverse_unit);
}

/// orient3d_lattice(a, b, c, x) for many x against one plane: the filter's cross product of
/// b - a and c - a is computed once. Its arithmetic is orient3d_filter_of(x - a, b - a, c - a)
/// (orient3d(a, x, b, c), the same sign), so the same error bound certifies it.
class PlaneSide {
public:
    PlaneSide(const double* a, const double* b, const double* c, double inverse_unit)
        : a_(a), b_(b), c_(c), inverse_unit_(inverse_unit) {
        const double v[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        const double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        m_[0] = v[1] * w[2] - v[2] * w[1];
        m_[1] = v[0] * w[2] - v[2] * w[0];
        m_[2] = v[0] * w[1] - v[1] * w[0];
        f_[0] = std::fabs(v[1] * w[2]) + std::fabs(v[2] * w[1]);
        f_[1] = std::fabs(v[0] * w[2]) + std::fabs(v[2] * w[0]);
        f_[2] = std::fabs(v[0] * w[1]) + std::fabs(v[1] * w[0]);
    }
    int operator()(const double* x) const {
        double det;
        if (filter(x[0], x[1], x[2], det)) return detail::sign_of(det);
        return exact(x);
    }
    /// The exact sign, for points the filter leaves unsure.
    int exact(const double* x) const { return detail::orient3d_lattice_exact(a_, x, b_, c_, inverse_unit_); }
    /// The filter of operator() for n <= 64 points given as coordinate arrays, without
    /// branches: bit i of *positive is set when point i is certainly on the positive side, of
    /// *unsure when only exact() can tell.
    void classify(const double* xs, const double* ys, const double* zs, std::size_t n,
                  std::uint64_t* positive, std::uint64_t* unsure) const {
        std::uint64_t pos = 0, uns = 0;
        for (std::size_t i = 0; i < n; ++i) {
            double det;
            const std::uint64_t certain = filter(xs[i], ys[i], zs[i], det) ? 1u : 0u;
            pos |= (certain & (det > 0.0 ? 1u : 0u)) << i;  // & not &&: no branch
            uns |= (certain ^ 1u) << i;
        }
        *positive = pos;
        *unsure = uns;
    }

private:
    /// The determinant of (a, x, b, c) in floating point, into det; whether the filter certifies its sign.
    bool filter(double x, double y, double z, double& det) const {
        const double u[3] = {x - a_[0], y - a_[1], z - a_[2]};
        det = u[0] * m_[0] - u[1] * m_[1] + u[2] * m_[2];
        const double permanent = std::fabs(u[0]) * f_[0] + std::fabs(u[1]) * f_[1] + std::fabs(u[2]) * f_[2];
        return std::fabs(det) > detail::kOrientBound * permanent;
    }

    const double *a_, *b_, *c_;
    double inverse_unit_;
    double m_[3], f_[3];
};

/// The insphere filter for many queries x against spheres through one face (a, b, c), as gift
/// wrapping asks it: with a as the origin, the insphere determinant of (a, b, c, d, x) is linear
/// in x's row (x - a, |x - a|^2), so its four cofactors are computed once per apex d
/// (set_apex) from the six 2x2 minors of b's and c's rows, computed once per face, and each
/// query costs one dot product. operator() returns the sign insphere_perturbed(d, a, c, b, x)
/// has (+1: x inside the sphere) when the filter certifies it, else 0 (exact stages needed).
///
/// Error bound (u = 2^-53): every term of the expanded determinant is a product of four
/// entries, one per row, at most one of them a lift; an entry is a coordinate difference
/// (relative error <= u) and a lift is a sum of three squares of them (<= gamma_5), so the
/// inputs perturb each term by at most gamma_8. The evaluation rounds each term at most 9
/// times (2x2 minor: 2, cofactor: 3, dot product of four: 4). So |computed - exact| <=
/// gamma_17 * P, P the same expansion over absolute values, which the filter computes
/// alongside (its own rounding, a factor 1 + gamma_17 at most, nonnegative terms). gamma_17
/// (1 + gamma_17) < 18u < 2^-48 = 32u, the constant used: a spare factor of almost two.
class SphereSide {
public:
    SphereSide(const double* a, const double* b, const double* c) : a_(a) {
        double r1[4], r2[4];
        for (int k = 0; k < 3; ++k) { r1[k] = b[k] - a[k]; r2[k] = c[k] - a[k]; }
        r1[3] = r1[0] * r1[0] + r1[1] * r1[1] + r1[2] * r1[2];
        r2[3] = r2[0] * r2[0] + r2[1] * r2[1] + r2[2] * r2[2];
        int n = 0;
        for (int p = 0; p < 4; ++p)
            for (int q = p + 1; q < 4; ++q, ++n) {  // pairs 01 02 03 12 13 23
                m_[n] = r1[p] * r2[q] - r1[q] * r2[p];
                pm_[n] = std::fabs(r1[p] * r2[q]) + std::fabs(r1[q] * r2[p]);
            }
    }
    /// The sphere's fourth point (a vertex on the positive side of (a, b, c)).
    void set_apex(const double* d) {
        const double r3[4] = {d[0] - a_[0], d[1] - a_[1], d[2] - a_[2], 0.0};
        const double l = r3[0] * r3[0] + r3[1] * r3[1] + r3[2] * r3[2];
        const double f[4] = {std::fabs(r3[0]), std::fabs(r3[1]), std::fabs(r3[2]), l};
        enum { k01, k02, k03, k12, k13, k23 };
        // 3x3 minors of rows (b, c, d) without column k, expanded along d's row; the
        // determinant is then -x0 M0 + x1 M1 - x2 M2 + lift M3 (expansion along x's row).
        w_[0] = -(r3[1] * m_[k23] - r3[2] * m_[k13] + l * m_[k12]);
        w_[1] = r3[0] * m_[k23] - r3[2] * m_[k03] + l * m_[k02];
        w_[2] = -(r3[0] * m_[k13] - r3[1] * m_[k03] + l * m_[k01]);
        w_[3] = r3[0] * m_[k12] - r3[1] * m_[k02] + r3[2] * m_[k01];
        p_[0] = f[1] * pm_[k23] + f[2] * pm_[k13] + f[3] * pm_[k12];
        p_[1] = f[0] * pm_[k23] + f[2] * pm_[k03] + f[3] * pm_[k02];
        p_[2] = f[0] * pm_[k13] + f[1] * pm_[k03] + f[3] * pm_[k01];
        p_[3] = f[0] * pm_[k12] + f[1] * pm_[k02] + f[2] * pm_[k01];
    }
    int operator()(const double* x) const {
        const double u[3] = {x[0] - a_[0], x[1] - a_[1], x[2] - a_[2]};
        const double l = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
        const double det = u[0] * w_[0] + u[1] * w_[1] + u[2] * w_[2] + l * w_[3];
        const double permanent = std::fabs(u[0]) * p_[0] + std::fabs(u[1]) * p_[1] +
                                 std::fabs(u[2]) * p_[2] + l * p_[3];
        if (std::fabs(det) > 0x1p-48 * permanent) return kSign * detail::sign_of(det);
        return 0;
    }

private:
    static constexpr int kSign = -1;  // det < 0: x inside (a positively oriented d, a, c, b)
    const double* a_;
    double m_[6], pm_[6], w_[4], p_[4];
};

/// Stage 1 of insphere alone: returns true and sets `sign` when the floating-point filter
/// certifies the answer (the common case); false when the exact stages are needed.
inline bool insphere_filter(const double* a, const double* b, const double* c, const double* d,
                            const double* e, int& sign) {
    using namespace detail;
    // Shewchuk's evaluation order (the one kInsphereBound is derived for): the six 2x2 minors
    // of the x and y columns, shared by the four 3x3 determinants and by the permanent.
    const double ax = a[0] - e[0], ay = a[1] - e[1], az = a[2] - e[2];
    const double bx = b[0] - e[0], by = b[1] - e[1], bz = b[2] - e[2];
    const double cx = c[0] - e[0], cy = c[1] - e[1], cz = c[2] - e[2];
    const double dx = d[0] - e[0], dy = d[1] - e[1], dz = d[2] - e[2];
    const double axby = ax * by, bxay = bx * ay, bxcy = bx * cy, cxby = cx * by;
    const double cxdy = cx * dy, dxcy = dx * cy, dxay = dx * ay, axdy = ax * dy;
    const double axcy = ax * cy, cxay = cx * ay, bxdy = bx * dy, dxby = dx * by;
    const double ab = axby - bxay, bc = bxcy - cxby, cd = cxdy - dxcy, da = dxay - axdy;
    const double ac = axcy - cxay, bd = bxdy - dxby;
    const double abc = az * bc - bz * ac + cz * ab;  // det[a; b; c]
    const double bcd = bz * cd - cz * bd + dz * bc;  // det[b; c; d]
    const double cda = cz * da + dz * ac + az * cd;  // det[c; d; a]
    const double dab = dz * ab + az * bd + bz * da;  // det[d; a; b]
    const double alift = ax * ax + ay * ay + az * az, blift = bx * bx + by * by + bz * bz;
    const double clift = cx * cx + cy * cy + cz * cz, dlift = dx * dx + dy * dy + dz * dz;
    const double det = (dlift * abc - clift * dab) + (blift * cda - alift * bcd);
    const double fab = std::fabs(axby) + std::fabs(bxay), fbc = std::fabs(bxcy) + std::fabs(cxby);
    const double fcd = std::fabs(cxdy) + std::fabs(dxcy), fda = std::fabs(dxay) + std::fabs(axdy);
    const double fac = std::fabs(axcy) + std::fabs(cxay), fbd = std::fabs(bxdy) + std::fabs(dxby);
    const double faz = std::fabs(az), fbz = std::fabs(bz), fcz = std::fabs(cz), fdz = std::fabs(dz);
    const double permanent = (fcd * fbz + fbd * fcz + fbc * fdz) * alift +
                             (fda * fcz + fac * fdz + fcd * faz) * blift +
                             (fab * fdz + fbd * faz + fda * fbz) * clift +
                             (fbc * faz + fac * fbz + fab * fcz) * dlift;
    // det is positive for e outside a positive tetrahedron in our orientation.
    if (std::fabs(det) > kInsphereBound * permanent) {
        sign = -sign_of(det);
        return true;
    }
    return false;
}

#if defined(PROBEPLACE_HAS_INT128)
namespace detail {
/// insphere's sign from the differences a - e .. d - e as integers below 2^41 in magnitude.
inline int insphere_integer(const std::int64_t (&k)[4][3]) {
    Int128 lift[4];
    for (int i = 0; i < 4; ++i)
        lift[i] = Int128(k[i][0]) * k[i][0] + Int128(k[i][1]) * k[i][1] + Int128(k[i][2]) * k[i][2];
    // det4_lifted, term by term (below 2^211 in magnitude).
    const Int256 det = (Int256::product(lift[1], det3_integer(k[0], k[2], k[3])) -
                        Int256::product(lift[0], det3_integer(k[1], k[2], k[3]))) +
                       (Int256::product(lift[3], det3_integer(k[0], k[1], k[2])) -
                        Int256::product(lift[2], det3_integer(k[0], k[1], k[3])));
    return -det.sign();
}
}  // namespace detail
#endif

/// Stages 2 and 3 of insphere: the exact sign, always.
inline int insphere_exact(const double* a, const double* b, const double* c, const double* d,
                          const double* e) {
    using namespace detail;
    const double* in[4] = {a, b, c, d};
    bool exact = true;
    double p[4][3];
    for (int i = 0; i < 4; ++i)
        for (int k = 0; k < 3; ++k) {
            double t;
            two_diff(in[i][k], e[k], p[i][k], t);
            exact = exact && t == 0.0;
        }
    if (exact) {
#if defined(PROBEPLACE_HAS_INT128)
        std::int64_t k[4][3];
        if (to_common_integers(&p[0][0], 12, &k[0][0])) return insphere_integer(k);
#endif
        Fixed<1> f[4][3];
        for (int i = 0; i < 4; ++i)
            for (int k = 0; k < 3; ++k) f[i][k] = fixed(p[i][k]);
        return -det4_lifted(f[0], f[1], f[2], f[3]).sign();
    }
    Dynamic dd[4][3];
    for (int i = 0; i < 4; ++i)
        for (int k = 0; k < 3; ++k) dd[i][k] = dynamic_diff(in[i][k], e[k]);
    return -det4_lifted(dd[0], dd[1], dd[2], dd[3]).sign();
}

/// insphere_exact for points on a lattice of step 1 / inverse_unit (see orient3d_lattice):
/// differences below 2^41 units go straight to the integer determinant.
inline int insphere_exact_lattice(const double* a, const double* b, const double* c,
                                  const double* d, const double* e, double inverse_unit) {
    // Five corners of one axis-aligned box (each coordinate takes at most two values) lie on
    // its circumsphere, or in one plane: zero without the determinant. This is what grids
    // send here most of the time.
    {
        const double* pts[5] = {a, b, c, d, e};
        bool box = true;
        for (int k = 0; k < 3 && box; ++k) {
            const double first = a[k];
            double second = a[k];
            for (int i = 1; i < 5 && box; ++i) {
                const double x = pts[i][k];
                if (x == first) continue;
                if (second == first) second = x;
                else box = x == second;
            }
        }
        if (box) return 0;
    }
#if defined(PROBEPLACE_HAS_INT128)
    if (inverse_unit > 0) {
        const double* in[4] = {a, b, c, d};
        double p[4][3];
        for (int i = 0; i < 4; ++i)
            for (int k = 0; k < 3; ++k) p[i][k] = in[i][k] - e[k];
        std::int64_t k[4][3];
        if (detail::to_lattice_integers(&p[0][0], 12, inverse_unit, &k[0][0]))
            return detail::insphere_integer(k);
    }
#else
    (void)inverse_unit;
#endif
    return insphere_exact(a, b, c, d, e);
}

/// Exact position of e relative to the circumsphere of the positive tetrahedron abcd:
/// +1 inside, 0 on, -1 outside (for a negative abcd the sign flips). As a function of its five
/// points it is alternating: swapping any two arguments flips the sign.
inline int insphere(const double* a, const double* b, const double* c, const double* d,
                    const double* e) {
    int s = 0;
    if (insphere_filter(a, b, c, d, e, s)) return s;
    return insphere_exact(a, b, c, d, e);
}

/// Lexicographic (x, y, z) order: the total order the perturbation uses. Depends only on the
/// points, so it is the same for any subset and any insertion or removal order.
inline bool lexicographic_less(const double* a, const double* b) {
    if (a[0] != b[0]) return a[0] < b[0];
    if (a[1] != b[1]) return a[1] < b[1];
    return a[2] < b[2];
}

/// insphere with symbolic perturbation: never 0 for distinct points when abcd is a positive
/// (non-degenerate) tetrahedron. When e is exactly cospherical, the points are sorted by
/// lexicographic_less and the leading non-vanishing monomial of the perturbed determinant
/// decides (Devillers and Teillaud 2011, section 3): the answer is -1 if e is the largest,
/// else the orientation of the tetrahedron with e in place of the largest remaining point.
/// The symbolic perturbation's answer for five exactly cospherical points (see below).
/// inverse_unit: as for orient3d_lattice (0: the points' lattice is unknown).
inline int insphere_perturbation(const double* a, const double* b, const double* c, const double* d,
                                 const double* e, double inverse_unit = 0.0) {
    const double* pts[5] = {a, b, c, d, e};
    for (int i = 1; i < 5; ++i)  // insertion sort by lexicographic order
        for (int j = i; j > 0 && lexicographic_less(pts[j], pts[j - 1]); --j) std::swap(pts[j], pts[j - 1]);
    for (int i = 4; i > 1; --i) {
        if (pts[i] == e) return -1;
        int o = 0;
        if (pts[i] == d && (o = orient3d_lattice(a, b, c, e, inverse_unit)) != 0) return o;
        if (pts[i] == c && (o = orient3d_lattice(a, b, e, d, inverse_unit)) != 0) return o;
        if (pts[i] == b && (o = orient3d_lattice(a, e, c, d, inverse_unit)) != 0) return o;
        if (pts[i] == a && (o = orient3d_lattice(e, b, c, d, inverse_unit)) != 0) return o;
    }
    return -1;  // unreachable for a non-degenerate abcd
}

/// insphere with symbolic perturbation: never 0 for distinct points when abcd is a positive
/// (non-degenerate) tetrahedron. When e is exactly cospherical, the points are sorted by
/// lexicographic_less and the leading non-vanishing monomial of the perturbed determinant
/// decides (Devillers and Teillaud 2011, section 3): the answer is -1 if e is the largest,
/// else the orientation of the tetrahedron with e in place of the largest remaining point.
inline int insphere_perturbed(const double* a, const double* b, const double* c, const double* d,
                              const double* e) {
    const int s = insphere(a, b, c, d, e);
    return s != 0 ? s : insphere_perturbation(a, b, c, d, e);
}

}  // namespace probeplace
