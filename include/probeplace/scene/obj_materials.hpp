/// @file
/// @brief Our own small MTL parser (Kd and Ke) and a scan of an OBJ's material assignments.
///
/// OpenMesh reads an OBJ's geometry and turns Kd into face colours, but it ignores Ke (emission)
/// and does not expose which material a face uses. No Debian library reads MTL on its own, so
/// this file does the minimum: it parses `newmtl`, `Kd`, `Ke` (other statements are skipped),
/// and scans the OBJ for `mtllib`, `usemtl`, `v` and `f` so that each face gets its material
/// and malformed lines are reported with file and line before OpenMesh sees them.
/// Handles CRLF line endings, `#` comments (also after values) and names/paths with spaces.
#pragma once

#include <cmath>
#include <limits>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>
#include <unordered_map>
#include <vector>

#include <sys/stat.h>

#include <glm/vec3.hpp>

#include "probeplace/core/error.hpp"
#include "probeplace/scene/scene.hpp"

namespace probeplace {
namespace detail {

inline std::string strip_line(std::string line) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    const auto not_space = [](char c) { return c != ' ' && c != '\t' && c != '\r' && c != '\n'; };
    std::size_t b = 0, e = line.size();
    while (b < e && !not_space(line[b])) ++b;
    while (e > b && !not_space(line[e - 1])) --e;
    return line.substr(b, e - b);
}

/// Splits "keyword rest" at the first blank; rest keeps inner spaces (names, paths).
inline void split_keyword(const std::string& line, std::string& keyword, std::string& rest) {
    const auto blank = line.find_first_of(" \t");
    keyword = line.substr(0, blank);
    rest = blank == std::string::npos ? std::string() : strip_line(line.substr(blank + 1));
}

inline std::vector<std::string> split_blanks(const std::string& s) {
    std::vector<std::string> out;
    std::size_t i = 0;
    while (i < s.size()) {
        while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
        std::size_t j = i;
        while (j < s.size() && s[j] != ' ' && s[j] != '\t') ++j;
        if (j > i) out.push_back(s.substr(i, j - i));
        i = j;
    }
    return out;
}

inline bool parse_double(const std::string& s, double& out) {
    if (s.empty()) return false;
    char* end = nullptr;
    out = std::strtod(s.c_str(), &end);
    return end == s.c_str() + s.size() && std::isfinite(out);
}

inline std::string where(const std::string& file, int line) {
    return file + ":" + std::to_string(line);
}

inline glm::vec3 parse_rgb(const std::string& rest, const std::string& file, int line,
                           const std::string& keyword) {
    const auto parts = split_blanks(rest);
    double v[3];
    // "Kd r" alone means grey r (MTL allows one value); "Kd spectral"/"xyz" forms are rejected.
    if (parts.size() == 1 && parse_double(parts[0], v[0])) {
        v[1] = v[2] = v[0];
    } else if (parts.size() != 3 || !parse_double(parts[0], v[0]) || !parse_double(parts[1], v[1]) ||
               !parse_double(parts[2], v[2])) {
        throw FileError(where(file, line) + ": " + keyword + " needs three numbers, got '" + rest + "'");
    }
    for (double x : v) {
        if (x < 0.0)
            throw FileError(where(file, line) + ": " + keyword + " must not be negative, got '" + rest + "'");
        if (x > static_cast<double>(std::numeric_limits<float>::max()))
            throw FileError(where(file, line) + ": " + keyword + " is beyond float range, got '" + rest + "'");
    }
    return glm::vec3(static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2]));
}

inline std::string folder_of(const std::string& path) {
    const auto slash = path.find_last_of('/');
    return slash == std::string::npos ? std::string() : path.substr(0, slash + 1);
}

/// A regular file that can be opened (a folder such as `mtllib .` is none).
inline bool file_exists(const std::string& path) {
    struct stat st;
    return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode) && std::ifstream(path).good();
}

}  // namespace detail

/// Materials of an MTL file, in file order. Statements other than newmtl/Kd/Ke are skipped.
/// A Kd/Ke before any newmtl, a malformed colour or a negative value throws FileError naming the
/// file and line. A material with no Kd gets kDefaultAlbedo.
inline std::vector<Material> parse_mtl(const std::string& text, const std::string& file) {
    std::vector<Material> out;
    std::size_t begin = 0;
    int line_number = 0;
    while (begin <= text.size()) {
        std::size_t end = text.find('\n', begin);
        if (end == std::string::npos) end = text.size();
        ++line_number;
        const std::string line = detail::strip_line(text.substr(begin, end - begin));
        begin = end + 1;
        if (line.empty()) continue;
        std::string keyword, rest;
        detail::split_keyword(line, keyword, rest);
        if (keyword == "newmtl") {
            if (rest.empty()) throw FileError(detail::where(file, line_number) + ": newmtl without a name");
            Material m;
            m.name = rest;
            out.push_back(m);
        } else if (keyword == "Kd" || keyword == "Ke") {
            if (out.empty())
                throw FileError(detail::where(file, line_number) + ": " + keyword + " before any newmtl");
            const glm::vec3 c = detail::parse_rgb(rest, file, line_number, keyword);
            (keyword == "Kd" ? out.back().albedo : out.back().emission) = c;
        }
    }
    return out;
}

