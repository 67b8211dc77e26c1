/// @file
/// @brief The Delaunay connectivity policy: evaluation points (EPs) interpolated with barycentric
/// weights in the Delaunay tetrahedralization of the live probes, with local trial removal.
///
/// Implements the Connectivity concept (probeplace/core/connectivity.hpp) with every optional
/// accelerator: replicas, lazily completed trials, the location cache and exported tetrahedra.
///
/// ## The location cache
/// A probe's cost is recomputed after every removal next to it, and most of its EPs then have
/// the same new location as in its previous trial (most of them on a grid): removing
/// probe p from the tetrahedralization T changes only T's tetrahedra incident to p, and so, for
/// every other probe w, it changes the tetrahedralization without w (the one w's trial builds)
/// only in its tetrahedra incident to p as well. So EP e's location in w's trial stays valid as
/// long as e has not moved (no commit has relocated it) and none of the four probes of that
/// location has been removed. A LocationCache keeps that location per EP and influence slot
/// (the slot of w in e's current tetrahedron), with e's location version at the time; a trial
/// with the cache (Workspace::locations) takes each still-valid location from it instead of
/// walking the hole, and builds hole tetrahedra only for the other EPs (and none at all when
/// every location is known). The result is the trial's without the cache: for every EP the same
/// probes and weights, bit for bit (a point on a face shared by two hole tetrahedra, where a
/// walk's choice depends on its path, keeps the choice made when the entry was computed). The
/// EPs' order can differ: it follows the tetrahedra's numbering, which the order a hole was
/// built in decides.
/// Concurrent trials may share one cache: a trial of w reads and writes only the entries of w's
/// slots, and no two concurrent trials are of the same probe.
#pragma once

#include <algorithm>
#include <array>
#include <cstring>
#include <cstdint>
#include <utility>
#include <vector>

#include "probeplace/core/connectivity.hpp"
#include "probeplace/core/delaunay.hpp"

namespace probeplace {

/// Delaunay tetrahedra with barycentric weights (Unity, Godot). Extreme hull points are not
/// removable (see delaunay.hpp); EPs outside the hull are clamped onto it.
class DelaunayConnectivity {
public:
    static constexpr int kInfluences = 4;
    static constexpr const char* kName = "delaunay";
    /// Copies are independent of the original (and commit() keeps identical copies identical):
    /// the simplifier gives each extra worker thread one of its own.
    static constexpr bool kReplicable = true;

    /// A location of an EP in the trial of the probe at one of its influence slots (see the
    /// file comment), valid while the EP's location version is `version` and all four probes
    /// are live.
    struct CachedLocation {
        std::uint32_t version = 0;  // 0: empty (location versions start at 1)
        std::uint32_t probes[4];
        float weights[4];
    };
    /// Four entries per EP, one per influence slot (prepare() sizes it for this connectivity).
    struct LocationCache {
        std::vector<CachedLocation> entries;
    };

    struct Workspace {
        DelaunayTriangulation::Workspace triangulation;
        /// The location cache trials use, or null (see the file comment). Not owned; may be
        /// shared by the workspaces of concurrent trials.
        LocationCache* locations = nullptr;
        std::vector<std::uint32_t> hull_candidates;
        std::vector<std::pair<std::uint32_t, std::uint32_t>> members;  // a trial's (EP, star tetrahedron)
        std::vector<std::array<std::uint32_t, 4>> sorted_hole;  // complete(): the hole's sorted tetrahedra
    };

    /// Where a trial stands. A trial builds only the hole tetrahedra its EPs' walks reach, and
    /// takes from the location cache what is still valid there; commit() needs the whole hole.
    enum class TrialState {
        none,      ///< no trial, or the probe cannot be removed
        open,      ///< the cost is known; the hole is partly built (commit completes a copy)
        completed  ///< complete() has built the hole and resolved the cached locations
    };

    struct Trial {
        std::uint32_t probe = kNone;
        DelaunayTriangulation::Removal removal;
        std::vector<std::uint32_t> points;      ///< affected EPs
        std::vector<std::uint32_t> local_tet;   ///< per affected EP: index into removal tets
        std::vector<std::uint32_t> new_probes;  ///< 4 per affected EP, ascending
        std::vector<float> new_weights;         ///< 4 per affected EP
        std::vector<std::array<std::uint32_t, 3>> new_faces;  ///< clamped EPs: hull face
        std::vector<std::uint8_t> clamped;
        std::size_t cached = 0;  ///< affected EPs whose location came from the location cache

