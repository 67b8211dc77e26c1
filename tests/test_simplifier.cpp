// The priority-queue simplifier against the exhaustive reference and from-scratch recomputation.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>

#include "probeplace/knn.hpp"

using namespace probeplace;

namespace {

struct Scene {
    std::vector<glm::vec3> probes, points;
    std::vector<SH2::Coefficients> coefficients;
};

/// Random probes in a box with a random smooth coefficient field (sums of a few sinusoids).
Scene random_scene(std::uint32_t seed, std::size_t probes, std::size_t points) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0, 1);
    Scene s;
    for (std::size_t i = 0; i < probes; ++i) s.probes.push_back({u(rng), u(rng), u(rng)});
    for (std::size_t i = 0; i < points; ++i) s.points.push_back({u(rng), u(rng), u(rng)});
    float f[4][3][3];
    for (auto& a : f)
        for (auto& b : a)
            for (auto& c : b) c = 0.5f + 3.0f * u(rng);
    for (const auto& p : s.probes) {
        SH2::Coefficients c{};
        for (int k = 0; k < 4; ++k)
            for (int ch = 0; ch < 3; ++ch)
                c[k][ch] = (k == 0 ? 3.0f : 0.6f) + (k == 0 ? 1.0f : 0.5f) *
                           std::sin(f[k][ch][0] * p.x + f[k][ch][1] * p.y * p.y + f[k][ch][2] * p.z);
        s.coefficients.push_back(c);
    }
    return s;
}

template <class C>
struct Build {
    const Scene* scene;
    double lattice = 0.0;
    void operator()(const std::vector<std::uint32_t>& ids, C& out) const {
        std::vector<glm::vec3> q;
        for (const auto i : ids) q.push_back(scene->probes[i]);
        if constexpr (std::is_same_v<C, DelaunayConnectivity>) {
            DelaunayOptions o;
            o.lattice = lattice;
            out.build(q.data(), q.size(), o);
        } else {
            out.build(q.data(), q.size());
        }
        out.attach_points(scene->points.data(), scene->points.size());
    }
};

std::vector<std::uint32_t> all_ids(std::size_t n) {
    std::vector<std::uint32_t> ids(n);
    for (std::uint32_t i = 0; i < n; ++i) ids[i] = i;
    return ids;
}

template <class C>
struct Run {
    RemovalRecord queue, exhaustive;
};

template <class C>
RemovalRecord run_queue(const Scene& s, const MetricSettings& ms, const SimplifySettings& ss, Metric<SH2>& metric,
                        const std::uint8_t* pinned = nullptr) {
    C c;
    Build<C>{&s}(all_ids(s.probes.size()), c);
    const auto ref = interpolate_points<SH2>(c, s.coefficients.data());
    metric = Metric<SH2>(ms);
    metric.set_reference(ref.data(), ref.size());
    Simplifier<SH2, C> simplifier(c, s.coefficients.data(), metric, pinned);
    return simplifier.run(ss);
}

/// Global error of the kept set, rebuilt from scratch.
template <class C>
double from_scratch(const Scene& s, const std::vector<std::uint32_t>& kept, const Metric<SH2>& metric) {
    C c;
    Build<C>{&s}(kept, c);
    std::vector<SH2::Coefficients> k;
    for (const auto i : kept) k.push_back(s.coefficients[i]);
    return global_error<SH2>(c, k.data(), metric);
}

