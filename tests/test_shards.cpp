// Sharded bakes: shard arithmetic and the join's checks against brute force, and the tool end to
// end: `probeplace bake` whole and in shards, `merge` (value for value the whole bake's field),
// `run --dense` (the same probes.json as a run that bakes), and bad input (a missing,
// duplicated, mismatched or damaged shard; a dense.vdb of other settings) refused with exit 2,
// the file named and nothing written.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <sys/wait.h>
#include <sys/stat.h>

#include "probeplace/core.hpp"
#include "probeplace/io/probe_set.hpp"
#include "probeplace/vdb.hpp"
#include "cli_harness.hpp"

using namespace probeplace;

namespace {

std::string root() {
    static const std::string d = probeplace_test::scratch_folder("probeplace_shard_test");
    return d;
}

using Result = probeplace_test::ToolResult;
Result tool(const std::string& args) { return probeplace_test::run_tool(PROBEPLACE_CLI, args, root()); }

bool exists(const std::string& path) {
    struct stat st;
    return ::stat(path.c_str(), &st) == 0;
}

// Small, with every per-probe output a bake has: virtual offsets, visibility, adaptive samples.
const std::string kSetup = "--builtin cornell-box --spacing 0.3 --samples 256 --noise-target 3 --virtual-offset "
                           "--visibility on --eps 600 --validation-eps 200 --seed 5";

/// The whole bake, and its three shards merged (given in another order).
struct Bakes {
    std::string whole, merged, shards;
};
const Bakes& bakes() {
    static const Bakes b = [] {
        Bakes out{root() + "/whole/dense.vdb", root() + "/merged.vdb", root() + "/parts"};
        Result r = tool("bake " + kSetup + " --threads 2 --out " + root() + "/whole");
        EXPECT_EQ(r.code, 0) << r.err;
        for (int k = 0; k < 3; ++k) {
            // Each shard with another thread count: the bits do not depend on it.
            r = tool("bake " + kSetup + " --threads " + std::to_string(1 + k % 2) + " --shard " + std::to_string(k) + "/3 --out " + out.shards);
            EXPECT_EQ(r.code, 0) << r.err;
        }
        r = tool("merge " + out.shards + "/shard-2-of-3.vdb " + out.shards + "/shard-0-of-3.vdb " + out.shards +
                 "/shard-1-of-3.vdb -o " + out.merged);
        EXPECT_EQ(r.code, 0) << r.err;
        return out;
    }();
    return b;
}

BakeShard shard(std::uint32_t k, std::uint32_t n, std::size_t probes, std::size_t points) {
    BakeShard s;
    s.source = "s" + std::to_string(k);
    s.fingerprint = "f";
    s.settings = "{}";
    s.encoding = "sh2";
    s.row = 12;
    s.shard = {k, n};
    s.probe_total = probes;
    s.point_total = points;
    s.probe_items = s.shard.items(probes);
    s.point_items = s.shard.items(points);
    for (const auto i : s.probe_items) {
        s.probes.positions.push_back(glm::vec3(float(i), 0, 0));
        for (int c = 0; c < 12; ++c) s.probes.coefficients.push_back(float(i) + 0.01f * c);
        s.probes.noise.push_back(0.001f * i);
        s.probes.validity.push_back(0.0f);
        s.probes.valid.push_back(i % 5 != 0);
        s.probes.offset.push_back(0);
        s.probes.samples.push_back(100 + i);
    }
    s.probes.rays = 10;
    for (const auto i : s.point_items) {
        s.points.push_back(glm::vec3(0, float(i), 0));
        for (int c = 0; c < 12; ++c) s.truth.push_back(-float(i) - 0.01f * c);
    }
    return s;
}

/// Two bakes' dense.vdb hold the same field: every value of probes, EPs and validation EPs.
void expect_same_field(const std::string& a_path, const std::string& b_path) {
    FieldExtras a, b;
    a.metadata_key = b.metadata_key = "probeplace_bake";
    const ProbeSet x = read_probe_set_vdb(a_path, a), y = read_probe_set_vdb(b_path, b);
    ASSERT_GT(x.positions.size(), 100u);
    EXPECT_EQ(y.positions, x.positions);
    EXPECT_EQ(y.coefficients, x.coefficients);
    EXPECT_EQ(y.noise, x.noise);
    EXPECT_EQ(y.invalid, x.invalid);
    EXPECT_EQ(y.visibility, x.visibility);
    EXPECT_EQ(y.evaluation_points, x.evaluation_points);
    EXPECT_EQ(y.reference, x.reference);
    EXPECT_EQ(b.held_out, a.held_out);
    EXPECT_EQ(b.held_out_reference, a.held_out_reference);
    EXPECT_EQ(nlohmann::json::parse(a.metadata)["fingerprint"], nlohmann::json::parse(b.metadata)["fingerprint"]);
}

}  // namespace

