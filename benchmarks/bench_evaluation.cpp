// EvaluationPoints_Sponza/S: the EP stage of `probeplace run` (the stratified scatter with its
// validity test, the dense set's stars against the occupancy samples, and an EP in every empty
// star: place_evaluation_points) on Sponza (../shared/scenes; skipped when absent) with the
// benchmark lighting's walkable band 2..20, at spacing S, default --eps auto. The stage reads the
// dense positions only, so it runs on the culled placement without a bake.
// Limit: the EP coverage issue allows the default EPs and the gate together 25% of the whole run
// at spacing 8; the run takes about 68 s on the 2-core machine (54 s of it the draft bake), so
// 17 s, and this stage is held to half of it: 8.5 s (the counter `within_limit`). The gate's
// rounds need the bake and are measured through the tool (docs/performance.md).
#include <chrono>
#include <cstdlib>
#include <unistd.h>

#include <benchmark/benchmark.h>

#include "../examples/probeplace/setup.hpp"
#include "../tests/shared_scenes.hpp"

using namespace probeplace_cli;

namespace {

void EvaluationPoints_Sponza(benchmark::State& state) {
    const std::string path = probeplace_test::shared_scene("sponza/sponza.obj");
    if (path.empty()) {
        state.SkipWithError("../shared/scenes/sponza is absent");
        return;
    }
    pp::Scene scene;
    pp::load_mesh(path, scene);
    scene.name = "sponza";
    const pp::Box b = scene.bounds();
    scene.probe_volumes = {{b.min + glm::vec3(4.0f), b.max - glm::vec3(4.0f)}};
    RunOptions o;
    o.spacing = double(state.range(0));
    o.ep_source = "walkable";
    o.walkable_band = "2,20";
    char folder[] = "/tmp/probeplace-bench-XXXXXX";  // prepare() checks that the output folder is writable
    if (!::mkdtemp(folder)) {
        state.SkipWithError("no temporary folder");
        return;
    }
    o.out = folder;
    StageReporter quiet;
    Setup s = prepare(o, quiet, &scene);
    ::rmdir(folder);
    s.dense.positions = s.placed;
    s.dense.encoding = "sh3";
    for (auto _ : state) {
        Setup run = s;
        const auto t0 = std::chrono::steady_clock::now();
        place_evaluation_points<pp::SH3, pp::DelaunayConnectivity>(o, run, quiet);
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        state.counters["seconds"] = seconds;
        state.counters["limit_s"] = 8.5;
        state.counters["within_limit"] = seconds <= 8.5 ? 1.0 : 0.0;
        state.counters["dense_probes"] = double(run.dense.positions.size());
        state.counters["eps"] = double(run.dense.evaluation_points.size());
        state.counters["fraction_without_ep"] = run.evaluation.value("fraction_without_ep", 0.0);
    }
}

}  // namespace

BENCHMARK(EvaluationPoints_Sponza)->Arg(8)->Arg(4)->Unit(benchmark::kSecond)->Iterations(1);
