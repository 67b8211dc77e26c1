/// @file
/// @brief The simplifier: repeatedly removes the probe whose removal raises the global EP error
/// least (Vardis et al. 2021), with a priority queue of stamped costs and local updates, plus
/// the paper's exhaustive strategy kept as a reference.
///
/// Cost of removing probe p = the change of the global error sum, which only involves the EPs
/// whose interpolation uses p; it is computed from the connectivity's trial removal. After a
/// removal, the probes whose cost changed (Connectivity::Trial::refresh) get new stamps:
/// - eager: their costs are recomputed at once; this reproduces the exhaustive strategy.
/// - lazy: they are marked dirty and recomputed only when their (stale) entry reaches the top.
/// Ties are broken by the lower probe index. In eager mode the heap's best remaining entry joins
/// each refresh batch, so the next winner is the batch's best and its trial, kept by the worker
/// that computed it, is committed as is: no trial runs outside the (parallel) batches.
/// The removal record lists every removal and the error after it, so any prefix is a valid
/// smaller set (apply_prefix).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <queue>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "probeplace/core/encodings.hpp"
#include "probeplace/core/error.hpp"
#include "probeplace/core/geometry.hpp"
#include "probeplace/core/metric.hpp"
#include "probeplace/core/parallel.hpp"

namespace probeplace {

enum class QueueMode { eager, lazy };
enum class StopReason { target, tolerance, no_candidates, cancelled };

inline const char* to_string(StopReason r) {
    switch (r) {
        case StopReason::target: return "target";
        case StopReason::tolerance: return "tolerance";
        case StopReason::no_candidates: return "no_candidates";
        case StopReason::cancelled: return "cancelled";
    }
    return "unknown";
}

/// When to stop and how to run. The first condition met stops the loop.
struct SimplifySettings {
    std::size_t target_count = 0;     ///< stop when this many probes remain (0: no count target)
    double target_fraction = 0.0;     ///< or when ceil(fraction * N) remain (0: none)
    double tolerance_percent = 3.0;   ///< never exceed this global error (< 0: no tolerance)
    QueueMode mode = QueueMode::eager;
    unsigned threads = 1;             ///< workers for cost computations (std::thread)
    /// Workers to use instead of starting `threads` new ones, e.g. a pool an engine or tool
    /// keeps across runs (starting and joining threads costs ~60 us per run). Not shared with
    /// a concurrent run.
    ThreadPool* pool = nullptr;
    /// Called after each removal with (removed so far, probes left, error %). Return false to
    /// cancel; the record then ends with StopReason::cancelled and stays valid.
    std::function<bool(std::size_t, std::size_t, double)> progress;
};

/// The full removal order and the global error (percent) after each removal.
struct RemovalRecord {
    std::vector<std::uint32_t> order;
    std::vector<double> error_after;
    double initial_error = 0.0;
    StopReason stop = StopReason::no_candidates;
    std::size_t cost_evaluations = 0;
};

/// Kept probe ids (ascending) after applying the first `count` removals of a record.
inline std::vector<std::uint32_t> apply_prefix(const RemovalRecord& record, std::size_t count,
                                               std::size_t probe_count) {
    if (count > record.order.size())
        throw InputError("apply_prefix: the record has " + std::to_string(record.order.size()) +
                         " removals, asked for " + std::to_string(count));
    std::vector<std::uint8_t> gone(probe_count, 0);
    for (std::size_t i = 0; i < count; ++i) gone[record.order[i]] = 1;
    std::vector<std::uint32_t> kept;
    for (std::uint32_t p = 0; p < probe_count; ++p)
        if (!gone[p]) kept.push_back(p);
    return kept;
}

namespace detail {
/// Neumaier-compensated sum, so that a long run of += cost keeps the error curve exact to far
/// below the 1e-6 the tests ask for.
struct CompensatedSum {
    double sum = 0.0, carry = 0.0;
    void add(double x) {
        const double t = sum + x;
        carry += std::fabs(sum) >= std::fabs(x) ? (sum - t) + x : (x - t) + sum;
        sum = t;
    }
    double value() const { return sum + carry; }
};

/// The blend of the first `Count` coefficients (all by default; the others are left as they
/// were: each output component depends on its own input components alone).
/// `slots`: how many leading influences can be in use (C::kInfluences by default; fewer for a
/// connectivity that leaves its trailing slots unused, see influence_count below).
template <class E, class C, int Count = E::kCount>
void blend_influences(const typename E::Coefficients* probes, const std::uint32_t* ids,
                      const float* weights, typename E::Coefficients& out, int slots = C::kInfluences) {
    // On the coefficients as one flat float array (the same operations in the same order as
    // per-component vec3 arithmetic, but a loop that vectorises: half of the blend's
    // instructions on SH3).
    static_assert(sizeof(typename E::Coefficients) == 3 * E::kCount * sizeof(float), "packed RGB coefficients");
    static_assert(Count >= 1 && Count <= E::kCount, "coefficient count");
    constexpr int n = 3 * Count;
    float sum[n] = {};
    for (int i = 0; i < slots; ++i) {
        if (ids[i] == 0xFFFFFFFFu || weights[i] == 0.0f) continue;
        float c[n];
        std::memcpy(c, &probes[ids[i]], sizeof c);
        const float w = weights[i];
        for (int k = 0; k < n; ++k) sum[k] += w * c[k];
    }
    std::memcpy(&out, sum, sizeof sum);
}

/// How many leading influence slots of C can be in use: c.influence_count() where C has one
/// (k-nearest with a run-time k below K leaves the rest as no probe, weight 0), else
/// C::kInfluences. Reading only those gives the same blends, and the memo the same keys.
template <class C, class = void>
struct has_influence_count : std::false_type {};
template <class C>
struct has_influence_count<C, std::void_t<decltype(std::declval<const C&>().influence_count())>> : std::true_type {};
template <class C>
int influence_count(const C& c) {
    if constexpr (has_influence_count<C>::value) return c.influence_count();
    else return C::kInfluences;
}

/// Whether C declares kReplicable = true: independent copies that identical commits keep
/// identical.
template <class C, class = void>
struct replicable : std::false_type {};
template <class C>
struct replicable<C, std::void_t<decltype(C::kReplicable)>> : std::bool_constant<C::kReplicable> {};

/// C::complete(trial, workspace) where C has it (a trial that builds only what its cost needs).
template <class C, class = void>
struct has_complete : std::false_type {};
template <class C>
struct has_complete<C, std::void_t<decltype(std::declval<const C&>().complete(
                           std::declval<typename C::Trial&>(), std::declval<typename C::Workspace&>()))>>
    : std::true_type {};

/// C::LocationCache where C has one (a cache of EP locations that trials share; see
/// delaunay_connectivity.hpp), else an empty type.
struct NoLocationCache {};
template <class C, class = void>
struct location_cache { using type = NoLocationCache; };
template <class C>
struct location_cache<C, std::void_t<typename C::LocationCache>> { using type = typename C::LocationCache; };

inline std::size_t target_of(const SimplifySettings& s, std::size_t n) {
    std::size_t target = 0;
    if (s.target_count > 0) target = s.target_count;
    if (s.target_fraction > 0) {
        if (!(s.target_fraction <= 1.0))
            throw InputError("target fraction must be in (0, 1], got " + std::to_string(s.target_fraction));
        target = std::max(target, static_cast<std::size_t>(std::ceil(s.target_fraction * static_cast<double>(n))));
    }
    return target;
}
}  // namespace detail

/// Interpolated coefficients at every EP of a connectivity (the dense reference of the paper).
template <class E, class C>
std::vector<typename E::Coefficients> interpolate_points(const C& connectivity,
                                                         const typename E::Coefficients* probes) {
    std::vector<typename E::Coefficients> out(connectivity.point_count());
    for (std::size_t e = 0; e < out.size(); ++e)
        detail::blend_influences<E, C>(probes, connectivity.influence_probes(e),
                                       connectivity.influence_weights(e), out[e], detail::influence_count(connectivity));
    return out;
}

/// Global error (percent) of a connectivity's current interpolation against the metric's
/// reference, recomputed from scratch.
template <class E, class C>
double global_error(const C& connectivity, const typename E::Coefficients* probes,
                    const Metric<E>& metric) {
    detail::CompensatedSum sum;
    typename E::Coefficients c;
    for (std::size_t e = 0; e < connectivity.point_count(); ++e) {
        detail::blend_influences<E, C>(probes, connectivity.influence_probes(e),
                                       connectivity.influence_weights(e), c, detail::influence_count(connectivity));
        sum.add(metric.point_error(e, c));
    }
    return metric.to_percent(sum.value());
}

/// The priority-queue simplifier over connectivity C (see the file comment). The connectivity
/// must have its EPs attached and the metric its reference set (one entry per EP). The
/// connectivity is modified: after run() it holds the simplified set.
template <class E, class C>
class Simplifier {
public:
    using Coefficients = typename E::Coefficients;

