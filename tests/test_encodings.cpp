// Encodings against closed forms and an independent latitude-longitude quadrature.
#include <gtest/gtest.h>

#include <random>

#include "probeplace/core.hpp"
#include "quadrature.hpp"

using namespace probeplace;

namespace {

template <class E, class F>
typename E::Coefficients project_quadrature(F&& f, int n = 400) {
    Moments<E> m{};
    test::sphere_quadrature(n, [&](const glm::dvec3& d, double w) { accumulate<E>(m, d, glm::dvec3(f(d)), w); });
    return finish_projection<E>(m);
}

template <class E>
class EncodingTest : public ::testing::Test {};
using Encodings = ::testing::Types<SH2, SH3, AmbientCube>;
TYPED_TEST_SUITE(EncodingTest, Encodings);

}  // namespace

TEST(SphericalHarmonics, BasisIsOrthonormalByQuadrature) {
    double gram[9][9] = {};
    test::sphere_quadrature(600, [&](const glm::dvec3& d, double w) {
        double b[9];
        SH3::basis(d, b);
        for (int i = 0; i < 9; ++i)
            for (int j = 0; j < 9; ++j) gram[i][j] += w * b[i] * b[j];
    });
    for (int i = 0; i < 9; ++i)
        for (int j = 0; j < 9; ++j) EXPECT_NEAR(gram[i][j], i == j ? 1.0 : 0.0, 2e-5) << i << "," << j;
}

TEST(SphericalHarmonics, Sh2IsThePrefixOfSh3) {
    const glm::dvec3 d = glm::normalize(glm::dvec3(0.3, -0.5, 0.8));
    double a[4], b[9];
    SH2::basis(d, a);
    SH3::basis(d, b);
    for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(a[i], b[i]);
}

TYPED_TEST(EncodingTest, ConstantEnvironmentGivesIrradiancePiL) {
    const glm::dvec3 l(0.7, 1.3, 2.1);
    const auto c = project_quadrature<TypeParam>([&](const glm::dvec3&) { return l; });
    for (std::size_t i = 0; i < 50; ++i) {
        const glm::dvec3 n = fibonacci_direction(i, 50);
        const glm::vec3 e = irradiance<TypeParam>(c, n);
        EXPECT_NEAR(e.x, kPi * l.x, 1e-4 * kPi * l.x);
        EXPECT_NEAR(e.y, kPi * l.y, 1e-4 * kPi * l.y);
        EXPECT_NEAR(e.z, kPi * l.z, 1e-4 * kPi * l.z);
        const glm::vec3 r = radiance<TypeParam>(c, n);
        EXPECT_NEAR(r.z, l.z, 1e-4 * l.z);
    }
    EXPECT_NEAR(mean<TypeParam>(c).y, l.y, 1e-4);
}

TEST(SphericalHarmonics, ClampedCosineHasClosedFormCoefficients) {
    // max(0, z) is zonal: c_l0 = 2 pi sqrt((2l+1)/(4 pi)) int_0^1 P_l(t) t dt.
    const auto c = project_quadrature<SH3>([](const glm::dvec3& d) { return glm::dvec3(std::max(0.0, d.z)); }, 800);
    const double expected[9] = {std::sqrt(kPi) / 2, 0, std::sqrt(kPi / 3), 0, 0, 0, std::sqrt(5 * kPi) / 8, 0, 0};
    for (int k = 0; k < 9; ++k) EXPECT_NEAR(c[k].x, expected[k], 2e-5) << k;
}

TEST(SphericalHarmonics, DirectionalLightIrradianceWithinL2Bound) {
    // A directional light of intensity 1 projects to c_k = Y_k(l). Its exact irradiance is
    // max(0, n.l). Ramamoorthi and Hanrahan (2001): L2 irradiance keeps the average error
    // under a few percent; the maximum error of the truncated clamped cosine is below 10%.
    const glm::dvec3 l = glm::normalize(glm::dvec3(0.2, 0.9, -0.4));
    Moments<SH3> m{};
    accumulate<SH3>(m, l, glm::dvec3(1.0), 1.0);
    const SH3::Coefficients c = finish_projection<SH3>(m);
    double sum_error = 0, max_error = 0, weight = 0;
    test::sphere_quadrature(200, [&](const glm::dvec3& n, double w) {
        const double err = std::fabs(irradiance<SH3>(c, n).x - std::max(0.0, glm::dot(n, l)));
        sum_error += w * err;
        weight += w;
        max_error = std::max(max_error, err);
    });
    std::printf("directional light, SH3 irradiance: mean |error| %.4f (solid-angle average), max %.4f\n", sum_error / weight, max_error);
    EXPECT_LT(sum_error / weight, 0.035);
    EXPECT_LT(max_error, 0.10);
    EXPECT_GT(max_error, 0.01);  // L2 cannot be exact for a delta: the check is not vacuous
}

