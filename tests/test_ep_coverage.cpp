// EP coverage and the validation gate (ep_coverage.hpp) against brute force: stars and cells
// recomputed from the tetrahedra with barycentric coordinates in double (or from the k nearest
// probes by exhaustive search), and the gate's final errors recomputed from scratch.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <string>

#include "probeplace/ep_coverage.hpp"

using namespace probeplace;

namespace {

std::vector<glm::vec3> uniform_points(std::size_t count, std::uint32_t seed, glm::vec3 lo = glm::vec3(0.01f),
                                      glm::vec3 hi = glm::vec3(0.99f)) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0, 1);
    std::vector<glm::vec3> out;
    for (std::size_t i = 0; i < count; ++i) out.push_back(lo + (hi - lo) * glm::vec3(u(rng), u(rng), u(rng)));
    return out;
}

/// A jittered 6x6x6 grid over the unit cube with its eight corners exact: the hull is the cube.
std::vector<glm::vec3> probe_grid(std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-0.06f, 0.06f);
    std::vector<glm::vec3> out;
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j)
            for (int k = 0; k < 6; ++k) {
                glm::vec3 p(i / 5.0f, j / 5.0f, k / 5.0f);
                const auto edge = [](int v) { return v == 0 || v == 5; };
                if (!edge(i)) p.x += u(rng);
                if (!edge(j)) p.y += u(rng);
                if (!edge(k)) p.z += u(rng);
                out.push_back(p);
            }
    return out;
}

/// Barycentric coordinates of p in tetrahedron t of `positions`, in double.
std::array<double, 4> barycentric(const std::vector<glm::vec3>& positions, const std::array<std::uint32_t, 4>& t,
                                  const glm::vec3& p) {
    const glm::dvec3 a(positions[t[0]]), b(positions[t[1]]), c(positions[t[2]]), d(positions[t[3]]), q(p);
    const auto det = [](const glm::dvec3& u, const glm::dvec3& v, const glm::dvec3& w) { return glm::dot(u, glm::cross(v, w)); };
    const double whole = det(b - a, c - a, d - a);
    const double wb = det(q - a, c - a, d - a) / whole, wc = det(b - a, q - a, d - a) / whole,
                 wd = det(b - a, c - a, q - a) / whole;
    return {1.0 - wb - wc - wd, wb, wc, wd};
}

/// The tetrahedron holding p strictly inside (min barycentric > 1e-7), or -1 when p is on or
/// near a face (the oracle leaves such points out).
int containing(const std::vector<glm::vec3>& positions, const std::vector<std::array<std::uint32_t, 4>>& tets,
               const glm::vec3& p) {
    int found = -1;
    for (std::size_t t = 0; t < tets.size(); ++t) {
        const auto w = barycentric(positions, tets[t], p);
        const double lo = *std::min_element(w.begin(), w.end());
        if (lo > 1e-7) return static_cast<int>(t);
        if (lo > -1e-7) found = -2;
    }
    return found == -2 ? -1 : -3;
}

/// The probes whose star (the tetrahedra around them) holds one of `points`, by brute force.
std::vector<std::uint8_t> stars_holding(const std::vector<glm::vec3>& positions,
                                        const std::vector<std::array<std::uint32_t, 4>>& tets,
                                        const std::vector<glm::vec3>& points, std::size_t& skipped) {
    std::vector<std::uint8_t> out(positions.size(), 0);
    for (const auto& p : points) {
        const int t = containing(positions, tets, p);
        if (t < 0) { ++skipped; continue; }
        for (const auto v : tets[t]) out[v] = 1;
    }
    return out;
}

}  // namespace

