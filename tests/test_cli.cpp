// The probeplace tool end to end: outputs parse and agree with the library; bad input fails
// with a clear message, a non-zero exit and no output file.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sys/stat.h>
#include <thread>
#include <unistd.h>

#include "probeplace/io/probe_set.hpp"
#include "probeplace/knn.hpp"
#include "probeplace/vdb.hpp"

using namespace probeplace;
using nlohmann::json;

namespace {

std::string dir() {
    static const std::string d = [] {
        const std::string p = ::testing::TempDir() + "/probeplace_cli_test_" + std::to_string(::getpid());
        (void)std::system(("rm -rf '" + p + "' && mkdir -p '" + p + "'").c_str());
        return p;
    }();
    return d;
}
std::string path(const std::string& name) { return dir() + "/" + name; }
bool exists(const std::string& p) {
    struct stat st;
    return ::stat(p.c_str(), &st) == 0;
}

struct Result {
    int code;
    std::string err;
};
Result run(const std::string& args) {
    const std::string err = path("stderr.txt");
    const int status = std::system((std::string(PROBEPLACE_CLI) + " " + args + " > /dev/null 2> '" + err + "'").c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read_file(err)};
}
json load(const std::string& p) { return json::parse(read_file(p)); }

void write(const std::string& p, const std::string& text) { std::ofstream(p) << text; }

const std::string& dense() {
    static const std::string p = [] {
        const std::string d = path("dense.json");
        EXPECT_EQ(run("synth -o " + d + " --grid 5,3,5 --points 300 --encoding sh2").code, 0);
        return d;
    }();
    return p;
}

}  // namespace

TEST(Cli, SimplifyWritesAConsistentProbeSetAndReport) {
    for (const std::string conn : {"delaunay", "knn:4"}) {
        const std::string out = path("out_" + conn.substr(0, 3) + ".json"), report = path("report_" + conn.substr(0, 3) + ".json");
        const Result r = run("simplify " + dense() + " -o " + out + " --report " + report + " --criterion chrominance --tolerance 2 --connectivity " + conn);
        ASSERT_EQ(r.code, 0) << r.err;
        const ProbeSet in = read_probe_set(dense()), kept = read_probe_set(out);
        const json rep = load(report);
        EXPECT_EQ(rep["format"], "probeplace/report@1");
        EXPECT_EQ(rep["input_probes"], in.positions.size());
        EXPECT_EQ(rep["kept_probes"], kept.positions.size());
        EXPECT_LT(kept.positions.size(), in.positions.size());
        EXPECT_EQ(rep["removal_order"].size() + kept.positions.size(), in.positions.size());
        EXPECT_EQ(rep["error_after_removal"].size(), rep["removal_order"].size());
        EXPECT_LE(rep["error_percent"].get<double>(), 2.0);
        EXPECT_EQ(rep["stop_reason"], "tolerance");
        for (const char* key : {"settings", "evaluation_points", "validation_points", "timings_s", "peak_memory_bytes", "validation_error_percent"})
            EXPECT_TRUE(rep.contains(key)) << key;
        EXPECT_TRUE(rep["timings_s"].contains("simplify"));
        // Kept probes are bit-identical copies of their source rows.
        ASSERT_EQ(kept.source_indices.size(), kept.positions.size());
        for (std::size_t i = 0; i < kept.positions.size(); ++i) {
            const std::uint32_t s = kept.source_indices[i];
            EXPECT_EQ(kept.positions[i], in.positions[s]);
            for (std::size_t k = 0; k < kept.row(); ++k) EXPECT_EQ(kept.coefficients[i * kept.row() + k], in.coefficients[s * in.row() + k]);
        }
        EXPECT_EQ(kept.tetrahedra.empty(), conn != "delaunay");
        // The report's final error is the error command's answer on the output.
        const std::string err_file = path("err.txt");
        (void)std::system((std::string(PROBEPLACE_CLI) + " error " + out + " --reference " + dense() + " --criterion chrominance --connectivity " + conn + " > " + err_file).c_str());
        double e = -1;
        std::sscanf(read_file(err_file).c_str(), "error_percent %lf", &e);
        EXPECT_NEAR(e, rep["error_percent"].get<double>(), 1e-6);
    }
}

