// Connectivity: construction, trial removal, point location.
// Run: probeplace_benchmarks --benchmark_filter=Delaunay
// Goals (issue 4): construction within 1.5x of CGAL's Delaunay_triangulation_3 (timed in the same
// binary when CGAL is found); trial removal of an interior vertex of a 50^3 grid under 20 us;
// point location reported as ns per walk with a warm hint.
#include <benchmark/benchmark.h>

#include <random>

#include "probeplace/core.hpp"

#ifdef PROBEPLACE_BENCH_CGAL
#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#endif

using namespace probeplace;

namespace {
std::vector<glm::dvec3> random_points(std::size_t n) {
    std::mt19937_64 rng(n);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<glm::dvec3> p(n);
    for (auto& x : p) x = {u(rng), u(rng), u(rng)};
    return p;
}
std::vector<glm::dvec3> grid(int n) {
    std::vector<glm::dvec3> p;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j)
            for (int k = 0; k < n; ++k) p.push_back({i * 0.1, j * 0.1, k * 0.1});
    return p;
}
std::vector<glm::dvec3> input(int kind, std::size_t n) { return kind == 0 ? random_points(n) : grid(int(n)); }

void Delaunay_Construct(benchmark::State& state) {
    const auto p = input(int(state.range(0)), std::size_t(state.range(1)));
    for (auto _ : state) {
        DelaunayTriangulation dt;
        dt.build(p.data(), p.size());
        benchmark::DoNotOptimize(dt.tetrahedron_count());
    }
    state.counters["points"] = double(p.size());
}

#ifdef PROBEPLACE_BENCH_CGAL
void Delaunay_Construct_CGAL(benchmark::State& state) {
    using K = CGAL::Exact_predicates_inexact_constructions_kernel;
    const auto p = input(int(state.range(0)), std::size_t(state.range(1)));
    std::vector<K::Point_3> pts;
    for (const auto& x : p) pts.emplace_back(x.x, x.y, x.z);
    for (auto _ : state) {
        CGAL::Delaunay_triangulation_3<K> dt(pts.begin(), pts.end());
        benchmark::DoNotOptimize(dt.number_of_cells());
    }
    state.counters["points"] = double(p.size());
}
BENCHMARK(Delaunay_Construct_CGAL)->Args({0, 100000})->Args({0, 1000000})->Args({1, 100})->Unit(benchmark::kMillisecond)->Iterations(1);
#endif

void Delaunay_TrialRemovalGrid50(benchmark::State& state) {
    const auto p = grid(50);
    DelaunayTriangulation dt;
    dt.build(p.data(), p.size());
    std::vector<std::uint32_t> interior;
    for (int i = 5; i < 45; i += 3)
        for (int j = 5; j < 45; j += 3)
            for (int k = 5; k < 45; k += 3) interior.push_back(std::uint32_t((i * 50 + j) * 50 + k));
    DelaunayTriangulation::Workspace ws;
    DelaunayTriangulation::Removal r;
    std::size_t i = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(dt.trial_removal(interior[i], ws, r));
        i = (i + 1) % interior.size();
    }
    state.counters["us_per_trial"] = benchmark::Counter(double(state.iterations()) * 1e-6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void Delaunay_LocateWarmHint(benchmark::State& state) {
    const auto p = random_points(100000);
    DelaunayTriangulation dt;
    dt.build(p.data(), p.size());
    // A moving point: each query is a small step from the previous (temporal coherence).
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> step(-0.002, 0.002);
    glm::dvec3 q(0.5);
    std::uint32_t hint = kNone;
    for (auto _ : state) {
        q = glm::clamp(q + glm::dvec3(step(rng), step(rng), step(rng)), glm::dvec3(0.05), glm::dvec3(0.95));
        const Location loc = dt.locate(q, hint);
        hint = loc.tet;
        benchmark::DoNotOptimize(loc);
    }
}

void smoke_Delaunay(benchmark::State& state) {
    const auto p = random_points(2000);
    for (auto _ : state) {
        DelaunayTriangulation dt;
        dt.build(p.data(), p.size());
        benchmark::DoNotOptimize(dt.tetrahedron_count());
    }
}
}  // namespace

BENCHMARK(Delaunay_Construct)->Args({0, 100000})->Args({0, 1000000})->Args({1, 100})->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(Delaunay_TrialRemovalGrid50)->Unit(benchmark::kMicrosecond);
BENCHMARK(Delaunay_LocateWarmHint);
BENCHMARK(smoke_Delaunay)->Name("smoke/Delaunay_Construct2000")->Iterations(2);
