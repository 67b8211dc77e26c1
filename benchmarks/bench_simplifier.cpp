// The simplifier. Run: probeplace_benchmarks --benchmark_filter=Simplify
// Goals (issue 7):
// - the prototype's office case (108 probes on 6x3x6, 128 EPs, chrominance, tolerance 3%):
//   the prototype took 40.39 s; goal under 5 ms. Simplify_Office/<directions>/<threads>/<kept
//   pool>/<lazy>: directions 0 = averaged; kept pool 1 = workers from a pool kept across runs;
//   lazy 1 = the lazy queue (eager, 0, reproduces the prototype's exhaustive order).
// - queue against exhaustive, 500 probes / 2000 EPs down to 50%: goal ratio >= 1000.
// - scale: 50x40x50 grid (1e5 probes), 2e5 EPs, SH3, Delaunay, down to 10%: goal under 30 s on
//   2 cores; 1e6 probes / 2e6 EPs: under 5 minutes and 4 GB; time close to N log N.
//   Simplify_Scale/<size>/<threads>/<spatial>: the EPs in spatial order (1, how the tool and
//   the pipeline hand them over) or in random order (0).
// - k-nearest with k chosen at run time (the tool's knn:K is KNearestConnectivity<8> with
//   set_neighbour_count(K)): Simplify_KNearest/<K>/<k>, 3,200 probes on 20x8x20, 8,000 EPs, to
//   25%, SH3, 32 directions, one thread. Limit: <8> with k = 4 within 10% of <4> (same order).
#include <benchmark/benchmark.h>

#include <chrono>
#include <fstream>
#include <random>

#include "probeplace/knn.hpp"

using namespace probeplace;

namespace {

template <class E>
struct Case {
    std::vector<glm::vec3> probes, points;
    std::vector<typename E::Coefficients> coefficients;
};

template <class E>
Case<E> grid_case(int nx, int ny, int nz, std::size_t points, bool synthetic_projection = true) {
    Case<E> c;
    for (int i = 0; i < nx; ++i)
        for (int j = 0; j < ny; ++j)
            for (int k = 0; k < nz; ++k)
                c.probes.push_back({0.02f + 0.96f * i / float(nx - 1), 0.02f + 0.96f * j / float(ny - 1), 0.02f + 0.96f * k / float(nz - 1)});
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(0.02f, 0.98f);
    for (std::size_t e = 0; e < points; ++e) c.points.push_back({u(rng), u(rng), u(rng)});
    for (const auto& p : c.probes) {
        if (synthetic_projection) {
            c.coefficients.push_back(synthetic_room<E>(glm::dvec3(p)));
        } else {  // cheap analytic coefficients for very large sets
            typename E::Coefficients x{};
            for (int k = 0; k < E::kCount; ++k)
                x[k] = glm::vec3(1.0f + 0.5f * std::sin(7.0f * p.x + k), 1.0f + 0.5f * std::cos(5.0f * p.y - k), 1.0f + 0.4f * std::sin(6.0f * p.z + 2 * k)) * (k == 0 ? 3.0f : 0.3f);
            c.coefficients.push_back(x);
        }
    }
    return c;
}

/// Builds the connectivity, the dense reference and the simplifier, and runs it. loop_seconds
/// (optional) receives the time of Simplifier::run alone (initial costs and the removals).
template <class E, class C>
RemovalRecord run(const Case<E>& c, const MetricSettings& ms, const SimplifySettings& ss,
                  double* loop_seconds = nullptr) {
    C conn;
    conn.build(c.probes.data(), c.probes.size());
    conn.attach_points(c.points.data(), c.points.size());
    const auto ref = interpolate_points<E>(conn, c.coefficients.data());
    Metric<E> metric(ms);
    metric.set_reference(ref.data(), ref.size());
    Simplifier<E, C> s(conn, c.coefficients.data(), metric);
    const auto t0 = std::chrono::steady_clock::now();
    RemovalRecord record = s.run(ss);
    if (loop_seconds) *loop_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return record;
}

/// Reorders EPs by spatial_order, as `probeplace simplify` hands them over.
void in_spatial_order(std::vector<glm::vec3>& points) {
    const auto order = spatial_order(points.data(), points.size());
    std::vector<glm::vec3> sorted(order.size());
    for (std::size_t i = 0; i < order.size(); ++i) sorted[i] = points[order[i]];
    points.swap(sorted);
}

std::size_t peak_rss() {
    std::ifstream status("/proc/self/status");
    std::string line;
    while (std::getline(status, line))
        if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) * 1024;
    return 0;
}

