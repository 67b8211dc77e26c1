/// @file
/// @brief Robust 3D Delaunay tetrahedralization with local vertex removal and trial removal
/// (no modification), exact predicates and symbolic perturbation.
///
/// Written here because no permissively licensed library offers a Delaunay tetrahedralization
/// with *trial* removal (CGAL has removal but is GPL; it is only a test oracle here).
///
/// ## Model
/// - Vertices are the input points snapped to a lattice of step `lattice()` (a power of two,
///   2^-40 of the largest coordinate magnitude, or given in the options). Snapping moves a
///   point by at most lattice/2 and makes every coordinate difference exact in double, so the
///   exact stage of the predicates never needs long expansions. Distinct inputs that snap to
///   the same lattice point are reported as duplicates.
/// - Degenerate inputs (the 8 cospherical corners of every grid cube, coplanar hull faces) are
///   resolved by the symbolic perturbation of insphere_perturbed (lexicographic point order), so
///   the triangulation is unique: it does not depend on insertion or removal order. No
///   perturbation is applied to orient3d, so there are no flat tetrahedra.
/// - The convex hull is closed with an infinite vertex kInfinite: every hull triangle has an
///   "infinite" tetrahedron outside it. Tetrahedra are positive (orient3d > 0); an infinite
///   tetrahedron is positive when its infinite vertex lies on the outer side of its hull face;
///   its infinite vertex is always v[3].
/// - Tetrahedron t stores v[4] and n[4]; n[i] = (neighbour << 2) | j is the neighbour across the
///   face opposite v[i], where j is the face's index in the neighbour.
///
/// ## Removal
/// Removing v re-tetrahedralizes only its star (Devillers 2002): the hole is filled with the
/// tetrahedra of the Delaunay tetrahedralization of the link vertices that lie inside it. They
/// are found by gift wrapping from the star's boundary faces (each a face of that
/// tetrahedralization): the tetrahedron beyond a face has the apex whose perturbed circumsphere
/// holds no other link vertex on that side, the spheres through a face being ordered. Only the
/// hole's tetrahedra are built (not the link's whole tetrahedralization, of which the hole is
/// only a part). The
/// result equals the Delaunay tetrahedralization of the remaining points under the same
/// perturbation. A trial can also build them on demand (begin_removal, then walks that wrap
/// each face they cross) and complete the rest only if it is committed: the tetrahedron beyond
/// a face does not depend on which others exist, so the result is the same.
/// Extreme points (vertices of the hull that are not in the convex hull of the other points,
/// e.g. the 8 corners of a box) cannot be removed: removing one would shrink the domain of
/// interpolation. is_extreme() reports them; every other vertex, interior or on the hull, can be
/// removed. Hence the geometric hull never changes, which keeps the outside rule below stable.
///
/// ## Location and the outside rule
/// locate() walks from a hint tetrahedron with exact orientation tests. A point outside the hull
/// is clamped to its nearest point on the hull (like Godot): it gets the barycentric weights of
/// that point on the nearest hull triangle (on an edge or a vertex when that is nearest), and
/// the finite tetrahedron behind that triangle. Weights are computed with the vertices in
/// ascending index order, so equal configurations give bit-identical weights.
#pragma once

#include <algorithm>
#include <functional>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <queue>
#include <unordered_set>
#include <utility>
#include <vector>

#include <glm/vec3.hpp>

#include "probeplace/core/error.hpp"
#include "probeplace/core/geometry.hpp"
#include "probeplace/core/predicates.hpp"

namespace probeplace {

inline constexpr std::uint32_t kInfinite = 0xFFFFFFFFu;  ///< the infinite vertex
inline constexpr std::uint32_t kNone = 0xFFFFFFFFu;      ///< no tetrahedron / no vertex

/// Where a point lies in a tetrahedralization: a finite tetrahedron and barycentric weights.
struct Location {
    std::uint32_t tet = kNone;
    std::uint32_t vertices[4] = {kNone, kNone, kNone, kNone};  ///< ascending vertex ids
    double weights[4] = {0, 0, 0, 0};                          ///< aligned with vertices
    bool clamped = false;  ///< the point was outside the hull and clamped onto it
    std::uint32_t face[3] = {kNone, kNone, kNone};  ///< clamped: the hull triangle, ascending
};

namespace detail {

/// log2 of a power of two.
inline int log2_of(std::size_t power_of_two) {
    int bits = 0;
    while ((std::size_t(1) << bits) < power_of_two) ++bits;
    return bits;
}

/// Index of the lowest set bit of a nonzero word.
inline int lowest_bit(std::uint64_t x) {
#if defined(__GNUC__)
    return __builtin_ctzll(x);
#else
    int i = 0;
    while (!((x >> i) & 1u)) ++i;
    return i;
#endif
}

/// The subset of std::vector's interface that the insertion loops use, for id lists, with
/// push_back small enough to stay inline (GCC outlined std::vector::push_back there: one call
/// per conflict tetrahedron, boundary face and new tetrahedron).
class IdList {
public:
    void clear() { size_ = 0; }
    bool empty() const { return size_ == 0; }
    std::size_t size() const { return size_; }
    void push_back(std::uint32_t x) {
        if (size_ == data_.size()) grow();
        data_[size_++] = x;
    }
    void pop_back() { --size_; }
    std::uint32_t back() const { return data_[size_ - 1]; }
    std::uint32_t front() const { return data_[0]; }
    const std::uint32_t* begin() const { return data_.data(); }
    const std::uint32_t* end() const { return data_.data() + size_; }

private:
    void grow() { data_.resize(data_.size() * 2 + 64); }
    std::vector<std::uint32_t> data_;
    std::size_t size_ = 0;
};

/// How TetMesh::init()'s four infinite tetrahedra meet: infinite tetrahedron x (on face x of the
/// first one) has infinite tetrahedron y >> 2 across its face pos, which is face y & 3 of
/// that one. Derived from kFace over symbolic vertex slots, as init() lays them out.
struct HullAdjacency {
    int n[4][3];
};
constexpr HullAdjacency hull_adjacency() {
    HullAdjacency h{};
    int v[4][3] = {};
    for (int i = 0; i < 4; ++i) {
        v[i][0] = kFace[i][0];
        v[i][1] = kFace[i][2];
        v[i][2] = kFace[i][1];
    }
    for (int x = 0; x < 4; ++x)
        for (int pos = 0; pos < 3; ++pos) {
            const int u = v[x][(pos + 1) % 3], w = v[x][(pos + 2) % 3];
            for (int y = 0; y < 4; ++y) {
                if (y == x) continue;
                int has = 0, other = -1;
                for (int q = 0; q < 3; ++q) {
                    if (v[y][q] == u || v[y][q] == w) ++has;
                    else other = q;
                }
                if (has == 2) h.n[x][pos] = (y << 2) | other;
            }
        }
    return h;
}
inline constexpr HullAdjacency kHullAdjacency = hull_adjacency();

/// The walk's face orders: kWalkOrder[entry][rotation] lists the faces of a tetrahedron to test
/// when it was entered by face `entry` (the other three, in one of four orders), or all four,
/// rotated, when entry = 4 (no entry face).
inline constexpr std::uint8_t kWalkOrder[5][4][4] = {
    {{1, 2, 3, 0}, {2, 3, 1, 0}, {3, 1, 2, 0}, {1, 3, 2, 0}},
    {{0, 2, 3, 1}, {2, 3, 0, 1}, {3, 0, 2, 1}, {0, 3, 2, 1}},
    {{0, 1, 3, 2}, {1, 3, 0, 2}, {3, 0, 1, 2}, {0, 3, 1, 2}},
    {{0, 1, 2, 3}, {1, 2, 0, 3}, {2, 0, 1, 3}, {0, 2, 1, 3}},
    {{0, 1, 2, 3}, {1, 2, 3, 0}, {2, 3, 0, 1}, {3, 0, 1, 2}}};

/// The tetrahedral mesh with incremental Bowyer-Watson insertion; the main triangulation is one,
/// and so is each trial removal's scratch mesh (a hole's tetrahedra, built by gift wrapping with
/// its predicates and walked by its point location). Vertex ids index `xyz`.
class TetMesh {
public:
    struct Tet {
        std::uint32_t v[4];
        std::uint32_t n[4];
    };

    const double* xyz = nullptr;
    /// 1 / lattice step when every coordinate (and every query) is on that lattice, else 0:
    /// lets the exact stages skip their generic checks (orient3d_lattice).
    double inverse_unit = 0.0;
    std::vector<Tet> tets;
    std::vector<std::uint8_t> dead;
    IdList free_list;
    std::uint32_t last = 0;  // a live tetrahedron near the latest change, used as walk hint

    void clear(const double* coordinates, double lattice_inverse = 0.0) {
        xyz = coordinates;
        inverse_unit = lattice_inverse;
        tets.clear();
        dead.clear();
        free_list.clear();
        visit_.clear();
        stamp_ = 0;
        last = 0;
    }
    const double* p(std::uint32_t v) const { return xyz + 3 * static_cast<std::size_t>(v); }
    /// The slot of the infinite vertex (always 3: init() puts it there and every later
    /// tetrahedron copies its slots from an existing one, replacing a finite vertex), or -1.
    static int infinite_index(const Tet& t) { return t.v[3] == kInfinite ? 3 : -1; }
    /// The slot of vertex x in t, which must hold it (without branches: which slot it is, is
    /// unpredictable).
    static int index_of(const Tet& t, std::uint32_t x) {
        const unsigned at1 = t.v[1] == x, at2 = t.v[2] == x, at3 = t.v[3] == x;
        return static_cast<int>(at1 | (at2 << 1) | at3 | (at3 << 1));  // (GCC branched on a sum of products)
    }
    std::size_t live_count() const { return tets.size() - free_list.size(); }

