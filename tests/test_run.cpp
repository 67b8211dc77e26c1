// `probeplace run` end to end on the built-in Cornell box at small sizes: the outputs exist and
// parse, the report agrees with probes.json, the errors respect the tolerance, the PNGs decode and
// are not flat, the engine example reproduces the library's interpolation, the same seed gives
// the same bytes for 1 and 2 threads, and bad input (or Ctrl-C) leaves no files behind.
#include <gtest/gtest.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <dirent.h>
#include <fcntl.h>
#include <fstream>
#include <sstream>
#include <sys/stat.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include <stb/stb_image.h>

#include "probeplace/core.hpp"
#include "probeplace/io/probe_set.hpp"
#include "probeplace/simplify_probe_set.hpp"
#include "probeplace/vdb.hpp"
#include "cli_harness.hpp"

using namespace probeplace;
using nlohmann::json;

namespace {

std::string root() {
    static const std::string d = probeplace_test::scratch_folder("probeplace_run_test");
    return d;
}

using Result = probeplace_test::ToolResult;
Result run(const std::string& args) { return probeplace_test::run_tool(PROBEPLACE_CLI, "run " + args, root()); }

std::vector<std::string> files_in(const std::string& dir) {
    std::vector<std::string> out;
    if (DIR* d = ::opendir(dir.c_str())) {
        while (const dirent* e = ::readdir(d))
            if (e->d_name[0] != '.') out.push_back(e->d_name);
        ::closedir(d);
    }
    return out;
}

const std::string kSmall = "--builtin cornell-box --spacing 0.3 --samples 512 --eps 600 --validation-eps 300 --seed 3";

/// One small run shared by the tests that only read its outputs.
const std::string& small_run() {
    static const std::string out = [] {
        const std::string d = root() + "/small";
        const Result r = run(kSmall + " --threads 2 --out " + d);
        EXPECT_EQ(r.code, 0) << r.err;
        return d;
    }();
    return out;
}

}  // namespace

TEST(Run, WritesEveryOutputAndTheyAgree) {
    const std::string d = small_run();
    for (const char* f : {"dense.vdb", "probes.json", "probes.vdb", "probes.ply", "report.json", "summary.txt",
                          "error_curve.png", "views.png", "slices.png"})
        EXPECT_TRUE(std::ifstream(d + "/" + f).good()) << f;
    const ProbeSet kept = read_probe_set(d + "/probes.json");
    const ProbeSet kept_vdb = read_probe_set_vdb(d + "/probes.vdb");
    const ProbeSet dense = read_probe_set_vdb(d + "/dense.vdb");
    const json report = json::parse(read_file(d + "/report.json"));
    EXPECT_EQ(report["format"], "probeplace/report@1");
    EXPECT_EQ(report["kept_probes"].get<std::size_t>(), kept.positions.size());
    EXPECT_EQ(report["input_probes"].get<std::size_t>(), dense.positions.size());
    EXPECT_LE(kept.positions.size(), dense.positions.size());
    EXPECT_EQ(kept_vdb.positions, kept.positions);
    EXPECT_EQ(kept_vdb.coefficients, kept.coefficients);
    EXPECT_EQ(dense.evaluation_points.size(), report["evaluation_points"].get<std::size_t>());
    EXPECT_EQ(report["removal_order"].size(), dense.positions.size() - kept.positions.size());
    EXPECT_LE(report["error_percent"].get<double>(), 3.0 + 1e-9);
    for (const char* key : {"validation_error_percent", "ground_truth_error_percent", "dense_ground_truth_error_percent"})
        EXPECT_TRUE(report[key].is_number()) << key;
    // The ground-truth block: the metric as the headline figure's, percentiles in order, and every
    // figure explained in summary.txt (error_figures itself is tested against closed forms).
    const json& truth = report["ground_truth"];
    EXPECT_EQ(truth["points"].get<std::size_t>(), report["validation_points"].get<std::size_t>());
    for (const char* set : {"kept", "dense"}) {
        const json& f = truth[set];
        EXPECT_LE(f["median_percent"].get<double>(), f["p90_percent"].get<double>()) << set;
        EXPECT_GT(f["energy_percent"].get<double>(), 0.0) << set;
    }
    EXPECT_EQ(truth["kept"]["metric_percent"].get<double>(), report["ground_truth_error_percent"].get<double>());
    EXPECT_EQ(truth["dense"]["metric_percent"].get<double>(), report["dense_ground_truth_error_percent"].get<double>());
    const std::string summary_text = read_file(d + "/summary.txt");
    for (const char* line : {"vs ground truth", "metric", "median EP", "90th pct EP", "energy", "sum |dY| / sum Y_ref"})
        EXPECT_NE(summary_text.find(line), std::string::npos) << line;
    // Every kept probe is its dense source probe, coefficients and all.
    ASSERT_EQ(kept.source_indices.size(), kept.positions.size());
    for (std::size_t i = 0; i < kept.positions.size(); ++i) {
        const std::uint32_t s = kept.source_indices[i];
        ASSERT_LT(s, dense.positions.size());
        EXPECT_EQ(kept.positions[i], dense.positions[s]);
        for (std::size_t k = 0; k < kept.row(); ++k)
            EXPECT_EQ(kept.coefficients[i * kept.row() + k], dense.coefficients[s * dense.row() + k]);
    }
    EXPECT_FALSE(kept.tetrahedra.empty());
    const std::string ply = read_file(d + "/probes.ply");
    EXPECT_NE(ply.find("element vertex " + std::to_string(kept.positions.size()) + "\n"), std::string::npos);
    EXPECT_NE(read_file(d + "/summary.txt").find("kept probes"), std::string::npos);
}

