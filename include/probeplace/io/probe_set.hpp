/// @file
/// @brief The probe-set file `probeplace/probes@1` (JSON, the text form) and atomic file output.
///
/// Schema (see docs/formats.md):
/// ```
/// { "format": "probeplace/probes@1",
///   "encoding": "sh2" | "sh3" | "ambient_cube",
///   "positions": [[x,y,z], ...],            // N probes
///   "coefficients": [[...], ...],           // N rows of 3*count: c0.r c0.g c0.b c1.r ...
///   "pinned": [i, ...],                     // optional
///   "evaluation_points": [[x,y,z], ...],    // optional, M points
///   "reference": [[...], ...],              // optional, M rows like "coefficients"
///   "tetrahedra": [[a,b,c,d], ...],         // optional (written for Delaunay output)
///   "source_indices": [i, ...],             // optional (written on output)
///   "noise": [x, ...],                      // optional: per probe, the bake's relative noise
///   "invalid": [i, ...],                    // optional: probes found inside geometry by the bake
///   "visibility": {"format": "probeplace/visibility@1", "texels": 8,
///                  "moments": [[...], ...]} }  // optional: N rows of 128 (core/visibility.hpp)
/// ```
/// Numbers are written as the exact double of each float, so reading gives back bit-identical
/// floats. Errors name the file and the JSON path (RFC 6901 pointer) of the offending value.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include <glm/vec3.hpp>
#include <nlohmann/json.hpp>

#include "probeplace/core/error.hpp"
#include "probeplace/core/probe_set.hpp"
#include "probeplace/core/visibility.hpp"
#include "probeplace/io/output_files.hpp"