    std::uint32_t allocate() {
        if (!free_list.empty()) {
            const std::uint32_t t = free_list.back();
            free_list.pop_back();
            dead[t] = 0;
            return t;
        }
        if (tets.size() >= (1u << 29)) throw Error("DelaunayTriangulation: more than 2^29 tetrahedra");
        tets.push_back(Tet{});
        dead.push_back(0);
        visit_.push_back(0);
        return static_cast<std::uint32_t>(tets.size() - 1);
    }
    void release(std::uint32_t t) {
        dead[t] = 1;
        free_list.push_back(t);
    }

    /// orient3d of face i of t against q (q on the positive side means "towards v_i").
    int face_orient(const Tet& t, int i, const double* q) const {
        return orient3d_lattice(p(t.v[kFace[i][0]]), p(t.v[kFace[i][1]]), p(t.v[kFace[i][2]]), q,
                                inverse_unit);
    }

    /// Starts the mesh with the positive tetrahedron (a, b, c, d) and its four infinite ones.
    void init(std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
        if (orient3d_lattice(p(a), p(b), p(c), p(d), inverse_unit) < 0) std::swap(c, d);
        const std::uint32_t f = allocate();
        tets[f].v[0] = a; tets[f].v[1] = b; tets[f].v[2] = c; tets[f].v[3] = d;
        std::uint32_t made[5] = {f, 0, 0, 0, 0};
        for (int i = 0; i < 4; ++i) {
            const std::uint32_t t = allocate();
            const Tet& ft = tets[f];
            // Reverse the face so that the infinite vertex is on its outer side.
            tets[t].v[0] = ft.v[kFace[i][0]];
            tets[t].v[1] = ft.v[kFace[i][2]];
            tets[t].v[2] = ft.v[kFace[i][1]];
            tets[t].v[3] = kInfinite;
            made[i + 1] = t;
        }
        // Adjacency: face i of the finite tetrahedron faces infinite tetrahedron i + 1 across its
        // face 3; two infinite tetrahedra share the face through their two common finite vertices.
        for (int i = 0; i < 4; ++i) {
            tets[f].n[i] = (made[i + 1] << 2) | 3u;
            tets[made[i + 1]].n[3] = (f << 2) | static_cast<std::uint32_t>(i);
        }
        for (int x = 0; x < 4; ++x)
            for (int pos = 0; pos < 3; ++pos) {
                const int y = kHullAdjacency.n[x][pos];
                tets[made[x + 1]].n[pos] = (made[(y >> 2) + 1] << 2) | static_cast<std::uint32_t>(y & 3);
            }
        last = f;
    }

    /// Visibility walk from `hint` to a tetrahedron containing q: a finite one (closed) or an
    /// infinite one whose hull face has q strictly on its outer side; or kNone when q is beyond
    /// a face without a neighbour (a trial removal's hole, which need not be convex).
    /// `known`: a face of `hint` that q is known not to be strictly beyond (0-3), so its test
    /// is skipped; 4 when there is none.
    std::uint32_t walk(const double* q, std::uint32_t hint, unsigned known = 4) const {
        return walk_with(q, hint, known, [this](std::uint32_t t, int i) { return tets[t].n[i]; });
    }

    /// walk() with the neighbour across face i of tetrahedron t given by across(t, i) (kNone for
    /// a face without one), which may add tetrahedra to this mesh as it goes: a trial removal
    /// builds the hole's tetrahedra only where a walk needs them.
    template <class Across>
    std::uint32_t walk_with(const double* q, std::uint32_t hint, unsigned known, Across&& across) const {
        std::uint32_t t = hint;
        if (t >= tets.size() || dead[t]) { t = last; known = 4; }
        {
            const int k = infinite_index(tets[t]);
            if (k >= 0) { t = tets[t].n[k] >> 2; known = 4; }
        }
        // The face the walk came in by (q is strictly on its inner side: not tested).
        unsigned entry = known;
        // Face order rotates pseudo-randomly (avoids cycling on degenerate inputs) but is a
        // function of q alone, so results never depend on addresses or history.
        std::uint64_t bits[3];
        std::memcpy(bits, q, sizeof bits);
        std::uint64_t rotation = splitmix64(bits[0] ^ splitmix64(bits[1] ^ splitmix64(bits[2])));
        for (std::size_t step = 0; step < 8 * tets.size() + 64; ++step) {
            const Tet tt = tets[t];  // a copy: across() may grow tets
            if (infinite_index(tt) >= 0) return t;
            // The faces to test, from a table by entry face and rotation: skipping the entry
            // face inside the loop was a data-dependent branch that mispredicted often.
            const std::uint8_t* const order = kWalkOrder[entry][rotation & 3u];
            const int count = entry < 4 ? 3 : 4;
            rotation = rotation * 6364136223846793005ull + 1442695040888963407ull;
            // Faces the filter cannot decide (q on or next to their plane: constantly, on grids)
            // get the exact test only if no other face leads on.
            std::uint32_t next = kNone;
            unsigned undecided = 0;
            // A face without a neighbour (the boundary of a trial removal's hole) never leads on;
            // q beyond one means q is not in the region the walk can reach from here.
            bool blocked = false;
            for (int j = 0; j < count && next == kNone; ++j) {
                const int i = order[j];
                int s = 0;
                if (!orient3d_decided(p(tt.v[kFace[i][0]]), p(tt.v[kFace[i][1]]), p(tt.v[kFace[i][2]]), q, s))
                    undecided |= 1u << i;
                else if (s < 0 && (next = across(t, i)) == kNone)
                    blocked = true;
            }
            for (int j = 0; j < count && next == kNone && undecided != 0; ++j) {
                const int i = order[j];
                if (((undecided >> i) & 1u) &&
                    detail::orient3d_lattice_exact(p(tt.v[kFace[i][0]]), p(tt.v[kFace[i][1]]), p(tt.v[kFace[i][2]]), q,
                                                   inverse_unit) < 0 &&
                    (next = across(t, i)) == kNone)
                    blocked = true;
            }
            if (next == kNone) return blocked ? kNone : t;
            entry = next & 3u;
            t = next >> 2;
        }
        throw Error("DelaunayTriangulation: point location walk did not terminate");
    }

    /// Whether tetrahedron t conflicts with q (q inside its perturbed circumsphere; for an
    /// infinite one, q beyond its hull face, or on its plane and in conflict with the finite
    /// neighbour).
    bool in_conflict(std::uint32_t t, std::uint32_t qid) const {
        const Tet& tt = tets[t];
        const double* q = p(qid);
        const int k = infinite_index(tt);
        if (k < 0) return perturbed_insphere(tt.v, qid) > 0;
        const int o = face_orient(tt, k, q);
        if (o != 0) return o > 0;
        return perturbed_insphere(tets[tt.n[k] >> 2].v, qid) > 0;
    }

    /// insphere_perturbed of tetrahedron v against vertex qid. Exact-stage answers are cached by
    /// their five vertex ids: the predicate is alternating in its five points, so one sorted
    /// entry serves every ordering. Grids hit the exact stage constantly with the same sets.
    int perturbed_insphere(const std::uint32_t* v, std::uint32_t qid) const {
        int s = 0;
        if (insphere_filter(p(v[0]), p(v[1]), p(v[2]), p(v[3]), p(qid), s)) return s;
        return perturbed_insphere_exact(v, qid);
    }

    /// perturbed_insphere without its filter, for callers whose own filter just failed on the
    /// same determinant (the filter would fail too).
    int perturbed_insphere_exact(const std::uint32_t* v, std::uint32_t qid) const {
        return perturbed_insphere_exact(v, qid, cache_);
    }

    /// A cache of exact-stage insphere signs keyed by sorted vertex ids (kCacheSize entries).
    struct CacheEntry {
        std::uint32_t ids[5] = {0, 0, 0, 0, 0};
        std::int8_t sign = 2;
    };
    /// perturbed_insphere_exact with the cache given: a trial removal's hole meshes (one per
    /// trial kept) share their thread's, in its Workspace.
    // Out of line, so that the filter in front of it is inlined into the conflict tests.
#if defined(__GNUC__)
    __attribute__((noinline))
#endif
    int perturbed_insphere_exact(const std::uint32_t* v, std::uint32_t qid, std::vector<CacheEntry>& cache) const {
        const double* q = p(qid);
        std::uint32_t ids[5] = {v[0], v[1], v[2], v[3], qid};
        // Sorted by a nine-exchange network without branches (an insertion sort mispredicted on
        // most calls); each exchange made is a transposition, so their count gives the parity.
        int parity = 0;
        constexpr int kNetwork[9][2] = {{0, 1}, {3, 4}, {2, 4}, {2, 3}, {0, 3}, {0, 2}, {1, 4}, {1, 3}, {1, 2}};
        for (const auto& e : kNetwork) parity ^= static_cast<int>(detail::exchange_ids(ids[e[0]], ids[e[1]]));
        if (cache.empty()) cache.assign(kCacheSize, CacheEntry{});
        const std::uint64_t h = splitmix64(
            splitmix64((static_cast<std::uint64_t>(ids[0]) << 32 | ids[1]) ^
                       splitmix64(static_cast<std::uint64_t>(ids[2]) << 32 | ids[3])) ^ ids[4]);
        CacheEntry& entry = cache[h & (kCacheSize - 1)];
        if (!(entry.sign != kUnset && std::equal(ids, ids + 5, entry.ids))) {
            std::copy(ids, ids + 5, entry.ids);
            int exact = insphere_exact_lattice(p(v[0]), p(v[1]), p(v[2]), p(v[3]), q, inverse_unit);
            if (exact == 0) exact = insphere_perturbation(p(v[0]), p(v[1]), p(v[2]), p(v[3]), q, inverse_unit);
            entry.sign = static_cast<std::int8_t>(parity ? -exact : exact);
        }
        return parity ? -entry.sign : entry.sign;
    }

