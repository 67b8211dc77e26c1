// Pieces shared by the probeplace tool's commands (main.cpp) and its pipeline (run.cpp).
#pragma once

#include <probeplace/core.hpp>
#include <probeplace/io/engine_export.hpp>
#include <probeplace/io/probe_set.hpp>
#include <probeplace/knn.hpp>
#include <probeplace/refit.hpp>
#include <probeplace/scene/scene.hpp>
#include <probeplace/simplify_probe_set.hpp>
#include <probeplace/vdb.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>
#include <unistd.h>

namespace pp = probeplace;
using nlohmann::json;

namespace probeplace_cli {

struct Options {
    std::string input, output, report, validation, points, reference;
    std::string criterion = "luminance", weights, quantity = "irradiance", directions = "32";
    std::string metric = "l1";  // l1 (the paper's) | l2
    bool refit = false;         // least-squares refit and refit-aware stopping (refit.hpp)
    std::size_t swaps = 0;      // --refit: the swap refinement's trial budget (0: none)
    std::size_t target_count = 0;
    double target_fraction = 0.0, tolerance = 3.0;
    std::string connectivity = "delaunay", strategy = "queue", mode = "eager";
    unsigned threads = 0;  // simplify: 0 = all cores (the result is the same for any count)
    double memory_limit_gb = 4.0;  // the resource guard and the decoders' limit (core/budget.hpp)
    // synth
    std::string grid = "8,4,8", encoding = "sh3";
    std::size_t point_count = 512;
    std::uint64_t seed = 1;
};

/// The most worker threads any command starts: far past any useful count, and well before a
/// thread count that exhausts the process's memory for stacks.
constexpr long long kMaxThreads = 256;
/// The most EPs `synth` writes (its JSON holds about 60 bytes per point).
constexpr long long kMaxSynthPoints = 10'000'000;

/// A --threads value: 0 means every core (results are the same for any count).
inline unsigned thread_count(unsigned requested) {
    return std::max(1u, requested ? requested : std::thread::hardware_concurrency());
}

/// Engines named by --export (a comma-separated list of godot and unity; "" for none).
struct EngineChoice {
    bool godot = false, unity = false;
    static EngineChoice parse(const std::string& list, const std::string& option) {
        EngineChoice c;
        std::size_t start = 0;
        while (!list.empty() && start <= list.size()) {
            const std::size_t comma = std::min(list.find(',', start), list.size());
            const std::string name = list.substr(start, comma - start);
            if (name == "godot") c.godot = true;
            else if (name == "unity") c.unity = true;
            else throw pp::InputError(option + ": unknown engine \"" + name + "\" (godot or unity)");
            start = comma + 1;
        }
        return c;
    }
};

/// The Godot files' second name: OUT.tres -> OUT.tscn (the scene beside its resource).
inline std::string godot_scene_path(const std::string& resource) {
    const std::size_t slash = resource.find_last_of('/');
    const std::size_t dot = resource.find_last_of('.');
    const bool has_extension = dot != std::string::npos && (slash == std::string::npos || dot > slash);
    return (has_extension ? resource.substr(0, dot) : resource) + ".tscn";
}

/// Stages the engine files of set `s` (from `source`) into `files`: Godot's .tres and .tscn,
/// Unity's JSON. `cover`: points the Godot bounds must hold. Returns a line for the summary.
inline std::string stage_engine_files(pp::OutputFiles& files, const pp::ProbeSet& s, const std::string& source,
                                      const std::string& godot_path, const std::string& unity_path,
                                      const std::vector<glm::vec3>& cover) {
    std::string said;
    if (!s.visibility.empty() && (!godot_path.empty() || !unity_path.empty()))
        std::fprintf(stderr, "probeplace: warning: %s holds visibility data; engines interpolate without it "
                             "(plain barycentric weights), so light may leak where the set relied on it\n", source.c_str());
    if (!godot_path.empty()) {
        pp::engines::godot::ExportOptions g;
        g.cover = cover;
        const auto data = pp::engines::godot::make_capture_data(s, source, g);
        const std::string scene = godot_scene_path(godot_path);
        const std::size_t slash = godot_path.find_last_of('/');
        files.stage(godot_path, pp::engines::godot::resource_text(data));
        files.stage(scene, pp::engines::godot::scene_text(slash == std::string::npos ? godot_path : godot_path.substr(slash + 1)));
        said += "godot             " + godot_path + " and " + scene + ": " + std::to_string(data.points.size()) +
                " probes (" + std::to_string(data.added_probes) + " ghosts outside the hull, carrying its values out), " +
                std::to_string(data.tetrahedra.size()) + " tetrahedra, BSP of " + std::to_string(data.stats.nodes) +
                " nodes (depth " + std::to_string(data.stats.depth) +
                (data.stats.forced_splits ? ", " + std::to_string(data.stats.forced_splits) + " splits of overlapping tetrahedra" : "") + ")\n";
    }
    if (!unity_path.empty()) {
        files.stage(unity_path, pp::engines::unity::probes_text(s, source));
        said += "unity             " + unity_path + ": " + std::to_string(s.positions.size()) +
                " probes, mirrored in x (integrations/unity)\n";
    }
    return said;
}

inline bool is_vdb(const std::string& path) {
    return path.size() >= 4 && path.compare(path.size() - 4, 4, ".vdb") == 0;
}
/// The resource guard's budget from --memory-limit GB and --time-limit HOURS.
inline pp::ResourceBudget budget_of(double memory_gb, double hours) {
    pp::ResourceBudget b;
    b.memory_bytes = memory_gb * 1e9;
    b.seconds = hours * 3600.0;
    return b;
}
/// The decoders' limit (io/sandbox.hpp): the same memory budget.
inline pp::DecodeLimits decode_limits(double memory_gb) {
    pp::DecodeLimits d;
    d.memory_bytes = static_cast<std::uint64_t>(memory_gb * 1e9);
    return d;
}
/// Probe sets are JSON (text) or .vdb (binary), by extension.
inline pp::ProbeSet read_probes(const std::string& path, const pp::DecodeLimits& limits = {}) {
    return is_vdb(path) ? pp::read_probe_set_vdb(path, limits) : pp::read_probe_set(path);
}

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

inline std::size_t peak_memory_bytes() {
    std::ifstream status("/proc/self/status");
    std::string line;
    while (std::getline(status, line))
        if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) * 1024;
    return 0;
}

