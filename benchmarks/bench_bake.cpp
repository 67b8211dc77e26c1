// Baker benchmarks.
// - Bake_RayThroughput/<scene>: the baker's rays per second (one thread, every ray it casts:
//   intersections and shadow rays) against raw rtcIntersect1/rtcOccluded1 on the very same rays,
//   recorded from the same bake and replayed in the same run. Goal: baker >= 70% of raw
//   (counter `fraction_of_raw`); the rest is shading, sampling and projection. The baker casts
//   each probe's own rays (first segments, probe-light shadow rays) as packets of 8 from the
//   probe, which Embree traverses faster than the single rays of the raw replay.
// - Bake_Sponza10k: 10,000 probes over Sponza's probe volume at the default quality, 2 threads.
//   Reports seconds and rays/s. No stated limit; the issue asks for the figure.
#include <chrono>
#include <cstdio>
#include <vector>

#include <benchmark/benchmark.h>

#include "../tests/shared_scenes.hpp"
#include "probeplace/bake.hpp"
#include "probeplace/scene.hpp"

using namespace probeplace;

namespace {

/// Sponza with its README's benchmark lighting, or an empty optional-like scene when absent.
bool sponza(Scene& s) {
    const std::string path = probeplace_test::shared_scene("sponza/sponza.obj");
    if (path.empty()) return false;
    load_mesh(path, s);
    s.name = "sponza";
    s.sun_lights.push_back({glm::normalize(glm::vec3(-0.3f, -1.0f, -0.15f)), 8.0f * glm::vec3(1.0f, 0.93f, 0.82f), 0.27f});
    s.sky.type = Sky::Type::constant;
    s.sky.zenith = {0.35f, 0.45f, 0.65f};
    Box b = s.bounds();
    b.min += glm::vec3(4.0f);
    b.max -= glm::vec3(4.0f);
    s.probe_volumes = {b};
    return true;
}

std::vector<glm::vec3> lattice_in(const Box& b, int n) {
    std::vector<glm::vec3> out;
    const glm::vec3 e = b.extent();
    const float step = std::cbrt(e.x * e.y * e.z / n);
    for (float x = b.min.x + 0.5f * step; x < b.max.x; x += step)
        for (float y = b.min.y + 0.5f * step; y < b.max.y; y += step)
            for (float z = b.min.z + 0.5f * step; z < b.max.z; z += step) out.push_back({x, y, z});
    return out;
}

void ray_throughput(benchmark::State& state, const Scene& s, int probes) {
    EmbreeDevice device;
    EmbreeScene embree(device, s);
    PathTracer tracer(s, embree);
    BakeSettings settings;
    settings.samples = 2048;  // the rate does not depend on the sample count; this bounds the log
    const auto points = lattice_in(s.probe_volumes.at(0), probes);
    BakeOptions one;
    one.threads = 1;
    std::vector<RecordedRay> log;
    double baker_seconds = 0.0, raw_seconds = 0.0;
    std::uint64_t rays = 0;
    for (auto _ : state) {
        const auto t0 = std::chrono::steady_clock::now();
        const BakeResult r = bake_points<SH3>(tracer, points, settings, one);
        baker_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        rays = r.rays;
        log.clear();
        BakeOptions logging = one;
        logging.ray_log = &log;
        bake_points<SH3>(tracer, points, settings, logging);
        std::uint64_t hits = 0;
        const auto t1 = std::chrono::steady_clock::now();
        for (const RecordedRay& q : log) {
            RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            RTCRayHit rh;
            rh.ray = {q.origin.x, q.origin.y, q.origin.z, 0.0f, q.direction.x, q.direction.y, q.direction.z, 0.0f,
                      q.tfar, 0xFFFFFFFFu, 0, 0};
            if (q.shadow) {
                rtcOccluded1(embree.get(), &ctx, &rh.ray);
                hits += rh.ray.tfar < 0.0f;
            } else {
                rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                rtcIntersect1(embree.get(), &ctx, &rh);
                hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
            }
        }
        raw_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
        benchmark::DoNotOptimize(hits);
    }
    state.counters["probes"] = double(points.size());
    state.counters["baker_Mrays_per_s"] = double(rays) / baker_seconds / 1e6;
    state.counters["raw_Mrays_per_s"] = double(log.size()) / raw_seconds / 1e6;
    state.counters["fraction_of_raw"] = (double(rays) / baker_seconds) / (double(log.size()) / raw_seconds);
    state.counters["goal_fraction"] = 0.70;
}

void Bake_RayThroughput_CornellBox(benchmark::State& state) { ray_throughput(state, builtin_scene("cornell-box"), 64); }

void Bake_RayThroughput_Sponza(benchmark::State& state) {
    Scene s;
    if (!sponza(s)) {
        state.SkipWithError("../shared/scenes/sponza is absent");
        return;
    }
    ray_throughput(state, s, 64);
}

void Bake_Sponza10k(benchmark::State& state) {
    Scene s;
    if (!sponza(s)) {
        state.SkipWithError("../shared/scenes/sponza is absent");
        return;
    }
    EmbreeDevice device;
    EmbreeScene embree(device, s);
    PathTracer tracer(s, embree);
    const auto points = lattice_in(s.probe_volumes[0], 10000);
    BakeOptions two;
    two.threads = 2;
    BakeResult r;
    double seconds = 0.0;
    for (auto _ : state) {
        const auto t0 = std::chrono::steady_clock::now();
        r = bake_points<SH3>(tracer, points, BakeSettings{}, two);
        seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    double noise = 0.0;
    for (float v : r.noise) noise += v / r.noise.size();
    state.counters["probes"] = double(points.size());
    state.counters["seconds"] = seconds;
    state.counters["Mrays_per_s"] = double(r.rays) / seconds / 1e6;
    state.counters["mean_noise"] = noise;
}

void smoke_Bake(benchmark::State& state) {
    const Scene s = builtin_scene("cornell-box");
    EmbreeDevice device;
    EmbreeScene embree(device, s);
    PathTracer tracer(s, embree);
    BakeSettings settings;
    settings.samples = 64;
    for (auto _ : state) benchmark::DoNotOptimize(bake_points<SH2>(tracer, {{0, 1, 0}}, settings).rays);
}

}  // namespace

BENCHMARK(Bake_RayThroughput_CornellBox)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(Bake_RayThroughput_Sponza)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(Bake_Sponza10k)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(smoke_Bake)->Name("smoke/Bake_CornellBox")->Iterations(2);