        std::size_t affected_count() const { return points.size(); }
        std::uint32_t point(std::size_t i) const { return points[i]; }
        const std::uint32_t* probes(std::size_t i) const { return new_probes.data() + 4 * i; }
        const float* weights(std::size_t i) const { return new_weights.data() + 4 * i; }
        const std::vector<std::uint32_t>& refresh() const { return removal.link; }
        TrialState state() const {
            if (probe == kNone) return TrialState::none;
            return removal.complete && std::find(local_tet.begin(), local_tet.end(), kNone) == local_tet.end()
                       ? TrialState::completed
                       : TrialState::open;
        }
    };

    /// Builds the tetrahedralization of the probes (see DelaunayTriangulation::build).
    template <class Vec3>
    void build(const Vec3* probes, std::size_t count, const DelaunayOptions& options = {}) {
        triangulation_.build(probes, count, options);
        attach_points<Vec3>(nullptr, 0);
    }

    /// Locates the EPs (any type with .x .y .z) and records their tetrahedra and weights.
    template <class Vec3>
    void attach_points(const Vec3* points, std::size_t count) {
        points_ = count;
        xyz_.resize(3 * count);
        node_.assign(count, Node{});
        face_.assign(count, {kNone, kNone, kNone});
        probes_.assign(4 * count, kNone);
        weights_.assign(4 * count, 0.0f);
        head_.assign(triangulation_.mesh().tets.size(), kNone);
        for (std::size_t e = 0; e < count; ++e) {
            const glm::dvec3 s = triangulation_.snap(glm::dvec3(points[e].x, points[e].y, points[e].z));
            if (!std::isfinite(s.x) || !std::isfinite(s.y) || !std::isfinite(s.z))
                throw InputError("evaluation point " + std::to_string(e) + ": coordinate is not finite");
            xyz_[3 * e] = s.x; xyz_[3 * e + 1] = s.y; xyz_[3 * e + 2] = s.z;
        }
        // Locate in Hilbert order so that each walk starts next to its target.
        const auto order = detail::hilbert_sorted(xyz_.data(), count);
        const detail::TetMesh& mesh = triangulation_.mesh();
        std::uint32_t hint = mesh.last;
        for (const auto& entry : order) {
            const std::uint32_t e = entry.second;
            const double* q = xyz_.data() + 3 * std::size_t(e);
            const Location loc = triangulation_.locate_in(mesh, q, mesh.walk(q, hint), nullptr);
            store(e, loc, loc.tet);
            if (loc.clamped) face_[e] = clamped_face(loc);
            hint = loc.tet;
        }
    }

    std::size_t probe_count() const { return triangulation_.vertex_count(); }
    std::size_t point_count() const { return points_; }
    bool is_live(std::uint32_t probe) const { return triangulation_.is_live(probe); }
    bool removable(std::uint32_t probe) const {
        return triangulation_.is_live(probe) && !triangulation_.is_extreme(probe);
    }
    const std::uint32_t* influence_probes(std::size_t e) const { return probes_.data() + 4 * e; }
    const float* influence_weights(std::size_t e) const { return weights_.data() + 4 * e; }
    bool is_clamped(std::size_t e) const { return node_[e].clamped != 0; }
    const DelaunayTriangulation& triangulation() const { return triangulation_; }
    /// The live tetrahedra over the probes' ids, for engines (probes@1 "tetrahedra").
    std::vector<std::array<std::uint32_t, 4>> tetrahedra() const { return triangulation_.tetrahedra(); }
    /// The lattice step the probes were snapped to: a set built later over a subset of them
    /// with DelaunayOptions::lattice = lattice() snaps them to the same points.
    double lattice() const { return triangulation_.lattice(); }

    /// Empties `cache` and sizes it for this connectivity's EPs.
    void prepare(LocationCache& cache) const { cache.entries.assign(4 * points_, CachedLocation{}); }
    /// Makes trials with workspace ws use `cache` (null: none), prepared for this connectivity
    /// or a copy of it.
    static void use_cache(Workspace& ws, LocationCache* cache) { ws.locations = cache; }

    /// The EPs currently inside tetrahedron t.
    template <class F>
    void for_each_point_in(std::uint32_t t, F&& f) const {
        for (std::uint32_t e = t < head_.size() ? head_[t] : kNone; e != kNone; e = node_[e].next) f(e);
    }

