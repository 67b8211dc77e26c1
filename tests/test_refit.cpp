// The least-squares refit (refit.hpp) and the squared metric, against closed forms: a field
// that linear interpolation reproduces exactly is recovered from perturbed probes, untouched
// probes keep their values bit for bit, refit probes stay non-negative in directions the refit
// never checked, the search's kept set is a prefix of the greedy record whose error (recomputed
// from scratch) holds the tolerance, and L2 of equal sample errors equals L1.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "probeplace/refit.hpp"

using namespace probeplace;

namespace {

/// A 5x5x5 grid of SH2 probes whose coefficients are affine in position (with a positive DC
/// term, so irradiance is positive), and 2,000 EPs inside: Delaunay interpolation of an affine
/// field is exact, so the reference is that field at the EPs.
ProbeSet affine_set(float perturbation, std::uint32_t seed = 5, float curvature = 0.0f) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0, 1);
    ProbeSet s;
    s.encoding = "sh2";
    // `curvature` adds a term that linear interpolation cannot reproduce.
    const auto field = [curvature](const glm::vec3& x, int k, int ch) {
        return k == 0 ? 2.0f + 0.5f * x.x + 0.3f * x.y - 0.2f * x.z + 0.1f * float(ch) +
                            curvature * std::sin(4.0f * x.x) * std::cos(3.0f * x.z)
                      : 0.05f * (x.x - x.z) * float(k);
    };
    for (int i = 0; i < 5; ++i)
        for (int j = 0; j < 5; ++j)
            for (int k = 0; k < 5; ++k) s.positions.push_back({i / 4.0f, j / 4.0f, k / 4.0f});
    std::normal_distribution<float> noise(0.0f, perturbation);
    for (const auto& x : s.positions)
        for (int k = 0; k < 4; ++k)
            for (int ch = 0; ch < 3; ++ch) s.coefficients.push_back(field(x, k, ch) + (k == 0 ? noise(rng) : 0.0f));
    for (int e = 0; e < 2000; ++e) {
        const glm::vec3 x{0.01f + 0.98f * u(rng), 0.01f + 0.98f * u(rng), 0.01f + 0.98f * u(rng)};
        s.evaluation_points.push_back(x);
        for (int k = 0; k < 4; ++k)
            for (int ch = 0; ch < 3; ++ch) s.reference.push_back(field(x, k, ch));
    }
    return s;
}

SimplifyRequest fixed_count(std::size_t count) {
    SimplifyRequest q;
    q.settings.target_count = count;
    q.settings.tolerance_percent = -1.0;
    return q;
}

}  // namespace

TEST(SquaredMetric, EqualSampleErrorsGiveTheL1FigureAndTheRootMeanSquareOtherwise) {
    MetricSettings ms;
    ms.directions = 0;  // one sample per EP: the sphere mean
    // A grey reference of DC 1 at every EP; candidates scale it.
    std::vector<SH2::Coefficients> reference(4), candidate(4);
    for (auto& c : reference) c[0] = glm::vec3(1.0f);
    Metric<SH2> l1(ms);
    SquaredMetric<SH2> l2(ms);
    l1.set_reference(reference.data(), reference.size());
    l2.set_reference(reference.data(), reference.size());
    // Every EP 10% too bright: L1 = L2 = 10%.
    for (auto& c : candidate) c[0] = glm::vec3(1.1f);
    double s1 = 0, s2 = 0;
    for (std::size_t i = 0; i < 4; ++i) s1 += l1.point_error(i, candidate[i]), s2 += l2.point_error(i, candidate[i]);
    EXPECT_NEAR(l1.to_percent(s1), 10.0, 1e-4);
    EXPECT_NEAR(l2.to_percent(s2), 10.0, 1e-4);
    // One EP 40% off, three exact: L1 = 10%, L2 = sqrt(0.4^2 / 4) = 20%.
    for (auto& c : candidate) c[0] = glm::vec3(1.0f);
    candidate[2][0] = glm::vec3(1.4f);
    s1 = s2 = 0;
    for (std::size_t i = 0; i < 4; ++i) s1 += l1.point_error(i, candidate[i]), s2 += l2.point_error(i, candidate[i]);
    EXPECT_NEAR(l1.to_percent(s1), 10.0, 1e-4);
    EXPECT_NEAR(l2.to_percent(s2), 20.0, 1e-4);
    EXPECT_THROW(parse_metric_norm("l3", "--metric"), InputError);
    EXPECT_EQ(parse_metric_norm("l2"), MetricNorm::l2);
}

