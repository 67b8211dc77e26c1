// probeplace run: the whole method in one command. It strings the library's stages together,
// scene -> dense placement -> bake -> EPs -> simplify -> export, and writes DIR/
//   dense.vdb, probes.json, probes.vdb, probes.ply, report.json, summary.txt,
//   error_curve.png, views.png, slices.png.
// Everything is computed first and written at the end, each file through a temporary name and a
// rename: an error or Ctrl-C leaves DIR with complete files only (and no new ones).
#include "setup.hpp"

#include <probeplace/pictures/figures.hpp>

namespace pictures = probeplace::pictures;

#include <map>
#include <random>
#include <sstream>
#include <sys/stat.h>

namespace probeplace_cli {
namespace {

/// What probeplace run writes into its folder.
constexpr const char* kRunOutputs[] = {"dense.vdb", "probes.json", "probes.vdb", "probes.ply", "report.json",
                                       "error_curve.png", "views.png", "slices.png", "viewer.html", "summary.txt"};

/// Per-probe display colour for probes.ply: irradiance facing up, tonemapped with the set's exposure.
template <class E>
std::vector<pictures::Colour> probe_colours(const std::vector<typename E::Coefficients>& probes, float exposure) {
    std::vector<pictures::Colour> out;
    for (const auto& c : probes) out.push_back(pictures::tonemap(pp::irradiance<E>(c, glm::dvec3(0, 1, 0)), exposure));
    return out;
}

std::string ply_text(const std::vector<glm::vec3>& p, const std::vector<pictures::Colour>& c) {
    std::ostringstream s;
    s << "ply\nformat ascii 1.0\ncomment probeplace: kept probes, coloured by irradiance facing +Y\nelement vertex "
      << p.size() << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n"
      << "property uchar green\nproperty uchar blue\nend_header\n";
    s.precision(9);
    for (std::size_t i = 0; i < p.size(); ++i)
        s << p[i].x << ' ' << p[i].y << ' ' << p[i].z << ' ' << std::lround(c[i].x * 255) << ' '
          << std::lround(c[i].y * 255) << ' ' << std::lround(c[i].z * 255) << '\n';
    return s.str();
}

/// The gate's outcome for summary.txt, and a warning when it did not hold.
std::string gate_text(const RunOptions& o, const pp::GatedResult& g) {
    if (g.rounds.empty() || g.ended == "not a tolerance stop") return "";
    const std::size_t added = g.rounds.back().evaluation_points - g.rounds.front().evaluation_points;
    const std::string rounds = std::to_string(g.rounds.size() - 1) + (g.rounds.size() == 2 ? " round" : " rounds");
    if (g.held) return g.rounds.size() == 1 ? "; gate held" : "; gate held after " + rounds + " (" + std::to_string(added) + " EPs added)";
    return "; gate NOT held (tolerance + " + number_text(o.gate_margin) + " points)";
}

std::string gate_warning(const RunOptions& o, const pp::GatedResult& g) {
    if (g.held || g.rounds.empty() || g.ended == "not a tolerance stop") return "";
    const std::string head = "the validation error " + number_text(g.rounds.back().validation_percent) +
                             "% exceeds the tolerance " + number_text(o.tolerance) + "% by more than --gate-margin " +
                             number_text(o.gate_margin) + ": ";
    if (fixed_eps(o)) return head + "--eps " + o.eps + " keeps a fixed count, so no EPs were added; use --eps auto";
    if (g.ended == "rounds")
        return head + "still after " + std::to_string(o.gate_rounds) + " rounds of added EPs (--gate-rounds)";
    if (g.ended == "points") return head + "the EPs that half of --memory-limit holds are spent";
    return head + "the failing cells hold no more occupancy samples outside geometry";
}

template <class E, class C>
int finish(const RunOptions& o, Setup& s, StageReporter& stages, pp::OutputFiles& files) {
    const std::size_t n = s.dense.positions.size();
    stages.begin("simplify");
    pp::SimplifyRequest q;
    q.source = "the dense set";
    q.metric = run_metric(o);
    q.norm = pp::parse_metric_norm(o.metric, "--metric");
    q.connectivity = connectivity_choice(o);
    q.settings.target_count = o.target_count;
    q.settings.target_fraction = o.target_fraction;
    q.settings.tolerance_percent = o.tolerance;
    q.settings.threads = thread_count(o.threads);
    q.settings.progress = [&](std::size_t removed, std::size_t, double) { return stages.progress(removed, n); };
    q.spatial_order = false;           // the scatter comes in VDB leaf order already
    q.keep_evaluation_points = false;  // they are in dense.vdb
    q.validation = pp::ValidationPoints{s.validation, {}, "the validation EPs"};
    // The validation gate (ep_coverage.hpp): with --eps auto, EPs are added in the kept cells
    // where held-out points fail, until the validation error is within the tolerance + margin.
    const bool fixed = fixed_eps(o) != 0;
    pp::GateSettings gate;
    gate.margin_points = o.gate_margin;
    gate.max_rounds = fixed ? 0 : o.gate_rounds;
    gate.max_points = std::max(s.dense.evaluation_points.size(),
                               ep_memory_cap(budget_of(o.memory_limit_gb, o.time_limit_hours), double(n), 3.0 * E::kCount));
    pp::GatedResult gated;
    if (o.tolerance >= 0) {
        std::uint64_t round_seed = o.seed + 0x6A7E0000ull;
        gated = pp::simplify_with_gate(
            s.dense, q, s.samples, gate,
            [&](const std::vector<glm::vec3>& points) { return outside_geometry(s, points, round_seed++, o.threads); },
            [&](const std::vector<glm::vec3>& points) { return ground_truth_at<E>(o, s, points, stages); });
    } else {
        gated.result = pp::simplify_probe_set(s.dense, q);
        gated.evaluation_points = s.dense.evaluation_points;
        gated.reference = s.dense.reference;
        gated.ended = "no tolerance";
    }
    if (const std::string w = gate_warning(o, gated); !w.empty()) {
        std::fprintf(stderr, "probeplace run: warning: %s\n", w.c_str());
        s.warnings.push_back(w);
    }
    s.dense.evaluation_points = std::move(gated.evaluation_points);  // dense.vdb keeps the EPs the result used
    s.dense.reference = std::move(gated.reference);
    stages.end();
    // The refit (refit.hpp) on the EPs the gate settled on: the removal runs again past the
    // tolerance, and the smallest count whose refit error holds it is kept.
    std::optional<pp::RefitResult> refit;
    if (o.refit) {
        stages.begin("refit");
        q.spatial_order = true;  // the gate's added EPs break the scatter's order
        pp::RefitSettings rs;
        rs.swap_trials = o.swaps;
        refit = pp::simplify_and_refit(s.dense, q, rs);
        stages.end();
    }
    const pp::SimplifyResult& r = refit ? refit->result : gated.result;
    const std::vector<std::uint32_t>& kept = r.kept_ids;
    pp::ProbeSet out = r.kept;
    // Two-stage baking: the kept probes baked again at the final quality, where they are (the
    // draft stage's virtual offsets stay). Each probe's numbers follow its position, so these
    // are the bits a single-stage bake at the final quality gives the same probes.
    std::vector<float> draft_coefficients;
    if (o.draft_samples > 0) {
        pp::BakeSettings final_settings = bake_settings(o, s.scene);
        final_settings.virtual_offset = false;
        stages.begin("final bake of " + std::to_string(out.positions.size()) + " kept probes");
        const pp::BakeResult final_bake = pp::bake_points<E>(s.tracing->tracer, out.positions, final_settings, bake_options(o, stages));
        const double seconds = stages.end();
        check_bake_finite(s, final_bake.coefficients);
        draft_coefficients = out.coefficients;
        out.coefficients = final_bake.coefficients;
        out.noise = final_bake.noise;
        double noise = 0.0;
        for (const float v : final_bake.noise) noise += v / double(std::max<std::size_t>(1, final_bake.noise.size()));
        s.bake["stages"] = {{"draft", {{"probes", n}, {"samples", o.draft_samples}, {"seconds", s.bake["seconds"]},
                                       {"rays", s.bake["rays"]}, {"mean_noise", s.bake["mean_noise"]}}},
                            {"final", {{"probes", out.positions.size()}, {"samples", final_settings.samples},
                                       {"noise_target", final_settings.noise_target > 0 ? json(final_settings.noise_target) : json(nullptr)},
                                       {"seconds", seconds}, {"rays", final_bake.rays}, {"mean_noise", noise}}}};
    }

    stages.begin("evaluate");
    const pp::MetricSettings& ms = q.metric;
    const auto probes = pp::coefficient_rows<E>(s.dense.coefficients);
    std::vector<std::uint32_t> all(n);
    for (std::uint32_t i = 0; i < n; ++i) all[i] = i;
    const int neighbours = q.connectivity.neighbours;
    const std::vector<float>* visibility = s.dense.visibility.empty() ? nullptr : &s.dense.visibility;
    const auto dense_at_validation =
        pp::interpolate_subset<E, C>(s.dense.positions, all, probes, s.validation, r.lattice, neighbours, visibility);
    // The kept probes' coefficients as written (refit ones with --refit), in the dense set's rows.
    auto final_probes = probes;
    {
        const auto written = pp::coefficient_rows<E>(out.coefficients);
        for (std::size_t i = 0; i < kept.size(); ++i) final_probes[kept[i]] = written[i];
    }
    const auto kept_at_validation =
        pp::interpolate_subset<E, C>(s.dense.positions, kept, final_probes, s.validation, r.lattice, neighbours, visibility);
    const auto truth = pp::coefficient_rows<E>(s.validation_truth);
    const pp::ErrorFigures kept_truth = pp::error_figures<E>(ms, kept_at_validation, truth);
    std::optional<pp::ErrorFigures> greedy_truth, before_truth;  // --refit: the greedy set, and the refit count baked
    if (refit) {
        greedy_truth = pp::error_figures<E>(ms, pp::interpolate_subset<E, C>(s.dense.positions, gated.result.kept_ids, probes,
                                                                               s.validation, r.lattice, neighbours, visibility),
                                            truth);
        before_truth = pp::error_figures<E>(
            ms, pp::interpolate_subset<E, C>(s.dense.positions, kept, probes, s.validation, r.lattice, neighbours, visibility),
            truth);
    }
    const pp::ErrorFigures dense_truth = pp::error_figures<E>(ms, dense_at_validation, truth);
    std::optional<pp::ErrorFigures> draft_truth;  // two-stage: the kept probes with their draft coefficients
    if (!draft_coefficients.empty()) {
        auto draft_probes = probes;
        const auto rows = pp::coefficient_rows<E>(draft_coefficients);
        for (std::size_t i = 0; i < kept.size(); ++i) draft_probes[kept[i]] = rows[i];
        draft_truth = pp::error_figures<E>(
            ms, pp::interpolate_subset<E, C>(s.dense.positions, kept, draft_probes, s.validation, r.lattice, neighbours, visibility), truth);
    }
    const double ground_truth_error = kept_truth.metric_percent;
    const double dense_ground_truth_error = dense_truth.metric_percent;
    const double training_error = r.error_percent;
    const double validation_error = r.validation_error_percent.value_or(0.0);
    const pp::RemovalRecord& record = r.record;
    std::vector<typename E::Coefficients> kept_probes;
    for (const auto i : kept) kept_probes.push_back(final_probes[i]);
    const float exposure = pp::display_exposure<E>(probes);
    const auto colours = probe_colours<E>(kept_probes, exposure);
    stages.end();

    stages.begin("pictures");
    const std::string error_curve_png = pictures::error_curve(
        record, n, o.tolerance, o.criterion,
        r.validation_error_percent ? *r.validation_error_percent : std::numeric_limits<double>::quiet_NaN()).png();
    std::vector<glm::vec3> kept_irradiance;
    for (const auto& c : kept_probes) kept_irradiance.push_back(pp::irradiance<E>(c, glm::dvec3(0, 1, 0)));
    pictures::LayerViewInput views;
    views.vertices = &s.scene.vertices;
    views.triangles = &s.scene.triangles;
    views.dense = &s.dense.positions;
    views.kept = &out.positions;
    views.kept_irradiance = &kept_irradiance;
    views.exposure = exposure;
    const std::string views_png = pictures::layer_views(views).png();
    pictures::SliceInput<E> cut;
    cut.vertices = &s.scene.vertices;
    cut.triangles = &s.scene.triangles;
    cut.box_min = s.volumes[0].min;
    cut.box_max = s.volumes[0].max;
    for (const auto& v : s.volumes) {
        cut.box_min = glm::min(cut.box_min, v.min);
        cut.box_max = glm::max(cut.box_max, v.max);
    }
    cut.positions = &s.dense.positions;
    cut.dense_probes = &probes;
    cut.kept_probes = &final_probes;
    cut.kept = &kept;
    cut.lattice = r.lattice;
    cut.neighbours = neighbours;
    cut.visibility = visibility;
    cut.metric = ms;
    cut.exposure = exposure;
    cut.outside_geometry = [&](const std::vector<glm::vec3>& points) {
        return outside_geometry(s, points, o.seed + 0x511CE000ull, o.threads);
    };
    const std::string slices_png = pictures::slices<E, C>(cut).png();
    stages.end();

    stages.begin("viewer");
    std::string viewer_html;
    {
        ViewerInput in;
        in.scene = &s.scene;
        in.dense = &s.dense;
        in.kept = &out;
        in.record = &record;
        in.metric = ms;
        in.criterion = o.criterion;
        in.reference = o.reference;
        in.tolerance = o.tolerance;
        in.connectivity = o.connectivity;
        in.lattice = r.lattice;
        viewer_html = viewer_page_for(in);
    }
    stages.end();

    json report = simplification_report(r, q, n, s.dense.evaluation_points.size(), s.validation.size());
    report["kept_fraction"] = n ? double(kept.size()) / n : 0.0;
    report["scene"] = s.scene.name;
    json& settings = report["settings"];
    settings["criterion"] = o.criterion;
    settings["reference"] = o.reference;
    settings.update(json{{"seed", o.seed}, {"placement", o.placement}, {"spacing", s.spacing},
                         {"surface_distance", s.surface_distance}, {"ep_source", o.ep_source},
                         {"bake_quality", o.quality}});
    report["placement"] = s.placement;
    report["bake"] = s.bake;
    report["ground_truth_error_percent"] = ground_truth_error;
    report["dense_ground_truth_error_percent"] = dense_ground_truth_error;
    const auto figures_json = [](const pp::ErrorFigures& f) {
        return json{{"metric_percent", f.metric_percent}, {"median_percent", f.median_percent},
                    {"p90_percent", f.p90_percent}, {"energy_percent", f.energy_percent}};
    };
    report["ground_truth"] = {{"points", kept_truth.points}, {"criterion", o.criterion},
                              {"kept", figures_json(kept_truth)}, {"dense", figures_json(dense_truth)}};
    if (draft_truth) report["bake"]["stages"]["draft"]["kept_ground_truth_error_percent"] = draft_truth->metric_percent;
    if (draft_truth) report["bake"]["stages"]["final"]["kept_ground_truth_error_percent"] = kept_truth.metric_percent;
    report["refit"] = nullptr;
    if (refit) {
        report["refit"] = refit_report(refit->refit);
        report["refit"]["ground_truth_error_percent"] = {{"greedy", greedy_truth->metric_percent},
                                                         {"before", before_truth->metric_percent},
                                                         {"after", kept_truth.metric_percent}};
        report["refit"]["greedy_validation_gate_count"] = gated.result.kept_ids.size();
    }
    report["evaluation"] = s.evaluation;
    report["evaluation"]["count"] = s.dense.evaluation_points.size();
    report["evaluation"]["per_dense_probe"] = double(s.dense.evaluation_points.size()) / double(std::max<std::size_t>(1, n));
    json rounds = json::array();
    double gate_seconds = 0.0;
    for (std::size_t i = 0; i < gated.rounds.size(); ++i) {
        const pp::GateRound& g = gated.rounds[i];
        rounds.push_back({{"evaluation_points", g.evaluation_points}, {"added", g.added}, {"kept", g.kept},
                          {"training_error_percent", g.training_percent}, {"validation_error_percent", g.validation_percent},
                          {"failing_validation_points", g.failing_points}, {"failing_cells", g.failing_cells},
                          {"seconds", g.seconds}});
        gate_seconds += g.seconds - (i == 0 ? g.simplify_seconds : 0.0);  // the first simplification is not the gate's
    }
    report["validation_gate"] = {{"margin_points", gate.margin_points}, {"max_rounds", gate.max_rounds},
                                 {"max_points", gate.max_points}, {"held", gated.held}, {"ended", gated.ended},
                                 {"rounds", rounds}, {"seconds", gate_seconds}};
    report["training_validation_gap_percent"] = validation_error - training_error;
    report["timings_s"] = stages.timings;
    report["peak_memory_bytes"] = peak_memory_bytes();
    report["warnings"] = s.warnings;

    char line[512];
    std::string summary = "probeplace run: " + s.scene.name + "\n";
    std::snprintf(line, sizeof line, "dense probes      %zu (%s, spacing %.4g; %zu dropped near surfaces, %zu inside geometry)\n",
                  n, o.placement.c_str(), s.spacing, std::size_t(s.placement.value("dropped_near_surface", 0)),
                  std::size_t(s.bake.value("dropped_invalid", 0)));
    summary += line;
    std::snprintf(line, sizeof line, "kept probes       %zu (%.1f%% of the dense set), stop: %s\n", kept.size(),
                  100.0 * kept.size() / std::max<std::size_t>(1, n), pp::to_string(record.stop));
    summary += line;
    std::snprintf(line, sizeof line, "error (%s)  training %.3f%%, validation %.3f%%, tolerance %.3g%%%s\n", o.criterion.c_str(),
                  training_error, validation_error, o.tolerance, gate_text(o, gated).c_str());
    summary += line;
    std::snprintf(line, sizeof line,
                  "                  training: at the %zu EPs the simplifier measured; validation: at %zu held-out EPs, "
                  "the error anywhere in the EP volume\n",
                  s.dense.evaluation_points.size(), s.validation.size());
    summary += line;
    std::snprintf(line, sizeof line,
                  "vs ground truth   path traced at the %zu validation EPs: the light the engine shows, not the dense set\n",
                  kept_truth.points);
    summary += line;
    const auto truth_line = [&](const char* name, double kept_value, double dense_value, const char* meaning) {
        std::snprintf(line, sizeof line, "  %-15s kept %7.3f%%, dense %7.3f%%   %s\n", name, kept_value, dense_value, meaning);
        summary += line;
    };
    truth_line("metric", kept_truth.metric_percent, dense_truth.metric_percent,
               "the contract metric: mean relative error over EPs and directions");
    truth_line("median EP", kept_truth.median_percent, dense_truth.median_percent, "half of the EPs err less than this");
    truth_line("90th pct EP", kept_truth.p90_percent, dense_truth.p90_percent, "nine EPs in ten err less than this");
    truth_line("energy", kept_truth.energy_percent, dense_truth.energy_percent,
               "sum |dY| / sum Y_ref: luminance error weighted by light (dark EPs count by their light)");
    if (s.bake["noise_target"].is_number())
        std::snprintf(line, sizeof line, "bake              adaptive to %.3g%% noise: %.0f samples/probe on average (p90 %d, max %d), mean noise %.3f%%, %.1f s\n",
                      100.0 * s.bake["noise_target"].get<double>(), s.bake["samples_per_probe"].value("mean", 0.0),
                      s.bake["samples_per_probe"].value("p90", 0), s.bake["samples_per_probe"].value("max", 0),
                      100.0 * s.bake.value("mean_noise", 0.0), s.bake.value("seconds", 0.0));
    else
        std::snprintf(line, sizeof line, "bake              %d samples/probe, mean noise %.3f%%, %.1f s\n",
                      s.bake.value("samples", 0), 100.0 * s.bake.value("mean_noise", 0.0), s.bake.value("seconds", 0.0));
    summary += line;
    if (draft_truth) {
        const json& f = s.bake["stages"]["final"];
        std::snprintf(line, sizeof line,
                      "two-stage bake    dense at %d paths, then the %zu kept probes at %d paths in %.1f s; ground truth: "
                      "kept %.3f%% with the final coefficients, %.3f%% with the draft ones\n",
                      o.draft_samples, out.positions.size(), f.value("samples", 0), f.value("seconds", 0.0), kept_truth.metric_percent,
                      draft_truth->metric_percent);
        summary += line;
    }
    std::snprintf(line, sizeof line, "simplify          %.2f s; total %.1f s\n", stages.timings.value("simplify", 0.0),
                  [&] { double t = 0; for (auto& item : stages.timings.items()) t += item.value().template get<double>(); return t; }());
    summary += line;

    // Every file to its temporary, then all renamed into place together (OutputFiles).
    const std::string dir = o.out + "/";
    stage_dense_file(files, dir + "dense.vdb", o, s);
    files.stage(dir + "probes.json", pp::probe_set_json(out).dump() + "\n");
    files.stage(dir + "probes.vdb", [&](const std::string& t) { pp::write_probe_set_vdb(t, out); });
    files.stage(dir + "probes.ply", ply_text(out.positions, colours));
    files.stage(dir + "report.json", report.dump(2, ' ', false, json::error_handler_t::replace) + "\n");  // paths need not be UTF-8
    files.stage(dir + "error_curve.png", error_curve_png);
    files.stage(dir + "views.png", views_png);
    files.stage(dir + "slices.png", slices_png);
    files.stage(dir + "viewer.html", viewer_html);
    {
        // Engine files: the Godot bounds hold every EP, training and validation (where objects are lit).
        const EngineChoice engines = EngineChoice::parse(o.export_engines, "--export");
        std::vector<glm::vec3> cover = s.dense.evaluation_points;
        cover.insert(cover.end(), s.validation.begin(), s.validation.end());
        summary += stage_engine_files(files, out, dir + "probes.json", engines.godot ? dir + "probes.tres" : "",
                                      engines.unity ? dir + "unity-probes.json" : "", cover);
    }
    files.stage(dir + "summary.txt", summary);
    files.commit();
    std::fputs(summary.c_str(), stdout);
    return 0;
}

int pipeline(const RunOptions& o) {
    // The outputs are declared before any work: none may be an input, a folder or another output.
    std::vector<std::string> inputs;
    for (const std::string* input : {&o.scene_file, &o.positions_file, &o.dense})
        if (!input->empty()) inputs.push_back(*input);
    pp::OutputFiles files(inputs);
    for (const char* name : kRunOutputs) files.declare(o.out + "/" + name, "--out");
    if (o.max_samples > 0 && !(o.noise_target_percent > 0.0))
        throw pp::InputError("--max-samples: has no effect without --noise-target (it bounds the adaptive sampling)");
    const EngineChoice engines = EngineChoice::parse(o.export_engines, "--export");
    if ((engines.godot || engines.unity) && o.encoding == "ambient_cube")
        throw pp::InputError("--export: engines take spherical harmonics; --encoding ambient_cube cannot be exported (use sh2 or sh3)");
    if (engines.godot) {
        files.declare(o.out + "/probes.tres", "--export godot");
        files.declare(o.out + "/probes.tscn", "--export godot");
    }
    if (engines.unity) files.declare(o.out + "/unity-probes.json", "--export unity");
    if (o.draft_samples > 0) {
        if (!o.dense.empty()) throw pp::InputError("--draft-samples: has no effect with --dense (the dense set is baked already)");
        if (o.refit)
            throw pp::InputError("--draft-samples: cannot be combined with --refit (the refit fits the kept coefficients to the "
                                 "draft dense set, and the final bake would replace them)");
        if (o.draft_samples < 16) throw pp::InputError("--draft-samples: at least the 16 batches of the noise estimate, got " + std::to_string(o.draft_samples));
    }
    StageReporter stages;
    Setup s = prepare(o, stages);
    return pp::with_encoding(o.encoding, [&](auto encoding) {
        using E = typename decltype(encoding)::type;
        return pp::with_connectivity(connectivity_choice(o), [&](auto connectivity) {
            using C = typename decltype(connectivity)::type;
            if (o.dense.empty()) {
                bake_setup<E>(o, s, stages);
                place_evaluation_points<E, C>(o, s, stages);
            } else {
                stages.begin("dense set from " + o.dense);
                adopt_dense_file(o, s, o.dense);
                stages.end();
            }
            return finish<E, C>(o, s, stages, files);
        });
    });
}

}  // namespace

int run_pipeline(const RunOptions& options) { return pipeline(options); }

}  // namespace probeplace_cli
