/// @file
/// @brief The k-nearest connectivity policy: each evaluation point (EP) is interpolated by
/// inverse-distance weighting (power 2) of its k nearest live probes, indexed with nanoflann.
/// k is K unless set_neighbour_count() chooses a smaller one at run time: then the influences
/// past the k-th are unused (no probe, weight 0), and interpolation, costs and removal order are
/// bit for bit those of KNearestConnectivity<k>. A tool that takes k from its user can compile
/// one class for every k up to a bound instead of one class per k (each costs compile time).
///
/// Implements the Connectivity concept (probeplace/core/connectivity.hpp), with a run-time
/// influence_count().
/// Ties in distance are broken by the lower probe index. An EP exactly at a probe takes that
/// probe alone. Each EP also keeps its (k+1)-th nearest probe, because that is the probe that
/// replaces a removed neighbour: the removal cost of probe u changes when probe v goes exactly
/// for the EPs that had v among their k+1 nearest, so those EPs' probes are refreshed.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

// nanoflann 1.4 trips GCC 12's -Wmaybe-uninitialized inside its own tree code (root_bbox).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <nanoflann.hpp>
#pragma GCC diagnostic pop

#include "probeplace/core/connectivity.hpp"
#include "probeplace/core/delaunay.hpp"  // kNone
#include "probeplace/core/error.hpp"

namespace probeplace {

template <int K>
class KNearestConnectivity {
    static_assert(K >= 1 && K <= 16, "KNearestConnectivity: K must be in [1, 16]");

public:
    static constexpr int kInfluences = K;
    static constexpr const char* kName = "knn";
    static constexpr int kList = K + 1;  // the stride of an EP's neighbour list

    /// Per-thread scratch of trial_removal: stamped marks over the probes, to gather the refresh
    /// set without sorting its duplicates (every affected EP names k probes, mostly the same few).
    struct Workspace {
        std::vector<std::uint32_t> mark;
        std::uint32_t stamp = 0;
    };

    struct Trial {
        std::uint32_t probe = kNone;
        std::vector<std::uint32_t> points;
        std::vector<std::uint32_t> new_probes;  // K per affected EP (k of them used)
        std::vector<float> new_weights;
        std::vector<std::uint32_t> refresh_probes;
        std::size_t affected_count() const { return points.size(); }
        std::uint32_t point(std::size_t i) const { return points[i]; }
        const std::uint32_t* probes(std::size_t i) const { return new_probes.data() + K * i; }
        const float* weights(std::size_t i) const { return new_weights.data() + K * i; }
        const std::vector<std::uint32_t>& refresh() const { return refresh_probes; }
    };

    KNearestConnectivity() = default;
    KNearestConnectivity(const KNearestConnectivity&) = delete;
    KNearestConnectivity& operator=(const KNearestConnectivity&) = delete;

    /// Interpolates from the k nearest probes instead of K (1 <= k <= K); call before build().
    /// Throws InputError for k outside [1, K].
    void set_neighbour_count(int k) {
        if (k < 1 || k > K)
            throw InputError("k-nearest connectivity: k = " + std::to_string(k) + " is outside [1, " +
                             std::to_string(K) + "]");
        if (!positions_.empty()) throw Error("KNearestConnectivity::set_neighbour_count: call it before build()");
        k_ = k;
    }
    int neighbour_count() const { return k_; }
    /// The leading influence slots in use: k (the simplifier reads only those).
    int influence_count() const { return k_; }

    /// Indexes the probes. Throws InputError for non-finite coordinates.
    template <class Vec3>
    void build(const Vec3* probes, std::size_t count) {
        positions_.resize(count);
        for (std::size_t i = 0; i < count; ++i) {
            positions_[i] = {static_cast<double>(probes[i].x), static_cast<double>(probes[i].y),
                             static_cast<double>(probes[i].z)};
            if (!std::isfinite(positions_[i][0]) || !std::isfinite(positions_[i][1]) ||
                !std::isfinite(positions_[i][2]))
                throw InputError("probe " + std::to_string(i) + ": coordinate is not finite");
        }
        if (count == 0) throw InputError("k-nearest connectivity needs at least one probe");
        live_.assign(count, 1);
        live_count_ = count;
        adaptor_.points = &positions_;
        index_ = std::make_unique<Index>(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(10),
                                         std::max<std::size_t>(count, 2));
        attach_points<Vec3>(nullptr, 0);
    }

