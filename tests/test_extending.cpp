// The worked examples of docs/extending.md, compiled and checked: a new encoding, a new
// connectivity and a new metric, each used by the simplifier, each against an independent
// oracle (a closed form, or the exhaustive strategy, which rebuilds from scratch).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "probeplace/core.hpp"

using namespace probeplace;

namespace {

// ---- docs/extending.md, "An encoding": one RGB value per probe, the mean radiance.
struct MeanColour {
    static constexpr int kCount = 1;
    static constexpr const char* kName = "mean_colour";
    using Coefficients = std::array<glm::vec3, 1>;
    static void basis(const glm::dvec3&, double* out) { out[0] = 1.0; }
    /// A constant radiance L gives irradiance pi L on any normal.
    static double irradiance_factor(int) { return kPi; }
    static double mean_factor(int) { return 1.0; }
    /// The moment is the integral of L over the sphere; the mean divides by 4 pi.
    static void finish_projection(const std::array<glm::dvec3, 1>& m, Coefficients& c) {
        c[0] = glm::vec3(m[0] / (4.0 * kPi));
    }
};
PROBEPLACE_CHECK_ENCODING(MeanColour);

// ---- docs/extending.md, "A connectivity": every EP takes its nearest live probe (ties: the
// lower index), by brute force. Removing p moves p's EPs to their next nearest, so the cost of
// those probes changes, and so does the cost of every probe whose EPs had p second.
class NearestProbe {
public:
    static constexpr int kInfluences = 1;
    static constexpr const char* kName = "nearest";
    struct Workspace {};
    struct Trial {
        std::vector<std::uint32_t> points, new_probes, refresh_probes;
        std::vector<float> new_weights;
        std::size_t affected_count() const { return points.size(); }
        std::uint32_t point(std::size_t i) const { return points[i]; }
        const std::uint32_t* probes(std::size_t i) const { return &new_probes[i]; }
        const float* weights(std::size_t i) const { return &new_weights[i]; }
        const std::vector<std::uint32_t>& refresh() const { return refresh_probes; }
    };

    template <class V>
    void build(const V* probes, std::size_t n) {
        probes_.assign(probes, probes + n);
        live_.assign(n, 1);
    }
    template <class V>
    void attach_points(const V* points, std::size_t n) {
        points_.assign(points, points + n);
        nearest_.resize(n);
        for (std::size_t e = 0; e < n; ++e) nearest_[e] = nearest(e, kNone);
    }

    std::size_t probe_count() const { return probes_.size(); }
    std::size_t point_count() const { return points_.size(); }
    bool is_live(std::uint32_t p) const { return live_[p] != 0; }
    bool removable(std::uint32_t p) const { return is_live(p) && std::count(live_.begin(), live_.end(), 1) > 1; }
    const std::uint32_t* influence_probes(std::size_t e) const { return &nearest_[e]; }
    const float* influence_weights(std::size_t) const { return &kOne; }

    bool trial_removal(std::uint32_t p, Workspace&, Trial& t) const {
        t = Trial{};
        if (!removable(p)) return false;
        for (std::uint32_t e = 0; e < points_.size(); ++e) {
            if (nearest_[e] == p) {
                t.points.push_back(e);
                t.new_probes.push_back(nearest(e, p));
                t.new_weights.push_back(1.0f);
                t.refresh_probes.push_back(t.new_probes.back());
            } else if (nearest(e, nearest_[e]) == p) {
                t.refresh_probes.push_back(nearest_[e]);  // its EP e would go to p next
            }
        }
        std::sort(t.refresh_probes.begin(), t.refresh_probes.end());
        t.refresh_probes.erase(std::unique(t.refresh_probes.begin(), t.refresh_probes.end()), t.refresh_probes.end());
        return true;
    }
    void commit(const Trial& t) {
        for (std::size_t i = 0; i < t.points.size(); ++i) {
            live_[nearest_[t.points[i]]] = 0;
            nearest_[t.points[i]] = t.new_probes[i];
        }
    }

private:
    /// The nearest live probe of EP e other than `skip`.
    std::uint32_t nearest(std::size_t e, std::uint32_t skip) const {
        std::uint32_t best = kNone;
        double best_d = std::numeric_limits<double>::infinity();
        for (std::uint32_t p = 0; p < probes_.size(); ++p) {
            if (!live_[p] || p == skip) continue;
            const glm::dvec3 d = glm::dvec3(probes_[p]) - glm::dvec3(points_[e]);
            const double d2 = glm::dot(d, d);
            if (d2 < best_d) { best_d = d2; best = p; }
        }
        return best;
    }
    static constexpr float kOne = 1.0f;
    std::vector<glm::vec3> probes_, points_;
    std::vector<std::uint8_t> live_;
    std::vector<std::uint32_t> nearest_;
};
PROBEPLACE_CHECK_CONNECTIVITY(NearestProbe);

// ---- docs/extending.md, "A metric": the root mean square of the relative luminance error of
// irradiance at the metric's directions (the global figure is a monotone function of a sum
// over EPs, which is all the simplifier needs).
template <class E>
class RelativeRms {
public:
    explicit RelativeRms(int directions = 16) : directions_(fibonacci_directions(std::size_t(directions))) {}
    void set_reference(const typename E::Coefficients* reference, std::size_t count) {
        reference_.clear();
        for (std::size_t e = 0; e < count; ++e)
            for (const auto& d : directions_) reference_.push_back(luminance(reference[e], d));
    }
    std::size_t point_count() const { return reference_.size() / directions_.size(); }
    double point_error(std::size_t e, const typename E::Coefficients& c) const {
        double sum = 0.0;
        for (std::size_t k = 0; k < directions_.size(); ++k) {
            const double r = reference_[e * directions_.size() + k];
            const double x = (luminance(c, directions_[k]) - r) / std::max(r, 1e-6);
            sum += x * x;
        }
        return sum;
    }
    double to_percent(double sum) const {
        return point_count() ? 100.0 * std::sqrt(std::max(sum, 0.0) / double(reference_.size())) : 0.0;
    }

private:
    static double luminance(const typename E::Coefficients& c, const glm::dvec3& d) {
        const glm::vec3 v = glm::max(irradiance<E>(c, d), glm::vec3(0.0f));
        return 0.25 * v.x + 0.5 * v.y + 0.25 * v.z;
    }
    std::vector<glm::dvec3> directions_;
    std::vector<double> reference_;
};
PROBEPLACE_CHECK_METRIC(RelativeRms<SH2>, SH2);

struct Field {
    std::vector<glm::vec3> probes, points;
};
Field random_field(std::uint32_t seed, std::size_t probes, std::size_t points) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0, 1);
    Field f;
    for (std::size_t i = 0; i < probes; ++i) f.probes.push_back({u(rng), u(rng), u(rng)});
    for (std::size_t i = 0; i < points; ++i) f.points.push_back({u(rng), u(rng), u(rng)});
    return f;
}
template <class E>
std::vector<typename E::Coefficients> smooth_coefficients(const std::vector<glm::vec3>& at) {
    std::vector<typename E::Coefficients> out;
    for (const auto& p : at) {
        typename E::Coefficients c{};
        for (int k = 0; k < E::kCount; ++k)
            c[k] = glm::vec3(k == 0 ? 2.0f : 0.3f) + (k == 0 ? 1.0f : 0.2f) *
                   glm::vec3(std::sin(3.0f * p.x + p.z), std::cos(2.0f * p.y), std::sin(p.x * p.y * 4.0f));
        out.push_back(c);
    }
    return out;
}