/// `count` comma-separated finite numbers, nothing else ("1,2,3"); errors name `option`.
inline std::vector<double> comma_numbers(const std::string& text, std::size_t count, const std::string& option,
                                         const char* form) {
    std::vector<double> out;
    const char* c = text.c_str();
    while (true) {
        char* end = nullptr;
        const double v = std::strtod(c, &end);
        if (end == c || !std::isfinite(v)) break;
        out.push_back(v);
        c = end;
        if (*c != ',') break;
        ++c;
    }
    if (*c != '\0' || out.size() != count)
        throw pp::InputError(option + ": expected " + form + " (" + std::to_string(count) +
                             " finite numbers separated by commas), got \"" + text + "\"");
    return out;
}

inline pp::MetricSettings metric_settings(const Options& o) {
    pp::MetricSettings m;
    if (!o.weights.empty()) {
        const std::vector<double> w = comma_numbers(o.weights, 3, "--weights", "wY,wCo,wCg");
        if (!(w[0] >= 0 && w[1] >= 0 && w[2] >= 0 && w[0] + w[1] + w[2] > 0))
            throw pp::InputError("--weights: expected weights >= 0 with a positive sum, got \"" + o.weights + "\"");
        m.weights = {w[0], w[1], w[2]};
    } else if (o.criterion == "luminance") {
        m.weights = pp::MetricWeights::luminance_preset();
    } else if (o.criterion == "chrominance") {
        m.weights = pp::MetricWeights::chrominance_preset();
    } else {
        throw pp::InputError("--criterion: expected luminance or chrominance, got \"" + o.criterion + "\"");
    }
    if (o.quantity == "irradiance") m.quantity = pp::Quantity::irradiance;
    else if (o.quantity == "radiance") m.quantity = pp::Quantity::radiance;
    else throw pp::InputError("--quantity: expected irradiance or radiance, got \"" + o.quantity + "\"");
    if (o.directions == "average") {
        m.directions = 0;
    } else {
        char* end = nullptr;
        const long d = std::strtol(o.directions.c_str(), &end, 10);
        if (*end != '\0' || d < 1 || d > pp::MetricSettings::kMaxDirections)
            throw pp::InputError("--directions: expected 1..1024 or average, got \"" + o.directions + "\"");
        m.directions = static_cast<int>(d);
    }
    return m;
}

