/// @file
/// @brief simplify_probe_set: the whole Simplification stage in one call, on a ProbeSet with
/// its EPs: connectivity, reference, metric, simplifier, the kept set with its tetrahedra, and
/// the errors a report gives. What `probeplace simplify` and `probeplace run` call. Needs the
/// core and the k-nearest layer (nanoflann): CMake target probeplace::knn.
///
/// ```
/// probeplace::SimplifyRequest request;                  // luminance, 3%, Delaunay, eager queue
/// request.metric.weights = probeplace::MetricWeights::chrominance_preset();
/// probeplace::SimplifyResult result = probeplace::simplify_probe_set(dense, request);
/// // result.kept: positions, coefficients, tetrahedra, source_indices; result.record: every removal
/// ```
/// The parts (Simplifier, the connectivities, Metric) stay public for callers that need them;
/// this function is written with them alone.
#pragma once

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/core/connectivity.hpp"
#include "probeplace/core/delaunay_connectivity.hpp"
#include "probeplace/core/error.hpp"
#include "probeplace/core/geometry.hpp"
#include "probeplace/core/metric.hpp"
#include "probeplace/core/probe_set.hpp"
#include "probeplace/core/simplifier.hpp"
#include "probeplace/core/visibility.hpp"
#include "probeplace/core/visible_delaunay.hpp"
#include "probeplace/knn/knearest_connectivity.hpp"

namespace probeplace {

/// How EPs are interpolated from probes: the Delaunay tetrahedra (Unity, Godot), or
/// inverse-distance weights of the k nearest probes with k chosen at run time.
struct ConnectivityChoice {
    static constexpr int kMaxNeighbours = 8;
    int neighbours = 0;  ///< 0: Delaunay; 1..kMaxNeighbours: k-nearest with this k
    /// Delaunay weights reweighted by the probes' visibility (VisibleDelaunayConnectivity; the
    /// set must hold visibility data). Not with k-nearest.
    bool visibility = false;

    /// "delaunay" or "knn:K" (K in 1..kMaxNeighbours). `option` names the setting in the error.
    static ConnectivityChoice parse(const std::string& text, const std::string& option = "connectivity") {
        if (text == "delaunay") return {0};
        if (text.rfind("knn:", 0) == 0) {
            const std::string k = text.substr(4);
            char* end = nullptr;
            const long n = std::strtol(k.c_str(), &end, 10);
            if (!k.empty() && *end == '\0' && n >= 1 && n <= kMaxNeighbours) return {static_cast<int>(n)};
        }
        throw InputError(option + ": expected delaunay or knn:K with K in 1.." + std::to_string(kMaxNeighbours) +
                         ", got \"" + text + "\"");
    }
    std::string name() const {
        return neighbours == 0 ? (visibility ? "delaunay+visibility" : "delaunay") : "knn:" + std::to_string(neighbours);
    }
};

/// The k-nearest connectivity of run-time choices: one class for every k up to the bound (a
/// class per k costs compile time), bit for bit KNearestConnectivity<k> for each k.
using RunTimeKNearest = KNearestConnectivity<ConnectivityChoice::kMaxNeighbours>;

/// The type tag with_connectivity passes: `typename decltype(tag)::type` is the connectivity.
template <class C>
struct ConnectivityTag {
    using type = C;
};

/// Calls f(ConnectivityTag<C>{}) with the connectivity type of `choice`.
template <class F>
decltype(auto) with_connectivity(const ConnectivityChoice& choice, F&& f) {
    if (choice.visibility && choice.neighbours != 0)
        throw InputError("visibility-weighted interpolation needs the Delaunay connectivity, not " + choice.name());
    if (choice.visibility) return f(ConnectivityTag<VisibleDelaunayConnectivity>{});
    if (choice.neighbours == 0) return f(ConnectivityTag<DelaunayConnectivity>{});
    return f(ConnectivityTag<RunTimeKNearest>{});
}

namespace detail {
template <class C, class = void>
struct has_lattice : std::false_type {};
template <class C>
struct has_lattice<C, std::void_t<decltype(double{std::declval<const C&>().lattice()})>> : std::true_type {};
template <class C, class = void>
struct has_set_visibility : std::false_type {};
template <class C>
struct has_set_visibility<C, std::void_t<decltype(std::declval<C&>().set_visibility(std::vector<glm::vec3>{},
                                                                                      std::vector<float>{}))>>
    : std::true_type {};
template <class C, class = void>
struct has_neighbour_count : std::false_type {};
template <class C>
struct has_neighbour_count<C, std::void_t<decltype(std::declval<C&>().set_neighbour_count(1))>> : std::true_type {};
}  // namespace detail

/// Builds connectivity C over the probes `ids` (ascending; local index i is probe ids[i]) of
/// `positions`, with `points` attached. A Delaunay build snaps to `lattice` (0: chosen from
/// the probes; pass the dense build's lattice() to later builds over subsets, so that they
/// snap the same points to the same place). A k-nearest build uses `neighbours`. A connectivity
/// that weights by visibility (VisibleDelaunayConnectivity) gets the rows of `visibility`
/// (kVisibilityFloats per probe of `positions`) of its probes; without them it gets none and
/// interpolates with plain barycentric weights (enough for topology: stars and cells).
template <class C>
struct ConnectivityBuilder {
    const std::vector<glm::vec3>* positions = nullptr;
    const std::vector<glm::vec3>* points = nullptr;
    double lattice = 0.0;
    int neighbours = 0;
    const std::vector<float>* visibility = nullptr;