TEST(SphericalHarmonics, MonteCarloProjectionConvergesAtInverseSqrtN) {
    auto f = [](const glm::dvec3& d) { return glm::dvec3(1.0 + d.x + 2.0 * d.y * d.z + d.z * d.z); };
    const auto exact = project_quadrature<SH3>(f, 600);
    std::mt19937_64 rng(42);
    std::normal_distribution<double> gauss;
    auto rms = [&](int n) {
        double total = 0;
        const int trials = 60;
        for (int t = 0; t < trials; ++t) {
            Moments<SH3> m{};
            for (int s = 0; s < n; ++s) {
                glm::dvec3 d(gauss(rng), gauss(rng), gauss(rng));
                d = glm::normalize(d);
                accumulate<SH3>(m, d, f(d), 4 * kPi / n);
            }
            const SH3::Coefficients c = finish_projection<SH3>(m);
            for (int k = 0; k < 9; ++k) total += (c[k].x - exact[k].x) * (c[k].x - exact[k].x);
        }
        return std::sqrt(total / trials);
    };
    const double ratio = rms(256) / rms(4096);  // 16x the samples: 1/sqrt(n) predicts 4x
    EXPECT_GT(ratio, 3.0);
    EXPECT_LT(ratio, 5.4);
}

TEST(AmbientCube, ExactForAConstantEnvironment) {
    const auto c = project_quadrature<AmbientCube>([](const glm::dvec3&) { return glm::dvec3(0.5, 1.0, 2.0); });
    for (int k = 0; k < 6; ++k) {
        EXPECT_NEAR(c[k].x, 0.5, 2.5e-5);  // the midpoint rule of 400 bands is good to ~1.3e-5 relative
        EXPECT_NEAR(c[k].z, 2.0, 1e-4);
    }
}

TEST(AmbientCube, ProjectionIsTheLeastSquaresFit) {
    auto f = [](const glm::dvec3& d) { return glm::dvec3(std::exp(2.0 * d.x) + d.y * d.z + (d.z > 0.3 ? 1.0 : 0.0)); };
    const auto c = project_quadrature<AmbientCube>(f, 300);
    // Normal equations: the residual is orthogonal to every basis function.
    double orth[6] = {}, norm[6] = {};
    auto squared_error = [&](const AmbientCube::Coefficients& x) {
        double e = 0;
        test::sphere_quadrature(300, [&](const glm::dvec3& d, double w) {
            const double r = f(d).x - radiance<AmbientCube>(x, d).x;
            e += w * r * r;
        });
        return e;
    };
    test::sphere_quadrature(300, [&](const glm::dvec3& d, double w) {
        double b[6];
        AmbientCube::basis(d, b);
        const double r = f(d).x - radiance<AmbientCube>(c, d).x;
        for (int k = 0; k < 6; ++k) { orth[k] += w * r * b[k]; norm[k] += w * b[k]; }
    });
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(orth[k] / norm[k], 0.0, 1e-4) << k;
    const double best = squared_error(c);
    for (int k = 0; k < 6; ++k) {
        auto worse = c;
        worse[k].x += 0.05f;
        EXPECT_GT(squared_error(worse), best);
    }
}

