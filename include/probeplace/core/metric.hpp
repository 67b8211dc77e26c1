/// @file
/// @brief The illumination error metric: YCoCg-weighted mean absolute percentage error between a
/// reference and a candidate light field at the evaluation points (EPs).
///
/// ## Definition (this is the contract)
/// Inputs: reference and candidate coefficients at M EPs.
/// 1. Samples. At each EP the quantity (irradiance by default, or radiance) is evaluated in each
///    of D spherical Fibonacci directions (D = `directions`, default 32), or once as the sphere
///    mean (`directions = 0`, "average" mode: mean radiance, or pi times it for irradiance).
///    Evaluated values are clamped to >= 0.
/// 2. Colour space: Y = R/4 + G/2 + B/4, Co = R/2 - B/2, Cg = -R/4 + G/2 - B/4.
/// 3. Per sample, with reference r and candidate c:
///      e = (wY |dY| + wCo |dCo| + wCg |dCg|) / ((wY + wCo + wCg) * max(Y_r, eps))
///    eps = epsilon_fraction (default 1e-3) * the mean reference luminance over all samples, so
///    black EPs stay finite.
/// 4. Global error E = 100% * mean of e over all EPs and samples. E is a sum over EPs, which is
///    what lets the simplifier update it locally (point_error returns the EP's sum of e).
/// 5. Presets: luminance (wY = 1, wCo = wCg = 0) and chrominance (wY = 0.1, wCo = wCg = 0.45,
///    the weights of Vardis et al. 2021).
///
/// Unlike the method's published prototype, the weights do not cancel (they multiply absolute
/// component differences, and only their sum normalises), chrominance is divided once by the
/// weight sum, and directional samples come from a non-symmetric Fibonacci set, so L1 and L2
/// changes that keep the DC term are seen.
///
/// ## The Metric concept (what Simplifier<E, C, M> and global_error call; checked by
/// PROBEPLACE_CHECK_METRIC)
/// ```
/// std::size_t point_count() const;                      // EPs with a reference
/// double point_error(std::size_t point, const typename E::Coefficients& c) const;
///                                                       // >= 0, thread-safe; a pure function
/// double to_percent(double error_sum) const;            // a sum of point_error -> percent
/// bool reads_mean_only() const;    // optional: point_error reads only mean_count<E> coefficients
/// void prefetch(std::size_t point) const;  // optional: a hint, no effect on results
/// ```
/// The global error must be a sum over EPs (point 4 above): the simplifier updates it locally.
/// Metric<E> below is the paper's metric; docs/extending.md shows how to write another.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/core/directions.hpp"
#include "probeplace/core/encodings.hpp"
#include "probeplace/core/error.hpp"

