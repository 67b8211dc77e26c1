// The Setup stage of `probeplace run` as reusable steps (run.cpp and the quality benchmarks):
// scene, dense placement and culling, EP scatter outside geometry, bake and ground truth.
#pragma once

#include "common.hpp"

#include <probeplace/bake.hpp>
#include <probeplace/io/positions.hpp>
#include <probeplace/scene.hpp>
#include <probeplace/vdb/placement.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <probeplace/ep_coverage.hpp>
#include <sys/stat.h>

namespace probeplace_cli {

/// Stage lines, and a progress bar with rate and ETA when stderr is a terminal.
class StageReporter {
public:
    explicit StageReporter(std::string command = "run") : tty_(::isatty(2)), command_(std::move(command)) {}
    void begin(const std::string& name) {
        name_ = name;
        start_ = std::chrono::steady_clock::now();
        last_ = {};
        std::fprintf(stderr, "probeplace %s: %s...\n", command_.c_str(), name.c_str());
    }
    /// Always true: SIGINT and SIGTERM end the process (see install_output_signal_handlers).
    bool progress(std::size_t done, std::size_t total) {
        if (!tty_ || total == 0) return true;
        const auto now = std::chrono::steady_clock::now();
        if (done < total && now - last_ < std::chrono::milliseconds(200)) return true;
        last_ = now;
        const double elapsed = seconds_since(start_), rate = done / std::max(elapsed, 1e-9);
        const int width = 30, filled = static_cast<int>(width * done / total);
        std::fprintf(stderr, "\r  %-10s [%s%s] %5.1f%% %8.1f/s ETA %5.0fs ", name_.c_str(), std::string(filled, '#').c_str(),
                     std::string(width - filled, ' ').c_str(), 100.0 * done / total, rate,
                     done ? (total - done) / std::max(rate, 1e-9) : 0.0);
        if (done == total) std::fprintf(stderr, "\n");
        return true;
    }
    double end() {
        const double s = seconds_since(start_);
        timings[name_] = s;
        return s;
    }
    json timings = json::object();

private:
    bool tty_;
    std::string command_, name_;
    std::chrono::steady_clock::time_point start_, last_{};
};

/// --connectivity, with --visibility: visibility weighting needs the Delaunay connectivity.
inline pp::ConnectivityChoice connectivity_choice(const RunOptions& o) {
    pp::ConnectivityChoice c = pp::ConnectivityChoice::parse(o.connectivity, "--connectivity");
    if (o.visibility != "on" && o.visibility != "off")
        throw pp::InputError("--visibility: unknown value \"" + o.visibility + "\" (expected on or off)");
    c.visibility = o.visibility == "on";
    if (c.visibility && c.neighbours != 0)
        throw pp::InputError("--visibility on needs --connectivity delaunay (the weighting reweights a tetrahedron's four "
                             "probes), got --connectivity " + o.connectivity);
    return c;
}

inline pp::MetricSettings run_metric(const RunOptions& o) {
    Options m;
    m.criterion = o.criterion;
    return metric_settings(m);
}

/// The box around every volume (volumes is not empty).
inline pp::Box volumes_bounds(const std::vector<pp::PlacementBox>& volumes) {
    pp::Box b{volumes[0].min, volumes[0].max};
    for (const auto& v : volumes) b = pp::Box{glm::min(b.min, v.min), glm::max(b.max, v.max)};
    return b;
}

inline double box_volume(const std::vector<pp::PlacementBox>& v) {
    double sum = 0.0;
    for (const auto& b : v) sum += double(b.max.x - b.min.x) * (b.max.y - b.min.y) * (b.max.z - b.min.z);
    return sum;
}

/// The scene as Embree sees it, and the path tracer over it: built once per run, for the EPs'
/// validity tests and the bakes. Owns its copy of the scene (the tracer points into it).
struct Tracing {
    explicit Tracing(const pp::Scene& s) : scene(s), embree(device, scene), tracer(scene, embree) {}
    pp::Scene scene;
    pp::EmbreeDevice device;
    pp::EmbreeScene embree;
    pp::PathTracer tracer;
};

/// Everything the templated part needs and returns.
struct Setup {
    pp::Scene scene;
    std::string source;  // the scene file, or "--builtin NAME": what messages name
    std::vector<pp::PlacementBox> volumes;
    double spacing = 0.0, surface_distance = 0.0;
    std::vector<glm::vec3> placed;           // dense positions after culling, before the bake
    pp::ProbeSet dense;                      // baked, invalid probes dropped; EPs; reference when ground truth
    std::vector<glm::vec3> validation;       // validation EPs
    std::vector<float> validation_truth;     // ground truth at the validation EPs
    openvdb::MaskGrid::Ptr occupancy;        // where EPs go
    std::vector<glm::vec3> samples;          // stratified occupancy samples: stars, and the gate's EPs
    json evaluation = json::object();        // how the training EPs were placed (report.json)
    std::shared_ptr<Tracing> tracing;
    std::size_t dropped_eps = 0;             // EPs the validity test found inside geometry
    json placement = json::object(), bake = json::object();
    std::vector<std::string> warnings;
};


/// The scene's bake settings with the run's overrides (--bake-quality, --samples, --bounces).
inline pp::BakeSettings bake_settings(const RunOptions& o, const pp::Scene& scene) {
    pp::BakeSettings settings = scene.bake;
    settings.samples = o.samples > 0 ? o.samples : o.quality == "draft" ? 4096 : o.quality == "high" ? 131072 : settings.samples;
    if (o.bounces >= 0) settings.bounces = o.bounces;
    settings.seed = o.seed;
    settings.virtual_offset = o.virtual_offset;
    settings.noise_target = o.noise_target_percent / 100.0;
    settings.max_samples = o.max_samples;
    return settings;
}

/// The dense probes' bake settings: the run's, or with --draft-samples (two-stage baking) that
/// many paths, fixed, for the selection (the kept probes and the ground truth take the run's).
inline pp::BakeSettings probe_bake_settings(const RunOptions& o, const pp::Scene& scene) {
    pp::BakeSettings settings = bake_settings(o, scene);
    if (o.draft_samples > 0) {
        settings.samples = o.draft_samples;
        settings.noise_target = 0.0;
        settings.max_samples = 0;
    }
    return settings;
}

inline std::string number_text(double v) {
    char text[32];
    std::snprintf(text, sizeof text, "%.4g", v);
    return text;
}

/// --walkable-band as LO,HI with 0 <= LO < HI.
inline std::vector<double> walkable_band(const RunOptions& o) {
    const std::vector<double> band = comma_numbers(o.walkable_band, 2, "--walkable-band", "LO,HI");
    if (!(band[0] >= 0 && band[1] > band[0]))
        throw pp::InputError("--walkable-band: expected 0 <= LO < HI, got \"" + o.walkable_band + "\"");
    return band;
}

inline std::string box_text(const pp::Box& b) {
    char text[160];
    std::snprintf(text, sizeof text, "%g,%g,%g .. %g,%g,%g", b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z);
    return text;
}

/// The flags of `points` that lie outside geometry (the bake's back-face validity test, as for
/// probes): the unsigned distance field cannot tell the inside of a closed object from free space.
inline std::vector<std::uint8_t> outside_geometry(const Setup& s, const std::vector<glm::vec3>& points, std::uint64_t seed,
                                                  unsigned threads) {
    const auto validity = pp::point_validity(s.tracing->tracer, points, 64, seed, threads);
    std::vector<std::uint8_t> ok(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) ok[i] = validity[i] <= s.scene.bake.validity_threshold;
    return ok;
}

/// `count` points over the EP occupancy and outside geometry: scattered (stratified, or uniform),
/// those inside geometry dropped (counted in s.dropped_eps) and topped up from new seeds.
inline std::vector<glm::vec3> scatter_outside_geometry(Setup& s, std::size_t count, std::uint64_t seed, unsigned threads,
                                                       bool stratified) {
    std::vector<glm::vec3> out;
    for (int round = 0; round < 8 && out.size() < count; ++round) {
        const std::uint64_t round_seed = seed + 0x51ED2701ull * round;
        const auto candidates = stratified ? pp::scatter_stratified(*s.occupancy, count - out.size(), round_seed)
                                           : pp::scatter_points(*s.occupancy, count - out.size(), round_seed);
        const auto ok = outside_geometry(s, candidates, seed, threads);
        for (std::size_t i = 0; i < candidates.size(); ++i) {
            if (ok[i]) out.push_back(candidates[i]);
            else ++s.dropped_eps;
        }
        if (candidates.empty()) break;
    }
    return out;
}

/// --eps: 0 for auto (EPs from the dense set), else the fixed count.
inline std::size_t fixed_eps(const RunOptions& o) {
    if (o.eps == "auto") return 0;
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(o.eps.c_str(), &end, 10);
    if (o.eps.empty() || *end != '\0' || errno == ERANGE || v < 1 || v > 4'000'000'000LL)
        throw pp::InputError("--eps: expected auto or an integer in [1, 4000000000], got \"" + o.eps + "\"");
    return static_cast<std::size_t>(v);
}

/// The most EPs that half the memory budget holds in the simplifier beside `probes` probes.
inline std::size_t ep_memory_cap(const pp::ResourceBudget& budget, double probes, double row) {
    const double left = 0.5 * budget.memory_bytes - pp::estimate::simplify_bytes(probes, 0.0, row);
    return left > 0 ? static_cast<std::size_t>(std::min(4e9, left / pp::estimate::simplify_bytes(0.0, 1.0, row))) : 0;
}

/// --surface-layer: on and off as given; auto (the default) is on except for --placement user
/// (a user's own positions are taken as they are).
inline bool surface_layer_on(const RunOptions& o) {
    return o.surface_layer == "on" || (o.surface_layer == "auto" && o.placement != "user");
}

/// Loads the scene, places and culls the dense probes, and scatters the EPs (not yet baked).
/// `given` (may be null) replaces the scene file or built-in (benchmarks build scenes in code).
inline Setup prepare(const RunOptions& o, StageReporter& stages, const pp::Scene* given = nullptr) {
    Setup s;
    if (!given && o.builtin.empty() == o.scene_file.empty())
        throw pp::InputError("give a scene file or --builtin NAME (one of them)");
    for (const auto& [name, value] : {std::pair<const char*, const std::string*>{"--placement", &o.placement},
                                      {"--ep-source", &o.ep_source}, {"--reference", &o.reference},
                                      {"--bake-quality", &o.quality}, {"--encoding", &o.encoding},
                                      {"--surface-layer", &o.surface_layer}}) {
        static const std::map<std::string, std::vector<std::string>> allowed = {
            {"--placement", {"grid", "jittered", "poisson", "user"}}, {"--ep-source", {"free", "walkable"}},
            {"--reference", {"dense", "ground-truth"}}, {"--bake-quality", {"draft", "default", "high"}},
            {"--encoding", {"sh2", "sh3", "ambient_cube"}}, {"--surface-layer", {"auto", "on", "off"}}};
        const auto& options = allowed.at(name);
        if (std::find(options.begin(), options.end(), *value) == options.end())
            throw pp::InputError(std::string(name) + ": unknown value \"" + *value + "\"");
    }
    // Options that would change nothing are refused, not ignored.
    if (!o.positions_file.empty() && o.placement != "user")
        throw pp::InputError("--positions: has no effect with --placement " + o.placement + " (it is for --placement user)");
    if (!o.walkable_band.empty() && o.ep_source != "walkable")
        throw pp::InputError("--walkable-band: has no effect with --ep-source " + o.ep_source +
                             " (it is for --ep-source walkable)");
    if (!o.walkable_band.empty()) walkable_band(o);
    run_metric(o);  // checks --criterion early
    pp::parse_metric_norm(o.metric, "--metric");  // and --metric and --swaps, before the bake
    if (o.swaps > 0 && !o.refit) throw pp::InputError("--swaps: has no effect without --refit (the swaps are part of it)");
    connectivity_choice(o);  // and --connectivity with --visibility, before hours of baking
    // The output folder must exist (or be creatable) and be writable before hours of baking.
    ::mkdir(o.out.c_str(), 0777);
    {
        const std::string probe = o.out + "/.probeplace-write-test";
        std::ofstream test(probe);
        if (!test) throw pp::FileError(o.out + ": the output folder cannot be created or written");
        test.close();
        std::remove(probe.c_str());
    }

    stages.begin("scene");
    if (given) {
        s.scene = *given;
    } else if (!o.builtin.empty()) {
        s.scene = pp::builtin_scene(o.builtin);
    } else {
        pp::LoadedScene loaded = pp::read_scene(o.scene_file, decode_limits(o.memory_limit_gb));
        s.scene = std::move(loaded.scene);
        s.warnings = loaded.warnings;
    }
    if (s.scene.name.empty()) s.scene.name = o.scene_file;
    if (s.scene.probe_volumes.empty()) {
        pp::Box b = s.scene.bounds();
        const glm::vec3 inset = 0.02f * b.extent();
        s.scene.probe_volumes.push_back({b.min + inset, b.max - inset});
        s.warnings.push_back("no probe volume given: using the scene bounds inset by 2%");
    }
    s.volumes = pp::volumes_in_scene(s.scene.probe_volumes, s.scene.bounds(), s.warnings);
    const std::string scene_source = !o.scene_file.empty() ? o.scene_file
                                     : given                ? s.scene.name
                                                            : "--builtin " + o.builtin;
    s.source = scene_source;
    if (s.volumes.empty())
        throw pp::InputError(scene_source + ": /probe_volumes: no volume overlaps the scene's bounds (" +
                             box_text(s.scene.bounds()) + "); check the volumes and the meshes' transforms");
    for (const auto& w : s.warnings) std::fprintf(stderr, "probeplace run: warning: %s\n", w.c_str());
    stages.end();

    stages.begin("placement");
    const double volume = box_volume(s.volumes);
    if (o.spacing <= 0 && !(volume > 0))
        throw pp::InputError(scene_source + ": /probe_volumes: the probe volumes (" + box_text(volumes_bounds(s.volumes)) +
                             ") enclose no volume, so there is no default spacing; a flat scene needs probe_volumes "
                             "that reach above it, or --spacing");
    s.spacing = o.spacing > 0 ? o.spacing : std::cbrt(volume / 1000.0);
    s.surface_distance = o.surface_distance > 0 ? o.surface_distance : 0.25 * s.spacing;
    if (o.placement == "user" && o.positions_file.empty()) throw pp::InputError("--placement user needs --positions FILE");
    // The resource guard (core/budget.hpp): every stage's cost from the numbers that set it,
    // before the stage allocates anything.
    const pp::ResourceBudget budget = budget_of(o.memory_limit_gb, o.time_limit_hours);
    const double row = 3.0 * pp::coefficient_count(o.encoding);
    const std::string spacing_text = (o.spacing > 0 ? "--spacing " : "the default spacing ") + number_text(s.spacing);
    const pp::BakeSettings bake = probe_bake_settings(o, s.scene);
    const auto require_probes = [&](double n, const std::string& origin) {
        pp::require_memory(budget, "placing about " + number_text(n) + " probes (" + origin + ")",
                           pp::estimate::placement_bytes(n) + pp::estimate::simplify_bytes(n, 0.0, row));
        pp::require_time(budget,
                         "baking about " + number_text(n) + " probes (" + origin + ") at " + std::to_string(bake.samples) +
                             " samples and " + std::to_string(bake.bounces) + " bounces (--samples, --bake-quality, --bounces)",
                         pp::estimate::bake_seconds(n, bake.samples, bake.bounces, thread_count(o.threads)));
    };
    if (o.placement != "user")
        require_probes(o.placement == "poisson" ? pp::estimate::poisson_points(s.volumes, s.spacing)
                                                : pp::estimate::grid_points(s.volumes, s.spacing),
                       spacing_text);
    const std::size_t eps_given = fixed_eps(o);  // 0: auto, within half the memory budget
    {
        const double eps = double(eps_given) + double(o.validation_eps);
        pp::require_memory(budget, (eps_given ? "--eps " + o.eps + " and " : std::string()) + "--validation-eps " +
                                       std::to_string(o.validation_eps),
                           pp::estimate::simplify_bytes(0.0, eps, row));
        pp::require_time(budget, "the ground truth at --validation-eps " + std::to_string(o.validation_eps),
                         pp::estimate::bake_seconds(double(o.validation_eps), bake.samples, bake.bounces, thread_count(o.threads)));
    }
    std::vector<glm::vec3> dense = o.placement == "grid"       ? pp::place_grid(s.volumes, s.spacing)
                                   : o.placement == "jittered" ? pp::place_jittered_grid(s.volumes, s.spacing, 1.0, o.seed)
                                   : o.placement == "poisson"  ? pp::place_poisson_disk(s.volumes, s.spacing, o.seed)
                                                               : pp::read_positions(o.positions_file);
    if (o.placement == "user") require_probes(double(dense.size()), "--positions " + o.positions_file);
    pp::require_memory(budget, "simplifying about " + number_text(double(dense.size())) + " probes" +
                                   (eps_given ? " with --eps " + o.eps : std::string()),
                       pp::estimate::simplify_bytes(double(dense.size()), double(eps_given), row));

    pp::OccupancySettings occupancy;
    // The culling's field only accepts the probes far from surfaces at once (the exact query
    // decides the rest), so its voxel need not follow a tiny --surface-distance below spacing/16.
    const double voxel = std::max(std::min(s.spacing, 4.0 * s.surface_distance) / 4.0, s.spacing / 16.0);
    occupancy.voxel_size = std::max(voxel, 0.25 * s.spacing);
    occupancy.clearance = s.surface_distance;
    if (o.ep_source == "walkable") {
        occupancy.source = pp::OccupancySettings::Source::walkable;
        const double height = s.volumes[0].max.y - s.volumes[0].min.y;
        occupancy.band_min = 0.1 * height;
        occupancy.band_max = 0.6 * height;
        if (!o.walkable_band.empty()) {
            const std::vector<double> band = walkable_band(o);
            occupancy.band_min = band[0];
            occupancy.band_max = band[1];
        }
    }
    auto ep_volumes = s.scene.evaluation_volumes.empty() ? s.volumes
                                                         : pp::volumes_in_scene(s.scene.evaluation_volumes, s.scene.bounds(), s.warnings);
    pp::require_time(budget, "the EP occupancy at voxel " + number_text(occupancy.voxel_size) + " (from " + spacing_text + ")",
                     pp::estimate::box_voxels(ep_volumes, occupancy.voxel_size) / 2e8);
    // The distance field covers the probe and EP volumes (and, for walkable EPs, the columns
    // below them that reach down to floors), not every surface of the scene.
    std::vector<pp::PlacementBox> region = s.volumes;
    for (pp::PlacementBox b : ep_volumes) {
        if (o.ep_source == "walkable") b.min.y -= static_cast<float>(occupancy.band_max);
        region.push_back(b);
    }
    // The band covers the culling (the clearance and four voxel diagonals) and the EP occupancy,
    // whose voxels (at least a quarter of the spacing) must see the clearance plus their diagonal.
    const double band = std::max(s.surface_distance + 4.0 * voxel * std::sqrt(3.0),
                                 s.surface_distance + occupancy.voxel_size * std::sqrt(3.0) + voxel);
    pp::require_memory(budget,
                       "the distance field at voxel " + number_text(voxel) + " (from " + spacing_text +
                           (o.surface_distance > 0 ? " and --surface-distance " + number_text(s.surface_distance) : "") + ")",
                       pp::estimate::distance_field_bytes(pp::distance_field_voxels(s.scene, voxel, band, &region)));
    const pp::DistanceField field = pp::scene_distance_field(s.scene, voxel, band, &region);
    s.tracing = std::make_shared<Tracing>(s.scene);
    pp::CullReport culled;
    const pp::NearestSurfaceQuery exact = pp::nearest_surface_query(s.tracing->embree, s.tracing->scene);
    dense = pp::cull_probes(dense, field, s.surface_distance, o.offset_probes, culled, &s.volumes, &exact);
    // The surface layer: candidates at just past the surface distance in front of every surface,
    // culled like the grid (those in corners, inside thin geometry or behind closed walls go).
    pp::SurfaceLayerReport layer;
    std::size_t layer_inside_geometry = 0;
    // A distance past the volumes' diagonal leaves no room for the layer (and the grid's culling
    // then reports the empty set, naming --surface-distance).
    if (surface_layer_on(o) && s.surface_distance < glm::length(volumes_bounds(s.volumes).extent())) {
        const double samples = pp::surface_layer_samples(s.scene, s.spacing);
        const std::string what = "the surface layer's " + number_text(samples) + " lattice points (--surface-layer, " + spacing_text + ")";
        pp::require_time(budget, what, samples / 2e7);
        // One candidate per lattice cell and facing at most (about 64 bytes each).
        pp::require_memory(budget, what, std::min(samples, 6.0 * pp::estimate::grid_points(s.volumes, s.spacing)) * 64.0);
        const pp::Clearance clear(field, s.surface_distance, &exact);
        // At least a 64th of the spacing from the surface, whatever --surface-distance: a layer on
        // the surface itself would be two probes at one point.
        const double at = std::max(s.surface_distance, s.spacing / 64.0) * (1.0 + 1.0 / 64.0);
        // The layer keeps clear of grid probes, but not of those inside closed geometry (a grid
        // row inside a thick wall, which the bake's validity test drops): they would push the
        // layer off the wall's faces.
        std::vector<glm::vec3> outside;
        const auto ok = outside_geometry(s, dense, o.seed + 0x1A7E0000ull, o.threads);
        for (std::size_t i = 0; i < dense.size(); ++i)
            if (ok[i]) outside.push_back(dense[i]);
        const auto candidates = pp::surface_layer(s.scene, s.volumes, s.spacing, at, clear, outside, &layer);
        // Layer points behind a face, inside closed geometry, are dropped now rather than baked.
        const auto clear_of_geometry = outside_geometry(s, candidates, o.seed + 0x1A7E0001ull, o.threads);
        std::vector<glm::vec3> added;
        for (std::size_t i = 0; i < candidates.size(); ++i)
            if (clear_of_geometry[i]) added.push_back(candidates[i]);
        layer_inside_geometry = candidates.size() - added.size();
        require_probes(double(dense.size() + added.size()), spacing_text + " and --surface-layer on");
        dense.insert(dense.end(), added.begin(), added.end());
    }
    if (dense.size() < 5)
        throw pp::InputError(scene_source + ": /probe_volumes: only " + std::to_string(dense.size()) +
                             " probes are left after culling at --surface-distance " + number_text(s.surface_distance) +
                             " (at least 5 are needed); use a smaller --spacing or --surface-distance");
    s.placement = {{"strategy", o.placement}, {"spacing", s.spacing}, {"placed", culled.input}, {"kept", culled.kept},
                   {"moved", culled.moved}, {"dropped_near_surface", culled.dropped_near_surface},
                   {"surface_distance", s.surface_distance},
                   {"surface_layer", {{"enabled", surface_layer_on(o)}, {"samples", layer.samples},
                                      {"too_close_to_another_surface", layer.too_close},
                                      {"candidates", layer.candidates}, {"near_dense_dropped", layer.near_dense},
                                      {"near_layer_dropped", layer.near_layer},
                                      {"inside_geometry_dropped", layer_inside_geometry},
                                      {"added", layer.candidates - layer.near_dense - layer.near_layer - layer_inside_geometry}}}};

    s.occupancy = pp::evaluation_occupancy(s.scene, field, ep_volumes, occupancy);
    // Validation EPs: uniform over the occupancy (an unbiased estimate of the error anywhere in
    // it); the training EPs follow the bake, when the dense set's stars are known (evaluation_points).
    s.validation = scatter_outside_geometry(s, o.validation_eps, o.seed + 0x9E3779B97F4A7C15ull, o.threads, false);
    if (s.validation.empty())
        throw pp::InputError(scene_source + ": no evaluation points: the EP occupancy is empty (the probe or EP volumes lie "
                             "within --surface-distance of surfaces, or --ep-source walkable finds no floor)");
    s.placement["evaluation_voxels"] = s.occupancy->activeVoxelCount();
    stages.end();

    s.placed = dense;
    return s;
}

inline pp::BakeOptions bake_options(const RunOptions& o, StageReporter& stages) {
    pp::BakeOptions options;
    options.threads = o.threads;
    options.progress = [&stages](std::size_t d, std::size_t t) { return stages.progress(d, t); };
    return options;
}

/// Lights or emission that are finite floats can still sum past float range in a bake.
inline void check_bake_finite(const Setup& s, const std::vector<float>& values) {
    for (const float v : values)
        if (!std::isfinite(v))
            throw pp::InputError(s.source + ": the bake's light is past float range: a light's intensity or a "
                                 "material's emission is too large");
}

/// The ground truth at `points` (the bake's settings without virtual offsets: EPs are where they are).
template <class E>
std::vector<float> ground_truth_at(const RunOptions& o, const Setup& s, const std::vector<glm::vec3>& points,
                                   StageReporter& stages) {
    pp::BakeSettings settings = bake_settings(o, s.scene);
    settings.virtual_offset = false;
    settings.noise_target = 0.0;  // the reference: always the full sample count
    std::vector<float> out = pp::bake_points<E>(s.tracing->tracer, points, settings, bake_options(o, stages)).coefficients;
    check_bake_finite(s, out);
    return out;
}

/// Rays per probe for --visibility on (bake_visibility): 8 x 8 texels of about 16 rays each
/// through their lobes.
inline constexpr int kVisibilityRays = 2048;

/// The visibility's reach for --visibility on: the probe volumes' diagonal, the farthest a
/// probe's interpolation reaches.
inline double visibility_distance(const Setup& s) { return glm::length(glm::dvec3(volumes_bounds(s.volumes).extent())); }

/// The Setup stage's bake, or shard `spec` of it: the placed probes of the shard (all of them
/// with 0/1), their visibility with --visibility on (zeros for probes the validity test
/// drops), and the ground truth at the shard's validation EPs. Each point's bits depend on its
/// position alone, so the shards joined are what one process bakes (core/bake_shards.hpp).
template <class E>
pp::BakeShard bake_shard(const RunOptions& o, const Setup& s, const pp::ShardSpec& spec, StageReporter& stages) {
    pp::BakeShard shard;
    shard.shard = spec;
    shard.encoding = E::kName;
    shard.row = 3 * E::kCount;
    shard.probe_total = s.placed.size();
    shard.point_total = s.validation.size();
    shard.probe_items = spec.items(s.placed.size());
    shard.point_items = spec.items(s.validation.size());
    std::vector<glm::vec3> probes;
    for (const auto i : shard.probe_items) probes.push_back(s.placed[i]);
    for (const auto i : shard.point_items) shard.points.push_back(s.validation[i]);
    const std::string part = spec.whole() ? "" : " (shard " + spec.text() + ")";
    const pp::PathTracer& tracer = s.tracing->tracer;
    stages.begin("bake " + std::to_string(probes.size()) + " probes" + part);
    shard.probes = pp::bake_points<E>(tracer, probes, probe_bake_settings(o, s.scene), bake_options(o, stages));
    shard.seconds = stages.end();
    check_bake_finite(s, shard.probes.coefficients);
    if (o.visibility == "on") {
        std::vector<glm::vec3> valid;
        for (std::size_t j = 0; j < probes.size(); ++j)
            if (shard.probes.valid[j]) valid.push_back(shard.probes.positions[j]);
        stages.begin("visibility of " + std::to_string(valid.size()) + " probes" + part);
        const std::vector<float> v = pp::bake_visibility(tracer, valid, kVisibilityRays, visibility_distance(s), o.seed, o.threads);
        shard.visibility_seconds = stages.end();
        shard.visibility_floats = pp::kVisibilityFloats;
        shard.visibility.assign(probes.size() * pp::kVisibilityFloats, 0.0f);
        for (std::size_t j = 0, k = 0; j < probes.size(); ++j)
            if (shard.probes.valid[j]) {
                std::copy(v.begin() + k * pp::kVisibilityFloats, v.begin() + (k + 1) * pp::kVisibilityFloats,
                          shard.visibility.begin() + j * pp::kVisibilityFloats);
                ++k;
            }
    }
    stages.begin("ground truth at " + std::to_string(shard.points.size()) + " validation EPs" + part);
    shard.truth = ground_truth_at<E>(o, s, shard.points, stages);
    shard.truth_seconds = stages.end();
    return shard;
}

/// The dense set from a (joined) bake: probes the validity test found inside geometry dropped,
/// the visibility of the rest, the ground truth at the validation EPs, and the bake's report
/// block (s.bake).
template <class E>
void adopt_bake(const RunOptions& o, Setup& s, const pp::JoinedBake& joined, std::uint32_t shards) {
    const pp::BakeResult& baked = joined.probes;
    const pp::BakeSettings settings = probe_bake_settings(o, s.scene);
    s.dense = pp::ProbeSet{};
    s.dense.encoding = E::kName;
    const std::size_t row = 3 * E::kCount;
    std::size_t invalid = 0, offset = 0;
    double noise = 0.0;
    std::vector<std::uint32_t> spent = baked.samples;  // paths per probe, for the report
    std::sort(spent.begin(), spent.end());
    const auto spent_at = [&](double q) { return spent.empty() ? 0u : spent[std::min(spent.size() - 1, std::size_t(q * double(spent.size())))]; };
    double spent_mean = 0.0;
    for (const auto v : spent) spent_mean += double(v) / double(std::max<std::size_t>(1, spent.size()));
    for (std::size_t i = 0; i < baked.size(); ++i) {
        offset += baked.offset[i];
        if (!baked.valid[i]) {
            ++invalid;
            continue;
        }
        s.dense.positions.push_back(baked.positions[i]);
        s.dense.coefficients.insert(s.dense.coefficients.end(), baked.coefficients.begin() + i * row,
                                    baked.coefficients.begin() + (i + 1) * row);
        s.dense.noise.push_back(baked.noise[i]);
        if (!joined.visibility.empty())
            s.dense.visibility.insert(s.dense.visibility.end(), joined.visibility.begin() + i * pp::kVisibilityFloats,
                                      joined.visibility.begin() + (i + 1) * pp::kVisibilityFloats);
        noise += baked.noise[i];
    }
    if (s.dense.positions.size() < 5)
        throw pp::InputError(s.source + ": only " + std::to_string(s.dense.positions.size()) +
                             " valid probes are left after the bake's validity test (probes that see back faces are inside "
                             "geometry); check the probe volumes and the faces' orientation, or reduce --spacing");
    s.validation_truth = joined.truth;
    s.bake = {{"samples", settings.samples}, {"batches", settings.batches}, {"bounces", settings.bounces},
              {"seed", settings.seed}, {"indirect_only", settings.indirect_only}, {"seconds", joined.seconds},
              {"ground_truth_seconds", joined.truth_seconds}, {"rays", baked.rays},
              {"mean_noise", noise / std::max<std::size_t>(1, s.dense.positions.size())},
              {"dropped_invalid", invalid}, {"virtual_offsets", offset},
              {"validity_threshold", settings.validity_threshold},
              {"noise_target", settings.noise_target > 0.0 ? json(settings.noise_target) : json(nullptr)},
              {"max_samples", settings.noise_target > 0.0 ? json(settings.max_samples > 0 ? settings.max_samples : 8 * settings.samples) : json(nullptr)},
              {"samples_per_probe", {{"mean", spent_mean}, {"p10", spent_at(0.1)}, {"p50", spent_at(0.5)}, {"p90", spent_at(0.9)},
                                     {"max", spent.empty() ? 0u : spent.back()}}},
              {"shards", shards},
              {"visibility", o.visibility == "on" ? json{{"format", pp::kVisibilityFormat}, {"rays", kVisibilityRays},
                                                         {"max_distance", visibility_distance(s)},
                                                         {"seconds", joined.visibility_seconds}}
                                                   : json(nullptr)}};
}

/// Bakes the dense probes (dropping those the validity test finds inside geometry), their
/// visibility with --visibility on, and the ground truth at the validation EPs, in this process.
template <class E>
void bake_setup(const RunOptions& o, Setup& s, StageReporter& stages) {
    adopt_bake<E>(o, s, pp::join_shards({bake_shard<E>(o, s, pp::ShardSpec{}, stages)}), 1);
}

/// Occupancy samples (s.samples), for the EPs' star coverage and the validation gate: one per
/// voxel, or a stratified subset of 8 per dense probe (and at most a tenth of the memory budget
/// at about 100 bytes each, the connectivity's cost of a point).
inline void draw_occupancy_samples(const RunOptions& o, Setup& s) {
    const pp::ResourceBudget budget = budget_of(o.memory_limit_gb, o.time_limit_hours);
    const double voxels = double(s.occupancy->activeVoxelCount()), n = double(s.dense.positions.size());
    const std::size_t sample_count = static_cast<std::size_t>(std::min({voxels, 8.0 * n, 1e-3 * budget.memory_bytes}));
    s.samples = pp::scatter_stratified(*s.occupancy, sample_count, o.seed ^ 0x5A3B1E5D00000000ull);
}

/// The training EPs, placed after the bake over the dense set's stars (ep_coverage.hpp).
/// --eps auto: --eps-per-probe EPs per dense probe whose star meets the EP occupancy (at least
/// 1000, at most what half the memory budget holds), stratified over the occupancy, then one EP
/// in each such star that still holds none. --eps N: N stratified EPs, nothing added. The ground
/// truth there when --reference ground-truth. Fills s.dense.evaluation_points (and reference),
/// s.samples and s.evaluation.
template <class E, class C>
void place_evaluation_points(const RunOptions& o, Setup& s, StageReporter& stages) {
    stages.begin("evaluation points");
    const pp::ResourceBudget budget = budget_of(o.memory_limit_gb, o.time_limit_hours);
    const double row = 3.0 * E::kCount, n = double(s.dense.positions.size());
    draw_occupancy_samples(o, s);
    pp::StarCoverage<C> stars(s.dense.positions, s.samples, connectivity_choice(o));
    const std::size_t given = fixed_eps(o), cap = ep_memory_cap(budget, n, row);
    const std::size_t wanted = given ? given
                                     : std::max<std::size_t>(1000, static_cast<std::size_t>(std::ceil(o.eps_per_probe * double(stars.meeting()))));
    const std::size_t count = given ? given : std::min(wanted, cap);
    if (count == 0)
        throw pp::ResourceError("--eps auto: half of --memory-limit " + number_text(o.memory_limit_gb) + " GB holds no EP beside " +
                                std::to_string(s.dense.positions.size()) + " dense probes; raise --memory-limit or give --eps N");
    if (count < wanted)
        s.warnings.push_back("--eps auto: " + std::to_string(wanted) + " EPs wanted (--eps-per-probe " +
                             number_text(o.eps_per_probe) + "), " + std::to_string(count) +
                             " placed: half of --memory-limit " + number_text(o.memory_limit_gb) + " GB holds no more");
    std::vector<glm::vec3> eps = scatter_outside_geometry(s, count, o.seed, o.threads, true);
    const pp::CoverageReport before = stars.measure(eps);
    pp::CoverageReport after = before;
    std::size_t filled = 0;
    if (!given && !before.uncovered.empty()) {
        std::vector<glm::vec3> fill;
        for (const auto i : before.fill) fill.push_back(s.samples[i]);
        const auto ok = outside_geometry(s, fill, o.seed + 0xF1110000ull, o.threads);
        for (std::size_t i = 0; i < fill.size(); ++i)
            if (ok[i] && eps.size() < cap) {
                eps.push_back(fill[i]);
                ++filled;
            }
        after = stars.measure(eps);
    }
    if (eps.empty())
        throw pp::InputError(s.source + ": no evaluation points: the EP occupancy lies inside geometry");
    s.dense.evaluation_points = eps;
    s.placement["evaluation_points_inside_geometry_dropped"] = s.dropped_eps;
    s.evaluation = {{"mode", given ? "fixed" : "auto"},
                    {"per_probe_setting", given ? json(nullptr) : json(o.eps_per_probe)},
                    {"wanted", wanted},
                    {"memory_cap", cap},
                    {"scattered", eps.size() - filled},
                    {"added_to_empty_stars", filled},
                    {"count", eps.size()},
                    {"per_dense_probe", double(eps.size()) / std::max(1.0, n)},
                    {"occupancy_samples", s.samples.size()},
                    {"probes_meeting_occupancy", stars.meeting()},
                    {"probes_without_ep_before_fill", before.without_ep},
                    {"probes_without_ep", after.without_ep},
                    {"fraction_without_ep", after.fraction_without_ep()}};
    stages.end();
    if (o.reference == "ground-truth") {
        const pp::BakeSettings bake = bake_settings(o, s.scene);
        pp::require_time(budget, "the ground truth at " + std::to_string(eps.size()) + " EPs (--reference ground-truth, --eps " + o.eps + ")",
                         pp::estimate::bake_seconds(double(eps.size()), bake.samples, bake.bounces, thread_count(o.threads)));
        stages.begin("ground truth at " + std::to_string(eps.size()) + " EPs");
        s.dense.reference = ground_truth_at<E>(o, s, eps, stages);
        stages.end();
    }
}

/// The format of a bake's dense.vdb metadata ("probeplace_bake" on the probes grid): what
/// `probeplace run --dense` and `simplify` continue from (docs/formats.md, "Bake files").
inline constexpr const char* kBakeFormat = "probeplace/bake@1";

/// The options that decide a bake (scene, placement, EPs, bake), by their flag names: f(name,
/// member) for each. One list serves the bake files' settings, reading them back and comparing.
template <class F>
void for_setup_options(RunOptions& o, F&& f) {
    f("scene", o.scene_file);
    f("--builtin", o.builtin);
    f("--placement", o.placement);
    f("--positions", o.positions_file);
    f("--spacing", o.spacing);
    f("--surface-distance", o.surface_distance);
    f("--offset-probes", o.offset_probes);
    f("--surface-layer", o.surface_layer);
    f("--visibility", o.visibility);
    f("--virtual-offset", o.virtual_offset);
    f("--ep-source", o.ep_source);
    f("--walkable-band", o.walkable_band);
    f("--eps", o.eps);
    f("--eps-per-probe", o.eps_per_probe);
    f("--validation-eps", o.validation_eps);
    f("--encoding", o.encoding);
    f("--connectivity", o.connectivity);
    f("--reference", o.reference);
    f("--bake-quality", o.quality);
    f("--samples", o.samples);
    f("--bounces", o.bounces);
    f("--noise-target", o.noise_target_percent);
    f("--max-samples", o.max_samples);
    f("--seed", o.seed);
}

/// Files are named by content, not path (a scene may move between a shard and the merge).
inline bool is_path_option(const std::string& name) { return name == "scene" || name == "--positions"; }

inline std::string absolute_path(const std::string& path) {
    if (path.empty() || path[0] == '/') return path;
    char cwd[4096];
    return ::getcwd(cwd, sizeof cwd) ? std::string(cwd) + "/" + path : path;
}

/// The setup options of `o` as JSON (paths made absolute, so that a merge elsewhere finds them).
inline json setup_settings(const RunOptions& o) {
    RunOptions copy = o;
    copy.scene_file = absolute_path(o.scene_file);
    copy.positions_file = absolute_path(o.positions_file);
    json j = json::object();
    for_setup_options(copy, [&](const char* name, const auto& value) { j[name] = value; });
    return j;
}

/// `o` with the setup options of `settings` (from a bake file, `source`).
inline RunOptions with_settings(RunOptions o, const json& settings, const std::string& source) {
    for_setup_options(o, [&](const char* name, auto& value) {
        using T = std::decay_t<decltype(value)>;
        const bool fits = settings.contains(name) && (std::is_same_v<T, std::string> ? settings[name].is_string()
                                                      : std::is_same_v<T, bool>      ? settings[name].is_boolean()
                                                                                      : settings[name].is_number());
        if (!fits) throw pp::InputError(source + ": the bake's settings lack \"" + std::string(name) + "\" (not a file probeplace bake wrote)");
        value = settings[name].template get<T>();
    });
    return o;
}

/// The first setup option whose value differs between a bake file's settings and this
/// command's, as a message naming both (empty when they agree; paths are compared by content,
/// in the fingerprint).
inline std::string settings_difference(const json& file, const json& mine) {
    for (auto it = mine.begin(); it != mine.end(); ++it) {
        if (is_path_option(it.key())) continue;
        const json theirs = file.contains(it.key()) ? file[it.key()] : json(nullptr);
        if (theirs != it.value())
            return "it was baked with " + it.key() + " " + theirs.dump() + ", this command has " + it.key() + " " + it.value().dump();
    }
    return "";
}

/// One value for one bake: the setup options (paths aside), the scene's content, the placed
/// probes and the validation EPs. Shards of one bake agree on it; an edited scene does not.
inline std::string setup_fingerprint(const json& settings, const Setup& s) {
    json named = settings;
    for (const char* path : {"scene", "--positions"}) named.erase(path);
    std::uint64_t h = pp::content_hash(s.scene);
    const auto add = [&h](const void* data, std::size_t bytes) {
        const auto* p = static_cast<const unsigned char*>(data);
        for (std::size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 0x100000001B3ull;  // FNV-1a
    };
    const std::string text = std::string(kBakeFormat) + named.dump();
    add(text.data(), text.size());
    add(s.placed.data(), s.placed.size() * sizeof(glm::vec3));
    add(s.validation.data(), s.validation.size() * sizeof(glm::vec3));
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
    return hex;
}

/// dense.vdb: the dense set and its EPs (probes@1), and what a later run continues from: the
/// validation EPs with their ground truth, and the bake's settings, fingerprint and records.
inline void stage_dense_file(pp::OutputFiles& files, const std::string& path, const RunOptions& o, const Setup& s) {
    const json settings = setup_settings(o);
    pp::FieldExtras extras;
    extras.metadata_key = "probeplace_bake";
    extras.metadata = json{{"format", kBakeFormat}, {"fingerprint", setup_fingerprint(settings, s)}, {"settings", settings},
                           {"bake", s.bake}, {"placement", s.placement}, {"evaluation", s.evaluation}}
                          .dump(-1, ' ', false, json::error_handler_t::replace);
    extras.held_out = s.validation;
    extras.held_out_reference = s.validation_truth;
    files.stage(path, [&, extras](const std::string& t) { pp::write_probe_set_vdb(t, s.dense, extras); });
}

/// `run --dense FILE`: the dense set, its EPs, the validation EPs' ground truth and the bake's
/// records from FILE, which must come from a bake of this scene with these setup options.
inline void adopt_dense_file(const RunOptions& o, Setup& s, const std::string& path) {
    pp::FieldExtras extras;
    extras.metadata_key = "probeplace_bake";
    pp::ProbeSet dense = pp::read_probe_set_vdb(path, extras, decode_limits(o.memory_limit_gb));
    const pp::detail::JsonReader r{path + ": grid \"probes\": metadata probeplace_bake"};
    const json meta = r.parse(extras.metadata);
    if (!meta.is_object() || meta.value("format", json()) != kBakeFormat)
        r.fail("/format", std::string("expected \"") + kBakeFormat + "\"");
    for (const char* key : {"settings", "bake", "placement", "evaluation"})
        if (!meta.contains(key) || !meta[key].is_object()) r.fail(std::string("/") + key, "missing or not an object");
    if (!meta.contains("fingerprint") || !meta["fingerprint"].is_string()) r.fail("/fingerprint", "missing or not a string");
    const json mine = setup_settings(o);
    if (const std::string d = settings_difference(meta["settings"], mine); !d.empty())
        throw pp::InputError(path + ": --dense: " + d + " (give the bake's setup options, or bake again)");
    if (meta["fingerprint"] != setup_fingerprint(mine, s))
        throw pp::InputError(path + ": --dense: the scene's content or the placement differs from the bake's (fingerprint " +
                             meta["fingerprint"].get<std::string>() + ", this scene gives " + setup_fingerprint(mine, s) + ")");
    if (dense.encoding != o.encoding || dense.evaluation_points.empty() || extras.held_out != s.validation ||
        extras.held_out_reference.size() != s.validation.size() * dense.row())
        throw pp::InputError(path + ": --dense: its EPs or validation EPs are not the bake's");
    s.dense = std::move(dense);
    s.validation_truth = std::move(extras.held_out_reference);
    s.bake = meta["bake"];
    s.bake["from"] = path;
    s.placement.update(meta["placement"]);
    s.evaluation = meta["evaluation"];
    draw_occupancy_samples(o, s);
}

}  // namespace probeplace_cli