TEST(Shards, SpecsPartitionTheItemsAndParseOnlyKOfN) {
    for (std::uint32_t n : {1u, 2u, 3u, 7u})
        for (std::size_t total : {0u, 1u, 5u, 22u}) {
            std::vector<int> seen(total, 0);
            for (std::uint32_t k = 0; k < n; ++k) {
                const auto items = ShardSpec{k, n}.items(total);
                EXPECT_TRUE(std::is_sorted(items.begin(), items.end()));
                for (const auto i : items) {
                    ++seen[i];
                    EXPECT_EQ(i % n, k);
                }
                // Balanced: sizes differ by at most one.
                EXPECT_LE(items.size(), total / n + 1);
                EXPECT_GE(items.size(), total / n);
            }
            for (const int c : seen) EXPECT_EQ(c, 1);
        }
    EXPECT_EQ(ShardSpec::parse("3/4", "--shard").index, 3u);
    EXPECT_EQ(ShardSpec::parse("0/1", "--shard").count, 1u);
    for (const char* bad : {"4/4", "1", "/3", "1/", "-1/3", "a/b", "1/0", "0/70000", "1/3/5", " 1/3", "1 /3", "99999999999/3"})
        EXPECT_THROW(ShardSpec::parse(bad, "--shard"), InputError) << bad;
}

TEST(Shards, JoinRestoresTheOrderAndRefusesWhatIsNotOneBake) {
    std::vector<BakeShard> parts = {shard(2, 3, 22, 8), shard(0, 3, 22, 8), shard(1, 3, 22, 8)};
    const JoinedBake j = join_shards(parts);
    ASSERT_EQ(j.probes.size(), 22u);
    for (std::size_t i = 0; i < 22; ++i) {
        EXPECT_EQ(j.probes.positions[i].x, float(i));
        EXPECT_EQ(j.probes.coefficients[i * 12 + 11], float(i) + 0.11f);
        EXPECT_EQ(j.probes.valid[i], i % 5 != 0);
        EXPECT_EQ(j.probes.samples[i], 100 + i);
    }
    for (std::size_t i = 0; i < 8; ++i) {
        EXPECT_EQ(j.points[i].y, float(i));
        EXPECT_EQ(j.truth[i * 12], -float(i));
    }
    EXPECT_EQ(j.probes.rays, 30u);
    const auto refused = [](std::vector<BakeShard> v, const std::string& names) {
        try {
            join_shards(v);
            ADD_FAILURE() << "accepted";
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(names), std::string::npos) << e.what();
        }
    };
    refused({parts[0], parts[1]}, "shard 1/3 is missing");
    refused({parts[0], parts[1], parts[2], parts[1]}, "s0: shard 0/3 is given twice");
    auto other = parts;
    other[1].fingerprint = "g";
    refused(other, "s0: not a shard of the same bake as s2");
    other = parts;
    other[2].settings = "{\"--seed\":2}";
    refused(other, "s1: not a shard of the same bake");
    other = parts;
    other[0].probe_items.pop_back();
    refused(other, "s2: its probes are not shard 2/3's share");
    refused({}, "no shards");
}

TEST(Shards, MergedShardsAreTheWholeBakeValueForValue) {
    const Bakes& b = bakes();
    expect_same_field(b.whole, b.merged);
    FieldExtras a, m;
    a.metadata_key = m.metadata_key = "probeplace_bake";
    const ProbeSet whole = read_probe_set_vdb(b.whole, a);
    read_probe_set_vdb(b.merged, m);
    EXPECT_FALSE(whole.visibility.empty());
    EXPECT_EQ(a.held_out.size(), 200u);
    const auto ma = nlohmann::json::parse(a.metadata), mm = nlohmann::json::parse(m.metadata);
    EXPECT_EQ(ma["fingerprint"], mm["fingerprint"]);
    EXPECT_EQ(ma["settings"], mm["settings"]);
    EXPECT_EQ(mm["bake"]["shards"], 3);
    EXPECT_GT(ma["bake"]["virtual_offsets"].get<int>(), 0);  // the offset path is covered
    for (const char* key : {"rays", "mean_noise", "dropped_invalid", "virtual_offsets", "samples_per_probe"})
        EXPECT_EQ(ma["bake"][key], mm["bake"][key]) << key;
    // A shard is a probe field too: VDB tools and probeplace read its probes.
    const ProbeSet part = read_probe_set_vdb(b.shards + "/shard-1-of-3.vdb");
    EXPECT_EQ(part.source_indices.size(), part.positions.size());
    EXPECT_EQ(part.source_indices.front(), 1u);
}

