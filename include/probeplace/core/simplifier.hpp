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
/// Ties are broken by the lower probe index. The removal record lists every removal and the
/// error after it, so any prefix is a valid smaller set (apply_prefix).
///
/// The parts: Simplifier::run is the method's loop; detail::RemovalQueue the stamped heap;
/// detail::TrialEngine the trials (workers, memo, replicas, location cache, batches). How they
/// stay exact while fast: docs/design.md.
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

#include "probeplace/core/connectivity.hpp"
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
    /// keeps across runs (starting and joining threads costs more than a small run). Not shared with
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
template <class E, class C, class M>
double global_error(const C& connectivity, const typename E::Coefficients* probes, const M& metric) {
    detail::CompensatedSum sum;
    typename E::Coefficients c;
    for (std::size_t e = 0; e < connectivity.point_count(); ++e) {
        detail::blend_influences<E, C>(probes, connectivity.influence_probes(e),
                                       connectivity.influence_weights(e), c, detail::influence_count(connectivity));
        sum.add(metric.point_error(e, c));
    }
    return metric.to_percent(sum.value());
}

namespace detail {

/// The removal order: lower cost first, ties by the lower probe index.
inline bool precedes(double a_cost, std::uint32_t a, double b_cost, std::uint32_t b) {
    return a_cost < b_cost || (a_cost == b_cost && a < b);
}

/// A min-heap of (cost, probe) with stamped lazy invalidation, as in libigl's decimate: every
/// probe has a stamp, an entry carries the stamp it was pushed with, and invalidate() makes a
/// probe's entries stale by bumping its stamp. Stale entries and entries of removed probes are
/// dropped when they reach the top. Infinite costs (not removable) are never queued.
class RemovalQueue {
public:
    struct Entry {
        double cost;
        std::uint32_t probe;
        std::uint32_t stamp;
    };

    void reset(std::size_t probe_count) {
        stamp_.assign(probe_count, 0);
        heap_ = Heap();
    }
    void push(std::uint32_t probe, double cost) {
        if (std::isfinite(cost)) heap_.push({cost, probe, stamp_[probe]});
    }
    void invalidate(std::uint32_t probe) { ++stamp_[probe]; }
    /// Drops stale entries and those of probes `is_live` rejects from the top; whether one is left.
    template <class IsLive>
    bool settle(IsLive&& is_live) {
        while (!heap_.empty() && (heap_.top().stamp != stamp_[heap_.top().probe] || !is_live(heap_.top().probe)))
            heap_.pop();
        return !heap_.empty();
    }
    /// The best entry; only after settle() returned true.
    const Entry& top() const { return heap_.top(); }
    void pop() { heap_.pop(); }

private:
    struct Later {
        bool operator()(const Entry& a, const Entry& b) const { return precedes(b.cost, b.probe, a.cost, a.probe); }
    };
    using Heap = std::priority_queue<Entry, std::vector<Entry>, Later>;
    Heap heap_;
    std::vector<std::uint32_t> stamp_;
};

/// The trials of a simplification: the removal cost of a probe in the current state, computed
/// alone or in parallel batches, and the commit of a winner's trial. It owns what makes trials
/// fast without changing a result:
/// - workers: per-thread workspaces, each keeping its batch's best trial for a commit;
/// - a memo per worker of EP errors keyed by the EP's interpolation, bit for bit;
/// - replicas: each extra worker's own copy of a replicable connectivity, brought up to date by
///   repeating the commits, so that its trials read data in its own core's cache;
/// - the connectivity's location cache, shared by the workers.
/// Trials are tagged with the epoch (commit count) they were computed in; only a trial of the
/// current epoch can be committed.
template <class E, class C, class M>
class TrialEngine {
public:
    using Coefficients = typename E::Coefficients;

    /// A trial with its per-EP errors and cost (+inf: the probe cannot be removed).
    struct Slot {
        typename C::Trial trial;
        std::vector<double> errors;
        double cost = 0.0;
        std::uint32_t probe = 0xFFFFFFFFu;
        std::uint64_t epoch = 0;
    };