void Simplify_Office(benchmark::State& state) {
    const auto c = grid_case<SH3>(6, 3, 6, 128);
    MetricSettings ms;
    ms.weights = MetricWeights::chrominance_preset();
    ms.directions = int(state.range(0));
    SimplifySettings ss;  // tolerance 3%
    ss.threads = unsigned(state.range(1));
    // range(2) = 1: the workers come from a pool kept across runs, as an engine's job system
    // or a tool running several simplifications would keep them; 0: each run starts its own.
    ThreadPool pool(ss.threads);
    if (state.range(2)) ss.pool = &pool;
    // range(3) = 1: lazy queue (stale entries recomputed when they reach the top; its order
    // may differ from the exhaustive one, which eager mode, 0, reproduces).
    if (state.range(3)) ss.mode = QueueMode::lazy;
    std::size_t kept = 0, trials = 0;
    double error = 0, loop_s = 0, loop_total_s = 0;
    for (auto _ : state) {
        const auto r = run<SH3, DelaunayConnectivity>(c, ms, ss, &loop_s);
        loop_total_s += loop_s;
        kept = c.probes.size() - r.order.size();
        error = r.error_after.empty() ? 0 : r.error_after.back();
        trials = r.cost_evaluations;
    }
    state.counters["kept"] = double(kept);
    state.counters["error_pct"] = error;
    state.counters["trials"] = double(trials);
    state.counters["prototype_s"] = 40.39;
    // Simplifier::run alone (initial costs and removals, with the thread start), the stage the
    // prototype's 40.39 s times; the benchmark's own time adds the Setup stage's
    // tetrahedralization, EP location and reference (about 1 ms here).
    state.counters["simplify_ms"] = 1e3 * loop_total_s / double(state.iterations());
}

void Simplify_QueueVsExhaustive(benchmark::State& state) {
    const auto c = grid_case<SH2>(10, 5, 10, 2000);
    MetricSettings ms;
    ms.weights = MetricWeights::chrominance_preset();
    SimplifySettings ss;
    ss.target_fraction = 0.5;
    ss.tolerance_percent = -1;
    double queue_s = 0, exhaustive_s = 0;
    bool same = false;
    for (auto _ : state) {
        const auto t0 = std::chrono::steady_clock::now();
        const auto q = run<SH2, DelaunayConnectivity>(c, ms, ss);
        const auto t1 = std::chrono::steady_clock::now();
        DelaunayConnectivity dense;
        dense.build(c.probes.data(), c.probes.size());
        dense.attach_points(c.points.data(), c.points.size());
        const auto ref = interpolate_points<SH2>(dense, c.coefficients.data());
        Metric<SH2> metric(ms);
        metric.set_reference(ref.data(), ref.size());
        auto build = [&](const std::vector<std::uint32_t>& ids, DelaunayConnectivity& out) {
            std::vector<glm::vec3> p;
            for (auto i : ids) p.push_back(c.probes[i]);
            DelaunayOptions o;
            o.lattice = dense.triangulation().lattice();
            out.build(p.data(), p.size(), o);
            out.attach_points(c.points.data(), c.points.size());
        };
        const auto t2 = std::chrono::steady_clock::now();
        const auto x = simplify_exhaustive<SH2, DelaunayConnectivity>(build, c.probes.size(), c.coefficients.data(), metric, ss);
        const auto t3 = std::chrono::steady_clock::now();
        queue_s = std::chrono::duration<double>(t1 - t0).count();
        exhaustive_s = std::chrono::duration<double>(t3 - t2).count();
        same = q.order == x.order;
    }
    state.counters["queue_s"] = queue_s;
    state.counters["exhaustive_s"] = exhaustive_s;
    state.counters["ratio"] = exhaustive_s / queue_s;
    state.counters["same_order"] = same ? 1 : 0;
}

void Simplify_Scale(benchmark::State& state) {
    // range(0): probes per side scale index; grid nx*ny*nz ~ N, EPs = 2N.
    const int which = int(state.range(0));
    const int dims[3][3] = {{25, 16, 25}, {50, 40, 50}, {100, 100, 100}};
    const auto& d = dims[which];
    const std::size_t n = std::size_t(d[0]) * d[1] * d[2];
    auto c = grid_case<SH3>(d[0], d[1], d[2], 2 * n, false);
    // range(2) = 1: the EPs in spatial_order, as `probeplace simplify` passes them (and as the
    // pipeline's VDB scatter makes them); 0: in the random order they were drawn in.
    const bool spatial = state.range(2) != 0;
    if (spatial) in_spatial_order(c.points);
    MetricSettings ms;
    SimplifySettings ss;
    ss.target_fraction = 0.1;
    ss.tolerance_percent = -1;
    ss.threads = unsigned(state.range(1));
    std::size_t removed = 0;
    double loop_s = 0.0;
    for (auto _ : state) removed = run<SH3, DelaunayConnectivity>(c, ms, ss, &loop_s).order.size();
    state.counters["probes"] = double(n);
    state.counters["simplify_s"] = loop_s;  // the rest of the time: tetrahedralization, EPs, reference
    state.counters["removed"] = double(removed);
    state.counters["peak_rss_MB"] = double(peak_rss()) / 1e6;
}

