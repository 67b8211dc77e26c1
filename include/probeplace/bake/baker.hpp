/// @file
/// @brief Bakes probes (and ground truth at arbitrary points): incident radiance at each point,
/// path traced with Embree and projected onto an encoding, in parallel with TBB.
///
/// Sampling: `samples` directions per point in `batches` equal batches (with a noise target: as
/// many batches of that size as the point needs, see BakeSettings::noise_target). Each batch walks the R2
/// sequence for directions and R5 for the probe's light sample with its own Cranley-Patterson rotation, so the batches are independent randomised
/// QMC estimates; the result is their mean and the noise estimate is the standard error of the
/// mean radiance (the DC term) across batches, relative to that mean. (The plain per-sample
/// variance would overstate the error of a stratified estimate by orders of magnitude.)
/// Every random number is keyed by (seed, point key, sample index), where the point key hashes
/// the position's float bits (point_key): the output is bit-identical for any thread count,
/// any order of the points and any split of the list (shards, two-stage re-bakes).
#pragma once

#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <mutex>
#include <vector>

#include <glm/geometric.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "probeplace/bake/path_tracer.hpp"
#include "probeplace/core/bake_shards.hpp"
#include "probeplace/core/encodings.hpp"
#include "probeplace/core/error.hpp"
#include "probeplace/core/visibility.hpp"

namespace probeplace {

/// Progress callback: (done, total); return false to cancel (the bake then throws Cancelled).
using BakeProgress = std::function<bool(std::size_t done, std::size_t total)>;

struct BakeOptions {
    unsigned threads = 0;     ///< 0 = TBB's default (all cores)
    BakeProgress progress;    ///< may be empty
    std::vector<RecordedRay>* ray_log = nullptr;  ///< records every ray; only with threads = 1
};

namespace detail {

/// Runs body over [0, n) in TBB blocks of `grain`, in an arena of `threads` (0: TBB's default).
template <class Body>
void parallel_blocks(std::size_t n, std::size_t grain, unsigned threads, const Body& body) {
    const auto run = [&] { tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, grain), body); };
    if (threads > 0) {
        tbb::task_arena arena(static_cast<int>(threads));
        arena.execute(run);
    } else {
        run();
    }
}

/// Low-discrepancy dimensions per probe sample: the direction (2), then the probe's light sample
/// (emitter choice and point: 3; sun disc: 2). Path vertices use the random stream: stratifying
/// the first bounce with further R_d dimensions measured worse (1.0% vs 0.5% mean noise on the
/// Cornell box), as the Kronecker dimensions correlate with the direction's.
/// Directions take R2 itself (the best 2-D Kronecker lattice); the light sample takes R5.
inline constexpr int kProbeDimensions = 7;
inline const KroneckerSequence<2>& direction_sequence() {
    static const KroneckerSequence<2> sequence;
    return sequence;
}
inline const KroneckerSequence<5>& light_sequence() {
    static const KroneckerSequence<5> sequence;
    return sequence;
}

/// The float a position is stored as. Through volatile: GCC 12's vectoriser (-O2 and up) was
/// seen to drop the double -> float -> double round trip here, so that the probe was baked at
/// the unrounded position and a second bake of the stored one differed in the last bits
/// (tests/test_bake.cpp, PointBitsDependOnThePositionNotOnTheListOrTheSplit).
inline glm::vec3 stored_position(const glm::dvec3& p) {
    volatile float r[3] = {static_cast<float>(p.x), static_cast<float>(p.y), static_cast<float>(p.z)};
    return {r[0], r[1], r[2]};
}

template <class E>
struct PointBake {
    typename E::Coefficients coefficients{};
    double noise = 0.0;
    double validity = 0.0;
    std::uint32_t samples = 0;
    glm::dvec3 back_direction{0.0};  // sum of back-face hit directions, weighted 1/d^2
    double nearest_back = 0.0;
    glm::dvec3 nearest_back_direction{0.0};
};