TEST(Run, PicturesDecodeAndAreNotFlat) {
    const std::string d = small_run();
    for (const char* f : {"error_curve.png", "views.png", "slices.png"}) {
        int w = 0, h = 0, c = 0;
        unsigned char* pixels = stbi_load((d + "/" + f).c_str(), &w, &h, &c, 3);
        ASSERT_NE(pixels, nullptr) << f;
        EXPECT_GT(w, 100);
        EXPECT_GT(h, 100);
        std::size_t distinct = 0;
        std::vector<std::size_t> seen(1 << 15, 0);
        for (int i = 0; i < w * h; ++i) {
            const int key = (pixels[3 * i] >> 3) << 10 | (pixels[3 * i + 1] >> 3) << 5 | (pixels[3 * i + 2] >> 3);
            distinct += seen[key]++ == 0;
        }
        const std::size_t background = *std::max_element(seen.begin(), seen.end());
        // Axes, text, curves, probes, colour ramps: several colours and over 2% of the pixels drawn.
        EXPECT_GE(distinct, 4u) << f;
        EXPECT_GT(double(w * h - background), 0.02 * w * h) << f;
        if (std::string(f) == "slices.png") {
            EXPECT_GT(distinct, 50u);  // shaded irradiance and the heat map
        }
        stbi_image_free(pixels);
    }
}

// The engine example (runtime.hpp alone) gives the library's interpolation at the EPs.
namespace {
/// The largest difference between examples/engine_runtime's interpolation of run `d`'s
/// probes.json at its dense EPs and the library's (visibility-weighted when the set has it).
double engine_against_library(const std::string& d) {
    const ProbeSet kept = read_probe_set(d + "/probes.json");
    const ProbeSet dense = read_probe_set_vdb(d + "/dense.vdb");
    std::ostringstream points;
    points.precision(9);
    for (const auto& p : dense.evaluation_points) points << p.x << ' ' << p.y << ' ' << p.z << '\n';
    std::ofstream(d + "/points.txt") << points.str();
    const int status = std::system((std::string(PROBEPLACE_ENGINE_RUNTIME) + " '" + d + "/probes.json' '" + d +
                                    "/points.txt' '" + d + "/engine.txt'").c_str());
    EXPECT_EQ(WEXITSTATUS(status), 0);
    const auto probes = coefficient_rows<SH3>(kept.coefficients);
    std::vector<std::uint32_t> all(kept.positions.size());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    const auto library = kept.visibility.empty()
                             ? interpolate_subset<SH3, DelaunayConnectivity>(kept.positions, all, probes, dense.evaluation_points, 0.0, 0)
                             : interpolate_subset<SH3, VisibleDelaunayConnectivity>(kept.positions, all, probes,
                                                                                    dense.evaluation_points, 0.0, 0, &kept.visibility);
    std::ifstream engine(d + "/engine.txt");
    double worst = 0.0;
    for (std::size_t i = 0; i < library.size(); ++i)
        for (int k = 0; k < 9; ++k)
            for (int c = 0; c < 3; ++c) {
                float v = 0.0f;
                if (!(engine >> v)) return 1e30;
                worst = std::max(worst, double(std::fabs(v - library[i][k][c])));
            }
    return worst;
}
}  // namespace

TEST(Run, EngineRuntimeReproducesTheLibrary) {
    EXPECT_LT(engine_against_library(small_run()), 1e-4);  // float barycentrics in the engine vs double in the library
}

TEST(Run, SameSeedSameBytesForOneAndTwoThreads) {
    const std::string one = root() + "/one";
    const Result r = run(kSmall + " --threads 1 --out " + one);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(read_file(one + "/probes.json"), read_file(small_run() + "/probes.json"));
    for (const char* f : {"error_curve.png", "views.png", "slices.png"})  // the pictures are deterministic too
        EXPECT_EQ(read_file(one + "/" + f), read_file(small_run() + "/" + f)) << f;
}

// --noise-target: the bake stops each probe at its noise target (or the most samples), and the
// report and summary say how many samples it spent.
TEST(Run, NoiseTargetBakesAdaptivelyAndReportsTheSamples) {
    const std::string d = root() + "/adaptive";
    const Result r = run(kSmall + " --noise-target 1 --out " + d);
    ASSERT_EQ(r.code, 0) << r.err;
    const json report = json::parse(read_file(d + "/report.json"));
    const json& bake = report["bake"];
    EXPECT_DOUBLE_EQ(bake["noise_target"].get<double>(), 0.01);
    EXPECT_EQ(bake["max_samples"].get<int>(), 8 * 512);
    const double mean = bake["samples_per_probe"]["mean"].get<double>();
    EXPECT_GE(mean, 512.0);
    EXPECT_LE(mean, 8.0 * 512.0);
    EXPECT_LE(bake["samples_per_probe"]["p10"].get<int>(), bake["samples_per_probe"]["p90"].get<int>());
    EXPECT_NE(read_file(d + "/summary.txt").find("adaptive to 1% noise"), std::string::npos);
    const json fixed = json::parse(read_file(small_run() + "/report.json"))["bake"];
    EXPECT_TRUE(fixed["noise_target"].is_null());
    EXPECT_EQ(fixed["samples_per_probe"]["max"].get<int>(), 512);
}