TEST(SquaredMetric, SelectsTheRemovalsWhenAsked) {
    ProbeSet s = affine_set(0.05f);
    SimplifyRequest q = fixed_count(60);
    const SimplifyResult a = simplify_probe_set(s, q);
    q.norm = MetricNorm::l2;
    const SimplifyResult b = simplify_probe_set(s, q);
    EXPECT_EQ(a.kept_ids.size(), 60u);
    EXPECT_EQ(b.kept_ids.size(), 60u);
    // The squared metric recomputed from scratch for b's kept set.
    SquaredMetric<SH2> m(q.metric);
    const auto reference = coefficient_rows<SH2>(s.reference);
    m.set_reference(reference.data(), reference.size());
    const auto values = interpolate_subset<SH2, DelaunayConnectivity>(s.positions, b.kept_ids, coefficient_rows<SH2>(s.coefficients),
                                                                      s.evaluation_points, b.lattice, 0);
    double sum = 0;
    for (std::size_t i = 0; i < values.size(); ++i) sum += m.point_error(i, values[i]);
    EXPECT_NEAR(m.to_percent(sum), b.error_percent, 1e-6 * std::max(1.0, b.error_percent));
    EXPECT_NE(a.record.order, b.record.order);  // a different metric, a different order
}

TEST(Refit, RecoversAnAffineFieldFromPerturbedProbes) {
    const ProbeSet s = affine_set(0.2f);
    SimplifyRequest q = fixed_count(40);
    RefitSettings rs;
    rs.default_regulariser = 1e-6;
    rs.reweighting_iterations = 0;
    const RefitResult r = simplify_and_refit(s, q, rs);
    ASSERT_EQ(r.result.kept_ids.size(), 40u);
    EXPECT_GT(r.refit.training_before, 0.3);  // the perturbed probes the removals kept
    EXPECT_LT(r.refit.training_after, 0.05);  // the field, recovered
    // Each refit DC term equals the affine field at the probe (the closed form).
    for (std::size_t i = 0; i < r.result.kept.positions.size(); ++i) {
        const glm::vec3 x = r.result.kept.positions[i];
        const float expected = 2.0f + 0.5f * x.x + 0.3f * x.y - 0.2f * x.z;
        EXPECT_NEAR(r.result.kept.coefficients[i * 12], expected, 0.01f) << "probe " << r.result.kept_ids[i];
    }
}

TEST(Refit, ProbesNoEpTouchesKeepTheirBakedValues) {
    ProbeSet s = affine_set(0.2f);
    // EPs only in the lower half (y < 0.4): the top layer's probes never meet one.
    ProbeSet low = s;
    low.evaluation_points.clear();
    low.reference.clear();
    for (std::size_t e = 0; e < s.evaluation_points.size(); ++e)
        if (s.evaluation_points[e].y < 0.4f) {
            low.evaluation_points.push_back(s.evaluation_points[e]);
            low.reference.insert(low.reference.end(), s.reference.begin() + std::ptrdiff_t(e * 12),
                                 s.reference.begin() + std::ptrdiff_t((e + 1) * 12));
        }
    const RefitResult r = simplify_and_refit(low, fixed_count(100), RefitSettings{});
    EXPECT_GT(r.refit.untouched, 0u);
    std::size_t same = 0, top = 0;
    for (std::size_t i = 0; i < r.result.kept_ids.size(); ++i) {
        const std::uint32_t p = r.result.kept_ids[i];
        if (s.positions[p].y < 0.9f) continue;  // y = 1: the top layer
        ++top;
        bool equal = true;
        for (int c = 0; c < 12; ++c) equal = equal && r.result.kept.coefficients[i * 12 + c] == s.coefficients[p * 12 + c];
        same += equal;
    }
    EXPECT_GT(top, 0u);
    EXPECT_EQ(same, top);
}