    /// Inserts vertex `id`; returns kNone on success or the id of an existing vertex at the same
    /// position. When vertex_tet is given, it is updated for every vertex of the new tetrahedra.
    std::uint32_t insert(std::uint32_t id, std::uint32_t hint, std::uint32_t* vertex_tet) {
        const double* q = p(id);
        const std::uint32_t start = walk(q, hint);
        if (infinite_index(tets[start]) < 0)
            for (int k = 0; k < 4; ++k) {
                const double* x = p(tets[start].v[k]);
                if (x[0] == q[0] && x[1] == q[1] && x[2] == q[2]) return tets[start].v[k];
            }
        stamp_ += 2;
        if (stamp_ >= 0xFFFFFFF0u) {
            std::fill(visit_.begin(), visit_.end(), 0u);
            stamp_ = 2;
        }
        const std::uint32_t in = stamp_, out = stamp_ + 1;
        conflict_.clear();
        boundary_.clear();
        stack_.clear();
        stack_.push_back(start);
        visit_[start] = in;
        while (!stack_.empty()) {
            const std::uint32_t c = stack_.back();
            stack_.pop_back();
            conflict_.push_back(c);
            for (int i = 0; i < 4; ++i) {
                const std::uint32_t nb = tets[c].n[i] >> 2;
                if (visit_[nb] == in) continue;
                if (visit_[nb] != out) {
                    if (in_conflict(nb, id)) {
                        visit_[nb] = in;
                        stack_.push_back(nb);
                        continue;
                    }
                    visit_[nb] = out;
                }
                boundary_.push_back((c << 2) | static_cast<std::uint32_t>(i));
            }
        }
        // One new tetrahedron per boundary face: the conflict tetrahedron with v_i replaced by q.
        created_.clear();
        std::size_t capacity = 16;
        while (capacity < boundary_.size() * 6) capacity <<= 1;
        if (edge_keys_.size() < capacity) {
            edge_keys_.assign(capacity, kEmptyKey);
            edge_values_.assign(capacity, 0);
        }
        const std::size_t mask = capacity - 1;
        const int shift = 64 - log2_of(capacity);
        for (const std::uint32_t b : boundary_) {
            const std::uint32_t c = b >> 2;
            const int i = static_cast<int>(b & 3u);
            const std::uint32_t t = allocate();
            Tet& nt = tets[t];
            nt = tets[c];
            nt.v[i] = id;
            const std::uint32_t outer = nt.n[i];
            tets[outer >> 2].n[outer & 3u] = (t << 2) | static_cast<std::uint32_t>(i);
            created_.push_back((t << 2) | static_cast<std::uint32_t>(i));
        }
        for (const std::uint32_t ci : created_) {
            const std::uint32_t t = ci >> 2;
            const int i = static_cast<int>(ci & 3u);
            for (int j = 0; j < 4; ++j) {
                if (j == i) continue;
                const std::uint32_t e[2] = {tets[t].v[kOther[i][j][0]], tets[t].v[kOther[i][j][1]]};
                const std::uint64_t key = (static_cast<std::uint64_t>(std::min(e[0], e[1])) << 32) |
                                          std::max(e[0], e[1]);
                // Fibonacci hashing: one multiply, the top bits (the table is tiny and hot).
                std::size_t h = static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> shift);
                while (edge_keys_[h] != kEmptyKey && edge_keys_[h] != key) h = (h + 1) & mask;
                if (edge_keys_[h] == key) {
                    const std::uint32_t other = edge_values_[h];
                    tets[t].n[j] = other;
                    tets[other >> 2].n[other & 3u] = (t << 2) | static_cast<std::uint32_t>(j);
                    edge_keys_[h] = kTombKey;  // matched: each edge joins exactly two new tets
                } else {
                    edge_keys_[h] = key;
                    edge_values_[h] = (t << 2) | static_cast<std::uint32_t>(j);
                }
            }
        }
        std::fill(edge_keys_.begin(), edge_keys_.begin() + static_cast<std::ptrdiff_t>(capacity), kEmptyKey);
        for (const std::uint32_t c : conflict_) release(c);
        if (vertex_tet)
            for (const std::uint32_t ci : created_) {
                const Tet& nt = tets[ci >> 2];
                for (int k = 0; k < 4; ++k)
                    if (nt.v[k] != kInfinite) vertex_tet[nt.v[k]] = ci >> 2;
            }
        last = created_.front() >> 2;
        return kNone;
    }

    /// Chooses four non-coplanar vertices among ids (in order of preference) and starts the
    /// mesh; returns false when all of them are coplanar.
    bool init_from(const std::uint32_t* ids, std::size_t count, std::uint32_t* chosen) {
        if (count < 4) return false;
        const std::uint32_t a = ids[0], b = ids[1];
        const double* pa = p(a);
        const double* pb = p(b);
        double best = -1.0;
        std::size_t c_index = 2;
        const double ab[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
        for (std::size_t i = 2; i < count; ++i) {
            const double* pc = p(ids[i]);
            const double ac[3] = {pc[0] - pa[0], pc[1] - pa[1], pc[2] - pa[2]};
            const double cx = ab[1] * ac[2] - ab[2] * ac[1], cy = ab[2] * ac[0] - ab[0] * ac[2],
                         cz = ab[0] * ac[1] - ab[1] * ac[0];
            const double area = cx * cx + cy * cy + cz * cz;
            if (area > best) { best = area; c_index = i; }
        }
        const std::uint32_t c = ids[c_index];
        for (std::size_t i = 2; i < count; ++i) {
            if (i == c_index) continue;
            if (orient3d_lattice(pa, pb, p(c), p(ids[i]), inverse_unit) != 0) {
                init(a, b, c, ids[i]);
                chosen[0] = a; chosen[1] = b; chosen[2] = c; chosen[3] = ids[i];
                return true;
            }
        }
        return false;
    }

private:
    // kOther[i][j]: the two vertex slots other than i and j (i != j).
    static constexpr int kOther[4][4][2] = {{{0, 0}, {2, 3}, {1, 3}, {1, 2}},
                                            {{2, 3}, {0, 0}, {0, 3}, {0, 2}},
                                            {{1, 3}, {0, 3}, {0, 0}, {0, 1}},
                                            {{1, 2}, {0, 2}, {0, 1}, {0, 0}}};
    static constexpr std::int8_t kUnset = 2;
    static constexpr std::size_t kCacheSize = 4096;
    mutable std::vector<CacheEntry> cache_;  // the main mesh's (its insertions)
    static constexpr std::uint64_t kEmptyKey = ~0ull;
    static constexpr std::uint64_t kTombKey = ~0ull - 1;
    std::vector<std::uint32_t> visit_;
    std::uint32_t stamp_ = 0;
    IdList stack_, conflict_, boundary_, created_;
    std::vector<std::uint64_t> edge_keys_;
    std::vector<std::uint32_t> edge_values_;
};

}  // namespace detail

/// Options of DelaunayTriangulation::build.
struct DelaunayOptions {
    double lattice = 0.0;       ///< snapping step, a power of two; 0 derives it from the points (see file comment)
    std::uint64_t seed = 0x5EEDu;  ///< BRIO round assignment (the result does not depend on it)
};

/// The robust Delaunay tetrahedralization (see the file comment for the model).
class DelaunayTriangulation {
public:
    using Tet = detail::TetMesh::Tet;
    /// The neighbour of a hole face not yet wrapped (Removal::Hole).
    static constexpr std::uint32_t kUnlinked = kNone - 1;

    /// A slot of a hole's face table: the face's vertex set as (min << 32 | max, middle), its
    /// entry (external neighbour + 1 for a boundary face, else the new tet's slot t << 2 | j),
    /// and its star tetrahedron (boundary faces) or kNone.
    struct FaceSlot {
        std::uint64_t outer = 0;
        std::uint32_t middle = 0, stamp = 0, value = 0, star = 0;
    };