namespace probeplace {

/// Writes `text` to `path` through a temporary file in the same folder and a rename, so that
/// a failure leaves any previous file untouched and never a partial one.
inline void write_file_atomically(const std::string& path, const std::string& text) {
    const std::string temporary = detail::temporary_name(path);
    const detail::RegisteredTemporary registered(temporary);  // removed on SIGINT and SIGTERM
    {
        std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
        if (!out) throw FileError(path + ": cannot open for writing");
        out << text;
        out.flush();
        if (!out) {
            std::remove(temporary.c_str());
            throw FileError(path + ": write failed");
        }
    }
    if (std::rename(temporary.c_str(), path.c_str()) != 0) {
        std::remove(temporary.c_str());
        throw FileError(path + ": cannot replace the file");
    }
}

inline std::string read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw FileError(path + ": cannot open for reading");
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

namespace detail {

/// Deepest nesting of arrays and objects our JSON files accept: probes@1 needs 3, scene@1 5.
/// Deeper input is refused before parsing, since printing or walking it recursively would
/// overflow the stack.
inline constexpr int kMaxJsonDepth = 64;

struct JsonReader {
    std::string file;
    [[noreturn]] void fail(const std::string& pointer, const std::string& what) const {
        throw InputError(file + ": " + (pointer.empty() ? "/" : pointer) + ": " + what);
    }
    /// Parses `text` as JSON; errors name the file and, for nesting, the byte offset.
    nlohmann::json parse(const std::string& text) const {
        int depth = 0;
        bool in_string = false, escaped = false;
        for (std::size_t i = 0; i < text.size(); ++i) {
            const char c = text[i];
            if (in_string) {
                if (escaped) escaped = false;
                else if (c == '\\') escaped = true;
                else if (c == '"') in_string = false;
            } else if (c == '"') {
                in_string = true;
            } else if (c == '[' || c == '{') {
                if (++depth > kMaxJsonDepth)
                    throw InputError(file + ": nested deeper than " + std::to_string(kMaxJsonDepth) +
                                     " arrays and objects at byte " + std::to_string(i));
            } else if (c == ']' || c == '}') {
                --depth;
            }
        }
        try {
            return nlohmann::json::parse(text);
        } catch (const nlohmann::json::out_of_range& e) {  // e.g. 1e999: not a finite double
            throw InputError(file + ": not a finite number: " + e.what());
        } catch (const nlohmann::json::exception& e) {
            throw InputError(file + ": not valid JSON: " + e.what());
        }
    }
    /// A value as a message shows it: scalars as written (strings cut at 40 characters),
    /// arrays and objects by their size, so that a huge value never makes a huge message.
    static std::string show(const nlohmann::json& j) {
        if (j.is_array()) return "an array of " + std::to_string(j.size()) + " values";
        if (j.is_object()) return "an object of " + std::to_string(j.size()) + " keys";
        // Cutting a string can split a UTF-8 sequence: such bytes are shown as U+FFFD.
        constexpr auto kReplace = nlohmann::json::error_handler_t::replace;
        if (j.is_string()) {
            const std::string& v = j.get_ref<const std::string&>();
            return nlohmann::json(v.size() > 40 ? v.substr(0, 40) + "..." : v).dump(-1, ' ', false, kReplace);
        }
        return j.dump(-1, ' ', false, kReplace);
    }
    /// A finite number that a float holds (coefficients and positions are floats).
    float number(const nlohmann::json& j, const std::string& pointer) const {
        if (!j.is_number()) fail(pointer, "expected a number, got " + show(j));
        const double d = j.get<double>();
        if (!std::isfinite(d)) fail(pointer, "expected a finite number, got " + show(j));
        if (!(std::fabs(d) <= static_cast<double>(std::numeric_limits<float>::max())))
            fail(pointer, "expected a number within float range (|x| <= 3.4e38), got " + show(j));
        return static_cast<float>(d);
    }
    std::uint32_t index(const nlohmann::json& j, const std::string& pointer, std::size_t limit,
                        const char* what) const {
        if (!j.is_number_integer() || j.get<std::int64_t>() < 0)
            fail(pointer, std::string("expected a non-negative integer ") + what + " index, got " + show(j));
        const std::int64_t v = j.get<std::int64_t>();
        if (static_cast<std::uint64_t>(v) >= limit)
            fail(pointer, std::string(what) + " index " + std::to_string(v) + " is out of range (there are " +
                              std::to_string(limit) + ")");
        return static_cast<std::uint32_t>(v);
    }
    /// Fails on the first key of object j that is not in `known` (typos must not pass silently).
    void only_keys(const nlohmann::json& j, const std::string& pointer,
                   std::initializer_list<const char*> known) const {
        if (!j.is_object()) fail(pointer, "expected a JSON object, got " + show(j));
        for (auto it = j.begin(); it != j.end(); ++it) {
            bool ok = false;
            for (const char* k : known) ok = ok || it.key() == k;
            if (!ok) fail(pointer + "/" + it.key(), "unknown key \"" + it.key() + "\"");
        }
    }
    glm::vec3 vec3(const nlohmann::json& j, const std::string& pointer) const {
        if (!j.is_array() || j.size() != 3) fail(pointer, "expected [x, y, z], got " + show(j));
        return {number(j[0], pointer + "/0"), number(j[1], pointer + "/1"), number(j[2], pointer + "/2")};
    }
    bool boolean(const nlohmann::json& j, const std::string& pointer) const {
        if (!j.is_boolean()) fail(pointer, "expected true or false, got " + show(j));
        return j.get<bool>();
    }
    std::int64_t integer(const nlohmann::json& j, const std::string& pointer, std::int64_t lo,
                         std::int64_t hi) const {
        if (!j.is_number_integer() || j.get<std::int64_t>() < lo || j.get<std::int64_t>() > hi)
            fail(pointer, "expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got " +
                              show(j));
        return j.get<std::int64_t>();
    }
    const std::string& string(const nlohmann::json& j, const std::string& pointer) const {
        if (!j.is_string()) fail(pointer, "expected a string, got " + show(j));
        return j.get_ref<const std::string&>();
    }
    const nlohmann::json& array(const nlohmann::json& j, const std::string& pointer) const {
        if (!j.is_array()) fail(pointer, "expected an array, got " + show(j));
        return j;
    }
    std::vector<glm::vec3> points(const nlohmann::json& j, const std::string& pointer) const {
        array(j, pointer);
        std::vector<glm::vec3> out(j.size());
        for (std::size_t i = 0; i < j.size(); ++i) {
            const std::string p = pointer + "/" + std::to_string(i);
            out[i] = vec3(j[i], p);
        }
        return out;
    }
    std::vector<float> rows(const nlohmann::json& j, const std::string& pointer, std::size_t expected_rows,
                            std::size_t width, const std::string& rows_name, const std::string& encoding) const {
        array(j, pointer);
        if (j.size() != expected_rows)
            fail(pointer, "has " + std::to_string(j.size()) + " rows but there are " +
                              std::to_string(expected_rows) + " " + rows_name);
        std::vector<float> out;
        out.reserve(expected_rows * width);
        for (std::size_t i = 0; i < j.size(); ++i) {
            const std::string p = pointer + "/" + std::to_string(i);
            array(j[i], p);
            if (j[i].size() != width)
                fail(p, "has " + std::to_string(j[i].size()) + " values; encoding \"" + encoding + "\" needs " +
                            std::to_string(width) + " (3 per coefficient)");
            for (std::size_t k = 0; k < width; ++k) out.push_back(number(j[i][k], p + "/" + std::to_string(k)));
        }
        return out;
    }
};

inline nlohmann::json points_json(const std::vector<glm::vec3>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& p : v) a.push_back({double(p.x), double(p.y), double(p.z)});
    return a;
}
inline nlohmann::json rows_json(const std::vector<float>& v, std::size_t width) {
    nlohmann::json a = nlohmann::json::array();
    for (std::size_t i = 0; width > 0 && i < v.size() / width; ++i) {
        nlohmann::json r = nlohmann::json::array();
        for (std::size_t k = 0; k < width; ++k) r.push_back(double(v[i * width + k]));
        a.push_back(std::move(r));
    }
    return a;
}

}  // namespace detail

