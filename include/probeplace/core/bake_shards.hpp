/// @file
/// @brief A bake split into shards and joined again: the per-point bake output, which points a
/// shard bakes, and the join that checks that the shards form one bake. GLM and the standard
/// library only (the baker, bake/baker.hpp, fills BakeResult; the .vdb layer stores shards).
///
/// Every point's bake depends on its position alone (bake/sampling.hpp, point_key), so the
/// joined shards are bit for bit what one process bakes.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/core/error.hpp"

namespace probeplace {

/// Per-point bake output; coefficients are rows of 3 * E::kCount floats as in ProbeSet.
struct BakeResult {
    std::vector<glm::vec3> positions;   ///< after the virtual offset (equal to the input otherwise)
    std::vector<float> coefficients;
    std::vector<float> noise;           ///< relative standard error of the mean radiance
    std::vector<float> validity;        ///< fraction of first hits on back faces (at the final position)
    std::vector<std::uint8_t> valid;    ///< validity <= threshold
    std::vector<std::uint8_t> offset;   ///< 1 where the virtual offset moved the point
    std::vector<std::uint32_t> samples; ///< paths traced per point (the last bake of an offset point)
    std::uint64_t rays = 0;

    std::size_t size() const { return positions.size(); }
    /// Appends point i of `from` (whose rows hold `row` floats).
    void append(const BakeResult& from, std::size_t i, std::size_t row) {
        positions.push_back(from.positions[i]);
        coefficients.insert(coefficients.end(), from.coefficients.begin() + static_cast<std::ptrdiff_t>(i * row),
                            from.coefficients.begin() + static_cast<std::ptrdiff_t>((i + 1) * row));
        noise.push_back(from.noise[i]);
        validity.push_back(from.validity[i]);
        valid.push_back(from.valid[i]);
        offset.push_back(from.offset[i]);
        samples.push_back(from.samples[i]);
    }
};

/// Shard `index` of `count`: the items i with i % count == index. Interleaved rather than in
/// blocks: the placement's order is spatial, and a block of probes inside walls or in the open
/// would bake much faster or slower than the rest; interleaved, every shard gets its share.
struct ShardSpec {
    std::uint32_t index = 0, count = 1;

    static constexpr std::uint32_t kMaxCount = 65536;