template <class E>
PointBake<E> bake_point(const PathTracer& tracer, const glm::dvec3& x, std::uint64_t key,
                        const BakeSettings& settings, TraceContext& context) {
    const int per_batch = settings.samples / settings.batches;
    const bool adaptive = settings.noise_target > 0.0;
    const int max_batches =
        adaptive ? std::max(settings.batches, (settings.max_samples > 0 ? settings.max_samples : 8 * settings.samples) / per_batch)
                 : settings.batches;
    PointBake<E> out;
    Moments<E> total{};
    for (auto& m : total) m = glm::dvec3(0.0);
    std::vector<double> batch_mean;
    batch_mean.reserve(static_cast<std::size_t>(max_batches));
    // The relative standard error of the mean radiance across the batches so far.
    const auto noise_of = [&] {
        const double count = double(batch_mean.size());
        double mean = 0.0, var = 0.0;
        for (double v : batch_mean) mean += v / count;
        for (double v : batch_mean) var += (v - mean) * (v - mean) / (count - 1.0);
        return mean > 0.0 ? std::sqrt(var / count) / mean : 0.0;
    };

    // Point and spot lights are deterministic: added once to every batch.
    Moments<E> delta{};
    for (auto& m : delta) m = glm::dvec3(0.0);
    double delta_mean = 0.0;
    if (!settings.indirect_only)
        tracer.delta_lights(x, context, [&](const glm::dvec3& w, const glm::dvec3& e) {
            accumulate<E>(delta, w, e, 1.0);
            delta_mean += PathTracer::luminance(e) / (4.0 * kPi);
        });

    std::size_t back_hits = 0;
    out.nearest_back = std::numeric_limits<double>::infinity();
    struct LightRay {
        glm::dvec3 direction;
        double tfar;
        glm::dvec3 value;
    };
    std::vector<LightRay> lights;  // one packet's probe-light samples (grows once)
    for (int b = 0; b < max_batches; ++b) {
        RandomStream shift_rng(settings.seed, key, 0xB47C0000ull + static_cast<std::uint64_t>(b));
        double shift[kProbeDimensions];
        for (double& v : shift) v = shift_rng.uniform();
        Moments<E> m{};
        for (auto& v : m) v = glm::dvec3(0.0);
        double mean = 0.0;
        const double weight = 1.0 / per_batch;
        const double weight_per_sphere = weight / (4.0 * kPi);
        // Samples go in packets of kPacket: their first rays (and then their probe-light
        // shadow rays) leave from x together. Each sample's numbers depend on its index alone.
        constexpr int kPacket = PathTracer::kPacket;
        for (int s0 = 0; s0 < per_batch; s0 += kPacket) {
            const int lanes = std::min(kPacket, per_batch - s0);
            double lane_u[kPacket][kProbeDimensions];
            glm::dvec3 w[kPacket];
            PathTracer::Hit hits[kPacket];
            for (int k = 0; k < lanes; ++k) {
                const auto s = static_cast<std::uint64_t>(s0 + k);
                direction_sequence().point(s, shift, lane_u[k]);
                light_sequence().point(s, shift + 2, lane_u[k] + 2);
                w[k] = uniform_sphere({lane_u[k][0], lane_u[k][1]});
            }
            tracer.intersect_packet(x, w, lanes, hits, context);
            for (int k = 0; k < lanes; ++k) {
                const std::uint64_t sample = static_cast<std::uint64_t>(b) * per_batch + static_cast<std::uint64_t>(s0 + k);
                RandomStream rng(settings.seed, key, sample);
                FirstHit first;
                const glm::dvec3 l = tracer.trace(x, w[k], rng, settings, context, &first, &hits[k]);
                accumulate<E>(m, w[k], l, 4.0 * kPi * weight);
                mean += PathTracer::luminance(l) * weight;
                if (first.back_face) {
                    ++back_hits;
                    // 1/d^2 weights: inside a solid every ray ends on a back face, and the nearest
                    // wall (the way out) must dominate the sum.
                    out.back_direction += w[k] / std::max(first.distance * first.distance, 1e-12);
                    if (first.distance < out.nearest_back) {
                        out.nearest_back = first.distance;
                        out.nearest_back_direction = w[k];
                    }
                }
            }
            if (settings.indirect_only) continue;
            lights.clear();
            for (int k = 0; k < lanes; ++k)
                tracer.probe_light_samples(x, lane_u[k] + 2, [&](const glm::dvec3& dir, double tfar, const glm::dvec3& value) {
                    lights.push_back({dir, tfar, value});
                });
            for (std::size_t i = 0; i < lights.size(); i += kPacket) {
                const int count = static_cast<int>(std::min<std::size_t>(kPacket, lights.size() - i));
                glm::dvec3 dirs[kPacket];
                double tfar[kPacket];
                bool visible[kPacket];
                for (int k = 0; k < count; ++k) { dirs[k] = lights[i + k].direction; tfar[k] = lights[i + k].tfar; }
                tracer.occluded_packet(x, dirs, tfar, count, visible, context);
                for (int k = 0; k < count; ++k) {
                    if (!visible[k]) continue;
                    accumulate<E>(m, dirs[k], lights[i + k].value, weight);
                    mean += PathTracer::luminance(lights[i + k].value) * weight_per_sphere;
                }
            }
        }
        // A fixed count divides as it goes (the bits of earlier releases); adaptive at the end.
        for (int k = 0; k < E::kCount; ++k) total[k] += adaptive ? m[k] + delta[k] : (m[k] + delta[k]) / double(settings.batches);
        batch_mean.push_back(mean + delta_mean);
        if (adaptive && b + 1 >= settings.batches && noise_of() <= settings.noise_target) break;
    }
    const double used = double(batch_mean.size());
    if (adaptive)
        for (auto& t : total) t /= used;
    out.coefficients = finish_projection<E>(total);
    out.noise = noise_of();
    out.samples = static_cast<std::uint32_t>(batch_mean.size()) * static_cast<std::uint32_t>(per_batch);
    out.validity = static_cast<double>(back_hits) / (static_cast<double>(per_batch) * used);
    return out;
}

}  // namespace detail

