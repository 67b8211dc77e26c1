/// @file
/// @brief Where the EPs look: which probes' stars meet the EP occupancy and hold no EP (the
/// probes the simplifier would remove for free), and the occupancy samples in the cells of a
/// kept set where held-out points show large errors. What `probeplace run` uses to scale and
/// place its EPs and to run the validation gate (README, "The tool"; docs/formats.md, report@1
/// `evaluation` and `validation_gate`). Needs the core and the k-nearest layer, like
/// simplify_probe_set.hpp.
///
/// A probe's **star** is every point whose interpolation reads it with a positive weight: the
/// union of its Delaunay tetrahedra, or the points of which it is one of the k nearest. Whether a
/// star meets the occupancy is decided on occupancy samples (for example one random point per
/// occupancy voxel: scatter_stratified of the vdb layer at the voxel count), so a star that meets the
/// occupancy in less than a voxel may be missed.
///
/// ```
/// probeplace::StarCoverage<probeplace::DelaunayConnectivity> stars(dense.positions, samples, {});
/// std::size_t want = 4 * stars.meeting();                  // EPs per probe whose star meets it
/// probeplace::CoverageReport c = stars.measure(eps);      // c.uncovered, c.fill: one sample each
/// ```
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <chrono>
#include <map>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/simplify_probe_set.hpp"

namespace probeplace {

/// What StarCoverage::measure found.
struct CoverageReport {
    std::size_t probes = 0;       ///< probes in the set
    std::size_t meeting = 0;      ///< probes whose star holds an occupancy sample
    std::size_t without_ep = 0;   ///< of those, the probes whose star holds no EP
    /// The probes counted in without_ep, ascending, and for each the occupancy sample in its star
    /// that it weighs most (ties: the lower index): an EP there puts the probe in play.
    std::vector<std::uint32_t> uncovered, fill;
    /// without_ep / meeting (0 when no star meets the occupancy).
    double fraction_without_ep() const { return meeting ? double(without_ep) / double(meeting) : 0.0; }
};

/// The stars of a probe set against occupancy samples (see the file comment). Builds connectivity
/// C over every probe once; measure() then locates any EP set in it.
template <class C>
class StarCoverage {
public:
    /// `lattice` as in ConnectivityBuilder (0: chosen from the probes); `choice.neighbours` sets k.
    StarCoverage(const std::vector<glm::vec3>& probes, const std::vector<glm::vec3>& samples,
                 const ConnectivityChoice& choice, double lattice = 0.0)
        : best_(probes.size(), kNone), best_weight_(probes.size(), 0.0f) {
        std::vector<std::uint32_t> all(probes.size());
        for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
        ConnectivityBuilder<C> builder{&probes, &samples, lattice, choice.neighbours};
        builder(all, connectivity_);
        builder.keep_lattice_of(connectivity_);
        lattice_ = builder.lattice;
        const int slots = detail::influence_count(connectivity_);
        for (std::size_t s = 0; s < samples.size(); ++s) {
            const std::uint32_t* ids = connectivity_.influence_probes(s);
            const float* w = connectivity_.influence_weights(s);
            for (int k = 0; k < slots; ++k)
                if (ids[k] != kNone && w[k] > best_weight_[ids[k]]) {
                    best_weight_[ids[k]] = w[k];
                    best_[ids[k]] = static_cast<std::uint32_t>(s);
                }
        }
        for (const auto b : best_) meeting_ += b != kNone;
    }

    /// Probes whose star holds an occupancy sample.
    std::size_t meeting() const { return meeting_; }
    /// The lattice the connectivity snapped to (pass it on to later builds over subsets).
    double lattice() const { return lattice_; }

