// The probes@1 JSON format: exact round trips and clear errors for every kind of bad input.
#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "probeplace/io/positions.hpp"
#include "probeplace/io/probe_set.hpp"

using namespace probeplace;

namespace {

ProbeSet sample_set() {
    ProbeSet s;
    s.encoding = "sh2";
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(-10, 10);
    for (int i = 0; i < 5; ++i) {
        s.positions.push_back({u(rng), u(rng), u(rng)});
        for (int k = 0; k < 12; ++k) s.coefficients.push_back(u(rng) * 1e-3f);
    }
    s.pinned = {0, 3};
    s.evaluation_points = {{0.1f, 0.2f, 0.3f}, {1e-8f, 3.4028e38f, -7.5f}};
    for (int k = 0; k < 24; ++k) s.reference.push_back(u(rng));
    s.tetrahedra = {{0, 1, 2, 3}};
    s.source_indices = {4, 5, 6, 7, 8};
    s.noise = {0.001f, 0.002f, 0.0031f, 0.5f, 1e-7f};
    s.invalid = {2};
    for (std::size_t k = 0; k < 5 * kVisibilityFloats; ++k) s.visibility.push_back(0.5f + 1e-3f * float(k));
    return s;
}

std::string error_of(const std::string& text) {
    try {
        parse_probe_set(text, "in.json");
    } catch (const InputError& e) {
        return e.what();
    }
    return "";
}

std::string with(const std::string& key, const std::string& value) {
    nlohmann::json j = probe_set_json(sample_set());
    j[key] = nlohmann::json::parse(value);
    return j.dump();
}

}  // namespace

TEST(ProbeSetJson, RoundTripsBitIdentically) {
    const ProbeSet s = sample_set();
    const ProbeSet r = parse_probe_set(probe_set_json(s).dump(), "mem");
    EXPECT_EQ(r.encoding, s.encoding);
    ASSERT_EQ(r.positions.size(), s.positions.size());
    EXPECT_EQ(std::memcmp(r.positions.data(), s.positions.data(), s.positions.size() * sizeof(glm::vec3)), 0);
    EXPECT_EQ(r.coefficients, s.coefficients);
    EXPECT_EQ(r.reference, s.reference);
    EXPECT_EQ(r.pinned, s.pinned);
    EXPECT_EQ(r.tetrahedra, s.tetrahedra);
    EXPECT_EQ(r.source_indices, s.source_indices);
    EXPECT_EQ(r.noise, s.noise);
    EXPECT_EQ(r.invalid, s.invalid);
    EXPECT_EQ(r.visibility, s.visibility);
    EXPECT_EQ(std::memcmp(r.evaluation_points.data(), s.evaluation_points.data(), 2 * sizeof(glm::vec3)), 0);
}

