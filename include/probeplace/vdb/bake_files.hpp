/// @file
/// @brief Bake shards as `.vdb` files (`probeplace bake --shard K/N`, read by `probeplace
/// merge`): a probe field (probes@1, so VDB tools open it) of the shard's probes, with the
/// bake's per-probe output, its held-out points and their ground truth, and the shard's
/// identity in the metadata. Format: docs/formats.md, "Bake shards".
///
/// Layout, on top of the probe field (vdb/probe_field.hpp):
/// - grid "probes": the shard's probes as baked (position after any virtual offset), with
///   `valid`, `noise`, `source_index` (the probe's index in the whole placement), `validity`
///   (float), `offset` and `samples` (int32), `visibility` when baked; metadata
///   `probeplace_shard`, a JSON object (kShardFormat).
/// - grid "validation_points": the shard's held-out points, `reference` their ground truth,
///   `source_index` their index in the whole set.
#pragma once

#include <string>

#include "probeplace/core/bake_shards.hpp"
#include "probeplace/vdb/probe_field.hpp"

namespace probeplace {

inline constexpr const char* kShardFormat = "probeplace/bake-shard@1";

/// Writes shard `s` (its encoding names the coefficient rows) through a temporary file and a
/// rename. Throws FileError when the file cannot be written.
PROBEPLACE_VDB_INLINE void write_bake_shard_vdb(const std::string& path, const BakeShard& s);

/// Reads a shard. Anything that is not a shard probeplace wrote (another format, a metadata
/// field missing or of the wrong type, attributes that disagree in length) gives an InputError
/// naming the file and the field. `source` of the result is `path`.
PROBEPLACE_VDB_INLINE BakeShard read_bake_shard_vdb(const std::string& path, const DecodeLimits& limits = {});

}  // namespace probeplace

#if PROBEPLACE_VDB_DEFINITIONS
#include <nlohmann/json.hpp>

#include "probeplace/io/probe_set.hpp"