// --refit: the written coefficients are the refit ones, and the error command (a recomputation
// from the output file alone) finds the report's error, within the tolerance, at a count no
// larger than greedy removal's.
TEST(Cli, RefitWritesItsCoefficientsAndTheErrorCommandConfirmsThem) {
    const std::string out = path("refit.json"), report = path("refit_report.json"), greedy = path("greedy.json");
    ASSERT_EQ(run("simplify " + dense() + " -o " + greedy + " --tolerance 2").code, 0);
    const Result r = run("simplify " + dense() + " -o " + out + " --report " + report + " --tolerance 2 --refit");
    ASSERT_EQ(r.code, 0) << r.err;
    const json rep = load(report);
    const ProbeSet kept = read_probe_set(out), in = read_probe_set(dense());
    EXPECT_EQ(rep["settings"]["metric"], "l1");
    EXPECT_EQ(rep["refit"]["refit_count"], kept.positions.size());
    EXPECT_EQ(rep["refit"]["greedy_count"], read_probe_set(greedy).positions.size());
    EXPECT_LE(rep["refit"]["refit_count"].get<std::size_t>(), rep["refit"]["greedy_count"].get<std::size_t>());
    EXPECT_LE(rep["error_percent"].get<double>(), 2.0);
    std::size_t changed = 0;
    for (std::size_t i = 0; i < kept.positions.size(); ++i)
        for (std::size_t k = 0; k < kept.row(); ++k)
            changed += kept.coefficients[i * kept.row() + k] != in.coefficients[kept.source_indices[i] * in.row() + k];
    EXPECT_GT(changed, 0u);
    const std::string err_file = path("refit_err.txt");
    (void)std::system((std::string(PROBEPLACE_CLI) + " error " + out + " --reference " + dense() + " > " + err_file).c_str());
    double e = -1;
    std::sscanf(read_file(err_file).c_str(), "error_percent %lf", &e);
    EXPECT_NEAR(e, rep["error_percent"].get<double>(), 1e-6);
    // Bad values, by name, nothing written.
    for (const auto& [args, needle] : std::vector<std::pair<std::string, std::string>>{
             {" --metric l3", "--metric: expected l1 or l2, got \"l3\""},
             {" --refit --strategy exhaustive", "--refit: works with --strategy queue"}}) {
        const Result bad = run("simplify " + dense() + " -o " + path("never_refit.json") + args);
        EXPECT_EQ(bad.code, 2) << args;
        EXPECT_NE(bad.err.find(needle), std::string::npos) << bad.err;
        EXPECT_FALSE(exists(path("never_refit.json")));
    }
}

TEST(Cli, QueueAndExhaustiveAgree) {
    const std::string small = path("small.json");
    ASSERT_EQ(run("synth -o " + small + " --grid 4,3,4 --points 150").code, 0);
    ASSERT_EQ(run("simplify " + small + " -o " + path("q.json") + " --report " + path("q_report.json") + " --target-fraction 0.5 --tolerance -1").code, 0);
    ASSERT_EQ(run("simplify " + small + " -o " + path("x.json") + " --report " + path("x_report.json") + " --target-fraction 0.5 --tolerance -1 --strategy exhaustive").code, 0);
    EXPECT_EQ(load(path("q_report.json"))["removal_order"], load(path("x_report.json"))["removal_order"]);
}