// Two-stage baking: the dense set at 128 paths for the selection, the kept probes again at the
// run's 512. Oracle: the single-stage run's dense.vdb (another process, baked at 512 from
// scratch): each kept probe's final coefficients are that bake's at the same position, bit for
// bit, since every probe's numbers follow its position.
TEST(Run, TwoStageBakesTheKeptProbesAgainAtTheFinalQuality) {
    const std::string d = root() + "/two-stage";
    const Result r = run(kSmall + " --draft-samples 128 --out " + d);
    ASSERT_EQ(r.code, 0) << r.err;
    const ProbeSet kept = parse_probe_set(read_file(d + "/probes.json"), "probes.json");
    const ProbeSet full = read_probe_set_vdb(small_run() + "/dense.vdb");
    const ProbeSet draft = read_probe_set_vdb(d + "/dense.vdb");
    const std::size_t row = kept.row();
    ASSERT_GT(kept.positions.size(), 10u);
    std::size_t matched = 0;
    for (std::size_t i = 0; i < kept.positions.size(); ++i) {
        // A probe near the validity threshold may be valid at 128 paths and not at 512.
        const auto at = std::find(full.positions.begin(), full.positions.end(), kept.positions[i]);
        if (at == full.positions.end()) continue;
        const std::size_t j = static_cast<std::size_t>(at - full.positions.begin());
        EXPECT_TRUE(std::equal(kept.coefficients.begin() + i * row, kept.coefficients.begin() + (i + 1) * row,
                               full.coefficients.begin() + j * row)) << i;
        EXPECT_EQ(kept.noise[i], full.noise[j]);
        // ... and not the draft's.
        const auto d_at = std::find(draft.positions.begin(), draft.positions.end(), kept.positions[i]);
        ASSERT_NE(d_at, draft.positions.end());
        EXPECT_NE(draft.noise[static_cast<std::size_t>(d_at - draft.positions.begin())], kept.noise[i]);
        ++matched;
    }
    EXPECT_GE(matched, kept.positions.size() * 9 / 10);
    const json report = json::parse(read_file(d + "/report.json"));
    const json& stages = report["bake"]["stages"];
    EXPECT_EQ(stages["draft"]["samples"], 128);
    EXPECT_EQ(stages["draft"]["probes"], draft.positions.size());
    EXPECT_EQ(stages["final"]["samples"], 512);
    EXPECT_EQ(stages["final"]["probes"], kept.positions.size());
    EXPECT_LT(stages["final"]["mean_noise"].get<double>(), stages["draft"]["mean_noise"].get<double>());
    EXPECT_DOUBLE_EQ(stages["final"]["kept_ground_truth_error_percent"].get<double>(),
                     report["ground_truth_error_percent"].get<double>());
    EXPECT_TRUE(stages["draft"]["kept_ground_truth_error_percent"].is_number());
    EXPECT_EQ(report["bake"]["samples"], 128);
    EXPECT_NE(read_file(d + "/summary.txt").find("two-stage bake"), std::string::npos);
    // Refused, naming the option: with --refit, with --dense, below the batch count.
    for (const std::string& bad : {std::string(" --draft-samples 128 --refit"), std::string(" --draft-samples 128 --dense ") + small_run() + "/dense.vdb",
                                   std::string(" --draft-samples 8")}) {
        const Result b = run(kSmall + bad + " --out " + root() + "/two-stage-refused");
        EXPECT_EQ(b.code, 2) << bad << "\n" << b.err;
        EXPECT_NE(b.err.find("--draft-samples"), std::string::npos) << b.err;
    }
}

TEST(Run, BadInputFailsClearlyAndWritesNothing) {
    struct Case {
        std::string args, expect;
    };
    std::ofstream(root() + "/typo.json") << R"({"builtin": "cornell-box", "lihgts": []})";
    std::ofstream(root() + "/badmesh.json") << R"({"meshes": [{"file": "broken.obj"}]})";
    std::ofstream(root() + "/broken.obj") << "v 0 0 0\nv 1 0\nf 1 2 3\n";
    std::ofstream(root() + "/outside.json")
        << R"({"builtin": "cornell-box", "probe_volumes": [{"min": [10, 10, 10], "max": [11, 11, 11]}]})";
    std::ofstream(root() + "/a_file") << "not a folder";
    const std::vector<Case> cases = {
        {root() + "/absent.json", "absent.json: cannot open"},
        {root() + "/typo.json", "/lihgts: unknown key"},
        {root() + "/badmesh.json", "broken.obj:2"},
        {root() + "/outside.json", "outside.json: /probe_volumes: no volume overlaps"},
        {"--builtin nowhere", "unknown built-in scene"},
        {"--builtin two-rooms --surface-layer maybe", "--surface-layer: unknown value \"maybe\""},
        {"--builtin cornell-box --max-samples 4096", "--max-samples: has no effect without --noise-target"},
    };
    for (std::size_t i = 0; i < cases.size(); ++i) {
        const std::string out = root() + "/bad" + std::to_string(i);
        const Result r = run(cases[i].args + " --out " + out + " --samples 64");
        EXPECT_EQ(r.code, 2) << cases[i].args;
        EXPECT_NE(r.err.find(cases[i].expect), std::string::npos) << r.err;
        EXPECT_TRUE(files_in(out).empty()) << cases[i].args;
    }
    const Result unwritable = run("--builtin cornell-box --out " + root() + "/a_file/sub");
    EXPECT_EQ(unwritable.code, 2);
    EXPECT_NE(unwritable.err.find("cannot be created or written"), std::string::npos) << unwritable.err;
}