    /// The tetrahedra that would replace the star of a vertex, computed without modifying the
    /// structure. Valid until the next commit (checked).
    struct Removal {
        std::uint32_t vertex = kNone;
        std::uint64_t generation = 0;
        std::vector<std::uint32_t> star;  ///< tetrahedra incident to the vertex (to be deleted)
        /// Finite vertices adjacent to it, in the star's breadth-first order (a function of the
        /// mesh, so deterministic; unsorted, as nothing on the hot path needs them sorted).
        /// link() gives them ascending.
        std::vector<std::uint32_t> link;
        bool on_hull = false;             ///< whether the vertex is on the convex hull
        /// Whether `hole` is set up for this removal (its face table holds the star's boundary
        /// faces). Deferred from begin_removal to the first hole_behind() or complete_removal():
        /// a trial whose EPs all have known new locations never needs it.
        bool hole_open = false;
        /// Whether the hole is filled: tet_vertices and tet_neighbors below hold all of its
        /// tetrahedra (commit needs them). After begin_removal only those built on demand exist,
        /// in hole.mesh; complete_removal builds the rest.
        bool complete = false;
        std::vector<std::array<std::uint32_t, 4>> tet_vertices;   ///< new tetrahedra
        /// Per new tetrahedron and face: kLocal | (local << 2 | face) for another new one, or
        /// (tet << 2 | face) of the existing tetrahedron across the hole boundary.
        std::vector<std::array<std::uint32_t, 4>> tet_neighbors;
        static constexpr std::uint32_t kLocal = 0x80000000u;

        /// The hole being filled, kept with the removal so that it can be completed later.
        struct Hole {
            /// The hole's tetrahedra so far (tet_vertices order), nothing else: a face on the
            /// hole's boundary has neighbour kNone, a face not yet wrapped kUnlinked.
            detail::TetMesh mesh;
            std::vector<FaceSlot> faces;  // open addressing, a power of two, grown in place
            std::uint32_t stamp = 0;      // faces[h].stamp != stamp marks an empty slot (no clearing)
            std::size_t used = 0;
            int shift = 0;                       // 64 - log2(faces.size())
            std::vector<std::uint32_t> stack;    // faces to wrap
            std::vector<std::uint32_t> boundary;  // per tetrahedron face: external neighbour + 1, or 0
            /// Per star tetrahedron (star order): the hole tetrahedron behind its face opposite
            /// the vertex, as (tetrahedron << 2 | index of that face), or kNone while that face
            /// is unwrapped; a walk hint for the points that were inside it, which are not
            /// beyond that face.
            std::vector<std::uint32_t> star_hole;
            /// Links of up to 64 vertices: their coordinates, contiguous in link order (x, y, z
            /// per vertex, then all x, all y and all z).
            std::vector<double> link_xyz;
        } hole;
    };

    /// Scratch memory of trial_removal; one per thread for concurrent trials.
    struct Workspace {
        // Stamped marks over the main mesh's tetrahedra and vertices (star and link gathering
        // in time linear in the star's size).
        std::vector<std::uint32_t> tet_mark, vertex_mark;
        /// Each link vertex's index in the link (links of up to 64 vertices; valid for the
        /// removal being filled only).
        std::vector<std::uint32_t> link_index;
        std::uint32_t mark = 0;
        /// Exact insphere signs of the gift wrapping. Grids hit the exact stage constantly with
        /// the same sets, and a probe's refreshed trial mostly repeats its previous one.
        std::vector<detail::TetMesh::CacheEntry> signs;
    };

    DelaunayTriangulation() = default;
    /// A copy's mesh reads the copy's own coordinates (a member-wise copy would keep pointing
    /// at the original's). Moves keep the coordinate buffer, so the defaults are right.
    DelaunayTriangulation(const DelaunayTriangulation& o)
        : lattice_(o.lattice_), xyz_(o.xyz_), live_(o.live_), extreme_(o.extreme_),
          vertex_tet_(o.vertex_tet_), live_count_(o.live_count_), generation_(o.generation_),
          mesh_(o.mesh_) {
        mesh_.xyz = xyz_.data();
    }
    DelaunayTriangulation& operator=(const DelaunayTriangulation& o) {
        if (this != &o) *this = DelaunayTriangulation(o);
        return *this;
    }
    DelaunayTriangulation(DelaunayTriangulation&&) noexcept = default;
    DelaunayTriangulation& operator=(DelaunayTriangulation&&) noexcept = default;

    /// Builds the triangulation of points[0..count) (any type with .x .y .z). Throws InputError
    /// for non-finite coordinates, duplicates (after snapping), or fewer than 4 non-coplanar
    /// points.
    template <class Vec3>
    void build(const Vec3* points, std::size_t count, const DelaunayOptions& options = {}) {
        if (count >= (1u << 30)) throw InputError("DelaunayTriangulation: too many points");
        double largest = 0.0;
        for (std::size_t i = 0; i < count; ++i) {
            const double c[3] = {static_cast<double>(points[i].x), static_cast<double>(points[i].y),
                                 static_cast<double>(points[i].z)};
            for (int k = 0; k < 3; ++k) {
                if (!std::isfinite(c[k]))
                    throw InputError("probe " + std::to_string(i) + ": coordinate is not finite");
                largest = std::max(largest, std::fabs(c[k]));
            }
        }
        if (options.lattice != 0.0) {
            int e = 0;
            if (!(options.lattice > 0) || !std::isfinite(options.lattice) || std::frexp(options.lattice, &e) != 0.5)
                throw InputError("DelaunayOptions::lattice must be a power of two (or 0 for automatic), got " +
                                 std::to_string(options.lattice));
        }
        // A power of two: snapped coordinates are exact multiples of it and 1 / lattice_ is
        // exact, which the exact stages and the extreme-point test rely on.
        lattice_ = options.lattice > 0 ? options.lattice : default_lattice(largest);
        xyz_.resize(3 * count);
        for (std::size_t i = 0; i < count; ++i) {
            xyz_[3 * i + 0] = snap(static_cast<double>(points[i].x));
            xyz_[3 * i + 1] = snap(static_cast<double>(points[i].y));
            xyz_[3 * i + 2] = snap(static_cast<double>(points[i].z));
        }
        {
            std::vector<std::uint32_t> sorted(count);
            for (std::uint32_t i = 0; i < count; ++i) sorted[i] = i;
            const double* c = xyz_.data();
            std::sort(sorted.begin(), sorted.end(), [c](std::uint32_t a, std::uint32_t b) {
                return lexicographic_less(c + 3 * std::size_t(a), c + 3 * std::size_t(b)) ||
                       (!lexicographic_less(c + 3 * std::size_t(b), c + 3 * std::size_t(a)) && a < b);
            });
            for (std::size_t i = 1; i < count; ++i) {
                const std::uint32_t a = sorted[i - 1], b = sorted[i];
                if (std::equal(c + 3 * std::size_t(a), c + 3 * std::size_t(a) + 3, c + 3 * std::size_t(b)))
                    throw InputError("duplicate probe positions: probe " + std::to_string(a) +
                                     " and probe " + std::to_string(b) + " are both at (" +
                                     std::to_string(points[a].x) + ", " + std::to_string(points[a].y) +
                                     ", " + std::to_string(points[a].z) + ")");
            }
        }
        live_.assign(count, 1);
        extreme_.assign(count, 0);
        vertex_tet_.assign(count, kNone);
        live_count_ = count;
        generation_ = 0;
        mesh_.clear(xyz_.data(), 1.0 / lattice_);
        if (count < 4)
            throw InputError("Delaunay connectivity needs at least 4 non-coplanar probes, got " +
                             std::to_string(count));
        const std::vector<std::uint32_t> order = insertion_order(options.seed);
        std::uint32_t chosen[4];
        if (!mesh_.init_from(order.data(), order.size(), chosen))
            throw InputError("Delaunay connectivity needs at least 4 non-coplanar probes; all " +
                             std::to_string(count) + " probes are coplanar");
        for (int k = 0; k < 4; ++k) vertex_tet_[chosen[k]] = mesh_.last;
        for (const std::uint32_t id : order) {
            if (id == chosen[0] || id == chosen[1] || id == chosen[2] || id == chosen[3]) continue;
            const std::uint32_t same = mesh_.insert(id, mesh_.last, vertex_tet_.data());
            if (same != kNone)
                throw InputError("duplicate probe positions: probe " + std::to_string(id) +
                                 " and probe " + std::to_string(same) + " are at (" +
                                 std::to_string(points[id].x) + ", " + std::to_string(points[id].y) +
                                 ", " + std::to_string(points[id].z) + ")");
        }
        // Vertex tets written for the first four may have been deleted; refresh them all.
        refresh_vertex_tets();
        compute_extreme_points();
    }

    double lattice() const { return lattice_; }
    /// Snaps a coordinate to the lattice (what build does to every input coordinate).
    double snap(double x) const { return std::nearbyint(x / lattice_) * lattice_; }
    glm::dvec3 snap(const glm::dvec3& q) const { return {snap(q.x), snap(q.y), snap(q.z)}; }

    std::size_t vertex_count() const { return live_.size(); }
    std::size_t live_vertex_count() const { return live_count_; }
    bool is_live(std::uint32_t v) const { return live_[v] != 0; }
    /// Whether v is an extreme point of the hull (cannot be removed; see file comment).
    bool is_extreme(std::uint32_t v) const { return extreme_[v] != 0; }
    glm::dvec3 position(std::uint32_t v) const {
        return {xyz_[3 * v], xyz_[3 * v + 1], xyz_[3 * v + 2]};
    }
    const double* coordinates() const { return xyz_.data(); }
    const detail::TetMesh& mesh() const { return mesh_; }