    /// probes: N coefficient sets (N = connectivity.probe_count()). pinned: optional N flags of
    /// probes that are never removed; probes the connectivity cannot remove are pinned too.
    Simplifier(C& connectivity, const Coefficients* probes, const Metric<E>& metric,
               const std::uint8_t* pinned = nullptr)
        : c_(connectivity), probes_(probes), metric_(metric), slots_(detail::influence_count(connectivity)) {
        const std::size_t n = c_.probe_count();
        if (metric.point_count() != c_.point_count())
            throw InputError("Simplifier: the metric's reference has " + std::to_string(metric.point_count()) +
                             " evaluation points but the connectivity has " + std::to_string(c_.point_count()));
        pinned_.assign(n, 0);
        for (std::size_t p = 0; p < n; ++p)
            pinned_[p] = (pinned && pinned[p]) || !c_.removable(static_cast<std::uint32_t>(p)) ? 1 : 0;
        point_error_.resize(c_.point_count());
        Coefficients c;
        for (std::size_t e = 0; e < point_error_.size(); ++e) {
            detail::blend_influences<E, C>(probes_, c_.influence_probes(e), c_.influence_weights(e), c, slots_);
            point_error_[e] = metric_.point_error(e, c);
            sum_.add(point_error_[e]);
        }
    }