    /// point_error: the current error of every EP (the simplifier's, read by every trial).
    TrialEngine(C& connectivity, const Coefficients* probes, const M& metric, const std::vector<double>& point_error)
        : c_(connectivity), probes_(probes), metric_(metric), point_error_(point_error),
          slots_(influence_count(connectivity)) {}

    /// Takes the workers of `pool` for a run over the connectivity's current state.
    void start(ThreadPool& pool) {
        pool_ = &pool;
        // One heap block per worker, on cache lines of its own: a worker writes its scratch
        // headers constantly, and sharing a line with another core's data slows both.
        workers_.clear();
        for (unsigned w = 0; w < pool.size(); ++w) workers_.push_back(std::make_unique<Worker>());
        // One location cache for all workers, so that what a trial finds in it depends on the
        // trials before it alone, not on which worker ran them.
        if constexpr (connectivity_traits<C>::kLocationCache) {
            c_.prepare(locations_);
            for (const auto& w : workers_) C::use_cache(w->workspace, &locations_);
        }
        // Replicas pay while a set's data fits the cores' caches; past kReplicateUpTo probes
        // trials miss to memory either way and the copies would only cost memory.
        replicate_ = false;
        if constexpr (connectivity_traits<C>::kReplicable) replicate_ = pool.size() > 1 && c_.probe_count() <= kReplicateUpTo;
        // About two slots per EP, capped where a random memory access per evaluation costs
        // more than the hits save.
        memo_size_ = 1024;
        while (memo_size_ < 2 * c_.point_count() && memo_size_ < kMemoSlotsMax) memo_size_ <<= 1;
        cost_.assign(c_.probe_count(), std::numeric_limits<double>::infinity());
        main_ = Slot{};
        epoch_ = 1;
    }

    /// Costs of `probes` in parallel; each worker keeps the trial of its best (cost, probe).
    /// With `commit_pending`, the latest commit is applied to the connectivity during the batch
    /// (see commit()).
    void cost_batch(const std::vector<std::uint32_t>& probes, bool commit_pending = false);
    /// The cost of p from the latest batch (or cost_now) that computed it.
    double cost(std::uint32_t p) const { return cost_[p]; }
    /// p's trial in the current state: the one a worker kept from the latest batch when p was
    /// its best, else null.
    Slot* kept_trial(std::uint32_t p) {
        for (const auto& w : workers_)
            if (w->has_best && w->best.probe == p && w->best.epoch == epoch_) return &w->best;
        if (main_.probe == p && main_.epoch == epoch_) return &main_;
        return nullptr;
    }
    /// Computes p's trial now, on the caller's thread.
    Slot& trial_now(std::uint32_t p) {
        cost_[p] = cost_of(p, *workers_[0], main_);
        return main_;
    }
    /// Commits a trial of the current epoch. Where every replica already has the previous
    /// commit and `may_defer`, the connectivity's own commit waits for the next cost_batch
    /// (commit_pending), where it runs beside the workers' catching up; until then nothing may
    /// read the connectivity's changed parts. Returns whether it was deferred. The slot is
    /// scratch afterwards.
    bool commit(Slot& slot, bool may_defer) {
        // The trial gets what commit needs once, before its commit is repeated on the replicas.
        if constexpr (connectivity_traits<C>::kCompletesTrials) c_.complete(slot.trial, workers_[0]->workspace);
        const bool defer = may_defer && replicate_ && replicas_at(epoch_);
        if (!defer) c_.commit(slot.trial);
        ++epoch_;
        if (replicate_) std::swap(committed_, slot.trial);  // the one the replicas repeat
        return defer;
    }

private:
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
    static std::size_t memo_slot(const std::vector<MemoEntry>& memo, std::uint32_t e, const std::uint32_t* ids,
                                 const float* w, int slots) {
        std::uint64_t h = splitmix64(e);
        for (int j = 0; j < slots; ++j) {
            std::uint32_t bits;
            std::memcpy(&bits, &w[j], sizeof bits);
            h = splitmix64(h ^ ((static_cast<std::uint64_t>(ids[j]) << 32) | bits));
        }
        return static_cast<std::size_t>(h & (memo.size() - 1));
    }