    /// Number of finite tetrahedra.
    std::size_t tetrahedron_count() const {
        std::size_t n = 0;
        for_each_tetrahedron([&](std::uint32_t, const Tet&) { ++n; });
        return n;
    }
    /// Calls f(index, tet) for every live finite tetrahedron.
    template <class F>
    void for_each_tetrahedron(F&& f) const {
        for (std::uint32_t t = 0; t < mesh_.tets.size(); ++t)
            if (!mesh_.dead[t] && detail::TetMesh::infinite_index(mesh_.tets[t]) < 0) f(t, mesh_.tets[t]);
    }
    /// The finite tetrahedra as positively oriented vertex quadruples.
    std::vector<std::array<std::uint32_t, 4>> tetrahedra() const {
        std::vector<std::array<std::uint32_t, 4>> out;
        for_each_tetrahedron([&](std::uint32_t, const Tet& t) {
            out.push_back({t.v[0], t.v[1], t.v[2], t.v[3]});
        });
        return out;
    }

    /// The tetrahedra incident to v (finite and infinite).
    void star(std::uint32_t v, std::vector<std::uint32_t>& out) const {
        out.clear();
        const std::uint32_t first = vertex_tet_[v];
        if (first == kNone) return;
        out.push_back(first);
        for (std::size_t head = 0; head < out.size(); ++head) {
            const Tet& t = mesh_.tets[out[head]];
            for (int i = 0; i < 4; ++i) {
                if (t.v[i] == v) continue;  // faces containing v lead to other star tets
                const std::uint32_t nb = t.n[i] >> 2;
                if (std::find(out.begin(), out.end(), nb) == out.end()) out.push_back(nb);
            }
        }
    }
    /// The finite vertices adjacent to v, ascending; *on_hull tells whether v is a hull vertex.
    void link(std::uint32_t v, std::vector<std::uint32_t>& out, bool* on_hull = nullptr) const {
        std::vector<std::uint32_t> s;
        star(v, s);
        link_of_star(v, s, out, on_hull);
    }

    /// Locates q (snapped to the lattice first). hint: a tetrahedron near q, or kNone.
    Location locate(const glm::dvec3& point, std::uint32_t hint = kNone) const {
        const glm::dvec3 s = snap(point);
        const double q[3] = {s.x, s.y, s.z};
        return locate_in(mesh_, q, mesh_.walk(q, hint == kNone ? mesh_.last : hint), nullptr);
    }

    /// Computes the removal of v without modifying anything. Returns false (and leaves `out`
    /// with vertex = kNone) when v is dead or extreme.
    bool trial_removal(std::uint32_t v, Workspace& ws, Removal& out) const {
        if (!begin_removal(v, ws, out)) return false;
        complete_removal(ws, out);
        return true;
    }

    /// The first part of trial_removal: the star and the link, with none of the new
    /// tetrahedra yet (the hole's boundary is set up when first needed). hole_behind() and
    /// walk_hole() build those they reach, and complete_removal() the rest. A trial that only
    /// has to locate a few points in the hole (the simplifier's) so skips the others.
    bool begin_removal(std::uint32_t v, Workspace& ws, Removal& out) const {
        out.vertex = kNone;
        out.complete = false;
        if (v >= live_.size() || !live_[v] || extreme_[v]) return false;
        out.generation = generation_;
        out.vertex = v;
        gather_star_and_link(v, ws, out);
        out.hole_open = false;  // opened by the first hole_behind() or complete_removal()
        return true;
    }

    /// The hole tetrahedron behind star tetrahedron k's face opposite the vertex, built if it
    /// is not yet, as (tetrahedron << 2 | that face's index in it); kNone when that face holds
    /// the infinite vertex. `ws` must be the workspace of begin_removal, unused since.
    std::uint32_t hole_behind(Workspace& ws, Removal& out, std::uint32_t k) const {
        using detail::kFace;
        if (!out.hole_open) open_hole(ws, out);
        if (out.hole.star_hole[k] == kNone) {
            const Tet& tt = mesh_.tets[out.star[k]];
            const int i = detail::TetMesh::index_of(tt, out.vertex);
            const std::uint32_t a = tt.v[kFace[i][0]], b = tt.v[kFace[i][1]], c = tt.v[kFace[i][2]];
            if (a != kInfinite && b != kInfinite && c != kInfinite) wrap(ws, out, a, b, c, k, tt.n[i] + 1);
        }
        return out.hole.star_hole[k];
    }

    /// TetMesh::walk in the hole's mesh, building the tetrahedra it crosses into.
    std::uint32_t walk_hole(Workspace& ws, Removal& out, const double* q, std::uint32_t hint,
                            unsigned known) const {
        return out.hole.mesh.walk_with(q, hint, known, [&](std::uint32_t t, int j) {
            if (out.hole.mesh.tets[t].n[j] == kUnlinked) wrap_across(ws, out, t, j);
            return out.hole.mesh.tets[t].n[j];
        });
    }

    /// Builds the hole's remaining tetrahedra and fills tet_vertices and tet_neighbors (any
    /// workspace; a no-op on a complete removal).
    void complete_removal(Workspace& ws, Removal& out) const {
        if (out.complete) return;
        if (out.vertex == kNone || out.generation != generation_)
            throw Error("DelaunayTriangulation::complete_removal: stale or empty removal");
        if (!out.hole_open) open_hole(ws, out);  // it indexes the link in ws
        else index_link(ws, out);
        Removal::Hole& h = out.hole;
        detail::TetMesh& m = h.mesh;
        m.xyz = xyz_.data();  // it may come from a copy of this triangulation (the same coordinates)
        const std::uint32_t v = out.vertex;
        const std::size_t faces = out.star.size();
        // From every unwrapped boundary face (those through the infinite vertex are met by hull
        // faces), then from every face the wrapping opens.
        auto drain = [&] {
            while (!h.stack.empty()) {
                const std::uint32_t f = h.stack.back();
                h.stack.pop_back();
                if (m.tets[f >> 2].n[f & 3u] == kUnlinked) wrap_across(ws, out, f >> 2, static_cast<int>(f & 3u));
            }
        };
        drain();
        for (std::uint32_t k = 0; k < faces; ++k)
            if (h.star_hole[k] == kNone) {
                hole_behind(ws, out, k);
                drain();
            }
        for (std::uint32_t k = 0; k < faces; ++k)
            if (h.star_hole[k] == kNone)
                throw Error("DelaunayTriangulation: hole boundary face missing from the link "
                            "triangulation (vertex " + std::to_string(v) + ")");
        const std::size_t count = m.tets.size();
        out.tet_vertices.resize(count);
        out.tet_neighbors.resize(count);
        for (std::uint32_t s = 0; s < count; ++s) {
            const Tet& st = m.tets[s];
            for (int j = 0; j < 4; ++j) {
                out.tet_vertices[s][j] = st.v[j];
                const std::uint32_t b = h.boundary[4 * std::size_t(s) + j];
                if (b != 0) {
                    out.tet_neighbors[s][j] = b - 1;
                } else {
                    if (st.n[j] == kUnlinked)
                        throw Error("DelaunayTriangulation: hole face left open (vertex " + std::to_string(v) + ")");
                    out.tet_neighbors[s][j] = Removal::kLocal | st.n[j];
                }
            }
        }
        out.complete = true;
    }

    /// Applies a trial removal. new_tets (optional) receives the tetrahedron index of each new
    /// tetrahedron, in the order of removal.tet_vertices.
    void commit(const Removal& r, std::vector<std::uint32_t>* new_tets = nullptr) {
        if (r.vertex == kNone || r.generation != generation_)
            throw Error("DelaunayTriangulation::commit: stale or empty removal");
        if (!r.complete) throw Error("DelaunayTriangulation::commit: incomplete removal (complete_removal first)");
        for (const std::uint32_t t : r.star) mesh_.release(t);
        std::vector<std::uint32_t> local_ids;
        std::vector<std::uint32_t>& ids = new_tets ? *new_tets : local_ids;
        ids.resize(r.tet_vertices.size());
        for (auto& id : ids) id = mesh_.allocate();
        for (std::size_t k = 0; k < ids.size(); ++k) {
            Tet& t = mesh_.tets[ids[k]];
            for (int j = 0; j < 4; ++j) {
                t.v[j] = r.tet_vertices[k][j];
                const std::uint32_t nb = r.tet_neighbors[k][j];
                if (nb & Removal::kLocal) {
                    const std::uint32_t local = (nb & ~Removal::kLocal) >> 2;
                    t.n[j] = (ids[local] << 2) | (nb & 3u);
                } else {
                    t.n[j] = nb;
                    mesh_.tets[nb >> 2].n[nb & 3u] = (ids[k] << 2) | static_cast<std::uint32_t>(j);
                }
                if (t.v[j] != kInfinite) vertex_tet_[t.v[j]] = ids[k];
            }
        }
        live_[r.vertex] = 0;
        vertex_tet_[r.vertex] = kNone;
        --live_count_;
        ++generation_;
        mesh_.last = ids.front();
    }

    /// Removes v (trial_removal then commit). Throws InputError if v cannot be removed.
    void remove(std::uint32_t v) {
        Workspace ws;
        Removal r;
        if (!trial_removal(v, ws, r))
            throw InputError("vertex " + std::to_string(v) + " cannot be removed (dead or extreme)");
        commit(r);
    }

    /// Nearest-hull-face location of q among the infinite tetrahedra `candidates` of mesh m (the
    /// outside rule restricted to those faces; used for clamped points in a removal's hole).
    Location clamp_among(const detail::TetMesh& m, const double* q, const std::uint32_t* candidates,
                         std::size_t count) const {
        double best = INFINITY;
        Location loc;
        for (std::size_t i = 0; i < count; ++i) consider_hull_face(m, candidates[i], q, best, loc);
        return loc;
    }

