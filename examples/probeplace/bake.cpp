// probeplace bake and probeplace merge: the Setup stage alone, whole or in shards, and the
// shards joined. They string together the same steps as `run` (setup.hpp); the shards' bits
// are the whole bake's because every point's random numbers are keyed by its position.
#include "setup.hpp"

namespace probeplace_cli {
namespace {

std::string shard_file_name(const pp::ShardSpec& spec) {
    return "shard-" + std::to_string(spec.index) + "-of-" + std::to_string(spec.count) + ".vdb";
}

/// After the bake (joined or whole): the training EPs, and dense.vdb staged.
template <class E, class C>
void finish_dense(const RunOptions& o, Setup& s, StageReporter& stages, pp::OutputFiles& files, const std::string& path) {
    place_evaluation_points<E, C>(o, s, stages);
    stage_dense_file(files, path, o, s);
    files.commit();
    std::printf("probeplace bake: %s: %zu dense probes (%zu dropped inside geometry), %zu EPs, %zu validation EPs, "
                "mean noise %.3f%%, %.1f s of baking\n",
                path.c_str(), s.dense.positions.size(), std::size_t(s.bake.value("dropped_invalid", 0)),
                s.dense.evaluation_points.size(), s.validation.size(), 100.0 * s.bake.value("mean_noise", 0.0),
                s.bake.value("seconds", 0.0) + s.bake.value("ground_truth_seconds", 0.0));
}

}  // namespace

int bake_command(const RunOptions& o, const std::string& shard_text) {
    const pp::ShardSpec spec = shard_text.empty() ? pp::ShardSpec{} : pp::ShardSpec::parse(shard_text, "--shard");
    std::vector<std::string> inputs;
    for (const std::string* input : {&o.scene_file, &o.positions_file})
        if (!input->empty()) inputs.push_back(*input);
    pp::OutputFiles files(inputs);
    const std::string path = o.out + "/" + (shard_text.empty() ? std::string("dense.vdb") : shard_file_name(spec));
    files.declare(path, "--out");
    if (o.max_samples > 0 && !(o.noise_target_percent > 0.0))
        throw pp::InputError("--max-samples: has no effect without --noise-target (it bounds the adaptive sampling)");
    StageReporter stages("bake");
    Setup s = prepare(o, stages);
    return pp::with_encoding(o.encoding, [&](auto encoding) {
        using E = typename decltype(encoding)::type;
        if (!shard_text.empty()) {
            pp::BakeShard shard = bake_shard<E>(o, s, spec, stages);
            const json settings = setup_settings(o);
            shard.settings = settings.dump();
            shard.fingerprint = setup_fingerprint(settings, s);
            files.stage(path, [&](const std::string& t) { pp::write_bake_shard_vdb(t, shard); });
            files.commit();
            std::printf("probeplace bake: %s: shard %s, %zu of %zu probes, %zu of %zu validation EPs, %.1f s of baking\n",
                        path.c_str(), spec.text().c_str(), shard.probe_items.size(), std::size_t(shard.probe_total),
                        shard.point_items.size(), std::size_t(shard.point_total), shard.seconds + shard.truth_seconds);
            return 0;
        }
        bake_setup<E>(o, s, stages);
        return pp::with_connectivity(connectivity_choice(o), [&](auto connectivity) {
            finish_dense<E, typename decltype(connectivity)::type>(o, s, stages, files, path);
            return 0;
        });
    });
}

int merge_command(const MergeOptions& m) {
    if (m.shards.empty()) throw pp::InputError("merge: give the shard files (probeplace bake --shard K/N writes them)");
    std::vector<std::string> inputs = m.shards;
    if (!m.scene.empty()) inputs.push_back(m.scene);
    pp::OutputFiles files(inputs);
    files.declare(m.out, "-o");
    std::vector<pp::BakeShard> shards;
    for (const auto& file : m.shards) shards.push_back(pp::read_bake_shard_vdb(file, decode_limits(m.memory_limit_gb)));
    // The settings first, by name, so that a mismatch names the option; then the join checks the rest.
    const auto settings_of = [](const pp::BakeShard& shard) {
        const json j = pp::detail::JsonReader{shard.source + ": metadata probeplace_shard: /settings"}.parse(shard.settings);
        if (!j.is_object()) throw pp::InputError(shard.source + ": metadata probeplace_shard: /settings: expected a JSON object");
        return j;
    };
    const json settings = settings_of(shards.front());
    for (const auto& shard : shards)
        if (const std::string d = settings_difference(settings_of(shard), settings); !d.empty())
            throw pp::InputError(shard.source + ": not a shard of the same bake as " + shards.front().source + ": " + d);
    const pp::JoinedBake joined = pp::join_shards(shards);

    RunOptions o = with_settings(RunOptions{}, settings, shards.front().source);
    if (!m.scene.empty()) {
        if (o.scene_file.empty())
            throw pp::InputError("--scene: the shards baked the built-in scene \"" + o.builtin + "\", not a scene file");
        o.scene_file = m.scene;
    }
    o.threads = m.threads;
    o.memory_limit_gb = m.memory_limit_gb;
    const std::size_t slash = m.out.rfind('/');
    o.out = slash == std::string::npos ? "." : m.out.substr(0, slash);
    StageReporter stages("merge");
    Setup s = prepare(o, stages);
    const std::string fingerprint = setup_fingerprint(setup_settings(o), s);
    if (fingerprint != shards.front().fingerprint)
        throw pp::InputError(shards.front().source + ": the scene's content or the placement differs from the shards' (fingerprint " +
                             shards.front().fingerprint + ", " + (o.scene_file.empty() ? "--builtin " + o.builtin : o.scene_file) +
                             " gives " + fingerprint + "); was the scene edited after the bake?");
    if (joined.points != s.validation)
        throw pp::InputError(shards.front().source + ": the shards' validation EPs are not where this scene places them");
    if (joined.probes.size() != s.placed.size())
        throw pp::InputError(shards.front().source + ": the shards hold " + std::to_string(joined.probes.size()) +
                             " probes, this scene places " + std::to_string(s.placed.size()));
    for (std::size_t i = 0; i < s.placed.size(); ++i)
        if (!joined.probes.offset[i] && joined.probes.positions[i] != s.placed[i])
            throw pp::InputError(shards.front().source + ": the shards' probes are not where this scene places them (probe " +
                                 std::to_string(i) + ")");
    return pp::with_encoding(o.encoding, [&](auto encoding) {
        using E = typename decltype(encoding)::type;
        adopt_bake<E>(o, s, joined, static_cast<std::uint32_t>(shards.size()));
        return pp::with_connectivity(connectivity_choice(o), [&](auto connectivity) {
            finish_dense<E, typename decltype(connectivity)::type>(o, s, stages, files, m.out);
            return 0;
        });
    });
}

}  // namespace probeplace_cli