TEST(ProbeSetJson, BadInputNamesTheFileAndPath) {
    struct Case { std::string text, expect; };
    const std::vector<Case> cases = {
        {"{", "in.json: not valid JSON"},
        {with("format", "\"probeplace/probes@2\""), "in.json: /format"},
        {with("encoding", "\"sh4\""), "/encoding"},
        {with("coefficients", "[[1,2,3]]"), "/coefficients: has 1 rows but there are 5 positions"},
        {with("positions", "[[0,0,0],[1,1,1],[2,2,2],[3,3,3],[4,4]]"), "/positions/4"},
        {with("positions", "[[0,0,0],[1,1,1],[2,2,2],[3,3,3],[1,1,1]]"), "/positions/4: duplicate position: same as /positions/1"},
        {with("pinned", "[0, 5]"), "/pinned/1: probe index 5 is out of range"},
        {with("pinned", "[-1]"), "/pinned/0"},
        {with("reference", "[[1]]"), "/reference"},
        {with("tetrahedra", "[[0,1,2,9]]"), "/tetrahedra/0/3"},
        {with("extra", "1"), "/extra: unknown key"},
        {with("source_indices", "[1]"), "/source_indices"},
        {with("noise", "[0.1]"), "/noise"},
        {with("invalid", "[99]"), "/invalid/0"},
        // Visibility of the wrong version, size or sign.
        {with("visibility", "[1, 2]"), "/visibility: expected an object"},
        {with("visibility", R"({"format": "probeplace/visibility@2", "texels": 8, "moments": []})"),
         "/visibility/format: expected \"probeplace/visibility@1\""},
        {with("visibility", R"({"format": "probeplace/visibility@1", "texels": 16, "moments": []})"), "/visibility/texels: expected 8"},
        {with("visibility", R"({"format": "probeplace/visibility@1", "texels": 8, "moments": [[1]]})"),
         "/visibility/moments: has 1 rows but there are 5 positions"},
        {with("visibility", R"({"format": "probeplace/visibility@1", "texels": 8})"), "/visibility/moments: missing"},
    };
    for (const auto& c : cases) {
        const std::string e = error_of(c.text);
        EXPECT_NE(e.find(c.expect), std::string::npos) << "expected \"" << c.expect << "\" in \"" << e << "\"";
        EXPECT_EQ(e.rfind("in.json", 0), 0u) << e;
    }
    // Wrong coefficient count for the encoding and non-finite numbers, by text surgery.
    std::string text = probe_set_json(sample_set()).dump();
    nlohmann::json j = nlohmann::json::parse(text);
    j["coefficients"][2].push_back(1.0);
    EXPECT_NE(error_of(j.dump()).find("/coefficients/2: has 13 values; encoding \"sh2\" needs 12"), std::string::npos);
    j = nlohmann::json::parse(text);
    std::string huge = j.dump();
    const std::string first = j["positions"][0][0].dump();
    huge.replace(huge.find(first), first.size(), "1e999");
    EXPECT_NE(error_of(huge).find("in.json: not a finite number"), std::string::npos) << error_of(huge);
    EXPECT_NE(error_of(huge).find("1e999"), std::string::npos) << error_of(huge);
    j = nlohmann::json::parse(text);
    j["visibility"]["moments"][3].erase(0);
    EXPECT_NE(error_of(j.dump()).find("/visibility/moments/3: has 127 values, expected 128"), std::string::npos) << error_of(j.dump());
    j = nlohmann::json::parse(text);
    j["visibility"]["moments"][1][5] = -1.0;
    EXPECT_NE(error_of(j.dump()).find("/visibility/moments/1/5: a distance moment must not be negative"), std::string::npos);
    j = nlohmann::json::parse(text);
    j["positions"][1][2] = nullptr;
    EXPECT_NE(error_of(j.dump()).find("/positions/1/2: expected a number, got null"), std::string::npos);
}

TEST(ProbeSetJson, AtomicWriteLeavesOldFilesIntact) {
    const std::string path = ::testing::TempDir() + "/atomic.json";
    write_file_atomically(path, "old");
    EXPECT_THROW(write_file_atomically("/nonexistent-dir/x.json", "new"), FileError);
    EXPECT_EQ(read_file(path), "old");
    write_file_atomically(path, "new");
    EXPECT_EQ(read_file(path), "new");
}

TEST(Positions, ReadsTextAndJsonAndNamesBadLines) {
    const auto text = parse_positions("# probes\n0 1 2\n\n  3.5 -4 5e-1  # comment\r\n", "p.txt");
    ASSERT_EQ(text.size(), 2u);
    EXPECT_EQ(text[1], glm::vec3(3.5f, -4.0f, 0.5f));
    const auto json_points = parse_positions(R"({"format": "probeplace/points@1", "points": [[1, 2, 3]]})", "p.json");
    ASSERT_EQ(json_points.size(), 1u);
    EXPECT_EQ(json_points[0], glm::vec3(1, 2, 3));
    EXPECT_EQ(parse_positions(R"({"positions": [[0,0,0],[1,1,1]]})", "s.json").size(), 2u);
    const auto message = [](const std::string& text) {
        try {
            parse_positions(text, "bad.txt");
        } catch (const InputError& e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    EXPECT_NE(message("0 0 0\n1 2\n").find("bad.txt:2: expected \"x y z\""), std::string::npos);
    EXPECT_NE(message("0 0 x\n").find("bad.txt:1"), std::string::npos);
    EXPECT_NE(message(R"({"points": [[1, 2]]})").find("/points/0"), std::string::npos);
    EXPECT_NE(message(R"({"other": 1})").find("expected \"positions\""), std::string::npos);
}
