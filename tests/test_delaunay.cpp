// Delaunay construction, removal, trial removal and location against the independent
// validity checker, fresh rebuilds and brute force.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <random>

#include "probeplace/core.hpp"
#include "validity.hpp"

using namespace probeplace;

namespace {

std::vector<glm::dvec3> random_points(std::size_t n, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<glm::dvec3> p(n);
    // multiples of 2^-30: already on the triangulation's lattice, so snapping changes nothing
    const double q = std::ldexp(1.0, 30);
    for (auto& x : p) x = glm::dvec3(std::floor(u(rng) * q), std::floor(u(rng) * q), std::floor(u(rng) * q)) / q;
    return p;
}
std::vector<glm::dvec3> grid(int nx, int ny, int nz, double h = 0.25) {
    std::vector<glm::dvec3> p;
    for (int i = 0; i < nx; ++i)
        for (int j = 0; j < ny; ++j)
            for (int k = 0; k < nz; ++k) p.push_back({i * h, j * h, k * h});
    return p;
}
/// Integer points on the sphere x^2 + y^2 + z^2 = r^2: every tetrahedron is cospherical.
std::vector<glm::dvec3> sphere_points(int r) {
    std::vector<glm::dvec3> p;
    for (int x = -r; x <= r; ++x)
        for (int y = -r; y <= r; ++y)
            for (int z = -r; z <= r; ++z)
                if (x * x + y * y + z * z == r * r) p.push_back({double(x), double(y), double(z)});
    return p;
}

/// Integer points with x^2 + y^2 + z^2 <= r^2: concentric cospherical shells, coplanar rows.
std::vector<glm::dvec3> ball_points(int r) {
    std::vector<glm::dvec3> p;
    for (int x = -r; x <= r; ++x)
        for (int y = -r; y <= r; ++y)
            for (int z = -r; z <= r; ++z)
                if (x * x + y * y + z * z <= r * r) p.push_back({double(x), double(y), double(z)});
    return p;
}

std::vector<glm::dvec3> snapped(const DelaunayTriangulation& dt) {
    std::vector<glm::dvec3> p(dt.vertex_count());
    for (std::uint32_t i = 0; i < p.size(); ++i) p[i] = dt.position(i);
    return p;
}
std::vector<std::uint8_t> live_of(const DelaunayTriangulation& dt) {
    std::vector<std::uint8_t> l(dt.vertex_count());
    for (std::uint32_t i = 0; i < l.size(); ++i) l[i] = dt.is_live(i);
    return l;
}
test::Validity check(const DelaunayTriangulation& dt) {
    return test::check_delaunay(snapped(dt), live_of(dt), dt.tetrahedra());
}

/// Tetrahedra of a fresh build over the live vertices, mapped back to the original ids.
std::vector<test::Tet> fresh_build(const DelaunayTriangulation& dt) {
    std::vector<std::uint32_t> ids;
    std::vector<glm::dvec3> pts;
    for (std::uint32_t i = 0; i < dt.vertex_count(); ++i)
        if (dt.is_live(i)) { ids.push_back(i); pts.push_back(dt.position(i)); }
    DelaunayTriangulation fresh;
    DelaunayOptions o;
    o.lattice = dt.lattice();
    fresh.build(pts.data(), pts.size(), o);
    auto tets = fresh.tetrahedra();
    for (auto& t : tets)
        for (auto& v : t) v = ids[v];
    return test::canonical(tets);
}

}  // namespace

TEST(Delaunay, RandomSetsAreValid) {
    for (const std::size_t n : {4u, 5u, 10u, 100u, 2000u, 20000u}) {
        DelaunayTriangulation dt;
        const auto p = random_points(n, static_cast<std::uint32_t>(n));
        dt.build(p.data(), p.size());
        const auto v = check(dt);
        EXPECT_EQ(v.error, "") << n;
    }
}

TEST(Delaunay, CubeWithCornersHasTheCubesVolume) {
    auto p = random_points(3000, 77);
    for (int c = 0; c < 8; ++c) p.push_back({double(c & 1), double((c >> 1) & 1), double((c >> 2) & 1)});
    DelaunayTriangulation dt;
    dt.build(p.data(), p.size());
    const auto v = check(dt);
    ASSERT_EQ(v.error, "");
    EXPECT_NEAR(v.volume, 1.0, 1e-9);
    int extreme = 0;
    for (std::uint32_t i = 0; i < p.size(); ++i) extreme += dt.is_extreme(i);
    EXPECT_EQ(extreme, 8);  // exactly the cube corners
}