/// Bakes encoding E at each of `points`. With settings.virtual_offset, a point whose validity
/// exceeds the threshold is moved out through the back faces it sees (along the dominant
/// back-face direction, the 1/d^2-weighted mean of the back-face hit directions, or the nearest back-face hit when that ray does not leave through a back
/// face) by the hit distance plus the bias, and baked again there. Throws InputError for bad
/// settings and Cancelled when the progress callback returns false.
template <class E>
BakeResult bake_points(const PathTracer& tracer, const std::vector<glm::vec3>& points,
                       const BakeSettings& settings, const BakeOptions& options = {}) {
    PROBEPLACE_CHECK_ENCODING(E);
    if (settings.batches < 2) throw InputError("bake: batches must be at least 2, got " + std::to_string(settings.batches));
    if (settings.samples < settings.batches)
        throw InputError("bake: samples (" + std::to_string(settings.samples) + ") must be at least batches (" +
                         std::to_string(settings.batches) + ")");
    if (settings.bounces < 0) throw InputError("bake: bounces must not be negative");
    if (!(settings.noise_target >= 0.0) || !std::isfinite(settings.noise_target))
        throw InputError("bake: the noise target must be a finite number >= 0, got " + std::to_string(settings.noise_target));
    if (settings.max_samples < 0) throw InputError("bake: max_samples must not be negative");
    if (options.ray_log && options.threads != 1) throw InputError("bake: a ray log needs threads = 1");
    const std::size_t n = points.size();
    const std::size_t row = 3 * static_cast<std::size_t>(E::kCount);
    BakeResult result;
    result.positions = points;
    result.coefficients.assign(n * row, 0.0f);
    result.noise.assign(n, 0.0f);
    result.validity.assign(n, 0.0f);
    result.valid.assign(n, 1);
    result.offset.assign(n, 0);
    result.samples.assign(n, 0);
    const double bias = settings.virtual_offset_bias > 0.0f ? double(settings.virtual_offset_bias) : 1e-3 * tracer.diagonal();

    std::atomic<std::uint64_t> rays{0};
    std::atomic<std::size_t> done{0};
    std::atomic<bool> cancelled{false};
    std::mutex progress_mutex;
    const auto body = [&](const tbb::blocked_range<std::size_t>& range) {
        TraceContext context;
        context.log = options.ray_log;
        for (std::size_t i = range.begin(); i != range.end() && !cancelled.load(std::memory_order_relaxed); ++i) {
            glm::dvec3 x(points[i]);
            auto baked = detail::bake_point<E>(tracer, x, point_key(points[i]), settings, context);
            if (settings.virtual_offset && baked.validity > settings.validity_threshold) {
                glm::dvec3 dir = glm::length(baked.back_direction) > 0.0 ? glm::normalize(baked.back_direction)
                                                                         : baked.nearest_back_direction;
                const PathTracer::Hit h = tracer.intersect(x, dir, context);
                double distance = 0.0;
                if (h.hit && glm::dot(dir, glm::dvec3(tracer.scene().normal(h.triangle))) > 0.0) {
                    distance = h.t;
                } else if (std::isfinite(baked.nearest_back)) {
                    dir = baked.nearest_back_direction;
                    distance = baked.nearest_back;
                }
                if (distance > 0.0) {
                    // Baked at the float position it is stored at: baking that position again
                    // (a second stage, another shard) gives the same bits.
                    const glm::vec3 moved = detail::stored_position(x + dir * (distance + bias));
                    x = glm::dvec3(moved);
                    baked = detail::bake_point<E>(tracer, x, point_key(moved), settings, context);
                    result.offset[i] = 1;
                    result.positions[i] = glm::vec3(x);
                }
            }
            for (int k = 0; k < E::kCount; ++k)
                for (int c = 0; c < 3; ++c) result.coefficients[i * row + 3 * k + c] = baked.coefficients[k][c];
            result.noise[i] = static_cast<float>(baked.noise);
            result.samples[i] = baked.samples;
            result.validity[i] = static_cast<float>(baked.validity);
            result.valid[i] = baked.validity <= settings.validity_threshold ? 1 : 0;
            const std::size_t finished = done.fetch_add(1) + 1;
            if (options.progress) {
                std::lock_guard<std::mutex> lock(progress_mutex);
                if (!cancelled && !options.progress(finished, n)) cancelled = true;
            }
        }
        rays += context.rays;
    };
    detail::parallel_blocks(n, 1, options.threads, body);
    if (cancelled) throw Cancelled();
    result.rays = rays.load();
    return result;
}

