// Setup-stage benchmarks on Sponza (../shared/scenes; skipped when absent), as the placement issue
// asks: a grid over the probe volume (bounds shrunk by 4) with spacing 4 and 2 (about 2e5 and
// 1.7e6 probes), culled at half the spacing from the distance field (voxel = spacing / 4, band 1.5 spacing), and 1e6
// EPs scattered in the walkable band 2..20 above upward-facing surfaces (voxel 1). Reports the
// time of each stage and the process's peak RSS (getrusage). No stated limit: the issue asks for
// the figures. LoadMesh_Sponza: what the decoder sandbox adds to reading the OBJ.
#include <chrono>

#include <sys/resource.h>

#include <benchmark/benchmark.h>

#include "../tests/shared_scenes.hpp"
#include "probeplace/scene/mesh_loader.hpp"
#include "probeplace/vdb/placement.hpp"

using namespace probeplace;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void Placement_Sponza(benchmark::State& state) {
    const std::string path = probeplace_test::shared_scene("sponza/sponza.obj");
    if (path.empty()) {
        state.SkipWithError("../shared/scenes/sponza is absent");
        return;
    }
    Scene s;
    load_mesh(path, s);
    Box b = s.bounds();
    const std::vector<PlacementBox> volume = {{b.min + glm::vec3(4.0f), b.max - glm::vec3(4.0f)}};
    const double spacing = double(state.range(0));
    for (auto _ : state) {
        auto t0 = std::chrono::steady_clock::now();
        const auto dense = place_grid(volume, spacing);
        state.counters["grid_s"] = seconds_since(t0);
        t0 = std::chrono::steady_clock::now();
        const DistanceField field = scene_distance_field(s, spacing / 4.0, 1.5 * spacing);
        state.counters["distance_field_s"] = seconds_since(t0);
        t0 = std::chrono::steady_clock::now();
        CullReport report;
        const auto kept = cull_probes(dense, field, spacing / 2.0, false, report);
        state.counters["cull_s"] = seconds_since(t0);
        state.counters["probes_before"] = double(dense.size());
        state.counters["probes_kept"] = double(kept.size());
        t0 = std::chrono::steady_clock::now();
        const DistanceField ep_field = scene_distance_field(s, 0.5, 3.0);
        OccupancySettings occupancy;
        occupancy.source = OccupancySettings::Source::walkable;
        occupancy.voxel_size = 1.0;
        occupancy.clearance = 1.0;
        occupancy.band_min = 2.0;
        occupancy.band_max = 20.0;
        const auto mask = evaluation_occupancy(s, ep_field, volume, occupancy);
        state.counters["occupancy_s"] = seconds_since(t0);
        t0 = std::chrono::steady_clock::now();
        const auto eps = scatter_points(*mask, 1000000, 1);
        state.counters["scatter_s"] = seconds_since(t0);
        state.counters["eps"] = double(eps.size());
        benchmark::DoNotOptimize(eps.data());
    }
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    state.counters["peak_rss_MB"] = double(usage.ru_maxrss) / 1024.0;
}

/// What decoding in a child process costs (io/sandbox.hpp): Sponza's OBJ (262,267 triangles)
/// read by load_mesh with the sandbox (arg 1) and in-process (arg 0). Limit: the sandbox adds
/// at most 25% to the load (a fork, and the mesh sent back through a pipe).
void LoadMesh_Sponza(benchmark::State& state) {
    const std::string path = probeplace_test::shared_scene("sponza/sponza.obj");
    if (path.empty()) {
        state.SkipWithError("../shared/scenes/sponza is absent");
        return;
    }
    DecodeLimits limits;
    limits.isolate = state.range(0) != 0;
    for (auto _ : state) {
        Scene s;
        load_mesh(path, s, glm::mat4(1.0f), limits);
        benchmark::DoNotOptimize(s.triangles.data());
        state.counters["triangles"] = double(s.triangles.size());
    }
}

}  // namespace

BENCHMARK(Placement_Sponza)->Arg(4)->Arg(2)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(LoadMesh_Sponza)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(3);