/// Brute force: v is not extreme exactly when it lies in a closed, non-degenerate tetrahedron of
/// four other points (Caratheodory; the point sets here are not coplanar).
bool extreme_by_brute_force(const std::vector<glm::dvec3>& p, std::size_t v) {
    const std::size_t n = p.size();
    const double* q = &p[v].x;
    for (std::size_t a = 0; a < n; ++a)
        for (std::size_t b = a + 1; b < n; ++b)
            for (std::size_t c = b + 1; c < n; ++c)
                for (std::size_t d = c + 1; d < n; ++d) {
                    if (a == v || b == v || c == v || d == v) continue;
                    const double *pa = &p[a].x, *pb = &p[b].x, *pc = &p[c].x, *pd = &p[d].x;
                    const int o = orient3d(pa, pb, pc, pd);
                    if (o == 0) continue;
                    if (orient3d(q, pb, pc, pd) * o >= 0 && orient3d(pa, q, pc, pd) * o >= 0 &&
                        orient3d(pa, pb, q, pd) * o >= 0 && orient3d(pa, pb, pc, q) * o >= 0)
                        return false;
                }
    return true;
}

TEST(Delaunay, ExtremePointsAreTheHullPolytopesVerticesByBruteForce) {
    // Subsets of a 4^3 lattice (hull facets and edges full of points), the ball of radius 2
    // and an octahedron with points along its edges and inside its faces.
    std::vector<std::vector<glm::dvec3>> sets;
    std::mt19937 rng(5);
    for (int trial = 0; trial < 6; ++trial) {
        std::vector<glm::dvec3> s;
        for (const auto& x : grid(4, 4, 4))
            if (rng() % 3 == 0) s.push_back(x);
        sets.push_back(s);
    }
    sets.push_back(ball_points(2));
    sets.push_back({{2, 0, 0}, {-2, 0, 0}, {0, 2, 0}, {0, -2, 0}, {0, 0, 2}, {0, 0, -2},
                    {1, 1, 0}, {1, 0, 1}, {-1, -1, 0}, {0.5, 0.5, 1}, {0, 0, 0}, {0.25, 0.25, 0.25}});
    std::size_t extremes = 0, flat_hull = 0;  // extreme, and on the hull but not extreme
    // Default lattice: coplanarity in integer lattice units; a 2^-60 lattice puts coordinates
    // beyond 2^40 units, where the exact predicates decide instead.
    for (const double lattice : {0.0, std::ldexp(1.0, -60)})
    for (const auto& s : sets) {
        DelaunayTriangulation dt;
        DelaunayOptions options;
        options.lattice = lattice;
        dt.build(s.data(), s.size(), options);
        const auto p = snapped(dt);
        for (std::uint32_t v = 0; v < s.size(); ++v) {
            const bool expected = extreme_by_brute_force(p, v);
            EXPECT_EQ(dt.is_extreme(v), expected) << "set of " << s.size() << " points, vertex " << v;
            std::vector<std::uint32_t> link;
            bool on_hull = false;
            dt.link(v, link, &on_hull);
            extremes += expected;
            flat_hull += on_hull && !expected;
        }
    }
    std::printf("%zu extreme, %zu non-extreme hull points\n", extremes, flat_hull);
    EXPECT_GT(extremes, 80u);  // both kinds occur, in both lattices
    EXPECT_GT(flat_hull, 80u);
}

TEST(Delaunay, RegularGridsAreValidAndFillTheBox) {
    for (const int n : {2, 3, 5, 10, 20, 40}) {
        DelaunayTriangulation dt;
        const auto p = grid(n, n, n);
        dt.build(p.data(), p.size());
        const auto v = check(dt);
        ASSERT_EQ(v.error, "") << n;
        const double side = (n - 1) * 0.25;
        EXPECT_NEAR(v.volume, side * side * side, 1e-9 * side * side * side) << n;
        EXPECT_EQ(v.hull_faces, std::size_t(12 * (n - 1) * (n - 1))) << n;  // 2 triangles per boundary square
    }
}

TEST(Delaunay, GridsWithOffsetsAndNonDyadicSpacing) {
    // Spacing 0.1 around the origin: coordinates are not exactly on a grid and some
    // differences are inexact before snapping.
    std::vector<glm::dvec3> p;
    for (int i = -6; i <= 6; ++i)
        for (int j = -6; j <= 6; ++j)
            for (int k = -3; k <= 3; ++k) p.push_back({i * 0.1, j * 0.1, k * 0.1 + 1e3});
    DelaunayTriangulation dt;
    dt.build(p.data(), p.size());
    EXPECT_EQ(check(dt).error, "");
}

TEST(Delaunay, CosphericalAndCoplanarInputs) {
    {
        const auto p = sphere_points(9);  // hundreds of points, all on one sphere
        ASSERT_GT(p.size(), 100u);
        DelaunayTriangulation dt;
        dt.build(p.data(), p.size());
        EXPECT_EQ(check(dt).error, "");
    }
    {
        const auto p = grid(20, 20, 2);  // a slab: two coplanar layers
        DelaunayTriangulation dt;
        dt.build(p.data(), p.size());
        const auto v = check(dt);
        EXPECT_EQ(v.error, "");
        EXPECT_NEAR(v.volume, 19 * 0.25 * 19 * 0.25 * 0.25, 1e-9);
    }
}

