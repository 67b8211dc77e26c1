// probeplace_quality: the pipeline's quality, measured (the figures in the README and the issue
// note). For each scene (built-in Cornell box, two-rooms and courtyard; Sponza from
// ../shared/scenes with its README's lighting, skipped when absent), in three variants
// (--variants LIST, default "off,on,visibility"; also "visibility-only"): the surface layer
// off; on; on with visibility-weighted interpolation (--visibility on: baked visibility, the
// simplifier and every measurement weighting by it); visibility without the layer:
//   1. the tolerance point: probes kept at 3% with the luminance and the chrominance criterion;
//   2. at that 3% count (luminance), our set against the dense probes nearest to a uniform grid
//      of the same count and against random subsets (the mean of 5) of the same count, against
//      the path-traced ground truth at the validation EPs: the metric, its median and 90th
//      percentile, and the energy-weighted error (core/metric.hpp error_figures);
//   3. against the same baselines at 10%, 25% and 50% of the dense count, each measured on the
//      training EPs, the validation EPs and against the ground truth (luminance metric);
//   4. Fig. 1 of the paper (Cornell box): at the luminance 3% count, the fraction of kept probes
//      within 0.25 of the red or green wall, chrominance against luminance;
//   5. light leak (two-rooms): at the validation EPs of the unlit room within 1.5 of the dividing
//      wall (doorway included), the mean interpolated irradiance over the true one, for the dense
//      set and ours; and the doorway EPs' ground-truth error.
// Bake and simplification times, and what the layer adds to the dense count, are reported too.
// Usage: probeplace_quality [--quick] [--variants off,on,visibility] [scene...]   (--quick: draft bake, fewer EPs)
#include "../examples/probeplace/setup.hpp"
#include "../tests/shared_scenes.hpp"

#include <cstring>
#include <sstream>
#include <random>

using namespace probeplace_cli;