    /// Computes the removal of `probe` and the new weights of every EP in its star, without
    /// modifying anything. Returns false when the probe is dead or extreme.
    /// Of the tetrahedra that would fill the hole, only those the EPs' walks reach are built
    /// (commit() and complete() build the rest).
    bool trial_removal(std::uint32_t probe, Workspace& ws, Trial& trial) const {
        trial.probe = kNone;
        DelaunayTriangulation::Workspace& tws = ws.triangulation;
        DelaunayTriangulation::Removal& removal = trial.removal;
        if (!triangulation_.begin_removal(probe, tws, removal)) {
            trial.points.clear();
            return false;
        }
        trial.probe = probe;
        const std::vector<std::uint32_t>& star = removal.star;
        // The star tetrahedra's EP lists are read once, into (EP, star tetrahedron) pairs: their
        // lengths (mostly 0 or 1) made each list's last test a misprediction, twice when a
        // counting pass and the loop below both walked them. This pass also asks for the lists'
        // heads and the EPs' coordinates, which the walks below read: on large sets these are
        // misses, and issued together they overlap.
        std::vector<std::pair<std::uint32_t, std::uint32_t>>& members = ws.members;
        members.clear();
        CachedLocation* const cache =
            ws.locations && ws.locations->entries.size() == 4 * points_ ? ws.locations->entries.data() : nullptr;
        trial.cached = 0;
        for (const std::uint32_t t : star) PROBEPLACE_PREFETCH(&head_[t]);
        for (std::uint32_t k = 0; k < star.size(); ++k)
            for (std::uint32_t e = head_[star[k]]; e != kNone; e = node_[e].next) {
                PROBEPLACE_PREFETCH(xyz_.data() + 3 * std::size_t(e));
                if (cache) PROBEPLACE_PREFETCH(cache + 4 * std::size_t(e));
                members.emplace_back(e, k);
            }
        const std::size_t affected = members.size();
        // Sized once, then filled by index (push_back per field and EP would test the capacity each time);
        // not cleared first, so a resize fills only what grows.
        trial.points.resize(affected);
        trial.local_tet.resize(affected);
        trial.clamped.resize(affected);
        trial.new_faces.resize(affected);
        trial.new_probes.resize(4 * affected);
        trial.new_weights.resize(4 * affected);
        const detail::TetMesh& m = removal.hole.mesh;  // the hole's tetrahedra alone, built as needed
        ws.hull_candidates.clear();  // the hole's infinite tetrahedra, gathered when first needed
        bool hull_gathered = false;
        // Every scratch tetrahedron is in the hole; the walk returns kNone where the hole's
        // boundary stops it, and locate_in then searches the whole hole.
        const auto in_hole = [](std::uint32_t) { return true; };
        for (std::size_t i = 0; i < affected; ++i) {
            const std::uint32_t e = members[i].first, k = members[i].second;
            const double* q = xyz_.data() + 3 * std::size_t(e);
            Location loc;
            std::array<std::uint32_t, 3> face{kNone, kNone, kNone};
            CachedLocation* entry = nullptr;
            if (cache && !node_[e].clamped) {
                int slot = 0;  // the probe's slot in the EP's tetrahedron (it is one of its vertices)
                while (slot < 3 && probes_[4 * std::size_t(e) + slot] != probe) ++slot;
                entry = cache + 4 * std::size_t(e) + slot;
                if (entry->version == node_[e].version && triangulation_.is_live(entry->probes[0]) &&
                    triangulation_.is_live(entry->probes[1]) && triangulation_.is_live(entry->probes[2]) &&
                    triangulation_.is_live(entry->probes[3])) {
                    trial.points[i] = e;
                    trial.local_tet[i] = kNone;  // resolved by complete() or commit()
                    trial.clamped[i] = 0;
                    trial.new_faces[i] = face;
                    std::memcpy(&trial.new_probes[4 * i], entry->probes, sizeof entry->probes);
                    std::memcpy(&trial.new_weights[4 * i], entry->weights, sizeof entry->weights);
                    ++trial.cached;
                    continue;
                }
            }
            if (!node_[e].clamped) {
                // The walk starts in the hole tetrahedron behind the star tetrahedron's outer
                // face (the EP was between that face and the removed probe).
                const std::uint32_t behind = triangulation_.hole_behind(tws, removal, static_cast<std::uint32_t>(k));
                std::uint32_t found = triangulation_.walk_hole(tws, removal, q, behind >> 2, behind & 3u);
                if (found == kNone) triangulation_.complete_removal(tws, removal);  // the search needs all
                loc = triangulation_.locate_in(m, q, found, in_hole);
            } else {
                // Clamped EPs search the hole's hull faces: build all of it.
                triangulation_.complete_removal(tws, removal);
                const std::uint32_t hole = static_cast<std::uint32_t>(m.tets.size());
                if (face_[e][0] != probe && face_[e][1] != probe && face_[e][2] != probe) {
                    // The hull face stays; only the tetrahedron behind it is new.
                    loc.clamped = true;
                    face = face_[e];
                    for (std::uint32_t s = 0; s < hole; ++s) {
                        const auto& v = m.tets[s].v;
                        if (detail::TetMesh::infinite_index(m.tets[s]) >= 0) continue;
                        int shared = 0;
                        for (int j = 0; j < 4; ++j)
                            shared += (v[j] == face[0]) + (v[j] == face[1]) + (v[j] == face[2]);
                        if (shared == 3) { loc.tet = s; break; }
                    }
                    if (loc.tet == kNone)
                        throw Error("DelaunayConnectivity: hull face of a clamped point missing from the hole");
                    for (int j = 0; j < 4; ++j) {
                        loc.vertices[j] = probes_[4 * e + j];
                        loc.weights[j] = weights_[4 * e + j];
                    }
                    // The fourth vertex (weight 0) is the new tetrahedron's apex.
                    fix_apex(m.tets[loc.tet].v, loc);
                } else {
                    if (!hull_gathered) {
                        for (std::uint32_t s = 0; s < hole; ++s)
                            if (detail::TetMesh::infinite_index(m.tets[s]) >= 0) ws.hull_candidates.push_back(s);
                        hull_gathered = true;
                    }
                    loc = triangulation_.clamp_among(m, q, ws.hull_candidates.data(),
                                                     ws.hull_candidates.size());
                    face = clamped_face(loc);
                }
            }
            trial.points[i] = e;
            trial.local_tet[i] = loc.tet;
            trial.clamped[i] = loc.clamped ? 1 : 0;
            trial.new_faces[i] = face;
            for (int j = 0; j < 4; ++j) {
                trial.new_probes[4 * i + j] = loc.vertices[j];
                trial.new_weights[4 * i + j] = static_cast<float>(loc.weights[j]);
            }
            if (entry) {
                entry->version = node_[e].version;
                std::memcpy(entry->probes, &trial.new_probes[4 * i], sizeof entry->probes);
                std::memcpy(entry->weights, &trial.new_weights[4 * i], sizeof entry->weights);
            }
        }
        return true;
    }

