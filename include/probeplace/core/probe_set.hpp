/// @file
/// @brief ProbeSet: a probe set in memory (positions, coefficients, EPs, reference), the shape
/// shared by the JSON (io/) and VDB (vdb/) file forms, and with_encoding, which turns an
/// encoding's name into its type. GLM and the standard library only.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/core/encodings.hpp"
#include "probeplace/core/error.hpp"

namespace probeplace {

inline constexpr const char* kProbeSetFormat = "probeplace/probes@1";

/// Coefficients per colour channel of an encoding name, or 0 when the name is unknown.
inline int coefficient_count(const std::string& encoding) {
    if (encoding == "sh2") return 4;
    if (encoding == "sh3") return 9;
    if (encoding == "ambient_cube") return 6;
    return 0;
}

/// The type tag with_encoding passes: `typename decltype(tag)::type` is the encoding.
template <class E>
struct EncodingTag {
    using type = E;
};

/// Calls f(EncodingTag<E>{}) for the encoding E named `name` (SH2, SH3 or AmbientCube), the
/// one place where a run-time encoding name becomes a type. Throws InputError naming `name`
/// when it is none of them.
template <class F>
decltype(auto) with_encoding(const std::string& name, F&& f) {
    if (name == SH2::kName) return f(EncodingTag<SH2>{});
    if (name == SH3::kName) return f(EncodingTag<SH3>{});
    if (name == AmbientCube::kName) return f(EncodingTag<AmbientCube>{});
    throw InputError("unknown encoding \"" + name + "\" (expected sh2, sh3 or ambient_cube)");
}

/// A probe set in memory; arrays are flat, floats.
struct ProbeSet {
    std::string encoding = "sh3";
    std::vector<glm::vec3> positions;
    std::vector<float> coefficients;   ///< positions.size() * 3 * count
    std::vector<std::uint32_t> pinned;
    std::vector<glm::vec3> evaluation_points;
    std::vector<float> reference;      ///< empty, or evaluation_points.size() * 3 * count
    std::vector<std::array<std::uint32_t, 4>> tetrahedra;
    std::vector<std::uint32_t> source_indices;
    std::vector<float> noise;             ///< empty, or per probe: the bake's relative noise estimate
    std::vector<std::uint32_t> invalid;   ///< probes the bake's validity test found inside geometry
    /// empty, or per probe kVisibilityFloats floats: the first-hit distance moments of
    /// probeplace/visibility@1 (core/visibility.hpp), for visibility-aware interpolation
    std::vector<float> visibility;

    int count() const { return coefficient_count(encoding); }
    std::size_t row() const { return static_cast<std::size_t>(3 * count()); }
};

}  // namespace probeplace