// Ctrl-C during the bake: exit 130, a message, and no file in the output folder.
TEST(Run, InterruptMidBakeLeavesNoFiles) {
    const std::string out = root() + "/interrupted";
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        const int devnull = ::open("/dev/null", O_WRONLY);
        ::dup2(devnull, 1);
        ::dup2(devnull, 2);
        ::execl(PROBEPLACE_CLI, PROBEPLACE_CLI, "run", "--builtin", "cornell-box", "--spacing", "0.1", "--out", out.c_str(),
                static_cast<char*>(nullptr));
        ::_exit(127);
    }
    // Wait until the bake has started (the folder exists; placement takes well under a second).
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));
    ::kill(child, SIGINT);
    int status = 0;
    ::waitpid(child, &status, 0);
    ASSERT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 130);
    EXPECT_TRUE(files_in(out).empty());
}

// User-supplied positions ("x y z" lines) are culled like any placement and then baked.
TEST(Run, UserPositionsAreUsed) {
    std::ostringstream text;
    text << "# a 5x5x5 lattice inside the Cornell box\n";
    for (int i = 0; i < 5; ++i)
        for (int j = 0; j < 5; ++j)
            for (int k = 0; k < 5; ++k) text << -0.8 + 0.4 * i << ' ' << 0.15 + 0.4 * j << ' ' << -0.8 + 0.4 * k << '\n';
    std::ofstream(root() + "/positions.txt") << text.str();
    const std::string out = root() + "/user";
    const Result r = run("--builtin cornell-box --placement user --positions " + root() +
                         "/positions.txt --samples 256 --eps 300 --validation-eps 100 --out " + out);
    ASSERT_EQ(r.code, 0) << r.err;
    const json report = json::parse(read_file(out + "/report.json"));
    EXPECT_EQ(report["placement"]["placed"].get<std::size_t>(), 125u);
    EXPECT_LE(report["input_probes"].get<std::size_t>(), 125u);
    EXPECT_EQ(report["settings"]["placement"], "user");
    const Result missing = run("--builtin cornell-box --placement user --out " + root() + "/user_missing");
    EXPECT_EQ(missing.code, 2);
    EXPECT_NE(missing.err.find("--positions"), std::string::npos);
}

namespace {

/// The probes of `dense` whose star (the Delaunay tetrahedra around them) holds one of `points`,
/// by brute force over the tetrahedra with barycentric coordinates in double.
/// `outside` counts the points in no tetrahedron (outside the dense set's hull, where the
/// interpolation clamps to a hull face: up to three probes each that this count cannot see).
std::size_t probes_whose_star_holds(const ProbeSet& dense, const std::vector<glm::vec3>& points, std::size_t& outside) {
    DelaunayConnectivity d;
    d.build(dense.positions.data(), dense.positions.size());
    const auto tets = d.tetrahedra();
    std::vector<std::uint8_t> holds(dense.positions.size(), 0);
    const auto det = [](const glm::dvec3& u, const glm::dvec3& v, const glm::dvec3& w) { return glm::dot(u, glm::cross(v, w)); };
    outside = 0;
    for (const auto& p : points) {
        bool inside = false;
        for (const auto& t : tets) {
            const glm::dvec3 a(dense.positions[t[0]]), b(dense.positions[t[1]]), c(dense.positions[t[2]]),
                e(dense.positions[t[3]]), q(p);
            const double whole = det(b - a, c - a, e - a);
            const double wb = det(q - a, c - a, e - a) / whole, wc = det(b - a, q - a, e - a) / whole,
                         wd = det(b - a, c - a, q - a) / whole;
            const double w[4] = {1.0 - wb - wc - wd, wb, wc, wd};
            if (std::min({w[0], w[1], w[2], w[3]}) < -1e-9) continue;  // outside (a point on a face is in both tetrahedra)
            inside = true;
            for (int k = 0; k < 4; ++k)
                if (w[k] > 1e-9) holds[t[k]] = 1;
        }
        outside += !inside;
    }
    return std::size_t(std::count(holds.begin(), holds.end(), 1));
}

const std::string kAuto = "--builtin cornell-box --spacing 0.3 --samples 256 --validation-eps 300 --seed 5";

}  // namespace