    /// Which of the meeting probes' stars hold none of `eps`.
    CoverageReport measure(const std::vector<glm::vec3>& eps) {
        connectivity_.attach_points(eps.data(), eps.size());
        std::vector<std::uint8_t> holds(best_.size(), 0);
        const int slots = detail::influence_count(connectivity_);
        for (std::size_t e = 0; e < eps.size(); ++e) {
            const std::uint32_t* ids = connectivity_.influence_probes(e);
            const float* w = connectivity_.influence_weights(e);
            for (int k = 0; k < slots; ++k)
                if (ids[k] != kNone && w[k] > 0.0f) holds[ids[k]] = 1;
        }
        CoverageReport r;
        r.probes = best_.size();
        r.meeting = meeting_;
        for (std::uint32_t p = 0; p < best_.size(); ++p)
            if (best_[p] != kNone && !holds[p]) {
                r.uncovered.push_back(p);
                r.fill.push_back(best_[p]);
            }
        r.without_ep = r.uncovered.size();
        return r;
    }

private:
    C connectivity_;
    std::vector<std::uint32_t> best_;
    std::vector<float> best_weight_;
    std::size_t meeting_ = 0;
    double lattice_ = 0.0;
};

/// The cells of the kept probes `kept` (ids into `positions`, ascending) that contain one of the
/// points `at`: for each such cell, the indices of the `at` points, of the `samples` and of the
/// `eps` that lie in it. A cell is the set of probes an interpolation reads: a kept tetrahedron,
/// or a set of k nearest kept probes. Cells come in the order of their probe ids; indices ascend.
struct CellContents {
    std::vector<std::uint32_t> at, samples, eps;
};
template <class C>
std::vector<CellContents> cells_of(const std::vector<glm::vec3>& positions, const std::vector<std::uint32_t>& kept,
                                   const std::vector<glm::vec3>& at, const std::vector<glm::vec3>& samples,
                                   const std::vector<glm::vec3>& eps, double lattice, int neighbours) {
    using Key = std::array<std::uint32_t, C::kInfluences>;
    C connectivity;
    ConnectivityBuilder<C> builder{&positions, &at, lattice, neighbours};
    builder(kept, connectivity);
    const auto key_of = [&](std::size_t point) {
        Key key;
        const std::uint32_t* ids = connectivity.influence_probes(point);
        std::copy(ids, ids + C::kInfluences, key.begin());
        std::sort(key.begin(), key.end());
        return key;
    };
    std::map<Key, CellContents> cells;
    for (std::size_t i = 0; i < at.size(); ++i) cells[key_of(i)].at.push_back(static_cast<std::uint32_t>(i));
    const auto sort_into = [&](const std::vector<glm::vec3>& points, std::vector<std::uint32_t> CellContents::*field) {
        connectivity.attach_points(points.data(), points.size());
        for (std::size_t i = 0; i < points.size(); ++i) {
            const auto it = cells.find(key_of(i));
            if (it != cells.end()) (it->second.*field).push_back(static_cast<std::uint32_t>(i));
        }
    };
    sort_into(samples, &CellContents::samples);
    sort_into(eps, &CellContents::eps);
    std::vector<CellContents> out;
    out.reserve(cells.size());
    for (auto& [key, cell] : cells) out.push_back(std::move(cell));
    return out;
}

/// The validation gate's settings (simplify_with_gate).
struct GateSettings {
    /// The gate holds when the validation error is at most the tolerance plus this, in
    /// percentage points.
    double margin_points = 0.25;
    int max_rounds = 4;                ///< rounds of added EPs after the first simplification
    std::size_t max_points = 0;        ///< the most EPs in all (0: no limit)
    std::size_t min_per_cell = 8;      ///< EPs a failing cell gets at least, per round
};

/// One simplification of the gated run.
struct GateRound {
    std::size_t evaluation_points = 0, added = 0, kept = 0;
    std::size_t failing_cells = 0, failing_points = 0;  ///< cells given EPs, and the validation points in them
    double training_percent = 0.0, validation_percent = 0.0;
    double seconds = 0.0, simplify_seconds = 0.0;  ///< the round's, and its simplification's
};

/// What simplify_with_gate returns: the last simplification, the EPs (and reference rows, if
/// the input had them) it ran on, every round, and whether the gate held.
struct GatedResult {
    SimplifyResult result;
    std::vector<glm::vec3> evaluation_points;
    std::vector<float> reference;
    std::vector<GateRound> rounds;
    bool held = false;
    /// Why no more EPs were added: "held", "rounds" (max_rounds spent), "points" (max_points
    /// reached), "no samples" (the failing cells hold no unused sample), "not a tolerance stop"
    /// (a target count or fraction, or a cancel, stopped the run: the tolerance made no promise).
    std::string ended;
};

/// The error of the set `kept` of `dense` at each of `points` (percent: the metric's mean over
/// the point's samples), against `reference` rows, or the dense set interpolated when empty (as
/// simplify_probe_set measures).
template <class E, class C>
std::vector<double> point_errors(const ProbeSet& dense, const std::vector<std::uint32_t>& kept,
                                 const std::vector<glm::vec3>& points, const std::vector<float>& reference,
                                 const MetricSettings& ms, double lattice, int neighbours) {
    const auto probes = coefficient_rows<E>(dense.coefficients);
    std::vector<std::uint32_t> all(dense.positions.size());
    for (std::uint32_t i = 0; i < all.size(); ++i) all[i] = i;
    const std::vector<float>* visibility = dense.visibility.empty() ? nullptr : &dense.visibility;
    const auto truth = reference.empty()
                           ? interpolate_subset<E, C>(dense.positions, all, probes, points, lattice, neighbours, visibility)
                           : coefficient_rows<E>(reference);
    const auto values = interpolate_subset<E, C>(dense.positions, kept, probes, points, lattice, neighbours, visibility);
    Metric<E> metric(ms);
    metric.set_reference(truth.data(), truth.size());
    std::vector<double> out(values.size());
    for (std::size_t i = 0; i < values.size(); ++i)
        out[i] = metric.to_percent(metric.point_error(i, values[i])) * double(values.size());
    return out;
}

/// Simplification with the validation error as a gate: simplify `dense` (with its EPs) as
/// `request` asks; while the error at request.validation exceeds the tolerance by more than
/// the margin, find the kept cells where the EPs misjudge the error (the validation points in the
/// cell err by more than the tolerance, and by more than the tolerance above the cell's own EPs:
/// the cell is sampled too thinly to see its error), add EPs there from `samples` (each such cell
/// gets max(min_per_cell, the EPs it holds) more, and enough to reach twice the mean EP density
/// over the samples, evenly spread over its unused samples), and simplify again from the dense
/// set. EPs are added only in cells, never at the validation points themselves, so the
/// validation points stay held out and measure the cells' error.
///   accept(points) -> a flag per point: 1 where an added EP may stand (for example outside
///   geometry); reference(points) -> their reference rows, for inputs with a reference (the
///   ground truth), else not called.
/// request.validation must be set; request.settings.tolerance_percent must be >= 0.
template <class Accept, class Reference>
GatedResult simplify_with_gate(const ProbeSet& dense, SimplifyRequest request, const std::vector<glm::vec3>& samples,
                               const GateSettings& gate, Accept&& accept, Reference&& reference) {
    if (!request.validation) throw Error("simplify_with_gate: the request has no validation points");
    const double tolerance = request.settings.tolerance_percent;
    if (!(tolerance >= 0.0)) throw Error("simplify_with_gate: the gate needs a tolerance");
    GatedResult out;
    ProbeSet work = dense;
    std::vector<std::uint8_t> used(samples.size(), 0);
    for (int round = 0;; ++round) {
        const auto t0 = std::chrono::steady_clock::now();
        out.result = simplify_probe_set(work, request);
        GateRound r;
        r.simplify_seconds = detail::seconds_since(t0);
        r.evaluation_points = work.evaluation_points.size();
        r.kept = out.result.kept_ids.size();
        r.training_percent = out.result.error_percent;
        r.validation_percent = out.result.validation_error_percent.value_or(0.0);
        if (!out.rounds.empty()) r.added = r.evaluation_points - out.rounds.back().evaluation_points;
        const auto finish_round = [&](const char* why) {
            r.seconds += detail::seconds_since(t0);
            out.rounds.push_back(r);
            out.ended = why;
        };
        if (r.validation_percent <= tolerance + gate.margin_points) {
            out.held = true;
            finish_round("held");
            break;
        }
        const StopReason stop = out.result.record.stop;
        if (stop == StopReason::target || stop == StopReason::cancelled) { finish_round("not a tolerance stop"); break; }
        if (round >= gate.max_rounds) { finish_round("rounds"); break; }
        if (gate.max_points && work.evaluation_points.size() >= gate.max_points) { finish_round("points"); break; }
        // Where the EPs misjudge the kept set: cells whose validation points' mean error is above
        // the tolerance and above the mean error of the cell's own EPs by more than the tolerance.
        std::vector<CellContents> cells;
        std::vector<double> held_out, trained;
        with_encoding(work.encoding, [&](auto encoding) {
            with_connectivity(request.connectivity, [&](auto connectivity) {
                using E = typename decltype(encoding)::type;
                using C = typename decltype(connectivity)::type;
                const double lattice = out.result.lattice;
                const int k = request.connectivity.neighbours;
                const ValidationPoints& v = *request.validation;
                held_out = point_errors<E, C>(work, out.result.kept_ids, v.points, v.reference, request.metric, lattice, k);
                trained = point_errors<E, C>(work, out.result.kept_ids, work.evaluation_points, work.reference,
                                             request.metric, lattice, k);
                cells = cells_of<C>(work.positions, out.result.kept_ids, v.points, samples, work.evaluation_points, lattice, k);
            });
        });
        const auto mean_of = [](const std::vector<double>& e, const std::vector<std::uint32_t>& ids) {
            double sum = 0.0;
            for (const auto i : ids) sum += e[i];
            return ids.empty() ? 0.0 : sum / double(ids.size());
        };
        std::vector<std::uint32_t> chosen;
        for (const CellContents& cell : cells) {
            const double seen = mean_of(trained, cell.eps), actual = mean_of(held_out, cell.at);
            if (!(actual > tolerance && actual > seen + tolerance)) continue;
            ++r.failing_cells;
            r.failing_points += cell.at.size();
            std::vector<std::uint32_t> unused;
            for (const auto s : cell.samples)
                if (!used[s]) unused.push_back(s);
            // At least double the cell's EPs, and reach twice the mean EP density (EPs per sample).
            const double share = 2.0 * double(work.evaluation_points.size()) * double(cell.samples.size()) /
                                 double(std::max<std::size_t>(1, samples.size()));
            const std::size_t want =
                std::min(unused.size(), std::max({gate.min_per_cell, cell.eps.size(),
                                                  static_cast<std::size_t>(std::max(0.0, std::ceil(share) - double(cell.eps.size())))}));
            for (std::size_t k = 0; k < want; ++k) chosen.push_back(unused[k * unused.size() / want]);
        }
        std::sort(chosen.begin(), chosen.end());
        chosen.erase(std::unique(chosen.begin(), chosen.end()), chosen.end());
        if (gate.max_points && work.evaluation_points.size() + chosen.size() > gate.max_points)
            chosen.resize(gate.max_points - work.evaluation_points.size());
        std::vector<glm::vec3> candidates;
        for (const auto s : chosen) {
            used[s] = 1;
            candidates.push_back(samples[s]);
        }
        const std::vector<std::uint8_t> ok = accept(candidates);
        std::vector<glm::vec3> added;
        for (std::size_t i = 0; i < candidates.size(); ++i)
            if (ok[i]) added.push_back(candidates[i]);
        if (added.empty()) { finish_round("no samples"); break; }
        if (!work.reference.empty()) {
            const std::vector<float> rows = reference(added);
            work.reference.insert(work.reference.end(), rows.begin(), rows.end());
        }
        work.evaluation_points.insert(work.evaluation_points.end(), added.begin(), added.end());
        request.spatial_order = true;  // the added EPs break the input's spatial order
        r.seconds = detail::seconds_since(t0);
        out.rounds.push_back(r);
    }
    out.evaluation_points = std::move(work.evaluation_points);
    out.reference = std::move(work.reference);
    return out;
}

}  // namespace probeplace