    double error_percent() const { return metric_.to_percent(sum_.value()); }
    bool pinned(std::uint32_t p) const { return pinned_[p] != 0; }
    std::size_t live_count() const { return live_; }

    RemovalRecord run(const SimplifySettings& settings) {
        const std::size_t n = c_.probe_count();
        live_ = 0;
        for (std::uint32_t p = 0; p < n; ++p) live_ += c_.is_live(p) ? 1 : 0;
        const std::size_t target = detail::target_of(settings, n);
        RemovalRecord record;
        record.initial_error = error_percent();
        const bool use_tolerance = settings.tolerance_percent >= 0;
        if (use_tolerance && record.initial_error > settings.tolerance_percent) {
            record.stop = StopReason::tolerance;
            return record;
        }
        std::unique_ptr<ThreadPool> own_pool;
        if (!settings.pool) own_pool = std::make_unique<ThreadPool>(settings.threads);
        ThreadPool& pool = settings.pool ? *settings.pool : *own_pool;
        // One heap block per worker, on cache lines of its own: a worker writes its scratch
        // headers constantly, and sharing a line with the other worker's data (or the caller's)
        // made the main thread's trials a third slower on two cores.
        workers_.clear();
        for (unsigned w = 0; w < pool.size(); ++w) workers_.push_back(std::make_unique<Worker>());
        // One location cache for all workers, so that what a trial finds in it depends on the
        // trials before it alone, not on which worker ran them: the same result for any thread
        // count (its entries for different probes are written by different trials).
        if constexpr (!std::is_same_v<Locations, detail::NoLocationCache>) {
            c_.prepare(locations_);
            for (const auto& w : workers_) C::use_cache(w->workspace, &locations_);
        }
        // Replicas pay off while a set's data stays in the cores' caches (office case, two
        // threads: -4%); at 10^5 probes trials miss to memory either way (18.8-19.8 s with or
        // without) and a copy would cost 49 MB, so large sets share the caller's.
        replicate_ = false;
        if constexpr (detail::replicable<C>::value) replicate_ = pool.size() > 1 && n <= kReplicateUpTo;
        // About two slots per EP, at most 2^18 (12 MB per worker at 4 probes): with 2^21 slots
        // (100 MB) the 10^6-probe case took 266 s instead of 227 s (a random DRAM access per
        // evaluation costs more than the hits save).
        memo_size_ = 1024;
        while (memo_size_ < 2 * c_.point_count() && memo_size_ < (std::size_t(1) << 18)) memo_size_ <<= 1;
        stamp_.assign(n, 0);
        dirty_.assign(n, 0);
        cost_.assign(n, std::numeric_limits<double>::infinity());
        epoch_ = 1;  // slots computed in an older epoch hold trials of a previous state

        // Initial costs, in parallel; each depends on its probe alone.
        std::vector<std::uint32_t> candidates;
        for (std::uint32_t p = 0; p < n; ++p)
            if (c_.is_live(p) && !pinned_[p]) candidates.push_back(p);
        compute_batch(pool, candidates);
        record.cost_evaluations += candidates.size();
        Heap heap;
        for (const std::uint32_t p : candidates)
            if (std::isfinite(cost_[p])) heap.push({cost_[p], p, stamp_[p]});

        while (live_ > target) {
            if (heap.empty()) { record.stop = StopReason::no_candidates; return record; }
            const Entry top = heap.top();
            heap.pop();
            if (top.stamp != stamp_[top.probe] || !c_.is_live(top.probe)) continue;
            if (dirty_[top.probe]) {
                dirty_[top.probe] = 0;
                cost_[top.probe] = cost_of(top.probe, *workers_[0], main_slot_);
                ++record.cost_evaluations;
                ++stamp_[top.probe];
                if (std::isfinite(cost_[top.probe])) heap.push({cost_[top.probe], top.probe, stamp_[top.probe]});
                continue;
            }
            // The winner's trial: kept from the latest batch when it was that batch's best (the
            // trial is deterministic, so it is the one that was costed), else recomputed.
            Slot* slot = current_slot(top.probe);
            double cost = slot ? slot->cost : 0.0;
            if (!slot) {
                slot = &main_slot_;
                cost = cost_of(top.probe, *workers_[0], *slot);
                ++record.cost_evaluations;
            }
            if (!std::isfinite(cost)) continue;
            const double next = metric_.to_percent(sum_.value() + cost);
            if (use_tolerance && next > settings.tolerance_percent) {
                record.stop = StopReason::tolerance;
                return record;
            }
            // The winner's trial gets what commit needs, once, before its commit is repeated
            // on the replicas (Delaunay: the hole's tetrahedra no EP reached).
            if constexpr (detail::has_complete<C>::value) c_.complete(slot->trial, workers_[0]->workspace);
            // With replicas one commit behind (always, in eager mode), the caller's own commit
            // waits for the next batch, where it runs beside the workers' (the serial part of a
            // step was ~3 us, mostly this commit). Until then only the EP errors, the record
            // and the queue are touched, and nothing reads the connectivity's changed parts.
            const bool defer = replicate_ && settings.mode == QueueMode::eager && replicas_at(epoch_);
            if (!defer) c_.commit(slot->trial);
            ++epoch_;
            for (std::size_t i = 0; i < slot->trial.affected_count(); ++i)
                point_error_[slot->trial.point(i)] = slot->errors[i];
            sum_.add(cost);
            --live_;
            ++stamp_[top.probe];
            record.order.push_back(top.probe);
            record.error_after.push_back(error_percent());
            refresh_.clear();
            for (const std::uint32_t u : slot->trial.refresh())
                if (c_.is_live(u) && !pinned_[u]) refresh_.push_back(u);
            // The slot is scratch from here on (its epoch is past): its trial becomes the one
            // the replicas repeat.
            if (replicate_) std::swap(committed_, slot->trial);
            if (settings.mode == QueueMode::eager) {
                for (const std::uint32_t u : refresh_) ++stamp_[u];  // their old entries are stale
                // Speculation: the best remaining entry is the next winner unless a refreshed
                // probe beats it, so with it in the batch the next winner is the batch's best,
                // whose trial each worker keeps: the next step needs no trial of its own.
                while (!heap.empty() && (heap.top().stamp != stamp_[heap.top().probe] || !c_.is_live(heap.top().probe)))
                    heap.pop();
                const std::size_t refreshed = refresh_.size();
                if (!heap.empty()) refresh_.push_back(heap.top().probe);
                compute_batch(pool, refresh_, defer);
                record.cost_evaluations += refresh_.size();
                for (std::size_t i = 0; i < refreshed; ++i) {
                    const std::uint32_t u = refresh_[i];
                    if (std::isfinite(cost_[u])) heap.push({cost_[u], u, stamp_[u]});
                }
            } else {
                for (const std::uint32_t u : refresh_) dirty_[u] = 1;
            }
            if (settings.progress && !settings.progress(record.order.size(), live_, record.error_after.back())) {
                record.stop = StopReason::cancelled;
                return record;
            }
        }
        record.stop = StopReason::target;
        return record;
    }

private:
    struct Entry {
        double cost;
        std::uint32_t probe;
        std::uint32_t stamp;
    };
    /// The removal order: lower cost first, ties by the lower probe index.
    static bool precedes(double a_cost, std::uint32_t a, double b_cost, std::uint32_t b) {
        return a_cost < b_cost || (a_cost == b_cost && a < b);
    }
    struct Later {  // min-heap on (cost, probe)
        bool operator()(const Entry& a, const Entry& b) const { return precedes(b.cost, b.probe, a.cost, a.probe); }
    };
    using Heap = std::priority_queue<Entry, std::vector<Entry>, Later>;
    /// A trial with its per-EP errors and cost, tagged with the probe and the epoch (commit
    /// count) it was computed in; it can be committed only in that epoch.
    struct Slot {
        typename C::Trial trial;
        std::vector<double> errors;
        double cost = 0.0;
        std::uint32_t probe = 0xFFFFFFFFu;
        std::uint64_t epoch = 0;
    };

