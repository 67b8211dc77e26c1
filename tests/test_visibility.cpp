// Visibility-aware interpolation against independent oracles: the octahedral map against its
// inverse and its folds, the Chebyshev weight against its closed form, baked moments against
// brute-force ray casts over the triangles (Moller-Trumbore), the visibility-weighted Delaunay
// connectivity after removals against a fresh build over the kept probes, and the engine
// runtime against the library.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "brute_force.hpp"
#include "probeplace/bake.hpp"
#include "probeplace/core.hpp"
#include "probeplace/runtime.hpp"
#include "probeplace/scene/builtin.hpp"
#include "probeplace/simplify_probe_set.hpp"

using namespace probeplace;

namespace {

glm::dvec3 random_direction(std::mt19937& random) {
    std::normal_distribution<double> n(0.0, 1.0);
    return glm::normalize(glm::dvec3(n(random), n(random), n(random)));
}

/// First-hit distance from o along d over every triangle of s (brute force), or inf.
double cast(const Scene& s, const glm::dvec3& o, const glm::dvec3& d) { return test::first_hit(s, o, d).t; }

}  // namespace

TEST(Visibility, OctahedralMapRoundTripsAndItsFoldsJoinNeighbours) {
    std::mt19937 random(1);
    for (int n = 0; n < 20000; ++n) {
        const glm::dvec3 d = random_direction(random);
        const glm::dvec2 uv = octahedral_uv(d);
        ASSERT_GE(uv.x, 0.0);
        ASSERT_LE(uv.x, 1.0);
        ASSERT_LT(glm::length(octahedral_direction(uv) - d), 1e-12) << n;
    }
    // Stepping off the map's edge or corner lands on a texel whose direction is next to the
    // edge texel's (the fold), not across the sphere.
    const int n = kVisibilityTexels;
    const double texel = std::acos(-1.0) / n;  // about a texel's angular width, generously
    for (int k = 0; k < n; ++k) {
        const std::pair<int, int> off[4] = {{-1, k}, {n, k}, {k, -1}, {k, n}};
        const std::pair<int, int> on[4] = {{0, k}, {n - 1, k}, {k, 0}, {k, n - 1}};
        for (int e = 0; e < 4; ++e) {
            const int t = detail::wrapped_texel(off[e].first, off[e].second);
            const glm::dvec3 a = texel_direction(t % n, t / n), b = texel_direction(on[e].first, on[e].second);
            EXPECT_LT(std::acos(std::min(1.0, glm::dot(a, b))), 1.5 * texel) << e << " " << k;
        }
    }
    EXPECT_EQ(detail::wrapped_texel(-1, -1), (n - 1) * n + (n - 1));
}

TEST(Visibility, ChebyshevWeightFollowsItsClosedForm) {
    std::vector<float> m(kVisibilityFloats);
    for (std::size_t t = 0; t < kVisibilityFloats / 2; ++t) {
        m[2 * t] = 2.0f;
        m[2 * t + 1] = 4.0f + 0.25f;  // mean 2, variance 0.25
    }
    const glm::dvec3 p(0.0);
    EXPECT_EQ(chebyshev_visibility(m.data(), p, {1.9, 0, 0}), 1.0);  // nearer than the mean
    // At distance 3: s = 0.25 / (0.25 + 1) = 0.2, cubed 0.008.
    EXPECT_NEAR(chebyshev_visibility(m.data(), p, {0, 0, 3}), 0.008, 1e-6);
    // Far past it: the floor.
    EXPECT_EQ(chebyshev_visibility(m.data(), p, {0, -40, 0}), kMinVisibility);
    // Two probes with weights 1/2 each, one that sees the point and one that does not.
    std::vector<float> both = m;
    both.insert(both.end(), m.begin(), m.end());
    const glm::vec3 positions[2] = {{0, 0, 0}, {10, 0, 0}};
    const std::uint32_t ids[2] = {0, 1};
    float w[2] = {0.5f, 0.5f};
    weight_by_visibility(positions, both.data(), ids, w, 2, glm::dvec3(1.5, 0, 0));  // 1.5 from 0, 8.5 from 1
    EXPECT_NEAR(w[0], 1.0 / (1.0 + kMinVisibility), 1e-6);
    EXPECT_NEAR(w[1], kMinVisibility / (1.0 + kMinVisibility), 1e-6);
}