TEST(Delaunay, RejectsDuplicatesAndFlatSets) {
    auto p = grid(4, 4, 4);
    p.push_back(p[5]);  // a duplicated point
    DelaunayTriangulation dt;
    try {
        dt.build(p.data(), p.size());
        FAIL() << "duplicate accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("probe 5"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("probe 64"), std::string::npos) << e.what();
    }
    // A grid with a duplicated layer.
    auto layered = grid(5, 5, 3);
    for (int i = 0; i < 5; ++i)
        for (int j = 0; j < 5; ++j) layered.push_back({i * 0.25, j * 0.25, 0.5});
    EXPECT_THROW(dt.build(layered.data(), layered.size()), InputError);
    const auto flat = grid(6, 6, 1);
    EXPECT_THROW(dt.build(flat.data(), flat.size()), InputError);
    const std::vector<glm::dvec3> three = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    EXPECT_THROW(dt.build(three.data(), three.size()), InputError);
    // The snapping lattice must be a power of two (the exact stages divide by it exactly).
    const auto cube = grid(3, 3, 3);
    for (const double bad : {0.1, -0.25, 3.0}) {
        DelaunayOptions o;
        o.lattice = bad;
        EXPECT_THROW(dt.build(cube.data(), cube.size(), o), InputError) << bad;
    }
    DelaunayOptions good;
    good.lattice = std::ldexp(1.0, -20);
    EXPECT_NO_THROW(dt.build(cube.data(), cube.size(), good));
}

TEST(Delaunay, RemovalSequencesStayDelaunayAndMatchAFreshBuild) {
    struct Input { std::vector<glm::dvec3> points; const char* name; };
    std::vector<Input> inputs = {{random_points(300, 1), "random 300"}, {random_points(120, 2), "random 120"},
                                 {grid(7, 6, 5), "grid 7x6x5"}, {ball_points(5), "integer ball r=5"}};
    for (auto& in : inputs) {
        DelaunayTriangulation dt;
        dt.build(in.points.data(), in.points.size());
        std::vector<std::uint32_t> order(in.points.size());
        for (std::uint32_t i = 0; i < order.size(); ++i) order[i] = i;
        std::shuffle(order.begin(), order.end(), std::mt19937(5));
        std::size_t removed = 0;
        for (const std::uint32_t v : order) {
            if (removed >= in.points.size() / 2) break;
            if (dt.is_extreme(v)) continue;
            dt.remove(v);
            ++removed;
            ASSERT_EQ(check(dt).error, "") << in.name << " after removing " << removed;
        }
        EXPECT_GT(removed, in.points.size() / 3) << in.name;
        EXPECT_EQ(test::canonical(dt.tetrahedra()), fresh_build(dt)) << in.name;
    }
}

TEST(Delaunay, LargerRemovalMatchesFreshBuild) {
    // A 12^3 grid and 3000 random points, half removed, compared once at the end.
    for (auto p : {grid(12, 12, 12), random_points(3000, 9)}) {
        DelaunayTriangulation dt;
        dt.build(p.data(), p.size());
        std::mt19937 rng(3);
        for (std::uint32_t i = 0; i < p.size(); ++i)
            if ((rng() & 1) && !dt.is_extreme(i)) dt.remove(i);
        EXPECT_EQ(check(dt).error, "");
        EXPECT_EQ(test::canonical(dt.tetrahedra()), fresh_build(dt));
    }
}

// A vertex whose link has more than 64 vertices (gift wrapping then iterates the link itself
// instead of a 64-bit set): the centre of integer points on x^2 + y^2 + z^2 = 50 (84 of them,
// all cospherical, so every apex choice is a perturbed tie) and of 150 random points on a
// sphere. The trial must be what a fresh build without the centre gives.
TEST(Delaunay, RemovalWithALinkOfMoreThan64VerticesMatchesAFreshBuild) {
    std::vector<glm::dvec3> shell;
    for (int x = -8; x <= 8; ++x)
        for (int y = -8; y <= 8; ++y)
            for (int z = -8; z <= 8; ++z)
                if (x * x + y * y + z * z == 50) shell.push_back({double(x), double(y), double(z)});
    std::vector<glm::dvec3> round;
    std::mt19937 rng(17);
    std::normal_distribution<double> n(0.0, 1.0);
    for (int i = 0; i < 150; ++i) {
        const glm::dvec3 d(n(rng), n(rng), n(rng));
        round.push_back(glm::normalize(d) * 3.0);
    }
    for (auto p : {shell, round}) {
        const std::size_t outer = p.size();
        p.push_back({0.0, 0.0, 0.0});  // the centre, last
        DelaunayTriangulation dt;
        dt.build(p.data(), p.size());
        const auto centre = static_cast<std::uint32_t>(outer);
        std::vector<std::uint32_t> link;
        dt.link(centre, link);
        ASSERT_GT(link.size(), 64u);
        ASSERT_FALSE(dt.is_extreme(centre));
        dt.remove(centre);
        EXPECT_EQ(check(dt).error, "") << outer;
        EXPECT_EQ(test::canonical(dt.tetrahedra()), fresh_build(dt)) << outer;
    }
}