/// The validity test alone: for each point, the fraction of `rays` first hits (R2 directions with
/// a per-point rotation) that land on back faces. Cheap (one ray each); used to keep evaluation
/// points out of closed geometry, which an unsigned distance field cannot see.
inline std::vector<float> point_validity(const PathTracer& tracer, const std::vector<glm::vec3>& points, int rays,
                                         std::uint64_t seed, unsigned threads = 0) {
    if (rays < 1) throw InputError("validity: rays must be positive, got " + std::to_string(rays));
    std::vector<float> out(points.size(), 0.0f);
    const auto body = [&](const tbb::blocked_range<std::size_t>& range) {
        TraceContext context;
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            RandomStream shift_rng(seed, point_key(points[i]), 0x7A11D000ull);
            double shift[2] = {shift_rng.uniform(), shift_rng.uniform()}, u[2];
            int back = 0;
            for (int r = 0; r < rays; ++r) {
                detail::direction_sequence().point(static_cast<std::uint64_t>(r), shift, u);
                const glm::dvec3 w = uniform_sphere({u[0], u[1]});
                const PathTracer::Hit h = tracer.intersect(glm::dvec3(points[i]), w, context);
                back += h.hit && glm::dot(w, glm::dvec3(tracer.scene().normal(h.triangle))) > 0.0;
            }
            out[i] = static_cast<float>(back) / static_cast<float>(rays);
        }
    };
    detail::parallel_blocks(points.size(), 64, threads, body);
    return out;
}

/// Per-probe visibility (core/visibility.hpp, probeplace/visibility@1): `rays` first-hit
/// distances per point along R2 directions with a per-point rotation, each capped at
/// `max_distance` (a miss counts as max_distance), accumulated into the point's 8 x 8 octahedral
/// map of distance moments. kVisibilityFloats floats per point, in the points' order.
/// Deterministic (keyed by seed and point position) for any thread count, order or split.
inline std::vector<float> bake_visibility(const PathTracer& tracer, const std::vector<glm::vec3>& points, int rays,
                                          double max_distance, std::uint64_t seed, unsigned threads = 0) {
    if (rays < 64) throw InputError("visibility: at least 64 rays per probe, got " + std::to_string(rays));
    if (!(max_distance > 0.0) || !std::isfinite(max_distance))
        throw InputError("visibility: the maximum distance must be a positive number, got " + std::to_string(max_distance));
    std::vector<float> out(points.size() * kVisibilityFloats, 0.0f);
    const auto body = [&](const tbb::blocked_range<std::size_t>& range) {
        TraceContext context;
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            RandomStream shift_rng(seed, point_key(points[i]), 0x715B1700ull);
            double shift[2] = {shift_rng.uniform(), shift_rng.uniform()}, u[2];
            VisibilityAccumulator map;
            for (int r = 0; r < rays; ++r) {
                detail::direction_sequence().point(static_cast<std::uint64_t>(r), shift, u);
                const glm::dvec3 w = uniform_sphere({u[0], u[1]});
                const PathTracer::Hit h = tracer.intersect(glm::dvec3(points[i]), w, context);
                map.add(w, h.hit ? std::min(h.t, max_distance) : max_distance);
            }
            map.finish(out.data() + i * kVisibilityFloats, max_distance);
        }
    };
    detail::parallel_blocks(points.size(), 16, threads, body);
    return out;
}

}  // namespace probeplace
