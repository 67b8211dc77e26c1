// simplify_probe_set, the one-call entry point, against the parts assembled by hand and
// recomputed from scratch; the encoding and connectivity dispatch; the Connectivity and
// Metric concepts, and that the optional accelerators change no result.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <string>

#include "probeplace/simplify_probe_set.hpp"

using namespace probeplace;

namespace {

/// A 6x4x6 grid of SH2 probes with a smooth coefficient field, 1,500 EPs inside, two pinned
/// probes, noise and source indices of an earlier stage.
ProbeSet dense_set(std::uint32_t seed = 3) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0, 1);
    ProbeSet s;
    s.encoding = "sh2";
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 4; ++j)
            for (int k = 0; k < 6; ++k) s.positions.push_back({i / 5.0f, j / 3.0f, k / 5.0f});
    for (std::size_t p = 0; p < s.positions.size(); ++p) {
        const glm::vec3 x = s.positions[p];
        for (int k = 0; k < 4; ++k)
            for (int ch = 0; ch < 3; ++ch)
                s.coefficients.push_back((k == 0 ? 3.0f : 0.5f) + std::sin((2.0f + k + ch) * x.x + 1.7f * x.y * x.y + 2.3f * x.z));
        s.noise.push_back(0.001f * float(p % 7));
        s.source_indices.push_back(static_cast<std::uint32_t>(1000 + 2 * p));
    }
    for (int e = 0; e < 1500; ++e) s.evaluation_points.push_back({0.02f + 0.96f * u(rng), 0.02f + 0.96f * u(rng), 0.02f + 0.96f * u(rng)});
    s.pinned = {10, 77};
    return s;
}

/// A connectivity with the required core of the concept alone, forwarding to Delaunay: no
/// replicas, no lazily completed trials, no location cache, no exported tetrahedra.
class CoreOnlyDelaunay {
public:
    static constexpr int kInfluences = 4;
    static constexpr const char* kName = "core-only delaunay";
    using Workspace = DelaunayConnectivity::Workspace;
    using Trial = DelaunayConnectivity::Trial;
    explicit CoreOnlyDelaunay(DelaunayConnectivity& d) : d_(d) {}
    std::size_t probe_count() const { return d_.probe_count(); }
    std::size_t point_count() const { return d_.point_count(); }
    bool is_live(std::uint32_t p) const { return d_.is_live(p); }
    bool removable(std::uint32_t p) const { return d_.removable(p); }
    const std::uint32_t* influence_probes(std::size_t e) const { return d_.influence_probes(e); }
    const float* influence_weights(std::size_t e) const { return d_.influence_weights(e); }
    bool trial_removal(std::uint32_t p, Workspace& ws, Trial& t) const { return d_.trial_removal(p, ws, t); }
    void commit(const Trial& t) { d_.commit(t); }

private:
    DelaunayConnectivity& d_;
};

/// The paper's metric behind the required core of the Metric concept alone.
struct CoreOnlyMetric {
    const Metric<SH2>& m;
    std::size_t point_count() const { return m.point_count(); }
    double point_error(std::size_t e, const SH2::Coefficients& c) const { return m.point_error(e, c); }
    double to_percent(double sum) const { return m.to_percent(sum); }
};

struct NoCommit {  // a connectivity without commit(): not a Connectivity
    static constexpr int kInfluences = 4;
    static constexpr const char* kName = "broken";
    using Workspace = DelaunayConnectivity::Workspace;
    using Trial = DelaunayConnectivity::Trial;
    std::size_t probe_count() const { return 0; }
    std::size_t point_count() const { return 0; }
    bool is_live(std::uint32_t) const { return false; }
    bool removable(std::uint32_t) const { return false; }
    const std::uint32_t* influence_probes(std::size_t) const { return nullptr; }
    const float* influence_weights(std::size_t) const { return nullptr; }
    bool trial_removal(std::uint32_t, Workspace&, Trial&) const { return false; }
};
struct ReplicableButNotCopyable : CoreOnlyDelaunay {
    static constexpr bool kReplicable = true;
    using CoreOnlyDelaunay::CoreOnlyDelaunay;
    ReplicableButNotCopyable(const ReplicableButNotCopyable&) = delete;
};
struct NoPercent {
    std::size_t point_count() const { return 0; }
    double point_error(std::size_t, const SH2::Coefficients&) const { return 0; }
};

}  // namespace