// What the simplifier's per-worker replicas rely on: a copy outlives its original (its mesh
// reads its own coordinates; ASan would catch a dangling read), and a trial made on one copy
// commits onto another with the same result, tetrahedron indices included.
TEST(Delaunay, CopiesAreIndependentAndStayIdenticalUnderTheSameCommits) {
    const auto p = grid(6, 5, 4);
    auto original = std::make_unique<DelaunayTriangulation>();
    original->build(p.data(), p.size());
    DelaunayTriangulation copy(*original), assigned;
    assigned = *original;
    DelaunayTriangulation::Workspace ws;
    DelaunayTriangulation::Removal trial;
    std::uint32_t removed = 0;
    for (std::uint32_t v = 0; v < p.size() && removed < 30; v += 3) {
        if (original->is_extreme(v)) continue;
        ASSERT_TRUE(original->trial_removal(v, ws, trial));
        original->commit(trial);
        copy.commit(trial);
        assigned.commit(trial);
        ++removed;
    }
    const auto tets = test::canonical(original->tetrahedra());
    ASSERT_EQ(test::canonical(copy.tetrahedra()), tets);
    ASSERT_EQ(test::canonical(assigned.tetrahedra()), tets);
    for (std::uint32_t t = 0; t < original->mesh().tets.size(); ++t) {  // same layout
        ASSERT_EQ(copy.mesh().dead[t], original->mesh().dead[t]) << t;
        if (!original->mesh().dead[t]) {
            ASSERT_TRUE(std::equal(copy.mesh().tets[t].v, copy.mesh().tets[t].v + 4, original->mesh().tets[t].v)) << t;
        }
    }
    const glm::dvec3 q(0.4, 0.3, 0.2);
    const Location before = original->locate(q);
    original.reset();
    EXPECT_EQ(check(copy).error, "");
    const Location after = copy.locate(q);
    EXPECT_EQ(after.tet, before.tet);
    for (int k = 0; k < 4; ++k) EXPECT_EQ(after.weights[k], before.weights[k]);
    EXPECT_EQ(fresh_build(copy), tets);
}

TEST(Delaunay, TrialRemovalIsExactlyWhatRemovalDoes) {
    const auto p = grid(6, 6, 6);
    DelaunayTriangulation dt;
    dt.build(p.data(), p.size());
    DelaunayTriangulation::Workspace ws;
    DelaunayTriangulation::Removal trial;
    for (std::uint32_t v = 0; v < p.size(); v += 7) {
        if (dt.is_extreme(v)) {
            EXPECT_FALSE(dt.trial_removal(v, ws, trial));
            continue;
        }
        const auto before = test::canonical(dt.tetrahedra());
        ASSERT_TRUE(dt.trial_removal(v, ws, trial));
        EXPECT_EQ(test::canonical(dt.tetrahedra()), before);  // nothing modified
        std::vector<test::Tet> predicted;
        for (const auto& t : trial.tet_vertices)
            if (std::find(t.begin(), t.end(), kInfinite) == t.end()) predicted.push_back(t);
        std::vector<std::uint32_t> link;
        dt.link(v, link);
        std::vector<std::uint32_t> trial_link = trial.link;  // in discovery order
        std::sort(trial_link.begin(), trial_link.end());
        EXPECT_EQ(link, trial_link);
        dt.commit(trial);
        // After the commit, the tetrahedra that are new are exactly the predicted ones.
        std::vector<test::Tet> after = test::canonical(dt.tetrahedra()), created;
        std::set_difference(after.begin(), after.end(), before.begin(), before.end(), std::back_inserter(created));
        EXPECT_EQ(created, test::canonical(predicted));
    }
}