TEST(StarCoverage, DelaunayStarsMatchBruteForceBarycentrics) {
    const auto probes = probe_grid(5);
    const auto samples = uniform_points(3000, 7);
    // EPs only in the lower half of the cube: the upper half's stars hold none.
    const auto eps = uniform_points(400, 8, glm::vec3(0.01f), glm::vec3(0.99f, 0.45f, 0.99f));
    StarCoverage<DelaunayConnectivity> stars(probes, samples, ConnectivityChoice{});
    const CoverageReport r = stars.measure(eps);

    DelaunayConnectivity d;
    d.build(probes.data(), probes.size());
    const auto tets = d.tetrahedra();
    std::size_t skipped = 0;
    const auto meets = stars_holding(probes, tets, samples, skipped);
    const auto holds = stars_holding(probes, tets, eps, skipped);
    EXPECT_LT(skipped, 5u);  // points on faces: none expected for random floats
    std::size_t meeting = 0;
    std::vector<std::uint32_t> uncovered;
    for (std::uint32_t p = 0; p < probes.size(); ++p) {
        meeting += meets[p];
        if (meets[p] && !holds[p]) uncovered.push_back(p);
    }
    EXPECT_EQ(stars.meeting(), meeting);
    EXPECT_EQ(r.meeting, meeting);
    EXPECT_EQ(r.probes, probes.size());
    EXPECT_EQ(r.uncovered, uncovered);
    EXPECT_EQ(r.without_ep, uncovered.size());
    EXPECT_GT(uncovered.size(), 40u);  // the upper half
    EXPECT_NEAR(r.fraction_without_ep(), double(uncovered.size()) / double(meeting), 1e-12);
    // Each fill sample lies in its probe's star; with them as EPs every meeting star holds one.
    ASSERT_EQ(r.fill.size(), r.uncovered.size());
    std::vector<glm::vec3> more = eps;
    for (std::size_t i = 0; i < r.fill.size(); ++i) {
        const int t = containing(probes, tets, samples[r.fill[i]]);
        ASSERT_GE(t, 0);
        EXPECT_NE(std::find(tets[t].begin(), tets[t].end(), r.uncovered[i]), tets[t].end()) << "probe " << r.uncovered[i];
        more.push_back(samples[r.fill[i]]);
    }
    const CoverageReport after = stars.measure(more);
    EXPECT_EQ(after.without_ep, 0u);
    EXPECT_EQ(after.meeting, meeting);
}

TEST(StarCoverage, KNearestStarsMatchExhaustiveSearch) {
    const auto probes = probe_grid(6);
    const auto samples = uniform_points(1500, 9, glm::vec3(0.0f), glm::vec3(0.5f, 1.0f, 1.0f));  // meets half the probes
    const auto eps = uniform_points(150, 10, glm::vec3(0.0f), glm::vec3(0.5f, 1.0f, 1.0f));
    const int k = 4;
    StarCoverage<RunTimeKNearest> stars(probes, samples, ConnectivityChoice{k});
    const CoverageReport r = stars.measure(eps);
    const auto nearest = [&](const glm::vec3& p) {
        std::vector<std::pair<float, std::uint32_t>> d;
        for (std::uint32_t i = 0; i < probes.size(); ++i) d.push_back({glm::distance(p, probes[i]), i});
        std::partial_sort(d.begin(), d.begin() + k, d.end());
        std::vector<std::uint32_t> out;
        for (int i = 0; i < k; ++i) out.push_back(d[i].second);
        return out;
    };
    std::vector<std::uint8_t> meets(probes.size(), 0), holds(probes.size(), 0);
    for (const auto& p : samples)
        for (const auto i : nearest(p)) meets[i] = 1;
    for (const auto& p : eps)
        for (const auto i : nearest(p)) holds[i] = 1;
    std::size_t meeting = 0;
    std::vector<std::uint32_t> uncovered;
    for (std::uint32_t p = 0; p < probes.size(); ++p) {
        meeting += meets[p];
        if (meets[p] && !holds[p]) uncovered.push_back(p);
    }
    EXPECT_EQ(r.meeting, meeting);
    EXPECT_LT(meeting, probes.size());
    EXPECT_EQ(r.uncovered, uncovered);
    for (std::size_t i = 0; i < r.fill.size(); ++i) {
        const auto n = nearest(samples[r.fill[i]]);
        EXPECT_NE(std::find(n.begin(), n.end(), r.uncovered[i]), n.end());
    }
}