// The concepts, checked at compile time: the shipped policies satisfy them, the broken ones
// are told apart, and the traits see exactly the accelerators each one has.
static_assert(is_connectivity_v<DelaunayConnectivity>);
static_assert(is_connectivity_v<KNearestConnectivity<4>>);
static_assert(is_connectivity_v<CoreOnlyDelaunay>);
static_assert(!is_connectivity_v<NoCommit>);
static_assert(!is_connectivity_v<ReplicableButNotCopyable>);
static_assert(connectivity_traits<DelaunayConnectivity>::kReplicable && connectivity_traits<DelaunayConnectivity>::kLocationCache &&
              connectivity_traits<DelaunayConnectivity>::kCompletesTrials && connectivity_traits<DelaunayConnectivity>::kTetrahedral);
static_assert(!connectivity_traits<CoreOnlyDelaunay>::kReplicable && !connectivity_traits<CoreOnlyDelaunay>::kLocationCache &&
              !connectivity_traits<CoreOnlyDelaunay>::kCompletesTrials && !connectivity_traits<CoreOnlyDelaunay>::kTetrahedral);
static_assert(connectivity_traits<KNearestConnectivity<8>>::kRunTimeInfluences && !connectivity_traits<KNearestConnectivity<8>>::kTetrahedral);
static_assert(is_metric_v<Metric<SH3>, SH3> && is_metric_v<CoreOnlyMetric, SH2> && !is_metric_v<NoPercent, SH2>);

TEST(Dispatch, EncodingNamesBecomeTheirTypes) {
    for (const std::string name : {"sh2", "sh3", "ambient_cube"})
        EXPECT_EQ(with_encoding(name, [](auto tag) { return std::string(decltype(tag)::type::kName); }), name);
    EXPECT_EQ(with_encoding("sh3", [](auto tag) { return decltype(tag)::type::kCount; }), 9);
    try {
        with_encoding("sh4", [](auto) { return 0; });
        FAIL() << "sh4 accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("\"sh4\""), std::string::npos) << e.what();
    }
}

TEST(Dispatch, ConnectivityChoicesParseAndName) {
    EXPECT_EQ(ConnectivityChoice::parse("delaunay").neighbours, 0);
    EXPECT_EQ(ConnectivityChoice::parse("knn:5").neighbours, 5);
    EXPECT_EQ(ConnectivityChoice::parse("knn:8").name(), "knn:8");
    EXPECT_EQ(with_connectivity(ConnectivityChoice{3}, [](auto tag) { return decltype(tag)::type::kInfluences; }), 8);
    for (const std::string bad : {"knn:0", "knn:9", "knn:", "knn:2x", "voronoi"}) {
        try {
            ConnectivityChoice::parse(bad, "--connectivity");
            ADD_FAILURE() << bad << " accepted";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("--connectivity"), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find("\"" + bad + "\""), std::string::npos) << e.what();
        }
    }
}