    template <class Vec3>
    void attach_points(const Vec3* points, std::size_t count) {
        points_ = count;
        xyz_.resize(count);
        list_.assign(count * kList, kNone);
        list_size_.assign(count, 0);
        probes_.assign(count * K, kNone);
        weights_.assign(count * K, 0.0f);
        users_.assign(positions_.size(), {});
        for (std::size_t e = 0; e < count; ++e) {
            xyz_[e] = {static_cast<double>(points[e].x), static_cast<double>(points[e].y),
                       static_cast<double>(points[e].z)};
            if (!std::isfinite(xyz_[e][0]) || !std::isfinite(xyz_[e][1]) || !std::isfinite(xyz_[e][2]))
                throw InputError("evaluation point " + std::to_string(e) + ": coordinate is not finite");
            requery(static_cast<std::uint32_t>(e));
        }
    }

    std::size_t probe_count() const { return positions_.size(); }
    std::size_t point_count() const { return points_; }
    bool is_live(std::uint32_t probe) const { return live_[probe] != 0; }
    bool removable(std::uint32_t probe) const {
        return probe < live_.size() && live_[probe] && live_count_ > static_cast<std::size_t>(k_);
    }
    const std::uint32_t* influence_probes(std::size_t e) const { return probes_.data() + K * e; }
    const float* influence_weights(std::size_t e) const { return weights_.data() + K * e; }

    bool trial_removal(std::uint32_t probe, Workspace& ws, Trial& trial) const {
        trial.probe = kNone;
        trial.refresh_probes.clear();
        if (!removable(probe)) {
            trial.points.clear();
            return false;
        }
        trial.probe = probe;
        if (ws.mark.size() < live_.size()) ws.mark.resize(live_.size(), 0);
        if (++ws.stamp == 0) {
            std::fill(ws.mark.begin(), ws.mark.end(), 0u);
            ws.stamp = 1;
        }
        const std::uint32_t stamp = ws.stamp;
        const std::vector<std::uint32_t>& users = users_[probe];
        // Sized for every user, filled by index and cut to the affected ones (push_back per
        // field and slot would test the capacity each time); a resize only fills what grows.
        trial.points.resize(users.size());
        trial.new_probes.resize(K * users.size());
        trial.new_weights.resize(K * users.size());
        std::size_t affected = 0;
        std::uint32_t ids[kList];
        double d2[kList];
        for (const std::uint32_t e : users) {
            const std::uint32_t* list = list_.data() + kList * std::size_t(e);
            const int n = list_size_[e];
            int position = 0;
            while (list[position] != probe) ++position;
            int m = 0;
            for (int j = 0; j < n; ++j)
                if (list[j] != probe) { ids[m] = list[j]; d2[m] = distance2(e, list[j]); ++m; }
            // k_ <= K always; the explicit bound keeps GCC 12's -Warray-bounds quiet for K = 1.
            const int kept = std::min(std::min(m, k_), K);
            for (int j = 0; j < kept; ++j)
                if (ws.mark[ids[j]] != stamp) {
                    ws.mark[ids[j]] = stamp;
                    trial.refresh_probes.push_back(ids[j]);
                }
            if (position >= k_) continue;  // only its spare changes: weights stay
            trial.points[affected] = e;
            float w[K] = {};
            idw(d2, kept, w);
            std::uint32_t* const out_ids = trial.new_probes.data() + K * affected;
            float* const out_w = trial.new_weights.data() + K * affected;
            for (int j = 0; j < K; ++j) {
                out_ids[j] = j < kept ? ids[j] : kNone;
                out_w[j] = j < kept ? w[j] : 0.0f;
            }
            ++affected;
        }
        trial.points.resize(affected);
        trial.new_probes.resize(K * affected);
        trial.new_weights.resize(K * affected);
        std::sort(trial.refresh_probes.begin(), trial.refresh_probes.end());
        return true;
    }

    void commit(const Trial& trial) {
        const std::uint32_t v = trial.probe;
        if (v == kNone || !live_[v]) throw Error("KNearestConnectivity::commit: stale or empty trial");
        live_[v] = 0;
        --live_count_;
        index_->removePoint(v);
        const std::vector<std::uint32_t> users = std::move(users_[v]);
        users_[v].clear();
        for (const std::uint32_t e : users) requery(e);
    }