void Simplify_LazyVsEager(benchmark::State& state) {
    // Quality benchmark for the lazy mode: same input, same tolerance (3%), chrominance.
    const auto c = grid_case<SH3>(12, 6, 12, 4000);
    MetricSettings ms;
    ms.weights = MetricWeights::chrominance_preset();
    SimplifySettings eager, lazy;
    lazy.mode = QueueMode::lazy;
    RemovalRecord e, l;
    double eager_s = 0, lazy_s = 0;
    for (auto _ : state) {
        const auto t0 = std::chrono::steady_clock::now();
        e = run<SH3, DelaunayConnectivity>(c, ms, eager);
        const auto t1 = std::chrono::steady_clock::now();
        l = run<SH3, DelaunayConnectivity>(c, ms, lazy);
        const auto t2 = std::chrono::steady_clock::now();
        eager_s = std::chrono::duration<double>(t1 - t0).count();
        lazy_s = std::chrono::duration<double>(t2 - t1).count();
    }
    std::size_t common = 0;
    while (common < e.order.size() && common < l.order.size() && e.order[common] == l.order[common]) ++common;
    state.counters["eager_kept"] = double(c.probes.size() - e.order.size());
    state.counters["lazy_kept"] = double(c.probes.size() - l.order.size());
    state.counters["eager_error"] = e.error_after.empty() ? 0 : e.error_after.back();
    state.counters["lazy_error"] = l.error_after.empty() ? 0 : l.error_after.back();
    state.counters["same_prefix"] = double(common);
    state.counters["eager_evals"] = double(e.cost_evaluations);
    state.counters["lazy_evals"] = double(l.cost_evaluations);
    state.counters["eager_s"] = eager_s;
    state.counters["lazy_s"] = lazy_s;
}

template <int K>
void Simplify_KNearest(benchmark::State& state) {
    auto c = grid_case<SH3>(20, 8, 20, 8000, false);
    in_spatial_order(c.points);
    const int k = int(state.range(0));
    MetricSettings ms;
    ms.weights = MetricWeights::chrominance_preset();
    SimplifySettings ss;
    ss.target_fraction = 0.25;
    ss.tolerance_percent = -1;
    std::uint64_t hash = 0;
    double loop_s = 0;
    for (auto _ : state) {
        KNearestConnectivity<K> conn;
        if (k != K) conn.set_neighbour_count(k);
        conn.build(c.probes.data(), c.probes.size());
        conn.attach_points(c.points.data(), c.points.size());
        const auto ref = interpolate_points<SH3>(conn, c.coefficients.data());
        Metric<SH3> metric(ms);
        metric.set_reference(ref.data(), ref.size());
        Simplifier<SH3, KNearestConnectivity<K>> s(conn, c.coefficients.data(), metric);
        const auto t0 = std::chrono::steady_clock::now();
        const RemovalRecord r = s.run(ss);
        loop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        hash = 1469598103934665603ull;
        for (const auto p : r.order) hash = (hash ^ p) * 1099511628211ull;
    }
    state.counters["simplify_s"] = loop_s;
    state.counters["order_hash_low16"] = double(hash & 0xFFFF);  // equal across K at the same k
}

void smoke_Office(benchmark::State& state) {
    const auto c = grid_case<SH2>(6, 3, 6, 128);
    MetricSettings ms;
    ms.weights = MetricWeights::chrominance_preset();
    for (auto _ : state) benchmark::DoNotOptimize(run<SH2, DelaunayConnectivity>(c, ms, SimplifySettings{}).order.size());
}

}  // namespace

// Args: directions (0 = averaged), threads, kept pool, lazy.
BENCHMARK(Simplify_Office)
    ->Args({32, 1, 0, 0})->Args({32, 2, 0, 0})->Args({0, 1, 0, 0})->Args({0, 2, 0, 0})  // threads per run
    ->Args({32, 2, 1, 0})->Args({0, 2, 1, 0})                                           // kept pool
    ->Args({32, 1, 0, 1})->Args({0, 1, 0, 1})                                           // lazy queue
    ->Unit(benchmark::kMillisecond);
BENCHMARK(Simplify_LazyVsEager)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(Simplify_QueueVsExhaustive)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(Simplify_Scale)
    ->Args({0, 2, 1})->Args({1, 2, 1})->Args({2, 2, 1})  // EPs in spatial order
    ->Args({0, 2, 0})->Args({1, 2, 0})->Args({2, 2, 0})  // EPs in random order
    ->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_TEMPLATE(Simplify_KNearest, 4)->Arg(4)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK_TEMPLATE(Simplify_KNearest, 8)->Arg(4)->Arg(8)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(smoke_Office)->Name("smoke/Simplify_Office")->Iterations(2);