    void operator()(const std::vector<std::uint32_t>& ids, C& out) const {
        std::vector<glm::vec3> q;
        q.reserve(ids.size());
        for (const auto i : ids) q.push_back((*positions)[i]);
        if constexpr (detail::has_lattice<C>::value) {
            DelaunayOptions o;
            o.lattice = lattice;
            out.build(q.data(), q.size(), o);
        } else {
            if constexpr (detail::has_neighbour_count<C>::value) {
                if (neighbours < 1) throw Error("ConnectivityBuilder: the k of the k-nearest connectivity is not set");
                out.set_neighbour_count(neighbours);
            }
            out.build(q.data(), q.size());
        }
        out.attach_points(points->data(), points->size());
        if constexpr (detail::has_set_visibility<C>::value) {
            if (!visibility) return;  // topology only (stars, cells): plain barycentric weights
            if (visibility->size() != positions->size() * kVisibilityFloats)
                throw InputError(std::string(C::kName) + ": " + std::to_string(visibility->size()) + " visibility floats for " +
                                 std::to_string(positions->size()) + " probes (expected " + std::to_string(kVisibilityFloats) +
                                 " each)");
            std::vector<float> rows;
            rows.reserve(ids.size() * kVisibilityFloats);
            for (const auto i : ids)
                rows.insert(rows.end(), visibility->begin() + static_cast<std::ptrdiff_t>(i * kVisibilityFloats),
                            visibility->begin() + static_cast<std::ptrdiff_t>((i + 1) * kVisibilityFloats));
            out.set_visibility(std::move(q), std::move(rows));
        }
    }
    /// Keeps the lattice of a build for the next ones.
    void keep_lattice_of(const C& built) {
        if constexpr (detail::has_lattice<C>::value) lattice = built.lattice();
        else (void)built;
    }
};

/// Coefficients of encoding E interpolated at `points` from the probes `ids` of a set (see
/// ConnectivityBuilder for lattice, neighbours and visibility). probes: coefficients of every probe.
template <class E, class C>
std::vector<typename E::Coefficients> interpolate_subset(const std::vector<glm::vec3>& positions,
                                                         const std::vector<std::uint32_t>& ids,
                                                         const std::vector<typename E::Coefficients>& probes,
                                                         const std::vector<glm::vec3>& points, double lattice,
                                                         int neighbours, const std::vector<float>* visibility = nullptr) {
    C connectivity;
    ConnectivityBuilder<C>{&positions, &points, lattice, neighbours, visibility}(ids, connectivity);
    std::vector<typename E::Coefficients> local(ids.size());
    for (std::size_t i = 0; i < ids.size(); ++i) local[i] = probes[ids[i]];
    return interpolate_points<E>(connectivity, local.data());
}

/// Flat probes@1 rows (3 * E::kCount floats each) as coefficient sets, and back.
template <class E>
std::vector<typename E::Coefficients> coefficient_rows(const std::vector<float>& flat) {
    constexpr std::size_t kRow = 3 * E::kCount;
    std::vector<typename E::Coefficients> out(flat.size() / kRow);
    for (std::size_t i = 0; i < out.size(); ++i)
        for (int k = 0; k < E::kCount; ++k)
            out[i][k] = {flat[i * kRow + 3 * k], flat[i * kRow + 3 * k + 1], flat[i * kRow + 3 * k + 2]};
    return out;
}

/// Points that measure a result and never steer it (validation EPs), with an optional
/// reference (empty: the dense set interpolated there).
struct ValidationPoints {
    std::vector<glm::vec3> points;
    std::vector<float> reference;  ///< empty, or points.size() rows of the set's encoding
    std::string source = "validation points";  ///< named in error messages (a file name)
};

enum class Strategy {
    queue,      ///< the Simplifier: stamped priority queue with local updates
    exhaustive  ///< the paper's prototype: every candidate rebuilt from scratch (a reference)
};

/// What to simplify to, and how.
struct SimplifyRequest {
    MetricSettings metric;              ///< weights (luminance by default), quantity, directions
    /// The metric's norm: l1 (the paper's, Metric<E>) or l2 (SquaredMetric<E>). The tolerance,
    /// the errors and the validation error are in this metric.
    MetricNorm norm = MetricNorm::l1;
    SimplifySettings settings;          ///< target, tolerance (3%), queue mode, threads, pool, progress
    ConnectivityChoice connectivity;    ///< Delaunay by default
    Strategy strategy = Strategy::queue;
    /// Hand the EPs (and reference rows) to the simplifier in spatial_order: the simplifier
    /// visits the EPs of a star together, and random order costs a fifth of the time at 10^5
    /// probes. Off for EPs that already come in spatial order (VDB leaf order). The result's
    /// EPs keep the input's order either way.
    bool spatial_order = true;
    /// Carry the input's EPs and reference over to the kept set.
    bool keep_evaluation_points = true;
    std::optional<ValidationPoints> validation;
    std::string source = "probe set";   ///< the input's name in error messages (a file name)
};

/// What simplify_probe_set found.
struct SimplifyResult {
    /// The kept probes in input order: positions, coefficients, source_indices (into the
    /// input's own source indices, if it has them), noise, pinned (re-indexed), tetrahedra
    /// (tetrahedral connectivities), and the input's EPs and reference if asked for.
    ProbeSet kept;
    std::vector<std::uint32_t> kept_ids;   ///< indices into the input, ascending
    RemovalRecord record;                  ///< every removal and the error after it
    double error_percent = 0.0;            ///< the kept set at the EPs, recomputed from scratch
    std::optional<double> validation_error_percent;
    double epsilon = 0.0;                  ///< the metric's eps (see metric.hpp)
    bool reference_given = false;          ///< the input had a reference (else: the dense set)
    /// The dense Delaunay build's lattice step (0 for other connectivities): the
    /// ConnectivityBuilder::lattice that rebuilds any subset exactly as the run did.
    double lattice = 0.0;
    unsigned threads = 1;                  ///< workers the run used
    double setup_seconds = 0.0, simplify_seconds = 0.0, finish_seconds = 0.0;
};

namespace detail {
inline double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// The Simplification stage's state for one input, in three steps that simplify_probe_set
/// runs in order and the refit (refit.hpp) reuses: the constructor builds the dense
/// connectivity, the reference and the metrics; simplify() removes probes; result(record, p)
/// builds the kept set after the record's first p removals with its errors from scratch.
template <class E, class C, class M>
struct SimplificationStage {
    using Coefficients = typename E::Coefficients;
    const ProbeSet& in;
    const SimplifyRequest& request;
    std::size_t n = 0;
    std::vector<Coefficients> probes;      ///< the input's coefficients
    std::vector<std::uint32_t> ep_order;   ///< the training EPs' order (spatial_order)
    std::vector<glm::vec3> points;         ///< the training EPs in that order
    ConnectivityBuilder<C> builder;
    C connectivity;                        ///< over every probe (the simplifier consumes it)
    std::vector<Coefficients> reference;   ///< at `points`
    M metric;
    std::optional<M> validation_metric;
    std::vector<std::uint8_t> pinned;
    double setup_seconds = 0.0;