// A trial's scratch mesh holds the hole's tetrahedra alone, with no neighbour across the
// hole's boundary. A walk in it ends in a tetrahedron holding the point or stops (kNone) at the
// boundary, and locate_in then finds the holding tetrahedron by search; brute force decides.
TEST(Delaunay, HoleWalkStopsAtTheHoleBoundaryAndLocationSearchesTheHole) {
    const auto p = random_points(300, 8);
    DelaunayTriangulation dt;
    dt.build(p.data(), p.size());
    DelaunayTriangulation::Workspace ws;
    DelaunayTriangulation::Removal trial;
    std::mt19937 rng(21);
    std::uniform_real_distribution<double> u(0.05, 0.95);
    std::size_t inside = 0, stopped = 0, searched = 0;
    for (std::uint32_t v = 0; v < p.size(); v += 5) {
        if (!dt.trial_removal(v, ws, trial)) continue;
        const detail::TetMesh& m = trial.hole.mesh;
        ASSERT_EQ(m.tets.size(), trial.tet_vertices.size());
        const glm::dvec3 c = dt.position(v);
        for (int k = 0; k < 40; ++k) {
            // around the removed vertex: in the hole or just outside it
            const glm::dvec3 s = dt.snap(c + (glm::dvec3(u(rng), u(rng), u(rng)) - 0.5) * 0.3);
            const double q[3] = {s.x, s.y, s.z};
            auto holds = [&](std::uint32_t t) {
                if (detail::TetMesh::infinite_index(m.tets[t]) >= 0) return false;
                for (int i = 0; i < 4; ++i)
                    if (m.face_orient(m.tets[t], i, q) < 0) return false;
                return true;
            };
            bool in_hole = false;
            for (std::uint32_t t = 0; t < m.tets.size(); ++t) in_hole = in_hole || holds(t);
            for (std::uint32_t hint = 0; hint < m.tets.size(); ++hint) {
                if (detail::TetMesh::infinite_index(m.tets[hint]) >= 0) continue;
                const std::uint32_t t = m.walk(q, hint);
                if (t == kNone) {
                    ++stopped;
                } else if (detail::TetMesh::infinite_index(m.tets[t]) < 0) {
                    ASSERT_TRUE(holds(t)) << "vertex " << v << " hint " << hint;
                }
                if (!in_hole) continue;
                if (t == kNone) ++searched;
                if (t != kNone && detail::TetMesh::infinite_index(m.tets[t]) >= 0) continue;
                const Location loc = dt.locate_in(m, q, t, [](std::uint32_t) { return true; });
                ASSERT_TRUE(holds(loc.tet)) << "vertex " << v;
            }
            inside += in_hole;
        }
    }
    EXPECT_GT(inside, 100u);
    EXPECT_GT(stopped, 100u);  // points outside the hole: the walk meets its boundary
    EXPECT_GT(searched, 0u);   // and points inside a non-convex hole, from some hints
}

// A partial removal (begin_removal, then only the hole tetrahedra that walks reach) completes
// to exactly the full trial removal, even with other trials on the same workspace in between
// (its state lives in the Removal); committed, it keeps the mesh equal to a fresh build.
TEST(Delaunay, PartialRemovalCompletesToTheFullRemoval) {
    struct Input { const char* name; std::vector<glm::dvec3> points; };
    // A sphere's points and its centre: the centre's link has more than 64 vertices (the
    // gift wrapping's other path).
    std::vector<glm::dvec3> round;
    std::mt19937 spread(17);
    std::normal_distribution<double> n(0.0, 1.0);
    for (int i = 0; i < 120; ++i) round.push_back(glm::normalize(glm::dvec3(n(spread), n(spread), n(spread))) * 3.0);
    round.push_back({0.0, 0.0, 0.0});
    for (const Input& in : {Input{"grid", grid(6, 5, 4)}, Input{"random", random_points(300, 12)},
                            Input{"ball", ball_points(3)}, Input{"round", round}}) {
        DelaunayTriangulation dt;
        dt.build(in.points.data(), in.points.size());
        DelaunayTriangulation::Workspace ws;
        DelaunayTriangulation::Removal full, partial, other;
        std::mt19937 rng(5);
        std::uniform_real_distribution<double> u(0.05, 1.0);
        std::size_t fewer = 0, walks = 0, trials = 0, large = 0;
        const auto last = static_cast<std::uint32_t>(in.points.size() - 1);
        for (std::uint32_t v = 0; v < in.points.size(); v = v + 2 > last && v < last ? last : v + 2) {
            if (dt.is_extreme(v)) {
                EXPECT_FALSE(dt.begin_removal(v, ws, partial));
                continue;
            }
            ASSERT_TRUE(dt.trial_removal(v, ws, full));
            ASSERT_TRUE(dt.begin_removal(v, ws, partial));
            ASSERT_FALSE(partial.complete);
            const detail::TetMesh& m = partial.hole.mesh;
            for (std::uint32_t k = 0; k < partial.star.size(); k += 3) {
                const detail::TetMesh::Tet& st = dt.mesh().tets[partial.star[k]];
                if (detail::TetMesh::infinite_index(st) >= 0) continue;
                const std::uint32_t behind = dt.hole_behind(ws, partial, k);
                ASSERT_NE(behind, kNone);
                // A point of the star tetrahedron, where the removed vertex's weight is small.
                double w[4], sum = 0;
                for (double& x : w) sum += (x = u(rng));
                glm::dvec3 c(0.0);
                for (int j = 0; j < 4; ++j)
                    c += (st.v[j] == v ? 0.05 * w[j] : w[j]) / sum * dt.position(st.v[j]);
                const glm::dvec3 s = dt.snap(c);
                const double q[3] = {s.x, s.y, s.z};
                const std::uint32_t t = dt.walk_hole(ws, partial, q, behind >> 2, 4);
                if (t == kNone || detail::TetMesh::infinite_index(m.tets[t]) >= 0) continue;
                for (int i = 0; i < 4; ++i) ASSERT_GE(m.face_orient(m.tets[t], i, q), 0) << in.name << " vertex " << v;
                ++walks;
            }
            fewer += m.tets.size() < full.tet_vertices.size();
            large += partial.link.size() > 64;
            // Another trial on the same workspace, then completion.
            const std::uint32_t w = (v + 7) % static_cast<std::uint32_t>(in.points.size());
            dt.trial_removal(w, ws, other);
            dt.complete_removal(ws, partial);
            ASSERT_TRUE(partial.complete);
            ASSERT_EQ(partial.tet_vertices.size(), full.tet_vertices.size()) << in.name << " vertex " << v;
            EXPECT_EQ(test::canonical(partial.tet_vertices), test::canonical(full.tet_vertices)) << in.name << " vertex " << v;
            EXPECT_EQ(partial.star, full.star);
            if (v % 4 == 0) {  // half of them removed, from the completed partial removal
                dt.commit(partial);
                ++trials;
            }
        }
        // On the sphere every point but the centre is extreme: one trial there.
        const std::size_t at_least = in.name == std::string("round") ? 1 : 6;
        EXPECT_GT(walks, 20u) << in.name;
        EXPECT_GE(fewer, at_least) << in.name;  // the partial ones built less before completion
        EXPECT_GE(trials, at_least) << in.name;
        EXPECT_EQ(large, at_least == 1 ? 1u : 0u) << in.name;
        EXPECT_EQ(check(dt).error, "") << in.name;
        EXPECT_EQ(test::canonical(dt.tetrahedra()), fresh_build(dt)) << in.name;
    }
}

