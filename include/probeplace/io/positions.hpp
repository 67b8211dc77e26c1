/// @file
/// @brief User-supplied probe positions (the "user" placement strategy): a probe set or points
/// file (JSON, its "positions" or "points"), or plain text with one "x y z" per line (`#`
/// comments and blank lines allowed). Errors name the file and the line or JSON path.
#pragma once

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/io/probe_set.hpp"

namespace probeplace {

/// Positions from text: JSON when the first non-blank character is '{', else "x y z" lines.
inline std::vector<glm::vec3> parse_positions(const std::string& text, const std::string& file) {
    const auto first = text.find_first_not_of(" \t\r\n");
    if (first != std::string::npos && text[first] == '{') {
        detail::JsonReader r{file};
        nlohmann::json j = r.parse(text);
        if (j.contains("positions")) return r.points(j["positions"], "/positions");
        if (j.contains("points")) return r.points(j["points"], "/points");
        r.fail("", "expected \"positions\" (a probe set) or \"points\" (a points file)");
    }
    std::vector<glm::vec3> out;
    std::istringstream in(text);
    std::string line;
    int number = 0;
    while (std::getline(in, line)) {
        ++number;
        if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
        std::istringstream fields(line);
        std::string word[4];
        int count = 0;
        while (count < 4 && fields >> word[count]) ++count;
        if (count == 0) continue;
        glm::vec3 p;
        bool ok = count == 3;
        for (int k = 0; ok && k < 3; ++k) {
            char* end = nullptr;
            const double v = std::strtod(word[k].c_str(), &end);
            ok = end == word[k].c_str() + word[k].size() && std::isfinite(v);
            p[k] = static_cast<float>(v);
        }
        if (!ok) throw InputError(file + ":" + std::to_string(number) + ": expected \"x y z\", got '" + line + "'");
        out.push_back(p);
    }
    return out;
}

inline std::vector<glm::vec3> read_positions(const std::string& path) { return parse_positions(read_file(path), path); }

}  // namespace probeplace