TEST(Cli, ThreadsDefaultToEveryCoreWithTheOneThreadResult) {
    // Like `run`, `simplify` uses every core unless told otherwise (0 or no --threads), and the
    // result does not depend on the count: the same order, errors and output bytes.
    const std::string in = path("th.json");
    ASSERT_EQ(run("synth -o " + in + " --grid 5,3,5 --points 300").code, 0);
    const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
    const std::string runs[3][2] = {{"", "all"}, {" --threads 0", "zero"}, {" --threads 1", "one"}};
    for (const auto& r : runs) {
        const Result res = run("simplify " + in + " -o " + path("th_" + r[1] + ".json") + " --report " +
                               path("th_" + r[1] + "_report.json") + " --tolerance 1" + r[0]);
        ASSERT_EQ(res.code, 0) << res.err;
    }
    const json all = load(path("th_all_report.json")), zero = load(path("th_zero_report.json")),
               one = load(path("th_one_report.json"));
    EXPECT_EQ(all["settings"]["threads"], cores);
    EXPECT_EQ(zero["settings"]["threads"], cores);
    EXPECT_EQ(one["settings"]["threads"], 1u);
    EXPECT_GT(one["removal_order"].size(), 0u);
    for (const json* r : {&all, &zero}) {
        EXPECT_EQ((*r)["removal_order"], one["removal_order"]);
        EXPECT_EQ((*r)["error_after_removal"], one["error_after_removal"]);
    }
    EXPECT_EQ(read_file(path("th_all.json")), read_file(path("th_one.json")));
    // Out of range: a clear message, no output.
    const Result bad = run("simplify " + in + " -o " + path("th_bad.json") + " --threads 999");
    EXPECT_NE(bad.code, 0);
    EXPECT_NE(bad.err.find("--threads"), std::string::npos) << bad.err;
    EXPECT_FALSE(exists(path("th_bad.json")));
}

TEST(Cli, VdbInputAndOutputMatchTheJsonPath) {
    const std::string json_in = path("rt.json"), vdb_in = path("rt.vdb");
    ASSERT_EQ(run("synth -o " + json_in + " --grid 4,3,4 --points 200 --encoding ambient_cube").code, 0);
    ASSERT_EQ(run("synth -o " + vdb_in + " --grid 4,3,4 --points 200 --encoding ambient_cube").code, 0);
    ASSERT_EQ(run("simplify " + json_in + " -o " + path("rt_out.json") + " --report " + path("rt_j.json")).code, 0);
    const Result r = run("simplify " + vdb_in + " -o " + path("rt_out.vdb") + " --report " + path("rt_v.json"));
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(load(path("rt_j.json"))["removal_order"], load(path("rt_v.json"))["removal_order"]);
    const ProbeSet a = read_probe_set(path("rt_out.json")), b = read_probe_set_vdb(path("rt_out.vdb"));
    EXPECT_EQ(a.positions, b.positions);
    EXPECT_EQ(a.coefficients, b.coefficients);
    EXPECT_EQ(a.source_indices, b.source_indices);
    // A .vdb that is not one fails cleanly.
    write(path("bad.vdb"), "nope");
    const Result bad = run("simplify " + path("bad.vdb") + " -o " + path("never.vdb"));
    EXPECT_NE(bad.code, 0);
    EXPECT_NE(bad.err.find("bad.vdb"), std::string::npos) << bad.err;
    EXPECT_FALSE(exists(path("never.vdb")));
}

TEST(Cli, EvaluateAgreesWithTheLibrary) {
    write(path("points.json"), R"({"format": "probeplace/points@1", "points": [[0.3, 0.4, 0.5], [0.9, 0.9, 0.1], [2, 2, 2]]})");
    ASSERT_EQ(run("evaluate " + dense() + " --points " + path("points.json") + " -o " + path("values.json") + " --directions 8").code, 0);
    const json v = load(path("values.json"));
    const ProbeSet in = read_probe_set(dense());
    DelaunayConnectivity c;
    c.build(in.positions.data(), in.positions.size());
    const std::vector<glm::vec3> pts = {{0.3f, 0.4f, 0.5f}, {0.9f, 0.9f, 0.1f}, {2, 2, 2}};
    c.attach_points(pts.data(), pts.size());
    std::vector<SH2::Coefficients> probes(in.positions.size());
    for (std::size_t i = 0; i < probes.size(); ++i)
        for (int k = 0; k < 4; ++k) probes[i][k] = {in.coefficients[i * 12 + 3 * k], in.coefficients[i * 12 + 3 * k + 1], in.coefficients[i * 12 + 3 * k + 2]};
    const auto expected = interpolate_points<SH2>(c, probes.data());
    ASSERT_EQ(v["coefficients"].size(), 3u);
    EXPECT_EQ(v["directions"].size(), 8u);
    for (int e = 0; e < 3; ++e) {
        for (int k = 0; k < 4; ++k) EXPECT_FLOAT_EQ(v["coefficients"][e][3 * k + 1].get<float>(), expected[e][k].y);
        const auto d = v["directions"][2];
        const glm::vec3 irr = irradiance<SH2>(expected[e], glm::dvec3(d[0], d[1], d[2]));
        EXPECT_NEAR(v["irradiance"][e][2][0].get<double>(), irr.x, 1e-5);
    }
}