TEST(Deringing, RemovesNegativeLobesOfAHardEdge) {
    // A hemisphere of light: its L1 reconstruction 1/2 + 3/4 cos(theta) goes to -1/4.
    auto step = [](const glm::dvec3& d) { return glm::dvec3(d.z > 0 ? 1.0 : 0.0); };
    for (int bands = 2; bands <= 3; ++bands) {
        float lowest_before = 0, lowest_after = 0;
        auto check = [&](auto tag) {
            using E = decltype(tag);
            auto c = project_quadrature<E>(step, 400);
            EXPECT_TRUE(has_negative_lobes<E>(c));
            const double s = deringing_strength<E>(c);
            EXPECT_GT(s, 0.0);
            apply_hanning_window<E>(c, s);
            double lowest = INFINITY;
            test::sphere_quadrature(100, [&](const glm::dvec3& d, double) { lowest = std::min<double>(lowest, radiance<E>(c, d).x); });
            lowest_after = static_cast<float>(lowest);
            lowest_before = -0.25f;
        };
        if (bands == 2) check(SH2{}); else check(SH3{});
        EXPECT_GE(lowest_after, -1e-3f) << bands;
        EXPECT_LT(lowest_before, lowest_after);
    }
}

TEST(Deringing, LeavesAConstantUnchanged) {
    // The exact projection of a constant 1.5: only the DC coefficient.
    SH3::Coefficients c{};
    c[0] = glm::vec3(1.5f / 0.28209479177387814347f);
    const auto before = c;
    apply_hanning_window<SH3>(c, 1.0);
    for (int i = 0; i < 20; ++i) {
        const glm::dvec3 d = fibonacci_direction(i, 20);
        EXPECT_NEAR(radiance<SH3>(c, d).x, radiance<SH3>(before, d).x, 1e-6);
    }
    EXPECT_FALSE(has_negative_lobes<SH3>(c));
}

TYPED_TEST(EncodingTest, BatchedEvaluationMatchesPointwise) {
    typename TypeParam::Coefficients c{};
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-1, 1);
    for (auto& v : c) v = {u(rng), u(rng), u(rng)};
    const auto dirs = fibonacci_directions(32);
    EvaluationBasis<TypeParam> basis(dirs);
    float r[32], g[32], b[32];
    basis.evaluate(c, Quantity::irradiance, r, g, b);
    for (std::size_t d = 0; d < 32; ++d) {
        const glm::vec3 e = irradiance<TypeParam>(c, dirs[d]);
        EXPECT_NEAR(r[d], e.x, 1e-5);
        EXPECT_NEAR(b[d], e.z, 1e-5);
    }
    basis.evaluate(c, Quantity::radiance, r, g, b);
    for (std::size_t d = 0; d < 32; ++d) EXPECT_NEAR(g[d], radiance<TypeParam>(c, dirs[d]).y, 1e-5);
}

TYPED_TEST(EncodingTest, BlendIsLinear) {
    typename TypeParam::Coefficients a{}, b{}, out{};
    for (int k = 0; k < TypeParam::kCount; ++k) { a[k] = glm::vec3(float(k)); b[k] = glm::vec3(1.0f); }
    const typename TypeParam::Coefficients* probes[2] = {&a, &b};
    const float w[2] = {0.25f, 0.75f};
    blend<TypeParam>(probes, w, 2, out);
    for (int k = 0; k < TypeParam::kCount; ++k) EXPECT_FLOAT_EQ(out[k].y, 0.25f * k + 0.75f);
}

TYPED_TEST(EncodingTest, MeanReadsOnlyItsLeadingCoefficients) {
    // The simplifier's average mode blends only the first mean_count coefficients; the mean must
    // not depend on the others (NaN there would show), and must equal the quadrature mean of the
    // reconstructed radiance (the independent oracle).
    using E = TypeParam;
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-1.0f, 2.0f);
    for (int trial = 0; trial < 20; ++trial) {
        typename E::Coefficients c{};
        for (auto& x : c) x = glm::vec3(u(rng), u(rng), u(rng));
        typename E::Coefficients partial = c;
        for (int k = mean_count<E>::value; k < E::kCount; ++k) partial[k] = glm::vec3(std::nanf(""));
        const glm::vec3 m = mean<E>(c), mp = mean<E>(partial);
        for (int ch = 0; ch < 3; ++ch) EXPECT_EQ(m[ch], mp[ch]) << trial;
        glm::dvec3 q(0.0);
        test::sphere_quadrature(200, [&](const glm::dvec3& d, double w) { q += w * glm::dvec3(radiance<E>(c, d)); });
        q /= 4.0 * kPi;
        for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(m[ch], q[ch], 1e-4) << trial;
    }
}