namespace probeplace {

/// RGB -> (Y, Co, Cg), Malvar and Sullivan 2003.
inline glm::vec3 rgb_to_ycocg(const glm::vec3& c) {
    return {0.25f * c.x + 0.5f * c.y + 0.25f * c.z, 0.5f * c.x - 0.5f * c.z,
            -0.25f * c.x + 0.5f * c.y - 0.25f * c.z};
}
/// (Y, Co, Cg) -> RGB, the exact inverse of rgb_to_ycocg.
inline glm::vec3 ycocg_to_rgb(const glm::vec3& y) {
    return {y.x + y.y - y.z, y.x + y.z, y.x - y.y - y.z};
}

/// Weights of the Y, Co and Cg components. They must be >= 0 with a positive sum.
struct MetricWeights {
    double luminance = 1.0, co = 0.0, cg = 0.0;
    static MetricWeights luminance_preset() { return {1.0, 0.0, 0.0}; }
    static MetricWeights chrominance_preset() { return {0.1, 0.45, 0.45}; }
};

/// Settings of the metric; defaults follow the contract above.
struct MetricSettings {
    MetricWeights weights = MetricWeights::luminance_preset();
    Quantity quantity = Quantity::irradiance;
    int directions = 32;             ///< D; 0 selects average mode. At most kMaxDirections.
    double epsilon_fraction = 1e-3;  ///< eps as a fraction of the mean reference luminance
    static constexpr int kMaxDirections = 1024;
};

/// How a sample's YCoCg differences become its error: the paper's absolute differences (L1,
/// point 3 above), or their squares, for a root-mean-square relative error (L2).
struct AbsoluteError {
    static constexpr const char* kName = "l1";
    static float combine(float inv, float wy, float dy, float wco, float dco, float wcg, float dcg) {
        return inv * (wy * std::fabs(dy) + wco * std::fabs(dco) + wcg * std::fabs(dcg));
    }
    /// The mean of the samples' errors -> percent.
    static double percent(double mean) { return 100.0 * mean; }
};
/// The squared (L2) metric: e2 = (wY dY^2 + wCo dCo^2 + wCg dCg^2) / ((wY + wCo + wCg) max(Y_r, eps)^2),
/// the same weights and relative normalisation, and E2 = 100% * sqrt(mean of e2): the
/// root-mean-square relative error. Still a sum over EPs (the root is taken in to_percent, a
/// monotone map), so the simplifier updates it locally as it does the L1 metric. It is what the
/// least-squares refit minimises; large errors weigh more than in L1.
struct SquaredError {
    static constexpr const char* kName = "l2";
    static float combine(float inv, float wy, float dy, float wco, float dco, float wcg, float dcg) {
        return inv * inv * (wy * dy * dy + wco * dco * dco + wcg * dcg * dcg);
    }
    static double percent(double mean) { return 100.0 * std::sqrt(std::max(mean, 0.0)); }
};

/// The YCoCg-weighted relative metric for encoding E with the norm N (AbsoluteError: the
/// paper's, Metric<E>; SquaredError: SquaredMetric<E>). set_reference precomputes every
/// reference sample once; after that point_error is allocation-free and thread-safe (const).
template <class E, class Norm_ = AbsoluteError>
class YCoCgMetric {
public:
    using Norm = Norm_;
    using Coefficients = typename E::Coefficients;

    explicit YCoCgMetric(const MetricSettings& settings = {}) : settings_(settings) {
        const MetricWeights& w = settings.weights;
        if (!(w.luminance >= 0 && w.co >= 0 && w.cg >= 0) || !(w.luminance + w.co + w.cg > 0))
            throw InputError("metric weights must be >= 0 with a positive sum, got " +
                             std::to_string(w.luminance) + "," + std::to_string(w.co) + "," +
                             std::to_string(w.cg));
        if (settings.directions < 0 || settings.directions > MetricSettings::kMaxDirections)
            throw InputError("metric directions must be in [0, 1024], got " +
                             std::to_string(settings.directions));
        if (!(settings.epsilon_fraction > 0))
            throw InputError("metric epsilon_fraction must be > 0");
        if (settings.directions > 0)
            basis_.reset(fibonacci_directions(static_cast<std::size_t>(settings.directions)));
        samples_ = settings.directions > 0 ? static_cast<std::size_t>(settings.directions) : 1;
        const double sum = w.luminance + w.co + w.cg;
        wy_ = static_cast<float>(w.luminance / sum);
        wco_ = static_cast<float>(w.co / sum);
        wcg_ = static_cast<float>(w.cg / sum);
    }

    const MetricSettings& settings() const { return settings_; }
    std::size_t samples_per_point() const { return samples_; }
    std::size_t point_count() const { return points_; }
    double epsilon() const { return epsilon_; }
    /// The sample directions (empty in average mode).
    const std::vector<glm::dvec3>& directions() const { return basis_.directions(); }

    /// Evaluates the metric's quantity for c at every sample, clamped >= 0, as YCoCg.
    void sample(const Coefficients& c, float* y, float* co, float* cg) const {
        float r[MetricSettings::kMaxDirections], g[MetricSettings::kMaxDirections],
            b[MetricSettings::kMaxDirections];
        if (settings_.directions == 32) basis_.template evaluate_fixed<32>(c, settings_.quantity, r, g, b);
        else evaluate_rgb(c, r, g, b);
        for (std::size_t d = 0; d < samples_; ++d) {
            const float rr = std::max(r[d], 0.0f), gg = std::max(g[d], 0.0f),
                        bb = std::max(b[d], 0.0f);
            y[d] = 0.25f * rr + 0.5f * gg + 0.25f * bb;
            co[d] = 0.5f * rr - 0.5f * bb;
            cg[d] = -0.25f * rr + 0.5f * gg - 0.25f * bb;
        }
    }