    /// The k+1 nearest live probes of EP e, ascending by (distance, index).
    std::vector<std::uint32_t> neighbours(std::size_t e) const {
        return {list_.begin() + kList * e, list_.begin() + kList * e + list_size_[e]};
    }

private:
    struct Adaptor {
        const std::vector<std::array<double, 3>>* points = nullptr;
        std::size_t kdtree_get_point_count() const { return points->size(); }
        double kdtree_get_pt(std::size_t i, std::size_t d) const { return (*points)[i][d]; }
        template <class B>
        bool kdtree_get_bbox(B&) const { return false; }
    };
    using Index = nanoflann::KDTreeSingleIndexDynamicAdaptor<
        nanoflann::L2_Simple_Adaptor<double, Adaptor>, Adaptor, 3, std::size_t>;

    double distance2(std::size_t e, std::uint32_t p) const {
        const double dx = xyz_[e][0] - positions_[p][0], dy = xyz_[e][1] - positions_[p][1],
                     dz = xyz_[e][2] - positions_[p][2];
        return dx * dx + dy * dy + dz * dz;
    }
    static void idw(const double* d2, int n, float* w) {
        for (int j = 0; j < n; ++j)
            if (d2[j] == 0.0) {
                for (int k = 0; k < n; ++k) w[k] = k == j ? 1.0f : 0.0f;
                return;
            }
        double sum = 0.0;
        for (int j = 0; j < n; ++j) sum += 1.0 / d2[j];
        for (int j = 0; j < n; ++j) w[j] = static_cast<float>((1.0 / d2[j]) / sum);
    }

    /// Recomputes EP e's k+1 nearest live probes, its weights, and the probes' user lists.
    void requery(std::uint32_t e) {
        std::uint32_t* list = list_.data() + kList * std::size_t(e);
        for (int j = 0; j < list_size_[e]; ++j) {
            auto& u = users_[list[j]];
            const auto it = std::find(u.begin(), u.end(), e);
            if (it != u.end()) u.erase(it);
        }
        // Ask for a few more than needed so that distance ties are broken by index.
        const std::size_t want = std::min<std::size_t>(live_count_, std::size_t(k_) + 5);
        std::size_t found_ids[kList + 4];
        double found_d2[kList + 4];
        nanoflann::KNNResultSet<double, std::size_t> result(want);
        result.init(found_ids, found_d2);
        index_->findNeighbors(result, xyz_[e].data(), nanoflann::SearchParams());
        const std::size_t got = result.size();
        std::pair<double, std::uint32_t> sorted[kList + 4];
        for (std::size_t j = 0; j < got; ++j)
            sorted[j] = {distance2(e, static_cast<std::uint32_t>(found_ids[j])),
                         static_cast<std::uint32_t>(found_ids[j])};
        // insertion sort: got <= K + 5 (std::sort here trips GCC 12's -Warray-bounds)
        for (std::size_t a = 1; a < got; ++a)
            for (std::size_t b = a; b > 0 && sorted[b] < sorted[b - 1]; --b) std::swap(sorted[b], sorted[b - 1]);
        const int n = static_cast<int>(std::min<std::size_t>(got, std::size_t(k_) + 1));
        list_size_[e] = static_cast<std::uint8_t>(n);
        double d2[kList];
        for (int j = 0; j < n; ++j) {
            list[j] = sorted[j].second;
            d2[j] = sorted[j].first;
            users_[list[j]].push_back(e);
        }
        const int kept = std::min(n, k_);
        float w[K] = {};
        idw(d2, kept, w);
        for (int j = 0; j < K; ++j) {
            probes_[K * std::size_t(e) + j] = j < kept ? list[j] : kNone;
            weights_[K * std::size_t(e) + j] = j < kept ? w[j] : 0.0f;
        }
    }

    int k_ = K;
    std::vector<std::array<double, 3>> positions_;
    std::vector<std::uint8_t> live_;
    std::size_t live_count_ = 0;
    Adaptor adaptor_;
    std::unique_ptr<Index> index_;
    std::size_t points_ = 0;
    std::vector<std::array<double, 3>> xyz_;
    std::vector<std::uint32_t> list_;
    std::vector<std::uint8_t> list_size_;
    std::vector<std::uint32_t> probes_;
    std::vector<float> weights_;
    std::vector<std::vector<std::uint32_t>> users_;
};

PROBEPLACE_CHECK_CONNECTIVITY(KNearestConnectivity<4>);

}  // namespace probeplace
