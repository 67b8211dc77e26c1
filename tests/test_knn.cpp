// k-nearest connectivity against brute force, before and after removals.
#include <gtest/gtest.h>

#include <random>

#include "probeplace/knn.hpp"

using namespace probeplace;

namespace {
template <int K>
void check_against_brute_force(const KNearestConnectivity<K>& c, const std::vector<glm::dvec3>& probes,
                               const std::vector<std::uint8_t>& live, const std::vector<glm::dvec3>& points) {
    const int k = c.neighbour_count();
    for (std::size_t e = 0; e < points.size(); ++e) {
        std::vector<std::pair<double, std::uint32_t>> all;
        for (std::uint32_t p = 0; p < probes.size(); ++p)
            if (live[p]) {
                const glm::dvec3 d = points[e] - probes[p];
                all.push_back({glm::dot(d, d), p});
            }
        std::sort(all.begin(), all.end());
        double inv_sum = 0;
        for (int j = 0; j < k; ++j) inv_sum += 1.0 / all[j].first;
        for (int j = 0; j < k; ++j) {
            ASSERT_EQ(c.influence_probes(e)[j], all[j].second) << "EP " << e << " slot " << j;
            EXPECT_NEAR(c.influence_weights(e)[j], (1.0 / all[j].first) / inv_sum, 1e-6);
        }
        for (int j = k; j < K; ++j) {  // unused slots past a run-time k
            EXPECT_EQ(c.influence_probes(e)[j], kNone);
            EXPECT_EQ(c.influence_weights(e)[j], 0.0f);
        }
        const auto n = c.neighbours(e);
        ASSERT_EQ(n.size(), std::size_t(k + 1));
        EXPECT_EQ(n[k], all[k].second);
    }
}
}  // namespace

template <int K>
void agrees_with_brute_force_after_removals(int k) {
    std::mt19937 rng(4);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<glm::dvec3> probes(400), points(600);
    for (auto& p : probes) p = {u(rng), u(rng), u(rng)};
    for (auto& p : points) p = {u(rng), u(rng), u(rng)};
    KNearestConnectivity<K> c;
    if (k != K) c.set_neighbour_count(k);
    c.build(probes.data(), probes.size());
    c.attach_points(points.data(), points.size());
    std::vector<std::uint8_t> live(probes.size(), 1);
    check_against_brute_force(c, probes, live, points);
    typename KNearestConnectivity<K>::Workspace ws;
    typename KNearestConnectivity<K>::Trial trial;
    for (int step = 0; step < 250; ++step) {
        const std::uint32_t v = static_cast<std::uint32_t>(rng() % probes.size());
        if (!live[v]) continue;
        ASSERT_TRUE(c.trial_removal(v, ws, trial));
        // The trial's new influences are what the commit then stores.
        std::vector<std::vector<std::uint32_t>> predicted;
        for (std::size_t i = 0; i < trial.affected_count(); ++i)
            predicted.emplace_back(trial.probes(i), trial.probes(i) + K);
        c.commit(trial);
        live[v] = 0;
        for (std::size_t i = 0; i < trial.affected_count(); ++i)
            EXPECT_EQ(predicted[i], std::vector<std::uint32_t>(c.influence_probes(trial.point(i)), c.influence_probes(trial.point(i)) + K));
    }
    check_against_brute_force(c, probes, live, points);
}

TEST(KNearest, AgreesWithBruteForceAfterRemovals) { agrees_with_brute_force_after_removals<4>(4); }
TEST(KNearest, RunTimeNeighbourCountAgreesWithBruteForceAfterRemovals) {
    agrees_with_brute_force_after_removals<8>(3);
    agrees_with_brute_force_after_removals<8>(5);
}

TEST(KNearest, NeighbourCountOutsideItsBoundIsRejected) {
    KNearestConnectivity<8> c;
    EXPECT_THROW(c.set_neighbour_count(0), InputError);
    EXPECT_THROW(c.set_neighbour_count(9), InputError);
    c.set_neighbour_count(8);
    std::vector<glm::dvec3> probes = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    c.build(probes.data(), probes.size());
    EXPECT_THROW(c.set_neighbour_count(2), Error);  // after build()
}

/// KNearestConnectivity<8> with k set at run time against KNearestConnectivity<k>: the same
/// interpolation bit for bit, and the same simplification (order and errors, exactly).
template <int k>
void run_time_k_matches_compile_time_k() {
    std::mt19937 rng(17 + k);
    std::uniform_real_distribution<float> u(0, 1);
    std::vector<glm::vec3> probes(150), points(700);
    for (auto& p : probes) p = {u(rng), u(rng), u(rng)};
    for (auto& p : points) p = {u(rng), u(rng), u(rng)};
    std::vector<SH2::Coefficients> coefficients(probes.size());
    for (std::size_t i = 0; i < probes.size(); ++i)
        for (int c = 0; c < SH2::kCount; ++c)
            coefficients[i][c] = glm::vec3(1.0f + std::sin(3.0f * probes[i].x + c), 1.0f + std::cos(4.0f * probes[i].y),
                                           1.0f + 0.5f * std::sin(5.0f * probes[i].z - c)) * (c == 0 ? 2.0f : 0.4f);
    KNearestConnectivity<k> fixed;
    KNearestConnectivity<8> chosen;
    chosen.set_neighbour_count(k);
    fixed.build(probes.data(), probes.size());
    chosen.build(probes.data(), probes.size());
    fixed.attach_points(points.data(), points.size());
    chosen.attach_points(points.data(), points.size());
    for (std::size_t e = 0; e < points.size(); ++e)
        for (int j = 0; j < k; ++j) {
            ASSERT_EQ(fixed.influence_probes(e)[j], chosen.influence_probes(e)[j]);
            ASSERT_EQ(fixed.influence_weights(e)[j], chosen.influence_weights(e)[j]);
        }
    const auto ref = interpolate_points<SH2>(fixed, coefficients.data());
    EXPECT_EQ(ref, interpolate_points<SH2>(chosen, coefficients.data()));
    MetricSettings ms;
    ms.directions = 16;
    Metric<SH2> metric(ms);
    metric.set_reference(ref.data(), ref.size());
    SimplifySettings ss;
    ss.target_fraction = 0.2;
    ss.tolerance_percent = -1;
    ss.threads = 2;
    const RemovalRecord a = Simplifier<SH2, KNearestConnectivity<k>>(fixed, coefficients.data(), metric).run(ss);
    const RemovalRecord b = Simplifier<SH2, KNearestConnectivity<8>>(chosen, coefficients.data(), metric).run(ss);
    ASSERT_GT(a.order.size(), 100u);
    EXPECT_EQ(a.order, b.order);
    EXPECT_EQ(a.error_after, b.error_after);
    EXPECT_EQ(a.stop, b.stop);
}

TEST(KNearest, RunTimeNeighbourCountMatchesCompileTimeK) {
    run_time_k_matches_compile_time_k<1>();
    run_time_k_matches_compile_time_k<3>();
    run_time_k_matches_compile_time_k<4>();
}

TEST(KNearest, PointAtAProbeTakesThatProbe) {
    std::vector<glm::dvec3> probes = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
    KNearestConnectivity<3> c;
    c.build(probes.data(), probes.size());
    c.attach_points(&probes[1], 1);
    EXPECT_EQ(c.influence_probes(0)[0], 1u);
    EXPECT_EQ(c.influence_weights(0)[0], 1.0f);
    EXPECT_EQ(c.influence_weights(0)[1], 0.0f);
}