    struct alignas(64) Worker {
        typename C::Workspace workspace;
        Slot work, best;  // best: the lowest (cost, probe) of the latest batch on this worker
        bool has_best = false;
        /// Memo of EP errors keyed by EP and interpolation, direct-mapped. A probe's cost is
        /// recomputed after every removal next to it, and most of its EPs then get the same
        /// interpolation as in its previous trial, so the blend and the metric's samples are
        /// skipped for them. The error is a pure function of the key, so hits never change a
        /// result. One per worker: a shared one would move its lines between the cores.
        std::vector<MemoEntry> memo;
        std::vector<std::uint32_t> memo_slots;  // a trial's memo slots, found before they are read
        std::vector<std::pair<std::uint32_t, double>> costs;  // (probe, cost) of the batch
        /// This worker's copy of the connectivity (extra workers, replicable C), made and kept
        /// up to date by its own thread; it has had every commit up to replica_epoch.
        std::unique_ptr<C> replica;
        std::uint64_t replica_epoch = 0;
    };

    /// Whether every extra worker's replica has had exactly the commits up to epoch e.
    bool replicas_at(std::uint64_t e) const {
        for (std::size_t w = 1; w < workers_.size(); ++w)
            if (!workers_[w]->replica || workers_[w]->replica_epoch != e) return false;
        return true;
    }
    /// slots_, as a constant where C has no run-time count (the loops over it then unroll).
    int slots() const {
        if constexpr (connectivity_traits<C>::kRunTimeInfluences) return slots_;
        else return C::kInfluences;
    }

    double cost_of(std::uint32_t p, Worker& worker, Slot& s) const;