/// A 7x4x6 grid of probes, the same grid with every other probe jittered, and `count` EPs, some
/// outside the hull: the connectivity tests' input.
struct ConnectivityCase {
    std::vector<glm::dvec3> grid, jittered, points;
};
ConnectivityCase connectivity_case(std::mt19937& rng, std::size_t count) {
    ConnectivityCase c{grid(7, 4, 6, 0.2), grid(7, 4, 6, 0.2), std::vector<glm::dvec3>(count)};
    std::uniform_real_distribution<double> u(-0.25, 1.45);
    for (std::size_t i = 0; i < c.jittered.size(); i += 2) c.jittered[i] += glm::dvec3(u(rng), u(rng), u(rng)) * 0.05;
    for (auto& q : c.points) q = glm::dvec3(u(rng), u(rng) * 0.6, u(rng)) * 0.9;
    return c;
}

/// A connectivity trial's per-EP results, by EP: (EP, probes, weight bits, clamped, face).
std::vector<std::vector<std::uint32_t>> records(const DelaunayConnectivity::Trial& t) {
    std::vector<std::vector<std::uint32_t>> r;
    for (std::size_t i = 0; i < t.affected_count(); ++i) {
        std::vector<std::uint32_t> x{t.point(i)};
        for (int j = 0; j < 4; ++j) {
            std::uint32_t bits;
            std::memcpy(&bits, &t.weights(i)[j], sizeof bits);
            x.push_back(t.probes(i)[j]);
            x.push_back(bits);
        }
        x.push_back(t.clamped[i]);
        x.insert(x.end(), t.new_faces[i].begin(), t.new_faces[i].end());
        r.push_back(x);
    }
    std::sort(r.begin(), r.end());
    return r;
}
std::vector<std::uint32_t> sorted(std::vector<std::uint32_t> v) {
    std::sort(v.begin(), v.end());
    return v;
}

// Trials that take EP locations from a location cache report exactly what trials without one
// do (the same EPs with the same probes and weights, bit for bit, and the same clamping), and committing
// them, with or without complete() first, leaves the same interpolation: checked against a
// twin connectivity without a cache, with every live probe's trial after each removal (as the
// simplifier refreshes them). A third of the locations come from the cache here (57% in the
// simplifier on the office grid).
TEST(DelaunayConnectivity, CachedLocationsEqualWalkedOnes) {
    std::mt19937 rng(23);
    const ConnectivityCase in = connectivity_case(rng, 500);
    const std::vector<glm::dvec3>& points = in.points;
    for (const auto& probes : {in.grid, in.jittered}) {
        DelaunayConnectivity cached, plain;
        for (DelaunayConnectivity* c : {&cached, &plain}) {
            c->build(probes.data(), probes.size());
            c->attach_points(points.data(), points.size());
        }
        DelaunayConnectivity::LocationCache cache;
        cached.prepare(cache);
        DelaunayConnectivity::Workspace ws_cached, ws_plain;
        DelaunayConnectivity::use_cache(ws_cached, &cache);
        std::vector<DelaunayConnectivity::Trial> trials(probes.size());
        DelaunayConnectivity::Trial reference;
        std::size_t located = 0, from_cache = 0, removed = 0;
        for (int step = 0; step < 80; ++step) {
            std::vector<std::uint32_t> candidates;
            for (std::uint32_t v = 0; v < probes.size(); ++v) {
                DelaunayConnectivity::Trial& t = trials[v];
                const bool ok = cached.trial_removal(v, ws_cached, t);
                ASSERT_EQ(ok, plain.trial_removal(v, ws_plain, reference)) << "probe " << v;
                if (!ok) continue;
                candidates.push_back(v);
                // Per EP (the order of the EPs and of the link follows the tetrahedra's numbering,
                // which the order the hole was built in decides).
                ASSERT_EQ(records(t), records(reference)) << "probe " << v << " step " << step;
                ASSERT_EQ(sorted(t.refresh()), sorted(reference.refresh())) << "probe " << v;
                located += t.affected_count();
                from_cache += t.cached;
            }
            if (candidates.empty()) break;
            const std::uint32_t v = candidates[rng() % candidates.size()];
            if (step % 2 == 0) cached.complete(trials[v], ws_cached);
            cached.commit(trials[v]);
            ASSERT_TRUE(plain.trial_removal(v, ws_plain, reference));
            plain.commit(reference);
            ++removed;
            for (std::size_t e = 0; e < points.size(); ++e) {
                ASSERT_EQ(0, std::memcmp(cached.influence_probes(e), plain.influence_probes(e), 4 * sizeof(std::uint32_t)))
                    << "EP " << e << " after " << removed;
                ASSERT_EQ(0, std::memcmp(cached.influence_weights(e), plain.influence_weights(e), 4 * sizeof(float)))
                    << "EP " << e << " after " << removed;
                ASSERT_EQ(cached.is_clamped(e), plain.is_clamped(e)) << "EP " << e;
            }
            ASSERT_EQ(test::canonical(cached.triangulation().tetrahedra()),
                      test::canonical(plain.triangulation().tetrahedra())) << "after " << removed;
        }
        EXPECT_EQ(removed, 80u);
        EXPECT_GT(from_cache, located / 4) << "of " << located << " locations";
    }
}