    SimplificationStage(const ProbeSet& input, const SimplifyRequest& r) : in(input), request(r), metric(r.metric) {
        const auto t_setup = std::chrono::steady_clock::now();
        n = in.positions.size();
        if (in.evaluation_points.empty())
            throw InputError(request.source + ": /evaluation_points: missing or empty; the simplifier needs EPs");
        if (!in.reference.empty() && in.reference.size() != in.evaluation_points.size() * in.row())
            throw InputError(request.source + ": /reference: expected " + std::to_string(in.evaluation_points.size()) +
                             " rows of " + std::to_string(in.row()) + " floats");
        for (const auto p : in.pinned)
            if (p >= n) throw InputError(request.source + ": /pinned: probe " + std::to_string(p) + " is out of range");
        const auto check_finite = [&](const std::vector<glm::vec3>& v, const char* field) {
            for (std::size_t i = 0; i < v.size(); ++i)
                if (!std::isfinite(v[i].x) || !std::isfinite(v[i].y) || !std::isfinite(v[i].z))
                    throw InputError(request.source + ": /" + field + "/" + std::to_string(i) + ": coordinate is not finite");
        };
        check_finite(in.positions, "positions");
        check_finite(in.evaluation_points, "evaluation_points");
        probes = coefficient_rows<E>(in.coefficients);
        ep_order.resize(in.evaluation_points.size());
        if (request.spatial_order) ep_order = probeplace::spatial_order(in.evaluation_points.data(), ep_order.size());
        else for (std::uint32_t i = 0; i < ep_order.size(); ++i) ep_order[i] = i;
        points.resize(ep_order.size());
        for (std::size_t i = 0; i < ep_order.size(); ++i) points[i] = in.evaluation_points[ep_order[i]];

        if constexpr (detail::has_set_visibility<C>::value)
            if (in.visibility.size() != n * kVisibilityFloats)
                throw InputError(request.source + ": /visibility: " + std::string(C::kName) + " needs " +
                                 std::to_string(kVisibilityFloats) + " floats per probe (" + std::to_string(n) + " probes), got " +
                                 std::to_string(in.visibility.size()));
        builder = ConnectivityBuilder<C>{&in.positions, &points, 0.0, request.connectivity.neighbours, &in.visibility};
        std::vector<std::uint32_t> all(n);
        for (std::uint32_t i = 0; i < n; ++i) all[i] = i;
        try {
            builder(all, connectivity);
        } catch (const InputError& e) {
            throw InputError(request.source + ": /positions: " + e.what());
        }
        builder.keep_lattice_of(connectivity);
        if (in.reference.empty()) {
            reference = interpolate_points<E>(connectivity, probes.data());
        } else {
            const auto rows = coefficient_rows<E>(in.reference);
            for (const std::uint32_t e : ep_order) reference.push_back(rows[e]);
        }
        metric.set_reference(reference.data(), reference.size());

        // Validation EPs: measured, never optimised.
        if (request.validation) {
            const ValidationPoints& v = *request.validation;
            if (!v.reference.empty() && v.reference.size() != v.points.size() * in.row())
                throw InputError(v.source + ": /reference: expected " + std::to_string(v.points.size()) + " rows of " +
                                 std::to_string(in.row()) + " floats");
            std::vector<Coefficients> values;
            if (v.reference.empty()) {
                try {
                    values = interpolate_subset<E, C>(in.positions, all, probes, v.points, builder.lattice, builder.neighbours,
                                                      builder.visibility);
                } catch (const InputError& e) {
                    throw InputError(v.source + ": /points: " + e.what());
                }
            } else {
                values = coefficient_rows<E>(v.reference);
            }
            validation_metric.emplace(request.metric);
            validation_metric->set_reference(values.data(), values.size());
        }
        pinned.assign(n, 0);
        for (const auto p : in.pinned) pinned[p] = 1;
        setup_seconds = seconds_since(t_setup);
    }

