// probeplace: the command-line tool. It only strings the library's stages together:
//   probeplace simplify IN.json -o OUT.json [--report R.json] [options]
//   probeplace evaluate PROBES.json --points P.json -o VALUES.json [options]
//   probeplace error PROBES.json --reference DENSE.json [options]
//   probeplace synth -o OUT.json [options]      (an analytic dense set, for demos and tests)
//   probeplace export PROBES --godot OUT.tres --unity OUT.json   (engine files, io/engine_export.hpp)
//   probeplace run [SCENE.json | --builtin NAME] --out DIR [options]   (the pipeline, run.cpp)
// A command's outputs are one transaction (pp::OutputFiles): declared before any work, written to
// temporaries and renamed together, so an error or a signal leaves nothing behind and every
// older file untouched.
#include "common.hpp"

#include <probeplace/io/points.hpp>

#include <CLI/CLI.hpp>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <unistd.h>

namespace {
using namespace probeplace_cli;
using pp::PointSet;

PointSet read_points(const std::string& path, const std::string& encoding) {
    return pp::parse_points(pp::read_file(path), path, encoding);
}

int simplify(const Options& o, const pp::ProbeSet& in, double read_seconds, pp::OutputFiles& files) {
    pp::SimplifyRequest q;
    q.source = o.input;
    q.metric = metric_settings(o);
    q.norm = pp::parse_metric_norm(o.metric, "--metric");
    q.connectivity = pp::ConnectivityChoice::parse(o.connectivity, "--connectivity");
    // A set baked with visibility (probes@1 "visibility") is simplified as it will be shown:
    // with visibility-weighted Delaunay interpolation.
    q.connectivity.visibility = !in.visibility.empty() && q.connectivity.neighbours == 0;
    if (!in.visibility.empty() && q.connectivity.neighbours != 0)
        std::fprintf(stderr, "probeplace simplify: warning: %s holds visibility data, which --connectivity %s does not use "
                             "(it weights Delaunay interpolation only)\n", o.input.c_str(), o.connectivity.c_str());
    q.strategy = o.strategy == "exhaustive" ? pp::Strategy::exhaustive : pp::Strategy::queue;
    q.settings.target_count = o.target_count;
    q.settings.target_fraction = o.target_fraction;
    q.settings.tolerance_percent = o.tolerance;
    q.settings.mode = o.mode == "lazy" ? pp::QueueMode::lazy : pp::QueueMode::eager;
    q.settings.threads = thread_count(o.threads);
    Progress progress(true);
    q.settings.progress = [&](std::size_t r, std::size_t l, double e) { return progress(r, l, e); };
    if (!o.validation.empty()) {
        PointSet v = read_points(o.validation, in.encoding);
        q.validation = pp::ValidationPoints{std::move(v.points), std::move(v.reference), o.validation};
    }
    std::optional<pp::RefitResult> refit;
    if (o.swaps > 0 && !o.refit) throw pp::InputError("--swaps: has no effect without --refit (the swaps are part of it)");
    if (o.refit) {
        if (o.strategy == "exhaustive")
            throw pp::InputError("--refit: works with --strategy queue, not exhaustive (a reference implementation)");
        pp::RefitSettings rs;
        rs.swap_trials = o.swaps;
        refit = pp::simplify_and_refit(in, q, rs);
    }
    const pp::SimplifyResult r = refit ? refit->result : pp::simplify_probe_set(in, q);
    progress.done();

    json report = simplification_report(r, q, in.positions.size(), in.evaluation_points.size(),
                                        q.validation ? q.validation->points.size() : 0);
    report["refit"] = refit ? refit_report(refit->refit) : json(nullptr);
    report["input"] = o.input;
    report["settings"]["criterion"] = o.weights.empty() ? o.criterion : "custom";
    report["settings"]["directions"] = o.directions;
    report["settings"]["validation"] = o.validation;
    report["timings_s"] = {{"read", read_seconds}, {"setup", r.setup_seconds}, {"simplify", r.simplify_seconds},
                           {"refit", refit ? refit->refit.seconds : 0.0}, {"finish", r.finish_seconds}};
    report["peak_memory_bytes"] = peak_memory_bytes();

    // Both files to their temporaries, then both renamed: never one without the other.
    if (is_vdb(o.output)) files.stage(o.output, [&](const std::string& t) { pp::write_probe_set_vdb(t, r.kept); });
    else files.stage(o.output, pp::probe_set_json(r.kept).dump() + "\n");
    if (!o.report.empty()) files.stage(o.report, report.dump(2, ' ', false, json::error_handler_t::replace) + "\n");  // paths need not be UTF-8
    files.commit();
    std::printf("probeplace simplify: %zu -> %zu probes, error %f%% on %zu EPs, stop: %s, %f s\n", in.positions.size(),
                r.kept_ids.size(), r.error_percent, in.evaluation_points.size(), pp::to_string(r.record.stop),
                r.simplify_seconds);
    // The tolerance promises nothing where the EPs do not look (probeplace run's gate adds EPs).
    if (r.validation_error_percent && r.record.stop != pp::StopReason::target && r.record.stop != pp::StopReason::cancelled &&
        *r.validation_error_percent > o.tolerance + 0.25)
        std::fprintf(stderr,
                     "probeplace simplify: warning: the error at --validation %s is %.3f%%, past --tolerance %g%% (%.3f%% at "
                     "the EPs): the input's EPs are too sparse to hold the tolerance elsewhere; give more EPs\n",
                     o.validation.c_str(), *r.validation_error_percent, o.tolerance, r.error_percent);
    return 0;
}

/// Values at points: the interpolated coefficients, and radiance and irradiance in each of the
/// metric's directions, or once as the sphere mean in average mode.
template <class E, class C>
int evaluate(const Options& o, const pp::ProbeSet& in, pp::OutputFiles& files) {
    const auto probes = unflatten<E>(in.coefficients);
    const PointSet points = read_points(o.points, in.encoding);
    std::vector<std::uint32_t> all(in.positions.size());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    const pp::MetricSettings ms = metric_settings(o);
    const bool average = ms.directions == 0;
    const std::vector<glm::dvec3> dirs = pp::fibonacci_directions(average ? 0 : std::size_t(ms.directions));
    const auto values = pp::interpolate_subset<E, C>(in.positions, all, probes, points.points, 0.0, neighbours_of(o.connectivity));
    json j;
    j["format"] = "probeplace/values@1";
    j["encoding"] = in.encoding;
    j["points"] = pp::detail::points_json(points.points);
    json d = json::array();
    for (const auto& w : dirs) d.push_back({w.x, w.y, w.z});
    j["directions"] = average ? json("average") : d;
    json coeffs = json::array(), irr = json::array(), rad = json::array();
    const auto rgb = [](const glm::vec3& v) { return json{double(v.x), double(v.y), double(v.z)}; };
    for (const auto& c : values) {
        coeffs.push_back(coefficients_json<E>(c));
        json ir = json::array(), ra = json::array();
        if (average) {  // the sphere means the metric's average mode compares (see metric.hpp)
            const glm::vec3 m = pp::mean<E>(c);
            ra.push_back(rgb(m));
            ir.push_back(rgb(m * static_cast<float>(pp::kPi)));
        }
        for (const auto& w : dirs) {
            ir.push_back(rgb(pp::irradiance<E>(c, w)));
            ra.push_back(rgb(pp::radiance<E>(c, w)));
        }
        irr.push_back(ir);
        rad.push_back(ra);
    }
    j["coefficients"] = coeffs;
    j["irradiance"] = irr;
    j["radiance"] = rad;
    files.stage(o.output, j.dump() + "\n");
    files.commit();
    std::printf("probeplace evaluate: %zu points, %s -> %s\n", points.points.size(),
                average ? "sphere means" : (std::to_string(dirs.size()) + " directions").c_str(), o.output.c_str());
    return 0;
}

template <class E, class C>
int error(const Options& o, const pp::ProbeSet& in) {
    const pp::ProbeSet dense = read_probes(o.reference, decode_limits(o.memory_limit_gb));
    if (dense.encoding != in.encoding)
        throw pp::InputError(o.reference + ": /encoding: is \"" + dense.encoding + "\" but " + o.input + " is \"" + in.encoding + "\"");
    if (dense.evaluation_points.empty())
        throw pp::InputError(o.reference + ": /evaluation_points: missing or empty");
    std::vector<std::uint32_t> all_dense(dense.positions.size()), all(in.positions.size());
    for (std::uint32_t i = 0; i < all_dense.size(); ++i) all_dense[i] = i;
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    const int neighbours = neighbours_of(o.connectivity);
    const auto reference = dense.reference.empty()
                               ? pp::interpolate_subset<E, C>(dense.positions, all_dense, unflatten<E>(dense.coefficients),
                                                              dense.evaluation_points, 0.0, neighbours)
                               : unflatten<E>(dense.reference);
    pp::Metric<E> metric(metric_settings(o));
    metric.set_reference(reference.data(), reference.size());
    C c;
    Builder<C>{&in.positions, &dense.evaluation_points, 0.0, neighbours}(all, c);
    const auto probes = unflatten<E>(in.coefficients);
    const double e = pp::global_error<E>(c, probes.data(), metric);
    std::printf("error_percent %.9g\n", e);
    return 0;
}

/// probeplace export: a probe set as Godot 4 and Unity load it (io/engine_export.hpp).
struct ExportOptions {
    std::string godot, unity, cover;
};
int export_probes(const Options& o, const ExportOptions& e) {
    if (e.godot.empty() && e.unity.empty())
        throw pp::InputError("export: no output named (--godot OUT.tres, --unity OUT.json, or both)");
    std::vector<std::string> inputs{o.input};
    if (!e.cover.empty()) inputs.push_back(e.cover);
    pp::OutputFiles files(inputs);
    if (!e.godot.empty()) {
        files.declare(e.godot, "--godot");
        files.declare(godot_scene_path(e.godot), "--godot (its scene, " + godot_scene_path(e.godot) + ")");
    }
    if (!e.unity.empty()) files.declare(e.unity, "--unity");
    const pp::ProbeSet in = read_probes(o.input, decode_limits(o.memory_limit_gb));
    std::vector<glm::vec3> cover;
    if (!e.cover.empty())
        cover = is_vdb(e.cover) ? read_probes(e.cover, decode_limits(o.memory_limit_gb)).evaluation_points
                                : read_points(e.cover, in.encoding).points;
    const std::string said = stage_engine_files(files, in, o.input, e.godot, e.unity, cover);
    files.commit();
    std::fputs(said.c_str(), stdout);
    return 0;
}

int run_on_probes(const std::string& command, const Options& o) {
    const auto t0 = std::chrono::steady_clock::now();
    if (o.strategy != "queue" && o.strategy != "exhaustive")
        throw pp::InputError("--strategy: expected queue or exhaustive, got \"" + o.strategy + "\"");
    if (o.mode != "eager" && o.mode != "lazy")
        throw pp::InputError("--mode: expected eager or lazy, got \"" + o.mode + "\"");
    // The outputs are declared before any work: none may be an input, a folder or another output.
    std::vector<std::string> inputs{o.input};
    for (const std::string* input : {&o.validation, &o.points, &o.reference})
        if (!input->empty()) inputs.push_back(*input);
    pp::OutputFiles files(inputs);
    if (command != "error") files.declare(o.output, "-o");
    if (command == "simplify" && !o.report.empty()) files.declare(o.report, "--report");
    const pp::ProbeSet in = read_probes(o.input, decode_limits(o.memory_limit_gb));
    const double read_seconds = seconds_since(t0);
    if (command == "simplify") {
        pp::require_memory(budget_of(o.memory_limit_gb, 24.0),
                           o.input + ": simplifying " + std::to_string(in.positions.size()) + " probes with " +
                               std::to_string(in.evaluation_points.size()) + " EPs",
                           pp::estimate::simplify_bytes(double(in.positions.size()), double(in.evaluation_points.size()),
                                                        double(in.row())));
        return simplify(o, in, read_seconds, files);
    }
    return pp::with_encoding(in.encoding, [&](auto encoding) {
        return pp::with_connectivity(pp::ConnectivityChoice::parse(o.connectivity, "--connectivity"), [&](auto connectivity) {
            using E = typename decltype(encoding)::type;
            using C = typename decltype(connectivity)::type;
            return command == "evaluate" ? evaluate<E, C>(o, in, files) : error<E, C>(o, in);
        });
    });
}

template <class E>
void synth_coefficients(const std::vector<glm::vec3>& positions, const glm::dvec3& size, std::vector<float>& out) {
    for (const auto& p : positions) {
        const auto c = pp::synthetic_room<E>(glm::dvec3(p), size);
        for (int k = 0; k < E::kCount; ++k) { out.push_back(c[k].x); out.push_back(c[k].y); out.push_back(c[k].z); }
    }
}

int synth(const Options& o) {
    pp::OutputFiles files;
    files.declare(o.output, "-o");
    const std::vector<double> g = comma_numbers(o.grid, 3, "--grid", "NX,NY,NZ");
    int n[3];
    for (int k = 0; k < 3; ++k) {
        if (!(g[k] >= 2 && g[k] <= 10000 && g[k] == std::floor(g[k])))
            throw pp::InputError("--grid: expected NX,NY,NZ, integers in 2..10000, got \"" + o.grid + "\"");
        n[k] = static_cast<int>(g[k]);
    }
    if (double(n[0]) * n[1] * n[2] > double(kMaxSynthPoints))
        throw pp::InputError("--grid: " + o.grid + " is " + std::to_string(static_cast<long long>(n[0]) * n[1] * n[2]) +
                             " probes; synth writes at most " + std::to_string(kMaxSynthPoints));
    if (pp::coefficient_count(o.encoding) == 0)
        throw pp::InputError("--encoding: expected sh2, sh3 or ambient_cube, got \"" + o.encoding + "\"");
    const glm::dvec3 size(1.0);
    pp::ProbeSet s;
    s.encoding = o.encoding;
    for (int i = 0; i < n[0]; ++i)
        for (int j = 0; j < n[1]; ++j)
            for (int k = 0; k < n[2]; ++k)
                s.positions.push_back(glm::vec3(0.05f + 0.9f * float(i) / float(n[0] - 1), 0.05f + 0.9f * float(j) / float(n[1] - 1),
                                                0.05f + 0.9f * float(k) / float(n[2] - 1)));
    std::mt19937_64 rng(o.seed);
    for (std::size_t e = 0; e < o.point_count; ++e) {
        glm::vec3 p;
        for (int k = 0; k < 3; ++k) p[k] = 0.05f + 0.9f * float((rng() >> 11) * (1.0 / 9007199254740992.0));
        s.evaluation_points.push_back(p);
    }
    pp::with_encoding(o.encoding, [&](auto encoding) {
        synth_coefficients<typename decltype(encoding)::type>(s.positions, size, s.coefficients);
    });
    if (is_vdb(o.output)) files.stage(o.output, [&](const std::string& t) { pp::write_probe_set_vdb(t, s); });
    else files.stage(o.output, pp::probe_set_json(s).dump() + "\n");
    files.commit();
    std::printf("probeplace synth: %zu probes (%dx%dx%d grid) and %zu EPs of the synthetic room, %s -> %s\n",
                s.positions.size(), n[0], n[1], n[2], s.evaluation_points.size(), o.encoding.c_str(), o.output.c_str());
    return 0;
}

/// A number option's check, run on its text before conversion: finite, and in [lo, hi] (or
/// (lo, hi] with `open_low`). CLI::Range lets NaN through, and an unsigned option would wrap a
/// negative value; the option's name comes first in CLI11's message.
CLI::Validator number_in(double lo, double hi, bool open_low = false) {
    const auto shown = [](double v) {
        char text[32];
        std::snprintf(text, sizeof text, "%g", v);
        return std::string(text);
    };
    const std::string range = std::string(open_low ? "(" : "[") + shown(lo) + ", " + shown(hi) + "]";
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            char* end = nullptr;
            const double v = std::strtod(text.c_str(), &end);
            if (text.empty() || *end != '\0' || !std::isfinite(v)) return "expected a finite number, got \"" + text + "\"";
            if (v < lo || v > hi || (open_low && v == lo)) return "expected a number in " + range + ", got " + text;
            return {};
        },
        "NUMBER in " + range);
}
/// An integer option's check, likewise: digits only (an optional sign), in [lo, hi].
CLI::Validator integer_in(long long lo, long long hi) {
    const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            char* end = nullptr;
            errno = 0;
            const long long v = std::strtoll(text.c_str(), &end, 10);
            if (text.empty() || *end != '\0' || errno == ERANGE) return "expected an integer, got \"" + text + "\"";
            if (v < lo || v > hi) return "expected an integer in " + range + ", got " + text;
            return {};
        },
        "INT in " + range);
}
constexpr long long kMaxCount = 4'000'000'000LL;  // probe and point indices are 32-bit
constexpr double kHuge = 1e30;