TEST(Shards, RunFromTheMergedBakeGivesTheRunsProbes) {
    const Bakes& b = bakes();
    const std::string run = "run " + kSetup + " --tolerance 3";
    Result r = tool(run + " --out " + root() + "/baked");
    ASSERT_EQ(r.code, 0) << r.err;
    r = tool(run + " --dense " + b.merged + " --out " + root() + "/continued");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(read_file(root() + "/continued/probes.json"), read_file(root() + "/baked/probes.json"));
    const auto report = nlohmann::json::parse(read_file(root() + "/continued/report.json"));
    EXPECT_EQ(report["bake"]["from"], b.merged);
    EXPECT_EQ(report["bake"]["shards"], 3);
    // simplify reads it as the dense set it is.
    r = tool("simplify " + b.merged + " --tolerance 3 -o " + root() + "/simplified.json");
    EXPECT_EQ(r.code, 0) << r.err;
}

TEST(Shards, BadShardsAndMismatchedBakesAreRefusedAndNothingIsWritten) {
    const Bakes& b = bakes();
    const std::string s0 = b.shards + "/shard-0-of-3.vdb", s1 = b.shards + "/shard-1-of-3.vdb", s2 = b.shards + "/shard-2-of-3.vdb";
    const std::string out = root() + "/refused.vdb";
    const auto refused = [&](const std::string& args, const std::string& names) {
        const Result r = tool(args);
        EXPECT_EQ(r.code, 2) << args << "\n" << r.err;
        EXPECT_NE(r.err.find(names), std::string::npos) << args << "\n" << r.err;
        EXPECT_FALSE(exists(out)) << args;
    };
    refused("merge " + s0 + " " + s2 + " -o " + out, "shard 1/3 is missing");
    refused("merge " + s0 + " " + s1 + " " + s2 + " " + s1 + " -o " + out, s1 + ": shard 1/3 is given twice");
    // A shard of another bake: another seed.
    Result r = tool("bake " + std::string(kSetup).replace(kSetup.find("--seed 5"), 8, "--seed 6") + " --shard 1/3 --out " + root() + "/other");
    ASSERT_EQ(r.code, 0) << r.err;
    refused("merge " + s0 + " " + root() + "/other/shard-1-of-3.vdb " + s2 + " -o " + out,
            root() + "/other/shard-1-of-3.vdb: not a shard of the same bake as " + s0 + ": it was baked with --seed 6");
    // Damaged: cut short.
    {
        const std::string bytes = read_file(s1);
        std::ofstream(root() + "/cut.vdb", std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
    }
    refused("merge " + s0 + " " + root() + "/cut.vdb " + s2 + " -o " + out, root() + "/cut.vdb");
    // A probe field that is no shard.
    refused("merge " + s0 + " " + b.whole + " " + s2 + " -o " + out, b.whole + ": grid \"probes\": no metadata \"probeplace_shard\"");
    // The output may not be one of the shards.
    const std::string before = read_file(s2);
    r = tool("merge " + s0 + " " + s1 + " " + s2 + " -o " + s2);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_EQ(read_file(s2), before);
    refused("bake --builtin cornell-box --shard 3/3 --out " + root() + "/never", "--shard: expected K/N");
    EXPECT_FALSE(exists(root() + "/never/shard-3-of-3.vdb"));
    // run --dense with setup options other than the bake's: named, nothing written.
    r = tool("run " + std::string(kSetup).replace(kSetup.find("--spacing 0.3"), 13, "--spacing 0.25") + " --dense " + b.merged +
             " --out " + root() + "/mismatch");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(b.merged + ": --dense: it was baked with --spacing 0.3, this command has --spacing 0.25"), std::string::npos) << r.err;
    EXPECT_FALSE(exists(root() + "/mismatch/probes.json"));
    // Another scene with the same options: the fingerprint tells.
    r = tool("run " + std::string(kSetup).replace(kSetup.find("cornell-box"), 11, "two-rooms") + " --dense " + b.merged + " --out " +
             root() + "/mismatch");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(b.merged + ": --dense: it was baked with --builtin \"cornell-box\""), std::string::npos) << r.err;
}

