// Exact predicates against 128-bit integer determinants, and the perturbation's contract.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <vector>

#include "probeplace/core/predicates.hpp"

using namespace probeplace;
__extension__ typedef __int128 i128;

namespace {

int sign(i128 x) { return x > 0 ? 1 : (x < 0 ? -1 : 0); }

i128 det3(const i128* a, const i128* b, const i128* c) {
    return a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
}
int orient_oracle(const long* a, const long* b, const long* c, const long* d) {
    i128 u[3], v[3], w[3];
    for (int k = 0; k < 3; ++k) { u[k] = b[k] - a[k]; v[k] = c[k] - a[k]; w[k] = d[k] - a[k]; }
    return sign(det3(u, v, w));
}
int insphere_oracle(const long* a, const long* b, const long* c, const long* d, const long* e) {
    // Inside the circumsphere of positive abcd <=> the lifted determinant is negative.
    i128 r[4][4];
    const long* in[4] = {a, b, c, d};
    for (int i = 0; i < 4; ++i) {
        for (int k = 0; k < 3; ++k) r[i][k] = in[i][k] - e[k];
        r[i][3] = r[i][0] * r[i][0] + r[i][1] * r[i][1] + r[i][2] * r[i][2];
    }
    i128 det = 0;
    for (int i = 0; i < 4; ++i) {
        i128 m[3][3];
        for (int x = 0, mi = 0; x < 4; ++x) {
            if (x == i) continue;
            for (int k = 0; k < 3; ++k) m[mi][k] = r[x][k];
            ++mi;
        }
        const i128 minor = det3(m[0], m[1], m[2]);
        det += ((i + 3) % 2 == 0 ? 1 : -1) * r[i][3] * minor;
    }
    return -sign(det) * orient_oracle(a, b, c, d);
}

struct Case {
    long p[5][3];
};

std::vector<Case> cases(int count, long range, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<long> u(-range, range);
    std::vector<Case> out(count);
    for (auto& c : out)
        for (auto& q : c.p)
            for (auto& x : q) x = u(rng);
    return out;
}

}  // namespace

TEST(Predicates, MatchIntegerOracleOnRandomAndDegenerateInputs) {
    // range 3: most 5-point sets are degenerate (coplanar or cospherical); range 1e5: generic.
    for (const long range : {3L, 40L, 100000L}) {
        for (const Case& c : cases(20000, range, static_cast<std::uint32_t>(range))) {
            for (const double scale : {1.0, std::ldexp(1.0, -30), std::ldexp(1.0, 20)}) {
                double d[5][3];
                for (int i = 0; i < 5; ++i)
                    for (int k = 0; k < 3; ++k) d[i][k] = static_cast<double>(c.p[i][k]) * scale + (scale > 1 ? 0.0 : 1000.0);
                // the +1000 offset keeps differences exact while making the raw coordinates large
                long shifted[5][3];
                for (int i = 0; i < 5; ++i)
                    for (int k = 0; k < 3; ++k) shifted[i][k] = c.p[i][k];
                const int o = orient_oracle(shifted[0], shifted[1], shifted[2], shifted[3]);
                ASSERT_EQ(orient3d(d[0], d[1], d[2], d[3]), o);
                if (o == 0) continue;
                ASSERT_EQ(insphere(d[0], d[1], d[2], d[3], d[4]) * o, insphere_oracle(shifted[0], shifted[1], shifted[2], shifted[3], shifted[4]));
            }
        }
    }
}

TEST(Predicates, ExactWhenDifferencesAreNotRepresentable) {
    // Plane x + y + z = 1 through b, c, d; a just below or above it by ~2^-54. Differences such
    // as 0.5 + 2^-54 - 0 are not doubles, so this exercises the full expansion stage.
    const double b[3] = {1, 0, 0}, c[3] = {0, 1, 0}, d[3] = {0, 0, 1};
    const double below[3] = {0.5, 0.5 - std::ldexp(1.0, -54), std::ldexp(1.0, -60)};
    const double above[3] = {0.5, 0.5 + std::ldexp(1.0, -53), std::ldexp(1.0, -60)};
    EXPECT_EQ(orient3d(below, b, c, d), 1);
    EXPECT_EQ(orient3d(above, b, c, d), -1);
    const double on[3] = {0.5, 0.25, 0.25};
    EXPECT_EQ(orient3d(on, b, c, d), 0);
}