namespace {

using E = pp::SH3;
/// Interpolation at `points` from the probes `ids`, with visibility weighting when the set has it.
std::vector<E::Coefficients> at(const Setup& s, const std::vector<std::uint32_t>& ids, const std::vector<E::Coefficients>& probes,
                                const std::vector<glm::vec3>& points) {
    if (s.dense.visibility.empty())
        return pp::interpolate_subset<E, pp::DelaunayConnectivity>(s.dense.positions, ids, probes, points, 0.0, 0);
    return pp::interpolate_subset<E, pp::VisibleDelaunayConnectivity>(s.dense.positions, ids, probes, points, 0.0, 0,
                                                                      &s.dense.visibility);
}

struct Sets {
    std::vector<std::uint32_t> all;
    std::vector<typename E::Coefficients> probes;
};

double error_of(const pp::MetricSettings& ms, const std::vector<E::Coefficients>& values,
                const std::vector<E::Coefficients>& truth, const std::vector<std::size_t>* subset = nullptr) {
    pp::Metric<E> m(ms);
    std::vector<E::Coefficients> t, v;
    if (subset) {
        for (const auto i : *subset) {
            t.push_back(truth[i]);
            v.push_back(values[i]);
        }
    } else {
        t = truth;
        v = values;
    }
    m.set_reference(t.data(), t.size());
    double sum = 0.0;
    for (std::size_t i = 0; i < v.size(); ++i) sum += m.point_error(i, v[i]);
    return m.to_percent(sum);
}

/// The whole removal record down to 10% (any prefix is a smaller set) against the dense set's
/// interpolation at the EPs, through the library's entry point.
pp::RemovalRecord simplify_to(const Setup& s, const pp::MetricSettings& ms) {
    pp::ProbeSet dense = s.dense;
    dense.reference.clear();  // the reference is the dense set
    pp::SimplifyRequest q;
    q.source = s.scene.name;
    q.metric = ms;
    q.settings.tolerance_percent = -1.0;
    q.settings.target_fraction = 0.1;
    q.settings.threads = 2;
    q.spatial_order = false;  // as probeplace run: the scatter is in VDB leaf order
    q.keep_evaluation_points = false;
    q.connectivity.visibility = !dense.visibility.empty();
    return pp::simplify_probe_set(dense, q).record;
}

std::size_t tolerance_count(const pp::RemovalRecord& r, std::size_t n, double tolerance) {
    std::size_t removed = 0;
    while (removed < r.error_after.size() && r.error_after[removed] <= tolerance) ++removed;
    return n - removed;
}

/// The dense probes nearest to a uniform grid with about `count` points over the probe volumes.
std::vector<std::uint32_t> grid_subset(const Setup& s, std::size_t count) {
    const std::size_t n = s.dense.positions.size();
    double spacing = std::cbrt(box_volume(s.volumes) / double(count));
    std::vector<std::uint32_t> best;
    for (int attempt = 0; attempt < 40; ++attempt) {  // adjust the spacing until the count is nearest
        std::vector<std::uint8_t> taken(n, 0);
        std::vector<std::uint32_t> out;
        for (const auto& g : pp::place_grid(s.volumes, spacing)) {
            std::uint32_t nearest = 0;
            float d = 1e30f;
            for (std::uint32_t i = 0; i < n; ++i) {
                const float e = glm::distance(g, s.dense.positions[i]);
                if (e < d) { d = e; nearest = i; }
            }
            if (!taken[nearest]) { taken[nearest] = 1; out.push_back(nearest); }
        }
        std::sort(out.begin(), out.end());
        if (best.empty() || std::llabs(long(out.size()) - long(count)) < std::llabs(long(best.size()) - long(count))) best = out;
        if (out.size() == count) break;
        spacing *= std::cbrt(double(out.size()) / double(count));
    }
    return best;
}

/// The mean luminance of the sphere-mean irradiance at the points of `subset`.
double mean_luminance(const std::vector<E::Coefficients>& values, const std::vector<std::size_t>& subset) {
    pp::MetricSettings mean;
    mean.directions = 0;
    pp::Metric<E> m(mean);
    double sum = 0.0;
    for (const auto i : subset) {
        float y, co, cg;
        m.sample(values[i], &y, &co, &cg);
        sum += y;
    }
    return subset.empty() ? 0.0 : sum / double(subset.size());
}

json figures_json(const pp::ErrorFigures& f) {
    return {{"metric", f.metric_percent}, {"median", f.median_percent}, {"p90", f.p90_percent}, {"energy", f.energy_percent}};
}

void scene_report(const std::string& name, const pp::Scene* given, bool quick, const std::string& variant, json& all_results) {
    RunOptions o;
    o.surface_layer = variant == "off" || variant == "visibility-only" ? "off" : "on";
    o.visibility = variant == "visibility" || variant == "visibility-only" ? "on" : "off";
    const std::string layer = variant;
    if (!given) o.builtin = name;
    o.quality = quick ? "draft" : "default";
    o.eps = quick ? "1500" : "auto";  // auto: the run's default, from the dense set's stars
    o.validation_eps = quick ? 800 : 2000;
    if (name == "sponza") {
        o.spacing = 12.0;
        o.ep_source = "walkable";
        o.walkable_band = "2,20";
        o.quality = "draft";
    }
    StageReporter stages;
    Setup s = prepare(o, stages, given);
    bake_setup<E>(o, s, stages);
    place_evaluation_points<E, pp::DelaunayConnectivity>(o, s, stages);  // stars: topology only
    const std::size_t n = s.dense.positions.size();
    const auto probes = pp::coefficient_rows<E>(s.dense.coefficients);
    std::vector<std::uint32_t> all(n);
    for (std::uint32_t i = 0; i < n; ++i) all[i] = i;
    const auto reference = at(s, all, probes, s.dense.evaluation_points);
    const auto dense_validation = at(s, all, probes, s.validation);
    const auto truth = pp::coefficient_rows<E>(s.validation_truth);
    Options lum_o, chroma_o;
    chroma_o.criterion = "chrominance";
    const pp::MetricSettings lum = metric_settings(lum_o), chroma = metric_settings(chroma_o);

    stages.begin("simplify (luminance, chrominance)");
    const pp::RemovalRecord lum_record = simplify_to(s, lum);
    const pp::RemovalRecord chroma_record = simplify_to(s, chroma);
    stages.end();
    const std::size_t lum_count = tolerance_count(lum_record, n, 3.0), chroma_count = tolerance_count(chroma_record, n, 3.0);

    json result;
    result["dense_probes"] = n;
    result["evaluation_points"] = s.dense.evaluation_points.size();
    result["validation_points"] = s.validation.size();
    result["bake_samples"] = s.bake["samples"];
    result["mean_bake_noise"] = s.bake["mean_noise"];
    result["kept_at_3_percent"] = {{"luminance", lum_count}, {"chrominance", chroma_count},
                                   {"luminance_fraction", double(lum_count) / n},
                                   {"chrominance_fraction", double(chroma_count) / n}};
    result["dense_ground_truth_error"] = error_of(lum, dense_validation, truth);
    result["surface_layer"] = s.placement["surface_layer"];
    result["simplify_seconds"] = stages.timings["simplify (luminance, chrominance)"];
    std::printf("\n## %s, %s: %zu dense probes (%zu from the layer), %zu EPs, %zu validation EPs; bake %.1f s, "
                "simplify (both criteria, to 10%%) %.2f s\n",
                name.c_str(), variant == "off"               ? "surface layer off"
                : variant == "on"              ? "surface layer on"
                : variant == "visibility-only" ? "visibility without the surface layer"
                                               : "surface layer and visibility",
                n, s.placement["surface_layer"]["added"].get<std::size_t>(),
                s.dense.evaluation_points.size(), s.validation.size(), s.bake["seconds"].get<double>(),
                result["simplify_seconds"].get<double>());
    std::printf("kept at 3%%: luminance %zu (%.1f%%), chrominance %zu (%.1f%%); dense set vs ground truth %.2f%%\n",
                lum_count, 100.0 * lum_count / n, chroma_count, 100.0 * chroma_count / n,
                result["dense_ground_truth_error"].get<double>());
    std::mt19937 random(7);
    {  // At the 3% count: ours against a uniform grid and random subsets, against the ground truth.
        const std::size_t k = lum_count;
        const auto ours = pp::apply_prefix(lum_record, n - k, n);
        const auto figures = [&](const std::vector<std::uint32_t>& ids) {
            return pp::error_figures<E>(lum, at(s, ids, probes, s.validation), truth);
        };
        const pp::ErrorFigures f_ours = figures(ours), f_grid = figures(grid_subset(s, k)),
                               f_dense = pp::error_figures<E>(lum, dense_validation, truth);
        pp::ErrorFigures f_random;
        const int draws = 5;
        for (int d = 0; d < draws; ++d) {
            std::vector<std::uint32_t> pick = all;
            std::shuffle(pick.begin(), pick.end(), random);
            pick.resize(k);
            std::sort(pick.begin(), pick.end());
            const pp::ErrorFigures f = figures(pick);
            f_random.metric_percent += f.metric_percent / draws;
            f_random.median_percent += f.median_percent / draws;
            f_random.p90_percent += f.p90_percent / draws;
            f_random.energy_percent += f.energy_percent / draws;
        }
        std::printf("At the 3%% count (%zu probes), against the ground truth at the validation EPs:\n", k);
        std::printf("| set | metric | median | 90th pct | energy |\n|---|---|---|---|---|\n");
        const std::pair<const char*, const pp::ErrorFigures*> rows[4] = {
            {"ours", &f_ours}, {"uniform grid", &f_grid}, {"random (mean of 5)", &f_random}, {"dense", &f_dense}};
        for (const auto& [label, f] : rows)
            std::printf("| %s | %.2f%% | %.2f%% | %.2f%% | %.2f%% |\n", label, f->metric_percent, f->median_percent, f->p90_percent,
                        f->energy_percent);
        std::printf("energy: uniform grid / ours %.2fx, random / ours %.2fx\n", f_grid.energy_percent / f_ours.energy_percent,
                    f_random.energy_percent / f_ours.energy_percent);
        result["at_tolerance_count"] = {{"probes", k}, {"ours", figures_json(f_ours)}, {"uniform_grid", figures_json(f_grid)},
                                        {"random_mean_of_5", figures_json(f_random)}, {"dense", figures_json(f_dense)}};
    }
    std::printf("| fraction | set | probes | training EPs | validation EPs | ground truth |\n|---|---|---|---|---|---|\n");
    json baselines = json::array();
    for (const double fraction : {0.5, 0.25, 0.1}) {
        const std::size_t k = std::max<std::size_t>(5, static_cast<std::size_t>(std::lround(fraction * n)));
        std::vector<std::uint32_t> ours = pp::apply_prefix(lum_record, std::min(lum_record.order.size(), n - k), n);
        std::vector<std::uint32_t> random_set = all;
        std::shuffle(random_set.begin(), random_set.end(), random);
        random_set.resize(k);
        std::sort(random_set.begin(), random_set.end());
        const std::pair<const char*, std::vector<std::uint32_t>> sets[3] = {
            {"ours (luminance)", ours}, {"uniform grid", grid_subset(s, k)}, {"random", random_set}};
        for (const auto& [label, ids] : sets) {
            const double train = error_of(lum, at(s, ids, probes, s.dense.evaluation_points), reference);
            const auto at_validation = at(s, ids, probes, s.validation);
            const double validation = error_of(lum, at_validation, dense_validation);
            const double ground = error_of(lum, at_validation, truth);
            std::printf("| %.0f%% | %s | %zu | %.2f%% | %.2f%% | %.2f%% |\n", 100 * fraction, label, ids.size(), train, validation, ground);
            baselines.push_back({{"fraction", fraction}, {"set", label}, {"probes", ids.size()}, {"training", train},
                                 {"validation", validation}, {"ground_truth", ground}});
        }
    }
    result["baselines"] = baselines;

    if (name == "cornell-box") {  // Fig. 1: probes near the coloured walls at equal count
        const std::size_t k = lum_count;
        const auto near_walls = [&](const pp::RemovalRecord& r) {
            const auto kept = pp::apply_prefix(r, std::min(r.order.size(), n - k), n);
            std::size_t near = 0;
            for (const auto i : kept) near += std::fabs(s.dense.positions[i].x) > 1.0f - 0.25f;
            return double(near) / kept.size();
        };
        const double l = near_walls(lum_record), c = near_walls(chroma_record);
        std::size_t dense_near = 0;
        for (const auto& p : s.dense.positions) dense_near += std::fabs(p.x) > 0.75f;
        result["fig1_fraction_near_coloured_walls"] = {{"count", k}, {"luminance", l}, {"chrominance", c},
                                                        {"dense", double(dense_near) / n}};
        std::printf("Fig. 1: at %zu probes, kept within 0.25 of the red/green walls: chrominance %.1f%%, luminance %.1f%% (dense %.1f%%)\n",
                    k, 100 * c, 100 * l, 100.0 * dense_near / n);
    }
    if (name == "two-rooms") {  // light leak: the unlit room (x > 0) within 1.5 of the dividing wall
        std::vector<std::size_t> near_wall, doorway;
        for (std::size_t i = 0; i < s.validation.size(); ++i) {
            const glm::vec3& p = s.validation[i];
            if (p.x > 0.05f && p.x < 1.55f) near_wall.push_back(i);
            if (std::fabs(p.x) < 0.55f && std::fabs(p.z) < 0.5f && p.y < 2.1f) doorway.push_back(i);
        }
        const auto kept = pp::apply_prefix(lum_record, n - lum_count, n);
        const auto ours = at(s, kept, probes, s.validation);
        const double true_mean = mean_luminance(truth, near_wall);
        const double dense_ratio = mean_luminance(dense_validation, near_wall) / true_mean;
        const double ours_ratio = mean_luminance(ours, near_wall) / true_mean;
        const double dense_door = error_of(lum, dense_validation, truth, &doorway);
        const double ours_door = error_of(lum, ours, truth, &doorway);
        result["light_leak"] = {{"points_near_wall", near_wall.size()}, {"true_mean_irradiance", true_mean},
                                {"dense_ratio", dense_ratio}, {"ours_ratio", ours_ratio},
                                {"doorway_points", doorway.size()}, {"dense_doorway_ground_truth_error", dense_door},
                                {"ours_doorway_ground_truth_error", ours_door}, {"ours_probes", kept.size()}};
        std::printf("Light leak: %zu validation EPs in the unlit room within 1.5 of the wall: interpolated / true mean irradiance "
                    "dense %.2f, ours (%zu probes, luminance 3%%) %.2f; %zu doorway EPs' ground-truth error dense %.2f%%, ours %.2f%%\n",
                    near_wall.size(), dense_ratio, kept.size(), ours_ratio, doorway.size(), dense_door, ours_door);
    }
    result["timings_s"] = stages.timings;
    if (!s.bake["visibility"].is_null()) result["visibility_seconds"] = s.bake["visibility"]["seconds"];
    all_results[name + "/" + variant] = result;
}

}  // namespace