// Average mode writes one sample per point: the sphere mean of radiance, c0 Y0 (Y0 =
// 1/(2 sqrt(pi))), and irradiance pi times it, from the point's own interpolated coefficients.
TEST(Cli, EvaluateInAverageModeWritesTheSphereMeans) {
    write(path("points_avg.json"), R"({"format": "probeplace/points@1", "points": [[0.3, 0.4, 0.5], [0.7, 0.2, 0.6]]})");
    ASSERT_EQ(run("evaluate " + dense() + " --points " + path("points_avg.json") + " -o " + path("values_avg.json") +
                  " --directions average").code, 0);
    const json v = load(path("values_avg.json"));
    EXPECT_EQ(v["directions"], "average");
    ASSERT_EQ(v["radiance"].size(), 2u);
    const double y0 = 0.5 / std::sqrt(3.14159265358979323846);
    for (int e = 0; e < 2; ++e) {
        ASSERT_EQ(v["radiance"][e].size(), 1u);
        ASSERT_EQ(v["irradiance"][e].size(), 1u);
        for (int ch = 0; ch < 3; ++ch) {
            const double c0 = v["coefficients"][e][ch].get<double>();
            EXPECT_NEAR(v["radiance"][e][0][ch].get<double>(), c0 * y0, 1e-6 * (1 + std::fabs(c0)));
            EXPECT_NEAR(v["irradiance"][e][0][ch].get<double>(), c0 * y0 * 3.14159265358979323846, 1e-5 * (1 + std::fabs(c0)));
        }
    }
}

// evaluate writes radiance and irradiance unweighted: the metric's weighting options would
// change nothing, so they are refused by name instead of ignored.
TEST(Cli, EvaluateRefusesOptionsWithNoEffect) {
    write(path("points_ref.json"), R"({"format": "probeplace/points@1", "points": [[0.3, 0.4, 0.5]]})");
    for (const std::string option : {"--criterion chrominance", "--weights 1,0,0", "--quantity radiance"}) {
        const Result r = run("evaluate " + dense() + " --points " + path("points_ref.json") + " -o " + path("never_values.json") +
                             " " + option);
        EXPECT_EQ(r.code, 2) << option;
        EXPECT_NE(r.err.find(option.substr(0, option.find(' '))), std::string::npos) << r.err;
        EXPECT_NE(r.err.find("no effect"), std::string::npos) << r.err;
        EXPECT_FALSE(exists(path("never_values.json")));
    }
}

// Options that would change nothing are refused by name, exit 2, nothing written.
TEST(Cli, OptionsWithNoEffectAreRefused) {
    const std::string out = path("never_refused.json");
    const std::vector<std::pair<std::string, std::string>> cases = {
        {"simplify " + dense() + " -o " + out + " --strategy exhaustive --mode lazy", "--mode"},
        {"simplify " + dense() + " -o " + out + " --strategy exhaustive --threads 2", "--threads"},
        {"simplify " + dense() + " -o " + out + " --weights 1,0,0 --criterion chrominance", "--criterion"},
        {"error " + dense() + " --reference " + dense() + " --weights 1,0,0 --criterion luminance", "--criterion"},
        {"run --builtin cornell-box --out " + path("never_run") + " --positions " + dense(), "--positions"},
        {"run --builtin cornell-box --out " + path("never_run") + " --walkable-band 0.1,0.5", "--walkable-band"},
    };
    for (const auto& [args, option] : cases) {
        const Result r = run(args);
        EXPECT_EQ(r.code, 2) << args;
        EXPECT_NE(r.err.find(option + ": has no effect"), std::string::npos) << args << ": " << r.err;
    }
    EXPECT_FALSE(exists(out));
    EXPECT_FALSE(exists(path("never_run")));
}