template <class E>
std::vector<typename E::Coefficients> unflatten(const std::vector<float>& flat) { return pp::coefficient_rows<E>(flat); }
template <class E>
json coefficients_json(const typename E::Coefficients& c) {
    json row = json::array();
    for (int k = 0; k < E::kCount; ++k) { row.push_back(double(c[k].x)); row.push_back(double(c[k].y)); row.push_back(double(c[k].z)); }
    return row;
}

/// k of a "knn:K" connectivity option, 0 for "delaunay"; `option` names the option in the error.
inline int neighbours_of(const std::string& connectivity, const char* option = "--connectivity") {
    return pp::ConnectivityChoice::parse(connectivity, option).neighbours;
}

template <class C>
using Builder = pp::ConnectivityBuilder<C>;

/// The report@1 fields every command that simplifies writes (probeplace simplify, run):
/// counts, the errors, the removal record and the metric's and queue's settings; the caller
/// adds its own input, settings and timings.
inline json simplification_report(const pp::SimplifyResult& r, const pp::SimplifyRequest& q, std::size_t input_probes,
                                  std::size_t evaluation_points, std::size_t validation_points) {
    json report;
    report["format"] = "probeplace/report@1";
    report["input_probes"] = input_probes;
    report["kept_probes"] = r.kept_ids.size();
    report["evaluation_points"] = evaluation_points;
    report["validation_points"] = validation_points;
    const pp::MetricSettings& ms = q.metric;
    report["settings"] = {{"encoding", r.kept.encoding},
                          {"weights", {ms.weights.luminance, ms.weights.co, ms.weights.cg}},
                          {"quantity", ms.quantity == pp::Quantity::radiance ? "radiance" : "irradiance"},
                          {"directions", ms.directions}, {"epsilon", r.epsilon},
                          {"epsilon_fraction", ms.epsilon_fraction},
                          {"target_count", q.settings.target_count}, {"target_fraction", q.settings.target_fraction},
                          {"tolerance_percent", q.settings.tolerance_percent}, {"connectivity", q.connectivity.name()},
                          {"strategy", q.strategy == pp::Strategy::exhaustive ? "exhaustive" : "queue"},
                          {"mode", q.settings.mode == pp::QueueMode::lazy ? "lazy" : "eager"},
                          {"threads", r.threads}, {"reference", r.reference_given ? "given" : "dense"},
                          {"metric", pp::to_string(q.norm)}};
    report["initial_error_percent"] = r.record.initial_error;
    report["error_percent"] = r.error_percent;
    report["validation_error_percent"] = r.validation_error_percent ? json(*r.validation_error_percent) : json(nullptr);
    report["removal_order"] = r.record.order;
    report["error_after_removal"] = r.record.error_after;
    report["stop_reason"] = pp::to_string(r.record.stop);
    report["cost_evaluations"] = r.record.cost_evaluations;
    return report;
}

/// report@1 "refit" (docs/formats.md): the greedy and refit counts and the errors around the refit.
inline json refit_report(const pp::RefitReport& f) {
    const auto optional = [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); };
    return {{"greedy_count", f.greedy_count},
            {"refit_count", f.refit_count},
            {"regulariser", f.regulariser},
            {"reweighted", f.reweighted},
            {"training_error_percent", {{"greedy", f.training_greedy}, {"before", f.training_before}, {"after", f.training_after}}},
            {"validation_error_percent",
             {{"greedy", optional(f.validation_greedy)}, {"before", optional(f.validation_before)}, {"after", optional(f.validation_after)}}},
            {"untouched_probes", f.untouched},
            {"clamped_probes", f.clamped},
            {"fallback_probes", f.fallback},
            {"fallback_reason", f.fallback_reason},
            {"solves", f.refits},
            {"seconds", f.seconds},
            {"swaps", {{"trials", f.swaps.trials}, {"accepted", f.swaps.accepted},
                       {"training_error_percent", {{"before", f.swaps.error_before}, {"after", f.swaps.error_after}}},
                       {"seconds", f.swaps.seconds}, {"pairs", f.swaps.swaps}}}};
}