TEST(Run, AutoEpsScaleWithTheDenseSetCoverItsStarsAndPassTheGate) {
    const std::string d = root() + "/auto";
    const Result r = run(kAuto + " --threads 2 --out " + d);
    ASSERT_EQ(r.code, 0) << r.err;
    const json report = json::parse(read_file(d + "/report.json"));
    const ProbeSet dense = read_probe_set_vdb(d + "/dense.vdb");
    const json& e = report["evaluation"];
    EXPECT_EQ(e["mode"], "auto");
    const std::size_t meeting = e["probes_meeting_occupancy"], count = e["count"];
    EXPECT_GT(meeting, dense.positions.size() / 4);
    EXPECT_LE(meeting, dense.positions.size());
    // The scatter is --eps-per-probe (4) per probe whose star meets the occupancy, at least 1000.
    EXPECT_EQ(e["wanted"].get<std::size_t>(), std::max<std::size_t>(1000, 4 * meeting));
    EXPECT_EQ(e["scattered"].get<std::size_t>(), e["wanted"].get<std::size_t>());

    EXPECT_NEAR(e["fraction_without_ep"].get<double>(), e["probes_without_ep"].get<double>() / double(meeting), 1e-12);
    EXPECT_LE(e["probes_without_ep"].get<std::size_t>(), e["probes_without_ep_before_fill"].get<std::size_t>());
    // Every probe whose star meets the occupancy holds an EP, but those whose fill sample lies
    // inside geometry: recounted from dense.vdb by brute force over the tetrahedra.
    const json& gate = report["validation_gate"];
    ASSERT_FALSE(gate["rounds"].empty());
    const std::size_t first_eps = gate["rounds"][0]["evaluation_points"];
    EXPECT_EQ(first_eps, e["scattered"].get<std::size_t>() + e["added_to_empty_stars"].get<std::size_t>());
    EXPECT_EQ(count, gate["rounds"].back()["evaluation_points"].get<std::size_t>());
    const std::vector<glm::vec3> initial(dense.evaluation_points.begin(), dense.evaluation_points.begin() + first_eps);
    std::size_t outside = 0;
    const std::size_t holding = probes_whose_star_holds(dense, initial, outside);
    EXPECT_GE(holding + 3 * outside, meeting - e["probes_without_ep"].get<std::size_t>()) << outside << " outside the hull";
    // The gate: dense.vdb holds the EPs of the last round; the last round is the result.
    const json& last = gate["rounds"].back();
    EXPECT_EQ(dense.evaluation_points.size(), last["evaluation_points"].get<std::size_t>());
    EXPECT_EQ(report["evaluation_points"].get<std::size_t>(), dense.evaluation_points.size());
    EXPECT_EQ(report["kept_probes"], last["kept"]);
    EXPECT_EQ(report["validation_error_percent"], last["validation_error_percent"]);
    EXPECT_EQ(report["error_percent"], last["training_error_percent"]);
    const double validation = report["validation_error_percent"], training = report["error_percent"];
    EXPECT_NEAR(report["training_validation_gap_percent"].get<double>(), validation - training, 1e-12);
    if (gate["held"].get<bool>()) {
        EXPECT_LE(validation, 3.0 + gate["margin_points"].get<double>());
    } else {
        EXPECT_NE(r.err.find("--gate"), std::string::npos) << r.err;
    }
    const std::string summary = read_file(d + "/summary.txt");
    EXPECT_NE(summary.find("training"), std::string::npos) << summary;
    EXPECT_NE(summary.find("held-out"), std::string::npos) << summary;
    // The training error, recomputed from dense.vdb's EPs and the kept set.
    const ProbeSet kept = read_probe_set(d + "/probes.json");
    const auto probes = coefficient_rows<SH3>(dense.coefficients);
    std::vector<std::uint32_t> all(dense.positions.size()), ids(kept.source_indices.begin(), kept.source_indices.end());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    const auto reference = interpolate_subset<SH3, DelaunayConnectivity>(dense.positions, all, probes, dense.evaluation_points, 0.0, 0);
    const auto values = interpolate_subset<SH3, DelaunayConnectivity>(dense.positions, ids, probes, dense.evaluation_points, 0.0, 0);
    Metric<SH3> m(MetricSettings{});
    m.set_reference(reference.data(), reference.size());
    double sum = 0.0;
    for (std::size_t i = 0; i < values.size(); ++i) sum += m.point_error(i, values[i]);
    EXPECT_NEAR(m.to_percent(sum), training, 1e-6);

    // The same seed gives the same bytes for one thread.
    const std::string one = root() + "/auto1";
    ASSERT_EQ(run(kAuto + " --threads 1 --out " + one).code, 0);
    EXPECT_EQ(read_file(one + "/probes.json"), read_file(d + "/probes.json"));
    EXPECT_EQ(json::parse(read_file(one + "/report.json"))["validation_gate"]["rounds"].size(), gate["rounds"].size());
}

TEST(Run, FixedEpsKeepTheirCountAndAFailedGateWarnsNamingEps) {
    const std::string d = root() + "/fixed";
    const Result r = run("--builtin cornell-box --spacing 0.3 --samples 256 --validation-eps 300 --eps 40 --seed 5 --out " + d);
    ASSERT_EQ(r.code, 0) << r.err;
    const json report = json::parse(read_file(d + "/report.json"));
    EXPECT_EQ(report["evaluation"]["mode"], "fixed");
    EXPECT_EQ(report["evaluation_points"], 40);
    EXPECT_EQ(report["validation_gate"]["rounds"].size(), 1u);
    // 40 EPs for about 200 probes: the validation error is far above the tolerance.
    EXPECT_GT(report["validation_error_percent"].get<double>(), 3.25);
    EXPECT_FALSE(report["validation_gate"]["held"].get<bool>());
    EXPECT_NE(r.err.find("--eps 40 keeps a fixed count"), std::string::npos) << r.err;
    EXPECT_NE(read_file(d + "/summary.txt").find("gate NOT held"), std::string::npos);
}

TEST(Run, ASurfaceDistanceFarBelowTheSpacingRuns) {
    // A clearance of spacing / 20: the distance field's band is widened for the EP occupancy's
    // voxels (a quarter of the spacing) instead of failing with a message that names no option.
    const std::string d = root() + "/near_surfaces";
    const Result r = run("--builtin cornell-box --spacing 0.3 --surface-distance 0.015 --samples 128 --eps 300 "
                         "--validation-eps 100 --out " + d);
    ASSERT_EQ(r.code, 0) << r.err;
    const json report = json::parse(read_file(d + "/report.json"));
    EXPECT_EQ(report["placement"]["surface_distance"].get<double>(), 0.015);
    EXPECT_GT(report["kept_probes"].get<std::size_t>(), 0u);
    // 1 cm at the default spacing, with the surface layer: the grid row inside the 0.1 thick
    // dividing wall (culled only by the bake's validity test) must not push the layer off it.
    const std::string d2 = root() + "/one_centimetre";
    const Result r2 = run("--builtin two-rooms --surface-distance 0.01 --samples 64 --eps 300 --validation-eps 100 --out " + d2);
    ASSERT_EQ(r2.code, 0) << r2.err;
    const ProbeSet dense = read_probe_set_vdb(d2 + "/dense.vdb");
    std::size_t left = 0, right = 0;
    for (const auto& p : dense.positions) {
        left += std::fabs(p.x + 0.05 + 0.01 * (1.0 + 1.0 / 64.0)) < 1e-4;
        right += std::fabs(p.x - 0.05 - 0.01 * (1.0 + 1.0 / 64.0)) < 1e-4;
    }
    EXPECT_GT(left, 10u);
    EXPECT_EQ(left, right);
}

