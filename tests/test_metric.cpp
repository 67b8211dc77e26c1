// The metric against hand-computed values, and the three defects of the published prototype.
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "probeplace/core.hpp"

using namespace probeplace;

namespace {

/// SH2 coefficients whose radiance is the constant rgb in every direction.
SH2::Coefficients constant(const glm::vec3& rgb) {
    SH2::Coefficients c{};
    c[0] = rgb / 0.28209479177387814347f;
    return c;
}

double error_of(const MetricSettings& s, const SH2::Coefficients& reference, const SH2::Coefficients& candidate) {
    Metric<SH2> m(s);
    m.set_reference(&reference, 1);
    return m.to_percent(m.point_error(0, candidate));
}

MetricSettings radiance_settings(MetricWeights w) {
    MetricSettings s;
    s.weights = w;
    s.quantity = Quantity::radiance;
    return s;
}

}  // namespace

TEST(Metric, YCoCgRoundTrip) {
    const glm::vec3 rgb(0.3f, 0.7f, 0.11f);
    const glm::vec3 y = rgb_to_ycocg(rgb);
    EXPECT_NEAR(y.x, 0.3f / 4 + 0.7f / 2 + 0.11f / 4, 1e-7);
    EXPECT_NEAR(y.y, 0.3f / 2 - 0.11f / 2, 1e-7);
    EXPECT_NEAR(y.z, -0.3f / 4 + 0.7f / 2 - 0.11f / 4, 1e-7);
    const glm::vec3 back = ycocg_to_rgb(y);
    EXPECT_NEAR(back.x, rgb.x, 1e-6);
    EXPECT_NEAR(back.y, rgb.y, 1e-6);
    EXPECT_NEAR(back.z, rgb.z, 1e-6);
}

TEST(Metric, HandComputedPresets) {
    // Reference white (1,1,1): Y = 1, Co = Cg = 0. Candidate (1.2, 1, 0.8): Y = 1, Co = 0.2, Cg = 0.
    const auto ref = constant({1, 1, 1});
    const auto tinted = constant({1.2f, 1.0f, 0.8f});
    EXPECT_NEAR(error_of(radiance_settings(MetricWeights::luminance_preset()), ref, tinted), 0.0, 1e-4);
    // chrominance: (0.1*0 + 0.45*0.2 + 0.45*0) / (1.0 * 1) = 0.09 -> 9%
    EXPECT_NEAR(error_of(radiance_settings(MetricWeights::chrominance_preset()), ref, tinted), 9.0, 1e-3);
    // custom (1,1,1): 0.2 / 3 -> 6.667%
    EXPECT_NEAR(error_of(radiance_settings({1, 1, 1}), ref, tinted), 100.0 * 0.2 / 3.0, 1e-3);
    // Candidate (2,2,2): dY = 1. luminance: 100%; chrominance: 0.1 * 1 / 1 -> 10%.
    const auto bright = constant({2, 2, 2});
    EXPECT_NEAR(error_of(radiance_settings(MetricWeights::luminance_preset()), ref, bright), 100.0, 1e-3);
    EXPECT_NEAR(error_of(radiance_settings(MetricWeights::chrominance_preset()), ref, bright), 10.0, 1e-3);
    // Irradiance of a constant L is pi L: relative errors are unchanged.
    MetricSettings irr;
    irr.weights = MetricWeights::chrominance_preset();
    EXPECT_NEAR(error_of(irr, ref, tinted), 9.0, 1e-3);
}

TEST(Metric, RegressionWeightsDoNotCancel) {
    // The prototype's weights cancelled in its ratio, so every preset ranked candidates alike.
    const auto ref = constant({1, 1, 1});
    const auto chroma_change = constant({1.2f, 1.0f, 0.8f});   // dCo = 0.2, dY = 0
    const auto luma_change = constant({1.05f, 1.05f, 1.05f});  // dY = 0.05, no chroma change
    const auto lum = radiance_settings(MetricWeights::luminance_preset());
    const auto chr = radiance_settings(MetricWeights::chrominance_preset());
    EXPECT_NE(error_of(lum, ref, chroma_change), error_of(chr, ref, chroma_change));
    // luminance prefers the chroma change; chrominance prefers the luminance change
    EXPECT_LT(error_of(lum, ref, chroma_change), error_of(lum, ref, luma_change));
    EXPECT_GT(error_of(chr, ref, chroma_change), error_of(chr, ref, luma_change));
}

TEST(Metric, RegressionChrominanceDividedOnce) {
    // Weights (0, 1, 0): e = |dCo| / max(Y, eps) exactly (the prototype divided by 3 twice).
    EXPECT_NEAR(error_of(radiance_settings({0, 1, 0}), constant({1, 1, 1}), constant({1.2f, 1.0f, 0.8f})), 20.0, 1e-3);
}