// The connectivity's trials (which build only the hole tetrahedra their EPs reach) and commits,
// with complete() first or without it, interpolate exactly as a fresh build over the kept probes
// does: same probes, same weights. EPs outside the hull (clamped) included.
TEST(DelaunayConnectivity, TrialsAndCommitsInterpolateLikeAFreshBuild) {
    struct Input { const char* name; std::vector<glm::dvec3> probes; };
    std::mt19937 rng(17);
    const ConnectivityCase c = connectivity_case(rng, 600);
    const std::vector<glm::dvec3>& points = c.points;
    for (const Input& in : {Input{"grid", c.grid}, Input{"jittered", c.jittered}}) {
        DelaunayConnectivity c;
        c.build(in.probes.data(), in.probes.size());
        c.attach_points(points.data(), points.size());
        DelaunayConnectivity::Workspace ws;
        DelaunayConnectivity::Trial trial;
        std::size_t removed = 0, clamped = 0;
        std::vector<std::uint32_t> order(in.probes.size());
        for (std::uint32_t i = 0; i < order.size(); ++i) order[i] = i;
        std::shuffle(order.begin(), order.end(), rng);
        for (const std::uint32_t v : order) {
            if (!c.trial_removal(v, ws, trial)) continue;
            if (removed % 2 == 0) c.complete(trial, ws);
            c.commit(trial);
            if (++removed % 15 != 0) continue;
            std::vector<std::uint32_t> ids;
            std::vector<glm::dvec3> kept;
            for (std::uint32_t i = 0; i < in.probes.size(); ++i)
                if (c.is_live(i)) { ids.push_back(i); kept.push_back(c.triangulation().position(i)); }
            DelaunayConnectivity fresh;
            DelaunayOptions o;
            o.lattice = c.triangulation().lattice();
            fresh.build(kept.data(), kept.size(), o);
            fresh.attach_points(points.data(), points.size());
            for (std::size_t e = 0; e < points.size(); ++e) {
                // ids ascend with the kept index, so the fresh build's order is the same
                std::uint32_t expected[4];
                for (int j = 0; j < 4; ++j) expected[j] = ids[fresh.influence_probes(e)[j]];
                ASSERT_EQ(c.is_clamped(e), fresh.is_clamped(e)) << in.name << " EP " << e;
                clamped += c.is_clamped(e);
                for (int j = 0; j < 4; ++j) {
                    // A point on a face shared by two tetrahedra may take either; the weight of
                    // the vertex off that face is then zero.
                    const float w = fresh.influence_weights(e)[j];
                    if (w == 0.0f) continue;
                    const std::uint32_t* mine = c.influence_probes(e);
                    const int at = static_cast<int>(std::find(mine, mine + 4, expected[j]) - mine);
                    ASSERT_LT(at, 4) << in.name << " EP " << e << " after " << removed;
                    EXPECT_NEAR(c.influence_weights(e)[at], w, 1e-6) << in.name << " EP " << e;
                }
            }
        }
        EXPECT_GT(removed, 60u) << in.name;
        EXPECT_GT(clamped, 100u) << in.name;
    }
}