TEST(Refit, RefitProbesStayNonNegativeInDirectionsItNeverChecked) {
    // A field with strong linear SH terms next to a dark corner: an unconstrained fit rings.
    ProbeSet s = affine_set(0.0f);
    for (std::size_t e = 0; e < s.evaluation_points.size(); ++e)
        if (s.evaluation_points[e].x < 0.3f)
            for (int c = 0; c < 3; ++c) s.reference[e * 12 + c] = 0.02f, s.reference[e * 12 + 3 + c] = 0.05f;
    RefitSettings rs;
    rs.reweighting_iterations = 0;
    rs.default_regulariser = 1e-6;
    const RefitResult r = simplify_and_refit(s, fixed_count(50), rs);
    std::mt19937 rng(11);
    std::normal_distribution<double> g(0, 1);
    const auto rows = coefficient_rows<SH2>(r.result.kept.coefficients);
    const auto baked = coefficient_rows<SH2>(s.coefficients);
    for (std::size_t i = 0; i < rows.size(); ++i) {
        float baked_least = 0.0f;
        for (int t = 0; t < 2000; ++t) {
            glm::dvec3 w(g(rng), g(rng), g(rng));
            w /= glm::length(w);
            const glm::vec3 b = irradiance<SH2>(baked[r.result.kept_ids[i]], w);
            baked_least = std::min({baked_least, b.x, b.y, b.z});
        }
        for (int t = 0; t < 2000; ++t) {
            glm::dvec3 w(g(rng), g(rng), g(rng));
            w /= glm::length(w);
            const glm::vec3 v = irradiance<SH2>(rows[i], w);
            // Between the checked directions irradiance (a degree-2 polynomial on the sphere)
            // can dip a little below what the 288 directions saw.
            EXPECT_GE(std::min({v.x, v.y, v.z}), baked_least - 0.02f) << "probe " << i;
        }
    }
}

TEST(Refit, TheSearchKeepsFewerProbesWithinTheToleranceAsAPrefixOfTheRecord) {
    const ProbeSet s = affine_set(0.1f, 5, 0.4f);
    SimplifyRequest q;
    q.settings.tolerance_percent = 2.0;
    const SimplifyResult greedy = simplify_probe_set(s, q);
    const RefitResult r = simplify_and_refit(s, q);
    EXPECT_EQ(r.refit.greedy_count, greedy.kept_ids.size());
    EXPECT_LE(r.refit.refit_count, r.refit.greedy_count);
    EXPECT_LT(r.refit.refit_count, r.refit.greedy_count);  // the perturbed probes leave room
    EXPECT_LE(r.result.error_percent, 2.0);
    // The kept set is the greedy record's prefix.
    const std::size_t removals = s.positions.size() - r.refit.refit_count;
    ASSERT_EQ(r.result.record.order.size(), removals);
    for (std::size_t i = 0; i < std::min(removals, greedy.record.order.size()); ++i)
        EXPECT_EQ(r.result.record.order[i], greedy.record.order[i]);
    // Its error from scratch, with the written coefficients.
    Metric<SH2> m(q.metric);
    const auto reference = coefficient_rows<SH2>(s.reference);
    m.set_reference(reference.data(), reference.size());
    auto all = coefficient_rows<SH2>(s.coefficients);
    const auto written = coefficient_rows<SH2>(r.result.kept.coefficients);
    for (std::size_t i = 0; i < r.result.kept_ids.size(); ++i) all[r.result.kept_ids[i]] = written[i];
    const auto values = interpolate_subset<SH2, DelaunayConnectivity>(s.positions, r.result.kept_ids, all, s.evaluation_points,
                                                                      r.result.lattice, 0);
    double sum = 0;
    for (std::size_t i = 0; i < values.size(); ++i) sum += m.point_error(i, values[i]);
    EXPECT_NEAR(m.to_percent(sum), r.result.error_percent, 1e-6);
    EXPECT_NEAR(r.refit.training_after, r.result.error_percent, 1e-12);
}