TEST(Visibility, BakedMomentsAreTheDistancesToTheWallsAndTheWallHidesTheOtherRoom) {
    const Scene s = builtin_scene("two-rooms");
    const EmbreeDevice device;
    const EmbreeScene embree(device, s);
    const PathTracer tracer(s, embree);
    const std::vector<glm::vec3> probes = {{-1.0f, 1.5f, -1.5f}, {1.0f, 1.5f, -1.5f}};
    const double max_distance = 20.0;
    const auto v = bake_visibility(tracer, probes, 4096, max_distance, 3, 2);
    ASSERT_EQ(v.size(), 2 * kVisibilityFloats);
    EXPECT_EQ(bake_visibility(tracer, probes, 4096, max_distance, 3, 1), v);  // any thread count
    // Each texel's mean lies within the exact first-hit distances over a 20 degree cone around its
    // direction (the lobe's reach), by brute force.
    std::mt19937 random(2);
    for (int j = 0; j < kVisibilityTexels; ++j)
        for (int i = 0; i < kVisibilityTexels; ++i) {
            const glm::dvec3 c = texel_direction(i, j);
            double lo = INFINITY, hi = 0.0;
            for (int k = 0; k < 400; ++k) {
                glm::dvec3 d = random_direction(random);
                d = glm::normalize(c + 0.36 * (d - glm::dot(d, c) * c) * (k / 400.0));  // up to ~20 degrees
                const double t = std::min(cast(s, glm::dvec3(probes[0]), d), max_distance);
                lo = std::min(lo, t);
                hi = std::max(hi, t);
            }
            const float mean = v[2 * (j * kVisibilityTexels + i)];
            EXPECT_GE(mean, lo * 0.97) << i << "," << j;
            EXPECT_LE(mean, hi * 1.03) << i << "," << j;
        }
    // The lit room's probe sees a point of its own room and not one behind the dividing wall
    // (|x| < 0.05 at z = -1.5, away from the doorway at |z| < 0.5).
    EXPECT_EQ(chebyshev_visibility(v.data(), glm::dvec3(probes[0]), {-2.0, 1.2, -1.0}), 1.0);
    EXPECT_LT(chebyshev_visibility(v.data(), glm::dvec3(probes[0]), {1.0, 1.5, -1.5}), 0.01);
    EXPECT_LT(chebyshev_visibility(v.data() + kVisibilityFloats, glm::dvec3(probes[1]), {-1.0, 1.5, -1.5}), 0.01);
    EXPECT_THROW(bake_visibility(tracer, probes, 8, max_distance, 3), InputError);
}

namespace {
/// A synthetic dense set with random visibility data: 6 x 5 x 6 probes, 600 EPs.
struct VisibleSet {
    ProbeSet dense;
    VisibleSet() {
        std::mt19937 random(4);
        std::uniform_real_distribution<float> u(0.0f, 1.0f);
        for (int i = 0; i < 6; ++i)
            for (int j = 0; j < 5; ++j)
                for (int k = 0; k < 6; ++k) {
                    const glm::vec3 p(0.2f * i + 0.03f * u(random), 0.2f * j + 0.03f * u(random), 0.2f * k + 0.03f * u(random));
                    dense.positions.push_back(p);
                    const auto c = synthetic_room<SH3>(glm::dvec3(p));
                    for (const auto& rgb : c) dense.coefficients.insert(dense.coefficients.end(), {rgb.x, rgb.y, rgb.z});
                    for (std::size_t t = 0; t < kVisibilityFloats / 2; ++t) {
                        const float mean = 0.1f + 0.5f * u(random);
                        dense.visibility.insert(dense.visibility.end(), {mean, mean * mean * (1.0f + 0.1f * u(random))});
                    }
                }
        for (int e = 0; e < 600; ++e) dense.evaluation_points.emplace_back(u(random), 0.8f * u(random), u(random));
    }
};
}  // namespace