/// Seeds first..last of the 20 (each test takes half, so that ctest runs the halves side by side:
/// under the sanitizers one connectivity's 20 took 4.5 minutes).
template <class C>
void eager_equals_exhaustive(const char* name, std::uint32_t first, std::uint32_t last) {
    for (std::uint32_t seed = first; seed <= last; ++seed) {
        for (const bool chroma : {false, true}) {
            std::mt19937 rng(seed);
            const Scene s = random_scene(seed, 40 + rng() % 41, 200 + rng() % 301);
            MetricSettings ms;
            ms.weights = chroma ? MetricWeights::chrominance_preset() : MetricWeights::luminance_preset();
            // Seeds 5, 10, 15 and 20 in average mode (the queue blends the DC terms alone there,
            // the exhaustive reference all coefficients).
            ms.directions = seed % 5 == 0 ? 0 : 16;
            SimplifySettings ss;
            ss.target_fraction = 0.5;
            ss.tolerance_percent = -1;
            Metric<SH2> metric(ms);
            const RemovalRecord queue = run_queue<C>(s, ms, ss, metric);
            const RemovalRecord ex = simplify_exhaustive<SH2, C>(Build<C>{&s}, s.probes.size(), s.coefficients.data(), metric, ss);
            ASSERT_EQ(queue.order, ex.order) << name << " seed " << seed << (chroma ? " chrominance" : " luminance");
            ASSERT_EQ(queue.error_after.size(), ex.error_after.size());
            for (std::size_t i = 0; i < ex.error_after.size(); ++i)
                ASSERT_NEAR(queue.error_after[i], ex.error_after[i], 1e-6 * std::max(1e-3, ex.error_after[i])) << i;
        }
    }
}

}  // namespace

TEST(Simplifier, EagerQueueEqualsExhaustiveDelaunaySeeds1To10) { eager_equals_exhaustive<DelaunayConnectivity>("delaunay", 1, 10); }
TEST(Simplifier, EagerQueueEqualsExhaustiveDelaunaySeeds11To20) { eager_equals_exhaustive<DelaunayConnectivity>("delaunay", 11, 20); }
TEST(Simplifier, EagerQueueEqualsExhaustiveKNearestSeeds1To10) { eager_equals_exhaustive<KNearestConnectivity<4>>("knn:4", 1, 10); }
TEST(Simplifier, EagerQueueEqualsExhaustiveKNearestSeeds11To20) { eager_equals_exhaustive<KNearestConnectivity<4>>("knn:4", 11, 20); }

TEST(Simplifier, ReportedErrorsAreReal) {
    const Scene s = random_scene(99, 300, 1500);
    MetricSettings ms;
    ms.weights = MetricWeights::chrominance_preset();
    for (const QueueMode mode : {QueueMode::eager, QueueMode::lazy}) {
        SimplifySettings ss;
        ss.target_fraction = 0.2;
        ss.tolerance_percent = -1;
        ss.mode = mode;
        Metric<SH2> metric(ms);
        const RemovalRecord r = run_queue<DelaunayConnectivity>(s, ms, ss, metric);
        ASSERT_EQ(r.order.size(), 300u - 60u);
        for (std::size_t k = 10; k <= r.order.size(); k += 10) {
            const auto kept = apply_prefix(r, k, s.probes.size());
            EXPECT_EQ(kept.size(), 300u - k);
            EXPECT_NEAR(from_scratch<DelaunayConnectivity>(s, kept, metric), r.error_after[k - 1], 1e-6 * r.error_after[k - 1] + 1e-9) << k;
        }
    }
}