TEST(Predicates, DynamicExpansionsAgreeWithFixedOnes) {
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<double> u(-1, 1);
    for (int i = 0; i < 2000; ++i) {
        double a[3], b[3], c[3];
        for (int k = 0; k < 3; ++k) { a[k] = u(rng); b[k] = u(rng); c[k] = u(rng); }
        detail::Fixed<1> fa[3], fb[3], fc[3];
        detail::Dynamic da[3], db[3], dc[3];
        for (int k = 0; k < 3; ++k) {
            fa[k] = detail::fixed(a[k]); fb[k] = detail::fixed(b[k]); fc[k] = detail::fixed(c[k]);
            da[k].v = {a[k]}; db[k].v = {b[k]}; dc[k].v = {c[k]};
        }
        ASSERT_EQ(detail::det3(fa, fb, fc).sign(), detail::det3(da, db, dc).sign());
    }
}

TEST(Predicates, PerturbedInsphereIsNeverZeroAndConsistent) {
    // The 8 corners of a cube are cospherical: unperturbed insphere is 0, perturbed is decided
    // by lexicographic order, and swapping two vertices flips the sign consistently.
    const double p[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
    const double* t[4] = {p[0], p[1], p[2], p[4]};
    ASSERT_GT(orient3d(t[0], t[1], t[2], t[3]), 0);
    for (int q : {3, 5, 6, 7}) {
        EXPECT_EQ(insphere(t[0], t[1], t[2], t[3], p[q]), 0);
        const int s = insphere_perturbed(t[0], t[1], t[2], t[3], p[q]);
        EXPECT_NE(s, 0);
        // even permutations keep the tetrahedron positive and must not change the answer
        EXPECT_EQ(insphere_perturbed(t[1], t[2], t[0], t[3], p[q]), s);
        EXPECT_EQ(insphere_perturbed(t[0], t[2], t[3], t[1], p[q]), s);
    }
    // (1,1,1) is lexicographically largest of the five: perturbed outward.
    EXPECT_EQ(insphere_perturbed(t[0], t[1], t[2], t[3], p[7]), -1);
}

// The triangulation caches one perturbed sign per set of five vertices (sorted ids) and reads
// it back for any ordering through the permutation's parity. That is only right if, over every
// ordering whose first four points form a positive tetrahedron, insphere_perturbed times the
// parity of the ordering is one value: checked on every 5-subset of a 3x3x3 lattice (full of
// cospherical and coplanar sets) with all 120 orderings each.
TEST(Predicates, PerturbedInsphereTimesParityIsOneValuePerPointSet) {
    std::vector<std::array<double, 3>> p;
    for (int x = 0; x < 3; ++x)
        for (int y = 0; y < 3; ++y)
            for (int z = 0; z < 3; ++z) p.push_back({double(x), double(y), double(z)});
    std::mt19937 rng(5);
    std::uniform_int_distribution<int> pick(0, int(p.size()) - 1);
    int sets = 0, cospherical = 0;
    for (int trial = 0; trial < 3000; ++trial) {
        int ids[5];
        bool distinct = true;
        for (int i = 0; i < 5; ++i) {
            ids[i] = pick(rng);
            for (int j = 0; j < i; ++j) distinct = distinct && ids[j] != ids[i];
        }
        if (!distinct) continue;
        int perm[5] = {0, 1, 2, 3, 4};
        int value = 0;
        bool degenerate = false;
        do {
            const double* q[5];
            for (int i = 0; i < 5; ++i) q[i] = p[ids[perm[i]]].data();
            if (orient3d(q[0], q[1], q[2], q[3]) <= 0) continue;
            int parity = 0;
            for (int i = 0; i < 5; ++i)
                for (int j = i + 1; j < 5; ++j) parity ^= perm[i] > perm[j] ? 1 : 0;
            const int s = insphere_perturbed(q[0], q[1], q[2], q[3], q[4]);
            ASSERT_NE(s, 0);
            degenerate = degenerate || insphere(q[0], q[1], q[2], q[3], q[4]) == 0;
            const int normalised = parity ? -s : s;
            if (value == 0) value = normalised;
            ASSERT_EQ(normalised, value) << "point set " << ids[0] << " " << ids[1] << " " << ids[2]
                                         << " " << ids[3] << " " << ids[4];
        } while (std::next_permutation(perm, perm + 5));
        if (value != 0) ++sets;
        if (degenerate) ++cospherical;
    }
    EXPECT_GT(sets, 1000);
    EXPECT_GT(cospherical, 100);  // the perturbation decided many of them
}

#if defined(PROBEPLACE_HAS_INT128)
// The integer conversion's unit, read off the exponent bits, against frexp/ldexp: magnitudes
// from subnormal to near-overflow, integers in the unit and values that are not.
TEST(Predicates, CommonIntegerUnitMatchesFrexpAndLdexp) {
    std::mt19937_64 rng(17);
    int converted = 0;
    for (int trial = 0; trial < 20000; ++trial) {
        const int exponent = static_cast<int>(rng() % 2098) - 1074;  // 2^-1074 .. 2^1023
        double d[3];
        for (double& x : d) {
            const double m = static_cast<double>(rng() >> 12) / 4503599627370496.0;  // [0, 1)
            x = std::ldexp(m, exponent) * ((rng() & 1) ? -1.0 : 1.0);
            if (rng() % 4 != 0) x = std::ldexp(std::nearbyint(std::ldexp(x, 30 - exponent)), exponent - 30);
        }
        std::int64_t got[3], expected[3];
        const bool ok = detail::to_common_integers(d, 3, got);
        // reference: the unit 2^(e - 41) with largest < 2^e, by the library calls
        double largest = 0.0;
        for (const double x : d) largest = std::max(largest, std::fabs(x));
        bool expected_ok = true;
        if (largest > 0.0) {
            int e = 0;
            std::frexp(largest, &e);
            const double scale = std::ldexp(1.0, 41 - e);
            for (int i = 0; i < 3; ++i) {
                const double y = d[i] * scale;
                expected[i] = static_cast<std::int64_t>(y);
                expected_ok = expected_ok && static_cast<double>(expected[i]) == y;
            }
        } else {
            for (auto& v : expected) v = 0;
        }
        ASSERT_EQ(ok, expected_ok) << d[0] << " " << d[1] << " " << d[2];
        if (!ok) continue;
        ++converted;
        for (int i = 0; i < 3; ++i) EXPECT_EQ(got[i], expected[i]);
    }
    EXPECT_GT(converted, 2000);
}

TEST(Predicates, LatticeVersionsFallBackBeyondTheIntegerRange) {
    // Lattice points whose differences reach 2^41 units and beyond (a query far outside the
    // probes), degenerate and not: the lattice versions must agree with the generic ones.
    std::mt19937_64 rng(8);
    const double unit = std::ldexp(1.0, -40);
    int beyond = 0;
    for (int i = 0; i < 20000; ++i) {
        const int bits = 38 + int(rng() % 10);  // up to 2^47 units
        std::uniform_int_distribution<long> u(-(1L << bits), 1L << bits);
        double d[5][3];
        const bool flat = i % 2 == 0;  // five points on the plane z = const: orient3d is 0
        for (auto& pt : d)
            for (int k = 0; k < 3; ++k) pt[k] = static_cast<double>(u(rng)) * unit;
        if (flat)
            for (auto& pt : d) pt[2] = d[0][2];
        double largest = 0;
        for (const auto& pt : d)
            for (int k = 0; k < 3; ++k) largest = std::max(largest, std::fabs(pt[k] - d[0][k]) / unit);
        beyond += largest >= std::ldexp(1.0, 41) ? 1 : 0;
        ASSERT_EQ(orient3d_lattice(d[0], d[1], d[2], d[3], 1.0 / unit), orient3d(d[0], d[1], d[2], d[3])) << i;
        ASSERT_EQ(insphere_exact_lattice(d[0], d[1], d[2], d[3], d[4], 1.0 / unit),
                  insphere_exact(d[0], d[1], d[2], d[3], d[4]))
            << i;
    }
    EXPECT_GT(beyond, 5000);
}

// Oracles in fixed-size expansions (stage 2b), an arithmetic independent of the integer stage:
// orient3d of d[0..3] and insphere of d[0..4].
namespace {
int orient_expansions(const double (&d)[5][3]) {
    detail::Fixed<1> o[3][3];
    for (int a = 0; a < 3; ++a)
        for (int k = 0; k < 3; ++k) o[a][k] = detail::fixed(d[a + 1][k] - d[0][k]);
    return detail::det3(o[0], o[1], o[2]).sign();
}
int insphere_expansions(const double (&d)[5][3]) {
    detail::Fixed<1> f[4][3];
    for (int a = 0; a < 4; ++a)
        for (int k = 0; k < 3; ++k) f[a][k] = detail::fixed(d[a][k] - d[4][k]);
    return -detail::det4_lifted(f[0], f[1], f[2], f[3]).sign();
}
}  // namespace

// The lattice stages answer points in one axis-aligned plane (orient3d) and corners of one
// axis-aligned box (insphere) without the determinant; near misses (a coordinate one unit or
// one step off, so three values) go through it. Both against the expansions.
TEST(Predicates, AxisPlaneAndBoxCornerShortcutsAgreeWithExpansions) {
    std::mt19937_64 rng(33);
    const double unit = std::ldexp(1.0, -40);
    std::uniform_int_distribution<long> corner(-(1L << 38), 1L << 38), extent(1, 1L << 38);
    int zero_orient = 0, zero_insphere = 0, nonzero = 0;
    for (int i = 0; i < 20000; ++i) {
        long lo[3], hi[3];
        for (int k = 0; k < 3; ++k) {
            lo[k] = corner(rng);
            hi[k] = lo[k] + (i % 7 == 0 ? 0 : extent(rng));  // some flat boxes
        }
        long q[5][3];
        for (auto& pt : q)
            for (int k = 0; k < 3; ++k) pt[k] = (rng() & 1) ? hi[k] : lo[k];
        if (i % 4 == 1) q[rng() % 5][rng() % 3] += (rng() & 1) ? 1 : -1;            // one unit off
        if (i % 4 == 2) q[rng() % 5][rng() % 3] = lo[0] + long(rng() % (1L << 20));  // a third value
        double d[5][3];
        for (int a = 0; a < 5; ++a)
            for (int k = 0; k < 3; ++k) d[a][k] = static_cast<double>(q[a][k]) * unit;
        const int orient = orient_expansions(d), inside = insphere_expansions(d);
        ASSERT_EQ(orient3d_lattice(d[0], d[1], d[2], d[3], 1.0 / unit), orient) << "case " << i;
        ASSERT_EQ(insphere_exact_lattice(d[0], d[1], d[2], d[3], d[4], 1.0 / unit), inside) << "case " << i;
        zero_orient += orient == 0;
        zero_insphere += inside == 0;
        nonzero += inside != 0;
    }
    EXPECT_GT(zero_orient, 1000);
    EXPECT_GT(zero_insphere, 5000);
    EXPECT_GT(nonzero, 2000);
}

TEST(Predicates, IntegerStageAgreesWithExpansionsAtFullLatticeRange) {
    // Differences up to 2^41 lattice units (the largest a DelaunayTriangulation produces), in
    // generic, exactly cospherical/coplanar (scaled small-integer configurations) and
    // one-unit-off-degenerate positions, where the filter fails. Oracle: the same determinants
    // in fixed-size expansions (stage 2b), an independent arithmetic.
    std::mt19937_64 rng(21);
    const double unit = std::ldexp(1.0, -40);  // the default lattice for coordinates below 1
    int exact_stage = 0;
    for (int i = 0; i < 30000; ++i) {
        long q[5][3];
        const int kind = i % 3;
        const long scale = kind == 0 ? 1 : (1L << (20 + rng() % 18));
        const long range = kind == 0 ? (1L << 39) : 1;
        std::uniform_int_distribution<long> u(-range, range);
        for (auto& pt : q)
            for (auto& x : pt) x = u(rng) * scale;
        if (kind == 2) q[4][rng() % 3] += (rng() & 1) ? 1 : -1;  // one unit off the sphere
        double d[5][3];
        for (int a = 0; a < 5; ++a)
            for (int k = 0; k < 3; ++k) d[a][k] = static_cast<double>(q[a][k]) * unit;
        const int orient = orient_expansions(d), inside = insphere_expansions(d);
        ASSERT_EQ(orient3d(d[0], d[1], d[2], d[3]), orient) << "case " << i;
        ASSERT_EQ(insphere_exact(d[0], d[1], d[2], d[3], d[4]), inside) << "case " << i;
        // The lattice versions (what DelaunayTriangulation calls) against the same oracles.
        ASSERT_EQ(orient3d_lattice(d[0], d[1], d[2], d[3], 1.0 / unit), orient) << "case " << i;
        ASSERT_EQ(insphere_exact_lattice(d[0], d[1], d[2], d[3], d[4], 1.0 / unit), inside) << "case " << i;
        int s = 0;
        exact_stage += insphere_filter(d[0], d[1], d[2], d[3], d[4], s) ? 0 : 1;
    }
    EXPECT_GT(exact_stage, 5000);  // the degenerate kinds really reach the exact stage
}
#endif

// SphereSide (gift wrapping's insphere filter: cofactors per face and apex, one dot product per
// query) certifies a sign only when it is the exact insphere(d, a, c, b, x) sign, and declines
// (0) when that is zero. Inputs: generic and exactly cospherical lattice sets (scaled small
// integers), one unit off them, and unsnapped doubles placed on a computed circumsphere (the
// differences round there, which its error bound covers too). Oracle: the expansion stages.
TEST(Predicates, SphereSideFilterNeverContradictsTheExactInsphere) {
    std::mt19937_64 rng(41);
    const double unit = std::ldexp(1.0, -40);
    int certified = 0, generic = 0, generic_certified = 0, declined_zero = 0;
    for (int i = 0; i < 40000; ++i) {
        double d[5][3];  // a, b, c, apex, query
        const int kind = i % 4;
        if (kind < 3) {
            long q[5][3];
            const long scale = kind == 0 ? 1 : (1L << (20 + rng() % 18));
            const long range = kind == 0 ? (1L << 39) : 1;
            std::uniform_int_distribution<long> u(-range, range);
            for (auto& pt : q)
                for (auto& x : pt) x = u(rng) * scale;
            if (kind == 2) q[4][rng() % 3] += (rng() & 1) ? 1 : -1;
            for (int a = 0; a < 5; ++a)
                for (int k = 0; k < 3; ++k) d[a][k] = static_cast<double>(q[a][k]) * unit;
        } else {
            std::uniform_real_distribution<double> u(-1.0, 1.0);
            for (int a = 0; a < 4; ++a)
                for (int k = 0; k < 3; ++k) d[a][k] = u(rng);
            // the query on the (computed, so only nearly exact) circumsphere of the four
            double m[3][3], r[3];
            for (int a = 0; a < 3; ++a) {
                r[a] = 0;
                for (int k = 0; k < 3; ++k) {
                    m[a][k] = 2 * (d[a + 1][k] - d[0][k]);
                    r[a] += d[a + 1][k] * d[a + 1][k] - d[0][k] * d[0][k];
                }
            }
            const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                               m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                               m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
            if (std::fabs(det) < 1e-3) continue;
            double center[3];
            for (int k = 0; k < 3; ++k) {  // Cramer's rule
                double mk[3][3];
                for (int a = 0; a < 3; ++a)
                    for (int j = 0; j < 3; ++j) mk[a][j] = j == k ? r[a] : m[a][j];
                center[k] = (mk[0][0] * (mk[1][1] * mk[2][2] - mk[1][2] * mk[2][1]) -
                             mk[0][1] * (mk[1][0] * mk[2][2] - mk[1][2] * mk[2][0]) +
                             mk[0][2] * (mk[1][0] * mk[2][1] - mk[1][1] * mk[2][0])) / det;
            }
            double radius = 0, dir[3], len = 0;
            for (int k = 0; k < 3; ++k) radius += (d[0][k] - center[k]) * (d[0][k] - center[k]);
            radius = std::sqrt(radius);
            for (double& x : dir) { x = u(rng); len += x * x; }
            for (int k = 0; k < 3; ++k) d[4][k] = center[k] + radius * dir[k] / std::sqrt(len);
        }
        SphereSide sphere(d[0], d[1], d[2]);
        sphere.set_apex(d[3]);
        const int filtered = sphere(d[4]);
        const int exact = insphere_exact(d[3], d[0], d[2], d[1], d[4]);
        if (filtered != 0) {
            ASSERT_EQ(filtered, exact) << "case " << i;
            ++certified;
        }
        declined_zero += exact == 0 && filtered == 0;
        if (kind == 0) {
            ++generic;
            generic_certified += filtered != 0;
        }
    }
    EXPECT_GT(certified, 15000);
    EXPECT_GT(declined_zero, 3000);            // exactly cospherical sets reach the exact stage
    EXPECT_GT(generic_certified, generic * 99 / 100);  // and generic ones almost never do
}

// PlaneSide::classify (gift wrapping's side test for a whole link at once) against the 128-bit
// integer orientation: a point flagged positive is on the positive side, one left unflagged
// and not unsure is not; unsure ones are settled by exact(). Lattice inputs with many points
// exactly on the face's plane (the grid case) and generic ones, up to 64 points per call.
TEST(Predicates, PlaneSideClassifyAgreesWithTheIntegerOrientation) {
    std::mt19937_64 rng(17);
    const double unit = std::ldexp(1.0, -30);
    int positives = 0, unsure_total = 0, coplanar = 0;
    for (int trial = 0; trial < 3000; ++trial) {
        const bool grid = trial % 2 == 0;
        std::uniform_int_distribution<long> u(grid ? -3 : -(1L << 28), grid ? 3 : (1L << 28));
        long face[3][3];
        for (auto& p : face)
            for (auto& x : p) x = u(rng);
        const std::size_t n = 1 + rng() % 64;
        std::vector<long> pts(3 * n);
        for (auto& x : pts) x = u(rng);
        double fd[3][3];
        for (int a = 0; a < 3; ++a)
            for (int k = 0; k < 3; ++k) fd[a][k] = static_cast<double>(face[a][k]) * unit;
        std::vector<double> xs(n), ys(n), zs(n);
        for (std::size_t i = 0; i < n; ++i) {
            xs[i] = static_cast<double>(pts[3 * i]) * unit;
            ys[i] = static_cast<double>(pts[3 * i + 1]) * unit;
            zs[i] = static_cast<double>(pts[3 * i + 2]) * unit;
        }
        const PlaneSide side(fd[0], fd[1], fd[2], 1.0 / unit);
        std::uint64_t positive = 0, unsure = 0;
        side.classify(xs.data(), ys.data(), zs.data(), n, &positive, &unsure);
        if (n < 64) {
            ASSERT_EQ((positive | unsure) >> n, 0u);
        }
        ASSERT_EQ(positive & unsure, 0u);
        for (std::size_t i = 0; i < n; ++i) {
            // operator() and exact() take (a, x, b, c): x on the positive side of face (a, b, c)
            const int oracle = orient_oracle(face[0], &pts[3 * i], face[1], face[2]);
            const double x[3] = {xs[i], ys[i], zs[i]};
            const bool is_positive = (positive >> i) & 1u, is_unsure = (unsure >> i) & 1u;
            if (is_positive) {
                ASSERT_EQ(oracle, 1) << trial << " " << i;
            } else if (!is_unsure) {
                ASSERT_NE(oracle, 1) << trial << " " << i;
            } else {
                ASSERT_EQ(side.exact(x), oracle) << trial << " " << i;
            }
            ASSERT_EQ(side(x), oracle) << trial << " " << i;  // the one-point form agrees
            positives += is_positive;
            unsure_total += is_unsure;
            coplanar += oracle == 0;
        }
    }
    EXPECT_GT(positives, 10000);
    EXPECT_GT(coplanar, 1000);      // the grid trials put many points on the plane
    EXPECT_GE(unsure_total, coplanar);  // and those are always left to exact()
}