class Progress {
public:
    explicit Progress(bool enabled) : enabled_(enabled && ::isatty(2)) {}
    bool operator()(std::size_t removed, std::size_t left, double error) {
        if (!enabled_) return true;
        const auto now = std::chrono::steady_clock::now();
        if (now - last_ < std::chrono::milliseconds(100)) return true;
        last_ = now;
        std::fprintf(stderr, "\rsimplify: %zu removed, %zu left, error %.3f%%   ", removed, left, error);
        return true;
    }
    void done() { if (enabled_) std::fprintf(stderr, "\n"); }
private:
    bool enabled_;
    std::chrono::steady_clock::time_point last_{};
};


/// Options of `probeplace run` (run.cpp): scene -> dense placement -> bake -> EPs -> simplify -> export.
struct RunOptions {
    std::string scene_file, builtin, out;
    std::string placement = "grid";     // grid | jittered | poisson | user
    std::string positions_file;         // user placement: probe set / points JSON or "x y z" lines
    double spacing = 0.0;               // 0: about 1000 probes in the probe volumes
    double surface_distance = 0.0;      // 0: a quarter of the spacing
    bool offset_probes = false;         // move probes that are too close instead of dropping them
    std::string surface_layer = "auto"; // auto (on unless --placement user) | on | off: probes in front of every surface
    std::string visibility = "off";     // on | off: bake visibility and weight interpolation by it (Delaunay only)
    bool virtual_offset = false;        // move probes found inside geometry (bake validity)
    std::string ep_source = "free";     // free | walkable
    std::string walkable_band;          // "lo,hi" above floors; default 0.1 and 0.6 of the volume height
    std::string eps = "auto";           // auto (from the dense set) or a fixed count
    double eps_per_probe = 4.0;         // auto: EPs per dense probe whose star meets the occupancy
    std::size_t validation_eps = 2000;
    double gate_margin = 0.25;          // the validation gate: tolerance + this, in points
    int gate_rounds = 4;                // rounds of added EPs (0: measure only)
    std::string encoding = "sh3", connectivity = "delaunay", criterion = "luminance";
    std::string metric = "l1";          // l1 (the paper's) | l2
    bool refit = false;                 // least-squares refit and refit-aware stopping
    std::size_t swaps = 0;              // --refit: the swap refinement's trial budget (0: none)
    std::size_t target_count = 0;
    double target_fraction = 0.0, tolerance = 3.0;
    std::string reference = "dense";    // dense | ground-truth
    std::string quality = "default";    // draft | default | high
    int samples = 0, bounces = -1;      // overrides of the scene's bake settings
    double noise_target_percent = 0.0;  // adaptive sampling: per-probe relative noise target in percent (0: off)
    int max_samples = 0;                // adaptive: most paths per probe (0: 8 x samples)
    std::uint64_t seed = 1;
    unsigned threads = 0;               // 0: all cores
    double memory_limit_gb = 4.0, time_limit_hours = 24.0;  // the resource guard (core/budget.hpp)
    std::string export_engines;         // "godot", "unity" or "godot,unity": engine files in the folder
    std::string dense;                  // run --dense: a bake's dense.vdb instead of baking
    int draft_samples = 0;              // two-stage baking: the dense set at this many paths (0: one stage)
};
int run_pipeline(const RunOptions& options);
/// probeplace bake: the Setup stage alone (or shard `shard` of it, "K/N"), into o.out.
int bake_command(const RunOptions& options, const std::string& shard);
/// probeplace merge: shards of one bake joined into one dense.vdb.
struct MergeOptions {
    std::vector<std::string> shards;
    std::string out, scene;
    unsigned threads = 0;
    double memory_limit_gb = 4.0;
};
int merge_command(const MergeOptions& options);
/// probeplace view: the 3D viewer page for an output folder.
struct ViewOptions {
    std::string dir, out;
    std::size_t max_triangles = 200000, max_eps = 20000;
    double memory_limit_gb = 4.0;
};
int view_command(const ViewOptions& options);
/// What the viewer page shows (view.cpp; `run` fills it from memory, `view` from the files).
struct ViewerInput {
    const pp::Scene* scene = nullptr;
    const pp::ProbeSet* dense = nullptr;
    const pp::ProbeSet* kept = nullptr;  ///< with source_indices into the dense set and tetrahedra
    std::string kept_source = "the kept set";
    const pp::RemovalRecord* record = nullptr;
    pp::MetricSettings metric;
    std::string criterion, reference, connectivity = "delaunay";
    double tolerance = -1.0, lattice = 0.0;
    std::size_t max_triangles = 200000, max_eps = 20000;
};
std::string viewer_page_for(const ViewerInput& input);

}  // namespace probeplace_cli