TEST(Simplifier, StoppingSemantics) {
    const Scene s = random_scene(7, 200, 800);
    MetricSettings ms;
    Metric<SH2> metric(ms);
    {
        SimplifySettings ss;
        ss.target_count = 50;
        ss.tolerance_percent = -1;
        const auto r = run_queue<DelaunayConnectivity>(s, ms, ss, metric);
        EXPECT_EQ(r.stop, StopReason::target);
        EXPECT_EQ(r.order.size(), 150u);
    }
    {
        SimplifySettings ss;
        ss.target_fraction = 0.3;
        ss.tolerance_percent = -1;
        const auto r = run_queue<KNearestConnectivity<4>>(s, ms, ss, metric);
        EXPECT_EQ(r.stop, StopReason::target);
        EXPECT_EQ(r.order.size(), 200u - 60u);
    }
    {
        SimplifySettings ss;
        ss.tolerance_percent = 0.5;
        const auto r = run_queue<DelaunayConnectivity>(s, ms, ss, metric);
        EXPECT_EQ(r.stop, StopReason::tolerance);
        ASSERT_FALSE(r.order.empty());
        for (const double e : r.error_after) EXPECT_LE(e, 0.5);
        // The next removal would have exceeded it: the unlimited run's next error is above.
        SimplifySettings unlimited;
        unlimited.target_count = 200 - r.order.size() - 1;
        unlimited.tolerance_percent = -1;
        const auto u = run_queue<DelaunayConnectivity>(s, ms, unlimited, metric);
        ASSERT_EQ(u.order.size(), r.order.size() + 1);
        EXPECT_GT(u.error_after.back(), 0.5);
    }
    {
        std::vector<std::uint8_t> pinned(200, 1);
        SimplifySettings ss;
        ss.target_count = 10;
        const auto r = run_queue<DelaunayConnectivity>(s, ms, ss, metric, pinned.data());
        EXPECT_EQ(r.stop, StopReason::no_candidates);
        EXPECT_TRUE(r.order.empty());
    }
    {
        SimplifySettings ss;
        ss.target_count = 10;
        ss.tolerance_percent = -1;
        ss.progress = [](std::size_t removed, std::size_t, double) { return removed < 5; };
        const auto r = run_queue<DelaunayConnectivity>(s, ms, ss, metric);
        EXPECT_EQ(r.stop, StopReason::cancelled);
        EXPECT_EQ(r.order.size(), 5u);
    }
}

TEST(Simplifier, PinnedAndExtremeProbesStay) {
    const Scene s = random_scene(3, 150, 500);
    std::vector<std::uint8_t> pinned(150, 0);
    for (int i = 0; i < 150; i += 10) pinned[i] = 1;
    MetricSettings ms;
    Metric<SH2> metric(ms);
    SimplifySettings ss;
    ss.target_count = 4;
    ss.tolerance_percent = -1;
    const auto r = run_queue<DelaunayConnectivity>(s, ms, ss, metric, pinned.data());
    DelaunayConnectivity c;
    Build<DelaunayConnectivity>{&s}(all_ids(150), c);
    for (const auto p : r.order) {
        EXPECT_FALSE(pinned[p]);
        EXPECT_FALSE(c.triangulation().is_extreme(p));
    }
    EXPECT_EQ(r.stop, StopReason::no_candidates);
}

TEST(Simplifier, CriteriaKeepProbesWhereTheirQuantityVaries) {
    // x in [0, 1): a colour gradient at constant luminance; x in [1, 2]: a grey luminance edge.
    Scene s;
    for (int i = 0; i < 16; ++i)
        for (int j = 0; j < 4; ++j)
            for (int k = 0; k < 4; ++k) s.probes.push_back({2.0f * i / 15.0f, j / 3.0f, k / 3.0f});
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(0, 1);
    for (int i = 0; i < 2000; ++i) s.points.push_back({2.0f * u(rng), u(rng), u(rng)});
    for (const auto& p : s.probes) {
        glm::vec3 ycocg(1.0f, 0.0f, 0.0f);
        if (p.x < 1.0f) ycocg = {1.0f, 0.4f * std::sin(6.0f * p.x + 3.0f * p.y), 0.3f * std::cos(5.0f * p.x)};
        else ycocg.x = 1.0f + 3.0f / (1.0f + std::exp(-12.0f * (p.x - 1.5f)));
        SH2::Coefficients c{};
        c[0] = ycocg_to_rgb(ycocg) / 0.28209479f;
        s.coefficients.push_back(c);
    }
    auto kept_in_gradient = [&](MetricWeights w) {
        MetricSettings ms;
        ms.weights = w;
        Metric<SH2> metric(ms);
        SimplifySettings ss;
        ss.target_count = 96;
        ss.tolerance_percent = -1;
        const auto r = run_queue<DelaunayConnectivity>(s, ms, ss, metric);
        int gradient = 0;
        for (const auto p : apply_prefix(r, r.order.size(), s.probes.size())) gradient += s.probes[p].x < 1.0f;
        return gradient;
    };
    const int luminance = kept_in_gradient(MetricWeights::luminance_preset());
    const int chrominance = kept_in_gradient(MetricWeights::chrominance_preset());
    // Same count kept (96): more gradient probes under chrominance, more edge probes under luminance.
    EXPECT_GT(chrominance, luminance + 5);
}