TEST(Delaunay, LocationAgreesWithBruteForce) {
    const auto p = random_points(500, 4);
    DelaunayTriangulation dt;
    dt.build(p.data(), p.size());
    const auto tets = dt.tetrahedra();
    std::mt19937 rng(8);
    std::uniform_real_distribution<double> u(0.2, 0.8);
    for (int i = 0; i < 300; ++i) {
        const glm::dvec3 q(u(rng), u(rng), u(rng));
        const Location loc = dt.locate(q);
        ASSERT_FALSE(loc.clamped);
        // brute force: every tetrahedron that contains q (closed)
        bool found = false;
        for (const auto& t : tets) {
            std::array<std::uint32_t, 4> s = t;
            std::sort(s.begin(), s.end());
            bool inside = true;
            const double* a[4] = {&p[t[0]].x, &p[t[1]].x, &p[t[2]].x, &p[t[3]].x};
            const double qq[3] = {q.x, q.y, q.z};
            static const int f[4][3] = {{1, 3, 2}, {0, 2, 3}, {0, 3, 1}, {0, 1, 2}};
            for (int k = 0; k < 4 && inside; ++k) inside = orient3d(a[f[k][0]], a[f[k][1]], a[f[k][2]], qq) >= 0;
            if (inside && std::equal(s.begin(), s.end(), loc.vertices)) found = true;
        }
        EXPECT_TRUE(found);
        glm::dvec3 r(0.0);
        double sum = 0;
        for (int k = 0; k < 4; ++k) { r += loc.weights[k] * p[loc.vertices[k]]; sum += loc.weights[k]; EXPECT_GE(loc.weights[k], -1e-12); }
        EXPECT_NEAR(sum, 1.0, 1e-12);
        EXPECT_NEAR(glm::length(r - q), 0.0, 1e-12);
    }
}

namespace {
/// Triangulates `p`, locates every query, and checks each clamped one against the nearest point
/// of every hull triangle (the faces the exported tetrahedra use once): the clamped point is that
/// near, and its face is a hull face. Returns how many queries were clamped.
int check_outside_rule(const std::vector<glm::dvec3>& p, const std::vector<glm::dvec3>& queries) {
    DelaunayTriangulation dt;
    dt.build(p.data(), p.size());
    std::map<std::array<std::uint32_t, 3>, int> faces;
    for (const auto& t : dt.tetrahedra())
        for (int k = 0; k < 4; ++k) {
            std::array<std::uint32_t, 3> f;
            for (int j = 0, m = 0; j < 4; ++j)
                if (j != k) f[m++] = t[j];
            std::sort(f.begin(), f.end());
            ++faces[f];
        }
    int outside = 0;
    for (std::size_t i = 0; i < queries.size(); ++i) {
        const glm::dvec3& q = queries[i];
        const Location loc = dt.locate(q);
        if (!loc.clamped) continue;
        ++outside;
        double best = INFINITY;
        for (const auto& [f, count] : faces) {
            if (count != 1) continue;
            double w[3];
            best = std::min(best, detail::closest_on_triangle(&p[f[0]].x, &p[f[1]].x, &p[f[2]].x, &q.x, w));
        }
        glm::dvec3 r(0.0);
        for (int k = 0; k < 4; ++k) r += loc.weights[k] * p[loc.vertices[k]];
        EXPECT_NEAR(glm::dot(r - q, r - q), best, 1e-12) << "query " << i;
        const std::array<std::uint32_t, 3> f{loc.face[0], loc.face[1], loc.face[2]};
        EXPECT_EQ(faces[f], 1) << "query " << i;
    }
    return outside;
}
}  // namespace

TEST(Delaunay, OutsidePointsAreClampedToTheNearestHullPoint) {
    std::mt19937 rng(2);
    std::uniform_real_distribution<double> u(-0.5, 1.5);
    std::vector<glm::dvec3> queries;
    for (int i = 0; i < 200; ++i) queries.emplace_back(u(rng), u(rng), u(rng));
    EXPECT_GT(check_outside_rule(random_points(400, 6), queries), 100);
}

TEST(Delaunay, OutsidePointsNearAPlanarGridSideAreClampedToTheNearestHullPoint) {
    // A 12 x 4 x 12 grid: each side of the hull is hundreds of coplanar triangles that all see a
    // point just outside it, the case the best-first search of clamp_to_hull prunes.
    std::vector<glm::dvec3> p;
    for (int i = 0; i < 12; ++i)
        for (int j = 0; j < 4; ++j)
            for (int k = 0; k < 12; ++k) p.push_back({i / 11.0, j / 3.0, k / 11.0});
    std::mt19937 rng(4);
    std::uniform_real_distribution<double> u(-0.2, 1.2), near(-0.05, 0.0);
    std::vector<glm::dvec3> queries;
    for (int i = 0; i < 600; ++i) {
        glm::dvec3 q(u(rng), u(rng), u(rng));
        if (i % 3 == 0) q.y = near(rng);         // just below the floor side
        if (i % 3 == 1) q.x = 1.0 - near(rng);  // just beyond the x = 1 side
        if (i % 7 == 0) q = glm::dvec3(std::round(q.x * 11) / 11, -0.01, std::round(q.z * 11) / 11);  // below a vertex
        queries.push_back(q);
    }
    EXPECT_GT(check_outside_rule(p, queries), 300);
}