// The GNU parallel runner on this machine's workers (-S :): four shards, one that fails on its
// first attempt (a worker that drops out) and is retried, then merged: the whole bake's field.
TEST(Runners, GnuParallelOnLocalWorkersRetriesAndGivesTheWholeBake) {
    if (std::system("command -v parallel > /dev/null") != 0) GTEST_SKIP() << "GNU parallel is not installed";
    const std::string dir = root() + "/parallel";
    // A worker whose first run of shard 2 fails, as a host that drops out would.
    const std::string flaky = root() + "/flaky-probeplace";
    {
        std::ofstream f(flaky);
        f << "#!/bin/sh\ncase \"$*\" in *'--shard 2/4'*) [ -f '" << root() << "/failed-once' ] || { touch '" << root()
          << "/failed-once'; exit 1; } ;; esac\nexec '" << PROBEPLACE_CLI << "' \"$@\"\n";
    }
    ASSERT_EQ(std::system(("chmod +x '" + flaky + "'").c_str()), 0);
    const Result r = probeplace_test::run_tool("PROBEPLACE='" + flaky + "' " PROBEPLACE_SOURCE_DIR "/scripts/bake-parallel",
                                               "--shards 4 --out " + dir + " -S : --retries 2 -- " + kSetup, root());
    ASSERT_EQ(r.code, 0) << r.err;
    expect_same_field(bakes().whole, dir + "/dense.vdb");
    // Shard 2 failed once and was retried; the job log holds each shard's last attempt, all done.
    EXPECT_TRUE(exists(root() + "/failed-once"));
    std::ifstream log(dir + "/joblog.tsv");
    std::string line;
    std::getline(log, line);
    int attempts = 0, failed = 0;
    while (std::getline(log, line)) {
        ++attempts;
        std::istringstream fields(line);
        std::string seq, host, start, runtime, send, receive, exitval;
        fields >> seq >> host >> start >> runtime >> send >> receive >> exitval;
        failed += exitval != "0";
    }
    EXPECT_EQ(attempts, 4);
    EXPECT_EQ(failed, 0);
    // Bad arguments: exit 2, named.
    const Result bad = probeplace_test::run_tool(PROBEPLACE_SOURCE_DIR "/scripts/bake-parallel", "--shards 0 --out " + dir + " -- " + kSetup, root());
    EXPECT_EQ(bad.code, 2);
    EXPECT_NE(bad.err.find("--shards: expected an integer"), std::string::npos) << bad.err;
    // A shard that fails every time: no merge, no dense.vdb.
    const Result failing = probeplace_test::run_tool("PROBEPLACE=" PROBEPLACE_CLI " " PROBEPLACE_SOURCE_DIR "/scripts/bake-parallel",
                                                     "--shards 2 --out " + root() + "/never -S : --retries 1 -- --builtin nowhere", root());
    EXPECT_NE(failing.code, 0);
    EXPECT_FALSE(exists(root() + "/never/dense.vdb"));
}

// The Slurm runner on a real one-node cluster started for the test (tests/slurm-local): a job
// array of three shards and the dependent merge job give the whole bake's field.
TEST(Runners, SlurmJobArrayOnALocalClusterGivesTheWholeBake) {
    const std::string cluster = root() + "/slurm";
    const int started = std::system((PROBEPLACE_SOURCE_DIR "/tests/slurm-local start '" + cluster + "' > '" + root() + "/slurm-start.txt' 2>&1").c_str());
    if (WIFEXITED(started) && WEXITSTATUS(started) == 77) GTEST_SKIP() << read_file(root() + "/slurm-start.txt");
    ASSERT_EQ(started, 0) << read_file(root() + "/slurm-start.txt");
    struct Stop {
        std::string dir;
        ~Stop() { (void)std::system((PROBEPLACE_SOURCE_DIR "/tests/slurm-local stop '" + dir + "'").c_str()); }
    } stop{cluster};
    const std::string dir = root() + "/slurm-bake";
    const Result r = probeplace_test::run_tool("SLURM_CONF='" + cluster + "/slurm.conf' PROBEPLACE=" PROBEPLACE_CLI " timeout 600 " PROBEPLACE_SOURCE_DIR "/scripts/bake-slurm",
                                               "--shards 3 --out " + dir + " --wait --sbatch '--cpus-per-task=1' -- " + kSetup, root());
    ASSERT_EQ(r.code, 0) << r.err << read_file(dir + "/slurm-merge.log");
    expect_same_field(bakes().whole, dir + "/dense.vdb");
    for (int k = 0; k < 3; ++k) EXPECT_TRUE(exists(dir + "/shard-" + std::to_string(k) + "-of-3.vdb"));
}