/// The metric's options. Without `weighted` (evaluate, which writes radiance and irradiance
/// unweighted), --criterion, --weights and --quantity are accepted by the parser only to be
/// refused with a message (see refuse_unused).
std::vector<CLI::Option*> add_metric_options(CLI::App* c, Options& o, bool weighted = true) {
    std::vector<CLI::Option*> unused;
    const auto add = [&](const char* name, std::string& value, const char* help) {
        CLI::Option* option = c->add_option(name, value, weighted ? help : "not used by this command");
        if (!weighted) unused.push_back(option);
        return option;
    };
    add("--criterion", o.criterion, "luminance or chrominance")->capture_default_str();
    add("--weights", o.weights, "custom weights wY,wCo,wCg (overrides --criterion)");
    add("--quantity", o.quantity, "irradiance or radiance")->capture_default_str();
    c->add_option("--directions", o.directions, "sample directions N, or average")->capture_default_str();
    c->add_option("--connectivity", o.connectivity, "delaunay or knn:K (K in 1..8)")->capture_default_str();
    return unused;
}

/// --weights replaces the criterion's weights: a --criterion beside it would do nothing.
void refuse_with_weights(const CLI::App* command) {
    if (command->count("--weights") > 0 && command->count("--criterion") > 0)
        throw pp::InputError("--criterion: has no effect with --weights, which sets the weights itself");
}