    C& c_;
    const Coefficients* probes_;
    const M& metric_;
    const std::vector<double>& point_error_;
    const int slots_;  // leading influence slots in use (influence_count)
    ThreadPool* pool_ = nullptr;
    std::vector<std::unique_ptr<Worker>> workers_;
    typename location_cache<C>::type locations_;
    static constexpr std::size_t kReplicateUpTo = std::size_t(1) << 16;  // probes
    static constexpr std::size_t kMemoSlotsMax = std::size_t(1) << 18;
    bool replicate_ = false;
    std::size_t memo_size_ = 0;
    std::vector<double> cost_;
    std::vector<std::uint32_t> owned_;  // a batch, by owning worker
    std::vector<std::size_t> bounds_, fill_;
    Slot main_;                     // trials on the caller's thread (lazy mode, fallbacks)
    typename C::Trial committed_;   // the latest commit, for the replicas to repeat
    std::uint64_t epoch_ = 0;
};

template <class E, class C, class M>
double TrialEngine<E, C, M>::cost_of(std::uint32_t p, Worker& worker, Slot& s) const {
    typename C::Workspace& ws = worker.workspace;
    std::vector<MemoEntry>& memo = worker.memo;
    // Allocated and cleared by the worker's own thread, on first use: its lines start out in
    // that core's cache instead of the caller's.
    if (memo.size() != memo_size_) memo.assign(memo_size_, MemoEntry{});
    s.probe = p;
    s.epoch = epoch_;
    s.cost = std::numeric_limits<double>::infinity();
    const C& connectivity = worker.replica ? *worker.replica : c_;
    if (!connectivity.trial_removal(p, ws, s.trial)) return s.cost;
    const std::size_t affected = s.trial.affected_count();
    s.errors.resize(affected);
    CompensatedSum delta;
    Coefficients c{};  // zeroed once: in average mode only the leading ones are blended
    const bool mean_only = reads_mean_only(metric_);
    // On large sets the memo entries, the EPs' errors and reference samples and the probes'
    // coefficients are random reads from memory, so their addresses go out before the loop
    // reads them: all memo entries and EP errors, the coefficients of the probes the new
    // interpolations use (the refresh set), and each EP's reference one EP ahead when its memo
    // entry will not answer. Hints only: the same results.
    std::vector<std::uint32_t>& memo_slots = worker.memo_slots;
    if (memo_slots.size() < affected) memo_slots.resize(affected);
    for (std::size_t i = 0; i < affected; ++i) {
        const std::uint32_t e = s.trial.point(i);
        const std::size_t slot = memo_slot(memo, e, s.trial.probes(i), s.trial.weights(i), slots());
        memo_slots[i] = static_cast<std::uint32_t>(slot);
        PROBEPLACE_PREFETCH(&memo[slot]);
        PROBEPLACE_PREFETCH(&point_error_[e]);
    }
    for (const std::uint32_t u : s.trial.refresh()) prefetch_range(&probes_[u], sizeof(Coefficients));
    for (std::size_t i = 0; i < affected; ++i) {
        const std::uint32_t e = s.trial.point(i);
        const std::uint32_t* ids = s.trial.probes(i);
        const float* weights = s.trial.weights(i);
        const std::size_t slot = memo_slots[i];
        if (i + 1 < affected &&
            !memo[memo_slots[i + 1]].matches(s.trial.point(i + 1), s.trial.probes(i + 1), s.trial.weights(i + 1), slots()))
            prefetch_point(metric_, s.trial.point(i + 1));
        if (memo[slot].matches(e, ids, weights, slots())) {
            s.errors[i] = memo[slot].error;
        } else {
            // Average mode reads the mean alone: the DC term's blend, for SH a ninth of it.
            if (mean_only) blend_influences<E, C, mean_count<E>::value>(probes_, ids, weights, c, slots());
            else blend_influences<E, C>(probes_, ids, weights, c, slots());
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

template <class E, class C, class M>
void TrialEngine<E, C, M>::cost_batch(const std::vector<std::uint32_t>& probes, bool commit_pending) {
    ThreadPool& pool = *pool_;
    for (const auto& w : workers_) w->has_best = false;
    // Probe p's trials go to worker p mod T first (the others take what is left): its memo and
    // exact-sign cache then hold p's previous trial, which a refresh mostly repeats.
    const unsigned threads = pool.size();
    owned_.resize(probes.size());
    bounds_.assign(threads + 1, 0);
    for (const std::uint32_t p : probes) ++bounds_[p % threads + 1];
    for (unsigned w = 0; w < threads; ++w) bounds_[w + 1] += bounds_[w];
    fill_.assign(bounds_.begin(), bounds_.end() - 1);
    for (const std::uint32_t p : probes) owned_[fill_[p % threads]++] = p;
    // Each extra worker brings its replica up to date before its first trial (reading the
    // caller's freshly committed data from another core would slow every trial); the caller
    // applies a pending commit to the connectivity itself meanwhile.
    const std::function<void(unsigned)> catch_up = [&](unsigned worker) {
        if constexpr (connectivity_traits<C>::kReplicable) {
            Worker& w = *workers_[worker];
            if (worker == 0) {
                if (commit_pending) c_.commit(committed_);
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
        if (std::isfinite(cost) && (!w.has_best || precedes(cost, probe, w.best.cost, w.best.probe))) {
            std::swap(w.work, w.best);
            w.has_best = true;
        }
    }, replicate_ ? &catch_up : nullptr);
    for (const auto& w : workers_) {
        for (const auto& pc : w->costs) cost_[pc.first] = pc.second;
        w->costs.clear();
    }
}

}  // namespace detail

/// The priority-queue simplifier over connectivity C (see the file comment), measuring with
/// metric M (the Metric concept, probeplace/core/metric.hpp). The connectivity must have its
/// EPs attached and the metric its reference set (one entry per EP). The connectivity is
/// modified: after run() it holds the simplified set.
template <class E, class C, class M = Metric<E>>
class Simplifier {
    PROBEPLACE_CHECK_ENCODING(E);
    PROBEPLACE_CHECK_CONNECTIVITY(C);
    PROBEPLACE_CHECK_METRIC(M, E);

public:
    using Coefficients = typename E::Coefficients;

    /// probes: N coefficient sets (N = connectivity.probe_count()). pinned: optional N flags of
    /// probes that are never removed; probes the connectivity cannot remove are pinned too.
    Simplifier(C& connectivity, const Coefficients* probes, const M& metric, const std::uint8_t* pinned = nullptr)
        : c_(connectivity), probes_(probes), metric_(metric), trials_(connectivity, probes, metric, point_error_) {
        const std::size_t n = c_.probe_count();
        if (metric.point_count() != c_.point_count())
            throw InputError("Simplifier: the metric's reference has " + std::to_string(metric.point_count()) +
                             " evaluation points but the connectivity has " + std::to_string(c_.point_count()));
        pinned_.assign(n, 0);
        for (std::size_t p = 0; p < n; ++p)
            pinned_[p] = (pinned && pinned[p]) || !c_.removable(static_cast<std::uint32_t>(p)) ? 1 : 0;
        point_error_.resize(c_.point_count());
        Coefficients c;
        const int slots = detail::influence_count(c_);
        for (std::size_t e = 0; e < point_error_.size(); ++e) {
            detail::blend_influences<E, C>(probes_, c_.influence_probes(e), c_.influence_weights(e), c, slots);
            point_error_[e] = metric_.point_error(e, c);
            sum_.add(point_error_[e]);
        }
    }

    double error_percent() const { return metric_.to_percent(sum_.value()); }
    bool pinned(std::uint32_t p) const { return pinned_[p] != 0; }
    std::size_t live_count() const { return live_; }

    /// The method: cost every candidate, then repeatedly take the cheapest removal, stop when
    /// it would break the tolerance or the target is reached, commit it, and re-cost the probes
    /// whose cost it changed (eager: at once; lazy: when their stale entry reaches the top).
    RemovalRecord run(const SimplifySettings& settings) {
        RemovalRecord record;
        record.initial_error = error_percent();
        const std::size_t target = detail::target_of(settings, c_.probe_count());
        if (breaks_tolerance(record.initial_error, settings)) return stopped(record, StopReason::tolerance);
        std::unique_ptr<ThreadPool> own_pool;
        if (!settings.pool) own_pool = std::make_unique<ThreadPool>(settings.threads);
        trials_.start(settings.pool ? *settings.pool : *own_pool);
        const bool eager = settings.mode == QueueMode::eager;
        cost_candidates(record);
        while (live_ > target) {
            if (!queue_.settle(is_live())) return stopped(record, StopReason::no_candidates);
            const std::uint32_t p = queue_.top().probe;
            queue_.pop();
            if (dirty_[p]) { recost(p, record); continue; }  // lazy: a stale cost reached the top
            Slot& trial = winner_trial(p, record);
            if (!std::isfinite(trial.cost)) continue;
            if (breaks_tolerance(metric_.to_percent(sum_.value() + trial.cost), settings))
                return stopped(record, StopReason::tolerance);
            const bool deferred = remove(p, trial, eager, record);
            if (eager) recost_neighbours(deferred, record);
            else for (const std::uint32_t u : refresh_) dirty_[u] = 1;
            if (settings.progress && !settings.progress(record.order.size(), live_, record.error_after.back()))
                return stopped(record, StopReason::cancelled);
        }
        return stopped(record, StopReason::target);
    }

private:
    using Slot = typename detail::TrialEngine<E, C, M>::Slot;

    static bool breaks_tolerance(double error, const SimplifySettings& s) {
        return s.tolerance_percent >= 0 && error > s.tolerance_percent;
    }
    static RemovalRecord& stopped(RemovalRecord& record, StopReason why) {
        record.stop = why;
        return record;
    }
    auto is_live() const {
        return [this](std::uint32_t p) { return c_.is_live(p); };
    }

    /// Every live, unpinned probe's cost, in parallel (each depends on its probe alone).
    void cost_candidates(RemovalRecord& record) {
        const std::size_t n = c_.probe_count();
        live_ = 0;
        for (std::uint32_t p = 0; p < n; ++p) live_ += c_.is_live(p) ? 1 : 0;
        queue_.reset(n);
        dirty_.assign(n, 0);
        std::vector<std::uint32_t> candidates;
        for (std::uint32_t p = 0; p < n; ++p)
            if (c_.is_live(p) && !pinned_[p]) candidates.push_back(p);
        trials_.cost_batch(candidates);
        record.cost_evaluations += candidates.size();
        for (const std::uint32_t p : candidates) queue_.push(p, trials_.cost(p));
    }

    /// Lazy mode: p's cost is recomputed and p queued again under it.
    void recost(std::uint32_t p, RemovalRecord& record) {
        dirty_[p] = 0;
        const double cost = trials_.trial_now(p).cost;
        ++record.cost_evaluations;
        queue_.invalidate(p);
        queue_.push(p, cost);
    }

    /// The winner's trial: kept from the latest batch when it was that batch's best (a trial
    /// is a function of the state, so it is the one that was costed), else computed now.
    Slot& winner_trial(std::uint32_t p, RemovalRecord& record) {
        if (Slot* kept = trials_.kept_trial(p)) return *kept;
        ++record.cost_evaluations;
        return trials_.trial_now(p);
    }

    /// Removes p with its trial: EP errors, the record, and refresh_ = the live, unpinned probes
    /// whose cost changed. Returns whether the connectivity's commit was deferred.
    bool remove(std::uint32_t p, Slot& trial, bool eager, RemovalRecord& record) {
        for (std::size_t i = 0; i < trial.trial.affected_count(); ++i) point_error_[trial.trial.point(i)] = trial.errors[i];
        sum_.add(trial.cost);
        --live_;
        queue_.invalidate(p);
        record.order.push_back(p);
        record.error_after.push_back(error_percent());
        refresh_.clear();
        for (const std::uint32_t u : trial.trial.refresh())
            if (u != p && c_.is_live(u) && !pinned_[u]) refresh_.push_back(u);
        // Eager mode re-costs in a batch right away, so the commit can wait for it.
        return trials_.commit(trial, eager);
    }

    /// Eager mode: the refreshed probes' costs at once, in one parallel batch. The best
    /// remaining entry joins the batch (speculation): the next winner is then the batch's best,
    /// whose trial a worker keeps, so the next step needs no trial of its own.
    void recost_neighbours(bool commit_pending, RemovalRecord& record) {
        for (const std::uint32_t u : refresh_) queue_.invalidate(u);
        const std::size_t refreshed = refresh_.size();
        if (queue_.settle(is_live())) refresh_.push_back(queue_.top().probe);
        trials_.cost_batch(refresh_, commit_pending);
        record.cost_evaluations += refresh_.size();
        for (std::size_t i = 0; i < refreshed; ++i) queue_.push(refresh_[i], trials_.cost(refresh_[i]));
    }

    C& c_;
    const Coefficients* probes_;
    const M& metric_;
    std::vector<double> point_error_;  // declared before trials_, which keeps a reference
    detail::TrialEngine<E, C, M> trials_;
    detail::RemovalQueue queue_;
    std::vector<std::uint8_t> pinned_, dirty_;
    std::vector<std::uint32_t> refresh_;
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
template <class E, class C, class Build, class M>
RemovalRecord simplify_exhaustive(Build&& build, std::size_t probe_count,
                                  const typename E::Coefficients* probes, const M& metric,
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