    struct Worker;

    /// Whether every extra worker's replica has had exactly the commits up to epoch e.
    bool replicas_at(std::uint64_t e) const {
        for (std::size_t w = 1; w < workers_.size(); ++w)
            if (!workers_[w]->replica || workers_[w]->replica_epoch != e) return false;
        return true;
    }

    /// The slot holding p's trial of the current state, or null.
    Slot* current_slot(std::uint32_t p) {
        for (const auto& w : workers_)
            if (w->has_best && w->best.probe == p && w->best.epoch == epoch_) return &w->best;
        if (main_slot_.probe == p && main_slot_.epoch == epoch_) return &main_slot_;
        return nullptr;
    }

    /// One memo entry: an EP, its interpolation (probe ids and weights, bit for bit) and the
    /// EP's error under it.
    struct MemoEntry {
        std::uint32_t point = 0xFFFFFFFFu;
        std::uint32_t probes[C::kInfluences];
        float weights[C::kInfluences];
        double error = 0.0;
        /// Over the first `slots` influences (the others are unused: no probe, weight 0).
        bool matches(std::uint32_t e, const std::uint32_t* ids, const float* w, int slots) const {
            const std::size_t n = static_cast<std::size_t>(slots);
            return point == e && std::memcmp(probes, ids, n * sizeof *probes) == 0 &&
                   std::memcmp(weights, w, n * sizeof *weights) == 0;
        }
    };
    static std::size_t memo_slot(const std::vector<MemoEntry>& memo, std::uint32_t e,
                                 const std::uint32_t* ids, const float* w, int slots) {
        std::uint64_t h = detail::splitmix64(e);
        for (int j = 0; j < slots; ++j) {
            std::uint32_t bits;
            std::memcpy(&bits, &w[j], sizeof bits);
            h = detail::splitmix64(h ^ ((static_cast<std::uint64_t>(ids[j]) << 32) | bits));
        }
        return static_cast<std::size_t>(h & (memo.size() - 1));
    }