// The one call against the recipe of parts, written out here: the same removals, and every
// figure it reports recomputed from scratch on fresh connectivities over the kept probes.
TEST(SimplifyProbeSet, EqualsThePartsAndReportsErrorsRecomputedFromScratch) {
    const ProbeSet dense = dense_set();
    const std::size_t n = dense.positions.size();
    std::vector<glm::vec3> validation;
    std::mt19937 rng(9);
    std::uniform_real_distribution<float> u(0.05f, 0.95f);
    for (int i = 0; i < 700; ++i) validation.push_back({u(rng), u(rng), u(rng)});
    SimplifyRequest q;
    q.metric.weights = MetricWeights::chrominance_preset();
    q.settings.tolerance_percent = 2.0;
    q.settings.threads = 2;
    q.spatial_order = false;  // the parts below get the EPs in the input's order
    q.validation = ValidationPoints{validation, {}, "validation.json"};
    const SimplifyResult r = simplify_probe_set(dense, q);

    // The parts.
    const auto probes = coefficient_rows<SH2>(dense.coefficients);
    DelaunayConnectivity c;
    c.build(dense.positions.data(), n);
    c.attach_points(dense.evaluation_points.data(), dense.evaluation_points.size());
    const auto reference = interpolate_points<SH2>(c, probes.data());
    Metric<SH2> metric(q.metric);
    metric.set_reference(reference.data(), reference.size());
    std::vector<std::uint8_t> pinned(n, 0);
    pinned[10] = pinned[77] = 1;
    SimplifySettings ss = q.settings;
    ss.threads = 1;
    const RemovalRecord expected = Simplifier<SH2, DelaunayConnectivity>(c, probes.data(), metric, pinned.data()).run(ss);
    EXPECT_EQ(r.record.order, expected.order);
    EXPECT_EQ(r.record.error_after, expected.error_after);
    EXPECT_EQ(r.record.stop, StopReason::tolerance);
    ASSERT_GT(r.record.order.size(), 20u);

    // The kept set: ascending input ids, rows copied, pins re-indexed, sources composed.
    const auto kept = apply_prefix(expected, expected.order.size(), n);
    EXPECT_EQ(r.kept_ids, kept);
    ASSERT_EQ(r.kept.positions.size(), kept.size());
    std::vector<std::uint32_t> pins;
    for (std::uint32_t i = 0; i < kept.size(); ++i) {
        EXPECT_EQ(r.kept.positions[i], dense.positions[kept[i]]);
        EXPECT_EQ(r.kept.source_indices[i], 1000 + 2 * kept[i]);
        EXPECT_EQ(r.kept.noise[i], dense.noise[kept[i]]);
        for (int k = 0; k < 12; ++k) EXPECT_EQ(r.kept.coefficients[12 * i + k], dense.coefficients[12 * kept[i] + k]);
        if (kept[i] == 10 || kept[i] == 77) pins.push_back(i);
    }
    EXPECT_EQ(r.kept.pinned, pins);
    EXPECT_EQ(pins.size(), 2u);
    EXPECT_EQ(r.kept.evaluation_points, dense.evaluation_points);

    // Errors and tetrahedra from scratch: the kept positions alone, as an engine would see them.
    DelaunayConnectivity fresh;
    fresh.build(r.kept.positions.data(), r.kept.positions.size());
    fresh.attach_points(dense.evaluation_points.data(), dense.evaluation_points.size());
    const auto kept_probes = coefficient_rows<SH2>(r.kept.coefficients);
    EXPECT_NEAR(r.error_percent, global_error<SH2>(fresh, kept_probes.data(), metric), 1e-9);
    EXPECT_LE(r.error_percent, 2.0 + 1e-9);
    auto sorted = [](std::vector<std::array<std::uint32_t, 4>> t) {
        for (auto& x : t) std::sort(x.begin(), x.end());
        std::sort(t.begin(), t.end());
        return t;
    };
    EXPECT_EQ(sorted(r.kept.tetrahedra), sorted(fresh.tetrahedra()));

    DelaunayConnectivity dense_at_validation, kept_at_validation;
    dense_at_validation.build(dense.positions.data(), n);
    dense_at_validation.attach_points(validation.data(), validation.size());
    kept_at_validation.build(r.kept.positions.data(), r.kept.positions.size());
    kept_at_validation.attach_points(validation.data(), validation.size());
    const auto validation_reference = interpolate_points<SH2>(dense_at_validation, probes.data());
    Metric<SH2> validation_metric(q.metric);
    validation_metric.set_reference(validation_reference.data(), validation_reference.size());
    ASSERT_TRUE(r.validation_error_percent.has_value());
    EXPECT_NEAR(*r.validation_error_percent, global_error<SH2>(kept_at_validation, kept_probes.data(), validation_metric), 1e-9);
    EXPECT_GT(*r.validation_error_percent, 0.0);
}