    /// Precomputes the reference samples of `count` EPs and eps. The reference stays owned here.
    void set_reference(const Coefficients* reference, std::size_t count) {
        points_ = count;
        reference_.assign(count * samples_ * 4, 0.0f);
        double luminance_sum = 0.0;
        for (std::size_t p = 0; p < count; ++p) {
            float* row = reference_.data() + p * samples_ * 4;
            sample(reference[p], row, row + samples_, row + 2 * samples_);
            for (std::size_t d = 0; d < samples_; ++d) luminance_sum += row[d];
        }
        const double mean_luminance =
            count > 0 ? luminance_sum / static_cast<double>(count * samples_) : 0.0;
        epsilon_ = settings_.epsilon_fraction * mean_luminance;
        // A black reference everywhere: any positive floor keeps e finite.
        if (!(epsilon_ > 0)) epsilon_ = settings_.epsilon_fraction;
        for (std::size_t p = 0; p < count; ++p) {
            float* row = reference_.data() + p * samples_ * 4;
            for (std::size_t d = 0; d < samples_; ++d)
                row[3 * samples_ + d] =
                    static_cast<float>(1.0 / std::max(static_cast<double>(row[d]), epsilon_));
        }
    }

    /// Whether point_error reads only the first mean_count<E> coefficients of c (average mode):
    /// callers may then blend just those.
    bool reads_mean_only() const { return settings_.directions == 0; }

    /// Sum of e over the samples of EP `point` for candidate coefficients c.
    double point_error(std::size_t point, const Coefficients& c) const {
        // The default 32 directions with the count known at compile time, so that the loops
        // unroll (the same operations in the same order, so the same result).
        if (settings_.directions == 32) return error_of<32>(point, c);
        if (settings_.directions == 0) return mean_error(point, c);
        return error_of<0>(point, c);
    }

    /// Asks for EP `point`'s reference samples to be fetched into the cache, for a caller that
    /// knows which EP it evaluates next. No effect on results.
    void prefetch(std::size_t point) const {
        detail::prefetch_range(reference_.data() + point * samples_ * 4, samples_ * 4 * sizeof(float));
    }

    /// Converts a sum of point_error values over all EPs into the global error E in percent.
    double to_percent(double error_sum) const {
        return points_ == 0 ? 0.0 : Norm::percent(error_sum / static_cast<double>(points_ * samples_));
    }

private:
    /// point_error over N directions (0: samples_ of them, or the average mode).
    template <std::size_t N>
    double error_of(std::size_t point, const Coefficients& c) const {
        constexpr std::size_t kSize = N > 0 ? N : MetricSettings::kMaxDirections;
        alignas(64) float r[kSize], g[kSize], b[kSize];
        if constexpr (N > 0) basis_.template evaluate_fixed<N>(c, settings_.quantity, r, g, b);
        else evaluate_rgb(c, r, g, b);
        const float* PROBEPLACE_RESTRICT row = reference_.data() + point * samples_ * 4;
        const float* PROBEPLACE_RESTRICT ry = row;
        const float* PROBEPLACE_RESTRICT rco = row + samples_;
        const float* PROBEPLACE_RESTRICT rcg = row + 2 * samples_;
        const float* PROBEPLACE_RESTRICT inv = row + 3 * samples_;
        const float wy = wy_, wco = wco_, wcg = wcg_;
        const std::size_t n = N > 0 ? N : samples_;
        // First every sample's term (a branch-free elementwise loop that vectorises), then eight
        // interleaved partial sums: a fixed summation order, so results are deterministic.
        alignas(64) float term[kSize];
        for (std::size_t i = 0; i < n; ++i)
            term[i] = sample_error(r[i], g[i], b[i], ry[i], rco[i], rcg[i], inv[i], wy, wco, wcg);
        constexpr std::size_t kLanes = 8;
        float lane[kLanes] = {};
        std::size_t d = 0;
        for (; d + kLanes <= n; d += kLanes)
            for (std::size_t l = 0; l < kLanes; ++l) lane[l] += term[d + l];
        for (; d < n; ++d) lane[d % kLanes] += term[d];
        double sum = 0.0;
        for (std::size_t l = 0; l < kLanes; ++l) sum += lane[l];
        return sum;
    }