TEST(Visibility, WeightedConnectivityMatchesTheWeightingOfAFreshBuildAfterRemovals) {
    const VisibleSet v;
    // Fresh: barycentric weights reweighted from scratch.
    VisibleDelaunayConnectivity c;
    ConnectivityBuilder<VisibleDelaunayConnectivity> builder{&v.dense.positions, &v.dense.evaluation_points, 0.0, 0,
                                                             &v.dense.visibility};
    std::vector<std::uint32_t> all(v.dense.positions.size());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    builder(all, c);
    DelaunayConnectivity plain;
    ConnectivityBuilder<DelaunayConnectivity>{&v.dense.positions, &v.dense.evaluation_points, 0.0, 0}(all, plain);
    std::size_t changed = 0;
    for (std::size_t e = 0; e < c.point_count(); ++e) {
        float w[4];
        std::copy(plain.influence_weights(e), plain.influence_weights(e) + 4, w);
        weight_by_visibility(v.dense.positions.data(), v.dense.visibility.data(), plain.influence_probes(e), w, 4,
                             glm::dvec3(v.dense.evaluation_points[e]));
        for (int k = 0; k < 4; ++k) {
            ASSERT_EQ(c.influence_probes(e)[k], plain.influence_probes(e)[k]);
            ASSERT_NEAR(c.influence_weights(e)[k], w[k], 1e-6f) << e;
            changed += std::fabs(w[k] - plain.influence_weights(e)[k]) > 1e-3f;
        }
    }
    EXPECT_GT(changed, 100u);  // the random visibility does reweight
    // Simplify with it to 40%: the kept set's weights (after a run of trials and commits) equal a
    // fresh build over the kept probes, and the result's error is recomputed from that build.
    SimplifyRequest q;
    q.connectivity.visibility = true;
    q.settings.tolerance_percent = -1.0;
    q.settings.target_fraction = 0.4;
    q.spatial_order = false;
    const SimplifyResult r = simplify_probe_set(v.dense, q);
    ASSERT_EQ(r.kept.visibility.size(), r.kept.positions.size() * kVisibilityFloats);
    const auto probes = coefficient_rows<SH3>(v.dense.coefficients);
    const auto weighted = interpolate_subset<SH3, VisibleDelaunayConnectivity>(v.dense.positions, r.kept_ids, probes,
                                                                               v.dense.evaluation_points, r.lattice, 0,
                                                                               &v.dense.visibility);
    const auto reference = interpolate_subset<SH3, VisibleDelaunayConnectivity>(v.dense.positions, all, probes,
                                                                                v.dense.evaluation_points, r.lattice, 0,
                                                                                &v.dense.visibility);
    Metric<SH3> m(q.metric);
    m.set_reference(reference.data(), reference.size());
    double sum = 0.0;
    for (std::size_t e = 0; e < weighted.size(); ++e) sum += m.point_error(e, weighted[e]);
    EXPECT_NEAR(m.to_percent(sum), r.error_percent, 1e-6);
    EXPECT_NEAR(r.record.error_after.back(), r.error_percent, 1e-3);  // the simplifier's running error agrees
    // Without visibility data the weighted connectivity is refused, naming the field.
    ProbeSet bare = v.dense;
    bare.visibility.clear();
    try {
        simplify_probe_set(bare, q);
        FAIL() << "no error";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("/visibility"), std::string::npos) << e.what();
    }
    q.connectivity.neighbours = 4;
    EXPECT_THROW(simplify_probe_set(v.dense, q), InputError);
}

TEST(Visibility, EngineRuntimeWeightsLikeTheLibrary) {
    const VisibleSet v;
    VisibleDelaunayConnectivity c;
    std::vector<std::uint32_t> all(v.dense.positions.size());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    ConnectivityBuilder<VisibleDelaunayConnectivity>{&v.dense.positions, &v.dense.evaluation_points, 0.0, 0,
                                                     &v.dense.visibility}(all, c);
    runtime::ProbeVolume volume(v.dense.positions, c.tetrahedra(), v.dense.coefficients, v.dense.row());
    EXPECT_FALSE(volume.has_visibility());
    volume.set_visibility(v.dense.visibility);
    EXPECT_THROW(volume.set_visibility(std::vector<float>(7)), std::invalid_argument);
    std::uint32_t hint = runtime::kNoTet;
    for (std::size_t e = 0; e < v.dense.evaluation_points.size(); ++e) {
        const runtime::Weights w = volume.visible_weights(v.dense.evaluation_points[e], hint);
        for (int k = 0; k < 4; ++k)
            for (int j = 0; j < 4; ++j) {
                if (w.probes[k] != c.influence_probes(e)[j] || w.weights[k] == 0.0f) continue;
                ASSERT_NEAR(w.weights[k], c.influence_weights(e)[j], 2e-5f) << e;
            }
    }
}