    /// Runs the removal loop with `settings` (the request's, or a variant of them) once.
    RemovalRecord simplify(const SimplifySettings& settings) {
        if (request.strategy == Strategy::exhaustive)
            return simplify_exhaustive<E, C>(builder, n, probes.data(), metric, settings, pinned.data());
        Simplifier<E, C, M> simplifier(connectivity, probes.data(), metric, pinned.data());
        return simplifier.run(settings);
    }

    /// The validation metric's error (percent) of `coefficients` (one per probe of `kept`).
    double validation_error(const std::vector<std::uint32_t>& kept, const std::vector<Coefficients>& all_coefficients) const {
        const auto values = interpolate_subset<E, C>(in.positions, kept, all_coefficients, request.validation->points,
                                                     builder.lattice, builder.neighbours, builder.visibility);
        CompensatedSum sum;
        for (std::size_t i = 0; i < values.size(); ++i) sum.add(validation_metric->point_error(i, values[i]));
        return validation_metric->to_percent(sum.value());
    }

    /// The training error (percent, this stage's metric) of the probes `kept` (ascending) with
    /// coefficients `values` (one per input probe).
    double kept_error(const std::vector<std::uint32_t>& kept, const std::vector<Coefficients>& values) const {
        C c;
        builder(kept, c);
        std::vector<Coefficients> local;
        local.reserve(kept.size());
        for (const auto i : kept) local.push_back(values[i]);
        return global_error<E>(c, local.data(), metric);
    }