    /// Change of the global error sum if p were removed (+inf when it cannot be); the trial and
    /// the new per-EP errors are left in s. Uses worker w's workspace and memo.
    double cost_of(std::uint32_t p, Worker& worker, Slot& s) const {
        typename C::Workspace& ws = worker.workspace;
        std::vector<MemoEntry>& memo = worker.memo;
        // Allocated and cleared by the worker's own thread, on first use: its lines start out
        // in that core's cache instead of the caller's.
        if (memo.size() != memo_size_) memo.assign(memo_size_, MemoEntry{});
        s.probe = p;
        s.epoch = epoch_;
        s.cost = std::numeric_limits<double>::infinity();
        const C& connectivity = worker.replica ? *worker.replica : c_;
        if (!connectivity.trial_removal(p, ws, s.trial)) return s.cost;
        s.errors.resize(s.trial.affected_count());
        detail::CompensatedSum delta;
        Coefficients c{};  // zeroed once: in average mode only the leading ones are blended
        const bool mean_only = metric_.reads_mean_only();
        const std::size_t affected = s.trial.affected_count();
        // On large sets the memo entries, the EPs' errors and reference samples and the probes'
        // coefficients are random reads from memory, and the loop below, one EP at a time,
        // waited on each in turn (the memo entry's load alone was 40% of this function at 10^6
        // probes). So their addresses go out first: all memo entries and EP errors, the
        // coefficients of the probes the new interpolations use (the connectivity's refresh
        // set: the link for Delaunay, the new neighbours for k-nearest), and each EP's reference
        // one EP ahead, when its memo entry will not answer. Hints only: same results.
        std::vector<std::uint32_t>& memo_slots = worker.memo_slots;
        if (memo_slots.size() < affected) memo_slots.resize(affected);
        for (std::size_t i = 0; i < affected; ++i) {
            const std::uint32_t e = s.trial.point(i);
            const std::size_t slot = memo_slot(memo, e, s.trial.probes(i), s.trial.weights(i), slots());
            memo_slots[i] = static_cast<std::uint32_t>(slot);
            PROBEPLACE_PREFETCH(&memo[slot]);
            PROBEPLACE_PREFETCH(&point_error_[e]);
        }
        for (const std::uint32_t u : s.trial.refresh()) detail::prefetch_range(&probes_[u], sizeof(Coefficients));
        for (std::size_t i = 0; i < affected; ++i) {
            const std::uint32_t e = s.trial.point(i);
            const std::uint32_t* ids = s.trial.probes(i);
            const float* weights = s.trial.weights(i);
            const std::size_t slot = memo_slots[i];
            if (i + 1 < affected && !memo[memo_slots[i + 1]].matches(s.trial.point(i + 1), s.trial.probes(i + 1),
                                                                     s.trial.weights(i + 1), slots()))
                metric_.prefetch(s.trial.point(i + 1));
            if (memo[slot].matches(e, ids, weights, slots())) {
                s.errors[i] = memo[slot].error;
            } else {
                // Average mode reads the mean alone: the DC term's blend, for SH a ninth of it.
                if (mean_only) detail::blend_influences<E, C, mean_count<E>::value>(probes_, ids, weights, c, slots());
                else detail::blend_influences<E, C>(probes_, ids, weights, c, slots());
                s.errors[i] = metric_.point_error(e, c);
                MemoEntry entry;
                entry.point = e;
                std::memcpy(entry.probes, ids, sizeof entry.probes);
                std::memcpy(entry.weights, weights, sizeof entry.weights);
                entry.error = s.errors[i];
                memo[slot] = entry;
            }
            delta.add(s.errors[i] - point_error_[e]);
        }
        s.cost = delta.value();
        return s.cost;
    }