    /// Location of snapped point q in the scratch mesh m (or this mesh), starting from tet
    /// `found` that walk returned. accept(t) (optional) restricts the finite tetrahedra that may
    /// be returned; used by trial removal to stay inside the hole.
    template <class Accept = std::nullptr_t>
    Location locate_in(const detail::TetMesh& m, const double* q, std::uint32_t found,
                       Accept accept = nullptr) const {
        Location loc;
        if (found != kNone && detail::TetMesh::infinite_index(m.tets[found]) >= 0) {
            if constexpr (std::is_same_v<Accept, std::nullptr_t>) return clamp_to_hull(m, q, found);
            else throw Error("DelaunayTriangulation: point outside the region searched");
        }
        const Tet* tt = found != kNone ? &m.tets[found] : nullptr;
        if constexpr (!std::is_same_v<Accept, std::nullptr_t>) {
            // kNone: the walk met the region's boundary (a trial removal's hole is not convex).
            if (found == kNone || !accept(found)) {
                // q is on the boundary of the allowed region: find an allowed closed container.
                found = kNone;
                for (std::uint32_t t = 0; t < m.tets.size() && found == kNone; ++t) {
                    if (m.dead[t] || !accept(t) || detail::TetMesh::infinite_index(m.tets[t]) >= 0)
                        continue;
                    bool inside = true;
                    for (int i = 0; i < 4 && inside; ++i) inside = m.face_orient(m.tets[t], i, q) >= 0;
                    if (inside) found = t;
                }
                if (found == kNone) throw Error("DelaunayTriangulation: point not in the hole");
                tt = &m.tets[found];
            }
        }
        loc.tet = found;
        fill_weights(tt->v, q, loc);
        return loc;
    }

private:
    static double default_lattice(double largest) {
        if (!(largest > 0)) return std::ldexp(1.0, -40);
        int e = 0;
        std::frexp(largest, &e);  // largest < 2^e
        return std::ldexp(1.0, e - 40);
    }

    std::vector<std::uint32_t> insertion_order(std::uint64_t seed) const {
        // BRIO (Amenta, Choi and Rote 2003): random rounds of doubling size, Hilbert order inside.
        const std::size_t n = live_.size();
        int rounds = 1;
        while ((std::size_t(64) << rounds) < n && rounds < 40) ++rounds;
        std::vector<std::uint8_t> round(n);
        for (std::size_t i = 0; i < n; ++i) {
            const std::uint64_t h = detail::splitmix64(seed ^ (i * 0xD1B54A32D192ED03ull));
            int level = 0;
            while (level < rounds - 1 && ((h >> level) & 1u)) ++level;
            round[i] = static_cast<std::uint8_t>(rounds - 1 - level);
        }
        const auto keyed = detail::hilbert_sorted(xyz_.data(), n, round.data());
        std::vector<std::uint32_t> order(n);
        for (std::size_t i = 0; i < n; ++i) order[i] = keyed[i].second;
        return order;
    }

    void refresh_vertex_tets() {
        for (std::uint32_t t = 0; t < mesh_.tets.size(); ++t) {
            if (mesh_.dead[t]) continue;
            for (int k = 0; k < 4; ++k)
                if (mesh_.tets[t].v[k] != kInfinite) vertex_tet_[mesh_.tets[t].v[k]] = t;
        }
    }

    // The hole of a removal is filled by gift wrapping (see the file comment): from a boundary
    // face, the tetrahedron on the hole side has the apex among the link vertices beyond the
    // face whose (perturbed) circumsphere holds no other such vertex; each new face is then
    // either a boundary face, a face of another new tetrahedron, or left to be wrapped in turn
    // (kUnlinked, on the stack). A finite face with no link vertex beyond it is a hull face: an
    // infinite tetrahedron goes there. The hole's mesh holds only its tetrahedra; a face on the
    // hole's boundary has neighbour kNone (and its external neighbour + 1 in hole.boundary).

    /// Sets up out.hole for the star and link just gathered: its face table holds the star's
    /// boundary faces, and no tetrahedron is built yet.
    void open_hole(Workspace& ws, Removal& out) const {
        using detail::kFace;
        Removal::Hole& h = out.hole;
        h.mesh.clear(xyz_.data(), 1.0 / lattice_);
        const std::size_t faces = out.star.size();
        std::size_t capacity = 64;
        while (capacity < faces * 8) capacity <<= 1;
        if (h.faces.size() < capacity) {
            h.faces.assign(capacity, FaceSlot{});
            h.stamp = 1;
        } else if (++h.stamp == 0) {
            std::fill(h.faces.begin(), h.faces.end(), FaceSlot{});
            h.stamp = 1;
        }
        h.shift = 64 - detail::log2_of(h.faces.size());
        index_link(ws, out);
        const std::size_t link_size = out.link.size();
        if (link_size <= 64) {
            h.link_xyz.resize(6 * link_size);
            for (std::uint32_t i = 0; i < link_size; ++i) {
                const double* q = mesh_.p(out.link[i]);
                for (int k = 0; k < 3; ++k) {
                    h.link_xyz[3 * i + k] = q[k];
                    h.link_xyz[(3 + k) * link_size + i] = q[k];
                }
            }
        }
        for (std::uint32_t k = 0; k < faces; ++k) {
            const Tet& tt = mesh_.tets[out.star[k]];
            const int i = detail::TetMesh::index_of(tt, out.vertex);
            const FaceKey key = key_of(tt.v[kFace[i][0]], tt.v[kFace[i][1]], tt.v[kFace[i][2]]);
            h.faces[slot_of(h, key)] = FaceSlot{key.outer, key.middle, h.stamp, tt.n[i] + 1, k};
        }
        h.used = faces;
        h.star_hole.assign(faces, kNone);
        // hole.boundary is not cleared: each new tetrahedron zeroes its four entries (growing it per
        // tetrahedron would call std::vector's fill-insert once each).
        h.stack.clear();
        out.hole_open = true;
    }

    /// ws.link_index for out's link (links of up to 64 vertices, which wrap() reads by bit set).
    void index_link(Workspace& ws, const Removal& out) const {
        const std::size_t link_size = out.link.size();
        if (link_size > 64) return;
        if (ws.link_index.size() < live_.size()) ws.link_index.resize(live_.size());
        for (std::uint32_t i = 0; i < link_size; ++i) ws.link_index[out.link[i]] = i;
    }

    /// A face is keyed by its vertex set (each face has two sides, and each side looks it up
    /// once: the first inserts it, the second finds the first), without branches: the set of
    /// three ids is (min, max, and the middle one by xor).
    struct FaceKey {
        std::uint64_t outer;
        std::uint32_t middle;
    };
    static FaceKey key_of(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
        const std::uint32_t lo = detail::min_id(a, detail::min_id(b, c)), hi = detail::max_id(a, detail::max_id(b, c));
        return FaceKey{(static_cast<std::uint64_t>(lo) << 32) | hi, a ^ b ^ c ^ lo ^ hi};
    }
    /// The slot holding key, or the empty slot where it would go.
    static std::size_t slot_of(const Removal::Hole& h, const FaceKey& key) {
        const std::size_t mask = h.faces.size() - 1;
        const FaceSlot* const table = h.faces.data();
        std::size_t i = static_cast<std::size_t>(((key.outer + key.middle * 0xD1B54A32D192ED03ull) * 0x9E3779B97F4A7C15ull) >> h.shift);
        while (table[i].stamp == h.stamp && (table[i].outer != key.outer || table[i].middle != key.middle))
            i = (i + 1) & mask;
        return i;
    }
    /// Doubles the face table (kept at most half full), keeping its entries.
    static void grow_faces(Removal::Hole& h) {
        std::vector<FaceSlot> old(2 * h.faces.size(), FaceSlot{});
        old.swap(h.faces);
        h.shift -= 1;
        for (const FaceSlot& f : old)
            if (f.stamp == h.stamp) h.faces[slot_of(h, FaceKey{f.outer, f.middle})] = f;
    }

    /// Face j of new tetrahedron t is a boundary face, a face of another new tetrahedron, or
    /// new: then entered, and queued for wrapping unless it contains the infinite vertex.
    void link_face(Removal& out, std::uint32_t t, int j) const {
        using detail::kFace;
        Removal::Hole& h = out.hole;
        detail::TetMesh& m = h.mesh;
        const std::uint32_t a = m.tets[t].v[kFace[j][0]], b = m.tets[t].v[kFace[j][1]], c = m.tets[t].v[kFace[j][2]];
        const FaceKey key = key_of(a, b, c);
        std::size_t i = slot_of(h, key);
        const std::uint32_t slot = (t << 2) | static_cast<std::uint32_t>(j);
        if (h.faces[i].stamp == h.stamp) {
            const FaceSlot& f = h.faces[i];
            if (f.star != kNone) {
                if (h.star_hole[f.star] != kNone)
                    throw Error("DelaunayTriangulation: hole face filled twice (vertex " + std::to_string(out.vertex) + ")");
                h.star_hole[f.star] = slot;
                m.tets[t].n[j] = kNone;
                h.boundary[slot] = f.value;
                return;
            }
            const std::uint32_t u = f.value;
            if (m.tets[u >> 2].n[u & 3u] != kUnlinked)
                throw Error("DelaunayTriangulation: hole face shared thrice (vertex " + std::to_string(out.vertex) + ")");
            m.tets[t].n[j] = u;
            m.tets[u >> 2].n[u & 3u] = slot;
            return;
        }
        if (++h.used * 2 > h.faces.size()) {
            grow_faces(h);
            i = slot_of(h, key);
        }
        h.faces[i] = FaceSlot{key.outer, key.middle, h.stamp, slot, kNone};
        m.tets[t].n[j] = kUnlinked;
        if (a != kInfinite && b != kInfinite && c != kInfinite) h.stack.push_back(slot);
    }

