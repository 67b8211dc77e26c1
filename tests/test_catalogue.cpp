// The hostile-input catalogue, generated: every JSON field of every JSON input mutated in the
// ways that break readers (removed, null, a string, a negative number, past float range, an
// array, an object, a boolean), every text mesh and MTL cut and corrupted, and every option of
// every command given values that are not numbers, not finite or out of range. The property
// each case must keep is the tool's promise, not a hand-written expected answer:
//   - exit 0 (the mutation left a valid input) with every output written, or
//   - exit 2 with a message that names the file (or the option), and no output at all;
//   - never another exit code (a crash, an internal error), and the inputs unchanged.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <tuple>
#include <sys/wait.h>
#include <unistd.h>

#include <dirent.h>
#include <nlohmann/json.hpp>

#include "probeplace/core/probe_set.hpp"
#include "probeplace/io/probe_set.hpp"
#include "probeplace/scene.hpp"

using namespace probeplace;
using nlohmann::json;

namespace {

/// The files a successful `probeplace run` writes (dense.vdb, probes.json, .vdb, .ply, report.json,
/// three PNGs, viewer.html, summary.txt).
constexpr std::size_t kRunFiles = 10;

std::string root() {
    static const std::string d = [] {
        const std::string p = ::testing::TempDir() + "/probeplace_catalogue_" + std::to_string(::getpid());
        (void)std::system(("rm -rf '" + p + "' && mkdir -p '" + p + "'").c_str());
        return p;
    }();
    return d;
}
std::string at(const std::string& name) { return root() + "/" + name; }
void write(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

int run_tool(const std::string& args, std::string& err) {
    const std::string e = at("stderr.txt");
    // A hang is a finding too: past 300 s the case is killed (exit 137 fails it).
    const int status = std::system(("timeout -s KILL 300 " + std::string(PROBEPLACE_CLI) + " " + args + " > /dev/null 2> '" + e + "'").c_str());
    err = read_file(e);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::size_t files_in(const std::string& dir) {
    std::size_t n = 0;
    if (DIR* d = ::opendir(dir.c_str())) {
        while (const dirent* e = ::readdir(d)) n += std::string(e->d_name) != "." && std::string(e->d_name) != "..";
        ::closedir(d);
    }
    return n;
}

struct Tally {
    int cases = 0, accepted = 0, refused = 0;
};

/// One case: `args` runs the tool with its outputs in `out` (a fresh folder); `names` must appear
/// in a refusal; `complete` is the file count of a successful run.
void check_case(const std::string& what, const std::string& args, const std::string& out, const std::string& names,
                std::size_t complete, Tally& tally, const std::vector<std::string>& inputs = {}) {
    (void)std::system(("rm -rf '" + out + "' && mkdir -p '" + out + "'").c_str());
    std::vector<std::string> before;
    for (const auto& i : inputs) before.push_back(read_file(i));
    std::string err;
    const int code = run_tool(args, err);
    ++tally.cases;
    if (code == 0) {
        ++tally.accepted;
        EXPECT_EQ(files_in(out), complete) << what << ": a successful run must write every output\n" << args;
    } else {
        ++tally.refused;
        EXPECT_EQ(code, 2) << what << ": exit " << code << " (only 0 or 2 are allowed)\n" << args << "\n" << err;
        EXPECT_NE(err.find(names), std::string::npos) << what << ": the message must name " << names << "\n" << err;
        EXPECT_EQ(files_in(out), 0u) << what << ": a refusal must write nothing\n" << err;
        EXPECT_EQ(err.find("internal error"), std::string::npos) << what << "\n" << err;
    }
    for (std::size_t i = 0; i < inputs.size(); ++i) EXPECT_EQ(read_file(inputs[i]), before[i]) << what << " changed an input";
}

/// Every JSON pointer of `doc` down to the first element of each array (a long array's other
/// elements are like its first).
void pointers(const json& doc, const std::string& here, std::vector<std::string>& out) {
    if (doc.is_object()) {
        for (auto it = doc.begin(); it != doc.end(); ++it) {
            const std::string p = here + "/" + it.key();
            out.push_back(p);
            pointers(it.value(), p, out);
        }
    } else if (doc.is_array() && !doc.empty()) {
        out.push_back(here + "/0");
        pointers(doc[0], here + "/0", out);
    }
}

/// The JSON mutations: each returns the document's text with the value at `pointer` changed.
/// Numbers past double range are written as text (JSON allows 1e999 as a token).
std::vector<std::pair<std::string, std::function<std::string(json, const json::json_pointer&)>>> mutations() {
    const auto set = [](const json& v) {
        return [v](json d, const json::json_pointer& p) {
            d[p] = v;
            return d.dump();
        };
    };
    const auto text_number = [](const std::string& token) {
        return [token](json d, const json::json_pointer& p) {
            d[p] = "@@NUMBER@@";
            std::string s = d.dump();
            s.replace(s.find("\"@@NUMBER@@\""), 12, token);
            return s;
        };
    };
    return {
        {"removed", [](json d, const json::json_pointer& p) {
             const json::json_pointer parent = p.parent_pointer();
             if (d[parent].is_object()) d[parent].erase(p.back());
             else d[parent].erase(d[parent].begin() + std::stoi(p.back()));
             return d.dump();
         }},
        {"null", set(nullptr)},
        {"a string", set("x")},
        {"-1", set(-1)},
        {"1e300", text_number("1e300")},
        {"1e999", text_number("1e999")},
        {"an array", set(json::array({1, 2}))},
        {"an object", set(json::object({{"a", 1}}))},
        {"true", set(true)},
    };
}

}  // namespace

// probeplace/probes@1 through simplify (and as --reference of error), and points@1 through
// evaluate: every field, nine mutations each.
TEST(Catalogue, EveryFieldOfTheJsonInputsMutated) {
    std::string err;
    const std::string dense_path = at("dense.json");
    ASSERT_EQ(run_tool("synth -o " + dense_path + " --grid 3,3,3 --points 60 --encoding sh2", err), 0) << err;
    ProbeSet dense = read_probe_set(dense_path);
    dense.pinned = {0};
    dense.noise.assign(dense.positions.size(), 0.01f);
    dense.source_indices.resize(dense.positions.size());
    for (std::size_t i = 0; i < dense.positions.size(); ++i) dense.source_indices[i] = static_cast<std::uint32_t>(i);
    const json probes = probe_set_json(dense);
    const json points = {{"format", "probeplace/points@1"}, {"points", {{0.5, 0.5, 0.5}, {0.2, 0.3, 0.4}}}};
    Tally tally;
    const std::string out = at("out");
    for (const auto& [label, doc, command] :
         {std::tuple<std::string, json, std::string>{"probes", probes, "simplify"}, {"points", points, "evaluate"}}) {
        std::vector<std::string> ptrs;
        pointers(doc, "", ptrs);
        for (const std::string& ptr : ptrs)
            for (const auto& [how, mutate] : mutations()) {
                const std::string file = at(label + ".json");
                write(file, mutate(doc, json::json_pointer(ptr)));
                const std::string args = command == "simplify"
                                             ? "simplify " + file + " -o " + out + "/o.json --report " + out + "/r.json"
                                             : "evaluate " + dense_path + " --points " + file + " -o " + out + "/v.json";
                check_case(label + " " + ptr + " " + how, args, out, label + ".json", command == "simplify" ? 2u : 1u, tally,
                           {file, dense_path});
            }
    }
    std::printf("JSON catalogue: %d cases, %d accepted, %d refused\n", tally.cases, tally.accepted, tally.refused);
    EXPECT_GT(tally.refused, tally.cases / 2);
    EXPECT_GT(tally.cases, 150);
}

// scene@1 through run, every field with the mutations that break readers most (a run that
// stays valid is a small, quick one).
TEST(Catalogue, EveryFieldOfASceneMutated) {
    write(at("quad.obj"), "mtllib quad.mtl\nv -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nv -1 2 -1\nv 1 2 -1\nv 1 2 1\nv -1 2 1\n"
                          "usemtl grey\nf 1 4 3 2\nf 5 6 7 8\n");
    write(at("quad.mtl"), "newmtl grey\nKd 0.5 0.5 0.5\n");
    const json scene = json::parse(R"({
        "format": "probeplace/scene@1",
        "meshes": [{"file": "quad.obj", "translate": [0, 0, 0], "scale": 1}],
        "lights": [{"type": "point", "position": [0, 1, 0], "intensity": [1, 1, 1]}],
        "probe_volumes": [{"min": [-0.9, 0.1, -0.9], "max": [0.9, 1.9, 0.9]}],
        "bake": {"samples": 64, "bounces": 1}
    })");
    std::vector<std::string> ptrs;
    pointers(scene, "", ptrs);
    Tally tally;
    const std::string out = at("scene_out");
    const auto all = mutations();
    for (const std::string& ptr : ptrs)
        for (const std::size_t m : {0u, 1u, 2u, 3u, 5u, 7u}) {
            const std::string file = at("scene.json");
            write(file, all[m].second(scene, json::json_pointer(ptr)));
            check_case("scene " + ptr + " " + all[m].first,
                       "run " + file + " --out " + out + " --spacing 0.6 --eps 100 --validation-eps 50 --samples 64", out,
                       "scene.json", kRunFiles, tally, {file, at("quad.obj")});
        }
    std::printf("scene catalogue: %d cases, %d accepted, %d refused\n", tally.cases, tally.accepted, tally.refused);
    EXPECT_GT(tally.cases, 80);
}

// Text meshes and MTL, cut at and corrupted at many places, read by the library: a refusal is a
// probeplace::Error naming the file; nothing else may escape, and a mesh that loads is finite.
TEST(Catalogue, MeshAndMaterialFilesCutAndCorrupted) {
    const std::map<std::string, std::string> files = {
        {"m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nusemtl a\nf 1//1 2//1 3//1\nf 1 3 4\n"},
        {"m.mtl", "newmtl a\nKd 0.2 0.4 0.6\nKe 1 1 1\nnewmtl b\nKd 0.5\n"},
        {"m.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                  "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n"},
        {"m.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n"},
    };
    int cases = 0, refused = 0;
    const char junk[] = {'\0', '\xff', '-', '9', 'e', '\n', ' ', '#'};
    for (const auto& [name, text] : files) {
        std::vector<std::string> variants;
        for (std::size_t cut = 0; cut < text.size(); cut += 3) variants.push_back(text.substr(0, cut));
        for (std::size_t i = 0; i < text.size(); i += 2)
            for (const char c : junk) {
                std::string v = text;
                v[i] = c;
                variants.push_back(v);
            }
        for (const std::string& v : variants) {
            if (name == "m.mtl") {
                write(at("m.obj"), files.at("m.obj"));
                write(at("m.mtl"), v);
            } else {
                write(at("m.mtl"), files.at("m.mtl"));
                write(at(name), v);
            }
            const std::string mesh = name == "m.mtl" ? at("m.obj") : at(name);
            ++cases;
            try {
                Scene s;
                load_mesh(mesh, s);
                for (const auto& p : s.vertices) ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
                for (const auto& t : s.triangles) ASSERT_TRUE(t.x < s.vertices.size() && t.y < s.vertices.size() && t.z < s.vertices.size());
            } catch (const Error& e) {
                ++refused;
                const std::string message = e.what();
                EXPECT_TRUE(message.find("m.obj") != std::string::npos || message.find(name) != std::string::npos)
                    << name << ": " << message;
            }
        }
    }
    std::printf("mesh catalogue: %d cases, %d refused\n", cases, refused);
    EXPECT_GT(cases, 400);
    EXPECT_GT(refused, 0);
}

// Every number option of every command, given what is not a usable number: refused naming the
// option (or accepted when the value is in fact valid, for example --tolerance -1).
TEST(Catalogue, EveryNumberOptionGivenBadNumbers) {
    std::string err;
    const std::string dense_path = at("opt_dense.json");
    ASSERT_EQ(run_tool("synth -o " + dense_path + " --grid 3,3,3 --points 60", err), 0) << err;
    write(at("opt_points.json"), R"({"format": "probeplace/points@1", "points": [[0.5, 0.5, 0.5]]})");
    const std::string out = at("opt_out");
    const std::vector<std::string> values = {"-1", "nan", "inf", "-inf", "1e300", "abc", "''", "0x10", "1e-300", "3.5.1"};
    struct Command {
        std::string prefix;
        std::vector<std::string> options;
        std::size_t complete;
    };
    const std::vector<Command> commands = {
        {"simplify " + dense_path + " -o " + out + "/o.json",
         {"--target-count", "--target-fraction", "--tolerance", "--threads", "--memory-limit"}, 1},
        {"evaluate " + dense_path + " --points " + at("opt_points.json") + " -o " + out + "/v.json", {"--memory-limit"}, 1},
        {"synth -o " + out + "/s.json", {"--points", "--seed"}, 1},
        {"run --builtin cornell-box --out " + out,
         {"--spacing", "--surface-distance", "--eps", "--validation-eps", "--target-count", "--target-fraction", "--tolerance",
          "--samples", "--bounces", "--seed", "--threads", "--memory-limit", "--time-limit"},
         kRunFiles},
    };
    // A run that stays valid is kept small: these are given unless they are the option tested.
    const std::vector<std::pair<std::string, std::string>> small_run = {
        {"--spacing", "0.3"}, {"--eps", "100"}, {"--validation-eps", "50"}, {"--samples", "64"}};
    Tally tally;
    for (const Command& c : commands)
        for (const std::string& option : c.options)
            for (const std::string& value : values) {
                std::string args = c.prefix;
                if (c.complete == kRunFiles)
                    for (const auto& [o, v] : small_run)
                        if (o != option) args += " " + o + " " + v;
                check_case(option + " " + value, args + " " + option + " " + value, out, option, c.complete, tally, {dense_path});
            }
    std::printf("option catalogue: %d cases, %d accepted, %d refused\n", tally.cases, tally.accepted, tally.refused);
    EXPECT_GT(tally.cases, 200);
}