    /// error_of in average mode, its one sample without the loops: the same operations in the
    /// same order (a lone term plus seven zero lanes is the term), so the same result.
    double mean_error(std::size_t point, const Coefficients& c) const {
        float r, g, b;
        evaluate_rgb(c, &r, &g, &b);
        const float* row = reference_.data() + point * 4;  // one sample: Y, Co, Cg, 1/max(Y, eps)
        return sample_error(r, g, b, row[0], row[1], row[2], row[3], wy_, wco_, wcg_);
    }

    /// e of one sample before the weight-sum normalisation: the candidate's (r, g, b), clamped
    /// and in YCoCg, against the reference's (Y, Co, Cg) and 1 / max(Y, eps).
    static float sample_error(float r, float g, float b, float ry, float rco, float rcg, float inv,
                              float wy, float wco, float wcg) {
        const float rr = clamp_negative(r), gg = clamp_negative(g), bb = clamp_negative(b);
        const float y = 0.25f * rr + 0.5f * gg + 0.25f * bb;
        const float co = 0.5f * rr - 0.5f * bb;
        const float cg = 0.5f * gg - 0.25f * rr - 0.25f * bb;
        return Norm::combine(inv, wy, y - ry, wco, co - rco, wcg, cg - rcg);
    }

    /// max(x, 0) on the bits (negative -> +0): compilers vectorise it without fast-math, unlike
    /// std::max on floats. Same result as std::max(x, 0.0f) up to the sign of zero.
    static float clamp_negative(float x) {
        std::int32_t bits;
        std::memcpy(&bits, &x, sizeof bits);
        bits &= ~(bits >> 31);
        std::memcpy(&x, &bits, sizeof bits);
        return x;
    }

    /// The quantity in every sample direction (or the sphere mean in average mode), unclamped.
    void evaluate_rgb(const Coefficients& c, float* r, float* g, float* b) const {
        if (settings_.directions > 0) {
            basis_.evaluate(c, settings_.quantity, r, g, b);
        } else {
            glm::vec3 m = mean<E>(c);
            if (settings_.quantity == Quantity::irradiance) m *= static_cast<float>(kPi);
            r[0] = m.x; g[0] = m.y; b[0] = m.z;
        }
    }