TEST(Refit, RefusesTheExhaustiveStrategy) {
    SimplifyRequest q = fixed_count(40);
    q.strategy = Strategy::exhaustive;
    EXPECT_THROW(simplify_and_refit(affine_set(0.1f), q), InputError);
}

TEST(Refit, TheSameBitsForAnyThreadCount) {
    const ProbeSet s = affine_set(0.1f, 5, 0.4f);
    SimplifyRequest q;
    q.settings.tolerance_percent = 2.0;
    const RefitResult one = simplify_and_refit(s, q);
    q.settings.threads = 3;
    const RefitResult three = simplify_and_refit(s, q);
    EXPECT_EQ(one.result.kept_ids, three.result.kept_ids);
    EXPECT_EQ(one.result.kept.coefficients, three.result.kept.coefficients);
    EXPECT_EQ(one.refit.regulariser, three.refit.regulariser);
}

// Swap refinement: the count stays, the training error (baked, recomputed here from scratch)
// does not rise, every accepted swap takes out a kept probe and puts in a removed one, pinned
// probes stay, and the result is the same for any thread count.
TEST(Refit, SwapsKeepTheCountLowerTheErrorAndLeavePinnedProbes) {
    ProbeSet s = affine_set(0.1f, 5, 0.4f);
    s.pinned = {0, 62};
    SimplifyRequest q = fixed_count(30);
    RefitSettings rs;
    rs.swap_trials = 300;
    const RefitResult r = simplify_and_refit(s, q, rs);
    const SimplifyResult greedy = simplify_probe_set(s, q);
    ASSERT_EQ(r.result.kept_ids.size(), 30u);
    const SwapReport& w = r.refit.swaps;
    EXPECT_GT(w.trials, 0u);
    EXPECT_LE(w.trials, 300u);
    EXPECT_LE(w.error_after, w.error_before);
    EXPECT_NEAR(w.error_before, greedy.error_percent, 1e-9);
    // The swapped set, measured from scratch with baked coefficients.
    std::vector<std::uint32_t> kept = greedy.kept_ids;
    for (const auto& [out, in] : w.swaps) {
        auto it = std::find(kept.begin(), kept.end(), out);
        ASSERT_NE(it, kept.end()) << out;
        ASSERT_EQ(std::find(kept.begin(), kept.end(), in), kept.end()) << in;
        *it = in;
        EXPECT_NE(out, 0u);
        EXPECT_NE(out, 62u);
    }
    std::sort(kept.begin(), kept.end());
    EXPECT_EQ(kept, r.result.kept_ids);
    Metric<SH2> m(q.metric);
    const auto reference = coefficient_rows<SH2>(s.reference);
    m.set_reference(reference.data(), reference.size());
    const auto values = interpolate_subset<SH2, DelaunayConnectivity>(s.positions, kept, coefficient_rows<SH2>(s.coefficients),
                                                                      s.evaluation_points, r.result.lattice, 0);
    double sum = 0;
    for (std::size_t i = 0; i < values.size(); ++i) sum += m.point_error(i, values[i]);
    EXPECT_NEAR(m.to_percent(sum), w.error_after, 1e-6);
    for (const std::uint32_t p : {0u, 62u}) EXPECT_TRUE(std::binary_search(kept.begin(), kept.end(), p));
    q.settings.threads = 3;
    const RefitResult again = simplify_and_refit(s, q, rs);
    EXPECT_EQ(again.result.kept_ids, r.result.kept_ids);
    EXPECT_EQ(again.result.kept.coefficients, r.result.kept.coefficients);
}