    /// Costs of `probes` in parallel; each worker keeps the trial of its best (cost, probe).
    void compute_batch(ThreadPool& pool, const std::vector<std::uint32_t>& probes, bool deferred_commit = false) {
        for (const auto& w : workers_) w->has_best = false;
        // Probe p's trials go to worker p mod T first (the others take what is left): its memo
        // and exact-sign cache then hold p's previous trial, which a refresh mostly repeats.
        const unsigned threads = pool.size();
        owned_.resize(probes.size());
        bounds_.assign(threads + 1, 0);
        for (const std::uint32_t p : probes) ++bounds_[p % threads + 1];
        for (unsigned w = 0; w < threads; ++w) bounds_[w + 1] += bounds_[w];
        fill_.assign(bounds_.begin(), bounds_.end() - 1);
        for (const std::uint32_t p : probes) owned_[fill_[p % threads]++] = p;
        // Each extra worker brings its replica up to date before its first trial. Reading the
        // caller's freshly committed tetrahedra and EP lists from the other core made every
        // trial of both threads ~15% slower than on one thread.
        // With deferred_commit, the caller applies the latest commit to the connectivity itself
        // here too, while the others do theirs: no worker reads the caller's copy.
        const std::function<void(unsigned)> catch_up = [&](unsigned worker) {
            if constexpr (detail::replicable<C>::value) {
                Worker& w = *workers_[worker];
                if (worker == 0) {
                    if (deferred_commit) c_.commit(committed_);
                    return;
                }
                if (w.replica_epoch == epoch_) return;
                if (!w.replica) w.replica = std::make_unique<C>(c_);
                else if (w.replica_epoch + 1 == epoch_) w.replica->commit(committed_);
                else *w.replica = c_;
                w.replica_epoch = epoch_;
            } else {
                (void)worker;
            }
        };
        pool.run_owned(bounds_.data(), [&](std::size_t i, unsigned worker) {
            Worker& w = *workers_[worker];
            const std::uint32_t probe = owned_[i];
            const double cost = cost_of(probe, w, w.work);
            w.costs.push_back({probe, cost});  // applied below: no line shared while running
            if (std::isfinite(cost) &&
                (!w.has_best || precedes(cost, probe, w.best.cost, w.best.probe))) {
                std::swap(w.work, w.best);
                w.has_best = true;
            }
        }, replicate_ ? &catch_up : nullptr);
        for (const auto& w : workers_) {
            for (const auto& pc : w->costs) cost_[pc.first] = pc.second;
            w->costs.clear();
        }
    }