    /// Builds the rest of a trial's retriangulation, which commit() needs (optional: commit
    /// does it on a copy otherwise). The simplifier calls it once for the winner, before its
    /// commit is repeated on every replica.
    void complete(Trial& trial, Workspace& ws) const {
        if (trial.probe == kNone) return;
        triangulation_.complete_removal(ws.triangulation, trial.removal);
        resolve_cached(trial, trial.removal, trial.local_tet, ws.sorted_hole);
    }

    /// Applies a trial made since the previous commit.
    void commit(const Trial& trial) {
        const DelaunayTriangulation::Removal* removal = &trial.removal;
        if (!removal->complete && trial.probe != kNone) {
            completing_ = trial.removal;
            triangulation_.complete_removal(completing_ws_, completing_);
            removal = &completing_;
        }
        const std::vector<std::uint32_t>* local_tet = &trial.local_tet;
        if (trial.cached > 0 && std::find(trial.local_tet.begin(), trial.local_tet.end(), kNone) != trial.local_tet.end()) {
            resolved_ = trial.local_tet;  // cached locations, not resolved by complete()
            resolve_cached(trial, *removal, resolved_, sorted_hole_);
            local_tet = &resolved_;
        }
        for (const std::uint32_t t : removal->star) head_[t] = kNone;
        triangulation_.commit(*removal, &new_tets_);
        if (head_.size() < triangulation_.mesh().tets.size())
            head_.resize(triangulation_.mesh().tets.size(), kNone);
        for (std::size_t i = 0; i < trial.points.size(); ++i) {
            const std::uint32_t e = trial.points[i];
            const std::uint32_t t = new_tets_[(*local_tet)[i]];
            node_[e].next = head_[t];
            head_[t] = e;
            node_[e].clamped = trial.clamped[i];
            node_[e].version = node_[e].version == kMaxVersion ? 1u : node_[e].version + 1;  // moved
            face_[e] = trial.new_faces[i];
            for (int j = 0; j < 4; ++j) {
                probes_[4 * e + j] = trial.new_probes[4 * i + j];
                weights_[4 * e + j] = trial.new_weights[4 * i + j];
            }
        }
    }

private:
    /// Fills local_tet's kNone entries (EPs whose location came from the cache) with the index,
    /// among complete removal's new tetrahedra, of the one whose vertices are the EP's new
    /// probes. Each tetrahedron's vertex set is sorted once.
    /// `sorted` is scratch.
    static void resolve_cached(const Trial& trial, const DelaunayTriangulation::Removal& removal,
                               std::vector<std::uint32_t>& local_tet,
                               std::vector<std::array<std::uint32_t, 4>>& sorted) {
        if (trial.cached == 0) return;
        sorted = removal.tet_vertices;
        for (auto& v : sorted) detail::sort_ids<4>(v.data());
        for (std::size_t i = 0; i < local_tet.size(); ++i) {
            if (local_tet[i] != kNone) continue;
            const std::uint32_t* ids = &trial.new_probes[4 * i];
            std::uint32_t k = 0;
            while (k < sorted.size() && !std::equal(ids, ids + 4, sorted[k].begin())) ++k;
            if (k == sorted.size())
                throw Error("DelaunayConnectivity: a cached location's tetrahedron is missing from the hole");
            local_tet[i] = k;
        }
    }