TEST(CellsOf, GroupsPointsBySharedKeptTetrahedronAsBruteForce) {
    const auto probes = probe_grid(11);
    // Keep every third probe plus the corners (the hull stays the cube).
    std::vector<std::uint32_t> kept;
    for (std::uint32_t i = 0; i < probes.size(); ++i) {
        const glm::vec3 p = probes[i];
        const bool corner = (p.x == 0 || p.x == 1) && (p.y == 0 || p.y == 1) && (p.z == 0 || p.z == 1);
        if (corner || i % 3 == 0) kept.push_back(i);
    }
    const auto at = uniform_points(12, 13);
    const auto samples = uniform_points(4000, 14);
    const auto eps = uniform_points(900, 15);
    const auto cells = cells_of<DelaunayConnectivity>(probes, kept, at, samples, eps, 0.0, 0);

    std::vector<glm::vec3> kept_positions;
    for (const auto i : kept) kept_positions.push_back(probes[i]);
    DelaunayConnectivity d;
    d.build(kept_positions.data(), kept_positions.size());
    const auto tets = d.tetrahedra();
    std::size_t unsure = 0;
    const auto in_tet = [&](const std::vector<glm::vec3>& points, int t) {
        std::vector<std::uint32_t> out;
        for (std::uint32_t i = 0; i < points.size(); ++i) {
            const int c = containing(kept_positions, tets, points[i]);
            unsure += c == -1;
            if (c == t) out.push_back(i);
        }
        return out;
    };
    std::set<int> wanted;
    for (const auto& p : at) {
        const int t = containing(kept_positions, tets, p);
        ASSERT_GE(t, 0);
        wanted.insert(t);
    }
    using Cell = std::tuple<std::vector<std::uint32_t>, std::vector<std::uint32_t>, std::vector<std::uint32_t>>;
    std::multiset<Cell> expected, got;
    for (const int t : wanted) expected.insert({in_tet(at, t), in_tet(samples, t), in_tet(eps, t)});
    EXPECT_EQ(unsure, 0u);
    for (const auto& c : cells) got.insert({c.at, c.samples, c.eps});
    EXPECT_EQ(got, expected);
}

namespace {

/// The SH3 row of a light field with waves everywhere and a narrow bright lobe around
/// (0.8, 0.5, 0.5): only the DC terms are set.
std::vector<float> lobe_field(const glm::vec3& p) {
    const glm::vec3 d = p - glm::vec3(0.8f, 0.5f, 0.5f);
    const float lobe = 6.0f * std::exp(-glm::dot(d, d) / 0.02f);
    const float base = 1.0f + 0.3f * p.y + 0.4f * std::sin(6.0f * p.x) * std::cos(5.0f * p.z);
    std::vector<float> row(27, 0.0f);
    for (int ch = 0; ch < 3; ++ch) row[ch] = base + lobe * (ch == 0 ? 1.0f : 0.5f);
    return row;
}

/// 9^3 probes of lobe_field over the unit cube.
ProbeSet lobe_set() {
    ProbeSet s;
    s.encoding = "sh3";
    for (int i = 0; i < 9; ++i)
        for (int j = 0; j < 9; ++j)
            for (int k = 0; k < 9; ++k) s.positions.push_back({i / 8.0f, j / 8.0f, k / 8.0f});
    for (const auto& p : s.positions) {
        const auto row = lobe_field(p);
        s.coefficients.insert(s.coefficients.end(), row.begin(), row.end());
    }
    // Training EPs only where x < 0.45: the lobe is out of their sight.
    s.evaluation_points = uniform_points(1500, 21, glm::vec3(0.01f), glm::vec3(0.45f, 0.99f, 0.99f));
    return s;
}

double validation_error_from_scratch(const ProbeSet& dense, const std::vector<std::uint32_t>& kept,
                                     const std::vector<glm::vec3>& points, const MetricSettings& ms) {
    const auto probes = coefficient_rows<SH3>(dense.coefficients);
    std::vector<std::uint32_t> all(dense.positions.size());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    const auto ref = interpolate_subset<SH3, DelaunayConnectivity>(dense.positions, all, probes, points, 0.0, 0);
    const auto val = interpolate_subset<SH3, DelaunayConnectivity>(dense.positions, kept, probes, points, 0.0, 0);
    Metric<SH3> m(ms);
    m.set_reference(ref.data(), ref.size());
    double sum = 0.0;
    for (std::size_t i = 0; i < val.size(); ++i) sum += m.point_error(i, val[i]);
    return m.to_percent(sum);
}

}  // namespace