TEST(Metric, RegressionDirectionalModeSeesHigherBands) {
    // Same DC term, different L1 / L2 terms: averaging (or an octahedral direction set, on which
    // x, y, z and xy all cancel or vanish) sees nothing; directional samples must.
    SH3::Coefficients ref{}, l1{}, l2{};
    ref[0] = l1[0] = l2[0] = glm::vec3(2.0f);
    l1[3] = glm::vec3(0.5f);  // x
    l2[4] = glm::vec3(0.5f);  // xy: zero on all six axis directions
    for (const auto& cand : {l1, l2}) {
        MetricSettings directional;
        directional.quantity = Quantity::radiance;
        Metric<SH3> m(directional);
        m.set_reference(&ref, 1);
        EXPECT_GT(m.to_percent(m.point_error(0, cand)), 1.0);
        MetricSettings average = directional;
        average.directions = 0;
        Metric<SH3> a(average);
        a.set_reference(&ref, 1);
        EXPECT_NEAR(a.to_percent(a.point_error(0, cand)), 0.0, 1e-5);
        // The octahedral set of the prototype: +-x, +-y, +-z, averaged.
        double octahedral = 0;
        const glm::dvec3 axes[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
        for (const auto& d : axes) octahedral += radiance<SH3>(cand, d).x - radiance<SH3>(ref, d).x;
        EXPECT_NEAR(octahedral, 0.0, 1e-5);
    }
}

TEST(Metric, IsAdditiveOverEvaluationPoints) {
    std::vector<SH2::Coefficients> ref, cand;
    for (int i = 0; i < 10; ++i) {
        ref.push_back(constant({1.0f + i, 0.5f + i, 0.7f}));
        cand.push_back(constant({1.1f + i, 0.45f + i, 0.8f}));
    }
    MetricSettings s;
    s.weights = MetricWeights::chrominance_preset();
    s.epsilon_fraction = 1e-9;  // far below every reference, so eps plays no part
    Metric<SH2> all(s), first(s), second(s);
    all.set_reference(ref.data(), 10);
    first.set_reference(ref.data(), 4);
    second.set_reference(ref.data() + 4, 6);
    double sum_all = 0, sum_a = 0, sum_b = 0;
    for (int i = 0; i < 10; ++i) sum_all += all.point_error(i, cand[i]);
    for (int i = 0; i < 4; ++i) sum_a += first.point_error(i, cand[i]);
    for (int i = 0; i < 6; ++i) sum_b += second.point_error(i, cand[4 + i]);
    EXPECT_NEAR(all.to_percent(sum_all), (4 * first.to_percent(sum_a) + 6 * second.to_percent(sum_b)) / 10, 1e-9);
}

TEST(Metric, EpsilonKeepsBlackPointsFinite) {
    std::vector<SH2::Coefficients> ref = {constant({0, 0, 0}), constant({2, 2, 2})};
    MetricSettings s = radiance_settings(MetricWeights::luminance_preset());
    Metric<SH2> m(s);
    m.set_reference(ref.data(), 2);
    // eps = 1e-3 * mean reference luminance = 1e-3 * (0 + 2) / 2
    EXPECT_NEAR(m.epsilon(), 1e-3, 1e-9);
    const double e = m.point_error(0, constant({0.001f, 0.001f, 0.001f}));
    EXPECT_TRUE(std::isfinite(e));
    EXPECT_NEAR(e / 32.0, 0.001 / 1e-3, 1e-3);  // |dY| / eps per sample
}

TEST(Metric, RejectsBadSettings) {
    MetricSettings s;
    s.weights = {0, 0, 0};
    EXPECT_THROW(Metric<SH2>{s}, InputError);
    s.weights = {1, -1, 0};
    EXPECT_THROW(Metric<SH2>{s}, InputError);
    s = {};
    s.directions = 5000;
    EXPECT_THROW(Metric<SH2>{s}, InputError);
}

namespace {
/// The contract's steps in double precision, from the encoding's own reconstruction functions
/// (radiance<E>, irradiance<E>, mean<E>), for one EP against a set of references.
template <class E>
double contract_error(const MetricSettings& s, const std::vector<typename E::Coefficients>& refs,
                      std::size_t point, const typename E::Coefficients& c) {
    const auto dirs = s.directions > 0 ? fibonacci_directions(static_cast<std::size_t>(s.directions))
                                       : std::vector<glm::dvec3>{};
    auto value = [&](const typename E::Coefficients& x, std::size_t d) {
        glm::dvec3 v;
        if (s.directions == 0) v = glm::dvec3(mean<E>(x)) * (s.quantity == Quantity::irradiance ? kPi : 1.0);
        else v = glm::dvec3(s.quantity == Quantity::irradiance ? irradiance<E>(x, dirs[d]) : radiance<E>(x, dirs[d]));
        return glm::max(v, glm::dvec3(0.0));
    };
    auto ycocg = [](const glm::dvec3& v) {
        return glm::dvec3(0.25 * v.x + 0.5 * v.y + 0.25 * v.z, 0.5 * v.x - 0.5 * v.z, -0.25 * v.x + 0.5 * v.y - 0.25 * v.z);
    };
    const std::size_t samples = s.directions > 0 ? dirs.size() : 1;
    double luminance = 0;
    for (const auto& r : refs)
        for (std::size_t d = 0; d < samples; ++d) luminance += ycocg(value(r, d)).x;
    const double eps = s.epsilon_fraction * luminance / static_cast<double>(refs.size() * samples);
    const MetricWeights& w = s.weights;
    double sum = 0;
    for (std::size_t d = 0; d < samples; ++d) {
        const glm::dvec3 r = ycocg(value(refs[point], d)), x = ycocg(value(c, d));
        sum += (w.luminance * std::fabs(x.x - r.x) + w.co * std::fabs(x.y - r.y) + w.cg * std::fabs(x.z - r.z)) /
               ((w.luminance + w.co + w.cg) * std::max(r.x, eps));
    }
    return sum;
}

template <class E>
void check_against_contract(std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-0.4f, 0.4f);
    std::vector<typename E::Coefficients> refs(6), cands(6);
    for (std::size_t i = 0; i < refs.size(); ++i)
        for (int k = 0; k < E::kCount; ++k) {
            const float dc = k == 0 ? 1.5f : 0.0f;  // mostly positive fields, some clamped lobes
            refs[i][k] = glm::vec3(dc) + glm::vec3(u(rng), u(rng), u(rng));
            cands[i][k] = refs[i][k] + glm::vec3(u(rng), u(rng), u(rng)) * 0.5f;
        }
    for (const int directions : {32, 17, 64, 0})
        for (const Quantity q : {Quantity::irradiance, Quantity::radiance}) {
            MetricSettings s;
            s.weights = {0.2, 0.5, 0.3};
            s.directions = directions;
            s.quantity = q;
            Metric<E> m(s);
            m.set_reference(refs.data(), refs.size());
            for (std::size_t i = 0; i < refs.size(); ++i) {
                // The reference against itself: exactly zero (the candidate's samples are
                // computed exactly as the stored reference samples were).
                EXPECT_EQ(m.point_error(i, refs[i]), 0.0) << E::kName << " " << directions;
                const double expected = contract_error<E>(s, refs, i, cands[i]);
                EXPECT_NEAR(m.point_error(i, cands[i]), expected, 1e-5 * expected + 1e-9)
                    << E::kName << " directions " << directions << " point " << i;
            }
        }
}
}  // namespace