/// Parses a probe set from JSON text; `file` names the source in error messages. Checks every
/// rule of the schema: format, encoding, lengths, finiteness, unique positions, index ranges.
inline ProbeSet parse_probe_set(const std::string& text, const std::string& file) {
    detail::JsonReader r{file};
    nlohmann::json j = r.parse(text);
    r.only_keys(j, "", {"format", "encoding", "positions", "coefficients", "pinned", "evaluation_points",
                        "reference", "tetrahedra", "source_indices", "noise", "invalid", "visibility"});
    if (!j.contains("format") || j["format"] != kProbeSetFormat)
        r.fail("/format", std::string("expected \"") + kProbeSetFormat + "\", got " +
                              (j.contains("format") ? r.show(j["format"]) : std::string("nothing")));
    ProbeSet s;
    if (!j.contains("encoding") || !j["encoding"].is_string() || coefficient_count(j["encoding"]) == 0)
        r.fail("/encoding", "expected \"sh2\", \"sh3\" or \"ambient_cube\", got " +
                                (j.contains("encoding") ? r.show(j["encoding"]) : std::string("nothing")));
    s.encoding = j["encoding"].get<std::string>();
    if (!j.contains("positions")) r.fail("/positions", "missing");
    s.positions = r.points(j["positions"], "/positions");
    if (!j.contains("coefficients")) r.fail("/coefficients", "missing");
    s.coefficients = r.rows(j["coefficients"], "/coefficients", s.positions.size(), s.row(), "positions", s.encoding);
    {
        std::vector<std::pair<std::array<float, 3>, std::size_t>> sorted;
        for (std::size_t i = 0; i < s.positions.size(); ++i)
            sorted.push_back({{s.positions[i].x, s.positions[i].y, s.positions[i].z}, i});
        std::sort(sorted.begin(), sorted.end());
        for (std::size_t i = 1; i < sorted.size(); ++i)
            if (sorted[i].first == sorted[i - 1].first)
                r.fail("/positions/" + std::to_string(sorted[i].second),
                       "duplicate position: same as /positions/" + std::to_string(sorted[i - 1].second));
    }
    if (j.contains("pinned")) {
        r.array(j["pinned"], "/pinned");
        for (std::size_t i = 0; i < j["pinned"].size(); ++i)
            s.pinned.push_back(r.index(j["pinned"][i], "/pinned/" + std::to_string(i), s.positions.size(), "probe"));
    }
    if (j.contains("evaluation_points")) s.evaluation_points = r.points(j["evaluation_points"], "/evaluation_points");
    if (j.contains("reference")) {
        if (!j.contains("evaluation_points")) r.fail("/reference", "given without \"evaluation_points\"");
        s.reference = r.rows(j["reference"], "/reference", s.evaluation_points.size(), s.row(),
                             "evaluation points", s.encoding);
    }
    if (j.contains("tetrahedra")) {
        r.array(j["tetrahedra"], "/tetrahedra");
        for (std::size_t i = 0; i < j["tetrahedra"].size(); ++i) {
            const std::string p = "/tetrahedra/" + std::to_string(i);
            const auto& t = j["tetrahedra"][i];
            if (!t.is_array() || t.size() != 4) r.fail(p, "expected [a, b, c, d], got " + r.show(t));
            std::array<std::uint32_t, 4> q{};
            for (int k = 0; k < 4; ++k) q[k] = r.index(t[k], p + "/" + std::to_string(k), s.positions.size(), "probe");
            s.tetrahedra.push_back(q);
        }
    }
    if (j.contains("source_indices")) {
        r.array(j["source_indices"], "/source_indices");
        if (j["source_indices"].size() != s.positions.size())
            r.fail("/source_indices", "has " + std::to_string(j["source_indices"].size()) +
                                          " entries but there are " + std::to_string(s.positions.size()) + " positions");
        for (std::size_t i = 0; i < j["source_indices"].size(); ++i) {
            const auto& v = j["source_indices"][i];
            if (!v.is_number_integer() || v.get<std::int64_t>() < 0)
                r.fail("/source_indices/" + std::to_string(i), "expected a non-negative integer, got " + r.show(v));
            s.source_indices.push_back(static_cast<std::uint32_t>(v.get<std::int64_t>()));
        }
    }
    if (j.contains("noise")) {
        r.array(j["noise"], "/noise");
        if (j["noise"].size() != s.positions.size())
            r.fail("/noise", "has " + std::to_string(j["noise"].size()) + " entries but there are " +
                                 std::to_string(s.positions.size()) + " positions");
        for (std::size_t i = 0; i < j["noise"].size(); ++i) s.noise.push_back(r.number(j["noise"][i], "/noise/" + std::to_string(i)));
    }
    if (j.contains("invalid")) {
        r.array(j["invalid"], "/invalid");
        for (std::size_t i = 0; i < j["invalid"].size(); ++i)
            s.invalid.push_back(r.index(j["invalid"][i], "/invalid/" + std::to_string(i), s.positions.size(), "probe"));
    }
    if (j.contains("visibility")) {
        const nlohmann::json& v = j["visibility"];
        if (!v.is_object()) r.fail("/visibility", "expected an object, got " + r.show(v));
        r.only_keys(v, "/visibility", {"format", "texels", "moments"});
        if (!v.contains("format") || v["format"] != kVisibilityFormat)
            r.fail("/visibility/format", std::string("expected \"") + kVisibilityFormat + "\", got " +
                                             (v.contains("format") ? r.show(v["format"]) : std::string("nothing")));
        if (!v.contains("texels") || v["texels"] != kVisibilityTexels)
            r.fail("/visibility/texels", "expected " + std::to_string(kVisibilityTexels) + ", got " +
                                             (v.contains("texels") ? r.show(v["texels"]) : std::string("nothing")));
        if (!v.contains("moments")) r.fail("/visibility/moments", "missing");
        const nlohmann::json& m = v["moments"];
        r.array(m, "/visibility/moments");
        if (m.size() != s.positions.size())
            r.fail("/visibility/moments", "has " + std::to_string(m.size()) + " rows but there are " +
                                              std::to_string(s.positions.size()) + " positions");
        s.visibility.reserve(m.size() * kVisibilityFloats);
        for (std::size_t i = 0; i < m.size(); ++i) {
            const std::string p = "/visibility/moments/" + std::to_string(i);
            r.array(m[i], p);
            if (m[i].size() != kVisibilityFloats)
                r.fail(p, "has " + std::to_string(m[i].size()) + " values, expected " + std::to_string(kVisibilityFloats) +
                              " (mean and mean square per texel)");
            for (std::size_t k = 0; k < kVisibilityFloats; ++k) {
                const double x = r.number(m[i][k], p + "/" + std::to_string(k));
                if (x < 0.0) r.fail(p + "/" + std::to_string(k), "a distance moment must not be negative, got " + r.show(m[i][k]));
                s.visibility.push_back(static_cast<float>(x));
            }
        }
    }
    return s;
}

