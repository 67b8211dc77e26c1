// k-nearest connectivity against brute force, before and after removals.
#include <gtest/gtest.h>

#include <random>

#include "probeplace/knn.hpp"

using namespace probeplace;

namespace {
template <int K>
void check_against_brute_force(const KNearestConnectivity<K>& c, const std::vector<glm::dvec3>& probes,
                               const std::vector<std::uint8_t>& live, const std::vector<glm::dvec3>& points) {
    for (std::size_t e = 0; e < points.size(); ++e) {
        std::vector<std::pair<double, std::uint32_t>> all;
        for (std::uint32_t p = 0; p < probes.size(); ++p)
            if (live[p]) {
                const glm::dvec3 d = points[e] - probes[p];
                all.push_back({glm::dot(d, d), p});
            }
        std::sort(all.begin(), all.end());
        double inv_sum = 0;
        for (int j = 0; j < K; ++j) inv_sum += 1.0 / all[j].first;
        for (int j = 0; j < K; ++j) {
            ASSERT_EQ(c.influence_probes(e)[j], all[j].second) << "EP " << e << " slot " << j;
            EXPECT_NEAR(c.influence_weights(e)[j], (1.0 / all[j].first) / inv_sum, 1e-6);
        }
        const auto n = c.neighbours(e);
        ASSERT_EQ(n.size(), std::size_t(K + 1));
        EXPECT_EQ(n[K], all[K].second);
    }
}
}  // namespace

TEST(KNearest, AgreesWithBruteForceAfterRemovals) {
    std::mt19937 rng(4);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<glm::dvec3> probes(400), points(600);
    for (auto& p : probes) p = {u(rng), u(rng), u(rng)};
    for (auto& p : points) p = {u(rng), u(rng), u(rng)};
    KNearestConnectivity<4> c;
    c.build(probes.data(), probes.size());
    c.attach_points(points.data(), points.size());
    std::vector<std::uint8_t> live(probes.size(), 1);
    check_against_brute_force(c, probes, live, points);
    KNearestConnectivity<4>::Workspace ws;
    KNearestConnectivity<4>::Trial trial;
    for (int step = 0; step < 250; ++step) {
        const std::uint32_t v = static_cast<std::uint32_t>(rng() % probes.size());
        if (!live[v]) continue;
        ASSERT_TRUE(c.trial_removal(v, ws, trial));
        // The trial's new influences are what the commit then stores.
        std::vector<std::vector<std::uint32_t>> predicted;
        for (std::size_t i = 0; i < trial.affected_count(); ++i)
            predicted.emplace_back(trial.probes(i), trial.probes(i) + 4);
        c.commit(trial);
        live[v] = 0;
        for (std::size_t i = 0; i < trial.affected_count(); ++i)
            EXPECT_EQ(predicted[i], std::vector<std::uint32_t>(c.influence_probes(trial.point(i)), c.influence_probes(trial.point(i)) + 4));
    }
    check_against_brute_force(c, probes, live, points);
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