    void store(std::uint32_t e, const Location& loc, std::uint32_t t) {
        node_[e].next = head_[t];
        head_[t] = e;
        node_[e].clamped = loc.clamped ? 1 : 0;
        for (int j = 0; j < 4; ++j) {
            probes_[4 * e + j] = loc.vertices[j];
            weights_[4 * e + j] = static_cast<float>(loc.weights[j]);
        }
    }
    static std::array<std::uint32_t, 3> clamped_face(const Location& loc) {
        return {loc.face[0], loc.face[1], loc.face[2]};
    }
    static void fix_apex(const std::uint32_t* v, Location& loc) {
        std::uint32_t ids[4] = {v[0], v[1], v[2], v[3]};
        detail::sort_ids<4>(ids);
        double w[4] = {0, 0, 0, 0};
        for (int j = 0; j < 4; ++j)
            for (int k = 0; k < 4; ++k)
                if (loc.vertices[k] == ids[j]) w[j] = loc.weights[k];
        for (int j = 0; j < 4; ++j) { loc.vertices[j] = ids[j]; loc.weights[j] = w[j]; }
    }

    DelaunayTriangulation triangulation_;
    std::size_t points_ = 0;
    std::vector<double> xyz_;
    std::vector<std::uint32_t> head_;
    /// Per EP: the next EP in the same tetrahedron's list, whether it is clamped onto the
    /// hull, and its location version (counts its moves, from 1; see LocationCache). Together
    /// because trials read them for every EP of a star, right after a commit rewrote them (one
    /// cache line to fetch from the committing core instead of two).
    struct Node {
        std::uint32_t next = kNone;
        std::uint32_t clamped : 1;
        std::uint32_t version : 31;
        Node() : clamped(0), version(1) {}
    };
    static constexpr std::uint32_t kMaxVersion = 0x7FFFFFFFu;
    std::vector<Node> node_;
    std::vector<std::array<std::uint32_t, 3>> face_;
    std::vector<std::uint32_t> probes_;
    std::vector<float> weights_;
    std::vector<std::uint32_t> new_tets_;
    // commit()'s scratch for trials with unresolved cached locations (see resolve_cached).
    std::vector<std::uint32_t> resolved_;
    std::vector<std::array<std::uint32_t, 4>> sorted_hole_;
    // commit() of a trial nobody completed: a copy, completed here.
    DelaunayTriangulation::Removal completing_;
    DelaunayTriangulation::Workspace completing_ws_;
};

PROBEPLACE_CHECK_CONNECTIVITY(DelaunayConnectivity);

}  // namespace probeplace