inline ProbeSet read_probe_set(const std::string& path) { return parse_probe_set(read_file(path), path); }

/// The probe set as JSON (optional keys are written only when non-empty).
inline nlohmann::json probe_set_json(const ProbeSet& s) {
    nlohmann::json j;
    j["format"] = kProbeSetFormat;
    j["encoding"] = s.encoding;
    j["positions"] = detail::points_json(s.positions);
    j["coefficients"] = detail::rows_json(s.coefficients, s.row());
    if (!s.pinned.empty()) j["pinned"] = s.pinned;
    if (!s.evaluation_points.empty()) j["evaluation_points"] = detail::points_json(s.evaluation_points);
    if (!s.reference.empty()) j["reference"] = detail::rows_json(s.reference, s.row());
    if (!s.tetrahedra.empty()) j["tetrahedra"] = s.tetrahedra;
    if (!s.source_indices.empty()) j["source_indices"] = s.source_indices;
    if (!s.noise.empty()) {
        nlohmann::json a = nlohmann::json::array();
        for (float v : s.noise) a.push_back(double(v));
        j["noise"] = std::move(a);
    }
    if (!s.invalid.empty()) j["invalid"] = s.invalid;
    if (!s.visibility.empty())
        j["visibility"] = {{"format", kVisibilityFormat}, {"texels", kVisibilityTexels},
                           {"moments", detail::rows_json(s.visibility, kVisibilityFloats)}};
    return j;
}

/// Writes the probe set atomically (see write_file_atomically).
inline void write_probe_set(const std::string& path, const ProbeSet& s) {
    write_file_atomically(path, probe_set_json(s).dump() + "\n");
}

}  // namespace probeplace