    C& c_;
    const Coefficients* probes_;
    const Metric<E>& metric_;
    const int slots_;  // leading influence slots in use (detail::influence_count)
    /// slots_, as a constant where C has no run-time count (the loops over it then unroll).
    int slots() const {
        if constexpr (detail::has_influence_count<C>::value) return slots_;
        else return C::kInfluences;
    }
    std::vector<std::uint8_t> pinned_, dirty_;
    std::vector<std::uint32_t> stamp_, refresh_, owned_;  // owned_: a batch by owner
    std::vector<std::size_t> bounds_, fill_;
    std::vector<double> cost_, point_error_;
    struct alignas(64) Worker {
        typename C::Workspace workspace;
        Slot work, best;  // best: the lowest (cost, probe) of the latest batch on this worker
        bool has_best = false;
        /// Memo of point errors keyed by EP and interpolation, direct-mapped. A probe's cost is
        /// recomputed after every removal next to it, and most of its EPs then get the same new
        /// interpolation as in its previous trial (61% of the evaluations on the office case),
        /// so the blend and the metric's samples are skipped for them. The error is a pure
        /// function of the key, so hits never change a result. One per worker: a shared one
        /// (read in batches, written between them) made two threads slower than none, its
        /// lines moving between the cores.
        std::vector<MemoEntry> memo;
        std::vector<std::uint32_t> memo_slots;  // a trial's memo slots, found before they are read
        std::vector<std::pair<std::uint32_t, double>> costs;  // (probe, cost) of the batch
        /// This worker's copy of the connectivity (extra workers, replicable C), made and kept
        /// up to date by its own thread; it has had every commit up to replica_epoch.
        std::unique_ptr<C> replica;
        std::uint64_t replica_epoch = 0;
    };
    std::vector<std::unique_ptr<Worker>> workers_;
    using Locations = typename detail::location_cache<C>::type;
    Locations locations_;
    static constexpr std::size_t kReplicateUpTo = std::size_t(1) << 16;  // probes
    Slot main_slot_;  // serial trials (lazy mode, fallbacks)
    typename C::Trial committed_;  // the latest commit, for the replicas to repeat
    bool replicate_ = false;
    std::size_t memo_size_ = 0;
    std::uint64_t epoch_ = 0;
    detail::CompensatedSum sum_;
    std::size_t live_ = 0;
};

/// The paper's algorithm, kept as a reference: for every candidate, rebuild the connectivity
/// from scratch without it and recompute the global error over all EPs; remove the best
/// (ties: lower index). O(N^2 M) per run.
///
/// build(ids, out): builds connectivity `out` over probes ids (ascending global ids; local
/// index i is ids[i]) with the EPs attached. removable(ids, local, conn) tells whether the
/// candidate may be removed (e.g. not an extreme point). pinned as in Simplifier.
template <class E, class C, class Build>
RemovalRecord simplify_exhaustive(Build&& build, std::size_t probe_count,
                                  const typename E::Coefficients* probes, const Metric<E>& metric,
                                  const SimplifySettings& settings, const std::uint8_t* pinned = nullptr) {
    using Coefficients = typename E::Coefficients;
    std::vector<std::uint32_t> live(probe_count);
    for (std::uint32_t p = 0; p < probe_count; ++p) live[p] = p;
    auto error_of = [&](const std::vector<std::uint32_t>& ids, C& conn) {
        std::vector<Coefficients> local(ids.size());
        for (std::size_t i = 0; i < ids.size(); ++i) local[i] = probes[ids[i]];
        return global_error<E, C>(conn, local.data(), metric);
    };
    RemovalRecord record;
    {
        C conn;
        build(live, conn);
        record.initial_error = error_of(live, conn);
    }
    const std::size_t target = detail::target_of(settings, probe_count);
    const bool use_tolerance = settings.tolerance_percent >= 0;
    if (use_tolerance && record.initial_error > settings.tolerance_percent) {
        record.stop = StopReason::tolerance;
        return record;
    }
    while (live.size() > target) {
        C current;
        build(live, current);
        double best = std::numeric_limits<double>::infinity();
        std::size_t best_local = live.size();
        for (std::size_t i = 0; i < live.size(); ++i) {
            if ((pinned && pinned[live[i]]) || !current.removable(static_cast<std::uint32_t>(i))) continue;
            std::vector<std::uint32_t> ids;
            ids.reserve(live.size() - 1);
            for (std::size_t j = 0; j < live.size(); ++j)
                if (j != i) ids.push_back(live[j]);
            C conn;
            build(ids, conn);
            const double e = error_of(ids, conn);
            ++record.cost_evaluations;
            if (e < best) { best = e; best_local = i; }
        }
        if (best_local == live.size()) { record.stop = StopReason::no_candidates; return record; }
        if (use_tolerance && best > settings.tolerance_percent) {
            record.stop = StopReason::tolerance;
            return record;
        }
        record.order.push_back(live[best_local]);
        record.error_after.push_back(best);
        live.erase(live.begin() + static_cast<std::ptrdiff_t>(best_local));
        if (settings.progress && !settings.progress(record.order.size(), live.size(), best)) {
            record.stop = StopReason::cancelled;
            return record;
        }
    }
    record.stop = StopReason::target;
    return record;
}

}  // namespace probeplace
