// The least-squares refit (refit.hpp). Run: probeplace_benchmarks --benchmark_filter=Refit
// Goals (issue 31):
// - Refit_RandomFields: random smooth light fields (six coloured Gaussian bumps on a floor of
//   0.2), 400 random probes plus 8 pinned corners, 3,000 training EPs, 2,000 validation EPs (the
//   regulariser's choice) and 3,000 held-out test EPs (the figures), DC-only SH3, luminance,
//   five fields. At 50%, 25%, 10% and 5% kept: the test-EP error of greedy removal and of greedy
//   plus refit, each over the mean of five random subsets of the same count (corners included).
//   Limits: refit/random <= 0.5 at every fraction, refit/greedy <= 0.7 at 10% and below (also
//   with 200 trial swaps before the refit: swaps+refit). At the
//   3% tolerance: the kept counts of greedy and of refit-aware stopping (goal: 25% fewer).
// - Refit_Scale: the 1e5-probe scale case of Simplify_Scale (50x40x50 grid, 2e5 EPs, SH3,
//   Delaunay, down to 10%), refit of the kept set. Limit: refit_s <= simplify_s; peak memory.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>
#include <string>

#include "probeplace/refit.hpp"

using namespace probeplace;

namespace {

std::size_t peak_rss_bytes() {
    std::ifstream status("/proc/self/status");
    std::string line;
    while (std::getline(status, line))
        if (line.rfind("VmHWM:", 0) == 0) return std::size_t(std::stoull(line.substr(6))) * 1024;
    return 0;
}

struct Field {
    std::vector<glm::vec3> centre, colour;
    std::vector<float> width;
    glm::vec3 at(const glm::vec3& x) const {
        glm::vec3 v(0.2f);
        for (std::size_t b = 0; b < centre.size(); ++b) {
            const glm::vec3 d = x - centre[b];
            v += colour[b] * std::exp(-glm::dot(d, d) / (2.0f * width[b] * width[b]));
        }
        return v;
    }
};

Field random_field(std::mt19937& rng) {
    std::uniform_real_distribution<float> u(0, 1);
    Field f;
    for (int b = 0; b < 6; ++b) {
        f.centre.push_back({u(rng), u(rng), u(rng)});
        f.colour.push_back(glm::vec3(u(rng), u(rng), u(rng)) * (0.5f + 1.5f * u(rng)));
        f.width.push_back(0.1f + 0.2f * u(rng));
    }
    return f;
}

std::vector<float> dc_rows(const Field& f, const std::vector<glm::vec3>& points) {
    std::vector<float> rows;
    for (const auto& x : points) {
        const glm::vec3 v = f.at(x);  // the DC coefficient: the metric is relative, so its scale cancels
        rows.insert(rows.end(), {v.x, v.y, v.z});
        rows.insert(rows.end(), 3 * (SH3::kCount - 1), 0.0f);
    }
    return rows;
}

std::vector<glm::vec3> random_points(std::mt19937& rng, std::size_t n) {
    std::uniform_real_distribution<float> u(0.01f, 0.99f);
    std::vector<glm::vec3> out(n);
    for (auto& p : out) p = {u(rng), u(rng), u(rng)};
    return out;
}

/// The luminance metric of probes `ids` (coefficients `probes`) at `points` against `truth`.
double error_at(const ProbeSet& s, const std::vector<std::uint32_t>& ids, const std::vector<SH3::Coefficients>& probes,
                const std::vector<glm::vec3>& points, const std::vector<SH3::Coefficients>& truth) {
    const auto values = interpolate_subset<SH3, DelaunayConnectivity>(s.positions, ids, probes, points, 0.0, 0);
    return error_figures<SH3>(MetricSettings{}, values, truth).metric_percent;
}

void Refit_RandomFields(benchmark::State& state) {
    const std::vector<double> fractions = {0.5, 0.25, 0.1, 0.05};
    std::vector<double> greedy_ratio(fractions.size()), refit_ratio(fractions.size()), refit_greedy(fractions.size()),
        swap_ratio(fractions.size()), swap_greedy(fractions.size());
    double greedy_count = 0, refit_count = 0;
    const int fields = 5;
    for (auto _ : state) {
        std::fill(greedy_ratio.begin(), greedy_ratio.end(), 0.0);
        std::fill(refit_ratio.begin(), refit_ratio.end(), 0.0);
        std::fill(refit_greedy.begin(), refit_greedy.end(), 0.0);
        std::fill(swap_ratio.begin(), swap_ratio.end(), 0.0);
        std::fill(swap_greedy.begin(), swap_greedy.end(), 0.0);
        greedy_count = refit_count = 0;
        for (int f = 0; f < fields; ++f) {
            std::mt19937 rng(100 + f);
            const Field field = random_field(rng);
            ProbeSet s;
            s.encoding = "sh3";
            for (int c = 0; c < 8; ++c) s.positions.push_back({float(c & 1), float((c >> 1) & 1), float((c >> 2) & 1)});
            for (const auto& p : random_points(rng, 400)) s.positions.push_back(p);
            for (std::uint32_t c = 0; c < 8; ++c) s.pinned.push_back(c);
            s.coefficients = dc_rows(field, s.positions);
            s.evaluation_points = random_points(rng, 3000);
            s.reference = dc_rows(field, s.evaluation_points);
            const std::vector<glm::vec3> validation = random_points(rng, 2000), test = random_points(rng, 3000);
            const auto truth = coefficient_rows<SH3>(dc_rows(field, test));
            const auto baked = coefficient_rows<SH3>(s.coefficients);
            const std::size_t n = s.positions.size();
            SimplifyRequest q;
            q.validation = ValidationPoints{validation, dc_rows(field, validation), "validation"};
            for (std::size_t i = 0; i < fractions.size(); ++i) {
                q.settings.tolerance_percent = -1;
                q.settings.target_fraction = fractions[i];
                const RefitResult r = simplify_and_refit(s, q);
                RefitSettings with_swaps;
                with_swaps.swap_trials = 200;
                const RefitResult w = simplify_and_refit(s, q, with_swaps);
                const std::size_t k = r.result.kept_ids.size();
                const auto written_by = [&](const RefitResult& x) {
                    auto all = baked;
                    const auto written = coefficient_rows<SH3>(x.result.kept.coefficients);
                    for (std::size_t j = 0; j < x.result.kept_ids.size(); ++j) all[x.result.kept_ids[j]] = written[j];
                    return all;
                };
                const double e_greedy = error_at(s, r.result.kept_ids, baked, test, truth);
                const double e_refit = error_at(s, r.result.kept_ids, written_by(r), test, truth);
                const double e_swap = error_at(s, w.result.kept_ids, written_by(w), test, truth);
                double e_random = 0;
                for (int d = 0; d < 5; ++d) {
                    std::vector<std::uint32_t> pick;
                    for (std::uint32_t p = 8; p < n; ++p) pick.push_back(p);
                    std::shuffle(pick.begin(), pick.end(), rng);
                    pick.resize(k - 8);
                    for (std::uint32_t c = 0; c < 8; ++c) pick.push_back(c);
                    std::sort(pick.begin(), pick.end());
                    e_random += error_at(s, pick, baked, test, truth) / 5;
                }
                greedy_ratio[i] += e_greedy / e_random / fields;
                refit_ratio[i] += e_refit / e_random / fields;
                refit_greedy[i] += e_refit / e_greedy / fields;
                swap_ratio[i] += e_swap / e_random / fields;
                swap_greedy[i] += e_swap / e_greedy / fields;
            }
            q.settings.target_fraction = 0;
            q.settings.tolerance_percent = 3.0;
            const RefitResult r = simplify_and_refit(s, q);
            greedy_count += double(r.refit.greedy_count) / fields;
            refit_count += double(r.refit.refit_count) / fields;
        }
    }
    for (std::size_t i = 0; i < fractions.size(); ++i) {
        const std::string pct = std::to_string(int(std::lround(100 * fractions[i])));
        state.counters["greedy/random@" + pct] = greedy_ratio[i];
        state.counters["refit/random@" + pct] = refit_ratio[i];
        state.counters["refit/greedy@" + pct] = refit_greedy[i];
        state.counters["swaps+refit/random@" + pct] = swap_ratio[i];
        state.counters["swaps+refit/greedy@" + pct] = swap_greedy[i];
    }
    state.counters["kept@3%_greedy"] = greedy_count;
    state.counters["kept@3%_refit"] = refit_count;
}

void Refit_Scale(benchmark::State& state) {
    ProbeSet s;
    s.encoding = "sh3";
    const int nx = 50, ny = 40, nz = 50;
    for (int i = 0; i < nx; ++i)
        for (int j = 0; j < ny; ++j)
            for (int k = 0; k < nz; ++k) {
                const glm::vec3 p{0.02f + 0.96f * i / float(nx - 1), 0.02f + 0.96f * j / float(ny - 1), 0.02f + 0.96f * k / float(nz - 1)};
                s.positions.push_back(p);
                for (int c = 0; c < SH3::kCount; ++c) {  // Simplify_Scale's analytic coefficients
                    const glm::vec3 x = glm::vec3(1.0f + 0.5f * std::sin(7.0f * p.x + c), 1.0f + 0.5f * std::cos(5.0f * p.y - c),
                                                  1.0f + 0.4f * std::sin(6.0f * p.z + 2 * c)) *
                                        (c == 0 ? 3.0f : 0.3f);
                    s.coefficients.insert(s.coefficients.end(), {x.x, x.y, x.z});
                }
            }
    std::mt19937 rng(11);
    s.evaluation_points = random_points(rng, 200000);
    SimplifyRequest q;
    q.settings.target_fraction = 0.1;
    q.settings.tolerance_percent = -1;
    q.settings.threads = 2;
    RefitSettings rs;
    rs.reweighting_iterations = 0;
    RefitResult r;
    for (auto _ : state) r = simplify_and_refit(s, q, rs);
    state.counters["probes"] = double(s.positions.size());
    state.counters["kept"] = double(r.result.kept_ids.size());
    state.counters["simplify_s"] = r.result.simplify_seconds;
    state.counters["refit_s"] = r.refit.seconds;
    state.counters["error_before"] = r.refit.training_before;
    state.counters["error_after"] = r.refit.training_after;
    state.counters["peak_rss_MB"] = double(peak_rss_bytes()) / 1e6;
}

void smoke_Refit(benchmark::State& state) {
    std::mt19937 rng(3);
    const Field field = random_field(rng);
    ProbeSet s;
    s.encoding = "sh3";
    s.positions = random_points(rng, 120);
    s.coefficients = dc_rows(field, s.positions);
    s.evaluation_points = random_points(rng, 600);
    s.reference = dc_rows(field, s.evaluation_points);
    SimplifyRequest q;
    for (auto _ : state) benchmark::DoNotOptimize(simplify_and_refit(s, q).refit.refit_count);
}

}  // namespace

BENCHMARK(Refit_RandomFields)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(Refit_Scale)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(smoke_Refit)->Name("smoke/Refit")->Iterations(2);
