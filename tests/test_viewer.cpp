// The 3D viewer: its irradiance basis against the library's irradiance (every encoding), base64
// against RFC 4648's vectors, the display mesh against the scene, and the page in a real browser:
// headless Chromium (WebGL 2 on SwiftShader) opens viewer.html from disk, the page's self-test
// moves the slider and reads back what it shows, the test fails on any console error, and two
// frames of the view (with and without the probes and EPs) show the scene and the probes.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sys/stat.h>

#include <stb/stb_image.h>

#include "probeplace/core.hpp"
#include "probeplace/io/probe_set.hpp"
#include "probeplace/io/viewer.hpp"
#include "probeplace/scene/builtin.hpp"
#include "probeplace/scene/display_mesh.hpp"
#include "cli_harness.hpp"

using namespace probeplace;
using nlohmann::json;

namespace {

std::string root() {
    static const std::string d = probeplace_test::scratch_folder("probeplace_viewer_test");
    return d;
}

template <class E>
void expect_basis_reproduces_irradiance() {
    std::mt19937 rng(7);
    std::normal_distribution<double> g;
    for (int trial = 0; trial < 50; ++trial) {
        typename E::Coefficients c{};
        for (auto& v : c) v = glm::vec3(float(g(rng)), float(g(rng)), float(g(rng)));
        const auto e = viewer::irradiance_basis<E>(c);
        for (int d = 0; d < 20; ++d) {
            const glm::dvec3 n = glm::normalize(glm::dvec3(g(rng), g(rng), g(rng)));
            const glm::dvec3 sum = viewer::evaluate(viewer::irradiance_kind<E>(), e, n);
            const glm::dvec3 truth(irradiance<E>(c, n));
            const double scale = 1.0 + glm::length(truth);
            EXPECT_NEAR(sum.x, truth.x, 1e-5 * scale) << E::kName;
            EXPECT_NEAR(sum.y, truth.y, 1e-5 * scale) << E::kName;
            EXPECT_NEAR(sum.z, truth.z, 1e-5 * scale) << E::kName;
        }
    }
}

std::string chromium() {
    for (const char* c : {"chromium", "chromium-browser", "google-chrome"})
        if (std::system(("command -v " + std::string(c) + " > /dev/null 2>&1").c_str()) == 0) return c;
    return "";
}

/// Headless Chromium on `page` (file://) with WebGL 2 on SwiftShader; `what` is --dump-dom or
/// --screenshot=PATH. Returns the exit code; standard output into `out`, standard error into `err`.
/// Headless Chromium on `page` (file://) with WebGL 2 on SwiftShader, dumping the DOM once the
/// page is done (virtual time). Returns the exit code; standard output into `out`, standard
/// error into `err`.
int browse(const std::string& page, const std::string& hash, const std::string& out, const std::string& err) {
    const std::string command = chromium() + " --headless=new --no-sandbox --no-first-run --disable-extensions --mute-audio"
                                " --use-angle=swiftshader --enable-unsafe-swiftshader --ignore-gpu-blocklist --enable-logging=stderr"
                                " --v=0 --window-size=1280,800 --virtual-time-budget=60000 --user-data-dir='" + root() +
                                "/chrome-profile' --dump-dom 'file://" + page + hash + "' > '" + out + "' 2> '" + err + "'";
    const int status = std::system(("timeout 240 " + command).c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

/// Pixels of a PNG as RGB.
std::vector<unsigned char> pixels(const std::string& path, int& w, int& h) {
    int channels = 0;
    unsigned char* p = stbi_load(path.c_str(), &w, &h, &channels, 3);
    if (!p) return {};
    std::vector<unsigned char> out(p, p + std::size_t(w) * h * 3);
    stbi_image_free(p);
    return out;
}

}  // namespace

TEST(Viewer, BasisReproducesEveryEncodingsIrradiance) {
    expect_basis_reproduces_irradiance<SH2>();
    expect_basis_reproduces_irradiance<SH3>();
    expect_basis_reproduces_irradiance<AmbientCube>();
}

TEST(Viewer, Base64MatchesRfc4648) {
    for (const auto& [in, out] : std::vector<std::pair<std::string, std::string>>{
             {"", ""}, {"f", "Zg=="}, {"fo", "Zm8="}, {"foo", "Zm9v"}, {"foob", "Zm9vYg=="}, {"fooba", "Zm9vYmE="}, {"foobar", "Zm9vYmFy"}})
        EXPECT_EQ(viewer::base64(in.data(), in.size()), out);
    const unsigned char all[3] = {0xFB, 0xFF, 0xBF};
    EXPECT_EQ(viewer::base64(all, 3), "+/+/");
}

TEST(Viewer, DisplayMeshKeepsTheSceneOrSimplifiesItWithinTheBudget) {
    const Scene s = builtin_scene("two-rooms");
    const DisplayMesh whole = display_mesh(s, 1000000);
    ASSERT_EQ(whole.indices.size(), 3 * s.triangles.size());
    // Every displayed triangle is a scene triangle, in its winding.
    for (std::size_t t = 0; t < s.triangles.size(); ++t)
        for (int k = 0; k < 3; ++k) EXPECT_EQ(whole.positions[whole.indices[3 * t + k]], s.vertices[s.triangles[t][k]]);
    EXPECT_LE(whole.positions.size(), s.vertices.size());
    const DisplayMesh small = display_mesh(s, 20);
    EXPECT_LE(small.indices.size(), 3u * 20u);
    EXPECT_GT(small.indices.size(), 0u);
    for (const auto i : small.indices) EXPECT_LT(i, small.positions.size());
    const Box b = s.bounds();
    for (const auto& p : small.positions) EXPECT_TRUE(b.contains(p));
    EXPECT_EQ(small.source_triangles, s.triangles.size());
}

// The page in Chromium: the run's viewer.html and the one `probeplace view` writes for the folder.
TEST(Viewer, PageRunsInHeadlessChromiumShowsTheCountAndDrawsTheProbes) {
    if (chromium().empty()) GTEST_SKIP() << "Chromium is not installed (Debian: chromium)";
    const std::string run = root() + "/run";
    auto r = probeplace_test::run_tool(PROBEPLACE_CLI, "run --builtin cornell-box --spacing 0.3 --samples 256 --eps 600 "
                                       "--validation-eps 200 --seed 3 --out " + run, root());
    ASSERT_EQ(r.code, 0) << r.err;
    r = probeplace_test::run_tool(PROBEPLACE_CLI, "view " + run + " --out " + root() + "/again.html", root());
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(read_file(root() + "/again.html"), read_file(run + "/viewer.html"));  // the same page from the files
    const std::string page = run + "/viewer.html";
    const json report = json::parse(read_file(run + "/report.json"));
    const std::size_t n = report["input_probes"].get<std::size_t>(), removed = report["removal_order"].size();

    ASSERT_EQ(browse(page, "#selftest", root() + "/dom.html", root() + "/chrome.txt"), 0) << read_file(root() + "/chrome.txt");
    const std::string dom = read_file(root() + "/dom.html");
    const std::size_t at = dom.find("<pre id=\"selftest\">");
    ASSERT_NE(at, std::string::npos) << "the page did not finish its self-test:\n" << read_file(root() + "/chrome.txt").substr(0, 4000);
    const std::size_t begin = at + std::string("<pre id=\"selftest\">").size();
    const json result = json::parse(dom.substr(begin, dom.find("</pre>", begin) - begin));
    EXPECT_TRUE(result["errors"].empty()) << result["errors"].dump();
    const std::string log = read_file(root() + "/chrome.txt");
    EXPECT_EQ(log.find("Uncaught"), std::string::npos) << log.substr(0, 4000);
    const std::size_t target = (n - removed + n + 1) / 2;  // the page sets the slider midway
    EXPECT_EQ(result["slider"].get<std::size_t>(), target);
    EXPECT_EQ(result["shown_count"].get<std::size_t>(), target);
    EXPECT_EQ(result["kept_by_rank"].get<std::size_t>(), target);
    const double error = std::stod(result["error_shown"].get<std::string>());
    EXPECT_NEAR(error, report["error_after_removal"][n - target - 1].get<double>(), 1e-3);
    std::printf("viewer: load %.0f ms, frame %.1f ms\n", result["load_ms"].get<double>(), result["frame_ms"].get<double>());

    // The view's two frames (the page's canvas as PNG, read back from WebGL): with everything,
    // and without the probes and EPs. Decoded by coreutils' base64 and stb_image.
    const auto frame = [&](const char* key, int& w, int& h) {
        const std::string url = result[key].get<std::string>(), prefix = "data:image/png;base64,";
        EXPECT_EQ(url.rfind(prefix, 0), 0u);
        std::ofstream(root() + "/frame.b64") << url.substr(prefix.size());
        const std::string png = root() + "/" + key + ".png";
        EXPECT_EQ(std::system(("base64 -d '" + root() + "/frame.b64' > '" + png + "'").c_str()), 0);
        return pixels(png, w, h);
    };
    int w = 0, h = 0, w2 = 0, h2 = 0;
    const auto a = frame("frame_full", w, h), b = frame("frame_bare", w2, h2);
    ASSERT_FALSE(a.empty());
    ASSERT_EQ(a.size(), b.size());
    EXPECT_GT(w, 400);
    // Not blank: many colours; the probes and EPs change a good part of the view; the scene
    // alone covers a good part of it.
    std::vector<int> seen(1 << 15, 0);
    std::size_t colours = 0, changed = 0, scene_pixels = 0;
    const unsigned char bg[3] = {0x1d, 0x1f, 0x24};
    for (std::size_t i = 0; i < a.size(); i += 3) {
        const int key = (a[i] >> 3) << 10 | (a[i + 1] >> 3) << 5 | (a[i + 2] >> 3);
        colours += seen[key]++ == 0;
        changed += std::abs(int(a[i]) - b[i]) + std::abs(int(a[i + 1]) - b[i + 1]) + std::abs(int(a[i + 2]) - b[i + 2]) > 30;
        scene_pixels += std::abs(int(b[i]) - bg[0]) + std::abs(int(b[i + 1]) - bg[1]) + std::abs(int(b[i + 2]) - bg[2]) > 30;
    }
    EXPECT_GT(colours, 200u);
    EXPECT_GT(changed, a.size() / 3 / 100) << "the probes and EPs drew less than 1% of the picture";
    EXPECT_GT(scene_pixels, a.size() / 3 / 20) << "the scene covers less than 5% of the view";
}

TEST(Viewer, ViewRefusesAFolderWithoutARun) {
    const std::string empty = root() + "/empty";
    ::mkdir(empty.c_str(), 0777);
    const auto r = probeplace_test::run_tool(PROBEPLACE_CLI, "view " + empty, root());
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find(empty + "/dense.vdb"), std::string::npos) << r.err;
    struct stat st;
    EXPECT_NE(::stat((empty + "/viewer.html").c_str(), &st), 0);
}
