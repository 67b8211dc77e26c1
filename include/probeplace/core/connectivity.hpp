/// @file
/// @brief The Connectivity concept: what the simplifier needs of a connectivity policy (how EPs
/// are interpolated from probes, and what removing a probe would change), split into the
/// required core and optional accelerators, checked by PROBEPLACE_CHECK_CONNECTIVITY.
///
/// ## Required (duck-typed; no base class, no virtual calls)
/// ```
/// static constexpr int kInfluences;        // probes per EP (4 for Delaunay, K for k-nearest)
/// static constexpr const char* kName;      // "delaunay", "knn", ...
/// struct Workspace;                        // per-thread scratch of trial_removal; default-constructible
/// struct Trial {                           // what removing one probe would do; default-constructible
///   std::size_t affected_count() const;    // EPs whose interpolation may change
///   std::uint32_t point(std::size_t i) const;           // the i-th affected EP
///   const std::uint32_t* probes(std::size_t i) const;   // its kInfluences new probe ids
///   const float* weights(std::size_t i) const;          // its kInfluences new weights
///   const std::vector<std::uint32_t>& refresh() const;  // probes whose removal cost changes
/// };
/// std::size_t probe_count() const;         // probes ever built (live or removed)
/// std::size_t point_count() const;         // EPs attached
/// bool is_live(std::uint32_t probe) const; // not removed yet
/// bool removable(std::uint32_t probe) const;  // may be removed now (Delaunay: not an extreme point)
/// const std::uint32_t* influence_probes(std::size_t point) const;  // kInfluences ids; unused: kNone
/// const float* influence_weights(std::size_t point) const;         // their weights; unused: 0
/// bool trial_removal(std::uint32_t probe, Workspace&, Trial&) const;  // false: cannot be removed;
///                                          // thread-safe for concurrent calls on distinct workspaces
/// void commit(const Trial&);               // applies a trial made since the previous commit
/// ```
/// The removal cost of a probe is a function of the current state alone: a trial of the same
/// probe in the same state gives the same EPs, probes and weights, bit for bit (the eager queue
/// relies on it to keep a batch's trials instead of recomputing them).
///
/// ## Optional accelerators (detected; a connectivity without them is correct, only slower)
/// ```
/// int influence_count() const;             // leading influence slots in use (< kInfluences)
/// static constexpr bool kReplicable;       // true: copies are independent, and the same commits
///                                          // keep them identical (needs copy construction and
///                                          // assignment); extra workers then trial on a copy
/// void complete(Trial&, Workspace&) const; // finishes what commit needs of a trial built lazily
/// struct LocationCache;                    // EP locations that trials share (see
/// void prepare(LocationCache&) const;      //   delaunay_connectivity.hpp), with these two
/// static void use_cache(Workspace&, LocationCache*);
/// std::vector<std::array<std::uint32_t, 4>> tetrahedra() const;  // exported for engines
/// ```
/// ## Built by the tool and simplify_probe_set (not by the Simplifier)
/// `template <class V> void build(const V* probes, std::size_t n)` (Delaunay also takes
/// DelaunayOptions) and `template <class V> void attach_points(const V* points, std::size_t n)`.
///
/// docs/extending.md walks through a new connectivity with a small worked example.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>
#include <vector>