    /// "K/N" with 0 <= K < N <= kMaxCount; an InputError naming `option` and the text otherwise.
    static ShardSpec parse(const std::string& text, const std::string& option) {
        const auto fail = [&] {
            throw InputError(option + ": expected K/N with 0 <= K < N <= " + std::to_string(kMaxCount) + " (shard K of N, from 0), got \"" +
                             text + "\"");
        };
        const std::size_t slash = text.find('/');
        if (slash == std::string::npos) fail();
        const auto number = [&](const std::string& part) {
            if (part.empty() || part.size() > 6 || part.find_first_not_of("0123456789") != std::string::npos) fail();
            return static_cast<std::uint32_t>(std::stoul(part));
        };
        ShardSpec s;
        s.index = number(text.substr(0, slash));
        s.count = number(text.substr(slash + 1));
        if (s.count < 1 || s.count > kMaxCount || s.index >= s.count) fail();
        return s;
    }
    std::string text() const { return std::to_string(index) + "/" + std::to_string(count); }
    bool whole() const { return count == 1; }
    /// The items of [0, total) this shard takes, ascending.
    std::vector<std::uint32_t> items(std::size_t total) const {
        std::vector<std::uint32_t> out;
        for (std::size_t i = index; i < total; i += count) out.push_back(static_cast<std::uint32_t>(i));
        return out;
    }
};

/// One shard of a bake: the probes and the held-out points (ground truth) it baked.
struct BakeShard {
    std::string source;       ///< the file it came from: what messages name
    std::string fingerprint;  ///< one value for every shard of one bake (scene content and settings)
    std::string settings;     ///< the settings that made it (a JSON text)
    std::string encoding;
    ShardSpec shard;
    std::uint64_t probe_total = 0, point_total = 0;  ///< probes placed and held-out points, in the whole bake
    std::size_t row = 0;                             ///< floats per coefficient row
    std::vector<std::uint32_t> probe_items;          ///< each probe's index in the whole placement
    BakeResult probes;
    std::vector<float> visibility;   ///< `visibility_floats` per probe (zeros for invalid ones), or empty
    std::size_t visibility_floats = 0;
    std::vector<std::uint32_t> point_items;  ///< each held-out point's index in the whole set
    std::vector<glm::vec3> points;           ///< their positions
    std::vector<float> truth;                ///< their rows
    double seconds = 0.0, truth_seconds = 0.0, visibility_seconds = 0.0;
};

/// The shards of one bake, joined: what one process would have baked, in placement order.
struct JoinedBake {
    BakeResult probes;
    std::vector<float> visibility;  ///< per probe as in BakeShard, or empty
    std::vector<glm::vec3> points;  ///< the held-out points
    std::vector<float> truth;       ///< per held-out point
    double seconds = 0.0, truth_seconds = 0.0, visibility_seconds = 0.0;  ///< summed over the shards
};

/// Joins the shards of one bake (any order). Throws InputError naming a shard's source when it
/// belongs to another bake (fingerprint, settings, encoding, counts), when a shard is given
/// twice or is missing, or when a shard's items are not its share.
inline JoinedBake join_shards(const std::vector<BakeShard>& shards) {
    if (shards.empty()) throw InputError("merge: no shards given");
    const BakeShard& first = shards.front();
    const std::uint32_t count = first.shard.count;
    std::vector<const BakeShard*> by_index(count, nullptr);
    for (const BakeShard& s : shards) {
        const auto differs = [&](const std::string& what, const std::string& mine, const std::string& theirs) {
            throw InputError(s.source + ": not a shard of the same bake as " + first.source + ": its " + what + " is " + mine +
                             ", theirs " + theirs);
        };
        if (s.settings != first.settings) differs("settings", s.settings, first.settings);
        if (s.fingerprint != first.fingerprint)
            differs("fingerprint (scene content and placement)", s.fingerprint, first.fingerprint);
        if (s.encoding != first.encoding) differs("encoding", s.encoding, first.encoding);
        if (s.shard.count != count) differs("shard count", std::to_string(s.shard.count), std::to_string(count));
        if (s.probe_total != first.probe_total || s.point_total != first.point_total || s.row != first.row ||
            s.visibility_floats != first.visibility_floats)
            differs("size", std::to_string(s.probe_total) + " probes", std::to_string(first.probe_total) + " probes");
        if (s.shard.index >= count) throw InputError(s.source + ": shard " + s.shard.text() + " is past the count");
        if (by_index[s.shard.index])
            throw InputError(s.source + ": shard " + s.shard.text() + " is given twice (also " + by_index[s.shard.index]->source + ")");
        if (s.probe_items != s.shard.items(s.probe_total) || s.probes.size() != s.probe_items.size() ||
            s.probes.coefficients.size() != s.probe_items.size() * s.row ||
            s.visibility.size() != (s.visibility_floats ? s.probe_items.size() * s.visibility_floats : 0))
            throw InputError(s.source + ": its probes are not shard " + s.shard.text() + "'s share of " + std::to_string(s.probe_total));
        if (s.point_items != s.shard.items(s.point_total) || s.truth.size() != s.point_items.size() * s.row ||
            s.points.size() != s.point_items.size())
            throw InputError(s.source + ": its validation points are not shard " + s.shard.text() + "'s share of " +
                             std::to_string(s.point_total));
        by_index[s.shard.index] = &s;
    }
    for (std::uint32_t k = 0; k < count; ++k)
        if (!by_index[k])
            throw InputError("merge: shard " + std::to_string(k) + "/" + std::to_string(count) + " is missing (given: " +
                             std::to_string(shards.size()) + " of " + std::to_string(count) + ", e.g. " + first.source + ")");
    JoinedBake out;
    const std::size_t row = first.row, vf = first.visibility_floats;
    out.visibility.reserve(first.probe_total * vf);
    out.truth.resize(first.point_total * row);
    out.points.resize(first.point_total);
    for (std::size_t i = 0; i < first.probe_total; ++i) {
        const BakeShard& s = *by_index[i % count];
        const std::size_t j = i / count;
        out.probes.append(s.probes, j, row);
        if (vf) out.visibility.insert(out.visibility.end(), s.visibility.begin() + static_cast<std::ptrdiff_t>(j * vf),
                                      s.visibility.begin() + static_cast<std::ptrdiff_t>((j + 1) * vf));
    }
    for (const BakeShard* s : by_index) {
        for (std::size_t j = 0; j < s->point_items.size(); ++j) {
            out.points[s->point_items[j]] = s->points[j];
            std::copy(s->truth.begin() + static_cast<std::ptrdiff_t>(j * row), s->truth.begin() + static_cast<std::ptrdiff_t>((j + 1) * row),
                      out.truth.begin() + static_cast<std::ptrdiff_t>(s->point_items[j] * row));
        }
        out.probes.rays += s->probes.rays;
        out.seconds += s->seconds;
        out.truth_seconds += s->truth_seconds;
        out.visibility_seconds += s->visibility_seconds;
    }
    return out;
}

}  // namespace probeplace