TEST(ValidationGate, AddsEpsInFailingCellsUntilTheValidationErrorHolds) {
    const ProbeSet dense = lobe_set();
    SimplifyRequest q;
    q.settings.tolerance_percent = 3.0;
    q.settings.threads = 2;
    q.keep_evaluation_points = false;
    q.validation = ValidationPoints{uniform_points(800, 22), {}, "validation"};
    const auto samples = uniform_points(20000, 23);
    GateSettings gate;
    gate.margin_points = 0.25;
    gate.max_rounds = 6;
    std::size_t asked = 0;
    const auto accept = [&](const std::vector<glm::vec3>& points) {
        asked += points.size();
        std::vector<std::uint8_t> ok;
        for (const auto& p : points) ok.push_back(p.z < 0.9f);  // "inside geometry" above z = 0.9
        return ok;
    };
    const auto no_reference = [](const std::vector<glm::vec3>&) -> std::vector<float> {
        ADD_FAILURE() << "the input has no reference";
        return {};
    };
    const GatedResult g = simplify_with_gate(dense, q, samples, gate, accept, no_reference);

    // Without the gate the lobe is lost: the first round fails, later rounds add EPs.
    ASSERT_GE(g.rounds.size(), 2u);
    EXPECT_GT(g.rounds.front().validation_percent, 3.0 + gate.margin_points);
    EXPECT_GT(g.rounds.front().failing_points, 0u);
    EXPECT_TRUE(g.held) << g.ended << ", last validation " << g.rounds.back().validation_percent;
    EXPECT_EQ(g.ended, "held");
    EXPECT_LE(g.rounds.back().validation_percent, 3.0 + gate.margin_points);
    EXPECT_GT(g.rounds.back().kept, g.rounds.front().kept);
    for (std::size_t i = 1; i < g.rounds.size(); ++i) {
        EXPECT_GT(g.rounds[i].evaluation_points, g.rounds[i - 1].evaluation_points);
        EXPECT_EQ(g.rounds[i].added, g.rounds[i].evaluation_points - g.rounds[i - 1].evaluation_points);
    }
    // The EPs: the input's first, in order, then accepted samples, never a validation point.
    ASSERT_EQ(g.evaluation_points.size(), g.rounds.back().evaluation_points);
    EXPECT_TRUE(std::equal(dense.evaluation_points.begin(), dense.evaluation_points.end(), g.evaluation_points.begin()));
    std::set<std::tuple<float, float, float>> pool;
    for (const auto& s : samples) pool.insert({s.x, s.y, s.z});
    for (std::size_t i = dense.evaluation_points.size(); i < g.evaluation_points.size(); ++i) {
        const glm::vec3 p = g.evaluation_points[i];
        EXPECT_TRUE(pool.count({p.x, p.y, p.z}));
        EXPECT_LT(p.z, 0.9f);
    }
    EXPECT_GE(asked, g.evaluation_points.size() - dense.evaluation_points.size());
    // The errors of the last round, recomputed from scratch.
    ProbeSet final_set = dense;
    final_set.evaluation_points = g.evaluation_points;
    EXPECT_NEAR(g.result.validation_error_percent.value(),
                validation_error_from_scratch(dense, g.result.kept_ids, q.validation->points, q.metric), 1e-9);
    EXPECT_NEAR(g.result.validation_error_percent.value(), g.rounds.back().validation_percent, 0.0);
    EXPECT_NEAR(g.result.error_percent, g.rounds.back().training_percent, 0.0);
    EXPECT_LE(g.result.error_percent, 3.0 + 1e-9);
    // Not fitted to the validation points: on 3,000 fresh points the kept set is as good.
    const double fresh = validation_error_from_scratch(dense, g.result.kept_ids, uniform_points(3000, 99), q.metric);
    std::printf("fresh points: %.3f%% (validation %.3f%%)\n", fresh, g.rounds.back().validation_percent);
    EXPECT_LE(fresh, 3.0 + 2.0 * gate.margin_points);
    // The same request on the final EPs alone gives the same kept set: rounds start from the dense set.
    SimplifyRequest again = q;
    again.spatial_order = true;
    EXPECT_EQ(simplify_probe_set(final_set, again).kept_ids, g.result.kept_ids);
}