TEST(Run, GroundTruthReferenceCoversEveryEpTheGateAdds) {
    const std::string d = root() + "/truth";
    const Result r = run("--builtin cornell-box --spacing 0.3 --samples 128 --validation-eps 200 --seed 7 "
                         "--reference ground-truth --out " + d);
    ASSERT_EQ(r.code, 0) << r.err;
    const json report = json::parse(read_file(d + "/report.json"));
    const ProbeSet dense = read_probe_set_vdb(d + "/dense.vdb");
    ASSERT_EQ(dense.reference.size(), dense.evaluation_points.size() * dense.row());
    EXPECT_EQ(dense.evaluation_points.size(), report["validation_gate"]["rounds"].back()["evaluation_points"].get<std::size_t>());
    // The training error against the stored ground truth, recomputed from scratch.
    const ProbeSet kept = read_probe_set(d + "/probes.json");
    const auto probes = coefficient_rows<SH3>(dense.coefficients);
    const std::vector<std::uint32_t> ids(kept.source_indices.begin(), kept.source_indices.end());
    const auto values = interpolate_subset<SH3, DelaunayConnectivity>(dense.positions, ids, probes, dense.evaluation_points, 0.0, 0);
    const auto truth = coefficient_rows<SH3>(dense.reference);
    Metric<SH3> m(MetricSettings{});
    m.set_reference(truth.data(), truth.size());
    double sum = 0.0;
    for (std::size_t i = 0; i < values.size(); ++i) sum += m.point_error(i, values[i]);
    EXPECT_NEAR(m.to_percent(sum), report["error_percent"].get<double>(), 1e-6);
}

namespace {
/// Two mirror-image rooms as a scene file: room.obj ([0, 4] x [0, 3] x [0, 3], inward faces, and
/// a table as a closed slab, so that the bake's back-face validity test sees no open back face) and its mirror image across x = 4.05 (a negative scale), a light in the first room,
/// all moved by p -> sign * p + shift with `sign` = +-1 on x (the whole scene mirrored).
std::string mirror_rooms_scene(const std::string& name, double sign, const glm::dvec3& shift) {
    std::ofstream(root() + "/room.obj") << "v 0 0 0\nv 4 0 0\nv 4 0 3\nv 0 0 3\nv 0 3 0\nv 4 3 0\nv 4 3 3\nv 0 3 3\n"
                                           "v 1.1 0.7 1.2\nv 2.3 0.7 1.2\nv 2.3 0.7 2.05\nv 1.1 0.7 2.05\n"
                                           "v 1.1 0.75 1.2\nv 2.3 0.75 1.2\nv 2.3 0.75 2.05\nv 1.1 0.75 2.05\n"
                                           "f 1 4 3 2\nf 5 6 7 8\nf 1 5 8 4\nf 2 3 7 6\nf 1 2 6 5\nf 4 8 7 3\n"
                                           "f 13 16 15 14\nf 9 10 11 12\nf 9 13 14 10\nf 12 11 15 16\nf 9 12 16 13\nf 10 14 15 11\n";
    const auto x = [&](double v) { return sign * v + shift.x; };
    std::ostringstream j;
    j.precision(17);
    j << R"({"meshes": [{"file": "room.obj", "translate": [)" << shift.x << ',' << shift.y << ',' << shift.z
      << R"(], "scale": [)" << sign << R"(, 1, 1]}, {"file": "room.obj", "translate": [)" << x(8.1) << ',' << shift.y << ','
      << shift.z << R"(], "scale": [)" << -sign << R"(, 1, 1]}], "lights": [{"type": "point", "position": [)" << x(2.0) << ','
      << 2.5 + shift.y << ',' << 1.5 + shift.z << R"(], "intensity": [5, 5, 5]}], "probe_volumes": [{"min": [)"
      << std::min(x(0.05), x(8.05)) << ',' << 0.05 + shift.y << ',' << 0.05 + shift.z << R"(], "max": [)"
      << std::max(x(0.05), x(8.05)) << ',' << 2.95 + shift.y << ',' << 2.95 + shift.z << "]}]}";
    const std::string path = root() + "/" + name + ".json";
    std::ofstream(path) << j.str();
    return path;
}
}  // namespace