namespace probeplace {
namespace detail {

// ------------------------------------------------------------------ required core
template <class T, class = void>
struct IsTrial : std::false_type {};
template <class T>
struct IsTrial<T, std::void_t<decltype(std::size_t{std::declval<const T&>().affected_count()}),
                              decltype(std::uint32_t{std::declval<const T&>().point(std::size_t{})}),
                              decltype(static_cast<const std::uint32_t*>(std::declval<const T&>().probes(std::size_t{}))),
                              decltype(static_cast<const float*>(std::declval<const T&>().weights(std::size_t{}))),
                              decltype(static_cast<const std::vector<std::uint32_t>&>(std::declval<const T&>().refresh()))>>
    : std::is_default_constructible<T> {};

template <class C, class = void>
struct IsConnectivityCore : std::false_type {};
template <class C>
struct IsConnectivityCore<
    C, std::void_t<decltype(int{C::kInfluences}), decltype(static_cast<const char*>(C::kName)),
                   typename C::Workspace, typename C::Trial,
                   decltype(std::size_t{std::declval<const C&>().probe_count()}),
                   decltype(std::size_t{std::declval<const C&>().point_count()}),
                   decltype(bool{std::declval<const C&>().is_live(std::uint32_t{})}),
                   decltype(bool{std::declval<const C&>().removable(std::uint32_t{})}),
                   decltype(static_cast<const std::uint32_t*>(std::declval<const C&>().influence_probes(std::size_t{}))),
                   decltype(static_cast<const float*>(std::declval<const C&>().influence_weights(std::size_t{}))),
                   decltype(bool{std::declval<const C&>().trial_removal(std::uint32_t{}, std::declval<typename C::Workspace&>(),
                                                                        std::declval<typename C::Trial&>())}),
                   decltype(std::declval<C&>().commit(std::declval<const typename C::Trial&>()))>>
    : std::bool_constant<IsTrial<typename C::Trial>::value &&
                         std::is_default_constructible_v<typename C::Workspace>> {};

// ------------------------------------------------------------------ optional accelerators
template <class C, class = void>
struct has_influence_count : std::false_type {};
template <class C>
struct has_influence_count<C, std::void_t<decltype(std::declval<const C&>().influence_count())>> : std::true_type {};

/// How many leading influence slots of C can be in use: c.influence_count() where C has one
/// (k-nearest with a run-time k below K leaves the rest as no probe, weight 0), else
/// C::kInfluences. Reading only those gives the same blends, and the memo the same keys.
template <class C>
int influence_count(const C& c) {
    if constexpr (has_influence_count<C>::value) return c.influence_count();
    else return C::kInfluences;
}

/// Whether C declares kReplicable = true.
template <class C, class = void>
struct replicable : std::false_type {};
template <class C>
struct replicable<C, std::void_t<decltype(C::kReplicable)>> : std::bool_constant<C::kReplicable> {};

template <class C, class = void>
struct has_complete : std::false_type {};
template <class C>
struct has_complete<C, std::void_t<decltype(std::declval<const C&>().complete(
                           std::declval<typename C::Trial&>(), std::declval<typename C::Workspace&>()))>>
    : std::true_type {};

/// C::LocationCache where C has one (with prepare and use_cache), else this empty type.
struct NoLocationCache {};
template <class C, class = void>
struct location_cache { using type = NoLocationCache; };
template <class C>
struct location_cache<C, std::void_t<typename C::LocationCache,
                                     decltype(std::declval<const C&>().prepare(std::declval<typename C::LocationCache&>())),
                                     decltype(C::use_cache(std::declval<typename C::Workspace&>(),
                                                           std::declval<typename C::LocationCache*>()))>> {
    using type = typename C::LocationCache;
};

template <class C, class = void>
struct has_tetrahedra : std::false_type {};
template <class C>
struct has_tetrahedra<C, std::void_t<decltype(static_cast<std::vector<std::array<std::uint32_t, 4>>>(
                             std::declval<const C&>().tetrahedra()))>> : std::true_type {};

template <class C>
constexpr bool replication_well_formed() {
    if constexpr (replicable<C>::value) return std::is_copy_constructible_v<C> && std::is_copy_assignable_v<C>;
    else return true;
}

}  // namespace detail

/// True when C provides the required core of the Connectivity concept (above), and, if it
/// declares itself replicable, can be copied.
template <class C>
inline constexpr bool is_connectivity_v =
    detail::IsConnectivityCore<C>::value && detail::replication_well_formed<C>();

/// What a connectivity offers beyond the core, as the simplifier and simplify_probe_set see it.
template <class C>
struct connectivity_traits {
    static constexpr bool kReplicable = detail::replicable<C>::value;
    static constexpr bool kRunTimeInfluences = detail::has_influence_count<C>::value;
    static constexpr bool kCompletesTrials = detail::has_complete<C>::value;
    static constexpr bool kLocationCache =
        !std::is_same_v<typename detail::location_cache<C>::type, detail::NoLocationCache>;
    /// Interpolates over tetrahedra that an engine can load (exported in probes@1).
    static constexpr bool kTetrahedral = detail::has_tetrahedra<C>::value;
};

#if defined(__cpp_concepts) && __cpp_concepts >= 201907L
template <class C>
concept Connectivity = is_connectivity_v<C>;
#endif

#define PROBEPLACE_CHECK_CONNECTIVITY(C)                                                      \
    static_assert(::probeplace::is_connectivity_v<C>,                                        \
                  "probeplace: " #C " does not satisfy the Connectivity concept (kInfluences, " \
                  "kName, Workspace, Trial{affected_count, point, probes, weights, refresh}, "  \
                  "probe_count, point_count, is_live, removable, influence_probes, "            \
                  "influence_weights, trial_removal, commit; copyable if kReplicable); see "    \
                  "probeplace/core/connectivity.hpp")

}  // namespace probeplace