// k-nearest at run time down to a count: the count is met, no tetrahedra are exported, and
// the reported error is that of the kept probes recomputed with KNearestConnectivity<4>.
TEST(SimplifyProbeSet, KNearestAndATargetCount) {
    const ProbeSet dense = dense_set(5);
    SimplifyRequest q;
    q.connectivity = ConnectivityChoice::parse("knn:4");
    q.settings.tolerance_percent = -1;
    q.settings.target_count = 40;
    const SimplifyResult r = simplify_probe_set(dense, q);
    EXPECT_EQ(r.kept.positions.size(), 40u);
    EXPECT_EQ(r.record.stop, StopReason::target);
    EXPECT_TRUE(r.kept.tetrahedra.empty());  // k-nearest exports no tetrahedra
    // From scratch: k-nearest over the kept probes, the EPs in the order the call used.
    const auto order = spatial_order(dense.evaluation_points.data(), dense.evaluation_points.size());
    std::vector<glm::vec3> points;
    for (const auto e : order) points.push_back(dense.evaluation_points[e]);
    const auto probes = coefficient_rows<SH2>(dense.coefficients);
    KNearestConnectivity<4> all, kept;
    all.build(dense.positions.data(), dense.positions.size());
    all.attach_points(points.data(), points.size());
    kept.build(r.kept.positions.data(), r.kept.positions.size());
    kept.attach_points(points.data(), points.size());
    const auto reference = interpolate_points<SH2>(all, probes.data());
    Metric<SH2> metric(q.metric);
    metric.set_reference(reference.data(), reference.size());
    const auto kept_probes = coefficient_rows<SH2>(r.kept.coefficients);
    EXPECT_NEAR(r.error_percent, global_error<SH2>(kept, kept_probes.data(), metric), 1e-9);
}

TEST(SimplifyProbeSet, InconsistentInputIsRefusedNamingTheSourceAndField) {
    const auto refused = [](ProbeSet s, const std::string& field) {
        SimplifyRequest q;
        q.source = "dense.json";
        try {
            simplify_probe_set(s, q);
            ADD_FAILURE() << field << " accepted";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find("dense.json: " + field), std::string::npos) << e.what();
        }
    };
    ProbeSet s = dense_set();
    s.evaluation_points.clear();
    refused(s, "/evaluation_points");
    s = dense_set();
    s.coefficients.pop_back();
    refused(s, "/coefficients");
    s = dense_set();
    s.pinned.push_back(5000);
    refused(s, "/pinned");
    s = dense_set();
    s.reference.assign(7, 1.0f);
    refused(s, "/reference");
    s = dense_set();
    s.encoding = "sh4";
    refused(s, "/encoding");
}

// The optional accelerators change no result: the core-only connectivity (no replicas, no lazy
// hole completion, no location cache) and the core-only metric (no prefetch) remove the same
// probes in the same order, with the same errors, on 1 and 2 threads, eager and lazy.
TEST(Concepts, OptionalAcceleratorsChangeNothing) {
    const ProbeSet dense = dense_set(11);
    const auto probes = coefficient_rows<SH2>(dense.coefficients);
    for (const QueueMode mode : {QueueMode::eager, QueueMode::lazy})
        for (const unsigned threads : {1u, 2u}) {
            SimplifySettings ss;
            ss.tolerance_percent = 3.0;
            ss.mode = mode;
            ss.threads = threads;
            DelaunayConnectivity full, wrapped;
            for (DelaunayConnectivity* c : {&full, &wrapped}) {
                c->build(dense.positions.data(), dense.positions.size());
                c->attach_points(dense.evaluation_points.data(), dense.evaluation_points.size());
            }
            const auto reference = interpolate_points<SH2>(full, probes.data());
            Metric<SH2> metric;
            metric.set_reference(reference.data(), reference.size());
            const RemovalRecord a = Simplifier<SH2, DelaunayConnectivity>(full, probes.data(), metric).run(ss);
            CoreOnlyDelaunay core(wrapped);
            const CoreOnlyMetric core_metric{metric};
            const RemovalRecord b =
                Simplifier<SH2, CoreOnlyDelaunay, CoreOnlyMetric>(core, probes.data(), core_metric).run(ss);
            EXPECT_EQ(a.order, b.order) << int(mode) << " " << threads;
            EXPECT_EQ(a.error_after, b.error_after);
            EXPECT_GT(a.order.size(), 30u);
        }
}