namespace probeplace {

PROBEPLACE_VDB_INLINE void write_bake_shard_vdb(const std::string& path, const BakeShard& s) {
    ProbeSet p;
    p.encoding = s.encoding;
    p.positions = s.probes.positions;
    p.coefficients = s.probes.coefficients;
    p.noise = s.probes.noise;
    p.source_indices = s.probe_items;
    p.visibility = s.visibility;
    for (std::uint32_t i = 0; i < s.probes.size(); ++i)
        if (!s.probes.valid[i]) p.invalid.push_back(i);
    FieldExtras x;
    x.metadata_key = "probeplace_shard";
    x.metadata = nlohmann::json{{"format", kShardFormat},
                                {"shard", s.shard.index},
                                {"count", s.shard.count},
                                {"probe_total", s.probe_total},
                                {"point_total", s.point_total},
                                {"fingerprint", s.fingerprint},
                                {"settings", s.settings},
                                {"rays", s.probes.rays},
                                {"seconds", s.seconds},
                                {"truth_seconds", s.truth_seconds},
                                {"visibility_seconds", s.visibility_seconds},
                                {"visibility_floats", s.visibility_floats}}
                     .dump();
    x.probe_floats = {{"validity", s.probes.validity}};
    x.probe_ints = {{"offset", std::vector<std::int32_t>(s.probes.offset.begin(), s.probes.offset.end())},
                    {"samples", std::vector<std::int32_t>(s.probes.samples.begin(), s.probes.samples.end())}};
    x.held_out = s.points;
    x.held_out_reference = s.truth;
    x.held_out_source.assign(s.point_items.begin(), s.point_items.end());
    write_probe_set_vdb(path, p, x);
}

PROBEPLACE_VDB_INLINE BakeShard read_bake_shard_vdb(const std::string& path, const DecodeLimits& limits) {
    FieldExtras x;
    x.metadata_key = "probeplace_shard";
    x.probe_floats = {{"validity", {}}};
    x.probe_ints = {{"offset", {}}, {"samples", {}}};
    ProbeSet p = read_probe_set_vdb(path, x, limits);
    const std::string where = "grid \"probes\": metadata probeplace_shard";
    const detail::JsonReader r{path + ": " + where};
    const nlohmann::json j = r.parse(x.metadata);
    if (!j.is_object()) r.fail("", "expected a JSON object, got " + r.show(j));
    const auto field = [&](const char* name) -> const nlohmann::json& {
        if (!j.contains(name)) r.fail(std::string("/") + name, "missing");
        return j.at(name);
    };
    const auto count = [&](const char* name, std::uint64_t limit) {
        const nlohmann::json& v = field(name);
        if (!v.is_number_unsigned() || v.get<std::uint64_t>() > limit)
            r.fail(std::string("/") + name, "expected an integer in [0, " + std::to_string(limit) + "], got " + r.show(v));
        return v.get<std::uint64_t>();
    };
    const auto text = [&](const char* name) {
        const nlohmann::json& v = field(name);
        if (!v.is_string()) r.fail(std::string("/") + name, "expected a string, got " + r.show(v));
        return v.get<std::string>();
    };
    const auto seconds = [&](const char* name) {
        const nlohmann::json& v = field(name);
        if (!v.is_number() || !(v.get<double>() >= 0.0)) r.fail(std::string("/") + name, "expected a number >= 0, got " + r.show(v));
        return v.get<double>();
    };
    if (text("format") != kShardFormat) r.fail("/format", "expected \"" + std::string(kShardFormat) + "\", got " + r.show(j["format"]));
    BakeShard s;
    s.source = path;
    s.encoding = p.encoding;
    s.row = p.row();
    s.shard.count = static_cast<std::uint32_t>(count("count", ShardSpec::kMaxCount));
    s.shard.index = static_cast<std::uint32_t>(count("shard", ShardSpec::kMaxCount));
    if (s.shard.count < 1 || s.shard.index >= s.shard.count)
        r.fail("/shard", "shard " + s.shard.text() + " is not one of 0.." + std::to_string(s.shard.count) + " - 1");
    s.probe_total = count("probe_total", 4'000'000'000ull);
    s.point_total = count("point_total", 4'000'000'000ull);
    s.fingerprint = text("fingerprint");
    s.settings = text("settings");
    s.probes.rays = count("rays", ~0ull);
    s.seconds = seconds("seconds");
    s.truth_seconds = seconds("truth_seconds");
    s.visibility_seconds = seconds("visibility_seconds");
    s.visibility_floats = static_cast<std::size_t>(count("visibility_floats", kVisibilityFloats));
    if (s.visibility_floats != 0 && s.visibility_floats != kVisibilityFloats)
        r.fail("/visibility_floats", "expected 0 or " + std::to_string(kVisibilityFloats));
    if (p.visibility.empty() != (s.visibility_floats == 0))
        throw InputError(path + ": grid \"probes\": attribute \"visibility\" " + (p.visibility.empty() ? "is missing" : "is not announced"));
    if (p.source_indices.size() != p.positions.size())
        throw InputError(path + ": grid \"probes\": missing attribute \"source_index\" (the probes' place in the whole bake)");
    if (x.held_out_source.size() != x.held_out.size() || x.held_out_reference.size() != x.held_out.size() * s.row)
        throw InputError(path + ": grid \"validation_points\": needs attributes \"reference\" and \"source_index\" for every point");
    s.probe_items = p.source_indices;
    s.probes.positions = std::move(p.positions);
    s.probes.coefficients = std::move(p.coefficients);
    s.probes.noise = std::move(p.noise);
    if (s.probes.noise.size() != s.probes.positions.size())
        throw InputError(path + ": grid \"probes\": missing attribute \"noise\"");
    s.probes.validity = std::move(x.probe_floats[0].second);
    s.probes.valid.assign(s.probes.positions.size(), 1);
    for (const auto i : p.invalid) s.probes.valid[i] = 0;
    for (const auto v : x.probe_ints[0].second) {
        if (v != 0 && v != 1) throw InputError(path + ": grid \"probes\": attribute \"offset\" holds " + std::to_string(v) + " (0 or 1)");
        s.probes.offset.push_back(static_cast<std::uint8_t>(v));
    }
    for (const auto v : x.probe_ints[1].second) {
        if (v < 0) throw InputError(path + ": grid \"probes\": attribute \"samples\" holds " + std::to_string(v));
        s.probes.samples.push_back(static_cast<std::uint32_t>(v));
    }
    s.visibility = std::move(p.visibility);
    s.points = std::move(x.held_out);
    s.truth = std::move(x.held_out_reference);
    for (const auto v : x.held_out_source) {
        if (v < 0) throw InputError(path + ": grid \"validation_points\": attribute \"source_index\" holds " + std::to_string(v));
        s.point_items.push_back(static_cast<std::uint32_t>(v));
    }
    return s;
}

}  // namespace probeplace

#endif  // PROBEPLACE_VDB_DEFINITIONS