/// What scan_obj learned about an OBJ file.
struct ObjScan {
    std::vector<Material> materials;            ///< from its MTL libraries, in order
    std::vector<std::int32_t> face_material;    ///< per `f` line: index into materials, -1 = none
    std::size_t vertex_count = 0;
    std::vector<std::string> warnings;          ///< a missing MTL file, an unknown usemtl
};

/// Scans an OBJ for materials and validates its `v` and `f` lines (three coordinates; face
/// indices integer, non-zero and in range, negative ones relative). Throws FileError naming the
/// file and line of the first malformed line. Missing MTL files and unknown material names are
/// warnings (those faces use the default material), as in most DCC importers.
inline ObjScan scan_obj(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw FileError(path + ": cannot open for reading");
    ObjScan scan;
    std::unordered_map<std::string, std::int32_t> by_name;
    std::int32_t current = -1;
    std::string raw, keyword, rest;
    int line_number = 0;
    while (std::getline(in, raw)) {
        ++line_number;
        const std::string line = detail::strip_line(raw);
        if (line.empty()) continue;
        detail::split_keyword(line, keyword, rest);
        if (keyword == "v") {
            const auto parts = detail::split_blanks(rest);
            double x[3];
            if (parts.size() < 3 || parts.size() > 7 || !detail::parse_double(parts[0], x[0]) ||
                !detail::parse_double(parts[1], x[1]) || !detail::parse_double(parts[2], x[2]))
                throw FileError(detail::where(path, line_number) + ": a vertex needs three numbers, got '" +
                                rest + "'");
            for (const double c : x)
                if (std::fabs(c) > static_cast<double>(std::numeric_limits<float>::max()))
                    throw FileError(detail::where(path, line_number) + ": vertex coordinate beyond float range, got '" +
                                    rest + "'");
            ++scan.vertex_count;
        } else if (keyword == "f") {
            const auto parts = detail::split_blanks(rest);
            if (parts.size() < 3)
                throw FileError(detail::where(path, line_number) + ": a face needs at least three vertices, got '" +
                                rest + "'");
            for (const auto& p : parts) {
                const std::string first = p.substr(0, p.find('/'));
                char* end = nullptr;
                const long index = std::strtol(first.c_str(), &end, 10);
                const long count = static_cast<long>(scan.vertex_count);
                if (first.empty() || end != first.c_str() + first.size() || index == 0 ||
                    index > count || index < -count)
                    throw FileError(detail::where(path, line_number) + ": face vertex '" + p +
                                    "' is not a vertex index in 1.." + std::to_string(count));
            }
            scan.face_material.push_back(current);
        } else if (keyword == "mtllib") {
            // The whole rest is one path when such a file exists (paths with spaces); otherwise the
            // standard's blank-separated list.
            std::vector<std::string> libraries{rest};
            if (!detail::file_exists(detail::folder_of(path) + rest)) libraries = detail::split_blanks(rest);
            for (const auto& lib : libraries) {
                const std::string lib_path = detail::folder_of(path) + lib;
                std::ifstream mtl(lib_path, std::ios::binary);
                if (!mtl || !detail::file_exists(lib_path)) {  // a folder opens, then fails to read
                    scan.warnings.push_back(detail::where(path, line_number) + ": material library '" + lib_path +
                                            "' not found; its faces get the default albedo " +
                                            std::to_string(kDefaultAlbedo));
                    continue;
                }
                std::string text((std::istreambuf_iterator<char>(mtl)), std::istreambuf_iterator<char>());
                for (auto& m : parse_mtl(text, lib_path)) {
                    by_name[m.name] = static_cast<std::int32_t>(scan.materials.size());
                    scan.materials.push_back(std::move(m));
                }
            }
        } else if (keyword == "usemtl") {
            const auto it = by_name.find(rest);
            current = it == by_name.end() ? -1 : it->second;
            if (it == by_name.end())
                scan.warnings.push_back(detail::where(path, line_number) + ": unknown material '" + rest +
                                        "'; its faces get the default albedo");
        }
    }
    return scan;
}

}  // namespace probeplace