    MetricSettings settings_;
    EvaluationBasis<E> basis_;
    std::size_t samples_ = 1, points_ = 0;
    float wy_ = 1, wco_ = 0, wcg_ = 0;
    double epsilon_ = 0;
    std::vector<float> reference_;  // per EP: Y[D], Co[D], Cg[D], 1/max(Y, eps)[D]
};

/// The paper's metric (L1); the Simplifier's default.
template <class E>
using Metric = YCoCgMetric<E, AbsoluteError>;
/// The squared (L2) metric (SquaredError).
template <class E>
using SquaredMetric = YCoCgMetric<E, SquaredError>;

/// The norm of a metric by name: "l1" (the paper's) or "l2". `option` names the setting in errors.
enum class MetricNorm { l1, l2 };
inline MetricNorm parse_metric_norm(const std::string& text, const std::string& option = "metric") {
    if (text == "l1") return MetricNorm::l1;
    if (text == "l2") return MetricNorm::l2;
    throw InputError(option + ": expected l1 or l2, got \"" + text + "\"");
}
inline const char* to_string(MetricNorm n) { return n == MetricNorm::l1 ? "l1" : "l2"; }

/// Calls f(MetricTag<M>{}) with the metric type of norm n for encoding E.
template <class M>
struct MetricTag {
    using type = M;
};
template <class E, class F>
decltype(auto) with_metric(MetricNorm n, F&& f) {
    if (n == MetricNorm::l2) return f(MetricTag<SquaredMetric<E>>{});
    return f(MetricTag<Metric<E>>{});
}

namespace detail {
template <class M, class E, class = void>
struct IsMetric : std::false_type {};
template <class M, class E>
struct IsMetric<M, E, std::void_t<decltype(std::size_t{std::declval<const M&>().point_count()}),
                                  decltype(double{std::declval<const M&>().point_error(
                                      std::size_t{}, std::declval<const typename E::Coefficients&>())}),
                                  decltype(double{std::declval<const M&>().to_percent(0.0)})>> : std::true_type {};
template <class M, class = void>
struct has_reads_mean_only : std::false_type {};
template <class M>
struct has_reads_mean_only<M, std::void_t<decltype(bool{std::declval<const M&>().reads_mean_only()})>> : std::true_type {};
template <class M, class = void>
struct has_prefetch : std::false_type {};
template <class M>
struct has_prefetch<M, std::void_t<decltype(std::declval<const M&>().prefetch(std::size_t{}))>> : std::true_type {};

/// m.reads_mean_only() where M has it, else false.
template <class M>
bool reads_mean_only(const M& m) {
    if constexpr (has_reads_mean_only<M>::value) return m.reads_mean_only();
    else return ((void)m, false);
}
/// m.prefetch(point) where M has it.
template <class M>
void prefetch_point(const M& m, std::size_t point) {
    if constexpr (has_prefetch<M>::value) m.prefetch(point);
    else (void)m, (void)point;
}
}  // namespace detail

/// The figures a reader needs to judge a light field against a reference at the same EPs (the
/// report's ground-truth block and the quality benchmark).
struct ErrorFigures {
    std::size_t points = 0;
    double metric_percent = 0.0;  ///< the contract metric E (point 4 above)
    double median_percent = 0.0;  ///< the 50th percentile of the per-EP errors (each EP's mean e, in percent)
    double p90_percent = 0.0;     ///< their 90th percentile (nearest rank)
    /// sum over EPs and samples of |Y - Y_ref| / sum of Y_ref, in percent: the luminance error
    /// weighted by the light, so a dark EP next to bright probes counts by its light, not by
    /// its ratio (the metric's relative error is dominated by such EPs).
    double energy_percent = 0.0;
};

/// ErrorFigures of `values` against `reference` (the same EPs, in order) with `settings`.
template <class E>
ErrorFigures error_figures(const MetricSettings& settings, const std::vector<typename E::Coefficients>& values,
                           const std::vector<typename E::Coefficients>& reference) {
    if (values.size() != reference.size())
        throw InputError("error_figures: " + std::to_string(values.size()) + " values against " +
                         std::to_string(reference.size()) + " reference EPs");
    ErrorFigures out;
    out.points = values.size();
    if (values.empty()) return out;
    Metric<E> m(settings);
    m.set_reference(reference.data(), reference.size());
    std::vector<double> per_point(values.size());
    double sum = 0.0, dy = 0.0, y_ref = 0.0;
    float y[MetricSettings::kMaxDirections], co[MetricSettings::kMaxDirections], cg[MetricSettings::kMaxDirections];
    float ry[MetricSettings::kMaxDirections], rco[MetricSettings::kMaxDirections], rcg[MetricSettings::kMaxDirections];
    for (std::size_t i = 0; i < values.size(); ++i) {
        const double e = m.point_error(i, values[i]);
        sum += e;
        per_point[i] = 100.0 * e / double(m.samples_per_point());
        m.sample(values[i], y, co, cg);
        m.sample(reference[i], ry, rco, rcg);
        for (std::size_t d = 0; d < m.samples_per_point(); ++d) {
            dy += std::fabs(double(y[d]) - double(ry[d]));
            y_ref += ry[d];
        }
    }
    out.metric_percent = m.to_percent(sum);
    const auto rank = [&](double q) {
        const std::size_t k = std::min(per_point.size() - 1, static_cast<std::size_t>(std::ceil(q * double(per_point.size()))) - 1);
        std::nth_element(per_point.begin(), per_point.begin() + static_cast<std::ptrdiff_t>(k), per_point.end());
        return per_point[k];
    };
    out.median_percent = rank(0.5);
    out.p90_percent = rank(0.9);
    out.energy_percent = y_ref > 0.0 ? 100.0 * dy / y_ref : 0.0;
    return out;
}

/// True when M satisfies the Metric concept (above) for encoding E.
template <class M, class E>
inline constexpr bool is_metric_v = detail::IsMetric<M, E>::value;

#define PROBEPLACE_CHECK_METRIC(M, E)                                                          \
    static_assert(::probeplace::is_metric_v<M, E>,                                            \
                  "probeplace: " #M " does not satisfy the Metric concept for " #E              \
                  " (point_count, point_error(point, coefficients), to_percent(sum)); see "     \
                  "probeplace/core/metric.hpp")

}  // namespace probeplace