int main(int argc, char** argv) {
    bool quick = false;
    std::vector<std::string> scenes, layers = {"off", "on", "visibility"};
    for (int i = 1; i < argc; ++i) {
        if (std::strcmp(argv[i], "--quick") == 0) quick = true;
        else if (std::strcmp(argv[i], "--variants") == 0 && i + 1 < argc) {
            layers.clear();
            std::stringstream list(argv[++i]);
            for (std::string v; std::getline(list, v, ',');) {
                if (v != "off" && v != "on" && v != "visibility" && v != "visibility-only") {
                    std::fprintf(stderr, "probeplace_quality: --variants: unknown variant \"%s\" (off, on, visibility, visibility-only)\n",
                                 v.c_str());
                    return 2;
                }
                layers.push_back(v);
            }
        } else
            scenes.push_back(argv[i]);
    }
    if (scenes.empty()) scenes = {"cornell-box", "two-rooms", "courtyard", "sponza"};
    json results;
    try {
        for (const auto& name : scenes) {
            if (name == "sponza") {
                const std::string path = probeplace_test::shared_scene("sponza/sponza.obj");
                if (path.empty()) {
                    std::printf("\n## sponza: skipped (../shared/scenes/sponza is absent)\n");
                    continue;
                }
                pp::Scene sponza;
                pp::load_mesh(path, sponza);
                sponza.name = "sponza";
                sponza.sun_lights.push_back({glm::normalize(glm::vec3(-0.3f, -1.0f, -0.15f)), 8.0f * glm::vec3(1.0f, 0.93f, 0.82f), 0.27f});
                sponza.sky.type = pp::Sky::Type::constant;
                sponza.sky.zenith = {0.35f, 0.45f, 0.65f};
                pp::Box b = sponza.bounds();
                sponza.probe_volumes = {{b.min + glm::vec3(4.0f), b.max - glm::vec3(4.0f)}};
                sponza.bake.bounces = 3;
                for (const auto& layer : layers) scene_report(name, &sponza, quick, layer, results);
            } else {
                for (const auto& layer : layers) scene_report(name, nullptr, quick, layer, results);
            }
        }
    } catch (const pp::Error& e) {
        std::fprintf(stderr, "probeplace_quality: error: %s\n", e.what());
        return 2;
    }
    pp::write_file_atomically("quality.json", results.dump(2) + "\n");
    std::printf("\nwrote quality.json\n");
    return 0;
}
