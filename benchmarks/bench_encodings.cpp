// Encodings and metric kernels. Run: probeplace_benchmarks --benchmark_filter=Encoding
//
// Limit for the per-EP error (SH3, 32 directions): evaluating one coefficient set is
// 9 coefficients x 32 directions x 3 channels = 864 multiply-adds, streaming a 9 x 32 float
// basis (1152 bytes, L1-resident) and 27 coefficients. With AVX2 FMA (8 lanes, 2 FMA ports)
// that is 864 / 16 = 54 cycles; the YCoCg difference adds ~32 x 10 flops = 20 cycles of
// vector work. The FMA-streaming bound is ~54 cycles (25.7 ns at this machine's 2.1 GHz); the
// goal is within 2x: <= 108 cycles, 51 ns at 2.1 GHz.
#include <benchmark/benchmark.h>

#include <random>

#include "probeplace/core.hpp"

using namespace probeplace;

namespace {
template <class E>
typename E::Coefficients random_coefficients(std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.1f, 1.0f);
    typename E::Coefficients c{};
    for (auto& v : c) v = {u(rng), u(rng), u(rng)};
    return c;
}

template <class E>
void Encoding_Evaluate32(benchmark::State& state) {
    const EvaluationBasis<E> basis(fibonacci_directions(32));
    const auto c = random_coefficients<E>(1);
    float r[32], g[32], b[32];
    for (auto _ : state) {
        basis.evaluate(c, Quantity::irradiance, r, g, b);
        benchmark::DoNotOptimize(r);
        benchmark::ClobberMemory();
    }
    state.counters["ns_per_EP"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

template <class E>
void Encoding_PointError32(benchmark::State& state) {
    std::vector<typename E::Coefficients> ref(1024);
    for (std::size_t i = 0; i < ref.size(); ++i) ref[i] = random_coefficients<E>(std::uint32_t(i));
    Metric<E> m(MetricSettings{});
    m.set_reference(ref.data(), ref.size());
    const auto c = random_coefficients<E>(7);
    std::size_t e = 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(m.point_error(e, c));
        e = (e + 1) & 1023;
    }
    state.counters["ns_per_EP"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void Encoding_Blend4_SH3(benchmark::State& state) {
    SH3::Coefficients p[4] = {random_coefficients<SH3>(1), random_coefficients<SH3>(2), random_coefficients<SH3>(3), random_coefficients<SH3>(4)};
    const SH3::Coefficients* ptr[4] = {&p[0], &p[1], &p[2], &p[3]};
    const float w[4] = {0.1f, 0.2f, 0.3f, 0.4f};
    SH3::Coefficients out;
    for (auto _ : state) {
        blend<SH3>(ptr, w, 4, out);
        benchmark::DoNotOptimize(out);
    }
    state.counters["ns_per_EP"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
}  // namespace

BENCHMARK_TEMPLATE(Encoding_Evaluate32, SH2);
BENCHMARK_TEMPLATE(Encoding_Evaluate32, SH3);
BENCHMARK_TEMPLATE(Encoding_Evaluate32, AmbientCube);
BENCHMARK_TEMPLATE(Encoding_PointError32, SH2);
BENCHMARK_TEMPLATE(Encoding_PointError32, SH3);
BENCHMARK_TEMPLATE(Encoding_PointError32, AmbientCube);
BENCHMARK(Encoding_Blend4_SH3);
BENCHMARK_TEMPLATE(Encoding_PointError32, SH3)->Name("smoke/Encoding_PointError32_SH3")->Iterations(100);