// point_error (its 32-direction path unrolled, the others generic, the average mode) against
// the contract evaluated independently in double precision.
TEST(Metric, PointErrorFollowsTheContractInEveryMode) {
    check_against_contract<SH2>(1);
    check_against_contract<SH3>(2);
    check_against_contract<AmbientCube>(3);
}

TEST(Metric, ErrorFiguresFollowTheirClosedForms) {
    // EP k (1..100) has a constant reference of luminance k and a value (1 + k/100) times it: the
    // per-EP error is k% in every direction, so the metric is the mean 50.5%, the median 50%
    // (nearest rank), the 90th percentile 90%, and the energy-weighted error
    // sum k * k/100 / sum k = 338350 / 505000 = 67.0%.
    std::vector<SH2::Coefficients> reference, values;
    for (int k = 1; k <= 100; ++k) {
        reference.push_back(constant(glm::vec3(float(k))));
        values.push_back(constant(glm::vec3(float(k) * (1.0f + k / 100.0f))));
    }
    for (const int directions : {0, 32}) {
        MetricSettings settings;
        settings.directions = directions;
        const ErrorFigures f = error_figures<SH2>(settings, values, reference);
        EXPECT_EQ(f.points, 100u);
        EXPECT_NEAR(f.metric_percent, 50.5, 1e-4) << directions;
        EXPECT_NEAR(f.median_percent, 50.0, 1e-4) << directions;
        EXPECT_NEAR(f.p90_percent, 90.0, 1e-4) << directions;
        EXPECT_NEAR(f.energy_percent, 100.0 * 338350.0 / 505000.0, 1e-4) << directions;
    }
    // One dark EP next to bright light: it dominates the metric, not the energy-weighted error.
    std::vector<SH2::Coefficients> ref2(99, constant(glm::vec3(1.0f))), val2 = ref2;
    ref2.push_back(constant(glm::vec3(0.01f)));
    val2.push_back(constant(glm::vec3(1.01f)));  // 100x too bright
    const ErrorFigures dark = error_figures<SH2>(MetricSettings{}, val2, ref2);
    EXPECT_NEAR(dark.metric_percent, 100.0, 1e-3);                       // (1.0 / 0.01) / 100 EPs = 100%
    EXPECT_NEAR(dark.energy_percent, 100.0 * 1.0 / 99.01, 1e-3);         // 1.0 / (99 + 0.01)
    EXPECT_NEAR(dark.median_percent, 0.0, 1e-9);
    EXPECT_THROW(error_figures<SH2>(MetricSettings{}, val2, std::vector<SH2::Coefficients>(3)), InputError);
}