/// Options a command accepts from the shared set but does not use: an error, not a silent no-op.
void refuse_unused(const std::string& context, const std::vector<CLI::Option*>& options, const char* why) {
    for (const CLI::Option* option : options)
        if (option->count() > 0) throw pp::InputError(option->get_name() + ": has no effect " + context + ": " + why);
}

}  // namespace

int main(int argc, char** argv) {
    pp::install_output_signal_handlers();
    CLI::App app{"probeplace: turns a dense baked light-probe set into the smallest set that keeps the lighting"};
    app.require_subcommand(1);
    Options o;
    auto* simplify_cmd = app.add_subcommand("simplify", "remove probes while the EP error stays within tolerance");
    simplify_cmd->add_option("input", o.input, "dense probe set (probeplace/probes@1: .json, or .vdb)")->required();
    simplify_cmd->add_option("-o,--output", o.output, "simplified probe set (.json or .vdb)")->required();
    simplify_cmd->add_option("--report", o.report, "report file (probeplace/report@1)");
    add_metric_options(simplify_cmd, o);
    auto* count = simplify_cmd->add_option("--target-count", o.target_count, "stop when this many probes remain")->check(integer_in(1, kMaxCount));
    simplify_cmd->add_option("--target-fraction", o.target_fraction, "stop at this fraction of the input")->excludes(count)->check(number_in(0, 1, true));
    simplify_cmd->add_option("--tolerance", o.tolerance, "maximum error in percent (negative: none)")->capture_default_str()->check(number_in(-kHuge, kHuge));
    simplify_cmd->add_option("--strategy", o.strategy, "queue or exhaustive")->capture_default_str();
    simplify_cmd->add_option("--metric", o.metric, "l1 (the paper's) or l2 (root-mean-square relative error)")->capture_default_str();
    simplify_cmd->add_flag("--refit", o.refit, "least-squares refit of the kept coefficients; with a tolerance, the smallest count whose refit error holds it");
    simplify_cmd->add_option("--swaps", o.swaps, "with --refit: trial swaps of a kept probe for a removed neighbour (0: none)")->check(integer_in(0, 100000000));
    CLI::Option* mode = simplify_cmd->add_option("--mode", o.mode, "eager or lazy (queue strategy)")->capture_default_str();
    CLI::Option* threads = simplify_cmd->add_option("--threads", o.threads, "worker threads (0: all cores; queue strategy)")
                               ->capture_default_str()->check(integer_in(0, kMaxThreads));
    simplify_cmd->add_option("--validation", o.validation, "validation EPs (probeplace/points@1 or a probe set's EPs)");

    auto* evaluate_cmd = app.add_subcommand("evaluate", "interpolate a probe set at points");
    evaluate_cmd->add_option("probes", o.input, "probe set")->required();
    evaluate_cmd->add_option("--points", o.points, "points (probeplace/points@1)")->required();
    evaluate_cmd->add_option("-o,--output", o.output, "values file (probeplace/values@1)")->required();
    const auto evaluate_unused = add_metric_options(evaluate_cmd, o, false);

    auto* error_cmd = app.add_subcommand("error", "global error of a probe set against a dense set's EPs");
    error_cmd->add_option("probes", o.input, "probe set")->required();
    error_cmd->add_option("--reference", o.reference, "dense probe set with evaluation_points")->required();
    add_metric_options(error_cmd, o);

    for (CLI::App* command : {simplify_cmd, evaluate_cmd, error_cmd})
        command->add_option("--memory-limit", o.memory_limit_gb, "GB of memory a request may take (estimated before work)")
            ->capture_default_str()->check(number_in(0, kHuge, true));

    ExportOptions ex;
    auto* export_cmd = app.add_subcommand("export", "write a probe set for an engine: Godot 4 (LightmapGIData .tres + .tscn), Unity (JSON)");
    export_cmd->add_option("probes", o.input, "probe set (probeplace/probes@1: .json, or .vdb)")->required();
    export_cmd->add_option("--godot", ex.godot, "Godot 4 LightmapGIData resource OUT.tres; OUT.tscn (a LightmapGI node using it) beside it");
    export_cmd->add_option("--unity", ex.unity, "Unity light probes OUT.json (probeplace/unity-probes@1; integrations/unity reads it)");
    export_cmd->add_option("--cover", ex.cover, "points the Godot bounds must hold: probeplace/points@1, or a probe set's EPs (e.g. dense.vdb)");
    export_cmd->add_option("--memory-limit", o.memory_limit_gb, "GB the .vdb decoder may take")->capture_default_str()->check(number_in(0, kHuge, true));

    auto* synth_cmd = app.add_subcommand("synth", "write a dense probe set of the analytic synthetic room");
    synth_cmd->add_option("-o,--output", o.output, "output probe set")->required();
    synth_cmd->add_option("--grid", o.grid, "probe grid NX,NY,NZ")->capture_default_str();
    synth_cmd->add_option("--points", o.point_count, "number of EPs")->capture_default_str()->check(integer_in(0, kMaxSynthPoints));
    synth_cmd->add_option("--encoding", o.encoding, "sh2, sh3 or ambient_cube")->capture_default_str();
    synth_cmd->add_option("--seed", o.seed, "EP seed")->capture_default_str();

    // The options of the Setup stage (scene, placement, EPs, bake), shared by run and bake.
    const auto setup_options = [&](CLI::App* c, RunOptions& r) {
        c->add_option("scene", r.scene_file, "scene description (probeplace/scene@1 JSON), or a mesh or glTF file (.obj .ply .off .stl .om .gltf .glb)");
        c->add_option("--builtin", r.builtin, "a built-in scene: cornell-box, two-rooms, courtyard");
        c->add_option("--out", r.out, "output folder")->required();
        c->add_option("--placement", r.placement, "dense placement: grid, jittered, poisson or user")->capture_default_str();
        c->add_option("--positions", r.positions_file, "user placement: positions file (JSON or x y z lines)");
        c->add_option("--spacing", r.spacing, "probe spacing (Poisson: minimum distance); default: ~1000 probes")->check(number_in(0, kHuge, true));
        c->add_option("--surface-distance", r.surface_distance, "minimum probe distance to surfaces; default spacing/4")->check(number_in(0, kHuge, true));
        c->add_flag("--offset-probes", r.offset_probes, "move probes that are too close to surfaces instead of dropping them");
        c->add_option("--surface-layer", r.surface_layer,
                        "auto, on or off: add probes at the surface distance in front of every surface, on both faces of "
                        "thin walls, so that interpolation leaks no light through them (auto: on unless --placement user)")
            ->capture_default_str();
        c->add_option("--visibility", r.visibility,
                        "on or off: bake each probe's visibility (octahedral depth moments, probes@1 \"visibility\") and "
                        "weight the interpolation by it, in the simplifier and the outputs (Delaunay only)")
            ->capture_default_str();
        c->add_flag("--virtual-offset", r.virtual_offset, "move probes found inside geometry out through the back faces");
        c->add_option("--ep-source", r.ep_source, "where EPs go: free or walkable")->capture_default_str();
        c->add_option("--walkable-band", r.walkable_band, "LO,HI above floors for --ep-source walkable");
        const CLI::Validator ep_count = integer_in(1, kMaxCount);
        c->add_option("--eps", r.eps, "training EPs: auto (from the dense set's stars) or a fixed count")
            ->capture_default_str()
            ->check(CLI::Validator(
                [ep_count](std::string& text) -> std::string { return text == "auto" ? std::string() : ep_count(text); },
                "auto or INT in [1, " + std::to_string(kMaxCount) + "]"));
        c->add_option("--eps-per-probe", r.eps_per_probe, "--eps auto: EPs per dense probe whose star meets the EP volume")
            ->capture_default_str()->check(number_in(0, 1000, true));
        c->add_option("--validation-eps", r.validation_eps, "validation EPs (measured, never optimised)")->capture_default_str()->check(integer_in(1, kMaxCount));
        c->add_option("--encoding", r.encoding, "sh2, sh3 or ambient_cube")->capture_default_str();
        c->add_option("--connectivity", r.connectivity, "delaunay or knn:K (K in 1..8)")->capture_default_str();
        c->add_option("--reference", r.reference, "dense or ground-truth")->capture_default_str();
        c->add_option("--bake-quality", r.quality, "draft (4096 paths), default (the scene's, 32768), high (131072)")->capture_default_str();
        c->add_option("--samples", r.samples, "paths per probe (overrides --bake-quality)")->check(integer_in(1, 1 << 30));
        c->add_option("--bounces", r.bounces, "bounces (overrides the scene's)")->check(integer_in(0, 64));
        c->add_option("--noise-target", r.noise_target_percent,
                        "adaptive sampling: each probe traces batches (the samples over the scene's batch count) until its relative "
                        "noise is at most this percent (at least that many batches, at most --max-samples paths)")
            ->check(number_in(0, 100, true));
        c->add_option("--max-samples", r.max_samples, "with --noise-target: the most paths per probe (default 8 x the samples)")
            ->check(integer_in(1, 1 << 30));
        c->add_option("--seed", r.seed, "seed of placement, EPs and bake")->capture_default_str();
        c->add_option("--threads", r.threads, "threads (0: all cores)")->capture_default_str()->check(integer_in(0, kMaxThreads));
        c->add_option("--memory-limit", r.memory_limit_gb, "GB of memory one stage may take (estimated before work)")
            ->capture_default_str()->check(number_in(0, kHuge, true));
        c->add_option("--time-limit", r.time_limit_hours, "hours one stage may take (a lower bound, estimated before work)")
            ->capture_default_str()->check(number_in(0, kHuge, true));
    };
    RunOptions r;
    auto* run_cmd = app.add_subcommand("run", "the whole method: place, bake, scatter EPs, simplify, export to a folder");
    setup_options(run_cmd, r);
    run_cmd->add_option("--gate-margin", r.gate_margin, "validation gate: allowed excess of the validation error over --tolerance, in points")
        ->capture_default_str()->check(number_in(0, kHuge));
    run_cmd->add_option("--gate-rounds", r.gate_rounds, "validation gate: most rounds of added EPs (0: measure only)")
        ->capture_default_str()->check(integer_in(0, 100));
    run_cmd->add_option("--criterion", r.criterion, "luminance or chrominance")->capture_default_str();
    run_cmd->add_option("--metric", r.metric, "l1 (the paper's) or l2 (root-mean-square relative error)")->capture_default_str();
    run_cmd->add_flag("--refit", r.refit, "least-squares refit of the kept coefficients; with a tolerance, the smallest count whose refit error holds it");
    run_cmd->add_option("--swaps", r.swaps, "with --refit: trial swaps of a kept probe for a removed neighbour (0: none)")->check(integer_in(0, 100000000));
    auto* run_count = run_cmd->add_option("--target-count", r.target_count, "stop when this many probes remain")->check(integer_in(1, kMaxCount));
    run_cmd->add_option("--target-fraction", r.target_fraction, "stop at this fraction of the dense set")->excludes(run_count)->check(number_in(0, 1, true));
    run_cmd->add_option("--tolerance", r.tolerance, "maximum error in percent (negative: none)")->capture_default_str()->check(number_in(-kHuge, kHuge));
    run_cmd->add_option("--export", r.export_engines, "engine files in the folder: godot (probes.tres, probes.tscn), unity (unity-probes.json), or godot,unity");
    run_cmd->add_option("--draft-samples", r.draft_samples,
                        "two-stage baking: the dense set at this many paths per probe for the selection, then the kept probes "
                        "again at the final quality (--samples, --bake-quality, --noise-target)")
        ->check(integer_in(1, 1 << 30));
    run_cmd->add_option("--dense", r.dense, "continue from a bake's dense.vdb (probeplace bake or merge, or an earlier run) instead of baking; "
                        "the scene and setup options must be the bake's");

    RunOptions b;
    std::string shard;
    auto* bake_cmd = app.add_subcommand("bake", "the Setup stage alone: place, bake and scatter EPs into DIR/dense.vdb, or one shard of it");
    setup_options(bake_cmd, b);
    bake_cmd->add_option("--shard", shard, "bake only shard K of N (K from 0) into DIR/shard-K-of-N.vdb; probeplace merge joins them");

    ViewOptions vo;
    auto* view_cmd = app.add_subcommand("view", "write the 3D viewer page (DIR/viewer.html) for the output folder of probeplace run");
    view_cmd->add_option("dir", vo.dir, "the output folder of probeplace run")->required();
    view_cmd->add_option("--out", vo.out, "the page to write (default DIR/viewer.html)");
    view_cmd->add_option("--max-triangles", vo.max_triangles, "triangles of the scene shown (meshoptimizer simplifies past this)")
        ->capture_default_str()->check(integer_in(1, 100000000));
    view_cmd->add_option("--max-eps", vo.max_eps, "EPs shown (an even subsample past this)")->capture_default_str()->check(integer_in(1, 10000000));
    view_cmd->add_option("--memory-limit", vo.memory_limit_gb, "GB the .vdb and scene decoders may take")
        ->capture_default_str()->check(number_in(0, kHuge, true));

    MergeOptions mo;
    auto* merge_cmd = app.add_subcommand("merge", "join the shards of one bake into dense.vdb, identical to an unsharded bake");
    merge_cmd->add_option("shards", mo.shards, "the shard files (probeplace bake --shard K/N), all N of them")->required();
    merge_cmd->add_option("-o,--out", mo.out, "the dense.vdb to write")->required();
    merge_cmd->add_option("--scene", mo.scene, "the scene file, if it moved since the bake (its content must be the same)");
    merge_cmd->add_option("--threads", mo.threads, "threads for the EPs (0: all cores)")->capture_default_str()->check(integer_in(0, kMaxThreads));
    merge_cmd->add_option("--memory-limit", mo.memory_limit_gb, "GB of memory one stage may take (estimated before work)")
        ->capture_default_str()->check(number_in(0, kHuge, true));

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        // --help prints and exits 0; every other parse error is a usage error: exit 2.
        const int code = app.exit(e);
        return code == 0 ? 0 : 2;
    }
    try {
        if (run_cmd->parsed()) return run_pipeline(r);
        if (bake_cmd->parsed()) return bake_command(b, shard);
        if (merge_cmd->parsed()) return merge_command(mo);
        if (view_cmd->parsed()) return view_command(vo);
        if (synth_cmd->parsed()) return synth(o);
        if (export_cmd->parsed()) return export_probes(o, ex);
        if (simplify_cmd->parsed()) {
            if (o.strategy == "exhaustive")
                refuse_unused("with --strategy exhaustive", {mode, threads}, "it has no queue and runs on one thread");
            refuse_with_weights(simplify_cmd);
            return run_on_probes("simplify", o);
        }
        if (evaluate_cmd->parsed()) {
            refuse_unused("on evaluate", evaluate_unused, "it writes radiance and irradiance, unweighted (see --directions)");
            return run_on_probes("evaluate", o);
        }
        refuse_with_weights(error_cmd);
        return run_on_probes("error", o);
    } catch (const pp::Error& e) {
        std::fprintf(stderr, "probeplace: error: %s\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "probeplace: internal error: %s\n", e.what());
        return 3;
    }
}