TEST(Simplifier, SameResultForAnyThreadCount) {
    const Scene s = random_scene(31, 400, 1500);
    MetricSettings ms;
    ms.weights = MetricWeights::chrominance_preset();
    ThreadPool kept(2);  // a caller's pool, used by two runs in a row
    for (const QueueMode mode : {QueueMode::eager, QueueMode::lazy}) {
        RemovalRecord first;
        for (const unsigned threads : {1u, 2u, 3u, 0u, 0u}) {  // 0: the kept pool
            SimplifySettings ss;
            ss.target_fraction = 0.25;
            ss.tolerance_percent = -1;
            ss.mode = mode;
            ss.threads = threads;
            if (threads == 0) ss.pool = &kept;
            Metric<SH2> metric(ms);
            const RemovalRecord r = run_queue<DelaunayConnectivity>(s, ms, ss, metric);
            if (threads == 1) {
                first = r;
                continue;
            }
            EXPECT_EQ(r.order, first.order) << threads;
            EXPECT_EQ(r.error_after, first.error_after) << threads;  // bit-identical
        }
    }
}

// The pool runs every job exactly once, on a valid worker, for any split into owned ranges
// (empty ones included) and any thread count; run() and run_owned() alternate on one pool.
TEST(ThreadPool, EveryJobRunsOnceOnAValidWorker) {
    for (const unsigned threads : {1u, 2u, 3u, 4u}) {
        ThreadPool pool(threads);
        std::mt19937 rng(threads);
        for (int round = 0; round < 200; ++round) {
            const std::size_t count = rng() % 40;
            std::vector<std::atomic<int>> runs(count);
            std::atomic<int> bad_worker{0};
            const std::function<void(std::size_t, unsigned)> job = [&](std::size_t i, unsigned w) {
                runs[i].fetch_add(1);
                if (w >= threads) bad_worker.fetch_add(1);
            };
            if (round % 2 == 0) {
                pool.run(count, job);
            } else {
                std::vector<std::size_t> bounds(threads + 1, 0);
                for (unsigned w = 1; w < threads; ++w) bounds[w] = rng() % (count + 1);
                bounds[threads] = count;
                std::sort(bounds.begin(), bounds.end());
                pool.run_owned(bounds.data(), job);
            }
            for (std::size_t i = 0; i < count; ++i) ASSERT_EQ(runs[i].load(), 1) << threads << " " << round << " " << i;
            ASSERT_EQ(bad_worker.load(), 0);
        }
    }
}