    /// The result after the first `prefix` removals of `record`, with the kept probes'
    /// coefficients from `coefficients` (one row per input probe; the input's when null). `kept`
    /// (ascending), when given, replaces the prefix's kept set (a set refined by swaps).
    SimplifyResult result(RemovalRecord record, std::size_t prefix, const std::vector<Coefficients>* coefficients = nullptr,
                          const std::vector<std::uint32_t>* kept_override = nullptr) const {
        const auto t_finish = std::chrono::steady_clock::now();
        const std::vector<Coefficients>& values = coefficients ? *coefficients : probes;
        SimplifyResult result;
        result.threads = request.settings.pool ? request.settings.pool->size() : std::max(1u, request.settings.threads);
        result.setup_seconds = setup_seconds;
        result.kept_ids = kept_override ? *kept_override : apply_prefix(record, prefix, n);
        result.record = std::move(record);
        const std::vector<std::uint32_t>& kept = result.kept_ids;
        // The final connectivity is built over the kept probes alone: its ids are the output's.
        C final_connectivity;
        builder(kept, final_connectivity);
        std::vector<Coefficients> kept_probes;
        for (const auto i : kept) kept_probes.push_back(values[i]);
        result.error_percent = global_error<E>(final_connectivity, kept_probes.data(), metric);
        if (validation_metric) result.validation_error_percent = validation_error(kept, values);
        result.epsilon = metric.epsilon();
        result.lattice = builder.lattice;
        result.reference_given = !in.reference.empty();

        ProbeSet& out = result.kept;
        out.encoding = in.encoding;
        std::vector<std::uint32_t> new_index(n, kNone);
        for (std::uint32_t i = 0; i < kept.size(); ++i) {
            const std::uint32_t p = kept[i];
            new_index[p] = i;
            out.positions.push_back(in.positions[p]);
            for (int k = 0; k < E::kCount; ++k)
                for (int c = 0; c < 3; ++c) out.coefficients.push_back(values[p][k][c]);
            out.source_indices.push_back(in.source_indices.empty() ? p : in.source_indices[p]);
            if (!in.noise.empty()) out.noise.push_back(in.noise[p]);
            if (!in.visibility.empty())
                out.visibility.insert(out.visibility.end(), in.visibility.begin() + static_cast<std::ptrdiff_t>(p * kVisibilityFloats),
                                      in.visibility.begin() + static_cast<std::ptrdiff_t>((p + 1) * kVisibilityFloats));
        }
        for (const auto p : in.pinned)
            if (new_index[p] != kNone) out.pinned.push_back(new_index[p]);
        if (request.keep_evaluation_points) {
            out.evaluation_points = in.evaluation_points;
            out.reference = in.reference;
        }
        if constexpr (connectivity_traits<C>::kTetrahedral) out.tetrahedra = final_connectivity.tetrahedra();
        result.finish_seconds = seconds_since(t_finish);
        return result;
    }
};

template <class E, class C, class M>
SimplifyResult simplify_probe_set(const ProbeSet& in, const SimplifyRequest& request) {
    SimplificationStage<E, C, M> stage(in, request);
    const auto t_simplify = std::chrono::steady_clock::now();
    RemovalRecord record = stage.simplify(request.settings);
    const double simplify_seconds = seconds_since(t_simplify);
    const std::size_t removals = record.order.size();
    SimplifyResult result = stage.result(std::move(record), removals);
    result.simplify_seconds = simplify_seconds;
    return result;
}
}  // namespace detail

/// Checks `dense` against `request` (encoding, coefficient rows) and calls
/// f(encoding tag, connectivity tag, metric tag) with the types they name: `typename
/// decltype(tag)::type` is each. What simplify_probe_set and simplify_and_refit dispatch with.
template <class F>
decltype(auto) with_stage_types(const ProbeSet& dense, const SimplifyRequest& request, F&& f) {
    if (dense.count() == 0)
        throw InputError(request.source + ": /encoding: unknown encoding \"" + dense.encoding + "\"");
    if (dense.coefficients.size() != dense.positions.size() * dense.row())
        throw InputError(request.source + ": /coefficients: expected " + std::to_string(dense.positions.size()) +
                         " rows of " + std::to_string(dense.row()) + " floats");
    return with_encoding(dense.encoding, [&](auto encoding) {
        using E = typename decltype(encoding)::type;
        return with_connectivity(request.connectivity, [&](auto connectivity) {
            return with_metric<E>(request.norm, [&](auto metric) { return f(encoding, connectivity, metric); });
        });
    });
}

/// Simplifies a dense probe set with its EPs (see the file comment): builds the connectivity
/// the request names, takes the set's reference (or the dense interpolation at the EPs),
/// removes probes until the request's target or tolerance, and returns the kept set with the
/// removal record and its errors, recomputed from scratch. Pinned probes are never removed.
/// Throws InputError naming request.source (or the validation points' source) and the field
/// on inconsistent input; Cancelled never (a cancelled run returns its record so far).
inline SimplifyResult simplify_probe_set(const ProbeSet& dense, const SimplifyRequest& request) {
    return with_stage_types(dense, request, [&](auto encoding, auto connectivity, auto metric) {
        return detail::simplify_probe_set<typename decltype(encoding)::type, typename decltype(connectivity)::type,
                                          typename decltype(metric)::type>(dense, request);
    });
}

}  // namespace probeplace