TEST(Run, MirroredAndTranslatedScenesKeepMirroredAndTranslatedDenseProbes) {
    // The outer rows lie 0.15 from the walls: a --surface-distance of 0.1499 is within the
    // culling field's voxel diagonal (0.13), where only the exact distance decides the same way
    // on both sides of the dividing wall and for any position of the scene in the field's lattice.
    const std::string args = " --spacing 0.3 --surface-distance 0.1499 --samples 64 --eps 300 --validation-eps 100 --out ";
    struct Case {
        std::string name;
        double sign;
        glm::dvec3 shift;
    };
    const std::vector<Case> cases = {{"rooms", 1, {0, 0, 0}}, {"rooms_mirrored", -1, {0, 0, 0}}, {"rooms_moved", 1, {13.37, -2.513, 7.1}}};
    std::vector<std::vector<glm::vec3>> dense;
    for (const auto& c : cases) {
        const Result r = run(mirror_rooms_scene(c.name, c.sign, c.shift) + args + root() + "/" + c.name);
        ASSERT_EQ(r.code, 0) << c.name << ": " << r.err;
        dense.push_back(read_probe_set_vdb(root() + "/" + c.name + "/dense.vdb").positions);
    }
    const auto& base = dense[0];
    ASSERT_GT(base.size(), 100u);
    for (std::size_t k = 0; k < cases.size(); ++k) {
        ASSERT_EQ(dense[k].size(), base.size()) << cases[k].name;
        // Every probe of this case, mapped back, is a probe of the first run.
        for (const auto& p : dense[k]) {
            const glm::dvec3 back((double(p.x) - cases[k].shift.x) * cases[k].sign, double(p.y) - cases[k].shift.y,
                                  double(p.z) - cases[k].shift.z);
            double best = 1e300;
            for (const auto& q : base) best = std::min(best, glm::distance(back, glm::dvec3(q)));
            ASSERT_LT(best, 1e-4) << cases[k].name << " probe " << p.x << "," << p.y << "," << p.z;
        }
    }
    // And the first run is mirror-symmetric itself: each probe's image across x = 4.05 is a probe.
    for (const auto& p : base) {
        const glm::dvec3 image(8.1 - double(p.x), p.y, p.z);
        double best = 1e300;
        for (const auto& q : base) best = std::min(best, glm::distance(image, glm::dvec3(q)));
        ASSERT_LT(best, 1e-4) << p.x << "," << p.y << "," << p.z;
    }
}

TEST(Run, TheSurfaceLayerIsOnByDefaultAndAddsProbesOnBothSidesOfTheThinWall) {
    const std::string args = "--builtin two-rooms --samples 64 --eps 600 --validation-eps 200 --seed 2 --out ";
    const Result on = run(args + root() + "/layer_on");
    ASSERT_EQ(on.code, 0) << on.err;
    const Result off = run("--surface-layer off " + args + root() + "/layer_off");
    ASSERT_EQ(off.code, 0) << off.err;
    const json r_on = json::parse(read_file(root() + "/layer_on/report.json"));
    const json r_off = json::parse(read_file(root() + "/layer_off/report.json"));
    const json& layer = r_on["placement"]["surface_layer"];
    EXPECT_TRUE(layer["enabled"].get<bool>());
    EXPECT_FALSE(r_off["placement"]["surface_layer"]["enabled"].get<bool>());
    EXPECT_EQ(r_off["placement"]["surface_layer"]["added"].get<std::size_t>(), 0u);
    const std::size_t added = layer["added"].get<std::size_t>();
    ASSERT_GT(added, 0u);
    // The dense set is the grid plus the layer (both bake valid in the two rooms' free space).
    const ProbeSet dense_on = read_probe_set_vdb(root() + "/layer_on/dense.vdb");
    const ProbeSet dense_off = read_probe_set_vdb(root() + "/layer_off/dense.vdb");
    EXPECT_EQ(dense_on.positions.size(), dense_off.positions.size() + added);
    // The layer's probes face the 0.1 thick dividing wall (|x| <= 0.05) from both rooms, at the
    // surface distance (a quarter of the spacing) and a 64th past it.
    const double spacing = r_on["settings"]["spacing"].get<double>(), at = 0.05 + 0.25 * spacing * (1.0 + 1.0 / 64.0);
    std::size_t left = 0, right = 0;
    for (const auto& p : dense_on.positions) {
        left += std::fabs(p.x + at) < 1e-4;
        right += std::fabs(p.x - at) < 1e-4;
    }
    EXPECT_GT(left, 10u);
    EXPECT_EQ(left, right);
    for (const auto& p : dense_off.positions) EXPECT_GT(std::fabs(std::fabs(p.x) - at), 1e-4);
}

