/// @file
/// @brief Resource guard: what a request will cost, estimated before anything is allocated,
/// and a refusal naming the option that asked for it when that passes the budget.
///
/// Each stage of the pipeline asks for memory and time in proportion to numbers the user
/// chose (a spacing, an EP count, a sample count). The estimates here are cheap closed forms
/// of those numbers, calibrated on this project's measurements (docs/performance.md) and kept
/// on the generous side for memory, so that a request that fits is never refused and one that
/// cannot fit is refused in milliseconds instead of ending in `bad_alloc` after minutes. Times
/// are lower bounds (the fastest rate this code reaches), so only requests that surely pass the
/// time budget are refused.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "probeplace/core/error.hpp"
#include "probeplace/core/placement.hpp"

namespace probeplace {

/// What a run may use. The defaults keep a hostile or mistaken request from taking a machine
/// down; a tool exposes both as options (probeplace: --memory-limit, --time-limit).
struct ResourceBudget {
    double memory_bytes = 4.0 * (1ull << 30);  ///< estimated peak of one stage
    double seconds = 24.0 * 3600.0;            ///< estimated lower bound of one stage
    std::string memory_option = "--memory-limit";
    std::string time_option = "--time-limit";
};

/// A request the budget cannot hold: an InputError (exit 2 in the tool).
class ResourceError : public InputError {
public:
    explicit ResourceError(const std::string& message) : InputError(message) {}
};

namespace detail {
inline std::string bytes_text(double bytes) {
    char text[64];
    if (bytes >= 1e12) std::snprintf(text, sizeof text, "%.3g TB", bytes / 1e12);
    else if (bytes >= 1e9) std::snprintf(text, sizeof text, "%.3g GB", bytes / 1e9);
    else std::snprintf(text, sizeof text, "%.3g MB", bytes / 1e6);
    return text;
}
inline std::string seconds_text(double s) {
    char text[64];
    if (s >= 86400.0) std::snprintf(text, sizeof text, "%.3g days", s / 86400.0);
    else if (s >= 3600.0) std::snprintf(text, sizeof text, "%.3g hours", s / 3600.0);
    else std::snprintf(text, sizeof text, "%.3g s", s);
    return text;
}
}  // namespace detail

/// Refuses (ResourceError) when `bytes` passes the budget. `request` says what asks for it,
/// naming the option and its value ("placement of 3.6e+10 probes at --spacing 0.001").
inline void require_memory(const ResourceBudget& budget, const std::string& request, double bytes) {
    if (!(bytes <= budget.memory_bytes))
        throw ResourceError(request + " needs about " + detail::bytes_text(bytes) + " of memory, past the limit of " +
                            detail::bytes_text(budget.memory_bytes) + "; change the request, or raise the limit with " +
                            budget.memory_option + " GB");
}

/// Refuses when the lower bound `seconds` passes the budget.
inline void require_time(const ResourceBudget& budget, const std::string& request, double seconds) {
    if (!(seconds <= budget.seconds))
        throw ResourceError(request + " takes at least " + detail::seconds_text(seconds) + ", past the limit of " +
                            detail::seconds_text(budget.seconds) + "; change the request, or raise the limit with " +
                            budget.time_option + " HOURS");
}

namespace estimate {

/// Points place_grid (and place_jittered_grid) would make, in double: never overflows.
inline double grid_points(const std::vector<PlacementBox>& boxes, double spacing) {
    double n = 0.0;
    for (const auto& b : boxes) {
        double cell = 1.0;
        for (int a = 0; a < 3; ++a) cell *= std::floor((double(b.max[a]) - double(b.min[a])) / spacing + 1e-9) + 1.0;
        n += cell;
    }
    return n;
}

/// An upper bound on the points of a maximal Poisson-disk sampling with minimum distance r:
/// balls of radius r/2 around them are disjoint and lie in the boxes grown by r/2.
inline double poisson_points(const std::vector<PlacementBox>& boxes, double r) {
    double volume = 0.0;
    for (const auto& b : boxes) {
        double v = 1.0;
        for (int a = 0; a < 3; ++a) v *= double(b.max[a]) - double(b.min[a]) + r;
        volume += v;
    }
    return volume / (std::acos(-1.0) / 6.0 * r * r * r);
}

/// Bytes a dense placement of `points` holds through culling and the bake's bookkeeping.
inline double placement_bytes(double points) { return points * 64.0; }

/// Voxels in the boxes at voxel size h.
inline double box_voxels(const std::vector<PlacementBox>& boxes, double h) {
    double n = 0.0;
    for (const auto& b : boxes) {
        double cell = 1.0;
        for (int a = 0; a < 3; ++a) cell *= std::ceil((double(b.max[a]) - double(b.min[a])) / h) + 1.0;
        n += cell;
    }
    return n;
}

/// OpenVDB's sparse float grid with its construction temporaries (the closest-triangle index
/// grid of mesh-to-volume): 16 bytes per active voxel.
inline double distance_field_bytes(double voxels) { return voxels * 16.0; }

/// The simplifier's peak for `probes` probes and `eps` EPs with `row` floats per coefficient
/// row: 2.43 GB measured for 10^6 probes and 2x10^6 EPs of SH3 (docs/performance.md), with
/// room above it.
inline double simplify_bytes(double probes, double eps, double row) {
    return probes * (1600.0 + 8.0 * row) + eps * (400.0 + 4.0 * row);
}

/// A lower bound on a bake's time: every sample casts at least one ray per bounce plus one, at
/// no more than 30 million rays per second per thread (the tracer reaches about 5).
inline double bake_seconds(double points, double samples, double bounces, double threads) {
    return points * samples * (bounces + 1.0) / (30e6 * std::max(1.0, threads));
}

}  // namespace estimate
}  // namespace probeplace