TEST(Cli, KNearestWithAnyKMatchesTheLibrarysClassForThatK) {
    // The tool compiles one k-nearest class for every k; its removal order must be that of
    // KNearestConnectivity<3> (the EPs in the tool's spatial order, as the library's caller).
    const ProbeSet in = read_probe_set(dense());
    ASSERT_EQ(run("simplify " + dense() + " -o " + path("k3.json") + " --report " + path("k3_report.json") +
                  " --connectivity knn:3 --target-fraction 0.4 --tolerance -1 --directions 16").code, 0);
    const auto order = spatial_order(in.evaluation_points.data(), in.evaluation_points.size());
    std::vector<glm::vec3> points;
    for (const auto e : order) points.push_back(in.evaluation_points[e]);
    KNearestConnectivity<3> c;
    c.build(in.positions.data(), in.positions.size());
    c.attach_points(points.data(), points.size());
    std::vector<SH2::Coefficients> probes(in.positions.size());
    for (std::size_t i = 0; i < probes.size(); ++i)
        for (int k = 0; k < 4; ++k) probes[i][k] = {in.coefficients[i * 12 + 3 * k], in.coefficients[i * 12 + 3 * k + 1], in.coefficients[i * 12 + 3 * k + 2]};
    const auto ref = interpolate_points<SH2>(c, probes.data());
    MetricSettings ms;
    ms.weights = MetricWeights::luminance_preset();  // the tool's default criterion
    ms.directions = 16;
    Metric<SH2> metric(ms);
    metric.set_reference(ref.data(), ref.size());
    SimplifySettings ss;
    ss.target_fraction = 0.4;
    ss.tolerance_percent = -1;
    const RemovalRecord expected = Simplifier<SH2, KNearestConnectivity<3>>(c, probes.data(), metric).run(ss);
    const json rep = load(path("k3_report.json"));
    EXPECT_EQ(rep["removal_order"].get<std::vector<std::uint32_t>>(), expected.order);
    EXPECT_NEAR(rep["error_after_removal"].back().get<double>(), expected.error_after.back(), 1e-9);
}

