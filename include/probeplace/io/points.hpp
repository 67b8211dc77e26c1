/// @file
/// @brief The points file `probeplace/points@1`: points with an optional reference, read by
/// `probeplace evaluate --points` and `simplify --validation` (which also take a probes@1 file's
/// evaluation points). See docs/formats.md.
#pragma once

#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/io/probe_set.hpp"

namespace probeplace {

/// A set of points with an optional reference (rows of the encoding given to parse_points).
struct PointSet {
    std::vector<glm::vec3> points;
    std::vector<float> reference;
};
/// Parses a points@1 file (or a probes@1 file's EPs); `path` names it in errors; a reference
/// must be of `encoding`.
inline PointSet parse_points(const std::string& text, const std::string& path, const std::string& encoding) {
    detail::JsonReader r{path};
    nlohmann::json j = r.parse(text);
    if (!j.is_object()) r.fail("", "expected a JSON object, got " + r.show(j));
    if (!j.contains("format") || !j["format"].is_string())
        r.fail("/format", "expected \"probeplace/points@1\" or \"probeplace/probes@1\", got " +
                              (j.contains("format") ? r.show(j["format"]) : std::string("nothing")));
    if (j["format"] == kProbeSetFormat) {  // a probe set's EPs
        const ProbeSet s = parse_probe_set(text, path);
        if (s.evaluation_points.empty()) r.fail("/evaluation_points", "missing or empty");
        if (!s.reference.empty() && s.encoding != encoding)
            r.fail("/encoding", "is \"" + s.encoding + "\" but the probes are \"" + encoding + "\"");
        return {s.evaluation_points, s.reference};
    }
    if (j["format"] != "probeplace/points@1")
        r.fail("/format", "expected \"probeplace/points@1\" or \"probeplace/probes@1\", got " + r.show(j["format"]));
    for (auto it = j.begin(); it != j.end(); ++it)
        if (it.key() != "format" && it.key() != "points" && it.key() != "reference" && it.key() != "encoding")
            r.fail("/" + it.key(), "unknown key \"" + it.key() + "\"");
    PointSet p;
    if (!j.contains("points")) r.fail("/points", "missing");
    p.points = r.points(j["points"], "/points");
    if (j.contains("reference")) {
        if (!j.contains("encoding") || j["encoding"] != encoding)
            r.fail("/encoding", "must be \"" + encoding + "\" when a reference is given");
        p.reference = r.rows(j["reference"], "/reference", p.points.size(),
                             static_cast<std::size_t>(3 * coefficient_count(encoding)), "points", encoding);
    }
    return p;
}

}  // namespace probeplace