/// The queue against the exhaustive strategy, which rebuilds C from scratch for every candidate.
template <class E, class C, class M>
void queue_equals_exhaustive(const Field& f, M& metric, SimplifySettings ss) {
    const auto coefficients = smooth_coefficients<E>(f.probes);
    const auto build = [&](const std::vector<std::uint32_t>& ids, C& out) {
        std::vector<glm::vec3> q;
        for (const auto i : ids) q.push_back(f.probes[i]);
        out.build(q.data(), q.size());
        out.attach_points(f.points.data(), f.points.size());
    };
    std::vector<std::uint32_t> all(f.probes.size());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    C c;
    build(all, c);
    const auto reference = interpolate_points<E>(c, coefficients.data());
    metric.set_reference(reference.data(), reference.size());
    const RemovalRecord exhaustive = simplify_exhaustive<E, C>(build, f.probes.size(), coefficients.data(), metric, ss);
    for (const unsigned threads : {1u, 2u}) {
        C fresh;
        build(all, fresh);
        ss.threads = threads;
        const RemovalRecord queue = Simplifier<E, C, M>(fresh, coefficients.data(), metric).run(ss);
        EXPECT_EQ(queue.order, exhaustive.order) << threads;
        ASSERT_EQ(queue.error_after.size(), exhaustive.error_after.size());
        for (std::size_t i = 0; i < queue.error_after.size(); ++i)
            EXPECT_NEAR(queue.error_after[i], exhaustive.error_after[i], 1e-9 * (1 + exhaustive.error_after[i]));
    }
    EXPECT_GT(exhaustive.order.size(), 10u);
}

}  // namespace

// Closed forms: a constant radiance L projects to L, its irradiance is pi L, its mean L.
TEST(Extending, TheMeanColourEncodingProjectsAndEvaluatesAConstant) {
    Moments<MeanColour> m{};
    const auto dirs = fibonacci_directions(4096);
    for (const auto& d : dirs) accumulate<MeanColour>(m, d, glm::dvec3(0.5, 1.0, 2.0), 4.0 * kPi / double(dirs.size()));
    const auto c = finish_projection<MeanColour>(m);
    EXPECT_NEAR(c[0].y, 1.0f, 1e-5f);
    EXPECT_NEAR(irradiance<MeanColour>(c, glm::dvec3(0, 0, 1)).z, 2.0 * kPi, 1e-4);
    EXPECT_NEAR(mean<MeanColour>(c).x, 0.5f, 1e-5f);
}

TEST(Extending, TheMeanColourEncodingSimplifiesLikeTheExhaustiveStrategy) {
    Metric<MeanColour> metric;
    SimplifySettings ss;
    ss.tolerance_percent = 4.0;
    queue_equals_exhaustive<MeanColour, DelaunayConnectivity>(random_field(4, 40, 400), metric, ss);
}

TEST(Extending, TheNearestProbeConnectivitySimplifiesLikeTheExhaustiveStrategy) {
    Metric<SH2> metric;
    SimplifySettings ss;
    ss.tolerance_percent = -1;
    ss.target_count = 8;
    queue_equals_exhaustive<SH2, NearestProbe>(random_field(5, 36, 500), metric, ss);
}

TEST(Extending, TheRelativeRmsMetricSimplifiesLikeTheExhaustiveStrategy) {
    RelativeRms<SH2> metric;
    SimplifySettings ss;
    ss.tolerance_percent = 3.0;
    queue_equals_exhaustive<SH2, DelaunayConnectivity>(random_field(6, 40, 400), metric, ss);
}