TEST(Run, VisibilityIsBakedWeightsTheSimplificationAndIsExported) {
    const std::string d = root() + "/visibility";
    const Result r = run("--builtin two-rooms --visibility on --samples 64 --eps 600 --validation-eps 200 --seed 2 --out " + d);
    ASSERT_EQ(r.code, 0) << r.err;
    const json report = json::parse(read_file(d + "/report.json"));
    EXPECT_EQ(report["settings"]["connectivity"], "delaunay+visibility");
    EXPECT_EQ(report["bake"]["visibility"]["format"], "probeplace/visibility@1");
    const ProbeSet dense = read_probe_set_vdb(d + "/dense.vdb");
    const ProbeSet kept = read_probe_set(d + "/probes.json");
    ASSERT_EQ(dense.visibility.size(), dense.positions.size() * kVisibilityFloats);
    ASSERT_EQ(kept.visibility.size(), kept.positions.size() * kVisibilityFloats);
    // The kept probes carry their dense rows, and the .vdb output the same as the JSON.
    for (std::size_t i = 0; i < kept.positions.size(); ++i)
        for (std::size_t k = 0; k < kVisibilityFloats; ++k)
            ASSERT_EQ(kept.visibility[i * kVisibilityFloats + k], dense.visibility[kept.source_indices[i] * kVisibilityFloats + k]);
    EXPECT_EQ(read_probe_set_vdb(d + "/probes.vdb").visibility, kept.visibility);
    // The training error in the report is the visibility-weighted one, recomputed from scratch.
    const auto probes = coefficient_rows<SH3>(dense.coefficients);
    const std::vector<std::uint32_t> ids(kept.source_indices.begin(), kept.source_indices.end());
    std::vector<std::uint32_t> all(dense.positions.size());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    const double lattice = 0.0;  // chosen from the dense probes, as the run's first build does
    const auto values = interpolate_subset<SH3, VisibleDelaunayConnectivity>(dense.positions, ids, probes, dense.evaluation_points,
                                                                             lattice, 0, &dense.visibility);
    const auto reference = interpolate_subset<SH3, VisibleDelaunayConnectivity>(dense.positions, all, probes, dense.evaluation_points,
                                                                                lattice, 0, &dense.visibility);
    Metric<SH3> m(MetricSettings{});
    m.set_reference(reference.data(), reference.size());
    double sum = 0.0;
    for (std::size_t i = 0; i < values.size(); ++i) sum += m.point_error(i, values[i]);
    EXPECT_NEAR(m.to_percent(sum), report["error_percent"].get<double>(), 1e-3);
    // probeplace simplify on the dense set weights by its visibility (Delaunay), and k-nearest,
    // which cannot, says so.
    const std::string simplify = std::string(PROBEPLACE_CLI) + " simplify '" + d + "/dense.vdb' -o '" + d;
    ASSERT_EQ(std::system((simplify + "/again.json' --report '" + d + "/again_report.json' 2> /dev/null").c_str()), 0);
    EXPECT_EQ(json::parse(read_file(d + "/again_report.json"))["settings"]["connectivity"], "delaunay+visibility");
    ASSERT_EQ(std::system((simplify + "/knn.json' --connectivity knn:4 2> '" + d + "/knn_err.txt'").c_str()), 0);
    EXPECT_NE(read_file(d + "/knn_err.txt").find("holds visibility data, which --connectivity knn:4 does not use"),
              std::string::npos);
    // The engine's runtime weights by the exported visibility as the library does.
    EXPECT_LT(engine_against_library(d), 1e-4);
    // With the ground truth as the reference, the surface layer (on by default) and visibility.
    const Result truth = run("--builtin two-rooms --visibility on --reference ground-truth --samples 64 --validation-eps 200 "
                             "--seed 2 --out " + d + "_truth");
    ASSERT_EQ(truth.code, 0) << truth.err;
    const json truth_report = json::parse(read_file(d + "_truth/report.json"));
    EXPECT_EQ(truth_report["settings"]["reference"], "ground-truth");
    EXPECT_GT(truth_report["placement"]["surface_layer"]["added"].get<std::size_t>(), 0u);
    const ProbeSet truth_dense = read_probe_set_vdb(d + "_truth/dense.vdb");
    EXPECT_EQ(truth_dense.reference.size(), truth_dense.evaluation_points.size() * truth_dense.row());
    EXPECT_EQ(truth_dense.visibility.size(), truth_dense.positions.size() * kVisibilityFloats);
    // Options that cannot combine are refused, naming both.
    const Result knn = run("--builtin two-rooms --visibility on --connectivity knn:4 --samples 64 --out " + root() + "/visibility_knn");
    EXPECT_EQ(knn.code, 2);
    EXPECT_NE(knn.err.find("--visibility on needs --connectivity delaunay"), std::string::npos) << knn.err;
    EXPECT_TRUE(files_in(root() + "/visibility_knn").empty());
    const Result bad = run("--builtin two-rooms --visibility maybe --out " + root() + "/visibility_bad");
    EXPECT_EQ(bad.code, 2);
    EXPECT_NE(bad.err.find("--visibility: unknown value \"maybe\""), std::string::npos) << bad.err;
}

// A glTF level runs directly, with the default volumes: the shared Cornell box converted by
// assimp gives the dense set and the kept count that its OBJ, listed in a scene file, gives.
TEST(Run, AGltfFileRunsDirectlyAsItsObjDoes) {
    const std::string obj = std::string(PROBEPLACE_SHARED_SCENES_DIR) + "/cornell-box/CornellBox-Original.obj";
    if (!std::ifstream(obj)) GTEST_SKIP() << "../shared/scenes is absent";
    const std::string gltf = root() + "/cornell.gltf";
    ASSERT_EQ(std::system(("assimp export " + obj + " " + gltf + " -fgltf2 > /dev/null 2>&1").c_str()), 0) << "assimp (assimp-utils)";
    {
        std::ofstream scene(root() + "/cornell_obj.json");
        scene << R"({"meshes": [{"file": ")" << obj << R"("}]})";
    }
    const std::string args = " --spacing 0.3 --samples 128 --eps 300 --validation-eps 100 --seed 4 --out ";
    const Result a = run(gltf + args + root() + "/from_gltf");
    ASSERT_EQ(a.code, 0) << a.err;
    const Result b = run(root() + "/cornell_obj.json" + args + root() + "/from_obj");
    ASSERT_EQ(b.code, 0) << b.err;
    const ProbeSet da = read_probe_set_vdb(root() + "/from_gltf/dense.vdb"), db = read_probe_set_vdb(root() + "/from_obj/dense.vdb");
    ASSERT_EQ(da.positions.size(), db.positions.size());
    for (std::size_t i = 0; i < da.positions.size(); ++i) EXPECT_LT(glm::distance(da.positions[i], db.positions[i]), 1e-4f) << i;
    const json ra = json::parse(read_file(root() + "/from_gltf/report.json"));
    const json rb = json::parse(read_file(root() + "/from_obj/report.json"));
    EXPECT_EQ(ra["scene"], gltf);
    EXPECT_EQ(ra["kept_probes"], rb["kept_probes"]);
}