TEST(ValidationGate, StopsWhenNoRoundsOrNoSamplesAreLeftAndCarriesReferenceRows) {
    ProbeSet dense = lobe_set();
    SimplifyRequest q;
    q.settings.threads = 1;
    q.validation = ValidationPoints{uniform_points(500, 31), {}, "validation"};
    const auto accept_all = [](const std::vector<glm::vec3>& p) { return std::vector<std::uint8_t>(p.size(), 1); };
    const auto unused = [](const std::vector<glm::vec3>&) { return std::vector<float>{}; };
    GateSettings none;
    none.max_rounds = 0;
    const GatedResult measured = simplify_with_gate(dense, q, uniform_points(5000, 32), none, accept_all, unused);
    EXPECT_FALSE(measured.held);
    EXPECT_EQ(measured.ended, "rounds");
    EXPECT_EQ(measured.rounds.size(), 1u);
    EXPECT_EQ(measured.evaluation_points, dense.evaluation_points);

    // Samples only where the training EPs already are: the failing cells near the lobe hold none.
    const GatedResult starved = simplify_with_gate(dense, q, uniform_points(3000, 33, glm::vec3(0.01f), glm::vec3(0.2f)),
                                                   GateSettings{}, accept_all, unused);
    EXPECT_FALSE(starved.held);
    EXPECT_EQ(starved.ended, "no samples");

    // With a reference, added EPs get theirs from the callback (here the dense set's own field).
    const auto field = lobe_field;
    for (const auto& e : dense.evaluation_points) {
        const auto row = field(e);
        dense.reference.insert(dense.reference.end(), row.begin(), row.end());
    }
    q.validation->reference.clear();
    for (const auto& v : q.validation->points) {
        const auto row = field(v);
        q.validation->reference.insert(q.validation->reference.end(), row.begin(), row.end());
    }
    std::size_t rows_asked = 0;
    const auto truth = [&](const std::vector<glm::vec3>& points) {
        std::vector<float> out;
        for (const auto& p : points) {
            const auto row = field(p);
            out.insert(out.end(), row.begin(), row.end());
        }
        rows_asked += points.size();
        return out;
    };
    GateSettings gate;
    gate.max_points = dense.evaluation_points.size() + 300;
    const GatedResult capped = simplify_with_gate(dense, q, uniform_points(20000, 34), gate, accept_all, truth);
    EXPECT_LE(capped.evaluation_points.size(), gate.max_points);
    EXPECT_EQ(capped.reference.size(), capped.evaluation_points.size() * 27);
    EXPECT_EQ(rows_asked, capped.evaluation_points.size() - dense.evaluation_points.size());
    EXPECT_GT(rows_asked, 0u);
    if (!capped.held) {
        EXPECT_EQ(capped.ended, "points");
    }
}