// A job or prologue that throws, on the caller or on a worker thread, makes run() and
// run_owned() rethrow that exception on the caller after every worker has stopped (no job runs
// twice, none runs after the call returns), and the pool then runs the next batch in full.
TEST(ThreadPool, AThrowingJobIsRethrownOnTheCallerAndThePoolStaysUsable) {
    for (const unsigned threads : {1u, 2u, 3u}) {
        ThreadPool pool(threads);
        const std::size_t count = 24;
        for (unsigned where = 0; where < threads + 2; ++where) {
            // where < threads: job 5 of worker `where`'s own range throws (run_owned);
            // threads: job 11 throws (run); threads + 1: worker threads - 1's prologue throws.
            std::vector<std::atomic<int>> runs(count);
            std::atomic<int> late{0};
            std::atomic<bool> returned{false};
            std::vector<std::size_t> bounds(threads + 1);
            for (unsigned w = 0; w <= threads; ++w) bounds[w] = count * w / threads;
            const std::size_t bad = where < threads ? bounds[where] + 5 : 11;
            const std::function<void(std::size_t, unsigned)> job = [&](std::size_t i, unsigned) {
                if (returned.load()) late.fetch_add(1);
                runs[i].fetch_add(1);
                if (where <= threads && i == bad) throw std::runtime_error("job " + std::to_string(i));
                std::this_thread::sleep_for(std::chrono::microseconds(200));  // the others are still busy
            };
            const std::function<void(unsigned)> prologue = [&](unsigned w) {
                if (where == threads + 1 && w == threads - 1) throw std::runtime_error("prologue");
            };
            std::string message;
            try {
                if (where == threads) pool.run(count, job);
                else pool.run_owned(bounds.data(), job, &prologue);
            } catch (const std::runtime_error& e) {
                message = e.what();
            }
            returned.store(true);
            std::this_thread::sleep_for(std::chrono::milliseconds(2));
            EXPECT_EQ(message, where == threads + 1 ? "prologue" : "job " + std::to_string(bad)) << threads << " " << where;
            EXPECT_EQ(late.load(), 0) << threads << " " << where;
            for (std::size_t i = 0; i < count; ++i) EXPECT_LE(runs[i].load(), 1) << threads << " " << where << " " << i;
            if (where <= threads) {
                EXPECT_EQ(runs[bad].load(), 1);
            }
            // The next batch runs every job once.
            std::vector<std::atomic<int>> again(count);
            pool.run(count, [&](std::size_t i, unsigned) { again[i].fetch_add(1); });
            for (std::size_t i = 0; i < count; ++i) ASSERT_EQ(again[i].load(), 1) << threads << " " << where;
        }
    }
}

// spatial_order is a Hilbert curve: on a shuffled 8^3 lattice every step goes to a face
// neighbour. Reordering the EPs changes only the summation order of the error: the same
// removals, errors equal to 1e-9 relative.
TEST(Simplifier, SpatialOrderOfThePointsIsAHilbertCurveAndKeepsTheResult) {
    std::vector<glm::vec3> lattice;
    for (int i = 0; i < 8; ++i)
        for (int j = 0; j < 8; ++j)
            for (int k = 0; k < 8; ++k) lattice.push_back({0.5f * i, 0.5f * j, 0.5f * k});
    std::shuffle(lattice.begin(), lattice.end(), std::mt19937(4));
    const auto order = spatial_order(lattice.data(), lattice.size());
    ASSERT_EQ(order.size(), lattice.size());
    std::vector<std::uint8_t> seen(order.size(), 0);
    for (const auto i : order) seen.at(i) += 1;
    EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), std::ptrdiff_t(seen.size()));  // a permutation
    for (std::size_t i = 1; i < order.size(); ++i)
        EXPECT_FLOAT_EQ(glm::length(lattice[order[i]] - lattice[order[i - 1]]), 0.5f) << i;

    const Scene s = random_scene(8, 300, 2000);
    Scene sorted = s;
    const auto ep_order = spatial_order(s.points.data(), s.points.size());
    for (std::size_t i = 0; i < ep_order.size(); ++i) sorted.points[i] = s.points[ep_order[i]];
    MetricSettings ms;
    SimplifySettings ss;
    ss.target_fraction = 0.3;
    ss.tolerance_percent = -1;
    Metric<SH2> m1(ms), m2(ms);
    const RemovalRecord a = run_queue<DelaunayConnectivity>(s, ms, ss, m1);
    const RemovalRecord b = run_queue<DelaunayConnectivity>(sorted, ms, ss, m2);
    EXPECT_EQ(a.order, b.order);
    ASSERT_EQ(a.error_after.size(), b.error_after.size());
    for (std::size_t i = 0; i < a.error_after.size(); ++i)
        EXPECT_NEAR(a.error_after[i], b.error_after[i], 1e-9 * a.error_after[i]) << i;
}