    /// wrap() of the unlinked face j of hole tetrahedron t, from its other side (the reverse of
    /// the face: its positive side is the unfilled one).
    void wrap_across(Workspace& ws, Removal& out, std::uint32_t t, int j) const {
        using detail::kFace;
        const Tet ft = out.hole.mesh.tets[t];
        wrap(ws, out, ft.v[kFace[j][0]], ft.v[kFace[j][2]], ft.v[kFace[j][1]], kNone,
             (t << 2) | static_cast<std::uint32_t>(j));
    }

    /// Builds the tetrahedron on the positive side of face (a, b, c) and links its faces: its
    /// apex is the link vertex beyond the face with no other one inside their perturbed
    /// circumsphere (the spheres through a, b, c are ordered, so one pass finds it), or the
    /// infinite vertex. The face itself is linked to where it came from without a lookup: the
    /// boundary face of star tetrahedron `star` (from = its external neighbour + 1) or, when star
    /// is kNone, face slot `from` of an earlier new tetrahedron. Returns the new tetrahedron.
    std::uint32_t wrap(Workspace& ws, Removal& out, std::uint32_t a, std::uint32_t b, std::uint32_t c,
                       std::uint32_t star, std::uint32_t from) const {
        using detail::kFace;
        Removal::Hole& h = out.hole;
        detail::TetMesh& m = h.mesh;
        std::uint32_t t[4] = {kInfinite, a, c, b};  // kFace[0] = {1, 3, 2}: (a, b, c) faces t[0]
        const PlaneSide side(mesh_.p(a), mesh_.p(b), mesh_.p(c), m.inverse_unit);
        SphereSide sphere(mesh_.p(a), mesh_.p(b), mesh_.p(c));
        // x is beyond the face (a, b, c).
        auto consider = [&](std::uint32_t x, const double* px) PROBEPLACE_ALWAYS_INLINE {
            if (t[0] != kInfinite) {
                int inside = sphere(px);
                if (inside == 0) inside = m.perturbed_insphere_exact(t, x, ws.signs);
                if (inside <= 0) return;
            }
            t[0] = x;
            sphere.set_apex(px);
        };
        const std::size_t link_size = out.link.size();
        if (link_size <= 64) {
            const std::uint32_t* const link = out.link.data();
            const double* const link_xyz = h.link_xyz.data();
            const double* const link_x = link_xyz + 3 * link_size;  // then the same coordinates
            const double* const link_y = link_x + link_size;        // as three arrays
            const double* const link_z = link_y + link_size;
            // The link less a, b and c as a bit set: no per-candidate test of which of the
            // three it is (data-dependent branches that mispredicted often).
            // Which of them are beyond the face, all at once and without branches (whether
            // one is, is the question half of them answer each way); the exact test only
            // for those the filter leaves unsure.
            const std::uint64_t all_of_link = link_size >= 64 ? ~std::uint64_t(0) : (std::uint64_t(1) << link_size) - 1;
            const std::uint64_t rest = all_of_link & ~((std::uint64_t(1) << ws.link_index[a]) |
                                                       (std::uint64_t(1) << ws.link_index[b]) |
                                                       (std::uint64_t(1) << ws.link_index[c]));
            std::uint64_t beyond = 0, unsure = 0;
            side.classify(link_x, link_y, link_z, link_size, &beyond, &unsure);
            beyond &= rest;
            unsure &= rest;
            while (unsure != 0) {
                const int i = detail::lowest_bit(unsure);
                unsure &= unsure - 1;
                if (side.exact(link_xyz + 3 * i) > 0) beyond |= std::uint64_t(1) << i;
            }
            while (beyond != 0) {
                const int i = detail::lowest_bit(beyond);
                beyond &= beyond - 1;
                consider(link[i], link_xyz + 3 * i);
            }
        } else {
            for (const std::uint32_t x : out.link)
                if (x != a && x != b && x != c && side(mesh_.p(x)) > 0) consider(x, mesh_.p(x));
        }
        const std::uint32_t n = m.allocate();
        Tet& nt = m.tets[n];
        int source;  // the slot of face (a, b, c) in the new tetrahedron
        if (t[0] == kInfinite) {
            nt.v[0] = a; nt.v[1] = b; nt.v[2] = c; nt.v[3] = kInfinite;  // kFace[3] = {0, 1, 2}
            source = 3;
        } else {
            for (int j = 0; j < 4; ++j) nt.v[j] = t[j];
            source = 0;
        }
        if (h.boundary.size() < 4 * (std::size_t(n) + 1)) h.boundary.resize(8 * (std::size_t(n) + 1), 0);
        for (int j = 0; j < 4; ++j) h.boundary[4 * std::size_t(n) + j] = 0;
        const std::uint32_t slot = (n << 2) | static_cast<std::uint32_t>(source);
        if (star != kNone) {
            h.star_hole[star] = slot;
            nt.n[source] = kNone;
            h.boundary[slot] = from;
        } else {
            nt.n[source] = from;
            m.tets[from >> 2].n[from & 3u] = slot;
        }
        for (int k = 0; k < 3; ++k) link_face(out, n, k + (k >= source));  // the other faces, in order
        return n;
    }

    /// star() and link_of_star() with the workspace's stamped marks instead of searches (same
    /// star order: the same breadth-first traversal; the link in order of discovery).
    /// Without data-dependent branches: which of a tetrahedron's neighbours and vertices are new
    /// is a coin toss the branch predictor loses, so each candidate is written at the
    /// end of its list and counted in only when new. vertex_mark has one slot more, at
    /// live_.size(), for the infinite vertex.
    void gather_star_and_link(std::uint32_t v, Workspace& ws, Removal& out) const {
        if (ws.tet_mark.size() < mesh_.tets.size()) ws.tet_mark.resize(mesh_.tets.size(), 0);
        if (ws.vertex_mark.size() < live_.size() + 1) ws.vertex_mark.resize(live_.size() + 1, 0);
        if (++ws.mark == 0) {
            std::fill(ws.tet_mark.begin(), ws.tet_mark.end(), 0u);
            std::fill(ws.vertex_mark.begin(), ws.vertex_mark.end(), 0u);
            ws.mark = 1;
        }
        const std::uint32_t mark = ws.mark;
        out.on_hull = false;
        const std::uint32_t first = vertex_tet_[v];
        if (first == kNone) {
            out.star.clear();
            out.link.clear();
            return;
        }
        // Room for the four entries a tetrahedron writes (resizing to the capacity does not
        // allocate); trimmed to the counts at the end.
        const auto room = [](std::vector<std::uint32_t>& list, std::size_t needed) {
            if (list.size() < needed) list.resize(std::max({needed, 2 * list.size(), list.capacity()}));
            return list.data();
        };
        std::uint32_t* star = room(out.star, 5);
        std::uint32_t* link = room(out.link, 4);
        std::uint32_t* const tet_mark = ws.tet_mark.data();
        std::uint32_t* const vertex_mark = ws.vertex_mark.data();
        const Tet* const tets = mesh_.tets.data();
        const std::uint32_t infinite_slot = static_cast<std::uint32_t>(live_.size());
        std::size_t stars = 1, links = 0;
        bool on_hull = false;
        star[0] = first;
        tet_mark[first] = mark;
        vertex_mark[v] = mark;
        for (std::size_t head = 0; head < stars; ++head) {
            const Tet t = tets[star[head]];  // a copy: the stores below may alias it
            if (stars + 4 > out.star.size()) star = room(out.star, stars + 4);
            if (links + 4 > out.link.size()) link = room(out.link, links + 4);
            // All four slots, in order: v's own slot adds nothing (its vertex is marked, and
            // the tetrahedron across its face holds no v, so marking it is harmless), which
            // spares finding it. Only slot 3 can hold the infinite vertex (TetMesh::infinite_index).
            for (int i = 0; i < 4; ++i) {
                const std::uint32_t w = t.v[i];
                const std::uint32_t nb = t.n[i] >> 2;
                const bool new_tet = tet_mark[nb] != mark && w != v;
                tet_mark[nb] = mark;
                PROBEPLACE_PREFETCH(&tets[nb]);  // read when the search reaches it
                star[stars] = nb;
                stars += new_tet;
                bool infinite = false;
                std::uint32_t slot = w;
                if (i == 3) {  // resolved at compile time once the loop is unrolled
                    infinite = w == kInfinite;
                    on_hull |= infinite;
                    slot = w ^ ((w ^ infinite_slot) & (0u - infinite));  // infinite ? infinite_slot : w
                }
                const bool new_vertex = vertex_mark[slot] != mark && !infinite;
                vertex_mark[slot] = mark;
                link[links] = w;
                links += new_vertex;
            }
        }
        out.star.resize(stars);
        out.link.resize(links);
        out.on_hull = on_hull;
    }