TEST(Cli, BadInputFailsCleanlyWithoutOutput) {
    const json good = load(dense());
    auto variant = [&](const std::string& name, const std::function<void(json&)>& edit) {
        json j = good;
        edit(j);
        write(path(name), j.dump());
        return path(name);
    };
    struct Case { std::string file, expect; };
    std::vector<Case> cases = {
        {path("missing.json"), "missing.json: cannot open"},
        {variant("lengths.json", [](json& j) { j["coefficients"].erase(0); }), "/coefficients: has 74 rows but there are 75 positions"},
        {variant("count.json", [](json& j) { j["coefficients"][3].erase(0); }), "/coefficients/3: has 11 values"},
        {variant("dup.json", [](json& j) { j["positions"][7] = j["positions"][2]; }), "/positions/7: duplicate position"},
        {variant("pinned.json", [](json& j) { j["pinned"] = {80}; }), "/pinned/0: probe index 80 is out of range"},
        {variant("flat.json", [&good](json& j) { for (auto& p : j["positions"]) p[2] = 0.5; j["positions"] = json::array({{0, 0, 0.5}, {1, 0, 0.5}, {0, 1, 0.5}, {1, 1, 0.5}, {2, 1, 0.5}});
                                            j["coefficients"] = json::array(); for (int i = 0; i < 5; ++i) j["coefficients"].push_back(good["coefficients"][i]); }),
         "non-coplanar"},
        {variant("noeps.json", [](json& j) { j.erase("evaluation_points"); }), "/evaluation_points: missing"},
        {variant("visibility_texels.json", [](json& j) {
             j["visibility"] = {{"format", "probeplace/visibility@1"}, {"texels", 16}, {"moments", json::array()}};
         }),
         "visibility_texels.json: /visibility/texels: expected 8"},
        {variant("visibility_version.json", [](json& j) {
             j["visibility"] = {{"format", "probeplace/visibility@9"}, {"texels", 8}, {"moments", json::array()}};
         }),
         "visibility_version.json: /visibility/format"},
        {variant("visibility_rows.json", [](json& j) {
             j["visibility"] = {{"format", "probeplace/visibility@1"}, {"texels", 8}, {"moments", json::array({json::array({1.0})})}};
         }),
         "visibility_rows.json: /visibility/moments: has 1 rows but there are 75 positions"},
    };
    write(path("nan.json"), std::string(read_file(dense())).replace(read_file(dense()).find("[["), 2, "[[1e999,"));
    cases.push_back({path("nan.json"), "nan.json"});
    for (const auto& c : cases) {
        const std::string out = path("should_not_exist.json");
        const Result r = run("simplify " + c.file + " -o " + out);
        EXPECT_EQ(r.code, 2) << c.file;
        EXPECT_NE(r.err.find(c.expect), std::string::npos) << "expected \"" << c.expect << "\" in: " << r.err;
        EXPECT_FALSE(exists(out)) << c.file;
    }
    // An old output stays untouched when a run fails.
    write(path("old.json"), "old contents");
    EXPECT_NE(run("simplify " + path("lengths.json") + " -o " + path("old.json")).code, 0);
    EXPECT_EQ(read_file(path("old.json")), "old contents");
    // Bad arguments.
    EXPECT_NE(run("simplify " + dense() + " -o " + path("o.json") + " --criterion sparkle").code, 0);
    for (const char* conn : {"knn:0", "knn:9", "knn:", "knn:4x", "delaunay2"})
        EXPECT_NE(run("simplify " + dense() + " -o " + path("o.json") + " --connectivity " + conn).code, 0) << conn;
    EXPECT_NE(run("simplify " + dense() + " -o " + path("o.json") + " --directions 0").code, 0);
    EXPECT_FALSE(exists(path("o.json")));
}

TEST(Cli, SimplifyWarnsWhenTheValidationErrorIsPastTheTolerance) {
    // 12 EPs in one corner of a 6x3x6 grid: the tolerance holds there and nowhere else.
    const std::string sparse = path("sparse.json"), out = path("sparse_out.json"), report = path("sparse_report.json");
    ASSERT_EQ(run("synth -o " + sparse + " --grid 6,3,6 --points 12 --encoding sh2 --seed 4").code, 0);
    json d = load(sparse);
    for (auto& p : d["evaluation_points"]) p = {0.1 * p[0].get<double>(), 0.1 * p[1].get<double>(), 0.1 * p[2].get<double>()};
    write(sparse, d.dump());
    // Validation points over the whole grid, from synth's own scatter of a larger set.
    ASSERT_EQ(run("synth -o " + path("spread.json") + " --grid 6,3,6 --points 400 --encoding sh2 --seed 5").code, 0);
    json v = {{"format", "probeplace/points@1"}, {"points", load(path("spread.json"))["evaluation_points"]}};
    write(path("spread_points.json"), v.dump());
    const Result r = run("simplify " + sparse + " -o " + out + " --report " + report + " --validation " + path("spread_points.json"));
    ASSERT_EQ(r.code, 0) << r.err;
    const json rep = load(report);
    ASSERT_GT(rep["validation_error_percent"].get<double>(), 3.25);
    EXPECT_NE(r.err.find("warning: the error at --validation " + path("spread_points.json")), std::string::npos) << r.err;
    // Enough EPs: no warning.
    const Result fine = run("simplify " + path("spread.json") + " -o " + path("spread_out.json") + " --validation " + path("spread_points.json"));
    ASSERT_EQ(fine.code, 0) << fine.err;
    EXPECT_EQ(fine.err.find("warning"), std::string::npos) << fine.err;
}