    void link_of_star(std::uint32_t v, const std::vector<std::uint32_t>& s,
                      std::vector<std::uint32_t>& out, bool* on_hull) const {
        out.clear();
        bool hull = false;
        for (const std::uint32_t t : s)
            for (int k = 0; k < 4; ++k) {
                const std::uint32_t w = mesh_.tets[t].v[k];
                if (w == v) continue;
                if (w == kInfinite) { hull = true; continue; }
                out.push_back(w);
            }
        std::sort(out.begin(), out.end());
        out.erase(std::unique(out.begin(), out.end()), out.end());
        if (on_hull) *on_hull = hull;
    }

    /// Extreme points are the vertices of the convex hull polytope. Near a point on the surface
    /// of a convex polytope, the facets through it number one (inside a facet), two (inside an
    /// edge) or three or more (a vertex), and every facet through a vertex holds a hull triangle
    /// at it. So a hull vertex is extreme exactly when its hull triangles span at least three
    /// distinct planes: a few exact orientation tests per vertex (this used to triangulate every
    /// hull vertex's link, which was most of build() on small sets, where most vertices are on
    /// the hull).
    void compute_extreme_points() {
        struct FanFace {
            std::uint32_t v, a, b;  // hull triangle (v, a, b), listed once for each of its vertices
        };
        std::vector<FanFace> fans;
        for (std::uint32_t t = 0; t < mesh_.tets.size(); ++t) {
            if (mesh_.dead[t]) continue;
            const Tet& tt = mesh_.tets[t];
            const int k = detail::TetMesh::infinite_index(tt);
            if (k < 0) continue;
            const std::uint32_t f[3] = {tt.v[detail::kFace[k][0]], tt.v[detail::kFace[k][1]],
                                        tt.v[detail::kFace[k][2]]};
            for (int i = 0; i < 3; ++i) fans.push_back({f[i], f[(i + 1) % 3], f[(i + 2) % 3]});
        }
        std::sort(fans.begin(), fans.end(), [](const FanFace& x, const FanFace& y) {
            return x.v != y.v ? x.v < y.v : (x.a != y.a ? x.a < y.a : x.b < y.b);
        });
        auto p = [&](std::uint32_t w) { return xyz_.data() + 3 * static_cast<std::size_t>(w); };
        // Coplanar is the common answer here (a grid's hull is six planes of triangles): a zero
        // orientation always fails the filter, and the lattice version then takes the integer
        // determinant directly.
        const double inverse_unit = 1.0 / lattice_;
        auto orientation = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
            return orient3d_lattice(p(a), p(b), p(c), p(d), inverse_unit);
        };
        auto in_plane = [&](const FanFace& plane, const FanFace& f) {
            return orientation(plane.v, plane.a, plane.b, f.a) == 0 &&
                   orientation(plane.v, plane.a, plane.b, f.b) == 0;
        };
        for (std::size_t begin = 0, end = 0; begin < fans.size(); begin = end) {
            end = begin;
            while (end < fans.size() && fans[end].v == fans[begin].v) ++end;
            const FanFace& first = fans[begin];
            const FanFace* second = nullptr;
            bool extreme = false;
            for (std::size_t i = begin + 1; i < end && !extreme; ++i) {
                if (in_plane(first, fans[i])) continue;
                if (!second) second = &fans[i];
                else if (!in_plane(*second, fans[i])) extreme = true;
            }
            extreme_[first.v] = extreme ? 1 : 0;
        }
    }

    PROBEPLACE_ALWAYS_INLINE void fill_weights(const std::uint32_t* v, const double* q, Location& loc) const {
        std::uint32_t ids[4] = {v[0], v[1], v[2], v[3]};
        detail::sort_ids<4>(ids);
        for (int i = 0; i < 4; ++i) loc.vertices[i] = ids[i];
        const double* c = xyz_.data();
        detail::barycentric(c + 3 * std::size_t(ids[0]), c + 3 * std::size_t(ids[1]),
                            c + 3 * std::size_t(ids[2]), c + 3 * std::size_t(ids[3]), q, loc.weights);
    }

    void consider_hull_face(const detail::TetMesh& m, std::uint32_t t, const double* q,
                            double& best, Location& loc) const {
        const Tet& tt = m.tets[t];
        const int k = detail::TetMesh::infinite_index(tt);
        std::uint32_t ids[3] = {tt.v[detail::kFace[k][0]], tt.v[detail::kFace[k][1]],
                                tt.v[detail::kFace[k][2]]};
        detail::sort_ids<3>(ids);
        const double* c = xyz_.data();
        double w[3];
        const double d2 = detail::closest_on_triangle(c + 3 * std::size_t(ids[0]), c + 3 * std::size_t(ids[1]),
                                                      c + 3 * std::size_t(ids[2]), q, w);
        // Ties (a nearest point on an edge or vertex that several hull triangles share) go to the
        // lowest triangle by its ascending ids, so the result does not depend on the order the
        // candidates come in (a removal's hole builds them in the order its EPs need them).
        if (!(d2 <= best) || (d2 == best && !std::lexicographical_compare(ids, ids + 3, loc.face, loc.face + 3)))
            return;
        best = d2;
        const std::uint32_t inner = tt.n[k] >> 2;
        loc.tet = inner;
        loc.clamped = true;
        const Tet& it = m.tets[inner];
        std::uint32_t opposite = kNone;
        for (int j = 0; j < 4; ++j)
            if (it.v[j] != ids[0] && it.v[j] != ids[1] && it.v[j] != ids[2]) opposite = it.v[j];
        std::uint32_t all[4] = {ids[0], ids[1], ids[2], opposite};
        double aw[4] = {w[0], w[1], w[2], 0.0};
        for (int a = 1; a < 4; ++a)  // ascending vertex order, weights following
            for (int b = a; b > 0 && all[b - 1] > all[b]; --b) {
                std::swap(all[b - 1], all[b]);
                std::swap(aw[b - 1], aw[b]);
            }
        for (int j = 0; j < 4; ++j) { loc.vertices[j] = all[j]; loc.weights[j] = aw[j]; }
        for (int j = 0; j < 3; ++j) loc.face[j] = ids[j];
    }

    /// Squared distance from q to the hull triangle of infinite tetrahedron t (as consider_hull_face).
    double hull_face_distance(const detail::TetMesh& m, std::uint32_t t, const double* q) const {
        const Tet& tt = m.tets[t];
        const int k = detail::TetMesh::infinite_index(tt);
        std::uint32_t ids[3] = {tt.v[detail::kFace[k][0]], tt.v[detail::kFace[k][1]], tt.v[detail::kFace[k][2]]};
        detail::sort_ids<3>(ids);
        const double* c = xyz_.data();
        double w[3];
        return detail::closest_on_triangle(c + 3 * std::size_t(ids[0]), c + 3 * std::size_t(ids[1]),
                                           c + 3 * std::size_t(ids[2]), q, w);
    }

    /// The outside rule: nearest hull triangle among those visible from q (the infinite
    /// tetrahedra that see q, connected to `start`). The nearest point of a convex polytope to an
    /// outside point lies on a face that sees the point. Best-first by distance: a face is
    /// expanded while it is no farther than the best found (plus a rounding slack), and the search
    /// ends at the first that is farther. This finds what examining every visible face finds:
    /// the visible surface points within any distance r of q are the first hits of the rays from
    /// q into the convex set hull-and-ball(q, r), a connected set, so every face within the best
    /// distance is reachable from the best face through faces within it (the slack keeps faces
    /// that tie up to rounding, around a shared edge or vertex, on the way). On a grid's planar
    /// side a point sees thousands of faces and this examines a few.
    Location clamp_to_hull(const detail::TetMesh& m, const double* q, std::uint32_t start) const {
        struct Entry {
            double d2;
            std::uint32_t t;
            bool operator>(const Entry& o) const { return d2 > o.d2 || (d2 == o.d2 && t > o.t); }
        };
        std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
        std::vector<std::uint32_t> seen{start};
        std::unordered_set<std::uint32_t> seen_many;  // past kLinear entries
        constexpr std::size_t kLinear = 48;
        const auto visit = [&](std::uint32_t t) {  // false if t was seen already
            if (seen.size() < kLinear) {
                if (std::find(seen.begin(), seen.end(), t) != seen.end()) return false;
                seen.push_back(t);
                if (seen.size() == kLinear) seen_many.insert(seen.begin(), seen.end());
                return true;
            }
            return seen_many.insert(t).second;
        };
        open.push({hull_face_distance(m, start, q), start});
        double best = INFINITY;
        Location loc;
        while (!open.empty()) {
            const Entry e = open.top();
            open.pop();
            if (e.d2 > best + 1e-9 * best) break;
            consider_hull_face(m, e.t, q, best, loc);
            const Tet& tt = m.tets[e.t];
            const int k = detail::TetMesh::infinite_index(tt);
            for (int j = 0; j < 4; ++j) {
                if (j == k) continue;
                const std::uint32_t nb = tt.n[j] >> 2;
                const Tet& nt = m.tets[nb];
                const int nk = detail::TetMesh::infinite_index(nt);
                if (nk >= 0 && m.face_orient(nt, nk, q) > 0 && visit(nb)) open.push({hull_face_distance(m, nb, q), nb});
            }
        }
        if (loc.tet == kNone) throw Error("DelaunayTriangulation: no hull face for an outside point");
        return loc;
    }

    double lattice_ = 1.0;
    std::vector<double> xyz_;
    std::vector<std::uint8_t> live_, extreme_;
    std::vector<std::uint32_t> vertex_tet_;
    std::size_t live_count_ = 0;
    std::uint64_t generation_ = 0;
    detail::TetMesh mesh_;
};

}  // namespace probeplace
